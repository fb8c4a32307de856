// Helpers shared by the synthesis methods (not a public API).
#pragma once

#include <opencv2/core.hpp>

#include <array>
#include <memory>
#include <vector>

#include "augment/render/flow.h"
#include "augment/render/gbuffer.h"
#include "augment/synth/reflectance_map.h"
#include "augment/synth/synth.h"

namespace viewaug {

// What a SynthesisCache holds (synth.h), each part with the key it was made for.
struct SynthesisCache::Impl {
  // Synthesize's working-size photo: made from `photo_in` (shallow, keeps the buffer alive)
  // shrunk by `photo_scale` < 1.
  cv::Mat photo_in, photo_small;
  double photo_scale = 1.0;
  // The source: working photo (shallow), camera, scene and its transforms.
  bool source_valid = false;
  cv::Mat photo;
  Camera source;
  const RenderScene* scene = nullptr;
  SceneTransforms transforms;
  GBuffer source_geometry;  // RenderGuide(input, source, false, false, 0)
  // reflectance-map: its options, the linear photo and the maps (valid with the source).
  bool rm_valid = false;
  ReflectanceMapOptions rm_options;
  cv::Mat photo_linear;
  cv::Mat reference_lab;  // ReferenceLab(photo_linear, source mask) when histogram matching
  std::shared_ptr<const ReflectanceMaps> maps;
};

}  // namespace viewaug

namespace viewaug::synth_internal {

// Whether `cache` holds the source work for input (photo buffer, source camera, scene, transforms).
bool CacheHoldsSource(const SynthesisCache::Impl& cache, const SynthesisInput& input);
// The source geometry G-buffer RenderGuide(input, input.source, false, false, 0), taken from
// input.cache when it holds it, else rendered (and stored there when input.cache is set, which
// then drops its method entries). Geometry planes do not depend on envmap, AO or seed.
GBuffer SourceGeometry(const SynthesisInput& input);

// Renders the model for camera `cam` with input.render, forcing photo = false and the given
// background sphere / shading switches, and only `planes` (RenderOptions::planes).
GBuffer RenderGuide(const SynthesisInput& input, const Camera& cam, bool background_sphere,
                    bool shade, int ao_samples, uint32_t planes = kAllPlanes);

// Throws LogicError unless input.Check().
void RequireValid(const SynthesisInput& input);

// guided.cc's sums of Eq. 1 over n candidates, {sum c^s, sum c^s f1_0, _1, _2} for integer
// s = power >= 1, whose features are planes[k * n + i] (k < kGuidedFeatures, in guided.cc's
// Feature order), against target features t (kGuidedFeatures floats), on the active
// instruction set (core/isa.h). Exposed so that tests can compare the paths bit for bit.
constexpr int kGuidedFeatures = 24;
std::array<double, 4> GuidedCandidateSums(const std::vector<float>& planes, size_t n, const float* t, float wn,
                                          float eps, int power);
// 255 where m != 0.
cv::Mat To255(const cv::Mat& m);

// Object pixels of the target seen in the photo: target.mask & flow.visible, as 0/255.
cv::Mat VisibleObject(const GBuffer& target, const Flow& flow);

}  // namespace viewaug::synth_internal
