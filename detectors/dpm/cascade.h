// Fast detection paths for a DPM (options of DetectDpm):
//  - a coarser detection pyramid (DetectOptions::interval, e.g. 5 levels per octave for a
//    model trained with 10: the filters do not depend on the interval, only the scales
//    sampled do; parts stay one octave finer);
//  - the star-cascade of Felzenszwalb, Girshick & McAllester, "Cascade Object Detection with
//    Deformable Part Models" (CVPR 2010), Sec. 3-5: FHOG cells projected on the top `dims`
//    principal components, a hypothesis (component, level, root position) is scored by cheap
//    PCA filters first (root, then each part: the distance transform of its PCA response,
//    computed densely for a level the first time a hypothesis needs it),
//    then the PCA scores are replaced one by one by the full scores (root, then each part);
//    after every one of these 2 (n + 1) stages it is pruned when its partial score falls
//    below that stage's threshold (CalibrateCascade), one of:
//     - kPaa: the paper's Sec. 5 PAA ("probably approximately admissible")
//       thresholds t_k = min over the training positives that score above the detection
//       threshold T of their partial score after stage k (minus `slack`): absolute, so a
//       hypothesis is dropped as soon as it falls below every positive;
//     - kRelative (default): T + min over positives of (partial after stage k - final
//       score), minus `slack`: a positive that scores s keeps every hypothesis that scores
//       s - T lower at each stage too. Far more lenient, slower.
//    Why not the paper's by default: PAA assumes the training positives score on test images
//    as they do in training. A model trained on few positives (26 side views) fits them with
//    margins that test cars do not reach, and their PAA thresholds prune every test hypothesis
//    (tests/dpm/cascade_test.cc measures this: all of them on the test images it uses).
// The stages run in two passes per (component, level): the PCA stages at every root
// position, then the rest for the survivors. When the survivors are more than 1/16 of the
// positions (CascadeOptions::dense_share), the level is scored densely as the exact detector does (ScoreComponentLevel)
// and every survivor above the threshold is kept with its exact score (the exact stages do
// not prune there); otherwise, where the cascade evaluates the full model, the score is the
// exact model score too: each
// part's full contribution max_q (part(q) - def(q - anchor)) is found by branch and bound over
// all q (no window): the PCA score plus a Cauchy-Schwarz bound on the residual,
//   <w_c, x_c> <= <P w_c, P x_c> + |w_c - P'P w_c| |x_c - P'P x_c|   (P: the basis),
// bounds part(q) from above, and q far from the anchor are excluded by a global bound on
// part(q) from the FHOG value ranges. So a detection the cascade keeps has the score (and,
// but at near-ties, the part placements) of the exact path; what the cascade can lose is
// hypotheses pruned by the PCA stages or by offsets that the positives do not bound.
#pragma once

#include <limits>
#include <string>
#include <vector>

#include <opencv2/core.hpp>

#include "detectors/dpm/model.h"
#include "detectors/dpm/score.h"
#include "detectors/dpm/train.h"
#include "detectors/features/fhog.h"

namespace viewaug {

// PCA filters and stage offsets of one model (BuildCascade, then CalibrateCascade).
struct DpmCascade {
  int dims = 0;                // principal components kept (0: not built)
  int channels = 0;            // feature channels of the model (32)
  std::vector<float> basis;    // dims x channels, row-major, orthonormal rows (descending eigenvalue)
  int window = 4;              // exact part terms are searched in |dx|, |dy| <= window first
  int dense_share = 16;        // CascadeOptions::dense_share
  struct Component {
    // dims + 1 channels rounded up to 8: the projected filter cells P w_c, then
    // |w_c - P'P w_c| (root: 0), then zeros.
    FhogMap root;
    std::vector<FhogMap> parts;
    std::vector<FhogMap> parts_approx;  // the same with the residual channel 0 (PCA score only)
    std::vector<double> part_upper;  // upper bound of the full part score at any position
    double score_upper = 0;          // ComponentScoreUpperBound (components at or below the
                                     // threshold are skipped)
  };
  std::vector<Component> components;  // as model.components
  // Size 2 (parts + 1): stage 0 = PCA root + bias, k = 1..parts: + PCA part k, parts + 1:
  // full root instead of PCA root, parts + 1 + k: full part k instead of PCA part k (the last
  // one is the model score, offset 0). Empty: no pruning (every hypothesis is scored fully).
  // Stage k prunes below base + offsets[k], base = threshold_base, or the detection
  // threshold when threshold_base is NaN (kRelative).
  std::vector<double> offsets;
  double threshold_base = std::numeric_limits<double>::quiet_NaN();
  int calibration_positives = 0;      // positives the offsets came from

