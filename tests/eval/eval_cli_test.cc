// `viewaug eval` end to end on a small VOC dataset written by the test, and the harness on the
// viewbench-cars benchmark (skipped when absent).
#include <unistd.h>

#include <algorithm>
#include <filesystem>

#include <gtest/gtest.h>
#include <nlohmann/json.hpp>
#include <opencv2/imgcodecs.hpp>

#include "apps/viewaug/commands/commands.h"
#include "core/io.h"
#include "datasets_manifest/voc.h"
#include "eval/ap.h"
#include "eval/comp3.h"
#include "eval/subsets.h"

namespace viewaug::eval {
namespace {

Object Car(const Box& b, double elevation, bool difficult = false) {
  Object o;
  o.name = "car";
  o.box = b;
  o.difficult = difficult;
  ViewParams v;
  v.azimuth = 90;
  v.elevation = elevation;
  o.viewpoint = v;
  return o;
}

ImageRecord Image(const std::string& id, std::vector<Object> objects) {
  ImageRecord im;
  im.id = id;
  im.filename = id + ".jpg";
  im.width = 500;
  im.height = 375;
  im.objects = std::move(objects);
  return im;
}

// The worked example of ap_test.cc as a VOC dataset (AP 6/11 voc07, 13/24 voc10), with
// elevations: a and c at 40 degrees, b at 10.
class EvalCli : public ::testing::Test {
 protected:
  void SetUp() override {
    dir_ = fs::temp_directory_path() / ("viewaug_eval_cli_test_" + std::to_string(::getpid()));
    const std::vector<ImageRecord> images = {
        Image("a", {Car({1, 1, 100, 100}, 40), Car({201, 1, 300, 100}, 40)}),
        Image("b", {Car({1, 1, 50, 50}, 10), Car({101, 101, 150, 150}, 10, true)}),
        Image("c", {Car({11, 11, 60, 60}, 40)}),
        Image("d", {}),
    };
    WriteVocDataset(dir_ / "voc", "test", images, {"car"});
    WriteComp3(dir_ / "dets.txt",
               {{"c", 0.60, {11, 11, 60, 60}},
                {"a", 0.80, {1, 1, 100, 100}},
                {"zzz", 0.99, {1, 1, 100, 100}},
                {"b", 0.85, {2, 2, 50, 50}},
                {"a", 0.50, {251, 1, 350, 100}},
                {"d", 0.90, {1, 1, 50, 50}},
                {"c", 0.70, {100, 100, 150, 150}},
                {"b", 0.78, {101, 101, 150, 150}},
                {"a", 0.95, {1, 1, 100, 100}}});
  }
  void TearDown() override { fs::remove_all(dir_); }

  // Runs `viewaug eval` in-process; returns its exit code, stdout in *out.
  int Run(std::vector<std::string> extra, std::string* out) {
    std::vector<std::string> args = {"--voc", (dir_ / "voc").string(), "--set", "test",
                                     "--class", "car", "--dets", (dir_ / "dets.txt").string(),
                                     "--quiet"};
    args.insert(args.end(), extra.begin(), extra.end());
    testing::internal::CaptureStdout();
    const int rc = cli::RunEval(args);
    *out = testing::internal::GetCapturedStdout();
    return rc;
  }

