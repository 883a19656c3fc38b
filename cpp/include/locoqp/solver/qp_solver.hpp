#pragma once
/// @file
/// Warm-started active-set solver for strictly convex QPs with a block-diagonal Hessian:
///
///     minimize    1/2 z' W z + g' z
///     subject to  A z  = b        (n_eq rows)
///                 P z <= f        (n_ineq rows; f_i = +inf: row absent)
///                 lb <= z <= ub   (handled natively, not as rows; +-inf: side absent)
/// or, with QpSolver::solveTwoSided, two-sided rows lo <= C z <= hi in place of P z <= f (each row stored once).
///
/// W is a BlockDiagonalHessian (dense, diagonal or diag(d) + U'QU blocks), strictly positive definite.
///
/// Method (Kuindersma, Permenter, Tedrake, ICRA 2014, eqs. 20-21, then Goldfarb and Idnani 1983):
///  1. Warm start: the active set of the previous solve is taken as a guess. Active bounds eliminate
///     their variables; with R = [equality rows; active inequality rows] restricted to the free
///     variables, the KKT system is solved through the Schur complement S = R W_FF^-1 R'
///     (W^-1 applied block by block, by the inversion lemma for low-rank blocks). If the point is
///     primal feasible and its multipliers are nonnegative it is returned: path WarmStart, one
///     factorization and one solve.
///  2. Otherwise a dual active-set method of the Goldfarb-Idnani family continues from that set:
///     negative multipliers are dropped, then the most violated constraint (in the metric of W, see
///     QpSettings::metric_pricing) is added with a step-length rule that keeps the multipliers
///     nonnegative (dropping blocking constraints). Optionally (QpSettings::primal_iterations), a
///     feasible guess with negative multipliers first goes through a primal active-set phase.
///     It terminates for every strictly convex QP. The Cholesky factor of S is updated (row append,
///     row deletion, rank-one updates when a bound fixes or frees a variable), never refactored.
///     Linearly dependent, duplicate and zero rows and infinite bounds are handled.
///  3. Infeasible is reported only with a checked certificate: when a violated constraint depends on
///     the working ones and no multiplier blocks, the rates of the multipliers along the step are a
///     Farkas ray y (C'y = 0, d'y < 0 for the constraints C z <= d); it is accepted only if it holds
///     to tolerance, -d'y > |C'y|_1 * 1e6 (1 + |z|_inf) (no feasible point within that radius).
///     Otherwise the solver refactors and goes on, then falls back.
///  4. After max_iterations (or a numerical failure, or an uncertified "infeasible"), ProxQP (dense) is
///     run if use_fallback, warm-started from the active-set point and its multipliers, its workspace kept
///     between solves (one per size, for the last 4 sizes; the capacity's size allocated at construction).
///     Cheapest attempt first, each followed by the polish of its answer by the active-set method from its
///     active set (at most max(50, max_iterations / 4) iterations), path Fallback; the next attempt runs
///     only if the polish fails and ProxQP's own answer misses fallback_acceptance_tolerance:
///       Quick: rows normalised, one Ruiz sweep, at most fallback_quick_iterations, eps fallback_tolerance;
///       Full:  ProxQP's Ruiz equilibration, at most fallback_max_iterations (rerun on row-normalised rows
///              with the iterations left if it does not converge);
///       Cold:  from ProxQP's own guess, row-normalised, at fallback_tolerance / 100, same cap.
///     ProxQP's own infeasibility claims count only as checked Farkas certificates.
///
/// Every returned point has its KKT residuals computed; status Optimal is reported only if they are
/// within tolerance (see QpResult). Constraint rows are judged each by its own norm, so the answer
/// does not change when a row and its right-hand side are scaled together.
///
/// Worst case in time: a solve makes at most max_iterations active-set iterations, then (fallback) the
/// Quick ProxQP run (at most fallback_quick_iterations outer iterations, 10 inner ones each) and its
/// polish; only if that answer fails the checks, the Full and then the Cold run (at most
/// fallback_max_iterations each) with their polishes. With a finite time_limit_s it also stops at the
/// first iteration boundary past the deadline and before any further attempt (status TimeLimit; a ProxQP
/// run itself cannot be interrupted). Measured with the fallback forced on every tick of the recorded
/// Talos QPs (n = 94, 18 or 30 equalities, 64 inequalities; 3000 ticks; thread CPU time per solve;
/// bench/bench_solver_worst_case.py --cpu-time --fallback-repeats 3, pinned, load average ~27 on 2 cores):
/// median ~210 us, p99 ~430 us, max ~760 us per QP (each QP's median over the 3 repeats; single solves
/// up to 1.15 ms at that load; the slowest QP is the first after a reset, cold: ~0.6 ms median), every
/// one Optimal (since the dense copy is kept and the single-support size reserved, 2026-12-17, two runs at
/// load ~28: single solves 895 and 704 us max, each QP's median 621 and 617 us max), against
/// ~10 us on the fast path; side by side without the Quick attempt (fallback_quick_iterations = 0):
/// 2.3x the median and 2.8x the max. The Full and Cold attempts never ran on the recorded QPs (the random
/// set needs them); when they run, the bound is the sum of the three attempts' caps.
/// Products that overflow (finite data, non-finite residuals) end the solve at once (NumericalFailure,
/// no fallback). n = 0 is rejected (std::invalid_argument).
///
/// Real-time use: construct with a capacity; every solve() of a problem within capacity (any n,
/// n_eq, n_ineq up to it, changing from call to call) performs no heap allocation on the
/// active-set paths; the fallback does not allocate either for a size whose ProxQP workspace is kept
/// (the capacity's, those of reserveFallback, and the last ones seen; 4 at most), and allocates that
/// workspace and its dense copy on its first run of any other size.

