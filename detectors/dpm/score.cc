#include "detectors/dpm/score.h"

#include <algorithm>
#include <cstdint>
#include <cmath>
#include <limits>
#include <numeric>

#include "core/error.h"
#include "core/isa.h"
#include "core/parallel.h"

#if defined(__x86_64__)
#include <immintrin.h>
#endif

namespace viewaug {

namespace {

constexpr float kNegInf = -std::numeric_limits<float>::infinity();

// The arithmetic of a filter response, the same on every instruction set (core/isa.h), so
// that scores, detections and trained models are the same bits on every CPU. With
// n = filter.cols * channels floats per filter row and W = 16 lanes when n % 16 == 0, else 8:
//  - tiled (CorrelateBatch, ScoreFilterAt; n % 8 == 0): lane l (< W) accumulates
//    acc_l = fma(map_i, filter_i, acc_l) over i = l, l + W, l + 2W, ... < n of every filter
//    row in turn (one accumulator over the whole filter, from +0), then ReduceLanes<W>;
//  - by rows (Correlate; CorrelateBatch and ScoreFilterAt when n % 8 != 0): per filter row,
//    the same lanes over the nW = n - n % W first floats, t = ReduceLanes<W>, then
//    t = fma(map_i, filter_i, t) for i = nW .. n - 1, and out += t, rows in order.
// ReduceLanes<16>(v) = ReduceLanes<8>(v_l + v_{l+8}); ReduceLanes<8>(v) with u_l = v_l + v_{l+4}
// is (u_0 + u_1) + (u_2 + u_3). AVX-512 computes W = 16 in one register, AVX2 in two (lanes
// 0-7, 8-15), the scalar path lane by lane with std::fma: fma and + are exactly rounded, so
// every path gives the same bits. Only explicit fma and + appear (no a * b + c that the
// compiler might contract on one path and not another).
template <int W>
inline float ReduceLanes(const float* v) {
  if constexpr (W == 16) {
    float s[8];
    for (int l = 0; l < 8; ++l) s[l] = v[l] + v[l + 8];
    return ReduceLanes<8>(s);
  } else {
    static_assert(W == 8);
    float u[4];
    for (int l = 0; l < 4; ++l) u[l] = v[l] + v[l + 4];
    return (u[0] + u[1]) + (u[2] + u[3]);
  }
}

// Scalar path, one output: the tiled arithmetic over `rows` filter rows (map rows `stride`
// floats apart, filter rows n floats apart).
template <int W>
float TileDotScalar(const float* m, size_t stride, const float* f, int rows, int n) {
  float acc[W] = {};
  for (int fy = 0; fy < rows; ++fy) {
    const float* a = m + static_cast<size_t>(fy) * stride;
    const float* w = f + static_cast<size_t>(fy) * n;
    for (int i = 0; i < n; i += W)
      for (int l = 0; l < W; ++l) acc[l] = std::fma(a[i + l], w[i + l], acc[l]);
  }
  return ReduceLanes<W>(acc);
}

// Scalar path of one filter row (the "by rows" arithmetic): the value added to out.
template <int W>
float RowDotScalar(const float* a, const float* f, int n) {
  const int nw = n - n % W;
  float acc[W] = {};
  for (int i = 0; i < nw; i += W)
    for (int l = 0; l < W; ++l) acc[l] = std::fma(a[i + l], f[i + l], acc[l]);
  float t = ReduceLanes<W>(acc);
  for (int i = nw; i < n; ++i) t = std::fma(a[i], f[i], t);
  return t;
}

#if defined(__x86_64__)
// Horizontal sum of 8 floats in ReduceLanes<8>'s order: lo 4 + hi 4, then two hadds.
__attribute__((target("avx2,fma"))) inline float hsum(__m256 v) {
  __m128 lo = _mm256_castps256_ps128(v), hi = _mm256_extractf128_ps(v, 1);
  lo = _mm_add_ps(lo, hi);
  lo = _mm_hadd_ps(lo, lo);
  lo = _mm_hadd_ps(lo, lo);
  return _mm_cvtss_f32(lo);
}
// ReduceLanes<16> of lanes 0-7 in lo and 8-15 in hi.
__attribute__((target("avx2,fma"))) inline float hsum16(__m256 lo, __m256 hi) {
  return hsum(_mm256_add_ps(lo, hi));
}
// One filter row against `count` output columns: out[x] += the by-rows value of column x.
// Four columns at a time share the filter loads. W = 8.
__attribute__((target("avx2,fma"))) void RowDotsAvx2W8(const float* row, int ch, const float* f,
                                                       int n, int count, float* out) {
  int x = 0;
  const int n8 = n & ~7;
  for (; x + 4 <= count; x += 4) {
    const float* a0 = row + static_cast<size_t>(x) * ch;
    const float* a1 = a0 + ch;
    const float* a2 = a1 + ch;
    const float* a3 = a2 + ch;
    __m256 s0 = _mm256_setzero_ps(), s1 = _mm256_setzero_ps(), s2 = _mm256_setzero_ps(),
           s3 = _mm256_setzero_ps();
    for (int i = 0; i < n8; i += 8) {
      const __m256 w = _mm256_loadu_ps(f + i);
      s0 = _mm256_fmadd_ps(_mm256_loadu_ps(a0 + i), w, s0);
      s1 = _mm256_fmadd_ps(_mm256_loadu_ps(a1 + i), w, s1);
      s2 = _mm256_fmadd_ps(_mm256_loadu_ps(a2 + i), w, s2);
      s3 = _mm256_fmadd_ps(_mm256_loadu_ps(a3 + i), w, s3);
    }
    float t0 = hsum(s0), t1 = hsum(s1), t2 = hsum(s2), t3 = hsum(s3);
    for (int i = n8; i < n; ++i) {
      t0 = std::fma(a0[i], f[i], t0);
      t1 = std::fma(a1[i], f[i], t1);
      t2 = std::fma(a2[i], f[i], t2);
      t3 = std::fma(a3[i], f[i], t3);
    }
    out[x] += t0;
    out[x + 1] += t1;
    out[x + 2] += t2;
    out[x + 3] += t3;
  }
  for (; x < count; ++x) {
    const float* a = row + static_cast<size_t>(x) * ch;
    __m256 s = _mm256_setzero_ps();
    for (int i = 0; i < n8; i += 8) s = _mm256_fmadd_ps(_mm256_loadu_ps(a + i), _mm256_loadu_ps(f + i), s);
    float t = hsum(s);
    for (int i = n8; i < n; ++i) t = std::fma(a[i], f[i], t);
    out[x] += t;
  }
}
// W = 16 (n % 16 == 0) on AVX2: lanes 0-7 and 8-15 in two registers.
__attribute__((target("avx2,fma"))) void RowDotsAvx2W16(const float* row, int ch, const float* f,
                                                        int n, int count, float* out) {
  int x = 0;
  for (; x + 2 <= count; x += 2) {
    const float* a0 = row + static_cast<size_t>(x) * ch;
    const float* a1 = a0 + ch;
    __m256 l0 = _mm256_setzero_ps(), h0 = _mm256_setzero_ps(), l1 = _mm256_setzero_ps(),
           h1 = _mm256_setzero_ps();
    for (int i = 0; i < n; i += 16) {
      const __m256 wl = _mm256_loadu_ps(f + i), wh = _mm256_loadu_ps(f + i + 8);
      l0 = _mm256_fmadd_ps(_mm256_loadu_ps(a0 + i), wl, l0);
      h0 = _mm256_fmadd_ps(_mm256_loadu_ps(a0 + i + 8), wh, h0);
      l1 = _mm256_fmadd_ps(_mm256_loadu_ps(a1 + i), wl, l1);
      h1 = _mm256_fmadd_ps(_mm256_loadu_ps(a1 + i + 8), wh, h1);
    }
    out[x] += hsum16(l0, h0);
    out[x + 1] += hsum16(l1, h1);
  }
  for (; x < count; ++x) {
    const float* a = row + static_cast<size_t>(x) * ch;
    __m256 l = _mm256_setzero_ps(), h = _mm256_setzero_ps();
    for (int i = 0; i < n; i += 16) {
      l = _mm256_fmadd_ps(_mm256_loadu_ps(a + i), _mm256_loadu_ps(f + i), l);
      h = _mm256_fmadd_ps(_mm256_loadu_ps(a + i + 8), _mm256_loadu_ps(f + i + 8), h);
    }
    out[x] += hsum16(l, h);
  }
}
// Horizontal sum of 16 floats in ReduceLanes<16>'s order: (lo 8 + hi 8), then hsum (GCC 12's
// _mm512_reduce_add_ps trips -Wuninitialized, and its order is the header's, not ours).
__attribute__((target("avx512f"))) inline float Reduce512(__m512 v) {
  const __m256 lo = _mm512_castps512_ps256(v);
  const __m256 hi = _mm256_castpd_ps(_mm512_extractf64x4_pd(_mm512_castps_pd(v), 1));
  return hsum(_mm256_add_ps(lo, hi));
}
// W = 16 with AVX-512 (16 floats a step).
__attribute__((target("avx512f"))) void RowDotsAvx512W16(const float* row, int ch, const float* f,
                                                         int n, int count, float* out) {
  int x = 0;
  for (; x + 4 <= count; x += 4) {
    const float* a0 = row + static_cast<size_t>(x) * ch;
    const float* a1 = a0 + ch;
    const float* a2 = a1 + ch;
    const float* a3 = a2 + ch;
    __m512 s0 = _mm512_setzero_ps(), s1 = _mm512_setzero_ps(), s2 = _mm512_setzero_ps(),
           s3 = _mm512_setzero_ps();
    for (int i = 0; i < n; i += 16) {
      const __m512 w = _mm512_loadu_ps(f + i);
      s0 = _mm512_fmadd_ps(_mm512_loadu_ps(a0 + i), w, s0);
      s1 = _mm512_fmadd_ps(_mm512_loadu_ps(a1 + i), w, s1);
      s2 = _mm512_fmadd_ps(_mm512_loadu_ps(a2 + i), w, s2);
      s3 = _mm512_fmadd_ps(_mm512_loadu_ps(a3 + i), w, s3);
    }
    out[x] += Reduce512(s0);
    out[x + 1] += Reduce512(s1);
    out[x + 2] += Reduce512(s2);
    out[x + 3] += Reduce512(s3);
  }
  for (; x < count; ++x) {
    const float* a = row + static_cast<size_t>(x) * ch;
    __m512 s = _mm512_setzero_ps();
    for (int i = 0; i < n; i += 16) s = _mm512_fmadd_ps(_mm512_loadu_ps(a + i), _mm512_loadu_ps(f + i), s);
    out[x] += Reduce512(s);
  }
}
#endif

// Batched correlation micro-kernels: F filters of one shape against P adjacent output
// columns of one output row, in the tiled arithmetic above. Each (column, filter) pair keeps
// its lane accumulators over the whole filter (all rows), reduced once at the end; the P map
// loads of a step are shared by the F filters and the F filter loads by the P columns
// (register tiling as in a GEMM kernel). Requires n % W == 0.
#if defined(__x86_64__)
template <int P, int F>
__attribute__((target("avx512f"))) void TileAvx512(const float* map, size_t stride, int ch,
                                                   const float* const* f, int rows, int n,
                                                   float* const* out, int x) {
  __m512 acc[P][F];
  for (int p = 0; p < P; ++p)
    for (int k = 0; k < F; ++k) acc[p][k] = _mm512_setzero_ps();
  for (int fy = 0; fy < rows; ++fy) {
    const float* m = map + fy * stride + static_cast<size_t>(x) * ch;
    const size_t fo = static_cast<size_t>(fy) * n;
    for (int i = 0; i < n; i += 16) {
      __m512 w[F];
      for (int k = 0; k < F; ++k) w[k] = _mm512_loadu_ps(f[k] + fo + i);
      for (int p = 0; p < P; ++p) {
        const __m512 a = _mm512_loadu_ps(m + p * ch + i);
        for (int k = 0; k < F; ++k) acc[p][k] = _mm512_fmadd_ps(a, w[k], acc[p][k]);
      }
    }
  }
  for (int p = 0; p < P; ++p)
    for (int k = 0; k < F; ++k) out[k][x + p] = Reduce512(acc[p][k]);
}
// W = 8 with AVX2 (also AVX-512's kernel for n % 16 == 8).
template <int P, int F>
__attribute__((target("avx2,fma"))) void TileAvx2(const float* map, size_t stride, int ch,
                                                  const float* const* f, int rows, int n,
                                                  float* const* out, int x) {
  __m256 acc[P][F];
  for (int p = 0; p < P; ++p)
    for (int k = 0; k < F; ++k) acc[p][k] = _mm256_setzero_ps();
  for (int fy = 0; fy < rows; ++fy) {
    const float* m = map + fy * stride + static_cast<size_t>(x) * ch;
    const size_t fo = static_cast<size_t>(fy) * n;
    for (int i = 0; i < n; i += 8) {
      __m256 w[F];
      for (int k = 0; k < F; ++k) w[k] = _mm256_loadu_ps(f[k] + fo + i);
      for (int p = 0; p < P; ++p) {
        const __m256 a = _mm256_loadu_ps(m + p * ch + i);
        for (int k = 0; k < F; ++k) acc[p][k] = _mm256_fmadd_ps(a, w[k], acc[p][k]);
      }
    }
  }
  for (int p = 0; p < P; ++p)
    for (int k = 0; k < F; ++k) out[k][x + p] = hsum(acc[p][k]);
}
// W = 16 with AVX2: each (column, filter) pair keeps lanes 0-7 and 8-15 in two registers, so
// one column at a time (2 F accumulators; the filter vectors come from memory operands).
template <int F>
__attribute__((target("avx2,fma"))) void TileAvx2W16(const float* map, size_t stride, int ch,
                                                     const float* const* f, int rows, int n,
                                                     float* const* out, int x) {
  __m256 lo[F], hi[F];
  for (int k = 0; k < F; ++k) lo[k] = hi[k] = _mm256_setzero_ps();
  for (int fy = 0; fy < rows; ++fy) {
    const float* m = map + fy * stride + static_cast<size_t>(x) * ch;
    const size_t fo = static_cast<size_t>(fy) * n;
    for (int i = 0; i < n; i += 16) {
      const __m256 al = _mm256_loadu_ps(m + i), ah = _mm256_loadu_ps(m + i + 8);
      for (int k = 0; k < F; ++k) {
        lo[k] = _mm256_fmadd_ps(al, _mm256_loadu_ps(f[k] + fo + i), lo[k]);
        hi[k] = _mm256_fmadd_ps(ah, _mm256_loadu_ps(f[k] + fo + i + 8), hi[k]);
      }
    }
  }
  for (int k = 0; k < F; ++k) out[k][x] = hsum16(lo[k], hi[k]);
}
#endif

// One output row for F filters in the tiled arithmetic, on instruction set `isa`.
// Requires n % 8 == 0.
template <int F>
void BatchRow(Isa isa, const float* map, size_t stride, int ch, const float* const* f, int rows, int n,
              float* const* out, int count) {
  int x = 0;
#if defined(__x86_64__)
  if (n % 16 == 0 && isa == Isa::kAvx512) {
    for (; x + 4 <= count; x += 4) TileAvx512<4, F>(map, stride, ch, f, rows, n, out, x);
    for (; x < count; ++x) TileAvx512<1, F>(map, stride, ch, f, rows, n, out, x);
    return;
  }
  if (n % 16 == 0 && isa == Isa::kAvx2) {
    for (; x < count; ++x) TileAvx2W16<F>(map, stride, ch, f, rows, n, out, x);
    return;
  }
  if (n % 16 != 0 && isa != Isa::kScalar) {  // 16 ymm registers: 2 x F accumulators + F filter vectors
    for (; x + 2 <= count; x += 2) TileAvx2<2, F>(map, stride, ch, f, rows, n, out, x);
    for (; x < count; ++x) TileAvx2<1, F>(map, stride, ch, f, rows, n, out, x);
    return;
  }
#endif
  for (; x < count; ++x) {
    const float* m = map + static_cast<size_t>(x) * ch;
    for (int k = 0; k < F; ++k)
      out[k][x] = n % 16 == 0 ? TileDotScalar<16>(m, stride, f[k], rows, n) : TileDotScalar<8>(m, stride, f[k], rows, n);
  }
}

// out[x] += the by-rows value of one filter row at column x, for x < count.
void RowDots(Isa isa, const float* row, int ch, const float* f, int n, int count, float* out) {
#if defined(__x86_64__)
  if (n % 16 == 0 && isa == Isa::kAvx512) return RowDotsAvx512W16(row, ch, f, n, count, out);
  if (n % 16 == 0 && isa == Isa::kAvx2) return RowDotsAvx2W16(row, ch, f, n, count, out);
  if (n % 16 != 0 && isa != Isa::kScalar) return RowDotsAvx2W8(row, ch, f, n, count, out);
#endif
  for (int x = 0; x < count; ++x) {
    const float* a = row + static_cast<size_t>(x) * ch;
    out[x] += n % 16 == 0 ? RowDotScalar<16>(a, f, n) : RowDotScalar<8>(a, f, n);
  }
}

// 1-D generalised distance transform, max form: d[p] = max_q f[q] - (a (q - p) + b (q - p)^2),
// b > 0, via the lower envelope of the parabolas of -d (Felzenszwalb & Huttenlocher, Alg. 1).
void Dt1d(const float* f, int n, int stride, double a, double b, float* d, int dstride, int* arg,
          std::vector<int>& v, std::vector<double>& z, std::vector<double>& g) {
  // -d(p) = min_q -f(q) + a (q - p) + b (q - p)^2; the terms in q are
  // G(q) = -f(q) + a q + b q^2 and -2 b p q. Parabolas q < r cross at
  // p = (G(r) - G(q)) / (2 b (r - q)).
  v.resize(n);
  z.resize(n + 1);
  g.resize(n);
  for (int q = 0; q < n; ++q) g[q] = -static_cast<double>(f[q * stride]) + b * q * q + a * q;
  int k = 0;
  v[0] = 0;
  z[0] = -std::numeric_limits<double>::infinity();
  z[1] = std::numeric_limits<double>::infinity();
  for (int q = 1; q < n; ++q) {
    double s = (g[q] - g[v[k]]) / (2.0 * b * (q - v[k]));
    while (s <= z[k]) {
      --k;
      s = (g[q] - g[v[k]]) / (2.0 * b * (q - v[k]));
    }
    ++k;
    v[k] = q;
    z[k] = s;
    z[k + 1] = std::numeric_limits<double>::infinity();
  }
  k = 0;
  for (int p = 0; p < n; ++p) {
    while (z[k + 1] < p) ++k;
    const int q = v[k];
    const double dq = q - p;
    d[p * dstride] = static_cast<float>(f[q * stride] - (a * dq + b * dq * dq));
    if (arg) arg[p] = q;
  }
}

// Dt1d evaluated only at the `count` increasing output positions p0, p0 + step, ...
// (all inside [0, n)): the same envelope and the same arithmetic, so every value and argmax
// equals Dt1d's at that position bit for bit.
void Dt1dAt(const float* f, int n, int stride, double a, double b, int p0, int step, int count,
            float* d, int dstride, int* arg, std::vector<int>& v, std::vector<double>& z,
            std::vector<double>& g) {
  v.resize(n);
  z.resize(n + 1);
  g.resize(n);
  for (int q = 0; q < n; ++q) g[q] = -static_cast<double>(f[q * stride]) + b * q * q + a * q;
  int k = 0;
  v[0] = 0;
  z[0] = -std::numeric_limits<double>::infinity();
  z[1] = std::numeric_limits<double>::infinity();
  for (int q = 1; q < n; ++q) {
    double s = (g[q] - g[v[k]]) / (2.0 * b * (q - v[k]));
    while (s <= z[k]) {
      --k;
      s = (g[q] - g[v[k]]) / (2.0 * b * (q - v[k]));
    }
    ++k;
    v[k] = q;
    z[k] = s;
    z[k + 1] = std::numeric_limits<double>::infinity();
  }
  k = 0;
  for (int i = 0; i < count; ++i) {
    const int p = p0 + i * step;
    while (z[k + 1] < p) ++k;
    const int q = v[k];
    const double dq = q - p;
    d[static_cast<size_t>(i) * dstride] = static_cast<float>(f[q * stride] - (a * dq + b * dq * dq));
    arg[i] = q;
  }
}

// Valid root positions [lo, hi) along one axis: those whose part anchor 2 r + off lies in
// [0, n) of the part response, clipped to [0, count).
void AnchorRange(int off, int n, int count, int* lo, int* hi) {
  // 2 r + off >= 0  <=>  r >= ceil(-off / 2);  2 r + off <= n - 1  <=>  r <= floor((n - 1 - off) / 2).
  auto floor_div2 = [](int v) { return v >= 0 ? v / 2 : -((-v + 1) / 2); };
  *lo = std::max(0, -floor_div2(off));
  *hi = std::min(count, floor_div2(n - 1 - off) + 1);
  if (*hi < *lo) *hi = *lo;
}

// max - min of n floats (none NaN); the window bound of AddPartAtAnchors. std::minmax_element
// is a scalar loop with two dependent branches per value, which cost more than the windowed
// transform itself.
#if defined(__x86_64__)
__attribute__((target("avx2"))) double RangeAvx2(const float* v, size_t n) {
  __m256 lo = _mm256_set1_ps(v[0]), hi = lo;
  size_t i = 0;
  for (; i + 8 <= n; i += 8) {
    const __m256 x = _mm256_loadu_ps(v + i);
    lo = _mm256_min_ps(lo, x);
    hi = _mm256_max_ps(hi, x);
  }
  alignas(32) float l[8], h[8];
  _mm256_store_ps(l, lo);
  _mm256_store_ps(h, hi);
  float mn = l[0], mx = h[0];
  for (int k = 1; k < 8; ++k) {
    mn = std::min(mn, l[k]);
    mx = std::max(mx, h[k]);
  }
  for (; i < n; ++i) {
    mn = std::min(mn, v[i]);
    mx = std::max(mx, v[i]);
  }
  return static_cast<double>(mx) - mn;
}
#endif
double Range(const float* v, size_t n) {
#if defined(__x86_64__)
  if (ActiveIsa() != Isa::kScalar) return RangeAvx2(v, n);  // min and max are exact: same value
#endif
  const auto [lo, hi] = std::minmax_element(v, v + n);
  return static_cast<double>(*hi) - *lo;
}

// Radius R such that a t + b t^2 > delta for every integer |t| > R (b > 0). When delta bounds
// max(in) - in(p) for every output p, no input farther than R from p can beat p's own cell
// (its value minus a zero cost), so the maximum over the window |q - p| <= R is the maximum
// over the whole line (ties aside). Returns INT_MAX when R would not fit an int.
int WindowRadius(double a, double b, double delta) {
  const double r = (std::fabs(a) + std::sqrt(a * a + 4.0 * b * std::max(0.0, delta))) / (2.0 * b);
  if (!(r < 1e6)) return std::numeric_limits<int>::max();
  return static_cast<int>(std::ceil(r)) + 1;  // + 1: margin for the rounding of r
}

// Above this window (2 R + 1 cells) the lower envelope is cheaper than the window's brute
// force (about 1 cycle per 4-lane cell against ~25 cycles per envelope output).
constexpr int kMaxDtWindow = 49;

// One windowed 1-D pass over `lanes` independent lines at once: for every output position
// p_j (j < count), best[j * lanes + l] = max over t in [-r, r] with 0 <= p_j + t < n of
// src[(p_j + t) * lanes + l] - (a t + b t^2), in double as Dt1dAt, and arg the maximising
// p_j + t (the smallest on ties). The lanes are contiguous, so the inner loop vectorises.
template <bool kArg>
__attribute__((always_inline)) inline void WindowPassBody(const double* src, int n, int lanes, double a,
                                                          double b, int r, int p0, int step, int count,
                                                          double* best, int* arg) {
  for (int j = 0; j < count; ++j) {
    const int p = p0 + j * step;
    double* bj = best + static_cast<size_t>(j) * lanes;
    std::fill(bj, bj + lanes, -std::numeric_limits<double>::infinity());
    int* aj = kArg ? arg + static_cast<size_t>(j) * lanes : nullptr;
    if constexpr (kArg) std::fill(aj, aj + lanes, p);
    const int t0 = std::max(-r, -p), t1 = std::min(r, n - 1 - p);
    for (int t = t0; t <= t1; ++t) {
      const double dq = t;
      const double c = a * dq + b * dq * dq;
      const double* s = src + static_cast<size_t>(p + t) * lanes;
      const int q = p + t;
      for (int l = 0; l < lanes; ++l) {
        const double v = s[l] - c;
        if constexpr (kArg) {
          const bool gt = v > bj[l];
          bj[l] = gt ? v : bj[l];
          aj[l] = gt ? q : aj[l];
        } else {
          bj[l] = v > bj[l] ? v : bj[l];
        }
      }
    }
  }
}
// The same loop compiled for AVX-512 (8 double lanes instead of AVX2's 4) where available.
// arg may be null (values only).
#if defined(__x86_64__)
__attribute__((target("avx512f"))) void WindowPassAvx512(const double* src, int n, int lanes, double a,
                                                         double b, int r, int p0, int step, int count,
                                                         double* best, int* arg) {
  if (arg)
    WindowPassBody<true>(src, n, lanes, a, b, r, p0, step, count, best, arg);
  else
    WindowPassBody<false>(src, n, lanes, a, b, r, p0, step, count, best, arg);
}
#endif
void WindowPass(const double* src, int n, int lanes, double a, double b, int r, int p0, int step,
                int count, double* best, int* arg) {
#if defined(__x86_64__)
  // The same scalar operations in every lane (subtract, compare): the same bits either way.
  if (ActiveIsa() == Isa::kAvx512) return WindowPassAvx512(src, n, lanes, a, b, r, p0, step, count, best, arg);
#endif
  if (arg)
    WindowPassBody<true>(src, n, lanes, a, b, r, p0, step, count, best, arg);
  else
    WindowPassBody<false>(src, n, lanes, a, b, r, p0, step, count, best, arg);
}

// Buffers of AddPartAtAnchors, kept per thread: they only grow, so that the many calls per
// image neither allocate nor clear memory (every element read was written in the same call).
struct DtScratch {
  std::vector<float> tmp, dt;
  std::vector<int> tx, ty, arg, col;
  std::vector<double> col_major, best, src, z, g;
  std::vector<int> v;
};
template <typename T>
T* Grow(std::vector<T>& v, size_t n) {
  if (v.size() < n) v.resize(n);
  return v.data();
}

}  // namespace

// Adds part `part`'s distance-transformed response at every root position's anchor to
// `score` (-infinity where the anchor falls outside `resp`) and records the argmax, as
// ScoreComponentLevelReference does with the full DistanceTransform (the same maxima; the
// placement may differ at ties), but evaluating the transform only at the anchors (every
// other cell of every other row), each pass by the windowed maximum (WindowRadius) where the
// window is short and by the lower envelope (Dt1dAt) otherwise.
void AddPartAtAnchors(const ScoreMap& resp, const DpmPart& part, int off_x, int off_y,
                      ScoreMap* score, std::vector<int>* part_x, std::vector<int>* part_y) {
  const size_t npos = score->v.size();
  VA_CHECK((part_x == nullptr) == (part_y == nullptr), "part_x and part_y: both or neither");
  const bool want_arg = part_x != nullptr;
  if (want_arg) {
    part_x->assign(npos, -1);
    part_y->assign(npos, -1);
  }
  if (resp.v.empty()) {
    std::fill(score->v.begin(), score->v.end(), kNegInf);
    return;
  }
  VA_CHECK(part.def[1] > 0 && part.def[3] > 0, "quadratic deformation weights must be positive");
  const int ox = off_x + part.anchor_x, oy = off_y + part.anchor_y;
  int x_lo, x_hi, y_lo, y_hi;
  AnchorRange(ox, resp.cols, score->cols, &x_lo, &x_hi);
  AnchorRange(oy, resp.rows, score->rows, &y_lo, &y_hi);
  const int nx = x_hi - x_lo, ny = y_hi - y_lo;
  for (int ry = 0; ry < score->rows; ++ry)
    for (int rx = 0; rx < score->cols; ++rx)
      if (ry < y_lo || ry >= y_hi || rx < x_lo || rx >= x_hi)
        score->v[static_cast<size_t>(ry) * score->cols + rx] = kNegInf;
  if (nx <= 0 || ny <= 0) return;
  thread_local DtScratch sc;
  const int rows = resp.rows, cols = resp.cols;
  const size_t nt = static_cast<size_t>(rows) * nx, nd = static_cast<size_t>(ny) * nx;
  // x pass: tmp (rows x nx) = the transform along x at the anchor columns, tx its argmax.
  float* tmp = Grow(sc.tmp, nt);
  int* tx = want_arg ? Grow(sc.tx, nt) : nullptr;
  const int rx_win = WindowRadius(part.def[0], part.def[1], Range(resp.v.data(), resp.v.size()));
  if (rx_win <= kMaxDtWindow / 2) {
    // Lanes = rows: a transposed copy makes each column contiguous.
    double* col_major = Grow(sc.col_major, static_cast<size_t>(cols) * rows);
    double* best = Grow(sc.best, nt);
    int* arg = want_arg ? Grow(sc.arg, nt) : nullptr;
    for (int y = 0; y < rows; ++y)
      for (int x = 0; x < cols; ++x)
        col_major[static_cast<size_t>(x) * rows + y] = resp.v[static_cast<size_t>(y) * cols + x];
    WindowPass(col_major, cols, rows, part.def[0], part.def[1], rx_win, 2 * x_lo + ox, 2, nx, best, arg);
    for (int i = 0; i < nx; ++i)
      for (int y = 0; y < rows; ++y) {
        tmp[static_cast<size_t>(y) * nx + i] = static_cast<float>(best[static_cast<size_t>(i) * rows + y]);
        if (want_arg) tx[static_cast<size_t>(y) * nx + i] = arg[static_cast<size_t>(i) * rows + y];
      }
  } else {
    int* targ = Grow(sc.arg, static_cast<size_t>(nx));
    for (int y = 0; y < rows; ++y) {
      Dt1dAt(&resp.v[static_cast<size_t>(y) * cols], cols, 1, part.def[0], part.def[1], 2 * x_lo + ox, 2,
             nx, &tmp[static_cast<size_t>(y) * nx], 1, targ, sc.v, sc.z, sc.g);
      if (want_arg) std::copy(targ, targ + nx, tx + static_cast<size_t>(y) * nx);
    }
  }
  // y pass at the anchor rows; lanes = the nx anchor columns (tmp's rows are contiguous).
  const int ry_win = WindowRadius(part.def[2], part.def[3], Range(tmp, nt));
  float* dt = Grow(sc.dt, nd);
  int* ty = want_arg ? Grow(sc.ty, nd) : nullptr;
  if (ry_win <= kMaxDtWindow / 2) {
    double* src = Grow(sc.src, nt);
    double* best = Grow(sc.best, nd);
    for (size_t k = 0; k < nt; ++k) src[k] = tmp[k];
    WindowPass(src, rows, nx, part.def[2], part.def[3], ry_win, 2 * y_lo + oy, 2, ny, best, ty);
    for (size_t k = 0; k < nd; ++k) dt[k] = static_cast<float>(best[k]);
  } else {
    int* col = Grow(sc.col, static_cast<size_t>(ny));
    for (int i = 0; i < nx; ++i) {
      Dt1dAt(&tmp[i], rows, nx, part.def[2], part.def[3], 2 * y_lo + oy, 2, ny, &dt[i], nx, col, sc.v,
             sc.z, sc.g);
      if (want_arg)
        for (int j = 0; j < ny; ++j) ty[static_cast<size_t>(j) * nx + i] = col[j];
    }
  }
  for (int j = 0; j < ny; ++j) {
    float* out = &score->v[static_cast<size_t>(y_lo + j) * score->cols + x_lo];
    const float* d = dt + static_cast<size_t>(j) * nx;
    for (int i = 0; i < nx; ++i) out[i] += d[i];
    if (!want_arg) continue;
    const size_t pos = static_cast<size_t>(y_lo + j) * score->cols + x_lo;
    for (int i = 0; i < nx; ++i) {
      const int q = ty[static_cast<size_t>(j) * nx + i];
      (*part_y)[pos + i] = q;
      (*part_x)[pos + i] = tx[static_cast<size_t>(q) * nx + i];
    }
  }
}

ScoreMap Correlate(const FhogMap& map, const FhogMap& filter) {
  VA_CHECK(map.channels == filter.channels, "map has ", map.channels, " channels, filter ",
           filter.channels);
  ScoreMap out;
  if (map.rows < filter.rows || map.cols < filter.cols || filter.empty()) return out;
  out.rows = map.rows - filter.rows + 1;
  out.cols = map.cols - filter.cols + 1;
  out.v.assign(static_cast<size_t>(out.rows) * out.cols, 0.f);
  const int ch = map.channels;
  const int n = filter.cols * ch;
  const Isa isa = ActiveIsa();
  for (int y = 0; y < out.rows; ++y)
    for (int fy = 0; fy < filter.rows; ++fy)
      RowDots(isa, map.cell(y + fy, 0), ch, filter.cell(fy, 0), n, out.cols, &out.v[static_cast<size_t>(y) * out.cols]);
  return out;
}

void CorrelateBatch(const FhogMap& map, const std::vector<const FhogMap*>& filters,
                    std::vector<ScoreMap>* out) {
  out->assign(filters.size(), ScoreMap());
  if (filters.empty()) return;
  const FhogMap& f0 = *filters[0];
  for (const FhogMap* f : filters)
    VA_CHECK(f->rows == f0.rows && f->cols == f0.cols && f->channels == f0.channels &&
                 f->channels == map.channels,
             "CorrelateBatch: filters of one shape with the map's channels required");
  if (map.rows < f0.rows || map.cols < f0.cols || f0.empty()) return;
  const int rows = map.rows - f0.rows + 1, cols = map.cols - f0.cols + 1;
  for (ScoreMap& o : *out) {
    o.rows = rows;
    o.cols = cols;
    o.v.assign(static_cast<size_t>(rows) * cols, 0.f);
  }
  const int ch = map.channels, n = f0.cols * ch;
  if (n % 8 == 0) {
    const Isa isa = ActiveIsa();
    const size_t stride = map.row_stride();
    const int nf = static_cast<int>(filters.size());
    for (int k0 = 0; k0 < nf; k0 += 4) {
      const int m = std::min(4, nf - k0);
      const float* f[4];
      float* o[4];
      for (int k = 0; k < m; ++k) f[k] = filters[k0 + k]->data.data();
      for (int y = 0; y < rows; ++y) {
        for (int k = 0; k < m; ++k) o[k] = &(*out)[k0 + k].v[static_cast<size_t>(y) * cols];
        const float* row = map.cell(y, 0);
        switch (m) {
          case 4: BatchRow<4>(isa, row, stride, ch, f, f0.rows, n, o, cols); break;
          case 3: BatchRow<3>(isa, row, stride, ch, f, f0.rows, n, o, cols); break;
          case 2: BatchRow<2>(isa, row, stride, ch, f, f0.rows, n, o, cols); break;
          default: BatchRow<1>(isa, row, stride, ch, f, f0.rows, n, o, cols); break;
        }
      }
    }
    return;
  }
  for (size_t k = 0; k < filters.size(); ++k) (*out)[k] = Correlate(map, *filters[k]);
}

float ScoreFilterAt(const FhogMap& map, const FhogMap& filter, int r, int c) {
  VA_CHECK(map.channels == filter.channels && r >= 0 && c >= 0 && r + filter.rows <= map.rows &&
           c + filter.cols <= map.cols && !filter.empty());
  const int ch = map.channels, n = filter.cols * ch;
  const Isa isa = ActiveIsa();
  float v = 0.f;
  if (n % 8 == 0) {
    // CorrelateBatch's kernels with one column and one filter (the per-column arithmetic of its
    // wider tiles is the same: the tiled arithmetic).
    const float* f[1] = {filter.data.data()};
    float* o[1] = {&v};
    BatchRow<1>(isa, map.cell(r, c), map.row_stride(), ch, f, filter.rows, n, o, 1);
    return v;
  }
  // CorrelateBatch falls back to Correlate: rows added in order to 0.
  for (int fy = 0; fy < filter.rows; ++fy) RowDots(isa, map.cell(r + fy, c), ch, filter.cell(fy, 0), n, 1, &v);
  return v;
}

ScoreMap CorrelateNaive(const FhogMap& map, const FhogMap& filter) {
  VA_CHECK(map.channels == filter.channels);
  ScoreMap out;
  if (map.rows < filter.rows || map.cols < filter.cols || filter.empty()) return out;
  out.rows = map.rows - filter.rows + 1;
  out.cols = map.cols - filter.cols + 1;
  out.v.resize(static_cast<size_t>(out.rows) * out.cols);
  for (int y = 0; y < out.rows; ++y)
    for (int x = 0; x < out.cols; ++x) {
      double s = 0;
      for (int fy = 0; fy < filter.rows; ++fy)
        for (int fx = 0; fx < filter.cols; ++fx)
          for (int k = 0; k < map.channels; ++k)
            s += static_cast<double>(map.at(y + fy, x + fx, k)) * filter.at(fy, fx, k);
      out.at(y, x) = static_cast<float>(s);
    }
  return out;
}

ScoreMap DistanceTransform(const ScoreMap& in, const std::array<double, 4>& def,
                           std::vector<int>* arg_x, std::vector<int>* arg_y) {
  VA_CHECK(def[1] > 0 && def[3] > 0, "quadratic deformation weights must be positive");
  VA_CHECK(in.rows > 0 && in.cols > 0);
  ScoreMap tmp = in, out = in;
  std::vector<int> ax(in.v.size()), ay(in.v.size());
  std::vector<int> v;
  std::vector<double> z, g;
  for (int y = 0; y < in.rows; ++y)
    Dt1d(&in.v[static_cast<size_t>(y) * in.cols], in.cols, 1, def[0], def[1],
         &tmp.v[static_cast<size_t>(y) * in.cols], 1, &ax[static_cast<size_t>(y) * in.cols], v, z, g);
  std::vector<int> col(in.rows);
  for (int x = 0; x < in.cols; ++x) {
    Dt1d(&tmp.v[x], in.rows, in.cols, def[2], def[3], &out.v[x], in.cols, col.data(), v, z, g);
    for (int y = 0; y < in.rows; ++y) ay[static_cast<size_t>(y) * in.cols + x] = col[y];
  }
  if (arg_x || arg_y) {
    // The maximising qy comes from the column pass; qx is the row pass's argmax in row qy.
    if (arg_x) arg_x->resize(in.v.size());
    if (arg_y) arg_y->resize(in.v.size());
    for (int y = 0; y < in.rows; ++y)
      for (int x = 0; x < in.cols; ++x) {
        const size_t i = static_cast<size_t>(y) * in.cols + x;
        const int qy = ay[i];
        if (arg_y) (*arg_y)[i] = qy;
        if (arg_x) (*arg_x)[i] = ax[static_cast<size_t>(qy) * in.cols + x];
      }
  }
  return out;
}

PyramidOptions DpmPyramidOptions(const DpmModel& model) {
  PyramidOptions o;
  o.cell_size = model.cell_size;
  o.interval = model.interval;
  o.pad_x = model.pad_x;
  o.pad_y = model.pad_y;
  o.truncation_channel = true;
  o.resize = model.pyramid_resize;
  return o;
}

FhogPyramid BuildDpmPyramid(const cv::Mat& image, const DpmModel& model) {
  return BuildPyramid(image, DpmPyramidOptions(model));
}

std::vector<LevelScores> ScoreLevel(const DpmModel& model, const FhogPyramid& pyr, int level,
                                    const std::vector<int>& components) {
  VA_CHECK(level >= pyr.interval && level < pyr.num_levels());
  const FhogLevel& rl = pyr.levels[level];
  const FhogLevel& pl = pyr.levels[level - pyr.interval];
  const size_t nc = components.size();
  std::vector<LevelScores> out(nc);
  // Root filters, batched by shape (a component and its mirror share one), on the root level.
  std::vector<const FhogMap*> roots;
  for (int comp : components) roots.push_back(&model.components[comp].root);
  std::vector<ScoreMap> root_resp(nc);
  std::vector<bool> done(nc, false);
  for (size_t a = 0; a < nc; ++a) {
    if (done[a]) continue;
    std::vector<size_t> group;
    std::vector<const FhogMap*> fs;
    for (size_t b = a; b < nc; ++b)
      if (!done[b] && roots[b]->rows == roots[a]->rows && roots[b]->cols == roots[a]->cols &&
          roots[b]->channels == roots[a]->channels) {
        group.push_back(b);
        fs.push_back(roots[b]);
        done[b] = true;
      }
    std::vector<ScoreMap> resp;
    CorrelateBatch(rl.map, fs, &resp);
    for (size_t i = 0; i < group.size(); ++i) root_resp[group[i]] = std::move(resp[i]);
  }
  // Part filters of all components, batched by shape, on the part level (twice the resolution).
  struct PartRef { size_t comp; size_t part; };
  std::vector<PartRef> parts;
  for (size_t a = 0; a < nc; ++a)
    for (size_t i = 0; i < model.components[components[a]].parts.size(); ++i) parts.push_back({a, i});
  auto filter_of = [&](const PartRef& r) -> const FhogMap& {
    return model.components[components[r.comp]].parts[r.part].filter;
  };
  std::vector<std::vector<ScoreMap>> part_resp(nc);
  for (size_t a = 0; a < nc; ++a) part_resp[a].resize(model.components[components[a]].parts.size());
  std::vector<bool> pdone(parts.size(), false);
  for (size_t a = 0; a < parts.size(); ++a) {
    if (pdone[a]) continue;
    const FhogMap& fa = filter_of(parts[a]);
    std::vector<size_t> group;
    std::vector<const FhogMap*> fs;
    for (size_t b = a; b < parts.size(); ++b) {
      const FhogMap& fb = filter_of(parts[b]);
      if (!pdone[b] && fb.rows == fa.rows && fb.cols == fa.cols && fb.channels == fa.channels) {
        group.push_back(b);
        fs.push_back(&fb);
        pdone[b] = true;
      }
    }
    std::vector<ScoreMap> resp;
    CorrelateBatch(pl.map, fs, &resp);
    for (size_t i = 0; i < group.size(); ++i)
      part_resp[parts[group[i]].comp][parts[group[i]].part] = std::move(resp[i]);
  }
  // Root + bias, then each part's transformed response at its anchor, in part order (the
  // reference's summation order).
  const int off_x = PartLevelCell(0, rl.pad_x, pl.pad_x), off_y = PartLevelCell(0, rl.pad_y, pl.pad_y);
  for (size_t a = 0; a < nc; ++a) {
    const DpmComponent& c = model.components[components[a]];
    LevelScores& ls = out[a];
    ls.level = level;
    ls.component = components[a];
    ls.score = std::move(root_resp[a]);
    if (ls.score.v.empty()) continue;
    const float bias = static_cast<float>(c.bias * model.bias_feature);
    for (float& s : ls.score.v) s += bias;
    ls.part_x.resize(c.parts.size());
    ls.part_y.resize(c.parts.size());
    for (size_t i = 0; i < c.parts.size(); ++i)
      AddPartAtAnchors(part_resp[a][i], c.parts[i], off_x, off_y, &ls.score, &ls.part_x[i],
                       &ls.part_y[i]);
  }
  return out;
}

LevelScores ScoreComponentLevel(const DpmModel& model, const FhogPyramid& pyr, int level,
                                int component) {
  return std::move(ScoreLevel(model, pyr, level, {component})[0]);
}

LevelScores ScoreComponentLevelReference(const DpmModel& model, const FhogPyramid& pyr,
                                         int level, int component, bool naive) {
  const DpmComponent& c = model.components[component];
  LevelScores ls;
  ls.level = level;
  ls.component = component;
  VA_CHECK(level >= pyr.interval && level < pyr.num_levels());
  const FhogLevel& rl = pyr.levels[level];
  const FhogLevel& pl = pyr.levels[level - pyr.interval];
  ls.score = naive ? CorrelateNaive(rl.map, c.root) : Correlate(rl.map, c.root);
  if (ls.score.v.empty()) return ls;
  const float bias = static_cast<float>(c.bias * model.bias_feature);
  for (float& s : ls.score.v) s += bias;
  const size_t npos = ls.score.v.size();
  ls.part_x.resize(c.parts.size());
  ls.part_y.resize(c.parts.size());
  for (size_t i = 0; i < c.parts.size(); ++i) {
    const DpmPart& part = c.parts[i];
    ls.part_x[i].assign(npos, -1);
    ls.part_y[i].assign(npos, -1);
    ScoreMap resp = naive ? CorrelateNaive(pl.map, part.filter) : Correlate(pl.map, part.filter);
    if (resp.v.empty()) {
      std::fill(ls.score.v.begin(), ls.score.v.end(), kNegInf);
      continue;
    }
    std::vector<int> qx, qy;
    ScoreMap dt = DistanceTransform(resp, part.def, &qx, &qy);
    for (int ry = 0; ry < ls.score.rows; ++ry) {
      const int ay = PartLevelCell(ry, rl.pad_y, pl.pad_y) + part.anchor_y;
      for (int rx = 0; rx < ls.score.cols; ++rx) {
        const int ax = PartLevelCell(rx, rl.pad_x, pl.pad_x) + part.anchor_x;
        const size_t pos = static_cast<size_t>(ry) * ls.score.cols + rx;
        if (ay < 0 || ay >= dt.rows || ax < 0 || ax >= dt.cols) {
          ls.score.v[pos] = kNegInf;
          continue;
        }
        const size_t j = static_cast<size_t>(ay) * dt.cols + ax;
        ls.score.v[pos] += dt.v[j];
        ls.part_x[i][pos] = qx[j];
        ls.part_y[i][pos] = qy[j];
      }
    }
  }
  return ls;
}

Box PlacementBox(const FhogLevel& l, int rx, int ry, int rows, int cols, cv::Size image) {
  Box b;
  b.xmin = std::clamp(l.CellX(rx) + 1, 1.0, static_cast<double>(image.width));
  b.ymin = std::clamp(l.CellY(ry) + 1, 1.0, static_cast<double>(image.height));
  b.xmax = std::clamp(l.CellX(rx + cols), 1.0, static_cast<double>(image.width));
  b.ymax = std::clamp(l.CellY(ry + rows), 1.0, static_cast<double>(image.height));
  return b;
}

Placement PlacementAt(const DpmModel& model, const FhogPyramid& pyr, const LevelScores& ls, int rx,
                      int ry, cv::Size image) {
  const DpmComponent& c = model.components[ls.component];
  Placement p;
  p.component = ls.component;
  p.level = ls.level;
  p.rx = rx;
  p.ry = ry;
  p.score = ls.score.at(ry, rx);
  const size_t pos = static_cast<size_t>(ry) * ls.score.cols + rx;
  for (size_t i = 0; i < c.parts.size(); ++i) {
    p.px.push_back(ls.part_x[i][pos]);
    p.py.push_back(ls.part_y[i][pos]);
  }
  p.box = PlacementBox(pyr.levels[ls.level], rx, ry, c.root.rows, c.root.cols, image);
  return p;
}

double FilterScoreUpperBound(const FhogMap& f) {
  double u = 0;
  for (int r = 0; r < f.rows; ++r)
    for (int x = 0; x < f.cols; ++x)
      for (int k = 0; k < f.channels; ++k)
        u += std::max(0.0, static_cast<double>(f.at(r, x, k))) * FhogChannelUpperBound(k);
  return u;
}

double ComponentScoreUpperBound(const DpmModel& model, int comp) {
  VA_CHECK(comp >= 0 && comp < static_cast<int>(model.components.size()));
  const DpmComponent& c = model.components[comp];
  // The bias as the kernels add it (rounded to float).
  const double bias = static_cast<float>(c.bias * model.bias_feature);
  double filters = FilterScoreUpperBound(c.root), bonus = 0;
  for (const DpmPart& p : c.parts) {
    filters += FilterScoreUpperBound(p.filter);
    bonus += p.def[0] * p.def[0] / (4 * p.def[1]) + p.def[2] * p.def[2] / (4 * p.def[3]);
  }
  // No positive weight and no bonus (a component fitted to negatives alone can be exactly
  // that): every response is <= 0 and the transform's best is its own cell, so no score
  // exceeds the bias.
  if (filters == 0 && bonus == 0) return bias;
  // Margins for the float arithmetic of the kernels: relative to the filter terms (sums of
  // up to a few thousand products) and to the partial sums the bias enters.
  return bias + filters + bonus + 1e-4 * (filters + bonus) + 1e-6 * (1 + std::fabs(bias));
}

std::vector<Placement> ScorePlacements(const DpmModel& model, const FhogPyramid& pyr,
                                       cv::Size image_size, double threshold) {
  const int nc = static_cast<int>(model.components.size());
  const int first = pyr.interval, nl = pyr.num_levels();
  const int nlev = std::max(0, nl - first);
  // Components that cannot score above the threshold are not scored at all.
  std::vector<int> comps;
  for (int comp = 0; comp < nc; ++comp)
    if (ComponentScoreUpperBound(model, comp) > threshold) comps.push_back(comp);
  // per[level][component]; one job per level scores every component (shared batches).
  std::vector<std::vector<std::vector<Placement>>> per(nlev, std::vector<std::vector<Placement>>(nc));
  ParallelFor(0, nlev, [&](int64_t j) {
    const int level = first + static_cast<int>(j);
    if (comps.empty()) return;
    std::vector<LevelScores> all = ScoreLevel(model, pyr, level, comps);
    for (size_t a = 0; a < comps.size(); ++a) {
      const int comp = comps[a];
      const LevelScores& ls = all[a];
      for (int ry = 0; ry < ls.score.rows; ++ry)
        for (int rx = 0; rx < ls.score.cols; ++rx) {
          if (!(ls.score.at(ry, rx) > threshold)) continue;
          per[j][comp].push_back(PlacementAt(model, pyr, ls, rx, ry, image_size));
        }
    }
  });
  std::vector<Placement> all;
  for (int comp = 0; comp < nc; ++comp)
    for (int j = 0; j < nlev; ++j)
      for (auto& p : per[j][comp]) all.push_back(std::move(p));
  return all;
}

std::vector<Placement> NonMaxSuppression(std::vector<Placement> ps, double overlap) {
  // Sorts indices (stable: the same order as stable-sorting the placements) and scans the
  // boxes as flat arrays, so that no Placement (with its part vectors) is moved but the kept
  // ones. The comparisons are the ones of the plain loop on Box (same doubles, same order).
  // After each kept box the suppressed ones are dropped from the arrays, so later scans only
  // visit boxes still alive (the plain loop skips dead ones; the kept set is the same).
  const size_t n = ps.size();
  std::vector<uint32_t> order(n);
  std::iota(order.begin(), order.end(), 0u);
  std::stable_sort(order.begin(), order.end(),
                   [&](uint32_t a, uint32_t b) { return ps[a].score > ps[b].score; });
  std::vector<double> x1(n), y1(n), x2(n), y2(n), area(n);
  for (size_t i = 0; i < n; ++i) {
    const Box& b = ps[order[i]].box;
    x1[i] = b.xmin;
    y1[i] = b.ymin;
    x2[i] = b.xmax;
    y2[i] = b.ymax;
    area[i] = b.Area();
  }
  std::vector<Placement> kept;
  size_t alive = n;  // entries [0, alive) of the arrays, in score order, are not suppressed
  for (size_t i = 0; i < alive; ++i) {
    const double ax1 = x1[i], ay1 = y1[i], ax2 = x2[i], ay2 = y2[i];
    size_t w = i + 1;
    for (size_t j = i + 1; j < alive; ++j) {
      const double iw = std::min(ax2, x2[j]) - std::max(ax1, x1[j]) + 1;
      const double ih = std::min(ay2, y2[j]) - std::max(ay1, y1[j]) + 1;
      const bool dead = iw > 0 && ih > 0 && iw * ih / area[j] > overlap;
      // Branch-free compaction: always write, advance the write index only for survivors.
      x1[w] = x1[j];
      y1[w] = y1[j];
      x2[w] = x2[j];
      y2[w] = y2[j];
      area[w] = area[j];
      order[w] = order[j];
      w += !dead;
    }
    alive = w;
    kept.push_back(std::move(ps[order[i]]));
  }
  return kept;
}

namespace {
// voc-release5 bboxpred: predicted corners = features . coef, features relative to the root box.
Box PredictBox(const DpmModel& model, const FhogPyramid& pyr, const Placement& p, cv::Size image) {
  const DpmComponent& c = model.components[p.component];
  const FhogLevel& rl = pyr.levels[p.level];
  const FhogLevel& pl = pyr.levels[p.level - pyr.interval];
  const double x1 = rl.CellX(p.rx), y1 = rl.CellY(p.ry);
  const double w = rl.CellX(p.rx + c.root.cols) - x1, h = rl.CellY(p.ry + c.root.rows) - y1;
  const size_t nf = 1 + 2 * c.parts.size();
  std::vector<double> f(nf);
  f[0] = 1.0;
  for (size_t i = 0; i < c.parts.size(); ++i) {
    f[1 + 2 * i] = (pl.CellX(p.px[i]) - x1) / w;
    f[2 + 2 * i] = (pl.CellY(p.py[i]) - y1) / h;
  }
  double d[4] = {0, 0, 0, 0};
  for (int k = 0; k < 4; ++k)
    for (size_t j = 0; j < nf; ++j) d[k] += c.bbox_coef[k * nf + j] * f[j];
  Box b;
  b.xmin = std::clamp(x1 + d[0] * w + 1, 1.0, static_cast<double>(image.width));
  b.ymin = std::clamp(y1 + d[1] * h + 1, 1.0, static_cast<double>(image.height));
  b.xmax = std::clamp(x1 + w + d[2] * w, b.xmin, static_cast<double>(image.width));
  b.ymax = std::clamp(y1 + h + d[3] * h, b.ymin, static_cast<double>(image.height));
  return b;
}
}  // namespace

std::vector<Placement> FinishDetections(const DpmModel& model, const FhogPyramid& pyr,
                                        std::vector<Placement> ps, cv::Size image_size,
                                        double nms_overlap) {
  for (Placement& p : ps) {
    const DpmComponent& c = model.components[p.component];
    if (!c.bbox_coef.empty() && c.bbox_coef.size() == 4 * (1 + 2 * c.parts.size()))
      p.box = PredictBox(model, pyr, p, image_size);
  }
  return NonMaxSuppression(std::move(ps), nms_overlap);
}

std::vector<Placement> DetectDpm(const DpmModel& model, const cv::Mat& image, double threshold,
                                 double nms_overlap) {
  const FhogPyramid pyr = BuildDpmPyramid(image, model);
  return FinishDetections(model, pyr, ScorePlacements(model, pyr, image.size(), threshold),
                          image.size(), nms_overlap);
}

size_t BlockSize(const DpmComponent& c) {
  size_t n = c.root.data.size() + 1;
  for (const auto& p : c.parts) n += p.filter.data.size() + 4;
  return n;
}

void ComponentToBlock(const DpmComponent& c, std::vector<float>* block) {
  block->clear();
  block->insert(block->end(), c.root.data.begin(), c.root.data.end());
  for (const auto& p : c.parts) {
    block->insert(block->end(), p.filter.data.begin(), p.filter.data.end());
    for (int k = 0; k < 4; ++k) block->push_back(static_cast<float>(p.def[k]));
  }
  block->push_back(static_cast<float>(c.bias));
}

void BlockToComponent(const std::vector<float>& block, DpmComponent* c) {
  VA_CHECK(block.size() == BlockSize(*c));
  size_t at = 0;
  std::copy(block.begin(), block.begin() + c->root.data.size(), c->root.data.begin());
  at += c->root.data.size();
  for (auto& p : c->parts) {
    std::copy(block.begin() + at, block.begin() + at + p.filter.data.size(), p.filter.data.begin());
    at += p.filter.data.size();
    for (int k = 0; k < 4; ++k) p.def[k] = block[at++];
  }
  c->bias = block[at];
}

FhogMap CropFhog(const FhogMap& map, int r0, int c0, int rows, int cols) {
  FhogMap out(rows, cols, map.channels);
  for (int r = 0; r < rows; ++r)
    for (int c = 0; c < cols; ++c) {
      const int mr = r0 + r, mc = c0 + c;
      if (mr < 0 || mc < 0 || mr >= map.rows || mc >= map.cols) continue;
      std::copy(map.cell(mr, mc), map.cell(mr, mc) + map.channels, out.cell(r, c));
    }
  return out;
}

int PlacementFeatures(const DpmModel& model, const FhogPyramid& pyr, const Placement& p,
                      std::vector<float>* x) {
  const DpmComponent& c = model.components[p.component];
  const bool mirrored = c.mirror_of >= 0;
  const int base = mirrored ? c.mirror_of : p.component;
  const DpmComponent& bc = model.components[base];
  const FhogLevel& rl = pyr.levels[p.level];
  x->clear();
  FhogMap root = CropFhog(rl.map, p.ry, p.rx, c.root.rows, c.root.cols);
  if (mirrored) root = FlipFhog(root);
  x->insert(x->end(), root.data.begin(), root.data.end());
  // Part i of a mirror is the mirror of the base's part i (Mirror() keeps the order).
  for (size_t i = 0; i < bc.parts.size(); ++i) {
    const DpmPart& part = c.parts[i];
    const FhogLevel& pl = pyr.levels[p.level - pyr.interval];
    FhogMap f = CropFhog(pl.map, p.py[i], p.px[i], part.filter.rows, part.filter.cols);
    if (mirrored) f = FlipFhog(f);
    x->insert(x->end(), f.data.begin(), f.data.end());
    const int ax = PartLevelCell(p.rx, rl.pad_x, pl.pad_x) + part.anchor_x;
    const int ay = PartLevelCell(p.ry, rl.pad_y, pl.pad_y) + part.anchor_y;
    const double dx = (mirrored ? -1 : 1) * static_cast<double>(p.px[i] - ax);
    const double dy = p.py[i] - ay;
    x->push_back(static_cast<float>(-dx));
    x->push_back(static_cast<float>(-dx * dx));
    x->push_back(static_cast<float>(-dy));
    x->push_back(static_cast<float>(-dy * dy));
  }
  x->push_back(static_cast<float>(model.bias_feature));
  VA_CHECK(x->size() == BlockSize(bc));
  return base;
}

}  // namespace viewaug
