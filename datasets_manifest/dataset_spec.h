// What a manifest says about its data: datasets (VOC, Pascal3D+ or generated), classes with
// their CAD models, and image-set references. Plain structs of the datasets layer, so that the
// dataset readers and the benchmark generator need not know the manifest.
#pragma once

#include <filesystem>
#include <optional>
#include <string>
#include <vector>

namespace viewaug {

namespace fs = std::filesystem;

// Where `sh3d:CATALOG/FOLDER` references are looked up by default.
inline constexpr const char* kDefaultSh3dRoot = "/usr/share/sweethome3d/furniture";

// A benchmark the toolkit generates itself with the renderer's photo mode ("format": "generated"),
// e.g. the embedded demo. Written to the dataset's root (usually under the output folder).
struct GeneratedDatasetSpec {
  std::vector<std::string> models;      // photographed objects (sh3d: references or mesh paths)
  std::vector<std::string> envmaps;     // light probes (EXR paths, resolved)
  std::vector<std::string> backgrounds; // background photos (resolved files, globs expanded)
  std::string class_name = "car";
  int width = 500, height = 375;
  int train_side = 20;   // side views (azimuth 90/270 +- 8, elevation 0-8)
  int train_full = 0;    // photographer's viewpoints (canonical azimuths, elevation half-normal, sigma 8)
  int train_neg = 40;    // images without the class
  int test_pos = 60;     // uniform azimuth 0-360, elevation 0-60
  int test_neg = 30;
  double rare_elevation = 30.0;  // test_rare = test_pos with elevation >= this, + test_neg
};

struct DatasetSpec {
  std::string name;
  std::string format = "voc";  // voc | pascal3d | generated
  fs::path root;               // VOC layout root (JPEGImages, Annotations, ImageSets)
  fs::path pascal3d;           // Pascal3D+ root (format pascal3d): Annotations/<class>_pascal/*.mat
  std::optional<GeneratedDatasetSpec> generate;
};

struct ClassSpec {
  std::string name;
  // CAD models: "sh3d:CATALOG/FOLDER" references (kept as written) and resolved mesh paths
  // (globs expanded, sorted).
  std::vector<std::string> models;
  int parts = 8;  // per-part alignment: parts per shape
  // The class has red lights at its rear (cars): the paper's alignment then checks each
  // object's front against its rear by them (augment/align/cues.h, AlignCostOptions::
  // flip_red_margin; issue 22). Off by default.
  bool rear_lights = false;
};

// An image set of a dataset, e.g. {"viewbench", "train_side"}.
struct SetRef {
  std::string dataset;
  std::string set;
  std::string ToString() const { return dataset + ":" + set; }
};

// The image-set names a generated dataset provides.
inline std::vector<std::string> GeneratedSetNames() {
  return {"train_side", "train_full", "train_neg", "test_pos", "test_neg", "test", "test_rare", "test_common"};
}

}  // namespace viewaug
