"""The scaling benchmark (``benchmarks/scaling.py``, issue 5): its exponents, and its before/after
mode end to end on tiny sizes (the timings themselves are never judged)."""
import json
import subprocess
import sys

import pytest

from tests.benchmark_scripts import load_script, script_path


def _rows(dim, sizes, exponent, a=2.0):
    return [{"dim": dim, "particles": n, "ms_per_step": a * n ** exponent} for n in sizes]


def test_local_and_fitted_exponents_recover_a_power_law():
    scaling = load_script("scaling")
    rows = _rows(3, [11_000, 27_000, 92_000], 1.1)
    assert scaling.fit_exponent(rows) == pytest.approx(1.1, rel=1e-12)
    local = scaling.local_exponents(list(reversed(rows)))  # any order: sorted by size
    assert [(p["from"], p["to"]) for p in local] == [(11_000, 27_000), (27_000, 92_000)]
    assert all(p["exponent"] == pytest.approx(1.1, rel=1e-12) for p in local)
    # a size that is slow for its count (a small case dominated by walls) shows in one pair only
    rows[0]["ms_per_step"] /= 2.0
    local = scaling.local_exponents(rows)
    assert local[0]["exponent"] > 1.5 and local[1]["exponent"] == pytest.approx(1.1, rel=1e-12)


def test_compare_mode_times_both_codes_and_reports_the_ratio(tmp_path):
    """The same code on both sides (an unrelated variable as the 'before'): one row and one
    compare row per size, each with its stages and the ratio of the two best times."""
    out = tmp_path / "scaling.json"
    r = subprocess.run([sys.executable, str(script_path("scaling")), "--steps", "2",
                        "--sizes2d", "1500", "--sizes3d", "", "--repeats", "1",
                        "--compare-env", "MPS_UNUSED_FOR_TEST=1", "--json", str(out)],
                       capture_output=True, text=True, timeout=600)
    assert r.returncode == 0, r.stderr
    report = json.loads(out.read_text())
    (row,), (before,) = report["rows"], report["compare_rows"]
    assert row["particles"] == before["particles"] and row["steps"] == 2
    assert before["env"] == {"MPS_UNUSED_FOR_TEST": "1"}
    assert before["time_ratio_compare_over_default"] == pytest.approx(
        before["ms_per_step"] / row["ms_per_step"])
    assert "neighbours" in row["stages_ms_per_step"] and "ppe_solve" in row["stages_ms_per_step"]
