#pragma once
/// @file
/// Push recovery by stepping, on the walking tick: the trigger (is the capture point still holdable?) and the
/// re-plan (a WalkingPlanTable with the recovery step, built in C++ from the measured state, no Python).
///
/// Trigger (check), at plan time t, from the measured COM c, c_dot (RobotDynamics) and the LIP DCM
/// xi = c + c_dot / omega (capture_point_stepper.hpp):
///   - in double support with no step left in the plan (standing, or the end of a walk): xi outside the convex
///     hull of the measured contact points of both feet shrunk by margin_m (the ankle and hip strategies hold
///     what is inside), and either a step within the limits (or a chain of them) captures it or xi is outside the hull itself (a step
///     that cannot capture is not taken while the support may still hold the DCM);
///   - while the plan still has steps (walking): |xi - xi_d| > walking_error_m, xi_d = x_d + x_d_dot / omega of
///     the ZMP plan's nominal COM state (the LQR absorbs smaller errors by moving the ZMP within the support).
///   - while a recovery step is in flight (its own DCM is outside the support by design): the fall prediction
///     takes the step as it will land (landingCaptures: the swing time it has left, t_td - t, not the re-aim's
///     bounds of at least min_remaining_swing_s, which near touch-down grew the predicted DCM by e^{omega 0.2 s}
///     and flagged recovered walks as falls); a fall is predicted when no chain of up to
///     CapturePointStepper::kMaxCaptureSteps steps from it captures, StepDecision::steps_to_capture, in a second
///     recovery step in a row since the stance or the walk last held the DCM: the first such step is often saved by
///     the ankles and hips, which the LIP leaves out, e.g. Talos 60 N s from the left, README), and the step is
///     re-aimed when the DCM predicted at its planned touch-down, xi_td = z_s + (xi - z_s) e^{omega (t_td - t)},
///     is outside the support of the stance sole and the planned foothold while the new choice lies more than
///     reaim_distance_m from it (a push still acting when the step was planned), if at least
///     min_remaining_swing_s of swing is left;
///     (the re-aim chooses the best step from now within [min_remaining_swing_s, t_td - t + 0.1 s], captureFeasible);
///   - the fall prediction of a recovery from a walk after its first step takes the first step's limits when the
///     narrower ones of the steps after it (walking_follow_up_max_step_width_m) capture with no chain;
///   - never within min_replan_interval_s of the last re-plan.
///
/// Step limits: those of params.stepper; a recovery from a walk (the plan had steps that this planner did not make,
/// and the recovery steps that follow it) at most walking_max_step_width_m wide. A wider recovery step leaves a
/// stance the walk cannot go on from: the far leg near its abduction limit unloads before its lift-off during the
/// weight shift of the walk's first step, the DCM overshoots the inner foot and recovery steps cascade (README,
/// walking push grid). The steps after the first one (chosen while the tick stands in the stance a recovery step
/// left) at most walking_follow_up_max_step_width_m wide: the first step from the walk (the swing foot re-aimed, or
/// a step from double support) takes what the DCM needs when the push is largest; the step after it, against what
/// the first one left (the DCM near the stance's edge), stays narrow enough to walk on from, the ankles and hips
/// holding what the narrower step leaves (Talos: the 6 cells of its walking push grid that fell took a 0.6 m
/// second step after a first one that captured, README), while the DCM is at most follow_up_dcm_outside_m beyond
/// the stance's width (across the feet's heading: the limit is on the width). Talos' grid cells: the narrow step
/// recovered with the DCM 1 mm beyond the width (270 deg at phase 0.625), at it (225 / 0.5) and 2 cm within it but
/// outside the support polygon ahead (315 / 0.5, which fell after the wide step); it fell where the wide one
/// recovered with the DCM 1.8 and 3.4 cm beyond (292.5 and 270 deg at phase 0.5).
///
/// Re-plan (replan), from t, with the step chosen by CapturePointStepper::chooseStep (the foot on the side the
/// DCM went to, or the step in flight, placed from the predicted DCM at touch-down, clamped to the step limits):
///   - footsteps: one step of the swing foot (lift-off t + shift, touch-down + T); a step in flight keeps its
///     foot and lift-off and is re-aimed from where the sole is now;
///   - ZMP reference (piecewise linear): the ZMP now -> z_s on the stance sole (StepDecision::zmp_swing_W) over
///     the weight shift, held there until
///     touch-down, then to the midpoint of the two soles over settle_double_support_s, held for hold_s; with
///     touchdown_capture_hold_s (a standing recovery only) first, 20 ms after touch-down, at the DCM predicted at
///     touch-down (inside the new support), held for that long: the DCM at touch-down of a large push lies beyond
///     the midpoint, and a ZMP going straight to the midpoint lets it run on (Atlas stepping back after 110 N s
///     from the front: 0.39 m behind the start at touch-down, a midpoint 0.28 m behind, a second and further steps
///     each landing further behind the DCM until the fall; README, push section);
///   - the TVLQR: ZmpPlanner::plan (closed form at the constant COM height; the ARE solved once, at
///     construction) from the measured COM state x0 = [c; c_dot]; beyond its end the plan balances about the
///     final ZMP, i.e. the robot stands in its new stance;
///   - the swing trajectory (SwingTrajectoryTable): from the sole pose now to the target (yaw of the stance
///     foot, level with it), apex_height_m;
///   - the posture table: one configuration that holds the legs (the hold posture given at construction, its
///     base moved over the new stance midpoint and turned to the stance yaw; with fit_hold_posture, for a standing
///     recovery into a staggered stance, that configuration fitted to the landed soles with its COM over the last
///     ZMP knot, hold_posture.hpp); the swing task and the QP's COM-ZMP Lyapunov cost do the rest.
/// standPlan builds the same kind of table with no step: balance about a ZMP target in the current stance.
///
/// Allocation: check() does not allocate. replan() and standPlan() do (the new table's arrays and the ZMP plan's
/// segments: a few dozen small blocks), once per recovery event, never on an ordinary tick (docs/realtime.md).

