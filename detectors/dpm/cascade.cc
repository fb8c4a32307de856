#include "detectors/dpm/cascade.h"

#include <algorithm>
#include <cmath>
#include <cstdint>
#include <limits>
#include <memory>
#include <numeric>
#include <type_traits>

#include <opencv2/core.hpp>

#include "core/error.h"
#include "core/io.h"
#include "core/parallel.h"

namespace viewaug {

namespace {

constexpr double kInf = std::numeric_limits<double>::infinity();


// Valid root positions [lo, hi) along one axis: those whose part anchor 2 r + off lies in
// [0, n), clipped to [0, count) (distance_transform.cc's AnchorRange).
void AnchorRange(int off, int n, int count, int* lo, int* hi) {
  auto floor_div2 = [](int v) { return v >= 0 ? v / 2 : -((-v + 1) / 2); };
  *lo = std::max(0, -floor_div2(off));
  *hi = std::min(count, floor_div2(n - 1 - off) + 1);
  if (*hi < *lo) *hi = *lo;
}

// Channels of a projected cell: dims + 1 rounded up to a multiple of 8, so that the batched
// AVX kernels of CorrelateBatch apply (6-column filters: 48 floats a row).
int ProjectedChannels(int dims) { return (dims + 1 + 7) / 8 * 8; }

// A map's cells projected on the basis: dims values P x, then |x - P'P x|, then zeros.
// The residual norm comes from |x|^2 - |P x|^2 (orthonormal basis rows), plus a margin for the
// float cancellation (1e-5 |x|^2, above the ~4e-6 |x|^2 rounding of the two sums), so it never
// falls below the true norm: it only enters upper bounds (Cauchy-Schwarz), never scores.
FhogMap Project(const FhogMap& map, const DpmCascade& cas) {
  const int d = cas.dims, ch = cas.channels, och = ProjectedChannels(d);
  FhogMap out(map.rows, map.cols, och);
  // Basis transposed to ch rows of och floats (zeros past d): the projection of a cell is then
  // ch multiply-adds of one och-wide row, which the compiler vectorises.
  std::vector<float> bt(static_cast<size_t>(ch) * och, 0.f);
  for (int k = 0; k < d; ++k)
    for (int j = 0; j < ch; ++j) bt[static_cast<size_t>(j) * och + k] = cas.basis[static_cast<size_t>(k) * ch + j];
  const size_t cells = static_cast<size_t>(map.rows) * map.cols;
  const float* __restrict in = map.data.data();
  float* __restrict o = out.data.data();
  const float* __restrict b = bt.data();
  // kW: the accumulator width, och when it is 8 (dims <= 7, the usual case: a fixed-width
  // inner loop), else 40 = ProjectedChannels(32), the largest.
  auto run = [&](auto width) {
    constexpr int kW = decltype(width)::value;
    for (size_t i = 0; i < cells; ++i, in += map.channels, o += och) {
      float acc[kW] = {};
      float xx = 0;
      for (int j = 0; j < ch; ++j) {
        const float x = in[j];
        xx += x * x;
        const float* bj = b + static_cast<size_t>(j) * och;
        for (int k = 0; k < kW; ++k)
          if (kW == 8 || k < och) acc[k] += x * bj[k];
      }
      float pp = 0;
      for (int k = 0; k < d; ++k) {
        o[k] = acc[k];
        pp += acc[k] * acc[k];
      }
      o[d] = std::sqrt(std::max(0.f, xx - pp) + 1e-5f * xx);
    }
  };
  if (och == 8)
    run(std::integral_constant<int, 8>());
  else
    run(std::integral_constant<int, 40>());
  return out;
}

// The part's distance-transformed value at displacement (dx, dy) = q - anchor, with the
// arithmetic of distance_transform.cc's Dt1dAt (x pass then y pass, each in double, rounded to
// float), so the maximum over q equals ScoreLevel's transformed response bit for bit.
inline float DefContrib(float resp, const std::array<double, 4>& def, int dx, int dy) {
  const double ddx = dx, ddy = dy;
  const float tx = static_cast<float>(resp - (def[0] * ddx + def[1] * ddx * ddx));
  return static_cast<float>(tx - (def[2] * ddy + def[3] * ddy * ddy));
}
inline double DefCost(const std::array<double, 4>& def, int dx, int dy) {
  return def[0] * dx + def[1] * dx * static_cast<double>(dx) + def[2] * dy +
         def[3] * dy * static_cast<double>(dy);
}

// Lazily filled responses of one part filter on one part level (response-map coordinates).
struct PartCache {
  int rows = 0, cols = 0;
  std::vector<uint8_t> flags;        // bit 0: pca/bound known, bit 1: full known
  std::unique_ptr<float[]> pca, bound, full;
  void Init(int r, int c) {
    rows = r;
    cols = c;
    const size_t n = static_cast<size_t>(r) * c;
    flags.assign(n, 0);
    pca.reset(new float[n]);
    bound.reset(new float[n]);
    full.reset(new float[n]);
  }
};

// One component on one root level: the stage-by-stage scoring of hypotheses.
class ComponentLevel {
 public:
  ComponentLevel(const DpmModel& m, const DpmCascade& cas, const FhogPyramid& pyr,
                 const std::vector<FhogMap>& proj, int level, int comp)
      : m_(m), cas_(cas), c_(m.components[comp]), cc_(cas.components[comp]),
        rl_(pyr.levels[level]), pl_(pyr.levels[level - pyr.interval]),
        proj_root_(proj[level]), proj_part_(proj[level - pyr.interval]) {
    const int rrows = rl_.map.rows - c_.root.rows + 1, rcols = rl_.map.cols - c_.root.cols + 1;
    if (rrows <= 0 || rcols <= 0 || c_.root.empty()) return;
    x_lo_ = 0, x_hi_ = rcols, y_lo_ = 0, y_hi_ = rrows;
    off_x_ = PartLevelCell(0, rl_.pad_x, pl_.pad_x);
    off_y_ = PartLevelCell(0, rl_.pad_y, pl_.pad_y);
    caches_.resize(c_.parts.size());
    for (size_t i = 0; i < c_.parts.size(); ++i) {
      const FhogMap& f = c_.parts[i].filter;
      const int pr = pl_.map.rows - f.rows + 1, pc = pl_.map.cols - f.cols + 1;
      if (pr <= 0 || pc <= 0 || f.empty()) return;  // -infinity everywhere, as ScoreLevel
      int lo, hi;
      AnchorRange(off_x_ + c_.parts[i].anchor_x, pc, rcols, &lo, &hi);
      x_lo_ = std::max(x_lo_, lo);
      x_hi_ = std::min(x_hi_, hi);
      AnchorRange(off_y_ + c_.parts[i].anchor_y, pr, rrows, &lo, &hi);
      y_lo_ = std::max(y_lo_, lo);
      y_hi_ = std::min(y_hi_, hi);
      part_rows_.push_back(pr);
      part_cols_.push_back(pc);
    }
    if (x_hi_ <= x_lo_ || y_hi_ <= y_lo_) return;
    valid_ = true;
    std::vector<ScoreMap> r;
    CorrelateBatch(proj_root_, {&cc_.root}, &r);
    root_pca_ = std::move(r[0]);
    bias_ = static_cast<float>(c_.bias * m_.bias_feature);
    pca_contrib_.resize(c_.parts.size());
    pca_dt_.resize(c_.parts.size());
  }

