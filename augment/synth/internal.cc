#include "augment/synth/internal.h"

#include <cmath>

#include "core/error.h"

namespace viewaug {

bool SynthesisInput::Check(std::string* why) const {
  auto fail = [&](const std::string& m) {
    if (why) *why = m;
    return false;
  };
  if (!scene) return fail("scene: missing");
  if (photo.empty() || photo.type() != CV_8UC3) return fail("photo: must be a non-empty 8-bit BGR image");
  if (source.width != photo.cols || source.height != photo.rows)
    return fail(Str("photo: its size ", photo.cols, "x", photo.rows, " differs from the source camera's ",
                    source.width, "x", source.height));
  if (target.width <= 0 || target.height <= 0) return fail("target: camera has no pixels");
  if (!std::isfinite(disocclude_object)) return fail("disocclude_object: not a finite number");
  RenderOptions r = render;
  r.photo = false;
  std::string w;
  if (!r.Check(&w)) return fail("render: " + w);
  if (why) why->clear();
  return true;
}

namespace synth_internal {

void RequireValid(const SynthesisInput& input) {
  std::string why;
  VA_CHECK(input.Check(&why), why);
}

GBuffer RenderGuide(const SynthesisInput& input, const Camera& cam, bool background_sphere,
                    bool shade, int ao_samples) {
  RenderOptions o = input.render;
  o.photo = false;
  o.background_sphere = background_sphere;
  o.shade = shade;
  o.ao_samples = ao_samples;
  return Render(*input.scene, cam, o);
}

cv::Mat To255(const cv::Mat& m) {
  cv::Mat out;
  cv::compare(m, 0, out, cv::CMP_NE);
  return out;
}

cv::Mat VisibleObject(const GBuffer& target, const Flow& flow) {
  cv::Mat out = cv::Mat::zeros(target.height(), target.width(), CV_8U);
  for (int y = 0; y < out.rows; ++y)
    for (int x = 0; x < out.cols; ++x)
      if (target.mask.at<uint8_t>(y, x) && flow.visible.at<uint8_t>(y, x)) out.at<uint8_t>(y, x) = 255;
  return out;
}

}  // namespace synth_internal
}  // namespace viewaug
