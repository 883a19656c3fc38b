#include "locoqp/solver/qp_solver.hpp"

#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstring>
#include <limits>
#include <stdexcept>
#include <string>

#include "hessian_factor.hpp"
#include "proxqp_fallback.hpp"
#include "schur_factor.hpp"
#include "small_kernels.hpp"

#include "profile.hpp"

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

using detail::HessianFactor;
using detail::SchurFactor;
using Eigen::Index;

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

namespace {
constexpr double kInf = std::numeric_limits<double>::infinity();

using MapMat = Eigen::Map<const Eigen::MatrixXd, 0, Eigen::OuterStride<>>;
using MapVec = Eigen::Map<const Eigen::VectorXd>;
using MapVecMut = Eigen::Map<Eigen::VectorXd>;

double normInf(const double* x, int n) {
  double v = 0.0;
  for (int i = 0; i < n; ++i) v = std::max(v, std::abs(x[i]));
  return v;
}

enum class AddOutcome { Added, Infeasible, Uncertified, IterationLimit, Failure };

// 4-wide vectors (GCC/Clang vector extensions) for the residual scans. Always inlined into the
// multiversioned callers (each clone gets its own instructions; no call passes a vector).
typedef double v4 __attribute__((vector_size(32)));
__attribute__((always_inline)) inline v4 load4(const double* p) {
  v4 v;
  std::memcpy(&v, p, sizeof(v));
  return v;
}
__attribute__((always_inline)) inline v4 vmax(v4 a, v4 b) { return a > b ? a : b; }
__attribute__((always_inline)) inline v4 vabs(v4 x) {
  const v4 nx = -x;
  return x > nx ? x : nx;
}
// max of the lanes; a NaN lane is caught by the callers' finiteness sums
__attribute__((always_inline)) inline double hmax(v4 v) { return std::max(std::max(v[0], v[1]), std::max(v[2], v[3])); }

// Bound states
constexpr signed char kFree = 0, kLower = -1, kUpper = 1, kFixedEq = 2;
}  // namespace

struct QpSolverImpl {
  // ---- capacity and settings
  int nmax = 0, neqmax = 0, ninmax = 0, mcap = 0, mmax = 0;
  QpSettings st;
  QpResult res;
  HessianFactor hf;
  SchurFactor L;

  // ---- the problem (valid during solve)
  const BlockDiagonalHessian* W = nullptr;
  const double* g = nullptr;
  const double* A = nullptr;
  Index lda = 1;
  const double* b = nullptr;
  const double* P = nullptr;
  Index ldp = 1;
  const double* f = nullptr;
  const double* lb = nullptr;  // n entries (all -inf when the caller passed none)
  const double* ub = nullptr;  // n entries (all +inf when the caller passed none)
  Eigen::VectorXd all_minus_inf, all_plus_inf;  // nmax
  int n = 0, neq = 0, nin = 0;

  // ---- working set
  Eigen::VectorXi wrow;  // codes: equality i -> i, inequality i -> neq + i
  int m = 0;
  Eigen::VectorXd lam;                               // multipliers of the working rows
  Eigen::Matrix<signed char, Eigen::Dynamic, 1> bst;  // bound states
  Eigen::Matrix<bool, Eigen::Dynamic, 1> freev;
  Eigen::Matrix<signed char, Eigen::Dynamic, 1> eqst;  // 0 in working set, 1 dependent (not in set)
  Eigen::Matrix<signed char, Eigen::Dynamic, 1> inst;  // 0 inactive, 1 working, 2 absent (f = +inf)
  Eigen::VectorXd z, ybnd;

  // ---- workspaces
  Eigen::VectorXd t1, t2, t3, t4, t5, av, wv, dz, dyb;  // n
  Eigen::VectorXd Pz, pnorm;                            // nin (pnorm < 0: not computed yet)
  Eigen::VectorXd Pzp, Pd, zp;                          // primal phase: P zp, P d (nin); zp (n)
  Eigen::VectorXd pmetric;                              // nin: rowMetric cache (< 0: not computed yet)
  Eigen::VectorXd Az, lam_eq, eqnorm;                   // neq (eqnorm < 0: not computed yet)
  Eigen::VectorXd cv, lv, rv, dlam, scratch;            // mcap
  Eigen::MatrixXd S;
  Eigen::VectorXi a_idx, p_idx;
  Eigen::VectorXi bulk_fixed;  // nmax: variables fixed by the last bulk step
  Eigen::MatrixXd Rc;  // the working rows, in factor order (mmax + 4 rows incl. zero padding, n_max cols)
  Eigen::Matrix<bool, Eigen::Dynamic, 1> kept;
  Eigen::VectorXi codes_tmp;
  Eigen::VectorXd fb_z, fb_yeq, fb_yin, fb_yb;  // raw fallback answer
  Eigen::VectorXd ray_eq, ray_in, ray_b, scratch_in;  // infeasibility certificate (neq, nin, n, nin)
  bool pz_current = false;  // Pz = P z for the current z (set by bulkCorrect, used once by mostViolated)
  bool pz_of_z = false;     // Pz = P z for the current z (set by mostViolated; read by computeResiduals)
  bool res_from_working = false;  // res holds exportWorkingSolution's copy of (z, multipliers)

