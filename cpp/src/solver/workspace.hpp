#pragma once
/// @file
/// The solver's workspace (the role of DAQP's types.h): the problem being solved (views of the caller's
/// arrays), the working set and its factorization, the multipliers, every scratch vector (sized once, at
/// construction: nothing allocates on the active-set paths), the warm-start memory and the budget of the
/// current solve. The algorithms are member functions defined one concern per file:
///   working_set.cpp    the working set: factorization from scratch, rows and bounds leaving, bulk changes
///   dual_loop.cpp      the dual active-set loop (Goldfarb-Idnani steps, pricing, infeasibility rays)
///   primal_phase.cpp   the optional primal active-set phase
///   warm_start.cpp     the warm start (Kuindersma, Permenter, Tedrake, ICRA 2014, eqs. 20-21)
///   kkt_residuals.cpp  the KKT solve on the working set, its refinement, the scaled residuals
///   fallback.cpp       the ProxQP fallback and its polish
///   qp_solver.cpp      the facade: input checks and solve()
/// The small helpers used inside the hot (multiversioned) functions are defined here, inline, so that
/// every file's clones inline them alike.

#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstring>
#include <limits>
#include <stdexcept>
#include <string>

#include "hessian_factor.hpp"
#include "locoqp/solver/qp_solver.hpp"
#include "profile.hpp"
#include "proxqp_fallback.hpp"
#include "schur_factor.hpp"
#include "small_kernels.hpp"