  fs::path dir_;
};

TEST_F(EvalCli, PrintsApForBothMetrics) {
  std::string out;
  ASSERT_EQ(Run({}, &out), 0);
  EXPECT_EQ(out.rfind("AP 0.545455  (voc07, car, test: 4 positives, 1 difficult, 8 detections, 1 skipped", 0), 0u) << out;
  ASSERT_EQ(Run({"--metric", "voc10"}, &out), 0);
  EXPECT_EQ(out.rfind("AP 0.541667  (voc10", 0), 0u) << out;
  ASSERT_EQ(Run({"--normalized", "8"}, &out), 0);
  EXPECT_NE(out.find("AP_N 0.612121"), std::string::npos) << out;  // 101/165
  // All cars face azimuth 90: bin 1 of 4 holds every positive image, bin 0 none.
  ASSERT_EQ(Run({"--azimuth-bins", "4"}, &out), 0);
  EXPECT_NE(out.find("\nazimuth bin 1/4 (90 +- 45 deg): AP 0.545455  (4 positives, 8 detections)"),
            std::string::npos) << out;
  EXPECT_NE(out.find("\nazimuth bin 0/4 (0 +- 45 deg): AP nan  (0 positives"), std::string::npos) << out;
}

TEST_F(EvalCli, JsonHasApCurvesAndCounts) {
  std::string out;
  ASSERT_EQ(Run({"--json"}, &out), 0);
  const nlohmann::json j = nlohmann::json::parse(out);
  EXPECT_DOUBLE_EQ(j["ap"].get<double>(), 6.0 / 11.0);
  EXPECT_EQ(j["metric"], "voc07");
  EXPECT_EQ(j["n_positives"], 4);
  EXPECT_EQ(j["n_detections"], 8);
  EXPECT_EQ(j["n_unknown_image"], 1);
  EXPECT_EQ(j["tp"], (std::vector<int>{1, 1, 2, 2, 2, 2, 3, 3}));
  EXPECT_EQ(j["fp"], (std::vector<int>{0, 1, 1, 2, 2, 3, 3, 4}));
  EXPECT_EQ(j["recall"].size(), 8u);
  EXPECT_DOUBLE_EQ(j["precision"][2].get<double>(), 2.0 / 3.0);
  EXPECT_EQ(j["outcome"][4], "difficult");
  EXPECT_DOUBLE_EQ(j["score"][0].get<double>(), 0.95);
}

TEST_F(EvalCli, ElevationSubsetAzimuthBinsAndPlot) {
  std::string out;
  const fs::path png = dir_ / "pr.png";
  ASSERT_EQ(Run({"--elevation-min", "30", "--json", "--azimuth-bins", "4", "--plot", png.string()}, &out), 0);
  const nlohmann::json j = nlohmann::json::parse(out);
  // Images a, c (elevation 40) and d (no car); b dropped. Ranked on a, c, d:
  // TP FP dup FP TP FP, 3 positives -> 11-point (4 * 1 + 3 * 0.4) / 11.
  EXPECT_DOUBLE_EQ(j["ap"].get<double>(), 5.2 / 11.0);
  EXPECT_EQ(j["n_positives"], 3);
  EXPECT_EQ(j["subset"]["images_dropped"], 1);
  EXPECT_EQ(j["subset"]["filter"]["elevation_min"], 30.0);
  EXPECT_TRUE(j["subset"]["filter"]["elevation_max"].is_null());
  ASSERT_EQ(j["azimuth_bins"].size(), 4u);
  // Every car has azimuth 90: bin 1 equals the subset, the other bins have no positives.
  EXPECT_DOUBLE_EQ(j["azimuth_bins"][1]["result"]["ap"].get<double>(), 5.2 / 11.0);
  EXPECT_TRUE(j["azimuth_bins"][0]["result"]["ap"].is_null());
  const cv::Mat img = cv::imread(png.string());
  EXPECT_EQ(img.cols, 800);
  EXPECT_EQ(img.rows, 600);
  // The objects rule keeps b, its car B1 (elevation 10) ignored: its detection (.85) is no FP,
  // so the ranking and AP stay the image rule's.
  ASSERT_EQ(Run({"--elevation-min", "30", "--subset-rule", "objects", "--json"}, &out), 0);
  const nlohmann::json k = nlohmann::json::parse(out);
  EXPECT_DOUBLE_EQ(k["ap"].get<double>(), 5.2 / 11.0);
  EXPECT_EQ(k["n_positives"], 3);
  EXPECT_EQ(k["subset"]["images_dropped"], 0);
  EXPECT_EQ(k["subset"]["objects_ignored"], 1);
  EXPECT_EQ(k["subset"]["filter"]["rule"], "objects");
  EXPECT_EQ(k["outcome"][2], "difficult");  // b's .85 on B1
  EXPECT_EQ(Run({"--elevation-min", "30", "--subset-rule", "object"}, &out), 2);  // usage
  ASSERT_EQ(Run({"--elevation-max", "30"}, &out), 0);
  // b only (+ d): TP on B1 after the FP on d; the difficult box is ignored: AP 0.5.
  EXPECT_EQ(out.rfind("AP 0.500000", 0), 0u) << out;
}

TEST_F(EvalCli, BadInputExitCodes) {
  std::string out;
  EXPECT_EQ(Run({"--metric", "coco"}, &out), 2);  // invalid usage: exit 2 (README)
  EXPECT_EQ(Run({"--elevation-min", "30", "--elevation-max", "10"}, &out), 2);
  EXPECT_EQ(Run({"--error-on-unknown-image"}, &out), 1);  // "zzz" is not in the set
  EXPECT_EQ(Run({"--no-such-option"}, &out), 2);
  EXPECT_EQ(Run({"-v"}, &out), 2);  // --quiet (Run's) and --verbose contradict each other
  WriteFileAtomic(dir_ / "dets.txt", "a 0.5 1 1 2\n");
  EXPECT_EQ(Run({}, &out), 1);
  testing::internal::CaptureStdout();
  EXPECT_EQ(cli::RunEval({"--help"}), 0);
  EXPECT_NE(testing::internal::GetCapturedStdout().find("--elevation-min"), std::string::npos);
}

TEST(EvalBenchmark, RareSubsetMatchesTheBenchmarkSetsAndPerfectDetectionsScoreOne) {
  const fs::path root = fs::path(VIEWAUG_SHARED_DIR) / "benchmarks" / "viewbench-cars";
  if (!fs::exists(root / "ImageSets" / "Main" / "test.txt")) GTEST_SKIP() << "no " << root;
  const VocDataset test = LoadVocDataset(root, "test");
  auto sorted_ids = [](std::vector<std::string> ids) {
    std::sort(ids.begin(), ids.end());
    return ids;
  };
  auto subset_ids = [&](const ViewpointFilter& f) {
    std::vector<std::string> ids;
    for (const ImageRecord& im : ViewpointSubset(test.images, "car", f)) ids.push_back(im.id);
    return sorted_ids(ids);
  };
  ViewpointFilter rare, common;
  rare.elevation_min = 30;
  common.elevation_max = 30;
  EXPECT_EQ(subset_ids(rare), sorted_ids(ReadImageSet(root, "test_rare")));
  EXPECT_EQ(subset_ids(common), sorted_ids(ReadImageSet(root, "test_common")));
  EXPECT_EQ(subset_ids(ViewpointFilter{}), sorted_ids(ReadImageSet(root, "test")));

  // Ground truth as detections (non-difficult cars) plus one FP per negative below them.
  std::vector<Detection> dets;
  int positives = 0;
  for (const ImageRecord& im : test.images) {
    for (const Object& o : im.objects)
      if (o.name == "car" && !o.difficult) {
        dets.push_back({im.id, 1.0, o.box});
        ++positives;
      }
    if (im.objects.empty()) dets.push_back({im.id, 0.5, Box{1, 1, 50, 50}});
  }
  for (ApMetric m : {ApMetric::kVoc07, ApMetric::kVoc10}) {
    ApOptions o;
    o.metric = m;
    const ApResult r = EvaluateDetections(GroundTruthForClass(test.images, "car"), dets, o);
    EXPECT_EQ(r.n_positives, positives);
    EXPECT_GT(r.n_positives, 0);
    EXPECT_DOUBLE_EQ(r.ap, 1.0) << ApMetricName(m);
    EXPECT_EQ(r.n_unknown_image, 0);
  }
}

}  // namespace
}  // namespace viewaug::eval
