// Cues that separate alignment hypotheses whose silhouettes (and luminance HOG) nearly agree:
// above all a car seen from the side and the same car turned by 180 degrees (front and rear
// swapped), which the fine cost cannot tell apart (issue 22).
#pragma once

#include <Eigen/Core>
#include <opencv2/core.hpp>

#include "augment/align/features.h"
#include "augment/render/gbuffer.h"
#include "augment/render/scene.h"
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

// `window` of a single-channel CV_32F image (e.g. MaskImage) resampled to w x h pixels, with
// SampleWindowColour's sampling.
cv::Mat SampleWindowGray(const cv::Mat& image, const PixelBox& window, int w, int h);

// The query mask over `window` at w x h (SampleWindowGray of MaskImage's 0/255 > 127), CV_8U
// 0/255, cleared where `ignore` (CV_8U, any size: resized nearest; empty = none) is set.
cv::Mat WindowCover(const cv::Mat& mask_img, const PixelBox& window, int w, int h, const cv::Mat& ignore);

// The red at each end of an object along its length axis (object frame +Y: a car's front at
// -Y, its rear at +Y; mesh.h). Per pixel, redness = max(0, R - max(G, B) - |G - B|) / max(R, 60)
// of the photo (0..255): the purity of a red hue, so that a rear light stays red when it is
// dark (viewbench photos: R 113 G 24 B 26, 0.75), orange and brown (R 120 G 60 B 40, 0.33) are
// less red, and the floor keeps dark noise (tyres, windows) from being red. Every car has red
// lights at its rear and none at its front.
struct EndRedness {
  double rear = 0, front = 0;          // mean redness over the valid pixels of each end
  double rear_lit = 0, front_lit = 0;  // share of each end's pixels redder than body + kLit
  // The upper quartile of the redness over every valid pixel: the paint's when it covers a
  // quarter of the view (windows, tyres and lights take the rest), so a red car has no light.
  double body = 0;
  int rear_pixels = 0, front_pixels = 0, pixels = 0;
  // A light is this much redder than the paint (a rear light, 0.75 on a grey car, is; amber
  // indicators, R 240 G 160 B 0, 0, and brown paint are not; on a red car nothing is).
  static constexpr double kLit = 0.4;
  // rear - front means; 0 when an end has no valid pixel (nothing to compare).
  double Contrast() const { return rear_pixels > 0 && front_pixels > 0 ? rear - front : 0.0; }
  // rear_lit - front_lit, an end with fewer than min_pixels counting 0: defined when only one
  // end is in view (a car seen from the front or the rear), and blind to the paint's colour.
  double LightContrast(int min_pixels) const {
    return (rear_pixels >= min_pixels ? rear_lit : 0.0) - (front_pixels >= min_pixels ? front_lit : 0.0);
  }
  // Whether an end LightContrast counts (min_pixels or more) has a lit pixel: when neither has,
  // the cue says nothing (and LightContrast is 0).
  bool AnyLit(int min_pixels) const {
    return (rear_pixels >= min_pixels && rear_lit > 0) || (front_pixels >= min_pixels && front_lit > 0);
  }
};
// photo_window: CV_32FC3 BGR 0..255; position: the G-buffer's world positions (CV_32FC3) of a
// render of the hypothesis over the same pixels; valid: CV_8U, non-zero where both the render
// and the query mask cover. A pixel whose surface point has world y > y_rear is the rear end,
// y < y_front the front end. Requires y_front < y_rear and equal sizes.
EndRedness MeasureEndRedness(const cv::Mat& photo_window, const cv::Mat& position, const cv::Mat& valid,
                             double y_front, double y_rear);

// EndRedness of one alignment hypothesis: `scene` with stretch `scale` (no part
// transforms) rendered through `window_camera` (photo_window's size) with geometry planes
// (`ro` otherwise), valid where the render's mask and `cover` (CV_8U) meet; the ends are the
// last `end_fraction` of the mesh's length (its bounds' y extent, stretched) at each end.
EndRedness RedRearEnds(RenderScene& scene, const Camera& window_camera, const Eigen::Vector3d& scale,
                       const RenderOptions& ro, const cv::Mat& photo_window, const cv::Mat& cover,
                       double end_fraction);

}  // namespace viewaug
