// Shared helpers of `viewaug build-db` and `viewaug align`: default file locations and the
// whitening statistics (learned once and saved, then reused).
#pragma once

#include <string>
#include <vector>

#include "augment/align/align.h"
#include "augment/align/shapeview_db.h"
#include "datasets_manifest/manifest.h"
#include "detectors/lda/whitening.h"

namespace viewaug {

// alignment.database resolved against the manifest's folder, or OUTPUT/shapeview.db.
std::string AlignDatabasePath(const Manifest& m);
// alignment.lda_stats resolved likewise, or OUTPUT/lda_stats.bin.
std::string AlignStatsPath(const Manifest& m);
// The manifest's environment map for alignment renders (render.envmap, default blender-data's
// forest.exr when installed, else "" = white sky).
std::string AlignEnvmap(const Manifest& m);
DatabaseBuildOptions AlignBuildOptions(const Manifest& m);
// The fine and part stages' cost options for objects of `cls` aligned with `options`
// (Manifest::AlignmentFor): the box-fit weight (alignment.box_fit) and, for a class with
// rear_lights, the red-rear-light front/rear check (AlignCostOptions::WithRearLightsCheck).
AlignCostOptions ClassCostOptions(const ClassSpec& cls, const AlignmentOptions& options);
// The shapes `viewaug build-db` makes of the manifest: every class's models, in order, with the
// class's part count.
std::vector<ShapeViewShape> ManifestShapes(const Manifest& m);
// Throws InputError (naming `path` and the first difference, and saying to run build-db again)
// unless `db` holds exactly ManifestShapes(m): a database built for other models, classes or
// part counts would align objects to shapes the manifest does not list.
void CheckDatabaseMatchesManifest(const ShapeViewDatabase& db, const Manifest& m, const std::string& path);
// The shape-view database at `path` for the manifest's objects: InputError when there is none
// (run build-db first) or when it is not the manifest's (CheckDatabaseMatchesManifest).
ShapeViewDatabase LoadManifestDatabase(const Manifest& m, const std::string& path);
// Loads `path`, or learns the statistics (alignment.lda_photos or DefaultLdaPhotos(), random
// blob masks; LdaLearnOptions defaults, max_offset 30) and writes them there.
LdaStats LoadOrLearnLdaStats(const Manifest& m, const std::string& path, bool verbose);

}  // namespace viewaug
