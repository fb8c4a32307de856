#include "eval/ap_json.h"

#include <cmath>

namespace viewaug::eval {

namespace {
// nlohmann writes NaN as null already; being explicit keeps the files valid JSON for any
// future writer setting and documents the intent.
nlohmann::json Num(double v) { return std::isfinite(v) ? nlohmann::json(v) : nlohmann::json(); }
nlohmann::json Nums(const std::vector<double>& v) {
  nlohmann::json a = nlohmann::json::array();
  for (double x : v) a.push_back(Num(x));
  return a;
}
}  // namespace

nlohmann::json ApResultToJson(const ApResult& r, bool curves) {
  nlohmann::json j;
  j["metric"] = ApMetricName(r.metric);
  j["ap"] = Num(r.ap);
  j["n_positives"] = r.n_positives;
  j["n_difficult"] = r.n_difficult;
  j["n_images"] = r.n_images;
  j["n_detections"] = r.n_detections;
  j["n_unknown_image"] = r.n_unknown_image;
  const bool normalized = r.normalized_positives > 0;
  if (normalized) {
    j["normalized_positives"] = r.normalized_positives;
    j["ap_normalized"] = Num(r.ap_normalized);
  }
  if (curves) {
    j["score"] = Nums(r.score);
    j["tp"] = r.tp;
    j["fp"] = r.fp;
    j["recall"] = Nums(r.recall);
    j["precision"] = Nums(r.precision);
    nlohmann::json o = nlohmann::json::array();
    for (DetectionOutcome x : r.outcome) o.push_back(DetectionOutcomeName(x));
    j["outcome"] = o;
    if (normalized) j["precision_normalized"] = Nums(r.precision_normalized);
  }
  return j;
}

nlohmann::json ViewpointFilterToJson(const ViewpointFilter& f) {
  nlohmann::json j;
  j["elevation_min"] = Num(f.elevation_min);
  j["elevation_max"] = Num(f.elevation_max);
  j["azimuth_bins"] = f.azimuth_bins;
  j["rule"] = SubsetRuleName(f.rule);
  if (f.azimuth_bins > 0) {
    j["azimuth_bin"] = f.azimuth_bin;
    j["azimuth_center"] = AzimuthBinCenter(f.azimuth_bin, f.azimuth_bins);
  }
  return j;
}

nlohmann::json SubsetApToJson(const SubsetAp& s, bool curves) {
  nlohmann::json j;
  j["filter"] = ViewpointFilterToJson(s.filter);
  j["images_in"] = s.stats.images_in;
  j["positive_images_kept"] = s.stats.positive_images_kept;
  j["negative_images_kept"] = s.stats.negative_images_kept;
  j["images_dropped"] = s.stats.images_dropped;
  j["objects_without_viewpoint"] = s.stats.objects_without_viewpoint;
  j["objects_ignored"] = s.stats.objects_ignored;
  j["result"] = ApResultToJson(s.result, curves);
  return j;
}

}  // namespace viewaug::eval
