// Flow and sampling quality between a source view V (the photo's) and a target view V'
// (Rematas et al. 2016, Sec. 3.1).
//
// Flow: for each target pixel x with a defined surface point p(x) (target G-buffer), the
// continuous source pixel coordinates rho(V p(x)) where that point is seen in the source image
// (pixel centres at +0.5), or NaN where it is not seen: outside the source image, behind the
// source camera, or occluded there. Occlusion is the paper's z-buffer test: the point is visible
// in V when the source G-buffer's first surface at the pixel containing rho(V p) is the same
// triangle, or its depth agrees with the projected depth within epsilon * depth.
// The paper's w(x) is the displacement x -> source_xy(x) (use Displacement()).
//
// Sampling quality of source pixels (our reading of the paper's q): q(x) = max(0, n(x) . v(x)),
// v the unit direction from p(x) to the source camera centre, for pixels whose surface point
// is defined (the G-buffer holds by construction only surfaces visible in V, so the z-buffer
// condition of the formula is what selects them), and 0 elsewhere: it is 1 for surfaces facing
// the camera and falls to 0 at grazing angles, where a pixel covers a large, smeared area.
#pragma once

#include <opencv2/core.hpp>

#include "augment/render/gbuffer.h"
#include "core/camera.h"

namespace viewaug {

struct FlowOptions {
  // Relative depth tolerance of the visibility test (paper's epsilon), fraction of the depth.
  double epsilon = 0.01;
  // Whether target pixels on the background sphere (mask 0, p defined) get a flow too.
  bool include_background = true;
  bool Check(std::string* why) const;
};

struct Flow {
  cv::Mat source_xy;  // CV_32FC2 continuous source pixel coordinates, NaN where not seen
  cv::Mat visible;    // CV_8U 1 where source_xy is defined
  // w(x) = source_xy(x) - (x + 0.5, y + 0.5) as CV_32FC2 (NaN where undefined).
  cv::Mat Displacement() const;
};

// The target planes ComputeFlow reads besides the mask (of the source: triangle and depth).
constexpr uint32_t kFlowTargetPlanes = kPlanePosition | kPlaneTriangle;

// Requires: source.camera has source_cam's size; target and source rendered from the same
// scene transforms; the target's kFlowTargetPlanes. Ensures: Flow planes have the target's size.
Flow ComputeFlow(const GBuffer& target, const GBuffer& source, const Camera& source_cam,
                 const FlowOptions& options = {});

// q per source pixel (CV_32F in [0, 1]), as above.
cv::Mat SamplingQuality(const GBuffer& source, const Camera& source_cam);

}  // namespace viewaug
