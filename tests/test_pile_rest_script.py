"""The pile-rest script (``benchmarks/pile_rest.py``) continues a finished cargo dump and judges its
pile (issue 3: a settled pile stays put). Run here on a coarse dump stopped while the stream
still lands, so its pile is moving: the script must say so, over the time it was asked for.

The script imports a scenario module's constant; a refactor that moved it once broke the script
without any test noticing, which is why this one runs it end to end.
"""
import json
import math
import subprocess
import sys
from pathlib import Path

SCRIPT = Path(__file__).resolve().parent.parent / "benchmarks" / "pile_rest.py"
SETS = ["--set", "l0=0.01", "--set", "end_time=0.5", "--set", "frame_dt=0.25"]


def test_pile_rest_continues_a_dump_and_reports_a_landing_stream_as_moving(tmp_path):
    run_dir = tmp_path / "dump"
    r = subprocess.run([sys.executable, "-m", "multiphase_mps.cli", "run", "cargo_dump", *SETS,
                        "--out", str(run_dir), "--quiet"], capture_output=True, text=True,
                       timeout=300)
    assert r.returncode == 0, r.stderr
    out = tmp_path / "rest.json"
    r = subprocess.run([sys.executable, str(SCRIPT), str(run_dir), "--more", "0.05", *SETS,
                        "--json", str(out)], capture_output=True, text=True, timeout=300)
    assert r.returncode == 0, r.stderr
    res = json.loads(out.read_text())
    dt_max = 0.2 * 0.01 / math.sqrt(2 * 9.81 * 0.17)  # the Courant step at the a-priori speed
    assert res["t_start"] == 0.5
    assert 0.05 <= res["t_end"] - res["t_start"] < 0.05 + dt_max
    assert res["rest_threshold"] == 0.01 * math.sqrt(9.81 * 0.01)   # method.md: 0.01 sqrt(g l0)
    assert res["drift_limit_m"] == 0.5 * 0.01
    # at 0.5 s the stream lands on the pile at about sqrt(2 g 0.17) = 1.8 m/s: far from rest
    speeds = [p for _, p in res["p99_history"]]
    assert min(speeds) > 10 * res["rest_threshold"]
    assert res["share_of_samples_at_rest"] == 0.0
    assert res["p99_max"] == max(speeds) and res["p99_end"] == speeds[-1]
