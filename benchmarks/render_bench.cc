// Renderer timings (augment/render): G-buffer and radiance renders of a ~55k-triangle Sweet Home
// 3D car (sh3d:BlendSwap-CC-BY/fordFocus; a 51k-triangle UV sphere when the catalog is absent)
// at 512 x 512, BVH build per quality level, and re-posing parts (SetTransforms).
// Figures (bench.json): render_gbuffer_512_ms (no shading, 1 spp; target <= 15),
// render_shaded_noao_512_ms, render_radiance_512_ms (16 AO rays + envmap; target <= 200),
// render_bvh_build_ms (default quality; target <= 50), render_set_transforms_ms, *_mrays_per_s.
#include <benchmark/benchmark.h>
#include <sys/resource.h>

#include <chrono>
#include <cmath>
#include <filesystem>
#include <memory>

#include "augment/mesh/import.h"
#include "augment/render/gbuffer.h"
#include "core/camera.h"
#include "core/error.h"

namespace viewaug {
namespace {

// CPU time of the whole process (all threads), ms: on a loaded machine wall time overstates
// the work, and the main thread's CPU time understates it.
double ProcessCpuMs() {
  rusage u;
  getrusage(RUSAGE_SELF, &u);
  return (u.ru_utime.tv_sec + u.ru_stime.tv_sec) * 1e3 + (u.ru_utime.tv_usec + u.ru_stime.tv_usec) * 1e-3;
}

Mesh SphereFallback() {
  Mesh m;
  m.source = "sphere";
  const int lat = 160, lon = 160;
  for (int i = 0; i <= lat; ++i)
    for (int j = 0; j < lon; ++j) {
      const double th = M_PI * i / lat, ph = 2 * M_PI * j / lon;
      const Eigen::Vector3f n(std::sin(th) * std::cos(ph), std::sin(th) * std::sin(ph), std::cos(th));
      m.positions.push_back(0.5f * n + Eigen::Vector3f(0, 0, 0.5f));
      m.normals.push_back(n);
    }
  for (int i = 0; i < lat; ++i)
    for (int j = 0; j < lon; ++j) {
      const int a = i * lon + j, b = i * lon + (j + 1) % lon, c = a + lon, d = b + lon;
      if (i > 0) m.triangles.emplace_back(a, c, b);
      if (i < lat - 1) m.triangles.emplace_back(b, c, d);
    }
  m.material_ids.assign(m.triangles.size(), 0);
  m.materials.resize(1);
  return m;
}

const Mesh& Car() {
  static const Mesh mesh = [] {
    try {
      return LoadMesh("sh3d:BlendSwap-CC-BY/fordFocus");
    } catch (const InputError&) {
      return SphereFallback();
    }
  }();
  return mesh;
}

const RenderScene& CarScene() {
  static const RenderScene scene(Car());
  return scene;
}

Camera View512(const RenderScene& s) {
  // A three-quarter view that fills most of the image (as alignment and synthesis render).
  return CameraFromView({35, 15, 2.2, 50, 0, 0, 0}, s.WorldBounds().Center().cast<double>(), 512, 512);
}

std::string EnvPath() {
  const std::string p = "/usr/share/blender/datafiles/studiolights/world/forest.exr";
  return std::filesystem::exists(p) ? p : "";
}

void RunRender(benchmark::State& state, const RenderOptions& opt, const char* ms_name,
               const char* rays_name, double rays_per_pixel) {
  const RenderScene& scene = CarScene();
  const Camera cam = View512(scene);
  Render(scene, cam, opt);  // warm up: loads and caches the environment
  double total = 0, cpu = 0;
  int64_t covered = 0;
  for (auto _ : state) {
    const double c0 = ProcessCpuMs();
    const auto t0 = std::chrono::steady_clock::now();
    GBuffer g = Render(scene, cam, opt);
    total += std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() - t0).count();
    cpu += ProcessCpuMs() - c0;
    covered = cv::countNonZero(g.mask);
    benchmark::DoNotOptimize(g.depth.data);
  }
  const double ms = total / state.iterations();
  state.counters[ms_name] = ms;
  state.counters[std::string(ms_name).replace(std::string(ms_name).size() - 3, 3, "_cpu_ms")] =
      cpu / state.iterations();
  // Camera rays for every pixel; AO rays only from covered pixels.
  const double rays = 512.0 * 512.0 + rays_per_pixel * covered;
  state.counters[rays_name] = rays / (ms * 1e-3) / 1e6;
  state.counters["triangles"] = static_cast<double>(scene.mesh().triangles.size());
  state.counters["covered_pixels"] = static_cast<double>(covered);
}

void BM_RenderGBuffer512(benchmark::State& state) {
  RenderOptions opt;
  opt.shade = false;
  opt.ao_samples = 0;
  RunRender(state, opt, "render_gbuffer_512_ms", "render_gbuffer_mrays_per_s", 0);
}
BENCHMARK(BM_RenderGBuffer512)->Unit(benchmark::kMillisecond)->UseRealTime();

void BM_RenderShadedNoAo512(benchmark::State& state) {
  RenderOptions opt;
  opt.ao_samples = 0;
  opt.envmap = EnvPath();
  RunRender(state, opt, "render_shaded_noao_512_ms", "render_shaded_noao_mrays_per_s", 0);
}
BENCHMARK(BM_RenderShadedNoAo512)->Unit(benchmark::kMillisecond)->UseRealTime();

void BM_RenderRadiance512(benchmark::State& state) {
  RenderOptions opt;
  opt.ao_samples = 16;
  opt.envmap = EnvPath();
  RunRender(state, opt, "render_radiance_512_ms", "render_radiance_mrays_per_s", 16);
}
BENCHMARK(BM_RenderRadiance512)->Unit(benchmark::kMillisecond)->UseRealTime();

void BM_BvhBuild(benchmark::State& state) {
  const Mesh& mesh = Car();
  SceneOptions so;
  so.build_quality = static_cast<int>(state.range(0));
  double total = 0, cpu = 0;
  for (auto _ : state) {
    const double c0 = ProcessCpuMs();
    const auto t0 = std::chrono::steady_clock::now();
    RenderScene scene(mesh, so);
    total += std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() - t0).count();
    cpu += ProcessCpuMs() - c0;
    benchmark::DoNotOptimize(&scene);
  }
  const char* names[] = {"render_bvh_build_low_ms", "render_bvh_build_ms", "render_bvh_build_high_ms"};
  state.counters[names[so.build_quality]] = total / state.iterations();
  state.counters[std::string(names[so.build_quality]).replace(std::string(names[so.build_quality]).size() - 3, 3, "_cpu_ms")] =
      cpu / state.iterations();
}
BENCHMARK(BM_BvhBuild)->Arg(0)->Arg(1)->Arg(2)->Unit(benchmark::kMillisecond)->UseRealTime();

