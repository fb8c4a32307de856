// Pinhole camera and the viewbench viewpoint convention (shared/benchmarks/viewbench-cars/README.md).
//
// Object frame: +Z up, the car's front faces -Y, its left side faces +X, longest side 1.
// A view (azimuth a, elevation e, distance d, focal f mm, roll r, shift sx, sy) about a target c
// places the camera at c + d (sin a cos e, -cos a cos e, sin e), looking at c with world +Z up,
// then turned by +r degrees counterclockwise about the viewing axis (as the photographer sees it).
// Intrinsics: fx = fy = f / 36 * W, cx = W/2 - sx W, cy = H/2 + sy W, origin at the top-left
// corner of the image, y down; pixel (i, j) covers [i, i+1) x [j, j+1), so its centre is (i+.5, j+.5).
//
// Camera coordinates follow OpenCV: x right, y down, z forward (depth > 0 in front).
//
// Pascal3D+ viewpoints (datasets_manifest/pascal3d.h: Pascal3dToView, ViewToPascal3d).
// Pascal3D+ (project_3d.m) stores azimuth a, elevation e (degrees), distance d (CAD units),
// focal and viewport (pixel focal length = focal * viewport), principal point (px, py) in
// MATLAB's 1-based pixel coordinates (pixel centres at integers) and an in-plane rotation theta
// (degrees, turning the picture). Its camera sits at d (cos e sin a, -cos e cos a, sin e) about
// the CAD origin, +Z up: our placement with the same angles. For a W x H image and CAD models
// whose longest side is L CAD units (1 for models normalised as ours):
//   azimuth = a mod 360          elevation = e             distance = d / L
//   roll    = -theta             focal_mm  = focal * viewport * 36 / W
//   shift_x = (W/2 - (px - 0.5)) / W                      shift_y = ((py - 0.5) - H/2) / W
// and the inverse (written with focal = 1):
//   a = azimuth   e = elevation   d = distance * L   theta = -roll   focal = 1
//   viewport = focal_mm * W / 36   px = W/2 - shift_x W + 0.5   py = H/2 + shift_y W + 0.5
// The one thing that does not map is the target: Pascal3D+ looks at the CAD origin, we at the
// centre of the model's bounding box; they agree for models centred on their box (as
// viewbench-multi's records assume).
#pragma once

#include <Eigen/Core>
#include <Eigen/Geometry>

namespace viewaug {

constexpr double kPi = 3.14159265358979323846;
constexpr double kSensorWidthMm = 36.0;
inline double DegToRad(double d) { return d * kPi / 180.0; }
inline double RadToDeg(double r) { return r * 180.0 / kPi; }

// A viewpoint in the viewbench convention (degrees; distance in object units).
struct ViewParams {
  double azimuth = 0.0;     // degrees; 0 front, 90 left side, 180 rear, 270 right side
  double elevation = 0.0;   // degrees in [-90, 90]; 90 looks straight down
  double distance = 3.0;    // from the target to the camera centre, in object units
  double focal_mm = 50.0;   // on a 36 mm wide sensor (horizontal fit)
  double roll = 0.0;        // degrees, counterclockwise about the viewing axis
  double shift_x = 0.0;     // lens shift, fraction of image width
  double shift_y = 0.0;     // lens shift, fraction of image width
};

struct Camera {
  int width = 0;
  int height = 0;
  double fx = 0, fy = 0, cx = 0, cy = 0;
  Eigen::Matrix3d R = Eigen::Matrix3d::Identity();  // world -> camera rotation
  Eigen::Vector3d t = Eigen::Vector3d::Zero();      // world -> camera translation

  Eigen::Vector3d Center() const { return -R.transpose() * t; }
  Eigen::Vector3d ToCamera(const Eigen::Vector3d& world) const { return R * world + t; }
  // Pixel coordinates (continuous; pixel centres at +0.5) of a world point. Requires depth > 0.
  Eigen::Vector2d Project(const Eigen::Vector3d& world) const {
    const Eigen::Vector3d c = ToCamera(world);
    return {fx * c.x() / c.z() + cx, fy * c.y() / c.z() + cy};
  }
  // Unit world-space direction of the ray through continuous pixel coordinates (u, v).
  Eigen::Vector3d RayDirection(double u, double v) const {
    const Eigen::Vector3d d((u - cx) / fx, (v - cy) / fy, 1.0);
    return (R.transpose() * d).normalized();
  }
  // Horizontal field of view in degrees.
  double HorizontalFovDeg() const { return RadToDeg(2.0 * std::atan(0.5 * width / fx)); }
  // A copy of this camera for an image scaled by `s` (intrinsics scale, extrinsics stay).
  Camera Scaled(double s) const;
  // The 4x4 world -> camera matrix V of the paper.
  Eigen::Matrix4d ViewMatrix() const;
};

// Focal length (mm, 36 mm sensor) <-> horizontal field of view (degrees).
double FocalMmToFovDeg(double focal_mm);
double FovDegToFocalMm(double fov_deg);

// Builds the camera of `view` about `target` for a width x height image.
// Requires: width, height > 0, distance > 0, focal_mm > 0.
Camera CameraFromView(const ViewParams& view, const Eigen::Vector3d& target, int width,
                      int height);

// The inverse of CameraFromView: recovers azimuth, elevation, distance, focal (from fx), roll
// and shift of a camera, relative to `target`. Ensures CameraFromView(ViewFromCamera(c)) == c
// up to rounding, for elevation strictly inside (-90, 90); at +-90 the azimuth is taken from
// the camera's right vector.
ViewParams ViewFromCamera(const Camera& camera, const Eigen::Vector3d& target);

// Azimuth difference in degrees, in [0, 180].
double AzimuthErrorDeg(double a, double b);

}  // namespace viewaug
