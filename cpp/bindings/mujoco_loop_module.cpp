// locoqp._mujoco_loop: the scenario loop's walking ticks against MuJoCo in C++, one Python call per chunk of ticks.
//
// `locoqp run walk` (locoqp.scenarios.runner.run_loop) runs each tick as
//   state (MuJoCo -> Pinocchio) -> bulk contact read -> fall check -> walking tick + references -> log row
//   -> ctrl = tau -> mj_step (n_substeps) -> divergence check,
// (or, for `stand`, the standing tick of StandingController / BalanceController in place of the walking tick: the
// whole-body QP on both feet with the balance plan and the posture reference, constant references, no bookkeeping;
// and for a push trial, its settle test after the controller call, where the Python loop calls its on_tick: SettleTest),
// and this module runs exactly that sequence, with the same arithmetic in the same order as the Python path
// (locoqp.simulation.state.StateMap, locoqp.simulation.contacts, locoqp.simulation.plant.Plant.step, the runner),
// on MuJoCo's own mjModel / mjData (the Python objects' memory, no copy) and writing the rows into the RunLog's
// preallocated NumPy arrays. Nothing allocates per tick and no Python runs between ticks; the GIL is released.
//
// Per tick, by the run's clock (wall: CLOCK_MONOTONIC as time.perf_counter; CPU: CLOCK_THREAD_CPUTIME_ID as
// time.thread_time): loop_time_s (the whole tick), controller_time_s (walking tick, touch-down bookkeeping,
// the tick's info and references), sim_step_time_s (the mj_step calls alone).
//
// Ground: the fall check's base height is q[2] minus the terrain's top surface under the base (Terrain.height): flat
// ground at 0 and yawed boxes (steps, stairs), each box a centre (x, y), (cos yaw, sin yaw), half sizes and its top z
// as Python computes them, tested as Box.height does: lx = c dx + s dy, ly = -s dx + c dy, inside when
// |lx| <= half_x and |ly| <= half_y; the height is max(0, the tops of the boxes that hold the point).
// State: q = qpos[q_gather] (the base quaternion reordered (w, x, y, z) -> (x, y, z, w) by the gather),
// v = qvel[v_gather] except v[0:3] = R_WB^T qvel[a:a+3] with R_WB of the normalized quaternion (MuJoCo's free-joint
// linear velocity is in W, Pinocchio's in the base frame B).
// Contacts (per foot, force ON the robot in W): pyramidal cone f_n = sum of the edge forces, f_t1 = mu_1 (e0 - e1),
// f_t2 = mu_2 (e2 - e3); elliptic: (f_n, f_t1, f_t2) as stored; f_W = s (f_n n + f_t1 t1 + f_t2 t2) with the rows of
// contact.frame and s = -1 when the robot's geom is geom1; centre of pressure sum(f_n p) / sum(f_n); other robot
// bodies: the sum of |f| (mj_contactForce) for the fall check.
// Touch-down bookkeeping of the scenario (WalkingScenarioController): a step's touch-down is the first tick in its
// window [lo, hi] with its foot's measured contact; at its settle time the true state is kept for its landing pose.
// While the tick follows a recovery plan of its own (stepping after a push) there is no bookkeeping; once that plan's
// last touch-down is recovery_settle_s past (NaN: never), the tick ends the chunk (AFTER_RECOVERY) so that Python can
// plan again to the goal from the tick's (t, q, v) (WalkingScenarioController._after_recovery), as its step would.
// Pushes (Plant._apply_disturbances, same arithmetic): before each substep xfrc_applied = 0, and (after mj_kinematics,
// which only a substep with an active push needs: mj_step recomputes all it writes) for each push active at d->time (start <= t < start + duration) on body b, with p_B its point in b's frame and f_W its
// force: xfrc[b, 0:3] += f_W, xfrc[b, 3:6] += (p_Wb + R_Wb p_B - p_Wcom_b) x f_W (mju_mulMatVec3, mju_cross: the
// functions the Python path calls); sim_step_time_s sums the mj_step calls alone.

#include <mujoco/mujoco.h>
#include <nanobind/eigen/dense.h>
#include <nanobind/nanobind.h>
#include <nanobind/ndarray.h>
#include <nanobind/stl/string.h>

#include <time.h>

#include <Eigen/Core>
#include <algorithm>
#include <cmath>
#include <cstdint>
#include <limits>
#include <optional>
#include <stdexcept>
#include <string>
#include <vector>

#include "locoqp/control/walking_controller.hpp"
#include "locoqp/control/whole_body_controller.hpp"
#include "locoqp/planning/zmp_plan.hpp"

namespace nb = nanobind;
using namespace nb::literals;
using namespace locoqp;

namespace {

template <class T, int N>
using Array = nb::ndarray<T, nb::ndim<N>, nb::c_contig, nb::device::cpu>;

constexpr int kPairNone = 2, kPairBody = 3;  // locoqp.simulation.contacts: 0 / 1 left / right foot
constexpr double kCopMinForceN = 1e-9;       // as the Python contact read
enum LoopStatus : int { kRan = 0, kFell = 1, kNonFiniteTorque = 2, kDiverged = 3, kAfterRecovery = 4, kSettled = 5 };
enum PathCode : std::int8_t { kWarmStart = 0, kActiveSet = 1, kFallbackSolver = 2, kSafeFallback = 3 };

template <class T, int N>
Array<T, N> take(const nb::dict& d, const char* key) {
  if (!d.contains(key)) throw std::invalid_argument(std::string("MujocoWalkingLoop: missing '") + key + "'");
  Array<T, N> a;
  if (!nb::try_cast(d[key], a, /*convert=*/false))  // written in place: never a converted copy
    throw std::invalid_argument(std::string("MujocoWalkingLoop: '") + key + "' must be a C-contiguous " +
                                std::to_string(N) + "-D array of the right dtype");
  return a;
}

template <class T>
T scalar(const nb::dict& d, const char* key) {
  if (!d.contains(key)) throw std::invalid_argument(std::string("MujocoWalkingLoop: missing '") + key + "'");
  return nb::cast<T>(d[key]);
}

/// The terrain's boxes (module doc), from the config's ground_box_* tables.
struct GroundBoxes {
  Array<const double, 2> xy, cos_sin, half_xy;
  Array<const double, 1> top_z;

