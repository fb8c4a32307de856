// Baselines of novel-view synthesis (Rematas et al. 2016, Sec. 3: "simply copying pixels along
// their flow results in the classic projective texturing", Debevec et al. 1998).
#pragma once

#include "augment/synth/synth.h"

namespace viewaug {

// Copies f1 along the flow (bilinear in the photo) for every target pixel whose surface point
// is seen in the photo, object and background sphere; disoccluded pixels are black. Uses the
// flow of renders with the background sphere (so the visible surroundings are copied too).
SynthesisResult ProjectiveTexturing(const SynthesisInput& input);

// ProjectiveTexturing, then cv::inpaint (Telea 2004) of the disoccluded object pixels with the
// given radius (pixels, > 0). Every pixel without a source (also on the background) is marked
// as a hole for cv::inpaint, so the black of the disoccluded background does not bleed into the
// object; only the object's holes are filled in the result (the background stays black).
SynthesisResult ProjectiveInpaint(const SynthesisInput& input, double inpaint_radius);

}  // namespace viewaug
