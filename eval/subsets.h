// Viewpoint subsets of a test set, for rare-viewpoint AP (the paper's sec. 5 "rare viewpoints",
// after Hoiem et al., ECCV 2012): "a subset of the PASCAL VOC test set where the top of the car
// becomes visible" = the images whose cars all have elevation >= 30 degrees, plus all images
// without cars, so that false positives on negatives still count (viewbench-cars' test_rare).
//
// Rule, for a class C and a filter F:
//   - an image with no object of class C is kept (a negative for C);
//   - an image with objects of class C is kept iff EVERY one of them (difficult ones included)
//     has a viewpoint accepted by F; an object without a viewpoint is never accepted, so its
//     image is dropped (counted in SubsetStats::objects_without_viewpoint).
// (Hoiem et al. instead keep every image and ignore detections assigned to objects outside the
// subset; the image rule here is the paper's and viewbench-cars' test_rare / test_common, which
// tests/eval/eval_cli_test.cc checks it reproduces.)
// Detections of dropped images are then skipped by EvaluateDetections (eval/ap.h), so the AP
// of a subset needs only the subset's images and the full detections file.
#pragma once

#include <limits>
#include <string>
#include <vector>

#include "core/camera.h"
#include "datasets_manifest/dataset.h"
#include "eval/ap.h"
#include "eval/detection.h"

namespace viewaug::eval {

// Azimuths follow the viewbench convention (core/camera.h): 0 front, 90 left, 180 rear, 270 right.
struct ViewpointFilter {
  // elevation_min <= elevation < elevation_max (degrees). Defaults: no bound.
  double elevation_min = -std::numeric_limits<double>::infinity();
  double elevation_max = std::numeric_limits<double>::infinity();
  // Azimuth bins: 0 = any azimuth. With K > 0, only bin `azimuth_bin` (0 <= k < K) passes; see
  // AzimuthBin for the bins.
  int azimuth_bins = 0;
  int azimuth_bin = 0;

  bool Check(std::string* why) const;
  bool Accepts(const ViewParams& view) const;
};

// The bin of an azimuth among K equal bins centred on 0, 360/K, 2*360/K, ...: bin k holds
// azimuths in [k*w - w/2, k*w + w/2) modulo 360 with w = 360/K (so bin 0 is "front" and, for
// K = 4, bins are front, left, rear, right). Requires K > 0 and a finite azimuth (any range).
int AzimuthBin(double azimuth_deg, int bins);
// The centre of bin k, k * 360 / K degrees.
double AzimuthBinCenter(int bin, int bins);

struct SubsetStats {
  int images_in = 0;                  // images given
  int positive_images_kept = 0;       // kept images with at least one object of the class
  int negative_images_kept = 0;       // kept images without the class
  int images_dropped = 0;             // images with an object of the class the filter rejects
  int objects_without_viewpoint = 0;  // objects of the class lacking a viewpoint (their images are dropped)
};

// The images of `images` kept by the rule above, in input order. Requires filter.Check().
std::vector<ImageRecord> ViewpointSubset(const std::vector<ImageRecord>& images,
                                         const std::string& cls, const ViewpointFilter& filter,
                                         SubsetStats* stats = nullptr);

// AP of `detections` on the subset (GroundTruthForClass + EvaluateDetections).
struct SubsetAp {
  ViewpointFilter filter;
  SubsetStats stats;
  ApResult result;
};
SubsetAp EvaluateSubset(const std::vector<ImageRecord>& images, const std::string& cls,
                        const std::vector<Detection>& detections, const ViewpointFilter& filter,
                        const ApOptions& options = {});

// One SubsetAp per azimuth bin k = 0..bins-1, each with `base`'s elevation range and
// azimuth_bins = bins, azimuth_bin = k. An image whose objects of the class fall in several
// bins belongs to none of them (the rule above). Requires bins > 0.
std::vector<SubsetAp> PerAzimuthBinAp(const std::vector<ImageRecord>& images,
                                      const std::string& cls,
                                      const std::vector<Detection>& detections, int bins,
                                      const ViewpointFilter& base = {},
                                      const ApOptions& options = {});

}  // namespace viewaug::eval
