// End-to-end tests of the augmentation pipeline on a tiny generated benchmark: determinism
// across thread counts and shards, resume after deleted items, and annotation consistency.
#include "augment/pipeline/augment.h"

#include <gtest/gtest.h>

#include <map>

#include <nlohmann/json.hpp>

#include "apps/viewaug/commands/commands.h"
#include "core/error.h"
#include "core/io.h"
#include "core/log.h"
#include "core/parallel.h"
#include "datasets_manifest/voc.h"
#include "tests/pipeline/pipeline_helpers.h"

namespace viewaug {
namespace {

using testing_pipeline::HaveData;
using testing_pipeline::Snapshot;

class AugmentTest : public ::testing::Test {
 protected:
  static void SetUpTestSuite() {
    if (!HaveData()) return;
    SetLogLevel(LogLevel::kWarning);
    root_ = fs::temp_directory_path() / Str("viewaug_augment_", ::getpid());
    fs::remove_all(root_);
    fs::create_directories(root_);
    const nlohmann::json m = testing_pipeline::TinyManifest(root_);
    WriteFileAtomic(root_ / "m.json", m.dump(2));
  }
  static void TearDownTestSuite() {
    if (!root_.empty()) fs::remove_all(root_);
  }
  void SetUp() override {
    if (!HaveData()) GTEST_SKIP() << "needs sweethome3d-furniture, blender-data, opencv-doc (scripts/setup.sh)";
  }
  static Manifest Load(const std::string& out) {
    Manifest m = LoadManifest(root_ / "m.json");
    m.output.dir = (root_ / out).string();
    return m;
  }
  static AugmentSummary Run(const std::string& out, int threads, int shard = 0, int shards = 1) {
    ThreadScope scope(threads);
    AugmentRunOptions o;
    o.quiet = true;
    o.shard = shard;
    o.num_shards = shards;
    return RunAugmentation(Load(out), o);
  }
  static fs::path root_;
};
fs::path AugmentTest::root_;

TEST_F(AugmentTest, WritesAConsistentVocDataset) {
  const AugmentSummary s = Run("one", 1);
  EXPECT_EQ(s.objects, 3);
  EXPECT_EQ(s.skipped, 0) << (s.problems.empty() ? "" : s.problems[0]);
  EXPECT_EQ(s.views_written, 9);
  const fs::path out = root_ / "one";
  const VocDataset synth = LoadVocDataset(out, "synth", {.read = {}, .check_images = true});
  ASSERT_EQ(synth.images.size(), 9u);
  for (const auto& r : synth.images) {
    ASSERT_EQ(r.objects.size(), 1u);
    const Object& o = r.objects[0];
    ASSERT_TRUE(o.viewpoint.has_value());
    EXPECT_GE(o.viewpoint->elevation, 20 - 1e-6) << r.id;
    EXPECT_LE(o.viewpoint->elevation, 60 + 1e-6) << r.id;
    EXPECT_FALSE(o.truncated) << r.id << ": the view was fitted inside the image";
    EXPECT_TRUE(fs::exists(out / "provenance" / (r.id + ".json")));
  }
  EXPECT_EQ(LoadVocDataset(out, "train_side").images.size(), 3u);
  EXPECT_EQ(LoadVocDataset(out, "train_side+synth", {.read = {}, .check_images = true}).images.size(), 12u);
  EXPECT_TRUE(fs::exists(out / "coco.json"));
  EXPECT_TRUE(fs::exists(out / "yolo" / "classes.txt"));
  EXPECT_TRUE(fs::exists(out / "contact_sheet.png"));
  const auto summary = nlohmann::json::parse(ReadFile(out / "summary.json"));
  EXPECT_EQ(summary["synthetic_images"], 9);
}

TEST_F(AugmentTest, SameBytesForAnyThreadCountAndSharding) {
  Run("t1", 1);
  Run("t2", 2);
  const auto a = Snapshot(root_ / "t1");
  const auto b = Snapshot(root_ / "t2");
  EXPECT_EQ(a.size(), b.size());
  for (const auto& [name, bytes] : a) EXPECT_TRUE(b.count(name) && b.at(name) == bytes) << name;
  Run("s0", 2, 0, 2);
  Run("s1", 1, 1, 2);
  MergeShards({root_ / "s0", root_ / "s1"}, root_ / "merged");
  const auto c = Snapshot(root_ / "merged");
  EXPECT_EQ(a.size(), c.size());
  for (const auto& [name, bytes] : a) EXPECT_TRUE(c.count(name) && c.at(name) == bytes) << name;
  // Not every shard, one twice, a whole run among shards, the output among the inputs: refused.
  auto merge_error = [&](const std::vector<fs::path>& in, const fs::path& out) -> std::string {
    try {
      MergeShards(in, out);
    } catch (const InputError& e) {
      return e.what();
    }
    return "merged";
  };
  EXPECT_NE(merge_error({root_ / "s0"}, root_ / "m1").find("shard(s) 1 of 2 missing"), std::string::npos);
  EXPECT_NE(merge_error({root_ / "s0", root_ / "s0"}, root_ / "m2").find("shard 0 of 2 again"), std::string::npos);
  EXPECT_NE(merge_error({root_ / "s0", root_ / "t1"}, root_ / "m3").find("shard 0 of 1, but"), std::string::npos);
  EXPECT_NE(merge_error({root_ / "s0", root_ / "s1"}, root_ / "s1").find("is one of the shards"), std::string::npos);
  EXPECT_NE(merge_error({root_ / "s0", root_ / "nope"}, root_ / "m4").find("not an augment output folder"),
            std::string::npos);
}

TEST_F(AugmentTest, ResumesAfterLostItems) {
  Run("r", 2);
  const auto full = Snapshot(root_ / "r");
  // Simulate a kill: one item lost its provenance (not done), another is gone entirely, and a
  // stray temporary is left.
  const fs::path out = root_ / "r";
  fs::remove(out / "provenance" / "000001_o0_v01.json");
  fs::remove(out / "provenance" / "000002_o0_v02.json");
  fs::remove(out / "JPEGImages" / "000002_o0_v02.jpg");
  fs::remove(out / "Annotations" / "000002_o0_v02.xml");
  fs::remove(out / "align" / "000002_0.json");
  const AugmentSummary s = Run("r", 1);
  EXPECT_EQ(s.views_written, 2);
  EXPECT_EQ(s.views_reused, 7);
  const auto again = Snapshot(out);
  EXPECT_EQ(full.size(), again.size());
  for (const auto& [name, bytes] : full) EXPECT_TRUE(again.count(name) && again.at(name) == bytes) << name;
}

TEST_F(AugmentTest, CliRejectsBadShard) {
  EXPECT_EQ(cli::RunAugment({(root_ / "m.json").string(), "--shard", "2/2", "-q"}), 2);
  // A manifest that is missing or invalid: exit 2, as `viewaug validate` gives for it.
  EXPECT_EQ(cli::RunAugment({(root_ / "nope.json").string(), "-q"}), 2);
  WriteFileAtomic(root_ / "bad.json", "{\"seed\": 1, \"bogus\": 2}");
  EXPECT_EQ(cli::RunAugment({(root_ / "bad.json").string(), "-q"}), 2);
  // An output "folder" that is a file: an I/O error naming it (exit 1), not an internal error.
  WriteFileAtomic(root_ / "afile", "x");
  testing::internal::CaptureStderr();
  EXPECT_EQ(cli::RunAugment({(root_ / "m.json").string(), "--out", (root_ / "afile").string(), "-q"}), 1);
  const std::string err = testing::internal::GetCapturedStderr();
  EXPECT_EQ(err.find("internal error"), std::string::npos) << err;
  EXPECT_NE(err.find("afile"), std::string::npos) << err;
}

}  // namespace
}  // namespace viewaug
