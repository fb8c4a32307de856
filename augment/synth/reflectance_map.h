// Per-material view-space reflectance maps (Rematas et al. 2016, Sec. 5; Horn 1979):
//
//   A_i(omega) = sum_x gamma_i(omega, x) f1(x) / sum_x gamma_i(omega, x),
//   gamma_i(omega, x) = q_i(x) exp(-alpha |1 - <R n(x), omega>|^2),
//
// q_i(x) = 0 outside the object mask, 1 where the material at x is i, `unobserved_weight`
// (1e-4) for the other object pixels (so a material not seen in the photo gets the colours of
// the others). R n(x) is the view-space normal of the model rendered from V with the scene's
// (per-part) transforms: GBuffer::normal_view. A novel view is f2(x) = A_i(R' n(x)) (the
// target's view-space normal), times ambient occlusion, then CIE LAB histogram matching of the
// object against the photo's object pixels (histogram.h) to restore the contrast the convex
// combination loses. Highlights move with the view (the maps are in view space).
//
// Direction parameterisation: the view-space hemisphere facing the camera (z <= 0; camera
// coordinates x right, y down, z forward) is mapped to the square [-1, 1]^2 by the
// hemi-octahedral map (Cigolle et al. 2014, "A survey of efficient representations for
// independent unit vectors"): p = n / (|x| + |y| + |z|), (u, v) = (p.x + p.y, p.x - p.y).
// It is a bijection of the hemisphere onto the square with no wasted cells and bounded
// distortion (unlike the lit-sphere disk, which crowds grazing normals into its rim). Normals
// with z > 0 (possible under perspective) are clamped to the horizon z = 0. Table cell (i, j)
// of an N x N map is centred at u = -1 + (i + 0.5) 2 / N (column i), v likewise (row j);
// lookups are bilinear (clamped at the border).
//
// Computation: photo pixels are first binned per material into a 2N x 2N table of the same
// parameterisation (sum of f1, count and mean normal per bin); every map entry is then the
// kernel sum over the non-empty bins, with the kernel tabulated over 1 - <n, omega> in [0, 2].
// Binning is exact up to the spread of normals within a bin (< 3 degrees at N = 32), far
// below the kernel's width (alpha = 4: half weight at ~36 degrees).
#pragma once

#include <string>
#include <vector>

#include <Eigen/Core>
#include <opencv2/core.hpp>

#include "augment/render/gbuffer.h"
#include "augment/synth/synth.h"
#include "augment/synth/synth_options.h"

namespace viewaug {

// The hemi-octahedral map (see above): unit view-space normal -> (u, v) in [-1, 1]^2.
Eigen::Vector2f EncodeViewDirection(const Eigen::Vector3f& n);
// Its inverse: (u, v) in [-1, 1]^2 -> unit vector with z <= 0.
Eigen::Vector3f DecodeViewDirection(const Eigen::Vector2f& uv);

struct ReflectanceMaps {
  int directions = 0;           // N: each map is N x N
  std::vector<cv::Mat> maps;    // per material id: CV_32FC3 linear RGB, N x N (row j = v)
  std::vector<int> pixels;      // per material id: photo pixels of the material (0 = unobserved)
  // Bilinear lookup of material `material`'s map at a view-space unit normal.
  cv::Vec3f Lookup(int material, const Eigen::Vector3f& n_view) const;
};

// Builds A_i for every material of the scene's mesh from the photo (linear RGB CV_32FC3 of
// the source G-buffer's size) and the source G-buffer (normal_view, material, mask).
// Requires options.Check(); throws InputError when the mask covers no pixel ("the model does
// not cover the photo"). Deterministic (parallel over directions, fixed summation order).
ReflectanceMaps BuildReflectanceMaps(const cv::Mat& photo_linear_rgb, const GBuffer& source,
                                     int num_materials, const ReflectanceMapOptions& options);

// The target planes ShadeWithReflectanceMaps reads (besides the mask), and AmbientOcclusion's:
// what RenderOptions::planes needs for a view (the interactive setting renders no more).
constexpr uint32_t kReflectanceMapPlanes = kPlaneMaterial | kPlaneNormalView;
constexpr uint32_t kAmbientOcclusionPlanes = kPlanePosition | kPlaneNormal;

// f2 = A_i(n_view) per object pixel of `target` (linear RGB; 0 elsewhere), times `ao` when
// not empty (CV_32F of the target's size, in [0, 1]).
cv::Mat ShadeWithReflectanceMaps(const ReflectanceMaps& maps, const GBuffer& target, const cv::Mat& ao);

// Ambient occlusion of the target's object pixels: the fraction of `samples` cosine-weighted
// rays about the shading normal, of length `distance` (object units), that escape; 1 where
// samples == 0 and outside the mask. Per-pixel random numbers from Rng(Mix64(seed ^ index)),
// so the result does not depend on threads. Same model as the renderer's AO (gbuffer.h), but
// without shading, so it is cheap enough for interactive views.
cv::Mat AmbientOcclusion(const RenderScene& scene, const GBuffer& target, int samples, double distance,
                         uint64_t seed);

// The whole method: source render, maps, target render, AO (input.render.ao_samples,
// ao_distance), histogram matching when options.histogram_matching. Object pixels only
// (background black).
SynthesisResult ReflectanceMapSynthesis(const SynthesisInput& input, const ReflectanceMapOptions& options);

}  // namespace viewaug
