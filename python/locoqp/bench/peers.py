"""Adapters that run other QP solvers (through their Python APIs) on locoqp's problem form, for
:mod:`locoqp.bench.solvers`.

Every adapter has ``prepare(qp)`` (converts the problem into the solver's input format; not timed) and
``solve(data)`` (the solver's own API calls: setup / update / solve; timed), returning z or None (the
solver reported a failure). Each adapter keeps its solver object from tick to tick and passes the new
tick's data through the solver's update API where it has one (DAQP, ProxQP, OSQP, PIQP, Clarabel, HiGHS,
Gurobi); it sets the solver up again only when the problem's shape (or, for sparse solvers, the matrices'
sparsity pattern) changes. The matrices are given to sparse solvers with a fixed pattern per shape (W's
block structure, A and P's rows stored whole with explicit zeros), so that an entry that happens to be
exactly zero does not force a new setup (it did on 2367 of the 3000 recorded Talos ticks).
Warm starts: DAQP keeps its working set, ProxQP starts from its previous result, OSQP from its previous
iterate, HiGHS and Gurobi keep their model; PIQP and Clarabel (interior point) and quadprog (no API for
it) start cold. qpOASES runs through casadi, which sets up its QProblem on every call; the hot-started
qpOASES is in the C++ harness (bench/cpp).
Tolerances (``tol``): what ``bench/tune_tolerances.py`` (which regenerates them) chose on 60 recorded
ticks: the loosest value that passes the 1e-6 KKT rule of :mod:`locoqp.bench.kkt` (DAQP 1e-5, Gurobi
1e-5), or, where none passed, the one with the fewest failures (ProxQP 1e-9: 38 of 60; 1e-8 fails all 60
and tighter ones take over 100 ms a tick). For OSQP, PIQP, Clarabel and HiGHS the sweep on the loaded
machine stopped at its first candidate (median over its 20 ms cap); their values are the earlier ones.
"""

from __future__ import annotations

import contextlib
import os
import sys

import numpy as np
import scipy.sparse as sp

from locoqp.bench.kkt import Qp

BIG = 1e20  # "infinity" for solvers that want finite bounds
TIME_LIMIT_S = 1.0  # per solve, where the solver has one and would otherwise stall (a solve cut by it is a failure)

__all__ = ["ALL_PEERS", "Peer", "Qp"]


@contextlib.contextmanager
def _quiet():
    """Silences C-level stdout (licence banners)."""
    sys.stdout.flush()
    fd = os.dup(1)
    with open(os.devnull, "w") as dn:
        os.dup2(dn.fileno(), 1)
        try:
            yield
        finally:
            sys.stdout.flush()
            os.dup2(fd, 1)
            os.close(fd)


def _csc(M: np.ndarray, mask: np.ndarray):
    """M as a scipy CSC matrix with exactly the entries of ``mask`` stored (zeros included)."""
    rows, cols = np.nonzero(mask.T)[::-1]  # column-major order
    indptr = np.concatenate([[0], np.cumsum(mask.sum(axis=0))]).astype(np.int64)
    return sp.csc_matrix((M[rows, cols], rows, indptr), shape=M.shape)


def _patterns(qp: Qp):
    """Fixed masks for this QP: upper triangle of W's nonzeros (its block structure), and [A; P] whole."""
    return np.triu(qp.W != 0), np.ones((qp.A.shape[0] + qp.P.shape[0], qp.n), bool)


class Peer:
    name = "?"
    warm = False  # warm-started between ticks
    tol = None
    time_limit_s = TIME_LIMIT_S  # where the solver takes one

    def available(self) -> bool:
        return True

    def reset(self):
        pass

    def prepare(self, qp: Qp):
        return qp

    def solve(self, data):
        raise NotImplementedError


class _Persistent(Peer):
    """A solver object kept while the problem's key (shape and pattern) stays the same."""

    def __init__(self):
        self.obj, self.key = None, None

    def reset(self):
        self.obj, self.key = None, None

    def _fresh(self, key) -> bool:
        """True when a new solver object must be set up for this key."""
        if self.obj is None or key != self.key:
            self.key = key
            return True
        return False


