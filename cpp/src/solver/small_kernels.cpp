#include "small_kernels.hpp"

#include <cmath>
#include <cstring>
#include <limits>

#define LOCOQP_MULTIVERSION LOCOQP_HOT

namespace locoqp::detail {

namespace {
typedef double v4d __attribute__((vector_size(32)));

/// a_q += x * c_q for the four columns q of a 4 x 4 register tile (inlined into each target clone).
__attribute__((always_inline)) inline void fmaTile4(const v4d& x, double c0, double c1, double c2, double c3, v4d& a0,
                                                    v4d& a1, v4d& a2, v4d& a3) {
  a0 += x * c0;
  a1 += x * c1;
  a2 += x * c2;
  a3 += x * c3;
}

/// Adds an 8 x 4 tile (rows i0..i0+ni-1 of columns j0..j0+nj-1; rows 0-3 in a[q], 4-7 in b[q]) into the
/// lower triangle of S (column-major, leading dimension lds).
/// Vector adds whenever the tile's eight rows lie inside S's columns (i0 + 8 <= lds) and its four
/// columns are inside S (nj == 4), with the lanes outside the lower triangle of the matrix (the
/// upper entries of a diagonal tile, i0 == j0, and the rows past i0 + ni) masked: S's storage
/// there is left as it is, whatever those lanes hold. Otherwise entry by entry.
/// kSet: the lower entries are set instead of added to.
template <bool kSet = false>
__attribute__((always_inline)) inline void addLowerTile8x4(const v4d (&a)[4], const v4d (&b)[4], int i0, int j0,
                                                           int ni, int nj, double* S, long lds) {
  typedef long long v4l __attribute__((vector_size(32)));
  if (nj == 4 && i0 + 8 <= lds && (i0 >= j0 + 3 || i0 == j0)) {
    const bool diag = i0 < j0 + 3;  // then i0 == j0: column q keeps rows p >= q of the first vector
    const v4l lane = {0, 1, 2, 3};
    const v4l nia = {ni, ni, ni, ni}, nib = {ni - 4, ni - 4, ni - 4, ni - 4};
    const v4l in_b = lane < nib;
    for (int q = 0; q < 4; ++q) {
      double* s = S + (j0 + q) * lds + i0;
      if (!diag && ni == 8) {  // a full tile below the diagonal
        if (kSet) {
          std::memcpy(s, &a[q], sizeof(v4d));
          std::memcpy(s + 4, &b[q], sizeof(v4d));
        } else {
          v4d u, v;
          std::memcpy(&u, s, sizeof(u));
          std::memcpy(&v, s + 4, sizeof(v));
          u += a[q];
          v += b[q];
          std::memcpy(s, &u, sizeof(u));
          std::memcpy(s + 4, &v, sizeof(v));
        }
        continue;
      }
      const v4l qv = {q, q, q, q};
      const v4l in_a = diag ? (lane >= qv) & (lane < nia) : lane < nia;
      v4d u, v;
      std::memcpy(&u, s, sizeof(u));
      std::memcpy(&v, s + 4, sizeof(v));
      if (kSet) {
        u = (v4d)(((v4l)a[q] & in_a) | ((v4l)u & ~in_a));
        v = (v4d)(((v4l)b[q] & in_b) | ((v4l)v & ~in_b));
      } else {
        u += (v4d)((v4l)a[q] & in_a);
        v += (v4d)((v4l)b[q] & in_b);
      }
      std::memcpy(s, &u, sizeof(u));
      std::memcpy(s + 4, &v, sizeof(v));
    }
    return;
  }
  for (int q = 0; q < nj; ++q) {
    double* s = S + (j0 + q) * lds + i0;
    for (int p = 0; p < ni; ++p) {
      if (i0 + p < j0 + q) continue;
      const double t = p < 4 ? a[q][p] : b[q][p - 4];
      if (kSet) s[p] = t;
      else s[p] += t;
    }
  }
}
}  // namespace

LOCOQP_MULTIVERSION
void syrkLowerAdd(int m, int k, const double* X, long ldx, double alpha, double* S, long lds) {
  // 8 x 4 register tiles (eight accumulator chains: four would wait on the FMA latency) while eight
  // rows are readable (round_up(m, 4)), then a 4 x 4 tile
  const int m4 = (m + 3) & ~3;
  const v4d zero = {0, 0, 0, 0};
  for (int j0 = 0; j0 < m; j0 += 4) {
    const int nj = m - j0 < 4 ? m - j0 : 4;
    const double* xj = X + j0;
    int i0 = j0;
    for (; i0 + 8 <= m4; i0 += 8) {
      v4d a0 = zero, a1 = a0, a2 = a0, a3 = a0, b0 = a0, b1 = a0, b2 = a0, b3 = a0;
      const double* xi = X + i0;
      for (int l = 0; l < k; ++l) {
        v4d x, y;
        std::memcpy(&x, xi + l * ldx, sizeof(x));
        std::memcpy(&y, xi + l * ldx + 4, sizeof(y));
        const double* bq = xj + l * ldx;
        fmaTile4(x, bq[0], bq[1], bq[2], bq[3], a0, a1, a2, a3);
        fmaTile4(y, bq[0], bq[1], bq[2], bq[3], b0, b1, b2, b3);
      }
      v4d acc[4] = {a0, a1, a2, a3}, acc2[4] = {b0, b1, b2, b3};
      if (alpha != 1.0)
        for (int q = 0; q < 4; ++q) {
          acc[q] *= alpha;
          acc2[q] *= alpha;
        }
      addLowerTile8x4(acc, acc2, i0, j0, m - i0 < 8 ? m - i0 : 8, nj, S, lds);
    }
    if (i0 < m) {
      v4d a0 = zero, a1 = a0, a2 = a0, a3 = a0;
      const double* xi = X + i0;
      for (int l = 0; l < k; ++l) {
        v4d x;
        std::memcpy(&x, xi + l * ldx, sizeof(x));
        const double* bq = xj + l * ldx;
        fmaTile4(x, bq[0], bq[1], bq[2], bq[3], a0, a1, a2, a3);
      }
      v4d acc[4] = {a0, a1, a2, a3};
      const v4d acc2[4] = {zero, zero, zero, zero};
      if (alpha != 1.0)
        for (int q = 0; q < 4; ++q) acc[q] *= alpha;
      addLowerTile8x4(acc, acc2, i0, j0, m - i0, nj, S, lds);
    }
  }
}

namespace {
// kRoot: scale holds d^-1/2 per column of R (indexed by cols[l]), applied to both factors (the products
// of the rows scaled first, as syrkLowerAdd of the scaled rows forms them); else 1 / d per listed column
// (cols' order), applied to one factor.
template <bool kRoot>
__attribute__((always_inline)) inline void syrkColumnsScaled(int m, int k, const double* R, long ldr, const int* cols,
                                                             const double* scale, double* S, long lds) {
  // 8 x 4 register tiles (two vectors of rows times four broadcast columns) below the diagonal
  for (int j0 = 0; j0 < m; j0 += 4) {
    const int nj = m - j0 < 4 ? m - j0 : 4;
    for (int i0 = j0; i0 < m; i0 += 8) {
      const int ni = m - i0 < 8 ? m - i0 : 8;
      v4d a0 = {0, 0, 0, 0}, a1 = a0, a2 = a0, a3 = a0, b0 = a0, b1 = a0, b2 = a0, b3 = a0;
      const bool two = ni > 4;
      for (int l = 0; l < k; ++l) {
        const double* col = R + cols[l] * ldr;
        const double sc = kRoot ? scale[cols[l]] : scale[l];
        const double* bq = col + j0;
        const double c0 = bq[0] * sc, c1 = bq[1] * sc, c2 = bq[2] * sc, c3 = bq[3] * sc;
        v4d x;
        std::memcpy(&x, col + i0, sizeof(x));
        if (kRoot) x *= sc;
        fmaTile4(x, c0, c1, c2, c3, a0, a1, a2, a3);
        if (two) {
          v4d y;
          std::memcpy(&y, col + i0 + 4, sizeof(y));
          if (kRoot) y *= sc;
          fmaTile4(y, c0, c1, c2, c3, b0, b1, b2, b3);
        }
      }
      const v4d acc[4] = {a0, a1, a2, a3};
      const v4d acc2[4] = {b0, b1, b2, b3};
      addLowerTile8x4(acc, acc2, i0, j0, ni, nj, S, lds);
    }
  }
}
}  // namespace

LOCOQP_MULTIVERSION
void syrkColumnsScaledLowerAdd(int m, int k, const double* R, long ldr, const int* cols, const double* scale, double* S,
                               long lds) {
  syrkColumnsScaled<false>(m, k, R, ldr, cols, scale, S, lds);
}

LOCOQP_MULTIVERSION
void syrkColumnsRootScaledLowerAdd(int m, int k, const double* R, long ldr, const int* cols, const double* root_scale,
                                   double* S, long lds) {
  syrkColumnsScaled<true>(m, k, R, ldr, cols, root_scale, S, lds);
}

namespace {
template <bool kSet>
__attribute__((always_inline)) inline void syrkPackedSigned(int m, int kpos, int kneg, const double* X, long ldx, double* S,
                                                      long lds) {
  // 8 x 4 tiles while the eight rows are inside round_up(m, 8) (rows past it are not padding: with
  // ldx = round_up(m, 8) they are the next column's), then a 4 x 4 tile
  const int k = kpos + kneg;
  const int m8 = (m + 7) & ~7;
  const v4d zero = {0, 0, 0, 0};
  for (int j0 = 0; j0 < m; j0 += 4) {
    const int nj = m - j0 < 4 ? m - j0 : 4;
    const double* xj = X + j0;
    int i0 = j0;
    for (; i0 + 8 <= m8; i0 += 8) {
      const int ni = m - i0 < 8 ? m - i0 : 8;
      v4d a0 = zero, a1 = a0, a2 = a0, a3 = a0, b0 = a0, b1 = a0, b2 = a0, b3 = a0;
      const double* xi = X + i0;
      for (int l = 0; l < kpos; ++l) {
        const double* bq = xj + l * ldx;
        v4d x, y;
        std::memcpy(&x, xi + l * ldx, sizeof(x));
        std::memcpy(&y, xi + l * ldx + 4, sizeof(y));
        fmaTile4(x, bq[0], bq[1], bq[2], bq[3], a0, a1, a2, a3);
        fmaTile4(y, bq[0], bq[1], bq[2], bq[3], b0, b1, b2, b3);
      }
      for (int l = kpos; l < k; ++l) {
        const double* bq = xj + l * ldx;
        v4d x, y;
        std::memcpy(&x, xi + l * ldx, sizeof(x));
        std::memcpy(&y, xi + l * ldx + 4, sizeof(y));
        fmaTile4(x, -bq[0], -bq[1], -bq[2], -bq[3], a0, a1, a2, a3);
        fmaTile4(y, -bq[0], -bq[1], -bq[2], -bq[3], b0, b1, b2, b3);
      }
      const v4d acc[4] = {a0, a1, a2, a3};
      const v4d acc2[4] = {b0, b1, b2, b3};
      addLowerTile8x4<kSet>(acc, acc2, i0, j0, ni, nj, S, lds);
    }
    if (i0 < m) {
      v4d a0 = zero, a1 = a0, a2 = a0, a3 = a0;
      const double* xi = X + i0;
      for (int l = 0; l < kpos; ++l) {
        const double* bq = xj + l * ldx;
        v4d x;
        std::memcpy(&x, xi + l * ldx, sizeof(x));
        fmaTile4(x, bq[0], bq[1], bq[2], bq[3], a0, a1, a2, a3);
      }
      for (int l = kpos; l < k; ++l) {
        const double* bq = xj + l * ldx;
        v4d x;
        std::memcpy(&x, xi + l * ldx, sizeof(x));
        fmaTile4(x, -bq[0], -bq[1], -bq[2], -bq[3], a0, a1, a2, a3);
      }
      const v4d acc[4] = {a0, a1, a2, a3};
      const v4d acc2[4] = {zero, zero, zero, zero};
      addLowerTile8x4<kSet>(acc, acc2, i0, j0, m - i0, nj, S, lds);
    }
  }
}
}  // namespace

LOCOQP_MULTIVERSION
void syrkPackedSignedLowerAdd(int m, int kpos, int kneg, const double* X, long ldx, double* S, long lds) {
  syrkPackedSigned<false>(m, kpos, kneg, X, ldx, S, lds);
}

LOCOQP_MULTIVERSION
void syrkPackedSignedLowerSet(int m, int kpos, int kneg, const double* X, long ldx, double* S, long lds) {
  syrkPackedSigned<true>(m, kpos, kneg, X, ldx, S, lds);
}

// Left-looking by blocks of four columns: the contributions of all earlier columns to a block come
// from 8 x 4 (then 4 x 4) register tiles, each entry of the block loaded and stored once; inside the
// block, column by column (pivot test, square root, scaling). A rejected column is zeroed so that it
// drops out of the later sums, then compacted away at the end. A last block of fewer than four
// columns reads (unused) rows past m of the earlier columns: inside the storage (ld >= m).
LOCOQP_MULTIVERSION
int choleskyRejecting(int m, double* L, long ld, double tol, bool* kept) {
  for (int j0 = 0; j0 < m; j0 += 4) {
    const int nb = m - j0 < 4 ? m - j0 : 4;
    double sdiag[4];
    for (int q = 0; q < nb; ++q) sdiag[q] = L[(j0 + q) + (j0 + q) * ld];
    // 1. the block's columns minus the contributions of all earlier columns (c < j0), by register
    //    tiles of 8 (or 4) rows x 4 columns: C(i, q) -= sum_c L(i, c) L(j0 + q, c)
    if (j0 > 0) {  // (a last block of nb < 4 columns reads rows past it, unused and in storage)
      const double* bj = L + j0;  // row j0 of L: bj[c * ld + q]
      int i0 = j0;
      for (; i0 + 8 <= m; i0 += 8) {
        v4d a0 = {0, 0, 0, 0}, a1 = a0, a2 = a0, a3 = a0, b0 = a0, b1 = a0, b2 = a0, b3 = a0;
        for (int c = 0; c < j0; ++c) {
          const double* col = L + c * ld;
          v4d x, y;
          std::memcpy(&x, col + i0, sizeof(x));
          std::memcpy(&y, col + i0 + 4, sizeof(y));
          const double* f = bj + c * ld;
          fmaTile4(x, f[0], f[1], f[2], f[3], a0, a1, a2, a3);
          fmaTile4(y, f[0], f[1], f[2], f[3], b0, b1, b2, b3);
        }
        const v4d a[4] = {a0, a1, a2, a3}, b[4] = {b0, b1, b2, b3};
        for (int q = 0; q < nb; ++q) {
          double* s = L + (j0 + q) * ld + i0;
          if (i0 == j0) {  // diagonal tile: the lower part only
            for (int p = q; p < 4; ++p) s[p] -= a[q][p];
            v4d v;
            std::memcpy(&v, s + 4, sizeof(v));
            v -= b[q];
            std::memcpy(s + 4, &v, sizeof(v));
          } else {
            v4d u, v;
            std::memcpy(&u, s, sizeof(u));
            std::memcpy(&v, s + 4, sizeof(v));
            u -= a[q];
            v -= b[q];
            std::memcpy(s, &u, sizeof(u));
            std::memcpy(s + 4, &v, sizeof(v));
          }
        }
      }
      for (; i0 + 4 <= m; i0 += 4) {
        v4d a0 = {0, 0, 0, 0}, a1 = a0, a2 = a0, a3 = a0;
        for (int c = 0; c < j0; ++c) {
          const double* col = L + c * ld;
          v4d x;
          std::memcpy(&x, col + i0, sizeof(x));
          const double* f = bj + c * ld;
          fmaTile4(x, f[0], f[1], f[2], f[3], a0, a1, a2, a3);
        }
        const v4d a[4] = {a0, a1, a2, a3};
        for (int q = 0; q < nb; ++q) {
          double* s = L + (j0 + q) * ld + i0;
          if (i0 == j0) {
            for (int p = q; p < 4; ++p) s[p] -= a[q][p];
          } else {
            v4d u;
            std::memcpy(&u, s, sizeof(u));
            u -= a[q];
            std::memcpy(s, &u, sizeof(u));
          }
        }
      }
      for (; i0 < m; ++i0) {  // remaining rows (fewer than 4)
        const double* row = L + i0;
        double s0 = 0, s1 = 0, s2 = 0, s3 = 0;
        for (int c = 0; c < j0; ++c) {
          const double x = row[c * ld];
          const double* f = bj + c * ld;
          s0 += x * f[0];
          s1 += x * f[1];
          s2 += x * f[2];
          s3 += x * f[3];
        }
        const double sq[4] = {s0, s1, s2, s3};
        for (int q = 0; q < nb; ++q)
          if (i0 >= j0 + q) L[i0 + (j0 + q) * ld] -= sq[q];
      }
    }
    // 2. the block itself, column by column (earlier columns of the block, then pivot and scaling)
    for (int q = 0; q < nb; ++q) {
      const int j = j0 + q;
      double* cj = L + j * ld;
      // the block's earlier columns, in one pass (per entry in the same order as column by column)
      const double* c0 = L + j0 * ld;
      if (q == 1) {
        const double f0 = c0[j];
        for (int i = j; i < m; ++i) cj[i] -= c0[i] * f0;
      } else if (q == 2) {
        const double* c1 = c0 + ld;
        const double f0 = c0[j], f1 = c1[j];
        for (int i = j; i < m; ++i) {
          double v = cj[i];
          v -= c0[i] * f0;
          v -= c1[i] * f1;
          cj[i] = v;
        }
      } else if (q == 3) {
        const double* c1 = c0 + ld;
        const double* c2 = c1 + ld;
        const double f0 = c0[j], f1 = c1[j], f2 = c2[j];
        for (int i = j; i < m; ++i) {
          double v = cj[i];
          v -= c0[i] * f0;
          v -= c1[i] * f1;
          v -= c2[i] * f2;
          cj[i] = v;
        }
      }
      const double sjj = sdiag[q];
      const double piv = cj[j];
      if (sjj > 0.0 && piv > tol * sjj) {
        const double d = std::sqrt(piv);
        cj[j] = d;
        const double inv = 1.0 / d;
        for (int i = j + 1; i < m; ++i) cj[i] *= inv;
        kept[j] = true;
      } else {
        for (int i = j; i < m; ++i) cj[i] = 0.0;
        kept[j] = false;
      }
    }
  }
  int mk = 0;
  for (int j = 0; j < m; ++j) mk += kept[j];
  if (mk == m) return m;
  int cj = 0;
  for (int j = 0; j < m; ++j) {
    if (!kept[j]) continue;
    int ri = cj;
    for (int i = j; i < m; ++i) {
      if (!kept[i]) continue;
      L[ri + cj * ld] = L[i + j * ld];
      ++ri;
    }
    ++cj;
  }
  return mk;
}

namespace {
/// y(i0 .. i0 + 4 NV) = A(i0 .. i0 + 4 NV, :) x with the NV four-row vectors of y in registers across
/// all columns (per entry the same sums in the same order as a column-by-column pass over y).
template <int NV>
__attribute__((always_inline)) inline void gemvNRows(int i0, int n, const double* A, long lda, const double* x,
                                                     double* y, int last_lanes = 4) {
  v4d acc[NV];
  for (int v = 0; v < NV; ++v) acc[v] = v4d{0, 0, 0, 0};
  int j = 0;
  for (; j + 4 <= n; j += 4) {
    const double* a0 = A + j * lda + i0;
    const double* a1 = a0 + lda;
    const double* a2 = a1 + lda;
    const double* a3 = a2 + lda;
    const double x0 = x[j], x1 = x[j + 1], x2 = x[j + 2], x3 = x[j + 3];
    for (int v = 0; v < NV; ++v) {
      v4d u0, u1, u2, u3;
      std::memcpy(&u0, a0 + 4 * v, sizeof(v4d));
      std::memcpy(&u1, a1 + 4 * v, sizeof(v4d));
      std::memcpy(&u2, a2 + 4 * v, sizeof(v4d));
      std::memcpy(&u3, a3 + 4 * v, sizeof(v4d));
      acc[v] += u0 * x0 + u1 * x1 + u2 * x2 + u3 * x3;
    }
  }
  for (; j < n; ++j) {
    const double* a = A + j * lda + i0;
    const double xj = x[j];
    for (int v = 0; v < NV; ++v) {
      v4d u;
      std::memcpy(&u, a + 4 * v, sizeof(v4d));
      acc[v] += u * xj;
    }
  }
  for (int v = 0; v + 1 < NV; ++v) std::memcpy(y + i0 + 4 * v, &acc[v], sizeof(v4d));
  for (int p = 0; p < last_lanes; ++p) y[i0 + 4 * (NV - 1) + p] = acc[NV - 1][p];
}
}  // namespace

// Rows by blocks of 16 (the rest in one block of 4 to 16 rows), each block's y in registers over all
// columns (a pass over y per four columns was load/store bound). The last m % 4 rows: in the last
// block's last vector if the columns' storage holds four rows there (lda >= round_up(m, 4); the lanes
// past m are not stored), else one by one. Per entry of y the sums are the same, in the same order, as
// y(i) += (a0 x0 + a1 x1 + a2 x2 + a3 x3) four columns at a time, then the leftover columns one by one.
LOCOQP_MULTIVERSION
void gemvN(int m, int n, const double* A, long lda, const double* x, double* y) {
  const int m4 = m & ~3;
  const bool tail_vec = m > m4 && m4 + 4 <= lda;
  const int mv = tail_vec ? m4 + 4 : m4;  // rows done in vectors
  const int last = tail_vec ? m - m4 : 4;
  int i0 = 0;
  for (; i0 + 16 < mv; i0 += 16) gemvNRows<4>(i0, n, A, lda, x, y);
  switch ((mv - i0) / 4) {
    case 4: gemvNRows<4>(i0, n, A, lda, x, y, last); break;
    case 3: gemvNRows<3>(i0, n, A, lda, x, y, last); break;
    case 2: gemvNRows<2>(i0, n, A, lda, x, y, last); break;
    case 1: gemvNRows<1>(i0, n, A, lda, x, y, last); break;
    default: break;
  }
  for (int i = mv; i < m; ++i) {
    const double* a = A + i;
    double s = 0.0;
    int j = 0;
    for (; j + 4 <= n; j += 4)
      s += a[j * lda] * x[j] + a[(j + 1) * lda] * x[j + 1] + a[(j + 2) * lda] * x[j + 2] + a[(j + 3) * lda] * x[j + 3];
    for (; j < n; ++j) s += a[j * lda] * x[j];
    y[i] = s;
  }
}

namespace {
typedef long long v4l __attribute__((vector_size(32)));
/// {(s0[0] + s0[1]) + (s0[2] + s0[3]), ... for s1, s2, s3}: four horizontal sums, each in the order of
/// the scalar expression.
__attribute__((always_inline)) inline v4d hsum4(v4d s0, v4d s1, v4d s2, v4d s3) {
  const v4l even = {0, 4, 2, 6}, odd = {1, 5, 3, 7}, lo = {0, 1, 4, 5}, hi = {2, 3, 6, 7};
  const v4d h01 = __builtin_shuffle(s0, s1, even) + __builtin_shuffle(s0, s1, odd);  // s0 01, s1 01, s0 23, s1 23
  const v4d h23 = __builtin_shuffle(s2, s3, even) + __builtin_shuffle(s2, s3, odd);
  return __builtin_shuffle(h01, h23, lo) + __builtin_shuffle(h01, h23, hi);
}
}  // namespace

LOCOQP_MULTIVERSION
void gemvTAdd(int m, int n, const double* A, long lda, const double* x, double* y) {
  // Eight (then four) columns at a time: independent accumulator chains (one chain per column would
  // wait on the FMA latency), x loaded once per eight columns; the horizontal sums of four columns at
  // once by shuffles, the same sums in the same order as entry by entry.
  const int m4 = m & ~3;
  int j = 0;
  for (; j + 8 <= n; j += 8) {
    const double* a0 = A + j * lda;
    v4d s[8];
    for (int q = 0; q < 8; ++q) s[q] = v4d{0, 0, 0, 0};
    for (int i = 0; i < m4; i += 4) {
      v4d xv;
      std::memcpy(&xv, x + i, sizeof(xv));
      for (int q = 0; q < 8; ++q) {
        v4d v;
        std::memcpy(&v, a0 + q * lda + i, sizeof(v));
        s[q] += v * xv;
      }
    }
    const v4d h0 = hsum4(s[0], s[1], s[2], s[3]), h1 = hsum4(s[4], s[5], s[6], s[7]);
    double r[8] = {h0[0], h0[1], h0[2], h0[3], h1[0], h1[1], h1[2], h1[3]};
    for (int i = m4; i < m; ++i)
      for (int q = 0; q < 8; ++q) r[q] += a0[q * lda + i] * x[i];
    for (int q = 0; q < 8; ++q) y[j + q] += r[q];
  }
  for (; j + 4 <= n; j += 4) {
    const double* a0 = A + j * lda;
    const double* a1 = a0 + lda;
    const double* a2 = a1 + lda;
    const double* a3 = a2 + lda;
    v4d s0 = {0, 0, 0, 0}, s1 = s0, s2 = s0, s3 = s0;
    for (int i = 0; i < m4; i += 4) {
      v4d xv, v0, v1, v2, v3;
      std::memcpy(&xv, x + i, sizeof(xv));
      std::memcpy(&v0, a0 + i, sizeof(v0));
      std::memcpy(&v1, a1 + i, sizeof(v1));
      std::memcpy(&v2, a2 + i, sizeof(v2));
      std::memcpy(&v3, a3 + i, sizeof(v3));
      s0 += v0 * xv;
      s1 += v1 * xv;
      s2 += v2 * xv;
      s3 += v3 * xv;
    }
    const v4d h = hsum4(s0, s1, s2, s3);
    double r0 = h[0], r1 = h[1], r2 = h[2], r3 = h[3];
    for (int i = m4; i < m; ++i) {
      r0 += a0[i] * x[i];
      r1 += a1[i] * x[i];
      r2 += a2[i] * x[i];
      r3 += a3[i] * x[i];
    }
    y[j] += r0;
    y[j + 1] += r1;
    y[j + 2] += r2;
    y[j + 3] += r3;
  }
  for (; j < n; ++j) {
    const double* a = A + j * lda;
    v4d acc = {0, 0, 0, 0};
    for (int i = 0; i < m4; i += 4) {
      v4d av, xv;
      std::memcpy(&av, a + i, sizeof(av));
      std::memcpy(&xv, x + i, sizeof(xv));
      acc += av * xv;
    }
    double s = (acc[0] + acc[1]) + (acc[2] + acc[3]);
    for (int i = m4; i < m; ++i) s += a[i] * x[i];
    y[j] += s;
  }
}

LOCOQP_MULTIVERSION
bool allFinite(const double* x, long size) {
  constexpr double kMax = std::numeric_limits<double>::max();
  const v4l abs_mask = {0x7fffffffffffffffLL, 0x7fffffffffffffffLL, 0x7fffffffffffffffLL, 0x7fffffffffffffffLL};
  const v4d vmax = {kMax, kMax, kMax, kMax};
  v4l ok = {-1, -1, -1, -1};
  long i = 0;
  for (; i + 4 <= size; i += 4) {
    v4l v;
    std::memcpy(&v, x + i, sizeof(v));
    ok &= (v4d)(v & abs_mask) <= vmax;
  }
  bool all = (ok[0] & ok[1] & ok[2] & ok[3]) != 0;
  for (; i < size; ++i) all &= std::abs(x[i]) <= kMax;
  return all;
}

}  // namespace locoqp::detail
