#include "proxqp_fallback.hpp"

#include <proxsuite/proxqp/dense/dense.hpp>

#include <algorithm>
#include <cmath>

namespace locoqp::detail {

namespace {
namespace pq = proxsuite::proxqp;
using Eigen::MatrixXd;
using Eigen::VectorXd;

// ProxQP's own infeasibility test (|A'dy| <= eps_primal_inf |dy| and the like) at its default 1e-4 claims
// infeasibility within one or two iterations on feasible, ill-conditioned QPs (measured: 22 of the 25 QPs
// of the 1000-QP random set that the active-set method leaves to the fallback). A claim is only a hint
// here (Infeasible needs a checked Farkas certificate, QpSolverImpl::certifyInfeasible), so the test is
// set nearly off.
constexpr double kInfeasibilityEps = 1e-12;
constexpr double kBig = 1e20;  // ProxQP's convention for an absent side

struct DenseCopy {
  MatrixXd H, A, C;
  VectorXd g, b, l, u, lbox, ubox;
  VectorXd rs_eq, rs_in;  // row scales: row i of A (C) and b_i (u_i) were multiplied by rs_eq[i] (rs_in[i])
};

DenseCopy denseCopy(const FallbackProblem& p) {
  const int n = p.n, neq = p.neq, nin = p.nin;
  DenseCopy d;
  d.H = p.W->toDense();
  d.g = Eigen::Map<const VectorXd>(p.g, n);
  d.A.resize(neq, n);
  d.C.resize(nin, n);
  for (int j = 0; j < n; ++j) {
    for (int i = 0; i < neq; ++i) d.A(i, j) = p.A[i + j * p.lda];
    for (int i = 0; i < nin; ++i) d.C(i, j) = p.P[i + j * p.ldp];
  }
  d.b = neq ? VectorXd(Eigen::Map<const VectorXd>(p.b, neq)) : VectorXd(0);
  d.u.resize(nin);
  d.l.setConstant(nin, -kBig);
  for (int i = 0; i < nin; ++i) d.u[i] = std::min(p.f[i], kBig);
  d.lbox.resize(n);
  d.ubox.resize(n);
  for (int j = 0; j < n; ++j) {
    d.lbox[j] = p.lb ? std::max(p.lb[j], -kBig) : -kBig;
    d.ubox[j] = p.ub ? std::min(p.ub[j], kBig) : kBig;
  }
  d.rs_eq.setOnes(neq);
  d.rs_in.setOnes(nin);
  return d;
}

// Rows of A and C (and their right-hand sides) divided by their Euclidean norms (zero rows kept).
void normalizeRows(DenseCopy& d) {
  for (Eigen::Index i = 0; i < d.A.rows(); ++i) {
    const double s = d.A.row(i).norm();
    if (!(s > 0.0) || !std::isfinite(s)) continue;
    d.rs_eq[i] = 1.0 / s;
    d.A.row(i) *= d.rs_eq[i];
    d.b[i] *= d.rs_eq[i];
  }
  for (Eigen::Index i = 0; i < d.C.rows(); ++i) {
    const double s = d.C.row(i).norm();
    if (!(s > 0.0) || !std::isfinite(s)) continue;
    d.rs_in[i] = 1.0 / s;
    d.C.row(i) *= d.rs_in[i];
    if (d.u[i] < kBig) d.u[i] *= d.rs_in[i];
  }
}

// One ProxQP run; the answer is written in locoqp's convention (multipliers of the unscaled rows).
FallbackOutput runProxQP(const DenseCopy& d, const FallbackProblem& p, const QpSettings& settings, const double* z0,
                         double* z, double* y_eq, double* y_ineq, double* y_bound) {
  const int n = p.n, neq = p.neq, nin = p.nin;
  pq::dense::QP<double> qp(n, neq, nin, true);
  qp.settings.eps_abs = settings.fallback_tolerance;
  qp.settings.eps_rel = settings.fallback_tolerance;
  qp.settings.eps_primal_inf = kInfeasibilityEps;
  qp.settings.eps_dual_inf = kInfeasibilityEps;
  qp.settings.max_iter = settings.fallback_max_iterations;
  qp.settings.max_iter_in = 10 * settings.fallback_max_iterations;
  qp.settings.verbose = false;
  if (z0 != nullptr) qp.settings.initial_guess = pq::InitialGuessStatus::WARM_START;
  qp.init(d.H, d.g, d.A, d.b, d.C, d.l, d.u, d.lbox, d.ubox);
  if (z0 != nullptr) {
    // warm start from the active-set point. (ProxQP 0.8's solve(x, y, z) resizes z to the inequality
    // rows and then reads the box multipliers past its end: the results are set here instead.)
    qp.results.x = Eigen::Map<const VectorXd>(z0, n);
    for (int i = 0; i < neq; ++i) qp.results.y[i] = p.y_eq0 ? p.y_eq0[i] / d.rs_eq[i] : 0.0;
    for (int i = 0; i < nin; ++i) qp.results.z[i] = p.y_ineq0 ? p.y_ineq0[i] / d.rs_in[i] : 0.0;
    for (int j = 0; j < n; ++j) qp.results.z[nin + j] = p.y_bound0 ? p.y_bound0[j] : 0.0;
  }
  qp.solve();
  FallbackOutput out;
  out.iterations = static_cast<int>(qp.results.info.iter);
  out.converged = qp.results.info.status == pq::QPSolverOutput::PROXQP_SOLVED;
  out.infeasible = qp.results.info.status == pq::QPSolverOutput::PROXQP_PRIMAL_INFEASIBLE;
  for (int j = 0; j < n; ++j) z[j] = qp.results.x[j];
  for (int i = 0; i < neq; ++i) y_eq[i] = qp.results.y[i] * d.rs_eq[i];
  // ProxQP: H x + g + A'y + C'z_in + z_box = 0, z_in > 0 at the upper side (the only finite side here).
  for (int i = 0; i < nin; ++i) y_ineq[i] = std::max(qp.results.z[i], 0.0) * d.rs_in[i];
  for (int j = 0; j < n; ++j) {
    double y = qp.results.z.size() >= nin + n ? qp.results.z[nin + j] : 0.0;
    // keep only the sign that matches a finite bound
    if (y > 0.0 && !(d.ubox[j] < kBig)) y = 0.0;
    if (y < 0.0 && !(d.lbox[j] > -kBig)) y = 0.0;
    y_bound[j] = y;
  }
  return out;
}
}  // namespace

FallbackOutput solveWithProxQP(const FallbackProblem& p, const QpSettings& settings, int attempt, double* z,
                               double* y_eq, double* y_ineq, double* y_bound) {
  DenseCopy d = denseCopy(p);
  if (attempt > 0) {
    // a second attempt (the first one's answer failed the checks): cold, on row-normalised rows, at a
    // tolerance 100 times tighter (ProxQP's stopping test is absolute on its equilibrated problem: from
    // the active-set point it can stop at once with rows violated by 1e-5 of their own norm)
    normalizeRows(d);
    QpSettings tight = settings;
    tight.fallback_tolerance = settings.fallback_tolerance * 1e-2;
    return runProxQP(d, p, tight, nullptr, z, y_eq, y_ineq, y_bound);
  }
  FallbackOutput out = runProxQP(d, p, settings, p.z0, z, y_eq, y_ineq, y_bound);
  // Not converged (an infeasibility claim, or the iteration cap): once more on row-normalised rows, from
  // the first run's point, with the iterations left of the same cap (the worst case stays one capped run).
  // ProxQP's equilibration leaves rows whose norms differ by orders of magnitude badly scaled (measured
  // on the random set: converges on 4 of the 7 QPs that hit the cap unscaled).
  const int left = settings.fallback_max_iterations - out.iterations;
  if (out.converged || left <= 0) return out;
  QpSettings rest = settings;
  rest.fallback_max_iterations = left;
  normalizeRows(d);
  const Eigen::VectorXd z_first = Eigen::Map<const Eigen::VectorXd>(z, p.n);
  const Eigen::VectorXd ye = Eigen::Map<const Eigen::VectorXd>(y_eq, p.neq);
  const Eigen::VectorXd yi = Eigen::Map<const Eigen::VectorXd>(y_ineq, p.nin);
  const Eigen::VectorXd yb = Eigen::Map<const Eigen::VectorXd>(y_bound, p.n);
  FallbackProblem p2 = p;
  p2.y_eq0 = ye.data();
  p2.y_ineq0 = yi.data();
  p2.y_bound0 = yb.data();
  FallbackOutput second = runProxQP(d, p2, rest, z_first.data(), z, y_eq, y_ineq, y_bound);
  second.iterations += out.iterations;
  second.infeasible = out.infeasible && second.infeasible;
  return second;
}

}  // namespace locoqp::detail
