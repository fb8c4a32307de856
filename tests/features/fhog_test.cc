// FHOG against dlib 19.24 (the numerical reference, linked into the tests), plus the mirror,
// pyramid, determinism and visualisation contracts of detectors/features/fhog.h.
#include <gtest/gtest.h>

#include <cmath>
#include <cstdio>
#include <cstring>
#include <filesystem>
#include <string>

#include <dlib/image_transforms/fhog.h>
#include <dlib/opencv.h>
#include <opencv2/core.hpp>
#include <opencv2/imgcodecs.hpp>
#include <opencv2/imgproc.hpp>

#include "core/error.h"
#include "core/parallel.h"
#include "detectors/features/fhog.h"

namespace viewaug {
namespace {

const char* kPhotoDir = "/usr/share/doc/opencv-doc/examples/data/";

using DlibHog = dlib::array2d<dlib::matrix<float, 31, 1>>;

DlibHog DlibFhog(const cv::Mat& img, int cell_size) {
  DlibHog hog;
  if (img.type() == CV_8UC1) {
    dlib::cv_image<unsigned char> view(img);
    dlib::extract_fhog_features(view, hog, cell_size);
  } else if (img.type() == CV_8UC3) {
    dlib::cv_image<dlib::bgr_pixel> view(img);
    dlib::extract_fhog_features(view, hog, cell_size);
  } else {
    ADD_FAILURE() << "unsupported type for dlib";
  }
  return hog;
}

// Largest |ours - dlib| over all cells and channels; -1 when the shapes differ.
double MaxDiffVsDlib(const cv::Mat& img, int cell_size, std::string* where = nullptr) {
  const FhogMap ours = ComputeFhog(img, cell_size);
  const DlibHog ref = DlibFhog(img, cell_size);
  if (ours.rows != ref.nr() || ours.cols != ref.nc() || ours.channels != 31) {
    if (where) *where = Str("shape ", ours.rows, "x", ours.cols, " vs dlib ", ref.nr(), "x", ref.nc());
    return -1;
  }
  double worst = 0;
  for (int r = 0; r < ours.rows; ++r)
    for (int c = 0; c < ours.cols; ++c)
      for (int k = 0; k < 31; ++k) {
        const double d = std::abs(ours.at(r, c, k) - ref[r][c](k));
        if (d > worst) {
          worst = d;
          if (where)
            *where = Str("cell (", r, ",", c, ") channel ", k, ": ours ", ours.at(r, c, k),
                         " dlib ", ref[r][c](k));
        }
      }
  return worst;
}

// Largest difference seen in the current test, printed by WorstDiffReport.
double g_worst_diff = 0;
struct WorstDiffReport {
  WorstDiffReport() { g_worst_diff = 0; }
  ~WorstDiffReport() { std::printf("largest |ours - dlib| in this test: %.3g\n", g_worst_diff); }
};

void ExpectMatchesDlib(const cv::Mat& img, int cell_size, const std::string& label) {
  std::string where;
  const double d = MaxDiffVsDlib(img, cell_size, &where);
  g_worst_diff = std::max(g_worst_diff, d);
  EXPECT_GE(d, 0) << label << ": " << where;
  EXPECT_LE(d, 1e-4) << label << " " << img.cols << "x" << img.rows << " cell " << cell_size
                     << ": " << where;
}

cv::Mat RandomImage(int rows, int cols, int type, uint64_t seed, int lo = 0, int hi = 256) {
  cv::Mat m(rows, cols, type);
  cv::RNG rng(seed);
  rng.fill(m, cv::RNG::UNIFORM, lo, hi);
  return m;
}

// Smooth-ish texture: blurred noise plus a gradient ramp and shapes.
cv::Mat SyntheticScene(int rows, int cols, int type, uint64_t seed) {
  cv::Mat noise = RandomImage(rows, cols, CV_8UC3, seed);
  cv::GaussianBlur(noise, noise, cv::Size(0, 0), 2.0);
  cv::circle(noise, cv::Point(cols / 3, rows / 2), std::min(rows, cols) / 4, cv::Scalar(250, 30, 90), -1,
             cv::LINE_AA);
  cv::rectangle(noise, cv::Rect(cols / 2, rows / 5, cols / 3, rows / 2), cv::Scalar(10, 200, 40), 3);
  if (type == CV_8UC1) cv::cvtColor(noise, noise, cv::COLOR_BGR2GRAY);
  return noise;
}

// A 0/255 mask with axis-aligned and slanted boundaries (many exact gradient ties).
cv::Mat SyntheticMask(int rows, int cols, uint64_t seed) {
  cv::Mat m = cv::Mat::zeros(rows, cols, CV_8UC1);
  cv::RNG rng(seed);
  for (int i = 0; i < 6; ++i) {
    const cv::Point c(rng.uniform(0, cols), rng.uniform(0, rows));
    if (i % 2)
      cv::circle(m, c, rng.uniform(3, std::max(4, std::min(rows, cols) / 3)), cv::Scalar(255), -1);
    else
      cv::rectangle(m, cv::Rect(c.x, c.y, rng.uniform(2, cols / 2 + 3), rng.uniform(2, rows / 2 + 3)),
                    cv::Scalar(255), -1);
  }
  const cv::Point tri[3] = {{cols / 5, rows - 2}, {cols / 2, rows / 6}, {cols - 3, rows * 2 / 3}};
  cv::fillConvexPoly(m, tri, 3, cv::Scalar(255));
  return m;
}

cv::Mat LoadPhoto(const std::string& name) {
  const std::string path = std::string(kPhotoDir) + name;
  if (!std::filesystem::exists(path)) return cv::Mat();
  return cv::imread(path, cv::IMREAD_COLOR);
}

const cv::Size kSizes[] = {{64, 64}, {53, 37}, {83, 100}, {500, 375}, {20, 20}, {200, 24},
                           {127, 61}, {9, 9}, {31, 90}};

TEST(FhogVsDlib, GreySyntheticSizes) {
  WorstDiffReport report;
  uint64_t seed = 1;
  for (const cv::Size s : kSizes) {
    ExpectMatchesDlib(SyntheticScene(s.height, s.width, CV_8UC1, seed++), 8, "scene grey");
    ExpectMatchesDlib(RandomImage(s.height, s.width, CV_8UC1, seed++), 8, "noise grey");
  }
}

TEST(FhogVsDlib, ColourSyntheticSizes) {
  WorstDiffReport report;
  uint64_t seed = 100;
  for (const cv::Size s : kSizes) {
    ExpectMatchesDlib(SyntheticScene(s.height, s.width, CV_8UC3, seed++), 8, "scene colour");
    ExpectMatchesDlib(RandomImage(s.height, s.width, CV_8UC3, seed++), 8, "noise colour");
    // Values 0..2: channel magnitudes tie all the time, exercising dlib's two tie rules.
    ExpectMatchesDlib(RandomImage(s.height, s.width, CV_8UC3, seed++, 0, 3), 8, "tie colour");
  }
}

TEST(FhogVsDlib, BinaryMasks) {
  WorstDiffReport report;
  uint64_t seed = 200;
  for (const cv::Size s : kSizes) {
    const cv::Mat m = SyntheticMask(s.height, s.width, seed++);
    ExpectMatchesDlib(m, 8, "mask");
    cv::Mat m3;
    cv::cvtColor(m, m3, cv::COLOR_GRAY2BGR);
    ExpectMatchesDlib(m3, 8, "mask as colour");
  }
}

TEST(FhogVsDlib, OtherCellSizes) {
  WorstDiffReport report;
  const cv::Mat scene = SyntheticScene(77, 131, CV_8UC3, 7);
  const cv::Mat mask = SyntheticMask(77, 131, 8);
  for (int cs : {2, 3, 4, 5, 6, 7, 9, 16}) {
    ExpectMatchesDlib(scene, cs, Str("scene cs ", cs));
    ExpectMatchesDlib(mask, cs, Str("mask cs ", cs));
  }
}

TEST(FhogVsDlib, Photos) {
  WorstDiffReport report;
  int used = 0;
  std::string missing;
  for (const char* name : {"baboon.jpg", "fruits.jpg", "building.jpg", "messi5.jpg"}) {
    const cv::Mat photo = LoadPhoto(name);
    if (photo.empty()) {
      missing += Str(" ", name);
      continue;
    }
    ++used;
    cv::Mat grey;
    cv::cvtColor(photo, grey, cv::COLOR_BGR2GRAY);
    ExpectMatchesDlib(photo, 8, Str(name, " colour"));
    ExpectMatchesDlib(grey, 8, Str(name, " grey"));
    // Odd-sized crop (not a multiple of 8, and not a continuous Mat).
    const cv::Rect crop(3, 5, std::min(photo.cols - 3, 333), std::min(photo.rows - 5, 251));
    ExpectMatchesDlib(photo(crop), 8, Str(name, " colour crop"));
    ExpectMatchesDlib(grey(crop), 8, Str(name, " grey crop"));
    ExpectMatchesDlib(photo(crop), 4, Str(name, " colour crop cs 4"));
  }
  if (used == 0) GTEST_SKIP() << "no photos in " << kPhotoDir << " (package opencv-doc)";
  EXPECT_EQ(missing, "") << "photos of opencv-doc absent or unreadable in " << kPhotoDir;
}

TEST(Fhog, ShapeAndEmpty) {
  EXPECT_TRUE(ComputeFhog(cv::Mat::zeros(15, 40, CV_8UC1)).empty());  // 2 cell rows -> empty
  EXPECT_TRUE(ComputeFhog(cv::Mat()).empty());
  const FhogMap m = ComputeFhog(cv::Mat::zeros(375, 500, CV_8UC1));
  EXPECT_EQ(m.rows, 47 - 2);
  EXPECT_EQ(m.cols, 63 - 2);
  EXPECT_EQ(m.channels, 31);
  EXPECT_EQ(m.data.size(), size_t(45) * 61 * 31);
  for (float v : m.data) ASSERT_EQ(v, 0.f);  // flat image: no gradient, every feature 0
}

TEST(Fhog, RejectsBadInput) {
  EXPECT_THROW(ComputeFhog(cv::Mat::zeros(32, 32, CV_16UC1)), InputError);
  EXPECT_THROW(ComputeFhog(cv::Mat::zeros(32, 32, CV_8UC4)), InputError);
  EXPECT_THROW(ComputeFhog(cv::Mat::zeros(32, 32, CV_8UC1), 1), InputError);
}

TEST(Fhog, FloatImagesEqualTheir8BitCopy) {
  for (int type : {CV_8UC1, CV_8UC3}) {
    const cv::Mat img = SyntheticScene(70, 97, type, 31);
    cv::Mat f;
    img.convertTo(f, CV_32F);
    const FhogMap a = ComputeFhog(img), b = ComputeFhog(f);
    ASSERT_EQ(a.data.size(), b.data.size());
    for (size_t i = 0; i < a.data.size(); ++i) ASSERT_NEAR(a.data[i], b.data[i], 1e-6) << i;
  }
}

TEST(Fhog, DeterministicAcrossThreadCounts) {
  const cv::Mat img = SyntheticScene(375, 500, CV_8UC3, 5);
  FhogMap one, two;
  {
    ThreadScope t(1);
    one = ComputeFhog(img);
  }
  {
    ThreadScope t(2);
    two = ComputeFhog(img);
  }
  ASSERT_EQ(one.data.size(), two.data.size());
  EXPECT_EQ(0, std::memcmp(one.data.data(), two.data.data(), one.data.size() * sizeof(float)));
}

double MaxDiff(const FhogMap& a, const FhogMap& b) {
  if (a.rows != b.rows || a.cols != b.cols || a.channels != b.channels) return 1e9;
  double w = 0;
  for (size_t i = 0; i < a.data.size(); ++i) w = std::max(w, (double)std::abs(a.data[i] - b.data[i]));
  return w;
}

// Exact mirror property: width a multiple of the cell size and no gradient on a bin boundary
// (random float images have none almost surely).
TEST(FhogFlip, ExactOnFloatImagesWithWidthMultipleOfCell) {
  uint64_t seed = 40;
  for (const cv::Size s : {cv::Size(64, 48), cv::Size(120, 77), cv::Size(40, 123)}) {
    for (int type : {CV_32FC1, CV_32FC3}) {
      cv::Mat img(s, type);
      cv::RNG rng(seed++);
      rng.fill(img, cv::RNG::UNIFORM, 0.0, 255.0);
      cv::GaussianBlur(img, img, cv::Size(0, 0), 1.0);
      cv::Mat flipped;
      cv::flip(img, flipped, 1);
      EXPECT_LE(MaxDiff(FlipFhog(ComputeFhog(img)), ComputeFhog(flipped)), 1e-5) << s;
    }
  }
}

// 8-bit image built so that gx is never 0 (no vertical-gradient tie): exact as well.
TEST(FhogFlip, ExactOn8BitImageWithoutVerticalTies) {
  cv::Mat img(90, 240, CV_8UC1);
  for (int y = 0; y < img.rows; ++y)
    for (int x = 0; x < img.cols; ++x) img.at<uint8_t>(y, x) = x + (x * 7 + y * 13) % 5;
  cv::Mat flipped;
  cv::flip(img, flipped, 1);
  EXPECT_LE(MaxDiff(FlipFhog(ComputeFhog(img)), ComputeFhog(flipped)), 1e-5);
}

// Where the property is expected to break: a pure horizontal edge (gx == 0) lands in bin 4 both
// in the image and in its mirror, but FlipFhog moves bin 4 to bin 5.
TEST(FhogFlip, VerticalGradientTieIsTheDocumentedException) {
  cv::Mat img = cv::Mat::zeros(64, 64, CV_8UC1);
  img.rowRange(32, 64).setTo(200);
  cv::Mat flipped;
  cv::flip(img, flipped, 1);
  const FhogMap a = ComputeFhog(img), b = ComputeFhog(flipped);
  EXPECT_EQ(MaxDiff(a, b), 0.0);  // the image is its own mirror
  const FhogMap fa = FlipFhog(a);
  EXPECT_GT(a.at(2, 3, 4), 0.1f);
  EXPECT_EQ(a.at(2, 3, 5), 0.f);
  EXPECT_EQ(fa.at(2, 3, 5), a.at(2, 3, 4));
  EXPECT_GT(MaxDiff(fa, b), 0.1);
}

// On photos the ties above are common (gx == 0 at many 8-bit pixels), so the property holds only
// approximately: FlipFhog's error must be a small fraction of the feature mass, far below that
// of mirroring the cells without permuting the orientation channels.
TEST(FhogFlip, ApproximateOnPhotos) {
  int used = 0;
  std::string missing;
  for (const char* name : {"fruits.jpg", "baboon.jpg", "building.jpg"}) {
    const cv::Mat photo = LoadPhoto(name);
    if (photo.empty()) {
      missing += Str(" ", name);
      continue;
    }
    ++used;
    const cv::Mat img = photo(cv::Rect(0, 0, photo.cols / 8 * 8, photo.rows));
    cv::Mat flipped;
    cv::flip(img, flipped, 1);
    const FhogMap plain = ComputeFhog(img), b = ComputeFhog(flipped);
    const FhogMap a = FlipFhog(plain);
    ASSERT_EQ(a.data.size(), b.data.size());
    double err = 0, naive = 0, mass = 0;
    for (int r = 0; r < a.rows; ++r)
      for (int c = 0; c < a.cols; ++c)
        for (int k = 0; k < 31; ++k) {
          err += std::abs(a.at(r, c, k) - b.at(r, c, k));
          naive += std::abs(plain.at(r, a.cols - 1 - c, k) - b.at(r, c, k));
          mass += std::abs(b.at(r, c, k));
        }
    std::printf("%s: flip error %.4f, unpermuted mirror %.4f (of the feature mass)\n", name,
                err / mass, naive / mass);
    EXPECT_LT(err, 0.1 * mass) << name;
    EXPECT_LT(err, 0.25 * naive) << name;
    EXPECT_EQ(MaxDiff(FlipFhog(a), plain), 0.0);  // an involution
    // The same photo as float plus noise in [0, 1) has no ties left: exact again.
    cv::Mat f(img.size(), CV_32FC3);
    cv::RNG rng(77);
    rng.fill(f, cv::RNG::UNIFORM, 0.0, 1.0);
    cv::Mat fi;
    img.convertTo(fi, CV_32FC3);
    f += fi;
    cv::Mat ff;
    cv::flip(f, ff, 1);
    EXPECT_LE(MaxDiff(FlipFhog(ComputeFhog(f)), ComputeFhog(ff)), 1e-4) << name;
  }
  if (used == 0) GTEST_SKIP() << "no photos in " << kPhotoDir << " (package opencv-doc)";
  EXPECT_EQ(missing, "") << "photos of opencv-doc absent or unreadable in " << kPhotoDir;
}

TEST(FhogPyramid, LevelsScalesAndContents) {
  const cv::Mat img = SyntheticScene(240, 320, CV_8UC3, 9);
  PyramidOptions o;
  o.pad_x = 3;
  o.pad_y = 2;
  const FhogPyramid p = BuildPyramid(img, o);
  // max_scale = 1 + floor(log(240 / 40) / log(2^0.1)) = 1 + floor(25.85) = 26.
  ASSERT_EQ(p.num_levels(), 10 + 26);
  for (int l = 0; l < p.num_levels(); ++l) {
    const FhogLevel& lv = p.levels[l];
    EXPECT_NEAR(lv.scale, std::pow(2.0, 1.0 - l / 10.0), 1e-12);
    EXPECT_EQ(lv.computed_cell_size, l < 10 ? 4 : 8);
    // Unpadded size as ComputeFhog gives for the scaled image, plus the pads.
    const int cells_r = (int)((float)lv.image_size.height / lv.computed_cell_size + 0.5);
    const int cells_c = (int)((float)lv.image_size.width / lv.computed_cell_size + 0.5);
    const int hr = cells_r >= 3 && cells_c >= 3 ? cells_r - 2 : 0;
    const int hc = cells_r >= 3 && cells_c >= 3 ? cells_c - 2 : 0;
    EXPECT_EQ(lv.map.rows, hr + 4) << l;
    EXPECT_EQ(lv.map.cols, hc + 6) << l;
    // The scaled image is the input times the nominal scale (up to rounding; 2x levels use
    // half-size cells on the image at half their nominal scale).
    const double s = l < 10 ? lv.scale / 2 : lv.scale;
    EXPECT_NEAR(lv.image_size.width, 320 * s, 1.0 + 0.01 * (l / 10)) << l;
    if (l >= 10) {
      EXPECT_DOUBLE_EQ(p.levels[l - 10].scale, 2 * lv.scale);
    }
  }
  // The smallest root level still has >= min_level_cells cells per side before dropping.
  const FhogLevel& last = p.levels.back();
  EXPECT_GE(std::min(last.image_size.width, last.image_size.height), 5 * 8 - 1);
  // Level 10 is the input itself at cell 8; level 0 the input at cell 4 (voc's 2x level).
  EXPECT_EQ(MaxDiff(p.levels[10].map, PadFhog(ComputeFhog(img, 8), 3, 2, false)), 0.0);
  EXPECT_EQ(MaxDiff(p.levels[0].map, PadFhog(ComputeFhog(img, 4), 3, 2, false)), 0.0);
  // Geometry: first unpadded cell of a root level starts at pixel cell_size / scale.
  EXPECT_DOUBLE_EQ(p.levels[10].CellX(3), 8.0);
  EXPECT_DOUBLE_EQ(p.levels[20].CellX(3), 16.0);
  EXPECT_DOUBLE_EQ(p.levels[0].CellY(2), 4.0);
}

TEST(FhogPyramid, PaddingAndTruncationChannel) {
  const FhogMap m = ComputeFhog(SyntheticScene(60, 80, CV_8UC1, 3));
  const FhogMap z = PadFhog(m, 2, 1, false);
  ASSERT_EQ(z.rows, m.rows + 2);
  ASSERT_EQ(z.cols, m.cols + 4);
  const FhogMap t = PadFhog(m, 2, 1, true);
  ASSERT_EQ(t.channels, 32);
  for (int r = 0; r < z.rows; ++r)
    for (int c = 0; c < z.cols; ++c) {
      const bool inside = r >= 1 && r < z.rows - 1 && c >= 2 && c < z.cols - 2;
      EXPECT_EQ(t.at(r, c, 31), inside ? 0.f : 1.f);
      for (int k = 0; k < 31; ++k) {
        const float want = inside ? m.at(r - 1, c - 2, k) : 0.f;
        ASSERT_EQ(z.at(r, c, k), want);
        ASSERT_EQ(t.at(r, c, k), want);
      }
    }
  PyramidOptions o;
  o.truncation_channel = true;
  o.pad_x = o.pad_y = 1;
  const cv::Mat scene = SyntheticScene(100, 90, CV_8UC1, 4);
  const FhogPyramid p = BuildPyramid(scene, o);
  for (const FhogLevel& lv : p.levels) {
    ASSERT_EQ(lv.map.channels, 32);
    EXPECT_EQ(lv.map.at(0, 0, 31), 1.f);
  }
  // The pyramid writes each level straight into its padded map: the same as padding after.
  EXPECT_EQ(p.levels[o.interval].map.data, PadFhog(ComputeFhog(scene, 8), 1, 1, true).data);
  EXPECT_EQ(p.levels[0].map.data, PadFhog(ComputeFhog(scene, 4), 1, 1, true).data);
  // An image too small for any cell gives a level of padding only.
  o.interval = 1;
  o.min_level_cells = 1;
  const cv::Mat tiny = SyntheticScene(12, 12, CV_8UC1, 5);
  const FhogPyramid q = BuildPyramid(tiny, o);
  ASSERT_GE(q.num_levels(), 2);
  EXPECT_EQ(q.levels[1].map.data, PadFhog(ComputeFhog(tiny, 8), 1, 1, true).data);
}

TEST(FhogPyramid, DeterministicAcrossThreadCountsAndSmallImages) {
  const cv::Mat img = SyntheticScene(150, 130, CV_8UC3, 12);
  PyramidOptions o;
  o.interval = 5;
  o.pad_x = 2;
  FhogPyramid one, two;
  {
    ThreadScope t(1);
    one = BuildPyramid(img, o);
  }
  {
    ThreadScope t(2);
    two = BuildPyramid(img, o);
  }
  ASSERT_EQ(one.num_levels(), two.num_levels());
  for (int l = 0; l < one.num_levels(); ++l) EXPECT_EQ(MaxDiff(one.levels[l].map, two.levels[l].map), 0.0);
  // Image smaller than min_level_cells root cells: only the 2x octave remains.
  const FhogPyramid tiny = BuildPyramid(SyntheticScene(30, 30, CV_8UC1, 1), o);
  EXPECT_EQ(tiny.num_levels(), 5);
}

TEST(FhogPyramid, FirstLevelSkipsOnlyTheFinerLevels) {
  const cv::Mat img = SyntheticScene(170, 140, CV_8UC3, 7);
  PyramidOptions o;
  o.interval = 4;
  o.pad_x = 3;
  o.pad_y = 2;
  o.truncation_channel = true;
  const FhogPyramid full = BuildPyramid(img, o);
  EXPECT_EQ(full.image_size, img.size());
  for (int first : {1, 3, 6, 100}) {
    SCOPED_TRACE(first);
    o.first_level = first;
    const FhogPyramid part = BuildPyramid(img, o);
    ASSERT_EQ(part.num_levels(), full.num_levels());
    EXPECT_EQ(part.image_size, img.size());
    for (int l = 0; l < full.num_levels(); ++l) {
      // Geometry everywhere; features from first_level on, bit for bit those of the full pyramid.
      EXPECT_EQ(part.levels[l].scale, full.levels[l].scale);
      EXPECT_EQ(part.levels[l].image_size, full.levels[l].image_size);
      if (l < first) {
        EXPECT_TRUE(part.levels[l].map.empty()) << l;
      } else {
        EXPECT_EQ(part.levels[l].map.rows, full.levels[l].map.rows);
        EXPECT_EQ(part.levels[l].map.data, full.levels[l].map.data) << l;
      }
    }
  }
  o.first_level = -1;
  std::string why;
  EXPECT_FALSE(o.Check(&why));
  EXPECT_NE(why.find("first_level"), std::string::npos);
}

// The first octave's 2x level and root level are one scaled image's FHOG with cells of 4 and 8
// px: each equals ComputeFhog of that image. The colour image has B = 255 - R (every pixel ties
// R against B in magnitude, opposite in direction), so dlib's two tie rules pick different
// bins; at width 322 the rules' boundary column is 321 for the 4-px grid and 313 for the 8-px
// one. (A version sharing the pair's gradients passed this only when it recomputed columns
// 313..318 of the 8-px level; it was measured no faster and reverted.)
TEST(FhogPyramid, FirstOctaveLevelsAreTheirImagesFhog) {
  cv::Mat grey = SyntheticScene(181, 322, CV_8UC1, 21);
  std::vector<cv::Mat> ch = {255 - grey, cv::Mat(grey.size(), CV_8UC1, cv::Scalar(128)), grey};
  cv::Mat ties;
  cv::merge(ch, ties);
  cv::Mat ties_f;
  ties.convertTo(ties_f, CV_32FC3);
  for (const auto& [name, img] : {std::pair<const char*, cv::Mat>{"grey", grey}, {"colour ties", ties},
                                  {"float colour ties", ties_f}, {"scene", SyntheticScene(133, 171, CV_8UC3, 5)}}) {
    for (const PyramidResize resize : {PyramidResize::kArea, PyramidResize::kLinear}) {
      SCOPED_TRACE(name);
      PyramidOptions o;
      o.interval = 3;
      o.pad_x = 2;
      o.pad_y = 1;
      o.resize = resize;
      const FhogPyramid p = BuildPyramid(img, o);
      ASSERT_GT(p.num_levels(), 2 * o.interval);
      for (int i = 0; i < o.interval; ++i) {
        cv::Mat scaled = img;
        if (i > 0) {
          const double f = std::pow(2.0, -i / 3.0);
          cv::resize(img, scaled, cv::Size((int)std::lround(img.cols * f), (int)std::lround(img.rows * f)), 0, 0,
                     resize == PyramidResize::kArea ? cv::INTER_AREA : cv::INTER_LINEAR);
        }
        ASSERT_EQ(p.levels[i].image_size, scaled.size());
        EXPECT_EQ(p.levels[i].map.data, PadFhog(ComputeFhog(scaled, 4), 2, 1, false).data) << i;
        EXPECT_EQ(p.levels[i + 3].map.data, PadFhog(ComputeFhog(scaled, 8), 2, 1, false).data) << i;
      }
    }
  }
}

TEST(FhogPyramid, RejectsBadOptions) {
  PyramidOptions o;
  std::string why;
  EXPECT_TRUE(o.Check(&why));
  o.cell_size = 7;
  EXPECT_FALSE(o.Check(&why));
  EXPECT_NE(why.find("cell_size"), std::string::npos);
  EXPECT_THROW(BuildPyramid(cv::Mat::zeros(50, 50, CV_8UC1), o), InputError);
  o = PyramidOptions();
  o.interval = 0;
  EXPECT_FALSE(o.Check(&why));
  o = PyramidOptions();
  o.pad_x = -1;
  EXPECT_FALSE(o.Check(&why));
  EXPECT_THROW(BuildPyramid(cv::Mat(), PyramidOptions()), InputError);
}

TEST(FhogVisualize, GlyphFollowsTheEdge) {
  // A vertical edge: gradient along +x (bin 0), so each glyph is a vertical line.
  cv::Mat img = cv::Mat::zeros(64, 64, CV_8UC1);
  img.colRange(32, 64).setTo(255);
  const FhogMap m = ComputeFhog(img);
  const cv::Mat vis = VisualizeFhog(m, 16);
  ASSERT_EQ(vis.type(), CV_8UC1);
  ASSERT_EQ(vis.rows, m.rows * 16);
  ASSERT_EQ(vis.cols, m.cols * 16);
  // Cell (1, 2) holds the edge (pixels x 24..31 are cell 3 of the grid = map column 2).
  double best_c = 0;
  const cv::Mat cell = vis(cv::Rect(2 * 16, 1 * 16, 16, 16));
  cv::Mat colsum, rowsum;
  cv::reduce(cell, colsum, 0, cv::REDUCE_SUM, CV_64F);
  cv::reduce(cell, rowsum, 1, cv::REDUCE_SUM, CV_64F);
  cv::minMaxLoc(colsum, nullptr, &best_c);
  double best_r = 0;
  cv::minMaxLoc(rowsum, nullptr, &best_r);
  EXPECT_GT(best_c, 2 * best_r);  // one bright column, no bright row
  EXPECT_TRUE(VisualizeFhog(FhogMap()).empty());
}

}  // namespace
}  // namespace viewaug
