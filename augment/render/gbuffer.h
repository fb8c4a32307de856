// Deferred shading of a mesh into G-buffers (Rematas et al. 2016, Sec. 3.1): per pixel the
// position p, normal n, 9-D Phong reflectance r = (Kd, Ks, Ns) and radiance L of the first
// visible surface, plus ids, depth and coverage. Ray traced with Embree (scene.h).
//
// Radiance model ("representative lighting", Sec. 3: skylight with ambient occlusion), for a
// surface point with shading normal n, view direction v, reflection R = reflect(-v, n):
//   L = AO(p) * ( Kd * E(n) / pi  +  Ks * S(R, n) )
// where E is the environment's irradiance from 9 spherical-harmonic coefficients (Ramamoorthi
// & Hanrahan 2001) and S is the specular term:
//  - default mode: normalised Phong against the environment's 16 median-cut lights (Debevec
//    2005), S = sum_k Phi_k (Ns + 2) / (2 pi) max(0, R.l_k)^Ns max(0, n.l_k);
//  - photo mode: a glossy environment reflection, S = Eblur(R) (the map blurred by ~6 deg).
// AO(p) is the unoccluded fraction of `ao_samples` cosine-weighted hemisphere rays about n of
// length ao_distance (directions below the geometric tangent plane are mirrored above it, so a
// convex surface has AO = 1 exactly); ao_samples = 0 means AO = 1.
// Transparency (opacity a < 1): the ray continues behind the surface (up to 8 layers, no
// refraction); L = sum_i T_i a_i L_i with T_i = prod_{j<i} (1 - a_j): L is PREMULTIPLIED by
// alpha = 1 - prod (1 - a_i). Geometry planes (p, n, r, ids, depth) describe the first surface.
// The background sphere (paper Sec. 3: white Lambertian, radius `background_radius` about the
// centre of the model's world bounding box, normal facing inward) is analytic, opaque, has
// material/part/triangle id -1, mask 0, Kd = 1, Ks = 0, Ns = 1, L = E(n)/pi (its AO is 1 since
// nothing comes within ao_distance of it).
// Photo mode (for realistic test images): no background sphere; a ground plane z = 0 (world)
// catches shadows only: `shadow` = fraction of the median-cut light power (weighted by the
// plane's cosine) blocked by the model, and it occludes AO rays of the model. Composite over a
// linear photo B as  L + (1 - alpha) * B * (1 - shadow).
#pragma once

#include <cstdint>
#include <memory>
#include <string>

#include <opencv2/core.hpp>

#include "augment/render/envmap.h"
#include "augment/render/scene.h"
#include "core/camera.h"

namespace viewaug {

// The planes of a GBuffer, as bits of RenderOptions::planes (mask is always rendered).
enum RenderPlane : uint32_t {
  kPlanePosition = 1u << 0,
  kPlaneNormal = 1u << 1,
  kPlaneNormalView = 1u << 2,
  kPlaneKd = 1u << 3,
  kPlaneKs = 1u << 4,
  kPlaneNs = 1u << 5,
  kPlaneMaterial = 1u << 6,
  kPlanePart = 1u << 7,
  kPlaneTriangle = 1u << 8,
  kPlaneDepth = 1u << 9,
  kPlaneRadiance = 1u << 10,
  kPlaneAlpha = 1u << 11,
  kPlaneShadow = 1u << 12,
  kGeometryPlanes = (1u << 10) - 1,  // position .. depth
  kAllPlanes = (1u << 13) - 1,
};

struct RenderOptions {
  // 1: one ray through each pixel centre; 2: radiance, alpha and shadow averaged over 2x2
  // stratified sub-pixel rays (geometry planes still come from the pixel centre ray).
  int supersample = 1;
  // Whether to compute radiance (L) at all; false leaves L = 0, alpha = coverage (alignment
  // only needs geometry).
  bool shade = true;
  // Ambient-occlusion rays per pixel (split over the sub-pixel rays when supersampling); 0 = off.
  int ao_samples = 16;
  // Length of AO rays, in object units (the model's longest side is 1).
  double ao_distance = 0.5;
  // Equirectangular HDR environment map (EXR); empty = a constant white sky of radiance 1.
  std::string envmap;
  // Rotation of the environment about world +Z, degrees (counterclockwise seen from above).
  double envmap_rotation_deg = 0.0;
  // The paper's white background sphere, so that p, n, r, L are defined at every pixel.
  bool background_sphere = false;
  double background_radius = 50.0;  // object units; the camera must be inside it
  // Photo mode (see above). Requires background_sphere = false.
  bool photo = false;
  // Seed of the per-pixel random numbers (AO directions); pixel i uses Rng(Mix64(seed, i)).
  uint64_t seed = 0;
  // Whether to fill the geometry planes (position, normal, normal_view, kd, ks, ns, material,
  // part, triangle, depth). false leaves them empty (unallocated cv::Mat) and computes only
  // radiance, alpha, shadow and mask, with the same values as a full render: for callers that
  // read nothing else (alignment's annealing renders, which make thousands per object).
  bool geometry = true;
  // Which planes to allocate and fill (RenderPlane bits; the mask always), for callers that read
  // only some: a reflectance-map view reads mask, material and normal_view, a sixth of the
  // bytes of a full G-buffer. Every plane rendered has the value a full render gives it; the
  // others stay empty. geometry = false removes the kGeometryPlanes bits.
  uint32_t planes = kAllPlanes;

