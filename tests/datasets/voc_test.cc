#include "datasets_manifest/voc.h"

#include <array>
#include <cstring>
#include <fstream>
#include <regex>

#include <gtest/gtest.h>
#include <opencv2/imgcodecs.hpp>
#include <opencv2/imgproc.hpp>

#include "core/error.h"
#include "core/io.h"
#include "core/parallel.h"
#include "core/rng.h"
#include "tests/datasets/dataset_test_util.h"

namespace viewaug {
namespace {

using test::RecordsEqual;
using test::SampleRecord;
using test::TempDir;

TEST(BoxOverlap, FollowsVocPlusOneConvention) {
  const Box a{1, 1, 10, 10};  // 10 x 10 pixels
  EXPECT_DOUBLE_EQ(a.Area(), 100.0);
  EXPECT_DOUBLE_EQ(BoxOverlap(a, a), 1.0);
  // Sharing one pixel column: intersection 1 x 10 = 10, union 190.
  EXPECT_DOUBLE_EQ(BoxOverlap(a, Box{10, 1, 19, 10}), 10.0 / 190.0);
  EXPECT_DOUBLE_EQ(BoxOverlap(a, Box{11, 1, 20, 10}), 0.0);  // adjacent, disjoint
  EXPECT_DOUBLE_EQ(BoxOverlap(a, Box{100, 100, 120, 120}), 0.0);
  // Half overlap: 5 x 10 = 50 of 150.
  EXPECT_DOUBLE_EQ(BoxOverlap(a, Box{6, 1, 15, 10}), 50.0 / 150.0);
  EXPECT_DOUBLE_EQ(BoxOverlap(Box{6, 1, 15, 10}, a), 50.0 / 150.0);
}

TEST(VocAnnotation, RoundTripIsExact) {
  TempDir dir;
  const ImageRecord r = SampleRecord("000042");
  const fs::path xml = dir.path() / "000042.xml";
  WriteVocAnnotation(xml, r);
  const ImageRecord back = ReadVocAnnotation(xml);
  EXPECT_TRUE(RecordsEqual(r, back));
  // Writing what was read gives the same bytes.
  EXPECT_EQ(VocAnnotationXml(back), ReadFile(xml));
  // Spot check the text: integers stay integers, shortest round-trip decimals elsewhere.
  const std::string text = ReadFile(xml);
  EXPECT_NE(text.find("<xmin>101</xmin>"), std::string::npos);
  EXPECT_NE(text.find("<ymin>1.5</ymin>"), std::string::npos);
  EXPECT_NE(text.find("<elevation>0.30000000000000004</elevation>"), std::string::npos);
  EXPECT_NE(text.find("<azimuth>96.15</azimuth>"), std::string::npos);
  EXPECT_EQ(text.find("<?xml"), std::string::npos);
}

TEST(VocAnnotation, EmptyPoseIsWrittenAsUnspecified) {
  ImageRecord r = SampleRecord("1");
  r.objects[0].pose = "";
  const ImageRecord back = ParseVocAnnotation(VocAnnotationXml(r), "mem", "1");
  EXPECT_EQ(back.objects[0].pose, "Unspecified");
}

TEST(VocAnnotation, ReadsViewbenchFile) {
  const fs::path xml =
      fs::path(VIEWAUG_SHARED_DIR) / "benchmarks/viewbench-cars/Annotations/000000.xml";
  if (!fs::exists(xml)) GTEST_SKIP() << xml << " is absent";
  const ImageRecord r = ReadVocAnnotation(xml);
  EXPECT_EQ(r.id, "000000");
  EXPECT_EQ(r.filename, "000000.jpg");
  EXPECT_EQ(r.width, 500);
  EXPECT_EQ(r.height, 375);
  EXPECT_TRUE(r.segmented);
  ASSERT_EQ(r.objects.size(), 1u);
  const Object& o = r.objects[0];
  EXPECT_EQ(o.name, "car");
  EXPECT_EQ(o.pose, "Left");
  EXPECT_EQ(o.box.xmin, 101);
  EXPECT_EQ(o.box.ymax, 248);
  ASSERT_TRUE(o.viewpoint.has_value());
  EXPECT_EQ(o.viewpoint->azimuth, 96.15);
  EXPECT_EQ(o.viewpoint->focal_mm, 69.813);
  EXPECT_EQ(o.viewpoint->roll, 4.2);
  EXPECT_EQ(o.viewpoint->shift_y, -0.03715);
  ASSERT_TRUE(o.shape.has_value());
  EXPECT_EQ(o.shape->model, "sh3d:Scopia/van");
  EXPECT_EQ(o.shape->stretch.z(), 0.91961);
}

// A valid annotation in which one piece is replaced to make each malformed case.
std::string Xml(const std::string& size = "<width>100</width><height>80</height>",
                const std::string& box = "<xmin>1</xmin><ymin>2</ymin><xmax>100</xmax><ymax>80</ymax>",
                const std::string& extra = "") {
  return "<annotation><filename>a.jpg</filename><size>" + size +
         "<depth>3</depth></size><object><name>car</name><difficult>0</difficult><bndbox>" + box +
         "</bndbox>" + extra + "</object></annotation>";
}

TEST(VocAnnotation, MalformedInputNamesFileAndProblem) {
  EXPECT_NO_THROW(ParseVocAnnotation(Xml(), "ok.xml", "ok"));
  struct Case {
    std::string xml;
    std::string message;
  };
  const std::vector<Case> cases = {
      {"<annotation><filename>a.jpg</filename>",
       "bad.xml: XML does not parse at offset 37 (line 1, column 38): Start-end tags mismatch"},
      {"<annotation>\n<size><width>1</width></size>\n<object><name>x</name></objec>\n</annotation>",
       "bad.xml: XML does not parse at offset 67 (line 3, column 25): Start-end tags mismatch"},
      {"<notvoc/>", "bad.xml: no <annotation> root element"},
      {"<annotation><size><width>10</width><height>10</height></size></annotation>",
       "bad.xml: <filename> is missing"},
      {"<annotation><filename>a.jpg</filename></annotation>", "bad.xml: <size> is missing"},
      {Xml("<height>80</height>"), "bad.xml: <size/width> is missing"},
      {Xml("<width>1e2</width><height>-80</height>"),
       "bad.xml: <size/height> -80 is not a positive integer"},
      {Xml("<width>10.5</width><height>80</height>"),
       "bad.xml: <size/width> 10.5 is not a positive integer"},
      {Xml(), ""},  // placeholder replaced below (missing name)
      {Xml("<width>100</width><height>80</height>", "<xmin>1</xmin><ymin>2</ymin><xmax>100</xmax>"),
       "bad.xml: object 1 (car): <bndbox/ymax> is missing"},
      {Xml("<width>100</width><height>80</height>",
           "<xmin>abc</xmin><ymin>2</ymin><xmax>100</xmax><ymax>80</ymax>"),
       "bad.xml: object 1 (car): <bndbox/xmin> 'abc' is not a finite number"},
      {Xml("<width>100</width><height>80</height>",
           "<xmin>1</xmin><ymin>nan</ymin><xmax>100</xmax><ymax>80</ymax>"),
       "bad.xml: object 1 (car): <bndbox/ymin> 'nan' is not a finite number"},
      {Xml("<width>100</width><height>80</height>",
           "<xmin>1</xmin><ymin>2</ymin><xmax>12x</xmax><ymax>80</ymax>"),
       "bad.xml: object 1 (car): <bndbox/xmax> '12x' is not a finite number"},
      {Xml("<width>100</width><height>80</height>",
           "<xmin>0</xmin><ymin>2</ymin><xmax>100</xmax><ymax>80</ymax>"),
       "bad.xml: object 1 (car): <bndbox> (0, 2, 100, 80) leaves the image (xmin < 1; VOC boxes "
       "are 1-based)"},
      {Xml("<width>100</width><height>80</height>",
           "<xmin>1</xmin><ymin>2</ymin><xmax>101</xmax><ymax>80</ymax>"),
       "bad.xml: object 1 (car): <bndbox> (1, 2, 101, 80) leaves the image (xmax > width 100)"},
      {Xml("<width>100</width><height>80</height>",
           "<xmin>1</xmin><ymin>2</ymin><xmax>100</xmax><ymax>81</ymax>"),
       "bad.xml: object 1 (car): <bndbox> (1, 2, 100, 81) leaves the image (ymax > height 80)"},
      {Xml("<width>100</width><height>80</height>",
           "<xmin>50</xmin><ymin>2</ymin><xmax>40</xmax><ymax>80</ymax>"),
       "bad.xml: object 1 (car): <bndbox> xmax 40 < xmin 50"},
      {Xml("<width>100</width><height>80</height>",
           "<xmin>1</xmin><ymin>20</ymin><xmax>40</xmax><ymax>19.5</ymax>"),
       "bad.xml: object 1 (car): <bndbox> ymax 19.5 < ymin 20"},
      {Xml("<width>100</width><height>80</height>",
           "<xmin>1</xmin><ymin>2</ymin><xmax>100</xmax><ymax>80</ymax>", "<truncated>yes</truncated>"),
       "bad.xml: object 1 (car): <truncated> 'yes' is not 0 or 1"},
      {Xml("<width>100</width><height>80</height>",
           "<xmin>1</xmin><ymin>2</ymin><xmax>100</xmax><ymax>80</ymax>",
           "<viewpoint><azimuth>10</azimuth><distance>3</distance><focal_mm>50</focal_mm></viewpoint>"),
       "bad.xml: object 1 (car): <viewpoint>: <elevation> is missing"},
      {Xml("<width>100</width><height>80</height>",
           "<xmin>1</xmin><ymin>2</ymin><xmax>100</xmax><ymax>80</ymax>",
           "<viewpoint><azimuth>10</azimuth><elevation>95</elevation><distance>3</distance>"
           "<focal_mm>50</focal_mm></viewpoint>"),
       "bad.xml: object 1 (car): <viewpoint>: <elevation> 95 is outside [-90, 90] (degrees)"},
      {Xml("<width>100</width><height>80</height>",
           "<xmin>1</xmin><ymin>2</ymin><xmax>100</xmax><ymax>80</ymax>",
           "<viewpoint><azimuth>10</azimuth><elevation>5</elevation><distance>0</distance>"
           "<focal_mm>50</focal_mm></viewpoint>"),
       "bad.xml: object 1 (car): <viewpoint>: <distance> 0 is not > 0"},
      {Xml("<width>100</width><height>80</height>",
           "<xmin>1</xmin><ymin>2</ymin><xmax>100</xmax><ymax>80</ymax>",
           "<shape><model>m</model><stretch>1 2</stretch></shape>"),
       "bad.xml: object 1 (car): <shape>: <stretch> '1 2' must hold 3 numbers (sx sy sz)"},
      {Xml("<width>100</width><height>80</height>",
           "<xmin>1</xmin><ymin>2</ymin><xmax>100</xmax><ymax>80</ymax>",
           "<shape><stretch>1 1 1</stretch></shape>"),
       "bad.xml: object 1 (car): <shape>: <model> is missing"},
  };
  for (size_t i = 0; i < cases.size(); ++i) {
    std::string xml = cases[i].xml;
    std::string expected = cases[i].message;
    if (expected.empty()) {
      xml = "<annotation><filename>a.jpg</filename><size><width>9</width><height>9</height>"
            "</size><object><name>car</name><bndbox><xmin>1</xmin><ymin>1</ymin><xmax>2</xmax>"
            "<ymax>2</ymax></bndbox></object><object><bndbox/></object></annotation>";
      expected = "bad.xml: object 2: <name> is missing";
    }
    try {
      ParseVocAnnotation(xml, "bad.xml", "bad");
      ADD_FAILURE() << "case " << i << " did not throw: " << xml;
    } catch (const InputError& e) {
      EXPECT_EQ(std::string(e.what()), expected) << "case " << i;
    }
  }
}

// Truncations and random byte edits of a valid file either parse or throw InputError: never
// another exception, never a crash.
TEST(VocAnnotation, MutatedInputNeverCrashes) {
  const std::string good = VocAnnotationXml(SampleRecord("m"));
  Rng rng(11);
  int parsed = 0, rejected = 0;
  for (int trial = 0; trial < 3000; ++trial) {
    std::string x = good;
    if (trial < static_cast<int>(good.size())) {
      x.resize(trial);
    } else {
      const int edits = 1 + static_cast<int>(rng.UniformInt(4));
      for (int k = 0; k < edits; ++k) {
        const size_t pos = rng.UniformInt(x.size());
        const char* alphabet = "<>/0123456789.-eE naxy\x00";
        x[pos] = alphabet[rng.UniformInt(std::strlen(alphabet))];
      }
    }
    try {
      ParseVocAnnotation(x, "fuzz.xml", "m");
      ++parsed;
    } catch (const InputError& e) {
      EXPECT_EQ(std::string(e.what()).rfind("fuzz.xml: ", 0), 0u) << e.what();
      ++rejected;
    }
  }
  EXPECT_GT(parsed, 0);
  EXPECT_GT(rejected, 0);
}

TEST(VocAnnotation, BoundsCheckCanBeDisabled) {
  const std::string xml = Xml("<width>100</width><height>80</height>",
                              "<xmin>0</xmin><ymin>2</ymin><xmax>120</xmax><ymax>80</ymax>");
  VocReadOptions o;
  o.check_box_bounds = false;
  EXPECT_EQ(ParseVocAnnotation(xml, "x.xml", "x", o).objects[0].box.xmax, 120);
}

TEST(VocAnnotation, MissingFileIsInputError) {
  try {
    ReadVocAnnotation("/nonexistent/dir/000001.xml");
    FAIL();
  } catch (const InputError& e) {
    EXPECT_EQ(std::string(e.what()), "/nonexistent/dir/000001.xml: file not found");
  }
}

TEST(VocImageSets, WriteReadAndDevkitFormat) {
  TempDir dir;
  WriteImageSet(dir.path(), "train", {"000005", "000007", "000009"});
  EXPECT_EQ(ReadImageSet(dir.path(), "train"),
            (std::vector<std::string>{"000005", "000007", "000009"}));
  WriteClassImageSet(dir.path(), "car", "train", {{"000005", -1}, {"000007", 1}, {"000009", 0}});
  EXPECT_EQ(ReadFile(dir.path() / "ImageSets/Main/car_train.txt"),
            "000005 -1\n000007  1\n000009  0\n");
  const auto labels = ReadClassImageSet(dir.path(), "car", "train");
  ASSERT_EQ(labels.size(), 3u);
  EXPECT_EQ(labels[1].id, "000007");
  EXPECT_EQ(labels[1].label, 1);
  EXPECT_EQ(labels[2].label, 0);
}

TEST(VocImageSets, ClassLabelsFollowDevkitRule) {
  ImageRecord a = SampleRecord("a");  // car (not difficult), person (difficult)
  ImageRecord b;
  b.id = "b";
  const auto car = ClassLabels({a, b}, "car");
  const auto person = ClassLabels({a, b}, "person");
  EXPECT_EQ(car[0].label, 1);
  EXPECT_EQ(car[1].label, -1);
  EXPECT_EQ(person[0].label, 0);  // only difficult
}

TEST(VocImageSets, MalformedSetFiles) {
  TempDir dir;
  const fs::path main = dir.path() / "ImageSets/Main";
  WriteFileAtomic(main / "two.txt", "000001\n\n000002 1\n");
  WriteFileAtomic(main / "dup.txt", "000001\n000002\n000001\n");
  WriteFileAtomic(main / "car_bad.txt", "000001 1\n000002 2\n");
  WriteFileAtomic(main / "car_short.txt", "000001\n");
  auto message = [](const std::function<void()>& f) {
    try {
      f();
    } catch (const InputError& e) {
      return std::string(e.what());
    }
    return std::string("no error");
  };
  const std::string m = main.string();
  EXPECT_EQ(message([&] { ReadImageSet(dir.path(), "two"); }),
            m + "/two.txt line 3: expected one image id, found '000002 1'");
  EXPECT_EQ(message([&] { ReadImageSet(dir.path(), "dup"); }),
            m + "/dup.txt line 3: image id '000001' is listed twice (first on line 1)");
  EXPECT_EQ(message([&] { ReadClassImageSet(dir.path(), "car", "bad"); }),
            m + "/car_bad.txt line 2: label '2' is not 1, -1 or 0");
  EXPECT_EQ(message([&] { ReadClassImageSet(dir.path(), "car", "short"); }),
            m + "/car_short.txt line 1: expected 'IMAGE_ID LABEL' (label 1, -1 or 0), found 1 fields");
  EXPECT_EQ(message([&] { ReadImageSet(dir.path(), "none"); }), m + "/none.txt: file not found");
}

std::vector<ImageRecord> SampleRecords(int n) {
  std::vector<ImageRecord> out;
  for (int i = 0; i < n; ++i) {
    char id[16];
    std::snprintf(id, sizeof(id), "%06d", i * 7 % n);  // not sorted
    out.push_back(SampleRecord(id, i));
  }
  return out;
}

TEST(VocDataset, WriteThenLoadIsExactAndThreadIndependent) {
  TempDir dir;
  const auto records = SampleRecords(37);
  WriteVocDataset(dir.path(), "train", records, {"car", "person"});
  for (int threads : {1, 2}) {
    ThreadScope scope(threads);
    const VocDataset ds = LoadVocDataset(dir.path(), "train");
    ASSERT_EQ(ds.images.size(), records.size());
    for (size_t i = 0; i < records.size(); ++i) EXPECT_TRUE(RecordsEqual(ds.images[i], records[i]));
  }
  const auto labels = ReadClassImageSet(dir.path(), "person", "train");
  ASSERT_EQ(labels.size(), records.size());
  EXPECT_EQ(labels[0].label, 0);
}

TEST(VocDataset, ReportsMissingAndBadAnnotationsInSetOrder) {
  TempDir dir;
  const auto records = SampleRecords(10);
  WriteVocDataset(dir.path(), "train", records, {});
  // Set order: records[0..9]. Break records[3] (bad XML) and records[6] (box out of image),
  // and list an id without XML on the last line.
  const fs::path ann = dir.path() / "Annotations";
  WriteFileAtomic(ann / (records[3].id + ".xml"), "<annotation><filename>");
  ImageRecord bad = records[6];
  bad.objects[0].box.xmax = 600;
  WriteVocAnnotation(ann / (bad.id + ".xml"), bad);
  std::vector<std::string> ids;
  for (const auto& r : records) ids.push_back(r.id);
  ids.push_back("999999");
  WriteImageSet(dir.path(), "train", ids);
  const std::string first = Str((ann / (records[3].id + ".xml")).string(),
                                ": XML does not parse at offset 21 (line 1, column 22): "
                                "Start-end tags mismatch");
  for (int threads : {1, 2}) {
    ThreadScope scope(threads);
    try {
      LoadVocDataset(dir.path(), "train");
      FAIL();
    } catch (const InputError& e) {
      EXPECT_EQ(std::string(e.what()), first + " (and 2 more problems)");
    }
    VocLoadOptions skip;
    skip.skip_invalid = true;
    const VocDataset ds = LoadVocDataset(dir.path(), "train", skip);
    EXPECT_EQ(ds.images.size(), 8u);
    ASSERT_EQ(ds.problems.size(), 3u);
    EXPECT_EQ(ds.problems[0], first);
    EXPECT_NE(ds.problems[1].find("leaves the image (xmax > width 500)"), std::string::npos);
    EXPECT_EQ(ds.problems[2], Str((dir.path() / "ImageSets/Main/train.txt").string(),
                                  " line 11: image id '999999' has no annotation ",
                                  (ann / "999999.xml").string()));
  }
}

TEST(VocDataset, CheckImagesRequiresJpegs) {
  TempDir dir;
  const auto records = SampleRecords(2);
  WriteVocDataset(dir.path(), "s", records, {});
  VocLoadOptions o;
  o.check_images = true;
  // Create only the first image.
  WriteImage(dir.path() / "JPEGImages" / records[0].filename, cv::Mat(4, 4, CV_8UC3, cv::Scalar(1)));
  try {
    LoadVocDataset(dir.path(), "s", o);
    FAIL();
  } catch (const InputError& e) {
    EXPECT_EQ(std::string(e.what()),
              Str((dir.path() / "Annotations" / (records[1].id + ".xml")).string(), ": image ",
                  (dir.path() / "JPEGImages" / records[1].filename).string(), " not found"));
  }
  o.check_images = false;
  EXPECT_EQ(LoadVocDataset(dir.path(), "s", o).images.size(), 2u);
}

// --- index masks -------------------------------------------------------------------------

uint32_t Crc(const std::string& s) {
  uint32_t c = 0xffffffffu;
  for (unsigned char ch : s) {
    c ^= ch;
    for (int k = 0; k < 8; ++k) c = (c & 1) ? 0xedb88320u ^ (c >> 1) : c >> 1;
  }
  return c ^ 0xffffffffu;
}
std::string Be32(uint32_t v) {
  return {char(v >> 24), char(v >> 16), char(v >> 8), char(v)};
}
std::string Chunk(const std::string& type, const std::string& data) {
  return Be32(uint32_t(data.size())) + type + data + Be32(Crc(type + data));
}

// An 8-bit palette PNG written by hand (zlib "stored" blocks, no compression), so that the
// test does not depend on the code under test to make its input. The palette repeats black
// at every index but 1 and 255, as viewbench's does.
std::string PalettePng(const cv::Mat& idx) {
  std::string raw;
  for (int y = 0; y < idx.rows; ++y) {
    raw += '\0';  // filter: none
    for (int x = 0; x < idx.cols; ++x) raw += char(idx.at<uint8_t>(y, x));
  }
  std::string z = "\x78\x01";
  for (size_t p = 0; p < raw.size() || p == 0; p += 65535) {
    const size_t n = std::min<size_t>(65535, raw.size() - p);
    const bool last = p + n >= raw.size();
    z += char(last ? 1 : 0);
    z += char(n & 0xff);
    z += char(n >> 8);
    z += char(~n & 0xff);
    z += char((~n >> 8) & 0xff);
    z += raw.substr(p, n);
    if (last) break;
  }
  uint32_t a = 1, b = 0;
  for (unsigned char ch : raw) {
    a = (a + ch) % 65521;
    b = (b + a) % 65521;
  }
  z += Be32((b << 16) | a);
  std::string ihdr = Be32(idx.cols) + Be32(idx.rows) + std::string("\x08\x03\x00\x00\x00", 5);
  std::string plte(256 * 3, '\0');
  plte[3] = char(128);                                      // 1 -> (128, 0, 0)
  plte[255 * 3] = char(224), plte[255 * 3 + 1] = char(224), plte[255 * 3 + 2] = char(192);
  return std::string("\x89PNG\r\n\x1a\n", 8) + Chunk("IHDR", ihdr) + Chunk("PLTE", plte) +
         Chunk("IDAT", z) + Chunk("IEND", "");
}

TEST(IndexMask, ReadsPaletteIndicesNotColours) {
  TempDir dir;
  cv::Mat idx(7, 9, CV_8UC1);
  for (int y = 0; y < idx.rows; ++y)
    for (int x = 0; x < idx.cols; ++x) idx.at<uint8_t>(y, x) = uint8_t((x * 7 + y * 31) % 6);
  idx.at<uint8_t>(0, 0) = 255;
  idx.at<uint8_t>(6, 8) = 2;  // same colour as 0 in the palette
  const fs::path png = dir.path() / "m.png";
  WriteFileAtomic(png, PalettePng(idx));
  // OpenCV alone sees colours: index 2 and 0 are both black.
  const cv::Mat bgr = cv::imread(png.string(), cv::IMREAD_UNCHANGED);
  ASSERT_EQ(bgr.channels(), 3);
  EXPECT_EQ(bgr.at<cv::Vec3b>(6, 8), cv::Vec3b(0, 0, 0));
  const cv::Mat got = ReadIndexMask(png);
  ASSERT_EQ(got.type(), CV_8UC1);
  EXPECT_EQ(cv::countNonZero(got != idx), 0);
  const cv::Mat m1 = InstanceMask(got, 1);
  EXPECT_EQ(cv::countNonZero(m1), cv::countNonZero(idx == 1));
}

TEST(IndexMask, GrayscaleAndBadFiles) {
  TempDir dir;
  cv::Mat g(5, 6, CV_8UC1, cv::Scalar(0));
  g.at<uint8_t>(2, 3) = 3;
  WriteImage(dir.path() / "g.png", g);
  EXPECT_EQ(cv::countNonZero(ReadIndexMask(dir.path() / "g.png") != g), 0);
  WriteImage(dir.path() / "c.png", cv::Mat(5, 6, CV_8UC3, cv::Scalar(1, 2, 3)));
  WriteFileAtomic(dir.path() / "t.png", "not a png at all, just some text to fill 33 bytes..");
  std::string trunc = PalettePng(g);
  trunc.resize(trunc.size() - 30);
  WriteFileAtomic(dir.path() / "trunc.png", trunc);
  for (const auto& [name, msg] : std::vector<std::pair<std::string, std::string>>{
           {"c.png", "PNG colour type 2 is not an index mask"},
           {"t.png", "not a PNG file"},
           {"trunc.png", "corrupt or truncated PNG"},
           {"missing.png", "file not found"}}) {
    try {
      ReadIndexMask(dir.path() / name);
      ADD_FAILURE() << name;
    } catch (const InputError& e) {
      EXPECT_EQ(std::string(e.what()).rfind((dir.path() / name).string() + ": ", 0), 0u) << e.what();
      EXPECT_NE(std::string(e.what()).find(msg), std::string::npos) << e.what();
    }
  }
}

TEST(IndexMask, ViewbenchMaskLiesInsideItsBox) {
  const fs::path root = fs::path(VIEWAUG_SHARED_DIR) / "benchmarks/viewbench-cars";
  if (!fs::exists(root)) GTEST_SKIP() << root << " is absent";
  const ImageRecord r = ReadVocAnnotation(root / "Annotations/000000.xml");
  const cv::Mat m = ReadIndexMask(root / "SegmentationObject/000000.png");
  ASSERT_EQ(m.cols, r.width);
  ASSERT_EQ(m.rows, r.height);
  double lo, hi;
  cv::minMaxLoc(m, &lo, &hi);
  EXPECT_EQ(lo, 0);
  EXPECT_EQ(hi, 1);
  // The tight box of the car pixels is the annotated box (1-based inclusive), within 1 px.
  const cv::Rect bb = cv::boundingRect(InstanceMask(m, 1));
  const Box& b = r.objects[0].box;
  EXPECT_NEAR(bb.x + 1, b.xmin, 1);
  EXPECT_NEAR(bb.y + 1, b.ymin, 1);
  EXPECT_NEAR(bb.x + bb.width, b.xmax, 1);
  EXPECT_NEAR(bb.y + bb.height, b.ymax, 1);
}

}  // namespace
}  // namespace viewaug
