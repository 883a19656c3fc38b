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

void throwBadBlock(int i, const std::string& what) {
  throw std::invalid_argument("W block " + std::to_string(i) + " " + what);
}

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

std::string sci(double v) {
  char buf[32];
  std::snprintf(buf, sizeof(buf), "%.3g", v);
  return buf;
}

int HessianFactor::updateDiagonalOutOfLine(int off, int size, const double* v) { return updateDiagonal(off, size, v); }

LOCOQP_HOT
void HessianFactor::checkRelativeDiagonal(int bi, int size, const double* d) const {
  // the smallest entry, four lanes at a time (one chain of dependent minima per lane instead of one in
  // all; the entries are finite and positive: checked before)
  double dmin = d[0];
  int j = 1;
  if (size >= 8) {
    v4 m;
    std::memcpy(&m, d, sizeof(m));
    for (j = 4; j + 4 <= size; j += 4) {
      v4 v;
      std::memcpy(&v, d + j, sizeof(v));
      m = v < m ? v : m;
    }
    dmin = std::min(std::min(m[0], m[1]), std::min(m[2], m[3]));
  }
  for (; j < size; ++j) dmin = std::min(dmin, d[j]);
  if (!(dmin > pd_floor_)) {
    int j = 0;
    while (d[j] != dmin) ++j;
    throwBadBlock(bi, "is not positive definite relative to its size: entry " + std::to_string(j) + " is " + sci(dmin) +
                     ", at or below " + sci(kPdRelativeTolerance) + " * max_j W_jj = " + sci(pd_floor_) +
                     " (W is singular to working precision)");
  }
}

