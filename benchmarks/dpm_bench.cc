// DPM detection speed: one DetectDpm call (pyramid + all filter responses + distance
// transforms + NMS) on a 500x375 colour image with a 3-component model (each with its mirror,
// i.e. 6 root filters of car-like shapes) and 8 parts of 6x6 cells per component, as
// voc-release5's car model. Reports the median wall time per call on 2 threads as
// dpm_detect_ms (target <= 150 ms on 2 cores), the same for the detector before the batched
// path (dpm_detect_baseline_ms, timed in the same run), process-CPU medians (*_cpu_ms) and
// 1-thread variants (*_1t_*). Filter weights are random (speed does not depend on them;
// the threshold is set so that a few hundred placements reach NMS, as with a real model).
//
// BM_DpmDetectCascade: the same image, model and threshold through the star-cascade
// (detectors/dpm/cascade.h) at the model's interval and at intervals 5 and 3, in the same run
// as BM_DpmDetect: dpm_detect_cascade_ms / _i5_ms / _i3_ms (+ _cpu_ms), and how many of
// the exact detector's detections it keeps (cascade_kept_fraction: same root placement, same
// score). The random model has no training positives: the PAA offsets are calibrated on the
// root boxes of the exact detector's 10 best detections on this image, as stand-ins.
//
// BM_DpmTrainSide (only when VIEWAUG_BENCH_DPM_TRAIN=1 in the environment: it takes minutes)
// trains on viewbench-cars train_side + train_neg and reports train_s and the VOC07 AP on
// test and test_rare.
#include <benchmark/benchmark.h>

#include <algorithm>
#include <cmath>
#include <chrono>
#include <cstdio>
#include <cstdlib>
#include <ctime>
#include <string>
#include <filesystem>
#include <vector>

#include <opencv2/imgcodecs.hpp>
#include <opencv2/imgproc.hpp>

#include "core/io.h"
#include "core/parallel.h"
#include "core/rng.h"
#include "datasets_manifest/voc.h"
#include "detectors/dpm/cascade.h"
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

double ProcessCpuMs() {
  timespec t;
  clock_gettime(CLOCK_PROCESS_CPUTIME_ID, &t);
  return t.tv_sec * 1e3 + t.tv_nsec * 1e-6;
}

// The detector before the batched path (ScoreComponentLevelReference with naive = false is
// that code: one job per component x level, Correlate per filter, full-map distance
// transforms), the same pyramid, threshold and NMS as DetectDpm (no bbox prediction: the
// benchmark model has none).
std::vector<Placement> DetectBaseline(const DpmModel& model, const cv::Mat& image, double threshold,
                                      double nms) {
  const FhogPyramid pyr = BuildDpmPyramid(image, model);
  const int nc = static_cast<int>(model.components.size());
  const int first = pyr.interval, nl = pyr.num_levels(), jobs = (nl - first) * nc;
  std::vector<std::vector<Placement>> per(jobs);
  ParallelFor(0, jobs, [&](int64_t j) {
    const int comp = static_cast<int>(j) / (nl - first), level = first + static_cast<int>(j) % (nl - first);
    const LevelScores ls = ScoreComponentLevelReference(model, pyr, level, comp, false);
    for (int ry = 0; ry < ls.score.rows; ++ry)
      for (int rx = 0; rx < ls.score.cols; ++rx)
        if (ls.score.at(ry, rx) > threshold) per[j].push_back(PlacementAt(model, pyr, ls, rx, ry, image.size()));
  });
  std::vector<Placement> all;
  for (auto& v : per)
    for (auto& p : v) all.push_back(std::move(p));
  return NonMaxSuppression(std::move(all), nms);
}

// range(0) = threads, range(1) = 1 for the current DetectDpm, 0 for the baseline. Counters:
// the median wall ms per call and the median process-CPU ms per call (all threads; on a loaded
// machine the CPU figure is the stable one). Only the current path at 2 threads writes
// dpm_detect_ms (the bench.json figure); the others are named by path and thread count.
// The filter kernel alone: 8 part filters of 6 x 6 cells x 32 channels (CorrelateBatch, two
// batches of 4) over a 125 x 94-cell map (a 500 x 375 image's finest part level), 1 thread:
// correlate_gfma_s = multiply-adds per second / 1e9 (the kernel's share of the machine's peak).
void BM_CorrelateBatch(benchmark::State& state) {
  Rng rng(3);
  FhogMap map(94, 125, kFhogChannels + 1);
  for (float& v : map.data) v = static_cast<float>(rng.Uniform(0, 0.4));
  std::vector<FhogMap> filters(8, FhogMap(6, 6, kFhogChannels + 1));
  for (FhogMap& f : filters)
    for (float& v : f.data) v = static_cast<float>(rng.Uniform(-0.1, 0.1));
  std::vector<const FhogMap*> fs;
  for (const FhogMap& f : filters) fs.push_back(&f);
  std::vector<ScoreMap> out;
  for (auto _ : state) {
    CorrelateBatch(map, fs, &out);
    benchmark::DoNotOptimize(out.data());
  }
  const double fma = static_cast<double>(out[0].v.size()) * fs.size() * 6 * 6 * map.channels;
  state.counters["correlate_gfma_s"] = benchmark::Counter(fma * 1e-9, benchmark::Counter::kIsIterationInvariantRate);
}
BENCHMARK(BM_CorrelateBatch)->Unit(benchmark::kMillisecond);

