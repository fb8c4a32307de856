// Part segmentation of a mesh (Rematas et al. 2016, Sec. 4.1 "Part segmentation"): connected
// components by triangle connectivity and material index, then the part with the smallest
// surface area is merged into a neighbour part until K parts remain. The parts are what
// part-based alignment (Sec. 4.2.3) moves independently.
#pragma once

#include <string>
#include <vector>

#include <Eigen/Core>

#include "augment/mesh/mesh.h"

namespace viewaug {

struct PartOptions {
  // K: the number of parts to keep (the paper's "class-specific number, typically eight"). >= 1.
  int num_parts = 8;
  // Vertices closer than weld_epsilon * (bounding-box diagonal) are one vertex for
  // connectivity: OBJ importers split a position into several vertices when its normals or
  // texture coordinates differ, which must not cut the surface into pieces. In [0, 0.1].
  float weld_epsilon = 1e-5f;

  bool Check(std::string* why) const;
};

struct PartInfo {
  int num_triangles = 0;
  double area = 0;              // surface area in the mesh's units
  BoundingBox bounds;           // of its triangles' vertices
  std::vector<int> materials;   // material ids of its triangles, sorted, unique
};

struct PartSegmentation {
  int num_components = 0;       // connected (triangle + material) components before merging
  std::vector<PartInfo> parts;  // indexed by part id
};

// Maps each position to a welded id: positions within `epsilon` (absolute) of an earlier
// vertex get that vertex's id (ids numbered 0.. in order of first appearance). Deterministic.
// With epsilon = 0 only identical positions weld.
std::vector<int> WeldVertices(const std::vector<Eigen::Vector3f>& positions, float epsilon);

// Writes mesh->part_ids (one per triangle, values 0..P-1 where P = min(K, components)),
// numbered in order of each part's first triangle. Two triangles start in the same component
// when they share a welded vertex and have the same material id. Merging: the part with the
// smallest area (ties: lowest id) joins the neighbour (a part sharing a welded vertex) with
// which it shares the most welded vertices (ties: the smaller neighbour, then the lowest id);
// a part without neighbours joins the part whose bounding box is closest (ties: closest
// centroid, then lowest id). Deterministic; O(T log T) for T triangles plus the merge loop.
// Requires: mesh->Validate() passes.
PartSegmentation SegmentParts(Mesh* mesh, const PartOptions& options = {});

// Statistics of an existing segmentation (mesh.part_ids non-empty).
std::vector<PartInfo> DescribeParts(const Mesh& mesh);

}  // namespace viewaug
