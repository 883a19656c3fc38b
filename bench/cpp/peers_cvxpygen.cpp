// cvxpygen (the modern CVXGEN): the OSQP-based C solver it generated for the recorded Talos QP with W's
// structure as parameters (bench/cvxpygen_codegen.py: sqrt(d) of the low-rank-plus-diagonal block, its
// M0 = Q^1/2 U, sqrt of the diagonal blocks; A padded to the largest number of equalities with zero
// rows). Timed: every cpg_update_* call of the tick (all parameter entries) and cpg_solve(); the generated
// solver warm-starts OSQP from its previous solution. A tick whose sizes or block structure differ from the
// generated ones is a failure of this solver (none on the recorded Talos sequence).
extern "C" {
#include "cpg_solve.h"
#include "cpg_workspace.h"
}

#include <Eigen/Eigenvalues>

#include <cstring>

#include "peer.hpp"

namespace lqbench {
namespace {

constexpr int kS0 = 38, kS1 = 32, kS2 = 24, kRank = 2, kMaxEq = 30, kIneq = 64, kN = kS0 + kS1 + kS2;

class CvxpygenPeer : public Peer {
 public:
  explicit CvxpygenPeer(double eps) : eps_(eps) {}
  std::string name() const override { return "cvxpygen (generated OSQP C)"; }
  void reset() override {
    cpg_set_solver_default_settings();
    cpg_set_solver_eps_abs(eps_);
    cpg_set_solver_eps_rel(eps_);
  }
  void prepare(const Qp& q) override {
    using locoqp::BlockDiagonalHessian;
    const auto& W = q.W;
    fits_ = q.n() == kN && q.nEq() <= kMaxEq && q.nIneq() == kIneq && W.numBlocks() == 3 &&
            W.kind(0) == BlockDiagonalHessian::BlockKind::LowRankPlusDiagonal && W.blockSize(0) == kS0 &&
            W.blockRank(0) == kRank && W.kind(1) == BlockDiagonalHessian::BlockKind::Diagonal &&
            W.blockSize(1) == kS1 && W.kind(2) == BlockDiagonalHessian::BlockKind::Diagonal && W.blockSize(2) == kS2;
    if (!fits_) return;
    sd0_ = W.diagonal(0).cwiseSqrt(), sd1_ = W.diagonal(1).cwiseSqrt(), sd2_ = W.diagonal(2).cwiseSqrt();
    Eigen::SelfAdjointEigenSolver<Eigen::MatrixXd> es(W.lowRankQ(0));
    const Eigen::MatrixXd sqrtQ = es.eigenvectors() * es.eigenvalues().cwiseMax(0.0).cwiseSqrt().asDiagonal() *
                                  es.eigenvectors().transpose();
    M0_ = sqrtQ * W.lowRankU(0);  // column-major, as cvxpy flattens parameters
    A_.setZero(kMaxEq, kN);
    A_.topRows(q.nEq()) = q.A;
    b_.setZero(kMaxEq);
    b_.head(q.nEq()) = q.b;
    P_ = q.P, f_ = q.f.cwiseMin(kBig), lb_ = q.lb.cwiseMax(-kBig), ub_ = q.ub.cwiseMin(kBig), g_ = q.g;
    touch(sd0_), touch(sd1_), touch(sd2_), touch(M0_), touch(A_), touch(b_), touch(P_), touch(f_), touch(lb_),
        touch(ub_), touch(g_);
  }
  bool solve() override {
    if (!fits_) return false;
    update(cpg_update_g, g_), update(cpg_update_sd0, sd0_), update(cpg_update_M0, M0_);
    update(cpg_update_sd1, sd1_), update(cpg_update_sd2, sd2_), update(cpg_update_A, A_);
    update(cpg_update_b, b_), update(cpg_update_P, P_), update(cpg_update_f, f_);
    update(cpg_update_lb, lb_), update(cpg_update_ub, ub_);
    cpg_solve();
    z_.resize(kN);
    std::memcpy(z_.data(), CPG_Result.prim->z0, sizeof(double) * kS0);
    std::memcpy(z_.data() + kS0, CPG_Result.prim->z1, sizeof(double) * kS1);
    std::memcpy(z_.data() + kS0 + kS1, CPG_Result.prim->z2, sizeof(double) * kS2);
    return std::strcmp(CPG_Result.info->status, "solved") == 0;
  }
  const Eigen::VectorXd& z() const override { return z_; }

 private:
  template <class Fn, class M>
  static void update(Fn fn, const M& values) {
    for (Eigen::Index i = 0; i < values.size(); ++i) fn(static_cast<cpg_int>(i), values.data()[i]);
  }
  double eps_;
  bool fits_ = false;
  Eigen::VectorXd sd0_, sd1_, sd2_, b_, f_, lb_, ub_, g_, z_;
  Eigen::MatrixXd M0_, A_, P_;
};

}  // namespace

void addCvxpygenPeer(PeerList& peers, double eps) { peers.push_back(std::make_unique<CvxpygenPeer>(eps)); }

}  // namespace lqbench
