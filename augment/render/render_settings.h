// Options of the renderer as the manifest's "render" section sets them.
#pragma once

#include <string>

#include "core/options.h"

namespace viewaug {

// "render": how shape views are rendered (paper Sec. 3: representative lighting + AO).
struct RenderSettings : Checkable<RenderSettings> {
  std::string envmap;             // equirectangular HDR EXR; "" = blender-data's forest.exr
  double envmap_rotation = 0.0;   // degrees about +Z
  int ao_samples = 16;            // ambient-occlusion rays per pixel (0 = no AO)
  bool supersample = false;       // 2x2 supersampling
  // No background_sphere switch: each synthesis method sets the sphere it needs (guided and
  // projective render it so p, n, r, L exist everywhere, paper Sec. 3), so it is not an option.
  std::vector<OptionError> Errors() const;
};

}  // namespace viewaug
