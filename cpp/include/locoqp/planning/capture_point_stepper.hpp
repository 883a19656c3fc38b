#pragma once
/// @file
/// Step adjustment from the capture point (the divergent component of motion, DCM) of the linear inverted
/// pendulum (LIP): when to step, with which foot, where and how fast. Pure geometry and LIP algebra; no
/// allocation (fixed-capacity polygons), so it can run on the control tick.
///
/// LIP (COM at constant height z above the ZMP plane, world frame W, horizontal components only):
///   c_ddot = omega^2 (c - p),  omega = sqrt(g / z)                          (p: the ZMP, m)
///   xi = c + c_dot / omega                                                  (the DCM / instantaneous capture point, m)
///   xi_dot = omega (xi - p)   =>   xi(t + T) = p + (xi(t) - p) e^{omega T}  (p held constant over T)
/// (Pratt, Carff, Drakunov, Goswami, "Capture Point: A Step toward Humanoid Push Recovery", Humanoids 2006;
/// Englsberger, Ott, Albu-Schaeffer, "Three-dimensional bipedal walking control based on divergent component of
/// motion", T-RO 2015.) The ZMP can be anywhere in the support polygon, so the DCM can be held (brought back)
/// while it is inside the support polygon; the region the ankle and hip strategies hold is taken as the support
/// polygon shrunk by margin_m. The trigger of a step is the DCM leaving that region.
///
/// A recovery step (chooseStep):
///   - the swing foot: from double support both feet are tried (the choice below over both), the foot on the
///     side the DCM has gone to (heading frame of the feet, mean yaw) first, which wins a tie; a lateral step is
///     thus taken with the outer foot, and the placement clamp below never lets the legs cross; a step in flight
///     keeps its foot;
///   - the stance foot s (sole centre p_s, yaw psi_s) carries the ZMP during the swing; before lift-off the weight
///     moves onto it for weight_shift_s = t_shift (from double support): the ZMP goes linearly from r0, the point
///     of both soles (shrunk by margin_m) nearest the DCM, to z_s, the point of the stance sole shrunk by margin_m
///     nearest to xi_lo' = r0 + (xi - r0) e^{omega t_shift} (the DCM at lift-off with r0 held); during the swing the
///     plan holds it at z_s (the ZMP goes to the edge towards the DCM, which slows it most). The ramp matters
///     when the DCM has gone past the swing foot (a push from the side: r0 on the swing sole's outer edge, z_s on
///     the stance sole's inner one, the whole stance width apart); weight_shift_ramp = false (the default): r0 held
///     instead (with the ramp Talos' sideways figures fell from 78 / 76 to 49 / 51 N s, Atlas' did not change);
///     the DCM at touch-down is predicted with the ZMP at z_p, the point nearest to xi_lo' of the stance sole shrunk
///     by margin_m, its heel edge by max(margin_m, swing_zmp_heel_margin_m) (the sole's centre at most; with
///     heel_inset_on_edge_only, z_p = z_s unless z_s is on the heel edge): the ZMP measured in single
///     support stays well ahead of the heel edge the plan asks for (Atlas pushed from the front, the plan at the
///     heel: the sole's ZMP 5-7 cm forward of it, while at the toe and sideways it reaches the edge), and a step
///     back predicted from z_s lands short:
///       xi_lo = e^{omega t_shift} xi - (e^{omega t_shift} - 1) r0 - (e^{omega t_shift} - 1 - omega t_shift) (z_s - r0)
///               / (omega t_shift),
///       xi_td = z_p + (xi_lo - z_p) e^{omega T};
///   - the foot is placed beyond the predicted DCM at touch-down: p* = xi_td + offset_m u, u = (xi_td - p_s) / |.|,
///     so that the DCM lands inside the new support, offset_m from the new sole centre towards the stance foot;
///   - clamped to the step limits in the stance foot's frame (x forward, y towards the swing side):
///       -max_step_back_m <= x <= max_step_length_m,  min_step_width_m <= y <= max_step_width_m
///     (y >= min_step_width_m > 0: no leg crossing), and to |p - p_s| <= max_step_reach_m (the leg's reach);
///   - the timing T (and the foot) from timing_samples values evenly spaced in [min_swing_s, max_swing_s]: the one whose
///     clamped placement captures the DCM (xi_td inside the support polygon of both feet after touch-down) with
///     the least clamping |p* - p_clamped|, the shorter T on a tie; when none captures it, the least clamping
///     again (within 1 cm: the xi_td closest to that polygon), and the fall is predicted
///     (StepDecision::capturable = false);
///   - the swing foot's speed: a placement more than max_swing_speed_mps T from where the swing sole is now is
///     pulled back towards it to that distance (a step the swing cannot track lands short; this counts as
///     clamping);
///   - two steps (captureInTwo): when the best step does not capture, the other foot steps next, from the first
///     step's touch-down (the first target its stance, the DCM starting at xi_td, a weight shift of
///     weight_shift_s first, the same limits): StepDecision::capturable_in_two says whether that second step
///     captures;
///   - N steps (StepDecision::steps_to_capture): the same chain goes on, the feet alternating, each step from the
///     touch-down of the one before (its target the new stance, the DCM at its xi_td, a weight shift first), for up
///     to kMaxCaptureSteps steps; steps_to_capture is the first step of the chain that captures (1: the best step
///     itself), 0 when none does. A fall is predicted only when no chain of kMaxCaptureSteps steps captures (Koolen,
///     de Boer, Rebula, Goswami, Pratt, "Capturability-based analysis and control of legged locomotion, Part 1",
///     IJRR 2012: N-step capturability; the N-step capture regions grow by a shrinking factor e^{-omega T} a step,
///     so three steps come close to the limit of infinitely many).
/// Terrain: the placement is horizontal; the caller gives the height of the foothold (flat ground today) and
/// checks it (a foothold check hook is not part of this class).

