"""Time to accuracy against a peer code, PySPH: the 2D dam break to T = 3.0 at several resolutions.

    python benchmarks/pysph_peer.py [--pysph-python PYTHON] [--pysph-dx 0.03,0.02,0.015]
                                    [--ours 15,20,30,46,70] [--threads 2]
                                    [--pysph-args "--delta-sph"]
                                    [--out benchmarks/results/pysph_peer]

Each code runs its own dam break of the same shape (column height twice its width, n^2 = 2, an
instant release, no wall friction): PySPH's ``pysph.examples.dam_break_2d`` (column 1 m x 2 m in a
4 m tank, its WCSPH with delta-SPH by default (``--pysph-args``; plain WCSPH wrote no result at
dx = 0.015 m here), h and the particle mass set from dx; ``benchmarks/_pysph_run.py``
in a child process of ``--pysph-python``, by default this interpreter) and ours (``mps run
dam_break``, column 0.15 m x 0.3 m; ``--ours`` lists particles across the column). Both run to
T = t sqrt(2 g / a) = 3.0 on ``--threads`` threads (OpenMP with ``OMP_WAIT_POLICY=PASSIVE`` for
PySPH, numba for ours), one run at a time, with the surge front defined alike (the largest x
near the floor among particles with at least half the interior neighbour count).

Per run: wall time (compilation excluded), particles, steps and the RMS of Z = x_front / a
against the Koshizuka & Oka (1996) MPS curve over T <= 2.8 (``shared/reference``). The two
curves of error against wall time are then interpolated (log-log) and compared at the errors
both reach: our time over PySPH's. Each point of our curve is the mean of realizations on
lattices jittered by ``--our-jitter`` l0 (0.01, seeds ``--our-seeds``, three by default), each at
the scene's default PPE tolerance: one run's front error moves by 9 to 15 % with round-off alone.
(Until session 23 the realizations differed by the tolerance, 1e-8, 1e-9 and 1e-10, which was
then the default's; the default for liquids is now 1e-5, ``multiphase_mps.config.rtol_for``.)
PySPH's explicit runs are one realization each. Prints a
table, writes ``OUT/pysph_peer.json`` and ``OUT/pysph_peer.png``.

PySPH is an optional comparison, never a dependency (``pip install pysph`` builds it in a few
minutes; it may live in its own environment, hence ``--pysph-python``). Where it cannot be
imported the script says so and exits 0.
"""
from __future__ import annotations

import argparse
import json
import math
import os
import platform
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

from multiphase_mps.analysis import front_rms, reference_front
from multiphase_mps.output import json_safe

HERE = Path(__file__).resolve().parent
G = 9.81
T_END = 3.0
OUR_WIDTH = 0.15  # the dam_break scenario's column width a [m]


def pysph_missing(python: str) -> str | None:
    """None if ``python`` imports PySPH's dam break, else why not (one line)."""
    try:
        r = subprocess.run([python, "-c", "import pysph.examples.dam_break_2d"], capture_output=True,
                           text=True, timeout=300)
    except (OSError, subprocess.TimeoutExpired) as exc:
        return f"{python}: {exc}"
    if r.returncode == 0:
        return None
    lines = (r.stderr or r.stdout).strip().splitlines()
    return lines[-1] if lines else f"exit code {r.returncode}"


def front_error(t, x_front, x_wall: float, a: float) -> tuple[float, list, list]:
    T = np.asarray(t, float) * math.sqrt(2.0 * G / a)
    Z = (np.asarray(x_front, float) - x_wall) / a
    Tr, Zr = reference_front("ko_mps")
    return front_rms(T, Z, Tr, Zr, T_max=2.8), T.tolist(), Z.tolist()


def run_pysph(python: str, dx: float, threads: int, work: Path, timeout: float,
              extra: list[str]) -> dict:
    a = 1.0  # the example's column width [m]
    out = work / f"pysph_dx{dx:g}.json"
    args = [python, str(HERE / "_pysph_run.py"), str(out), "--dx", f"{dx:g}",
            "--tf", f"{T_END / math.sqrt(2.0 * G / a):.6g}", "--openmp", "--disable-output", "-q",
            "-d", str(work / f"pysph_dx{dx:g}"), *extra]
    env = {**os.environ, "OMP_NUM_THREADS": str(threads), "OMP_WAIT_POLICY": "PASSIVE"}
    row = {"code": "pysph", "dx": dx, "resolution": f"dx = {dx:g} m ({a / dx:.0f} across)"}
    try:
        r = subprocess.run(args, capture_output=True, text=True, timeout=timeout, env=env)
    except subprocess.TimeoutExpired:
        return {**row, "status": f"timed out after {timeout:g} s"}
    if r.returncode != 0 or not out.exists():
        err = [line for line in r.stderr.strip().splitlines() if line.strip()]
        why = err[-1] if err else "no error output"
        return {**row, "status": "failed", "message": f"exit code {r.returncode}: {why}"}
    d = json.loads(out.read_text())
    err, T, Z = front_error(d["t"], d["x_front"], d["x_wall"], d["width"])
    return {**row, "status": "completed", "particles": d["particles"], "steps": d["steps"],
            "wall_time_s": d["wall_time_s"], "error": err, "T": T, "Z": Z}


