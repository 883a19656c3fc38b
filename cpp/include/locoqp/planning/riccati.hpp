#pragma once
/// @file
/// Small dense linear-algebra kernels for the 4-state COM-ZMP LQR: the matrix exponential of a 4x4
/// matrix (allocation-free, used on the control tick), the continuous Lyapunov equation and the
/// continuous algebraic Riccati equation with a cross term (used at plan time).

#include <Eigen/Core>

namespace locoqp {

/// Matrix exponential exp(M) of a 4x4 matrix by scaling and squaring with the diagonal (6,6) Pade
/// approximant (scaled so that ||M / 2^s||_1 <= 1/2, truncation error below 1e-16 relative).
/// Fixed-size Eigen types only: never allocates, safe on the 1 kHz tick.
/// Precondition: M is finite (not checked here: callers check their inputs once, at plan time).
Eigen::Matrix4d expm4(const Eigen::Matrix4d& M);

/// Solves the continuous Lyapunov (Sylvester) equation  A X + X A' = W  for X (4x4), by the
/// Kronecker form (I (x) A + A (x) I) vec(X) = vec(W). Requires that no two eigenvalues of A sum to
/// zero (true for a Hurwitz A). Throws std::invalid_argument if the system is singular.
Eigen::Matrix4d solveContinuousLyapunov4(const Eigen::Matrix4d& A, const Eigen::Matrix4d& W);

/// Stabilizing solution S of the continuous algebraic Riccati equation with a cross term,
///   A'S + S A - (S B + N) R^-1 (B'S + N') + Q = 0,
/// for the cost integral of x'Qx + 2x'Nu + u'Ru subject to x_dot = A x + B u (same convention as
/// scipy.linalg.solve_continuous_are(a, b, q, r, s=N)). Shapes: A 4x4, B 4x2, Q 4x4, R 2x2 (> 0), N 4x2.
/// Method: the matrix sign function of the Hamiltonian (Newton iteration with determinant scaling),
/// then two Newton-Kleinman refinement steps. Throws std::invalid_argument when R is not positive
/// definite, and std::runtime_error when no stabilizing solution is found (residual or closed-loop
/// stability check fails).
Eigen::Matrix4d solveContinuousAre4(const Eigen::Matrix4d& A, const Eigen::Matrix<double, 4, 2>& B,
                                    const Eigen::Matrix4d& Q, const Eigen::Matrix2d& R,
                                    const Eigen::Matrix<double, 4, 2>& N);

}  // namespace locoqp
