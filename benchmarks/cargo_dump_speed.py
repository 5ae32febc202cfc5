"""Wall time of the default cargo dump (5 s simulated), with its Courant number and stage times.

    python benchmarks/cargo_dump_speed.py [--from-summary RUN_DIR ...] [--end-time T]
        [--compare-env NAME=VALUE] [--note TEXT] [--json benchmarks/results/cargo_dump_speed.json]

Without ``--from-summary`` it runs ``mps run cargo_dump`` at its defaults (2,982 grains, about
6,800 particles with walls; about ten minutes or more on 2 cores); ``--end-time`` shortens the
simulated time (5 s by default). With ``--from-summary`` it records runs already made (their
``summary.json``), so that a long run is not repeated just to be timed. Each record keeps the
machine, the numba thread count and the load average seen at the end, because these numbers are
only comparable within one machine and one load. Appends to the JSON history.

``--compare-env NAME=VALUE`` (e.g. ``PYTHONPATH=`` a checkout of the code before a change) runs
the dump twice at the same time, each in its own process with one numba thread, one with the
environment as it is and one with ``NAME=VALUE`` added: the two share the machine's load, so the
ratio of their wall times is a before/after measured in one run. It records both, with the ratio
and the stages, and whether the two ended in the same state (a change meant to keep the results
bit for bit shows it here).
"""
from __future__ import annotations

import argparse
import hashlib
import json
import os
import platform
import subprocess
import sys
import tempfile
import time
from pathlib import Path

from _history import append_history


def record(summary: dict, source: str, note: str = "", live: bool = False) -> dict:
    perf = summary["performance"]
    params = summary["parameters"]
    return {"source": source, "recorded": time.strftime("%Y-%m-%d %H:%M:%S"),
            "machine": platform.processor() or platform.machine(), "cpus": os.cpu_count(),
            "load_average_at_end": os.getloadavg()[0] if live else None, "note": note,
            "scenario": summary["scenario"], "status": summary["status"],
            "overrides": summary.get("command_line", []),
            "l0": params["l0"]["value"], "courant": params["courant"]["value"],
            "ppe_rtol": summary["solver"]["ppe_rtol"], "particles": summary["particles"],
            "steps": summary["steps"], "simulated_time": summary["simulated_time"],
            "wall_time_s": summary["wall_time"], "compile_time_s": summary["compile_time"],
            "particle_steps_per_s": perf["particle_steps_per_s"],
            "stages_s": perf["stages_s"], "target_wall_time_s": 60.0}


def _state_digest(sim) -> str:
    """A digest of the final positions and velocities (equal digests: the same end state)."""
    a = sim.state.arrays
    order = a["id"].argsort()
    return hashlib.sha256(a["x"][order].tobytes() + a["v"][order].tobytes()).hexdigest()[:16]


def _measure(end_time: str | None) -> None:
    """One dump in this process; prints its record (with the end state's digest) as JSON."""
    from multiphase_mps.run import simulate

    sets = {} if end_time is None else {"end_time": end_time}
    with tempfile.TemporaryDirectory() as tmp:
        res = simulate("cargo_dump", sets, out=Path(tmp) / "run", progress=False,
                       command=["mps", "run", "cargo_dump"] + (["--set", f"end_time={end_time}"]
                                                               if end_time else []),
                       log=lambda *a, **k: None)
        row = record(res.summary, "benchmarks/cargo_dump_speed.py --compare-env", live=True)
        row["end_state_digest"] = _state_digest(res.sim)
    print(json.dumps(row))


def compare(env_item: str, end_time: str | None, note: str) -> list[dict]:
    """The dump with and without ``env_item`` added to the environment, side by side."""
    name, value = env_item.split("=", 1)
    cmd = [sys.executable, __file__, "--_measure"] + (["--end-time", end_time] if end_time else [])
    base = {**os.environ, "NUMBA_NUM_THREADS": "1"}
    procs = {"as is": subprocess.Popen(cmd, env=base, stdout=subprocess.PIPE, text=True),
             env_item: subprocess.Popen(cmd, env={**base, name: value}, stdout=subprocess.PIPE,
                                        text=True)}
    rows = []
    for label, proc in procs.items():
        out, _ = proc.communicate()
        if proc.returncode != 0:
            raise SystemExit(f"the run with {label} failed (exit {proc.returncode})")
        row = json.loads(out.strip().splitlines()[-1])
        row["note"] = f"{note} [{label}; side by side, one numba thread each]".strip()
        rows.append(row)
    ratio = rows[0]["wall_time_s"] / rows[1]["wall_time_s"]
    for r in rows:
        r["compare_env"] = env_item
        r["wall_time_ratio_as_is_over_env"] = ratio
        r["same_end_state"] = rows[0]["end_state_digest"] == rows[1]["end_state_digest"]
    print(f"wall time as is / with {env_item}: {ratio:.3f}; same end state: "
          f"{rows[0]['same_end_state']}")
    print(f"{'stage':<16}{'as is [s]':>11}{'with env [s]':>14}")
    for k in rows[0]["stages_s"]:
        print(f"{k:<16}{rows[0]['stages_s'][k]:>11.2f}{rows[1]['stages_s'].get(k, 0.0):>14.2f}")
    return rows


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__)
    ap.add_argument("--from-summary", nargs="*", default=None)
    ap.add_argument("--end-time", default=None, help="simulated time [s] (default: the scenario's 5 s)")
    ap.add_argument("--compare-env", default=None, metavar="NAME=VALUE")
    ap.add_argument("--note", default="", help="what else ran on the machine meanwhile")
    ap.add_argument("--json", default=str(Path(__file__).parent / "results" / "cargo_dump_speed.json"))
    ap.add_argument("--_measure", action="store_true", help=argparse.SUPPRESS)
    a = ap.parse_args()
    if a._measure:
        _measure(a.end_time)
        return
    rows = []
    if a.compare_env:
        rows = compare(a.compare_env, a.end_time, a.note)
    elif a.from_summary:
        for d in a.from_summary:
            rows.append(record(json.loads((Path(d) / "summary.json").read_text()), f"summary of {d}",
                               a.note))
    else:
        from multiphase_mps.run import simulate

        sets = {} if a.end_time is None else {"end_time": a.end_time}
        with tempfile.TemporaryDirectory() as tmp:
            res = simulate("cargo_dump", sets, out=Path(tmp) / "run", progress=True,
                           command=["mps", "run", "cargo_dump"])
            rows.append(record(res.summary, "benchmarks/cargo_dump_speed.py", a.note, live=True))
    append_history(a.json, rows)
    print(f"{'status':<10}{'particles':>10}{'steps':>8}{'C':>6}{'wall [s]':>10}{'p-steps/s':>12}  note")
    for r in rows:
        print(f"{r['status']:<10}{r['particles']['total']:>10}{r['steps']:>8}{r['courant']:>6.2f}"
              f"{r['wall_time_s']:>10.1f}{r['particle_steps_per_s']:>12.4g}  {r['note']}")


if __name__ == "__main__":
    main()
