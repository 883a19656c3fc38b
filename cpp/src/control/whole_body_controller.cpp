// The whole-body QP (see whole_body_controller.hpp for the formulation). No Pinocchio header here:
// the dynamics come from RobotDynamics as plain Eigen matrices.
#include "locoqp/control/whole_body_controller.hpp"

#include <algorithm>
#include <cmath>
#include <limits>
#include <sstream>
#include <stdexcept>

namespace locoqp {

namespace {

constexpr double kInf = std::numeric_limits<double>::infinity();

using Clock = std::chrono::steady_clock;

double seconds(Clock::time_point a, Clock::time_point b) { return std::chrono::duration<double>(b - a).count(); }

[[noreturn]] void fail(const std::string& what) { throw std::invalid_argument("WholeBodyController: " + what); }

void checkSize(const char* name, Eigen::Index size, Eigen::Index expected) {
  if (size != expected) {
    std::ostringstream msg;
    msg << name << " has " << size << " entries, expected " << expected;
    fail(msg.str());
  }
}

void checkFinite(const char* name, const Eigen::Ref<const Eigen::VectorXd>& x, Eigen::Index expected) {
  checkSize(name, x.size(), expected);
  if (!x.allFinite()) fail(std::string(name) + " has a non-finite entry (NaN or inf)");
}

void checkNoNan(const char* name, const Eigen::VectorXd& x, Eigen::Index expected) {
  checkSize(name, x.size(), expected);
  if (x.hasNaN()) fail(std::string("params.") + name + " has a NaN entry");
}

}  // namespace

const char* toString(ControllerStatus status) {
  switch (status) {
    case ControllerStatus::Optimal: return "Optimal";
    case ControllerStatus::FallbackLastTorque: return "FallbackLastTorque";
    case ControllerStatus::FallbackGravityPd: return "FallbackGravityPd";
  }
  return "?";
}

// ---- params ---------------------------------------------------------------------------------------

WholeBodyControllerParams WholeBodyControllerParams::defaults(const RobotModel& model) {
  WholeBodyControllerParams p;
  const int nv = model.nv();
  const double unset = std::numeric_limits<double>::quiet_NaN();  // the robot config's (see the header)
  p.posture_weight = Eigen::VectorXd::Constant(nv, unset);
  p.kp = Eigen::VectorXd::Constant(nv, unset);
  p.kd = Eigen::VectorXd::Constant(nv, unset);
  p.tau_max = model.effort_limit();
  for (Eigen::Index i = 0; i < p.tau_max.size(); ++i) {
    if (!(p.tau_max[i] > 0.0)) p.tau_max[i] = kInf;  // effort 0 or missing in the URDF: no limit
  }
  p.tau_min = -p.tau_max;
  p.q_min = model.lower_position_limit();
  p.q_max = model.upper_position_limit();
  return p;
}

void WholeBodyControllerParams::validate(const RobotModel& model) const {
  const int nv = model.nv(), na = model.na(), nq = model.nq();
  checkSize("params.posture_weight", posture_weight.size(), nv);
  checkSize("params.kp", kp.size(), nv);
  checkSize("params.kd", kd.size(), nv);
  if (!posture_weight.allFinite() || (posture_weight.array() <= 0.0).any())
    fail("params.posture_weight must be finite and > 0 in every entry");
  if (!kp.allFinite() || (kp.array() < 0.0).any()) fail("params.kp must be finite and >= 0");
  if (!kd.allFinite() || (kd.array() < 0.0).any()) fail("params.kd must be finite and >= 0");
  if (!(force_weight > 0.0) || !std::isfinite(force_weight)) fail("params.force_weight must be finite and > 0");
  if (!(slack_weight > 0.0) || !std::isfinite(slack_weight)) fail("params.slack_weight must be finite and > 0");
  if (!(slack_bound_mps2 >= 0.0) || !std::isfinite(slack_bound_mps2)) fail("params.slack_bound_mps2 must be finite and >= 0");
  if (!(contact_velocity_gain >= 0.0) || !std::isfinite(contact_velocity_gain))
    fail("params.contact_velocity_gain must be finite and >= 0");
  if (!(friction_coefficient > 0.0) || !std::isfinite(friction_coefficient))
    fail("params.friction_coefficient must be finite and > 0");
  if (!(slip_speed_mps > 0.0) || !std::isfinite(slip_speed_mps)) fail("params.slip_speed_mps must be finite and > 0");
  checkNoNan("tau_min", tau_min, na);
  checkNoNan("tau_max", tau_max, na);
  for (int i = 0; i < na; ++i) {
    if (!(tau_min[i] <= tau_max[i]) || tau_min[i] == kInf || tau_max[i] == -kInf) {
      std::ostringstream msg;
      msg << "params.tau_min[" << i << "] = " << tau_min[i] << " and tau_max[" << i << "] = " << tau_max[i]
          << " (joint '" << model.actuated_joint_names()[i] << "') do not form an interval";
      fail(msg.str());
    }
  }
  if (!com_offset_xy_m.allFinite()) fail("params.com_offset_xy_m must be finite");
  checkNoNan("q_min", q_min, nq);
  checkNoNan("q_max", q_max, nq);
  if (!(torque_limit_tolerance_Nm >= 0.0)) fail("params.torque_limit_tolerance_Nm must be >= 0");
  if (!(fallback_kp >= 0.0) || !std::isfinite(fallback_kp)) fail("params.fallback_kp must be finite and >= 0");
  if (!(fallback_kd >= 0.0) || !std::isfinite(fallback_kd)) fail("params.fallback_kd must be finite and >= 0");
  if (fallback_hold_ticks < 0) fail("params.fallback_hold_ticks must be >= 0");
}

// ---- controller -----------------------------------------------------------------------------------

WholeBodyController::WholeBodyController(std::shared_ptr<const RobotModel> model, const WholeBodyControllerParams& params)
    : model_(model ? std::move(model) : throw std::invalid_argument("WholeBodyController: model is null")),
      params_((params.validate(*model_), params)),
      dyn_(model_),
      solver_(model_->nv() + 7 * model_->num_contact_points(), 6 + 3 * model_->num_contact_points(), 2 * model_->na(),
              params.qp) {
  nq_ = model_->nq();
  nv_ = model_->nv();
  na_ = model_->na();
  np_ = model_->num_contact_points();
  n_ = nv_ + 7 * np_;
  block_qdd_ = W_.addLowRankPlusDiagonalBlock(nv_, 2);
  block_beta_ = W_.addDiagonalBlock(4 * np_);
  block_eta_ = W_.addDiagonalBlock(3 * np_);
  g_.setZero(n_);
  A_.setZero(6 + 3 * np_, n_);
  b_.setZero(6 + 3 * np_);
  P_.setZero(na_, nv_ + 4 * np_);  // torque rows, two-sided, over the q_ddot and beta columns (eta's are zero)
  f_.setZero(2 * na_);             // (upper sides, lower sides)
  lb_.setZero(n_);
  ub_.setZero(n_);
  G_.setZero(nv_, 4 * np_);
  dq_.setZero(nv_);
  qdd_des_.setZero(nv_);
  tau_.setZero(na_);
  qdd_.setZero(nv_);
  tau_last_good_.setZero(na_);
  grav_.setZero(nv_);
  lambda_.setZero(3, np_);
  if (np_ > 64) fail("the model has more than 64 contact points (the active-point mask has 64 bits)");
  point_masks_.resize(model_->num_contact_bodies());
  for (int b = 0; b < model_->num_contact_bodies(); ++b) {
    const int count = static_cast<int>(model_->contact_body(b).p_FP_m.size());
    if (count > 32) fail("contact body " + std::to_string(b) + " has more than 32 points (its point mask has 32 bits)");
    point_masks_[b] = count == 32 ? ~0u : (1u << count) - 1u;
  }
  // The solver reserves its fallback for the capacity (every contact point active); the QP on one contact
  // body alone (single support) has 6 + 3 * (its points) equality rows: reserved too, so that a fallback in
  // single support does not allocate.
  if (model_->num_contact_bodies() > 1)
    for (int b = 0; b < model_->num_contact_bodies(); ++b)
      solver_.reserveFallback(n_, 6 + 3 * static_cast<int>(model_->contact_body(b).p_FP_m.size()), 2 * na_);
  swing_tasks_.resize(model_->num_contact_bodies());
  swing_refs_.resize(model_->num_contact_bodies());
  q_des_w_.setZero(nq_);
  v_des_w_.setZero(nv_);
  a_des_w_.setZero(nv_);
  setParams(params);
}

WholeBodyController::~WholeBodyController() = default;

void WholeBodyController::setParams(const WholeBodyControllerParams& params) {
  params.validate(*model_);
  solver_.setSettings(params.qp);
  params_ = params;
  const double mu = params_.friction_coefficient;
  const double s = 1.0 / std::sqrt(1.0 + mu * mu);
  V_ << mu, -mu, 0, 0,  //
      0, 0, mu, -mu,    //
      1, 1, 1, 1;
  V_ *= s;
  reset();
}

void WholeBodyController::setComOffset(const Eigen::Vector2d& com_offset_xy_m) {
  if (!com_offset_xy_m.allFinite()) fail("setComOffset: com_offset_xy_m must be finite");
  params_.com_offset_xy_m = com_offset_xy_m;
}

void WholeBodyController::reset() {
  solver_.reset();
  sampled_plan_ = nullptr;
  have_mask_ = false;
  ticks_since_good_ = -1;
  swing_pending_ = 0;
}

namespace {

void checkBody(const RobotModel& model, int body, const char* what) {
  if (body < 0 || body >= model.num_contact_bodies()) {
    std::ostringstream msg;
    msg << what << ": body = " << body << " is not a contact body index (0.." << model.num_contact_bodies() - 1 << ")";
    fail(msg.str());
  }
}

}  // namespace

void WholeBodyController::setContactPointMask(int body, std::uint32_t point_mask) {
  checkBody(*model_, body, "setContactPointMask");
  const int count = static_cast<int>(model_->contact_body(body).p_FP_m.size());
  if (point_mask == 0u || (count < 32 && (point_mask >> count) != 0u)) {
    std::ostringstream msg;
    msg << "setContactPointMask: point_mask = " << point_mask << " for body " << body << " must be nonzero with bits "
        << "0.." << count - 1 << " only (the body's " << count << " contact points)";
    fail(msg.str());
  }
  point_masks_[body] = point_mask;  // takes effect (and resets the warm start if it changes the set) next tick
}

std::uint32_t WholeBodyController::contactPointMask(int body) const {
  checkBody(*model_, body, "contactPointMask");
  return point_masks_[body];
}

void WholeBodyController::setSwingFootTask(const SwingFootTask& task) {
  checkBody(*model_, task.body(), "setSwingFootTask");
  if (task.soleJacobian().cols() != nv_) fail("setSwingFootTask: the task was built for another model (nv differs)");
  swing_tasks_[task.body()] = task;
  swing_pending_ &= ~(1u << task.body());
}

void WholeBodyController::removeSwingFootTask(int body) {
  checkBody(*model_, body, "removeSwingFootTask");
  swing_tasks_[body].reset();
  swing_pending_ &= ~(1u << body);
}

bool WholeBodyController::hasSwingFootTask(int body) const {
  return body >= 0 && body < model_->num_contact_bodies() && swing_tasks_[body].has_value();
}

const SwingFootTask& WholeBodyController::swingFootTask(int body) const {
  checkBody(*model_, body, "swingFootTask");
  if (!swing_tasks_[body]) fail("swingFootTask: body " + std::to_string(body) + " has no swing-foot task");
  return *swing_tasks_[body];
}

void WholeBodyController::setSwingFootTaskParams(int body, const SwingFootTaskParams& params) {
  checkBody(*model_, body, "setSwingFootTaskParams");
  if (!swing_tasks_[body]) fail("setSwingFootTaskParams: body " + std::to_string(body) + " has no swing-foot task");
  swing_tasks_[body]->setParams(params);
}

void WholeBodyController::setSwingFootReference(int body, const SwingFootReference& ref) {
  checkBody(*model_, body, "setSwingFootReference");
  if (!swing_tasks_[body]) fail("setSwingFootReference: body " + std::to_string(body) + " has no swing-foot task");
  if (!ref.p_WS.allFinite() || !ref.R_WF.allFinite() || !ref.v_WS.allFinite() || !ref.w_WF.allFinite() ||
      !ref.a_WS.allFinite() || !ref.dw_WF.allFinite())
    fail("setSwingFootReference: the reference has a non-finite entry");
  swing_refs_[body] = ref;
  swing_pending_ |= 1u << body;
}

double WholeBodyController::plannedNormalForce() const {
  return info_.status == ControllerStatus::Optimal ? lambda_.row(2).sum() : 0.0;
}

Eigen::Vector2d WholeBodyController::plannedCentreOfPressure() const {
  const double fz = plannedNormalForce();
  if (!(fz > 0.0)) return Eigen::Vector2d::Zero();
  return dyn_.contact_positions().topRows<2>() * lambda_.row(2).transpose() / fz;
}

Eigen::Vector3d WholeBodyController::plannedComAcceleration() const {
  if (info_.status != ControllerStatus::Optimal) return Eigen::Vector3d::Constant(std::numeric_limits<double>::quiet_NaN());
  return dyn_.com_jacobian() * qdd_ + dyn_.com_bias_acceleration();
}

Eigen::Vector3d WholeBodyController::plannedAngularMomentumRate() const {
  if (info_.status != ControllerStatus::Optimal) return Eigen::Vector3d::Constant(std::numeric_limits<double>::quiet_NaN());
  return dyn_.centroidal_momentum_matrix().bottomRows<3>() * qdd_ + dyn_.centroidal_angular_bias();
}

void WholeBodyController::checkInputs(const Eigen::Ref<const Eigen::VectorXd>& q, const Eigen::Ref<const Eigen::VectorXd>& v,
                                      std::uint32_t contact_mask, const Eigen::Ref<const Eigen::VectorXd>& q_des,
                                      const Eigen::Ref<const Eigen::VectorXd>& v_des,
                                      const Eigen::Ref<const Eigen::VectorXd>& a_des) const {
  checkFinite("q", q, nq_);
  checkFinite("v", v, nv_);
  checkFinite("q_des", q_des, nq_);
  checkFinite("v_des", v_des, nv_);
  checkFinite("a_des", a_des, nv_);
  const int nb = model_->num_contact_bodies();
  if (nb < 32 && (contact_mask >> nb) != 0u) {
    std::ostringstream msg;
    msg << "contact_mask = " << contact_mask << " has bits set beyond the model's " << nb << " contact bodies";
    fail(msg.str());
  }
}

namespace {

void checkPlan(const ZmpPlanSample& p, double gravity) {
  if (!p.S.allFinite() || !p.s1.allFinite() || !p.x_bar_origin.allFinite() || !p.y_d.allFinite() ||
      !p.Q.allFinite() || !p.R.allFinite())
    fail("plan sample has a non-finite entry in S, s1, x_bar_origin, y_d, Q or R");
  if (!(p.com_height_m > 0.0) || !std::isfinite(p.com_height_m)) fail("plan.com_height_m must be finite and > 0");
  if (!(p.com_height_ddot_mps2 + gravity > 0.0) || !std::isfinite(p.com_height_ddot_mps2))
    fail("plan.com_height_ddot_mps2 + g must be > 0 (the COM-ZMP model needs a pushing ground)");
}

}  // namespace

void WholeBodyController::buildQp(const ZmpPlanSample& plan, const Eigen::Ref<const Eigen::VectorXd>& q,
                                  const Eigen::Ref<const Eigen::VectorXd>& v, const Eigen::Ref<const Eigen::VectorXd>& q_des,
                                  const Eigen::Ref<const Eigen::VectorXd>& v_des,
                                  const Eigen::Ref<const Eigen::VectorXd>& a_des) {
  const Eigen::MatrixXd& H = dyn_.mass_matrix();
  const Eigen::VectorXd& C = dyn_.nonlinear_effects();
  const Eigen::MatrixXd& J = dyn_.contact_jacobian();
  const Eigen::VectorXd& Jdv = dyn_.contact_bias_acceleration();
  const Eigen::VectorXd& Jv = dyn_.contact_velocity();
  const Eigen::VectorXd& wwr = dyn_.contact_centripetal_acceleration();
  const Eigen::Matrix3Xd& Jcom = dyn_.com_jacobian();
  const Eigen::Vector3d& com = dyn_.com_position();
  const Eigen::Vector3d& vcom = dyn_.com_velocity();
  const Eigen::Vector3d& acom0 = dyn_.com_bias_acceleration();
  const int nbeta = 4 * np_, neta = 3 * np_;
  const int o_beta = nv_, o_eta = nv_ + nbeta;

  // Posture: q_ddot_des = a_des + Kp (q_des (-) q) - Kd (v - v_des).
  dyn_.difference(q, q_des, dq_);
  qdd_des_ = a_des + params_.kp.cwiseProduct(dq_) - params_.kd.cwiseProduct(v - v_des);

  // COM-ZMP Lyapunov cost in u = U q_ddot + u0:  u' Q_u u + l' u + const.
  const double gravity = -model_->gravity_W_mps2().z();
  const double dz = -plan.com_height_m / (plan.com_height_ddot_mps2 + gravity);
  const Eigen::Matrix2d Qu = dz * dz * plan.Q + plan.R;
  Eigen::Vector4d x_bar;
  const Eigen::Vector2d c_xy = com.head<2>() + params_.com_offset_xy_m;  // the true COM (an unmodeled load)
  x_bar << c_xy.x(), c_xy.y(), vcom.x(), vcom.y();
  x_bar -= plan.x_bar_origin;
  const Eigen::Vector2d e = c_xy - plan.y_d;  // C x - y_d
  const Eigen::Vector2d u0 = acom0.head<2>();
  const Eigen::Vector2d l = 2.0 * dz * (plan.Q * e) + 2.0 * (plan.S * x_bar).tail<2>() + plan.s1.tail<2>();
  const Eigen::Vector2d lin_u = 2.0 * Qu * u0 + l;

  W_.diagonal(block_qdd_) = 2.0 * params_.posture_weight;
  W_.lowRankU(block_qdd_) = Jcom.topRows<2>();
  W_.lowRankQ(block_qdd_) = 2.0 * Qu;
  W_.diagonal(block_beta_).setConstant(2.0 * params_.force_weight);
  W_.diagonal(block_eta_).setConstant(2.0 * params_.slack_weight);
  g_.head(nv_).noalias() = Jcom.topRows<2>().transpose() * lin_u;
  g_.head(nv_) -= 2.0 * params_.posture_weight.cwiseProduct(qdd_des_);
  g_.tail(nbeta + neta).setZero();

  // Contact rows and bounds. With the same active points as the last tick every tick writes the same entries of A
  // (the rest stays zero): A is cleared only when the active set changed (step() sets a_stale_).
  // An inactive point's entries (its G and P columns, its bounds) are the same zeros every tick: they are written only
  // on the tick its point set changed.
  const bool set_changed = a_stale_;
  if (a_stale_) {
    A_.setZero();
    a_stale_ = false;
  }
  lb_.head(nv_).setConstant(-kInf);
  ub_.head(nv_).setConstant(kInf);
  n_eq_ = 6;
  int num_active = 0;
  const double alpha = params_.contact_velocity_gain;
  for (int body = 0; body < model_->num_contact_bodies(); ++body) {
    const int first = model_->contact_point_offset(body);
    const int count = static_cast<int>(model_->contact_body(body).p_FP_m.size());
    // c_k about the centroid C of the body's active points: w x (w x (p_k - p_C)) = c_k - mean_j c_j
    Eigen::Vector3d wwr_C = Eigen::Vector3d::Zero();
    int body_active = 0;
    for (int k = first; k < first + count; ++k) {
      if ((point_mask_ >> k) & 1u) {
        wwr_C += wwr.segment<3>(3 * k);
        ++body_active;
      }
    }
    if (body_active > 0) {
      wwr_C /= body_active;
      Eigen::Vector2d v_xy = Eigen::Vector2d::Zero();  // mean horizontal velocity of the active points (W)
      for (int k = first; k < first + count; ++k)
        if ((point_mask_ >> k) & 1u) v_xy += Jv.segment<2>(3 * k);
      const double speed = v_xy.norm() / body_active;
      info_.max_slip_speed_mps = std::max(info_.max_slip_speed_mps, speed);
      if (speed > params_.slip_speed_mps) info_.slip_mask |= 1u << body;
    }
    // Point k's rows of J, and so its columns of G = J' V and its beta columns of the torque rows, are nonzero only
    // on the body's support columns (the free flyer and the joints between it and the body): only those are written.
    // The others keep the zeros they got at construction (G, P) or at the last clear (A).
    const std::vector<int>& support = dyn_.contact_body_support_columns(body);
    for (int k = first; k < first + count; ++k) {
      const bool active = (point_mask_ >> k) & 1u;
      if (!active && !set_changed) continue;
      const int o_k = o_beta + 4 * k;
      for (const int c : support) {
        Eigen::Matrix<double, 1, 4> g_c = Eigen::Matrix<double, 1, 4>::Zero();
        if (active) {
          const Eigen::Vector3d J_c = J.block<3, 1>(3 * k, c);
          g_c.noalias() = J_c.transpose() * V_;
          A_.block<3, 1>(n_eq_, c) = J_c;
        }
        G_.block<1, 4>(c, 4 * k) = g_c;
        if (c >= 6) P_.block<1, 4>(c - 6, o_k) = -g_c;  // torque rows: tau = ... - G_a beta

      }
      if (active) {
        A_.block<3, 3>(n_eq_, o_eta + 3 * k) = -Eigen::Matrix3d::Identity();
        b_.segment<3>(n_eq_) = -Jdv.segment<3>(3 * k) - alpha * Jv.segment<3>(3 * k) + wwr.segment<3>(3 * k) - wwr_C;
        n_eq_ += 3;
        lb_.segment<4>(o_beta + 4 * k).setZero();
        ub_.segment<4>(o_beta + 4 * k).setConstant(kInf);
        lb_.segment<3>(o_eta + 3 * k).setConstant(-params_.slack_bound_mps2);
        ub_.segment<3>(o_eta + 3 * k).setConstant(params_.slack_bound_mps2);
        ++num_active;
      } else {
        lb_.segment<4>(o_beta + 4 * k).setZero();
        ub_.segment<4>(o_beta + 4 * k).setZero();
        lb_.segment<3>(o_eta + 3 * k).setZero();
        ub_.segment<3>(o_eta + 3 * k).setZero();
      }
    }
  }
  info_.num_active_points = num_active;

  // Floating-base rows: H_f q_ddot - J_f' V beta = -C_f.
  A_.topLeftCorner(6, nv_) = H.topRows<6>();
  A_.block(0, o_beta, 6, nbeta) = -G_.topRows<6>();
  b_.head<6>() = -C.head<6>();

  // Torque rows, two-sided: tau_min - C_a <= H_a q_ddot - G_a beta <= tau_max - C_a, stored once over the q_ddot and
  // beta columns (the beta columns are written above; the eta columns are zero and not stored). H_a = H[6:, :] as one
  // block copy, a contiguous run of na rows per column: H is the full symmetric matrix with exact zeros off its
  // structure (RobotDynamics::mass_matrix), so this writes the same values as copying the structural non-zeros alone
  // (RobotDynamics::mass_matrix_column_supports / _span), without the index lists' indirection.
  P_.leftCols(nv_) = H.bottomRows(na_);
  f_.head(na_) = params_.tau_max - C.tail(na_);
  f_.tail(na_) = params_.tau_min - C.tail(na_);

  // Joint position limits: no acceleration further into a limit that is reached.
  const Eigen::VectorXi& qi = model_->actuated_q_index();
  for (int i = 0; i < na_; ++i) {
    const double qj = q[qi[i]];
    if (qj >= params_.q_max[qi[i]]) ub_[6 + i] = 0.0;
    if (qj <= params_.q_min[qi[i]]) lb_[6 + i] = 0.0;
  }
}

const TickInfo& WholeBodyController::step(double t_s, const Eigen::Ref<const Eigen::VectorXd>& q,
                                          const Eigen::Ref<const Eigen::VectorXd>& v, std::uint32_t contact_mask,
                                          const ZmpPlan& plan, const Eigen::Ref<const Eigen::VectorXd>& q_des,
                                          const Eigen::Ref<const Eigen::VectorXd>& v_des,
                                          const Eigen::Ref<const Eigen::VectorXd>& a_des) {
  sampled_plan_ = nullptr;
  try {
    plan.sample(t_s, sample_);
    sampled_plan_ = &plan;
    sampled_t_s_ = t_s;
  } catch (const std::out_of_range& e) {
    fail(std::string("t_s is outside the ZMP plan: ") + e.what());
  } catch (const std::invalid_argument& e) {
    fail(std::string("t_s is outside the ZMP plan: ") + e.what());
  }
  return step(t_s, q, v, contact_mask, sample_, q_des, v_des, a_des);
}

const TickInfo& WholeBodyController::step(double t_s, const Eigen::Ref<const Eigen::VectorXd>& q,
                                          const Eigen::Ref<const Eigen::VectorXd>& v, std::uint32_t contact_mask,
                                          const ZmpPlanSample& plan, const Eigen::Ref<const Eigen::VectorXd>& q_des,
                                          const Eigen::Ref<const Eigen::VectorXd>& v_des,
                                          const Eigen::Ref<const Eigen::VectorXd>& a_des) {
  const Clock::time_point t0 = Clock::now();
  const std::uint32_t swing = swing_pending_;
  swing_pending_ = 0;  // a reference holds for one tick, even when the inputs are rejected
  if (!std::isfinite(t_s)) fail("t_s must be finite");
  checkInputs(q, v, contact_mask, q_des, v_des, a_des);
  checkPlan(plan, -model_->gravity_W_mps2().z());

  info_ = TickInfo();
  std::uint64_t point_mask = 0;
  for (int b = 0; b < model_->num_contact_bodies(); ++b) {
    if ((contact_mask >> b) & 1u)
      point_mask |= static_cast<std::uint64_t>(point_masks_[b]) << model_->contact_point_offset(b);
  }
  info_.contact_mask = contact_mask;
  info_.point_mask = point_mask;
  info_.swing_mask = swing;
  if (!have_mask_ || point_mask != point_mask_) {
    solver_.reset();
    info_.active_set_reset = have_mask_;
    point_mask_ = point_mask;
    have_mask_ = true;
    a_stale_ = true;
  }

  dyn_.update(q, v);
  const Clock::time_point t1 = Clock::now();
  if (swing != 0u) {
    q_des_w_ = q_des;
    v_des_w_ = v_des;
    a_des_w_ = a_des;
    for (int b = 0; b < model_->num_contact_bodies(); ++b) {
      if ((swing >> b) & 1u) swing_tasks_[b]->apply(dyn_, q, v, swing_refs_[b], q_des_w_, v_des_w_, a_des_w_);
    }
    return finishStep(t0, t1, plan, q, v, q_des_w_, v_des_w_, a_des_w_);
  }
  return finishStep(t0, t1, plan, q, v, q_des, v_des, a_des);
}

const TickInfo& WholeBodyController::finishStep(Clock::time_point t0, Clock::time_point t1, const ZmpPlanSample& plan,
                                                const Eigen::Ref<const Eigen::VectorXd>& q,
                                                const Eigen::Ref<const Eigen::VectorXd>& v,
                                                const Eigen::Ref<const Eigen::VectorXd>& q_des,
                                                const Eigen::Ref<const Eigen::VectorXd>& v_des,
                                                const Eigen::Ref<const Eigen::VectorXd>& a_des) {
  buildQp(plan, q, v, q_des, v_des, a_des);
  const Clock::time_point t2 = Clock::now();

  const QpResult* res = nullptr;
  const char* solve_error = nullptr;
  try {
    res = &solver_.solveTwoSided(W_, g_, A_.topRows(n_eq_), b_.head(n_eq_), P_, f_.tail(na_), f_.head(na_), lb_, ub_);
  } catch (const std::invalid_argument&) {
    solve_error = "the solver rejected the QP data (invalid_argument)";
  }
  const Clock::time_point t3 = Clock::now();

  bool ok = false;
  if (res != nullptr) {
    info_.qp_status = res->status;
    info_.qp_path = res->path;
    info_.qp_message = res->message;
    info_.qp_iterations = res->iterations;
    info_.active_inequalities = res->numActiveIneq();
    info_.active_bounds = res->numActiveBounds();
    info_.primal_residual = res->primal_residual;
    info_.dual_residual = res->dual_residual;
    info_.complementarity = res->complementarity;
    info_.objective = res->objective;
    if (res->status == QpStatus::Optimal) {
      const auto z = res->z();
      qdd_ = z.head(nv_);
      tau_.noalias() = dyn_.mass_matrix().bottomRows(na_) * qdd_;
      tau_ += dyn_.nonlinear_effects().tail(na_);
      tau_.noalias() -= G_.bottomRows(na_) * z.segment(nv_, 4 * np_);
      double violation = 0.0;
      for (int i = 0; i < na_; ++i) {
        violation = std::max({violation, tau_[i] - params_.tau_max[i], params_.tau_min[i] - tau_[i]});
      }
      info_.torque_violation_Nm = violation;
      if (violation <= params_.torque_limit_tolerance_Nm) {
        ok = true;
        tau_ = tau_.cwiseMax(params_.tau_min).cwiseMin(params_.tau_max);
        for (int k = 0; k < np_; ++k) lambda_.col(k).noalias() = V_ * z.segment<4>(nv_ + 4 * k);
      } else {
        info_.qp_message = "the QP torque exceeds the limits by more than torque_limit_tolerance_Nm";
      }
    }
  } else {
    info_.qp_message = solve_error;
  }

  if (inject_failures_ > 0) {
    --inject_failures_;
    ok = false;
    info_.qp_message = "failure injected for testing";
  }
  if (ok) {
    info_.status = ControllerStatus::Optimal;
    tau_last_good_ = tau_;
    last_good_mask_ = point_mask_;
    ticks_since_good_ = 0;
  } else {
    fallback(q, v, q_des);
  }
  const Clock::time_point t4 = Clock::now();
  info_.time_model_update_s = seconds(t0, t1);
  info_.time_qp_build_s = seconds(t1, t2);
  info_.time_solve_s = seconds(t2, t3);
  info_.time_total_s = seconds(t0, t4);
  return info_;
}

void WholeBodyController::fallback(const Eigen::Ref<const Eigen::VectorXd>& q, const Eigen::Ref<const Eigen::VectorXd>& v,
                                   const Eigen::Ref<const Eigen::VectorXd>& q_des) {
  qdd_.setZero();
  lambda_.setZero();
  if (ticks_since_good_ >= 0) ++ticks_since_good_;
  if (ticks_since_good_ >= 0 && ticks_since_good_ <= params_.fallback_hold_ticks && last_good_mask_ == point_mask_) {
    info_.status = ControllerStatus::FallbackLastTorque;
    tau_ = tau_last_good_;
  } else {
    info_.status = ControllerStatus::FallbackGravityPd;
    dyn_.generalized_gravity(q, grav_);
    dyn_.difference(q, q_des, dq_);
    tau_ = grav_.tail(na_) + dyn_.mass_matrix().diagonal().tail(na_).cwiseProduct(
                                 params_.fallback_kp * dq_.tail(na_) - params_.fallback_kd * v.tail(na_));
  }
  tau_ = tau_.cwiseMax(params_.tau_min).cwiseMin(params_.tau_max);
}

}  // namespace locoqp
