#pragma once
/// @file
/// The whole-body QP of Kuindersma, Permenter and Tedrake, "An Efficiently Solvable Quadratic Program
/// for Stabilizing Dynamic Locomotion" (ICRA 2014), section 3 (QP 1), solved every control tick by
/// locoqp's warm-started active-set solver.
///
/// Decision vector (n = nv + 7 Np, Np = all contact points of the model, active or not):
///   z = [q_ddot (nv);  beta (4 per point);  eta (3 per point)]
/// Contact force of point k (N, in W): lambda_k = V_k beta_k, V_k's columns the unit edges
/// (n + mu t_i) / sqrt(1 + mu^2) of the friction pyramid, n = +z of W (flat horizontal ground),
/// t_i = +-x, +-y of W. The pyramid is inscribed in the Coulomb cone |lambda_t| <= mu lambda_n.
///
/// Cost (minimized; x = [c_xy; c_dot_xy] the measured COM state, u = J_com,xy q_ddot + (J_com_dot v)_xy
/// the COM acceleration, both in W; the plan sample gives S, s1, x_bar_origin, y_d, Q, R, z, z_ddot):
///   V(x, u) = y_bar' Q y_bar + u' R u + 2 x_bar' S (A x_bar + B u) + s1' (A x_bar + B u),
///             x_bar = x - x_bar_origin, y_bar = c_xy + D u - y_d, D = -z / (z_ddot + g)
///   + sum_i w_i (q_ddot_des,i - q_ddot_i)^2,
///       q_ddot_des = a_des + Kp (q_des (-) q) - Kd (v - v_des)   ((-): pinocchio::difference)
///   + eps |beta|^2 + w_eta |eta|^2
/// With an estimated offset d = params.com_offset_xy_m of the true COM from the model's (an unmodeled load),
/// c_xy is replaced by c_xy + d in x and y_bar: the true COM follows the plan. (The dynamics rows stay the
/// model's: adding the load's gravity moment d x (m g) to them as a couple on the base made Atlas fall in
/// the payload walk, where the COM shift alone walks it.)
/// As 1/2 z' W z + g' z, W = blkdiag(diag(2 w) + U' (2 Q_u) U,  2 eps I,  2 w_eta I) with U = J_com,xy
/// (2 x nv) and Q_u = D'QD + R: the solver inverts the q_ddot block with a 2x2 system only.
///
/// Active contact points: point j of contact body i is active when bit i of the tick's contact_mask and bit j
/// of contactPointMask(i) are set (by default every point of a body; e.g. the two toe points alone while the
/// heel of a trailing foot lifts and the foot pivots about its toe line, see setContactPointMask).
///
/// Constraints (rows built for the active contact points only):
///   H_f q_ddot + C_f = J_f' V beta                        6 floating-base rows (equalities)
///   J_k q_ddot + J_k_dot v = -alpha J_k v + c_k + eta_k    3 per active point (equalities)
///   tau_min <= H_a q_ddot + C_a - J_a' V beta <= tau_max   2 na rows P z <= f
///   beta >= 0 (active points), beta = 0 (inactive)         bounds
///   |eta| <= eta_max (active), eta = 0 (inactive)          bounds
///   q_ddot_i <= 0 at an upper position limit, >= 0 at a lower one   bounds
/// c_k = w_F x (w_F x r_k) (w_F the angular velocity of the point's body, r_k = p_WP - p_WC from the centroid C
/// of the body's active points) makes the point targets of one body rigid-body consistent: with it the rows
/// ask that the body's twist about C decay at rate alpha (a_C = -alpha v_C, dw/dt = -alpha w). Taken about
/// the active points' centroid, a foot pivoting about the line through its two active toe points gets
/// c_k = 0 for them (points on the axis of a rotation do not accelerate). Without it (the paper's -alpha J v alone) the rows of
/// a rotating foot contradict each other by |w|^2 |r| and the bounded eta cannot absorb that when a foot
/// rolls fast (e.g. 14 rad/s as it slaps down after a push): the QP would be infeasible.
/// The torque is tau = H_a q_ddot + C_a - J_a' V beta (the actuated rows; B = [0; I]).
///
/// Swing feet: a SwingFootTask registered for a contact body (setSwingFootTask) turns a sole reference
/// given for the next tick (setSwingFootReference) into that leg's entries of q_des, v_des, a_des, on the
/// tick's own kinematics, before the QP is built (see swing_foot_task.hpp). The caller's q_des, v_des,
/// a_des are not changed (the controller works on copies).
///
/// Warm start: the solver keeps the previous tick's active set; it is reset when the set of active contact
/// points changes (contact_mask or a contactPointMask).
///
/// Safe fallback: when the QP is not solved to Optimal (or its torque leaves the limits by more than
/// torque_limit_tolerance_Nm), the tick returns
///   - status FallbackLastTorque: the last optimal tau, if one was computed with the same contact set
///     within fallback_hold_ticks ticks;
///   - otherwise status FallbackGravityPd: tau = g_a(q) + diag(H_aa) (Kp_fb e_a - Kd_fb v_a), with
///     e = q_des (-) q, g the generalized gravity (a joint-space PD about q_des with gravity
///     compensation as if the base were fixed: a best effort, not a balance controller);
/// both saturated to [tau_min, tau_max]. TickInfo says so; it is never silent.
///
/// Real time: every buffer is sized at construction for all contact points of the model; step()
/// performs no heap allocation (checked by tests/test_control_allocation.py), except when the
/// solver's ProxQP fallback runs.

