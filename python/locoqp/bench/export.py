"""Recorded QP sequences for the C++ benchmark harness (bench/cpp): a window subset and a flat binary file.

Binary format ``LQPSEQ01`` (little-endian; read by ``bench/cpp/qp_sequence_file.hpp``)::

    char[8]  magic "LQPSEQ01"
    int64    T                         number of QPs
    T times:
      int32  n, n_eq, n_ineq, n_blocks
      n_blocks times: int32 kind (0 Dense, 1 Diagonal, 2 LowRankPlusDiagonal), size, rank
      float64 block data, in block order: Dense size*size (row-major); Diagonal size;
              LowRankPlusDiagonal d (size), U (rank*size, row-major), Q (rank*rank)
      float64 g[n], A[n_eq*n] (row-major), b[n_eq], P[n_ineq*n] (row-major), f[n_ineq], lb[n], ub[n]

Infinite entries (absent rows and bounds) are stored as IEEE infinities.
"""

from __future__ import annotations

import struct

import numpy as np

from locoqp._solver import BlockDiagonalHessian
from locoqp.solver.qp_sequence import QpSequence

MAGIC = b"LQPSEQ01"
_KIND = {BlockDiagonalHessian.BlockKind.Dense: 0, BlockDiagonalHessian.BlockKind.Diagonal: 1,
         BlockDiagonalHessian.BlockKind.LowRankPlusDiagonal: 2}


def window_subset(seq: QpSequence, per_run: int = 1000) -> QpSequence:
    """The middle ``per_run`` consecutive ticks of each run listed in ``seq.meta["runs"]`` (the whole
    sequence as one run if none are listed): consecutive ticks keep the warm starts meaningful, one
    window per run keeps every kind of motion (pushes, walking with contact switches, stairs)."""
    runs = seq.meta.get("runs") or [{"scenario": "all", "first_tick": 0, "ticks": len(seq)}]
    out = QpSequence(meta={k: v for k, v in seq.meta.items() if k not in ("solutions", "paths", "runs")})
    out.meta["windows"], out.meta["runs"] = [], []  # windows: in seq's ticks; runs: in the subset's
    for r in runs:
        count = min(per_run, r["ticks"])
        first = r["first_tick"] + (r["ticks"] - count) // 2
        out.meta["windows"].append({"scenario": r["scenario"], "first_tick": first, "ticks": count})
        out.meta["runs"].append({"scenario": r["scenario"], "first_tick": len(out), "ticks": count})
        out.qps.extend(seq.qps[first : first + count])
    return out


def _block_data(W: BlockDiagonalHessian, i: int) -> list:
    kind = W.kind(i)
    if kind == BlockDiagonalHessian.BlockKind.Dense:
        return [np.asarray(W.dense(i)).ravel()]
    if kind == BlockDiagonalHessian.BlockKind.Diagonal:
        return [np.asarray(W.diagonal(i))]
    return [np.asarray(W.diagonal(i)), np.asarray(W.low_rank_U(i)).ravel(), np.asarray(W.low_rank_Q(i)).ravel()]


def write_binary(seq: QpSequence, path) -> None:
    """Writes ``seq`` in the ``LQPSEQ01`` format of this module."""
    with open(path, "wb") as fh:
        fh.write(MAGIC + struct.pack("<q", len(seq)))
        for q in seq:
            W = q.W
            fh.write(struct.pack("<4i", q.n, q.A.shape[0], q.P.shape[0], W.num_blocks))
            for i in range(W.num_blocks):
                fh.write(struct.pack("<3i", _KIND[W.kind(i)], W.block_size(i), W.block_rank(i)))
            parts = [a for i in range(W.num_blocks) for a in _block_data(W, i)]
            parts += [q.g, q.A, q.b, q.P, q.f, q.lb, q.ub]
            fh.write(np.concatenate([np.asarray(a, dtype="<f8").ravel() for a in parts]).tobytes())
