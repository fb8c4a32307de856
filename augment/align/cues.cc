#include "augment/align/cues.h"

#include <algorithm>
#include <array>
#include <cmath>
#include <vector>

#include <Eigen/Geometry>
#include <opencv2/imgproc.hpp>

#include "core/color.h"
#include "core/error.h"

namespace viewaug {

Camera TurnedCamera(const Camera& camera, const Eigen::Vector3d& centre, double degrees) {
  // x_cam = R (Rz (X - c) + c) + t = (R Rz) X + R (c - Rz c) + t.
  const Eigen::Matrix3d Rz = Eigen::AngleAxisd(degrees * M_PI / 180.0, Eigen::Vector3d::UnitZ()).toRotationMatrix();
  Camera c = camera;
  c.R = camera.R * Rz;
  c.t = camera.t + camera.R * (centre - Rz * centre);
  return c;
}

namespace {

// Bilinear resampling of `window` to w x h pixel centres, border replicated.
cv::Mat Resample(const cv::Mat& f, const PixelBox& window, int w, int h) {
  const double sx = window.w / w, sy = window.h / h;
  cv::Mat M = (cv::Mat_<double>(2, 3) << sx, 0, window.x0 + 0.5 * sx - 0.5, 0, sy, window.y0 + 0.5 * sy - 0.5);
  cv::Mat out;
  cv::warpAffine(f, out, M, cv::Size(w, h), cv::INTER_LINEAR | cv::WARP_INVERSE_MAP, cv::BORDER_REPLICATE);
  return out;
}

}  // namespace

cv::Mat SampleWindowColour(const cv::Mat& bgr, const PixelBox& window, int w, int h) {
  VA_CHECK(bgr.type() == CV_8UC3 && w > 0 && h > 0);
  cv::Mat f;
  bgr.convertTo(f, CV_32F);
  return Resample(f, window, w, h);
}

cv::Mat SampleWindowGray(const cv::Mat& image, const PixelBox& window, int w, int h) {
  VA_CHECK(image.type() == CV_32F && w > 0 && h > 0);
  return Resample(image, window, w, h);
}

cv::Mat WindowCover(const cv::Mat& mask_img, const PixelBox& window, int w, int h, const cv::Mat& ignore) {
  cv::Mat cover = SampleWindowGray(mask_img, window, w, h) > 127.0f;
  if (!ignore.empty()) {
    cv::Mat ig;
    cv::resize(ignore, ig, cover.size(), 0, 0, cv::INTER_NEAREST);
    cover.setTo(0, ig);
  }
  return cover;
}

EndRedness MeasureEndRedness(const cv::Mat& photo_window, const cv::Mat& position, const cv::Mat& valid,
                             double y_front, double y_rear) {
  VA_CHECK(photo_window.type() == CV_32FC3 && position.type() == CV_32FC3 && valid.type() == CV_8UC1 &&
           photo_window.size() == valid.size() && position.size() == valid.size() && y_front < y_rear);
  std::vector<double> rear, front, all;
  for (int y = 0; y < valid.rows; ++y)
    for (int x = 0; x < valid.cols; ++x) {
      if (!valid.at<uint8_t>(y, x)) continue;
      const cv::Vec3f p = photo_window.at<cv::Vec3f>(y, x);  // B, G, R
      const double red =
          std::max(0.0, static_cast<double>(p[2] - std::max(p[0], p[1]) - std::abs(p[1] - p[0])) / std::max(p[2], 60.0f));
      all.push_back(red);
      const float wy = position.at<cv::Vec3f>(y, x)[1];
      if (wy > y_rear) rear.push_back(red);
      else if (wy < y_front) front.push_back(red);
    }
  auto mean = [](const std::vector<double>& v) {
    double s = 0;
    for (double x : v) s += x;
    return v.empty() ? 0.0 : s / static_cast<double>(v.size());
  };
  EndRedness e;
  e.rear_pixels = static_cast<int>(rear.size());
  e.front_pixels = static_cast<int>(front.size());
  e.pixels = static_cast<int>(all.size());
  e.rear = mean(rear);
  e.front = mean(front);
  if (!all.empty()) {  // the upper quartile: the lower order statistic floor(0.75 (n - 1))
    const auto k = all.begin() + static_cast<std::ptrdiff_t>(3 * (all.size() - 1) / 4);
    std::nth_element(all.begin(), k, all.end());
    e.body = *k;
  }
  auto lit = [&](const std::vector<double>& v) {
    size_t n = 0;
    for (double x : v) n += x > e.body + EndRedness::kLit;
    return v.empty() ? 0.0 : static_cast<double>(n) / static_cast<double>(v.size());
  };
  e.rear_lit = lit(rear);
  e.front_lit = lit(front);
  return e;
}

EndRedness RedRearEnds(RenderScene& scene, const Camera& window_camera, const Eigen::Vector3d& scale,
                       const RenderOptions& ro, const cv::Mat& photo_window, const cv::Mat& cover,
                       double end_fraction) {
  VA_CHECK(end_fraction > 0 && end_fraction < 0.5);
  SceneTransforms tr;
  tr.scale = scale;
  scene.SetTransforms(tr);
  RenderOptions o = ro;
  o.geometry = true;
  o.planes = kPlanePosition;  // and the mask: all that is read below
  o.shade = false;
  const GBuffer g = Render(scene, window_camera, o);
  const BoundingBox b = scene.mesh().Bounds();
  const double len = b.max.y() - b.min.y();
  return MeasureEndRedness(photo_window, g.position, g.mask & cover, (b.min.y() + end_fraction * len) * scale.y(),
                           (b.max.y() - end_fraction * len) * scale.y());
}

namespace {

// Per-pixel features (o1, o2, luminance) of 0..1 sRGB-like r, g, b.
std::array<double, 3> Features(double r, double g, double b) {
  const double s = r + g + b + 0.1;  // dark pixels (tyres, windows) have unstable chroma
  return {(r - g) / s, (r + g - 2 * b) / (2 * s), 0.2126 * r + 0.7152 * g + 0.0722 * b};
}

// Cell means of the features over valid pixels, centred (and luminance standardised).
struct CellMeans {
  std::vector<std::array<double, 3>> mean;
  std::vector<double> n;
};

CellMeans Cells(const std::vector<std::array<double, 3>>& f, const cv::Mat& valid, int cell) {
  const int W = valid.cols, H = valid.rows;
  const int cw = (W + cell - 1) / cell, ch = (H + cell - 1) / cell;
  CellMeans out;
  out.mean.assign(static_cast<size_t>(cw) * ch, {0, 0, 0});
  out.n.assign(out.mean.size(), 0);
  std::array<double, 3> sum{0, 0, 0};
  double sum_l2 = 0, total = 0;
  for (int y = 0; y < H; ++y)
    for (int x = 0; x < W; ++x) {
      if (!valid.at<uint8_t>(y, x)) continue;
      const auto& v = f[static_cast<size_t>(y) * W + x];
      const size_t c = static_cast<size_t>(y / cell) * cw + x / cell;
      for (int k = 0; k < 3; ++k) out.mean[c][k] += v[k], sum[k] += v[k];
      sum_l2 += v[2] * v[2];
      out.n[c] += 1;
      total += 1;
    }
  if (total == 0) return out;
  const std::array<double, 3> mu{sum[0] / total, sum[1] / total, sum[2] / total};
  const double sd = std::sqrt(std::max(sum_l2 / total - mu[2] * mu[2], 1e-8));
  for (size_t c = 0; c < out.n.size(); ++c) {
    if (out.n[c] == 0) continue;
    for (int k = 0; k < 3; ++k) out.mean[c][k] = out.mean[c][k] / out.n[c] - mu[k];
    out.mean[c][2] /= sd;
  }
  return out;
}

}  // namespace

double AppearanceDistance(const cv::Mat& photo_window, const cv::Mat& radiance, const cv::Mat& valid, int cell,
                          const AppearanceWeights& weights) {
  VA_CHECK(photo_window.type() == CV_32FC3 && radiance.type() == CV_32FC3 && valid.type() == CV_8UC1 &&
           photo_window.size() == valid.size() && radiance.size() == valid.size() && cell >= 1);
  const int W = valid.cols, H = valid.rows;
  std::vector<std::array<double, 3>> fp(static_cast<size_t>(W) * H), fr(fp.size());
  // The render's exposure: mean luminance 0.35 over the valid pixels (RenderLuminance does it
  // over the whole mask).
  double lum = 0, n = 0;
  for (int y = 0; y < H; ++y)
    for (int x = 0; x < W; ++x)
      if (valid.at<uint8_t>(y, x)) {
        const cv::Vec3f L = radiance.at<cv::Vec3f>(y, x);
        lum += 0.2126 * L[0] + 0.7152 * L[1] + 0.0722 * L[2];
        n += 1;
      }
  if (n == 0) return 0.0;
  const double gain = lum > 0 ? 0.35 * n / lum : 1.0;
  for (int y = 0; y < H; ++y)
    for (int x = 0; x < W; ++x) {
      const size_t i = static_cast<size_t>(y) * W + x;
      const cv::Vec3f p = photo_window.at<cv::Vec3f>(y, x);
      fp[i] = Features(p[2] / 255.0, p[1] / 255.0, p[0] / 255.0);
      const cv::Vec3f L = radiance.at<cv::Vec3f>(y, x);
      auto enc = [&](float v) { return static_cast<double>(LinearToSrgb(static_cast<float>(std::clamp(v * gain, 0.0, 1.0)))); };
      fr[i] = Features(enc(L[0]), enc(L[1]), enc(L[2]));
    }
  const CellMeans a = Cells(fp, valid, cell), b = Cells(fr, valid, cell);
  double s = 0, t = 0;
  for (size_t c = 0; c < a.n.size(); ++c) {
    if (a.n[c] == 0) continue;
    const double d0 = a.mean[c][0] - b.mean[c][0], d1 = a.mean[c][1] - b.mean[c][1], d2 = a.mean[c][2] - b.mean[c][2];
    s += a.n[c] * (weights.chroma * (d0 * d0 + d1 * d1) + weights.luminance * d2 * d2);
    t += a.n[c];
  }
  return t > 0 ? s / t : 0.0;
}

}  // namespace viewaug
