// Python bindings of the QP solver: locoqp._solver (wrapped by python/locoqp/solver/__init__.py).
// The test hooks (allocation counter, C++ timing loop) are in cpp/testing/solver_testing_module.cpp.

#include <nanobind/nanobind.h>
#include <nanobind/eigen/dense.h>
#include <nanobind/ndarray.h>
#include <nanobind/stl/optional.h>
#include <nanobind/stl/string.h>
#include <nanobind/stl/vector.h>

#include <cstdio>
#include <cmath>
#include <memory>
#include <optional>
#include <stdexcept>
#include <string>
#include <vector>

#include "locoqp/solver/block_diagonal_hessian.hpp"
#include "locoqp/solver/qp_solver.hpp"
#include "numpy_convert.hpp"

namespace nb = nanobind;
namespace bindings = locoqp::bindings;
using namespace nb::literals;
using locoqp::BlockDiagonalHessian;
using locoqp::QpPath;
using locoqp::QpResult;
using locoqp::QpSettings;
using locoqp::QpSolver;
using locoqp::QpStatus;
using Eigen::MatrixXd;
using Eigen::VectorXd;
using Eigen::VectorXi;


namespace {

std::string fmt(double v) {
  char buf[32];
  std::snprintf(buf, sizeof(buf), "%.3g", v);
  return buf;
}

using bindings::Arr;
using bindings::copyMatrix;
using bindings::copyVector;


struct PyActiveSet {
  VectorXi ineq, lower, upper;
};

struct PyResult {
  VectorXd z, y_eq, y_ineq, y_bound;
  PyActiveSet active_set;
  QpStatus status = QpStatus::InvalidInput;
  QpPath path = QpPath::None;
  int iterations = 0, factorizations = 0;
  double primal_residual = 0, dual_residual = 0, complementarity = 0, objective = 0, solve_time_s = 0;
  std::string message;
};

PyResult toPy(const QpResult& r) {
  PyResult p;
  p.z = r.z();
  p.y_eq = r.yEq();
  p.y_ineq = r.yIneq();
  p.y_bound = r.yBound();
  int na = 0, nl = 0, nu = 0;
  for (int i = 0; i < r.nIneq(); ++i) na += r.ineqActive(i);
  for (int j = 0; j < r.n(); ++j) {
    nl += r.boundState(j) < 0;
    nu += r.boundState(j) > 0;
  }
  p.active_set.ineq.resize(na);
  p.active_set.lower.resize(nl);
  p.active_set.upper.resize(nu);
  na = nl = nu = 0;
  for (int i = 0; i < r.nIneq(); ++i)
    if (r.ineqActive(i)) p.active_set.ineq[na++] = i;
  for (int j = 0; j < r.n(); ++j) {
    if (r.boundState(j) < 0) p.active_set.lower[nl++] = j;
    if (r.boundState(j) > 0) p.active_set.upper[nu++] = j;
  }
  p.status = r.status;
  p.path = r.path;
  p.iterations = r.iterations;
  p.factorizations = r.factorizations;
  p.primal_residual = r.primal_residual;
  p.dual_residual = r.dual_residual;
  p.complementarity = r.complementarity;
  p.objective = r.objective;
  p.solve_time_s = r.solve_time_s;
  p.message = r.message;
  return p;
}

// ---- the Python-facing solver: grows its capacity, converts arrays --------------------------------
class PySolver {
 public:
  explicit PySolver(std::optional<QpSettings> s) : settings_(s ? *s : QpSettings()) {}

  void reserve(int n, int neq, int nin) {
    if (core_ && n <= core_->maxVariables() && neq <= core_->maxEqualities() && nin <= core_->maxInequalities()) return;
    int cn = n, ce = neq, ci = nin;
    if (core_) {
      cn = std::max(cn, core_->maxVariables());
      ce = std::max(ce, core_->maxEqualities());
      ci = std::max(ci, core_->maxInequalities());
    }
    core_ = std::make_unique<QpSolver>(cn, ce, ci, settings_);
  }

