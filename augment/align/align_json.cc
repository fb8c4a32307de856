// The alignment's JSON form (format "viewaug-alignment", version 1): what align writes and
// augment's cache and synthesize read back (align.h).
#include <string>
#include <vector>

#include <nlohmann/json.hpp>

#include "augment/align/align.h"
#include "core/camera_json.h"
#include "core/error.h"
#include "core/io.h"

namespace viewaug {

namespace {
using nlohmann::json;
json MatricesJson(const std::vector<Eigen::Matrix4d>& ms) {
  json a = json::array();
  for (const auto& m : ms) {
    a.push_back(Matrix4ToJson(m));
  }
  return a;
}
json StageJson(const StageResult& s) {
  return {{"name", s.name}, {"shape", s.shape}, {"sample", s.sample}, {"camera", CameraToJson(s.camera)},
          {"scale", {s.scale.x(), s.scale.y(), s.scale.z()}}, {"parts", MatricesJson(s.parts)},
          {"score", s.score}, {"seconds", s.seconds}};
}
std::vector<Eigen::Matrix4d> MatricesFrom(const json& j) {
  std::vector<Eigen::Matrix4d> out;
  for (const auto& v : j) {
    out.push_back(Matrix4FromJson(v));
  }
  return out;
}
}  // namespace

nlohmann::json AlignmentResultToJson(const Alignment& a) {
  json stages = json::array();
  for (const auto& s : a.stages) stages.push_back(StageJson(s));
  return {{"format", "viewaug-alignment"},
          {"version", 1},
          {"aligner_version", kAlignerVersion},  // the code that made it (align.h)
          {"image_id", a.image_id},
          {"object_index", a.object_index},
          {"class", a.class_name},
          {"box", {a.box.xmin, a.box.ymin, a.box.xmax, a.box.ymax}},
          {"width", a.width},
          {"height", a.height},
          {"shape", a.shape_spec},
          {"camera", CameraToJson(a.camera)},
          {"view", ViewToJson(a.view)},
          {"scale", {a.scale.x(), a.scale.y(), a.scale.z()}},
          {"parts", MatricesJson(a.parts)},
          {"mask_seconds", a.mask_seconds},
          {"stages", stages}};
}

Alignment AlignmentResultFromJson(const nlohmann::json& j, const std::string& what) {
  try {
    if (j.at("format").get<std::string>() != "viewaug-alignment")
      throw InputError(Str(what, ": not a viewaug alignment"));
    if (j.at("version").get<int>() != 1) throw InputError(Str(what, ": unsupported alignment version"));
    Alignment a;
    a.image_id = j.at("image_id").get<std::string>();
    a.object_index = j.at("object_index").get<int>();
    a.class_name = j.at("class").get<std::string>();
    const auto& b = j.at("box");
    if (b.size() != 4) throw std::invalid_argument("box needs 4 numbers");
    a.box = {b[0].get<double>(), b[1].get<double>(), b[2].get<double>(), b[3].get<double>()};
    a.width = j.at("width").get<int>();
    a.height = j.at("height").get<int>();
    a.shape_spec = j.at("shape").get<std::string>();
    a.camera = CameraFromJson(j.at("camera"));
    a.view = ViewFromJson(j.at("view"));
    a.scale = Vec3FromJson(j.at("scale"));
    a.parts = MatricesFrom(j.at("parts"));
    a.mask_seconds = j.at("mask_seconds").get<double>();
    for (const auto& s : j.at("stages")) {
      StageResult r;
      r.name = s.at("name").get<std::string>();
      r.shape = s.at("shape").get<int>();
      r.sample = s.at("sample").get<int>();
      r.camera = CameraFromJson(s.at("camera"));
      r.scale = Vec3FromJson(s.at("scale"));
      r.parts = MatricesFrom(s.at("parts"));
      r.score = s.at("score").get<double>();
      r.seconds = s.at("seconds").get<double>();
      a.stages.push_back(r);
    }
    return a;
  } catch (const InputError&) {
    throw;
  } catch (const std::exception& e) {
    throw InputError(Str(what, ": malformed alignment JSON (", e.what(), ")"));
  }
}

void WriteAlignmentJson(const std::string& path, const Alignment& a) {
  WriteFileAtomic(path, AlignmentResultToJson(a).dump(1) + "\n");
}

Alignment ReadAlignmentJson(const std::string& path) {
  const std::string text = ReadFile(path);
  json j;
  try {
    j = json::parse(text);
  } catch (const std::exception& e) {
    throw InputError(Str(path, ": not JSON (", e.what(), ")"));
  }
  return AlignmentResultFromJson(j, path);
}

}  // namespace viewaug
