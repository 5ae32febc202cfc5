"""Granular checks at the paper's resolution (slow lane: ``pytest -m slow``; about an hour on 2 cores).

The cargo dump at its default l0 = 0.2/42 m (2,982 grains, 5 s): the paper's angle of repose at
mu 0.1 (22.3 deg MPS, 22.5 deg DEM), its rise with mu, and the high drop's lower, wider stack.
"""
import functools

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
                   "nothing leaves the container in 5 s (static friction on every pair)")
def test_angle_of_repose_rises_with_mu():
    a1 = dump(mu=0.1)["pile"]["angle_mean_deg"]
    a3 = dump(mu=0.3)["pile"]["angle_mean_deg"]
    assert a3 > a1 + 3.0


def test_high_drop_gives_a_lower_wider_stack_at_mu01():
    low, high = dump(drop=0.17)["pile"], dump(drop=0.34)["pile"]
    assert high["stack_height"] < low["stack_height"]
    assert high["width_at_half_height"] > low["width_at_half_height"]
