// 2D-to-3D alignment on viewbench-cars (paper Sec. 6.3 protocol on our stand-in benchmark):
// CAD database = the benchmark's 7 models; alignment sees the photo and the box only. Over
// train_side and the first ALIGN_BENCH_TEST_POS images of test_pos, for each method
//   nn (nearest luminance FHOG sample), lda (luminance LDA only), coarse (luminance + mask LDA),
//   fine (simulated annealing), part (per-part annealing)
// it prints mean mask IoU vs SegmentationObject, median azimuth error and the share within 30
// degrees, median elevation error and seconds per object, and the paper's two other metrics
// against each annotation's ground-truth alignment (<shape> stretched, <viewpoint> camera; see
// augment/align/metrics.h): normal-aware IoU and the novel-view similarity. Emitted as counters
// align_iou_<stage>, align_niou_<stage>, align_novel_view_<stage>, align_az_median_deg_<stage>,
// align_az_within30_<stage>, align_el_median_deg_<stage>, align_<stage>_s (plus
// align_iou_query_<stage>: IoU against the query mask the method sees).
//
// Environment: ALIGN_BENCH_ROOT (the benchmark folder, default SHARED/benchmarks/viewbench-cars),
// ALIGN_BENCH_SAMPLES (shape-view samples per shape, default 128),
// ALIGN_BENCH_CELLS (HOG cells per template, default 150), ALIGN_BENCH_TEST_POS (default 30),
// ALIGN_BENCH_CACHE (folder for the LDA statistics and the database, default
// /tmp/viewaug-align-bench; delete it to rebuild), ALIGN_BENCH_MASK (grabcut | box),
// ALIGN_BENCH_RENDER_SIZE (AlignmentOptions::render_size, the annealing renders' longest side;
// unset = its default), ALIGN_BENCH_NORMALIZE (0 | 1), ALIGN_BENCH_MASK_IOU, ALIGN_BENCH_BORDER and ALIGN_BENCH_PRIOR (weights): the
// annealing cost (AlignCostOptions; unset = its defaults), ALIGN_BENCH_OUT (folder: per object
// a PNG with the photo, the query mask and each stage's overlay, and objects.csv with every
// object's figures per stage).
// Objects are aligned one after another (each stage's renders use both cores), so the seconds are
// per object on this machine; align_<stage>_cpu_s is the process CPU time of the stage (all
// threads), which a loaded machine inflates less than the wall time.
#include <algorithm>
#include <chrono>
#include <cstdio>
#include <cstdlib>
#include <filesystem>
#include <map>

#include <benchmark/benchmark.h>

#include <fstream>

#include <opencv2/imgproc.hpp>