  // ---- warm start memory
  Eigen::VectorXi ws_in;
  int ws_nin_active = 0;
  Eigen::Matrix<signed char, Eigen::Dynamic, 1> ws_b;
  int ws_n = 0;
  int ws_neq = -1;  // n_eq of the solve that left the guess (-1: set by setWarmStart)
  bool ws_have = false;

  int iterations = 0, factorizations = 0;

  // ---- budget of the current solve (QpSettings::max_iterations, time_limit_s)
  using Clock = std::chrono::steady_clock;
  Clock::time_point deadline;
  bool has_deadline = false;
  bool timed_out = false;
  bool nonfinite = false;  // the KKT check met non-finite values (finite data: overflow)
  // True when no further iteration may start: the iteration cap is reached or the time is up (the clock
  // is read here, once per iteration; timed_out tells which).
  bool budgetSpent() { return iterations >= st.max_iterations || timeUp(); }
  bool timeUp() {
    if (has_deadline && Clock::now() > deadline) timed_out = true;
    return timed_out;
  }

  QpSolverImpl(int n_max, int neq_max, int nin_max, const QpSettings& s) {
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
    eqst.setZero(std::max(1, neqmax));
    inst.setZero(std::max(1, ninmax));
    z.setZero(nmax);
    ybnd.setZero(nmax);
    for (Eigen::VectorXd* v : {&t1, &t2, &t3, &t4, &t5, &av, &wv, &dz, &dyb}) v->setZero(nmax);
    Pz.setZero(std::max(1, ninmax));
    pnorm.setZero(std::max(1, ninmax));
    Pzp.setZero(std::max(1, ninmax));
    pmetric.setZero(std::max(1, ninmax));
    Pd.setZero(std::max(1, ninmax));
    zp.setZero(nmax);
    Az.setZero(std::max(1, neqmax));
    lam_eq.setZero(std::max(1, neqmax));
    eqnorm.setZero(std::max(1, neqmax));
    for (Eigen::VectorXd* v : {&cv, &lv, &rv, &dlam, &scratch}) v->setZero(mmax);
    S.setZero(mmax, mmax);
    a_idx.setZero(mmax);
    p_idx.setZero(mmax);
    bulk_fixed.setZero(nmax);
    Rc.setZero(mmax + 4, nmax);
    kept.setConstant(mmax, false);
    codes_tmp.setZero(mmax);
    fb_z.setZero(nmax);
    all_minus_inf.setConstant(nmax, -kInf);
    all_plus_inf.setConstant(nmax, kInf);
    fb_yb.setZero(nmax);
    ray_eq.setZero(std::max(1, neqmax));
    ray_in.setZero(std::max(1, ninmax));
    scratch_in.setZero(std::max(1, ninmax));
    ray_b.setZero(nmax);
    fb_yeq.setZero(std::max(1, neqmax));
    fb_yin.setZero(std::max(1, ninmax));
    ws_in.setZero(std::max(1, ninmax));
    ws_b.setZero(nmax);
    res.z_.setZero(nmax);
    res.y_eq_.setZero(std::max(1, neqmax));
    res.y_ineq_.setZero(std::max(1, ninmax));
    res.y_bound_.setZero(nmax);
    res.ineq_state_.setZero(std::max(1, ninmax));
    res.bound_state_.setZero(nmax);
  }

  static void checkSettings(const QpSettings& s) {
    if (s.max_iterations <= 0) throw std::invalid_argument("QpSettings.max_iterations must be positive, got " + std::to_string(s.max_iterations));
    if (!(s.primal_tolerance > 0.0)) throw std::invalid_argument("QpSettings.primal_tolerance must be positive");
    if (!(s.dual_tolerance > 0.0)) throw std::invalid_argument("QpSettings.dual_tolerance must be positive");
    if (!(s.dependency_tolerance > 0.0) || !(s.dependency_tolerance < 1.0))
      throw std::invalid_argument("QpSettings.dependency_tolerance must be in (0, 1)");
    if (!(s.fallback_tolerance > 0.0)) throw std::invalid_argument("QpSettings.fallback_tolerance must be positive");
    if (s.fallback_max_iterations <= 0) throw std::invalid_argument("QpSettings.fallback_max_iterations must be positive");
    if (s.bulk_changes < 0) throw std::invalid_argument("QpSettings.bulk_changes must be >= 0, got " + std::to_string(s.bulk_changes));
    if (s.primal_iterations < 0)
      throw std::invalid_argument("QpSettings.primal_iterations must be >= 0, got " + std::to_string(s.primal_iterations));
    if (!(s.time_limit_s > 0.0))
      throw std::invalid_argument("QpSettings.time_limit_s must be positive (+inf: no limit), got " + std::to_string(s.time_limit_s));
    if (!(s.fallback_acceptance_tolerance > 0.0))
      throw std::invalid_argument("QpSettings.fallback_acceptance_tolerance must be positive");
  }

