#include "proxqp_fallback.hpp"

#include <proxsuite/proxqp/dense/dense.hpp>

#include <algorithm>
#include <cmath>
#include <memory>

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
// Sweeps of ProxQP's Ruiz equilibration: its default (10, to accuracy 1e-3) in the Full and Cold attempts;
// 1 in the Quick one, whose rows are normalised first. Measured with the fallback forced on the 3000
// recorded Talos QPs (thread CPU time, pinned, kept workspace, side by side in one run, per-QP median of
// 3 repeats; quick cap 5): median / max per QP 266 / 894 us with 3 sweeps, 195 / 696 us with 1; every
// answer Optimal in each case (with no Quick attempt: 434 / 1749 us).
constexpr int kFullRuizSweeps = 10;
constexpr int kQuickRuizSweeps = 1;

struct DenseCopy {
  MatrixXd H, A, C;
  VectorXd g, b, l, u, lbox, ubox;
  VectorXd rs_eq, rs_in;  // row scales: row i of A (C) and b_i (u_i) were multiplied by rs_eq[i] (rs_in[i])
  VectorXd z1, y_eq1, y_in1, y_b1;  // the Full attempt's first answer (the warm start of its rerun)
};

// Copies the problem into d, in place: d keeps its storage between calls of the same sizes (no
// allocation then).
void denseCopy(const FallbackProblem& p, DenseCopy& d) {
  const int n = p.n, neq = p.neq, nin = p.nin;
  d.H.resize(n, n);
  p.W->toDense(d.H);
  d.g = Eigen::Map<const VectorXd>(p.g, n);
  d.A.resize(neq, n);
  d.C.resize(nin, n);
  for (int j = 0; j < n; ++j) {
    for (int i = 0; i < neq; ++i) d.A(i, j) = p.A[i + j * p.lda];
    for (int i = 0; i < nin; ++i) {
      const bool mirror = p.mirrored && i >= p.npr;
      d.C(i, j) = j >= p.npc ? 0.0 : mirror ? -p.P[i - p.npr + j * p.ldp] : p.P[i + j * p.ldp];
    }
  }
  d.b.resize(neq);
  for (int i = 0; i < neq; ++i) d.b[i] = p.b[i];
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
  for (VectorXd* v : {&d.z1, &d.y_b1}) v->resize(n);
  d.y_eq1.resize(neq);
  d.y_in1.resize(nin);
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

using ProxQp = pq::dense::QP<double>;

// One ProxQP run on the kept workspace qp (sized n, neq, nin), at most ruiz_sweeps sweeps of its Ruiz
// equilibration; the answer is written in locoqp's convention (multipliers of the unscaled rows).
FallbackOutput runProxQP(ProxQp& qp, const DenseCopy& d, const FallbackProblem& p, const QpSettings& settings,
                         int ruiz_sweeps, const double* z0, double* z, double* y_eq, double* y_ineq,
                         double* y_bound) {
  const int n = p.n, neq = p.neq, nin = p.nin;
  qp.settings.eps_abs = settings.fallback_tolerance;
  qp.settings.eps_rel = settings.fallback_tolerance;
  qp.settings.eps_primal_inf = kInfeasibilityEps;
  qp.settings.eps_dual_inf = kInfeasibilityEps;
  qp.settings.max_iter = settings.fallback_max_iterations;
  qp.settings.max_iter_in = 10 * settings.fallback_max_iterations;
  qp.settings.verbose = false;
  qp.settings.preconditioner_max_iter = ruiz_sweeps;
  qp.settings.initial_guess = z0 != nullptr ? pq::InitialGuessStatus::WARM_START
                                            : pq::InitialGuessStatus::EQUALITY_CONSTRAINED_INITIAL_GUESS;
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

// ProxQP's workspace is sized (n, neq, nin) at construction; allocating one costs about as much as a
// warm-started solve (~0.5 ms on the recorded Talos QPs), so one is kept per size for the last kSizes
// sizes seen (a controller alternates between a few: single and double support).
struct ProxQpWorkspace::Impl {
  static constexpr int kSizes = 4;
  std::unique_ptr<ProxQp> qp[kSizes];
  DenseCopy copy[kSizes];  // the problem's dense copy for that slot's size (its storage kept)
  unsigned long long last_use[kSizes] = {};
  unsigned long long clock = 0;
  int last_slot = 0;
  ProxQp& sized(int n, int neq, int nin) {
    auto fits = [&](int k) { return qp[k] && qp[k]->model.dim == n && qp[k]->model.n_eq == neq && qp[k]->model.n_in == nin; };
    int slot = 0;
    for (int k = 0; k < kSizes; ++k) {
      if (fits(k)) {
        slot = k;
        break;
      }
      if (last_use[k] < last_use[slot]) slot = k;  // else the least recently used (or an empty) slot
    }
    if (!fits(slot)) qp[slot] = std::make_unique<ProxQp>(n, neq, nin, true);
    last_use[slot] = ++clock;
    last_slot = slot;
    return *qp[slot];
  }
};

ProxQpWorkspace::ProxQpWorkspace() : impl_(std::make_unique<Impl>()) {}

bool ProxQpWorkspace::reserve(int n, int neq, int nin) {
  if (n <= 0) return false;
  ProxQp& qp = impl_->sized(n, neq, nin);
  // the slot's dense copy sized now too, and one solve of a trivial QP of those sizes in it (W = I, zero
  // rows, unit bounds): ProxQP's buffers and the copy are touched (paged in) here rather than on the
  // first fallback (measured: ~0.5 ms more on that one)
  DenseCopy& d = impl_->copy[impl_->last_slot];
  d.H.setIdentity(n, n);
  d.A.setZero(neq, n);
  d.C.setZero(nin, n);
  for (VectorXd* v : {&d.g, &d.z1, &d.y_b1}) v->setZero(n);
  for (VectorXd* v : {&d.b, &d.rs_eq, &d.y_eq1}) v->setZero(neq);
  for (VectorXd* v : {&d.rs_in, &d.y_in1}) v->setZero(nin);
  d.l.setConstant(nin, -1.0);
  d.u.setConstant(nin, 1.0);
  d.lbox.setConstant(n, -1.0);
  d.ubox.setConstant(n, 1.0);
  qp.settings.verbose = false;
  qp.settings.max_iter = 1;
  qp.init(d.H, d.g, d.A, d.b, d.C, d.l, d.u, d.lbox, d.ubox);
  qp.solve();
  return true;
}
ProxQpWorkspace::~ProxQpWorkspace() = default;
ProxQpWorkspace::ProxQpWorkspace(ProxQpWorkspace&&) noexcept = default;
ProxQpWorkspace& ProxQpWorkspace::operator=(ProxQpWorkspace&&) noexcept = default;

FallbackOutput ProxQpWorkspace::solve(const FallbackProblem& p, const QpSettings& settings, FallbackAttempt attempt,
                                      double* z, double* y_eq, double* y_ineq, double* y_bound) {
  ProxQp& qp = impl_->sized(p.n, p.neq, p.nin);
  DenseCopy& d = impl_->copy[impl_->last_slot];
  denseCopy(p, d);
  if (attempt == FallbackAttempt::Quick) {
    normalizeRows(d);
    QpSettings quick = settings;
    quick.fallback_max_iterations = settings.fallback_quick_iterations;
    return runProxQP(qp, d, p, quick, kQuickRuizSweeps, p.z0, z, y_eq, y_ineq, y_bound);
  }
  if (attempt == FallbackAttempt::Cold) {
    // the previous attempts' answers failed the checks: cold, on row-normalised rows, at a tolerance 100
    // times tighter (ProxQP's stopping test is absolute on its equilibrated problem: from the active-set
    // point it can stop at once with rows violated by 1e-5 of their own norm)
    normalizeRows(d);
    QpSettings tight = settings;
    tight.fallback_tolerance = settings.fallback_tolerance * 1e-2;
    return runProxQP(qp, d, p, tight, kFullRuizSweeps, nullptr, z, y_eq, y_ineq, y_bound);
  }
  FallbackOutput out = runProxQP(qp, d, p, settings, kFullRuizSweeps, p.z0, z, y_eq, y_ineq, y_bound);
  // Not converged (an infeasibility claim, or the iteration cap): once more on row-normalised rows, from
  // the first run's point, with the iterations left of the same cap (the worst case stays one capped run).
  // ProxQP's equilibration leaves rows whose norms differ by orders of magnitude badly scaled (measured
  // on the random set: converges on 4 of the 7 QPs that hit the cap unscaled).
  const int left = settings.fallback_max_iterations - out.iterations;
  if (out.converged || left <= 0) return out;
  QpSettings rest = settings;
  rest.fallback_max_iterations = left;
  normalizeRows(d);
  d.z1 = Eigen::Map<const VectorXd>(z, p.n);
  d.y_eq1 = Eigen::Map<const VectorXd>(y_eq, p.neq);
  d.y_in1 = Eigen::Map<const VectorXd>(y_ineq, p.nin);
  d.y_b1 = Eigen::Map<const VectorXd>(y_bound, p.n);
  FallbackProblem p2 = p;
  p2.y_eq0 = d.y_eq1.data();
  p2.y_ineq0 = d.y_in1.data();
  p2.y_bound0 = d.y_b1.data();
  FallbackOutput second = runProxQP(qp, d, p2, rest, kFullRuizSweeps, d.z1.data(), z, y_eq, y_ineq, y_bound);
  second.iterations += out.iterations;
  second.infeasible = out.infeasible && second.infeasible;
  return second;
}

}  // namespace locoqp::detail
