#pragma once
/// @file
/// The walking tick: closed-loop walking with the whole-body QP along a walking plan, state in, torques out,
/// with no Python and no heap allocation on the tick.
///
/// Per tick at plan time t (s), measured state (q, v) and measured foot contact (left, right):
///   1. plan sample (WalkingPlanTable): the step in flight, the planned contacts, the posture reference
///      q_des, v_des, a_des (Hermite interpolation of the IK table), the toe-off side;
///   2. SupportTracker::update: a foot enters the QP only when the effective plan (with early touch-downs) and
///      the measured contact agree; with point forces, a landing foot's contact counts only once enough of
///      its points carry (the landing gate, WalkingControllerParams::landing_min_points);
///   3. toe-off: while the heel of a trailing foot is up only its toe points (the contact points within 1 mm of
///      the foremost, along the foot frame's x) carry force: WholeBodyController::setContactPointMask;
///      with the measured normal force of each contact point (stepWithPoints), only the points that carry the
///      foot (SupportTracker::updatePoints) among those: a foot rolling on an edge is not pushed through it;
///   4. a free foot (not in the QP) with a SwingFootTask follows, in order of precedence,
///        - its swing trajectory, when it is the swinging foot and its mode is Swing, Lifting or EarlyTouchdown;
///        - its planned touch-down pose lowered at late_descend_speed_mps (down to late_max_depth_m below it),
///          when LateTouchdown or LostContact, counted from the first tick it was free so;
///        - otherwise its planned pose at rest;
///   5. WholeBodyController::step(max(t, ZMP plan start), q, v, active contacts, ZMP plan, q_des, v_des, a_des);
///   6. the COM-offset estimate (ComOffsetEstimator) from this tick's angular momentum and the QP's planned rate,
///      keyed by the active contact set, in the heading frame of the base (yaw of the base quaternion):
///      WholeBodyController::setComOffset for the next tick.
/// The tick's outputs: tau() (na, always within the torque limits) and the WalkingTickReport, whose
/// torque_excess_Nm is the QP's own torque excess over its limits BEFORE the saturation (a tick with more than
/// params.torque_limit_tolerance_Nm falls back to safe torques, and says so).
///
/// Feet: contact bodies 0 and 1 of the model are the left and the right foot (side 0, 1).
///
/// Re-planning: setPlan() hands the controller a new table (built beforehand, off the tick). It restarts the
/// support tracker and the QP's warm start and logs a Replan event at the new plan's start; the COM-offset
/// estimate, the toe-off masks and a late foot's descent carry over. setPlan does not allocate.
///
/// Push recovery by stepping (optional, setRecoveryPlanner): after step 6, on this tick's kinematics, the
/// RecoveryPlanner's trigger (the capture point no longer holdable, recovery_planner.hpp); when it fires, the
/// recovery plan is built in C++ (footsteps, ZMP reference and TVLQR, swing, posture) and handed over with setPlan
/// for the next tick (a Replan event). While a recovery step is in flight, each tick checks whether any step within
/// the limits still captures the DCM. A fall is predicted on a tick when the capture point has been beyond every
/// reachable step (and beyond the support, or with a recovery step in flight) for the last
/// RecoveryPlannerParams::fall_prediction_hold_s (WalkingTickReport::fall_predicted; fallPredictedAt() is the
/// first such time, NaN if never).
/// The re-plan allocates (once per recovery event, see recovery_planner.hpp); the check does not.
///
/// Events (support events, toe-off begins / ends, re-plans) go to a ring of kEventCapacity entries (the oldest
/// are overwritten; numEvents() counts all).
///
/// Real time: all buffers are sized at construction; step() and setPlan() do not allocate (checked by
/// tests/test_control_allocation.py with glibc's mtrace over whole walks), except when the solver's ProxQP
/// fallback runs. See docs/realtime.md.

#include <Eigen/Core>

#include <array>
#include <chrono>
#include <cstdint>
#include <limits>
#include <memory>
#include <vector>

#include "locoqp/control/com_offset_estimator.hpp"
#include "locoqp/control/recovery_planner.hpp"
#include "locoqp/control/support_tracker.hpp"
#include "locoqp/control/walking_plan_table.hpp"
#include "locoqp/control/whole_body_controller.hpp"

