#pragma once
/// @file
/// A block-diagonal symmetric positive definite Hessian W over the decision vector z.
///
///     W = blkdiag(W_0, W_1, ..., W_{B-1}),   block i covers z[offset_i : offset_i + size_i]
///
/// Each block is one of three kinds:
///   - Dense:                W_i = M            (size_i x size_i, symmetric positive definite)
///   - Diagonal:             W_i = diag(d)      (d > 0, size_i)
///   - LowRankPlusDiagonal:  W_i = diag(d) + U' Q U
///                           (d > 0 of length size_i; U is k x size_i with k = rank_i small;
///                            Q is k x k symmetric positive semidefinite)
///
/// The whole-body QP of Kuindersma, Permenter and Tedrake (ICRA 2014) has exactly this shape:
/// W_11 = w I + J_com' D' Q D J_com on the joint accelerations (rank 2), a tiny diagonal weight on
/// the friction-cone weights beta, and a diagonal weight on the contact slacks eta.
///
/// Usage: declare the structure once (this allocates), then overwrite the values in place every
/// tick (this never allocates):
///
///     BlockDiagonalHessian W;
///     const int qdd = W.addLowRankPlusDiagonalBlock(34, 2);
///     const int beta = W.addDiagonalBlock(32);
///     const int eta = W.addDiagonalBlock(24);
///     ...                                  // every tick:
///     W.setLowRank(qdd, d, U, Q);          // or W.diagonal(qdd) = ...; W.lowRankU(qdd) = ...
///     W.diagonal(beta).setConstant(1e-8);
///
/// The solver applies W^-1 block by block; for a LowRankPlusDiagonal block it uses the matrix
/// inversion lemma (a k x k system only), never an n x n inverse.
///
/// Values are not checked when written; the solver checks them (finite, d > 0, Q symmetric PSD,
/// dense blocks symmetric positive definite) and throws std::invalid_argument naming the block.

#include <Eigen/Core>

#include <vector>

namespace locoqp {

class BlockDiagonalHessian {
 public:
  enum class BlockKind { Dense, Diagonal, LowRankPlusDiagonal };

  BlockDiagonalHessian() = default;

  // ---- structure (allocates) ---------------------------------------------------------------------
  /// Appends a dense block of `size` variables (values initialised to the identity). Returns its index.
  int addDenseBlock(int size);
  /// Appends a diagonal block of `size` variables (values initialised to ones). Returns its index.
  int addDiagonalBlock(int size);
  /// Appends a diag(d) + U'QU block of `size` variables and rank k = `rank` >= 1 (d = 1, U = 0,
  /// Q = 0 initially). Returns its index.
  int addLowRankPlusDiagonalBlock(int size, int rank);
  /// Removes every block.
  void clear();

  // ---- structure queries ------------------------------------------------------------------------
  int size() const { return n_; }  ///< number of variables n (sum of block sizes)
  int numBlocks() const { return static_cast<int>(blocks_.size()); }
  BlockKind kind(int block) const;
  int blockSize(int block) const;
  int blockOffset(int block) const;  ///< index of the block's first variable in z
  int blockRank(int block) const;    ///< k of a LowRankPlusDiagonal block, 0 otherwise

  // ---- values, in place (no allocation) ----------------------------------------------------------
  // The returned maps stay valid until the next structural change (add*Block, clear).
  /// Dense block matrix, size_i x size_i (symmetric; the solver reads the lower triangle).
  Eigen::Map<Eigen::MatrixXd> dense(int block);
  Eigen::Map<const Eigen::MatrixXd> dense(int block) const;
  /// Diagonal block: its diagonal. LowRankPlusDiagonal block: its d. Length size_i.
  Eigen::Map<Eigen::VectorXd> diagonal(int block);
  Eigen::Map<const Eigen::VectorXd> diagonal(int block) const;
  /// LowRankPlusDiagonal block: U, k x size_i.
  Eigen::Map<Eigen::MatrixXd> lowRankU(int block);
  Eigen::Map<const Eigen::MatrixXd> lowRankU(int block) const;
  /// LowRankPlusDiagonal block: Q, k x k symmetric positive semidefinite.
  Eigen::Map<Eigen::MatrixXd> lowRankQ(int block);
  Eigen::Map<const Eigen::MatrixXd> lowRankQ(int block) const;

  /// Copy-in setters: check the block kind and the shapes (std::invalid_argument), never allocate.
  void setDense(int block, const Eigen::Ref<const Eigen::MatrixXd>& M);
  void setDiagonal(int block, const Eigen::Ref<const Eigen::VectorXd>& d);
  void setLowRank(int block, const Eigen::Ref<const Eigen::VectorXd>& d,
                  const Eigen::Ref<const Eigen::MatrixXd>& U, const Eigen::Ref<const Eigen::MatrixXd>& Q);

  // ---- from / to a plain dense matrix -------------------------------------------------------------
  /// Builds the structure from a dense symmetric W (n x n) in O(n^2): the finest partition into
  /// consecutive blocks with exactly zero off-diagonal blocks; a block whose off-diagonal entries are
  /// all zero, and runs of consecutive 1 x 1 blocks, become Diagonal blocks, the others Dense.
  /// Throws std::invalid_argument if W is not square, not finite or not symmetric (relative 1e-12).
  static BlockDiagonalHessian fromDense(const Eigen::Ref<const Eigen::MatrixXd>& W);
  /// Overwrites the values from a dense W with the same structure as this one (no allocation).
  /// Throws std::invalid_argument if W has a nonzero outside the structure.
  void setFromDense(const Eigen::Ref<const Eigen::MatrixXd>& W);
  /// Writes the dense n x n matrix into `out` (must be n x n).
  void toDense(Eigen::Ref<Eigen::MatrixXd> out) const;
  Eigen::MatrixXd toDense() const;
  /// y = W x (x, y of length n; no allocation).
  void multiply(const Eigen::Ref<const Eigen::VectorXd>& x, Eigen::Ref<Eigen::VectorXd> y) const;

  /// Checks the values (finite, d > 0, Q symmetric with no eigenvalue below -1e-12 |Q|, dense blocks
  /// symmetric); throws std::invalid_argument naming the block. Positive definiteness of dense blocks
  /// is checked by the solver's factorization.
  void validate() const;

 private:
  struct Block {
    BlockKind kind;
    int size;
    int offset;
    int rank;
    int data_offset;  // into data_: dense (size*size) | diag (size) | d (size), U (rank*size), Q (rank*rank)
  };
  const Block& block(int i) const;
  int n_ = 0;
  std::vector<Block> blocks_;
  std::vector<double> data_;
};

}  // namespace locoqp