  const BlockDiagonalHessian& hessian(nb::handle W) {
    BlockDiagonalHessian* h = nullptr;
    if (nb::try_cast<BlockDiagonalHessian*>(W, h) && h) return *h;
    Arr a;
    if (!nb::try_cast<Arr>(W, a))
      throw std::invalid_argument("W must be a 2-D float array or a BlockDiagonalHessian");
    copyMatrix(a, "W", wbuf_);
    dense_W_ = BlockDiagonalHessian::fromDense(wbuf_);
    return dense_W_;
  }

  // W, g, A, b, lb, ub into the buffers (the parts both kinds of rows share); returns W.
  const BlockDiagonalHessian& copyCommon(nb::handle W, const Arr& g, const std::optional<Arr>& A, const std::optional<Arr>& b,
                                         const std::optional<Arr>& lb, const std::optional<Arr>& ub) {
    const BlockDiagonalHessian& Wh = hessian(W);
    const Eigen::Index n = Wh.size();
    if (n == 0) throw std::invalid_argument("W has no variables (n = 0): a QP needs at least one");
    copyVector(g, "g", g_);
    if (A.has_value() != b.has_value()) throw std::invalid_argument(A ? "b is required when A is given" : "A is required when b is given");
    if (A) {
      copyMatrix(*A, "A", A_);
      copyVector(*b, "b", b_);
    } else {
      A_.resize(0, n);
      b_.resize(0);
    }
    if (lb) copyVector(*lb, "lb", lb_);
    else lb_.resize(0);
    if (ub) copyVector(*ub, "ub", ub_);
    else ub_.resize(0);
    if (A_.rows() > 0 && A_.cols() != n) throw std::invalid_argument("A has " + std::to_string(A_.cols()) + " columns, expected n = " + std::to_string(n));
    return Wh;
  }

  PyResult solve(nb::handle W, const Arr& g, std::optional<Arr> A, std::optional<Arr> b, std::optional<Arr> P,
                 std::optional<Arr> f, std::optional<Arr> lb, std::optional<Arr> ub) {
    if (P.has_value() != f.has_value()) throw std::invalid_argument(P ? "f is required when P is given" : "P is required when f is given");
    const BlockDiagonalHessian& Wh = copyCommon(W, g, A, b, lb, ub);
    const Eigen::Index n = Wh.size();
    if (P) {
      copyMatrix(*P, "P", P_);
      copyVector(*f, "f", f_);
    } else {
      P_.resize(0, n);
      f_.resize(0);
    }
    if (P_.rows() > 0 && P_.cols() != n) throw std::invalid_argument("P has " + std::to_string(P_.cols()) + " columns, expected n = " + std::to_string(n));
    reserve(static_cast<int>(n), static_cast<int>(A_.rows()), static_cast<int>(P_.rows()));
    return toPy(core_->solve(Wh, g_, A_, b_, P_, f_, lb_, ub_));
  }

  // Two-sided rows lo <= C z <= hi (QpSolver::solveTwoSided); C may have fewer columns than n.
  PyResult solveTwoSided(nb::handle W, const Arr& g, std::optional<Arr> A, std::optional<Arr> b, const Arr& C, const Arr& lo,
                         const Arr& hi, std::optional<Arr> lb, std::optional<Arr> ub) {
    const BlockDiagonalHessian& Wh = copyCommon(W, g, A, b, lb, ub);
    copyMatrix(C, "C", P_);
    copyVector(lo, "lo", lo_);
    copyVector(hi, "hi", f_);
    reserve(static_cast<int>(Wh.size()), static_cast<int>(A_.rows()), 2 * static_cast<int>(P_.rows()));
    return toPy(core_->solveTwoSided(Wh, g_, A_, b_, P_, lo_, f_, lb_, ub_));
  }

  void reset() {
    if (core_) core_->reset();
  }
  const QpSettings& settings() const { return settings_; }
  void setSettings(const QpSettings& s) {
    if (core_) core_->setSettings(s);
    settings_ = s;
  }

 private:
  QpSettings settings_;
  std::unique_ptr<QpSolver> core_;
  BlockDiagonalHessian dense_W_;
  MatrixXd wbuf_, A_, P_;
  VectorXd g_, b_, f_, lo_, lb_, ub_;
};

}  // namespace