#include <Eigen/Core>

#include <array>

namespace locoqp {

/// A convex polygon in the plane with at most kCapacity vertices (counter-clockwise), built from points by
/// Andrew's monotone chain into fixed storage. No allocation.
class ConvexPolygon2 {
 public:
  static constexpr int kCapacity = 64;
  /// The convex hull of n points (n <= kCapacity; extra points are ignored and reported by truncated()).
  void setHull(const Eigen::Vector2d* points, int n);
  int size() const { return n_; }
  const Eigen::Vector2d& vertex(int i) const { return v_[static_cast<std::size_t>(i)]; }
  bool truncated() const { return truncated_; }
  /// The point of the polygon nearest to x (x itself when inside).
  Eigen::Vector2d nearestPoint(const Eigen::Vector2d& x) const;
  /// Signed distance (m) from x to the boundary: > 0 inside, < 0 outside (the distance to the polygon then).
  /// -infinity for an empty polygon.
  double signedDistance(const Eigen::Vector2d& x) const;
  /// x lies inside the polygon shrunk by margin_m (signedDistance(x) >= margin_m).
  bool contains(const Eigen::Vector2d& x, double margin_m = 0.0) const { return signedDistance(x) >= margin_m; }

 private:
  std::array<Eigen::Vector2d, 2 * kCapacity + 1> v_{};  // the monotone chain's working size
  std::array<Eigen::Vector2d, kCapacity> scratch_{};
  int n_ = 0;
  bool truncated_ = false;
};

/// omega = sqrt(g / z) (1/s) of the LIP at COM height z above the ZMP plane.
double lipOmega(double gravity_mps2, double com_height_m);
/// xi = c + c_dot / omega (m).
Eigen::Vector2d capturePoint(const Eigen::Vector2d& c_m, const Eigen::Vector2d& c_dot_mps, double omega);
/// xi(T) = p + (xi - p) e^{omega T}: the DCM after T (s) with the ZMP held at p.
Eigen::Vector2d predictCapturePoint(const Eigen::Vector2d& xi_m, const Eigen::Vector2d& zmp_m, double omega,
                                    double T_s);
/// The DCM after T (s) with the ZMP going linearly from p0 to p1 over T (xi_dot = omega (xi - p(t)) integrated):
///   xi(T) = e^{omega T} xi - (e^{omega T} - 1) p0 - (e^{omega T} - 1 - omega T) (p1 - p0) / (omega T).
/// T <= 0: xi.
Eigen::Vector2d predictCapturePointRamp(const Eigen::Vector2d& xi_m, const Eigen::Vector2d& zmp0_m,
                                        const Eigen::Vector2d& zmp1_m, double omega, double T_s);

struct CapturePointStepperParams {
  double gravity_mps2 = 9.81;
  double com_height_m = 0.9;       ///< LIP height z (m, > 0)
  double margin_m = 0.02;          ///< holdable region: the support polygon shrunk by this (m, >= 0)
  double offset_m = 0.03;          ///< foot placed this far beyond xi_td (m, >= 0)
  /// the ZMP during a swing is predicted on the stance sole with its heel edge moved in by this (at least
  /// margin_m; m, >= 0; the half length or more: the heel edge at the sole's centre; see the file comment)
  double swing_zmp_heel_margin_m = 0.02;
  bool heel_inset_on_edge_only = false;  ///< that inset only when the planned swing ZMP is on the heel edge
  double max_step_length_m = 0.4;  ///< forward of the stance sole centre (m, > 0)
  double max_step_back_m = 0.25;   ///< backward (m, >= 0)
  double min_step_width_m = 0.15;  ///< lateral, towards the swing side (m, > 0: no leg crossing)
  double max_step_width_m = 0.45;  ///< (m, > min_step_width_m)
  double max_step_reach_m = 0.5;   ///< |p - p_s| (m, > 0)
  double min_swing_s = 0.35, max_swing_s = 0.6;  ///< swing duration bounds (s, 0 < min <= max)
  int timing_samples = 6;                       ///< >= 1 (1: min_swing_s only)
  double weight_shift_s = 0.1;                  ///< double support before lift-off (s, >= 0)
  bool weight_shift_ramp = false;               ///< the DCM at lift-off with the ZMP ramped r0 -> z_s (else r0 held)
  double max_swing_speed_mps = 2.0;             ///< mean horizontal speed of the swing sole (m/s, > 0)
  double foot_half_length_m = 0.1, foot_half_width_m = 0.065;  ///< the sole rectangle about its centre (m, > 0)
  /// Throws std::invalid_argument naming the first field out of range.
  void validate() const;
};

/// One foot's sole on the ground: centre p_WS (x, y in W, m) and yaw (rad).
struct SolePose2 {
  Eigen::Vector2d p_W = Eigen::Vector2d::Zero();
  double yaw_rad = 0.0;
};

struct StepQuery {
  Eigen::Vector2d xi_W = Eigen::Vector2d::Zero();   ///< the measured DCM (m)
  Eigen::Vector2d zmp_W = Eigen::Vector2d::Zero();  ///< the ZMP reference now (m; the recovery plan starts there)
  std::array<SolePose2, 2> feet{};                  ///< left, right sole (the swing foot's: where it is now)
  int swing_side = -1;        ///< -1: choose (from standing / double support); 0 or 1: a step in flight
  double min_swing_s = -1.0;  ///< a step in flight: its remaining swing bounds (s); < 0: the params'
  double max_swing_s = -1.0;
};

struct StepDecision {
  int swing_side = 0;
  double shift_s = 0.0;                 ///< double support before lift-off (s)
  double swing_s = 0.0;                 ///< swing duration (s)
  Eigen::Vector2d p_target_W = Eigen::Vector2d::Zero();  ///< the swing sole centre at touch-down (m, clamped)
  double yaw_target_rad = 0.0;          ///< the stance foot's yaw
  Eigen::Vector2d xi_touchdown_W = Eigen::Vector2d::Zero();  ///< predicted DCM at touch-down (m)
  Eigen::Vector2d zmp_swing_W = Eigen::Vector2d::Zero();     ///< the ZMP planned during the swing, z_s (m)
  Eigen::Vector2d zmp_predicted_W = Eigen::Vector2d::Zero(); ///< the ZMP xi_td is predicted with, z_p (m)
  Eigen::Vector2d zmp_shift_W = Eigen::Vector2d::Zero();     ///< and during the weight shift, r0 (m)
  double clamp_m = 0.0;                 ///< |p* - p_target| (m): how far the step limits moved the foot
  double capture_margin_m = 0.0;        ///< signed distance of xi_td to the support after touch-down (> 0 inside)
  bool capturable = false;              ///< xi_td inside that support
  bool capturable_in_two = false;       ///< capturable, or a second step of the other foot captures
  int steps_to_capture = 0;             ///< the first step of the chain that captures (1..kMaxCaptureSteps; 0: none,
                                        ///< a fall)
};

class CapturePointStepper {
 public:
  static constexpr int kMaxCaptureSteps = 3;  ///< the longest chain of steps tried (file comment)
  explicit CapturePointStepper(const CapturePointStepperParams& params);
  const CapturePointStepperParams& params() const { return params_; }
  double omega() const { return omega_; }

