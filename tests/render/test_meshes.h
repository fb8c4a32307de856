// Meshes built in code for the renderer's analytic tests.
#pragma once

#include <cmath>

#include "augment/mesh/mesh.h"

namespace viewaug::testing {

// UV sphere of radius r about c: (lat+1) x lon vertex grid with exact radial normals.
inline Mesh MakeSphere(const Eigen::Vector3f& c, float r, int lat, int lon, int material = 0) {
  Mesh m;
  m.source = "test-sphere";
  for (int i = 0; i <= lat; ++i) {
    const double th = M_PI * i / lat;
    for (int j = 0; j < lon; ++j) {
      const double ph = 2 * M_PI * j / lon;
      const Eigen::Vector3f n(std::sin(th) * std::cos(ph), std::sin(th) * std::sin(ph), std::cos(th));
      m.positions.push_back(c + r * n);
      m.normals.push_back(n);
      m.uvs.emplace_back(static_cast<float>(j) / lon, 1.0f - static_cast<float>(i) / lat);
    }
  }
  auto id = [&](int i, int j) { return i * lon + (j % lon); };
  for (int i = 0; i < lat; ++i)
    for (int j = 0; j < lon; ++j) {
      // counterclockwise seen from outside
      if (i > 0) m.triangles.emplace_back(id(i, j), id(i + 1, j), id(i, j + 1));
      if (i < lat - 1) m.triangles.emplace_back(id(i, j + 1), id(i + 1, j), id(i + 1, j + 1));
    }
  m.material_ids.assign(m.triangles.size(), material);
  m.materials.resize(material + 1);
  return m;
}

// Appends an axis-aligned box [lo, hi] with flat face normals (outward) to m, part `part`.
inline void AddBox(Mesh* m, const Eigen::Vector3f& lo, const Eigen::Vector3f& hi, int material = 0,
                   int part = -1) {
  for (int axis = 0; axis < 3; ++axis)
    for (int side = 0; side < 2; ++side) {
      Eigen::Vector3f n = Eigen::Vector3f::Zero();
      n[axis] = side ? 1.0f : -1.0f;
      const int a1 = (axis + 1) % 3, a2 = (axis + 2) % 3;
      const int base = static_cast<int>(m->positions.size());
      for (int k = 0; k < 4; ++k) {
        Eigen::Vector3f p;
        p[axis] = side ? hi[axis] : lo[axis];
        p[a1] = (k == 1 || k == 2) ? hi[a1] : lo[a1];
        p[a2] = (k >= 2) ? hi[a2] : lo[a2];
        m->positions.push_back(p);
        m->normals.push_back(n);
        m->uvs.emplace_back(0.f, 0.f);
      }
      // (a1, a2) ordering gives normal +axis for counterclockwise (0,1,2),(0,2,3).
      if (side)
        m->triangles.emplace_back(base, base + 1, base + 2), m->triangles.emplace_back(base, base + 2, base + 3);
      else
        m->triangles.emplace_back(base, base + 2, base + 1), m->triangles.emplace_back(base, base + 3, base + 2);
      for (int k = 0; k < 2; ++k) {
        m->material_ids.push_back(material);
        if (part >= 0) m->part_ids.push_back(part);
      }
    }
  if (static_cast<int>(m->materials.size()) <= material) m->materials.resize(material + 1);
}

// A quad with corners a, b, c, d (counterclockwise from the front), normal n.
inline void AddQuad(Mesh* m, const Eigen::Vector3f& a, const Eigen::Vector3f& b, const Eigen::Vector3f& c,
                    const Eigen::Vector3f& d, int material = 0, int part = -1) {
  const Eigen::Vector3f n = (b - a).cross(c - a).normalized();
  const int base = static_cast<int>(m->positions.size());
  for (const auto& p : {a, b, c, d}) {
    m->positions.push_back(p);
    m->normals.push_back(n);
    m->uvs.emplace_back(0.f, 0.f);
  }
  m->triangles.emplace_back(base, base + 1, base + 2);
  m->triangles.emplace_back(base, base + 2, base + 3);
  for (int k = 0; k < 2; ++k) {
    m->material_ids.push_back(material);
    if (part >= 0) m->part_ids.push_back(part);
  }
  if (static_cast<int>(m->materials.size()) <= material) m->materials.resize(material + 1);
}

inline Mesh MakeBox(const Eigen::Vector3f& lo, const Eigen::Vector3f& hi) {
  Mesh m;
  m.source = "test-box";
  AddBox(&m, lo, hi);
  return m;
}

}  // namespace viewaug::testing
