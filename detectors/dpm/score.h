// DPM scoring: filter responses on a feature pyramid, generalised distance transforms, the
// score of every root placement of every component (PAMI 2010 eq. 9-10), detections, NMS,
// and the feature vector of a placement (for latent-SVM training).
#pragma once

#include <array>
#include <cstdint>
#include <string>
#include <vector>

#include <opencv2/core.hpp>

#include "datasets_manifest/dataset.h"
#include "detectors/dpm/model.h"
#include "detectors/features/fhog.h"

namespace viewaug {

// A dense rows x cols grid of scores, row-major.
struct ScoreMap {
  int rows = 0, cols = 0;
  std::vector<float> v;
  float at(int r, int c) const { return v[static_cast<size_t>(r) * cols + c]; }
  float& at(int r, int c) { return v[static_cast<size_t>(r) * cols + c]; }
};

// Cross-correlation (what DPM calls convolution) of `map` with `filter`:
//   out(y, x) = sum_{fy, fx, k} map(y + fy, x + fx, k) * filter(fy, fx, k)
// for 0 <= y <= map.rows - filter.rows, 0 <= x <= map.cols - filter.cols (an empty map if the
// filter does not fit). Requires equal channel counts. Each filter row is one dot product
// over filter.cols * channels contiguous floats (the map's cells are contiguous too), summed
// in a fixed order (correlate.cc: "by rows"): the result depends neither on threads nor on the
// instruction set (core/isa.h: AVX-512, AVX2 and scalar give the same bits).
ScoreMap Correlate(const FhogMap& map, const FhogMap& filter);

// The same, the obvious 5-loop way with double accumulation (the test's reference).
ScoreMap CorrelateNaive(const FhogMap& map, const FhogMap& filter);

// Correlate for several filters of one shape (rows, cols, channels == map.channels) at once:
// (*out)[k] equals Correlate(map, *filters[k]) up to float rounding (another summation
// order, correlate.cc's "tiled" arithmetic when filter.cols * channels is a multiple of 8: one
// 16- or 8-lane accumulator per output over the whole filter, reduced once). The map cells
// loaded for one output are shared by up to 4 filters (register tiling), which is what makes
// the parts of all components of a level cheap. Deterministic: fixed order, no threads, the
// same bits on every instruction set (core/isa.h).
void CorrelateBatch(const FhogMap& map, const std::vector<const FhogMap*>& filters,
                    std::vector<ScoreMap>* out);

// CorrelateBatch's output (r, c) for `filter` alone, computed with the same arithmetic (so the
// value is bit-identical to ScoreLevel's filter responses): the response at one position,
// for scoring a few positions without correlating the whole map (the cascade). Requires
// equal channel counts and the filter inside the map at (r, c).
float ScoreFilterAt(const FhogMap& map, const FhogMap& filter, int r, int c);

// Generalised distance transform (Felzenszwalb & Huttenlocher, "Distance Transforms of
// Sampled Functions", ToC 2012 / TR 2004; the lower-envelope algorithm, O(n) per line,
// separable: first along x, then along y), in DPM's "max" form:
//   out(y, x) = max_{qy, qx} in(qy, qx) - (def[0] dx + def[1] dx^2 + def[2] dy + def[3] dy^2)
//   with dx = qx - x, dy = qy - y,
// over all (qy, qx) of the input grid; arg_x/arg_y (if not null) get the maximising qx, qy
// (ties: the first in the envelope). Requires def[1] > 0, def[3] > 0 and a non-empty map.
ScoreMap DistanceTransform(const ScoreMap& in, const std::array<double, 4>& def,
                           std::vector<int>* arg_x, std::vector<int>* arg_y);

// Adds part `part`'s distance-transformed response `resp` (a part-level response map) at
// every root position's anchor (2 rx + off_x + anchor_x, likewise y; off = PartLevelCell(0,
// ...)) to `score` (-infinity where the anchor falls outside `resp`), and records the argmax
// in part_x/part_y (both null: values only): ScoreLevel's per-part step (the transform evaluated
// at the anchors only).
void AddPartAtAnchors(const ScoreMap& resp, const DpmPart& part, int off_x, int off_y,
                      ScoreMap* score, std::vector<int>* part_x, std::vector<int>* part_y);

// An upper bound of component `comp`'s score (PAMI 2010 eq. 9) at any placement on any pyramid
// of FHOG maps: bias + for the root and each part, the sum over filter cells and channels of
// max(0, w) x FhogChannelUpperBound (FHOG values lie in [0, that bound]) + each part's largest
// deformation bonus, a^2 / 4b + c^2 / 4d (the least cost a dx + b dx^2 + c dy + d dy^2 over real
// displacements). A component whose bound is <= the detection threshold cannot place anything
// above it; ScorePlacements and the cascade skip it. Loose for trained filters, but a component
// trained on negatives only (bias near -1, small or zero filters: then the bound is the bias
// itself) is skipped at usual thresholds.
double ComponentScoreUpperBound(const DpmModel& model, int comp);

// One filter's share of that bound: sum over cells and channels of max(0, w) x
// FhogChannelUpperBound (no margin), >= its response at any position of any FHOG map.
double FilterScoreUpperBound(const FhogMap& filter);

// The part-level padded cell that covers the same image point as root-level padded cell
// `root_cell` (see FhogLevel::CellX): 2 root_cell - 2 root_pad + part_pad + 1.
inline int PartLevelCell(int root_cell, int root_pad, int part_pad) {
  return 2 * root_cell - 2 * root_pad + part_pad + 1;
}

// Cells [r0, r0 + rows) x [c0, c0 + cols) of `map`; cells outside the map are zero.
FhogMap CropFhog(const FhogMap& map, int r0, int c0, int rows, int cols);

// The pyramid options of a model (32 channels, its padding, cell size, interval and resampling).
PyramidOptions DpmPyramidOptions(const DpmModel& model);

// The pyramid a model is evaluated on: BuildPyramid with DpmPyramidOptions.
FhogPyramid BuildDpmPyramid(const cv::Mat& image, const DpmModel& model);

// Scores of one component at one root level l (>= interval): score(ry, rx) = root response +
// sum over parts of the distance-transformed part response at the part's anchor on level
// l - interval + bias * bias_feature; -infinity where an anchor falls outside the part level.
// part_x/part_y[i][ry * cols + rx] hold the chosen position of part i (part-level cells).
// score(ry - y0, rx - x0) is root position (rx, ry): x0 = y0 = 0 except for ScoreLevelWindow.
struct LevelScores {
  int level = -1, component = -1;
  int x0 = 0, y0 = 0;
  ScoreMap score;
  std::vector<std::vector<int>> part_x, part_y;
};
LevelScores ScoreComponentLevel(const DpmModel& model, const FhogPyramid& pyramid, int level,
                                int component);

// ScoreComponentLevel for several components of one root level in one pass: root and part
// filters of equal shape are correlated together (CorrelateBatch) and each part's distance
// transform is evaluated only at the anchors (every other cell of every other row), with the
// same envelope arithmetic as DistanceTransform. out[i] is for components[i].
std::vector<LevelScores> ScoreLevel(const DpmModel& model, const FhogPyramid& pyramid, int level,
                                    const std::vector<int>& components);

// ScoreComponentLevel at the root positions of `roots` only (a non-empty rectangle of
// positions of the level's response grid, rx in [roots.x, roots.x + roots.width), likewise ry):
// for callers that need a few placements, such as training's latent positives (the placements
// overlapping a box). Out: x0 = roots.x, y0 = roots.y, a roots.height x roots.width map.
// Each part's response is computed only on a window of the part level around the rectangle's
// anchors, and the window is widened until no part position outside it can reach the value
// found inside: responses outside are at most FilterScoreUpperBound, and the deformation
// cost of reaching them exceeds that bound less the value found, with a margin for rounding
// (the window is the whole level at the latest). So every score equals ScoreComponentLevel's
// bit for bit (filter responses have per-output arithmetic, correlate.cc; the transform's
// value is the maximum's own expression), and so does the argmax but at exact ties between
// two part positions, where the lower envelope and the windowed maximum may differ anyway.
// `stats` (may be null) counts the windows widened.
struct WindowScoreStats {
  int64_t parts = 0;       // part transforms computed
  int64_t widened = 0;     // of them, widened at least once
  int64_t cells = 0;       // part-response cells computed (all windows, widened ones too)
};
LevelScores ScoreLevelWindow(const DpmModel& model, const FhogPyramid& pyramid, int level,
                             int component, const cv::Rect& roots, WindowScoreStats* stats = nullptr);

// The straightforward reference for the tests: CorrelateNaive (double accumulation) and the
// full-map DistanceTransform, then the anchors read out. ScoreComponentLevel must agree with
// it up to float rounding of the filter responses (and equal argmax except at near-ties).
// naive = false uses Correlate instead of CorrelateNaive: that is the detector before the
// batched path (kept so that benchmarks/dpm_bench.cc can time both in one run).
LevelScores ScoreComponentLevelReference(const DpmModel& model, const FhogPyramid& pyramid,
                                         int level, int component, bool naive = true);

// One root placement with its parts.
struct Placement {
  int component = -1, level = -1, rx = 0, ry = 0;
  std::vector<int> px, py;   // part positions on level - interval
  double score = 0.0;
  Box box;                   // the root filter's extent in the image, clipped, VOC 1-based
};

// The root box of a placement in image pixels, 1-based inclusive, clipped to the image.
Box PlacementBox(const FhogLevel& level, int rx, int ry, int rows, int cols, cv::Size image);

// The bounding rectangle of the root positions (rx, ry) of a rows x cols filter on `level`
// whose placement box (PlacementBox, clipped to `image`) overlaps `box` by at least
// `overlap` (BoxOverlap); empty when none does (or the filter does not fit the level).
// Every such position lies inside it, and each of its four edges holds one.
cv::Rect OverlappingRoots(const FhogLevel& level, int rows, int cols, cv::Size image, const Box& box,
                          double overlap);

// The placement of ls.component at root position (rx, ry) of level ls.level, as scored by
// ScoreLevel: its score, part positions and box (PlacementBox; image = the original size).
// Requires (rx, ry) inside ls's map (offset by ls.x0, ls.y0).
Placement PlacementAt(const DpmModel& model, const FhogPyramid& pyramid, const LevelScores& ls, int rx,
                      int ry, cv::Size image);

// Every placement of every component on every root level with score > threshold, with boxes
// (image_size is the original image's size). Order: component, level, ry, rx (deterministic).
// Levels are scored in parallel (one job per level, all components: ScoreLevel).
std::vector<Placement> ScorePlacements(const DpmModel& model, const FhogPyramid& pyramid,
                                       cv::Size image_size, double threshold);

// Greedy non-maximum suppression as voc-release5's nms.m: placements sorted by score
// (descending, stable), each kept box suppresses every later box b with
//   intersection(kept, b) / area(b) > overlap      (VOC +1 areas; area of the *candidate*)
// Ensures: the kept placements in score order; the highest-scoring box is kept; no kept box
// covers more than `overlap` of a lower-scoring kept box. Idempotent.
std::vector<Placement> NonMaxSuppression(std::vector<Placement> placements, double overlap);

// Bbox prediction (components with bbox_coef) of placements scored on `pyramid`, then NMS:
// the last steps of DetectDpm, shared with the fast paths (cascade.h).
std::vector<Placement> FinishDetections(const DpmModel& model, const FhogPyramid& pyramid,
                                        std::vector<Placement> placements, cv::Size image_size,
                                        double nms_overlap);

// Detects with `model`: ScorePlacements, NMS, optional bbox prediction (components with
// bbox_coef), boxes clipped to the image.
std::vector<Placement> DetectDpm(const DpmModel& model, const cv::Mat& image, double threshold,
                                 double nms_overlap);

// Layout of the parameters of base component c in a flat vector: root filter, then per part
// its filter and 4 deformation weights, then the bias. BlockSize is its length.
size_t BlockSize(const DpmComponent& c);
// Copies the parameters of base component c to/from a flat block (def weights as they are).
void ComponentToBlock(const DpmComponent& c, std::vector<float>* block);
void BlockToComponent(const std::vector<float>& block, DpmComponent* c);

// The feature vector x of a placement in the parameter layout of its base component
// (mirror_of, or itself), so that w_block . x == placement score (up to float rounding):
// root cells, part cells (FlipFhog'ed for a mirrored component), -(dx, dx^2, dy, dy^2)
// (dx negated for a mirrored component), bias_feature. Returns the base component index.
int PlacementFeatures(const DpmModel& model, const FhogPyramid& pyramid, const Placement& p,
                      std::vector<float>* x);

}  // namespace viewaug
