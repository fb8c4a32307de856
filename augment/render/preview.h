// 8-bit previews of G-buffer planes (BGR, for cv::imwrite / WriteImage) and compositing.
#pragma once

#include <opencv2/core.hpp>

#include "augment/render/gbuffer.h"
#include "core/color.h"  // LinearToSrgb, SrgbToLinear

namespace viewaug {

// Normals n -> (n + 1) / 2 as colour (x red, y green, z blue); black where n = 0.
cv::Mat NormalsPreview(const cv::Mat& normal);
// Mask: 255 where mask != 0.
cv::Mat MaskPreview(const cv::Mat& mask);
// Radiance (linear RGB, premultiplied) -> sRGB BGR 8-bit over `background` (linear, RGB) using
// alpha: L * exposure + (1 - alpha) * background, clamped. exposure <= 0 = automatic (the 99th
// percentile of the covered pixels' max channel maps to 0.9).
cv::Mat RadiancePreview(const GBuffer& g, double exposure = 0.0,
                        const cv::Vec3f& background = cv::Vec3f(0, 0, 0));
// Material ids -> distinct colours (hash); black for -1.
cv::Mat IdPreview(const cv::Mat& ids);

// Photo-mode compositing: out = L + (1 - alpha) * photo * (1 - shadow_strength * shadow), with
// `photo` an 8-bit BGR image of the G-buffer's size (sRGB-decoded to linear, composited, then
// re-encoded). Returns 8-bit BGR.
cv::Mat CompositeOverPhoto(const GBuffer& g, const cv::Mat& photo_bgr, double exposure = 1.0,
                           double shadow_strength = 0.8);

}  // namespace viewaug
