// alignment.source "align" in the pipeline: the paper's alignment (augment/align) against a
// tiny shape-view database (one CAD shape, 48 samples, ~60-cell templates, small whitening
// statistics) built in the test, on the tiny generated benchmark. Checks that the pipeline
// asks AlignObject the right question (its stored alignment equals a direct AlignObject call on
// the same photo, box and seed), that the result is a real alignment of the photographed car
// (mask IoU against the benchmark's SegmentationObject), and that the output is byte-identical
// for 1 and 2 threads.
#include <functional>
#include <map>

#include <gtest/gtest.h>

#include <nlohmann/json.hpp>

#include "augment/align/align.h"
#include "augment/pipeline/align_setup.h"
#include "augment/align/shapeview_db.h"
#include "augment/pipeline/augment.h"
#include "core/error.h"
#include "core/io.h"
#include "core/log.h"
#include "core/parallel.h"
#include "datasets_manifest/voc.h"
#include "detectors/lda/whitening.h"
#include "tests/pipeline/pipeline_helpers.h"
#include "tests/testing/testutil.h"

namespace viewaug {
namespace {

using testing_pipeline::Snapshot;
using testing_pipeline::SnapshotDiff;

bool HaveAlignData() { return testing_pipeline::HaveData() && DefaultLdaPhotos().size() >= 5; }

class AugmentAlignTest : public ::testing::Test {
 protected:
  static void SetUpTestSuite() {
    if (!HaveAlignData()) return;
    SetLogLevel(LogLevel::kWarning);
    root_ = fs::temp_directory_path() / Str("viewaug_augment_align_", ::getpid());
    fs::remove_all(root_);
    fs::create_directories(root_);
    nlohmann::json m = testing_pipeline::TinyManifest(root_, 3, 1);
    m["classes"] = {{{"name", "car"}, {"models", {"sh3d:Scopia/suv"}}, {"parts", 4}}};
    m["alignment"] = {{"source", "align"},
                      {"database", (root_ / "tiny.db").string()},
                      {"mask", "grabcut"},
                      {"samples_per_shape", 48},
                      {"hog_cells", 60},
                      {"focal_mm", {35.0, 85.0}},
                      {"fine_iterations", 60},
                      {"part_passes", 2},
                      {"part_iterations", 6},
                      {"render_size", 100}};
    m["views"] = {{"count", 2}, {"elevation", {20, 60}}};
    WriteFileAtomic(root_ / "m.json", m.dump(2));
    const Manifest man = LoadManifest(root_ / "m.json");
    // The off-line phase, small (as tests/align does): whitening statistics, then the database.
    LdaLearnOptions lo;
    lo.max_offset = 14;
    lo.scales = {0.5, 0.35};
    lo.mask_images = 60;
    lo.mask_size = 320;
    const LdaWhitener img(LearnImageStats(DefaultLdaPhotos(), lo), man.alignment.lda_regularization);
    const LdaWhitener msk(LearnMaskStats(lo), man.alignment.lda_regularization);
    SaveLdaStats((root_ / "tiny_stats.bin").string(), LdaStats{img.stats(), msk.stats()});  // for `viewaug align`
    DatabaseBuildOptions bo = AlignBuildOptions(man);
    bo.render_size = 160;
    bo.max_side = 14;
    bo.ao_samples = 2;
    SaveShapeViewDatabase(AlignDatabasePath(man),
                          BuildShapeViewDatabase({{"car", "sh3d:Scopia/suv", 4}}, man.alignment, bo, img, msk, man.seed));
  }
  static void TearDownTestSuite() {
    if (!root_.empty()) fs::remove_all(root_);
  }
  void SetUp() override {
    if (!HaveAlignData()) GTEST_SKIP() << "needs sweethome3d-furniture, blender-data, opencv-doc (scripts/setup.sh)";
  }
  static Manifest Load(const std::string& out) {
    Manifest m = LoadManifest(root_ / "m.json");
    m.output.dir = (root_ / out).string();
    return m;
  }
  static AugmentSummary Run(const std::string& out, int threads) {
    ThreadScope scope(threads);
    AugmentRunOptions o;
    o.quiet = true;
    return RunAugmentation(Load(out), o);
  }
  static fs::path root_;
};
fs::path AugmentAlignTest::root_;

// AlignObject's query for the first (only) car of a photo, as the augmentation asks it.
AlignQuery FirstObjectQuery(const VocDataset& ds, const ImageRecord& rec) {
  AlignQuery q;
  q.photo = ReadImage(ds.ImagePath(rec));
  q.box = rec.objects[0].box;
  q.image_id = rec.id;
  q.object_index = 0;
  q.class_name = "car";
  return q;
}

TEST(AlignDatabase, ADatabaseOfOtherModelsThanTheManifestsIsRefused) {
  // A shape-view database left in the output folder by a manifest with other models (or
  // classes, or part counts) would align the objects to shapes the manifest does not list.
  Manifest m;
  m.file = "m.json";
  ClassSpec car;
  car.name = "car";
  car.models = {"sh3d:Scopia/suv", "sh3d:Scopia/van"};
  m.classes = {car};
  ShapeViewDatabase db;
  db.shapes = ManifestShapes(m);
  ASSERT_EQ(db.shapes.size(), 2u);
  EXPECT_NO_THROW(CheckDatabaseMatchesManifest(db, m, "x.db"));
  auto error = [&](const ShapeViewDatabase& d) -> std::string {
    try {
      CheckDatabaseMatchesManifest(d, m, "x.db");
    } catch (const InputError& e) {
      return e.what();
    }
    return "accepted";
  };
  ShapeViewDatabase other = db;
  other.shapes[1].spec = "sh3d:Scopia/peugeot-308";
  EXPECT_EQ(error(other), "x.db: the shape-view database was built for other CAD models than the manifest's (shape 2 "
                          "is car sh3d:Scopia/peugeot-308 (8 parts), the manifest's car sh3d:Scopia/van (8 parts)); "
                          "run `viewaug build-db m.json` again");
  other = db;
  other.shapes.pop_back();
  EXPECT_NE(error(other).find("it lacks car sh3d:Scopia/van"), std::string::npos);
  other = db;
  other.shapes.push_back({"chair", "sh3d:Scopia/chair", 12});
  EXPECT_NE(error(other).find("which the manifest does not list"), std::string::npos);
  other = db;
  other.shapes[0].parts = 4;
  EXPECT_NE(error(other).find("(4 parts)"), std::string::npos);
  other = db;
  other.shapes[0].class_name = "bicycle";
  EXPECT_NE(error(other), "accepted");
}

TEST_F(AugmentAlignTest, AlignsEveryObjectAndSynthesizesFromThatAlignment) {
  const AugmentSummary s = Run("one", 1);
  ASSERT_EQ(s.skipped, 0) << (s.problems.empty() ? "" : s.problems[0]);
  EXPECT_EQ(s.aligned, 3);
  EXPECT_EQ(s.views_written, 6);
  const fs::path out = root_ / "one";
  const Manifest m = Load("one");
  const ShapeViewDatabase db = LoadShapeViewDatabase(AlignDatabasePath(m));
  ShapeLibrary lib(&db);
  const VocDataset side = LoadVocDataset(root_ / "bench", "train_side");
  ASSERT_EQ(side.images.size(), 3u);
  for (const auto& rec : side.images) {
    SCOPED_TRACE(rec.id);
    const nlohmann::json j = nlohmann::json::parse(ReadFile(out / "align" / (rec.id + "_0.json")));
    const ObjectAlignment a = AlignmentFromJson(j, rec.id);
    EXPECT_EQ(a.details.at("source"), "align");
    EXPECT_EQ(a.shape, "sh3d:Scopia/suv");
    EXPECT_EQ(a.parts_k, 4);
    EXPECT_FALSE(a.transforms.parts.empty()) << "per-part alignment ran";
    // The reference: AlignObject asked directly about the same photo, box and seed.
    const AlignQuery q = FirstObjectQuery(side, rec);
    const Alignment ref = AlignObject(db, lib, q, m.alignment, m.seed, {}, AlignEnvmap(m));
    EXPECT_EQ(ref.shape_spec, a.shape);
    EXPECT_NEAR((ref.camera.R - a.camera.R).norm(), 0.0, 1e-9);
    EXPECT_NEAR((ref.camera.t - a.camera.t).norm(), 0.0, 1e-9);
    EXPECT_NEAR(ref.camera.fx, a.camera.fx, 1e-9);
    // A sanity bound only (another model, a 48-sample database, 160x120 photos; measured
    // 0.66-0.74 here): alignment quality is tests/align's and align_bench's business.
    const cv::Mat gt = ReadIndexMask(side.SegmentationPath(rec.id)) == 1;
    const double iou = MaskIoU(RenderAlignment(*lib.Get(0), a.camera, a.transforms.scale, a.transforms.parts, cv::Mat()).mask, gt);
    std::printf("%s: aligned mask IoU %.3f\n", rec.id.c_str(), iou);
    EXPECT_GT(iou, 0.5);
    // Its views were synthesized from this alignment's shape.
    for (int v = 0; v < 2; ++v) {
      const auto p = nlohmann::json::parse(ReadFile(out / "provenance" / (SyntheticId(rec.id, 0, v) + ".json")));
      EXPECT_EQ(p.at("shape"), a.shape);
    }
  }
}

// Runs augment on `m` (loaded as Load(name)), then calls check(a, q, db, lib) for each
// train_side image's object 0: its alignment file and the query AlignObject would get.
void CheckEachAlignment(const fs::path& root, const Manifest& m, const std::string& name,
                        const std::function<void(const ObjectAlignment&, const AlignQuery&,
                                                 const ShapeViewDatabase&, ShapeLibrary&)>& check) {
  AugmentRunOptions o;
  o.quiet = true;
  const AugmentSummary s = RunAugmentation(m, o);
  ASSERT_EQ(s.skipped, 0) << (s.problems.empty() ? "" : s.problems[0]);
  const ShapeViewDatabase db = LoadShapeViewDatabase(AlignDatabasePath(m));
  ShapeLibrary lib(&db);
  const VocDataset side = LoadVocDataset(root / "bench", "train_side");
  for (const auto& rec : side.images) {
    SCOPED_TRACE(rec.id);
    const auto j = nlohmann::json::parse(ReadFile(root / name / "align" / (rec.id + "_0.json")));
    check(AlignmentFromJson(j, rec.id), FirstObjectQuery(side, rec), db, lib);
  }
}

TEST_F(AugmentAlignTest, ARearLightsClassChecksFrontAgainstRear) {
  Manifest m = Load("rear");
  m.classes[0].rear_lights = true;
  CheckEachAlignment(root_, m, "rear", [&](const ObjectAlignment& a, const AlignQuery& q,
                                           const ShapeViewDatabase& db, ShapeLibrary& lib) {
    std::vector<std::string> names;
    for (const auto& st : a.details.at("stages")) names.push_back(st.at("name"));
    EXPECT_EQ(names, (std::vector<std::string>{"coarse", "fine", "flip", "part"}));
    const Alignment ref =
        AlignObject(db, lib, q, m.alignment, m.seed, {}, AlignEnvmap(m), AlignCostOptions().WithRearLightsCheck());
    EXPECT_NEAR((ref.camera.R - a.camera.R).norm(), 0.0, 1e-9);
  });
}

// classes[].alignment: the class's objects are aligned with its own per-object options (here
// the guided query mask, the box-fit term, fewer iterations, its own annealing ranges and prior), not
// the section's.
TEST_F(AugmentAlignTest, AClassAlignsWithItsOwnOptions) {
  Manifest m = Load("own");
  AlignmentOptions own = m.alignment;
  own.mask = QueryMaskMethod::kGuided;
  own.box_fit = 1.0;
  own.fine_iterations = 40;
  own.part_passes = 3;
  own.fine_space.log_stretch_bound = 0.5;  // the class's own annealing ranges
  own.part_limits.rotation = 0.12;
  own.fine_prior = 1.0;
  m.class_alignment[m.classes[0].name] = own;
  const AlignmentOptions used = m.AlignmentFor(m.classes[0].name);
  ASSERT_EQ(used.mask, QueryMaskMethod::kGuided);
  CheckEachAlignment(root_, m, "own", [&](const ObjectAlignment& a, const AlignQuery& q,
                                          const ShapeViewDatabase& db, ShapeLibrary& lib) {
    AlignCostOptions cost;
    cost.box_fit_weight = 1.0;
    const Alignment ref = AlignObject(db, lib, q, used, m.seed, {}, AlignEnvmap(m), cost);
    EXPECT_NEAR((ref.camera.R - a.camera.R).norm(), 0.0, 1e-9);
    const Alignment section = AlignObject(db, lib, q, m.alignment, m.seed, {}, AlignEnvmap(m));
    EXPECT_GT((section.camera.R - a.camera.R).norm() + (section.camera.t - a.camera.t).norm(), 1e-9);
  });
}

// "mask": "annotation": the query mask is the object's own instance mask from SegmentationObject
// (the pipeline used to leave it empty, so every object was skipped); a dataset without that
// folder is an input error naming the file it needs.
TEST_F(AugmentAlignTest, AnAnnotationMaskClassAlignsOnItsInstanceMask) {
  Manifest m = Load("annot");
  AlignmentOptions own = m.alignment;
  own.mask = QueryMaskMethod::kAnnotation;
  m.class_alignment[m.classes[0].name] = own;
  const fs::path seg_dir = root_ / "bench" / "SegmentationObject";
  CheckEachAlignment(root_, m, "annot", [&](const ObjectAlignment& a, const AlignQuery& q,
                                            const ShapeViewDatabase& db, ShapeLibrary& lib) {
    AlignQuery with = q;
    with.mask = ReadIndexMask(seg_dir / (q.image_id + ".png")) == 1;
    const Alignment ref = AlignObject(db, lib, with, own, m.seed, {}, AlignEnvmap(m));
    EXPECT_NEAR((ref.camera.R - a.camera.R).norm(), 0.0, 1e-9);
    EXPECT_NEAR((ref.camera.t - a.camera.t).norm(), 0.0, 1e-9);
    EXPECT_THROW(AlignObject(db, lib, q, own, m.seed, {}, AlignEnvmap(m)), InputError);  // no mask
  });
  // The same dataset without its instance masks.
  const fs::path bare = root_ / "bench_bare";
  fs::remove_all(bare);
  fs::copy(root_ / "bench", bare, fs::copy_options::recursive);
  fs::remove_all(bare / "SegmentationObject");
  Manifest b = Load("annot_bare");
  b.class_alignment = m.class_alignment;
  int moved = 0;
  for (DatasetSpec& d : b.datasets)
    if (d.root.lexically_normal() == (root_ / "bench").lexically_normal()) d.root = bare, ++moved;
  ASSERT_GT(moved, 0);
  AugmentRunOptions o;
  o.quiet = true;
  const AugmentSummary s = RunAugmentation(b, o);
  EXPECT_EQ(s.aligned, 0);
  ASSERT_EQ(s.skipped, 3);
  ASSERT_FALSE(s.problems.empty());
  EXPECT_NE(s.problems[0].find("SegmentationObject/"), std::string::npos) << s.problems[0];
  EXPECT_NE(s.problems[0].find("\"annotation\""), std::string::npos) << s.problems[0];
}

TEST_F(AugmentAlignTest, SameBytesForOneAndTwoThreads) {
  Run("t1", 1);
  Run("t2", 2);
  EXPECT_EQ(SnapshotDiff(Snapshot(root_ / "t1"), Snapshot(root_ / "t2")), "");
}

// `viewaug align --front-rear-vote`: every object of a rear_lights class is aligned, the vote
// runs over them, and only the turned ones differ from a plain `viewaug align` (each turned one
// re-aligned with its flip stage inverted). The vote needs the fine stage.
TEST_F(AugmentAlignTest, AlignCommandRunsTheFrontRearVote) {
  nlohmann::json j = nlohmann::json::parse(ReadFile(root_ / "m.json"));
  j["classes"][0]["rear_lights"] = true;
  j["alignment"]["lda_stats"] = (root_ / "tiny_stats.bin").string();
  WriteFileAtomic(root_ / "m_vote.json", j.dump(2));
  const std::string bin = std::string(VIEWAUG_BINARY) + " align " + (root_ / "m_vote.json").string() + " --out ";
  ASSERT_EQ(testutil::Shell(bin + (root_ / "cli_plain").string() + " --quiet"), 0);
  std::string out;
  // Three side views are too few for the default vote (each side needs a kernel weight of 2, so
  // every margin is 0); with no weight or margin asked for, the vote turns some of them, and the
  // turned path (re-alignment with the flip stage inverted) runs end to end.
  ASSERT_EQ(testutil::Shell(bin + (root_ / "cli_vote").string() +
                                " --front-rear-vote --vote-threshold 0 --vote-min-weight 0",
                            &out),
            0)
      << out;
  const size_t at = out.find("front/rear vote (car): 3 objects, ");
  ASSERT_NE(at, std::string::npos) << out;
  const size_t t = out.find(" rounds, ", at);
  ASSERT_NE(t, std::string::npos) << out;
  const int turned = std::stoi(out.substr(t + 9));
  EXPECT_GT(turned, 0) << out;
  const auto plain = Snapshot(root_ / "cli_plain"), voted = Snapshot(root_ / "cli_vote");
  ASSERT_EQ(plain.size() + 1, voted.size());  // and the vote's report
  ASSERT_TRUE(voted.count("front_rear_vote.json"));
  EXPECT_EQ(nlohmann::json::parse(voted.at("front_rear_vote.json"))["car"]["turned"], turned);
  int differ = 0;
  for (const auto& [name, bytes] : plain) {
    ASSERT_TRUE(voted.count(name)) << name;
    if (name.size() > 5 && name.substr(name.size() - 5) == ".json") {
      // (The files hold each stage's seconds: the poses are compared.)
      const Alignment a = AlignmentResultFromJson(nlohmann::json::parse(voted.at(name)), name);
      const Alignment b = AlignmentResultFromJson(nlohmann::json::parse(bytes), name);
      EXPECT_NE(a.Stage("flip"), nullptr) << name;
      const bool same = a.camera.R == b.camera.R && a.camera.t == b.camera.t && a.scale == b.scale && a.parts == b.parts;
      differ += !same;
      // The rendered mask follows the pose.
      const std::string mask = name.substr(0, name.size() - 5) + "_mask.png";
      EXPECT_EQ(same, plain.at(mask) == voted.at(mask)) << name;
    }
  }
  EXPECT_EQ(differ, turned);
  // Without the vote the command asks what the augment job asks: the same pose as augment's.
  Manifest mv = LoadManifest(root_ / "m_vote.json");
  mv.output.dir = (root_ / "cli_augment").string();
  CheckEachAlignment(root_, mv, "cli_augment", [&](const ObjectAlignment& a, const AlignQuery& q,
                                                    const ShapeViewDatabase&, ShapeLibrary&) {
    const std::string name = q.image_id + "_0.json";
    const Alignment c = AlignmentResultFromJson(nlohmann::json::parse(plain.at(name)), name);
    EXPECT_NEAR((c.camera.R - a.camera.R).norm(), 0.0, 1e-9);
    EXPECT_NEAR((c.camera.t - a.camera.t).norm(), 0.0, 1e-9);
  });
  std::string err;
  EXPECT_EQ(testutil::Shell(bin + (root_ / "cli_nofine").string() + " --front-rear-vote --no-fine 2>&1", &err), 2);  // usage
  EXPECT_NE(err.find("needs the fine stage"), std::string::npos) << err;
}

// classes[].front_rear_vote in the augment job: every object of the class is aligned first, the
// vote runs, and each turned object is re-aligned with its flip stage inverted
// (align/<id>_<k>.turned.json) and its views made from that alignment (provenance says so);
// front_rear_vote.json and the summary report it. The turns and final poses are those of
// `viewaug align` on the same manifest, and the output is the same bytes for one and two threads
// and for two shards merged.
TEST_F(AugmentAlignTest, TheFrontRearVoteTurnsObjectsInTheAugmentJob) {
  nlohmann::json j = nlohmann::json::parse(ReadFile(root_ / "m.json"));
  j["classes"][0]["rear_lights"] = true;
  // As in the CLI test: three side views are too few for the default vote, so every margin
  // counts and no kernel weight is asked for; the turned path then runs.
  j["classes"][0]["front_rear_vote"] = {{"threshold", 0}, {"min_weight", 0}};
  j["alignment"]["lda_stats"] = (root_ / "tiny_stats.bin").string();
  WriteFileAtomic(root_ / "m_fv.json", j.dump(2));
  auto load = [&](const std::string& out) {
    Manifest m = LoadManifest(root_ / "m_fv.json");
    m.output.dir = (root_ / out).string();
    return m;
  };
  AugmentRunOptions o;
  o.quiet = true;
  AugmentSummary s;
  {
    ThreadScope t(1);
    s = RunAugmentation(load("fv1"), o);
  }
  ASSERT_EQ(s.skipped, 0) << (s.problems.empty() ? "" : s.problems[0]);
  EXPECT_EQ(s.voted, 3);
  EXPECT_GT(s.turned, 0);
  const fs::path out = root_ / "fv1";
  const nlohmann::json report = nlohmann::json::parse(ReadFile(out / "front_rear_vote.json"));
  ASSERT_TRUE(report.contains("car"));
  EXPECT_EQ(report["car"]["objects"], 3);
  EXPECT_EQ(report["car"]["turned"], s.turned);
  const nlohmann::json summary = nlohmann::json::parse(ReadFile(out / "summary.json"));
  EXPECT_EQ(summary["front_rear_vote"]["car"]["turned"], s.turned);
  std::map<std::string, bool> turned;
  for (const auto& v : report["car"]["voters"]) {
    const std::string id = v.at("image");
    turned[id] = v.at("turned");
    SCOPED_TRACE(id);
    EXPECT_EQ(v.at("object"), 0);
    // The margin of its final label in the last round: a vote that stopped before its last round
    // (nothing turned) leaves none below minus the threshold (0).
    if (report["car"]["rounds"].get<int>() < FrontRearVoteOptions().rounds) {
      EXPECT_GE(v.at("margin").get<double>(), 0.0);
    }
    const fs::path first = out / "align" / (id + "_0.json"), turned_file = out / "align" / (id + "_0.turned.json");
    ASSERT_TRUE(fs::exists(first));
    EXPECT_EQ(fs::exists(turned_file), turned[id]);
    if (turned[id]) {
      EXPECT_TRUE(v.at("turnable").get<bool>());
      const ObjectAlignment a = AlignmentFromJson(nlohmann::json::parse(ReadFile(first)), id);
      const ObjectAlignment b = AlignmentFromJson(nlohmann::json::parse(ReadFile(turned_file)), id);
      EXPECT_TRUE(b.details.value("flip_inverted", false));
      EXPECT_GT(AzimuthErrorDeg(a.view.azimuth, b.view.azimuth), 90.0);  // the other side
    }
    for (int k = 0; k < 2; ++k) {
      const auto p = nlohmann::json::parse(ReadFile(out / "provenance" / (SyntheticId(id, 0, k) + ".json")));
      EXPECT_EQ(p.value("front_rear_vote", std::string()), turned[id] ? "turned" : "");
    }
  }
  ASSERT_EQ(turned.size(), 3u);
  // `viewaug align` on the same manifest (the vote is the manifest's): the same final poses.
  const std::string bin = std::string(VIEWAUG_BINARY) + " align " + (root_ / "m_fv.json").string() + " --out ";
  std::string cli_out;
  ASSERT_EQ(testutil::Shell(bin + (root_ / "cli_fv").string(), &cli_out), 0) << cli_out;
  EXPECT_NE(cli_out.find(Str("front/rear vote (car): 3 objects, ")), std::string::npos) << cli_out;
  EXPECT_EQ(nlohmann::json::parse(ReadFile(root_ / "cli_fv" / "front_rear_vote.json")), report);  // the same vote
  for (const auto& [id, t] : turned) {
    SCOPED_TRACE(id);
    const Alignment c = AlignmentResultFromJson(nlohmann::json::parse(ReadFile(root_ / "cli_fv" / (id + "_0.json"))), id);
    const ObjectAlignment a =
        AlignmentFromJson(nlohmann::json::parse(ReadFile(out / "align" / (id + (t ? "_0.turned.json" : "_0.json")))), id);
    EXPECT_NEAR((c.camera.R - a.camera.R).norm(), 0.0, 1e-9);
    EXPECT_NEAR((c.camera.t - a.camera.t).norm(), 0.0, 1e-9);
  }
  // Determinism: two threads, and two shards merged.
  {
    ThreadScope t(2);
    RunAugmentation(load("fv2"), o);
    AugmentRunOptions shard = o;
    shard.num_shards = 2;
    shard.shard = 0;
    RunAugmentation(load("fvs0"), shard);
    shard.shard = 1;
    RunAugmentation(load("fvs1"), shard);
  }
  EXPECT_EQ(SnapshotDiff(Snapshot(out), Snapshot(root_ / "fv2")), "");
  MergeShards({root_ / "fvs0", root_ / "fvs1"}, root_ / "fvm");
  EXPECT_EQ(SnapshotDiff(Snapshot(out), Snapshot(root_ / "fvm")), "");
  EXPECT_EQ(s.alignments_made, 3 + s.turned);
  // Two phases, as on a cluster (docs/cluster.md): each shard aligns its own sources
  // (align_only), then each shard votes over every alignment (align_from the shards): every
  // object is aligned once, a turned one once more, and the merge is the same bytes.
  {
    AugmentRunOptions a = o;
    a.num_shards = 2;
    a.align_only = true;
    int made = 0;
    for (int k = 0; k < 2; ++k) {
      a.shard = k;
      const AugmentSummary p = RunAugmentation(load(Str("fvp", k)), a);
      made += p.alignments_made;
      EXPECT_EQ(p.views_written, 0);
      EXPECT_FALSE(fs::exists(root_ / Str("fvp", k) / "front_rear_vote.json"));
    }
    EXPECT_EQ(made, 3);
    // Alignments only: no dataset to merge yet.
    EXPECT_THROW(MergeShards({root_ / "fvp0", root_ / "fvp1"}, root_ / "fvp_early"), InputError);
    AugmentRunOptions b = o;
    b.num_shards = 2;
    b.align_from = {root_ / "fvp0", root_ / "fvp1"};
    made = 0;
    for (int k = 0; k < 2; ++k) {
      b.shard = k;
      made += RunAugmentation(load(Str("fvp", k)), b).alignments_made;
    }
    EXPECT_EQ(made, s.turned);
    // Through the command line, quiet as every command can be.
    std::string merge_out;
    ASSERT_EQ(testutil::Shell(std::string(VIEWAUG_BINARY) + " merge " + (root_ / "fvp0").string() + " " +
                                  (root_ / "fvp1").string() + " --out " + (root_ / "fvpm").string() + " -q",
                              &merge_out),
              0)
        << merge_out;
    EXPECT_EQ(merge_out, "");
    EXPECT_EQ(SnapshotDiff(Snapshot(out), Snapshot(root_ / "fvpm")), "");
    b.align_from = {root_ / "no_such_folder"};
    EXPECT_THROW(RunAugmentation(load("fvp0"), b), InputError);
    // The command line takes the folders comma-separated (and the flag repeated).
    std::string err;
    EXPECT_EQ(testutil::Shell(std::string(VIEWAUG_BINARY) + " augment " + (root_ / "m_fv.json").string() +
                                  " --out " + (root_ / "fvp_cli").string() + " --align-from " +
                                  (root_ / "fvp0").string() + "," + (root_ / "no_such_folder").string() +
                                  " --align-from " + (root_ / "fvp1").string() + " --shard 0/2 2>&1",
                              &err),
              1)
        << err;
    EXPECT_NE(err.find("no_such_folder: not a folder"), std::string::npos) << err;
  }
  // A rerun reuses every alignment and view.
  const AugmentSummary again = RunAugmentation(load("fv1"), o);
  EXPECT_EQ(again.views_written, 0);
  EXPECT_EQ(again.turned, s.turned);
  EXPECT_EQ(again.alignments_made, 0);
  // Without its whitening statistics the vote fails before anything is aligned, naming the file.
  Manifest nostats = load("fv_nostats");
  nostats.alignment.lda_stats = (root_ / "no_such_stats.bin").string();
  try {
    RunAugmentation(nostats, o);
    FAIL() << "voted without statistics";
  } catch (const InputError& e) {
    EXPECT_NE(std::string(e.what()).find("no_such_stats.bin"), std::string::npos) << e.what();
  }
  EXPECT_FALSE(fs::exists(root_ / "fv_nostats" / "align"));
}

// The alignment's key holds the bytes of the environment map the fine and part stages render
// with, not only its name: the same path with other contents is aligned again (an alignment
// taken from another machine's run, --align-from, must have rendered with the same map).
TEST_F(AugmentAlignTest, AnotherEnvironmentMapIsAlignedAgain) {
  const fs::path exr = root_ / "envmap.exr";
  fs::copy_file(testutil::kCityEnvmap, exr, fs::copy_options::overwrite_existing);
  Manifest m = Load("envmap");
  m.render.envmap = exr.string();
  AugmentRunOptions o;
  o.quiet = true;
  EXPECT_EQ(RunAugmentation(m, o).alignments_made, 3);
  EXPECT_EQ(RunAugmentation(m, o).alignments_made, 0);
  // Another of blender-data's light probes (HaveAlignData has the package).
  fs::copy_file(fs::path(testutil::kCityEnvmap).parent_path() / "forest.exr", exr, fs::copy_options::overwrite_existing);
  EXPECT_EQ(RunAugmentation(m, o).alignments_made, 3);
}

TEST_F(AugmentAlignTest, AnAlignmentOfAnotherAlignerVersionIsMadeAgain) {
  Manifest m = Load("version");
  AugmentRunOptions o;
  o.quiet = true;
  const AugmentSummary first = RunAugmentation(m, o);
  EXPECT_EQ(first.alignments_made, 3);
  const int views_per_object = first.views_written / 3;
  ASSERT_GT(views_per_object, 0);
  const fs::path align_dir = m.OutputDir() / "align";
  std::vector<fs::path> files;
  for (const auto& e : fs::directory_iterator(align_dir))
    if (e.path().extension() == ".json") files.push_back(e.path());
  std::sort(files.begin(), files.end());
  ASSERT_EQ(files.size(), 3u);
  auto read = [](const fs::path& f) { return nlohmann::json::parse(ReadFile(f.string())); };
  auto write = [](const fs::path& f, const nlohmann::json& j) { WriteFileAtomic(f.string(), j.dump(2) + "\n"); };
  EXPECT_EQ(read(files[0]).at("aligner_version"), kAlignerVersion);
  // Another version (an older binary's file), the same inputs: made again, the others reused;
  // the same pose again, so its views are kept.
  nlohmann::json j0 = read(files[0]);
  j0["aligner_version"] = kAlignerVersion - 1;
  write(files[0], j0);
  AugmentSummary s = RunAugmentation(m, o);
  EXPECT_EQ(s.alignments_made, 1);
  EXPECT_EQ(s.views_written, 0);
  EXPECT_EQ(read(files[0]).at("aligner_version"), kAlignerVersion);
  // A file without the field (written before it existed) counts as another version. This time
  // the aligner finds another pose (as a changed aligner would): that object's views are made again.
  nlohmann::json j1 = read(files[1]);
  j1.erase("aligner_version");
  write(files[1], j1);
  const Aligner paper = PaperAligner(m);
  const Aligner moved = [&](const AlignRequest& r) {
    ObjectAlignment a = paper(r);
    a.view.azimuth += 1.0;
    return a;
  };
  s = RunAugmentation(m, o, moved);
  EXPECT_EQ(s.alignments_made, 1);
  EXPECT_EQ(s.views_written, views_per_object);
  s = RunAugmentation(m, o);
  EXPECT_EQ(s.alignments_made, 0);
  EXPECT_EQ(s.views_written, 0);
  // --align-from takes another run's alignments of this version only.
  j0 = read(files[0]);
  j0["aligner_version"] = kAlignerVersion + 1;
  write(files[0], j0);
  Manifest other = Load("version_from");
  AugmentRunOptions from = o;
  from.align_from = {m.OutputDir()};
  EXPECT_EQ(RunAugmentation(other, from).alignments_made, 1);
}

TEST_F(AugmentAlignTest, MissingDatabaseIsAnInputErrorNamingTheFile) {
  Manifest m = Load("nodb");
  m.alignment.database = (root_ / "no_such.db").string();
  AugmentRunOptions o;
  o.quiet = true;
  try {
    RunAugmentation(m, o);
    FAIL() << "ran without a database";
  } catch (const InputError& e) {
    EXPECT_NE(std::string(e.what()).find("no_such.db"), std::string::npos) << e.what();
  }
}

}  // namespace
}  // namespace viewaug
