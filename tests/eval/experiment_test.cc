// `viewaug experiment` end to end on a tiny generated benchmark: results.json / results.md /
// report.html are consistent with the rows run, a rerun reuses every finished stage and gives
// the same bytes, and the report opens in headless Chromium with every image and table there.
// Needs the Debian data packages (sweethome3d-furniture, blender-data, opencv-doc): skipped
// with a message when they are absent. The browser check needs Debian's chromium (installed by
// scripts/test.sh); skipped with a message when it is absent.
#include <array>
#include <cmath>
#include <cstdio>
#include <map>
#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <regex>
#include <set>
#include <string>

#include <gtest/gtest.h>
#include <nlohmann/json.hpp>
#include <opencv2/core.hpp>
#include <opencv2/imgcodecs.hpp>
#include <opencv2/imgproc.hpp>

#include "core/io.h"
#include "datasets_manifest/voc.h"
#include "tests/eval/eval_helpers.h"
#include "tests/testing/testutil.h"

namespace viewaug {
namespace {

namespace fs = std::filesystem;
using nlohmann::json;

using testutil::HaveSceneData;
using testutil::Shell;

class Experiment : public ::testing::Test {
 protected:
  static fs::path dir_;
  static std::string first_results_;
  static int status_;

  static void SetUpTestSuite() {
    if (!HaveSceneData()) return;
    dir_ = fs::temp_directory_path() / ("viewaug_experiment_test_" + std::to_string(getpid()));
    fs::remove_all(dir_);
    fs::create_directories(dir_);
    const json m = testing_eval::TinyExperimentManifest(dir_, /*seed=*/3, /*views=*/2, /*pilot=*/false);
    WriteFileAtomic(dir_ / "m.json", m.dump(2));
    status_ = Shell(Experiment::Command());
    if (status_ == 0) first_results_ = ReadFile(dir_ / "out" / "results.json");
  }
  static void TearDownTestSuite() {
    if (!dir_.empty() && !std::getenv("VIEWAUG_KEEP_TEST_OUTPUT")) fs::remove_all(dir_);
  }
  static std::string Command() { return testing_eval::ExperimentCommand(dir_); }
  void SetUp() override {
    if (!HaveSceneData()) GTEST_SKIP() << "needs sweethome3d-furniture, blender-data and opencv-doc";
    ASSERT_EQ(status_, 0) << "viewaug experiment failed: " << Command();
  }
};
fs::path Experiment::dir_;
std::string Experiment::first_results_;
int Experiment::status_ = -1;

TEST_F(Experiment, ResultsHoldEveryRowTestAndCount) {
  const json r = json::parse(first_results_);
  ASSERT_TRUE(r.contains("rows"));
  std::set<std::string> seen;
  for (const auto& row : r["rows"]) {
    const std::string train = row["train"];
    seen.insert(train + "/" + row["test"].get<std::string>());
    EXPECT_EQ(row["components"], 1);
    EXPECT_EQ(row["metric"], "voc07");
    EXPECT_EQ(row["real"], 3) << train;
    // Side has no synthetic views; Side+synth has 2 views of each of the 3 side cars.
    EXPECT_EQ(row["synth"], train == "Side" ? 0 : 6) << train;
  }
  EXPECT_EQ(seen, (std::set<std::string>{"Side/test", "Side/test_rare", "Side+synth/test", "Side+synth/test_rare"}));
  const std::string md = ReadFile(dir_ / "out" / "results.md");
  EXPECT_NE(md.find("| Side+synth | 3/6 |"), std::string::npos) << md;
  EXPECT_NE(md.find("| Side | 3/0 |"), std::string::npos) << md;
}

// VOC2007 11-point AP written out here from the devkit's VOCevaldet (greedy matching by score,
// overlap > 0.5 with the +1 box convention, difficult objects neither true nor false positives),
// independently of eval/ap.cc, to check each results.json cell against the stored detections.
double ReferenceVoc07Ap(const std::vector<ImageRecord>& images, const std::string& cls, std::vector<std::array<std::string, 6>> dets) {
  std::map<std::string, std::vector<std::pair<Box, bool>>> gt;  // id -> (box, difficult)
  std::map<std::string, std::vector<bool>> used;
  int npos = 0;
  for (const auto& r : images)
    for (const auto& o : r.objects)
      if (o.name == cls) {
        gt[r.id].push_back({o.box, o.difficult});
        used[r.id].push_back(false);
        npos += !o.difficult;
      }
  std::set<std::string> ids;
  for (const auto& r : images) ids.insert(r.id);
  std::vector<std::pair<double, std::array<double, 5>>> d;  // score, (image index, box)
  std::vector<std::string> names;
  for (const auto& x : dets) {
    if (!ids.count(x[0])) continue;
    names.push_back(x[0]);
    d.push_back({std::stod(x[1]), {static_cast<double>(names.size() - 1), std::stod(x[2]), std::stod(x[3]),
                                   std::stod(x[4]), std::stod(x[5])}});
  }
  std::stable_sort(d.begin(), d.end(), [](const auto& a, const auto& b) { return a.first > b.first; });
  std::vector<double> tp, fp;
  for (const auto& [score, v] : d) {
    const std::string& id = names[static_cast<size_t>(v[0])];
    double best = -1;
    int jmax = -1;
    auto& g = gt[id];
    for (size_t j = 0; j < g.size(); ++j) {
      const Box& b = g[j].first;
      const double iw = std::min(v[3], b.xmax) - std::max(v[1], b.xmin) + 1;
      const double ih = std::min(v[4], b.ymax) - std::max(v[2], b.ymin) + 1;
      if (iw <= 0 || ih <= 0) continue;
      const double ua = (v[3] - v[1] + 1) * (v[4] - v[2] + 1) + b.Area() - iw * ih;
      if (iw * ih / ua > best) best = iw * ih / ua, jmax = static_cast<int>(j);
    }
    if (best > 0.5) {
      if (g[jmax].second) continue;  // difficult: ignored
      if (!used[id][jmax]) {
        used[id][jmax] = true;
        tp.push_back(1), fp.push_back(0);
      } else {
        tp.push_back(0), fp.push_back(1);
      }
    } else {
      tp.push_back(0), fp.push_back(1);
    }
  }
  if (npos == 0) return std::nan("");
  double ap = 0, ctp = 0, cfp = 0;
  std::vector<double> rec, prec;
  for (size_t i = 0; i < tp.size(); ++i) {
    ctp += tp[i], cfp += fp[i];
    rec.push_back(ctp / npos);
    prec.push_back(ctp / (ctp + cfp));
  }
  for (int k = 0; k <= 10; ++k) {
    double p = 0;
    for (size_t i = 0; i < rec.size(); ++i)
      if (rec[i] >= k / 10.0) p = std::max(p, prec[i]);
    ap += p / 11;
  }
  return ap;
}

TEST_F(Experiment, EveryApMatchesAReferenceEvaluationOfItsDetections) {
  const json r = json::parse(first_results_);
  int checked = 0;
  for (const auto& row : r["rows"]) {
    EXPECT_EQ(row["class"], "car");
    const std::string train = row["train"], test = row["test"];
    std::string slug;
    for (char c : train) slug += std::isalnum(static_cast<unsigned char>(c)) ? c : '_';
    std::ifstream in(dir_ / "out" / "detections" / "car" / (slug + "_N1.txt"));
    ASSERT_TRUE(in.good()) << train;
    std::vector<std::array<std::string, 6>> dets;
    std::array<std::string, 6> x;
    while (in >> x[0] >> x[1] >> x[2] >> x[3] >> x[4] >> x[5]) dets.push_back(x);
    const double ref = ReferenceVoc07Ap(LoadVocDataset(dir_ / "bench", test).images, "car", dets);
    if (row["ap"].is_null()) {
      EXPECT_TRUE(std::isnan(ref)) << train << " " << test;
    } else {
      EXPECT_NEAR(row["ap"].get<double>(), ref, 1e-9) << train << " " << test;
    }
    ++checked;
  }
  EXPECT_EQ(checked, 4);
}

TEST_F(Experiment, ReportImagesExist) {
  const std::string html = ReadFile(dir_ / "out" / "report.html");
  const std::regex img("<img src=\"([^\"]+)\"");
  int count = 0;
  for (auto it = std::sregex_iterator(html.begin(), html.end(), img); it != std::sregex_iterator(); ++it) {
    ++count;
    EXPECT_TRUE(fs::exists(dir_ / "out" / (*it)[1].str())) << (*it)[1].str();
  }
  // PR curves for 2 test sets, 2 viewpoint histograms, the gallery.
  EXPECT_GE(count, 5);
}

// The gallery has one sheet row per source photo (3 side images): the photo, then its 2 views
// (thumbnails 200 px wide, 240x180 images -> 150 px tall, 2 px gaps).
TEST_F(Experiment, GalleryShowsSourcePhotosBesideTheirViews) {
  const cv::Mat g = ReadImage(dir_ / "out" / "gallery.png");
  EXPECT_EQ(g.cols, 3 * 202);
  EXPECT_EQ(g.rows, 3 * 152);
  // The first column is the photo itself: its thumbnail equals a resize of the source image.
  const VocDataset side = LoadVocDataset(dir_ / "bench", "train_side");
  ASSERT_FALSE(side.images.empty());
  const cv::Mat photo = ReadImage(side.ImagePath(side.images[0]));
  cv::Mat thumb;
  cv::resize(photo, thumb, cv::Size(200, 150), 0, 0, cv::INTER_AREA);
  const cv::Rect inside(20, 20, 160, 110);  // away from the drawn box and labels
  const double d_photo = cv::norm(g(inside), thumb(inside), cv::NORM_L1) / inside.area();
  const double d_view = cv::norm(g(inside + cv::Point(202, 0)), thumb(inside), cv::NORM_L1) / inside.area();
  EXPECT_LT(d_photo, 15.0);
  EXPECT_GT(d_view, d_photo);
}

TEST_F(Experiment, RerunReusesStagesAndGivesTheSameResults) {
  const fs::path model = dir_ / "out" / "models" / "car" / "Side_synth_N1.dpm";
  ASSERT_TRUE(fs::exists(model));
  const auto before = fs::last_write_time(model);
  std::string log;
  ASSERT_EQ(Shell(Command(), &log), 0) << log;
  EXPECT_EQ(fs::last_write_time(model), before);
  EXPECT_EQ(ReadFile(dir_ / "out" / "results.json"), first_results_);
  // timing.json of the rerun: both rows' training and detection, reused; augment and the total timed.
  const json timing = json::parse(ReadFile(dir_ / "out" / "timing.json"));
  std::map<std::string, int> reused, stages;
  for (const auto& st : timing.at("stages")) {
    stages[st.at("stage").get<std::string>()]++;
    EXPECT_GE(st.at("wall_s").get<double>(), 0.0);
    EXPECT_GE(st.at("cpu_s").get<double>(), 0.0);
    if (st.contains("reused") && st.at("reused").get<bool>()) reused[st.at("stage").get<std::string>()]++;
  }
  EXPECT_EQ(stages["augment"], 1);
  EXPECT_EQ(stages["total"], 1);
  EXPECT_EQ(stages["train"], 2);
  EXPECT_EQ(reused["train"], 2);
  EXPECT_EQ(reused["detect"], 2);
  EXPECT_EQ(stages["evaluate"], 2);
}

// The fast detection paths of the manifest's "detection" section: the models are reused, every
// detection pass is redone with the cascade calibrated on the model's own positives (timing.json
// says so), and going back to the exact detector gives the first run's results again.
TEST_F(Experiment, CascadeDetectionReusesModelsAndGoesBackToExact) {
  const fs::path mf = dir_ / "m.json";
  const std::string original = ReadFile(mf);
  json m = json::parse(original);
  m["detection"] = {{"interval", 3}, {"cascade", true}, {"cascade_quantile", 0.05}};
  WriteFileAtomic(mf, m.dump(2));
  std::string log;
  const int rc = Shell(Command(), &log);
  WriteFileAtomic(mf, original);
  ASSERT_EQ(rc, 0) << log;
  const json timing = json::parse(ReadFile(dir_ / "out" / "timing.json"));
  int trained = 0, detected = 0;
  for (const auto& st : timing.at("stages")) {
    const std::string stage = st.at("stage").get<std::string>();
    if (stage == "train") trained += st.at("reused").get<bool>() ? 0 : 1;
    if (stage != "detect") continue;
    ++detected;
    EXPECT_FALSE(st.at("reused").get<bool>());
    EXPECT_EQ(st.at("detection").at("cascade"), true);
    EXPECT_EQ(st.at("detection").at("interval"), 3);
    EXPECT_GE(st.at("calibration_positives").get<int>(), 1);
  }
  EXPECT_EQ(trained, 0) << "detection options must not retrain a model";
  EXPECT_EQ(detected, 2);
  ASSERT_EQ(Shell(Command(), &log), 0) << log;
  EXPECT_EQ(ReadFile(dir_ / "out" / "results.json"), first_results_);
}

// Models and detections are keyed on what they read: a synthetic training image changed on disk
// retrains the synthetic row's model and detects with it again; the real-only row is reused.
TEST_F(Experiment, ChangedTrainingImageRetrainsOnlyTheRowThatReadsIt) {
  const fs::path side = dir_ / "out" / "models" / "car" / "Side_N1.dpm";
  const fs::path synth = dir_ / "out" / "models" / "car" / "Side_synth_N1.dpm";
  const fs::path synth_dets = dir_ / "out" / "detections" / "car" / "Side_synth_N1.txt";
  ASSERT_TRUE(fs::exists(side) && fs::exists(synth) && fs::exists(synth_dets));
  fs::path view;
  for (const auto& e : fs::directory_iterator(dir_ / "out" / "augment" / "JPEGImages"))  // a synthetic view
    if (e.path().stem().string().find("_v") != std::string::npos && (view.empty() || e.path() < view)) view = e.path();
  ASSERT_FALSE(view.empty());
  cv::Mat img = cv::imread(view.string());
  ASSERT_FALSE(img.empty());
  cv::rectangle(img, {0, 0}, {img.cols / 3, img.rows / 3}, cv::Scalar(0, 0, 255), cv::FILLED);
  ASSERT_TRUE(cv::imwrite(view.string(), img));
  const std::string side_bytes = ReadFile(side), synth_key = ReadFile(synth.string() + ".key");
  const std::string dets_key = ReadFile(synth_dets.string() + ".key");
  // Not --quiet: the reasons for retraining are info lines.
  const std::string loud = std::string(VIEWAUG_BINARY) + " experiment " + (dir_ / "m.json").string() + " --out " +
                           (dir_ / "out").string() + " 2>&1";
  std::string log;
  ASSERT_EQ(Shell(loud, &log), 0) << log;
  EXPECT_NE(log.find("retraining car Side+synth N=1"), std::string::npos) << log;
  EXPECT_EQ(log.find("retraining car Side N=1"), std::string::npos) << log;
  EXPECT_EQ(ReadFile(side), side_bytes);
  EXPECT_NE(ReadFile(synth.string() + ".key"), synth_key);
  EXPECT_NE(ReadFile(synth_dets.string() + ".key"), dets_key);
  // A model whose key file is gone is not trusted either.
  fs::remove(side.string() + ".key");
  ASSERT_EQ(Shell(loud, &log), 0) << log;
  EXPECT_NE(log.find("retraining car Side N=1"), std::string::npos) << log;
  EXPECT_EQ(log.find("retraining car Side+synth N=1"), std::string::npos) << log;
}

// Headless Chromium loads a page that frames report.html and writes what it found into its own
// DOM: how many images decoded (naturalWidth > 0) of how many, and how many result tables.
TEST_F(Experiment, ReportOpensInChromium) {
  const char* chromium = "/usr/bin/chromium";
  if (!fs::exists(chromium)) GTEST_SKIP() << "Debian chromium is not installed (scripts/test.sh installs it)";
  const fs::path check = dir_ / "out" / "check_report.html";
  WriteFileAtomic(check, R"(<!doctype html><html><body><div id="r">pending</div>
<iframe id="f" src="report.html" width="1200" height="800"></iframe>
<script>
document.getElementById('f').addEventListener('load', function () {
  var d = this.contentDocument, imgs = d.images, good = 0;
  for (var i = 0; i < imgs.length; ++i) if (imgs[i].complete && imgs[i].naturalWidth > 0) ++good;
  document.getElementById('r').textContent = 'IMAGES ' + good + '/' + imgs.length +
      ' TABLES ' + d.querySelectorAll('table.results').length + ' TITLE ' + d.title;
});
</script></body></html>)");
  std::string dom;
  const std::string cmd = std::string(chromium) +
                          " --headless --no-sandbox --disable-gpu --allow-file-access-from-files"
                          " --virtual-time-budget=15000 --dump-dom file://" +
                          check.string() + " 2>/dev/null";
  ASSERT_EQ(Shell(cmd, &dom), 0) << cmd;
  std::smatch mt;
  ASSERT_TRUE(std::regex_search(dom, mt, std::regex("IMAGES (\\d+)/(\\d+) TABLES (\\d+)"))) << dom.substr(0, 2000);
  EXPECT_GE(std::stoi(mt[2]), 5);
  EXPECT_EQ(mt[1], mt[2]) << "images that did not load";
  EXPECT_GE(std::stoi(mt[3]), 2);  // one table per test set and metric
}

}  // namespace
}  // namespace viewaug
