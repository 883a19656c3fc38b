// walk_replay: the walking loop in C++ with no Python, against a recorded state stream.
//
// Reads a walk bundle (written by cpp/examples/export_walk.py: the robot's URDF and contact points, the
// controller's weights, gains and swing tasks, the walking plan's sample table, the ZMP knots, and a closed-loop
// walk recorded in MuJoCo: time, q, v, measured foot contact and the torques locoqp's Python API sent), builds
// the controllers with the C++ API alone, replays the stream tick by tick, and prints the tick times (median,
// p99, max) and the largest difference to the recorded torques.
//
//   walk_replay BUNDLE [--cpu N] [--mlock] [--repeat K]
//
// --cpu N pins the thread to CPU N (sched_setaffinity), --mlock locks all pages (mlockall; may need
// CAP_IPC_LOCK or a memlock limit), --repeat K replays the stream K times (timing only). See docs/realtime.md.

#include <sched.h>
#include <sys/mman.h>

#include <algorithm>
#include <chrono>
#include <cstdint>
#include <cstdio>
#include <cstring>
#include <fstream>
#include <map>
#include <memory>
#include <stdexcept>
#include <string>
#include <vector>

#include "locoqp/control/walking_controller.hpp"
#include "locoqp/planning/zmp_planner.hpp"

using namespace locoqp;
using RowMatrix = Eigen::Matrix<double, Eigen::Dynamic, Eigen::Dynamic, Eigen::RowMajor>;

namespace {

/// A walk bundle: named records, each a string or a row-major float64 matrix. Layout (little endian):
/// "LOCOQPWALK1\n", then per record: u32 name length, name, u8 kind (0 matrix, 1 string), u64 rows, u64 cols,
/// then rows * cols doubles (kind 0) or rows bytes (kind 1).
struct Bundle {
  std::map<std::string, RowMatrix> matrices;
  std::map<std::string, std::string> strings;

  explicit Bundle(const std::string& path) {
    std::ifstream f(path, std::ios::binary);
    if (!f) throw std::runtime_error("cannot open " + path);
    char magic[12];
    f.read(magic, 12);
    if (!f || std::memcmp(magic, "LOCOQPWALK1\n", 12) != 0) throw std::runtime_error(path + ": not a walk bundle");
    while (f.peek() != EOF) {
      std::uint32_t n = 0;
      f.read(reinterpret_cast<char*>(&n), 4);
      std::string name(n, '\0');
      f.read(name.data(), n);
      std::uint8_t kind = 0;
      std::uint64_t rows = 0, cols = 0;
      f.read(reinterpret_cast<char*>(&kind), 1);
      f.read(reinterpret_cast<char*>(&rows), 8);
      f.read(reinterpret_cast<char*>(&cols), 8);
      if (!f) throw std::runtime_error(path + ": truncated record " + name);
      if (kind == 1) {
        std::string s(rows, '\0');
        f.read(s.data(), static_cast<std::streamsize>(rows));
        strings[name] = s;
      } else {
        RowMatrix m(rows, cols);
        f.read(reinterpret_cast<char*>(m.data()), static_cast<std::streamsize>(8 * rows * cols));
        matrices[name] = m;
      }
      if (!f) throw std::runtime_error(path + ": truncated record " + name);
    }
  }
  const RowMatrix& m(const std::string& name) const {
    const auto it = matrices.find(name);
    if (it == matrices.end()) throw std::runtime_error("bundle: missing record " + name);
    return it->second;
  }
  Eigen::VectorXd vec(const std::string& name) const {
    const RowMatrix& x = m(name);
    return Eigen::Map<const Eigen::VectorXd>(x.data(), x.size());
  }
  double scalar(const std::string& name) const { return m(name)(0, 0); }
  const std::string& str(const std::string& name) const { return strings.at(name); }
};

std::shared_ptr<WalkingPlanTable> loadPlan(const Bundle& b) {
  // the ZMP plan, rebuilt from its knots by the C++ planner (closed form at the walking COM height)
  ZmpPlannerSettings zs;
  zs.Q = Eigen::Map<const Eigen::Matrix2d>(b.vec("zmp.Q").data()).transpose();
  zs.R = Eigen::Map<const Eigen::Matrix2d>(b.vec("zmp.R").data()).transpose();
  zs.gravity_mps2 = b.scalar("zmp.gravity");
  const ZmpPlanner planner(b.scalar("zmp.com_height"), zs);
  const Eigen::Matrix2Xd knots = b.m("zmp.knots").transpose();
  auto zmp = std::make_shared<const ZmpPlan>(planner.plan(b.vec("zmp.times"), knots, Eigen::Vector4d(b.vec("zmp.x0"))));
  return WalkingPlanTable::fromPacked(b.scalar("plan.t_start"), b.scalar("plan.dt"), b.m("plan.q"), b.m("plan.v"),
                                      b.m("plan.a"), b.m("plan.dq"), b.m("plan.steps"), b.m("plan.swings"),
                                      b.m("plan.stance_left"), b.m("plan.stance_right"), b.m("plan.toe_offs"), zmp,
                                      b.scalar("plan.com_z0"), b.m("plan.com_blends"), b.vec("plan.support_t"),
                                      b.vec("plan.support_z"));
}

double percentile(std::vector<double> x, double p) {
  std::sort(x.begin(), x.end());
  const std::size_t i = std::min(x.size() - 1, static_cast<std::size_t>(p / 100.0 * (x.size() - 1) + 0.5));
  return x[i];
}

}  // namespace

