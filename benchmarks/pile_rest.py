"""Does a settled pile stay put? Continue a finished cargo dump from its state for more seconds.

    python benchmarks/pile_rest.py RUN_DIR [--more 5] [--set NAME=VALUE ...] [--json FILE]

``RUN_DIR`` is the output of ``mps run cargo_dump ...`` (its ``state.npz``); pass the same
``--set`` values as that run (the scene is rebuilt from them). Reports, over the extra time, the
99th-percentile grain speed of the pile (sampled every 200 steps) against 0.01 sqrt(g l0), and
the largest change of the surface profile against 0.5 l0 (method.md section 3 "Rest"; issue 3).
Prints a table and writes JSON (default ``RUN_DIR/pile_rest.json``).
"""
from __future__ import annotations

import argparse
import json
import math
import time
from pathlib import Path

import numpy as np

from multiphase_mps.integrator import Simulation
from multiphase_mps.pile import profile_drift, repose
from multiphase_mps.run import prepare
from multiphase_mps.state import RunState
from mps_scenarios.apparatus import WALL_CELLS


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("run_dir")
    ap.add_argument("--more", type=float, default=5.0, help="extra simulated seconds")
    ap.add_argument("--set", action="append", default=[], metavar="NAME=VALUE")
    ap.add_argument("--json", default=None)
    a = ap.parse_args()
    sets = dict(s.split("=", 1) for s in a.set)
    mod, params, fresh = prepare("cargo_dump", sets)
    state = RunState.load(Path(a.run_dir) / "state.npz")
    sim = Simulation(fresh.scene, fresh.cfg, state=state)
    l0, drop, wall = params.l0, params.drop_height, WALL_CELLS * params.l0
    half = fresh.scene.info["tank_half_width"]
    n0 = sim.lattice.neighbor_count0

    def pile(ids=None):
        """Positions and velocities of the pile's grains; ``ids`` fixes the set (the same grains
        at the end as at the start, so that a toe grain near the neighbour-count cut cannot flicker)."""
        arr = sim.state.arrays
        r = arr["kind"] == 0
        x, v, nc, pid = arr["x"][r], arr["v"][r], arr["neighbor_count"][r], arr["id"][r]
        if ids is None:
            sel = (x[:, -1] < drop - wall) & (nc >= 0.25 * n0)
        else:
            sel = np.isin(pid, ids)
        return x[sel], v[sel], pid[sel]

    def p99(v):
        return float(np.percentile(np.linalg.norm(v, axis=1), 99)) if len(v) else 0.0

    x0, v0, ids = pile()
    m0 = repose(x0, l0, 0.0, (-half, half))
    t_start = sim.state.time
    t_end = t_start + a.more
    history = [(t_start, p99(v0))]
    t0 = time.perf_counter()
    while sim.state.time < t_end - 1e-12:
        sim.step()
        if sim.state.step % 200 == 0:
            history.append((sim.state.time, p99(pile(ids)[1])))
    x1, v1, _ = pile(ids)
    m1 = repose(x1, l0, 0.0, (-half, half))
    h0 = np.array([np.nan if h is None else h for h in m0["profile_h"]])
    h1 = np.array([np.nan if h is None else h for h in m1["profile_h"]])
    threshold = 0.01 * math.sqrt(sim.scene.gravity * l0)
    out = {"run_dir": a.run_dir, "sets": sets, "t_start": t_start, "t_end": sim.state.time,
           "wall_time_s": time.perf_counter() - t0, "rest_threshold": threshold,
           "p99_start": history[0][1], "p99_max": max(p for _, p in history), "p99_end": history[-1][1],
           "share_of_samples_at_rest": float(np.mean([p < threshold for _, p in history])),
           # bins filled at both times; a toe one grain thick whose grain crosses a bin edge
           # empties one bin and fills the next, which is not a drift of the surface
           "profile_drift_m": profile_drift(np.where(np.isfinite(h1), h0, np.nan),
                                            np.where(np.isfinite(h0), h1, np.nan)),
           "bins_emptied_or_filled": int(np.sum(np.isfinite(h0) ^ np.isfinite(h1))),
           "drift_limit_m": 0.5 * l0,
           "angle_start_deg": m0["angle_mean_deg"], "angle_end_deg": m1["angle_mean_deg"],
           "p99_history": history}
    path = Path(a.json) if a.json else Path(a.run_dir) / "pile_rest.json"
    path.write_text(json.dumps(out, indent=1))
    print(f"t {t_start:.2f} -> {sim.state.time:.2f} s: p99 speed start {out['p99_start']:.2e}, max "
          f"{out['p99_max']:.2e}, end {out['p99_end']:.2e} m/s (limit {threshold:.2e}); "
          f"{100 * out['share_of_samples_at_rest']:.0f} % of samples at rest; profile drift "
          f"{out['profile_drift_m'] * 1e3:.2f} mm (limit {out['drift_limit_m'] * 1e3:.2f}); angle "
          f"{m0['angle_mean_deg']} -> {m1['angle_mean_deg']} deg")
    print(f"wrote {path}")


if __name__ == "__main__":
    main()
