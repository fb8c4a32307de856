// The real Sweet Home 3D catalogs of Debian's sweethome3d-furniture (skipped when absent):
// every vehicle and chair loads, validates and normalises; cars face -Y; cars segment into K parts.
#include <algorithm>
#include <cctype>
#include <iostream>
#include <regex>

#include <gtest/gtest.h>

#include "augment/mesh/import.h"
#include "augment/mesh/parts.h"
#include "core/log.h"

namespace viewaug {
namespace {

const std::string kDir = LoadOptions{}.sh3d_dir;

// The 13 cars of the catalogs (category "Vehicles"; the rest are trucks, buses, bikes, ...).
const std::vector<std::string> kCars = {
    "sh3d:Scopia/seat_leon",           "sh3d:Scopia/peugeot-308",
    "sh3d:Scopia/renault-scenic",      "sh3d:Scopia/suv",
    "sh3d:Scopia/chevrolet",           "sh3d:Scopia/van",
    "sh3d:Scopia/smart-car",           "sh3d:BlendSwap-CC-BY/fordFocus",
    "sh3d:KatorLegaz/concept-sedan-01v1", "sh3d:KatorLegaz/concept-sedan-01v2",
    "sh3d:KatorLegaz/concept-sedan-02", "sh3d:KatorLegaz/concept-sedan-02-sport",
    "sh3d:KatorLegaz/VW-new-beetle"};

#define SKIP_WITHOUT_CATALOGS()                                                             \
  if (ListCatalogs(kDir).empty()) GTEST_SKIP() << kDir << " has no .sh3f (sweethome3d-furniture not installed)"

std::vector<CatalogEntry> AllEntries() {
  std::vector<CatalogEntry> all;
  for (const auto& c : ListCatalogs(kDir)) {
    auto e = ListCatalog(c, kDir);
    all.insert(all.end(), e.begin(), e.end());
  }
  return all;
}

std::string Lower(std::string s) {
  std::transform(s.begin(), s.end(), s.begin(), [](unsigned char c) { return std::tolower(c); });
  return s;
}

void ExpectNormalised(const Mesh& m) {
  const BoundingBox b = m.Bounds();
  EXPECT_NEAR(b.Size().maxCoeff(), 1.0f, 1e-5f) << m.source;
  EXPECT_NEAR(b.min.z(), 0.0f, 1e-6f) << m.source;
  EXPECT_NEAR(b.Center().x(), 0.0f, 1e-5f) << m.source;
  EXPECT_NEAR(b.Center().y(), 0.0f, 1e-5f) << m.source;
}

TEST(Catalogs, ListVehiclesWithCategoryAndRealSize) {
  SKIP_WITHOUT_CATALOGS();
  const auto all = AllEntries();
  std::vector<std::string> vehicles;
  for (const auto& e : all) {
    if (e.category == "Vehicles") vehicles.push_back(e.Spec());
    if (e.Spec() == "sh3d:Scopia/peugeot-308") {
      EXPECT_EQ(e.name, "Peugeot 308 CC");
      EXPECT_FLOAT_EQ(e.width_cm, 210);
      EXPECT_FLOAT_EQ(e.depth_cm, 444);
      EXPECT_FLOAT_EQ(e.height_cm, 138.9f);
    }
  }
  for (const auto& car : kCars)
    EXPECT_NE(std::find(vehicles.begin(), vehicles.end(), car), vehicles.end()) << car << " is not a vehicle";
  EXPECT_GE(vehicles.size(), 28u);
  // Specs are unique across catalogs.
  std::vector<std::string> specs;
  for (const auto& e : all) specs.push_back(e.Spec());
  std::sort(specs.begin(), specs.end());
  EXPECT_EQ(std::adjacent_find(specs.begin(), specs.end()), specs.end());
}

TEST(Catalogs, EveryVehicleLoadsValidatesAndNormalises) {
  SKIP_WITHOUT_CATALOGS();
  int n = 0;
  for (const auto& e : AllEntries()) {
    if (e.category != "Vehicles") continue;
    SCOPED_TRACE(e.Spec());
    Mesh m;
    ASSERT_NO_THROW(m = LoadMesh(e.Spec()));
    EXPECT_NO_THROW(m.Validate());
    ExpectNormalised(m);
    // The axis mapping and modelRotation reproduce the catalog's proportions
    // (width : depth : height = x : y : z); Sweet Home 3D stretches models to the catalog
    // size, which differs from the raw geometry by up to ~3% (concept-sedan-01v2's height).
    const Eigen::Vector3f s = m.Bounds().Size();
    EXPECT_NEAR(s.x() / s.y(), e.width_cm / e.depth_cm, 0.05 * e.width_cm / e.depth_cm);
    EXPECT_NEAR(s.z() / s.y(), e.height_cm / e.depth_cm, 0.05 * e.height_cm / e.depth_cm);
    ++n;
  }
  EXPECT_GE(n, 28);
}

TEST(Catalogs, EveryChairLoadsValidatesAndNormalises) {
  SKIP_WITHOUT_CATALOGS();
  int n = 0;
  for (const auto& e : AllEntries()) {
    if (Lower(e.name).find("chair") == std::string::npos) continue;
    SCOPED_TRACE(e.Spec());
    Mesh m;
    ASSERT_NO_THROW(m = LoadMesh(e.Spec()));
    ExpectNormalised(m);
    ++n;
  }
  EXPECT_GE(n, 40);
}

// Orientation: after normalisation a car's longest side is along Y, its tyres touch z = 0 and
// its front (head lights) is at -Y, its rear (tail / brake lights) at +Y. Material names are
// the cue: Spanish "faros blancos/rojos" (white/red lights) for the Seat (its "faros_blan_back"
// are the white reversing lights at the rear), English elsewhere. suv, chevrolet and
// smart-car have no light materials; van and fordFocus only rear ones ("redlights", "glass_red").
TEST(Catalogs, CarsFaceMinusYWithWheelsOnTheGround) {
  SKIP_WITHOUT_CATALOGS();
  const std::regex front("front-light|headlight|faros_blancos", std::regex::icase);
  const std::regex rear("rear-light|back-light|taillight|brake|faros_rojos|redlights|glass_red", std::regex::icase);
  const std::regex tyre("tire|tyre|neumatico|rubber", std::regex::icase);
  int with_both_cues = 0, with_a_cue = 0;
  for (const auto& spec : kCars) {
    SCOPED_TRACE(spec);
    const Mesh m = LoadMesh(spec);
    const Eigen::Vector3f size = m.Bounds().Size();
    EXPECT_FLOAT_EQ(size.y(), size.maxCoeff());
    EXPECT_GT(size.y(), 1.4f * size.x());
    EXPECT_GT(size.y(), 1.4f * size.z());
    // Area-weighted mean y of the triangles of each cue; lowest z of the tyres.
    double fy = 0, fa = 0, ry = 0, ra = 0;
    float tyre_min_z = 1e9f;
    for (size_t t = 0; t < m.triangles.size(); ++t) {
      const std::string& name = m.materials[m.material_ids[t]].name;
      const auto& tri = m.triangles[t];
      const Eigen::Vector3f a = m.positions[tri[0]], b = m.positions[tri[1]], c = m.positions[tri[2]];
      const double area = 0.5 * (b - a).cross(c - a).norm(), y = (a.y() + b.y() + c.y()) / 3.0;
      if (std::regex_search(name, front)) fy += area * y, fa += area;
      if (std::regex_search(name, rear)) ry += area * y, ra += area;
      if (std::regex_search(name, tyre)) tyre_min_z = std::min({tyre_min_z, a.z(), b.z(), c.z()});
    }
    if (tyre_min_z < 1e9f) EXPECT_LT(tyre_min_z, 0.01f);
    if (fa > 0) EXPECT_LT(fy / fa, -0.3) << "front lights not at the front (-Y)";
    if (ra > 0) EXPECT_GT(ry / ra, 0.3) << "rear lights not at the rear (+Y)";
    with_both_cues += fa > 0 && ra > 0;
    with_a_cue += fa > 0 || ra > 0;
    std::cout << spec << ": front lights at y = " << (fa > 0 ? std::to_string(fy / fa) : "(none)")
              << ", rear lights at y = " << (ra > 0 ? std::to_string(ry / ra) : "(none)") << "\n";
  }
  EXPECT_GE(with_a_cue, 10);
  EXPECT_GE(with_both_cues, 8);
  EXPECT_GE(with_both_cues, 8);
}

TEST(Catalogs, CarsSegmentIntoExactlyKParts) {
  SKIP_WITHOUT_CATALOGS();
  for (const auto& spec : {"sh3d:Scopia/seat_leon", "sh3d:Scopia/peugeot-308", "sh3d:KatorLegaz/VW-new-beetle"}) {
    SCOPED_TRACE(spec);
    Mesh m = LoadMesh(spec);
    for (int k : {8, 3}) {
      const PartSegmentation seg = SegmentParts(&m, {.num_parts = k});
      EXPECT_GT(seg.num_components, k);
      ASSERT_EQ(static_cast<int>(seg.parts.size()), k);
      ASSERT_EQ(m.part_ids.size(), m.triangles.size());
      std::vector<int> count(k, 0);
      for (int id : m.part_ids) {
        ASSERT_TRUE(id >= 0 && id < k);
        ++count[id];
      }
      for (int i = 0; i < k; ++i) EXPECT_EQ(count[i], seg.parts[i].num_triangles);
      EXPECT_NO_THROW(m.Validate());
      Mesh again = m;
      SegmentParts(&again, {.num_parts = k});
      EXPECT_EQ(again.part_ids, m.part_ids);
    }
  }
}

}  // namespace
}  // namespace viewaug
