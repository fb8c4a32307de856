// Tests of the fast detection paths (detectors/dpm/cascade.h): the single-position filter
// score against CorrelateBatch, the FHOG value bounds, the cascade without pruning against the
// exact detector (the branch and bound of the full part scores is exact), and on viewbench-cars
// a model with parts, calibrated on its training positives: the cascade's placements are exact
// placements with the exact scores, and most of the exact top detections are kept.
#include <algorithm>
#include <cmath>
#include <filesystem>
#include <iostream>
#include <map>
#include <numeric>
#include <tuple>

#include <gtest/gtest.h>
#include <opencv2/imgcodecs.hpp>
#include <opencv2/imgproc.hpp>

#include "core/io.h"
#include "core/rng.h"
#include "datasets_manifest/voc.h"
#include "detectors/dpm/cascade.h"
#include "detectors/dpm/model.h"
#include "detectors/dpm/score.h"
#include "detectors/dpm/train.h"

namespace viewaug {
namespace {

namespace fs = std::filesystem;

constexpr const char* kFruits = "/usr/share/doc/opencv-doc/examples/data/fruits.jpg";  // opencv-doc

// fruits.jpg at w x h; empty when it is absent or unreadable (callers skip and say so: a noise
// image in its place would change what the test checks without a word).
cv::Mat Photo(int w, int h) {
  cv::Mat img;
  if (fs::exists(kFruits)) img = cv::imread(kFruits, cv::IMREAD_COLOR);
  if (!img.empty()) cv::resize(img, img, cv::Size(w, h), 0, 0, cv::INTER_AREA);
  return img;
}

// Random 2-component (+ mirrors) model with 32-channel filters of FHOG-like scale.
DpmModel RandomModel(uint64_t seed, int parts) {
  Rng rng(seed);
  DpmModel m;
  m.class_name = "car";
  m.pad_x = 4;
  m.pad_y = 3;
  for (int k = 0; k < 2; ++k) {
    DpmComponent c;
    c.root = FhogMap(4 + k, 6 - k, kFhogChannels + 1);
    for (float& v : c.root.data) v = static_cast<float>(rng.Uniform(-0.05, 0.05));
    c.bias = rng.Uniform(-1, 1);
    for (int p = 0; p < parts; ++p) {
      DpmPart part;
      part.filter = FhogMap(4, 4, kFhogChannels + 1);
      for (float& v : part.filter.data) v = static_cast<float>(rng.Uniform(-0.05, 0.05));
      part.anchor_x = static_cast<int>(rng.UniformInt(2 * c.root.cols - 3));
      part.anchor_y = static_cast<int>(rng.UniformInt(2 * c.root.rows - 3));
      part.def = {rng.Uniform(-0.1, 0.1), rng.Uniform(0.01, 0.3), rng.Uniform(-0.1, 0.1), rng.Uniform(0.01, 0.3)};
      c.parts.push_back(part);
    }
    m.components.push_back(c);
    DpmComponent mirror = c;
    mirror.mirror_of = 2 * k;
    m.components.push_back(mirror);
  }
  SyncMirrors(&m);
  return m;
}

using Key = std::tuple<int, int, int, int>;  // component, level, ry, rx
Key KeyOf(const Placement& p) { return {p.component, p.level, p.ry, p.rx}; }

TEST(DpmCascade, ScoreFilterAtEqualsBatchedCorrelation) {
  Rng rng(3);
  FhogMap map(17, 23, kFhogChannels + 1);
  for (float& v : map.data) v = static_cast<float>(rng.Uniform(0, 0.4));
  for (int shape = 0; shape < 3; ++shape) {
    FhogMap f(3 + shape, 6 - shape, kFhogChannels + 1);
    for (float& v : f.data) v = static_cast<float>(rng.Uniform(-1, 1));
    std::vector<ScoreMap> out;
    CorrelateBatch(map, {&f}, &out);
    ASSERT_EQ(out.size(), 1u);
    for (int r = 0; r < out[0].rows; ++r)
      for (int c = 0; c < out[0].cols; ++c)
        ASSERT_EQ(ScoreFilterAt(map, f, r, c), out[0].at(r, c)) << "shape " << shape << " at " << r << "," << c;
  }
}

TEST(DpmCascade, FhogValuesWithinTheBounds) {
  // part_upper relies on these bounds: every value of a real pyramid is below them.
  const DpmModel m = RandomModel(1, 1);
  const cv::Mat photo = Photo(200, 150);
  if (photo.empty()) GTEST_SKIP() << kFruits << " is absent or unreadable (opencv-doc, scripts/setup.sh)";
  const FhogPyramid pyr = BuildDpmPyramid(photo, m);
  std::vector<float> mx(kFhogChannels + 1, 0.f);
  for (const FhogLevel& l : pyr.levels)
    for (size_t i = 0; i < l.map.data.size(); ++i) {
      const int k = static_cast<int>(i % l.map.channels);
      mx[k] = std::max(mx[k], l.map.data[i]);
    }
  for (int k = 0; k <= kFhogChannels; ++k) EXPECT_LE(mx[k], FhogChannelUpperBound(k)) << "channel " << k;
  // The orientation bound is attained up to ~10% on a photograph (not a vacuous bound).
  EXPECT_GT(*std::max_element(mx.begin(), mx.begin() + 18), 0.3f);
}

TEST(DpmCascade, WithoutPruningEqualsTheExactDetector) {
  // Empty offsets: every hypothesis reaches the full model, whose part terms are found by
  // branch and bound over all positions: the same placements as ScorePlacements, the same
  // scores (bit for bit but at near-ties of the part maximisers) and part positions.
  // Both second passes: dense exact scoring (every hypothesis survives the PCA stages here)
  // and the branch-and-bound part search (dense_share 0).
  const cv::Mat img = Photo(160, 120);
  if (img.empty()) GTEST_SKIP() << kFruits << " is absent or unreadable (opencv-doc, scripts/setup.sh)";
  for (int dense_share : {16, 0})
  for (int parts : {0, 3, 8}) {
    const DpmModel m = RandomModel(20 + parts, parts);
    CascadeOptions co;
    co.dense_share = dense_share;
    const DpmCascade cas = BuildCascade(m, co);
    ASSERT_TRUE(cas.offsets.empty());
    DetectOptions d;
    const FhogPyramid pyr = BuildDetectPyramid(img, m, d);
    const auto exact = ScorePlacements(m, pyr, img.size(), -1e9);
    const auto fast = ScorePlacementsCascade(m, cas, pyr, img.size(), -1e9);
    ASSERT_EQ(exact.size(), fast.size()) << parts << " parts";
    ASSERT_GT(exact.size(), 500u);
    size_t bitwise = 0, parts_same = 0;
    for (size_t i = 0; i < exact.size(); ++i) {
      ASSERT_EQ(KeyOf(exact[i]), KeyOf(fast[i]));
      ASSERT_NEAR(exact[i].score, fast[i].score, 1e-5 * std::max(1.0, std::fabs(exact[i].score)));
      bitwise += exact[i].score == fast[i].score;
      parts_same += exact[i].px == fast[i].px && exact[i].py == fast[i].py;
    }
    std::cerr << "dense_share " << dense_share << ", " << parts << " parts: " << exact.size() << " placements, " << bitwise
              << " scores bit-identical, " << parts_same << " with identical part positions\n";
    EXPECT_GE(bitwise, exact.size() * 99 / 100);
    EXPECT_GE(parts_same, exact.size() * 99 / 100);
  }
}

TEST(DpmCascade, OptionsAreChecked) {
  CascadeOptions co;
  EXPECT_TRUE(co.Check(nullptr));
  co.pca_dims = 0;
  EXPECT_FALSE(co.Check(nullptr));
  DetectOptions d;
  EXPECT_TRUE(d.Check(nullptr));
  d.interval = -1;
  EXPECT_FALSE(d.Check(nullptr));
  DpmCascade empty;
  d.interval = 0;
  d.cascade = &empty;
  std::string why;
  EXPECT_FALSE(d.Check(&why));
  EXPECT_NE(why.find("not built"), std::string::npos);
}

fs::path ViewbenchRoot() { return fs::path(VIEWAUG_SHARED_DIR) / "benchmarks" / "viewbench-cars"; }

std::vector<DpmTrainImage> Images(const VocDataset& ds, size_t limit, bool positives) {
  std::vector<DpmTrainImage> out;
  for (const ImageRecord& r : ds.images) {
    if (out.size() >= limit) break;
    DpmTrainImage im{r.id, ds.ImagePath(r), {}};
    bool any = false;
    for (const Object& o : r.objects)
      if (o.name == "car") {
        any = true;
        if (!o.difficult) im.boxes.push_back(o.box);
      }
    if (positives ? !im.boxes.empty() : !any) out.push_back(std::move(im));
  }
  return out;
}

TEST(DpmCascadeViewbench, KeepsTopDetectionsWithExactScores) {
  const fs::path root = ViewbenchRoot();
  if (!fs::exists(root / "ImageSets" / "Main" / "train_side.txt"))
    GTEST_SKIP() << "viewbench-cars not installed at " << root << " (needs /work/shared)";
  // A real model with parts, trained briefly (1 latent iteration) on train_side.
  const auto pos = Images(LoadVocDataset(root, "train_side"), 1000, true);
  const auto neg = Images(LoadVocDataset(root, "train_neg"), 40, false);
  DpmTrainOptions o;
  o.components = 1;
  o.parts = 8;
  o.latent_iterations = 1;
  o.mining_rounds = 1;
  o.quiet = true;
  const DpmModel m = TrainDpm(pos, neg, o, "car");
  ASSERT_EQ(m.num_parts(), 8);
  const VocDataset test = LoadVocDataset(root, "test");
  // The threshold: the 2000th best exact placement score on the first test image (of ~10^5
  // hypotheses; a -1.5 cut keeps ~20000 per image of this briefly trained model, and a
  // cascade cannot prune what is above the threshold).
  DetectOptions d;
  {
    const cv::Mat img = ReadImage(test.ImagePath(test.images[0]), true);
    const auto all = ScorePlacements(m, BuildDetectPyramid(img, m, d), img.size(), -1e9);
    std::vector<double> s;
    for (const auto& p : all) s.push_back(p.score);
    std::sort(s.rbegin(), s.rend());
    ASSERT_GT(s.size(), 2000u);
    d.threshold = s[2000];
    std::cerr << "threshold " << d.threshold << "\n";
  }
  CascadeOptions co;
  ASSERT_EQ(co.thresholds, CascadeThresholds::kRelative);  // the default
  DpmCascade cas = BuildCascade(m, co);
  const int used = CalibrateCascade(m, pos, d, co, &cas);
  EXPECT_GE(used, 20);
  EXPECT_TRUE(std::isnan(cas.threshold_base));
  ASSERT_EQ(cas.offsets.size(), 18u);
  EXPECT_EQ(cas.offsets.back(), 0.0);
  // Test images with and without cars.
  size_t exact_total = 0, fast_total = 0, top_total = 0, top_kept = 0, nms_top = 0, nms_top_kept = 0;
  int64_t pruned = 0, hypotheses = 0;
  CascadeStats stats;
  for (size_t i = 0; i < test.images.size(); i += 15) {
    const cv::Mat img = ReadImage(test.ImagePath(test.images[i]), true);
    const FhogPyramid pyr = BuildDetectPyramid(img, m, d);
    const auto exact = ScorePlacements(m, pyr, img.size(), d.threshold);
    const auto fast = ScorePlacementsCascade(m, cas, pyr, img.size(), d.threshold, &stats);
    for (size_t k = 0; k + 1 < stats.stopped_at.size(); ++k) pruned += stats.stopped_at[k];
    hypotheses += std::accumulate(stats.stopped_at.begin(), stats.stopped_at.end(), int64_t{0});
    std::map<Key, double> ex;
    for (const auto& p : exact) ex[KeyOf(p)] = p.score;
    // Every cascade placement is an exact placement with its exact score.
    for (const auto& p : fast) {
      const auto it = ex.find(KeyOf(p));
      ASSERT_NE(it, ex.end()) << "cascade placement with score " << p.score << " is not an exact placement";
      ASSERT_NEAR(p.score, it->second, 1e-5 * std::max(1.0, std::fabs(it->second)));
    }
    exact_total += exact.size();
    fast_total += fast.size();
    // The 10 best exact placements of the image: kept?
    std::vector<double> scores;
    for (const auto& p : exact) scores.push_back(p.score);
    std::sort(scores.rbegin(), scores.rend());
    const double top = scores.size() >= 10 ? scores[9] : -1e9;
    std::map<Key, bool> kept;
    for (const auto& p : fast) kept[KeyOf(p)] = true;
    for (const auto& p : exact)
      if (p.score >= top) {
        ++top_total;
        top_kept += kept.count(KeyOf(p));
      }
    // After NMS: the first 5 detections of the exact detector are among the cascade's.
    const auto dets = DetectDpm(m, img, d.threshold, 0.5);
    DetectOptions dc = d;
    dc.cascade = &cas;
    const auto fdets = DetectDpm(m, img, dc);
    for (size_t k = 0; k < std::min<size_t>(5, dets.size()); ++k) {
      ++nms_top;
      for (const auto& f : fdets)
        if (f.component == dets[k].component && f.level == dets[k].level && f.rx == dets[k].rx &&
            f.ry == dets[k].ry) {
          ++nms_top_kept;
          EXPECT_NEAR(f.score, dets[k].score, 1e-5 * std::max(1.0, std::fabs(dets[k].score)));
          break;
        }
    }
  }
  std::cerr << "cascade on " << test.images.size() / 15 + 1 << " test images: " << fast_total << " of "
            << exact_total << " placements above the threshold kept; top-10 placements kept " << top_kept << "/"
            << top_total << "; top-5 detections after NMS kept " << nms_top_kept << "/" << nms_top << "\n";
  EXPECT_GT(top_total, 100u);
  EXPECT_GE(top_kept, top_total * 9 / 10);
  EXPECT_GE(nms_top_kept, nms_top * 9 / 10);
  // The PCA stages prune some hypotheses; the levels where most survive are finished densely.
  std::cerr << pruned << " of " << hypotheses << " hypotheses pruned before the last stage, "
            << stats.dense_levels << " (component, level) pairs scored densely\n";
  EXPECT_GT(pruned, 0);
  EXPECT_GT(stats.dense_levels, 0);

  // The two second passes agree: branch and bound (dense_share 0) prunes on the exact partial
  // sums too, so its placements are a subset of the dense pass's, with the same scores.
  DpmCascade bb = cas;
  bb.dense_share = 0;
  size_t bb_total = 0, dense_total = 0;
  for (size_t i = 0; i < test.images.size(); i += 60) {
    const cv::Mat img = ReadImage(test.ImagePath(test.images[i]), true);
    const FhogPyramid pyr = BuildDetectPyramid(img, m, d);
    const auto with_bb = ScorePlacementsCascade(m, bb, pyr, img.size(), d.threshold);
    const auto dense = ScorePlacementsCascade(m, cas, pyr, img.size(), d.threshold);
    std::map<Key, double> got;
    for (const auto& p : dense) got[KeyOf(p)] = p.score;
    for (const auto& p : with_bb) {
      const auto it = got.find(KeyOf(p));
      ASSERT_NE(it, got.end()) << "a branch-and-bound placement (score " << p.score << ") is not in the dense pass";
      EXPECT_NEAR(p.score, it->second, 1e-5 * std::max(1.0, std::fabs(p.score)));
    }
    bb_total += with_bb.size();
    dense_total += dense.size();
  }
  std::cerr << "second pass: branch and bound " << bb_total << " placements, dense " << dense_total << "\n";
  EXPECT_GT(bb_total, dense_total / 2);

  // The paper's PAA thresholds (absolute: the positives' minimum partial scores). By
  // construction every calibration positive that scores above the threshold passes every
  // stage: its placement is among the cascade's, with its exact score. On test images they
  // prune at least as much as the relative offsets (which keep every hypothesis within a
  // positive's margin), and the last stage is the detection threshold.
  CascadeOptions paa;
  paa.thresholds = CascadeThresholds::kPaa;
  DpmCascade pc = BuildCascade(m, paa);
  const int paa_used = CalibrateCascade(m, pos, d, paa, &pc);
  EXPECT_EQ(pc.threshold_base, d.threshold);
  EXPECT_GE(paa_used, 1);
  EXPECT_LE(paa_used, used);
  for (size_t k = 0; k < pc.offsets.size(); ++k)
    EXPECT_GE(d.threshold + pc.offsets[k], d.threshold + cas.offsets[k] - 1e-9) << "stage " << k;
  int checked = 0;
  for (const DpmTrainImage& im : pos) {
    const cv::Mat img = ReadImage(im.path, true);
    const FhogPyramid pyr = BuildDetectPyramid(img, m, d);
    const auto exact = ScorePlacements(m, pyr, img.size(), d.threshold);
    const auto fast = ScorePlacementsCascade(m, pc, pyr, img.size(), d.threshold);
    std::map<Key, double> got;
    for (const auto& p : fast) got[KeyOf(p)] = p.score;
    for (const Box& b : im.boxes) {
      const Placement* best = nullptr;
      for (const Placement& p : exact)
        if ((!best || p.score > best->score) && BoxOverlap(p.box, b) >= 0.7) best = &p;
      if (!best) continue;  // not a calibration positive (below the threshold or no overlap)
      ++checked;
      const auto it = got.find(KeyOf(*best));
      ASSERT_NE(it, got.end()) << im.id << ": a calibration positive (score " << best->score
                               << ") was pruned by its own PAA thresholds";
      EXPECT_NEAR(it->second, best->score, 1e-5 * std::max(1.0, std::fabs(best->score)));
    }
  }
  EXPECT_EQ(checked, paa_used);
  int64_t paa_pruned = 0, paa_hyp = 0, rel_pruned = 0, rel_hyp = 0;
  for (size_t i = 0; i < test.images.size(); i += 30) {
    const cv::Mat img = ReadImage(test.ImagePath(test.images[i]), true);
    const FhogPyramid pyr = BuildDetectPyramid(img, m, d);
    CascadeStats sp, sr;
    ScorePlacementsCascade(m, pc, pyr, img.size(), d.threshold, &sp);
    ScorePlacementsCascade(m, cas, pyr, img.size(), d.threshold, &sr);
    for (size_t k = 0; k + 1 < sp.stopped_at.size(); ++k) paa_pruned += sp.stopped_at[k];
    for (size_t k = 0; k + 1 < sr.stopped_at.size(); ++k) rel_pruned += sr.stopped_at[k];
    paa_hyp += std::accumulate(sp.stopped_at.begin(), sp.stopped_at.end(), int64_t{0});
    rel_hyp += std::accumulate(sr.stopped_at.begin(), sr.stopped_at.end(), int64_t{0});
  }
  std::cerr << "PAA: " << paa_used << " calibration positives, " << paa_pruned << " of " << paa_hyp
            << " hypotheses pruned (relative: " << rel_pruned << " of " << rel_hyp << ")\n";
  EXPECT_EQ(paa_hyp, rel_hyp);
  EXPECT_GE(paa_pruned, rel_pruned);

  // Quantile thresholds: quantile 0 is the minimum (the same offsets); a higher quantile gives
  // each stage an offset at least as high, and exactly the lower order statistic of the
  // positives' values, so that about that share of the calibration positives fall below it.
  CascadeOptions q0 = paa, q25 = paa;
  q0.quantile = 0;
  q25.quantile = 0.25;
  DpmCascade c0 = BuildCascade(m, q0), c25 = BuildCascade(m, q25);
  EXPECT_EQ(CalibrateCascade(m, pos, d, q0, &c0), paa_used);
  EXPECT_EQ(c0.offsets, pc.offsets);
  EXPECT_EQ(CalibrateCascade(m, pos, d, q25, &c25), paa_used);
  ASSERT_EQ(c25.offsets.size(), pc.offsets.size());
  bool higher = false;
  for (size_t k = 0; k + 1 < pc.offsets.size(); ++k) {
    EXPECT_GE(c25.offsets[k], pc.offsets[k]) << "stage " << k;
    higher |= c25.offsets[k] > pc.offsets[k];
  }
  EXPECT_TRUE(higher) << "with " << paa_used << " positives, a 0.25 quantile raises some stage";
  EXPECT_EQ(c25.offsets.back(), 0.0);
  CascadeOptions bad = paa;
  bad.quantile = 0.6;
  std::string why;
  EXPECT_FALSE(bad.Check(&why));
  EXPECT_NE(why.find("quantile"), std::string::npos);
}

}  // namespace
}  // namespace viewaug
