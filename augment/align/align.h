// The on-line phase of 2D-to-3D alignment (Rematas et al. 2016, Sec. 4.2): for one object of a
// photo (its box, plus a foreground mask made from the box) find a CAD shape, a camera and
// per-part model matrices.
//  a) coarse (Sec. 4.2.1): the shape-view sample (shapeview_db.h) whose grid is within
//     prune_cells of the query's (pruning) and that maximises S(d, x) + S(d_mask, x_mask)
//     (calibrated LDA scores, equal weights). The sample's render camera is mapped to the photo
//     by the 2-D similarity taking the sample's box to the query box (equal area, same centre),
//     i.e. by changing focal length and principal point.
//  b) fine (Sec. 4.2.2): simulated annealing (anneal.h) over 10 parameters: rotation (3, an
//     axis-angle in camera coordinates about the object's centre), translation (2 in the image
//     plane, as a fraction of depth, and 1 along the view axis, log depth), FOV (1, log focal,
//     with a compensating dolly so the object keeps its image size) and non-uniform scale (3,
//     log scale along the object's x, y, z about the origin, i.e. the car stays on the ground).
//     Cost (AlignCostOptions), between a render of the candidate (render_size, AO off) and
//     the query over the query's feature window (the box grown by one cell):
//       w_l D_lum + w_m D_mask  [+ b * ring]  [+ u * (1 - IoU)]  [+ p * |x / bounds|^2]
//     D = mean squared FHOG difference; the paper's "luminance and mask HOG distance ... with
//     equal weights" read as w = 1 / (the query's mean squared feature value) per term, so that
//     neither term dominates by its scale (most mask cells are empty); ring = covered share of
//     the window's outer pixel ring (the user's box as a constraint: without it the FHOG
//     distance is lowest for a shape blown up past the window, whose silhouette edges it
//     cannot see); IoU = of the rendered coverage and the query mask over the window (a
//     pixel-level mask term, an addition to the paper); the last term is a prior about the
//     coarse start over the 10 parameters x (AlignmentOptions::fine_prior). The result is the lowest-cost
//     state seen, so never costlier than the coarse start.
//  c) per part (Sec. 4.2.3): part_passes passes; each picks a random part and anneals its
//     rotation (3), translation (3) and log scale (3) about the part's centre for
//     part_iterations iterations, clamped to small perturbations (PartLimits); the camera
//     stays fixed. A pass keeps its result only if it lowers the cost.
// Occluded and truncated objects (AlignQuery::exclude, ::truncated): the query mask never claims
// excluded pixels, and every cost term above skips them (and, beyond a truncated box side, the
// outside of the photo), so only the visible part is matched.
// Baselines (for benchmarks): "nn" = pruned sample nearest in raw luminance FHOG (L2), "lda" =
// best calibrated luminance LDA score alone.
#pragma once

#include <memory>
#include <mutex>
#include <map>
#include <string>
#include <vector>

#include <nlohmann/json_fwd.hpp>
#include <opencv2/core.hpp>

#include "augment/align/features.h"
#include "augment/align/shapeview_db.h"
#include "augment/mesh/mesh.h"
#include "core/camera.h"
#include "datasets_manifest/dataset.h"
#include "augment/align/align_options.h"

