// Shared by the eval tests that run `viewaug experiment` on a tiny generated benchmark.
#pragma once

#include <filesystem>
#include <string>

#include <nlohmann/json.hpp>

namespace viewaug::testing_eval {

// A manifest for `viewaug experiment` on a tiny generated benchmark under root/bench: the
// Debian van sh3d:Scopia/van photographed at 240x180 over home.jpg (3 side views, 3
// negatives, 4 test positives, 2 test negatives), the class's CAD model sh3d:Scopia/suv,
// annotation alignment, reflectance-map synthesis at 240 px with `views` views per object,
// a root-only one-component DPM, VOC07 on test and test_rare, rows Side and Side+synth for
// N = 1, and the paper's pilot rows when `pilot`. Requires testutil::HaveSceneData().
nlohmann::json TinyExperimentManifest(const std::filesystem::path& root, int seed, int views, bool pilot);

// The command line running `viewaug experiment root/m.json --out root/out --quiet` (stderr
// folded into stdout).
std::string ExperimentCommand(const std::filesystem::path& root);

}  // namespace viewaug::testing_eval
