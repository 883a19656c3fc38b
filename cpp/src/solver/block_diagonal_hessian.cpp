#include "locoqp/solver/block_diagonal_hessian.hpp"

#include <Eigen/Eigenvalues>

#include <cmath>
#include <stdexcept>
#include <string>

namespace locoqp {

namespace {
std::string blockName(int i) { return "W block " + std::to_string(i); }
}  // namespace

const BlockDiagonalHessian::Block& BlockDiagonalHessian::block(int i) const {
  if (i < 0 || i >= numBlocks())
    throw std::invalid_argument("BlockDiagonalHessian: block index " + std::to_string(i) + " out of range [0, " +
                                std::to_string(numBlocks()) + ")");
  return blocks_[i];
}

int BlockDiagonalHessian::addDenseBlock(int size) {
  if (size <= 0) throw std::invalid_argument("BlockDiagonalHessian::addDenseBlock: size must be positive, got " + std::to_string(size));
  Block b{BlockKind::Dense, size, n_, 0, static_cast<int>(data_.size())};
  data_.resize(data_.size() + static_cast<size_t>(size) * size, 0.0);
  for (int i = 0; i < size; ++i) data_[b.data_offset + i * size + i] = 1.0;
  blocks_.push_back(b);
  n_ += size;
  return numBlocks() - 1;
}

int BlockDiagonalHessian::addDiagonalBlock(int size) {
  if (size <= 0) throw std::invalid_argument("BlockDiagonalHessian::addDiagonalBlock: size must be positive, got " + std::to_string(size));
  Block b{BlockKind::Diagonal, size, n_, 0, static_cast<int>(data_.size())};
  data_.resize(data_.size() + size, 1.0);
  blocks_.push_back(b);
  n_ += size;
  return numBlocks() - 1;
}

int BlockDiagonalHessian::addLowRankPlusDiagonalBlock(int size, int rank) {
  if (size <= 0)
    throw std::invalid_argument("BlockDiagonalHessian::addLowRankPlusDiagonalBlock: size must be positive, got " + std::to_string(size));
  if (rank <= 0)
    throw std::invalid_argument("BlockDiagonalHessian::addLowRankPlusDiagonalBlock: rank must be positive, got " + std::to_string(rank));
  Block b{BlockKind::LowRankPlusDiagonal, size, n_, rank, static_cast<int>(data_.size())};
  data_.resize(data_.size() + size, 1.0);
  data_.resize(data_.size() + static_cast<size_t>(rank) * size + static_cast<size_t>(rank) * rank, 0.0);
  blocks_.push_back(b);
  n_ += size;
  return numBlocks() - 1;
}

void BlockDiagonalHessian::clear() {
  blocks_.clear();
  data_.clear();
  n_ = 0;
}

BlockDiagonalHessian::BlockKind BlockDiagonalHessian::kind(int i) const { return block(i).kind; }
int BlockDiagonalHessian::blockSize(int i) const { return block(i).size; }
int BlockDiagonalHessian::blockOffset(int i) const { return block(i).offset; }
int BlockDiagonalHessian::blockRank(int i) const { return block(i).rank; }

namespace {
void requireKind(const char* what, int i, BlockDiagonalHessian::BlockKind actual, bool ok) {
  if (!ok)
    throw std::invalid_argument(std::string("BlockDiagonalHessian::") + what + ": block " + std::to_string(i) +
                                " has the wrong kind (" +
                                (actual == BlockDiagonalHessian::BlockKind::Dense      ? "Dense"
                                 : actual == BlockDiagonalHessian::BlockKind::Diagonal ? "Diagonal"
                                                                                       : "LowRankPlusDiagonal") +
                                ")");
}
}  // namespace

Eigen::Map<Eigen::MatrixXd> BlockDiagonalHessian::dense(int i) {
  const Block& b = block(i);
  requireKind("dense", i, b.kind, b.kind == BlockKind::Dense);
  return {data_.data() + b.data_offset, b.size, b.size};
}
Eigen::Map<const Eigen::MatrixXd> BlockDiagonalHessian::dense(int i) const {
  const Block& b = block(i);
  requireKind("dense", i, b.kind, b.kind == BlockKind::Dense);
  return {data_.data() + b.data_offset, b.size, b.size};
}
Eigen::Map<Eigen::VectorXd> BlockDiagonalHessian::diagonal(int i) {
  const Block& b = block(i);
  requireKind("diagonal", i, b.kind, b.kind != BlockKind::Dense);
  return {data_.data() + b.data_offset, b.size};
}
Eigen::Map<const Eigen::VectorXd> BlockDiagonalHessian::diagonal(int i) const {
  const Block& b = block(i);
  requireKind("diagonal", i, b.kind, b.kind != BlockKind::Dense);
  return {data_.data() + b.data_offset, b.size};
}
Eigen::Map<Eigen::MatrixXd> BlockDiagonalHessian::lowRankU(int i) {
  const Block& b = block(i);
  requireKind("lowRankU", i, b.kind, b.kind == BlockKind::LowRankPlusDiagonal);
  return {data_.data() + b.data_offset + b.size, b.rank, b.size};
}
Eigen::Map<const Eigen::MatrixXd> BlockDiagonalHessian::lowRankU(int i) const {
  const Block& b = block(i);
  requireKind("lowRankU", i, b.kind, b.kind == BlockKind::LowRankPlusDiagonal);
  return {data_.data() + b.data_offset + b.size, b.rank, b.size};
}
Eigen::Map<Eigen::MatrixXd> BlockDiagonalHessian::lowRankQ(int i) {
  const Block& b = block(i);
  requireKind("lowRankQ", i, b.kind, b.kind == BlockKind::LowRankPlusDiagonal);
  return {data_.data() + b.data_offset + b.size + b.rank * b.size, b.rank, b.rank};
}
Eigen::Map<const Eigen::MatrixXd> BlockDiagonalHessian::lowRankQ(int i) const {
  const Block& b = block(i);
  requireKind("lowRankQ", i, b.kind, b.kind == BlockKind::LowRankPlusDiagonal);
  return {data_.data() + b.data_offset + b.size + b.rank * b.size, b.rank, b.rank};
}

namespace {
void requireShape(const char* what, const char* arg, int i, Eigen::Index rows, Eigen::Index cols, Eigen::Index er,
                  Eigen::Index ec) {
  if (rows != er || cols != ec)
    throw std::invalid_argument(std::string("BlockDiagonalHessian::") + what + ": " + arg + " of block " + std::to_string(i) +
                                " is " + std::to_string(rows) + " x " + std::to_string(cols) + ", expected " +
                                std::to_string(er) + " x " + std::to_string(ec));
}
}  // namespace

void BlockDiagonalHessian::setDense(int i, const Eigen::Ref<const Eigen::MatrixXd>& M) {
  auto D = dense(i);
  requireShape("setDense", "M", i, M.rows(), M.cols(), D.rows(), D.cols());
  D = M;
}
void BlockDiagonalHessian::setDiagonal(int i, const Eigen::Ref<const Eigen::VectorXd>& d) {
  const Block& b = block(i);
  requireKind("setDiagonal", i, b.kind, b.kind == BlockKind::Diagonal);
  auto D = diagonal(i);
  requireShape("setDiagonal", "d", i, d.size(), 1, D.size(), 1);
  D = d;
}
void BlockDiagonalHessian::setLowRank(int i, const Eigen::Ref<const Eigen::VectorXd>& d,
                                      const Eigen::Ref<const Eigen::MatrixXd>& U, const Eigen::Ref<const Eigen::MatrixXd>& Q) {
  auto D = diagonal(i);
  auto Um = lowRankU(i);
  auto Qm = lowRankQ(i);
  requireShape("setLowRank", "d", i, d.size(), 1, D.size(), 1);
  requireShape("setLowRank", "U", i, U.rows(), U.cols(), Um.rows(), Um.cols());
  requireShape("setLowRank", "Q", i, Q.rows(), Q.cols(), Qm.rows(), Qm.cols());
  D = d;
  Um = U;
  Qm = Q;
}

namespace {
void checkSquareSymmetricFinite(const Eigen::Ref<const Eigen::MatrixXd>& W) {
  if (W.rows() != W.cols())
    throw std::invalid_argument("W is " + std::to_string(W.rows()) + " x " + std::to_string(W.cols()) + ", expected a square matrix");
  if (!W.allFinite()) throw std::invalid_argument("W has non-finite entries (NaN or inf)");
  const double scale = W.size() > 0 ? W.cwiseAbs().maxCoeff() : 0.0;  // (maxCoeff of an empty matrix is undefined)
  const Eigen::Index n = W.rows();
  for (Eigen::Index j = 0; j < n; ++j)
    for (Eigen::Index i = j + 1; i < n; ++i)
      if (std::abs(W(i, j) - W(j, i)) > 1e-12 * scale)
        throw std::invalid_argument("W is not symmetric: W[" + std::to_string(i) + ", " + std::to_string(j) + "] = " +
                                    std::to_string(W(i, j)) + " but W[" + std::to_string(j) + ", " + std::to_string(i) +
                                    "] = " + std::to_string(W(j, i)));
}
}  // namespace

BlockDiagonalHessian BlockDiagonalHessian::fromDense(const Eigen::Ref<const Eigen::MatrixXd>& W) {
  checkSquareSymmetricFinite(W);
  const int n = static_cast<int>(W.rows());
  BlockDiagonalHessian H;
  // reach[j]: last row i >= j with W(i, j) != 0 (lower triangle; W is symmetric).
  int start = 0, end = 0;
  int diag_run_start = -1;  // start of a run of 1 x 1 / diagonal blocks not yet emitted
  auto flushDiag = [&](int upto) {
    if (diag_run_start >= 0 && upto > diag_run_start) {
      H.addDiagonalBlock(upto - diag_run_start);
    }
    diag_run_start = -1;
  };
  for (int j = 0; j < n; ++j) {
    int reach = j;
    for (int i = n - 1; i > j; --i)
      if (W(i, j) != 0.0) {
        reach = i;
        break;
      }
    if (reach > end) end = reach;
    if (j == end) {
      // block [start, end]
      bool is_diag = true;
      for (int c = start; c <= end && is_diag; ++c)
        for (int r = c + 1; r <= end; ++r)
          if (W(r, c) != 0.0) {
            is_diag = false;
            break;
          }
      if (is_diag) {
        if (diag_run_start < 0) diag_run_start = start;
      } else {
        flushDiag(start);
        H.addDenseBlock(end - start + 1);
      }
      start = end = j + 1;
    }
  }
  flushDiag(n);
  H.setFromDense(W);
  return H;
}

void BlockDiagonalHessian::setFromDense(const Eigen::Ref<const Eigen::MatrixXd>& W) {
  if (W.rows() != n_ || W.cols() != n_)
    throw std::invalid_argument("W is " + std::to_string(W.rows()) + " x " + std::to_string(W.cols()) + ", expected " +
                                std::to_string(n_) + " x " + std::to_string(n_));
  for (int i = 0; i < numBlocks(); ++i) {
    const Block& b = blocks_[i];
    if (b.kind == BlockKind::LowRankPlusDiagonal)
      throw std::invalid_argument("BlockDiagonalHessian::setFromDense: block " + std::to_string(i) +
                                  " is LowRankPlusDiagonal; a dense matrix cannot be split into diag(d) + U'QU");
  }
  // Everything outside the blocks (and off the diagonal of Diagonal blocks) must be zero.
  for (int i = 0; i < numBlocks(); ++i) {
    const Block& b = blocks_[i];
    for (int c = b.offset; c < b.offset + b.size; ++c) {
      for (int r = 0; r < n_; ++r) {
        const bool inside = r >= b.offset && r < b.offset + b.size && (b.kind == BlockKind::Dense || r == c);
        if (!inside && W(r, c) != 0.0)
          throw std::invalid_argument("W[" + std::to_string(r) + ", " + std::to_string(c) + "] = " + std::to_string(W(r, c)) +
                                      " is outside the block-diagonal structure");
      }
    }
    if (b.kind == BlockKind::Dense)
      dense(i) = W.block(b.offset, b.offset, b.size, b.size);
    else
      diagonal(i) = W.diagonal().segment(b.offset, b.size);
  }
}

void BlockDiagonalHessian::toDense(Eigen::Ref<Eigen::MatrixXd> out) const {
  if (out.rows() != n_ || out.cols() != n_)
    throw std::invalid_argument("BlockDiagonalHessian::toDense: out is " + std::to_string(out.rows()) + " x " +
                                std::to_string(out.cols()) + ", expected " + std::to_string(n_) + " x " + std::to_string(n_));
  out.setZero();
  for (int i = 0; i < numBlocks(); ++i) {
    const Block& b = blocks_[i];
    auto blk = out.block(b.offset, b.offset, b.size, b.size);
    switch (b.kind) {
      case BlockKind::Dense: blk = dense(i); break;
      case BlockKind::Diagonal: blk.diagonal() = diagonal(i); break;
      case BlockKind::LowRankPlusDiagonal:
        blk.noalias() = lowRankU(i).transpose() * lowRankQ(i) * lowRankU(i);
        blk.diagonal() += diagonal(i);
        break;
    }
  }
}

Eigen::MatrixXd BlockDiagonalHessian::toDense() const {
  Eigen::MatrixXd out(n_, n_);
  toDense(out);
  return out;
}

void BlockDiagonalHessian::multiply(const Eigen::Ref<const Eigen::VectorXd>& x, Eigen::Ref<Eigen::VectorXd> y) const {
  if (x.size() != n_ || y.size() != n_)
    throw std::invalid_argument("BlockDiagonalHessian::multiply: x and y must have n = " + std::to_string(n_) + " entries");
  for (int i = 0; i < numBlocks(); ++i) {
    const Block& b = blocks_[i];
    auto xs = x.segment(b.offset, b.size);
    auto ys = y.segment(b.offset, b.size);
    switch (b.kind) {
      case BlockKind::Dense: ys.noalias() = dense(i).selfadjointView<Eigen::Lower>() * xs; break;
      case BlockKind::Diagonal: ys = diagonal(i).cwiseProduct(xs); break;
      case BlockKind::LowRankPlusDiagonal: {
        const auto U = lowRankU(i);
        const auto Q = lowRankQ(i);
        ys = diagonal(i).cwiseProduct(xs);
        for (int r = 0; r < b.rank; ++r) {
          double s = 0.0;
          for (int c = 0; c < b.rank; ++c) s += Q(r, c) * U.row(c).dot(xs);
          ys += s * U.row(r).transpose();
        }
        break;
      }
    }
  }
}

void BlockDiagonalHessian::validate() const {
  for (int i = 0; i < numBlocks(); ++i) {
    const Block& b = blocks_[i];
    switch (b.kind) {
      case BlockKind::Dense: {
        const auto M = dense(i);
        if (!M.allFinite()) throw std::invalid_argument(blockName(i) + " (dense) has non-finite entries");
        const double scale = M.cwiseAbs().maxCoeff();
        for (int c = 0; c < b.size; ++c)
          for (int r = c + 1; r < b.size; ++r)
            if (std::abs(M(r, c) - M(c, r)) > 1e-12 * scale)
              throw std::invalid_argument(blockName(i) + " (dense) is not symmetric");
        for (int c = 0; c < b.size; ++c)
          if (!(M(c, c) > 0.0))
            throw std::invalid_argument(blockName(i) + " (dense) is not positive definite: diagonal entry " +
                                        std::to_string(c) + " is " + std::to_string(M(c, c)));
        break;
      }
      case BlockKind::Diagonal:
      case BlockKind::LowRankPlusDiagonal: {
        const auto d = diagonal(i);
        for (int c = 0; c < b.size; ++c)
          if (!(d[c] > 0.0) || !std::isfinite(d[c]))
            throw std::invalid_argument(blockName(i) + ": diagonal entry " + std::to_string(c) + " is " + std::to_string(d[c]) +
                                        ", expected a finite positive number");
        if (b.kind == BlockKind::LowRankPlusDiagonal) {
          const auto U = lowRankU(i);
          const auto Q = lowRankQ(i);
          if (!U.allFinite()) throw std::invalid_argument(blockName(i) + ": U has non-finite entries");
          if (!Q.allFinite()) throw std::invalid_argument(blockName(i) + ": Q has non-finite entries");
          const double scale = Q.cwiseAbs().maxCoeff();
          for (int c = 0; c < b.rank; ++c)
            for (int r = c + 1; r < b.rank; ++r)
              if (std::abs(Q(r, c) - Q(c, r)) > 1e-12 * scale) throw std::invalid_argument(blockName(i) + ": Q is not symmetric");
        }
        break;
      }
    }
  }
}

}  // namespace locoqp