#include <Eigen/Core>

#include <array>
#include <memory>
#include <vector>

#include "locoqp/control/hold_posture.hpp"
#include "locoqp/control/robot_dynamics.hpp"
#include "locoqp/control/walking_plan_table.hpp"
#include "locoqp/planning/capture_point_stepper.hpp"
#include "locoqp/planning/zmp_planner.hpp"

namespace locoqp {

struct RecoveryPlannerParams {
  CapturePointStepperParams stepper;
  double walking_error_m = 0.06;         ///< walking trigger: |xi - xi_d| (m, > 0)
  /// A recovery from a walk (and the recovery steps after it, until a plan not made here) steps at most this wide
  /// (m, between the sole centres; 0: stepper.max_step_width_m, else > stepper.min_step_width_m; the smaller of the
  /// two applies): the walk goes on from the stance it leaves, whose far leg must carry its share of the weight
  /// shift and then swing back in (see the file comment)
  double walking_max_step_width_m = 0.0;
  /// The steps of a recovery from a walk after its first one (chosen while the tick stands in the stance a recovery
  /// step left) step at most this wide (m, as walking_max_step_width_m; 0: no narrower than the first; see the
  /// file comment)
  double walking_follow_up_max_step_width_m = 0.0;
  /// that limit applies while the DCM is at most this far outside the lateral extent of both feet's contact points
  /// (m, >= 0; across their mean heading; farther out: the first step's limits, the stance cannot hold what a
  /// narrower step leaves)
  double follow_up_dcm_outside_m = 0.01;
  double settle_double_support_s = 0.3;  ///< ZMP to the new stance midpoint after touch-down (s, > 0)
  double hold_s = 1.0;                   ///< then held there (s, > 0; the plan balances after it)
  double apex_height_m = 0.05;           ///< swing apex above the straight line (m, >= 0)
  double lead_a = 0.1, lead_b = 0.1;     ///< vertical-only fractions at the swing's start and end (sum < 1)
  double min_remaining_swing_s = 0.2;    ///< a step in flight is re-aimed with at least this much swing (s, > 0)
  double min_replan_interval_s = 0.05;   ///< (s, >= 0)
  double reaim_distance_m = 0.02;        ///< re-aim a recovery step in flight only beyond this change (m, >= 0)
  double fall_prediction_hold_s = 0.05;  ///< a fall is predicted once no step captures for this long (s, >= 0)
  /// a standing recovery holds the posture fitted to the stance it lands in (hold_posture.hpp), else q_hold
  bool fit_hold_posture = false;
  /// only for a stance whose soles are at least this far apart along its heading (m, >= 0): sideways the nominal
  /// posture settles the COM over a sole that lands short of its target, the fitted one (to the target) does not
  double fit_hold_min_stagger_m = 0.1;
  /// a standing recovery: from touch-down the ZMP reference at the DCM predicted there (StepDecision::xi_touchdown_W,
  /// its nearest point in the new support shrunk by stepper.margin_m), held this long (s, >= 0; 0: off, the ZMP to the
  /// midpoint at once), then to the midpoint over settle_double_support_s (see the file comment)
  double touchdown_capture_hold_s = 0.0;
  /// only for a step into or out of a stance whose soles are at least this far apart along its heading (m, >= 0):
  /// for a step sideways from side by side the held ZMP cost Atlas pushes it recovered without it; the step that
  /// brings the feet together again after a step back keeps it (README, push section)
  double touchdown_capture_min_stagger_m = 0.0;
  Eigen::Matrix2d Q = Eigen::Matrix2d::Identity();  ///< the ZMP LQR's weights (zmp_planner.hpp)
  Eigen::Matrix2d R = Eigen::Matrix2d::Zero();
  /// Throws std::invalid_argument naming the first field out of range.
  void validate() const;
};

/// What the last check() saw.
struct RecoveryCheck {
  Eigen::Vector2d xi_W = Eigen::Vector2d::Zero();  ///< measured DCM (m)
  double holdable_margin_m = 0.0;  ///< signed distance of xi to the support hull minus margin_m (standing; > 0 ok)
  double walking_error_m = 0.0;    ///< |xi - xi_d| (walking)
  bool standing = true;            ///< the standing rule applied (else the walking one)
  bool from_walk = false;          ///< the limits of a recovery from a walk apply (walking_max_step_width_m)
  bool in_recovery_swing = false;  ///< a recovery step was in flight
  int landing_steps_to_capture = -1;  ///< in a recovery swing: steps_to_capture of the step as it lands
                                      ///< (landingCaptures); -1 otherwise
  bool capturable = true;          ///< a step within the limits, or a chain of them, captures the DCM (when it matters;
                                   ///< in a recovery swing, and standing outside the support after it: also true in
                                   ///< the first recovery step since the stance last held the DCM, see the file comment)
  bool outside_support = false;    ///< standing: xi outside the support hull itself
  bool triggered = false;
};

class RecoveryPlanner {
 public:
  /// model: the controller's model (contact bodies 0, 1: the left and right foot); sole_offset_F: the sole
  /// centre p_FS of each foot in its frame (m); q_hold: the posture held during a recovery (nq). Throws
  /// std::invalid_argument for bad params or sizes.
  RecoveryPlanner(std::shared_ptr<const RobotModel> model, const std::array<Eigen::Vector3d, 2>& sole_offset_F,
                  const Eigen::VectorXd& q_hold, const RecoveryPlannerParams& params);

