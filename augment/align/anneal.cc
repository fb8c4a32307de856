#include "augment/align/anneal.h"

#include <algorithm>
#include <cmath>
#include <numeric>

#include "core/error.h"

namespace viewaug {

bool AnnealOptions::Check(std::string* why) const {
  auto fail = [&](const std::string& m) {
    if (why) *why = m;
    return false;
  };
  if (iterations < 0) return fail("iterations must be >= 0");
  if (params_per_move < 1) return fail("params_per_move must be >= 1");
  if (!(temperature_fraction > 0)) return fail("temperature_fraction must be > 0");
  if (!(final_step_fraction > 0 && final_step_fraction <= 1))
    return fail("final_step_fraction must be in (0, 1]");
  return true;
}

AnnealResult Anneal(const std::vector<double>& x0, const std::vector<double>& step,
                    const std::vector<double>& lo, const std::vector<double>& hi,
                    const std::function<double(const std::vector<double>&)>& cost,
                    const AnnealOptions& options, Rng* rng, double x0_cost) {
  std::string why;
  VA_CHECK(options.Check(&why), why);
  const size_t n = x0.size();
  VA_CHECK(n > 0 && step.size() == n && lo.size() == n && hi.size() == n);
  AnnealResult res;
  std::vector<double> cur = x0;
  const bool known = std::isfinite(x0_cost);
  double c = known ? x0_cost : cost(cur);
  res.evaluations = known ? 0 : 1;
  res.initial_cost = c;
  res.best = cur;
  res.best_cost = c;
  const double t0 = options.temperature_fraction * std::max(std::abs(c), 1e-12);
  const int k = std::min<int>(options.params_per_move, static_cast<int>(n));
  std::vector<int> order(n);
  for (int it = 0; it < options.iterations; ++it) {
    const double progress = options.iterations > 1 ? static_cast<double>(it) / (options.iterations - 1) : 1.0;
    const double shrink = 1.0 - (1.0 - options.final_step_fraction) * progress;
    const double temperature = t0 * (1.0 - progress);
    // k distinct components: a partial Fisher-Yates shuffle.
    std::iota(order.begin(), order.end(), 0);
    std::vector<double> cand = cur;
    for (int j = 0; j < k; ++j) {
      const int pick = j + static_cast<int>(rng->UniformInt(n - j));
      std::swap(order[j], order[pick]);
      const int i = order[j];
      cand[i] = std::clamp(cur[i] + step[i] * shrink * rng->Normal(), lo[i], hi[i]);
    }
    const double cc = cost(cand);
    ++res.evaluations;
    const double u = rng->Uniform();  // drawn every iteration: the sequence does not depend on costs
    if (cc <= c || (temperature > 0 && u < std::exp(-(cc - c) / temperature))) {
      cur = std::move(cand);
      c = cc;
      ++res.accepted;
      if (c < res.best_cost) {
        res.best_cost = c;
        res.best = cur;
      }
    }
  }
  return res;
}

}  // namespace viewaug
