// Python bindings of the walking tick (part of locoqp._control): the plan's sample table, the support tracker,
// the COM-offset estimator and the C++ walking controller. The tables come in as NumPy arrays (one row per
// item), copied once at set_plan time.

#include <nanobind/eigen/dense.h>
#include <nanobind/nanobind.h>
#include <nanobind/stl/shared_ptr.h>
#include <nanobind/stl/array.h>
#include <nanobind/stl/string.h>

#include <chrono>
#include <ctime>
#include <memory>
#include <stdexcept>
#include <string>

#include "locoqp/control/com_offset_estimator.hpp"
#include "locoqp/control/recovery_planner.hpp"
#include "locoqp/control/robot_dynamics.hpp"
#include "locoqp/control/support_tracker.hpp"
#include "locoqp/control/walking_controller.hpp"
#include "locoqp/control/walking_plan_table.hpp"
#include "numpy_out.hpp"

namespace nb = nanobind;
using namespace nb::literals;
using namespace locoqp;

namespace {

using CRef = Eigen::Ref<const Eigen::VectorXd>;

std::shared_ptr<WalkingPlanTable> makeTable(double t_start_s, double dt_s, const Eigen::MatrixXd& q, const Eigen::MatrixXd& v,
                                            const Eigen::MatrixXd& a, const Eigen::MatrixXd& dq, const Eigen::MatrixXd& steps,
                                            const Eigen::MatrixXd& swings, const Eigen::MatrixXd& stance_left,
                                            const Eigen::MatrixXd& stance_right, const Eigen::MatrixXd& toe_offs,
                                            const ZmpPlan& zmp, double com_z0_m, const Eigen::MatrixXd& blends,
                                            const Eigen::VectorXd& support_t, const Eigen::VectorXd& support_z) {
  return WalkingPlanTable::fromPacked(t_start_s, dt_s, q, v, a, dq, steps, swings, stance_left, stance_right, toe_offs,
                                      std::make_shared<const ZmpPlan>(zmp), com_z0_m, blends, support_t, support_z);
}

}  // namespace

