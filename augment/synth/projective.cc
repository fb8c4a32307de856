#include "augment/synth/projective.h"

#include <cmath>

#include <opencv2/imgproc.hpp>
#include <opencv2/photo.hpp>

#include "augment/render/flow.h"
#include "augment/synth/internal.h"
#include "core/color.h"
#include "core/error.h"

namespace viewaug {

namespace {

// Projective texturing; *hidden = 255 where a target pixel has no source (flow undefined).
SynthesisResult Project(const SynthesisInput& input, cv::Mat* hidden_out) {
  synth_internal::RequireValid(input);
  const GBuffer gs = synth_internal::RenderGuide(input, input.source, true, false, 0);
  const GBuffer gt = synth_internal::RenderGuide(input, input.target, true, false, 0);
  const Flow flow = ComputeFlow(gt, gs, input.source, FlowOptions{0.01, true});
  // cv::remap samples at integer-centred coordinates: pixel centre (i + 0.5) is index i.
  cv::Mat map(flow.source_xy.size(), CV_32FC2);
  for (int y = 0; y < map.rows; ++y)
    for (int x = 0; x < map.cols; ++x) {
      const cv::Vec2f s = flow.source_xy.at<cv::Vec2f>(y, x);
      map.at<cv::Vec2f>(y, x) = flow.visible.at<uint8_t>(y, x) ? cv::Vec2f(s[0] - 0.5f, s[1] - 0.5f)
                                                               : cv::Vec2f(-1e6f, -1e6f);
    }
  // Interpolate in linear RGB, as the other methods average.
  const cv::Mat f1 = BgrToLinearRgb(input.photo);
  cv::Mat f2;
  cv::remap(f1, f2, map, cv::noArray(), cv::INTER_LINEAR, cv::BORDER_REPLICATE);
  cv::Mat hidden;
  cv::compare(flow.visible, 0, hidden, cv::CMP_EQ);
  f2.setTo(cv::Scalar(0, 0, 0), hidden);
  SynthesisResult r;
  r.image = LinearRgbToBgr(f2);
  r.mask = synth_internal::To255(gt.mask);
  r.visible = synth_internal::VisibleObject(gt, flow);
  if (hidden_out) *hidden_out = hidden;
  return r;
}

}  // namespace

SynthesisResult ProjectiveTexturing(const SynthesisInput& input) { return Project(input, nullptr); }

SynthesisResult ProjectiveInpaint(const SynthesisInput& input, double inpaint_radius) {
  VA_CHECK(inpaint_radius > 0 && std::isfinite(inpaint_radius), "inpaint radius must be > 0");
  cv::Mat hidden_any;
  SynthesisResult r = Project(input, &hidden_any);
  // Every pixel without a source (object or background) is a hole, so that the black of the
  // disoccluded background does not bleed into the object; only object pixels are kept.
  cv::Mat hidden_object;
  cv::bitwise_and(r.mask, ~r.visible, hidden_object);
  if (cv::countNonZero(hidden_object) > 0) {
    cv::Mat out;
    cv::inpaint(r.image, hidden_any, out, inpaint_radius, cv::INPAINT_TELEA);
    out.copyTo(r.image, hidden_object);
  }
  return r;
}

}  // namespace viewaug
