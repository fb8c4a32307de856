// sRGB <-> linear conversions (IEC 61966-2-1) for images: renders are linear, photos sRGB.
#pragma once

#include <opencv2/core.hpp>

namespace viewaug {

float SrgbToLinear(float v);  // v in [0, 1]
double SrgbToLinear(double v);  // the same in double precision (v in [0, 1])
float LinearToSrgb(float v);  // clamps to [0, 1]

// 8-bit BGR (sRGB) -> CV_32FC3 linear RGB (channel order R, G, B).
cv::Mat BgrToLinearRgb(const cv::Mat& bgr8);
// CV_32FC3 linear RGB -> 8-bit BGR (sRGB), clamped, rounded to nearest.
cv::Mat LinearRgbToBgr(const cv::Mat& rgb);

}  // namespace viewaug
