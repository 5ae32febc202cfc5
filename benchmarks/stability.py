"""Stability map: one factor at a time around each scenario's default (multiphase_mps.stability).

    python benchmarks/stability.py [--quick] [--jobs 2] [--out benchmarks/results/stability]
                                   [--only BASE] [--keep-frames]

Prints a table (one row per cell: scenario, factor, level, verdict, steps, wall seconds, reason),
writes ``OUT/stability.json`` (every cell with its audit) and ``OUT/stability_map.png`` (a coloured
map: rows are scenario x factor, columns the factor's levels). Cells run as independent
``mps run`` child processes, ``--jobs`` at a time, one numba thread each. Exit code 1 if any cell
is a silent failure or an error (a ``flagged`` cell, a volume drift the engine reported itself,
is counted and shown apart, not as a pass).
"""
from __future__ import annotations

import argparse
import json
import platform
import sys
import time
from concurrent.futures import ThreadPoolExecutor, as_completed
from pathlib import Path

from multiphase_mps.output import json_safe
from multiphase_mps.stability import (BASES, FACTORS, QUICK_FACTORS, VERDICTS, as_row, make_cells,
                                      run_cell)

COLOURS = {"stable": "#4caf50", "detected": "#ffb300", "flagged": "#ef6c00", "refused": "#90a4ae",
           "silent": "#d32f2f", "error": "#6a1b9a"}


def plot(cells, path: Path) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    from matplotlib.patches import Patch

    rows = []
    for c in cells:
        key = (c.row, c.factor)
        if key not in rows:
            rows.append(key)
    levels = {key: [] for key in rows}
    for c in cells:
        levels[(c.row, c.factor)].append(c)
    width = max(len(v) for v in levels.values())
    fig, ax = plt.subplots(figsize=(1.3 * width + 3.5, 0.42 * len(rows) + 1.2))
    for r, key in enumerate(rows):
        for k, c in enumerate(sorted(levels[key], key=lambda c: float(c.level))):
            ax.add_patch(plt.Rectangle((k, r), 0.95, 0.9, color=COLOURS[c.verdict]))
            ax.text(k + 0.47, r + 0.45, c.level, ha="center", va="center", fontsize=7)
    ax.set_xlim(0, width)
    ax.set_ylim(len(rows), 0)
    ax.set_yticks([r + 0.45 for r in range(len(rows))])
    ax.set_yticklabels([f"{s}: {f}" for s, f in rows], fontsize=8)
    ax.set_xticks([])
    ax.legend(handles=[Patch(color=COLOURS[v], label=v) for v in VERDICTS], loc="upper center",
              bbox_to_anchor=(0.5, -0.02), ncol=len(VERDICTS), fontsize=8, frameon=False)
    ax.set_title("stability map (cell text: the factor's level)", fontsize=9)
    fig.tight_layout()
    fig.savefig(path, dpi=130, bbox_inches="tight")
    plt.close(fig)


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--quick", action="store_true", help="two time steps and the largest jitter only")
    ap.add_argument("--jobs", type=int, default=2)
    ap.add_argument("--out", default="benchmarks/results/stability")
    ap.add_argument("--only", action="append",
                    help="base point(s) to map, e.g. cargo_dump_flowing (default: all)")
    ap.add_argument("--keep-frames", action="store_true")
    args = ap.parse_args(argv)
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    bases = {k: v for k, v in BASES.items() if not args.only or k in args.only}
    factors = {f: (lv, tuple(s for s in sc if s in bases))
               for f, (lv, sc) in (QUICK_FACTORS if args.quick else FACTORS).items()}
    cells = make_cells(factors, bases, out / "materials")
    print(f"{len(cells)} cells, {args.jobs} at a time", flush=True)
    t0 = time.perf_counter()
    done = []
    with ThreadPoolExecutor(args.jobs) as pool:
        futures = [pool.submit(run_cell, c, out / "runs", args.keep_frames) for c in cells]
        for fut in as_completed(futures):
            c = fut.result()
            done.append(c)
            print(f"[{len(done):3d}/{len(cells)}] {c.row:<12} {c.factor:<22} {c.level:>6}  "
                  f"{c.verdict:<9} {c.steps:>6} steps {c.wall_s:7.1f} s  {c.message[:90]}", flush=True)
    wall = time.perf_counter() - t0
    order = {id(c): k for k, c in enumerate(cells)}
    done.sort(key=lambda c: order[id(c)])
    counts = {v: sum(c.verdict == v for c in done) for v in VERDICTS}
    print()
    # volume: the drift the audit judges (mean of the second half's frames, * where its standard
    # error is too large to judge the 1 % bound) and the last frame's value, reported
    print(f"{'scenario':<12} {'factor':<22} {'level':>6}  {'verdict':<9} {'steps':>6} {'wall s':>7}  "
          f"{'energy':>7} {'drift':>8} {'+-':>6} {'last':>7} {'leak':>5}  reason")

    def num(a, key):
        v = a.get(key)
        return float("nan") if v is None else v

    for c in done:
        a = c.audit or {}
        mark = " " if a.get("volume_judged") else "*"
        print(f"{c.row:<12} {c.factor:<22} {c.level:>6}  {c.verdict:<9} {c.steps:>6} {c.wall_s:7.1f}  "
              f"{num(a, 'energy_excess_max'):7.4f} {num(a, 'volume_drift'):7.4f}{mark} "
              f"{num(a, 'volume_drift_se'):6.4f} {num(a, 'volume_last'):7.4f} "
              f"{num(a, 'leak_depth_max'):5.2f}  {c.message[:100]}")
    unjudged = [c.name for c in done if c.audit and not c.audit.get("volume_judged")]
    print("\n" + ", ".join(f"{k} {v}" for k, v in counts.items()) + f"; {wall:.0f} s wall")
    print(f"volume drift not judged (fewer than 3 measured frames in the second half, or a standard "
          f"error above a third of the bound) in {len(unjudged)} cells")
    report = {"machine": {"platform": platform.platform(), "python": sys.version.split()[0]},
              "date": time.strftime("%Y-%m-%d %H:%M:%S"), "quick": args.quick, "jobs": args.jobs,
              "wall_s": wall, "counts": counts, "volume_unjudged": unjudged, "bases": bases,
              "factors": {f: list(lv) for f, (lv, _) in factors.items()},
              "cells": [as_row(c) for c in done]}
    (out / "stability.json").write_text(json.dumps(json_safe(report), indent=1, allow_nan=False))
    plot(done, out / "stability_map.png")
    print(f"wrote {out / 'stability.json'} and {out / 'stability_map.png'}")
    return 1 if counts["silent"] or counts["error"] else 0


if __name__ == "__main__":
    sys.exit(main())