  explicit GroundBoxes(const nb::dict& cfg)
      : xy(take<const double, 2>(cfg, "ground_box_xy")),
        cos_sin(take<const double, 2>(cfg, "ground_box_cos_sin")),
        half_xy(take<const double, 2>(cfg, "ground_box_half_xy")),
        top_z(take<const double, 1>(cfg, "ground_box_top_z")) {
    const std::size_t n = top_z.shape(0);
    if (xy.shape(0) != n || xy.shape(1) != 2 || cos_sin.shape(0) != n || cos_sin.shape(1) != 2 || half_xy.shape(0) != n ||
        half_xy.shape(1) != 2)
      throw std::invalid_argument("MujocoWalkingLoop: the ground box tables must have one row per box (xy, cos_sin, "
                                  "half_xy: (boxes, 2))");
  }

  /// The top surface under (x, y) (m, W), as Terrain.height: 0, or the highest box whose yawed rectangle holds (x, y).
  double height(double x, double y) const {
    double h = 0.0;
    for (std::size_t k = 0; k < top_z.shape(0); ++k) {
      const double c = cos_sin(k, 0), s = cos_sin(k, 1);
      const double dx = x - xy(k, 0), dy = y - xy(k, 1);
      const double lx = c * dx + s * dy, ly = -s * dx + c * dy;
      if (std::abs(lx) <= half_xy(k, 0) && std::abs(ly) <= half_xy(k, 1)) h = std::max(h, top_z(k));
    }
    return h;
  }
};

/// The push trial's settle test (locoqp.scenarios.standing.SettleMonitor, same tests in the same order) from the config's
/// settle_* entries: from after_s on, a tick is still when both feet carry (f_n > 0), |v[0:3]| <= base_speed,
/// |v[3:6]| <= base_rate, max |v[6:]| <= joint_rate (Pinocchio's v) and every sole geom of each foot (sole_side: 0 / 1,
/// -1 for other geoms) touches with load: f_W . n_W > 0 with f_W = frame' f_c (mj_contactForce) and n_W = frame row 0,
/// both negated when the robot's geom is geom1 (Plant.contacts). Settled at the first tick window_s after the start of
/// an unbroken run of still ticks; the loop then stops after that tick (`stop`). NaN after_s: no monitor.
struct SettleTest {
  double after_s, window_s, base_speed, base_rate, joint_rate, since_s, settled_at_s;
  bool stop;
  Array<const std::int8_t, 1> sole_side;
  int soles[2] = {0, 0};

  explicit SettleTest(const nb::dict& cfg)
      : after_s(scalar<double>(cfg, "settle_after_s")), window_s(scalar<double>(cfg, "settle_window_s")),
        base_speed(scalar<double>(cfg, "settle_base_speed_mps")), base_rate(scalar<double>(cfg, "settle_base_rate_radps")),
        joint_rate(scalar<double>(cfg, "settle_joint_rate_radps")), since_s(scalar<double>(cfg, "settle_since_s")),
        settled_at_s(scalar<double>(cfg, "settled_at_s")), stop(scalar<bool>(cfg, "settle_stop")),
        sole_side(take<const std::int8_t, 1>(cfg, "sole_side")) {
    for (std::size_t g = 0; g < sole_side.shape(0); ++g)
      if (sole_side(g) == 0 || sole_side(g) == 1) ++soles[sole_side(g)];
  }
  bool active() const { return !std::isnan(after_s); }
};

/// One tick's robot contacts (the fields of locoqp.simulation.contacts.ContactReading).
struct ContactSums {
  double f_W[2][3], fn_N[2], p_W_cop_feet[2][3], p_W_cop[3], moment[2][3], non_foot_force_N;
  int n[2];
  bool inContact(int side, double threshold_N) const { return n[side] > 0 && fn_N[side] > threshold_N; }
};

/// The standing tick of `BalanceController` as `StandingController` calls it (no measured contact): the whole-body QP on
/// the feet of contact_mask with the balance plan sampled at t and the posture reference (q_des, v_des = a_des = 0);
/// its references are constant (the COM over the ZMP target at the model's height, both feet planned).
struct StandingTick {
  WholeBodyController& wbc;
  const ZmpPlan& plan;
  Eigen::VectorXd q_des, zero_v;
  std::uint32_t contact_mask;
  Eigen::Vector3d p_W_com_ref, p_W_zmp_ref;
};

class MujocoWalkingLoop {
 public:
  MujocoWalkingLoop(nb::object model, nb::object data, WalkingController& walk, const nb::dict& cfg, const nb::dict& log)
      : MujocoWalkingLoop(std::move(model), std::move(data), walk.wholeBody(), &walk, cfg, log) {}

