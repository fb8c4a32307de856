#include "augment/render/render_settings.h"

namespace viewaug {

using namespace option_rules;

std::vector<OptionError> RenderSettings::Errors() const {
  std::vector<OptionError> e;
  Rules r(&e);
  r.Within("envmap_rotation", envmap_rotation, -360, 360, "degrees");
  r.Within("ao_samples", ao_samples, 0, 1024, "rays per pixel");
  return e;
}

}  // namespace viewaug
