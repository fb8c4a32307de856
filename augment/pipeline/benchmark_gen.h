// Makes a rare-viewpoint benchmark in PASCAL VOC layout with the renderer's photo mode, the way
// viewbench-cars was made (shared/benchmarks/viewbench-cars/README.md) but with our own
// renderer and from Debian packages only: the embedded demo's dataset ("format": "generated").
//
// Sets: train_side (azimuth 90 or 270 +- 8, elevation 0-8), train_full (canonical azimuths +-
// 12, elevation half-normal sigma 8), train_neg (no objects), test_pos
// (azimuth uniform 0-360, elevation uniform 0-60), test_neg, test = test_pos + test_neg,
// test_rare = test_pos with elevation >= rare_elevation + test_neg, test_common = the other
// positives + test_neg; plus <class>_<set>.txt. Every object carries its exact <viewpoint>
// and <shape> (model, stretch); SegmentationObject/<id>.png holds 1 on the object.
// Each image is made from Rng(DeriveSeed(seed, "generate:<set>", index)), so the output is
// byte-identical for any thread count.
#pragma once

#include <filesystem>
#include <string>

#include "datasets_manifest/dataset_spec.h"

namespace viewaug {

struct GenerateOptions {
  uint64_t seed = 0;
  int ao_samples = 16;
  int supersample = 2;   // 1 or 2 (2x2)
  bool quiet = false;    // no progress output
  bool Check(std::string* why) const;
};

// Writes the benchmark described by `spec` under `root` (created). When `root` already holds
// a complete benchmark made from the same spec and seed (a stamp file records them), returns
// without work. Throws InputError for unreadable models, light probes or backgrounds.
// Returns the number of images written (0 when reused).
int GenerateBenchmark(const GeneratedDatasetSpec& spec, const std::filesystem::path& root,
                      const GenerateOptions& options);

}  // namespace viewaug