  MujocoWalkingLoop(nb::object model, nb::object data, const StandingTick& stand, const nb::dict& cfg, const nb::dict& log)
      : MujocoWalkingLoop(std::move(model), std::move(data), stand.wbc, nullptr, cfg, log) {
    stand_.emplace(stand);
    if (stand_->q_des.size() != nq_ || stand_->zero_v.size() != nv_)
      throw std::invalid_argument("MujocoWalkingLoop: q_des must have nq entries");
    com_ref_W_ = stand_->p_W_com_ref;
    zmp_ref_W_ = stand_->p_W_zmp_ref;
  }

 private:
  MujocoWalkingLoop(nb::object model, nb::object data, const WholeBodyController& wbc, WalkingController* walk,
                    const nb::dict& cfg, const nb::dict& log)
      : model_obj_(std::move(model)), data_obj_(std::move(data)), walk_(walk), wbc_(wbc), ground_(cfg), settle_test_(cfg) {
    m_ = reinterpret_cast<const mjModel*>(nb::cast<std::uintptr_t>(model_obj_.attr("_address")));
    d_ = reinterpret_cast<mjData*>(nb::cast<std::uintptr_t>(data_obj_.attr("_address")));
    if (mj_version() != mjVERSION_HEADER)
      throw std::runtime_error("MujocoWalkingLoop: libmujoco " + std::to_string(mj_version()) + " is not the version "
                               "this module was built against (" + std::to_string(mjVERSION_HEADER) + ")");
    q_gather_ = take<const std::int64_t, 1>(cfg, "q_gather");
    v_gather_ = take<const std::int64_t, 1>(cfg, "v_gather");
    actuators_ = take<const std::int64_t, 1>(cfg, "actuator_ids");
    pair_ = take<const std::uint8_t, 2>(cfg, "pair");
    sign_ = take<const double, 2>(cfg, "sign");
    td_lo_ = take<const double, 1>(cfg, "touchdown_from_s");
    td_hi_ = take<const double, 1>(cfg, "touchdown_until_s");
    settle_ = take<const double, 1>(cfg, "settle_s");
    td_side_ = take<const std::int64_t, 1>(cfg, "step_side");
    td_t_ = take<double, 1>(cfg, "touchdown_s");
    settle_q_ = take<double, 2>(cfg, "settle_q");
    settle_meas_ = take<bool, 1>(cfg, "settle_measured");
    next_settle_ = scalar<long>(cfg, "next_settle");
    free_qadr_ = scalar<int>(cfg, "free_qadr");
    free_dadr_ = scalar<int>(cfg, "free_dadr");
    root_body_ = scalar<int>(cfg, "root_body");
    n_substeps_ = scalar<int>(cfg, "n_substeps");
    threshold_N_ = scalar<double>(cfg, "contact_threshold_N");
    fall_height_m_ = scalar<double>(cfg, "fall_height_m");
    fall_force_N_ = scalar<double>(cfg, "fall_contact_force_N");
    const std::string clock = scalar<std::string>(cfg, "clock");
    if (clock != "wall" && clock != "cpu") throw std::invalid_argument("MujocoWalkingLoop: clock must be 'wall' or 'cpu'");
    clock_id_ = clock == "wall" ? CLOCK_MONOTONIC : CLOCK_THREAD_CPUTIME_ID;
    row_ = scalar<long>(cfg, "row");
    recovery_settle_s_ = scalar<double>(cfg, "recovery_settle_s");
    push_body_ = take<const std::int64_t, 1>(cfg, "push_body");
    push_p_B_ = take<const double, 2>(cfg, "push_p_B");
    push_f_W_ = take<const double, 2>(cfg, "push_f_W");
    push_start_ = take<const double, 1>(cfg, "push_start_s");
    push_duration_ = take<const double, 1>(cfg, "push_duration_s");
    if (settle_test_.active() && settle_test_.sole_side.shape(0) != static_cast<std::size_t>(m_->ngeom))
      throw std::invalid_argument("MujocoWalkingLoop: sole_side must have one entry per geom");
    touched_.assign(static_cast<std::size_t>(m_->ngeom), 0);

    nq_ = static_cast<int>(wbc.model().nq());
    nv_ = static_cast<int>(wbc.model().nv());
    na_ = static_cast<int>(wbc.model().na());
    const std::size_t ng = static_cast<std::size_t>(m_->ngeom);
    const std::size_t n_rec = td_lo_.shape(0);
    if (q_gather_.shape(0) != static_cast<std::size_t>(nq_) || v_gather_.shape(0) != static_cast<std::size_t>(nv_) ||
        actuators_.shape(0) != static_cast<std::size_t>(na_))
      throw std::invalid_argument("MujocoWalkingLoop: q_gather (nq), v_gather (nv), actuator_ids (na) do not fit the controller");
    check(q_gather_, m_->nq, "q_gather");
    check(v_gather_, m_->nv, "v_gather");
    check(actuators_, m_->nu, "actuator_ids");
    if (pair_.shape(0) != ng || pair_.shape(1) != ng || sign_.shape(0) != ng || sign_.shape(1) != ng)
      throw std::invalid_argument("MujocoWalkingLoop: pair and sign must be (ngeom, ngeom)");
    if (td_hi_.shape(0) != n_rec || settle_.shape(0) != n_rec || td_side_.shape(0) != n_rec || td_t_.shape(0) != n_rec ||
        settle_meas_.shape(0) != n_rec || settle_q_.shape(0) != n_rec || settle_q_.shape(1) != static_cast<std::size_t>(nq_))
      throw std::invalid_argument("MujocoWalkingLoop: the step tables must have one row per step (settle_q: (steps, nq))");
    for (std::size_t i = 0; i < n_rec; ++i)
      if (td_side_(i) != 0 && td_side_(i) != 1) throw std::invalid_argument("MujocoWalkingLoop: step_side must be 0 or 1");
    const std::size_t n_push = push_body_.shape(0);
    if (push_p_B_.shape(0) != n_push || push_p_B_.shape(1) != 3 || push_f_W_.shape(0) != n_push ||
        push_f_W_.shape(1) != 3 || push_start_.shape(0) != n_push || push_duration_.shape(0) != n_push)
      throw std::invalid_argument("MujocoWalkingLoop: the push tables must have one row per push (p_B, f_W: (pushes, 3))");
    check(push_body_, m_->nbody, "push_body");
    if (free_qadr_ < 0 || free_qadr_ + 7 > m_->nq || free_dadr_ < 0 || free_dadr_ + 6 > m_->nv || root_body_ < 0 ||
        root_body_ >= m_->nbody || n_substeps_ < 1)
      throw std::invalid_argument("MujocoWalkingLoop: free joint, root body or n_substeps out of range");

    t_s_ = take<double, 1>(log, "t_s");
    capacity_ = static_cast<long>(t_s_.shape(0));
    com_ = column<double, 2>(log, "p_W_com", 3);
    com_ref_ = column<double, 2>(log, "p_W_com_ref", 3);
    zmp_ = column<double, 2>(log, "p_W_zmp", 2);
    zmp_ref_ = column<double, 2>(log, "p_W_zmp_ref", 2);
    plan_ = column<bool, 2>(log, "contact_plan", 2);
    meas_ = column<bool, 2>(log, "contact_measured", 2);
    tau_ = column<double, 2>(log, "tau", static_cast<std::size_t>(na_));
    f_feet_ = take<double, 3>(log, "f_W_feet");
    if (f_feet_.shape(0) != static_cast<std::size_t>(capacity_) || f_feet_.shape(1) != 2 || f_feet_.shape(2) != 3)
      throw std::invalid_argument("MujocoWalkingLoop: log 'f_W_feet' must be (rows, 2, 3)");
    excess_ = column<double, 1>(log, "torque_excess_Nm");
    solve_ = column<double, 1>(log, "solve_time_s");
    ctrl_time_ = column<double, 1>(log, "control_time_s");
    iterations_ = column<std::int32_t, 1>(log, "iterations");
    path_ = column<std::int8_t, 1>(log, "path");
    base_ = column<double, 1>(log, "base_height_m");
    loop_ = column<double, 1>(log, "loop_time_s");
    call_ = column<double, 1>(log, "controller_time_s");
    sim_ = column<double, 1>(log, "sim_step_time_s");
    if (row_ < 0 || row_ > capacity_) throw std::invalid_argument("MujocoWalkingLoop: row beyond the log's capacity");
    q_.resize(nq_);
    v_.resize(nv_);
    applied_tau_ = Eigen::VectorXd::Zero(na_);
  }

