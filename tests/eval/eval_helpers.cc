#include "tests/eval/eval_helpers.h"

#include "tests/testing/testutil.h"

namespace viewaug::testing_eval {

nlohmann::json TinyExperimentManifest(const std::filesystem::path& root, int seed, int views, bool pilot) {
  nlohmann::json experiment = {
      {"components", {1}},
      {"rows", {{{"name", "Side"}, {"train", {"train_side"}}},
                {{"name", "Side+synth"}, {"train", {"train_side"}}, {"synth", true}}}}};
  if (pilot) experiment["pilot"] = true;
  return {{"seed", seed},
          {"datasets",
           {{{"name", "tiny"},
             {"format", "generated"},
             {"root", (root / "bench").string()},
             {"generate",
              {{"models", {"sh3d:Scopia/van"}},
               {"envmaps", {testutil::kCityEnvmap}},
               {"backgrounds", {testutil::kHomeJpg}},
               {"size", {240, 180}},
               {"train_side", 3},
               {"train_neg", 3},
               {"test_pos", 4},
               {"test_neg", 2}}}}}},
          {"classes", {{{"name", "car"}, {"models", {"sh3d:Scopia/suv"}}}}},
          {"sets", {{"augment", {"train_side"}}, {"negatives", {"train_neg"}}}},
          {"alignment", {{"source", "annotation"}}},
          {"synthesis", {{"method", "reflectance-map"}, {"resolution", 240}}},
          {"render", {{"ao_samples", 4}}},
          {"views", {{"count", views}, {"elevation", {20, 60}}}},
          {"composite", {{"mode", "paste-inpainted"}}},
          {"output", {{"dir", "augment"}}},
          {"detector", {{"components", 1}, {"parts", 0}, {"latent_iterations", 1}, {"mining_rounds", 1}}},
          {"evaluation", {{"metrics", {"voc07"}}, {"test_sets", {"test", "test_rare"}}}},
          {"experiment", experiment}};
}

std::string ExperimentCommand(const std::filesystem::path& root) {
  return std::string(VIEWAUG_BINARY) + " experiment " + (root / "m.json").string() + " --out " +
         (root / "out").string() + " --quiet 2>&1";
}

}  // namespace viewaug::testing_eval
