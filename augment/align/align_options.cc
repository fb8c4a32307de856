#include "augment/align/align_options.h"

namespace viewaug {

using namespace option_rules;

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
  r.Within("fine_iterations", fine_iterations, 0, 100000);
  r.Within("fine_params_per_move", fine_params_per_move, 1, 10, "of 10 parameters");
  r.Within("part_passes", part_passes, 0, 10000);
  r.Within("part_iterations", part_iterations, 0, 10000);
  r.Within("render_size", render_size, 32, 4096, "pixels");
  r.Within("min_box_px", min_box_px, 1, 100000, "pixels");
  if (!std::isfinite(box_fit)) r.Fail("box_fit", Str(Num(box_fit), " is not a finite number"));
  else r.Within("box_fit", box_fit, 0.0, 1000.0);
  r.Within("fine_hypotheses", fine_hypotheses, 1, 64);
  r.Within("fine_hypothesis_iterations", fine_hypothesis_iterations, 0, 100000);
  if (!std::isfinite(fine_hypothesis_azimuth)) r.Fail("fine_hypothesis_azimuth", Str(Num(fine_hypothesis_azimuth), " is not a finite number"));
  else r.Within("fine_hypothesis_azimuth", fine_hypothesis_azimuth, 0.0, 180.0, "degrees");
  return e;
}

void CopyPerObjectAlignment(const AlignmentOptions& from, AlignmentOptions* to) {
  to->mask = from.mask;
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
}

}  // namespace viewaug
