// Detection with a DPM model (score.h): pyramids, the scores of every component at a level,
// placements and their upper bounds, non-maximum suppression. The filter kernels are in
// correlate.cc, the distance transforms in distance_transform.cc, the training features in
// placement_features.cc.
#include "detectors/dpm/score.h"

#include <algorithm>
#include <cstdint>
#include <cmath>
#include <limits>
#include <numeric>

#include "core/error.h"
#include "core/isa.h"
#include "core/parallel.h"

#if defined(__x86_64__)
#include <immintrin.h>
#endif

namespace viewaug {

namespace {

constexpr float kNegInf = -std::numeric_limits<float>::infinity();

}  // namespace

PyramidOptions DpmPyramidOptions(const DpmModel& model) {
  PyramidOptions o;
  o.cell_size = model.cell_size;
  o.interval = model.interval;
  o.pad_x = model.pad_x;
  o.pad_y = model.pad_y;
  o.truncation_channel = true;
  o.resize = model.pyramid_resize;
  return o;
}

FhogPyramid BuildDpmPyramid(const cv::Mat& image, const DpmModel& model) {
  return BuildPyramid(image, DpmPyramidOptions(model));
}

std::vector<LevelScores> ScoreLevel(const DpmModel& model, const FhogPyramid& pyr, int level,
                                    const std::vector<int>& components) {
  VA_CHECK(level >= pyr.interval && level < pyr.num_levels());
  const FhogLevel& rl = pyr.levels[level];
  const FhogLevel& pl = pyr.levels[level - pyr.interval];
  const size_t nc = components.size();
  std::vector<LevelScores> out(nc);
  // Root filters, batched by shape (a component and its mirror share one), on the root level.
  std::vector<const FhogMap*> roots;
  for (int comp : components) roots.push_back(&model.components[comp].root);
  std::vector<ScoreMap> root_resp(nc);
  std::vector<bool> done(nc, false);
  for (size_t a = 0; a < nc; ++a) {
    if (done[a]) continue;
    std::vector<size_t> group;
    std::vector<const FhogMap*> fs;
    for (size_t b = a; b < nc; ++b)
      if (!done[b] && roots[b]->rows == roots[a]->rows && roots[b]->cols == roots[a]->cols &&
          roots[b]->channels == roots[a]->channels) {
        group.push_back(b);
        fs.push_back(roots[b]);
        done[b] = true;
      }
    std::vector<ScoreMap> resp;
    CorrelateBatch(rl.map, fs, &resp);
    for (size_t i = 0; i < group.size(); ++i) root_resp[group[i]] = std::move(resp[i]);
  }
  // Part filters of all components, batched by shape, on the part level (twice the resolution).
  struct PartRef { size_t comp; size_t part; };
  std::vector<PartRef> parts;
  for (size_t a = 0; a < nc; ++a)
    for (size_t i = 0; i < model.components[components[a]].parts.size(); ++i) parts.push_back({a, i});
  auto filter_of = [&](const PartRef& r) -> const FhogMap& {
    return model.components[components[r.comp]].parts[r.part].filter;
  };
  std::vector<std::vector<ScoreMap>> part_resp(nc);
  for (size_t a = 0; a < nc; ++a) part_resp[a].resize(model.components[components[a]].parts.size());
  std::vector<bool> pdone(parts.size(), false);
  for (size_t a = 0; a < parts.size(); ++a) {
    if (pdone[a]) continue;
    const FhogMap& fa = filter_of(parts[a]);
    std::vector<size_t> group;
    std::vector<const FhogMap*> fs;
    for (size_t b = a; b < parts.size(); ++b) {
      const FhogMap& fb = filter_of(parts[b]);
      if (!pdone[b] && fb.rows == fa.rows && fb.cols == fa.cols && fb.channels == fa.channels) {
        group.push_back(b);
        fs.push_back(&fb);
        pdone[b] = true;
      }
    }
    std::vector<ScoreMap> resp;
    CorrelateBatch(pl.map, fs, &resp);
    for (size_t i = 0; i < group.size(); ++i)
      part_resp[parts[group[i]].comp][parts[group[i]].part] = std::move(resp[i]);
  }
  // Root + bias, then each part's transformed response at its anchor, in part order (the
  // reference's summation order).
  const int off_x = PartLevelCell(0, rl.pad_x, pl.pad_x), off_y = PartLevelCell(0, rl.pad_y, pl.pad_y);
  for (size_t a = 0; a < nc; ++a) {
    const DpmComponent& c = model.components[components[a]];
    LevelScores& ls = out[a];
    ls.level = level;
    ls.component = components[a];
    ls.score = std::move(root_resp[a]);
    if (ls.score.v.empty()) continue;
    const float bias = static_cast<float>(c.bias * model.bias_feature);
    for (float& s : ls.score.v) s += bias;
    ls.part_x.resize(c.parts.size());
    ls.part_y.resize(c.parts.size());
    for (size_t i = 0; i < c.parts.size(); ++i)
      AddPartAtAnchors(part_resp[a][i], c.parts[i], off_x, off_y, &ls.score, &ls.part_x[i],
                       &ls.part_y[i]);
  }
  return out;
}

LevelScores ScoreComponentLevel(const DpmModel& model, const FhogPyramid& pyr, int level,
                                int component) {
  return std::move(ScoreLevel(model, pyr, level, {component})[0]);
}

namespace {

// min over real t <= T (le) or t >= T (!le) of a t + b t^2 (b > 0): a lower bound of the cost
// of every integer displacement on that side.
double MinCostBeyond(double a, double b, double T, bool le) {
  const double t_star = -a / (2 * b);
  const double t = le ? std::min(T, t_star) : std::max(T, t_star);
  return a * t + b * t * t;
}

// The smallest margin m (cells) such that a t + b t^2 > delta for every |t| >= m + 1.
int MarginFor(double a, double b, double delta) {
  const double r = (std::fabs(a) + std::sqrt(a * a + 4.0 * b * std::max(0.0, delta))) / (2.0 * b);
  if (!(r < 1e6)) return std::numeric_limits<int>::max() / 4;
  return static_cast<int>(std::ceil(r));
}

}  // namespace

LevelScores ScoreLevelWindow(const DpmModel& model, const FhogPyramid& pyr, int level, int component,
                             const cv::Rect& roots, WindowScoreStats* stats) {
  VA_CHECK(level >= pyr.interval && level < pyr.num_levels());
  VA_CHECK(component >= 0 && component < static_cast<int>(model.components.size()));
  const FhogLevel& rl = pyr.levels[level];
  const FhogLevel& pl = pyr.levels[level - pyr.interval];
  const DpmComponent& c = model.components[component];
  VA_CHECK(roots.width > 0 && roots.height > 0 && roots.x >= 0 && roots.y >= 0 &&
               roots.x + roots.width <= rl.map.cols - c.root.cols + 1 &&
               roots.y + roots.height <= rl.map.rows - c.root.rows + 1,
           "ScoreLevelWindow: the rectangle must lie inside the level's root positions");
  LevelScores ls;
  ls.level = level;
  ls.component = component;
  ls.x0 = roots.x;
  ls.y0 = roots.y;
  {
    const FhogMap crop = CropFhog(rl.map, roots.y, roots.x, roots.height + c.root.rows - 1,
                                    roots.width + c.root.cols - 1);
    std::vector<ScoreMap> resp;
    CorrelateBatch(crop, {&c.root}, &resp);
    ls.score = std::move(resp[0]);
  }
  VA_CHECK(ls.score.rows == roots.height && ls.score.cols == roots.width);
  const float bias = static_cast<float>(c.bias * model.bias_feature);
  for (float& s : ls.score.v) s += bias;
  const size_t npos = ls.score.v.size();
  ls.part_x.resize(c.parts.size());
  ls.part_y.resize(c.parts.size());
  const int off_x = PartLevelCell(0, rl.pad_x, pl.pad_x), off_y = PartLevelCell(0, rl.pad_y, pl.pad_y);
  ScoreMap d;
  d.rows = ls.score.rows;
  d.cols = ls.score.cols;
  for (size_t i = 0; i < c.parts.size(); ++i) {
    const DpmPart& part = c.parts[i];
    std::vector<int>& px = ls.part_x[i];
    std::vector<int>& py = ls.part_y[i];
    // The full response grid of this part on the part level.
    const int prows = pl.map.rows - part.filter.rows + 1, pcols = pl.map.cols - part.filter.cols + 1;
    const int ox = off_x + part.anchor_x, oy = off_y + part.anchor_y;
    // Anchors of the rectangle, clipped to the grid (those outside it score -infinity).
    const int ax_lo = std::max(0, 2 * roots.x + ox), ax_hi = std::min(pcols - 1, 2 * (roots.x + roots.width - 1) + ox);
    const int ay_lo = std::max(0, 2 * roots.y + oy), ay_hi = std::min(prows - 1, 2 * (roots.y + roots.height - 1) + oy);
    if (prows <= 0 || pcols <= 0 || ax_lo > ax_hi || ay_lo > ay_hi) {
      px.assign(npos, -1);
      py.assign(npos, -1);
      std::fill(ls.score.v.begin(), ls.score.v.end(), kNegInf);
      continue;
    }
    VA_CHECK(part.def[1] > 0 && part.def[3] > 0, "quadratic deformation weights must be positive");
    const double upper = FilterScoreUpperBound(part.filter);
    const double bonus_x = part.def[0] * part.def[0] / (4 * part.def[1]);
    const double bonus_y = part.def[2] * part.def[2] / (4 * part.def[3]);
    // First guess: the margins that would do if the transform's value were 0 everywhere.
    int mx = MarginFor(part.def[0], part.def[1], upper + bonus_y);
    int my = MarginFor(part.def[2], part.def[3], upper + bonus_x);
    if (stats) ++stats->parts;
    int win_x0 = 0, win_y0 = 0;  // the last window's origin (part positions are relative to it)
    for (int attempt = 0;; ++attempt) {
      const int wx0 = std::max(0, ax_lo - mx), wx1 = std::min(pcols - 1, ax_hi + mx);
      const int wy0 = std::max(0, ay_lo - my), wy1 = std::min(prows - 1, ay_hi + my);
      win_x0 = wx0;
      win_y0 = wy0;
      ScoreMap resp;
      {
        const FhogMap crop = CropFhog(pl.map, wy0, wx0, wy1 - wy0 + part.filter.rows,
                                        wx1 - wx0 + part.filter.cols);
        std::vector<ScoreMap> r;
        CorrelateBatch(crop, {&part.filter}, &r);
        resp = std::move(r[0]);
      }
      if (stats) stats->cells += static_cast<int64_t>(resp.v.size());
      d.v.assign(npos, 0.f);
      AddPartAtAnchors(resp, part, off_x + 2 * roots.x - wx0, off_y + 2 * roots.y - wy0, &d, &px, &py);
      const bool left = wx0 > 0, right = wx1 < pcols - 1, top = wy0 > 0, bottom = wy1 < prows - 1;
      bool ok = true;
      double need_x = 0, need_y = 0;  // the largest (bound - value) seen, per axis
      if (left || right || top || bottom) {
        for (int ry = 0; ry < d.rows; ++ry) {
          const double ay = 2 * (roots.y + ry) + oy;
          for (int rx = 0; rx < d.cols; ++rx) {
            const float v = d.v[static_cast<size_t>(ry) * d.cols + rx];
            if (!std::isfinite(v)) continue;
            const double ax = 2 * (roots.x + rx) + ox;
            // The least cost of a part position outside the window (integer displacements on
            // one side of it, anything along the other axis).
            double least = std::numeric_limits<double>::infinity();
            if (left) least = std::min(least, MinCostBeyond(part.def[0], part.def[1], wx0 - 1 - ax, true) - bonus_y);
            if (right) least = std::min(least, MinCostBeyond(part.def[0], part.def[1], wx1 + 1 - ax, false) - bonus_y);
            if (top) least = std::min(least, MinCostBeyond(part.def[2], part.def[3], wy0 - 1 - ay, true) - bonus_x);
            if (bottom) least = std::min(least, MinCostBeyond(part.def[2], part.def[3], wy1 + 1 - ay, false) - bonus_x);
            const double margin = 1e-4 * (1 + std::fabs(v) + upper);
            if (upper - least < v - margin) continue;
            ok = false;
            need_x = std::max(need_x, upper - v + margin + bonus_y);
            need_y = std::max(need_y, upper - v + margin + bonus_x);
          }
        }
      }
      if (ok) break;
      if (stats && attempt == 0) ++stats->widened;
      // Margins for the worst value seen, and at least twice the last ones (so the loop ends:
      // at the latest the window is the whole grid, which has nothing outside it).
      mx = std::max(2 * mx + 1, MarginFor(part.def[0], part.def[1], need_x));
      my = std::max(2 * my + 1, MarginFor(part.def[2], part.def[3], need_y));
    }
    for (size_t k = 0; k < npos; ++k) {
      ls.score.v[k] += d.v[k];
      if (px[k] < 0) continue;
      px[k] += win_x0;
      py[k] += win_y0;
    }
  }
  return ls;
}

LevelScores ScoreComponentLevelReference(const DpmModel& model, const FhogPyramid& pyr,
                                         int level, int component, bool naive) {
  const DpmComponent& c = model.components[component];
  LevelScores ls;
  ls.level = level;
  ls.component = component;
  VA_CHECK(level >= pyr.interval && level < pyr.num_levels());
  const FhogLevel& rl = pyr.levels[level];
  const FhogLevel& pl = pyr.levels[level - pyr.interval];
  ls.score = naive ? CorrelateNaive(rl.map, c.root) : Correlate(rl.map, c.root);
  if (ls.score.v.empty()) return ls;
  const float bias = static_cast<float>(c.bias * model.bias_feature);
  for (float& s : ls.score.v) s += bias;
  const size_t npos = ls.score.v.size();
  ls.part_x.resize(c.parts.size());
  ls.part_y.resize(c.parts.size());
  for (size_t i = 0; i < c.parts.size(); ++i) {
    const DpmPart& part = c.parts[i];
    ls.part_x[i].assign(npos, -1);
    ls.part_y[i].assign(npos, -1);
    ScoreMap resp = naive ? CorrelateNaive(pl.map, part.filter) : Correlate(pl.map, part.filter);
    if (resp.v.empty()) {
      std::fill(ls.score.v.begin(), ls.score.v.end(), kNegInf);
      continue;
    }
    std::vector<int> qx, qy;
    ScoreMap dt = DistanceTransform(resp, part.def, &qx, &qy);
    for (int ry = 0; ry < ls.score.rows; ++ry) {
      const int ay = PartLevelCell(ry, rl.pad_y, pl.pad_y) + part.anchor_y;
      for (int rx = 0; rx < ls.score.cols; ++rx) {
        const int ax = PartLevelCell(rx, rl.pad_x, pl.pad_x) + part.anchor_x;
        const size_t pos = static_cast<size_t>(ry) * ls.score.cols + rx;
        if (ay < 0 || ay >= dt.rows || ax < 0 || ax >= dt.cols) {
          ls.score.v[pos] = kNegInf;
          continue;
        }
        const size_t j = static_cast<size_t>(ay) * dt.cols + ax;
        ls.score.v[pos] += dt.v[j];
        ls.part_x[i][pos] = qx[j];
        ls.part_y[i][pos] = qy[j];
      }
    }
  }
  return ls;
}

Box PlacementBox(const FhogLevel& l, int rx, int ry, int rows, int cols, cv::Size image) {
  Box b;
  b.xmin = std::clamp(l.CellX(rx) + 1, 1.0, static_cast<double>(image.width));
  b.ymin = std::clamp(l.CellY(ry) + 1, 1.0, static_cast<double>(image.height));
  b.xmax = std::clamp(l.CellX(rx + cols), 1.0, static_cast<double>(image.width));
  b.ymax = std::clamp(l.CellY(ry + rows), 1.0, static_cast<double>(image.height));
  return b;
}

cv::Rect OverlappingRoots(const FhogLevel& level, int rows, int cols, cv::Size image, const Box& box,
                          double overlap) {
  const int nx = level.map.cols - cols + 1, ny = level.map.rows - rows + 1;
  if (nx <= 0 || ny <= 0) return {};
  // An overlap of o needs an intersection of at least o x the box's area, so at least o of
  // its width and of its height: that rules out most columns and rows before the exact test
  // (with a little slack for the rounding of the widths).
  std::vector<int> xs, ys;
  for (int rx = 0; rx < nx; ++rx) {
    const Box b = PlacementBox(level, rx, 0, rows, cols, image);
    const double iw = std::min(b.xmax, box.xmax) - std::max(b.xmin, box.xmin) + 1;
    if (iw >= 0.999 * overlap * (box.xmax - box.xmin + 1)) xs.push_back(rx);
  }
  for (int ry = 0; ry < ny; ++ry) {
    const Box b = PlacementBox(level, 0, ry, rows, cols, image);
    const double ih = std::min(b.ymax, box.ymax) - std::max(b.ymin, box.ymin) + 1;
    if (ih >= 0.999 * overlap * (box.ymax - box.ymin + 1)) ys.push_back(ry);
  }
  int x0 = nx, x1 = -1, y0 = ny, y1 = -1;
  for (int ry : ys)
    for (int rx : xs)
      if (BoxOverlap(PlacementBox(level, rx, ry, rows, cols, image), box) >= overlap) {
        x0 = std::min(x0, rx);
        x1 = std::max(x1, rx);
        y0 = std::min(y0, ry);
        y1 = std::max(y1, ry);
      }
  if (x1 < x0) return {};
  return {x0, y0, x1 - x0 + 1, y1 - y0 + 1};
}

Placement PlacementAt(const DpmModel& model, const FhogPyramid& pyr, const LevelScores& ls, int rx,
                      int ry, cv::Size image) {
  const DpmComponent& c = model.components[ls.component];
  Placement p;
  p.component = ls.component;
  p.level = ls.level;
  p.rx = rx;
  p.ry = ry;
  VA_CHECK(rx >= ls.x0 && ry >= ls.y0 && rx - ls.x0 < ls.score.cols && ry - ls.y0 < ls.score.rows);
  p.score = ls.score.at(ry - ls.y0, rx - ls.x0);
  const size_t pos = static_cast<size_t>(ry - ls.y0) * ls.score.cols + (rx - ls.x0);
  for (size_t i = 0; i < c.parts.size(); ++i) {
    p.px.push_back(ls.part_x[i][pos]);
    p.py.push_back(ls.part_y[i][pos]);
  }
  p.box = PlacementBox(pyr.levels[ls.level], rx, ry, c.root.rows, c.root.cols, image);
  return p;
}

double FilterScoreUpperBound(const FhogMap& f) {
  double u = 0;
  for (int r = 0; r < f.rows; ++r)
    for (int x = 0; x < f.cols; ++x)
      for (int k = 0; k < f.channels; ++k)
        u += std::max(0.0, static_cast<double>(f.at(r, x, k))) * FhogChannelUpperBound(k);
  return u;
}

double ComponentScoreUpperBound(const DpmModel& model, int comp) {
  VA_CHECK(comp >= 0 && comp < static_cast<int>(model.components.size()));
  const DpmComponent& c = model.components[comp];
  // The bias as the kernels add it (rounded to float).
  const double bias = static_cast<float>(c.bias * model.bias_feature);
  double filters = FilterScoreUpperBound(c.root), bonus = 0;
  for (const DpmPart& p : c.parts) {
    filters += FilterScoreUpperBound(p.filter);
    bonus += p.def[0] * p.def[0] / (4 * p.def[1]) + p.def[2] * p.def[2] / (4 * p.def[3]);
  }
  // No positive weight and no bonus (a component fitted to negatives alone can be exactly
  // that): every response is <= 0 and the transform's best is its own cell, so no score
  // exceeds the bias.
  if (filters == 0 && bonus == 0) return bias;
  // Margins for the float arithmetic of the kernels: relative to the filter terms (sums of
  // up to a few thousand products) and to the partial sums the bias enters.
  return bias + filters + bonus + 1e-4 * (filters + bonus) + 1e-6 * (1 + std::fabs(bias));
}

std::vector<Placement> ScorePlacements(const DpmModel& model, const FhogPyramid& pyr,
                                       cv::Size image_size, double threshold) {
  const int nc = static_cast<int>(model.components.size());
  const int first = pyr.interval, nl = pyr.num_levels();
  const int nlev = std::max(0, nl - first);
  // Components that cannot score above the threshold are not scored at all.
  std::vector<int> comps;
  for (int comp = 0; comp < nc; ++comp)
    if (ComponentScoreUpperBound(model, comp) > threshold) comps.push_back(comp);
  // per[level][component]; one job per level scores every component (shared batches).
  std::vector<std::vector<std::vector<Placement>>> per(nlev, std::vector<std::vector<Placement>>(nc));
  ParallelFor(0, nlev, [&](int64_t j) {
    const int level = first + static_cast<int>(j);
    if (comps.empty()) return;
    std::vector<LevelScores> all = ScoreLevel(model, pyr, level, comps);
    for (size_t a = 0; a < comps.size(); ++a) {
      const int comp = comps[a];
      const LevelScores& ls = all[a];
      for (int ry = 0; ry < ls.score.rows; ++ry)
        for (int rx = 0; rx < ls.score.cols; ++rx) {
          if (!(ls.score.at(ry, rx) > threshold)) continue;
          per[j][comp].push_back(PlacementAt(model, pyr, ls, rx, ry, image_size));
        }
    }
  });
  std::vector<Placement> all;
  for (int comp = 0; comp < nc; ++comp)
    for (int j = 0; j < nlev; ++j)
      for (auto& p : per[j][comp]) all.push_back(std::move(p));
  return all;
}

std::vector<Placement> NonMaxSuppression(std::vector<Placement> ps, double overlap) {
  // Sorts indices (stable: the same order as stable-sorting the placements) and scans the
  // boxes as flat arrays, so that no Placement (with its part vectors) is moved but the kept
  // ones. The comparisons are the ones of the plain loop on Box (same doubles, same order).
  // After each kept box the suppressed ones are dropped from the arrays, so later scans only
  // visit boxes still alive (the plain loop skips dead ones; the kept set is the same).
  const size_t n = ps.size();
  std::vector<uint32_t> order(n);
  std::iota(order.begin(), order.end(), 0u);
  std::stable_sort(order.begin(), order.end(),
                   [&](uint32_t a, uint32_t b) { return ps[a].score > ps[b].score; });
  std::vector<double> x1(n), y1(n), x2(n), y2(n), area(n);
  for (size_t i = 0; i < n; ++i) {
    const Box& b = ps[order[i]].box;
    x1[i] = b.xmin;
    y1[i] = b.ymin;
    x2[i] = b.xmax;
    y2[i] = b.ymax;
    area[i] = b.Area();
  }
  std::vector<Placement> kept;
  size_t alive = n;  // entries [0, alive) of the arrays, in score order, are not suppressed
  for (size_t i = 0; i < alive; ++i) {
    const double ax1 = x1[i], ay1 = y1[i], ax2 = x2[i], ay2 = y2[i];
    size_t w = i + 1;
    for (size_t j = i + 1; j < alive; ++j) {
      const double iw = std::min(ax2, x2[j]) - std::max(ax1, x1[j]) + 1;
      const double ih = std::min(ay2, y2[j]) - std::max(ay1, y1[j]) + 1;
      const bool dead = iw > 0 && ih > 0 && iw * ih / area[j] > overlap;
      // Branch-free compaction: always write, advance the write index only for survivors.
      x1[w] = x1[j];
      y1[w] = y1[j];
      x2[w] = x2[j];
      y2[w] = y2[j];
      area[w] = area[j];
      order[w] = order[j];
      w += !dead;
    }
    alive = w;
    kept.push_back(std::move(ps[order[i]]));
  }
  return kept;
}

namespace {
// voc-release5 bboxpred: predicted corners = features . coef, features relative to the root box.
Box PredictBox(const DpmModel& model, const FhogPyramid& pyr, const Placement& p, cv::Size image) {
  const DpmComponent& c = model.components[p.component];
  const FhogLevel& rl = pyr.levels[p.level];
  const FhogLevel& pl = pyr.levels[p.level - pyr.interval];
  const double x1 = rl.CellX(p.rx), y1 = rl.CellY(p.ry);
  const double w = rl.CellX(p.rx + c.root.cols) - x1, h = rl.CellY(p.ry + c.root.rows) - y1;
  const size_t nf = 1 + 2 * c.parts.size();
  std::vector<double> f(nf);
  f[0] = 1.0;
  for (size_t i = 0; i < c.parts.size(); ++i) {
    f[1 + 2 * i] = (pl.CellX(p.px[i]) - x1) / w;
    f[2 + 2 * i] = (pl.CellY(p.py[i]) - y1) / h;
  }
  double d[4] = {0, 0, 0, 0};
  for (int k = 0; k < 4; ++k)
    for (size_t j = 0; j < nf; ++j) d[k] += c.bbox_coef[k * nf + j] * f[j];
  Box b;
  b.xmin = std::clamp(x1 + d[0] * w + 1, 1.0, static_cast<double>(image.width));
  b.ymin = std::clamp(y1 + d[1] * h + 1, 1.0, static_cast<double>(image.height));
  b.xmax = std::clamp(x1 + w + d[2] * w, b.xmin, static_cast<double>(image.width));
  b.ymax = std::clamp(y1 + h + d[3] * h, b.ymin, static_cast<double>(image.height));
  return b;
}
}  // namespace

std::vector<Placement> FinishDetections(const DpmModel& model, const FhogPyramid& pyr,
                                        std::vector<Placement> ps, cv::Size image_size,
                                        double nms_overlap) {
  for (Placement& p : ps) {
    const DpmComponent& c = model.components[p.component];
    if (!c.bbox_coef.empty() && c.bbox_coef.size() == 4 * (1 + 2 * c.parts.size()))
      p.box = PredictBox(model, pyr, p, image_size);
  }
  return NonMaxSuppression(std::move(ps), nms_overlap);
}

std::vector<Placement> DetectDpm(const DpmModel& model, const cv::Mat& image, double threshold,
                                 double nms_overlap) {
  const FhogPyramid pyr = BuildDpmPyramid(image, model);
  return FinishDetections(model, pyr, ScorePlacements(model, pyr, image.size(), threshold),
                          image.size(), nms_overlap);
}

}  // namespace viewaug
