#pragma once
/// @file
/// W_FF^-1 for a BlockDiagonalHessian restricted to the free variables F (variables at an active
/// bound are eliminated). Per block:
///   Diagonal:              (W_FF^-1)_jj = 1 / d_j
///   LowRankPlusDiagonal:   W = D + V'V with V = Lambda^1/2 E' U (Q = E Lambda E'), and by the matrix
///                          inversion lemma W_FF^-1 = D_F^-1 - D_F^-1 V_F' M^-1 V_F D_F^-1,
///                          M = I + V_F D_F^-1 V_F' (k x k, Cholesky-factored)
///   Dense:                 Cholesky factor of the free sub-block (refactored when F changes in it)
/// All storage is sized by reserve(); nothing else allocates.

#include <Eigen/Core>

#include <memory>

#include "locoqp/solver/block_diagonal_hessian.hpp"

namespace locoqp::detail {

constexpr int kMaxLowRank = 8;

class HessianFactor {
 public:
  using SmallMatrix = Eigen::Matrix<double, Eigen::Dynamic, Eigen::Dynamic, 0, kMaxLowRank, kMaxLowRank>;

  void reserve(int n_max);

  /// Reads the values of W and the free set (free[j] = true); throws std::invalid_argument
  /// naming the block for non-finite or non-positive values, a rank above kMaxLowRank, an indefinite Q
  /// or a dense block that is not positive definite on its free variables.
  void prepare(const BlockDiagonalHessian& W, const bool* free);

  int size() const { return n_; }

  /// y = W_FF^-1 x on the free entries, y = 0 on the fixed ones (full-length vectors; x's fixed
  /// entries are ignored). x and y may not alias.
  void applyInverse(const double* x, double* y) const;
  /// y = W_FF^-1 e_j (j free), nonzero only inside j's block: [*begin, *end) (y zeroed there first;
  /// entries outside are not touched).
  void inverseColumn(int j, double* y, int* begin, int* end) const;
  /// y = W x (full W, all variables; no elimination).
  void multiply(const double* x, double* y) const;

  /// Variable j leaves / enters the free set.
  void fix(int j);
  void unfix(int j);
  /// Replaces the whole free set (refactors the low-rank and dense blocks).
  void setFree(const bool* free);
  bool isFree(int j) const { return free_[j]; }

  /// For S = R_F W_FF^-1 R_F': writes X (m x nX) and Z (m x nZ) with S = X X' - Z Z'.
  /// `row(r, j)` returns R(r, j). X, Z col-major with leading dimension ld.
  template <class RowFn>
  void schurFactors(int m, const RowFn& row, double* X, int ld, int* nX, double* Z, int* nZ) const;

  int numBlocks() const { return nb_; }

 private:
  struct Block {
    BlockDiagonalHessian::BlockKind kind;
    int off = 0, size = 0, rank = 0;
    // LowRankPlusDiagonal
    double* V = nullptr;  // rank x size (col-major, ld = rank)
    SmallMatrix M, LM;    // M = I + V_F D_F^-1 V_F', LM its Cholesky factor
    // Dense
    const double* Wd = nullptr;  // size x size (col-major) in the Hessian
    double* Ld = nullptr;        // Cholesky of the free sub-block, nfree x nfree, ld = size
    int* free_idx = nullptr;     // local indices of the free variables (nfree)
    int nfree = 0;
    bool dirty = false;
  };
  void refactorDense(Block& b, int block_index) const;
  void refactorLowRank(Block& b) const;
  void lowRankSolveM(const Block& b, double* s) const;  // s <- M^-1 s

