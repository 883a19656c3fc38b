"""Recorded QP sequences: one QP per control tick, with its structured Hessian, saved as ``.npz``.

The controller records the QPs it solves with :class:`QpSequence`; ``bench/bench_solvers.py --qps FILE.npz``
replays them through every solver.

File format ``locoqp.qp_sequence/1`` (``numpy.savez_compressed``; T QPs; all arrays float64 unless noted;
matrices are flattened row-major and concatenated over the ticks):

==================  ===========  ===========================================================================
key                 shape/dtype  meaning
==================  ===========  ===========================================================================
``format``          str          ``"locoqp.qp_sequence/1"``
``n``               (T,) int64   variables of each QP
``n_eq``            (T,) int64   equality rows
``n_ineq``          (T,) int64   inequality rows
``t_s``             (T,)         time stamp of each QP (s); NaN if unknown
``g``               (sum n,)     linear cost
``lb``, ``ub``      (sum n,)     bounds (+-inf where absent)
``A``               (sum n_eq*n) equality matrices, ``b`` (sum n_eq,) their right-hand sides
``P``               (sum n_ineq*n) inequality matrices, ``f`` (sum n_ineq,) their right-hand sides (+inf: absent)
``w_num_blocks``    (T,) int64   Hessian blocks of each QP
``w_kind``          (sum B,) int64  0 Dense, 1 Diagonal, 2 LowRankPlusDiagonal
``w_size``          (sum B,) int64  block sizes
``w_rank``          (sum B,) int64  k of low-rank blocks (0 otherwise)
``w_data``          (sum,)       block values in order: Dense: size*size (row-major); Diagonal: size;
                                 LowRankPlusDiagonal: d (size), U (rank*size, row-major), Q (rank*rank)
``meta``            str          JSON with free-form information (robot, scenario, ...)
==================  ===========  ===========================================================================
"""

from __future__ import annotations

import json
from dataclasses import dataclass, field
from pathlib import Path
from typing import Iterator

import numpy as np

from locoqp._solver import BlockDiagonalHessian

FORMAT = "locoqp.qp_sequence/1"
_KIND_CODE = {
    BlockDiagonalHessian.BlockKind.Dense: 0,
    BlockDiagonalHessian.BlockKind.Diagonal: 1,
    BlockDiagonalHessian.BlockKind.LowRankPlusDiagonal: 2,
}


@dataclass
class RecordedQp:
    """One QP: minimize 1/2 z'Wz + g'z s.t. A z = b, P z <= f, lb <= z <= ub."""

    W: BlockDiagonalHessian
    g: np.ndarray
    A: np.ndarray
    b: np.ndarray
    P: np.ndarray
    f: np.ndarray
    lb: np.ndarray
    ub: np.ndarray
    t_s: float = float("nan")

    @property
    def n(self) -> int:
        return int(self.W.size)

    def as_tuple(self):
        """(W, g, A, b, P, f, lb, ub), the argument order of QpSolver.solve and benchmark_sequence."""
        return (self.W, self.g, self.A, self.b, self.P, self.f, self.lb, self.ub)

    def dense_W(self) -> np.ndarray:
        return self.W.to_dense()


def copy_hessian(W: BlockDiagonalHessian) -> BlockDiagonalHessian:
    """A deep copy of W (same structure and values)."""
    out = BlockDiagonalHessian()
    K = BlockDiagonalHessian.BlockKind
    for i in range(W.num_blocks):
        kind, size = W.kind(i), W.block_size(i)
        if kind == K.Dense:
            out.add_dense_block(size)
            out.set_dense(i, W.dense(i))
        elif kind == K.Diagonal:
            out.add_diagonal_block(size)
            out.set_diagonal(i, W.diagonal(i))
        else:
            out.add_low_rank_plus_diagonal_block(size, W.block_rank(i))
            out.set_low_rank(i, W.diagonal(i), W.low_rank_U(i), W.low_rank_Q(i))
    return out