namespace locoqp {

using detail::HessianFactor;
using detail::SchurFactor;
using Eigen::Index;

namespace {
constexpr double kInf = std::numeric_limits<double>::infinity();

using MapMat = Eigen::Map<const Eigen::MatrixXd, 0, Eigen::OuterStride<>>;
using MapVec = Eigen::Map<const Eigen::VectorXd>;
using MapVecMut = Eigen::Map<Eigen::VectorXd>;

inline double normInf(const double* x, int n) {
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
  // The inequality rows P z <= f (nin rows) are views of the caller's stored rows: npr rows of npc <= n
  // columns at P (leading dimension ldp; the columns npc.. are zero). One-sided solve: nin = npr, f the
  // caller's. Two-sided solve (lo <= C z <= hi, mirrored): nin = 2 npr, row npr + i is -C_i, and f is
  // f_two = (hi, -lo) (a side at infinity: an absent row); the stored rows are read once for both sides.
  const double* P = nullptr;
  Index ldp = 1;
  int npr = 0, npc = 0;
  bool mirrored = false;
  const double* f = nullptr;
  Eigen::VectorXd f_two;  // ninmax: (hi, -lo) of a two-sided solve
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
  Eigen::VectorXd fb_z, fb_yeq, fb_yin, fb_yb;      // raw fallback answer
  Eigen::VectorXd fb_z0, fb_yeq0, fb_yin0, fb_yb0;  // the fallback's warm start (the active-set point)
  detail::ProxQpWorkspace proxqp;                   // kept between fallback calls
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
  int ws_nin = -1;  // n_ineq of that solve (-1: set by setWarmStart)
  bool ws_have = false;
  // The active set of the last solve of another size (n, n_eq, n_ineq): a controller whose contact
  // set flickers alternates between two QP sizes, and this guess starts the next solve of that size
  // (QpSettings::warm_start_recall). Swapped with ws_* (Eigen's swap exchanges storage: no allocation).
  Eigen::VectorXi ws2_in;
  int ws2_nin_active = 0;
  Eigen::Matrix<signed char, Eigen::Dynamic, 1> ws2_b;
  int ws2_n = 0, ws2_neq = -1, ws2_nin = -1;
  bool ws2_have = false;
  int ws2_age = 0;  // solves since ws2 was the current guess
  void swapWarmStarts() {
    ws_in.swap(ws2_in);
    ws_b.swap(ws2_b);
    std::swap(ws_nin_active, ws2_nin_active);
    std::swap(ws_n, ws2_n);
    std::swap(ws_neq, ws2_neq);
    std::swap(ws_nin, ws2_nin);
    std::swap(ws_have, ws2_have);
  }
  bool warmStartFits(int n_, int neq_, int nin_) const { return ws_n == n_ && ws_neq == neq_ && ws_nin == nin_; }
  // Before the starting working set: if the guess is of another size and the remembered one is of
  // this size and recent, the remembered one becomes the guess.
  void recallWarmStart();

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

  QpSolverImpl(int n_max, int neq_max, int nin_max, const QpSettings& s);

  static void checkSettings(const QpSettings& s);

  // ---------------------------------------------------------------------------------------------
  // Constraint rows
  double lbj(int j) const { return lb[j]; }
  double ubj(int j) const { return ub[j]; }
  // Inequality row i as stored: the stored row it reads (i itself, or i - npr for the mirrored side)
  // and its sign (+1, or -1 for the mirrored side).
  int storedRow(int i) const { return mirrored && i >= npr ? i - npr : i; }
  double rowSign(int i) const { return mirrored && i >= npr ? -1.0 : 1.0; }
  double rowRhs(int code) const { return code < neq ? b[code] : f[code - neq]; }
  double eqRowDot(int i, const double* x) const {
    const double* p = A + i;
    double acc = 0.0;
    for (int j = 0; j < n; ++j) acc += p[j * lda] * x[j];
    return acc;
  }
  // out = P x for the nin inequality rows (the stored rows once; the mirrored side negated)
  void timesP(const double* x, double* out) const {
    if (npr > 0) detail::gemvN(npr, npc, P, ldp, x, out);
    if (mirrored)
      for (int i = 0; i < npr; ++i) out[npr + i] = -out[i];
  }
  // out += P' y for the nin inequality rows (y of the mirrored side folded into the stored rows first;
  // uses scratch_in when mirrored)
  void addPTy(const double* y, double* out) {
    if (npr == 0) return;
    const double* yy = y;
    if (mirrored) {
      for (int i = 0; i < npr; ++i) scratch_in[i] = y[i] - y[npr + i];
      yy = scratch_in.data();
    }
    detail::gemvTAdd(npr, npc, P, ldp, yy, out);
  }
  // av = inequality row i (n entries)
  void loadIneqRow(int i, double* av_) const {
    const double* p = P + storedRow(i);
    const double s = rowSign(i);
    for (int j = 0; j < npc; ++j) av_[j] = s * p[j * ldp];
    for (int j = npc; j < n; ++j) av_[j] = 0.0;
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
  int factorFromScratch(int mc);

  // ---------------------------------------------------------------------------------------------
  // (z, lam, ybnd) = the minimizer on the working manifold (fixed variables keep their z).
  void computeSolution();

  // One step of iterative refinement of the working-set KKT system (same factorization):
  //   [W_FF R_F'; R_F 0] [dz; dlam] = -[r_d; r_p],  r_d = W z + g + R' lam (free part), r_p = R z - rhs.
  void refineOnce();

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

  void dropRow(int k);
  // After a failed KKT check with clamped multipliers: drops the working row or bound whose wrong-sign
  // multiplier matters most relative to a variable's own dual scale (see dual_loop.cpp). 1 dropped,
  // 0 none qualifies, -1 the factor update failed.
  int dropWrongSignMultiplier();

  // Frees variable j (its bound leaves the working set): S gains c c' / gamma.
  bool dropBound(int j);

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
  bool mostViolated(Cand* c);
  // Is z primal feasible (within mostViolated's threshold)? Computes Pz = P z (no pricing).
  bool feasibleNow();

  // sqrt(a' W_FF^-1 a) of inequality row i: its length in the metric of the Hessian (metric_pricing),
  // computed on first use in a solve with the free set of that moment (a pricing heuristic: later
  // changes of the free set are not followed)
  double rowMetric(int i) {
    double& c = pmetric[storedRow(i)];  // a row and its mirror have the same length
    if (c < 0.0) c = rowMetricNow(i);
    return c;
  }
  double rowMetricNow(int i) {
    loadIneqRow(i, av.data());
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

  // Euclidean norm (1 for a zero row) of the row at p (stride ld), cached in *cache (< 0: not computed
  // yet in this solve): only the rows that the residual checks or the pricing need are measured.
  double cachedRowNorm(const double* p, Index ld, int cols, double* cache) const {
    if (*cache < 0.0) {
      // four partial sums (the row is strided: four independent chains instead of one dependent one)
      double s0 = 0.0, s1 = 0.0, s2 = 0.0, s3 = 0.0;
      int j = 0;
      for (; j + 4 <= cols; j += 4) {
        const double a0 = p[j * ld], a1 = p[(j + 1) * ld], a2 = p[(j + 2) * ld], a3 = p[(j + 3) * ld];
        s0 += a0 * a0;
        s1 += a1 * a1;
        s2 += a2 * a2;
        s3 += a3 * a3;
      }
      for (; j < cols; ++j) s0 += p[j * ld] * p[j * ld];
      const double s = (s0 + s1) + (s2 + s3);
      *cache = s > 0.0 ? std::sqrt(s) : 1.0;
    }
    return *cache;
  }
  double rowNorm(int i) {  // inequality row i (a row and its mirror share the cache entry)
    const int r = storedRow(i);
    return cachedRowNorm(P + r, ldp, npc, &pnorm[r]);
  }
  double eqRowNorm(int i) { return cachedRowNorm(A + i, lda, n, &eqnorm[i]); }  // equality row i
  // Is row i (P z)_i - f_i = v violated beyond half the primal tolerance, judged by its own norm?
  bool rowViolated(int i, double v, double zs) { return v > 0.0 && v > 0.5 * st.primal_tolerance * zs * rowNorm(i); }

  // ---------------------------------------------------------------------------------------------
  // av = the normal of constraint p as a row of the form a z <= rhs (a bound: sigma e_j); returns rhs.
  double loadNormal(const Cand& p) {
    if (p.is_row) {
      loadIneqRow(p.idx, av.data());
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
      double* y = Pd.data();  // (free here: the primal phase's scratch)
      for (int i = 0; i < nin; ++i) y[i] = inst[i] == 2 ? 0.0 : ray_in[i];
      addPTy(y, cy);
    }
    double l1 = 0.0;
    for (int j = 0; j < n; ++j) l1 += std::abs(cy[j]);
    return gap < 0.0 && std::isfinite(gap) && std::isfinite(l1) && -gap > l1 * kRayRadius * zScale();
  }

  // The step of adding the constraint whose normal is in av (w = W^-1 a in wv, c = R w in cv, aw = a'w
  // from direction()): r = S^-1 c (rv, with lv = L^-1 c), dz = W^-1 R'r - w (free part), the bound
  // multipliers' rates dy_B = -(W dz - R'r + a)_B (dyb); the working multipliers' rates are -r.
  // Returns delta = a'w - c'S^-1 c, the pivot of the bordered factor (0 if a depends on the working rows).
  double stepDirection(double aw);

  // Certificate for an equality row i that was rejected as dependent and does not hold: the ray of
  // adding "sign (a_i z - b_i) <= 0" to the working set.
  bool certifyDependentEquality(int i, double residual);

  // Goldfarb-Idnani step: add the violated constraint p, dropping blocking constraints on the way.
  AddOutcome addConstraint(const Cand& p);

  // ---------------------------------------------------------------------------------------------
  // KKT residuals of (z, y) in res; fills res.primal_residual etc. Returns true if within tolerance.
  // With reuse (right after computeSolution + mostViolated at the same point, no multiplier clamped):
  // W z (t5), R' lam (t4 - t2) and P z come from those computations.
  bool computeResiduals(bool* finite, bool reuse = false);
  // The dual scale of variable j at the point in res, with the products of the last computeResiduals
  // (W z in t5, A'y_eq in t3, P'y_ineq in dz): the largest term of its stationarity equation
  // (W z + g + A'y_eq + P'y_ineq + y_bound)_j, the constraint terms summed in absolute value,
  //   max(|W_j|_2 zs, |(W z)_j|, |g_j|, sum_i |y_eq,i a_ij| + sum_i |y_ineq,i p_ij|, |y_bound,j|),
  // (zs = 1 + |z|_inf), and its lower bound from the terms as computed, max(|(W z)_j|, |g_j|,
  // |(A'y_eq)_j|, |(P'y_ineq)_j|, |y_bound,j|), which clears almost every variable without the sums.
  double variableDualScale(int j, double zs) const;
  double cheapDualScale(int j) const;
  static constexpr double kTinyScale = std::numeric_limits<double>::min();  // a zero scale (all terms 0)

  // Copies the working-set solution into res (with exact multiplier signs).
  bool clamped = false;  // set by exportWorkingSolution: a multiplier sign was clamped
  void exportWorkingSolution();

  // The paper's warm start (eqs. 20-21): the starting working set is the previous solve's active set
  // (bounds only if n is unchanged), the equalities and the fixed variables (lb = ub), factored.
  void startWorkingSet(bool use_guess);

  void saveWarmStart();

  // ---------------------------------------------------------------------------------------------
  void validate(const BlockDiagonalHessian& Wh, const Eigen::Ref<const Eigen::VectorXd>& g_,
                const Eigen::Ref<const Eigen::MatrixXd>& A_, const Eigen::Ref<const Eigen::VectorXd>& b_,
                const Eigen::Ref<const Eigen::MatrixXd>& P_, const Eigen::Ref<const Eigen::VectorXd>& f_,
                const Eigen::Ref<const Eigen::VectorXd>& lb_, const Eigen::Ref<const Eigen::VectorXd>& ub_);
  static void checkSide(const Eigen::Ref<const Eigen::VectorXd>& v, const char* name, double bad);
  // the two-sided rows' own checks (C's columns, the capacity, lo and hi)
  void validateTwoSided(Index nn, const Eigen::Ref<const Eigen::MatrixXd>& C_, const Eigen::Ref<const Eigen::VectorXd>& lo_,
                        const Eigen::Ref<const Eigen::VectorXd>& hi_);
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
  void checkMatricesFinite();

  // ---------------------------------------------------------------------------------------------
  void finish(QpStatus status, QpPath path, const char* msg);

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
  bool primalPhase(double dthr, int budget);

  // An equality row was rejected as dependent: possibly only because of guessed bounds (the warm
  // start's, or the fallback's active bounds), which remove free columns. Frees every guessed bound
  // and refactors the equalities and the working inequality rows. Returns the equalities rejected
  // then, or -1 (nothing done) if no bound was guessed.
  int refactorWithoutGuessedBounds();

  // Runs the active-set method from the current working set (already factored).
  // Returns the status; on Optimal the solution is exported in res.
  // have_point: computeSolution has run on the current working set already.
  QpStatus activeSetLoop(const char** msg, bool have_point = false);

  // Bulk correction of a wrong guess (one step of the paper's loop, used only to pick the starting
  // working set of the active-set method, which then guarantees termination): at the minimizer on
  // the guessed manifold, count the working constraints with a negative multiplier and the violated
  // ones. If `mode` would change at least `min_changes` of them (kBulkDrop: drop every negative
  // multiplier; kBulkAddRows / kBulkFixBounds: add every violated row / bound), do so in one
  // refactorization (a contact switch changes many at once; one Goldfarb-Idnani iteration each would
  // cost a solve each). Returns true if the working set changed (the point must be recomputed);
  // false leaves the point of computeSolution in place.
  static constexpr int kBulkDrop = 1, kBulkAddRows = 2, kBulkFixBounds = 4;
  bool bulkCorrect(int min_changes, int mode);

  // The paper's loop: add all violated, drop all negative multipliers, refactor, repeat.
  QpStatus paperLoop(const char** msg);

  // The fallback: ProxQP warm-started from the active-set point, then a polish (the active-set method
  // from ProxQP's active set, with a bounded number of iterations). Returns true if the answer is
  // Optimal (polished: at the tolerances; else ProxQP's own point at fallback_acceptance_tolerance).
  // Sets fb_certified_infeasible when ProxQP reports infeasibility and its multipliers are a Farkas ray.
  bool fb_certified_infeasible = false;
  bool runFallback();
  // One fallback attempt (detail::FallbackAttempt: Quick, Full, Cold), then the polish and, if that
  // fails, the acceptance check of ProxQP's own answer. Returns true if accepted (res set).
  bool polishFallbackAnswer(detail::FallbackAttempt attempt);

  const QpResult& solve(const BlockDiagonalHessian& Wh, const Eigen::Ref<const Eigen::VectorXd>& g_,
                        const Eigen::Ref<const Eigen::MatrixXd>& A_, const Eigen::Ref<const Eigen::VectorXd>& b_,
                        const Eigen::Ref<const Eigen::MatrixXd>& P_, const Eigen::Ref<const Eigen::VectorXd>& f_,
                        const Eigen::Ref<const Eigen::VectorXd>& lb_, const Eigen::Ref<const Eigen::VectorXd>& ub_,
                        const Eigen::Ref<const Eigen::VectorXd>* lo_ = nullptr);  // lo_: two-sided (P_ = C, f_ = hi)
};

}  // namespace locoqp
