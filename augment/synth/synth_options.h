// Options of novel-view synthesis (paper Sec. 3 and 5), the manifest's "synthesis" section.
#pragma once

#include <string>
#include <vector>

#include "core/options.h"

namespace viewaug {

// "synthesis": novel-view synthesis (paper Sec. 3 and Sec. 5).
struct GuidedOptions : Checkable<GuidedOptions> {
  double w_p = 0.01;  // position weight (model in the unit cube)
  double w_n = 1.0;   // normal weight
  double w_r = 2.0;   // reflectance weight (Pellacini-style Phong distance)
  double w_L = 0.1;   // radiance weight
  double w_l = 1.0;   // image-locality weight
  double s = 3.0;     // sharpness exponent
  int window = 128;   // neighbourhood side at 512x512, scaled with resolution
  std::vector<OptionError> Errors() const;
};
struct ReflectanceMapOptions : Checkable<ReflectanceMapOptions> {
  double alpha = 4.0;              // kernel sharpness
  int directions = 32;             // table of directions x directions
  bool histogram_matching = true;  // CIE LAB histogram matching against the photo
  double unobserved_weight = 1e-4; // q_i for pixels of other materials
  std::vector<OptionError> Errors() const;
};
// The novel-view synthesis method (synth.h): 3D-model-guided appearance transfer (Sec. 5.1),
// per-material reflectance maps (Sec. 5.2), or the projective baselines.
enum class SynthesisMethod { kGuided, kReflectanceMap, kProjective, kProjectiveInpaint };
template <>
struct EnumNames<SynthesisMethod> {
  static constexpr std::array<std::pair<SynthesisMethod, const char*>, 4> kTable{
      {{SynthesisMethod::kGuided, "guided"}, {SynthesisMethod::kReflectanceMap, "reflectance-map"},
       {SynthesisMethod::kProjective, "projective"}, {SynthesisMethod::kProjectiveInpaint, "projective-inpaint"}}};
};

struct SynthesisOptions : Checkable<SynthesisOptions> {
  SynthesisMethod method = SynthesisMethod::kGuided;  // guided | reflectance-map | projective | projective-inpaint
  int resolution = 512;           // working resolution (longest side) of the synthesis
  GuidedOptions guided;
  ReflectanceMapOptions reflectance_map;
  double inpaint_radius = 5.0;    // cv::inpaint radius for projective-inpaint
  std::vector<OptionError> Errors() const;
};

}  // namespace viewaug
