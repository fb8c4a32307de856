// Part segmentation (paper Sec. 4.1) on synthetic meshes with known answers.
#include <gtest/gtest.h>

#include "augment/mesh/parts.h"
#include "core/error.h"
#include "tests/mesh/mesh_test_util.h"

namespace viewaug {
namespace {

using testing_mesh::AddBox;

void Finish(Mesh* m) {
  m->source = "synthetic";
  m->ComputeVertexNormals();
  m->Validate();
}

// The part id of each box (boxes of 12 triangles added in order); -1 if a box is split.
std::vector<int> BoxParts(const Mesh& m) {
  std::vector<int> out;
  for (size_t b = 0; b * 12 < m.part_ids.size(); ++b) {
    int id = m.part_ids[b * 12];
    for (size_t t = b * 12; t < b * 12 + 12; ++t)
      if (m.part_ids[t] != id) id = -1;
    out.push_back(id);
  }
  return out;
}

TEST(WeldVertices, ExactAndWithinEpsilon) {
  const std::vector<Eigen::Vector3f> p = {{0, 0, 0}, {1, 0, 0}, {0, 0, 0}, {1.0005f, 0, 0}, {-0.0f, 0, 0}, {2, 0, 0}};
  EXPECT_EQ(WeldVertices(p, 0), (std::vector<int>{0, 1, 0, 2, 0, 3}));
  EXPECT_EQ(WeldVertices(p, 1e-3f), (std::vector<int>{0, 1, 0, 1, 0, 2}));
  EXPECT_EQ(WeldVertices(p, 1e-4f), (std::vector<int>{0, 1, 0, 2, 0, 3}));
  // Across a grid-cell boundary: 0.0999 and 0.1001 with epsilon 0.1 (cells [0, 0.1), [0.1, 0.2)).
  EXPECT_EQ(WeldVertices({{0.0999f, 0, 0}, {0.1001f, 0, 0}}, 0.1f), (std::vector<int>{0, 0}));
}

TEST(SegmentParts, ConnectivityAndMaterialDefineComponents) {
  // A = [0,1]^3 and B = [1,1.5]x[0,1]^2 touch along x = 1 (B's corners are separate copies of
  // the same positions); C = [5,6]x[0,1]^2 is apart.
  for (bool same_material : {true, false}) {
    Mesh m;
    AddBox(&m, {0, 0, 0}, {1, 1, 1}, 0);
    AddBox(&m, {1, 0, 0}, {1.5f, 1, 1}, same_material ? 0 : 1);
    AddBox(&m, {5, 0, 0}, {6, 1, 1}, same_material ? 0 : 2);
    Finish(&m);
    const PartSegmentation seg = SegmentParts(&m, {.num_parts = 8});
    if (same_material) {
      EXPECT_EQ(seg.num_components, 2);
      EXPECT_EQ(BoxParts(m), (std::vector<int>{0, 0, 1}));
      ASSERT_EQ(seg.parts.size(), 2u);
      EXPECT_NEAR(seg.parts[0].area, 6 + 4, 1e-6);
      EXPECT_EQ(seg.parts[0].num_triangles, 24);
    } else {
      EXPECT_EQ(seg.num_components, 3);
      EXPECT_EQ(BoxParts(m), (std::vector<int>{0, 1, 2}));
      EXPECT_EQ(seg.parts[1].materials, std::vector<int>{1});
    }
  }
}

TEST(SegmentParts, SmallestPartMergesIntoItsNeighbour) {
  // Areas: A 6, B 4 (touches A), C 6 (apart). K = 2: B is the smallest and joins A, not C.
  Mesh m;
  AddBox(&m, {0, 0, 0}, {1, 1, 1}, 0);
  AddBox(&m, {1, 0, 0}, {1.5f, 1, 1}, 1);
  AddBox(&m, {5, 0, 0}, {6, 1, 1}, 2);
  Finish(&m);
  PartSegmentation seg = SegmentParts(&m, {.num_parts = 2});
  EXPECT_EQ(BoxParts(m), (std::vector<int>{0, 0, 1}));
  ASSERT_EQ(seg.parts.size(), 2u);
  EXPECT_NEAR(seg.parts[0].area, 10, 1e-6);
  EXPECT_EQ(seg.parts[0].materials, (std::vector<int>{0, 1}));
  EXPECT_EQ(seg.parts[0].bounds.max, Eigen::Vector3f(1.5f, 1, 1));
  // K = 1: everything in one part.
  SegmentParts(&m, {.num_parts = 1});
  EXPECT_EQ(BoxParts(m), (std::vector<int>{0, 0, 0}));
}

TEST(SegmentParts, IsolatedSmallestPartJoinsTheClosestPart) {
  // S (area 1.5, cube of side 0.5) has no neighbour; P at box distance 1, Q at 2.5.
  // Order of boxes: P, S, Q. P and Q are larger (area 6) and apart from each other.
  Mesh m;
  AddBox(&m, {0, 0, 0}, {1, 1, 1}, 0);         // P
  AddBox(&m, {2, 0, 0}, {2.5f, 0.5f, 0.5f}, 1);  // S
  AddBox(&m, {5, 0, 0}, {6, 1, 1}, 2);         // Q
  Finish(&m);
  SegmentParts(&m, {.num_parts = 2});
  EXPECT_EQ(BoxParts(m), (std::vector<int>{0, 0, 1}));
  // Moving S next to Q makes it join Q instead.
  Mesh n;
  AddBox(&n, {0, 0, 0}, {1, 1, 1}, 0);
  AddBox(&n, {4, 0, 0}, {4.5f, 0.5f, 0.5f}, 1);
  AddBox(&n, {5, 0, 0}, {6, 1, 1}, 2);
  Finish(&n);
  SegmentParts(&n, {.num_parts = 2});
  EXPECT_EQ(BoxParts(n), (std::vector<int>{0, 1, 1}));
}

TEST(SegmentParts, NeighbourWithTheLongestSharedBoundaryWins) {
  // S = [1,1.2]x[0,1]^2 (area 2.8, the smallest) shares its 4 corners at x = 1 with A = [0,1]^3
  // (area 6) and only 2 corners, (1.2, 1, 0) and (1.2, 1, 1), with B = [1.2,2]x[1,1.5]x[0,1]
  // (area 3.4). S joins A (more shared vertices) although B is the smaller neighbour.
  Mesh m;
  AddBox(&m, {0, 0, 0}, {1, 1, 1}, 0);        // A
  AddBox(&m, {1, 0, 0}, {1.2f, 1, 1}, 1);     // S
  AddBox(&m, {1.2f, 1, 0}, {2, 1.5f, 1}, 2);  // B
  Finish(&m);
  const PartSegmentation seg = SegmentParts(&m, {.num_parts = 2});
  EXPECT_EQ(seg.num_components, 3);
  EXPECT_EQ(BoxParts(m), (std::vector<int>{0, 0, 1}));
}

TEST(SegmentParts, WeldsSplitVertices) {
  // A box whose faces have their own vertex copies (as OBJ importers make them) is one part;
  // a tiny offset within the weld epsilon still welds, a larger one does not.
  Mesh m;
  AddBox(&m, {0, 0, 0}, {1, 1, 1}, 0, /*split_faces=*/true);
  Finish(&m);
  EXPECT_EQ(SegmentParts(&m).num_components, 1);
  Mesh gap = m;
  for (size_t i = 12; i < gap.positions.size(); ++i) gap.positions[i] += Eigen::Vector3f(1e-7f, 0, 0);
  EXPECT_EQ(SegmentParts(&gap).num_components, 1);
  for (size_t i = 12; i < gap.positions.size(); ++i) gap.positions[i] += Eigen::Vector3f(1e-3f, 0, 0);
  EXPECT_GT(SegmentParts(&gap).num_components, 1);
}

TEST(SegmentParts, DeterministicAndComplete) {
  Mesh m;
  for (int i = 0; i < 20; ++i) {
    const float x = static_cast<float>(i) * 1.0f, s = 0.3f + 0.03f * static_cast<float>((i * 7) % 11);
    AddBox(&m, {x, 0, 0}, {x + s, s, s}, i % 3);  // boxes touch nothing; sizes vary
  }
  Finish(&m);
  Mesh a = m, b = m;
  const PartSegmentation sa = SegmentParts(&a, {.num_parts = 5});
  SegmentParts(&b, {.num_parts = 5});
  EXPECT_EQ(a.part_ids, b.part_ids);
  ASSERT_EQ(sa.parts.size(), 5u);
  EXPECT_EQ(sa.num_components, 20);
  int total = 0;
  for (const auto& p : sa.parts) {
    EXPECT_GT(p.num_triangles, 0);
    total += p.num_triangles;
  }
  EXPECT_EQ(total, 240);
  for (int id : a.part_ids) EXPECT_TRUE(id >= 0 && id < 5);
  // Fewer components than K: one part per component.
  EXPECT_EQ(SegmentParts(&a, {.num_parts = 50}).parts.size(), 20u);
  // Options are checked.
  EXPECT_THROW(SegmentParts(&a, {.num_parts = 0}), InputError);
}

}  // namespace
}  // namespace viewaug
