#pragma once
/// @file
/// The solver's fallback: ProxQP's dense solver (Bambade et al., "PROX-QP: Yet another Quadratic
/// Programming Solver for Robotics and beyond", RSS 2022) on the same problem, bounds as box
/// constraints. Allocates (it is the slow path).

#include <Eigen/Core>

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

/// Writes z (n), y_eq (neq), y_ineq (nin, >= 0) and y_bound (n, signed) in locoqp's sign convention
/// (W z + g + A'y_eq + P'y_ineq + y_bound = 0). ProxQP runs with eps_abs = eps_rel =
/// settings.fallback_tolerance, at most settings.fallback_max_iterations outer iterations (10 times as
/// many inner ones), warm-started from p.z0 / p.y_*0 when given; if it does not converge, once more
/// on row-normalised rows from its point (ProxQP's own infeasibility test is nearly off: its claims are
/// checked as Farkas certificates by the caller).
/// attempt = 1 (after the caller rejected attempt 0's answer): cold, row-normalised, at a tolerance
/// 100 times tighter.
FallbackOutput solveWithProxQP(const FallbackProblem& p, const QpSettings& settings, int attempt, double* z,
                               double* y_eq, double* y_ineq, double* y_bound);

}  // namespace locoqp::detail
