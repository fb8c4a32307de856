#include "augment/render/gbuffer.h"

#include <algorithm>
#include <cmath>
#include <limits>
#include <vector>

#include "core/error.h"
#include "core/parallel.h"
#include "core/rng.h"

namespace viewaug {
namespace {

constexpr float kPiF = 3.14159265358979323846f;
constexpr float kInf = std::numeric_limits<float>::infinity();
constexpr int kTile = 16;
constexpr int kMaxLayers = 8;

using V3 = Eigen::Vector3f;

// Orthonormal basis around unit n (Duff et al. 2017).
void Basis(const V3& n, V3* t, V3* b) {
  const float s = std::copysign(1.0f, n.z());
  const float a = -1.0f / (s + n.z());
  const float c = n.x() * n.y() * a;
  *t = V3(1.0f + s * n.x() * n.x() * a, s * c, -s * n.x());
  *b = V3(c, s + n.y() * n.y() * a, -n.y());
}

// Bilinear lookup with wrap-around; v = 1 is row 0 (Texture contract).
V3 SampleTexture(const cv::Mat& img, const Eigen::Vector2f& uv) {
  const int w = img.cols, h = img.rows;
  const float fx = uv.x() * w - 0.5f, fy = (1.0f - uv.y()) * h - 0.5f;
  const float flx = std::floor(fx), fly = std::floor(fy);
  const float ax = fx - flx, ay = fy - fly;
  auto wrap = [](long long i, int n) { return static_cast<int>(((i % n) + n) % n); };
  const int x0 = wrap(static_cast<long long>(flx), w), x1 = (x0 + 1) % w;
  const int y0 = wrap(static_cast<long long>(fly), h), y1 = (y0 + 1) % h;
  const cv::Vec3f* r0 = img.ptr<cv::Vec3f>(y0);
  const cv::Vec3f* r1 = img.ptr<cv::Vec3f>(y1);
  const cv::Vec3f c = (1 - ay) * ((1 - ax) * r0[x0] + ax * r0[x1]) + ay * ((1 - ax) * r1[x0] + ax * r1[x1]);
  return {c[0], c[1], c[2]};
}

struct Context {
  const RenderScene* scene;
  const Mesh* mesh;
  const EnvironmentLight* env;
  const RenderOptions* opt;
  Material default_material;
  // Per material (then the default's, last): cosines below which max(0, R.l)^Ns is exactly 0
  // in float (below 2^-170, far under half the least subnormal whatever powf's last-ulp error),
  // so the specular loop skips those powf calls (their underflow path is the slow one).
  std::vector<float> min_cos;
  V3 eye;
  V3 bg_center;
  float bg_radius;
  float eps;  // ray offset, relative to the scene size
};

// Reflectance of a hit.
struct Surface {
  V3 kd, ks;
  float ns = 1, opacity = 1;
  float min_cos = 0;  // Context::min_cos of its material
  int material = -1;
};

float MinSpecularCos(float ns) {
  if (!(ns > 0)) return 0.0f;
  return static_cast<float>(std::exp2(-170.0 / ns));
}

// texture = false leaves a textured material's kd at its Kd (for callers that do not read kd).
Surface SurfaceOf(const Context& c, const SurfaceHit& h, bool texture = true) {
  Surface s;
  const int mid = c.mesh->material_ids.empty() ? -1 : c.mesh->material_ids[h.triangle];
  const bool known = mid >= 0 && mid < static_cast<int>(c.mesh->materials.size());
  const Material& m = known ? c.mesh->materials[mid] : c.default_material;
  s.min_cos = c.min_cos[known ? mid : c.mesh->materials.size()];
  s.material = mid;
  s.kd = m.kd;
  if (texture && m.texture >= 0 && m.texture < static_cast<int>(c.mesh->textures.size()) &&
      !c.mesh->textures[m.texture].image.empty())
    s.kd = SampleTexture(c.mesh->textures[m.texture].image, h.uv);  // replaces Kd (see header)
  s.ks = m.ks;
  s.ns = m.ns;
  s.opacity = std::clamp(m.opacity, 0.0f, 1.0f);
  return s;
}

// Fraction of `n` cosine-weighted hemisphere rays about ns that escape within ao_distance.
float AmbientOcclusion(const Context& c, const V3& p, const V3& ng, const V3& ns, int n, Rng* rng) {
  if (n <= 0) return 1.0f;
  V3 t, b;
  Basis(ns, &t, &b);
  const V3 org = p + c.eps * ng;
  const float dist = static_cast<float>(c.opt->ao_distance);
  int open = 0;
  constexpr int kP = RenderScene::kPacket;
  V3 orgs[kP], dirs[kP];
  bool active[kP], occluded[kP];
  for (int i = 0; i < kP; ++i) orgs[i] = org;
  for (int start = 0; start < n; start += kP) {
    const int m = std::min(kP, n - start);
    for (int i = 0; i < m; ++i) {
      const float u1 = static_cast<float>(rng->Uniform()), u2 = static_cast<float>(rng->Uniform());
      const float r = std::sqrt(u1), phi = 2.0f * kPiF * u2;
      V3 d = r * std::cos(phi) * t + r * std::sin(phi) * b + std::sqrt(std::max(0.0f, 1.0f - u1)) * ns;
      const float dn = d.dot(ng);
      if (dn < 0) d -= 2.0f * dn * ng;  // mirror above the geometric tangent plane
      dirs[i] = d;
      // Photo mode: the ground plane z = 0 blocks rays that reach it within dist.
      const bool ground = c.opt->photo && d.z() < 0 && org.z() > 0 && -org.z() / d.z() < dist;
      active[i] = !ground;
      occluded[i] = ground;
    }
    c.scene->OccludedPacket(m, active, orgs, dirs, 0.0f, dist, occluded);
    for (int i = 0; i < m; ++i) open += !occluded[i];
  }
  return static_cast<float>(open) / static_cast<float>(n);
}

V3 Shade(const Context& c, const V3& p, const V3& ng, const V3& ns, const V3& view, const Surface& s,
         int ao_n, Rng* rng) {
  const float ao = AmbientOcclusion(c, p, ng, ns, ao_n, rng);
  V3 l = s.kd.cwiseProduct(c.env->Irradiance(ns)) * (1.0f / kPiF);
  if (s.ks.maxCoeff() > 0) {
    const V3 refl = 2.0f * ns.dot(view) * ns - view;
    if (c.opt->photo) {
      l += s.ks.cwiseProduct(c.env->BlurredRadiance(refl));
    } else {
      const float norm = (s.ns + 2.0f) / (2.0f * kPiF);
      V3 spec = V3::Zero();
      for (const DirectionalLight& li : c.env->lights()) {
        const float cr = refl.dot(li.direction), cn = ns.dot(li.direction);
        if (cr > 0 && cn > 0 && cr >= s.min_cos) spec += (norm * std::pow(cr, s.ns) * cn) * li.power;
      }
      l += s.ks.cwiseProduct(spec);
    }
  }
  return ao * l;
}

// Far (camera inside) or near intersection of the ray with the background sphere.
bool HitBackground(const Context& c, const V3& o, const V3& d, float* t) {
  const V3 oc = o - c.bg_center;
  const float b = oc.dot(d), cc = oc.squaredNorm() - c.bg_radius * c.bg_radius;
  const float disc = b * b - cc;
  if (disc < 0) return false;
  const float sq = std::sqrt(disc);
  const float t0 = -b - sq, t1 = -b + sq;
  *t = t0 > 0 ? t0 : t1;
  return *t > 0;
}

struct SampleResult {
  V3 radiance = V3::Zero();  // premultiplied
  float alpha = 0;
  float shadow = 0;
  bool ground = false;  // photo mode: the ray reached the ground plane without hitting the model
};

// Ground shadow at world point g on z = 0: blocked fraction of the cosine-weighted light power.
float GroundShadow(const Context& c, const V3& g) {
  float total = 0, blocked = 0;
  const V3 org = g + V3(0, 0, c.eps);
  for (const DirectionalLight& li : c.env->lights()) {
    const float w = std::max(0.0f, li.direction.z()) * (li.power.x() + li.power.y() + li.power.z());
    if (w <= 0) continue;
    total += w;
    if (c.scene->Occluded(org, li.direction, 0.0f, kInf)) blocked += w;
  }
  return total > 0 ? blocked / total : 0.0f;
}

// Traces one camera ray through all transparent layers, shading each.
// `first` (may be null) is the already traced first layer: found = *first_found.
SampleResult TraceRadiance(const Context& c, const V3& o, const V3& d, int ao_n, Rng* rng,
                           const SurfaceHit* first = nullptr, bool first_found = false) {
  SampleResult r;
  float transmit = 1.0f, tnear = 0.0f;
  for (int layer = 0; layer < kMaxLayers && transmit > 1e-4f; ++layer) {
    SurfaceHit h;
    const bool found = (layer == 0 && first) ? first_found : c.scene->Intersect(o, d, tnear, kInf, &h);
    if (layer == 0 && first && first_found) h = *first;
    if (!found) {
      float tb;
      if (c.opt->background_sphere && HitBackground(c, o, d, &tb)) {
        const V3 p = o + tb * d;
        const V3 n = (c.bg_center - p).normalized();
        r.radiance += transmit * c.env->Irradiance(n) * (1.0f / kPiF);
        transmit = 0;
      } else if (c.opt->photo && layer == 0 && d.z() < 0 && o.z() > 0) {
        r.ground = true;
        r.shadow = GroundShadow(c, o + (-o.z() / d.z()) * d);
      }
      break;
    }
    const Surface s = SurfaceOf(c, h);
    V3 ng = h.geometric_normal, ns = h.shading_normal;
    if (ng.dot(d) > 0) ng = -ng;
    if (ns.dot(d) > 0) ns = -ns;
    const V3 l = Shade(c, h.position, ng, ns, -d, s, ao_n, rng);
    r.radiance += (transmit * s.opacity) * l;
    transmit *= 1.0f - s.opacity;
    tnear = h.t + c.eps;
  }
  r.alpha = 1.0f - transmit;
  return r;
}

}  // namespace

bool RenderOptions::Check(std::string* why) const {
  auto fail = [&](const std::string& m) {
    if (why) *why = "RenderOptions." + m;
    return false;
  };
  if (supersample != 1 && supersample != 2) return fail(Str("supersample: ", supersample, " is not 1 or 2"));
  if (ao_samples < 0 || ao_samples > 4096) return fail(Str("ao_samples: ", ao_samples, " is not in [0, 4096]"));
  if (!(ao_distance > 0) || !std::isfinite(ao_distance)) return fail(Str("ao_distance: ", ao_distance, " must be > 0"));
  if (!std::isfinite(envmap_rotation_deg)) return fail("envmap_rotation_deg: not finite");
  if (!(background_radius > 0) || !std::isfinite(background_radius))
    return fail(Str("background_radius: ", background_radius, " must be > 0"));
  if (planes & ~static_cast<uint32_t>(kAllPlanes)) return fail(Str("planes: ", planes, " has bits that are no RenderPlane"));
  if (photo && background_sphere) return fail("photo: photo mode renders no background sphere (set background_sphere = false)");
  return true;
}

void GBuffer::Allocate(const Camera& cam, bool geometry, bool fill) {
  AllocatePlanes(cam, geometry ? kAllPlanes : kAllPlanes & ~static_cast<uint32_t>(kGeometryPlanes), fill);
}

void GBuffer::AllocatePlanes(const Camera& cam, uint32_t planes, bool fill) {
  camera = cam;
  const int h = cam.height, w = cam.width;
  const float nan = std::numeric_limits<float>::quiet_NaN();
  // (plane, bit, type, "nothing hit" value)
  const auto make = [&](cv::Mat* m, uint32_t bit, int type, const cv::Scalar& empty) {
    if (bit != 0 && !(planes & bit)) {  // bit 0: the mask, always there
      m->release();
      return;
    }
    m->create(h, w, type);
    if (fill) m->setTo(empty);
  };
  make(&mask, 0, CV_8U, cv::Scalar(0));
  make(&radiance, kPlaneRadiance, CV_32FC3, cv::Scalar(0));
  make(&alpha, kPlaneAlpha, CV_32F, cv::Scalar(0));
  make(&shadow, kPlaneShadow, CV_32F, cv::Scalar(0));
  make(&position, kPlanePosition, CV_32FC3, cv::Scalar(nan, nan, nan));
  make(&normal, kPlaneNormal, CV_32FC3, cv::Scalar(0));
  make(&normal_view, kPlaneNormalView, CV_32FC3, cv::Scalar(0));
  make(&kd, kPlaneKd, CV_32FC3, cv::Scalar(0));
  make(&ks, kPlaneKs, CV_32FC3, cv::Scalar(0));
  make(&ns, kPlaneNs, CV_32F, cv::Scalar(0));
  make(&material, kPlaneMaterial, CV_32S, cv::Scalar(-1));
  make(&part, kPlanePart, CV_32S, cv::Scalar(-1));
  make(&triangle, kPlaneTriangle, CV_32S, cv::Scalar(-1));
  make(&depth, kPlaneDepth, CV_32F, cv::Scalar(kInf));
}

cv::Rect RenderRegion(const RenderScene& scene, const Camera& camera, const RenderOptions& options,
                      const EnvironmentLight& env, const cv::Rect& region, GBuffer* out) {
  std::string why;
  VA_CHECK(options.Check(&why), why);
  VA_CHECK(camera.width > 0 && camera.height > 0, "empty camera");
  VA_CHECK(out != nullptr);
  GBuffer& g = *out;
  const uint32_t planes = options.Planes();
  const bool geometry = (planes & kGeometryPlanes) != 0;
  {
    const cv::Size size(camera.width, camera.height);
    bool ok = g.mask.size() == size;
    for (const auto& [m, bit] : {std::pair{&g.radiance, kPlaneRadiance}, {&g.alpha, kPlaneAlpha},
                                 {&g.shadow, kPlaneShadow}, {&g.position, kPlanePosition}, {&g.normal, kPlaneNormal},
                                 {&g.normal_view, kPlaneNormalView}, {&g.kd, kPlaneKd}, {&g.ks, kPlaneKs},
                                 {&g.ns, kPlaneNs}, {&g.material, kPlaneMaterial}, {&g.part, kPlanePart},
                                 {&g.triangle, kPlaneTriangle}, {&g.depth, kPlaneDepth}})
      ok = ok && (!(planes & bit) || m->size() == size);
    VA_CHECK(ok, "RenderRegion: the G-buffer's planes are not allocated for this camera and options");
  }
  const cv::Rect clipped = region & cv::Rect(0, 0, camera.width, camera.height);
  if (clipped.empty()) return cv::Rect();
  g.camera = camera;

  Context c;
  c.scene = &scene;
  c.mesh = &scene.mesh();
  c.env = &env;
  c.opt = &options;
  for (const Material& m : c.mesh->materials) c.min_cos.push_back(MinSpecularCos(m.ns));
  c.min_cos.push_back(MinSpecularCos(c.default_material.ns));
  const BoundingBox wb = scene.WorldBounds();
  c.bg_center = wb.Center();
  c.bg_radius = static_cast<float>(options.background_radius);
  c.eye = camera.Center().cast<float>();
  const float extent = std::max({wb.Size().maxCoeff(), (c.eye - c.bg_center).norm(), 1e-3f});
  c.eps = 1e-5f * extent;
  if (options.background_sphere)
    VA_CHECK((c.eye - c.bg_center).norm() < c.bg_radius,
             "the camera is outside the background sphere; raise background_radius");

  const Eigen::Matrix3f rt = camera.R.transpose().cast<float>();
  const Eigen::Matrix3f rot = camera.R.cast<float>();
  const Eigen::Vector3f tr = camera.t.cast<float>();
  const float fx = static_cast<float>(camera.fx), fy = static_cast<float>(camera.fy);
  const float cx = static_cast<float>(camera.cx), cy = static_cast<float>(camera.cy);
  auto ray_dir = [&](float u, float v) { return (rt * V3((u - cx) / fx, (v - cy) / fy, 1.0f)).normalized(); };

  const int w = camera.width, h = camera.height;
  // The 16 x 16 tiles that overlap the region (all of them for Render), each traced as in a
  // full render: the same 4 x 4 packets, so the same rays in the same order.
  const int tx0 = clipped.x / kTile, ty0 = clipped.y / kTile;
  const int tiles_x = (clipped.x + clipped.width + kTile - 1) / kTile - tx0;
  const int tiles_y = (clipped.y + clipped.height + kTile - 1) / kTile - ty0;
  const cv::Rect written = cv::Rect(tx0 * kTile, ty0 * kTile, tiles_x * kTile, tiles_y * kTile) &
                           cv::Rect(0, 0, camera.width, camera.height);
  const int ss = options.supersample;
  const int ao_per_sample = options.ao_samples == 0 ? 0 : std::max(1, (options.ao_samples + ss * ss - 1) / (ss * ss));

  // Screen bounds of the scene's world box (enlarged by 0.1% of its size and a pixel): pixel
  // centre rays outside them cannot hit (nor a supersampled pixel's rays, which stay inside
  // their pixel). Used when a miss is all black and nothing else is traced for it (no background
  // sphere, no photo-mode ground) and the whole box is in front of the camera.
  bool cull = !options.background_sphere && !options.photo;
  int cull_x0 = 0, cull_x1 = w, cull_y0 = 0, cull_y1 = h;
  if (cull) {
    const Eigen::Vector3d lo3 = wb.min.cast<double>(), hi3 = wb.max.cast<double>();
    const double margin = 1e-3 * std::max((hi3 - lo3).norm(), 1e-6);
    double u0 = kInf, u1 = -kInf, v0 = kInf, v1 = -kInf;
    for (int corner = 0; corner < 8 && cull; ++corner) {
      const Eigen::Vector3d pw((corner & 1) ? hi3.x() + margin : lo3.x() - margin,
                               (corner & 2) ? hi3.y() + margin : lo3.y() - margin,
                               (corner & 4) ? hi3.z() + margin : lo3.z() - margin);
      const Eigen::Vector3d pc = camera.R * pw + camera.t;
      if (!(pc.z() > margin)) {
        cull = false;  // a corner behind (or at) the camera: the box's projection is unbounded
        break;
      }
      const double u = camera.fx * pc.x() / pc.z() + camera.cx, v = camera.fy * pc.y() / pc.z() + camera.cy;
      u0 = std::min(u0, u), u1 = std::max(u1, u), v0 = std::min(v0, v), v1 = std::max(v1, v);
    }
    if (cull && std::isfinite(u0) && std::isfinite(u1) && std::isfinite(v0) && std::isfinite(v1)) {
      auto clampi = [](double v) { return static_cast<int>(std::clamp(v, -1e9, 1e9)); };
      cull_x0 = clampi(std::floor(u0) - 1), cull_x1 = clampi(std::ceil(u1) + 1);
      cull_y0 = clampi(std::floor(v0) - 1), cull_y1 = clampi(std::ceil(v1) + 1);
    } else {
      cull = false;
    }
  }

  // Finer, where a pass over the triangles is cheap next to the region's rays: the 4 x 4 packets
  // that some triangle's screen box (grown by a pixel) touches. A ray that hits a triangle passes
  // through its projection, so the packets outside every box hit nothing: the same bytes, and a
  // car in a 512 x 512 view covers a tenth of it. Empty: the box test alone (a vertex behind the
  // camera, or too few pixels per triangle).
  std::vector<uint8_t> reach;
  const int gx0 = written.x / 4, gy0 = written.y / 4;
  const int gw = (written.x + written.width + 3) / 4 - gx0, gh = (written.y + written.height + 3) / 4 - gy0;
  if (cull && static_cast<int64_t>(written.area()) >= scene.num_triangles()) {
    const Eigen::Matrix3d R = camera.R;
    const Eigen::Vector3d t = camera.t;
    const double zmin = 1e-3 * std::max(static_cast<double>(wb.Size().norm()), 1e-6);
    // Box corners of each triangle over the packet grid, as a 2-D difference array.
    std::vector<int> diff(static_cast<size_t>(gw + 1) * (gh + 1), 0);
    bool bounded = true;
    scene.ForEachWorldTriangle([&](const Eigen::Vector3f& a, const Eigen::Vector3f& b, const Eigen::Vector3f& cc) {
      if (!bounded) return;
      double u0 = kInf, u1 = -kInf, v0 = kInf, v1 = -kInf;
      for (const Eigen::Vector3f* pv : {&a, &b, &cc}) {
        const Eigen::Vector3d pc = R * pv->cast<double>() + t;
        if (!(pc.z() > zmin)) {
          bounded = false;  // its projection is unbounded
          return;
        }
        const double u = camera.fx * pc.x() / pc.z() + camera.cx, v = camera.fy * pc.y() / pc.z() + camera.cy;
        u0 = std::min(u0, u), u1 = std::max(u1, u), v0 = std::min(v0, v), v1 = std::max(v1, v);
      }
      // Packet (bx, by) holds the rays of pixels [4 bx, 4 bx + 4): it meets [u0 - 1, u1 + 1]
      // when 4 bx + 4 > u0 - 1 and 4 bx <= u1 + 1.
      const double lim = 1e8;
      const int bx0 = std::max(0, static_cast<int>(std::floor(std::clamp((u0 - 1) / 4, -lim, lim))) - gx0);
      const int bx1 = std::min(gw - 1, static_cast<int>(std::floor(std::clamp((u1 + 1) / 4, -lim, lim))) - gx0);
      const int by0 = std::max(0, static_cast<int>(std::floor(std::clamp((v0 - 1) / 4, -lim, lim))) - gy0);
      const int by1 = std::min(gh - 1, static_cast<int>(std::floor(std::clamp((v1 + 1) / 4, -lim, lim))) - gy0);
      if (bx0 > bx1 || by0 > by1) return;  // not over the region
      const size_t s = static_cast<size_t>(gw) + 1;
      ++diff[by0 * s + bx0];
      --diff[by0 * s + bx1 + 1];
      --diff[(by1 + 1) * s + bx0];
      ++diff[(by1 + 1) * s + bx1 + 1];
    });
    if (bounded) {
      reach.assign(static_cast<size_t>(gw) * gh, 0);
      const size_t s = static_cast<size_t>(gw) + 1;
      for (int y = 0; y < gh; ++y)
        for (int x = 0; x < gw; ++x) {
          int& d = diff[y * s + x];
          if (x > 0) d += diff[y * s + x - 1];
          if (y > 0) d += diff[(y - 1) * s + x];
          if (x > 0 && y > 0) d -= diff[(y - 1) * s + x - 1];
          reach[static_cast<size_t>(y) * gw + x] = d > 0;
        }
    }
  }

  // The planes' pixels by index y * w + x (continuous: checked below): Mat::at reloads
  // each plane's data and step for every write (its stores may alias them), which with the
  // per-pixel seeding of an unused Rng was a third of a 512 x 512 G-buffer's time.
  struct Planes {
    uint8_t* mask = nullptr;
    cv::Vec3f *radiance = nullptr, *position = nullptr, *normal = nullptr, *normal_view = nullptr, *kd = nullptr,
              *ks = nullptr;
    float *alpha = nullptr, *shadow = nullptr, *ns = nullptr, *depth = nullptr;
    int *material = nullptr, *part = nullptr, *triangle = nullptr;
  } pl;
  for (const cv::Mat* m : {&g.radiance, &g.alpha, &g.shadow, &g.mask, &g.position, &g.normal, &g.normal_view, &g.kd,
                           &g.ks, &g.ns, &g.material, &g.part, &g.triangle, &g.depth})
    VA_CHECK(m->empty() || m->isContinuous());
  // A plane not asked for keeps a null pointer: nothing is written to it.
  const auto ptr = [&](cv::Mat& m, uint32_t bit) { return (planes & bit) ? m.data : nullptr; };
  pl.mask = g.mask.ptr<uint8_t>();
  pl.radiance = reinterpret_cast<cv::Vec3f*>(ptr(g.radiance, kPlaneRadiance));
  pl.alpha = reinterpret_cast<float*>(ptr(g.alpha, kPlaneAlpha));
  pl.shadow = reinterpret_cast<float*>(ptr(g.shadow, kPlaneShadow));
  pl.position = reinterpret_cast<cv::Vec3f*>(ptr(g.position, kPlanePosition));
  pl.normal = reinterpret_cast<cv::Vec3f*>(ptr(g.normal, kPlaneNormal));
  pl.normal_view = reinterpret_cast<cv::Vec3f*>(ptr(g.normal_view, kPlaneNormalView));
  pl.kd = reinterpret_cast<cv::Vec3f*>(ptr(g.kd, kPlaneKd));
  pl.ks = reinterpret_cast<cv::Vec3f*>(ptr(g.ks, kPlaneKs));
  pl.ns = reinterpret_cast<float*>(ptr(g.ns, kPlaneNs));
  pl.depth = reinterpret_cast<float*>(ptr(g.depth, kPlaneDepth));
  pl.material = reinterpret_cast<int*>(ptr(g.material, kPlaneMaterial));
  pl.part = reinterpret_cast<int*>(ptr(g.part, kPlanePart));
  pl.triangle = reinterpret_cast<int*>(ptr(g.triangle, kPlaneTriangle));
  const bool surface = (planes & (kPlaneKd | kPlaneKs | kPlaneNs | kPlaneMaterial)) != 0;  // reads the material
  const bool point = (planes & (kPlanePosition | kPlaneNormal | kPlaneNormalView | kPlaneDepth)) != 0;

  ParallelForRange(0, static_cast<int64_t>(tiles_x) * tiles_y, [&](int64_t lo, int64_t hi) {
    // Local copies of the pointers and switches read per pixel: the mask's byte stores may alias
    // anything reached through a reference, which the compiler then reloads after each of them.
    const Planes q = pl;
    const bool shade = options.shade, bg_sphere = options.background_sphere, with_geometry = geometry;
    const bool with_surface = surface, with_point = point, seeded = options.shade && ao_per_sample > 0;
    const uint64_t seed = options.seed;
    Rng rng;
    for (int64_t tile = lo; tile < hi; ++tile) {
      const int x0 = (tx0 + static_cast<int>(tile % tiles_x)) * kTile;
      const int y0 = (ty0 + static_cast<int>(tile / tiles_x)) * kTile;
      const int x1 = std::min(w, x0 + kTile), y1 = std::min(h, y0 + kTile);
      // A packet whose rays all pass outside the scene's screen bounds hits nothing; without a
      // background sphere or ground, nothing else is traced for it, nor reads its directions
      // (a supersampled pixel's shading traces its own sub-pixel rays, which miss too).
      auto skipped = [&](int bx, int by) {
        return cull && (bx + 4 <= cull_x0 || bx >= cull_x1 || by + 4 <= cull_y0 || by >= cull_y1 ||
                        (!reach.empty() && !reach[static_cast<size_t>(by / 4 - gy0) * gw + bx / 4 - gx0]));
      };
      for (int by = y0; by < y1; by += 4) {
        int filled_to = x0;  // this packet row's skipped pixels below filled_to are written
        for (int bx = x0; bx < x1; bx += 4) {
          if (skipped(bx, by)) {
            if (bx < filled_to) continue;
            // What the loop below writes for a miss that traces nothing further: each plane's
            // "nothing hit" value (radiance, alpha and shadow 0, shaded or not), for the run of
            // skipped packets from here (a fill per plane and row, not per packet).
            int xe = bx + 4;
            while (xe < x1 && skipped(xe, by)) xe += 4;
            xe = std::min(x1, xe);
            filled_to = xe;
            const float nan = std::numeric_limits<float>::quiet_NaN();
            for (int y = by; y < std::min(y1, by + 4); ++y) {
              const uint64_t a = static_cast<uint64_t>(y) * w + bx, b = static_cast<uint64_t>(y) * w + xe;
              std::fill(q.mask + a, q.mask + b, uint8_t{0});
              if (with_geometry) {
                if (q.kd) std::fill(q.kd + a, q.kd + b, cv::Vec3f(0, 0, 0));
                if (q.ks) std::fill(q.ks + a, q.ks + b, cv::Vec3f(0, 0, 0));
                if (q.ns) std::fill(q.ns + a, q.ns + b, 0.0f);
                if (q.material) std::fill(q.material + a, q.material + b, -1);
                if (q.part) std::fill(q.part + a, q.part + b, -1);
                if (q.triangle) std::fill(q.triangle + a, q.triangle + b, -1);
                if (q.position) std::fill(q.position + a, q.position + b, cv::Vec3f(nan, nan, nan));
                if (q.normal) std::fill(q.normal + a, q.normal + b, cv::Vec3f(0, 0, 0));
                if (q.normal_view) std::fill(q.normal_view + a, q.normal_view + b, cv::Vec3f(0, 0, 0));
                if (q.depth) std::fill(q.depth + a, q.depth + b, kInf);
              }
              if (q.radiance) std::fill(q.radiance + a, q.radiance + b, cv::Vec3f(0, 0, 0));
              if (q.alpha) std::fill(q.alpha + a, q.alpha + b, 0.0f);
              if (q.shadow) std::fill(q.shadow + a, q.shadow + b, 0.0f);
            }
            continue;
          }
          // Pixel centre rays of a 4 x 4 block as one coherent packet.
          constexpr int kP = RenderScene::kPacket;
          V3 orgs[kP], dirs[kP];
          SurfaceHit hits[kP];
          bool found[kP];
          int px[kP], py[kP], np = 0;
          for (int y = by; y < std::min(y1, by + 4); ++y)
            for (int x = bx; x < std::min(x1, bx + 4); ++x) {
              px[np] = x;
              py[np] = y;
              orgs[np] = c.eye;
              dirs[np] = ray_dir(x + 0.5f, y + 0.5f);
              ++np;
            }
          scene.IntersectPacket(np, orgs, dirs, 0.0f, kInf, true, hits, found);
          for (int k = 0; k < np; ++k) {
            const int x = px[k], y = py[k];
            const uint64_t pixel = static_cast<uint64_t>(y) * w + x;
            // Only AO (in shading) draws from it: otherwise it is not seeded at all (same values).
            if (seeded) rng = Rng(Mix64(seed ^ Mix64(pixel + 0x632be59bd9b4e019ull)));
            const V3& d = dirs[k];
            // Geometry of the pixel centre ray. Every plane asked for is written at every pixel here
            // (the planes are allocated unfilled): the "nothing hit" values unless something is.
            const SurfaceHit& hit = hits[k];
            V3 p = V3::Zero(), n = V3::Zero();  // read only where defined (quiets -Wmaybe-uninitialized)
            bool defined = false;
            q.mask[pixel] = found[k] ? 1 : 0;
            if (!with_geometry) {
              defined = found[k] || (bg_sphere && [&] {
                          float tb;
                          return HitBackground(c, c.eye, d, &tb);
                        }());
            } else {
              cv::Vec3f kd(0, 0, 0), ks(0, 0, 0);
              float ns = 0;
              int material = -1, part = -1, triangle = -1;
              if (found[k]) {
                if (with_surface) {
                  // The texture lookup only when Kd is asked for (its cost is the sampling).
                  const Surface s = SurfaceOf(c, hit, q.kd != nullptr);
                  kd = cv::Vec3f(s.kd.x(), s.kd.y(), s.kd.z());
                  ks = cv::Vec3f(s.ks.x(), s.ks.y(), s.ks.z());
                  ns = s.ns;
                  material = s.material;
                }
                p = hit.position;
                n = hit.shading_normal;
                if (n.dot(d) > 0) n = -n;
                part = hit.part;
                triangle = hit.triangle;
                defined = true;
              } else {
                float tb;
                if (bg_sphere && HitBackground(c, c.eye, d, &tb)) {
                  p = c.eye + tb * d;
                  n = (c.bg_center - p).normalized();
                  kd = cv::Vec3f(1, 1, 1);
                  ns = 1.0f;
                  defined = true;
                }
              }
              if (q.kd) q.kd[pixel] = kd;
              if (q.ks) q.ks[pixel] = ks;
              if (q.ns) q.ns[pixel] = ns;
              if (q.material) q.material[pixel] = material;
              if (q.part) q.part[pixel] = part;
              if (q.triangle) q.triangle[pixel] = triangle;
              if (with_point && defined) {
                if (q.position) q.position[pixel] = cv::Vec3f(p.x(), p.y(), p.z());
                if (q.normal) q.normal[pixel] = cv::Vec3f(n.x(), n.y(), n.z());
                if (q.normal_view) {
                  const V3 nv = rot * n;
                  q.normal_view[pixel] = cv::Vec3f(nv.x(), nv.y(), nv.z());
                }
                if (q.depth) q.depth[pixel] = rot.row(2).dot(p) + tr.z();
              } else if (with_point) {
                const float nan = std::numeric_limits<float>::quiet_NaN();
                if (q.position) q.position[pixel] = cv::Vec3f(nan, nan, nan);
                if (q.normal) q.normal[pixel] = cv::Vec3f(0, 0, 0);
                if (q.normal_view) q.normal_view[pixel] = cv::Vec3f(0, 0, 0);
                if (q.depth) q.depth[pixel] = kInf;
              }
            }
            // Radiance, alpha, shadow.
            if (!q.radiance && !q.alpha && !q.shadow) {
              continue;  // none of them asked for: nothing to trace
            }
            if (shade) {
              V3 l = V3::Zero();
              float a = 0, sh = 0;
              int ground = 0;
              for (int sy = 0; sy < ss; ++sy)
                for (int sx = 0; sx < ss; ++sx) {
                  const V3 ds = ss == 1 ? d : ray_dir(x + (sx + 0.5f) / ss, y + (sy + 0.5f) / ss);
                  const SampleResult r = ss == 1 ? TraceRadiance(c, c.eye, ds, ao_per_sample, &rng, &hit, found[k])
                                                 : TraceRadiance(c, c.eye, ds, ao_per_sample, &rng);
                  l += r.radiance;
                  a += r.alpha;
                  if (r.ground) {
                    sh += r.shadow;
                    ++ground;
                  }
                }
              const float inv = 1.0f / (ss * ss);
              l *= inv;
              if (q.radiance) q.radiance[pixel] = cv::Vec3f(l.x(), l.y(), l.z());
              if (q.alpha) q.alpha[pixel] = a * inv;
              if (q.shadow) q.shadow[pixel] = ground > 0 ? sh / ground : 0.0f;
            } else {
              if (q.radiance) q.radiance[pixel] = cv::Vec3f(0, 0, 0);
              if (q.alpha) q.alpha[pixel] = defined ? 1.0f : 0.0f;
              if (q.shadow) q.shadow[pixel] = 0.0f;
            }
          }
        }
      }
    }
  });
  return written;
}

GBuffer Render(const RenderScene& scene, const Camera& camera, const RenderOptions& options,
               const EnvironmentLight& env) {
  std::string why;
  VA_CHECK(options.Check(&why), why);
  VA_CHECK(camera.width > 0 && camera.height > 0, "empty camera");
  GBuffer g;
  g.AllocatePlanes(camera, options.Planes(), /*fill=*/false);  // RenderRegion writes every pixel
  RenderRegion(scene, camera, options, env, cv::Rect(0, 0, camera.width, camera.height), &g);
  return g;
}

GBuffer Render(const RenderScene& scene, const Camera& camera, const RenderOptions& options) {
  const auto env = SharedEnvironment(options.envmap, options.envmap_rotation_deg);
  return Render(scene, camera, options, *env);
}

}  // namespace viewaug
