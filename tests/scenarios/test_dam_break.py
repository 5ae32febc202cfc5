"""Dam break (foundation issue): surge front against the original MPS curve and Martin & Moyce.

Bounds (RMS of Z over T <= 2.8): the issue's own, 0.10 against Koshizuka-Oka and 0.30 against
Martin-Moyce, at the default resolution, in the default lane (about 15 s on 2 cores since the
PPE hierarchy reuse). Measured (2D, C = 0.2), over runs that differ only by the PPE tolerance
(1e-10 to 1e-6) or by round-off, which shows how much of a figure is the realization:

| l0 | particles | vs Koshizuka-Oka MPS | vs Martin-Moyce |
|---|---|---|---|
| 0.15/20 | 800 | 0.135 | 0.185 |
| 0.15/30 | 1,800 | 0.068 to 0.111 | 0.182 to 0.196 |
| 0.15/46 (default) | 4,232 | 0.062 to 0.075 | 0.210 to 0.223 |

The front (the farthest particle) is an extreme statistic: at 0.15/30 one splashing particle
moves it enough that no bound between the spread and the issue's 0.10 can be defended, so the
coarse level is not a test.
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


def test_dam_break_front_default_resolution():
    check(front_errors(46))
