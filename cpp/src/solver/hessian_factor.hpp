#pragma once
/// @file
/// W_FF^-1 for a BlockDiagonalHessian restricted to the free variables F (variables at an active
/// bound are eliminated). Per block:
///   Diagonal:              (W_FF^-1)_jj = 1 / d_j
///   LowRankPlusDiagonal:   W = D + V'V with V = Lambda^1/2 E' U (Q = E Lambda E'), and by the matrix
///                          inversion lemma W_FF^-1 = D_F^-1 - D_F^-1 V_F' M^-1 V_F D_F^-1,
///                          M = I + V_F D_F^-1 V_F' (k x k, Cholesky-factored)
///   Dense:                 split first into its uncoupled parts (a W passed as one plain dense block,
///                          if block diagonal, costs what its blocks cost); each coupled part keeps the
///                          Cholesky factor of its free sub-block, updated in O(|F|^2) when F changes
/// All storage is sized by reserve(); nothing else allocates.

#include <Eigen/Core>

#include <memory>
#include <string>

#include "locoqp/solver/block_diagonal_hessian.hpp"

namespace locoqp::detail {

constexpr int kMaxLowRank = 8;
/// W counts as positive definite only relative to its own size: every Cholesky pivot of a dense block,
/// every entry of a diagonal block and every d_j of a diag(d) + U'QU block must exceed
/// kPdRelativeTolerance * max_j W_jj (max over the diagonal of all of W; for diag(d) + U'QU blocks d_j is
/// used). Below, W is singular to working precision (condition number above ~1e14) and prepare() /
/// setFree() throw std::invalid_argument naming W's block.
constexpr double kPdRelativeTolerance = 1e-14;

/// Throws std::invalid_argument "W block i <what>".
[[noreturn]] void throwBadBlock(int i, const std::string& what);
/// %.3g
std::string sci(double v);

class HessianFactor {
 public:
  using SmallMatrix = Eigen::Matrix<double, Eigen::Dynamic, Eigen::Dynamic, 0, kMaxLowRank, kMaxLowRank>;

  void reserve(int n_max, int m_max);

  /// Reads the values of W (setFree must follow before use); throws std::invalid_argument
  /// naming the block for non-finite or non-positive values, a rank above kMaxLowRank, an indefinite Q
  /// or a dense block that is not positive definite on its free variables.
  void prepare(const BlockDiagonalHessian& W);

  int size() const { return n_; }

  /// y = W_FF^-1 x on the free entries, y = 0 on the fixed ones (full-length vectors; x's fixed
  /// entries are ignored). x and y may not alias.
  void applyInverse(const double* x, double* y) const;
  /// y = W_FF^-1 e_j (j free), nonzero only inside j's block (y zeroed there first; entries outside
  /// are not touched). [*begin, *end) holds every nonzero: the block, or j alone in a diagonal block.
  void inverseColumn(int j, double* y, int* begin, int* end) const;
  /// y = W x (full W, all variables; no elimination).
  void multiply(const double* x, double* y) const;
  /// |W e_j|_2, the Euclidean norm of row j of W (O(1) for a diagonal block, O(size) for a dense one,
  /// O(size rank) for diag(d) + U'QU).
  double rowNorm(int j) const;

  /// Variable j leaves / enters the free set.
  void fix(int j);
  void unfix(int j);
  /// Replaces the whole free set (refactors the low-rank and dense blocks).
  void setFree(const bool* free);
  bool isFree(int j) const { return free_[j]; }

  /// Writes the lower triangle of S = R_F W_FF^-1 R_F' into S (leading dim ldS), R = the m working
  /// rows, col-major with leading dimension ldR >= round_up(m, 4) (padding rows zero).
  /// Per block, only the rows with a nonzero in the block's free columns take part (a block's
  /// variables often appear in few rows), and a diagonal block whose columns each hold one nonzero
  /// adds to the diagonal of S only (e.g. slack variables that each appear in one row).
  void formSchur(int m, const double* R, Eigen::Index ldR, double* S, int ldS);

  int numBlocks() const { return nb_; }