#include <Eigen/Core>

#include <limits>
#include <memory>

#include "locoqp/solver/block_diagonal_hessian.hpp"

namespace locoqp {

/// Which algorithm runs after the warm-start guess is rejected.
enum class QpMethod {
  ActiveSet,  ///< default: dual active-set method (Goldfarb-Idnani family), terminates
  PaperLoop,  ///< the paper's loop: add all violated rows, drop all negative multipliers, repeat.
              ///< Can cycle; for comparison only (IterationLimit -> fallback when it does).
};

/// Outcome of a solve.
enum class QpStatus {
  Optimal,           ///< KKT conditions hold within the tolerances (scaled, see QpResult)
  Infeasible,        ///< the constraints have no common point, proved by a checked Farkas certificate (see
                     ///< QpSolver::solve); z is the last iterate, not a solution
  IterationLimit,    ///< max_iterations reached and no fallback (or the fallback did not converge)
  NumericalFailure,  ///< factorization broke down or the final KKT check failed
  InvalidInput,      ///< bad shapes or values: solve() threw std::invalid_argument
  TimeLimit,         ///< QpSettings::time_limit_s ran out: z is the last iterate, its residuals are reported
};

/// Which computation produced the returned point.
enum class QpPath {
  None,       ///< no solve happened (invalid input)
  WarmStart,  ///< the guessed active set was optimal after one KKT solve (the fast path)
  ActiveSet,  ///< active-set iterations (or the PaperLoop iterations)
  Fallback,   ///< ProxQP
};

const char* toString(QpStatus status);
const char* toString(QpPath path);
const char* toString(QpMethod method);

/// Solver settings (documented defaults).
struct QpSettings {
  /// Active-set iterations (one constraint added or dropped each) before the fallback runs.
  int max_iterations = 500;
  /// Scaled primal KKT residual accepted as optimal (see QpResult::primal_residual).
  double primal_tolerance = 1e-9;
  /// Scaled dual KKT residual accepted as optimal (see QpResult::dual_residual).
  double dual_tolerance = 1e-9;
  /// Relative pivot below which an added row (or bound) counts as linearly dependent on the
  /// active ones: delta < dependency_tolerance * n' W^-1 n.
  double dependency_tolerance = 1e-10;
  /// Run ProxQP when the active-set method hits max_iterations or fails numerically.
  bool use_fallback = true;
  /// Tolerance passed to ProxQP (eps_abs = eps_rel); its answer is polished by the active-set method from
  /// its active set (then checked with the tolerances above) or, if the polish fails, accepted only if
  /// its own residuals are within fallback_acceptance_tolerance. The default is the loosest ProxQP
  /// setting whose answers pass that check on the controller's recorded QPs
  /// (bench/bench_solver_worst_case.py measures it).
  double fallback_tolerance = 1e-7;
  /// ProxQP's iteration cap of the fallback's Full and Cold attempts (outer iterations; its inner
  /// iterations are capped at 10 times this), shared by the Full run and its row-normalised rerun. The
  /// polish that follows does most of the accuracy: measured (before the Quick attempt existed) with the
  /// fallback forced on the 3000 recorded Talos QPs, every answer Optimal with 5, 10, 20 or 100; on the
  /// 1000-QP random set 20 is the lowest of these that leaves no QP unsolved that DAQP or quadprog solves
  /// (10 leaves 2).
  int fallback_max_iterations = 20;
  QpMethod method = QpMethod::ActiveSet;
  /// Start from the previous solve's active set (the paper's warm start). Off: from the equalities only.
  bool warm_start = true;
  /// Measure solve_time_s (steady clock, two reads per solve).
  bool measure_time = true;
  /// Bulk correction of the starting working set when there is no bound guess (first solve, or
  /// the size n or n_eq changed: a contact switch): if at the minimizer on the starting set at least
  /// this many constraints have a negative multiplier or are violated bounds, all of them leave /
  /// enter in one refactorization before the active-set iterations. 0: never. ActiveSet method
  /// only; it changes the starting set, not the termination guarantee. (Last member, so that code
  /// built against the earlier layout still reads the fields before it.)
  int bulk_changes = 4;
  /// Primal phase (off by default): if the point of the warm-start guess is primal feasible but two
  /// or more multipliers are negative, a primal active-set method (Nocedal and Wright, Numerical
  /// Optimization, 2nd ed., Algorithm 16.3) runs first for up to this many working-set changes: the
  /// most negative multiplier leaves, the point moves toward the new minimizer and stops at the first
  /// blocking constraint, which enters. Its iterates stay feasible and its objective decreases, where
  /// the dual method first drops every negative multiplier and can move far off (soft variables,
  /// with Hessian entries ~1e-8, move ~1e8 times their multiplier) before adding
  /// constraints back. The dual method continues if the budget runs out. 0: off. ActiveSet method
  /// only. Trade-off measured on the benchmark sequences: on fast-varying ones it saves iterations in
  /// the tail (10x sequence: p99 10 -> 7 iterations per tick), but each of its steps computes P z,
  /// about 1.2 us more than a dual drop on the recorded Talos QPs, where it saves none.
  int primal_iterations = 0;
  /// Which violated constraint the dual method adds: the one farthest away in the metric of the
  /// Hessian, violation / sqrt(a' W_FF^-1 a) (true), or in the Euclidean metric, violation / |a|
  /// (false). The Hessian metric favours constraints whose addition raises the dual objective most
  /// and avoids adding soft variables' bounds first.
  bool metric_pricing = true;
  /// Time budget of one solve() (s, steady clock), fallback included; +inf: none. When it runs out,
  /// solve() returns at once with status TimeLimit and the point reached. The clock is read once per
  /// active-set iteration and around the fallback (never on the warm-start path). The budget cannot
  /// interrupt ProxQP's own iterations (fallback_max_iterations bounds them). Default +inf, so that a
  /// solve's result never depends on the machine's speed: the iteration caps (max_iterations,
  /// fallback_max_iterations) bound the work instead, and their defaults fit a 1 kHz tick on the
  /// controller's QPs (see the worst case in QpSolver::solve). A real-time caller sets e.g. 0.8e-3.
  double time_limit_s = std::numeric_limits<double>::infinity();
  /// Scaled KKT residuals (primal, dual, complementarity) up to which ProxQP's answer is accepted as
  /// Optimal when the active-set polish of that answer fails (path Fallback).
  double fallback_acceptance_tolerance = 1e-6;
  /// Measurement of the worst case: skip the active-set method, run the fallback from the starting
  /// working set's point (then its polish, as usual). Off in normal use.
  bool force_fallback = false;
  /// Outer-iteration cap of the fallback's first, quick ProxQP attempt (warm-started, rows normalised, one
  /// Ruiz sweep); only if its polished answer fails the checks do the full attempts run (see QpSolver::solve).
  /// 0: no quick attempt. Measured with the fallback forced on the 3000 recorded Talos QPs (thread CPU
  /// time, pinned, per-QP median of 3 repeats, side by side): median / p99 / max per QP 187 / 390 / 632 us
  /// with 3, 195 / 463 / 696 us with 5, 434 / 908 / 1749 us with 0; every answer Optimal with each.
  int fallback_quick_iterations = 3;
  /// Warm start across a size change: the solver remembers the active set of the last solve of a
  /// size (n, n_eq, n_ineq) other than the current one; a solve of that size within this many solves
  /// starts from it (its bounds included, no bulk correction) instead of from the previous solve's set.
  /// A contact set that flickers (a foot's contacts on, off, on) alternates two QP sizes: on the
  /// recorded Talos push window, ticks of 15-17 iterations each time it returns. 0: off (every size
  /// change starts from the previous solve's set). A guess is only a starting point: the answer is
  /// the same QP's optimum to the tolerances. (Appended last, like the members before it.)
  int warm_start_recall = 8;
};

/// Result of a solve. Vectors are views into the solver's preallocated storage, valid until the next
/// solve() (no allocation). Sign convention (Lagrangian
///   L = 1/2 z'Wz + g'z + y_eq'(Az - b) + y_ineq'(Pz - f) + y_bound'z + const):
///   stationarity   W z + g + A' y_eq + P' y_ineq + y_bound = 0
///   y_ineq >= 0;   y_bound[j] > 0 only at an active upper bound, < 0 only at an active lower bound.
/// Scaled residuals, each row judged by its own norm (|.| is the Euclidean norm of a row, zs = 1 + |z|_inf;
/// absent rows, f_i = +inf, take no part):
///   primal_residual = max over rows and bounds of
///                       |a_i z - b_i| / (|a_i| zs),  (p_i z - f_i)_+ / (|p_i| zs),  (lb_j - z_j)_+ / zs,  (z_j - ub_j)_+ / zs
///                     (a row whose norm is not needed to clear the tolerance is measured with the lower
///                     bound |a_i z| / |z|_1 of its norm: the reported value is then an upper bound)
///   dual_residual   = max over variables j of |r_j| / s_j,   r = Wz + g + A'y_eq + P'y_ineq + y_bound,
///                     s_j = max(|W_j| zs, |(Wz)_j|, |g_j|, sum_i |y_eq,i a_ij| + sum_i |y_ineq,i p_ij|, |y_bound,j|)
///                     (each variable by its own scale, the largest term of its stationarity equation, as the
///                     rows are: a soft variable with W_jj ~ 1e-8 is not judged against the QP's scale. A
///                     variable cleared by the terms as computed, max(|(Wz)_j|, |g_j|, |(A'y_eq)_j|,
///                     |(P'y_ineq)_j|, |y_bound,j|) <= s_j, is measured with that: an upper bound is reported)
///   complementarity = max over rows and bounds with a nonzero multiplier y of
///                       min(|slack| / (|row| zs), |y| |row| / (1 + ds))        (|row| = 1 for a bound;
///                     ds = max over j of the terms above: the QP's dual scale)
///                     (a constraint is either tight or its multiplier is negligible in the stationarity)
/// Optimal <=> primal_residual <= primal_tolerance, dual_residual <= dual_tolerance,
///             complementarity <= primal_tolerance, and the multiplier signs above hold exactly (a
///             wrong-sign multiplier is set to 0 in the result, so its term counts in the dual residual; the
///             active-set loop drops a working constraint whose wrong-sign multiplier matters for its variable)
///             (on path Fallback, when the polish failed: all three <= fallback_acceptance_tolerance).
class QpResult {
 public:
  Eigen::Map<const Eigen::VectorXd> z() const { return {z_.data(), n_}; }
  Eigen::Map<const Eigen::VectorXd> yEq() const { return {y_eq_.data(), n_eq_}; }
  Eigen::Map<const Eigen::VectorXd> yIneq() const { return {y_ineq_.data(), n_ineq_}; }
  Eigen::Map<const Eigen::VectorXd> yBound() const { return {y_bound_.data(), n_}; }
  /// Active set: inequality row i is in the final working set.
  bool ineqActive(int i) const { return ineq_state_[i] != 0; }
  /// Bound of variable j in the final working set: -1 at lower, +1 at upper, 0 free.
  int boundState(int j) const { return bound_state_[j]; }
  Eigen::Map<const Eigen::Matrix<signed char, Eigen::Dynamic, 1>> ineqState() const { return {ineq_state_.data(), n_ineq_}; }
  Eigen::Map<const Eigen::Matrix<signed char, Eigen::Dynamic, 1>> boundStates() const { return {bound_state_.data(), n_}; }
  int numActiveIneq() const { return num_active_ineq_; }
  int numActiveBounds() const { return num_active_bounds_; }

