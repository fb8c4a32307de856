// DPM detection speed: one DetectDpm call (pyramid + all filter responses + distance
// transforms + NMS) on a 500x375 colour image with a 3-component model (each with its mirror,
// i.e. 6 root filters of car-like shapes) and 8 parts of 6x6 cells per component, as
// voc-release5's car model. Reports the median wall time per call as dpm_detect_ms
// (target <= 150 ms on 2 cores). Filter weights are random (speed does not depend on them;
// the threshold is set so that a few hundred placements reach NMS, as with a real model).
//
// BM_DpmTrainSide (only when VIEWAUG_BENCH_DPM_TRAIN=1 in the environment: it takes minutes)
// trains on viewbench-cars train_side + train_neg and reports train_s and the VOC07 AP on
// test and test_rare.
#include <benchmark/benchmark.h>

#include <algorithm>
#include <chrono>
#include <cstdlib>
#include <filesystem>
#include <vector>

#include <opencv2/imgcodecs.hpp>
#include <opencv2/imgproc.hpp>

#include "core/io.h"
#include "core/parallel.h"
#include "core/rng.h"
#include "datasets_manifest/voc.h"
#include "detectors/dpm/model.h"
#include "detectors/dpm/score.h"
#include "detectors/dpm/train.h"
#include "eval/ap.h"

namespace {

using namespace viewaug;

const cv::Mat& TestImage() {
  static const cv::Mat img = [] {
    const char* path = "/usr/share/doc/opencv-doc/examples/data/fruits.jpg";
    cv::Mat m;
    if (std::filesystem::exists(path)) m = cv::imread(path, cv::IMREAD_COLOR);
    if (m.empty()) {
      m.create(375, 500, CV_8UC3);
      cv::RNG rng(1);
      rng.fill(m, cv::RNG::UNIFORM, 0, 256);
      cv::GaussianBlur(m, m, cv::Size(0, 0), 2.0);
    }
    cv::resize(m, m, cv::Size(500, 375), 0, 0, cv::INTER_AREA);
    return m;
  }();
  return img;
}

DpmModel CarLikeModel() {
  Rng rng(1);
  DpmModel m;
  m.class_name = "car";
  const int sizes[3][2] = {{5, 13}, {7, 10}, {9, 8}};  // rows x cols, area ~ 4000-5000 px
  int maxr = 0, maxc = 0;
  for (int k = 0; k < 3; ++k) {
    DpmComponent c;
    c.root = FhogMap(sizes[k][0], sizes[k][1], kFhogChannels + 1);
    for (float& v : c.root.data) v = static_cast<float>(rng.Uniform(-0.02, 0.03));
    for (int p = 0; p < 8; ++p) {
      DpmPart part;
      part.filter = FhogMap(6, 6, kFhogChannels + 1);
      for (float& v : part.filter.data) v = static_cast<float>(rng.Uniform(-0.02, 0.03));
      part.anchor_x = static_cast<int>(rng.UniformInt(2 * c.root.cols - 5));
      part.anchor_y = static_cast<int>(rng.UniformInt(2 * c.root.rows - 5));
      c.parts.push_back(part);
    }
    maxr = std::max(maxr, sizes[k][0]);
    maxc = std::max(maxc, sizes[k][1]);
    m.components.push_back(c);
    c.mirror_of = 2 * k;
    m.components.push_back(c);
  }
  m.pad_x = (maxc + 1) / 2 + 1;
  m.pad_y = (maxr + 1) / 2 + 1;
  SyncMirrors(&m);
  return m;
}

void BM_DpmDetect(benchmark::State& state) {
  ThreadScope threads(static_cast<int>(state.range(0)));
  const DpmModel model = CarLikeModel();
  const cv::Mat& img = TestImage();
  // Threshold: the 300th best placement score, so NMS sees a realistic number of boxes.
  std::vector<Placement> all = ScorePlacements(model, BuildDpmPyramid(img, model), img.size(), -1e9);
  std::vector<double> scores;
  for (const auto& p : all) scores.push_back(p.score);
  std::sort(scores.rbegin(), scores.rend());
  const double threshold = scores[std::min<size_t>(300, scores.size() - 1)];
  std::vector<double> ms;
  size_t kept = 0;
  for (auto _ : state) {
    const auto t0 = std::chrono::steady_clock::now();
    const auto dets = DetectDpm(model, img, threshold, 0.5);
    ms.push_back(std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() - t0).count());
    kept = dets.size();
    benchmark::DoNotOptimize(dets.data());
  }
  std::sort(ms.begin(), ms.end());
  state.counters["dpm_detect_ms"] = ms[ms.size() / 2];
  state.counters["detections"] = static_cast<double>(kept);
  state.counters["placements_total"] = static_cast<double>(all.size());
}
BENCHMARK(BM_DpmDetect)->Arg(1)->Arg(2)->Unit(benchmark::kMillisecond)->UseRealTime()->MinTime(2.0);

std::vector<DpmTrainImage> Images(const VocDataset& ds, const std::string& cls, bool positives) {
  std::vector<DpmTrainImage> out;
  for (const auto& r : ds.images) {
    DpmTrainImage im{r.id, ds.ImagePath(r), {}};
    bool any = false;
    for (const auto& o : r.objects)
      if (o.name == cls) {
        any = true;
        if (!o.difficult) im.boxes.push_back(o.box);
      }
    if (positives ? !im.boxes.empty() : !any) out.push_back(im);
  }
  return out;
}

void BM_DpmTrainSide(benchmark::State& state) {
  const std::filesystem::path root = std::filesystem::path(VIEWAUG_SHARED_DIR) / "benchmarks/viewbench-cars";
  const int n = static_cast<int>(state.range(0));
  for (auto _ : state) {
    const auto pos = Images(LoadVocDataset(root, "train_side"), "car", true);
    const auto neg = Images(LoadVocDataset(root, "train_neg"), "car", false);
    DpmTrainOptions o;
    o.components = n;
    o.quiet = true;
    const auto t0 = std::chrono::steady_clock::now();
    const DpmModel model = TrainDpm(pos, neg, o, "car");
    state.counters["train_s"] = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
    for (const char* set : {"test", "test_rare"}) {
      const VocDataset test = LoadVocDataset(root, set);
      std::vector<eval::Detection> dets;
      for (const auto& r : test.images)
        for (const auto& p : DetectDpm(model, ReadImage(test.ImagePath(r)), -1.0, 0.5))
          dets.push_back({r.id, p.score, p.box});
      state.counters[std::string("ap_") + set] =
          eval::EvaluateDetections(eval::GroundTruthForClass(test.images, "car"), dets).ap;
    }
  }
}

[[maybe_unused]] const bool kRegisterTrain = [] {
  const char* e = std::getenv("VIEWAUG_BENCH_DPM_TRAIN");
  if (e && std::string(e) == "1")
    benchmark::RegisterBenchmark("BM_DpmTrainSide", BM_DpmTrainSide)->Arg(3)->Iterations(1)->Unit(benchmark::kSecond);
  return true;
}();

}  // namespace

BENCHMARK_MAIN();
