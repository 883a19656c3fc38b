#pragma once
/// @file
/// The solver's fallback: ProxQP's dense solver (Bambade et al., "PROX-QP: Yet another Quadratic
/// Programming Solver for Robotics and beyond", RSS 2022) on the same problem, bounds as box
/// constraints. ProxQP's workspace is kept between calls of the same sizes (n, n_eq, n_ineq) and
/// re-initialised in place; it is (re)allocated when the sizes change (the slow path allocates then).

#include <Eigen/Core>

#include <memory>

#include "locoqp/solver/qp_solver.hpp"

namespace locoqp::detail {

struct FallbackProblem {
  const BlockDiagonalHessian* W;
  const double* g;
  const double* A;
  Eigen::Index lda;
  const double* b;
  const double* P;
  Eigen::Index ldp;
  const double* f;
  const double* lb;  // nullptr: -inf
  const double* ub;  // nullptr: +inf
  int n, neq, nin;
  // how the nin rows P z <= f are stored: npc <= n columns (the rest zero); mirrored: rows npr.. are the
  // negated rows 0.. (two-sided rows, nin = 2 npr), else npr = nin
  int npr, npc;
  bool mirrored;
  // warm start (nullptr: none): a point and its multipliers in locoqp's sign convention
  const double* z0 = nullptr;
  const double* y_eq0 = nullptr;
  const double* y_ineq0 = nullptr;
  const double* y_bound0 = nullptr;
};

struct FallbackOutput {
  bool converged = false;
  bool infeasible = false;
  int iterations = 0;
};

/// The attempts of the fallback, cheapest first (QpSolverImpl::runFallback runs the next one only if
/// the previous answer fails both the active-set polish and the acceptance check):
///   Quick: warm-started, rows divided by their norms (the only scaling besides 3 Ruiz sweeps), at most
///          QpSettings::fallback_quick_iterations outer iterations; no rerun.
///   Full:  warm-started, ProxQP's Ruiz equilibration to its default accuracy (at most 10 sweeps), at most
///          fallback_max_iterations; if it does not converge, once more on row-normalised rows from its
///          point with the iterations left of the same cap.
///   Cold:  from ProxQP's own equality-constrained guess, row-normalised, Ruiz as Full, tolerance
///          fallback_tolerance / 100, at most fallback_max_iterations.
enum class FallbackAttempt { Quick, Full, Cold };

/// ProxQP kept between fallback calls. solve() writes z (n), y_eq (neq), y_ineq (nin, >= 0) and
/// y_bound (n, signed) in locoqp's sign convention (W z + g + A'y_eq + P'y_ineq + y_bound = 0); ProxQP
/// runs with eps_abs = eps_rel = settings.fallback_tolerance (10 inner iterations per outer one at
/// most), its own infeasibility test nearly off (its claims are checked as Farkas certificates by
/// the caller). Re-initialising a kept workspace gives the same iterates as a fresh one (ProxQP resets
/// its results, proximal parameters and equilibration on init).
class ProxQpWorkspace {
 public:
  ProxQpWorkspace();
  ~ProxQpWorkspace();
  ProxQpWorkspace(ProxQpWorkspace&&) noexcept;
  ProxQpWorkspace& operator=(ProxQpWorkspace&&) noexcept;

  /// Allocates ProxQP's workspace for sizes (n, neq, nin) now (off the tick), so that a first fallback of
  /// those sizes does not. Returns false (nothing allocated) for n <= 0.
  bool reserve(int n, int neq, int nin);

  FallbackOutput solve(const FallbackProblem& p, const QpSettings& settings, FallbackAttempt attempt, double* z,
                       double* y_eq, double* y_ineq, double* y_bound);

 private:
  struct Impl;
  std::unique_ptr<Impl> impl_;
};

}  // namespace locoqp::detail