def run_ours(cells: int, threads: int, work: Path, timeout: float, seed: int | None = None,
             jitter: float = 0.01) -> dict:
    """Our dam break at ``cells`` particles across the column (``seed``: a realization, the
    lattice jittered by ``jitter`` l0 with that seed; None: the unjittered lattice)."""
    l0 = OUR_WIDTH / cells
    out = work / f"ours_{cells}_{'lattice' if seed is None else f's{seed}'}"
    t_end = T_END / math.sqrt(2.0 * G / OUR_WIDTH)
    args = [sys.executable, "-m", "multiphase_mps.cli", "run", "dam_break", "--out", str(out),
            "--overwrite", "--quiet", "--set", f"l0={l0:.8g}", "--set", f"end_time={t_end:.6g}",
            "--set", "frame_dt=0.05"] + \
        ([] if seed is None else ["--set", f"seed={seed}", "--set", f"jitter={jitter:g}"])
    env = {**os.environ, "NUMBA_NUM_THREADS": str(threads)}
    row = {"code": "multiphase-mps", "cells": cells, "resolution": f"{cells} across", "seed": seed}
    try:
        r = subprocess.run(args, capture_output=True, text=True, timeout=timeout, env=env)
    except subprocess.TimeoutExpired:
        return {**row, "status": f"timed out after {timeout:g} s"}
    s = json.loads((out / "summary.json").read_text()) if (out / "summary.json").exists() else {}
    if r.returncode != 0 or s.get("status") != "completed":
        tail = (r.stderr or r.stdout).strip().splitlines()
        return {**row, "status": s.get("status", "failed"), "message": tail[-1] if tail else ""}
    m = s["metrics"]
    return {**row, "status": "completed", "particles": s["particles"]["total"], "steps": s["steps"],
            "wall_time_s": s["wall_time"], "error": m["rms_Z_vs_koshizuka_oka_mps"],
            "courant": s["solver"]["courant"], "ppe_rtol": s["solver"]["ppe_rtol"],
            "T": m["front"]["T"], "Z": m["front"]["Z"]}


def mean_of_realizations(runs: list[dict]) -> dict:
    """One point of our curve from the realizations of one resolution: the mean error and wall
    time, with the error's range. A single run's front error moves by 9 to 15 % with round-off
    alone (0.053 and 0.058 at 46 across for two particle orders), which is what a curve through
    single runs would carry into the ratio at equal error."""
    done = [r for r in runs if r["status"] == "completed"]
    if not done:
        return {**runs[0], "realizations": 0}
    errors = [r["error"] for r in done]
    return {**{k: v for k, v in done[0].items() if k not in ("T", "Z", "seed")},
            "realizations": len(done), "seeds": [r["seed"] for r in done],
            "error": float(sum(errors) / len(errors)), "error_min": min(errors),
            "error_max": max(errors),
            "wall_time_s": float(sum(r["wall_time_s"] for r in done) / len(done)),
            "T": done[0]["T"], "Z": done[0]["Z"]}


def time_at_error(rows: list[dict], error: float) -> float | None:
    """Wall time at which a code's error-against-time curve reaches ``error`` (log-log
    interpolation between its runs, ordered by cost; None outside the errors it reached)."""
    pts = sorted((r["wall_time_s"], r["error"]) for r in rows
                 if r["status"] == "completed" and r["error"] and r["error"] > 0)
    for (t0, e0), (t1, e1) in zip(pts, pts[1:]):
        lo, hi = min(e0, e1), max(e0, e1)
        if lo <= error <= hi and e0 != e1:
            f = (math.log(error) - math.log(e0)) / (math.log(e1) - math.log(e0))
            return math.exp(math.log(t0) + f * (math.log(t1) - math.log(t0)))
    for t, e in pts:
        if e == error:
            return t
    return None


