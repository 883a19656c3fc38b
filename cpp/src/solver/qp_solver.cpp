// The facade: settings and input checks, solve() (the order of the phases), and the public QpSolver.

#include "locoqp/solver/qp_solver.hpp"

#include "workspace.hpp"

#ifdef LOCOQP_SOLVER_PROFILE
extern "C" {
unsigned long long locoqp_prof[32];
}
#endif
#ifdef LOCOQP_SOLVER_TRACE
extern "C" {
int locoqp_trace = 0;
}
#endif

namespace locoqp {

const char* toString(QpStatus s) {
  switch (s) {
    case QpStatus::Optimal: return "Optimal";
    case QpStatus::Infeasible: return "Infeasible";
    case QpStatus::IterationLimit: return "IterationLimit";
    case QpStatus::NumericalFailure: return "NumericalFailure";
    case QpStatus::InvalidInput: return "InvalidInput";
    case QpStatus::TimeLimit: return "TimeLimit";
  }
  return "?";
}
const char* toString(QpPath p) {
  switch (p) {
    case QpPath::None: return "None";
    case QpPath::WarmStart: return "WarmStart";
    case QpPath::ActiveSet: return "ActiveSet";
    case QpPath::Fallback: return "Fallback";
  }
  return "?";
}
const char* toString(QpMethod m) {
  switch (m) {
    case QpMethod::ActiveSet: return "ActiveSet";
    case QpMethod::PaperLoop: return "PaperLoop";
  }
  return "?";
}

QpSolverImpl::QpSolverImpl(int n_max, int neq_max, int nin_max, const QpSettings& s) {
  if (n_max <= 0) throw std::invalid_argument("QpSolver: max_variables must be positive, got " + std::to_string(n_max));
  if (neq_max < 0) throw std::invalid_argument("QpSolver: max_equalities must be >= 0, got " + std::to_string(neq_max));
  if (nin_max < 0) throw std::invalid_argument("QpSolver: max_inequalities must be >= 0, got " + std::to_string(nin_max));
  checkSettings(s);
  st = s;
  nmax = n_max;
  neqmax = neq_max;
  ninmax = nin_max;
  mcap = neqmax + std::min(ninmax, nmax);  // candidate rows of a from-scratch factorization
  mmax = std::max(1, mcap);
  hf.reserve(nmax, mmax);
  L.reserve(mmax);
  wrow.setZero(mmax);
  lam.setZero(mmax);
  bst.setZero(nmax);
  freev.setConstant(nmax, true);
  // the per-size buffers (sizes: n, equality rows, inequality rows, working rows; at least 1 where a size may be 0)
  const int neq1 = std::max(1, neqmax), nin1 = std::max(1, ninmax);
  for (Eigen::VectorXd* v : {&z, &ybnd, &t1, &t2, &t3, &t4, &t5, &av, &wv, &dz, &dyb, &zp, &fb_z, &fb_yb, &fb_z0,
                             &fb_yb0, &ray_b, &res.z_, &res.y_bound_})
    v->setZero(nmax);
  for (Eigen::VectorXd* v : {&Az, &lam_eq, &eqnorm, &ray_eq, &fb_yeq, &fb_yeq0, &res.y_eq_}) v->setZero(neq1);
  for (Eigen::VectorXd* v : {&Pz, &pnorm, &Pzp, &pmetric, &Pd, &ray_in, &scratch_in, &fb_yin, &fb_yin0, &res.y_ineq_, &f_two})
    v->setZero(nin1);
  for (Eigen::VectorXd* v : {&cv, &lv, &rv, &dlam, &scratch}) v->setZero(mmax);
  eqst.setZero(neq1);
  inst.setZero(nin1);
  bulk_fixed.setZero(nmax);
  ws_in.setZero(nin1);
  ws_b.setZero(nmax);
  ws2_in.setZero(nin1);
  ws2_b.setZero(nmax);
  S.setZero(mmax, mmax);
  // the fallback's ProxQP workspace for the capacity's sizes (a controller's double-support QP)
  if (st.use_fallback) proxqp.reserve(nmax, neqmax, ninmax);
  a_idx.setZero(mmax);
  p_idx.setZero(mmax);
  Rc.setZero(mmax + 4, nmax);
  kept.setConstant(mmax, false);
  codes_tmp.setZero(mmax);
  all_minus_inf.setConstant(nmax, -kInf);
  all_plus_inf.setConstant(nmax, kInf);
  res.ineq_state_.setZero(nin1);
  res.bound_state_.setZero(nmax);
}

void QpSolverImpl::checkSettings(const QpSettings& s) {
  if (s.max_iterations <= 0) throw std::invalid_argument("QpSettings.max_iterations must be positive, got " + std::to_string(s.max_iterations));
  if (!(s.primal_tolerance > 0.0)) throw std::invalid_argument("QpSettings.primal_tolerance must be positive");
  if (!(s.dual_tolerance > 0.0)) throw std::invalid_argument("QpSettings.dual_tolerance must be positive");
  if (!(s.dependency_tolerance > 0.0) || !(s.dependency_tolerance < 1.0))
    throw std::invalid_argument("QpSettings.dependency_tolerance must be in (0, 1)");
  if (!(s.fallback_tolerance > 0.0)) throw std::invalid_argument("QpSettings.fallback_tolerance must be positive");
  if (s.fallback_max_iterations <= 0) throw std::invalid_argument("QpSettings.fallback_max_iterations must be positive");
  if (s.warm_start_recall < 0)
    throw std::invalid_argument("QpSettings.warm_start_recall must be >= 0, got " + std::to_string(s.warm_start_recall));
  if (s.fallback_quick_iterations < 0)
    throw std::invalid_argument("QpSettings.fallback_quick_iterations must be >= 0");
  if (s.bulk_changes < 0) throw std::invalid_argument("QpSettings.bulk_changes must be >= 0, got " + std::to_string(s.bulk_changes));
  if (s.primal_iterations < 0)
    throw std::invalid_argument("QpSettings.primal_iterations must be >= 0, got " + std::to_string(s.primal_iterations));
  if (!(s.time_limit_s > 0.0))
    throw std::invalid_argument("QpSettings.time_limit_s must be positive (+inf: no limit), got " + std::to_string(s.time_limit_s));
  if (!(s.fallback_acceptance_tolerance > 0.0))
    throw std::invalid_argument("QpSettings.fallback_acceptance_tolerance must be positive");
}

// ---------------------------------------------------------------------------------------------
void QpSolverImpl::validate(const BlockDiagonalHessian& Wh, const Eigen::Ref<const Eigen::VectorXd>& g_,
              const Eigen::Ref<const Eigen::MatrixXd>& A_, const Eigen::Ref<const Eigen::VectorXd>& b_,
              const Eigen::Ref<const Eigen::MatrixXd>& P_, const Eigen::Ref<const Eigen::VectorXd>& f_,
              const Eigen::Ref<const Eigen::VectorXd>& lb_, const Eigen::Ref<const Eigen::VectorXd>& ub_) {
  auto fail = [](const std::string& msg) { throw std::invalid_argument(msg); };
  const Index nn = Wh.size();
  const std::string ns = std::to_string(nn);
  if (nn <= 0) fail("W has no variables (n = 0)");
  if (nn > nmax) fail("W has n = " + ns + " variables, above the solver capacity max_variables = " + std::to_string(nmax));
  if (g_.size() != nn) fail("g has " + std::to_string(g_.size()) + " entries, expected n = " + ns);
  if (A_.rows() > 0 && A_.cols() != nn) fail("A has " + std::to_string(A_.cols()) + " columns, expected n = " + ns);
  if (A_.rows() == 0 && A_.cols() != 0 && A_.cols() != nn) fail("A has " + std::to_string(A_.cols()) + " columns, expected n = " + ns);
  if (b_.size() != A_.rows()) fail("b has " + std::to_string(b_.size()) + " entries, expected " + std::to_string(A_.rows()) + " (rows of A)");
  if (A_.rows() > neqmax) fail("A has " + std::to_string(A_.rows()) + " rows, above the solver capacity max_equalities = " + std::to_string(neqmax));
  if (P_.rows() > 0 && P_.cols() != nn) fail("P has " + std::to_string(P_.cols()) + " columns, expected n = " + ns);
  if (P_.rows() == 0 && P_.cols() != 0 && P_.cols() != nn) fail("P has " + std::to_string(P_.cols()) + " columns, expected n = " + ns);
  if (f_.size() != P_.rows()) fail("f has " + std::to_string(f_.size()) + " entries, expected " + std::to_string(P_.rows()) + " (rows of P)");
  if (P_.rows() > ninmax) fail("P has " + std::to_string(P_.rows()) + " rows, above the solver capacity max_inequalities = " + std::to_string(ninmax));
  if (lb_.size() != 0 && lb_.size() != nn) fail("lb has " + std::to_string(lb_.size()) + " entries, expected n = " + ns + " (or 0)");
  if (ub_.size() != 0 && ub_.size() != nn) fail("ub has " + std::to_string(ub_.size()) + " entries, expected n = " + ns + " (or 0)");
  if (Wh.numBlocks() > nmax) fail("W has more blocks than variables");
  // branch-free scans first (vectorized); the entry is named by a second scan only on failure
  if (!detail::allFinite(g_.data(), nn))
    for (Index j = 0; j < nn; ++j)
      if (!std::isfinite(g_[j])) fail("g[" + std::to_string(j) + "] is not finite");
  if (!detail::allFinite(b_.data(), b_.size()))
    for (Index i = 0; i < b_.size(); ++i)
      if (!std::isfinite(b_[i])) fail("b[" + std::to_string(i) + "] is not finite");
  if (!noneNanOr(f_.data(), f_.size(), std::numeric_limits<double>::quiet_NaN()))
    for (Index i = 0; i < f_.size(); ++i)
      if (std::isnan(f_[i])) fail("f[" + std::to_string(i) + "] is NaN");
  checkSide(lb_, "lb", kInf);
  checkSide(ub_, "ub", -kInf);
}

// A lower (bad = +inf) or upper (bad = -inf) side: no NaN, no entry equal to bad (the entry named).
void QpSolverImpl::checkSide(const Eigen::Ref<const Eigen::VectorXd>& v, const char* name, double bad) {
  if (noneNanOr(v.data(), v.size(), bad)) return;
  for (Index j = 0; j < v.size(); ++j)
    if (std::isnan(v[j]) || v[j] == bad)
      throw std::invalid_argument(std::string(name) + "[" + std::to_string(j) + "] is " + (std::isnan(v[j]) ? "NaN" : bad > 0 ? "+inf" : "-inf"));
}

void QpSolverImpl::validateTwoSided(Index nn, const Eigen::Ref<const Eigen::MatrixXd>& C_,
                                    const Eigen::Ref<const Eigen::VectorXd>& lo_, const Eigen::Ref<const Eigen::VectorXd>& hi_) {
  auto fail = [](const std::string& msg) { throw std::invalid_argument(msg); };
  const std::string rows = std::to_string(C_.rows());
  if (C_.cols() > nn)
    fail("C has " + std::to_string(C_.cols()) + " columns, expected at most n = " + std::to_string(nn) + " (the rest are zero)");
  if (2 * C_.rows() > ninmax)
    fail("C has " + rows + " rows, above the solver capacity max_inequalities / 2 = " + std::to_string(ninmax / 2) +
         " (a two-sided row counts as two inequalities)");
  if (lo_.size() != C_.rows()) fail("lo has " + std::to_string(lo_.size()) + " entries, expected " + rows + " (rows of C)");
  if (hi_.size() != C_.rows()) fail("hi has " + std::to_string(hi_.size()) + " entries, expected " + rows + " (rows of C)");
  checkSide(lo_, "lo", kInf);
  checkSide(hi_, "hi", -kInf);
}

// Full finiteness scan of A and P (only when the computed products were not finite).
void QpSolverImpl::checkMatricesFinite() {
  for (int j = 0; j < n; ++j)
    for (int i = 0; i < neq; ++i)
      if (!std::isfinite(A[i + j * lda]))
        throw std::invalid_argument("A[" + std::to_string(i) + ", " + std::to_string(j) + "] is not finite");
  for (int j = 0; j < npc; ++j)
    for (int i = 0; i < npr; ++i)
      if (!std::isfinite(P[i + j * ldp]))
        throw std::invalid_argument(std::string(mirrored ? "C[" : "P[") + std::to_string(i) + ", " + std::to_string(j) + "] is not finite");
}

// ---------------------------------------------------------------------------------------------
void QpSolverImpl::finish(QpStatus status, QpPath path, const char* msg) {
  res.status = status;
  res.path = path;
  res.message = msg;
  res.iterations = iterations;
  res.factorizations = factorizations;
  if (mirrored) {  // one signed multiplier per two-sided row: y_i = y_hi,i - y_lo,i, state +1 at hi, -1 at lo
    for (int i = 0; i < npr; ++i) {
      res.y_ineq_[i] -= res.y_ineq_[npr + i];
      res.ineq_state_[i] = static_cast<signed char>(res.ineq_state_[i] != 0 ? 1 : res.ineq_state_[npr + i] != 0 ? -1 : 0);
    }
    res.n_ineq_ = npr;
  }
}

const QpResult& QpSolverImpl::solve(const BlockDiagonalHessian& Wh, const Eigen::Ref<const Eigen::VectorXd>& g_,
                      const Eigen::Ref<const Eigen::MatrixXd>& A_, const Eigen::Ref<const Eigen::VectorXd>& b_,
                      const Eigen::Ref<const Eigen::MatrixXd>& P_, const Eigen::Ref<const Eigen::VectorXd>& f_,
                      const Eigen::Ref<const Eigen::VectorXd>& lb_, const Eigen::Ref<const Eigen::VectorXd>& ub_,
                      const Eigen::Ref<const Eigen::VectorXd>* lo_) {
  has_deadline = st.time_limit_s < 1e6;  // (+inf, or longer than any solve: no deadline)
  timed_out = false;
  nonfinite = false;
  const auto t_start = (st.measure_time || has_deadline) ? Clock::now() : Clock::time_point();
  if (has_deadline) deadline = t_start + std::chrono::duration_cast<Clock::duration>(std::chrono::duration<double>(st.time_limit_s));
  res.status = QpStatus::InvalidInput;
  res.path = QpPath::None;
  res.iterations = 0;
  res.factorizations = 0;
  res.message = "invalid input";
  LOCOQP_PROF_START
  if (lo_) {
    static const double kNone = 0.0;
    validate(Wh, g_, A_, b_, Eigen::MatrixXd::Map(&kNone, 0, 0), Eigen::VectorXd::Map(&kNone, 0), lb_, ub_);
    validateTwoSided(Wh.size(), P_, *lo_, f_);
  } else {
    validate(Wh, g_, A_, b_, P_, f_, lb_, ub_);
  }
  LOCOQP_PROF(8)
  W = &Wh;
  n = static_cast<int>(Wh.size());
  neq = static_cast<int>(A_.rows());
  npr = static_cast<int>(P_.rows());
  mirrored = lo_ != nullptr;
  npc = mirrored ? static_cast<int>(P_.cols()) : n;
  nin = mirrored ? 2 * npr : npr;
  g = g_.data();
  A = A_.data();
  lda = std::max<Index>(1, A_.outerStride());
  b = b_.data();
  P = P_.data();
  ldp = std::max<Index>(1, P_.outerStride());
  f = f_.data();
  if (mirrored) {  // f = (hi, -lo)
    for (int i = 0; i < npr; ++i) {
      f_two[i] = f_[i];
      f_two[npr + i] = -(*lo_)[i];
    }
    f = f_two.data();
  }
  lb = lb_.size() ? lb_.data() : all_minus_inf.data();
  ub = ub_.size() ? ub_.data() : all_plus_inf.data();
  res.n_ = n;
  res.n_eq_ = neq;
  res.n_ineq_ = nin;
  iterations = 0;
  factorizations = 0;
  for (int i = 0; i < nin; ++i) pnorm[i] = pmetric[i] = -1.0;  // row norms and metrics: not computed yet
  for (int i = 0; i < neq; ++i) eqnorm[i] = -1.0;
  pz_current = false;
  pz_of_z = false;

  // Hessian values (throws for bad values)
  for (int j = 0; j < n; ++j) freev[j] = true;
  hf.prepare(Wh);
  LOCOQP_PROF(9)

  QpStatus status = QpStatus::Optimal;
  QpPath path = QpPath::ActiveSet;
  const char* msg = "";
  bool trivially_infeasible = false;
  bool crossed = false, minus_inf = false;  // branch-free scans
  for (int j = 0; j < n; ++j) crossed |= lb[j] > ub[j];
  for (int i = 0; i < nin; ++i) {
    inst[i] = static_cast<signed char>(2 * (f[i] == kInf));
    minus_inf |= f[i] == -kInf;
  }
  if (crossed) {
    trivially_infeasible = true;
    msg = "infeasible: lb > ub";
  } else if (minus_inf) {
    trivially_infeasible = true;
    msg = "infeasible: f has -inf";
  } else if (mirrored) {
    bool rows_crossed = false;  // lo_i > hi_i
    for (int i = 0; i < npr; ++i) rows_crossed |= f[i] + f[npr + i] < 0.0;
    if (rows_crossed) {
      trivially_infeasible = true;
      msg = "infeasible: lo > hi";
    }
  }
  if (trivially_infeasible) {
    for (int j = 0; j < n; ++j) {
      z[j] = 0.0;
      bst[j] = kFree;
    }
    m = 0;
    exportWorkingSolution();
    bool finite;
    computeResiduals(&finite);
    finish(QpStatus::Infeasible, QpPath::None, msg);
    return res;
  }

  // Initial working set: fixed variables, the warm-start guess, the equalities.
  if (st.warm_start) recallWarmStart();
  const bool use_guess = st.warm_start && ws_have;
  startWorkingSet(use_guess);

  if (st.force_fallback) {
    computeSolution();  // the starting working set's point: the fallback's warm start
    status = QpStatus::IterationLimit;
    msg = "fallback forced (QpSettings::force_fallback)";
  } else if (st.method == QpMethod::ActiveSet) {
    bool have_point = false;
    // Bound guesses are reliable unless there is none (first solve) or the size (n or n_eq) changed
    // (a contact switch): then drop the negative multipliers and fix the violated bounds in bulk first.
    // (Bulk changes on ordinary ticks overshoot: measured slower on the benchmark sequences.)
    const bool bounds_unknown = !(use_guess && ws_n == n && (ws_neq < 0 || ws_neq == neq));
    if (st.bulk_changes > 0 && bounds_unknown) have_point = !bulkCorrect(st.bulk_changes, kBulkDrop | kBulkFixBounds);
    status = activeSetLoop(&msg, have_point);
  }
  else status = paperLoop(&msg);

  if (status == QpStatus::Optimal) {
    path = (use_guess && iterations == 0 && factorizations == 1) ? QpPath::WarmStart : QpPath::ActiveSet;
    saveWarmStart();
  } else if (status == QpStatus::Infeasible) {  // certified (rayFromStep / certifyDependentEquality)
    exportWorkingSolution();
    bool finite;
    computeResiduals(&finite);
    if (!finite) checkMatricesFinite();
  } else {
    // IterationLimit, TimeLimit or NumericalFailure: check inputs, then the fallback if there is time
    checkMatricesFinite();
    if (nonfinite) {
      // finite data whose products overflow (or underflow into 0/0): no method can do better
      status = QpStatus::NumericalFailure;
      msg = "the products of the data overflow (entries too large: scale the problem)";
      exportWorkingSolution();
      bool finite;
      computeResiduals(&finite);
    } else if (st.use_fallback && !timed_out) {
      const bool ok = runFallback();
      path = QpPath::Fallback;
      if (ok) {
        status = QpStatus::Optimal;
        msg = "";
        saveWarmStart();
      } else if (fb_certified_infeasible) {
        status = QpStatus::Infeasible;
        msg = "infeasible: ProxQP's multipliers are a Farkas ray (certificate checked)";
      } else {
        status = timed_out ? QpStatus::TimeLimit : status == QpStatus::IterationLimit ? QpStatus::IterationLimit : QpStatus::NumericalFailure;
        msg = timed_out ? "time limit (during the fallback's polish)" : "fallback (ProxQP) did not reach the tolerances";
      }
    } else {
      exportWorkingSolution();
      bool finite;
      computeResiduals(&finite);
    }
    if (timed_out && status != QpStatus::Optimal && status != QpStatus::Infeasible) {
      status = QpStatus::TimeLimit;
      if (path != QpPath::Fallback) msg = "time limit";
    }
  }
  if (status == QpStatus::NumericalFailure) {
    bool finite = std::isfinite(res.primal_residual) && std::isfinite(res.dual_residual);
    if (!finite) checkMatricesFinite();
  }
  finish(status, path, status == QpStatus::Optimal ? "" : msg);
  if (st.measure_time)
    res.solve_time_s = std::chrono::duration<double>(std::chrono::steady_clock::now() - t_start).count();
  return res;
}


// ---- QpSolver -------------------------------------------------------------------------------------
QpSolver::QpSolver(int max_variables, int max_equalities, int max_inequalities, const QpSettings& settings)
    : impl_(new QpSolverImpl(max_variables, max_equalities, max_inequalities, settings)) {}
QpSolver::~QpSolver() = default;
QpSolver::QpSolver(QpSolver&&) noexcept = default;
QpSolver& QpSolver::operator=(QpSolver&&) noexcept = default;

const QpResult& QpSolver::solve(const BlockDiagonalHessian& W, const Eigen::Ref<const Eigen::VectorXd>& g,
                                const Eigen::Ref<const Eigen::MatrixXd>& A, const Eigen::Ref<const Eigen::VectorXd>& b,
                                const Eigen::Ref<const Eigen::MatrixXd>& P, const Eigen::Ref<const Eigen::VectorXd>& f,
                                const Eigen::Ref<const Eigen::VectorXd>& lb, const Eigen::Ref<const Eigen::VectorXd>& ub) {
  return impl_->solve(W, g, A, b, P, f, lb, ub);
}

const QpResult& QpSolver::solveTwoSided(const BlockDiagonalHessian& W, const Eigen::Ref<const Eigen::VectorXd>& g,
                                        const Eigen::Ref<const Eigen::MatrixXd>& A, const Eigen::Ref<const Eigen::VectorXd>& b,
                                        const Eigen::Ref<const Eigen::MatrixXd>& C, const Eigen::Ref<const Eigen::VectorXd>& lo,
                                        const Eigen::Ref<const Eigen::VectorXd>& hi, const Eigen::Ref<const Eigen::VectorXd>& lb,
                                        const Eigen::Ref<const Eigen::VectorXd>& ub) {
  return impl_->solve(W, g, A, b, C, hi, lb, ub, &lo);
}

void QpSolver::reset() {
  impl_->ws_have = false;
  impl_->ws_nin_active = 0;
  impl_->ws2_have = false;
  impl_->ws2_nin_active = 0;
}

void QpSolver::reserveFallback(int n, int n_eq, int n_ineq) {
  const QpSolverImpl& s = *impl_;
  auto check = [](const char* name, int v, int lo, int hi, const char* cap) {
    if (v < lo || v > hi)
      throw std::invalid_argument(std::string("reserveFallback: ") + name + " = " + std::to_string(v) + ", expected " +
                                  std::to_string(lo) + ".." + std::to_string(hi) + " (" + cap + ")");
  };
  check("n", n, 1, s.nmax, "max_variables");
  check("n_eq", n_eq, 0, s.neqmax, "max_equalities");
  check("n_ineq", n_ineq, 0, s.ninmax, "max_inequalities");
  impl_->proxqp.reserve(n, n_eq, n_ineq);
}

void QpSolver::setWarmStart(const Eigen::Ref<const Eigen::VectorXi>& active_ineq, const Eigen::Ref<const Eigen::VectorXi>& bound_state) {
  QpSolverImpl& s = *impl_;
  if (active_ineq.size() > s.ninmax)
    throw std::invalid_argument("setWarmStart: active_ineq has " + std::to_string(active_ineq.size()) + " entries, above max_inequalities");
  if (bound_state.size() > s.nmax)
    throw std::invalid_argument("setWarmStart: bound_state has " + std::to_string(bound_state.size()) + " entries, above max_variables");
  // every entry is checked before anything is stored: a rejected guess leaves the previous one intact
  for (Index i = 0; i < active_ineq.size(); ++i)
    if (active_ineq[i] < 0 || active_ineq[i] >= s.ninmax)
      throw std::invalid_argument("setWarmStart: active_ineq[" + std::to_string(i) + "] = " + std::to_string(active_ineq[i]) + " is out of range");
  for (Index j = 0; j < bound_state.size(); ++j)
    if (bound_state[j] < -1 || bound_state[j] > 1)
      throw std::invalid_argument("setWarmStart: bound_state[" + std::to_string(j) + "] = " + std::to_string(bound_state[j]) +
                                  ", expected -1, 0 or 1");
  for (Index i = 0; i < active_ineq.size(); ++i) s.ws_in[i] = active_ineq[i];
  for (Index j = 0; j < bound_state.size(); ++j) s.ws_b[j] = static_cast<signed char>(bound_state[j]);
  s.ws_nin_active = static_cast<int>(active_ineq.size());
  s.ws_n = static_cast<int>(bound_state.size());
  s.ws_neq = -1;
  s.ws_nin = -1;
  s.ws_have = true;
}

const QpResult& QpSolver::result() const { return impl_->res; }
const QpSettings& QpSolver::settings() const { return impl_->st; }
void QpSolver::setSettings(const QpSettings& settings) {
  QpSolverImpl::checkSettings(settings);
  impl_->st = settings;
}
int QpSolver::maxVariables() const { return impl_->nmax; }
int QpSolver::maxEqualities() const { return impl_->neqmax; }
int QpSolver::maxInequalities() const { return impl_->ninmax; }

}  // namespace locoqp
