// qpOASES (C++, cmeel-qpoases wheel): SQProblem, whose hotstart() takes a new Hessian and constraint
// matrix and starts from the previous tick's working set. A failed hot start falls back to a cold init()
// within the same (timed) tick; a new problem shape starts cold. Default options (reliable settings),
// no printing; terminationTolerance from bench/tune_tolerances.py. Two-sided rows (harness --rows two) are
// qpOASES's lbA <= A x <= ubA.
#include <qpOASES.hpp>

#include "peer.hpp"

namespace lqbench {
namespace {

class QpoasesPeer : public Peer {
 public:
  explicit QpoasesPeer(double tol) : tol_(tol) {}
  std::string name() const override { return "qpOASES (C++ SQProblem, hot start)"; }
  void reset() override { sq_.reset(); }
  void prepare(const Qp& q) override {
    const bool two = useTwoSided(q);
    const int ni = two ? static_cast<int>(q.C.rows()) : q.nIneq(), nc = q.nEq() + ni;
    if (!sq_ || q.n() != n_ || nc != nc_) {
      n_ = q.n(), nc_ = nc;
      sq_ = std::make_unique<qpOASES::SQProblem>(n_, nc_);
      qpOASES::Options opt;
      opt.setToDefault();
      opt.printLevel = qpOASES::PL_NONE;
      opt.terminationTolerance = tol_;
      sq_->setOptions(opt);
      warm_ = false;
    }
    H_ = q.W.toDense();
    C_.resize(nc_, n_);
    lbA_.resize(nc_), ubA_.resize(nc_);
    if (two) {
      C_ << q.A, paddedRows(q);
      lbA_ << q.b, q.lo.cwiseMax(-kBig);
      ubA_ << q.b, q.hi.cwiseMin(kBig);
    } else {
      C_ << q.A, q.P;
      lbA_ << q.b, Eigen::VectorXd::Constant(ni, -kBig);
      ubA_ << q.b, q.f.cwiseMin(kBig);
    }
    lb_ = q.lb.cwiseMax(-kBig), ub_ = q.ub.cwiseMin(kBig);
    g_ = q.g;
    touch(H_), touch(C_), touch(lbA_), touch(ubA_), touch(lb_), touch(ub_), touch(g_);
    z_.resize(n_);
  }
  bool solve() override {
    qpOASES::returnValue rv = qpOASES::RET_HOTSTART_FAILED;
    if (warm_) {
      qpOASES::int_t nwsr = kMaxWorkingSetChanges;
      rv = sq_->hotstart(H_.data(), g_.data(), C_.data(), lb_.data(), ub_.data(), lbA_.data(), ubA_.data(), nwsr);
    }
    if (rv != qpOASES::SUCCESSFUL_RETURN) {
      qpOASES::int_t nwsr = kMaxWorkingSetChanges;
      sq_->reset();
      rv = sq_->init(H_.data(), g_.data(), C_.data(), lb_.data(), ub_.data(), lbA_.data(), ubA_.data(), nwsr);
    }
    warm_ = rv == qpOASES::SUCCESSFUL_RETURN;
    if (warm_) sq_->getPrimalSolution(z_.data());
    return warm_;
  }
  const Eigen::VectorXd& z() const override { return z_; }

 private:
  static constexpr int kMaxWorkingSetChanges = 2000;
  double tol_;
  int n_ = -1, nc_ = -1;
  bool warm_ = false;
  std::unique_ptr<qpOASES::SQProblem> sq_;
  RowMatrix H_, C_;
  Eigen::VectorXd lbA_, ubA_, lb_, ub_, g_, z_;
};

}  // namespace

void addQpoasesPeer(PeerList& peers, double termination_tolerance) {
  peers.push_back(std::make_unique<QpoasesPeer>(termination_tolerance));
}

}  // namespace lqbench
