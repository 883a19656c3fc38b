#pragma once
/// @file
/// The posture a recovery holds, fitted to the stance it lands in.
///
/// A recovery step leaves the feet staggered (a step back, a wide step sideways); the nominal hold configuration
/// q_ref (its joints those of the feet side by side, its base over the stance midpoint) does not fit that stance:
/// its posture task then pulls the COM away from the balance target, and the stance settles with the COM several
/// centimetres off it (Atlas, 75 N s from the front: 4.2 cm, and the push counted as not recovered).
/// fitHoldPosture finds the configuration q near q_ref whose soles are at their planned poses and whose COM is
/// over the balance target c* (x, y in W), by damped Gauss-Newton steps (a Levenberg-Marquardt pull towards q_ref):
///   e(q)  = [p*_S,i - p_S,i(q); log(R*_i R_i(q)^T); c* - c_xy(q)]       (i = left, right sole; m, rad, m)
///   J(q)  = [J_S,i; J_R,i; J_c,xy],   J_S = J_F,v - [R_WF p_FS]x J_F,w  (the sole point's translational rows)
///   dq    = argmin ||J dq - e||^2 + lambda^2 ||dq - (q_ref (-) q)||^2 = (J^T J + lambda^2 I)^-1 (J^T e + lambda^2 d)
///   q     <- q (+) dq, the joints then clamped to their position limits,
/// until |e| <= tolerance_m or after max_iterations. The pull lambda^2 (q_ref (-) q) keeps the base height, the
/// trunk and the arms at q_ref (they are in the null space of the feet and COM rows).
/// (Nakamura, Hanafusa, "Inverse kinematic solutions with singularity robustness for robot manipulator control",
/// J. Dyn. Sys. Meas. Control 1986: the damped least squares step.)

#include <Eigen/Core>

#include <array>

#include "locoqp/control/robot_dynamics.hpp"
#include "locoqp/control/walking_plan_table.hpp"

namespace locoqp {

struct HoldPostureFit {
  int iterations = 0;
  double residual = 0.0;  ///< |e| at the end (m and rad mixed, see the file comment)
};

struct HoldPostureSettings {
  int max_iterations = 12;
  double tolerance_m = 1e-4;
  double damping = 0.05;  ///< lambda (1)
};

/// Fit q_out (nq) from q_ref (see the file comment) with the workspace `ws` (its model the controller's; its
/// state is overwritten). soles: the target pose of each sole (centre p_WS, frame R_WF; 0 left, 1 right); p_FS:
/// each sole centre in its contact body frame; com_xy_W: the COM target (m). Allocates (an event, not the tick).
HoldPostureFit fitHoldPosture(RobotDynamics& ws, const std::array<Eigen::Vector3d, 2>& p_FS,
                              const std::array<PlannedFootPose, 2>& soles, const Eigen::Vector2d& com_xy_W,
                              const Eigen::VectorXd& q_ref, Eigen::VectorXd& q_out,
                              const HoldPostureSettings& settings = HoldPostureSettings{});

}  // namespace locoqp
