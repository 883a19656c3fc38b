#include "locoqp/control/support_tracker.hpp"

#include <cmath>
#include <limits>
#include <stdexcept>
#include <string>

namespace locoqp {

const char* toString(FootMode mode) {
  switch (mode) {
    case FootMode::Stance: return "stance";
    case FootMode::Swing: return "swing";
    case FootMode::Lifting: return "lifting";
    case FootMode::EarlyTouchdown: return "early_touchdown";
    case FootMode::LateTouchdown: return "late_touchdown";
    case FootMode::LostContact: return "lost_contact";
  }
  return "unknown";
}

void ContactPointFilter::Params::validate() const {
  if (!(off_N >= 0.0) || !std::isfinite(off_N))
    throw std::invalid_argument("ContactPointFilter: off_N must be finite and >= 0, got " + std::to_string(off_N));
  if (!(on_N > off_N) || !std::isfinite(on_N))
    throw std::invalid_argument("ContactPointFilter: on_N must be finite and > off_N, got " + std::to_string(on_N));
  if (hold_ticks < 1)
    throw std::invalid_argument("ContactPointFilter: hold_ticks must be >= 1, got " + std::to_string(hold_ticks));
}

ContactPointFilter::ContactPointFilter(int num_points, const Params& params) : n_(num_points), params_(params) {
  if (num_points < 1 || num_points > 32)
    throw std::invalid_argument("ContactPointFilter: num_points must be in 1..32, got " + std::to_string(num_points));
  params.validate();
  all_ = num_points == 32 ? ~0u : (1u << num_points) - 1u;
  reset();
}

void ContactPointFilter::reset() {
  mask_ = 0u;
  below_.fill(0);
}

std::uint32_t ContactPointFilter::update(const double* fn_N) {
  for (int j = 0; j < n_; ++j) {
    const std::uint32_t bit = 1u << j;
    const double f = fn_N[j];
    if (f > params_.on_N) {
      mask_ |= bit;
      below_[j] = 0;
    } else if (f < params_.off_N || !(f == f)) {
      if (++below_[j] >= params_.hold_ticks) mask_ &= ~bit;
    } else {
      below_[j] = 0;  // between the thresholds: the point keeps its state
    }
  }
  return mask_;
}

SupportTracker::SupportTracker(double early_touchdown_phase) : early_touchdown_phase_(early_touchdown_phase) {
  if (!(early_touchdown_phase > 0.0 && early_touchdown_phase <= 1.0))
    throw std::invalid_argument("SupportTracker: early_touchdown_phase must be in (0, 1], got " +
                                std::to_string(early_touchdown_phase));
  reset();
}

void SupportTracker::reset() {
  early_ = {-1, -1};
  confirmed_ = {true, true};
  late_since_.fill(std::numeric_limits<double>::quiet_NaN());
  last_mode_ = {FootMode::Stance, FootMode::Stance};
  for (auto& f : points_) f.reset();
  result_ = Result{};
}

void SupportTracker::setPointFilterParams(const ContactPointFilter::Params& params) {
  params.validate();
  point_params_ = params;
  for (auto& f : points_) f = ContactPointFilter(f.numPoints(), params);
}

void SupportTracker::updatePoints(int side, const double* fn_N, int num_points) {
  if (side != 0 && side != 1) throw std::invalid_argument("SupportTracker::updatePoints: side must be 0 or 1");
  ContactPointFilter& f = points_[side];
  if (f.numPoints() != num_points) f = ContactPointFilter(num_points, point_params_);
  result_.point_masks[side] = f.update(fn_N);
  const std::uint32_t bit = 1u << side;
  result_.rolling_mask = f.rolling() ? (result_.rolling_mask | bit) : (result_.rolling_mask & ~bit);
}

const SupportTracker::Result& SupportTracker::update(const WalkingPlanTable& plan, double t_s, bool left_contact,
                                                     bool right_contact, int step) {
  const bool meas[2] = {left_contact, right_contact};
  Result& r = result_;
  r.events = 0;
  r.active_mask = 0;
  const PlannedStep* s = step >= 0 ? &plan.steps()[step] : nullptr;
  for (int side = 0; side < 2; ++side) {
    std::uint32_t ev = 0;
    FootMode mode;
    if (s != nullptr && s->side == side) {
      confirmed_[side] = false;
      late_since_[side] = std::numeric_limits<double>::quiet_NaN();
      const double tau = (t_s - s->t_liftoff_s) / (s->t_touchdown_s - s->t_liftoff_s);
      if (early_[side] == step) {
        mode = FootMode::EarlyTouchdown;  // latched
      } else if (meas[side] && tau >= early_touchdown_phase_) {
        early_[side] = step;
        mode = FootMode::EarlyTouchdown;
        ev |= kEventEarlyTouchdown;
      } else {
        mode = meas[side] ? FootMode::Lifting : FootMode::Swing;
      }
    } else if (meas[side]) {
      mode = FootMode::Stance;
      confirmed_[side] = true;
      if (!std::isnan(late_since_[side])) ev |= kEventTouchdownAfterLate;
      late_since_[side] = std::numeric_limits<double>::quiet_NaN();
    } else if (last_mode_[side] == FootMode::EarlyTouchdown) {
      mode = FootMode::LostContact;  // the planned touch-down reached after an early one: confirmed then
      confirmed_[side] = true;
    } else if (confirmed_[side]) {
      mode = FootMode::LostContact;
    } else {
      mode = FootMode::LateTouchdown;
      if (std::isnan(late_since_[side])) {
        late_since_[side] = t_s;
        ev |= kEventLateTouchdown;
      }
    }
    if (mode != last_mode_[side] && mode == FootMode::LostContact) ev |= kEventLostContact;
    r.modes[side] = mode;
    last_mode_[side] = mode;
    r.events |= ev << (4 * side);
    if (inQp(mode) && meas[side]) r.active_mask |= 1u << side;
  }
  return r;
}

}  // namespace locoqp
