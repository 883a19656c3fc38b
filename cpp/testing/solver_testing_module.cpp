// locoqp._solver_testing: test and benchmark hooks of the QP solver, in a module of their own so that
// the shipped module (locoqp._solver) carries none. Installed with the package, never imported by it:
// the tests and bench/ import it.
//   benchmark_sequence(qps, settings, repeats, warm_cache, cpu_time, reserve): the C++ QpSolver::solve loop
//   heap_allocations_in_sequence(qps, settings, reserve): heap allocations made inside solve() (-1 without glibc)
//   schur_factor_ops(S0, ops): the Schur complement factor's updates (append, remove, update, downdate)
// The allocation counter interposes malloc / operator new for the code linked into this module only
// (its own copy of the solver library).

#include <nanobind/nanobind.h>
#include <nanobind/eigen/dense.h>
#include <nanobind/stl/optional.h>
#include <nanobind/stl/string.h>

#include <time.h>

#include <algorithm>
#include <atomic>
#include <chrono>
#include <cmath>
#include <cstdlib>
#include <new>
#include <optional>
#include <memory>
#include <stdexcept>
#include <string>
#include <vector>

#include "locoqp/solver/block_diagonal_hessian.hpp"
#include "locoqp/solver/qp_solver.hpp"
#include "numpy_convert.hpp"
#include "../src/solver/schur_factor.hpp"

#ifdef LOCOQP_SOLVER_PROFILE
extern "C" unsigned long long locoqp_prof[32];  // qp_solver.cpp
#endif

namespace nb = nanobind;
using namespace nb::literals;
using locoqp::BlockDiagonalHessian;
using locoqp::QpResult;
using locoqp::QpSettings;
using locoqp::QpSolver;
using locoqp::bindings::Arr;
using locoqp::bindings::copyMatrix;
using locoqp::bindings::copyVector;
using Eigen::MatrixXd;
using Eigen::VectorXd;
using Eigen::VectorXi;

// ---- heap-allocation counter (test hook) -----------------------------------------------------------
// Every malloc / calloc / realloc / operator new made by code linked into this module (the solver
// library, Eigen inside it, these bindings) binds at link time to the hidden definitions below (the
// asm labels give them the C symbol names without clashing with the compiler's builtin declarations).
// They count while counting is on and forward to glibc. Used by the tests to check that solve()
// does not allocate.
#if defined(__linux__) && defined(__GLIBC__)
#define LOCOQP_COUNT_ALLOCATIONS 1
extern "C" {
void* __libc_malloc(size_t);
void __libc_free(void*);
void* __libc_calloc(size_t, size_t);
void* __libc_realloc(void*, size_t);
void* __libc_memalign(size_t, size_t);
}
namespace {
std::atomic<bool> g_counting{false};
std::atomic<long> g_allocations{0};
inline void countAllocation() {
  if (g_counting.load(std::memory_order_relaxed)) g_allocations.fetch_add(1, std::memory_order_relaxed);
}
}  // namespace
#define LOCOQP_HIDDEN_AS(sym) __asm__(sym) __attribute__((visibility("hidden"), used))
extern "C" {
void* locoqp_count_malloc(size_t n) LOCOQP_HIDDEN_AS("malloc");
void* locoqp_count_calloc(size_t a, size_t b) LOCOQP_HIDDEN_AS("calloc");
void* locoqp_count_realloc(void* p, size_t n) LOCOQP_HIDDEN_AS("realloc");
void locoqp_count_free(void* p) LOCOQP_HIDDEN_AS("free");
void* locoqp_count_new(size_t n) LOCOQP_HIDDEN_AS("_Znwm");
void* locoqp_count_new_array(size_t n) LOCOQP_HIDDEN_AS("_Znam");
void locoqp_count_delete(void* p) LOCOQP_HIDDEN_AS("_ZdlPv");
void locoqp_count_delete_array(void* p) LOCOQP_HIDDEN_AS("_ZdaPv");
void locoqp_count_delete_sized(void* p, size_t) LOCOQP_HIDDEN_AS("_ZdlPvm");
void locoqp_count_delete_array_sized(void* p, size_t) LOCOQP_HIDDEN_AS("_ZdaPvm");
}
extern "C" {
void* locoqp_count_malloc(size_t n) {
  countAllocation();
  return __libc_malloc(n);
}
void* locoqp_count_calloc(size_t a, size_t b) {
  countAllocation();
  return __libc_calloc(a, b);
}
void* locoqp_count_realloc(void* p, size_t n) {
  countAllocation();
  return __libc_realloc(p, n);
}
void locoqp_count_free(void* p) { __libc_free(p); }
void* locoqp_count_new(size_t n) {
  countAllocation();
  return __libc_malloc(n ? n : 1);
}
void* locoqp_count_new_array(size_t n) {
  countAllocation();
  return __libc_malloc(n ? n : 1);
}
void locoqp_count_delete(void* p) { __libc_free(p); }
void locoqp_count_delete_array(void* p) { __libc_free(p); }
void locoqp_count_delete_sized(void* p, size_t) { __libc_free(p); }
void locoqp_count_delete_array_sized(void* p, size_t) { __libc_free(p); }
}

