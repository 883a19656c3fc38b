"""Adapters that run other QP solvers on locoqp's problem form, for ``locoqp.solver.benchmark``.

Every adapter has ``prepare(qp)`` (converts the problem into the solver's input format; not timed) and
``solve(data)`` (the solver's own API calls: setup / update / solve; timed), returning z or None.
Warm starts: each adapter keeps the solver object between ticks where the API allows (DAQP's workspace
keeps its working set, ProxQP warm-starts from the previous result, OSQP from its previous iterate,
qpOASES hot-starts inside casadi). quadprog, PIQP, Clarabel, HiGHS and Gurobi are set up per tick
(interior-point methods gain little from a warm start; quadprog has none; HiGHS and Gurobi are given
a fresh model). Tolerances are tightened to about 1e-9 where the solver has them.
"""

from __future__ import annotations

import contextlib
import os
import sys
from dataclasses import dataclass

import numpy as np

BIG = 1e20  # "infinity" for solvers that want finite bounds
TIME_LIMIT_S = 0.2  # per solve, where the solver has a time limit (a solve hitting it is a failure)


@dataclass
class Qp:
    """One QP as dense numpy arrays (+-inf where absent)."""

    W: np.ndarray
    g: np.ndarray
    A: np.ndarray
    b: np.ndarray
    P: np.ndarray
    f: np.ndarray
    lb: np.ndarray
    ub: np.ndarray

    @property
    def n(self):
        return self.W.shape[0]

    def shape_key(self):
        return (self.n, self.A.shape[0], self.P.shape[0])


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


class Peer:
    name = "?"
    warm = False  # warm-started between ticks

    def available(self) -> bool:
        return True

    def reset(self):
        pass

    def prepare(self, qp: Qp):
        return qp

    def solve(self, data):
        raise NotImplementedError


class Daqp(Peer):
    name, warm = "DAQP", True

    def __init__(self):
        self.model, self.key = None, None

    def available(self):
        import daqp  # noqa: F401

        return True

    def reset(self):
        self.model, self.key = None, None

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
        if self.model is None or key != self.key:
            self.model = daqp.Model()
            self.model.settings = {"primal_tol": 1e-9}
            self.model.setup(H, f, A, bu, bl, sense)
            self.key = key
        else:
            self.model.update(H=H, f=f, A=A, bupper=bu, blower=bl)
        x, fval, flag, info = self.model.solve()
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


class ProxQp(Peer):
    name, warm = "ProxQP", True
    # eps_abs (eps_rel 0). 1e-8: the loosest setting that passes the 1e-6 KKT check on every sequence.
    # 1e-7 passes on the recorded Talos QPs but, warm-started tick after tick, fails 351 of the 1000
    # generated slowly varying QPs; sweep on 500 QPs (not consecutive, so warm starts help less): 1e-7 fails
    # 3, 3e-8 fails 1, 1e-8 none (worst 3.4e-8). At 1e-9 it needs thousands of iterations on the
    # recorded QPs (their beta block is weighted 1e-8): 64 ms median vs 6.4 ms.
    tol = 1e-8

    def __init__(self):
        self.qp, self.key = None, None

    def reset(self):
        self.qp, self.key = None, None

    def prepare(self, qp):
        nin = len(qp.f)
        return (
            qp.W.copy(), qp.g.copy(), qp.A.copy(), qp.b.copy(), qp.P.copy(), np.full(nin, -BIG),
            np.minimum(qp.f, BIG), np.maximum(qp.lb, -BIG), np.minimum(qp.ub, BIG), qp.shape_key(),
        )

    def solve(self, d):
        import proxsuite

        H, g, A, b, C, l, u, lb, ub, key = d
        if self.qp is None or key != self.key:
            n, neq, nin = key
            self.qp = proxsuite.proxqp.dense.QP(n, neq, nin, True)
            s = self.qp.settings
            s.eps_abs, s.eps_rel, s.verbose = self.tol, 0.0, False
            s.initial_guess = proxsuite.proxqp.InitialGuess.WARM_START_WITH_PREVIOUS_RESULT
            self.qp.init(H, g, A, b, C, l, u, lb, ub)
            self.key = key
        else:
            self.qp.update(H, g, A, b, C, l, u, lb, ub)
        self.qp.solve()
        ok = self.qp.results.info.status == proxsuite.proxqp.QPSolverOutput.PROXQP_SOLVED
        return np.array(self.qp.results.x, copy=True) if ok else None


