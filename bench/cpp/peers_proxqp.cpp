// ProxQP, dense C++ API (proxsuite headers). One QP object per problem shape; each tick update() then
// solve(), warm-started from the previous tick's primal-dual point (WARM_START_WITH_PREVIOUS_RESULT).
// Bounds go to ProxQP's box constraints; absent rows and sides are +-1e20. Two-sided rows (harness --rows
// two) are ProxQP's l <= C x <= u.
#include <proxsuite/proxqp/dense/dense.hpp>

#include "peer.hpp"

namespace lqbench {
namespace {

namespace pq = proxsuite::proxqp;

class ProxqpPeer : public Peer {
 public:
  explicit ProxqpPeer(double eps) : eps_(eps) {}
  std::string name() const override { return "ProxQP (C++ dense)"; }
  void reset() override { qp_.reset(); }
  void prepare(const Qp& q) override {
    const bool two = useTwoSided(q);
    const int n_in = two ? static_cast<int>(q.C.rows()) : q.nIneq();
    if (!qp_ || q.n() != n_ || q.nEq() != n_eq_ || n_in != n_in_) {
      n_ = q.n(), n_eq_ = q.nEq(), n_in_ = n_in;
      qp_ = std::make_unique<pq::dense::QP<double>>(n_, n_eq_, n_in_, true);
      qp_->settings.eps_abs = eps_;
      qp_->settings.eps_rel = 0.0;
      qp_->settings.verbose = false;
      qp_->settings.initial_guess = pq::InitialGuessStatus::WARM_START_WITH_PREVIOUS_RESULT;
      initialized_ = false;
    }
    H_ = q.W.toDense();
    g_ = q.g, A_ = q.A, b_ = q.b;
    if (two) {
      C_ = paddedRows(q);
      u_ = q.hi.cwiseMin(kBig);
      l_ = q.lo.cwiseMax(-kBig);
    } else {
      C_ = q.P;
      u_ = q.f.cwiseMin(kBig);
      l_ = Eigen::VectorXd::Constant(n_in_, -kBig);
    }
    lb_ = q.lb.cwiseMax(-kBig), ub_ = q.ub.cwiseMin(kBig);
    touch(H_), touch(g_), touch(A_), touch(b_), touch(C_), touch(l_), touch(u_), touch(lb_), touch(ub_);
  }
  bool solve() override {
    if (!initialized_) {
      qp_->init(H_, g_, A_, b_, C_, l_, u_, lb_, ub_);
      initialized_ = true;
    } else {
      qp_->update(H_, g_, A_, b_, C_, l_, u_, lb_, ub_);
    }
    qp_->solve();
    return qp_->results.info.status == pq::QPSolverOutput::PROXQP_SOLVED;
  }
  const Eigen::VectorXd& z() const override { return qp_->results.x; }

 private:
  double eps_;
  int n_ = -1, n_eq_ = -1, n_in_ = -1;
  bool initialized_ = false;
  std::unique_ptr<pq::dense::QP<double>> qp_;
  Eigen::MatrixXd H_, A_, C_;
  Eigen::VectorXd g_, b_, l_, u_, lb_, ub_;
};

}  // namespace

void addProxqpPeer(PeerList& peers, double eps_abs) { peers.push_back(std::make_unique<ProxqpPeer>(eps_abs)); }

}  // namespace lqbench
