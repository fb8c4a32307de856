// JSON views of AP results, for `viewaug eval --json` and the experiment reports.
#pragma once

#include <nlohmann/json.hpp>

#include "eval/ap.h"
#include "eval/subsets.h"

namespace viewaug::eval {

// {"metric", "ap", "n_positives", "n_difficult", "n_images", "n_detections",
//  "n_unknown_image" (the options, e.g. min_overlap, are the caller's to add),
//  and, when `curves`: "score", "tp", "fp", "recall", "precision", "outcome" (per ranked
//  detection, DetectionOutcomeName). With normalised AP: "normalized_positives",
//  "ap_normalized" and (with curves) "precision_normalized".
// NaN values (AP without positives, 0/0 precisions) become JSON null.
nlohmann::json ApResultToJson(const ApResult& result, bool curves = true);

// {"elevation_min", "elevation_max" (null when unbounded), "azimuth_bins", "rule" ("images" |
//  "objects"), "azimuth_bin", "azimuth_center" (with bins)}.
nlohmann::json ViewpointFilterToJson(const ViewpointFilter& filter);

// {"filter", "images_in", "positive_images_kept", "negative_images_kept", "images_dropped",
//  "objects_without_viewpoint", "objects_ignored", "result": ApResultToJson(result, curves)}.
nlohmann::json SubsetApToJson(const SubsetAp& subset, bool curves = true);

}  // namespace viewaug::eval
