// Shared by the pipeline tests: data checks, output snapshots and a tiny generated benchmark.
#pragma once

#include <filesystem>
#include <map>
#include <string>

#include <nlohmann/json.hpp>

namespace viewaug::testing_pipeline {

// True when the Debian data packages the generated benchmark needs are installed.
bool HaveData();

// Every file under `dir` (relative path -> bytes), except the run's timing.json.
std::map<std::string, std::string> Snapshot(const std::filesystem::path& dir);

// A manifest of a tiny generated benchmark under `root` (sh3d:Scopia/van photographed at
// 160x120 over home.jpg, `train_side` side views and `train_neg` negatives; the class's CAD
// model sh3d:Scopia/suv), annotation alignment, reflectance-map synthesis, 3 views each.
nlohmann::json TinyManifest(const std::filesystem::path& root, int train_side = 3, int train_neg = 1);

// Differences between two snapshots ("" when equal): the first few names that differ.
std::string SnapshotDiff(const std::map<std::string, std::string>& a, const std::map<std::string, std::string>& b);

}  // namespace viewaug::testing_pipeline
