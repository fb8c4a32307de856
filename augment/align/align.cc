#include "augment/align/align.h"

#include <algorithm>
#include <chrono>
#include <cmath>
#include <ctime>
#include <fstream>

#include <nlohmann/json.hpp>
#include <opencv2/imgproc.hpp>

#include "augment/align/anneal.h"
#include "augment/align/cues.h"
#include "augment/mesh/import.h"
#include "augment/mesh/parts.h"
#include "augment/render/gbuffer.h"
#include "augment/render/preview.h"
#include "augment/render/scene.h"
#include "core/camera_json.h"
#include "core/error.h"
#include "core/io.h"
#include "core/rng.h"

namespace viewaug {

namespace {

using Clock = std::chrono::steady_clock;
double Since(Clock::time_point t0) {
  return std::chrono::duration<double>(Clock::now() - t0).count();
}

PixelBox ToPixelBox(const Box& b) { return {b.xmin - 1, b.ymin - 1, b.Width(), b.Height()}; }

// The sample's render camera moved to the photo: the similarity taking the sample's box onto the
// query box (same area, same centre) applied to the intrinsics.
Camera SampleToPhoto(const ShapeViewSample& s, const PixelBox& q, int width, int height) {
  const double k = std::sqrt((q.w * q.h) / (s.box.w * s.box.h));
  Camera c = s.camera;
  c.width = width;
  c.height = height;
  c.fx = k * s.camera.fx;
  c.fy = k * s.camera.fy;
  c.cx = k * (s.camera.cx - s.box.cx()) + q.cx();
  c.cy = k * (s.camera.cy - s.box.cy()) + q.cy();
  return c;
}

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

Eigen::Matrix3d RotationFromVector(double x, double y, double z) {
  const Eigen::Vector3d v(x, y, z);
  const double a = v.norm();
  if (a < 1e-15) return Eigen::Matrix3d::Identity();
  return Eigen::AngleAxisd(a, v / a).toRotationMatrix();
}

// Fine-alignment state (10 parameters, see align.h) about a base camera.
struct FineBase {
  Camera camera;        // the start photo camera (the coarse one)
  Eigen::Vector3d o0;   // the unscaled shape's box centre (object frame)
  Eigen::Vector3d T0;   // the stretched centre s0 o0 in camera coordinates
  Eigen::Vector3d s0 = Eigen::Vector3d::Ones();  // the start stretch
};
FineBase MakeFineBase(const Camera& c, const Eigen::Vector3d& o0,
                      const Eigen::Vector3d& s0 = Eigen::Vector3d::Ones()) {
  return {c, o0, c.ToCamera(s0.cwiseProduct(o0)), s0};
}
Camera FineCamera(const FineBase& b, const std::vector<double>& x, Eigen::Vector3d* scale) {
  Camera c = b.camera;
  c.R = RotationFromVector(x[0], x[1], x[2]) * b.camera.R;
  const double tz = b.T0.z() * std::exp(x[5] + x[6]);
  const Eigen::Vector3d T((b.T0.x() / b.T0.z() + x[3]) * tz, (b.T0.y() / b.T0.z() + x[4]) * tz, tz);
  c.fx = b.camera.fx * std::exp(x[6]);
  c.fy = b.camera.fy * std::exp(x[6]);
  *scale = b.s0.cwiseProduct(Eigen::Vector3d(std::exp(x[7]), std::exp(x[8]), std::exp(x[9])));
  c.t = T - c.R * scale->cwiseProduct(b.o0);
  return c;
}

Eigen::Matrix4d PartMatrix(const Eigen::Vector3d& centre, const std::vector<double>& x) {
  Eigen::Matrix4d m = Eigen::Matrix4d::Identity();
  const Eigen::Matrix3d R = RotationFromVector(x[0], x[1], x[2]);
  const Eigen::Vector3d s(std::exp(x[6]), std::exp(x[7]), std::exp(x[8]));
  const Eigen::Matrix3d A = R * s.asDiagonal();
  m.topLeftCorner<3, 3>() = A;
  m.topRightCorner<3, 1>() = centre + Eigen::Vector3d(x[3], x[4], x[5]) - A * centre;
  return m;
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

// Cost of a render against the query features (Sec. 4.2.2: luminance + mask HOG distance,
// equal weights; see align.h and AlignCostOptions). Pixels marked in `ignore` (the query's
// exclude mask and, beyond truncated box sides, the outside of the photo) take part in no term.
struct RenderCost {
  const RenderScene* scene = nullptr;
  PixelBox window;
  HogGrid grid;
  int cell = 8;
  FhogMap q_lum, q_mask;
  double w_lum = 1, w_mask = 1;  // 1 / E per term when normalising, else 1
  double w_iou = 0;
  double w_border = 0;
  cv::Mat q_cover;               // CV_8U 0/1 query mask at the render's resolution (w_iou > 0)
  BoxSides truncated;            // ring sides not counted
  cv::Mat ignore;                // CV_8U 0/1 at the render's resolution; empty = nothing ignored
  std::vector<double> cell_w;    // FHOG cell weights (empty = all 1, the unweighted distance)
  RenderOptions ro;

  int Width() const { return (grid.cols + 2) * cell; }
  int Height() const { return (grid.rows + 2) * cell; }

  // exclude: CV_8U photo-size or empty. photo_w x photo_h: the photo's size.
  void Init(const cv::Mat& qlum, const cv::Mat& qmask_img, const PixelBox& qbox, const AlignCostOptions& co,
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
    if (w_iou > 0) q_cover = SampleWindow(qmask_img, window, grid, cell) > 127.0f;
  }
  double Distance(const FhogMap& a, const FhogMap& b) const {
    return cell_w.empty() ? MeanSquaredDistance(a, b) : WeightedMeanSquaredDistance(a, b, cell_w);
  }
  double operator()(const Camera& photo_cam) const {
    const int w = Width(), h = Height();
    const GBuffer g = Render(*scene, WindowCamera(photo_cam, window, w, h), ro);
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
};

double ProcessCpuSeconds() {
  timespec ts;
  clock_gettime(CLOCK_PROCESS_CPUTIME_ID, &ts);
  return ts.tv_sec + 1e-9 * ts.tv_nsec;
}

}  // namespace

bool AlignCostOptions::Check(std::string* why) const {
  if (!(mask_iou_weight >= 0) || !std::isfinite(mask_iou_weight)) {
    if (why) *why = Str("AlignCostOptions.mask_iou_weight: ", mask_iou_weight, " must be >= 0");
    return false;
  }
  if (!(prior_weight >= 0) || !std::isfinite(prior_weight)) {
    if (why) *why = Str("AlignCostOptions.prior_weight: ", prior_weight, " must be >= 0");
    return false;
  }
  if (!(border_weight >= 0) || !std::isfinite(border_weight)) {
    if (why) *why = Str("AlignCostOptions.border_weight: ", border_weight, " must be >= 0");
    return false;
  }
  if (!(flip_tolerance >= 0) || !std::isfinite(flip_tolerance)) {
    if (why) *why = Str("AlignCostOptions.flip_tolerance: ", flip_tolerance, " must be >= 0");
    return false;
  }
  if (flip_iterations < 0) {
    if (why) *why = Str("AlignCostOptions.flip_iterations: ", flip_iterations, " must be >= 0");
    return false;
  }
  if (!(flip_chroma >= 0) || !(flip_luminance >= 0) || !std::isfinite(flip_chroma + flip_luminance)) {
    if (why) *why = "AlignCostOptions.flip_chroma, flip_luminance: must be >= 0";
    return false;
  }
  return true;
}

const StageResult* Alignment::Stage(const std::string& name) const {
  for (const auto& s : stages)
    if (s.name == name) return &s;
  return nullptr;
}

BoxSides BorderSides(const Box& box, int width, int height, double tolerance_px) {
  BoxSides s;
  s.left = box.xmin - 1 <= tolerance_px;
  s.top = box.ymin - 1 <= tolerance_px;
  s.right = box.xmax >= width - tolerance_px;
  s.bottom = box.ymax >= height - tolerance_px;
  return s;
}

cv::Mat QueryMask(const cv::Mat& photo, const Box& box, const std::string& method, const cv::Mat& exclude) {
  const bool excl = !exclude.empty();
  if (excl) VA_CHECK(exclude.size() == photo.size() && exclude.type() == CV_8UC1, "exclude must be CV_8U photo-size");
  cv::Mat mask(photo.size(), CV_8UC1, cv::Scalar(0));
  const cv::Rect r(cv::Point(std::max(0, static_cast<int>(std::lround(box.xmin - 1))),
                             std::max(0, static_cast<int>(std::lround(box.ymin - 1)))),
                   cv::Point(std::min(photo.cols, static_cast<int>(std::lround(box.xmax))),
                             std::min(photo.rows, static_cast<int>(std::lround(box.ymax)))));
  if (r.width <= 0 || r.height <= 0) throw InputError("query box is outside the photo");
  mask(r).setTo(1);
  if (excl) mask.setTo(0, exclude);
  if (method == "box") return mask;
  VA_CHECK(method == "grabcut", "unknown mask method ", method);
  // Work on the box grown by 10% (context for the background model), downscaled.
  const int gx = r.width / 10 + 2, gy = r.height / 10 + 2;
  const cv::Rect roi = cv::Rect(r.x - gx, r.y - gy, r.width + 2 * gx, r.height + 2 * gy) &
                       cv::Rect(0, 0, photo.cols, photo.rows);
  const double k = std::min(1.0, 240.0 / std::max(roi.width, roi.height));
  cv::Mat crop;
  cv::resize(photo(roi), crop, cv::Size(), k, k, cv::INTER_AREA);
  cv::Rect inner(static_cast<int>((r.x - roi.x) * k), static_cast<int>((r.y - roi.y) * k),
                 static_cast<int>(r.width * k), static_cast<int>(r.height * k));
  inner &= cv::Rect(0, 0, crop.cols, crop.rows);
  if (inner.width < 4 || inner.height < 4) return mask;
  cv::Mat gc, bgd, fgd;
  cv::setRNGSeed(12345);  // grabCut's GMM init uses OpenCV's RNG (kmeans): keep it repeatable
  if (!excl) {
    cv::grabCut(crop, gc, inner, bgd, fgd, 5, cv::GC_INIT_WITH_RECT);
  } else {
    // What GC_INIT_WITH_RECT sets up (probable foreground inside the box, sure background
    // outside), with the excluded pixels as sure background: the foreground colour model then
    // never learns an occluder's colours.
    gc = cv::Mat(crop.size(), CV_8UC1, cv::Scalar(cv::GC_BGD));
    gc(inner).setTo(cv::GC_PR_FGD);
    cv::Mat ex;
    cv::resize(exclude(roi), ex, crop.size(), 0, 0, cv::INTER_NEAREST);
    gc.setTo(cv::GC_BGD, ex);
    if (cv::countNonZero(gc == cv::GC_PR_FGD) < 16) return mask;
    cv::grabCut(crop, gc, inner, bgd, fgd, 5, cv::GC_INIT_WITH_MASK);
  }
  cv::Mat fg = (gc == cv::GC_FGD) | (gc == cv::GC_PR_FGD);
  cv::Mat full;
  cv::resize(fg, full, roi.size(), 0, 0, cv::INTER_LINEAR);
  cv::Mat out(photo.size(), CV_8UC1, cv::Scalar(0));
  cv::Mat sub = out(roi);
  sub.setTo(1, full > 127);
  cv::Mat clipped;
  cv::bitwise_and(out, mask, clipped);  // never outside the box (nor on excluded pixels)
  const int visible = excl ? cv::countNonZero(mask) : r.area();
  if (cv::countNonZero(clipped) < 0.15 * visible) return mask;
  return clipped;
}

std::shared_ptr<const Mesh> ShapeLibrary::Get(int shape) {
  std::lock_guard<std::mutex> lock(mutex_);
  auto& slot = meshes_[shape];
  if (!slot) {
    VA_CHECK(shape >= 0 && shape < static_cast<int>(db_->shapes.size()));
    auto m = std::make_shared<Mesh>(LoadMesh(db_->shapes[shape].spec));
    PartOptions po;
    po.num_parts = std::max(1, db_->shapes[shape].parts);
    SegmentParts(m.get(), po);
    slot = m;
  }
  return slot;
}

namespace {

// The query's mask (options.mask), cleared on query.exclude. Throws InputError for a missing or
// malformed mask or exclude.
cv::Mat MakeQueryMask(const AlignQuery& query, const AlignmentOptions& options) {
  const cv::Size size = query.photo.size();
  if (!query.exclude.empty() && (query.exclude.size() != size || query.exclude.type() != CV_8UC1))
    throw InputError(Str(query.image_id, " object ", query.object_index, ": exclude mask must be CV_8U ",
                         size.width, "x", size.height, " (the photo's size)"));
  if (options.mask == "annotation") {
    if (query.mask.empty())
      throw InputError(Str(query.image_id, ": alignment mask \"annotation\" needs a mask"));
    if (query.mask.size() != size || query.mask.type() != CV_8UC1)
      throw InputError(Str(query.image_id, " object ", query.object_index, ": mask must be CV_8U ", size.width,
                           "x", size.height, " (the photo's size)"));
    cv::Mat m = query.mask != 0;
    if (!query.exclude.empty()) m.setTo(0, query.exclude);
    return m;
  }
  return QueryMask(query.photo, query.box, options.mask, query.exclude);
}

void SetUpCost(RenderCost* cost, const RenderScene& scene, const AlignQuery& query, const cv::Mat& qlum,
               const cv::Mat& qmask_img, const PixelBox& qbox, const HogGrid& qgrid,
               const AlignmentOptions& options, const AlignCostOptions& cost_options, const std::string& envmap) {
  cost->scene = &scene;
  cost->window = FeatureWindow(qbox, qgrid);
  cost->grid = qgrid;
  cost->cell = std::max(4, options.render_size / (std::max(qgrid.cols, qgrid.rows) + 2));
  cost->Init(qlum, qmask_img, qbox, cost_options, query.exclude, query.truncated);
  cost->ro.ao_samples = 0;
  cost->ro.geometry = false;  // the cost reads radiance and mask only
  cost->ro.envmap = envmap;
}

}  // namespace

double AlignmentCost(const Mesh& mesh, const Camera& camera, const Eigen::Vector3d& scale,
                     const std::vector<Eigen::Matrix4d>& parts, const AlignQuery& query,
                     const ShapeViewDatabase& db, const AlignmentOptions& options, const std::string& envmap,
                     const AlignCostOptions& cost_options) {
  VA_CHECK(query.photo.type() == CV_8UC3, "photo must be BGR 8-bit");
  const PixelBox qbox = ToPixelBox(query.box);
  const cv::Mat qmask = MakeQueryMask(query, options);
  const HogGrid qgrid = ChooseGrid(qbox.w, qbox.h, db.hog_cells, db.max_side);
  RenderScene scene(mesh);
  SceneTransforms tr;
  tr.scale = scale;
  if (static_cast<int>(parts.size()) == scene.num_parts()) tr.parts = parts;
  scene.SetTransforms(tr);
  RenderCost cost;
  SetUpCost(&cost, scene, query, PhotoLuminance(query.photo), MaskImage(qmask), qbox, qgrid, options,
            cost_options, envmap);
  return cost(camera);
}

Alignment AlignObject(const ShapeViewDatabase& db, ShapeLibrary& shapes, const AlignQuery& query,
                      const AlignmentOptions& options, uint64_t seed, const AlignStages& stages,
                      const std::string& envmap, const AlignCostOptions& cost_options) {
  VA_CHECK(query.photo.type() == CV_8UC3, "photo must be BGR 8-bit");
  {
    std::string why;
    VA_CHECK(cost_options.Check(&why), why);
  }
  Alignment out;
  out.image_id = query.image_id;
  out.object_index = query.object_index;
  out.class_name = query.class_name;
  out.box = query.box;
  out.width = query.photo.cols;
  out.height = query.photo.rows;
  const PixelBox qbox = ToPixelBox(query.box);
  if (qbox.w < options.min_box_px || qbox.h < options.min_box_px)
    throw InputError(Str(query.image_id, " object ", query.object_index, ": box ", qbox.w, "x", qbox.h,
                         " px is smaller than min_box_px ", options.min_box_px));
  if (qbox.x0 >= out.width || qbox.y0 >= out.height || qbox.x0 + qbox.w <= 0 || qbox.y0 + qbox.h <= 0)
    throw InputError(Str(query.image_id, " object ", query.object_index, ": box is outside the photo"));

  // Query mask.
  auto t0 = Clock::now();
  const cv::Mat qmask = MakeQueryMask(query, options);
  const cv::Mat qlum = PhotoLuminance(query.photo);
  const cv::Mat qmask_img = MaskImage(qmask);
  out.mask_seconds = Since(t0);

  // a) coarse: pruning, then calibrated LDA scores.
  t0 = Clock::now();
  double cpu0 = ProcessCpuSeconds();
  const HogGrid qgrid = ChooseGrid(qbox.w, qbox.h, db.hog_cells, db.max_side);
  std::vector<int> cand;
  for (double p = options.prune_cells; cand.empty() && p <= kMaxPruneCells; p = p * 2 + 1) {
    for (int i : db.Prune(qgrid, p))
      if (query.class_name.empty() || db.shapes[db.samples[i].shape].class_name == query.class_name)
        cand.push_back(i);
  }
  if (cand.empty())
    throw InputError(Str("shape-view database has no samples for class '", query.class_name, "'"));
  std::map<HogGrid, std::pair<FhogMap, FhogMap>> qfeat;
  for (int i : cand) {
    const HogGrid& g = db.samples[i].grid;
    if (!qfeat.count(g))
      qfeat[g] = {BoxFeatures(qlum, qbox, g, db.cell_size), BoxFeatures(qmask_img, qbox, g, db.cell_size)};
  }
  int best = -1, best_nn = -1, best_lda = -1;
  double best_s = -1e300, best_d = 1e300, best_l = -1e300;
  for (int i : cand) {
    const ShapeViewSample& s = db.samples[i];
    const auto& f = qfeat.at(s.grid);
    const double sl = s.lum.Score(f.first);
    const double sc = sl + s.mask.Score(f.second);
    if (sc > best_s) best_s = sc, best = i;
    if (stages.baselines) {
      if (sl > best_l) best_l = sl, best_lda = i;
      const double d = MeanSquaredDistance(s.luminance, f.first);
      if (d < best_d) best_d = d, best_nn = i;
    }
  }
  const double coarse_seconds = Since(t0), coarse_cpu = ProcessCpuSeconds() - cpu0;
  auto detection_stage = [&](const std::string& name, int i, double score) {
    StageResult r;
    r.name = name;
    r.sample = i;
    r.shape = db.samples[i].shape;
    r.camera = SampleToPhoto(db.samples[i], qbox, out.width, out.height);
    r.score = score;
    r.seconds = coarse_seconds;
    r.cpu_seconds = coarse_cpu;
    out.stages.push_back(r);
  };
  if (stages.baselines) {
    detection_stage("nn", best_nn, best_d);
    detection_stage("lda", best_lda, best_l);
  }
  detection_stage("coarse", best, best_s);
  StageResult cur = out.stages.back();

  if (stages.fine || stages.part) {
    t0 = Clock::now();
    cpu0 = ProcessCpuSeconds();
    const auto mesh = shapes.Get(cur.shape);
    RenderScene scene(*mesh);
    RenderCost cost;
    SetUpCost(&cost, scene, query, qlum, qmask_img, qbox, qgrid, options, cost_options, envmap);
    Rng rng(DeriveSeed(seed, query.image_id, query.object_index));
    const Eigen::Vector3d o0 = mesh->Bounds().Center().cast<double>();
    AnnealOptions ao;
    ao.params_per_move = options.fine_params_per_move;

    const std::vector<double> fine_step = {0.12, 0.12, 0.12, 0.03, 0.03, 0.05, 0.25, 0.06, 0.06, 0.06};
    const std::vector<double> fine_lo = {-0.8, -0.8, -0.8, -0.3, -0.3, -0.5, -1.2, -0.3, -0.3, -0.3};
    const std::vector<double> fine_hi = {0.8, 0.8, 0.8, 0.3, 0.3, 0.5, 1.2, 0.3, 0.3, 0.3};
    // Anneals the 10 fine parameters from (camera, stretch) for `iterations`; returns the best
    // state with its render cost (without the prior) and the start's cost.
    auto anneal_fine = [&](const Camera& start, const Eigen::Vector3d& s0, int iterations, Camera* cam,
                           Eigen::Vector3d* scale, double* start_cost) {
      const FineBase base = MakeFineBase(start, o0, s0);
      AnnealOptions fo = ao;
      fo.iterations = iterations;
      const AnnealResult res = Anneal(
          std::vector<double>(10, 0.0), fine_step, fine_lo, fine_hi,
          [&](const std::vector<double>& x) {
            Eigen::Vector3d s;
            const Camera c = FineCamera(base, x, &s);
            SceneTransforms tr;
            tr.scale = s;
            scene.SetTransforms(tr);
            double prior = 0;
            for (size_t i = 0; i < x.size(); ++i) prior += (x[i] / fine_hi[i]) * (x[i] / fine_hi[i]);
            return cost(c) + cost_options.prior_weight * prior;
          },
          fo, &rng);
      *cam = FineCamera(base, res.best, scale);
      *start_cost = res.initial_cost;
      // Render costs, without the prior (zero at the start): so the part stage starts from
      // exactly this score, and score <= start_score still holds.
      if (cost_options.prior_weight == 0) return res.best_cost;
      SceneTransforms tr;
      tr.scale = *scale;
      scene.SetTransforms(tr);
      return cost(*cam);
    };

    if (stages.fine) {
      cur.name = "fine";
      cur.score = anneal_fine(cur.camera, Eigen::Vector3d::Ones(), options.fine_iterations, &cur.camera, &cur.scale,
                              &cur.start_score);
      cur.seconds = Since(t0);
      cur.cpu_seconds = ProcessCpuSeconds() - cpu0;
      out.stages.push_back(cur);
    }

    if (stages.fine && cost_options.flip_check) {
      // Front/rear (issue 22): the fine result turned by 180 degrees about its vertical axis has
      // nearly the same silhouette when seen from the side; keep the one whose appearance
      // (cues.h) matches the photo better, if its fine cost is not much worse.
      t0 = Clock::now();
      cpu0 = ProcessCpuSeconds();
      const Eigen::Vector3d centre = cur.scale.cwiseProduct(o0);
      StageResult alt = cur;
      alt.camera = TurnedCamera(cur.camera, centre);
      double alt_start = 0;
      if (cost_options.flip_iterations > 0) {
        alt.score = anneal_fine(alt.camera, cur.scale, cost_options.flip_iterations, &alt.camera, &alt.scale,
                                &alt_start);
      } else {
        SceneTransforms tr;
        tr.scale = alt.scale;
        scene.SetTransforms(tr);
        alt.score = cost(alt.camera);
      }
      const cv::Mat photo_window = SampleWindowColour(query.photo, cost.window, cost.Width(), cost.Height());
      AppearanceWeights aw;
      aw.chroma = cost_options.flip_chroma;
      aw.luminance = cost_options.flip_luminance;
      auto appearance = [&](const Camera& c, const Eigen::Vector3d& s) {
        SceneTransforms tr;
        tr.scale = s;
        scene.SetTransforms(tr);
        const GBuffer g = Render(scene, WindowCamera(c, cost.window, cost.Width(), cost.Height()), cost.ro);
        cv::Mat valid = g.mask & cost.q_cover;
        if (!cost.ignore.empty()) valid.setTo(0, cost.ignore);
        return AppearanceDistance(photo_window, g.radiance, valid, cost.cell, aw);
      };
      const double a_cur = appearance(cur.camera, cur.scale), a_alt = appearance(alt.camera, alt.scale);
      const double start = cur.score;
      cur.alt_score = alt.score;
      cur.appearance = a_cur;
      cur.alt_appearance = a_alt;
      alt.alt_score = cur.score;
      alt.appearance = a_alt;
      alt.alt_appearance = a_cur;
      if (alt.score <= cur.score * (1 + cost_options.flip_tolerance) && a_alt < a_cur) cur = alt;
      cur.name = "flip";
      cur.start_score = start;
      cur.seconds = Since(t0);
      cur.cpu_seconds = ProcessCpuSeconds() - cpu0;
      out.stages.push_back(cur);
    }

    if (stages.part && scene.num_parts() > 1) {
      t0 = Clock::now();
      cpu0 = ProcessCpuSeconds();
      const auto infos = DescribeParts(*mesh);
      const int P = scene.num_parts();
      std::vector<std::vector<double>> px(P, std::vector<double>(9, 0.0));
      std::vector<Eigen::Matrix4d> mats(P, Eigen::Matrix4d::Identity());
      SceneTransforms tr;
      tr.scale = cur.scale;
      tr.parts = mats;
      scene.SetTransforms(tr);
      // After fine the start state is fine's best, whose cost is known (renders are deterministic).
      double current = stages.fine ? cur.score : cost(cur.camera);  // (after flip too: its render cost)
      cur.start_score = current;
      const PartLimits lim;
      const std::vector<double> step = {0.03, 0.03, 0.03, 0.01, 0.01, 0.01, 0.03, 0.03, 0.03};
      std::vector<double> lo(9), hi(9);
      for (int k = 0; k < 9; ++k) {
        const double l = k < 3 ? lim.rotation : k < 6 ? lim.translation : lim.log_scale;
        lo[k] = -l;
        hi[k] = l;
      }
      AnnealOptions po = ao;
      po.iterations = options.part_iterations;
      for (int pass = 0; pass < options.part_passes; ++pass) {
        const int j = static_cast<int>(rng.UniformInt(P));
        const Eigen::Vector3d centre = infos[j].bounds.Center().cast<double>();
        const AnnealResult res = Anneal(
            px[j], step, lo, hi,
            [&](const std::vector<double>& x) {
              tr.parts = mats;
              tr.parts[j] = PartMatrix(centre, x);
              scene.SetTransforms(tr);
              return cost(cur.camera);
            },
            po, &rng, current);  // the pass starts from the current state, whose cost is known
        if (res.best_cost < current) {
          current = res.best_cost;
          px[j] = res.best;
          mats[j] = PartMatrix(centre, res.best);
        }
      }
      cur.name = "part";
      cur.parts = mats;
      cur.score = current;
      cur.seconds = Since(t0);
      cur.cpu_seconds = ProcessCpuSeconds() - cpu0;
      out.stages.push_back(cur);
    }
  }

  const StageResult& fin = out.stages.back();
  out.shape_spec = db.shapes[fin.shape].spec;
  out.camera = fin.camera;
  out.scale = fin.scale;
  out.parts = fin.parts;
  const Eigen::Vector3d centre =
      fin.scale.cwiseProduct(shapes.Get(fin.shape)->Bounds().Center().cast<double>());
  out.view = ViewFromCamera(fin.camera, centre);
  return out;
}

AlignedRender RenderAlignment(const Mesh& mesh, const Camera& camera, const Eigen::Vector3d& scale,
                              const std::vector<Eigen::Matrix4d>& parts, const cv::Mat& photo) {
  Mesh m = mesh;
  if (m.part_ids.empty() && !parts.empty()) VA_CHECK(parts.size() == 1);
  RenderScene scene(std::move(m));
  SceneTransforms tr;
  tr.scale = scale;
  if (static_cast<int>(parts.size()) == scene.num_parts()) tr.parts = parts;
  scene.SetTransforms(tr);
  RenderOptions ro;
  ro.shade = false;
  ro.ao_samples = 0;
  const GBuffer g = Render(scene, camera, ro);
  AlignedRender out;
  out.mask = g.mask.clone();
  if (!photo.empty()) {
    const cv::Mat normals = NormalsPreview(g.normal);
    out.overlay = photo.clone();
    cv::Mat blended;
    cv::addWeighted(photo, 0.35, normals, 0.65, 0.0, blended);
    blended.copyTo(out.overlay, g.mask);
  }
  return out;
}

double MaskIoU(const cv::Mat& a, const cv::Mat& b) {
  VA_CHECK(a.size() == b.size() && a.type() == CV_8UC1 && b.type() == CV_8UC1);
  const cv::Mat A = a != 0, B = b != 0;
  const int inter = cv::countNonZero(A & B), uni = cv::countNonZero(A | B);
  return uni == 0 ? 0.0 : static_cast<double>(inter) / uni;
}

// ---- JSON ----
namespace {
using nlohmann::json;
json MatricesJson(const std::vector<Eigen::Matrix4d>& ms) {
  json a = json::array();
  for (const auto& m : ms) {
    a.push_back(Matrix4ToJson(m));
  }
  return a;
}
json StageJson(const StageResult& s) {
  return {{"name", s.name}, {"shape", s.shape}, {"sample", s.sample}, {"camera", CameraToJson(s.camera)},
          {"scale", {s.scale.x(), s.scale.y(), s.scale.z()}}, {"parts", MatricesJson(s.parts)},
          {"score", s.score}, {"seconds", s.seconds}};
}
std::vector<Eigen::Matrix4d> MatricesFrom(const json& j) {
  std::vector<Eigen::Matrix4d> out;
  for (const auto& v : j) {
    out.push_back(Matrix4FromJson(v));
  }
  return out;
}
}  // namespace

nlohmann::json AlignmentResultToJson(const Alignment& a) {
  json stages = json::array();
  for (const auto& s : a.stages) stages.push_back(StageJson(s));
  return {{"format", "viewaug-alignment"},
          {"version", 1},
          {"image_id", a.image_id},
          {"object_index", a.object_index},
          {"class", a.class_name},
          {"box", {a.box.xmin, a.box.ymin, a.box.xmax, a.box.ymax}},
          {"width", a.width},
          {"height", a.height},
          {"shape", a.shape_spec},
          {"camera", CameraToJson(a.camera)},
          {"view", ViewToJson(a.view)},
          {"scale", {a.scale.x(), a.scale.y(), a.scale.z()}},
          {"parts", MatricesJson(a.parts)},
          {"mask_seconds", a.mask_seconds},
          {"stages", stages}};
}

Alignment AlignmentResultFromJson(const nlohmann::json& j, const std::string& what) {
  try {
    if (j.at("format").get<std::string>() != "viewaug-alignment")
      throw InputError(Str(what, ": not a viewaug alignment"));
    if (j.at("version").get<int>() != 1) throw InputError(Str(what, ": unsupported alignment version"));
    Alignment a;
    a.image_id = j.at("image_id").get<std::string>();
    a.object_index = j.at("object_index").get<int>();
    a.class_name = j.at("class").get<std::string>();
    const auto& b = j.at("box");
    if (b.size() != 4) throw std::invalid_argument("box needs 4 numbers");
    a.box = {b[0].get<double>(), b[1].get<double>(), b[2].get<double>(), b[3].get<double>()};
    a.width = j.at("width").get<int>();
    a.height = j.at("height").get<int>();
    a.shape_spec = j.at("shape").get<std::string>();
    a.camera = CameraFromJson(j.at("camera"));
    a.view = ViewFromJson(j.at("view"));
    a.scale = Vec3FromJson(j.at("scale"));
    a.parts = MatricesFrom(j.at("parts"));
    a.mask_seconds = j.at("mask_seconds").get<double>();
    for (const auto& s : j.at("stages")) {
      StageResult r;
      r.name = s.at("name").get<std::string>();
      r.shape = s.at("shape").get<int>();
      r.sample = s.at("sample").get<int>();
      r.camera = CameraFromJson(s.at("camera"));
      r.scale = Vec3FromJson(s.at("scale"));
      r.parts = MatricesFrom(s.at("parts"));
      r.score = s.at("score").get<double>();
      r.seconds = s.at("seconds").get<double>();
      a.stages.push_back(r);
    }
    return a;
  } catch (const InputError&) {
    throw;
  } catch (const std::exception& e) {
    throw InputError(Str(what, ": malformed alignment JSON (", e.what(), ")"));
  }
}

void WriteAlignmentJson(const std::string& path, const Alignment& a) {
  WriteFileAtomic(path, AlignmentResultToJson(a).dump(1) + "\n");
}

Alignment ReadAlignmentJson(const std::string& path) {
  const std::string text = ReadFile(path);
  json j;
  try {
    j = json::parse(text);
  } catch (const std::exception& e) {
    throw InputError(Str(path, ": not JSON (", e.what(), ")"));
  }
  return AlignmentResultFromJson(j, path);
}

}  // namespace viewaug
