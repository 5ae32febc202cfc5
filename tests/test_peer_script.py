"""The PySPH comparison script (``benchmarks/pysph_peer.py``): without PySPH it says so and exits
0 (an optional comparison, never a dependency), and its equal-error interpolation is exact on a
power law."""
import math
import subprocess
import sys

import pytest

from tests.benchmark_scripts import load_script, script_path

SCRIPT = script_path("pysph_peer")


def _module():
    return load_script("pysph_peer")


def test_without_pysph_the_script_says_so_and_exits_0(tmp_path):
    r = subprocess.run([sys.executable, str(SCRIPT), "--pysph-python", str(tmp_path / "no-python"),
                        "--out", str(tmp_path / "out")], capture_output=True, text=True, timeout=120)
    assert r.returncode == 0, r.stderr
    assert "PySPH is not importable" in r.stdout
    assert not (tmp_path / "out").exists()  # nothing run, nothing written


def test_time_at_equal_error_interpolates_the_curve_log_log():
    """On error = 0.1 (t / 1 s)^-1 the time at error 0.0316 is 3.16 s; outside the errors a code
    reached there is no answer (no extrapolation)."""
    mod = _module()
    rows = [{"status": "completed", "wall_time_s": t, "error": 0.1 / t} for t in (1.0, 10.0, 100.0)]
    assert mod.time_at_error(rows, 0.1 / math.sqrt(10.0)) == pytest.approx(math.sqrt(10.0), rel=1e-12)
    assert mod.time_at_error(rows, 0.01) == pytest.approx(10.0, rel=1e-12)
    assert mod.time_at_error(rows, 0.5) is None and mod.time_at_error(rows, 1e-4) is None
    failed = rows + [{"status": "failed", "wall_time_s": 1000.0, "error": None}]
    assert mod.time_at_error(failed, 0.002) == pytest.approx(50.0, rel=1e-12)


def test_our_point_is_the_mean_of_its_realizations():
    peer = load_script("pysph_peer")
    runs = [{"code": "multiphase-mps", "cells": 46, "resolution": "46 across", "status": "completed",
             "error": e, "wall_time_s": t, "ppe_rtol": 1e-5, "seed": k, "T": [0.0], "Z": [1.0]}
            for e, t, k in ((0.053, 16.0, 1), (0.058, 15.0, 2), (0.050, 17.0, 3))]
    runs.append({"code": "multiphase-mps", "cells": 46, "resolution": "46 across",
                 "status": "failed"})  # a failed realization does not count
    p = peer.mean_of_realizations(runs)
    assert p["realizations"] == 3 and p["seeds"] == [1, 2, 3] and p["ppe_rtol"] == 1e-5
    assert p["error"] == pytest.approx(0.161 / 3) and p["wall_time_s"] == pytest.approx(16.0)
    assert (p["error_min"], p["error_max"]) == (0.050, 0.058)