#include "augment/align/align.h"
#include "augment/align/metrics.h"
#include "augment/mesh/import.h"
#include "augment/align/shapeview_db.h"
#include "core/error.h"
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
  const std::filesystem::path root =
      EnvStr("ALIGN_BENCH_ROOT", (std::filesystem::path(VIEWAUG_SHARED_DIR) / "benchmarks/viewbench-cars").string());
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
  align.render_size = EnvInt("ALIGN_BENCH_RENDER_SIZE", align.render_size);
  AlignCostOptions cost;
  cost.normalize = EnvInt("ALIGN_BENCH_NORMALIZE", cost.normalize) != 0;
  cost.mask_iou_weight = std::atof(EnvStr("ALIGN_BENCH_MASK_IOU", std::to_string(cost.mask_iou_weight)).c_str());
  cost.border_weight = std::atof(EnvStr("ALIGN_BENCH_BORDER", std::to_string(cost.border_weight)).c_str());
  cost.prior_weight = std::atof(EnvStr("ALIGN_BENCH_PRIOR", std::to_string(cost.prior_weight)).c_str());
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
    std::map<std::string, std::vector<double>> iou, qiou, niou, nvd, az, el, secs, cpu;
    std::vector<double> mask_iou, mask_s;
    const std::string out_dir = EnvStr("ALIGN_BENCH_OUT", "");
    std::ofstream csv;
    if (!out_dir.empty()) {
      std::filesystem::create_directories(out_dir);
      csv.open(std::filesystem::path(out_dir) / "objects.csv");
      csv << "set,image,stage,iou,iou_query,normal_iou,novel_view,az_err,el_err,score,start_score,seconds\n";
    }
    std::map<std::string, std::shared_ptr<const Mesh>> truth_meshes;
    for (const Query& qr : queries) {
      const ImageRecord& rec = qr.ds->images[qr.image];
      AlignQuery q;
      q.photo = ReadImage(qr.ds->ImagePath(rec));
      q.box = rec.objects[0].box;
      q.image_id = rec.id;
      q.class_name = "car";
      AlignStages st;
      st.baselines = true;
      const Alignment a = AlignObject(db, lib, q, align, 1, st, env, cost);
      const cv::Mat gt = ReadIndexMask(qr.ds->SegmentationPath(rec.id)) == 1;
      const cv::Mat qmask = QueryMask(q.photo, q.box, align.mask);
      mask_iou.push_back(MaskIoU(qmask, gt));
      mask_s.push_back(a.mask_seconds);
      const ViewParams& truth = *rec.objects[0].viewpoint;
      // The ground-truth alignment: the photographed model, stretched, seen from <viewpoint>.
      const ShapeRef& ref = *rec.objects[0].shape;
      auto& tm = truth_meshes[ref.model];
      if (!tm) tm = std::make_shared<const Mesh>(LoadMesh(ref.model));
      PlacedShape truth_shape;
      truth_shape.mesh = tm.get();
      truth_shape.scale = ref.stretch;
      truth_shape.camera = CameraFromView(truth, ref.stretch.cwiseProduct(tm->Bounds().Center().cast<double>()),
                                          q.photo.cols, q.photo.rows);
      std::vector<cv::Mat> tiles = {q.photo.clone()};
      {
        cv::Mat m;
        cv::cvtColor(qmask * 255, m, cv::COLOR_GRAY2BGR);
        tiles.push_back(m);
      }
      for (const auto& s : a.stages) {
        const auto mesh = lib.Get(s.shape);
        const AlignedRender ar = RenderAlignment(*mesh, s.camera, s.scale, s.parts, out_dir.empty() ? cv::Mat() : q.photo);
        iou[s.name].push_back(MaskIoU(ar.mask, gt));
        qiou[s.name].push_back(MaskIoU(ar.mask, qmask));
        const Eigen::Vector3d centre = s.scale.cwiseProduct(mesh->Bounds().Center().cast<double>());
        const ViewParams v = ViewFromCamera(s.camera, centre);
        az[s.name].push_back(AzimuthErrorDeg(v.azimuth, truth.azimuth));
        el[s.name].push_back(std::abs(v.elevation - truth.elevation));
        secs[s.name].push_back(s.seconds);
        cpu[s.name].push_back(s.cpu_seconds);
        PlacedShape found;
        found.mesh = mesh.get();
        found.camera = s.camera;
        found.scale = s.scale;
        found.parts = s.parts;
        const AlignmentScores sc = CompareAlignments(truth_shape, found, q.photo);
        niou[s.name].push_back(sc.normal_iou);
        nvd[s.name].push_back(sc.novel_view);
        if (csv.is_open())
          csv << qr.ds->set << "," << rec.id << "," << s.name << "," << iou[s.name].back() << ","
              << qiou[s.name].back() << "," << sc.normal_iou << "," << sc.novel_view << "," << az[s.name].back()
              << "," << el[s.name].back() << "," << s.score << "," << s.start_score << "," << s.seconds << "\n";
        if (!out_dir.empty() && s.name != "nn" && s.name != "lda") {
          cv::Mat o = ar.overlay.clone();
          cv::putText(o, Str(s.name, " IoU ", cv::format("%.3f", iou[s.name].back())), {8, 24}, cv::FONT_HERSHEY_SIMPLEX, 0.7,
                      {0, 255, 255}, 2);
          tiles.push_back(o);
        }
      }
      if (!out_dir.empty()) {
        for (auto& t : tiles) cv::resize(t, t, cv::Size(q.photo.cols / 2 * 2 * 3 / 4, q.photo.rows / 2 * 2 * 3 / 4));
        cv::Mat row;
        cv::hconcat(tiles, row);
        WriteImage((std::filesystem::path(out_dir) / (qr.ds->set + "_" + rec.id + ".png")).string(), row);
      }
    }
    std::printf("%zu objects (train_side %zu + test_pos %d); query mask (%s) mean IoU %.3f, %.3f s/object\n",
                queries.size(), side.images.size(), std::min<int>(test_pos, test.images.size()),
                align.mask.c_str(), Mean(mask_iou), Mean(mask_s));
    std::printf("cost: %s FHOG terms, pixel mask term weight %g, border weight %g; render_size %d\n",
                cost.normalize ? "normalised" : "raw", cost.mask_iou_weight, cost.border_weight, align.render_size);
    std::printf("%-7s %9s %9s %9s %9s %10s %7s %10s %10s %10s\n", "stage", "mean IoU", "IoU(qry)", "n-IoU",
                "novel-v", "median az", "az<=30", "median el", "s/object", "cpu s/obj");
    for (const auto& n : names) {
      double m = 0, within = 0, s = 0;
      for (double v : iou[n]) m += v;
      for (double v : az[n]) within += v <= 30;
      for (double v : secs[n]) s += v;
      const double k = std::max<size_t>(1, iou[n].size());
      std::printf("%-7s %9.3f %9.3f %9.3f %9.3f %10.1f %6.0f%% %10.1f %10.3f %10.3f\n", n.c_str(), m / k,
                  Mean(qiou[n]), Mean(niou[n]), Mean(nvd[n]), Median(az[n]), 100 * within / k, Median(el[n]), s / k,
                  Mean(cpu[n]));
      state.counters["align_" + n + "_cpu_s"] = Mean(cpu[n]);
      state.counters["align_iou_" + n] = m / k;
      state.counters["align_iou_query_" + n] = Mean(qiou[n]);
      state.counters["align_niou_" + n] = Mean(niou[n]);
      state.counters["align_novel_view_" + n] = Mean(nvd[n]);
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
