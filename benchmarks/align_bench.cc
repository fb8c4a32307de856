// 2D-to-3D alignment on the viewbench sets (paper Sec. 6.3 protocol on our stand-in benchmarks):
// CAD database = each class's models (viewbench-cars' 7 cars; viewbench-multi's 8 chairs);
// alignment sees the photo, the box and the class only. Over the objects of ALIGN_BENCH_SETS
// (default train_side,test_pos on viewbench-cars, train,test_pos elsewhere; test_pos limited to
// its first ALIGN_BENCH_TEST_POS images) of the classes ALIGN_BENCH_CLASSES (default car) that
// are neither occluded, truncated nor difficult (ALIGN_BENCH_ALL_OBJECTS=1: every object, the
// default on viewbench-cars), for
// each method
//   nn (nearest luminance FHOG sample), lda (luminance LDA only), coarse (luminance + mask LDA),
//   fine (simulated annealing), part (per-part annealing)
// it prints mean mask IoU vs SegmentationObject, median azimuth error and the share within 30
// degrees, median elevation error and seconds per object, and the paper's two other metrics
// against each annotation's ground-truth alignment (<shape> stretched, <viewpoint> camera; see
// augment/align/metrics.h): normal-aware IoU and the novel-view similarity. One table over all
// objects, one per set and class, and (several sets) one per class over the sets. Emitted as
// counters align_[GROUP_]iou_<stage>, align_[GROUP_]niou_<stage>, align_[GROUP_]novel_view_<stage>,
// align_[GROUP_]az_median_deg_<stage>, align_[GROUP_]az_within30_<stage>,
// align_[GROUP_]el_median_deg_<stage>, align_[GROUP_]<stage>_s, align_[GROUP_]total_s (coarse +
// fine + part), plus align_[GROUP_]iou_query_<stage>: IoU against the query mask the method sees;
// GROUP = SET_CLASS or CLASS (no prefix: all objects).
//
// Environment:
// - ALIGN_BENCH_ROOT (the benchmark folder, default SHARED/benchmarks/viewbench-cars),
//   ALIGN_BENCH_SETS, ALIGN_BENCH_CLASSES (comma-separated), ALIGN_BENCH_IMAGES (first images per
//   set other than test_pos, default all), ALIGN_BENCH_TEST_POS (default 30);
// - the database: ALIGN_BENCH_SAMPLES (shape-view samples per shape, default 128),
//   ALIGN_BENCH_CELLS (HOG cells per template, default 150), ALIGN_BENCH_PARTS (parts per shape,
//   default 8), ALIGN_BENCH_CACHE (folder for the LDA statistics and the database, default
//   /tmp/viewaug-align-bench; delete it to rebuild);
// - AlignmentOptions: ALIGN_BENCH_MASK (grabcut | box | guided | annotation: the true instance
//   mask, a ceiling), ALIGN_BENCH_MASK_CONTEXT and _MASK_RESOLUTION (MaskFrame: GrabCut's frame),
//   ALIGN_BENCH_RENDER_SIZE (the annealing renders' longest side);
// - the annealing cost (AlignCostOptions; unset = its defaults): ALIGN_BENCH_NORMALIZE (0 | 1),
//   the weights ALIGN_BENCH_MASK_IOU, _BORDER, _BOX_FIT and _PRIOR, ALIGN_BENCH_MIN_BOX_IOU,
//   FineSpace's rotation and log-stretch bounds ALIGN_BENCH_FINE_ROT and _FINE_STRETCH, the front/rear check
//   ALIGN_BENCH_REAR_LIGHTS=1 (as a class with "rear_lights": true has it) or by its parts
//   ALIGN_BENCH_FLIP (0 | 1), _FLIP_TOL, _FLIP_ITER, _FLIP_CHROMA, _FLIP_LUM, _FLIP_RED,
//   _FLIP_END, _FLIP_LIGHTS, _FLIP_MIN_PIXELS, _FLIP_SILENT (AlignCostOptions::flip_*), the per-part limits
//   ALIGN_BENCH_PART_ROT, _PART_SHIFT, _PART_SCALE (PartLimits) and passes ALIGN_BENCH_PART_PASSES,
//   _PART_ITER (AlignmentOptions::part_*), the fine stage's starts ALIGN_BENCH_HYPOTHESES and
//   _HYPOTHESIS_AZ, _HYPOTHESIS_ITER (AlignmentOptions::fine_hypotheses, fine_hypothesis_*);
// - ALIGN_BENCH_VOTE=1: after every object is aligned, the front/rear vote of each class's
//   objects (front_rear_vote.h; needs the flip check), and a "vote" stage per object: its last
//   stage, or for a turned one that of its re-alignment with the flip stage inverted; a
//   manifest class with "front_rear_vote" votes with its own options without the variable;
//   FrontRearVoteOptions: ALIGN_BENCH_VOTE_CELLS, _VOTE_THR, _VOTE_ROUNDS, _VOTE_SIGMA_AZ, _VOTE_SIGMA_EL;
// - ALIGN_BENCH_MANIFEST (a manifest file): each class's per-object alignment and cost options
//   are the manifest's, as `viewaug align` sets them (Manifest::AlignmentFor, ClassCostOptions:
//   classes[].alignment over the "alignment" section, box_fit, rear_lights), and the database
//   holds the manifest's models and parts per class; the classes default to the manifest's.
//   The alignment and cost variables above do not apply then (but ALIGN_BENCH_FLIP_SILENT); the database's samples and cells
//   stay ALIGN_BENCH_SAMPLES and _CELLS (the manifest's samples_per_shape: set them alike);
// - ALIGN_BENCH_ORACLE=1: also each object's best database shape at the true viewpoint (a ceiling
//   of what the shapes can give, see below);
// - ALIGN_BENCH_SEED (default 1): the annealing's seed, to tell a difference from chance;
// - ALIGN_BENCH_OUT (folder: per object a PNG with the photo, the query mask and each stage's
//   overlay, and objects.csv with every object's figures per stage: the errors, the found and
//   the true azimuth, elevation, distance (object lengths) and focal length (mm), so that a bias
//   can be told from noise).
// Objects are aligned one after another (each stage's renders use both cores), so the seconds are
// per object on this machine; align_<stage>_cpu_s is the process CPU time of the stage (all
// threads), which a loaded machine inflates less than the wall time.
#include <algorithm>
#include <chrono>
#include <cstdio>
#include <cstdlib>
#include <filesystem>
#include <functional>
#include <map>
#include <optional>

