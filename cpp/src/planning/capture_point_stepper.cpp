#include "locoqp/planning/capture_point_stepper.hpp"

#include <algorithm>
#include <cmath>
#include <limits>
#include <sstream>
#include <stdexcept>

namespace locoqp {

namespace {

constexpr double kClampTieM = 0.01;  // clampings within 1 cm count as equal (then the capture margin decides)

double cross(const Eigen::Vector2d& o, const Eigen::Vector2d& a, const Eigen::Vector2d& b) {
  return (a.x() - o.x()) * (b.y() - o.y()) - (a.y() - o.y()) * (b.x() - o.x());
}

Eigen::Vector2d rotate(double yaw, const Eigen::Vector2d& x) {
  const double c = std::cos(yaw), s = std::sin(yaw);
  return Eigen::Vector2d(c * x.x() - s * x.y(), s * x.x() + c * x.y());
}

void require(const char* name, double value, bool ok) {
  if (!ok) {
    std::ostringstream msg;
    msg << "CapturePointStepperParams." << name << " is out of range: " << value;
    throw std::invalid_argument(msg.str());
  }
}

}  // namespace

void ConvexPolygon2::setHull(const Eigen::Vector2d* points, int n) {
  truncated_ = n > kCapacity;
  n = std::min(std::max(n, 0), kCapacity);
  for (int i = 0; i < n; ++i) scratch_[static_cast<std::size_t>(i)] = points[i];
  std::sort(scratch_.begin(), scratch_.begin() + n, [](const Eigen::Vector2d& a, const Eigen::Vector2d& b) {
    return a.x() < b.x() || (a.x() == b.x() && a.y() < b.y());
  });
  if (n < 3) {
    for (int i = 0; i < n; ++i) v_[static_cast<std::size_t>(i)] = scratch_[static_cast<std::size_t>(i)];
    n_ = n;
    return;
  }
  int k = 0;
  for (int i = 0; i < n; ++i) {  // lower hull
    while (k >= 2 && cross(v_[k - 2], v_[k - 1], scratch_[i]) <= 0.0) --k;
    v_[k++] = scratch_[i];
  }
  for (int i = n - 2, lower = k + 1; i >= 0; --i) {  // upper hull
    while (k >= lower && cross(v_[k - 2], v_[k - 1], scratch_[i]) <= 0.0) --k;
    v_[k++] = scratch_[i];
  }
  n_ = k - 1;  // the last point repeats the first
}

double ConvexPolygon2::signedDistance(const Eigen::Vector2d& x) const {
  if (n_ == 0) return -std::numeric_limits<double>::infinity();
  if (n_ == 1) return -(x - v_[0]).norm();
  double inside = std::numeric_limits<double>::infinity();  // min over edges of the distance to the edge's line
  double outside = std::numeric_limits<double>::infinity();  // distance to the polygon when outside
  bool out = false;
  for (int i = 0; i < n_; ++i) {
    const Eigen::Vector2d& a = v_[static_cast<std::size_t>(i)];
    const Eigen::Vector2d& b = v_[static_cast<std::size_t>((i + 1) % n_)];
    const Eigen::Vector2d e = b - a;
    const double len = e.norm();
    if (len <= 0.0) continue;
    const double d = cross(a, b, x) / len;  // > 0: left of the edge (inside for counter-clockwise)
    inside = std::min(inside, d);
    if (d < 0.0) out = true;
    const double s = std::min(1.0, std::max(0.0, (x - a).dot(e) / (len * len)));
    outside = std::min(outside, (x - (a + s * e)).norm());
  }
  return out ? -outside : inside;
}

Eigen::Vector2d ConvexPolygon2::nearestPoint(const Eigen::Vector2d& x) const {
  if (n_ == 0 || signedDistance(x) >= 0.0) return x;
  Eigen::Vector2d best = v_[0];
  double best_d = (x - best).norm();
  for (int i = 0; i < n_; ++i) {
    const Eigen::Vector2d& a = v_[static_cast<std::size_t>(i)];
    const Eigen::Vector2d e = v_[static_cast<std::size_t>((i + 1) % n_)] - a;
    const double l2 = e.squaredNorm();
    const double s = l2 > 0.0 ? std::min(1.0, std::max(0.0, (x - a).dot(e) / l2)) : 0.0;
    const Eigen::Vector2d p = a + s * e;
    if ((x - p).norm() < best_d) {
      best_d = (x - p).norm();
      best = p;
    }
  }
  return best;
}

double lipOmega(double gravity_mps2, double com_height_m) { return std::sqrt(gravity_mps2 / com_height_m); }

Eigen::Vector2d capturePoint(const Eigen::Vector2d& c_m, const Eigen::Vector2d& c_dot_mps, double omega) {
  return c_m + c_dot_mps / omega;
}

Eigen::Vector2d predictCapturePoint(const Eigen::Vector2d& xi_m, const Eigen::Vector2d& zmp_m, double omega,
                                    double T_s) {
  return zmp_m + (xi_m - zmp_m) * std::exp(omega * T_s);
}

Eigen::Vector2d predictCapturePointRamp(const Eigen::Vector2d& xi_m, const Eigen::Vector2d& zmp0_m,
                                        const Eigen::Vector2d& zmp1_m, double omega, double T_s) {
  if (!(T_s > 0.0)) return xi_m;
  const double e = std::exp(omega * T_s);
  const Eigen::Vector2d rate = (zmp1_m - zmp0_m) / T_s;
  return e * xi_m - (e - 1.0) * zmp0_m - ((e - 1.0 - omega * T_s) / omega) * rate;
}

void CapturePointStepperParams::validate() const {
  require("gravity_mps2", gravity_mps2, std::isfinite(gravity_mps2) && gravity_mps2 > 0.0);
  require("com_height_m", com_height_m, std::isfinite(com_height_m) && com_height_m > 0.0);
  require("margin_m", margin_m, std::isfinite(margin_m) && margin_m >= 0.0);
  require("offset_m", offset_m, std::isfinite(offset_m) && offset_m >= 0.0);
  require("swing_zmp_heel_margin_m", swing_zmp_heel_margin_m,
          std::isfinite(swing_zmp_heel_margin_m) && swing_zmp_heel_margin_m >= 0.0);
  require("max_step_length_m", max_step_length_m, std::isfinite(max_step_length_m) && max_step_length_m > 0.0);
  require("max_step_back_m", max_step_back_m, std::isfinite(max_step_back_m) && max_step_back_m >= 0.0);
  require("min_step_width_m", min_step_width_m, std::isfinite(min_step_width_m) && min_step_width_m > 0.0);
  require("max_step_width_m", max_step_width_m, std::isfinite(max_step_width_m) && max_step_width_m > min_step_width_m);
  require("max_step_reach_m", max_step_reach_m, std::isfinite(max_step_reach_m) && max_step_reach_m > 0.0);
  require("min_swing_s", min_swing_s, std::isfinite(min_swing_s) && min_swing_s > 0.0);
  require("max_swing_s", max_swing_s, std::isfinite(max_swing_s) && max_swing_s >= min_swing_s);
  require("timing_samples", timing_samples, timing_samples >= 1 && timing_samples <= 100);
  require("weight_shift_s", weight_shift_s, std::isfinite(weight_shift_s) && weight_shift_s >= 0.0);
  require("max_swing_speed_mps", max_swing_speed_mps, std::isfinite(max_swing_speed_mps) && max_swing_speed_mps > 0.0);
  require("foot_half_length_m", foot_half_length_m, std::isfinite(foot_half_length_m) && foot_half_length_m > 0.0);
  require("foot_half_width_m", foot_half_width_m, std::isfinite(foot_half_width_m) && foot_half_width_m > 0.0);
}

static const CapturePointStepperParams& validated(const CapturePointStepperParams& p) {
  p.validate();
  return p;
}

CapturePointStepper::CapturePointStepper(const CapturePointStepperParams& params)
    : params_(validated(params)), omega_(lipOmega(params.gravity_mps2, params.com_height_m)) {}

void CapturePointStepper::feetPolygon(const SolePose2& a, const SolePose2& b, ConvexPolygon2& out,
                                      double shrink_m) const {
  const double L = std::max(0.0, params_.foot_half_length_m - shrink_m);
  const double W = std::max(0.0, params_.foot_half_width_m - shrink_m);
  const Eigen::Vector2d corners[4] = {{L, W}, {L, -W}, {-L, -W}, {-L, W}};
  Eigen::Vector2d pts[8];
  for (int i = 0; i < 4; ++i) {
    pts[i] = a.p_W + rotate(a.yaw_rad, corners[i]);
    pts[4 + i] = b.p_W + rotate(b.yaw_rad, corners[i]);
  }
  out.setHull(pts, 8);
}

Eigen::Vector2d CapturePointStepper::clampPlacement(const Eigen::Vector2d& p_desired_W, const SolePose2& stance,
                                                    int swing_side) const {
  const CapturePointStepperParams& P = params_;
  const double sign = swing_side == 0 ? 1.0 : -1.0;  // the swing side is +y (left) or -y (right) of the stance
  Eigen::Vector2d d = rotate(-stance.yaw_rad, p_desired_W - stance.p_W);
  d.x() = std::min(P.max_step_length_m, std::max(-P.max_step_back_m, d.x()));
  d.y() = sign * std::min(P.max_step_width_m, std::max(P.min_step_width_m, sign * d.y()));
  const double r = d.norm();
  if (r > P.max_step_reach_m) {  // shrink along x first (keeps the width that stops the legs crossing)
    const double y = std::min(std::abs(d.y()), P.max_step_reach_m);
    const double x_max = std::sqrt(std::max(0.0, P.max_step_reach_m * P.max_step_reach_m - y * y));
    d.x() = std::min(x_max, std::max(-x_max, d.x()));
    d.y() = sign * y;
  }
  return stance.p_W + rotate(stance.yaw_rad, d);
}

const StepDecision& CapturePointStepper::chooseStep(const StepQuery& q) {
  chooseFrom(q);
  best_.steps_to_capture = best_.capturable ? 1 : captureInChain(q, best_);
  best_.capturable_in_two = best_.steps_to_capture == 1 || best_.steps_to_capture == 2;
  return best_;
}

int CapturePointStepper::captureInChain(const StepQuery& q, const StepDecision& first) {
  // each next step with the other foot from the touch-down before: that target is the new stance
  const StepDecision keep = best_;
  StepDecision prev = first;
  StepQuery& q2 = second_;
  q2.feet = q.feet;
  int found = 0;
  for (int n = 2; n <= kMaxCaptureSteps && found == 0; ++n) {
    const int swing = 1 - prev.swing_side;
    q2.xi_W = prev.xi_touchdown_W;
    q2.zmp_W = prev.zmp_swing_W;
    q2.feet[static_cast<std::size_t>(prev.swing_side)] = SolePose2{prev.p_target_W, prev.yaw_target_rad};
    q2.swing_side = -1;
    q2.min_swing_s = q2.max_swing_s = -1.0;
    have_ = false;
    feetPolygon(q2.feet[0], q2.feet[1], poly_, params_.margin_m);
    shift_zmp_ = poly_.nearestPoint(q2.xi_W);
    tryFoot(q2, swing, params_.weight_shift_s);
    if (best_.capturable) found = n;
    prev = best_;
  }
  best_ = keep;
  return found;
}

void CapturePointStepper::chooseFrom(const StepQuery& q) {
  have_ = false;
  if (q.swing_side == 0 || q.swing_side == 1) {
    shift_zmp_ = q.xi_W;  // no weight shift
    tryFoot(q, q.swing_side, 0.0);
    return;
  }
  // from double support: both feet are tried; on a tie the foot on the side the DCM went to (heading frame)
  const double yaw = 0.5 * (q.feet[0].yaw_rad + q.feet[1].yaw_rad);
  const Eigen::Vector2d mid = 0.5 * (q.feet[0].p_W + q.feet[1].p_W);
  const int first = rotate(-yaw, q.xi_W - mid).y() >= 0.0 ? 0 : 1;
  // the ZMP during the weight shift: the point of the two soles (shrunk by margin_m) nearest the DCM
  const double m = params_.margin_m;
  feetPolygon(q.feet[0], q.feet[1], poly_, m);
  shift_zmp_ = poly_.nearestPoint(q.xi_W);
  tryFoot(q, first, params_.weight_shift_s);
  tryFoot(q, 1 - first, params_.weight_shift_s);
}

Eigen::Vector2d CapturePointStepper::nearestOnSole(const SolePose2& sole, const Eigen::Vector2d& x_W, double shrink_heel_m,
                                                   double shrink_m) const {
  Eigen::Vector2d local = rotate(-sole.yaw_rad, x_W - sole.p_W);
  const double toe = std::max(0.0, params_.foot_half_length_m - shrink_m);
  const double heel = std::max(0.0, params_.foot_half_length_m - shrink_heel_m);
  const double hy = std::max(0.0, params_.foot_half_width_m - shrink_m);
  local.x() = std::min(toe, std::max(-heel, local.x()));
  local.y() = std::min(hy, std::max(-hy, local.y()));
  return sole.p_W + rotate(sole.yaw_rad, local);
}

void CapturePointStepper::tryFoot(const StepQuery& q, int swing, double shift) {
  const CapturePointStepperParams& P = params_;
  const SolePose2& stance = q.feet[static_cast<std::size_t>(1 - swing)];
  const double t_min = q.min_swing_s > 0.0 ? q.min_swing_s : P.min_swing_s;
  const double t_max = q.max_swing_s > 0.0 ? std::max(q.max_swing_s, t_min) : P.max_swing_s;
  // the ZMP during the swing: planned at the point of the stance sole (shrunk by margin_m) nearest the DCM at
  // lift-off predicted with r0 held; predicted at the point nearest it of the sole with its heel edge
  // swing_zmp_heel_margin_m in (at least margin_m; with heel_inset_on_edge_only, only when z_s is on the heel edge);
  // the weight shift takes the ZMP from r0 to z_s with weight_shift_ramp (file comment)
  const Eigen::Vector2d xi_lo_held = predictCapturePoint(q.xi_W, shift_zmp_, omega_, shift);
  const Eigen::Vector2d zmp_swing = nearestOnSole(stance, xi_lo_held, P.margin_m, P.margin_m);
  const bool on_heel = rotate(-stance.yaw_rad, xi_lo_held - stance.p_W).x() < -(P.foot_half_length_m - P.margin_m);
  const Eigen::Vector2d zmp_predicted =
      on_heel || !P.heel_inset_on_edge_only
          ? nearestOnSole(stance, xi_lo_held, std::max(P.margin_m, P.swing_zmp_heel_margin_m), P.margin_m)
          : zmp_swing;
  const Eigen::Vector2d xi_lo =
      P.weight_shift_ramp ? predictCapturePointRamp(q.xi_W, shift_zmp_, zmp_swing, omega_, shift) : xi_lo_held;
  for (int k = 0; k < P.timing_samples; ++k) {
    const double T = P.timing_samples == 1 ? t_min : t_min + (t_max - t_min) * k / (P.timing_samples - 1);
    StepDecision& d = trial_;
    d.swing_side = swing;
    d.shift_s = shift;
    d.zmp_shift_W = shift_zmp_;
    d.swing_s = T;
    d.yaw_target_rad = stance.yaw_rad;
    d.zmp_swing_W = zmp_swing;
    d.zmp_predicted_W = zmp_predicted;
    d.xi_touchdown_W = predictCapturePoint(xi_lo, zmp_predicted, omega_, T);
    const Eigen::Vector2d away = d.xi_touchdown_W - stance.p_W;
    const double n = away.norm();
    const Eigen::Vector2d desired = n > 1e-9 ? Eigen::Vector2d(d.xi_touchdown_W + (P.offset_m / n) * away) : d.xi_touchdown_W;
    d.p_target_W = clampPlacement(desired, stance, swing);
    // the swing sole's speed: no further than max_swing_speed_mps T from where it is now
    const Eigen::Vector2d& p_now = q.feet[static_cast<std::size_t>(swing)].p_W;
    const double travel = (d.p_target_W - p_now).norm(), travel_max = P.max_swing_speed_mps * T;
    if (travel > travel_max)
      d.p_target_W = clampPlacement(p_now + (travel_max / travel) * (d.p_target_W - p_now), stance, swing);
    d.clamp_m = (desired - d.p_target_W).norm();
    feetPolygon(stance, SolePose2{d.p_target_W, stance.yaw_rad}, poly_);
    d.capture_margin_m = poly_.signedDistance(d.xi_touchdown_W);
    d.capturable = d.capture_margin_m >= 0.0;
    bool better = !have_;
    if (have_) {
      if (d.capturable != best_.capturable) better = d.capturable;
      else if (d.capturable) better = d.clamp_m < best_.clamp_m - 1e-6;
      else if (std::abs(d.clamp_m - best_.clamp_m) > kClampTieM) better = d.clamp_m < best_.clamp_m;
      else better = d.capture_margin_m > best_.capture_margin_m + 1e-6;
    }
    if (better) {
      best_ = d;
      have_ = true;
    }
  }
}

}  // namespace locoqp