 public:
  /// Up to n_ticks ticks (fewer when the log is full); returns a LoopStatus. row, fell, fall_time_s tell the rest.
  int run(long n_ticks, bool stop_on_fall) {
    nb::gil_scoped_release release;
    const long end = std::min(capacity_, row_ + n_ticks);
    double tick_start = now();
    while (row_ < end) {
      const int status = tick(stop_on_fall, tick_start);  // the tick's end is the next tick's start
      if (status != kRan) return status;
    }
    return kRan;
  }

  long row() const { return row_; }
  bool fell() const { return fell_; }
  double fall_time_s() const { return fall_time_s_; }
  double last_sim_step_s() const { return last_sim_s_; }
  long next_settle() const { return next_settle_; }
  std::uint32_t measured_mask() const { return measured_mask_; }
  double tick_t_s() const { return tick_t_s_; }
  const Eigen::VectorXd& tick_q() const { return q_; }
  const Eigen::VectorXd& tick_v() const { return v_; }
  const Eigen::VectorXd& applied_tau() const { return applied_tau_; }
  bool stepped() const { return stepped_; }
  double settle_since_s() const { return settle_test_.since_s; }
  double settled_at_s() const { return settle_test_.settled_at_s; }
  bool settle_stop() const { return settle_stop_; }

 private:
  /// The log channel `key`: (rows,) for N = 1, (rows, width) for N = 2.
  template <class T, int N>
  Array<T, N> column(const nb::dict& log, const char* key, std::size_t width = 0) {
    Array<T, N> a = take<T, N>(log, key);
    if (a.shape(0) != static_cast<std::size_t>(capacity_) || (N == 2 && a.shape(N - 1) != width))
      throw std::invalid_argument(std::string("MujocoWalkingLoop: log '") + key + "' has the wrong shape");
    return a;
  }

  static void check(const Array<const std::int64_t, 1>& idx, int size, const char* name) {
    for (std::size_t i = 0; i < idx.shape(0); ++i)
      if (idx(i) < 0 || idx(i) >= size) throw std::invalid_argument(std::string("MujocoWalkingLoop: ") + name + " out of range");
  }

  double now() const {
    timespec ts;
    clock_gettime(clock_id_, &ts);
    return static_cast<double>(ts.tv_sec) + static_cast<double>(ts.tv_nsec) * 1e-9;
  }

