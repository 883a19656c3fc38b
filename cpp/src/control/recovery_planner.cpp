#include "locoqp/control/recovery_planner.hpp"

#include <Eigen/Geometry>

#include <algorithm>
#include <cmath>
#include <limits>
#include <sstream>
#include <stdexcept>

namespace locoqp {

namespace {

// the shortest swing time a landing is predicted with (s): a step at or past its planned touch-down lands now
constexpr double kMinLandingTimeS = 1e-3;
// touchdown_capture_hold_s: the ZMP reference goes from the stance sole to the captured DCM over this (s)
constexpr double kTouchdownCaptureRampS = 0.02;

void require(const char* name, double value, bool ok) {
  if (!ok) {
    std::ostringstream msg;
    msg << "RecoveryPlannerParams." << name << " is out of range: " << value;
    throw std::invalid_argument(msg.str());
  }
}

double yawOf(const Eigen::Matrix3d& R) { return std::atan2(R(1, 0), R(0, 0)); }

Eigen::Matrix3d yawRotation(double yaw) { return Eigen::AngleAxisd(yaw, Eigen::Vector3d::UnitZ()).toRotationMatrix(); }

Eigen::Matrix3d skew(const Eigen::Vector3d& w) {
  Eigen::Matrix3d K;
  K << 0.0, -w.z(), w.y(), w.z(), 0.0, -w.x(), -w.y(), w.x(), 0.0;
  return K;
}

// how far x lies beyond the lateral extent of points p[0..n) (m, > 0 outside), across the mean heading of the feet
// R0, R1 (their x axes): the width a step limits
double lateralOutside(const Eigen::Vector2d& x, const Eigen::Vector2d* p, int n, const Eigen::Matrix3d& R0,
                      const Eigen::Matrix3d& R1) {
  const Eigen::Vector2d heading = (R0.col(0) + R1.col(0)).head<2>();
  const Eigen::Vector2d across = Eigen::Vector2d(-heading.y(), heading.x()).normalized();
  double lo = std::numeric_limits<double>::infinity(), hi = -lo;
  for (int k = 0; k < n; ++k) {
    const double s = across.dot(p[k]);
    lo = std::min(lo, s);
    hi = std::max(hi, s);
  }
  const double s = across.dot(x);
  return std::max(s - hi, lo - s);
}

// the stepper of a recovery from a walk: the params' limits, no wider than walking_max_step_width_m (and, for its
// steps after the first, walking_follow_up_max_step_width_m)
CapturePointStepperParams walkingStepperParams(const RecoveryPlannerParams& p, bool follow_up) {
  CapturePointStepperParams s = p.stepper;
  for (const double w : {p.walking_max_step_width_m, follow_up ? p.walking_follow_up_max_step_width_m : 0.0})
    if (w > 0.0) s.max_step_width_m = std::min(s.max_step_width_m, w);
  return s;
}

ZmpPlannerSettings plannerSettings(const RecoveryPlannerParams& p) {
  p.validate();
  ZmpPlannerSettings s;
  s.Q = p.Q;
  s.R = p.R;
  s.gravity_mps2 = p.stepper.gravity_mps2;
  return s;
}

}  // namespace

void RecoveryPlannerParams::validate() const {
  stepper.validate();
  require("walking_error_m", walking_error_m, std::isfinite(walking_error_m) && walking_error_m > 0.0);
  require("walking_max_step_width_m", walking_max_step_width_m,
          std::isfinite(walking_max_step_width_m) &&
              (walking_max_step_width_m == 0.0 || walking_max_step_width_m > stepper.min_step_width_m));
  require("walking_follow_up_max_step_width_m", walking_follow_up_max_step_width_m,
          std::isfinite(walking_follow_up_max_step_width_m) &&
              (walking_follow_up_max_step_width_m == 0.0 || walking_follow_up_max_step_width_m > stepper.min_step_width_m));
  require("follow_up_dcm_outside_m", follow_up_dcm_outside_m,
          std::isfinite(follow_up_dcm_outside_m) && follow_up_dcm_outside_m >= 0.0);
  require("settle_double_support_s", settle_double_support_s,
          std::isfinite(settle_double_support_s) && settle_double_support_s > 0.0);
  require("hold_s", hold_s, std::isfinite(hold_s) && hold_s > 0.0);
  require("apex_height_m", apex_height_m, std::isfinite(apex_height_m) && apex_height_m >= 0.0);
  require("lead_a", lead_a, std::isfinite(lead_a) && lead_a >= 0.0);
  require("lead_b", lead_b, std::isfinite(lead_b) && lead_b >= 0.0 && lead_a + lead_b < 1.0);
  require("min_remaining_swing_s", min_remaining_swing_s,
          std::isfinite(min_remaining_swing_s) && min_remaining_swing_s > 0.0);
  require("fall_prediction_hold_s", fall_prediction_hold_s,
          std::isfinite(fall_prediction_hold_s) && fall_prediction_hold_s >= 0.0);
  require("reaim_distance_m", reaim_distance_m, std::isfinite(reaim_distance_m) && reaim_distance_m >= 0.0);
  require("min_replan_interval_s", min_replan_interval_s,
          std::isfinite(min_replan_interval_s) && min_replan_interval_s >= 0.0);
  require("fit_hold_min_stagger_m", fit_hold_min_stagger_m,
          std::isfinite(fit_hold_min_stagger_m) && fit_hold_min_stagger_m >= 0.0);
  require("touchdown_capture_hold_s", touchdown_capture_hold_s,
          std::isfinite(touchdown_capture_hold_s) && touchdown_capture_hold_s >= 0.0);
  require("touchdown_capture_min_stagger_m", touchdown_capture_min_stagger_m,
          std::isfinite(touchdown_capture_min_stagger_m) && touchdown_capture_min_stagger_m >= 0.0);
}

RecoveryPlanner::RecoveryPlanner(std::shared_ptr<const RobotModel> model,
                                 const std::array<Eigen::Vector3d, 2>& sole_offset_F, const Eigen::VectorXd& q_hold,
                                 const RecoveryPlannerParams& params)
    : model_(std::move(model)), p_FS_(sole_offset_F), q_hold_(q_hold), params_(params), stepper_(params.stepper),
      walking_stepper_(walkingStepperParams(params, false)), follow_up_stepper_(walkingStepperParams(params, true)),
      planner_(params.stepper.com_height_m, plannerSettings(params)) {
  if (!model_) throw std::invalid_argument("RecoveryPlanner: the model is empty");
  follow_up_narrower_ = params_.walking_follow_up_max_step_width_m > 0.0 &&
                        params_.walking_follow_up_max_step_width_m < walkingStepperParams(params_, false).max_step_width_m;
  if (model_->num_contact_bodies() < 2)
    throw std::invalid_argument("RecoveryPlanner: the model needs two contact bodies (0: left foot, 1: right foot)");
  if (q_hold_.size() != model_->nq() || !q_hold_.allFinite())
    throw std::invalid_argument("RecoveryPlanner: q_hold must have nq finite entries");
  for (int side = 0; side < 2; ++side)
    if (!p_FS_[side].allFinite()) throw std::invalid_argument("RecoveryPlanner: sole_offset_F must be finite");
  point_begin_[0] = model_->contact_point_offset(0);
  point_begin_[1] = model_->contact_point_offset(1);
  point_begin_[2] = point_begin_[1] + static_cast<int>(model_->contact_body(1).p_FP_m.size());
}

void RecoveryPlanner::measureFeet(const RobotDynamics& dyn) {
  for (int side = 0; side < 2; ++side) {
    R_WF_[side] = dyn.contact_body_rotation(side);
    sole_W_[side] = dyn.contact_body_position(side) + R_WF_[side] * p_FS_[side];
  }
}

const RecoveryCheck& RecoveryPlanner::check(double t_s, const WalkingPlanTable& plan, const RobotDynamics& dyn,
                                            bool plan_is_recovery) {
  RecoveryCheck& c = check_;
  const double w = omega();
  c.xi_W = capturePoint(dyn.com_position().head<2>(), dyn.com_velocity().head<2>(), w);
  c.triggered = false;
  const std::vector<PlannedStep>& steps = plan.steps();
  const bool steps_left = !steps.empty() && t_s < steps.back().t_touchdown_s;
  c.standing = !steps_left;
  // a recovery goes on with the limits it started with: from a walk (a plan of steps not made here) or not
  if (!plan_is_recovery) from_walk_ = steps_left;
  c.from_walk = from_walk_;
  c.holdable_margin_m = 0.0;
  c.walking_error_m = 0.0;
  double lateral_outside_m = 0.0;
  if (steps_left) {
    const ZmpPlan& zmp = plan.zmpPlan();
    zmp.sample(std::max(t_s, zmp.startTime()), sample_);
    const Eigen::Vector2d xi_d = sample_.x_d.head<2>() + sample_.x_d.tail<2>() / w;
    c.walking_error_m = (c.xi_W - xi_d).norm();
  } else {
    const Eigen::Matrix3Xd& P = dyn.contact_positions();
    int n = 0;
    for (int j = point_begin_[0]; j < point_begin_[2] && n < ConvexPolygon2::kCapacity; ++j) pts_[n++] = P.col(j).head<2>();
    hull_.setHull(pts_.data(), n);
    c.holdable_margin_m = hull_.signedDistance(c.xi_W) - params_.stepper.margin_m;
    lateral_outside_m = lateralOutside(c.xi_W, pts_.data(), n, dyn.contact_body_rotation(0), dyn.contact_body_rotation(1));
  }
  c.in_recovery_swing = false;
  c.landing_steps_to_capture = -1;
  c.capturable = true;
  c.outside_support = !steps_left && c.holdable_margin_m + params_.stepper.margin_m < 0.0;
  // standing in the stance a recovery step left (or no recovery yet): the next step chosen follows a first one,
  // narrow while the DCM is at most follow_up_dcm_outside_m beyond the support's width (see the file comment)
  if (!plan_is_recovery || !steps_left)
    follow_up_ = plan_is_recovery && lateral_outside_m <= params_.follow_up_dcm_outside_m;
  if (plan_is_recovery && steps_left) {  // its own DCM is outside until the step is down: re-aim if it must
    const int i = plan.stepInFlight(t_s);
    // No re-choice during the weight shift before the lift-off: choosing the step again there (a push still
    // acting) cost Atlas standing 107 -> 92 N s from the left and 141 -> 89 from the right, and its walking
    // push grid was 109 of 128 with it against 110 without (README, push section)
    if (i < 0) return c;
    const PlannedStep& s = plan.steps()[static_cast<std::size_t>(i)];
    c.in_recovery_swing = true;
    const double rest = s.t_touchdown_s - t_s;
    // the fall prediction: the step as it will land, in the swing time it has left (landingCaptures)
    const bool lands_capturing = landingCaptures(t_s, plan, dyn, i);
    // the first recovery step that cannot capture is not yet a fall (the ankles and hips save some of them);
    // a second one in a row is
    if (!lands_capturing && s.t_liftoff_s != uncaptured_liftoff_s_) {
      uncaptured_liftoff_s_ = s.t_liftoff_s;
      ++uncaptured_steps_;
    }
    c.landing_steps_to_capture = decision_.steps_to_capture;
    c.capturable = lands_capturing || uncaptured_steps_ < 2;
    if (rest < params_.min_remaining_swing_s || t_s - last_replan_s_ < params_.min_replan_interval_s) {
      // no re-aim: lastDecision() chooses the re-aim's step from this query only if it is read
      query(t_s, plan, dyn, i);
      deferred_stepper_ = &activeStepper();
      return c;
    }
    captureFeasible(t_s, plan, dyn);  // the re-aim below: the best step within the swing bounds
    // does the planned foothold still capture the DCM predicted at the planned touch-down?
    const Eigen::Vector2d target = (s.swing.p0_W + s.swing.dp_W).head<2>();
    const int stance = 1 - s.side;
    const SolePose2 st{sole_W_[stance].head<2>(), yawOf(R_WF_[stance])};
    const Eigen::Vector2d xi_td = predictCapturePoint(c.xi_W, decision_.zmp_predicted_W, omega(), rest);
    stepper_.feetPolygon(st, SolePose2{target, st.yaw_rad}, hull_);
    c.triggered = !hull_.contains(xi_td) && (decision_.p_target_W - target).norm() > params_.reaim_distance_m;
    return c;
  }
  if (t_s - last_replan_s_ < params_.min_replan_interval_s) return c;
  if (steps_left) {
    c.triggered = c.walking_error_m > params_.walking_error_m;
    if (!c.triggered && !plan_is_recovery) uncaptured_steps_ = 0;  // the walk holds the DCM again
    return c;
  }
  if (c.holdable_margin_m >= 0.0) {
    uncaptured_steps_ = 0;  // held by the stance: the count of recovery steps that did not capture starts again
    return c;
  }
  // out of the holdable region: step when a step captures the DCM, or when the support itself no longer holds it
  // (a step that cannot capture does no good while the ankles and hips still might)
  const bool feasible = captureFeasible(t_s, plan, dyn);  // a step, or a chain of them (steps_to_capture)
  c.triggered = feasible || c.holdable_margin_m + params_.stepper.margin_m < 0.0;
  // after one recovery step that did not capture, the stance may still save it (as in a recovery swing); a fall is
  // predicted with the widest steps this recovery may take (firstStepLimitsCapture)
  c.capturable = feasible || firstStepLimitsCapture(query_) || (c.outside_support && uncaptured_steps_ == 1);
  return c;
}

StepQuery& RecoveryPlanner::query(double t_s, const WalkingPlanTable& plan, const RobotDynamics& dyn,
                                  int step_in_flight, bool remaining_time_only) {
  measureFeet(dyn);
  StepQuery& q = query_;
  q.xi_W = capturePoint(dyn.com_position().head<2>(), dyn.com_velocity().head<2>(), omega());
  q.zmp_W = plan.zmpPlan().zmpReference(std::max(t_s, plan.zmpPlan().startTime()));
  for (int side = 0; side < 2; ++side) q.feet[side] = SolePose2{sole_W_[side].head<2>(), yawOf(R_WF_[side])};
  q.swing_side = -1;
  q.min_swing_s = q.max_swing_s = -1.0;
  if (step_in_flight >= 0) {
    const PlannedStep& s = plan.steps()[static_cast<std::size_t>(step_in_flight)];
    q.swing_side = s.side;
    const double rest = s.t_touchdown_s - t_s;
    if (remaining_time_only) {  // the swing as planned: it lands in the time it has left
      q.min_swing_s = q.max_swing_s = std::max(rest, kMinLandingTimeS);
    } else {
      q.min_swing_s = params_.min_remaining_swing_s;
      q.max_swing_s = std::max(params_.min_remaining_swing_s, rest + 0.1);
    }
    // the stance foot carries the ZMP already: the DCM evolves about it from now
    q.zmp_W = q.feet[static_cast<std::size_t>(1 - s.side)].p_W;
  }
  return q;
}

const StepDecision& RecoveryPlanner::decide(CapturePointStepper& s, const StepQuery& q) {
  deferred_stepper_ = nullptr;
  decision_ = s.chooseStep(q);
  return decision_;
}

const StepDecision& RecoveryPlanner::lastDecision() const {
  if (deferred_stepper_ != nullptr) {
    decision_ = deferred_stepper_->chooseStep(query_);
    deferred_stepper_ = nullptr;
  }
  return decision_;
}

bool RecoveryPlanner::captureFeasible(double t_s, const WalkingPlanTable& plan, const RobotDynamics& dyn) {
  const int i = plan.stepInFlight(t_s);
  return decide(activeStepper(), query(t_s, plan, dyn, i)).steps_to_capture > 0;
}

bool RecoveryPlanner::landingCaptures(double t_s, const WalkingPlanTable& plan, const RobotDynamics& dyn,
                                      int step_in_flight) {
  const StepQuery& q = query(t_s, plan, dyn, step_in_flight, true);
  return decide(activeStepper(), q).steps_to_capture > 0 || firstStepLimitsCapture(q);
}

bool RecoveryPlanner::firstStepLimitsCapture(const StepQuery& q) {
  if (&activeStepper() != &follow_up_stepper_ || !follow_up_narrower_) return false;
  return decide(walking_stepper_, q).steps_to_capture > 0;
}

std::shared_ptr<const WalkingPlanTable> RecoveryPlanner::replan(double t_s, const WalkingPlanTable& plan,
                                                                const RobotDynamics& dyn) {
  const int in_flight = plan.stepInFlight(t_s);
  const StepQuery& q = query(t_s, plan, dyn, in_flight);
  const StepDecision& d = decide(activeStepper(), q);
  const int swing = d.swing_side, stance = 1 - swing;
  const Eigen::Vector2d p_st = q.feet[static_cast<std::size_t>(stance)].p_W;
  const Eigen::Vector2d mid = 0.5 * (p_st + d.p_target_W);
  const double t_lo = t_s + d.shift_s, t_td = t_lo + d.swing_s;
  const double t_ds = t_td + params_.settle_double_support_s, t_end = t_ds + params_.hold_s;

  // ZMP reference knots
  const bool shift = d.shift_s > 1e-6;
  // a standing recovery with touchdown_capture_hold_s: from touch-down the ZMP at the DCM predicted there (inside the
  // new support shrunk by margin_m), held, then to the midpoint (the DCM stops there instead of running on past a
  // midpoint it is already beyond: see the file comment)
  // the stance's stagger along its heading before the step (the swing sole now) or after it (its target)
  const Eigen::Vector2d heading = yawRotation(d.yaw_target_rad).col(0).head<2>();
  const double stagger_m = std::max(std::abs(heading.dot(d.p_target_W - p_st)),
                                    std::abs(heading.dot(q.feet[static_cast<std::size_t>(swing)].p_W - p_st)));
  const bool capture = params_.touchdown_capture_hold_s > 0.0 && !from_walk_ &&
                       stagger_m >= params_.touchdown_capture_min_stagger_m;
  const double t_cap = t_td + kTouchdownCaptureRampS, t_cap_end = t_cap + params_.touchdown_capture_hold_s;
  Eigen::Vector2d z_cap = mid;
  if (capture) {
    stepper_.feetPolygon(SolePose2{p_st, d.yaw_target_rad}, SolePose2{d.p_target_W, d.yaw_target_rad}, hull_,
                         params_.stepper.margin_m);
    z_cap = hull_.nearestPoint(d.xi_touchdown_W);
  }
  const double t_mid = capture ? t_cap_end + params_.settle_double_support_s : t_ds;
  const double t_last = capture ? t_mid + params_.hold_s : t_end;
  Eigen::VectorXd times((shift ? 5 : 4) + (capture ? 2 : 0));
  Eigen::Matrix2Xd knots(2, times.size());
  int k = 0;
  if (shift) {
    times(k) = t_s;
    knots.col(k++) = q.zmp_W;
  }
  times(k) = shift ? t_lo : t_s;
  knots.col(k++) = d.zmp_swing_W;
  times(k) = t_td;
  knots.col(k++) = d.zmp_swing_W;
  if (capture) {
    times(k) = t_cap;
    knots.col(k++) = z_cap;
    times(k) = t_cap_end;
    knots.col(k++) = z_cap;
  }
  times(k) = t_mid;
  knots.col(k++) = mid;
  times(k) = t_last;
  knots.col(k++) = mid;

  // the swing: from the sole now to the target, level with the stance sole, at the stance yaw
  PlannedStep step;
  step.side = swing;
  step.t_liftoff_s = in_flight >= 0 ? std::min(plan.steps()[static_cast<std::size_t>(in_flight)].t_liftoff_s, t_s) : t_lo;
  step.t_touchdown_s = t_td;
  SwingTrajectoryTable& w = step.swing;
  w.t0_s = in_flight >= 0 ? t_s : t_lo;
  w.duration_s = d.swing_s;
  w.p0_W = sole_W_[swing];
  const Eigen::Vector3d target(d.p_target_W.x(), d.p_target_W.y(), sole_W_[stance].z());
  w.dp_W = target - w.p0_W;
  w.R0_WF = R_WF_[swing];
  const Eigen::AngleAxisd rel(R_WF_[swing].transpose() * yawRotation(d.yaw_target_rad));
  w.w_rel = rel.angle() * rel.axis();
  w.angle_rad = w.w_rel.norm();
  const Eigen::Matrix3d K = skew(w.w_rel);
  w.R0K = w.R0_WF * K;
  w.R0KK = w.R0_WF * K * K;
  w.w_W = w.R0_WF * w.w_rel;
  w.apex_height_m = in_flight >= 0 ? 0.5 * params_.apex_height_m : params_.apex_height_m;
  w.lead_a = in_flight >= 0 ? 0.0 : params_.lead_a;
  w.lead_b = params_.lead_b;
  std::vector<PlannedStep> steps(1, step);
  last_replan_s_ = t_s;
  return pack(t_s, dyn, times, knots, std::move(steps), mid, d.yaw_target_rad);
}

std::shared_ptr<const WalkingPlanTable> RecoveryPlanner::standPlan(double t_s, const Eigen::Vector2d& zmp_target_W,
                                                                   const RobotDynamics& dyn) {
  if (!zmp_target_W.allFinite()) throw std::invalid_argument("RecoveryPlanner::standPlan: zmp_target must be finite");
  measureFeet(dyn);
  Eigen::VectorXd times(2);
  times << t_s, t_s + params_.hold_s;
  Eigen::Matrix2Xd knots(2, 2);
  knots << zmp_target_W, zmp_target_W;
  const Eigen::Vector2d mid = 0.5 * (sole_W_[0] + sole_W_[1]).head<2>();
  const double yaw = 0.5 * (yawOf(R_WF_[0]) + yawOf(R_WF_[1]));
  return pack(t_s, dyn, times, knots, {}, mid, yaw);
}

std::shared_ptr<const WalkingPlanTable> RecoveryPlanner::pack(double t_s, const RobotDynamics& dyn,
                                                              const Eigen::VectorXd& times,
                                                              const Eigen::Matrix2Xd& knots,
                                                              std::vector<PlannedStep> steps,
                                                              const Eigen::Vector2d& stance_mid, double yaw) {
  const Eigen::Vector4d x0(dyn.com_position().x(), dyn.com_position().y(), dyn.com_velocity().x(),
                           dyn.com_velocity().y());
  auto zmp = std::make_shared<const ZmpPlan>(planner_.plan(times, knots, x0));
  // the held posture: the hold configuration with its base over the stance midpoint, turned to the stance yaw
  Eigen::VectorXd qh = q_hold_;
  qh[0] = stance_mid.x();
  qh[1] = stance_mid.y();
  const Eigen::Quaterniond base(q_hold_[6], q_hold_[3], q_hold_[4], q_hold_[5]);
  const Eigen::Quaterniond turned = Eigen::Quaterniond(Eigen::AngleAxisd(yaw, Eigen::Vector3d::UnitZ())) * base;
  qh[3] = turned.x();
  qh[4] = turned.y();
  qh[5] = turned.z();
  qh[6] = turned.w();
  const int nv = model_->nv();
  std::array<std::vector<PlannedFootPose>, 2> poses;
  for (int side = 0; side < 2; ++side) poses[side].push_back(PlannedFootPose{sole_W_[side], R_WF_[side]});
  for (const PlannedStep& s : steps) {
    for (int side = 0; side < 2; ++side) {
      PlannedFootPose p = poses[side].back();
      if (side == s.side) p = PlannedFootPose{s.swing.p0_W + s.swing.dp_W, yawRotation(yaw)};
      poses[side].push_back(p);
    }
  }
  // a standing recovery into a staggered stance: that posture fitted to it, its COM over the last ZMP knot
  const Eigen::Vector3d stagger_W = poses[0].back().p_WS - poses[1].back().p_WS;
  const double stagger_m = std::abs(yawRotation(yaw).col(0).dot(stagger_W));  // along the stance's heading
  if (params_.fit_hold_posture && !from_walk_ && stagger_m >= params_.fit_hold_min_stagger_m) {
    if (!hold_ws_) hold_ws_ = std::make_shared<RobotDynamics>(model_);
    const Eigen::VectorXd q_ref = qh;
    fitHoldPosture(*hold_ws_, p_FS_, {poses[0].back(), poses[1].back()}, knots.col(knots.cols() - 1), q_ref, qh);
  }
  const Eigen::MatrixXd q_table = qh.transpose().replicate(2, 1);
  const Eigen::MatrixXd zeros = Eigen::MatrixXd::Zero(2, nv);
  const Eigen::MatrixXd dq = Eigen::MatrixXd::Zero(1, nv);
  const double t_end = times(times.size() - 1);
  const double z_com = dyn.com_position().z();
  const double z_support = 0.5 * (sole_W_[0].z() + sole_W_[1].z());
  return std::make_shared<const WalkingPlanTable>(t_s, std::max(t_end - t_s, 1e-3), q_table, zeros, zeros, dq,
                                                  std::move(steps), std::move(poses), std::vector<ToeOffWindow>{},
                                                  std::move(zmp), z_com, std::vector<ComHeightBlend>{},
                                                  std::vector<double>{t_s}, std::vector<double>{z_support});
}

}  // namespace locoqp
