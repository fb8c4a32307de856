// Novel-view synthesis (augment/synth): speed of the paper's two methods and their quality
// against rendered ground truth.
//
// Speed (Sweet Home 3D SUV, 2 threads at most as on the target machine):
//   synth_guided_512_s       GuidedReconstruction for a 512x512 photo and view, 128x128 window
//                            (both guide renders included; synth_guided_kernel_512_s without them)
//   synth_rm_build_ms        BuildReflectanceMaps of all materials from a 512x512 photo
//                            (the source G-buffer given)
//   synth_rm_view_512_fps    a 512x512 novel view from the maps: G-buffer ray casting + lookup
//   synth_rm_view_512_ao_fps the same with 4 AO rays per pixel and LAB histogram matching
// Quality (BM_SynthQuality, computed once per process): for the 13 Sweet Home 3D cars, a
// "photo" (photo-mode render under blender's forest probe, over a procedural street backdrop)
// from azimuth 30, elevation 10; ground truth from targets rotated by 10, 30, 60, 90, 180
// degrees in azimuth and one raised to 45 degrees elevation; every method synthesizes each
// target from the photo given the exact model and pose (guide renders under a white sky, i.e.
// not the photo's lighting). PSNR / SSIM inside the target's object mask, separately over
// pixels seen in the photo and disoccluded ones, averaged over cars and targets. The table goes
// to stdout; counters synth_{psnr,ssim}_{visible,disoccluded}_<method>.
// Set SYNTH_BENCH_OUT=DIR to write the images of every case as PNGs.
#include <benchmark/benchmark.h>
#include <sys/resource.h>

#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <filesystem>
#include <map>
#include <memory>
#include <mutex>
#include <string>
#include <vector>

#include <opencv2/imgproc.hpp>

#include "augment/mesh/import.h"
#include "augment/render/gbuffer.h"
#include "augment/render/preview.h"
#include "augment/synth/guided.h"
#include "augment/synth/histogram.h"
#include "augment/synth/metrics.h"
#include "augment/synth/reflectance_map.h"
#include "augment/synth/synth.h"
#include "core/camera.h"
#include "core/color.h"
#include "core/error.h"
#include "core/io.h"
#include "core/parallel.h"
#include "core/rng.h"