  /// q, v in Pinocchio's conventions from qpos, qvel (as StateMap.q_mj_to_pin / v_mj_to_pin, same arithmetic).
  void readState() {
    const double* qpos = d_->qpos;
    const double* qvel = d_->qvel;
    for (int i = 0; i < nq_; ++i) q_[i] = qpos[q_gather_(i)];
    for (int i = 0; i < nv_; ++i) v_[i] = qvel[v_gather_(i)];
    const double w = qpos[free_qadr_ + 3], x = qpos[free_qadr_ + 4], y = qpos[free_qadr_ + 5], z = qpos[free_qadr_ + 6];
    const double u0 = qvel[free_dadr_], u1 = qvel[free_dadr_ + 1], u2 = qvel[free_dadr_ + 2];
    const double s = 1.0 / (w * w + x * x + y * y + z * z);
    const double xx = x * x, yy = y * y, zz = z * z, xy = x * y, xz = x * z, yz = y * z, wx = w * x, wy = w * y, wz = w * z;
    const double t = 2.0 * s;
    v_[0] = (1.0 - t * (yy + zz)) * u0 + t * (xy + wz) * u1 + t * (xz - wy) * u2;
    v_[1] = t * (xy - wz) * u0 + (1.0 - t * (xx + zz)) * u1 + t * (yz + wx) * u2;
    v_[2] = t * (xz + wy) * u0 + t * (yz - wx) * u1 + (1.0 - t * (xx + yy)) * u2;
  }

  /// The per-foot sums of locoqp.simulation.contacts (same order of operations), and the other bodies' force.
  void readContacts() {
    ContactSums& c = contacts_;
    for (int k = 0; k < 2; ++k) {
      c.fn_N[k] = 0.0;
      c.n[k] = 0;
      for (int j = 0; j < 3; ++j) c.f_W[k][j] = c.moment[k][j] = 0.0;
    }
    c.non_foot_force_N = 0.0;
    const bool pyramidal = m_->opt.cone == mjCONE_PYRAMIDAL;
    const std::size_t ng = static_cast<std::size_t>(m_->ngeom);
    const std::uint8_t* pair = pair_.data();
    const double* sign = sign_.data();
    for (int i = 0; i < d_->ncon; ++i) {
      const mjContact& con = d_->contact[i];
      const std::size_t g = static_cast<std::size_t>(con.geom[0]) * ng + static_cast<std::size_t>(con.geom[1]);
      const int code = pair[g];
      const int a = con.efc_address;
      if (code == kPairNone || a < 0) continue;
      if (code == kPairBody) {  // the fall check's force on other robot bodies (in contact order)
        mjtNum f[6];
        mj_contactForce(m_, d_, i, f);
        c.non_foot_force_N += std::sqrt(f[0] * f[0] + f[1] * f[1] + f[2] * f[2]);
        continue;
      }
      const double* e = d_->efc_force + a;
      double f_n, f_t1, f_t2;
      if (con.dim == 1) {
        f_n = e[0], f_t1 = 0.0, f_t2 = 0.0;
      } else if (pyramidal) {
        f_n = e[0] + e[1] + e[2] + e[3];
        f_t1 = con.friction[0] * (e[0] - e[1]);
        f_t2 = con.friction[1] * (e[2] - e[3]);
        if (con.dim > 3)
          for (int r = 4; r < 2 * (con.dim - 1); ++r) f_n += e[r];
      } else {
        f_n = e[0], f_t1 = e[1], f_t2 = e[2];
      }
      const double s = sign[g];
      for (int j = 0; j < 3; ++j) {
        c.f_W[code][j] += s * (f_n * con.frame[j] + f_t1 * con.frame[3 + j] + f_t2 * con.frame[6 + j]);
        c.moment[code][j] += f_n * con.pos[j];
      }
      c.fn_N[code] += f_n;
      c.n[code] += 1;
    }
    const double nan = std::numeric_limits<double>::quiet_NaN();
    const double total = c.fn_N[0] + c.fn_N[1];
    for (int j = 0; j < 3; ++j) {
      for (int k = 0; k < 2; ++k) c.p_W_cop_feet[k][j] = c.fn_N[k] > kCopMinForceN ? c.moment[k][j] / c.fn_N[k] : nan;
      c.p_W_cop[j] = total > kCopMinForceN ? (c.moment[0][j] + c.moment[1][j]) / total : nan;
    }
  }

  /// WalkingScenarioController's touch-down and settle bookkeeping for the tick at t (measured contact meas).
  void bookkeep(double t, const bool meas[2]) {
    const long n = static_cast<long>(td_lo_.shape(0));
    for (long i = 0; i < n; ++i)
      if (std::isnan(td_t_(i)) && meas[td_side_(i)] && t >= td_lo_(i) && t <= td_hi_(i)) td_t_(i) = t;
    while (next_settle_ < n && t >= settle_(next_settle_)) {
      for (int j = 0; j < nq_; ++j) settle_q_(next_settle_, j) = q_[j];
      settle_meas_(next_settle_) = meas[td_side_(next_settle_)];
      ++next_settle_;
    }
  }

  static std::int8_t pathCode(const TickInfo& info) {
    if (info.status != ControllerStatus::Optimal) return kSafeFallback;
    switch (info.qp_path) {
      case QpPath::WarmStart: return kWarmStart;
      case QpPath::ActiveSet: return kActiveSet;
      case QpPath::Fallback: return kFallbackSolver;
      default: throw std::logic_error("MujocoWalkingLoop: an optimal tick without a solver path");
    }
  }

