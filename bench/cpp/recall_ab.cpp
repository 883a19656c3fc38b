// locoqp with and without QpSettings::warm_start_recall (the active set remembered per QP size), side by side
// in one process: the same recorded QPs solved by two warm-started solvers making the controller's call
// (solveTwoSided when the rows are pairs of negations, else solve), one with the default recall, one with
// warm_start_recall = 0, alternating per QP (the order flips from QP to QP and repeat to repeat); each call's
// thread CPU time, its inputs touched first. Prints median / p99 / max of each QP's median over the repeats
// (every tick counted), the ticks that are not Optimal, the iterations, and each window of 1000 ticks.
//
//   lqrecall SEQ.bin [repeats = 5]     (taskset -c 1 build/bench-cpp/lqrecall bench/results/cpp_solver/bench_cpp_qps.bin 5)
#include "locoqp/solver/qp_solver.hpp"
#include "qp_sequence_file.hpp"

#include <time.h>

#include <algorithm>
#include <cstdio>
#include <cstdlib>
#include <vector>

namespace {
volatile double sink = 0;
double cpu() {
  timespec t;
  clock_gettime(CLOCK_THREAD_CPUTIME_ID, &t);
  return t.tv_sec + 1e-9 * t.tv_nsec;
}
void touch(const lqbench::Qp& q) {
  const Eigen::MatrixXd Wd = q.W.toDense();
  double s = Wd.sum() + q.g.sum() + q.A.sum() + q.b.sum() + q.lb.cwiseMax(-1e300).sum() + q.ub.cwiseMin(1e300).sum();
  if (q.two_sided) s += q.C.sum() + q.lo.cwiseMax(-1e300).sum() + q.hi.cwiseMin(1e300).sum();
  else s += q.P.sum() + q.f.cwiseMin(1e300).sum();
  sink = sink + s;
}
struct Stats {
  double median, p99, max;
};
Stats stats(std::vector<double> v) {
  std::sort(v.begin(), v.end());
  const std::size_t n = v.size();
  return {v[n / 2], v[static_cast<std::size_t>(0.99 * static_cast<double>(n))], v[n - 1]};
}
}  // namespace

int main(int argc, char** argv) {
  if (argc < 2) {
    std::fprintf(stderr, "usage: lqrecall SEQ.bin [repeats]\n");
    return 2;
  }
  const auto qps = lqbench::readQpSequence(argv[1]);
  const int R = argc > 2 ? std::atoi(argv[2]) : 5;
  if (R < 1) {
    std::fprintf(stderr, "lqrecall: repeats: expected a positive integer, got '%s'\n", argv[2]);
    return 2;
  }
  const int T = static_cast<int>(qps.size());
  locoqp::QpSettings off;
  off.warm_start_recall = 0;
  std::vector<std::vector<double>> times[2] = {std::vector<std::vector<double>>(T), std::vector<std::vector<double>>(T)};
  long bad[2] = {0, 0}, iters[2] = {0, 0};
  for (int r = 0; r < R; ++r) {
    locoqp::QpSolver solvers[2] = {locoqp::QpSolver(200, 100, 200), locoqp::QpSolver(200, 100, 200, off)};
    for (int i = 0; i < T; ++i) {
      const lqbench::Qp& q = qps[i];
      for (int k = 0; k < 2; ++k) {
        const int s = (i + r + k) & 1;
        touch(q);
        const double t0 = cpu();
        const locoqp::QpResult& res = q.two_sided ? solvers[s].solveTwoSided(q.W, q.g, q.A, q.b, q.C, q.lo, q.hi, q.lb, q.ub)
                                                  : solvers[s].solve(q.W, q.g, q.A, q.b, q.P, q.f, q.lb, q.ub);
        const double dt = cpu() - t0;
        bad[s] += res.status != locoqp::QpStatus::Optimal;
        if (r == 0) iters[s] += res.iterations;
        times[s][i].push_back(dt * 1e6);
      }
    }
  }
  const char* names[2] = {"recall (default)", "no recall (0)"};
  std::vector<double> med[2];
  for (int s = 0; s < 2; ++s) {
    med[s].resize(T);
    for (int i = 0; i < T; ++i) {
      std::vector<double> v = times[s][i];
      std::sort(v.begin(), v.end());
      med[s][i] = v[R / 2];
    }
    const Stats a = stats(med[s]);
    std::printf("%-18s median %6.2f p99 %6.1f max %7.1f us; not Optimal %ld of %d x %d; iterations %ld (first repeat)\n",
                names[s], a.median, a.p99, a.max, bad[s], T, R, iters[s]);
    for (int w0 = 0; w0 + 1000 <= T; w0 += 1000) {
      const Stats b = stats(std::vector<double>(med[s].begin() + w0, med[s].begin() + w0 + 1000));
      std::printf("  ticks %4d-%4d   median %6.2f p99 %6.1f max %7.1f us\n", w0, w0 + 999, b.median, b.p99, b.max);
    }
  }
  std::printf("per-QP median of %d repeats, thread CPU time, solvers alternated per QP\n", R);
  return 0;
}