  // The planes a render with these options fills: planes, less kGeometryPlanes when !geometry.
  uint32_t Planes() const { return geometry ? planes : planes & ~static_cast<uint32_t>(kGeometryPlanes); }
  bool Check(std::string* why) const;
};

// One rendered view. Every plane has the camera's size; row-major, (row, col) = pixel (y, x).
// Colour planes are in R, G, B order (not OpenCV's BGR). Pixels where nothing was hit (no
// model and no background sphere) have p = NaN, n = 0, r = 0, depth = +inf, ids = -1.
struct GBuffer {
  Camera camera;
  cv::Mat position;     // CV_32FC3 world-space surface point (x, y, z)
  cv::Mat normal;       // CV_32FC3 world-space unit shading normal, facing the camera
  cv::Mat normal_view;  // CV_32FC3 the same in camera coordinates (x right, y down, z forward)
  cv::Mat kd;           // CV_32FC3 diffuse reflectance: the material's texture (bilinear, wrapped)
                        //          where it has one, else its Kd. The texture REPLACES Kd, as
                        //          Blender's OBJ importer and Sweet Home 3D display it (their MTLs
                        //          often carry a dark placeholder Kd next to map_Kd).
  cv::Mat ks;           // CV_32FC3 specular reflectance
  cv::Mat ns;           // CV_32F   Phong exponent
  cv::Mat radiance;     // CV_32FC3 linear radiance L, premultiplied by alpha
  cv::Mat alpha;        // CV_32F   opacity of the pixel in [0, 1] (coverage x layer opacity)
  cv::Mat shadow;       // CV_32F   photo mode: ground shadow in [0, 1]; else 0
  cv::Mat material;     // CV_32S   material id of the first surface, -1 none / background
  cv::Mat part;         // CV_32S   part id (0 when the mesh has no parts), -1 none
  cv::Mat triangle;     // CV_32S   triangle index in the mesh, -1 none
  cv::Mat mask;         // CV_8U    1 where the pixel centre ray hits the model, else 0
  cv::Mat depth;        // CV_32F   camera z of the first surface (model or background sphere)

  int width() const { return camera.width; }
  int height() const { return camera.height; }
  // Allocates every plane for `cam` (only radiance, alpha, shadow and mask when !geometry),
  // filled with the "nothing hit" values above; with fill = false left unwritten (for a
  // caller that writes every pixel of every plane itself).
  void Allocate(const Camera& cam, bool geometry = true, bool fill = true);
  // As Allocate, for the planes of `planes` (RenderPlane bits) and the mask.
  void AllocatePlanes(const Camera& cam, uint32_t planes, bool fill = true);
};

// Renders `scene` (with its current transforms) seen by `camera`. Camera rays are traced as
// coherent 16-ray packets (4x4 pixel blocks) and each pixel's AO rays as 16-ray packets
// (rtcIntersect16 / rtcOccluded16: 1.5x faster than single rays here, same results).
// Requires options.Check(); camera.width, height > 0. Thread-safe: concurrent calls on the same
// scene are fine; the result does not depend on the number of threads (parallel over 16x16
// tiles with ParallelForRange, per-pixel RNG).
GBuffer Render(const RenderScene& scene, const Camera& camera, const RenderOptions& options,
               const EnvironmentLight& env);
// As above with the environment of options.envmap / envmap_rotation_deg, loaded once per
// (path, rotation) and cached for the process (see SharedEnvironment).
GBuffer Render(const RenderScene& scene, const Camera& camera, const RenderOptions& options);
// Re-renders the pixels of `region` into `g`, exactly as Render would render them: the 16 x 16
// tiles that overlap the region (clipped to the camera) are traced with the same 4 x 4 packets
// and the same per-pixel seeds, so every pixel of them equals Render's for this scene state, bit
// for bit; every other pixel of `g` is left as it is. Requires options.Check(); g's planes
// allocated (continuous) for `camera` and options.Planes(), as GBuffer::AllocatePlanes does them.
// For a caller that knows which pixels a change of the scene can reach: a moved part changes
// only pixels whose rays meet its bounds before or after the move (the part stage, align.cc).
// Returns the rectangle of the pixels written (the tiles' union, clipped; empty for none).
cv::Rect RenderRegion(const RenderScene& scene, const Camera& camera, const RenderOptions& options,
                      const EnvironmentLight& env, const cv::Rect& region, GBuffer* g);

}  // namespace viewaug
