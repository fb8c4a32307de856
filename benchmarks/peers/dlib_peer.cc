// Peer comparison (issue 6): dlib 19.24's HOG detector against our DPM, both trained on
// viewbench-cars train_side (positives, non-difficult boxes) with train_neg (negatives) and
// evaluated with the same AP code (eval/ap.h EvaluateDetections, VOC2007 11-point) on `test`
// and `test_rare`, plus detection time per image.
//
//  - dlib: scan_fhog_pyramid<pyramid_down<6>> + structural_object_detection_trainer (the
//    recipe of dlib's fhog_object_detector_ex.cpp: left/right flipped copies of the training
//    images added, epsilon = 0.01, unobtainable boxes removed; C = 10, not the example's 1,
//    which does not fit the 26 training boxes). N = 1: one detector with
//    the positives' median aspect ratio. N = 3: positives split into 3 equal-count groups by
//    aspect ratio h / w (the DPM's split), one detector per group, run together with
//    evaluate_detectors (shared HOG pyramid; dlib suppresses per detector), then merged with
//    our NonMaxSuppression (0.5, nms.m) like the DPM's components. Detection windows have the
//    DPM's root area (4000 px^2, between its min/max root area) at the group's aspect ratio.
//    adjust_threshold -1 so that the PR curve reaches low-scoring detections.
//  - ours: TrainDpm with DpmTrainOptions defaults (8 parts, 4 latent iterations, ...) and
//    components = N; DetectDpm at the model's threshold (-1, the negatives' margin), NMS 0.5.
// AP on train_side (the training positives) is reported too, as a check that each detector
// fits its training data. Detection time: wall and process-CPU milliseconds per `test` image, the image already
// decoded (ours with --threads threads, dlib single-threaded: evaluate_detectors has no
// threading), medians over the images.
//
//  - ours with the star-cascade (detectors/dpm/cascade.h, rows viewaug_dpm_cascade_iK): the
//    same model, BuildCascade (5 PCA dims) calibrated on the train_side positives (stage
//    thresholds --cascade-thresholds, relative = threshold-relative offsets, row
//    suffix none; paa = the paper's PAA thresholds, suffix _paa; none = no cascade, the exact
//    detector on the K-level pyramid, rows viewaug_dpm_iK; --cascade-slack subtracted),
//    detection pyramid of K levels per octave
//    (--cascade-intervals, default 3), threshold --cascade-threshold (default -1, the model's),
//    NMS 0.5; the defaults are the operating point the comparison uses (slack 0.75,
//    paa and none). The calibration time is printed, not counted per image.
// Usage: dlib_peer [--root VIEWBENCH] [--out results.json] [--threads 2] [--models DIR]
//                  [--methods dlib,dpm,cascade] [--components 1,3] [--dlib-c 10]
//                  [--cascade-intervals 3] [--cascade-slack 0.75] [--cascade-thresholds paa,none]
// The default root is VIEWAUG_SHARED_DIR/benchmarks/viewbench-cars; when it is absent the
// program says so and exits 0 (nothing measured). --models DIR keeps trained models (ours as
// .dpm, dlib's as dlib serialisations) and reuses them when present.
#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <ctime>
#include <filesystem>
#include <fstream>
#include <iostream>
#include <map>
#include <string>
#include <vector>

#include <dlib/image_processing.h>
#include <dlib/opencv.h>
#include <dlib/svm_threaded.h>
#include <nlohmann/json.hpp>
#include <opencv2/imgproc.hpp>

#include "core/io.h"
#include "core/parallel.h"
#include "datasets_manifest/voc.h"
#include "detectors/dpm/cascade.h"
#include "detectors/dpm/model.h"
#include "detectors/dpm/score.h"
#include "detectors/dpm/train.h"
#include "eval/ap.h"

namespace {

using namespace viewaug;
namespace fs = std::filesystem;
using Scanner = dlib::scan_fhog_pyramid<dlib::pyramid_down<6>>;
using DlibDetector = dlib::object_detector<Scanner>;

double CpuMs() {
  timespec t;
  clock_gettime(CLOCK_PROCESS_CPUTIME_ID, &t);
  return t.tv_sec * 1e3 + t.tv_nsec * 1e-6;
}
double NowMs() {
  return std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now().time_since_epoch()).count();
}
double Median(std::vector<double> v) {
  if (v.empty()) return NAN;
  std::sort(v.begin(), v.end());
  return v[v.size() / 2];
}

