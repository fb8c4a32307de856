// Options of 2D-to-3D alignment (paper Sec. 4), the manifest's "alignment" section.
#pragma once

#include <string>
#include <vector>

#include "core/options.h"

namespace viewaug {

// Largest alignment.prune_cells: the coarse stage retries with a wider window (p -> 2p + 1)
// while no sample survives, up to this many cells (augment/align/align.cc).
constexpr double kMaxPruneCells = 64;

// Where each object's alignment comes from: kAlign runs the paper's coarse -> fine -> part
// alignment on the box and the photo; kAnnotation takes the dataset's own <viewpoint> (and
// <shape> when it names a loadable model, else the class's first model), e.g. Pascal3D+.
enum class AlignSource { kAlign, kAnnotation };
template <>
struct EnumNames<AlignSource> {
  static constexpr std::array<std::pair<AlignSource, const char*>, 2> kTable{
      {{AlignSource::kAlign, "align"}, {AlignSource::kAnnotation, "annotation"}}};
};

// The query's foreground mask: GrabCut from the box, the box itself, the dataset's mask, or
// "guided": GrabCut from the box for a first coarse search, then GrabCut again seeded by that
// coarse alignment's silhouette (GuidedQueryMask, align.h) for a second coarse search and the
// fine and part stages.
enum class QueryMaskMethod { kGrabCut, kBox, kAnnotation, kGuided };
template <>
struct EnumNames<QueryMaskMethod> {
  static constexpr std::array<std::pair<QueryMaskMethod, const char*>, 4> kTable{
      {{QueryMaskMethod::kGrabCut, "grabcut"},
       {QueryMaskMethod::kBox, "box"},
       {QueryMaskMethod::kAnnotation, "annotation"},
       {QueryMaskMethod::kGuided, "guided"}}};
};

// The fine stage's search space (align.h, b): the 10 parameters x about the coarse camera, each
// annealed from 0 within [-bound, bound] with initial step `step` (anneal.h shrinks it), and the
// prior's scale (x_i / bound_i). Values tuned on viewbench-cars with benchmarks/align_bench.
//   x0..x2  rotation vector, radians, left-multiplied onto the camera's rotation
//   x3, x4  image-plane shift of the object's centre, as a fraction of its depth
//   x5      log depth
//   x6      log focal length, with a dolly of the same factor (the object keeps its size: FOV)
//   x7..x9  log stretch along the object's x, y, z
struct FineSpace {
  double rotation_step = 0.12, rotation_bound = 0.8;
  double shift_step = 0.03, shift_bound = 0.3;
  double log_depth_step = 0.05, log_depth_bound = 0.5;
  double log_focal_step = 0.25, log_focal_bound = 1.2;
  double log_stretch_step = 0.06, log_stretch_bound = 0.3;
  std::vector<double> Steps() const;   // x0..x9
  std::vector<double> Bounds() const;  // x0..x9
  bool Check(std::string* why) const;  // every step and bound > 0 and finite
};

// The per-part stage's search space (align.h, c): per part, rotation (3), translation (3) and log
// scale (3) about the part's centre, absolute values about the fine alignment, annealed from 0
// within [-limit, limit] with initial step *_step.
struct PartLimits {
  double rotation = 0.08, rotation_step = 0.03;        // radians per axis
  double translation = 0.03, translation_step = 0.01;  // object units (the shape's longest side is 1)
  double log_scale = 0.08, log_scale_step = 0.03;
  bool Check(std::string* why) const;  // every limit and step > 0 and finite
};

// GrabCut's frame for the query mask (QueryMask and GuidedQueryMask, align.h): the box grown on
// each side by `context` times its width (left and right) and height (top and bottom), the
// background model's sample, then downscaled so that its longest side is at most `resolution`
// pixels. Measured on viewbench-cars (query mask IoU against the true masks; align_bench, part
// stage, AMD EPYC AVX-512), context 0.1 / resolution 240 (the previous frame) -> 0.3 / 360:
// train_side (side views: long, low boxes whose 10% margin holds a strip of background a few
// pixels high) 0.853 -> 0.909 (11 of 24 objects better by more than 0.02, none worse), test_pos
// 0.940 -> 0.944; alignment in README.md ("Alignment accuracy").
struct MaskFrame {
  double context = 0.3;  // in [0, 2]
  int resolution = 360;  // pixels, in [32, 4096]
};

// "alignment": 2D-to-3D alignment (paper Sec. 4).
struct AlignmentOptions : Checkable<AlignmentOptions> {
  AlignSource source = AlignSource::kAlign;  // "align" | "annotation" (see AlignSource)
  std::string database;            // shape-view database file; "" = OUTPUT/shapeview.db
  std::string lda_stats;           // whitening statistics file; "" = OUTPUT/lda_stats.bin
  std::vector<std::string> lda_photos;  // natural photos without the classes (globs); [] = Debian defaults
  int samples_per_shape = 256;     // shape-view samples per CAD shape (offline phase)
  bool vary_view = true;           // sample the 7-D view space (else a fixed turntable)
  bool vary_envmap = true;         // random envmap rotation per sample
  bool vary_roll = true;           // random roll per sample
  Range focal_mm = {20.0, 200.0};  // focal length range of the samples (mm, 36 mm sensor)
  Range roll = {-10.0, 10.0};      // roll range of the samples (degrees)
  int hog_cells = 150;             // approximate HOG cells of an exemplar template
  double prune_cells = 1.0;        // drop samples whose box differs by more than this (HOG cells), in [0, kMaxPruneCells]
  double lda_regularization = 0.01;  // added to the diagonal of Sigma; > 0
  QueryMaskMethod mask = QueryMaskMethod::kGrabCut;  // query mask: "grabcut" (from the box), "box", "annotation", "guided"
  MaskFrame mask_frame;            // GrabCut's context and resolution (grabcut, guided), manifest "mask_frame"
  int fine_iterations = 300;       // simulated annealing iterations (fine)
  int fine_params_per_move = 3;    // parameters changed per move (of 10)
  int part_passes = 20;            // per-part passes
  int part_iterations = 20;        // iterations per pass
  int render_size = 120;           // longest side (px) of on-the-fly renders during annealing (above the
                                   // ~100 px a 150-cell FHOG template reads; 160 gave the same IoU, 1.6x slower)
  int min_box_px = 24;             // objects with a smaller box side are skipped
  // Weight of the fine and part stages' box-fit term (AlignCostOptions::box_fit_weight: 1 - the
  // IoU of the silhouette's bounding box and the user's box); 0 = off, the paper's cost.
  double box_fit = 0.0;
  // Fine hypotheses (an addition to the paper, issue 22): the fine stage anneals from the best
  // coarse sample and from the next best ones that are not the same shape within
  // fine_hypothesis_azimuth degrees of azimuth of one already taken, up to this many in all,
  // and keeps the one of lowest fine cost (then flip and part go on from it). 1 = the paper's
  // single coarse start. Costs one fine stage per hypothesis.
  int fine_hypotheses = 1;
  double fine_hypothesis_azimuth = 45.0;  // degrees, in [0, 180]
  // Annealing iterations of each further start (0 = fine_iterations). Fewer cost less and make
  // a further start win only when it is clearly better than the first, annealed longer.
  int fine_hypothesis_iterations = 0;
  // The annealing ranges (issue 22: a class's own, e.g. finer for chairs): the fine stage's
  // bounds, manifest "fine_ranges" {rotation, shift, log_depth, log_focal, log_stretch}, and
  // the part stage's limits, "part_ranges" {rotation, translation, log_scale}; their steps stay.
  FineSpace fine_space;
  PartLimits part_limits;
  // Weight p of a Gaussian prior about the coarse alignment in the fine stage (an addition to
  // the paper), manifest "fine_prior": the annealed cost adds p * sum_i (x_i / bound_i)^2 over
  // the 10 parameters, so that moves along directions the FHOG cost hardly sees do not drift
  // far from the view the coarse detector found; >= 0, 0 = the paper's cost (no prior). On
  // viewbench-cars (226 objects, benchmarks/align_bench) p = 0, 0.03, 0.1, 0.3 keep fine's
  // azimuth within 30 degrees for 172, 175, 178, 181 objects (coarse 180) at mean IoU 0.898,
  // 0.900, 0.898, 0.899.
  double fine_prior = 0.3;
  std::vector<OptionError> Errors() const;
};

// The front/rear vote (augment/align/front_rear_vote.h, issue 22): a second pass over every
// aligned object of a class that turns the ones the class's other photographs say are seen
// from the other side. The manifest's classes[].front_rear_vote.
struct FrontRearVoteOptions {
  int cells = 120;                // cells of an object's grid (its box's aspect), >= 9
  int cell_size = 8;              // FHOG cell size (px) of the resampled crop
  double sigma_azimuth = 25;      // kernel widths (degrees) about a hypothesis
  double sigma_elevation = 15;
  double min_weight = 2;          // kernel weight each side needs (else margin 0)
  bool mirror = true;             // also the mirror image of every crop, at -azimuth
  double regularization = 0.1;    // lambda added to Sigma's diagonal (the alignment's LDA: 0.01)
  double threshold = 2.0;         // a turnable object turns when its margin < -threshold
  int rounds = 4;                 // at most this many rounds (>= 1)
  // Bound on the covariances held at once (MB), whatever the thread count: each grid size
  // factors one Sigma of (31 x map cells)^2 doubles (about 200 MB at 160 cells); a larger one
  // is factored alone. Does not change the result.
  int factor_memory_mb = 1024;
  bool Check(std::string* why) const;
};

// The options above that act per object (mask, mask_frame, prune_cells, fine_* including the
// fine_hypothesis_* ones, part_*, render_size, min_box_px, box_fit, the annealing ranges
// fine_space and part_limits, fine_prior), which a manifest class may
// set for its own objects (classes[].alignment); the others describe the shape-view database
// that every class shares. Copies them from `from`.
void CopyPerObjectAlignment(const AlignmentOptions& from, AlignmentOptions* to);

}  // namespace viewaug
