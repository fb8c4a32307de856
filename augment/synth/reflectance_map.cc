#include "augment/synth/reflectance_map.h"

#include <algorithm>
#include <array>
#include <cmath>
#include <vector>

#include "augment/render/flow.h"
#include "augment/synth/histogram.h"
#include "augment/synth/internal.h"
#include "core/color.h"
#include "core/error.h"
#include "core/parallel.h"
#include "core/rng.h"

namespace viewaug {

Eigen::Vector2f EncodeViewDirection(const Eigen::Vector3f& n) {
  const float az = std::max(0.0f, -n.z());  // clamp normals behind the horizon onto it
  const float s = std::abs(n.x()) + std::abs(n.y()) + az;
  if (!(s > 0)) return {0.0f, 0.0f};
  const float px = n.x() / s, py = n.y() / s;
  return {px + py, px - py};
}

Eigen::Vector3f DecodeViewDirection(const Eigen::Vector2f& uv) {
  const float px = 0.5f * (uv.x() + uv.y()), py = 0.5f * (uv.x() - uv.y());
  const float pz = -std::max(0.0f, 1.0f - std::abs(px) - std::abs(py));
  return Eigen::Vector3f(px, py, pz).normalized();
}

cv::Vec3f ReflectanceMaps::Lookup(int material, const Eigen::Vector3f& n_view) const {
  VA_CHECK(material >= 0 && material < static_cast<int>(maps.size()), "material ", material, " has no map");
  const cv::Mat& m = maps[material];
  const Eigen::Vector2f uv = EncodeViewDirection(n_view);
  const float N = static_cast<float>(directions);
  const float fx = std::clamp((uv.x() + 1.0f) * 0.5f * N - 0.5f, 0.0f, N - 1.0f);
  const float fy = std::clamp((uv.y() + 1.0f) * 0.5f * N - 0.5f, 0.0f, N - 1.0f);
  const int x0 = std::min(static_cast<int>(fx), directions - 1), y0 = std::min(static_cast<int>(fy), directions - 1);
  const int x1 = std::min(x0 + 1, directions - 1), y1 = std::min(y0 + 1, directions - 1);
  const float ax = fx - x0, ay = fy - y0;
  const cv::Vec3f* r0 = m.ptr<cv::Vec3f>(y0);
  const cv::Vec3f* r1 = m.ptr<cv::Vec3f>(y1);
  return (r0[x0] * (1 - ax) + r0[x1] * ax) * (1 - ay) + (r1[x0] * (1 - ax) + r1[x1] * ax) * ay;
}

namespace {

// One non-empty (material, bin) of the photo.
struct Bin {
  int material;
  float weight;  // pixel count
  float nx, ny, nz;  // unit mean normal
  float c[3];        // sum of f1
};

}  // namespace

ReflectanceMaps BuildReflectanceMaps(const cv::Mat& photo, const GBuffer& source, int num_materials,
                                     const ReflectanceMapOptions& options) {
  std::string why;
  VA_CHECK(options.Check(&why), why);
  VA_CHECK(photo.type() == CV_32FC3 && photo.rows == source.height() && photo.cols == source.width(),
           "photo must be CV_32FC3 of the source G-buffer's size");
  VA_CHECK(num_materials >= 1, "no materials");
  const int N = options.directions;
  const int B = 2 * N;  // binning resolution
  // Bin the photo's object pixels per material.
  std::vector<std::vector<double>> acc(num_materials);  // per material: B*B*(1 + 3 + 3)
  ReflectanceMaps maps;
  maps.directions = N;
  maps.pixels.assign(num_materials, 0);
  int total = 0;
  for (int y = 0; y < source.height(); ++y)
    for (int x = 0; x < source.width(); ++x) {
      if (!source.mask.at<uint8_t>(y, x)) continue;
      const int mat = source.material.at<int>(y, x);
      if (mat < 0 || mat >= num_materials) continue;
      const cv::Vec3f nv = source.normal_view.at<cv::Vec3f>(y, x);
      const Eigen::Vector3f n(nv[0], nv[1], nv[2]);
      if (!(n.squaredNorm() > 0)) continue;
      const Eigen::Vector2f uv = EncodeViewDirection(n);
      const int bx = std::clamp(static_cast<int>((uv.x() + 1.0f) * 0.5f * B), 0, B - 1);
      const int by = std::clamp(static_cast<int>((uv.y() + 1.0f) * 0.5f * B), 0, B - 1);
      auto& a = acc[mat];
      if (a.empty()) a.assign(static_cast<size_t>(B) * B * 7, 0.0);
      double* e = &a[(static_cast<size_t>(by) * B + bx) * 7];
      const cv::Vec3f c = photo.at<cv::Vec3f>(y, x);
      e[0] += 1;
      e[1] += n.x(), e[2] += n.y(), e[3] += n.z();
      e[4] += c[0], e[5] += c[1], e[6] += c[2];
      ++maps.pixels[mat];
      ++total;
    }
  if (total == 0) throw InputError("the model does not cover the photo: no object pixel to build reflectance maps from");
  std::vector<Bin> bins;
  for (int m = 0; m < num_materials; ++m) {
    if (acc[m].empty()) continue;
    for (int b = 0; b < B * B; ++b) {
      const double* e = &acc[m][static_cast<size_t>(b) * 7];
      if (e[0] == 0) continue;
      Eigen::Vector3d n(e[1], e[2], e[3]);
      n = n.norm() > 0 ? n.normalized() : Eigen::Vector3d(0, 0, -1);
      bins.push_back({m, static_cast<float>(e[0]), static_cast<float>(n.x()), static_cast<float>(n.y()),
                      static_cast<float>(n.z()),
                      {static_cast<float>(e[4]), static_cast<float>(e[5]), static_cast<float>(e[6])}});
    }
  }
  // Kernel table over t = 1 - <n, omega> in [0, 2].
  constexpr int kTable = 2048;
  std::array<float, kTable + 2> kernel;
  for (int i = 0; i <= kTable + 1; ++i) {
    const double t = 2.0 * i / kTable;
    kernel[i] = static_cast<float>(std::exp(-options.alpha * t * t));
  }
  const float u = static_cast<float>(options.unobserved_weight);
  maps.maps.assign(num_materials, cv::Mat());
  for (auto& m : maps.maps) m = cv::Mat(N, N, CV_32FC3, cv::Scalar(0, 0, 0));
  ParallelForRange(0, static_cast<int64_t>(N) * N, [&](int64_t lo, int64_t hi) {
    std::vector<double> S(static_cast<size_t>(num_materials) * 4);
    for (int64_t k = lo; k < hi; ++k) {
      const int i = static_cast<int>(k % N), j = static_cast<int>(k / N);
      const Eigen::Vector3f w = DecodeViewDirection(
          {-1.0f + (i + 0.5f) * 2.0f / N, -1.0f + (j + 0.5f) * 2.0f / N});
      std::fill(S.begin(), S.end(), 0.0);
      for (const Bin& b : bins) {
        const float t = std::clamp(1.0f - (b.nx * w.x() + b.ny * w.y() + b.nz * w.z()), 0.0f, 2.0f);
        const float p = t * (kTable / 2.0f);
        const int ti = static_cast<int>(p);
        const float f = p - ti;
        const float g = kernel[ti] * (1 - f) + kernel[ti + 1] * f;
        double* s = &S[static_cast<size_t>(b.material) * 4];
        s[0] += g * b.weight;
        s[1] += g * b.c[0], s[2] += g * b.c[1], s[3] += g * b.c[2];
      }
      double all[4] = {0, 0, 0, 0};
      for (int m = 0; m < num_materials; ++m)
        for (int c = 0; c < 4; ++c) all[c] += S[m * 4 + c];
      for (int m = 0; m < num_materials; ++m) {
        const double* s = &S[m * 4];
        const double den = s[0] + u * (all[0] - s[0]);
        cv::Vec3f v(0, 0, 0);
        if (den > 0)
          for (int c = 0; c < 3; ++c) v[c] = static_cast<float>((s[c + 1] + u * (all[c + 1] - s[c + 1])) / den);
        maps.maps[m].at<cv::Vec3f>(j, i) = v;
      }
    }
  }, 16);
  return maps;
}

cv::Mat ShadeWithReflectanceMaps(const ReflectanceMaps& maps, const GBuffer& target, const cv::Mat& ao) {
  VA_CHECK(ao.empty() || (ao.type() == CV_32F && ao.size() == target.mask.size()), "bad AO plane");
  VA_CHECK(target.material.size() == target.mask.size() && target.normal_view.size() == target.mask.size(),
           "ShadeWithReflectanceMaps: the target needs its material and normal_view planes (kReflectanceMapPlanes)");
  cv::Mat out(target.height(), target.width(), CV_32FC3);  // every pixel written below
  const int nm = static_cast<int>(maps.maps.size());
  ParallelForRange(0, target.height(), [&](int64_t lo, int64_t hi) {
    for (int y = static_cast<int>(lo); y < hi; ++y) {
      const uint8_t* mk = target.mask.ptr<uint8_t>(y);
      const int* mat = target.material.ptr<int>(y);
      const cv::Vec3f* nv = target.normal_view.ptr<cv::Vec3f>(y);
      cv::Vec3f* o = out.ptr<cv::Vec3f>(y);
      for (int x = 0; x < target.width(); ++x) {
        if (!mk[x] || mat[x] < 0 || mat[x] >= nm) {
          o[x] = cv::Vec3f(0, 0, 0);
          continue;
        }
        cv::Vec3f v = maps.Lookup(mat[x], Eigen::Vector3f(nv[x][0], nv[x][1], nv[x][2]));
        if (!ao.empty()) v *= ao.at<float>(y, x);
        o[x] = v;
      }
    }
  }, 4);
  return out;
}

cv::Mat AmbientOcclusion(const RenderScene& scene, const GBuffer& target, int samples, double distance,
                         uint64_t seed) {
  VA_CHECK(samples >= 0 && distance > 0, "bad AO parameters");
  cv::Mat ao(target.height(), target.width(), CV_32F, cv::Scalar(1.0f));
  if (samples == 0) return ao;
  VA_CHECK(target.position.size() == target.mask.size() && target.normal.size() == target.mask.size(),
           "AmbientOcclusion: the target needs its position and normal planes (kAmbientOcclusionPlanes)");
  const int W = target.width();
  const float dist = static_cast<float>(distance);
  ParallelForRange(0, target.height(), [&](int64_t lo, int64_t hi) {
    constexpr int P = RenderScene::kPacket;
    Eigen::Vector3f org[P], dir[P];
    bool active[P], occluded[P];
    for (int y = static_cast<int>(lo); y < hi; ++y)
      for (int x = 0; x < W; ++x) {
        if (!target.mask.at<uint8_t>(y, x)) continue;
        const cv::Vec3f pv = target.position.at<cv::Vec3f>(y, x), nv = target.normal.at<cv::Vec3f>(y, x);
        const Eigen::Vector3f p(pv[0], pv[1], pv[2]), n(nv[0], nv[1], nv[2]);
        // Orthonormal frame about n (Duff et al. 2017).
        const float sgn = std::copysign(1.0f, n.z());
        const float a = -1.0f / (sgn + n.z()), b = n.x() * n.y() * a;
        const Eigen::Vector3f t1(1.0f + sgn * n.x() * n.x() * a, sgn * b, -sgn * n.x());
        const Eigen::Vector3f t2(b, sgn + n.y() * n.y() * a, -n.y());
        Rng rng(Mix64(seed ^ static_cast<uint64_t>(static_cast<int64_t>(y) * W + x)));
        int escaped = 0;
        for (int s0 = 0; s0 < samples; s0 += P) {
          const int m = std::min(P, samples - s0);
          for (int k = 0; k < m; ++k) {
            // Cosine-weighted hemisphere (Malley's method).
            const double r = std::sqrt(rng.Uniform()), phi = 2 * kPi * rng.Uniform();
            const float lx = static_cast<float>(r * std::cos(phi)), ly = static_cast<float>(r * std::sin(phi));
            const float lz = std::sqrt(std::max(0.0f, 1.0f - lx * lx - ly * ly));
            dir[k] = (lx * t1 + ly * t2 + lz * n).normalized();
            org[k] = p + 1e-4f * n;
            active[k] = true;
            occluded[k] = false;
          }
          scene.OccludedPacket(m, active, org, dir, 1e-4f, dist, occluded);
          for (int k = 0; k < m; ++k) escaped += occluded[k] ? 0 : 1;
        }
        ao.at<float>(y, x) = static_cast<float>(escaped) / samples;
      }
  }, 4);
  return ao;
}

SynthesisResult ReflectanceMapSynthesis(const SynthesisInput& input, const ReflectanceMapOptions& options) {
  synth_internal::RequireValid(input);
  std::string why;
  VA_CHECK(options.Check(&why), why);
  const GBuffer gs = synth_internal::SourceGeometry(input);  // cached per source when input.cache
  // Only the planes read below: shading, AO, and the flow's visibility test.
  const GBuffer gt = synth_internal::RenderGuide(
      input, input.target, false, false, 0,
      kReflectanceMapPlanes | (input.render.ao_samples > 0 ? kAmbientOcclusionPlanes : 0u) | kFlowTargetPlanes);
  cv::Mat f1, ref_lab;  // ref_lab: the photo's object pixels in Lab (histogram matching)
  std::shared_ptr<const ReflectanceMaps> maps;
  SynthesisCache::Impl* cache = input.cache ? &input.cache->impl() : nullptr;
  const auto same_options = [&](const ReflectanceMapOptions& o) {
    return o.alpha == options.alpha && o.directions == options.directions &&
           o.histogram_matching == options.histogram_matching && o.unobserved_weight == options.unobserved_weight;
  };
  if (cache && cache->rm_valid && same_options(cache->rm_options)) {
    // SourceGeometry above left the cache holding this source (or cleared rm_valid).
    f1 = cache->photo_linear;
    maps = cache->maps;
    ref_lab = cache->reference_lab;
  } else {
    f1 = BgrToLinearRgb(input.photo);
    const int nm = static_cast<int>(input.scene->mesh().materials.size());
    maps = std::make_shared<const ReflectanceMaps>(BuildReflectanceMaps(f1, gs, nm, options));
    if (options.histogram_matching) ref_lab = ReferenceLab(f1, synth_internal::To255(gs.mask));
    if (cache) {
      cache->rm_valid = true;
      cache->rm_options = options;
      cache->photo_linear = f1;
      cache->maps = maps;
      cache->reference_lab = ref_lab;
    }
  }
  const cv::Mat ao = AmbientOcclusion(*input.scene, gt, input.render.ao_samples, input.render.ao_distance,
                                      input.render.seed);
  cv::Mat f2 = ShadeWithReflectanceMaps(*maps, gt, ao);
  const cv::Mat mask = synth_internal::To255(gt.mask);
  if (options.histogram_matching) f2 = MatchHistogramsLabTo(f2, mask, ref_lab);  // = MatchHistogramsLab vs f1
  SynthesisResult r;
  r.image = LinearRgbToBgr(f2);
  cv::Mat bg;
  cv::bitwise_not(mask, bg);
  r.image.setTo(cv::Scalar(0, 0, 0), bg);
  r.mask = mask;
  const Flow flow = ComputeFlow(gt, gs, input.source, FlowOptions{0.01, false});
  r.visible = synth_internal::VisibleObject(gt, flow);
  return r;
}

}  // namespace viewaug
