// eiquadprog (C++, eiquadprog wheel), EiquadprogFast: Goldfarb-Idnani dual active set, no warm start in
// its API (each solve starts from the unconstrained minimizer). Two rows: it factors W itself, and it is
// given the inverse Cholesky factor U^-1 of W (W = U'U; is_inverse_provided_), computed block by block
// from the structured Hessian outside the timed call (the information locoqp's structured row has; its
// cost is not charged to eiquadprog). Bounds become inequality rows; absent rows are left out.
// eiquadprog 1.3.2 bug, worked around here: with is_inverse_provided_ its unconstrained minimizer has the
// wrong sign (x = +J J' g0 instead of -J J' g0; on min 2|x|^2 + (1, 2)'x it returns (0.25, 0.5) against
// (-0.25, -0.5) when it factors W itself). g0 enters nothing else but the reported objective, so this
// row passes -g; every point it returns is still checked by the KKT rule.
#include <eiquadprog/eiquadprog-fast.hpp>

#include <array>
#include <cmath>

#include "peer.hpp"

namespace lqbench {
namespace {

namespace eq = eiquadprog::solvers;

class EiquadprogPeer : public Peer {
 public:
  explicit EiquadprogPeer(bool factor_given) : factor_given_(factor_given) {}
  std::string name() const override {
    return factor_given_ ? "eiquadprog (C++, given chol(W)^-1)" : "eiquadprog (C++)";
  }
  void reset() override { shape_ = {-1, -1, -1}; }
  void prepare(const Qp& q) override {
    const int n = q.n();
    int rows = 0;
    for (int i = 0; i < q.nIneq(); ++i) rows += std::isfinite(q.f[i]);
    for (int j = 0; j < n; ++j) rows += std::isfinite(q.lb[j]) + std::isfinite(q.ub[j]);
    CI_.setZero(rows, n);
    ci0_.resize(rows);
    int r = 0;
    for (int i = 0; i < q.nIneq(); ++i)
      if (std::isfinite(q.f[i])) CI_.row(r) = -q.P.row(i), ci0_[r++] = q.f[i];  // f - P z >= 0
    for (int j = 0; j < n; ++j) {
      if (std::isfinite(q.lb[j])) CI_(r, j) = 1.0, ci0_[r++] = -q.lb[j];  // z - lb >= 0
      if (std::isfinite(q.ub[j])) CI_(r, j) = -1.0, ci0_[r++] = q.ub[j];  // ub - z >= 0
    }
    const std::array<int, 3> shape{n, q.nEq(), rows};
    if (shape != shape_) {
      solver_.reset(n, q.nEq(), rows);
      shape_ = shape;
    }
    H_ = q.W.toDense();
    g_ = factor_given_ ? Eigen::VectorXd(-q.g) : q.g;
    CE_ = q.A, ce0_ = -q.b;
    if (factor_given_) {
      solver_.m_J = inverseCholeskyFactor(q.W);
      solver_.is_inverse_provided_ = true;
      touch(solver_.m_J);
    }
    touch(H_), touch(g_), touch(CE_), touch(ce0_), touch(CI_), touch(ci0_);
    z_.resize(n);
  }
  bool solve() override {
    return solver_.solve_quadprog(H_, g_, CE_, ce0_, CI_, ci0_, z_) == eq::EIQUADPROG_FAST_OPTIMAL;
  }
  const Eigen::VectorXd& z() const override { return z_; }

 private:
  bool factor_given_;
  std::array<int, 3> shape_{-1, -1, -1};
  eq::EiquadprogFast solver_;
  Eigen::MatrixXd H_, CE_, CI_;
  Eigen::VectorXd g_, ce0_, ci0_, z_;
};

}  // namespace

void addEiquadprogPeers(PeerList& peers) {
  peers.push_back(std::make_unique<EiquadprogPeer>(false));
  peers.push_back(std::make_unique<EiquadprogPeer>(true));
}

}  // namespace lqbench
