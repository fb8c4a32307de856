// Determinism through the CLI (issue 9): `viewaug build-db`, `viewaug train` and `viewaug
// augment` write identical bytes with --threads 1 and --threads 2 (DESIGN.md: seeds come from
// DeriveSeed of the item's identity, never from the schedule).
#include <gtest/gtest.h>

#include <nlohmann/json.hpp>
#include <opencv2/imgcodecs.hpp>
#include <opencv2/imgproc.hpp>

#include "core/error.h"
#include "core/io.h"
#include "core/rng.h"
#include "datasets_manifest/voc.h"
#include "detectors/lda/whitening.h"
#include "tests/hardening/hardening_util.h"

namespace viewaug::hardening {
namespace {

void ExpectRan(const RunResult& r) {
  ASSERT_TRUE(r.exited && r.exit_code == 0) << r.Describe();
}

void ExpectSameFiles(const fs::path& a, const fs::path& b) {
  const auto fa = Snapshot(a), fb = Snapshot(b);
  ASSERT_FALSE(fa.empty());
  EXPECT_EQ(fa.size(), fb.size());
  for (const auto& [name, bytes] : fa) {
    ASSERT_TRUE(fb.count(name)) << name << " only in " << a;
    EXPECT_TRUE(fb.at(name) == bytes) << name << " differs between " << a << " and " << b;
  }
}

// Whitening statistics with max_offset 30 (build-db's template cap) from one photo and four
// masks at one scale, learned in-process. build-db's own default learning (17 photos, 150
// masks, 4 scales) takes 13 s at -O2 and over 300 s under ASan at -O1; that it is the same for
// 1 and 2 threads is tested in tests/lda (Whitening.LearningIsTheSameForOneAndTwoThreads).
void WriteSmallLdaStats(const fs::path& path, const std::string& photo) {
  LdaLearnOptions o;
  o.scales = {1.0};
  o.mask_images = 4;
  o.mask_size = 256;
  LdaStats stats;
  stats.image = LearnImageStats({photo}, o);
  stats.mask = LearnMaskStats(o);
  SaveLdaStats(path.string(), stats);
}

// Also with a 1 MB --factor-memory-mb, which lets one template size factor at a time.
TEST(Determinism, BuildDbSameBytesForOneAndTwoThreadsAndAnyMemoryBound) {
  const fs::path photo = "/usr/share/doc/opencv-doc/examples/data/baboon.jpg";
  if (!fs::exists(photo)) GTEST_SKIP() << "needs opencv-doc's example photos (scripts/setup.sh)";
  TempDir dir("det_builddb");
  const fs::path stats = dir / "lda_stats.bin";
  WriteSmallLdaStats(stats, photo.string());
  const nlohmann::json m = {
      {"seed", 5},
      {"datasets", {{{"name", "tiny"}, {"root", std::string(VIEWAUG_TEST_DATA) + "/voc_tiny"}}}},
      {"classes", {{{"name", "car"}, {"models", {std::string(VIEWAUG_TEST_DATA) + "/meshes/cube.obj"}}, {"parts", 2}}}},
      {"alignment", {{"lda_stats", stats.string()}, {"samples_per_shape", 6}, {"hog_cells", 40}}},
      {"render", {{"ao_samples", 0}}},
      {"output", {{"dir", (dir / "out").string()}}}};
  WriteFileAtomic(dir / "m.json", m.dump(2));
  for (int t : {1, 2}) {
    const fs::path o = dir / Str("t", t);
    fs::create_directories(o);
    ExpectRan(RunViewaug({"build-db", (dir / "m.json").string(), "--threads", std::to_string(t), "--quiet", "--out",
                          (o / "shapeview.db").string()}));
  }
  {
    const fs::path o = dir / "t2_1mb";
    fs::create_directories(o);
    ExpectRan(RunViewaug({"build-db", (dir / "m.json").string(), "--threads", "2", "--factor-memory-mb", "1",
                          "--quiet", "--out", (o / "shapeview.db").string()}));
  }
  ExpectSameFiles(dir / "t1", dir / "t2");
  ExpectSameFiles(dir / "t1", dir / "t2_1mb");
  EXPECT_GT(fs::file_size(dir / "t1" / "shapeview.db"), 1000u);
}

// A small VOC set of drawn "cars" on noise, in the spirit of tests/dpm's synthetic benchmark.
void DrawnCars(const fs::path& root, int n) {
  std::vector<ImageRecord> recs;
  std::map<std::string, std::string> images;
  for (int i = 0; i < 2 * n; ++i) {
    Rng rng(DeriveSeed(3, std::to_string(i)));
    const int w = 70 + static_cast<int>(rng.UniformInt(20)), h = w / 2;
    const int x = 5 + static_cast<int>(rng.UniformInt(140 - w)), y = 5 + static_cast<int>(rng.UniformInt(100 - h));
    const Box box{x + 1.0, y + 1.0, x + static_cast<double>(w), y + static_cast<double>(h)};
    ImageRecord r = CarRecord(Str("img", i), 150, 110, box, ".png");
    cv::Mat img = TestPhoto(150, 110, i < n ? box : Box{1, 1, 1, 1}, i);
    if (i < n) {
      cv::circle(img, {x + w / 5, y + h - 6}, 6, cv::Scalar(20, 20, 20), cv::FILLED);
      cv::circle(img, {x + 4 * w / 5, y + h - 6}, 6, cv::Scalar(20, 20, 20), cv::FILLED);
    } else {
      r.objects.clear();
    }
    std::vector<uchar> buf;
    cv::imencode(".png", img, buf);
    images[r.id] = std::string(buf.begin(), buf.end());
    recs.push_back(r);
  }
  WriteTinyVoc(root, "train", recs, images);
}

TEST(Determinism, TrainSameBytesForOneAndTwoThreads) {
  TempDir dir("det_train");
  DrawnCars(dir / "voc", 6);
  for (int t : {1, 2}) {
    const fs::path o = dir / Str("t", t);
    ExpectRan(RunViewaug({"train", "--voc", (dir / "voc").string(), "--set", "train", "--class", "car", "--components",
                          "1", "--parts", "2", "--root-iterations", "1", "--iterations", "1", "--mining-rounds", "1",
                          "--min-root-area", "1000", "--max-root-area", "2000", "--threads", std::to_string(t),
                          "--quiet", "--out", (o / "car.dpm").string()}));
  }
  ExpectSameFiles(dir / "t1", dir / "t2");
}

TEST(Determinism, AugmentSameBytesForOneAndTwoThreads) {
  TempDir dir("det_augment");
  std::vector<ImageRecord> recs;
  for (int i = 0; i < 3; ++i) recs.push_back(CarRecord(Str("img", i), 96, 72, {15.0 + i, 20, 70, 55}));
  WriteTinyVoc(dir / "voc", "train", recs);
  WriteAugmentManifest(dir / "m.json", dir / "voc", "train", dir / "unused", 3, 64);
  for (int t : {1, 2})
    ExpectRan(RunViewaug({"augment", (dir / "m.json").string(), "--threads", std::to_string(t), "-q", "--out",
                          (dir / Str("t", t)).string()}));
  ExpectSameFiles(dir / "t1", dir / "t2");
}

}  // namespace
}  // namespace viewaug::hardening
