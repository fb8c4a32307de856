// Novel-view synthesis of a photographed object from an aligned 3D model (Rematas et al.,
// TPAMI 2016): the common input/output types and the method dispatcher.
//
// Methods (SynthesisOptions::method, augment/synth/synth_options.h):
//   "guided"             Sec. 3.1-3.2, Eq. 1 (guided.h): every output pixel is a weighted sum of
//                        photo pixels, weighted by the similarity of the model's position,
//                        normal, reflectance, radiance and image locality; reconstructs the
//                        object and its surroundings (white background sphere).
//   "reflectance-map"    Sec. 5 (reflectance_map.h): one view-space reflectance map per
//                        material, looked up with the target's view-space normals, times
//                        ambient occlusion, then CIE LAB histogram matching. View-dependent.
//   "projective"         baseline: copy the photo along the flow; disoccluded pixels black.
//   "projective-inpaint" baseline: the above plus cv::inpaint (Telea) of the disoccluded
//                        object pixels.
// Colour: photos are 8-bit sRGB (BGR). The reflectance maps and the baselines average in linear
// RGB (core/color.h); guided reconstruction sums sRGB values (guided.h: Eq. 1 on the image).
#pragma once

#include <memory>
#include <string>

#include <opencv2/core.hpp>

#include "augment/render/gbuffer.h"
#include "augment/render/scene.h"
#include "core/camera.h"
#include "augment/synth/synth_options.h"

namespace viewaug {

// What every method needs. The scene's current transforms (RenderScene::SetTransforms: model
// matrix, scale and the per-part matrices M_j of Sec. 4.2.3) are the alignment of the model to
// the photo; the novel view keeps them (only the camera changes).
// Work that depends only on the source (photo, source camera, scene and its transforms), kept
// between calls so that many novel views of one aligned object pay for it once: the working-size
// photo, the source geometry G-buffer and, for "reflectance-map", the linear photo and the
// reflectance maps. A method fills it on first use and reuses it while the photo (same pixel
// buffer, which the cache keeps alive: do not modify it in place), the source camera, the scene
// pointer and its transforms, the working resolution and the method's options are unchanged;
// otherwise it recomputes (so a stale cache can only cost time, never change a result: the output
// is byte-identical with and without one). Not thread-safe: one cache per thread of work (e.g.
// per object).
class SynthesisCache {
 public:
  SynthesisCache();
  ~SynthesisCache();
  SynthesisCache(const SynthesisCache&) = delete;
  SynthesisCache& operator=(const SynthesisCache&) = delete;
  struct Impl;  // augment/synth/internal.h
  Impl& impl() { return *impl_; }

 private:
  std::unique_ptr<Impl> impl_;
};

struct SynthesisInput {
  cv::Mat photo;                       // f1: CV_8UC3 BGR (sRGB), the size of `source`
  const RenderScene* scene = nullptr;  // the aligned model
  Camera source;                       // V: the photo's camera
  Camera target;                       // V': the novel view (defines the output size)
  // Environment and AO of the guide renders (radiance L of Sec. 3.1; ao_samples also sets the
  // ambient occlusion of the reflectance-map method). background_sphere and photo are set by
  // the methods themselves.
  RenderOptions render;
  // The pilot study of the paper's Table 1 ("Resynthesized", Sec. 6.1: the side views
  // "resynthesized ... by treating the visible part of the car as a disocclusion"); usually with
  // target == source. When >= 0, every object pixel of the target is reconstructed as if it
  // were disoccluded and no photo pixel near its own surface point may contribute:
  //  - guided: the flow is treated as undefined on the whole object (the sum runs over the
  //    object's class samples, as for a disoccluded pixel), and every photo candidate whose
  //    model surface point lies within this distance of the target pixel's surface point (in
  //    the unit cube of Dp: the model's world bounds scaled so the longest side is 1) has
  //    q = 0. 0 removes the exact correspondence only; 0.1 a disc of a tenth of the model.
  //    `visible` is 0 on the whole object.
  //  - reflectance-map: holds by construction (colours are looked up by normal and material,
  //    never by location), so the value has no effect.
  //  - projective, projective-inpaint: InputError (they can only copy along the flow).
  // < 0 (default): off, the methods as described above.
  double disocclude_object = -1.0;
  // Optional reuse of source-only work between calls (see SynthesisCache); null = none.
  SynthesisCache* cache = nullptr;
  // Empty if usable, else the reason ("photo: ..."); checked by every method (LogicError).
  bool Check(std::string* why) const;
};

struct SynthesisResult {
  cv::Mat image;    // CV_8UC3 BGR, the target's size: the synthesized novel view
  cv::Mat mask;     // CV_8U 255 where the model covers the pixel in the novel view, else 0
  // CV_8U 255 where the target pixel's model surface is seen in the photo (flow defined,
  // object pixels only), 0 where it is disoccluded or background.
  cv::Mat visible;
};

// Runs options.method at a working resolution of at most options.resolution (longest side of
// each camera; the photo is shrunk with INTER_AREA, the result resized back to the target's size).
// Requires input.Check() and options.Check() (throws InputError with the
// reason otherwise, since both come from user input).
SynthesisResult Synthesize(const SynthesisInput& input, const SynthesisOptions& options);

}  // namespace viewaug