  bool valid() const { return valid_; }
  int x_lo() const { return x_lo_; }
  int x_hi() const { return x_hi_; }
  int y_lo() const { return y_lo_; }
  int y_hi() const { return y_hi_; }

  // Records stage `stage` (stage_, partials) and whether `partial` passes its threshold
  // (always when !prune or there are no offsets).
  bool Pass(size_t stage, double partial, double threshold, bool prune, std::vector<double>* partials) {
    if (partials) partials->push_back(partial);
    stage_ = static_cast<int>(stage);
    if (!prune || cas_.offsets.empty()) return true;
    const double base = std::isnan(cas_.threshold_base) ? threshold : cas_.threshold_base;
    return partial >= base + cas_.offsets[stage];
  }

  // The PCA stages 0..parts at root position (rx, ry) (inside the valid range): PCA root +
  // bias, then each PCA part term. prune: returns false as soon as a partial score is below
  // its stage threshold. partials (optional) gets every stage's partial score; *partial the
  // last one. stage_ = the last stage reached.
  bool PcaStages(int rx, int ry, double threshold, bool prune, std::vector<double>* partials,
                 double* partial_out) {
    const size_t np = c_.parts.size();
    auto pass = [&](size_t stage, double partial) { return Pass(stage, partial, threshold, prune, partials); };
    root_p_ = root_pca_.at(ry, rx);
    double partial = static_cast<double>(root_p_) + bias_;
    if (!pass(0, partial)) return false;
    for (size_t i = 0; i < np; ++i) {
      const double best = PcaDt(i).at(ry, rx);
      pca_contrib_[i] = best;
      partial += best;
      if (!pass(1 + i, partial)) return false;
    }
    *partial_out = partial;
    return true;
  }

