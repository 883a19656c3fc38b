#pragma once
/// @file
/// Reader of the LQPSEQ01 QP-sequence file written by locoqp.bench.export.write_binary (format in that
/// module's doc): one QP per control tick,
///     minimize 1/2 z'Wz + g'z  s.t.  A z = b,  P z <= f,  lb <= z <= ub,
/// with W block diagonal (dense, diagonal and diag(d) + U'QU blocks) and +-inf for absent rows/sides.

#include <Eigen/Core>

#include <string>
#include <vector>

#include "locoqp/solver/block_diagonal_hessian.hpp"

namespace lqbench {

using RowMatrix = Eigen::Matrix<double, Eigen::Dynamic, Eigen::Dynamic, Eigen::RowMajor>;

struct Qp {
  locoqp::BlockDiagonalHessian W;
  Eigen::VectorXd g, b, f, lb, ub;
  Eigen::MatrixXd A, P;
  /// The same inequality rows as two-sided rows lo <= C z <= hi, when P = [C 0; -C 0] exactly (the
  /// controller's torque limits: upper and lower side of each row); C keeps the columns up to the last
  /// nonzero one (the rest of P is zero). Filled by detectTwoSidedRows; empty (two_sided false) otherwise.
  bool two_sided = false;
  Eigen::MatrixXd C;
  Eigen::VectorXd lo, hi;
  int n() const { return static_cast<int>(g.size()); }
  int nEq() const { return static_cast<int>(b.size()); }
  int nIneq() const { return static_cast<int>(f.size()); }
};

/// Sets qp.two_sided, C, lo, hi if the rows of qp.P are pairs of exact negations (see Qp).
void detectTwoSidedRows(Qp& qp);

/// Reads every QP of the file; throws std::runtime_error naming the file on a bad magic or a short read.
std::vector<Qp> readQpSequence(const std::string& path);

}  // namespace lqbench