  int n() const { return n_; }
  int nEq() const { return n_eq_; }
  int nIneq() const { return n_ineq_; }

  QpStatus status = QpStatus::InvalidInput;
  QpPath path = QpPath::None;
  int iterations = 0;             ///< active-set iterations (0 on the warm-start path) or ProxQP's
  int factorizations = 0;         ///< full Schur-complement factorizations (1 on the warm-start path)
  double primal_residual = 0.0;   ///< scaled, see above
  double dual_residual = 0.0;     ///< scaled, see above
  double complementarity = 0.0;   ///< scaled, see above
  double objective = 0.0;         ///< 1/2 z'Wz + g'z
  double solve_time_s = 0.0;      ///< wall time of solve() (s)
  const char* message = "";       ///< static string: why the status is not Optimal ("" if Optimal)

 private:
  friend class QpSolver;
  friend struct QpSolverImpl;
  int n_ = 0, n_eq_ = 0, n_ineq_ = 0;
  int num_active_ineq_ = 0, num_active_bounds_ = 0;
  Eigen::VectorXd z_, y_eq_, y_ineq_, y_bound_;  // capacity-sized
  Eigen::Matrix<signed char, Eigen::Dynamic, 1> ineq_state_, bound_state_;
};

struct QpSolverImpl;

class QpSolver {
 public:
  /// Preallocates every workspace for problems with n <= max_variables, n_eq <= max_equalities,
  /// n_ineq <= max_inequalities. Throws std::invalid_argument on negative sizes.
  QpSolver(int max_variables, int max_equalities, int max_inequalities,
           const QpSettings& settings = QpSettings());
  ~QpSolver();
  QpSolver(QpSolver&&) noexcept;
  QpSolver& operator=(QpSolver&&) noexcept;
  QpSolver(const QpSolver&) = delete;
  QpSolver& operator=(const QpSolver&) = delete;

