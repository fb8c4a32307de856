// The pilot study of the paper's Table 1 (experiment/pilot.h): `viewaug experiment` with
// experiment.pilot on a tiny generated benchmark adds the rows Rendered and Resynthesized with
// real = 0 and synth = the side images, writes both pilot sets as VOC datasets whose boxes are
// the tight boxes of a fresh render of the aligned model, Rendered differs from the photo on the
// object, reruns and a from-scratch build with one thread give the same bytes. The experiment
// needs the Debian data packages (sweethome3d-furniture, blender-data, opencv-doc) and is
// skipped with a message without them.
// Also (no data needed): SynthesisInput::disocclude_object on an analytic sphere whose photo is
// a smooth random texture: the guided resynthesis at the photo's own view follows the photo
// pixel for pixel normally (correlation ~1) and not at all with the object disoccluded.
#include <sys/wait.h>
#include <unistd.h>

#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <filesystem>
#include <map>
#include <memory>
#include <string>

#include <gtest/gtest.h>
#include <nlohmann/json.hpp>
#include <opencv2/imgproc.hpp>

#include "augment/align/align.h"
#include "augment/mesh/import.h"
#include "augment/pipeline/augment.h"
#include "augment/render/gbuffer.h"
#include "augment/synth/synth.h"
#include "core/camera.h"
#include "core/error.h"
#include "core/io.h"
#include "core/parallel.h"
#include "core/rng.h"
#include "datasets_manifest/manifest.h"
#include "datasets_manifest/voc.h"
#include "experiment/pilot.h"
#include "tests/eval/eval_helpers.h"
#include "tests/testing/testutil.h"

namespace viewaug {
namespace {

namespace fs = std::filesystem;
using nlohmann::json;

using testutil::HaveSceneData;
using testutil::Shell;
using testutil::Snapshot;

class Pilot : public ::testing::Test {
 protected:
  static fs::path dir_;
  static int status_;
  static std::string log_;

