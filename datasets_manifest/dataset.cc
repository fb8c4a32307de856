#include "datasets_manifest/dataset.h"

#include <algorithm>
#include <cmath>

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

std::string PoseFromAzimuth(double azimuth) {
  const double a = std::fmod(std::fmod(azimuth, 360.0) + 360.0, 360.0);
  if (a >= 45 && a < 135) return "Left";
  if (a >= 135 && a < 225) return "Rear";
  if (a >= 225 && a < 315) return "Right";
  return "Frontal";
}

}  // namespace viewaug
