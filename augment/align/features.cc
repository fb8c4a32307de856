#include "augment/align/features.h"

#include <algorithm>
#include <cmath>

#include <opencv2/imgproc.hpp>

#include "core/color.h"
#include "core/error.h"

namespace viewaug {

HogGrid ChooseGrid(double w, double h, int cells, int max_side) {
  VA_CHECK(w > 0 && h > 0 && cells >= 1 && max_side >= 2);
  const double aspect = w / h;
  HogGrid g;
  g.cols = std::clamp(static_cast<int>(std::lround(std::sqrt(cells * aspect))), 2, max_side);
  g.rows = std::clamp(static_cast<int>(std::lround(std::sqrt(cells / aspect))), 2, max_side);
  return g;
}

PixelBox FeatureWindow(const PixelBox& box, const HogGrid& grid) {
  const double cw = box.w / grid.cols, ch = box.h / grid.rows;
  return {box.x0 - cw, box.y0 - ch, box.w + 2 * cw, box.h + 2 * ch};
}

cv::Mat SampleWindow(const cv::Mat& image, const PixelBox& window, const HogGrid& grid,
                     int cell_size) {
  VA_CHECK(image.type() == CV_32FC1);
  const int W = (grid.cols + 2) * cell_size, H = (grid.rows + 2) * cell_size;
  const double sx = window.w / W, sy = window.h / H;
  // dst pixel centre (u + .5) maps to window.x0 + (u + .5) sx, in pixel-centre coordinates - .5.
  cv::Mat M = (cv::Mat_<double>(2, 3) << sx, 0, window.x0 + 0.5 * sx - 0.5, 0, sy,
               window.y0 + 0.5 * sy - 0.5);
  cv::Mat out;
  // Area-like prefilter when shrinking a lot, so HOG sees the same band for any box size.
  const double shrink = std::min(1.0 / sx, 1.0 / sy);
  if (shrink < 0.5) {
    cv::Mat small;
    const double f = std::clamp(2.0 * shrink, 0.05, 1.0);
    cv::resize(image, small, cv::Size(), f, f, cv::INTER_AREA);
    const double fx = static_cast<double>(small.cols) / image.cols;
    const double fy = static_cast<double>(small.rows) / image.rows;
    M = (cv::Mat_<double>(2, 3) << sx * fx, 0, (window.x0 + 0.5 * sx) * fx - 0.5, 0, sy * fy,
         (window.y0 + 0.5 * sy) * fy - 0.5);
    cv::warpAffine(small, out, M, cv::Size(W, H), cv::INTER_LINEAR | cv::WARP_INVERSE_MAP,
                   cv::BORDER_REPLICATE);
  } else {
    cv::warpAffine(image, out, M, cv::Size(W, H), cv::INTER_LINEAR | cv::WARP_INVERSE_MAP,
                   cv::BORDER_REPLICATE);
  }
  return out;
}

FhogMap BoxFeatures(const cv::Mat& image, const PixelBox& box, const HogGrid& grid, int cell_size) {
  FhogMap m = ComputeFhog(SampleWindow(image, FeatureWindow(box, grid), grid, cell_size), cell_size);
  VA_CHECK(m.rows == grid.rows && m.cols == grid.cols);
  return m;
}

cv::Mat PhotoLuminance(const cv::Mat& bgr) {
  cv::Mat gray, f;
  if (bgr.channels() == 3)
    cv::cvtColor(bgr, gray, cv::COLOR_BGR2GRAY);
  else
    gray = bgr;
  gray.convertTo(f, CV_32F);
  return f;
}

cv::Mat RenderLuminance(const cv::Mat& radiance, const cv::Mat& mask) {
  VA_CHECK(radiance.type() == CV_32FC3 && mask.type() == CV_8UC1);
  cv::Mat y(radiance.size(), CV_32FC1);
  double sum = 0;
  int64_t n = 0;
  for (int r = 0; r < radiance.rows; ++r) {
    const cv::Vec3f* L = radiance.ptr<cv::Vec3f>(r);
    const uint8_t* m = mask.ptr<uint8_t>(r);
    float* o = y.ptr<float>(r);
    for (int c = 0; c < radiance.cols; ++c) {
      o[c] = 0.2126f * L[c][0] + 0.7152f * L[c][1] + 0.0722f * L[c][2];
      if (m[c]) {
        sum += o[c];
        ++n;
      }
    }
  }
  const double gain = (n > 0 && sum > 0) ? 0.35 * n / sum : 1.0;
  for (int r = 0; r < y.rows; ++r) {
    float* o = y.ptr<float>(r);
    for (int c = 0; c < y.cols; ++c)
      o[c] = 255.0f * static_cast<float>(LinearToSrgb(std::clamp(o[c] * gain, 0.0, 1.0)));
  }
  return y;
}

cv::Mat MaskImage(const cv::Mat& mask) {
  VA_CHECK(mask.type() == CV_8UC1);
  cv::Mat f;
  cv::Mat bin = mask != 0;  // 0 / 255
  bin.convertTo(f, CV_32F);
  return f;
}

PixelBox MaskBox(const cv::Mat& mask) {
  VA_CHECK(mask.type() == CV_8UC1);
  std::vector<cv::Point> pts;
  cv::findNonZero(mask, pts);
  if (pts.empty()) return {};
  const cv::Rect r = cv::boundingRect(pts);
  return {static_cast<double>(r.x), static_cast<double>(r.y), static_cast<double>(r.width),
          static_cast<double>(r.height)};
}

double MeanSquaredDistance(const FhogMap& a, const FhogMap& b) {
  VA_CHECK(a.rows == b.rows && a.cols == b.cols && a.channels == b.channels);
  double s = 0;
  for (size_t i = 0; i < a.data.size(); ++i) {
    const double d = static_cast<double>(a.data[i]) - b.data[i];
    s += d * d;
  }
  return a.data.empty() ? 0.0 : s / a.data.size();
}

}  // namespace viewaug
