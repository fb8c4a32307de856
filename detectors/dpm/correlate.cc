// Filter responses (score.h: Correlate, CorrelateBatch, ScoreFilterAt, CorrelateNaive): the
// AVX-512, AVX2 and scalar kernels, which give the same bits on every instruction set.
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
// W = 16 with AVX2: each (column, filter) pair keeps lanes 0-7 and 8-15 in two accumulators.
// Each half of a 16-float step loads its F filter vectors once and shares them over P
// columns: 2 P F accumulators + F filter vectors + 1 map vector within the 16 ymm registers
// (P = 3, F = 2: 10 loads per 12 FMAs; one column at a time with F = 4 took 20 per 16, and its
// filter loads, 4 filters x 8 KB for 6x6 parts, spill from L1).
// Loads `v` once into a register: without it GCC folds the map load into each of the F FMAs
// that use it (memory operands), 16 loads per 12 FMAs, which is bound by the loads.
__attribute__((target("avx2,fma"))) inline void KeepInRegister(__m256& v) { __asm__("" : "+x"(v)); }
template <int P, int F>
__attribute__((target("avx2,fma"))) void TileAvx2W16(const float* map, size_t stride, int ch,
                                                     const float* const* f, int rows, int n,
                                                     float* const* out, int x) {
  __m256 lo[P][F], hi[P][F];
  for (int p = 0; p < P; ++p)
    for (int k = 0; k < F; ++k) lo[p][k] = hi[p][k] = _mm256_setzero_ps();
  for (int fy = 0; fy < rows; ++fy) {
    const float* m = map + fy * stride + static_cast<size_t>(x) * ch;
    const size_t fo = static_cast<size_t>(fy) * n;
    for (int i = 0; i < n; i += 16) {
      __m256 w[F];
      for (int k = 0; k < F; ++k) w[k] = _mm256_loadu_ps(f[k] + fo + i);
      for (int p = 0; p < P; ++p) {
        __m256 a = _mm256_loadu_ps(m + p * ch + i);
        KeepInRegister(a);
        for (int k = 0; k < F; ++k) lo[p][k] = _mm256_fmadd_ps(a, w[k], lo[p][k]);
      }
      for (int k = 0; k < F; ++k) w[k] = _mm256_loadu_ps(f[k] + fo + i + 8);
      for (int p = 0; p < P; ++p) {
        __m256 a = _mm256_loadu_ps(m + p * ch + i + 8);
        KeepInRegister(a);
        for (int k = 0; k < F; ++k) hi[p][k] = _mm256_fmadd_ps(a, w[k], hi[p][k]);
      }
    }
  }
  for (int p = 0; p < P; ++p)
    for (int k = 0; k < F; ++k) out[k][x + p] = hsum16(lo[p][k], hi[p][k]);
}
// One output row of F filters (F <= 2) by TileAvx2W16: P columns a tile, the rest one by one.
template <int P, int F>
__attribute__((target("avx2,fma"))) void RowAvx2W16(const float* map, size_t stride, int ch,
                                                    const float* const* f, int rows, int n,
                                                    float* const* out, int count) {
  int x = 0;
  for (; x + P <= count; x += P) TileAvx2W16<P, F>(map, stride, ch, f, rows, n, out, x);
  for (; x < count; ++x) TileAvx2W16<1, F>(map, stride, ch, f, rows, n, out, x);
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
    // Filters two at a time over 3 columns (a lone filter over 6): each (column, filter)
    // pair's arithmetic does not depend on its tile.
    int k = 0;
    for (; k + 2 <= F; k += 2) RowAvx2W16<3, 2>(map, stride, ch, f + k, rows, n, out + k, count);
    if (k < F) RowAvx2W16<6, 1>(map, stride, ch, f + k, rows, n, out + k, count);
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

}  // namespace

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

}  // namespace viewaug