NB_MODULE(_solver, m) {
  m.doc() = "locoqp's warm-started active-set QP solver (C++ core)";

  nb::enum_<QpStatus>(m, "QpStatus", "Outcome of a solve")
      .value("Optimal", QpStatus::Optimal, "KKT conditions hold within the tolerances (scaled)")
      .value("Infeasible", QpStatus::Infeasible, "the constraints have no common point")
      .value("IterationLimit", QpStatus::IterationLimit, "iteration limit reached, fallback off or unsuccessful")
      .value("NumericalFailure", QpStatus::NumericalFailure, "factorization broke down or the final KKT check failed")
      .value("InvalidInput", QpStatus::InvalidInput, "bad shapes or values (a ValueError was raised)")
      .value("TimeLimit", QpStatus::TimeLimit, "the time budget (QpSettings.time_limit_s) ran out");
  nb::enum_<QpPath>(m, "QpPath", "Which computation produced the point")
      .value("NotSolved", QpPath::None, "no solve happened (invalid input)")
      .value("WarmStart", QpPath::WarmStart, "the previous active set was optimal after one KKT solve")
      .value("ActiveSet", QpPath::ActiveSet, "active-set iterations")
      .value("Fallback", QpPath::Fallback, "ProxQP");
  nb::enum_<locoqp::QpMethod>(m, "QpMethod", "Algorithm after a rejected warm start")
      .value("ActiveSet", locoqp::QpMethod::ActiveSet, "dual active-set method (Goldfarb-Idnani family), default")
      .value("PaperLoop", locoqp::QpMethod::PaperLoop, "the paper's add-all / drop-all loop (comparison only)");

  nb::class_<QpSettings>(m, "QpSettings", "Solver settings (see qp_solver.hpp for the meaning of each)")
      .def("__init__", [](QpSettings* s, nb::kwargs kw) {
        QpSettings v;
        for (auto [k, val] : kw) {
          const std::string key = nb::cast<std::string>(k);
          if (key == "max_iterations") v.max_iterations = nb::cast<int>(val);
          else if (key == "primal_tolerance") v.primal_tolerance = nb::cast<double>(val);
          else if (key == "dual_tolerance") v.dual_tolerance = nb::cast<double>(val);
          else if (key == "dependency_tolerance") v.dependency_tolerance = nb::cast<double>(val);
          else if (key == "use_fallback") v.use_fallback = nb::cast<bool>(val);
          else if (key == "fallback_tolerance") v.fallback_tolerance = nb::cast<double>(val);
          else if (key == "fallback_max_iterations") v.fallback_max_iterations = nb::cast<int>(val);
          else if (key == "bulk_changes") v.bulk_changes = nb::cast<int>(val);
          else if (key == "primal_iterations") v.primal_iterations = nb::cast<int>(val);
          else if (key == "metric_pricing") v.metric_pricing = nb::cast<bool>(val);
          else if (key == "method") v.method = nb::cast<locoqp::QpMethod>(val);
          else if (key == "warm_start") v.warm_start = nb::cast<bool>(val);
          else if (key == "measure_time") v.measure_time = nb::cast<bool>(val);
          else if (key == "time_limit_s") v.time_limit_s = nb::cast<double>(val);
          else if (key == "force_fallback") v.force_fallback = nb::cast<bool>(val);
          else if (key == "fallback_acceptance_tolerance") v.fallback_acceptance_tolerance = nb::cast<double>(val);
          else if (key == "fallback_quick_iterations") v.fallback_quick_iterations = nb::cast<int>(val);
          else if (key == "warm_start_recall") v.warm_start_recall = nb::cast<int>(val);
          else throw std::invalid_argument("QpSettings has no field '" + key + "'");
        }
        new (s) QpSettings(v);
      }, "Keyword arguments: any of the fields (e.g. QpSettings(max_iterations=100, method=QpMethod.PaperLoop))")
      .def_rw("max_iterations", &QpSettings::max_iterations)
      .def_rw("primal_tolerance", &QpSettings::primal_tolerance)
      .def_rw("dual_tolerance", &QpSettings::dual_tolerance)
      .def_rw("dependency_tolerance", &QpSettings::dependency_tolerance)
      .def_rw("use_fallback", &QpSettings::use_fallback)
      .def_rw("fallback_tolerance", &QpSettings::fallback_tolerance)
      .def_rw("fallback_max_iterations", &QpSettings::fallback_max_iterations)
      .def_rw("method", &QpSettings::method)
      .def_rw("warm_start", &QpSettings::warm_start)
      .def_rw("bulk_changes", &QpSettings::bulk_changes)
      .def_rw("primal_iterations", &QpSettings::primal_iterations)
      .def_rw("metric_pricing", &QpSettings::metric_pricing)
      .def_rw("measure_time", &QpSettings::measure_time)
      .def_rw("time_limit_s", &QpSettings::time_limit_s)
      .def_rw("force_fallback", &QpSettings::force_fallback)
      .def_rw("fallback_acceptance_tolerance", &QpSettings::fallback_acceptance_tolerance)
      .def_rw("fallback_quick_iterations", &QpSettings::fallback_quick_iterations)
      .def_rw("warm_start_recall", &QpSettings::warm_start_recall)
      .def("__repr__", [](const QpSettings& s) {
        return "QpSettings(max_iterations=" + std::to_string(s.max_iterations) + ", primal_tolerance=" +
               fmt(s.primal_tolerance) + ", dual_tolerance=" + fmt(s.dual_tolerance) +
               ", method=" + locoqp::toString(s.method) + ", warm_start=" + (s.warm_start ? "True" : "False") +
               ", use_fallback=" + (s.use_fallback ? "True" : "False") + ")";
      });

  using Kind = BlockDiagonalHessian::BlockKind;
  nb::class_<BlockDiagonalHessian> H(m, "BlockDiagonalHessian",
                                     "Block-diagonal SPD Hessian: blocks Dense, Diagonal or diag(d) + U'QU (see the C++ header)");
  nb::enum_<Kind>(H, "BlockKind")
      .value("Dense", Kind::Dense)
      .value("Diagonal", Kind::Diagonal)
      .value("LowRankPlusDiagonal", Kind::LowRankPlusDiagonal);
  H.def(nb::init<>())
      .def("add_dense_block", &BlockDiagonalHessian::addDenseBlock, "size"_a)
      .def("add_diagonal_block", &BlockDiagonalHessian::addDiagonalBlock, "size"_a)
      .def("add_low_rank_plus_diagonal_block", &BlockDiagonalHessian::addLowRankPlusDiagonalBlock, "size"_a, "rank"_a)
      .def("clear", &BlockDiagonalHessian::clear)
      .def_prop_ro("size", &BlockDiagonalHessian::size)
      .def_prop_ro("num_blocks", &BlockDiagonalHessian::numBlocks)
      .def("kind", &BlockDiagonalHessian::kind, "block"_a)
      .def("block_size", &BlockDiagonalHessian::blockSize, "block"_a)
      .def("block_offset", &BlockDiagonalHessian::blockOffset, "block"_a)
      .def("block_rank", &BlockDiagonalHessian::blockRank, "block"_a)
      .def("set_dense", [](BlockDiagonalHessian& h, int i, const Arr& M) {
        MatrixXd tmp;
        copyMatrix(M, "M", tmp);
        h.setDense(i, tmp);
      }, "block"_a, "M"_a)
      .def("set_diagonal", [](BlockDiagonalHessian& h, int i, const Arr& d) {
        VectorXd tmp;
        copyVector(d, "d", tmp);
        h.setDiagonal(i, tmp);
      }, "block"_a, "d"_a)
      .def("set_low_rank", [](BlockDiagonalHessian& h, int i, const Arr& d, const Arr& U, const Arr& Q) {
        VectorXd dd;
        MatrixXd UU, QQ;
        copyVector(d, "d", dd);
        copyMatrix(U, "U", UU);
        copyMatrix(Q, "Q", QQ);
        h.setLowRank(i, dd, UU, QQ);
      }, "block"_a, "d"_a, "U"_a, "Q"_a)
      .def("dense", [](const BlockDiagonalHessian& h, int i) { return MatrixXd(h.dense(i)); }, "block"_a)
      .def("diagonal", [](const BlockDiagonalHessian& h, int i) { return VectorXd(h.diagonal(i)); }, "block"_a)
      .def("low_rank_U", [](const BlockDiagonalHessian& h, int i) { return MatrixXd(h.lowRankU(i)); }, "block"_a)
      .def("low_rank_Q", [](const BlockDiagonalHessian& h, int i) { return MatrixXd(h.lowRankQ(i)); }, "block"_a)
      .def_static("from_dense", [](const Arr& W) {
        MatrixXd tmp;
        copyMatrix(W, "W", tmp);
        return BlockDiagonalHessian::fromDense(tmp);
      }, "W"_a, "Detects the block-diagonal structure of a dense symmetric W")
      .def("to_dense", [](const BlockDiagonalHessian& h) { return h.toDense(); })
      .def("multiply", [](const BlockDiagonalHessian& h, const Arr& x) {
        VectorXd xx, y(h.size());
        copyVector(x, "x", xx);
        h.multiply(xx, y);
        return y;
      }, "x"_a)
      .def("validate", &BlockDiagonalHessian::validate)
      .def("__copy__", [](const BlockDiagonalHessian& h) { return BlockDiagonalHessian(h); })
      .def("__deepcopy__", [](const BlockDiagonalHessian& h, nb::handle) { return BlockDiagonalHessian(h); }, "memo"_a);

  nb::class_<PyActiveSet>(m, "ActiveSet", "Final working set: inequality rows, variables at lower / upper bounds")
      .def_ro("ineq", &PyActiveSet::ineq)
      .def_ro("lower", &PyActiveSet::lower)
      .def_ro("upper", &PyActiveSet::upper)
      .def("__repr__", [](const PyActiveSet& a) {
        return "ActiveSet(ineq=" + std::to_string(a.ineq.size()) + " rows, lower=" + std::to_string(a.lower.size()) +
               ", upper=" + std::to_string(a.upper.size()) + ")";
      });

  nb::class_<PyResult>(m, "QpResult",
                       "Result of QpSolver.solve. Sign convention: W z + g + A'y_eq + P'y_ineq + y_bound = 0, "
                       "y_ineq >= 0, y_bound > 0 at an upper bound, < 0 at a lower bound.")
      .def_ro("z", &PyResult::z)
      .def_ro("y_eq", &PyResult::y_eq)
      .def_ro("y_ineq", &PyResult::y_ineq)
      .def_ro("y_bound", &PyResult::y_bound)
      .def_ro("active_set", &PyResult::active_set)
      .def_ro("status", &PyResult::status)
      .def_ro("path", &PyResult::path)
      .def_ro("iterations", &PyResult::iterations)
      .def_ro("factorizations", &PyResult::factorizations)
      .def_ro("primal_residual", &PyResult::primal_residual)
      .def_ro("dual_residual", &PyResult::dual_residual)
      .def_ro("complementarity", &PyResult::complementarity)
      .def_ro("objective", &PyResult::objective)
      .def_ro("solve_time_s", &PyResult::solve_time_s)
      .def_ro("message", &PyResult::message)
      .def("__repr__", [](const PyResult& r) {
        return std::string("QpResult(status=") + locoqp::toString(r.status) + ", path=" + locoqp::toString(r.path) +
               ", iterations=" + std::to_string(r.iterations) + ", primal_residual=" + fmt(r.primal_residual) +
               ", dual_residual=" + fmt(r.dual_residual) + ")";
      });

  nb::class_<PySolver>(m, "QpSolverCore", "C++ solver with a capacity that grows with the problems it sees")
      .def(nb::init<std::optional<QpSettings>>(), "settings"_a = nb::none())
      .def("solve", &PySolver::solve, "W"_a, "g"_a, "A"_a = nb::none(), "b"_a = nb::none(), "P"_a = nb::none(),
           "f"_a = nb::none(), "lb"_a = nb::none(), "ub"_a = nb::none())
      .def("solve_two_sided", &PySolver::solveTwoSided, "W"_a, "g"_a, "A"_a = nb::none(), "b"_a = nb::none(), "C"_a,
           "lo"_a, "hi"_a, "lb"_a = nb::none(), "ub"_a = nb::none())
      .def("reset", &PySolver::reset)
      .def("reserve", &PySolver::reserve, "n"_a, "n_eq"_a, "n_ineq"_a)
      .def_prop_rw("settings", &PySolver::settings, &PySolver::setSettings);
}
