#include "locoqp/planning/zmp_planner.hpp"

#include <Eigen/Cholesky>
#include <Eigen/Eigenvalues>
#include <Eigen/LU>
#include <algorithm>
#include <cmath>
#include <stdexcept>
#include <string>

#include "locoqp/planning/riccati.hpp"

namespace locoqp {

namespace {

using Mat24 = Eigen::Matrix<double, 2, 4>;
using Mat42 = Eigen::Matrix<double, 4, 2>;

Eigen::Matrix4d matA() {
  Eigen::Matrix4d A = Eigen::Matrix4d::Zero();
  A.topRightCorner<2, 2>().setIdentity();
  return A;
}

Mat42 matB() {
  Mat42 B = Mat42::Zero();
  B.bottomRows<2>().setIdentity();
  return B;
}

void checkWeights(const ZmpPlannerSettings& s) {
  if (!s.Q.allFinite()) throw std::invalid_argument("Q: entries must be finite");
  if (!s.R.allFinite()) throw std::invalid_argument("R: entries must be finite");
  const double qs = s.Q.cwiseAbs().maxCoeff();
  if ((s.Q - s.Q.transpose()).cwiseAbs().maxCoeff() > 1e-12 * qs)
    throw std::invalid_argument("Q: must be symmetric (2x2)");
  if (!(Eigen::SelfAdjointEigenSolver<Eigen::Matrix2d>(s.Q).eigenvalues().minCoeff() > 0.0))
    throw std::invalid_argument("Q: must be positive definite (2x2 ZMP tracking weight, 1/m^2)");
  const double rs = s.R.cwiseAbs().maxCoeff();
  if ((s.R - s.R.transpose()).cwiseAbs().maxCoeff() > 1e-12 * rs)
    throw std::invalid_argument("R: must be symmetric (2x2)");
  if (rs > 0.0 && Eigen::SelfAdjointEigenSolver<Eigen::Matrix2d>(s.R).eigenvalues().minCoeff() < -1e-14 * rs)
    throw std::invalid_argument("R: must be positive semidefinite (2x2 COM acceleration weight)");
  if (!(std::isfinite(s.gravity_mps2) && s.gravity_mps2 > 0.0))
    throw std::invalid_argument("gravity: expected a finite value > 0 (m/s^2)");
  if (!(std::isfinite(s.max_step_s) && s.max_step_s > 0.0))
    throw std::invalid_argument("max_step: expected a finite value > 0 (s)");
}

// LQR data of the COM-ZMP model at the height factor h = z / (z_ddot + g).
struct Lqr {
  Eigen::Matrix4d S, Acl;
  Mat24 K;
  Eigen::Matrix2d R1inv;
};

Lqr infiniteHorizon(double h, const Eigen::Matrix2d& Q, const Eigen::Matrix2d& R) {
  const Eigen::Matrix4d A = matA();
  const Mat42 B = matB();
  Eigen::Matrix4d Q1 = Eigen::Matrix4d::Zero();
  Q1.topLeftCorner<2, 2>() = Q;
  Mat42 N = Mat42::Zero();
  N.topRows<2>() = -h * Q;  // C'QD
  const Eigen::Matrix2d R1 = h * h * Q + R;
  Lqr l;
  l.S = solveContinuousAre4(A, B, Q1, R1, N);
  l.R1inv = R1.inverse();
  l.K = l.R1inv * (N.transpose() + B.transpose() * l.S);
  l.Acl = A - B * l.K;
  return l;
}

}  // namespace

ZmpPlanner::ZmpPlanner(double com_height_m, const ZmpPlannerSettings& settings)
    : com_height_m_(com_height_m), settings_(settings) {
  if (!(std::isfinite(com_height_m) && com_height_m > 0.0))
    throw std::invalid_argument("com_height: expected a finite height > 0 (m), got " + std::to_string(com_height_m));
  checkWeights(settings_);
  settings_.Q = 0.5 * (settings_.Q + settings_.Q.transpose());
  settings_.R = 0.5 * (settings_.R + settings_.R.transpose());
  const Lqr l = infiniteHorizon(com_height_m_ / settings_.gravity_mps2, settings_.Q, settings_.R);
  S_ = l.S;
  K_ = l.K;
}

void ZmpPlanner::initBase(ZmpPlan& plan, const Eigen::VectorXd& times_s, const Eigen::Matrix2Xd& zmp_knots_m,
                          const Eigen::Vector4d& x0) const {
  const Eigen::Index n = times_s.size();
  if (n < 2) throw std::invalid_argument("times: expected at least 2 knot times");
  if (zmp_knots_m.cols() != n)
    throw std::invalid_argument("zmp_knots: expected one 2-D knot per time (" + std::to_string(n) + "), got " +
                                std::to_string(zmp_knots_m.cols()));
  for (Eigen::Index k = 0; k < n; ++k) {
    if (!std::isfinite(times_s(k))) throw std::invalid_argument("times: values must be finite");
    if (k > 0 && !(times_s(k) > times_s(k - 1)))
      throw std::invalid_argument("times: must be strictly increasing (times[" + std::to_string(k) +
                                  "] <= times[" + std::to_string(k - 1) + "])");
  }
  if (!zmp_knots_m.allFinite()) throw std::invalid_argument("zmp_knots: values must be finite");
  if (!x0.allFinite()) throw std::invalid_argument("x0: values must be finite");
  plan.Q_ = settings_.Q;
  plan.R_ = settings_.R;
  plan.gravity_mps2_ = settings_.gravity_mps2;
  plan.knot_times_s_.assign(times_s.data(), times_s.data() + n);
  plan.zmp_knots_m_ = zmp_knots_m;
  plan.t_start_ = times_s(0);
  plan.t_final_ = times_s(n - 1);
  plan.x_bar_origin_ << zmp_knots_m.col(n - 1), 0.0, 0.0;
}

ZmpPlan ZmpPlanner::plan(const Eigen::VectorXd& times_s, const Eigen::Matrix2Xd& zmp_knots_m,
                         const Eigen::Vector4d& x0) const {
  ZmpPlan p;
  initBase(p, times_s, zmp_knots_m, x0);
  p.kind_ = ZmpPlan::Kind::kClosedForm;
  p.height_ = ComHeightTrajectory(com_height_m_);
  const Eigen::Matrix2d& Q = settings_.Q;
  const double h = com_height_m_ / settings_.gravity_mps2;
  const Eigen::Matrix2d R1inv = (h * h * Q + settings_.R).inverse();
  const Eigen::Matrix4d Acl = matA() - matB() * K_;
  const Eigen::Matrix4d Ainv = Acl.inverse();
  const Eigen::Matrix4d ATinv = Ainv.transpose();
  Eigen::Matrix4d G = Eigen::Matrix4d::Zero();
  G.bottomRightCorner<2, 2>() = 0.25 * R1inv;  // B R1^-1 B' / 4
  const Eigen::Matrix4d Y = solveContinuousLyapunov4(Acl, -G);
  p.S_final_ = S_;
  p.K_final_ = K_;
  p.Acl_final_ = Acl;
  p.h_final_ = h;
  p.z_final_m_ = com_height_m_;
  p.zdd_final_mps2_ = 0.0;
  p.R1inv_ = R1inv;
  p.Y_ = Y;
  p.M_ = -2.0 * Y;
  // F = 2 (C - D K)' Q with C = [I 0], D = -h I.
  Mat24 CmDK = h * K_;
  CmDK.leftCols<2>() += Eigen::Matrix2d::Identity();
  const Mat42 F = 2.0 * CmDK.transpose() * Q;

  const Eigen::Index n = times_s.size();
  const Eigen::Vector2d y_f = zmp_knots_m.col(n - 1);
  p.segments_.resize(static_cast<std::size_t>(n - 1));
  std::vector<Eigen::Matrix4d> E_T(static_cast<std::size_t>(n - 1));
  std::vector<Eigen::Vector4d> e_T(static_cast<std::size_t>(n - 1));
  // Backward sweep: s1, s0 at the segment ends.
  Eigen::Vector4d s1_next = Eigen::Vector4d::Zero();
  double s0_next = 0.0;
  for (Eigen::Index jj = n - 2; jj >= 0; --jj) {
    const std::size_t j = static_cast<std::size_t>(jj);
    ZmpPlan::Segment& g = p.segments_[j];
    const double T = times_s(jj + 1) - times_s(jj);
    g.t_begin_s = times_s(jj);
    g.duration_s = T;
    const Eigen::Vector2d a = zmp_knots_m.col(jj + 1) - y_f;
    const Eigen::Vector2d b = (zmp_knots_m.col(jj) - zmp_knots_m.col(jj + 1)) / T;
    g.ybar_end = a;
    g.ybar_rate = b;
    g.P1 = ATinv * (F * b);
    g.P0 = ATinv * (g.P1 + F * a);
    g.c = s1_next - g.P0;
    g.w0 = 0.5 * g.P0.tail<2>() + h * Q * a;
    g.w1 = 0.5 * g.P1.tail<2>() + h * Q * b;
    Eigen::Vector4d v0 = Eigen::Vector4d::Zero(), v1 = Eigen::Vector4d::Zero();
    v0.tail<2>() = 0.5 * R1inv * g.w0;
    v1.tail<2>() = 0.5 * R1inv * g.w1;
    g.alpha_e = Ainv * v1;
    g.alpha_c = Ainv * v0 - Ainv * g.alpha_e;
    g.q0 = a.dot(Q * a) - g.w0.dot(R1inv * g.w0);
    g.q1 = 2.0 * (a.dot(Q * b) - g.w0.dot(R1inv * g.w1));
    g.q2 = b.dot(Q * b) - g.w1.dot(R1inv * g.w1);
    g.cYc = g.c.dot(Y * g.c);
    g.s0_end = s0_next;
    E_T[j] = expm4(Acl * T);
    const Eigen::Vector4d e = E_T[j].transpose() * g.c;
    e_T[j] = e;
    s1_next = g.P0 + g.P1 * T + e;
    s0_next = s0_next + T * (g.q0 + T * (g.q1 / 2.0 + T * g.q2 / 3.0)) -
              2.0 * (g.alpha_c.dot(e - g.c) + T * g.alpha_e.dot(e)) - g.cYc + e.dot(Y * e);
  }
  // Forward sweep: the closed-loop nominal state.
  Eigen::Vector4d xbar = x0 - p.x_bar_origin_;
  for (std::size_t j = 0; j < p.segments_.size(); ++j) {
    ZmpPlan::Segment& g = p.segments_[j];
    const double T = g.duration_s;
    Eigen::Vector4d g0 = Eigen::Vector4d::Zero(), g1 = Eigen::Vector4d::Zero();
    g0.tail<2>() = -R1inv * (g.w0 + g.w1 * T);
    g1.tail<2>() = R1inv * g.w1;
    g.m1 = -Ainv * g1;
    g.m0 = Ainv * (g.m1 - g0);
    g.d = xbar - g.m0 - p.M_ * e_T[j];
    xbar = g.m0 + g.m1 * T + p.M_ * g.c + E_T[j] * g.d;
  }
  p.xbar_final_ = xbar;
  return p;
}

ZmpPlan ZmpPlanner::plan(const Eigen::VectorXd& times_s, const Eigen::Matrix2Xd& zmp_knots_m,
                         const Eigen::Vector4d& x0, const ComHeightTrajectory& height) const {
  ZmpPlan p;
  initBase(p, times_s, zmp_knots_m, x0);
  p.kind_ = ZmpPlan::Kind::kNumeric;
  p.height_ = height;
  const double t0 = p.t_start_, tf = p.t_final_;
  const double g = settings_.gravity_mps2;
  if (!height.isConstant()) {
    const double tol = 1e-9 * (1.0 + std::abs(tf));
    if (height.startTime() > t0 + tol || height.endTime() < tf - tol)
      throw std::invalid_argument("height_times: the height trajectory must cover the plan horizon [" +
                                  std::to_string(t0) + ", " + std::to_string(tf) + "] s");
    double zmin, zddmin;
    height.bounds(zmin, zddmin);
    if (!(zmin > 0.0)) throw std::invalid_argument("height: the interpolated COM height must stay > 0 (m)");
    if (!(zddmin + g > 0.0))
      throw std::invalid_argument("height_ddot: z_ddot + g must stay > 0 (the COM cannot fall faster than gravity)");
  }
  const Eigen::Matrix2d& Q = settings_.Q;
  const Eigen::Matrix2d& R = settings_.R;
  double zf, zdf;
  const double hf = p.heightFactor(tf, zf, zdf);
  const Lqr lf = infiniteHorizon(hf, Q, R);
  p.S_final_ = lf.S;
  p.K_final_ = lf.K;
  p.Acl_final_ = lf.Acl;
  p.h_final_ = hf;
  p.z_final_m_ = zf;
  p.zdd_final_mps2_ = zdf;
  const Eigen::Vector2d y_f = p.x_bar_origin_.head<2>();

  // Grid: every ZMP knot and height knot inside the horizon, intervals split into equal steps <= max_step.
  std::vector<double> breaks(p.knot_times_s_);
  for (double th : height.knotTimes())
    if (th > t0 && th < tf) breaks.push_back(th);
  std::sort(breaks.begin(), breaks.end());
  std::vector<double> nodes;
  nodes.reserve(static_cast<std::size_t>((tf - t0) / settings_.max_step_s) + breaks.size() + 2);
  nodes.push_back(breaks.front());
  for (std::size_t k = 1; k < breaks.size(); ++k) {
    const double len = breaks[k] - nodes.back();
    if (len <= 1e-9) continue;
    const int m = std::max(1, static_cast<int>(std::ceil(len / settings_.max_step_s - 1e-9)));
    const double a = nodes.back();
    for (int i = 1; i < m; ++i) nodes.push_back(a + len * i / m);
    nodes.push_back(breaks[k]);
  }
  nodes.back() = tf;

  // d/dt of (S, s1, s0) (backward Riccati, linear and constant equations).
  auto value_rhs = [&](double t, const Eigen::Matrix4d& S, const Eigen::Vector4d& s1, Eigen::Matrix4d& dS,
                       Eigen::Vector4d& ds1, double& ds0) {
    double z, zdd;
    const double h = p.heightFactor(t, z, zdd);
    const Eigen::Vector2d ybar = p.zmpReference(t) - y_f;
    const Eigen::Matrix2d R1inv = (h * h * Q + R).inverse();
    Mat24 NBS = S.bottomRows<2>();
    NBS.leftCols<2>() -= h * Q;
    const Mat24 K = R1inv * NBS;
    Eigen::Matrix4d SA = Eigen::Matrix4d::Zero();
    SA.rightCols<2>() = S.leftCols<2>();
    dS = -(SA + SA.transpose() - NBS.transpose() * K);
    dS.topLeftCorner<2, 2>() -= Q;
    // -(A - BK)' s1 + 2 (C + h K)' Q ybar
    Eigen::Vector4d Acl_t_s1;
    Acl_t_s1.head<2>().setZero();
    Acl_t_s1.tail<2>() = s1.head<2>();
    Acl_t_s1 -= K.transpose() * s1.tail<2>();
    const Eigen::Vector2d Qy = Q * ybar;
    ds1 = -Acl_t_s1 + 2.0 * h * K.transpose() * Qy;
    ds1.head<2>() += 2.0 * Qy;
    const Eigen::Vector2d w = 0.5 * s1.tail<2>() + h * Qy;
    ds0 = -ybar.dot(Qy) + w.dot(R1inv * w);
  };

  const std::size_t nn = nodes.size();
  p.grid_.resize(nn);
  {
    ZmpPlan::Node& last = p.grid_[nn - 1];
    last.t_s = tf;
    last.S = lf.S;
    last.s1.setZero();
    last.s0 = 0.0;
    value_rhs(tf, last.S, last.s1, last.dS, last.ds1, last.ds0);
  }
  for (std::size_t i = nn - 1; i > 0; --i) {
    const ZmpPlan::Node& b = p.grid_[i];
    ZmpPlan::Node& a = p.grid_[i - 1];
    const double t = b.t_s, dt = nodes[i - 1] - t;  // dt < 0
    Eigen::Matrix4d k2S, k3S, k4S;
    Eigen::Vector4d k2s, k3s, k4s;
    double k2o, k3o, k4o;
    value_rhs(t + 0.5 * dt, b.S + 0.5 * dt * b.dS, b.s1 + 0.5 * dt * b.ds1, k2S, k2s, k2o);
    value_rhs(t + 0.5 * dt, b.S + 0.5 * dt * k2S, b.s1 + 0.5 * dt * k2s, k3S, k3s, k3o);
    value_rhs(t + dt, b.S + dt * k3S, b.s1 + dt * k3s, k4S, k4s, k4o);
    a.t_s = nodes[i - 1];
    a.S = b.S + dt / 6.0 * (b.dS + 2.0 * k2S + 2.0 * k3S + k4S);
    a.S = 0.5 * (a.S + a.S.transpose()).eval();
    a.s1 = b.s1 + dt / 6.0 * (b.ds1 + 2.0 * k2s + 2.0 * k3s + k4s);
    a.s0 = b.s0 + dt / 6.0 * (b.ds0 + 2.0 * k2o + 2.0 * k3o + k4o);
    value_rhs(a.t_s, a.S, a.s1, a.dS, a.ds1, a.ds0);
  }

  // Forward closed-loop rollout, x_bar_dot = A x_bar + B u, u = -K x_bar - k_ff, with S, s1 Hermite-interpolated.
  auto state_rhs = [&](std::size_t i, double t, const Eigen::Vector4d& xbar) -> Eigen::Vector4d {
    Eigen::Matrix4d S;
    Eigen::Vector4d s1;
    double s0;
    p.interpolateValue(i, t, S, s1, s0);
    double z, zdd;
    const double h = p.heightFactor(t, z, zdd);
    const Eigen::Vector2d ybar = p.zmpReference(t) - y_f;
    const Eigen::Matrix2d R1inv = (h * h * Q + R).inverse();
    Mat24 NBS = S.bottomRows<2>();
    NBS.leftCols<2>() -= h * Q;
    const Eigen::Vector2d u = -R1inv * (NBS * xbar + 0.5 * s1.tail<2>() + h * Q * ybar);
    Eigen::Vector4d dx;
    dx << xbar.tail<2>(), u;
    return dx;
  };
  p.grid_[0].xbar = x0 - p.x_bar_origin_;
  p.grid_[0].dxbar = state_rhs(0, p.grid_[0].t_s, p.grid_[0].xbar);
  for (std::size_t i = 0; i + 1 < nn; ++i) {
    ZmpPlan::Node& a = p.grid_[i];
    ZmpPlan::Node& b = p.grid_[i + 1];
    const double dt = b.t_s - a.t_s, tm = a.t_s + 0.5 * dt;
    const Eigen::Vector4d k1 = a.dxbar;
    const Eigen::Vector4d k2 = state_rhs(i, tm, a.xbar + 0.5 * dt * k1);
    const Eigen::Vector4d k3 = state_rhs(i, tm, a.xbar + 0.5 * dt * k2);
    const Eigen::Vector4d k4 = state_rhs(i, b.t_s, a.xbar + dt * k3);
    b.xbar = a.xbar + dt / 6.0 * (k1 + 2.0 * k2 + 2.0 * k3 + k4);
    b.dxbar = state_rhs(i, b.t_s, b.xbar);
  }
  p.xbar_final_ = p.grid_[nn - 1].xbar;
  return p;
}

ZmpPlan ZmpPlanner::balance(const Eigen::Vector2d& zmp_target_m, const Eigen::Vector4d& x0, double start_time_s) const {
  if (!zmp_target_m.allFinite()) throw std::invalid_argument("zmp_target: values must be finite");
  if (!x0.allFinite()) throw std::invalid_argument("x0: values must be finite");
  if (!std::isfinite(start_time_s)) throw std::invalid_argument("start_time: must be finite");
  ZmpPlan p;
  p.kind_ = ZmpPlan::Kind::kBalance;
  p.Q_ = settings_.Q;
  p.R_ = settings_.R;
  p.gravity_mps2_ = settings_.gravity_mps2;
  p.height_ = ComHeightTrajectory(com_height_m_);
  p.t_start_ = p.t_final_ = start_time_s;
  p.knot_times_s_ = {start_time_s};
  p.zmp_knots_m_ = zmp_target_m;
  p.x_bar_origin_ << zmp_target_m, 0.0, 0.0;
  const double h = com_height_m_ / settings_.gravity_mps2;
  p.S_final_ = S_;
  p.K_final_ = K_;
  p.Acl_final_ = matA() - matB() * K_;
  p.h_final_ = h;
  p.z_final_m_ = com_height_m_;
  p.zdd_final_mps2_ = 0.0;
  p.R1inv_ = (h * h * settings_.Q + settings_.R).inverse();
  p.xbar_final_ = x0 - p.x_bar_origin_;
  return p;
}

ZmpPlan ZmpPlanner::balance(const Eigen::Vector2d& zmp_target_m, double start_time_s) const {
  Eigen::Vector4d x0;
  x0 << zmp_target_m, 0.0, 0.0;
  return balance(zmp_target_m, x0, start_time_s);
}

}  // namespace locoqp
