#include "augment/mesh/zip_reader.h"

#include <zip.h>

#include <algorithm>
#include <cctype>

#include "core/error.h"

namespace viewaug {

namespace {
std::string Lower(std::string s) {
  std::transform(s.begin(), s.end(), s.begin(), [](unsigned char c) { return std::tolower(c); });
  return s;
}
}  // namespace

ZipReader::ZipReader(const std::string& path) : path_(path) {
  int error = 0;
  zip_ = zip_open(path.c_str(), ZIP_RDONLY, &error);
  if (!zip_) {
    zip_error_t ze;
    zip_error_init_with_code(&ze, error);
    const std::string why = zip_error_strerror(&ze);
    zip_error_fini(&ze);
    throw InputError(Str(path, ": cannot open as a zip archive (", why, ")"));
  }
  const zip_int64_t n = zip_get_num_entries(zip_, 0);
  names_.reserve(static_cast<size_t>(std::max<zip_int64_t>(n, 0)));
  for (zip_int64_t i = 0; i < n; ++i) {
    const char* name = zip_get_name(zip_, static_cast<zip_uint64_t>(i), ZIP_FL_ENC_GUESS);
    names_.push_back(name ? name : "");
    by_name_.emplace(names_.back(), names_.size() - 1);
    by_lower_.emplace(Lower(names_.back()), names_.size() - 1);
  }
}

ZipReader::~ZipReader() {
  if (zip_) zip_discard(zip_);
}

std::string ZipReader::NormalizeName(const std::string& name) {
  std::string s = name;
  std::replace(s.begin(), s.end(), '\\', '/');
  std::vector<std::string> parts;
  size_t start = 0;
  while (start <= s.size()) {
    size_t end = s.find('/', start);
    if (end == std::string::npos) end = s.size();
    const std::string part = s.substr(start, end - start);
    if (part == "..") {
      if (!parts.empty()) parts.pop_back();
    } else if (!part.empty() && part != ".") {
      parts.push_back(part);
    }
    start = end + 1;
  }
  std::string out;
  for (size_t i = 0; i < parts.size(); ++i) out += (i ? "/" : "") + parts[i];
  return out;
}

std::optional<std::string> ZipReader::Resolve(const std::string& name) const {
  if (by_name_.count(name)) return name;
  const std::string norm = NormalizeName(name);
  if (by_name_.count(norm)) return norm;
  auto it = by_lower_.find(Lower(norm));
  if (it != by_lower_.end()) return names_[it->second];
  return std::nullopt;
}

std::optional<std::string> ZipReader::Read(const std::string& name) const {
  const auto resolved = Resolve(name);
  if (!resolved) return std::nullopt;
  const size_t index = by_name_.at(*resolved);
  zip_stat_t st;
  zip_stat_init(&st);
  if (zip_stat_index(zip_, index, 0, &st) != 0 || !(st.valid & ZIP_STAT_SIZE))
    throw InputError(Str(path_, ": cannot read entry '", *resolved, "' (", zip_strerror(zip_), ")"));
  // The sizes come from the archive: a few bytes can declare a 4 GB entry (found by sh3f_fuzz,
  // an out-of-memory). Deflate expands at most ~1032:1, and no catalog entry comes near 1 GiB.
  const bool comp_known = (st.valid & ZIP_STAT_COMP_SIZE) != 0;
  if (st.size > (zip_uint64_t{1} << 30) || (comp_known && st.size > st.comp_size * 1032 + 1024))
    throw InputError(Str(path_, ": entry '", *resolved, "' declares ", st.size, " bytes",
                         comp_known ? Str(" from ", st.comp_size, " compressed") : std::string(), " (corrupt or hostile zip)"));
  zip_file_t* f = zip_fopen_index(zip_, index, 0);
  if (!f) throw InputError(Str(path_, ": cannot open entry '", *resolved, "' (", zip_strerror(zip_), ")"));
  std::string data(static_cast<size_t>(st.size), '\0');
  zip_uint64_t done = 0;
  while (done < st.size) {
    const zip_int64_t got = zip_fread(f, data.data() + done, st.size - done);
    if (got <= 0) {
      const std::string why = zip_file_strerror(f);
      zip_fclose(f);
      throw InputError(Str(path_, ": corrupt entry '", *resolved, "' (", why, ")"));
    }
    done += static_cast<zip_uint64_t>(got);
  }
  zip_fclose(f);
  return data;
}

}  // namespace viewaug