class Osqp(Peer):
    name, warm = "OSQP", True
    # eps_abs = eps_rel (with polishing). 1e-8: the loosest setting that passes the benchmark's 1e-6 KKT
    # check on every sequence. Sweep on 500 QPs (every 10th recorded Talos QP and generated tick): 1e-5
    # fails 9-67% of them, 1e-6 and 1e-7 pass there, but warm-started tick after tick 1e-7 failed 402 of
    # the 3000 recorded QPs (primal residuals just above 1e-6); at 1e-9 OSQP runs into the time limit
    # on 73-87% of the generated QPs (its failures in earlier runs were this).
    tol = 1e-8

    def __init__(self):
        self.s, self.pattern = None, None

    def reset(self):
        self.s, self.pattern = None, None

    def prepare(self, qp):
        import scipy.sparse as sp

        n = qp.n
        Pm = sp.csc_matrix(np.triu(qp.W))
        Am = sp.csc_matrix(np.vstack([qp.A, qp.P, np.eye(n)]))
        l = np.concatenate([qp.b, np.full(len(qp.f), -np.inf), qp.lb])
        u = np.concatenate([qp.b, qp.f, qp.ub])
        pattern = (Pm.shape, Am.shape, Pm.indices.tobytes(), Pm.indptr.tobytes(), Am.indices.tobytes(), Am.indptr.tobytes())
        return (Pm, qp.g.copy(), Am, l, u, pattern)

    def solve(self, d):
        import osqp

        Pm, q, Am, l, u, pattern = d
        if self.s is None or pattern != self.pattern:
            self.s = osqp.OSQP()
            self.s.setup(Pm, q, Am, l, u, eps_abs=self.tol, eps_rel=self.tol, polishing=True, verbose=False, max_iter=200000,
                         warm_starting=True, time_limit=TIME_LIMIT_S)
            self.pattern = pattern
        else:
            self.s.update(q=q, l=l, u=u, Px=Pm.data, Ax=Am.data)
        r = self.s.solve()
        ok = r.info.status_val == 1  # solved
        return np.array(r.x, copy=True) if ok else None


class Piqp(Peer):
    name = "PIQP"
    # eps_abs (eps_rel = tol / 10). Same sweep: PIQP misses the 1e-6 check at every setting on the
    # recorded QPs (41/300 at 1e-5 ... 16/300 at 1e-9, 9/300 at 1e-10: it stops without reporting
    # solved), so its failures are not a tolerance artefact; 1e-10 has the fewest (0 on the generated).
    tol = 1e-10

    def prepare(self, qp):
        F = np.asfortranarray
        return (F(qp.W), qp.g.copy(), F(qp.A), qp.b.copy(), F(qp.P), np.full(len(qp.f), -np.inf), qp.f.copy(),
                qp.lb.copy(), qp.ub.copy())

    def solve(self, d):
        import piqp

        s = piqp.DenseSolver()
        s.settings.eps_abs, s.settings.eps_rel, s.settings.verbose = self.tol, 0.1 * self.tol, False
        P, c, A, b, G, hl, hu, xl, xu = d
        s.setup(P, c, A if len(b) else None, b if len(b) else None, G if len(hu) else None, hl if len(hu) else None,
                hu if len(hu) else None, xl, xu)
        status = s.solve()
        return np.array(s.result.x, copy=True) if status == piqp.PIQP_SOLVED else None


class Clarabel(Peer):
    name = "Clarabel"
    # tol_gap_abs = tol_gap_rel = tol_feas. Same sweep: 1e-8 fails 5-42 QPs per set, 1e-9 passes all
    # recorded QPs but 1 + 3 generated ones (worst 3.6e-6), 1e-10 all but one generated QP (1.3e-6).
    tol = 1e-10

    def prepare(self, qp):
        import scipy.sparse as sp

        n = qp.n
        fin = np.isfinite(qp.f)
        kl, ku = np.isfinite(qp.lb), np.isfinite(qp.ub)
        Am = sp.csc_matrix(np.vstack([qp.A, qp.P[fin], -np.eye(n)[kl], np.eye(n)[ku]]))
        bb = np.concatenate([qp.b, qp.f[fin], -qp.lb[kl], qp.ub[ku]])
        return (sp.csc_matrix(np.triu(qp.W)), qp.g.copy(), Am, bb, len(qp.b), Am.shape[0] - len(qp.b))

    def solve(self, d):
        import clarabel

        Pm, q, Am, bb, neq, nnn = d
        st = clarabel.DefaultSettings()
        st.verbose = False
        st.tol_gap_abs = st.tol_gap_rel = st.tol_feas = self.tol
        st.time_limit = TIME_LIMIT_S
        cones = [clarabel.ZeroConeT(neq), clarabel.NonnegativeConeT(nnn)] if neq else [clarabel.NonnegativeConeT(nnn)]
        sol = clarabel.DefaultSolver(Pm, q, Am, bb, cones, st).solve()
        ok = str(sol.status) in ("Solved", "SolverStatus.Solved")
        return np.array(sol.x, copy=True) if ok else None


