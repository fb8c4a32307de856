#include "augment/render/preview.h"

#include <algorithm>
#include <cmath>
#include <vector>

#include "core/error.h"
#include "core/rng.h"

namespace viewaug {

namespace {
uint8_t To8(float srgb) { return static_cast<uint8_t>(std::lround(std::clamp(srgb, 0.0f, 1.0f) * 255.0f)); }
}  // namespace

cv::Mat NormalsPreview(const cv::Mat& normal) {
  VA_CHECK(normal.type() == CV_32FC3);
  cv::Mat out(normal.size(), CV_8UC3, cv::Scalar(0, 0, 0));
  for (int y = 0; y < normal.rows; ++y)
    for (int x = 0; x < normal.cols; ++x) {
      const cv::Vec3f n = normal.at<cv::Vec3f>(y, x);
      if (n[0] == 0 && n[1] == 0 && n[2] == 0) continue;
      out.at<cv::Vec3b>(y, x) = cv::Vec3b(To8(0.5f * (n[2] + 1)), To8(0.5f * (n[1] + 1)), To8(0.5f * (n[0] + 1)));
    }
  return out;
}

cv::Mat MaskPreview(const cv::Mat& mask) {
  cv::Mat out;
  cv::compare(mask, 0, out, cv::CMP_NE);
  return out;
}

cv::Mat RadiancePreview(const GBuffer& g, double exposure, const cv::Vec3f& background) {
  if (exposure <= 0) {
    std::vector<float> v;
    for (int y = 0; y < g.height(); ++y)
      for (int x = 0; x < g.width(); ++x)
        if (g.alpha.at<float>(y, x) > 0) {
          const cv::Vec3f l = g.radiance.at<cv::Vec3f>(y, x);
          v.push_back(std::max({l[0], l[1], l[2]}) / g.alpha.at<float>(y, x));
        }
    exposure = 1.0;
    if (!v.empty()) {
      const size_t k = static_cast<size_t>(0.99 * (v.size() - 1));
      std::nth_element(v.begin(), v.begin() + k, v.end());
      if (v[k] > 0) exposure = 0.9 / v[k];
    }
  }
  const float e = static_cast<float>(exposure);
  cv::Mat out(g.radiance.size(), CV_8UC3);
  for (int y = 0; y < out.rows; ++y)
    for (int x = 0; x < out.cols; ++x) {
      const cv::Vec3f l = g.radiance.at<cv::Vec3f>(y, x);
      const float a = g.alpha.at<float>(y, x);
      cv::Vec3b& o = out.at<cv::Vec3b>(y, x);
      for (int k = 0; k < 3; ++k) o[2 - k] = To8(LinearToSrgb(e * l[k] + (1 - a) * background[k]));
    }
  return out;
}

cv::Mat IdPreview(const cv::Mat& ids) {
  VA_CHECK(ids.type() == CV_32S);
  cv::Mat out(ids.size(), CV_8UC3, cv::Scalar(0, 0, 0));
  for (int y = 0; y < ids.rows; ++y)
    for (int x = 0; x < ids.cols; ++x) {
      const int id = ids.at<int>(y, x);
      if (id < 0) continue;
      const uint64_t h = Mix64(static_cast<uint64_t>(id) + 12345);
      out.at<cv::Vec3b>(y, x) = cv::Vec3b(64 + (h & 0xBF), 64 + ((h >> 8) & 0xBF), 64 + ((h >> 16) & 0xBF));
    }
  return out;
}

cv::Mat CompositeOverPhoto(const GBuffer& g, const cv::Mat& photo_bgr, double exposure,
                           double shadow_strength) {
  VA_CHECK(photo_bgr.type() == CV_8UC3 && photo_bgr.size() == g.radiance.size(),
           "photo must be 8-bit BGR of the G-buffer's size");
  const float e = static_cast<float>(exposure), s = static_cast<float>(shadow_strength);
  cv::Mat out(photo_bgr.size(), CV_8UC3);
  for (int y = 0; y < out.rows; ++y)
    for (int x = 0; x < out.cols; ++x) {
      const cv::Vec3f l = g.radiance.at<cv::Vec3f>(y, x);
      const float a = g.alpha.at<float>(y, x);
      const float shade = 1.0f - s * g.shadow.at<float>(y, x);
      const cv::Vec3b p = photo_bgr.at<cv::Vec3b>(y, x);
      cv::Vec3b& o = out.at<cv::Vec3b>(y, x);
      for (int k = 0; k < 3; ++k) {
        const float bg = SrgbToLinear(p[2 - k] / 255.0f);
        o[2 - k] = To8(LinearToSrgb(e * l[k] + (1 - a) * bg * shade));
      }
    }
  return out;
}

}  // namespace viewaug
