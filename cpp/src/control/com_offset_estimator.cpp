#include "locoqp/control/com_offset_estimator.hpp"

#include <cmath>
#include <sstream>
#include <stdexcept>

namespace locoqp {

ComOffsetEstimator::ComOffsetEstimator(double weight_N, double time_constant_s, double max_offset_m)
    : weight_N_(weight_N), time_constant_s_(time_constant_s), max_offset_m_(max_offset_m) {
  const char* names[3] = {"weight_N", "time_constant_s", "max_offset_m"};
  const double vals[3] = {weight_N, time_constant_s, max_offset_m};
  for (int i = 0; i < 3; ++i) {
    if (!(std::isfinite(vals[i]) && vals[i] > 0.0)) {
      std::ostringstream msg;
      msg << "ComOffsetEstimator: " << names[i] << " must be finite and > 0, got " << vals[i];
      throw std::invalid_argument(msg.str());
    }
  }
  reset();
}

void ComOffsetEstimator::reset() {
  d_H_.setZero();
  d_W_.setZero();
  have_prev_ = saturated_ = false;
  samples_ = 0;
}

const Eigen::Vector2d& ComOffsetEstimator::update(double t_s, const Eigen::Vector3d& L_W, const Eigen::Vector3d& rate_W,
                                                  std::int64_t contact_key, double yaw) {
  if (!(std::isfinite(t_s) && std::isfinite(L_W.x()) && std::isfinite(L_W.y())))
    throw std::invalid_argument("ComOffsetEstimator.update: non-finite t_s or angular_momentum_W");
  const double c = std::cos(yaw), s = std::sin(yaw);
  if (have_prev_ && prev_key_ == contact_key && t_s > prev_t_) {
    const double dt = t_s - prev_t_;
    const double tx = (L_W.x() - prev_L_.x()) / dt - prev_rate_.x();
    const double ty = (L_W.y() - prev_L_.y()) / dt - prev_rate_.y();
    const double ex = ty / weight_N_, ey = -tx / weight_N_;
    const double hx = c * ex + s * ey, hy = -s * ex + c * ey;  // into the heading frame
    const double a = dt / (time_constant_s_ + dt);
    double dx = d_H_.x() + a * (hx - d_H_.x());
    double dy = d_H_.y() + a * (hy - d_H_.y());
    const double n = std::hypot(dx, dy);
    saturated_ = n > max_offset_m_;
    if (saturated_) {
      dx = dx * max_offset_m_ / n;
      dy = dy * max_offset_m_ / n;
    }
    d_H_ = {dx, dy};
    ++samples_;
  }
  have_prev_ = std::isfinite(rate_W.x()) && std::isfinite(rate_W.y());
  prev_t_ = t_s;
  prev_L_ = L_W.head<2>();
  prev_rate_ = rate_W.head<2>();
  prev_key_ = contact_key;
  d_W_ = {c * d_H_.x() - s * d_H_.y(), s * d_H_.x() + c * d_H_.y()};
  return d_W_;
}

}  // namespace locoqp
