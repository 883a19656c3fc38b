// The KKT system on the working set: its solution (the minimizer on the working manifold), one step of
// iterative refinement, the export of the point and multipliers into the result, and the scaled KKT
// residuals of qp_solver.hpp (each row by its own norm).

#include "workspace.hpp"

namespace locoqp {

// ---------------------------------------------------------------------------------------------
// (z, lam, ybnd) = the minimizer on the working manifold (fixed variables keep their z).
LOCOQP_HOT
void QpSolverImpl::computeSolution() {
  LOCOQP_COUNT(16)
  pz_current = false;
  pz_of_z = false;
  double* zB = t1.data();
  bool zb_nonzero = false;
  for (int j = 0; j < n; ++j) {
    zB[j] = freev[j] ? 0.0 : z[j];
    zb_nonzero |= zB[j] != 0.0;
  }
  double* gt = t2.data();
  if (zb_nonzero) {
    hf.multiply(zB, gt);
    for (int j = 0; j < n; ++j) gt[j] += g[j];
  } else {
    for (int j = 0; j < n; ++j) gt[j] = g[j];
  }
  double* u = t3.data();
  hf.applyInverse(gt, u);
  double* d = t4.data();
  for (int j = 0; j < n; ++j) d[j] = u[j] - zB[j];
  workingTimes(d, rv.data());
  for (int k = 0; k < m; ++k) lam[k] = -(rowRhs(wrow[k]) + rv[k]);
  L.solve(lam.data());
  // v = gt + R' lam
  double* v = t4.data();
  for (int j = 0; j < n; ++j) v[j] = gt[j];
  workingTransposeAdd(lam.data(), v);
  hf.applyInverse(v, u);
  for (int j = 0; j < n; ++j)
    if (freev[j]) z[j] = -u[j];
  // bound multipliers: y_B = -(W z + g + R' lam)_B,   R' lam = v - gt
  hf.multiply(z.data(), t5.data());
  for (int j = 0; j < n; ++j) ybnd[j] = freev[j] ? 0.0 : -(t5[j] + g[j] + v[j] - gt[j]);
}

// One step of iterative refinement of the working-set KKT system (same factorization):
//   [W_FF R_F'; R_F 0] [dz; dlam] = -[r_d; r_p],  r_d = W z + g + R' lam (free part), r_p = R z - rhs.
LOCOQP_HOT
void QpSolverImpl::refineOnce() {
  LOCOQP_COUNT(17)
  pz_current = false;
  pz_of_z = false;
  double* rd = t1.data();
  hf.multiply(z.data(), rd);
  for (int j = 0; j < n; ++j) rd[j] += g[j];
  workingTransposeAdd(lam.data(), rd);
  for (int j = 0; j < n; ++j)
    if (!freev[j]) rd[j] = 0.0;
  workingTimes(z.data(), rv.data());
  for (int k = 0; k < m; ++k) rv[k] -= rowRhs(wrow[k]);
  double* u = t2.data();
  hf.applyInverse(rd, u);
  workingTimes(u, cv.data());
  for (int k = 0; k < m; ++k) dlam[k] = rv[k] - cv[k];
  L.solve(dlam.data());
  double* v = t3.data();
  for (int j = 0; j < n; ++j) v[j] = rd[j];
  workingTransposeAdd(dlam.data(), v);
  hf.applyInverse(v, t4.data());
  for (int j = 0; j < n; ++j)
    if (freev[j]) z[j] -= t4[j];
  for (int k = 0; k < m; ++k) lam[k] += dlam[k];
  // bound multipliers from the refined point
  hf.multiply(z.data(), t1.data());
  for (int j = 0; j < n; ++j) t1[j] += g[j];
  workingTransposeAdd(lam.data(), t1.data());
  for (int j = 0; j < n; ++j) ybnd[j] = freev[j] ? 0.0 : -t1[j];
}

// ---------------------------------------------------------------------------------------------
// KKT residuals of (z, y) in res; fills res.primal_residual etc. Returns true if within tolerance.
// With reuse (right after computeSolution + mostViolated at the same point, no multiplier clamped):
// W z (t5), R' lam (t4 - t2) and P z come from those computations.
LOCOQP_HOT
bool QpSolverImpl::computeResiduals(bool* finite, bool reuse) {
  LOCOQP_COUNT(18)
  if (reuse) { LOCOQP_COUNT(19) }
  const double* zz = res.z_.data();
  const double* yb = res.y_bound_.data();
  // products first: A z, P z, W z, P' y_ineq, A' y_eq; then one pass over the rows of each kind
  // and one over the variables. (NaN would pass the max() reductions unseen: `fin` sums x * 0 over
  // z, Az and Pz, which is 0 only if all are finite.)
  if (neq > 0) detail::gemvN(neq, n, A, lda, zz, Az.data());
  // P z: computed by the pricing at this very point (res.z_ is a copy of z), or computed here
  const bool pz_known = reuse || (res_from_working && pz_of_z);
  if (nin > 0 && !pz_known) timesP(zz, Pz.data());
  double* wz = t5.data();
  if (!reuse) hf.multiply(zz, wz);
  double* py = dz.data();  // P' y_ineq (scratch)
  for (int j = 0; j < n; ++j) py[j] = 0.0;
  if (reuse) {  // the working inequality rows (after the equality rows in Rc) with their multipliers
    int ma = 0;
    while (ma < m && wrow[ma] < neq) ++ma;
    if (m > ma) detail::gemvTAdd(m - ma, n, Rc.data() + ma, Rc.rows(), lam.data() + ma, py);
  } else if (res_from_working) {
    // every nonzero y_ineq belongs to a working row, and Rc holds exact copies of those rows after
    // the equality rows: one gemv with the exported (sign-clamped) multipliers in working order
    int ma = 0;
    while (ma < m && wrow[ma] < neq) ++ma;
    for (int k = ma; k < m; ++k) scratch[k] = res.y_ineq_[wrow[k] - neq];
    if (m > ma) detail::gemvTAdd(m - ma, n, Rc.data() + ma, Rc.rows(), scratch.data() + ma, py);
  } else {
    for (int i = 0; i < nin; ++i) {
      const double y = res.y_ineq_[i] * rowSign(i);
      const double* p = P + storedRow(i);
      if (y != 0.0)
        for (int j = 0; j < npc; ++j) py[j] += y * p[j * ldp];
    }
  }
  double* ay = t3.data();  // A' y_eq
  if (reuse) {  // R' lam = (t4 - t2) from computeSolution: A' y_eq is the rest
    for (int j = 0; j < n; ++j) ay[j] = t4[j] - t2[j] - py[j];
  } else {
    for (int j = 0; j < n; ++j) ay[j] = 0.0;
    if (neq > 0) detail::gemvTAdd(neq, n, A, lda, res.y_eq_.data(), ay);
  }
  // Dual residual and the variables' part of the primal residual: one pass over the variables, in
  // 4-wide vectors. Each variable's stationarity residual is judged first against the largest of its
  // terms as computed (a lower bound of its dual scale, see variableDualScale); only the variables that
  // this does not clear are measured with the full scale. The reductions are exact (max) or
  // order-insensitive checks (`fin` sums x * 0 over every term, which is 0 only if all are finite: max()
  // would drop a NaN).
  const v4 vtiny = {kTinyScale, kTinyScale, kTinyScale, kTinyScale};
  v4 vzs = {0, 0, 0, 0}, vz1 = vzs, vrb = vzs, vfin = vzs, vsd = vzs, vrel = vzs, vobj = vzs;
  int j = 0;
  for (; j + 4 <= n; j += 4) {
    const v4 zj = load4(zz + j), l = load4(lb + j), u = load4(ub + j), y = load4(yb + j);
    const v4 wj = load4(wz + j), gj = load4(g + j), aj = load4(ay + j), pj = load4(py + j);
    vzs = vmax(vzs, vabs(zj));
    vz1 += vabs(zj);
    vrb = vmax(vrb, vmax(l - zj, zj - u));
    const v4 cj = vmax(vmax(vabs(wj), vabs(gj)), vmax(vmax(vabs(aj), vabs(pj)), vabs(y)));
    vsd = vmax(vsd, cj);
    vrel = vmax(vrel, vabs(wj + gj + aj + pj + y) / vmax(cj, vtiny));
    vobj += zj * (0.5 * wj + gj);
    vfin += zj * 0.0 + (wj + aj + pj + y) * 0.0;
  }
  double zs = 0.0, z1 = 0.0, rb = 0.0, sd = 0.0, rel = 0.0, obj = 0.0, fin = 0.0;
  for (; j < n; ++j) {
    const double zj = zz[j], wj = wz[j], gj = g[j], aj = ay[j], pj = py[j], y = yb[j];
    zs = std::max(zs, std::abs(zj));
    z1 += std::abs(zj);
    rb = std::max(rb, std::max(lb[j] - zj, zj - ub[j]));
    const double cj = std::max(std::max(std::abs(wj), std::abs(gj)), std::max(std::max(std::abs(aj), std::abs(pj)), std::abs(y)));
    sd = std::max(sd, cj);
    rel = std::max(rel, std::abs(wj + gj + aj + pj + y) / std::max(cj, kTinyScale));
    obj += zj * (0.5 * wj + gj);
    fin += zj * 0.0 + (wj + aj + pj + y) * 0.0;
  }
  zs = 1.0 + std::max(zs, hmax(vzs));
  z1 += (vz1[0] + vz1[1]) + (vz1[2] + vz1[3]);
  rb = std::max(rb, hmax(vrb));
  sd = 1.0 + std::max(sd, hmax(vsd));
  rel = std::max(rel, hmax(vrel));
  obj += (vobj[0] + vobj[1]) + (vobj[2] + vobj[3]);
  fin += (vfin[0] + vfin[1]) + (vfin[2] + vfin[3]);
  if (rel > st.dual_tolerance) {  // some variable is not cleared by the lower bound of its scale
    rel = 0.0;
    for (j = 0; j < n; ++j) {
      const double r = std::abs(wz[j] + g[j] + ay[j] + py[j] + yb[j]);
      double rj = r / std::max(cheapDualScale(j), kTinyScale);
      if (rj > st.dual_tolerance) rj = r / std::max(variableDualScale(j, zs), kTinyScale);
      rel = std::max(rel, rj);
    }
  }
  // Bounds: violation / (1 + |z|); complementarity: min(|slack| / (1 + |z|), |y| / dual scale).
  double rp = rb / zs, rc = 0.0;
  for (j = 0; j < n; ++j) {
    const double y = yb[j];
    if (y != 0.0) rc = std::max(rc, std::min(std::abs(zz[j] - (y > 0.0 ? ub[j] : lb[j])) / zs, std::abs(y) / sd));
  }
  // Rows, each judged by its own norm: |a_i z - b_i| / (|a_i| (1 + |z|)). A cheap lower bound of the
  // norm, |a_i z| / |z|_1 <= |a_i|_inf, settles most rows; the norm is computed (once per solve) only for
  // the rows that this bound does not clear. Absent rows (f = +inf) take no part.
  const double tol = st.primal_tolerance, inv_z1 = z1 > 0.0 ? 1.0 / z1 : 0.0;
  for (int i = 0; i < neq; ++i) {
    const double r = std::abs(Az[i] - b[i]);
    fin += Az[i] * 0.0;
    if (!(r > 0.0)) continue;
    double rel = r / (zs * std::abs(Az[i]) * inv_z1);
    if (!(rel <= tol)) rel = r / (zs * eqRowNorm(i));
    rp = std::max(rp, rel);
  }
  for (int i = 0; i < nin; ++i) {
    if (inst[i] == 2) continue;
    const double v = Pz[i] - f[i], y = res.y_ineq_[i];
    fin += Pz[i] * 0.0;
    if (y != 0.0) {
      const double nr = rowNorm(i);
      rc = std::max(rc, std::min(std::abs(v) / (zs * nr), y * nr / sd));
      if (v > 0.0) rp = std::max(rp, v / (zs * nr));
    } else if (v > 0.0) {
      double rel = v / (zs * std::abs(Pz[i]) * inv_z1);
      if (!(rel <= tol)) rel = v / (zs * rowNorm(i));
      rp = std::max(rp, rel);
    }
  }
  res.objective = obj;
  res.primal_residual = rp;
  res.dual_residual = rel;
  res.complementarity = rc;
  *finite = std::isfinite(res.primal_residual) && std::isfinite(res.dual_residual) && std::isfinite(res.complementarity) &&
            fin == 0.0;
  return *finite && res.primal_residual <= st.primal_tolerance && res.dual_residual <= st.dual_tolerance &&
         res.complementarity <= st.primal_tolerance;
}

double QpSolverImpl::cheapDualScale(int j) const {
  return std::max(std::max(std::abs(t5[j]), std::abs(g[j])),
                  std::max(std::max(std::abs(t3[j]), std::abs(dz[j])), std::abs(res.y_bound_[j])));
}

double QpSolverImpl::variableDualScale(int j, double zs) const {
  double c = 0.0;  // the constraint terms in absolute value (absent rows have y = 0)
  const double* a = A + j * lda;
  for (int i = 0; i < neq; ++i) c += std::abs(res.y_eq_[i] * a[i]);
  if (j < npc) {
    const double* p = P + j * ldp;
    for (int i = 0; i < nin; ++i) c += std::abs(res.y_ineq_[i] * p[storedRow(i)]);
  }
  return std::max(std::max(hf.rowNorm(j) * zs, cheapDualScale(j)), c);
}

LOCOQP_HOT
void QpSolverImpl::exportWorkingSolution() {
  clamped = false;
  res_from_working = true;
  for (int j = 0; j < n; ++j) res.z_[j] = z[j];
  for (int i = 0; i < neq; ++i) res.y_eq_[i] = 0.0;
  for (int i = 0; i < nin; ++i) {
    res.y_ineq_[i] = 0.0;
    res.ineq_state_[i] = 0;
  }
  int na = 0;
  for (int k = 0; k < m; ++k) {
    const int code = wrow[k];
    if (code < neq) {
      res.y_eq_[code] = lam[k];
    } else {
      res.y_ineq_[code - neq] = std::max(lam[k], 0.0);
      clamped |= lam[k] < 0.0;
      res.ineq_state_[code - neq] = 1;
      ++na;
    }
  }
  int nb = 0;
  for (int j = 0; j < n; ++j) {
    const signed char s = bst[j];
    double y = 0.0;
    signed char state = 0;
    if (s == kUpper) {
      y = std::max(ybnd[j], 0.0);
      clamped |= ybnd[j] < 0.0;
      state = 1;
    } else if (s == kLower) {
      y = std::min(ybnd[j], 0.0);
      clamped |= ybnd[j] > 0.0;
      state = -1;
    } else if (s == kFixedEq) {
      y = ybnd[j];
      state = y >= 0.0 ? 1 : -1;
    }
    res.y_bound_[j] = y;
    res.bound_state_[j] = state;
    if (state != 0) ++nb;
  }
  res.num_active_ineq_ = na;
  res.num_active_bounds_ = nb;
}

}  // namespace locoqp
