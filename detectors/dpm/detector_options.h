// Options of the DPM-style detector, the manifest's "detector" section.
#pragma once


#include "core/options.h"

namespace viewaug {

// "detector": the DPM-style detector (Felzenszwalb et al. 2010, voc-release5).
struct DetectorOptions : Checkable<DetectorOptions> {
  int components = 3;          // mixture components (each with a mirrored partner)
  int parts = 8;               // parts per component (0 = root only)
  int cell_size = 8;           // HOG cell size (px)
  int interval = 10;           // pyramid levels per octave
  double C = 0.01;             // SVM regularisation per example (voc-release5 uses 0.001 for VOC-sized sets; 0.01 suits tens of positives)
  int latent_iterations = 4;   // relabel-positives iterations
  int mining_rounds = 4;       // hard-negative data-mining rounds per iteration
  int cache_megabytes = 1024;  // feature-cache limit
  double positive_overlap = 0.7;  // latent placements must overlap the box this much
  double nms_overlap = 0.5;
  bool bbox_prediction = true;
  std::vector<OptionError> Errors() const;
};

// "detection": how `viewaug experiment` detects with each model it trains. The exact detector
// scores every root and part filter at every position of the training pyramid; the fast
// paths (detectors/dpm/cascade.h) sample fewer scales and prune with the star-cascade.
struct DetectionOptions : Checkable<DetectionOptions> {
  int interval = 0;         // pyramid levels per octave (0 = the model's training interval)
  bool cascade = false;     // star-cascade scoring (Felzenszwalb et al., CVPR 2010)
  // The cascade's stage thresholds, calibrated on each model's own training positives
  // (PAA, CVPR 2010 Sec. 5): the `cascade_quantile` quantile of their partial scores at each
  // stage, less `cascade_slack`. Quantile 0 is the paper's minimum, which a model that fits its
  // positives tightly makes too strict for test objects; many positives make it too lenient.
  double cascade_quantile = 0;
  double cascade_slack = 0;
  bool exact() const { return interval == 0 && !cascade; }
  std::vector<OptionError> Errors() const;
};

}  // namespace viewaug
