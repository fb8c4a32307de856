// Cues that separate alignment hypotheses whose silhouettes (and luminance HOG) nearly agree:
// above all a car seen from the side and the same car turned by 180 degrees (front and rear
// swapped), which the fine cost cannot tell apart (issue 22).
#pragma once

#include <Eigen/Core>
#include <opencv2/core.hpp>

#include "augment/align/features.h"
#include "core/camera.h"

namespace viewaug {

// The camera that sees the object turned by `degrees` about the vertical (+Z) axis through
// `centre` (object frame after the stretch, e.g. the stretched box centre): for 180, the
// front/rear-swapped hypothesis of `camera`. The stretch (diagonal) commutes with that turn.
Camera TurnedCamera(const Camera& camera, const Eigen::Vector3d& centre, double degrees = 180.0);

// `window` of a BGR 8-bit photo resampled to w x h pixels (bilinear, border replicated; the
// same sampling as SampleWindow), CV_32FC3 BGR 0..255.
cv::Mat SampleWindowColour(const cv::Mat& bgr, const PixelBox& window, int w, int h);

struct AppearanceWeights {
  double chroma = 1.0;     // weight of the two opponent chromaticities
  double luminance = 1.0;  // weight of the standardised luminance
};

// Distance between a render's appearance and the photo's over the pixels `valid` (CV_8U,
// non-zero; photo_window's size), in square cells of `cell` pixels. Per pixel: opponent
// chromaticities (R - G) / S and (R + G - 2B) / (2S), S = R + G + B + 0.1 (so that dark pixels carry
// little chroma), and luminance, the
// render's radiance (linear RGB, premultiplied) exposed to a mean luminance of 0.35 and
// sRGB-encoded like RenderLuminance. Each image's features are centred on their mean over the
// valid pixels (a CAD model's paint and the photo's exposure differ; what is left is where
// lights, windows and dark parts lie), luminance also divided by its standard deviation. Then
// sum over cells of n_c * (chroma * |d chroma_c|^2 + luminance * d lum_c^2) / sum n_c, with
// d = the difference of the cell means and n_c the cell's valid pixels. 0 without valid pixels.
double AppearanceDistance(const cv::Mat& photo_window, const cv::Mat& radiance, const cv::Mat& valid, int cell,
                          const AppearanceWeights& weights);

}  // namespace viewaug