#include <Eigen/Core>

#include <chrono>
#include <cstdint>
#include <limits>
#include <memory>
#include <optional>
#include <vector>

#include "locoqp/control/robot_dynamics.hpp"
#include "locoqp/control/robot_model.hpp"
#include "locoqp/control/swing_foot_task.hpp"
#include "locoqp/planning/zmp_plan.hpp"
#include "locoqp/planning/zmp_plan_sample.hpp"
#include "locoqp/solver/block_diagonal_hessian.hpp"
#include "locoqp/solver/qp_solver.hpp"

namespace locoqp {

/// Weights, gains and limits of the whole-body QP. Vectors indexed like v have nv entries, like tau
/// na = nv - 6, like q nq.
/// The robot's weights and gains (posture_weight, kp, kd, force_weight, slack_weight, slack_bound_mps2,
/// contact_velocity_gain, fallback_kp, fallback_kd) have no default here: NaN until the caller sets them, which
/// validate() rejects naming the field. Their one source is the robot config, or derived from the robot when the
/// config leaves them out (Python: locoqp.robots.config.Gains and locoqp.robots.derived.resolve_gains, which
/// locoqp.control.WholeBodyController copies in). The QP's own settings below (tolerances, slip speed) keep their
/// defaults here.
struct WholeBodyControllerParams {
  Eigen::VectorXd posture_weight;  ///< w (nv, > 0): weight of (q_ddot_des - q_ddot)^2 per dof (robot config)
  Eigen::VectorXd kp;              ///< Kp (nv, 1/s^2) (robot config)
  Eigen::VectorXd kd;              ///< Kd (nv, 1/s) (robot config)
  double force_weight = std::numeric_limits<double>::quiet_NaN();  ///< eps on |beta|^2 (N^-2) (robot config)
  double slack_weight = std::numeric_limits<double>::quiet_NaN();  ///< w_eta on |eta|^2 ((m/s^2)^-2) (robot config)
  double slack_bound_mps2 = std::numeric_limits<double>::quiet_NaN();  ///< eta_max (m/s^2) (robot config)
  /// alpha (1/s) of the no-slip rows (robot config)
  double contact_velocity_gain = std::numeric_limits<double>::quiet_NaN();
  double friction_coefficient = 0.7;   ///< mu of the friction pyramid
  /// A contact body in the QP slips when the mean horizontal speed of its active points exceeds this (m/s):
  /// TickInfo::slip_mask (detection only; the no-slip rows already pull such a foot to rest at rate alpha).
  double slip_speed_mps = 0.05;
  /// Estimated offset d of the true centre of mass from the model's, horizontal, in W (m), e.g. of an
  /// unmodeled payload (see locoqp.control.ComOffsetEstimator): the COM-ZMP cost takes c_model,xy + d as the
  /// COM (see the file comment).
  /// Zero by default. Change it on the tick with WholeBodyController::setComOffset (no warm-start reset).
  Eigen::Vector2d com_offset_xy_m = Eigen::Vector2d::Zero();
  Eigen::VectorXd tau_min;         ///< (na, N m or N)
  Eigen::VectorXd tau_max;         ///< (na)
  Eigen::VectorXd q_min;           ///< position limits (nq); -inf: none
  Eigen::VectorXd q_max;           ///< (nq); +inf: none
  /// An Optimal QP whose torque exceeds a limit by more than this is treated as a failure (N m); within it the
  /// torque is saturated (TickInfo::torque_violation_Nm reports the excess). The solver's scaled primal
  /// tolerance (QpSettings::primal_tolerance, 1e-9 times 1 + max(|Az|, |b|, |Pz|, |z|), with |z| up to ~1e4 for
  /// the friction weights) lets a torque row exceed its limit by up to ~1e-5 N m: a tighter check rejects
  /// optimal answers (at 1e-6, 3 ticks of Talos' stairs walk, excess 1.4-2.1e-6 N m).
  double torque_limit_tolerance_Nm = 1e-5;
  double fallback_kp = std::numeric_limits<double>::quiet_NaN();  ///< Kp_fb of the gravity-PD fallback (1/s^2) (robot config)
  double fallback_kd = std::numeric_limits<double>::quiet_NaN();  ///< Kd_fb (1/s) (robot config)
  int fallback_hold_ticks = 50;    ///< how long the last optimal torque may be held
  QpSettings qp;                   ///< solver settings

