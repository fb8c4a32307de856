#include "tests/pipeline/pipeline_helpers.h"

#include "core/io.h"

namespace viewaug::testing_pipeline {

namespace fs = std::filesystem;

bool HaveData() {
  return fs::exists("/usr/share/sweethome3d/furniture/Scopia.sh3f") &&
         fs::exists("/usr/share/blender/datafiles/studiolights/world/city.exr") &&
         fs::exists("/usr/share/doc/opencv-doc/examples/data/home.jpg");
}

std::map<std::string, std::string> Snapshot(const fs::path& dir) {
  std::map<std::string, std::string> files;
  for (const auto& e : fs::recursive_directory_iterator(dir)) {
    if (!e.is_regular_file()) continue;
    const std::string rel = fs::relative(e.path(), dir).string();
    if (rel == "timing.json") continue;
    files[rel] = ReadFile(e.path());
  }
  return files;
}

nlohmann::json TinyManifest(const fs::path& root, int train_side, int train_neg) {
  return {{"seed", 7},
          {"datasets", {{{"name", "tiny"}, {"format", "generated"}, {"root", (root / "bench").string()},
                         {"generate", {{"models", {"sh3d:Scopia/van"}},
                                       {"envmaps", {"/usr/share/blender/datafiles/studiolights/world/city.exr"}},
                                       {"backgrounds", {"/usr/share/doc/opencv-doc/examples/data/home.jpg"}},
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
  std::string out;
  int n = 0;
  auto add = [&](const std::string& s) {
    if (n++ < 8) out += s + "\n";
  };
  for (const auto& [name, bytes] : a) {
    auto it = b.find(name);
    if (it == b.end()) add("only in the first: " + name);
    else if (it->second != bytes) add("differs: " + name);
  }
  for (const auto& [name, bytes] : b)
    if (!a.count(name)) add("only in the second: " + name);
  if (n > 8) out += std::to_string(n - 8) + " more\n";
  return out;
}

}  // namespace viewaug::testing_pipeline
