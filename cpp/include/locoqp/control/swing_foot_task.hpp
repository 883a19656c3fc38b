#pragma once
/// @file
/// Task-space PD of a free (swing) foot, turned into joint references of its leg for the whole-body QP.
///
/// A contact body F (a foot frame of the model) carries a point S, the sole centre, at p_FS in F. With
/// J_S = [J_leg J_rest] the 6 x nv Jacobian of S (LOCAL_WORLD_ALIGNED: rows 0-2 the linear velocity of S
/// in W, rows 3-5 the angular velocity of F in W) at the measured (q, v), the task asks for the sole
/// acceleration
///     A_cmd = A_des + sat(Kp e + Kd (V_des - V)),   e = [p_des - p_WS;  log3(R_des R_WF')],  V = J_S v,
/// (sat: the linear part of the PD term scaled down to at most max_linear_acceleration_mps2 in norm)
/// and solves it for the leg's six joints by damped least squares, the other joints following their own
/// posture reference a_des_rest:
///     a_leg = J_leg' (J_leg J_leg' + lambda^2 I)^-1 (A_cmd - J_S_dot v - J_rest a_des_rest),
///     lambda^2 = damping^2 + singular_damping^2 (1 - (sigma_min / singular_value_threshold)^2)   if sigma_min
///                < singular_value_threshold (else damping^2),  sigma_min the smallest singular value of J_leg
/// (damping that grows near a singular leg, after Chiaverini's singularity-robust inverse: a leg stretched to
/// reach down a step has sigma_min ~ 0.01 where a bent one has ~0.12, and with damping 1e-3 alone its gain
/// sigma / (sigma^2 + lambda^2) ~ 100 in the stretched direction turns small errors into torque chatter).
/// J_S_dot v is the classical acceleration of S at q_ddot = 0: a_F + dw_F x r + w_F x (w_F x r),
/// r = R_WF p_FS (the frame quantities come from RobotDynamics::update, no extra kinematics pass).
/// The leg's entries of (q_des, v_des, a_des) are then set to (q, v, a_leg): the posture term of the QP,
/// q_ddot_des = a_des + Kp (q_des (-) q) - Kd (v - v_des), asks exactly q_ddot_leg = a_leg.
///
/// Units: m, rad, s; Kp in 1/s^2, Kd in 1/s, lambda in the units of J (m or 1). No allocation in apply().

#include <Eigen/Core>

#include <limits>
#include <vector>

#include "locoqp/control/robot_dynamics.hpp"
#include "locoqp/control/robot_model.hpp"

namespace locoqp {

/// Gains of a swing-foot task.
struct SwingFootTaskParams {
  double kp = 100.0;       ///< Kp (1/s^2) on the sole position and orientation error
  double kd = 20.0;        ///< Kd (1/s) on the sole twist error
  double damping = 1e-3;   ///< least damping of the damped least-squares leg inverse (> 0, units of J: m or 1)
  /// Extra damping reached at a singular leg (sigma_min = 0); 0: none (constant damping).
  double singular_damping = 0.0;
  /// Below this smallest singular value of J_leg the extra damping sets in (> 0).
  double singular_value_threshold = 0.05;
  /// Bound on the norm of the linear PD part (m/s^2); +inf: no bound.
  double max_linear_acceleration_mps2 = std::numeric_limits<double>::infinity();
  /// The damping lambda of the last apply() (for tests and logs) is SwingFootTask::lastDamping().
  /// Throws std::invalid_argument naming the first field out of range.
  void validate() const;
};

/// Desired motion of the sole point S and frame F, all in W.
struct SwingFootReference {
  Eigen::Vector3d p_WS = Eigen::Vector3d::Zero();   ///< sole centre position (m)
  Eigen::Matrix3d R_WF = Eigen::Matrix3d::Identity();  ///< foot orientation
  Eigen::Vector3d v_WS = Eigen::Vector3d::Zero();   ///< sole centre velocity (m/s)
  Eigen::Vector3d w_WF = Eigen::Vector3d::Zero();   ///< foot angular velocity (rad/s)
  Eigen::Vector3d a_WS = Eigen::Vector3d::Zero();   ///< sole centre acceleration (m/s^2)
  Eigen::Vector3d dw_WF = Eigen::Vector3d::Zero();  ///< foot angular acceleration (rad/s^2)
};

class SwingFootTask {
 public:
  /// body: index of the contact body (foot) of `model`; p_FS_m: the sole centre in F (m);
  /// leg_v_indices: the six indices into v of the leg's joints (actuated, >= 6, distinct).
  /// Throws std::invalid_argument naming the bad argument.
  SwingFootTask(const RobotModel& model, int body, const Eigen::Vector3d& p_FS_m, const std::vector<int>& leg_v_indices,
                const SwingFootTaskParams& params);

  int body() const { return body_; }
  const Eigen::Vector3d& sole_offset_F() const { return p_FS_; }
  const std::vector<int>& leg_v_indices() const { return leg_v_; }
  const SwingFootTaskParams& params() const { return params_; }
  void setParams(const SwingFootTaskParams& params);

  /// Writes the leg's entries of q_des (nq), v_des, a_des (nv) from the task (see the file comment).
  /// dyn must have been updated at (q, v). a_des's other entries are read as a_des_rest.
  void apply(const RobotDynamics& dyn, const Eigen::Ref<const Eigen::VectorXd>& q,
             const Eigen::Ref<const Eigen::VectorXd>& v, const SwingFootReference& ref, Eigen::Ref<Eigen::VectorXd> q_des,
             Eigen::Ref<Eigen::VectorXd> v_des, Eigen::Ref<Eigen::VectorXd> a_des);

  /// The last apply()'s sole Jacobian J_S (6 x nv), sole twist V (6) and J_S_dot v (6), for tests.
  const Eigen::Matrix<double, 6, Eigen::Dynamic>& soleJacobian() const { return J_S_; }
  const Eigen::Matrix<double, 6, 1>& soleTwist() const { return V_; }
  const Eigen::Matrix<double, 6, 1>& soleBiasAcceleration() const { return Jdv_; }
  /// lambda of the last apply() (see the file comment).
  double lastDamping() const { return last_damping_; }

 private:
  int body_ = 0;
  double last_damping_ = 0.0;
  Eigen::Vector3d p_FS_;
  std::vector<int> leg_v_;
  std::vector<int> leg_q_;
  SwingFootTaskParams params_;
  Eigen::Matrix<double, 6, Eigen::Dynamic> J_S_;
  Eigen::Matrix<double, 6, 6> J_leg_;
  Eigen::Matrix<double, 6, 1> V_, Jdv_;
};

}  // namespace locoqp
