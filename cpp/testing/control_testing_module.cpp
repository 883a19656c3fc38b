// locoqp._control_testing: test and benchmark hooks of the controllers, kept out of the shipped modules
// (no shipped module imports this one). Loops of ticks in C++ with no Python between them, optionally under
// glibc's allocation tracer (mtrace: LD_PRELOAD of libc_malloc_debug.so and MALLOC_TRACE set), and the
// solver-failure injection of the fallback tests.

#include <nanobind/eigen/dense.h>
#include <nanobind/nanobind.h>
#include <nanobind/stl/shared_ptr.h>

#include <cstdint>
#include <memory>
#include <stdexcept>

#if defined(__GLIBC__)
#include <mcheck.h>
#endif

#include "locoqp/control/walking_controller.hpp"
#include "locoqp/control/whole_body_controller.hpp"

namespace nb = nanobind;
using namespace nb::literals;
using namespace locoqp;

namespace {

void startTrace(bool trace) {
#if defined(__GLIBC__)
  if (trace) mtrace();
#else
  if (trace) throw std::invalid_argument("trace needs glibc's mtrace");
#endif
}

void stopTrace(bool trace) {
#if defined(__GLIBC__)
  if (trace) muntrace();
#endif
}

/// Runs `n` ticks of the whole-body controller, cycling through the states in the columns of qs, vs; the first
/// tick runs before tracing starts (warm start established). swing_body >= 0: every tick also applies that
/// body's swing-foot task with the sole reference (swing_p_WS, swing_R_WF, at rest). Returns the tick times (s).
Eigen::VectorXd runTicks(WholeBodyController& c, int n, double t, const Eigen::MatrixXd& qs, const Eigen::MatrixXd& vs,
                         std::uint32_t mask, const ZmpPlanSample& plan, const Eigen::VectorXd& q_des,
                         const Eigen::VectorXd& v_des, const Eigen::VectorXd& a_des, bool trace, int swing_body,
                         const Eigen::Vector3d& swing_p_WS, const Eigen::Matrix3d& swing_R_WF) {
  if (n < 1) throw std::invalid_argument("n must be >= 1");
  if (qs.cols() < 1 || qs.cols() != vs.cols())
    throw std::invalid_argument("qs (nq x k) and vs (nv x k) must have the same number k >= 1 of columns");
  Eigen::VectorXd times(n);  // allocated before tracing starts
  c.step(t, qs.col(0), vs.col(0), mask, plan, q_des, v_des, a_des);
  startTrace(trace);
  const SwingFootReference swing_ref{swing_p_WS, swing_R_WF, Eigen::Vector3d::Zero(), Eigen::Vector3d::Zero(),
                                     Eigen::Vector3d::Zero(), Eigen::Vector3d::Zero()};
  for (int i = 0; i < n; ++i) {
    const Eigen::Index k = i % qs.cols();
    if (swing_body >= 0) c.setSwingFootReference(swing_body, swing_ref);
    times[i] = c.step(t, qs.col(k), vs.col(k), mask, plan, q_des, v_des, a_des).time_total_s;
  }
  stopTrace(trace);
  return times;
}

/// Replays a recorded walk through the walking tick: tick k at ts[k] with the state (qs.col(k), vs.col(k)) and
/// the measured contact mask contacts[k] (bit 0 left, bit 1 right; -1: as planned). At tick replan_tick the plan
/// `replan` is handed over first. With `allocate_each_tick` (the negative control) every tick also allocates on
/// the heap. Returns (torques (na x k), tick times (s), torque excess before the clamp (N m), statuses).
nb::tuple runWalk(WalkingController& c, const Eigen::VectorXd& ts, const Eigen::MatrixXd& qs, const Eigen::MatrixXd& vs,
                  const Eigen::VectorXi& contacts, bool trace, int replan_tick, std::shared_ptr<WalkingPlanTable> replan,
                  bool allocate_each_tick) {
  const Eigen::Index k = ts.size();
  if (qs.cols() != k || vs.cols() != k || contacts.size() != k)
    throw std::invalid_argument("ts (k), qs (nq x k), vs (nv x k), contacts (k) must have the same k");
  if (replan_tick >= 0 && !replan) throw std::invalid_argument("replan_tick given without a replan table");
  const Eigen::Index na = c.wholeBody().model().na();
  Eigen::MatrixXd tau(na, k);  // outputs allocated before tracing starts
  Eigen::VectorXd times(k), excess(k);
  Eigen::VectorXi status(k);
  startTrace(trace);
  for (Eigen::Index i = 0; i < k; ++i) {
    if (i == replan_tick) c.setPlan(replan);
    const WalkingTickReport& r = contacts[i] < 0 ? c.stepOpenLoop(ts[i], qs.col(i), vs.col(i))
                                                 : c.step(ts[i], qs.col(i), vs.col(i), contacts[i] & 1, contacts[i] & 2);
    if (allocate_each_tick) {
      volatile double* leak = new double[8];
      leak[0] = r.t_s;
      delete[] leak;
    }
    tau.col(i) = c.tau();
    times[i] = r.time_total_s;
    excess[i] = r.torque_excess_Nm;
    status[i] = static_cast<int>(c.wholeBody().info().status);
  }
  stopTrace(trace);
  return nb::make_tuple(tau, times, excess, status);
}

}  // namespace

NB_MODULE(_control_testing, m) {
  m.doc() = "locoqp test hooks (allocation tracing, solver-failure injection); never imported by shipped modules";
  nb::module_::import_("locoqp._control");
  m.def("run_ticks", &runTicks, "core"_a, "n"_a, "t"_a, "qs"_a, "vs"_a, "contact_mask"_a, "plan"_a, "q_des"_a,
        "v_des"_a, "a_des"_a, "trace"_a = false, "swing_body"_a = -1, "swing_p_WS"_a = Eigen::Vector3d::Zero(),
        "swing_R_WF"_a = Eigen::Matrix3d::Identity(),
        "Run n whole-body ticks in C++ cycling through the columns of qs (nq x k), vs (nv x k); returns their total "
        "times (s). trace: glibc mtrace around them (after a first untraced tick).");
  m.def("run_walk", &runWalk, "walking"_a, "ts"_a, "qs"_a, "vs"_a, "contacts"_a, "trace"_a = false, "replan_tick"_a = -1,
        "replan"_a = nb::none(), "allocate_each_tick"_a = false,
        "Replay a recorded walk through the C++ walking tick; returns (tau (na, k), times (s), torque excess (N m), "
        "status codes)");
  m.def("inject_solver_failure", &WholeBodyController::injectSolverFailureForTesting, "core"_a, "ticks"_a,
        "The next `ticks` ticks of `core` discard the QP answer as if the solver had failed");
}
