#include "augment/align/align_options.h"

#include <cmath>

namespace viewaug {

using namespace option_rules;

std::vector<double> FineSpace::Steps() const {
  const double r = rotation_step, t = shift_step, s = log_stretch_step;
  return {r, r, r, t, t, log_depth_step, log_focal_step, s, s, s};
}

std::vector<double> FineSpace::Bounds() const {
  const double r = rotation_bound, t = shift_bound, s = log_stretch_bound;
  return {r, r, r, t, t, log_depth_bound, log_focal_bound, s, s, s};
}

namespace {
bool AllPositive(const std::vector<double>& v) {
  for (double x : v)
    if (!(x > 0) || !std::isfinite(x)) return false;
  return true;
}
}  // namespace

bool FineSpace::Check(std::string* why) const {
  if (AllPositive(Steps()) && AllPositive(Bounds())) return true;
  if (why) *why = "FineSpace: every step and bound must be > 0 and finite";
  return false;
}

bool PartLimits::Check(std::string* why) const {
  if (AllPositive({rotation, rotation_step, translation, translation_step, log_scale, log_scale_step})) return true;
  if (why) *why = "PartLimits: every limit and step must be > 0 and finite";
  return false;
}

std::vector<OptionError> AlignmentOptions::Errors() const {
  std::vector<OptionError> e;
  Rules r(&e);
  r.Named("source", source);
  r.Within("samples_per_shape", samples_per_shape, 1, 1000000);
  r.Interval("focal_mm", focal_mm, 1, 2000, "mm");
  if (focal_mm[0] <= 0) r.Fail("focal_mm/0", "focal length must be positive");
  r.Interval("roll", roll, -180, 180, "degrees");
  r.Within("hog_cells", hog_cells, 4, 10000, "cells");
  // The coarse stage widens the pruning window from prune_cells while it is at most
  // kMaxPruneCells (augment/align/align.cc): a larger start would prune every sample.
  r.Within("prune_cells", prune_cells, 0, kMaxPruneCells, "HOG cells");
  // Zero leaves the covariance singular (no whitening); LdaWhitener needs a positive ridge.
  if (!std::isfinite(lda_regularization)) r.Fail("lda_regularization", Str(Num(lda_regularization), " is not a finite number"));
  else r.Above("lda_regularization", lda_regularization, 0);
  r.Named("mask", mask);
  r.Within("mask_frame/context", mask_frame.context, 0.0, 2.0, "of the box's side");
  r.Within("mask_frame/resolution", mask_frame.resolution, 32, 4096, "pixels");
  r.Within("fine_iterations", fine_iterations, 0, 100000);
  r.Within("fine_params_per_move", fine_params_per_move, 1, 10, "of 10 parameters");
  r.Within("part_passes", part_passes, 0, 10000);
  r.Within("part_iterations", part_iterations, 0, 10000);
  r.Within("render_size", render_size, 32, 4096, "pixels");
  r.Within("min_box_px", min_box_px, 1, 100000, "pixels");
  r.Within("box_fit", box_fit, 0.0, 1000.0);
  r.Within("fine_hypotheses", fine_hypotheses, 1, 64);
  r.Within("fine_hypothesis_iterations", fine_hypothesis_iterations, 0, 100000);
  r.Within("fine_hypothesis_azimuth", fine_hypothesis_azimuth, 0.0, 180.0, "degrees");
  // A range is a bound of the annealing (> 0); the upper ends keep it a perturbation of the
  // coarse start (rotation: half a turn; stretch: a factor e^2).
  auto range = [&](const std::string& f, double v, double hi, const char* unit) {
    if (!std::isfinite(v)) return r.Fail(f, Str(Num(v), " is not a finite number"));
    r.Above(f, v, 0, unit);
    r.AtMost(f, v, hi, unit);
  };
  const size_t before = e.size();
  range("fine_ranges/rotation", fine_space.rotation_bound, 3.15, "radians");
  range("fine_ranges/shift", fine_space.shift_bound, 1.0, "of the depth");
  range("fine_ranges/log_depth", fine_space.log_depth_bound, 3.0, nullptr);
  range("fine_ranges/log_focal", fine_space.log_focal_bound, 3.0, nullptr);
  range("fine_ranges/log_stretch", fine_space.log_stretch_bound, 2.0, nullptr);
  range("part_ranges/rotation", part_limits.rotation, 1.6, "radians");
  range("part_ranges/translation", part_limits.translation, 0.5, "of the shape's longest side");
  range("part_ranges/log_scale", part_limits.log_scale, 1.0, nullptr);
  r.Within("fine_prior", fine_prior, 0.0, 1000.0);
  std::string why;  // then the steps, which no manifest key sets
  if (e.size() == before && !fine_space.Check(&why)) r.Fail("fine_ranges", why);
  if (e.size() == before && !part_limits.Check(&why)) r.Fail("part_ranges", why);
  return e;
}

void CopyPerObjectAlignment(const AlignmentOptions& from, AlignmentOptions* to) {
  to->mask = from.mask;
  to->mask_frame = from.mask_frame;
  to->prune_cells = from.prune_cells;
  to->fine_iterations = from.fine_iterations;
  to->fine_params_per_move = from.fine_params_per_move;
  to->part_passes = from.part_passes;
  to->part_iterations = from.part_iterations;
  to->render_size = from.render_size;
  to->min_box_px = from.min_box_px;
  to->box_fit = from.box_fit;
  to->fine_hypotheses = from.fine_hypotheses;
  to->fine_hypothesis_azimuth = from.fine_hypothesis_azimuth;
  to->fine_hypothesis_iterations = from.fine_hypothesis_iterations;
  to->fine_space = from.fine_space;
  to->part_limits = from.part_limits;
  to->fine_prior = from.fine_prior;
}

}  // namespace viewaug
