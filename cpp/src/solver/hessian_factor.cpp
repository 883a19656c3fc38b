#include "hessian_factor.hpp"

#include "small_kernels.hpp"

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <cstring>
#include <limits>
#include <stdexcept>
#include <string>

#include "profile.hpp"

#ifdef __SSE2__
#include <emmintrin.h>
#endif

namespace locoqp::detail {

using Kind = BlockDiagonalHessian::BlockKind;

void HessianFactor::reserve(int n_max, int m_max) {
  n_max_ = n_max;
  m_max = m_max > 0 ? m_max : 1;
  X_.setZero(m_max + 8, n_max + kMaxLowRank);   // +8: padding rows for the kernels
  Xc_.setZero(m_max + 4, n_max);
  T_.setZero(m_max + 4, m_max + 4);
  Z_.setZero(m_max + 4, kMaxLowRank);
  sup_idx_.setZero(m_max);
  sup_.setConstant(m_max, false);
  col_nnz_.setZero(n_max);
  free_cols_.setZero(n_max);
  d_.setOnes(n_max);  // valid values with their inverses (see updateDiagonal)
  inv_d_.setOnes(n_max);
  inv_d_free_.setOnes(n_max);  // all free
  sqrt_inv_d_.setOnes(n_max);
  vbuf_.setZero(static_cast<Eigen::Index>(kMaxLowRank) * n_max);
  lbuf_.setZero(static_cast<Eigen::Index>(n_max) * n_max);
  ibuf_.setZero(n_max);
  block_of_.setZero(n_max);
  tmp_.setZero(n_max);
  tmp2_.setZero(n_max);
  free_.setConstant(n_max, true);
  block_store_.reset(new Block[n_max > 0 ? n_max : 1]);
  blocks_ = block_store_.get();
  n_ = 0;
  nb_ = 0;
}

namespace {
[[noreturn]] void badBlock(int i, const std::string& what) {
  throw std::invalid_argument("W block " + std::to_string(i) + " " + what);
}
}  // namespace

namespace {
typedef double v4 __attribute__((vector_size(32)));
typedef long long v4l __attribute__((vector_size(32)));

}  // namespace

namespace {
// y = w != 0 ? x w : 0 (w: the masked inverse diagonal; a fixed variable's y is exactly +0 whatever
// its x), four at a time without branches
__attribute__((always_inline)) inline void maskedScale(int n, const double* x, const double* w, double* y) {
  int j = 0;
  for (; j + 4 <= n; j += 4) {
    v4 xv, wv;
    std::memcpy(&xv, x + j, sizeof(xv));
    std::memcpy(&wv, w + j, sizeof(wv));
    const v4 p = xv * wv;
    const v4l pm = (v4l)p & (wv != 0.0);
    std::memcpy(y + j, &pm, sizeof(pm));
  }
  for (; j < n; ++j) y[j] = w[j] != 0.0 ? x[j] * w[j] : 0.0;
}
}  // namespace

namespace {
// s = V x for a rank-2 V stored column by column (V[2 j], V[2 j + 1]): two interleaved sums per row
// (short FMA chains), the even and odd columns summed apart and added at the end.
__attribute__((always_inline)) inline void rank2Times(const double* V, const double* x, int size, double s[2]) {
  double s0a = 0.0, s0b = 0.0, s1a = 0.0, s1b = 0.0;
  int jl = 0;
  for (; jl + 2 <= size; jl += 2) {
    s0a += V[2 * jl] * x[jl];
    s1a += V[2 * jl + 1] * x[jl];
    s0b += V[2 * jl + 2] * x[jl + 1];
    s1b += V[2 * jl + 3] * x[jl + 1];
  }
  if (jl < size) {
    s0a += V[2 * jl] * x[jl];
    s1a += V[2 * jl + 1] * x[jl];
  }
  s[0] = s0a + s0b;
  s[1] = s1a + s1b;
}
}  // namespace

// d_, inv_d_, sqrt_inv_d_ hold, at every index, a validated d and its inverses (ones after reserve),
// so that a block whose values are bitwise unchanged needs neither the check nor the divisions.
// Otherwise one branch-free pass checks every entry (finite and positive: 0 < v <= DBL_MAX, false
// for NaN) and only a failed check looks for the first bad entry; nothing is stored before.
__attribute__((always_inline)) inline int HessianFactor::updateDiagonal(int off, int size, const double* v) {
  double* dst = d_.data() + off;
  if (std::memcmp(dst, v, sizeof(double) * static_cast<std::size_t>(size)) == 0) return -1;
  constexpr double kMax = std::numeric_limits<double>::max();
  bool ok = true;
  for (int j = 0; j < size; ++j) ok &= (v[j] > 0.0) & (v[j] <= kMax);
  if (!ok) {
    for (int j = 0; j < size; ++j)
      if (!(v[j] > 0.0) || !(v[j] <= kMax)) return j;
  }
  double* inv = inv_d_.data() + off;
  double* sinv = sqrt_inv_d_.data() + off;
  double* minv = inv_d_free_.data() + off;
  const bool* fr = free_.data() + off;
  int j = 0;
#ifdef __SSE2__
  const __m128d one = _mm_set1_pd(1.0);
  for (; j + 2 <= size; j += 2) {  // (std::sqrt does not vectorize under -fmath-errno)
    const __m128d x = _mm_loadu_pd(v + j);
    _mm_storeu_pd(dst + j, x);
    _mm_storeu_pd(inv + j, _mm_div_pd(one, x));
    _mm_storeu_pd(sinv + j, _mm_div_pd(one, _mm_sqrt_pd(x)));
  }
#endif
  for (; j < size; ++j) {
    dst[j] = v[j];
    inv[j] = 1.0 / v[j];
    sinv[j] = 1.0 / std::sqrt(v[j]);
  }
  for (j = 0; j < size; ++j) minv[j] = fr[j] ? inv[j] : 0.0;
  return -1;
}

namespace {
std::string sci(double v) {
  char buf[32];
  std::snprintf(buf, sizeof(buf), "%.3g", v);
  return buf;
}
}  // namespace

void HessianFactor::checkRelativeDiagonal(int bi, int size, const double* d) const {
  double dmin = d[0];
  for (int j = 1; j < size; ++j) dmin = std::min(dmin, d[j]);
  if (!(dmin > pd_floor_)) {
    int j = 0;
    while (d[j] != dmin) ++j;
    badBlock(bi, "is not positive definite relative to its size: entry " + std::to_string(j) + " is " + sci(dmin) +
                     ", at or below " + sci(kPdRelativeTolerance) + " * max_j W_jj = " + sci(pd_floor_) +
                     " (W is singular to working precision)");
  }
}

LOCOQP_HOT
void HessianFactor::prepare(const BlockDiagonalHessian& W) {
  n_ = W.size();
  nb_ = W.numBlocks();
  if (n_ > n_max_) throw std::invalid_argument("W has " + std::to_string(n_) + " variables, above the capacity " + std::to_string(n_max_));
  double* vptr = vbuf_.data();
  double* lptr = lbuf_.data();
  int* iptr = ibuf_.data();
  // the size of W: the largest diagonal entry (a non-finite one is reported by the block checks below)
  double wmax = 0.0;
  for (int bi = 0; bi < nb_; ++bi) {
    const int size = W.blockSize(bi);
    if (W.kind(bi) == Kind::Dense) {
      const double* Wd = W.dense(bi).data();
      for (int j = 0; j < size; ++j) wmax = std::max(wmax, Wd[j + j * size]);
    } else {
      const double* d = W.diagonal(bi).data();
      for (int j = 0; j < size; ++j) wmax = std::max(wmax, d[j]);
    }
  }
  pd_floor_ = kPdRelativeTolerance * wmax;
  for (int bi = 0; bi < nb_; ++bi) {
    Block& b = blocks_[bi];
    b.kind = W.kind(bi);
    b.off = W.blockOffset(bi);
    b.size = W.blockSize(bi);
    b.rank = W.blockRank(bi);
    for (int j = b.off; j < b.off + b.size; ++j) block_of_[j] = bi;
    switch (b.kind) {
      case Kind::Diagonal: {
        const double* d = W.diagonal(bi).data();
        const int bad = updateDiagonal(b.off, b.size, d);
        if (bad >= 0)
          badBlock(bi, "(diagonal): entry " + std::to_string(bad) + " is " + std::to_string(d[bad]) +
                           ", expected a finite positive number");
        checkRelativeDiagonal(bi, b.size, d);
        break;
      }
      case Kind::LowRankPlusDiagonal: {
        const int k = b.rank;
        if (k > kMaxLowRank)
          badBlock(bi, "has rank " + std::to_string(k) + ", above the supported " + std::to_string(kMaxLowRank));
        const double* d = W.diagonal(bi).data();
        const int bad = updateDiagonal(b.off, b.size, d);
        if (bad >= 0)
          badBlock(bi, "(low rank + diagonal): d[" + std::to_string(bad) + "] is " + std::to_string(d[bad]) +
                           ", expected a finite positive number");
        checkRelativeDiagonal(bi, b.size, d);
        const double* U = W.lowRankU(bi).data();  // k x size, col-major
        const double* Q = W.lowRankQ(bi).data();  // k x k
        if (!allFinite(U, k * b.size)) badBlock(bi, "(low rank + diagonal): U has non-finite entries");
        if (!allFinite(Q, k * k)) badBlock(bi, "(low rank + diagonal): Q has non-finite entries");
        // Q = L L' by a pivoted Cholesky factorization (Q is PSD, possibly singular), V = L' U
        // (plain loops on k x k arrays: Eigen's dynamic-size expressions cost more than the work)
        double Qs[kMaxLowRank * kMaxLowRank], Lq[kMaxLowRank * kMaxLowRank];  // col-major, ld = k
        double qscale = 0.0;
        for (int c = 0; c < k; ++c)
          for (int r = 0; r < k; ++r) {
            const double q = 0.5 * (Q[r + c * k] + Q[c + r * k]);
            Qs[r + c * k] = q;
            Lq[r + c * k] = 0.0;  // rows: pivot order, columns: factor index
            qscale = std::max(qscale, std::abs(q));
          }
        const double qtol = 1e-12 * qscale;
        int perm[kMaxLowRank];
        for (int c = 0; c < k; ++c) perm[c] = c;
        int rank = 0;
        for (; rank < k; ++rank) {
          int p = rank;
          for (int c = rank + 1; c < k; ++c)
            if (Qs[perm[c] * (k + 1)] > Qs[perm[p] * (k + 1)]) p = c;
          std::swap(perm[rank], perm[p]);
          const double piv = Qs[perm[rank] * (k + 1)];
          if (piv <= qtol) break;
          const double l = std::sqrt(piv);
          for (int c = rank; c < k; ++c) Lq[perm[c] + rank * k] = Qs[perm[c] + perm[rank] * k] / l;
          for (int c = rank + 1; c < k; ++c)
            for (int r = rank + 1; r < k; ++r) Qs[perm[r] + perm[c] * k] -= Lq[perm[r] + rank * k] * Lq[perm[c] + rank * k];
        }
        // the rest of the Schur complement must vanish (else Q is indefinite)
        for (int c = rank; c < k; ++c)
          for (int r = rank; r < k; ++r)
            if (std::abs(Qs[perm[r] + perm[c] * k]) > 1e-9 * qscale + 1e-300)
              badBlock(bi, "(low rank + diagonal): Q is not positive semidefinite");
        b.V = vptr;
        vptr += static_cast<Eigen::Index>(k) * b.size;
        // V(:, j) = Lq' U(:, j); rows >= rank are zero
        if (k == 2) {  // rank 2 (specialised: the common case)
          const double l00 = Lq[0], l10 = Lq[1], l01 = Lq[2], l11 = Lq[3];
          for (int j = 0; j < 2 * b.size; j += 2) {
            b.V[j] = l00 * U[j] + l10 * U[j + 1];
            b.V[j + 1] = l01 * U[j] + l11 * U[j + 1];
          }
        } else {
          for (int j = 0; j < b.size; ++j) {
            const double* u = U + j * k;
            double* v = b.V + j * k;
            for (int r = 0; r < k; ++r) {
              double a = 0.0;
              for (int c = 0; c < k; ++c) a += Lq[c + r * k] * u[c];
              v[r] = a;
            }
          }
        }
        b.M.setIdentity(k, k);  // factored by setFree / refactorLowRank
        break;
      }
      case Kind::Dense: {
        b.Wd = W.dense(bi).data();
        b.Ld = lptr;
        lptr += static_cast<Eigen::Index>(b.size) * b.size;
        b.free_idx = iptr;
        iptr += b.size;
        b.nfree = 0;  // factored by setFree
        break;
      }
    }
  }
}

LOCOQP_HOT
void HessianFactor::refactorLowRank(Block& b) const {
  const int k = b.rank;
  b.M.setIdentity(k, k);
  const double* w = inv_d_free_.data() + b.off;  // 0 for the fixed variables: their terms add +0
  if (k == 2) {  // rank 2: the three sums in registers
    double m00 = 1.0, m10 = 0.0, m11 = 1.0;
    for (int jl = 0; jl < b.size; ++jl) {
      const double v0 = b.V[2 * jl], v1 = b.V[2 * jl + 1], id = w[jl];
      m00 += v0 * v0 * id;
      m10 += v1 * v0 * id;
      m11 += v1 * v1 * id;
    }
    b.M(0, 0) = m00;
    b.M(1, 0) = m10;
    b.M(1, 1) = m11;
  } else {
    for (int jl = 0; jl < b.size; ++jl) {
      const double* v = b.V + jl * k;
      const double id = w[jl];
      for (int c = 0; c < k; ++c)
        for (int r = c; r < k; ++r) b.M(r, c) += v[r] * v[c] * id;
    }
  }
  // Cholesky of M (SPD: I + PSD)
  b.LM.setZero(k, k);
  for (int c = 0; c < k; ++c) {
    double s = b.M(c, c);
    for (int i = 0; i < c; ++i) s -= b.LM(c, i) * b.LM(c, i);
    const double lcc = std::sqrt(s);
    b.LM(c, c) = lcc;
    for (int r = c + 1; r < k; ++r) {
      double t = b.M(r, c);
      for (int i = 0; i < c; ++i) t -= b.LM(r, i) * b.LM(c, i);
      b.LM(r, c) = t / lcc;
    }
  }
}

void HessianFactor::refactorDense(Block& b, int block_index) const {
  int nf = 0;
  for (int jl = 0; jl < b.size; ++jl)
    if (free_[b.off + jl]) b.free_idx[nf++] = jl;
  b.nfree = nf;
  const int ld = b.size;
  // Cholesky of W[F, F] (lower triangle of the Hessian block), column by column
  for (int c = 0; c < nf; ++c) {
    const int jc = b.free_idx[c];
    double s = b.Wd[jc + jc * ld];
    for (int i = 0; i < c; ++i) s -= b.Ld[c + i * ld] * b.Ld[c + i * ld];
    if (!(s > 0.0) || !std::isfinite(s))
      badBlock(block_index, "(dense) is not positive definite (or not finite): Cholesky pivot " + std::to_string(c) + " is " +
                                std::to_string(s));
    if (!(s > pd_floor_))
      badBlock(block_index, "(dense) is not positive definite relative to its size: Cholesky pivot " + std::to_string(c) +
                                " is " + sci(s) + ", at or below " + sci(kPdRelativeTolerance) + " * max_j W_jj = " +
                                sci(pd_floor_) + " (W is singular to working precision)");
    const double lcc = std::sqrt(s);
    b.Ld[c + c * ld] = lcc;
    for (int r = c + 1; r < nf; ++r) {
      const int jr = b.free_idx[r];
      double t = b.Wd[(jr > jc ? jr : jc) + (jr > jc ? jc : jr) * ld];  // lower triangle
      for (int i = 0; i < c; ++i) t -= b.Ld[r + i * ld] * b.Ld[c + i * ld];
      b.Ld[r + c * ld] = t / lcc;
    }
  }
  b.dirty = false;
}

void HessianFactor::lowRankSolveM(const Block& b, double* s) const {
  const int k = b.rank;
  for (int c = 0; c < k; ++c) {
    double v = s[c];
    for (int i = 0; i < c; ++i) v -= b.LM(c, i) * s[i];
    s[c] = v / b.LM(c, c);
  }
  for (int c = k - 1; c >= 0; --c) {
    double v = s[c];
    for (int i = c + 1; i < k; ++i) v -= b.LM(i, c) * s[i];
    s[c] = v / b.LM(c, c);
  }
}

LOCOQP_HOT
void HessianFactor::applyInverse(const double* x, double* y) const {
  const double* minv = inv_d_free_.data();  // 1 / d_j, 0 for the fixed variables: no branches
  for (int bi = 0; bi < nb_; ++bi) {
    const Block& b = blocks_[bi];
    switch (b.kind) {
      case Kind::Diagonal:
        maskedScale(b.size, x + b.off, minv + b.off, y + b.off);
        break;
      case Kind::LowRankPlusDiagonal: {
        const int k = b.rank;
        if (k == 2) {  // rank 2: two interleaved sums per row of V (short FMA chains)
          const double* V = b.V;
          const int off = b.off;
          double* yb = y + off;
          const double* wb = minv + off;
          maskedScale(b.size, x + off, wb, yb);
          double s2[2];
          rank2Times(V, yb, b.size, s2);
          lowRankSolveM(b, s2);
          // y = w != 0 ? y - (V0 s0 + V1 s1) w : 0, four at a time (V's two rows interleaved)
          const v4 s0 = {s2[0], s2[0], s2[0], s2[0]}, s1 = {s2[1], s2[1], s2[1], s2[1]};
          int jl = 0;
          for (; jl + 4 <= b.size; jl += 4) {
            v4 va, vb, yv, wv;
            std::memcpy(&va, V + 2 * jl, sizeof(va));
            std::memcpy(&vb, V + 2 * jl + 4, sizeof(vb));
            std::memcpy(&yv, yb + jl, sizeof(yv));
            std::memcpy(&wv, wb + jl, sizeof(wv));
            const v4 v0 = __builtin_shuffle(va, vb, v4l{0, 2, 4, 6});
            const v4 v1 = __builtin_shuffle(va, vb, v4l{1, 3, 5, 7});
            const v4 a = v0 * s0 + v1 * s1;
            const v4 r = yv - a * wv;
            const v4l rm = (v4l)r & (wv != 0.0);
            std::memcpy(yb + jl, &rm, sizeof(rm));
          }
          for (; jl < b.size; ++jl) {
            const double a = V[2 * jl] * s2[0] + V[2 * jl + 1] * s2[1];
            const double w = wb[jl];
            yb[jl] = w != 0.0 ? yb[jl] - a * w : 0.0;
          }
          break;
        }
        double s[kMaxLowRank];
        for (int c = 0; c < k; ++c) s[c] = 0.0;
        for (int jl = 0; jl < b.size; ++jl) {
          const int j = b.off + jl;
          const double w = minv[j];
          const double t = w != 0.0 ? x[j] * w : 0.0;
          y[j] = t;
          const double* v = b.V + jl * k;
          for (int c = 0; c < k; ++c) s[c] += v[c] * t;
        }
        lowRankSolveM(b, s);
        for (int jl = 0; jl < b.size; ++jl) {
          const int j = b.off + jl;
          const double w = minv[j];
          if (w == 0.0) continue;
          const double* v = b.V + jl * k;
          double a = 0.0;
          for (int c = 0; c < k; ++c) a += v[c] * s[c];
          y[j] -= a * w;
        }
        break;
      }
      case Kind::Dense: {
        const int nf = b.nfree, ld = b.size;
        double* t = tmp_.data();
        for (int c = 0; c < nf; ++c) t[c] = x[b.off + b.free_idx[c]];
        for (int c = 0; c < nf; ++c) {  // forward L
          const double v = t[c] / b.Ld[c + c * ld];
          t[c] = v;
          for (int r = c + 1; r < nf; ++r) t[r] -= b.Ld[r + c * ld] * v;
        }
        for (int c = nf - 1; c >= 0; --c) {  // backward L'
          double v = t[c];
          for (int r = c + 1; r < nf; ++r) v -= b.Ld[r + c * ld] * t[r];
          t[c] = v / b.Ld[c + c * ld];
        }
        for (int j = b.off; j < b.off + b.size; ++j) y[j] = 0.0;
        for (int c = 0; c < nf; ++c) y[b.off + b.free_idx[c]] = t[c];
        break;
      }
    }
  }
}

LOCOQP_HOT
void HessianFactor::inverseColumn(int j, double* y, int* begin, int* end) const {
  const Block& b = blocks_[block_of_[j]];
  *begin = b.off;
  *end = b.off + b.size;
  switch (b.kind) {
    case Kind::Diagonal:
      for (int i = b.off; i < b.off + b.size; ++i) y[i] = 0.0;
      y[j] = inv_d_[j];
      *begin = j;  // the only nonzero
      *end = j + 1;
      break;
    case Kind::LowRankPlusDiagonal: {
      const int k = b.rank;
      const int jl = j - b.off;
      double s[kMaxLowRank];
      const double* vj = b.V + jl * k;
      for (int c = 0; c < k; ++c) s[c] = vj[c] * inv_d_[j];
      lowRankSolveM(b, s);
      const double* minv = inv_d_free_.data();  // 1 / d_i, 0 for the fixed variables
      if (k == 2) {
        for (int il = 0; il < b.size; ++il) {
          const int i = b.off + il;
          const double w = minv[i];
          const double a = b.V[2 * il] * s[0] + b.V[2 * il + 1] * s[1];
          y[i] = w != 0.0 ? -a * w : 0.0;
        }
      } else {
        for (int il = 0; il < b.size; ++il) {
          const int i = b.off + il;
          const double w = minv[i];
          const double* v = b.V + il * k;
          double a = 0.0;
          for (int c = 0; c < k; ++c) a += v[c] * s[c];
          y[i] = w != 0.0 ? -a * w : 0.0;
        }
      }
      y[j] += inv_d_[j];
      break;
    }
    case Kind::Dense: {
      double* e = tmp2_.data();
      for (int i = 0; i < n_; ++i) e[i] = 0.0;  // only the block matters
      e[j] = 1.0;
      // applyInverse on the block only
      const int nf = b.nfree, ld = b.size;
      double* t = tmp_.data();
      for (int c = 0; c < nf; ++c) t[c] = e[b.off + b.free_idx[c]];
      for (int c = 0; c < nf; ++c) {
        const double v = t[c] / b.Ld[c + c * ld];
        t[c] = v;
        for (int r = c + 1; r < nf; ++r) t[r] -= b.Ld[r + c * ld] * v;
      }
      for (int c = nf - 1; c >= 0; --c) {
        double v = t[c];
        for (int r = c + 1; r < nf; ++r) v -= b.Ld[r + c * ld] * t[r];
        t[c] = v / b.Ld[c + c * ld];
      }
      for (int i = b.off; i < b.off + b.size; ++i) y[i] = 0.0;
      for (int c = 0; c < nf; ++c) y[b.off + b.free_idx[c]] = t[c];
      e[j] = 0.0;
      break;
    }
  }
}

LOCOQP_HOT
void HessianFactor::multiply(const double* x, double* y) const {
  for (int bi = 0; bi < nb_; ++bi) {
    const Block& b = blocks_[bi];
    switch (b.kind) {
      case Kind::Diagonal:
        for (int j = b.off; j < b.off + b.size; ++j) y[j] = x[j] * d_[j];
        break;
      case Kind::LowRankPlusDiagonal: {
        const int k = b.rank;
        if (k == 2) {  // rank 2 (specialised: the common case)
          const double* V = b.V;
          const double* xb = x + b.off;
          double s2[2];
          rank2Times(V, xb, b.size, s2);
          const double s0 = s2[0], s1 = s2[1];
          const double* db = d_.data() + b.off;
          double* yb = y + b.off;
          for (int jl = 0; jl < b.size; ++jl) yb[jl] = xb[jl] * db[jl] + (V[2 * jl] * s0 + V[2 * jl + 1] * s1);
          break;
        }
        double s[kMaxLowRank];
        for (int c = 0; c < k; ++c) s[c] = 0.0;
        for (int jl = 0; jl < b.size; ++jl) {
          const double* v = b.V + jl * k;
          const double xj = x[b.off + jl];
          for (int c = 0; c < k; ++c) s[c] += v[c] * xj;
        }
        for (int jl = 0; jl < b.size; ++jl) {
          const int j = b.off + jl;
          const double* v = b.V + jl * k;
          double a = 0.0;
          for (int c = 0; c < k; ++c) a += v[c] * s[c];
          y[j] = x[j] * d_[j] + a;
        }
        break;
      }
      case Kind::Dense: {
        const int ld = b.size;
        for (int i = 0; i < b.size; ++i) y[b.off + i] = 0.0;
        for (int c = 0; c < b.size; ++c) {
          const double xc = x[b.off + c];
          // lower triangle: W(r, c) for r >= c, and its mirror
          y[b.off + c] += b.Wd[c + c * ld] * xc;
          for (int r = c + 1; r < b.size; ++r) {
            const double w = b.Wd[r + c * ld];
            y[b.off + r] += w * xc;
            y[b.off + c] += w * x[b.off + r];
          }
        }
        break;
      }
    }
  }
}

LOCOQP_HOT
void HessianFactor::setFree(const bool* free) {
  for (int j = 0; j < n_; ++j) {
    free_[j] = free[j];
    inv_d_free_[j] = free[j] ? inv_d_[j] : 0.0;
  }
  for (int bi = 0; bi < nb_; ++bi) {
    Block& b = blocks_[bi];
    if (b.kind == Kind::LowRankPlusDiagonal) refactorLowRank(b);
    if (b.kind == Kind::Dense) refactorDense(b, bi);
  }
}

void HessianFactor::fix(int j) {
  free_[j] = false;
  inv_d_free_[j] = 0.0;
  Block& b = blocks_[block_of_[j]];
  if (b.kind == Kind::LowRankPlusDiagonal) refactorLowRank(b);
  if (b.kind == Kind::Dense) refactorDense(b, block_of_[j]);
}

void HessianFactor::unfix(int j) {
  free_[j] = true;
  inv_d_free_[j] = inv_d_[j];
  Block& b = blocks_[block_of_[j]];
  if (b.kind == Kind::LowRankPlusDiagonal) refactorLowRank(b);
  if (b.kind == Kind::Dense) refactorDense(b, block_of_[j]);
}

// X = R(:, free) D^-1/2 (nf columns) and Z = X coef' (k columns, right after X), both by blocks of
// four rows with the Z block in registers (K: the rank at compile time, or an upper bound with k).
// coef(c, cz) = d_j^-1/2 V(cz, j) for the free column c = j (V: the block's, from its first variable off).
// Each Z entry is a chain of nf dependent FMAs: for small K, NB = 4 row blocks at a time keep
// 4 K independent chains in flight (the same sums in the same order).
template <int K, int NB>
__attribute__((always_inline)) inline void HessianFactor::packRows(int r0, int nf, const double* R, Eigen::Index ldR,
                                                                   const double* V, int off, double* Xp,
                                                                   Eigen::Index ldX, int k) const {
  typedef double v4 __attribute__((vector_size(32)));
  double* Z = Xp + nf * ldX;
  v4 acc[NB][K];
  for (int q = 0; q < NB; ++q)
    for (int cz = 0; cz < K; ++cz) acc[q][cz] = v4{0, 0, 0, 0};
  for (int c = 0; c < nf; ++c) {
    const int j = free_cols_[c];
    const double sc = sqrt_inv_d_[j];
    const double* vj = V + (j - off) * k;
    double cf[K];
    for (int cz = 0; cz < K; ++cz) cf[cz] = cz < k ? sc * vj[cz] : 0.0;
    for (int q = 0; q < NB; ++q) {
      v4 v;
      std::memcpy(&v, R + j * ldR + r0 + 4 * q, sizeof(v));
      v *= sc;
      std::memcpy(Xp + c * ldX + r0 + 4 * q, &v, sizeof(v));
      for (int cz = 0; cz < K; ++cz)
        if (cz < k) acc[q][cz] += v * cf[cz];
    }
  }
  for (int q = 0; q < NB; ++q)
    for (int cz = 0; cz < k; ++cz) std::memcpy(Z + cz * ldX + r0 + 4 * q, &acc[q][cz], sizeof(v4));
}

template <int K>
__attribute__((always_inline)) inline void HessianFactor::packLowRank(int m4, int nf, const double* R, Eigen::Index ldR,
                                                                      const double* V, int off, double* Xp,
                                                                      Eigen::Index ldX, int k) const {
  if (k < 0) k = K;
  int r0 = 0;
  if (K <= 2)
    for (; r0 + 16 <= m4; r0 += 16) packRows<K, 4>(r0, nf, R, ldR, V, off, Xp, ldX, k);
  for (; r0 < m4; r0 += 4) packRows<K, 1>(r0, nf, R, ldR, V, off, Xp, ldX, k);
}

LOCOQP_HOT
void HessianFactor::formSchur(int m, const double* R, Eigen::Index ldR, double* S, int ldS) {
  if (m == 0) return;
  // S's lower triangle is zeroed before the first contribution that adds to it, unless that is a
  // low-rank block's syrk, which covers the whole triangle and sets it
  bool s_set = false;
  auto zeroS = [&]() {
    if (s_set) return;
    for (int c = 0; c < m; ++c)
      for (int r = c; r < m; ++r) S[r + c * ldS] = 0.0;
    s_set = true;
  };
  const int m4 = (m + 3) & ~3;  // rows padded for the kernels
  const Eigen::Index ldX = X_.rows();
  double* scale = tmp2_.data();  // per free column: 1 / d_j
  LOCOQP_PROF_START
  for (int bi = 0; bi < nb_; ++bi) {
    const Block& b = blocks_[bi];
    int nf = 0;
    if (b.kind == Kind::Dense) {
      for (int c = 0; c < b.nfree; ++c) free_cols_[nf++] = b.off + b.free_idx[c];
    } else {
      for (int j = b.off; j < b.off + b.size; ++j) {  // branch-free compaction
        scale[nf] = inv_d_[j];
        free_cols_[nf] = j;
        nf += free_[j];
      }
    }
    if (nf == 0) continue;
    LOCOQP_PROF(10)
    switch (b.kind) {
      case Kind::Diagonal: {
        zeroS();
        // (1) per column, in one pass: its number of nonzeros and the sum of their rows, as one sum
        // of 2^32 + r over the nonzero rows r (one accumulator, one reduction; the row of the
        // nonzero when there is one); stop at the first column with two or more (a block whose
        // variables each appear in several rows: usually at the first column)
        bool multi = false;
        int* nz_row = col_nnz_.data();  // per free column: its nonzero's row, or -1
        constexpr long long kOne = 1LL << 32;
        const v4l four = {4, 4, 4, 4}, code0 = {kOne, kOne + 1, kOne + 2, kOne + 3};
        int c = 0;
        for (; c + 2 <= nf; c += 2) {  // two columns at a time (one row code for both)
          const double* x = R + free_cols_[c] * ldR;
          const double* y = R + free_cols_[c + 1] * ldR;
          v4l ax = {0, 0, 0, 0}, ay = ax, code = code0;
          for (int r = 0; r < m4; r += 4) {
            v4 u, v;
            std::memcpy(&u, x + r, sizeof(u));
            std::memcpy(&v, y + r, sizeof(v));
            ax += (u != 0.0) & code;  // (u != 0: all ones where nonzero)
            ay += (v != 0.0) & code;
            code += four;
          }
          const long long sx = (ax[0] + ax[1]) + (ax[2] + ax[3]);
          const long long sy = (ay[0] + ay[1]) + (ay[2] + ay[3]);
          if ((sx >> 32) > 1 || (sy >> 32) > 1) {
            multi = true;
            break;
          }
          nz_row[c] = (sx >> 32) == 1 ? static_cast<int>(sx - kOne) : -1;
          nz_row[c + 1] = (sy >> 32) == 1 ? static_cast<int>(sy - kOne) : -1;
        }
        if (!multi && c < nf) {
          const double* x = R + free_cols_[c] * ldR;
          v4l ax = {0, 0, 0, 0}, code = code0;
          for (int r = 0; r < m4; r += 4) {
            v4 u;
            std::memcpy(&u, x + r, sizeof(u));
            ax += (u != 0.0) & code;
            code += four;
          }
          const long long sx = (ax[0] + ax[1]) + (ax[2] + ax[3]);
          if ((sx >> 32) > 1) multi = true;
          else nz_row[c] = (sx >> 32) == 1 ? static_cast<int>(sx - kOne) : -1;
        }
        LOCOQP_PROF(11)
        if (!multi) {  // (e.g. slack variables, one row each) one nonzero per column: on the diagonal of S only
          for (int c = 0; c < nf; ++c) {
            const int r = nz_row[c];
            if (r < 0) continue;
            const double x = R[free_cols_[c] * ldR + r];
            S[r + r * ldS] += x * x * scale[c];
          }
          LOCOQP_PROF(13)
          continue;
        }
        // (2) the row support (a block's variables often appear in few rows): rows with a nonzero in a
        // column of the block, by blocks of four rows held in a register
        // column by column over 32 rows at a time (eight mask registers)
        long long* supm = reinterpret_cast<long long*>(Xc_.data());  // m4 scratch (overwritten below)
        for (int r0 = 0; r0 < m4; r0 += 32) {
          const int nq = std::min(8, (m4 - r0) / 4);
          v4l acc[8];
          for (int q = 0; q < 8; ++q) acc[q] = v4l{0, 0, 0, 0};
          for (int c = 0; c < nf; ++c) {
            const double* x = R + free_cols_[c] * ldR + r0;
            for (int q = 0; q < 8; ++q)
              if (q < nq) {
                v4 v;
                std::memcpy(&v, x + 4 * q, sizeof(v));
                acc[q] |= v != 0.0;
              }
          }
          for (int q = 0; q < nq; ++q) std::memcpy(supm + r0 + 4 * q, &acc[q], sizeof(v4l));
        }
        LOCOQP_PROF(11)
        int ns = 0;
        for (int r = 0; r < m; ++r) {  // branch-free compaction
          sup_idx_[ns] = r;
          ns += supm[r] != 0;
        }
        if (ns == 0) continue;
        if (2 * ns > m) {  // most rows: no compaction
          syrkColumnsScaledLowerAdd(m, nf, R, ldR, free_cols_.data(), scale, S, ldS);
          LOCOQP_PROF(13)
          continue;
        }
        // compact the supported rows, scaled by d^-1/2
        const int ns4 = (ns + 3) & ~3;
        const Eigen::Index ldc = Xc_.rows();
        for (int c = 0; c < nf; ++c) {
          const double* x = R + free_cols_[c] * ldR;
          const double sc = sqrt_inv_d_[free_cols_[c]];
          double* y = Xc_.data() + c * ldc;
          for (int r = 0; r < ns; ++r) y[r] = x[sup_idx_[r]] * sc;
          for (int r = ns; r < ns4; ++r) y[r] = 0.0;
        }
        LOCOQP_PROF(12)
        double* T = T_.data();
        const Eigen::Index ldt = T_.rows();
        for (int c = 0; c < ns; ++c)
          for (int r = c; r < ns; ++r) T[r + c * ldt] = 0.0;
        syrkLowerAdd(ns, nf, Xc_.data(), ldc, 1.0, T, ldt);
        for (int c = 0; c < ns; ++c)
          for (int r = c; r < ns; ++r) S[sup_idx_[r] + sup_idx_[c] * ldS] += T[r + c * ldt];
        LOCOQP_PROF(13)
        break;
      }
      case Kind::LowRankPlusDiagonal: {
        // S += X X' - Z Z' with X = R_F D_F^-1/2 (packed), Z = Y LM^-T, Y = R_F D^-1 V_F' = X (V_F D_F^-1/2)'.
        // Z is stored as the last k columns of the same packed matrix: one syrk for both terms.
        const int k = b.rank;
        const int m8 = (m + 7) & ~7;
        const Eigen::Index ldXp = m8;  // packed tight (fewer cache lines than ld = X_.rows())
        double* Xp = X_.data();
        double* Z = Xp + nf * ldXp;
        // X and Y = X coef' in one pass over R (coef = (V_F D_F^-1/2)'), by blocks of four rows (the Y
        // block in registers); rows m..m4 of R are zero padding, rows m4..m8 of X and Y are zeroed
        if (k == 2) packLowRank<2>(m4, nf, R, ldR, b.V, b.off, Xp, ldXp);  // rank 2 (the low-rank term of the cost in Kuindersma et al. 2014)
        else if (k == 1) packLowRank<1>(m4, nf, R, ldR, b.V, b.off, Xp, ldXp);
        else packLowRank<kMaxLowRank>(m4, nf, R, ldR, b.V, b.off, Xp, ldXp, k);
        if (m8 > m4)
          for (int c = 0; c < nf + k; ++c)
            for (int r = m4; r < m8; ++r) Xp[r + c * ldXp] = 0.0;
        for (int cz = 0; cz < k; ++cz) {  // rows of Z: solve LM w = y
          double* zc = Z + cz * ldXp;
          for (int i = 0; i < cz; ++i) {
            const double l = b.LM(cz, i);
            const double* zi = Z + i * ldXp;
            for (int r = 0; r < m; ++r) zc[r] -= l * zi[r];
          }
          const double inv = 1.0 / b.LM(cz, cz);
          for (int r = 0; r < m; ++r) zc[r] *= inv;
        }
        LOCOQP_PROF(12)
        if (s_set) syrkPackedSignedLowerAdd(m, nf, k, Xp, ldXp, S, ldS);
        else syrkPackedSignedLowerSet(m, nf, k, Xp, ldXp, S, ldS);
        s_set = true;
        LOCOQP_PROF(13)
        break;
      }
      case Kind::Dense: {
        zeroS();
        // X = R_bF L^-T (column-oriented forward substitution applied to all rows at once)
        double* Xd = X_.data();
        for (int c = 0; c < nf; ++c) {
          const double* src = R + free_cols_[c] * ldR;
          double* x = Xd + c * ldX;
          for (int r = 0; r < m4; ++r) x[r] = src[r];
        }
        for (int c = 0; c < nf; ++c) {
          const double inv = 1.0 / b.Ld[c + c * b.size];
          double* xc = Xd + c * ldX;
          for (int r = 0; r < m; ++r) xc[r] *= inv;
          for (int i = c + 1; i < nf; ++i) {
            const double lic = b.Ld[i + c * b.size];
            if (lic == 0.0) continue;
            double* xi = Xd + i * ldX;
            for (int r = 0; r < m; ++r) xi[r] -= lic * xc[r];
          }
        }
        syrkLowerAdd(m, nf, Xd, ldX, 1.0, S, ldS);
        LOCOQP_PROF(13)
        break;
      }
    }
  }
  zeroS();  // (no contribution at all)
}

}  // namespace locoqp::detail
