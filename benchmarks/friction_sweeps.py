"""The friction sweeps in one sequential block and in parallel blocks, on a problem of a real scene.

    python benchmarks/friction_sweeps.py [--scenario cargo_dump] [--time 0.6] [--set NAME=VALUE ...]
        [--blocks 2] [--repeats 10] [--note TEXT]
        [--json benchmarks/results/friction_sweeps/friction_sweeps.json]

Runs the scene to ``--time`` (the default cargo dump at 0.6 s: the stream is falling onto the
pile and the sweeps hit their cap of 100 on most steps) and keeps the last step's friction
problem: the pairs in the engine's order, their normals, budgets and warm-started impulses, and
the velocities before the sweeps. It then times ``granular_kernels.friction_sweeps`` on that
problem, interleaved, best of ``--repeats``:

- ``engine order, one block``: the engine's default (granular ``friction_blocks = 1``);
- ``block order, one block``: the pairs ordered by ``granular_kernels.friction_blocks`` into
  ``--blocks`` blocks of grains that share no pair, then the interface pairs, swept as one list;
- ``blocks, 1 thread`` and ``blocks, 2 threads``: the same order with the blocks swept in
  parallel (``friction_blocks = --blocks``).

The last three are the same Gauss-Seidel sweeps in the same order, so the script checks that they
end in the same velocities and impulses bit for bit (exit 1 if not); the first is another order,
so its end state differs wherever the sweeps stop at their cap. Prints a table, appends a record
(machine, pair count, interface share, sweeps, times, ratios) to the JSON history.
"""
from __future__ import annotations

import argparse
import os
import platform
import sys
import time
from pathlib import Path

import numba
import numpy as np

from _history import append_history, commit

HERE = Path(__file__).resolve().parent


def capture(scenario: str, end_time: float, sets: dict) -> tuple:
    """Run ``scenario`` to ``end_time`` and return the arguments of its last friction solve
    (copies, taken before the sweeps changed them)."""
    from mps_materials import granular_kernels as gk
    from multiphase_mps.run import simulate

    box = {}
    sweeps, pairs = gk.friction_sweeps, gk.friction_pairs

    def keep(*args):
        box["args"] = tuple(a.copy() if isinstance(a, np.ndarray) else a for a in args)
        return sweeps(*args)

    def keep_grains(dest, *args):
        box["grains"] = dest.copy()  # the engine's grains, as friction_blocks gets them
        return pairs(dest, *args)

    gk.friction_sweeps, gk.friction_pairs = keep, keep_grains
    try:
        res = simulate(scenario, {**sets, "end_time": str(end_time)}, out=None, progress=False,
                       log=lambda *a, **k: None)
    finally:
        gk.friction_sweeps, gk.friction_pairs = sweeps, pairs
    if res.status != "completed":
        raise SystemExit(f"{scenario} did not complete: {res.diagnostic}")
    if "args" not in box:
        raise SystemExit(f"{scenario} has no friction term (no granular material)")
    return box["args"], box["grains"]


def blocked(args: tuple, grains: np.ndarray, nblocks: int) -> tuple:
    """The captured problem with its pairs ordered into ``nblocks`` blocks
    (``granular_kernels.friction_blocks``), their arrays permuted to match, and the bounds."""
    from mps_materials import granular_kernels as gk

    pi, pj, npairs, v, rho, kind, normal, budget, lam, max_sweeps, tol, _ = args
    bi, bj = pi.copy(), pj.copy()
    bounds = gk.friction_blocks(bi, bj, npairs, kind, grains, nblocks)
    # where each blocked pair was in the engine's order (the pairs are unique)
    key = pi[:npairs].astype(np.int64) * len(kind) + pj[:npairs]
    sorter = np.argsort(key)
    perm = sorter[np.searchsorted(key, bi[:npairs].astype(np.int64) * len(kind) + bj[:npairs],
                                  sorter=sorter)]
    return (bi, bj, npairs, v, rho, kind, normal[perm], budget[perm], lam[perm], max_sweeps, tol,
            bounds)


