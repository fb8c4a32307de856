#include "eval/pr_plot.h"

#include <cmath>
#include <cstdlib>
#include <unistd.h>

#include <gtest/gtest.h>
#include <opencv2/imgcodecs.hpp>

namespace viewaug::eval {
namespace {

// Pixels within `tol` (per channel) of `bgr` inside `roi`.
int CountColor(const cv::Mat& img, const cv::Rect& roi, cv::Vec3b bgr, int tol = 10) {
  int n = 0;
  for (int y = roi.y; y < roi.y + roi.height; ++y)
    for (int x = roi.x; x < roi.x + roi.width; ++x) {
      const cv::Vec3b p = img.at<cv::Vec3b>(y, x);
      if (std::abs(p[0] - bgr[0]) <= tol && std::abs(p[1] - bgr[1]) <= tol &&
          std::abs(p[2] - bgr[2]) <= tol)
        ++n;
    }
  return n;
}

const cv::Vec3b kBlue(180, 119, 31), kOrange(14, 127, 255), kGreen(44, 160, 44);

std::vector<PrCurve> TwoCurves() {
  PrCurve a{"high", {0.0, 0.5, 1.0}, {0.9, 0.9, 0.9}, 0.9};
  PrCurve b{"low", {0.1, 0.5, 0.8}, {0.3, 0.3, 0.3}, 0.2};
  return {a, b};
}

TEST(PrPlot, DrawsEachCurveWhereItBelongs) {
  PrPlotOptions o;
  o.title = "test";
  const cv::Mat img = DrawPrPlot(TwoCurves(), o);
  ASSERT_EQ(img.cols, 800);
  ASSERT_EQ(img.rows, 600);
  ASSERT_EQ(img.type(), CV_8UC3);
  // Curve 1 (blue) is a horizontal line at precision 0.9 - the upper part of the image; curve 2
  // (orange) at precision 0.3, from recall 0.1 to 0.8. Compare the upper and lower halves of
  // the right-middle of the plot, away from the legend (bottom-left).
  const cv::Rect upper(400, 0, 300, 300), lower(400, 300, 300, 300);
  EXPECT_GT(CountColor(img, upper, kBlue), 300);
  EXPECT_EQ(CountColor(img, lower, kBlue), 0);
  EXPECT_GT(CountColor(img, lower, kOrange), 300);
  EXPECT_EQ(CountColor(img, upper, kOrange), 0);
  // No third colour.
  EXPECT_EQ(CountColor(img, cv::Rect(0, 0, img.cols, img.rows), kGreen), 0);
  // The orange line stops at recall 0.8: nothing orange near the right border of the plot.
  EXPECT_EQ(CountColor(img, cv::Rect(img.cols - 100, 0, 100, img.rows), kOrange), 0);
  // Deterministic.
  const cv::Mat again = DrawPrPlot(TwoCurves(), o);
  EXPECT_EQ(cv::norm(img, again, cv::NORM_INF), 0.0);
}

TEST(PrPlot, LegendAvoidsTheCurves) {
  // Curves along the bottom (precision 0.05, all recalls): the legend must go to the top and
  // leave the whole line visible (~690 px long, 2 px thick at 800x600).
  PrCurve a{"bottom", {0.0, 1.0}, {0.05, 0.05}, 0.05};
  PrCurve b{"left", {0.02, 0.02}, {0.0, 1.0}, 0.02};  // and a vertical one on the left
  const cv::Mat img = DrawPrPlot({a, b});
  EXPECT_GT(CountColor(img, cv::Rect(0, 300, img.cols, 300), kBlue), 2 * 650);
  EXPECT_GT(CountColor(img, cv::Rect(0, 0, 200, img.rows), kOrange), 2 * 450);
}

TEST(PrPlot, LegendMovesBesideThePlotWhenEveryCornerIsTaken) {
  // Curves through all four corners: inside, the legend would hide one of them; it goes to a
  // column on the right instead, so every curve keeps its far end (the image stays 800x600).
  PrCurve a{"top", {0.0, 1.0}, {0.98, 0.98}, 0.9};
  PrCurve b{"bottom", {0.0, 1.0}, {0.02, 0.02}, 0.1};
  const cv::Mat img = DrawPrPlot({a, b});
  ASSERT_EQ(img.cols, 800);
  ASSERT_EQ(img.rows, 600);
  // Both lines span the (narrower) plot area: blue and orange along their whole rows.
  EXPECT_GT(CountColor(img, cv::Rect(0, 0, img.cols, 300), kBlue), 2 * 450);
  EXPECT_GT(CountColor(img, cv::Rect(0, 300, img.cols, 300), kOrange), 2 * 450);
  // The legend is right of the plot (whose frame ends near x = 555 here): its blue sample.
  EXPECT_GT(CountColor(img, cv::Rect(565, 0, 235, 100), kBlue), 20);
  EXPECT_EQ(CountColor(img, cv::Rect(565, 100, 235, 500), kBlue), 0);
}

TEST(PrPlot, HandlesEmptyAndNaNCurvesAndManyCurves) {
  PrCurve nan_curve{"no positives", {std::nan("")}, {0.0}, std::nan("")};
  PrCurve empty{"no detections", {}, {}, 0.0};
  cv::Mat img = DrawPrPlot({nan_curve, empty});
  EXPECT_EQ(img.cols, 800);
  // Nothing blue beyond the legend's short samples.
  EXPECT_LT(CountColor(img, cv::Rect(0, 0, img.cols, img.rows), kBlue), 200);
  std::vector<PrCurve> many;
  for (int i = 0; i < 12; ++i) {
    std::string label = "c";
    label += std::to_string(i);  // not "c" + ...: g++ 12 -O3 false -Wrestrict (PR 105329)
    many.push_back({label, {0.0, 1.0}, {0.05 + 0.08 * i, 0.05 + 0.08 * i}, 0.5});
  }
  PrPlotOptions small;
  small.width = 400;
  small.height = 300;
  img = DrawPrPlot(many, small);
  EXPECT_EQ(img.cols, 400);
  EXPECT_EQ(img.rows, 300);
  PrPlotOptions tiny;
  tiny.width = 100;
  EXPECT_FALSE(tiny.Check(nullptr));
}

TEST(PrPlot, CurveFromResultAndPng) {
  ApResult r;
  r.recall = {0.5, 1.0};
  r.precision = {1.0, 0.5};
  r.ap = 0.75;
  r.precision_normalized = {1.0, 0.8};
  r.ap_normalized = 0.9;
  PrCurve c = CurveFromResult(r, "x");
  EXPECT_EQ(c.precision, r.precision);
  EXPECT_EQ(c.ap, 0.75);
  c = CurveFromResult(r, "x", true);
  EXPECT_EQ(c.precision, r.precision_normalized);
  EXPECT_EQ(c.ap, 0.9);

  const fs::path path =
      fs::temp_directory_path() / ("viewaug_pr_plot_test_" + std::to_string(::getpid())) / "pr.png";
  WritePrPlot(path, TwoCurves());
  const cv::Mat back = cv::imread(path.string(), cv::IMREAD_COLOR);
  ASSERT_FALSE(back.empty());
  EXPECT_EQ(cv::norm(back, DrawPrPlot(TwoCurves()), cv::NORM_INF), 0.0);  // PNG is lossless
  fs::remove_all(path.parent_path());
}

}  // namespace
}  // namespace viewaug::eval
