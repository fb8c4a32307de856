#include "augment/pipeline/pipeline_options.h"

#include <set>

namespace viewaug {

using namespace option_rules;

std::vector<OptionError> ViewSamplingOptions::Errors() const {
  std::vector<OptionError> e;
  Rules r(&e);
  r.Named("strategy", strategy);
  r.Within("count", count, 0, 100000, "views per object");
  r.Interval("azimuth", azimuth, -360, 720, "degrees");
  r.Interval("elevation", elevation, -90, 90, "degrees");
  r.Interval("distance_scale", distance_scale, 0.05, 100, "times the source distance");
  r.Interval("roll", roll, -180, 180, "degrees");
  if (focal_mm) {
    r.Interval("focal_mm", *focal_mm, 1, 2000, "mm");
  }
  r.Within("azimuth_bins", azimuth_bins, 1, 360);
  r.Within("elevation_bins", elevation_bins, 1, 180);
  return e;
}

std::vector<OptionError> CompositeOptions::Errors() const {
  std::vector<OptionError> e;
  Rules r(&e);
  r.Named("mode", mode);
  r.Within("soft_edge_px", soft_edge_px, 0, 64, "pixels");
  r.Within("jpeg_quality", jpeg_quality, 1, 100);
  r.Within("occluded_below", occluded_below, 0, 1);
  r.Within("difficult_below", difficult_below, 0, 1);
  r.Within("difficult_min_height", difficult_min_height, 0, 100000, "pixels");
  r.Within("drop_below_px", drop_below_px, 0, 100000000, "pixels");
  if (difficult_below > occluded_below)
    r.Fail("difficult_below", Str(difficult_below, " is above occluded_below (", occluded_below, ")"));
  return e;
}

std::vector<OptionError> SourceOptions::Errors() const {
  std::vector<OptionError> e;
  Rules r(&e);
  r.Within("min_visible", min_visible, 0, 1);
  r.Within("occluded_share", occluded_share, 0, 1);
  return e;
}

std::vector<OptionError> OutputOptions::Errors() const {
  std::vector<OptionError> e;
  Rules r(&e);
  if (dir.empty()) r.Fail("dir", "must not be empty");
  if (formats.empty()) r.Fail("formats", "must list at least one format");
  std::set<std::string> seen;
  for (size_t i = 0; i < formats.size(); ++i) {
    r.OneOf(Str("formats/", i), formats[i], {"voc", "coco", "yolo", "pascal3d"});
    if (!seen.insert(formats[i]).second) r.Fail(Str("formats/", i), Str("\"", formats[i], "\" is listed twice"));
  }
  if (synth_set.empty() || synth_set.find_first_of("/\\ ") != std::string::npos)
    r.Fail("synth_set", Str("\"", synth_set, "\" is not a valid image-set name"));
  return e;
}

}  // namespace viewaug
