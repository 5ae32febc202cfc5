"""A step that fails only the Courant check is taken again with half the step (adaptive steps).

The adaptive step is set from the speeds at the step's start, so a splash that speeds up within
the step can carry a particle past one spacing; the engine then takes the step again from its
start with half the length (``step_retries`` times at most) instead of stopping the run. A
fixed ``dt`` is the user's and stops at once.
"""
import numpy as np
import pytest

from multiphase_mps.errors import SimulationUnstable
from multiphase_mps.operators import MATERIAL
from multiphase_mps.run import prepare

SETS = {"l0": "0.01", "end_time": "1"}


def flowing(unsafe_dt=False, **extra):
    """The coarse dam break 60 steps after the release, and a step 1.3 times too long for it."""
    sim = prepare("dam_break", {**SETS, **extra}, unsafe_dt=unsafe_dt)[2]
    for _ in range(60):
        sim.step()
    a = sim.state.arrays
    vmax = float(np.sqrt((a["v"][a["kind"] == MATERIAL] ** 2).sum(axis=1).max()))
    return sim, 1.3 * sim.l0 / vmax


def test_a_step_past_the_courant_bound_is_taken_again_with_half_the_step():
    sim, too_long = flowing()
    ref, _ = flowing()
    ref.state.dt = too_long / 2
    ref.step()  # what the retry must be: the same step, half as long
    sim.state.dt = too_long
    sim.step()
    assert sim.step_retries == 1
    assert sim.state.step == ref.state.step and sim.state.time == ref.state.time
    for key, value in ref.state.arrays.items():
        assert np.array_equal(sim.state.arrays[key], value), key


def test_without_retries_or_with_a_fixed_step_the_run_stops_in_its_last_good_state():
    for sim, too_long in (flowing(step_retries="0"),
                          flowing(unsafe_dt=True, dt="0.0015")):
        x, step = sim.state.arrays["x"].copy(), sim.state.step
        sim.state.dt = too_long
        with pytest.raises(SimulationUnstable) as e:
            sim.step()
        assert e.value.check == "courant" and sim.step_retries == 0
        assert sim.state.step == step and sim.state.dt == too_long
        assert np.array_equal(sim.state.arrays["x"], x)