LOCOQP_HOT
void HessianFactor::prepare(const BlockDiagonalHessian& W) {
  n_ = W.size();
  if (n_ > n_max_) throw std::invalid_argument("W has " + std::to_string(n_) + " variables, above the capacity " + std::to_string(n_max_));
  double* vptr = vbuf_.data();
  double* lptr = lbuf_.data();
  int* iptr = ibuf_.data();
  // the size of W: the largest diagonal entry (a non-finite one is reported by the block checks below)
  double wmax = 0.0;
  for (int bi = 0; bi < W.numBlocks(); ++bi) {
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
  int nb = 0;  // internal blocks (a dense block of W may split into several)
  for (int bi = 0; bi < W.numBlocks(); ++bi) {
    if (W.kind(bi) == Kind::Dense) {
      splitDense(W.dense(bi).data(), W.blockOffset(bi), W.blockSize(bi), bi, &nb, &lptr, &iptr);
      continue;
    }
    const int ib = nb++;
    Block& b = blocks_[ib];
    b.kind = W.kind(bi);
    b.src = bi;
    b.off = W.blockOffset(bi);
    b.size = W.blockSize(bi);
    b.rank = W.blockRank(bi);
    for (int j = b.off; j < b.off + b.size; ++j) block_of_[j] = ib;
    switch (b.kind) {
      case Kind::Diagonal: {
        const double* d = W.diagonal(bi).data();
        const int bad = updateDiagonal(b.off, b.size, d);
        if (bad >= 0)
          throwBadBlock(bi, "(diagonal): entry " + std::to_string(bad) + " is " + std::to_string(d[bad]) +
                           ", expected a finite positive number");
        checkRelativeDiagonal(bi, b.size, d);
        break;
      }
      case Kind::LowRankPlusDiagonal: {
        const int k = b.rank;
        if (k > kMaxLowRank)
          throwBadBlock(bi, "has rank " + std::to_string(k) + ", above the supported " + std::to_string(kMaxLowRank));
        const double* d = W.diagonal(bi).data();
        const int bad = updateDiagonal(b.off, b.size, d);
        if (bad >= 0)
          throwBadBlock(bi, "(low rank + diagonal): d[" + std::to_string(bad) + "] is " + std::to_string(d[bad]) +
                           ", expected a finite positive number");
        checkRelativeDiagonal(bi, b.size, d);
        const double* U = W.lowRankU(bi).data();  // k x size, col-major
        const double* Q = W.lowRankQ(bi).data();  // k x k
        if (!allFinite(U, k * b.size)) throwBadBlock(bi, "(low rank + diagonal): U has non-finite entries");
        if (!allFinite(Q, k * k)) throwBadBlock(bi, "(low rank + diagonal): Q has non-finite entries");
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
              throwBadBlock(bi, "(low rank + diagonal): Q is not positive semidefinite");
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
      case Kind::Dense: break;  // (split above)
    }
  }
  nb_ = nb;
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
        double* t = tmp_.data();
        for (int c = 0; c < b.nfree; ++c) t[c] = x[b.off + b.free_idx[c]];
        denseSolve(b, t);
        for (int j = b.off; j < b.off + b.size; ++j) y[j] = 0.0;
        for (int c = 0; c < b.nfree; ++c) y[b.off + b.free_idx[c]] = t[c];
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
      // W_FF^-1 e_j on the block only
      double* t = tmp_.data();
      const int jl = j - b.off;
      for (int c = 0; c < b.nfree; ++c) t[c] = b.free_idx[c] == jl ? 1.0 : 0.0;
      denseSolve(b, t);
      for (int i = b.off; i < b.off + b.size; ++i) y[i] = 0.0;
      for (int c = 0; c < b.nfree; ++c) y[b.off + b.free_idx[c]] = t[c];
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
        const int ld = b.ldw;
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

double HessianFactor::rowNorm(int j) const {
  const Block& b = blocks_[block_of_[j]];
  const int jl = j - b.off;
  double s = 0.0;
  switch (b.kind) {
    case Kind::Diagonal:
      return d_[j];
    case Kind::LowRankPlusDiagonal: {  // row j of D + V'V: d_j e_j + V' v_j
      const int k = b.rank;
      const double* vj = b.V + jl * k;
      for (int il = 0; il < b.size; ++il) {
        const double* vi = b.V + il * k;
        double w = il == jl ? d_[j] : 0.0;
        for (int c = 0; c < k; ++c) w += vi[c] * vj[c];
        s += w * w;
      }
      break;
    }
    case Kind::Dense: {  // the lower triangle is stored: W(r, c) = Wd[r + c ld] for r >= c
      const auto w = [&b](int r, int c) { return b.Wd[r + static_cast<Eigen::Index>(c) * b.ldw]; };
      for (int c = 0; c <= jl; ++c) s += w(jl, c) * w(jl, c);
      for (int r = jl + 1; r < b.size; ++r) s += w(r, jl) * w(r, jl);
      break;
    }
  }
  return std::sqrt(s);
}

void HessianFactor::setFree(const bool* free) {
  for (int j = 0; j < n_; ++j) {
    free_[j] = free[j];
    inv_d_free_[j] = free[j] ? inv_d_[j] : 0.0;
  }
  for (int bi = 0; bi < nb_; ++bi) {
    Block& b = blocks_[bi];
    if (b.kind == Kind::LowRankPlusDiagonal) refactorLowRank(b);
    if (b.kind == Kind::Dense) refactorDense(b);
  }
}

void HessianFactor::fix(int j) {
  free_[j] = false;
  inv_d_free_[j] = 0.0;
  Block& b = blocks_[block_of_[j]];
  if (b.kind == Kind::LowRankPlusDiagonal) refactorLowRank(b);
  if (b.kind == Kind::Dense) denseFix(b, j - b.off);
}

void HessianFactor::unfix(int j) {
  free_[j] = true;
  inv_d_free_[j] = inv_d_[j];
  Block& b = blocks_[block_of_[j]];
  if (b.kind == Kind::LowRankPlusDiagonal) refactorLowRank(b);
  if (b.kind == Kind::Dense) denseUnfix(b, j - b.off);
}

}  // namespace locoqp::detail
