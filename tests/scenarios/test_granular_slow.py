"""Granular checks at the paper's resolution (slow lane: ``pytest -m slow``; about an hour and a
half on 2 cores).

The cargo dump at its default l0 = 0.2/42 m (2,982 grains, 5 s): the paper's angle of repose at
mu 0.1 (22.3 deg MPS, 22.5 deg DEM), its rise with mu, the high drop's lower, wider stack, and a
settled pile that stays put for 5 s more.
"""
import functools
import json
import os
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from multiphase_mps.run import simulate

pytestmark = pytest.mark.slow

PAPER_ANGLE = 22.3


@functools.lru_cache(maxsize=None)
def dump(mu=0.1, drop=0.17, seed=0):
    over = {"mu": str(mu), "drop_height": str(drop), "seed": str(seed),
            "jitter": "0.05" if seed else "0.0"}
    res = simulate("cargo_dump", over, out=None, progress=False, log=lambda *a, **k: None)
    assert res.status == "completed", res.diagnostic
    return res.metrics


@pytest.mark.xfail(strict=True, reason="issue 3 note: the three packings empty the container (3.1, "
                   "3.3, 2.9 % left, session 12) but stand at 18.0, 15.9 and 16.9 deg, mean 17.0: "
                   "5.3 deg under the paper's 22.3")
def test_cargo_dump_mu01_low_drop_angle_of_repose_is_the_papers():
    """A prediction of the equations as written (no calibration): mean of three packings."""
    angles = [dump(seed=s)["pile"]["angle_mean_deg"] for s in (0, 1, 2)]
    assert abs(np.mean(angles) - PAPER_ANGLE) <= 3.0, angles
    # the chamber empties at mu 0.1 (paper section 3): at most a few % stay on the ledges
    assert np.mean([dump(seed=s)["fraction_in_container"] for s in (0, 1, 2)]) < 0.1


@pytest.mark.xfail(strict=True, reason="issue 3 note: at mu 0.2 and 0.3 the fill arches over the orifice and "
                   "nothing leaves the container in 5 s (static friction on every pair). Taking the "
                   "column load off grains over the opening (session 29, not kept) drains 74 and 27 % "
                   "of it; the rest stands on the ledges with vertical faces, the dam break's defect")
def test_angle_of_repose_rises_with_mu():
    a1 = dump(mu=0.1)["pile"]["angle_mean_deg"]
    a3 = dump(mu=0.3)["pile"]["angle_mean_deg"]
    assert a3 > a1 + 3.0


def test_high_drop_gives_a_lower_wider_stack_at_mu01():
    low, high = dump(drop=0.17)["pile"], dump(drop=0.34)["pile"]
    assert high["stack_height"] < low["stack_height"]
    assert high["width_at_half_height"] > low["width_at_half_height"]


@pytest.mark.xfail(strict=True, reason="issue 3 note (session 14): the pile settles by 8 s (99th-percentile "
                   "speed 0.97 mm/s) but a surface grain slides at 8.2 s and avalanches follow: "
                   "p99 speed up to 0.23 m/s, profile drift 16.6 mm against 2.4 mm")
def test_a_settled_pile_stays_put_for_5_s_more(tmp_path):
    """method.md section 3 "Rest": after the cargo dump settles (seed 1, jittered by 0.05 l0, run
    to 8 s), 5 s more with ``benchmarks/pile_rest.py``: the 99th-percentile grain speed stays
    under 0.01 sqrt(g l0) and the surface profile moves less than 0.5 l0. One numba thread, so
    that the realization is the one measured (about 19 minutes)."""
    sets = ["--set", "seed=1", "--set", "jitter=0.05", "--set", "end_time=8"]
    env = {**os.environ, "NUMBA_NUM_THREADS": "1"}
    run_dir = tmp_path / "dump"
    r = subprocess.run([sys.executable, "-m", "multiphase_mps.cli", "run", "cargo_dump", *sets,
                        "--out", str(run_dir), "--quiet"], capture_output=True, text=True, env=env,
                       timeout=3600)
    assert r.returncode == 0, r.stderr
    script = Path(__file__).resolve().parents[2] / "benchmarks" / "pile_rest.py"
    out = tmp_path / "rest.json"
    r = subprocess.run([sys.executable, str(script), str(run_dir), "--more", "5", *sets, "--json",
                        str(out)], capture_output=True, text=True, env=env, timeout=3600)
    assert r.returncode == 0, r.stderr
    rest = json.loads(out.read_text())
    assert rest["p99_max"] < rest["rest_threshold"], rest["p99_history"]
    assert rest["profile_drift_m"] < rest["drift_limit_m"]
