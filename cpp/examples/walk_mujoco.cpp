// walk_mujoco: the closed walking loop in C++ with no Python: locoqp's walking tick against MuJoCo's C API.
//
// Reads a walk bundle written with a MuJoCo scene (cpp/examples/export_walk.py --mujoco FILE.mjb: the compiled
// model of locoqp's Plant, its start state, the index maps between MuJoCo's and Pinocchio's state and the foot
// contact tables), builds the controllers with the C++ API alone and walks the plan in MuJoCo:
//   per tick: (q, v) from qpos / qvel (quaternion (w, x, y, z) -> (x, y, z, w), the base's linear velocity from W
//   into the base frame), each foot's net normal force from the contacts' constraint forces against the
//   threshold (measured contact), WalkingController::step, ctrl = tau, mj_step for one control period.
// Prints the tick times of the controller and of MuJoCo (median, p99, max), the base's lowest height and the
// distance walked.
//
//   walk_mujoco BUNDLE [--cpu N] [--mlock]

#include <mujoco/mujoco.h>

#include <Eigen/Geometry>

#include <chrono>
#include <cmath>
#include <cstdio>
#include <string>
#include <vector>

#include "walk_bundle.hpp"

using namespace walk_example;

int main(int argc, char** argv) {
  Options opt;
  if (!parseOptions(argc, argv, opt)) return 2;
  try {
    const Bundle b(argv[1]);
    Walk w = buildWalk(b);
    mjModel* m = mj_loadModel(b.str("mujoco.model_path").c_str(), nullptr);
    if (m == nullptr) throw std::runtime_error("cannot load the MuJoCo model " + b.str("mujoco.model_path"));
    mjData* d = mj_makeData(m);
    const Eigen::VectorXd qpos0 = b.vec("mujoco.qpos0"), qvel0 = b.vec("mujoco.qvel0");
    for (int i = 0; i < m->nq; ++i) d->qpos[i] = qpos0[i];
    for (int i = 0; i < m->nv; ++i) d->qvel[i] = qvel0[i];
    d->time = b.scalar("mujoco.time0");
    mj_forward(m, d);
    const Eigen::VectorXd qg = b.vec("mujoco.q_gather"), vg = b.vec("mujoco.v_gather"), act = b.vec("mujoco.actuator_ids");
    const Eigen::VectorXd geom_side = b.vec("mujoco.geom_side"), robot_geom = b.vec("mujoco.robot_geom");
    const int free_dadr = static_cast<int>(b.scalar("mujoco.free_dadr"));
    const double threshold_N = b.scalar("mujoco.contact_threshold_N"), duration_s = b.scalar("mujoco.duration_s");
    const int substeps = static_cast<int>(b.scalar("mujoco.n_substeps"));
    const bool pyramidal = m->opt.cone == mjCONE_PYRAMIDAL;
    const int nq = w.model->nq(), nv = w.model->nv();
    Eigen::VectorXd q(nq), v(nv);
    const double dt = m->opt.timestep * substeps;
    const long ticks = std::lround(duration_s / dt);
    std::vector<double> t_ctrl, t_sim;
    t_ctrl.reserve(ticks);
    t_sim.reserve(ticks);
    const double x0 = d->qpos[static_cast<int>(qg[0])];
    double z_min = 1e9;
    long fallbacks = 0;

    realtimeSetup(opt.cpu, opt.lock);
    for (long k = 0; k < ticks; ++k) {
      const auto t0 = std::chrono::steady_clock::now();
      // state: MuJoCo -> Pinocchio conventions
      for (int i = 0; i < nq; ++i) q[i] = d->qpos[static_cast<int>(qg[i])];
      for (int i = 0; i < nv; ++i) v[i] = d->qvel[static_cast<int>(vg[i])];
      const Eigen::Quaterniond quat(q[6], q[3], q[4], q[5]);
      v.head<3>() = quat.toRotationMatrix().transpose() * Eigen::Vector3d(d->qvel[free_dadr], d->qvel[free_dadr + 1],
                                                                            d->qvel[free_dadr + 2]);
      // measured contact: each foot's net normal force (the pyramid's edge forces of its contacts)
      double fn[2] = {0.0, 0.0};
      for (int c = 0; c < d->ncon; ++c) {
        const mjContact& con = d->contact[c];
        const bool r1 = robot_geom[con.geom[0]] != 0.0, r2 = robot_geom[con.geom[1]] != 0.0;
        if (r1 == r2 || con.efc_address < 0) continue;
        const int side = static_cast<int>(geom_side[r2 ? con.geom[1] : con.geom[0]]);
        if (side < 0) continue;
        if (pyramidal && con.dim > 1)
          for (int e = 0; e < 2 * (con.dim - 1); ++e) fn[side] += d->efc_force[con.efc_address + e];
        else
          fn[side] += d->efc_force[con.efc_address];
      }
      w.walk->step(d->time, q, v, fn[0] > threshold_N, fn[1] > threshold_N);
      fallbacks += w.wbc->info().status != ControllerStatus::Optimal;
      const Eigen::VectorXd& tau = w.walk->tau();
      for (int i = 0; i < tau.size(); ++i) d->ctrl[static_cast<int>(act[i])] = tau[i];
      const auto t1 = std::chrono::steady_clock::now();
      for (int s = 0; s < substeps; ++s) mj_step(m, d);
      const auto t2 = std::chrono::steady_clock::now();
      t_ctrl.push_back(std::chrono::duration<double, std::micro>(t1 - t0).count());
      t_sim.push_back(std::chrono::duration<double, std::micro>(t2 - t1).count());
      z_min = std::min(z_min, q[2]);
    }
    std::printf("walk_mujoco: %ld ticks of %.0f ms; controller (state conversion, contact sensing, walking tick) "
                "median %.1f us, p99 %.1f us, max %.1f us; mj_step median %.1f us, p99 %.1f us\n",
                ticks, 1e3 * dt, percentile(t_ctrl, 50), percentile(t_ctrl, 99),
                *std::max_element(t_ctrl.begin(), t_ctrl.end()), percentile(t_sim, 50), percentile(t_sim, 99));
    std::printf("walk_mujoco: walked %.3f m (base x), lowest base height %.3f m, fallback ticks %ld, events %ld\n",
                d->qpos[static_cast<int>(qg[0])] - x0, z_min, fallbacks, w.walk->numEvents());
    mj_deleteData(d);
    mj_deleteModel(m);
    return 0;
  } catch (const std::exception& e) {
    std::fprintf(stderr, "walk_mujoco: %s\n", e.what());
    return 1;
  }
}
