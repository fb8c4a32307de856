#include "detectors/features/fhog.h"

#include <algorithm>
#include <cmath>
#include <cstdint>
#include <type_traits>

#include <opencv2/imgproc.hpp>

#if defined(__SSE2__)
#include <immintrin.h>
#endif

#include "core/error.h"
#include "core/parallel.h"

namespace viewaug {
namespace {

constexpr int kBins = 18;  // contrast-sensitive orientation bins

// dlib's unit vectors (fhog.h), assigned there from double literals into float matrices: keep
// the same double -> float conversion so every dot product, hence every bin, is bit-identical.
const float kDirX[9] = {(float)1.0000,  (float)0.9397,  (float)0.7660,  (float)0.500,  (float)0.1736,
                        (float)-0.1736, (float)-0.5000, (float)-0.7660, (float)-0.9397};
const float kDirY[9] = {(float)0.0000, (float)0.3420, (float)0.6428, (float)0.8660, (float)0.9848,
                        (float)0.9848, (float)0.8660, (float)0.6428, (float)0.3420};

// dlib's orientation snapping: the first direction (in o order, +d before -d) with the largest
// strictly positive dot product; 0 for a zero gradient.
inline int SnapOrientation(float gx, float gy) {
  float best_dot = 0;
  int best_o = 0;
  for (int o = 0; o < 9; ++o) {
    const float dot = kDirX[o] * gx + kDirY[o] * gy;
    if (dot > best_dot) {
      best_dot = dot;
      best_o = o;
    } else if (-dot > best_dot) {
      best_dot = -dot;
      best_o = o + 9;
    }
  }
  return best_o;
}

// Integer gradients of 8-bit images lie in [-255, 255]^2: their bins come from a table built
// once with SnapOrientation (256 KiB, stays in L2), which replaces 9 dot products per pixel.
constexpr int kLutSide = 511;
const uint8_t* OrientationLut() {
  static const std::vector<uint8_t> lut = [] {
    std::vector<uint8_t> t(kLutSide * kLutSide);
    for (int gy = -255; gy <= 255; ++gy)
      for (int gx = -255; gx <= 255; ++gx)
        t[(gy + 255) * kLutSide + gx + 255] =
            static_cast<uint8_t>(SnapOrientation(static_cast<float>(gx), static_cast<float>(gy)));
    return t;
  }();
  return lut.data();
}

// mag[i] = sqrt(len2[i]) for i in [lo, hi). std::sqrt keeps errno semantics, which stops GCC
// from vectorising it without -fno-math-errno; the SSE square root is exact (IEEE) as well.
template <typename T>
void SqrtRow(const T* __restrict len2, float* __restrict mag, int lo, int hi) {
  int i = lo;
#if defined(__SSE2__)
  for (; i + 4 <= hi; i += 4) {
    __m128 v;
    if constexpr (std::is_same_v<T, int>)
      v = _mm_cvtepi32_ps(_mm_loadu_si128(reinterpret_cast<const __m128i*>(len2 + i)));
    else
      v = _mm_loadu_ps(len2 + i);
    _mm_storeu_ps(mag + i, _mm_sqrt_ps(v));
  }
#endif
  for (; i < hi; ++i) mag[i] = std::sqrt(static_cast<float>(len2[i]));
}

// Cell grid and pixel ranges, computed with dlib's exact float/double mix.
struct Grid {
  int cs = 8;
  int cells_r = 0, cells_c = 0;     // histogram cells
  int visible_r = 0, visible_c = 0;  // gradients at 1 <= y < visible_r, 1 <= x < visible_c
  int simd_end = 1;                 // dlib's 8-wide SIMD columns are [1, simd_end)
  int hog_r = 0, hog_c = 0;
};

Grid MakeGrid(int rows, int cols, int cs) {
  Grid g;
  g.cs = cs;
  g.cells_r = (int)((float)rows / (float)cs + 0.5);
  g.cells_c = (int)((float)cols / (float)cs + 0.5);
  g.visible_r = std::min(g.cells_r * cs, rows) - 1;
  g.visible_c = std::min(g.cells_c * cs, cols) - 1;
  int x = 1;
  while (x < g.visible_c - 7) x += 8;
  g.simd_end = x;
  g.hog_r = std::max(g.cells_r - 2, 0);
  g.hog_c = std::max(g.cells_c - 2, 0);
  return g;
}

// Per-column bilinear vote: weight w1 into histogram column col, w0 into col + 1 (histogram
// columns include dlib's one-cell guard ring, so col is in [0, cells_c]).
struct ColumnVote {
  std::vector<int> col, base;  // base = col * 18
  std::vector<float> w1, w0;
};

ColumnVote MakeColumnVotes(const Grid& g) {
  ColumnVote v;
  const int n = std::max(g.visible_c, 1);
  v.col.assign(n, 0);
  v.base.assign(n, 0);
  v.w1.assign(n, 0.f);
  v.w0.assign(n, 0.f);
  for (int x = 1; x < g.visible_c; ++x) {
    if (x < g.simd_end) {  // dlib's SIMD formula: xp shifted by +1, truncated
      const float xp = ((float)x + 0.5f) / (float)g.cs + 0.5f;
      const int ixp = (int)xp;
      const float vx0 = xp - (float)ixp;
      v.col[x] = ixp;
      v.w0[x] = vx0;
      v.w1[x] = 1.0f - vx0;
    } else {  // dlib's scalar tail formula
      const float xp = ((double)x + 0.5) / (double)g.cs - 0.5;
      const int ixp = (int)std::floor(xp);
      const float vx0 = xp - ixp;
      v.col[x] = ixp + 1;
      v.w0[x] = vx0;
      v.w1[x] = 1.0 - vx0;
    }
  }
  for (int x = 0; x < n; ++x) v.base[x] = v.col[x] * kBins;
  return v;
}

// The image in planar form: 1 or 3 planes (B, G, R) of uint8 or float.
struct Planes {
  bool is_float = false;
  std::vector<cv::Mat> p;  // continuous or not; accessed by row pointer
};

// Per-row gradient magnitude and orientation bin for x in [1, visible_c).
struct RowScratch {
  std::vector<int> gx, gy;       // chosen integer gradient (8-bit images)
  std::vector<float> fgx, fgy;   // chosen float gradient (float images)
  std::vector<int> len2;
  std::vector<float> flen2;
  std::vector<float> mag;
  std::vector<int> idx;           // histogram offset: column * 18 + bin
  std::vector<float> best;       // float snapping
  std::vector<int> ibin;
  std::vector<float> even, odd;  // row histograms, (cells_c + 2) x 18 each
  explicit RowScratch(const Grid& g) {
    const size_t n = std::max(g.visible_c + 1, 2);
    gx.resize(n);
    gy.resize(n);
    fgx.resize(n);
    fgy.resize(n);
    len2.resize(n);
    flen2.resize(n);
    mag.resize(n);
    idx.resize(n);
    best.resize(n);
    ibin.resize(n);
    even.resize(static_cast<size_t>(g.cells_c + 2) * kBins);
    odd.resize(even.size());
  }
};

// Colour rows: per pixel the channel with the largest squared gradient, with dlib's tie rules.
// In its 8-wide SIMD columns (kSimdRule): t = (r > g) ? r : g, then (t > b) ? t : b, so ties go
// to the later channel; in its scalar tail: r, replaced by g if g > r, then by b if b > that.
// G is int for 8-bit planes, float for float planes. Branch-free so that it vectorises.
template <typename P, typename G, bool kSimdRule>
void ColourRowImpl(const P* __restrict cb, const P* __restrict ub, const P* __restrict db,
                   const P* __restrict cg, const P* __restrict ug, const P* __restrict dg,
                   const P* __restrict cr, const P* __restrict ur, const P* __restrict dr,
                   G* __restrict gx, G* __restrict gy, G* __restrict len2, int lo, int hi) {
  for (int x = lo; x < hi; ++x) {
    const G bx = (G)cb[x + 1] - (G)cb[x - 1], by = (G)db[x] - (G)ub[x];
    const G gxx = (G)cg[x + 1] - (G)cg[x - 1], gyy = (G)dg[x] - (G)ug[x];
    const G rx = (G)cr[x + 1] - (G)cr[x - 1], ry = (G)dr[x] - (G)ur[x];
    const G lb = bx * bx + by * by, lg = gxx * gxx + gyy * gyy, lr = rx * rx + ry * ry;
    G ox, oy, ol;
    if constexpr (kSimdRule) {
      const bool c1 = lr > lg;
      const G tx = c1 ? rx : gxx, ty = c1 ? ry : gyy, tl = c1 ? lr : lg;
      const bool c2 = tl > lb;
      ox = c2 ? tx : bx;
      oy = c2 ? ty : by;
      ol = c2 ? tl : lb;
    } else {
      const bool c1 = lg > lr;
      const G tx = c1 ? gxx : rx, ty = c1 ? gyy : ry, tl = c1 ? lg : lr;
      const bool c2 = lb > tl;
      ox = c2 ? bx : tx;
      oy = c2 ? by : ty;
      ol = c2 ? lb : tl;
    }
    gx[x] = ox;
    gy[x] = oy;
    len2[x] = ol;
  }
}

template <bool kSimdRule, typename G>
void ColourRow(const Planes& pl, int y, G* gx, G* gy, G* len2, int lo, int hi) {
  using P = std::conditional_t<std::is_same_v<G, int>, uint8_t, float>;
  auto row = [&](int ch, int yy) { return pl.p[ch].ptr<P>(yy); };
  ColourRowImpl<P, G, kSimdRule>(row(0, y), row(0, y - 1), row(0, y + 1), row(1, y), row(1, y - 1),
                                 row(1, y + 1), row(2, y), row(2, y - 1), row(2, y + 1), gx, gy, len2,
                                 lo, hi);
}

// idx[x] = base[x] + bin of (gx[x], gy[x]), for x in [lo, hi).
[[gnu::noinline]] void LookupBins(const int* __restrict gx, const int* __restrict gy, const int* __restrict base,
                int* __restrict idx, int lo, int hi) {
  const uint8_t* __restrict lut = OrientationLut();
  for (int x = lo; x < hi; ++x) idx[x] = base[x] + lut[(gy[x] + 255) * kLutSide + gx[x] + 255];
}

// Bilinear vote of one pixel row into a row histogram: magnitude * w1 into column idx, * w0
// into the next column. Even and odd pixels go to separate histograms so that neighbours
// falling in the same bin do not form one long load-add-store dependency chain.
[[gnu::noinline]] void VoteRow(const int* __restrict idx, const float* __restrict mag, const float* __restrict w1,
             const float* __restrict w0, int lo, int hi, float* __restrict even,
             float* __restrict odd) {
  int x = lo;
  for (; x + 1 < hi; x += 2) {
    const float m0 = mag[x], m1 = mag[x + 1];
    float* h0 = even + idx[x];
    float* h1 = odd + idx[x + 1];
    h0[0] += m0 * w1[x];
    h1[0] += m1 * w1[x + 1];
    h0[kBins] += m0 * w0[x];
    h1[kBins] += m1 * w0[x + 1];
  }
  for (; x < hi; ++x) {
    float* h0 = even + idx[x];
    h0[0] += mag[x] * w1[x];
    h0[kBins] += mag[x] * w0[x];
  }
}

void RowGradients8(const Planes& pl, const Grid& g, int y, const int* base, RowScratch& s) {
  const int n = g.visible_c;
  int* __restrict gx = s.gx.data();
  int* __restrict gy = s.gy.data();
  int* __restrict len2 = s.len2.data();
  if (pl.p.size() == 1) {
    const uint8_t* __restrict c = pl.p[0].ptr<uint8_t>(y);
    const uint8_t* __restrict u = pl.p[0].ptr<uint8_t>(y - 1);
    const uint8_t* __restrict d = pl.p[0].ptr<uint8_t>(y + 1);
    for (int x = 1; x < n; ++x) {
      const int a = (int)c[x + 1] - (int)c[x - 1];
      const int b = (int)d[x] - (int)u[x];
      gx[x] = a;
      gy[x] = b;
      len2[x] = a * a + b * b;
    }
  } else {
    const int e = std::min(g.simd_end, n);
    ColourRow<true>(pl, y, gx, gy, len2, 1, e);
    ColourRow<false>(pl, y, gx, gy, len2, std::max(e, 1), n);
  }
  SqrtRow(len2, s.mag.data(), 1, n);
  LookupBins(gx, gy, base, s.idx.data(), 1, n);
}

void RowGradientsF(const Planes& pl, const Grid& g, int y, const int* __restrict base, RowScratch& s) {
  const int n = g.visible_c;
  float* __restrict gx = s.fgx.data();
  float* __restrict gy = s.fgy.data();
  float* __restrict len2 = s.flen2.data();
  if (pl.p.size() == 1) {
    const float* c = pl.p[0].ptr<float>(y);
    const float* u = pl.p[0].ptr<float>(y - 1);
    const float* d = pl.p[0].ptr<float>(y + 1);
    for (int x = 1; x < n; ++x) {
      const float a = c[x + 1] - c[x - 1], b = d[x] - u[x];
      gx[x] = a;
      gy[x] = b;
      len2[x] = a * a + b * b;
    }
  } else {
    const int e = std::min(g.simd_end, n);
    ColourRow<true>(pl, y, gx, gy, len2, 1, e);
    ColourRow<false>(pl, y, gx, gy, len2, std::max(e, 1), n);
  }
  SqrtRow(len2, s.mag.data(), 1, n);
  // Branch-free SnapOrientation across the row (vectorises over x).
  float* __restrict best = s.best.data();
  int* __restrict ib = s.ibin.data();
  for (int x = 1; x < n; ++x) {
    best[x] = 0;
    ib[x] = 0;
  }
  for (int o = 0; o < 9; ++o) {
    const float dx = kDirX[o], dy = kDirY[o];
    for (int x = 1; x < n; ++x) {
      const float dot = dx * gx[x] + dy * gy[x];
      const bool c1 = dot > best[x];
      float b = c1 ? dot : best[x];
      int bo = c1 ? o : ib[x];
      const bool c2 = -dot > b;
      best[x] = c2 ? -dot : b;
      ib[x] = c2 ? o + 9 : bo;
    }
  }
  int* __restrict idx = s.idx.data();
  for (int x = 1; x < n; ++x) idx[x] = base[x] + ib[x];
}

Planes ToPlanes(const cv::Mat& image) {
  Planes pl;
  const int type = image.type();
  if (type != CV_8UC1 && type != CV_8UC3 && type != CV_32FC1 && type != CV_32FC3)
    throw InputError(Str("ComputeFhog: image type ", cv::typeToString(type),
                         " is not supported (expected 8UC1, 8UC3, 32FC1 or 32FC3)"));
  pl.is_float = image.depth() == CV_32F;
  if (image.channels() == 1)
    pl.p.push_back(image);
  else
    cv::split(image, pl.p);
  return pl;
}

}  // namespace

FhogMap::FhogMap(int r, int c, int ch)
    : rows(r), cols(c), channels(ch), data(static_cast<size_t>(r) * c * ch, 0.f) {
  VA_CHECK(r >= 0 && c >= 0 && ch > 0);
}

namespace {

// ComputeFhog, written straight into the interior of PadFhog's output when pad is given (no
// intermediate map to allocate, clear and copy); the same values either way.
struct FhogPad {
  int x = 0, y = 0;
  bool truncation_channel = false;
};
FhogMap ComputeFhogImpl(const cv::Mat& image, int cell_size, const FhogPad* pad) {
  if (cell_size < 2)
    throw InputError(Str("ComputeFhog: cell_size ", cell_size, " must be >= 2"));
  const Planes pl = ToPlanes(image);
  const Grid g = MakeGrid(image.rows, image.cols, cell_size);
  if (g.cells_r == 0 || g.cells_c == 0 || g.hog_r == 0 || g.hog_c == 0)
    return pad ? PadFhog(FhogMap(), pad->x, pad->y, pad->truncation_channel) : FhogMap();

  const ColumnVote cv_votes = MakeColumnVotes(g);
  const int hist_c = g.cells_c + 2;
  const size_t hrow = static_cast<size_t>(hist_c) * kBins;

  // Pixel rows grouped by the histogram row they vote into with weight vy1 (band b = iyp + 1);
  // the same rows vote into row b + 1 with weight vy0. Each band is summed by one task into its
  // own acc1[b] / acc0[b], so no two tasks write the same float.
  const int nbands = g.cells_r + 1;
  std::vector<int> band_begin(nbands + 1, std::max(g.visible_r, 1));
  std::vector<float> vy0(std::max(g.visible_r, 1)), vy1(std::max(g.visible_r, 1));
  {
    std::vector<int> band_of(std::max(g.visible_r, 1), 0);
    for (int y = 1; y < g.visible_r; ++y) {
      const float yp = ((float)y + 0.5) / (float)cell_size - 0.5;
      const int iyp = (int)std::floor(yp);
      vy0[y] = yp - iyp;
      vy1[y] = 1.0 - vy0[y];
      band_of[y] = iyp + 1;
    }
    // band_begin[b] = first row of band b (rows are sorted by band).
    int y = 1;
    for (int b = 0; b <= nbands; ++b) {
      while (y < g.visible_r && band_of[y] < b) ++y;
      band_begin[b] = y;
    }
  }
  std::vector<float> acc1(static_cast<size_t>(nbands) * hrow, 0.f);
  std::vector<float> acc0(static_cast<size_t>(nbands) * hrow, 0.f);

  ParallelForRange(0, nbands, [&](int64_t lo, int64_t hi) {
    RowScratch s(g);
    for (int64_t b = lo; b < hi; ++b) {
      float* __restrict a1 = acc1.data() + b * hrow;
      float* __restrict a0 = acc0.data() + b * hrow;
      for (int y = band_begin[b]; y < band_begin[b + 1]; ++y) {
        if (pl.is_float)
          RowGradientsF(pl, g, y, cv_votes.base.data(), s);
        else
          RowGradients8(pl, g, y, cv_votes.base.data(), s);
        float* __restrict ev = s.even.data();
        float* __restrict od = s.odd.data();
        std::fill(ev, ev + hrow, 0.f);
        std::fill(od, od + hrow, 0.f);
        VoteRow(s.idx.data(), s.mag.data(), cv_votes.w1.data(), cv_votes.w0.data(), 1, g.visible_c,
                ev, od);
        const float f1 = vy1[y], f0 = vy0[y];
        for (size_t i = 0; i < hrow; ++i) {
          const float h = ev[i] + od[i];
          a1[i] += f1 * h;
          a0[i] += f0 * h;
        }
      }
    }
  }, 2);

  // Histogram of cell (r, c) = histogram row r + 1, column c + 1 of dlib's guarded array, and
  // its energy sum_o (h[o] + h[o + 9])^2.
  const int cr = g.cells_r, cc = g.cells_c;
  std::vector<float> hist(static_cast<size_t>(cr) * cc * kBins);
  std::vector<float> norm(static_cast<size_t>(cr) * cc);
  ParallelForRange(0, cr, [&](int64_t lo, int64_t hi) {
    for (int64_t r = lo; r < hi; ++r) {
      const float* a1 = acc1.data() + (r + 1) * hrow;
      const float* a0 = acc0.data() + r * hrow;
      for (int c = 0; c < cc; ++c) {
        float* h = hist.data() + (r * cc + c) * kBins;
        const size_t off = static_cast<size_t>(c + 1) * kBins;
        for (int o = 0; o < kBins; ++o) h[o] = a1[off + o] + a0[off + o];
        float e = 0;
        for (int o = 0; o < 9; ++o) {
          const float s = h[o] + h[o + 9];
          e += s * s;
        }
        norm[r * cc + c] = e;
      }
    }
  }, 4);

  const int px = pad ? pad->x : 0, py = pad ? pad->y : 0;
  FhogMap out(g.hog_r + 2 * py, g.hog_c + 2 * px,
              pad && pad->truncation_channel ? kFhogChannels + 1 : kFhogChannels);
  if (pad && pad->truncation_channel)
    for (int r = 0; r < out.rows; ++r)
      for (int c = 0; c < out.cols; ++c)
        if (r < py || r >= py + g.hog_r || c < px || c >= px + g.hog_c) out.cell(r, c)[kFhogTruncationChannel] = 1.f;
  const float eps = 0.0001f;
  ParallelForRange(0, g.hog_r, [&](int64_t lo, int64_t hi) {
    for (int64_t y = lo; y < hi; ++y) {
      const float* n0 = norm.data() + y * cc;
      const float* n1 = n0 + cc;
      const float* n2 = n1 + cc;
      for (int x = 0; x < g.hog_c; ++x) {
        // dlib's four blocks (lanes of z1 + z2 + z3 + z4), summed in its order.
        const float blk[4] = {
            ((n1[x + 1] + n1[x + 2]) + n2[x + 1]) + n2[x + 2],  // bottom-right
            ((n0[x + 1] + n0[x + 2]) + n1[x + 1]) + n1[x + 2],  // top-right
            ((n1[x] + n1[x + 1]) + n2[x]) + n2[x + 1],          // bottom-left
            ((n0[x] + n0[x + 1]) + n1[x]) + n1[x + 1]};         // top-left
        float nn[4], inv[4];
        for (int i = 0; i < 4; ++i) {
          nn[i] = 0.2f * std::sqrt(blk[i] + eps);
          inv[i] = 0.1f / nn[i];
        }
        const float* h = hist.data() + ((y + 1) * cc + (x + 1)) * kBins;
        float* f = out.cell(static_cast<int>(y) + py, x + px);
        float t[4] = {0, 0, 0, 0};
        for (int o = 0; o < kBins; ++o) {
          const float v0 = std::min(h[o], nn[0]) * inv[0];
          const float v1 = std::min(h[o], nn[1]) * inv[1];
          const float v2 = std::min(h[o], nn[2]) * inv[2];
          const float v3 = std::min(h[o], nn[3]) * inv[3];
          f[o] = (v0 + v1) + (v2 + v3);
          t[0] += v0;
          t[1] += v1;
          t[2] += v2;
          t[3] += v3;
        }
        for (int o = 0; o < 9; ++o) {
          const float s = h[o] + h[o + 9];
          f[18 + o] = (std::min(s, nn[0]) * inv[0] + std::min(s, nn[1]) * inv[1]) +
                      (std::min(s, nn[2]) * inv[2] + std::min(s, nn[3]) * inv[3]);
        }
        for (int i = 0; i < 4; ++i) f[27 + i] = t[i] * (2 * 0.2357f);
      }
    }
  }, 2);
  return out;
}

}  // namespace

FhogMap ComputeFhog(const cv::Mat& image, int cell_size) { return ComputeFhogImpl(image, cell_size, nullptr); }

FhogMap FlipFhog(const FhogMap& map) {
  VA_CHECK(map.channels >= kFhogChannels);
  int perm[kFhogChannels];
  for (int o = 0; o < kBins; ++o) perm[o] = (27 - o) % kBins;
  for (int o = 0; o < 9; ++o) perm[18 + o] = 18 + (9 - o) % 9;
  perm[27] = 29;
  perm[28] = 30;
  perm[29] = 27;
  perm[30] = 28;
  FhogMap out(map.rows, map.cols, map.channels);
  for (int r = 0; r < map.rows; ++r)
    for (int c = 0; c < map.cols; ++c) {
      const float* in = map.cell(r, map.cols - 1 - c);
      float* o = out.cell(r, c);
      for (int k = 0; k < kFhogChannels; ++k) o[perm[k]] = in[k];
      for (int k = kFhogChannels; k < map.channels; ++k) o[k] = in[k];
    }
  return out;
}

bool PyramidOptions::Check(std::string* why) const {
  auto fail = [&](const std::string& m) {
    if (why) *why = m;
    return false;
  };
  if (cell_size < 4 || cell_size % 2 != 0)
    return fail(Str("cell_size ", cell_size, " must be even and >= 4 (the 2x octave uses cell_size / 2)"));
  if (interval < 1) return fail(Str("interval ", interval, " must be >= 1"));
  if (pad_x < 0 || pad_y < 0) return fail(Str("pad_x/pad_y (", pad_x, ", ", pad_y, ") must be >= 0"));
  if (min_level_cells < 1) return fail(Str("min_level_cells ", min_level_cells, " must be >= 1"));
  if (first_level < 0) return fail(Str("first_level ", first_level, " must be >= 0"));
  if (resize != PyramidResize::kArea && resize != PyramidResize::kLinear) return fail("unknown pyramid resize");
  return true;
}

FhogMap PadFhog(const FhogMap& map, int pad_x, int pad_y, bool truncation_channel) {
  VA_CHECK(map.channels == kFhogChannels && pad_x >= 0 && pad_y >= 0);
  const int ch = truncation_channel ? kFhogChannels + 1 : kFhogChannels;
  FhogMap out(map.rows + 2 * pad_y, map.cols + 2 * pad_x, ch);
  for (int r = 0; r < out.rows; ++r)
    for (int c = 0; c < out.cols; ++c) {
      const int ir = r - pad_y, ic = c - pad_x;
      float* o = out.cell(r, c);
      if (ir >= 0 && ir < map.rows && ic >= 0 && ic < map.cols) {
        std::copy(map.cell(ir, ic), map.cell(ir, ic) + kFhogChannels, o);
      } else if (truncation_channel) {
        o[kFhogTruncationChannel] = 1.f;
      }
    }
  return out;
}

FhogPyramid BuildPyramid(const cv::Mat& image, const PyramidOptions& o) {
  std::string why;
  if (!o.Check(&why)) throw InputError(Str("BuildPyramid: ", why));
  const int type = image.type();
  if (type != CV_8UC1 && type != CV_8UC3 && type != CV_32FC1 && type != CV_32FC3)
    throw InputError(Str("BuildPyramid: image type ", cv::typeToString(type),
                         " is not supported (expected 8UC1, 8UC3, 32FC1 or 32FC3)"));
  if (image.empty()) throw InputError("BuildPyramid: the image is empty");

  const double sc = std::pow(2.0, 1.0 / o.interval);
  const double min_side = std::min(image.rows, image.cols);
  const int max_scale = std::max(
      0, 1 + (int)std::floor(std::log(min_side / (o.min_level_cells * o.cell_size)) / std::log(sc)));
  FhogPyramid pyr;
  pyr.interval = o.interval;
  pyr.image_size = image.size();
  pyr.levels.resize(o.interval + max_scale);
  const int total = pyr.num_levels();

  auto finish = [&](int l, const cv::Mat& scaled, int cs) {
    FhogLevel& lv = pyr.levels[l];
    const FhogPad pad{o.pad_x, o.pad_y, o.truncation_channel};
    if (l >= o.first_level) lv.map = ComputeFhogImpl(scaled, cs, &pad);
    lv.scale = std::pow(2.0, 1.0 - static_cast<double>(l) / o.interval);
    lv.cell_size = o.cell_size;
    lv.pad_x = o.pad_x;
    lv.pad_y = o.pad_y;
    lv.image_size = scaled.size();
    lv.computed_cell_size = cs;
  };
  const int interpolation = o.resize == PyramidResize::kLinear ? cv::INTER_LINEAR : cv::INTER_AREA;
  auto resized = [interpolation](const cv::Mat& src, double s) {
    const int w = std::max(1, (int)std::lround(src.cols * s));
    const int h = std::max(1, (int)std::lround(src.rows * s));
    cv::Mat dst;
    cv::resize(src, dst, cv::Size(w, h), 0, 0, interpolation);
    return dst;
  };
  // One chain per level of the first octave: (2x level, root level, then halvings).
  ParallelFor(0, o.interval, [&](int64_t i) {
    cv::Mat scaled = i == 0 ? image : resized(image, std::pow(sc, -static_cast<double>(i)));
    finish(static_cast<int>(i), scaled, o.cell_size / 2);
    for (int64_t l = i + o.interval; l < total; l += o.interval) {
      if (l >= i + 2 * o.interval) scaled = resized(scaled, 0.5);
      finish(static_cast<int>(l), scaled, o.cell_size);
    }
  });
  return pyr;
}

cv::Mat VisualizeFhog(const FhogMap& map, int cell_px) {
  VA_CHECK(cell_px >= 3 && map.channels >= 27);
  if (map.empty()) return cv::Mat();
  // Glyphs: a line along the edge, i.e. perpendicular to the gradient angle o * 20 degrees.
  std::vector<cv::Mat> glyph(9);
  for (int o = 0; o < 9; ++o) {
    cv::Mat g8 = cv::Mat::zeros(cell_px, cell_px, CV_8UC1);
    const double a = o * CV_PI / 9;
    const double ex = -std::sin(a), ey = std::cos(a), c = (cell_px - 1) / 2.0, h = cell_px / 2.0;
    constexpr int kShift = 4;  // sub-pixel end points
    auto fix = [](double v) { return static_cast<int>(std::lround(v * (1 << kShift))); };
    cv::line(g8, cv::Point(fix(c - ex * h), fix(c - ey * h)), cv::Point(fix(c + ex * h), fix(c + ey * h)),
             cv::Scalar(255), 1, cv::LINE_AA, kShift);
    g8.convertTo(glyph[o], CV_32F, 1.0 / 255);
  }
  cv::Mat img = cv::Mat::zeros(map.rows * cell_px, map.cols * cell_px, CV_32FC1);
  for (int r = 0; r < map.rows; ++r)
    for (int c = 0; c < map.cols; ++c) {
      const float* f = map.cell(r, c);
      cv::Mat roi = img(cv::Rect(c * cell_px, r * cell_px, cell_px, cell_px));
      for (int o = 0; o < 9; ++o) {
        const float v = f[o] + f[o + 9] + f[18 + o];
        if (v > 0) roi += v * glyph[o];
      }
    }
  cv::Scalar mean, stddev;
  cv::meanStdDev(img, mean, stddev);
  const double thresh = mean[0] + 4 * stddev[0];
  cv::Mat out;
  img.convertTo(out, CV_8UC1, thresh > 0 ? 255.0 / thresh : 1.0);  // saturates at 255
  return out;
}

float FhogChannelUpperBound(int k) {
  if (k < 27) return 0.4f * 1.001f + 1e-6f;               // 4 normalised values <= 0.1 each
  if (k < kFhogChannels) return 0.8486f * 1.001f + 1e-6f; // 0.2357 * 2 * 18 * 0.1
  return 1.0f;                                            // truncation (padding) channel
}

}  // namespace viewaug
