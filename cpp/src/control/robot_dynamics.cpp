// All Pinocchio algorithms of the control tick, in one translation unit.
#include "locoqp/control/robot_dynamics.hpp"

#include <pinocchio/algorithm/crba.hpp>
#include <pinocchio/algorithm/frames.hpp>
#include <pinocchio/algorithm/joint-configuration.hpp>
#include <pinocchio/algorithm/rnea.hpp>

#include <algorithm>
#include <cmath>
#include <sstream>
#include <stdexcept>

#include "robot_model_impl.hpp"

namespace locoqp {

struct RobotDynamics::Impl {
  explicit Impl(const pinocchio::Model& model) : data(model) {}
  pinocchio::Data data;
};

namespace {

void check_vector(const char* what, const Eigen::Ref<const Eigen::VectorXd>& x, Eigen::Index expected) {
  if (x.size() != expected) {
    std::ostringstream msg;
    msg << "RobotDynamics: " << what << " has " << x.size() << " entries, expected " << expected;
    throw std::invalid_argument(msg.str());
  }
  if (!x.allFinite()) {
    std::ostringstream msg;
    msg << "RobotDynamics: " << what << " has a non-finite entry (NaN or inf)";
    throw std::invalid_argument(msg.str());
  }
}

void check_configuration(const Eigen::Ref<const Eigen::VectorXd>& q, Eigen::Index nq, const char* what = "q") {
  check_vector(what, q, nq);
  const double norm = q.segment<4>(3).norm();
  if (std::abs(norm - 1.0) > 1e-3) {
    std::ostringstream msg;
    msg << "RobotDynamics: " << what << "[3:7] (base quaternion x, y, z, w) has norm " << norm << ", expected 1";
    throw std::invalid_argument(msg.str());
  }
}

using VectorRef = Eigen::Ref<const Eigen::VectorXd>;

/// A joint's bias acceleration c(q, v) (pinocchio's jdata.c(), in the joint frame) added to a WORLD-frame spatial
/// acceleration: X_0i c. Nothing for the joints whose bias is identically zero (revolute, free flyer, ...).
template <typename Bias>
void addJointBias(pinocchio::Motion& oa, const pinocchio::SE3& oMi, const Bias& c) {
  oa += oMi.act(c);
}
template <typename S, int O>
void addJointBias(pinocchio::Motion&, const pinocchio::SE3&, const pinocchio::MotionZeroTpl<S, O>&) {}

/// The forward passes of RNEA at zero acceleration (C(q, v), Featherstone's RNEA with q_ddot = 0) and of the CRBA in
/// the WORLD convention (pinocchio's CrbaWorldConventionForwardStep), in one visit per joint. The RNEA runs in the
/// WORLD frame too (spatial vectors at the world origin, as pinocchio's RNEA derivatives do), on what the CRBA pass
/// computes anyway: the joint's columns of the world Jacobian oS_i = X_0i S_i and its body's inertia oI_i = X_0i I_i:
///   ov_i = ov_parent + oS_i q_dot_i,   oa_i = oa_parent + ov_i x (oS_i q_dot_i) + X_0i c_i   (oa_0 = -g),
///   of_i = oI_i oa_i + ov_i x* (oI_i ov_i),
/// so no spatial transform between parent and child frames (pinocchio's local RNEA applies two per joint, X_i,parent
/// to v and a, and one in the backward pass). The same quantities up to round-off: the frame changes, not the physics.
struct FusedForwardStep : pinocchio::fusion::JointUnaryVisitorBase<FusedForwardStep> {
  typedef boost::fusion::vector<const pinocchio::Model&, pinocchio::Data&, const VectorRef&, const VectorRef&> ArgsType;