def time_cases(args: tuple, grains: np.ndarray, nblocks: int, repeats: int) -> dict:
    """Best wall time [ms] of each case, interleaved, with its sweeps and whether it ends in the
    same state as the blocked order swept sequentially."""
    from mps_materials import granular_kernels as gk

    blk = blocked(args, grains, nblocks)
    threads = min(2, numba.get_num_threads())
    cases = {"engine order, one block": (args, None, 1),
             "block order, one block": (blk, None, 1),
             "blocks, 1 thread": (blk, blk[11], 1),
             f"blocks, {threads} threads": (blk, blk[11], threads)}
    out = {name: {"best_ms": np.inf} for name in cases}
    saved = numba.get_num_threads()
    try:
        for r in range(repeats + 1):  # the first round compiles and warms the caches
            for name, (problem, bounds, nthreads) in cases.items():
                pi, pj, npairs, v, rho, kind, normal, budget, lam, max_sweeps, tol, _ = problem
                numba.set_num_threads(nthreads)
                u, impulse = v.copy(), lam.copy()
                t = time.perf_counter()
                used = gk.friction_sweeps(pi, pj, npairs, u, rho, kind, normal, budget, impulse,
                                          max_sweeps, tol, bounds)
                t = time.perf_counter() - t
                rec = out[name]
                if r:
                    rec["best_ms"] = min(rec["best_ms"], 1e3 * t)
                rec.update(sweeps=int(used), threads=nthreads, v=u, lam=impulse)
    finally:
        numba.set_num_threads(saved)
    ref = out["block order, one block"]
    ref_v, ref_lam = ref["v"], ref["lam"]
    for name, rec in out.items():
        u, impulse = rec.pop("v"), rec.pop("lam")
        if name.startswith("blocks"):
            rec["same_result_as_block_order"] = bool(np.array_equal(u, ref_v)
                                                     and np.array_equal(impulse, ref_lam))
    return out, blk[11]


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--scenario", default="cargo_dump")
    ap.add_argument("--time", type=float, default=0.6, help="simulated time of the problem [s]")
    ap.add_argument("--set", action="append", default=[], metavar="NAME=VALUE")
    ap.add_argument("--blocks", type=int, default=2, help="friction_blocks of the blocked cases")
    ap.add_argument("--repeats", type=int, default=10)
    ap.add_argument("--json", default=str(HERE / "results" / "friction_sweeps" / "friction_sweeps.json"))
    ap.add_argument("--note", default="", help="what else ran on the machine meanwhile")
    a = ap.parse_args(argv)
    bad = [s for s in a.set if "=" not in s]
    if bad:
        ap.error(f"--set {bad[0]}: expected NAME=VALUE")
    sets = dict(s.split("=", 1) for s in a.set)
    args, grains = capture(a.scenario, a.time, sets)
    npairs = int(args[2])
    cases, bounds = time_cases(args, grains, a.blocks, a.repeats)
    base = cases["engine order, one block"]["best_ms"]
    print(f"{a.scenario} at {a.time:g} s: {npairs} pairs, {a.blocks} blocks, interface "
          f"{(bounds[-1] - bounds[-2]) / npairs:.1%} of the pairs, sweep cap {args[9]}")
    print(f"{'case':26s} {'ms':>8s} {'sweeps':>7s} {'speed-up':>9s}  same result as block order")
    for name, rec in cases.items():
        rec["speedup_over_engine_order"] = base / rec["best_ms"]
        same = rec.get("same_result_as_block_order", "-")
        print(f"{name:26s} {rec['best_ms']:8.2f} {rec['sweeps']:7d} "
              f"{rec['speedup_over_engine_order']:8.2f}x  {same}")
    entry = {"date": time.strftime("%Y-%m-%d %H:%M"), "commit": commit(),
             "machine": platform.machine(), "cpus": os.cpu_count(),
             "scenario": a.scenario, "time": a.time, "sets": sets, "pairs": npairs,
             "blocks": a.blocks, "note": a.note,
             "interface_share": float((bounds[-1] - bounds[-2]) / npairs),
             "block_sizes": [int(x) for x in np.diff(bounds)], "repeats": a.repeats, "cases": cases}
    path = append_history(a.json, [entry])
    print(f"appended to {path}")
    ok = all(rec.get("same_result_as_block_order", True) for rec in cases.values())
    return 0 if ok else 1


if __name__ == "__main__":
    sys.exit(main())
