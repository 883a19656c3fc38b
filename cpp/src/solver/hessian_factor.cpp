#include "hessian_factor.hpp"

#include <Eigen/Eigenvalues>

#include <cmath>
#include <stdexcept>
#include <string>

namespace locoqp::detail {

using Kind = BlockDiagonalHessian::BlockKind;

void HessianFactor::reserve(int n_max) {
  n_max_ = n_max;
  d_.setZero(n_max);
  inv_d_.setZero(n_max);
  sqrt_inv_d_.setZero(n_max);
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

void HessianFactor::prepare(const BlockDiagonalHessian& W, const bool* free) {
  n_ = W.size();
  nb_ = W.numBlocks();
  if (n_ > n_max_) throw std::invalid_argument("W has " + std::to_string(n_) + " variables, above the capacity " + std::to_string(n_max_));
  double* vptr = vbuf_.data();
  double* lptr = lbuf_.data();
  int* iptr = ibuf_.data();
  for (int j = 0; j < n_; ++j) free_[j] = free[j];
  for (int bi = 0; bi < nb_; ++bi) {
    Block& b = blocks_[bi];
    b.kind = W.kind(bi);
    b.off = W.blockOffset(bi);
    b.size = W.blockSize(bi);
    b.rank = W.blockRank(bi);
    for (int j = b.off; j < b.off + b.size; ++j) block_of_[j] = bi;
    switch (b.kind) {
      case Kind::Diagonal: {
        const auto d = W.diagonal(bi);
        for (int jl = 0; jl < b.size; ++jl) {
          const double v = d[jl];
          if (!(v > 0.0) || !std::isfinite(v))
            badBlock(bi, "(diagonal): entry " + std::to_string(jl) + " is " + std::to_string(v) + ", expected a finite positive number");
          d_[b.off + jl] = v;
          inv_d_[b.off + jl] = 1.0 / v;
          sqrt_inv_d_[b.off + jl] = 1.0 / std::sqrt(v);
        }
        break;
      }
      case Kind::LowRankPlusDiagonal: {
        const int k = b.rank;
        if (k > kMaxLowRank)
          badBlock(bi, "has rank " + std::to_string(k) + ", above the supported " + std::to_string(kMaxLowRank));
        const auto d = W.diagonal(bi);
        for (int jl = 0; jl < b.size; ++jl) {
          const double v = d[jl];
          if (!(v > 0.0) || !std::isfinite(v))
            badBlock(bi, "(low rank + diagonal): d[" + std::to_string(jl) + "] is " + std::to_string(v) +
                             ", expected a finite positive number");
          d_[b.off + jl] = v;
          inv_d_[b.off + jl] = 1.0 / v;
          sqrt_inv_d_[b.off + jl] = 1.0 / std::sqrt(v);
        }
        const auto U = W.lowRankU(bi);
        const auto Q = W.lowRankQ(bi);
        if (!U.allFinite()) badBlock(bi, "(low rank + diagonal): U has non-finite entries");
        if (!Q.allFinite()) badBlock(bi, "(low rank + diagonal): Q has non-finite entries");
        // Q = E Lambda E' (symmetric part), V = Lambda^1/2 E' U
        SmallMatrix Qs = 0.5 * (Q + Q.transpose());
        Eigen::SelfAdjointEigenSolver<SmallMatrix> es(Qs);
        const double qscale = Qs.cwiseAbs().maxCoeff();
        SmallMatrix T = es.eigenvectors().transpose();
        for (int c = 0; c < k; ++c) {
          double lam = es.eigenvalues()[c];
          if (lam < -1e-12 * qscale - 1e-300)
            badBlock(bi, "(low rank + diagonal): Q is not positive semidefinite (eigenvalue " + std::to_string(lam) + ")");
          lam = lam > 0.0 ? lam : 0.0;
          T.row(c) *= std::sqrt(lam);
        }
        b.V = vptr;
        vptr += static_cast<Eigen::Index>(k) * b.size;
        Eigen::Map<Eigen::MatrixXd> V(b.V, k, b.size);
        V.noalias() = T * U;
        refactorLowRank(b);
        break;
      }
      case Kind::Dense: {
        b.Wd = W.dense(bi).data();
        b.Ld = lptr;
        lptr += static_cast<Eigen::Index>(b.size) * b.size;
        b.free_idx = iptr;
        iptr += b.size;
        refactorDense(b, bi);
        break;
      }
    }
  }
}

void HessianFactor::refactorLowRank(Block& b) const {
  const int k = b.rank;
  b.M.setIdentity(k, k);
  for (int jl = 0; jl < b.size; ++jl) {
    const int j = b.off + jl;
    if (!free_[j]) continue;
    const double* v = b.V + jl * k;
    const double id = inv_d_[j];
    for (int c = 0; c < k; ++c)
      for (int r = c; r < k; ++r) b.M(r, c) += v[r] * v[c] * id;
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

void HessianFactor::applyInverse(const double* x, double* y) const {
  for (int bi = 0; bi < nb_; ++bi) {
    const Block& b = blocks_[bi];
    switch (b.kind) {
      case Kind::Diagonal:
        for (int j = b.off; j < b.off + b.size; ++j) y[j] = free_[j] ? x[j] * inv_d_[j] : 0.0;
        break;
      case Kind::LowRankPlusDiagonal: {
        const int k = b.rank;
        double s[kMaxLowRank];
        for (int c = 0; c < k; ++c) s[c] = 0.0;
        for (int jl = 0; jl < b.size; ++jl) {
          const int j = b.off + jl;
          const double t = free_[j] ? x[j] * inv_d_[j] : 0.0;
          y[j] = t;
          const double* v = b.V + jl * k;
          for (int c = 0; c < k; ++c) s[c] += v[c] * t;
        }
        lowRankSolveM(b, s);
        for (int jl = 0; jl < b.size; ++jl) {
          const int j = b.off + jl;
          if (!free_[j]) continue;
          const double* v = b.V + jl * k;
          double a = 0.0;
          for (int c = 0; c < k; ++c) a += v[c] * s[c];
          y[j] -= a * inv_d_[j];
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

void HessianFactor::inverseColumn(int j, double* y, int* begin, int* end) const {
  const Block& b = blocks_[block_of_[j]];
  *begin = b.off;
  *end = b.off + b.size;
  switch (b.kind) {
    case Kind::Diagonal:
      for (int i = b.off; i < b.off + b.size; ++i) y[i] = 0.0;
      y[j] = inv_d_[j];
      break;
    case Kind::LowRankPlusDiagonal: {
      const int k = b.rank;
      const int jl = j - b.off;
      double s[kMaxLowRank];
      const double* vj = b.V + jl * k;
      for (int c = 0; c < k; ++c) s[c] = vj[c] * inv_d_[j];
      lowRankSolveM(b, s);
      for (int il = 0; il < b.size; ++il) {
        const int i = b.off + il;
        if (!free_[i]) {
          y[i] = 0.0;
          continue;
        }
        const double* v = b.V + il * k;
        double a = 0.0;
        for (int c = 0; c < k; ++c) a += v[c] * s[c];
        y[i] = -a * inv_d_[i];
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

void HessianFactor::multiply(const double* x, double* y) const {
  for (int bi = 0; bi < nb_; ++bi) {
    const Block& b = blocks_[bi];
    switch (b.kind) {
      case Kind::Diagonal:
        for (int j = b.off; j < b.off + b.size; ++j) y[j] = x[j] * d_[j];
        break;
      case Kind::LowRankPlusDiagonal: {
        const int k = b.rank;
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

void HessianFactor::setFree(const bool* free) {
  for (int j = 0; j < n_; ++j) free_[j] = free[j];
  for (int bi = 0; bi < nb_; ++bi) {
    Block& b = blocks_[bi];
    if (b.kind == Kind::LowRankPlusDiagonal) refactorLowRank(b);
    if (b.kind == Kind::Dense) refactorDense(b, bi);
  }
}

void HessianFactor::fix(int j) {
  free_[j] = false;
  Block& b = blocks_[block_of_[j]];
  if (b.kind == Kind::LowRankPlusDiagonal) refactorLowRank(b);
  if (b.kind == Kind::Dense) refactorDense(b, block_of_[j]);
}

void HessianFactor::unfix(int j) {
  free_[j] = true;
  Block& b = blocks_[block_of_[j]];
  if (b.kind == Kind::LowRankPlusDiagonal) refactorLowRank(b);
  if (b.kind == Kind::Dense) refactorDense(b, block_of_[j]);
}

}  // namespace locoqp::detail
