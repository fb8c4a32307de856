#include "augment/synth/synth_options.h"

namespace viewaug {

using namespace option_rules;

std::vector<OptionError> GuidedOptions::Errors() const {
  std::vector<OptionError> e;
  Rules r(&e);
  for (auto [name, v] : {std::pair<const char*, double>{"w_p", w_p}, {"w_n", w_n}, {"w_r", w_r},
                         {"w_L", w_L}, {"w_l", w_l}}) {
    r.Within(name, v, 0, 1e6);
  }
  r.Above("s", s, 0);
  r.Within("window", window, 1, 4096, "pixels");
  return e;
}

std::vector<OptionError> ReflectanceMapOptions::Errors() const {
  std::vector<OptionError> e;
  Rules r(&e);
  r.Above("alpha", alpha, 0);
  r.Within("directions", directions, 2, 1024);
  r.Within("unobserved_weight", unobserved_weight, 0, 1);
  return e;
}

std::vector<OptionError> SynthesisOptions::Errors() const {
  std::vector<OptionError> e;
  Rules r(&e);
  r.Named("method", method);
  r.Within("resolution", resolution, 32, 8192, "pixels");
  r.Within("inpaint_radius", inpaint_radius, 0, 100, "pixels");
  Nested(&e, "guided", guided);
  Nested(&e, "reflectance_map", reflectance_map);
  return e;
}

}  // namespace viewaug
