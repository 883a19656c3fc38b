// locoqp's C++ QpSolver, the call the controller makes, twice: with the structured Hessian the controller
// builds (low-rank-plus-diagonal and diagonal blocks), and with the same W as one plain dense block (what a
// user passing their own dense QP gives it). Warm start: the solver's own (previous tick's active set).
// Two-sided rows (harness --rows two): solveTwoSided with C over its nonzero columns. A third row, the
// structured W with QpSettings::warm_start_recall = 0 (every size change starts from the previous tick's
// set, as before the recall), measures the recall side by side.
#include "locoqp/solver/qp_solver.hpp"
#include "peer.hpp"

namespace lqbench {
namespace {

class LocoqpPeer : public Peer {
 public:
  explicit LocoqpPeer(bool dense, bool recall = true)
      : dense_(dense), recall_(recall), solver_(kMaxVars, kMaxEq, kMaxIneq, settings(recall)) {}
  std::string name() const override {
    return dense_ ? "locoqp (C++, dense W)" : recall_ ? "locoqp (C++, structured W)" : "locoqp (C++, structured W, no recall)";
  }
  void reset() override { solver_.reset(); }
  void prepare(const Qp& qp) override {
    qp_ = &qp;
    if (dense_) {
      if (W_.size() != qp.n()) {
        W_.clear();
        W_.addDenseBlock(qp.n());
      }
      W_.setDense(0, qp.W.toDense());
      touch(W_.dense(0).data(), W_.dense(0).size());
    } else {
      touch(qp.W.toDense());
    }
    touch(qp.g), touch(qp.A), touch(qp.b), touch(qp.lb), touch(qp.ub);
    if (useTwoSided(qp)) touch(qp.C), touch(qp.lo), touch(qp.hi);
    else touch(qp.P), touch(qp.f);
  }
  bool solve() override {
    const Qp& q = *qp_;
    const locoqp::BlockDiagonalHessian& W = dense_ ? W_ : q.W;
    const locoqp::QpResult& r = useTwoSided(q) ? solver_.solveTwoSided(W, q.g, q.A, q.b, q.C, q.lo, q.hi, q.lb, q.ub)
                                               : solver_.solve(W, q.g, q.A, q.b, q.P, q.f, q.lb, q.ub);
    z_ = r.z();  // capacity-sized storage reused: no allocation after the first tick
    return r.status == locoqp::QpStatus::Optimal;
  }
  const Eigen::VectorXd& z() const override { return z_; }

 private:
  static constexpr int kMaxVars = 200, kMaxEq = 100, kMaxIneq = 200;
  static locoqp::QpSettings settings(bool recall) {
    locoqp::QpSettings s;
    if (!recall) s.warm_start_recall = 0;
    return s;
  }
  bool dense_, recall_;
  locoqp::QpSolver solver_;
  locoqp::BlockDiagonalHessian W_;
  const Qp* qp_ = nullptr;
  Eigen::VectorXd z_;
};

}  // namespace

void addLocoqpPeers(PeerList& peers) {
  peers.push_back(std::make_unique<LocoqpPeer>(false));
  peers.push_back(std::make_unique<LocoqpPeer>(true));
  peers.push_back(std::make_unique<LocoqpPeer>(false, false));
}

}  // namespace lqbench
