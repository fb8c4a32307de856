// Helpers shared by the synthesis methods (not a public API).
#pragma once

#include <opencv2/core.hpp>

#include "augment/render/flow.h"
#include "augment/render/gbuffer.h"
#include "augment/synth/synth.h"

namespace viewaug::synth_internal {

// Renders the model for camera `cam` with input.render, forcing photo = false and the given
// background sphere / shading switches.
GBuffer RenderGuide(const SynthesisInput& input, const Camera& cam, bool background_sphere,
                    bool shade, int ao_samples);

// Throws LogicError unless input.Check().
void RequireValid(const SynthesisInput& input);

// 255 where m != 0.
cv::Mat To255(const cv::Mat& m);

// Object pixels of the target seen in the photo: target.mask & flow.visible, as 0/255.
cv::Mat VisibleObject(const GBuffer& target, const Flow& flow);

}  // namespace viewaug::synth_internal