  /// From the model: torque limits +-effort and position limits from the URDF; posture_weight, kp and kd sized
  /// nv and NaN (the robot config's, to be set by the caller).
  static WholeBodyControllerParams defaults(const RobotModel& model);
  /// Throws std::invalid_argument naming the first field with a wrong size or value.
  void validate(const RobotModel& model) const;
};

enum class ControllerStatus {
  Optimal,             ///< tau from the QP solution
  FallbackLastTorque,  ///< QP failed: the last optimal tau (saturated)
  FallbackGravityPd,   ///< QP failed and no recent optimal tau: gravity compensation + PD (saturated)
};
const char* toString(ControllerStatus status);

/// Diagnostics of one tick (times in seconds, steady clock).
struct TickInfo {
  ControllerStatus status = ControllerStatus::FallbackGravityPd;
  QpStatus qp_status = QpStatus::InvalidInput;
  QpPath qp_path = QpPath::None;
  const char* qp_message = "";
  int qp_iterations = 0;
  int active_inequalities = 0;  ///< torque-limit rows in the final active set
  int active_bounds = 0;        ///< bounds in the final active set (incl. the fixed inactive-point variables)
  double primal_residual = 0.0, dual_residual = 0.0, complementarity = 0.0;
  double objective = 0.0;
  bool active_set_reset = false;   ///< the contact set changed: the warm start was reset
  int num_active_points = 0;
  std::uint32_t contact_mask = 0;
  std::uint64_t point_mask = 0;  ///< active contact points (bit k: point k of the model, over all bodies)
  std::uint32_t swing_mask = 0;  ///< bodies whose swing-foot task set the leg's posture reference this tick
  std::uint32_t slip_mask = 0;   ///< bodies in contact whose active points slide (params.slip_speed_mps)
  double max_slip_speed_mps = 0.0;  ///< the largest mean horizontal speed of a body's active points (m/s, W)
  double torque_violation_Nm = 0.0;  ///< largest limit violation of the QP torque before saturation
  double time_model_update_s = 0.0;
  double time_qp_build_s = 0.0;
  double time_solve_s = 0.0;
  double time_total_s = 0.0;
};

class WholeBodyController {
 public:
  /// Throws std::invalid_argument if params do not fit the model.
  WholeBodyController(std::shared_ptr<const RobotModel> model, const WholeBodyControllerParams& params);
  ~WholeBodyController();

  /// One control tick. q (nq), v (nv): measured state. contact_mask: bit i set = contact body i of the
  /// model is in contact. plan: the ZMP plan at t. q_des (nq), v_des, a_des (nv): posture reference.
  /// Throws std::invalid_argument for wrong sizes, non-finite entries or bits beyond the model's
  /// contact bodies. Returns the tick's diagnostics; tau(), q_ddot(), contact_forces() hold the output.
  const TickInfo& step(double t_s, const Eigen::Ref<const Eigen::VectorXd>& q,
                       const Eigen::Ref<const Eigen::VectorXd>& v, std::uint32_t contact_mask,
                       const ZmpPlanSample& plan, const Eigen::Ref<const Eigen::VectorXd>& q_des,
                       const Eigen::Ref<const Eigen::VectorXd>& v_des, const Eigen::Ref<const Eigen::VectorXd>& a_des);
  /// Same, sampling `plan` at t_s in place (no allocation).
  const TickInfo& step(double t_s, const Eigen::Ref<const Eigen::VectorXd>& q,
                       const Eigen::Ref<const Eigen::VectorXd>& v, std::uint32_t contact_mask,
                       const ZmpPlan& plan, const Eigen::Ref<const Eigen::VectorXd>& q_des,
                       const Eigen::Ref<const Eigen::VectorXd>& v_des, const Eigen::Ref<const Eigen::VectorXd>& a_des);

  /// Forget the warm start (the next tick solves from the equalities only). Pending swing references
  /// are dropped.
  void reset();

