#pragma once
/// @file
/// A known COM height trajectory z(t) above the ZMP plane, for the time-varying COM-ZMP model.
///
/// Given knots t_k (s, strictly increasing) with height z_k (m), rate z_dot_k (m/s) and acceleration
/// z_ddot_k (m/s^2), z(t) is the quintic Hermite interpolant on each [t_k, t_k+1]: it matches value,
/// first and second derivative at both ends, so z, z_dot and z_ddot are continuous, and a constant
/// (or any quintic) height is reproduced exactly. Only z and z_ddot enter the ZMP model
/// (D = -z / (z_ddot + g) I); z_dot is needed to make the interpolant C2.
/// Evaluation is allocation-free (binary search over the knots), safe on the control tick.

#include <Eigen/Core>
#include <vector>

namespace locoqp {

class ComHeightTrajectory {
 public:
  /// Constant height z(t) = height_m for all t. Throws std::invalid_argument unless height_m > 0 and finite.
  explicit ComHeightTrajectory(double height_m = 1.0);

  /// Quintic Hermite interpolant through the knots (all vectors of the same size n >= 2).
  /// Throws std::invalid_argument naming the argument when times are not finite and strictly
  /// increasing, sizes differ, a value is not finite, or some z_k <= 0.
  ComHeightTrajectory(const std::vector<double>& times_s, const std::vector<double>& height_m,
                      const std::vector<double>& height_dot_mps, const std::vector<double>& height_ddot_mps2);

  /// z, z_dot, z_ddot at t. Outside [start, end] the end value is held with zero derivatives
  /// (documented extension; the planner checks that its horizon lies inside the knots).
  void evaluate(double t_s, double& z_m, double& zd_mps, double& zdd_mps2) const;

  bool isConstant() const { return times_s_.empty(); }
  double startTime() const;  ///< -inf for a constant height
  double endTime() const;    ///< +inf for a constant height
  /// Smallest z (m) and smallest z_ddot (m/s^2) of the interpolant, sampled densely (for validation).
  void bounds(double& min_height_m, double& min_height_ddot_mps2) const;
  const std::vector<double>& knotTimes() const { return times_s_; }

 private:
  double constant_height_m_ = 1.0;
  std::vector<double> times_s_;
  // Polynomial coefficients per interval in s = (t - t_k) / T_k: z = sum_i coeffs(i) s^i.
  std::vector<Eigen::Matrix<double, 6, 1>> coeffs_;
};

}  // namespace locoqp