  // ---------------------------------------------------------------------------------------------
  // Constraint rows
  double lbj(int j) const { return lb[j]; }
  double ubj(int j) const { return ub[j]; }
  const double* rowPtr(int code, Index* stride) const {
    if (code < neq) {
      *stride = lda;
      return A + code;
    }
    *stride = ldp;
    return P + (code - neq);
  }
  double rowRhs(int code) const { return code < neq ? b[code] : f[code - neq]; }
  double rowDot(int code, const double* x) const {
    Index s;
    const double* p = rowPtr(code, &s);
    double acc = 0.0;
    for (int j = 0; j < n; ++j) acc += p[j * s] * x[j];
    return acc;
  }
  void rowAxpy(int code, double a, double* y) const {
    Index s;
    const double* p = rowPtr(code, &s);
    for (int j = 0; j < n; ++j) y[j] += a * p[j * s];
  }
  // out[k] = R_k . x for the working rows
  void workingTimes(const double* x, double* out) {
    if (m > 0) detail::gemvN(m, n, Rc.data(), Rc.rows(), x, out);
  }
  // out[k] = R_k . x for the working rows, x zero outside the columns [j0, j1)
  void workingTimesRange(const double* x, double* out, int j0, int j1) {
    if (m > 0) detail::gemvN(m, j1 - j0, Rc.data() + static_cast<Index>(j0) * Rc.rows(), Rc.rows(), x + j0, out);
  }
  // y += R' lam
  void workingTransposeAdd(const double* lm, double* y) {
    if (m > 0) detail::gemvTAdd(m, n, Rc.data(), Rc.rows(), lm, y);
  }

