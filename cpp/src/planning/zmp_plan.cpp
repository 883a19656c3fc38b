#include "locoqp/planning/zmp_plan.hpp"

#include <Eigen/LU>
#include <algorithm>
#include <cmath>
#include <limits>
#include <stdexcept>
#include <string>

#include "locoqp/planning/riccati.hpp"

namespace locoqp {

double ZmpPlan::endTime() const {
  return kind_ == Kind::kBalance ? std::numeric_limits<double>::infinity() : t_final_;
}

Eigen::Vector2d ZmpPlan::zmpReference(double t_s) const {
  const std::size_t n = knot_times_s_.size();
  if (n == 1 || t_s >= knot_times_s_.back()) return zmp_knots_m_.col(n - 1);
  if (t_s <= knot_times_s_.front()) return zmp_knots_m_.col(0);
  const std::size_t j =
      static_cast<std::size_t>(std::upper_bound(knot_times_s_.begin(), knot_times_s_.end(), t_s) - knot_times_s_.begin()) - 1;
  const double theta = (t_s - knot_times_s_[j]) / (knot_times_s_[j + 1] - knot_times_s_[j]);
  return (1.0 - theta) * zmp_knots_m_.col(j) + theta * zmp_knots_m_.col(j + 1);
}

double ZmpPlan::heightFactor(double t_s, double& z_m, double& zdd_mps2) const {
  double zd;
  height_.evaluate(t_s, z_m, zd, zdd_mps2);
  return z_m / (zdd_mps2 + gravity_mps2_);
}

void ZmpPlan::fillCommon(double t_s, ZmpPlanSample& out) const {
  out.t_s = t_s;
  out.Q = Q_;
  out.R = R_;
  out.x_bar_origin = x_bar_origin_;
}

void ZmpPlan::sample(double t_s, ZmpPlanSample& out) const {
  if (!std::isfinite(t_s) || t_s < t_start_)
    throw std::invalid_argument("t: ZmpPlan::sample at t = " + std::to_string(t_s) + " s is outside the plan (starts at " +
                            std::to_string(t_start_) + " s)");
  fillCommon(t_s, out);
  if (t_s >= t_final_) {
    sampleAfterEnd(t_s, out);
  } else if (kind_ == Kind::kClosedForm) {
    sampleClosedForm(t_s, out);
  } else {
    sampleNumeric(t_s, out);
  }
}

void ZmpPlan::sampleAfterEnd(double t_s, ZmpPlanSample& out) const {
  const Eigen::Vector4d xbar = expm4(Acl_final_ * (t_s - t_final_)) * xbar_final_;
  out.S = S_final_;
  out.s1.setZero();
  out.s0 = 0.0;
  out.K = K_final_;
  out.k_ff.setZero();
  out.x_d = xbar + x_bar_origin_;
  out.u_d = -K_final_ * xbar;
  out.y_d = x_bar_origin_.head<2>();
  out.com_height_m = z_final_m_;
  out.com_height_ddot_mps2 = zdd_final_mps2_;
}

void ZmpPlan::sampleClosedForm(double t_s, ZmpPlanSample& out) const {
  // Segment j with t_j <= t < t_j+1 (t < t_final_ here).
  std::size_t j =
      static_cast<std::size_t>(std::upper_bound(knot_times_s_.begin(), knot_times_s_.end(), t_s) - knot_times_s_.begin());
  j = (j == 0) ? 0 : j - 1;
  if (j >= segments_.size()) j = segments_.size() - 1;
  const Segment& g = segments_[j];
  const double tau = t_s - g.t_begin_s;
  const double sigma = g.duration_s - tau;
  const Eigen::Matrix4d E_sigma = expm4(Acl_final_ * sigma);
  const Eigen::Matrix4d E_tau = expm4(Acl_final_ * tau);
  const Eigen::Vector4d e = E_sigma.transpose() * g.c;
  const Eigen::Vector2d ybar = g.ybar_end + g.ybar_rate * sigma;
  out.S = S_final_;
  out.s1 = g.P0 + g.P1 * sigma + e;
  out.s0 = g.s0_end + sigma * (g.q0 + sigma * (g.q1 / 2.0 + sigma * g.q2 / 3.0)) -
           2.0 * (g.alpha_c.dot(e - g.c) + sigma * g.alpha_e.dot(e)) - g.cYc + e.dot(Y_ * e);
  const Eigen::Vector4d xbar = g.m0 + g.m1 * tau + M_ * e + E_tau * g.d;
  const Eigen::Vector2d w = g.w0 + g.w1 * sigma + 0.5 * e.tail<2>();
  out.K = K_final_;
  out.k_ff = R1inv_ * w;
  out.x_d = xbar + x_bar_origin_;
  out.u_d = -K_final_ * xbar - out.k_ff;
  out.y_d = ybar + x_bar_origin_.head<2>();
  out.com_height_m = z_final_m_;
  out.com_height_ddot_mps2 = 0.0;
}

void ZmpPlan::interpolateValue(std::size_t i, double t_s, Eigen::Matrix4d& S, Eigen::Vector4d& s1, double& s0) const {
  const Node& a = grid_[i];
  const Node& b = grid_[i + 1];
  const double h = b.t_s - a.t_s;
  const double th = (t_s - a.t_s) / h;
  const double th2 = th * th, th3 = th2 * th;
  const double h00 = 2 * th3 - 3 * th2 + 1, h10 = (th3 - 2 * th2 + th) * h, h01 = -2 * th3 + 3 * th2,
               h11 = (th3 - th2) * h;
  S = h00 * a.S + h10 * a.dS + h01 * b.S + h11 * b.dS;
  s1 = h00 * a.s1 + h10 * a.ds1 + h01 * b.s1 + h11 * b.ds1;
  s0 = h00 * a.s0 + h10 * a.ds0 + h01 * b.s0 + h11 * b.ds0;
}

void ZmpPlan::sampleNumeric(double t_s, ZmpPlanSample& out) const {
  // Interval i with t_i <= t < t_i+1.
  auto it = std::upper_bound(grid_.begin(), grid_.end(), t_s, [](double t, const Node& n) { return t < n.t_s; });
  std::size_t i = static_cast<std::size_t>(it - grid_.begin());
  i = (i == 0) ? 0 : i - 1;
  if (i + 1 >= grid_.size()) i = grid_.size() - 2;
  interpolateValue(i, t_s, out.S, out.s1, out.s0);
  const Node& a = grid_[i];
  const Node& b = grid_[i + 1];
  const double h = b.t_s - a.t_s;
  const double th = (t_s - a.t_s) / h;
  const double th2 = th * th, th3 = th2 * th;
  const Eigen::Vector4d xbar = (2 * th3 - 3 * th2 + 1) * a.xbar + (th3 - 2 * th2 + th) * h * a.dxbar +
                               (-2 * th3 + 3 * th2) * b.xbar + (th3 - th2) * h * b.dxbar;
  double z, zdd;
  const double hf = heightFactor(t_s, z, zdd);
  const Eigen::Vector2d y_d = zmpReference(t_s);
  const Eigen::Vector2d ybar = y_d - x_bar_origin_.head<2>();
  const Eigen::Matrix2d R1 = hf * hf * Q_ + R_;
  const Eigen::Matrix2d R1inv = R1.inverse();
  Eigen::Matrix<double, 2, 4> NBS = out.S.bottomRows<2>();  // N' + B'S, N' = [-h Q, 0]
  NBS.leftCols<2>() -= hf * Q_;
  out.K = R1inv * NBS;
  out.k_ff = R1inv * (0.5 * out.s1.tail<2>() + hf * Q_ * ybar);
  out.x_d = xbar + x_bar_origin_;
  out.u_d = -out.K * xbar - out.k_ff;
  out.y_d = y_d;
  out.com_height_m = z;
  out.com_height_ddot_mps2 = zdd;
}

}  // namespace locoqp
