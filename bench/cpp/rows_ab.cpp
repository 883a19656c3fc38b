// One-sided against two-sided rows, side by side in one process: the same recorded QPs (whose rows are pairs
// of exact negations, P = [C 0; -C 0]: the torque limits) solved by two warm-started locoqp solvers, one given
// P z <= f (QpSolver::solve), the other lo <= C z <= hi with C over its nonzero columns (solveTwoSided),
// alternating per QP (the order flips from QP to QP and repeat to repeat); each call's thread CPU time, the
// inputs it reads touched first (as a controller that has just written them). Prints median / p99 / max of
// each QP's median over the repeats, and the ratio two / one.
//
//   lqrows SEQ.bin [repeats = 5]        (taskset -c 1 build/bench-cpp/lqrows bench/results/cpp_solver/bench_cpp_qps.bin 5)
#include "locoqp/solver/qp_solver.hpp"
#include "qp_sequence_file.hpp"
#include <time.h>
#include <algorithm>
#include <cstdio>
#include <cstdlib>
#include <vector>
volatile double sink = 0;
static double cpu() { timespec t; clock_gettime(CLOCK_THREAD_CPUTIME_ID, &t); return t.tv_sec + 1e-9 * t.tv_nsec; }
static void touch(const lqbench::Qp& q, const Eigen::MatrixXd& P, const Eigen::VectorXd& f1, const Eigen::VectorXd& f2) { Eigen::MatrixXd Wd = q.W.toDense(); sink += Wd.sum() + q.g.sum() + q.A.sum() + q.b.sum() + P.sum() + q.lb.cwiseMax(-1e300).sum() + q.ub.cwiseMin(1e300).sum() + f1.cwiseMin(1e300).sum() + f2.cwiseMax(-1e300).sum(); }
int main(int argc, char** argv) {
  if (argc < 2) { fprintf(stderr, "usage: lqrows SEQ.bin [repeats]\n"); return 2; }
  auto qps = lqbench::readQpSequence(argv[1]);
  int R = argc > 2 ? atoi(argv[2]) : 5;
  const int T = qps.size();
  std::vector<Eigen::MatrixXd> Cs(T); std::vector<Eigen::VectorXd> los(T), his(T);
  for (int i = 0; i < T; ++i) {
    auto& q = qps[i];
    if (!q.two_sided) { printf("QP %d: rows are not pairs of negations\n", i); return 1; }
    Cs[i] = q.C; his[i] = q.hi; los[i] = q.lo;
  }
  std::vector<std::vector<double>> t1(T), t2(T);
  int bad = 0;
  for (int r = 0; r < R; ++r) {
    locoqp::QpSolver s1(200, 100, 200), s2(200, 100, 200);
    for (int i = 0; i < T; ++i) {
      auto& q = qps[i];
      for (int k = 0; k < 2; ++k) {
        const bool first = ((i + r + k) & 1) == 0;
        if (first) touch(q, q.P, q.f, q.f); else touch(q, Cs[i], his[i], los[i]);
        double t0 = cpu();
        const auto& res = first ? s1.solve(q.W, q.g, q.A, q.b, q.P, q.f, q.lb, q.ub)
                                : s2.solveTwoSided(q.W, q.g, q.A, q.b, Cs[i], los[i], his[i], q.lb, q.ub);
        double dt = cpu() - t0;
        bad += res.status != locoqp::QpStatus::Optimal;
        (first ? t1 : t2)[i].push_back(dt);
      }
    }
  }
  auto stats = [&](std::vector<std::vector<double>>& t, const char* name, std::vector<double>& med) {
    med.resize(T);
    for (int i = 0; i < T; ++i) { std::sort(t[i].begin(), t[i].end()); med[i] = t[i][R / 2] * 1e6; }
    std::vector<double> s = med; std::sort(s.begin(), s.end());
    printf("%-28s median %6.2f p99 %6.1f max %7.1f us\n", name, s[T / 2], s[(int)(0.99 * T)], s[T - 1]);
    return s[T / 2];
  };
  std::vector<double> m1, m2;
  double a = stats(t1, "one-sided P z <= f", m1), b = stats(t2, "two-sided lo <= C z <= hi", m2);
  std::vector<double> ratio(T); for (int i = 0; i < T; ++i) ratio[i] = m2[i] / m1[i];
  std::sort(ratio.begin(), ratio.end());
  printf("two/one: ratio of medians %.3f, median per-QP ratio %.3f; not Optimal %d (per-QP median of %d, thread CPU time)\n", b / a, ratio[T / 2], bad, R);
}
