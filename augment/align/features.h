// HOG representations of an object for 2D-to-3D alignment (paper Sec. 4.1 "Rendering": "every
// image is converted into a HOG representation based on the contained object's bounding box
// ... approximately 150 cells"; the binary mask is stored "in a HOG representation in the same
// way").
//
// A box of w x h pixels gets a grid of `cols x rows` cells (ChooseGrid: cols * rows ~ cells,
// cols / rows ~ w / h). The feature window is the box grown by one cell on each side (FHOG drops
// the outer ring of cells, which lack a full normalisation neighbourhood), resampled to
// (cols + 2) x (rows + 2) cells of `cell_size` pixels; its FHOG is then exactly rows x cols cells
// covering the box. Luminance images are 0..255 grey; masks are 0 / 255.
#pragma once

#include <opencv2/core.hpp>

#include "detectors/features/fhog.h"

namespace viewaug {

struct HogGrid {
  int rows = 0, cols = 0;
  bool operator==(const HogGrid& o) const { return rows == o.rows && cols == o.cols; }
  bool operator<(const HogGrid& o) const { return cols != o.cols ? cols < o.cols : rows < o.rows; }
};

// Box in continuous pixel coordinates, 0-based: x in [x0, x0 + w).
struct PixelBox {
  double x0 = 0, y0 = 0, w = 0, h = 0;
  double cx() const { return x0 + 0.5 * w; }
  double cy() const { return y0 + 0.5 * h; }
};

// Requires w, h > 0, cells >= 1. Ensures 2 <= rows, cols <= max_side.
HogGrid ChooseGrid(double w, double h, int cells, int max_side);

// The feature window of `box` for `grid` (box grown by one cell per side).
PixelBox FeatureWindow(const PixelBox& box, const HogGrid& grid);

// Samples `window` of `image` (CV_32FC1) into a (cols + 2) cell_size x (rows + 2) cell_size
// image by bilinear interpolation (border pixels replicated outside the image).
cv::Mat SampleWindow(const cv::Mat& image, const PixelBox& window, const HogGrid& grid,
                     int cell_size);

// FHOG (rows x cols) of `box` in `image` (CV_32FC1 0..255), as described above.
FhogMap BoxFeatures(const cv::Mat& image, const PixelBox& box, const HogGrid& grid, int cell_size);

// Grey 0..255 CV_32FC1 of a BGR 8-bit photo.
cv::Mat PhotoLuminance(const cv::Mat& bgr);
// Grey 0..255 CV_32FC1 of a render's premultiplied linear radiance (CV_32FC3 RGB) over black:
// luminance (Rec. 709 weights), exposed so the mean over `mask` is 0.35, sRGB-encoded.
cv::Mat RenderLuminance(const cv::Mat& radiance, const cv::Mat& mask);
// 0 / 255 CV_32FC1 of a CV_8U mask (non-zero = object).
cv::Mat MaskImage(const cv::Mat& mask);
// Tight box of the non-zero pixels of a CV_8U mask; w = 0 when empty.
PixelBox MaskBox(const cv::Mat& mask);

// Squared L2 distance of two maps of the same size, divided by the number of values.
double MeanSquaredDistance(const FhogMap& a, const FhogMap& b);

}  // namespace viewaug
