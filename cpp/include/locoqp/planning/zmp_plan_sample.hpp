#pragma once
/// @file
/// The ZMP plan at one instant: what the whole-body QP needs from the low-dimensional layer on a tick.
///
/// COM-ZMP model (Kuindersma, Permenter, Tedrake, ICRA 2014, section 2), world frame W, SI units:
///   x = [c_x, c_y, c_dot_x, c_dot_y]   COM position (m) and velocity (m/s), expressed in W
///   u = [c_ddot_x, c_ddot_y]           COM acceleration (m/s^2), expressed in W
///   x_dot = A x + B u,  A = [0 I; 0 0],  B = [0; I]
///   y = C x + D u,      C = [I 0],       D = -z / (z_ddot + g) I     ZMP (m), expressed in W
///
/// The value function is written in shifted coordinates x_bar = x - x_bar_origin, u_bar = u:
///   J*(x_bar, t) = x_bar' S x_bar + x_bar' s1 + s0
/// where x_bar_origin = [y_d(t_f); 0] for a walking plan and [k; 0] for balance about the ZMP target k.
/// The QP's Lyapunov cost is then
///   V = y_bar' Q y_bar + u_bar' R u_bar + 2 x_bar' S (A x_bar + B u_bar) + s1' (A x_bar + B u_bar),
///   y_bar = y - y_d(t).

#include <Eigen/Core>

namespace locoqp {

struct ZmpPlanSample {
  double t_s = 0.0;                            ///< plan time (s)
  Eigen::Matrix4d S = Eigen::Matrix4d::Zero(); ///< quadratic term of J* (symmetric)
  Eigen::Vector4d s1 = Eigen::Vector4d::Zero();///< linear term of J*
  double s0 = 0.0;                             ///< constant term of J*
  Eigen::Matrix<double, 2, 4> K = Eigen::Matrix<double, 2, 4>::Zero(); ///< u_bar = -K x_bar - k_ff
  Eigen::Vector2d k_ff = Eigen::Vector2d::Zero(); ///< feedforward term of the optimal policy (m/s^2)
  Eigen::Vector4d x_bar_origin = Eigen::Vector4d::Zero(); ///< origin of x_bar, in W (m, m/s)
  Eigen::Vector4d x_d = Eigen::Vector4d::Zero(); ///< nominal COM state [c; c_dot] in W (m, m/s)
  Eigen::Vector2d u_d = Eigen::Vector2d::Zero(); ///< nominal COM acceleration in W (m/s^2)
  Eigen::Vector2d y_d = Eigen::Vector2d::Zero(); ///< ZMP reference in W (m)
  Eigen::Matrix2d Q = Eigen::Matrix2d::Identity(); ///< ZMP tracking weight (1/m^2)
  Eigen::Matrix2d R = Eigen::Matrix2d::Zero();     ///< input weight
  double com_height_m = 1.0;       ///< COM height z above the ZMP plane (m)
  double com_height_ddot_mps2 = 0; ///< z_ddot (m/s^2); D = -z / (z_ddot + g)
};

}  // namespace locoqp