void BM_DpmDetect(benchmark::State& state) {
  const int threads = static_cast<int>(state.range(0));
  const bool fast = state.range(1) == 1;
  ThreadScope scope(threads);
  const DpmModel model = CarLikeModel();
  const cv::Mat& img = TestImage();
  // Threshold: the 300th best placement score, so NMS sees a realistic number of boxes.
  std::vector<Placement> all = ScorePlacements(model, BuildDpmPyramid(img, model), img.size(), -1e9);
  std::vector<double> scores;
  for (const auto& p : all) scores.push_back(p.score);
  std::sort(scores.rbegin(), scores.rend());
  const double threshold = scores[std::min<size_t>(300, scores.size() - 1)];
  std::vector<double> ms, cpu;
  size_t kept = 0;
  for (auto _ : state) {
    const double c0 = ProcessCpuMs();
    const auto t0 = std::chrono::steady_clock::now();
    const auto dets = fast ? DetectDpm(model, img, threshold, 0.5) : DetectBaseline(model, img, threshold, 0.5);
    ms.push_back(std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() - t0).count());
    cpu.push_back(ProcessCpuMs() - c0);
    kept = dets.size();
    benchmark::DoNotOptimize(dets.data());
  }
  std::sort(ms.begin(), ms.end());
  std::sort(cpu.begin(), cpu.end());
  const std::string tag = std::string(fast ? "" : "_baseline") + (threads == 2 ? "" : "_1t");
  state.counters["dpm_detect" + tag + "_ms"] = ms[ms.size() / 2];
  state.counters["dpm_detect" + tag + "_cpu_ms"] = cpu[cpu.size() / 2];
  state.counters["detections"] = static_cast<double>(kept);
  state.counters["placements_total"] = static_cast<double>(all.size());
}
BENCHMARK(BM_DpmDetect)
    ->ArgNames({"threads", "fast"})
    ->Args({1, 0})
    ->Args({1, 1})
    ->Args({2, 0})
    ->Args({2, 1})
    ->Unit(benchmark::kMillisecond)
    ->UseRealTime()
    ->MinTime(2.0);

// range(0) = detection interval (0 = the model's).
void BM_DpmDetectCascade(benchmark::State& state) {
  const int interval = static_cast<int>(state.range(0));
  ThreadScope scope(2);
  const DpmModel model = CarLikeModel();
  const cv::Mat& img = TestImage();
  std::vector<Placement> all = ScorePlacements(model, BuildDpmPyramid(img, model), img.size(), -1e9);
  std::vector<double> scores;
  for (const auto& p : all) scores.push_back(p.score);
  std::sort(scores.rbegin(), scores.rend());
  const double threshold = scores[std::min<size_t>(300, scores.size() - 1)];
  const std::vector<Placement> exact = DetectDpm(model, img, threshold, 0.5);
  // Stand-in positives: the 10 best exact detections' root boxes on this image.
  const std::filesystem::path tmp = std::filesystem::temp_directory_path() / "viewaug_dpm_bench_cascade.png";
  WriteImage(tmp, img);
  DpmTrainImage pos{"bench", tmp, {}};
  for (size_t i = 0; i < std::min<size_t>(10, exact.size()); ++i) pos.boxes.push_back(exact[i].box);
  DetectOptions o;
  o.threshold = threshold;
  o.interval = interval;
  CascadeOptions co;
  DpmCascade cas = BuildCascade(model, co);
  CalibrateCascade(model, {pos}, o, co, &cas);
  o.cascade = &cas;
  std::vector<double> ms, cpu;
  std::vector<Placement> dets;
  for (auto _ : state) {
    const double c0 = ProcessCpuMs();
    const auto t0 = std::chrono::steady_clock::now();
    dets = DetectDpm(model, img, o);
    ms.push_back(std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() - t0).count());
    cpu.push_back(ProcessCpuMs() - c0);
    benchmark::DoNotOptimize(dets.data());
  }
  size_t kept = 0;
  for (const auto& e : exact)
    for (const auto& d : dets)
      if (d.component == e.component && d.level == e.level && d.rx == e.rx && d.ry == e.ry &&
          std::fabs(d.score - e.score) <= 1e-5 * std::max(1.0, std::fabs(e.score))) {
        ++kept;
        break;
      }
  std::sort(ms.begin(), ms.end());
  std::sort(cpu.begin(), cpu.end());
  const std::string tag = interval == 0 ? "" : "_i" + std::to_string(interval);
  state.counters["dpm_detect_cascade" + tag + "_ms"] = ms[ms.size() / 2];
  state.counters["dpm_detect_cascade" + tag + "_cpu_ms"] = cpu[cpu.size() / 2];
  state.counters["detections"] = static_cast<double>(dets.size());
  if (interval == 0)
    state.counters["cascade_kept_fraction"] = exact.empty() ? 1.0 : static_cast<double>(kept) / exact.size();
}
BENCHMARK(BM_DpmDetectCascade)
    ->ArgNames({"interval"})
    ->Arg(0)
    ->Arg(5)
    ->Arg(3)
    ->Unit(benchmark::kMillisecond)
    ->UseRealTime()
    ->MinTime(2.0);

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

