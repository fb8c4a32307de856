// The layering rules of the source tree, checked from the #include lines of every library file
// (issue 17). Each file belongs to one layer by its path; a layer may include itself and the
// layers below it:
//
//   core         core/
//   datasets     datasets_manifest/ (readers, writers, dataset specs)       -> core
//   detectors    detectors/                                                 -> datasets
//   eval         eval/ (the scorer)                                         -> datasets
//   augment      augment/ algorithms and the manifest-free pipeline stages  -> detectors
//   manifest     datasets_manifest/manifest*, options.h                     -> augment, eval
//   pipeline     augment/pipeline/augment.*, finalize.*, aligners.*,
//                align_setup.* (the job)                                    -> manifest
//   experiment   experiment/                                                -> pipeline
//   apps         apps/                                                      -> everything
//
// So an algorithm never includes the manifest, the scorer never includes the renderer or the
// detector, and no folder includes one above it. tests/, benchmarks/ and fuzz/ are exempt.
#include <gtest/gtest.h>

#include <filesystem>
#include <fstream>
#include <map>
#include <regex>
#include <set>
#include <sstream>
#include <string>
#include <vector>

#include "core/io.h"
#include "tests/testing/testutil.h"

namespace viewaug {
namespace {

namespace fs = std::filesystem;

// The layer of a source file given its path relative to the source root ("" = not checked).
std::string LayerOf(const std::string& rel) {
  auto starts = [&](const char* p) { return rel.rfind(p, 0) == 0; };
  if (starts("core/")) return "core";
  if (starts("datasets_manifest/")) {
    for (const char* m : {"datasets_manifest/manifest.", "datasets_manifest/manifest_", "datasets_manifest/options."})
      if (starts(m)) return "manifest";
    return "datasets";
  }
  if (starts("detectors/")) return "detectors";
  if (starts("eval/")) return "eval";
  if (starts("augment/")) {
    for (const char* p : {"augment/pipeline/augment.", "augment/pipeline/finalize.",
                          "augment/pipeline/aligners.", "augment/pipeline/align_setup."})
      if (starts(p)) return "pipeline";
    return "augment";
  }
  if (starts("experiment/")) return "experiment";
  if (starts("apps/")) return "apps";
  return "";
}

// What each layer may include (itself included).
const std::map<std::string, std::set<std::string>>& Allowed() {
  static const std::map<std::string, std::set<std::string>> kAllowed = {
      {"core", {"core"}},
      {"datasets", {"core", "datasets"}},
      {"detectors", {"core", "datasets", "detectors"}},
      {"eval", {"core", "datasets", "eval"}},
      {"augment", {"core", "datasets", "detectors", "augment"}},
      {"manifest", {"core", "datasets", "detectors", "eval", "augment", "manifest"}},
      {"pipeline", {"core", "datasets", "detectors", "eval", "augment", "manifest", "pipeline"}},
      {"experiment", {"core", "datasets", "detectors", "eval", "augment", "manifest", "pipeline", "experiment"}},
      {"apps", {"core", "datasets", "detectors", "eval", "augment", "manifest", "pipeline", "experiment", "apps"}},
  };
  return kAllowed;
}

// Every include of a project header that breaks the rules, as "FILE:LINE: LAYER includes HEADER (LAYER)".
std::vector<std::string> LayeringViolations(const fs::path& root) {
  std::vector<std::string> out;
  const std::regex include_re(R"re(^\s*#\s*include\s*"([^"]+)")re");
  for (const char* top : {"core", "datasets_manifest", "detectors", "eval", "augment", "experiment", "apps"}) {
    if (!fs::is_directory(root / top)) continue;
    for (const auto& e : fs::recursive_directory_iterator(root / top)) {
      const std::string ext = e.path().extension().string();
      if (!e.is_regular_file() || (ext != ".h" && ext != ".cc")) continue;
      const std::string rel = fs::relative(e.path(), root).generic_string();
      const std::string layer = LayerOf(rel);
      if (layer.empty()) continue;
      std::ifstream in(e.path());
      std::string line;
      for (int n = 1; std::getline(in, line); ++n) {
        std::smatch m;
        if (!std::regex_search(line, m, include_re)) continue;
        const std::string target = LayerOf(m[1]);
        if (target.empty()) continue;  // a generated or third-party header
        if (!Allowed().at(layer).count(target))
          out.push_back(rel + ":" + std::to_string(n) + ": " + layer + " includes " + m[1].str() + " (" + target + ")");
      }
    }
  }
  return out;
}

std::string Join(const std::vector<std::string>& v) {
  std::string s;
  for (const auto& x : v) s += x + "\n";
  return s;
}

TEST(Layering, TheSourceTreeFollowsTheRules) {
  const fs::path root = VIEWAUG_SOURCE_DIR;
  ASSERT_TRUE(fs::is_directory(root / "core")) << root;
  const auto v = LayeringViolations(root);
  EXPECT_TRUE(v.empty()) << Join(v);
}

// The check can fail: a copy of a few real files with one planted include is caught, and only
// that include.
TEST(Layering, APlantedIncludeIsCaught) {
  const fs::path src = VIEWAUG_SOURCE_DIR;
  testutil::TempDir dir("layering");
  const fs::path root = dir.path();
  for (const char* f : {"augment/synth/synth.h", "eval/ap.h", "datasets_manifest/manifest.h", "core/camera.h"}) {
    fs::create_directories((root / f).parent_path());
    fs::copy_file(src / f, root / f);
  }
  ASSERT_TRUE(LayeringViolations(root).empty()) << Join(LayeringViolations(root));
  // An algorithm including the manifest, and the scorer including the renderer.
  WriteFileAtomic(root / "augment/synth/synth.h",
                  ReadFile(src / "augment/synth/synth.h") + "\n#include \"datasets_manifest/manifest.h\"\n");
  WriteFileAtomic(root / "eval/ap.h", ReadFile(src / "eval/ap.h") + "\n#include \"augment/render/scene.h\"\n");
  const auto v = LayeringViolations(root);
  ASSERT_EQ(v.size(), 2u) << Join(v);
  EXPECT_NE(Join(v).find("augment/synth/synth.h"), std::string::npos) << Join(v);
  EXPECT_NE(Join(v).find("augment includes datasets_manifest/manifest.h (manifest)"), std::string::npos) << Join(v);
  EXPECT_NE(Join(v).find("eval includes augment/render/scene.h (augment)"), std::string::npos) << Join(v);
}

}  // namespace
}  // namespace viewaug
