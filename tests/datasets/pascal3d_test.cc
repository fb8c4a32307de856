#include "datasets_manifest/pascal3d.h"

#include <cmath>
#include <cstring>

#include <gtest/gtest.h>
#include <matio.h>

#include "core/camera.h"
#include "core/error.h"
#include "core/io.h"
#include "core/rng.h"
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
  return Mat_VarCreate(nullptr, MAT_C_CHAR, MAT_T_UINT8, 2, dims, const_cast<char*>(s.data()), 0);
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
                    const std::vector<MatObject>& objs, bool with_size_struct = true) {
  mat_t* mat = Mat_CreateVer(path.c_str(), nullptr, MAT_FT_MAT5);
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
  ASSERT_EQ(Mat_VarWrite(mat, record, MAT_COMPRESSION_NONE), 0);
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

}  // namespace
}  // namespace viewaug
