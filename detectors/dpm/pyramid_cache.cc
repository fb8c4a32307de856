#include "detectors/dpm/pyramid_cache.h"

#include <system_error>

namespace viewaug {

size_t FhogPyramidCache::Bytes(const FhogPyramid& p) {
  size_t b = sizeof(FhogPyramid);
  for (const auto& l : p.levels) b += sizeof(FhogLevel) + l.map.data.size() * sizeof(float);
  return b;
}

FhogPyramidCache::Key FhogPyramidCache::MakeKey(const std::filesystem::path& path, const PyramidOptions& o) {
  std::error_code ec;
  const uintmax_t size = std::filesystem::file_size(path, ec);
  const auto mtime = std::filesystem::last_write_time(path, ec);
  return Key{path.string(), ec ? 0 : size, ec ? 0 : static_cast<int64_t>(mtime.time_since_epoch().count()),
             o.cell_size, o.interval, o.pad_x, o.pad_y, o.min_level_cells, o.truncation_channel,
             static_cast<int>(o.resize), o.first_level};
}

std::shared_ptr<const FhogPyramid> FhogPyramidCache::Get(const std::filesystem::path& path,
                                                         const PyramidOptions& options,
                                                         const std::function<FhogPyramid()>& build) {
  if (max_bytes_ == 0) return std::make_shared<const FhogPyramid>(build());
  const Key key = MakeKey(path, options);
  {
    std::lock_guard<std::mutex> lock(mu_);
    auto it = entries_.find(key);
    if (it != entries_.end()) {
      lru_.splice(lru_.begin(), lru_, it->second.lru);
      ++stats_.hits;
      return it->second.pyramid;
    }
    ++stats_.misses;
  }
  auto pyr = std::make_shared<const FhogPyramid>(build());
  const size_t bytes = Bytes(*pyr);
  std::lock_guard<std::mutex> lock(mu_);
  if (bytes > max_bytes_ || entries_.count(key)) return pyr;
  while (stats_.bytes + bytes > max_bytes_ && !lru_.empty()) {
    auto victim = entries_.find(lru_.back());
    stats_.bytes -= victim->second.bytes;
    entries_.erase(victim);
    lru_.pop_back();
  }
  lru_.push_front(key);
  entries_[key] = Entry{pyr, bytes, lru_.begin()};
  stats_.bytes += bytes;
  stats_.entries = entries_.size();
  return pyr;
}

FhogPyramidCache::Stats FhogPyramidCache::stats() const {
  std::lock_guard<std::mutex> lock(mu_);
  Stats s = stats_;
  s.entries = entries_.size();
  return s;
}

}  // namespace viewaug
