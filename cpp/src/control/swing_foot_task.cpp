// Swing-foot task-space PD (see swing_foot_task.hpp). Eigen only: the frame kinematics come from
// RobotDynamics, computed on the tick already.
#include "locoqp/control/swing_foot_task.hpp"

#include <Eigen/Cholesky>
#include <Eigen/Eigenvalues>
#include <Eigen/Geometry>

#include <algorithm>
#include <cmath>
#include <sstream>
#include <stdexcept>

namespace locoqp {

namespace {

[[noreturn]] void fail(const std::string& what) { throw std::invalid_argument("SwingFootTask: " + what); }

/// log3 of a rotation matrix: the rotation vector (axis * angle, angle in [0, pi]).
Eigen::Vector3d log3(const Eigen::Matrix3d& R) {
  const Eigen::AngleAxisd aa(R);
  return aa.angle() * aa.axis();
}

}  // namespace

void SwingFootTaskParams::validate() const {
  if (!(kp >= 0.0) || !std::isfinite(kp)) fail("params.kp must be finite and >= 0");
  if (!(kd >= 0.0) || !std::isfinite(kd)) fail("params.kd must be finite and >= 0");
  if (!(damping > 0.0) || !std::isfinite(damping)) fail("params.damping must be finite and > 0");
  if (!(singular_damping >= 0.0) || !std::isfinite(singular_damping)) fail("params.singular_damping must be finite and >= 0");
  if (!(singular_value_threshold > 0.0) || !std::isfinite(singular_value_threshold))
    fail("params.singular_value_threshold must be finite and > 0");
  if (!(max_linear_acceleration_mps2 > 0.0)) fail("params.max_linear_acceleration_mps2 must be > 0 (+inf: no bound)");
}

SwingFootTask::SwingFootTask(const RobotModel& model, int body, const Eigen::Vector3d& p_FS_m,
                             const std::vector<int>& leg_v_indices, const SwingFootTaskParams& params)
    : body_(body), p_FS_(p_FS_m), leg_v_(leg_v_indices) {
  if (body < 0 || body >= model.num_contact_bodies()) {
    std::ostringstream msg;
    msg << "body = " << body << " is not a contact body index of the model (0.." << model.num_contact_bodies() - 1 << ")";
    fail(msg.str());
  }
  if (!p_FS_m.allFinite()) fail("p_FS_m has a non-finite entry");
  if (leg_v_.size() != 6) {
    std::ostringstream msg;
    msg << "leg_v_indices has " << leg_v_.size() << " entries, expected 6 (a six-joint leg)";
    fail(msg.str());
  }
  std::vector<int> sorted = leg_v_;
  std::sort(sorted.begin(), sorted.end());
  if (std::adjacent_find(sorted.begin(), sorted.end()) != sorted.end()) fail("leg_v_indices has a repeated entry");
  for (int i : leg_v_) {
    if (i < 6 || i >= model.nv()) {
      std::ostringstream msg;
      msg << "leg_v_indices entry " << i << " is not an actuated joint's index into v (6.." << model.nv() - 1 << ")";
      fail(msg.str());
    }
    leg_q_.push_back(model.actuated_q_index()[i - 6]);
  }
  setParams(params);
  J_S_.setZero(6, model.nv());
  J_leg_.setZero();
  V_.setZero();
  Jdv_.setZero();
}

void SwingFootTask::setParams(const SwingFootTaskParams& params) {
  params.validate();
  params_ = params;
}

void SwingFootTask::apply(const RobotDynamics& dyn, const Eigen::Ref<const Eigen::VectorXd>& q,
                          const Eigen::Ref<const Eigen::VectorXd>& v, const SwingFootReference& ref,
                          Eigen::Ref<Eigen::VectorXd> q_des, Eigen::Ref<Eigen::VectorXd> v_des,
                          Eigen::Ref<Eigen::VectorXd> a_des) {
  const Eigen::Matrix3d& R = dyn.contact_body_rotation(body_);
  const Eigen::Vector3d r = R * p_FS_;  // F's origin to S, in W
  const Eigen::Vector3d p = dyn.contact_body_position(body_) + r;
  // J_S: v_S = v_F + w x r  ->  rows 0-2 = J_lin - [r]x J_ang.
  const auto& J6 = dyn.contact_body_jacobian(body_);
  J_S_ = J6;
  // ([r]x J_ang)_row0 = -r_z J_ang,y + r_y J_ang,z, and cyclically.
  J_S_.row(0).noalias() -= r.y() * J6.row(5) - r.z() * J6.row(4);
  J_S_.row(1).noalias() -= r.z() * J6.row(3) - r.x() * J6.row(5);
  J_S_.row(2).noalias() -= r.x() * J6.row(4) - r.y() * J6.row(3);
  const auto V_F = dyn.contact_body_twists().col(body_);
  const auto A_F = dyn.contact_body_bias_accelerations().col(body_);
  const Eigen::Vector3d w = V_F.tail<3>();
  const Eigen::Vector3d dw = A_F.tail<3>();
  V_.head<3>() = V_F.head<3>() + w.cross(r);
  V_.tail<3>() = w;
  Jdv_.head<3>() = A_F.head<3>() + dw.cross(r) + w.cross(w.cross(r));
  Jdv_.tail<3>() = dw;

  Eigen::Matrix<double, 6, 1> e, V_des, rhs;
  e.head<3>() = ref.p_WS - p;
  e.tail<3>() = log3(ref.R_WF * R.transpose());
  V_des << ref.v_WS, ref.w_WF;
  Eigen::Matrix<double, 6, 1> fb = params_.kp * e + params_.kd * (V_des - V_);
  const double n_fb = fb.head<3>().norm();
  if (n_fb > params_.max_linear_acceleration_mps2) fb *= params_.max_linear_acceleration_mps2 / n_fb;
  rhs << ref.a_WS, ref.dw_WF;
  rhs += fb - Jdv_;
  // J_rest a_rest = J_S a_des - J_leg a_des_leg
  rhs.noalias() -= J_S_ * a_des;
  for (int k = 0; k < 6; ++k) {
    J_leg_.col(k) = J_S_.col(leg_v_[k]);
    rhs.noalias() += J_leg_.col(k) * a_des[leg_v_[k]];
  }
  // damped least squares: near a stretched leg (singular J_leg) the joint accelerations stay bounded
  Eigen::Matrix<double, 6, 6> M = J_leg_ * J_leg_.transpose();
  double lambda2 = params_.damping * params_.damping;
  if (params_.singular_damping > 0.0) {  // sigma_min^2 = the smallest eigenvalue of J_leg J_leg'
    const double eps2 = params_.singular_value_threshold * params_.singular_value_threshold;
    // sigma_min^2 >= eps2 exactly when M - eps2 I is positive semi-definite: a Cholesky factorization that succeeds
    // shows it (no extra damping) at a fraction of the eigenvalue solve's cost; only a near-singular leg needs s2.
    Eigen::Matrix<double, 6, 6> shifted = M;
    shifted.diagonal().array() -= eps2;
    if (shifted.llt().info() != Eigen::Success) {
      const Eigen::SelfAdjointEigenSolver<Eigen::Matrix<double, 6, 6>> eig(M, Eigen::EigenvaluesOnly);
      const double s2 = std::max(0.0, eig.eigenvalues()[0]);
      if (s2 < eps2) lambda2 += params_.singular_damping * params_.singular_damping * (1.0 - s2 / eps2);
    }
  }
  last_damping_ = std::sqrt(lambda2);
  M.diagonal().array() += lambda2;
  const Eigen::Matrix<double, 6, 1> x = M.llt().solve(rhs);
  const Eigen::Matrix<double, 6, 1> a_leg = J_leg_.transpose() * x;
  for (int k = 0; k < 6; ++k) {
    q_des[leg_q_[k]] = q[leg_q_[k]];
    v_des[leg_v_[k]] = v[leg_v_[k]];
    a_des[leg_v_[k]] = a_leg[k];
  }
}

}  // namespace locoqp
