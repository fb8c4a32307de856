#include "augment/align/align.h"

#include <algorithm>
#include <chrono>
#include <cmath>
#include <ctime>
#include <map>
#include <optional>

#include <opencv2/imgproc.hpp>

#include "augment/align/anneal.h"
#include "augment/align/cues.h"
#include "augment/mesh/import.h"
#include "augment/mesh/parts.h"
#include "augment/render/gbuffer.h"
#include "augment/render/preview.h"
#include "augment/render/scene.h"
#include "core/error.h"
#include "core/io.h"
#include "core/rng.h"
#include "augment/align/render_cost.h"

namespace viewaug {

using align_internal::RenderCost;
using align_internal::WindowCamera;
using align_internal::PartMoveCost;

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


double ProcessCpuSeconds() {
  timespec ts;
  clock_gettime(CLOCK_PROCESS_CPUTIME_ID, &ts);
  return ts.tv_sec + 1e-9 * ts.tv_nsec;
}

}  // namespace

bool FlipTakesTurned(const AlignCostOptions& co, double score, double alt_score, double cue, double alt_cue,
                     double margin, bool silent) {
  if (co.flip_silent_by_cost && silent) return alt_score < score;
  return alt_score <= score * (1 + co.flip_tolerance) && cue - alt_cue > margin;
}

AlignCostOptions AlignCostOptions::WithRearLightsCheck() const {
  AlignCostOptions o = *this;
  o.flip_check = true;
  o.flip_red_margin = 0.005;
  o.flip_red_lights = true;
  o.flip_tolerance = 0.25;
  o.flip_silent_by_cost = true;
  return o;
}