  // ---------------------------------------------------------------------------------------------
  // Factorization from scratch of the candidate working set wrow[0..mc) (equalities first).
  // Dependent rows are rejected (equalities: eqst = 1; inequalities: leave the set).
  // Returns the number of equalities rejected.
  LOCOQP_HOT
  int factorFromScratch(int mc) {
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
        const double* srcp = P + j * ldp;
        for (int k = 0; k < mp; ++k) col[ma + k] = srcp[p_idx[k]];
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

  // ---------------------------------------------------------------------------------------------
  // (z, lam, ybnd) = the minimizer on the working manifold (fixed variables keep their z).
  LOCOQP_HOT
  void computeSolution() {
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
  void refineOnce() {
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

  // Most negative multiplier among droppable constraints (working inequalities, bounds at one side).
  // Returns true with (is_row, index) if below -thr.
  // Rows are measured by lam * ||row|| (the dual residual that clamping lam to 0 would leave).
  int neg_count = 0;  // candidates below -thr found by the last mostNegative
  bool mostNegative(double thr, bool* is_row, int* index) {
    double best = -thr;
    bool found = false;
    neg_count = 0;
    for (int k = 0; k < m; ++k) {
      if (wrow[k] < neq || !(lam[k] < 0.0)) continue;
      const double v = lam[k] * rowNorm(wrow[k] - neq);
      neg_count += v < -thr;
      if (v < best) {
        best = v;
        *is_row = true;
        *index = k;
        found = true;
      }
    }
    for (int j = 0; j < n; ++j) {
      const signed char s = bst[j];
      if (s != kLower && s != kUpper) continue;
      const double v = s * ybnd[j];
      neg_count += v < -thr;
      if (v < best) {
        best = v;
        *is_row = false;
        *index = j;
        found = true;
      }
    }
    return found;
  }

  LOCOQP_HOT
  void dropRow(int k) {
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
  bool dropBound(int j) {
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

  // 1 + |z|_inf: the scale of the primal thresholds (a row's threshold is also proportional to its norm,
  // a bound's to 1; see rowViolated)
  double zScale() const { return 1.0 + normInf(z.data(), n); }

  // Most violated constraint (requires Pz current): the largest violation / sqrt(a' W_FF^-1 a) with
  // metric_pricing, else violation / |a|. Returns false if none beyond the threshold.
  struct Cand {
    bool is_row;
    int idx;    // inequality row or variable
    int sigma;  // bound side (+1 upper, -1 lower)
  };
  LOCOQP_HOT
  bool mostViolated(Cand* c) {
    if (nin > 0 && !pz_current) detail::gemvN(nin, n, P, ldp, z.data(), Pz.data());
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
  bool feasibleNow() {
    if (nin > 0) detail::gemvN(nin, n, P, ldp, z.data(), Pz.data());
    pz_current = false;
    pz_of_z = true;
    const double zs = zScale(), thr = 0.5 * st.primal_tolerance * zs;
    bool bad = false;
    for (int i = 0; i < nin; ++i) bad |= (inst[i] == 0) && rowViolated(i, Pz[i] - f[i], zs);
    for (int j = 0; j < n; ++j) bad |= freev[j] & ((lb[j] - z[j] > thr) | (z[j] - ub[j] > thr));
    return !bad;
  }

  // sqrt(a' W_FF^-1 a) of inequality row i: its length in the metric of the Hessian (metric_pricing),
  // computed on first use in a solve with the free set of that moment (a pricing heuristic: later
  // changes of the free set are not followed)
  double rowMetric(int i) {
    if (pmetric[i] >= 0.0) return pmetric[i];
    pmetric[i] = rowMetricNow(i);
    return pmetric[i];
  }
  double rowMetricNow(int i) {
    const double* p = P + i;
    for (int j = 0; j < n; ++j) av[j] = p[j * ldp];
    hf.applyInverse(av.data(), wv.data());
    double s = 0.0;
    for (int j = 0; j < n; ++j) s += av[j] * wv[j];
    return s > 0.0 ? std::sqrt(s) : 1.0;
  }
  // sqrt((W_FF^-1)_jj) of free variable j
  double boundMetric(int j) {
    int b0, b1;
    hf.inverseColumn(j, wv.data(), &b0, &b1);
    const double s = wv[j];
    return s > 0.0 ? std::sqrt(s) : 1.0;
  }

  // Euclidean norm of inequality row i (1 for a zero row), computed on first use in a solve: only
  // the few rows that are violated or have a negative multiplier are ever measured.
  double rowNorm(int i) {
    double v = pnorm[i];
    if (v < 0.0) {
      LOCOQP_COUNT(24)
      double s = 0.0;
      const double* p = P + i;
      for (int j = 0; j < n; ++j) s += p[j * ldp] * p[j * ldp];
      v = s > 0.0 ? std::sqrt(s) : 1.0;
      pnorm[i] = v;
    }
    return v;
  }

  // Euclidean norm of equality row i (1 for a zero row), computed on first use in a solve.
  double eqRowNorm(int i) {
    double v = eqnorm[i];
    if (v < 0.0) {
      double s = 0.0;
      const double* a = A + i;
      for (int j = 0; j < n; ++j) s += a[j * lda] * a[j * lda];
      v = s > 0.0 ? std::sqrt(s) : 1.0;
      eqnorm[i] = v;
    }
    return v;
  }
  // Is row i (P z)_i - f_i = v violated beyond half the primal tolerance, judged by its own norm?
  bool rowViolated(int i, double v, double zs) { return v > 0.0 && v > 0.5 * st.primal_tolerance * zs * rowNorm(i); }

  // ---------------------------------------------------------------------------------------------
  // av = the normal of constraint p as a row of the form a z <= rhs (a bound: sigma e_j); returns rhs.
  double loadNormal(const Cand& p) {
    if (p.is_row) {
      Index s;
      const double* ptr = rowPtr(neq + p.idx, &s);
      for (int j = 0; j < n; ++j) av[j] = ptr[j * s];
      return f[p.idx];
    }
    for (int j = 0; j < n; ++j) av[j] = 0.0;
    av[p.idx] = p.sigma;
    return p.sigma > 0 ? ubj(p.idx) : -lbj(p.idx);
  }
  // w = W_FF^-1 a (wv) and c = R w (cv) for the normal in av; returns a'w. A bound's w is sigma W^-1 e_j,
  // nonzero in j's block only (in j alone for a diagonal block).
  double direction(const Cand& p) {
    if (p.is_row) {
      hf.applyInverse(av.data(), wv.data());
      workingTimes(wv.data(), cv.data());
      return MapVec(av.data(), n).dot(MapVec(wv.data(), n));
    }
    for (int j = 0; j < n; ++j) wv[j] = 0.0;
    int b0, b1;
    hf.inverseColumn(p.idx, wv.data(), &b0, &b1);
    if (p.sigma < 0)
      for (int j = b0; j < b1; ++j) wv[j] = -wv[j];
    workingTimesRange(wv.data(), cv.data(), b0, b1);
    return p.sigma * wv[p.idx];
  }
  // Inequality row i (normal in av) joins the working set as row m: the factor is bordered with
  // lv = L^-1 c and pivot^2 delta; its multiplier is `mult`.
  void enterRow(int i, double delta, double mult) {
    L.append(lv.data(), delta);
    wrow[m] = neq + i;
    const Index ld = Rc.rows();
    double* r = Rc.data() + m;
    for (int j = 0; j < n; ++j) r[j * ld] = av[j];
    const int m4 = (m + 1 + 3) & ~3;  // keep the padding rows (m+1 .. round_up(m+1, 4)) zero
    for (int j = 0; j < n; ++j)
      for (int k = m + 1; k < m4; ++k) Rc(k, j) = 0.0;
    lam[m] = mult;
    ++m;
    inst[i] = 1;
  }
  // Variable j is fixed at its bound on side sigma: S loses c c' / a'w (c = R w in cv, downdated);
  // its bound multiplier is `mult`. Returns false (factor unchanged) if the downdate fails.
  bool enterBound(int j, int sigma, double aw, double mult) {
    const double s = 1.0 / std::sqrt(aw);
    for (int k = 0; k < m; ++k) cv[k] *= s;
    if (!L.downdate(cv.data(), st.dependency_tolerance, scratch.data())) return false;
    hf.fix(j);
    freev[j] = false;
    bst[j] = static_cast<signed char>(sigma);
    z[j] = sigma > 0 ? ubj(j) : lbj(j);
    ybnd[j] = mult;
    return true;
  }

  // ---------------------------------------------------------------------------------------------
  // Infeasibility certificate (Farkas): multipliers y (ray_eq any sign, ray_in >= 0 on present rows,
  // ray_b > 0 only where ub is finite, < 0 only where lb is finite) with C'y = A'y_eq + P'y_in + y_b = 0
  // and d'y = b'y_eq + f'y_in + sum_j y_b,j (ub_j if y_b,j > 0 else lb_j) < 0. Then no z has C z <= d:
  // y'(C z - d) = (C'y)'z - d'y > 0. With rounding, C'y is small, not 0: the ray is accepted if
  //   -d'y > |C'y|_1 * kRayRadius * (1 + |z|_inf),
  // i.e. no point within kRayRadius (1 + |z|_inf) of the origin (infinity norm) is feasible.
  static constexpr double kRayRadius = 1e6;
  // The ray of a Goldfarb-Idnani step that found no blocking constraint: the rates of the working
  // multipliers (-rv for the rows, dyb for the fixed bounds) plus 1 for the constraint being added
  // (kind 1: inequality row idx; 0: bound idx on side sigma; 2: equality row idx with sign sigma).
  void rayFromStep(int kind, int idx, int sigma) {
    for (int i = 0; i < neq; ++i) ray_eq[i] = 0.0;
    for (int i = 0; i < nin; ++i) ray_in[i] = 0.0;
    for (int j = 0; j < n; ++j) ray_b[j] = freev[j] ? 0.0 : dyb[j];
    for (int k = 0; k < m; ++k) {
      const int code = wrow[k];
      if (code < neq) ray_eq[code] = -rv[k];
      else ray_in[code - neq] = -rv[k];
    }
    if (kind == 1) ray_in[idx] += 1.0;
    else if (kind == 0) ray_b[idx] += sigma;
    else ray_eq[idx] += sigma;
  }
  bool certifyInfeasible() {
    double gap = 0.0;
    for (int i = 0; i < nin; ++i) {
      const double y = ray_in[i];
      if (y < 0.0 || (y > 0.0 && inst[i] == 2)) return false;
      if (y > 0.0) gap += y * f[i];
    }
    for (int j = 0; j < n; ++j) {
      const double y = ray_b[j];
      if (y > 0.0) {
        if (!std::isfinite(ub[j])) return false;
        gap += y * ub[j];
      } else if (y < 0.0) {
        if (!std::isfinite(lb[j])) return false;
        gap += y * lb[j];
      }
    }
    for (int i = 0; i < neq; ++i) gap += ray_eq[i] * b[i];
    double* cy = t5.data();
    for (int j = 0; j < n; ++j) cy[j] = ray_b[j];
    if (neq > 0) detail::gemvTAdd(neq, n, A, lda, ray_eq.data(), cy);
    if (nin > 0) {
      for (int i = 0; i < nin; ++i) scratch_in[i] = inst[i] == 2 ? 0.0 : ray_in[i];
      detail::gemvTAdd(nin, n, P, ldp, scratch_in.data(), cy);
    }
    double l1 = 0.0;
    for (int j = 0; j < n; ++j) l1 += std::abs(cy[j]);
    return gap < 0.0 && std::isfinite(gap) && std::isfinite(l1) && -gap > l1 * kRayRadius * zScale();
  }

  // The step of adding the constraint whose normal is in av (w = W^-1 a in wv, c = R w in cv, aw = a'w
  // from direction()): r = S^-1 c (rv, with lv = L^-1 c), dz = W^-1 R'r - w (free part), the bound
  // multipliers' rates dy_B = -(W dz - R'r + a)_B (dyb); the working multipliers' rates are -r.
  // Returns delta = a'w - c'S^-1 c, the pivot of the bordered factor (0 if a depends on the working rows).
  LOCOQP_HOT
  double stepDirection(double aw) {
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
  bool certifyDependentEquality(int i, double residual) {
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
  AddOutcome addConstraint(const Cand& p) {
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

  // ---------------------------------------------------------------------------------------------
  // KKT residuals of (z, y) in res; fills res.primal_residual etc. Returns true if within tolerance.
  // With reuse (right after computeSolution + mostViolated at the same point, no multiplier clamped):
  // W z (t5), R' lam (t4 - t2) and P z come from those computations.
  LOCOQP_HOT
  bool computeResiduals(bool* finite, bool reuse = false) {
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
    if (nin > 0 && !pz_known) detail::gemvN(nin, n, P, ldp, zz, Pz.data());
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
        const double y = res.y_ineq_[i];
        if (y != 0.0)
          for (int j = 0; j < n; ++j) py[j] += y * P[i + j * ldp];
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
    // 4-wide vectors. The reductions are exact (max) or order-insensitive checks (`fin` sums x * 0 over
    // every term, which is 0 only if all are finite: max() would drop a NaN).
    v4 vzs = {0, 0, 0, 0}, vz1 = vzs, vrb = vzs, vfin = vzs, vsd = vzs, vrd = vzs, vobj = vzs;
    int j = 0;
    for (; j + 4 <= n; j += 4) {
      const v4 zj = load4(zz + j), l = load4(lb + j), u = load4(ub + j), y = load4(yb + j);
      const v4 wj = load4(wz + j), gj = load4(g + j), aj = load4(ay + j), pj = load4(py + j);
      vzs = vmax(vzs, vabs(zj));
      vz1 += vabs(zj);
      vrb = vmax(vrb, vmax(l - zj, zj - u));
      vsd = vmax(vsd, vmax(vmax(vabs(wj), vabs(gj)), vmax(vmax(vabs(aj), vabs(pj)), vabs(y))));
      vrd = vmax(vrd, vabs(wj + gj + aj + pj + y));
      vobj += zj * (0.5 * wj + gj);
      vfin += zj * 0.0 + (wj + aj + pj + y) * 0.0;
    }
    double zs = 0.0, z1 = 0.0, rb = 0.0, sd = 0.0, rd = 0.0, obj = 0.0, fin = 0.0;
    for (; j < n; ++j) {
      const double zj = zz[j], wj = wz[j], gj = g[j], aj = ay[j], pj = py[j], y = yb[j];
      zs = std::max(zs, std::abs(zj));
      z1 += std::abs(zj);
      rb = std::max(rb, std::max(lb[j] - zj, zj - ub[j]));
      sd = std::max(sd, std::max(std::max(std::abs(wj), std::abs(gj)), std::max(std::max(std::abs(aj), std::abs(pj)), std::abs(y))));
      rd = std::max(rd, std::abs(wj + gj + aj + pj + y));
      obj += zj * (0.5 * wj + gj);
      fin += zj * 0.0 + (wj + aj + pj + y) * 0.0;
    }
    zs = 1.0 + std::max(zs, hmax(vzs));
    z1 += (vz1[0] + vz1[1]) + (vz1[2] + vz1[3]);
    rb = std::max(rb, hmax(vrb));
    sd = 1.0 + std::max(sd, hmax(vsd));
    rd = std::max(rd, hmax(vrd));
    obj += (vobj[0] + vobj[1]) + (vobj[2] + vobj[3]);
    fin += (vfin[0] + vfin[1]) + (vfin[2] + vfin[3]);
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
    res.dual_residual = rd / sd;
    res.complementarity = rc;
    *finite = std::isfinite(res.primal_residual) && std::isfinite(res.dual_residual) && std::isfinite(res.complementarity) &&
              fin == 0.0;
    return *finite && res.primal_residual <= st.primal_tolerance && res.dual_residual <= st.dual_tolerance &&
           res.complementarity <= st.primal_tolerance;
  }

  // Copies the working-set solution into res (with exact multiplier signs).
  bool clamped = false;  // set by exportWorkingSolution: a multiplier sign was clamped
  LOCOQP_HOT
  void exportWorkingSolution() {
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

  void saveWarmStart() {
    ws_nin_active = 0;
    for (int k = 0; k < m; ++k)
      if (wrow[k] >= neq) ws_in[ws_nin_active++] = wrow[k] - neq;
    for (int j = 0; j < n; ++j) ws_b[j] = (bst[j] == kLower || bst[j] == kUpper) ? bst[j] : 0;
    ws_n = n;
    ws_neq = neq;
    ws_have = true;
  }

  // ---------------------------------------------------------------------------------------------
  void validate(const BlockDiagonalHessian& Wh, const Eigen::Ref<const Eigen::VectorXd>& g_,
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
    if (!noneNanOr(lb_.data(), lb_.size(), kInf))
      for (Index j = 0; j < lb_.size(); ++j)
        if (std::isnan(lb_[j]) || lb_[j] == kInf) fail("lb[" + std::to_string(j) + "] is " + (std::isnan(lb_[j]) ? "NaN" : "+inf"));
    if (!noneNanOr(ub_.data(), ub_.size(), -kInf))
      for (Index j = 0; j < ub_.size(); ++j)
        if (std::isnan(ub_[j]) || ub_[j] == -kInf) fail("ub[" + std::to_string(j) + "] is " + (std::isnan(ub_[j]) ? "NaN" : "-inf"));
  }
  // no NaN and no entry equal to `bad` (NaN: only NaN is checked)
  LOCOQP_HOT
  static bool noneNanOr(const double* x, Index n, double bad) {
    typedef long long m4 __attribute__((vector_size(32)));
    const v4 vb = {bad, bad, bad, bad};
    m4 hit = {0, 0, 0, 0};
    Index i = 0;
    for (; i + 4 <= n; i += 4) {
      const v4 v = load4(x + i);
      hit |= (v != v) | (v == vb);
    }
    bool h = (hit[0] | hit[1] | hit[2] | hit[3]) != 0;
    for (; i < n; ++i) h |= (x[i] != x[i]) | (x[i] == bad);
    return !h;
  }

  // Full finiteness scan of A and P (only when the computed products were not finite).
  void checkMatricesFinite() {
    for (int j = 0; j < n; ++j)
      for (int i = 0; i < neq; ++i)
        if (!std::isfinite(A[i + j * lda]))
          throw std::invalid_argument("A[" + std::to_string(i) + ", " + std::to_string(j) + "] is not finite");
    for (int j = 0; j < n; ++j)
      for (int i = 0; i < nin; ++i)
        if (!std::isfinite(P[i + j * ldp]))
          throw std::invalid_argument("P[" + std::to_string(i) + ", " + std::to_string(j) + "] is not finite");
  }

  // ---------------------------------------------------------------------------------------------
  void finish(QpStatus status, QpPath path, const char* msg) {
    res.status = status;
    res.path = path;
    res.message = msg;
    res.iterations = iterations;
    res.factorizations = factorizations;
  }

  // Adds a blocking constraint of the primal phase to the working set (no dual step: its
  // multiplier is 0 until the next computeSolution). Returns false if the factor update fails.
  bool primalAdd(bool is_row, int idx, int sigma) {
    const Cand p{is_row, idx, sigma};
    loadNormal(p);
    const double aw = direction(p);
    if (!(aw > 0.0)) return false;
    if (!is_row) return enterBound(idx, sigma, aw, 0.0);
    for (int k = 0; k < m; ++k) lv[k] = cv[k];
    L.forward(lv.data());
    double ll = 0.0;
    for (int k = 0; k < m; ++k) ll += lv[k] * lv[k];
    const double delta = aw - ll;
    if (!(delta > st.dependency_tolerance * aw) || m >= mmax) return false;
    enterRow(idx, delta, 0.0);
    return true;
  }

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
  bool primalPhase(double dthr, int budget) {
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
        if (nin > 0) detail::gemvN(nin, n, P, ldp, z.data(), Pz.data());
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

  // An equality row was rejected as dependent: possibly only because of guessed bounds (the warm
  // start's, or the fallback's active bounds), which remove free columns. Frees every guessed bound
  // and refactors the equalities and the working inequality rows. Returns the equalities rejected
  // then, or -1 (nothing done) if no bound was guessed.
  int refactorWithoutGuessedBounds() {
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

  // Runs the active-set method from the current working set (already factored).
  // Returns the status; on Optimal the solution is exported in res.
  // have_point: computeSolution has run on the current working set already.
  QpStatus activeSetLoop(const char** msg, bool have_point = false) {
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
        if (cleanups++ >= 2) {
          // A dependent equality that does not hold although the rest is clean: the equalities are
          // inconsistent.
          const double zs = zScale();
          for (int i = 0; i < neq; ++i) {
            const double r = rowDot(i, z.data()) - b[i];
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
        if (cleanups++ >= 2) {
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
        if (cleanups++ >= 2) {
          *msg = "factorization update failed";
          return QpStatus::NumericalFailure;
        }
        factorFromScratch(m);
      }
    }
  }

  // Bulk correction of a wrong guess (one step of the paper's loop, used only to pick the starting
  // working set of the active-set method, which then guarantees termination): at the minimizer on
  // the guessed manifold, count the working constraints with a negative multiplier and the violated
  // ones. If `mode` would change at least `min_changes` of them (kBulkDrop: drop every negative
  // multiplier; kBulkAddRows / kBulkFixBounds: add every violated row / bound), do so in one
  // refactorization (a contact switch changes many at once; one Goldfarb-Idnani iteration each would
  // cost a solve each). Returns true if the working set changed (the point must be recomputed);
  // false leaves the point of computeSolution in place.
  static constexpr int kBulkDrop = 1, kBulkAddRows = 2, kBulkFixBounds = 4;
  bool bulkCorrect(int min_changes, int mode) {
    computeSolution();
    const double dthr = 0.5 * st.dual_tolerance * (1.0 + normInf(g, n));
    if (nin > 0) detail::gemvN(nin, n, P, ldp, z.data(), Pz.data());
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

  // The paper's loop: add all violated, drop all negative multipliers, refactor, repeat.
  QpStatus paperLoop(const char** msg) {
    for (;;) {
      computeSolution();
      const double dthr = 0.5 * st.dual_tolerance * (1.0 + normInf(g, n));
      if (nin > 0) MapVecMut(Pz.data(), nin).noalias() = MapMat(P, nin, n, Eigen::OuterStride<>(ldp)) * MapVec(z.data(), n);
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

  // The fallback: ProxQP warm-started from the active-set point, then a polish (the active-set method
  // from ProxQP's active set, with a bounded number of iterations). Returns true if the answer is
  // Optimal (polished: at the tolerances; else ProxQP's own point at fallback_acceptance_tolerance).
  // Sets fb_certified_infeasible when ProxQP reports infeasibility and its multipliers are a Farkas ray.
  bool fb_certified_infeasible = false;
  bool runFallback() {
    fb_certified_infeasible = false;
    exportWorkingSolution();  // the warm start: the last active-set point and its multipliers
    detail::FallbackProblem fp{W, g, A, lda, b, P, ldp, f, lb, ub, n, neq, nin};
    fp.z0 = res.z_.data();
    fp.y_eq0 = res.y_eq_.data();
    fp.y_ineq0 = res.y_ineq_.data();
    fp.y_bound0 = res.y_bound_.data();
    detail::FallbackOutput out = detail::solveWithProxQP(fp, st, fb_z.data(), fb_yeq.data(), fb_yin.data(), fb_yb.data());
    iterations += out.iterations;
    if (out.infeasible) {
      for (int i = 0; i < neq; ++i) ray_eq[i] = fb_yeq[i];
      for (int i = 0; i < nin; ++i) ray_in[i] = fb_yin[i];
      for (int j = 0; j < n; ++j) ray_b[j] = fb_yb[j];
      fb_certified_infeasible = certifyInfeasible();
      return false;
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

  const QpResult& solve(const BlockDiagonalHessian& Wh, const Eigen::Ref<const Eigen::VectorXd>& g_,
                        const Eigen::Ref<const Eigen::MatrixXd>& A_, const Eigen::Ref<const Eigen::VectorXd>& b_,
                        const Eigen::Ref<const Eigen::MatrixXd>& P_, const Eigen::Ref<const Eigen::VectorXd>& f_,
                        const Eigen::Ref<const Eigen::VectorXd>& lb_, const Eigen::Ref<const Eigen::VectorXd>& ub_) {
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
    validate(Wh, g_, A_, b_, P_, f_, lb_, ub_);
    LOCOQP_PROF(8)
    W = &Wh;
    n = static_cast<int>(Wh.size());
    neq = static_cast<int>(A_.rows());
    nin = static_cast<int>(P_.rows());
    g = g_.data();
    A = A_.data();
    lda = std::max<Index>(1, A_.outerStride());
    b = b_.data();
    P = P_.data();
    ldp = std::max<Index>(1, P_.outerStride());
    f = f_.data();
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
    const bool use_guess = st.warm_start && ws_have;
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
    int rejected_eq = factorFromScratch(mc);
    if (rejected_eq > 0 && use_guess) {
      const int r = refactorWithoutGuessedBounds();
      if (r >= 0) rejected_eq = r;
    }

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
};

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

void QpSolver::reset() {
  impl_->ws_have = false;
  impl_->ws_nin_active = 0;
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