#else
#define LOCOQP_COUNT_ALLOCATIONS 0
namespace {
std::atomic<bool> g_counting{false};
std::atomic<long> g_allocations{0};
}  // namespace
#endif

namespace {

// One QP converted once (for the C++ timing loop and the sequence tools).
struct CppQp {
  BlockDiagonalHessian W;
  VectorXd g, b, f, lb, ub;
  MatrixXd A, P;
};


std::vector<CppQp> convertSequence(const nb::list& qps) {
  std::vector<CppQp> out;
  out.reserve(nb::len(qps));
  for (nb::handle item : qps) {
    nb::tuple t = nb::cast<nb::tuple>(item);
    if (nb::len(t) != 8) throw std::invalid_argument("each QP must be a tuple (W, g, A, b, P, f, lb, ub)");
    CppQp q;
    BlockDiagonalHessian* h = nullptr;
    if (nb::try_cast<BlockDiagonalHessian*>(t[0], h) && h) q.W = *h;
    else {
      MatrixXd Wd;
      copyMatrix(nb::cast<Arr>(t[0]), "W", Wd);
      q.W = BlockDiagonalHessian::fromDense(Wd);
    }
    copyVector(nb::cast<Arr>(t[1]), "g", q.g);
    const Eigen::Index n = q.W.size();
    if (t[2].is_none()) {
      q.A.resize(0, n);
      q.b.resize(0);
    } else {
      copyMatrix(nb::cast<Arr>(t[2]), "A", q.A);
      copyVector(nb::cast<Arr>(t[3]), "b", q.b);
    }
    if (t[4].is_none()) {
      q.P.resize(0, n);
      q.f.resize(0);
    } else {
      copyMatrix(nb::cast<Arr>(t[4]), "P", q.P);
      copyVector(nb::cast<Arr>(t[5]), "f", q.f);
    }
    if (t[6].is_none()) q.lb.resize(0);
    else copyVector(nb::cast<Arr>(t[6]), "lb", q.lb);
    if (t[7].is_none()) q.ub.resize(0);
    else copyVector(nb::cast<Arr>(t[7]), "ub", q.ub);
    out.push_back(std::move(q));
  }
  return out;
}

void capacityOf(const std::vector<CppQp>& qs, int* n, int* ne, int* ni) {
  *n = 1;
  *ne = 0;
  *ni = 0;
  for (const CppQp& q : qs) {
    *n = std::max<int>(*n, q.W.size());
    *ne = std::max<int>(*ne, q.A.rows());
    *ni = std::max<int>(*ni, q.P.rows());
  }
}

// Reads every input of the QP once (into the cache), as a controller that has just built the QP.
double touch(const CppQp& q) {
  double s = q.g.sum() + q.b.sum() + q.A.sum() + q.P.sum();
  for (Eigen::Index i = 0; i < q.f.size(); ++i) s += std::isfinite(q.f[i]) ? q.f[i] : 0.0;
  for (Eigen::Index i = 0; i < q.lb.size(); ++i) s += std::isfinite(q.lb[i]) ? q.lb[i] : 0.0;
  for (Eigen::Index i = 0; i < q.ub.size(); ++i) s += std::isfinite(q.ub[i]) ? q.ub[i] : 0.0;
  VectorXd one = VectorXd::Ones(q.W.size()), y(q.W.size());
  q.W.multiply(one, y);
  s += y.sum();
  return s;
}
volatile double g_sink = 0.0;

// C++ timing loop: solves the sequence `repeats` times (reset between repeats, warm starts within).
// With warm_cache, each QP's data is read once just before its timed solve (the controller case:
// the QP was just built); otherwise it comes from memory as it is.
double threadCpuSeconds() {
  timespec ts;
  clock_gettime(CLOCK_THREAD_CPUTIME_ID, &ts);
  return static_cast<double>(ts.tv_sec) + 1e-9 * static_cast<double>(ts.tv_nsec);
}

// QpSolver::reserveFallback for each (n, n_eq, n_ineq) tuple of the list (off the timed solves).
void reserveFallbacks(QpSolver& solver, const nb::list& sizes) {
  for (nb::handle h : sizes) {
    const nb::tuple t = nb::cast<nb::tuple>(h);
    if (t.size() != 3) throw std::invalid_argument("reserve: expected (n, n_eq, n_ineq) tuples");
    solver.reserveFallback(nb::cast<int>(t[0]), nb::cast<int>(t[1]), nb::cast<int>(t[2]));
  }
}

nb::dict benchmarkSequence(const nb::list& qps, std::optional<QpSettings> settings, int repeats, bool warm_cache,
                           bool cpu_time, const nb::list& reserve) {
  if (repeats < 1) throw std::invalid_argument("repeats must be >= 1");
  std::vector<CppQp> qs = convertSequence(qps);
  int n, ne, ni;
  capacityOf(qs, &n, &ne, &ni);
  QpSolver solver(n, ne, ni, settings ? *settings : QpSettings());
  reserveFallbacks(solver, reserve);
  const size_t T = qs.size();
  Eigen::MatrixXd times(repeats, static_cast<Eigen::Index>(T));
  VectorXi status(T), path(T), iters(T), facts(T);
#ifdef LOCOQP_SOLVER_PROFILE
  // developer build (profile.hpp): the phase counters of the last repeat's solves, one row per solve
  Eigen::Matrix<double, Eigen::Dynamic, 32, Eigen::RowMajor> prof(static_cast<Eigen::Index>(T), 32);
#endif
  VectorXd pres(T), dres(T);
  std::vector<VectorXd> zs(T);
  {
    nb::gil_scoped_release release;
    for (int r = 0; r < repeats; ++r) {
      solver.reset();
      for (size_t t = 0; t < T; ++t) {
        const CppQp& q = qs[t];
        if (warm_cache) g_sink = g_sink + touch(q);
#ifdef LOCOQP_SOLVER_PROFILE
        for (int i = 0; i < 32; ++i) locoqp_prof[i] = 0;
#endif
        const double c0 = cpu_time ? threadCpuSeconds() : 0.0;
        const auto t0 = std::chrono::steady_clock::now();
        const QpResult& res = solver.solve(q.W, q.g, q.A, q.b, q.P, q.f, q.lb, q.ub);
        const auto t1 = std::chrono::steady_clock::now();
        times(r, static_cast<Eigen::Index>(t)) =
            cpu_time ? threadCpuSeconds() - c0 : std::chrono::duration<double>(t1 - t0).count();
        if (r == repeats - 1) {
          status[t] = static_cast<int>(res.status);
          path[t] = static_cast<int>(res.path);
          iters[t] = res.iterations;
          facts[t] = res.factorizations;
#ifdef LOCOQP_SOLVER_PROFILE
          for (int i = 0; i < 32; ++i) prof(static_cast<Eigen::Index>(t), i) = static_cast<double>(locoqp_prof[i]);
#endif
          pres[t] = res.primal_residual;
          dres[t] = res.dual_residual;
          zs[t] = res.z();
        }
      }
    }
  }
  nb::dict d;
  d["time_s"] = times;
  d["status"] = status;
  d["path"] = path;
  d["iterations"] = iters;
  d["factorizations"] = facts;
#ifdef LOCOQP_SOLVER_PROFILE
  d["profile"] = prof;
#endif
  d["primal_residual"] = pres;
  d["dual_residual"] = dres;
  nb::list zl;
  for (auto& z : zs) zl.append(nb::cast(z));
  d["z"] = zl;
  return d;
}

// Counts heap allocations made inside solve() over the sequence (solver constructed beforehand);
// -1 where the counter is not available (it needs glibc).
long heapAllocationsInSequence(const nb::list& qps, std::optional<QpSettings> settings, const nb::list& reserve) {
  if (!LOCOQP_COUNT_ALLOCATIONS) return -1;
  std::vector<CppQp> qs = convertSequence(qps);
  int n, ne, ni;
  capacityOf(qs, &n, &ne, &ni);
  QpSolver solver(n, ne, ni, settings ? *settings : QpSettings());
  reserveFallbacks(solver, reserve);
  long total = 0;
  for (const CppQp& q : qs) {
    g_allocations.store(0);
    g_counting.store(true);
    solver.solve(q.W, q.g, q.A, q.b, q.P, q.f, q.lb, q.ub);
    g_counting.store(false);
    total += g_allocations.load();
  }
  return total;
}



// The solver's Schur-complement factor (detail::SchurFactor) through a sequence of updates, as the
// active-set loop makes them: S0 (m0 x m0, symmetric positive definite) factored from scratch, then each op
//   ("append", c, s): a new last row/column with off-diagonal entries c (length m) and diagonal s,
//                     bordered with l = L^-1 c and pivot^2 = s - l'l (as enterRow);
//   ("remove", k):    row/column k deleted (as dropRow);
//   ("update", v):    L L' + v v' (as dropBound);  ("downdate", v): L L' - v v' (as enterBound).
// Returns, per op, (L, ok): the factor (m x m, zero above the diagonal) and whether the op was applied
// (a downdate that would lose definiteness leaves the factor unchanged and returns false).
nb::list schurFactorOps(const Arr& S0_in, const nb::list& ops) {
  MatrixXd S0;
  copyMatrix(S0_in, "S0", S0);
  const int m0 = static_cast<int>(S0.rows());
  if (S0.cols() != m0) throw std::invalid_argument("S0: expected a square matrix");
  int mmax = m0;
  for (nb::handle h : ops) {
    const nb::tuple t = nb::cast<nb::tuple>(h);
    if (t.size() < 2) throw std::invalid_argument("ops: expected (name, argument[, argument]) tuples");
    if (nb::cast<std::string>(t[0]) == "append") ++mmax;
  }
  locoqp::detail::SchurFactor F;
  F.reserve(mmax);
  std::unique_ptr<bool[]> kept(new bool[std::max(m0, 1)]);
  if (F.factorizeRejectingDependent(S0.data(), m0, m0, 1e-14, kept.get()) != m0)
    throw std::invalid_argument("S0: expected a positive definite matrix");
  VectorXd x(std::max(mmax, 1)), scratch(std::max(mmax, 1));
  nb::list out;
  for (nb::handle h : ops) {
    const nb::tuple t = nb::cast<nb::tuple>(h);
    const std::string op = nb::cast<std::string>(t[0]);
    const int m = F.size();
    bool ok = true;
    if (op == "remove") {
      const int k = nb::cast<int>(t[1]);
      if (k < 0 || k >= m) throw std::invalid_argument("remove: expected 0 <= k < m");
      F.remove(k);
    } else {
      VectorXd v;
      copyVector(nb::cast<Arr>(t[1]), "ops vector", v);
      if (v.size() != m) throw std::invalid_argument(op + ": expected a vector of the factor's size m");
      for (int i = 0; i < m; ++i) x[i] = v[i];
      if (op == "append") {
        if (t.size() != 3) throw std::invalid_argument("append: expected (\"append\", c, s)");
        F.forward(x.data());
        double ll = 0.0;
        for (int i = 0; i < m; ++i) ll += x[i] * x[i];
        F.append(x.data(), nb::cast<double>(t[2]) - ll);
      } else if (op == "update") {
        F.update(x.data());
      } else if (op == "downdate") {
        ok = F.downdate(x.data(), 1e-14, scratch.data());
      } else {
        throw std::invalid_argument("ops: unknown op '" + op + "' (expected append, remove, update, downdate)");
      }
    }
    const int mk = F.size();
    MatrixXd L = MatrixXd::Zero(mk, mk);
    for (int j = 0; j < mk; ++j)
      for (int i = j; i < mk; ++i) L(i, j) = F(i, j);
    out.append(nb::make_tuple(nb::cast(L), ok));
  }
  return out;
}
}  // namespace