  /// Solves the QP in the file comment. Shapes: W.size() = g.size() = n; A is n_eq x n (0 rows, or
  /// an empty 0 x 0 matrix, when there are no equalities), b has n_eq entries; P is n_ineq x n,
  /// f has n_ineq entries (+inf entries are absent rows); lb, ub have n entries or are empty
  /// (+-inf entries are absent sides). lb_j = ub_j fixes z_j.
  /// Throws std::invalid_argument (naming the argument) for bad shapes, sizes above capacity,
  /// NaN or inf in W, g, A, b, P (f may hold +inf), NaN in f, lb, ub, or lb = +inf / ub = -inf.
  /// lb > ub (finite) is reported as Infeasible, not thrown. status is InvalidInput after a throw.
  const QpResult& solve(const BlockDiagonalHessian& W, const Eigen::Ref<const Eigen::VectorXd>& g,
                        const Eigen::Ref<const Eigen::MatrixXd>& A, const Eigen::Ref<const Eigen::VectorXd>& b,
                        const Eigen::Ref<const Eigen::MatrixXd>& P, const Eigen::Ref<const Eigen::VectorXd>& f,
                        const Eigen::Ref<const Eigen::VectorXd>& lb, const Eigen::Ref<const Eigen::VectorXd>& ub);

