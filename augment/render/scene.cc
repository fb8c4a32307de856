#include "augment/render/scene.h"

#include <embree3/rtcore.h>

#include <Eigen/Geometry>

#include <algorithm>
#include <atomic>
#include <cmath>
#include <mutex>

#include "core/error.h"
#include "core/log.h"

namespace viewaug {
namespace {

// The last Embree error (per thread, since Embree reports on the calling thread).
thread_local RTCError t_last_error = RTC_ERROR_NONE;
thread_local const char* t_last_message = "";

void OnEmbreeError(void* /*user*/, RTCError code, const char* message) {
  t_last_error = code;
  t_last_message = message ? message : "";
  LogLine(LogLevel::kError, Str("embree error ", static_cast<int>(code), ": ", t_last_message));
}

RTCDevice Device() {
  // One device per process (Embree's recommendation): created on first use, never released.
  static RTCDevice device = [] {
    RTCDevice d = rtcNewDevice(nullptr);
    if (!d) throw LogicError(Str("rtcNewDevice failed: error ", static_cast<int>(rtcGetDeviceError(nullptr))));
    rtcSetDeviceErrorFunction(d, OnEmbreeError, nullptr);
    return d;
  }();
  return device;
}

// Throws if an Embree call on this thread reported an error since the last check.
void ThrowIfEmbreeError(const char* what) {
  if (t_last_error != RTC_ERROR_NONE) {
    const RTCError e = t_last_error;
    t_last_error = RTC_ERROR_NONE;
    throw LogicError(Str("embree: ", what, " failed: error ", static_cast<int>(e), ": ",
                         t_last_message));
  }
}

Eigen::Matrix4d Scale4(const Eigen::Vector3d& s) {
  Eigen::Matrix4d m = Eigen::Matrix4d::Identity();
  m(0, 0) = s.x();
  m(1, 1) = s.y();
  m(2, 2) = s.z();
  return m;
}

}  // namespace

bool SceneTransforms::Check(int num_parts, std::string* why) const {
  auto fail = [&](const std::string& m) {
    if (why) *why = "SceneTransforms: " + m;
    return false;
  };
  if (!model.allFinite()) return fail("model matrix is not finite");
  if (!(scale.minCoeff() > 0) || !scale.allFinite()) return fail("scale must be finite and > 0");
  if (!parts.empty() && static_cast<int>(parts.size()) != num_parts)
    return fail(Str("parts has ", parts.size(), " matrices, the mesh has ", num_parts, " parts"));
  for (const auto& p : parts)
    if (!p.allFinite()) return fail("a part matrix is not finite");
  return true;
}

bool SceneOptions::Check(std::string* why) const {
  if (build_quality < 0 || build_quality > 2) {
    if (why) *why = Str("SceneOptions.build_quality: ", build_quality, " is not 0, 1 or 2");
    return false;
  }
  return true;
}

struct RenderScene::Impl {
  Mesh mesh;
  int num_parts = 1;
  RTCScene top = nullptr;
  std::vector<RTCScene> part_scenes;
  std::vector<RTCGeometry> instances;          // one per part, attached to `top` with id = part
  std::vector<std::vector<int>> part_triangles;  // local primID -> mesh triangle
  std::vector<std::vector<int>> part_vertices;   // distinct vertices of each part, ascending
  std::vector<float> vertices;                 // xyz per vertex + 1 float padding (Embree reads 16 B)
  SceneTransforms transforms;
  std::vector<Eigen::Matrix4f> xfm;     // object -> world per part
  std::vector<Eigen::Matrix3f> nrm;     // inverse transpose of xfm's 3x3 per part
  BoundingBox world_bounds;
  std::vector<BoundingBox> part_bounds;  // per part; world_bounds is their union