  /// One tick from tick_start (by the run's clock); on a tick that ran, tick_start becomes its end.
  int tick(bool stop_on_fall, double& tick_start) {
    const double t = d_->time;
    readState();
    readContacts();
    const ContactSums& c = contacts_;
    const double base_height = q_[2] - ground_.height(q_[0], q_[1]);
    if (base_height < fall_height_m_ || c.non_foot_force_N > fall_force_N_) {
      fell_ = true;
      fall_time_s_ = t;
      if (stop_on_fall) return kFell;
    }
    const double call_start = now();
    const bool meas[2] = {c.inContact(0, threshold_N_), c.inContact(1, threshold_N_)};
    measured_mask_ = (meas[0] ? 1u : 0u) | (meas[1] ? 2u : 0u);
    tick_t_s_ = t;
    bool hand_back = false;
    std::uint32_t plan_mask = 3u;  // standing: both feet
    if (walk_ != nullptr) {
      walk_->step(t, q_, v_, meas[0], meas[1]);
      if (!walk_->planIsRecovery()) bookkeep(t, meas);
      else if (!std::isnan(recovery_settle_s_)) hand_back = t >= recoveryEnd();
      plan_mask = walk_->references(t, com_ref_W_, zmp_ref_W_);
    } else {
      stand_->wbc.step(t, q_, v_, stand_->contact_mask, stand_->plan, stand_->q_des, stand_->zero_v, stand_->zero_v);
    }
    const TickInfo& info = wbc_.info();
    const double call_s = now() - call_start;
    if (settle_test_.active()) settle_stop_ = settleTick(t);

    const long r = row_;
    t_s_(r) = t;
    for (int j = 0; j < 3; ++j) {
      com_(r, j) = d_->subtree_com[3 * root_body_ + j];
      com_ref_(r, j) = com_ref_W_[j];
    }
    for (int j = 0; j < 2; ++j) {
      zmp_(r, j) = c.p_W_cop[j];
      zmp_ref_(r, j) = zmp_ref_W_[j];
      plan_(r, j) = (plan_mask >> j & 1u) != 0;
      meas_(r, j) = c.inContact(j, 0.0);
      for (int i = 0; i < 3; ++i) f_feet_(r, j, i) = c.f_W[j][i];
    }
    const Eigen::VectorXd& tau = wbc_.tau();
    for (int i = 0; i < na_; ++i) tau_(r, i) = tau[i];
    solve_(r) = info.time_solve_s;
    ctrl_time_(r) = info.time_total_s;
    iterations_(r) = info.qp_iterations;
    excess_(r) = info.torque_violation_Nm;
    path_(r) = pathCode(info);
    base_(r) = base_height;
    call_(r) = call_s;

    // Plant.step: finite torques only, ctrl = tau (actuators saturate at their ctrlrange), mj_step, finite state
    for (int i = 0; i < na_; ++i)
      if (!std::isfinite(tau[i])) return kNonFiniteTorque;
    for (int i = 0; i < na_; ++i) d_->ctrl[actuators_(i)] = tau[i];
    applied_tau_ = tau;  // same size: no allocation
    stepped_ = true;
    if (push_body_.shape(0) == 0) {
      const double sim_start = now();
      for (int s = 0; s < n_substeps_; ++s) mj_step(m_, d_);
      last_sim_s_ = now() - sim_start;
    } else {
      last_sim_s_ = 0.0;
      for (int s = 0; s < n_substeps_; ++s) {
        applyPushes();
        const double sim_start = now();
        mj_step(m_, d_);
        last_sim_s_ += now() - sim_start;
      }
    }
    for (int i = 0; i < m_->nq; ++i)
      if (!std::isfinite(d_->qpos[i])) return kDiverged;
    for (int i = 0; i < m_->nv; ++i)
      if (!std::isfinite(d_->qvel[i])) return kDiverged;
    sim_(r) = last_sim_s_;
    const double tick_end = now();
    loop_(r) = tick_end - tick_start;
    tick_start = tick_end;
    row_ = r + 1;
    return hand_back ? kAfterRecovery : (settle_stop_ ? kSettled : kRan);
  }

  /// SettleMonitor.__call__ for the tick at t (SettleTest); whether the loop stops after this tick.
  bool settleTick(double t) {
    SettleTest& S = settle_test_;
    if (!std::isnan(S.settled_at_s)) return S.stop;
    if (t < S.after_s || !still()) {
      S.since_s = std::numeric_limits<double>::quiet_NaN();
      return false;
    }
    if (std::isnan(S.since_s)) S.since_s = t;
    if (t - S.since_s >= S.window_s) {
      S.settled_at_s = t;
      return S.stop;
    }
    return false;
  }

