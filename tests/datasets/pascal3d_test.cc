#include "datasets_manifest/pascal3d.h"

#include <cmath>
#include <cstring>

#include <gtest/gtest.h>
#include <matio.h>

#include "core/camera.h"
#include "core/error.h"
#include "core/io.h"
#include "core/rng.h"
#include "core/parallel.h"
#include "datasets_manifest/dataset_loader.h"
#include "datasets_manifest/voc.h"
#include "tests/datasets/dataset_test_util.h"

namespace viewaug {
namespace {

// Pascal3D+'s project_3d.m, transcribed, returning 1-based MATLAB pixel coordinates.
Eigen::Vector2d Pascal3dProject(const Eigen::Vector3d& X, const Pascal3dViewpoint& vp) {
  double a = DegToRad(vp.azimuth), e = DegToRad(vp.elevation);
  const double d = vp.distance, theta = DegToRad(vp.theta);
  const Eigen::Vector3d C(d * std::cos(e) * std::sin(a), -d * std::cos(e) * std::cos(a),
                          d * std::sin(e));
  a = -a;
  e = -(kPi / 2 - e);
  Eigen::Matrix3d Rz, Rx;
  Rz << std::cos(a), -std::sin(a), 0, std::sin(a), std::cos(a), 0, 0, 0, 1;
  Rx << 1, 0, 0, 0, std::cos(e), -std::sin(e), 0, std::sin(e), std::cos(e);
  const Eigen::Matrix3d R = Rx * Rz;
  const double M = vp.viewport;
  Eigen::Matrix<double, 3, 4> Rt;
  Rt << R, -R * C;
  const Eigen::Vector3d P = Eigen::DiagonalMatrix<double, 3>(M * vp.focal, M * vp.focal, -1) *
                            (Rt * X.homogeneous());
  Eigen::Vector2d x(P.x() / P.z(), P.y() / P.z());
  Eigen::Matrix2d R2d;
  R2d << std::cos(theta), -std::sin(theta), std::sin(theta), std::cos(theta);
  x = R2d * x;
  x.y() = -x.y();
  return x + Eigen::Vector2d(vp.px, vp.py);
}

TEST(Pascal3d, ConvertedViewProjectsLikeTheToolkit) {
  Rng rng(7);
  const int W = 500, H = 375;
  for (int trial = 0; trial < 50; ++trial) {
    Pascal3dViewpoint vp;
    vp.azimuth = rng.Uniform(0, 360);
    vp.elevation = rng.Uniform(-30, 80);
    vp.distance = rng.Uniform(3, 10);
    vp.focal = 1;
    vp.viewport = 2000;
    vp.theta = rng.Uniform(-20, 20);
    vp.px = rng.Uniform(150, 350);
    vp.py = rng.Uniform(100, 250);
    const ViewParams v = Pascal3dToView(vp, W, H);
    const Camera cam = CameraFromView(v, Eigen::Vector3d::Zero(), W, H);
    for (int k = 0; k < 20; ++k) {
      const Eigen::Vector3d X(rng.Uniform(-0.5, 0.5), rng.Uniform(-0.5, 0.5), rng.Uniform(0, 0.5));
      const Eigen::Vector2d ours = cam.Project(X);
      const Eigen::Vector2d theirs = Pascal3dProject(X, vp) - Eigen::Vector2d(0.5, 0.5);
      ASSERT_NEAR(ours.x(), theirs.x(), 1e-6) << "trial " << trial;
      ASSERT_NEAR(ours.y(), theirs.y(), 1e-6) << "trial " << trial;
    }
  }
}

TEST(Pascal3d, ConversionValues) {
  Pascal3dViewpoint vp{-30, 12, 6, 1, 5, 250.5, 190, 2000};
  Pascal3dOptions o;
  o.cad_longest_side = 2;
  const ViewParams v = Pascal3dToView(vp, 500, 375, o);
  EXPECT_DOUBLE_EQ(v.azimuth, 330);
  EXPECT_DOUBLE_EQ(v.elevation, 12);
  EXPECT_DOUBLE_EQ(v.distance, 3);
  EXPECT_DOUBLE_EQ(v.roll, -5);
  EXPECT_DOUBLE_EQ(v.focal_mm, 2000.0 * 36 / 500);
  EXPECT_DOUBLE_EQ(v.shift_x, 0.0);            // px 250.5 is the centre of a 500 px row
  EXPECT_DOUBLE_EQ(v.shift_y, 2.0 / 500.0);    // py 190 -> 189.5, 2 px below the centre 187.5
}

// --- writing a .mat file the way Pascal3D+ stores them ------------------------------------

matvar_t* MatStr(const std::string& s) {
  size_t dims[2] = {1, s.size()};
  return Mat_VarCreate(nullptr, MAT_C_CHAR, MAT_T_UTF8, 2, dims, const_cast<char*>(s.data()), 0);
}
matvar_t* Num(std::vector<double> v) {
  size_t dims[2] = {1, v.size()};
  return Mat_VarCreate(nullptr, MAT_C_DOUBLE, MAT_T_DOUBLE, 2, dims, v.data(), 0);
}
matvar_t* Empty() {
  size_t dims[2] = {0, 0};
  return Mat_VarCreate(nullptr, MAT_C_DOUBLE, MAT_T_DOUBLE, 2, dims, nullptr, 0);
}
matvar_t* Struct(const std::vector<std::pair<const char*, matvar_t*>>& fields) {
  std::vector<const char*> names;
  for (const auto& f : fields) names.push_back(f.first);
  names.push_back(nullptr);
  size_t dims[2] = {1, 1};
  matvar_t* s = Mat_VarCreateStruct2(nullptr, 2, dims, names.data());
  for (const auto& f : fields) Mat_VarSetStructFieldByName(s, f.first, 0, f.second);
  return s;
}

struct MatObject {
  std::string cls;
  std::vector<double> bbox;
  std::optional<Pascal3dViewpoint> vp;  // nullopt: empty [] field, as for unannotated classes
  double truncated = 0, occluded = 0, difficult = 0, cad_index = 1;
};

void WriteRecordMat(const fs::path& path, const std::string& filename, int W, int H,
                    const std::vector<MatObject>& objs, bool with_size_struct = true,
                    mat_ft version = MAT_FT_MAT5, matio_compression compression = MAT_COMPRESSION_NONE) {
  mat_t* mat = Mat_CreateVer(path.c_str(), nullptr, version);
  ASSERT_NE(mat, nullptr);
  const char* ofields[] = {"class", "view", "bbox", "viewpoint", "truncated", "occluded",
                           "difficult", "cad_index", nullptr};
  size_t odims[2] = {1, objs.size()};
  matvar_t* objects = Mat_VarCreateStruct2("objects", 2, odims, ofields);
  for (size_t k = 0; k < objs.size(); ++k) {
    const MatObject& o = objs[k];
    Mat_VarSetStructFieldByName(objects, "class", k, MatStr(o.cls));
    Mat_VarSetStructFieldByName(objects, "view", k, MatStr("Frontal"));
    Mat_VarSetStructFieldByName(objects, "bbox", k, Num(o.bbox));
    matvar_t* vp = nullptr;
    if (!o.vp) {
      vp = Empty();
    } else {
      const Pascal3dViewpoint& p = *o.vp;
      vp = Struct({{"azimuth_coarse", Num({std::round(p.azimuth)})},
                   {"azimuth", Num({p.azimuth})},
                   {"elevation", Num({p.elevation})},
                   {"distance", Num({p.distance})},
                   {"focal", Num({p.focal})},
                   {"px", Num({p.px})},
                   {"py", Num({p.py})},
                   {"theta", Num({p.theta})},
                   {"error", Num({3.5})},
                   {"viewport", Num({p.viewport})}});
    }
    Mat_VarSetStructFieldByName(objects, "viewpoint", k, vp);
    Mat_VarSetStructFieldByName(objects, "truncated", k, Num({o.truncated}));
    Mat_VarSetStructFieldByName(objects, "occluded", k, Num({o.occluded}));
    Mat_VarSetStructFieldByName(objects, "difficult", k, Num({o.difficult}));
    Mat_VarSetStructFieldByName(objects, "cad_index", k, Num({o.cad_index}));
  }
  std::vector<std::pair<const char*, matvar_t*>> rf = {{"folder", MatStr("VOC2012")},
                                                       {"filename", MatStr(filename)}};
  if (with_size_struct) {
    rf.push_back({"size", Struct({{"width", Num({double(W)})},
                                  {"height", Num({double(H)})},
                                  {"depth", Num({3})}})});
  } else {
    rf.push_back({"imgsize", Num({double(W), double(H), 3})});
  }
  rf.push_back({"segmented", Num({0})});
  rf.push_back({"objects", objects});
  matvar_t* record = Struct(rf);
  std::free(record->name);
  record->name = strdup("record");
  ASSERT_EQ(Mat_VarWrite(mat, record, compression), 0);
  Mat_VarFree(record);
  Mat_Close(mat);
}

TEST(Pascal3d, ReadsStructArrayOfObjects) {
  test::TempDir dir;
  const fs::path path = dir.path() / "2008_000027.mat";
  const Pascal3dViewpoint vp{123.5, 14.25, 5.5, 1, -3.75, 240.25, 190.5, 2000};
  WriteRecordMat(path, "2008_000027.jpg", 486, 500,
                 {{"car", {24, 30, 400, 322}, vp, 1, 0, 0, 4},
                  {"person", {10, 20, 30, 40}, std::nullopt, 0, 1, 1, 0}});
  const ImageRecord r = ReadPascal3dAnnotation(path);
  EXPECT_EQ(r.id, "2008_000027");
  EXPECT_EQ(r.filename, "2008_000027.jpg");
  EXPECT_EQ(r.width, 486);
  EXPECT_EQ(r.height, 500);
  ASSERT_EQ(r.objects.size(), 2u);
  const Object& car = r.objects[0];
  EXPECT_EQ(car.name, "car");
  EXPECT_EQ(car.pose, "Frontal");
  EXPECT_TRUE(car.truncated);
  EXPECT_FALSE(car.difficult);
  EXPECT_EQ(car.box.xmin, 24);
  EXPECT_EQ(car.box.ymax, 322);
  ASSERT_TRUE(car.viewpoint.has_value());
  const ViewParams expected = Pascal3dToView(vp, 486, 500);
  EXPECT_EQ(car.viewpoint->azimuth, 123.5);
  EXPECT_EQ(car.viewpoint->elevation, 14.25);
  EXPECT_EQ(car.viewpoint->roll, 3.75);
  EXPECT_EQ(car.viewpoint->focal_mm, expected.focal_mm);
  EXPECT_EQ(car.viewpoint->shift_x, expected.shift_x);
  ASSERT_TRUE(car.shape.has_value());
  EXPECT_EQ(car.shape->model, "pascal3d:car/4");
  const Object& person = r.objects[1];
  EXPECT_FALSE(person.viewpoint.has_value());
  EXPECT_TRUE(person.occluded);
  EXPECT_TRUE(person.difficult);

  // imgsize instead of size, and distance 0 (not annotated) -> no viewpoint.
  Pascal3dViewpoint zero = vp;
  zero.distance = 0;
  WriteRecordMat(path, "b.jpg", 100, 80, {{"car", {1, 1, 100, 80}, zero}}, false);
  const ImageRecord b = ReadPascal3dAnnotation(path);
  EXPECT_EQ(b.width, 100);
  EXPECT_EQ(b.height, 80);
  EXPECT_FALSE(b.objects[0].viewpoint.has_value());
}

TEST(Pascal3d, MalformedFiles) {
  test::TempDir dir;
  const fs::path path = dir.path() / "x.mat";
  auto message = [&] {
    try {
      ReadPascal3dAnnotation(path);
    } catch (const InputError& e) {
      return std::string(e.what());
    }
    return std::string("no error");
  };
  const std::string p = path.string();
  EXPECT_EQ(message(), p + ": file not found");
  WriteFileAtomic(path, "this is not a mat file");
  EXPECT_EQ(message(), p + ": not a MATLAB .mat file matio can read");
  WriteRecordMat(path, "x.jpg", 100, 80, {{"car", {1, 2, 3}, std::nullopt}});
  EXPECT_EQ(message(), p + ": record.objects(1): field 'bbox' has 3 numbers, not 4");
  WriteRecordMat(path, "x.jpg", 100, 80,
                 {{"car", {1, 2, 3, 4}, std::nullopt}, {"car", {1, 2, 300, 4}, std::nullopt}});
  EXPECT_EQ(message(), p + ": record.objects(2): bbox [1 2 300 4] leaves the 100x80 image");
  WriteRecordMat(path, "x.jpg", 100, 80, {{"car", {5, 2, 3, 4}, std::nullopt}});
  EXPECT_EQ(message(), p + ": record.objects(1): bbox [5 2 3 4] has x2 < x1 or y2 < y1");
  WriteRecordMat(path, "x.jpg", 100, 80, {{"car", {1, 1, 4, 4}, std::nullopt, 2}});
  EXPECT_EQ(message(), p + ": record.objects(1): field 'truncated' is 2, not 0 or 1");
  WriteRecordMat(path, "x.jpg", 100, 80,
                 {{"car", {1, 1, 4, 4}, Pascal3dViewpoint{10, 95, 5, 1, 0, 50, 40, 2000}}});
  EXPECT_EQ(message(), p + ": record.objects(1).viewpoint: elevation 95 is outside [-90, 90]");
  // A .mat file without `record`.
  {
    mat_t* mat = Mat_CreateVer(path.c_str(), nullptr, MAT_FT_MAT5);
    matvar_t* v = Num({1, 2});
    std::free(v->name);
    v->name = strdup("other");
    Mat_VarWrite(mat, v, MAT_COMPRESSION_NONE);
    Mat_VarFree(v);
    Mat_Close(mat);
  }
  EXPECT_EQ(message(), p + ": no variable 'record'");
}


TEST(Pascal3d, InverseConversionProjectsLikeTheToolkit) {
  // ViewToPascal3d checked against the transcribed project_3d.m (not against Pascal3dToView),
  // then Pascal3dToView(ViewToPascal3d(v)) == v.
  Rng rng(11);
  const int W = 375, H = 500;
  for (int trial = 0; trial < 50; ++trial) {
    ViewParams v;
    v.azimuth = rng.Uniform(0, 360);
    v.elevation = rng.Uniform(-20, 70);
    v.distance = rng.Uniform(1.5, 6);
    v.focal_mm = rng.Uniform(20, 80);
    v.roll = rng.Uniform(-15, 15);
    v.shift_x = rng.Uniform(-0.3, 0.3);
    v.shift_y = rng.Uniform(-0.2, 0.2);
    Pascal3dOptions o;
    o.cad_longest_side = 2.5;
    const Pascal3dViewpoint p = ViewToPascal3d(v, W, H, o);
    EXPECT_EQ(p.focal, 1);
    EXPECT_NEAR(p.distance, 2.5 * v.distance, 1e-12);
    const Camera cam = CameraFromView(v, Eigen::Vector3d::Zero(), W, H);
    for (int k = 0; k < 10; ++k) {
      // Points in our frame (longest side 1) are Pascal3D+ CAD points scaled by 1 / L.
      const Eigen::Vector3d X(rng.Uniform(-0.5, 0.5), rng.Uniform(-0.5, 0.5), rng.Uniform(-0.2, 0.5));
      const Eigen::Vector2d ours = cam.Project(X);
      const Eigen::Vector2d theirs = Pascal3dProject(X * o.cad_longest_side, p) - Eigen::Vector2d(0.5, 0.5);
      ASSERT_NEAR(ours.x(), theirs.x(), 1e-6) << "trial " << trial;
      ASSERT_NEAR(ours.y(), theirs.y(), 1e-6) << "trial " << trial;
    }
    const ViewParams back = Pascal3dToView(p, W, H, o);
    EXPECT_NEAR(back.azimuth, v.azimuth, 1e-9);
    EXPECT_NEAR(back.elevation, v.elevation, 1e-12);
    EXPECT_NEAR(back.distance, v.distance, 1e-12);
    EXPECT_NEAR(back.focal_mm, v.focal_mm, 1e-9);
    EXPECT_NEAR(back.roll, v.roll, 1e-12);
    EXPECT_NEAR(back.shift_x, v.shift_x, 1e-12);
    EXPECT_NEAR(back.shift_y, v.shift_y, 1e-12);
  }
}

// A record using every field, with values that need all 17 digits.
Pascal3dRecord SampleP3dRecord() {
  Pascal3dRecord r;
  r.id = "2008_000123";
  r.filename = "2008_000123.jpg";
  r.width = 500;
  r.height = 333;
  r.depth = 3;
  r.segmented = true;
  Pascal3dObject a;
  a.cls = "car";
  a.view = "Left";
  a.bbox = {12.5, 20, 400.25, 300};
  a.truncated = true;
  a.cad_index = 7;
  a.viewpoint = Pascal3dViewpoint{0.1 + 0.2, -12.345678901234567, 5.25, 1, -3.0000000000000004, 250.125, 190.75, 3000};
  a.shape = ShapeRef{"sh3d:Scopia/van", Eigen::Vector3d(1.0002, 1, 0.3 + 0.6)};
  Pascal3dObject b;  // another class: empty viewpoint, no cad_index, no shape
  b.cls = "person";
  b.bbox = {1, 1, 30, 40};
  b.occluded = true;
  b.difficult = true;
  Pascal3dObject c;  // distance 0 = not annotated
  c.cls = "car";
  c.bbox = {100, 100, 150, 120};
  c.cad_index = 1;
  c.viewpoint = Pascal3dViewpoint{0, 0, 0, 1, 0, 0, 0, 2000};
  r.objects = {a, b, c};
  return r;
}

void ExpectSameRecord(const Pascal3dRecord& x, const Pascal3dRecord& y) {
  EXPECT_EQ(x.id, y.id);
  EXPECT_EQ(x.filename, y.filename);
  EXPECT_EQ(x.width, y.width);
  EXPECT_EQ(x.height, y.height);
  EXPECT_EQ(x.depth, y.depth);
  EXPECT_EQ(x.segmented, y.segmented);
  ASSERT_EQ(x.objects.size(), y.objects.size());
  for (size_t k = 0; k < x.objects.size(); ++k) {
    const Pascal3dObject& a = x.objects[k];
    const Pascal3dObject& b = y.objects[k];
    SCOPED_TRACE(Str("object ", k + 1));
    EXPECT_EQ(a.cls, b.cls);
    EXPECT_EQ(a.view, b.view);
    EXPECT_EQ(a.bbox.xmin, b.bbox.xmin);
    EXPECT_EQ(a.bbox.ymin, b.bbox.ymin);
    EXPECT_EQ(a.bbox.xmax, b.bbox.xmax);
    EXPECT_EQ(a.bbox.ymax, b.bbox.ymax);
    EXPECT_EQ(a.truncated, b.truncated);
    EXPECT_EQ(a.occluded, b.occluded);
    EXPECT_EQ(a.difficult, b.difficult);
    EXPECT_EQ(a.cad_index, b.cad_index);
    ASSERT_EQ(a.viewpoint.has_value(), b.viewpoint.has_value());
    if (a.viewpoint) {
      const Pascal3dViewpoint &p = *a.viewpoint, &q = *b.viewpoint;
      EXPECT_EQ(p.azimuth, q.azimuth);
      EXPECT_EQ(p.elevation, q.elevation);
      EXPECT_EQ(p.distance, q.distance);
      EXPECT_EQ(p.focal, q.focal);
      EXPECT_EQ(p.theta, q.theta);
      EXPECT_EQ(p.px, q.px);
      EXPECT_EQ(p.py, q.py);
      EXPECT_EQ(p.viewport, q.viewport);
    }
    ASSERT_EQ(a.shape.has_value(), b.shape.has_value());
    if (a.shape) {
      EXPECT_EQ(a.shape->model, b.shape->model);
      EXPECT_EQ(a.shape->stretch, b.shape->stretch);
    }
  }
}

TEST(Pascal3d, WriteThenReadRoundTripsEveryField) {
  test::TempDir dir;
  const Pascal3dRecord r = SampleP3dRecord();
  const fs::path path = dir.path() / "Annotations" / "car_pascal" / (r.id + ".mat");
  WritePascal3dRecord(path, r);
  ExpectSameRecord(ReadPascal3dRecord(path), r);
  // The bytes depend only on the record (no date in the header; no temporaries left).
  const std::string first = ReadFile(path);
  WritePascal3dRecord(path, r);
  EXPECT_EQ(ReadFile(path), first);
  size_t files = 0;
  for (const auto& e : fs::directory_iterator(path.parent_path())) files += e.is_regular_file();
  EXPECT_EQ(files, 1u);
  // As an ImageRecord: converted viewpoint for the annotated car, none for distance 0.
  int not_annotated = 0;
  const ImageRecord im = Pascal3dToImageRecord(r, {}, &not_annotated);
  EXPECT_EQ(not_annotated, 1);
  ASSERT_EQ(im.objects.size(), 3u);
  ASSERT_TRUE(im.objects[0].viewpoint.has_value());
  EXPECT_FALSE(im.objects[1].viewpoint.has_value());
  EXPECT_FALSE(im.objects[2].viewpoint.has_value());
  EXPECT_EQ(im.objects[0].shape->model, "sh3d:Scopia/van");
  EXPECT_EQ(im.objects[2].shape->model, "pascal3d:car/1");
  EXPECT_EQ(im.objects[0].pose, "Left");
  EXPECT_EQ(im.objects[1].pose, "Unspecified");
}

TEST(Pascal3d, ImageRecordThroughPascal3dKeepsEveryField) {
  // ImageRecord -> record (inverse conversion) -> file -> ImageRecord: the same up to the
  // rounding of the two conversions.
  test::TempDir dir;
  ImageRecord im;
  im.id = "s1";
  im.filename = "s1.jpg";
  im.width = 500;
  im.height = 375;
  im.segmented = false;
  Object car;
  car.name = "car";
  car.pose = "Rear";
  car.box = {10, 20, 300, 200};
  car.truncated = true;
  car.viewpoint = ViewParams{171.25, 33.5, 2.75, 45.5, -4.25, 0.0625, -0.03125};
  car.shape = ShapeRef{"sh3d:Scopia/suv", Eigen::Vector3d(1.25, 1, 0.75)};
  Object chair;
  chair.name = "chair";
  chair.box = {5, 5, 50, 90};
  chair.difficult = true;
  chair.viewpoint = ViewParams{10, 5, 3, 35, 0, 0, 0};
  im.objects = {car, chair};
  WritePascal3dRecords(dir.path(), {im}, {"car", "chair", "bus"});
  EXPECT_FALSE(fs::exists(dir.path() / "Annotations" / "bus_pascal"));  // no bus: no record
  const ImageRecord back = ReadPascal3dAnnotation(dir.path() / "Annotations" / "car_pascal" / "s1.mat");
  ASSERT_EQ(back.objects.size(), 2u);
  const Object& c = back.objects[0];
  EXPECT_EQ(c.name, "car");
  EXPECT_EQ(c.pose, "Rear");
  EXPECT_TRUE(c.truncated);
  EXPECT_EQ(c.box.xmax, 300);
  ASSERT_TRUE(c.viewpoint.has_value());
  EXPECT_NEAR(c.viewpoint->azimuth, 171.25, 1e-9);
  EXPECT_NEAR(c.viewpoint->elevation, 33.5, 1e-12);
  EXPECT_NEAR(c.viewpoint->distance, 2.75, 1e-12);
  EXPECT_NEAR(c.viewpoint->focal_mm, 45.5, 1e-9);
  EXPECT_NEAR(c.viewpoint->roll, -4.25, 1e-12);
  EXPECT_NEAR(c.viewpoint->shift_x, 0.0625, 1e-12);
  EXPECT_NEAR(c.viewpoint->shift_y, -0.03125, 1e-12);
  ASSERT_TRUE(c.shape.has_value());
  EXPECT_EQ(c.shape->model, "sh3d:Scopia/suv");
  EXPECT_EQ(c.shape->stretch, Eigen::Vector3d(1.25, 1, 0.75));
  // In car_pascal only the cars carry a viewpoint (as Pascal3D+'s records); in chair_pascal the chair.
  EXPECT_FALSE(back.objects[1].viewpoint.has_value());
  EXPECT_TRUE(back.objects[1].difficult);
  const ImageRecord ch = ReadPascal3dAnnotation(dir.path() / "Annotations" / "chair_pascal" / "s1.mat");
  EXPECT_FALSE(ch.objects[0].viewpoint.has_value());
  ASSERT_TRUE(ch.objects[1].viewpoint.has_value());
  EXPECT_NEAR(ch.objects[1].viewpoint->focal_mm, 35, 1e-9);
}

TEST(Pascal3d, WritingDoesNotDependOnTheThreadCount) {
  std::vector<ImageRecord> records;
  for (int i = 0; i < 12; ++i) {
    ImageRecord r;
    r.id = Str("im", i);
    r.filename = r.id + ".jpg";
    r.width = 400;
    r.height = 300;
    Object o;
    o.name = i % 3 ? "car" : "chair";
    o.box = {1.0 + i, 2, 100, 200};
    o.viewpoint = ViewParams{30.0 * i, 10, 3, 50, 1, 0.01 * i, 0};
    r.objects = {o};
    records.push_back(r);
  }
  test::TempDir a, b;
  {
    ThreadScope t(1);
    WritePascal3dRecords(a.path(), records, {"car", "chair"});
  }
  {
    ThreadScope t(2);
    WritePascal3dRecords(b.path(), records, {"car", "chair"});
  }
  int files = 0;
  for (const auto& e : fs::recursive_directory_iterator(a.path())) {
    if (!e.is_regular_file()) continue;
    ++files;
    const fs::path rel = fs::relative(e.path(), a.path());
    EXPECT_EQ(ReadFile(e.path()), ReadFile(b.path() / rel)) << rel;
  }
  EXPECT_EQ(files, 12);
}

TEST(Pascal3d, ReadsCompressedAndVersion73Files) {
  test::TempDir dir;
  const Pascal3dViewpoint vp{45, 10, 4, 1, 2, 200, 150, 1500};
  const fs::path z = dir.path() / "z.mat";
  WriteRecordMat(z, "z.jpg", 400, 300, {{"car", {10, 10, 200, 100}, vp}}, true, MAT_FT_MAT5, MAT_COMPRESSION_ZLIB);
  const ImageRecord rz = ReadPascal3dAnnotation(z);
  ASSERT_TRUE(rz.objects[0].viewpoint.has_value());
  EXPECT_EQ(rz.objects[0].viewpoint->focal_mm, Pascal3dToView(vp, 400, 300).focal_mm);
  // MATLAB 7.3 (HDF5) when this matio is built with it.
  const fs::path h = dir.path() / "h.mat";
  mat_t* probe = Mat_CreateVer(h.c_str(), nullptr, MAT_FT_MAT73);
  if (!probe) GTEST_SKIP() << "matio without MAT 7.3 (HDF5) support";
  Mat_Close(probe);
  WriteRecordMat(h, "h.jpg", 400, 300, {{"car", {10, 10, 200, 100}, vp}}, true, MAT_FT_MAT73);
  const ImageRecord rh = ReadPascal3dAnnotation(h);
  ASSERT_EQ(rh.objects.size(), 1u);
  ASSERT_TRUE(rh.objects[0].viewpoint.has_value());
  EXPECT_EQ(rh.objects[0].viewpoint->azimuth, 45);
  EXPECT_EQ(rh.filename, "h.jpg");
}

TEST(Pascal3d, BrokenRecordsNameTheFileAndTheField) {
  test::TempDir dir;
  const fs::path path = dir.path() / "x.mat";
  auto message = [&] {
    try {
      ReadPascal3dRecord(path);
    } catch (const InputError& e) {
      return std::string(e.what());
    }
    return std::string("no error");
  };
  const std::string p = path.string();
  Pascal3dViewpoint nan_az{std::nan(""), 10, 5, 1, 0, 50, 40, 2000};
  WriteRecordMat(path, "x.jpg", 100, 80, {{"car", {1, 1, 4, 4}, nan_az}});
  EXPECT_EQ(message(), p + ": record.objects(1).viewpoint: field 'azimuth' is not finite");
  Pascal3dViewpoint inf_theta{10, 10, 5, 1, INFINITY, 50, 40, 2000};
  WriteRecordMat(path, "x.jpg", 100, 80, {{"car", {1, 1, 4, 4}, inf_theta}});
  EXPECT_EQ(message(), p + ": record.objects(1).viewpoint: field 'theta' is not finite");
  // Truncated file: the header survives, the record does not.
  WriteRecordMat(path, "x.jpg", 100, 80, {{"car", {1, 1, 4, 4}, Pascal3dViewpoint{10, 10, 5, 1, 0, 50, 40, 2000}}});
  const std::string whole = ReadFile(path);
  WriteFileAtomic(path, whole.substr(0, whole.size() / 2));
  EXPECT_EQ(message(), Str(p, ": truncated or corrupt MAT file (variable 1 declares ", whole.size() - 136,
                           " bytes but the file holds ", whole.size() / 2 - 136, " more)"));
  // A compressed file with one byte changed: zlib's check sum catches it.
  WriteRecordMat(path, "x.jpg", 100, 80, {{"car", {1, 1, 4, 4}, Pascal3dViewpoint{10, 10, 5, 1, 0, 50, 40, 2000}}},
                 true, MAT_FT_MAT5, MAT_COMPRESSION_ZLIB);
  std::string z = ReadFile(path);
  z[z.size() / 2] ^= 0x55;
  WriteFileAtomic(path, z);
  EXPECT_EQ(message(), p + ": truncated or corrupt MAT file (variable 1: its compressed data is corrupt)");
  WriteFileAtomic(path, whole.substr(0, 100));
  EXPECT_EQ(message(), p + ": not a MATLAB .mat file matio can read");
  // Wrong types: class as a number, bbox as text, viewpoint as a number, azimuth as text.
  {
    mat_t* mat = Mat_CreateVer(path.c_str(), nullptr, MAT_FT_MAT5);
    matvar_t* obj = Struct({{"class", Num({3})}, {"bbox", Num({1, 1, 4, 4})}});
    matvar_t* record = Struct({{"filename", MatStr("x.jpg")}, {"imgsize", Num({100, 80, 3})}, {"objects", obj}});
    std::free(record->name);
    record->name = strdup("record");
    Mat_VarWrite(mat, record, MAT_COMPRESSION_NONE);
    Mat_VarFree(record);
    Mat_Close(mat);
  }
  EXPECT_EQ(message(), p + ": record.objects(1): field 'class' is not text");
  auto write_object = [&](std::vector<std::pair<const char*, matvar_t*>> fields) {
    mat_t* mat = Mat_CreateVer(path.c_str(), nullptr, MAT_FT_MAT5);
    matvar_t* obj = Struct(fields);
    matvar_t* record = Struct({{"filename", MatStr("x.jpg")}, {"imgsize", Num({100, 80, 3})}, {"objects", obj}});
    std::free(record->name);
    record->name = strdup("record");
    Mat_VarWrite(mat, record, MAT_COMPRESSION_NONE);
    Mat_VarFree(record);
    Mat_Close(mat);
  };
  write_object({{"class", MatStr("car")}, {"bbox", MatStr("1 1 4 4")}});
  EXPECT_EQ(message(), p + ": record.objects(1): field 'bbox' is not numeric");
  write_object({{"class", MatStr("car")}, {"bbox", Num({1, 1, 4, 4})}, {"viewpoint", Num({1, 2})}});
  EXPECT_EQ(message(), p + ": record.objects(1): field 'viewpoint' is not a 1x1 struct");
  write_object({{"class", MatStr("car")}, {"bbox", Num({1, 1, 4, 4})},
                {"viewpoint", Struct({{"azimuth", MatStr("ten")}, {"distance", Num({3})}})}});
  EXPECT_EQ(message(), p + ": record.objects(1).viewpoint: field 'azimuth' is not a numeric scalar");
  // Missing fields.
  write_object({{"class", MatStr("car")}});
  EXPECT_EQ(message(), p + ": record.objects(1): field 'bbox' is missing or empty");
  write_object({{"bbox", Num({1, 1, 4, 4})}});
  EXPECT_EQ(message(), p + ": record.objects(1): field 'class' is missing or empty");
  write_object({{"class", MatStr("car")}, {"bbox", Num({1, 1, 4, 4})},
                {"viewpoint", Struct({{"azimuth", Num({10})}, {"elevation", Num({5})}})}});
  EXPECT_EQ(message(), p + ": record.objects(1).viewpoint: field 'distance' is missing or empty");
  write_object({{"class", MatStr("car")}, {"bbox", Num({1, 1, 4, 4})},
                {"viewpoint", Struct({{"azimuth", Num({10})}, {"distance", Num({3})}, {"px", Num({1})}, {"py", Num({1})}})}});
  EXPECT_EQ(message(), p + ": record.objects(1).viewpoint: field 'elevation' is missing or empty");
  // Distance 0 needs nothing else: not annotated.
  write_object({{"class", MatStr("car")}, {"bbox", Num({1, 1, 4, 4})},
                {"viewpoint", Struct({{"distance", Num({0})}})}});
  EXPECT_EQ(message(), "no error");
}

// --- LoadDataset: VOC set + Pascal3D+ records ------------------------------------------------

class Pascal3dDataset : public ::testing::Test {
 protected:
  void SetUp() override {
    voc_ = dir_.path() / "VOC";
    p3d_ = dir_.path() / "PASCAL3D";
    // Image a: two cars and a person; b: one car (record with distance 0); c: a chair, no record.
    ImageRecord a{"a", "a.jpg", 400, 300, 3, false, {}};
    a.objects.push_back(Obj("car", {10, 10, 100, 80}));
    a.objects.push_back(Obj("person", {150, 20, 200, 200}));
    a.objects.push_back(Obj("car", {210, 100, 390, 290}));
    a.objects[0].viewpoint = ViewParams{1, 2, 3, 40, 0, 0, 0};  // the XML's: replaced by the record's
    a.objects[0].shape = ShapeRef{"sh3d:Scopia/van", Eigen::Vector3d::Ones()};
    ImageRecord b{"b", "b.jpg", 400, 300, 3, false, {Obj("car", {5, 5, 60, 60})}};
    ImageRecord c{"c", "c.jpg", 400, 300, 3, false, {Obj("chair", {5, 5, 60, 60})}};
    WriteVocDataset(voc_, "train", {a, b, c}, {"car", "chair", "person"});
    fs::create_directories(p3d_ / "Annotations" / "chair_pascal");
    fs::create_directories(p3d_ / "Annotations" / "car_pascal");
    vp_ = Pascal3dViewpoint{123.5, 14.25, 5.5, 1, -3.75, 240.25, 190.5, 2000};
    // Record objects in another order than VOC's, one box re-rounded by half a pixel.
    WriteRecordMat(p3d_ / "Annotations" / "car_pascal" / "a.mat", "a.jpg", 400, 300,
                   {{"car", {210, 100, 390.5, 290}, vp2_},
                    {"person", {150, 20, 200, 200}, std::nullopt},
                    {"car", {10, 10, 100, 80}, vp_, 0, 0, 0, 3}});
    Pascal3dViewpoint zero = vp_;
    zero.distance = 0;
    WriteRecordMat(p3d_ / "Annotations" / "car_pascal" / "b.mat", "b.jpg", 400, 300,
                   {{"car", {5, 5, 60, 60}, zero}});
    // A CAD model file for cad_index 3 (contents not read by the loader).
    fs::create_directories(p3d_ / "CAD" / "car");
    WriteFileAtomic(Pascal3dCadPath(p3d_, "car", 3), "OFF\n0 0 0\n");
  }
  static Object Obj(const std::string& name, Box box) {
    Object o;
    o.name = name;
    o.box = box;
    return o;
  }
  DatasetSpec Spec() const { return DatasetSpec{"p", "pascal3d", voc_, p3d_, std::nullopt}; }
  std::string Error(const DatasetLoadOptions& o = {}) {
    try {
      LoadDataset(Spec(), "train", o);
    } catch (const InputError& e) {
      return e.what();
    }
    return "no error";
  }

