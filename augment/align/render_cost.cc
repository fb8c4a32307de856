#include "augment/align/render_cost.h"

#include <algorithm>
#include <cmath>
#include <cstdint>
#include <limits>

#include <opencv2/imgproc.hpp>

#include "augment/render/preview.h"
#include "core/error.h"

namespace viewaug::align_internal {

// The photo camera restricted to `window` and resampled to w x h pixels.
Camera WindowCamera(const Camera& photo, const PixelBox& window, int w, int h) {
  Camera c = photo;
  const double kx = w / window.w, ky = h / window.h;
  c.width = w;
  c.height = h;
  c.fx = photo.fx * kx;
  c.fy = photo.fy * ky;
  c.cx = (photo.cx - window.x0) * kx;
  c.cy = (photo.cy - window.y0) * ky;
  return c;
}

// Squared FHOG distance weighted per cell (w: rows * cols weights in [0, 1]), divided by the
// weighted number of values; 0 when every weight is 0.
double WeightedMeanSquaredDistance(const FhogMap& a, const FhogMap& b, const std::vector<double>& w) {
  VA_CHECK(a.rows == b.rows && a.cols == b.cols && a.channels == b.channels &&
           w.size() == static_cast<size_t>(a.rows) * a.cols);
  double s = 0, n = 0;
  for (size_t c = 0; c < w.size(); ++c) {
    if (w[c] <= 0) continue;
    const float* pa = a.data.data() + c * a.channels;
    const float* pb = b.data.data() + c * b.channels;
    double sc = 0;
    for (int k = 0; k < a.channels; ++k) {
      const double d = static_cast<double>(pa[k]) - pb[k];
      sc += d * d;
    }
    s += w[c] * sc;
    n += w[c] * a.channels;
  }
  return n > 0 ? s / n : 0.0;
}

void RenderCost::Init(const cv::Mat& qlum, const cv::Mat& qmask_img, const PixelBox& qbox, const AlignCostOptions& co,
                      const cv::Mat& exclude, const BoxSides& trunc) {
  truncated = trunc;
  const int w = Width(), h = Height();
  if (!exclude.empty() || trunc.Any()) {
    // Nearest photo pixel of each render pixel (the window's sampling, features.h).
    ignore = cv::Mat(h, w, CV_8UC1, cv::Scalar(0));
    const double sx = window.w / w, sy = window.h / h;
    const int W = qlum.cols, H = qlum.rows;
    for (int v = 0; v < h; ++v) {
      const double y = window.y0 + (v + 0.5) * sy - 0.5;
      for (int u = 0; u < w; ++u) {
        const double x = window.x0 + (u + 0.5) * sx - 0.5;
        const bool out = (trunc.left && x < -0.5) || (trunc.right && x > W - 0.5) ||
                         (trunc.top && y < -0.5) || (trunc.bottom && y > H - 0.5);
        bool ex = false;
        if (!exclude.empty()) {
          const int px = std::clamp(static_cast<int>(std::lround(x)), 0, W - 1);
          const int py = std::clamp(static_cast<int>(std::lround(y)), 0, H - 1);
          ex = exclude.at<uint8_t>(py, px) != 0;
        }
        ignore.at<uint8_t>(v, u) = out || ex;
      }
    }
    if (cv::countNonZero(ignore) == 0) {
      ignore.release();
    } else {
      // A FHOG cell reads gradients up to about one cell beyond its own pixels (bilinear
      // binning, block normalisation): weigh it by the share of its pixels that are at least
      // one cell away from every ignored pixel.
      cv::Mat far;
      cv::dilate(ignore, far, cv::getStructuringElement(cv::MORPH_RECT, cv::Size(2 * cell + 1, 2 * cell + 1)));
      cell_w.assign(static_cast<size_t>(grid.rows) * grid.cols, 0.0);
      for (int r = 0; r < grid.rows; ++r)
        for (int c = 0; c < grid.cols; ++c) {
          const cv::Rect rc((c + 1) * cell, (r + 1) * cell, cell, cell);
          cell_w[r * grid.cols + c] = 1.0 - static_cast<double>(cv::countNonZero(far(rc))) / rc.area();
        }
    }
  }
  q_lum = BoxFeatures(qlum, qbox, grid, cell);
  q_mask = BoxFeatures(qmask_img, qbox, grid, cell);
  auto energy = [&](const FhogMap& m) {
    if (!cell_w.empty()) return WeightedMeanSquaredDistance(m, FhogMap(m.rows, m.cols, m.channels), cell_w);
    double e = 0;
    for (float v : m.data) e += static_cast<double>(v) * v;
    return m.data.empty() ? 0.0 : e / m.data.size();
  };
  if (co.normalize) {
    w_lum = 1.0 / std::max(energy(q_lum), 1e-6);
    w_mask = 1.0 / std::max(energy(q_mask), 1e-6);
  }
  w_iou = co.mask_iou_weight;
  w_border = co.border_weight;
  w_box = co.box_fit_weight;
  min_box_iou = co.min_box_iou;
  if (w_iou > 0) q_cover = SampleWindow(qmask_img, window, grid, cell) > 127.0f;
}

double RenderCost::BoxIoU(const cv::Mat& mask) const {
  const int w = mask.cols, h = mask.rows;
  int x0 = w, y0 = h, x1 = -1, y1 = -1;
  for (int y = 0; y < h; ++y) {
    const uint8_t* a = mask.ptr<uint8_t>(y);
    const uint8_t* ig = ignore.empty() ? nullptr : ignore.ptr<uint8_t>(y);
    for (int x = 0; x < w; ++x) {
      if (!a[x] || (ig && ig[x])) continue;
      x0 = std::min(x0, x);
      x1 = std::max(x1, x);
      y0 = std::min(y0, y);
      y1 = std::max(y1, y);
    }
  }
  if (x1 < 0) return 0.0;
  const double bx0 = cell, by0 = cell, bx1 = w - cell, by1 = h - cell;
  const double ix = std::max(0.0, std::min<double>(x1 + 1, bx1) - std::max<double>(x0, bx0));
  const double iy = std::max(0.0, std::min<double>(y1 + 1, by1) - std::max<double>(y0, by0));
  const double inter = ix * iy;
  const double uni = (x1 + 1.0 - x0) * (y1 + 1.0 - y0) + (bx1 - bx0) * (by1 - by0) - inter;
  return uni > 0 ? inter / uni : 0.0;
}

double RenderCost::Distance(const FhogMap& a, const FhogMap& b) const {
  return cell_w.empty() ? MeanSquaredDistance(a, b) : WeightedMeanSquaredDistance(a, b, cell_w);
}

std::optional<cv::Rect> ScreenRect(const Camera& camera, const BoundingBox& b) {
  if (!(b.min.array() <= b.max.array()).all()) return cv::Rect();  // no vertices
  // Grown by 0.1% of its size, as Render's culling does, against float rounding in the rays.
  const Eigen::Vector3d lo = b.min.cast<double>(), hi = b.max.cast<double>();
  const double margin = 1e-3 * std::max((hi - lo).norm(), 1e-6);
  double u0 = std::numeric_limits<double>::infinity(), u1 = -u0, v0 = u0, v1 = -u0;
  for (int corner = 0; corner < 8; ++corner) {
    const Eigen::Vector3d pw((corner & 1) ? hi.x() + margin : lo.x() - margin,
                             (corner & 2) ? hi.y() + margin : lo.y() - margin,
                             (corner & 4) ? hi.z() + margin : lo.z() - margin);
    const Eigen::Vector3d pc = camera.R * pw + camera.t;
    if (!(pc.z() > margin)) return std::nullopt;
    const double u = camera.fx * pc.x() / pc.z() + camera.cx, v = camera.fy * pc.y() / pc.z() + camera.cy;
    u0 = std::min(u0, u), u1 = std::max(u1, u), v0 = std::min(v0, v), v1 = std::max(v1, v);
  }
  if (!(std::isfinite(u0) && std::isfinite(u1) && std::isfinite(v0) && std::isfinite(v1))) return std::nullopt;
  const auto clampi = [](double x, int hi_) { return static_cast<int>(std::clamp(x, -1.0, hi_ + 1.0)); };
  const int x0 = clampi(std::floor(u0) - 1, camera.width), x1 = clampi(std::ceil(u1) + 1, camera.width);
  const int y0 = clampi(std::floor(v0) - 1, camera.height), y1 = clampi(std::ceil(v1) + 1, camera.height);
  return cv::Rect(x0, y0, std::max(0, x1 - x0), std::max(0, y1 - y0)) & cv::Rect(0, 0, camera.width, camera.height);
}

GBuffer RenderCost::RenderWindow(const Camera& photo_cam) const {
  return Render(*scene, WindowCamera(photo_cam, window, Width(), Height()), ro);
}

double RenderCost::operator()(const Camera& photo_cam) const { return Evaluate(RenderWindow(photo_cam)); }

double RenderCost::Evaluate(const GBuffer& g) const {
  const int w = Width(), h = Height();
  VA_CHECK(g.mask.cols == w && g.mask.rows == h, "RenderCost::Evaluate: not a window render");
  const double fit = BoxIoU(g.mask);
  if (fit < min_box_iou || fit == 0) return kUnseenCost;
  const FhogMap lum = ComputeFhog(RenderLuminance(g.radiance, g.mask), cell);
  const FhogMap msk = ComputeFhog(MaskImage(g.mask), cell);
  double c = w_lum * Distance(lum, q_lum) + w_mask * Distance(msk, q_mask);
  const bool plain = ignore.empty() && !truncated.Any();
  if (w_border > 0 && plain) {
    // Covered share of the window's outer pixel ring: the silhouette reaches beyond the box
    // grown by one cell, which the window cannot see (coarse pruning rejects such samples too).
    int64_t on = 0;
    for (int x = 0; x < w; ++x) on += (g.mask.at<uint8_t>(0, x) != 0) + (g.mask.at<uint8_t>(h - 1, x) != 0);
    for (int y = 1; y + 1 < h; ++y) on += (g.mask.at<uint8_t>(y, 0) != 0) + (g.mask.at<uint8_t>(y, w - 1) != 0);
    c += w_border * static_cast<double>(on) / (2 * (w + h) - 4);
  } else if (w_border > 0) {
    // The same share over the ring pixels that count: not on a truncated side, not ignored.
    int64_t on = 0, n = 0;
    auto at = [&](int x, int y) {
      if (!ignore.empty() && ignore.at<uint8_t>(y, x)) return;
      ++n;
      on += g.mask.at<uint8_t>(y, x) != 0;
    };
    if (!truncated.top)
      for (int x = 0; x < w; ++x) at(x, 0);
    if (!truncated.bottom)
      for (int x = 0; x < w; ++x) at(x, h - 1);
    if (!truncated.left)
      for (int y = 1; y + 1 < h; ++y) at(0, y);
    if (!truncated.right)
      for (int y = 1; y + 1 < h; ++y) at(w - 1, y);
    if (n > 0) c += w_border * static_cast<double>(on) / n;
  }
  // The box is tight to the object's visible pixels: the bounding box of the silhouette's
  // counted pixels should be the query box. Without this term a thin object (a chair against
  // its box-like query mask) costs least when annealed out of the window.
  if (w_box > 0) c += w_box * (1.0 - fit);
  if (w_iou > 0) {
    int64_t inter = 0, uni = 0;
    for (int y = 0; y < h; ++y) {
      const uint8_t* a = g.mask.ptr<uint8_t>(y);
      const uint8_t* b = q_cover.ptr<uint8_t>(y);
      const uint8_t* ig = ignore.empty() ? nullptr : ignore.ptr<uint8_t>(y);
      for (int x = 0; x < w; ++x) {
        if (ig && ig[x]) continue;
        const bool ra = a[x] != 0, rb = b[x] != 0;
        inter += ra && rb;
        uni += ra || rb;
      }
    }
    c += w_iou * (uni > 0 ? 1.0 - static_cast<double>(inter) / uni : 1.0);
  }
  return c;
}

PartMoveCost::PartMoveCost(const RenderCost& cost, const Camera& photo_cam)
    : cost_(cost),
      photo_cam_(photo_cam),
      window_cam_(WindowCamera(photo_cam, cost.window, cost.Width(), cost.Height())),
      env_(SharedEnvironment(cost.ro.envmap, cost.ro.envmap_rotation_deg)) {
  const RenderOptions& ro = cost.ro;
  VA_CHECK(cost.scene != nullptr && ro.ao_samples == 0 && ro.supersample == 1 && !ro.photo && !ro.background_sphere,
           "PartMoveCost: incremental renders need a cost without AO, supersampling, ground or background");
}

void PartMoveCost::Begin(int part, bool changed) {
  const RenderScene& scene = *cost_.scene;
  if (changed || !have_base_) {
    base_ = Render(scene, window_cam_, cost_.ro, *env_);
    scratch_ = base_;  // shallow, then its planes copied
    planes_.clear();
    for (auto [from, to] : {std::pair{&base_.radiance, &scratch_.radiance}, {&base_.alpha, &scratch_.alpha},
                            {&base_.shadow, &scratch_.shadow}, {&base_.mask, &scratch_.mask}})
      if (!from->empty()) {  // the planes the cost's options render
        *to = from->clone();
        planes_.emplace_back(from, to);
      }
    dirty_ = cv::Rect();
    have_base_ = true;
  }
  part_ = part;
  before_ = ScreenRect(window_cam_, scene.PartWorldBounds(part));
}

double PartMoveCost::operator()() {
  VA_CHECK(part_ >= 0, "PartMoveCost: Begin first");
  const std::optional<cv::Rect> after = ScreenRect(window_cam_, cost_.scene->PartWorldBounds(part_));
  if (!before_ || !after) return cost_(photo_cam_);  // a corner behind the camera: in full
  if (!dirty_.empty())  // back to the unmoved state
    for (auto [from, to] : planes_) (*from)(dirty_).copyTo((*to)(dirty_));
  dirty_ = RenderRegion(*cost_.scene, window_cam_, cost_.ro, *env_, *before_ | *after, &scratch_);
  return cost_.Evaluate(scratch_);
}

}  // namespace viewaug::align_internal
