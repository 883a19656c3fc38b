// The optional primal active-set phase (Nocedal and Wright, Numerical Optimization, 2nd ed., Alg. 16.3).

#include "workspace.hpp"

namespace locoqp {

// Primal active-set phase (Nocedal and Wright, Numerical Optimization, 2nd ed., Algorithm 16.3) for
// a warm start whose point is feasible but has negative multipliers: the most negative one leaves,
// the point moves toward the minimizer on the smaller working manifold and stops at the first
// constraint it would violate, which enters. The iterates stay feasible, the objective decreases.
// Requires: z = the minimizer on the working manifold (computeSolution), primal feasible, Pz = P z.
// Returns true with z = the minimizer on the final working set (computeSolution's products and
// Pz = P z valid, pz_current set),
// no multiplier below -dthr and no constraint violated; false after `budget` changes or a failed
// update (the dual method then continues from the current working set, which guarantees
// termination).
LOCOQP_HOT
bool QpSolverImpl::primalPhase(double dthr, int budget) {
  for (int i = 0; i < nin; ++i) Pzp[i] = Pz[i];
  for (;;) {
    bool is_row = false;
    int idx = -1;
    if (!mostNegative(dthr, &is_row, &idx)) return true;
    if (budget-- <= 0 || budgetSpent()) return false;
    LOCOQP_TRACE("  primal: drop %s %d (mult %.3g) m=%d\n", is_row ? "row" : "bound", is_row ? wrow[idx] - neq : idx,
                 is_row ? lam[idx] : ybnd[idx], m)
    ++iterations;
    for (int j = 0; j < n; ++j) zp[j] = z[j];
    if (is_row) dropRow(idx);
    else if (!dropBound(idx)) return false;
    for (;;) {
      computeSolution();  // z = minimizer on the working manifold
      double* d = dz.data();
      for (int j = 0; j < n; ++j) d[j] = z[j] - zp[j];
      // P z at the minimizer (exact: at a full step it serves the pricing and the KKT check as is)
      if (nin > 0) timesP(z.data(), Pz.data());
      for (int i = 0; i < nin; ++i) Pd[i] = Pz[i] - Pzp[i];
      // ratio test: the largest step in [0, 1] that keeps the inactive constraints satisfied
      double alpha = 1.0;
      bool b_row = false;
      int b_idx = -1, b_sigma = 0;
      for (int i = 0; i < nin; ++i) {
        if (inst[i] != 0 || !(Pd[i] > 0.0)) continue;
        const double a = std::max(f[i] - Pzp[i], 0.0) / Pd[i];
        if (a < alpha) {
          alpha = a;
          b_row = true;
          b_idx = i;
        }
      }
      for (int j = 0; j < n; ++j) {
        if (!freev[j] || d[j] == 0.0) continue;
        if (d[j] < 0.0) {
          const double l = lbj(j);
          if (l == -kInf) continue;
          const double a = std::max(zp[j] - l, 0.0) / -d[j];
          if (a < alpha) {
            alpha = a;
            b_row = false;
            b_idx = j;
            b_sigma = -1;
          }
        } else {
          const double u = ubj(j);
          if (u == kInf) continue;
          const double a = std::max(u - zp[j], 0.0) / d[j];
          if (a < alpha) {
            alpha = a;
            b_row = false;
            b_idx = j;
            b_sigma = 1;
          }
        }
      }
      if (b_idx < 0) {  // full step: at the minimizer (z, lam, ybnd from computeSolution), Pz = P z
        for (int i = 0; i < nin; ++i) Pzp[i] = Pz[i];
        pz_current = true;
        break;
      }
      for (int j = 0; j < n; ++j) z[j] = zp[j] + alpha * d[j];
      for (int i = 0; i < nin; ++i) Pzp[i] += alpha * Pd[i];
      LOCOQP_TRACE("    primal: step %.3g, %s %d enters\n", alpha, b_row ? "row" : "bound", b_idx)
      if (budget-- <= 0 || budgetSpent()) return false;
      ++iterations;
      if (!primalAdd(b_row, b_idx, b_sigma)) return false;
      for (int j = 0; j < n; ++j) zp[j] = z[j];
    }
  }
}

}  // namespace locoqp
