// Pascal3D+ (Xiang, Mottaghi, Savarese, WACV 2014) per-image annotations:
// Annotations/<cls>_{pascal,imagenet}/<id>.mat, each holding a struct `record` with
// `record.filename`, `record.size.{width,height,depth}` (or `record.imgsize` [W H D]) and the
// struct array `record.objects(k)` with `class`, `bbox` [x1 y1 x2 y2] (1-based, as VOC),
// `truncated`, `occluded`, `difficult`, `cad_index` and `viewpoint.{azimuth, elevation,
// distance, focal, theta, px, py, viewport}`.
//
// The viewpoint conversion, derived from the toolkit's projection (project_3d.m; reproduced
// in tests/datasets/pascal3d_test.cc, which checks that both cameras project every point to
// the same pixel):
//   camera centre  C = d (cos e sin a, -cos e cos a, sin e), looking at the CAD origin with
//                  +Z up; then the image turned by theta; pixels u = px + ..., v = py - ...
// This is exactly the viewbench placement (core/camera.h) with the same azimuth and
// elevation, *assuming* the Pascal3D+ CAD frame equals ours (up +Z, front towards -Y so that
// azimuth 0 is the frontal view and 90 the left side; this is how the Pascal3D+ CAD models
// are oriented to our knowledge, but it is not re-checked here against the models):
//   azimuth   = a mod 360                      (degrees)
//   elevation = e                              (degrees)
//   roll      = -theta                         (Pascal3D+ turns the picture counterclockwise
//                                               by theta; our roll turns the camera)
//   focal_mm  = focal * viewport * 36 / W      (Pascal3D+'s pixel focal length is
//                                               focal * viewport; focal = 1 and
//                                               viewport = 2000 in the release)
//   shift_x   = (W / 2 - (px - 0.5)) / W,  shift_y = ((py - 0.5) - H / 2) / W
//                                              (px, py are 1-based MATLAB pixel coordinates,
//                                               pixel centres at integers; ours are 0-based
//                                               with centres at +0.5)
//   distance  = d / cad_longest_side           (Pascal3D+ distances are in CAD units; ours in
//                                               units of the object's longest side. The CAD
//                                               models are not read here: pass their longest
//                                               side, default 1 = copied unchanged)
// What does not map: our camera looks at the centre of the object's bounding box, Pascal3D+'s
// at the CAD model's origin, so the two agree only when the model is centred on its box
// centre (or after re-targeting with the model at hand). Objects whose viewpoint is missing,
// empty, or has distance 0 (not annotated, as project_3d.m treats them) get no viewpoint.
// cad_index is kept as the shape model "pascal3d:<class>/<cad_index>" (stretch 1 1 1).
#pragma once

#include <filesystem>
#include <string>

#include "datasets_manifest/dataset.h"

namespace viewaug {

namespace fs = std::filesystem;

// A Pascal3D+ viewpoint as stored (degrees, CAD units, 1-based pixels).
struct Pascal3dViewpoint {
  double azimuth = 0, elevation = 0, distance = 0, focal = 1, theta = 0, px = 0, py = 0;
  double viewport = 2000;
};

struct Pascal3dOptions {
  // Longest bounding-box side of the CAD models, in Pascal3D+ CAD units (see above). Default 1.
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

// Reads one Pascal3D+ .mat annotation (MAT v5 or v7.3 as matio reads them). The record's id is
// the file's stem. Object fields other than `class` and `bbox` are optional (flags default
// to 0). Throws InputError naming the file and the problem: not a MAT file, no `record`
// variable, `record.objects(2).bbox` missing or not 4 finite numbers, a box outside the
// image, a viewpoint out of range.
ImageRecord ReadPascal3dAnnotation(const fs::path& mat, const Pascal3dOptions& options = {});

}  // namespace viewaug