class Daqp(_Persistent):
    name, warm, tol = "DAQP", True, 1e-5  # primal_tol

    def available(self):
        import daqp  # noqa: F401

        return True

    def prepare(self, qp):
        n = qp.n
        A = np.ascontiguousarray(np.vstack([qp.A, qp.P]))
        bu = np.concatenate([np.minimum(qp.ub, 1e30), qp.b, np.minimum(qp.f, 1e30)])
        bl = np.concatenate([np.maximum(qp.lb, -1e30), qp.b, np.full(len(qp.f), -1e30)])
        sense = np.concatenate([np.zeros(n, np.int32), np.full(len(qp.b), 5, np.int32), np.zeros(len(qp.f), np.int32)])
        return (np.ascontiguousarray(qp.W), qp.g.copy(), A, bu, bl, sense, qp.shape_key())

    def solve(self, d):
        import daqp

        H, f, A, bu, bl, sense, key = d
        if self._fresh(key):
            self.obj = daqp.Model()
            self.obj.settings = {"primal_tol": self.tol}
            self.obj.setup(H, f, A, bu, bl, sense)
        else:
            self.obj.update(H=H, f=f, A=A, bupper=bu, blower=bl)
        x, fval, flag, info = self.obj.solve()
        return np.array(x, copy=True) if flag == 1 else None


class Quadprog(Peer):
    name = "quadprog"

    def prepare(self, qp):
        n = qp.n
        fin = np.isfinite(qp.f)
        kl, ku = np.isfinite(qp.lb), np.isfinite(qp.ub)
        C = np.hstack([qp.A.T, -qp.P[fin].T, np.eye(n)[:, kl], -np.eye(n)[:, ku]])
        bb = np.concatenate([qp.b, -qp.f[fin], qp.lb[kl], -qp.ub[ku]])
        return (np.ascontiguousarray(qp.W), -qp.g, np.ascontiguousarray(C), bb, len(qp.b))

    def solve(self, d):
        import quadprog

        try:
            return quadprog.solve_qp(*d)[0]
        except ValueError:
            return None


class ProxQp(_Persistent):
    name, warm, tol = "ProxQP", True, 1e-9  # eps_abs, eps_rel 0

    def prepare(self, qp):
        nin = len(qp.f)
        return (
            qp.W.copy(), qp.g.copy(), qp.A.copy(), qp.b.copy(), qp.P.copy(), np.full(nin, -BIG),
            np.minimum(qp.f, BIG), np.maximum(qp.lb, -BIG), np.minimum(qp.ub, BIG), qp.shape_key(),
        )

    def solve(self, d):
        import proxsuite

        H, g, A, b, C, l, u, lb, ub, key = d
        if self._fresh(key):
            n, neq, nin = key
            self.obj = proxsuite.proxqp.dense.QP(n, neq, nin, True)
            s = self.obj.settings
            s.eps_abs, s.eps_rel, s.verbose = self.tol, 0.0, False
            s.initial_guess = proxsuite.proxqp.InitialGuess.WARM_START_WITH_PREVIOUS_RESULT
            self.obj.init(H, g, A, b, C, l, u, lb, ub)
        else:
            self.obj.update(H, g, A, b, C, l, u, lb, ub)
        self.obj.solve()
        ok = self.obj.results.info.status == proxsuite.proxqp.QPSolverOutput.PROXQP_SOLVED
        return np.array(self.obj.results.x, copy=True) if ok else None


class Osqp(_Persistent):
    """OSQP with eps_abs = eps_rel = tol and polishing, and no time limit. With a time limit (the earlier
    benchmark's 0.2 s) a tick's point depends on the machine's load: a solve cut by the limit ends at
    another iterate, and since every tick warm-starts from the previous one, every later point changes.
    bench/osqp_repeatability.py measured it: two identical runs of 300 recorded ticks differ on 99-100 of
    them with the limit, on none without (with the default or a fixed rho interval). That, not the
    tolerance, made its failure count swing between runs (402 in one, 0 in another)."""

    name, warm, tol = "OSQP", True, 1e-7
    rho_interval = None  # OSQP's default (0: automatic)
    time_limit_s = None  # no limit

    def prepare(self, qp):
        n = qp.n
        wmask, cmask = _patterns(qp)
        Am = np.vstack([qp.A, qp.P, np.eye(n)])
        amask = np.vstack([cmask, np.eye(n, dtype=bool)])
        l = np.concatenate([qp.b, np.full(len(qp.f), -np.inf), qp.lb])
        u = np.concatenate([qp.b, qp.f, qp.ub])
        return (_csc(qp.W, wmask), qp.g.copy(), _csc(Am, amask), l, u, (qp.shape_key(), wmask.tobytes()))

    def solve(self, d):
        import osqp

        Pm, q, Am, l, u, key = d
        if self._fresh(key):
            self.obj = osqp.OSQP()
            opt = {} if self.time_limit_s is None else {"time_limit": self.time_limit_s}
            if self.rho_interval is not None:
                opt["adaptive_rho_interval"] = self.rho_interval
            self.obj.setup(Pm, q, Am, l, u, eps_abs=self.tol, eps_rel=self.tol, polishing=True, verbose=False,
                           max_iter=200000, warm_starting=True, **opt)
        else:
            self.obj.update(q=q, l=l, u=u, Px=Pm.data, Ax=Am.data)
        r = self.obj.solve()
        return np.array(r.x, copy=True) if r.info.status_val == 1 else None


