// Triangle meshes with Phong materials: the 3D shapes of the CAD library.
//
// Conventions: after NormalizeViewbench the mesh is in the viewbench object frame (+Z up, front
// towards -Y, left side towards +X), its longest bounding-box side is 1, centred over the origin
// in x and y, standing on z = 0 (shared/benchmarks/viewbench-cars/README.md).
// Each triangle has a material id (index into `materials`), the paper's 9-D Phong reflectance
// per material (Kd, Ks, Ns; Sec. 3.1) plus opacity and an optional diffuse texture.
#pragma once

#include <string>
#include <vector>

#include <Eigen/Core>
#include <Eigen/Geometry>  // cross products on positions/normals
#include <opencv2/core.hpp>

namespace viewaug {

struct Material {
  std::string name;
  Eigen::Vector3f kd{0.8f, 0.8f, 0.8f};  // diffuse colour, linear RGB in [0, 1]
  Eigen::Vector3f ks{0.0f, 0.0f, 0.0f};  // specular colour
  float ns = 1.0f;                       // Phong exponent (glossiness), >= 0
  float opacity = 1.0f;                  // d in MTL: 1 opaque, 0 fully transparent
  int texture = -1;                      // index into Mesh::textures of the diffuse map, or -1
};

struct Texture {
  std::string name;  // file name inside its source, for messages
  cv::Mat image;     // CV_32FC3 linear RGB (not BGR), rows top to bottom (v = 1 is row 0)
};

struct BoundingBox {
  Eigen::Vector3f min{0, 0, 0};
  Eigen::Vector3f max{0, 0, 0};
  Eigen::Vector3f Size() const { return max - min; }
  Eigen::Vector3f Center() const { return 0.5f * (min + max); }
};

struct Mesh {
  std::string source;                      // where it came from (path or sh3d:CATALOG/FOLDER)
  std::vector<Eigen::Vector3f> positions;  // per vertex
  std::vector<Eigen::Vector3f> normals;    // per vertex, unit length; same size as positions
  std::vector<Eigen::Vector2f> uvs;        // per vertex, or empty when the mesh has none
  std::vector<Eigen::Vector3i> triangles;  // vertex indices, counterclockwise = front
  std::vector<int> material_ids;           // per triangle, index into materials
  std::vector<int> part_ids;               // per triangle, or empty before part segmentation
  std::vector<Material> materials;
  std::vector<Texture> textures;

  BoundingBox Bounds() const;
  // Throws InputError("SOURCE: ...") if the mesh has no faces, non-finite vertices, indices
  // out of range, material ids out of range or attribute arrays of the wrong size.
  void Validate() const;
  // Recomputes per-vertex normals as area-weighted face normals (for meshes without normals).
  void ComputeVertexNormals();
  // Applies p -> diag(s) p to positions (and the inverse transpose to normals, renormalised).
  // Requires s > 0 componentwise (a mirror would flip the triangles' winding).
  void Stretch(const Eigen::Vector3f& s);
  // Applies p -> r p to positions and normals. Requires r to be a rotation (orthonormal, det 1).
  void Rotate(const Eigen::Matrix3f& r);
  // Sum of the triangles' areas.
  double SurfaceArea() const;
};

// What NormalizeViewbench did: p_normalised = scale * (p - offset).
struct Normalization {
  float scale = 1.0f;
  Eigen::Vector3f offset{0, 0, 0};
  BoundingBox before;  // bounds before normalisation
};

// Scales and translates the mesh (already in the viewbench axes: +Z up, front -Y) so that its
// longest bounding-box side is 1, its bounding box is centred over the origin in x and y and
// its lowest point is at z = 0. Throws InputError("SOURCE: ...") when the mesh is degenerate
// (empty, or its longest side is zero or not finite).
Normalization NormalizeViewbench(Mesh* mesh);

}  // namespace viewaug
