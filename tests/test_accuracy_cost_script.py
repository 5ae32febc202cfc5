"""The accuracy-cost benchmark's ``--vary`` judgement (``benchmarks/accuracy_cost.py``, issue 5):
the mean over realizations, its standard error, and the largest setting within 10 % of the
reference, on made-up errors (no runs)."""
import math

import numpy as np
import pytest

from tests.benchmark_scripts import load_script


def _rows(errors_by_value, status_by_value=None):
    rows = []
    for v, errs in errors_by_value.items():
        for k, e in enumerate(errs):
            status = (status_by_value or {}).get(v, ["completed"] * len(errs))[k]
            rows.append({"settings": {"courant": v, "seed": str(k + 1)}, "status": status,
                         "error": e if status == "completed" else None, "wall_time_s": 1.0,
                         "steps": 100})
    return rows


def test_means_standard_errors_and_ratios():
    ac = load_script("accuracy_cost")
    ref, other = [0.08, 0.10, 0.09, 0.07], [0.10, 0.12, 0.11, 0.09]
    stats = ac.realization_statistics(_rows({"0.1": ref, "0.2": other}), "courant", ["0.1", "0.2"])
    s0, s1 = stats
    assert s0["mean_error"] == pytest.approx(np.mean(ref))
    assert s0["se_error"] == pytest.approx(np.std(ref, ddof=1) / 2.0)
    assert s0["ratio"] == pytest.approx(1.0) and s0["ratio_se"] is None
    q = np.mean(other) / np.mean(ref)
    assert s1["ratio"] == pytest.approx(q)
    rel = math.hypot(np.std(other, ddof=1) / 2 / np.mean(other), np.std(ref, ddof=1) / 2 / np.mean(ref))
    assert s1["ratio_se"] == pytest.approx(q * rel)
    assert ac.largest_within(stats) == "0.1"  # 0.10/0.085 = 1.18: past 10 %


def test_largest_value_stops_at_the_first_that_fails_or_does_not_complete():
    ac = load_script("accuracy_cost")
    errs = {"0.1": [0.10, 0.10], "0.2": [0.105, 0.105], "0.3": [0.108, 0.108],
            "0.5": [0.12, 0.12], "0.7": [0.10, 0.10]}
    stats = ac.realization_statistics(_rows(errs), "courant", list(errs))
    # 0.7 is within 10 % again, but 0.5 between it and the reference is not
    assert ac.largest_within(stats) == "0.3"
    # one realization stopped by detection disqualifies its value, whatever the others' mean
    status = {"0.3": ["completed", "unstable"]}
    stats = ac.realization_statistics(_rows(errs, status), "courant", list(errs))
    assert stats[2]["completed"] == 1 and not stats[2]["all_completed"]
    assert stats[2]["mean_error"] == pytest.approx(0.108)
    assert ac.largest_within(stats) == "0.2"


def test_vary_with_realizations_end_to_end(tmp_path):
    """Two jittered realizations per value of the coarsest hydrostatic column: each run carries
    its seed and jitter, the summary holds their mean per value, and the plot is written."""
    import json
    import subprocess
    import sys

    from tests.benchmark_scripts import script_path

    r = subprocess.run([sys.executable, str(script_path("accuracy_cost")), "--cases", "hydrostatic",
                        "--vary", "courant=0.2,0.4", "--level", "0", "--realizations", "2",
                        "--out", str(tmp_path)], capture_output=True, text=True, timeout=600)
    assert r.returncode == 0, r.stderr
    report = json.loads((tmp_path / "vary_courant_level0_x2.json").read_text())
    assert (tmp_path / "vary_courant_level0_x2.png").stat().st_size > 0
    runs = report["results"]["hydrostatic"]
    assert sorted((q["settings"]["courant"], q["settings"]["seed"]) for q in runs) == \
        [("0.2", "1"), ("0.2", "2"), ("0.4", "1"), ("0.4", "2")]
    assert {q["settings"]["jitter"] for q in runs} == {"0.01"}
    by_value = report["summary"]["hydrostatic"]["by_value"]
    assert [s["value"] for s in by_value] == ["0.2", "0.4"]
    for s in by_value:
        errs = [q["error"] for q in runs if q["settings"]["courant"] == s["value"]]
        assert s["completed"] == 2 and s["mean_error"] == pytest.approx(np.mean(errs))
    # the two seeds are different packings: their errors differ
    assert len({q["error"] for q in runs}) == 4


def test_levels_are_judged_by_the_mean_of_their_realizations():
    """``--realizations`` without ``--vary``: one row per level with the mean error, its standard
    error, and the dam break's mean front on the first realization's times."""
    ac = load_script("accuracy_cost")
    T = [0.0, 1.0, 2.0]

    def run(l0, err, Z, T_run=T, status="completed"):
        return {"case": "dam_break", "l0": l0, "particles": 100, "courant": 0.4, "ppe_rtol": 1e-8,
                "status": status, "settings": {}, "wall_time_s": 2.0, "steps": 10,
                "particle_steps_per_s": 500.0, "ppe_iterations_mean": 8.0, "error": err,
                "error_vs_martin_moyce": None if err is None else 2 * err, "front_T": T_run,
                "front_Z": Z}

    rows = [run(0.01, 0.10, [1.0, 2.0, 3.0]), run(0.01, 0.14, [1.0, 3.5], T_run=[0.0, 2.0]),
            run(0.005, 0.05, [1.0, 1.5, 2.0])]
    coarse, fine = ac.mean_of_levels(rows)
    assert (coarse["l0"], coarse["realizations"], coarse["completed"]) == (0.01, 2, 2)
    assert coarse["error"] == pytest.approx(0.12)
    assert coarse["error_se"] == pytest.approx(np.std([0.10, 0.14], ddof=1) / np.sqrt(2))
    assert coarse["error_vs_martin_moyce"] == pytest.approx(0.24)
    # the second front (given at T = 0 and 2 only) interpolated on the first one's T
    assert coarse["front_Z"] == pytest.approx([1.0, (2.0 + 2.25) / 2, (3.0 + 3.5) / 2])
    assert fine["error_se"] is None and fine["error"] == pytest.approx(0.05)
    # the self-convergence then compares the mean fronts
    ac.self_convergence([coarse, fine], ac.front_difference)
    assert coarse["error_vs_finest"] == pytest.approx(
        np.sqrt(np.mean((np.array([1.0, 2.125, 3.25]) - np.array([1.0, 1.5, 2.0])) ** 2)))
    # a level with a run stopped on detection says so
    stopped = ac.mean_of_levels([run(0.01, 0.10, [1.0, 2.0, 3.0]),
                                 run(0.01, None, None, T_run=None, status="unstable")])
    assert stopped[0]["status"] == "unstable" and stopped[0]["completed"] == 1
