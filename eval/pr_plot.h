// Precision-recall plots drawn with OpenCV (no plotting library): axes from 0 to 1 with ticks
// every 0.1 and a light grid, axis labels, an optional title, one polyline per curve in a fixed
// palette of distinct colours, and a legend "LABEL  (AP 0.xyz)" per curve, placed in the corner
// of the plot that hides the least of the curves (bottom-left on ties).
#pragma once

#include <string>
#include <vector>

#include <opencv2/core.hpp>

#include "core/io.h"
#include "eval/ap.h"

namespace viewaug::eval {

struct PrCurve {
  std::string label;               // legend text, e.g. "Side+synth N=3"
  std::vector<double> recall;      // same length as precision; NaN points are skipped
  std::vector<double> precision;
  double ap = 0.0;                 // shown in the legend ("AP n/a" when NaN)
};

// The curve of an ApResult (its recall and precision, or its normalised precision when
// `normalized` and present; the AP shown follows).
PrCurve CurveFromResult(const ApResult& result, const std::string& label,
                        bool normalized = false);

struct PrPlotOptions {
  int width = 800;            // image size in pixels
  int height = 600;
  std::string title;          // drawn above the plot when non-empty
  int line_thickness = 2;     // curve thickness in pixels
  bool Check(std::string* why) const;  // width >= 200, height >= 150, thickness in [1, 10]
};

// The plot as an 8-bit BGR image of options.width x options.height. Requires options.Check().
// Deterministic (same input -> same pixels). Curves beyond the palette (10 colours) reuse
// colours with a dashed pattern.
cv::Mat DrawPrPlot(const std::vector<PrCurve>& curves, const PrPlotOptions& options = {});

// DrawPrPlot, written as PNG (or by the extension) atomically.
void WritePrPlot(const fs::path& path, const std::vector<PrCurve>& curves,
                 const PrPlotOptions& options = {});

}  // namespace viewaug::eval
