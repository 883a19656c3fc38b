// The URDF parser lives in this translation unit only (it is the slowest Pinocchio header to compile).
#include "locoqp/control/robot_model.hpp"

#include <pinocchio/algorithm/center-of-mass.hpp>
#include <pinocchio/algorithm/joint-configuration.hpp>
#include <pinocchio/parsers/urdf.hpp>

#include <cmath>
#include <limits>
#include <sstream>
#include <stdexcept>

#include "robot_model_impl.hpp"

namespace locoqp {

RobotModel::RobotModel(const std::string& urdf_xml, std::vector<ContactBodySpec> contact_bodies)
    : impl_(std::make_unique<Impl>()), contact_bodies_(std::move(contact_bodies)) {
  pinocchio::Model& model = impl_->model;
  try {
    pinocchio::urdf::buildModelFromXML(urdf_xml, pinocchio::JointModelFreeFlyer(), model);
  } catch (const std::exception& e) {
    throw std::invalid_argument(std::string("RobotModel: urdf_xml could not be parsed as a URDF document: ") +
                                e.what());
  }
  if (model.njoints < 2 || model.joints[1].nq() != 7 || model.joints[1].nv() != 6) {
    throw std::invalid_argument("RobotModel: urdf_xml must describe a tree whose root gets a free flyer");
  }
  if (contact_bodies_.empty()) {
    throw std::invalid_argument("RobotModel: contact_bodies is empty; expected at least one contact body (a foot)");
  }
  if (static_cast<int>(contact_bodies_.size()) > kMaxContactBodies) {
    std::ostringstream msg;
    msg << "RobotModel: contact_bodies has " << contact_bodies_.size() << " entries, at most " << kMaxContactBodies
        << " are supported";
    throw std::invalid_argument(msg.str());
  }
  for (const ContactBodySpec& body : contact_bodies_) {
    if (!model.existFrame(body.frame_name)) {
      throw std::invalid_argument("RobotModel: contact body frame '" + body.frame_name + "' is not a frame of the URDF model");
    }
    if (body.p_FP_m.empty()) {
      throw std::invalid_argument("RobotModel: contact body '" + body.frame_name + "' has no contact points (p_FP_m)");
    }
    for (const Eigen::Vector3d& p : body.p_FP_m) {
      if (!p.allFinite()) {
        throw std::invalid_argument("RobotModel: contact body '" + body.frame_name + "' has a non-finite point in p_FP_m");
      }
    }
    impl_->contact_frame_ids.push_back(model.getFrameId(body.frame_name));
    point_offset_.push_back(num_points_);
    num_points_ += static_cast<int>(body.p_FP_m.size());
  }

  const int na = model.nv - 6;
  actuated_q_index_.resize(na);
  actuated_names_.resize(na);
  for (pinocchio::JointIndex j = 2; j < static_cast<pinocchio::JointIndex>(model.njoints); ++j) {
    const auto& joint = model.joints[j];
    if (joint.nq() != 1 || joint.nv() != 1) {
      std::ostringstream msg;
      msg << "RobotModel: joint '" << model.names[j] << "' has nq = " << joint.nq() << ", nv = " << joint.nv()
          << "; only one-degree-of-freedom joints (revolute with limits, prismatic) are supported after the root";
      throw std::invalid_argument(msg.str());
    }
    actuated_q_index_[joint.idx_v() - 6] = joint.idx_q();
    actuated_names_[joint.idx_v() - 6] = model.names[j];
  }
  q_min_ = model.lowerPositionLimit;
  q_max_ = model.upperPositionLimit;
  q_min_.head<7>().setConstant(-std::numeric_limits<double>::infinity());
  q_max_.head<7>().setConstant(std::numeric_limits<double>::infinity());
  effort_limit_ = model.upperEffortLimit.tail(na);
}

RobotModel::~RobotModel() = default;

int RobotModel::nq() const { return impl_->model.nq; }
int RobotModel::nv() const { return impl_->model.nv; }

double RobotModel::total_mass_kg() const { return pinocchio::computeTotalMass(impl_->model); }

Eigen::Vector3d RobotModel::gravity_W_mps2() const { return impl_->model.gravity.linear(); }

Eigen::VectorXd RobotModel::neutral_configuration() const { return pinocchio::neutral(impl_->model); }

}  // namespace locoqp