  bool still() {
    const SettleTest& S = settle_test_;
    if (!(contacts_.fn_N[0] > 0.0 && contacts_.fn_N[1] > 0.0)) return false;
    const auto norm3 = [this](int i) { return std::sqrt(v_[i] * v_[i] + v_[i + 1] * v_[i + 1] + v_[i + 2] * v_[i + 2]); };
    if (!(norm3(0) <= S.base_speed && norm3(3) <= S.base_rate)) return false;
    double joint = 0.0;
    for (int i = 6; i < nv_; ++i) joint = std::max(joint, std::abs(v_[i]));
    if (!(joint <= S.joint_rate)) return false;
    // the soles: each sole geom touching with load, counted once (touched_: cleared again below)
    int flat[2] = {0, 0};
    const std::size_t ng = static_cast<std::size_t>(m_->ngeom);
    for (int i = 0; i < d_->ncon; ++i) {
      const mjContact& con = d_->contact[i];
      const std::size_t g = static_cast<std::size_t>(con.geom[0]) * ng + static_cast<std::size_t>(con.geom[1]);
      if (pair_.data()[g] == kPairNone) continue;  // not a robot contact (Plant.contacts: r1 == r2)
      const int robot_geom = sign_.data()[g] > 0.0 ? con.geom[1] : con.geom[0];
      const int side = S.sole_side(static_cast<std::size_t>(robot_geom));
      if (side < 0 || touched_[robot_geom]) continue;
      mjtNum f[6];
      mj_contactForce(m_, d_, i, f);
      double load = 0.0;  // f_W . n_W (the signs cancel)
      for (int k = 0; k < 3; ++k) load += (con.frame[k] * f[0] + con.frame[3 + k] * f[1] + con.frame[6 + k] * f[2]) * con.frame[k];
      if (load > 0.0) {
        touched_[robot_geom] = 1;
        ++flat[side];
      }
    }
    for (std::size_t g = 0; g < touched_.size(); ++g) touched_[g] = 0;
    return flat[0] == S.soles[0] && flat[1] == S.soles[1];
  }

  /// When the recovery plan the tick follows has settled: its last touch-down (or its start) + recovery_settle_s.
  double recoveryEnd() const {
    const WalkingPlanTable& P = walk_->plan();
    return (P.steps().empty() ? P.startTime() : P.steps().back().t_touchdown_s) + recovery_settle_s_;
  }

  /// Plant._apply_disturbances for the pushes (module doc), before one substep.
  void applyPushes() {
    mju_zero(d_->xfrc_applied, 6 * m_->nbody);
    const double t = d_->time;
    bool kinematics = false;  // only for a push that acts (mj_step recomputes what mj_kinematics writes)
    for (std::size_t k = 0; k < push_body_.shape(0); ++k) {
      if (!(push_start_(k) <= t && t < push_start_(k) + push_duration_(k))) continue;
      if (!kinematics) mj_kinematics(m_, d_);
      kinematics = true;
      const int b = static_cast<int>(push_body_(k));
      const mjtNum p_B[3] = {push_p_B_(k, 0), push_p_B_(k, 1), push_p_B_(k, 2)};
      const mjtNum f_W[3] = {push_f_W_(k, 0), push_f_W_(k, 1), push_f_W_(k, 2)};
      mjtNum Rp[3], r[3], moment[3];
      mju_mulMatVec3(Rp, d_->xmat + 9 * b, p_B);
      for (int j = 0; j < 3; ++j) r[j] = (d_->xpos[3 * b + j] + Rp[j]) - d_->xipos[3 * b + j];
      mju_cross(moment, r, f_W);
      mjtNum* x = d_->xfrc_applied + 6 * b;
      for (int j = 0; j < 3; ++j) x[j] += f_W[j];
      for (int j = 0; j < 3; ++j) x[3 + j] += moment[j];
    }
  }

  nb::object model_obj_, data_obj_;  // keep MuJoCo's Python objects (and so mjModel / mjData) alive
  const mjModel* m_ = nullptr;
  mjData* d_ = nullptr;
  WalkingController* walk_;  // null: the standing tick stand_
  const WholeBodyController& wbc_;  // walk_'s or stand_'s
  std::optional<StandingTick> stand_;
  GroundBoxes ground_;
  SettleTest settle_test_;
  bool settle_stop_ = false;
  std::vector<std::uint8_t> touched_;  // per geom, within still() only
  Array<const std::int64_t, 1> q_gather_, v_gather_, actuators_, td_side_, push_body_;
  Array<const double, 2> push_p_B_, push_f_W_;
  Array<const double, 1> push_start_, push_duration_;
  double recovery_settle_s_ = std::numeric_limits<double>::quiet_NaN(), tick_t_s_ = 0.0;
  Array<const std::uint8_t, 2> pair_;
  Array<const double, 2> sign_;
  Array<const double, 1> td_lo_, td_hi_, settle_;
  Array<double, 1> td_t_;
  Array<double, 2> settle_q_;
  Array<bool, 1> settle_meas_;
  Array<double, 1> t_s_, excess_, solve_, ctrl_time_, base_, loop_, call_, sim_;
  Array<double, 2> com_, com_ref_, zmp_, zmp_ref_, tau_;
  Array<double, 3> f_feet_;
  Array<bool, 2> plan_, meas_;
  Array<std::int32_t, 1> iterations_;
  Array<std::int8_t, 1> path_;
  long capacity_ = 0, row_ = 0, next_settle_ = 0;
  int free_qadr_ = 0, free_dadr_ = 0, root_body_ = 0, n_substeps_ = 1, nq_ = 0, nv_ = 0, na_ = 0;
  double threshold_N_ = 0.0, fall_height_m_ = 0.0, fall_force_N_ = 0.0;
  clockid_t clock_id_ = CLOCK_MONOTONIC;
  Eigen::VectorXd q_, v_, applied_tau_;
  bool stepped_ = false;
  Eigen::Vector3d com_ref_W_ = Eigen::Vector3d::Zero(), zmp_ref_W_ = Eigen::Vector3d::Zero();
  ContactSums contacts_{};
  bool fell_ = false;
  double fall_time_s_ = std::numeric_limits<double>::quiet_NaN(), last_sim_s_ = 0.0;
  std::uint32_t measured_mask_ = 0;
};

}  // namespace

