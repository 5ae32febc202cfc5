"""The reduced stability map (the full one is ``python benchmarks/stability.py``): the hydrostatic
column at half and twice the Courant-1 time step and at the largest jitter, judged by the frame
auditor; no cell may be a silent failure, and the unstable time step must be caught."""
import json
import subprocess
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]


def test_reduced_map_has_no_silent_failure(tmp_path):
    out = tmp_path / "map"
    r = subprocess.run([sys.executable, str(ROOT / "benchmarks" / "stability.py"), "--quick",
                        "--only", "hydrostatic", "--out", str(out)],
                       capture_output=True, text=True, timeout=900)
    assert r.returncode == 0, r.stdout[-3000:] + r.stderr[-3000:]
    report = json.loads((out / "stability.json").read_text())
    cells = {(c["factor"], c["level"]): c for c in report["cells"]}
    assert report["counts"]["silent"] == 0 and report["counts"]["error"] == 0
    assert cells[("dt_over_courant_limit", "0.5")]["verdict"] == "stable"
    assert cells[("jitter", "0.2")]["verdict"] == "stable"
    caught = cells[("dt_over_courant_limit", "2")]
    assert caught["verdict"] == "detected" and caught["diagnostic"]["check"] and caught["diagnostic"]["limit"]
    assert (out / "stability_map.png").stat().st_size > 1000