  static void SetUpTestSuite() {
    if (!HaveSceneData()) return;
    dir_ = fs::temp_directory_path() / ("viewaug_pilot_test_" + std::to_string(getpid()));
    fs::remove_all(dir_);
    fs::create_directories(dir_);
    const json m = testing_eval::TinyExperimentManifest(dir_, /*seed=*/5, /*views=*/1, /*pilot=*/true);
    WriteFileAtomic(dir_ / "m.json", m.dump(2));
    status_ = Shell(Command(), &log_);
  }
  static void TearDownTestSuite() {
    if (!dir_.empty() && !std::getenv("VIEWAUG_KEEP_TEST_OUTPUT")) fs::remove_all(dir_);
  }
  static std::string Command() { return testing_eval::ExperimentCommand(dir_); }
  void SetUp() override {
    if (!HaveSceneData()) GTEST_SKIP() << "needs sweethome3d-furniture, blender-data and opencv-doc";
    ASSERT_EQ(status_, 0) << "viewaug experiment failed: " << Command() << "\n" << log_;
  }
  static fs::path Out() { return dir_ / "out"; }
};
fs::path Pilot::dir_;
int Pilot::status_ = -1;
std::string Pilot::log_;

TEST_F(Pilot, RowsHaveTheRightCounts) {
  const json r = json::parse(ReadFile(Out() / "results.json"));
  std::map<std::string, int> tests_per_row;
  for (const auto& row : r["rows"]) {
    const std::string train = row["train"];
    ++tests_per_row[train];
    if (train != "Rendered" && train != "Resynthesized") continue;
    EXPECT_EQ(row["real"], 0) << train;
    EXPECT_EQ(row["synth"], 3) << train;  // the 3 side images
    EXPECT_EQ(row["components"], 1);
    EXPECT_EQ(row["metric"], "voc07");
  }
  // Like every other row: each test set once per N and metric.
  EXPECT_EQ(tests_per_row["Rendered"], 2);
  EXPECT_EQ(tests_per_row["Resynthesized"], 2);
  EXPECT_EQ(tests_per_row["Side"], 2);
  const std::string md = ReadFile(Out() / "results.md");
  EXPECT_NE(md.find("| Rendered | 0/3 |"), std::string::npos) << md;
  EXPECT_NE(md.find("| Resynthesized | 0/3 |"), std::string::npos) << md;
  // The Table 1 section: Side, Rendered, Resynthesized in that order, no Side+synth.
  const size_t at = md.find("# Pilot study");
  ASSERT_NE(at, std::string::npos) << md;
  const std::string pilot = md.substr(at);
  const size_t side = pilot.find("| Side | 3/0 |"), ren = pilot.find("| Rendered |"), res = pilot.find("| Resynthesized |");
  ASSERT_NE(side, std::string::npos) << pilot;
  EXPECT_LT(side, ren);
  EXPECT_LT(ren, res);
  EXPECT_EQ(pilot.find("Side+synth"), std::string::npos) << pilot;
  EXPECT_TRUE(fs::exists(Out() / "models" / "car" / "Rendered_N1.dpm"));
  EXPECT_TRUE(fs::exists(Out() / "models" / "car" / "Resynthesized_N1.dpm"));
}

// Boxes against a fresh render of each aligned model (the augment run's alignment: no pilot/align
// folder is made when augment aligned every object), the instance masks against that render,
// and the image content against the photo.
TEST_F(Pilot, ImagesExistAndBoxesAreTightToTheRenderedMask) {
  EXPECT_FALSE(fs::exists(Out() / "pilot" / "align")) << "the augment run's alignments were not used";
  const VocDataset side = LoadVocDataset(dir_ / "bench", "train_side");
  ASSERT_EQ(side.images.size(), 3u);
  MeshCache cache;
  const std::string sets[] = {"Rendered", "Resynthesized"};
  for (const auto& set : sets) {
    const VocDataset ds = LoadVocDataset(Out() / "pilot" / set, "train");
    ASSERT_EQ(ds.images.size(), 3u) << set;
    for (size_t i = 0; i < ds.images.size(); ++i) {
      const ImageRecord& rec = ds.images[i];
      EXPECT_EQ(rec.id, side.images[i].id);
      const cv::Mat img = ReadImage(ds.ImagePath(rec));
      const cv::Mat photo = ReadImage(side.ImagePath(side.images[i]));
      ASSERT_EQ(img.size(), photo.size());
      const cv::Mat index = ReadIndexMask(ds.SegmentationPath(rec.id));
      ASSERT_EQ(rec.objects.size(), 1u);
      const Object& ob = rec.objects[0];
      const fs::path af = Out() / "augment" / "align" / (rec.id + "_0.json");
      const ObjectAlignment a = AlignmentFromJson(json::parse(ReadFile(af)), af.string());
      RenderScene scene(*cache.Get(a.shape));
      scene.SetTransforms(a.transforms);
      RenderOptions geo;
      geo.shade = false;
      geo.ao_samples = 0;
      const cv::Mat mask = Render(scene, a.camera, geo).mask;
      const cv::Rect rb = cv::boundingRect(mask);
      ASSERT_GT(rb.area(), 0);
      EXPECT_EQ(ob.box.xmin, rb.x + 1) << set << " " << rec.id;
      EXPECT_EQ(ob.box.ymin, rb.y + 1) << set << " " << rec.id;
      EXPECT_EQ(ob.box.xmax, rb.x + rb.width) << set << " " << rec.id;
      EXPECT_EQ(ob.box.ymax, rb.y + rb.height) << set << " " << rec.id;
      cv::Mat expect_index = cv::Mat::zeros(mask.size(), CV_8U);
      expect_index.setTo(1, mask);
      EXPECT_EQ(cv::countNonZero(index != expect_index), 0) << set << " " << rec.id;
      // The new object against the photo, inside the box.
      const cv::Rect box(rb);
      cv::Mat diff;
      cv::absdiff(img(box), photo(box), diff);
      const cv::Scalar md = cv::mean(diff);
      const double mean_diff = (md[0] + md[1] + md[2]) / 3;
      RecordProperty(set + "_" + rec.id + "_mean_abs_diff", std::to_string(mean_diff));
      if (set == "Rendered") {
        EXPECT_GT(mean_diff, 8.0) << rec.id << ": the render looks like the photo";
      }
      // Outside the box dilated by the inpainting margin and the soft edge, the photo is untouched
      // (up to JPEG re-encoding).
      const int d = std::max(3, static_cast<int>(0.02 * std::max(photo.cols, photo.rows))) + 8;
      cv::Mat far = cv::Mat::ones(photo.size(), CV_8U);
      far(cv::Rect(rb.x - d, rb.y - d, rb.width + 2 * d, rb.height + 2 * d) & cv::Rect(0, 0, photo.cols, photo.rows)) = 0;
      if (cv::countNonZero(far) > 0) {
        cv::absdiff(img, photo, diff);
        cv::Mat gray;
        cv::cvtColor(diff, gray, cv::COLOR_BGR2GRAY);
        EXPECT_LT(cv::mean(gray, far)[0], 3.0) << set << " " << rec.id;
      }
      if (i == 0) {
        fs::create_directories("/tmp/pilot-look");
        WriteImage(fs::path("/tmp/pilot-look") / (set + "_" + rec.id + ".png"), img);
        WriteImage(fs::path("/tmp/pilot-look") / ("photo_" + rec.id + ".png"), photo);
      }
    }
  }
}

TEST_F(Pilot, RerunAndFreshBuildAreByteIdentical) {
  const auto first = Snapshot(Out() / "pilot");
  const std::string results = ReadFile(Out() / "results.json");
  const std::string md = ReadFile(Out() / "results.md");
  std::string log;
  ASSERT_EQ(Shell(Command(), &log), 0) << log;
  EXPECT_EQ(Snapshot(Out() / "pilot"), first);
  EXPECT_EQ(ReadFile(Out() / "results.json"), results);
  EXPECT_EQ(ReadFile(Out() / "results.md"), md);
  // From scratch, one thread, into another folder, from the same augment alignments.
  const Manifest m = LoadManifest(dir_ / "m.json");
  const fs::path fresh = dir_ / "fresh";
  fs::remove_all(fresh);
  {
    ThreadScope one(1);
    PilotOptions po;
    po.quiet = true;
    const auto sets = BuildPilotSets(m, fresh, Out() / "augment", po);
    ASSERT_EQ(sets.size(), 2u);
    EXPECT_EQ(sets[0].name, "Rendered");
    EXPECT_EQ(sets[0].images, 3);
    EXPECT_EQ(sets[1].images, 3);
  }
  const auto second = Snapshot(fresh / "pilot");
  ASSERT_EQ(second.size(), first.size());
  for (const auto& [path, bytes] : first) {
    auto it = second.find(path);
    ASSERT_NE(it, second.end()) << path;
    EXPECT_TRUE(it->second == bytes) << path << " differs between runs";
  }
}

// An augment alignment of another aligner version is not taken: the pilot aligns that object
// itself (into pilot/align, with this version) and takes the others.
TEST_F(Pilot, AnAlignmentOfAnotherAlignerVersionIsAlignedAgain) {
  const Manifest m = LoadManifest(dir_ / "m.json");
  const fs::path aug = dir_ / "old_augment", out = dir_ / "old_version";
  fs::remove_all(aug);
  fs::remove_all(out);
  fs::create_directories(aug);
  fs::copy(Out() / "augment" / "align", aug / "align", fs::copy_options::recursive);
  std::vector<fs::path> files;
  for (const auto& e : fs::directory_iterator(aug / "align"))
    if (e.path().extension() == ".json") files.push_back(e.path());
  std::sort(files.begin(), files.end());
  ASSERT_GE(files.size(), 2u);
  json j = json::parse(ReadFile(files[0]));
  ASSERT_EQ(j.at("aligner_version"), kAlignerVersion);
  j["aligner_version"] = kAlignerVersion - 1;
  WriteFileAtomic(files[0], j.dump(2));
  PilotOptions po;
  po.quiet = true;
  BuildPilotSets(m, out, aug, po);
  const fs::path own = out / "pilot" / "align" / files[0].filename();
  ASSERT_TRUE(fs::exists(own));
  EXPECT_EQ(json::parse(ReadFile(own)).at("aligner_version"), kAlignerVersion);
  EXPECT_FALSE(fs::exists(out / "pilot" / "align" / files[1].filename()));
}

// ---- SynthesisInput::disocclude_object on an analytic scene (no data packages) ----

// UV sphere of radius 0.5 standing on z = 0, one grey material.
Mesh Sphere() {
  Mesh m = testutil::UvSphere();
  m.source = "sphere";
  m.material_ids.assign(m.triangles.size(), 0);
  m.materials.resize(1);
  m.materials[0].name = "grey";
  m.materials[0].kd = {0.5f, 0.5f, 0.5f};
  return m;
}

// Pearson correlation of the grey values of a and b over the pixels of `mask`.
double Correlation(const cv::Mat& a, const cv::Mat& b, const cv::Mat& mask) {
  cv::Mat ga, gb;
  cv::cvtColor(a, ga, cv::COLOR_BGR2GRAY);
  cv::cvtColor(b, gb, cv::COLOR_BGR2GRAY);
  double sa = 0, sb = 0, saa = 0, sbb = 0, sab = 0;
  int n = 0;
  for (int y = 0; y < a.rows; ++y)
    for (int x = 0; x < a.cols; ++x) {
      if (!mask.at<uint8_t>(y, x)) continue;
      const double u = ga.at<uint8_t>(y, x), v = gb.at<uint8_t>(y, x);
      sa += u, sb += v, saa += u * u, sbb += v * v, sab += u * v;
      ++n;
    }
  const double cov = sab / n - sa / n * sb / n, va = saa / n - sa / n * sa / n, vb = sbb / n - sb / n * sb / n;
  return cov / std::sqrt(std::max(1e-12, va * vb));
}

struct SelfScene {
  std::unique_ptr<RenderScene> scene;
  SynthesisInput in;
  cv::Mat mask;  // object pixels, 0/255
};

// The sphere seen from the side; the photo is uniform noise blurred by sigma 1.5 px (so
// neighbouring pixels are alike but pixels 6 px apart are nearly independent).
SelfScene MakeSelfScene() {
  SelfScene s;
  s.scene = std::make_unique<RenderScene>(Sphere());
  ViewParams v;
  v.azimuth = 90;
  v.elevation = 10;
  v.distance = 2.0;
  v.focal_mm = 50;
  const Camera cam = CameraFromView(v, Eigen::Vector3d(0, 0, 0.5), 128, 128);
  cv::Mat noise(128, 128, CV_32FC3);
  Rng rng(7);
  for (int y = 0; y < 128; ++y)
    for (int x = 0; x < 128; ++x)
      for (int c = 0; c < 3; ++c) noise.at<cv::Vec3f>(y, x)[c] = static_cast<float>(rng.Uniform(0.0, 255.0));
  cv::GaussianBlur(noise, noise, cv::Size(0, 0), 1.5);
  // Stretch the contrast back (blurring shrinks it) around mid grey: 3 (v - 127.5) + 127.5.
  noise.convertTo(s.in.photo, CV_8UC3, 3.0, 127.5 - 3.0 * 127.5);
  s.in.scene = s.scene.get();
  s.in.source = cam;
  s.in.target = cam;
  s.in.render.ao_samples = 0;
  RenderOptions geo;
  geo.shade = false;
  geo.ao_samples = 0;
  s.mask = Render(*s.scene, cam, geo).mask * 255;
  // Not the outermost ring of the object: grazing pixels are few and poorly sampled.
  cv::erode(s.mask, s.mask, cv::Mat(), cv::Point(-1, -1), 2);
  return s;
}

TEST(PilotSynthesis, GuidedSelfResynthesisCopiesNothingFromTheOwnLocation) {
  SelfScene s = MakeSelfScene();
  SynthesisOptions so;
  so.method = SynthesisMethod::kGuided;
  const SynthesisResult normal = Synthesize(s.in, so);
  s.in.disocclude_object = 0.1;
  const SynthesisResult self = Synthesize(s.in, so);
  const double c_normal = Correlation(normal.image, s.in.photo, s.mask);
  const double c_self = Correlation(self.image, s.in.photo, s.mask);
  RecordProperty("correlation_normal", std::to_string(c_normal));
  RecordProperty("correlation_disoccluded", std::to_string(c_self));
  std::printf("guided at its own view: correlation with the photo %.3f normally, %.3f disoccluded (0.1)\n", c_normal,
              c_self);
  EXPECT_GT(c_normal, 0.8);         // the exact correspondence dominates Eq. 1
  EXPECT_LT(std::abs(c_self), 0.25);  // no photo pixel within 0.1 of the own surface point
  EXPECT_EQ(cv::countNonZero(self.visible), 0);
  EXPECT_GT(cv::countNonZero(normal.visible), 0);
  EXPECT_EQ(cv::countNonZero(self.mask != normal.mask), 0);
  // Every object pixel still gets a colour (candidates outside the excluded disc exist).
  cv::Mat gray;
  cv::cvtColor(self.image, gray, cv::COLOR_BGR2GRAY);
  EXPECT_EQ(cv::countNonZero((gray == 0) & s.mask), 0);
}

TEST(PilotSynthesis, ReflectanceMapHoldsByConstructionAndProjectiveIsRejected) {
  SelfScene s = MakeSelfScene();
  SynthesisOptions so;
  so.method = SynthesisMethod::kReflectanceMap;
  const SynthesisResult plain = Synthesize(s.in, so);
  s.in.disocclude_object = 0.1;
  const SynthesisResult self = Synthesize(s.in, so);
  // No effect (colours are looked up by normal and material, never by location) ...
  EXPECT_EQ(cv::countNonZero(cv::Mat(plain.image != self.image).reshape(1)), 0);
  // ... and they do not follow the photo's texture.
  EXPECT_LT(std::abs(Correlation(self.image, s.in.photo, s.mask)), 0.25);
  so.method = SynthesisMethod::kProjective;
  EXPECT_THROW(Synthesize(s.in, so), InputError);
  so.method = SynthesisMethod::kProjectiveInpaint;
  EXPECT_THROW(Synthesize(s.in, so), InputError);
}

}  // namespace
}  // namespace viewaug
