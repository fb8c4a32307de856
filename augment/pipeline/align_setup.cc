#include "augment/pipeline/align_setup.h"

#include <algorithm>
#include <filesystem>
#include <iostream>

#include "core/error.h"

namespace viewaug {

namespace {
std::string Resolve(const Manifest& m, const std::string& p, const char* fallback) {
  if (p.empty()) return (m.OutputDir() / fallback).string();
  const fs::path f(p);
  return (f.is_absolute() ? f : m.dir / f).string();
}
}  // namespace

std::string AlignDatabasePath(const Manifest& m) { return Resolve(m, m.alignment.database, "shapeview.db"); }
std::string AlignStatsPath(const Manifest& m) { return Resolve(m, m.alignment.lda_stats, "lda_stats.bin"); }

std::string AlignEnvmap(const Manifest& m) {
  if (!m.render.envmap.empty()) return m.render.envmap;
  const std::string d = "/usr/share/blender/datafiles/studiolights/world/forest.exr";
  std::error_code ec;
  return fs::is_regular_file(d, ec) ? d : "";
}

DatabaseBuildOptions AlignBuildOptions(const Manifest& m) {
  DatabaseBuildOptions bo;
  bo.envmap = AlignEnvmap(m);
  bo.envmap_rotation = m.render.envmap_rotation;
  bo.ao_samples = std::min(m.render.ao_samples, 8);
  return bo;
}

AlignCostOptions ClassCostOptions(const ClassSpec& cls, const AlignmentOptions& options) {
  AlignCostOptions c = cls.rear_lights ? AlignCostOptions().WithRearLightsCheck() : AlignCostOptions();
  c.box_fit_weight = options.box_fit;
  return c;
}

LdaStats LoadOrLearnLdaStats(const Manifest& m, const std::string& path, bool verbose) {
  if (fs::exists(path)) return LoadLdaStats(path);
  const std::vector<std::string> photos =
      m.alignment.lda_photos.empty() ? DefaultLdaPhotos() : m.alignment.lda_photos;
  if (photos.empty())
    throw InputError("no photos for the LDA statistics: install opencv-doc or set alignment.lda_photos");
  LdaLearnOptions o;
  o.seed = m.seed;
  if (verbose) std::cout << "learning LDA statistics from " << photos.size() << " photos\n";
  LdaStats s;
  s.image = LearnImageStats(photos, o);
  s.mask = LearnMaskStats(o);
  SaveLdaStats(path, s);
  if (verbose) std::cout << "wrote " << path << "\n";
  return s;
}

}  // namespace viewaug