  int n_ = 0, n_max_ = 0, nb_ = 0;
  Eigen::VectorXd d_;               // d_j (diagonal and low-rank blocks)
  Eigen::VectorXd inv_d_;           // 1 / d_j
  Eigen::VectorXd sqrt_inv_d_;      // 1 / sqrt(d_j)
  Eigen::VectorXd vbuf_;            // V storage for low-rank blocks
  Eigen::VectorXd lbuf_;            // dense Cholesky storage
  Eigen::VectorXi ibuf_;            // dense free-index storage
  Eigen::VectorXi block_of_;        // variable -> block
  mutable Eigen::VectorXd tmp_;     // n_max scratch
  mutable Eigen::VectorXd tmp2_;    // n_max scratch
  Eigen::Matrix<bool, Eigen::Dynamic, 1> free_;
  Block* blocks_ = nullptr;
  std::unique_ptr<Block[]> block_store_;
};

// ---- template implementation ------------------------------------------------------------------------
template <class RowFn>
void HessianFactor::schurFactors(int m, const RowFn& row, double* X, int ld, int* nX, double* Z, int* nZ) const {
  int cx = 0, cz = 0;
  for (int bi = 0; bi < nb_; ++bi) {
    const Block& b = blocks_[bi];
    switch (b.kind) {
      case BlockDiagonalHessian::BlockKind::Diagonal:
        for (int jl = 0; jl < b.size; ++jl) {
          const int j = b.off + jl;
          if (!free_[j]) continue;
          const double s = sqrt_inv_d_[j];
          double* col = X + static_cast<Eigen::Index>(cx) * ld;
          for (int r = 0; r < m; ++r) col[r] = row(r, j) * s;
          ++cx;
        }
        break;
      case BlockDiagonalHessian::BlockKind::LowRankPlusDiagonal: {
        const int k = b.rank;
        double* Zb = Z + static_cast<Eigen::Index>(cz) * ld;
        for (int c = 0; c < k; ++c)
          for (int r = 0; r < m; ++r) Zb[r + c * ld] = 0.0;
        for (int jl = 0; jl < b.size; ++jl) {
          const int j = b.off + jl;
          if (!free_[j]) continue;
          const double s = sqrt_inv_d_[j];
          double* col = X + static_cast<Eigen::Index>(cx) * ld;
          for (int r = 0; r < m; ++r) col[r] = row(r, j) * s;
          // Y(:, c) += R(:, j) V(c, j) / d_j = col * s * V(c, j)
          const double* vj = b.V + jl * k;
          for (int c = 0; c < k; ++c) {
            const double a = s * vj[c];
            double* zc = Zb + c * ld;
            for (int r = 0; r < m; ++r) zc[r] += col[r] * a;
          }
          ++cx;
        }
        // Z = Y LM^-T  (row-wise: each row y' -> y' LM^-T, i.e. solve LM w = y)
        for (int r = 0; r < m; ++r) {
          double w[kMaxLowRank];
          for (int c = 0; c < k; ++c) {
            double v = Zb[r + c * ld];
            for (int i = 0; i < c; ++i) v -= b.LM(c, i) * w[i];
            w[c] = v / b.LM(c, c);
          }
          for (int c = 0; c < k; ++c) Zb[r + c * ld] = w[c];
        }
        cz += k;
        break;
      }
      case BlockDiagonalHessian::BlockKind::Dense: {
        // X_b = R_bF L^-T: each row x' solves L x = r  (forward substitution with L)
        const int nf = b.nfree;
        double* Xb = X + static_cast<Eigen::Index>(cx) * ld;
        for (int c = 0; c < nf; ++c)
          for (int r = 0; r < m; ++r) Xb[r + c * ld] = row(r, b.off + b.free_idx[c]);
        // column-oriented forward substitution applied to all rows at once
        for (int c = 0; c < nf; ++c) {
          const double inv = 1.0 / b.Ld[c + c * b.size];
          double* xc = Xb + c * ld;
          for (int r = 0; r < m; ++r) xc[r] *= inv;
          for (int i = c + 1; i < nf; ++i) {
            const double lic = b.Ld[i + c * b.size];
            if (lic == 0.0) continue;
            double* xi = Xb + i * ld;
            for (int r = 0; r < m; ++r) xi[r] -= lic * xc[r];
          }
        }
        cx += nf;
        break;
      }
    }
  }
  *nX = cx;
  *nZ = cz;
}

}  // namespace locoqp::detail
