"""Synthetic QP sequences shaped like the whole-body QP of Kuindersma, Permenter and Tedrake (ICRA 2014).

Used by the tests and by ``bench/bench_solvers.py`` until the controller records real QPs.

Decision variables ``z = [qdd (nv), beta (n_contacts * n_basis), eta (3 * n_contacts)]``:

- cost: ``W = blkdiag(w_qdd I + U'QU, eps I, w_eta I)`` with ``U = D J_com`` (2 x nv, the paper's W_11),
  ``g`` from tracking a desired acceleration and the ZMP-LQR term;
- equalities: floating-base dynamics ``H_f qdd + C_f = (J' Phi)_f beta`` (6 rows) and contact
  accelerations ``J qdd + Jdot qd = eta`` (3 rows per contact point);
- inequalities: torque limits ``|H_a qdd + C_a - (J' Phi)_a beta| <= tau_max`` (2 rows per actuated joint);
- bounds: ``beta >= 0`` (friction-cone weights), ``|eta| <= eta_max`` (contact slacks).

The "robot" is random but smooth in time: the mass matrix, Jacobians and references drift slowly from
tick to tick, and the contact set switches (double support -> single support -> ...), which changes
the problem size. Every QP is feasible by construction (a known point satisfies all constraints).
"""

from __future__ import annotations

import numpy as np

from locoqp._solver import BlockDiagonalHessian
from locoqp.solver.qp_sequence import QpSequence


def _friction_basis(mu: float, n_basis: int) -> np.ndarray:
    """3 x n_basis edges of the linearized friction cone (unit vectors), contact normal +z."""
    angles = 2 * np.pi * np.arange(n_basis) / n_basis
    E = np.stack([mu * np.cos(angles), mu * np.sin(angles), np.ones(n_basis)])
    return E / np.linalg.norm(E, axis=0)


