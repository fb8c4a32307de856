// COCO detection JSON (https://cocodataset.org/#format-data) from in-memory VOC records.
//
// Box convention (exact, no rounding): VOC boxes are 1-based inclusive pixel indices, COCO
// boxes are continuous 0-based [x, y, w, h]. VOC column xmin = 1 is the pixel covering
// [0, 1), so  x = xmin - 1,  y = ymin - 1,  w = xmax - xmin + 1,  h = ymax - ymin + 1,
// and back: xmin = x + 1, xmax = x + w. A box covering a whole 500 px wide image is
// VOC (1, ..., 500, ...) and COCO (0, ..., 500, ...).
#pragma once

#include <filesystem>
#include <string>
#include <vector>

#include <nlohmann/json.hpp>

#include "datasets_manifest/dataset.h"

namespace viewaug {

namespace fs = std::filesystem;

struct CocoOptions {
  // Category names in id order (id = position + 1). Empty (default): the sorted set of
  // object names found in the records. Objects of a class not listed are an InputError.
  std::vector<std::string> classes;
  // Leave out objects marked difficult (default false: kept, with "difficult": 1; COCO has
  // no such flag and the standard evaluator would count them as positives).
  bool skip_difficult = false;
  bool Check(std::string* why) const;
};

// The class list CocoOptions/YoloOptions use when none is given: sorted unique names.
std::vector<std::string> ClassNames(const std::vector<ImageRecord>& records);

// Builds the COCO document:
//   images[i]      = {id: i + 1, file_name, width, height, voc_id}
//   annotations    = {id: 1.., image_id, category_id, bbox [x, y, w, h] (see above),
//                     area = w * h (of the box: no masks are written), iscrowd: 0,
//                     segmentation: [] , plus the extra fields truncated, difficult,
//                     occluded, pose, and when known viewpoint {azimuth, elevation,
//                     distance, focal_mm, roll, shift_x, shift_y} (viewbench convention,
//                     core/camera.h) and shape {model, stretch [sx, sy, sz]}}
//   categories[k]  = {id: k + 1, name, supercategory: name}
// Ids follow the records' and objects' order. Numbers are doubles printed by nlohmann-json
// with round-trip precision.
nlohmann::json CocoFromRecords(const std::vector<ImageRecord>& records,
                               const CocoOptions& options = {});
// Writes CocoFromRecords as JSON (2-space indent) atomically.
void WriteCoco(const fs::path& json_path, const std::vector<ImageRecord>& records,
               const CocoOptions& options = {});

}  // namespace viewaug
