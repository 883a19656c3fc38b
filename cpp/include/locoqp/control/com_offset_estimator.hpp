#pragma once
/// @file
/// Low-pass estimate of the horizontal offset d (W, m) of the true centre of mass from the model's, from the
/// centroidal angular momentum rate the QP did not plan (locoqp.control.com_offset has the derivation).
///
/// Per tick k (L_G,k the model's centroidal angular momentum at the measured state, kg m^2/s, W; r_k the QP's
/// planned rate dL_G/dt, N m, W, NaN after a fallback tick), when tick k-1 was usable (finite planned rate)
/// and had the same contact key:
///   tau_res = (L_G,k - L_G,k-1) / dt - r_k-1,   e = (tau_res,y, -tau_res,x) / (M g),
///   e_H = R_z(yaw)' e (heading frame of the base),   d_H += dt / (time_constant_s + dt) (e_H - d_H),
///   |d_H| bounded by max_offset_m (saturated() says when the bound holds it);   d = R_z(yaw) d_H.
/// No allocation.

#include <Eigen/Core>

#include <cstdint>

namespace locoqp {

class ComOffsetEstimator {
 public:
  /// weight_N = M g (N), time_constant_s (s), max_offset_m (m): finite and > 0, else std::invalid_argument
  /// naming the field.
  ComOffsetEstimator(double weight_N, double time_constant_s = 1.0, double max_offset_m = 0.1);
  /// Back to d = 0, no previous tick.
  void reset();
  /// One tick (see the file comment); contact_key: any code of the tick's contact set. Returns d (W, m).
  /// Throws std::invalid_argument when t_s or angular_momentum_W is not finite.
  const Eigen::Vector2d& update(double t_s, const Eigen::Vector3d& angular_momentum_W,
                                const Eigen::Vector3d& planned_angular_momentum_rate_W, std::int64_t contact_key,
                                double base_yaw_rad);
  const Eigen::Vector2d& offset_xy_m() const { return d_W_; }  ///< d in W (m)
  const Eigen::Vector2d& offset_H_m() const { return d_H_; }   ///< d in the heading frame (m)
  bool saturated() const { return saturated_; }
  long samples() const { return samples_; }
  double weight_N() const { return weight_N_; }
  double time_constant_s() const { return time_constant_s_; }
  double max_offset_m() const { return max_offset_m_; }

 private:
  double weight_N_, time_constant_s_, max_offset_m_;
  Eigen::Vector2d d_H_, d_W_;
  bool have_prev_ = false, saturated_ = false;
  long samples_ = 0;
  double prev_t_ = 0.0;
  Eigen::Vector2d prev_L_, prev_rate_;
  std::int64_t prev_key_ = 0;
};

}  // namespace locoqp
