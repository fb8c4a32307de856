#include "core/camera.h"

#include <cmath>

#include "core/error.h"

namespace viewaug {

double FocalMmToFovDeg(double focal_mm) {
  return RadToDeg(2.0 * std::atan(0.5 * kSensorWidthMm / focal_mm));
}
double FovDegToFocalMm(double fov_deg) {
  return 0.5 * kSensorWidthMm / std::tan(0.5 * DegToRad(fov_deg));
}

Camera Camera::Scaled(double s) const {
  Camera c = *this;
  c.width = static_cast<int>(std::lround(width * s));
  c.height = static_cast<int>(std::lround(height * s));
  c.fx *= s;
  c.fy *= s;
  c.cx *= s;
  c.cy *= s;
  return c;
}

Eigen::Matrix4d Camera::ViewMatrix() const {
  Eigen::Matrix4d v = Eigen::Matrix4d::Identity();
  v.topLeftCorner<3, 3>() = R;
  v.topRightCorner<3, 1>() = t;
  return v;
}

Camera CameraFromView(const ViewParams& view, const Eigen::Vector3d& target, int width,
                      int height) {
  VA_CHECK(width > 0 && height > 0, "image size ", width, "x", height);
  VA_CHECK(view.distance > 0 && view.focal_mm > 0, "distance ", view.distance, " focal ",
           view.focal_mm);
  const double a = DegToRad(view.azimuth), e = DegToRad(view.elevation);
  const Eigen::Vector3d dir(std::sin(a) * std::cos(e), -std::cos(a) * std::cos(e), std::sin(e));
  const Eigen::Vector3d center = target + view.distance * dir;
  const Eigen::Vector3d forward = -dir;
  // forward x (+Z) normalised is (cos a, sin a, 0) for every elevation: defined at the poles too.
  const Eigen::Vector3d right0(std::cos(a), std::sin(a), 0.0);
  const Eigen::Vector3d up0 = right0.cross(forward);  // image up (= -y_cam)
  const double r = DegToRad(view.roll);
  // Turning the camera counterclockwise by r moves its right vector towards its up vector.
  const Eigen::Vector3d right = std::cos(r) * right0 + std::sin(r) * up0;
  const Eigen::Vector3d down = forward.cross(right);
  Camera cam;
  cam.width = width;
  cam.height = height;
  cam.fx = cam.fy = view.focal_mm / kSensorWidthMm * width;
  cam.cx = 0.5 * width - view.shift_x * width;
  cam.cy = 0.5 * height + view.shift_y * width;
  cam.R.row(0) = right.transpose();
  cam.R.row(1) = down.transpose();
  cam.R.row(2) = forward.transpose();
  cam.t = -cam.R * center;
  return cam;
}

ViewParams ViewFromCamera(const Camera& cam, const Eigen::Vector3d& target) {
  ViewParams v;
  const Eigen::Vector3d offset = cam.Center() - target;
  v.distance = offset.norm();
  VA_CHECK(v.distance > 0, "camera centre coincides with the target");
  const Eigen::Vector3d dir = offset / v.distance;
  v.elevation = RadToDeg(std::asin(std::clamp(dir.z(), -1.0, 1.0)));
  const Eigen::Vector3d right = cam.R.row(0).transpose();
  const Eigen::Vector3d forward = cam.R.row(2).transpose();
  double a;
  if (std::hypot(dir.x(), dir.y()) > 1e-9) {
    a = std::atan2(dir.x(), -dir.y());
  } else {
    a = std::atan2(right.y(), right.x());  // at the pole the roll is folded into the azimuth
  }
  v.azimuth = RadToDeg(a);
  if (v.azimuth < 0) v.azimuth += 360.0;
  const Eigen::Vector3d right0(std::cos(a), std::sin(a), 0.0);
  const Eigen::Vector3d up0 = right0.cross(forward);
  v.roll = RadToDeg(std::atan2(right.dot(up0), right.dot(right0)));
  v.focal_mm = cam.fx / cam.width * kSensorWidthMm;
  v.shift_x = (0.5 * cam.width - cam.cx) / cam.width;
  v.shift_y = (cam.cy - 0.5 * cam.height) / cam.width;
  return v;
}

double AzimuthErrorDeg(double a, double b) {
  double d = std::fmod(std::fabs(a - b), 360.0);
  return d > 180.0 ? 360.0 - d : d;
}

}  // namespace viewaug