void bindWalking(nb::module_& m) {
  nb::class_<WalkingPlanTable>(m, "WalkingPlanTable", "A walking plan's per-tick sample table (walking_plan_table.hpp)")
      .def(nb::new_(&makeTable), "t_start_s"_a, "dt_s"_a, "q_table"_a, "v_table"_a, "a_table"_a, "dq_table"_a,
           "steps"_a, "swings"_a, "stance_left"_a, "stance_right"_a, "toe_offs"_a, "zmp_plan"_a, "com_z0_m"_a,
           "com_blends"_a, "support_t_s"_a, "support_z_m"_a,
           "Tables, one row per item: q_table (N, nq), v_table, a_table (N, nv), dq_table (N-1, nv), and the packed "
           "rows of WalkingPlanTable::fromPacked (walking_plan_table.hpp)")
      .def_prop_ro("t_start_s", &WalkingPlanTable::startTime)
      .def_prop_ro("t_end_s", &WalkingPlanTable::endTime)
      .def_prop_ro("num_steps", [](const WalkingPlanTable& p) { return p.steps().size(); })
      .def_prop_ro("steps", [](const WalkingPlanTable& p) {
             Eigen::MatrixXd out(static_cast<Eigen::Index>(p.steps().size()), 3);
             for (std::size_t i = 0; i < p.steps().size(); ++i)
               out.row(static_cast<Eigen::Index>(i)) << p.steps()[i].side, p.steps()[i].t_liftoff_s, p.steps()[i].t_touchdown_s;
             return out;
           }, "(n, 3) [side, t_liftoff_s, t_touchdown_s] of the steps")
      .def("step_in_flight", &WalkingPlanTable::stepInFlight, "t_s"_a, "Index of the step in flight at t, or -1")
      .def("toe_off_side", &WalkingPlanTable::toeOffSide, "t_s"_a)
      .def("foot_pose", [](const WalkingPlanTable& p, int side, double t) {
             if (side != 0 && side != 1) throw std::invalid_argument("side must be 0 (left) or 1 (right)");
             const PlannedFootPose& x = p.footPose(side, t);
             return nb::make_tuple(Eigen::Vector3d(x.p_WS), Eigen::Matrix3d(x.R_WF));
           }, "side"_a, "t_s"_a, "(p_WS (3,), R_WF (3, 3)) of the planned pose of a foot at t")
      .def("swing_target", [](const WalkingPlanTable& p, int step, double t) {
             if (step < 0 || step >= static_cast<int>(p.steps().size())) throw std::invalid_argument("step out of range");
             SwingFootReference r;
             p.steps()[step].swing.sample(t, r);
             return nb::make_tuple(Eigen::Vector3d(r.p_WS), Eigen::Matrix3d(r.R_WF), Eigen::Vector3d(r.v_WS),
                                   Eigen::Vector3d(r.w_WF), Eigen::Vector3d(r.a_WS), Eigen::Vector3d(r.dw_WF));
           }, "step"_a, "t_s"_a, "(p, R, v, w, a, dw) of a step's sole target at t (W)")
      .def("com_height", &WalkingPlanTable::comHeight, "t_s"_a)
      .def("support_height", &WalkingPlanTable::supportHeight, "t_s"_a);

  nb::class_<ComOffsetEstimator>(m, "ComOffsetEstimatorCore", "COM-offset estimate (com_offset_estimator.hpp)")
      .def(nb::init<double, double, double>(), "weight_N"_a, "time_constant_s"_a = 1.0, "max_offset_m"_a = 0.1)
      .def("reset", &ComOffsetEstimator::reset)
      .def("update", &ComOffsetEstimator::update, "t_s"_a, "angular_momentum_W"_a, "planned_angular_momentum_rate_W"_a,
           "contact_key"_a, "base_yaw_rad"_a, nb::rv_policy::copy)
      .def_prop_ro("offset_xy_m", [](const ComOffsetEstimator& e) { return Eigen::Vector2d(e.offset_xy_m()); })
      .def_prop_ro("offset_H_m", [](const ComOffsetEstimator& e) { return Eigen::Vector2d(e.offset_H_m()); })
      .def_prop_ro("saturated", &ComOffsetEstimator::saturated)
      .def_prop_ro("samples", &ComOffsetEstimator::samples)
      .def_prop_ro("weight_N", &ComOffsetEstimator::weight_N)
      .def_prop_ro("time_constant_s", &ComOffsetEstimator::time_constant_s)
      .def_prop_ro("max_offset_m", &ComOffsetEstimator::max_offset_m);

  using RP = RecoveryPlannerParams;
  nb::class_<RP>(m, "RecoveryPlannerParams", "Settings of push recovery by stepping (recovery_planner.hpp)")
      .def(nb::init<>())
      .def("validate", &RP::validate)
      .def_rw("stepper", &RP::stepper, "CapturePointStepperParams (locoqp._planning)")
      .def_rw("walking_error_m", &RP::walking_error_m)
      .def_rw("walking_max_step_width_m", &RP::walking_max_step_width_m)
      .def_rw("walking_follow_up_max_step_width_m", &RP::walking_follow_up_max_step_width_m)
      .def_rw("follow_up_dcm_outside_m", &RP::follow_up_dcm_outside_m)
      .def_rw("settle_double_support_s", &RP::settle_double_support_s)
      .def_rw("hold_s", &RP::hold_s)
      .def_rw("apex_height_m", &RP::apex_height_m)
      .def_rw("lead_a", &RP::lead_a)
      .def_rw("lead_b", &RP::lead_b)
      .def_rw("min_remaining_swing_s", &RP::min_remaining_swing_s)
      .def_rw("min_replan_interval_s", &RP::min_replan_interval_s)
      .def_rw("reaim_distance_m", &RP::reaim_distance_m)
      .def_rw("fall_prediction_hold_s", &RP::fall_prediction_hold_s)
      .def_rw("fit_hold_posture", &RP::fit_hold_posture)
      .def_rw("fit_hold_min_stagger_m", &RP::fit_hold_min_stagger_m)
      .def_rw("touchdown_capture_hold_s", &RP::touchdown_capture_hold_s)
      .def_rw("touchdown_capture_min_stagger_m", &RP::touchdown_capture_min_stagger_m)
      .def_rw("Q", &RP::Q)
      .def_rw("R", &RP::R);

  nb::class_<RecoveryCheck>(m, "RecoveryCheck", "What the recovery trigger saw (recovery_planner.hpp)")
      .def_ro("xi_W", &RecoveryCheck::xi_W)
      .def_ro("holdable_margin_m", &RecoveryCheck::holdable_margin_m)
      .def_ro("walking_error_m", &RecoveryCheck::walking_error_m)
      .def_ro("standing", &RecoveryCheck::standing)
      .def_ro("from_walk", &RecoveryCheck::from_walk)
      .def_ro("in_recovery_swing", &RecoveryCheck::in_recovery_swing)
      .def_ro("landing_steps_to_capture", &RecoveryCheck::landing_steps_to_capture)
      .def_ro("capturable", &RecoveryCheck::capturable)
      .def_ro("outside_support", &RecoveryCheck::outside_support)
      .def_ro("triggered", &RecoveryCheck::triggered);

  m.def("fit_hold_posture",
        [](std::shared_ptr<const RobotModel> model, const std::array<Eigen::Vector3d, 2>& p_FS,
           const std::array<Eigen::Vector3d, 2>& p_WS, const std::array<Eigen::Matrix3d, 2>& R_WF,
           const Eigen::Vector2d& com_xy_W, const Eigen::VectorXd& q_ref) {
          if (!model) throw std::invalid_argument("fit_hold_posture: the model is empty");
          if (q_ref.size() != model->nq()) throw std::invalid_argument("fit_hold_posture: q_ref must have nq entries");
          RobotDynamics ws(model);
          Eigen::VectorXd q;
          const HoldPostureFit fit = fitHoldPosture(ws, p_FS, {PlannedFootPose{p_WS[0], R_WF[0]},
                                                               PlannedFootPose{p_WS[1], R_WF[1]}}, com_xy_W, q_ref, q);
          return nb::make_tuple(q, fit.iterations, fit.residual);
        },
        "model"_a, "sole_offset_F"_a, "p_WS"_a, "R_WF"_a, "com_xy_W"_a, "q_ref"_a,
        "(q, iterations, residual) of the hold posture fitted to the soles' poses and the COM target (hold_posture.hpp)");

  nb::class_<RecoveryPlanner>(m, "RecoveryPlanner", "Push recovery by stepping: trigger and re-plan (recovery_planner.hpp)")
      .def(nb::init<std::shared_ptr<const RobotModel>, const std::array<Eigen::Vector3d, 2>&, const Eigen::VectorXd&,
                    const RP&>(),
           "model"_a, "sole_offset_F"_a, "q_hold"_a, "params"_a)
      .def("stand_plan",
           [](RecoveryPlanner& p, double t, const Eigen::Vector2d& target, CRef q) {
             RobotDynamics dyn(p.modelPtr());
             dyn.update(q, Eigen::VectorXd::Zero(p.model().nv()));
             return std::const_pointer_cast<WalkingPlanTable>(p.standPlan(t, target, dyn));
           },
           "t_s"_a, "zmp_target_W"_a, "q"_a, "A table with no step from t: balance about zmp_target with the feet at q")
      .def("time_replan",
           [](RecoveryPlanner& p, const WalkingPlanTable& plan, double t, CRef q, CRef v, int repeats) {
             // the re-plan's latency, timed in C++ around replan() alone (the state's kinematics are computed
             // once before); one entry per call (s)
             if (repeats < 1) throw std::invalid_argument("repeats must be >= 1");
             RobotDynamics dyn(p.modelPtr());
             dyn.update(q, v);
             Eigen::MatrixXd out(repeats, 2);
             std::shared_ptr<const WalkingPlanTable> keep;
             timespec c0{}, c1{};
             for (int i = 0; i < repeats; ++i) {
               clock_gettime(CLOCK_THREAD_CPUTIME_ID, &c0);
               const auto t0 = std::chrono::steady_clock::now();
               keep = p.replan(t, plan, dyn);
               out(i, 0) = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
               clock_gettime(CLOCK_THREAD_CPUTIME_ID, &c1);
               out(i, 1) = double(c1.tv_sec - c0.tv_sec) + 1e-9 * double(c1.tv_nsec - c0.tv_nsec);
               keep.reset();
             }
             return out;
           },
           "plan"_a, "t_s"_a, "q"_a, "v"_a, "repeats"_a = 1,
           "(repeats, 2) [wall (steady clock), thread CPU time] (s) of each replan() call at the state (q, v) on "
           "`plan` at t, timed in C++")
      .def("replan",
           [](RecoveryPlanner& p, const WalkingPlanTable& plan, double t, CRef q, CRef v) {
             RobotDynamics dyn(p.modelPtr());
             dyn.update(q, v);
             return std::const_pointer_cast<WalkingPlanTable>(p.replan(t, plan, dyn));
           },
           "plan"_a, "t_s"_a, "q"_a, "v"_a, "The recovery plan from the state (q, v) (see last_decision)")
      .def("check",
           [](RecoveryPlanner& p, const WalkingPlanTable& plan, double t, CRef q, CRef v, bool plan_is_recovery) {
             RobotDynamics dyn(p.modelPtr());
             dyn.update(q, v);
             return RecoveryCheck(p.check(t, plan, dyn, plan_is_recovery));
           },
           "plan"_a, "t_s"_a, "q"_a, "v"_a, "plan_is_recovery"_a = false, "The trigger at the state (q, v)")
      .def_prop_ro("last_decision", &RecoveryPlanner::lastDecision, nb::rv_policy::copy)
      .def_prop_ro("last_check", &RecoveryPlanner::lastCheck, nb::rv_policy::copy)
      .def_prop_ro("omega", &RecoveryPlanner::omega)
      .def_prop_ro("params", &RecoveryPlanner::params, nb::rv_policy::copy);

  nb::class_<ContactPointFilter>(m, "ContactPointFilter",
                                 "The carrying contact points of one foot, with hysteresis (support_tracker.hpp)")
      .def("__init__",
           [](ContactPointFilter* f, int num_points, double on_N, double off_N, int hold_ticks) {
             new (f) ContactPointFilter(num_points, ContactPointFilter::Params{on_N, off_N, hold_ticks});
           },
           "num_points"_a, "on_N"_a = 1.0, "off_N"_a = 0.1, "hold_ticks"_a = 5)
      .def("update",
           [](ContactPointFilter& f, CRef fn_N) {
             if (fn_N.size() < f.numPoints())
               throw std::invalid_argument("ContactPointFilter.update: fn_N has " + std::to_string(fn_N.size()) +
                                           " entries, expected at least " + std::to_string(f.numPoints()));
             return f.update(fn_N.data());
           },
           "fn_N"_a, "One update with the points' normal forces (N); returns the mask of carrying points")
      .def("reset", &ContactPointFilter::reset)
      .def_prop_ro("mask", &ContactPointFilter::mask)
      .def_prop_ro("all_points", &ContactPointFilter::allPoints)
      .def_prop_ro("rolling", &ContactPointFilter::rolling)
      .def_prop_ro("num_points", &ContactPointFilter::numPoints);

  using WP = WalkingControllerParams;
  nb::class_<WP>(m, "WalkingControllerParams", "Settings of the C++ walking tick (walking_controller.hpp)")
      .def(nb::init<>())
      .def("validate", &WP::validate)
      .def_rw("early_touchdown_phase", &WP::early_touchdown_phase)
      .def_rw("late_descend_speed_mps", &WP::late_descend_speed_mps)
      .def_rw("late_max_depth_m", &WP::late_max_depth_m)
      .def_rw("estimate_com_offset", &WP::estimate_com_offset)
      .def_rw("com_offset_weight_N", &WP::com_offset_weight_N)
      .def_rw("com_offset_time_constant_s", &WP::com_offset_time_constant_s)
      .def_rw("com_offset_max_m", &WP::com_offset_max_m)
      .def_rw("landing_min_points", &WP::landing_min_points)
      .def_rw("landing_max_wait_s", &WP::landing_max_wait_s)
      .def_rw("mask_carrying_points", &WP::mask_carrying_points)
      .def_rw("hold_contact_on_points", &WP::hold_contact_on_points);

  nb::class_<WalkingTickReport>(m, "WalkingTickReport", "What one walking tick did (times in s)")
      .def_ro("t_s", &WalkingTickReport::t_s)
      .def_ro("step", &WalkingTickReport::step)
      .def_ro("swing_side", &WalkingTickReport::swing_side)
      .def_ro("toe_off_side", &WalkingTickReport::toe_off_side)
      .def_ro("planned_mask", &WalkingTickReport::planned_mask)
      .def_ro("measured_mask", &WalkingTickReport::measured_mask)
      .def_ro("active_mask", &WalkingTickReport::active_mask)
      .def_prop_ro("modes", [](const WalkingTickReport& r) {
        return nb::make_tuple(std::string(toString(r.modes[0])), std::string(toString(r.modes[1])));
      }, "(left, right) foot modes (locoqp.planning.support.FootMode values)")
      .def_prop_ro("point_masks", [](const WalkingTickReport& r) { return nb::make_tuple(r.point_masks[0], r.point_masks[1]); },
                   "(left, right) contact points given force in the QP (bit j: point j)")
      .def_ro("rolling_mask", &WalkingTickReport::rolling_mask, "bit side: a foot carrying on part of its points")
      .def_ro("num_events", &WalkingTickReport::num_events)
      .def_ro("torque_excess_Nm", &WalkingTickReport::torque_excess_Nm,
              "the QP torque's largest excess over the limits before saturation (N m)")
      .def_ro("capture_point_W", &WalkingTickReport::capture_point_W)
      .def_ro("replanned", &WalkingTickReport::replanned)
      .def_ro("fall_predicted", &WalkingTickReport::fall_predicted)
      .def_ro("time_replan_s", &WalkingTickReport::time_replan_s)
      .def_ro("time_plan_s", &WalkingTickReport::time_plan_s)
      .def_ro("time_total_s", &WalkingTickReport::time_total_s);

  nb::class_<WalkingController>(m, "WalkingControllerCore", "The C++ walking tick (walking_controller.hpp)")
      .def(nb::init<WholeBodyController&, const WP&>(), "wbc"_a, "params"_a, nb::keep_alive<1, 2>())
      .def("set_plan", [](WalkingController& c, std::shared_ptr<WalkingPlanTable> p) { c.setPlan(std::move(p)); },
           "plan"_a)
      .def_prop_ro("has_plan", &WalkingController::hasPlan)
      .def("set_recovery_planner",
           [](WalkingController& c, std::shared_ptr<RecoveryPlanner> p) { c.setRecoveryPlanner(std::move(p)); },
           "planner"_a.none(), "Step to recover from pushes with this RecoveryPlanner (None: stop)")
      .def_prop_ro("plan_is_recovery", &WalkingController::planIsRecovery)
      .def_prop_ro("recoveries", &WalkingController::recoveries)
      .def_prop_ro("fall_predicted_at_s", &WalkingController::fallPredictedAt)
      .def_prop_ro("plan_table", [](const WalkingController& c) {
             return std::const_pointer_cast<WalkingPlanTable>(c.planPtr());
           }, "The table now followed (None without a plan)")
      .def("step",
           [](WalkingController& c, double t, CRef q, CRef v, nb::handle left, nb::handle right) {
             // the contacts as Python truth values (bool, numpy.bool_, ...), like bool(x)
             const int l = PyObject_IsTrue(left.ptr()), r = PyObject_IsTrue(right.ptr());
             if (l < 0 || r < 0) throw nb::python_error();
             c.step(t, q, v, l != 0, r != 0);
             return bindings::freshVector(c.tau());
           },
           "t"_a, "q"_a, "v"_a, "left_contact"_a, "right_contact"_a, "One tick with measured contact; returns tau (na,)")
      .def("step_points",
           [](WalkingController& c, double t, CRef q, CRef v, nb::handle left, nb::handle right, CRef fn_points_N) {
             const int l = PyObject_IsTrue(left.ptr()), r = PyObject_IsTrue(right.ptr());
             if (l < 0 || r < 0) throw nb::python_error();
             c.stepWithPoints(t, q, v, l != 0, r != 0, fn_points_N);
             return bindings::freshVector(c.tau());
           },
           "t"_a, "q"_a, "v"_a, "left_contact"_a, "right_contact"_a, "fn_points_N"_a,
           "One tick with measured contact and each contact point's normal force (2 K, left's K then right's, N)")
      .def("step_open_loop",
           [](WalkingController& c, double t, CRef q, CRef v) {
             c.stepOpenLoop(t, q, v);
             return bindings::freshVector(c.tau());
           },
           "t"_a, "q"_a, "v"_a, "One tick with the planned contacts taken as measured; returns tau (na,)")
      .def("reset", &WalkingController::reset)
      .def_prop_ro("report", &WalkingController::report, nb::rv_policy::reference_internal)
      .def_prop_ro("tau", &WalkingController::tau)
      .def_prop_ro("q_des", &WalkingController::q_des)
      .def_prop_ro("v_des", &WalkingController::v_des)
      .def_prop_ro("a_des", &WalkingController::a_des)
      .def_prop_ro("replans", &WalkingController::replans)
      .def_prop_ro("num_events", &WalkingController::numEvents)
      .def("events_since",
           [](const WalkingController& c, long first) {
             nb::list out;
             for (long i = std::max(first, c.numEvents() - WalkingController::kEventCapacity); i < c.numEvents(); ++i) {
               const WalkingEvent& e = c.event(i);
               out.append(nb::make_tuple(e.t_s, std::string(toString(e.kind)), e.side));
             }
             return out;
           },
           "first"_a, "[(t_s, kind, side)] of the events numbered first.. (side 0 left, 1 right, -1 none)")
      .def("set_point_filter",
           [](WalkingController& c, double on_N, double off_N, int hold_ticks) {
             c.supportTracker().setPointFilterParams(ContactPointFilter::Params{on_N, off_N, hold_ticks});
           },
           "on_N"_a, "off_N"_a, "hold_ticks"_a, "Hysteresis of the feet's contact-point filters (support_tracker.hpp)")
      .def("late_since", [](const WalkingController& c, int side) { return c.supportTracker().lateSince(side); },
           "side"_a)
      .def_prop_ro("com_offset_estimator", [](WalkingController& c) -> ComOffsetEstimator& { return c.comOffsetEstimator(); },
                   nb::rv_policy::reference_internal)
      .def("references",
           [](WalkingController& c, double t) {
             Eigen::Vector3d com, zmp;
             const std::uint32_t mask = c.references(t, com, zmp);
             return nb::make_tuple(com, zmp, mask);
           },
           "t"_a, "(nominal COM (3,), ZMP reference (3,), planned contact mask) at t");
}
