// Issue 21's acceptance: viewbench-multi's Pascal3D+ records (written by scipy, not by us),
// converted to our camera (Pascal3dToView) and rendered with the object's <shape> model from
// the VOC XML of the same image, reproduce the SegmentationObject silhouettes of the
// non-occluded, non-truncated objects: mean IoU >= 0.95 for cars, >= 0.88 for chairs (the
// benchmark's README: non-first objects carry the look-at approximation Pascal3D+ makes, and a
// chair's thin legs make every pixel of edge count). Skips when the benchmark is absent.
#include <filesystem>
#include <map>
#include <memory>

#include <gtest/gtest.h>
#include <opencv2/core.hpp>

#include "augment/mesh/import.h"
#include "augment/render/gbuffer.h"
#include "core/camera.h"
#include "core/error.h"
#include "datasets_manifest/pascal3d.h"
#include "datasets_manifest/voc.h"

namespace viewaug {
namespace {

namespace fs = std::filesystem;

const fs::path kRoot = fs::path(VIEWAUG_SHARED_DIR) / "benchmarks" / "viewbench-multi";

TEST(Pascal3dSilhouettes, RecordViewpointsReproduceTheMasks) {
  const fs::path ann = kRoot / "PASCAL3D" / "Annotations";
  if (!fs::is_directory(ann)) GTEST_SKIP() << ann << " is absent";
  std::map<std::string, std::unique_ptr<Mesh>> meshes;  // by model (nullptr: cannot load)
  struct Stat {
    double sum = 0;
    int n = 0;
    double worst = 1;
    std::string worst_id;
  };
  std::map<std::string, Stat> stats;
  int records = 0, skipped_models = 0;
  for (const std::string cls : {"car", "chair"}) {
    std::vector<fs::path> files;
    for (const auto& e : fs::directory_iterator(ann / (cls + "_pascal")))
      if (e.path().extension() == ".mat") files.push_back(e.path());
    std::sort(files.begin(), files.end());
    ASSERT_FALSE(files.empty()) << cls;
    for (const fs::path& file : files) {
      const Pascal3dRecord rec = ReadPascal3dRecord(file);
      ++records;
      const std::string id = file.stem().string();
      const ImageRecord voc = ReadVocAnnotation(kRoot / "Annotations" / (id + ".xml"));
      ASSERT_EQ(rec.width, voc.width) << file;
      ASSERT_EQ(rec.height, voc.height) << file;
      const cv::Mat index = ReadIndexMask(kRoot / "SegmentationObject" / (id + ".png"));
      for (const Pascal3dObject& p : rec.objects) {
        if (p.cls != cls) continue;
        ASSERT_TRUE(p.viewpoint.has_value()) << file;
        // The VOC object this record object annotates: same class, same box.
        int k = -1;
        for (int i = 0; i < static_cast<int>(voc.objects.size()); ++i) {
          const Object& o = voc.objects[i];
          if (o.name == cls && o.box.xmin == p.bbox.xmin && o.box.ymin == p.bbox.ymin &&
              o.box.xmax == p.bbox.xmax && o.box.ymax == p.bbox.ymax)
            k = i;
        }
        ASSERT_GE(k, 0) << file << ": no VOC object with the record's box";
        const Object& o = voc.objects[k];
        EXPECT_EQ(o.truncated, p.truncated) << file;
        EXPECT_EQ(o.occluded, p.occluded) << file;
        if (o.truncated || o.occluded || p.viewpoint->distance == 0) continue;
        ASSERT_TRUE(o.shape.has_value()) << id;
        auto it = meshes.find(o.shape->model);
        if (it == meshes.end()) {
          std::unique_ptr<Mesh> m;
          try {
            m = std::make_unique<Mesh>(LoadMesh(o.shape->model));
          } catch (const InputError& e) {
            std::cerr << o.shape->model << ": skipped, " << e.what() << "\n";  // catalog not installed
          }
          it = meshes.emplace(o.shape->model, std::move(m)).first;
        }
        if (!it->second) {
          ++skipped_models;
          continue;
        }
        Mesh mesh = *it->second;
        mesh.Stretch(o.shape->stretch.cast<float>());
        RenderScene scene(std::move(mesh));
        const ViewParams view = Pascal3dToView(*p.viewpoint, rec.width, rec.height);
        const Camera cam = CameraFromView(view, scene.WorldBounds().Center().cast<double>(), rec.width, rec.height);
        RenderOptions opt;
        opt.shade = false;
        const GBuffer g = Render(scene, cam, opt);
        cv::Mat mine, truth;
        cv::compare(g.mask, 0, mine, cv::CMP_GT);
        cv::compare(index, k + 1, truth, cv::CMP_EQ);
        const double inter = cv::countNonZero(mine & truth), uni = cv::countNonZero(mine | truth);
        const double iou = inter / std::max(1.0, uni);
        Stat& s = stats[cls];
        s.sum += iou;
        ++s.n;
        if (iou < s.worst) s.worst = iou, s.worst_id = Str(id, " object ", k + 1);
      }
    }
  }
  // Every record of the folder was read (the listing, not a figure from the README).
  EXPECT_GT(records, 0);
  if (stats.empty()) GTEST_SKIP() << "none of the photographed models' catalogs is installed";
  const std::map<std::string, double> bound = {{"car", 0.95}, {"chair", 0.88}};
  for (const auto& [cls, s] : stats) {
    const double mean = s.sum / s.n;
    std::cerr << cls << ": " << s.n << " objects, mean IoU " << mean << ", worst " << s.worst << " (" << s.worst_id
              << "), " << skipped_models << " skipped for a missing model\n";
    EXPECT_GE(mean, bound.at(cls)) << cls;
  }
  EXPECT_EQ(stats.size(), 2u);
}

}  // namespace
}  // namespace viewaug
