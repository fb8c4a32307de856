// Pascal3D+ (Xiang, Mottaghi, Savarese, WACV 2014) per-image annotations:
// Annotations/<cls>_{pascal,imagenet}/<id>.mat, each holding a struct `record` with
// `record.filename`, `record.size.{width,height,depth}` (or `record.imgsize` [W H D]) and the
// struct array `record.objects(k)` with `class`, `bbox` [x1 y1 x2 y2] (1-based, as VOC),
// `truncated`, `occluded`, `difficult`, `cad_index` and `viewpoint.{azimuth, elevation,
// distance, focal, theta, px, py, viewport}`. A record of folder <cls>_pascal lists every
// object of its image; only those of class <cls> carry a viewpoint (the others an empty []).
//
// The viewpoint conversion (formula and inverse in core/camera.h), derived from the toolkit's
// projection (project_3d.m; reproduced in tests/datasets/pascal3d_test.cc, which checks that
// both cameras project every point to the same pixel): Pascal3D+'s camera sits at
// C = d (cos e sin a, -cos e cos a, sin e), looks at the CAD origin with +Z up, then the image
// is turned by theta. This is the viewbench placement with the same azimuth and elevation,
// *assuming* the CAD frame equals ours (up +Z, front towards -Y):
//   azimuth   = a mod 360,  elevation = e,  roll = -theta
//   focal_mm  = focal * viewport * 36 / W      (Pascal3D+'s pixel focal length is
//                                               focal * viewport)
//   shift_x   = (W / 2 - (px - 0.5)) / W,  shift_y = ((py - 0.5) - H / 2) / W
//                                              (px, py are 1-based MATLAB pixel coordinates)
//   distance  = d / cad_longest_side           (Pascal3D+ distances are in CAD units; ours in
//                                               units of the object's longest side)
// What does not map: our camera looks at the centre of the object's bounding box, Pascal3D+'s
// at the CAD model's origin, so the two agree only when the model is centred on its box
// centre. Objects whose viewpoint is missing, empty, or has distance 0 (not annotated, as
// project_3d.m treats them) get no viewpoint.
//
// Writing adds two fields Pascal3D+ does not have, ignored by its MATLAB tools: `shape` (the
// object's <shape><model>, e.g. "sh3d:Scopia/van") and `stretch` [sx sy sz], so a record
// written by viewaug reads back with every field of the ImageRecord it was made from.
#pragma once

#include <filesystem>
#include <optional>
#include <string>
#include <vector>

#include "datasets_manifest/dataset.h"

