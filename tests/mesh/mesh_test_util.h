// Helpers for the mesh tests: temporary folders and small synthetic meshes.
#pragma once

#include <unistd.h>

#include <filesystem>
#include <fstream>
#include <string>

#include "augment/mesh/mesh.h"
#include "tests/testing/testutil.h"

namespace viewaug::testing_mesh {

namespace fs = std::filesystem;

// A fresh folder under the system temp dir, removed when the object dies.
using testutil::TempDir;

// An axis-aligned box [lo, hi] as 12 triangles (counterclockwise seen from outside) with its
// own 8 vertices (or 24 when split_faces: one copy per face, as OBJ importers produce).
inline void AddBox(Mesh* m, const Eigen::Vector3f& lo, const Eigen::Vector3f& hi, int material,
                   bool split_faces = false) {
  // Faces as corner indices (bit 0 = x, bit 1 = y, bit 2 = z), counterclockwise from outside.
  static const int kFaces[6][4] = {{0, 2, 3, 1}, {4, 5, 7, 6}, {0, 1, 5, 4},
                                   {2, 6, 7, 3}, {0, 4, 6, 2}, {1, 3, 7, 5}};
  auto corner = [&](int c) {
    return Eigen::Vector3f(c & 1 ? hi.x() : lo.x(), c & 2 ? hi.y() : lo.y(), c & 4 ? hi.z() : lo.z());
  };
  const int base = static_cast<int>(m->positions.size());
  if (!split_faces) {
    for (int c = 0; c < 8; ++c) m->positions.push_back(corner(c));
  }
  for (int f = 0; f < 6; ++f) {
    int idx[4];
    for (int k = 0; k < 4; ++k) {
      if (split_faces) {
        idx[k] = static_cast<int>(m->positions.size());
        m->positions.push_back(corner(kFaces[f][k]));
      } else {
        idx[k] = base + kFaces[f][k];
      }
    }
    m->triangles.emplace_back(idx[0], idx[1], idx[2]);
    m->triangles.emplace_back(idx[0], idx[2], idx[3]);
    m->material_ids.push_back(material);
    m->material_ids.push_back(material);
  }
  while (static_cast<int>(m->materials.size()) <= material) m->materials.push_back(Material{});
}

}  // namespace viewaug::testing_mesh
