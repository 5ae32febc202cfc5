"""Dam break (foundation issue): surge front against the original MPS curve and Martin & Moyce.

Bounds (RMS of Z over T <= 2.8). Recorded convergence run of this code (2D, C = 0.2, PPE rtol 1e-8):

| l0 | particles | vs Koshizuka-Oka MPS | vs Martin-Moyce |
|---|---|---|---|
| 0.15/20 | 800 | 0.135 | 0.185 |
| 0.15/30 | 1,800 | 0.093 | 0.190 |
| 0.15/46 (default) | 4,232 | 0.062 | 0.222 |

The default lane runs l0 = 0.15/30 against the issue's own bounds (0.10, 0.30); the slow lane runs
the default resolution against them too.
"""
import numpy as np
import pytest

from multiphase_mps.run import simulate

T_END = 0.27  # s: T = t sqrt(2 g / a) = 3.09 > 2.8


def front_errors(cells):
    res = simulate("dam_break", {"l0": str(0.15 / cells), "end_time": str(T_END), "frame_dt": "0.1"},
                   out=None, progress=False, log=lambda *a, **k: None)
    assert res.status == "completed"
    return res.metrics


def check(m):
    assert m["T_range"][1] >= 2.8
    assert m["rms_Z_vs_koshizuka_oka_mps"] <= 0.10
    assert m["rms_Z_vs_martin_moyce"] <= 0.30
    Z = np.array(m["front"]["Z"])
    assert abs(Z[0] - 1.0) < 0.03  # the front starts at the column face


def test_dam_break_front_coarse():
    check(front_errors(30))


@pytest.mark.slow
def test_dam_break_front_default_resolution():
    check(front_errors(46))
