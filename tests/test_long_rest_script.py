"""The long-rest script's volume measure (``benchmarks/long_rest.py``, issue 6 "Long-run health").

Its volume drift is that of one set of particles, those in the interior of the first frame,
tracked by id: a set chosen again in each frame changes membership and reads as a drift (the
coarse pile's 16 to 30 interior grains by n alone read -2.5 % over a rest in which the pile's
217 interior grains kept their volume within 0.02 %). Checked on lattices whose volume is known.
"""
import numpy as np
import pytest

from multiphase_mps.kernel import lattice_constants

from .benchmark_scripts import load_script

L0 = 0.01


def _frame(x, ids, walls):
    return (0.0, x, np.zeros_like(x), np.zeros(len(x)), ids, walls)


def _block(nx, ny, sx=1.0, sy=1.0):
    """A square lattice block of nx by ny particles at spacings (sx, sy) l0, on a floor of three
    wall rows and two wall columns at each side (the tank's)."""
    gx, gy = np.meshgrid(np.arange(nx), np.arange(ny), indexing="ij")
    x = np.stack([gx.ravel() * sx * L0, gy.ravel() * sy * L0], axis=1)
    wx, wy = np.meshgrid(np.arange(-3, nx + 3), np.arange(-3, 0), indexing="ij")
    floor = np.stack([wx.ravel() * L0, wy.ravel() * L0], axis=1)
    sx_, sy_ = np.meshgrid(np.r_[-3:0, nx:nx + 3], np.arange(0, ny), indexing="ij")
    sides = np.stack([sx_.ravel() * L0, sy_.ravel() * L0], axis=1)
    return x, np.concatenate([floor, sides])


def _summary():
    lat = lattice_constants(2, L0)
    return {"lattice": {"l0": L0, "re": 2.1 * L0, "n0": lat.n0, "neighbor_count0": lat.neighbor_count0}}


def test_volume_drift_is_that_of_the_first_frames_interior_tracked_by_id():
    mod = load_script("long_rest")
    s = _summary()
    x, walls = _block(20, 20)
    ids = np.arange(len(x))
    rest = mod.volume(s, _frame(x, ids, walls), _frame(x[::-1].copy(), ids[::-1].copy(), walls))
    # a lattice is its own volume, and the set is found again whatever the row order of a frame;
    # within 0.2 % (a fifth of the bound): a square lattice's Delaunay cells are degenerate, and
    # which diagonal splits each square moves a particle's share (measured -0.05 %)
    assert rest["volume_particles"] > 50
    assert rest["volume_start"] == pytest.approx(0.0, abs=2e-3)
    assert rest["volume_drift"] == pytest.approx(0.0, abs=2e-3)
    # the same particles squeezed by 2 % in height: their volume falls by 2 %
    x2, walls2 = _block(20, 20, sy=0.98)
    squeezed = mod.volume(s, _frame(x, ids, walls), _frame(x2, ids, walls2))
    assert squeezed["volume_drift"] == pytest.approx(-0.02, abs=2e-3)
    # the pile's part: its particles only
    pile = ids[x[:, 0] < 10 * L0]
    part = mod.volume(s, _frame(x, ids, walls), _frame(x2, ids, walls2), pile)
    assert 0 < part["volume_pile_particles"] < part["volume_particles"]
    assert part["volume_pile_drift"] == pytest.approx(-0.02, abs=2e-3)
