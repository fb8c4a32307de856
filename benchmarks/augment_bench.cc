// The whole augmentation pipeline on viewbench-cars train_side (26 images) with 28 views each:
// datasets_manifest/examples/viewbench-cars.json restricted to train_side, with its settings:
// the paper's alignment (alignment.source "align": grabcut query mask, coarse LDA, fine and
// per-part annealing) and the manifest's synthesis method and composite mode (at the time of
// writing reflectance-map at 512 px, paste-inpainted), VOC + COCO + YOLO output.
//
// Counters:
//   augment_side_28_s    wall seconds of one RunAugmentation (2 cores unless told otherwise):
//                        INCLUDED: manifest checks, loading the shape-view database file,
//                        reading photos and meshes, aligning all 26 objects, sampling and fitting
//                        the 728 views, synthesis, compositing, JPEG/XML/provenance writing and
//                        the dataset files (sets, originals, COCO, YOLO, summary, contact sheet).
//                        NOT INCLUDED: the off-line phase (LDA statistics and building the
//                        database, cached in AUGMENT_BENCH_CACHE and built on the first run
//                        only), and any reuse: every repetition starts from an empty output.
//   augment_views_per_s  synthetic images written per wall second of that run.
//   augment_stage_<s>_s  seconds per stage from timing.json (read, align, fit, synthesize,
//                        composite, write: summed over threads; finalize: wall).
// Environment: AUGMENT_BENCH_SAMPLES (shape-view samples per CAD shape, default 64 like
// scripts/bench.sh's align_bench; the example manifest asks for 256), AUGMENT_BENCH_CACHE
// (default /tmp/viewaug-augment-bench; the database and statistics of ALIGN_BENCH_CACHE /
// /tmp/viewaug-align-bench are reused when built with the same settings), AUGMENT_BENCH_VIEWS
// (default 28), AUGMENT_BENCH_THREADS (default 0 = all cores), AUGMENT_BENCH_RENDER_SIZE
// (alignment.render_size; unset = the manifest's).
#include <chrono>
#include <cstdio>
#include <cstdlib>
#include <filesystem>

#include <benchmark/benchmark.h>
#include <nlohmann/json.hpp>

#include "augment/pipeline/align_setup.h"
#include "augment/align/shapeview_db.h"
#include "augment/pipeline/augment.h"
#include "core/io.h"
#include "core/log.h"
#include "core/parallel.h"
#include "datasets_manifest/manifest.h"
#include "detectors/lda/whitening.h"

