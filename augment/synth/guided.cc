#include "augment/synth/guided.h"

#include <immintrin.h>

#include <algorithm>
#include <array>
#include <cmath>
#include <vector>

#include "augment/render/flow.h"
#include "augment/synth/internal.h"
#include "core/error.h"
#include "core/isa.h"
#include "core/parallel.h"

namespace viewaug {

bool GuidedSampling::Check(std::string* why) const {
  auto fail = [&](const std::string& m) {
    if (why) *why = m;
    return false;
  };
  if (window_stride < 1 || window_stride > 64) return fail(Str("window_stride: ", window_stride, " is not in [1, 64]"));
  if (global_samples < 1 || global_samples > 4096)
    return fail(Str("global_samples: ", global_samples, " is not in [1, 4096]"));
  return true;
}

namespace {

// CIE L*a*b* (D65) of linear sRGB primaries. Hand-written rather than cv::cvtColor
// (COLOR_LRGB2Lab, which agrees within 0.05: tests/synth SynthReflectance.LabAgreesWithOpenCv):
// it runs once per pixel inside the feature loop, where a 1x1 Mat per call costs more than the
// arithmetic, and OpenCV's float path would change every guided view's bytes.
void LinearRgbToLab(const float rgb[3], float lab[3]) {
  const double r = rgb[0], g = rgb[1], b = rgb[2];
  const double X = (0.4124564 * r + 0.3575761 * g + 0.1804375 * b) / 0.95047;
  const double Y = 0.2126729 * r + 0.7151522 * g + 0.0721750 * b;
  const double Z = (0.0193339 * r + 0.1191920 * g + 0.9503041 * b) / 1.08883;
  auto f = [](double t) { return t > 216.0 / 24389.0 ? std::cbrt(t) : (24389.0 / 27.0 * t + 16.0) / 116.0; };
  const double fx = f(X), fy = f(Y), fz = f(Z);
  lab[0] = static_cast<float>(116.0 * fy - 16.0);
  lab[1] = static_cast<float>(500.0 * (fx - fy));
  lab[2] = static_cast<float>(200.0 * (fy - fz));
}

// Feature layout of one pixel (weights folded in so that the kernel only adds distances).
enum Feature {
  kP0, kP1, kP2,              // w_p * normalised position
  kN0, kN1, kN2,              // unit normal (Dn = w_n (1 - dot); the target side carries w_n)
  kR0, kR1, kR2, kR3, kR4,    // w_r * perceptual reflectance
  kL0, kL1, kL2,              // w_L * radiance
  kX, kY,                     // w_l * pixel centre / max(W, H)
  kQ,                         // sampling quality q on object pixels (0 on the background)
  kQB,                        // sampling quality q on background pixels (0 on the object)
  kC0, kC1, kC2,              // f1, the photo's sRGB-encoded RGB in [0, 1] (source only)
  kU0, kU1, kU2,              // unweighted normalised position (SynthesisInput::disocclude_object)
  kNumFeatures
};

// Structure-of-arrays features of a set of pixels laid out as a (rows x cols) grid.
struct Soa {
  int rows = 0, cols = 0;
  std::vector<float> data;  // feature k of element i at data[k * n + i]
  size_t n() const { return static_cast<size_t>(rows) * cols; }
  const float* f(int k) const { return data.data() + k * n(); }
};

struct Weights {
  float wp, wn, wr, wL, wl;
};

// Features of a G-buffer pixel (no colour / q). Returns false where no surface is defined.
bool PixelFeatures(const GBuffer& g, int x, int y, const Eigen::Vector3f& bmin, float inv_extent,
                   const Weights& w, float inv_dim, float out[kNumFeatures]) {
  const cv::Vec3f p = g.position.at<cv::Vec3f>(y, x);
  if (!std::isfinite(p[0])) return false;
  const cv::Vec3f n = g.normal.at<cv::Vec3f>(y, x);
  const cv::Vec3f kd = g.kd.at<cv::Vec3f>(y, x), ks = g.ks.at<cv::Vec3f>(y, x);
  const cv::Vec3f L = g.radiance.at<cv::Vec3f>(y, x);
  for (int c = 0; c < 3; ++c) {
    out[kU0 + c] = (p[c] - bmin[c]) * inv_extent;
    out[kP0 + c] = w.wp * out[kU0 + c];
    out[kN0 + c] = n[c];
    out[kL0 + c] = w.wL * L[c];
  }
  float r[5];
  const float kdv[3] = {kd[0], kd[1], kd[2]}, ksv[3] = {ks[0], ks[1], ks[2]};
  PerceptualReflectance(kdv, ksv, g.ns.at<float>(y, x), r);
  for (int k = 0; k < 5; ++k) out[kR0 + k] = w.wr * r[k];
  out[kX] = w.wl * (x + 0.5f) * inv_dim;
  out[kY] = w.wl * (y + 0.5f) * inv_dim;
  return true;
}

// Sum of c^s (acc[0]) and c^s f1 (acc[1..3]) over elements [begin, end) of `s`.
// t: target features (normal pre-multiplied by w_n). power: integer exponent (>= 1) or 0 for
// the general exponent `s_exp`.
struct Accum {
  double w = 0, c[3] = {0, 0, 0};
};

inline float Eval(const float* const f[kNumFeatures], size_t i, const float* t, float wn, float eps, int qk) {
  auto sq = [](float a) { return a * a; };
  const float dp = std::sqrt(sq(f[kP0][i] - t[kP0]) + sq(f[kP1][i] - t[kP1]) + sq(f[kP2][i] - t[kP2]));
  const float dn = wn - (f[kN0][i] * t[kN0] + f[kN1][i] * t[kN1] + f[kN2][i] * t[kN2]);
  const float dr = std::sqrt(sq(f[kR0][i] - t[kR0]) + sq(f[kR1][i] - t[kR1]) + sq(f[kR2][i] - t[kR2]) +
                             sq(f[kR3][i] - t[kR3]) + sq(f[kR4][i] - t[kR4]));
  const float dL = std::sqrt(sq(f[kL0][i] - t[kL0]) + sq(f[kL1][i] - t[kL1]) + sq(f[kL2][i] - t[kL2]));
  const float dl = std::sqrt(sq(f[kX][i] - t[kX]) + sq(f[kY][i] - t[kY]));
  return f[qk][i] / std::max(eps, dp + dn + dr + dL + dl);
}

inline float PowS(float c, int power, float s) {
  if (power == 0) return std::pow(c, s);
  float r = c;
  for (int k = 1; k < power; ++k) r *= c;
  return r;
}

// `scale` multiplies c before the power (1 on the direct path; 1 / max c on the normalised
// path, see kDirectMaxS).
void AccumulateScalar(const float* const f[kNumFeatures], size_t begin, size_t end, const float* t,
                      float wn, float eps, int qk, int power, float s, Accum* acc, float scale = 1.0f) {
  float w = 0, c0 = 0, c1 = 0, c2 = 0;
  for (size_t i = begin; i < end; ++i) {
    const float cs = PowS(scale * Eval(f, i, t, wn, eps, qk), power, s);
    w += cs;
    c0 += cs * f[kC0][i];
    c1 += cs * f[kC1][i];
    c2 += cs * f[kC2][i];
  }
  acc->w += w;
  acc->c[0] += c0;
  acc->c[1] += c1;
  acc->c[2] += c2;
}

// f[i..i+8) - t, for AccumulateAvx2.
__attribute__((target("avx2,fma"))) inline __m256 SubAvx2(const float* f, __m256 t) {
  return _mm256_sub_ps(_mm256_loadu_ps(f), t);
}

// AVX2 version of AccumulateScalar for integer powers (8 candidates per step; the tail and
// the lane sums are added in a fixed order, so results do not depend on threads).
__attribute__((target("avx2,fma"))) void AccumulateAvx2(const float* const f[kNumFeatures], size_t begin,
                                                         size_t end, const float* t, float wn, float eps,
                                                         int qk, int power, Accum* acc) {
  __m256 vw = _mm256_setzero_ps(), v0 = _mm256_setzero_ps(), v1 = _mm256_setzero_ps(),
         v2 = _mm256_setzero_ps();
  __m256 tv[kNumFeatures];
  for (int k = 0; k < kQ; ++k) tv[k] = _mm256_set1_ps(t[k]);
  const __m256 vwn = _mm256_set1_ps(wn), veps = _mm256_set1_ps(eps);
  size_t i = begin;
  for (; i + 8 <= end; i += 8) {
    __m256 a = SubAvx2(f[kP0] + i, tv[kP0]), b = SubAvx2(f[kP1] + i, tv[kP1]), c = SubAvx2(f[kP2] + i, tv[kP2]);
    const __m256 dp = _mm256_sqrt_ps(_mm256_fmadd_ps(a, a, _mm256_fmadd_ps(b, b, _mm256_mul_ps(c, c))));
    const __m256 dot = _mm256_fmadd_ps(
        _mm256_loadu_ps(f[kN0] + i), tv[kN0],
        _mm256_fmadd_ps(_mm256_loadu_ps(f[kN1] + i), tv[kN1], _mm256_mul_ps(_mm256_loadu_ps(f[kN2] + i), tv[kN2])));
    const __m256 dn = _mm256_sub_ps(vwn, dot);
    a = SubAvx2(f[kR0] + i, tv[kR0]), b = SubAvx2(f[kR1] + i, tv[kR1]), c = SubAvx2(f[kR2] + i, tv[kR2]);
    __m256 e = SubAvx2(f[kR3] + i, tv[kR3]), g = SubAvx2(f[kR4] + i, tv[kR4]);
    const __m256 dr = _mm256_sqrt_ps(_mm256_fmadd_ps(
        a, a, _mm256_fmadd_ps(b, b, _mm256_fmadd_ps(c, c, _mm256_fmadd_ps(e, e, _mm256_mul_ps(g, g))))));
    a = SubAvx2(f[kL0] + i, tv[kL0]), b = SubAvx2(f[kL1] + i, tv[kL1]), c = SubAvx2(f[kL2] + i, tv[kL2]);
    const __m256 dL = _mm256_sqrt_ps(_mm256_fmadd_ps(a, a, _mm256_fmadd_ps(b, b, _mm256_mul_ps(c, c))));
    a = SubAvx2(f[kX] + i, tv[kX]), b = SubAvx2(f[kY] + i, tv[kY]);
    const __m256 dl = _mm256_sqrt_ps(_mm256_fmadd_ps(a, a, _mm256_mul_ps(b, b)));
    const __m256 D = _mm256_max_ps(veps, _mm256_add_ps(_mm256_add_ps(_mm256_add_ps(dp, dn), _mm256_add_ps(dr, dL)), dl));
    const __m256 cc = _mm256_div_ps(_mm256_loadu_ps(f[qk] + i), D);
    __m256 cs = cc;
    for (int k = 1; k < power; ++k) cs = _mm256_mul_ps(cs, cc);
    vw = _mm256_add_ps(vw, cs);
    v0 = _mm256_fmadd_ps(cs, _mm256_loadu_ps(f[kC0] + i), v0);
    v1 = _mm256_fmadd_ps(cs, _mm256_loadu_ps(f[kC1] + i), v1);
    v2 = _mm256_fmadd_ps(cs, _mm256_loadu_ps(f[kC2] + i), v2);
  }
  alignas(32) float lw[8], l0[8], l1[8], l2[8];
  _mm256_store_ps(lw, vw);
  _mm256_store_ps(l0, v0);
  _mm256_store_ps(l1, v1);
  _mm256_store_ps(l2, v2);
  for (int l = 0; l < 8; ++l) {
    acc->w += lw[l];
    acc->c[0] += l0[l];
    acc->c[1] += l1[l];
    acc->c[2] += l2[l];
  }
  if (i < end) AccumulateScalar(f, i, end, t, wn, eps, qk, power, 0.0f, acc);
}

// AccumulateAvx2's arithmetic lane by lane, for the scalar instruction set (core/isa.h): the
// same operations in the same order (std::fma where it fuses, IEEE sqrt and division, its
// max), so every instruction set gives the same bits. Requires power > 0.
void AccumulateLanes8(const float* const f[kNumFeatures], size_t begin, size_t end, const float* t, float wn,
                      float eps, int qk, int power, Accum* acc) {
  float lw[8] = {}, l0[8] = {}, l1[8] = {}, l2[8] = {};
  size_t i = begin;
  for (; i + 8 <= end; i += 8) {
    for (int l = 0; l < 8; ++l) {
      const size_t j = i + l;
      auto d = [&](int k) { return f[k][j] - t[k]; };
      float a = d(kP0), b = d(kP1), c = d(kP2);
      const float dp = std::sqrt(std::fma(a, a, std::fma(b, b, c * c)));
      const float dot = std::fma(f[kN0][j], t[kN0], std::fma(f[kN1][j], t[kN1], f[kN2][j] * t[kN2]));
      const float dn = wn - dot;
      a = d(kR0), b = d(kR1), c = d(kR2);
      const float e = d(kR3), g = d(kR4);
      const float dr = std::sqrt(std::fma(a, a, std::fma(b, b, std::fma(c, c, std::fma(e, e, g * g)))));
      a = d(kL0), b = d(kL1), c = d(kL2);
      const float dL = std::sqrt(std::fma(a, a, std::fma(b, b, c * c)));
      a = d(kX), b = d(kY);
      const float dl = std::sqrt(std::fma(a, a, b * b));
      const float sum = ((dp + dn) + (dr + dL)) + dl;
      const float D = eps > sum ? eps : sum;  // _mm256_max_ps(eps, sum), NaN included
      const float cc = f[qk][j] / D;
      float cs = cc;
      for (int k = 1; k < power; ++k) cs = cs * cc;
      lw[l] = lw[l] + cs;
      l0[l] = std::fma(cs, f[kC0][j], l0[l]);
      l1[l] = std::fma(cs, f[kC1][j], l1[l]);
      l2[l] = std::fma(cs, f[kC2][j], l2[l]);
    }
  }
  for (int l = 0; l < 8; ++l) {
    acc->w += lw[l];
    acc->c[0] += l0[l];
    acc->c[1] += l1[l];
    acc->c[2] += l2[l];
  }
  if (i < end) AccumulateScalar(f, i, end, t, wn, eps, qk, power, 0.0f, acc);
}

// Largest c over elements [begin, end) (at least `m`).
float MaxC(const float* const f[kNumFeatures], size_t begin, size_t end, const float* t, float wn, float eps, int qk,
           float m) {
  for (size_t i = begin; i < end; ++i) m = std::max(m, Eval(f, i, t, wn, eps, qk));
  return m;
}


// c^s can leave the float range: c <= q / eps = 1e4, so c^s overflows for s > 9.6, and small
// c (grazing q, large D) underflow for large s, making the whole sum 0 (black) or inf / inf
// (NaN). Up to this s the sums are taken directly (1e4^8 = 1e32 < FLT_MAX); above it every
// pixel's weights are normalised by its largest c, (c / c_max)^s in [0, 1], with the best
// candidate contributing exactly 1 (a max pass first; Eq. 1 is invariant to the scale).
constexpr double kDirectMaxS = 8.0;

void Accumulate(const float* const f[kNumFeatures], size_t begin, size_t end, const float* t, float wn, float eps,
                int qk, int power, float sexp, Accum* acc, float scale = 1.0f) {
  if (power > 0 && scale == 1.0f) {
    if (ActiveIsa() != Isa::kScalar)  // AVX-512 CPUs too: one kernel, the same bits everywhere
      AccumulateAvx2(f, begin, end, t, wn, eps, qk, power, acc);
    else
      AccumulateLanes8(f, begin, end, t, wn, eps, qk, power, acc);
  } else
    AccumulateScalar(f, begin, end, t, wn, eps, qk, power, sexp, acc, scale);
}

void Accumulate(const Soa& s, size_t begin, size_t end, const float* t, float wn, float eps, int qk, int power,
                float sexp, Accum* acc, float scale = 1.0f) {
  const float* f[kNumFeatures];
  for (int k = 0; k < kNumFeatures; ++k) f[k] = s.f(k);
  Accumulate(f, begin, end, t, wn, eps, qk, power, sexp, acc, scale);
}

float MaxC(const Soa& s, size_t begin, size_t end, const float* t, float wn, float eps, int qk, float m) {
  const float* f[kNumFeatures];
  for (int k = 0; k < kNumFeatures; ++k) f[k] = s.f(k);
  return MaxC(f, begin, end, t, wn, eps, qk, m);
}

}  // namespace

namespace synth_internal {
static_assert(kNumFeatures == kGuidedFeatures, "internal.h's kGuidedFeatures is guided.cc's kNumFeatures");
std::array<double, 4> GuidedCandidateSums(const std::vector<float>& planes, size_t n, const float* t, float wn,
                                          float eps, int power) {
  VA_CHECK(planes.size() == n * kNumFeatures && power >= 1);
  const float* f[kNumFeatures];
  for (int k = 0; k < kNumFeatures; ++k) f[k] = planes.data() + k * n;
  Accum acc;
  Accumulate(f, 0, n, t, wn, eps, kQ, power, static_cast<float>(power), &acc);
  return {acc.w, acc.c[0], acc.c[1], acc.c[2]};
}
}  // namespace synth_internal

namespace {

// Grid of pixels (stride*i + stride/2, stride*j + stride/2) of a full-resolution Soa.
Soa Subsample(const Soa& full, int stride) {
  const int off = stride / 2;
  Soa g;
  g.cols = std::max(1, (full.cols - off + stride - 1) / stride);
  g.rows = std::max(1, (full.rows - off + stride - 1) / stride);
  g.data.resize(g.n() * kNumFeatures);
  for (int k = 0; k < kNumFeatures; ++k)
    for (int j = 0; j < g.rows; ++j)
      for (int i = 0; i < g.cols; ++i) {
        const int x = std::min(full.cols - 1, i * stride + off), y = std::min(full.rows - 1, j * stride + off);
        g.data[k * g.n() + static_cast<size_t>(j) * g.cols + i] = full.f(k)[static_cast<size_t>(y) * full.cols + x];
      }
  return g;
}

// The pixels of one class (q plane `qk` > 0: object or background sphere) as a 1 x n Soa, on
// the grid (stride*i + stride/2, stride*j + stride/2) with the smallest stride (>= 1) that
// leaves at most `budget` of them. Compacting per class matters: a grid over the whole image
// spends most samples on the other class (q = 0 for it) and leaves a small object only a
// few hundred, too few for its thin parts (tyres, lights, trim).
Soa ClassSamples(const Soa& full, int qk, int64_t budget) {
  const float* q = full.f(qk);
  auto count = [&](int stride) {
    int64_t n = 0;
    for (int y = stride / 2; y < full.rows; y += stride)
      for (int x = stride / 2; x < full.cols; x += stride) n += q[static_cast<size_t>(y) * full.cols + x] > 0;
    return n;
  };
  int stride = 1;
  while (count(stride) > budget) ++stride;
  std::vector<size_t> idx;
  for (int y = stride / 2; y < full.rows; y += stride)
    for (int x = stride / 2; x < full.cols; x += stride) {
      const size_t i = static_cast<size_t>(y) * full.cols + x;
      if (q[i] > 0) idx.push_back(i);
    }
  Soa g;
  g.rows = 1;
  g.cols = static_cast<int>(idx.size());
  g.data.resize(g.n() * kNumFeatures);
  for (int k = 0; k < kNumFeatures; ++k)
    for (size_t j = 0; j < idx.size(); ++j) g.data[k * g.n() + j] = full.f(k)[idx[j]];
  return g;
}

// sRGB-encoded values in [0, 1] -> 8-bit, rounded and clamped; channel order kept.
uint8_t ToByte(double v) { return static_cast<uint8_t>(std::lround(255.0 * std::clamp(v, 0.0, 1.0))); }

}  // namespace

void PerceptualReflectance(const float kd[3], const float ks[3], float ns, float out[5]) {
  float lab[3];
  const float kdc[3] = {std::clamp(kd[0], 0.f, 1.f), std::clamp(kd[1], 0.f, 1.f), std::clamp(kd[2], 0.f, 1.f)};
  LinearRgbToLab(kdc, lab);
  out[0] = lab[0] / 100.0f;
  out[1] = lab[1] / 100.0f;
  out[2] = lab[2] / 100.0f;
  auto lum = [](const float v[3]) {
    return std::clamp(0.2126f * v[0] + 0.7152f * v[1] + 0.0722f * v[2], 0.0f, 1.0f);
  };
  const float rd = lum(kd), rs = lum(ks);
  out[3] = std::cbrt(rs + 0.5f * rd) - std::cbrt(0.5f * rd);
  out[4] = 1.0f - std::sqrt(2.0f / (std::max(0.0f, ns) + 2.0f));
}

namespace {

// What the features of a pixel are measured against (PixelFeatures).
struct FeatureFrame {
  Eigen::Vector3f bmin;  // the scene's world bounds' minimum
  float inv_extent = 1;  // 1 / the bounds' longest side
  float inv_dim = 1;     // 1 / max(W1, H1): pixel positions normalised by the photo's size
  Weights w;
};

// The full-resolution source features: G-buffer features, q split by class, and f1, the photo's
// sRGB-encoded colour. Eq. 1 averages the photo's values f1 themselves (as the paper's GPU
// implementation sums the image): averaging linear radiance instead brightens every mixture
// (black and white average to sRGB 188, not 128), which washes out all pixels reconstructed
// from many candidates, the disoccluded ones and the surroundings.
Soa SourceFeatures(const SynthesisInput& input, const GBuffer& gs, const cv::Mat& q, const FeatureFrame& fr) {
  const int W1 = input.source.width, H1 = input.source.height;
  Soa full;
  full.rows = H1;
  full.cols = W1;
  full.data.assign(full.n() * kNumFeatures, 0.0f);
  ParallelForRange(0, H1, [&](int64_t lo, int64_t hi) {
    float fv[kNumFeatures];
    for (int y = static_cast<int>(lo); y < hi; ++y)
      for (int x = 0; x < W1; ++x) {
        const size_t i = static_cast<size_t>(y) * W1 + x;
        if (!PixelFeatures(gs, x, y, fr.bmin, fr.inv_extent, fr.w, fr.inv_dim, fv)) continue;  // q stays 0
        const bool object = gs.mask.at<uint8_t>(y, x) != 0;
        fv[kQ] = object ? q.at<float>(y, x) : 0.0f;
        fv[kQB] = object ? 0.0f : q.at<float>(y, x);
        const cv::Vec3b b = input.photo.at<cv::Vec3b>(y, x);  // f1 is RGB
        fv[kC0] = b[2] / 255.0f, fv[kC1] = b[1] / 255.0f, fv[kC2] = b[0] / 255.0f;
        for (int k = 0; k < kNumFeatures; ++k) full.data[k * full.n() + i] = fv[k];
      }
  });
  return full;
}

// The candidate sets of Eq. 1's sum (see the header): the full-resolution source (the dense 3x3
// about a correspondence), a strided grid (the local window) and the global samples per class.
struct Candidates {
  Soa full, wgrid, object, background;  // full: the photo's W1 x H1 pixels (cols x rows)
  int half = 0;     // half the window, pixels
  int wstride = 1;  // the window grid's stride
  int woff = 0;     // its offset (wstride / 2)
  const Soa& Global(int qk) const { return qk == kQ ? object : background; }
};

// The kernel c^s of Eq. 1: an integer power (1..8) or the general exponent, directly or
// normalised by each pixel's largest c (kDirectMaxS).
struct Kernel {
  int power = 0;        // 0: the general exponent sexp
  bool normalise = false;
  float sexp = 1;
  float eps = 1e-4f;    // the smallest distance D
  float wn = 1;
};

// A target pixel's local sum domain: ranges of the full source (the 3x3 about its
// correspondence, one per row) and of the window grid (one per row).
struct LocalDomain {
  struct Span {
    size_t begin, end;
  };
  Span dense[3];
  int num_dense = 0;
  std::vector<std::pair<size_t, size_t>> window_rows;
};

// The local domain about the correspondence (sx, sy) in the photo.
void MakeLocalDomain(const Candidates& cs, float sx, float sy, LocalDomain* d) {
  d->num_dense = 0;
  d->window_rows.clear();
  const int W1 = cs.full.cols, H1 = cs.full.rows;
  const int cx = std::clamp(static_cast<int>(sx), 0, W1 - 1);
  const int cy = std::clamp(static_cast<int>(sy), 0, H1 - 1);
  for (int yy = std::max(0, cy - 1); yy <= std::min(H1 - 1, cy + 1); ++yy) {
    const size_t b = static_cast<size_t>(yy) * W1;
    d->dense[d->num_dense++] = {b + std::max(0, cx - 1), b + std::min(W1 - 1, cx + 1) + 1};
  }
  // Strided window: grid indices i with i*wstride + woff in [c - half, c + half).
  auto lo_idx = [&](int p) {
    return std::max(0, static_cast<int>(std::ceil((p - cs.half - cs.woff) / static_cast<double>(cs.wstride))));
  };
  auto hi_idx = [&](int p, int n) {
    return std::min(n - 1, static_cast<int>(std::floor((p + cs.half - 1 - cs.woff) / static_cast<double>(cs.wstride))));
  };
  const int i0 = lo_idx(cx), i1 = hi_idx(cx, cs.wgrid.cols);
  const int j0 = lo_idx(cy), j1 = hi_idx(cy, cs.wgrid.rows);
  if (i0 <= i1)  // rows j0..j1 of the window grid, one range each
    for (int j = j0; j <= j1; ++j) {
      const size_t b = static_cast<size_t>(j) * cs.wgrid.cols;
      d->window_rows.push_back({b + i0, b + i1 + 1});
    }
}

// Eq. 1's sums for target features t over the local domain (local != null) or the global
// samples of class qk. self_r2 >= 0 (SynthesisInput::disocclude_object): the global object
// samples within sqrt(self_r2) of the target's own surface point get q = 0 (self_q: scratch).
void SumCandidates(const Candidates& cs, const LocalDomain* local, int qk, const float* t, const Kernel& k,
                   float self_r2, std::vector<float>* self_q, Accum* acc) {
  const Soa& g = cs.Global(qk);
  const float* gf[kNumFeatures];
  for (int i = 0; i < kNumFeatures; ++i) gf[i] = g.f(i);
  if (self_r2 >= 0) {
    self_q->resize(g.n());
    for (size_t i = 0; i < g.n(); ++i) {
      const float d0 = gf[kU0][i] - t[kU0], d1 = gf[kU1][i] - t[kU1], d2 = gf[kU2][i] - t[kU2];
      (*self_q)[i] = d0 * d0 + d1 * d1 + d2 * d2 > self_r2 ? gf[kQ][i] : 0.0f;
    }
    gf[kQ] = self_q->data();
  }
  float cscale = 1.0f;
  if (k.normalise) {
    float m = 0.0f;
    if (!local) {
      m = MaxC(gf, 0, g.n(), t, k.wn, k.eps, qk, m);
    } else {
      for (int r = 0; r < local->num_dense; ++r)
        m = MaxC(cs.full, local->dense[r].begin, local->dense[r].end, t, k.wn, k.eps, qk, m);
      for (const auto& [b, e] : local->window_rows) m = MaxC(cs.wgrid, b, e, t, k.wn, k.eps, qk, m);
    }
    if (!(m > 0)) return;
    cscale = 1.0f / m;
  }
  if (!local) {
    Accumulate(gf, 0, g.n(), t, k.wn, k.eps, qk, k.power, k.sexp, acc, cscale);
  } else {
    for (int r = 0; r < local->num_dense; ++r)
      Accumulate(cs.full, local->dense[r].begin, local->dense[r].end, t, k.wn, k.eps, qk, k.power, k.sexp, acc,
                 cscale);
    for (const auto& [b, e] : local->window_rows)
      Accumulate(cs.wgrid, b, e, t, k.wn, k.eps, qk, k.power, k.sexp, acc, cscale);
  }
}

}  // namespace

SynthesisResult GuidedReconstruction(const SynthesisInput& input, const GuidedOptions& options,
                                     const GuidedSampling& sampling) {
  synth_internal::RequireValid(input);
  std::string why;
  VA_CHECK(options.Check(&why), why);
  VA_CHECK(sampling.Check(&why), why);

  const GBuffer gs = synth_internal::RenderGuide(input, input.source, true, true, input.render.ao_samples);
  const GBuffer gt = synth_internal::RenderGuide(input, input.target, true, true, input.render.ao_samples);
  FlowOptions fo;
  fo.include_background = true;
  const Flow flow = ComputeFlow(gt, gs, input.source, fo);
  const cv::Mat q = SamplingQuality(gs, input.source);
  const int W1 = input.source.width, H1 = input.source.height;

  const BoundingBox bb = input.scene->WorldBounds();
  FeatureFrame fr;
  fr.bmin = bb.min;
  fr.inv_extent = 1.0f / std::max(1e-6f, bb.Size().maxCoeff());
  fr.w = {static_cast<float>(options.w_p), static_cast<float>(options.w_n), static_cast<float>(options.w_r),
          static_cast<float>(options.w_L), static_cast<float>(options.w_l)};
  fr.inv_dim = 1.0f / std::max(W1, H1);

  Candidates cs;
  cs.full = SourceFeatures(input, gs, q, fr);
  const double scale = std::max(W1, H1) / 512.0;
  const int window = std::max(1, static_cast<int>(std::lround(options.window * scale)));
  cs.half = window / 2;
  cs.wstride = std::max(1, static_cast<int>(std::lround(sampling.window_stride * scale)));
  cs.woff = cs.wstride / 2;
  cs.wgrid = Subsample(cs.full, cs.wstride);
  const int64_t budget = static_cast<int64_t>(sampling.global_samples) * sampling.global_samples;
  cs.object = ClassSamples(cs.full, kQ, budget);
  cs.background = ClassSamples(cs.full, kQB, budget);

  Kernel k;
  const double sd = options.s;
  k.power = (sd == std::floor(sd) && sd >= 1 && sd <= 8) ? static_cast<int>(sd) : 0;
  k.normalise = sd > kDirectMaxS;
  k.sexp = static_cast<float>(sd);
  k.wn = fr.w.wn;
  // SynthesisInput::disocclude_object: object pixels take the disoccluded path, without the
  // candidates within disocclude_object of their own surface point (synth.h).
  const bool self_disocclude = input.disocclude_object >= 0;
  const float self_r2 = static_cast<float>(input.disocclude_object * input.disocclude_object);

  const int W2 = input.target.width, H2 = input.target.height;
  cv::Mat out(H2, W2, CV_8UC3, cv::Scalar(0, 0, 0));
  ParallelForRange(
      0, H2,
      [&](int64_t lo, int64_t hi) {
        float t[kNumFeatures];
        LocalDomain local;
        std::vector<float> self_q;
        for (int y = static_cast<int>(lo); y < hi; ++y)
          for (int x = 0; x < W2; ++x) {
            if (!PixelFeatures(gt, x, y, fr.bmin, fr.inv_extent, fr.w, fr.inv_dim, t)) continue;
            for (int c = kN0; c <= kN2; ++c) t[c] *= k.wn;
            // Locality against the projection of p2 into the photo (see the header).
            const cv::Vec3f p2 = gt.position.at<cv::Vec3f>(y, x);
            const Eigen::Vector3d pc = input.source.ToCamera(Eigen::Vector3d(p2[0], p2[1], p2[2]));
            if (pc.z() > 1e-9) {
              const Eigen::Vector2d uv = input.source.Project(Eigen::Vector3d(p2[0], p2[1], p2[2]));
              t[kX] = fr.w.wl * static_cast<float>(uv.x()) * fr.inv_dim;
              t[kY] = fr.w.wl * static_cast<float>(uv.y()) * fr.inv_dim;
            }
            // Object pixels draw on object pixels, background on background (see the header).
            const int qk = gt.mask.at<uint8_t>(y, x) ? kQ : kQB;
            const bool self = self_disocclude && qk == kQ;
            const float r2 = self ? self_r2 : -1.0f;
            // Visible in the photo: the local domain first; the global samples when it gives nothing.
            Accum acc;
            if (flow.visible.at<uint8_t>(y, x) && !self) {
              const cv::Vec2f sxy = flow.source_xy.at<cv::Vec2f>(y, x);
              MakeLocalDomain(cs, sxy[0], sxy[1], &local);
              SumCandidates(cs, &local, qk, t, k, r2, &self_q, &acc);
            }
            if (!(acc.w > 0)) {
              acc = Accum();
              SumCandidates(cs, nullptr, qk, t, k, r2, &self_q, &acc);
            }
            if (acc.w > 0) {
              // f1 is RGB; the output BGR.
              cv::Vec3b& o = out.at<cv::Vec3b>(y, x);
              for (int c = 0; c < 3; ++c) o[2 - c] = ToByte(acc.c[c] / acc.w);
            }
          }
      },
      2);

  SynthesisResult r;
  r.image = out;
  r.mask = synth_internal::To255(gt.mask);
  r.visible = self_disocclude ? cv::Mat::zeros(gt.height(), gt.width(), CV_8U)
                              : synth_internal::VisibleObject(gt, flow);
  return r;
}

}  // namespace viewaug
