// viewaug inspect-mesh, called in-process.
#include <gtest/gtest.h>
#include <nlohmann/json.hpp>

#include "apps/viewaug/commands/commands.h"
#include "augment/mesh/import.h"
#include "tests/mesh/mesh_test_util.h"

namespace viewaug {
namespace {

using testing_mesh::TempDir;

struct Result {
  int code;
  std::string out, err;
};

Result RunCli(const cli::Args& args) {
  ::testing::internal::CaptureStdout();
  ::testing::internal::CaptureStderr();
  const int code = cli::RunInspectMesh(args);
  Result r{code, ::testing::internal::GetCapturedStdout(), ::testing::internal::GetCapturedStderr()};
  return r;
}

// Two unit cubes side by side along OBJ x, different materials, not touching.
const char* kTwoCubes = R"(mtllib two.mtl
v 0 0 0
v 1 0 0
v 1 1 0
v 0 1 0
v 0 0 1
v 1 0 1
v 1 1 1
v 0 1 1
v 3 0 0
v 4 0 0
v 4 1 0
v 3 1 0
v 3 0 1
v 4 0 1
v 4 1 1
v 3 1 1
usemtl red
f 1 4 3 2
f 1 2 6 5
f 2 3 7 6
f 3 4 8 7
f 4 1 5 8
f 5 6 7 8
usemtl blue
f 9 12 11 10
f 9 10 14 13
f 10 11 15 14
f 11 12 16 15
f 12 9 13 16
f 13 14 15 16
)";

TEST(InspectMesh, JsonDescribesTrianglesMaterialsBoundsAndParts) {
  TempDir dir("cli");
  const std::string obj = dir.Write("two.obj", kTwoCubes);
  dir.Write("two.mtl", "newmtl red\nKd 1 0 0\nKs 0.5 0.5 0.5\nNs 20\nd 0.5\nnewmtl blue\nKd 0 0 1\n");
  const Result r = RunCli({obj, "--json", "--parts", "1"});
  ASSERT_EQ(r.code, 0) << r.err;
  const auto j = nlohmann::json::parse(r.out);
  EXPECT_EQ(j["triangles"], 24);
  ASSERT_EQ(j["materials"].size(), 2u);
  EXPECT_EQ(j["materials"][0]["name"], "red");
  EXPECT_FLOAT_EQ(j["materials"][0]["d"].get<float>(), 0.5f);
  EXPECT_FLOAT_EQ(j["materials"][0]["ns"].get<float>(), 20);
  EXPECT_EQ(j["materials"][0]["triangles"], 12);
  EXPECT_FLOAT_EQ(j["bounds_file"]["size"][0].get<float>(), 4);
  // OBJ (x, y, z) -> (x, -z, y), scaled by 1/4.
  EXPECT_NEAR(j["bounds_normalized"]["size"][0].get<float>(), 1, 1e-6);
  EXPECT_NEAR(j["bounds_normalized"]["size"][1].get<float>(), 0.25, 1e-6);
  EXPECT_NEAR(j["bounds_normalized"]["min"][2].get<float>(), 0, 1e-7);
  EXPECT_EQ(j["parts"]["components"], 2);
  EXPECT_EQ(j["parts"]["parts"].size(), 1u);
  // Up +z: the file's y becomes the length... sizes (4, 1, 1) keep x longest either way.
  const Result z = RunCli({obj, "--json", "--up", "+z", "--front", "-y"});
  ASSERT_EQ(z.code, 0) << z.err;
  EXPECT_NEAR(nlohmann::json::parse(z.out)["bounds_normalized"]["size"][0].get<float>(), 1, 1e-6);
  // Text output names the materials.
  const Result t = RunCli({obj, "--parts", "2"});
  ASSERT_EQ(t.code, 0);
  EXPECT_NE(t.out.find("red"), std::string::npos);
  EXPECT_NE(t.out.find("parts: 2 (from 2 components)"), std::string::npos) << t.out;
}

TEST(InspectMesh, ErrorsAndUsage) {
  const Result missing = RunCli({"/nonexistent/model.obj"});
  EXPECT_EQ(missing.code, 1);
  EXPECT_NE(missing.err.find("/nonexistent/model.obj: file not found"), std::string::npos) << missing.err;
  EXPECT_EQ(RunCli({}).code, 2);                                // neither MODEL nor --list: usage
  EXPECT_EQ(RunCli({"x.obj", "--parts", "0"}).code, 2);         // invalid option value
  EXPECT_EQ(RunCli({"x.obj", "--up", "+y", "--front", "-y"}).code, 2);  // not perpendicular: usage
  EXPECT_EQ(RunCli({"--help"}).code, 0);
}

TEST(InspectMesh, ListsARealCatalog) {
  if (ListCatalogs().empty()) GTEST_SKIP() << "sweethome3d-furniture not installed";
  const Result r = RunCli({"--list", "Scopia", "--json"});
  ASSERT_EQ(r.code, 0) << r.err;
  const auto j = nlohmann::json::parse(r.out);
  bool found = false;
  for (const auto& e : j) {
    if (e["spec"] == "sh3d:Scopia/peugeot-308") {
      found = true;
      EXPECT_EQ(e["category"], "Vehicles");
      EXPECT_FLOAT_EQ(e["size_cm"]["depth"].get<float>(), 444);
    }
  }
  EXPECT_TRUE(found);
  const Result car = RunCli({"sh3d:Scopia/peugeot-308", "--json", "--parts", "8"});
  ASSERT_EQ(car.code, 0) << car.err;
  const auto c = nlohmann::json::parse(car.out);
  EXPECT_EQ(c["parts"]["parts"].size(), 8u);
  EXPECT_NEAR(c["bounds_normalized"]["size"][1].get<float>(), 1, 1e-5);
}

}  // namespace
}  // namespace viewaug
