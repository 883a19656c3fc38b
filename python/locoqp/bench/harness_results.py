"""Reader of the C++ harness's LQPRES01 output (format in bench/cpp/harness.cpp)."""

from __future__ import annotations

import struct

import numpy as np


def read_results(path, sizes) -> dict:
    """{solver name: dict(times_s (repeats, T), reported_ok (T,), z [T arrays or None])}; sizes: n of
    each tick (from the sequence the harness ran)."""
    data = open(path, "rb").read()
    if data[:8] != b"LQPRES01":
        raise ValueError(f"{path}: not an LQPRES01 file")
    T, R, S = struct.unpack_from("<3q", data, 8)
    if len(sizes) < T:
        raise ValueError(f"{path}: {T} ticks, but the sequence has {len(sizes)}")
    off, out = 32, {}
    total_n = int(np.sum(sizes[:T]))
    bounds = np.concatenate([[0], np.cumsum(sizes[:T])])
    for _ in range(S):
        (ln,) = struct.unpack_from("<i", data, off)
        name = data[off + 4 : off + 4 + ln].decode()
        off += 4 + ln
        times = np.frombuffer(data, "<f8", R * T, off).reshape(R, T)
        off += 8 * R * T
        ok = np.frombuffer(data, "i1", T, off).astype(bool)
        off += T
        zflat = np.frombuffer(data, "<f8", total_n, off)
        off += 8 * total_n
        zs = [None if not ok[t] else zflat[bounds[t] : bounds[t + 1]].copy() for t in range(T)]
        out[name] = dict(times_s=times.copy(), reported_ok=ok, z=zs)
    return out