NB_MODULE(_solver_testing, m) {
  m.doc() = "Test and benchmark hooks of locoqp's QP solver (not used by the package itself)";
  nb::module_::import_("locoqp._solver");  // registers QpSettings and BlockDiagonalHessian
  m.def("benchmark_sequence", &benchmarkSequence, "qps"_a, "settings"_a = nb::none(), "repeats"_a = 1, "warm_cache"_a = true,
        "cpu_time"_a = false, "reserve"_a = nb::list(),
        "Solves a list of (W, g, A, b, P, f, lb, ub) in a C++ loop (warm-started, reset between repeats); "
        "returns per-solve wall times (or, with cpu_time, the thread's CPU time: immune to preemption) and the "
        "last repeat's results. reserve: (n, n_eq, n_ineq) sizes whose fallback is reserved first");
  m.def("heap_allocations_in_sequence", &heapAllocationsInSequence, "qps"_a, "settings"_a = nb::none(),
        "reserve"_a = nb::list(),
        "Number of heap allocations made inside solve() over the sequence (-1 where not available), by a solver "
        "sized to the sequence that first reserves the fallback for each (n, n_eq, n_ineq) in reserve");
  m.def("schur_factor_ops", &schurFactorOps, "S0"_a, "ops"_a,
        "The solver's Schur-complement Cholesky factor through a list of updates: S0 factored, then each "
        "(\"append\", c, s), (\"remove\", k), (\"update\", v) or (\"downdate\", v); returns (L, ok) per op");
}
