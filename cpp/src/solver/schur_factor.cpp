#include "schur_factor.hpp"

#include "small_kernels.hpp"

#include <cmath>
#include <cstring>

namespace locoqp::detail {

void SchurFactor::reserve(int m_max) {
  L_.setZero(m_max > 0 ? m_max : 1, m_max > 0 ? m_max : 1);
  xs_.setZero(m_max > 0 ? m_max : 1);
  m_ = 0;
}

int SchurFactor::factorizeRejectingDependent(const double* S, int ld, int m, double tol, bool* kept) {
  // Up-looking Cholesky: row k of L from row k of S and the rows kept so far.
  int mk = 0;
  const int ldl = static_cast<int>(L_.rows());
  double* L = L_.data();
  for (int k = 0; k < m; ++k) {
    // gather S(k, kept rows) into L row mk, then forward-substitute
    int c = 0;
    for (int j = 0; j < k; ++j) {
      if (!kept[j]) continue;
      // S lower triangle: S(k, j) with k > j
      L[mk + c * ldl] = S[k + j * ld];
      ++c;
    }
    double skk = S[k + k * ld];
    double sum = skk;
    for (int j = 0; j < mk; ++j) {
      double v = L[mk + j * ldl];
      for (int i = 0; i < j; ++i) v -= L[mk + i * ldl] * L[j + i * ldl];
      v /= L[j + j * ldl];
      L[mk + j * ldl] = v;
      sum -= v * v;
    }
    if (sum > tol * skk && skk > 0.0) {
      L[mk + mk * ldl] = std::sqrt(sum);
      kept[k] = true;
      ++mk;
    } else {
      kept[k] = false;
    }
  }
  m_ = mk;
  return mk;
}

int SchurFactor::factorizeInPlace(int m, double tol, bool* kept) {
  m_ = choleskyRejecting(m, L_.data(), L_.rows(), tol, kept);
  return m_;
}

LOCOQP_HOT
void SchurFactor::append(const double* l, double pivot_sq) {
  for (int j = 0; j < m_; ++j) L_(m_, j) = l[j];
  L_(m_, m_) = std::sqrt(pivot_sq);
  ++m_;
}

LOCOQP_HOT
void SchurFactor::remove(int k) {
  // Rows k+1.. move up one, columns k+1.. move left one; the removed column's lower part v then
  // enters the trailing factor as a rank-one update: L22 L22' + v v'.
  const int m = m_;
  // Shift: new(i, j) = old(i', j') with i' = i + (i >= k), j' = j + (j >= k). The removed column's
  // lower part is kept in the strictly upper (unused) part of the last column meanwhile.
  const int t = m - 1 - k;  // length of the trailing part
  double* tmp = L_.col(m - 1).data();  // L_(0..t-1, m-1) is strictly above the diagonal for t-1 < m-1
  // L_(i, m-1) for i < m-1 lies above the diagonal: unused storage. t <= m-1.
  for (int i = 0; i < t; ++i) tmp[i] = L_(k + 1 + i, k);
  for (int j = k; j < m - 1; ++j)
    for (int i = j; i < m - 1; ++i) L_(i, j) = L_(i + 1, j + (j >= k ? 1 : 0));
  for (int j = 0; j < k; ++j)
    for (int i = k; i < m - 1; ++i) L_(i, j) = L_(i + 1, j);
  // rank-one update of the trailing t x t block at (k, k) with tmp
  for (int c = 0; c < t; ++c) {
    const int kk = k + c;
    const double lkk = L_(kk, kk);
    const double x = tmp[c];
    const double r = std::sqrt(lkk * lkk + x * x);
    const double cs = r / lkk, sn = x / lkk, inv_cs = lkk / r;
    L_(kk, kk) = r;
    double* col = L_.col(kk).data() + k;
    for (int i = c + 1; i < t; ++i) {
      col[i] = (col[i] + sn * tmp[i]) * inv_cs;
      tmp[i] = cs * tmp[i] - sn * col[i];
    }
  }
  --m_;
}

LOCOQP_HOT
void SchurFactor::update(double* v) {
  for (int k = 0; k < m_; ++k) {
    const double lkk = L_(k, k);
    const double r = std::sqrt(lkk * lkk + v[k] * v[k]);
    const double c = r / lkk, s = v[k] / lkk, inv_c = lkk / r;
    L_(k, k) = r;
    double* col = L_.col(k).data();
    for (int i = k + 1; i < m_; ++i) {
      col[i] = (col[i] + s * v[i]) * inv_c;
      v[i] = c * v[i] - s * col[i];
    }
  }
}

LOCOQP_HOT
bool SchurFactor::downdate(double* v, double tol, double* scratch) {
  // Check feasibility first on a copy (the factor must stay untouched on failure).
  // Standard: L L' - v v' is PD iff ||L^-1 v|| < 1.
  for (int i = 0; i < m_; ++i) scratch[i] = v[i];
  forward(scratch);
  double ss = 0.0;
  for (int i = 0; i < m_; ++i) ss += scratch[i] * scratch[i];
  if (!(1.0 - ss > tol)) return false;
  // LINPACK-style downdate via p = L^-1 v (scratch): hyperbolic-free algorithm (Gill, Golub, Murray, Saunders 1974).
  const double* p = scratch;
  double alpha = std::sqrt(1.0 - ss);
  // Generate rotations from the bottom up, then apply them to L's columns.
  // Store cosines and sines in v (reuse) : c_i, s_i.
  double* cs = v;  // length m_ (overwrites v)
  // sines in place in scratch? p is needed while generating: generate in reverse order, use p[i] before overwrite.
  // We keep sines in an extra pass: s_i stored in the strictly upper part of L's last column is unsafe; recompute instead.
  // Two-pass: pass 1 computes (c_i, s_i) into (cs[i], scratch[i]).
  for (int i = m_ - 1; i >= 0; --i) {
    const double a = alpha, b = p[i];
    const double r = std::sqrt(a * a + b * b);
    cs[i] = a / r;
    scratch[i] = b / r;  // p[i] no longer needed after this
    alpha = r;
  }
  // Pass 2 (LINPACK dchdd with R = L'): row j of L, columns j down to 0, with x_j carried along
  // the row. Run column by column (i from the last down to 0, all rows j >= i at once: contiguous
  // and vectorizable), the carries x_j in xs.
  double* xs = xs_.data();
  for (int j = 0; j < m_; ++j) xs[j] = 0.0;
  for (int i = m_ - 1; i >= 0; --i) {
    const double c = cs[i], s = scratch[i];
    double* col = L_.col(i).data();
    for (int j = i; j < m_; ++j) {
      const double lji = col[j];
      const double x = xs[j];
      xs[j] = c * x + s * lji;
      col[j] = c * lji - s * x;
    }
  }
  return true;
}

// Both triangular solves go by blocks of four columns: the 4 x 4 diagonal block solved entry by
// entry, the rest of the vector updated with all four columns at once (independent FMA chains, x
// loaded and stored once per block instead of once per column).
LOCOQP_HOT
void SchurFactor::forward(double* x) const {
  const int ld = static_cast<int>(L_.rows());
  const double* L = L_.data();
  const int m = m_;
  int j0 = 0;
  for (; j0 + 4 <= m; j0 += 4) {
    const double* c0 = L + j0 * ld;
    const double* c1 = c0 + ld;
    const double* c2 = c1 + ld;
    const double* c3 = c2 + ld;
    const double x0 = x[j0] * (1.0 / c0[j0]);
    const double x1 = (x[j0 + 1] - c0[j0 + 1] * x0) * (1.0 / c1[j0 + 1]);
    const double x2 = (x[j0 + 2] - c0[j0 + 2] * x0 - c1[j0 + 2] * x1) * (1.0 / c2[j0 + 2]);
    const double x3 = (x[j0 + 3] - c0[j0 + 3] * x0 - c1[j0 + 3] * x1 - c2[j0 + 3] * x2) * (1.0 / c3[j0 + 3]);
    x[j0] = x0;
    x[j0 + 1] = x1;
    x[j0 + 2] = x2;
    x[j0 + 3] = x3;
    for (int i = j0 + 4; i < m; ++i) x[i] -= (c0[i] * x0 + c1[i] * x1) + (c2[i] * x2 + c3[i] * x3);
  }
  for (int j = j0; j < m; ++j) {
    const double xj = x[j] * (1.0 / L[j + j * ld]);  // the reciprocal does not wait on x
    x[j] = xj;
    const double* col = L + j * ld;
    for (int i = j + 1; i < m; ++i) x[i] -= xj * col[i];
  }
}

LOCOQP_HOT
void SchurFactor::backward(double* x) const {
  const int ld = static_cast<int>(L_.rows());
  const double* L = L_.data();
  const int m = m_;
  // the trailing m % 4 entries column by column, then blocks of four from the end
  const int mb = m & ~3;
  for (int j = m - 1; j >= mb; --j) {
    const double* col = L + j * ld;
    double s = 0.0;
    for (int i = j + 1; i < m; ++i) s += col[i] * x[i];
    x[j] = (x[j] - s) * (1.0 / col[j]);
  }
  for (int j0 = mb - 4; j0 >= 0; j0 -= 4) {
    const double* c0 = L + j0 * ld;
    const double* c1 = c0 + ld;
    const double* c2 = c1 + ld;
    const double* c3 = c2 + ld;
    double s0 = 0.0, s1 = 0.0, s2 = 0.0, s3 = 0.0;
    for (int i = j0 + 4; i < m; ++i) {
      const double xi = x[i];
      s0 += c0[i] * xi;
      s1 += c1[i] * xi;
      s2 += c2[i] * xi;
      s3 += c3[i] * xi;
    }
    const double x3 = (x[j0 + 3] - s3) * (1.0 / c3[j0 + 3]);
    const double x2 = (x[j0 + 2] - s2 - c2[j0 + 3] * x3) * (1.0 / c2[j0 + 2]);
    const double x1 = (x[j0 + 1] - s1 - c1[j0 + 2] * x2 - c1[j0 + 3] * x3) * (1.0 / c1[j0 + 1]);
    const double x0 = (x[j0] - s0 - c0[j0 + 1] * x1 - c0[j0 + 2] * x2 - c0[j0 + 3] * x3) * (1.0 / c0[j0]);
    x[j0] = x0;
    x[j0 + 1] = x1;
    x[j0 + 2] = x2;
    x[j0 + 3] = x3;
  }
}

double SchurFactor::minPivot() const {
  double v = INFINITY;
  for (int i = 0; i < m_; ++i) v = std::fmin(v, L_(i, i));
  return v;
}
double SchurFactor::maxPivot() const {
  double v = 0.0;
  for (int i = 0; i < m_; ++i) v = std::fmax(v, L_(i, i));
  return v;
}

}  // namespace locoqp::detail
