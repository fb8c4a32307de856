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
#include <map>
#include <optional>
#include <stdexcept>
#include <string>
#include <vector>

#include <nlohmann/json_fwd.hpp>

#include "core/error.h"
#include "datasets_manifest/dataset_loader.h"
#include "datasets_manifest/dataset_spec.h"
#include "datasets_manifest/options.h"

namespace viewaug {

namespace fs = std::filesystem;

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
  // classes[].alignment: per class, the "alignment" section with the class's own per-object
  // options (CopyPerObjectAlignment's fields) over it. Classes without one are absent.
  std::map<std::string, AlignmentOptions> class_alignment;
  // classes[].front_rear_vote: the classes whose objects the front/rear vote turns (after every
  // object of the class is aligned, augment/align/front_rear_vote.h), with the class's vote
  // options. Only classes with rear_lights (the flip stage the vote inverts); absent = no vote.
  std::map<std::string, FrontRearVoteOptions> class_vote;
  SynthesisOptions synthesis;
  ViewSamplingOptions views;
  CompositeOptions composite;
  SourceOptions sources;
  OutputOptions output;
  DetectorOptions detector;
  DetectionOptions detection;
  EvaluationOptions evaluation;
  ExperimentOptions experiment;

  // The output folder, resolved against the manifest's folder.
  fs::path OutputDir() const;
  // The alignment options for objects of class `name`: `alignment`, with the class's
  // per-object options when it sets them (class_alignment).
  AlignmentOptions AlignmentFor(const std::string& name) const;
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
// The per-object alignment options (CopyPerObjectAlignment's fields) as the manifest spells
// them: a class's "alignment" in ManifestToJson, and part of the section's.
nlohmann::json PerObjectAlignmentJson(const AlignmentOptions& a);

// The dataset loading options a manifest implies: its classes (so a class without a Pascal3D+
// folder is an error, not a silent lack of viewpoints).
DatasetLoadOptions DatasetLoadOptionsFor(const Manifest& m);


}  // namespace viewaug
