"""Dam-break throughput: particle-steps per second and time per stage at two resolutions.

    python benchmarks/dam_break_speed.py [--steps 200] [--json benchmarks/results/dam_break_speed.json]

Counts all particles (walls and dummies included), excludes compilation (a warm-up step on a copy
of the state is run first), and reports the Courant number and PPE tolerance used. Prints a table
and writes JSON. Timings are for comparison on one machine in one run, never test thresholds.
"""
from __future__ import annotations

import argparse
import json
import os
import platform
import time
from pathlib import Path

import numba

from multiphase_mps.run import prepare

CASES = {"~4k water (default l0 = 0.15/46)": 46, "~20k water (l0 = 0.15/100)": 100}


def measure(cells: int, steps: int) -> dict:
    _, params, sim = prepare("dam_break", {"l0": str(0.15 / cells), "end_time": "10"})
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
            "courant": params.courant, "ppe_rtol": params.ppe_rtol,
            "ppe_iterations_mean": sim.ppe_iterations / steps,
            "stages_ms_per_step": {k: 1e3 * v / steps for k, v in sim.timers.seconds.items()}}


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__)
    ap.add_argument("--steps", type=int, default=200)
    ap.add_argument("--json", default=str(Path(__file__).parent / "results" / "dam_break_speed.json"))
    a = ap.parse_args()
    rows = {name: measure(c, a.steps) for name, c in CASES.items()}
    print(f"{'case':<34}{'particles':>10}{'ms/step':>10}{'p-steps/s':>12}{'C':>6}{'rtol':>8}")
    for name, r in rows.items():
        print(f"{name:<34}{r['particles']:>10}{r['ms_per_step']:>10.2f}{r['particle_steps_per_s']:>12.4g}"
              f"{r['courant']:>6.2f}{r['ppe_rtol']:>8.0e}")
    for name, r in rows.items():
        print(f"\n{name}: ms per step by stage")
        for k, v in sorted(r["stages_ms_per_step"].items(), key=lambda kv: -kv[1]):
            print(f"  {k:<16}{v:>8.3f}")
    out = Path(a.json)
    out.parent.mkdir(parents=True, exist_ok=True)
    out.write_text(json.dumps({"machine": platform.processor() or platform.machine(),
                               "cpus": os.cpu_count(), "numba_threads": numba.get_num_threads(),
                               "date": time.strftime("%Y-%m-%d %H:%M"), "cases": rows}, indent=1))
    print(f"\nwrote {out}")


if __name__ == "__main__":
    main()