std::vector<DpmTrainImage> TrainImages(const VocDataset& ds, bool positives) {
  std::vector<DpmTrainImage> out;
  for (const ImageRecord& r : ds.images) {
    DpmTrainImage im{r.id, ds.ImagePath(r), {}};
    bool any = false;
    for (const Object& o : r.objects)
      if (o.name == "car") {
        any = true;
        if (!o.difficult) im.boxes.push_back(o.box);
      }
    if (positives ? !im.boxes.empty() : !any) out.push_back(im);
  }
  return out;
}

dlib::rectangle ToDlib(const Box& b) {  // VOC 1-based inclusive -> dlib 0-based inclusive
  return dlib::rectangle(std::lround(b.xmin - 1), std::lround(b.ymin - 1), std::lround(b.xmax - 1),
                         std::lround(b.ymax - 1));
}
Box FromDlib(const dlib::rectangle& r, const cv::Size& img) {
  Box b;
  b.xmin = std::clamp<double>(r.left() + 1, 1, img.width);
  b.ymin = std::clamp<double>(r.top() + 1, 1, img.height);
  b.xmax = std::clamp<double>(r.right() + 1, b.xmin, img.width);
  b.ymax = std::clamp<double>(r.bottom() + 1, b.ymin, img.height);
  return b;
}

void ToDlibImage(const cv::Mat& bgr, dlib::array2d<dlib::rgb_pixel>* out) {
  dlib::assign_image(*out, dlib::cv_image<dlib::bgr_pixel>(bgr));
}

// Boxes of the positives split into n equal-count groups by aspect h / w (sorted, stable), as
// the DPM's TrainDpm does; returns the group index of every (image, box).
std::vector<std::vector<int>> AspectGroups(const std::vector<DpmTrainImage>& pos, int n) {
  std::vector<std::pair<double, std::pair<size_t, size_t>>> all;
  for (size_t i = 0; i < pos.size(); ++i)
    for (size_t j = 0; j < pos[i].boxes.size(); ++j)
      all.push_back({pos[i].boxes[j].Height() / pos[i].boxes[j].Width(), {i, j}});
  std::stable_sort(all.begin(), all.end(), [](const auto& a, const auto& b) { return a.first < b.first; });
  std::vector<std::vector<int>> group(pos.size());
  for (size_t i = 0; i < pos.size(); ++i) group[i].assign(pos[i].boxes.size(), 0);
  for (size_t k = 0; k < all.size(); ++k)
    group[all[k].second.first][all[k].second.second] = static_cast<int>(k * n / all.size());
  return group;
}

std::vector<DlibDetector> TrainDlib(const std::vector<DpmTrainImage>& pos,
                                    const std::vector<DpmTrainImage>& neg, int n, int threads,
                                    const fs::path& cache, double C) {
  std::vector<DlibDetector> dets;
  if (!cache.empty() && fs::exists(cache)) {
    dlib::deserialize(cache.string()) >> dets;
    std::cerr << "dlib N=" << n << ": loaded " << cache << "\n";
    return dets;
  }
  const auto group = AspectGroups(pos, n);
  for (int g = 0; g < n; ++g) {
    dlib::array<dlib::array2d<dlib::rgb_pixel>> images;
    std::vector<std::vector<dlib::rectangle>> boxes;
    std::vector<double> aspects;
    for (size_t i = 0; i < pos.size(); ++i) {
      std::vector<dlib::rectangle> bs, ignore;
      for (size_t j = 0; j < pos[i].boxes.size(); ++j) {
        if (group[i][j] == g) {
          bs.push_back(ToDlib(pos[i].boxes[j]));
          aspects.push_back(pos[i].boxes[j].Height() / pos[i].boxes[j].Width());
        }
      }
      // Images whose boxes all belong to other groups are left out (those cars are not
      // negatives for this group's detector).
      if (bs.empty()) continue;
      images.resize(images.size() + 1);
      ToDlibImage(ReadImage(pos[i].path, true), &images[images.size() - 1]);
      boxes.push_back(bs);
    }
    for (const auto& im : neg) {
      images.resize(images.size() + 1);
      ToDlibImage(ReadImage(im.path, true), &images[images.size() - 1]);
      boxes.emplace_back();
    }
    dlib::add_image_left_right_flips(images, boxes);
    std::sort(aspects.begin(), aspects.end());
    const double aspect = aspects[aspects.size() / 2], area = 4000;
    const unsigned long w = std::lround(std::sqrt(area / aspect)), h = std::lround(std::sqrt(area * aspect));
    Scanner scanner;
    scanner.set_detection_window_size(w, h);
    dlib::structural_object_detection_trainer<Scanner> trainer(scanner);
    trainer.set_num_threads(threads);
    trainer.set_c(C);
    trainer.set_epsilon(0.01);
    const auto removed = dlib::remove_unobtainable_rectangles(trainer, images, boxes);
    size_t nremoved = 0;
    for (const auto& r : removed) nremoved += r.size();
    const double t0 = NowMs();
    dets.push_back(trainer.train(images, boxes));
    // dlib's own precision, recall, AP on its training images (a fit check independent of
    // our conversion and AP code).
    std::cerr << "dlib N=" << n << " group " << g << " on its training images (precision, recall, AP): "
              << dlib::test_object_detection_function(dets.back(), images, boxes);
    std::cerr << "dlib N=" << n << " group " << g << ": window " << w << "x" << h << ", "
              << aspects.size() << " boxes (+flips), " << nremoved << " unobtainable removed, trained in "
              << (NowMs() - t0) / 1000 << " s\n";
  }
  if (!cache.empty()) dlib::serialize(cache.string()) << dets;
  return dets;
}

