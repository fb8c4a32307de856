// Loading CAD models into Mesh: mesh files through assimp, and Sweet Home 3D furniture
// catalogs (.sh3f zips) read in memory with libzip.
//
// MODEL specs (DESIGN.md, "CLI contract"):
//   - a file path: anything assimp reads (OBJ+MTL, OFF, PLY, AC3D, 3DS, glTF, ...);
//   - "sh3d:CATALOG/FOLDER", e.g. "sh3d:Scopia/peugeot-308": the model of the catalog
//     LoadOptions::sh3d_dir/CATALOG.sh3f whose model path is /<root>/FOLDER/<file>.obj.
//
// Colour: MTL Kd/Ks are used as given (renderers treat them as linear RGB). Texture pixels are
// 8-bit sRGB-encoded images, decoded to linear RGB with the sRGB transfer function (IEC
// 61966-2-1), so that Kd and textures are in the same (linear) space; alpha is dropped.
#pragma once

#include <map>
#include <memory>
#include <mutex>
#include <optional>
#include <string>
#include <vector>

#include <Eigen/Core>

#include "augment/mesh/mesh.h"

namespace viewaug {

// A signed coordinate axis of a mesh file.
enum class Axis { kPosX, kNegX, kPosY, kNegY, kPosZ, kNegZ };
Eigen::Vector3f AxisVector(Axis a);
// Parses "+x", "-y", "z" (= "+z"), case-insensitive. Throws InputError naming `what`.
Axis ParseAxis(const std::string& text, const std::string& what);
std::string AxisName(Axis a);

// The rotation taking a file's axes to the viewbench frame (+Z up, front -Y, left +X):
// rows (up x front, -front, up). Requires up and front to be perpendicular.
// For Sweet Home 3D (up +Y, front +Z) this is (x, y, z) -> (x, -z, y).
Eigen::Matrix3f AxesToViewbench(Axis up, Axis front);

struct LoadOptions {
  // Map to the viewbench frame and NormalizeViewbench (longest side 1, centred, on z = 0).
  // When false the mesh keeps the file's coordinates (and, for sh3d, the catalog's
  // modelRotation is still applied so the model is in Sweet Home 3D's standard pose).
  bool normalize = true;
  // For mesh files: which file axis is up and which one the object's front faces. The
  // defaults are the OBJ / Sweet Home 3D convention. sh3d: specs always use +y / +z.
  Axis up = Axis::kPosY;
  Axis front = Axis::kPosZ;
  // Crease angle (degrees) for normals generated when the file has none: edges sharper than
  // this stay sharp. In (0, 180].
  float smoothing_angle_deg = 60.0f;
  // Decode diffuse textures. When false, Material::texture stays -1 (uvs are still loaded).
  bool load_textures = true;
  // Where sh3d:CATALOG resolves to CATALOG.sh3f.
  std::string sh3d_dir = "/usr/share/sweethome3d/furniture";

  bool Check(std::string* why) const;
};

// Loads MODEL (see above). Ensures: the result passes Mesh::Validate(), triangles only
// (polygons triangulated, points and lines dropped, zero-area triangles removed), shared
// vertices welded where position/normal/uv are identical, unit normals (generated when missing),
// materials referenced by at least one triangle only, Mesh::source = spec, part_ids empty.
// Throws InputError("SPEC: problem") for a missing/unreadable file or catalog entry, an
// unsupported format, or a mesh without usable triangles (degenerate).
// Missing texture files are a warning (the material keeps its Kd), not an error.
// Thread-safe (each call has its own importer and zip handle).
Mesh LoadMesh(const std::string& spec, const LoadOptions& options = {});

// One model of a Sweet Home 3D catalog (PluginFurnitureCatalog.properties, entry #N).
struct CatalogEntry {
  std::string catalog;    // CATALOG, e.g. "Scopia"
  int index = 0;          // N in the properties file
  std::string id;         // e.g. "Scopia#peugeot-308"
  std::string name;       // e.g. "Peugeot 308 CC" (UTF-8)
  std::string category;   // e.g. "Vehicles"
  std::string creator;
  std::string model;      // path inside the zip, without the leading '/'
  std::string folder;     // FOLDER of the spec: the model's parent folder name
  float width_cm = 0;     // real size along the model's x (after modelRotation)
  float depth_cm = 0;     //   ... along z (front-back)
  float height_cm = 0;    //   ... along y (up)
  std::optional<Eigen::Matrix3f> model_rotation;  // p -> R p into Sweet Home 3D's pose

  std::string Spec() const { return "sh3d:" + catalog + "/" + folder; }
};

// Path of CATALOG.sh3f; `catalog` may also be a path to a .sh3f file.
std::string CatalogPath(const std::string& catalog, const std::string& sh3d_dir = LoadOptions{}.sh3d_dir);
// The catalog's models in properties order. Throws InputError naming the file when the zip or
// its PluginFurnitureCatalog.properties is missing or malformed.
std::vector<CatalogEntry> ListCatalog(const std::string& catalog,
                                      const std::string& sh3d_dir = LoadOptions{}.sh3d_dir);
// The catalogs present in sh3d_dir (file stems of *.sh3f), sorted.
std::vector<std::string> ListCatalogs(const std::string& sh3d_dir = LoadOptions{}.sh3d_dir);
// The models of an open catalog zip (catalog.cc), named `catalog` in their entries. Throws
// InputError naming the zip when its PluginFurnitureCatalog.properties is missing or malformed.
class ZipReader;
std::vector<CatalogEntry> ListCatalogIn(const ZipReader& zip, const std::string& catalog);

// Load-once sharing for callers that load the same models often (alignment): a thread-safe
// map from (spec, options) to an immutable mesh. The caller owns the cache (no global state).
class MeshCache {
 public:
  explicit MeshCache(LoadOptions options = {}) : options_(std::move(options)) {}
  // Loads on first use; later calls return the same object. Errors are not cached.
  std::shared_ptr<const Mesh> Get(const std::string& spec);

 private:
  LoadOptions options_;
  std::mutex mutex_;
  std::map<std::string, std::shared_ptr<const Mesh>> meshes_;
};

}  // namespace viewaug
