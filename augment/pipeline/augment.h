// The augmentation pipeline (`viewaug augment MANIFEST`): for every annotated object of every
// class of the manifest in its augment sets that may be a source (sources.*: not difficult, not
// truncated, visible share >= min_visible), align it to a CAD shape of its class, sample target
// views on the viewing sphere, synthesize each view (augment/synth), composite it into a
// training image, and write a PASCAL VOC dataset (plus COCO / YOLO) whose first object is the
// synthesized one (its tight box) followed by the photo's other instances, re-boxed where the
// new object covers them (augment/pipeline/instances.h).
// Stages per object: plan (the work list) -> prepare (photo, instance masks, alignment, scene)
// -> per view: synthesize -> composite -> write; then finalize (sets, COCO/YOLO, summary).
//
// Output folder (Manifest::OutputDir()):
//   JPEGImages/, Annotations/       originals (copied) and synthetic images, VOC layout
//   SegmentationObject/<id>.png     instance index masks: synthetic images (1 = the synthesized
//                                   object, 2.. = the kept instances, 255 = box-only instances)
//                                   and the originals' own masks (copied)
//   provenance/<id>.json            per synthetic image: source image, object, shape, view, method,
//                                   seed, and what became of each other instance ("instances")
//   align/<src>_<k>.json            the alignment of object k of image src (reused on rerun); with
//                                   the front/rear vote, of every voting object, in every shard
//   align/<src>_<k>.turned.json     the alignment used instead when the front/rear vote turned it
//   front_rear_vote.json            classes with front_rear_vote: every voter's margin and turn
//   skipped/<src>_<k>.json          objects that could not be augmented, with the reason
//   excluded/<src>_<k>.json         objects that may not be sources (sources.*), with the reason
//   ImageSets/Main/                 synth.txt, <set>.txt and <set>+synth.txt per augment set, + <class>_*.txt
//   coco.json, yolo/                when asked for in output.formats
//   summary.json                    counts and skipped items (deterministic); timing.json: seconds per stage
//   contact_sheet.png               a sample of the synthetic images with their boxes
// The front/rear vote (classes[].front_rear_vote, alignment.source "align"): before any views,
// every object of such a class in the augment sets that may be a source is aligned (all of
// them, whatever the shard or --max-objects, so that the vote does not depend on either), the
// vote runs per class, and each turned object is re-aligned with its flip stage inverted (by
// the shard that makes its views).
// Determinism: view v of object k of image `id` draws from DeriveSeed(seed, id, k, v), so the
// output is byte-identical for any thread count and any sharding (--shard K/N + merge).
// Resumable: a synthetic image is done when its provenance file exists (written last, each file
// atomically); a rerun skips done items.
#pragma once

#include <filesystem>
#include <functional>
#include <string>
#include <vector>

#include <nlohmann/json.hpp>
#include <opencv2/core.hpp>

#include "augment/mesh/import.h"
#include "augment/pipeline/composite.h"
#include "augment/render/scene.h"
#include "core/camera.h"
#include "datasets_manifest/dataset.h"
#include "datasets_manifest/manifest.h"

