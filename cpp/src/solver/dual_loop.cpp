// The dual active-set loop (Goldfarb and Idnani 1983): pricing of the violated constraints, the step
// that adds one (dropping blocking constraints), the infeasibility certificates, the loop itself, and
// the paper's add-all / drop-all loop kept for comparison.

#include "workspace.hpp"

namespace locoqp {

LOCOQP_HOT
bool QpSolverImpl::mostViolated(Cand* c) {
  if (nin > 0 && !pz_current) timesP(z.data(), Pz.data());
  pz_current = false;
  pz_of_z = true;
  const double zs = zScale(), thr = 0.5 * st.primal_tolerance * zs;
  double best = 0.0;
  bool found = false;
  for (int i = 0; i < nin; ++i) {
    if (inst[i] != 0) continue;
    const double v = Pz[i] - f[i];
    if (rowViolated(i, v, zs)) {
      const double sv = v / (st.metric_pricing ? rowMetric(i) : rowNorm(i));
      if (sv > best) {
        best = sv;
        *c = {true, i, 1};
        found = true;
      }
    }
  }
  for (int j = 0; j < n; ++j) {
    if (!freev[j]) continue;
    const double vl = lbj(j) - z[j];
    const double vu = z[j] - ubj(j);
    if (!(vl > thr) && !(vu > thr)) continue;
    const double sc = st.metric_pricing ? boundMetric(j) : 1.0;
    if (vl > thr && vl / sc > best) {
      best = vl / sc;
      *c = {false, j, -1};
      found = true;
    }
    if (vu > thr && vu / sc > best) {
      best = vu / sc;
      *c = {false, j, 1};
      found = true;
    }
  }
  return found;
}

// Is z primal feasible (within mostViolated's threshold)? Computes Pz = P z (no pricing).
LOCOQP_HOT
bool QpSolverImpl::feasibleNow() {
  if (nin > 0) timesP(z.data(), Pz.data());
  pz_current = false;
  pz_of_z = true;
  const double zs = zScale(), thr = 0.5 * st.primal_tolerance * zs;
  bool bad = false;
  for (int i = 0; i < nin; ++i) bad |= (inst[i] == 0) && rowViolated(i, Pz[i] - f[i], zs);
  for (int j = 0; j < n; ++j) bad |= freev[j] & ((lb[j] - z[j] > thr) | (z[j] - ub[j] > thr));
  return !bad;
}

// The step of adding the constraint whose normal is in av (w = W^-1 a in wv, c = R w in cv, aw = a'w
// from direction()): r = S^-1 c (rv, with lv = L^-1 c), dz = W^-1 R'r - w (free part), the bound
// multipliers' rates dy_B = -(W dz - R'r + a)_B (dyb); the working multipliers' rates are -r.
// Returns delta = a'w - c'S^-1 c, the pivot of the bordered factor (0 if a depends on the working rows).
LOCOQP_HOT
double QpSolverImpl::stepDirection(double aw) {
  for (int k = 0; k < m; ++k) lv[k] = cv[k];
  L.forward(lv.data());
  double ll = 0.0;
  for (int k = 0; k < m; ++k) {
    rv[k] = lv[k];
    ll += lv[k] * lv[k];
  }
  L.backward(rv.data());
  double* q = t1.data();
  for (int j = 0; j < n; ++j) q[j] = 0.0;
  workingTransposeAdd(rv.data(), q);
  hf.applyInverse(q, t2.data());
  for (int j = 0; j < n; ++j) dz[j] = freev[j] ? t2[j] - wv[j] : 0.0;
  hf.multiply(dz.data(), t3.data());
  for (int j = 0; j < n; ++j) dyb[j] = freev[j] ? 0.0 : -(t3[j] - q[j] + av[j]);
  return aw - ll;
}

// Certificate for an equality row i that was rejected as dependent and does not hold: the ray of
// adding "sign (a_i z - b_i) <= 0" to the working set.
bool QpSolverImpl::certifyDependentEquality(int i, double residual) {
  const int sigma = residual > 0.0 ? 1 : -1;
  for (int j = 0; j < n; ++j) av[j] = sigma * A[i + j * lda];
  const double aw = direction(Cand{true, -1, 1});
  stepDirection(aw);
  for (int k = 0; k < m; ++k)
    if (wrow[k] >= neq && -rv[k] < 0.0) return false;  // a working inequality's multiplier would turn negative
  rayFromStep(2, i, sigma);
  return certifyInfeasible();
}

// Goldfarb-Idnani step: add the violated constraint p, dropping blocking constraints on the way.
LOCOQP_HOT
AddOutcome QpSolverImpl::addConstraint(const Cand& p) {
  LOCOQP_COUNT(21)
  LOCOQP_PROF_START
  pz_current = false;
  pz_of_z = false;
  double tp = 0.0;  // multiplier of p
  // a = normal of p (full vector), rhs
  const double rhs = loadNormal(p);
  double sviol = MapVec(av.data(), n).dot(MapVec(z.data(), n)) - rhs;
  // After a partial step that dropped a working row, w = W^-1 a and a'w are unchanged (same free
  // set) and c = R w loses that row's entry: only the factor solves are redone.
  bool have_dir = false;
  double aw = 0.0;
  for (;;) {
    if (budgetSpent()) return AddOutcome::IterationLimit;
    // direction
    if (have_dir) have_dir = false;
    else aw = direction(p);
    LOCOQP_PROF(26)
    const double delta = stepDirection(aw);
    LOCOQP_PROF(28)
    // step lengths
    double tpart = kInf;
    bool block_row = false;
    int block_idx = -1;
    for (int k = 0; k < m; ++k) {
      if (wrow[k] < neq) continue;
      const double dl = -rv[k];
      if (dl < 0.0) {
        const double ratio = std::max(lam[k], 0.0) / -dl;
        if (ratio < tpart) {
          tpart = ratio;
          block_row = true;
          block_idx = k;
        }
      }
    }
    for (int j = 0; j < n; ++j) {
      const signed char s = bst[j];
      if (s != kLower && s != kUpper) continue;
      const double rate = s * dyb[j];
      if (rate < 0.0) {
        const double ratio = std::max(s * ybnd[j], 0.0) / -rate;
        if (ratio < tpart) {
          tpart = ratio;
          block_row = false;
          block_idx = j;
        }
      }
    }
    const bool independent = aw > 0.0 && delta > st.dependency_tolerance * aw;
    double tfull = independent ? std::max(sviol, 0.0) / delta : kInf;
    if (tpart == kInf && tfull == kInf) {
      // p looks linearly dependent on the working constraints and no multiplier blocks: the rates of
      // the multipliers along the step are a Farkas ray, if it holds to tolerance. If it does not, p
      // is only nearly dependent: with a positive pivot it enters all the same (the final KKT check
      // judges the result), else the solve is uncertified (the fallback runs).
      rayFromStep(p.is_row ? 1 : 0, p.idx, p.sigma);
      if (certifyInfeasible()) return AddOutcome::Infeasible;
      if (!(delta > 0.0) || !(aw > 0.0)) return AddOutcome::Uncertified;
      tfull = std::max(sviol, 0.0) / delta;
    }
    const double t = std::min(tpart, tfull);
    for (int j = 0; j < n; ++j) z[j] += t * dz[j];
    for (int k = 0; k < m; ++k) lam[k] -= t * rv[k];
    for (int j = 0; j < n; ++j)
      if (!freev[j]) ybnd[j] += t * dyb[j];
    tp += t;
    sviol -= t * delta;
    ++iterations;
    LOCOQP_PROF(29)
    if (tfull <= tpart) {
      // full step: p joins the working set
      if (p.is_row) {
        if (m >= mmax) return AddOutcome::Failure;
        enterRow(p.idx, delta, tp);
      } else if (!enterBound(p.idx, p.sigma, aw, p.sigma * tp)) {
        return AddOutcome::Failure;
      }
      LOCOQP_PROF(30)
      return AddOutcome::Added;
    }
    // partial step: the blocking constraint leaves
    LOCOQP_TRACE("    partial step %.3g: %s %d leaves\n", t, block_row ? "row" : "bound", block_row ? wrow[block_idx] - neq : block_idx)
    if (block_row) {
      for (int k = block_idx; k < m - 1; ++k) cv[k] = cv[k + 1];
      dropRow(block_idx);
      have_dir = true;
    } else {
      if (!dropBound(block_idx)) return AddOutcome::Failure;
    }
    LOCOQP_PROF(31)
  }
}

// After a failed KKT check of a working-set point whose exported multipliers were clamped (res from
// exportWorkingSolution, the products of computeResiduals still in t3, t5, dz): the working inequality
// row or bound whose wrong-sign multiplier, clamped to 0, leaves the largest stationarity residual
// relative to a variable's own dual scale (variableDualScale). mostNegative judges multipliers against
// one scale for the whole QP, so a bound of a variable whose terms are all tiny (a soft variable with
// W_jj ~ 1e-8 coupled through small multipliers) can keep a wrong-sign multiplier that is negligible
// for the QP but not for that variable. If the largest such residual exceeds half the dual tolerance,
// the constraint leaves the working set (an ordinary drop of a negative multiplier). Returns 1 if one
// left, 0 if none qualifies, -1 if the factor update failed.
int QpSolverImpl::dropWrongSignMultiplier() {
  const double zs = 1.0 + normInf(res.z_.data(), n);
  double* scale = t1.data();
  for (int j = 0; j < n; ++j) scale[j] = std::max(variableDualScale(j, zs), kTinyScale);
  double best = 0.5 * st.dual_tolerance;
  bool is_row = false;
  int idx = -1;
  for (int j = 0; j < n; ++j) {
    const signed char s = bst[j];
    if ((s != kLower && s != kUpper) || !(s * ybnd[j] < 0.0)) continue;
    const double e = std::abs(ybnd[j]) / scale[j];
    if (e > best) {
      best = e;
      is_row = false;
      idx = j;
    }
  }
  for (int k = 0; k < m; ++k) {
    if (wrow[k] < neq || !(lam[k] < 0.0)) continue;
    const double* p = P + storedRow(wrow[k] - neq);  // (|entries|: the sign of a mirrored row does not matter)
    for (int j = 0; j < npc; ++j) {
      const double e = std::abs(lam[k] * p[j * ldp]) / scale[j];
      if (e > best) {
        best = e;
        is_row = true;
        idx = k;
      }
    }
  }
  if (idx < 0) return 0;
  LOCOQP_TRACE("  drop %s %d (wrong-sign multiplier, %.3g of a variable's scale)\n", is_row ? "row" : "bound",
               is_row ? wrow[idx] - neq : idx, best)
  ++iterations;
  if (is_row) dropRow(idx);
  else if (!dropBound(idx)) return -1;
  return 1;
}

// Runs the active-set method from the current working set (already factored).
// Returns the status; on Optimal the solution is exported in res.
// have_point: computeSolution has run on the current working set already.
constexpr int kMaxCleanups = 2;  // refactorizations from scratch before the loop gives up (more do not help: measured)
QpStatus QpSolverImpl::activeSetLoop(const char** msg, bool have_point) {
  int cleanups = 0;
  // After a full Goldfarb-Idnani step, (z, lam, ybnd) are already the minimizer on the new working
  // manifold (updated along the step): no recomputation. The point is recomputed from the
  // factorization before it is accepted (clears the drift of the updates, and the residual check
  // reuses the products of computeSolution).
  bool stepped = false;
  bool skip_solve = have_point;
  bool try_primal = st.primal_iterations > 0;
  for (;;) {
    LOCOQP_PROF_START
    const bool from_step = stepped;
    if (!stepped && !skip_solve) computeSolution();
    stepped = skip_solve = false;
    LOCOQP_PROF(3)
    const double dthr = 0.5 * st.dual_tolerance * (1.0 + normInf(g, n));
    bool is_row = false;
    int idx = -1;
    const bool negative = mostNegative(dthr, &is_row, &idx);
    if (negative && try_primal && neg_count >= 2) {
      // first pass only: a feasible point with two or more negative multipliers goes to the primal
      // phase (with one, the dual method's drop is the same first step, without the feasibility
      // check and the ratio test: measured cheaper)
      try_primal = false;
      if (feasibleNow()) {
        const bool done = primalPhase(dthr, st.primal_iterations);
        skip_solve = done;  // done: z is the minimizer on the final working set
        continue;
      }
    }
    if (negative) {
      LOCOQP_TRACE("  drop %s %d (mult %.3g) m=%d\n", is_row ? "row" : "bound", is_row ? wrow[idx] - neq : idx,
                   is_row ? lam[idx] : ybnd[idx], m)
      if (budgetSpent()) {
        *msg = "iteration limit";
        return QpStatus::IterationLimit;
      }
      ++iterations;
      LOCOQP_PROF(4)
      if (is_row) dropRow(idx);
      else if (!dropBound(idx)) {
        *msg = "factorization update failed";
        return QpStatus::NumericalFailure;
      }
      LOCOQP_PROF(15)
      continue;
    }
    Cand c{};
    LOCOQP_PROF(4)
    const bool viol = mostViolated(&c);
    LOCOQP_PROF(5)
    if (!viol && from_step) {
      // The point updated along the step: accept it if its residuals (all products recomputed from
      // the point) are within tolerance, else recompute it from the factorization and check again.
      exportWorkingSolution();
      bool finite = true;
      const bool ok_step = computeResiduals(&finite, false);
      LOCOQP_PROF(7)
      if (ok_step) return QpStatus::Optimal;
      LOCOQP_COUNT(25)
      continue;
    }
    if (!viol) {
      exportWorkingSolution();
      bool finite = true;
      LOCOQP_PROF(6)
      const bool ok = computeResiduals(&finite, !clamped);
      LOCOQP_PROF(7)
      if (ok) return QpStatus::Optimal;
      if (!finite) {
        *msg = "non-finite values";
        nonfinite = true;
        return QpStatus::NumericalFailure;
      }
      if (clamped) {  // a wrong-sign multiplier that matters for its variable leaves the working set
        if (budgetSpent()) {
          *msg = "iteration limit";
          return QpStatus::IterationLimit;
        }
        const int dropped = dropWrongSignMultiplier();
        if (dropped < 0) {
          *msg = "factorization update failed";
          return QpStatus::NumericalFailure;
        }
        if (dropped > 0) continue;
      }
      // Residuals slightly above tolerance: iterative refinement on the same factorization.
      bool refined_ok = false;
      for (int it = 0; it < 2 && !refined_ok; ++it) {
        refineOnce();
        exportWorkingSolution();
        refined_ok = computeResiduals(&finite);
      }
      if (refined_ok) return QpStatus::Optimal;
      // Residuals above tolerance although the working set looks optimal: refactor once from
      // scratch (clears the drift of the updates) and try again.
      if (cleanups++ >= kMaxCleanups) {
        // A dependent equality that does not hold although the rest is clean: the equalities are
        // inconsistent.
        const double zs = zScale();
        for (int i = 0; i < neq; ++i) {
          const double r = eqRowDot(i, z.data()) - b[i];
          if (eqst[i] == 1 && std::abs(r) > st.primal_tolerance * zs * eqRowNorm(i)) {
            if (certifyDependentEquality(i, r)) {
              *msg = "infeasible: linearly dependent equality rows with inconsistent right-hand sides (Farkas certificate checked)";
              return QpStatus::Infeasible;
            }
            *msg = "an equality rejected as dependent does not hold, and no infeasibility certificate holds";
            return QpStatus::NumericalFailure;
          }
        }
        *msg = "KKT residuals above tolerance";
        return QpStatus::NumericalFailure;
      }
      int mc = m;
      const int rej = factorFromScratch(mc);
      (void)rej;
      continue;
    }
    LOCOQP_TRACE("  add %s %d side %d m=%d\n", c.is_row ? "row" : "bound", c.idx, c.sigma, m)
    const AddOutcome out = addConstraint(c);
    LOCOQP_PROF(14)
    stepped = out == AddOutcome::Added;
    if (out == AddOutcome::Infeasible) {
      *msg = "infeasible: a violated constraint depends linearly on active ones (Farkas certificate checked)";
      return QpStatus::Infeasible;
    }
    if (out == AddOutcome::Uncertified) {
      // the factor's rounding may hide an independent row: refactor from scratch and go on
      if (cleanups++ >= kMaxCleanups) {
        *msg = "a violated constraint looked dependent on the active ones, but no infeasibility certificate holds";
        return QpStatus::NumericalFailure;
      }
      factorFromScratch(m);
      continue;
    }
    if (out == AddOutcome::IterationLimit) {
      *msg = "iteration limit";
      return QpStatus::IterationLimit;
    }
    if (out == AddOutcome::Failure) {
      // rebuild the factorization from scratch for the current working set and go on
      if (cleanups++ >= kMaxCleanups) {
        *msg = "factorization update failed";
        return QpStatus::NumericalFailure;
      }
      factorFromScratch(m);
    }
  }
}

// The paper's loop: add all violated, drop all negative multipliers, refactor, repeat.
QpStatus QpSolverImpl::paperLoop(const char** msg) {
  for (;;) {
    computeSolution();
    const double dthr = 0.5 * st.dual_tolerance * (1.0 + normInf(g, n));
    if (nin > 0) timesP(z.data(), Pz.data());
    const double zs = zScale(), pthr = 0.5 * st.primal_tolerance * zs;
    bool changed = false;
    // drop negative multipliers
    int mk = 0;
    for (int k = 0; k < m; ++k) {
      const int code = wrow[k];
      if (code >= neq && lam[k] < -dthr) {
        inst[code - neq] = 0;
        changed = true;
      } else {
        wrow[mk++] = code;
      }
    }
    for (int j = 0; j < n; ++j) {
      const signed char s = bst[j];
      if ((s == kLower || s == kUpper) && s * ybnd[j] < -dthr) {
        bst[j] = kFree;
        freev[j] = true;
        changed = true;
      }
    }
    // add violated
    for (int i = 0; i < nin; ++i)
      if (inst[i] == 0 && rowViolated(i, Pz[i] - f[i], zs) && mk < mmax) {
        wrow[mk++] = neq + i;
        changed = true;
      }
    for (int j = 0; j < n; ++j) {
      if (!freev[j]) continue;
      if (lbj(j) - z[j] > pthr) {
        bst[j] = kLower;
        freev[j] = false;
        z[j] = lbj(j);
        changed = true;
      } else if (z[j] - ubj(j) > pthr) {
        bst[j] = kUpper;
        freev[j] = false;
        z[j] = ubj(j);
        changed = true;
      }
    }
    if (!changed) {
      exportWorkingSolution();
      bool finite = true;
      if (computeResiduals(&finite)) return QpStatus::Optimal;
      *msg = finite ? "KKT residuals above tolerance" : "non-finite values";
      return QpStatus::NumericalFailure;
    }
    ++iterations;
    if (budgetSpent()) {
      *msg = "iteration limit (the paper's loop cycles or is slow)";
      return QpStatus::IterationLimit;
    }
    factorFromScratch(mk);
  }
}

}  // namespace locoqp