NB_MODULE(_mujoco_loop, m) {
  m.doc() = "The scenario loop's walking ticks against MuJoCo in C++ (see locoqp.simulation.mujoco_loop)";
  nb::module_::import_("locoqp._control");   // WalkingControllerCore's and WholeBodyControllerCore's types
  nb::module_::import_("locoqp._planning");  // ZmpPlan's
  m.attr("MUJOCO_VERSION") = mjVERSION_HEADER;
  m.attr("RAN") = static_cast<int>(kRan);
  m.attr("FELL") = static_cast<int>(kFell);
  m.attr("NON_FINITE_TORQUE") = static_cast<int>(kNonFiniteTorque);
  m.attr("DIVERGED") = static_cast<int>(kDiverged);
  m.attr("AFTER_RECOVERY") = static_cast<int>(kAfterRecovery);
  m.attr("SETTLED") = static_cast<int>(kSettled);
  m.def("ground_height",
        [](const nb::dict& tables, Array<const double, 1> x, Array<const double, 1> y) {
          if (x.shape(0) != y.shape(0)) throw std::invalid_argument("ground_height: x and y must have the same length");
          const GroundBoxes ground(tables);
          Eigen::VectorXd h(static_cast<Eigen::Index>(x.shape(0)));
          for (std::size_t i = 0; i < x.shape(0); ++i) h[static_cast<Eigen::Index>(i)] = ground.height(x(i), y(i));
          return h;
        },
        "tables"_a, "x"_a, "y"_a,
        "The C++ loop's ground height (m) at each (x, y) for the ground_box_* tables (mujoco_loop.ground_tables)");
  nb::class_<MujocoWalkingLoop>(m, "MujocoWalkingLoop", "The walking loop's ticks in C++ (module doc)")
      .def(nb::init<nb::object, nb::object, WalkingController&, const nb::dict&, const nb::dict&>(), "model"_a, "data"_a,
           "walking"_a, "config"_a, "log"_a, nb::keep_alive<1, 4>(),
           "model, data: mujoco.MjModel / MjData; walking: a WalkingControllerCore; config: the plant's and the "
           "scenario's tables (locoqp.simulation.mujoco_loop); log: the RunLog's buffers (rows written from config['row'])")
      .def(
          "__init__",
          [](MujocoWalkingLoop* self, nb::object model, nb::object data, WholeBodyController& wbc, const ZmpPlan& plan,
             const Eigen::VectorXd& q_des, std::uint32_t contact_mask, const Eigen::Vector3d& p_W_com_ref,
             const Eigen::Vector2d& p_W_zmp_ref, const nb::dict& cfg, const nb::dict& log) {
            const StandingTick stand{wbc, plan, q_des, Eigen::VectorXd::Zero(wbc.model().nv()), contact_mask,
                                     p_W_com_ref, Eigen::Vector3d(p_W_zmp_ref.x(), p_W_zmp_ref.y(), 0.0)};
            new (self) MujocoWalkingLoop(std::move(model), std::move(data), stand, cfg, log);
          },
          "model"_a, "data"_a, "whole_body"_a, "plan"_a, "q_des"_a, "contact_mask"_a, "p_W_com_ref"_a, "p_W_zmp_ref"_a,
          "config"_a, "log"_a, nb::keep_alive<1, 4>(), nb::keep_alive<1, 5>(),
          "The standing tick instead (StandingTick: BalanceController's QP on contact_mask's feet with a C++ ZmpPlan and "
          "the posture q_des (nq, m / rad); references p_W_com_ref (3,) and p_W_zmp_ref (2,), m in W); config as above, "
          "with no steps to record")
      .def("run", &MujocoWalkingLoop::run, "n_ticks"_a, "stop_on_fall"_a,
           "Up to n_ticks ticks; returns RAN, FELL (stopped before the falling tick), NON_FINITE_TORQUE (the tick's "
           "row written, not counted), DIVERGED (stepped, not counted) or AFTER_RECOVERY (the tick done, its recovery plan "
           "settled: plan again from tick_t_s, tick_q, tick_v)")
      .def_prop_ro("row", &MujocoWalkingLoop::row, "the next row of the log (rows done = row - first row)")
      .def_prop_ro("fell", &MujocoWalkingLoop::fell)
      .def_prop_ro("fall_time_s", &MujocoWalkingLoop::fall_time_s, "time of the last tick that saw a fall")
      .def_prop_ro("last_sim_step_s", &MujocoWalkingLoop::last_sim_step_s)
      .def_prop_ro("next_settle", &MujocoWalkingLoop::next_settle)
      .def_prop_ro("applied_tau", &MujocoWalkingLoop::applied_tau, "the torque of the last step taken (N m)")
      .def_prop_ro("stepped", &MujocoWalkingLoop::stepped, "whether a step was taken")
      .def_prop_ro("measured_mask", &MujocoWalkingLoop::measured_mask, "the last tick's measured contact (bit side)")
      .def_prop_ro("tick_t_s", &MujocoWalkingLoop::tick_t_s, "the last tick's time (s)")
      .def_prop_ro("tick_q", &MujocoWalkingLoop::tick_q, "the last tick's q (Pinocchio's conventions)")
      .def_prop_ro("tick_v", &MujocoWalkingLoop::tick_v, "the last tick's v")
      .def_prop_ro("settle_since_s", &MujocoWalkingLoop::settle_since_s, "the settle test's run of still ticks began (NaN: none)")
      .def_prop_ro("settled_at_s", &MujocoWalkingLoop::settled_at_s, "the settle test's settled time (NaN: not yet)")
      .def_prop_ro("settle_stop", &MujocoWalkingLoop::settle_stop, "the last tick asked the loop to stop (settled)");
}