namespace viewaug {

namespace fs = std::filesystem;

// A Pascal3D+ viewpoint as stored (degrees, CAD units, 1-based pixels).
struct Pascal3dViewpoint {
  double azimuth = 0, elevation = 0, distance = 0, focal = 1, theta = 0, px = 0, py = 0;
  double viewport = 2000;
};

struct Pascal3dOptions {
  // Longest bounding-box side of the CAD models, in Pascal3D+ CAD units (see above). Default 1
  // (distances copied unchanged, as viewbench-multi's records store them).
  double cad_longest_side = 1.0;
  // Used when a viewpoint has no `viewport` field (the release's value). Default 2000.
  double default_viewport = 2000.0;
  // Reject boxes outside the image (as VocReadOptions). Default true.
  bool check_box_bounds = true;
  bool Check(std::string* why) const;
};

// The conversion above, for an image of width x height pixels.
// Requires width, height > 0, distance > 0, focal > 0, viewport > 0, |elevation| <= 90.
ViewParams Pascal3dToView(const Pascal3dViewpoint& vp, int width, int height,
                          const Pascal3dOptions& options = {});

// Its inverse (for writing): focal = 1, viewport = focal_mm * W / 36, px = W/2 - shift_x W
// + 0.5, py = H/2 + shift_y W + 0.5, theta = -roll, distance = distance * cad_longest_side.
// Requires width, height > 0, distance > 0, focal_mm > 0. Ensures
// Pascal3dToView(ViewToPascal3d(v)) == v up to rounding (azimuth taken mod 360).
Pascal3dViewpoint ViewToPascal3d(const ViewParams& view, int width, int height,
                                 const Pascal3dOptions& options = {});

// One object of a record, field by field as stored.
struct Pascal3dObject {
  std::string cls;               // `class`
  std::string view = "Unspecified";  // `view` (the VOC pose word); "Unspecified" when absent
  Box bbox;                      // `bbox`, 1-based inclusive
  bool truncated = false, occluded = false, difficult = false;
  std::optional<double> cad_index;             // nullopt: field absent or empty
  std::optional<Pascal3dViewpoint> viewpoint;  // nullopt: field absent or empty []
  std::optional<ShapeRef> shape;               // viewaug's `shape` / `stretch` fields
};

struct Pascal3dRecord {
  std::string id;        // the file's stem
  std::string filename;  // `filename`
  int width = 0, height = 0, depth = 3;  // `size` (or `imgsize`)
  bool segmented = false;
  std::vector<Pascal3dObject> objects;
};

// Reads one Pascal3D+ .mat file (MAT v5, compressed or not, or v7.3 as matio reads them).
// Object fields other than `class` and `bbox` are optional (flags default to 0). A non-empty
// `viewpoint` needs `distance`; unless the distance is 0 (not annotated) also `azimuth`,
// `elevation`, `px` and `py` (`focal` defaults to 1, `theta` to 0, `viewport` to
// options.default_viewport). Throws InputError "FILE: WHERE: problem" naming the field: not a
// MAT file, no `record` variable (or one that cannot be read: truncated / corrupt file),
// `record.objects(2).bbox` missing or not 4 finite numbers, a box outside the image, a field of
// the wrong type, a NaN angle, a viewpoint out of range.
Pascal3dRecord ReadPascal3dRecord(const fs::path& mat, const Pascal3dOptions& options = {});

// Writes `record` as a MAT 5 file (zlib-compressed, as scipy's savemat(do_compression=True)
// and MATLAB's default), atomically (a temporary name, then rename), with a fixed header text
// so the bytes depend only on the record. ReadPascal3dRecord(WritePascal3dRecord(r)) == r for
// every field (numbers are stored as doubles; id comes from the file name). Throws InputError
// naming the path when it cannot be written.
void WritePascal3dRecord(const fs::path& mat, const Pascal3dRecord& record);

// The record as an ImageRecord: objects with converted viewpoints (none where the viewpoint is
// absent or has distance 0; `*not_annotated`, when given, is increased by the number of
// distance-0 viewpoints) and shape = the `shape` field, else "pascal3d:<class>/<cad_index>".
ImageRecord Pascal3dToImageRecord(const Pascal3dRecord& record, const Pascal3dOptions& options = {},
                                  int* not_annotated = nullptr);

// The Pascal3D+ record of an image for folder `<cls>_pascal`: every object, those of class
// `cls` with their viewpoint (ViewToPascal3d), or distance 0 (not annotated) when they have
// none, the others with an empty viewpoint; cad_index N when the shape is "pascal3d:<class>/N",
// else absent; `shape` kept. LoadDataset reads the records it writes back.
Pascal3dRecord Pascal3dFromImageRecord(const ImageRecord& image, const std::string& cls,
                                       const Pascal3dOptions& options = {});

// ReadPascal3dRecord + Pascal3dToImageRecord.
ImageRecord ReadPascal3dAnnotation(const fs::path& mat, const Pascal3dOptions& options = {});

// The classes of the <cls>_pascal folders in `annotations` (a Pascal3D+ root's Annotations/),
// sorted; none when it is not a folder.
std::vector<std::string> Pascal3dClassFolders(const fs::path& annotations);

// Writes ROOT/Annotations/<cls>_pascal/<id>.mat for every class in `classes` and every record
// holding an object of that class (Pascal3dFromImageRecord), in parallel; the bytes do not
// depend on the thread count.
void WritePascal3dRecords(const fs::path& root, const std::vector<ImageRecord>& records,
                          const std::vector<std::string>& classes,
                          const Pascal3dOptions& options = {});

}  // namespace viewaug