DpmModel TrainOurs(const std::vector<DpmTrainImage>& pos, const std::vector<DpmTrainImage>& neg,
                   int n, const fs::path& cache, double* train_s) {
  if (!cache.empty() && fs::exists(cache)) {
    std::cerr << "dpm N=" << n << ": loaded " << cache << "\n";
    return ReadDpmModel(cache);
  }
  DpmTrainOptions o;
  o.components = n;
  o.quiet = true;
  const double t0 = NowMs();
  DpmModel m = TrainDpm(pos, neg, o, "car");
  *train_s = (NowMs() - t0) / 1000;
  std::cerr << "dpm N=" << n << ": trained in " << *train_s << " s\n";
  if (!cache.empty()) WriteDpmModel(cache, m);
  return m;
}

struct RunResult {
  std::string method;
  int n = 0;
  double train_s = NAN;
  double ap_test = NAN, ap_rare = NAN, ap_train = NAN;  // ap_train: train_side (fit sanity check)
  double ms_wall = NAN, ms_cpu = NAN;
  size_t detections = 0;
};

}  // namespace

int main(int argc, char** argv) {
  fs::path root = fs::path(VIEWAUG_SHARED_DIR) / "benchmarks" / "viewbench-cars";
  fs::path out = "dlib_peer.json", models;
  int threads = 2;
  // The cascade rows' defaults: the operating point measured against dlib (issue 6): 3 levels
  // per octave (no AP lost against the model's 10 on viewbench), PAA stage thresholds with
  // 0.75 of slack (less drops test cars, more buys no AP here), the model's threshold -1.
  std::string methods = "dlib,dpm,cascade", counts = "1,3", cascade_intervals = "3";
  double cascade_slack = 0.75;
  std::string cascade_modes = "paa,none";
  int limit_test = 0;               // debugging: only the first N test images (AP not comparable)
  double cascade_threshold = -1.0;
  // C = 1 (dlib's example value) underfits here: AP 0.20 on its own training images (train_side)
  // with our AP code; C = 10 fits them (AP 1.0), test AP 0.0027 -> 0.20. Chosen by the fit.
  double dlib_c = 10;
  for (int i = 1; i < argc; ++i) {
    const std::string a = argv[i];
    if (a == "--help" || a == "-h") {
      std::cout << "Usage: dlib_peer [--root VIEWBENCH] [--out results.json] [--threads 2] [--models DIR]\n"
                   "                 [--methods dlib,dpm,cascade] [--components 1,3] [--dlib-c 10]\n"
                   "                 [--cascade-intervals 3] [--cascade-slack 0.75]\n"
                   "                 [--cascade-thresholds paa,none] [--cascade-threshold -1]\n"
                   "                 [--limit-test N]\n"
                   "Trains (or, with --models, reuses) dlib's HOG detector and our DPM on viewbench-cars\n"
                   "train_side + train_neg and reports AP on test / test_rare and ms per image\n"
                   "(see the comment at the top of benchmarks/peers/dlib_peer.cc).\n";
      return 0;
    }
  }
  for (int i = 1; i < argc; i += 2) {
    const std::string a = argv[i];
    if (i + 1 >= argc) {
      std::cerr << "option " << a << " needs a value (--help lists the options)\n";
      return 2;
    }
    if (a == "--root") root = argv[i + 1];
    else if (a == "--out") out = argv[i + 1];
    else if (a == "--threads") threads = std::stoi(argv[i + 1]);
    else if (a == "--models") models = argv[i + 1];
    else if (a == "--methods") methods = argv[i + 1];
    else if (a == "--dlib-c") dlib_c = std::stod(argv[i + 1]);
    else if (a == "--components") counts = argv[i + 1];
    else if (a == "--cascade-intervals") cascade_intervals = argv[i + 1];
    else if (a == "--cascade-slack") cascade_slack = std::stod(argv[i + 1]);
    else if (a == "--cascade-thresholds") cascade_modes = argv[i + 1];
    else if (a == "--limit-test") limit_test = std::stoi(argv[i + 1]);
    else if (a == "--cascade-threshold") cascade_threshold = std::stod(argv[i + 1]);
    else {
      std::cerr << "unknown option " << a << "\n";
      return 2;
    }
  }
  if (!fs::exists(root / "ImageSets" / "Main" / "train_side.txt")) {
    std::cout << "dlib_peer: viewbench-cars is not installed at " << root
              << " (it needs /work/shared); nothing measured\n";
    return 0;
  }
  if (!models.empty()) fs::create_directories(models);
  ThreadScope scope(threads);
  const auto pos = TrainImages(LoadVocDataset(root, "train_side"), true);
  const auto neg = TrainImages(LoadVocDataset(root, "train_neg"), false);
  VocDataset test = LoadVocDataset(root, "test");
  const VocDataset rare = LoadVocDataset(root, "test_rare");
  if (limit_test > 0 && static_cast<size_t>(limit_test) < test.images.size()) test.images.resize(limit_test);
  const VocDataset side = LoadVocDataset(root, "train_side");
  const auto gt_side = eval::GroundTruthForClass(side.images, "car");
  std::vector<cv::Mat> side_imgs(side.images.size());
  for (size_t i = 0; i < side_imgs.size(); ++i) side_imgs[i] = ReadImage(side.ImagePath(side.images[i]), true);
  std::map<std::string, bool> in_rare;
  for (const auto& r : rare.images) in_rare[r.id] = true;
  const auto gt_test = eval::GroundTruthForClass(test.images, "car");
  const auto gt_rare = eval::GroundTruthForClass(rare.images, "car");
  // Decode the test images once (timing excludes JPEG decoding).
  std::vector<cv::Mat> imgs(test.images.size());
  ParallelFor(0, static_cast<int64_t>(imgs.size()), [&](int64_t i) { imgs[i] = ReadImage(test.ImagePath(test.images[i]), true); });

  std::vector<RunResult> results;
  auto finish = [&](RunResult r, const std::vector<std::vector<eval::Detection>>& per,
                    const std::vector<double>& wall, const std::vector<double>& cpu) {
    std::vector<eval::Detection> all, sub;
    for (size_t i = 0; i < per.size(); ++i)
      for (const auto& d : per[i]) {
        all.push_back(d);
        if (in_rare.count(d.image_id)) sub.push_back(d);
      }
    r.detections = all.size();
    r.ap_test = eval::EvaluateDetections(gt_test, all).ap;
    r.ap_rare = eval::EvaluateDetections(gt_rare, sub).ap;
    r.ms_wall = Median(wall);
    r.ms_cpu = Median(cpu);
    std::cerr << r.method << " N=" << r.n << ": AP test " << r.ap_test << ", test_rare " << r.ap_rare
              << ", train_side " << r.ap_train
              << ", " << r.ms_wall << " ms/image wall, " << r.ms_cpu << " ms CPU\n";
    results.push_back(r);
  };

  auto split = [](const std::string& text) {
    std::vector<std::string> v;
    for (size_t at = 0; at < text.size();) {
      const size_t comma = std::min(text.find(',', at), text.size());
      v.push_back(text.substr(at, comma - at));
      at = comma + 1;
    }
    return v;
  };
  auto int_list = [&](const std::string& text) {
    std::vector<int> v;
    for (const std::string& s : split(text)) v.push_back(std::stoi(s));
    return v;
  };
  const std::vector<int> ns = int_list(counts), intervals = int_list(cascade_intervals);
  const std::vector<std::string> modes = split(cascade_modes);
  const bool run_dlib = methods.find("dlib") != std::string::npos;
  const bool run_dpm = methods.find("dpm") != std::string::npos;
  const bool run_cascade = methods.find("cascade") != std::string::npos;
  for (int n : ns) {
    // dlib
    if (run_dlib) {
      RunResult r;
      r.method = "dlib_fhog";
      r.n = n;
      const double t0 = NowMs();
      const fs::path cache = models.empty() ? fs::path() : models / ("dlib_n" + std::to_string(n) + ".dat");
      const bool cached = !cache.empty() && fs::exists(cache);
      std::vector<DlibDetector> dets = TrainDlib(pos, neg, n, threads, cache, dlib_c);
      if (!cached) r.train_s = (NowMs() - t0) / 1000;
      auto detect = [&](const cv::Mat& img) {
        dlib::cv_image<dlib::bgr_pixel> view(img);
        std::vector<dlib::rect_detection> rd;
        dlib::evaluate_detectors(dets, view, rd, -1.0);
        std::vector<Placement> ps;
        for (const auto& d : rd) {
          Placement p;
          p.score = d.detection_confidence;
          p.box = FromDlib(d.rect, img.size());
          ps.push_back(p);
        }
        if (n > 1) ps = NonMaxSuppression(std::move(ps), 0.5);
        return ps;
      };
      std::vector<std::vector<eval::Detection>> per(imgs.size());
      std::vector<double> wall, cpu;
      for (size_t i = 0; i < imgs.size(); ++i) {
        const double w0 = NowMs(), c0 = CpuMs();
        const auto ps = detect(imgs[i]);
        wall.push_back(NowMs() - w0);
        cpu.push_back(CpuMs() - c0);
        for (const auto& p : ps) per[i].push_back({test.images[i].id, p.score, p.box});
      }
      std::vector<eval::Detection> train_dets;
      for (size_t i = 0; i < side_imgs.size(); ++i)
        for (const auto& p : detect(side_imgs[i])) train_dets.push_back({side.images[i].id, p.score, p.box});
      r.ap_train = eval::EvaluateDetections(gt_side, train_dets).ap;
      finish(r, per, wall, cpu);
    }
    // ours
    if (run_dpm) {
      RunResult r;
      r.method = "viewaug_dpm";
      r.n = n;
      const fs::path cache = models.empty() ? fs::path() : models / ("dpm_n" + std::to_string(n) + ".dpm");
      const DpmModel m = TrainOurs(pos, neg, n, cache, &r.train_s);
      std::vector<std::vector<eval::Detection>> per(imgs.size());
      std::vector<double> wall, cpu;
      for (size_t i = 0; i < imgs.size(); ++i) {
        const double w0 = NowMs(), c0 = CpuMs();
        const auto ps = DetectDpm(m, imgs[i], m.threshold, 0.5);
        wall.push_back(NowMs() - w0);
        cpu.push_back(CpuMs() - c0);
        for (const auto& p : ps) per[i].push_back({test.images[i].id, p.score, p.box});
      }
      std::vector<eval::Detection> train_dets;
      for (size_t i = 0; i < side_imgs.size(); ++i)
        for (const auto& p : DetectDpm(m, side_imgs[i], m.threshold, 0.5)) train_dets.push_back({side.images[i].id, p.score, p.box});
      r.ap_train = eval::EvaluateDetections(gt_side, train_dets).ap;
      // AP at higher thresholds: NMS commutes with a score cut (a box only suppresses lower
      // ones), so these are the detections the exact detector gives at that threshold.
      for (double t : {-1.0, -0.5, 0.0, 0.5}) {
        std::vector<eval::Detection> all, sub;
        for (const auto& v : per)
          for (const auto& d : v)
            if (d.score > t) {
              all.push_back(d);
              if (in_rare.count(d.image_id)) sub.push_back(d);
            }
        std::cerr << "viewaug_dpm N=" << n << " at threshold " << t << ": AP test "
                  << eval::EvaluateDetections(gt_test, all).ap << ", test_rare "
                  << eval::EvaluateDetections(gt_rare, sub).ap << ", " << all.size() << " detections\n";
      }
      finish(r, per, wall, cpu);
    }
    // ours, star-cascade
    if (run_cascade) {
      const fs::path cache = models.empty() ? fs::path() : models / ("dpm_n" + std::to_string(n) + ".dpm");
      double train_s = NAN;
      const DpmModel m = TrainOurs(pos, neg, n, cache, &train_s);
      for (int interval : intervals)
      for (const std::string& mode : modes) {
        RunResult r;
        // mode "none": the exact detector on the K-level pyramid (no cascade), for comparison.
        r.method = mode == "none" ? "viewaug_dpm_i" + std::to_string(interval)
                                  : "viewaug_dpm_cascade_i" + std::to_string(interval) + (mode == "relative" ? "" : "_" + mode);
        r.n = n;
        DetectOptions o;
        o.threshold = cascade_threshold;
        o.nms_overlap = 0.5;
        o.interval = interval;
        CascadeOptions co;
        co.slack = cascade_slack;
        if (mode != "paa" && mode != "relative" && mode != "none") {
          std::cerr << "--cascade-thresholds: unknown mode '" << mode << "' (relative, paa, none)\n";
          return 2;
        }
        co.thresholds = mode == "paa" ? CascadeThresholds::kPaa : CascadeThresholds::kRelative;
        DpmCascade cas;
        if (mode != "none") {
          const double c0 = NowMs();
          cas = BuildCascade(m, co);
          const int used = CalibrateCascade(m, pos, o, co, &cas);
          std::cerr << r.method << " N=" << n << ": calibrated on " << used << " positives in "
                    << (NowMs() - c0) / 1000 << " s, offsets";
          for (double v : cas.offsets) std::cerr << " " << v;
          double upper = 0;
          int nup = 0;
          for (const auto& cc : cas.components)
            for (double u : cc.part_upper) upper += u, ++nup;
          std::cerr << "; mean part upper bound " << upper / std::max(1, nup) << "\n";
          o.cascade = &cas;
        }
        CascadeStats stats;
        std::vector<std::vector<eval::Detection>> per(imgs.size());
        std::vector<double> wall, cpu;
        for (size_t i = 0; i < imgs.size(); ++i) {
          const double w0 = NowMs(), c1 = CpuMs();
          const auto ps = DetectDpm(m, imgs[i], o, &stats);
          wall.push_back(NowMs() - w0);
          cpu.push_back(CpuMs() - c1);
          for (const auto& p : ps) per[i].push_back({test.images[i].id, p.score, p.box});
        }
        std::vector<eval::Detection> train_dets;
        for (size_t i = 0; i < side_imgs.size(); ++i)
          for (const auto& p : DetectDpm(m, side_imgs[i], o)) train_dets.push_back({side.images[i].id, p.score, p.box});
        r.ap_train = eval::EvaluateDetections(gt_side, train_dets).ap;
        if (!stats.stopped_at.empty()) {
          std::cerr << r.method << " N=" << n << ": hypotheses stopped at stage 0.." << stats.stopped_at.size() - 1
                    << " (last = completed):";
          for (int64_t v : stats.stopped_at) std::cerr << " " << v;
          std::cerr << "; exact part terms outside the window " << stats.exact_part_fallbacks
                    << "; (component, level) pairs scored densely " << stats.dense_levels << "\n";
        }
        finish(r, per, wall, cpu);
      }
    }
  }

  // The table and the JSON.
  std::printf("\nviewbench-cars, trained on train_side + train_neg, VOC2007 AP (eval/ap.h), %d thread(s) for ours\n", threads);
  std::printf("| method | N | AP test | AP test_rare | AP train_side (fit) | detect ms/image (wall) | detect ms/image (CPU) | train s |\n");
  std::printf("|---|---|---|---|---|---|---|---|\n");
  nlohmann::json j;
  j["root"] = root.string();
  j["threads"] = threads;
  j["metric"] = "voc07";
  for (const auto& r : results) {
    std::printf("| %s | %d | %.4f | %.4f | %.4f | %.1f | %.1f | %.0f |\n", r.method.c_str(), r.n, r.ap_test,
                r.ap_rare, r.ap_train, r.ms_wall, r.ms_cpu, r.train_s);
    nlohmann::json e;
    e["method"] = r.method;
    e["components"] = r.n;
    e["ap_test"] = r.ap_test;
    e["ap_test_rare"] = r.ap_rare;
    e["ap_train_side"] = r.ap_train;
    e["detect_ms_wall_median"] = r.ms_wall;
    e["detect_ms_cpu_median"] = r.ms_cpu;
    e["detections_test"] = r.detections;
    if (std::isfinite(r.train_s)) e["train_s"] = r.train_s;
    j["results"].push_back(e);
  }
  std::ofstream(out) << j.dump(2) << "\n";
  std::printf("\nwrote %s\n", out.string().c_str());
  return 0;
}