namespace viewaug {

// An object's alignment to a CAD shape: what synthesis needs.
struct ObjectAlignment {
  std::string shape;           // model spec (path or sh3d:CATALOG/FOLDER)
  Camera camera;               // the photo's camera (photo size)
  SceneTransforms transforms;  // model matrix, non-uniform scale, per-part matrices
  int parts_k = 0;             // K of the part segmentation the part matrices refer to (0 = none)
  Eigen::Vector3d target = Eigen::Vector3d::Zero();  // world point views are taken about
  ViewParams view;             // `camera` in the viewbench convention about `target`
  nlohmann::json details;      // aligner-specific scores and timings (stored in align/*.json)
};

nlohmann::json AlignmentToJson(const ObjectAlignment& a);
// Throws InputError naming `source` when the JSON is not an alignment.
ObjectAlignment AlignmentFromJson(const nlohmann::json& j, const std::string& source);
// An alignment as stored (align/*.json, pilot/align/*.json): AlignmentToJson with the version of
// the alignment code that made it ("aligner_version", kAlignerVersion, augment/align/align.h).
nlohmann::json StoredAlignmentJson(const ObjectAlignment& a);
// Whether a stored alignment was made by this version of the alignment code (a file without the
// field, made before the version was recorded, counts as version 0). Stored alignments of
// another version are made again.
bool MadeByThisAligner(const nlohmann::json& alignment);

// What an aligner is asked: object `object_index` of `record` in `photo`, of class `cls`.
// `exclude` (photo-sized CV_8U, 255 = pixels of the photo's other annotated instances; empty =
// none) are pixels the object's silhouette must not claim.
struct AlignRequest {
  const cv::Mat& photo;
  const ImageRecord& record;
  int object_index;
  const ClassSpec& cls;
  cv::Mat exclude;  // CV_8U 255 on the other instances (their boxes without segmentation)
  cv::Mat mask;     // CV_8U 255 on this instance, from SegmentationObject; empty without it
  // The front/rear vote turned this object (front_rear_vote.h): its flip stage takes the other
  // hypothesis (AlignStages::invert_flip). Only the paper's aligner has a flip stage to invert.
  bool invert_flip = false;
};

// Aligns the requested object. Throws InputError when it cannot (the pipeline then skips the
// object and reports why).
using Aligner = std::function<ObjectAlignment(const AlignRequest& request)>;

// The "annotation" aligner: the object's own <viewpoint>, its <shape> model when it names one
// that loads (stretch as the non-uniform scale), else the class's first model.
Aligner AnnotationAligner(MeshCache* cache);

// The paper's alignment (augment/align: coarse by whitened-LDA shape-view detectors, fine and
// per-part simulated annealing) against the manifest's shape-view database, which must exist
// (`viewaug build-db MANIFEST`); throws InputError naming the file otherwise. The returned
// aligner keeps the database alive.
Aligner PaperAligner(const Manifest& manifest);

struct AugmentRunOptions {
  int shard = 0, num_shards = 1;  // this run does the objects with index % num_shards == shard
  bool strict = false;            // a skipped object fails the run
  bool quiet = false;             // no progress output
  int max_objects = -1;           // stop after this many objects (tests, previews); -1 = all
  bool finalize = true;           // write sets, COCO/YOLO, summary after the items
  // Only align this shard's sources (align/<key>.json) and stop: no vote, no views, no finalize.
  // The first phase of a sharded run with the front/rear vote (docs/cluster.md).
  bool align_only = false;
  // Output folders of other runs (e.g. the --align-only shards) whose align/ files are taken,
  // when made from the same inputs (the cache key), instead of aligning again; each is copied
  // into this run's align/, so the output is the same bytes. Each must be a folder.
  std::vector<std::filesystem::path> align_from;
  bool Check(std::string* why) const;
};

// Writes every "generated" dataset of the manifest to its root (GenerateBenchmark; the files
// already there and up to date are kept), with progress unless quiet.
void EnsureGeneratedDatasets(const Manifest& m, bool quiet);

struct AugmentSummary {
  int objects = 0;            // objects considered (this shard)
  int aligned = 0;
  int skipped = 0;
  int excluded = 0;           // objects that may not be sources (sources.*): excluded/<key>.json
  int views_written = 0;      // synthesized this run
  int views_reused = 0;       // already on disk
  int voted = 0, turned = 0;  // front/rear vote: objects that voted, and those turned (all shards')
  int alignments_made = 0;    // aligner calls of this run (an alignment taken from a file is none)
  std::vector<std::string> problems;  // one line per skipped object
};

// Runs the pipeline for `manifest` with `aligner` (the manifest's alignment.source when null).
// composite.mode "paste-negative" pastes each view (alpha = its coverage mask feathered by
// composite.soft_edge_px) over a crop of an image of sets.negatives picked by the view's seed
// (provenance "background" names it); throws InputError when sets.negatives is empty.
AugmentSummary RunAugmentation(const Manifest& manifest, const AugmentRunOptions& options,
                               Aligner aligner = nullptr);

// Writes the dataset-level files (sets, originals, COCO/YOLO, summary, contact sheet) of an
// output folder from the items on disk. A pure function of those items and the manifest.
void FinalizeAugmentation(const Manifest& manifest, const std::filesystem::path& out_dir);

// Joins shard outputs into `out_dir` (copies the items, then FinalizeAugmentation). Every shard
// must come from the same manifest, and together they must be shards 0 .. N-1 of one N, each
// once (kShardFile; a folder without it counts as shard 0 of 1, a whole run); `out_dir` may not
// be one of them. Throws InputError naming the folder otherwise.
void MergeShards(const std::vector<std::filesystem::path>& shard_dirs, const std::filesystem::path& out_dir);

// The file a sharded run (num_shards > 1) leaves in its output folder: {"shard": K,
// "num_shards": N}, which MergeShards checks (an unsharded run removes it).
inline constexpr const char* kShardFile = "shard.json";

// The file an --align-only run leaves in its output folder (MergeShards refuses such a folder;
// a full run removes it).
inline constexpr const char* kAlignOnlyMarker = "ALIGN_ONLY";

// The synthetic image id of view v of object k of image `id`: "<id>_o<k>_v<vv>".
std::string SyntheticId(const std::string& id, int object_index, int view_index);

}  // namespace viewaug