@dataclass
class QpSequence:
    """A list of :class:`RecordedQp` with ``save`` / ``load`` in the ``.npz`` format of this module."""

    qps: list[RecordedQp] = field(default_factory=list)
    meta: dict = field(default_factory=dict)

    def __len__(self) -> int:
        return len(self.qps)

    def __iter__(self) -> Iterator[RecordedQp]:
        return iter(self.qps)

    def __getitem__(self, i) -> RecordedQp:
        return self.qps[i]

    def append(self, W, g, A=None, b=None, P=None, f=None, lb=None, ub=None, t_s: float = float("nan")) -> None:
        """Records one QP (copies everything; W a BlockDiagonalHessian or a dense array)."""
        if not isinstance(W, BlockDiagonalHessian):
            W = BlockDiagonalHessian.from_dense(np.asarray(W, dtype=float))
        else:
            W = copy_hessian(W)
        n = W.size
        g = np.array(g, dtype=float).reshape(n)
        A = np.zeros((0, n)) if A is None else np.array(A, dtype=float).reshape(-1, n)
        b = np.zeros(0) if b is None else np.array(b, dtype=float).reshape(-1)
        P = np.zeros((0, n)) if P is None else np.array(P, dtype=float).reshape(-1, n)
        f = np.zeros(0) if f is None else np.array(f, dtype=float).reshape(-1)
        lb = np.full(n, -np.inf) if lb is None else np.array(lb, dtype=float).reshape(n)
        ub = np.full(n, np.inf) if ub is None else np.array(ub, dtype=float).reshape(n)
        if b.size != A.shape[0]:
            raise ValueError(f"b has {b.size} entries, expected {A.shape[0]} (rows of A)")
        if f.size != P.shape[0]:
            raise ValueError(f"f has {f.size} entries, expected {P.shape[0]} (rows of P)")
        self.qps.append(RecordedQp(W, g, A, b, P, f, lb, ub, float(t_s)))

    # ---- file format ---------------------------------------------------------------------------------
    def save(self, path) -> None:
        """Writes the sequence to ``path`` (.npz, format ``locoqp.qp_sequence/1``)."""
        K = BlockDiagonalHessian.BlockKind
        nb, kinds, sizes, ranks, wdata = [], [], [], [], []
        for q in self.qps:
            W = q.W
            nb.append(W.num_blocks)
            for i in range(W.num_blocks):
                kind = W.kind(i)
                kinds.append(_KIND_CODE[kind])
                sizes.append(W.block_size(i))
                ranks.append(W.block_rank(i))
                if kind == K.Dense:
                    wdata.append(np.asarray(W.dense(i)).ravel())
                elif kind == K.Diagonal:
                    wdata.append(np.asarray(W.diagonal(i)))
                else:
                    wdata += [np.asarray(W.diagonal(i)), np.asarray(W.low_rank_U(i)).ravel(), np.asarray(W.low_rank_Q(i)).ravel()]

        def cat(arrs):
            arrs = [np.asarray(a, dtype=float).ravel() for a in arrs]
            return np.concatenate(arrs) if arrs else np.zeros(0)

        np.savez_compressed(
            path,
            format=np.array(FORMAT),
            n=np.array([q.n for q in self.qps], dtype=np.int64),
            n_eq=np.array([q.A.shape[0] for q in self.qps], dtype=np.int64),
            n_ineq=np.array([q.P.shape[0] for q in self.qps], dtype=np.int64),
            t_s=np.array([q.t_s for q in self.qps], dtype=float),
            g=cat([q.g for q in self.qps]),
            lb=cat([q.lb for q in self.qps]),
            ub=cat([q.ub for q in self.qps]),
            A=cat([q.A for q in self.qps]),
            b=cat([q.b for q in self.qps]),
            P=cat([q.P for q in self.qps]),
            f=cat([q.f for q in self.qps]),
            w_num_blocks=np.array(nb, dtype=np.int64),
            w_kind=np.array(kinds, dtype=np.int64),
            w_size=np.array(sizes, dtype=np.int64),
            w_rank=np.array(ranks, dtype=np.int64),
            w_data=cat(wdata),
            meta=np.array(json.dumps(self.meta)),
        )

    @classmethod
    def load(cls, path) -> "QpSequence":
        """Reads a sequence written by :meth:`save`. Raises ValueError for another format."""
        with np.load(Path(path), allow_pickle=False) as d:
            fmt = str(d["format"]) if "format" in d else "<missing>"
            if fmt != FORMAT:
                raise ValueError(f"{path}: format is {fmt!r}, expected {FORMAT!r}")
            a = {k: d[k] for k in d.files}
        seq = cls(meta=json.loads(str(a["meta"])) if "meta" in a else {})
        og = op = ob = 0  # offsets: variables, Hessian data, Hessian blocks
        oe = oi = 0  # offsets into A / P
        orb = orf = 0  # offsets into b / f
        for t in range(len(a["n"])):
            n, ne, ni = int(a["n"][t]), int(a["n_eq"][t]), int(a["n_ineq"][t])
            W = BlockDiagonalHessian()
            for _ in range(int(a["w_num_blocks"][t])):
                kind, size, rank = int(a["w_kind"][ob]), int(a["w_size"][ob]), int(a["w_rank"][ob])
                ob += 1
                wd = a["w_data"]
                if kind == 0:
                    i = W.add_dense_block(size)
                    W.set_dense(i, wd[op : op + size * size].reshape(size, size))
                    op += size * size
                elif kind == 1:
                    i = W.add_diagonal_block(size)
                    W.set_diagonal(i, wd[op : op + size])
                    op += size
                elif kind == 2:
                    i = W.add_low_rank_plus_diagonal_block(size, rank)
                    dd = wd[op : op + size]
                    U = wd[op + size : op + size + rank * size].reshape(rank, size)
                    Q = wd[op + size + rank * size : op + size + rank * size + rank * rank].reshape(rank, rank)
                    W.set_low_rank(i, dd, U, Q)
                    op += size + rank * size + rank * rank
                else:
                    raise ValueError(f"{path}: unknown Hessian block kind {kind} in QP {t}")
            if W.size != n:
                raise ValueError(f"{path}: QP {t} has Hessian size {W.size}, expected n = {n}")
            q = RecordedQp(
                W,
                a["g"][og : og + n].copy(),
                a["A"][oe : oe + ne * n].reshape(ne, n).copy(),
                a["b"][orb : orb + ne].copy(),
                a["P"][oi : oi + ni * n].reshape(ni, n).copy(),
                a["f"][orf : orf + ni].copy(),
                a["lb"][og : og + n].copy(),
                a["ub"][og : og + n].copy(),
                float(a["t_s"][t]),
            )
            og += n
            orb += ne
            orf += ni
            oe += ne * n
            oi += ni * n
            seq.qps.append(q)
        return seq
