#include "detectors/dpm/detector_options.h"

namespace viewaug {

using namespace option_rules;

std::vector<OptionError> DetectorOptions::Errors() const {
  std::vector<OptionError> e;
  Rules r(&e);
  r.Within("components", components, 1, 64);
  r.Within("parts", parts, 0, 64);
  r.Within("cell_size", cell_size, 2, 64, "pixels");
  r.Within("interval", interval, 1, 64, "levels per octave");
  r.Above("C", C, 0);
  r.Within("latent_iterations", latent_iterations, 1, 100);
  r.Within("mining_rounds", mining_rounds, 1, 100);
  r.Within("cache_megabytes", cache_megabytes, 16, 1 << 20, "MiB");
  r.Within("positive_overlap", positive_overlap, 0, 1);
  r.Within("nms_overlap", nms_overlap, 0, 1);
  return e;
}

std::vector<OptionError> DetectionOptions::Errors() const {
  std::vector<OptionError> e;
  Rules r(&e);
  r.Within("interval", interval, 0, 64, "levels per octave (0 = the model's)");
  r.Within("cascade_quantile", cascade_quantile, 0, 0.5);
  r.Within("cascade_slack", cascade_slack, 0, 100);
  return e;
}

}  // namespace viewaug
