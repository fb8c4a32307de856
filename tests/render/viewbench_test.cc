// The renderer's camera + the mesh loader's normalisation reproduce the viewbench photos: the
// mask of the photographed Sweet Home 3D car, rendered with the annotation's viewpoint, must
// overlap the benchmark's segmentation (IoU >= 0.9) and its tight box must match the XML box.
// Skips when the benchmark is absent. Overlays go to $TMPDIR/viewaug_viewbench_overlay_ID.png.
#include <filesystem>
#include <fstream>
#include <sstream>

#include <gtest/gtest.h>
#include <opencv2/imgcodecs.hpp>
#include <opencv2/imgproc.hpp>
#include <pugixml.hpp>

#include "augment/mesh/import.h"
#include "augment/render/gbuffer.h"
#include "core/camera.h"
#include "core/error.h"

namespace viewaug {
namespace {

namespace fs = std::filesystem;

const fs::path kRoot = fs::path(VIEWAUG_SHARED_DIR) / "benchmarks" / "viewbench-cars";

std::vector<std::string> FirstIds(const std::string& set, size_t n) {
  std::ifstream in(kRoot / "ImageSets" / "Main" / (set + ".txt"));
  std::vector<std::string> ids;
  std::string id;
  while (ids.size() < n && in >> id) ids.push_back(id);
  return ids;
}

struct Checked {
  int images = 0;
  int skipped = 0;  // models whose catalog is not installed
};

void CheckImage(const std::string& id, Checked* checked) {
  pugi::xml_document doc;
  ASSERT_TRUE(doc.load_file((kRoot / "Annotations" / (id + ".xml")).c_str())) << id;
  const pugi::xml_node ann = doc.child("annotation");
  const int w = ann.child("size").child("width").text().as_int();
  const int h = ann.child("size").child("height").text().as_int();
  const pugi::xml_node obj = ann.child("object");
  ASSERT_TRUE(obj) << id;
  const pugi::xml_node vp = obj.child("viewpoint");
  ViewParams view;
  view.azimuth = vp.child("azimuth").text().as_double();
  view.elevation = vp.child("elevation").text().as_double();
  view.distance = vp.child("distance").text().as_double();
  view.focal_mm = vp.child("focal_mm").text().as_double();
  view.roll = vp.child("roll").text().as_double();
  view.shift_x = vp.child("shift_x").text().as_double();
  view.shift_y = vp.child("shift_y").text().as_double();
  const std::string model = obj.child("shape").child("model").text().as_string();
  std::istringstream st(obj.child("shape").child("stretch").text().as_string());
  Eigen::Vector3f stretch;
  st >> stretch.x() >> stretch.y() >> stretch.z();
  // Only a catalog that is not installed is a reason to skip the image; any error of the
  // loader with the catalog present is a failure (a loader regression must not read as a skip).
  if (model.rfind("sh3d:", 0) == 0) {
    const std::string catalog = model.substr(5, model.find('/') - 5);
    if (!fs::is_regular_file(CatalogPath(catalog))) {
      std::cerr << id << ": skipped, " << CatalogPath(catalog) << " is not installed\n";
      ++checked->skipped;
      return;
    }
  }
  Mesh mesh;
  try {
    mesh = LoadMesh(model);
  } catch (const InputError& e) {
    FAIL() << id << ": " << model << " does not load: " << e.what();
  }
  mesh.Stretch(stretch);
  RenderScene scene(std::move(mesh));
  const Camera cam = CameraFromView(view, scene.WorldBounds().Center().cast<double>(), w, h);
  RenderOptions opt;
  opt.shade = false;
  const GBuffer g = Render(scene, cam, opt);

  const cv::Mat seg = cv::imread((kRoot / "SegmentationObject" / (id + ".png")).string(), cv::IMREAD_UNCHANGED);
  ASSERT_FALSE(seg.empty()) << id;
  ASSERT_EQ(seg.cols, w);
  ASSERT_EQ(seg.rows, h);
  cv::Mat truth;  // OpenCV expands palette PNGs to colours: the car is any non-black pixel
  if (seg.channels() == 1) {
    cv::compare(seg, 1, truth, cv::CMP_EQ);
  } else {
    cv::Mat gray;
    cv::cvtColor(seg, gray, seg.channels() == 4 ? cv::COLOR_BGRA2GRAY : cv::COLOR_BGR2GRAY);
    cv::compare(gray, 0, truth, cv::CMP_GT);
  }
  cv::Mat mine;
  cv::compare(g.mask, 0, mine, cv::CMP_GT);
  const double inter = cv::countNonZero(mine & truth), uni = cv::countNonZero(mine | truth);
  const double iou = inter / std::max(1.0, uni);

  // Overlay: photo, truth outline green, rendered mask red tint.
  cv::Mat photo = cv::imread((kRoot / "JPEGImages" / (id + ".jpg")).string());
  if (!photo.empty()) {
    cv::Mat overlay = photo.clone();
    overlay.setTo(cv::Scalar(0, 0, 255), mine);
    cv::addWeighted(photo, 0.5, overlay, 0.5, 0, overlay);
    std::vector<std::vector<cv::Point>> contours;
    cv::findContours(truth.clone(), contours, cv::RETR_EXTERNAL, cv::CHAIN_APPROX_NONE);
    cv::drawContours(overlay, contours, -1, cv::Scalar(0, 255, 0), 1);
    cv::imwrite((fs::temp_directory_path() / ("viewaug_viewbench_overlay_" + id + ".png")).string(), overlay);
  }
  EXPECT_GE(iou, 0.9) << id << " " << model;
  // Tight box (1-based inclusive, as VOC) vs the annotation.
  const cv::Rect r = cv::boundingRect(mine);
  const pugi::xml_node box = obj.child("bndbox");
  EXPECT_NEAR(r.x + 1, box.child("xmin").text().as_int(), 2) << id;
  EXPECT_NEAR(r.y + 1, box.child("ymin").text().as_int(), 2) << id;
  EXPECT_NEAR(r.x + r.width, box.child("xmax").text().as_int(), 2) << id;
  EXPECT_NEAR(r.y + r.height, box.child("ymax").text().as_int(), 2) << id;
  std::cerr << id << " " << model << " IoU " << iou << " box " << r.x + 1 << " " << r.y + 1 << " "
            << r.x + r.width << " " << r.y + r.height << "\n";
  ++checked->images;
}

TEST(RenderViewbench, MasksLineUpWithThePhotos) {
  if (!fs::exists(kRoot / "Annotations")) GTEST_SKIP() << kRoot << " is absent";
  Checked checked;
  for (const char* set : {"train_side", "test_pos"}) {
    const std::vector<std::string> ids = FirstIds(set, 4);
    ASSERT_EQ(ids.size(), 4u) << kRoot << ": image set " << set << " missing or short";
    for (const std::string& id : ids) CheckImage(id, &checked);
  }
  ASSERT_EQ(checked.images + checked.skipped, 8) << "an image failed before its check";
  if (checked.images == 0) GTEST_SKIP() << "none of the photographed models' catalogs is installed";
  EXPECT_GE(checked.images, 4);
}

}  // namespace
}  // namespace viewaug
