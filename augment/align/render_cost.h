// The render-and-compare cost of the fine, flip and per-part stages (align.h's header comment:
// Sec. 4.2.2's luminance and mask HOG distances, the box ring, the mask IoU, and the pixels of
// occluded and truncated objects that take part in no term). Internal to augment/align.
#pragma once

#include <memory>
#include <optional>
#include <utility>
#include <vector>

#include <opencv2/core.hpp>

#include "augment/align/align.h"
#include "augment/align/features.h"
#include "augment/render/gbuffer.h"
#include "augment/render/scene.h"
#include "core/camera.h"
#include "detectors/features/fhog.h"

namespace viewaug::align_internal {

// The photo camera restricted to `window` and resampled to w x h pixels.
Camera WindowCamera(const Camera& photo, const PixelBox& window, int w, int h);

// The pixels of a w x h render by `camera` whose centre rays can meet the box `b` (world):
// the bounding rectangle of its 8 projected corners, grown by a pixel, clipped to the image
// (empty when b is empty or lies outside). nullopt when a corner is not in front of the camera
// (the projection is unbounded: the caller renders everything).
std::optional<cv::Rect> ScreenRect(const Camera& camera, const BoundingBox& b);

// Squared FHOG distance weighted per cell (w: rows * cols weights in [0, 1]), divided by the
// weighted number of values; 0 when every weight is 0.
double WeightedMeanSquaredDistance(const FhogMap& a, const FhogMap& b, const std::vector<double>& w);

// Cost of a render against the query features (Sec. 4.2.2: luminance + mask HOG distance,
// equal weights; see align.h and AlignCostOptions). Pixels marked in `ignore` (the query's
// exclude mask and, beyond truncated box sides, the outside of the photo) take part in no term.
struct RenderCost {
  const RenderScene* scene = nullptr;
  PixelBox window;
  HogGrid grid;
  int cell = 8;
  FhogMap q_lum, q_mask;
  double w_lum = 1, w_mask = 1;  // 1 / E per term when normalising, else 1
  double w_iou = 0;
  double w_border = 0;
  double w_box = 0;              // weight of 1 - IoU(the visible silhouette's bounding box, the box)
  double min_box_iou = 0;        // below it a render is no hypothesis (kUnseenCost)
  cv::Mat q_cover;               // CV_8U 0/1 query mask at the render's resolution (w_iou > 0)
  BoxSides truncated;            // ring sides not counted
  cv::Mat ignore;                // CV_8U 0/1 at the render's resolution; empty = nothing ignored
  std::vector<double> cell_w;    // FHOG cell weights (empty = all 1, the unweighted distance)
  RenderOptions ro;

  int Width() const { return (grid.cols + 2) * cell; }
  int Height() const { return (grid.rows + 2) * cell; }

  // exclude: CV_8U photo-size or empty; trunc: the box sides on the photo border.
  void Init(const cv::Mat& qlum, const cv::Mat& qmask_img, const PixelBox& qbox, const AlignCostOptions& co,
            const cv::Mat& exclude, const BoxSides& trunc);
  // Mean squared FHOG distance, weighted by cell_w when set.
  double Distance(const FhogMap& a, const FhogMap& b) const;
  // The cost of the scene seen by photo_cam (photo size), rendered in the window; kUnseenCost
  // when the counted silhouette's bounding box meets the box with an IoU below min_box_iou, or
  // not at all (AlignCostOptions::min_box_iou).
  double operator()(const Camera& photo_cam) const;
  // The window render that operator() scores (its camera: WindowCamera(photo_cam, window,
  // Width(), Height())), and the cost of such a render (of this scene, camera and ro).
  GBuffer RenderWindow(const Camera& photo_cam) const;
  double Evaluate(const GBuffer& g) const;
  // IoU of the bounding box of mask's counted (not ignored) pixels (mask: the render's size)
  // with the box, which the window maps to [cell, w - cell) x [cell, h - cell); 0 when none.
  double BoxIoU(const cv::Mat& mask) const;
  // Far above what a render in place costs (2 to 6 on the viewbench sets with the default
  // weights), and finite, so that the annealing's acceptance test and temperature stay defined.
  static constexpr double kUnseenCost = 1e3;
};

// The cost of moves of one part at a time (the per-part stage) on incremental renders. A move of
// part j changes only the pixels whose rays meet j's bounds before or after it (the cost's renders
// have no AO, shadows, ground or supersampling), so each move re-renders just those tiles of the
// unmoved state's window render (RenderRegion), which equal a full render's bit for bit:
// operator() returns exactly cost(photo_cam). Requires cost's render options as SetUpCost makes
// them (checked) and cost.scene outliving this.
class PartMoveCost {
 public:
  PartMoveCost(const RenderCost& cost, const Camera& photo_cam);
  // Starts the moves of `part` from the scene's current transforms, rendered in full when
  // `changed` (they differ from the previous Begin's) or on the first call.
  void Begin(int part, bool changed);
  // The cost of the scene's current transforms, which differ from Begin's in `part` only.
  double operator()();

 private:
  const RenderCost& cost_;
  Camera photo_cam_, window_cam_;
  std::shared_ptr<const EnvironmentLight> env_;
  GBuffer base_, scratch_;  // the unmoved state's render; base_ plus the last move's tiles
  bool have_base_ = false;
  int part_ = -1;
  std::optional<cv::Rect> before_;  // part_'s screen rectangle in the unmoved state
  cv::Rect dirty_;                  // where scratch_ differs from base_
  // (base_ plane, scratch_ plane) of every plane rendered, set with base_.
  std::vector<std::pair<const cv::Mat*, cv::Mat*>> planes_;
};

}  // namespace viewaug::align_internal
