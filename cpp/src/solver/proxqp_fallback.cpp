#include "proxqp_fallback.hpp"

#include <proxsuite/proxqp/dense/dense.hpp>

#include <algorithm>
#include <cmath>

namespace locoqp::detail {

FallbackOutput solveWithProxQP(const FallbackProblem& p, const QpSettings& settings, double* z, double* y_eq,
                               double* y_ineq, double* y_bound) {
  namespace pq = proxsuite::proxqp;
  using Eigen::MatrixXd;
  using Eigen::VectorXd;
  const int n = p.n, neq = p.neq, nin = p.nin;
  constexpr double kBig = 1e20;  // ProxQP's convention for an absent side
  MatrixXd H = p.W->toDense();
  VectorXd g = Eigen::Map<const VectorXd>(p.g, n);
  MatrixXd A(neq, n), C(nin, n);
  for (int j = 0; j < n; ++j) {
    for (int i = 0; i < neq; ++i) A(i, j) = p.A[i + j * p.lda];
    for (int i = 0; i < nin; ++i) C(i, j) = p.P[i + j * p.ldp];
  }
  VectorXd b = neq ? VectorXd(Eigen::Map<const VectorXd>(p.b, neq)) : VectorXd(0);
  VectorXd u(nin), l(nin);
  for (int i = 0; i < nin; ++i) {
    u[i] = std::min(p.f[i], kBig);
    l[i] = -kBig;
  }
  VectorXd lbox(n), ubox(n);
  for (int j = 0; j < n; ++j) {
    lbox[j] = p.lb ? std::max(p.lb[j], -kBig) : -kBig;
    ubox[j] = p.ub ? std::min(p.ub[j], kBig) : kBig;
  }
  pq::dense::QP<double> qp(n, neq, nin, true);
  qp.settings.eps_abs = settings.fallback_tolerance;
  qp.settings.eps_rel = settings.fallback_tolerance;
  qp.settings.max_iter = settings.fallback_max_iterations;
  qp.settings.max_iter_in = 10 * settings.fallback_max_iterations;
  qp.settings.verbose = false;
  if (p.z0 != nullptr) qp.settings.initial_guess = pq::InitialGuessStatus::WARM_START;
  qp.init(H, g, A, b, C, l, u, lbox, ubox);
  if (p.z0 != nullptr) {
    // warm start from the active-set point. (ProxQP 0.8's solve(x, y, z) resizes z to the inequality
    // rows and then reads the box multipliers past its end: the results are set here instead.)
    qp.results.x = Eigen::Map<const VectorXd>(p.z0, n);
    for (int i = 0; i < neq; ++i) qp.results.y[i] = p.y_eq0[i];
    for (int i = 0; i < nin; ++i) qp.results.z[i] = p.y_ineq0[i];
    for (int j = 0; j < n; ++j) qp.results.z[nin + j] = p.y_bound0[j];
  }
  qp.solve();
  FallbackOutput out;
  out.iterations = static_cast<int>(qp.results.info.iter);
  out.converged = qp.results.info.status == pq::QPSolverOutput::PROXQP_SOLVED;
  out.infeasible = qp.results.info.status == pq::QPSolverOutput::PROXQP_PRIMAL_INFEASIBLE;
  for (int j = 0; j < n; ++j) z[j] = qp.results.x[j];
  for (int i = 0; i < neq; ++i) y_eq[i] = qp.results.y[i];
  // ProxQP: H x + g + A'y + C'z_in + z_box = 0, z_in > 0 at the upper side (the only finite side here).
  for (int i = 0; i < nin; ++i) y_ineq[i] = std::max(qp.results.z[i], 0.0);
  for (int j = 0; j < n; ++j) {
    double y = qp.results.z.size() >= nin + n ? qp.results.z[nin + j] : 0.0;
    // keep only the sign that matches a finite bound
    if (y > 0.0 && !(ubox[j] < kBig)) y = 0.0;
    if (y < 0.0 && !(lbox[j] > -kBig)) y = 0.0;
    y_bound[j] = y;
  }
  return out;
}

}  // namespace locoqp::detail