namespace locoqp {

struct WalkingControllerParams {
  double early_touchdown_phase = 0.5;  ///< swing phase after which measured contact is a touch-down, in (0, 1]
  double late_descend_speed_mps = 0.1;  ///< descent of a late foot below its planned pose (m/s, >= 0)
  double late_max_depth_m = 0.05;       ///< at most this far below it (m, >= 0)
  bool estimate_com_offset = true;      ///< run the ComOffsetEstimator (else d stays as set on the QP)
  double com_offset_weight_N = 0.0;     ///< M g of the estimator (N); <= 0: the model's mass times |g|
  double com_offset_time_constant_s = 1.0;
  double com_offset_max_m = 0.1;
  /// Landing on uneven ground (stepWithPoints only): a landing foot enters the QP once at least
  /// landing_min_points of its contact points carry it (SupportTracker::updatePoints), or landing_max_wait_s
  /// after its planned touch-down, whichever comes first; until then it is free (its swing trajectory, then the
  /// late foot's descent) and the sole keeps turning to its planned orientation. 0: as soon as its net force
  /// says contact. A foot frozen in the QP on one or two corners (the contact holds its pose) carried the
  /// robot on an edge and tipped it over on rough ground.
  int landing_min_points = 3;
  double landing_max_wait_s = 0.1;  ///< (s, >= 0)
  /// With point forces: a landed foot stays a contact (in the QP when the plan says stance) while any of its
  /// points carries (ContactPointFilter's hysteresis), also when its net force dips below the contact
  /// threshold: a foot rocking on a corner as the weight comes onto it was dropped, sent back up to its planned
  /// pose, and never loaded. false: the net force alone decides.
  bool hold_contact_on_points = true;
  /// With point forces: give force only to the points that carry a foot (a rolling foot kept on its edge);
  /// false: to all its points (the landing gate above still applies).
  bool mask_carrying_points = true;
  /// Throws std::invalid_argument naming the first field out of range.
  void validate() const;
};

enum class WalkingEventKind : std::uint8_t {
  EarlyTouchdown, LateTouchdown, TouchdownAfterLate, LostContact, ToeOffBegins, ToeOffEnds, Replan
};
/// "early_touchdown", "late_touchdown", "touchdown_after_late", "lost_contact", "toe_off_begins", "toe_off_ends",
/// "replan".
const char* toString(WalkingEventKind kind);

struct WalkingEvent {
  double t_s = 0.0;
  WalkingEventKind kind = WalkingEventKind::Replan;
  int side = -1;  ///< 0 left, 1 right, -1 none (re-plan)
};

/// What one walking tick did (times in s, steady clock).
struct WalkingTickReport {
  double t_s = 0.0;
  int step = -1;            ///< index of the step in flight, -1 in double support
  int swing_side = -1;      ///< the planned swinging side, -1 none
  int toe_off_side = -1;    ///< the side whose heel is up, -1 none
  std::uint32_t planned_mask = 0, measured_mask = 0, active_mask = 0;  ///< bit side
  std::array<std::uint32_t, 2> point_masks{0u, 0u};  ///< contact points given force in the QP (bit j: point j)
  std::uint32_t rolling_mask = 0;  ///< bit side: a foot carrying on part of its points (stepWithPoints)
  std::array<FootMode, 2> modes{FootMode::Stance, FootMode::Stance};
  int num_events = 0;  ///< events this tick (the last num_events of the ring)
  /// The QP torque's largest excess over [tau_min, tau_max] before saturation (N m; 0 when within, and on a
  /// tick whose QP was not solved). The commanded tau() never leaves the limits.
  double torque_excess_Nm = 0.0;
  /// Push recovery (with a RecoveryPlanner): the measured capture point xi = c + c_dot / omega (m, W; NaN
  /// without), whether this tick re-planned a recovery step, and whether a fall is predicted (the DCM is
  /// beyond every reachable step).
  Eigen::Vector2d capture_point_W = Eigen::Vector2d::Constant(std::numeric_limits<double>::quiet_NaN());
  bool replanned = false;
  bool fall_predicted = false;
  double time_replan_s = 0.0;  ///< the recovery check and re-plan of this tick (s)
  double time_plan_s = 0.0;   ///< plan sample, support tracker, masks and swing targets
  double time_total_s = 0.0;  ///< the whole tick, state in to torques out
};

class WalkingController {
 public:
  static constexpr int kEventCapacity = 4096;

  /// Walks with `wbc` (not owned: it must outlive this controller; its swing-foot tasks, weights and gains are
  /// the caller's). Throws std::invalid_argument if params are out of range or the model has fewer than two
  /// contact bodies.
  WalkingController(WholeBodyController& wbc, const WalkingControllerParams& params);

  /// Follow `plan` from now on (see the file comment). Throws std::invalid_argument if it is empty or does not
  /// fit the model. No allocation.
  void setPlan(std::shared_ptr<const WalkingPlanTable> plan);
  bool hasPlan() const { return plan_ != nullptr; }
  std::shared_ptr<const WalkingPlanTable> planPtr() const { return plan_; }
  const WalkingPlanTable& plan() const;

