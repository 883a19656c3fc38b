#pragma once
/// @file
/// The rigid-body model of a floating-base robot and its contact geometry, built once from URDF.
///
/// Conventions are Pinocchio's (the model is a pinocchio::Model behind a pimpl, so that this header
/// does not pull in Pinocchio): q = [p_WB (m); quat_WB (x, y, z, w); joint positions], nq entries;
/// v = [v_B (m/s) and w_B (rad/s) expressed in the base frame B; joint velocities], nv entries.
/// Every degree of freedom after the six of the free flyer is actuated by one motor (B = [0; I]).

#include <Eigen/Core>

#include <memory>
#include <string>
#include <vector>

namespace locoqp {

/// A body that can touch the ground (a foot sole): a frame F of the model and the points P fixed in it
/// where the ground may push (for a foot, the four corners of the sole).
struct ContactBodySpec {
  std::string frame_name;               ///< name of a frame of the URDF model (link or joint frame)
  std::vector<Eigen::Vector3d> p_FP_m;  ///< contact points in F (m), at least one
};

/// Immutable robot model: kinematic tree, inertias, limits and contact points. Share one instance
/// between any number of RobotDynamics workspaces (it is never written after construction).
class RobotModel {
 public:
  /// Most contact bodies a model may declare (contact sets are bit masks over them).
  static constexpr int kMaxContactBodies = 16;

  /// Parses `urdf_xml` (the URDF document itself, not a path) with a free-flyer root joint.
  /// Throws std::invalid_argument when the XML does not parse, a contact frame does not exist, a body
  /// has no points, there are more than kMaxContactBodies bodies, or a non-root joint is not a
  /// one-degree-of-freedom joint (nq = nv = 1, e.g. revolute or prismatic).
  RobotModel(const std::string& urdf_xml, std::vector<ContactBodySpec> contact_bodies);
  ~RobotModel();
  RobotModel(const RobotModel&) = delete;
  RobotModel& operator=(const RobotModel&) = delete;

  int nq() const;
  int nv() const;
  /// Number of actuated degrees of freedom, nv - 6.
  int na() const { return nv() - 6; }
  double total_mass_kg() const;
  /// Gravity acceleration vector in W (m/s^2), (0, 0, -9.81) by default.
  Eigen::Vector3d gravity_W_mps2() const;

  int num_contact_bodies() const { return static_cast<int>(contact_bodies_.size()); }
  /// Total number of contact points over all bodies.
  int num_contact_points() const { return num_points_; }
  const ContactBodySpec& contact_body(int i) const { return contact_bodies_.at(i); }
  /// Index of the first point of body i in the stacked list of all contact points.
  int contact_point_offset(int i) const { return point_offset_.at(i); }

  /// Names of the actuated joints in the order of v[6:] (and of tau).
  const std::vector<std::string>& actuated_joint_names() const { return actuated_names_; }
  /// Index into q of the position of each actuated degree of freedom (na entries).
  const Eigen::VectorXi& actuated_q_index() const { return actuated_q_index_; }
  /// Joint position limits from the URDF (nq entries; +-inf or the URDF's defaults for the free flyer).
  const Eigen::VectorXd& lower_position_limit() const { return q_min_; }
  const Eigen::VectorXd& upper_position_limit() const { return q_max_; }
  /// Torque limits of the actuated joints from the URDF effort attribute (na entries, N m or N).
  const Eigen::VectorXd& effort_limit() const { return effort_limit_; }
  /// The model's neutral configuration (identity base at the origin, zero joints where allowed).
  Eigen::VectorXd neutral_configuration() const;

  /// Pinocchio's model, for the control library's own translation units (opaque elsewhere).
  struct Impl;
  const Impl& impl() const { return *impl_; }

 private:
  std::unique_ptr<Impl> impl_;
  std::vector<ContactBodySpec> contact_bodies_;
  std::vector<int> point_offset_;
  int num_points_ = 0;
  std::vector<std::string> actuated_names_;
  Eigen::VectorXi actuated_q_index_;
  Eigen::VectorXd q_min_, q_max_, effort_limit_;
};

}  // namespace locoqp
