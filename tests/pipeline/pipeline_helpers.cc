#include "tests/pipeline/pipeline_helpers.h"

#include "core/io.h"
#include "tests/testing/testutil.h"

namespace viewaug::testing_pipeline {

namespace fs = std::filesystem;

bool HaveData() { return testutil::HaveSceneData(); }

std::map<std::string, std::string> Snapshot(const fs::path& dir) { return testutil::Snapshot(dir, {"timing.json"}); }

nlohmann::json TinyManifest(const fs::path& root, int train_side, int train_neg) {
  return {{"seed", 7},
          {"datasets", {{{"name", "tiny"}, {"format", "generated"}, {"root", (root / "bench").string()},
                         {"generate", {{"models", {"sh3d:Scopia/van"}},
                                       {"envmaps", {testutil::kCityEnvmap}},
                                       {"backgrounds", {testutil::kHomeJpg}},
                                       {"size", {160, 120}}, {"train_side", train_side}, {"train_neg", train_neg},
                                       {"test_pos", 0}, {"test_neg", 0}}}}}},
          {"classes", {{{"name", "car"}, {"models", {"sh3d:Scopia/suv"}}}}},
          {"sets", {{"augment", {"train_side"}}}},
          {"alignment", {{"source", "annotation"}}},
          {"synthesis", {{"method", "reflectance-map"}, {"resolution", 160}}},
          {"render", {{"ao_samples", 4}}},
          {"views", {{"count", 3}, {"elevation", {20, 60}}}},
          {"composite", {{"mode", "paste-inpainted"}}},
          {"output", {{"dir", "out"}, {"formats", {"voc", "coco", "yolo"}}}}};
}

std::string SnapshotDiff(const std::map<std::string, std::string>& a, const std::map<std::string, std::string>& b) {
  return testutil::SnapshotDiff(a, b);
}

}  // namespace viewaug::testing_pipeline