namespace viewaug {

// The alignment code's version. A change that alters what AlignObject returns for the same
// inputs (options, database, photo, seed) bumps it; the augment job records it in each stored
// alignment and makes an alignment of another version again (its cache key cannot see code).
// 1: the version field itself (2026-12-25); 2: the rear-light check lets the fine cost decide
// when its cue is silent (AlignCostOptions::flip_silent_by_cost).
inline constexpr int kAlignerVersion = 2;

// The result of one stage.
struct StageResult {
  std::string name;                   // "nn", "lda", "coarse", "fine", "flip", "part"
  int shape = -1;                     // index into the database's shapes
  int sample = -1;                    // database sample (detection stages), else the coarse one
  Camera camera;                      // photo camera (photo size), object at identity
  Eigen::Vector3d scale = Eigen::Vector3d::Ones();  // object stretch (x, y, z)
  std::vector<Eigen::Matrix4d> parts;               // per-part model matrices (empty = identity)
  double score = 0;                   // detection stages: S; annealing stages: final cost
  double start_score = 0;             // annealing stages: the cost of the stage's start state
  double seconds = 0;                 // wall time of the stage
  double cpu_seconds = 0;             // process CPU time during the stage (all threads; a per-object
                                      // figure only when objects are aligned one at a time)
  // "flip" stage only: the turned hypothesis's fine cost (in the augment job's alignment files,
  // the front/rear vote's turnable test) and the appearance distances (cues.h, diagnostics, not
  // in the JSON) of the fine result and of the turned one.
  double alt_score = 0, appearance = 0, alt_appearance = 0;
};

struct Alignment {
  std::string image_id;
  int object_index = 0;
  std::string class_name;
  Box box;                            // query box (VOC, 1-based inclusive)
  int width = 0, height = 0;          // photo size
  std::string shape_spec;             // the chosen CAD shape
  // Final result (the last stage run):
  Camera camera;
  ViewParams view;                    // viewbench convention about the stretched shape's box centre
  Eigen::Vector3d scale = Eigen::Vector3d::Ones();
  std::vector<Eigen::Matrix4d> parts;
  double mask_seconds = 0;            // time to make the query mask
  std::vector<StageResult> stages;    // in the order run