  bool empty() const { return dims == 0; }
};

// How CalibrateCascade turns the positives' partial scores into stage thresholds.
enum class CascadeThresholds {
  kRelative,  // T + min (partial_k - score) over positives (lenient; the default)
  kPaa,       // the paper's: t_k = min partial_k over positives scoring above T (absolute)
};

struct CascadeOptions {
  int pca_dims = 5;       // the paper's 5 principal components
  int window = 4;         // first search window of the exact part terms (part cells)
  double slack = 0.0;     // subtracted from every calibrated threshold but the last (more recall)
  // Each stage's offset is this quantile of the positives' values instead of their minimum
  // (0): the lower order statistic at index floor(quantile * (n - 1)) of the n sorted values.
  // A few positives that score far lower than the rest at some stage then stop setting the
  // threshold for all of them. In [0, 0.5].
  double quantile = 0.0;
  // A (component, level) whose PCA-stage survivors exceed 1 / dense_share of its root
  // positions is finished by the exact detector's dense scoring: per position that costs
  // 8 parts x 4 part cells x one 6x6x32 filter, less than a branch-and-bound part search
  // (~81 PCA and a few full filter evaluations per part) once survivors are that many.
  // 0: never (every survivor by branch and bound).
  int dense_share = 16;
  CascadeThresholds thresholds = CascadeThresholds::kRelative;
  bool Check(std::string* why) const;
};

// Options of DetectDpm. The defaults are the exact detector (model.interval, no cascade).
struct DetectOptions {
  double threshold = -1.0;        // keep placements with score > threshold
  double nms_overlap = 0.5;       // NonMaxSuppression overlap
  int interval = 0;               // pyramid levels per octave; 0 = the model's (training) interval
  const DpmCascade* cascade = nullptr;  // non-null (built for this model): star-cascade scoring
  bool Check(std::string* why) const;
};

// The PCA basis from the model's filters (the uncentred second moment of every root and part
// filter cell of every component, cv::eigen, top `dims` eigenvectors; the paper's Sec. 4 uses
// the features' principal components, which the filters' dominant directions approximate),
// the projected filters, residual norms and part upper bounds. Offsets are left empty.
// Requires options.Check(), a model with 32-channel filters.
DpmCascade BuildCascade(const DpmModel& model, const CascadeOptions& options);

// The stage thresholds from positives (CVPR 2010 Sec. 5): each positive box's highest-scoring
// exact placement (any component) on the pyramid of DetectOptions::interval whose root box
// overlaps it by >= min_overlap (VOC IoU) is scored stage by stage by the cascade without
// pruning. With T = detect.threshold:
//  - kPaa: over the positives whose score is > T, threshold_base = T and
//    offset[k] = min partial_k - T - options.slack, i.e. t_k = min partial_k - slack (with
//    options.quantile > 0: that quantile of partial_k instead of the minimum): fixed
//    thresholds, valid for detection at any threshold >= T (the last stage is T itself);
//  - kRelative: over all those positives, offset[k] = min (partial_k - score) - slack and
//    threshold_base NaN (stages follow the detection threshold).
// offset of the last stage is 0. Boxes without such a placement are skipped. Returns the
// number of positives used (also stored in calibration_positives). Throws InputError when no
// positive is usable.
int CalibrateCascade(const DpmModel& model, const std::vector<DpmTrainImage>& positives,
                     const DetectOptions& detect, const CascadeOptions& options,
                     DpmCascade* cascade, double min_overlap = 0.7);

// Counters of one ScorePlacementsCascade call (for benchmarks and reports).
struct CascadeStats {
  // stopped_at[k]: hypotheses pruned at stage k; the last entry (index 2 (parts + 1)): those
  // that completed every stage (then kept iff score > threshold). Stage parts + 1 + k is
  // counted as pruned when the hypothesis failed after part k's exact term.
  std::vector<int64_t> stopped_at;
  int64_t exact_part_fallbacks = 0;  // exact part terms not certified inside the PCA window
  int64_t dense_levels = 0;          // (component, level) pairs finished by dense exact scoring
};

// ScorePlacements with the cascade: the placements (same order: component, level, ry, rx)
// whose cascade-evaluated score is > threshold. Levels in parallel, deterministic.
std::vector<Placement> ScorePlacementsCascade(const DpmModel& model, const DpmCascade& cascade,
                                              const FhogPyramid& pyramid, cv::Size image_size,
                                              double threshold, CascadeStats* stats = nullptr);

// The pyramid DetectDpm uses for `options` (model padding, options.interval or the model's).
FhogPyramid BuildDetectPyramid(const cv::Mat& image, const DpmModel& model, const DetectOptions& options);

// DetectDpm with options: the exact path when interval is 0 (or the model's) and cascade is
// null (then identical to DetectDpm(model, image, threshold, nms_overlap)).
// stats (optional, cascade only) accumulates the cascade's counters.
std::vector<Placement> DetectDpm(const DpmModel& model, const cv::Mat& image, const DetectOptions& options,
                                 CascadeStats* stats = nullptr);

}  // namespace viewaug
