// locoqp._planning: ZMP planning (LQR on the COM-ZMP model). The Python API is locoqp.planning; this
// module binds the C++ types once (ZmpPlan, ZmpPlanSample), so that locoqp._control can take them.
#include <nanobind/eigen/dense.h>
#include <nanobind/nanobind.h>
#include <nanobind/stl/optional.h>
#include <nanobind/stl/string.h>
#include <nanobind/stl/vector.h>

#include <optional>
#include <vector>

#include "locoqp/planning/capture_point_stepper.hpp"
#include "locoqp/planning/com_height_trajectory.hpp"
#include "locoqp/planning/riccati.hpp"
#include "locoqp/planning/zmp_plan.hpp"
#include "locoqp/planning/zmp_plan_sample.hpp"
#include "locoqp/planning/zmp_planner.hpp"

namespace nb = nanobind;
using namespace nb::literals;
using locoqp::ZmpPlan;
using locoqp::ZmpPlanner;
using locoqp::ZmpPlanSample;

namespace {

using RowMat = Eigen::Matrix<double, Eigen::Dynamic, Eigen::Dynamic, Eigen::RowMajor>;
using KnotMat = Eigen::Matrix<double, Eigen::Dynamic, 2, Eigen::RowMajor>;

std::vector<double> toVector(const Eigen::VectorXd& v) { return std::vector<double>(v.data(), v.data() + v.size()); }

const char* kindName(ZmpPlan::Kind k) {
  switch (k) {
    case ZmpPlan::Kind::kClosedForm: return "closed_form";
    case ZmpPlan::Kind::kNumeric: return "numeric";
    case ZmpPlan::Kind::kBalance: return "balance";
  }
  return "unknown";
}

// All sample fields at the times ts, as row-major arrays with one row per time.
nb::dict sampleArrays(const ZmpPlan& plan, const Eigen::VectorXd& ts) {
  const Eigen::Index n = ts.size();
  RowMat S(n, 16), s1(n, 4), K(n, 8), k_ff(n, 2), x_d(n, 4), u_d(n, 2), y_d(n, 2);
  Eigen::VectorXd s0(n), z(n), zdd(n);
  ZmpPlanSample smp;
  for (Eigen::Index i = 0; i < n; ++i) {
    plan.sample(ts(i), smp);
    Eigen::Matrix<double, 4, 4, Eigen::RowMajor> Sr = smp.S;
    Eigen::Matrix<double, 2, 4, Eigen::RowMajor> Kr = smp.K;
    S.row(i) = Eigen::Map<const Eigen::Matrix<double, 1, 16>>(Sr.data());
    K.row(i) = Eigen::Map<const Eigen::Matrix<double, 1, 8>>(Kr.data());
    s1.row(i) = smp.s1.transpose();
    s0(i) = smp.s0;
    k_ff.row(i) = smp.k_ff.transpose();
    x_d.row(i) = smp.x_d.transpose();
    u_d.row(i) = smp.u_d.transpose();
    y_d.row(i) = smp.y_d.transpose();
    z(i) = smp.com_height_m;
    zdd(i) = smp.com_height_ddot_mps2;
  }
  nb::dict d;
  d["S"] = S;
  d["s1"] = s1;
  d["s0"] = s0;
  d["K"] = K;
  d["k_ff"] = k_ff;
  d["x_d"] = x_d;
  d["u_d"] = u_d;
  d["y_d"] = y_d;
  d["com_height"] = z;
  d["com_height_ddot"] = zdd;
  return d;
}

using PointMat = Eigen::Matrix<double, Eigen::Dynamic, 2, Eigen::RowMajor>;

locoqp::ConvexPolygon2 hullOf(const PointMat& pts) {
  if (pts.rows() > locoqp::ConvexPolygon2::kCapacity)
    throw std::invalid_argument("points: at most " + std::to_string(locoqp::ConvexPolygon2::kCapacity) + " rows");
  std::vector<Eigen::Vector2d> v(static_cast<std::size_t>(pts.rows()));
  for (Eigen::Index i = 0; i < pts.rows(); ++i) v[static_cast<std::size_t>(i)] = pts.row(i).transpose();
  locoqp::ConvexPolygon2 poly;
  poly.setHull(v.data(), static_cast<int>(v.size()));
  return poly;
}

// The capture-point stepper (capture_point_stepper.hpp): its parameters, decisions and maths, for the Python
// layer and the tests.
void bindStepper(nb::module_& m) {
  using locoqp::CapturePointStepper;
  using locoqp::CapturePointStepperParams;
  using locoqp::StepDecision;
  using P = CapturePointStepperParams;
  nb::class_<P>(m, "CapturePointStepperParams", "Settings of the capture-point stepper (capture_point_stepper.hpp)")
      .def(nb::init<>())
      .def("validate", &P::validate)
      .def_rw("gravity_mps2", &P::gravity_mps2)
      .def_rw("com_height_m", &P::com_height_m)
      .def_rw("margin_m", &P::margin_m)
      .def_rw("offset_m", &P::offset_m)
      .def_rw("swing_zmp_heel_margin_m", &P::swing_zmp_heel_margin_m)
      .def_rw("max_step_length_m", &P::max_step_length_m)
      .def_rw("max_step_back_m", &P::max_step_back_m)
      .def_rw("min_step_width_m", &P::min_step_width_m)
      .def_rw("max_step_width_m", &P::max_step_width_m)
      .def_rw("max_step_reach_m", &P::max_step_reach_m)
      .def_rw("min_swing_s", &P::min_swing_s)
      .def_rw("max_swing_s", &P::max_swing_s)
      .def_rw("timing_samples", &P::timing_samples)
      .def_rw("weight_shift_s", &P::weight_shift_s)
      .def_rw("weight_shift_ramp", &P::weight_shift_ramp)
      .def_rw("heel_inset_on_edge_only", &P::heel_inset_on_edge_only)
      .def_rw("max_swing_speed_mps", &P::max_swing_speed_mps)
      .def_rw("foot_half_length_m", &P::foot_half_length_m)
      .def_rw("foot_half_width_m", &P::foot_half_width_m);
  nb::class_<StepDecision>(m, "StepDecision", "A recovery step (capture_point_stepper.hpp)")
      .def_ro("swing_side", &StepDecision::swing_side)
      .def_ro("shift_s", &StepDecision::shift_s)
      .def_ro("swing_s", &StepDecision::swing_s)
      .def_ro("p_target_W", &StepDecision::p_target_W)
      .def_ro("yaw_target_rad", &StepDecision::yaw_target_rad)
      .def_ro("xi_touchdown_W", &StepDecision::xi_touchdown_W)
      .def_ro("zmp_swing_W", &StepDecision::zmp_swing_W)
      .def_ro("zmp_predicted_W", &StepDecision::zmp_predicted_W)
      .def_ro("zmp_shift_W", &StepDecision::zmp_shift_W)
      .def_ro("clamp_m", &StepDecision::clamp_m)
      .def_ro("capture_margin_m", &StepDecision::capture_margin_m)
      .def_ro("capturable", &StepDecision::capturable)
      .def_ro("capturable_in_two", &StepDecision::capturable_in_two)
      .def_ro("steps_to_capture", &StepDecision::steps_to_capture);
  nb::class_<CapturePointStepper>(m, "CapturePointStepper", "Step placement and timing from the DCM")
      .def(nb::init<const P&>(), "params"_a)
      .def_prop_ro("omega", &CapturePointStepper::omega)
      .def("choose_step",
           [](CapturePointStepper& s, const Eigen::Vector2d& xi, const Eigen::Vector2d& zmp, const Eigen::Vector2d& left,
              double left_yaw, const Eigen::Vector2d& right, double right_yaw, int swing_side, double min_swing_s,
              double max_swing_s) {
             locoqp::StepQuery q;
             q.xi_W = xi;
             q.zmp_W = zmp;
             q.feet[0] = locoqp::SolePose2{left, left_yaw};
             q.feet[1] = locoqp::SolePose2{right, right_yaw};
             q.swing_side = swing_side;
             q.min_swing_s = min_swing_s;
             q.max_swing_s = max_swing_s;
             return StepDecision(s.chooseStep(q));
           },
           "xi"_a, "zmp"_a, "left"_a, "left_yaw"_a, "right"_a, "right_yaw"_a, "swing_side"_a = -1,
           "min_swing_s"_a = -1.0, "max_swing_s"_a = -1.0, "The recovery step for a DCM xi and soles (x, y), yaw")
      .def("clamp_placement",
           [](const CapturePointStepper& s, const Eigen::Vector2d& p, const Eigen::Vector2d& stance, double stance_yaw,
              int swing_side) {
             if (swing_side != 0 && swing_side != 1) throw std::invalid_argument("swing_side must be 0 (left) or 1 (right)");
             return Eigen::Vector2d(s.clampPlacement(p, locoqp::SolePose2{stance, stance_yaw}, swing_side));
           },
           "p"_a, "stance"_a, "stance_yaw"_a, "swing_side"_a);
  m.def("lip_omega", &locoqp::lipOmega, "gravity_mps2"_a, "com_height_m"_a);
  m.def("capture_point", &locoqp::capturePoint, "c"_a, "c_dot"_a, "omega"_a);
  m.def("predict_capture_point", &locoqp::predictCapturePoint, "xi"_a, "zmp"_a, "omega"_a, "T_s"_a);
  m.def("predict_capture_point_ramp", &locoqp::predictCapturePointRamp, "xi"_a, "zmp0"_a, "zmp1"_a, "omega"_a, "T_s"_a,
        "The DCM after T with the ZMP going linearly from zmp0 to zmp1 (capture_point_stepper.hpp)");
  m.def("convex_hull", [](const PointMat& pts) {
          const locoqp::ConvexPolygon2 poly = hullOf(pts);
          PointMat out(poly.size(), 2);
          for (int i = 0; i < poly.size(); ++i) out.row(i) = poly.vertex(i).transpose();
          return out;
        }, "points"_a, "Counter-clockwise hull vertices (ConvexPolygon2)");
  m.def("hull_signed_distance", [](const PointMat& pts, const Eigen::Vector2d& x) { return hullOf(pts).signedDistance(x); },
        "points"_a, "x"_a, "Signed distance of x to the hull of the points (> 0 inside, m)");
}

}  // namespace

