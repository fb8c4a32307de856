#include "augment/render/flow.h"

#include <cmath>
#include <limits>

#include "core/error.h"
#include "core/parallel.h"

namespace viewaug {

bool FlowOptions::Check(std::string* why) const {
  if (!(epsilon > 0) || !std::isfinite(epsilon)) {
    if (why) *why = Str("FlowOptions.epsilon: ", epsilon, " must be > 0");
    return false;
  }
  return true;
}

cv::Mat Flow::Displacement() const {
  cv::Mat d(source_xy.size(), CV_32FC2);
  for (int y = 0; y < d.rows; ++y)
    for (int x = 0; x < d.cols; ++x) {
      const cv::Vec2f s = source_xy.at<cv::Vec2f>(y, x);
      d.at<cv::Vec2f>(y, x) = cv::Vec2f(s[0] - (x + 0.5f), s[1] - (y + 0.5f));
    }
  return d;
}

Flow ComputeFlow(const GBuffer& target, const GBuffer& source, const Camera& source_cam,
                 const FlowOptions& options) {
  std::string why;
  VA_CHECK(options.Check(&why), why);
  VA_CHECK(source.depth.cols == source_cam.width && source.depth.rows == source_cam.height,
           "source G-buffer and camera sizes differ");
  VA_CHECK(target.position.size() == target.mask.size() && target.triangle.size() == target.mask.size() &&
               source.triangle.size() == source.depth.size(),
           "ComputeFlow: the target needs kFlowTargetPlanes, the source its triangle and depth planes");
  const float nan = std::numeric_limits<float>::quiet_NaN();
  const int w = target.width(), h = target.height();
  Flow f;
  f.source_xy = cv::Mat(h, w, CV_32FC2, cv::Scalar(nan, nan));
  f.visible = cv::Mat::zeros(h, w, CV_8U);
  const Eigen::Matrix3d R = source_cam.R;
  const Eigen::Vector3d t = source_cam.t;
  ParallelForRange(0, h, [&](int64_t lo, int64_t hi) {
    for (int y = static_cast<int>(lo); y < hi; ++y) {
      for (int x = 0; x < w; ++x) {
        if (!options.include_background && !target.mask.at<uint8_t>(y, x)) continue;
        const cv::Vec3f pv = target.position.at<cv::Vec3f>(y, x);
        if (!std::isfinite(pv[0])) continue;
        const Eigen::Vector3d c = R * Eigen::Vector3d(pv[0], pv[1], pv[2]) + t;
        if (!(c.z() > 0)) continue;
        const double u = source_cam.fx * c.x() / c.z() + source_cam.cx;
        const double v = source_cam.fy * c.y() / c.z() + source_cam.cy;
        if (!(u >= 0 && v >= 0 && u < source_cam.width && v < source_cam.height)) continue;
        const int su = static_cast<int>(u), sv = static_cast<int>(v);
        const int tri = target.triangle.at<int>(y, x);
        bool vis = tri >= 0 && source.triangle.at<int>(sv, su) == tri;
        if (!vis) {
          const float sd = source.depth.at<float>(sv, su);
          vis = std::isfinite(sd) && std::abs(sd - c.z()) <= options.epsilon * c.z();
        }
        if (!vis) continue;
        f.source_xy.at<cv::Vec2f>(y, x) = cv::Vec2f(static_cast<float>(u), static_cast<float>(v));
        f.visible.at<uint8_t>(y, x) = 1;
      }
    }
  });
  return f;
}

cv::Mat SamplingQuality(const GBuffer& source, const Camera& source_cam) {
  const Eigen::Vector3f eye = source_cam.Center().cast<float>();
  cv::Mat q = cv::Mat::zeros(source.height(), source.width(), CV_32F);
  for (int y = 0; y < q.rows; ++y)
    for (int x = 0; x < q.cols; ++x) {
      const cv::Vec3f p = source.position.at<cv::Vec3f>(y, x);
      const cv::Vec3f n = source.normal.at<cv::Vec3f>(y, x);
      if (!std::isfinite(p[0])) continue;
      const Eigen::Vector3f v = (eye - Eigen::Vector3f(p[0], p[1], p[2])).normalized();
      q.at<float>(y, x) = std::max(0.0f, v.dot(Eigen::Vector3f(n[0], n[1], n[2])));
    }
  return q;
}

}  // namespace viewaug