namespace viewaug {
namespace {

const char* kEnv = "/usr/share/blender/datafiles/studiolights/world/forest.exr";
const std::vector<std::string> kCars = {
    "sh3d:Scopia/seat_leon",         "sh3d:Scopia/peugeot-308",          "sh3d:Scopia/renault-scenic",
    "sh3d:Scopia/suv",               "sh3d:Scopia/chevrolet",            "sh3d:Scopia/van",
    "sh3d:Scopia/smart-car",         "sh3d:KatorLegaz/concept-sedan-01v1", "sh3d:KatorLegaz/concept-sedan-01v2",
    "sh3d:KatorLegaz/concept-sedan-02", "sh3d:KatorLegaz/concept-sedan-02-sport",
    "sh3d:KatorLegaz/VW-new-beetle", "sh3d:BlendSwap-CC-BY/fordFocus"};
const std::vector<std::string> kMethods = {"guided", "reflectance-map", "projective", "projective-inpaint"};

Camera View(const RenderScene& scene, double az, double el, int w, int h, double distance = 2.4) {
  ViewParams v;
  v.azimuth = az;
  v.elevation = el;
  v.distance = distance;
  v.focal_mm = 50;
  return CameraFromView(v, scene.WorldBounds().Center().cast<double>(), w, h);
}

// A procedural street backdrop: sky gradient above, noisy grey asphalt below.
cv::Mat Backdrop(int w, int h, uint64_t seed) {
  cv::Mat bg(h, w, CV_8UC3);
  Rng rng(seed);
  for (int y = 0; y < h; ++y)
    for (int x = 0; x < w; ++x) {
      if (y < h * 0.55) {
        const double t = static_cast<double>(y) / (h * 0.55);
        bg.at<cv::Vec3b>(y, x) = cv::Vec3b(cv::saturate_cast<uchar>(230 - 40 * t), cv::saturate_cast<uchar>(200 - 20 * t),
                                           cv::saturate_cast<uchar>(170 + 10 * t));
      } else {
        const int g = 95 + static_cast<int>(rng.UniformInt(30));
        bg.at<cv::Vec3b>(y, x) = cv::Vec3b(g, g, g + 5);
      }
    }
  cv::GaussianBlur(bg, bg, cv::Size(3, 3), 0.8);
  return bg;
}

cv::Mat PhotoOf(const RenderScene& scene, const Camera& cam, const cv::Mat& backdrop) {
  RenderOptions o;
  o.photo = true;
  o.envmap = std::filesystem::exists(kEnv) ? kEnv : "";
  o.ao_samples = 64;  // low AO noise: independent noise in photo and truth would cap the PSNR
  const GBuffer g = Render(scene, cam, o);
  return CompositeOverPhoto(g, backdrop, 1.0);
}

struct Stats {
  double sum = 0;
  int n = 0;
  void Add(double v) {
    if (std::isfinite(v)) sum += v, ++n;
  }
  double Mean() const { return n ? sum / n : std::nan(""); }
};

struct Quality {
  std::map<std::string, Stats> psnr_vis, psnr_dis, ssim_vis, ssim_dis;
  // [metric][method][target]; metric 0..3 = psnr_vis, psnr_dis, ssim_vis, ssim_dis.
  std::map<std::string, std::map<std::string, Stats>> by_target[4];
  std::vector<std::string> targets;
  int cars = 0;
};

// The cars to run: all, or those whose name contains one of the comma-separated words of
// SYNTH_BENCH_CARS (for quick looks; the reported table uses all 13).
std::vector<std::string> SelectedCars() {
  const char* sel = std::getenv("SYNTH_BENCH_CARS");
  if (!sel || !*sel) return kCars;
  std::vector<std::string> words, out;
  std::string w;
  for (const char* p = sel;; ++p) {
    if (*p == ',' || *p == 0) {
      if (!w.empty()) words.push_back(w);
      w.clear();
      if (!*p) break;
    } else {
      w += *p;
    }
  }
  for (const auto& c : kCars)
    for (const auto& x : words)
      if (c.find(x) != std::string::npos) {
        out.push_back(c);
        break;
      }
  return out;
}

// A labelled tile for the contact sheets.
cv::Mat Tile(const cv::Mat& img, const std::string& label) {
  cv::Mat t = img.clone();
  cv::putText(t, label, cv::Point(4, 14), cv::FONT_HERSHEY_SIMPLEX, 0.4, cv::Scalar(0, 0, 0), 3);
  cv::putText(t, label, cv::Point(4, 14), cv::FONT_HERSHEY_SIMPLEX, 0.4, cv::Scalar(255, 255, 255), 1);
  return t;
}

const Quality& RunQuality() {
  static std::once_flag once;
  static Quality q;
  std::call_once(once, [] {
    const int S = 256;
    const double src_az = 30, src_el = 10;
    const std::vector<std::pair<double, double>> targets = {
        {src_az + 10, src_el}, {src_az + 30, src_el}, {src_az + 60, src_el},
        {src_az + 90, src_el}, {src_az + 180, src_el}, {src_az, 45}};
    for (auto [a, e] : targets) q.targets.push_back(Str("az", a - src_az, "_el", e));
    const char* outdir = std::getenv("SYNTH_BENCH_OUT");
    std::printf("%-40s %-10s %-19s %8s %8s %8s %8s\n", "car", "target", "method", "psnr_vis", "psnr_dis",
                "ssim_vis", "ssim_dis");
    const std::vector<std::string> cars = SelectedCars();
    q.cars = static_cast<int>(cars.size());
    for (size_t ci = 0; ci < cars.size(); ++ci) {
      const size_t car_index = std::find(kCars.begin(), kCars.end(), cars[ci]) - kCars.begin();
      RenderScene scene(LoadMesh(cars[ci]));
      SynthesisInput in;
      in.scene = &scene;
      in.source = View(scene, src_az, src_el, S, S);
      in.photo = PhotoOf(scene, in.source, Backdrop(S, S, 100 + car_index));
      in.render.ao_samples = 8;
      const std::string car = cars[ci].substr(cars[ci].find('/') + 1);
      if (outdir) WriteImage(std::filesystem::path(outdir) / (car + "_photo.png"), in.photo);
      std::vector<cv::Mat> sheet_rows;  // per target: photo, truth, each method, disocclusion mask
      for (size_t ti = 0; ti < targets.size(); ++ti) {
        in.target = View(scene, targets[ti].first, targets[ti].second, S, S);
        const cv::Mat truth = PhotoOf(scene, in.target, Backdrop(S, S, 100 + car_index));
        std::vector<cv::Mat> row = {Tile(in.photo, "photo"), Tile(truth, "truth " + q.targets[ti])};
        if (outdir) WriteImage(std::filesystem::path(outdir) / (car + "_" + q.targets[ti] + "_truth.png"), truth);
        cv::Mat visible, disoccluded;
        for (const auto& m : kMethods) {
          SynthesisOptions so;
          VA_CHECK(ParseEnum(std::string(m), &so.method), "synth_bench: unknown method ", m);
          const SynthesisResult r = Synthesize(in, so);
          if (visible.empty()) {
            visible = r.visible;
            cv::bitwise_and(r.mask, ~r.visible, disoccluded);
          }
          const double pv = MaskedPsnr(r.image, truth, visible), pd = MaskedPsnr(r.image, truth, disoccluded);
          const double sv = MaskedSsim(r.image, truth, visible), sd = MaskedSsim(r.image, truth, disoccluded);
          q.psnr_vis[m].Add(pv);
          q.psnr_dis[m].Add(pd);
          q.ssim_vis[m].Add(sv);
          q.ssim_dis[m].Add(sd);
          const double vals[4] = {pv, pd, sv, sd};
          for (int k = 0; k < 4; ++k) q.by_target[k][m][q.targets[ti]].Add(vals[k]);
          std::printf("%-40s %-10s %-19s %8.2f %8.2f %8.4f %8.4f\n", cars[ci].c_str(), q.targets[ti].c_str(),
                      m.c_str(), pv, pd, sv, sd);
          if (outdir) {
            WriteImage(std::filesystem::path(outdir) / (car + "_" + q.targets[ti] + "_" + m + ".png"), r.image);
            row.push_back(Tile(r.image, Str(m, " ", static_cast<int>(std::lround(pd * 10)) / 10.0)));
          }
        }
        if (outdir) {
          cv::Mat dis;
          cv::cvtColor(disoccluded, dis, cv::COLOR_GRAY2BGR);
          row.push_back(Tile(dis, "disoccluded"));
          cv::Mat r;
          cv::hconcat(row, r);
          WriteImage(std::filesystem::path(outdir) / (car + "_" + q.targets[ti] + "_row.png"), r);
          sheet_rows.push_back(r);
        }
      }
      if (outdir) {
        cv::Mat sheet;
        cv::vconcat(sheet_rows, sheet);
        WriteImage(std::filesystem::path(outdir) / (car + "_sheet.png"), sheet);
      }
      std::fflush(stdout);
    }
    std::printf("\nMean over %d cars x %zu targets (disoccluded pixels with a NaN PSNR, i.e. none, skipped)\n",
                q.cars, targets.size());
    std::printf("%-19s %8s %8s %8s %8s\n", "method", "psnr_vis", "psnr_dis", "ssim_vis", "ssim_dis");
    for (const auto& m : kMethods)
      std::printf("%-19s %8.2f %8.2f %8.4f %8.4f\n", m.c_str(), q.psnr_vis[m].Mean(), q.psnr_dis[m].Mean(),
                  q.ssim_vis[m].Mean(), q.ssim_dis[m].Mean());
    const char* names[4] = {"PSNR visible", "PSNR disoccluded", "SSIM visible", "SSIM disoccluded"};
    for (int k = 0; k < 4; ++k) {
      std::printf("\n%s by target\n%-19s", names[k], "method");
      for (const auto& t : q.targets) std::printf(" %10s", t.c_str());
      std::printf("\n");
      for (const auto& m : kMethods) {
        std::printf("%-19s", m.c_str());
        for (const auto& t : q.targets) std::printf(k < 2 ? " %10.2f" : " %10.4f", q.by_target[k][m][t].Mean());
        std::printf("\n");
      }
    }
    std::fflush(stdout);
  });
  return q;
}

std::string Key(std::string m) {
  for (auto& c : m)
    if (c == '-') c = '_';
  return m;
}

void BM_SynthQuality(benchmark::State& state) {
  ThreadScope threads(2);
  for (auto _ : state) benchmark::DoNotOptimize(RunQuality());
  const Quality& q = RunQuality();
  for (const auto& m : kMethods) {
    state.counters["synth_psnr_visible_" + Key(m)] = q.psnr_vis.at(m).Mean();
    state.counters["synth_psnr_disoccluded_" + Key(m)] = q.psnr_dis.at(m).Mean();
    state.counters["synth_ssim_visible_" + Key(m)] = q.ssim_vis.at(m).Mean();
    state.counters["synth_ssim_disoccluded_" + Key(m)] = q.ssim_dis.at(m).Mean();
  }
}
BENCHMARK(BM_SynthQuality)->Iterations(1)->Unit(benchmark::kSecond)->UseRealTime();

// The SUV, its 512x512 photo from azimuth 30 and a target at azimuth 100, elevation 20.
struct SpeedCase {
  std::unique_ptr<RenderScene> scene;
  SynthesisInput input;
};
SpeedCase& Speed() {
  static SpeedCase c = [] {
    SpeedCase s;
    s.scene = std::make_unique<RenderScene>(LoadMesh("sh3d:Scopia/suv"));
    s.input.scene = s.scene.get();
    s.input.source = View(*s.scene, 30, 10, 512, 512);
    s.input.target = View(*s.scene, 100, 20, 512, 512);
    s.input.photo = PhotoOf(*s.scene, s.input.source, Backdrop(512, 512, 1));
    s.input.render.ao_samples = 8;
    return s;
  }();
  return c;
}

double Seconds(std::chrono::steady_clock::time_point a) {
  return std::chrono::duration<double>(std::chrono::steady_clock::now() - a).count();
}

// CPU seconds of the whole process (all threads): on a busy machine wall time overstates the
// work; cpu / 2 is what 2 idle cores would take for perfectly parallel work.
double ProcessCpuSeconds() {
  rusage u{};
  getrusage(RUSAGE_SELF, &u);
  return u.ru_utime.tv_sec + u.ru_stime.tv_sec + 1e-6 * (u.ru_utime.tv_usec + u.ru_stime.tv_usec);
}

void BM_Guided512(benchmark::State& state) {
  ThreadScope threads(2);
  SpeedCase& c = Speed();
  double total = 0;
  const double cpu0 = ProcessCpuSeconds();
  for (auto _ : state) {
    const auto t0 = std::chrono::steady_clock::now();
    benchmark::DoNotOptimize(GuidedReconstruction(c.input, GuidedOptions{}));
    total += Seconds(t0);
  }
  state.counters["synth_guided_512_s"] = total / state.iterations();
  state.counters["synth_guided_512_cpu_s"] = (ProcessCpuSeconds() - cpu0) / state.iterations();
  // The guide renders alone (what the kernel time excludes).
  RenderOptions o = c.input.render;
  o.background_sphere = true;
  const auto t0 = std::chrono::steady_clock::now();
  benchmark::DoNotOptimize(Render(*c.scene, c.input.source, o));
  benchmark::DoNotOptimize(Render(*c.scene, c.input.target, o));
  state.counters["synth_guided_kernel_512_s"] = total / state.iterations() - Seconds(t0);
  if (const char* outdir = std::getenv("SYNTH_BENCH_OUT")) {
    WriteImage(std::filesystem::path(outdir) / "suv512_photo.png", c.input.photo);
    WriteImage(std::filesystem::path(outdir) / "suv512_guided.png", GuidedReconstruction(c.input, GuidedOptions{}).image);
  }
}
BENCHMARK(BM_Guided512)->Unit(benchmark::kSecond)->UseRealTime()->MinTime(3.0);

void BM_RmBuild(benchmark::State& state) {
  ThreadScope threads(2);
  SpeedCase& c = Speed();
  RenderOptions o;
  o.shade = false;
  const GBuffer gs = Render(*c.scene, c.input.source, o);
  const cv::Mat f1 = BgrToLinearRgb(c.input.photo);
  const int nm = static_cast<int>(c.scene->mesh().materials.size());
  double total = 0;
  const double cpu0 = ProcessCpuSeconds();
  for (auto _ : state) {
    const auto t0 = std::chrono::steady_clock::now();
    benchmark::DoNotOptimize(BuildReflectanceMaps(f1, gs, nm, ReflectanceMapOptions{}));
    total += Seconds(t0);
  }
  state.counters["synth_rm_build_ms"] = 1e3 * total / state.iterations();
  state.counters["synth_rm_build_cpu_ms"] = 1e3 * (ProcessCpuSeconds() - cpu0) / state.iterations();
  state.counters["materials"] = nm;
}
BENCHMARK(BM_RmBuild)->Unit(benchmark::kMillisecond)->UseRealTime();

void RmView(benchmark::State& state, bool full) {
  ThreadScope threads(2);
  SpeedCase& c = Speed();
  RenderOptions o;
  o.shade = false;
  const GBuffer gs = Render(*c.scene, c.input.source, o);
  const cv::Mat f1 = BgrToLinearRgb(c.input.photo);
  const cv::Mat src_mask = MaskPreview(gs.mask);
  const ReflectanceMaps maps =
      BuildReflectanceMaps(f1, gs, static_cast<int>(c.scene->mesh().materials.size()), ReflectanceMapOptions{});
  // A view renders only what its shading (and AO) reads.
  RenderOptions view = o;
  view.planes = kReflectanceMapPlanes | (full ? kAmbientOcclusionPlanes : 0u);
  double total = 0;
  int frame = 0;
  const double cpu0 = ProcessCpuSeconds();
  for (auto _ : state) {
    const auto t0 = std::chrono::steady_clock::now();
    // A turntable: every frame a new azimuth.
    const Camera cam = View(*c.scene, 30 + 7 * (frame++ % 50), 20, 512, 512);
    const GBuffer gt = Render(*c.scene, cam, view);
    cv::Mat ao;
    if (full) ao = AmbientOcclusion(*c.scene, gt, 4, 0.5, 0);
    cv::Mat f2 = ShadeWithReflectanceMaps(maps, gt, ao);
    if (full) f2 = MatchHistogramsLab(f2, MaskPreview(gt.mask), f1, src_mask);
    benchmark::DoNotOptimize(f2);
    total += Seconds(t0);
  }
  state.counters[full ? "synth_rm_view_512_ao_fps" : "synth_rm_view_512_fps"] = state.iterations() / total;
  state.counters[full ? "synth_rm_view_512_ao_cpu_ms" : "synth_rm_view_512_cpu_ms"] =
      1e3 * (ProcessCpuSeconds() - cpu0) / state.iterations();
}
void BM_RmView512(benchmark::State& state) { RmView(state, false); }
void BM_RmView512AoHist(benchmark::State& state) { RmView(state, true); }
BENCHMARK(BM_RmView512)->Unit(benchmark::kMillisecond)->UseRealTime();
BENCHMARK(BM_RmView512AoHist)->Unit(benchmark::kMillisecond)->UseRealTime();

}  // namespace
}  // namespace viewaug

BENCHMARK_MAIN();