NB_MODULE(_planning, m) {
  m.doc() = "ZMP planning by LQR on the COM-ZMP model (C++ core of locoqp.planning)";

  nb::class_<ZmpPlanSample>(m, "ZmpPlanSample",
                            "The ZMP plan at one instant (see locoqp/planning/zmp_plan_sample.hpp)")
      .def(nb::init<>())
      .def_rw("t_s", &ZmpPlanSample::t_s)
      .def_rw("S", &ZmpPlanSample::S)
      .def_rw("s1", &ZmpPlanSample::s1)
      .def_rw("s0", &ZmpPlanSample::s0)
      .def_rw("K", &ZmpPlanSample::K)
      .def_rw("k_ff", &ZmpPlanSample::k_ff)
      .def_rw("x_bar_origin", &ZmpPlanSample::x_bar_origin)
      .def_rw("x_d", &ZmpPlanSample::x_d)
      .def_rw("u_d", &ZmpPlanSample::u_d)
      .def_rw("y_d", &ZmpPlanSample::y_d)
      .def_rw("Q", &ZmpPlanSample::Q)
      .def_rw("R", &ZmpPlanSample::R)
      .def_rw("com_height_m", &ZmpPlanSample::com_height_m)
      .def_rw("com_height_ddot_mps2", &ZmpPlanSample::com_height_ddot_mps2);

  nb::class_<ZmpPlan>(m, "ZmpPlan", "C++ ZMP plan (wrapped by locoqp.planning.ZmpPlan)")
      .def("sample", [](const ZmpPlan& p, double t) {
             ZmpPlanSample s;
             p.sample(t, s);
             return s;
           }, "t"_a)
      .def("sample_into", &ZmpPlan::sample, "t"_a, "out"_a, "Fill an existing ZmpPlanSample (no allocation)")
      .def("sample_arrays", &sampleArrays, "ts"_a)
      .def("zmp_reference", &ZmpPlan::zmpReference, "t"_a)
      .def_prop_ro("kind", [](const ZmpPlan& p) { return std::string(kindName(p.kind())); })
      .def_prop_ro("start_time", &ZmpPlan::startTime)
      .def_prop_ro("end_time", &ZmpPlan::endTime)
      .def_prop_ro("duration", &ZmpPlan::duration)
      .def_prop_ro("x_bar_origin", &ZmpPlan::xBarOrigin)
      .def_prop_ro("Q", &ZmpPlan::Q)
      .def_prop_ro("R", &ZmpPlan::R)
      .def_prop_ro("gravity", &ZmpPlan::gravity)
      .def_prop_ro("terminal_cost", &ZmpPlan::terminalCost)
      .def_prop_ro("knot_times", &ZmpPlan::knotTimes)
      .def_prop_ro("zmp_knots", [](const ZmpPlan& p) { return Eigen::MatrixXd(p.zmpKnots().transpose()); })
      .def_prop_ro("num_grid_nodes", &ZmpPlan::numGridNodes);

  nb::class_<ZmpPlanner>(m, "ZmpPlanner", "C++ ZMP planner (wrapped by locoqp.planning.ZmpPlanner)")
      .def("__init__",
           [](ZmpPlanner* self, double com_height, const Eigen::Matrix2d& Q, const Eigen::Matrix2d& R,
              double gravity, double max_step) {
             locoqp::ZmpPlannerSettings s;
             s.Q = Q;
             s.R = R;
             s.gravity_mps2 = gravity;
             s.max_step_s = max_step;
             new (self) ZmpPlanner(com_height, s);
           },
           "com_height"_a, "Q"_a, "R"_a, "gravity"_a, "max_step"_a)
      .def("plan",
           [](const ZmpPlanner& pl, const Eigen::VectorXd& times, const KnotMat& knots, const Eigen::Vector4d& x0) {
             return pl.plan(times, Eigen::Matrix2Xd(knots.transpose()), x0);
           },
           "times"_a, "zmp_knots"_a, "x0"_a, nb::call_guard<nb::gil_scoped_release>())
      .def("plan_with_height",
           [](const ZmpPlanner& pl, const Eigen::VectorXd& times, const KnotMat& knots, const Eigen::Vector4d& x0,
              const Eigen::VectorXd& ht, const Eigen::VectorXd& z, const Eigen::VectorXd& zd,
              const Eigen::VectorXd& zdd) {
             const locoqp::ComHeightTrajectory height(toVector(ht), toVector(z), toVector(zd), toVector(zdd));
             return pl.plan(times, Eigen::Matrix2Xd(knots.transpose()), x0, height);
           },
           "times"_a, "zmp_knots"_a, "x0"_a, "height_times"_a, "height"_a, "height_dot"_a, "height_ddot"_a,
           nb::call_guard<nb::gil_scoped_release>())
      .def("balance",
           [](const ZmpPlanner& pl, const Eigen::Vector2d& k, std::optional<Eigen::Vector4d> x0, double t0) {
             return x0 ? pl.balance(k, *x0, t0) : pl.balance(k, t0);
           },
           "zmp_target"_a, "x0"_a = nb::none(), "start_time"_a = 0.0)
      .def_prop_ro("com_height", &ZmpPlanner::comHeight)
      .def_prop_ro("S", &ZmpPlanner::S)
      .def_prop_ro("K", &ZmpPlanner::K);

  bindStepper(m);
  m.def("expm4", &locoqp::expm4, "M"_a, "4x4 matrix exponential (test hook)");
  m.def("solve_continuous_are4", &locoqp::solveContinuousAre4, "A"_a, "B"_a, "Q"_a, "R"_a, "N"_a,
        "Stabilizing CARE solution with cross term (test hook)");
}
