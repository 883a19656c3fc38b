#pragma once
/// @file
/// The per-tick sample table of a walking plan: everything the walking tick reads from the plan, copied
/// once from a built plan (Python's locoqp.planning.WalkingPlan, see WalkingPlan.tick_table) into plain
/// C++ arrays, so that sampling it on the tick needs no Python and no allocation.
///
/// Contents (world frame W, SI units, Pinocchio's conventions for q, v):
///   - the posture table q_i (nq), v_i, a_i (nv) on the grid t_i = t_start_s + i dt_s, i = 0..N-1, and the
///     tangent differences dq_i = q_{i+1} (-) q_i (pinocchio::difference);
///   - the footsteps: side (0 left, 1 right; the contact bodies 0 and 1 of the controller's model), lift-off
///     and touch-down times, and the swing trajectory of each step (see SwingTrajectoryTable);
///   - the planned contact pose of each foot after k touch-downs, k = 0..num_steps (the sole centre p_WS and
///     R_WF, FootstepPlan.foot_pose_at);
///   - the toe-off windows [t_begin, t_end) of a trailing foot (locoqp.planning.toe_off);
///   - the ZMP plan (the LQR terms, sampled by the whole-body controller), the COM height reference
///     z_c(t) = com_z0_m + sum_k dz_k s((t - a_k) / (b_k - a_k)) and the support-plane height (piecewise
///     linear over support_t_s, support_z_m), for the logs' references.
///
/// Sampling (what WalkingPlan.sample computes in Python, the same arithmetic):
///   posture: x = (t - t_start) / dt, i = floor(x), s = x - i (held at the ends),
///     q_des = q_i (+) [h h10(s) v_i + h01(s) dq_i + h h11(s) v_{i+1}]   (cubic Hermite in the tangent space at q_i,
///       h = dt, h10 = s^3 - 2 s^2 + s, h01 = -2 s^3 + 3 s^2, h11 = s^3 - s^2, (+) = pinocchio::integrate),
///     v_des, a_des linear in s;
///   step in flight: the step i with t_liftoff,i <= t < t_touchdown,i (bisection; the steps are ordered);
///   swing: see SwingTrajectoryTable.
/// Nothing here allocates after construction.

#include <Eigen/Core>

#include <array>
#include <memory>
#include <vector>

#include "locoqp/control/robot_dynamics.hpp"
#include "locoqp/control/swing_foot_task.hpp"
#include "locoqp/planning/zmp_plan.hpp"

namespace locoqp {

/// The sole trajectory of one step (locoqp.planning.swing.SwingTrajectory): with tau = (t - t0) / T clipped to
/// [0, 1], s the minimum-jerk polynomial 10 tau^3 - 15 tau^4 + 6 tau^5, b = 64 tau^3 (1 - tau)^3 the bump and
/// sigma(tau) = s((tau - lead_a) / (1 - lead_a - lead_b)) (clipped) the horizontal progress:
///   p_xy = p0_xy + sigma dp_xy,  p_z = p0_z + s dp_z + apex_height_m b,
///   R_WF = R0 exp(sigma [w_rel]x) (Rodrigues with the precomputed R0 K, R0 K^2, K = [w_rel]x),
///   w_WF = sigma_dot w_W, dw_WF = sigma_ddot w_W (w_W = R0 w_rel); velocities zero outside (0, 1).
struct SwingTrajectoryTable {
  double t0_s = 0.0, duration_s = 1.0;
  Eigen::Vector3d p0_W = Eigen::Vector3d::Zero(), dp_W = Eigen::Vector3d::Zero();
  Eigen::Matrix3d R0_WF = Eigen::Matrix3d::Identity();
  Eigen::Matrix3d R0K = Eigen::Matrix3d::Zero(), R0KK = Eigen::Matrix3d::Zero();
  Eigen::Vector3d w_rel = Eigen::Vector3d::Zero(), w_W = Eigen::Vector3d::Zero();
  double angle_rad = 0.0;  ///< |w_rel|
  double apex_height_m = 0.0, lead_a = 0.0, lead_b = 0.0;

