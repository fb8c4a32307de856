// The JSON manifest that drives viewaug: datasets and image sets, classes and their CAD models,
// negatives, the options of every stage and the seed (schema: schema/manifest.schema.json).
//
// Loading fills the Options structs of datasets_manifest/options.h and reports every problem
// as one line "FILE:/json/pointer: message", e.g.
//   m.json:/views/elevation/1: 120 is above 90 (degrees)
// Unknown keys are errors; relative paths resolve against the manifest's folder; a missing file
// is reported with its resolved path.
#pragma once

#include <cstdint>
#include <filesystem>
#include <optional>
#include <stdexcept>
#include <string>
#include <vector>

#include <nlohmann/json_fwd.hpp>

#include "core/error.h"
#include "datasets_manifest/options.h"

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
};

// An image set of a dataset, e.g. {"viewbench", "train_side"}.
struct SetRef {
  std::string dataset;
  std::string set;
  std::string ToString() const { return dataset + ":" + set; }
};

struct Manifest {
  fs::path file;  // absolute path of the manifest
  fs::path dir;   // its folder: relative paths resolve here
  int version = 1;
  std::string name;
  uint64_t seed = 0;
  int threads = 0;  // 0 = all cores
  fs::path sh3d_root = kDefaultSh3dRoot;
  std::vector<DatasetSpec> datasets;
  std::vector<ClassSpec> classes;
  std::vector<SetRef> augment_sets;   // objects of these sets get novel views
  std::vector<SetRef> negative_sets;  // images without the classes (training negatives)
  RenderSettings render;
  AlignmentOptions alignment;
  SynthesisOptions synthesis;
  ViewSamplingOptions views;
  CompositeOptions composite;
  SourceOptions sources;
  OutputOptions output;
  DetectorOptions detector;
  EvaluationOptions evaluation;
  ExperimentOptions experiment;

  // The output folder, resolved against the manifest's folder.
  fs::path OutputDir() const;
  // The dataset called `name`; throws InputError when there is none.
  const DatasetSpec& Dataset(const std::string& name) const;
  // Parses "SET" (first dataset) or "DATASET:SET".
  SetRef ParseSetRef(const std::string& text) const;
};

// Thrown by LoadManifest: every problem found, each a complete "FILE:/pointer: message" line
// (what() joins them with newlines). Bad input, so an InputError.
class ManifestError : public InputError {
 public:
  explicit ManifestError(std::vector<std::string> problems);
  const std::vector<std::string>& problems() const { return problems_; }

 private:
  std::vector<std::string> problems_;
};

struct ManifestLoadOptions {
  bool check_files = true;  // report missing files, folders, image sets and catalogs
};

// Reads and validates a manifest. Throws ManifestError listing every problem.
Manifest LoadManifest(const fs::path& path, const ManifestLoadOptions& options = {});

// Same, returning the problems instead of throwing (empty = valid).
std::vector<std::string> ValidateManifest(const fs::path& path, Manifest* out = nullptr,
                                          const ManifestLoadOptions& options = {});

// The manifest as JSON with every default filled in (for provenance and `validate --print`).
nlohmann::json ManifestToJson(const Manifest& m);

// The image-set names a generated dataset provides.
std::vector<std::string> GeneratedSetNames();

}  // namespace viewaug
