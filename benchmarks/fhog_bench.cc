// FHOG speed, ours vs dlib 19.24 (dlib::extract_fhog_features), on a 500x375 colour image
// (fruits.jpg from opencv-doc resized, or a synthetic scene when it is absent).
// BM_FhogRatio times both alternately in the same loop and reports the ratio of their median
// per-call times as the counter fhog_ratio_vs_dlib (target <= 0.5): threads:1 = both
// single-threaded (CPU time), threads:2 = ours on 2 threads vs dlib (wall time).
#include <benchmark/benchmark.h>

#include <algorithm>
#include <chrono>
#include <ctime>
#include <filesystem>
#include <vector>

#include <dlib/image_transforms/fhog.h>
#include <dlib/opencv.h>
#include <opencv2/imgcodecs.hpp>
#include <opencv2/imgproc.hpp>

#include "core/parallel.h"
#include "detectors/features/fhog.h"

namespace {

const cv::Mat& TestImage(bool colour) {
  static const cv::Mat bgr = [] {
    const char* path = "/usr/share/doc/opencv-doc/examples/data/fruits.jpg";
    cv::Mat img;
    if (std::filesystem::exists(path)) img = cv::imread(path, cv::IMREAD_COLOR);
    if (img.empty()) {
      img.create(375, 500, CV_8UC3);
      cv::RNG rng(1);
      rng.fill(img, cv::RNG::UNIFORM, 0, 256);
      cv::GaussianBlur(img, img, cv::Size(0, 0), 2.0);
      cv::circle(img, cv::Point(160, 180), 90, cv::Scalar(250, 30, 90), -1, cv::LINE_AA);
    }
    cv::resize(img, img, cv::Size(500, 375), 0, 0, cv::INTER_AREA);
    return img;
  }();
  static const cv::Mat grey = [] {
    cv::Mat g;
    cv::cvtColor(bgr, g, cv::COLOR_BGR2GRAY);
    return g;
  }();
  return colour ? bgr : grey;
}

void RunDlib(const cv::Mat& img, dlib::array2d<dlib::matrix<float, 31, 1>>& hog) {
  if (img.channels() == 3) {
    dlib::cv_image<dlib::bgr_pixel> view(img);
    dlib::extract_fhog_features(view, hog);
  } else {
    dlib::cv_image<unsigned char> view(img);
    dlib::extract_fhog_features(view, hog);
  }
}

// Args: {colour 0/1, threads}.
void BM_FhogOurs(benchmark::State& state) {
  const cv::Mat& img = TestImage(state.range(0) != 0);
  viewaug::ThreadScope threads(static_cast<int>(state.range(1)));
  for (auto _ : state) {
    viewaug::FhogMap m = viewaug::ComputeFhog(img);
    benchmark::DoNotOptimize(m.data.data());
  }
}
BENCHMARK(BM_FhogOurs)->Args({1, 1})->Args({1, 2})->Args({0, 1})->Args({0, 2})
    ->Unit(benchmark::kMicrosecond);

void BM_FhogDlib(benchmark::State& state) {
  const cv::Mat& img = TestImage(state.range(0) != 0);
  dlib::array2d<dlib::matrix<float, 31, 1>> hog;
  for (auto _ : state) {
    RunDlib(img, hog);
    benchmark::DoNotOptimize(&hog[0][0]);
  }
}
BENCHMARK(BM_FhogDlib)->Arg(1)->Arg(0)->Unit(benchmark::kMicrosecond);

double Median(std::vector<double> v) {
  std::sort(v.begin(), v.end());
  return v.empty() ? 0 : v[v.size() / 2];
}

double ThreadCpuUs() {
  timespec ts;
  clock_gettime(CLOCK_THREAD_CPUTIME_ID, &ts);
  return ts.tv_sec * 1e6 + ts.tv_nsec * 1e-3;
}

// Arg: threads for ours (colour 500x375). With 1 thread both run on the calling thread and are
// timed by its CPU clock, which other processes on a shared machine barely disturb; with 2
// threads ours is timed by the wall clock (its workers' time is not on the calling thread).
void BM_FhogRatio(benchmark::State& state) {
  const cv::Mat& img = TestImage(true);
  const int nthreads = static_cast<int>(state.range(0));
  viewaug::ThreadScope threads(nthreads);
  dlib::array2d<dlib::matrix<float, 31, 1>> hog;
  std::vector<double> ours, theirs, ours_wall, theirs_wall;
  using Clock = std::chrono::steady_clock;
  auto us = [](Clock::duration d) { return std::chrono::duration<double, std::micro>(d).count(); };
  for (auto _ : state) {
    const auto w0 = Clock::now();
    const double c0 = ThreadCpuUs();
    viewaug::FhogMap m = viewaug::ComputeFhog(img);
    const double c1 = ThreadCpuUs();
    const auto w1 = Clock::now();
    RunDlib(img, hog);
    const double c2 = ThreadCpuUs();
    const auto w2 = Clock::now();
    benchmark::DoNotOptimize(m.data.data());
    benchmark::DoNotOptimize(&hog[0][0]);
    ours.push_back(c1 - c0);
    theirs.push_back(c2 - c1);
    ours_wall.push_back(us(w1 - w0));
    theirs_wall.push_back(us(w2 - w1));
  }
  const bool cpu = nthreads == 1;
  const double mo = Median(cpu ? ours : ours_wall), md = Median(cpu ? theirs : theirs_wall);
  state.counters["ours_median_us"] = mo;
  state.counters["dlib_median_us"] = md;
  state.counters["fhog_ratio_vs_dlib"] = md > 0 ? mo / md : 0;
  state.counters["wall_ratio"] = Median(ours_wall) / std::max(1e-9, Median(theirs_wall));
}
BENCHMARK(BM_FhogRatio)->ArgName("threads")->Arg(1)->Arg(2)->Unit(benchmark::kMicrosecond)->MinTime(1.0);

// A full voc-release5 pyramid (interval 10, pad 8x8 cells) of the same image; threads, then
// the resampling: 0 = area averaging (voc-release5's), 1 = linear (DpmModel's default).
void BM_FhogPyramid(benchmark::State& state) {
  const cv::Mat& img = TestImage(true);
  viewaug::ThreadScope threads(static_cast<int>(state.range(0)));
  viewaug::PyramidOptions o;
  o.pad_x = o.pad_y = 8;
  o.resize = state.range(1) ? viewaug::PyramidResize::kLinear : viewaug::PyramidResize::kArea;
  for (auto _ : state) {
    viewaug::FhogPyramid p = viewaug::BuildPyramid(img, o);
    benchmark::DoNotOptimize(p.levels.data());
  }
}
BENCHMARK(BM_FhogPyramid)->ArgNames({"threads", "linear"})->Args({1, 0})->Args({2, 0})->Args({1, 1})->Args({2, 1})
    ->Unit(benchmark::kMillisecond);

}  // namespace

BENCHMARK_MAIN();
