#include "augment/pipeline/view_sampling.h"

#include <gtest/gtest.h>

#include <set>

namespace viewaug {
namespace {

ViewParams Source() {
  ViewParams v;
  v.azimuth = 90;
  v.elevation = 5;
  v.distance = 3;
  v.focal_mm = 50;
  return v;
}

TEST(ViewSampling, RandomRespectsRangesAndCount) {
  ViewSamplingOptions o;
  o.count = 500;
  o.elevation = {10, 50};
  o.azimuth = {0, 180};
  o.distance_scale = {0.9, 1.1};
  o.roll = {-5, 5};
  Rng rng(3);
  const auto views = SampleViews(o, Source(), {}, rng);
  ASSERT_EQ(views.size(), 500u);
  double mean_sin = 0;
  for (const auto& v : views) {
    EXPECT_GE(v.azimuth, 0);
    EXPECT_LT(v.azimuth, 180);
    EXPECT_GE(v.elevation, 10 - 1e-9);
    EXPECT_LE(v.elevation, 50 + 1e-9);
    EXPECT_GE(v.distance, 2.7 - 1e-9);
    EXPECT_LE(v.distance, 3.3 + 1e-9);
    EXPECT_GE(v.roll, -5);
    EXPECT_LE(v.roll, 5);
    EXPECT_EQ(v.focal_mm, 50);  // kept from the source
    mean_sin += std::sin(DegToRad(v.elevation)) / views.size();
  }
  // Uniform in area: the mean of sin(elevation) is the midpoint of sin over the range.
  const double expected = 0.5 * (std::sin(DegToRad(10.0)) + std::sin(DegToRad(50.0)));
  EXPECT_NEAR(mean_sin, expected, 0.02);
}

TEST(ViewSampling, Deterministic) {
  ViewSamplingOptions o;
  Rng a(11), b(11);
  const auto va = SampleViews(o, Source(), {}, a);
  const auto vb = SampleViews(o, Source(), {}, b);
  ASSERT_EQ(va.size(), 28u);
  for (size_t i = 0; i < va.size(); ++i) {
    EXPECT_EQ(va[i].azimuth, vb[i].azimuth);
    EXPECT_EQ(va[i].elevation, vb[i].elevation);
  }
}

TEST(ViewSampling, GridCoversTheLattice) {
  ViewSamplingOptions o;
  o.strategy = ViewStrategy::kGrid;
  o.count = 24;
  o.azimuth = {0, 360};
  o.elevation = {0, 60};
  Rng rng(1);
  const auto views = SampleViews(o, Source(), {}, rng);
  ASSERT_EQ(views.size(), 24u);
  std::set<std::pair<long, long>> cells;
  for (const auto& v : views) cells.insert({std::lround(v.azimuth * 100), std::lround(v.elevation * 100)});
  EXPECT_EQ(cells.size(), 24u);  // all distinct
  // Square-ish cells: 360 x 60 degrees with 24 views -> 2 elevation rows of 12 azimuths.
  std::set<long> elevations;
  for (const auto& v : views) elevations.insert(std::lround(v.elevation * 100));
  EXPECT_EQ(elevations.size(), 2u);
  EXPECT_NEAR(views[0].azimuth, 15.0, 1e-9);
  EXPECT_NEAR(views[0].elevation, 15.0, 1e-9);
}

TEST(ViewSampling, RareFillsEmptyBins) {
  ViewSamplingOptions o;
  o.strategy = ViewStrategy::kRare;
  o.count = 28;
  o.azimuth = {0, 360};
  o.elevation = {0, 60};
  o.azimuth_bins = 12;
  o.elevation_bins = 6;
  // A "Side" dataset: every source view at azimuth 90 or 270, elevation < 10.
  std::vector<ViewParams> source_views;
  for (int i = 0; i < 26; ++i) {
    ViewParams v = Source();
    v.azimuth = i % 2 ? 92 : 268;
    v.elevation = 3;
    source_views.push_back(v);
  }
  const ViewHistogram h = BinViews(source_views, o);
  int64_t total = 0;
  for (auto c : h.counts) total += c;
  EXPECT_EQ(total, 26);
  EXPECT_EQ(h.counts[0 * 12 + 3], 13);  // elevation bin 0, azimuth bin 90-120
  Rng rng(5);
  const auto views = SampleViews(o, Source(), h, rng);
  ASSERT_EQ(views.size(), 28u);
  std::set<int> bins;
  for (const auto& v : views) {
    const ViewHistogram one = BinViews({v}, o);
    for (size_t b = 0; b < one.counts.size(); ++b)
      if (one.counts[b]) {
        EXPECT_EQ(h.counts[b], 0) << "a view landed in a bin the source already has";
        bins.insert(static_cast<int>(b));
      }
  }
  EXPECT_EQ(bins.size(), 28u);  // 70 empty bins: 28 distinct ones are used
}

}  // namespace
}  // namespace viewaug
