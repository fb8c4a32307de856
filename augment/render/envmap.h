// Image-based lighting from an equirectangular HDR environment map.
//
// Direction <-> map convention (Blender's, so the light probes in
// /usr/share/blender/datafiles/studiolights/world/ look as in Blender): world +Z is up; a unit
// direction d maps to u = (pi - atan2(d.y, d.x)) / (2 pi), v = acos(d.z) / pi, with (u, v) in
// [0, 1)^2, u across columns, v down the rows (row 0 = zenith). The map's centre column looks
// along +X. A rotation of `rotation_deg` turns the environment counterclockwise about +Z
// (seen from above): Radiance(d) = map(Rz(-rotation) d).
// Precomputed once per map: 9 SH irradiance coefficients (Ramamoorthi & Hanrahan 2001), 16
// median-cut directional lights (Debevec 2005) and a blurred copy for glossy reflections.
#pragma once

#include <memory>
#include <string>
#include <vector>

#include <Eigen/Core>
#include <opencv2/core.hpp>

namespace viewaug {

struct DirectionalLight {
  Eigen::Vector3f direction;  // unit, towards the light (world)
  Eigen::Vector3f power;      // sum of radiance x solid angle over the light's region (RGB)
};

class EnvironmentLight {
 public:
  // `rgb` is CV_32FC3 linear R, G, B (not BGR), width = 2 x height, finite and >= 0.
  // Throws InputError naming `name` otherwise.
  EnvironmentLight(const cv::Mat& rgb, double rotation_deg, const std::string& name);
  // Reads an EXR (ReadRgbExr). Throws InputError("PATH: ...").
  static EnvironmentLight FromExr(const std::string& path, double rotation_deg);
  // A constant environment of the given radiance.
  static EnvironmentLight Constant(const Eigen::Vector3f& radiance);

  // Radiance arriving from unit direction d (bilinear on the full-resolution map).
  Eigen::Vector3f Radiance(const Eigen::Vector3f& d) const;
  // Irradiance E(n) = int L(w) max(0, n.w) dw on a surface with unit normal n, from SH9.
  Eigen::Vector3f Irradiance(const Eigen::Vector3f& n) const;
  // Radiance of the blurred map (glossy reflections, photo mode).
  Eigen::Vector3f BlurredRadiance(const Eigen::Vector3f& d) const;
  // Median-cut lights; the sum of their power is the map's integral of radiance over the sphere.
  const std::vector<DirectionalLight>& lights() const { return lights_; }
  // SH coefficients (index l*l + l + m), RGB, of the (rotated) map.
  const std::vector<Eigen::Vector3f>& sh() const { return sh_; }
  const std::string& name() const { return name_; }

 private:
  Eigen::Vector3f Lookup(const cv::Mat& map, const Eigen::Vector3f& d) const;
  std::string name_;
  cv::Mat map_;      // CV_32FC3, unrotated
  cv::Mat blurred_;  // CV_32FC3, small, unrotated
  float cos_r_ = 1, sin_r_ = 0;
  std::vector<Eigen::Vector3f> sh_;
  std::vector<DirectionalLight> lights_;
};

// The environment for (path, rotation): "" = Constant(1, 1, 1). Loaded once and cached for the
// process (thread-safe; entries are immutable). Throws InputError("PATH: ...").
std::shared_ptr<const EnvironmentLight> SharedEnvironment(const std::string& path,
                                                          double rotation_deg);

}  // namespace viewaug