  test::TempDir dir_;
  fs::path voc_, p3d_;
  Pascal3dViewpoint vp_, vp2_{200, 5, 4, 1, 0, 300.5, 195.5, 1800};
};

TEST_F(Pascal3dDataset, AttachesViewpointsAndCadModelsByBox) {
  DatasetLoadReport rep;
  DatasetLoadOptions o;
  o.warn_unmatched = false;
  const VocDataset ds = LoadDataset(Spec(), "train", o, &rep);
  ASSERT_EQ(ds.images.size(), 3u);
  const ImageRecord& a = ds.images[0];
  ASSERT_TRUE(a.objects[0].viewpoint.has_value());
  const ViewParams v0 = Pascal3dToView(vp_, 400, 300);
  EXPECT_EQ(a.objects[0].viewpoint->azimuth, v0.azimuth);
  EXPECT_EQ(a.objects[0].viewpoint->shift_x, v0.shift_x);
  EXPECT_EQ(a.objects[0].shape->model, Pascal3dCadPath(p3d_, "car", 3).string());
  EXPECT_EQ(Pascal3dCadPath(p3d_, "car", 3).filename(), "03.off");
  EXPECT_FALSE(a.objects[1].viewpoint.has_value());  // person: no folder
  ASSERT_TRUE(a.objects[2].viewpoint.has_value());
  EXPECT_EQ(a.objects[2].viewpoint->azimuth, 200);
  EXPECT_FALSE(a.objects[2].shape.has_value());  // cad_index 1: no CAD/car/01.off, no XML shape
  EXPECT_FALSE(ds.images[1].objects[0].viewpoint.has_value());  // distance 0
  EXPECT_EQ(rep.records, 2);
  EXPECT_EQ(rep.matched, 3);
  EXPECT_EQ(rep.viewpoints, 2);
  EXPECT_EQ(rep.not_annotated, 1);
  EXPECT_EQ(rep.cad_models, 1);
  EXPECT_EQ(rep.voc_without_record, 1);  // c's chair
  EXPECT_TRUE(rep.unmatched.empty());
  // The same with one thread.
  ThreadScope t(1);
  DatasetLoadReport rep1;
  const VocDataset ds1 = LoadDataset(Spec(), "train", o, &rep1);
  for (size_t i = 0; i < ds.images.size(); ++i) EXPECT_TRUE(test::RecordsEqual(ds.images[i], ds1.images[i]));
}

TEST_F(Pascal3dDataset, ReportsUnmatchedRecordsAndNamesBadInput) {
  const fs::path a = p3d_ / "Annotations" / "car_pascal" / "a.mat";
  // A record object far from every VOC car: reported, the VOC car left without a viewpoint.
  WriteRecordMat(a, "a.jpg", 400, 300, {{"car", {10, 10, 100, 80}, vp_}, {"car", {300, 10, 399, 50}, vp_}});
  DatasetLoadReport rep;
  DatasetLoadOptions quiet;
  quiet.warn_unmatched = false;
  const VocDataset ds = LoadDataset(Spec(), "train", quiet, &rep);
  ASSERT_EQ(rep.unmatched.size(), 1u);
  EXPECT_EQ(rep.unmatched[0], a.string() + ": record.objects(2) (car, bbox [300 10 399 50]) matches no VOC object of image a");
  EXPECT_FALSE(ds.images[0].objects[2].viewpoint.has_value());
  EXPECT_EQ(rep.voc_without_record, 2);
  // An object of the folder's class without a viewpoint.
  WriteRecordMat(a, "a.jpg", 400, 300, {{"car", {10, 10, 100, 80}, std::nullopt}});
  EXPECT_EQ(Error(), a.string() + ": record.objects(1): field 'viewpoint' is missing or empty (an object of the "
                                  "folder's class 'car' needs one; distance 0 marks it not annotated)");
  // Another image size than the VOC annotation's.
  WriteRecordMat(a, "a.jpg", 300, 400, {{"car", {10, 10, 100, 80}, vp_}});
  EXPECT_EQ(Error(), a.string() + ": record.size 300x400 differs from the VOC annotation's 400x300 (image a)");
  // A class folder that does not exist.
  DatasetLoadOptions bus;
  bus.classes = {"car", "bus"};
  EXPECT_EQ(Error(bus), (p3d_ / "Annotations" / "bus_pascal").string() +
                            ": no Pascal3D+ class folder for class 'bus' (dataset 'p')");
  // A .mat that is not a record.
  WriteFileAtomic(a, "MATLAB? no");
  EXPECT_EQ(Error(), a.string() + ": not a MATLAB .mat file matio can read");
}

TEST_F(Pascal3dDataset, RecordsWrittenForObjectsWithoutViewpointLoadBack) {
  // WritePascal3dRecords of images whose cars lack a viewpoint (a plain VOC photo copied into an
  // augmented set): each such car gets distance 0 (not annotated), so LoadDataset reads the
  // records back instead of rejecting the object as having no viewpoint.
  ImageRecord a{"a", "a.jpg", 400, 300, 3, false, {}};
  a.objects.push_back(Obj("car", {10, 10, 100, 80}));
  a.objects.push_back(Obj("person", {150, 20, 200, 200}));
  a.objects.push_back(Obj("car", {210, 100, 390, 290}));
  a.objects[0].viewpoint = ViewParams{30, 10, 3, 50, 0, 0, 0};
  ImageRecord b{"b", "b.jpg", 400, 300, 3, false, {Obj("car", {5, 5, 60, 60})}};
  ImageRecord c{"c", "c.jpg", 400, 300, 3, false, {Obj("chair", {5, 5, 60, 60})}};
  fs::remove_all(p3d_);
  WritePascal3dRecords(p3d_, {a, b, c}, {"car", "chair"});
  const Pascal3dRecord rec = ReadPascal3dRecord(p3d_ / "Annotations" / "car_pascal" / "a.mat");
  ASSERT_EQ(rec.objects.size(), 3u);
  ASSERT_TRUE(rec.objects[2].viewpoint.has_value());
  EXPECT_EQ(rec.objects[2].viewpoint->distance, 0);
  EXPECT_FALSE(rec.objects[1].viewpoint.has_value());  // the person: not the folder's class
  DatasetLoadReport rep;
  DatasetLoadOptions o;
  o.warn_unmatched = false;
  const VocDataset ds = LoadDataset(Spec(), "train", o, &rep);
  ASSERT_EQ(ds.images.size(), 3u);
  ASSERT_TRUE(ds.images[0].objects[0].viewpoint.has_value());
  EXPECT_NEAR(ds.images[0].objects[0].viewpoint->azimuth, 30, 1e-9);
  EXPECT_FALSE(ds.images[0].objects[2].viewpoint.has_value());
  EXPECT_FALSE(ds.images[1].objects[0].viewpoint.has_value());
  EXPECT_EQ(rep.matched, 4);  // three cars and the chair
  EXPECT_EQ(rep.viewpoints, 1);
  EXPECT_EQ(rep.not_annotated, 3);
  EXPECT_TRUE(rep.unmatched.empty());
}

// --- viewbench-multi's records (scipy.io.savemat, not matio) ---------------------------------

const fs::path kMulti = fs::path(VIEWAUG_SHARED_DIR) / "benchmarks" / "viewbench-multi";

TEST(Pascal3dViewbenchMulti, EveryScipyRecordLoadsAndAgreesWithTheXml) {
  const fs::path ann = kMulti / "PASCAL3D" / "Annotations";
  if (!fs::is_directory(ann)) GTEST_SKIP() << ann << " is absent";
  int files = 0, objects = 0;
  for (const std::string cls : {"car", "chair"}) {
    for (const auto& e : fs::directory_iterator(ann / (cls + "_pascal"))) {
      if (e.path().extension() != ".mat") continue;
      ++files;
      const Pascal3dRecord r = ReadPascal3dRecord(e.path());
      const ImageRecord xml = ReadVocAnnotation(kMulti / "Annotations" / (r.id + ".xml"));
      EXPECT_EQ(r.filename, xml.filename);
      ASSERT_EQ(r.objects.size(), xml.objects.size()) << e.path();
      for (size_t k = 0; k < r.objects.size(); ++k) {
        const Pascal3dObject& p = r.objects[k];
        const Object& o = xml.objects[k];
        EXPECT_EQ(p.cls, o.name) << e.path();
        EXPECT_EQ(p.bbox.xmin, o.box.xmin) << e.path();
        EXPECT_EQ(p.bbox.ymax, o.box.ymax) << e.path();
        if (p.cls != cls) continue;
        ++objects;
        ASSERT_TRUE(p.viewpoint.has_value()) << e.path();
        ASSERT_TRUE(o.viewpoint.has_value()) << e.path();
        // The XML's viewpoint is the same camera, rounded to its printed digits.
        const ViewParams v = Pascal3dToView(*p.viewpoint, r.width, r.height);
        const ViewParams& x = *o.viewpoint;
        EXPECT_LT(AzimuthErrorDeg(v.azimuth, x.azimuth), 0.02) << e.path();
        EXPECT_NEAR(v.elevation, x.elevation, 0.02) << e.path();
        EXPECT_NEAR(v.distance, x.distance, 1e-3 * x.distance) << e.path();
        EXPECT_NEAR(v.focal_mm, x.focal_mm, 1e-3 * x.focal_mm) << e.path();
        EXPECT_NEAR(v.roll, x.roll, 0.002) << e.path();
        EXPECT_NEAR(v.shift_x, x.shift_x, 1e-4) << e.path();
        EXPECT_NEAR(v.shift_y, x.shift_y, 1e-4) << e.path();
      }
    }
  }
  EXPECT_GT(files, 0);
  std::cerr << files << " records, " << objects << " annotated objects\n";
}

TEST(Pascal3dViewbenchMulti, LoadDatasetMatchesEveryRecordObject) {
  const fs::path p3d = kMulti / "PASCAL3D";
  if (!fs::is_directory(p3d / "Annotations")) GTEST_SKIP() << p3d << " is absent";
  const DatasetSpec d{"multi", "pascal3d", kMulti, p3d, std::nullopt};
  int records = 0, with_viewpoint = 0, voc_objects = 0;
  for (const char* set : {"train", "train_neg", "test"}) {
    DatasetLoadReport rep;
    const VocDataset ds = LoadDataset(d, set, {}, &rep);
    EXPECT_TRUE(rep.unmatched.empty()) << set << ": " << rep.unmatched.size();
    EXPECT_EQ(rep.voc_without_record, 0) << set;
    records += rep.records;
    for (const auto& im : ds.images)
      for (const auto& o : im.objects) {
        ++voc_objects;
        with_viewpoint += o.viewpoint.has_value();
      }
  }
  int files = 0;
  for (const auto& e : fs::recursive_directory_iterator(p3d / "Annotations")) files += e.path().extension() == ".mat";
  EXPECT_EQ(records, files);  // train, train_neg and test cover every image
  EXPECT_EQ(with_viewpoint, voc_objects);
}
}  // namespace
}  // namespace viewaug