  /// The trigger at t (see the file comment) on the kinematics of `dyn` (updated at this tick's state).
  /// `plan_is_recovery`: the plan is one this planner made. No allocation.
  const RecoveryCheck& check(double t_s, const WalkingPlanTable& plan, const RobotDynamics& dyn, bool plan_is_recovery);

  /// The best step from t (a step in flight of a plan made by this planner: re-aimed from the sole's position,
  /// the step's remaining time) into lastDecision(). No allocation. Returns lastDecision().steps_to_capture > 0:
  /// that step captures the DCM, or a chain of up to CapturePointStepper::kMaxCaptureSteps steps from it does.
  bool captureFeasible(double t_s, const WalkingPlanTable& plan, const RobotDynamics& dyn);

  /// The fall prediction of a step in flight (index step_in_flight of plan): the step placed from where the swing
  /// sole is now, landing at its planned touch-down (swing time t_td - t, at least 1 ms; the swing sole's speed
  /// limit applies to that time), the DCM predicted over that time about the stance sole, into lastDecision().
  /// Returns lastDecision().steps_to_capture > 0. No allocation.
  bool landingCaptures(double t_s, const WalkingPlanTable& plan, const RobotDynamics& dyn, int step_in_flight);

  /// The recovery plan from t (see the file comment); lastDecision() says which step and whether it captures.
  std::shared_ptr<const WalkingPlanTable> replan(double t_s, const WalkingPlanTable& plan, const RobotDynamics& dyn);

