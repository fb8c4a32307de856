// CIE L*a*b* histogram matching (Rematas et al. 2016, Sec. 5: restores the contrast lost by
// the reflectance maps' convex combinations). Each Lab channel of the `image` pixels under
// `mask` is mapped through F_ref^-1(F_img(v)), where F are the cumulative distributions of
// smoothed histograms (`bins` bins over the channel's joint range, Gaussian smoothing of
// `smoothing` bins) of the image's masked pixels and of the reference's masked pixels.
// Values between bin centres are interpolated linearly, so the map is monotone and continuous.
#pragma once

#include <opencv2/core.hpp>

namespace viewaug {

struct HistogramMatchOptions {
  int bins = 256;          // per channel, >= 2
  double smoothing = 1.5;  // Gaussian sigma in bins (0 = none)
  bool Check(std::string* why) const;
};

// image, reference: CV_32FC3 linear RGB; masks CV_8U (nonzero = use). Returns a copy of image
// with the masked pixels matched (linear RGB, clamped to [0, 1]). If either mask is empty the
// image is returned unchanged.
cv::Mat MatchHistogramsLab(const cv::Mat& image, const cv::Mat& mask, const cv::Mat& reference,
                           const cv::Mat& reference_mask, const HistogramMatchOptions& options = {});

// The two halves of the above, so that a reference used for many images is converted once:
// the reference's masked pixels (clamped to [0, 1]) in Lab, N x 1 CV_32FC3 (empty when the mask
// is), and the matching against it. MatchHistogramsLab(i, m, r, rm, o) is exactly
// MatchHistogramsLabTo(i, m, ReferenceLab(r, rm), o).
cv::Mat ReferenceLab(const cv::Mat& reference, const cv::Mat& reference_mask);
cv::Mat MatchHistogramsLabTo(const cv::Mat& image, const cv::Mat& mask, const cv::Mat& reference_lab,
                             const HistogramMatchOptions& options = {});

}  // namespace viewaug
