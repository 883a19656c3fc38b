// The fallback: ProxQP (proxqp_fallback.cpp) warm-started from the active-set point, then the polish of
// its answer by the active-set method from its active set.

#include "workspace.hpp"
#include "proxqp_fallback.hpp"

namespace locoqp {

bool QpSolverImpl::runFallback() {
  fb_certified_infeasible = false;
  exportWorkingSolution();  // the warm start: the last active-set point and its multipliers
  fb_z0.head(n) = res.z_.head(n);
  fb_yb0.head(n) = res.y_bound_.head(n);
  fb_yeq0.head(neq) = res.y_eq_.head(neq);
  fb_yin0.head(nin) = res.y_ineq_.head(nin);
  // Cheapest first; the next attempt runs only if the previous answer fails both the polish and the
  // acceptance check (see detail::FallbackAttempt).
  using detail::FallbackAttempt;
  bool first = true;
  for (FallbackAttempt attempt : {FallbackAttempt::Quick, FallbackAttempt::Full, FallbackAttempt::Cold}) {
    if (attempt == FallbackAttempt::Quick && st.fallback_quick_iterations == 0) continue;
    if (!first && timeUp()) return false;
    first = false;
    if (polishFallbackAnswer(attempt)) return true;
    if (fb_certified_infeasible) return false;
  }
  return false;
}

bool QpSolverImpl::polishFallbackAnswer(detail::FallbackAttempt attempt) {
  detail::FallbackProblem fp{W, g, A, lda, b, P, ldp, f, lb, ub, n, neq, nin, npr, npc, mirrored};
  fp.z0 = fb_z0.data();
  fp.y_eq0 = fb_yeq0.data();
  fp.y_ineq0 = fb_yin0.data();
  fp.y_bound0 = fb_yb0.data();
  detail::FallbackOutput out = proxqp.solve(fp, st, attempt, fb_z.data(), fb_yeq.data(), fb_yin.data(), fb_yb.data());
  iterations += out.iterations;
  if (out.infeasible) {
    for (int i = 0; i < neq; ++i) ray_eq[i] = fb_yeq[i];
    for (int i = 0; i < nin; ++i) ray_in[i] = fb_yin[i];
    for (int j = 0; j < n; ++j) ray_b[j] = fb_yb[j];
    fb_certified_infeasible = certifyInfeasible();
    if (fb_certified_infeasible) return false;
    // an uncertified claim: ProxQP's point goes on to the polish like any other
  }
  // Polish: ProxQP's active set as a guess, its KKT system solved exactly. A multiplier counts as
  // active only if its term in the stationarity, |y| |row|, is above fallback_tolerance times the
  // dual scale 1 + |g|_inf (ProxQP leaves tiny positive multipliers on inactive constraints).
  const double act = st.fallback_tolerance * (1.0 + normInf(g, n));
  if (!timeUp()) {
    for (int j = 0; j < n; ++j) {
      signed char s = bst[j] == kFixedEq ? kFixedEq : kFree;
      if (s == kFree) {
        const double y = fb_yb[j];
        if (y > act && std::isfinite(ubj(j)) && std::abs(fb_z[j] - ubj(j)) <= 1e-7 * (1.0 + std::abs(ubj(j)))) s = kUpper;
        if (y < -act && std::isfinite(lbj(j)) && std::abs(fb_z[j] - lbj(j)) <= 1e-7 * (1.0 + std::abs(lbj(j)))) s = kLower;
      }
      bst[j] = s;
      freev[j] = s == kFree;
      z[j] = s == kUpper ? ubj(j) : (s == kLower || s == kFixedEq) ? lbj(j) : fb_z[j];
      ybnd[j] = 0.0;
    }
    int mc = 0;
    for (int i = 0; i < neq; ++i) wrow[mc++] = i;
    for (int i = 0; i < nin; ++i) {
      inst[i] = inst[i] == 2 ? 2 : 0;
      if (inst[i] == 0 && fb_yin[i] * rowNorm(i) > act && mc < mmax) {
        wrow[mc++] = neq + i;
        inst[i] = 1;
      }
    }
    // at a degenerate optimum more constraints can be active than there are variables
    if (factorFromScratch(mc) > 0) refactorWithoutGuessedBounds();
    const char* msg = "";
    const int budget = st.max_iterations;
    st.max_iterations = iterations + std::max(50, budget / 4);
    const QpStatus s = activeSetLoop(&msg);
    st.max_iterations = budget;
    if (s == QpStatus::Optimal) return true;
  }
  // polish failed (or no time left for it): ProxQP's answer as it is, at the acceptance tolerance
  res_from_working = false;
  for (int j = 0; j < n; ++j) {
    res.z_[j] = fb_z[j];
    res.y_bound_[j] = fb_yb[j];
    res.bound_state_[j] = fb_yb[j] > 0.0 ? 1 : fb_yb[j] < 0.0 ? -1 : 0;
  }
  for (int i = 0; i < neq; ++i) res.y_eq_[i] = fb_yeq[i];
  for (int i = 0; i < nin; ++i) {
    res.y_ineq_[i] = fb_yin[i];
    res.ineq_state_[i] = fb_yin[i] > 0.0 ? 1 : 0;
  }
  m = 0;
  bool finite = true;
  computeResiduals(&finite);
  const double acc = st.fallback_acceptance_tolerance;
  return finite && res.primal_residual <= acc && res.dual_residual <= acc && res.complementarity <= acc;
}

}  // namespace locoqp
