// Python bindings of the whole-body controller (locoqp._control). No Pinocchio header here: the model
// and the dynamics are behind RobotModel / RobotDynamics.
//
// ZmpPlanSample and ZmpPlan are bound by locoqp._planning, QpSettings by locoqp._solver; this module
// imports both when it loads. Enums of the solver are returned as their names (strings).

#include <nanobind/eigen/dense.h>
#include <nanobind/nanobind.h>
#include <nanobind/stl/pair.h>
#include <nanobind/stl/shared_ptr.h>
#include <nanobind/stl/string.h>
#include <nanobind/stl/vector.h>

#include <cstdint>
#include <limits>
#include <stdexcept>


#include "locoqp/control/robot_dynamics.hpp"
#include "locoqp/control/robot_model.hpp"
#include "locoqp/control/swing_foot_task.hpp"
#include "locoqp/control/whole_body_controller.hpp"
#include "numpy_out.hpp"

namespace nb = nanobind;
using namespace nb::literals;
using namespace locoqp;

/// A read-only vector argument taken without a copy from a contiguous float64 array (copied otherwise).
using CRef = Eigen::Ref<const Eigen::VectorXd>;

void bindWalking(nb::module_& m);  // walking_bindings.cpp

NB_MODULE(_control, m) {
  m.doc() = "locoqp whole-body QP controller (C++ core on Pinocchio)";
  // QpSettings (params.qp) is bound by locoqp._solver, ZmpPlanSample and ZmpPlan by locoqp._planning:
  // import them first so that their types are registered (each C++ type is bound exactly once).
  nb::module_::import_("locoqp._solver");
  nb::module_::import_("locoqp._planning");

  nb::class_<RobotModel>(m, "RobotModel", "Rigid-body model from URDF XML with a free flyer, plus contact points")
      .def("__init__",
           [](RobotModel* self, const std::string& xml, const std::vector<std::pair<std::string, Eigen::MatrixXd>>& bodies) {
             // placement construction through a temporary spec list
             std::vector<ContactBodySpec> specs;
             for (const auto& [frame, points] : bodies) {
               if (points.cols() != 3)
                 throw std::invalid_argument("RobotModel: contact points of '" + frame + "' must be an (n, 3) array");
               ContactBodySpec s;
               s.frame_name = frame;
               for (Eigen::Index i = 0; i < points.rows(); ++i) s.p_FP_m.emplace_back(points.row(i).transpose());
               specs.push_back(std::move(s));
             }
             new (self) RobotModel(xml, std::move(specs));
           },
           "urdf_xml"_a, "contact_bodies"_a,
           "contact_bodies: list of (frame name, (n, 3) points in that frame, m)")
      .def_prop_ro("nq", &RobotModel::nq)
      .def_prop_ro("nv", &RobotModel::nv)
      .def_prop_ro("na", &RobotModel::na)
      .def_prop_ro("total_mass_kg", &RobotModel::total_mass_kg)
      .def_prop_ro("gravity_W_mps2", &RobotModel::gravity_W_mps2)
      .def_prop_ro("num_contact_bodies", &RobotModel::num_contact_bodies)
      .def_prop_ro("num_contact_points", &RobotModel::num_contact_points)
      .def("contact_point_offset", &RobotModel::contact_point_offset, "body"_a)
      .def_prop_ro("actuated_joint_names", &RobotModel::actuated_joint_names)
      .def_prop_ro("lower_position_limit", &RobotModel::lower_position_limit)
      .def_prop_ro("upper_position_limit", &RobotModel::upper_position_limit)
      .def_prop_ro("effort_limit", &RobotModel::effort_limit)
      .def("neutral_configuration", &RobotModel::neutral_configuration);

  nb::class_<RobotDynamics>(m, "RobotDynamics", "H, C, contact and COM Jacobians at a state (world frame)")
      .def(nb::init<std::shared_ptr<const RobotModel>>(), "model"_a)
      .def("update", &RobotDynamics::update, "q"_a, "v"_a)
      .def_prop_ro("mass_matrix", &RobotDynamics::mass_matrix)
      .def_prop_ro("nonlinear_effects", &RobotDynamics::nonlinear_effects)
      .def_prop_ro("contact_jacobian", &RobotDynamics::contact_jacobian)
      .def_prop_ro("contact_bias_acceleration", &RobotDynamics::contact_bias_acceleration)
      .def_prop_ro("contact_velocity", &RobotDynamics::contact_velocity)
      .def_prop_ro("contact_positions", [](const RobotDynamics& d) { return Eigen::MatrixXd(d.contact_positions().transpose()); },
                   "(Np, 3) contact point positions in W (m)")
      .def_prop_ro("com_position", &RobotDynamics::com_position)
      .def_prop_ro("com_velocity", &RobotDynamics::com_velocity)
      .def_prop_ro("com_bias_acceleration", &RobotDynamics::com_bias_acceleration)
      .def_prop_ro("com_jacobian", [](const RobotDynamics& d) { return Eigen::MatrixXd(d.com_jacobian()); })
      .def_prop_ro("centroidal_momentum_matrix", [](const RobotDynamics& d) { return Eigen::MatrixXd(d.centroidal_momentum_matrix()); })
      .def_prop_ro("centroidal_angular_momentum", &RobotDynamics::centroidal_angular_momentum)
      .def_prop_ro("centroidal_angular_bias", &RobotDynamics::centroidal_angular_bias)
      .def("contact_body_rotation", &RobotDynamics::contact_body_rotation, "body"_a)
      .def("contact_body_position", &RobotDynamics::contact_body_position, "body"_a)
      .def("contact_body_jacobian", &RobotDynamics::contact_body_jacobian, "body"_a,
           "6 x nv Jacobian of contact body frame F, LOCAL_WORLD_ALIGNED ([v_F; w_F] in W)")
      .def_prop_ro("contact_body_twists", &RobotDynamics::contact_body_twists, "6 x Nb: [v_F; w_F] in W per body")
      .def_prop_ro("contact_body_bias_accelerations", &RobotDynamics::contact_body_bias_accelerations,
                   "6 x Nb: classical acceleration [a_F; dw_F] in W at zero q_ddot per body")
      .def("difference",
           [](const RobotDynamics& d, const Eigen::VectorXd& q0, const Eigen::VectorXd& q1) {
             Eigen::VectorXd dv(d.model().nv());
             d.difference(q0, q1, dv);
             return dv;
           },
           "q0"_a, "q1"_a)
      .def("generalized_gravity",
           [](RobotDynamics& d, const Eigen::VectorXd& q) {
             Eigen::VectorXd g(d.model().nv());
             d.generalized_gravity(q, g);
             return g;
           },
           "q"_a)
      .def("inverse_dynamics",
           [](RobotDynamics& d, const Eigen::VectorXd& q, const Eigen::VectorXd& v, const Eigen::VectorXd& a) {
             Eigen::VectorXd tau(d.model().nv());
             d.inverse_dynamics(q, v, a, tau);
             return tau;
           },
           "q"_a, "v"_a, "a"_a);

  using P = WholeBodyControllerParams;
  nb::class_<P>(m, "WholeBodyControllerParams", "Weights, gains and limits of the whole-body QP")
      .def_static("defaults", &P::defaults, "model"_a)
      .def("validate", &P::validate, "model"_a)
      .def_rw("posture_weight", &P::posture_weight)
      .def_rw("kp", &P::kp)
      .def_rw("kd", &P::kd)
      .def_rw("force_weight", &P::force_weight)
      .def_rw("slack_weight", &P::slack_weight)
      .def_rw("slack_bound_mps2", &P::slack_bound_mps2)
      .def_rw("contact_velocity_gain", &P::contact_velocity_gain)
      .def_rw("friction_coefficient", &P::friction_coefficient)
      .def_rw("slip_speed_mps", &P::slip_speed_mps)
      .def_rw("com_offset_xy_m", &P::com_offset_xy_m)
      .def_rw("tau_min", &P::tau_min)
      .def_rw("tau_max", &P::tau_max)
      .def_rw("q_min", &P::q_min)
      .def_rw("q_max", &P::q_max)
      .def_rw("torque_limit_tolerance_Nm", &P::torque_limit_tolerance_Nm)
      .def_rw("fallback_kp", &P::fallback_kp)
      .def_rw("fallback_kd", &P::fallback_kd)
      .def_rw("fallback_hold_ticks", &P::fallback_hold_ticks)
      .def_rw("qp", &P::qp);

  nb::class_<TickInfo>(m, "TickInfo", "Diagnostics of one control tick (times in s)")
      .def_prop_ro("status", [](const TickInfo& i) { return std::string(toString(i.status)); })
      .def_prop_ro("qp_status", [](const TickInfo& i) { return std::string(toString(i.qp_status)); })
      .def_prop_ro("qp_path", [](const TickInfo& i) { return std::string(toString(i.qp_path)); })
      .def_prop_ro("qp_message", [](const TickInfo& i) { return std::string(i.qp_message ? i.qp_message : ""); })
      .def_ro("slip_mask", &TickInfo::slip_mask, "bit body: a contact body in the QP whose active points slide")
      .def_ro("max_slip_speed_mps", &TickInfo::max_slip_speed_mps)
      .def_ro("qp_iterations", &TickInfo::qp_iterations)
      .def_ro("active_inequalities", &TickInfo::active_inequalities)
      .def_ro("active_bounds", &TickInfo::active_bounds)
      .def_prop_ro("active_set_size", [](const TickInfo& i) { return i.active_inequalities + i.active_bounds; })
      .def_ro("primal_residual", &TickInfo::primal_residual)
      .def_ro("dual_residual", &TickInfo::dual_residual)
      .def_ro("complementarity", &TickInfo::complementarity)
      .def_ro("objective", &TickInfo::objective)
      .def_ro("active_set_reset", &TickInfo::active_set_reset)
      .def_ro("num_active_points", &TickInfo::num_active_points)
      .def_ro("contact_mask", &TickInfo::contact_mask)
      .def_ro("point_mask", &TickInfo::point_mask)
      .def_ro("swing_mask", &TickInfo::swing_mask)
      .def_ro("torque_violation_Nm", &TickInfo::torque_violation_Nm)
      .def_ro("time_model_update_s", &TickInfo::time_model_update_s)
      .def_ro("time_qp_build_s", &TickInfo::time_qp_build_s)
      .def_ro("time_solve_s", &TickInfo::time_solve_s)
      .def_ro("time_total_s", &TickInfo::time_total_s)
      .def("__repr__", [](const TickInfo& i) {
        return std::string("TickInfo(status=") + toString(i.status) + ", qp_path=" + toString(i.qp_path) +
               ", qp_iterations=" + std::to_string(i.qp_iterations) + ", time_total_us=" +
               std::to_string(i.time_total_s * 1e6) + ")";
      });

  using SP = SwingFootTaskParams;
  nb::class_<SP>(m, "SwingFootTaskParams", "Gains of a swing-foot task (see swing_foot_task.hpp)")
      .def(nb::init<>())
      .def("__init__",
           [](SP* self, double kp, double kd, double damping, double max_acc, double singular_damping,
              double singular_value_threshold) {
             new (self) SP{kp, kd, damping, singular_damping, singular_value_threshold, max_acc};
           },
           "kp"_a, "kd"_a, "damping"_a = 1e-3, "max_linear_acceleration_mps2"_a = std::numeric_limits<double>::infinity(),
           "singular_damping"_a = 0.0, "singular_value_threshold"_a = 0.05)
      .def("validate", &SP::validate)
      .def_rw("kp", &SP::kp)
      .def_rw("kd", &SP::kd)
      .def_rw("damping", &SP::damping)
      .def_rw("singular_damping", &SP::singular_damping)
      .def_rw("singular_value_threshold", &SP::singular_value_threshold)
      .def_rw("max_linear_acceleration_mps2", &SP::max_linear_acceleration_mps2);

  nb::class_<SwingFootTask>(m, "SwingFootTask", "Task-space PD of a free foot, solved for its leg's joints")
      .def(nb::init<const RobotModel&, int, const Eigen::Vector3d&, const std::vector<int>&, const SP&>(), "model"_a,
           "body"_a, "p_FS_m"_a, "leg_v_indices"_a, "params"_a)
      .def_prop_ro("body", &SwingFootTask::body)
      .def_prop_ro("sole_offset_F", &SwingFootTask::sole_offset_F)
      .def_prop_ro("leg_v_indices", &SwingFootTask::leg_v_indices)
      .def_prop_ro("params", &SwingFootTask::params)
      .def_prop_ro("last_damping", &SwingFootTask::lastDamping)
      .def("apply",
           [](SwingFootTask& task, const RobotDynamics& dyn, const Eigen::VectorXd& q, const Eigen::VectorXd& v,
              const Eigen::Vector3d& p, const Eigen::Matrix3d& R, const Eigen::Vector3d& vel, const Eigen::Vector3d& w,
              const Eigen::Vector3d& a, const Eigen::Vector3d& dw, Eigen::VectorXd q_des, Eigen::VectorXd v_des,
              Eigen::VectorXd a_des) {
             if (q_des.size() != dyn.model().nq() || v_des.size() != dyn.model().nv() || a_des.size() != dyn.model().nv())
               throw std::invalid_argument("SwingFootTask.apply: q_des (nq), v_des, a_des (nv) have wrong sizes");
             task.apply(dyn, q, v, SwingFootReference{p, R, vel, w, a, dw}, q_des, v_des, a_des);
             return nb::make_tuple(q_des, v_des, a_des);
           },
           "dynamics"_a, "q"_a, "v"_a, "p_WS"_a, "R_WF"_a, "v_WS"_a, "w_WF"_a, "a_WS"_a, "dw_WF"_a, "q_des"_a, "v_des"_a,
           "a_des"_a, "For tests: (q_des, v_des, a_des) with the leg's entries from the task (dynamics updated at q, v)")
      .def_prop_ro("sole_jacobian", [](const SwingFootTask& t) { return Eigen::MatrixXd(t.soleJacobian()); })
      .def_prop_ro("sole_twist", [](const SwingFootTask& t) { return Eigen::VectorXd(t.soleTwist()); })
      .def_prop_ro("sole_bias_acceleration", [](const SwingFootTask& t) { return Eigen::VectorXd(t.soleBiasAcceleration()); });

  nb::class_<WholeBodyController>(m, "WholeBodyControllerCore", "The C++ whole-body QP controller")
      .def(nb::init<std::shared_ptr<const RobotModel>, const WholeBodyControllerParams&>(), "model"_a, "params"_a)
      .def("step",
           [](WholeBodyController& c, double t, CRef q, CRef v, std::uint32_t mask, const ZmpPlanSample& plan, CRef q_des,
              CRef v_des, CRef a_des) {
             c.step(t, q, v, mask, plan, q_des, v_des, a_des);
             return bindings::freshVector(c.tau());
           },
           "t"_a, "q"_a, "v"_a, "contact_mask"_a, "plan"_a, "q_des"_a, "v_des"_a, "a_des"_a,
           "One tick with a ZMP plan sample; returns tau (na,)")
      .def("step_plan",
           [](WholeBodyController& c, double t, CRef q, CRef v, std::uint32_t mask, const ZmpPlan& plan, CRef q_des,
              CRef v_des, CRef a_des) {
             c.step(t, q, v, mask, plan, q_des, v_des, a_des);
             return bindings::freshVector(c.tau());
           },
           "t"_a, "q"_a, "v"_a, "contact_mask"_a, "plan"_a, "q_des"_a, "v_des"_a, "a_des"_a,
           "One tick, sampling a C++ ZmpPlan at t; returns tau (na,)")
      .def("reset", &WholeBodyController::reset)
      .def("set_swing_foot_task", &WholeBodyController::setSwingFootTask, "task"_a)
      .def("remove_swing_foot_task", &WholeBodyController::removeSwingFootTask, "body"_a)
      .def("has_swing_foot_task", &WholeBodyController::hasSwingFootTask, "body"_a)
      .def("swing_foot_task", &WholeBodyController::swingFootTask, "body"_a, nb::rv_policy::copy)
      .def("set_swing_foot_task_params", &WholeBodyController::setSwingFootTaskParams, "body"_a, "params"_a)
      .def("set_swing_foot_reference",
           [](WholeBodyController& c, int body, const Eigen::Vector3d& p, const Eigen::Matrix3d& R, const Eigen::Vector3d& v,
              const Eigen::Vector3d& w, const Eigen::Vector3d& a, const Eigen::Vector3d& dw) {
             c.setSwingFootReference(body, SwingFootReference{p, R, v, w, a, dw});
           },
           "body"_a, "p_WS"_a, "R_WF"_a, "v_WS"_a, "w_WF"_a, "a_WS"_a, "dw_WF"_a,
           "The next step applies body's swing-foot task with this sole reference (W: m, m/s, m/s^2; rad/s, rad/s^2)")
      .def("set_contact_point_mask", &WholeBodyController::setContactPointMask, "body"_a, "point_mask"_a,
           "From the next tick, only the points of `body` with their bit set in point_mask (bit j: point j of the "
           "body) may carry force while it is in contact (a change resets the warm start)")
      .def("contact_point_mask", &WholeBodyController::contactPointMask, "body"_a)
      .def("set_com_offset", &WholeBodyController::setComOffset, "com_offset_xy_m"_a,
           "params.com_offset_xy_m (m, W) without a warm-start reset")
      .def("set_params", &WholeBodyController::setParams, "params"_a)
      .def_prop_ro("params", &WholeBodyController::params)
      .def_prop_ro("tau", &WholeBodyController::tau)
      .def_prop_ro("q_ddot", &WholeBodyController::q_ddot)
      .def_prop_ro("contact_forces", [](const WholeBodyController& c) { return Eigen::MatrixXd(c.contact_forces().transpose()); },
                   "(Np, 3) contact forces in W (N)")
      .def_prop_ro("info", &WholeBodyController::info, nb::rv_policy::copy)
      .def_prop_ro("planned_cop", &WholeBodyController::plannedCentreOfPressure,
                   "(2,) centre of pressure of the last tick's QP contact forces (x, y in W, m)")
      .def_prop_ro("planned_normal_force_N", &WholeBodyController::plannedNormalForce,
                   "total vertical QP contact force of the last tick (N); 0 after a fallback")
      .def_prop_ro("planned_com_acceleration", &WholeBodyController::plannedComAcceleration,
                   "(3,) model COM acceleration of the last QP solution (m/s^2, W); NaN after a fallback")
      .def_prop_ro("planned_angular_momentum_rate", &WholeBodyController::plannedAngularMomentumRate,
                   "(3,) centroidal angular momentum rate of the last QP solution (N m, W); NaN after a fallback")
      .def_prop_ro("angular_momentum", [](const WholeBodyController& c) { return Eigen::Vector3d(c.dynamics().centroidal_angular_momentum()); },
                   "(3,) model centroidal angular momentum at the last tick's state (kg m^2/s, W)")
      .def_prop_ro("com_velocity", [](const WholeBodyController& c) { return Eigen::Vector3d(c.dynamics().com_velocity()); },
                   "(3,) model COM velocity at the last tick's state (m/s, W)")
      .def_prop_ro("com_position", [](const WholeBodyController& c) { return Eigen::Vector3d(c.dynamics().com_position()); },
                   "(3,) model COM position at the last tick's state (m, W)")
      .def_prop_ro("contact_positions", [](const WholeBodyController& c) { return Eigen::MatrixXd(c.dynamics().contact_positions().transpose()); },
                   "(Np, 3) contact point positions of the last tick in W (m)")
      .def_prop_ro("friction_basis", [](const WholeBodyController& c) { return Eigen::MatrixXd(c.frictionBasis()); })
      .def_prop_ro("num_variables", &WholeBodyController::numVariables)
      .def_prop_ro("num_equalities", &WholeBodyController::numEqualities)
      .def("qp_hessian", [](const WholeBodyController& c) { return c.qpHessian().toDense(); })
      .def("qp_structured_hessian", [](const WholeBodyController& c) { return BlockDiagonalHessian(c.qpHessian()); },
           "The last tick's Hessian with its block structure (a copy, locoqp.solver.BlockDiagonalHessian)")
      .def("qp_gradient", [](const WholeBodyController& c) { return Eigen::VectorXd(c.qpGradient()); })
      .def("qp_equalities", [](const WholeBodyController& c) {
        return std::make_pair(Eigen::MatrixXd(c.qpEqualityMatrix()), Eigen::VectorXd(c.qpEqualityVector()));
      })
      .def("qp_inequalities", [](const WholeBodyController& c) {
        return std::make_pair(c.qpInequalityMatrix(), c.qpInequalityVector());
      })
      .def("qp_bounds", [](const WholeBodyController& c) { return std::make_pair(c.qpLowerBound(), c.qpUpperBound()); })
      .def("qp_solution", [](const WholeBodyController& c) { return Eigen::VectorXd(c.qpResult().z()); });

  bindWalking(m);
}
