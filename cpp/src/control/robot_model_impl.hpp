#pragma once
// Private to the control library: the Pinocchio types behind RobotModel's pimpl. Include only from
// the .cpp files that run Pinocchio algorithms (each costs about a minute of compile time).

#include <pinocchio/multibody.hpp>

#include <vector>

#include "locoqp/control/robot_model.hpp"

namespace locoqp {

struct RobotModel::Impl {
  pinocchio::Model model;
  std::vector<pinocchio::FrameIndex> contact_frame_ids;  ///< one per contact body
};

}  // namespace locoqp
