// Guided appearance reconstruction (Rematas et al. 2016, Sec. 3.1-3.2, Eq. 1):
//
//   f2(x2) = sum_x1 c(x1, x2)^s f1(x1) / sum_x1 c(x1, x2)^s,
//   c(x1, x2) = q(x1) / max(eps, w_p Dp + w_n Dn + w_r Dr + w_L DL + w_l Dl),
//
// with the model rendered (augment/render) from the photo's view V (x1) and the novel view V'
// (x2), both with the paper's white background sphere so that the surroundings are
// reconstructed too. Our definitions of the distances (the paper names them only):
//  - Dp: Euclidean distance of world positions, the model's world bounding box scaled so its
//        longest side is 1 (the "unit cube"; background-sphere points lie far outside it).
//  - Dn: 1 - <n1, n2> of the world-space unit shading normals, in [0, 2] (the paper's "dot
//        product as the distance": 0 for equal normals, 1 at 90 degrees, 2 for opposite).
//  - Dr: Euclidean distance of 5-D perceptual reflectance features, after Pellacini et al.
//        2000 ("Toward a psychophysically-based light reflection model for image synthesis"):
//        the diffuse colour Kd as CIE L*a*b* / 100 (D65, of the linear RGB Kd), plus
//        Pellacini's gloss contrast c = cbrt(rho_s + rho_d / 2) - cbrt(rho_d / 2) and
//        distinctness d = 1 - a, where rho_d, rho_s are the luminances of Kd and Ks and the
//        Ward roughness a = sqrt(2 / (Ns + 2)) is the usual Phong-exponent equivalent
//        (Walter et al. 2007); both lie in [0, 1], like Pellacini's axes.
//  - DL: Euclidean distance of the rendered linear radiances L1, L2.
//  - Dl: image locality |x1 - rho(V p2)| / max(W1, H1): the distance between the photo pixel
//        and where the target's surface point projects into the photo (ignoring occlusion;
//        equal to x2 + w(x2) where the flow is defined). For a disoccluded point this is the
//        occluder in front of it, which favours the same image region (for cars, the other
//        side). Where p2 is behind V we use the target pixel's own position x2.
//  - q: the renderer's sampling quality (flow.h SamplingQuality), 0 where nothing is seen.
//        Our addition: q is also 0 for photo pixels of the other class (object vs background
//        sphere) than the target pixel, i.e. object pixels are reconstructed from object pixels
//        and the surroundings from the surroundings. Without it the paper's weights let the
//        far more numerous background pixels (q = 1, Dp ~ 0.5, Dn up to 2) wash out the unseen
//        side of the object, whose best candidates have c <= 1/2.
//  - eps = 1e-4 keeps c finite when x1 is the exact correspondence of x2.
// Sum domain: for x2 with a flow (seen in the photo, object or background sphere): the 3x3
// photo pixels around x2 + w(x2) densely, plus a window of side `window` (GuidedOptions, at a
// 512 px image; scaled with the photo's longest side) around x2 + w(x2), sampled on a fixed
// grid of every `window_stride`-th pixel (rows and columns; pixels at stride*i + stride/2).
// Where the flow is undefined (disoccluded) or the windowed sum is zero: every photo pixel of
// the target pixel's class (object or background sphere, q > 0), on the regular grid of the
// smallest stride that leaves at most global_samples^2 of them. The subsampling is what makes
// the O(window^2) sum affordable on a CPU (benchmarks/synth_bench.cc: synth_guided_512_s); the
// weights vary smoothly, so the effect is a slightly smoother reconstruction.
// SynthesisInput::disocclude_object >= 0 (the pilot study of Table 1): object pixels skip the
// window and sum over the object's class samples without those near their own surface point.
// Colour: f1 is summed as the photo's sRGB-encoded values (Eq. 1 on the image itself), not as
// linear radiance: a linear mean of many candidates is too bright (washed out).
// Range: c <= 1 / eps, so c^s is summed directly for s <= 8 and, above that (where it would
// overflow or underflow a float), as (c / max c)^s per target pixel (same result, Eq. 1 is
// invariant to the scale of c).
#pragma once

#include <string>

#include <opencv2/core.hpp>

#include "augment/synth/synth.h"
#include "augment/synth/synth_options.h"

namespace viewaug {

// Sampling of the sum domain (ours, not in the paper; see above).
struct GuidedSampling {
  // Stride of the window grid at a 512 px photo (scaled like the window, at least 1).
  // 4 at 512 = 32 x 32 samples of the 128 x 128 window.
  int window_stride = 4;
  // Disoccluded pixels sum over at most global_samples^2 photo pixels of their class.
  int global_samples = 64;
  bool Check(std::string* why) const;
};

// Eq. 1 for every target pixel. Requires input.Check(), options.Check(), sampling.Check().
// Ensures: deterministic (independent of the thread count: parallel over output rows, each
// pixel's sum in a fixed order). Output: the reconstruction of object and background sphere,
// mask = target model coverage, visible = object pixels seen in the photo.
SynthesisResult GuidedReconstruction(const SynthesisInput& input, const GuidedOptions& options,
                                     const GuidedSampling& sampling = {});

// The 5-D perceptual reflectance feature of a Phong material (Kd, Ks linear RGB; Ns >= 0), as
// described above: (L*/100, a*/100, b*/100, c, d).
void PerceptualReflectance(const float kd[3], const float ks[3], float ns, float out[5]);

}  // namespace viewaug
