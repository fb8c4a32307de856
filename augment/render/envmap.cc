#include "augment/render/envmap.h"

#include <algorithm>
#include <cmath>
#include <map>
#include <mutex>

#include <opencv2/imgproc.hpp>

#include "augment/render/exr.h"
#include "core/camera.h"
#include "core/error.h"

namespace viewaug {
namespace {

constexpr float kPiF = 3.14159265358979323846f;

// Unit direction of the centre of texel (x, y) of a w x h equirectangular map (Blender's mapping).
Eigen::Vector3f TexelDirection(double x, double y, int w, int h) {
  const double phi = kPi - 2.0 * kPi * (x + 0.5) / w;  // atan2(d.y, d.x)
  const double theta = kPi * (y + 0.5) / h;             // polar angle from +Z
  return Eigen::Vector3f(static_cast<float>(std::sin(theta) * std::cos(phi)),
                         static_cast<float>(std::sin(theta) * std::sin(phi)),
                         static_cast<float>(std::cos(theta)));
}

// Exact solid angle of one texel in row y.
double TexelSolidAngle(int y, int w, int h) {
  return (2.0 * kPi / w) * (std::cos(kPi * y / h) - std::cos(kPi * (y + 1) / h));
}

// Real SH basis up to l = 2, index l*l + l + m.
void ShBasis(const Eigen::Vector3f& d, float* y) {
  const float x = d.x(), yy = d.y(), z = d.z();
  y[0] = 0.282095f;
  y[1] = 0.488603f * yy;
  y[2] = 0.488603f * z;
  y[3] = 0.488603f * x;
  y[4] = 1.092548f * x * yy;
  y[5] = 1.092548f * yy * z;
  y[6] = 0.315392f * (3.0f * z * z - 1.0f);
  y[7] = 1.092548f * x * z;
  y[8] = 0.546274f * (x * x - yy * yy);
}

// Median cut (Debevec 2005) on an energy image: splits [x0,x1) x [y0,y1) recursively.
struct Region {
  int x0, x1, y0, y1;
};

}  // namespace

EnvironmentLight::EnvironmentLight(const cv::Mat& rgb, double rotation_deg, const std::string& name)
    : name_(name) {
  if (rgb.empty() || rgb.type() != CV_32FC3)
    throw InputError(Str(name, ": environment map must be a non-empty float RGB image"));
  if (rgb.cols != 2 * rgb.rows)
    throw InputError(Str(name, ": environment map is ", rgb.cols, "x", rgb.rows,
                         ", an equirectangular map must be twice as wide as high"));
  if (!std::isfinite(rotation_deg))
    throw InputError(Str(name, ": environment rotation is not finite"));
  map_ = rgb.clone();
  for (int y = 0; y < map_.rows; ++y) {
    auto* row = map_.ptr<cv::Vec3f>(y);
    for (int x = 0; x < map_.cols; ++x)
      for (int k = 0; k < 3; ++k) {
        float& v = row[x][k];
        if (!std::isfinite(v)) throw InputError(Str(name, ": environment map has a non-finite texel at (", x, ", ", y, ")"));
        v = std::max(v, 0.0f);  // tiny negative values from lossy HDR encodings
      }
  }
  const double r = DegToRad(rotation_deg);
  cos_r_ = static_cast<float>(std::cos(r));
  sin_r_ = static_cast<float>(std::sin(r));
  const int w = map_.cols, h = map_.rows;
  // Rotating the environment by +r means texel direction d0 (unrotated) is seen at Rz(r) d0.
  auto rotate = [&](const Eigen::Vector3f& d) {
    return Eigen::Vector3f(cos_r_ * d.x() - sin_r_ * d.y(), sin_r_ * d.x() + cos_r_ * d.y(), d.z());
  };

  // SH projection over the full map with exact texel solid angles.
  std::vector<Eigen::Vector3d> sh(9, Eigen::Vector3d::Zero());
  for (int y = 0; y < h; ++y) {
    const double dw = TexelSolidAngle(y, w, h);
    const auto* row = map_.ptr<cv::Vec3f>(y);
    for (int x = 0; x < w; ++x) {
      float basis[9];
      ShBasis(rotate(TexelDirection(x, y, w, h)), basis);
      const Eigen::Vector3d l(row[x][0], row[x][1], row[x][2]);
      for (int i = 0; i < 9; ++i) sh[i] += (basis[i] * dw) * l;
    }
  }
  sh_.resize(9);
  for (int i = 0; i < 9; ++i) sh_[i] = sh[i].cast<float>();

  // Blurred copy for glossy reflections: 64 x 32, then a Gaussian of ~1 texel (~6 degrees).
  cv::Mat small;
  cv::resize(map_, small, cv::Size(64, 32), 0, 0, cv::INTER_AREA);
  cv::GaussianBlur(small, blurred_, cv::Size(5, 5), 1.0, 1.0, cv::BORDER_REPLICATE);

  // Median-cut lights on a <= 256 x 128 copy, energy = luminance x solid angle.
  cv::Mat mc = map_;
  if (w > 256) cv::resize(map_, mc, cv::Size(256, 128), 0, 0, cv::INTER_AREA);
  const int mw = mc.cols, mh = mc.rows;
  cv::Mat energy(mh, mw, CV_64F);
  for (int y = 0; y < mh; ++y) {
    const double dw = TexelSolidAngle(y, mw, mh);
    for (int x = 0; x < mw; ++x) {
      const cv::Vec3f c = mc.at<cv::Vec3f>(y, x);
      energy.at<double>(y, x) = (0.2126 * c[0] + 0.7152 * c[1] + 0.0722 * c[2]) * dw + 1e-12 * dw;
    }
  }
  cv::Mat integral;  // summed-area table of energy, (mh+1) x (mw+1)
  cv::integral(energy, integral, CV_64F);
  auto sum = [&](int x0, int x1, int y0, int y1) {
    return integral.at<double>(y1, x1) - integral.at<double>(y0, x1) - integral.at<double>(y1, x0) +
           integral.at<double>(y0, x0);
  };
  std::vector<Region> regions{{0, mw, 0, mh}};
  for (int level = 0; level < 4; ++level) {  // 2^4 = 16 lights
    std::vector<Region> next;
    for (const Region& g : regions) {
      const double lat = kPi * (0.5 * (g.y0 + g.y1)) / mh;
      const double wx = (g.x1 - g.x0) * std::sin(lat);  // angular width in units of rows
      const bool split_x = wx >= (g.y1 - g.y0) && g.x1 - g.x0 > 1;
      const bool can_y = g.y1 - g.y0 > 1;
      if (!split_x && !can_y) {
        next.push_back(g);
        continue;
      }
      const double total = sum(g.x0, g.x1, g.y0, g.y1);
      if (split_x) {
        int s = g.x0 + 1;
        while (s < g.x1 - 1 && sum(g.x0, s, g.y0, g.y1) < 0.5 * total) ++s;
        next.push_back({g.x0, s, g.y0, g.y1});
        next.push_back({s, g.x1, g.y0, g.y1});
      } else {
        int s = g.y0 + 1;
        while (s < g.y1 - 1 && sum(g.x0, g.x1, g.y0, s) < 0.5 * total) ++s;
        next.push_back({g.x0, g.x1, g.y0, s});
        next.push_back({g.x0, g.x1, s, g.y1});
      }
    }
    regions.swap(next);
  }
  for (const Region& g : regions) {
    Eigen::Vector3d dir = Eigen::Vector3d::Zero(), power = Eigen::Vector3d::Zero();
    for (int y = g.y0; y < g.y1; ++y) {
      const double dw = TexelSolidAngle(y, mw, mh);
      for (int x = g.x0; x < g.x1; ++x) {
        const cv::Vec3f c = mc.at<cv::Vec3f>(y, x);
        power += dw * Eigen::Vector3d(c[0], c[1], c[2]);
        dir += energy.at<double>(y, x) * TexelDirection(x, y, mw, mh).cast<double>();
      }
    }
    if (dir.norm() < 1e-30) continue;
    lights_.push_back({rotate(dir.normalized().cast<float>()), power.cast<float>()});
  }
}

EnvironmentLight EnvironmentLight::FromExr(const std::string& path, double rotation_deg) {
  return EnvironmentLight(ReadRgbExr(path), rotation_deg, path);
}

EnvironmentLight EnvironmentLight::Constant(const Eigen::Vector3f& radiance) {
  cv::Mat m(32, 64, CV_32FC3, cv::Scalar(radiance.x(), radiance.y(), radiance.z()));
  return EnvironmentLight(m, 0.0, "constant environment");
}

Eigen::Vector3f EnvironmentLight::Lookup(const cv::Mat& map, const Eigen::Vector3f& d) const {
  // Undo the rotation: the map is stored unrotated.
  const float x = cos_r_ * d.x() + sin_r_ * d.y();
  const float y = -sin_r_ * d.x() + cos_r_ * d.y();
  const float z = std::clamp(d.z(), -1.0f, 1.0f);
  const int w = map.cols, h = map.rows;
  float u = (kPiF - std::atan2(y, x)) / (2.0f * kPiF);
  float v = std::acos(z) / kPiF;
  // Bilinear, wrapping in u, clamping in v.
  const float fx = u * w - 0.5f, fy = std::clamp(v * h - 0.5f, 0.0f, static_cast<float>(h - 1));
  const int x0 = static_cast<int>(std::floor(fx)), y0 = static_cast<int>(fy);
  const float ax = fx - x0, ay = fy - y0;
  const int xa = ((x0 % w) + w) % w, xb = (xa + 1) % w, y1 = std::min(y0 + 1, h - 1);
  const cv::Vec3f* r0 = map.ptr<cv::Vec3f>(y0);
  const cv::Vec3f* r1 = map.ptr<cv::Vec3f>(y1);
  const cv::Vec3f c = (1 - ay) * ((1 - ax) * r0[xa] + ax * r0[xb]) + ay * ((1 - ax) * r1[xa] + ax * r1[xb]);
  return {c[0], c[1], c[2]};
}

Eigen::Vector3f EnvironmentLight::Radiance(const Eigen::Vector3f& d) const { return Lookup(map_, d); }
Eigen::Vector3f EnvironmentLight::BlurredRadiance(const Eigen::Vector3f& d) const {
  return Lookup(blurred_, d);
}

Eigen::Vector3f EnvironmentLight::Irradiance(const Eigen::Vector3f& n) const {
  // E = sum_l A_l sum_m L_lm Y_lm(n), A_0 = pi, A_1 = 2 pi / 3, A_2 = pi / 4.
  float y[9];
  ShBasis(n, y);
  const float a[9] = {kPiF,        2 * kPiF / 3, 2 * kPiF / 3, 2 * kPiF / 3, kPiF / 4,
                      kPiF / 4,    kPiF / 4,     kPiF / 4,     kPiF / 4};
  Eigen::Vector3f e = Eigen::Vector3f::Zero();
  for (int i = 0; i < 9; ++i) e += (a[i] * y[i]) * sh_[i];
  return e.cwiseMax(0.0f);
}

std::shared_ptr<const EnvironmentLight> SharedEnvironment(const std::string& path,
                                                          double rotation_deg) {
  static std::mutex mu;
  static std::map<std::pair<std::string, double>, std::shared_ptr<const EnvironmentLight>> cache;
  const auto key = std::make_pair(path, rotation_deg);
  {
    std::lock_guard<std::mutex> lock(mu);
    auto it = cache.find(key);
    if (it != cache.end()) return it->second;
  }
  auto env = std::make_shared<const EnvironmentLight>(
      path.empty() ? EnvironmentLight::Constant(Eigen::Vector3f(1, 1, 1))
                   : EnvironmentLight::FromExr(path, rotation_deg));
  std::lock_guard<std::mutex> lock(mu);
  return cache.emplace(key, env).first->second;
}

}  // namespace viewaug
