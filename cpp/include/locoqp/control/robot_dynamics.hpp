#pragma once
/// @file
/// Everything the whole-body QP needs from rigid-body dynamics at one state, as plain Eigen results.
///
/// At a state (q, v) (Pinocchio conventions, see robot_model.hpp), update() computes, in the world
/// frame W (z up, flat ground assumed by the controller, not here):
///   H(q)               joint-space inertia matrix, nv x nv, symmetric (both triangles filled)
///   C(q, v)            nonlinear effects (Coriolis, centrifugal, gravity), nv:  H q_ddot + C = B tau + J' lambda
///   J_WP               translational Jacobian of each contact point P (fixed in its body frame F),
///                      world-aligned (v_WP = J_WP v, in W), stacked: rows 3k..3k+2 for point k, 3 Np x nv
///   (J_WP_dot v)       classical acceleration of each point at zero q_ddot (m/s^2, in W), 3 Np
///   J_WP v             velocity of each point (m/s, in W), 3 Np
///   w x (w x r)        centripetal acceleration of each point about its body frame origin (m/s^2, in W),
///                      w the body's angular velocity and r = p_WP - p_WF, 3 Np
///   p_WP               position of each point (m), 3 x Np
///   p_WCom, v_WCom     centre of mass position (m) and velocity (m/s) in W
///   J_WCom             COM Jacobian (v_WCom = J_WCom v), 3 x nv
///   (J_WCom_dot v)     COM acceleration at zero q_ddot (m/s^2), in W
///   R_WF, p_WF         pose of each contact body frame
///   A_G                centroidal momentum matrix (h_G = [m v_Com; L_G] = A_G v, angular momentum about the
///                      COM, in W), 6 x nv; L_G = A_G[3:6] v (kg m^2/s)
///   (A_G_dot v)_ang    rate of L_G at zero q_ddot (N m, in W)
///   J_WF               6 x nv Jacobian of each contact body frame, LOCAL_WORLD_ALIGNED (rows 0-2: the
///                      velocity of F's origin in W, rows 3-5: F's angular velocity in W)
///   V_WF, A_WF         twist [v; w] of each contact body frame and its classical acceleration at zero
///                      q_ddot [a_o; dw], both LOCAL_WORLD_ALIGNED (m/s, rad/s; m/s^2, rad/s^2), 6 x Nb
/// All buffers are allocated at construction: update() does not allocate.

#include <Eigen/Core>

#include <memory>
#include <vector>

#include "locoqp/control/robot_model.hpp"

namespace locoqp {

class RobotDynamics {
 public:
  explicit RobotDynamics(std::shared_ptr<const RobotModel> model);
  ~RobotDynamics();
  RobotDynamics(const RobotDynamics&) = delete;
  RobotDynamics& operator=(const RobotDynamics&) = delete;

  const RobotModel& model() const { return *model_; }

  /// Recomputes every quantity below at (q, v). Throws std::invalid_argument naming q or v when a size
  /// is wrong or an entry is not finite; the quaternion q[3:7] must have a norm within 1e-3 of 1.
  void update(const Eigen::Ref<const Eigen::VectorXd>& q, const Eigen::Ref<const Eigen::VectorXd>& v);

