// Mesh basics: bounds, validation messages, normals, stretch, viewbench normalisation, axes.
#include <cmath>

#include <Eigen/Geometry>
#include <gtest/gtest.h>

#include "augment/mesh/import.h"
#include "augment/mesh/mesh.h"
#include "core/error.h"
#include "tests/mesh/mesh_test_util.h"

namespace viewaug {
namespace {

using testing_mesh::AddBox;

Mesh Box(const Eigen::Vector3f& lo, const Eigen::Vector3f& hi) {
  Mesh m;
  m.source = "box.obj";
  AddBox(&m, lo, hi, 0);
  m.ComputeVertexNormals();
  return m;
}

// Expects Validate() to throw an InputError whose message starts with the source and contains `what`.
void ExpectInvalid(const Mesh& m, const std::string& what) {
  try {
    m.Validate();
    FAIL() << "Validate accepted a mesh with: " << what;
  } catch (const InputError& e) {
    const std::string msg = e.what();
    EXPECT_EQ(msg.rfind(m.source + ": ", 0), 0u) << msg;
    EXPECT_NE(msg.find(what), std::string::npos) << msg;
  }
}

TEST(Mesh, BoundsOfReferencedVertices) {
  Mesh m = Box({1, 2, 3}, {2, 4, 7});
  m.positions.push_back({100, 100, 100});  // unreferenced: ignored
  m.normals.push_back({0, 0, 1});
  const BoundingBox b = m.Bounds();
  EXPECT_EQ(b.min, Eigen::Vector3f(1, 2, 3));
  EXPECT_EQ(b.max, Eigen::Vector3f(2, 4, 7));
  EXPECT_EQ(b.Size(), Eigen::Vector3f(1, 2, 4));
  EXPECT_EQ(b.Center(), Eigen::Vector3f(1.5f, 3, 5));
  EXPECT_NEAR(m.SurfaceArea(), 2 * (1 * 2 + 2 * 4 + 1 * 4), 1e-9);
}

TEST(Mesh, ValidateAcceptsAGoodMesh) { EXPECT_NO_THROW(Box({0, 0, 0}, {1, 1, 1}).Validate()); }

TEST(Mesh, ValidateRejectsBadMeshes) {
  const Mesh good = Box({0, 0, 0}, {1, 1, 1});
  {
    Mesh m = good;
    m.triangles.clear();
    m.material_ids.clear();
    ExpectInvalid(m, "no triangles");
  }
  {
    Mesh m = good;
    m.positions[3].y() = std::nanf("");
    ExpectInvalid(m, "vertex 3 is not finite");
  }
  {
    Mesh m = good;
    m.positions[5].x() = INFINITY;
    ExpectInvalid(m, "vertex 5 is not finite");
  }
  {
    Mesh m = good;
    m.triangles[4][1] = 8;
    ExpectInvalid(m, "triangle 4 refers to vertex 8 of 8");
  }
  {
    Mesh m = good;
    m.triangles[0][0] = -1;
    ExpectInvalid(m, "triangle 0 refers to vertex -1");
  }
  {
    Mesh m = good;
    m.material_ids[2] = 1;
    ExpectInvalid(m, "triangle 2 has material id 1 of 1");
  }
  {
    Mesh m = good;
    m.material_ids.pop_back();
    ExpectInvalid(m, "11 material ids for 12 triangles");
  }
  {
    Mesh m = good;
    m.normals.pop_back();
    ExpectInvalid(m, "7 normals for 8 vertices");
  }
  {
    Mesh m = good;
    m.uvs.resize(3);
    ExpectInvalid(m, "3 texture coordinates for 8 vertices");
  }
  {
    Mesh m = good;
    m.part_ids.assign(5, 0);
    ExpectInvalid(m, "5 part ids for 12 triangles");
  }
  {
    Mesh m = good;
    m.materials[0].texture = 0;
    ExpectInvalid(m, "refers to texture 0 of 0");
  }
  {
    Mesh m = good;
    m.textures.push_back({"t.png", cv::Mat(2, 2, CV_8UC3)});
    ExpectInvalid(m, "not CV_32FC3");
  }
}

TEST(Mesh, VertexNormalsPointOutwardsAndAreAreaWeighted) {
  const Mesh m = Box({0, 0, 0}, {1, 2, 3});
  const Eigen::Vector3f c(0.5f, 1, 1.5f);
  for (size_t i = 0; i < m.positions.size(); ++i) {
    EXPECT_NEAR(m.normals[i].norm(), 1.0f, 1e-6f);
    EXPECT_GT(m.normals[i].dot(m.positions[i] - c), 0) << "vertex " << i;
  }
  // Two triangles meeting at vertex 0: a large one in z = 0 (area 2) and a small one in x = 0
  // (area 0.5). The normal leans 4:1 towards the larger one's normal.
  Mesh w;
  w.positions = {{0, 0, 0}, {2, 0, 0}, {0, 2, 0}, {0, 1, 0}, {0, 0, 1}};
  w.triangles = {{0, 1, 2}, {0, 3, 4}};
  w.ComputeVertexNormals();
  const Eigen::Vector3f expected = Eigen::Vector3f(2 * 0.5f, 0, 2 * 2.0f).normalized();  // (x: 0.5 area, z: 2)
  EXPECT_TRUE(w.normals[0].isApprox(expected, 1e-5f)) << w.normals[0].transpose();
  EXPECT_TRUE(w.normals[1].isApprox(Eigen::Vector3f::UnitZ(), 1e-6f));
  EXPECT_TRUE(w.normals[3].isApprox(Eigen::Vector3f::UnitX(), 1e-6f));
}

TEST(Mesh, StretchScalesPositionsAndTransformsNormalsByInverseTranspose) {
  Mesh m;
  // The plane x + y = 0, normal (1, 1, 0)/sqrt 2.
  m.positions = {{0, 0, 0}, {0, 0, 1}, {1, -1, 0}};
  m.triangles = {{0, 1, 2}};
  m.material_ids = {0};
  m.materials.resize(1);
  m.ComputeVertexNormals();
  ASSERT_TRUE(m.normals[0].isApprox(Eigen::Vector3f(1, 1, 0).normalized(), 1e-6f));
  m.Stretch({2, 1, 1});
  EXPECT_EQ(m.positions[2], Eigen::Vector3f(2, -1, 0));
  // Stretched plane: points (2t, -t, z), i.e. x + 2y = 0, normal (1, 2, 0)/sqrt 5, matching
  // the normals recomputed from the stretched geometry.
  const Eigen::Vector3f expected = Eigen::Vector3f(1, 2, 0).normalized();
  EXPECT_TRUE(m.normals[0].isApprox(expected, 1e-6f)) << m.normals[0].transpose();
  Mesh r = m;
  r.ComputeVertexNormals();
  EXPECT_TRUE(r.normals[0].isApprox(m.normals[0], 1e-6f));
}

TEST(Mesh, RotateMovesPositionsAndNormals) {
  Mesh m = Box({0, 0, 0}, {1, 2, 3});
  const Eigen::Matrix3f r = Eigen::AngleAxisf(0.7f, Eigen::Vector3f(1, 2, 3).normalized()).toRotationMatrix();
  Mesh rotated = m;
  rotated.Rotate(r);
  Mesh recomputed = rotated;
  recomputed.ComputeVertexNormals();
  for (size_t i = 0; i < m.positions.size(); ++i) {
    EXPECT_TRUE(rotated.positions[i].isApprox(r * m.positions[i], 1e-6f));
    EXPECT_TRUE(rotated.normals[i].isApprox(recomputed.normals[i], 1e-5f));
  }
}

TEST(Mesh, NormalizeViewbenchMath) {
  Mesh m = Box({1, 2, 3}, {3, 6, 4});  // size (2, 4, 1)
  const Normalization n = NormalizeViewbench(&m);
  EXPECT_FLOAT_EQ(n.scale, 0.25f);
  EXPECT_EQ(n.offset, Eigen::Vector3f(2, 4, 3));
  EXPECT_EQ(n.before.min, Eigen::Vector3f(1, 2, 3));
  const BoundingBox b = m.Bounds();
  EXPECT_TRUE(b.min.isApprox(Eigen::Vector3f(-0.25f, -0.5f, 0)));
  EXPECT_TRUE(b.max.isApprox(Eigen::Vector3f(0.25f, 0.5f, 0.25f)));
  // Longest side along z: the object stands on z = 0 with height 1.
  Mesh t = Box({-5, -5, -10}, {-4, -3, 10});
  NormalizeViewbench(&t);
  EXPECT_NEAR(t.Bounds().min.z(), 0, 1e-7);
  EXPECT_NEAR(t.Bounds().max.z(), 1, 1e-6);
  EXPECT_NEAR(t.Bounds().Center().x(), 0, 1e-7);
  EXPECT_NEAR(t.Bounds().Center().y(), 0, 1e-7);
}

TEST(Mesh, NormalizeViewbenchRejectsDegenerateMeshes) {
  Mesh point;
  point.source = "point.off";
  point.positions = {{1, 1, 1}, {1, 1, 1}, {1, 1, 1}};
  point.triangles = {{0, 1, 2}};
  point.material_ids = {0};
  point.materials.resize(1);
  try {
    NormalizeViewbench(&point);
    FAIL();
  } catch (const InputError& e) {
    EXPECT_NE(std::string(e.what()).find("point.off: degenerate mesh"), std::string::npos) << e.what();
  }
  Mesh empty;
  empty.source = "empty.obj";
  EXPECT_THROW(NormalizeViewbench(&empty), InputError);
}

TEST(Axes, SweetHome3DMapping) {
  // (x, y, z)_obj -> (x, -z, y): shared/benchmarks/viewbench-cars/README.md.
  const Eigen::Matrix3f r = AxesToViewbench(Axis::kPosY, Axis::kPosZ);
  EXPECT_EQ(r * Eigen::Vector3f(1, 2, 3), Eigen::Vector3f(1, -3, 2));
}

TEST(Axes, EveryPerpendicularPairIsARotationTakingUpToZAndFrontToMinusY) {
  for (int u = 0; u < 6; ++u)
    for (int f = 0; f < 6; ++f) {
      const Axis up = static_cast<Axis>(u), front = static_cast<Axis>(f);
      if (u / 2 == f / 2) continue;
      const Eigen::Matrix3f r = AxesToViewbench(up, front);
      EXPECT_NEAR(r.determinant(), 1.0f, 1e-6f);
      EXPECT_EQ(r * AxisVector(up), Eigen::Vector3f::UnitZ());
      EXPECT_EQ(r * AxisVector(front), -Eigen::Vector3f::UnitY());
    }
  EXPECT_EQ(ParseAxis("-Z", "--up"), Axis::kNegZ);
  EXPECT_EQ(ParseAxis("x", "--up"), Axis::kPosX);
  EXPECT_THROW(ParseAxis("up", "--up"), InputError);
  LoadOptions o;
  o.up = Axis::kPosY;
  o.front = Axis::kNegY;
  std::string why;
  EXPECT_FALSE(o.Check(&why));
  EXPECT_NE(why.find("perpendicular"), std::string::npos);
}

}  // namespace
}  // namespace viewaug