 private:
  struct Block {
    BlockDiagonalHessian::BlockKind kind;
    int src = 0;  // the block of W it comes from (a dense block of W may split into several, see splitDense)
    int off = 0, size = 0, rank = 0;
    // LowRankPlusDiagonal
    double* V = nullptr;  // rank x size (col-major, ld = rank)
    SmallMatrix M, LM;    // M = I + V_F D_F^-1 V_F', LM its Cholesky factor
    // Dense
    const double* Wd = nullptr;  // size x size (col-major, leading dimension ldw) in the Hessian
    int ldw = 0;
    double* Ld = nullptr;        // Cholesky of the free sub-block, nfree x nfree, ld = size
    int* free_idx = nullptr;     // local indices of the free variables (nfree)
    int nfree = 0;
    bool dirty = false;
  };
  /// Takes the d values of the variables [off, off + size) (unless bitwise unchanged). Returns the
  /// local index of the first entry that is not finite and positive (nothing stored then), else -1.
  int updateDiagonal(int off, int size, const double* v);
  int updateDiagonalOutOfLine(int off, int size, const double* v);  // (the same, for other files)
  void checkRelativeDiagonal(int block_index, int size, const double* d) const;
  // ---- dense blocks (hessian_dense.cpp)
  /// Appends the internal blocks of the dense block `src` of W (size x size at Wd, variables from off):
  /// its finest partition into consecutive blocks with zero coupling, in one scan of the lower
  /// triangle from the bottom of each column (a column stops at the reach of the blocks so far, so a
  /// block-diagonal W costs about n^2 / 2 compares): coupled blocks stay Dense (factored on their own),
  /// runs of uncoupled variables become Diagonal blocks.
  void splitDense(const double* Wd, int off, int size, int src, int* nb, double** lptr, int** iptr);
  /// Cholesky factor of W[F, F] for the block's free variables F (ascending), from scratch.
  void refactorDense(Block& b) const;
  /// Variable jl (local index) leaves / enters F: the factor is updated in O(|F|^2) (deletion by a
  /// rank-one update of the trailing factor; insertion by bordering at the end), never refactored
  /// (unless a bordering pivot falls below the positive-definiteness floor: then refactorDense decides).
  void denseFix(Block& b, int jl);
  void denseUnfix(Block& b, int jl);
  /// t <- W[F, F]^-1 t (t in the order of b.free_idx)
  void denseSolve(const Block& b, double* t) const;
  void refactorLowRank(Block& b) const;
  void lowRankSolveM(const Block& b, double* s) const;  // s <- M^-1 s
  template <int K, int NB>
  void packRows(int r0, int nf, const double* R, Eigen::Index ldR, const double* V, int off, double* Xp,
                Eigen::Index ldX, int k) const;
  template <int K>
  void packLowRank(int m4, int nf, const double* R, Eigen::Index ldR, const double* V, int off, double* Xp,
                   Eigen::Index ldX, int k = -1) const;

  int n_ = 0, n_max_ = 0, nb_ = 0;
  double pd_floor_ = 0.0;  // kPdRelativeTolerance * max_j W_jj of the prepared W
  Eigen::VectorXd d_;               // d_j (diagonal and low-rank blocks)
  Eigen::VectorXd inv_d_;           // 1 / d_j
  Eigen::VectorXd sqrt_inv_d_;      // 1 / sqrt(d_j)
  Eigen::VectorXd inv_d_free_;      // 1 / d_j for the free variables, 0 for the fixed ones
  Eigen::VectorXd vbuf_;            // V storage for low-rank blocks
  Eigen::VectorXd lbuf_;            // dense Cholesky storage
  Eigen::VectorXi ibuf_;            // dense free-index storage
  Eigen::VectorXi block_of_;        // variable -> block
  mutable Eigen::VectorXd tmp_;     // n_max scratch
  mutable Eigen::VectorXd tmp2_;    // n_max scratch
  Eigen::MatrixXd X_, Xc_, T_;      // formSchur workspaces (m_max x n_max, m_max x n_max, m_max x m_max)
  Eigen::MatrixXd Z_;               // m_max x kMaxLowRank
  Eigen::VectorXi sup_idx_, col_nnz_, free_cols_;
  Eigen::Matrix<bool, Eigen::Dynamic, 1> sup_;
  Eigen::Matrix<bool, Eigen::Dynamic, 1> free_;
  Block* blocks_ = nullptr;
  std::unique_ptr<Block[]> block_store_;
};

}  // namespace locoqp::detail
