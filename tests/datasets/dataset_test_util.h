// Shared helpers for the dataset tests: exact record comparison and temporary folders.
#pragma once

#include <filesystem>
#include <string>

#include <gtest/gtest.h>

#include "datasets_manifest/dataset.h"
#include "tests/testing/testutil.h"

namespace viewaug::test {

namespace fs = std::filesystem;

// A fresh folder under the system temp dir, removed when the object dies.
using testutil::TempDir;

// Exact (bitwise for doubles) comparison of two records, field by field, with a readable
// failure message.
inline ::testing::AssertionResult RecordsEqual(const ImageRecord& a, const ImageRecord& b) {
  auto fail = [&](const std::string& what) {
    return ::testing::AssertionFailure() << "record " << a.id << ": " << what << " differs";
  };
  if (a.id != b.id) return fail("id");
  if (a.filename != b.filename) return fail("filename");
  if (a.width != b.width || a.height != b.height || a.depth != b.depth) return fail("size");
  if (a.segmented != b.segmented) return fail("segmented");
  if (a.objects.size() != b.objects.size()) return fail("object count");
  for (size_t i = 0; i < a.objects.size(); ++i) {
    const Object& x = a.objects[i];
    const Object& y = b.objects[i];
    const std::string o = "object " + std::to_string(i + 1) + " ";
    if (x.name != y.name) return fail(o + "name");
    if (x.pose != y.pose) return fail(o + "pose");
    if (x.truncated != y.truncated || x.difficult != y.difficult || x.occluded != y.occluded)
      return fail(o + "flags");
    if (x.box.xmin != y.box.xmin || x.box.ymin != y.box.ymin || x.box.xmax != y.box.xmax ||
        x.box.ymax != y.box.ymax)
      return fail(o + "box");
    if (x.viewpoint.has_value() != y.viewpoint.has_value()) return fail(o + "viewpoint presence");
    if (x.viewpoint) {
      const ViewParams& p = *x.viewpoint;
      const ViewParams& q = *y.viewpoint;
      if (p.azimuth != q.azimuth || p.elevation != q.elevation || p.distance != q.distance ||
          p.focal_mm != q.focal_mm || p.roll != q.roll || p.shift_x != q.shift_x ||
          p.shift_y != q.shift_y)
        return fail(o + "viewpoint");
    }
    if (x.shape.has_value() != y.shape.has_value()) return fail(o + "shape presence");
    if (x.shape && (x.shape->model != y.shape->model || x.shape->stretch != y.shape->stretch))
      return fail(o + "shape");
  }
  return ::testing::AssertionSuccess();
}

// A record exercising every field, with values that need all 17 digits.
inline ImageRecord SampleRecord(const std::string& id, int seed = 0) {
  ImageRecord r;
  r.id = id;
  r.filename = id + ".jpg";
  r.width = 500;
  r.height = 375;
  r.segmented = seed % 2 == 0;
  Object a;
  a.name = "car";
  a.pose = "Left";
  a.truncated = true;
  a.box = {101, 105, 402, 248};
  ViewParams v;
  v.azimuth = 96.15 + seed;
  v.elevation = 0.1 + 0.2;  // 0.30000000000000004
  v.distance = 3.1038;
  v.focal_mm = 1.0 / 3.0 * 200;
  v.roll = -4.2;
  v.shift_x = -0.00291;
  v.shift_y = 1e-17;
  a.viewpoint = v;
  a.shape = ShapeRef{"sh3d:Scopia/van", Eigen::Vector3d(0.9413, 0.95745, 1.0 / 7.0)};
  r.objects.push_back(a);
  Object b;
  b.name = "person";
  b.pose = "Frontal";
  b.difficult = true;
  b.occluded = true;
  b.box = {1, 1.5, 500, 375};
  r.objects.push_back(b);
  return r;
}

}  // namespace viewaug::test
