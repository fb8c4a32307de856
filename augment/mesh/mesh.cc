#include "augment/mesh/mesh.h"

#include <cmath>
#include <limits>

#include <Eigen/Geometry>

#include "core/error.h"

namespace viewaug {

namespace {

bool Finite(const Eigen::Vector3f& v) { return std::isfinite(v.x()) && std::isfinite(v.y()) && std::isfinite(v.z()); }

std::string Source(const Mesh& m) { return m.source.empty() ? std::string("<mesh>") : m.source; }

}  // namespace

BoundingBox Mesh::Bounds() const {
  BoundingBox b;
  if (positions.empty()) return b;
  b.min = Eigen::Vector3f::Constant(std::numeric_limits<float>::infinity());
  b.max = -b.min;
  // Bounds of the referenced vertices only: unreferenced ones (left over by importers) must
  // not shift the normalisation.
  if (triangles.empty()) {
    for (const auto& p : positions) {
      b.min = b.min.cwiseMin(p);
      b.max = b.max.cwiseMax(p);
    }
    return b;
  }
  const int n = static_cast<int>(positions.size());
  for (const auto& t : triangles) {
    for (int k = 0; k < 3; ++k) {
      if (t[k] < 0 || t[k] >= n) continue;
      b.min = b.min.cwiseMin(positions[t[k]]);
      b.max = b.max.cwiseMax(positions[t[k]]);
    }
  }
  if (!(b.min.array() <= b.max.array()).all()) return BoundingBox{};
  return b;
}

void Mesh::Validate() const {
  const std::string src = Source(*this);
  if (triangles.empty()) throw InputError(Str(src, ": mesh has no triangles"));
  if (positions.empty()) throw InputError(Str(src, ": mesh has no vertices"));
  const size_t nv = positions.size();
  if (normals.size() != nv)
    throw InputError(Str(src, ": ", normals.size(), " normals for ", nv, " vertices"));
  if (!uvs.empty() && uvs.size() != nv)
    throw InputError(Str(src, ": ", uvs.size(), " texture coordinates for ", nv, " vertices"));
  if (material_ids.size() != triangles.size())
    throw InputError(Str(src, ": ", material_ids.size(), " material ids for ", triangles.size(), " triangles"));
  if (!part_ids.empty() && part_ids.size() != triangles.size())
    throw InputError(Str(src, ": ", part_ids.size(), " part ids for ", triangles.size(), " triangles"));
  if (materials.empty()) throw InputError(Str(src, ": mesh has no materials"));
  for (size_t i = 0; i < nv; ++i) {
    if (!Finite(positions[i]))
      throw InputError(Str(src, ": vertex ", i, " is not finite (", positions[i].transpose(), ")"));
    if (!Finite(normals[i])) throw InputError(Str(src, ": normal ", i, " is not finite"));
  }
  for (size_t i = 0; i < uvs.size(); ++i) {
    if (!std::isfinite(uvs[i].x()) || !std::isfinite(uvs[i].y()))
      throw InputError(Str(src, ": texture coordinate ", i, " is not finite"));
  }
  const int n = static_cast<int>(nv);
  const int nm = static_cast<int>(materials.size());
  for (size_t i = 0; i < triangles.size(); ++i) {
    const auto& t = triangles[i];
    for (int k = 0; k < 3; ++k) {
      if (t[k] < 0 || t[k] >= n)
        throw InputError(Str(src, ": triangle ", i, " refers to vertex ", t[k], " of ", n));
    }
    if (material_ids[i] < 0 || material_ids[i] >= nm)
      throw InputError(Str(src, ": triangle ", i, " has material id ", material_ids[i], " of ", nm));
  }
  if (!part_ids.empty()) {
    for (size_t i = 0; i < part_ids.size(); ++i) {
      if (part_ids[i] < 0) throw InputError(Str(src, ": triangle ", i, " has part id ", part_ids[i]));
    }
  }
  const int nt = static_cast<int>(textures.size());
  for (const auto& m : materials) {
    if (m.texture < -1 || m.texture >= nt)
      throw InputError(Str(src, ": material '", m.name, "' refers to texture ", m.texture, " of ", nt));
    if (!Finite(m.kd) || !Finite(m.ks) || !std::isfinite(m.ns) || m.ns < 0 || !std::isfinite(m.opacity) ||
        m.opacity < 0 || m.opacity > 1)
      throw InputError(Str(src, ": material '", m.name, "' has invalid Kd/Ks/Ns/d"));
  }
  for (const auto& t : textures) {
    if (t.image.empty() || t.image.type() != CV_32FC3)
      throw InputError(Str(src, ": texture '", t.name, "' is empty or not CV_32FC3"));
  }
}

void Mesh::ComputeVertexNormals() {
  std::vector<Eigen::Vector3f> acc(positions.size(), Eigen::Vector3f::Zero());
  for (const auto& t : triangles) {
    // The unnormalised cross product is twice the area times the unit normal: area weighting.
    const Eigen::Vector3f n = (positions[t[1]] - positions[t[0]]).cross(positions[t[2]] - positions[t[0]]);
    if (!Finite(n)) continue;
    for (int k = 0; k < 3; ++k) acc[t[k]] += n;
  }
  normals.resize(positions.size());
  for (size_t i = 0; i < acc.size(); ++i) {
    const float len = acc[i].norm();
    // A vertex with no (non-degenerate) triangle gets an arbitrary unit normal so that the
    // contract "unit length" holds.
    normals[i] = len > 0 && std::isfinite(len) ? Eigen::Vector3f(acc[i] / len) : Eigen::Vector3f::UnitZ();
  }
}

void Mesh::Stretch(const Eigen::Vector3f& s) {
  VA_CHECK((s.array() > 0).all() && Finite(s), "stretch factors must be positive, got ", s.transpose());
  const Eigen::Vector3f inv = s.cwiseInverse();
  for (auto& p : positions) p = p.cwiseProduct(s);
  for (auto& n : normals) {
    const Eigen::Vector3f m = n.cwiseProduct(inv);
    const float len = m.norm();
    if (len > 0) n = m / len;
  }
}

void Mesh::Rotate(const Eigen::Matrix3f& r) {
  VA_CHECK((r * r.transpose() - Eigen::Matrix3f::Identity()).cwiseAbs().maxCoeff() < 1e-3f &&
               r.determinant() > 0,
           "Rotate needs a rotation matrix");
  for (auto& p : positions) p = r * p;
  for (auto& n : normals) n = (r * n).normalized();
}

double Mesh::SurfaceArea() const {
  double a = 0;
  for (const auto& t : triangles)
    a += 0.5 * (positions[t[1]] - positions[t[0]]).cross(positions[t[2]] - positions[t[0]]).cast<double>().norm();
  return a;
}

Normalization NormalizeViewbench(Mesh* mesh) {
  VA_CHECK(mesh != nullptr);
  const std::string src = Source(*mesh);
  if (mesh->triangles.empty()) throw InputError(Str(src, ": cannot normalise a mesh without triangles"));
  Normalization n;
  n.before = mesh->Bounds();
  const Eigen::Vector3f size = n.before.Size();
  const float longest = size.maxCoeff();
  if (!std::isfinite(longest) || !(longest > 0))
    throw InputError(Str(src, ": degenerate mesh, its bounding box has size ", size.transpose()));
  n.scale = 1.0f / longest;
  const Eigen::Vector3f c = n.before.Center();
  n.offset = Eigen::Vector3f(c.x(), c.y(), n.before.min.z());
  for (auto& p : mesh->positions) p = (p - n.offset) * n.scale;
  return n;
}

}  // namespace viewaug
