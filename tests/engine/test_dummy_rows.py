"""The dummies' neighbour rows are built only in the steps that end on a frame.

No term reads a dummy's own row (a dummy counts only in the number density of its neighbours), so
leaving those rows empty must not change a run at all: the same positions, velocities and
pressures bit for bit, and, in a step that builds them (``boundary_rows_due``), the same number
density of the dummies too.
"""
import numpy as np
import pytest

from multiphase_mps.operators import DUMMY
from multiphase_mps.run import prepare

SCENES = {
    "water, Neumann wall rows": ("dam_break", {"l0": "0.01", "end_time": "1"}),
    "grains, Poisson wall rows": ("cargo_dump", {"l0": "0.01", "end_time": "1"}),
    "two densities (wall density from the neighbours)": (
        "two_layer_hydrostatic", {"end_time": "1", "settle_time": "0.5"}),
}


@pytest.mark.parametrize("scene", list(SCENES))
def test_empty_dummy_rows_change_nothing(scene):
    name, sets = SCENES[scene]
    every, sparse = prepare(name, sets)[2], prepare(name, sets)[2]
    steps = 25
    for k in range(steps):
        every.boundary_rows_due = True
        sparse.boundary_rows_due = k == steps - 1  # as the run loop does on a frame's step
        every.step()
        sparse.step()
        if k == 10:  # in between, the dummies' rows are empty and their number density kept
            d = sparse.state.arrays["kind"] == DUMMY
            assert d.any() and np.all(sparse.nl_new.count[d] == 0)
            assert np.all(every.nl_new.count[d] > 0)
    a, b = every.state.arrays, sparse.state.arrays
    assert every.state.time == sparse.state.time
    for key in a:
        assert np.array_equal(a[key], b[key]), key
