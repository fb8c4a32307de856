// The one JSON form of cameras, views and 4x4 transforms (alignment files, provenance).
// Readers throw std::invalid_argument or nlohmann::json::exception on a malformed value; the
// caller, which knows the file, turns that into an InputError naming it.
#pragma once

#include <Eigen/Core>
#include <nlohmann/json.hpp>

#include "core/camera.h"

namespace viewaug {

// {"width", "height", "fx", "fy", "cx", "cy", "R" (9 numbers, row-major), "t" (3)}.
nlohmann::json CameraToJson(const Camera& c);
Camera CameraFromJson(const nlohmann::json& j);

// {"azimuth", "elevation", "distance", "focal_mm", "roll", "shift_x", "shift_y"}; the shifts
// default to 0 when absent.
nlohmann::json ViewToJson(const ViewParams& v);
ViewParams ViewFromJson(const nlohmann::json& j);

// 16 numbers, row-major.
nlohmann::json Matrix4ToJson(const Eigen::Matrix4d& m);
Eigen::Matrix4d Matrix4FromJson(const nlohmann::json& a);

// [x, y, z].
nlohmann::json Vec3ToJson(const Eigen::Vector3d& v);
Eigen::Vector3d Vec3FromJson(const nlohmann::json& a);

}  // namespace viewaug
