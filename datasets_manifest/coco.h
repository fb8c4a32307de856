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
#include "datasets_manifest/voc.h"

namespace viewaug {

namespace fs = std::filesystem;

struct CocoOptions {
  // Category names in id order (id = position + 1). Empty (default): the sorted set of
  // object names found in the records. Objects of a class not listed are an InputError.
  std::vector<std::string> classes;
  // Leave out objects marked difficult (default false: kept, with "difficult": 1; COCO has
  // no such flag and the standard evaluator would count them as positives).
  bool skip_difficult = false;
  // Each image's instance index mask (voc.h InstanceMaskFn: value k = records' k-th object,
  // 1-based, 0 background, 255 void; an empty Mat = no mask for that image). Default: none.
  // Called once per record, in record order, from the calling thread.
  InstanceMaskFn instance_masks;
  // Write segmentation counts as COCO's compressed string instead of the uncompressed list
  // of run lengths (default false: uncompressed, readable by any JSON tool; pycocotools reads
  // both).
  bool compressed_rle = false;
  bool Check(std::string* why) const;
};

// The class list CocoOptions/YoloOptions use when none is given: sorted unique names.
std::vector<std::string> ClassNames(const std::vector<ImageRecord>& records);

// Builds the COCO document:
//   images[i]      = {id: i + 1, file_name, width, height, voc_id}
//   annotations    = {id: 1.., image_id, category_id, bbox [x, y, w, h] (see above, always
//                     from the VOC box), iscrowd: 0, and
//                     - when options.instance_masks gives the image a mask holding at least
//                       one pixel of value k for the record's k-th object: segmentation =
//                       COCO RLE of those pixels {counts, size: [height, width]}
//                       (coco_rle.h), area = their count;
//                     - otherwise segmentation: [] and area = w * h of the box;
//                     plus the extra fields truncated, difficult,
//                     occluded, pose, and when known viewpoint {azimuth, elevation,
//                     distance, focal_mm, roll, shift_x, shift_y} (viewbench convention,
//                     core/camera.h) and shape {model, stretch [sx, sy, sz]}}
//   categories[k]  = {id: k + 1, name, supercategory: name}
// Ids follow the records' and objects' order. Numbers are doubles printed by nlohmann-json
// with round-trip precision. Throws InputError for an object whose class is not listed and
// for a mask that does not fit its record (CheckIndexMask: size, values).
nlohmann::json CocoFromRecords(const std::vector<ImageRecord>& records,
                               const CocoOptions& options = {});
// Writes CocoFromRecords as JSON (2-space indent) atomically.
void WriteCoco(const fs::path& json_path, const std::vector<ImageRecord>& records,
               const CocoOptions& options = {});

}  // namespace viewaug
