// Summary statistics of an annotated set (`viewaug dataset-info`): image and object counts,
// per-class counts, box size statistics and the azimuth x elevation histogram of the objects
// that carry a viewpoint (viewbench convention, core/camera.h), as text, JSON and a PNG
// heatmap.
#pragma once

#include <filesystem>
#include <map>
#include <string>
#include <vector>

#include <nlohmann/json.hpp>
#include <opencv2/core.hpp>

#include "datasets_manifest/dataset.h"

namespace viewaug {

namespace fs = std::filesystem;

struct DatasetInfoOptions {
  // Azimuth bin width in degrees; must divide 360. Default 30 (12 bins).
  double azimuth_bin_deg = 30;
  // true (default): bins are centred on 0, w, 2w, ... (the first is [-w/2, w/2), so the
  // canonical views front 0 / left 90 / rear 180 / right 270 fall in the middle of a bin);
  // false: bins start at 0 ([0, w), [w, 2w), ...).
  bool azimuth_centered = true;
  // Elevation bin height and range in degrees; (max - min) must be a multiple of the bin.
  // Defaults 10 over [-90, 90] (18 bins). An elevation equal to max goes in the top bin;
  // elevations outside [min, max] are counted in DatasetInfo::outside_range only.
  double elevation_bin_deg = 10;
  double elevation_min = -90;
  double elevation_max = 90;
  bool Check(std::string* why) const;
  int AzimuthBins() const;
  int ElevationBins() const;
  // The bin of an azimuth (any real number of degrees, taken mod 360), in [0, AzimuthBins()).
  int AzimuthBin(double azimuth_deg) const;
  // The bin of an elevation, or -1 outside [elevation_min, elevation_max].
  int ElevationBin(double elevation_deg) const;
};

struct SizeStats {
  double min = 0, median = 0, max = 0;  // median: mean of the two middle values for even counts
  int64_t count = 0;
};
// Requires nothing; an empty input gives all zeros.
SizeStats ComputeSizeStats(std::vector<double> values);

struct ClassInfo {
  int64_t objects = 0, images = 0, difficult = 0, truncated = 0, occluded = 0, with_viewpoint = 0;
  int64_t outside_range = 0;   // viewpoints outside the elevation range
  SizeStats width, height, area;  // of this class's boxes
  // The class's own viewpoint histogram, laid out as DatasetInfo::histogram.
  std::vector<int64_t> histogram;
  // Shares of the class's objects (0 when it has none).
  double OccludedShare() const { return objects ? double(occluded) / objects : 0.0; }
  double TruncatedShare() const { return objects ? double(truncated) / objects : 0.0; }
  double DifficultShare() const { return objects ? double(difficult) / objects : 0.0; }
};

struct DatasetInfo {
  std::string root, set;
  DatasetInfoOptions options;
  int64_t images = 0, images_with_objects = 0, objects = 0;
  int64_t truncated = 0, difficult = 0, occluded = 0, with_viewpoint = 0, outside_range = 0;
  // By name (sorted): every class found in the records, plus (with zero counts) every name
  // passed to ComputeDatasetInfo's `classes`.
  std::map<std::string, ClassInfo> classes;
  SizeStats width, height, area;             // of all boxes, in pixels (VOC +1 convention)
  // histogram[e * AzimuthBins() + a]: objects with a viewpoint in elevation bin e (0 = lowest)
  // and azimuth bin a.
  std::vector<int64_t> histogram;
  int64_t Count(int elevation_bin, int azimuth_bin) const {
    return histogram[static_cast<size_t>(elevation_bin) * options.AzimuthBins() + azimuth_bin];
  }
  // The same for one class's histogram; 0 for a class not in `classes`.
  int64_t Count(const std::string& cls, int elevation_bin, int azimuth_bin) const;
};

// Throws InputError when options.Check fails. `classes` (optional, e.g. the manifest's class
// list) are reported even when they have no object.
DatasetInfo ComputeDatasetInfo(const std::vector<ImageRecord>& images,
                               const DatasetInfoOptions& options = {},
                               const std::vector<std::string>& classes = {});

// Machine-readable form: {root, set, images, images_with_objects, objects, truncated,
// difficult, occluded, with_viewpoint, classes: {NAME: {objects, images, difficult, truncated,
// occluded, with_viewpoint, difficult_share, truncated_share, occluded_share,
// box: {...}, viewpoint_histogram: {counts, outside_range}}}, box: {width|height|area: {min,
// median, max}}, viewpoint_histogram: {azimuth_bin_deg, azimuth_centered, elevation_bin_deg,
// elevation_min, elevation_max, azimuth_bins: [bin centres (centred) or starts],
// elevation_bins: [lower edges], counts: [[per azimuth bin] per elevation bin, lowest first],
// outside_range}}. A class's counts use the bins of the top-level histogram.
nlohmann::json DatasetInfoJson(const DatasetInfo& info);
// Human-readable report (counts, class table with shares, box sizes, the histogram as a table
// for all objects and, when there are several classes, for each class).
std::string DatasetInfoText(const DatasetInfo& info);
// A BGR heatmap of the histogram of all objects (cls empty, the default) or of one class:
// azimuth along x, elevation along y (up), the count printed in every non-empty cell,
// labelled axes and a colour bar. Rows are trimmed to the span of non-empty elevation bins
// (all rows when there are no viewpoints). Requires cls empty or in info.classes.
cv::Mat PlotViewpointHistogram(const DatasetInfo& info, const std::string& cls = "");

}  // namespace viewaug
