#include "datasets_manifest/manifest.h"

#include <gtest/gtest.h>

#include <fstream>
#include <nlohmann/json.hpp>

#include "apps/viewaug/commands/commands.h"
#include "core/error.h"
#include "core/io.h"

namespace viewaug {
namespace {

const fs::path kData = VIEWAUG_TEST_DATA;
const fs::path kSource = VIEWAUG_SOURCE_DIR;

std::vector<std::string> Lines(const std::string& text) {
  std::vector<std::string> out;
  std::istringstream in(text);
  for (std::string line; std::getline(in, line);)
    if (!line.empty()) out.push_back(line);
  return out;
}

std::string Replace(std::string s, const std::string& from, const std::string& to) {
  for (size_t at = s.find(from); at != std::string::npos; at = s.find(from, at + to.size()))
    s.replace(at, from.size(), to);
  return s;
}

// Every broken manifest produces exactly the messages in its .expected file ({file} = the
// manifest path as given, {data} = tests/data).
TEST(Manifest, BrokenManifestsGiveTheirExactMessages) {
  int n = 0;
  for (const auto& entry : fs::directory_iterator(kData / "manifests" / "bad")) {
    if (entry.path().extension() != ".json") continue;
    ++n;
    const fs::path expected_file = fs::path(entry.path()).replace_extension(".expected");
    std::vector<std::string> expected;
    for (auto& line : Lines(ReadFile(expected_file))) {
      line = Replace(line, "{file}", entry.path().string());
      expected.push_back(Replace(line, "{data}", kData.lexically_normal().string()));
    }
    EXPECT_EQ(ValidateManifest(entry.path()), expected) << entry.path().filename();
  }
  EXPECT_GE(n, 20);
}

TEST(Manifest, MissingManifestFile) {
  const auto problems = ValidateManifest(kData / "manifests" / "no_such.json");
  ASSERT_EQ(problems.size(), 1u);
  EXPECT_NE(problems[0].find("no_such.json: file not found"), std::string::npos);
}

TEST(Manifest, MinimalGetsDefaults) {
  const Manifest m = LoadManifest(kData / "manifests" / "good" / "minimal.json");
  ASSERT_EQ(m.datasets.size(), 1u);
  EXPECT_EQ(m.datasets[0].format, "voc");
  EXPECT_EQ(m.datasets[0].root, (kData / "voc_tiny").lexically_normal());
  ASSERT_EQ(m.classes.size(), 1u);
  EXPECT_EQ(m.classes[0].models, std::vector<std::string>{(kData / "meshes" / "cube.obj").lexically_normal().string()});
  EXPECT_EQ(m.classes[0].parts, 8);
  EXPECT_FALSE(m.classes[0].rear_lights);
  EXPECT_TRUE(m.class_vote.empty());
  EXPECT_EQ(m.seed, 0u);
  EXPECT_EQ(m.synthesis.method, SynthesisMethod::kGuided);
  EXPECT_DOUBLE_EQ(m.synthesis.guided.w_r, 2.0);
  EXPECT_EQ(m.views.count, 28);
  EXPECT_FALSE(m.views.focal_mm.has_value());
  EXPECT_EQ(m.OutputDir(), (kData / "manifests" / "good" / "viewaug-out").lexically_normal());
  EXPECT_TRUE(m.render.Check());
}

TEST(Manifest, FullFillsEveryStruct) {
  Manifest m;
  const auto problems = ValidateManifest(kData / "manifests" / "good" / "full.json", &m);
  ASSERT_TRUE(problems.empty()) << problems[0];
  EXPECT_EQ(m.seed, 18446744073709551615ull);
  EXPECT_EQ(m.threads, 2);
  ASSERT_EQ(m.classes[0].models.size(), 2u);
  EXPECT_EQ(m.classes[0].models[1], "sh3d:Scopia/suv");
  EXPECT_EQ(m.classes[0].parts, 6);
  EXPECT_TRUE(m.classes[0].rear_lights);
  // The class's front/rear vote: the keys it sets, the defaults beside them.
  ASSERT_EQ(m.class_vote.count("car"), 1u);
  EXPECT_DOUBLE_EQ(m.class_vote.at("car").threshold, 1.5);
  EXPECT_EQ(m.class_vote.at("car").rounds, 2);
  EXPECT_EQ(m.class_vote.at("car").cells, 80);
  EXPECT_DOUBLE_EQ(m.class_vote.at("car").sigma_azimuth, FrontRearVoteOptions().sigma_azimuth);
  EXPECT_EQ(m.class_vote.count("bus"), 0u);
  // The class's own alignment options over the section's; other classes get the section's.
  const AlignmentOptions car = m.AlignmentFor("car");
  EXPECT_EQ(car.mask, QueryMaskMethod::kGuided);
  EXPECT_EQ(car.part_passes, 40);
  EXPECT_DOUBLE_EQ(car.box_fit, 1.0);
  EXPECT_EQ(car.fine_hypotheses, 3);
  EXPECT_EQ(m.AlignmentFor("bus").fine_hypotheses, 1);  // the default
  // The class's annealing ranges: the keys it sets, the defaults beside them.
  EXPECT_DOUBLE_EQ(car.fine_space.rotation_bound, 0.5);
  EXPECT_DOUBLE_EQ(car.fine_space.log_stretch_bound, 0.6);
  EXPECT_DOUBLE_EQ(car.fine_space.shift_bound, FineSpace().shift_bound);
  EXPECT_DOUBLE_EQ(car.fine_space.rotation_step, FineSpace().rotation_step);
  EXPECT_DOUBLE_EQ(car.part_limits.translation, 0.05);
  EXPECT_DOUBLE_EQ(car.part_limits.rotation, PartLimits().rotation);
  EXPECT_DOUBLE_EQ(m.AlignmentFor("bus").fine_space.log_stretch_bound, FineSpace().log_stretch_bound);
  EXPECT_DOUBLE_EQ(car.fine_prior, 1.0);
  EXPECT_DOUBLE_EQ(m.AlignmentFor("bus").fine_prior, 0.3);
  EXPECT_DOUBLE_EQ(car.mask_frame.context, 0.5);  // GrabCut's frame: the key it sets, the default beside it
  EXPECT_EQ(car.mask_frame.resolution, MaskFrame().resolution);
  EXPECT_DOUBLE_EQ(m.AlignmentFor("bus").mask_frame.context, MaskFrame().context);
  // ... and they survive ManifestToJson (what the run's keys and alignments.json see).
  const auto cj = ManifestToJson(m)["classes"][0]["alignment"];
  EXPECT_DOUBLE_EQ(cj["fine_ranges"]["log_stretch"].get<double>(), 0.6);
  EXPECT_DOUBLE_EQ(cj["part_ranges"]["translation"].get<double>(), 0.05);
  EXPECT_DOUBLE_EQ(cj["mask_frame"]["context"].get<double>(), 0.5);
  const auto vj = ManifestToJson(m)["classes"][0]["front_rear_vote"];
  EXPECT_DOUBLE_EQ(vj["threshold"].get<double>(), 1.5);
  EXPECT_EQ(vj["cells"].get<int>(), 80);
  EXPECT_EQ(car.fine_iterations, 5);        // the section's
  EXPECT_EQ(car.samples_per_shape, 10);     // the database's: never per class
  EXPECT_EQ(m.AlignmentFor("bus").mask, QueryMaskMethod::kBox);
  EXPECT_DOUBLE_EQ(m.alignment.box_fit, 0.0);
  ASSERT_EQ(m.augment_sets.size(), 2u);
  EXPECT_EQ(m.augment_sets[1].ToString(), "other:train");
  EXPECT_EQ(m.negative_sets[0].ToString(), "tiny:neg");
  EXPECT_EQ(m.output.formats.size(), 3u);
  EXPECT_FALSE(m.output.provenance);
  EXPECT_EQ(m.render.ao_samples, 8);
  EXPECT_TRUE(m.render.supersample);
  EXPECT_EQ(m.alignment.mask, QueryMaskMethod::kBox);
  EXPECT_DOUBLE_EQ(m.alignment.focal_mm[1], 100);
  EXPECT_EQ(m.synthesis.method, SynthesisMethod::kReflectanceMap);
  EXPECT_DOUBLE_EQ(m.synthesis.guided.w_p, 0.02);
  EXPECT_DOUBLE_EQ(m.synthesis.guided.w_n, 1.0);  // untouched default beside a set value
  EXPECT_EQ(m.synthesis.reflectance_map.directions, 16);
  EXPECT_EQ(m.views.strategy, ViewStrategy::kGrid);
  ASSERT_TRUE(m.views.focal_mm.has_value());
  EXPECT_DOUBLE_EQ((*m.views.focal_mm)[0], 35);
  EXPECT_EQ(m.composite.mode, CompositeMode::kPasteNegative);
  EXPECT_EQ(m.detector.parts, 0);
  ASSERT_EQ(m.experiment.rows.size(), 2u);
  EXPECT_TRUE(m.experiment.rows[1].synth);
  EXPECT_EQ(m.experiment.rows[1].synth_from, std::vector<std::string>{"other:train"});
  EXPECT_EQ(m.experiment.rows[0].SynthSources(), std::vector<std::string>{"train"});
  EXPECT_TRUE(m.experiment.pilot);
}

TEST(Manifest, NoCheckFilesSkipsExistence) {
  ManifestLoadOptions o;
  o.check_files = false;
  EXPECT_TRUE(ValidateManifest(kData / "manifests" / "bad" / "missing_mesh.json", nullptr, o).empty());
  EXPECT_FALSE(ValidateManifest(kData / "manifests" / "bad" / "elevation_above_90.json", nullptr, o).empty());
}

// --- The examples -------------------------------------------------------------------------

TEST(ManifestExamples, DemoIsValid) {
  if (!fs::exists("/usr/share/sweethome3d/furniture/Scopia.sh3f") ||
      !fs::exists("/usr/share/blender/datafiles/studiolights/world/city.exr") ||
      !fs::exists("/usr/share/doc/opencv-doc/examples/data/home.jpg"))
    GTEST_SKIP() << "needs sweethome3d-furniture, blender-data and opencv-doc (scripts/setup.sh)";
  const auto problems = ValidateManifest(kSource / "datasets_manifest" / "examples" / "demo.json");
  EXPECT_TRUE(problems.empty()) << problems[0];
}

TEST(ManifestExamples, ViewbenchCarsIsValid) {
  const fs::path bench = fs::path(VIEWAUG_SHARED_DIR) / "benchmarks" / "viewbench-cars";
  if (!fs::exists(bench)) GTEST_SKIP() << "needs " << bench << " (the shared benchmark)";
  // The example points at ../../../shared relative to itself: true for a checkout beside shared/.
  const fs::path example = kSource / "datasets_manifest" / "examples" / "viewbench-cars.json";
  if (!fs::exists(kSource / ".." / "shared" / "benchmarks" / "viewbench-cars"))
    GTEST_SKIP() << "checkout is not beside shared/";
  const auto problems = ValidateManifest(example);
  EXPECT_TRUE(problems.empty()) << problems[0];
}

TEST(ManifestExamples, ViewbenchMultiPascal3dIsValid) {
  const fs::path example = kSource / "datasets_manifest" / "examples" / "viewbench-multi-pascal3d.json";
  if (!fs::exists(kSource / ".." / "shared" / "benchmarks" / "viewbench-multi" / "PASCAL3D"))
    GTEST_SKIP() << "checkout is not beside shared/ (or viewbench-multi has no PASCAL3D folder)";
  Manifest m;
  const auto problems = ValidateManifest(example, &m);
  ASSERT_TRUE(problems.empty()) << problems[0];
  EXPECT_EQ(m.datasets[0].format, "pascal3d");
  EXPECT_EQ(m.alignment.source, AlignSource::kAnnotation);
  EXPECT_EQ(m.output.formats.back(), "pascal3d");
}

TEST(ManifestExamples, Voc2007Pascal3dIsValidOnItsLayout) {
  // Builds the folder layout the example expects in a temporary folder, then validates it there.
  const fs::path dir = fs::temp_directory_path() / Str("viewaug_p3d_", ::getpid());
  fs::remove_all(dir);
  for (const char* sub : {"VOCdevkit/VOC2007/Annotations", "VOCdevkit/VOC2007/JPEGImages",
                          "VOCdevkit/VOC2007/ImageSets/Main", "PASCAL3D+_release1.1/Annotations/car_pascal",
                          "PASCAL3D+_release1.1/CAD/car"})
    fs::create_directories(dir / sub);
  for (const char* set : {"trainval", "test"})
    WriteFileAtomic(dir / "VOCdevkit/VOC2007/ImageSets/Main" / Str(set, ".txt"), "000005\n");
  WriteFileAtomic(dir / "PASCAL3D+_release1.1/CAD/car/01.off", "OFF\n3 1 0\n0 0 0\n1 0 0\n0 1 0\n3 0 1 2\n");
  fs::copy_file(kSource / "datasets_manifest" / "examples" / "voc2007-pascal3d.json", dir / "m.json");
  Manifest m;
  const auto problems = ValidateManifest(dir / "m.json", &m);
  EXPECT_TRUE(problems.empty()) << problems[0];
  EXPECT_EQ(m.datasets[0].format, "pascal3d");
  EXPECT_EQ(m.classes[0].models.size(), 1u);
  fs::remove_all(dir);
}

// --- Schema and loader agree -----------------------------------------------------------------

// Walks an option section of the schema and the loader's defaults side by side.
void CompareSection(const nlohmann::json& schema, const nlohmann::json& defaults, const std::string& ptr) {
  ASSERT_TRUE(schema.contains("properties")) << ptr;
  const auto& props = schema["properties"];
  for (auto it = defaults.begin(); it != defaults.end(); ++it) {
    ASSERT_TRUE(props.contains(it.key())) << ptr << "/" << it.key() << " is not in the schema";
    const auto& p = props[it.key()];
    if (p.contains("type") && p["type"] == "object") {
      CompareSection(p, it.value(), ptr + "/" + it.key());
    } else {
      ASSERT_TRUE(p.contains("default")) << ptr << "/" << it.key() << " has no default in the schema";
      EXPECT_EQ(p["default"], it.value()) << ptr << "/" << it.key();
    }
    EXPECT_TRUE(p.contains("description")) << ptr << "/" << it.key();
  }
  for (auto it = props.begin(); it != props.end(); ++it)
    EXPECT_TRUE(defaults.contains(it.key())) << ptr << "/" << it.key() << " is in the schema but not read";
}

TEST(ManifestSchema, DefaultsMatchTheLoader) {
  const auto schema = nlohmann::json::parse(ReadFile(kSource / "datasets_manifest" / "schema" / "manifest.schema.json"));
  const Manifest m = LoadManifest(kData / "manifests" / "good" / "minimal.json");
  const auto j = ManifestToJson(m);
  for (const char* section : {"render", "alignment", "synthesis", "views", "composite", "output",
                              "detector", "detection", "evaluation", "experiment"}) {
    SCOPED_TRACE(section);
    CompareSection(schema["properties"][section], j[section], Str("/", section));
  }
  for (const char* key : {"version", "seed", "threads", "sh3d_root"})
    EXPECT_EQ(schema["properties"][key]["default"], j[key]) << key;
}

TEST(ManifestSchema, EveryTopLevelKeyIsKnown) {
  const auto schema = nlohmann::json::parse(ReadFile(kSource / "datasets_manifest" / "schema" / "manifest.schema.json"));
  // A manifest using every top-level schema key must raise no unknown-key error.
  const fs::path dir = fs::temp_directory_path() / Str("viewaug_schema_", ::getpid());
  fs::create_directories(dir);
  nlohmann::json j = nlohmann::json::parse(ReadFile(kData / "manifests" / "good" / "minimal.json"));
  for (auto it = schema["properties"].begin(); it != schema["properties"].end(); ++it)
    if (!j.contains(it.key()) && it->contains("default")) j[it.key()] = (*it)["default"];
  j["datasets"][0]["root"] = (kData / "voc_tiny").string();
  j["classes"][0]["models"][0] = (kData / "meshes" / "cube.obj").string();
  WriteFileAtomic(dir / "m.json", j.dump(2));
  const auto problems = ValidateManifest(dir / "m.json");
  EXPECT_TRUE(problems.empty()) << problems[0];
  fs::remove_all(dir);
}

// --- The CLI -------------------------------------------------------------------------------------

TEST(ValidateCli, ExitCodes) {
  testing::internal::CaptureStdout();
  const int bad = cli::RunValidate({(kData / "manifests" / "bad" / "elevation_above_90.json").string(),
                                    (kData / "manifests" / "good" / "minimal.json").string()});
  const std::string out = testing::internal::GetCapturedStdout();
  EXPECT_EQ(bad, 2);
  EXPECT_EQ(Lines(out).size(), 1u);
  EXPECT_NE(out.find("/views/elevation/1: 120 is above 90 (degrees)"), std::string::npos);
  EXPECT_EQ(cli::RunValidate({(kData / "manifests" / "good" / "minimal.json").string()}), 0);
  EXPECT_EQ(cli::RunValidate({}), 2);  // MANIFEST is required
}

}  // namespace
}  // namespace viewaug
