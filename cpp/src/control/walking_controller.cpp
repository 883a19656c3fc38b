#include "locoqp/control/walking_controller.hpp"

#include <algorithm>
#include <cmath>
#include <limits>
#include <sstream>
#include <stdexcept>
#include <string>

namespace locoqp {

namespace {

constexpr double kNaN = std::numeric_limits<double>::quiet_NaN();
constexpr double kToeToleranceM = 1e-3;  // toe points: within 1 mm of the foremost point (foot frame x)

double seconds(std::chrono::steady_clock::time_point a, std::chrono::steady_clock::time_point b) {
  return std::chrono::duration<double>(b - a).count();
}

void requireRange(const char* name, double value, bool ok) {
  if (!ok) {
    std::ostringstream msg;
    msg << "WalkingControllerParams." << name << " is out of range: " << value;
    throw std::invalid_argument(msg.str());
  }
}

}  // namespace

void WalkingControllerParams::validate() const {
  requireRange("early_touchdown_phase", early_touchdown_phase, early_touchdown_phase > 0.0 && early_touchdown_phase <= 1.0);
  requireRange("late_descend_speed_mps", late_descend_speed_mps,
               std::isfinite(late_descend_speed_mps) && late_descend_speed_mps >= 0.0);
  requireRange("late_max_depth_m", late_max_depth_m, std::isfinite(late_max_depth_m) && late_max_depth_m >= 0.0);
  requireRange("com_offset_weight_N", com_offset_weight_N, std::isfinite(com_offset_weight_N));
  requireRange("com_offset_time_constant_s", com_offset_time_constant_s,
               std::isfinite(com_offset_time_constant_s) && com_offset_time_constant_s > 0.0);
  requireRange("landing_min_points", landing_min_points, landing_min_points >= 0 && landing_min_points <= 32);
  requireRange("landing_max_wait_s", landing_max_wait_s, std::isfinite(landing_max_wait_s) && landing_max_wait_s >= 0.0);
  requireRange("com_offset_max_m", com_offset_max_m, std::isfinite(com_offset_max_m) && com_offset_max_m > 0.0);
}

const char* toString(WalkingEventKind kind) {
  switch (kind) {
    case WalkingEventKind::EarlyTouchdown: return "early_touchdown";
    case WalkingEventKind::LateTouchdown: return "late_touchdown";
    case WalkingEventKind::TouchdownAfterLate: return "touchdown_after_late";
    case WalkingEventKind::LostContact: return "lost_contact";
    case WalkingEventKind::ToeOffBegins: return "toe_off_begins";
    case WalkingEventKind::ToeOffEnds: return "toe_off_ends";
    case WalkingEventKind::Replan: return "replan";
  }
  return "unknown";
}

static double modelWeight(const WholeBodyController& wbc, const WalkingControllerParams& p) {
  p.validate();
  if (p.com_offset_weight_N > 0.0) return p.com_offset_weight_N;
  return wbc.model().total_mass_kg() * wbc.model().gravity_W_mps2().norm();
}

WalkingController::WalkingController(WholeBodyController& wbc, const WalkingControllerParams& params)
    : wbc_(wbc), params_(params), tracker_(params.early_touchdown_phase),
      estimator_(modelWeight(wbc, params), params.com_offset_time_constant_s, params.com_offset_max_m) {
  const RobotModel& m = wbc_.model();
  if (m.num_contact_bodies() < 2)
    throw std::invalid_argument("WalkingController: the model needs two contact bodies (0: left foot, 1: right foot)");
  for (int side = 0; side < 2; ++side) {
    const auto& pts = m.contact_body(side).p_FP_m;
    double x_max = -std::numeric_limits<double>::infinity();
    for (const auto& p : pts) x_max = std::max(x_max, p.x());
    full_points_[side] = (pts.size() >= 32) ? 0xffffffffu : ((1u << pts.size()) - 1u);
    toe_points_[side] = 0;
    for (std::size_t j = 0; j < pts.size() && j < 32; ++j)
      if (pts[j].x() >= x_max - kToeToleranceM) toe_points_[side] |= 1u << j;
  }
  free_since_.fill(kNaN);
  q_des_.setZero(m.nq());
  v_des_.setZero(m.nv());
  a_des_.setZero(m.nv());
  dx_.setZero(m.nv());
  events_.resize(kEventCapacity);
}

void WalkingController::setPlan(std::shared_ptr<const WalkingPlanTable> plan) {
  if (!plan) throw std::invalid_argument("WalkingController::setPlan: the plan is empty");
  if (plan->nq() != wbc_.model().nq() || plan->nv() != wbc_.model().nv())
    throw std::invalid_argument("WalkingController::setPlan: the plan's posture table does not fit the model (nq, nv)");
  handOver(std::move(plan));
  plan_is_recovery_ = false;
}

void WalkingController::setRecoveryPlanner(std::shared_ptr<RecoveryPlanner> planner) {
  if (planner && (planner->model().nq() != wbc_.model().nq() || planner->model().nv() != wbc_.model().nv()))
    throw std::invalid_argument("WalkingController::setRecoveryPlanner: the planner's model does not fit (nq, nv)");
  recovery_ = std::move(planner);
}

void WalkingController::handOver(std::shared_ptr<const WalkingPlanTable> plan) {
  landed_ = {true, true};
  if (plan_) {
    ++replans_;
    pushEvent(plan->startTime(), WalkingEventKind::Replan, -1);
  }
  plan_ = std::move(plan);
  tracker_.reset();
  wbc_.reset();
}

void WalkingController::recover(double t_s) {
  WalkingTickReport& r = report_;
  const Clock::time_point t0 = Clock::now();
  const RobotDynamics& dyn = wbc_.dynamics();
  const RecoveryCheck& c = recovery_->check(t_s, *plan_, dyn, plan_is_recovery_);
  r.capture_point_W = c.xi_W;
  // a fall is predicted when no reachable step captures the DCM while it is beyond the support (or a step is
  // in flight): the stance cannot hold it and no step can
  // (held for fall_prediction_hold_s: a push still acting, or the hips' share, can make it pass)
  const bool hopeless = !c.capturable && (c.in_recovery_swing || c.outside_support);
  if (!hopeless) hopeless_since_s_ = kNaN;
  else if (std::isnan(hopeless_since_s_)) hopeless_since_s_ = t_s;
  r.fall_predicted = hopeless && t_s - hopeless_since_s_ >= recovery_->params().fall_prediction_hold_s - 1e-9;
  if (c.triggered) {
    std::shared_ptr<const WalkingPlanTable> next = recovery_->replan(t_s, *plan_, dyn);
    handOver(std::move(next));  // the old table is released here (keep a reference elsewhere to free it off the tick)
    if (!recovery_->lastDecision().capturable && std::isnan(hopeless_since_s_)) hopeless_since_s_ = t_s;
    plan_is_recovery_ = true;
    ++recoveries_;
    r.replanned = true;
  }
  if (r.fall_predicted && std::isnan(fall_predicted_at_s_)) fall_predicted_at_s_ = t_s;
  r.time_replan_s = seconds(t0, Clock::now());
}

const WalkingPlanTable& WalkingController::plan() const {
  if (!plan_) throw std::invalid_argument("WalkingController: no plan (setPlan)");
  return *plan_;
}

void WalkingController::reset() {
  landed_ = {true, true};
  wbc_.reset();
  tracker_.reset();
}

const WalkingEvent& WalkingController::event(long i) const {
  if (i < 0 || i >= num_events_ || i < num_events_ - kEventCapacity)
    throw std::invalid_argument("WalkingController::event: index out of the ring's range");
  return events_[static_cast<std::size_t>(i % kEventCapacity)];
}

void WalkingController::pushEvent(double t_s, WalkingEventKind kind, int side) {
  events_[static_cast<std::size_t>(num_events_ % kEventCapacity)] = WalkingEvent{t_s, kind, side};
  ++num_events_;
}

const WalkingTickReport& WalkingController::step(double t_s, const Eigen::Ref<const Eigen::VectorXd>& q,
                                                 const Eigen::Ref<const Eigen::VectorXd>& v, bool left_contact,
                                                 bool right_contact) {
  return tick(t_s, q, v, (left_contact ? 1 : 0) | (right_contact ? 2 : 0));
}

const WalkingTickReport& WalkingController::stepWithPoints(double t_s, const Eigen::Ref<const Eigen::VectorXd>& q,
                                                           const Eigen::Ref<const Eigen::VectorXd>& v, bool left_contact,
                                                           bool right_contact,
                                                           const Eigen::Ref<const Eigen::VectorXd>& fn_points_N) {
  const int k = static_cast<int>(fn_points_N.size() / 2);
  const int need = static_cast<int>(std::max(wbc_.model().contact_body(0).p_FP_m.size(), wbc_.model().contact_body(1).p_FP_m.size()));
  if (fn_points_N.size() % 2 != 0 || k < need)
    throw std::invalid_argument("WalkingController::stepWithPoints: fn_points_N has " + std::to_string(fn_points_N.size()) +
                                " entries, expected 2 K with K >= " + std::to_string(need));
  return tick(t_s, q, v, (left_contact ? 1 : 0) | (right_contact ? 2 : 0), fn_points_N.data(), k);
}

const WalkingTickReport& WalkingController::stepOpenLoop(double t_s, const Eigen::Ref<const Eigen::VectorXd>& q,
                                                         const Eigen::Ref<const Eigen::VectorXd>& v) {
  return tick(t_s, q, v, -1);
}

void WalkingController::freeFootTarget(int side, FootMode mode, int step, double t_s) {
  const WalkingPlanTable& P = *plan_;
  if (step >= 0 && P.steps()[step].side == side &&
      (mode == FootMode::Swing || mode == FootMode::Lifting || mode == FootMode::EarlyTouchdown)) {
    P.steps()[step].swing.sample(t_s, ref_);
    return;
  }
  const PlannedFootPose& pose = P.footPose(side, t_s);
  ref_.p_WS = pose.p_WS;
  ref_.R_WF = pose.R_WF;
  ref_.v_WS.setZero();
  ref_.w_WF.setZero();
  ref_.a_WS.setZero();
  ref_.dw_WF.setZero();
  if (mode == FootMode::LateTouchdown || mode == FootMode::LostContact) {
    // keep coming down until contact is measured (late touch-down) or found again (lost contact)
    if (std::isnan(free_since_[side])) free_since_[side] = t_s;
    const double depth = params_.late_descend_speed_mps * std::max(0.0, t_s - free_since_[side]);
    if (depth < params_.late_max_depth_m) ref_.v_WS.z() = -params_.late_descend_speed_mps;
    ref_.p_WS.z() -= std::min(depth, params_.late_max_depth_m);
  }
}

std::uint32_t WalkingController::gateLanding(double t_s, std::uint32_t measured) {
  const WalkingPlanTable& P = *plan_;
  const int step = report_.step;
  for (int side = 0; side < 2; ++side) {
    if (step >= 0 && P.steps()[step].side == side) {
      const PlannedStep& s = P.steps()[step];
      landing_td_s_[side] = s.t_touchdown_s;
      // before the touch-down window the foot is lifting off: its next contact is a landing
      if (t_s < s.t_liftoff_s + params_.early_touchdown_phase * (s.t_touchdown_s - s.t_liftoff_s)) landed_[side] = false;
    }
    const std::uint32_t bit = 1u << side;
    const ContactPointFilter& f = tracker_.pointFilter(side);
    if (landed_[side]) {  // a landed foot stays a contact while any of its points carries (its filter's hysteresis)
      if (params_.hold_contact_on_points && f.mask() != 0u) measured |= bit;
      continue;
    }
    if ((measured & bit) == 0u || params_.landing_min_points == 0) continue;
    const int need = std::min(params_.landing_min_points, f.numPoints());
    if (__builtin_popcount(f.mask()) >= need || t_s >= landing_td_s_[side] + params_.landing_max_wait_s)
      landed_[side] = true;
    else
      measured &= ~bit;  // touching on fewer corners: not yet a contact of the QP
  }
  return measured;
}

const WalkingTickReport& WalkingController::tick(double t_s, const Eigen::Ref<const Eigen::VectorXd>& q,
                                                 const Eigen::Ref<const Eigen::VectorXd>& v, int measured,
                                                 const double* fn_points_N, int points_stride) {
  const Clock::time_point t0 = Clock::now();
  if (!plan_) throw std::invalid_argument("WalkingController::step: no plan (setPlan)");
  if (!std::isfinite(t_s)) throw std::invalid_argument("WalkingController::step: t_s must be finite");
  const WalkingPlanTable& P = *plan_;
  WalkingTickReport& r = report_;
  const long events_before = num_events_;
  r.t_s = t_s;
  r.step = P.stepInFlight(t_s);
  r.swing_side = r.step >= 0 ? P.steps()[r.step].side : -1;
  r.planned_mask = r.swing_side < 0 ? 3u : (r.swing_side == 0 ? 2u : 1u);
  r.measured_mask = measured < 0 ? r.planned_mask : static_cast<std::uint32_t>(measured);
  P.samplePosture(wbc_.dynamics(), t_s, q_des_, v_des_, a_des_, dx_);
  r.toe_off_side = r.step < 0 ? P.toeOffSide(t_s) : -1;

  std::uint32_t contact = r.measured_mask;
  if (fn_points_N != nullptr) {
    for (int side = 0; side < 2; ++side)
      tracker_.updatePoints(side, fn_points_N + side * points_stride,
                            static_cast<int>(wbc_.model().contact_body(side).p_FP_m.size()));
    contact = gateLanding(t_s, contact);
  }
  const SupportTracker::Result& st = tracker_.update(P, t_s, (contact & 1u) != 0, (contact & 2u) != 0, r.step);
  static constexpr WalkingEventKind kSupportEvents[4] = {WalkingEventKind::EarlyTouchdown, WalkingEventKind::LateTouchdown,
                                                         WalkingEventKind::TouchdownAfterLate, WalkingEventKind::LostContact};
  for (int side = 0; side < 2; ++side)
    for (int b = 0; b < 4; ++b)
      if ((st.events >> (4 * side + b)) & 1u) pushEvent(t_s, kSupportEvents[b], side);
  for (int side = 0; side < 2; ++side) {
    const bool toe = r.toe_off_side == side;
    if (toe != toe_off_[side]) {
      toe_off_[side] = toe;
      pushEvent(t_s, toe ? WalkingEventKind::ToeOffBegins : WalkingEventKind::ToeOffEnds, side);
    }
    std::uint32_t points = toe ? toe_points_[side] : full_points_[side];
    if (fn_points_N != nullptr && params_.mask_carrying_points) {  // only the points that carry the foot (all when none)
      const std::uint32_t carrying = points & st.point_masks[side];
      if (carrying != 0u) points = carrying;
    }
    if (points != wbc_.contactPointMask(side)) wbc_.setContactPointMask(side, points);
    r.point_masks[side] = points;
  }
  r.rolling_mask = fn_points_N != nullptr ? st.rolling_mask : 0u;
  r.active_mask = st.active_mask;
  r.modes = st.modes;
  if (st.active_mask != 3u) {  // a free foot: its leg follows the task-space PD (on this tick's kinematics)
    for (int side = 0; side < 2; ++side) {
      if (((st.active_mask >> side) & 1u) == 0 && wbc_.hasSwingFootTask(side)) {
        freeFootTarget(side, st.modes[side], r.step, t_s);
        wbc_.setSwingFootReference(side, ref_);
      }
    }
  }
  const Clock::time_point t1 = Clock::now();

  const ZmpPlan& zmp = P.zmpPlan();
  const TickInfo& info = wbc_.step(std::max(t_s, zmp.startTime()), q, v, st.active_mask, zmp, q_des_, v_des_, a_des_);
  r.torque_excess_Nm = std::max(0.0, info.torque_violation_Nm);
  if (params_.estimate_com_offset) {  // the offset for the next tick, from this tick's momentum and planned rate
    const double x = q[3], y = q[4], z = q[5], w = q[6];
    const double yaw = std::atan2(2.0 * (w * z + x * y), 1.0 - 2.0 * (y * y + z * z));
    wbc_.setComOffset(estimator_.update(t_s, wbc_.dynamics().centroidal_angular_momentum(),
                                        wbc_.plannedAngularMomentumRate(), st.active_mask, yaw));
  }
  for (int side = 0; side < 2; ++side)
    if (st.modes[side] != FootMode::LateTouchdown && st.modes[side] != FootMode::LostContact) free_since_[side] = kNaN;
  r.replanned = r.fall_predicted = false;
  r.time_replan_s = 0.0;
  if (recovery_) recover(t_s);  // on this tick's kinematics; a new plan applies from the next tick
  r.num_events = static_cast<int>(num_events_ - events_before);
  r.time_plan_s = seconds(t0, t1);
  r.time_total_s = seconds(t0, Clock::now());
  return r;
}

std::uint32_t WalkingController::references(double t_s, Eigen::Ref<Eigen::Vector3d> com_W,
                                            Eigen::Ref<Eigen::Vector3d> zmp_W) {
  const WalkingPlanTable& P = plan();
  const ZmpPlan& zmp = P.zmpPlan();
  const double t_zmp = std::max(t_s, zmp.startTime());
  const ZmpPlanSample* s = wbc_.lastPlanSample(zmp, t_zmp);  // the tick's own sample, when this is the tick's time
  if (s == nullptr) {
    zmp.sample(t_zmp, sample_);
    s = &sample_;
  }
  com_W << s->x_d[0], s->x_d[1], P.comHeight(t_s);
  zmp_W << s->y_d[0], s->y_d[1], P.supportHeight(t_s);
  const int step = P.stepInFlight(t_s);
  return step < 0 ? 3u : (P.steps()[step].side == 0 ? 2u : 1u);
}

}  // namespace locoqp