namespace viewaug {
namespace {

namespace fs = std::filesystem;

int EnvInt(const char* name, int def) {
  const char* v = std::getenv(name);
  return v ? std::atoi(v) : def;
}
std::string EnvStr(const char* name, const std::string& def) {
  const char* v = std::getenv(name);
  return v ? v : def;
}

// The database the manifest's alignment needs, built once: reuses align_bench's files when they
// were made with the same settings (same defaults, same seed), else builds and caches it.
std::string EnsureDatabase(const Manifest& m, const fs::path& cache) {
  const std::string name = "shapeview_" + std::to_string(m.alignment.hog_cells) + "_" +
                           std::to_string(m.alignment.samples_per_shape) + ".db";
  const fs::path db = cache / name;
  const fs::path stats = cache / "lda_stats.bin";
  const fs::path align_cache = EnvStr("ALIGN_BENCH_CACHE", "/tmp/viewaug-align-bench");
  std::error_code ec;
  for (const auto& [mine, theirs] : {std::pair{db, align_cache / name}, std::pair{stats, align_cache / "lda_stats.bin"}})
    if (!fs::exists(mine, ec) && fs::exists(theirs, ec)) fs::copy_file(theirs, mine, ec);
  if (fs::exists(db, ec)) return db.string();
  std::printf("building the shape-view database %s (once)\n", db.c_str());
  const LdaStats s = LoadOrLearnLdaStats(m, stats.string(), true);
  const LdaWhitener img(s.image, m.alignment.lda_regularization), msk(s.mask, m.alignment.lda_regularization);
  std::vector<ShapeViewShape> shapes;
  for (const auto& c : m.classes)
    for (const auto& model : c.models) shapes.push_back({c.name, model, c.parts});
  SaveShapeViewDatabase(db.string(), BuildShapeViewDatabase(shapes, m.alignment, AlignBuildOptions(m), img, msk, m.seed));
  return db.string();
}

void BM_AugmentSide28(benchmark::State& state) {
  const fs::path shared = fs::path(VIEWAUG_SHARED_DIR) / "benchmarks/viewbench-cars";
  const fs::path example = fs::path(VIEWAUG_SOURCE_DIR) / "datasets_manifest/examples/viewbench-cars.json";
  if (!fs::exists(shared / "Annotations") || !fs::exists(example)) {
    state.SkipWithError("viewbench-cars or the example manifest not found");
    return;
  }
  SetLogLevel(LogLevel::kWarning);
  const fs::path cache = EnvStr("AUGMENT_BENCH_CACHE", "/tmp/viewaug-augment-bench");
  fs::create_directories(cache);
  const fs::path work = cache / "run";
  fs::create_directories(work);
  // The example manifest, train_side only, with absolute paths and the cached database.
  nlohmann::json j = nlohmann::json::parse(ReadFile(example));
  j.erase("$schema");
  j["datasets"][0]["root"] = fs::canonical(shared).string();
  j["sets"]["augment"] = {"train_side"};
  j["output"]["dir"] = (work / "out").string();
  j["alignment"]["samples_per_shape"] = EnvInt("AUGMENT_BENCH_SAMPLES", 64);
  if (std::getenv("AUGMENT_BENCH_RENDER_SIZE")) j["alignment"]["render_size"] = EnvInt("AUGMENT_BENCH_RENDER_SIZE", 160);
  j["views"]["count"] = EnvInt("AUGMENT_BENCH_VIEWS", 28);
  WriteFileAtomic(work / "m.json", j.dump(2));
  {
    const Manifest m0 = LoadManifest(work / "m.json");
    j["alignment"]["database"] = EnsureDatabase(m0, cache);
    WriteFileAtomic(work / "m.json", j.dump(2));
  }
  const Manifest m = LoadManifest(work / "m.json");
  ThreadScope threads(EnvInt("AUGMENT_BENCH_THREADS", 0));
  for (auto _ : state) {
    fs::remove_all(m.OutputDir());
    AugmentRunOptions o;
    o.quiet = true;
    const auto t0 = std::chrono::steady_clock::now();
    const AugmentSummary s = RunAugmentation(m, o);
    const double secs = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
    state.SetIterationTime(secs);
    const nlohmann::json t = nlohmann::json::parse(ReadFile(m.OutputDir() / "timing.json"));
    std::printf("%d objects, %d aligned, %d skipped, %d views in %.1f s (%.2f views/s; %s, %s; %d samples per shape, %d threads)\n",
                s.objects, s.aligned, s.skipped, s.views_written, secs, s.views_written / secs,
                EnumName(m.synthesis.method), EnumName(m.composite.mode), m.alignment.samples_per_shape, MaxThreads());
    for (const auto& p : s.problems) std::printf("  %s\n", p.c_str());
    std::printf("stage seconds (summed over threads; finalize wall): %s\n", t.dump().c_str());
    state.counters["augment_side_28_s"] = secs;
    state.counters["augment_views_per_s"] = s.views_written / secs;
    state.counters["augment_views"] = s.views_written;
    state.counters["augment_skipped"] = s.skipped;
    for (const char* k : {"read", "align", "fit", "synthesize", "composite", "write", "finalize"})
      state.counters[std::string("augment_stage_") + k + "_s"] = t.value(std::string(k) + "_s", 0.0);
  }
}
BENCHMARK(BM_AugmentSide28)->Iterations(1)->UseManualTime()->Unit(benchmark::kSecond);

}  // namespace
}  // namespace viewaug

BENCHMARK_MAIN();