#include <benchmark/benchmark.h>

#include <fstream>

#include <opencv2/imgproc.hpp>

#include "augment/align/align.h"
#include "augment/align/front_rear_vote.h"
#include "augment/align/metrics.h"
#include "augment/mesh/import.h"
#include "augment/align/shapeview_db.h"
#include "core/error.h"
#include "core/io.h"
#include "core/rng.h"
#include "core/stopwatch.h"
#include "augment/pipeline/align_setup.h"
#include "datasets_manifest/manifest.h"
#include "datasets_manifest/voc.h"
#include "detectors/lda/whitening.h"

namespace viewaug {
namespace {

int EnvInt(const char* name, int def) {
  const char* v = std::getenv(name);
  return v ? std::atoi(v) : def;
}
double EnvDouble(const char* name, double def) {
  const char* v = std::getenv(name);
  return v && *v ? std::atof(v) : def;
}
std::string EnvStr(const char* name, const std::string& def) {
  const char* v = std::getenv(name);
  return v ? v : def;
}
double Mean(const std::vector<double>& v) {
  double t = 0;
  for (double x : v) t += x;
  return v.empty() ? 0 : t / v.size();
}
double Median(std::vector<double> v) {
  if (v.empty()) return 0;
  std::sort(v.begin(), v.end());
  const size_t n = v.size();
  return n % 2 ? v[n / 2] : 0.5 * (v[n / 2 - 1] + v[n / 2]);
}

// The CAD database of each class (viewbench-cars' 7 cars; viewbench-multi's README adds 8 chairs).
std::vector<std::string> CadModels(const std::string& cls) {
  if (cls == "car")
    return {"sh3d:Scopia/peugeot-308", "sh3d:Scopia/seat_leon", "sh3d:Scopia/suv", "sh3d:Scopia/smart-car",
            "sh3d:Scopia/chevrolet", "sh3d:KatorLegaz/VW-new-beetle", "sh3d:KatorLegaz/concept-sedan-01v1"};
  if (cls == "chair")
    return {"sh3d:Scopia/chair", "sh3d:Scopia/chair3", "sh3d:Scopia/chair4", "sh3d:Scopia/office_chair",
            "sh3d:BlendSwap-CC-0/chair", "sh3d:BlendSwap-CC-0/chair2", "sh3d:BlendSwap-CC-BY/kitchenChair",
            "sh3d:KatorLegaz/dining-chair"};
  throw InputError(Str("align_bench: no CAD list for class '", cls, "'"));
}

std::vector<std::string> Split(const std::string& s) {
  std::vector<std::string> out;
  std::string cur;
  for (char c : s + ",") {
    if (c == ',') {
      if (!cur.empty()) out.push_back(cur);
      cur.clear();
    } else {
      cur += c;
    }
  }
  return out;
}

// One object's figures for one stage.
struct Row {
  std::string set, cls, stage;
  double iou, qiou, niou, nv, az, el, secs, cpu;
  double el_signed = 0;  // found minus true elevation (degrees): a bias shows as a mean away from 0
};

// Prints one table (every stage) over the rows that pass `keep` and sets its counters with
// `prefix` (e.g. "align_" or "align_train_side_car_").
void Report(benchmark::State& state, const std::vector<Row>& rows, const std::vector<std::string>& names,
            const std::string& title, const std::string& prefix, const std::function<bool(const Row&)>& keep) {
  std::map<std::string, std::vector<const Row*>> by;
  for (const Row& r : rows)
    if (keep(r)) by[r.stage].push_back(&r);
  if (by.empty()) return;
  std::printf("\n%s: %zu objects\n", title.c_str(), by.begin()->second.size());
  std::printf("%-7s %9s %9s %9s %9s %10s %7s %10s %8s %10s %10s\n", "stage", "mean IoU", "IoU(qry)", "n-IoU",
              "novel-v", "median az", "az<=30", "median el", "el bias", "s/object", "cpu s/obj");
  double total_s = 0;
  for (const auto& n : names) {
    if (!by.count(n)) continue;
    std::vector<double> iou, qiou, niou, nv, az, el, el_signed, secs, cpu;
    for (const Row* r : by[n]) {
      iou.push_back(r->iou), qiou.push_back(r->qiou), niou.push_back(r->niou), nv.push_back(r->nv);
      az.push_back(r->az), el.push_back(r->el), secs.push_back(r->secs), cpu.push_back(r->cpu);
      el_signed.push_back(r->el_signed);
    }
    double within = 0;
    for (double v : az) within += v <= 30;
    within /= az.size();
    std::printf("%-7s %9.3f %9.3f %9.3f %9.3f %10.1f %6.0f%% %10.1f %+8.1f %10.3f %10.3f\n", n.c_str(),
                Mean(iou), Mean(qiou), Mean(niou), Mean(nv), Median(az), 100 * within, Median(el), Mean(el_signed),
                Mean(secs), Mean(cpu));
    if (n == "coarse" || n == "fine" || n == "flip" || n == "part" || n == "vote") total_s += Mean(secs);
    state.counters[prefix + n + "_cpu_s"] = Mean(cpu);
    state.counters[prefix + "iou_" + n] = Mean(iou);
    state.counters[prefix + "iou_query_" + n] = Mean(qiou);
    state.counters[prefix + "niou_" + n] = Mean(niou);
    state.counters[prefix + "novel_view_" + n] = Mean(nv);
    state.counters[prefix + "az_median_deg_" + n] = Median(az);
    state.counters[prefix + "az_within30_" + n] = within;
    state.counters[prefix + "el_median_deg_" + n] = Median(el);
    state.counters[prefix + "el_mean_signed_deg_" + n] = Mean(el_signed);
    state.counters[prefix + n + "_s"] = Mean(secs);
  }
  std::printf("coarse + fine + part%s: %.3f s/object\n", by.count("vote") ? " + vote" : "", total_s);
  state.counters[prefix + "total_s"] = total_s;
  state.counters[prefix + "objects"] = static_cast<double>(by.begin()->second.size());
}

void BM_AlignViewbench(benchmark::State& state) {
  const std::filesystem::path root =
      EnvStr("ALIGN_BENCH_ROOT", (std::filesystem::path(VIEWAUG_SHARED_DIR) / "benchmarks/viewbench-cars").string());
  if (!std::filesystem::exists(root / "Annotations")) {
    state.SkipWithError("benchmark folder not found (ALIGN_BENCH_ROOT)");
    return;
  }
  const bool cars_layout = std::filesystem::exists(root / "ImageSets/Main/train_side.txt");
  const std::string manifest_path = EnvStr("ALIGN_BENCH_MANIFEST", "");
  std::optional<Manifest> manifest;
  if (!manifest_path.empty()) {
    try {
      ManifestLoadOptions mo;
      mo.check_files = false;  // only its classes and alignment options are read
      manifest = LoadManifest(manifest_path, mo);
    } catch (const std::exception& e) {
      state.SkipWithError((std::string("ALIGN_BENCH_MANIFEST: ") + e.what()).c_str());
      return;
    }
  }
  std::string manifest_classes;
  if (manifest)
    for (const ClassSpec& c : manifest->classes) manifest_classes += (manifest_classes.empty() ? "" : ",") + c.name;
  const std::vector<std::string> classes = Split(EnvStr("ALIGN_BENCH_CLASSES", manifest ? manifest_classes : "car"));
  // The manifest's class of that name (nullptr without a manifest).
  const auto class_spec = [&](const std::string& name) -> const ClassSpec* {
    if (!manifest) return nullptr;
    for (const ClassSpec& c : manifest->classes)
      if (c.name == name) return &c;
    return nullptr;
  };
  for (const auto& c : classes)
    if (manifest && !class_spec(c)) {
      state.SkipWithError(("ALIGN_BENCH_CLASSES: class '" + c + "' is not in " + manifest_path).c_str());
      return;
    }
  const std::vector<std::string> sets =
      Split(EnvStr("ALIGN_BENCH_SETS", cars_layout ? "train_side,test_pos" : "train,test_pos"));
  const int samples = EnvInt("ALIGN_BENCH_SAMPLES", 128);
  // The annealing's seed (AlignObject): other seeds show how much of a difference is chance.
  const uint64_t seed = static_cast<uint64_t>(EnvInt("ALIGN_BENCH_SEED", 1));
  const int parts = EnvInt("ALIGN_BENCH_PARTS", 8);  // parts per shape (classes[].parts)
  const int cells = EnvInt("ALIGN_BENCH_CELLS", 150);
  const int test_pos = EnvInt("ALIGN_BENCH_TEST_POS", 30);
  const int max_images = EnvInt("ALIGN_BENCH_IMAGES", 1 << 30);
  // viewbench-cars: every object (the 26 + 200); elsewhere the non-occluded, non-truncated ones.
  const bool all_objects = EnvInt("ALIGN_BENCH_ALL_OBJECTS", cars_layout ? 1 : 0) != 0;
  const std::filesystem::path cache = EnvStr("ALIGN_BENCH_CACHE", "/tmp/viewaug-align-bench");
  std::filesystem::create_directories(cache);
  AlignmentOptions align;
  align.samples_per_shape = samples;
  align.hog_cells = cells;
  if (!ParseEnum(EnvStr("ALIGN_BENCH_MASK", "grabcut"), &align.mask)) {
    state.SkipWithError(("ALIGN_BENCH_MASK: " + NotOneOf<QueryMaskMethod>(EnvStr("ALIGN_BENCH_MASK", ""))).c_str());
    return;
  }
  align.mask_frame.context = EnvDouble("ALIGN_BENCH_MASK_CONTEXT", align.mask_frame.context);
  align.mask_frame.resolution = EnvInt("ALIGN_BENCH_MASK_RESOLUTION", align.mask_frame.resolution);
  align.render_size = EnvInt("ALIGN_BENCH_RENDER_SIZE", align.render_size);
  // ALIGN_BENCH_REAR_LIGHTS=1: the front/rear check of a class with "rear_lights": true
  // (AlignCostOptions::WithRearLightsCheck); the flip variables below then override its values.
  AlignCostOptions cost =
      EnvInt("ALIGN_BENCH_REAR_LIGHTS", 0) != 0 ? AlignCostOptions().WithRearLightsCheck() : AlignCostOptions();
  cost.normalize = EnvInt("ALIGN_BENCH_NORMALIZE", cost.normalize) != 0;
  cost.mask_iou_weight = std::atof(EnvStr("ALIGN_BENCH_MASK_IOU", std::to_string(cost.mask_iou_weight)).c_str());
  cost.border_weight = std::atof(EnvStr("ALIGN_BENCH_BORDER", std::to_string(cost.border_weight)).c_str());
  cost.box_fit_weight = std::atof(EnvStr("ALIGN_BENCH_BOX_FIT", std::to_string(cost.box_fit_weight)).c_str());
  align.fine_space.rotation_bound = EnvDouble("ALIGN_BENCH_FINE_ROT", align.fine_space.rotation_bound);
  align.fine_space.log_stretch_bound = EnvDouble("ALIGN_BENCH_FINE_STRETCH", align.fine_space.log_stretch_bound);
  cost.min_box_iou = EnvDouble("ALIGN_BENCH_MIN_BOX_IOU", cost.min_box_iou);
  align.part_limits.rotation = EnvDouble("ALIGN_BENCH_PART_ROT", align.part_limits.rotation);
  align.part_limits.translation = EnvDouble("ALIGN_BENCH_PART_SHIFT", align.part_limits.translation);
  align.part_limits.log_scale = EnvDouble("ALIGN_BENCH_PART_SCALE", align.part_limits.log_scale);
  align.part_passes = EnvInt("ALIGN_BENCH_PART_PASSES", align.part_passes);
  align.part_iterations = EnvInt("ALIGN_BENCH_PART_ITER", align.part_iterations);
  align.fine_hypotheses = EnvInt("ALIGN_BENCH_HYPOTHESES", align.fine_hypotheses);
  align.fine_hypothesis_azimuth = EnvDouble("ALIGN_BENCH_HYPOTHESIS_AZ", align.fine_hypothesis_azimuth);
  align.fine_hypothesis_iterations = EnvInt("ALIGN_BENCH_HYPOTHESIS_ITER", align.fine_hypothesis_iterations);
  align.fine_prior = EnvDouble("ALIGN_BENCH_PRIOR", align.fine_prior);
  cost.flip_check = EnvInt("ALIGN_BENCH_FLIP", cost.flip_check) != 0;
  cost.flip_tolerance = std::atof(EnvStr("ALIGN_BENCH_FLIP_TOL", std::to_string(cost.flip_tolerance)).c_str());
  cost.flip_iterations = EnvInt("ALIGN_BENCH_FLIP_ITER", cost.flip_iterations);
  cost.flip_chroma = std::atof(EnvStr("ALIGN_BENCH_FLIP_CHROMA", std::to_string(cost.flip_chroma)).c_str());
  cost.flip_luminance = std::atof(EnvStr("ALIGN_BENCH_FLIP_LUM", std::to_string(cost.flip_luminance)).c_str());
  cost.flip_red_margin = std::atof(EnvStr("ALIGN_BENCH_FLIP_RED", std::to_string(cost.flip_red_margin)).c_str());
  cost.flip_end_fraction = std::atof(EnvStr("ALIGN_BENCH_FLIP_END", std::to_string(cost.flip_end_fraction)).c_str());
  cost.flip_red_lights = EnvInt("ALIGN_BENCH_FLIP_LIGHTS", cost.flip_red_lights) != 0;
  cost.flip_red_min_pixels = EnvInt("ALIGN_BENCH_FLIP_MIN_PIXELS", cost.flip_red_min_pixels);
  cost.flip_silent_by_cost = EnvInt("ALIGN_BENCH_FLIP_SILENT", cost.flip_silent_by_cost) != 0;
  const bool vote_env = EnvInt("ALIGN_BENCH_VOTE", 0) != 0;
  FrontRearVoteOptions vote_options;
  vote_options.cells = EnvInt("ALIGN_BENCH_VOTE_CELLS", vote_options.cells);
  vote_options.threshold = EnvDouble("ALIGN_BENCH_VOTE_THR", vote_options.threshold);
  vote_options.rounds = EnvInt("ALIGN_BENCH_VOTE_ROUNDS", vote_options.rounds);
  vote_options.sigma_azimuth = EnvDouble("ALIGN_BENCH_VOTE_SIGMA_AZ", vote_options.sigma_azimuth);
  vote_options.sigma_elevation = EnvDouble("ALIGN_BENCH_VOTE_SIGMA_EL", vote_options.sigma_elevation);
  if (std::string why; !align.Check(&why) || !cost.Check(&why) || !vote_options.Check(&why)) {
    state.SkipWithError(("ALIGN_BENCH_*: " + why).c_str());
    return;
  }
  // The options each class's objects are aligned with: the variables above, or the manifest's.
  std::map<std::string, std::pair<AlignmentOptions, AlignCostOptions>> class_options;
  for (const auto& c : classes) {
    const ClassSpec* spec = class_spec(c);
    if (!spec) {
      class_options[c] = {align, cost};
      continue;
    }
    AlignmentOptions a = manifest->AlignmentFor(c);
    a.samples_per_shape = align.samples_per_shape;  // the database's, which align_bench builds
    a.hog_cells = align.hog_cells;
    AlignCostOptions ca = ClassCostOptions(*spec, a);
    // ALIGN_BENCH_FLIP_SILENT applies over a manifest too when set (to compare it on a
    // manifest's classes).
    if (!EnvStr("ALIGN_BENCH_FLIP_SILENT", "").empty()) ca.flip_silent_by_cost = cost.flip_silent_by_cost;
    class_options[c] = {a, ca};
  }
  // The classes that vote and their options: a manifest class with "front_rear_vote" its own;
  // with ALIGN_BENCH_VOTE=1 every other class the variables' (a class without the flip check
  // then sits out).
  std::map<std::string, FrontRearVoteOptions> class_vote;
  for (const auto& c : classes) {
    if (manifest) {
      const auto it = manifest->class_vote.find(c);
      if (it != manifest->class_vote.end()) {
        class_vote[c] = it->second;
        continue;
      }
    }
    if (vote_env) class_vote[c] = vote_options;
  }
  const bool vote = !class_vote.empty();
  const std::string envmap = "/usr/share/blender/datafiles/studiolights/world/forest.exr";
  const std::string env = std::filesystem::exists(envmap) ? envmap : "";
  for (auto _ : state) {
    const auto t_build = std::chrono::steady_clock::now();
    const std::string stats_path = (cache / "lda_stats.bin").string();
    LdaStats stats;
    if (std::filesystem::exists(stats_path)) {
      stats = LoadLdaStats(stats_path);
    } else {
      LdaLearnOptions lo;
      stats.image = LearnImageStats(DefaultLdaPhotos(), lo);
      stats.mask = LearnMaskStats(lo);
      SaveLdaStats(stats_path, stats);
    }
    std::string cls_key;
    for (const auto& c : classes) cls_key += (cls_key.empty() ? "" : "+") + c;
    // Each class's models and parts: the manifest's, else CadModels and ALIGN_BENCH_PARTS.
    std::vector<ShapeViewShape> shapes;
    bool default_shapes = true;  // the database align_bench makes without a manifest
    for (const auto& c : classes) {
      const ClassSpec* spec = class_spec(c);
      const std::vector<std::string> models = spec ? spec->models : CadModels(c);
      const int p = spec ? spec->parts : parts;
      if (spec && (models != CadModels(c) || p != parts)) default_shapes = false;
      for (const auto& m : models) shapes.push_back({c, m, p});
    }
    // The cars-only file keeps its old name, so existing caches stay valid; other shape lists
    // (a manifest's) are told apart by a hash of the list.
    std::string shapes_key;
    if (!default_shapes) {
      std::string list;  // "class model parts;" per shape
      for (const auto& sh : shapes) list += sh.class_name + " " + sh.spec + " " + std::to_string(sh.parts) + ";";
      shapes_key = "_m" + HexHash(list);
    }
    const std::string db_path =
        (cache / ("shapeview_" + (cls_key == "car" ? std::string() : cls_key + "_") + std::to_string(cells) + "_" +
                  std::to_string(samples) + (parts == 8 ? std::string() : "_p" + std::to_string(parts)) + shapes_key +
                  ".db"))
            .string();
    ShapeViewDatabase db;
    if (std::filesystem::exists(db_path)) {
      db = LoadShapeViewDatabase(db_path);
    } else {
      const LdaWhitener img(stats.image, align.lda_regularization), msk(stats.mask, align.lda_regularization);
      DatabaseBuildOptions bo;
      bo.envmap = env;
      db = BuildShapeViewDatabase(shapes, align, bo, img, msk, 1);
      SaveShapeViewDatabase(db_path, db);
    }
    const double build_s = std::chrono::duration<double>(std::chrono::steady_clock::now() - t_build).count();
    std::printf("database: %zu samples (%d per shape, ~%d cells), ready in %.1f s\n", db.samples.size(),
                samples, cells, build_s);
    ShapeLibrary lib(&db);

    struct Query {
      const VocDataset* ds;
      int image;
      int object;
    };
    std::vector<VocDataset> datasets;
    datasets.reserve(sets.size());
    for (const auto& set : sets) datasets.push_back(LoadVocDataset(root, set));
    std::vector<Query> queries;
    for (const VocDataset& ds : datasets) {
      const int n = std::min<int>(ds.set == "test_pos" ? test_pos : max_images, ds.images.size());
      for (int i = 0; i < n; ++i)
        for (int k = 0; k < static_cast<int>(ds.images[i].objects.size()); ++k) {
          const Object& o = ds.images[i].objects[k];
          if (std::find(classes.begin(), classes.end(), o.name) == classes.end()) continue;
          if (!all_objects && (o.occluded || o.truncated || o.difficult)) continue;
          if (!o.viewpoint || !o.shape) continue;
          queries.push_back({&ds, i, k});
        }
    }

    std::vector<std::string> names = {"nn", "lda", "coarse", "fine", "flip", "part"};
    if (vote) names.push_back("vote");
    std::vector<Row> rows;
    std::vector<double> mask_iou, mask_s;
    const std::string out_dir = EnvStr("ALIGN_BENCH_OUT", "");
    std::ofstream csv;
    if (!out_dir.empty()) {
      std::filesystem::create_directories(out_dir);
      csv.open(std::filesystem::path(out_dir) / "objects.csv");
      csv << "set,image,object,class,stage,iou,iou_query,normal_iou,novel_view,az_err,el_err,score,start_score,"
             "seconds,azimuth,elevation,truth_azimuth,truth_elevation,alt_score,appearance,alt_appearance,"
             "distance,focal_mm,truth_distance,truth_focal_mm\n";
    }
    // ALIGN_BENCH_ORACLE=1: per object, the best database shape's IoU at the true viewpoint
    // (stretched to the photographed shape's box) and the IoU of the shape alignment chose, at
    // that viewpoint; CSV rows with stage "oracle" (iou = best, iou_query = chosen's; score and
    // start_score hold the two shape indices, alt_score the chosen shape's fine cost there).
    const bool oracle = EnvInt("ALIGN_BENCH_ORACLE", 0) != 0;
    std::vector<double> oracle_best, oracle_chosen;
    int oracle_same = 0, oracle_cheaper = 0, oracle_costed = 0;
    std::map<std::string, std::shared_ptr<const Mesh>> truth_meshes;
    std::map<std::string, cv::Mat> seg_cache;
    // First every object's alignment, then (ALIGN_BENCH_VOTE=1) the front/rear vote over them,
    // then the figures.
    const size_t nq = queries.size();
    std::vector<AlignQuery> aqs(nq);
    std::vector<Alignment> aligned(nq);
    std::vector<cv::Mat> gts(nq), qmasks(nq);
    auto align_one = [&](size_t qi, bool invert_flip, cv::Mat* qmask) {
      const AlignQuery& q = aqs[qi];
      AlignStages st;
      st.baselines = true;
      st.invert_flip = invert_flip;
      st.query_mask = qmask;
      const auto& [obj_align, obj_cost] = class_options.at(q.class_name);
      return AlignObject(db, lib, q, obj_align, seed, st, env, obj_cost);
    };
    for (size_t qi = 0; qi < nq; ++qi) {
      const Query& qr = queries[qi];
      const ImageRecord& rec = qr.ds->images[qr.image];
      const Object& obj = rec.objects[qr.object];
      AlignQuery& q = aqs[qi];
      q.photo = ReadImage(qr.ds->ImagePath(rec));
      q.box = obj.box;
      q.image_id = rec.id;
      q.object_index = qr.object;
      q.class_name = obj.name;
      gts[qi] = ReadIndexMask(qr.ds->SegmentationPath(rec.id)) == qr.object + 1;
      // "annotation": the true instance mask (a ceiling for what a better query mask buys; the
      // benchmark's protocol allows the box only).
      if (class_options.at(obj.name).first.mask == QueryMaskMethod::kAnnotation) q.mask = gts[qi];
      aligned[qi] = align_one(qi, false, &qmasks[qi]);
    }
    if (vote) {
      // The vote within each voting class whose alignment has the flip stage (the turn it
      // inverts), with the class's options, one class after another as the augment job votes;
      // a turnable object is one whose turned pose's fine cost passed the flip tolerance.
      const Stopwatch vote_clock;
      std::vector<bool> turn(nq, false);
      for (const auto& [cls, vopt] : class_vote) {
        const auto& co = class_options.at(cls).second;
        std::vector<VoteObject> vo;
        std::vector<size_t> which;
        for (size_t qi = 0; qi < nq && co.flip_check; ++qi) {
          if (aqs[qi].class_name != cls) continue;
          const auto v = VoteObjectOf(aligned[qi], &aqs[qi].photo, co.flip_tolerance, 0);
          if (!v) continue;
          vo.push_back(*v);
          which.push_back(qi);
        }
        if (vo.empty()) {
          std::printf("front/rear vote, %s: no object has the flip check (the class sits out)\n", cls.c_str());
          continue;
        }
        const FrontRearVote fv = VoteFrontRear(vo, stats.image, vopt);
        int turned = 0;
        for (size_t k = 0; k < which.size(); ++k) {
          turn[which[k]] = fv.turn[k];
          turned += fv.turn[k];
        }
        std::printf("front/rear vote, %s: %d rounds, %d of %zu objects turned\n", cls.c_str(), fv.rounds, turned,
                    vo.size());
      }
      const double vote_s = vote_clock.WallSeconds(), vote_cpu = vote_clock.CpuSeconds();
      std::printf("front/rear vote: %.1f s\n", vote_s);
      // Every object gets a "vote" stage: its last stage, or for a turned one the last stage of
      // its re-alignment with the flip stage inverted.
      for (size_t qi = 0; qi < nq; ++qi) {
        StageResult v = aligned[qi].stages.back();
        // The pass's time shared by every object, plus a turned one's re-alignment.
        v.seconds = vote_s / static_cast<double>(nq);
        v.cpu_seconds = vote_cpu / static_cast<double>(nq);
        if (turn[qi]) {
          cv::Mat qm;
          const Stopwatch again_clock;
          const Alignment again = align_one(qi, true, &qm);
          const double s = v.seconds + again_clock.WallSeconds(), cpu = v.cpu_seconds + again_clock.CpuSeconds();
          v = again.stages.back();
          v.seconds = s;
          v.cpu_seconds = cpu;
        }
        v.name = "vote";
        aligned[qi].stages.push_back(v);
      }
    }
    for (size_t qi = 0; qi < nq; ++qi) {
      const Query& qr = queries[qi];
      const ImageRecord& rec = qr.ds->images[qr.image];
      const Object& obj = rec.objects[qr.object];
      const AlignQuery& q = aqs[qi];
      const cv::Mat& gt = gts[qi];
      const cv::Mat& qmask = qmasks[qi];
      const Alignment& a = aligned[qi];
      mask_iou.push_back(MaskIoU(qmask, gt));
      mask_s.push_back(a.mask_seconds);
      const ViewParams& truth = *obj.viewpoint;
      // The ground-truth alignment: the photographed model, stretched, seen from <viewpoint>.
      const ShapeRef& ref = *obj.shape;
      auto& tm = truth_meshes[ref.model];
      if (!tm) tm = std::make_shared<const Mesh>(LoadMesh(ref.model));
      PlacedShape truth_shape;
      truth_shape.mesh = tm.get();
      truth_shape.scale = ref.stretch;
      truth_shape.camera = CameraFromView(truth, ref.stretch.cwiseProduct(tm->Bounds().Center().cast<double>()),
                                          q.photo.cols, q.photo.rows);
      if (oracle) {
        // Each database shape of the class seen from the true viewpoint, stretched so that its
        // bounding box is the photographed shape's: what the database's shapes can reach at the
        // right pose (a ceiling of the within-class retrieval, not an alignment).
        const Eigen::Vector3d truth_dims = ref.stretch.cwiseProduct(tm->Bounds().Size().cast<double>());
        double best = 0, chosen = 0;
        int best_shape = -1;
        const int chosen_shape = a.stages.empty() ? -1 : a.stages.back().shape;
        for (int si = 0; si < static_cast<int>(db.shapes.size()); ++si) {
          if (db.shapes[si].class_name != obj.name) continue;
          const auto mesh = lib.Get(si);
          const Eigen::Vector3d dims = mesh->Bounds().Size().cast<double>().cwiseMax(1e-6);
          const Eigen::Vector3d sc = truth_dims.cwiseQuotient(dims);
          const Camera cam =
              CameraFromView(truth, sc.cwiseProduct(mesh->Bounds().Center().cast<double>()), q.photo.cols, q.photo.rows);
          const double iou = MaskIoU(RenderAlignment(*mesh, cam, sc, {}, cv::Mat()).mask, gt);
          if (iou > best) best = iou, best_shape = si;
          if (si == chosen_shape) chosen = iou;
        }
        // The fine cost (no prior) of the chosen shape at the true viewpoint, box-stretched, against
        // the query mask the alignment used: below the fine stage's result, the search missed a
        // cheaper pose; above it, the cost prefers a wrong one (with this shape).
        double truth_cost = 0;
        const StageResult* fine = a.Stage("fine");
        if (chosen_shape >= 0) {
          const auto mesh = lib.Get(chosen_shape);
          const Eigen::Vector3d dims = mesh->Bounds().Size().cast<double>().cwiseMax(1e-6);
          const Eigen::Vector3d sc = truth_dims.cwiseQuotient(dims);
          const Camera cam =
              CameraFromView(truth, sc.cwiseProduct(mesh->Bounds().Center().cast<double>()), q.photo.cols, q.photo.rows);
          AlignQuery mq = q;
          mq.mask = qmask;
          AlignmentOptions mo = class_options.at(obj.name).first;
          mo.mask = QueryMaskMethod::kAnnotation;
          truth_cost = AlignmentCost(*mesh, cam, sc, {}, mq, db, mo, env, class_options.at(obj.name).second);
          if (fine && fine->shape == chosen_shape) {
            ++oracle_costed;
            oracle_cheaper += truth_cost < fine->score;
          }
        }
        oracle_best.push_back(best);
        oracle_chosen.push_back(chosen);
        oracle_same += best_shape == chosen_shape;
        if (csv.is_open())
          csv << qr.ds->set << "," << rec.id << "," << qr.object << "," << obj.name << ",oracle," << best << ","
              << chosen << ",0,0,0,0," << best_shape << "," << chosen_shape << ",0,0,0,0,0," << truth_cost
              << ",0,0,0,0,0,0" << std::endl;
      }
      std::vector<cv::Mat> tiles = {q.photo.clone()};
      {
        cv::Mat m;
        cv::cvtColor(qmask * 255, m, cv::COLOR_GRAY2BGR);
        tiles.push_back(m);
      }
      for (const auto& s : a.stages) {
        const auto mesh = lib.Get(s.shape);
        const AlignedRender ar = RenderAlignment(*mesh, s.camera, s.scale, s.parts, out_dir.empty() ? cv::Mat() : q.photo);
        Row r;
        r.set = qr.ds->set;
        r.cls = obj.name;
        r.stage = s.name;
        r.iou = MaskIoU(ar.mask, gt);
        r.qiou = MaskIoU(ar.mask, qmask);
        const Eigen::Vector3d centre = s.scale.cwiseProduct(mesh->Bounds().Center().cast<double>());
        const ViewParams v = ViewFromCamera(s.camera, centre);
        r.az = AzimuthErrorDeg(v.azimuth, truth.azimuth);
        r.el_signed = v.elevation - truth.elevation;
        r.el = std::abs(r.el_signed);
        r.secs = s.seconds;
        r.cpu = s.cpu_seconds;
        PlacedShape found;
        found.mesh = mesh.get();
        found.camera = s.camera;
        found.scale = s.scale;
        found.parts = s.parts;
        const AlignmentScores sc = CompareAlignments(truth_shape, found, q.photo);
        r.niou = sc.normal_iou;
        r.nv = sc.novel_view;
        rows.push_back(r);
        if (csv.is_open())
          csv << r.set << "," << rec.id << "," << qr.object << "," << r.cls << "," << s.name << "," << r.iou << ","
              << r.qiou << "," << r.niou << "," << r.nv << "," << r.az << "," << r.el << "," << s.score << ","
              << s.start_score << "," << s.seconds << "," << v.azimuth << "," << v.elevation << "," << truth.azimuth
              << "," << truth.elevation << "," << s.alt_score << "," << s.appearance << "," << s.alt_appearance << ","
              << v.distance << "," << v.focal_mm << "," << truth.distance << "," << truth.focal_mm << std::endl;
        if (!out_dir.empty() && s.name != "nn" && s.name != "lda") {
          cv::Mat o = ar.overlay.clone();
          cv::putText(o, Str(s.name, " IoU ", cv::format("%.3f", r.iou)), {8, 24}, cv::FONT_HERSHEY_SIMPLEX, 0.7,
                      {0, 255, 255}, 2);
          tiles.push_back(o);
        }
      }
      if (!out_dir.empty()) {
        for (auto& t : tiles) cv::resize(t, t, cv::Size(q.photo.cols / 2 * 2 * 3 / 4, q.photo.rows / 2 * 2 * 3 / 4));
        cv::Mat row;
        cv::hconcat(tiles, row);
        WriteImage((std::filesystem::path(out_dir) / (qr.ds->set + "_" + rec.id + "_" + std::to_string(qr.object) +
                                                       ".png"))
                       .string(),
                   row);
      }
    }
    std::printf("%zu objects (%s; classes %s%s); query mask mean IoU %.3f, %.3f s/object\n", queries.size(),
                EnvStr("ALIGN_BENCH_SETS", cars_layout ? "train_side,test_pos" : "train,test_pos").c_str(),
                cls_key.c_str(), all_objects ? ", all objects" : ", non-occluded non-truncated", Mean(mask_iou),
                Mean(mask_s));
    for (const auto& c : classes) {
      const auto& [a, co] = class_options.at(c);
      std::printf("%s (options %s): query mask %s (context %g, resolution %d); fine hypotheses: %d (apart by %g "
                  "degrees of azimuth on one shape; %d iterations each after the first)\n",
                  c.c_str(), manifest ? manifest_path.c_str() : "ALIGN_BENCH_*", EnumName(a.mask),
                  a.mask_frame.context, a.mask_frame.resolution, a.fine_hypotheses,
                  a.fine_hypothesis_azimuth, a.fine_hypothesis_iterations);
      std::printf("  cost: %s FHOG terms, pixel mask term weight %g, border weight %g, box fit %g, prior %g; "
                  "render_size %d\n",
                  co.normalize ? "normalised" : "raw", co.mask_iou_weight, co.border_weight, co.box_fit_weight,
                  a.fine_prior, a.render_size);
      std::printf("  ranges: fine rotation %g, shift %g, log depth %g, log focal %g, log stretch %g; part rotation %g, "
                  "translation %g, log scale %g\n",
                  a.fine_space.rotation_bound, a.fine_space.shift_bound, a.fine_space.log_depth_bound,
                  a.fine_space.log_focal_bound, a.fine_space.log_stretch_bound, a.part_limits.rotation,
                  a.part_limits.translation, a.part_limits.log_scale);
      if (co.flip_check)
        std::printf("  flip check: tolerance %g, %d iterations, chroma %g, luminance %g, red margin %g, ends %g, "
                    "lights %d (min %d px)\n",
                    co.flip_tolerance, co.flip_iterations, co.flip_chroma, co.flip_luminance, co.flip_red_margin,
                    co.flip_end_fraction, co.flip_red_lights ? 1 : 0, co.flip_red_min_pixels);
    }
    if (oracle) {
      std::printf("oracle (true viewpoint, box-stretched database shapes): best shape mean IoU %.3f, the shape "
                  "alignment chose %.3f; alignment chose the best shape for %d of %zu\n",
                  Mean(oracle_best), Mean(oracle_chosen), oracle_same, oracle_best.size());
      std::printf("  the chosen shape at the true viewpoint (box-stretched) costs less than the fine result for %d "
                  "of %d (the others: the cost prefers the found pose)\n",
                  oracle_cheaper, oracle_costed);
      state.counters["align_oracle_iou_best"] = Mean(oracle_best);
      state.counters["align_oracle_iou_chosen"] = Mean(oracle_chosen);
    }
    Report(state, rows, names, "all", "align_", [](const Row&) { return true; });
    for (const auto& set : sets)
      for (const auto& c : classes)
        Report(state, rows, names, set + " " + c, "align_" + set + "_" + c + "_",
               [&](const Row& r) { return r.set == set && r.cls == c; });
    // The acceptance pools train and test_pos per class on viewbench-multi.
    if (sets.size() > 1)
      for (const auto& c : classes)
        Report(state, rows, names, "all sets " + c, "align_" + c + "_", [&](const Row& r) { return r.cls == c; });
    state.counters["align_objects"] = static_cast<double>(queries.size());
  }
}
BENCHMARK(BM_AlignViewbench)->Iterations(1)->Unit(benchmark::kSecond);

}  // namespace
}  // namespace viewaug

BENCHMARK_MAIN();