  /// The recovery step (see the file comment), with capturable_in_two and steps_to_capture evaluated. No allocation.
  const StepDecision& chooseStep(const StepQuery& query);
  /// The support polygon of the two soles (rectangles of the params, shrunk by shrink_m) at these poses into `out`.
  void feetPolygon(const SolePose2& a, const SolePose2& b, ConvexPolygon2& out, double shrink_m = 0.0) const;
  /// Clamp a placement p* of the swing sole to the step limits about the stance sole (see the file comment).
  Eigen::Vector2d clampPlacement(const Eigen::Vector2d& p_desired_W, const SolePose2& stance, int swing_side) const;

 private:
  void tryFoot(const StepQuery& query, int swing_side, double shift_s);
  /// The point nearest to x_W of the sole rectangle with its heel edge moved in by shrink_heel_m and its other
  /// edges by shrink_m (each half size at least 0: the centre line).
  Eigen::Vector2d nearestOnSole(const SolePose2& sole, const Eigen::Vector2d& x_W, double shrink_heel_m,
                                double shrink_m) const;
  void chooseFrom(const StepQuery& query);
  /// The chain after `first` (file comment): the number of the step that captures (2..kMaxCaptureSteps), 0 if none.
  int captureInChain(const StepQuery& query, const StepDecision& first);
  StepQuery second_;
  CapturePointStepperParams params_;
  double omega_;
  bool have_ = false;
  Eigen::Vector2d shift_zmp_ = Eigen::Vector2d::Zero();
  StepDecision best_, trial_;
  ConvexPolygon2 poly_;
};

}  // namespace locoqp