def controller_like_sequence(
    num_ticks: int = 200,
    seed: int = 0,
    nv: int = 34,
    n_actuated: int = 28,
    points_per_foot: int = 4,
    n_basis: int = 4,
    eps_beta: float = 1e-8,
    switch_every: int = 100,
    variation: float = 1.0,
    mu: float = 0.7,
    torque_margin: float = 3.0,
) -> QpSequence:
    """Slowly varying, controller-shaped QPs with contact switches every ``switch_every`` ticks.

    With both feet in contact (4 points each, 4 friction edges): n = 34 + 32 + 24 = 90 variables,
    30 equalities, 56 torque-limit rows, 32 + 24 bounded variables. ``variation`` scales the drift
    per tick (1.0: a 1 kHz controller on a walking robot; larger: faster changes). ``torque_margin``
    sets how far the torque limits are from a feasible torque (smaller: more active limits).
    """
    rng = np.random.default_rng(seed)
    n_points = 2 * points_per_foot
    # Fixed "robot": base matrices plus slow sinusoidal drift directions.
    Mr = rng.standard_normal((nv, nv)) / np.sqrt(nv)
    H0 = Mr @ Mr.T + np.diag(np.linspace(0.5, 8.0, nv))
    H0[:6, :6] += 50.0 * np.eye(6)  # heavy floating base
    H1 = rng.standard_normal((nv, nv)) * 0.05
    H1 = H1 + H1.T
    J0 = rng.standard_normal((3 * n_points, nv)) * 0.5
    J0[:, :6] += np.tile(np.eye(3, 6), (n_points, 1))  # contact points move with the base
    J1 = rng.standard_normal((3 * n_points, nv)) * 0.02
    Jcom0 = rng.standard_normal((2, nv)) * 0.3
    Jcom0[:, :2] += np.eye(2)
    Jcom1 = rng.standard_normal((2, nv)) * 0.01
    E = _friction_basis(mu, n_basis)
    qdd_ref0 = rng.standard_normal(nv) * 0.5
    qdd_ref1 = rng.standard_normal(nv) * 0.5
    beta_base = 0.5 + rng.random(n_points * n_basis)  # per contact point and friction edge
    beta_phase = rng.random(n_points * n_basis) * 2 * np.pi
    tau_scale = 1.0 + 3.0 * rng.random(n_actuated)
    w_qdd, w_eta, eta_max = 1e-2, 1e2, 0.5
    Qzmp = np.diag([8.0, 8.0])

    seq = QpSequence(meta={"generator": "locoqp.solver.synthetic.controller_like_sequence", "seed": seed,
                           "num_ticks": num_ticks, "eps_beta": eps_beta})
    modes = ["double", "left", "double", "right"]
    for t in range(num_ticks):
        mode = modes[(t // switch_every) % len(modes)] if switch_every > 0 else "double"
        if mode == "double":
            pts = list(range(n_points))
        elif mode == "left":
            pts = list(range(points_per_foot))
        else:
            pts = list(range(points_per_foot, n_points))
        s = variation * t * 1e-3  # "seconds" of drift
        c1, c2 = np.sin(2 * np.pi * 0.5 * s), np.cos(2 * np.pi * 0.3 * s)
        H = H0 + c1 * H1
        Jall = J0 + c2 * J1
        rows = np.concatenate([np.arange(3 * p, 3 * p + 3) for p in pts])
        J = Jall[rows]
        nc = len(pts)
        nb, ne = nc * n_basis, 3 * nc
        n = nv + nb + ne
        Phi = np.kron(np.eye(nc), E)  # 3nc x nb
        JtPhi = J.T @ Phi  # nv x nb
        Jcom = Jcom0 + c1 * Jcom1
        D = -1.0 / 9.81 * np.eye(2)
        U = D @ Jcom  # 2 x nv

        # A known feasible point: beta0 > 0 carries the weight, qdd0 consistent, eta0 = J qdd0 + Jdot qd
        bidx = np.concatenate([np.arange(n_basis * p, n_basis * p + n_basis) for p in pts])
        beta0 = (beta_base[bidx] + 0.2 * np.sin(2 * np.pi * 0.7 * s + beta_phase[bidx])) * (60.0 / nb)
        qdd0 = qdd_ref0 * 0.3 * c2
        jdqd = 0.1 * np.sin(np.arange(ne) + 3 * s)
        eta0 = np.clip(J @ qdd0 + jdqd, -0.4 * eta_max, 0.4 * eta_max)
        jdqd = eta0 - J @ qdd0
        C = H @ qdd0 - JtPhi @ beta0  # so that H qdd0 + C = J'Phi beta0 ... (C = J'Phi beta0 - H qdd0 with sign below)
        C = -C
        # equalities
        A = np.zeros((6 + ne, n))
        b = np.zeros(6 + ne)
        A[:6, :nv] = H[:6]
        A[:6, nv : nv + nb] = -JtPhi[:6]
        b[:6] = -C[:6]
        A[6:, :nv] = J
        A[6:, nv + nb :] = -np.eye(ne)
        b[6:] = -jdqd
        # torque limits: tau = H_a qdd + C_a - (J'Phi)_a beta
        Ha, Ca, Ga = H[6:], C[6:], JtPhi[6:]
        tau0 = Ha @ qdd0 + Ca - Ga @ beta0
        tau_max = np.abs(tau0) + torque_margin * tau_scale + 0.5 * np.abs(np.sin(np.arange(n_actuated) * 0.7 + s))
        P = np.zeros((2 * n_actuated, n))
        f = np.zeros(2 * n_actuated)
        P[:n_actuated, :nv], P[:n_actuated, nv : nv + nb] = Ha, -Ga
        f[:n_actuated] = tau_max - Ca
        P[n_actuated:, :nv], P[n_actuated:, nv : nv + nb] = -Ha, Ga
        f[n_actuated:] = tau_max + Ca
        # bounds
        lb = np.concatenate([np.full(nv, -np.inf), np.zeros(nb), np.full(ne, -eta_max)])
        ub = np.concatenate([np.full(nv, np.inf), np.full(nb, np.inf), np.full(ne, eta_max)])
        # cost: w_qdd |qdd - qdd_ref|^2 + |Q^1/2 (U qdd - y_ref)|^2 + eps |beta|^2 + w_eta |eta|^2 (halved)
        qdd_ref = qdd_ref0 + c1 * qdd_ref1
        y_ref = np.array([0.05 * np.sin(2 * np.pi * 0.4 * s), 0.02 * c2])
        W = BlockDiagonalHessian()
        W.add_low_rank_plus_diagonal_block(nv, 2)
        W.add_diagonal_block(nb)
        W.add_diagonal_block(ne)
        W.set_low_rank(0, np.full(nv, w_qdd), U, Qzmp)
        W.set_diagonal(1, np.full(nb, eps_beta))
        W.set_diagonal(2, np.full(ne, w_eta))
        g = np.concatenate([-w_qdd * qdd_ref - U.T @ Qzmp @ y_ref, np.zeros(nb), np.zeros(ne)])
        seq.append(W, g, A, b, P, f, lb, ub, t_s=t * 1e-3)
    return seq


def random_qp(n: int, n_eq: int, n_ineq: int, rng: np.random.Generator, bounds: bool = True, cond: float = 1e2):
    """A random strictly convex, feasible QP (W, g, A, b, P, f, lb, ub) with a dense W."""
    Q, _ = np.linalg.qr(rng.standard_normal((n, n)))
    eig = np.logspace(0, np.log10(cond), n)
    W = (Q * eig) @ Q.T
    W = 0.5 * (W + W.T)
    g = rng.standard_normal(n) * 3
    z0 = rng.standard_normal(n) * 0.3
    A = rng.standard_normal((n_eq, n))
    b = A @ z0
    P = rng.standard_normal((n_ineq, n))
    f = P @ z0 + rng.random(n_ineq) * 0.5
    if bounds:
        lb = z0 - rng.random(n) * 0.5
        ub = z0 + rng.random(n) * 0.5
        # some absent sides
        lb[rng.random(n) < 0.2] = -np.inf
        ub[rng.random(n) < 0.2] = np.inf
    else:
        lb = ub = None
    return W, g, A, b, P, f, lb, ub