class Piqp(_Persistent):
    name, tol = "PIQP", 1e-10  # eps_abs; eps_rel = tol / 10

    def prepare(self, qp):
        F = np.asfortranarray
        return (F(qp.W), qp.g.copy(), F(qp.A), qp.b.copy(), F(qp.P), np.full(len(qp.f), -np.inf), qp.f.copy(),
                qp.lb.copy(), qp.ub.copy(), qp.shape_key())

    def solve(self, d):
        import piqp

        P, c, A, b, G, hl, hu, xl, xu, key = d
        parts = (A if len(b) else None, b if len(b) else None, G if len(hu) else None, hl if len(hu) else None,
                 hu if len(hu) else None)
        if self._fresh(key):
            self.obj = piqp.DenseSolver()
            s = self.obj.settings
            s.eps_abs, s.eps_rel, s.verbose = self.tol, 0.1 * self.tol, False
            self.obj.setup(P, c, *parts, xl, xu)
        else:
            self.obj.update(P, c, *parts, xl, xu)
        status = self.obj.solve()
        return np.array(self.obj.result.x, copy=True) if status == piqp.PIQP_SOLVED else None


class Clarabel(_Persistent):
    name, tol = "Clarabel", 1e-10  # tol_gap_abs = tol_gap_rel = tol_feas

    def prepare(self, qp):
        n = qp.n
        fin = np.isfinite(qp.f)
        kl, ku = np.isfinite(qp.lb), np.isfinite(qp.ub)
        I = np.eye(n)
        wmask, _ = _patterns(qp)
        Am = np.vstack([qp.A, qp.P[fin], -I[kl], I[ku]])
        amask = np.vstack([np.ones((len(qp.b) + fin.sum(), n), bool), I[kl] != 0, I[ku] != 0])
        bb = np.concatenate([qp.b, qp.f[fin], -qp.lb[kl], qp.ub[ku]])
        key = (qp.shape_key(), wmask.tobytes(), fin.tobytes(), kl.tobytes(), ku.tobytes())
        return (_csc(qp.W, wmask), qp.g.copy(), _csc(Am, amask), bb, len(qp.b), Am.shape[0] - len(qp.b), key)

    def solve(self, d):
        import clarabel

        Pm, q, Am, bb, neq, nnn, key = d
        if self._fresh(key):
            st = clarabel.DefaultSettings()
            st.verbose, st.presolve_enable = False, False  # presolve would forbid data updates
            st.tol_gap_abs = st.tol_gap_rel = st.tol_feas = self.tol
            st.time_limit = self.time_limit_s
            cones = ([clarabel.ZeroConeT(neq)] if neq else []) + [clarabel.NonnegativeConeT(nnn)]
            self.obj = clarabel.DefaultSolver(Pm, q, Am, bb, cones, st)
        else:
            self.obj.update(P=Pm.data, q=q, A=Am.data, b=bb)
        sol = self.obj.solve()
        ok = str(sol.status) in ("Solved", "SolverStatus.Solved")
        return np.array(sol.x, copy=True) if ok else None


class QpOases(_Persistent):
    name = "qpOASES (casadi)"

    def prepare(self, qp):
        C = np.vstack([qp.A, qp.P])
        lba = np.concatenate([qp.b, np.full(len(qp.f), -np.inf)])
        uba = np.concatenate([qp.b, qp.f])
        return (qp.W.copy(), qp.g.copy(), C, lba, uba, qp.lb.copy(), qp.ub.copy(), qp.shape_key())

    def solve(self, d):
        import casadi as ca

        H, g, C, lba, uba, lbx, ubx, key = d
        if self._fresh(key):
            n, neq, nin = key
            with _quiet():
                self.obj = ca.conic("S", "qpoases", {"h": ca.Sparsity.dense(n, n), "a": ca.Sparsity.dense(neq + nin, n)},
                                    {"printLevel": "none", "error_on_fail": False, "sparse": False})
        r = self.obj(h=H, g=g, a=C, lba=lba, uba=uba, lbx=lbx, ubx=ubx)
        return np.asarray(r["x"]).ravel() if self.obj.stats()["success"] else None


