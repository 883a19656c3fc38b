#pragma once
/// @file
/// ZMP planning by LQR on the COM-ZMP model (Kuindersma, Permenter, Tedrake, "An Efficiently Solvable
/// Quadratic Program for Stabilizing Dynamic Locomotion", ICRA 2014, section 2; the ZMP-tracking LQR is
/// from Tedrake, Kuindersma, Deits, Miura, "A closed-form solution for real-time ZMP gait generation and
/// feedback stabilization", Humanoids 2015, and Tedrake's Underactuated Robotics notes. Drake's
/// ZmpPlanner implements the same closed-form idea; this is an independent implementation).
///
/// Model (world frame W, SI units):
///   x = [c_x, c_y, c_dot_x, c_dot_y] (m, m/s), u = c_ddot (m/s^2)
///   x_dot = A x + B u,  A = [0 I; 0 0],  B = [0; I]
///   y = C x + D u,  C = [I 0],  D = -h I,  h(t) = z(t) / (z_ddot(t) + g)         ZMP (m)
/// Cost, with x_bar = x - [y_f; 0] (y_f = y_d(t_f)), y_bar_d = y_d - y_f, u_bar = u:
///   J = x_bar(t_f)' Q_f x_bar(t_f) + int_t0^tf (y - y_d)' Q (y - y_d) + u' R u dt
///     = ... + int x_bar' Q1 x_bar + 2 x_bar' N u + u' R1 u - 2 x_bar' C'Q y_bar_d - 2 u' D'Q y_bar_d
///             + y_bar_d' Q y_bar_d dt,
///   Q1 = C'QC, N = C'QD, R1 = D'QD + R = h^2 Q + R (> 0 even when R = 0, the paper's default).
///
/// Hamilton-Jacobi-Bellman with J*(x_bar, t) = x_bar' S x_bar + x_bar' s1 + s0 gives the optimal policy
///   u = -K x_bar - k_ff,  K = R1^-1 (N' + B'S),  k_ff = R1^-1 w,  w = B's1 / 2 - D'Q y_bar_d
/// and, backward from S(t_f) = Q_f, s1(t_f) = 0, s0(t_f) = 0:
///   -S_dot  = Q1 + S A + A'S - (N + S B) R1^-1 (N + S B)'
///   -s1_dot = (A - B K)' s1 - 2 (C - D K)' Q y_bar_d
///   -s0_dot = y_bar_d' Q y_bar_d - w' R1^-1 w.
/// Q_f is the stabilizing solution S_inf of the algebraic Riccati equation (S_dot = 0).
///
/// Constant height: S(t) = S_inf for all t, so K and A_cl = A - B K are constant (A_cl is Hurwitz) and
/// the s1 equation is linear time-invariant with piecewise-linear forcing. On the segment
/// [t_j, t_j + T] write sigma = t_j + T - t (time to go), E(sigma) = exp(A_cl sigma), and
/// y_bar_d = a + b sigma. Then ds1/dsigma = A_cl' s1 - F y_bar_d with F = 2 (C - D K)' Q, solved by
///   s1(sigma) = P0 + P1 sigma + E(sigma)' c,
///   P1 = A_cl'^-1 F b,  P0 = A_cl'^-1 (P1 + F a),  c = s1(t_j + T) - P0
/// (the polynomial particular solution plus the homogeneous one; E(sigma) decays, so the backward sweep
/// over the segments is well conditioned). With w = w0 + w1 sigma + B'E'c/2 (w0, w1 from P0, P1, a, b)
/// and G = B R1^-1 B' / 4, Y the solution of A_cl Y + Y A_cl' = -G (so int_0^sigma E G E' = Y - E Y E'):
///   s0(sigma) = s0(t_j + T) + q0 sigma + q1 sigma^2 / 2 + q2 sigma^3 / 3
///               - 2 [ (A_cl^-1 v0 - A_cl^-2 v1)' (e - c) + sigma (A_cl^-1 v1)' e ] - c'Y c + e'Y e,
///   e = E(sigma)' c,  v_i = B R1^-1 w_i / 2,  q0 + q1 s + q2 s^2 = y_bar_d' Q y_bar_d - (w0 + w1 s)' R1^-1 (w0 + w1 s).
/// The nominal state follows the closed loop x_bar_dot = A_cl x_bar - B R1^-1 w(t); with tau = t - t_j
///   x_bar(tau) = m0 + m1 tau + M E(sigma)' c + E(tau) d,
///   M = -2 Y (solves A_cl M + M A_cl' = B R1^-1 B' / 2, the forcing by the exponential part of s1),
///   m1 = -A_cl^-1 g1, m0 = A_cl^-1 (m1 - g0) (g0 + g1 tau the polynomial forcing), d from continuity.
/// So each segment costs one 4x4 matrix exponential at plan time, and a sample costs two.
///
/// Time-varying height: h(t) varies, S(t) does too. S, s1, s0 are integrated backward with classical RK4
/// on a grid whose nodes include every ZMP knot and height knot (no step straddles a kink of y_d), with
/// steps of at most Settings::max_step_s; the nominal state is then integrated forward by RK4 using the
/// Hermite-interpolated S, s1. With h constant the ODEs are those solved in closed form above, so both
/// paths agree to the integration error (about 1e-9 relative with the default 10 ms step).

