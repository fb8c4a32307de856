#include "core/camera_json.h"

#include <stdexcept>

namespace viewaug {

using nlohmann::json;

json CameraToJson(const Camera& c) {
  json R = json::array();
  for (int i = 0; i < 3; ++i)
    for (int j = 0; j < 3; ++j) R.push_back(c.R(i, j));
  return {{"width", c.width}, {"height", c.height}, {"fx", c.fx}, {"fy", c.fy}, {"cx", c.cx},
          {"cy", c.cy}, {"R", R}, {"t", {c.t.x(), c.t.y(), c.t.z()}}};
}

Camera CameraFromJson(const json& j) {
  Camera c;
  c.width = j.at("width").get<int>();
  c.height = j.at("height").get<int>();
  c.fx = j.at("fx").get<double>();
  c.fy = j.at("fy").get<double>();
  c.cx = j.at("cx").get<double>();
  c.cy = j.at("cy").get<double>();
  const json& R = j.at("R");
  if (!R.is_array() || R.size() != 9) throw std::invalid_argument("camera R needs 9 numbers");
  for (int i = 0; i < 9; ++i) c.R(i / 3, i % 3) = R[i].get<double>();
  c.t = Vec3FromJson(j.at("t"));
  return c;
}

json ViewToJson(const ViewParams& v) {
  return {{"azimuth", v.azimuth}, {"elevation", v.elevation}, {"distance", v.distance},
          {"focal_mm", v.focal_mm}, {"roll", v.roll}, {"shift_x", v.shift_x}, {"shift_y", v.shift_y}};
}

ViewParams ViewFromJson(const json& j) {
  ViewParams v;
  v.azimuth = j.at("azimuth").get<double>();
  v.elevation = j.at("elevation").get<double>();
  v.distance = j.at("distance").get<double>();
  v.focal_mm = j.at("focal_mm").get<double>();
  v.roll = j.at("roll").get<double>();
  v.shift_x = j.value("shift_x", 0.0);
  v.shift_y = j.value("shift_y", 0.0);
  return v;
}

json Matrix4ToJson(const Eigen::Matrix4d& m) {
  json a = json::array();
  for (int r = 0; r < 4; ++r)
    for (int c = 0; c < 4; ++c) a.push_back(m(r, c));
  return a;
}

Eigen::Matrix4d Matrix4FromJson(const json& a) {
  if (!a.is_array() || a.size() != 16) throw std::invalid_argument("a 4x4 matrix needs 16 numbers");
  Eigen::Matrix4d m;
  for (int i = 0; i < 16; ++i) m(i / 4, i % 4) = a[i].get<double>();
  return m;
}

json Vec3ToJson(const Eigen::Vector3d& v) { return {v.x(), v.y(), v.z()}; }

Eigen::Vector3d Vec3FromJson(const json& a) {
  if (!a.is_array() || a.size() != 3) throw std::invalid_argument("expected 3 numbers");
  return {a[0].get<double>(), a[1].get<double>(), a[2].get<double>()};
}

}  // namespace viewaug
