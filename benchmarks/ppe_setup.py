"""Time of one multigrid set-up of the PPE: pyamg's ``ruge_stuben_solver`` against the lean set-up.

    python benchmarks/ppe_setup.py [--repeats 15] [--note TEXT] [--json benchmarks/results/ppe_setup.json]

Each case is a PPE matrix the engine assembled in a running scene: the dam break at the two sizes
of ``dam_break_speed.py`` (30 steps into the collapse), a 3D dam break, and the default cargo dump
of grains with its stream falling (600 steps, 0.17 s). For each, the whole preconditioner build
the engine does on a rebuild (levels, then the compiled :class:`~multiphase_mps.multigrid.VCycle`:
index sorting, concatenation, the coarse pseudo-inverse) is timed with pyamg's set-up
(:func:`~multiphase_mps.multigrid.hierarchy`, the former path) and with the lean one
(:func:`~multiphase_mps.multigrid.lean_hierarchy`, :mod:`~multiphase_mps.rs_setup`), the two
interleaved over ``--repeats`` rounds; the minimum and median of each, their ratio, and whether
the two hierarchies are equal bit for bit. Prints a table and appends to the JSON history.
Timings compare within one run; never test thresholds.
"""
from __future__ import annotations

import argparse
import os
import platform
import sys
import time
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).parent))
from _history import append_history, commit  # noqa: E402

CASES = {  # name: (scenario, settings, steps before the matrix is taken)
    "dam break 2D, ~4k water (l0 = 0.15/46)": ("dam_break", {"l0": str(0.15 / 46)}, 30),
    "dam break 2D, ~20k water (l0 = 0.15/100)": ("dam_break", {"l0": str(0.15 / 100)}, 30),
    "dam break 3D (l0 = 0.15/12)": ("dam_break", {"dim": "3", "l0": str(0.15 / 12)}, 10),
    "cargo dump, grains (default l0), stream falling": ("cargo_dump", {}, 600),
}


def ppe_matrix(scenario: str, sets: dict[str, str], steps: int):
    from multiphase_mps.run import prepare

    sim = prepare(scenario, {"end_time": "10", **sets})[2]
    for _ in range(steps):
        sim.step()
    a = sim.state.arrays
    A, _b, _rows = sim.ppe.assemble(a["x"], a["v"], a["n"], a["rho"], a["kind"], a["free_surface"],
                                    sim.nl_new, sim.state.dt)
    return A, sim.state.n


def measure(name: str, repeats: int) -> dict:
    from multiphase_mps.multigrid import VCycle, hierarchy, lean_hierarchy
    from multiphase_mps.rs_setup import same_levels

    scenario, sets, steps = CASES[name]
    A, particles = ppe_matrix(scenario, sets, steps)
    equal = same_levels(hierarchy(A), lean_hierarchy(A))
    times = {"pyamg": [], "lean": []}
    builders = {"pyamg": hierarchy, "lean": lean_hierarchy}
    for _ in range(2):  # warm both (compilation, caches)
        for build in builders.values():
            VCycle(build(A))
    for _ in range(repeats):
        for key, build in builders.items():
            t0 = time.perf_counter()
            VCycle(build(A))
            times[key].append(time.perf_counter() - t0)
    lv = lean_hierarchy(A).levels
    best = {k: min(v) for k, v in times.items()}
    return {"case": name, "scenario": scenario, "settings": sets, "steps_before": steps,
            "particles": particles, "unknowns": A.shape[0], "nonzeros": int(A.nnz),
            "levels": [int(level.A.shape[0]) for level in lv], "bitwise_equal": bool(equal),
            "repeats": repeats, "ms_min": {k: 1e3 * v for k, v in best.items()},
            "ms_median": {k: 1e3 * float(np.median(v)) for k, v in times.items()},
            "lean_over_pyamg_min": best["lean"] / best["pyamg"]}


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__)
    ap.add_argument("--repeats", type=int, default=15, help="interleaved rounds")
    ap.add_argument("--note", default="", help="what this measurement is about (kept in the history)")
    ap.add_argument("--json", default=str(Path(__file__).parent / "results" / "ppe_setup.json"))
    a = ap.parse_args()
    import numba

    rows = [measure(name, a.repeats) for name in CASES]
    print(f"{'case':50s} {'unknowns':>8s} {'levels':>6s} {'pyamg ms':>9s} {'lean ms':>8s} "
          f"{'ratio':>6s}  bitwise")
    for r in rows:
        print(f"{r['case']:50s} {r['unknowns']:8d} {len(r['levels']):6d} {r['ms_min']['pyamg']:9.2f} "
              f"{r['ms_min']['lean']:8.2f} {r['lean_over_pyamg_min']:6.2f}  {r['bitwise_equal']}")
    entry = {"recorded": time.strftime("%Y-%m-%d %H:%M:%S"), "commit": commit(), "note": a.note,
             "machine": platform.processor() or platform.machine(), "cpus": os.cpu_count(),
             "numba_threads": numba.get_num_threads(), "load_average": os.getloadavg()[0],
             "cases": rows}
    print(f"appended to {append_history(a.json, [entry])}")


if __name__ == "__main__":
    main()
