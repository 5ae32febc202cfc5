"""What a second numba thread buys on this machine: three probe kernels on 1 and 2 threads.

    python benchmarks/thread_scaling.py [--repeats 15] [--json benchmarks/results/thread_scaling.json]

The engine's kernels are gather loops over the particles (``prange`` over rows), so the speed-up
a second thread gives them is bounded by what the machine gives such loops. Three probes, each
the same work on one and on two threads, interleaved over ``--repeats`` rounds (minimum and
median kept):

- ``arithmetic``: a multiply-add sweep over a small array that stays in the L1 cache, one row
  per thread (no memory traffic; the bound is the core's arithmetic throughput);
- ``csr_product``: ``y = A x`` for the 2D PPE's pattern (a square lattice, the 12 neighbours
  within 2.1 spacings and the diagonal, 22.5k rows, particles in row order), ``prange`` over
  the rows as in :func:`multiphase_mps.multigrid._matvec`;
- ``neighbour_search``: one build of the engine's cell-list neighbour list
  (:class:`multiphase_mps.neighbors.NeighborList`) on the same lattice, jittered.

A ratio near 2 means two real cores; near 1, one core's resources shared by two threads. Prints
a table and appends one entry (date, commit, machine) to the JSON history.
"""
from __future__ import annotations

import argparse
import os
import platform
import time
from pathlib import Path

import numba
import numpy as np
from numba import njit, prange

from _history import append_history, commit


@njit(fastmath=True, cache=True)
def _multiply_add(a, reps):
    for _ in range(reps):
        for i in range(a.shape[0]):
            a[i] = a[i] * 0.999999 + 1e-7


@njit(parallel=True, cache=True)
def _arithmetic(rows, reps):
    for t in prange(rows.shape[0]):
        _multiply_add(rows[t], reps)


def _lattice(side: int, jitter: float = 0.0, seed: int = 0) -> np.ndarray:
    g = np.arange(side, dtype=float)
    x = np.stack(np.meshgrid(g, g, indexing="ij"), axis=-1).reshape(-1, 2)
    if jitter:
        x += np.random.default_rng(seed).uniform(-jitter, jitter, x.shape)
    return x


def probes():
    """name -> a callable doing the probe's work once."""
    from multiphase_mps.multigrid import _matvec
    from multiphase_mps.neighbors import NeighborList

    rows = np.ones((2, 2048))
    x = _lattice(150)
    nl = NeighborList(2.1)
    nl.build(x)
    n = x.shape[0]
    # the PPE pattern: -w_ij off the diagonal, the row sum on it, columns ascending
    ptr = np.zeros(n + 1, np.int64)
    ptr[1:] = np.cumsum(nl.count + 1)
    idx = np.empty(ptr[-1], np.uint32)
    val = np.empty(ptr[-1])
    for i in range(n):  # set-up only, not timed
        cols = np.append(nl.j[nl.start[i]:nl.start[i + 1]], i)
        vals = np.append(-nl.w[nl.start[i]:nl.start[i + 1]], nl.w[nl.start[i]:nl.start[i + 1]].sum())
        order = np.argsort(cols)
        idx[ptr[i]:ptr[i + 1]] = cols[order]
        val[ptr[i]:ptr[i + 1]] = vals[order]
    src, dst = np.random.default_rng(1).random(n), np.empty(n)
    jittered = _lattice(150, 0.1)
    search = NeighborList(2.1)
    search.build(jittered)
    return {"arithmetic": lambda: _arithmetic(rows, 20000),
            "csr_product": lambda: [_matvec(ptr, idx, val, src, dst, False) for _ in range(20)],
            "neighbour_search": lambda: search.build(jittered)}


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__)
    ap.add_argument("--repeats", type=int, default=15)
    ap.add_argument("--json", default=str(Path(__file__).parent / "results" / "thread_scaling.json"))
    a = ap.parse_args()
    work = probes()
    threads = (1, min(2, numba.config.NUMBA_NUM_THREADS))
    times = {name: {t: [] for t in threads} for name in work}
    for f in work.values():
        f()  # compile
    for _ in range(a.repeats):
        for name, f in work.items():
            for t in threads:
                numba.set_num_threads(t)
                t0 = time.perf_counter()
                f()
                times[name][t].append(time.perf_counter() - t0)
    numba.set_num_threads(max(threads))
    results = {}
    print(f"{'probe':18s} {'1 thread [ms]':>14s} {'2 threads [ms]':>15s} {'speed-up (min)':>15s} "
          f"{'(median)':>9s}")
    for name, by in times.items():
        one, two = by[threads[0]], by[threads[-1]]
        r = {"one_thread_min_ms": 1e3 * min(one), "one_thread_median_ms": 1e3 * float(np.median(one)),
             "two_threads_min_ms": 1e3 * min(two), "two_threads_median_ms": 1e3 * float(np.median(two)),
             "speedup_of_minima": min(one) / min(two),
             "speedup_of_medians": float(np.median(one) / np.median(two))}
        results[name] = r
        print(f"{name:18s} {r['one_thread_min_ms']:14.2f} {r['two_threads_min_ms']:15.2f} "
              f"{r['speedup_of_minima']:15.2f} {r['speedup_of_medians']:9.2f}")
    entry = {"date": time.strftime("%Y-%m-%d %H:%M"), "commit": commit(), "machine": platform.machine(),
             "cpus": os.cpu_count(), "threading_layer": numba.threading_layer(),
             "omp_wait_policy": os.environ.get("OMP_WAIT_POLICY"), "repeats": a.repeats,
             "probes": results}
    append_history(a.json, [entry])
    print(f"wrote {a.json}")


if __name__ == "__main__":
    main()
