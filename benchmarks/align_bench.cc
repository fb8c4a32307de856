// 2D-to-3D alignment on viewbench-cars (paper Sec. 6.3 protocol on our stand-in benchmark):
// CAD database = the benchmark's 7 models; alignment sees the photo and the box only. Over
// train_side and the first ALIGN_BENCH_TEST_POS images of test_pos, for each method
//   nn (nearest luminance FHOG sample), lda (luminance LDA only), coarse (luminance + mask LDA),
//   fine (simulated annealing), part (per-part annealing)
// it prints mean mask IoU vs SegmentationObject, median azimuth error and the share within 30
// degrees, median elevation error and seconds per object, and emits them as counters
// align_iou_<stage>, align_az_median_deg_<stage>, align_el_median_deg_<stage>, align_<stage>_s.
//
// Environment: ALIGN_BENCH_SAMPLES (shape-view samples per shape, default 128),
// ALIGN_BENCH_CELLS (HOG cells per template, default 150), ALIGN_BENCH_TEST_POS (default 30),
// ALIGN_BENCH_CACHE (folder for the LDA statistics and the database, default
// /tmp/viewaug-align-bench; delete it to rebuild), ALIGN_BENCH_MASK (grabcut | box).
// Objects are aligned one after another (each stage's renders use both cores), so the seconds are
// per object on this machine.
#include <algorithm>
#include <chrono>
#include <cstdio>
#include <cstdlib>
#include <filesystem>
#include <map>

#include <benchmark/benchmark.h>

#include "augment/align/align.h"
#include "augment/align/shapeview_db.h"
#include "core/io.h"
#include "datasets_manifest/voc.h"
#include "detectors/lda/whitening.h"