// dpm_train_side_synth_min (issue 6, target <= 20 min on 2 cores): training N=3 (DpmTrainOptions
// defaults otherwise: 8 parts, 4 latent iterations) on viewbench-cars train_side plus the 728
// synthesized views, i.e. image set "train_side+synth" of the augmented VOC dataset at
// $DPM_BENCH_SYNTH_VOC, with viewbench train_neg as negatives. Also reports the model's VOC07
// AP on test and test_rare. Registered only when DPM_BENCH_SYNTH_VOC is set (it takes minutes).
void BM_DpmTrainSideSynth(benchmark::State& state, std::string synth_root) {
  const std::filesystem::path root = std::filesystem::path(VIEWAUG_SHARED_DIR) / "benchmarks/viewbench-cars";
  for (auto _ : state) {
    const auto pos = Images(LoadVocDataset(synth_root, "train_side+synth"), "car", true);
    const auto neg = Images(LoadVocDataset(root, "train_neg"), "car", false);
    DpmTrainOptions o;
    o.components = 3;
    o.quiet = true;
    const auto t0 = std::chrono::steady_clock::now();
    const double c0 = ProcessCpuMs();
    const DpmModel model = TrainDpm(pos, neg, o, "car");
    state.counters["dpm_train_side_synth_min"] =
        std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count() / 60;
    state.counters["dpm_train_side_synth_cpu_min"] = (ProcessCpuMs() - c0) / 60000;
    state.counters["positive_images"] = static_cast<double>(pos.size());
    for (const char* set : {"test", "test_rare"}) {
      const VocDataset test = LoadVocDataset(root, set);
      std::vector<eval::Detection> dets;
      for (const auto& r : test.images)
        for (const auto& p : DetectDpm(model, ReadImage(test.ImagePath(r)), model.threshold, 0.5))
          dets.push_back({r.id, p.score, p.box});
      state.counters[std::string("dpm_side_synth_ap_") + set] =
          eval::EvaluateDetections(eval::GroundTruthForClass(test.images, "car"), dets).ap;
    }
  }
}

[[maybe_unused]] const bool kRegisterSynth = [] {
  const char* e = std::getenv("DPM_BENCH_SYNTH_VOC");
  if (e && *e) {
    benchmark::RegisterBenchmark("BM_DpmTrainSideSynth", BM_DpmTrainSideSynth, std::string(e))
        ->Iterations(1)
        ->Unit(benchmark::kSecond)
        ->UseRealTime();
  } else {
    std::fprintf(stderr, "dpm_bench: DPM_BENCH_SYNTH_VOC is not set: skipping BM_DpmTrainSideSynth "
                         "(dpm_train_side_synth_min; set it to an augmented VOC root with image set "
                         "train_side+synth)\n");
  }
  return true;
}();

[[maybe_unused]] const bool kRegisterTrain = [] {
  const char* e = std::getenv("VIEWAUG_BENCH_DPM_TRAIN");
  if (e && std::string(e) == "1")
    benchmark::RegisterBenchmark("BM_DpmTrainSide", BM_DpmTrainSide)->Arg(3)->Iterations(1)->Unit(benchmark::kSecond);
  return true;
}();

}  // namespace

BENCHMARK_MAIN();
