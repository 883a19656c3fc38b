#pragma once
/// @file
/// The result of ZMP planning: the time-varying LQR solution (S, s1, s0, K, k_ff) and the nominal COM
/// trajectory, evaluable at any time t >= startTime() without allocating (one call per 1 kHz tick).
///
/// Built by ZmpPlanner (see zmp_planner.hpp for the model, the cost and the derivation). Three kinds:
///  - closed form (constant COM height): S constant, s1/s0/x_d evaluated exactly per segment of the
///    piecewise-linear y_d, two 4x4 matrix exponentials per sample (about a microsecond);
///  - numeric (known COM height z(t)): S, s1, s0 integrated backward and x_d forward by RK4 on a grid
///    aligned with every ZMP and height knot, stored with their time derivatives and evaluated by
///    cubic Hermite interpolation (O(h^4), the order of RK4);
///  - balance: the infinite-horizon LQR about a fixed ZMP target k (S the ARE solution, s1 = 0, s0 = 0).
///
/// Beyond endTime() a walking plan continues as the balance plan about its final ZMP y_d(t_f), with the
/// final COM height held: S = Q_f (the ARE solution at t_f), s1 = 0, s0 = 0, and the nominal state
/// decays as x_bar(t) = exp((A - B K_f)(t - t_f)) x_bar(t_f). This is exact: with Q_f = S_inf and
/// x_bar measured from [y_d(t_f); 0] the finite-horizon problem is the infinite-horizon one stopped at t_f.

#include <Eigen/Core>
#include <vector>

#include "locoqp/planning/com_height_trajectory.hpp"
#include "locoqp/planning/zmp_plan_sample.hpp"

namespace locoqp {

class ZmpPlanner;

class ZmpPlan {
 public:
  enum class Kind { kClosedForm, kNumeric, kBalance };

  /// Fills `out` with the plan at time t_s (s). Allocation-free. Throws std::invalid_argument when t_s is
  /// not finite or before startTime() (the plan is undefined there; nothing is clamped).
  void sample(double t_s, ZmpPlanSample& out) const;

  /// Piecewise-linear ZMP reference y_d(t) in W (m); y_d(t_f) beyond the horizon. Allocation-free.
  Eigen::Vector2d zmpReference(double t_s) const;

  Kind kind() const { return kind_; }
  double startTime() const { return t_start_; }
  /// End of the horizon t_f (s); +infinity for a balance plan.
  double endTime() const;
  double duration() const { return endTime() - t_start_; }
  /// Origin of x_bar: [y_d(t_f); 0] for a walking plan, [k; 0] for balance (m, m/s).
  const Eigen::Vector4d& xBarOrigin() const { return x_bar_origin_; }
  const Eigen::Matrix2d& Q() const { return Q_; }
  const Eigen::Matrix2d& R() const { return R_; }
  double gravity() const { return gravity_mps2_; }
  /// Terminal cost Q_f = the algebraic Riccati solution at t_f (4x4).
  const Eigen::Matrix4d& terminalCost() const { return S_final_; }
  const std::vector<double>& knotTimes() const { return knot_times_s_; }
  const Eigen::Matrix2Xd& zmpKnots() const { return zmp_knots_m_; }
  /// Number of integration grid nodes (numeric plans; 0 otherwise).
  std::size_t numGridNodes() const { return grid_.size(); }

 private:
  friend class ZmpPlanner;
  ZmpPlan() = default;

  // One segment [t_j, t_j + T_j] of a closed-form plan; sigma = t_j + T_j - t is the time to go.
  struct Segment {
    double t_begin_s = 0.0, duration_s = 0.0;
    Eigen::Vector2d ybar_end, ybar_rate;  // y_bar_d = ybar_end + ybar_rate * sigma
    Eigen::Vector4d P0, P1, c;            // s1 = P0 + P1 sigma + E(sigma)' c
    Eigen::Vector2d w0, w1;               // w = B's1/2 + h Q y_bar_d = w0 + w1 sigma + B'E(sigma)'c / 2
    Eigen::Vector4d m0, m1, d;            // x_bar = m0 + m1 tau + M E(sigma)' c + E(tau) d
    Eigen::Vector4d alpha_c, alpha_e;     // s0 cross-term coefficients
    double q0 = 0, q1 = 0, q2 = 0, cYc = 0, s0_end = 0;
  };
  // One node of a numeric plan; derivatives are d/dt.
  struct Node {
    double t_s = 0.0;
    Eigen::Matrix4d S, dS;
    Eigen::Vector4d s1, ds1, xbar, dxbar;
    double s0 = 0.0, ds0 = 0.0;
  };

  void sampleAfterEnd(double t_s, ZmpPlanSample& out) const;
  void sampleClosedForm(double t_s, ZmpPlanSample& out) const;
  void sampleNumeric(double t_s, ZmpPlanSample& out) const;
  // Numeric plans: S, s1, s0 at t by Hermite interpolation in grid interval i.
  void interpolateValue(std::size_t i, double t_s, Eigen::Matrix4d& S, Eigen::Vector4d& s1, double& s0) const;
  // COM-ZMP factor h = z / (z_ddot + g) and the heights at t.
  double heightFactor(double t_s, double& z_m, double& zdd_mps2) const;
  void fillCommon(double t_s, ZmpPlanSample& out) const;

  Kind kind_ = Kind::kBalance;
  double t_start_ = 0.0, t_final_ = 0.0;  // t_final_: end of the segments/grid (== t_start_ for balance)
  Eigen::Vector4d x_bar_origin_ = Eigen::Vector4d::Zero();
  Eigen::Matrix2d Q_ = Eigen::Matrix2d::Identity(), R_ = Eigen::Matrix2d::Zero();
  double gravity_mps2_ = 9.81;
  ComHeightTrajectory height_;
  std::vector<double> knot_times_s_;
  Eigen::Matrix2Xd zmp_knots_m_;

  // Final (and, for constant height, the whole-horizon) LQR: S, gain, closed loop, at the final height.
  Eigen::Matrix4d S_final_ = Eigen::Matrix4d::Zero();
  Eigen::Matrix<double, 2, 4> K_final_ = Eigen::Matrix<double, 2, 4>::Zero();
  Eigen::Matrix4d Acl_final_ = Eigen::Matrix4d::Zero();
  double h_final_ = 0.0, z_final_m_ = 1.0, zdd_final_mps2_ = 0.0;
  Eigen::Vector4d xbar_final_ = Eigen::Vector4d::Zero();

  // Closed form.
  Eigen::Matrix2d R1inv_ = Eigen::Matrix2d::Zero();   // (D'QD + R)^-1
  Eigen::Matrix4d M_ = Eigen::Matrix4d::Zero(), Y_ = Eigen::Matrix4d::Zero();
  std::vector<Segment> segments_;

  // Numeric.
  std::vector<Node> grid_;
};

}  // namespace locoqp
