#include "datasets_manifest/coco.h"

#include <algorithm>
#include <map>
#include <set>

#include "core/error.h"
#include "core/io.h"
#include "datasets_manifest/coco_rle.h"

namespace viewaug {

bool CocoOptions::Check(std::string* why) const {
  std::set<std::string> seen;
  for (const auto& c : classes) {
    if (c.empty() || !seen.insert(c).second) {
      if (why) *why = Str("CocoOptions.classes: '", c, "' is empty or listed twice");
      return false;
    }
  }
  return true;
}

std::vector<std::string> ClassNames(const std::vector<ImageRecord>& records) {
  std::set<std::string> names;
  for (const auto& r : records)
    for (const auto& o : r.objects) names.insert(o.name);
  return {names.begin(), names.end()};
}

nlohmann::json CocoFromRecords(const std::vector<ImageRecord>& records,
                               const CocoOptions& options) {
  std::string why;
  if (!options.Check(&why)) throw InputError(why);
  const std::vector<std::string> classes =
      options.classes.empty() ? ClassNames(records) : options.classes;
  std::map<std::string, int> category;
  for (size_t k = 0; k < classes.size(); ++k) category[classes[k]] = static_cast<int>(k) + 1;

  nlohmann::json images = nlohmann::json::array();
  nlohmann::json annotations = nlohmann::json::array();
  int64_t ann_id = 0;
  for (size_t i = 0; i < records.size(); ++i) {
    const ImageRecord& r = records[i];
    const int64_t image_id = static_cast<int64_t>(i) + 1;
    cv::Mat mask;
    if (options.instance_masks) {
      mask = options.instance_masks(r);
      CheckIndexMask(mask, r);
    }
    images.push_back({{"id", image_id},
                      {"file_name", r.filename},
                      {"width", r.width},
                      {"height", r.height},
                      {"voc_id", r.id}});
    for (size_t k = 0; k < r.objects.size(); ++k) {
      const Object& o = r.objects[k];
      if (o.difficult && options.skip_difficult) continue;
      const auto it = category.find(o.name);
      if (it == category.end())
        throw InputError(Str("image ", r.id, ": object class '", o.name,
                             "' is not in the COCO class list"));
      // The +1 convention: see coco.h.
      const double x = o.box.xmin - 1, y = o.box.ymin - 1;
      const double w = o.box.Width(), h = o.box.Height();
      nlohmann::json a = {{"id", ++ann_id},
                          {"image_id", image_id},
                          {"category_id", it->second},
                          {"bbox", {x, y, w, h}},
                          {"area", w * h},
                          {"iscrowd", 0},
                          {"segmentation", nlohmann::json::array()},
                          {"truncated", o.truncated ? 1 : 0},
                          {"difficult", o.difficult ? 1 : 0},
                          {"occluded", o.occluded ? 1 : 0},
                          {"pose", o.pose}};
      if (!mask.empty() && k < 254) {  // 255 is void: objects past the 254th have no index
        // Index k + 1 is the k-th object in the record's order, whatever is skipped here.
        const cv::Mat inst = InstanceMask(mask, static_cast<int>(k) + 1);
        if (cv::countNonZero(inst) > 0) {
          const CocoRle rle = EncodeRle(inst);
          a["segmentation"] = RleToJson(rle, options.compressed_rle);
          a["area"] = static_cast<double>(rle.Area());
        }
      }
      if (o.viewpoint) {
        const ViewParams& v = *o.viewpoint;
        a["viewpoint"] = {{"azimuth", v.azimuth},   {"elevation", v.elevation},
                          {"distance", v.distance}, {"focal_mm", v.focal_mm},
                          {"roll", v.roll},         {"shift_x", v.shift_x},
                          {"shift_y", v.shift_y}};
      }
      if (o.shape) {
        const Eigen::Vector3d& s = o.shape->stretch;
        a["shape"] = {{"model", o.shape->model}, {"stretch", {s.x(), s.y(), s.z()}}};
      }
      annotations.push_back(std::move(a));
    }
  }
  nlohmann::json categories = nlohmann::json::array();
  for (size_t k = 0; k < classes.size(); ++k)
    categories.push_back(
        {{"id", static_cast<int>(k) + 1}, {"name", classes[k]}, {"supercategory", classes[k]}});
  return {{"info", {{"description", "written by viewaug"}, {"version", "1.0"}}},
          {"licenses", nlohmann::json::array()},
          {"images", std::move(images)},
          {"annotations", std::move(annotations)},
          {"categories", std::move(categories)}};
}

void WriteCoco(const fs::path& json_path, const std::vector<ImageRecord>& records,
               const CocoOptions& options) {
  WriteFileAtomic(json_path, CocoFromRecords(records, options).dump(2) + "\n");
}

}  // namespace viewaug
