// An Embree 3 ray-tracing scene built once from a Mesh and shared read-only by concurrent
// renders (gbuffer.h). Each part (Mesh::part_ids; the whole mesh when there are none) is one
// Embree geometry in its own BVH, placed in a top-level scene by an instance whose transform is
//   world = model * diag(scale) * part[j] * p_object,
// so alignment can move parts independently (Sec. 4.2.3 per-part model matrices M_j) by
// SetTransforms, which only rebuilds the small top-level BVH over the instances.
// The Embree device is created once per process with one error callback that logs the error;
// the scene then throws LogicError from the call that raised it.
#pragma once

#include <functional>
#include <memory>
#include <string>
#include <vector>

#include <Eigen/Core>

#include "augment/mesh/mesh.h"

namespace viewaug {

struct SceneTransforms {
  Eigen::Matrix4d model = Eigen::Matrix4d::Identity();  // affine model matrix
  Eigen::Vector3d scale{1.0, 1.0, 1.0};                 // non-uniform scale, > 0
  // Per part id (size RenderScene::num_parts()), or empty for identity on every part.
  std::vector<Eigen::Matrix4d> parts;
  // Empty string if valid, else the reason.
  bool Check(int num_parts, std::string* why) const;
};

struct SceneOptions {
  // BVH build quality: 0 low, 1 medium (default), 2 high. Measured on the 55k-triangle
  // fordFocus (benchmarks/render_bench.cc, process CPU ms): build 4.9 / 16.6 / 95; a 512^2
  // G-buffer then costs 17.8 / 17.1 / 17.0. Medium repays its extra build after ~15 renders
  // (alignment renders thousands per scene); high never does.
  int build_quality = 1;
  bool Check(std::string* why) const;
};

// The first surface hit by a ray (world space).
struct SurfaceHit {
  float t = 0;              // ray parameter (distance along the unit direction)
  int triangle = -1;        // index into mesh().triangles
  int part = -1;            // part id (0 when the mesh has no parts)
  Eigen::Vector3f position;  // interpolated on the triangle, transformed to world
  Eigen::Vector3f geometric_normal;  // unit, world, counterclockwise front (not flipped)
  Eigen::Vector3f shading_normal;    // unit, world, interpolated vertex normals (not flipped)
  Eigen::Vector2f uv{0, 0};           // interpolated texture coordinates (0 without uvs)
};

class RenderScene {
 public:
  // Copies the mesh (textures are shared cv::Mat headers). Requires mesh.Validate() to pass
  // (throws its InputError otherwise).
  explicit RenderScene(Mesh mesh, const SceneOptions& options = {});
  ~RenderScene();
  RenderScene(const RenderScene&) = delete;
  RenderScene& operator=(const RenderScene&) = delete;

  const Mesh& mesh() const;
  int num_parts() const;
  // Replaces the instance transforms (cheap: no per-part BVH rebuild). Not safe concurrently
  // with renders of this scene. Throws LogicError if !t.Check(num_parts()).
  void SetTransforms(const SceneTransforms& t);
  const SceneTransforms& transforms() const;
  // Bounds of the transformed mesh vertices (world).
  BoundingBox WorldBounds() const;
  // Bounds of part `part`'s transformed vertices (world); min > max (infinite) for a part
  // without vertices. Requires 0 <= part < num_parts().
  BoundingBox PartWorldBounds(int part) const;

  // Calls f(a, b, c) with the world-space vertices (its part's transform applied) of every
  // triangle, part by part. Thread-safe.
  void ForEachWorldTriangle(
      const std::function<void(const Eigen::Vector3f&, const Eigen::Vector3f&, const Eigen::Vector3f&)>& f) const;
  int num_triangles() const;
  // Closest hit along org + t dir, t in (tnear, tfar). dir must be unit. Thread-safe.
  bool Intersect(const Eigen::Vector3f& org, const Eigen::Vector3f& dir, float tnear, float tfar,
                 SurfaceHit* hit) const;
  // Whether anything is hit in (tnear, tfar). Thread-safe.
  bool Occluded(const Eigen::Vector3f& org, const Eigen::Vector3f& dir, float tnear,
                float tfar) const;
  // Packet versions (Embree rtcIntersect16 / rtcOccluded16) for n <= kPacket rays; `coherent`
  // hints that the rays are neighbouring camera rays. Same results as the single-ray calls.
  static constexpr int kPacket = 16;
  void IntersectPacket(int n, const Eigen::Vector3f* org, const Eigen::Vector3f* dir, float tnear,
                       float tfar, bool coherent, SurfaceHit* hits, bool* found) const;
  // occluded[i] for rays with active[i]; inactive rays are skipped (occluded[i] untouched).
  void OccludedPacket(int n, const bool* active, const Eigen::Vector3f* org,
                      const Eigen::Vector3f* dir, float tnear, float tfar, bool* occluded) const;

 private:
  struct Impl;
  std::unique_ptr<Impl> impl_;
};

}  // namespace viewaug
