"""What unused materials cost: the water dam break as is against the same scene declaring a
granular and a surface-tension material that no particle uses; and which terms ran in every
scenario.

    python benchmarks/skip_cost.py [--repeats 5] [--steps 150] [--json benchmarks/results/skip_cost.json]

The two scenes are timed interleaved (plain, declared, plain, ...), ``--repeats`` times each,
over ``--steps`` steps after a warm-up; the minimum of each is reported with their ratio. This
is a report, not a pass gate: a few per cent is below this machine's noise. The structural proof
that unused terms make no kernel call is ``tests/engine/test_plan_skipping.py``; the table below
lists, per scenario, the terms the plan runs and their calls over two steps.
"""
from __future__ import annotations

import argparse
import json
import platform
import time
from pathlib import Path

from multiphase_mps import load_material, registry
from multiphase_mps.config import SolverConfig
from multiphase_mps.integrator import Simulation
from multiphase_mps.run import prepare


def timed(scene, steps: int) -> float:
    sim = Simulation(scene, SolverConfig())
    sim.warmup()
    t0 = time.perf_counter()
    for _ in range(steps):
        sim.step()
    return time.perf_counter() - t0


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--repeats", type=int, default=5)
    ap.add_argument("--steps", type=int, default=150)
    ap.add_argument("--json", default="benchmarks/results/skip_cost.json")
    args = ap.parse_args(argv)
    mod = registry.scenario("dam_break")
    params = mod.Params()

    def plain():
        return mod.build_scene(params)

    def declared():
        sc = mod.build_scene(params)
        sc.materials = list(sc.materials) + [load_material("grains_mu02"), load_material("water_st")]
        return sc

    times = {"plain": [], "declared": []}
    for _ in range(args.repeats):
        times["plain"].append(timed(plain(), args.steps))
        times["declared"].append(timed(declared(), args.steps))
    best = {k: min(v) for k, v in times.items()}
    ratio = best["declared"] / best["plain"]
    print(f"water dam break, {args.steps} steps, min of {args.repeats} interleaved runs: plain "
          f"{best['plain']:.3f} s, with unused granular and surface-tension materials "
          f"{best['declared']:.3f} s (ratio {ratio:.3f})")
    plans = {}
    print(f"\n{'scenario':<22} terms run (calls over 2 steps)")
    for name in sorted(registry.scenarios()):
        sim = prepare(name, {})[2]
        for _ in range(2):
            sim.step()
        plans[name] = {"engine": sim.plan.engine_terms,
                       "terms": [{"key": pt.term.key, "material": pt.term.material, "calls": pt.calls}
                                 for pt in sim.plan.terms]}
        print(f"{name:<22} " + ", ".join(f"{pt.term.key}[{pt.term.material}] {pt.calls}"
                                           for pt in sim.plan.terms))
    report = {"machine": platform.platform(), "date": time.strftime("%Y-%m-%d %H:%M:%S"),
              "steps": args.steps, "repeats": args.repeats, "seconds": times, "min_seconds": best,
              "ratio_declared_over_plain": ratio, "plans": plans}
    Path(args.json).parent.mkdir(parents=True, exist_ok=True)
    Path(args.json).write_text(json.dumps(report, indent=1))
    print(f"wrote {args.json}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
