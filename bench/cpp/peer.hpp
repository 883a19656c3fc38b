#pragma once
/// @file
/// One solver in the harness. Per tick the harness calls prepare(qp) (not timed: converts the QP into
/// the solver's input format and reads it once, so it is in cache as in a controller that has just built
/// it; allocates a solver object when the problem's shape changed), then solve() (timed: the solver's own
/// API calls on that input: init / update / hot start / solve). Every peer keeps its solver object from
/// tick to tick, so it is warm-started with what its API accepts (see each peer's comment).

#include <Eigen/Core>

#include <memory>
#include <string>
#include <vector>

#include "qp_sequence_file.hpp"

namespace lqbench {

constexpr double kBig = 1e20;  ///< "infinity" for solvers that want finite bounds

class Peer {
 public:
  virtual ~Peer() = default;
  virtual std::string name() const = 0;
  /// Forgets every warm start (called before each repeat of the sequence).
  virtual void reset() = 0;
  virtual void prepare(const Qp& qp) = 0;
  /// Returns true if the solver reports success; its point is then in z().
  virtual bool solve() = 0;
  virtual const Eigen::VectorXd& z() const = 0;
};

using PeerList = std::vector<std::unique_ptr<Peer>>;

/// Sum of the finite entries (reads an input once, and keeps the compiler from skipping the read).
double touch(const double* data, Eigen::Index size);
inline double touch(const Eigen::MatrixXd& m) { return touch(m.data(), m.size()); }
inline double touch(const RowMatrix& m) { return touch(m.data(), m.size()); }
inline double touch(const Eigen::VectorXd& v) { return touch(v.data(), v.size()); }

/// Whether the peers that take two-sided rows natively (locoqp's solveTwoSided, DAQP, ProxQP, qpOASES) get
/// the QP's rows in that form (Qp::two_sided) instead of the one-sided P z <= f (harness flag --rows).
extern bool g_two_sided_rows;
inline bool useTwoSided(const Qp& q) { return g_two_sided_rows && q.two_sided; }
/// [C 0] (C padded with zero columns to n) for a peer that needs full rows.
Eigen::MatrixXd paddedRows(const Qp& q);

/// Each factory appends its solvers (with their tolerance) to the list.
void addLocoqpPeers(PeerList& peers);
void addProxqpPeer(PeerList& peers, double eps_abs);
void addQpoasesPeer(PeerList& peers, double termination_tolerance);
void addEiquadprogPeers(PeerList& peers);
void addDaqpPeers(PeerList& peers, double primal_tolerance);
void addCvxpygenPeer(PeerList& peers, double eps);

/// Inverse of the upper Cholesky factor of W (W = U'U, returns U^-1, upper triangular), block by block.
Eigen::MatrixXd inverseCholeskyFactor(const locoqp::BlockDiagonalHessian& W);
/// The upper Cholesky factor U of W (W = U'U), block by block.
Eigen::MatrixXd upperCholeskyFactor(const locoqp::BlockDiagonalHessian& W);

}  // namespace lqbench