// G-buffer trace time per build quality (does the slower build pay off in traversal?).
void BM_GBufferByQuality(benchmark::State& state) {
  SceneOptions so;
  so.build_quality = static_cast<int>(state.range(0));
  const RenderScene scene(Car(), so);
  const Camera cam = View512(scene);
  RenderOptions opt;
  opt.shade = false;
  double cpu = 0;
  for (auto _ : state) {
    const double c0 = ProcessCpuMs();
    benchmark::DoNotOptimize(Render(scene, cam, opt).depth.data);
    cpu += ProcessCpuMs() - c0;
  }
  state.counters["cpu_ms"] = cpu / state.iterations();
}
BENCHMARK(BM_GBufferByQuality)->Arg(0)->Arg(1)->Arg(2)->Unit(benchmark::kMillisecond)->UseRealTime();

// Re-posing parts: 8 parts (by material id), all moved, then one G-buffer render.
void BM_SetTransforms(benchmark::State& state) {
  Mesh mesh = Car();
  mesh.part_ids.resize(mesh.triangles.size());
  for (size_t i = 0; i < mesh.triangles.size(); ++i) mesh.part_ids[i] = mesh.material_ids[i] % 8;
  RenderScene scene(std::move(mesh));
  SceneTransforms t;
  t.parts.assign(scene.num_parts(), Eigen::Matrix4d::Identity());
  double total = 0;
  int k = 0;
  for (auto _ : state) {
    for (auto& p : t.parts) p(0, 3) = 1e-3 * (++k % 7);
    const auto t0 = std::chrono::steady_clock::now();
    scene.SetTransforms(t);
    total += std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() - t0).count();
  }
  state.counters["render_set_transforms_ms"] = total / state.iterations();
  state.counters["parts"] = scene.num_parts();
}
BENCHMARK(BM_SetTransforms)->Unit(benchmark::kMillisecond)->UseRealTime();

}  // namespace
}  // namespace viewaug

BENCHMARK_MAIN();