  const StageResult* Stage(const std::string& name) const;
};

nlohmann::json AlignmentResultToJson(const Alignment& a);
// Throws InputError naming `what` (e.g. the file) for missing or malformed fields.
Alignment AlignmentResultFromJson(const nlohmann::json& j, const std::string& what);
void WriteAlignmentJson(const std::string& path, const Alignment& a);
Alignment ReadAlignmentJson(const std::string& path);

struct AlignStages {
  bool baselines = false;  // also run nn and lda
  bool fine = true;
  bool part = true;
  // Optional out: the query mask (CV_8U, non-zero = object) the last coarse, the fine and the
  // part stages used.
  cv::Mat* query_mask = nullptr;
  // The flip stage (AlignCostOptions::flip_check) takes the other of its two hypotheses than its
  // cues choose: how a second pass applies the front/rear vote's turn (front_rear_vote.h) to an
  // object, re-aligned with the same seed (the stages before flip are the same, bit for bit).
  bool invert_flip = false;
};

// Sides of a box (e.g. those on the image border past which the object continues).
struct BoxSides {
  bool left = false, top = false, right = false, bottom = false;
  bool Any() const { return left || top || right || bottom; }
};

// The sides of `box` (VOC, 1-based inclusive) within tolerance_px of the border of a
// width x height photo. A caller that knows the object is truncated (VOC <truncated>) passes
// these as AlignQuery::truncated; a box that merely touches the border need not be truncated.
BoxSides BorderSides(const Box& box, int width, int height, double tolerance_px = 1.0);

struct AlignQuery {
  cv::Mat photo;           // BGR 8-bit
  Box box;                 // VOC box of the object (tight to its visible pixels)
  cv::Mat mask;            // optional CV_8U photo-size foreground mask (used when options.mask
                           // is "annotation"; required then)
  // Occlusion (optional; empty = none, today's behaviour): CV_8U photo-size, non-zero = pixels
  // that are not this object's (other annotated instances, known occluders). The query mask
  // never claims them (GrabCut takes them as sure background, a given mask is cleared there),
  // and the fine and per-part costs ignore them: FHOG cells within one cell of such a pixel,
  // and such pixels in the pixel-IoU and box-ring terms, count neither as object nor as
  // background, so a render that covers them is not penalised.
  cv::Mat exclude;
  // Truncation (default none, today's behaviour): box sides on the image border past which the
  // object continues (see BorderSides). Such a side is no silhouette edge: the box-ring term
  // does not count it, and window pixels beyond it (outside the photo) are ignored like
  // `exclude`, so the render may extend past the border there.
  BoxSides truncated;
  std::string image_id;
  int object_index = 0;
  std::string class_name;  // restricts the database to this class ("" = all shapes)
};

// The annealing cost of fine and per-part alignment (see the header comment). Align-local
// (not a manifest option; ClassCostOptions, augment/pipeline/align_setup.h, sets a manifest
// class's). normalize = false, both weights 0 is the cost of the previous
// version (raw FHOG distances), which let fine alignment lose IoU against coarse on
// viewbench-cars (benchmarks/align_bench.cc measures each setting).
struct AlignCostOptions {
  bool normalize = true;        // divide each FHOG term by the query's mean squared feature value
  double border_weight = 1.0;   // weight b of the box constraint (0 = off)
  double mask_iou_weight = 1.0; // weight u of the pixel mask term 1 - IoU (0 = the paper's cost)
  // Weight f of the box-fit term 1 - IoU(bounding box of the silhouette's counted pixels, the
  // query box): the user's box is tight to the visible object (0 = off; the manifest's
  // alignment.box_fit). Without it a thin object over a poor query mask (a chair whose GrabCut
  // mask fell back to its box) costs least annealed out of the window: on viewbench-multi
  // chairs fine alignment left 5 of 134 with IoU 0. Measured with align_bench (AMD EPYC AVX2),
  // f = 0 -> 1: viewbench-cars (226) part IoU train_side 0.856 -> 0.879, test_pos 0.914 ->
  // 0.920, azimuth within 30 unchanged (83.6%), median elevation 5.1 -> 5.5; viewbench-multi
  // chairs (134) IoU 0.553 -> 0.565, elevation 10.9 -> 8.5, within 30 61.9% -> 61.2%.
  double box_fit_weight = 0;
  // A render whose counted silhouette's bounding box meets the query box with an IoU below
  // this (or not at all, whatever the value) is no hypothesis: it costs
  // RenderCost::kUnseenCost. By its terms it would cost little more than the query's own
  // FHOG energies (1 each when normalising), less than a thin object's render in place but
  // imperfect: fine alignment left 2 of viewbench-multi's 134 chairs (guided mask, box fit 1)
  // annealed out of the window, IoU 0, cost exactly 4 = 1 + 1 + box fit 1 + mask IoU 1.
  // In [0, 1).
  double min_box_iou = 0;
  // Front/rear check (issue 22), a "flip" stage between fine and part: the fine result turned
  // by 180 degrees about the object's vertical axis (after flip_iterations fine iterations of
  // its own) replaces it when its fine cost is at most (1 + flip_tolerance) times fine's and its
  // appearance distance (cues.h: chroma and standardised luminance per cell, weights
  // flip_chroma, flip_luminance) to the photo is lower. Off: on viewbench-cars train_side (align_bench,
  // ALIGN_BENCH_FLIP_TOL=1000 so that appearance alone decides, first 12-13 cars) chroma alone
  // turned 4 fine results (1 right, 3 wrong), luminance alone 8 (1 right, 7 wrong), both 9 of
  // 13 (1 right, 8 wrong); with tolerance 0.1 both turned 2 of 24 (1 right, 1 wrong).
  bool flip_check = false;
  double flip_tolerance = 0.1;
  int flip_iterations = 0;
  double flip_chroma = 1.0;
  double flip_luminance = 1.0;
  // flip_red_margin > 0 replaces the appearance distance by the red-rear cue (cues.h:
  // EndRedness over the last flip_end_fraction of the object's length at each end, rendered at
  // twice the cost's resolution): the turned hypothesis wins when its rear - front contrast
  // exceeds the fine result's by more than the margin (and its cost passes the tolerance). For
  // classes whose rear is red (cars' rear lights). flip_red_lights: EndRedness::LightContrast(
  // flip_red_min_pixels) (the share of each end's pixels redder than the paint) instead of
  // Contrast() (the means: they need both ends in view and follow a red paint). Measured on
  // viewbench-cars (226 objects, align_bench, AMD EPYC AVX2; ALIGN_BENCH_FLIP=1 _FLIP_RED=0.005
  // _FLIP_LIGHTS=1 _FLIP_TOL=0.25): 4 front/rear errors mended, 1 made, azimuth within 30
  // degrees after part 189 -> 192 (train_side 77% -> 81%, test_pos 84.5% -> 86%), mean IoU
  // unchanged (0.857, 0.914). The means at margin 0.02, tolerance 0.15 turned 5 cars of the
  // first 63 (1 right, 4 wrong: red cars seen from above). Off by default: it changes every
  // car's alignment, and so the experiment's tables.
  double flip_red_margin = 0;
  double flip_end_fraction = 0.2;
  bool flip_red_lights = false;
  int flip_red_min_pixels = 20;
  // When the red-light cue is silent, for both hypotheses no end it counts has a lit red pixel
  // (EndRedness::AnyLit: a car seen from the front, whose rear is hidden; lights too dark to
  // tell; ends of fewer than flip_red_min_pixels pixels, as on a small or occluded object; a
  // red car, on which no pixel is redder than the paint by kLit), the turned hypothesis wins
  // when its fine cost is lower, so the cue's silence no longer keeps a costlier pose. Needs
  // flip_red_margin > 0 and flip_red_lights. On in WithRearLightsCheck: on
  // viewbench-cars (226, align_bench, guided mask, three starts, seeds 1-3, AMD EPYC AVX-512)
  // the part stage's cars within 30 degrees of azimuth went up by 1, 3, 1 (1, 3, 2 mended,
  // mostly front views the fine stage had seen from the rear; 0, 0, 1 swapped); on
  // viewbench-multi's 120 unoccluded cars
  // (viewbench-multi.json) by 1, 0, 2 (2, 1, 2 mended, 1, 1, 0 swapped). Off otherwise.
  bool flip_silent_by_cost = false;
  // (The fine stage's search space, its prior and the per-part limits are AlignmentOptions'
  // fine_space, fine_prior and part_limits.)
  bool Check(std::string* why) const;
  // These options with the red-rear-light front/rear check on, at the operating point measured
  // above (margin 0.005, tolerance 0.25, lights, the cost when the cue is silent): a manifest
  // class with rear_lights.
  AlignCostOptions WithRearLightsCheck() const;
};

// The flip stage's choice (AlignCostOptions' front/rear check): whether the turned hypothesis,
// of fine cost alt_score and cue alt_cue (lower is better), replaces the fine result (score,
// cue). It does when its cost is at most (1 + flip_tolerance) times the result's and its cue
// is lower by more than `margin`; or, with flip_silent_by_cost, when the cue is `silent` (says
// nothing either way), exactly when its cost is lower.
bool FlipTakesTurned(const AlignCostOptions& co, double score, double alt_score, double cue, double alt_cue,
                     double margin, bool silent);


// Foreground mask (CV_8U 0/1, photo size) from a box: kBox fills it; kGrabCut runs
// cv::grabCut (5 iterations, initialised with the box) on the box grown by frame.context of its
// sides, downscaled so its longest side is at most frame.resolution px (MaskFrame,
// align_options.h), and falls back to the box when GrabCut keeps less than 15% of it.
// `exclude` (optional, CV_8U photo size, non-zero = not this object's): GrabCut
// starts with those pixels as sure background, the result (and the box fallback) is 0 there,
// and the 15% is of the box's pixels outside `exclude`. Without it the result is unchanged.
// kGuided gives kGrabCut's mask (AlignObject then re-segments with GuidedQueryMask). (kAnnotation
// has no mask to make from a box: a LogicError.)
cv::Mat QueryMask(const cv::Mat& photo, const Box& box, QueryMaskMethod method,
                  const cv::Mat& exclude = cv::Mat(), const MaskFrame& frame = {});

// The query mask re-segmented with a coarse alignment's help (mask "guided"): GrabCut on
// QueryMask's frame (the grown, downscaled box), initialised with the silhouette (CV_8U photo
// size, non-zero = the aligned model; grown by 3% of the box) as probable foreground and the
// rest of the box as probable background (a thin object such as a chair fills a third of its
// box, which GrabCut from the box alone takes mostly as foreground or drops), outside the box
// and `exclude` as sure background. Falls back to QueryMask(kGrabCut) when GrabCut keeps less
// than 5% of the box. CV_8U 0/1, photo size, never outside the box nor on `exclude`.
// (The figures below are with MaskFrame context 0.1, resolution 240.)
// Measured on viewbench-multi chairs (134 objects, align_bench, with box_fit 1): query mask IoU
// 0.633 (grabcut) -> 0.657; part IoU 0.565 -> 0.580, azimuth within 30 61.2% -> 65.7% (train
// 48.5% -> 59.1%); median elevation 8.5 -> 7.3. With the true instance masks (mask
// "annotation", a ceiling): IoU 0.678, within 30 78.4%.
cv::Mat GuidedQueryMask(const cv::Mat& photo, const Box& box, const cv::Mat& silhouette,
                        const cv::Mat& exclude = cv::Mat(), const MaskFrame& frame = {});

// The fine/part annealing cost (see the header comment and AlignCostOptions) of `mesh` placed
// by camera (photo size), scale and parts (empty = identity), against the query: its box,
// exclude and truncated sides, and its mask (options.mask: "annotation" reads query.mask,
// else QueryMask). The grid is the one AlignObject uses for this box. For tests and
// diagnostics: AlignObject's fine and part stages minimise exactly this value.
double AlignmentCost(const Mesh& mesh, const Camera& camera, const Eigen::Vector3d& scale,
                     const std::vector<Eigen::Matrix4d>& parts, const AlignQuery& query,
                     const ShapeViewDatabase& db, const AlignmentOptions& options,
                     const std::string& envmap = "", const AlignCostOptions& cost = {});

// Meshes of the database shapes with their part segmentation (K = shape.parts), loaded once.
// Thread-safe.
class ShapeLibrary {
 public:
  explicit ShapeLibrary(const ShapeViewDatabase* db) : db_(db) {}
  std::shared_ptr<const Mesh> Get(int shape);