  /// The same QP with two-sided inequality rows, lo <= C z <= hi (lo_i = -inf / hi_i = +inf: that side
  /// absent), each row stored and read once: it is solved as the one-sided rows P = [C; -C], f = (hi, -lo)
  /// (the same iterates, the same answers), but P z, the row norms and the working rows' copies read C
  /// only. C may have fewer columns than n: its columns n_c.. are zero (e.g. rows over the first
  /// variables only; C is n_rows x n_c, n_c <= n). A two-sided row counts as two inequalities of the
  /// capacity (2 n_rows <= max_inequalities). The result has one signed multiplier per row,
  /// y_ineq = y_hi - y_lo (> 0 only at an active upper side, < 0 only at an active lower side, as y_bound),
  /// ineqState -1 / 0 / +1 (lower side / none / upper side), nIneq = n_rows; stationarity reads
  /// W z + g + A'y_eq + C'y_ineq + y_bound = 0 (C zero-padded to n columns). setWarmStart's row indices
  /// are then i for the upper side of row i and n_rows + i for its lower side. Throws
  /// std::invalid_argument (naming the argument) as solve() does, and for C with more than n columns,
  /// lo or hi of a length other than n_rows, NaN in them, lo = +inf or hi = -inf; lo > hi (finite) is
  /// reported as Infeasible.
  const QpResult& solveTwoSided(const BlockDiagonalHessian& W, const Eigen::Ref<const Eigen::VectorXd>& g,
                                const Eigen::Ref<const Eigen::MatrixXd>& A, const Eigen::Ref<const Eigen::VectorXd>& b,
                                const Eigen::Ref<const Eigen::MatrixXd>& C, const Eigen::Ref<const Eigen::VectorXd>& lo,
                                const Eigen::Ref<const Eigen::VectorXd>& hi, const Eigen::Ref<const Eigen::VectorXd>& lb,
                                const Eigen::Ref<const Eigen::VectorXd>& ub);

