// Target views on the viewing sphere for novel-view synthesis (paper Sec. 6.2: 28 views per
// training image). Strategies (ViewSamplingOptions::strategy):
//  - "grid":   an azimuth x elevation lattice over the ranges (cell centres), `count` views;
//  - "random": azimuth uniform, elevation uniform in area on the sphere (sin(elevation) uniform);
//  - "rare":   fills the azimuth x elevation bins the source dataset lacks: bins are visited from
//              the emptiest (fewest source objects) up, round-robin, one uniform view per visit.
// Distance is the source distance times a factor uniform in distance_scale; roll uniform in
// roll; focal length the source's, or uniform in focal_mm. Deterministic in (options, source,
// histogram, rng state).
#pragma once

#include <vector>

#include "core/camera.h"
#include "core/rng.h"
#include "augment/pipeline/pipeline_options.h"

namespace viewaug {

// Counts of source objects per (elevation bin, azimuth bin) over the ranges of the options:
// counts[e * azimuth_bins + a]. Azimuth bins split [azimuth[0], azimuth[1]) evenly, elevation
// bins split [elevation[0], elevation[1]] evenly.
struct ViewHistogram {
  int azimuth_bins = 0, elevation_bins = 0;
  std::vector<int64_t> counts;
};

// Bins the given source viewpoints with the options' ranges and bin counts (views outside the
// ranges are ignored).
ViewHistogram BinViews(const std::vector<ViewParams>& views, const ViewSamplingOptions& options);

// Returns options.count target views for an object seen from `source`. `histogram` is used by
// the "rare" strategy only (may be empty otherwise). Requires options.Check().
std::vector<ViewParams> SampleViews(const ViewSamplingOptions& options, const ViewParams& source,
                                    const ViewHistogram& histogram, Rng& rng);

}  // namespace viewaug
