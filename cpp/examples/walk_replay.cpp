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

#include <chrono>
#include <cstdio>
#include <string>
#include <vector>

#include "walk_bundle.hpp"

using namespace walk_example;

int main(int argc, char** argv) {
  Options opt;
  if (!parseOptions(argc, argv, opt)) return 2;
  const int cpu = opt.cpu, repeat = opt.repeat;
  const bool lock = opt.lock;
  try {
    const Bundle b(argv[1]);
    Walk w = buildWalk(b);  // every allocation: model, QP, swing tasks, walking controller, plan
    WalkingController& walk = *w.walk;
    const auto& plan = w.plan;
    const Eigen::VectorXd ts = b.vec("stream.t");
    const Eigen::MatrixXd Q = b.m("stream.q").transpose(), V = b.m("stream.v").transpose();
    const Eigen::MatrixXd tau_ref = b.m("stream.tau").transpose();
    const Eigen::VectorXd contacts = b.vec("stream.contacts");
    const Eigen::Index k = ts.size();
    std::vector<double> times;
    times.reserve(static_cast<std::size_t>(k * repeat));
    double max_diff = 0.0, max_excess = 0.0;
    long fallbacks = 0;

    realtimeSetup(cpu, lock);  // pin the thread, lock the pages (after every allocation above)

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
          fallbacks += w.wbc->info().status != ControllerStatus::Optimal;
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