  /// Forgets the warm start: the next solve starts from the equality constraints only.
  void reset();

  /// Allocates (and pages in) the fallback's ProxQP workspace and dense copy for problems of exactly
  /// these sizes now, off the tick, so that a fallback of those sizes does not allocate. The capacity's
  /// sizes are reserved at construction; a caller whose problems take other sizes too (a controller in
  /// single support: fewer equality rows) reserves those. At most 4 sizes are kept (the least recently
  /// used is replaced). Throws std::invalid_argument (naming the argument) for a size outside
  /// 1..max_variables, 0..max_equalities or 0..max_inequalities.
  void reserveFallback(int n, int n_eq, int n_ineq);

  /// Replaces the warm-start guess: inequality rows `active_ineq` (indices into P) and bound states
  /// (`bound_state[j]` in {-1, 0, +1}, length n, or empty for none). Used by the next solve only if
  /// its sizes fit; a wrong guess costs iterations, never correctness.
  void setWarmStart(const Eigen::Ref<const Eigen::VectorXi>& active_ineq,
                    const Eigen::Ref<const Eigen::VectorXi>& bound_state);

  const QpResult& result() const;
  const QpSettings& settings() const;
  /// Throws std::invalid_argument for a non-positive tolerance or iteration count.
  void setSettings(const QpSettings& settings);

  int maxVariables() const;
  int maxEqualities() const;
  int maxInequalities() const;

 private:
  std::unique_ptr<QpSolverImpl> impl_;
};

}  // namespace locoqp
