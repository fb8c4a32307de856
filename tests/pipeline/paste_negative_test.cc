// composite.mode "paste-negative": each synthesized view is pasted over a crop of a negative
// image picked by the view's seed. Checked against independently computed ground truth: the
// box against a fresh full-resolution render of the model at the annotated viewpoint, the
// pixels away from the object against the best-matching crop of the named negative, found by
// template matching over the documented scale range (not by calling NegativeBackground).
#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <map>
#include <set>

#include <nlohmann/json.hpp>
#include <opencv2/imgproc.hpp>

#include "augment/mesh/import.h"
#include "augment/pipeline/augment.h"
#include "augment/render/gbuffer.h"
#include "augment/render/scene.h"
#include "core/error.h"
#include "core/io.h"
#include "core/log.h"
#include "core/parallel.h"
#include "core/rng.h"
#include "datasets_manifest/voc.h"
#include "tests/pipeline/pipeline_helpers.h"

namespace viewaug {
namespace {

using testing_pipeline::HaveData;
using testing_pipeline::Snapshot;
using testing_pipeline::SnapshotDiff;

class PasteNegativeTest : public ::testing::Test {
 protected:
  static void SetUpTestSuite() {
    if (!HaveData()) return;
    SetLogLevel(LogLevel::kWarning);
    root_ = fs::temp_directory_path() / Str("viewaug_pastenegative_", ::getpid());
    fs::remove_all(root_);
    fs::create_directories(root_);
    nlohmann::json m = testing_pipeline::TinyManifest(root_, 3, 3);
    m["sets"]["negatives"] = {"train_neg"};
    m["composite"] = {{"mode", "paste-negative"}, {"soft_edge_px", 1.5}};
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
  static AugmentSummary Run(const std::string& out, int threads) {
    ThreadScope scope(threads);
    AugmentRunOptions o;
    o.quiet = true;
    return RunAugmentation(Load(out), o);
  }
  static fs::path root_;
};
fs::path PasteNegativeTest::root_;

// The w x h crop (at any offset) of `negative` scaled by s in [s0, 1.4 s0], s0 the smallest
// scale covering w x h (augment.h's contract for paste-negative), that best matches `image`
// where `where` is set: template matching (squared difference) over 41 scales, then 41 finer
// ones around the best. rms: per-channel RMS difference there.
struct Crop {
  cv::Mat image;
  double rms = 1e300;
};
Crop CropAt(const cv::Mat& negative, double s, const cv::Mat& image, const cv::Mat& where) {
  const int w = image.cols, h = image.rows;
  const cv::Size size(std::max(w, static_cast<int>(std::lround(negative.cols * s))),
                      std::max(h, static_cast<int>(std::lround(negative.rows * s))));
  cv::Mat big;
  cv::resize(negative, big, size, 0, 0, s < 1 ? cv::INTER_AREA : cv::INTER_LINEAR);
  cv::Mat fb, fi, fw, score;
  big.convertTo(fb, CV_32F);
  image.convertTo(fi, CV_32F);
  where.convertTo(fw, CV_32F, 1.0 / 255);
  cv::matchTemplate(fb, fi, score, cv::TM_SQDIFF, fw);
  double lo = 0;
  cv::Point at;
  cv::minMaxLoc(score, &lo, nullptr, &at);
  Crop c;
  c.image = big(cv::Rect(at.x, at.y, w, h)).clone();
  c.rms = std::sqrt(std::max(0.0, lo) / (3.0 * cv::countNonZero(where)));
  return c;
}
Crop BestCrop(const cv::Mat& negative, const cv::Mat& image, const cv::Mat& where) {
  const double s0 = std::max(static_cast<double>(image.cols) / negative.cols,
                             static_cast<double>(image.rows) / negative.rows);
  Crop best;
  double best_s = s0;
  for (int k = 0; k <= 40; ++k) {
    const double s = s0 * (1 + 0.4 * k / 40);
    Crop c = CropAt(negative, s, image, where);
    if (c.rms < best.rms) best = std::move(c), best_s = s;
  }
  const double step = s0 * 0.4 / 40;
  for (int k = -20; k <= 20; ++k) {
    const double s = std::clamp(best_s + step * k / 20, s0, 1.4 * s0);
    Crop c = CropAt(negative, s, image, where);
    if (c.rms < best.rms) best = std::move(c);
  }
  return best;
}

double MeanAbsDiff(const cv::Mat& a, const cv::Mat& b, const cv::Mat& where) {
  cv::Mat d;
  cv::absdiff(a, b, d);
  const cv::Scalar m = cv::mean(d, where);
  return (m[0] + m[1] + m[2]) / 3;
}

TEST_F(PasteNegativeTest, PastesTheViewOverANegativeWithABoxTightToItsMask) {
  const AugmentSummary s = Run("one", 1);
  ASSERT_EQ(s.skipped, 0) << (s.problems.empty() ? "" : s.problems[0]);
  ASSERT_EQ(s.views_written, 9);
  const fs::path out = root_ / "one";
  const VocDataset negs = LoadVocDataset(root_ / "bench", "train_neg");
  ASSERT_EQ(negs.images.size(), 3u);
  const VocDataset synth = LoadVocDataset(out, "synth", {.read = {}, .check_images = true});
  ASSERT_EQ(synth.images.size(), 9u);
  MeshCache meshes;
  std::set<std::string> used;
  for (const auto& r : synth.images) {
    SCOPED_TRACE(r.id);
    const nlohmann::json p = nlohmann::json::parse(ReadFile(out / "provenance" / (r.id + ".json")));
    EXPECT_EQ(p.at("composite"), "paste-negative");
    ASSERT_TRUE(p.contains("background"));
    EXPECT_EQ(p["background"].at("dataset"), "tiny");
    const std::string neg_id = p["background"].at("image");
    used.insert(neg_id);

    // The object's mask at the annotated viewpoint, rendered afresh at full resolution.
    ASSERT_EQ(r.objects.size(), 1u);
    const Object& o = r.objects[0];
    ASSERT_TRUE(o.viewpoint.has_value());
    const std::string src = p.at("source_image");
    const ObjectAlignment a = AlignmentFromJson(
        nlohmann::json::parse(ReadFile(out / "align" / Str(src, "_", p.at("object").get<int>(), ".json"))), "align");
    RenderScene scene(*meshes.Get(a.shape));
    scene.SetTransforms(a.transforms);
    RenderOptions geo;
    geo.shade = false;
    geo.ao_samples = 0;
    const GBuffer g = Render(scene, CameraFromView(*o.viewpoint, a.target, r.width, r.height), geo);
    const cv::Rect mb = cv::boundingRect(g.mask);
    ASSERT_GT(mb.area(), 50);
    // VOC boxes are 1-based inclusive.
    EXPECT_NEAR(o.box.xmin, mb.x + 1, 1.0);
    EXPECT_NEAR(o.box.ymin, mb.y + 1, 1.0);
    EXPECT_NEAR(o.box.xmax, mb.x + mb.width, 1.0);
    EXPECT_NEAR(o.box.ymax, mb.y + mb.height, 1.0);
    EXPECT_FALSE(o.truncated);

    // Away from the object (the box grown by 3 sigma of the soft edge + 2 px) the image is a
    // crop of the named negative scaled as documented, up to JPEG error; on the object it is
    // not. The crop is found by search, not recomputed by the code under test.
    const cv::Mat image = ReadImage(out / "JPEGImages" / r.filename);
    cv::Mat far(image.size(), CV_8U, cv::Scalar(255));
    const int grow = 7;
    const cv::Rect near_box = cv::Rect(mb.x - grow, mb.y - grow, mb.width + 2 * grow, mb.height + 2 * grow) &
                              cv::Rect(0, 0, image.cols, image.rows);
    far(near_box).setTo(0);
    std::map<std::string, Crop> best;
    for (const auto& neg : negs.images) best[neg.id] = BestCrop(ReadImage(negs.ImagePath(neg)), image, far);
    ASSERT_TRUE(best.count(neg_id)) << neg_id << " is not a negative of the set";
    const cv::Mat bg = best[neg_id].image;
    for (const auto& [id, c] : best)
      if (id != neg_id && c.rms < 50) {  // identical negatives would match equally: not the case here
        EXPECT_GT(c.rms, 3 * best[neg_id].rms) << "negative " << id << " matches as well as the named " << neg_id;
      }
    cv::Mat inner;
    cv::erode(g.mask * 255, inner, cv::getStructuringElement(cv::MORPH_ELLIPSE, cv::Size(7, 7)));
    ASSERT_GT(cv::countNonZero(far), 1000);
    ASSERT_GT(cv::countNonZero(inner), 30);
    const double d_far = MeanAbsDiff(image, bg, far), d_inner = MeanAbsDiff(image, bg, inner);
    std::printf("%s: |image - negative crop| %.2f away from the object, %.1f on it\n", r.id.c_str(), d_far, d_inner);
    EXPECT_LT(d_far, 3.0) << "the background is not the negative crop";
    EXPECT_GT(d_inner, 10.0) << "nothing was pasted over the object's pixels";
  }
  // Nine seeds over three negatives: more than one is used (a fixed fact of these seeds).
  EXPECT_GE(used.size(), 2u);
}

TEST_F(PasteNegativeTest, SameBytesForAnyThreadCountAndRerun) {
  Run("t1", 1);
  Run("t2", 2);
  const auto a = Snapshot(root_ / "t1");
  const auto b = Snapshot(root_ / "t2");
  EXPECT_EQ(SnapshotDiff(a, b), "");
  // A rerun after losing an item rewrites it with the same negative and crop.
  fs::remove(root_ / "t2" / "provenance" / "000001_o0_v02.json");
  fs::remove(root_ / "t2" / "JPEGImages" / "000001_o0_v02.jpg");
  const AugmentSummary s = Run("t2", 2);
  EXPECT_EQ(s.views_written, 1);
  EXPECT_EQ(SnapshotDiff(a, Snapshot(root_ / "t2")), "");
}

TEST_F(PasteNegativeTest, NeedsNegativeSets) {
  Manifest m = Load("none");
  m.negative_sets.clear();
  AugmentRunOptions o;
  o.quiet = true;
  try {
    RunAugmentation(m, o);
    FAIL() << "paste-negative without sets.negatives ran";
  } catch (const InputError& e) {
    EXPECT_NE(std::string(e.what()).find("sets.negatives"), std::string::npos) << e.what();
  }
}

TEST(NegativeBackground, CoversTheSizeAndIsAFunctionOfTheRngState) {
  // A horizontal ramp: any scaled crop of it is still increasing along x.
  cv::Mat ramp(60, 80, CV_8UC3);
  for (int y = 0; y < ramp.rows; ++y)
    for (int x = 0; x < ramp.cols; ++x) ramp.at<cv::Vec3b>(y, x) = cv::Vec3b(3 * x, 3 * x, 3 * x);
  const fs::path path = fs::temp_directory_path() / Str("viewaug_ramp_", ::getpid(), ".png");
  WriteImage(path, ramp);
  for (uint64_t seed = 0; seed < 20; ++seed) {
    Rng r1(seed), r2(seed);
    const cv::Mat a = NegativeBackground(path, 100, 40, r1);
    const cv::Mat b = NegativeBackground(path, 100, 40, r2);
    ASSERT_EQ(a.size(), cv::Size(100, 40));
    ASSERT_EQ(a.type(), CV_8UC3);
    EXPECT_EQ(cv::norm(a, b, cv::NORM_INF), 0.0);
    for (int x = 1; x < a.cols; ++x) EXPECT_GE(a.at<cv::Vec3b>(20, x)[0], a.at<cv::Vec3b>(20, x - 1)[0]);
    // Scaled by s in [1.25, 1.25 * 1.4] (100 / 80 covers the width): the 100 columns of the crop
    // span 100 / s in [57, 80] source columns of slope 3 (a few levels of interpolation slack).
    const int span = a.at<cv::Vec3b>(20, 99)[0] - a.at<cv::Vec3b>(20, 0)[0];
    EXPECT_GE(span, 3 * 100 / 1.75 - 9);
    EXPECT_LE(span, 3 * 80 + 3);
  }
  fs::remove(path);
  EXPECT_THROW({
    Rng r(1);
    NegativeBackground(fs::temp_directory_path() / "viewaug_no_such_negative.jpg", 10, 10, r);
  }, InputError);
}

}  // namespace
}  // namespace viewaug