bool AlignCostOptions::Check(std::string* why) const {
  if (!(mask_iou_weight >= 0) || !std::isfinite(mask_iou_weight)) {
    if (why) *why = Str("AlignCostOptions.mask_iou_weight: ", mask_iou_weight, " must be >= 0");
    return false;
  }
  if (!(border_weight >= 0) || !std::isfinite(border_weight)) {
    if (why) *why = Str("AlignCostOptions.border_weight: ", border_weight, " must be >= 0");
    return false;
  }
  if (!(min_box_iou >= 0 && min_box_iou < 1)) {
    if (why) *why = Str("AlignCostOptions.min_box_iou: ", min_box_iou, " must be in [0, 1)");
    return false;
  }
  if (!(box_fit_weight >= 0) || !std::isfinite(box_fit_weight)) {
    if (why) *why = Str("AlignCostOptions.box_fit_weight: ", box_fit_weight, " must be >= 0");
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
  if (!(flip_red_margin >= 0) || !std::isfinite(flip_red_margin) || !(flip_end_fraction > 0) ||
      !(flip_end_fraction < 0.5) || flip_red_min_pixels < 0) {
    if (why) *why = "AlignCostOptions: flip_red_margin and flip_red_min_pixels must be >= 0, flip_end_fraction in (0, 0.5)";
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

namespace {

// What both GrabCut masks work on: the box's pixels (cleared on `exclude`) and GrabCut's frame
// (MaskFrame), the box grown by frame.context of its sides (the background model's sample)
// downscaled so that its longest side is at most frame.resolution px.
struct GrabCutFrame {
  cv::Rect box;   // the box's pixels in the photo
  cv::Mat inbox;  // CV_8U 0/1 photo size: the box minus `exclude`
  cv::Rect roi;   // the grown box in the photo
  double k = 1;   // roi -> crop scale
  cv::Mat crop;   // photo(roi) downscaled
  cv::Rect inner; // the box in the crop

  GrabCutFrame(const cv::Mat& photo, const Box& b, const cv::Mat& exclude, const MaskFrame& frame) {
    if (!exclude.empty())
      VA_CHECK(exclude.size() == photo.size() && exclude.type() == CV_8UC1, "exclude must be CV_8U photo-size");
    box = cv::Rect(cv::Point(std::max(0, static_cast<int>(std::lround(b.xmin - 1))),
                             std::max(0, static_cast<int>(std::lround(b.ymin - 1)))),
                   cv::Point(std::min(photo.cols, static_cast<int>(std::lround(b.xmax))),
                             std::min(photo.rows, static_cast<int>(std::lround(b.ymax)))));
    if (box.width <= 0 || box.height <= 0) throw InputError("query box is outside the photo");
    inbox = cv::Mat(photo.size(), CV_8UC1, cv::Scalar(0));
    inbox(box).setTo(1);
    if (!exclude.empty()) inbox.setTo(0, exclude);
    const int gx = static_cast<int>(box.width * frame.context) + 2, gy = static_cast<int>(box.height * frame.context) + 2;
    roi = cv::Rect(box.x - gx, box.y - gy, box.width + 2 * gx, box.height + 2 * gy) &
          cv::Rect(0, 0, photo.cols, photo.rows);
    k = std::min(1.0, static_cast<double>(frame.resolution) / std::max(roi.width, roi.height));
    cv::resize(photo(roi), crop, cv::Size(), k, k, cv::INTER_AREA);
    inner = cv::Rect(static_cast<int>((box.x - roi.x) * k), static_cast<int>((box.y - roi.y) * k),
                     static_cast<int>(box.width * k), static_cast<int>(box.height * k)) &
            cv::Rect(0, 0, crop.cols, crop.rows);
  }
  // A photo-size mask at the crop's resolution.
  cv::Mat ToCrop(const cv::Mat& m) const {
    cv::Mat c;
    cv::resize(m(roi), c, crop.size(), 0, 0, cv::INTER_NEAREST);
    return c;
  }
  // GrabCut's foreground (gc labels over the crop) back in the photo, within the box only.
  cv::Mat Foreground(const cv::Mat& gc) const {
    const cv::Mat fg = (gc == cv::GC_FGD) | (gc == cv::GC_PR_FGD);
    cv::Mat full;
    cv::resize(fg, full, roi.size(), 0, 0, cv::INTER_LINEAR);
    cv::Mat out(inbox.size(), CV_8UC1, cv::Scalar(0));
    out(roi).setTo(1, full > 127);
    cv::Mat clipped;
    cv::bitwise_and(out, inbox, clipped);  // never outside the box (nor on excluded pixels)
    return clipped;
  }
};

}  // namespace

cv::Mat QueryMask(const cv::Mat& photo, const Box& box, QueryMaskMethod method, const cv::Mat& exclude,
                  const MaskFrame& frame) {
  const bool excl = !exclude.empty();
  const GrabCutFrame f(photo, box, exclude, frame);
  const cv::Mat& mask = f.inbox;
  if (method == QueryMaskMethod::kBox) return mask;
  VA_CHECK(method == QueryMaskMethod::kGrabCut || method == QueryMaskMethod::kGuided, "QueryMask: method ",
           EnumName(method), " needs the annotation's mask");
  if (f.inner.width < 4 || f.inner.height < 4) return mask;
  cv::Mat gc, bgd, fgd;
  cv::setRNGSeed(12345);  // grabCut's GMM init uses OpenCV's RNG (kmeans): keep it repeatable
  if (!excl) {
    cv::grabCut(f.crop, gc, f.inner, bgd, fgd, 5, cv::GC_INIT_WITH_RECT);
  } else {
    // What GC_INIT_WITH_RECT sets up (probable foreground inside the box, sure background
    // outside), with the excluded pixels as sure background: the foreground colour model then
    // never learns an occluder's colours.
    gc = cv::Mat(f.crop.size(), CV_8UC1, cv::Scalar(cv::GC_BGD));
    gc(f.inner).setTo(cv::GC_PR_FGD);
    gc.setTo(cv::GC_BGD, f.ToCrop(exclude));
    if (cv::countNonZero(gc == cv::GC_PR_FGD) < 16) return mask;
    cv::grabCut(f.crop, gc, f.inner, bgd, fgd, 5, cv::GC_INIT_WITH_MASK);
  }
  const cv::Mat clipped = f.Foreground(gc);
  const int visible = excl ? cv::countNonZero(mask) : f.box.area();
  if (cv::countNonZero(clipped) < 0.15 * visible) return mask;
  return clipped;
}

cv::Mat GuidedQueryMask(const cv::Mat& photo, const Box& box, const cv::Mat& silhouette, const cv::Mat& exclude,
                        const MaskFrame& frame) {
  VA_CHECK(silhouette.size() == photo.size() && silhouette.type() == CV_8UC1, "silhouette must be CV_8U photo-size");
  const GrabCutFrame f(photo, box, exclude, frame);
  const cv::Mat box_c = f.ToCrop(f.inbox);
  cv::Mat sil = f.ToCrop(silhouette != 0);
  // The silhouette grown by about 3% of the box: a coarse pose is a few pixels off, and a thin
  // leg rendered one pixel aside must still seed the foreground model.
  const int grow = std::max(1, static_cast<int>(std::lround(0.03 * f.k * std::max(f.box.width, f.box.height))));
  cv::dilate(sil, sil, cv::getStructuringElement(cv::MORPH_ELLIPSE, cv::Size(2 * grow + 1, 2 * grow + 1)));
  cv::Mat gc(f.crop.size(), CV_8UC1, cv::Scalar(cv::GC_BGD));
  gc.setTo(cv::GC_PR_BGD, box_c);
  gc.setTo(cv::GC_PR_FGD, sil & box_c);
  const int fg0 = cv::countNonZero(gc == cv::GC_PR_FGD), bg0 = cv::countNonZero(gc == cv::GC_PR_BGD);
  // The fallback is a GrabCut run of its own: made only when it is returned.
  const auto fallback = [&] { return QueryMask(photo, box, QueryMaskMethod::kGrabCut, exclude, frame); };
  if (fg0 < 16 || bg0 + cv::countNonZero(gc == cv::GC_BGD) < 16) return fallback();
  cv::Mat bgd, fgd;
  cv::setRNGSeed(12345);
  cv::grabCut(f.crop, gc, cv::Rect(), bgd, fgd, 5, cv::GC_INIT_WITH_MASK);
  const cv::Mat clipped = f.Foreground(gc);
  if (cv::countNonZero(clipped) < 0.05 * cv::countNonZero(f.inbox)) return fallback();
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
  if (options.mask == QueryMaskMethod::kAnnotation) {
    if (query.mask.empty())
      throw InputError(Str(query.image_id, ": alignment mask \"annotation\" needs a mask"));
    if (query.mask.size() != size || query.mask.type() != CV_8UC1)
      throw InputError(Str(query.image_id, " object ", query.object_index, ": mask must be CV_8U ", size.width,
                           "x", size.height, " (the photo's size)"));
    cv::Mat m = query.mask != 0;
    if (!query.exclude.empty()) m.setTo(0, query.exclude);
    return m;
  }
  return QueryMask(query.photo, query.box, options.mask, query.exclude, options.mask_frame);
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
  cost->ro.planes = kPlaneRadiance;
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

namespace {

// What every stage of one AlignObject call reads: the query and its features.
struct QueryFeatures {
  explicit QueryFeatures(const AlignQuery& q) : query(q) {}
  const AlignQuery& query;
  PixelBox box;      // the query box in pixels
  HogGrid grid;      // its HOG grid (ChooseGrid)
  cv::Mat lum;       // PhotoLuminance
  cv::Mat mask_img;  // MaskImage of the query mask (MakeQueryMask)
};

// a) coarse: the pruned samples of the query's class (pruning widened until some remain), scored
// by calibrated LDA; with baselines, also the best luminance-only LDA and nearest raw FHOG ones.
struct CoarseResult {
  int best = -1, best_nn = -1, best_lda = -1;
  double best_score = -1e300, best_distance = 1e300, best_lda_score = -1e300;
  // The candidates' coarse scores (luminance + mask LDA) and sample indices, for FineStarts.
  std::vector<std::pair<double, int>> scored;
};

CoarseResult CoarseStage(const ShapeViewDatabase& db, const QueryFeatures& q, const AlignmentOptions& options,
                         bool baselines) {
  std::vector<int> cand;
  for (double p = options.prune_cells; cand.empty() && p <= kMaxPruneCells; p = p * 2 + 1) {
    for (int i : db.Prune(q.grid, p))
      if (q.query.class_name.empty() || db.shapes[db.samples[i].shape].class_name == q.query.class_name)
        cand.push_back(i);
  }
  if (cand.empty())
    throw InputError(Str("shape-view database has no samples for class '", q.query.class_name, "'"));
  std::map<HogGrid, std::pair<FhogMap, FhogMap>> qfeat;  // luminance and mask FHOG per sample grid
  for (int i : cand) {
    const HogGrid& g = db.samples[i].grid;
    if (!qfeat.count(g))
      qfeat[g] = {BoxFeatures(q.lum, q.box, g, db.cell_size), BoxFeatures(q.mask_img, q.box, g, db.cell_size)};
  }
  CoarseResult r;
  for (int i : cand) {
    const ShapeViewSample& s = db.samples[i];
    const auto& f = qfeat.at(s.grid);
    const double sl = s.lum.Score(f.first);
    const double sc = sl + s.mask.Score(f.second);
    if (sc > r.best_score) r.best_score = sc, r.best = i;
    r.scored.emplace_back(sc, i);
    if (baselines) {
      if (sl > r.best_lda_score) r.best_lda_score = sl, r.best_lda = i;
      const double d = MeanSquaredDistance(s.luminance, f.first);
      if (d < r.best_distance) r.best_distance = d, r.best_nn = i;
    }
  }
  return r;
}

// The render-and-compare state the fine, flip and part stages share: the coarse shape's scene,
// the cost against the query, the annealing stream.
struct RefineState {
  RenderScene scene;
  RenderCost cost;
  Rng rng;
  Eigen::Vector3d o0;  // the unscaled shape's box centre
  AnnealOptions anneal;
  const AlignCostOptions& cost_options;
  const AlignmentOptions& options;  // its fine_space, fine_prior and part_limits

  RefineState(const Mesh& mesh, const QueryFeatures& q, const AlignmentOptions& options,
              const AlignCostOptions& co, const std::string& envmap, uint64_t seed)
      : scene(mesh),
        rng(DeriveSeed(seed, q.query.image_id, q.query.object_index)),
        o0(mesh.Bounds().Center().cast<double>()),
        cost_options(co),
        options(options) {
    SetUpCost(&cost, scene, q.query, q.lum, q.mask_img, q.box, q.grid, options, co, envmap);
    anneal.params_per_move = options.fine_params_per_move;
  }

  // The render cost of `camera` with the whole shape stretched by `scale`.
  double CostAt(const Camera& camera, const Eigen::Vector3d& scale) {
    SceneTransforms tr;
    tr.scale = scale;
    scene.SetTransforms(tr);
    return cost(camera);
  }

  // Anneals the 10 fine parameters (FineSpace) from (start, s0) for `iterations`; sets the best
  // state and the start's cost (with the prior, which is 0 there) and returns the best state's
  // render cost without the prior, so the part stage starts from exactly this score and
  // score <= start_score still holds.
  double AnnealFine(const Camera& start, const Eigen::Vector3d& s0, int iterations, Camera* cam,
                    Eigen::Vector3d* scale, double* start_cost) {
    const FineSpace& space = options.fine_space;
    const std::vector<double> bound = space.Bounds();
    std::vector<double> lo(bound.size());
    for (size_t i = 0; i < bound.size(); ++i) lo[i] = -bound[i];
    const FineBase base = MakeFineBase(start, o0, s0);
    AnnealOptions fo = anneal;
    fo.iterations = iterations;
    const AnnealResult res = Anneal(
        std::vector<double>(10, 0.0), space.Steps(), lo, bound,
        [&](const std::vector<double>& x) {
          Eigen::Vector3d s;
          const Camera c = FineCamera(base, x, &s);
          double prior = 0;
          for (size_t i = 0; i < x.size(); ++i) prior += (x[i] / bound[i]) * (x[i] / bound[i]);
          return CostAt(c, s) + options.fine_prior * prior;
        },
        fo, &rng);
    *cam = FineCamera(base, res.best, scale);
    *start_cost = res.initial_cost;
    if (options.fine_prior == 0) return res.best_cost;
    return CostAt(*cam, *scale);
  }
};

// The front/rear check (issue 22) after fine: the fine result turned by 180 degrees about its
// vertical axis has nearly the same silhouette when seen from the side; the turned one replaces
// `cur` when its fine cost is not much worse and its appearance (cues.h) matches the photo
// better (`invert`: the other one). `cur` becomes the "flip" stage either way.
void FlipStage(RefineState& st, const QueryFeatures& q, bool invert, StageResult* cur) {
  const AlignCostOptions& co = st.cost_options;
  StageResult alt = *cur;
  alt.camera = TurnedCamera(cur->camera, cur->scale.cwiseProduct(st.o0));
  double alt_start = 0;
  if (co.flip_iterations > 0)
    alt.score = st.AnnealFine(alt.camera, cur->scale, co.flip_iterations, &alt.camera, &alt.scale, &alt_start);
  else
    alt.score = st.CostAt(alt.camera, alt.scale);
  const RenderCost& cost = st.cost;
  // m_cur, m_alt: each hypothesis's cue, lower is better; the turned one must win by `margin`.
  double m_cur = 0, m_alt = 0, margin = 0;
  bool silent = false;  // the red cue says nothing either way
  if (co.flip_red_margin > 0) {
    // Red-rear cue, at twice the cost's resolution (rear lights are a few pixels wide).
    const int W = 2 * cost.Width(), H = 2 * cost.Height();
    const cv::Mat photo2 = SampleWindowColour(q.query.photo, cost.window, W, H);
    const cv::Mat cover = WindowCover(q.mask_img, cost.window, W, H, cost.ignore);
    auto ends = [&](const Camera& c, const Eigen::Vector3d& s) {
      return RedRearEnds(st.scene, WindowCamera(c, cost.window, W, H), s, cost.ro, photo2, cover, co.flip_end_fraction);
    };
    const EndRedness e_cur = ends(cur->camera, cur->scale), e_alt = ends(alt.camera, alt.scale);
    auto contrast = [&](const EndRedness& e) {
      return co.flip_red_lights ? e.LightContrast(co.flip_red_min_pixels) : e.Contrast();
    };
    m_cur = -contrast(e_cur);
    m_alt = -contrast(e_alt);
    margin = co.flip_red_margin;
    silent = co.flip_red_lights && !e_cur.AnyLit(co.flip_red_min_pixels) && !e_alt.AnyLit(co.flip_red_min_pixels);
  } else {
    const cv::Mat photo_window = SampleWindowColour(q.query.photo, cost.window, cost.Width(), cost.Height());
    const cv::Mat cover = WindowCover(q.mask_img, cost.window, cost.Width(), cost.Height(), cost.ignore);
    AppearanceWeights aw;
    aw.chroma = co.flip_chroma;
    aw.luminance = co.flip_luminance;
    auto appearance = [&](const Camera& c, const Eigen::Vector3d& s) {
      SceneTransforms tr;
      tr.scale = s;
      st.scene.SetTransforms(tr);
      const GBuffer g = Render(st.scene, WindowCamera(c, cost.window, cost.Width(), cost.Height()), cost.ro);
      return AppearanceDistance(photo_window, g.radiance, g.mask & cover, cost.cell, aw);
    };
    m_cur = appearance(cur->camera, cur->scale);
    m_alt = appearance(alt.camera, alt.scale);
  }
  const double start = cur->score;
  cur->alt_score = alt.score;
  cur->appearance = m_cur;
  cur->alt_appearance = m_alt;
  alt.alt_score = cur->score;
  alt.appearance = m_alt;
  alt.alt_appearance = m_cur;
  const bool take = FlipTakesTurned(co, cur->score, alt.score, m_cur, m_alt, margin, silent);
  if (take != invert) *cur = alt;
  cur->name = "flip";
  cur->start_score = start;
}

// c) per part: part_passes passes, each annealing one random part's 9 parameters (PartLimits)
// with the camera fixed; a pass keeps its result only if it lowers the cost (scored on
// incremental renders, PartMoveCost: the same costs). `start_cost` is the render cost of `cur`
// as it is when known (after fine); rendered when not.
void PartStage(RefineState& st, const Mesh& mesh, const AlignmentOptions& options, std::optional<double> start_cost,
               StageResult* cur) {
  const PartLimits& lim = st.options.part_limits;
  const auto infos = DescribeParts(mesh);
  const int P = st.scene.num_parts();
  std::vector<std::vector<double>> px(P, std::vector<double>(9, 0.0));
  std::vector<Eigen::Matrix4d> mats(P, Eigen::Matrix4d::Identity());
  SceneTransforms tr;
  tr.scale = cur->scale;
  tr.parts = mats;
  st.scene.SetTransforms(tr);
  double current = start_cost ? *start_cost : st.cost(cur->camera);
  cur->start_score = current;
  std::vector<double> step(9), lo(9), hi(9);
  for (int k = 0; k < 9; ++k) {
    const double l = k < 3 ? lim.rotation : k < 6 ? lim.translation : lim.log_scale;
    step[k] = k < 3 ? lim.rotation_step : k < 6 ? lim.translation_step : lim.log_scale_step;
    lo[k] = -l;
    hi[k] = l;
  }
  AnnealOptions po = st.anneal;
  po.iterations = options.part_iterations;
  PartMoveCost moves(st.cost, cur->camera);  // incremental renders of one part's moves
  bool moved = true;                          // mats changed since moves' last Begin
  for (int pass = 0; pass < options.part_passes; ++pass) {
    const int j = static_cast<int>(st.rng.UniformInt(P));
    const Eigen::Vector3d centre = infos[j].bounds.Center().cast<double>();
    tr.parts = mats;
    st.scene.SetTransforms(tr);
    moves.Begin(j, moved);
    moved = false;
    const AnnealResult res = Anneal(
        px[j], step, lo, hi,
        [&](const std::vector<double>& x) {
          tr.parts = mats;
          tr.parts[j] = PartMatrix(centre, x);
          st.scene.SetTransforms(tr);
          return moves();
        },
        po, &st.rng, current);  // the pass starts from the current state, whose cost is known
    if (res.best_cost < current) {
      current = res.best_cost;
      px[j] = res.best;
      mats[j] = PartMatrix(centre, res.best);
      moved = true;
    }
  }
  cur->name = "part";
  cur->parts = mats;
  cur->score = current;
}

}  // namespace

Alignment AlignObject(const ShapeViewDatabase& db, ShapeLibrary& shapes, const AlignQuery& query,
                      const AlignmentOptions& options, uint64_t seed, const AlignStages& stages,
                      const std::string& envmap, const AlignCostOptions& cost_options) {
  VA_CHECK(query.photo.type() == CV_8UC3, "photo must be BGR 8-bit");
  {
    std::string why;
    VA_CHECK(cost_options.Check(&why), why);
    VA_CHECK(options.Check(&why), "AlignmentOptions: ", why);
  }
  Alignment out;
  out.image_id = query.image_id;
  out.object_index = query.object_index;
  out.class_name = query.class_name;
  out.box = query.box;
  out.width = query.photo.cols;
  out.height = query.photo.rows;
  QueryFeatures q(query);
  q.box = ToPixelBox(query.box);
  if (q.box.w < options.min_box_px || q.box.h < options.min_box_px)
    throw InputError(Str(query.image_id, " object ", query.object_index, ": box ", q.box.w, "x", q.box.h,
                         " px is smaller than min_box_px ", options.min_box_px));
  if (q.box.x0 >= out.width || q.box.y0 >= out.height || q.box.x0 + q.box.w <= 0 || q.box.y0 + q.box.h <= 0)
    throw InputError(Str(query.image_id, " object ", query.object_index, ": box is outside the photo"));

  auto t0 = Clock::now();
  const cv::Mat qmask = MakeQueryMask(query, options);
  q.lum = PhotoLuminance(query.photo);
  q.mask_img = MaskImage(qmask);
  out.mask_seconds = Since(t0);

  // Each stage's clocks: wall and process CPU seconds since Start().
  double cpu0 = 0;
  auto start = [&] {
    t0 = Clock::now();
    cpu0 = ProcessCpuSeconds();
  };
  auto finish = [&](StageResult* r) {
    r->seconds = Since(t0);
    r->cpu_seconds = ProcessCpuSeconds() - cpu0;
  };

  start();
  q.grid = ChooseGrid(q.box.w, q.box.h, db.hog_cells, db.max_side);
  const CoarseResult coarse = CoarseStage(db, q, options, stages.baselines);
  StageResult timed;
  finish(&timed);
  auto detection_stage = [&](const std::string& name, int i, double score) {
    StageResult r;
    r.name = name;
    r.sample = i;
    r.shape = db.samples[i].shape;
    r.camera = SampleToPhoto(db.samples[i], q.box, out.width, out.height);
    r.score = score;
    r.seconds = timed.seconds;  // shared by the three detection stages
    r.cpu_seconds = timed.cpu_seconds;
    out.stages.push_back(r);
  };
  if (stages.baselines) {
    detection_stage("nn", coarse.best_nn, coarse.best_distance);
    detection_stage("lda", coarse.best_lda, coarse.best_lda_score);
  }
  std::vector<int> starts;  // the fine stage's starts (FineStarts)
  if (options.mask == QueryMaskMethod::kGuided) {
    // The first coarse alignment's silhouette seeds a second GrabCut, and the coarse search
    // runs again with that mask (the render and GrabCut count as the mask's time, the second
    // search as the coarse stage's).
    const auto t1 = Clock::now();
    const ShapeViewSample& s0 = db.samples[coarse.best];
    const cv::Mat sil = RenderAlignment(*shapes.Get(s0.shape), SampleToPhoto(s0, q.box, out.width, out.height),
                                        Eigen::Vector3d::Ones(), {}, cv::Mat())
                            .mask;
    const cv::Mat guided = GuidedQueryMask(query.photo, query.box, sil, query.exclude, options.mask_frame);
    q.mask_img = MaskImage(guided);
    if (stages.query_mask) *stages.query_mask = guided;
    out.mask_seconds += Since(t1);
    start();
    const CoarseResult again = CoarseStage(db, q, options, false);
    StageResult second;
    finish(&second);
    timed.seconds += second.seconds;
    timed.cpu_seconds += second.cpu_seconds;
    detection_stage("coarse", again.best, again.best_score);
    starts = FineStarts(db, again.scored, stages.fine ? options.fine_hypotheses : 1, options.fine_hypothesis_azimuth);
  } else {
    if (stages.query_mask) *stages.query_mask = qmask;
    detection_stage("coarse", coarse.best, coarse.best_score);
    starts = FineStarts(db, coarse.scored, stages.fine ? options.fine_hypotheses : 1, options.fine_hypothesis_azimuth);
  }
  StageResult cur = out.stages.back();
  VA_CHECK(starts.front() == cur.sample);  // FineStarts' order breaks ties as CoarseStage does

  if (stages.fine || stages.part) {
    start();
    std::shared_ptr<const Mesh> mesh = shapes.Get(cur.shape);
    auto st = std::make_unique<RefineState>(*mesh, q, options, cost_options, envmap, seed);
    // b) fine: view, FOV and stretch, from each start (starts[0] = the coarse result, with the
    // object's own stream: one start is the paper's stage, bit for bit); the lowest fine cost
    // wins and its state goes on.
    if (stages.fine) {
      cur.name = "fine";
      cur.score = st->AnnealFine(cur.camera, Eigen::Vector3d::Ones(), options.fine_iterations, &cur.camera,
                                 &cur.scale, &cur.start_score);
      for (size_t h = 1; h < starts.size(); ++h) {
        StageResult alt = cur;
        alt.sample = starts[h];
        alt.shape = db.samples[starts[h]].shape;
        const auto alt_mesh = shapes.Get(alt.shape);
        auto alt_st = std::make_unique<RefineState>(*alt_mesh, q, options, cost_options, envmap,
                                                    DeriveSeed(seed, "fine hypothesis", static_cast<int64_t>(h)));
        alt.score = alt_st->AnnealFine(SampleToPhoto(db.samples[starts[h]], q.box, out.width, out.height),
                                       Eigen::Vector3d::Ones(),
                                       options.fine_hypothesis_iterations > 0 ? options.fine_hypothesis_iterations
                                                                              : options.fine_iterations,
                                       &alt.camera, &alt.scale, &alt.start_score);
        if (alt.score < cur.score) {
          cur = alt;
          mesh = alt_mesh;
          st = std::move(alt_st);
        }
      }
      finish(&cur);
      out.stages.push_back(cur);
    }
    if (stages.fine && cost_options.flip_check) {
      start();
      FlipStage(*st, q, stages.invert_flip, &cur);
      finish(&cur);
      out.stages.push_back(cur);
    }
    if (stages.part && st->scene.num_parts() > 1) {
      start();
      // After fine (and flip) the start state's render cost is known (renders are deterministic).
      PartStage(*st, *mesh, options, stages.fine ? std::optional<double>(cur.score) : std::nullopt, &cur);
      finish(&cur);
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

std::vector<int> FineStarts(const ShapeViewDatabase& db, std::vector<std::pair<double, int>> scored, int count,
                            double azimuth_deg) {
  VA_CHECK(!scored.empty() && count >= 1);
  const auto better = [](const auto& a, const auto& b) {
    return a.first != b.first ? a.first > b.first : a.second < b.second;
  };
  // One start (the default, every object): the top sample, without sorting every candidate.
  if (count == 1) return {std::min_element(scored.begin(), scored.end(), better)->second};
  std::sort(scored.begin(), scored.end(), better);
  std::vector<int> starts;
  for (const auto& [score, i] : scored) {
    if (static_cast<int>(starts.size()) >= count) break;
    const ShapeViewSample& s = db.samples.at(i);
    const bool near = std::any_of(starts.begin(), starts.end(), [&](int j) {
      const ShapeViewSample& t = db.samples[j];
      return t.shape == s.shape && AzimuthErrorDeg(s.view.azimuth, t.view.azimuth) < azimuth_deg;
    });
    if (!near) starts.push_back(i);
  }
  return starts;
}

double MaskIoU(const cv::Mat& a, const cv::Mat& b) {
  VA_CHECK(a.size() == b.size() && a.type() == CV_8UC1 && b.type() == CV_8UC1);
  const cv::Mat A = a != 0, B = b != 0;
  const int inter = cv::countNonZero(A & B), uni = cv::countNonZero(A | B);
  return uni == 0 ? 0.0 : static_cast<double>(inter) / uni;
}

}  // namespace viewaug
