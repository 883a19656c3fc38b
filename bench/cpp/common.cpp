#include <Eigen/Cholesky>

#include <cmath>
#include <stdexcept>

#include "peer.hpp"

namespace lqbench {

bool g_two_sided_rows = true;

Eigen::MatrixXd paddedRows(const Qp& q) {
  Eigen::MatrixXd C = Eigen::MatrixXd::Zero(q.C.rows(), q.n());
  C.leftCols(q.C.cols()) = q.C;
  return C;
}

double touch(const double* data, Eigen::Index size) {
  double s = 0.0;
  for (Eigen::Index i = 0; i < size; ++i)
    if (std::isfinite(data[i])) s += data[i];
  return s;
}

Eigen::MatrixXd upperCholeskyFactor(const locoqp::BlockDiagonalHessian& W) {
  const Eigen::MatrixXd dense = W.toDense();
  Eigen::MatrixXd U = Eigen::MatrixXd::Zero(W.size(), W.size());
  for (int i = 0; i < W.numBlocks(); ++i) {
    const int o = W.blockOffset(i), s = W.blockSize(i);
    Eigen::LLT<Eigen::MatrixXd> llt(dense.block(o, o, s, s));
    if (llt.info() != Eigen::Success) throw std::runtime_error("W is not positive definite");
    U.block(o, o, s, s) = llt.matrixU();
  }
  return U;
}

Eigen::MatrixXd inverseCholeskyFactor(const locoqp::BlockDiagonalHessian& W) {
  const Eigen::MatrixXd U = upperCholeskyFactor(W);
  Eigen::MatrixXd Uinv = Eigen::MatrixXd::Zero(W.size(), W.size());
  for (int i = 0; i < W.numBlocks(); ++i) {
    const int o = W.blockOffset(i), s = W.blockSize(i);
    Uinv.block(o, o, s, s) = U.block(o, o, s, s).triangularView<Eigen::Upper>().solve(Eigen::MatrixXd::Identity(s, s));
  }
  return Uinv;
}

}  // namespace lqbench