  ~Impl() {
    if (top) rtcReleaseScene(top);
    for (RTCScene s : part_scenes) rtcReleaseScene(s);
  }
};

namespace {
// Bounds of each part's vertices (part_vertices: the distinct vertices of its triangles, made
// once by the constructor) under its transform.
// Bounds of each part's transformed vertices (empty: +inf min, -inf max, for a part without any).
std::vector<BoundingBox> ComputePartBounds(const Mesh& mesh, int num_parts,
                                           const std::vector<std::vector<int>>& part_vertices,
                                           const std::vector<Eigen::Matrix4f>& xfm) {
  std::vector<BoundingBox> out(num_parts);
  for (int p = 0; p < num_parts; ++p) {
    BoundingBox& b = out[p];
    b.min.setConstant(std::numeric_limits<float>::infinity());
    b.max.setConstant(-std::numeric_limits<float>::infinity());
    for (int i : part_vertices[p]) {
      const Eigen::Vector3f w = (xfm[p] * mesh.positions[i].homogeneous()).head<3>();
      b.min = b.min.cwiseMin(w);
      b.max = b.max.cwiseMax(w);
    }
  }
  return out;
}
}  // namespace

RenderScene::RenderScene(Mesh mesh, const SceneOptions& options) : impl_(new Impl) {
  std::string why;
  VA_CHECK(options.Check(&why), why);
  mesh.Validate();
  Impl& m = *impl_;
  m.mesh = std::move(mesh);
  const Mesh& me = m.mesh;
  const int nt = static_cast<int>(me.triangles.size());
  m.num_parts = 1;
  if (!me.part_ids.empty()) {
    int mx = 0;
    for (int p : me.part_ids) {
      VA_CHECK(p >= 0, Str(me.source, ": negative part id ", p));
      mx = std::max(mx, p);
    }
    m.num_parts = mx + 1;
  }
  m.part_triangles.assign(m.num_parts, {});
  for (int i = 0; i < nt; ++i) m.part_triangles[me.part_ids.empty() ? 0 : me.part_ids[i]].push_back(i);

  const size_t nv = me.positions.size();
  {
    std::vector<char> used(nv);
    m.part_vertices.assign(m.num_parts, {});
    for (int p = 0; p < m.num_parts; ++p) {
      std::fill(used.begin(), used.end(), 0);
      for (int tri : m.part_triangles[p])
        for (int k = 0; k < 3; ++k) used[me.triangles[tri][k]] = 1;
      for (size_t i = 0; i < nv; ++i)
        if (used[i]) m.part_vertices[p].push_back(static_cast<int>(i));
    }
  }
  m.vertices.resize(3 * nv + 1);
  for (size_t i = 0; i < nv; ++i)
    for (int k = 0; k < 3; ++k) m.vertices[3 * i + k] = me.positions[i][k];

  RTCDevice device = Device();
  const RTCBuildQuality quality = options.build_quality == 0   ? RTC_BUILD_QUALITY_LOW
                                  : options.build_quality == 1 ? RTC_BUILD_QUALITY_MEDIUM
                                                               : RTC_BUILD_QUALITY_HIGH;
  m.top = rtcNewScene(device);
  rtcSetSceneBuildQuality(m.top, RTC_BUILD_QUALITY_LOW);  // a handful of instances
  for (int p = 0; p < m.num_parts; ++p) {
    RTCScene s = rtcNewScene(device);
    rtcSetSceneBuildQuality(s, quality);
    m.part_scenes.push_back(s);
    const auto& tris = m.part_triangles[p];
    if (!tris.empty()) {
      RTCGeometry g = rtcNewGeometry(device, RTC_GEOMETRY_TYPE_TRIANGLE);
      rtcSetGeometryBuildQuality(g, quality);
      rtcSetSharedGeometryBuffer(g, RTC_BUFFER_TYPE_VERTEX, 0, RTC_FORMAT_FLOAT3, m.vertices.data(), 0,
                                 3 * sizeof(float), nv);
      auto* idx = static_cast<unsigned*>(rtcSetNewGeometryBuffer(
          g, RTC_BUFFER_TYPE_INDEX, 0, RTC_FORMAT_UINT3, 3 * sizeof(unsigned), tris.size()));
      ThrowIfEmbreeError("allocating the index buffer");
      for (size_t i = 0; i < tris.size(); ++i)
        for (int k = 0; k < 3; ++k) idx[3 * i + k] = static_cast<unsigned>(me.triangles[tris[i]][k]);
      rtcCommitGeometry(g);
      rtcAttachGeometryByID(s, g, 0);
      rtcReleaseGeometry(g);
    }
    rtcCommitScene(s);
    ThrowIfEmbreeError("building a part BVH");
    RTCGeometry inst = rtcNewGeometry(device, RTC_GEOMETRY_TYPE_INSTANCE);
    rtcSetGeometryInstancedScene(inst, s);
    rtcSetGeometryTimeStepCount(inst, 1);
    m.instances.push_back(inst);
    rtcAttachGeometryByID(m.top, inst, static_cast<unsigned>(p));
    rtcReleaseGeometry(inst);  // the top scene holds it
  }
  ThrowIfEmbreeError("creating instances");
  SetTransforms(SceneTransforms{});
}

RenderScene::~RenderScene() = default;

const Mesh& RenderScene::mesh() const { return impl_->mesh; }
int RenderScene::num_parts() const { return impl_->num_parts; }
const SceneTransforms& RenderScene::transforms() const { return impl_->transforms; }

void RenderScene::SetTransforms(const SceneTransforms& t) {
  std::string why;
  VA_CHECK(t.Check(impl_->num_parts, &why), why);
  Impl& m = *impl_;
  m.transforms = t;
  m.xfm.resize(m.num_parts);
  m.nrm.resize(m.num_parts);
  const Eigen::Matrix4d ms = t.model * Scale4(t.scale);
  for (int p = 0; p < m.num_parts; ++p) {
    const Eigen::Matrix4d x = t.parts.empty() ? ms : Eigen::Matrix4d(ms * t.parts[p]);
    const Eigen::Matrix3d a = x.topLeftCorner<3, 3>();
    VA_CHECK(std::abs(a.determinant()) > 1e-12, "singular part transform");
    m.xfm[p] = x.cast<float>();
    m.nrm[p] = a.inverse().transpose().cast<float>();
    rtcSetGeometryTransform(m.instances[p], 0, RTC_FORMAT_FLOAT4X4_COLUMN_MAJOR, m.xfm[p].data());
    rtcCommitGeometry(m.instances[p]);
  }
  rtcCommitScene(m.top);
  ThrowIfEmbreeError("committing the instance transforms");
  m.part_bounds = ComputePartBounds(m.mesh, m.num_parts, m.part_vertices, m.xfm);
  BoundingBox& b = m.world_bounds;
  b.min.setConstant(std::numeric_limits<float>::infinity());
  b.max.setConstant(-std::numeric_limits<float>::infinity());
  for (const BoundingBox& pb : m.part_bounds) {
    b.min = b.min.cwiseMin(pb.min);
    b.max = b.max.cwiseMax(pb.max);
  }
}

BoundingBox RenderScene::WorldBounds() const { return impl_->world_bounds; }
BoundingBox RenderScene::PartWorldBounds(int part) const {
  VA_CHECK(part >= 0 && part < impl_->num_parts, Str("part ", part, " of ", impl_->num_parts));
  return impl_->part_bounds[part];
}

void RenderScene::ForEachWorldTriangle(
    const std::function<void(const Eigen::Vector3f&, const Eigen::Vector3f&, const Eigen::Vector3f&)>& f) const {
  const Impl& m = *impl_;
  std::vector<Eigen::Vector3f> world(m.mesh.positions.size());  // this part's vertices, transformed once
  for (int p = 0; p < m.num_parts; ++p) {
    for (int i : m.part_vertices[p]) world[i] = (m.xfm[p] * m.mesh.positions[i].homogeneous()).head<3>();
    for (int t : m.part_triangles[p]) {
      const Eigen::Vector3i& v = m.mesh.triangles[t];
      f(world[v[0]], world[v[1]], world[v[2]]);
    }
  }
}

int RenderScene::num_triangles() const { return static_cast<int>(impl_->mesh.triangles.size()); }

namespace {
void InitRay(RTCRay& r, const Eigen::Vector3f& org, const Eigen::Vector3f& dir, float tnear,
             float tfar) {
  r.org_x = org.x();
  r.org_y = org.y();
  r.org_z = org.z();
  r.dir_x = dir.x();
  r.dir_y = dir.y();
  r.dir_z = dir.z();
  r.tnear = tnear;
  r.tfar = tfar;
  r.time = 0;
  r.mask = 0xFFFFFFFFu;
  r.id = 0;
  r.flags = 0;
}
}  // namespace

namespace {
// Fills `hit` from an Embree hit (part = instance id, primitive, barycentrics, distance).
void FillHit(const Mesh& me, const std::vector<std::vector<int>>& part_triangles,
             const std::vector<Eigen::Matrix4f>& xfm, const std::vector<Eigen::Matrix3f>& nrm,
             unsigned inst, unsigned prim, float u, float v, float t, const Eigen::Vector3f& dir,
             SurfaceHit* hit) {
  const int part = static_cast<int>(inst);
  const int tri = part_triangles[part][prim];
  const Eigen::Vector3i& f = me.triangles[tri];
  const float w = 1.0f - u - v;
  const Eigen::Vector3f& a = me.positions[f[0]];
  const Eigen::Vector3f& b = me.positions[f[1]];
  const Eigen::Vector3f& c = me.positions[f[2]];
  const Eigen::Matrix4f& x = xfm[part];
  const Eigen::Matrix3f& nm = nrm[part];
  hit->t = t;
  hit->triangle = tri;
  hit->part = part;
  hit->position = x.topLeftCorner<3, 3>() * (w * a + u * b + v * c) + x.topRightCorner<3, 1>();
  Eigen::Vector3f ng = nm * (b - a).cross(c - a);
  const float ngl = ng.norm();
  ng = ngl > 0 ? Eigen::Vector3f(ng / ngl) : Eigen::Vector3f(-dir);
  hit->geometric_normal = ng;
  Eigen::Vector3f ns = nm * (w * me.normals[f[0]] + u * me.normals[f[1]] + v * me.normals[f[2]]);
  const float nsl = ns.norm();
  hit->shading_normal = nsl > 1e-20f ? Eigen::Vector3f(ns / nsl) : ng;
  if (!me.uvs.empty())
    hit->uv = w * me.uvs[f[0]] + u * me.uvs[f[1]] + v * me.uvs[f[2]];
  else
    hit->uv.setZero();
}
}  // namespace

bool RenderScene::Intersect(const Eigen::Vector3f& org, const Eigen::Vector3f& dir, float tnear,
                            float tfar, SurfaceHit* hit) const {
  const Impl& m = *impl_;
  RTCIntersectContext ctx;
  rtcInitIntersectContext(&ctx);
  RTCRayHit rh;
  InitRay(rh.ray, org, dir, tnear, tfar);
  rh.hit.geomID = RTC_INVALID_GEOMETRY_ID;
  rh.hit.instID[0] = RTC_INVALID_GEOMETRY_ID;
  rtcIntersect1(m.top, &ctx, &rh);
  if (rh.hit.geomID == RTC_INVALID_GEOMETRY_ID) return false;
  FillHit(m.mesh, m.part_triangles, m.xfm, m.nrm, rh.hit.instID[0], rh.hit.primID, rh.hit.u,
          rh.hit.v, rh.ray.tfar, dir, hit);
  return true;
}

void RenderScene::IntersectPacket(int n, const Eigen::Vector3f* org, const Eigen::Vector3f* dir,
                                  float tnear, float tfar, bool coherent, SurfaceHit* hits,
                                  bool* found) const {
  VA_CHECK(n >= 0 && n <= kPacket);
  const Impl& m = *impl_;
  RTCIntersectContext ctx;
  rtcInitIntersectContext(&ctx);
  if (coherent) ctx.flags = RTC_INTERSECT_CONTEXT_FLAG_COHERENT;
  alignas(64) RTCRayHit16 rh;
  alignas(64) int valid[16];
  for (int i = 0; i < 16; ++i) {
    const int k = i < n ? i : 0;
    valid[i] = i < n ? -1 : 0;
    rh.ray.org_x[i] = org[k].x();
    rh.ray.org_y[i] = org[k].y();
    rh.ray.org_z[i] = org[k].z();
    rh.ray.dir_x[i] = dir[k].x();
    rh.ray.dir_y[i] = dir[k].y();
    rh.ray.dir_z[i] = dir[k].z();
    rh.ray.tnear[i] = tnear;
    rh.ray.tfar[i] = tfar;
    rh.ray.time[i] = 0;
    rh.ray.mask[i] = 0xFFFFFFFFu;
    rh.ray.id[i] = i;
    rh.ray.flags[i] = 0;
    rh.hit.geomID[i] = RTC_INVALID_GEOMETRY_ID;
    rh.hit.instID[0][i] = RTC_INVALID_GEOMETRY_ID;
  }
  rtcIntersect16(valid, m.top, &ctx, &rh);
  for (int i = 0; i < n; ++i) {
    found[i] = rh.hit.geomID[i] != RTC_INVALID_GEOMETRY_ID;
    if (found[i])
      FillHit(m.mesh, m.part_triangles, m.xfm, m.nrm, rh.hit.instID[0][i], rh.hit.primID[i],
              rh.hit.u[i], rh.hit.v[i], rh.ray.tfar[i], dir[i], &hits[i]);
  }
}

void RenderScene::OccludedPacket(int n, const bool* active, const Eigen::Vector3f* org,
                                 const Eigen::Vector3f* dir, float tnear, float tfar,
                                 bool* occluded) const {
  VA_CHECK(n >= 0 && n <= kPacket);
  RTCIntersectContext ctx;
  rtcInitIntersectContext(&ctx);
  alignas(64) RTCRay16 r;
  alignas(64) int valid[16];
  for (int i = 0; i < 16; ++i) {
    const int k = i < n ? i : 0;
    valid[i] = (i < n && active[i]) ? -1 : 0;
    r.org_x[i] = org[k].x();
    r.org_y[i] = org[k].y();
    r.org_z[i] = org[k].z();
    r.dir_x[i] = dir[k].x();
    r.dir_y[i] = dir[k].y();
    r.dir_z[i] = dir[k].z();
    r.tnear[i] = tnear;
    r.tfar[i] = tfar;
    r.time[i] = 0;
    r.mask[i] = 0xFFFFFFFFu;
    r.id[i] = i;
    r.flags[i] = 0;
  }
  rtcOccluded16(valid, impl_->top, &ctx, &r);
  for (int i = 0; i < n; ++i)
    if (active[i]) occluded[i] = r.tfar[i] < 0;
}

bool RenderScene::Occluded(const Eigen::Vector3f& org, const Eigen::Vector3f& dir, float tnear,
                           float tfar) const {
  RTCIntersectContext ctx;
  rtcInitIntersectContext(&ctx);
  RTCRay r;
  InitRay(r, org, dir, tnear, tfar);
  rtcOccluded1(impl_->top, &ctx, &r);
  return r.tfar < 0;  // Embree sets tfar = -inf on a hit
}

}  // namespace viewaug
