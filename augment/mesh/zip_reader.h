// Read-only access to the entries of a zip archive in memory (libzip), for Sweet Home 3D
// catalogs: nothing is unpacked to disk.
#pragma once

#include <optional>
#include <string>
#include <unordered_map>
#include <vector>

struct zip;

namespace viewaug {

class ZipReader {
 public:
  // Opens `path` read-only. Throws InputError("PATH: ...") when it is missing or not a zip.
  explicit ZipReader(const std::string& path);
  ~ZipReader();
  ZipReader(const ZipReader&) = delete;
  ZipReader& operator=(const ZipReader&) = delete;

  const std::string& path() const { return path_; }
  // Entry names in archive order (folders end with '/').
  const std::vector<std::string>& names() const { return names_; }
  // The stored name matching `name` exactly, else after normalising (backslashes, "./",
  // "..", a leading '/'), else case-insensitively; nullopt when there is none.
  std::optional<std::string> Resolve(const std::string& name) const;
  // The bytes of an entry resolved as above; nullopt when absent. Throws InputError on a
  // corrupt entry. Not thread-safe (one reader per thread).
  std::optional<std::string> Read(const std::string& name) const;

  // "a/b/../c\\d" -> "a/c/d", without leading '/' or "./".
  static std::string NormalizeName(const std::string& name);

 private:
  std::string path_;
  struct zip* zip_ = nullptr;
  std::vector<std::string> names_;
  std::unordered_map<std::string, size_t> by_name_;   // exact name -> index
  std::unordered_map<std::string, size_t> by_lower_;  // lower-case name -> first index
};

}  // namespace viewaug
