// Simulated annealing (Kirkpatrick, Gelatt and Vecchi, Science 1983) as the paper's fine and
// per-part alignment use it (Sec. 4.2.2, 4.2.3): each iteration changes `params_per_move`
// random components of the current state by Gaussian steps, always accepts a state that lowers
// the cost and accepts a worse one with the Boltzmann probability exp(-(c' - c) / T); the
// temperature falls linearly to 0 and the steps shrink linearly to final_step_fraction of
// their initial size ("with progressing iterations, the alternative state differs less").
#pragma once

#include <functional>
#include <limits>
#include <string>
#include <vector>

#include "core/rng.h"

namespace viewaug {

struct AnnealOptions {
  int iterations = 300;          // cost evaluations after the initial one
  int params_per_move = 3;       // components changed per move (clamped to the dimension)
  // Initial temperature as a fraction of the initial cost (T0 = fraction * |c0|), > 0.
  double temperature_fraction = 0.02;
  double final_step_fraction = 0.2;  // step size at the last iteration / initial step, in (0, 1]
  bool Check(std::string* why) const;
};

struct AnnealResult {
  std::vector<double> best;  // the lowest-cost state seen (the start if nothing beat it)
  double best_cost = 0;
  double initial_cost = 0;
  int accepted = 0;          // accepted moves
  int evaluations = 0;       // cost calls
};

// Minimises cost over the box [lo, hi] (moves are clamped to it) from x0 (inside the box).
// step[i] > 0 is the initial standard deviation of component i's moves. x0_cost, when finite,
// is cost(x0) already known to the caller (saves one evaluation; evaluations then counts only
// the calls made). Deterministic given the rng state. Requires equal sizes and options.Check().
AnnealResult Anneal(const std::vector<double>& x0, const std::vector<double>& step,
                    const std::vector<double>& lo, const std::vector<double>& hi,
                    const std::function<double(const std::vector<double>&)>& cost,
                    const AnnealOptions& options, Rng* rng,
                    double x0_cost = std::numeric_limits<double>::quiet_NaN());

}  // namespace viewaug