  /// The sole target at t (s) into `out` (p_WS, R_WF, v, w, a, dw in W).
  void sample(double t_s, SwingFootReference& out) const;
};

/// One footstep: the foot `side` lifts off at t_liftoff_s and touches down at t_touchdown_s.
struct PlannedStep {
  int side = 0;  ///< 0 left, 1 right
  double t_liftoff_s = 0.0, t_touchdown_s = 0.0;
  SwingTrajectoryTable swing;
};

/// A planned contact pose of a foot: the sole centre p_WS (m) and R_WF.
struct PlannedFootPose {
  Eigen::Vector3d p_WS = Eigen::Vector3d::Zero();
  Eigen::Matrix3d R_WF = Eigen::Matrix3d::Identity();
};

/// The heel of foot `side` is up (pivoting about its toe line) for t_begin_s <= t < t_end_s.
struct ToeOffWindow {
  int side = 0;
  double t_begin_s = 0.0, t_end_s = 0.0;
};

/// A minimum-jerk change dz_m of the COM height reference over [t_from_s, t_to_s].
struct ComHeightBlend {
  double t_from_s = 0.0, t_to_s = 1.0, dz_m = 0.0;
};

class WalkingPlanTable {
 public:
  /// Fields as in the file comment; tables are one row per grid point (N x nq, N x nv, N x nv, (N-1) x nv).
  /// stance_poses[side] has num_steps + 1 entries. Throws std::invalid_argument naming the first bad field
  /// (sizes, non-finite entries, dt_s <= 0, steps out of order or overlapping, a side not 0 or 1, an empty
  /// ZMP plan pointer).
  WalkingPlanTable(double t_start_s, double dt_s, const Eigen::MatrixXd& q_table, const Eigen::MatrixXd& v_table,
                   const Eigen::MatrixXd& a_table, const Eigen::MatrixXd& dq_table, std::vector<PlannedStep> steps,
                   std::array<std::vector<PlannedFootPose>, 2> stance_poses, std::vector<ToeOffWindow> toe_offs,
                   std::shared_ptr<const ZmpPlan> zmp_plan, double com_z0_m, std::vector<ComHeightBlend> com_blends,
                   std::vector<double> support_t_s, std::vector<double> support_z_m);

  /// The table from packed rows, the layout of WalkingPlan.tick_table_arrays (Python) and of a walk bundle
  /// (cpp/examples): steps (n x 3) [side, t_liftoff_s, t_touchdown_s]; swings (n x 45) [t0, T, p0 (3), dp (3),
  /// R0 (9, row-major), R0 K (9), R0 K^2 (9), w_rel (3), w_W (3), |w_rel|, apex height, lead_a, lead_b];
  /// stance_left, stance_right ((n+1) x 12) [p_WS (3), R_WF (9, row-major)] after k touch-downs; toe_offs (m x 3)
  /// [side, t_begin_s, t_end_s]; com_blends (k x 3) [t_from_s, t_to_s, dz_m]. Throws std::invalid_argument
  /// naming a table of the wrong shape (and see the constructor).
  static std::shared_ptr<WalkingPlanTable> fromPacked(
      double t_start_s, double dt_s, const Eigen::MatrixXd& q_table, const Eigen::MatrixXd& v_table,
      const Eigen::MatrixXd& a_table, const Eigen::MatrixXd& dq_table, const Eigen::MatrixXd& steps,
      const Eigen::MatrixXd& swings, const Eigen::MatrixXd& stance_left, const Eigen::MatrixXd& stance_right,
      const Eigen::MatrixXd& toe_offs, std::shared_ptr<const ZmpPlan> zmp_plan, double com_z0_m,
      const Eigen::MatrixXd& com_blends, const Eigen::VectorXd& support_t_s, const Eigen::VectorXd& support_z_m);

  int nq() const { return static_cast<int>(q_.rows()); }
  int nv() const { return static_cast<int>(v_.rows()); }
  int numGridPoints() const { return static_cast<int>(q_.cols()); }
  double startTime() const { return t_start_s_; }
  double endTime() const { return t_start_s_ + dt_s_ * (numGridPoints() - 1); }
  double dt() const { return dt_s_; }
  const std::vector<PlannedStep>& steps() const { return steps_; }
  const ZmpPlan& zmpPlan() const { return *zmp_plan_; }

  /// Index of the step whose swing contains t (t_liftoff <= t < t_touchdown), or -1.
  int stepInFlight(double t_s) const;
  /// The planned pose of foot `side` at t: its pose after the touch-downs at or before t.
  const PlannedFootPose& footPose(int side, double t_s) const;
  /// The side whose heel is up at t (only in double support, i.e. no step in flight), or -1.
  int toeOffSide(double t_s) const;
  /// The posture reference at t (see the file comment) into q_des (nq), v_des, a_des (nv). dyn: any workspace
  /// of the same model (for pinocchio::integrate). dx: scratch of nv entries.
  void samplePosture(const RobotDynamics& dyn, double t_s, Eigen::Ref<Eigen::VectorXd> q_des,
                     Eigen::Ref<Eigen::VectorXd> v_des, Eigen::Ref<Eigen::VectorXd> a_des,
                     Eigen::Ref<Eigen::VectorXd> dx) const;
  /// COM height reference z_c(t) (m) and the support-plane height z_s(t) (m).
  double comHeight(double t_s) const;
  double supportHeight(double t_s) const;

 private:
  double t_start_s_, dt_s_;
  Eigen::MatrixXd q_, v_, a_, dq_;  // columns = grid points
  std::vector<PlannedStep> steps_;
  std::vector<double> liftoff_s_, touchdown_s_;
  std::array<std::vector<PlannedFootPose>, 2> stance_;
  std::vector<ToeOffWindow> toe_offs_;
  std::shared_ptr<const ZmpPlan> zmp_plan_;
  double com_z0_m_;
  std::vector<ComHeightBlend> com_blends_;
  std::vector<double> support_t_s_, support_z_m_;
};

}  // namespace locoqp