  const Eigen::MatrixXd& mass_matrix() const { return *H_; }
  const Eigen::VectorXd& nonlinear_effects() const { return *C_; }
  const Eigen::MatrixXd& contact_jacobian() const { return J_; }
  const Eigen::VectorXd& contact_bias_acceleration() const { return Jdot_v_; }
  const Eigen::VectorXd& contact_velocity() const { return J_v_; }
  const Eigen::VectorXd& contact_centripetal_acceleration() const { return centripetal_; }
  const Eigen::Matrix3Xd& contact_positions() const { return p_WP_; }
  const Eigen::Vector3d& com_position() const { return p_WCom_; }
  const Eigen::Vector3d& com_velocity() const { return v_WCom_; }
  const Eigen::Vector3d& com_bias_acceleration() const { return Jcom_dot_v_; }
  const Eigen::Matrix3Xd& com_jacobian() const { return J_com_; }
  const Eigen::Matrix<double, 6, Eigen::Dynamic>& centroidal_momentum_matrix() const { return *A_G_; }
  const Eigen::Vector3d& centroidal_angular_momentum() const { return L_G_; }
  const Eigen::Vector3d& centroidal_angular_bias() const { return L_G_dot_bias_; }
  const Eigen::Matrix3d& contact_body_rotation(int i) const { return R_WF_.at(i); }
  const Eigen::Vector3d& contact_body_position(int i) const { return p_WF_.at(i); }
  const Eigen::Matrix<double, 6, Eigen::Dynamic>& contact_body_jacobian(int i) const { return J_WF_.at(i); }
  /// The columns of v (ascending: the free flyer's 0-5, then the joints from the root out) on which contact body i's
  /// Jacobian J_WF and its points' rows of contact_jacobian() can be nonzero: the joints supporting the body. Every
  /// other column of those rows is exactly zero at every state.
  const std::vector<int>& contact_body_support_columns(int i) const { return support_columns_.at(i); }
  /// The structural non-zeros of column j of H(q) (the same at every q): the rows mass_matrix_column_supports(j)
  /// (the velocity indices that j's joint descends from, ascending, all < j) and the contiguous rows
  /// j .. j + mass_matrix_column_span(j) - 1 (j and the indices of its joint's subtree; Featherstone, "Rigid Body
  /// Dynamics Algorithms", 2008, sec. 6.4: H_ij = 0 unless i is an ancestor of j or j of i). Every other entry of
  /// column j is exactly zero at every state. For a model with mimic joints: all rows (no structure used).
  const std::vector<int>& mass_matrix_column_supports(int j) const { return h_supports_.at(j); }
  int mass_matrix_column_span(int j) const { return h_span_.at(j); }
  /// Column i: twist of contact body i (see the file comment), 6 x Nb.
  const Eigen::Matrix<double, 6, Eigen::Dynamic>& contact_body_twists() const { return V_WF_; }
  /// Column i: classical acceleration of contact body i at zero q_ddot, 6 x Nb.
  const Eigen::Matrix<double, 6, Eigen::Dynamic>& contact_body_bias_accelerations() const { return A_WF_; }

  /// dv = q1 (-) q0: the tangent vector that moves q0 to q1 in unit time (pinocchio::difference; the
  /// base part is the SE(3) log expressed in the base frame of q0). No allocation.
  void difference(const Eigen::Ref<const Eigen::VectorXd>& q0, const Eigen::Ref<const Eigen::VectorXd>& q1,
                  Eigen::Ref<Eigen::VectorXd> dv) const;
  /// q_out = q (+) dv: the configuration reached from q along the tangent vector dv in unit time
  /// (pinocchio::integrate, the inverse of difference()). q_out must not alias q. No allocation.
  void integrate(const Eigen::Ref<const Eigen::VectorXd>& q, const Eigen::Ref<const Eigen::VectorXd>& dv,
                 Eigen::Ref<Eigen::VectorXd> q_out) const;
  /// Generalized gravity forces g(q) (nv), i.e. C(q, 0). Uses the workspace: call after reading the
  /// results of update() that you need (it does not change them, except internal scratch).
  void generalized_gravity(const Eigen::Ref<const Eigen::VectorXd>& q, Eigen::Ref<Eigen::VectorXd> g);
  /// Inverse dynamics tau_total = H a + C for a full generalized force (nv), for tests and oracles.
  void inverse_dynamics(const Eigen::Ref<const Eigen::VectorXd>& q, const Eigen::Ref<const Eigen::VectorXd>& v,
                        const Eigen::Ref<const Eigen::VectorXd>& a, Eigen::Ref<Eigen::VectorXd> tau);

 private:
  struct Impl;
  std::shared_ptr<const RobotModel> model_;
  std::unique_ptr<Impl> impl_;
  const Eigen::MatrixXd* H_ = nullptr;  // Pinocchio's data.M (both triangles filled by update())
  const Eigen::VectorXd* C_ = nullptr;  // Pinocchio's data.nle
  Eigen::MatrixXd J_;
  Eigen::VectorXd Jdot_v_, J_v_, centripetal_;
  Eigen::Matrix3Xd p_WP_, J_com_;
  Eigen::Vector3d p_WCom_, v_WCom_, Jcom_dot_v_, L_G_, L_G_dot_bias_;
  const Eigen::Matrix<double, 6, Eigen::Dynamic>* A_G_ = nullptr;  // Pinocchio's data.Ag
  std::vector<Eigen::Matrix3d> R_WF_;
  std::vector<Eigen::Vector3d> p_WF_;
  std::vector<Eigen::Matrix<double, 6, Eigen::Dynamic>> J_WF_;
  std::vector<std::vector<int>> support_columns_;  // per contact body, see contact_body_support_columns()
  std::vector<std::vector<int>> h_supports_;  // per column of H, see mass_matrix_column_supports()
  std::vector<int> h_span_;                   // per column of H, see mass_matrix_column_span()
  Eigen::Matrix<double, 6, Eigen::Dynamic> V_WF_, A_WF_;
};

}  // namespace locoqp
