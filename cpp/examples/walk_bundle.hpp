#pragma once
// The walk bundle of cpp/examples (written by export_walk.py) and the controllers built from it with the C++ API
// alone: shared by walk_replay.cpp (a recorded state stream) and walk_mujoco.cpp (MuJoCo's C API).

#include <sched.h>
#include <sys/mman.h>

#include <algorithm>
#include <cstdlib>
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

namespace walk_example {

using namespace locoqp;
using RowMatrix = Eigen::Matrix<double, Eigen::Dynamic, Eigen::Dynamic, Eigen::RowMajor>;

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

inline std::shared_ptr<WalkingPlanTable> loadPlan(const Bundle& b) {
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

inline double percentile(std::vector<double> x, double p) {
  std::sort(x.begin(), x.end());
  const std::size_t i = std::min(x.size() - 1, static_cast<std::size_t>(p / 100.0 * (x.size() - 1) + 0.5));
  return x[i];
}


/// The controllers of a bundle (every allocation happens here, before the loop).
struct Walk {
  std::shared_ptr<const RobotModel> model;
  std::unique_ptr<WholeBodyController> wbc;
  std::unique_ptr<WalkingController> walk;
  std::shared_ptr<WalkingPlanTable> plan;
};

inline Walk buildWalk(const Bundle& b) {
  Walk out;
    // ---- set-up (allocates): model, whole-body QP, swing tasks, walking controller, plan
    std::vector<ContactBodySpec> bodies(2);
    for (int i = 0; i < 2; ++i) {
      bodies[i].frame_name = b.str("contact_frame_" + std::to_string(i));
      const RowMatrix& p = b.m("contact_points_" + std::to_string(i));
      for (Eigen::Index k = 0; k < p.rows(); ++k) bodies[i].p_FP_m.emplace_back(p(k, 0), p(k, 1), p(k, 2));
    }
    out.model = std::make_shared<const RobotModel>(b.str("urdf"), std::move(bodies));
    WholeBodyControllerParams p = WholeBodyControllerParams::defaults(*out.model);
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
    p.fallback_kp = sc[6];
    p.fallback_kd = sc[7];
    out.wbc = std::make_unique<WholeBodyController>(out.model, p);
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
      out.wbc->setSwingFootTask(SwingFootTask(*out.model, body, Eigen::Vector3d(b.vec(key + ".p_FS")), idx, sp));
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
    out.walk = std::make_unique<WalkingController>(*out.wbc, wp);
    out.plan = loadPlan(b);
    out.walk->setPlan(out.plan);

  return out;
}

/// The examples' options after the bundle: [--cpu N] [--mlock] [--repeat K].
struct Options {
  int cpu = -1, repeat = 1;
  bool lock = false;
};

/// Parses argv[2:]; prints the usage and returns false on a missing bundle or an unknown argument.
inline bool parseOptions(int argc, char** argv, Options& o) {
  if (argc < 2) {
    std::fprintf(stderr, "usage: %s BUNDLE [--cpu N] [--mlock] [--repeat K]\n", argv[0]);
    return false;
  }
  for (int i = 2; i < argc; ++i) {
    const std::string a = argv[i];
    if (a == "--cpu" && i + 1 < argc) o.cpu = std::atoi(argv[++i]);
    else if (a == "--mlock") o.lock = true;
    else if (a == "--repeat" && i + 1 < argc) o.repeat = std::max(1, std::atoi(argv[++i]));
    else {
      std::fprintf(stderr, "%s: unknown argument %s\n", argv[0], a.c_str());
      return false;
    }
  }
  return true;
}

/// Pins the calling thread to `cpu` (if >= 0) and locks all pages (if `lock`): after every allocation.
inline void realtimeSetup(int cpu, bool lock) {
  if (cpu >= 0) {
    cpu_set_t set;
    CPU_ZERO(&set);
    CPU_SET(cpu, &set);
    if (sched_setaffinity(0, sizeof(set), &set) != 0) std::perror("sched_setaffinity");
  }
  if (lock && mlockall(MCL_CURRENT | MCL_FUTURE) != 0) std::perror("mlockall");
}

}  // namespace walk_example