  /// A plan with no step from t: balance about zmp_target_W (m) with the feet where they are now.
  std::shared_ptr<const WalkingPlanTable> standPlan(double t_s, const Eigen::Vector2d& zmp_target_W,
                                                    const RobotDynamics& dyn);

  const RobotModel& model() const { return *model_; }
  std::shared_ptr<const RobotModel> modelPtr() const { return model_; }
  /// The decision of the last call that chose a step (check, captureFeasible, landingCaptures, replan). After a
  /// check() in a recovery swing that did not re-aim (too little swing left, or within min_replan_interval_s): the
  /// re-aim's best step (as captureFeasible), chosen here on first use from the query check() stored (the tick
  /// does not read it: no chooseStep on the tick for a result nobody reads). No allocation.
  const StepDecision& lastDecision() const;
  const RecoveryCheck& lastCheck() const { return check_; }
  const RecoveryPlannerParams& params() const { return params_; }
  CapturePointStepper& stepper() { return stepper_; }
  double omega() const { return stepper_.omega(); }
  double lastReplanTime() const { return last_replan_s_; }

 private:
  void measureFeet(const RobotDynamics& dyn);
  /// remaining_time_only: a step in flight gets exactly the swing time it has left (the fall prediction), else the
  /// bounds [min_remaining_swing_s, rest + 0.1 s] of a re-aim.
  StepQuery& query(double t_s, const WalkingPlanTable& plan, const RobotDynamics& dyn, int step_in_flight,
                   bool remaining_time_only = false);
  std::shared_ptr<const WalkingPlanTable> pack(double t_s, const RobotDynamics& dyn, const Eigen::VectorXd& times,
                                               const Eigen::Matrix2Xd& knots, std::vector<PlannedStep> steps,
                                               const Eigen::Vector2d& stance_mid, double yaw);

  std::shared_ptr<const RobotModel> model_;
  std::array<Eigen::Vector3d, 2> p_FS_;
  Eigen::VectorXd q_hold_;
  RecoveryPlannerParams params_;
  CapturePointStepper stepper_;
  CapturePointStepper walking_stepper_;  // stepper_'s limits, no wider than walking_max_step_width_m
  CapturePointStepper follow_up_stepper_;  // walking_stepper_'s, no wider than walking_follow_up_max_step_width_m
  bool from_walk_ = false;               // the current recovery started from a walk
  bool follow_up_ = false;               // and has taken its first step
  bool follow_up_narrower_ = false;      // follow_up_stepper_'s width is below walking_stepper_'s
  /// A narrow follow-up step (the active stepper) that does not capture: does a step with the first step's limits
  /// (decision_)? The fall prediction takes the widest steps the recovery may take.
  bool firstStepLimitsCapture(const StepQuery& q);
  CapturePointStepper& activeStepper() {
    return !from_walk_ ? stepper_ : follow_up_ ? follow_up_stepper_ : walking_stepper_;
  }
  ZmpPlanner planner_;
  std::array<int, 3> point_begin_{};  // contact points of body 0 and 1 in RobotDynamics::contact_positions
  std::array<Eigen::Vector2d, ConvexPolygon2::kCapacity> pts_{};
  ConvexPolygon2 hull_;
  std::array<Eigen::Vector3d, 2> sole_W_{};
  std::array<Eigen::Matrix3d, 2> R_WF_{};
  StepQuery query_;
  // lastDecision() chooses from query_ with this stepper when set (check()'s deferred re-aim choice); mutable: the
  // choice is made on first read
  mutable CapturePointStepper* deferred_stepper_ = nullptr;
  mutable StepDecision decision_;
  /// decision_ = s.chooseStep(q) (clears a deferred choice)
  const StepDecision& decide(CapturePointStepper& s, const StepQuery& q);
  RecoveryCheck check_;
  ZmpPlanSample sample_;
  double last_replan_s_ = -1e300;
  std::shared_ptr<RobotDynamics> hold_ws_;  // fitHoldPosture's workspace (fit_hold_posture)
  int uncaptured_steps_ = 0;                // recovery steps in flight that neither one nor two steps captured
  double uncaptured_liftoff_s_ = -1e300;    // the lift-off of the last of them (a re-aimed step keeps it)
};

}  // namespace locoqp