  /// Restricts contact body `body` to the points whose bit is set in `point_mask` (bit j: point j of the body,
  /// in the order of RobotModel::contact_body(body).p_FP_m) from the next tick on, while the body is in
  /// contact; the others carry no force (beta = 0) and get no no-slip rows. Throws std::invalid_argument if
  /// `body` is not a contact body index, or `point_mask` is 0 or has bits beyond the body's points. No
  /// allocation. A change resets the warm start at the next tick. reset() keeps the masks.
  void setContactPointMask(int body, std::uint32_t point_mask);
  /// The point mask of `body` (all its points unless setContactPointMask changed it).
  std::uint32_t contactPointMask(int body) const;
  /// Registers (or replaces) the swing-foot task of contact body task.body(). Not for the tick (allocates).
  void setSwingFootTask(const SwingFootTask& task);
  /// Removes the task of `body` (no-op if there is none).
  void removeSwingFootTask(int body);
  bool hasSwingFootTask(int body) const;
  /// The task of `body`; throws std::invalid_argument if it has none.
  const SwingFootTask& swingFootTask(int body) const;
  /// Changes the gains of the task of `body` (validated). No allocation.
  void setSwingFootTaskParams(int body, const SwingFootTaskParams& params);
  /// The next step() applies the task of `body` with this reference (then forgets it). Throws
  /// std::invalid_argument if `body` has no task or the reference has a non-finite entry. No allocation.
  void setSwingFootReference(int body, const SwingFootReference& ref);

  const Eigen::VectorXd& tau() const { return tau_; }        ///< na, within [tau_min, tau_max]
  const Eigen::VectorXd& q_ddot() const { return qdd_; }     ///< nv (zero after a fallback tick)
  const Eigen::Matrix3Xd& contact_forces() const { return lambda_; }  ///< 3 x Np, in W (N); 0 if inactive
  const TickInfo& info() const { return info_; }
  /// Centre of pressure (x, y in W, m) of the vertical components of contact_forces() at the contact points,
  /// i.e. the ZMP of the model's commanded motion, and the total vertical force (N); (0, 0) and 0 after a
  /// fallback tick (no QP forces).
  /// These four are derived on request from the last tick's solution (not computed on the tick).
  Eigen::Vector2d plannedCentreOfPressure() const;
  double plannedNormalForce() const;
  /// The model's COM acceleration of the last QP solution, J_com q_ddot + J_com_dot v (m/s^2, in W);
  /// NaN after a fallback tick.
  Eigen::Vector3d plannedComAcceleration() const;
  /// Rate of the centroidal angular momentum of the last QP solution, A_G[3:6] q_ddot + (A_G_dot v)_ang
  /// (N m, in W); NaN after a fallback tick. Against the measured rate it reveals unmodeled moments
  /// (see locoqp.control.ComOffsetEstimator).
  Eigen::Vector3d plannedAngularMomentumRate() const;
  /// The sample of the ZmpPlan overload of step(): the last tick's, when that tick sampled `plan` at t_s (and no
  /// reset() came since), else nullptr. Lets a caller reuse it (e.g. for the tick's references) instead of sampling
  /// again. No allocation.
  const ZmpPlanSample* lastPlanSample(const ZmpPlan& plan, double t_s) const {
    return sampled_plan_ == &plan && sampled_t_s_ == t_s ? &sample_ : nullptr;
  }
  const RobotModel& model() const { return *model_; }
  const RobotDynamics& dynamics() const { return dyn_; }
  const WholeBodyControllerParams& params() const { return params_; }
  /// Replaces the weights and gains (validated; no structural change). Resets the warm start.
  void setParams(const WholeBodyControllerParams& params);
  /// Sets params().com_offset_xy_m (m, in W) without resetting the warm start; throws std::invalid_argument
  /// if an entry is not finite. No allocation.
  void setComOffset(const Eigen::Vector2d& com_offset_xy_m);