class Highs(_Persistent):
    """One Highs object per shape: per tick the costs, column bounds and Hessian are changed in place
    (changeColsCost, changeColsBounds, passHessian) and the rows replaced (deleteRows, addRows)."""

    name, warm, tol = "HiGHS", True, 1e-9  # primal and dual feasibility tolerances

    def prepare(self, qp):
        C = sp.csr_matrix(np.vstack([qp.A, qp.P]))
        H = _csc(np.tril(qp.W), np.tril(qp.W != 0))
        rl = np.concatenate([qp.b, np.full(len(qp.f), -np.inf)])
        ru = np.concatenate([qp.b, qp.f])
        return (qp.n, qp.g.copy(), qp.lb.copy(), qp.ub.copy(), C, rl, ru, H, qp.shape_key())

    def solve(self, d):
        import highspy

        n, c, lb, ub, C, rl, ru, H, key = d
        hess = highspy.HighsHessian()
        hess.dim_, hess.format_ = n, highspy.HessianFormat.kTriangular
        hess.start_, hess.index_, hess.value_ = H.indptr, H.indices, H.data
        m = C.shape[0]
        if self._fresh(key):
            h = self.obj = highspy.Highs()
            h.setOptionValue("output_flag", False)
            h.setOptionValue("primal_feasibility_tolerance", self.tol)
            h.setOptionValue("dual_feasibility_tolerance", self.tol)
            h.setOptionValue("time_limit", self.time_limit_s)  # its QP solver stalls on some ticks
            model = highspy.HighsModel()
            lp = model.lp_
            lp.num_col_, lp.num_row_ = n, m
            lp.col_cost_, lp.col_lower_, lp.col_upper_ = c, lb, ub
            lp.row_lower_, lp.row_upper_ = rl, ru
            lp.a_matrix_.format_ = highspy.MatrixFormat.kRowwise
            lp.a_matrix_.start_, lp.a_matrix_.index_, lp.a_matrix_.value_ = C.indptr, C.indices, C.data
            model.hessian_ = hess
            h.passModel(model)
        else:
            h = self.obj
            idx = np.arange(n, dtype=np.int32)
            h.changeColsCost(n, idx, c)
            h.changeColsBounds(n, idx, lb, ub)
            h.passHessian(hess)
            h.deleteRows(m, np.arange(m, dtype=np.int32))
            h.addRows(m, rl, ru, C.nnz, C.indptr[:-1].astype(np.int32), C.indices.astype(np.int32), C.data)
        h.run()
        if h.getModelStatus() != highspy.HighsModelStatus.kOptimal:
            return None
        return np.array(h.getSolution().col_value, copy=True)


class Gurobi(_Persistent):
    """One model per shape: per tick the bounds are set on the variables, the objective replaced
    (setMObjective) and the constraint block replaced (remove, addMConstr)."""

    name, warm, tol = "Gurobi", True, 1e-5  # OptimalityTol = FeasibilityTol (BarConvTol 1e-12)

    def __init__(self):
        super().__init__()
        self.env = None

    def available(self):
        import gurobipy as gp

        with _quiet():
            self.env = gp.Env(empty=True)
            self.env.setParam("OutputFlag", 0)
            self.env.start()
        return True

    def prepare(self, qp):
        fin = np.isfinite(qp.f)
        return (0.5 * qp.W, qp.g.copy(), qp.A.copy(), qp.b.copy(), qp.P[fin].copy(), qp.f[fin].copy(), qp.lb.copy(),
                qp.ub.copy(), (qp.shape_key(), fin.tobytes()))

    def solve(self, d):
        import gurobipy as gp

        Q, c, A, b, P, f, lb, ub, key = d
        if self._fresh(key):
            if self.obj is not None:
                self.obj[0].dispose()
            m = gp.Model(env=self.env)
            m.Params.OptimalityTol = m.Params.FeasibilityTol = self.tol
            m.Params.BarConvTol = 1e-12
            m.Params.TimeLimit = self.time_limit_s
            x = m.addMVar(len(c), lb=lb, ub=ub)
            self.obj = [m, x, [], []]
        m, x, cons, _ = self.obj
        x.lb, x.ub = lb, ub
        m.setMObjective(Q, c, 0.0, sense=gp.GRB.MINIMIZE)
        for con in cons:
            m.remove(con)
        cons.clear()
        if len(b):
            cons.append(m.addMConstr(A, x, "=", b))
        if len(f):
            cons.append(m.addMConstr(P, x, "<", f))
        m.optimize()
        return np.array(x.X, copy=True) if m.Status == gp.GRB.OPTIMAL else None


ALL_PEERS = [Daqp, Quadprog, ProxQp, Osqp, Piqp, Clarabel, QpOases, Highs, Gurobi]
