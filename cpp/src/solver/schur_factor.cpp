#include "schur_factor.hpp"

#include "small_kernels.hpp"

#include <cmath>
#include <cstring>

namespace locoqp::detail {

void SchurFactor::reserve(int m_max) {
  L_.setZero(m_max > 0 ? m_max : 1, m_max > 0 ? m_max : 1);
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
    const double cs = r / lkk, sn = x / lkk;
    L_(kk, kk) = r;
    for (int i = c + 1; i < t; ++i) {
      const int ii = k + i;
      L_(ii, kk) = (L_(ii, kk) + sn * tmp[i]) / cs;
      tmp[i] = cs * tmp[i] - sn * L_(ii, kk);
    }
  }
  --m_;
}

LOCOQP_HOT
void SchurFactor::update(double* v) {
  for (int k = 0; k < m_; ++k) {
    const double lkk = L_(k, k);
    const double r = std::sqrt(lkk * lkk + v[k] * v[k]);
    const double c = r / lkk, s = v[k] / lkk;
    L_(k, k) = r;
    double* col = L_.col(k).data();
    for (int i = k + 1; i < m_; ++i) {
      col[i] = (col[i] + s * v[i]) / c;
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
  // Pass 2 (LINPACK dchdd with R = L'): row j of L, columns j down to 0.
  for (int j = 0; j < m_; ++j) {
    double x = 0.0;
    for (int i = j; i >= 0; --i) {
      const double lji = L_(j, i);
      const double nx = cs[i] * x + scratch[i] * lji;
      L_(j, i) = cs[i] * lji - scratch[i] * x;
      x = nx;
    }
  }
  return true;
}

LOCOQP_HOT
void SchurFactor::forward(double* x) const {
  const int ld = static_cast<int>(L_.rows());
  const double* L = L_.data();
  for (int j = 0; j < m_; ++j) {
    const double xj = x[j] / L[j + j * ld];
    x[j] = xj;
    const double* col = L + j * ld;
    for (int i = j + 1; i < m_; ++i) x[i] -= xj * col[i];
  }
}

LOCOQP_HOT
void SchurFactor::backward(double* x) const {
  typedef double v4 __attribute__((vector_size(32)));
  const int ld = static_cast<int>(L_.rows());
  const double* L = L_.data();
  for (int j = m_ - 1; j >= 0; --j) {
    const double* col = L + j * ld;
    v4 acc = {0, 0, 0, 0};
    int i = j + 1;
    for (; i + 4 <= m_; i += 4) {
      v4 a, b;
      std::memcpy(&a, col + i, sizeof(a));
      std::memcpy(&b, x + i, sizeof(b));
      acc += a * b;
    }
    double s = (acc[0] + acc[1]) + (acc[2] + acc[3]);
    for (; i < m_; ++i) s += col[i] * x[i];
    x[j] = (x[j] - s) / col[j];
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