  /// One tick with the measured contact of the feet (see the file comment). Throws std::invalid_argument
  /// without a plan or for bad q, v (the whole-body controller's checks).
  const WalkingTickReport& step(double t_s, const Eigen::Ref<const Eigen::VectorXd>& q,
                                const Eigen::Ref<const Eigen::VectorXd>& v, bool left_contact, bool right_contact);
  /// Same, with the measured normal force of every contact point: fn_points_N (2 K, N) holds the K >= the
  /// feet's point count values of the left foot's points, then K of the right's (a row-major (2, K) array).
  /// Throws std::invalid_argument if K is too small.
  const WalkingTickReport& stepWithPoints(double t_s, const Eigen::Ref<const Eigen::VectorXd>& q,
                                          const Eigen::Ref<const Eigen::VectorXd>& v, bool left_contact,
                                          bool right_contact, const Eigen::Ref<const Eigen::VectorXd>& fn_points_N);
  /// Same, with the planned contacts taken as measured (open-loop support).
  const WalkingTickReport& stepOpenLoop(double t_s, const Eigen::Ref<const Eigen::VectorXd>& q,
                                        const Eigen::Ref<const Eigen::VectorXd>& v);

  /// Step to recover from pushes with `planner` (not null; shared: the caller may read its last decision), or
  /// stop doing so (nullptr). Throws std::invalid_argument if the planner's model does not fit.
  void setRecoveryPlanner(std::shared_ptr<RecoveryPlanner> planner);
  const RecoveryPlanner* recoveryPlanner() const { return recovery_.get(); }
  /// The plan now followed was made by the recovery planner (not handed over by setPlan).
  bool planIsRecovery() const { return plan_is_recovery_; }
  int recoveries() const { return recoveries_; }
  /// First plan time (s) at which a fall was predicted; NaN if never.
  double fallPredictedAt() const { return fall_predicted_at_s_; }

  /// Forget the QP's warm start and restart the support tracker (the COM-offset estimate is kept).
  void reset();

  const Eigen::VectorXd& tau() const { return wbc_.tau(); }
  const WalkingTickReport& report() const { return report_; }
  const WholeBodyController& wholeBody() const { return wbc_; }
  const SupportTracker& supportTracker() const { return tracker_; }
  SupportTracker& supportTracker() { return tracker_; }  ///< e.g. setPointFilterParams
  ComOffsetEstimator& comOffsetEstimator() { return estimator_; }
  const WalkingControllerParams& params() const { return params_; }
  /// The posture reference of the last tick (nq, nv, nv; the swing legs' entries before the swing task).
  const Eigen::VectorXd& q_des() const { return q_des_; }
  const Eigen::VectorXd& v_des() const { return v_des_; }
  const Eigen::VectorXd& a_des() const { return a_des_; }
  int replans() const { return replans_; }

  /// Number of events since construction; event(i) for numEvents() - kEventCapacity <= i < numEvents().
  long numEvents() const { return num_events_; }
  const WalkingEvent& event(long i) const;

  /// The plan's references at t for logs: nominal COM (m, W; x-y from the ZMP plan, z the COM height
  /// reference), ZMP reference (x-y, z = support plane height), returns the planned contact mask. No allocation.
  std::uint32_t references(double t_s, Eigen::Ref<Eigen::Vector3d> com_W, Eigen::Ref<Eigen::Vector3d> zmp_W);

 private:
  using Clock = std::chrono::steady_clock;
  const WalkingTickReport& tick(double t_s, const Eigen::Ref<const Eigen::VectorXd>& q,
                                const Eigen::Ref<const Eigen::VectorXd>& v, int measured_mask,
                                const double* fn_points_N = nullptr, int points_stride = 0);
  void freeFootTarget(int side, FootMode mode, int step, double t_s);
  /// The measured contact mask with the landing gate (WalkingControllerParams::landing_min_points) and the
  /// contact hold (hold_contact_on_points) applied, from this tick's point filters; updates landed_.
  std::uint32_t gateLanding(double t_s, std::uint32_t measured);
  void pushEvent(double t_s, WalkingEventKind kind, int side);
  void recover(double t_s);
  void handOver(std::shared_ptr<const WalkingPlanTable> plan);

  WholeBodyController& wbc_;
  WalkingControllerParams params_;
  std::shared_ptr<const WalkingPlanTable> plan_;
  SupportTracker tracker_;
  ComOffsetEstimator estimator_;
  std::array<std::uint32_t, 2> full_points_{}, toe_points_{};
  std::array<bool, 2> toe_off_{false, false};
  std::array<double, 2> free_since_{};
  std::array<bool, 2> landed_{true, true};  // the foot's last landing passed the landing gate (params)
  std::array<double, 2> landing_td_s_{};    // planned touch-down of the foot's last step (s)
  Eigen::VectorXd q_des_, v_des_, a_des_, dx_;
  SwingFootReference ref_;
  ZmpPlanSample sample_;
  WalkingTickReport report_;
  std::vector<WalkingEvent> events_;
  long num_events_ = 0;
  int replans_ = 0;
  std::shared_ptr<RecoveryPlanner> recovery_;
  bool plan_is_recovery_ = false;
  int recoveries_ = 0;
  double fall_predicted_at_s_ = std::numeric_limits<double>::quiet_NaN();
  double hopeless_since_s_ = std::numeric_limits<double>::quiet_NaN();
};

}  // namespace locoqp
