"""Time per step and per stage against particle count: 2D from 10k to 300k, 3D up to 100k.

    python benchmarks/scaling.py [--steps 10] [--sizes2d 10000,30000,100000,300000]
                                 [--sizes3d 10000,30000,100000] [--json benchmarks/results/scaling.json]
                                 [--repeats 1] [--compare-env NAME=VALUE] [--note TEXT]

The scene is the water dam break (its column and tank scaled with l0 so that the particle count,
walls included, is about the target), timed over ``--steps`` steps from the release after a
warm-up step on a copy (compilation excluded). Reports ms per step, particle-steps per second and
ms per step of each stage (neighbours, explicit terms, PPE assembly, set-up and solve,
correction, the rest), and the exponent b of a least-squares fit t_step = a N^b per dimension.

``--compare-env NAME=VALUE`` (e.g. ``PYTHONPATH=`` a checkout of the code before a change) also
times every size with that environment variable, each measurement in its own process, the two
interleaved over ``--repeats`` rounds; the best time of each size and stage is kept, and the ratio
compare / default of the step and of each stage is reported: a before/after measured in one run on
one machine (the rows of ``compare_rows``). Timings are for comparison within one run, never test
thresholds.
"""
from __future__ import annotations

import argparse
import json
import platform
import sys
import time
from pathlib import Path

import numba
import numpy as np

from multiphase_mps.run import prepare

sys.path.insert(0, str(Path(__file__).parent))
from _history import measure_in_fresh_process  # noqa: E402


def dam_break_at(target: int, dim: int):
    """The default dam break with l0 chosen so that all particles number about ``target``."""
    # particles ~ material + walls; measured once per dimension from a coarse build
    probe_cells = 20 if dim == 2 else 8
    _, _, sim = prepare("dam_break", {"l0": str(0.15 / probe_cells), "dim": str(dim), "end_time": "10"})
    n_probe = sim.state.n
    cells = max(8.0, probe_cells * (target / n_probe) ** (1.0 / dim))  # 8 across: the coarsest allowed
    for _ in range(3):  # walls grow as a lower power than the bulk: correct once or twice
        _, params, sim = prepare("dam_break", {"l0": f"{0.15 / cells:.8g}", "dim": str(dim), "end_time": "10"})
        cells = max(8.0, cells * (target / sim.state.n) ** (1.0 / dim))
        if abs(sim.state.n / target - 1) < 0.08:
            break
    return params, sim


def measure(target: int, dim: int, steps: int) -> dict:
    params, sim = dam_break_at(target, dim)
    compile_s = sim.warmup()
    t0 = time.perf_counter()
    for _ in range(steps):
        sim.step()
    wall = time.perf_counter() - t0
    n = sim.state.n
    stages = {k: 1e3 * v / steps for k, v in sim.timers.seconds.items()}
    return {"dim": dim, "target": target, "particles": n, "l0": sim.l0, "steps": steps,
            "ms_per_step": 1e3 * wall / steps, "particle_steps_per_s": n * steps / wall,
            "compile_and_first_step_s": compile_s, "courant": params.courant,
            "ppe_rtol": sim.cfg.ppe_rtol, "ppe_iterations_mean": sim.ppe_iterations / steps,
            "stages_ms_per_step": stages}


def fit_exponent(rows) -> float | None:
    if len(rows) < 2:
        return None
    n = np.log([r["particles"] for r in rows])
    t = np.log([r["ms_per_step"] for r in rows])
    return float(np.polyfit(n, t, 1)[0])


def local_exponents(rows) -> list[dict]:
    """The exponent between each pair of consecutive sizes of one dimension. A fit over all sizes
    leans on the smallest, whose share of PPE unknowns differs most: the 3D dam break of about
    11k particles has 4,052 unknowns (35 %, 8 matrix entries per row), the one of 92k 43,594
    (48 %, 16 per row), because the walls grow as N^(2/3)."""
    rows = sorted(rows, key=lambda r: r["particles"])
    return [{"from": a["particles"], "to": b["particles"],
             "exponent": float(np.log(b["ms_per_step"] / a["ms_per_step"])
                               / np.log(b["particles"] / a["particles"]))}
            for a, b in zip(rows, rows[1:])]


def measure_in_process(target: int, dim: int, steps: int, env: dict[str, str]) -> dict:
    """:func:`measure` in a fresh interpreter with ``env`` added to the environment."""
    return measure_in_fresh_process(__file__, [target, dim, steps], env)


