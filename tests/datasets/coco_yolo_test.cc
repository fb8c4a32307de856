#include <gtest/gtest.h>

#include "core/error.h"
#include "core/io.h"
#include "datasets_manifest/coco.h"
#include "datasets_manifest/yolo.h"
#include "datasets_manifest/dataset_text.h"
#include "tests/datasets/dataset_test_util.h"

namespace viewaug {
namespace {

std::vector<ImageRecord> Records() {
  ImageRecord a;
  a.id = "000001";
  a.filename = "000001.jpg";
  a.width = 500;
  a.height = 375;
  Object car;
  car.name = "car";
  car.box = {101, 105, 402, 248};  // 302 x 144 px, 0-based columns 100..401
  car.viewpoint = ViewParams{96.15, 7.16, 3.1038, 69.813, 4.2, -0.00291, -0.03715};
  car.shape = ShapeRef{"sh3d:Scopia/van", Eigen::Vector3d(0.9413, 0.95745, 0.91961)};
  a.objects.push_back(car);
  Object whole;  // the whole image
  whole.name = "bus";
  whole.difficult = true;
  whole.box = {1, 1, 500, 375};
  a.objects.push_back(whole);
  ImageRecord b;
  b.id = "000002";
  b.filename = "000002.jpg";
  b.width = 375;
  b.height = 500;
  Object px;  // a single pixel: 0-based (0, 499)
  px.name = "car";
  px.box = {1, 500, 1, 500};
  b.objects.push_back(px);
  ImageRecord c;  // no objects
  c.id = "000003";
  c.filename = "000003.jpg";
  c.width = 10;
  c.height = 10;
  return {a, b, c};
}

TEST(Coco, BoxesAreZeroBasedWithPlusOneWidths) {
  const nlohmann::json j = CocoFromRecords(Records());
  ASSERT_EQ(j["images"].size(), 3u);
  EXPECT_EQ(j["images"][1]["id"], 2);
  EXPECT_EQ(j["images"][1]["file_name"], "000002.jpg");
  EXPECT_EQ(j["images"][1]["width"], 375);
  EXPECT_EQ(j["images"][1]["voc_id"], "000002");
  // Sorted class names: bus = 1, car = 2.
  ASSERT_EQ(j["categories"].size(), 2u);
  EXPECT_EQ(j["categories"][0]["name"], "bus");
  EXPECT_EQ(j["categories"][1]["id"], 2);
  const auto& an = j["annotations"];
  ASSERT_EQ(an.size(), 3u);
  EXPECT_EQ(an[0]["bbox"], nlohmann::json({100.0, 104.0, 302.0, 144.0}));
  EXPECT_EQ(an[0]["area"], 302.0 * 144.0);
  EXPECT_EQ(an[0]["category_id"], 2);
  EXPECT_EQ(an[0]["image_id"], 1);
  EXPECT_EQ(an[0]["iscrowd"], 0);
  EXPECT_EQ(an[0]["viewpoint"]["azimuth"], 96.15);
  EXPECT_EQ(an[0]["viewpoint"]["shift_y"], -0.03715);
  EXPECT_EQ(an[0]["shape"]["model"], "sh3d:Scopia/van");
  EXPECT_EQ(an[1]["bbox"], nlohmann::json({0.0, 0.0, 500.0, 375.0}));
  EXPECT_EQ(an[1]["difficult"], 1);
  EXPECT_FALSE(an[1].contains("viewpoint"));
  EXPECT_EQ(an[2]["bbox"], nlohmann::json({0.0, 499.0, 1.0, 1.0}));
  EXPECT_EQ(an[2]["image_id"], 2);
  EXPECT_EQ(an[2]["id"], 3);
  // Back to VOC: xmin = x + 1, xmax = x + w.
  for (size_t k = 0; k < an.size(); ++k) {
    const auto& r = Records();
    const Box& b = k < 2 ? r[0].objects[k].box : r[1].objects[0].box;
    EXPECT_EQ(an[k]["bbox"][0].get<double>() + 1, b.xmin);
    EXPECT_EQ(an[k]["bbox"][0].get<double>() + an[k]["bbox"][2].get<double>(), b.xmax);
  }
}

TEST(Coco, OptionsAndErrors) {
  CocoOptions o;
  o.skip_difficult = true;
  o.classes = {"car", "bus", "person"};
  const nlohmann::json j = CocoFromRecords(Records(), o);
  EXPECT_EQ(j["annotations"].size(), 2u);
  EXPECT_EQ(j["annotations"][0]["category_id"], 1);
  EXPECT_EQ(j["categories"].size(), 3u);
  o.classes = {"car"};
  o.skip_difficult = false;
  try {
    CocoFromRecords(Records(), o);
    FAIL();
  } catch (const InputError& e) {
    EXPECT_EQ(std::string(e.what()), "image 000001: object class 'bus' is not in the COCO class list");
  }
  o.classes = {"car", "car"};
  std::string why;
  EXPECT_FALSE(o.Check(&why));
  EXPECT_EQ(why, "CocoOptions.classes: 'car' is empty or listed twice");
  test::TempDir dir;
  WriteCoco(dir.path() / "a.json", Records());
  EXPECT_EQ(nlohmann::json::parse(ReadFile(dir.path() / "a.json")), CocoFromRecords(Records()));
}

TEST(Yolo, NormalisedCentresFollowPlusOneConvention) {
  const auto r = Records();
  const std::vector<std::string> classes = {"bus", "car"};
  // car: cx = (100 + 302 / 2) / 500 = 251 / 500, cy = (104 + 72) / 375, w = 302 / 500.
  EXPECT_EQ(YoloLabels(r[0], classes),
            "1 0.502 0.4693333333333333 0.604 0.384\n"
            "0 0.5 0.5 1 1\n");
  EXPECT_EQ(0.4693333333333333, 176.0 / 375.0);
  EXPECT_EQ(YoloLabels(r[0], classes, /*skip_difficult=*/true),
            "1 0.502 0.4693333333333333 0.604 0.384\n");
  // The single pixel (0-based column 0, row 499) of a 375 x 500 image.
  EXPECT_EQ(YoloLabels(r[1], classes), Str("1 ", FormatNumber(0.5 / 375), " 0.999 ",
                                           FormatNumber(1.0 / 375), " 0.002\n"));
  EXPECT_EQ(YoloLabels(r[2], classes), "");
}

TEST(Yolo, WritesLabelsClassesAndYaml) {
  test::TempDir dir;
  WriteYolo(dir.path(), Records());
  EXPECT_EQ(ReadFile(dir.path() / "classes.txt"), "bus\ncar\n");
  EXPECT_EQ(ReadFile(dir.path() / "labels/000003.txt"), "");
  EXPECT_EQ(ReadFile(dir.path() / "labels/000001.txt"), YoloLabels(Records()[0], {"bus", "car"}));
  const std::string yaml = ReadFile(dir.path() / "data.yaml");
  EXPECT_NE(yaml.find("nc: 2\nnames:\n  0: \"bus\"\n  1: \"car\"\n"), std::string::npos) << yaml;
  EXPECT_NE(yaml.find("train: \"images\""), std::string::npos);
  YoloOptions o;
  o.classes = {"car"};
  EXPECT_THROW(WriteYolo(dir.path(), Records(), o), InputError);
}


// Two classes, given in a non-sorted order, plus a listed class without objects: each line
// carries its object's position in the list, and data.yaml / classes.txt list all three.
TEST(Yolo, TwoClassesEachLineUsesItsClassIndex) {
  ImageRecord r;
  r.id = "m1";
  r.filename = "m1.jpg";
  r.width = 100;
  r.height = 50;
  const std::vector<std::pair<std::string, Box>> objects = {
      {"chair", {1, 1, 10, 10}}, {"car", {11, 1, 20, 10}}, {"chair", {21, 1, 30, 10}},
      {"car", {31, 11, 40, 50}}};
  for (const auto& [name, box] : objects) {
    Object o;
    o.name = name;
    o.box = box;
    r.objects.push_back(o);
  }
  YoloOptions o;
  o.classes = {"sofa", "car", "chair"};  // sofa 0 (no object), car 1, chair 2
  test::TempDir dir;
  WriteYolo(dir.path(), {r}, o);
  // Hand-computed: chair 1..10 -> cx 5 / 100, cy 5 / 50, w 0.1, h 0.2; car 11..20 -> cx 0.15;
  // chair 21..30 -> cx 0.25; car x 31..40, y 11..50 -> cx 0.35, cy 30 / 50, h 40 / 50.
  EXPECT_EQ(ReadFile(dir.path() / "labels/m1.txt"),
            "2 0.05 0.1 0.1 0.2\n"
            "1 0.15 0.1 0.1 0.2\n"
            "2 0.25 0.1 0.1 0.2\n"
            "1 0.35 0.6 0.1 0.8\n");
  EXPECT_EQ(ReadFile(dir.path() / "classes.txt"), "sofa\ncar\nchair\n");
  const std::string yaml = ReadFile(dir.path() / "data.yaml");
  EXPECT_NE(yaml.find("nc: 3\nnames:\n  0: \"sofa\"\n  1: \"car\"\n  2: \"chair\"\n"),
            std::string::npos)
      << yaml;
  // Without a list: sorted names, car 0, chair 1.
  test::TempDir dir2;
  WriteYolo(dir2.path(), {r});
  EXPECT_EQ(ReadFile(dir2.path() / "labels/m1.txt"),
            "1 0.05 0.1 0.1 0.2\n"
            "0 0.15 0.1 0.1 0.2\n"
            "1 0.25 0.1 0.1 0.2\n"
            "0 0.35 0.6 0.1 0.8\n");
}

}  // namespace
}  // namespace viewaug