 private:
  const ShapeViewDatabase* db_;
  std::mutex mutex_;
  std::map<int, std::shared_ptr<const Mesh>> meshes_;
};

// The fine stage's starts (AlignmentOptions::fine_hypotheses): `scored` holds coarse scores
// and sample indices (non-empty); returns up to `count` (>= 1) samples, best first (ties: lower
// index), each the best remaining one that is not the same shape within azimuth_deg degrees
// of azimuth (AzimuthErrorDeg) of a start already taken. The first is always the top sample.
std::vector<int> FineStarts(const ShapeViewDatabase& db, std::vector<std::pair<double, int>> scored, int count,
                            double azimuth_deg);

// Runs the stages on one object. Requires a non-empty database with shapes of the class.
// Deterministic: annealing uses Rng(DeriveSeed(seed, image_id, object_index)); the fine
// stage's further starts (options.fine_hypotheses > 1: FineStarts of the coarse scores) anneal
// with the seed DeriveSeed(seed, "fine hypothesis", h) in its place, and the lowest fine
// cost wins (ties: the earlier start), its stream going on to flip and part. Throws
// InputError when the box is outside the photo or smaller than options.min_box_px.
Alignment AlignObject(const ShapeViewDatabase& db, ShapeLibrary& shapes, const AlignQuery& query,
                      const AlignmentOptions& options, uint64_t seed, const AlignStages& stages = {},
                      const std::string& envmap = "", const AlignCostOptions& cost = {});

// Renders the shape with a stage's (or the final) result at photo size.
struct AlignedRender {
  cv::Mat mask;     // CV_8U 0/1
  cv::Mat overlay;  // BGR: normal-shaded mesh blended over the photo
};
AlignedRender RenderAlignment(const Mesh& mesh, const Camera& camera, const Eigen::Vector3d& scale,
                              const std::vector<Eigen::Matrix4d>& parts, const cv::Mat& photo);

// Mask IoU (non-zero = foreground) of two same-size CV_8U masks; 0 when both are empty.
double MaskIoU(const cv::Mat& a, const cv::Mat& b);

}  // namespace viewaug
