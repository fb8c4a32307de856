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

Placement PlacementAt(const DpmModel& model, const FhogPyramid& pyr, const LevelScores& ls, int rx,
                      int ry, cv::Size image) {
  const DpmComponent& c = model.components[ls.component];
  Placement p;
  p.component = ls.component;
  p.level = ls.level;
  p.rx = rx;
  p.ry = ry;
  p.score = ls.score.at(ry, rx);
  const size_t pos = static_cast<size_t>(ry) * ls.score.cols + rx;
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
