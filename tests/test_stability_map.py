"""The reduced stability map (the full one is ``python benchmarks/stability.py``): the hydrostatic
column at half and twice the Courant-1 time step and at the largest jitter, judged by the frame
auditor; no cell may be a silent failure, and the unstable time step must be caught."""
import json
import subprocess
import sys
from pathlib import Path

import pytest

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


@pytest.mark.slow
def test_the_compacting_dump_is_reported_by_the_engine_not_silent(tmp_path):
    """The map's cell that compacts (the coarse cargo dump at mu 0.1: 1.82 % short of volume over
    the second half, session 22): the engine's bulk watch reports the drift itself, so the cell
    is ``flagged``, not ``silent``; the drift it reports is the auditor's, past the bound."""
    from multiphase_mps.stability import BASES, make_cells, run_cell

    cells = make_cells({"friction": (("0.1",), ("cargo_dump",))}, BASES, tmp_path)
    assert len(cells) == 1
    cell = run_cell(cells[0], tmp_path / "cells")
    assert cell.verdict == "flagged", (cell.verdict, cell.message)
    assert cell.audit["volume_judged"] and cell.audit["volume_drift"] < -0.01
    s = json.loads((tmp_path / "cells" / cell.name / "summary.json").read_text())
    assert s["bulk_volume"]["drift"] == pytest.approx(cell.audit["volume_drift"], abs=1e-12)
    assert s["warnings"][0]["check"] == "volume" and len(s["warnings"][0]["particle_ids"]) == 10
