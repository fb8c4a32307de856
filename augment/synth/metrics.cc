#include "augment/synth/metrics.h"

#include <cmath>
#include <limits>
#include <vector>

#include <opencv2/imgproc.hpp>

#include "core/error.h"

namespace viewaug {

double MaskedPsnr(const cv::Mat& a, const cv::Mat& b, const cv::Mat& mask) {
  VA_CHECK(a.type() == CV_8UC3 && b.type() == CV_8UC3 && a.size() == b.size() && mask.size() == a.size() &&
               mask.type() == CV_8U,
           "MaskedPsnr: expected two CV_8UC3 images and a CV_8U mask of one size");
  double se = 0;
  int64_t n = 0;
  for (int y = 0; y < a.rows; ++y)
    for (int x = 0; x < a.cols; ++x) {
      if (!mask.at<uint8_t>(y, x)) continue;
      const cv::Vec3b p = a.at<cv::Vec3b>(y, x), q = b.at<cv::Vec3b>(y, x);
      for (int c = 0; c < 3; ++c) se += (double(p[c]) - q[c]) * (double(p[c]) - q[c]);
      n += 3;
    }
  if (n == 0) return std::numeric_limits<double>::quiet_NaN();
  if (se == 0) return std::numeric_limits<double>::infinity();
  return 10.0 * std::log10(255.0 * 255.0 / (se / n));
}

double MaskedSsim(const cv::Mat& a, const cv::Mat& b, const cv::Mat& mask) {
  VA_CHECK(a.type() == CV_8UC3 && b.type() == CV_8UC3 && a.size() == b.size() && mask.size() == a.size() &&
               mask.type() == CV_8U,
           "MaskedSsim: expected two CV_8UC3 images and a CV_8U mask of one size");
  const double C1 = std::pow(0.01 * 255, 2), C2 = std::pow(0.03 * 255, 2);
  cv::Mat A, B;
  a.convertTo(A, CV_64FC3);
  b.convertTo(B, CV_64FC3);
  auto blur = [](const cv::Mat& m) {
    cv::Mat o;
    cv::GaussianBlur(m, o, cv::Size(11, 11), 1.5, 1.5, cv::BORDER_REFLECT);
    return o;
  };
  const cv::Mat mu_a = blur(A), mu_b = blur(B);
  const cv::Mat s_aa = blur(A.mul(A)) - mu_a.mul(mu_a);
  const cv::Mat s_bb = blur(B.mul(B)) - mu_b.mul(mu_b);
  const cv::Mat s_ab = blur(A.mul(B)) - mu_a.mul(mu_b);
  double sum = 0;
  int64_t n = 0;
  for (int y = 0; y < a.rows; ++y)
    for (int x = 0; x < a.cols; ++x) {
      if (!mask.at<uint8_t>(y, x)) continue;
      for (int c = 0; c < 3; ++c) {
        const double ma = mu_a.at<cv::Vec3d>(y, x)[c], mb = mu_b.at<cv::Vec3d>(y, x)[c];
        const double num = (2 * ma * mb + C1) * (2 * s_ab.at<cv::Vec3d>(y, x)[c] + C2);
        const double den = (ma * ma + mb * mb + C1) * (s_aa.at<cv::Vec3d>(y, x)[c] + s_bb.at<cv::Vec3d>(y, x)[c] + C2);
        sum += num / den;
      }
      n += 3;
    }
  if (n == 0) return std::numeric_limits<double>::quiet_NaN();
  return sum / n;
}

}  // namespace viewaug
