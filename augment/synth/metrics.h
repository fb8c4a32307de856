// Image-quality measures restricted to a mask (evaluation of novel-view synthesis against
// rendered ground truth, benchmarks/synth_bench.cc).
#pragma once

#include <opencv2/core.hpp>

namespace viewaug {

// PSNR (dB) of two CV_8UC3 images over the pixels where mask != 0 (all three channels):
// 10 log10(255^2 / MSE). +inf when identical there; NaN when the mask is empty.
double MaskedPsnr(const cv::Mat& a, const cv::Mat& b, const cv::Mat& mask);

// Mean SSIM (Wang et al. 2004: Gaussian window sigma 1.5 (11 x 11), K1 = 0.01, K2 = 0.03,
// L = 255) of two CV_8UC3 images, averaged over the three channels and over the pixels where
// mask != 0 (the SSIM map is computed on the full images, so windows may reach outside the
// mask). NaN when the mask is empty.
double MaskedSsim(const cv::Mat& a, const cv::Mat& b, const cv::Mat& mask);

}  // namespace viewaug
