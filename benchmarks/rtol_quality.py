"""What a looser PPE tolerance costs beyond the accuracy benchmark's time-averaged errors.

    python benchmarks/rtol_quality.py [--tols 1e-8,1e-5,1e-4,1e-3] [--seeds 1,2,3] [--jobs 2]
                                      [--out benchmarks/results/rtol_quality]

``benchmarks/accuracy_cost.py --vary ppe_rtol=...`` judges the column's time-averaged RMS pressure
error and the dam break's front error. This script measures, for each tolerance, what those
averages can hide (``mps run`` in its own process, one numba thread, ``--jobs`` at a time):

- the resting column (``hydrostatic``, default l0, 4 s, settled from 1 s): the pressure noise of
  ``benchmarks/long_rest.py`` (the largest per-frame standard deviation of
  (p - rho g (h - z)) / rho g h over the interior), the 99th-percentile speed and the interior's
  volume drift, with the CG iterations per step;
- the dam break (default l0, 1 s, lattices jittered by 0.01 l0 with each seed): the frame
  auditor's verdict (:func:`multiphase_mps.audit.audit_run`: walls, energy, the interior's volume
  drift), with the CG iterations per step and the wall time.

Prints a table and writes ``OUT/rtol_quality.json``. Wall times are for orientation only (two
runs at a time).
"""
from __future__ import annotations

import argparse
import json
import os
import platform
import subprocess
import sys
import time
from concurrent.futures import ThreadPoolExecutor
from pathlib import Path

from long_rest import judge

from multiphase_mps.audit import audit_run
from multiphase_mps.output import json_safe


def _run(args: list[str], out: Path) -> int:
    env = {**os.environ, "NUMBA_NUM_THREADS": "1"}
    r = subprocess.run([sys.executable, "-m", "multiphase_mps.cli", "run", *args, "--out", str(out),
                        "--quiet", "--overwrite"], env=env, capture_output=True, text=True)
    if r.returncode:
        print(r.stderr[-2000:], file=sys.stderr)
    return r.returncode


def measure(case: str, rtol: str, seed: int | None, work: Path) -> dict:
    out = work / f"{case}_{rtol}_{seed}"
    if case == "column":
        args = ["hydrostatic", "--set", f"ppe_rtol={rtol}", "--set", "end_time=4",
                "--set", "settle_time=1", "--set", "frame_dt=0.1"]
    else:
        args = ["dam_break", "--set", f"ppe_rtol={rtol}", "--set", f"seed={seed}",
                "--set", "jitter=0.01", "--set", "end_time=1"]
    rc = _run(args, out)
    s = json.loads((out / "summary.json").read_text())
    a = audit_run(out)
    row = {"case": case, "ppe_rtol": float(rtol), "seed": seed, "exit_code": rc,
           "status": s["status"], "ppe_iterations_mean": s["performance"]["ppe_iterations_mean"],
           "wall_time_s": s["performance"]["wall_time_s"], "steps": s["steps"],
           "audit_passed": a.passed, "audit_failures": a.failures,
           "volume_drift": a.volume_drift, "volume_drift_se": a.volume_drift_se,
           "energy_excess_max": a.energy_excess_max}
    if case == "column":
        j = judge(out, 1.0, "water")
        row.update(pressure_noise_max=j["pressure_noise_max"],
                   pressure_noise_mean=j["pressure_noise_mean"], p99_speed_max=j["p99_speed_max"],
                   rest_volume_drift=j["volume_drift"])
    return row


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--tols", default="1e-8,1e-5,1e-4,1e-3")
    ap.add_argument("--seeds", default="1,2,3", help="dam-break realizations (jitter 0.01 l0)")
    ap.add_argument("--jobs", type=int, default=2)
    ap.add_argument("--work", default=None, help="where the runs go (default: OUT/runs)")
    ap.add_argument("--out", default="benchmarks/results/rtol_quality")
    args = ap.parse_args(argv)
    out = Path(args.out)
    work = Path(args.work) if args.work else out / "runs"
    work.mkdir(parents=True, exist_ok=True)
    jobs = []
    for t in args.tols.split(","):
        jobs.append(("column", t, None))
        jobs += [("dam_break", t, int(s)) for s in args.seeds.split(",")]
    t0 = time.perf_counter()
    with ThreadPoolExecutor(args.jobs) as ex:
        rows = list(ex.map(lambda j: measure(*j, work), jobs))
    print(f"{'case':<10} {'rtol':>6} {'seed':>4} {'CG it':>6} {'wall s':>7} {'audit':>6} "
          f"{'volume':>8} {'p noise':>8}")
    for r in rows:
        noise = f"{100 * r['pressure_noise_max']:7.3f}%" if "pressure_noise_max" in r else ""
        print(f"{r['case']:<10} {r['ppe_rtol']:6.0e} {r['seed'] or '':>4} "
              f"{r['ppe_iterations_mean']:6.2f} {r['wall_time_s']:7.1f} "
              f"{'pass' if r['audit_passed'] else 'FAIL':>6} {100 * r['volume_drift']:7.3f}% {noise}")
    out.mkdir(parents=True, exist_ok=True)
    (out / "rtol_quality.json").write_text(json.dumps(json_safe({
        "date": time.strftime("%Y-%m-%d %H:%M"), "machine": platform.machine(),
        "cpus": os.cpu_count(), "jobs": args.jobs, "total_wall_s": time.perf_counter() - t0,
        "rows": rows}), indent=1))
    print(f"wrote {out / 'rtol_quality.json'}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
