#include "detectors/dpm/model.h"

#include <algorithm>
#include <cstring>

#include <nlohmann/json.hpp>

#include "core/error.h"
#include "core/io.h"

namespace viewaug {

int DpmModel::num_parts() const {
  return components.empty() ? 0 : static_cast<int>(components[0].parts.size());
}
int DpmModel::max_root_rows() const {
  int m = 0;
  for (const auto& c : components) m = std::max(m, c.root.rows);
  return m;
}
int DpmModel::max_root_cols() const {
  int m = 0;
  for (const auto& c : components) m = std::max(m, c.root.cols);
  return m;
}

DpmComponent Mirror(const DpmComponent& c) {
  DpmComponent m;
  m.root = FlipFhog(c.root);
  m.bias = c.bias;
  m.mirror_of = c.mirror_of;
  for (const DpmPart& p : c.parts) {
    DpmPart q;
    q.filter = FlipFhog(p.filter);
    q.anchor_x = 2 * c.root.cols - p.anchor_x - p.filter.cols;
    q.anchor_y = p.anchor_y;
    q.def = {-p.def[0], p.def[1], p.def[2], p.def[3]};
    m.parts.push_back(std::move(q));
  }
  return m;
}

void SyncMirrors(DpmModel* model) {
  for (auto& c : model->components) {
    if (c.mirror_of < 0) continue;
    const int base = c.mirror_of;
    std::vector<double> keep = c.bbox_coef;
    c = Mirror(model->components[base]);
    c.mirror_of = base;
    c.bbox_coef = std::move(keep);
  }
}

namespace {

using nlohmann::json;

json Shape(const FhogMap& m) { return json::array({m.rows, m.cols, m.channels}); }

void AppendFloats(const FhogMap& m, std::string* out) {
  const size_t n = m.data.size() * sizeof(float);
  const size_t at = out->size();
  out->resize(at + n);
  std::memcpy(out->data() + at, m.data.data(), n);  // x86: little-endian
}

}  // namespace

std::string SerializeDpmModel(const DpmModel& model) {
  json h;
  h["format"] = DpmModel::kFormat;
  h["version"] = DpmModel::kVersion;
  h["class"] = model.class_name;
  h["cell_size"] = model.cell_size;
  h["interval"] = model.interval;
  h["pad"] = json::array({model.pad_x, model.pad_y});
  h["bias_feature"] = model.bias_feature;
  h["min_quadratic"] = model.min_quadratic;
  h["threshold"] = model.threshold;
  h["pyramid_resize"] = model.pyramid_resize == PyramidResize::kArea ? "area" : "linear";
  json comps = json::array();
  size_t floats = 0;
  for (const auto& c : model.components) {
    json jc;
    jc["root"] = Shape(c.root);
    jc["bias"] = c.bias;
    jc["mirror_of"] = c.mirror_of;
    jc["bbox_coef"] = c.bbox_coef;
    json parts = json::array();
    floats += c.root.data.size();
    for (const auto& p : c.parts) {
      parts.push_back({{"size", Shape(p.filter)},
                       {"anchor", json::array({p.anchor_x, p.anchor_y})},
                       {"def", json::array({p.def[0], p.def[1], p.def[2], p.def[3]})}});
      floats += p.filter.data.size();
    }
    jc["parts"] = parts;
    comps.push_back(jc);
  }
  h["components"] = comps;
  h["float_count"] = floats;
  std::string out = h.dump() + "\n";
  for (const auto& c : model.components) {
    AppendFloats(c.root, &out);
    for (const auto& p : c.parts) AppendFloats(p.filter, &out);
  }
  return out;
}

void WriteDpmModel(const std::filesystem::path& path, const DpmModel& model) {
  WriteFileAtomic(path, SerializeDpmModel(model));
}

DpmModel ParseDpmModel(const std::string& bytes, const std::string& src) {
  const size_t nl = bytes.find('\n');
  if (nl == std::string::npos) throw InputError(Str(src, ": not a viewaug DPM model (no header line)"));
  json h;
  try {
    h = json::parse(bytes.substr(0, nl));
  } catch (const std::exception& e) {
    throw InputError(Str(src, ": model header is not JSON: ", e.what()));
  }
  DpmModel m;
  size_t offset = nl + 1;
  try {
    if (!h.is_object() || h.value("format", std::string()) != DpmModel::kFormat)
      throw InputError(Str(src, ": not a viewaug DPM model (format is not '", DpmModel::kFormat, "')"));
    const int version = h.at("version").get<int>();
    if (version > DpmModel::kVersion)
      throw InputError(Str(src, ": model format version ", version,
                           " is newer than this build reads (", DpmModel::kVersion, ")"));
    if (version < 1) throw InputError(Str(src, ": bad model format version ", version));
    m.class_name = h.at("class").get<std::string>();
    m.cell_size = h.at("cell_size").get<int>();
    m.interval = h.at("interval").get<int>();
    m.pad_x = h.at("pad").at(0).get<int>();
    m.pad_y = h.at("pad").at(1).get<int>();
    m.bias_feature = h.at("bias_feature").get<double>();
    m.min_quadratic = h.at("min_quadratic").get<double>();
    m.threshold = h.at("threshold").get<double>();
    if (version == 1) {
      m.pyramid_resize = PyramidResize::kArea;
    } else {
      const std::string r = h.at("pyramid_resize").get<std::string>();
      if (r == "area")
        m.pyramid_resize = PyramidResize::kArea;
      else if (r == "linear")
        m.pyramid_resize = PyramidResize::kLinear;
      else
        throw InputError(Str(src, ": pyramid_resize '", r, "' is neither 'area' nor 'linear'"));
    }
    const json& count = h.at("float_count");
    if (!count.is_number_unsigned() && !(count.is_number_integer() && count.get<int64_t>() >= 0))
      throw InputError(Str(src, ": float_count ", count.dump(), " is not a non-negative integer"));
    const size_t expected = count.get<size_t>();
    // Compare without multiplying: a huge float_count must not wrap around.
    const size_t have = bytes.size() - offset;
    if (have % sizeof(float) != 0 || have / sizeof(float) != expected)
      throw InputError(Str(src, ": model has ", have, " bytes of filters, header says ", expected, " floats"));
    auto read_map = [&](const json& shape) {
      const int r = shape.at(0).get<int>(), c = shape.at(1).get<int>(), ch = shape.at(2).get<int>();
      if (r < 1 || c < 1 || r > 4096 || c > 4096 || (ch != kFhogChannels && ch != kFhogChannels + 1))
        throw InputError(Str(src, ": bad filter shape [", r, ", ", c, ", ", ch, "]"));
      // Check the size against the bytes left before allocating: a header may claim filters of
      // up to 4096 x 4096 x 32 floats (2 GiB) that the file does not hold.
      const size_t n = static_cast<size_t>(r) * static_cast<size_t>(c) * static_cast<size_t>(ch) * sizeof(float);
      if (n > bytes.size() - offset) throw InputError(Str(src, ": filter data is truncated"));
      FhogMap f(r, c, ch);
      std::memcpy(f.data.data(), bytes.data() + offset, n);
      offset += n;
      return f;
    };
    const json& comps = h.at("components");
    for (const json& jc : comps) {
      DpmComponent c;
      c.root = read_map(jc.at("root"));
      c.bias = jc.at("bias").get<double>();
      c.mirror_of = jc.at("mirror_of").get<int>();
      c.bbox_coef = jc.at("bbox_coef").get<std::vector<double>>();
      for (const json& jp : jc.at("parts")) {
        DpmPart p;
        p.filter = read_map(jp.at("size"));
        p.anchor_x = jp.at("anchor").at(0).get<int>();
        p.anchor_y = jp.at("anchor").at(1).get<int>();
        for (int k = 0; k < 4; ++k) p.def[k] = jp.at("def").at(k).get<double>();
        if (p.filter.channels != c.root.channels)
          throw InputError(Str(src, ": part and root filters have different channel counts"));
        c.parts.push_back(std::move(p));
      }
      m.components.push_back(std::move(c));
    }
    for (size_t k = 0; k < m.components.size(); ++k) {
      const int mo = m.components[k].mirror_of;
      if (mo < -1 || mo >= static_cast<int>(m.components.size()) || mo == static_cast<int>(k))
        throw InputError(Str(src, ": component ", k, " mirrors a missing component ", mo));
    }
  } catch (const InputError&) {
    throw;
  } catch (const std::exception& e) {
    throw InputError(Str(src, ": model header is malformed: ", e.what()));
  }
  if (m.components.empty()) throw InputError(Str(src, ": model has no components"));
  return m;
}

DpmModel ReadDpmModel(const std::filesystem::path& path) {
  return ParseDpmModel(ReadFile(path), path.string());
}

}  // namespace viewaug