  template <typename JointModel>
  static void algo(const pinocchio::JointModelBase<JointModel>& jmodel,
                   pinocchio::JointDataBase<typename JointModel::JointDataDerived>& jdata, const pinocchio::Model& model,
                   pinocchio::Data& data, const VectorRef& q, const VectorRef& v) {
    const pinocchio::JointIndex i = jmodel.id();
    const pinocchio::JointIndex parent = model.parents[i];
    jmodel.calc(jdata.derived(), q, v);
    data.liMi[i] = model.jointPlacements[i] * jdata.M();
    if (parent > 0)
      data.oMi[i] = data.oMi[parent] * data.liMi[i];
    else
      data.oMi[i] = data.liMi[i];
    // CRBA (WORLD): the joint's columns of the world Jacobian and its body's inertia in W
    auto J_cols = jmodel.jointCols(data.J);
    J_cols = data.oMi[i].act(jdata.S());
    data.oYcrb[i] = data.oMi[i].act(model.inertias[i]);
    // RNEA in W: body velocity, bias acceleration (gravity included through oa_gf[0] = -g), body force at q_ddot = 0
    const pinocchio::Motion vJ_W(J_cols * jmodel.jointVelocitySelector(v));
    data.ov[i] = data.ov[parent] + vJ_W;
    data.oa_gf[i] = data.oa_gf[parent] + (data.ov[i] ^ vJ_W);
    addJointBias(data.oa_gf[i], data.oMi[i], jdata.c());
    data.of[i] = data.oYcrb[i] * data.oa_gf[i] + data.oYcrb[i].vxiv(data.ov[i]);
  }
};

/// The backward passes of both, in one visit per joint: the RNEA's in W (the joint's entries of C are
/// oS_i' of_i, the subtree's force passed on to the parent as is: all forces are at the world origin) and
/// pinocchio's CrbaWorldConventionBackwardStep (the joint's columns of A_G, its rows of H, the composite inertia
/// passed to the parent). They touch disjoint data, so interleaving them changes nothing.
struct FusedBackwardStep : pinocchio::fusion::JointUnaryVisitorBase<FusedBackwardStep> {
  typedef boost::fusion::vector<const pinocchio::Model&, pinocchio::Data&> ArgsType;