class QpOases(Peer):
    name, warm = "qpOASES", True

    def __init__(self):
        self.S, self.key = None, None

    def reset(self):
        self.S, self.key = None, None

    def prepare(self, qp):
        C = np.vstack([qp.A, qp.P])
        lba = np.concatenate([qp.b, np.full(len(qp.f), -np.inf)])
        uba = np.concatenate([qp.b, qp.f])
        return (qp.W.copy(), qp.g.copy(), C, lba, uba, qp.lb.copy(), qp.ub.copy(), qp.shape_key())

    def solve(self, d):
        import casadi as ca

        H, g, C, lba, uba, lbx, ubx, key = d
        if self.S is None or key != self.key:
            n, neq, nin = key
            with _quiet():
                self.S = ca.conic("S", "qpoases", {"h": ca.Sparsity.dense(n, n), "a": ca.Sparsity.dense(neq + nin, n)},
                                  {"printLevel": "none", "error_on_fail": False, "sparse": False})
            self.key = key
        r = self.S(h=H, g=g, a=C, lba=lba, uba=uba, lbx=lbx, ubx=ubx)
        ok = self.S.stats()["success"]
        return np.asarray(r["x"]).ravel() if ok else None


class Highs(Peer):
    name = "HiGHS"

    def prepare(self, qp):
        import scipy.sparse as sp

        C = sp.csc_matrix(np.vstack([qp.A, qp.P]))
        H = sp.csc_matrix(np.tril(qp.W))
        rl = np.concatenate([qp.b, np.full(len(qp.f), -np.inf)])
        ru = np.concatenate([qp.b, qp.f])
        return (qp.n, qp.g.copy(), qp.lb.copy(), qp.ub.copy(), C, rl, ru, H)

    def solve(self, d):
        import highspy

        n, c, lb, ub, C, rl, ru, H = d
        h = highspy.Highs()
        h.setOptionValue("output_flag", False)
        h.setOptionValue("primal_feasibility_tolerance", 1e-9)
        h.setOptionValue("dual_feasibility_tolerance", 1e-9)
        h.setOptionValue("time_limit", TIME_LIMIT_S)  # its QP solver stalls on some ticks
        model = highspy.HighsModel()
        lp = model.lp_
        lp.num_col_, lp.num_row_ = n, C.shape[0]
        lp.col_cost_, lp.col_lower_, lp.col_upper_ = c, lb, ub
        lp.row_lower_, lp.row_upper_ = rl, ru
        lp.a_matrix_.format_ = highspy.MatrixFormat.kColwise
        lp.a_matrix_.start_, lp.a_matrix_.index_, lp.a_matrix_.value_ = C.indptr, C.indices, C.data
        hs = model.hessian_
        hs.dim_ = n
        hs.format_ = highspy.HessianFormat.kTriangular
        hs.start_, hs.index_, hs.value_ = H.indptr, H.indices, H.data
        h.passModel(model)
        h.run()
        if h.getModelStatus() != highspy.HighsModelStatus.kOptimal:
            return None
        return np.array(h.getSolution().col_value, copy=True)


class Gurobi(Peer):
    name = "Gurobi"

    def __init__(self):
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
                qp.ub.copy())

    def solve(self, d):
        import gurobipy as gp

        Q, c, A, b, P, f, lb, ub = d
        m = gp.Model(env=self.env)
        m.Params.OptimalityTol = 1e-9
        m.Params.FeasibilityTol = 1e-9
        m.Params.BarConvTol = 1e-12
        m.Params.TimeLimit = TIME_LIMIT_S
        x = m.addMVar(len(c), lb=lb, ub=ub)
        m.setMObjective(Q, c, 0.0, sense=gp.GRB.MINIMIZE)
        if len(b):
            m.addMConstr(A, x, "=", b)
        if len(f):
            m.addMConstr(P, x, "<", f)
        m.optimize()
        ok = m.Status == gp.GRB.OPTIMAL
        z = np.array(x.X, copy=True) if ok else None
        m.dispose()
        return z


ALL_PEERS = [Daqp, Quadprog, ProxQp, Osqp, Piqp, Clarabel, QpOases, Highs, Gurobi]
