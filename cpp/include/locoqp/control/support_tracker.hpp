#pragma once
/// @file
/// Support state: which feet are contacts of the whole-body QP, from the plan and the measured contact
/// (the rule of locoqp.planning.support, whose module doc has the full table).
///
/// A foot is in the QP only when the effective plan says contact and the foot is measured in contact. The
/// effective plan is the footstep plan modified by early touch-downs: with tau = (t - t_liftoff) / T the
/// swing phase and e = early_touchdown_phase,
///   swing, no contact            -> Swing            (swing trajectory, not in the QP)
///   swing, contact, tau < e      -> Lifting          (the foot still unloading)
///   swing, contact, tau >= e     -> EarlyTouchdown   (in the QP; latched until the planned touch-down)
///   stance, contact              -> Stance
///   stance, no contact, not yet confirmed since the last swing -> LateTouchdown (keeps coming down)
///   stance, no contact, confirmed before                        -> LostContact
/// Events (EarlyTouchdown, LateTouchdown, TouchdownAfterLate, LostContact) are reported per update.
/// No allocation.

#include <array>
#include <cstdint>

#include "locoqp/control/walking_plan_table.hpp"

namespace locoqp {

enum class FootMode : std::uint8_t { Stance, Swing, Lifting, EarlyTouchdown, LateTouchdown, LostContact };
/// "stance", "swing", "lifting", "early_touchdown", "late_touchdown", "lost_contact" (Python's FootMode values).
const char* toString(FootMode mode);
/// The modes whose foot is in the QP when measured in contact: Stance, EarlyTouchdown.
inline bool inQp(FootMode m) { return m == FootMode::Stance || m == FootMode::EarlyTouchdown; }

/// Bits of SupportTracker::Result::events (per side: bit << (4 * side)).
enum SupportEvent : std::uint32_t {
  kEventEarlyTouchdown = 1u,
  kEventLateTouchdown = 2u,
  kEventTouchdownAfterLate = 4u,
  kEventLostContact = 8u,
};

class SupportTracker {
 public:
  struct Result {
    std::array<FootMode, 2> modes{FootMode::Stance, FootMode::Stance};
    std::uint32_t active_mask = 0;  ///< bit side: in the QP
    std::uint32_t events = 0;       ///< SupportEvent bits << (4 * side)
  };

  /// Throws std::invalid_argument unless 0 < early_touchdown_phase <= 1.
  explicit SupportTracker(double early_touchdown_phase = 0.5);
  /// Back to both feet confirmed in stance, nothing latched.
  void reset();
  /// One tick at plan time t_s with the measured contact of the left and right foot; step: the index of the
  /// step in flight in `plan` (WalkingPlanTable::stepInFlight) or -1.
  const Result& update(const WalkingPlanTable& plan, double t_s, bool left_contact, bool right_contact, int step);
  const Result& result() const { return result_; }
  /// Plan time at which the current late touch-down of `side` began (NaN if it is not late).
  double lateSince(int side) const { return late_since_[side]; }
  double earlyTouchdownPhase() const { return early_touchdown_phase_; }

 private:
  double early_touchdown_phase_;
  std::array<int, 2> early_{-1, -1};           // index of the step touched down early
  std::array<bool, 2> confirmed_{true, true};  // stance confirmed since the last touch-down
  std::array<double, 2> late_since_{};
  std::array<FootMode, 2> last_mode_{FootMode::Stance, FootMode::Stance};
  Result result_;
};

}  // namespace locoqp
