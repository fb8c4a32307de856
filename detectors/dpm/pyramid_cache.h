// Feature pyramids of training images, kept in memory between the passes of a training run
// (hard-negative mining scores every negative image again in each round) and between the
// models of one experiment, which share their negative images.
#pragma once

#include <cstddef>
#include <cstdint>
#include <filesystem>
#include <functional>
#include <list>
#include <map>
#include <memory>
#include <mutex>
#include <string>
#include <tuple>

#include "detectors/features/fhog.h"

namespace viewaug {

class FhogPyramidCache {
 public:
  // Keeps at most `max_bytes` of feature maps (least recently used dropped first); 0 keeps none.
  explicit FhogPyramidCache(size_t max_bytes) : max_bytes_(max_bytes) {}

  // The pyramid of the image file `path` with `options`: the kept one, or `build()` (which must
  // return BuildPyramid of that image with these options) kept if it fits. A pyramid is a pure
  // function of its image's bytes and options, so whether it was kept never changes a result.
  // The file is identified by its path, size and modification time. Thread-safe; two threads
  // missing the same key both build it (the second one's copy is dropped).
  std::shared_ptr<const FhogPyramid> Get(const std::filesystem::path& path, const PyramidOptions& options,
                                         const std::function<FhogPyramid()>& build);

  struct Stats {
    int64_t hits = 0, misses = 0;
    size_t bytes = 0;  // held now
    size_t entries = 0;
  };
  Stats stats() const;

  static size_t Bytes(const FhogPyramid& p);

 private:
  using Key = std::tuple<std::string, uintmax_t, int64_t, int, int, int, int, int, bool, int, int>;
  struct Entry {
    std::shared_ptr<const FhogPyramid> pyramid;
    size_t bytes = 0;
    std::list<Key>::iterator lru;
  };
  static Key MakeKey(const std::filesystem::path& path, const PyramidOptions& o);

  const size_t max_bytes_;
  mutable std::mutex mu_;
  std::map<Key, Entry> entries_;
  std::list<Key> lru_;  // front: most recently used
  Stats stats_;
};

}  // namespace viewaug
