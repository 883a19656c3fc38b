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
  result_ = Result{};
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
