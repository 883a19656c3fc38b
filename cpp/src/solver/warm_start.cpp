// The warm start of Kuindersma, Permenter and Tedrake (ICRA 2014, eqs. 20-21): the starting working set
// from the previous solve's active set, and the memory of that active set.

#include "workspace.hpp"

namespace locoqp {

void QpSolverImpl::saveWarmStart() {
  // a guess of another size (and not the caller's) is kept as the remembered one
  if (st.warm_start_recall > 0 && ws_have && ws_neq >= 0 && !warmStartFits(n, neq, nin)) {
    swapWarmStarts();
    ws2_age = 0;
  }
  ws_nin_active = 0;
  for (int k = 0; k < m; ++k)
    if (wrow[k] >= neq) ws_in[ws_nin_active++] = wrow[k] - neq;
  for (int j = 0; j < n; ++j) ws_b[j] = (bst[j] == kLower || bst[j] == kUpper) ? bst[j] : 0;
  ws_n = n;
  ws_neq = neq;
  ws_nin = nin;
  ws_have = true;
}

// Before the starting working set: a guess of another size gives way to the remembered one if that one
// is of this size and at most warm_start_recall solves old (the other size's guess is then remembered).
void QpSolverImpl::recallWarmStart() {
  if (ws2_have && ws2_age < std::numeric_limits<int>::max()) ++ws2_age;
  if (st.warm_start_recall <= 0 || !ws_have || ws_neq < 0 || warmStartFits(n, neq, nin)) return;
  if (!ws2_have || ws2_age > st.warm_start_recall || !(ws2_n == n && ws2_neq == neq && ws2_nin == nin)) return;
  swapWarmStarts();
  ws2_age = 0;
}

// The paper's warm start (eqs. 20-21): the starting working set is the previous solve's active set
// (bounds only if n is unchanged), the equalities and the fixed variables (lb = ub), factored.
void QpSolverImpl::startWorkingSet(bool use_guess) {
  for (int j = 0; j < n; ++j) {
    signed char s = kFree;
    const double l = lbj(j), u = ubj(j);
    if (l == u) s = kFixedEq;
    else if (use_guess && ws_n == n) {  // a size change (contact switch) invalidates the bound guess
      if (ws_b[j] == kLower && std::isfinite(l)) s = kLower;
      if (ws_b[j] == kUpper && std::isfinite(u)) s = kUpper;
    }
    bst[j] = s;
    freev[j] = s == kFree;
    z[j] = s == kUpper ? u : (s == kLower || s == kFixedEq) ? l : 0.0;
    ybnd[j] = 0.0;
  }
  int mc = 0;
  for (int i = 0; i < neq; ++i) {
    wrow[mc++] = i;
    eqst[i] = 0;
  }
  if (use_guess)
    for (int t = 0; t < ws_nin_active; ++t) {
      const int i = ws_in[t];
      if (i < nin && inst[i] == 0 && mc < mmax) {
        wrow[mc++] = neq + i;
        inst[i] = 1;
      }
    }
  const int rejected_eq = factorFromScratch(mc);
  if (rejected_eq > 0 && use_guess) {
    refactorWithoutGuessedBounds();
  }
}

}  // namespace locoqp
