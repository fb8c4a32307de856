#include "core/color.h"

#include <algorithm>
#include <array>
#include <cmath>

#include "core/error.h"

namespace viewaug {

float SrgbToLinear(float v) {
  return v <= 0.04045f ? v / 12.92f : std::pow((v + 0.055f) / 1.055f, 2.4f);
}
double SrgbToLinear(double v) { return v <= 0.04045 ? v / 12.92 : std::pow((v + 0.055) / 1.055, 2.4); }
float LinearToSrgb(float v) {
  v = std::clamp(v, 0.0f, 1.0f);
  return v <= 0.0031308f ? 12.92f * v : 1.055f * std::pow(v, 1.0f / 2.4f) - 0.055f;
}

cv::Mat BgrToLinearRgb(const cv::Mat& bgr8) {
  VA_CHECK(bgr8.type() == CV_8UC3, "expected CV_8UC3, got type ", bgr8.type());
  static const std::array<float, 256> lut = [] {
    std::array<float, 256> t{};
    for (int i = 0; i < 256; ++i) t[i] = SrgbToLinear(i / 255.0f);
    return t;
  }();
  cv::Mat out(bgr8.size(), CV_32FC3);
  for (int y = 0; y < bgr8.rows; ++y) {
    const auto* s = bgr8.ptr<cv::Vec3b>(y);
    auto* d = out.ptr<cv::Vec3f>(y);
    for (int x = 0; x < bgr8.cols; ++x) d[x] = {lut[s[x][2]], lut[s[x][1]], lut[s[x][0]]};
  }
  return out;
}

cv::Mat LinearRgbToBgr(const cv::Mat& rgb) {
  VA_CHECK(rgb.type() == CV_32FC3, "expected CV_32FC3, got type ", rgb.type());
  cv::Mat out(rgb.size(), CV_8UC3);
  for (int y = 0; y < rgb.rows; ++y) {
    const auto* s = rgb.ptr<cv::Vec3f>(y);
    auto* d = out.ptr<cv::Vec3b>(y);
    for (int x = 0; x < rgb.cols; ++x)
      for (int c = 0; c < 3; ++c)
        d[x][2 - c] = static_cast<uchar>(std::lround(255.0f * LinearToSrgb(s[x][c])));
  }
  return out;
}

}  // namespace viewaug