  // ---- the last QP, for tests and oracles (1/2 z'Wz + g'z, A z = b, P z <= f, lb <= z <= ub) -----
  int numVariables() const { return n_; }
  int numEqualities() const { return n_eq_; }
  const BlockDiagonalHessian& qpHessian() const { return W_; }
  Eigen::Map<const Eigen::VectorXd> qpGradient() const { return {g_.data(), n_}; }
  Eigen::Block<const Eigen::MatrixXd> qpEqualityMatrix() const { return A_.topRows(n_eq_); }
  Eigen::VectorBlock<const Eigen::VectorXd> qpEqualityVector() const { return b_.head(n_eq_); }
  /// The torque rows as one-sided rows P z <= f: P = [C 0; -C 0], f = (hi, -lo), from the two-sided rows
  /// lo <= C z <= hi that the solver gets (C over the q_ddot and beta columns). Built on call (allocates).
  Eigen::MatrixXd qpInequalityMatrix() const {
    Eigen::MatrixXd P = Eigen::MatrixXd::Zero(2 * na_, n_);
    P.topLeftCorner(na_, P_.cols()) = P_;
    P.bottomLeftCorner(na_, P_.cols()) = -P_;
    return P;
  }
  Eigen::VectorXd qpInequalityVector() const {
    Eigen::VectorXd f(2 * na_);
    f << f_.head(na_), -f_.tail(na_);
    return f;
  }
  const Eigen::VectorXd& qpLowerBound() const { return lb_; }
  const Eigen::VectorXd& qpUpperBound() const { return ub_; }
  const QpResult& qpResult() const { return solver_.result(); }
  /// Friction-pyramid basis of one point (3 x 4, columns unit vectors, in W).
  const Eigen::Matrix<double, 3, 4>& frictionBasis() const { return V_; }

  /// Test hook for the fallback logic: the next `ticks` ticks discard the QP's answer as if the solver
  /// had failed (qp_message says "failure injected for testing"). Not for production use.
  void injectSolverFailureForTesting(int ticks) { inject_failures_ = ticks; }

 private:
  using Clock = std::chrono::steady_clock;
  const TickInfo& finishStep(Clock::time_point t0, Clock::time_point t1, const ZmpPlanSample& plan,
                             const Eigen::Ref<const Eigen::VectorXd>& q, const Eigen::Ref<const Eigen::VectorXd>& v,
                             const Eigen::Ref<const Eigen::VectorXd>& q_des, const Eigen::Ref<const Eigen::VectorXd>& v_des,
                             const Eigen::Ref<const Eigen::VectorXd>& a_des);
  void checkInputs(const Eigen::Ref<const Eigen::VectorXd>& q, const Eigen::Ref<const Eigen::VectorXd>& v,
                   std::uint32_t contact_mask, const Eigen::Ref<const Eigen::VectorXd>& q_des,
                   const Eigen::Ref<const Eigen::VectorXd>& v_des, const Eigen::Ref<const Eigen::VectorXd>& a_des) const;
  void buildQp(const ZmpPlanSample& plan, const Eigen::Ref<const Eigen::VectorXd>& q,
               const Eigen::Ref<const Eigen::VectorXd>& v, const Eigen::Ref<const Eigen::VectorXd>& q_des,
               const Eigen::Ref<const Eigen::VectorXd>& v_des, const Eigen::Ref<const Eigen::VectorXd>& a_des);
  void fallback(const Eigen::Ref<const Eigen::VectorXd>& q, const Eigen::Ref<const Eigen::VectorXd>& v,
                const Eigen::Ref<const Eigen::VectorXd>& q_des);

  std::shared_ptr<const RobotModel> model_;
  WholeBodyControllerParams params_;
  std::vector<std::optional<SwingFootTask>> swing_tasks_;  // one slot per contact body
  std::vector<SwingFootReference> swing_refs_;
  std::uint32_t swing_pending_ = 0;
  Eigen::VectorXd q_des_w_, v_des_w_, a_des_w_;  // references with the swing legs' entries
  RobotDynamics dyn_;
  QpSolver solver_;
  BlockDiagonalHessian W_;
  int block_qdd_ = 0, block_beta_ = 0, block_eta_ = 0;
  int nq_ = 0, nv_ = 0, na_ = 0, np_ = 0, n_ = 0, n_eq_ = 0;
  Eigen::Matrix<double, 3, 4> V_;
  Eigen::VectorXd g_, b_, f_, lb_, ub_;
  Eigen::MatrixXd A_, P_, G_;  // G = J' V (nv x 4 Np)
  Eigen::VectorXd dq_, qdd_des_, tau_, qdd_, tau_last_good_, grav_;
  Eigen::Matrix3Xd lambda_;
  std::vector<std::uint32_t> point_masks_;  // per contact body: its points that may carry force
  std::uint64_t point_mask_ = 0, last_good_mask_ = 0;  // active points of the model (bit k: point k)
  bool have_mask_ = false;
  bool a_stale_ = true;  // A_ holds rows of another active set: clear it before the next build
  long ticks_since_good_ = -1;  // -1: no optimal tick yet
  int inject_failures_ = 0;
  ZmpPlanSample sample_;
  const ZmpPlan* sampled_plan_ = nullptr;  // the plan and time of sample_ (nullptr: none valid)
  double sampled_t_s_ = 0.0;
  TickInfo info_;
};

}  // namespace locoqp