namespace viewaug {
namespace {

int EnvInt(const char* name, int def) {
  const char* v = std::getenv(name);
  return v ? std::atoi(v) : def;
}
std::string EnvStr(const char* name, const std::string& def) {
  const char* v = std::getenv(name);
  return v ? v : def;
}
double Mean(const std::vector<double>& v) {
  double t = 0;
  for (double x : v) t += x;
  return v.empty() ? 0 : t / v.size();
}
double Median(std::vector<double> v) {
  if (v.empty()) return 0;
  std::sort(v.begin(), v.end());
  const size_t n = v.size();
  return n % 2 ? v[n / 2] : 0.5 * (v[n / 2 - 1] + v[n / 2]);
}

void BM_AlignViewbench(benchmark::State& state) {
  const std::filesystem::path root = std::filesystem::path(VIEWAUG_SHARED_DIR) / "benchmarks/viewbench-cars";
  if (!std::filesystem::exists(root / "Annotations")) {
    state.SkipWithError("viewbench-cars not found");
    return;
  }
  const int samples = EnvInt("ALIGN_BENCH_SAMPLES", 128);
  const int cells = EnvInt("ALIGN_BENCH_CELLS", 150);
  const int test_pos = EnvInt("ALIGN_BENCH_TEST_POS", 30);
  const std::filesystem::path cache = EnvStr("ALIGN_BENCH_CACHE", "/tmp/viewaug-align-bench");
  std::filesystem::create_directories(cache);
  AlignmentOptions align;
  align.samples_per_shape = samples;
  align.hog_cells = cells;
  align.mask = EnvStr("ALIGN_BENCH_MASK", "grabcut");
  const std::string envmap = "/usr/share/blender/datafiles/studiolights/world/forest.exr";
  const std::string env = std::filesystem::exists(envmap) ? envmap : "";
  for (auto _ : state) {
    const auto t_build = std::chrono::steady_clock::now();
    const std::string stats_path = (cache / "lda_stats.bin").string();
    LdaStats stats;
    if (std::filesystem::exists(stats_path)) {
      stats = LoadLdaStats(stats_path);
    } else {
      LdaLearnOptions lo;
      stats.image = LearnImageStats(DefaultLdaPhotos(), lo);
      stats.mask = LearnMaskStats(lo);
      SaveLdaStats(stats_path, stats);
    }
    const std::string db_path = (cache / ("shapeview_" + std::to_string(cells) + "_" + std::to_string(samples) + ".db")).string();
    ShapeViewDatabase db;
    if (std::filesystem::exists(db_path)) {
      db = LoadShapeViewDatabase(db_path);
    } else {
      const LdaWhitener img(stats.image, align.lda_regularization), msk(stats.mask, align.lda_regularization);
      DatabaseBuildOptions bo;
      bo.envmap = env;
      std::vector<ShapeViewShape> shapes;
      for (const char* m : {"sh3d:Scopia/peugeot-308", "sh3d:Scopia/seat_leon", "sh3d:Scopia/suv",
                            "sh3d:Scopia/smart-car", "sh3d:Scopia/chevrolet", "sh3d:KatorLegaz/VW-new-beetle",
                            "sh3d:KatorLegaz/concept-sedan-01v1"})
        shapes.push_back({"car", m, 8});
      db = BuildShapeViewDatabase(shapes, align, bo, img, msk, 1);
      SaveShapeViewDatabase(db_path, db);
    }
    const double build_s = std::chrono::duration<double>(std::chrono::steady_clock::now() - t_build).count();
    std::printf("database: %zu samples (%d per shape, ~%d cells), ready in %.1f s\n", db.samples.size(),
                samples, cells, build_s);
    ShapeLibrary lib(&db);

    struct Query {
      const VocDataset* ds;
      int image;
    };
    const VocDataset side = LoadVocDataset(root, "train_side");
    const VocDataset test = LoadVocDataset(root, "test_pos");
    std::vector<Query> queries;
    for (int i = 0; i < static_cast<int>(side.images.size()); ++i) queries.push_back({&side, i});
    for (int i = 0; i < std::min<int>(test_pos, test.images.size()); ++i) queries.push_back({&test, i});

    const std::vector<std::string> names = {"nn", "lda", "coarse", "fine", "part"};
    std::map<std::string, std::vector<double>> iou, az, el, secs;
    std::vector<double> mask_iou, mask_s;
    for (const Query& qr : queries) {
      const ImageRecord& rec = qr.ds->images[qr.image];
      AlignQuery q;
      q.photo = ReadImage(qr.ds->ImagePath(rec));
      q.box = rec.objects[0].box;
      q.image_id = rec.id;
      q.class_name = "car";
      AlignStages st;
      st.baselines = true;
      const Alignment a = AlignObject(db, lib, q, align, 1, st, env);
      const cv::Mat gt = ReadIndexMask(qr.ds->SegmentationPath(rec.id)) == 1;
      mask_iou.push_back(MaskIoU(QueryMask(q.photo, q.box, align.mask), gt));
      mask_s.push_back(a.mask_seconds);
      const ViewParams& truth = *rec.objects[0].viewpoint;
      for (const auto& s : a.stages) {
        const auto mesh = lib.Get(s.shape);
        iou[s.name].push_back(MaskIoU(RenderAlignment(*mesh, s.camera, s.scale, s.parts, cv::Mat()).mask, gt));
        const Eigen::Vector3d centre = s.scale.cwiseProduct(mesh->Bounds().Center().cast<double>());
        const ViewParams v = ViewFromCamera(s.camera, centre);
        az[s.name].push_back(AzimuthErrorDeg(v.azimuth, truth.azimuth));
        el[s.name].push_back(std::abs(v.elevation - truth.elevation));
        secs[s.name].push_back(s.seconds);
      }
    }
    std::printf("%zu objects (train_side %zu + test_pos %d); query mask (%s) mean IoU %.3f, %.3f s/object\n",
                queries.size(), side.images.size(), std::min<int>(test_pos, test.images.size()),
                align.mask.c_str(), Mean(mask_iou), Mean(mask_s));
    std::printf("%-7s %9s %12s %9s %12s %10s\n", "stage", "mean IoU", "median az", "az<=30", "median el", "s/object");
    for (const auto& n : names) {
      double m = 0, within = 0, s = 0;
      for (double v : iou[n]) m += v;
      for (double v : az[n]) within += v <= 30;
      for (double v : secs[n]) s += v;
      const double k = std::max<size_t>(1, iou[n].size());
      std::printf("%-7s %9.3f %12.1f %8.0f%% %12.1f %10.3f\n", n.c_str(), m / k, Median(az[n]),
                  100 * within / k, Median(el[n]), s / k);
      state.counters["align_iou_" + n] = m / k;
      state.counters["align_az_median_deg_" + n] = Median(az[n]);
      state.counters["align_az_within30_" + n] = within / k;
      state.counters["align_el_median_deg_" + n] = Median(el[n]);
      state.counters["align_" + n + "_s"] = s / k;
    }
    state.counters["align_objects"] = static_cast<double>(queries.size());
  }
}
BENCHMARK(BM_AlignViewbench)->Iterations(1)->Unit(benchmark::kSecond);

}  // namespace
}  // namespace viewaug

BENCHMARK_MAIN();
