// A deformable part model (Felzenszwalb, Girshick, McAllester, Ramanan, "Object Detection with
// Discriminatively Trained Part-Based Models", PAMI 32(9) 2010; the voc-release5 design):
// a mixture of components, each a root filter on a pyramid level plus parts at twice the
// root's resolution with quadratic deformation costs, and a bias.
//
// Coordinates. Filters are FhogMaps with 32 channels (31 FHOG + voc-release5's truncation
// channel). A root placed with its top-left cell at (rx, ry) of root level l has part i's
// anchor, on part level l - interval, at
//   (2 rx + anchor_x + PartOffsetX, 2 ry + anchor_y + PartOffsetY),
// where the offset maps root-level padded cells to part-level padded cells of the same image
// point (see PartLevelCell in score.h). A part placed at (px, py) has displacement
// dx = px - anchor, dy = py - anchor and costs
//   def[0] dx + def[1] dx^2 + def[2] dy + def[3] dy^2       (PAMI eq. 2, phi_d = (dx, dx^2, dy, dy^2)),
// with def[1], def[3] > 0 (kept >= DpmModel::min_quadratic by training).
//
// Mirrored partners (voc-release5 "lr" components): component k with mirror_of = j >= 0 is
// the left/right flip of component j and shares its parameters (Mirror()). Training optimises
// only the base components; ReadDpmModel/WriteDpmModel store all components as they are.
#pragma once

#include <array>
#include <filesystem>
#include <string>
#include <vector>

#include "detectors/features/fhog.h"

namespace viewaug {

struct DpmPart {
  FhogMap filter;                 // part filter (6x6 cells at 2x resolution by default)
  int anchor_x = 0, anchor_y = 0; // anchor relative to 2x the root's top-left, in part cells
  std::array<double, 4> def = {0.0, 0.1, 0.0, 0.1};  // (dx, dx^2, dy, dy^2) cost weights
};

struct DpmComponent {
  FhogMap root;
  std::vector<DpmPart> parts;
  double bias = 0.0;              // added to the score (its feature value is DpmModel::bias_feature)
  int mirror_of = -1;             // -1: a base component; else the base it mirrors
  // Bounding-box prediction (voc-release5 bboxpred): 4 x (2 + 2 * parts) least-squares
  // coefficients mapping (root x1, y1, part x1, y1 ..., all relative to the root box and
  // divided by its width/height, plus a constant) to the 4 box-corner offsets; empty = off.
  std::vector<double> bbox_coef;
};

struct DpmModel {
  static constexpr const char* kFormat = "viewaug-dpm";
  // 2: adds "pyramid_resize" (version 1 models were trained on kArea pyramids).
  static constexpr int kVersion = 2;

  std::string class_name;
  int cell_size = 8;
  int interval = 10;
  int pad_x = 0, pad_y = 0;       // pyramid padding in cells (all levels)
  double bias_feature = 10.0;     // voc-release5 model.features.bias
  double min_quadratic = 0.01;    // lower bound on def[1], def[3] (voc-release5 lower bounds)
  double threshold = -1.0;        // default detection threshold (score)
  // The resampling of the pyramids the model was trained on; detection uses the same.
  PyramidResize pyramid_resize = PyramidResize::kLinear;
  std::vector<DpmComponent> components;

  int num_parts() const;          // parts of the first component (0 if none)
  int max_root_rows() const;
  int max_root_cols() const;
};

// The mirror image of `c` (mirror_of is not changed): root and part filters FlipFhog'ed,
// part anchors mirrored inside the 2x root (ax' = 2 root.cols - ax - part.cols), def[0]
// negated (dx changes sign), bias kept; bbox coefficients are dropped (refit separately).
DpmComponent Mirror(const DpmComponent& c);

// Refreshes every mirrored component from its base with Mirror().
void SyncMirrors(DpmModel* model);

// Writes the model: a one-line JSON header {"format": "viewaug-dpm", "version": 2, "class",
// "cell_size", "interval", "pad", "bias_feature", "min_quadratic", "threshold",
// "pyramid_resize": "area" | "linear", "components":
// [{"root": [rows, cols, channels], "bias", "mirror_of", "parts": [{"size": [r, c, ch],
// "anchor": [x, y], "def": [4]}], "bbox_coef": [...]}], "float_count": N} then "\n", then N
// little-endian float32 values: every root filter then its parts' filters, in order. Doubles
// (bias, def, ...) are written in the JSON with round-trip precision, so Read(Write(m)) == m
// exactly. Atomic write (core/io.h).
void WriteDpmModel(const std::filesystem::path& path, const DpmModel& model);
std::string SerializeDpmModel(const DpmModel& model);

// Reads a model written by WriteDpmModel. Throws InputError naming the file for: a missing
// file, a header that is not JSON, another format name, a version newer than kVersion
// ("... version 3 is newer than this build reads (2)"), inconsistent shapes or a truncated
// float block. A version 1 file (no "pyramid_resize") reads as kArea.
DpmModel ReadDpmModel(const std::filesystem::path& path);
DpmModel ParseDpmModel(const std::string& bytes, const std::string& source);

}  // namespace viewaug