def plot(rows: list[dict], path: Path) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, ax = plt.subplots(figsize=(6.5, 4.5))
    for code, style in (("multiphase-mps", "o-"), ("pysph", "s--")):
        pts = sorted((r["wall_time_s"], r["error"]) for r in rows
                     if r["code"] == code and r["status"] == "completed")
        if pts:
            ax.loglog(*zip(*pts), style, label=code)
    ax.set_xlabel("wall time to T = 3.0 [s] (compilation excluded)")
    ax.set_ylabel("RMS of Z(T) - Z_MPS(T), T <= 2.8")
    ax.grid(True, which="both", alpha=0.3)
    ax.legend()
    fig.tight_layout()
    fig.savefig(path, dpi=130)
    plt.close(fig)


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--pysph-python", default=sys.executable,
                    help="the Python that has PySPH (default: this one)")
    ap.add_argument("--pysph-dx", default="0.03,0.02,0.015", help="PySPH particle spacings [m]")
    ap.add_argument("--ours", default="15,20,30,46,70", help="our particles across the column")
    ap.add_argument("--our-seeds", default="1,2,3",
                    help="seeds of our realizations at each resolution, lattices jittered by "
                         "--our-jitter (their mean is the point on our curve; see "
                         "mean_of_realizations)")
    ap.add_argument("--our-jitter", type=float, default=0.01,
                    help="lattice jitter of our realizations [l0]")
    ap.add_argument("--pysph-args", default="--delta-sph",
                    help="options of PySPH's dam break for every PySPH run (default: its WCSPH "
                         "with delta-SPH, stable at the finer spacings where plain WCSPH is not)")
    ap.add_argument("--threads", type=int, default=2)
    ap.add_argument("--timeout", type=float, default=1800.0, help="per run [s]")
    ap.add_argument("--out", default="benchmarks/results/pysph_peer")
    args = ap.parse_args(argv)
    why = pysph_missing(args.pysph_python)
    if why is not None:
        print(f"PySPH is not importable by {args.pysph_python} ({why}); nothing compared. "
              "Install it with `pip install pysph` (optionally in its own environment, then "
              "--pysph-python that environment's python).")
        return 0
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    rows = []
    with tempfile.TemporaryDirectory() as tmp:
        work = Path(tmp)
        for dx in (float(v) for v in args.pysph_dx.split(",")):
            rows.append(run_pysph(args.pysph_python, dx, args.threads, work, args.timeout,
                                  args.pysph_args.split()))
            print_row(rows[-1])
        realizations = []
        for cells in (int(v) for v in args.ours.split(",")):
            runs = [run_ours(cells, args.threads, work, args.timeout, int(seed), args.our_jitter)
                    for seed in args.our_seeds.split(",")]
            for r in runs:
                print_row(r)
            realizations += runs
            rows.append(mean_of_realizations(runs))
            if rows[-1]["realizations"] > 1:
                print(f"{'':<15} {'mean of ' + str(rows[-1]['realizations']):<24} error "
                      f"{rows[-1]['error']:.4f} ({rows[-1]['error_min']:.4f} to "
                      f"{rows[-1]['error_max']:.4f}), {rows[-1]['wall_time_s']:.2f} s", flush=True)
    ours = [r for r in rows if r["code"] == "multiphase-mps"]
    theirs = [r for r in rows if r["code"] == "pysph"]
    comparison = []
    for target in sorted({r["error"] for r in rows if r["status"] == "completed"}):
        a, b = time_at_error(ours, target), time_at_error(theirs, target)
        if a is not None and b is not None:
            comparison.append({"error": target, "ours_s": a, "pysph_s": b, "time_ratio": a / b})
    print("\nat equal front error (both curves interpolated):")
    print(f"{'error':>8} {'ours s':>9} {'PySPH s':>9} {'ours/PySPH':>10}")
    for c in comparison:
        print(f"{c['error']:8.4f} {c['ours_s']:9.2f} {c['pysph_s']:9.2f} {c['time_ratio']:10.3f}")
    if not comparison:
        print("  (the two codes reached no common error)")
    report = {"machine": {"platform": platform.platform(), "cpus": os.cpu_count()},
              "date": time.strftime("%Y-%m-%d %H:%M:%S"), "threads": args.threads, "T_end": T_END,
              "pysph_args": args.pysph_args,
              "reference": "Koshizuka & Oka (1996) MPS front, RMS over T <= 2.8",
              "runs": [{k: v for k, v in r.items() if k not in ("T", "Z")} for r in rows],
              "our_realizations": [{k: v for k, v in r.items() if k not in ("T", "Z")}
                                   for r in realizations],
              "fronts": {f"{r['code']} {r['resolution']}": {"T": r.get("T"), "Z": r.get("Z")}
                         for r in rows if r["status"] == "completed"},
              "equal_error": comparison}
    (out / "pysph_peer.json").write_text(json.dumps(json_safe(report), indent=1, allow_nan=False))
    plot(rows, out / "pysph_peer.png")
    print(f"wrote {out / 'pysph_peer.json'} and {out / 'pysph_peer.png'}")
    return 0


def print_row(r: dict) -> None:
    if r["status"] != "completed":
        print(f"{r['code']:<15} {r['resolution']:<24} {r['status']} {r.get('message', '')}", flush=True)
        return
    print(f"{r['code']:<15} {r['resolution']:<24} {r['particles']:>7d} particles {r['steps']:>7d} steps "
          f"{r['wall_time_s']:8.2f} s  error {r['error']:.4f}", flush=True)


if __name__ == "__main__":
    sys.exit(main())
