#include "augment/synth/histogram.h"

#include <algorithm>
#include <cmath>
#include <mutex>
#include <string>
#include <vector>

#include <opencv2/imgproc.hpp>

#include "core/error.h"

namespace viewaug {

bool HistogramMatchOptions::Check(std::string* why) const {
  if (bins < 2 || bins > 65536) {
    if (why) *why = Str("bins: ", bins, " is not in [2, 65536]");
    return false;
  }
  if (!(smoothing >= 0) || !std::isfinite(smoothing)) {
    if (why) *why = Str("smoothing: ", smoothing, " must be >= 0");
    return false;
  }
  return true;
}

namespace {

std::vector<double> Smooth(const std::vector<double>& h, double sigma) {
  if (sigma <= 0) return h;
  const int r = static_cast<int>(std::ceil(3 * sigma));
  std::vector<double> k(2 * r + 1);
  for (int i = -r; i <= r; ++i) k[i + r] = std::exp(-0.5 * i * i / (sigma * sigma));
  const int n = static_cast<int>(h.size());
  std::vector<double> out(n, 0.0);
  for (int i = 0; i < n; ++i)
    for (int j = -r; j <= r; ++j) {
      const int s = std::clamp(i + j, 0, n - 1);  // replicate the border: no mass is lost
      out[i] += k[j + r] * h[s];
    }
  return out;
}

// Cumulative sums at bin edges: C[0] = 0, C[n] = 1.
std::vector<double> Cdf(const std::vector<double>& h) {
  std::vector<double> c(h.size() + 1, 0.0);
  for (size_t i = 0; i < h.size(); ++i) c[i + 1] = c[i] + h[i];
  const double total = c.back();
  if (total > 0)
    for (auto& v : c) v /= total;
  return c;
}

}  // namespace

namespace {
// The masked pixels of img, clamped to [0, 1], as an N x 1 image.
cv::Mat Gather(const cv::Mat& img, const cv::Mat& m) {
  cv::Mat g(cv::countNonZero(m), 1, CV_32FC3);
  int k = 0;
  for (int y = 0; y < img.rows; ++y)
    for (int x = 0; x < img.cols; ++x)
      if (m.at<uint8_t>(y, x)) {
        const cv::Vec3f v = img.at<cv::Vec3f>(y, x);
        g.at<cv::Vec3f>(k++) = cv::Vec3f(std::clamp(v[0], 0.f, 1.f), std::clamp(v[1], 0.f, 1.f),
                                        std::clamp(v[2], 0.f, 1.f));
      }
  return g;
}
// OpenCV 4.6 fills its Lab conversion tables lazily on the first cvtColor to or from Lab,
// without a lock: threads converting at the same time for the first time each allocate them
// (the losers' copies leak; LeakSanitizer and valgrind report ~4.7 MB from a 2-thread augment)
// and may read tables another thread is still writing. Converting one pixel each way once,
// under std::call_once, initialises them before any concurrent use.
void InitLabTables() {
  static std::once_flag once;
  std::call_once(once, [] {
    cv::Mat px(1, 1, CV_32FC3, cv::Scalar(0.5, 0.5, 0.5)), lab, back;
    cv::cvtColor(px, lab, cv::COLOR_LRGB2Lab);
    cv::cvtColor(lab, back, cv::COLOR_Lab2LRGB);
  });
}
}  // namespace

cv::Mat ReferenceLab(const cv::Mat& reference, const cv::Mat& reference_mask) {
  InitLabTables();
  VA_CHECK(reference.type() == CV_32FC3, "expected CV_32FC3 images");
  VA_CHECK(reference_mask.size() == reference.size(), "mask sizes differ");
  if (cv::countNonZero(reference_mask) == 0) return cv::Mat();
  cv::Mat lab;
  cv::cvtColor(Gather(reference, reference_mask), lab, cv::COLOR_LRGB2Lab);
  return lab;
}

cv::Mat MatchHistogramsLab(const cv::Mat& image, const cv::Mat& mask, const cv::Mat& reference,
                           const cv::Mat& reference_mask, const HistogramMatchOptions& options) {
  return MatchHistogramsLabTo(image, mask, ReferenceLab(reference, reference_mask), options);
}

cv::Mat MatchHistogramsLabTo(const cv::Mat& image, const cv::Mat& mask, const cv::Mat& ref_lab,
                             const HistogramMatchOptions& options) {
  InitLabTables();
  std::string why;
  VA_CHECK(options.Check(&why), why);
  VA_CHECK(image.type() == CV_32FC3, "expected CV_32FC3 images");
  VA_CHECK(mask.size() == image.size(), "mask sizes differ");
  VA_CHECK(ref_lab.empty() || ref_lab.type() == CV_32FC3, "reference Lab must be CV_32FC3");
  cv::Mat out = image.clone();
  if (cv::countNonZero(mask) == 0 || ref_lab.empty()) return out;
  cv::Mat lab;
  cv::cvtColor(Gather(image, mask), lab, cv::COLOR_LRGB2Lab);
  const int n = options.bins;
  for (int c = 0; c < 3; ++c) {
    double lo = 1e30, hi = -1e30;
    auto range = [&](const cv::Mat& m) {
      for (int i = 0; i < m.rows; ++i) {
        const double v = m.at<cv::Vec3f>(i)[c];
        lo = std::min(lo, v), hi = std::max(hi, v);
      }
    };
    range(lab);
    range(ref_lab);
    if (!(hi > lo)) continue;
    const double bw = (hi - lo) / n;
    auto pos = [&](double v) { return std::clamp((v - lo) / bw, 0.0, static_cast<double>(n)); };
    auto hist = [&](const cv::Mat& m) {
      std::vector<double> h(n, 0.0);
      for (int i = 0; i < m.rows; ++i) h[std::min(n - 1, static_cast<int>(pos(m.at<cv::Vec3f>(i)[c])))] += 1;
      return h;
    };
    const std::vector<double> hi_img = Smooth(hist(lab), options.smoothing);
    const std::vector<double> hi_ref = Smooth(hist(ref_lab), options.smoothing);
    const std::vector<double> ci = Cdf(hi_img), cr = Cdf(hi_ref);
    // Lookup table at bin edges: value whose reference CDF equals the image CDF there.
    std::vector<double> lut(n + 1);
    for (int e = 0; e <= n; ++e) {
      const double u = ci[e];
      const int k = static_cast<int>(std::upper_bound(cr.begin(), cr.end(), u) - cr.begin()) - 1;
      if (k < 0) {
        lut[e] = lo;
      } else if (k >= n) {
        // u == 1: the upper end of the reference's support.
        int last = n - 1;
        while (last > 0 && cr[last] >= 1.0) --last;
        lut[e] = lo + (last + 1) * bw;
      } else {
        const double f = cr[k + 1] > cr[k] ? (u - cr[k]) / (cr[k + 1] - cr[k]) : 0.0;
        lut[e] = lo + (k + f) * bw;
      }
    }
    for (int i = 0; i < lab.rows; ++i) {
      float& v = lab.at<cv::Vec3f>(i)[c];
      const double p = pos(v);
      const int e = std::min(n - 1, static_cast<int>(p));
      const double f = p - e;
      v = static_cast<float>(lut[e] * (1 - f) + lut[e + 1] * f);
    }
  }
  cv::Mat rgb;
  cv::cvtColor(lab, rgb, cv::COLOR_Lab2LRGB);
  int k = 0;
  for (int y = 0; y < out.rows; ++y)
    for (int x = 0; x < out.cols; ++x)
      if (mask.at<uint8_t>(y, x)) {
        const cv::Vec3f v = rgb.at<cv::Vec3f>(k++);
        out.at<cv::Vec3f>(y, x) = cv::Vec3f(std::clamp(v[0], 0.f, 1.f), std::clamp(v[1], 0.f, 1.f),
                                            std::clamp(v[2], 0.f, 1.f));
      }
  return out;
}

}  // namespace viewaug
