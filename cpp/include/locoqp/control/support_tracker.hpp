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
///
/// Contact points (updatePoints): which points of a foot carry it, from each point's measured normal force
/// (ContactPointFilter, one per foot). A foot rolling about an edge of its sole (on uneven ground, or tipped
/// by a push) loads only the points on that edge: the whole-body QP must then put the foot's force on those
/// points only (its centre of pressure inside their hull), or it asks for a moment the foot cannot take and
/// pushes the foot further over. Result::point_masks holds the carrying points, Result::rolling_mask the
/// feet in contact on part of their points.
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

/// The carrying points of one foot from the normal force of each of its points (N), with hysteresis:
///   a point enters when f_i > on_N; it leaves when f_i < off_N has held for hold_ticks updates in a row.
/// mask() is the set of carrying points; 0 when no point carries (the foot is off the ground: whether it is
/// a contact at all is the SupportTracker's business, from the foot's net force). rolling(): some but not all
/// points carry. No allocation.
class ContactPointFilter {
 public:
  struct Params {
    /// Low thresholds: a point the QP gives no force is not pushed down again, so one that barely touches must
    /// stay in (with on_N = 10 N a standing foot soon carried on three points only).
    double on_N = 1.0;    ///< a point carries from this normal force on (N, > off_N)
    double off_N = 0.1;   ///< and stops below this (N, >= 0)
    int hold_ticks = 5;   ///< for this many updates in a row (>= 1)
    /// Throws std::invalid_argument naming the field out of range.
    void validate() const;
  };
  /// Throws std::invalid_argument unless 1 <= num_points <= 32 and params are valid.
  ContactPointFilter(int num_points, const Params& params);
  ContactPointFilter() : ContactPointFilter(4, Params{}) {}
  /// One update with the points' normal forces fn_N[0..num_points-1] (N); returns mask().
  std::uint32_t update(const double* fn_N);
  void reset();
  std::uint32_t mask() const { return mask_; }
  std::uint32_t allPoints() const { return all_; }
  bool rolling() const { return mask_ != 0u && mask_ != all_; }
  int numPoints() const { return n_; }
  const Params& params() const { return params_; }

 private:
  int n_;
  Params params_;
  std::uint32_t all_ = 0, mask_ = 0;
  std::array<int, 32> below_{};  // updates in a row below off_N, per point
};

class SupportTracker {
 public:
  struct Result {
    std::array<FootMode, 2> modes{FootMode::Stance, FootMode::Stance};
    std::uint32_t active_mask = 0;  ///< bit side: in the QP
    std::uint32_t events = 0;       ///< SupportEvent bits << (4 * side)
    /// carrying points of each foot (bit j: contact point j), from updatePoints; 0: not measured / none carry
    std::array<std::uint32_t, 2> point_masks{0u, 0u};
    std::uint32_t rolling_mask = 0;  ///< bit side: the foot carries on part of its points (from updatePoints)
  };

  /// Throws std::invalid_argument unless 0 < early_touchdown_phase <= 1.
  explicit SupportTracker(double early_touchdown_phase = 0.5);
  /// Back to both feet confirmed in stance, nothing latched.
  void reset();
  /// One tick at plan time t_s with the measured contact of the left and right foot; step: the index of the
  /// step in flight in `plan` (WalkingPlanTable::stepInFlight) or -1.
  const Result& update(const WalkingPlanTable& plan, double t_s, bool left_contact, bool right_contact, int step);
  /// The measured normal force of each contact point of foot `side` (fn_N[0..num_points-1], N) for this tick:
  /// updates result().point_masks[side] and the side's bit of result().rolling_mask. The filter of a side is
  /// (re)built when num_points changes (not on the tick: that allocates nothing but is a reset). Throws
  /// std::invalid_argument for a side other than 0, 1.
  void updatePoints(int side, const double* fn_N, int num_points);
  /// Sets the hysteresis of both feet's point filters (validated); resets them.
  void setPointFilterParams(const ContactPointFilter::Params& params);
  const ContactPointFilter& pointFilter(int side) const { return points_[side]; }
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
  ContactPointFilter::Params point_params_;
  std::array<ContactPointFilter, 2> points_;
  Result result_;
};

}  // namespace locoqp
