// The working set: factorization from scratch of a candidate set (dependent rows rejected), rows and
// bounds leaving it (factor downdates), the refactorization without guessed bounds, and the bulk
// correction of a wrong guess. (Entering is in workspace.hpp: enterRow, enterBound.)

#include "workspace.hpp"

namespace locoqp {

// ---------------------------------------------------------------------------------------------
// Factorization from scratch of the candidate working set wrow[0..mc) (equalities first).
// Dependent rows are rejected (equalities: eqst = 1; inequalities: leave the set).
// Returns the number of equalities rejected.
LOCOQP_HOT
int QpSolverImpl::factorFromScratch(int mc) {
  LOCOQP_COUNT(20)
  LOCOQP_PROF_START
  hf.setFree(freev.data());
  // rows in the order A rows (ascending), then P rows; the factor follows the same order
  int ma = 0, mp = 0;
  for (int k = 0; k < mc; ++k)
    if (wrow[k] < neq) a_idx[ma++] = wrow[k];
  for (int k = 0; k < mc; ++k)
    if (wrow[k] >= neq) p_idx[mp++] = wrow[k] - neq;
  std::sort(a_idx.data(), a_idx.data() + ma);
  for (int k = 0; k < ma; ++k) wrow[k] = a_idx[k];
  for (int k = 0; k < mp; ++k) wrow[ma + k] = neq + p_idx[k];
  // Rc = the candidate rows (column by column: contiguous reads of A when its rows are a run)
  {
    const Index ld = Rc.rows();
    const bool a_contig = ma > 0 && a_idx[ma - 1] - a_idx[0] == ma - 1;
    const int mc4 = (mc + 3) & ~3;
    for (int j = 0; j < n; ++j) {
      double* col = Rc.data() + j * ld;
      if (a_contig) {
        const double* src = A + a_idx[0] + j * lda;
        for (int k = 0; k < ma; ++k) col[k] = src[k];
      } else {
        const double* src = A + j * lda;
        for (int k = 0; k < ma; ++k) col[k] = src[a_idx[k]];
      }
      if (j < npc) {
        const double* srcp = P + j * ldp;
        for (int k = 0; k < mp; ++k) col[ma + k] = rowSign(p_idx[k]) * srcp[storedRow(p_idx[k])];
      } else {
        for (int k = 0; k < mp; ++k) col[ma + k] = 0.0;
      }
      for (int k = mc; k < mc4; ++k) col[k] = 0.0;
    }
  }
  LOCOQP_PROF(0)
  hf.formSchur(mc, Rc.data(), Rc.rows(), L.data(), L.ld());
  LOCOQP_PROF(1)
  L.factorizeInPlace(mc, st.dependency_tolerance, kept.data());
  ++factorizations;
  LOCOQP_PROF(2)
  int mk = 0, rejected_eq = 0;
  for (int k = 0; k < mc; ++k) {
    const int code = wrow[k];
    if (kept[k]) {
      wrow[mk++] = code;
      if (code < neq) eqst[code] = 0;
      else inst[code - neq] = 1;
    } else if (code < neq) {
      eqst[code] = 1;
      ++rejected_eq;
    } else {
      inst[code - neq] = 0;
    }
  }
  if (mk < mc) {  // compact Rc to the kept rows
    const Index ld = Rc.rows();
    for (int j = 0; j < n; ++j) {
      double* col = Rc.data() + j * ld;
      int r = 0;
      for (int k = 0; k < mc; ++k)
        if (kept[k]) col[r++] = col[k];
      for (; r < mc; ++r) col[r] = 0.0;
    }
  }
  m = mk;
  for (int k = 0; k < m; ++k) lam[k] = 0.0;
  return rejected_eq;
}

LOCOQP_HOT
void QpSolverImpl::dropRow(int k) {
  LOCOQP_COUNT(22)
  pz_current = false;
  pz_of_z = false;
  const int code = wrow[k];
  L.remove(k);
  for (int i = k; i < m - 1; ++i) {
    wrow[i] = wrow[i + 1];
    lam[i] = lam[i + 1];
  }
  const Index ld = Rc.rows();
  for (int j = 0; j < n; ++j) {
    double* col = Rc.data() + j * ld;
    for (int i = k; i < m - 1; ++i) col[i] = col[i + 1];
    col[m - 1] = 0.0;
  }
  --m;
  inst[code - neq] = 0;
}

// Frees variable j (its bound leaves the working set): S gains c c' / gamma.
LOCOQP_HOT
bool QpSolverImpl::dropBound(int j) {
  LOCOQP_COUNT(23)
  hf.unfix(j);
  freev[j] = true;
  bst[j] = kFree;
  ybnd[j] = 0.0;
  for (int i = 0; i < n; ++i) wv[i] = 0.0;
  int b0, b1;
  hf.inverseColumn(j, wv.data(), &b0, &b1);
  const double gamma = wv[j];
  if (!(gamma > 0.0)) return false;
  workingTimesRange(wv.data(), cv.data(), b0, b1);
  const double s = 1.0 / std::sqrt(gamma);
  for (int k = 0; k < m; ++k) cv[k] *= s;
  L.update(cv.data());
  return true;
}

// An equality row was rejected as dependent: possibly only because of guessed bounds (the warm
// start's, or the fallback's active bounds), which remove free columns. Frees every guessed bound
// and refactors the equalities and the working inequality rows. Returns the equalities rejected
// then, or -1 (nothing done) if no bound was guessed.
int QpSolverImpl::refactorWithoutGuessedBounds() {
  bool had_bounds = false;
  for (int j = 0; j < n; ++j)
    if (bst[j] == kLower || bst[j] == kUpper) {
      bst[j] = kFree;
      freev[j] = true;
      had_bounds = true;
    }
  if (!had_bounds) return -1;
  int mc = 0;
  for (int i = 0; i < neq; ++i) wrow[mc++] = i;
  for (int i = 0; i < nin; ++i)
    if (inst[i] == 1) wrow[mc++] = neq + i;
  return factorFromScratch(mc);
}

bool QpSolverImpl::bulkCorrect(int min_changes, int mode) {
  computeSolution();
  const double dthr = 0.5 * st.dual_tolerance * (1.0 + normInf(g, n));
  if (nin > 0) timesP(z.data(), Pz.data());
  const double zs = zScale(), pthr = 0.5 * st.primal_tolerance * zs;
  int changes = 0;  // the changes `mode` would make
  if (mode & kBulkDrop)
    for (int k = 0; k < m; ++k)
      if (wrow[k] >= neq && lam[k] < -dthr) ++changes;
  for (int j = 0; j < n; ++j) {
    const signed char sj = bst[j];
    if ((mode & kBulkDrop) && (sj == kLower || sj == kUpper) && sj * ybnd[j] < -dthr) ++changes;
    if ((mode & kBulkFixBounds) && freev[j] && (lbj(j) - z[j] > pthr || z[j] - ubj(j) > pthr)) ++changes;
  }
  if (mode & kBulkAddRows)
    for (int i = 0; i < nin; ++i)
      if (inst[i] == 0 && rowViolated(i, Pz[i] - f[i], zs)) ++changes;
  if (changes < min_changes) {
    pz_current = true;
    return false;
  }
  pz_of_z = false;
  ++iterations;
  int mk = 0;
  for (int k = 0; k < m; ++k) {
    const int code = wrow[k];
    if ((mode & kBulkDrop) && code >= neq && lam[k] < -dthr) inst[code - neq] = 0;
    else wrow[mk++] = code;
  }
  for (int i = 0; i < neq; ++i)  // equalities rejected as dependent are candidates again
    if (eqst[i] == 1) wrow[mk++] = i;
  for (int i = 0; i < nin && mk < mmax; ++i)
    if ((mode & kBulkAddRows) && inst[i] == 0 && rowViolated(i, Pz[i] - f[i], zs)) {
      wrow[mk++] = neq + i;
      inst[i] = 1;
    }
  int nfixed = 0;  // variables fixed by this step, in bulk_fixed
  for (int j = 0; j < n; ++j) {
    const signed char sj = bst[j];
    if ((mode & kBulkDrop) && (sj == kLower || sj == kUpper) && sj * ybnd[j] < -dthr) {
      bst[j] = kFree;
      freev[j] = true;
    } else if (!(mode & kBulkFixBounds)) {
    } else if (freev[j] && lbj(j) - z[j] > pthr) {
      bst[j] = kLower;
      freev[j] = false;
      z[j] = lbj(j);
      bulk_fixed[nfixed++] = j;
    } else if (freev[j] && z[j] - ubj(j) > pthr) {
      bst[j] = kUpper;
      freev[j] = false;
      z[j] = ubj(j);
      bulk_fixed[nfixed++] = j;
    }
  }
  int rejected_before = 0;
  for (int i = 0; i < neq; ++i) rejected_before += eqst[i] == 1;
  const int rejected = factorFromScratch(mk);
  if (nfixed > 0 && rejected > rejected_before) {
    // Fixing these bounds together would leave equality rows dependent on the free columns (they
    // cannot all hold with the equalities): the step would lose equalities, not bounds. Undo the
    // fixes; the active-set iterations add bounds one at a time with the dependence test.
    for (int t = 0; t < nfixed; ++t) {
      bst[bulk_fixed[t]] = kFree;
      freev[bulk_fixed[t]] = true;
    }
    int mc = m;
    for (int i = 0; i < neq; ++i)
      if (eqst[i] == 1) wrow[mc++] = i;
    factorFromScratch(mc);
  }
  return true;
}

}  // namespace locoqp
