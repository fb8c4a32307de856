// augment on a format "pascal3d" dataset (issue 21): the objects' viewpoints come from the
// Pascal3D+ records (the VOC XMLs here have none), alignment.source "annotation" uses them, and
// output.formats "pascal3d" writes a record for every image of the augmented set that agrees
// with its VOC annotation.
#include <gtest/gtest.h>

#include <nlohmann/json.hpp>

#include "augment/pipeline/augment.h"
#include "augment/pipeline/benchmark_gen.h"
#include "core/error.h"
#include "core/io.h"
#include "core/log.h"
#include "datasets_manifest/pascal3d.h"
#include "datasets_manifest/voc.h"
#include "tests/pipeline/pipeline_helpers.h"
#include "tests/testing/testutil.h"

namespace viewaug {
namespace {

using testing_pipeline::HaveData;

TEST(AugmentPascal3d, ViewpointsFromRecordsAndRecordsWritten) {
  if (!HaveData()) GTEST_SKIP() << "needs sweethome3d-furniture, blender-data, opencv-doc (scripts/setup.sh)";
  SetLogLevel(LogLevel::kWarning);
  testutil::TempDir dir("augment_p3d");
  const fs::path root = dir.path();
  // The generated benchmark, then a copy whose XMLs lose their viewpoints, with records holding them.
  nlohmann::json j = testing_pipeline::TinyManifest(root);
  WriteFileAtomic(root / "gen.json", j.dump(2));
  const Manifest gen = LoadManifest(root / "gen.json");
  GenerateOptions g;
  g.seed = gen.seed;
  GenerateBenchmark(*gen.datasets[0].generate, gen.datasets[0].root, g);
  const fs::path voc = root / "voc", p3d = root / "p3d";
  fs::copy(root / "bench", voc, fs::copy_options::recursive);
  const VocDataset truth = LoadVocDataset(root / "bench", "train_side");
  ASSERT_EQ(truth.images.size(), 3u);
  WritePascal3dRecords(p3d, truth.images, {"car"});
  for (ImageRecord r : truth.images) {
    for (Object& o : r.objects) o.viewpoint.reset();
    WriteVocAnnotation(voc / "Annotations" / (r.id + ".xml"), r);
  }

  j["datasets"] = {{{"name", "tiny"}, {"format", "pascal3d"}, {"root", voc.string()}, {"pascal3d", p3d.string()}}};
  j["output"] = {{"dir", (root / "out").string()}, {"formats", {"voc", "pascal3d"}}};
  WriteFileAtomic(root / "m.json", j.dump(2));
  const Manifest m = LoadManifest(root / "m.json");
  AugmentRunOptions o;
  o.quiet = true;
  const AugmentSummary s = RunAugmentation(m, o);
  EXPECT_EQ(s.skipped, 0) << (s.problems.empty() ? "" : s.problems[0]);
  EXPECT_EQ(s.views_written, 9);

  // The alignments used the records' viewpoints (= the generator's, through both conversions).
  const fs::path out = root / "out";
  for (const ImageRecord& r : truth.images) {
    const auto a = nlohmann::json::parse(ReadFile(out / "align" / (r.id + "_0.json")));
    const ViewParams& v = *r.objects[0].viewpoint;
    EXPECT_NEAR(a["view"]["azimuth"].get<double>(), v.azimuth, 1e-9) << r.id;
    EXPECT_NEAR(a["view"]["elevation"].get<double>(), v.elevation, 1e-9) << r.id;
    EXPECT_NEAR(a["view"]["distance"].get<double>(), v.distance, 1e-9) << r.id;
    EXPECT_NEAR(a["view"]["focal_mm"].get<double>(), v.focal_mm, 1e-9) << r.id;
    EXPECT_NEAR(a["view"]["shift_x"].get<double>(), v.shift_x, 1e-12) << r.id;
  }
  // Every image of the augmented set has a record that says what its VOC annotation says.
  const VocDataset all = LoadVocDataset(out, "train_side+synth", {.read = {}, .check_images = true});
  ASSERT_EQ(all.images.size(), 12u);
  for (const ImageRecord& x : all.images) {
    const ImageRecord y = ReadPascal3dAnnotation(out / "PASCAL3D" / "Annotations" / "car_pascal" / (x.id + ".mat"));
    EXPECT_EQ(y.filename, x.filename);
    EXPECT_EQ(y.width, x.width);
    ASSERT_EQ(y.objects.size(), x.objects.size()) << x.id;
    for (size_t k = 0; k < x.objects.size(); ++k) {
      const Object &a = x.objects[k], &b = y.objects[k];
      EXPECT_EQ(a.name, b.name);
      EXPECT_EQ(a.box.xmin, b.box.xmin);
      EXPECT_EQ(a.box.ymax, b.box.ymax);
      EXPECT_EQ(a.truncated, b.truncated);
      ASSERT_EQ(a.viewpoint.has_value(), b.viewpoint.has_value()) << x.id;
      if (!a.viewpoint) continue;
      EXPECT_NEAR(a.viewpoint->azimuth, b.viewpoint->azimuth, 1e-9) << x.id;
      EXPECT_NEAR(a.viewpoint->elevation, b.viewpoint->elevation, 1e-9) << x.id;
      EXPECT_NEAR(a.viewpoint->focal_mm, b.viewpoint->focal_mm, 1e-9) << x.id;
      EXPECT_NEAR(a.viewpoint->roll, b.viewpoint->roll, 1e-9) << x.id;
      EXPECT_NEAR(a.viewpoint->shift_y, b.viewpoint->shift_y, 1e-12) << x.id;
      ASSERT_EQ(a.shape.has_value(), b.shape.has_value()) << x.id;
      if (a.shape) {
        EXPECT_EQ(a.shape->model, b.shape->model);
      }
    }
  }
}

}  // namespace
}  // namespace viewaug
