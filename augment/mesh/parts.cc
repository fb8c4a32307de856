#include "augment/mesh/parts.h"

#include <algorithm>
#include <cmath>
#include <limits>
#include <map>
#include <numeric>
#include <set>
#include <unordered_map>

#include <Eigen/Geometry>

#include "core/error.h"

namespace viewaug {

bool PartOptions::Check(std::string* why) const {
  if (num_parts < 1) {
    if (why) *why = Str("PartOptions.num_parts = ", num_parts, " must be >= 1");
    return false;
  }
  if (!(weld_epsilon >= 0 && weld_epsilon <= 0.1f)) {
    if (why) *why = Str("PartOptions.weld_epsilon = ", weld_epsilon, " is outside [0, 0.1]");
    return false;
  }
  return true;
}

namespace {

struct CellKey {
  int64_t x, y, z;
  bool operator==(const CellKey& o) const { return x == o.x && y == o.y && z == o.z; }
};
struct CellHash {
  size_t operator()(const CellKey& k) const {
    uint64_t h = static_cast<uint64_t>(k.x) * 0x9E3779B97F4A7C15ull;
    h ^= static_cast<uint64_t>(k.y) * 0xC2B2AE3D27D4EB4Full + (h << 6) + (h >> 2);
    h ^= static_cast<uint64_t>(k.z) * 0x165667B19E3779F9ull + (h << 6) + (h >> 2);
    return static_cast<size_t>(h);
  }
};

int Find(std::vector<int>& parent, int x) {
  while (parent[x] != x) {
    parent[x] = parent[parent[x]];
    x = parent[x];
  }
  return x;
}

void Unite(std::vector<int>& parent, int a, int b) {
  a = Find(parent, a);
  b = Find(parent, b);
  if (a == b) return;
  // The smaller index is the root: labels do not depend on the order of unions.
  if (a < b) parent[b] = a;
  else parent[a] = b;
}

double BoxDistance(const BoundingBox& a, const BoundingBox& b) {
  const Eigen::Vector3f gap = (a.min - b.max).cwiseMax(b.min - a.max).cwiseMax(0.0f);
  return gap.cast<double>().norm();
}

BoundingBox Union(const BoundingBox& a, const BoundingBox& b) {
  BoundingBox u;
  u.min = a.min.cwiseMin(b.min);
  u.max = a.max.cwiseMax(b.max);
  return u;
}

}  // namespace

std::vector<int> WeldVertices(const std::vector<Eigen::Vector3f>& positions, float epsilon) {
  std::vector<int> ids(positions.size(), -1);
  int next = 0;
  if (!(epsilon > 0)) {
    struct ExactHash {
      size_t operator()(const Eigen::Vector3f& p) const {
        size_t h = 0;
        for (int k = 0; k < 3; ++k) h = h * 1000003u ^ std::hash<float>()(p[k] == 0 ? 0.0f : p[k]);
        return h;
      }
    };
    struct ExactEq {
      bool operator()(const Eigen::Vector3f& a, const Eigen::Vector3f& b) const { return a == b; }
    };
    std::unordered_map<Eigen::Vector3f, int, ExactHash, ExactEq> seen;
    seen.reserve(positions.size());
    for (size_t i = 0; i < positions.size(); ++i) {
      auto [it, inserted] = seen.emplace(positions[i], next);
      if (inserted) ++next;
      ids[i] = it->second;
    }
    return ids;
  }
  // Grid of cell size epsilon: a vertex within epsilon of another lies in one of the 27
  // cells around it. Each cell stores the representatives (first vertices of their ids).
  std::unordered_map<CellKey, std::vector<int>, CellHash> grid;
  grid.reserve(positions.size());
  const double inv = 1.0 / epsilon;
  const float eps2 = epsilon * epsilon;
  for (size_t i = 0; i < positions.size(); ++i) {
    const Eigen::Vector3f& p = positions[i];
    const CellKey c{static_cast<int64_t>(std::floor(p.x() * inv)), static_cast<int64_t>(std::floor(p.y() * inv)),
                    static_cast<int64_t>(std::floor(p.z() * inv))};
    int best = -1;
    float best_d2 = std::numeric_limits<float>::infinity();
    for (int dx = -1; dx <= 1; ++dx)
      for (int dy = -1; dy <= 1; ++dy)
        for (int dz = -1; dz <= 1; ++dz) {
          auto it = grid.find(CellKey{c.x + dx, c.y + dy, c.z + dz});
          if (it == grid.end()) continue;
          for (int r : it->second) {
            const float d2 = (positions[r] - p).squaredNorm();
            // Nearest representative; ties to the earliest (lowest id).
            if (d2 <= eps2 && (d2 < best_d2 || (d2 == best_d2 && ids[r] < ids[best]))) {
              best = r;
              best_d2 = d2;
            }
          }
        }
    if (best >= 0) {
      ids[i] = ids[best];
    } else {
      ids[i] = next++;
      grid[c].push_back(static_cast<int>(i));
    }
  }
  return ids;
}

std::vector<PartInfo> DescribeParts(const Mesh& mesh) {
  VA_CHECK(mesh.part_ids.size() == mesh.triangles.size(), "mesh has no part segmentation");
  int np = 0;
  for (int p : mesh.part_ids) np = std::max(np, p + 1);
  std::vector<PartInfo> parts(np);
  std::vector<bool> seen(np, false);
  for (size_t t = 0; t < mesh.triangles.size(); ++t) {
    PartInfo& info = parts[mesh.part_ids[t]];
    const auto& tri = mesh.triangles[t];
    const Eigen::Vector3f& a = mesh.positions[tri[0]];
    const Eigen::Vector3f& b = mesh.positions[tri[1]];
    const Eigen::Vector3f& c = mesh.positions[tri[2]];
    info.area += 0.5 * (b - a).cross(c - a).cast<double>().norm();
    ++info.num_triangles;
    BoundingBox tb;
    tb.min = a.cwiseMin(b).cwiseMin(c);
    tb.max = a.cwiseMax(b).cwiseMax(c);
    info.bounds = seen[mesh.part_ids[t]] ? Union(info.bounds, tb) : tb;
    seen[mesh.part_ids[t]] = true;
    info.materials.push_back(mesh.material_ids[t]);
  }
  for (auto& p : parts) {
    std::sort(p.materials.begin(), p.materials.end());
    p.materials.erase(std::unique(p.materials.begin(), p.materials.end()), p.materials.end());
  }
  return parts;
}

PartSegmentation SegmentParts(Mesh* mesh, const PartOptions& options) {
  VA_CHECK(mesh != nullptr);
  std::string why;
  if (!options.Check(&why)) throw InputError(Str(mesh->source, ": ", why));
  const int nt = static_cast<int>(mesh->triangles.size());
  VA_CHECK(nt > 0 && mesh->material_ids.size() == mesh->triangles.size(), "SegmentParts needs a valid mesh");

  // 1. Weld positions, then list the triangles around each welded vertex (CSR).
  const BoundingBox box = mesh->Bounds();
  const float diagonal = box.Size().norm();
  const std::vector<int> weld = WeldVertices(mesh->positions, options.weld_epsilon * diagonal);
  int nw = 0;
  for (int w : weld) nw = std::max(nw, w + 1);
  std::vector<int> start(nw + 1, 0);
  for (const auto& t : mesh->triangles)
    for (int k = 0; k < 3; ++k) ++start[weld[t[k]] + 1];
  std::partial_sum(start.begin(), start.end(), start.begin());
  std::vector<int> incident(start.back());
  {
    std::vector<int> fill(start.begin(), start.end() - 1);
    for (int i = 0; i < nt; ++i)
      for (int k = 0; k < 3; ++k) incident[fill[weld[mesh->triangles[i][k]]]++] = i;
  }

  // 2. Components: triangles sharing a welded vertex with the same material.
  std::vector<int> parent(nt);
  std::iota(parent.begin(), parent.end(), 0);
  std::vector<std::pair<int, int>> first_of_material;  // (material, triangle) at one vertex
  for (int w = 0; w < nw; ++w) {
    first_of_material.clear();
    for (int j = start[w]; j < start[w + 1]; ++j) {
      const int t = incident[j];
      const int m = mesh->material_ids[t];
      auto it = std::find_if(first_of_material.begin(), first_of_material.end(),
                             [m](const auto& e) { return e.first == m; });
      if (it == first_of_material.end()) first_of_material.emplace_back(m, t);
      else Unite(parent, it->second, t);
    }
  }
  std::vector<int> label(nt, -1);
  int nc = 0;
  {
    std::vector<int> root_label(nt, -1);
    for (int i = 0; i < nt; ++i) {
      const int r = Find(parent, i);
      if (root_label[r] < 0) root_label[r] = nc++;
      label[i] = root_label[r];
    }
  }

  // 3. Part statistics and adjacency (number of shared welded vertices).
  struct Part {
    double area = 0;
    BoundingBox bounds;
    Eigen::Vector3d weighted_centroid = Eigen::Vector3d::Zero();  // sum of area * centroid
    bool has_bounds = false;
    std::map<int, int> neighbours;  // part -> shared welded vertices
  };
  std::vector<Part> parts(nc);
  for (int i = 0; i < nt; ++i) {
    Part& p = parts[label[i]];
    const auto& tri = mesh->triangles[i];
    const Eigen::Vector3f& a = mesh->positions[tri[0]];
    const Eigen::Vector3f& b = mesh->positions[tri[1]];
    const Eigen::Vector3f& c = mesh->positions[tri[2]];
    const double area = 0.5 * (b - a).cross(c - a).cast<double>().norm();
    p.area += area;
    p.weighted_centroid += area * (a + b + c).cast<double>() / 3.0;
    BoundingBox tb;
    tb.min = a.cwiseMin(b).cwiseMin(c);
    tb.max = a.cwiseMax(b).cwiseMax(c);
    p.bounds = p.has_bounds ? Union(p.bounds, tb) : tb;
    p.has_bounds = true;
  }
  std::vector<int> touching;
  for (int w = 0; w < nw; ++w) {
    touching.clear();
    for (int j = start[w]; j < start[w + 1]; ++j) touching.push_back(label[incident[j]]);
    std::sort(touching.begin(), touching.end());
    touching.erase(std::unique(touching.begin(), touching.end()), touching.end());
    for (size_t a = 0; a < touching.size(); ++a)
      for (size_t b = a + 1; b < touching.size(); ++b) {
        ++parts[touching[a]].neighbours[touching[b]];
        ++parts[touching[b]].neighbours[touching[a]];
      }
  }
  auto centroid = [&](int i) {
    const Part& p = parts[i];
    if (p.area > 0) return Eigen::Vector3d(p.weighted_centroid / p.area);
    return Eigen::Vector3d(p.bounds.Center().cast<double>());
  };

  // 4. Merge the smallest part into a neighbour until K parts remain.
  std::vector<int> merged_into(nc, -1);
  std::set<std::pair<double, int>> by_area;
  for (int i = 0; i < nc; ++i) by_area.emplace(parts[i].area, i);
  while (static_cast<int>(by_area.size()) > options.num_parts) {
    const int p = by_area.begin()->second;
    by_area.erase(by_area.begin());
    Part& small = parts[p];
    int q = -1;
    if (!small.neighbours.empty()) {
      int best_shared = -1;
      for (const auto& [r, shared] : small.neighbours) {
        if (shared > best_shared || (shared == best_shared && parts[r].area < parts[q].area)) {
          q = r;
          best_shared = shared;
        }
      }
    } else {
      double best_box = std::numeric_limits<double>::infinity(), best_c = best_box;
      const Eigen::Vector3d cp = centroid(p);
      for (const auto& [area, r] : by_area) {
        (void)area;
        const double d = BoxDistance(small.bounds, parts[r].bounds);
        const double dc = (centroid(r) - cp).norm();
        if (d < best_box || (d == best_box && (dc < best_c || (dc == best_c && r < q)))) {
          q = r;
          best_box = d;
          best_c = dc;
        }
      }
    }
    VA_CHECK(q >= 0 && q != p);
    Part& big = parts[q];
    by_area.erase({big.area, q});
    big.area += small.area;
    big.weighted_centroid += small.weighted_centroid;
    big.bounds = Union(big.bounds, small.bounds);
    // Shared-vertex counts add up (an upper bound when a vertex touches p, q and r).
    for (const auto& [r, shared] : small.neighbours) {
      if (r == q) continue;
      parts[r].neighbours.erase(p);
      parts[r].neighbours[q] += shared;
      big.neighbours[r] += shared;
    }
    big.neighbours.erase(p);
    small.neighbours.clear();
    merged_into[p] = q;
    by_area.emplace(big.area, q);
  }

  // 5. Final labels, renumbered by first triangle.
  auto final_part = [&](int c) {
    while (merged_into[c] >= 0) c = merged_into[c];
    return c;
  };
  std::vector<int> number(nc, -1);
  int np = 0;
  mesh->part_ids.assign(nt, -1);
  for (int i = 0; i < nt; ++i) {
    const int f = final_part(label[i]);
    if (number[f] < 0) number[f] = np++;
    mesh->part_ids[i] = number[f];
  }
  PartSegmentation seg;
  seg.num_components = nc;
  seg.parts = DescribeParts(*mesh);
  return seg;
}

}  // namespace viewaug
