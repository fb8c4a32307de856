#include "eval/pr_plot.h"

#include <algorithm>
#include <cmath>
#include <cstdio>

#include <opencv2/imgproc.hpp>

#include "core/error.h"

namespace viewaug::eval {

namespace {

// Tableau 10, in BGR.
const cv::Scalar kPalette[] = {
    {180, 119, 31}, {14, 127, 255}, {44, 160, 44},  {40, 39, 214},  {189, 103, 148},
    {75, 86, 140},  {194, 119, 227}, {127, 127, 127}, {34, 189, 188}, {207, 190, 23},
};
constexpr int kPaletteSize = sizeof(kPalette) / sizeof(kPalette[0]);
constexpr int kFont = cv::FONT_HERSHEY_SIMPLEX;

std::string Fixed(double v, int decimals) {
  char buf[32];
  std::snprintf(buf, sizeof(buf), "%.*f", decimals, v);
  return buf;
}

// A polyline, dashed (8 px on, 6 px off, continuing across vertices) when `dashed`.
void DrawPolyline(cv::Mat& img, const std::vector<cv::Point2d>& pts, const cv::Scalar& color,
                  int thickness, bool dashed) {
  constexpr int kShift = 4;  // sub-pixel precision for smooth anti-aliased lines
  auto fixed = [](const cv::Point2d& p) {
    return cv::Point(static_cast<int>(std::lround(p.x * (1 << kShift))),
                     static_cast<int>(std::lround(p.y * (1 << kShift))));
  };
  if (pts.size() == 1) {
    cv::circle(img, fixed(pts[0]), (thickness + 1) << kShift, color, cv::FILLED, cv::LINE_AA, kShift);
    return;
  }
  double phase = 0.0;  // distance along the dash pattern
  constexpr double kOn = 8.0, kPeriod = 14.0;
  for (size_t i = 1; i < pts.size(); ++i) {
    const cv::Point2d a = pts[i - 1], b = pts[i];
    if (!dashed) {
      cv::line(img, fixed(a), fixed(b), color, thickness, cv::LINE_AA, kShift);
      continue;
    }
    const double len = cv::norm(b - a);
    double s = 0.0;
    while (s < len) {
      const double in_period = std::fmod(phase + s, kPeriod);
      const double run = in_period < kOn ? kOn - in_period : kPeriod - in_period;
      const double e = std::min(len, s + run);
      if (in_period < kOn)
        cv::line(img, fixed(a + (b - a) * (s / len)), fixed(a + (b - a) * (e / len)), color,
                 thickness, cv::LINE_AA, kShift);
      s = e;
    }
    phase = std::fmod(phase + len, kPeriod);
  }
}

// Points sampled every pixel along the polylines that fall inside `r` (legend placement).
long SamplesInside(const std::vector<std::vector<cv::Point2d>>& polylines, const cv::Rect& r) {
  long n = 0;
  auto inside = [&](const cv::Point2d& p) {
    return p.x >= r.x && p.x < r.x + r.width && p.y >= r.y && p.y < r.y + r.height;
  };
  for (const auto& pts : polylines) {
    for (size_t i = 0; i < pts.size(); ++i) {
      if (i == 0) {
        n += inside(pts[0]);
        continue;
      }
      const cv::Point2d a = pts[i - 1], b = pts[i];
      const int steps = std::max(1, static_cast<int>(std::ceil(cv::norm(b - a))));
      for (int k = 1; k <= steps; ++k) n += inside(a + (b - a) * (static_cast<double>(k) / steps));
    }
  }
  return n;
}

void PutText(cv::Mat& img, const std::string& text, cv::Point org, double scale,
             const cv::Scalar& color, int thickness = 1) {
  cv::putText(img, text, org, kFont, scale, color, thickness, cv::LINE_AA);
}

cv::Size TextSize(const std::string& text, double scale, int thickness = 1) {
  int baseline = 0;
  return cv::getTextSize(text, kFont, scale, thickness, &baseline);
}

}  // namespace

PrCurve CurveFromResult(const ApResult& result, const std::string& label, bool normalized) {
  PrCurve c;
  c.label = label;
  c.recall = result.recall;
  if (normalized && !result.precision_normalized.empty()) {
    c.precision = result.precision_normalized;
    c.ap = result.ap_normalized;
  } else {
    c.precision = result.precision;
    c.ap = result.ap;
  }
  return c;
}

bool PrPlotOptions::Check(std::string* why) const {
  if (width < 200 || height < 150) {
    if (why) *why = Str("PrPlotOptions: size ", width, "x", height, " is below 200x150");
    return false;
  }
  if (line_thickness < 1 || line_thickness > 10) {
    if (why) *why = Str("PrPlotOptions.line_thickness = ", line_thickness, " must be in [1, 10]");
    return false;
  }
  return true;
}

namespace {

// The plot with the legend inside the plot area (in the corner that hides the fewest curve
// samples; *hidden gets that count) or, with legend_outside, in a column right of a narrower
// plot area (*column: that column's width).
cv::Mat DrawPrPlotLayout(const std::vector<PrCurve>& curves, const PrPlotOptions& options,
                         bool legend_outside, long* hidden, int* column) {
  const int W = options.width, H = options.height;
  // Text scales with the image so that a 400 px plot and a 1600 px plot both read well.
  const double s = std::clamp(std::min(W / 800.0, H / 600.0), 0.4, 3.0);
  const double tick_scale = 0.5 * s, label_scale = 0.65 * s, title_scale = 0.75 * s,
               legend_scale = 0.55 * s;
  const int text_th = std::max(1, static_cast<int>(std::lround(s)));
  const cv::Scalar black(0, 0, 0), grid(225, 225, 225), axis(60, 60, 60);

  // Legend size (from its text alone).
  std::vector<std::string> lines;
  int text_w = 0, text_h = 0;
  for (const PrCurve& c : curves) {
    lines.push_back(c.label + (std::isnan(c.ap) ? "  (AP n/a)" : "  (AP " + Fixed(c.ap, 3) + ")"));
    const cv::Size ts = TextSize(lines.back(), legend_scale, text_th);
    text_w = std::max(text_w, ts.width);
    text_h = std::max(text_h, ts.height);
  }
  const int pad = static_cast<int>(8 * s), sample = static_cast<int>(30 * s);
  const int row = text_h + static_cast<int>(10 * s);
  const int box_w = pad + sample + pad + text_w + pad;
  const int box_h = pad + row * static_cast<int>(lines.size()) - static_cast<int>(10 * s) + pad;
  *column = box_w + 2 * pad;

  cv::Mat img(H, W, CV_8UC3, cv::Scalar(255, 255, 255));
  const int left = static_cast<int>(85 * s);
  const int right = legend_outside ? box_w + 2 * pad : static_cast<int>(25 * s);
  const int top = static_cast<int>((options.title.empty() ? 25 : 50) * s);
  const int bottom = static_cast<int>(70 * s);
  const cv::Rect plot(left, top, W - left - right, H - top - bottom);
  auto X = [&](double r) { return plot.x + r * plot.width; };
  auto Y = [&](double p) { return plot.y + (1.0 - p) * plot.height; };

  // Grid and ticks every 0.1, labels every 0.1 (one decimal).
  for (int i = 0; i <= 10; ++i) {
    const double v = i / 10.0;
    const int x = static_cast<int>(std::lround(X(v))), y = static_cast<int>(std::lround(Y(v)));
    if (i > 0 && i < 10) {
      cv::line(img, {x, plot.y}, {x, plot.y + plot.height}, grid, 1);
      cv::line(img, {plot.x, y}, {plot.x + plot.width, y}, grid, 1);
    }
    const int tick = std::max(4, static_cast<int>(6 * s));
    cv::line(img, {x, plot.y + plot.height}, {x, plot.y + plot.height + tick}, axis, 1);
    cv::line(img, {plot.x - tick, y}, {plot.x, y}, axis, 1);
    const std::string t = Fixed(v, 1);
    const cv::Size ts = TextSize(t, tick_scale, text_th);
    PutText(img, t, {x - ts.width / 2, plot.y + plot.height + tick + ts.height + 4}, tick_scale,
            black, text_th);
    PutText(img, t, {plot.x - tick - ts.width - 4, y + ts.height / 2}, tick_scale, black, text_th);
  }
  cv::rectangle(img, plot, axis, 1);

  // Axis labels: "recall" centred below; "precision" rotated 90 degrees on the left.
  {
    const std::string xl = "recall";
    const cv::Size xs = TextSize(xl, label_scale, text_th);
    PutText(img, xl, {plot.x + (plot.width - xs.width) / 2, H - static_cast<int>(15 * s)},
            label_scale, black, text_th);
    const std::string yl = "precision";
    const cv::Size ys = TextSize(yl, label_scale, text_th);
    cv::Mat strip(ys.height + 10, ys.width + 4, CV_8UC3, cv::Scalar(255, 255, 255));
    PutText(strip, yl, {2, ys.height + 2}, label_scale, black, text_th);
    cv::Mat rotated;
    cv::rotate(strip, rotated, cv::ROTATE_90_COUNTERCLOCKWISE);
    const int rx = std::max(0, static_cast<int>(8 * s));
    const int ry = plot.y + (plot.height - rotated.rows) / 2;
    if (ry >= 0 && ry + rotated.rows <= H && rx + rotated.cols <= W)
      rotated.copyTo(img(cv::Rect(rx, ry, rotated.cols, rotated.rows)));
  }
  if (!options.title.empty()) {
    const cv::Size ts = TextSize(options.title, title_scale, text_th);
    PutText(img, options.title, {std::max(2, (W - ts.width) / 2), top - static_cast<int>(15 * s)},
            title_scale, black, text_th);
  }

  // Curves, clipped to the plot area.
  cv::Mat area = img(plot);
  std::vector<std::vector<cv::Point2d>> polylines(curves.size());  // in image pixels
  for (size_t c = 0; c < curves.size(); ++c) {
    std::vector<cv::Point2d> pts;
    for (size_t k = 0; k < curves[c].recall.size(); ++k) {
      const double r = curves[c].recall[k], p = curves[c].precision[k];
      if (!std::isfinite(r) || !std::isfinite(p)) continue;
      pts.emplace_back(X(r) - plot.x, Y(p) - plot.y);
      polylines[c].emplace_back(X(r), Y(p));
    }
    if (pts.empty()) continue;
    DrawPolyline(area, pts, kPalette[c % kPaletteSize], options.line_thickness,
                 c >= static_cast<size_t>(kPaletteSize));
  }

  // Legend inside the plot, in the corner that hides the least of the curves (bottom-left,
  // where PR curves rarely pass, on ties), or right of it.
  *hidden = 0;
  if (!curves.empty()) {
    const int x0 = plot.x + pad, x1 = plot.x + plot.width - pad - box_w;
    const int y0 = plot.y + pad, y1 = plot.y + plot.height - pad - box_h;
    const cv::Rect candidates[] = {{x0, y1, box_w, box_h},
                                   {x1, y0, box_w, box_h},
                                   {x1, y1, box_w, box_h},
                                   {x0, y0, box_w, box_h}};
    cv::Rect box = candidates[0];
    long best = -1;
    for (const cv::Rect& cand : candidates) {
      const long h = SamplesInside(polylines, cand);
      if (best < 0 || h < best) {
        best = h;
        box = cand;
      }
    }
    if (legend_outside) {
      box = cv::Rect(plot.x + plot.width + pad, plot.y, box_w, box_h);
      best = 0;
    }
    *hidden = best;
    const cv::Rect clipped = box & cv::Rect(0, 0, W, H);
    img(clipped).setTo(cv::Scalar(255, 255, 255));
    cv::rectangle(img, clipped, cv::Scalar(160, 160, 160), 1);
    for (size_t c = 0; c < lines.size(); ++c) {
      const int base = box.y + pad + static_cast<int>(c) * row + text_h;
      const int mid = base - text_h / 2;
      DrawPolyline(img, {cv::Point2d(box.x + pad, mid), cv::Point2d(box.x + pad + sample, mid)},
                   kPalette[c % kPaletteSize], options.line_thickness,
                   c >= static_cast<size_t>(kPaletteSize));
      PutText(img, lines[c], {box.x + pad + sample + pad, base}, legend_scale, black, text_th);
    }
  }
  return img;
}

}  // namespace

cv::Mat DrawPrPlot(const std::vector<PrCurve>& curves, const PrPlotOptions& options) {
  std::string why;
  VA_CHECK(options.Check(&why), why);
  for (const PrCurve& c : curves)
    VA_CHECK(c.recall.size() == c.precision.size(), "curve '", c.label, "': size mismatch");
  long hidden = 0;
  int column = 0;
  cv::Mat inside = DrawPrPlotLayout(curves, options, false, &hidden, &column);
  // Every corner hides some curve: a legend column on the right, if the plot keeps at least
  // half the width.
  if (hidden == 0 || column > options.width / 2) return inside;
  return DrawPrPlotLayout(curves, options, true, &hidden, &column);
}

void WritePrPlot(const fs::path& path, const std::vector<PrCurve>& curves,
                 const PrPlotOptions& options) {
  WriteImage(path, DrawPrPlot(curves, options));
}

}  // namespace viewaug::eval
