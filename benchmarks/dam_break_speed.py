"""Dam-break throughput: particle-steps per second and time per stage at two resolutions.

    python benchmarks/dam_break_speed.py [--steps 200] [--repeats 2] [--set NAME=VALUE ...]
        [--compare NAME=VALUE ...] [--compare-env NAME=VALUE ...] [--note TEXT] [--json benchmarks/results/dam_break_speed.json]

Counts all particles (walls and dummies included), excludes compilation (a warm-up step on a copy
of the state is run first), and reports the Courant number and PPE tolerance used. Prints a table
and appends to the JSON history (one entry per invocation, with its date, commit and note).

``--compare NAME=VALUE`` also runs each case with that scenario parameter (e.g. ``ppe_reuse=1``,
the multigrid hierarchy rebuilt every step), and ``--compare-env NAME=VALUE`` with that
environment variable (e.g. ``OMP_WAIT_POLICY=active``), interleaved with the default over
``--repeats`` rounds, and reports the ratio of the best times: a before/after measured in one
run on one machine. Every measurement runs in its own process (an environment variable such as
the OpenMP wait policy is read once, at start). Timings are for comparison within one run,
never test thresholds.
"""
from __future__ import annotations

import argparse
import json
import os
import platform
import sys
import time
from pathlib import Path

from _history import append_history, commit, measure_in_fresh_process

CASES = {"~4k water (default l0 = 0.15/46)": 46, "~20k water (l0 = 0.15/100)": 100}


def measure(cells: int, steps: int, sets: dict[str, str]) -> dict:
    import numba

    from multiphase_mps.run import prepare

    _, params, sim = prepare("dam_break", {"l0": str(0.15 / cells), "end_time": "10", **sets})
    compile_s = sim.warmup()
    # time the collapse, not the resting column: take the steps from t = 0 on
    t0 = time.perf_counter()
    for _ in range(steps):
        sim.step()
    wall = time.perf_counter() - t0
    n = sim.state.n
    return {"cells_across_column": cells, "l0": sim.l0, "particles": n,
            "water_particles": int((sim.state.arrays["kind"] == 0).sum()), "steps": steps,
            "simulated_time": sim.state.time, "wall_time_s": wall, "compile_and_first_step_s": compile_s,
            "particle_steps_per_s": n * steps / wall, "ms_per_step": 1e3 * wall / steps,
            "courant": params.courant, "ppe_rtol": sim.cfg.ppe_rtol, "settings": sets,
            "ppe_iterations_mean": sim.ppe_iterations / steps,
            "ppe_hierarchies": sim.hierarchy.builds if sim.hierarchy is not None else steps,
            "numba_threads": numba.get_num_threads(), "threading_layer": numba.threading_layer(),
            "stages_ms_per_step": {k: 1e3 * v / steps for k, v in sim.timers.seconds.items()}}


def measure_in_process(cells: int, steps: int, sets: dict[str, str], env: dict[str, str]) -> dict:
    """:func:`measure` in a fresh interpreter with ``env`` added to the environment."""
    return measure_in_fresh_process(__file__, [cells, steps, sets], env)


def _sets(items):
    return dict(item.split("=", 1) for item in items or [])


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__)
    ap.add_argument("--steps", type=int, default=200)
    ap.add_argument("--repeats", type=int, default=1, help="interleaved rounds; the best is kept")
    ap.add_argument("--set", action="append", default=[], metavar="NAME=VALUE",
                    help="scenario parameter of every run")
    ap.add_argument("--compare", action="append", default=[], metavar="NAME=VALUE",
                    help="also run each case with this setting (the 'before' of a change)")
    ap.add_argument("--compare-env", action="append", default=[], metavar="NAME=VALUE",
                    help="also run each case with this environment variable")
    ap.add_argument("--_measure", help=argparse.SUPPRESS)
    ap.add_argument("--note", default="", help="what this measurement is about (kept in the history)")
    ap.add_argument("--json", default=str(Path(__file__).parent / "results" / "dam_break_speed.json"))
    a = ap.parse_args()
    if a._measure:
        cells, steps, sets = json.loads(a._measure)
        print(json.dumps(measure(cells, steps, sets)))
        return
    base = _sets(a.set)
    variants = {"default": (base, {})}
    if a.compare or a.compare_env:
        variants["compare: " + ",".join(a.compare + a.compare_env)] = \
            ({**base, **_sets(a.compare)}, _sets(a.compare_env))
    best: dict[tuple[str, str], dict] = {}
    for _ in range(a.repeats):
        for name, cells in CASES.items():
            for vname, (sets, env) in variants.items():
                r = measure_in_process(cells, a.steps, sets, env)
                r["environment"] = env
                key = (name, vname)
                if key not in best or r["wall_time_s"] < best[key]["wall_time_s"]:
                    best[key] = r
    print(f"{'case':<34}{'variant':<36}{'particles':>10}{'ms/step':>10}{'p-steps/s':>12}{'C':>6}"
          f"{'rtol':>8}{'PPE it':>8}{'AMG':>6}")
    for (name, vname), r in best.items():
        print(f"{name:<34}{vname:<36}{r['particles']:>10}{r['ms_per_step']:>10.2f}"
              f"{r['particle_steps_per_s']:>12.4g}{r['courant']:>6.2f}{r['ppe_rtol']:>8.0e}"
              f"{r['ppe_iterations_mean']:>8.2f}{r['ppe_hierarchies']:>6}")
    ratios = {}
    if len(variants) > 1:
        cmp_name = list(variants)[1]
        for name in CASES:
            ratios[name] = best[(name, cmp_name)]["wall_time_s"] / best[(name, "default")]["wall_time_s"]
            print(f"{name}: {cmp_name} takes {ratios[name]:.3f} x the default's time")
    for (name, vname), r in best.items():
        print(f"\n{name} [{vname}]: ms per step by stage")
        for k, v in sorted(r["stages_ms_per_step"].items(), key=lambda kv: -kv[1]):
            print(f"  {k:<16}{v:>8.3f}")
    out = append_history(a.json, [{
        "machine": platform.processor() or platform.machine(), "cpus": os.cpu_count(),
        "date": time.strftime("%Y-%m-%d %H:%M"),
        "commit": commit(), "note": a.note, "steps": a.steps, "repeats": a.repeats,
        "time_ratio_compare_over_default": ratios,
        "cases": {f"{n} [{v}]": r for (n, v), r in best.items()}}])
    print(f"\nwrote {out}")


if __name__ == "__main__":
    main()
