// Analytic tests of the renderer: sphere, box, flow/occlusion, AO, lighting, EXR, determinism.
#include <cmath>
#include <cstring>
#include <filesystem>
#include <fstream>
#include <limits>
#include <map>
#include <thread>
#include <tuple>
#include <vector>

#include <gtest/gtest.h>
#include <opencv2/imgproc.hpp>

#include "augment/render/exr.h"
#include "augment/render/flow.h"
#include "augment/render/gbuffer.h"
#include "core/camera.h"
#include "core/error.h"
#include "core/parallel.h"
#include "core/rng.h"
#include "tests/render/test_meshes.h"

namespace viewaug {
namespace {

using testing::AddBox;
using testing::AddQuad;
using testing::MakeBox;
using testing::MakeSphere;
using V3 = Eigen::Vector3f;

RenderOptions GeometryOnly() {
  RenderOptions o;
  o.shade = false;
  o.ao_samples = 0;
  return o;
}

V3 At3(const cv::Mat& m, int y, int x) {
  const cv::Vec3f v = m.at<cv::Vec3f>(y, x);
  return {v[0], v[1], v[2]};
}

// Exact area (pixels^2) of the perspective image of a sphere: the conic x^T K^-T Q K^-1 x = 0
// with Q = C C^T - (|C|^2 - r^2) I (C = centre in camera coordinates); area = pi |det M| / det(A)^1.5.
double SphereImageArea(const Camera& cam, const Eigen::Vector3d& centre, double r) {
  const Eigen::Vector3d c = cam.ToCamera(centre);
  const Eigen::Matrix3d q = c * c.transpose() - (c.squaredNorm() - r * r) * Eigen::Matrix3d::Identity();
  Eigen::Matrix3d k;
  k << cam.fx, 0, cam.cx, 0, cam.fy, cam.cy, 0, 0, 1;
  const Eigen::Matrix3d ki = k.inverse();
  const Eigen::Matrix3d m = ki.transpose() * q * ki;
  const double det_a = m.topLeftCorner<2, 2>().determinant();
  return kPi * std::abs(m.determinant()) / std::pow(det_a, 1.5);
}

TEST(RenderSphere, PositionsNormalsDepthAndMaskArea) {
  const V3 centre(0.1f, -0.05f, 0.5f);
  const float r = 0.5f;
  const int lat = 128, lon = 256;
  RenderScene scene(MakeSphere(centre, r, lat, lon));
  const Camera cam = CameraFromView({30, 20, 3.0, 50, 10, 0.02, -0.01}, centre.cast<double>(), 320, 240);
  const GBuffer g = Render(scene, cam, GeometryOnly());
  // Largest distance of a triangle of the tessellation inside the sphere.
  const double step = 2 * kPi / lon;
  const float sag = static_cast<float>(r * step * step / 4) + 1e-5f;
  const V3 eye = cam.Center().cast<float>();
  int covered = 0, checked_depth = 0;
  for (int y = 0; y < g.height(); ++y)
    for (int x = 0; x < g.width(); ++x) {
      if (!g.mask.at<uint8_t>(y, x)) {
        EXPECT_TRUE(std::isnan(g.position.at<cv::Vec3f>(y, x)[0]));
        EXPECT_EQ(g.triangle.at<int>(y, x), -1);
        continue;
      }
      ++covered;
      const V3 p = At3(g.position, y, x);
      const float dist = (p - centre).norm();
      ASSERT_LE(dist, r + 1e-5f) << x << "," << y;
      ASSERT_GE(dist, r - sag) << x << "," << y;
      // p lies on the ray through the pixel centre.
      const Eigen::Vector2d px = cam.Project(p.cast<double>());
      ASSERT_NEAR(px.x(), x + 0.5, 2e-3);
      ASSERT_NEAR(px.y(), y + 0.5, 2e-3);
      // Shading normal = analytic normal (up to the tessellation), facing the camera.
      const V3 n = At3(g.normal, y, x);
      const V3 na = (p - centre).normalized();
      ASSERT_NEAR(n.norm(), 1.0f, 1e-5f);
      ASSERT_GT(n.dot(na), std::cos(step)) << x << "," << y;
      const V3 d = (p - eye).normalized();
      ASSERT_LE(n.dot(d), 0.0f);
      const V3 nv = At3(g.normal_view, y, x);
      ASSERT_LT((nv - (cam.R.cast<float>() * n)).norm(), 1e-5f);
      // Depth = camera z of the analytic intersection (where not grazing).
      const V3 oc = eye - centre;
      const float b = oc.dot(d), disc = b * b - (oc.squaredNorm() - r * r);
      if (disc > 0 && -d.dot(na) > 0.3f) {
        const float ta = -b - std::sqrt(disc);
        const float za = static_cast<float>(cam.ToCamera((eye + ta * d).cast<double>()).z());
        ASSERT_NEAR(g.depth.at<float>(y, x), za, sag / 0.3f);
        ++checked_depth;
      }
      EXPECT_EQ(g.part.at<int>(y, x), 0);
      EXPECT_EQ(g.material.at<int>(y, x), 0);
    }
  const double area = SphereImageArea(cam, centre.cast<double>(), r);
  EXPECT_NEAR(covered, area, 0.01 * area);
  EXPECT_GT(checked_depth, covered / 2);
}

TEST(RenderBox, FacesNormalsDepthAndMaskArea) {
  const V3 lo(-0.5f, -0.3f, 0.0f), hi(0.5f, 0.3f, 0.4f);
  RenderScene scene(MakeBox(lo, hi));
  const Camera cam = CameraFromView({40, 25, 2.5, 35, 0, 0, 0}, Eigen::Vector3d(0, 0, 0.2), 400, 300);
  const GBuffer g = Render(scene, cam, GeometryOnly());
  const V3 eye = cam.Center().cast<float>();
  int covered = 0;
  for (int y = 0; y < g.height(); ++y)
    for (int x = 0; x < g.width(); ++x) {
      if (!g.mask.at<uint8_t>(y, x)) continue;
      ++covered;
      const V3 p = At3(g.position, y, x), n = At3(g.normal, y, x);
      // On the face whose normal n is: p[axis] = lo or hi, inside the face.
      int axis = 0;
      n.cwiseAbs().maxCoeff(&axis);
      ASSERT_NEAR(std::abs(n[axis]), 1.0f, 1e-6f);
      ASSERT_NEAR(p[axis], n[axis] > 0 ? hi[axis] : lo[axis], 1e-4f);
      for (int k = 0; k < 3; ++k) {
        ASSERT_GE(p[k], lo[k] - 1e-4f);
        ASSERT_LE(p[k], hi[k] + 1e-4f);
      }
      // Analytic slab intersection of the pixel's ray.
      const V3 d = cam.RayDirection(x + 0.5, y + 0.5).cast<float>();
      float t0 = 0, t1 = 1e9f;
      for (int k = 0; k < 3; ++k) {
        float a = (lo[k] - eye[k]) / d[k], b = (hi[k] - eye[k]) / d[k];
        if (a > b) std::swap(a, b);
        t0 = std::max(t0, a);
        t1 = std::min(t1, b);
      }
      ASSERT_LE(t0, t1 + 1e-5f);
      const float za = static_cast<float>(cam.ToCamera((eye + t0 * d).cast<double>()).z());
      ASSERT_NEAR(g.depth.at<float>(y, x), za, 1e-4f);
      ASSERT_LT((p - (eye + t0 * d)).norm(), 1e-4f);
    }
  std::vector<cv::Point2f> corners, hull;
  for (int i = 0; i < 8; ++i) {
    const Eigen::Vector3d c((i & 1) ? hi.x() : lo.x(), (i & 2) ? hi.y() : lo.y(), (i & 4) ? hi.z() : lo.z());
    const Eigen::Vector2d px = cam.Project(c);
    corners.emplace_back(static_cast<float>(px.x()), static_cast<float>(px.y()));
  }
  cv::convexHull(corners, hull);
  const double area = cv::contourArea(hull);
  EXPECT_NEAR(covered, area, 0.01 * area);
}

// A 4 x 4 ground quad at z = 0 with a box standing on it.
Mesh PlaneWithBox() {
  Mesh m;
  m.source = "plane+box";
  AddQuad(&m, V3(-2, -2, 0), V3(2, -2, 0), V3(2, 2, 0), V3(-2, 2, 0));
  AddBox(&m, V3(-0.3f, -0.3f, 0), V3(0.3f, 0.3f, 0.6f));
  return m;
}

bool SegmentHitsBox(const V3& a, const V3& b, const V3& lo, const V3& hi) {
  const V3 d = b - a;
  float t0 = 0, t1 = 1;
  for (int k = 0; k < 3; ++k) {
    if (std::abs(d[k]) < 1e-12f) {
      if (a[k] < lo[k] || a[k] > hi[k]) return false;
      continue;
    }
    float u = (lo[k] - a[k]) / d[k], v = (hi[k] - a[k]) / d[k];
    if (u > v) std::swap(u, v);
    t0 = std::max(t0, u);
    t1 = std::min(t1, v);
  }
  return t0 <= t1;
}

TEST(RenderFlow, IdentityFlowIsPixelCentre) {
  RenderScene scene(PlaneWithBox());
  const Camera cam = CameraFromView({20, 30, 4, 40, 0, 0, 0}, Eigen::Vector3d(0, 0, 0.3), 160, 120);
  const GBuffer g = Render(scene, cam, GeometryOnly());
  const Flow f = ComputeFlow(g, g, cam);
  int n = 0;
  for (int y = 0; y < g.height(); ++y)
    for (int x = 0; x < g.width(); ++x) {
      if (!g.mask.at<uint8_t>(y, x)) continue;
      ASSERT_TRUE(f.visible.at<uint8_t>(y, x)) << x << "," << y;
      const cv::Vec2f s = f.source_xy.at<cv::Vec2f>(y, x);
      ASSERT_NEAR(s[0], x + 0.5f, 2e-3f);
      ASSERT_NEAR(s[1], y + 0.5f, 2e-3f);
      ++n;
    }
  EXPECT_GT(n, 1000);
}

TEST(RenderFlow, ReprojectionAndOcclusion) {
  RenderScene scene(PlaneWithBox());
  const Eigen::Vector3d target(0, 0, 0.3);
  const Camera src = CameraFromView({0, 20, 4, 40, 0, 0, 0}, target, 200, 150);
  const Camera dst = CameraFromView({60, 35, 4, 40, 0, 0, 0}, target, 200, 150);
  const GBuffer gs = Render(scene, src, GeometryOnly());
  const GBuffer gt = Render(scene, dst, GeometryOnly());
  const Flow f = ComputeFlow(gt, gs, src);
  const V3 lo(-0.3f, -0.3f, 0), hi(0.3f, 0.3f, 0.6f);
  const V3 eye = src.Center().cast<float>();
  int agree = 0, total = 0, occluded = 0, close = 0, visible = 0;
  for (int y = 0; y < gt.height(); ++y)
    for (int x = 0; x < gt.width(); ++x) {
      if (!gt.mask.at<uint8_t>(y, x)) continue;
      const V3 p = At3(gt.position, y, x);
      const Eigen::Vector2d px = src.Project(p.cast<double>());
      const bool inside = px.x() >= 0 && px.y() >= 0 && px.x() < src.width && px.y() < src.height;
      // Analytic visibility in the source: the segment p -> eye, shortened at both ends, misses the box.
      const V3 dir = (eye - p).normalized();
      const bool analytic_vis = inside && !SegmentHitsBox(p + 1e-3f * dir, eye, lo, hi);
      const bool vis = f.visible.at<uint8_t>(y, x);
      ++total;
      agree += analytic_vis == vis;
      occluded += !analytic_vis;
      if (!vis) continue;
      ++visible;
      const cv::Vec2f s = f.source_xy.at<cv::Vec2f>(y, x);
      ASSERT_NEAR(s[0], px.x(), 1e-3);
      ASSERT_NEAR(s[1], px.y(), 1e-3);
      // The source pixel that w(x) lands in sees the same surface: p projects into it (its
      // centre is within 0.5 px of rho(V p) in each axis) and its normal is p's.
      const int su = static_cast<int>(s[0]), sv = static_cast<int>(s[1]);
      const Eigen::Vector2d centre = src.Project(At3(gs.position, sv, su).cast<double>());
      const bool same_pixel = std::abs(centre.x() - px.x()) <= 0.5 + 1e-3 && std::abs(centre.y() - px.y()) <= 0.5 + 1e-3;
      close += same_pixel && At3(gs.normal, sv, su).dot(At3(gt.normal, y, x)) > 0.999f;
    }
  EXPECT_GT(occluded, 500);
  EXPECT_GE(agree, 0.995 * total) << agree << " of " << total;
  EXPECT_GE(close, 0.98 * visible) << close << " of " << visible;
}

TEST(RenderFlow, SamplingQuality) {
  Mesh m;
  m.source = "quad";
  AddQuad(&m, V3(-1, -1, 0), V3(1, -1, 0), V3(1, 1, 0), V3(-1, 1, 0));
  RenderScene scene(std::move(m));
  const Camera cam = CameraFromView({0, 60, 3, 50, 0, 0, 0}, Eigen::Vector3d::Zero(), 64, 48);
  const GBuffer g = Render(scene, cam, GeometryOnly());
  const cv::Mat q = SamplingQuality(g, cam);
  const V3 eye = cam.Center().cast<float>();
  for (int y = 0; y < q.rows; ++y)
    for (int x = 0; x < q.cols; ++x) {
      if (!g.mask.at<uint8_t>(y, x)) {
        EXPECT_EQ(q.at<float>(y, x), 0.0f);
        continue;
      }
      const V3 p = At3(g.position, y, x);
      EXPECT_NEAR(q.at<float>(y, x), (eye - p).normalized().z(), 1e-5f);
    }
}

RenderOptions Shaded(int ao) {
  RenderOptions o;
  o.ao_samples = ao;
  return o;
}

TEST(RenderLighting, OpenPlaneHasNoOcclusion) {
  Mesh m;
  m.source = "plane";
  AddQuad(&m, V3(-1, -1, 0), V3(1, -1, 0), V3(1, 1, 0), V3(-1, 1, 0));
  m.materials[0].kd = V3(1, 1, 1);
  RenderScene scene(std::move(m));
  const Camera cam = CameraFromView({10, 50, 3, 50, 0, 0, 0}, Eigen::Vector3d::Zero(), 80, 60);
  const GBuffer g = Render(scene, cam, Shaded(16), EnvironmentLight::Constant(V3(1, 1, 1)));
  int n = 0;
  for (int y = 0; y < g.height(); ++y)
    for (int x = 0; x < g.width(); ++x) {
      if (!g.mask.at<uint8_t>(y, x)) continue;
      ++n;
      const V3 l = At3(g.radiance, y, x);
      ASSERT_NEAR(l.x(), 1.0f, 1e-3f);  // AO = 1 exactly; E / pi = 1 up to the SH projection
      ASSERT_EQ(l.x(), l.y());
      ASSERT_EQ(g.alpha.at<float>(y, x), 1.0f);
    }
  EXPECT_GT(n, 1000);
}

TEST(RenderLighting, BoxCornerIsOccluded) {
  // The inside corner of three unit walls (floor z = 0, walls x = 0 and y = 0), seen from inside.
  Mesh m;
  m.source = "corner";
  AddQuad(&m, V3(0, 0, 0), V3(1, 0, 0), V3(1, 1, 0), V3(0, 1, 0));
  AddQuad(&m, V3(0, 0, 0), V3(0, 1, 0), V3(0, 1, 1), V3(0, 0, 1));
  AddQuad(&m, V3(0, 0, 0), V3(0, 0, 1), V3(1, 0, 1), V3(1, 0, 0));
  m.materials[0].kd = V3(1, 1, 1);
  RenderScene scene(std::move(m));
  const Camera cam = CameraFromView({135, 35, 2.5, 50, 0, 0, 0}, Eigen::Vector3d(0.3, 0.3, 0.3), 64, 64);
  RenderOptions o = Shaded(256);
  o.ao_distance = 0.5;
  const GBuffer g = Render(scene, cam, o, EnvironmentLight::Constant(V3(1, 1, 1)));
  const Eigen::Vector2d c = cam.Project(Eigen::Vector3d(0.02, 0.02, 0.02));
  const int cx = static_cast<int>(c.x()), cy = static_cast<int>(c.y());
  ASSERT_TRUE(g.mask.at<uint8_t>(cy, cx));
  // Near the corner three quarters of the hemisphere or more are blocked (exactly: AO ~ 0.25).
  EXPECT_LT(g.radiance.at<cv::Vec3f>(cy, cx)[0], 0.5f);
  // Far from the walls on the floor (beyond ao_distance of both walls) nothing is blocked.
  const Eigen::Vector2d f = cam.Project(Eigen::Vector3d(0.8, 0.8, 0.0));
  EXPECT_NEAR(g.radiance.at<cv::Vec3f>(static_cast<int>(f.y()), static_cast<int>(f.x()))[0], 1.0f, 1e-3f);
}

TEST(RenderLighting, WhiteSphereUnderConstantSkyIsConstant) {
  Mesh m = MakeSphere(V3(0, 0, 0.5f), 0.5f, 64, 128);
  m.materials[0].kd = V3(1, 1, 1);
  RenderScene scene(std::move(m));
  const Camera cam = CameraFromView({70, 10, 3, 50, 0, 0, 0}, Eigen::Vector3d(0, 0, 0.5), 96, 96);
  const GBuffer g = Render(scene, cam, Shaded(16), EnvironmentLight::Constant(V3(0.5f, 0.5f, 0.5f)));
  float lo = 1e9f, hi = -1e9f;
  for (int y = 0; y < g.height(); ++y)
    for (int x = 0; x < g.width(); ++x)
      if (g.mask.at<uint8_t>(y, x)) {
        lo = std::min(lo, g.radiance.at<cv::Vec3f>(y, x)[1]);
        hi = std::max(hi, g.radiance.at<cv::Vec3f>(y, x)[1]);
      }
  EXPECT_NEAR(lo, 0.5f, 5e-4f);
  EXPECT_NEAR(hi, 0.5f, 5e-4f);
}

TEST(RenderLighting, ShIrradianceOfALinearSkyIsExact) {
  // L(d) = 1 + 0.5 z + 0.3 x (all >= 0.2): E(n) = pi + (2 pi / 3)(0.5 n_z + 0.3 n_x), exactly
  // representable with SH up to l = 1.
  cv::Mat map(256, 512, CV_32FC3);
  for (int y = 0; y < map.rows; ++y)
    for (int x = 0; x < map.cols; ++x) {
      const double phi = kPi - 2 * kPi * (x + 0.5) / map.cols, th = kPi * (y + 0.5) / map.rows;
      const float v = static_cast<float>(1 + 0.5 * std::cos(th) + 0.3 * std::sin(th) * std::cos(phi));
      map.at<cv::Vec3f>(y, x) = cv::Vec3f(v, v, v);
    }
  const EnvironmentLight env(map, 0.0, "linear sky");
  for (const V3& n : {V3(0, 0, 1), V3(1, 0, 0), V3(0.6f, 0.0f, -0.8f), V3(0, 1, 0)}) {
    const float e = static_cast<float>(kPi + 2 * kPi / 3 * (0.5 * n.z() + 0.3 * n.x()));
    EXPECT_NEAR(env.Irradiance(n).x(), e, 2e-3f * e) << n.transpose();
  }
  // Median-cut lights carry the whole integral: 4 pi * 1 (the linear terms integrate to 0).
  float total = 0;
  for (const auto& l : env.lights()) total += l.power.x();
  EXPECT_NEAR(total, 4 * kPi, 1e-2);
  EXPECT_EQ(env.lights().size(), 16u);
  // Rotation by 90 degrees: the +X lobe moves to +Y.
  const EnvironmentLight rot(map, 90.0, "rotated");
  EXPECT_NEAR(rot.Radiance(V3(0, 1, 0)).x(), env.Radiance(V3(1, 0, 0)).x(), 1e-3f);
  EXPECT_NEAR(rot.Irradiance(V3(0, 1, 0)).x(), env.Irradiance(V3(1, 0, 0)).x(), 1e-3f);
}

TEST(RenderLighting, TransparencyBlendsLayers) {
  Mesh m;
  m.source = "glass";
  AddQuad(&m, V3(-1, -1, 0), V3(1, -1, 0), V3(1, 1, 0), V3(-1, 1, 0), 0);
  m.materials[0].kd = V3(1, 1, 1);
  m.materials[0].opacity = 0.25f;
  RenderScene scene(std::move(m));
  const Camera cam = CameraFromView({0, 90, 3, 50, 0, 0, 0}, Eigen::Vector3d::Zero(), 32, 32);
  RenderOptions o = Shaded(0);
  const GBuffer g = Render(scene, cam, o, EnvironmentLight::Constant(V3(1, 1, 1)));
  EXPECT_NEAR(g.alpha.at<float>(16, 16), 0.25f, 1e-6f);
  EXPECT_NEAR(g.radiance.at<cv::Vec3f>(16, 16)[0], 0.25f, 1e-3f);  // premultiplied
  o.background_sphere = true;
  const GBuffer b = Render(scene, cam, o, EnvironmentLight::Constant(V3(1, 1, 1)));
  EXPECT_NEAR(b.alpha.at<float>(16, 16), 1.0f, 1e-6f);
  EXPECT_NEAR(b.radiance.at<cv::Vec3f>(16, 16)[0], 1.0f, 2e-3f);  // 0.25 glass + 0.75 white sphere
  EXPECT_EQ(b.material.at<int>(16, 16), 0);
}

TEST(RenderBackground, SphereDefinesEveryPixel) {
  RenderScene scene(MakeBox(V3(-0.5f, -0.2f, 0), V3(0.5f, 0.2f, 0.3f)));
  const Camera cam = CameraFromView({30, 10, 3, 50, 0, 0, 0}, Eigen::Vector3d(0, 0, 0.15), 64, 48);
  RenderOptions o = Shaded(4);
  o.background_sphere = true;
  const GBuffer g = Render(scene, cam, o);
  const V3 c = scene.WorldBounds().Center();
  int bg = 0;
  for (int y = 0; y < g.height(); ++y)
    for (int x = 0; x < g.width(); ++x) {
      const V3 p = At3(g.position, y, x);
      ASSERT_TRUE(p.allFinite());
      ASSERT_TRUE(std::isfinite(g.depth.at<float>(y, x)));
      ASSERT_NEAR(At3(g.normal, y, x).norm(), 1.0f, 1e-5f);
      if (g.mask.at<uint8_t>(y, x)) continue;
      ++bg;
      ASSERT_NEAR((p - c).norm(), 50.0f, 1e-2f);
      ASSERT_EQ(g.material.at<int>(y, x), -1);
      ASSERT_NEAR(g.radiance.at<cv::Vec3f>(y, x)[0], 1.0f, 1e-3f);  // white under a white sky
    }
  EXPECT_GT(bg, 100);
}

TEST(RenderScene, PartTransformsMoveParts) {
  Mesh m;
  m.source = "two parts";
  AddBox(&m, V3(-0.6f, -0.1f, 0), V3(-0.4f, 0.1f, 0.2f), 0, 0);
  AddBox(&m, V3(0.4f, -0.1f, 0), V3(0.6f, 0.1f, 0.2f), 0, 1);
  RenderScene scene(std::move(m));
  ASSERT_EQ(scene.num_parts(), 2);
  SceneTransforms t;
  t.parts.assign(2, Eigen::Matrix4d::Identity());
  t.parts[1](2, 3) = 0.3;  // lift part 1 by 0.3
  t.scale = Eigen::Vector3d(1.0, 2.0, 1.0);
  scene.SetTransforms(t);
  const BoundingBox b = scene.WorldBounds();
  EXPECT_NEAR(b.max.z(), 0.5f, 1e-6f);
  EXPECT_NEAR(b.min.y(), -0.2f, 1e-6f);
  // Each part's bounds (x: part 0 in [-0.6, -0.4], part 1 in [0.4, 0.6]; part 1 lifted), whose
  // union is the world bounds exactly.
  const BoundingBox b0 = scene.PartWorldBounds(0), b1 = scene.PartWorldBounds(1);
  EXPECT_NEAR(b0.max.x(), -0.4f, 1e-6f);
  EXPECT_NEAR(b0.max.z(), 0.2f, 1e-6f);
  EXPECT_NEAR(b1.min.x(), 0.4f, 1e-6f);
  EXPECT_NEAR(b1.min.z(), 0.3f, 1e-6f);
  EXPECT_EQ(b0.min.cwiseMin(b1.min), b.min);
  EXPECT_EQ(b0.max.cwiseMax(b1.max), b.max);
  EXPECT_THROW(scene.PartWorldBounds(2), LogicError);
  const Camera cam = CameraFromView({0, 0, 4, 50, 0, 0, 0}, Eigen::Vector3d(0, 0, 0.25), 200, 120);
  const GBuffer g = Render(scene, cam, GeometryOnly());
  int n[2] = {0, 0};
  for (int y = 0; y < g.height(); ++y)
    for (int x = 0; x < g.width(); ++x) {
      const int part = g.part.at<int>(y, x);
      if (part < 0) continue;
      ++n[part];
      const V3 p = At3(g.position, y, x);
      // Front faces (y = -0.1 scaled by 2): normal -Y.
      const V3 nn = At3(g.normal, y, x);
      if (nn.y() < -0.99f) {
        ASSERT_NEAR(p.y(), -0.2f, 1e-4f);
      }
      if (part == 1) {
        ASSERT_GE(p.z(), 0.3f - 1e-4f);
      } else {
        ASSERT_LE(p.z(), 0.2f + 1e-4f);
      }
    }
  EXPECT_GT(n[0], 50);
  EXPECT_GT(n[1], 50);
}

// Compares every plane byte for byte.
void ExpectIdentical(const GBuffer& a, const GBuffer& b) {
  const std::vector<std::pair<const cv::Mat*, const cv::Mat*>> planes = {
      {&a.position, &b.position}, {&a.normal, &b.normal}, {&a.normal_view, &b.normal_view},
      {&a.kd, &b.kd},             {&a.ks, &b.ks},         {&a.ns, &b.ns},
      {&a.radiance, &b.radiance}, {&a.alpha, &b.alpha},   {&a.shadow, &b.shadow},
      {&a.material, &b.material}, {&a.part, &b.part},     {&a.triangle, &b.triangle},
      {&a.mask, &b.mask},         {&a.depth, &b.depth}};
  for (size_t i = 0; i < planes.size(); ++i) {
    const cv::Mat &x = *planes[i].first, &y = *planes[i].second;
    ASSERT_EQ(x.type(), y.type()) << "plane " << i;
    ASSERT_EQ(x.size(), y.size()) << "plane " << i;
    ASSERT_TRUE(x.isContinuous() && y.isContinuous());
    EXPECT_EQ(std::memcmp(x.data, y.data, x.total() * x.elemSize()), 0) << "plane " << i;
  }
}

// A sphere and a box on a 2 x 2 ground quad (without it when !ground).
Mesh TestScene(bool ground = true) {
  Mesh m = MakeSphere(V3(0.2f, 0, 0.25f), 0.25f, 24, 48, 1);
  m.materials[1].kd = V3(0.8f, 0.2f, 0.1f);
  m.materials[1].ks = V3(0.5f, 0.5f, 0.5f);
  m.materials[1].ns = 40.0f;
  AddBox(&m, V3(-0.5f, -0.2f, 0), V3(-0.1f, 0.2f, 0.3f), 0);
  m.materials[0].kd = V3(0.3f, 0.6f, 0.9f);
  if (!ground) return m;
  AddQuad(&m, V3(-1, -1, 0), V3(1, -1, 0), V3(1, 1, 0), V3(-1, 1, 0), 2);
  m.materials[2].kd = V3(0.9f, 0.9f, 0.9f);
  m.materials[2].opacity = 1.0f;
  return m;
}

// A sky that is brighter above with a warm "sun" towards +X+Z: exercises SH and lights.
EnvironmentLight TestSky() {
  cv::Mat map(64, 128, CV_32FC3);
  for (int y = 0; y < map.rows; ++y)
    for (int x = 0; x < map.cols; ++x) {
      const double phi = kPi - 2 * kPi * (x + 0.5) / map.cols, th = kPi * (y + 0.5) / map.rows;
      const double z = std::cos(th), sx = std::sin(th) * std::cos(phi);
      const double sun = std::pow(std::max(0.0, 0.6 * sx + 0.8 * z), 64.0) * 20;
      map.at<cv::Vec3f>(y, x) = cv::Vec3f(static_cast<float>(0.3 + 0.5 * std::max(0.0, z) + sun),
                                          static_cast<float>(0.35 + 0.5 * std::max(0.0, z) + 0.9 * sun),
                                          static_cast<float>(0.4 + 0.7 * std::max(0.0, z) + 0.7 * sun));
    }
  return EnvironmentLight(map, 30.0, "test sky");
}

TEST(RenderDeterminism, OneAndTwoThreadsAreIdentical) {
  RenderScene scene(TestScene());
  const Camera cam = CameraFromView({35, 25, 3, 45, 5, 0, 0}, Eigen::Vector3d(0, 0, 0.2), 96, 72);
  const EnvironmentLight env = TestSky();
  for (const int ss : {1, 2}) {
    RenderOptions o = Shaded(8);
    o.supersample = ss;
    o.background_sphere = ss == 1;
    o.photo = ss == 2;
    o.seed = 7;
    GBuffer one, two;
    {
      ThreadScope s(1);
      one = Render(scene, cam, o, env);
    }
    {
      ThreadScope s(2);
      two = Render(scene, cam, o, env);
    }
    ExpectIdentical(one, two);
  }
}

// RenderOptions::geometry = false (alignment's annealing renders) leaves the geometry planes
// empty and must give the same radiance, alpha, shadow and mask bytes as a full render, in every
// mode (AO or not, supersampled, background sphere, photo mode, geometry only), and the world
// bounds (precomputed per-part vertex lists) must follow the transforms exactly.
TEST(RenderDeterminism, NoGeometryPlanesGiveTheSameShading) {
  RenderScene scene(TestScene());
  const Camera cam = CameraFromView({35, 25, 3, 45, 5, 0, 0}, Eigen::Vector3d(0, 0, 0.2), 64, 48);
  const EnvironmentLight env = TestSky();
  auto same = [](const cv::Mat& x, const cv::Mat& y) {
    return x.type() == y.type() && x.size() == y.size() && x.isContinuous() && y.isContinuous() &&
           std::memcmp(x.data, y.data, x.total() * x.elemSize()) == 0;
  };
  for (const int mode : {0, 1, 2, 3, 4}) {
    RenderOptions o = Shaded(mode == 1 ? 8 : 0);
    o.supersample = mode == 2 ? 2 : 1;
    o.background_sphere = mode == 3;
    o.photo = mode == 2;
    o.shade = mode != 4;
    o.seed = 11;
    const GBuffer full = Render(scene, cam, o, env);
    o.geometry = false;
    const GBuffer lean = Render(scene, cam, o, env);
    EXPECT_TRUE(same(full.radiance, lean.radiance)) << "mode " << mode;
    EXPECT_TRUE(same(full.alpha, lean.alpha)) << "mode " << mode;
    EXPECT_TRUE(same(full.shadow, lean.shadow)) << "mode " << mode;
    EXPECT_TRUE(same(full.mask, lean.mask)) << "mode " << mode;
    EXPECT_GT(cv::countNonZero(lean.mask), 100) << "mode " << mode;
    EXPECT_TRUE(lean.position.empty() && lean.normal.empty() && lean.depth.empty() && lean.triangle.empty());
  }
  // World bounds vs a brute-force transform of every vertex.
  SceneTransforms t;
  t.scale = Eigen::Vector3d(1.3, 0.7, 1.1);
  t.model.topRightCorner<3, 1>() = Eigen::Vector3d(0.1, -0.2, 0.05);
  scene.SetTransforms(t);
  const Eigen::Matrix4f x = (t.model * Eigen::Vector3d(t.scale).homogeneous().asDiagonal().toDenseMatrix()).cast<float>();
  V3 lo = V3::Constant(1e30f), hi = V3::Constant(-1e30f);
  for (const auto& p : scene.mesh().positions) {
    const V3 w = (x * p.homogeneous()).head<3>();
    lo = lo.cwiseMin(w);
    hi = hi.cwiseMax(w);
  }
  EXPECT_EQ(scene.WorldBounds().min, lo);
  EXPECT_EQ(scene.WorldBounds().max, hi);
}

// RenderOptions::planes: each plane asked for has a full render's bytes, in every mode; the
// others stay empty (a reflectance-map view asks for mask, material and normal_view only).
TEST(RenderDeterminism, APlaneSubsetHasTheFullRendersBytes) {
  RenderScene scene(TestScene());
  const Camera cam = CameraFromView({35, 25, 3, 45, 5, 0, 0}, Eigen::Vector3d(0, 0, 0.2), 64, 48);
  const EnvironmentLight env = TestSky();
  for (const int mode : {0, 1, 2, 3}) {
    RenderOptions o = Shaded(mode == 1 ? 8 : 0);
    o.background_sphere = mode == 3;
    o.photo = mode == 2;
    o.shade = mode != 0;
    o.seed = 5;
    const GBuffer full = Render(scene, cam, o, env);
    for (const uint32_t planes : {0u, uint32_t{kPlaneMaterial | kPlaneNormalView}, uint32_t{kPlaneKd},
                                  uint32_t{kPlaneRadiance | kPlaneDepth}, uint32_t{kPlaneAlpha | kPlanePart},
                                  uint32_t{kPlaneShadow | kPlanePosition | kPlaneTriangle}, uint32_t{kPlaneNs | kPlaneKs},
                                  uint32_t{kPlaneNormal}}) {
      o.planes = planes;
      const GBuffer sub = Render(scene, cam, o, env);
      const std::vector<std::tuple<uint32_t, const cv::Mat*, const cv::Mat*>> all = {
          {kPlanePosition, &sub.position, &full.position}, {kPlaneNormal, &sub.normal, &full.normal},
          {kPlaneNormalView, &sub.normal_view, &full.normal_view}, {kPlaneKd, &sub.kd, &full.kd},
          {kPlaneKs, &sub.ks, &full.ks}, {kPlaneNs, &sub.ns, &full.ns},
          {kPlaneMaterial, &sub.material, &full.material}, {kPlanePart, &sub.part, &full.part},
          {kPlaneTriangle, &sub.triangle, &full.triangle}, {kPlaneDepth, &sub.depth, &full.depth},
          {kPlaneRadiance, &sub.radiance, &full.radiance}, {kPlaneAlpha, &sub.alpha, &full.alpha},
          {kPlaneShadow, &sub.shadow, &full.shadow}, {~0u, &sub.mask, &full.mask}};
      for (const auto& [bit, got, want] : all) {
        if (bit != ~0u && !(planes & bit)) {  // ~0u: the mask, always there
          EXPECT_TRUE(got->empty()) << "mode " << mode << " planes " << planes << " bit " << bit;
          continue;
        }
        ASSERT_EQ(got->type(), want->type());
        ASSERT_EQ(got->size(), want->size());
        EXPECT_EQ(std::memcmp(got->data, want->data, got->total() * got->elemSize()), 0)
            << "mode " << mode << " planes " << planes << " bit " << bit;
      }
      EXPECT_GT(cv::countNonZero(sub.mask), 100);
    }
  }
  RenderOptions bad;
  bad.planes = kAllPlanes + 1;
  std::string why;
  EXPECT_FALSE(bad.Check(&why));
  EXPECT_NE(why.find("planes"), std::string::npos) << why;
}

// Culling (packets off the scene's screen box are not traced) changes no byte of a shaded
// render, supersampled or not: the same scene plus a triangle behind the camera, whose world
// box then has a corner behind it and so is never culled, renders the same radiance and alpha.
TEST(RenderDeterminism, CullingPacketsOffTheSceneChangesNothing) {
  const Camera cam = CameraFromView({35, 25, 2.2, 45, 5, 0, 0}, Eigen::Vector3d(0.3, 0, 0.2), 96, 72);
  RenderScene culled(TestScene(/*ground=*/false));  // the ground quad would fill the image
  Mesh m = TestScene(false);
  const Eigen::Vector3f behind = (cam.Center() + 3.0 * (cam.Center() - Eigen::Vector3d(0.3, 0, 0.2))).cast<float>();
  AddQuad(&m, behind, behind + V3(0.01f, 0, 0), behind + V3(0.01f, 0.01f, 0), behind + V3(0, 0.01f, 0), 0);
  RenderScene whole(std::move(m));
  const EnvironmentLight env = TestSky();
  for (const int ss : {1, 2}) {
    RenderOptions o = Shaded(0);  // no AO: its ray offsets scale with the scene's size
    o.supersample = ss;
    const GBuffer a = Render(culled, cam, o, env), b = Render(whole, cam, o, env);
    EXPECT_EQ(cv::norm(a.radiance, b.radiance, cv::NORM_INF), 0.0) << "supersample " << ss;
    EXPECT_EQ(cv::norm(a.alpha, b.alpha, cv::NORM_INF), 0.0) << "supersample " << ss;
    EXPECT_EQ(cv::norm(a.mask, b.mask, cv::NORM_INF), 0.0) << "supersample " << ss;
    const int covered = cv::countNonZero(a.mask);
    EXPECT_GT(covered, 300);
    EXPECT_LT(covered, a.mask.total() - 300);  // the scene does not fill the image: some packets are culled
  }
}

// The finer culling (packets outside every triangle's screen box are not traced) changes no
// byte of any plane: a scene of scattered quads a pixel or two wide, in two parts, one of them
// moved, rendered with every plane, shaded or not, supersampled or not, against the same scene
// plus a quad behind the camera (which turns every culling off).
TEST(RenderDeterminism, TriangleFootprintCullingChangesNoPlane) {
  const Eigen::Vector3d target(0, 0, 0.2);
  const Camera cam = CameraFromView({35, 25, 3, 45, 5, 0, 0}, target, 96, 72);
  auto scene_mesh = [&](bool behind) {
    Mesh m;
    m.source = "scattered quads";
    AddBox(&m, V3(0.2f, 0.0f, 0.1f), V3(0.4f, 0.2f, 0.3f), 1, 0);
    Rng rng(11);
    for (int i = 0; i < 150; ++i) {
      const V3 o(static_cast<float>(rng.Uniform(-0.9, 0.9)), static_cast<float>(rng.Uniform(-0.9, 0.9)),
                 static_cast<float>(rng.Uniform(0, 0.6)));
      const float e = static_cast<float>(rng.Uniform(0.002, 0.03));  // about 0.1 to 2 pixels
      AddQuad(&m, o, o + V3(e, 0, 0), o + V3(e, 0, e), o + V3(0, 0, e), i % 3, i % 2);
    }
    if (behind) {
      // In part 0, which stays in place: 3 x the camera's distance behind it.
      const V3 b = (cam.Center() + 3.0 * (cam.Center() - target)).cast<float>();
      AddQuad(&m, b, b + V3(0.01f, 0, 0), b + V3(0.01f, 0.01f, 0), b + V3(0, 0.01f, 0), 0, 0);
    }
    for (auto& mat : m.materials) mat.kd = V3(0.7f, 0.5f, 0.3f);
    return m;
  };
  RenderScene culled(scene_mesh(false)), whole(scene_mesh(true));
  SceneTransforms t;
  t.parts.assign(2, Eigen::Matrix4d::Identity());
  t.parts[1](0, 3) = 0.05;  // part 1 moved: the footprint must follow the part transforms
  t.parts[1](2, 3) = 0.1;
  culled.SetTransforms(t);
  whole.SetTransforms(t);
  const EnvironmentLight env = TestSky();
  for (const int mode : {0, 1, 2}) {
    RenderOptions o = Shaded(0);  // no AO: its ray offsets scale with the scene's size
    o.supersample = mode == 1 ? 2 : 1;
    o.shade = mode != 2;
    const GBuffer a = Render(culled, cam, o, env), b = Render(whole, cam, o, env);
    SCOPED_TRACE(::testing::Message() << "mode " << mode);
    ExpectIdentical(a, b);
    const int covered = cv::countNonZero(a.mask);
    EXPECT_GT(covered, 150);
    EXPECT_LT(covered, a.mask.total() / 4);  // most packets are culled
  }
}

// RenderRegion re-renders exactly the 16 x 16 tiles that overlap its region, with Render's
// values bit for bit (geometry planes included), and leaves every other pixel as it was.
TEST(RenderRegion, WritesTheTilesOverItsRegionAsRenderDoes) {
  RenderScene scene(TestScene());
  const Camera cam = CameraFromView({35, 25, 3, 45, 5, 0, 0}, Eigen::Vector3d(0, 0, 0.2), 75, 53);
  const EnvironmentLight env = TestSky();
  for (const bool geometry : {true, false}) {
    RenderOptions o = Shaded(8);
    o.seed = 3;
    o.geometry = geometry;
    const GBuffer full = Render(scene, cam, o, env);
    struct Case {
      cv::Rect region, written;
    };
    // Tile-aligned, straddling tiles, on the clipped right and bottom edge tiles, partly outside.
    for (const Case& c : {Case{{16, 16, 16, 16}, {16, 16, 16, 16}}, Case{{20, 5, 20, 30}, {16, 0, 32, 48}},
                          Case{{70, 50, 3, 2}, {64, 48, 11, 5}}, Case{{-10, 40, 30, 100}, {0, 32, 32, 21}}}) {
      // Every plane starts at 7, which no render writes to all of a pixel's bytes.
      GBuffer g;
      g.Allocate(cam, geometry, /*fill=*/false);
      for (cv::Mat* m : {&g.radiance, &g.alpha, &g.shadow, &g.mask, &g.position, &g.normal, &g.normal_view, &g.kd,
                         &g.ks, &g.ns, &g.material, &g.part, &g.triangle, &g.depth})
        if (!m->empty()) m->setTo(cv::Scalar::all(7));
      GBuffer ref;  // the values that the pixels outside must keep
      for (auto [from, to] : {std::pair{&g.radiance, &ref.radiance}, {&g.alpha, &ref.alpha}, {&g.mask, &ref.mask},
                              {&g.normal, &ref.normal}, {&g.depth, &ref.depth}, {&g.material, &ref.material}})
        *to = from->clone();
      const cv::Rect w = RenderRegion(scene, cam, o, env, c.region, &g);
      EXPECT_EQ(w, c.written) << c.region;
      const std::vector<std::pair<const cv::Mat*, const cv::Mat*>> planes = {
          {&g.radiance, &full.radiance}, {&g.alpha, &full.alpha}, {&g.mask, &full.mask},
          {&g.normal, &full.normal},     {&g.depth, &full.depth}, {&g.material, &full.material}};
      const std::vector<const cv::Mat*> fresh = {&ref.radiance, &ref.alpha, &ref.mask,
                                                 &ref.normal,   &ref.depth, &ref.material};
      for (size_t i = 0; i < planes.size(); ++i) {
        const cv::Mat &got = *planes[i].first, &want = *planes[i].second;
        if (!geometry && i >= 3) {
          EXPECT_TRUE(got.empty());
          continue;
        }
        for (int y = 0; y < cam.height; ++y) {
          for (int x = 0; x < cam.width; ++x) {
            const bool in = w.contains(cv::Point(x, y));
            const cv::Mat& e = in ? want : *fresh[i];
            ASSERT_EQ(std::memcmp(got.ptr(y, x), e.ptr(y, x), got.elemSize()), 0)
                << "plane " << i << " pixel " << x << "," << y << " region " << c.region << (in ? " inside" : " outside");
          }
        }
      }
      if (c.region.x < 64) {  // they see the scene
        EXPECT_GT(cv::countNonZero(full.mask(w)), 0) << c.region;
      }
    }
    // Nothing to do outside the image; a buffer of another size is refused.
    GBuffer g;
    g.Allocate(cam, geometry, true);
    EXPECT_TRUE(RenderRegion(scene, cam, o, env, cv::Rect(100, 0, 10, 10), &g).empty());
    EXPECT_EQ(cv::countNonZero(g.mask), 0);
    GBuffer small;
    small.Allocate(CameraFromView({35, 25, 3, 45, 5, 0, 0}, Eigen::Vector3d(0, 0, 0.2), 40, 30), geometry, true);
    EXPECT_THROW(RenderRegion(scene, cam, o, env, cv::Rect(0, 0, 8, 8), &small), LogicError);
  }
}

TEST(RenderDeterminism, ConcurrentRendersOfOneSceneMatchSerial) {
  RenderScene scene(TestScene());
  const EnvironmentLight env = TestSky();
  const Camera a = CameraFromView({35, 25, 3, 45, 0, 0, 0}, Eigen::Vector3d(0, 0, 0.2), 64, 48);
  const Camera b = CameraFromView({200, 40, 3, 45, 0, 0, 0}, Eigen::Vector3d(0, 0, 0.2), 64, 48);
  const RenderOptions o = Shaded(8);
  GBuffer ra, rb;
  {
    ThreadScope s(1);
    ra = Render(scene, a, o, env);
    rb = Render(scene, b, o, env);
  }
  GBuffer ca, cb;
  std::thread ta([&] { ca = Render(scene, a, o, env); });
  std::thread tb([&] { cb = Render(scene, b, o, env); });
  ta.join();
  tb.join();
  ExpectIdentical(ra, ca);
  ExpectIdentical(rb, cb);
}

TEST(RenderExr, RoundTripIsExact) {
  RenderScene scene(TestScene());
  const Camera cam = CameraFromView({35, 25, 3, 45, 5, 0.01, 0.02}, Eigen::Vector3d(0, 0, 0.2), 50, 40);
  RenderOptions o = Shaded(4);
  const GBuffer g = Render(scene, cam, o, TestSky());  // no background: NaN and inf pixels too
  const std::string path = (std::filesystem::temp_directory_path() / "viewaug_render_roundtrip.exr").string();
  WriteGBufferExr(path, g);
  const GBuffer r = ReadGBufferExr(path);
  ExpectIdentical(g, r);
  EXPECT_EQ(r.camera.width, cam.width);
  EXPECT_EQ(r.camera.fx, cam.fx);
  EXPECT_EQ(r.camera.cy, cam.cy);
  EXPECT_EQ((r.camera.R - cam.R).norm(), 0.0);
  EXPECT_EQ((r.camera.t - cam.t).norm(), 0.0);
  const auto channels = ReadExrChannels(path);
  for (const char* name : {"P.X", "N.Z", "Nv.Y", "Kd.R", "Ks.B", "Ns", "L.G", "material", "part", "mask", "depth"})
    EXPECT_TRUE(channels.count(name)) << name;
  std::filesystem::remove(path);
}

TEST(RenderExr, ErrorsNameTheFile) {
  try {
    ReadRgbExr("/nonexistent/sky.exr");
    FAIL();
  } catch (const InputError& e) {
    EXPECT_NE(std::string(e.what()).find("/nonexistent/sky.exr"), std::string::npos);
  }
  const std::string path = (std::filesystem::temp_directory_path() / "viewaug_not_an.exr").string();
  { std::ofstream(path) << "not an exr"; }
  EXPECT_THROW(ReadExrChannels(path), InputError);
  std::filesystem::remove(path);
}

// A small file whose header claims a window that, over all its channels, would take more than
// 2^27 float samples is refused before any plane is allocated (fuzzing found such headers).
TEST(RenderExr, RefusesAWindowTooLargeForItsChannels) {
  const std::string path = (std::filesystem::temp_directory_path() / "viewaug_big_window.exr").string();
  std::map<std::string, cv::Mat> planes;
  for (const char* n : {"A", "B", "C"}) planes[n] = cv::Mat(2, 2, CV_32F, cv::Scalar(1));
  WriteExrChannels(path, planes);
  std::string bytes;
  {
    std::ifstream in(path, std::ios::binary);
    bytes.assign(std::istreambuf_iterator<char>(in), {});
  }
  const std::string key("dataWindow\0box2i\0", 17);
  const size_t at = bytes.find(key);
  ASSERT_NE(at, std::string::npos);
  const int32_t window[4] = {0, 0, 8191, 8191};  // 8192^2 x 3 channels > 2^27, < 10^8 pixels
  std::memcpy(&bytes[at + key.size() + 4], window, sizeof(window));
  bytes.append(8 * 8192, '\0');  // room for the longer line-offset table the header now implies
  { std::ofstream(path, std::ios::binary) << bytes; }
  try {
    (void)ReadExrChannels(path);
    FAIL() << "accepted a 8192x8192 window";
  } catch (const InputError& e) {
    EXPECT_NE(std::string(e.what()).find("3 channels is too large"), std::string::npos) << e.what();
  }
  std::filesystem::remove(path);
}

TEST(RenderOptionsTest, CheckRejectsBadValues) {
  std::string why;
  RenderOptions o;
  EXPECT_TRUE(o.Check(&why));
  o.supersample = 3;
  EXPECT_FALSE(o.Check(&why));
  EXPECT_NE(why.find("supersample"), std::string::npos);
  o = RenderOptions();
  o.photo = o.background_sphere = true;
  EXPECT_FALSE(o.Check(&why));
  o = RenderOptions();
  o.ao_distance = -1;
  EXPECT_FALSE(o.Check(&why));
}

// Regression against a frozen reference render (tests/data/render_reference.exr). To refresh
// it after an intended change, run with VIEWAUG_UPDATE_RENDER_REFERENCE=1.
TEST(RenderRegression, MatchesReferenceExr) {
  RenderScene scene(TestScene());
  const Camera cam = CameraFromView({35, 25, 3, 45, 5, 0, 0}, Eigen::Vector3d(0, 0, 0.2), 48, 36);
  RenderOptions o = Shaded(16);
  o.background_sphere = true;
  o.seed = 3;
  const GBuffer g = Render(scene, cam, o, TestSky());
  const std::string ref = std::string(VIEWAUG_TEST_DATA) + "/render_reference.exr";
  if (std::getenv("VIEWAUG_UPDATE_RENDER_REFERENCE")) WriteGBufferExr(ref, g);
  const GBuffer r = ReadGBufferExr(ref);
  ASSERT_EQ(r.width(), g.width());
  auto max_diff = [](const cv::Mat& a, const cv::Mat& b) {
    cv::Mat fa, fb;
    a.convertTo(fa, CV_32F);
    b.convertTo(fb, CV_32F);
    return cv::norm(fa.reshape(1), fb.reshape(1), cv::NORM_INF);
  };
  EXPECT_LT(max_diff(g.position, r.position), 1e-4);
  EXPECT_LT(max_diff(g.normal, r.normal), 1e-4);
  EXPECT_LT(max_diff(g.depth, r.depth), 1e-4);
  EXPECT_LT(max_diff(g.kd, r.kd), 1e-5);
  EXPECT_EQ(max_diff(g.material, r.material), 0);
  EXPECT_EQ(max_diff(g.mask, r.mask), 0);
  cv::Mat dl;
  cv::absdiff(g.radiance.reshape(1), r.radiance.reshape(1), dl);
  EXPECT_LT(cv::mean(dl)[0], 1e-3);
  EXPECT_LT(max_diff(g.radiance, r.radiance), 0.05);
}

}  // namespace
}  // namespace viewaug
