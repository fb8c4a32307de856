// Generalised distance transforms of part responses (Felzenszwalb et al. 2010, Sec. 3; score.h:
// DistanceTransform, AddPartAtAnchors): the lower envelope and the windowed maximum.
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

// 1-D generalised distance transform, max form: d[p] = max_q f[q] - (a (q - p) + b (q - p)^2),
// b > 0, via the lower envelope of the parabolas of -d (Felzenszwalb & Huttenlocher, Alg. 1),
// evaluated only at the `count` increasing output positions p0, p0 + step, ... (all inside
// [0, n)); d[i * dstride] and arg[i] (arg may be null) are position i's value and argmax.
void Dt1dAt(const float* f, int n, int stride, double a, double b, int p0, int step, int count,
            float* d, int dstride, int* arg, std::vector<int>& v, std::vector<double>& z,
            std::vector<double>& g) {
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
  for (int i = 0; i < count; ++i) {
    const int p = p0 + i * step;
    while (z[k + 1] < p) ++k;
    const int q = v[k];
    const double dq = q - p;
    d[static_cast<size_t>(i) * dstride] = static_cast<float>(f[q * stride] - (a * dq + b * dq * dq));
    if (arg) arg[i] = q;
  }
}

// The transform at every position (arg may be null).
void Dt1d(const float* f, int n, int stride, double a, double b, float* d, int dstride, int* arg,
          std::vector<int>& v, std::vector<double>& z, std::vector<double>& g) {
  Dt1dAt(f, n, stride, a, b, 0, 1, n, d, dstride, arg, v, z, g);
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

}  // namespace viewaug
