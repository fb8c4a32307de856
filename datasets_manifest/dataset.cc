#include "datasets_manifest/dataset.h"

#include <algorithm>

namespace viewaug {

// VOCevaldet.m: the intersection is [max x1, max y1, min x2, min y2]; its width and height
// carry the +1 of inclusive pixel coordinates, and so does the union.
double BoxOverlap(const Box& a, const Box& b) {
  const double iw = std::min(a.xmax, b.xmax) - std::max(a.xmin, b.xmin) + 1;
  const double ih = std::min(a.ymax, b.ymax) - std::max(a.ymin, b.ymin) + 1;
  if (iw <= 0 || ih <= 0) return 0.0;
  const double inter = iw * ih;
  const double uni = a.Area() + b.Area() - inter;
  return uni > 0 ? inter / uni : 0.0;
}

}  // namespace viewaug
