// A front/rear cue learned from the dataset's own photographs (issue 22): a second pass over a
// set of aligned objects. The render-based cues (silhouette, luminance HOG, colour, the red rear
// lights) often cannot tell a car seen from the front from one seen from the rear; the set's
// other photographs, labelled with their own alignments (mostly right), show what the class
// looks like from each side. For an object aligned at azimuth a and elevation e, the hypotheses
// are a and a + 180 (the flip stage's turn, align.h). Each is modelled by the kernel-weighted
// mean of the other objects' crops about (a, e), resp. (a + 180, e): FHOG of the grey crop of
// the box plus one ring of cells, resampled to the object's own grid of about `cells` cells,
// and every crop's mirror image at azimuth -a_j (a left-right symmetric class). The cue is the
// two-class LDA of the two means with the background covariance of natural images (Sigma,
// detectors/lda/whitening.h, Hariharan et al. 2012):
//   w = Sigma^-1 (mu_a - mu_b),   margin = w^T (x - (mu_a + mu_b) / 2) / sqrt(w^T (mu_a - mu_b)),
// x the object's own crop: positive = it looks more like the set's photos of its own side than
// like those of the turned one (in standard deviations of the background's projection).
// Leave-one-out: an object's own crop (and its mirror) never enters its means.
//
// VoteFrontRear runs rounds: each computes every margin with the current labels, then turns
// (relabels a -> a + 180) every turnable object whose margin is below -threshold, all at once;
// it stops after `rounds` rounds or when nothing turns. An object turned once may turn back (two
// groups of objects could so keep turning each other until `rounds` ends).
// Measured on viewbench-cars (align_bench, ALIGN_BENCH_VOTE=1; README "Alignment accuracy").
#pragma once

#include <optional>
#include <string>
#include <utility>
#include <vector>

#include <nlohmann/json.hpp>
#include <opencv2/core.hpp>

#include "augment/align/align.h"
#include "augment/align/align_options.h"
#include "datasets_manifest/dataset.h"
#include "detectors/lda/whitening.h"

namespace viewaug {

struct VoteObject {
  const cv::Mat* photo = nullptr;     // 8-bit grey, BGR or BGRA, non-empty
  Box box;                            // VOC box, finite, meeting the photo
  double azimuth = 0, elevation = 0;  // its alignment (viewbench convention, degrees)
  int group = 0;                      // objects vote only within their group (e.g. the class)
  bool turnable = true;               // may turn (e.g. the turned pose's fit is good enough)
};

// Whether the flip stage's turned pose passed the stage's cost tolerance: its fine cost
// `alt_score` at most (1 + flip_tolerance) times the chosen one's `score`
// (AlignCostOptions::flip_tolerance). The stage's own test when its cue spoke; when the cue was
// silent (AlignCostOptions::flip_silent_by_cost) the stage chose the lower cost, and the vote
// may still turn the object to the other pose within the tolerance, as its evidence outweighs
// a cost difference that small.
bool FlipTurnable(double score, double alt_score, double flip_tolerance);

// The part of `photo` the vote reads for `box`, grey: the box grown by twice its width and
// height a side, within the photo (the vote's crop, box plus two cells a side, never reaches
// further). *crop_box = `box` in the crop. Margins with {crop, *crop_box} equal those with
// {photo, box} bit for bit, at a fraction of the memory: for votes over many photos, whose
// crops must all be held at once. Requires a photo FrontRearMargins accepts and a finite box
// meeting it (else InputError).
cv::Mat VoteCrop(const cv::Mat& photo, const Box& box, Box* crop_box);

// The vote's view of alignment `a` of an object in `photo` (kept alive by the caller): its box
// and final view, in `group`, turnable when the flip stage's turned pose cost at most (1 +
// flip_tolerance) times its choice (FlipTurnable).
// nullopt when the flip stage did not run (the vote has no turn to invert).
std::optional<VoteObject> VoteObjectOf(const Alignment& a, const cv::Mat* photo, double flip_tolerance, int group);

// One margin per object (see the header comment); 0 when either side's kernel weight is below
// min_weight. `whitener` holds the image statistics and lambda (its cached factors are not
// used: each grid's Sigma is built, factorised and dropped, so the peak memory is about one
// Sigma per thread, (31 x cells of the map)^2 doubles, 200 MB at 160 cells, plus every crop
// whitened once per grid of its group). Deterministic; parallel over grids and objects.
// Throws InputError for bad options or inputs (naming the object), or statistics that are not
// FHOG's 31 channels or allow no 3 x 3 template.
std::vector<double> FrontRearMargins(const std::vector<VoteObject>& objects, const LdaWhitener& whitener,
                                     const FrontRearVoteOptions& options);

struct FrontRearVote {
  std::vector<bool> turn;       // per object: its final label is its alignment turned by 180
  std::vector<double> margin;   // per object: its margin in the last round (before that round's turns)
  int rounds = 0;               // rounds run
};

// The rounds described above; `objects` keep their azimuths (the labels are internal).
// Builds its own LdaWhitener from `image_stats` with options.regularization.
FrontRearVote VoteFrontRear(const std::vector<VoteObject>& objects, const WhiteningStats& image_stats,
                            const FrontRearVoteOptions& options);

// One class's entry of a vote report (front_rear_vote.json of `viewaug augment` and `viewaug
// align`): {"objects", "rounds", "turned" (count), "voters": [{"image", "object", "azimuth",
// "elevation", "turnable", "margin" (the last round's, taken before that round's turns: of the
// final label unless the vote stopped at `rounds` with turns left), "turned"}]}.
// ids[i] = (image id, object index) of objects[i]; `vote` is VoteFrontRear's result for them.
nlohmann::json FrontRearVoteReport(const std::vector<VoteObject>& objects, const FrontRearVote& vote,
                                   const std::vector<std::pair<std::string, int>>& ids);

}  // namespace viewaug
