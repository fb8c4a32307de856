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

}  // namespace viewaug