  // Runs every stage at root position (rx, ry): PcaStages, then the full root, then each
  // exact part term. prune and partials as PcaStages. On true, *score is the model score
  // (float, ScoreLevel's summation order) and px/py the part positions (part-level cells).
  bool Run(int rx, int ry, double threshold, bool prune, std::vector<double>* partials,
           float* score, std::vector<int>* px, std::vector<int>* py) {
    const size_t np = c_.parts.size();
    auto pass = [&](size_t stage, double partial) { return Pass(stage, partial, threshold, prune, partials); };
    double partial = 0;
    if (!PcaStages(rx, ry, threshold, prune, partials, &partial)) return false;
    const float root_f = ScoreFilterAt(rl_.map, c_.root, ry, rx);
    partial += static_cast<double>(root_f) - root_p_;
    if (np > 0 && !pass(np + 1, partial)) return false;
    float s = root_f;
    s += bias_;
    px->resize(np);
    py->resize(np);
    for (size_t i = 0; i < np; ++i) {
      const DpmPart& part = c_.parts[i];
      const int ax = 2 * rx + off_x_ + part.anchor_x, ay = 2 * ry + off_y_ + part.anchor_y;
      const float v = ExactPart(i, ax, ay, &(*px)[i], &(*py)[i]);
      s += v;
      partial += static_cast<double>(v) - pca_contrib_[i];
      if (i + 1 < np && !pass(np + 2 + i, partial)) return false;
    }
    if (partials) partials->push_back(s);  // the last stage: the score itself
    stage_ = static_cast<int>(2 * np + 1);
    *score = s;
    return true;
  }

