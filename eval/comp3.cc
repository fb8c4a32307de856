#include "eval/comp3.h"

#include <charconv>
#include <cmath>
#include <cstdlib>

#include "core/error.h"

namespace viewaug::eval {

namespace {

bool IsSpace(char c) { return c == ' ' || c == '\t' || c == '\r' || c == '\v' || c == '\f'; }

std::vector<std::string> SplitFields(const std::string& line) {
  std::vector<std::string> fields;
  size_t i = 0;
  while (i < line.size()) {
    while (i < line.size() && IsSpace(line[i])) ++i;
    const size_t start = i;
    while (i < line.size() && !IsSpace(line[i])) ++i;
    if (i > start) fields.push_back(line.substr(start, i - start));
  }
  return fields;
}

// strtod accepts "nan" / "inf": parse, then reject non-finite values with their own message.
double ParseNumber(const std::string& field, const char* what, const std::string& where) {
  char* end = nullptr;
  const double v = std::strtod(field.c_str(), &end);
  if (end == field.c_str() || *end != '\0')
    throw InputError(Str(where, ": ", what, " '", field, "' is not a number"));
  if (std::isnan(v)) throw InputError(Str(where, ": ", what, " is NaN"));
  if (!std::isfinite(v))  // "inf", or out of range (1e999)
    throw InputError(Str(where, ": ", what, " '", field, "' is not finite"));
  return v;
}

void AppendShortest(std::string* out, double v) {
  char buf[64];
  auto res = std::to_chars(buf, buf + sizeof(buf), v);
  VA_CHECK(res.ec == std::errc(), "to_chars failed");
  out->append(buf, res.ptr);
}

}  // namespace

std::vector<Detection> ParseComp3(const std::string& text, const std::string& source) {
  std::vector<Detection> dets;
  size_t pos = 0;
  int line_no = 0;
  while (pos < text.size()) {
    size_t eol = text.find('\n', pos);
    if (eol == std::string::npos) eol = text.size();
    const std::string line = text.substr(pos, eol - pos);
    pos = eol + 1;
    ++line_no;
    const std::vector<std::string> f = SplitFields(line);
    if (f.empty()) continue;
    const std::string where = Str(source, ":", line_no);
    if (f.size() != 6)
      throw InputError(Str(where, ": expected 6 fields (image_id score x1 y1 x2 y2), got ",
                           f.size()));
    Detection d;
    d.image_id = f[0];
    d.score = ParseNumber(f[1], "score", where);
    d.box.xmin = ParseNumber(f[2], "x1", where);
    d.box.ymin = ParseNumber(f[3], "y1", where);
    d.box.xmax = ParseNumber(f[4], "x2", where);
    d.box.ymax = ParseNumber(f[5], "y2", where);
    if (d.box.xmax < d.box.xmin)
      throw InputError(Str(where, ": x2 = ", f[4], " is less than x1 = ", f[2]));
    if (d.box.ymax < d.box.ymin)
      throw InputError(Str(where, ": y2 = ", f[5], " is less than y1 = ", f[3]));
    dets.push_back(std::move(d));
  }
  return dets;
}

std::vector<Detection> ReadComp3(const fs::path& path) {
  return ParseComp3(ReadFile(path), path.string());
}

std::string FormatComp3(const std::vector<Detection>& detections) {
  std::string out;
  out.reserve(detections.size() * 48);
  for (const Detection& d : detections) {
    VA_CHECK(!d.image_id.empty(), "empty image id");
    for (char c : d.image_id) VA_CHECK(!IsSpace(c) && c != '\n', "image id with whitespace: ", d.image_id);
    out += d.image_id;
    for (double v : {d.score, d.box.xmin, d.box.ymin, d.box.xmax, d.box.ymax}) {
      out += ' ';
      AppendShortest(&out, v);
    }
    out += '\n';
  }
  return out;
}

void WriteComp3(const fs::path& path, const std::vector<Detection>& detections) {
  WriteFileAtomic(path, FormatComp3(detections));
}

}  // namespace viewaug::eval
