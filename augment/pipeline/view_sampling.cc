#include "augment/pipeline/view_sampling.h"

#include <algorithm>
#include <cmath>
#include <numeric>

#include "core/error.h"

namespace viewaug {
namespace {

double Lerp(const Range& r, double t) { return r[0] + (r[1] - r[0]) * t; }

// Elevation uniform in area between the range's ends: sin(e) uniform.
double AreaUniformElevation(const Range& r, double u) {
  const double s0 = std::sin(DegToRad(r[0])), s1 = std::sin(DegToRad(r[1]));
  return RadToDeg(std::asin(std::clamp(s0 + (s1 - s0) * u, -1.0, 1.0)));
}

double WrapAzimuth(double a) {
  a = std::fmod(a, 360.0);
  return a < 0 ? a + 360.0 : a;
}

ViewParams Finish(const ViewSamplingOptions& o, const ViewParams& source, double az, double el, Rng& rng) {
  ViewParams v = source;
  v.azimuth = WrapAzimuth(az);
  v.elevation = el;
  v.distance = source.distance * Lerp(o.distance_scale, rng.Uniform());
  v.roll = Lerp(o.roll, rng.Uniform());
  if (o.focal_mm) v.focal_mm = Lerp(*o.focal_mm, rng.Uniform());
  v.shift_x = v.shift_y = 0.0;  // the compositor re-centres the object
  return v;
}

}  // namespace

ViewHistogram BinViews(const std::vector<ViewParams>& views, const ViewSamplingOptions& o) {
  ViewHistogram h;
  h.azimuth_bins = o.azimuth_bins;
  h.elevation_bins = o.elevation_bins;
  h.counts.assign(static_cast<size_t>(h.azimuth_bins) * h.elevation_bins, 0);
  const double az_span = o.azimuth[1] - o.azimuth[0];
  const double el_span = o.elevation[1] - o.elevation[0];
  for (const auto& v : views) {
    double a = v.azimuth;
    // Bring the azimuth into [azimuth[0], azimuth[0] + 360).
    a = o.azimuth[0] + WrapAzimuth(a - o.azimuth[0]);
    if (a >= o.azimuth[1] || v.elevation < o.elevation[0] || v.elevation > o.elevation[1]) continue;
    const int ai = std::min(h.azimuth_bins - 1, static_cast<int>((a - o.azimuth[0]) / az_span * h.azimuth_bins));
    const int ei = el_span > 0 ? std::min(h.elevation_bins - 1,
                                          static_cast<int>((v.elevation - o.elevation[0]) / el_span * h.elevation_bins))
                               : 0;
    ++h.counts[static_cast<size_t>(ei) * h.azimuth_bins + ai];
  }
  return h;
}

std::vector<ViewParams> SampleViews(const ViewSamplingOptions& o, const ViewParams& source,
                                    const ViewHistogram& histogram, Rng& rng) {
  std::string why;
  VA_CHECK(o.Check(&why), why);
  std::vector<ViewParams> out;
  out.reserve(o.count);
  if (o.count == 0) return out;
  const double az_span = o.azimuth[1] - o.azimuth[0];
  const double el_span = o.elevation[1] - o.elevation[0];
  if (o.strategy == ViewStrategy::kGrid) {
    // Choose the lattice so that cells are roughly square in degrees.
    int ne = std::max(1, static_cast<int>(std::lround(std::sqrt(o.count * el_span / std::max(az_span, 1e-9)))));
    ne = std::min(ne, o.count);
    const int na = (o.count + ne - 1) / ne;
    for (int i = 0; i < o.count; ++i) {
      const int ei = i / na, ai = i % na;
      const double az = o.azimuth[0] + az_span * (ai + 0.5) / na;
      const double el = o.elevation[0] + el_span * (ei + 0.5) / ne;
      out.push_back(Finish(o, source, az, el, rng));
    }
  } else if (o.strategy == ViewStrategy::kRandom) {
    for (int i = 0; i < o.count; ++i) {
      const double az = Lerp(o.azimuth, rng.Uniform());
      const double el = AreaUniformElevation(o.elevation, rng.Uniform());
      out.push_back(Finish(o, source, az, el, rng));
    }
  } else {  // rare
    VA_CHECK(histogram.azimuth_bins == o.azimuth_bins && histogram.elevation_bins == o.elevation_bins,
             "histogram bins do not match the options");
    std::vector<int> order(histogram.counts.size());
    std::iota(order.begin(), order.end(), 0);
    // Emptiest bins first; ties broken by a per-object random permutation so that different
    // objects fill different empty bins.
    std::vector<uint64_t> tie(order.size());
    for (auto& t : tie) t = rng.Next();
    std::stable_sort(order.begin(), order.end(), [&](int a, int b) {
      if (histogram.counts[a] != histogram.counts[b]) return histogram.counts[a] < histogram.counts[b];
      return tie[a] < tie[b];
    });
    // Use only the bins at the lowest count levels that are needed to hold `count` views.
    for (int i = 0; i < o.count; ++i) {
      const int bin = order[i % order.size()];
      const int ei = bin / o.azimuth_bins, ai = bin % o.azimuth_bins;
      const double az = o.azimuth[0] + az_span * (ai + rng.Uniform()) / o.azimuth_bins;
      const Range er = {o.elevation[0] + el_span * ei / o.elevation_bins,
                        o.elevation[0] + el_span * (ei + 1) / o.elevation_bins};
      out.push_back(Finish(o, source, az, AreaUniformElevation(er, rng.Uniform()), rng));
    }
  }
  return out;
}

}  // namespace viewaug