 private:
  // The PCA part term of every root position of the level (dense PCA response, then the
  // distance transform at the anchors, as ScoreLevel does with the full response).
  const ScoreMap& PcaDt(size_t i) {
    if (pca_resp_.empty()) {  // all parts of the component at once (shared map loads)
      std::vector<const FhogMap*> fs;
      for (const FhogMap& f : cc_.parts_approx) fs.push_back(&f);
      CorrelateBatch(proj_part_, fs, &pca_resp_);
    }
    if (pca_dt_[i].v.empty()) {
      const ScoreMap& resp = pca_resp_[i];
      ScoreMap& out = pca_dt_[i];
      out.rows = root_pca_.rows;
      out.cols = root_pca_.cols;
      out.v.assign(static_cast<size_t>(out.rows) * out.cols, 0.f);
      AddPartAtAnchors(resp, c_.parts[i], off_x_, off_y_, &out, nullptr, nullptr);
    }
    return pca_dt_[i];
  }
  PartCache& Cache(size_t i) {
    if (caches_[i].flags.empty()) caches_[i].Init(part_rows_[i], part_cols_[i]);
    return caches_[i];
  }
  // PCA score of part i at q, and the upper bound of its full score there.
  float Pca(size_t i, int qx, int qy, float* bound = nullptr) {
    PartCache& pc = Cache(i);
    const size_t at = static_cast<size_t>(qy) * pc.cols + qx;
    if (!(pc.flags[at] & 1)) {
      const FhogMap& f = cc_.parts[i];
      const int d1 = f.channels, d = cas_.dims;
      float sp = 0, sr = 0;
      for (int fy = 0; fy < f.rows; ++fy) {
        const float* m = proj_part_.cell(qy + fy, qx);
        const float* wf = f.cell(fy, 0);
        for (int fx = 0; fx < f.cols; ++fx, m += d1, wf += d1) {
          for (int k = 0; k < d; ++k) sp += m[k] * wf[k];
          sr += m[d] * wf[d];
        }
      }
      pc.pca[at] = sp;
      // Margin for the float rounding of both sums (the bound must hold for the float score).
      const float ub = sp + sr;
      pc.bound[at] = ub + 1e-3f + 1e-4f * std::fabs(ub);
      pc.flags[at] |= 1;
    }
    if (bound) *bound = pc.bound[at];
    return pc.pca[at];
  }
  float Full(size_t i, int qx, int qy) {
    PartCache& pc = Cache(i);
    const size_t at = static_cast<size_t>(qy) * pc.cols + qx;
    if (!(pc.flags[at] & 2)) {
      pc.full[at] = ScoreFilterAt(pl_.map, c_.parts[i].filter, qy, qx);
      pc.flags[at] |= 2;
    }
    return pc.full[at];
  }
  // max over every q of the part response of the map minus the deformation cost (the
  // distance transform at the anchor), by branch and bound; (*qx, *qy) = the maximiser.
  // First within the PCA window (full scores only where the bound can beat the best so far);
  // the result is certified when no q outside the window can beat it, since there
  // part(q) - def(q) <= part_upper - (min deformation cost outside the window); otherwise
  // every q with def(q) <= part_upper - best is searched (rare for trained models).
  float ExactPart(size_t i, int ax, int ay, int* bqx, int* bqy) {
    const DpmPart& part = c_.parts[i];
    const auto& def = part.def;
    const int w = cas_.window;
    const int x0 = std::max(0, ax - w), x1 = std::min(part_cols_[i] - 1, ax + w);
    const int y0 = std::max(0, ay - w), y1 = std::min(part_rows_[i] - 1, ay + w);
    // Where def(q) > part_upper - part(anchor) nothing beats the anchor.
    const float at_anchor = DefContrib(Full(i, ax, ay), def, 0, 0);
    float best = Search(i, ax, ay, x0, x1, y0, y1, cc_.part_upper[i] - at_anchor, bqx, bqy);
    const double R = cc_.part_upper[i] - best;
    if (!(R >= MinCostOutside(def, w))) return best;
    ++fallbacks_;
    auto range = [](double a, double b, double r, int* lo, int* hi) {
      // a d + b d^2 <= r  <=>  d in [(-a - sqrt(a^2 + 4 b r)) / 2b, (-a + sqrt(...)) / 2b]
      const double disc = a * a + 4 * b * r;
      if (disc < 0) {
        *lo = 1;
        *hi = 0;
        return;
      }
      const double sq = std::sqrt(disc);
      *lo = static_cast<int>(std::ceil((-a - sq) / (2 * b)));
      *hi = static_cast<int>(std::floor((-a + sq) / (2 * b)));
    };
    // min over dy of the y terms is -def2^2 / (4 def3), which bounds the x range (and
    // symmetrically the y range).
    int dx_lo, dx_hi, dy_lo, dy_hi;
    range(def[0], def[1], R + def[2] * def[2] / (4 * def[3]), &dx_lo, &dx_hi);
    range(def[2], def[3], R + def[0] * def[0] / (4 * def[1]), &dy_lo, &dy_hi);
    int fx, fy;
    const float b2 = Search(i, ax, ay, std::max(0, ax + dx_lo), std::min(part_cols_[i] - 1, ax + dx_hi),
                            std::max(0, ay + dy_lo), std::min(part_rows_[i] - 1, ay + dy_hi), R, &fx, &fy);
    if (b2 > best) {
      best = b2;
      *bqx = fx;
      *bqy = fy;
    }
    return best;
  }

  // The minimum of def over displacements with |dx| > w or |dy| > w (a lower bound).
  static double MinCostOutside(const std::array<double, 4>& def, int w) {
    auto min_all = [](double a, double b) { return -a * a / (4 * b); };  // over all real d
    auto min_out = [&](double a, double b) {                            // over |d| >= w + 1
      const double v = -a / (2 * b);
      if (std::fabs(v) >= w + 1) return min_all(a, b);
      const double d = w + 1;
      return std::min(a * d + b * d * d, -a * d + b * d * d);
    };
    return std::min(min_out(def[0], def[1]) + min_all(def[2], def[3]),
                    min_out(def[2], def[3]) + min_all(def[0], def[1]));
  }

