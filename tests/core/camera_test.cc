#include "core/camera.h"

#include <gtest/gtest.h>

#include "core/error.h"

namespace viewaug {
namespace {

const Eigen::Vector3d kTarget(0.0, 0.0, 0.25);

TEST(Camera, FrontViewSeesMinusYFace) {
  ViewParams v;
  v.azimuth = 0;
  v.elevation = 0;
  v.distance = 3;
  const Camera cam = CameraFromView(v, kTarget, 500, 375);
  EXPECT_NEAR((cam.Center() - Eigen::Vector3d(0, -3, 0.25)).norm(), 0, 1e-12);
  // The target projects to the principal point.
  const Eigen::Vector2d c = cam.Project(kTarget);
  EXPECT_NEAR(c.x(), 250, 1e-9);
  EXPECT_NEAR(c.y(), 187.5, 1e-9);
  // The car's left side (+X) appears on the right of the image when seen from the front.
  EXPECT_GT(cam.Project(kTarget + Eigen::Vector3d(0.4, 0, 0)).x(), 250);
  // Up (+Z) is up in the image (smaller y).
  EXPECT_LT(cam.Project(kTarget + Eigen::Vector3d(0, 0, 0.2)).y(), 187.5);
}

TEST(Camera, KnownPointProjection) {
  ViewParams v;
  v.azimuth = 90;  // camera on +X, sees the left side
  v.elevation = 0;
  v.distance = 2;
  v.focal_mm = 36;  // fx = W
  const Camera cam = CameraFromView(v, Eigen::Vector3d::Zero(), 400, 300);
  EXPECT_DOUBLE_EQ(cam.fx, 400);
  // From +X looking at -X with Z up, +Y (the car's rear) is on the right of the image.
  const Eigen::Vector2d p = cam.Project(Eigen::Vector3d(0, 0.5, 0.25));
  EXPECT_NEAR(p.x(), 200 + 400 * 0.5 / 2, 1e-9);
  EXPECT_NEAR(p.y(), 150 - 400 * 0.25 / 2, 1e-9);
}

TEST(Camera, ElevationNinetyLooksDown) {
  ViewParams v;
  v.elevation = 90;
  v.distance = 4;
  const Camera cam = CameraFromView(v, kTarget, 100, 100);
  EXPECT_NEAR(cam.R.row(2).dot(Eigen::RowVector3d(0, 0, -1)), 1.0, 1e-12);
  // Azimuth 0 from above: the front (-Y) is at the bottom of the image.
  EXPECT_GT(cam.Project(kTarget + Eigen::Vector3d(0, -0.3, 0)).y(), 50);
}

TEST(Camera, RollTurnsContentClockwise) {
  ViewParams v;
  v.roll = 10;
  const Camera cam = CameraFromView(v, kTarget, 200, 200);
  // A point above the target: with the camera turned counterclockwise the content turns
  // clockwise, so a point straight up moves to the right.
  const Eigen::Vector2d p = cam.Project(kTarget + Eigen::Vector3d(0, 0, 0.3));
  EXPECT_GT(p.x(), 100);
  EXPECT_LT(p.y(), 100);
}

TEST(Camera, ShiftMovesPrincipalPoint) {
  ViewParams v;
  v.shift_x = 0.1;
  v.shift_y = -0.05;
  const Camera cam = CameraFromView(v, kTarget, 500, 375);
  EXPECT_DOUBLE_EQ(cam.cx, 250 - 50);
  EXPECT_DOUBLE_EQ(cam.cy, 187.5 - 25);
}

TEST(Camera, ViewRoundTrip) {
  for (double az : {0.0, 37.0, 90.0, 181.5, 270.0, 359.0}) {
    for (double el : {-20.0, 0.0, 7.5, 45.0, 89.0}) {
      for (double roll : {-30.0, 0.0, 4.2}) {
        ViewParams v{az, el, 2.7, 69.8, roll, 0.01, -0.03};
        const Camera cam = CameraFromView(v, kTarget, 500, 375);
        const ViewParams back = ViewFromCamera(cam, kTarget);
        EXPECT_NEAR(AzimuthErrorDeg(back.azimuth, az), 0, 1e-7) << az << " " << el;
        EXPECT_NEAR(back.elevation, el, 1e-7);
        EXPECT_NEAR(back.distance, 2.7, 1e-9);
        EXPECT_NEAR(back.focal_mm, 69.8, 1e-9);
        EXPECT_NEAR(back.roll, roll, 1e-7);
        EXPECT_NEAR(back.shift_x, 0.01, 1e-12);
        EXPECT_NEAR(back.shift_y, -0.03, 1e-12);
      }
    }
  }
}

TEST(Camera, RotationIsOrthonormal) {
  const Camera cam = CameraFromView({123, 33, 3, 50, 17, 0, 0}, kTarget, 64, 48);
  EXPECT_NEAR((cam.R * cam.R.transpose() - Eigen::Matrix3d::Identity()).norm(), 0, 1e-12);
  EXPECT_NEAR(cam.R.determinant(), 1.0, 1e-12);
}

TEST(Camera, RayThroughProjectionHitsPoint) {
  const Camera cam = CameraFromView({200, 20, 3, 35, 5, 0, 0}, kTarget, 320, 240);
  const Eigen::Vector3d X(0.2, -0.1, 0.3);
  const Eigen::Vector2d uv = cam.Project(X);
  const Eigen::Vector3d d = cam.RayDirection(uv.x(), uv.y());
  const Eigen::Vector3d expected = (X - cam.Center()).normalized();
  EXPECT_NEAR((d - expected).norm(), 0, 1e-12);
}

TEST(Camera, FocalFovRoundTrip) {
  EXPECT_NEAR(FocalMmToFovDeg(18.0), 90.0, 1e-9);
  EXPECT_NEAR(FovDegToFocalMm(FocalMmToFovDeg(69.813)), 69.813, 1e-9);
}

TEST(Camera, AzimuthError) {
  EXPECT_DOUBLE_EQ(AzimuthErrorDeg(350, 10), 20);
  EXPECT_DOUBLE_EQ(AzimuthErrorDeg(10, 190), 180);
  EXPECT_DOUBLE_EQ(AzimuthErrorDeg(-90, 270), 0);
}

TEST(Camera, RejectsBadView) {
  ViewParams v;
  v.distance = 0;
  EXPECT_THROW(CameraFromView(v, kTarget, 10, 10), LogicError);
}

}  // namespace
}  // namespace viewaug