def best_of(runs: list[dict]) -> dict:
    """The fastest run, with every stage at its own best over ``runs``."""
    best = dict(min(runs, key=lambda r: r["ms_per_step"]))
    keys = {k for r in runs for k in r["stages_ms_per_step"]}
    best["stages_ms_per_step"] = {k: min(r["stages_ms_per_step"].get(k, 0.0) for r in runs)
                                  for k in keys}
    best["repeats"] = len(runs)
    return best


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--steps", type=int, default=10)
    ap.add_argument("--sizes2d", default="10000,30000,100000,300000")
    ap.add_argument("--sizes3d", default="10000,30000,100000")
    ap.add_argument("--json", default="benchmarks/results/scaling.json")
    ap.add_argument("--repeats", type=int, default=1, help="interleaved rounds; the best is kept")
    ap.add_argument("--compare-env", action="append", default=[], metavar="NAME=VALUE",
                    help="also time every size with this environment variable (the 'before')")
    ap.add_argument("--note", default="")
    ap.add_argument("--_measure", help=argparse.SUPPRESS)
    args = ap.parse_args(argv)
    if args._measure:
        print(json.dumps(measure(*json.loads(args._measure))))
        return 0
    compare = dict(item.split("=", 1) for item in args.compare_env)
    rows, compare_rows = [], []
    for dim, sizes in ((2, args.sizes2d), (3, args.sizes3d)):
        for s in [int(float(v)) for v in sizes.split(",") if v]:
            if compare or args.repeats > 1:
                runs, before = [], []
                for _ in range(args.repeats):
                    runs.append(measure_in_process(s, dim, args.steps, {}))
                    if compare:
                        before.append(measure_in_process(s, dim, args.steps, compare))
                r = best_of(runs)
                if compare:
                    b = best_of(before)
                    b["env"] = compare
                    b["time_ratio_compare_over_default"] = b["ms_per_step"] / r["ms_per_step"]
                    b["stage_ratio_compare_over_default"] = {
                        k: v / r["stages_ms_per_step"][k]
                        for k, v in b["stages_ms_per_step"].items()
                        if r["stages_ms_per_step"].get(k, 0.0) > 0.0}
                    compare_rows.append(b)
            else:
                r = measure(s, dim, args.steps)
            rows.append(r)
            st = r["stages_ms_per_step"]
            print(f"{dim}D {r['particles']:>8d} particles: {r['ms_per_step']:9.1f} ms/step, "
                  f"{r['particle_steps_per_s']:9.3g} particle-steps/s, PPE iterations "
                  f"{r['ppe_iterations_mean']:.1f}; neighbours {st.get('neighbours', 0):.1f}, "
                  f"PPE assembly {st.get('ppe_assembly', 0):.1f} set-up {st.get('ppe_setup', 0):.1f} "
                  f"solve {st.get('ppe_solve', 0):.1f}, correction {st.get('correction', 0):.1f} ms",
                  flush=True)
            if compare:
                b = compare_rows[-1]
                print(f"   compare {compare}: {b['ms_per_step']:9.1f} ms/step "
                      f"({b['time_ratio_compare_over_default']:.2f} x), neighbours "
                      f"{b['stages_ms_per_step'].get('neighbours', 0):.1f} ms", flush=True)
    exps = {f"{d}D": fit_exponent([r for r in rows if r["dim"] == d]) for d in (2, 3)}
    print("\nstage ms/step by size:")
    keys = sorted({k for r in rows for k in r["stages_ms_per_step"]},
                  key=lambda k: -max(r["stages_ms_per_step"].get(k, 0) for r in rows))
    print(f"{'stage':<16}" + "".join(f"{r['dim']}D {r['particles']:>7d}" .rjust(14) for r in rows))
    for k in keys:
        print(f"{k:<16}" + "".join(f"{r['stages_ms_per_step'].get(k, 0):14.2f}" for r in rows))
    print("\nfitted exponent of time per step against N: " +
          ", ".join(f"{d} {e:.3f}" if e is not None else f"{d} -" for d, e in exps.items()))
    local = {f"{d}D": local_exponents([r for r in rows if r["dim"] == d]) for d in (2, 3)}
    for d, pairs in local.items():
        print(f"{d} between consecutive sizes: " +
              ", ".join(f"{p['from']}-{p['to']} {p['exponent']:.2f}" for p in pairs))
    report = {"machine": platform.platform(), "numba_threads": numba.get_num_threads(),
              "date": time.strftime("%Y-%m-%d %H:%M:%S"), "rows": rows, "exponents": exps,
              "local_exponents": local, "repeats": args.repeats}
    if args.note:
        report["note"] = args.note
    if compare:
        report["compare_rows"] = compare_rows
        report["compare_exponents"] = {f"{d}D": fit_exponent([r for r in compare_rows
                                                              if r["dim"] == d]) for d in (2, 3)}
        report["compare_local_exponents"] = {
            f"{d}D": local_exponents([r for r in compare_rows if r["dim"] == d]) for d in (2, 3)}
    Path(args.json).parent.mkdir(parents=True, exist_ok=True)
    Path(args.json).write_text(json.dumps(report, indent=1))
    print(f"wrote {args.json}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