int main(int argc, char** argv) {
  if (argc < 2) {
    std::fprintf(stderr, "usage: %s BUNDLE [--cpu N] [--mlock] [--repeat K]\n", argv[0]);
    return 2;
  }
  int cpu = -1, repeat = 1;
  bool lock = false;
  for (int i = 2; i < argc; ++i) {
    const std::string a = argv[i];
    if (a == "--cpu" && i + 1 < argc) cpu = std::atoi(argv[++i]);
    else if (a == "--mlock") lock = true;
    else if (a == "--repeat" && i + 1 < argc) repeat = std::max(1, std::atoi(argv[++i]));
    else {
      std::fprintf(stderr, "%s: unknown argument %s\n", argv[0], a.c_str());
      return 2;
    }
  }
  try {
    const Bundle b(argv[1]);
    // ---- set-up (allocates): model, whole-body QP, swing tasks, walking controller, plan
    std::vector<ContactBodySpec> bodies(2);
    for (int i = 0; i < 2; ++i) {
      bodies[i].frame_name = b.str("contact_frame_" + std::to_string(i));
      const RowMatrix& p = b.m("contact_points_" + std::to_string(i));
      for (Eigen::Index k = 0; k < p.rows(); ++k) bodies[i].p_FP_m.emplace_back(p(k, 0), p(k, 1), p(k, 2));
    }
    auto model = std::make_shared<const RobotModel>(b.str("urdf"), std::move(bodies));
    WholeBodyControllerParams p = WholeBodyControllerParams::defaults(*model);
    p.posture_weight = b.vec("wbc.posture_weight");
    p.kp = b.vec("wbc.kp");
    p.kd = b.vec("wbc.kd");
    p.tau_min = b.vec("wbc.tau_min");
    p.tau_max = b.vec("wbc.tau_max");
    p.q_min = b.vec("wbc.q_min");
    p.q_max = b.vec("wbc.q_max");
    const Eigen::VectorXd sc = b.vec("wbc.scalars");
    p.force_weight = sc[0];
    p.slack_weight = sc[1];
    p.slack_bound_mps2 = sc[2];
    p.contact_velocity_gain = sc[3];
    p.friction_coefficient = sc[4];
    p.torque_limit_tolerance_Nm = sc[5];
    WholeBodyController wbc(model, p);
    for (int body = 0; body < 2; ++body) {
      const std::string key = "swing." + std::to_string(body);
      if (!b.matrices.count(key + ".legs")) continue;
      const Eigen::VectorXd legs = b.vec(key + ".legs"), g = b.vec(key + ".params");
      SwingFootTaskParams sp;
      sp.kp = g[0];
      sp.kd = g[1];
      sp.damping = g[2];
      sp.singular_damping = g[3];
      sp.singular_value_threshold = g[4];
      sp.max_linear_acceleration_mps2 = g[5];
      std::vector<int> idx(legs.size());
      for (Eigen::Index k = 0; k < legs.size(); ++k) idx[k] = static_cast<int>(legs[k]);
      wbc.setSwingFootTask(SwingFootTask(*model, body, Eigen::Vector3d(b.vec(key + ".p_FS")), idx, sp));
    }
    const Eigen::VectorXd w = b.vec("walking.params");
    WalkingControllerParams wp;
    wp.early_touchdown_phase = w[0];
    wp.late_descend_speed_mps = w[1];
    wp.late_max_depth_m = w[2];
    wp.estimate_com_offset = w[3] != 0.0;
    wp.com_offset_weight_N = w[4];
    wp.com_offset_time_constant_s = w[5];
    wp.com_offset_max_m = w[6];
    WalkingController walk(wbc, wp);
    const auto plan = loadPlan(b);

    const Eigen::VectorXd ts = b.vec("stream.t");
    const Eigen::MatrixXd Q = b.m("stream.q").transpose(), V = b.m("stream.v").transpose();
    const Eigen::MatrixXd tau_ref = b.m("stream.tau").transpose();
    const Eigen::VectorXd contacts = b.vec("stream.contacts");
    const Eigen::Index k = ts.size();
    std::vector<double> times;
    times.reserve(static_cast<std::size_t>(k * repeat));
    double max_diff = 0.0, max_excess = 0.0;
    long fallbacks = 0;

    // ---- real-time set-up: pin the thread, lock the pages (after every allocation above)
    if (cpu >= 0) {
      cpu_set_t set;
      CPU_ZERO(&set);
      CPU_SET(cpu, &set);
      if (sched_setaffinity(0, sizeof(set), &set) != 0) std::perror("sched_setaffinity");
    }
    if (lock && mlockall(MCL_CURRENT | MCL_FUTURE) != 0) std::perror("mlockall");

    // ---- the loop: state in, torques out (no allocation, no Python)
    for (int r = 0; r < repeat; ++r) {
      walk.setPlan(plan);  // a new replay starts the plan afresh (the hand-over of a re-plan)
      for (Eigen::Index i = 0; i < k; ++i) {
        const int c = static_cast<int>(contacts[i]);
        const auto t0 = std::chrono::steady_clock::now();
        const WalkingTickReport& rep = walk.step(ts[i], Q.col(i), V.col(i), c & 1, c & 2);
        const auto t1 = std::chrono::steady_clock::now();
        times.push_back(std::chrono::duration<double, std::micro>(t1 - t0).count());
        if (r == 0) {
          max_diff = std::max(max_diff, (walk.tau() - tau_ref.col(i)).cwiseAbs().maxCoeff());
          max_excess = std::max(max_excess, rep.torque_excess_Nm);
          fallbacks += wbc.info().status != ControllerStatus::Optimal;
        }
      }
    }
    std::printf("walk_replay: %ld ticks x %d, tick (state in to torques out) median %.1f us, p99 %.1f us, max %.1f us\n",
                static_cast<long>(k), repeat, percentile(times, 50), percentile(times, 99),
                *std::max_element(times.begin(), times.end()));
    std::printf("walk_replay: max |tau - tau_recorded| = %.3g N m, fallback ticks %ld, largest QP torque excess %.3g N m, "
                "events %ld\n", max_diff, fallbacks, max_excess, walk.numEvents());
    return 0;
  } catch (const std::exception& e) {
    std::fprintf(stderr, "walk_replay: %s\n", e.what());
    return 1;
  }
}
