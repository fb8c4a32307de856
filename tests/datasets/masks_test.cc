// Instance masks out: COCO RLE (coco_rle.h), COCO segmentation/area from index masks, VOC
// SegmentationObject/SegmentationClass palette PNGs, and the VOC flags that go with them.
#include <random>

#include <gtest/gtest.h>
#include <opencv2/imgcodecs.hpp>
#include <opencv2/imgproc.hpp>

#include "core/error.h"
#include "core/io.h"
#include "datasets_manifest/coco.h"
#include "datasets_manifest/coco_rle.h"
#include "datasets_manifest/voc.h"
#include "tests/datasets/dataset_test_util.h"

namespace viewaug {
namespace {

using test::TempDir;

cv::Mat MaskFromRows(const std::vector<std::vector<int>>& rows) {
  cv::Mat m(static_cast<int>(rows.size()), static_cast<int>(rows[0].size()), CV_8UC1);
  for (int y = 0; y < m.rows; ++y)
    for (int x = 0; x < m.cols; ++x) m.at<uint8_t>(y, x) = uint8_t(rows[y][x]);
  return m;
}

bool SameMask(const cv::Mat& a, const cv::Mat& b) {
  if (a.size() != b.size() || a.type() != b.type()) return false;
  return a.empty() || cv::countNonZero(a != b) == 0;
}

TEST(CocoRle, HandComputedColumnMajorRuns) {
  // Column-major 0 0 | 1 0 | 1 1: runs of 0s 2, 1s 1, 0s 1, 1s 2.
  const cv::Mat a = MaskFromRows({{0, 1, 1}, {0, 0, 1}});
  const CocoRle ra = EncodeRle(a);
  EXPECT_EQ(ra.height, 2);
  EXPECT_EQ(ra.width, 3);
  EXPECT_EQ(ra.counts, (std::vector<uint32_t>{2, 1, 1, 2}));
  EXPECT_EQ(ra.Area(), 3);
  // First pixel set: the list starts with an empty run of 0s. Column-major 1 1 0 | 0 1 0.
  const cv::Mat b = MaskFromRows({{1, 0}, {1, 1}, {0, 0}});
  const CocoRle rb = EncodeRle(b);
  EXPECT_EQ(rb.counts, (std::vector<uint32_t>{0, 2, 2, 1, 1}));
  EXPECT_EQ(RleToJson(rb), nlohmann::json::parse(R"({"counts": [0, 2, 2, 1, 1], "size": [3, 2]})"));
  // Row-major reading would give 1 0 1 1 0 0 = [0, 1, 1, 2, 2]: make sure it is not that.
  EXPECT_NE(rb.counts, (std::vector<uint32_t>{0, 1, 1, 2, 2}));
  // Compressed (maskApi.c): 0 -> '0', 2 -> '2', 2 -> '2', then differences to the count two
  // before: 1 - 2 = -1 -> 31 + 48 = 'O', 1 - 2 = -1 -> 'O'.
  EXPECT_EQ(RleCountsToString(rb.counts), "022OO");
  // 100 = 3 * 32 + 4: low group 4 with the continuation bit (4 | 32) + 48 = 'T', then 3 -> '3'.
  // 16 sets the sign bit of its group, so it needs a second group: (16 | 32) + 48 = '`', '0'.
  EXPECT_EQ(RleCountsToString({100, 16}), "T3`0");
  EXPECT_EQ(RleCountsFromString("T3`0", "t"), (std::vector<uint32_t>{100, 16}));
  EXPECT_EQ(RleCountsFromString("022OO", "t"), rb.counts);
}

TEST(CocoRle, RoundTripsRandomAndEdgeMasks) {
  std::mt19937 rng(7);
  std::vector<cv::Mat> masks;
  masks.push_back(cv::Mat(0, 0, CV_8UC1));
  masks.push_back(cv::Mat(5, 7, CV_8UC1, cv::Scalar(0)));    // empty
  masks.push_back(cv::Mat(5, 7, CV_8UC1, cv::Scalar(255)));  // full
  masks.push_back(cv::Mat(1, 1, CV_8UC1, cv::Scalar(1)));    // 1 pixel, set
  masks.push_back(cv::Mat(1, 1, CV_8UC1, cv::Scalar(0)));    // 1 pixel, clear
  cv::Mat last(9, 13, CV_8UC1, cv::Scalar(0));
  last.at<uint8_t>(8, 12) = 255;  // only the last pixel
  masks.push_back(last);
  for (const cv::Size s : {cv::Size(1, 17), cv::Size(17, 1), cv::Size(31, 23), cv::Size(500, 375),
                           cv::Size(3, 2)}) {
    for (const double p : {0.02, 0.5, 0.97}) {
      cv::Mat m(s, CV_8UC1);
      std::bernoulli_distribution bit(p);
      for (int y = 0; y < m.rows; ++y)
        for (int x = 0; x < m.cols; ++x) m.at<uint8_t>(y, x) = bit(rng) ? 255 : 0;
      masks.push_back(m);
    }
    cv::Mat blobs(s, CV_8UC1, cv::Scalar(0));  // long runs: counts above 31 need several groups
    cv::rectangle(blobs, cv::Rect(s.width / 4, s.height / 4, s.width / 2 + 1, s.height / 2 + 1),
                  cv::Scalar(255), cv::FILLED);
    masks.push_back(blobs);
  }
  for (size_t i = 0; i < masks.size(); ++i) {
    SCOPED_TRACE(i);
    const cv::Mat& m = masks[i];
    const CocoRle rle = EncodeRle(m);
    EXPECT_EQ(rle.Area(), m.empty() ? 0 : cv::countNonZero(m));
    int64_t sum = 0;
    for (size_t k = 0; k < rle.counts.size(); ++k) {
      sum += rle.counts[k];
      if (k > 0) {
        EXPECT_GT(rle.counts[k], 0u);
      }
    }
    EXPECT_EQ(sum, int64_t(m.rows) * m.cols);
    const cv::Mat binary = m.empty() ? m : cv::Mat(m != 0);
    EXPECT_TRUE(SameMask(DecodeRle(rle), binary));
    for (const bool compressed : {false, true}) {
      const nlohmann::json j = RleToJson(rle, compressed);
      EXPECT_EQ(j["counts"].is_string(), compressed);
      const CocoRle back = RleFromJson(nlohmann::json::parse(j.dump()), "test");
      EXPECT_EQ(back.counts, rle.counts);
      EXPECT_EQ(back.height, m.rows);
      EXPECT_EQ(back.width, m.cols);
    }
  }
}

TEST(CocoRle, MalformedJsonIsInputError) {
  for (const auto& [text, msg] : std::vector<std::pair<std::string, std::string>>{
           {R"({"counts": [1, 2]})", "with \"counts\" and \"size\""},
           {R"({"counts": [1, 2], "size": [2]})", "is not [height, width]"},
           {R"({"counts": [1, 2], "size": [-1, 3]})", "is not [height, width]"},
           {R"({"counts": [1, 2], "size": [2, 2]})", "counts sum to 3, not height * width = 4"},
           {R"({"counts": [1, -2], "size": [1, 1]})", "counts[1] -2 is not a non-negative"},
           {R"({"counts": "0~", "size": [1, 1]})", "hold the character '~'"},
           {R"({"counts": "T", "size": [1, 1]})", "end inside a number"},
           {R"({"counts": "0O", "size": [1, 1]})", "is -1 (not a run length)"},
           {R"({"counts": 3, "size": [1, 1]})", "neither a list nor a string"}}) {
    SCOPED_TRACE(text);
    try {
      RleFromJson(nlohmann::json::parse(text), "a.json: annotation 3");
      ADD_FAILURE() << "no error";
    } catch (const InputError& e) {
      const std::string what = e.what();
      EXPECT_EQ(what.rfind("a.json: annotation 3: ", 0), 0u) << what;
      EXPECT_NE(what.find(msg), std::string::npos) << what;
    }
  }
  CocoRle bad;
  bad.height = 2;
  bad.width = 2;
  bad.counts = {1, 1};
  EXPECT_THROW(DecodeRle(bad), InputError);
}

// An image with three objects of two classes: a car (index 1) partly covered by a chair
// (index 2), a car (index 3) with no visible pixel, and a void border.
ImageRecord ThreeObjects() {
  ImageRecord r;
  r.id = "img1";
  r.filename = "img1.jpg";
  r.width = 40;
  r.height = 30;
  for (const char* name : {"car", "chair", "car"}) {
    Object o;
    o.name = name;
    r.objects.push_back(o);
  }
  r.objects[0].box = {3, 4, 22, 20};   // 0-based x 2..21, y 3..19
  r.objects[1].box = {16, 11, 31, 26};
  r.objects[1].occluded = true;
  r.objects[2].box = {30, 2, 35, 6};
  r.objects[2].difficult = true;
  return r;
}
cv::Mat ThreeObjectsMask() {
  cv::Mat m(30, 40, CV_8UC1, cv::Scalar(0));
  m(cv::Rect(2, 3, 20, 17)).setTo(1);   // 340 px ...
  m(cv::Rect(15, 10, 16, 16)).setTo(2);  // ... of which 7 x 10 = 70 go to the chair: 270
  m.row(29).setTo(255);                  // void
  return m;
}

TEST(CocoMasks, SegmentationAndAreaFromIndexMask) {
  const std::vector<ImageRecord> records = {ThreeObjects(), test::SampleRecord("img2")};
  CocoOptions o;
  o.classes = {"car", "chair", "person", "sofa"};  // sofa has no object: still a category
  o.instance_masks = [](const ImageRecord& r) {
    return r.id == "img1" ? ThreeObjectsMask() : cv::Mat();
  };
  const nlohmann::json j = CocoFromRecords(records, o);
  ASSERT_EQ(j["categories"].size(), 4u);
  EXPECT_EQ(j["categories"][3]["name"], "sofa");
  EXPECT_EQ(j["categories"][3]["id"], 4);
  const auto& an = j["annotations"];
  ASSERT_EQ(an.size(), 5u);
  // Car 1: 20 x 17 = 340 px minus the chair's 7 x 10 overlap (x 15..21, y 10..19).
  EXPECT_EQ(an[0]["area"], 270.0);
  EXPECT_EQ(an[0]["bbox"], nlohmann::json({2.0, 3.0, 20.0, 17.0}));  // from the VOC box
  EXPECT_EQ(an[1]["area"], 256.0);
  EXPECT_EQ(an[1]["category_id"], 2);
  const cv::Mat mask = ThreeObjectsMask();
  for (int k = 0; k < 2; ++k) {
    const CocoRle rle = RleFromJson(an[k]["segmentation"], "annotation");
    EXPECT_EQ(rle.height, 30);
    EXPECT_EQ(rle.width, 40);
    cv::Mat expected = mask == (k + 1);
    EXPECT_TRUE(SameMask(DecodeRle(rle), expected)) << k;
  }
  // Car 3 has no pixel: no segmentation, the box area.
  EXPECT_EQ(an[2]["segmentation"], nlohmann::json::array());
  EXPECT_EQ(an[2]["area"], 6.0 * 5.0);
  // img2 has no mask: box areas, empty segmentations.
  EXPECT_EQ(an[3]["segmentation"], nlohmann::json::array());
  EXPECT_EQ(an[3]["area"], 302.0 * 144.0);
  // Skipping the difficult car 3 keeps indices tied to the record's order, not the output's.
  o.skip_difficult = true;
  const nlohmann::json s = CocoFromRecords(records, o);
  EXPECT_EQ(s["annotations"][1]["area"], 256.0);
  // Compressed counts decode to the same mask.
  o.compressed_rle = true;
  const nlohmann::json c = CocoFromRecords(records, o);
  ASSERT_TRUE(c["annotations"][0]["segmentation"]["counts"].is_string());
  EXPECT_EQ(RleFromJson(c["annotations"][0]["segmentation"], "c").counts,
            RleFromJson(j["annotations"][0]["segmentation"], "j").counts);
}

TEST(CocoMasks, BadMasksAreInputErrors) {
  const std::vector<ImageRecord> records = {ThreeObjects()};
  CocoOptions o;
  auto expect_error = [&](const cv::Mat& m, const std::string& msg) {
    o.instance_masks = [m](const ImageRecord&) { return m; };
    try {
      CocoFromRecords(records, o);
      ADD_FAILURE() << msg;
    } catch (const InputError& e) {
      EXPECT_EQ(std::string(e.what()).rfind("image img1: index mask ", 0), 0u) << e.what();
      EXPECT_NE(std::string(e.what()).find(msg), std::string::npos) << e.what();
    }
  };
  expect_error(cv::Mat(30, 41, CV_8UC1, cv::Scalar(0)), "is 41 x 30, the image 40 x 30");
  expect_error(cv::Mat(30, 40, CV_8UC3, cv::Scalar(0)), "not 8-bit single-channel");
  cv::Mat four = ThreeObjectsMask();
  four.at<uint8_t>(5, 7) = 4;
  expect_error(four, "value 4 at (x 7, y 5) is not 0, 255 or an object (1..3)");
}

// viewbench-multi's SegmentationObject PNGs: every annotation of the first images decodes
// back to its instance's pixels, and its area is their count.
TEST(CocoMasks, ViewbenchMultiMasksDecodeBack) {
  const fs::path root = fs::path(VIEWAUG_SHARED_DIR) / "benchmarks/viewbench-multi";
  if (!fs::exists(root / "SegmentationObject")) GTEST_SKIP() << root << " is absent";
  VocDataset ds = LoadVocDataset(root, "train");
  std::vector<ImageRecord> records;
  for (const ImageRecord& r : ds.images)
    if (r.objects.size() >= 2 && records.size() < 6) records.push_back(r);
  ASSERT_GE(records.size(), 3u);
  CocoOptions o;
  o.classes = {"car", "chair"};
  o.instance_masks = SegmentationObjectMasks(root);
  const nlohmann::json j = CocoFromRecords(records, o);
  size_t a = 0;
  for (const ImageRecord& r : records) {
    const cv::Mat idx = ReadIndexMask(ds.SegmentationPath(r.id));
    for (size_t k = 0; k < r.objects.size(); ++k, ++a) {
      SCOPED_TRACE(r.id + " object " + std::to_string(k + 1));
      const nlohmann::json& ann = j["annotations"][a];
      // The instance's pixels, counted here by a plain loop over the index mask.
      cv::Mat expected(idx.size(), CV_8UC1, cv::Scalar(0));
      int64_t count = 0;
      for (int y = 0; y < idx.rows; ++y)
        for (int x = 0; x < idx.cols; ++x)
          if (idx.at<uint8_t>(y, x) == k + 1) {
            expected.at<uint8_t>(y, x) = 255;
            ++count;
          }
      ASSERT_GT(count, 0);  // every annotated object has visible pixels (README: >= 150)
      EXPECT_GE(count, 150);
      EXPECT_EQ(ann["area"], double(count));
      const cv::Mat decoded = DecodeRle(RleFromJson(ann["segmentation"], r.id));
      EXPECT_TRUE(SameMask(decoded, expected));
      // VOC boxes are tight to the visible pixels: the mask's bounding box within 1 px.
      const cv::Rect bb = cv::boundingRect(decoded);
      const auto& bbox = ann["bbox"];
      EXPECT_NEAR(bb.x, bbox[0].get<double>(), 1);
      EXPECT_NEAR(bb.y, bbox[1].get<double>(), 1);
      EXPECT_NEAR(bb.width, bbox[2].get<double>(), 1);
      EXPECT_NEAR(bb.height, bbox[3].get<double>(), 1);
    }
  }
  EXPECT_EQ(a, j["annotations"].size());
}

TEST(IndexMaskWriter, PalettePngRoundTripsAndUsesVocColours) {
  TempDir dir;
  cv::Mat idx(37, 53, CV_8UC1);  // odd size, every value 0..255 present
  for (int y = 0; y < idx.rows; ++y)
    for (int x = 0; x < idx.cols; ++x) idx.at<uint8_t>(y, x) = uint8_t((x * 37 + y * 11) % 256);
  for (int v = 0; v < 256; ++v) idx.at<uint8_t>(v / 53, v % 53) = uint8_t(v);
  const fs::path png = dir.path() / "SegmentationObject" / "a.png";
  WriteIndexMask(png, idx);
  EXPECT_TRUE(SameMask(ReadIndexMask(png), idx));
  // The palette is VOC's (VOClabelcolormap.m), as any PNG reader sees it. Known entries:
  // 1 (128, 0, 0), 2 (0, 128, 0), 3 (128, 128, 0), 4 (0, 0, 128), 7 (128, 128, 128),
  // 8 (64, 0, 0), 15 (192, 128, 128), 255 (224, 224, 192).
  const cv::Mat bgr = cv::imread(png.string(), cv::IMREAD_COLOR);
  ASSERT_EQ(bgr.size(), idx.size());
  const std::vector<std::pair<int, cv::Vec3b>> known = {
      {0, {0, 0, 0}},        {1, {128, 0, 0}},     {2, {0, 128, 0}},
      {3, {128, 128, 0}},    {4, {0, 0, 128}},     {7, {128, 128, 128}},
      {8, {64, 0, 0}},       {15, {192, 128, 128}}, {255, {224, 224, 192}}};
  for (const auto& [v, rgb] : known) {
    SCOPED_TRACE(v);
    EXPECT_EQ(VocColor(v), rgb);
    const cv::Vec3b got = bgr.at<cv::Vec3b>(v / 53, v % 53);
    EXPECT_EQ(got, cv::Vec3b(rgb[2], rgb[1], rgb[0]));
  }
  // Colour type 3 (palette), 8 bits: IHDR bytes 24 and 25.
  const std::string bytes = ReadFile(png);
  EXPECT_EQ(int(uint8_t(bytes[24])), 8);
  EXPECT_EQ(int(uint8_t(bytes[25])), 3);
  // Same mask, same bytes; a 1 x 1 mask works too.
  EXPECT_EQ(EncodeIndexMaskPng(idx), bytes);
  const cv::Mat one(1, 1, CV_8UC1, cv::Scalar(3));
  WriteIndexMask(dir.path() / "one.png", one);
  EXPECT_TRUE(SameMask(ReadIndexMask(dir.path() / "one.png"), one));
}

TEST(VocFlags, OccludedTruncatedDifficultRoundTripInEveryCombination) {
  ImageRecord r;
  r.id = "f";
  r.filename = "f.jpg";
  r.width = 100;
  r.height = 80;
  for (int bits = 0; bits < 8; ++bits) {
    Object o;
    o.name = "car";
    o.truncated = bits & 1;
    o.occluded = bits & 2;
    o.difficult = bits & 4;
    o.box = {1.0 + bits, 2, 20.0 + bits, 30};
    r.objects.push_back(o);
  }
  const std::string xml = VocAnnotationXml(r);
  const ImageRecord back = ParseVocAnnotation(xml, "mem", "f");
  ASSERT_EQ(back.objects.size(), 8u);
  for (int bits = 0; bits < 8; ++bits) {
    SCOPED_TRACE(bits);
    EXPECT_EQ(back.objects[bits].truncated, bool(bits & 1));
    EXPECT_EQ(back.objects[bits].occluded, bool(bits & 2));
    EXPECT_EQ(back.objects[bits].difficult, bool(bits & 4));
  }
  // The element text itself, for tools that grep.
  EXPECT_NE(xml.find("<truncated>1</truncated>\n    <occluded>1</occluded>\n    "
                     "<difficult>1</difficult>"),
            std::string::npos)
      << xml;
}

TEST(VocMasks, DatasetWritesSegmentationObjectClassAndFlags) {
  TempDir dir;
  ImageRecord a = ThreeObjects();
  ImageRecord b = test::SampleRecord("img2", 0);  // segmented = true in the record, no mask
  b.objects[1].name = "chair";
  ASSERT_TRUE(b.segmented);
  VocWriteOptions o;
  o.instance_masks = [](const ImageRecord& r) {
    return r.id == "img1" ? ThreeObjectsMask() : cv::Mat();
  };
  const std::vector<std::string> classes = {"chair", "car"};  // chair = 1, car = 2
  WriteVocDataset(dir.path(), "train", {a, b}, classes, o);
  const cv::Mat inst = ReadIndexMask(dir.path() / "SegmentationObject/img1.png");
  EXPECT_TRUE(SameMask(inst, ThreeObjectsMask()));
  EXPECT_FALSE(fs::exists(dir.path() / "SegmentationObject/img2.png"));
  // Class mask: car pixels (instance 1) -> 2, chair (instance 2) -> 1, void kept.
  const cv::Mat cls = ReadIndexMask(dir.path() / "SegmentationClass/img1.png");
  EXPECT_EQ(cls.at<uint8_t>(3, 2), 2);
  EXPECT_EQ(cls.at<uint8_t>(15, 20), 1);
  EXPECT_EQ(cls.at<uint8_t>(0, 0), 0);
  EXPECT_EQ(cls.at<uint8_t>(29, 5), 255);
  EXPECT_EQ(cv::countNonZero(cls == 2), 270);
  EXPECT_EQ(ReadFile(dir.path() / "ImageSets/Segmentation/train.txt"), "img1\n");
  const VocDataset ds = LoadVocDataset(dir.path(), "train");
  ASSERT_EQ(ds.images.size(), 2u);
  EXPECT_TRUE(ds.images[0].segmented);
  EXPECT_FALSE(ds.images[1].segmented);  // no mask written: <segmented>0
  ImageRecord expected = a;
  expected.segmented = true;
  expected.objects[0].pose = expected.objects[1].pose = expected.objects[2].pose = "Unspecified";
  EXPECT_TRUE(test::RecordsEqual(ds.images[0], expected));
  EXPECT_TRUE(ds.images[0].objects[1].occluded);
  EXPECT_TRUE(ds.images[0].objects[2].difficult);
  // A mask value past the objects is refused before anything names the image as segmented.
  TempDir bad;
  o.instance_masks = [](const ImageRecord&) {
    cv::Mat m = ThreeObjectsMask();
    m.at<uint8_t>(0, 0) = 9;
    return m;
  };
  EXPECT_THROW(WriteVocDataset(bad.path(), "train", {a}, classes, o), InputError);
  EXPECT_FALSE(fs::exists(bad.path() / "Annotations/img1.xml"));
  // A class missing from the list cannot be a class mask.
  o.instance_masks = [](const ImageRecord&) { return ThreeObjectsMask(); };
  EXPECT_THROW(WriteVocDataset(bad.path(), "train", {a}, {"car"}, o), InputError);
  EXPECT_FALSE(fs::exists(bad.path() / "SegmentationObject/img1.png"));
  o.write_class_masks = false;
  WriteVocDataset(bad.path(), "train", {a}, {"car"}, o);
  EXPECT_TRUE(fs::exists(bad.path() / "SegmentationObject/img1.png"));
  EXPECT_FALSE(fs::exists(bad.path() / "SegmentationClass/img1.png"));
}

}  // namespace
}  // namespace viewaug