#include <Eigen/Core>

#include "locoqp/planning/com_height_trajectory.hpp"
#include "locoqp/planning/zmp_plan.hpp"

namespace locoqp {

struct ZmpPlannerSettings {
  Eigen::Matrix2d Q = Eigen::Matrix2d::Identity();  ///< ZMP tracking weight (1/m^2), symmetric > 0
  Eigen::Matrix2d R = Eigen::Matrix2d::Zero();      ///< COM acceleration weight (s^4/m^2), symmetric >= 0
  double gravity_mps2 = 9.81;                       ///< g > 0
  double max_step_s = 0.01;                         ///< numeric (time-varying height) plans: RK4 step bound
};

class ZmpPlanner {
 public:
  /// Constant COM height com_height_m (> 0) above the ZMP plane. Solves the algebraic Riccati equation
  /// once. Throws std::invalid_argument naming the bad argument (com_height, Q, R, gravity, max_step).
  explicit ZmpPlanner(double com_height_m = 1.0, const ZmpPlannerSettings& settings = ZmpPlannerSettings());

  /// Closed-form walking plan at the planner's constant height.
  /// times_s: n >= 2 knot times (s), finite, strictly increasing; zmp_knots_m: 2 x n ZMP knots in W (m),
  /// y_d linear between knots; x0: initial COM state [c; c_dot] in W (m, m/s) at times_s(0).
  ZmpPlan plan(const Eigen::VectorXd& times_s, const Eigen::Matrix2Xd& zmp_knots_m, const Eigen::Vector4d& x0) const;

  /// Numeric walking plan for the known height trajectory (which must cover [times_s(0), times_s(n-1)]).
  ZmpPlan plan(const Eigen::VectorXd& times_s, const Eigen::Matrix2Xd& zmp_knots_m, const Eigen::Vector4d& x0,
               const ComHeightTrajectory& height) const;

  /// Infinite-horizon balance about the ZMP target k (m, in W): x_bar = x - [k; 0], S = S_inf, s1 = 0,
  /// s0 = 0. The nominal state starts at x0 at start_time_s and decays to [k; 0].
  ZmpPlan balance(const Eigen::Vector2d& zmp_target_m, const Eigen::Vector4d& x0, double start_time_s = 0.0) const;
  /// Balance with the nominal state at rest at [k; 0].
  ZmpPlan balance(const Eigen::Vector2d& zmp_target_m, double start_time_s = 0.0) const;

  double comHeight() const { return com_height_m_; }
  const ZmpPlannerSettings& settings() const { return settings_; }
  /// Algebraic Riccati solution S_inf and gain K_inf at the planner's constant height.
  const Eigen::Matrix4d& S() const { return S_; }
  const Eigen::Matrix<double, 2, 4>& K() const { return K_; }

 private:
  void initBase(ZmpPlan& plan, const Eigen::VectorXd& times_s, const Eigen::Matrix2Xd& zmp_knots_m,
                const Eigen::Vector4d& x0) const;
  double com_height_m_;
  ZmpPlannerSettings settings_;
  Eigen::Matrix4d S_;
  Eigen::Matrix<double, 2, 4> K_;
};

}  // namespace locoqp
