// The feature vector of a placement and the parameter block of a component (score.h): what
// training (train.cc) and the latent positives read.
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

size_t BlockSize(const DpmComponent& c) {
  size_t n = c.root.data.size() + 1;
  for (const auto& p : c.parts) n += p.filter.data.size() + 4;
  return n;
}

void ComponentToBlock(const DpmComponent& c, std::vector<float>* block) {
  block->clear();
  block->insert(block->end(), c.root.data.begin(), c.root.data.end());
  for (const auto& p : c.parts) {
    block->insert(block->end(), p.filter.data.begin(), p.filter.data.end());
    for (int k = 0; k < 4; ++k) block->push_back(static_cast<float>(p.def[k]));
  }
  block->push_back(static_cast<float>(c.bias));
}

void BlockToComponent(const std::vector<float>& block, DpmComponent* c) {
  VA_CHECK(block.size() == BlockSize(*c));
  size_t at = 0;
  std::copy(block.begin(), block.begin() + c->root.data.size(), c->root.data.begin());
  at += c->root.data.size();
  for (auto& p : c->parts) {
    std::copy(block.begin() + at, block.begin() + at + p.filter.data.size(), p.filter.data.begin());
    at += p.filter.data.size();
    for (int k = 0; k < 4; ++k) p.def[k] = block[at++];
  }
  c->bias = block[at];
}

FhogMap CropFhog(const FhogMap& map, int r0, int c0, int rows, int cols) {
  FhogMap out(rows, cols, map.channels);
  // Per row, the cells inside the map are contiguous in both: one copy (the rest stays zero).
  const int lo = std::max(0, -c0), hi = std::min(cols, map.cols - c0);
  if (hi <= lo) return out;
  for (int r = 0; r < rows; ++r) {
    const int mr = r0 + r;
    if (mr < 0 || mr >= map.rows) continue;
    std::copy(map.cell(mr, c0 + lo), map.cell(mr, c0 + hi), out.cell(r, lo));
  }
  return out;
}

int PlacementFeatures(const DpmModel& model, const FhogPyramid& pyr, const Placement& p,
                      std::vector<float>* x) {
  const DpmComponent& c = model.components[p.component];
  const bool mirrored = c.mirror_of >= 0;
  const int base = mirrored ? c.mirror_of : p.component;
  const DpmComponent& bc = model.components[base];
  const FhogLevel& rl = pyr.levels[p.level];
  x->clear();
  FhogMap root = CropFhog(rl.map, p.ry, p.rx, c.root.rows, c.root.cols);
  if (mirrored) root = FlipFhog(root);
  x->insert(x->end(), root.data.begin(), root.data.end());
  // Part i of a mirror is the mirror of the base's part i (Mirror() keeps the order).
  for (size_t i = 0; i < bc.parts.size(); ++i) {
    const DpmPart& part = c.parts[i];
    const FhogLevel& pl = pyr.levels[p.level - pyr.interval];
    FhogMap f = CropFhog(pl.map, p.py[i], p.px[i], part.filter.rows, part.filter.cols);
    if (mirrored) f = FlipFhog(f);
    x->insert(x->end(), f.data.begin(), f.data.end());
    const int ax = PartLevelCell(p.rx, rl.pad_x, pl.pad_x) + part.anchor_x;
    const int ay = PartLevelCell(p.ry, rl.pad_y, pl.pad_y) + part.anchor_y;
    const double dx = (mirrored ? -1 : 1) * static_cast<double>(p.px[i] - ax);
    const double dy = p.py[i] - ay;
    x->push_back(static_cast<float>(-dx));
    x->push_back(static_cast<float>(-dx * dx));
    x->push_back(static_cast<float>(-dy));
    x->push_back(static_cast<float>(-dy * dy));
  }
  x->push_back(static_cast<float>(model.bias_feature));
  VA_CHECK(x->size() == BlockSize(bc));
  return base;
}

}  // namespace viewaug