  template <typename JointModel>
  static void algo(const pinocchio::JointModelBase<JointModel>& jmodel,
                   pinocchio::JointDataBase<typename JointModel::JointDataDerived>&, const pinocchio::Model& model,
                   pinocchio::Data& data) {
    const pinocchio::JointIndex i = jmodel.id();
    const pinocchio::JointIndex parent = model.parents[i];
    const auto J_cols = jmodel.jointCols(data.J);
    jmodel.jointVelocitySelector(data.nle).noalias() = J_cols.transpose() * data.of[i].toVector();
    if (parent > 0) data.of[parent] += data.of[i];
    // CrbaWorldConventionBackwardStep's operations: A_G's columns of the joint oI_crb,i oS_i, then H's rows of the joint
    // oS_i' A_G over its subtree's columns, one fixed-size product per column (pinocchio forms the row block with a
    // general matrix-vector product of run-time size), then the composite inertia to the parent.
    auto Ag_cols = jmodel.jointCols(data.Ag);
    pinocchio::motionSet::inertiaAction(data.oYcrb[i], J_cols, Ag_cols);
    const int iv = jmodel.idx_v();
    for (int k = iv; k < iv + data.nvSubtree[i]; ++k)
      data.M.block<JointModel::NV, 1>(iv, k, jmodel.nv(), 1).noalias() = J_cols.transpose() * data.Ag.col(k);
    data.oYcrb[parent] += data.oYcrb[i];
  }
};

/// C(q, v) into data.nle and H(q) (upper triangle) into data.M, with what pinocchio::crba(..., Convention::WORLD)
/// leaves in data (oMi, liMi, J, Ag, mass[0], com[0]) and the RNEA's WORLD-frame ov, oa_gf (= oa - g) and of, in one
/// forward and one backward pass. For a model without mimic joints (checked by the caller).
void nonlinearEffectsAndWorldCrba(const pinocchio::Model& m, pinocchio::Data& d, const VectorRef& q, const VectorRef& v) {
  d.nle.setZero();
  d.ov[0].setZero();
  d.oa_gf[0] = -m.gravity;
  d.oYcrb[0].setZero();
  for (pinocchio::JointIndex i = 1; i < static_cast<pinocchio::JointIndex>(m.njoints); ++i)
    FusedForwardStep::run(m.joints[i], d.joints[i], FusedForwardStep::ArgsType(m, d, q, v));
  for (pinocchio::JointIndex i = static_cast<pinocchio::JointIndex>(m.njoints - 1); i > 0; --i)
    FusedBackwardStep::run(m.joints[i], d.joints[i], FusedBackwardStep::ArgsType(m, d));
  d.M.diagonal() += m.armature;
  // the centroidal momentum matrix about the COM (as pinocchio's crbaWorldConvention ends)
  d.mass[0] = d.oYcrb[0].mass();
  d.com[0] = d.oYcrb[0].lever();
  auto Ag_lin = d.Ag.middleRows<3>(pinocchio::Force::LINEAR);
  auto Ag_ang = d.Ag.middleRows<3>(pinocchio::Force::ANGULAR);
  for (Eigen::Index i = 0; i < m.nv; ++i) Ag_ang.col(i) += Ag_lin.col(i).cross(d.com[0]);
}

Eigen::Matrix3d skew(const Eigen::Vector3d& r) {
  Eigen::Matrix3d S;
  S << 0, -r.z(), r.y(), r.z(), 0, -r.x(), -r.y(), r.x(), 0;
  return S;
}

}  // namespace

RobotDynamics::RobotDynamics(std::shared_ptr<const RobotModel> model) : model_(std::move(model)) {
  if (!model_) throw std::invalid_argument("RobotDynamics: model is null");
  const pinocchio::Model& m = model_->impl().model;
  impl_ = std::make_unique<Impl>(m);
  const int nv = m.nv;
  const int np = model_->num_contact_points();
  H_ = &impl_->data.M;
  C_ = &impl_->data.nle;
  A_G_ = &impl_->data.Ag;
  L_G_.setZero();
  L_G_dot_bias_.setZero();
  J_.setZero(3 * np, nv);
  Jdot_v_.setZero(3 * np);
  J_v_.setZero(3 * np);
  centripetal_.setZero(3 * np);
  p_WP_.setZero(3, np);
  J_com_.setZero(3, nv);
  p_WCom_.setZero();
  v_WCom_.setZero();
  Jcom_dot_v_.setZero();
  for (int b = 0; b < model_->num_contact_bodies(); ++b) {
    std::vector<int> cols;
    for (const pinocchio::JointIndex j : m.supports[m.frames[model_->impl().contact_frame_ids[b]].parentJoint]) {
      if (j == 0) continue;  // the universe
      for (int k = 0; k < m.joints[j].nv(); ++k) cols.push_back(m.joints[j].idx_v() + k);
    }
    support_columns_.push_back(std::move(cols));
  }
  // H's structure from the tree (Featherstone's lambda and subtree): a joint's first velocity index has the last index
  // of its parent joint as parent (none for a root joint), its other indices the one before; the subtree of index r
  // in joint J runs from r to the end of J's subtree's (contiguous) indices. With mimic joints: dense.
  h_supports_.assign(nv, {});
  h_span_.assign(nv, 0);
  std::vector<int> parent(nv, -1);
  for (pinocchio::JointIndex jj = 1; jj < static_cast<pinocchio::JointIndex>(m.njoints); ++jj) {
    const int first = m.joints[jj].idx_v(), count = m.joints[jj].nv();
    const pinocchio::JointIndex pj = m.parents[jj];
    int end = first + count;
    for (const pinocchio::JointIndex s : m.subtrees[jj]) end = std::max(end, m.joints[s].idx_v() + m.joints[s].nv());
    for (int k = 0; k < count; ++k) {
      parent[first + k] = k > 0 ? first + k - 1 : (pj > 0 ? m.joints[pj].idx_v() + m.joints[pj].nv() - 1 : -1);
      h_span_[first + k] = end - (first + k);
    }
  }
  for (int j = 0; j < nv; ++j) {
    std::vector<int>& up = h_supports_[j];
    if (m.mimicking_joints.empty()) {
      for (int i = parent[j]; i >= 0; i = parent[i]) up.push_back(i);
      std::reverse(up.begin(), up.end());
    } else {
      for (int i = 0; i < j; ++i) up.push_back(i);
      h_span_[j] = nv - j;
    }
  }
  R_WF_.assign(model_->num_contact_bodies(), Eigen::Matrix3d::Identity());
  p_WF_.assign(model_->num_contact_bodies(), Eigen::Vector3d::Zero());
  J_WF_.assign(model_->num_contact_bodies(), Eigen::Matrix<double, 6, Eigen::Dynamic>::Zero(6, nv));
  V_WF_.setZero(6, model_->num_contact_bodies());
  A_WF_.setZero(6, model_->num_contact_bodies());
}

RobotDynamics::~RobotDynamics() = default;

void RobotDynamics::update(const Eigen::Ref<const Eigen::VectorXd>& q, const Eigen::Ref<const Eigen::VectorXd>& v) {
  const pinocchio::Model& m = model_->impl().model;
  pinocchio::Data& d = impl_->data;
  check_configuration(q, m.nq);
  check_vector("v", v, m.nv);

  // C(q, v): RNEA with zero acceleration. The fused pass runs it in W (data.ov, data.oa_gf = oa_bias - g, data.of);
  // pinocchio's leaves data.v and data.a_gf in the joint frames (q_ddot = 0, gravity included).
  // H(q) (upper triangle): CRBA in the WORLD convention, which also fills the placements data.oMi, the joint
  // Jacobians data.J, the total mass and COM data.mass[0], data.com[0], and the centroidal momentum
  // matrix data.Ag (about the COM; its linear rows are m J_com).
  // Both in one forward and one backward pass (nonlinearEffectsAndWorldCrba) when the model has no mimic joints.
  if (m.mimicking_joints.empty()) {
    nonlinearEffectsAndWorldCrba(m, d, q, v);
  } else {
    pinocchio::nonLinearEffects(m, d, q, v);
    pinocchio::crba(m, d, q, pinocchio::Convention::WORLD);
  }
  // H_ refers to data.M (no copy). Its lower triangle from the upper one, on the structural non-zeros only (column
  // j below the diagonal: rows j+1 .. j+span-1, contiguous); the other entries stay the zeros of data.M's start.
  if (m.mimicking_joints.empty()) {
    for (int j = 0; j < m.nv; ++j) {
      const int below = h_span_[j] - 1;
      if (below > 0) d.M.col(j).segment(j + 1, below) = d.M.row(j).segment(j + 1, below).transpose();
    }
  } else {
    d.M.triangularView<Eigen::StrictlyLower>() = d.M.transpose();
  }
  const double mass = d.mass[0];
  p_WCom_ = d.com[0];
  J_com_ = d.Ag.topRows<3>() / mass;
  v_WCom_.noalias() = J_com_ * v;
  // COM acceleration at q_ddot = 0 from RNEA's root force: the free flyer's rows of C are the spatial force
  // through the root joint (in the base frame B), whose linear part is the sum over the bodies of
  // m_i (a_Ci - g) = m (a_Com - g), so a_Com = R_WB C[0:3] / m + g (no centre-of-mass pass needed).
  Jcom_dot_v_.noalias() = d.oMi[1].rotation() * d.nle.head<3>();
  Jcom_dot_v_ /= mass;
  Jcom_dot_v_ += m.gravity.linear();
  // Centroidal angular momentum and its rate at q_ddot = 0: the root force (f_B, n_B) at the base origin is
  // the momentum rate minus the gravity wrench, so about the COM (gravity has no moment there)
  // L_G_dot = R n_B + (p_WB - c) x (R f_B).
  L_G_.noalias() = d.Ag.bottomRows<3>() * v;
  {
    const Eigen::Matrix3d& R_WB = d.oMi[1].rotation();
    const Eigen::Vector3d f_W = R_WB * d.nle.head<3>();
    L_G_dot_bias_.noalias() = R_WB * d.nle.segment<3>(3);
    L_G_dot_bias_ += (d.oMi[1].translation() - p_WCom_).cross(f_W);
  }
  // The contact bodies' joint velocities and bias accelerations without gravity (what forwardKinematics(q, v, 0)
  // would give), in the joint frames, from RNEA's: the only joints the frame quantities below read. The propagation
  // is linear and starts at -g, so a = a_gf + g: in W for the fused pass (oa = oa_gf + g, then to the joint frame),
  // in the joint frame for pinocchio's (a = a_gf + X_i0 g).
  for (int b = 0; b < model_->num_contact_bodies(); ++b) {
    const pinocchio::JointIndex j = m.frames[model_->impl().contact_frame_ids[b]].parentJoint;
    if (m.mimicking_joints.empty()) {
      d.v[j] = d.oMi[j].actInv(d.ov[j]);
      d.a[j] = d.oMi[j].actInv(d.oa_gf[j] + m.gravity);
    } else {
      d.a[j] = d.a_gf[j] + d.oMi[j].actInv(m.gravity);
    }
  }

  for (int b = 0; b < model_->num_contact_bodies(); ++b) {
    const pinocchio::FrameIndex f = model_->impl().contact_frame_ids[b];
    const pinocchio::Frame& frame = m.frames[f];
    const pinocchio::SE3 X_WF = d.oMi[frame.parentJoint] * frame.placement;
    d.oMf[f] = X_WF;
    R_WF_[b] = X_WF.rotation();
    p_WF_[b] = X_WF.translation();
    // The frame Jacobian (LOCAL_WORLD_ALIGNED: F's origin velocity and the angular velocity, in W) from the joint
    // Jacobians in W (spatial, at W's origin) on the body's support columns: v_F = v_O + w x p_WF. The other columns
    // keep the zeros of construction (what pinocchio::getFrameJacobian writes there). With mimic joints: pinocchio's.
    Eigen::Matrix<double, 6, Eigen::Dynamic>& J6 = J_WF_[b];
    if (m.mimicking_joints.empty()) {
      for (const int c : support_columns_[b]) {
        const auto Jc = d.J.col(c);
        J6.col(c).head<3>() = Jc.head<3>() + Jc.tail<3>().cross(p_WF_[b]);
        J6.col(c).tail<3>() = Jc.tail<3>();
      }
    } else {
      J6.setZero();
      pinocchio::getFrameJacobian(m, d, f, pinocchio::LOCAL_WORLD_ALIGNED, J6);
    }
    const pinocchio::Motion v_F = pinocchio::getFrameVelocity(m, d, f, pinocchio::LOCAL_WORLD_ALIGNED);
    const pinocchio::Motion a_F = pinocchio::getFrameClassicalAcceleration(m, d, f, pinocchio::LOCAL_WORLD_ALIGNED);
    V_WF_.col(b).head<3>() = v_F.linear();
    V_WF_.col(b).tail<3>() = v_F.angular();
    A_WF_.col(b).head<3>() = a_F.linear();
    A_WF_.col(b).tail<3>() = a_F.angular();
    const Eigen::Vector3d w = v_F.angular();
    const ContactBodySpec& body = model_->contact_body(b);
    const int offset = model_->contact_point_offset(b);
    for (std::size_t k = 0; k < body.p_FP_m.size(); ++k) {
      const int row = 3 * (offset + static_cast<int>(k));
      const Eigen::Vector3d r = R_WF_[b] * body.p_FP_m[k];  // p_FP expressed in W
      p_WP_.col(offset + k) = p_WF_[b] + r;
      // v_P = v_F + w x r  ->  J_P = J_lin - [r]x J_ang, on the body's support columns (the others stay 0).
      const Eigen::Matrix3d S = skew(r);
      for (const int c : support_columns_[b])
        J_.block<3, 1>(row, c) = J6.col(c).head<3>() - S * J6.col(c).tail<3>();
      J_v_.segment<3>(row) = v_F.linear() + w.cross(r);
      // a_P = a_F + alpha x r + w x (w x r), at q_ddot = 0.
      centripetal_.segment<3>(row) = w.cross(w.cross(r));
      Jdot_v_.segment<3>(row) = a_F.linear() + a_F.angular().cross(r) + centripetal_.segment<3>(row);
    }
  }
}

void RobotDynamics::difference(const Eigen::Ref<const Eigen::VectorXd>& q0, const Eigen::Ref<const Eigen::VectorXd>& q1,
                               Eigen::Ref<Eigen::VectorXd> dv) const {
  const pinocchio::Model& m = model_->impl().model;
  check_configuration(q0, m.nq, "q0");
  check_configuration(q1, m.nq, "q1");
  if (dv.size() != m.nv) throw std::invalid_argument("RobotDynamics::difference: dv must have nv entries");
  pinocchio::difference(m, q0, q1, dv);
}

void RobotDynamics::integrate(const Eigen::Ref<const Eigen::VectorXd>& q, const Eigen::Ref<const Eigen::VectorXd>& dv,
                              Eigen::Ref<Eigen::VectorXd> q_out) const {
  const pinocchio::Model& m = model_->impl().model;
  if (q.size() != m.nq || dv.size() != m.nv || q_out.size() != m.nq)
    throw std::invalid_argument("RobotDynamics::integrate: q, q_out must have nq entries and dv nv");
  pinocchio::integrate(m, q, dv, q_out);
}

void RobotDynamics::generalized_gravity(const Eigen::Ref<const Eigen::VectorXd>& q, Eigen::Ref<Eigen::VectorXd> g) {
  const pinocchio::Model& m = model_->impl().model;
  check_configuration(q, m.nq);
  if (g.size() != m.nv) throw std::invalid_argument("RobotDynamics::generalized_gravity: g must have nv entries");
  g = pinocchio::computeGeneralizedGravity(m, impl_->data, q);
}

void RobotDynamics::inverse_dynamics(const Eigen::Ref<const Eigen::VectorXd>& q, const Eigen::Ref<const Eigen::VectorXd>& v,
                                     const Eigen::Ref<const Eigen::VectorXd>& a, Eigen::Ref<Eigen::VectorXd> tau) {
  const pinocchio::Model& m = model_->impl().model;
  check_configuration(q, m.nq);
  check_vector("v", v, m.nv);
  check_vector("a", a, m.nv);
  if (tau.size() != m.nv) throw std::invalid_argument("RobotDynamics::inverse_dynamics: tau must have nv entries");
  tau = pinocchio::rnea(m, impl_->data, q, v, a);
}

}  // namespace locoqp
