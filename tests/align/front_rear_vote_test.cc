#include "augment/align/front_rear_vote.h"

#include <gtest/gtest.h>
#include <opencv2/imgproc.hpp>

#include <limits>

#include "core/error.h"
#include "core/parallel.h"
#include "core/rng.h"
#include "detectors/features/fhog.h"

namespace viewaug {
namespace {

// Background statistics from smoothed noise (a stand-in for natural photos).
WhiteningStats NoiseStats() {
  Rng rng(7);
  std::vector<FhogMap> maps;
  for (int i = 0; i < 6; ++i) {
    cv::Mat img(160, 160, CV_32F);
    for (int y = 0; y < img.rows; ++y)
      for (int x = 0; x < img.cols; ++x) img.at<float>(y, x) = static_cast<float>(rng.Uniform(0, 255));
    cv::GaussianBlur(img, img, cv::Size(0, 0), 2.0);
    maps.push_back(ComputeFhog(img, 8));
  }
  return EstimateWhiteningStats(maps, 12, "blurred noise");
}

// A side view of a toy object in a noisy photo: a grey body whose front end (on the left when
// front_left, i.e. azimuth 90) has vertical stripes and whose rear end is a dark block with a
// bright spot. The box is tight to the body.
cv::Mat ToyPhoto(bool front_left, Rng& rng, Box* box) {
  cv::Mat img(120, 200, CV_8UC3);
  for (int y = 0; y < img.rows; ++y)
    for (int x = 0; x < img.cols; ++x) {
      const uchar v = static_cast<uchar>(rng.Uniform(90, 170));
      img.at<cv::Vec3b>(y, x) = {v, v, v};
    }
  cv::GaussianBlur(img, img, cv::Size(0, 0), 1.5);
  const int x0 = 30 + static_cast<int>(rng.UniformInt(10)), y0 = 35 + static_cast<int>(rng.UniformInt(10));
  const int w = 130, h = 50;
  const int body = static_cast<int>(rng.Uniform(120, 150));
  cv::rectangle(img, cv::Rect(x0, y0, w, h), cv::Scalar(body, body, body), cv::FILLED);
  // The two ends, 30 px each.
  const int front_x = front_left ? x0 : x0 + w - 30, rear_x = front_left ? x0 + w - 30 : x0;
  for (int s = 0; s < 30; s += 6) cv::rectangle(img, cv::Rect(front_x + s, y0, 3, h), cv::Scalar(240, 240, 240), cv::FILLED);
  cv::rectangle(img, cv::Rect(rear_x, y0, 30, h), cv::Scalar(40, 40, 40), cv::FILLED);
  cv::circle(img, {rear_x + 15, y0 + 15}, 6, cv::Scalar(250, 250, 250), cv::FILLED);
  box->xmin = x0 + 1, box->ymin = y0 + 1, box->xmax = x0 + w, box->ymax = y0 + h;
  return img;
}

struct ToySet {
  std::vector<cv::Mat> photos;
  std::vector<VoteObject> objects;
  std::vector<bool> mislabelled;
};

// n toy objects, half seen with the front on the left (azimuth about 90), half mirrored (about
// 270); the ones in `wrong` are labelled turned by 180 degrees.
ToySet MakeToySet(int n, const std::vector<int>& wrong) {
  ToySet s;
  Rng rng(11);
  s.photos.resize(n);
  s.objects.resize(n);
  s.mislabelled.assign(n, false);
  for (int i = 0; i < n; ++i) {
    const bool left = i % 2 == 0;
    VoteObject& o = s.objects[i];
    s.photos[i] = ToyPhoto(left, rng, &o.box);
    o.photo = &s.photos[i];
    o.azimuth = (left ? 90 : 270) + rng.Uniform(-8, 8);
    o.elevation = rng.Uniform(0, 20);
  }
  for (int i : wrong) {
    s.objects[i].azimuth = std::fmod(s.objects[i].azimuth + 180, 360.0);
    s.mislabelled[i] = true;
  }
  return s;
}

FrontRearVoteOptions ToyOptions() {
  FrontRearVoteOptions o;
  o.cells = 24;  // the toy statistics allow maps of at most 12 cells a side
  return o;
}

TEST(FrontRearVote, TurnsTheMislabelledObjectsOnly) {
  const ToySet s = MakeToySet(30, {3, 8, 17});
  const FrontRearVote v = VoteFrontRear(s.objects, NoiseStats(), ToyOptions());
  ASSERT_EQ(v.turn.size(), s.objects.size());
  for (size_t i = 0; i < s.objects.size(); ++i) EXPECT_EQ(v.turn[i], s.mislabelled[i]) << "object " << i;
  // After the turns every label agrees with the set (a last round without changes).
  for (size_t i = 0; i < s.objects.size(); ++i) EXPECT_GT(v.margin[i], 0) << "object " << i;
  EXPECT_GE(v.rounds, 2);
}

TEST(FrontRearVote, AnObjectThatMayNotTurnKeepsItsLabel) {
  ToySet s = MakeToySet(30, {3, 8});
  s.objects[8].turnable = false;
  const FrontRearVote v = VoteFrontRear(s.objects, NoiseStats(), ToyOptions());
  EXPECT_TRUE(v.turn[3]);
  EXPECT_FALSE(v.turn[8]);
}

TEST(FrontRearVote, MarginIsAntisymmetricInTheObjectsOwnLabel) {
  // With the mirrors in the pool, turning one object's own label swaps its two means (its own
  // crop never enters them), so its margin changes sign exactly; the others' labels are the same.
  ToySet s = MakeToySet(20, {});
  const WhiteningStats stats = NoiseStats();
  const LdaWhitener w(stats, 0.1);
  const std::vector<double> m0 = FrontRearMargins(s.objects, w, ToyOptions());
  s.objects[5].azimuth += 180;
  const std::vector<double> m1 = FrontRearMargins(s.objects, w, ToyOptions());
  EXPECT_GT(m0[5], 2);
  EXPECT_NEAR(m1[5], -m0[5], 1e-9 * std::abs(m0[5]));
}

TEST(FrontRearVote, GroupsDoNotMix) {
  // Two groups of opposite conventions: within each the labels agree, so nothing turns; pooled,
  // the small group would be outvoted and turned.
  ToySet a = MakeToySet(20, {});
  ToySet b = MakeToySet(6, {});
  std::vector<VoteObject> all = a.objects;
  for (VoteObject o : b.objects) {
    o.azimuth = std::fmod(o.azimuth + 180, 360.0);  // group 1 calls the striped end the rear
    o.group = 1;
    all.push_back(o);
  }
  const FrontRearVote v = VoteFrontRear(all, NoiseStats(), ToyOptions());
  for (size_t i = 0; i < all.size(); ++i) EXPECT_FALSE(v.turn[i]) << "object " << i;
}

TEST(FrontRearVote, SameResultForOneAndTwoThreads) {
  const ToySet s = MakeToySet(24, {2, 9});
  const WhiteningStats stats = NoiseStats();
  FrontRearVote one, two;
  {
    ThreadScope t(1);
    one = VoteFrontRear(s.objects, stats, ToyOptions());
  }
  {
    ThreadScope t(2);
    two = VoteFrontRear(s.objects, stats, ToyOptions());
  }
  EXPECT_EQ(one.turn, two.turn);
  EXPECT_EQ(one.margin, two.margin);  // bit for bit
  EXPECT_EQ(one.rounds, two.rounds);
}

TEST(FrontRearVote, TakesGreyAndBgraPhotosAlike) {
  ToySet s = MakeToySet(12, {});
  const LdaWhitener w(NoiseStats(), 0.1);
  const std::vector<double> bgr = FrontRearMargins(s.objects, w, ToyOptions());
  std::vector<cv::Mat> other(s.photos.size());
  for (size_t i = 0; i < s.photos.size(); ++i) {
    cv::cvtColor(s.photos[i], other[i], i % 2 ? cv::COLOR_BGR2GRAY : cv::COLOR_BGR2BGRA);
    s.objects[i].photo = &other[i];
  }
  const std::vector<double> mixed = FrontRearMargins(s.objects, w, ToyOptions());
  for (size_t i = 0; i < bgr.size(); ++i) EXPECT_NEAR(mixed[i], bgr[i], 1e-9 * (1 + std::abs(bgr[i]))) << i;
}

// VoteCrop keeps what the vote reads of a photo and nothing more: margins from the crops equal
// those from the whole photos bit for bit, whether the object lies inside the photo, at its
// border (the crop then stops at the border, where the vote repeats the edge) or on a
// fractional box.
TEST(FrontRearVote, TheVoteCropGivesTheSameMargins) {
  const ToySet s = MakeToySet(12, {4});
  Rng rng(3);
  const size_t n = s.objects.size();
  std::vector<cv::Mat> big(n), crops(n);
  std::vector<VoteObject> full = s.objects, cropped = s.objects;
  for (size_t i = 0; i < n; ++i) {
    cv::Mat canvas(500, 1000, CV_8UC3);
    cv::randu(canvas, cv::Scalar::all(60), cv::Scalar::all(200));
    const int ox = i % 3 == 0 ? 0 : i % 3 == 1 ? 400 : 1000 - s.photos[i].cols;
    const int oy = i % 4 == 0 ? 0 : i % 4 == 1 ? 190 : 500 - s.photos[i].rows;
    s.photos[i].copyTo(canvas(cv::Rect(ox, oy, s.photos[i].cols, s.photos[i].rows)));
    big[i] = canvas;
    const double frac = i % 2 ? 0.5 : 0.0;
    full[i].photo = &big[i];
    full[i].box = {s.objects[i].box.xmin + ox + frac, s.objects[i].box.ymin + oy, s.objects[i].box.xmax + ox + frac,
                   s.objects[i].box.ymax + oy - frac};
    crops[i] = VoteCrop(big[i], full[i].box, &cropped[i].box);
    cropped[i].photo = &crops[i];
    EXPECT_EQ(crops[i].channels(), 1);
    EXPECT_LT(crops[i].total(), big[i].total()) << i;
    EXPECT_DOUBLE_EQ(cropped[i].box.Width(), full[i].box.Width());
  }
  const LdaWhitener w(NoiseStats(), 0.1);
  const std::vector<double> a = FrontRearMargins(full, w, ToyOptions()), b = FrontRearMargins(cropped, w, ToyOptions());
  EXPECT_EQ(a, b);
  EXPECT_NE(a, std::vector<double>(n, 0.0));
  Box ignored;
  EXPECT_THROW(VoteCrop(big[0], {1200, 10, 1300, 40}, &ignored), InputError);
  EXPECT_THROW(VoteCrop(cv::Mat(), {1, 1, 10, 10}, &ignored), InputError);
  EXPECT_TRUE(FlipTurnable(1.0, 1.25, 0.25));
  EXPECT_FALSE(FlipTurnable(1.0, 1.26, 0.25));
}

TEST(FrontRearVote, AloneThereIsNoVote) {
  ToySet s = MakeToySet(1, {});
  const LdaWhitener w(NoiseStats(), 0.1);
  EXPECT_EQ(FrontRearMargins(s.objects, w, ToyOptions()), std::vector<double>{0.0});
}

TEST(FrontRearVote, RejectsBadOptionsAndInputs) {
  ToySet s = MakeToySet(2, {});
  const WhiteningStats stats = NoiseStats();
  FrontRearVoteOptions o = ToyOptions();
  o.rounds = 0;
  EXPECT_THROW(VoteFrontRear(s.objects, stats, o), InputError);
  o = ToyOptions();
  o.sigma_azimuth = 0;
  EXPECT_THROW(VoteFrontRear(s.objects, stats, o), InputError);
  o = ToyOptions();
  o.factor_memory_mb = 0;
  EXPECT_THROW(VoteFrontRear(s.objects, stats, o), InputError);
  ToySet outside = s;
  outside.objects[1].box = {500, 10, 560, 40};  // right of the 200 px photo
  EXPECT_THROW(VoteFrontRear(outside.objects, stats, ToyOptions()), InputError);
  outside.objects[1].box = {10, 10, std::numeric_limits<double>::infinity(), 40};
  EXPECT_THROW(VoteFrontRear(outside.objects, stats, ToyOptions()), InputError);
  cv::Mat f32;
  s.photos[0].convertTo(f32, CV_32F);
  outside = s;
  outside.objects[0].photo = &f32;
  EXPECT_THROW(VoteFrontRear(outside.objects, stats, ToyOptions()), InputError);
  s.objects[1].photo = nullptr;
  EXPECT_THROW(VoteFrontRear(s.objects, stats, ToyOptions()), InputError);
}

}  // namespace
}  // namespace viewaug
