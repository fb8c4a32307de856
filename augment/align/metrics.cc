#include "augment/align/metrics.h"

#include <algorithm>
#include <cmath>

#include <opencv2/imgproc.hpp>

#include "augment/render/flow.h"
#include "augment/render/gbuffer.h"
#include "augment/render/scene.h"
#include "core/error.h"

namespace viewaug {

namespace {

struct Rendered {
  GBuffer g;       // at the photo camera
  cv::Mat novel;   // BGR 8-bit projective texturing of the turned shape (black = no source)
  cv::Mat covered; // CV_8U 1 where `novel` has a source
};

Rendered RenderPlaced(const PlacedShape& p, const cv::Mat& photo, double rotation_deg) {
  VA_CHECK(p.mesh != nullptr, "PlacedShape without a mesh");
  VA_CHECK(p.camera.width == photo.cols && p.camera.height == photo.rows,
           "camera and photo sizes differ");
  RenderScene scene(*p.mesh);
  SceneTransforms tr;
  tr.scale = p.scale;
  if (!p.parts.empty()) {
    VA_CHECK(static_cast<int>(p.parts.size()) == scene.num_parts(), "part matrices and parts differ");
    tr.parts = p.parts;
  }
  scene.SetTransforms(tr);
  RenderOptions ro;
  ro.shade = false;
  ro.ao_samples = 0;
  Rendered r;
  r.g = Render(scene, p.camera, ro);
  // Turning the shape by Rz about its centre c, seen by camera (R, t), is the unturned shape seen
  // by (R Rz, t + R (c - Rz c)): the flow then relates two renders of the same scene.
  const Eigen::Vector3d c = scene.WorldBounds().Center().cast<double>();
  const Eigen::Matrix3d Rz = Eigen::AngleAxisd(DegToRad(rotation_deg), Eigen::Vector3d::UnitZ()).toRotationMatrix();
  Camera turned = p.camera;
  turned.R = p.camera.R * Rz;
  turned.t = p.camera.t + p.camera.R * (c - Rz * c);
  const GBuffer gt = Render(scene, turned, ro);
  const Flow flow = ComputeFlow(gt, r.g, p.camera, FlowOptions{0.01, false});
  cv::Mat map(flow.source_xy.size(), CV_32FC2);
  for (int y = 0; y < map.rows; ++y)
    for (int x = 0; x < map.cols; ++x) {
      const cv::Vec2f s = flow.source_xy.at<cv::Vec2f>(y, x);
      // cv::remap samples at integer-centred coordinates: pixel centre (i + 0.5) is index i.
      map.at<cv::Vec2f>(y, x) = flow.visible.at<uint8_t>(y, x) ? cv::Vec2f(s[0] - 0.5f, s[1] - 0.5f)
                                                               : cv::Vec2f(-1e6f, -1e6f);
    }
  cv::remap(photo, r.novel, map, cv::noArray(), cv::INTER_LINEAR, cv::BORDER_CONSTANT, cv::Scalar(0, 0, 0));
  r.covered = flow.visible != 0;
  r.novel.setTo(cv::Scalar(0, 0, 0), r.covered == 0);
  return r;
}

}  // namespace

AlignmentScores CompareAlignments(const PlacedShape& truth, const PlacedShape& found,
                                  const cv::Mat& photo, double rotation_deg) {
  VA_CHECK(photo.type() == CV_8UC3, "photo must be BGR 8-bit");
  const Rendered a = RenderPlaced(truth, photo, rotation_deg);
  const Rendered b = RenderPlaced(found, photo, rotation_deg);
  AlignmentScores s;
  int64_t inter = 0, uni = 0;
  double agree = 0;
  for (int y = 0; y < photo.rows; ++y) {
    const uint8_t* ma = a.g.mask.ptr<uint8_t>(y);
    const uint8_t* mb = b.g.mask.ptr<uint8_t>(y);
    const cv::Vec3f* na = a.g.normal_view.ptr<cv::Vec3f>(y);
    const cv::Vec3f* nb = b.g.normal_view.ptr<cv::Vec3f>(y);
    for (int x = 0; x < photo.cols; ++x) {
      uni += ma[x] || mb[x];
      if (ma[x] && mb[x]) {
        ++inter;
        agree += std::max(0.0f, na[x].dot(nb[x]));
      }
    }
  }
  if (uni > 0) {
    s.iou = static_cast<double>(inter) / uni;
    s.normal_iou = agree / uni;
  }
  int64_t n = 0;
  double sq = 0;
  for (int y = 0; y < photo.rows; ++y) {
    const uint8_t* ca = a.covered.ptr<uint8_t>(y);
    const uint8_t* cb = b.covered.ptr<uint8_t>(y);
    const cv::Vec3b* pa = a.novel.ptr<cv::Vec3b>(y);
    const cv::Vec3b* pb = b.novel.ptr<cv::Vec3b>(y);
    for (int x = 0; x < photo.cols; ++x) {
      if (!ca[x] && !cb[x]) continue;
      ++n;
      for (int k = 0; k < 3; ++k) {
        const double d = static_cast<double>(pa[x][k]) - pb[x][k];
        sq += d * d;
      }
    }
  }
  if (n > 0) s.novel_view = 1.0 - std::sqrt(sq / (3.0 * 255.0 * 255.0 * n));
  return s;
}

}  // namespace viewaug