  // Best part(q) - def(q - anchor) over q in [x0, x1] x [y0, y1] (which contains the anchor
  // when max_cost is infinite) with def <= max_cost; full scores only where the bound exceeds
  // the best so far, in decreasing bound order.
  float Search(size_t i, int ax, int ay, int x0, int x1, int y0, int y1, double max_cost, int* bqx,
               int* bqy) {
    const auto& def = c_.parts[i].def;
    float best = -std::numeric_limits<float>::infinity();
    *bqx = ax;
    *bqy = ay;
    if (ax >= x0 && ax <= x1 && ay >= y0 && ay <= y1) best = DefContrib(Full(i, ax, ay), def, 0, 0);
    cand_.clear();
    const double min_x = -def[0] * def[0] / (4 * def[1]);  // min over dx of the x terms
    for (int qy = y0; qy <= y1; ++qy) {
      const double cy = def[2] * (qy - ay) + def[3] * double(qy - ay) * (qy - ay);
      if (cy + min_x > max_cost) continue;
      for (int qx = x0; qx <= x1; ++qx) {
        if (qx == ax && qy == ay) continue;
        const double cost = DefCost(def, qx - ax, qy - ay);
        if (cost > max_cost) continue;
        float ub;
        Pca(i, qx, qy, &ub);
        const double u = ub - cost;
        if (u > best) cand_.push_back({u, qy * part_cols_[i] + qx});
      }
    }
    std::sort(cand_.begin(), cand_.end(), [](const Cand& a, const Cand& b) {
      return a.ub != b.ub ? a.ub > b.ub : a.pos < b.pos;
    });
    for (const Cand& cd : cand_) {
      if (cd.ub <= best) break;
      const int qy = cd.pos / part_cols_[i], qx = cd.pos % part_cols_[i];
      const float v = DefContrib(Full(i, qx, qy), def, qx - ax, qy - ay);
      if (v > best) {
        best = v;
        *bqx = qx;
        *bqy = qy;
      }
    }
    return best;
  }

 public:
  int64_t fallbacks_ = 0;
  int stage_ = 0;  // the last stage Run reached (passed or failed)

