// DAQP (C sources of the released daqp package, built by this harness's CMakeLists): dual active set on
// the least-distance form. One workspace per problem shape; each tick daqp_update_ldp() with the new H, f,
// A and bounds, then daqp_solve(), which starts from the previous tick's working set (kept in the
// workspace). Two rows: DAQP factors H itself, and DAQP is given the upper Cholesky factor R of W
// (problem_type 2: H holds R packed row by row, W = R'R), computed block by block outside the timed call.
// Equalities are rows with lower = upper and the immutable-active sense; absent sides are +-1e30. Two-sided
// rows (harness --rows two) are DAQP's own two-sided constraints.
extern "C" {
#include "api.h"
#include "utils.h"
}

#include <cmath>

#include "peer.hpp"

namespace lqbench {
namespace {

class DaqpPeer : public Peer {
 public:
  DaqpPeer(double tol, bool factor_given) : tol_(tol), factor_given_(factor_given) {}
  ~DaqpPeer() override { release(); }
  std::string name() const override { return factor_given_ ? "DAQP (C, given chol(W))" : "DAQP (C)"; }
  void reset() override { release(); }
  void prepare(const Qp& q) override {
    const bool two = useTwoSided(q);
    const int n = q.n(), ne = q.nEq(), ni = two ? static_cast<int>(q.C.rows()) : q.nIneq(), m = n + ne + ni;
    if (!ready_ || n != n_ || ne != ne_ || ni != ni_) {
      release();
      n_ = n, ne_ = ne, ni_ = ni;
      sense_.assign(m, 0);
      for (int i = n; i < n + ne; ++i) sense_[i] = DAQP_ACTIVE | DAQP_IMMUTABLE;
      setup_pending_ = true;
    }
    if (factor_given_) {
      const Eigen::MatrixXd R = upperCholeskyFactor(q.W);
      H_.resize(n * (n + 1) / 2);
      for (int i = 0, k = 0; i < n; ++i)
        for (int j = i; j < n; ++j) H_[k++] = R(i, j);
    } else {
      const RowMatrix H = q.W.toDense();
      H_ = Eigen::Map<const Eigen::VectorXd>(H.data(), H.size());
    }
    RowMatrix A(ne + ni, n);
    if (two) A << q.A, paddedRows(q);
    else A << q.A, q.P;
    A_ = Eigen::Map<const Eigen::VectorXd>(A.data(), A.size());
    bu_.resize(m), bl_.resize(m);
    if (two) {
      bu_ << q.ub.cwiseMin(DAQP_INF), q.b, q.hi.cwiseMin(DAQP_INF);
      bl_ << q.lb.cwiseMax(-DAQP_INF), q.b, q.lo.cwiseMax(-DAQP_INF);
    } else {
      bu_ << q.ub.cwiseMin(DAQP_INF), q.b, q.f.cwiseMin(DAQP_INF);
      bl_ << q.lb.cwiseMax(-DAQP_INF), q.b, Eigen::VectorXd::Constant(ni, -DAQP_INF);
    }
    f_ = q.g;
    z_.resize(n), lam_.resize(m);
    problem_ = DAQPProblem{n, m, n, H_.data(), f_.data(), A_.data(), bu_.data(), bl_.data(), sense_.data(),
                           nullptr, 0, factor_given_ ? 2 : 0};
    touch(H_), touch(A_), touch(bu_), touch(bl_), touch(f_);
  }
  bool solve() override {
    if (setup_pending_) {
      allocate_daqp_settings(&work_);
      work_.settings->primal_tol = tol_;
      c_float setup_time = 0;
      if (setup_daqp_main(&problem_, &work_, &setup_time, 0) < 0) {
        work_ = DAQPWorkspace{};
        return false;
      }
      setup_pending_ = false, ready_ = true;
    } else {
      daqp_update_ldp(DAQP_UPDATE_Rinv + DAQP_UPDATE_M + DAQP_UPDATE_v + DAQP_UPDATE_d, &work_, &problem_);
    }
    DAQPResult res{z_.data(), lam_.data(), 0, 0, 0, 0, 0, 0, 0};
    daqp_solve(&res, &work_);
    return res.exitflag == DAQP_EXIT_OPTIMAL;
  }
  const Eigen::VectorXd& z() const override { return z_; }

 private:
  void release() {
    if (ready_) {
      free_daqp_workspace(&work_);
      free_daqp_ldp(&work_);
      work_ = DAQPWorkspace{};
    }
    ready_ = false, setup_pending_ = true;
  }
  double tol_;
  bool factor_given_;
  bool ready_ = false, setup_pending_ = true;
  int n_ = -1, ne_ = -1, ni_ = -1;
  DAQPWorkspace work_{};
  DAQPProblem problem_{};
  std::vector<int> sense_;
  Eigen::VectorXd H_, A_, bu_, bl_, f_, z_, lam_;
};

}  // namespace

void addDaqpPeers(PeerList& peers, double primal_tolerance) {
  peers.push_back(std::make_unique<DaqpPeer>(primal_tolerance, false));
  peers.push_back(std::make_unique<DaqpPeer>(primal_tolerance, true));
}

}  // namespace lqbench