 private:
  struct Cand {
    double ub;
    int pos;
  };
  const DpmModel& m_;
  const DpmCascade& cas_;
  const DpmComponent& c_;
  const DpmCascade::Component& cc_;
  const FhogLevel& rl_;
  const FhogLevel& pl_;
  const FhogMap& proj_root_;
  const FhogMap& proj_part_;
  bool valid_ = false;
  int x_lo_ = 0, x_hi_ = 0, y_lo_ = 0, y_hi_ = 0, off_x_ = 0, off_y_ = 0;
  float bias_ = 0;
  std::vector<int> part_rows_, part_cols_;
  ScoreMap root_pca_;
  std::vector<PartCache> caches_;
  std::vector<double> pca_contrib_;
  float root_p_ = 0;  // the PCA root score of the last PcaStages call
  std::vector<ScoreMap> pca_dt_, pca_resp_;
  std::vector<Cand> cand_;
};

std::vector<FhogMap> ProjectPyramid(const FhogPyramid& pyr, const DpmCascade& cas) {
  std::vector<FhogMap> proj(pyr.num_levels());
  ParallelFor(0, pyr.num_levels(), [&](int64_t l) {
    VA_CHECK(pyr.levels[l].map.channels == cas.channels || pyr.levels[l].map.empty(),
             "cascade built for ", cas.channels, " channels, pyramid has ", pyr.levels[l].map.channels);
    proj[l] = Project(pyr.levels[l].map, cas);
  });
  return proj;
}

}  // namespace

bool CascadeOptions::Check(std::string* why) const {
  auto fail = [&](const std::string& m) {
    if (why) *why = m;
    return false;
  };
  if (pca_dims < 1 || pca_dims > kFhogChannels + 1)
    return fail(Str("cascade pca_dims ", pca_dims, " must be in [1, 32]"));
  if (window < 0 || window > 32) return fail(Str("cascade window ", window, " must be in [0, 32]"));
  if (!std::isfinite(slack) || slack < 0) return fail(Str("cascade slack ", slack, " must be >= 0"));
  if (!(quantile >= 0 && quantile <= 0.5)) return fail(Str("cascade quantile ", quantile, " must be in [0, 0.5]"));
  if (dense_share < 0) return fail(Str("cascade dense_share ", dense_share, " must be >= 0 (0 = never dense)"));
  return true;
}

bool DetectOptions::Check(std::string* why) const {
  auto fail = [&](const std::string& m) {
    if (why) *why = m;
    return false;
  };
  if (!std::isfinite(threshold)) return fail("detection threshold must be finite");
  if (!(nms_overlap > 0 && nms_overlap <= 1)) return fail(Str("nms overlap ", nms_overlap, " must be in (0, 1]"));
  if (interval < 0) return fail(Str("detection interval ", interval, " must be >= 0 (0 = the model's)"));
  if (cascade && cascade->empty()) return fail("the cascade is not built (BuildCascade)");
  return true;
}

DpmCascade BuildCascade(const DpmModel& model, const CascadeOptions& o) {
  std::string why;
  if (!o.Check(&why)) throw InputError(why);
  VA_CHECK(!model.components.empty());
  DpmCascade cas;
  cas.dense_share = o.dense_share;
  const int ch = model.components[0].root.channels;
  VA_CHECK(o.pca_dims <= ch);
  cas.dims = o.pca_dims;
  cas.channels = ch;
  cas.window = o.window;
  // Uncentred second moment of all filter cells.
  cv::Mat M = cv::Mat::zeros(ch, ch, CV_64F);
  auto add = [&](const FhogMap& f) {
    VA_CHECK(f.channels == ch, "filters with different channel counts");
    for (int r = 0; r < f.rows; ++r)
      for (int c = 0; c < f.cols; ++c) {
        const float* w = f.cell(r, c);
        for (int a = 0; a < ch; ++a)
          for (int b = 0; b < ch; ++b) M.at<double>(a, b) += static_cast<double>(w[a]) * w[b];
      }
  };
  for (const DpmComponent& c : model.components) {
    add(c.root);
    for (const DpmPart& p : c.parts) add(p.filter);
  }
  cv::Mat evals, evecs;
  cv::eigen(M, evals, evecs);  // rows of evecs, eigenvalues descending
  cas.basis.resize(static_cast<size_t>(cas.dims) * ch);
  for (int k = 0; k < cas.dims; ++k)
    for (int j = 0; j < ch; ++j) cas.basis[static_cast<size_t>(k) * ch + j] = static_cast<float>(evecs.at<double>(k, j));
  // Projected filters: P w per cell, then the residual norm (parts) or 0 (roots).
  auto project = [&](const FhogMap& f, bool resid) {
    FhogMap out = Project(f, cas);
    if (!resid)
      for (int r = 0; r < out.rows; ++r)
        for (int c = 0; c < out.cols; ++c) out.at(r, c, cas.dims) = 0.f;
    return out;
  };
  for (const DpmComponent& c : model.components) {
    DpmCascade::Component cc;
    cc.root = project(c.root, false);
    for (const DpmPart& p : c.parts) {
      cc.parts.push_back(project(p.filter, true));
      cc.parts_approx.push_back(project(p.filter, false));
      cc.part_upper.push_back(FilterScoreUpperBound(p.filter) * 1.0001 + 1e-4);
    }
    cc.score_upper = ComponentScoreUpperBound(model, static_cast<int>(cas.components.size()));
    cas.components.push_back(std::move(cc));
  }
  return cas;
}

FhogPyramid BuildDetectPyramid(const cv::Mat& image, const DpmModel& model, const DetectOptions& d) {
  PyramidOptions o = DpmPyramidOptions(model);
  if (d.interval > 0) o.interval = d.interval;
  return BuildPyramid(image, o);
}

std::vector<Placement> ScorePlacementsCascade(const DpmModel& model, const DpmCascade& cas,
                                              const FhogPyramid& pyr, cv::Size image_size,
                                              double threshold, CascadeStats* stats) {
  VA_CHECK(cas.components.size() == model.components.size(), "cascade built for another model");
  const int nc = static_cast<int>(model.components.size());
  const int first = pyr.interval, nl = pyr.num_levels();
  const int nlev = std::max(0, nl - first);
  const std::vector<FhogMap> proj = ProjectPyramid(pyr, cas);
  std::vector<std::vector<std::vector<Placement>>> per(nlev, std::vector<std::vector<Placement>>(nc));
  const size_t nstages = 2 * (static_cast<size_t>(model.num_parts()) + 1);
  std::vector<std::vector<int64_t>> reached(nlev, std::vector<int64_t>(nstages + 1, 0));
  std::vector<int64_t> fallbacks(nlev, 0), dense(nlev, 0);
  ParallelFor(0, nlev, [&](int64_t j) {
    const int level = first + static_cast<int>(j);
    std::vector<int> px, py;
    for (int comp = 0; comp < nc; ++comp) {
      if (!(cas.components[comp].score_upper > threshold)) continue;  // cannot pass it
      ComponentLevel cl(model, cas, pyr, proj, level, comp);
      if (!cl.valid()) continue;
      // Pass 1: the cheap PCA stages everywhere.
      std::vector<std::pair<int, int>> survivors;
      for (int ry = cl.y_lo(); ry < cl.y_hi(); ++ry)
        for (int rx = cl.x_lo(); rx < cl.x_hi(); ++rx) {
          double partial;
          if (cl.PcaStages(rx, ry, threshold, true, nullptr, &partial))
            survivors.emplace_back(rx, ry);
          else if (stats)
            ++reached[j][cl.stage_];
        }
      const int64_t positions = static_cast<int64_t>(cl.y_hi() - cl.y_lo()) * (cl.x_hi() - cl.x_lo());
      if (cas.dense_share > 0 && static_cast<int64_t>(survivors.size()) * cas.dense_share > positions) {
        // Pass 2, crowded level: the exact scores of the whole level (the exact detector's
        // ScoreLevel) cost less than a branch and bound per survivor. Every survivor gets its
        // exact score (no pruning on the partial exact sums) and is kept iff it is > threshold.
        const LevelScores ls = ScoreComponentLevel(model, pyr, level, comp);
        for (const auto& [rx, ry] : survivors) {
          if (stats) ++reached[j][nstages];
          if (ls.score.at(ry, rx) > threshold) per[j][comp].push_back(PlacementAt(model, pyr, ls, rx, ry, image_size));
        }
        ++dense[j];
      } else {
        // Pass 2, sparse survivors: the full root and the exact part terms one by one (branch
        // and bound), pruned after each.
        for (const auto& [rx, ry] : survivors) {
          float s;
          const bool ok = cl.Run(rx, ry, threshold, true, nullptr, &s, &px, &py);
          if (stats && cl.stage_ < static_cast<int>(reached[j].size())) ++reached[j][cl.stage_ + (ok ? 1 : 0)];
          if (!ok || !(s > threshold)) continue;
          const DpmComponent& c = model.components[comp];
          Placement p;
          p.component = comp;
          p.level = level;
          p.rx = rx;
          p.ry = ry;
          p.score = s;
          p.px = px;
          p.py = py;
          p.box = PlacementBox(pyr.levels[level], rx, ry, c.root.rows, c.root.cols, image_size);
          per[j][comp].push_back(std::move(p));
        }
      }
      fallbacks[j] += cl.fallbacks_;
    }
  });
  if (stats) {
    // reached[k]: hypotheses that stopped at stage k (k = nstages: completed all stages).
    stats->stopped_at.assign(nstages + 1, 0);
    for (int j = 0; j < nlev; ++j) {
      for (size_t k = 0; k <= nstages; ++k) stats->stopped_at[k] += reached[j][k];
      stats->exact_part_fallbacks += fallbacks[j];
      stats->dense_levels += dense[j];
    }
  }
  std::vector<Placement> all;
  for (int comp = 0; comp < nc; ++comp)
    for (int j = 0; j < nlev; ++j)
      for (auto& p : per[j][comp]) all.push_back(std::move(p));
  return all;
}

int CalibrateCascade(const DpmModel& model, const std::vector<DpmTrainImage>& positives,
                     const DetectOptions& detect, const CascadeOptions& options,
                     DpmCascade* cas, double min_overlap) {
  VA_CHECK(cas && !cas->empty());
  const size_t nstages = 2 * (static_cast<size_t>(model.num_parts()) + 1);
  for (const DpmComponent& c : model.components)
    VA_CHECK(c.parts.size() == static_cast<size_t>(model.num_parts()),
             "the cascade's stage offsets need the same number of parts in every component");
  const bool paa = options.thresholds == CascadeThresholds::kPaa;
  // Per image: per positive box, the stage partials minus the score (kRelative) or minus the
  // detection threshold (kPaa); empty: no usable placement.
  std::vector<std::vector<std::vector<double>>> per(positives.size());
  ParallelFor(0, static_cast<int64_t>(positives.size()), [&](int64_t i) {
    const DpmTrainImage& im = positives[i];
    if (im.boxes.empty()) return;
    const cv::Mat img = ReadImage(im.path, true);
    const FhogPyramid pyr = BuildDetectPyramid(img, model, detect);
    const std::vector<Placement> ps = ScorePlacements(model, pyr, img.size(), -1e30);
    const std::vector<FhogMap> proj = ProjectPyramid(pyr, *cas);
    for (const Box& b : im.boxes) {
      const Placement* best = nullptr;
      for (const Placement& p : ps)
        if ((!best || p.score > best->score) && BoxOverlap(p.box, b) >= min_overlap) best = &p;
      if (!best) continue;
      ComponentLevel cl(model, *cas, pyr, proj, best->level, best->component);
      std::vector<double> partials;
      std::vector<int> px, py;
      float s = 0;
      VA_CHECK(cl.valid() && cl.Run(best->rx, best->ry, 0, false, &partials, &s, &px, &py));
      VA_CHECK(partials.size() == nstages);
      if (paa) {
        if (!(s > detect.threshold)) continue;  // the paper's PAA: positives above T only
        for (double& v : partials) v -= detect.threshold;
      } else {
        for (double& v : partials) v -= s;
      }
      per[i].push_back(std::move(partials));
    }
  });
  std::vector<double> off(nstages, kInf);
  std::vector<std::vector<double>> values(nstages);
  int used = 0;
  for (const auto& img : per)
    for (const auto& partials : img) {
      ++used;
      for (size_t k = 0; k < nstages; ++k) values[k].push_back(partials[k]);
    }
  for (size_t k = 0; k < nstages && used > 0; ++k) {
    auto& v = values[k];
    const size_t at = static_cast<size_t>(std::floor(options.quantile * static_cast<double>(v.size() - 1)));
    std::nth_element(v.begin(), v.begin() + at, v.end());
    off[k] = v[at];
  }
  if (used == 0)
    throw InputError(Str("CalibrateCascade: no positive box has a placement overlapping it by >= ",
                         min_overlap, paa ? Str(" and scoring above the threshold ", detect.threshold) : "",
                         " (", positives.size(), " images)"));
  for (size_t k = 0; k + 1 < nstages; ++k) off[k] -= options.slack;
  off[nstages - 1] = 0;
  cas->offsets = off;
  cas->threshold_base = paa ? detect.threshold : std::numeric_limits<double>::quiet_NaN();
  cas->calibration_positives = used;
  return used;
}

std::vector<Placement> DetectDpm(const DpmModel& model, const cv::Mat& image, const DetectOptions& o,
                                 CascadeStats* stats) {
  std::string why;
  if (!o.Check(&why)) throw InputError(Str("DetectDpm: ", why));
  if (!o.cascade && (o.interval == 0 || o.interval == model.interval))
    return DetectDpm(model, image, o.threshold, o.nms_overlap);
  const FhogPyramid pyr = BuildDetectPyramid(image, model, o);
  std::vector<Placement> ps;
  if (o.cascade) {
    CascadeStats one;
    ps = ScorePlacementsCascade(model, *o.cascade, pyr, image.size(), o.threshold, stats ? &one : nullptr);
    if (stats) {
      stats->stopped_at.resize(std::max(stats->stopped_at.size(), one.stopped_at.size()), 0);
      for (size_t k = 0; k < one.stopped_at.size(); ++k) stats->stopped_at[k] += one.stopped_at[k];
      stats->exact_part_fallbacks += one.exact_part_fallbacks;
      stats->dense_levels += one.dense_levels;
    }
  } else {
    ps = ScorePlacements(model, pyr, image.size(), o.threshold);
  }
  return FinishDetections(model, pyr, std::move(ps), image.size(), o.nms_overlap);
}

}  // namespace viewaug
