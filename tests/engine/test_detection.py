"""Blow-up detection: each check stops the step it fails in, names the check, step, time,
particles and limit, and leaves the state of the last good step (method: spoil one particle of a
resting column, take one step)."""
from dataclasses import replace

import numpy as np
import pytest

from multiphase_mps.errors import SimulationUnstable
from multiphase_mps.operators import MATERIAL
from multiphase_mps.run import prepare


def column():
    sim = prepare("hydrostatic", {"l0": "0.02", "end_time": "0.5", "settle_time": "0.1"})[2]
    for _ in range(3):
        sim.step()
    return sim


def deepest_particle(sim):
    a = sim.state.arrays
    rows = np.flatnonzero(a["kind"] == MATERIAL)
    return rows[np.argmin(a["x"][rows, -1])]


def spoil_nan(sim, i):
    sim.state.arrays["v"][i, 0] = np.nan


def spoil_speed(sim, i):
    sim.state.arrays["v"][i, -1] = 50.0 * sim.scene.velocity_scale


def spoil_crowd(sim, i):
    a = sim.state.arrays
    rows = np.flatnonzero(a["kind"] == MATERIAL)
    centre = a["x"][i]
    near = rows[np.argsort(np.linalg.norm(a["x"][rows] - centre, axis=1))[1:4]]
    a["x"][near] = centre + 0.05 * sim.l0 * np.arange(1, 4)[:, None]  # three onto one
    a["v"][near] = a["v"][i]


def spoil_courant(sim, i):
    a = sim.state.arrays
    rows = np.flatnonzero(a["kind"] == MATERIAL)
    top = rows[np.argmax(a["x"][rows, -1])]  # free to fly: no neighbour above to slow it
    # as a fixed dt past the limit would (--unsafe-dt); an adaptive step would be retried with
    # half its length first (tests/engine/test_step_retry.py)
    sim.state.dt *= 3.0
    sim.cfg = replace(sim.cfg, dt=sim.state.dt)
    a["v"][top, -1] = 1.5 * sim.l0 / sim.state.dt  # 1.5 l0 in one step, below 5 U


def spoil_domain(sim, i):
    lo, hi = sim.scene.domain
    sim.state.arrays["x"][i] = lo - 2.0 * sim.l0  # under the tank: through the floor


def spoil_wall(sim, i):
    s_lo, s_hi = sim.solids()[0]
    sim.state.arrays["x"][i] = 0.5 * (s_lo + s_hi)
    sim.state.arrays["v"][i] = 0.0


def spoil_ppe(sim, i):
    sim.ppe.maxiter = 1


@pytest.mark.parametrize("spoil, check, names_particles", [
    (spoil_nan, "nan", True), (spoil_speed, "speed", True), (spoil_crowd, "number_density", True),
    (spoil_courant, "courant", True),
    (spoil_domain, "domain", True), (spoil_wall, "wall", True), (spoil_ppe, "ppe", False),
])
def test_each_check_stops_the_step_and_keeps_the_last_good_state(spoil, check, names_particles):
    sim = column()
    i = deepest_particle(sim)
    pid = int(sim.state.arrays["id"][i])
    spoil(sim, i)
    before = sim.state.copy()
    with pytest.raises(SimulationUnstable) as info:
        sim.step()
    e = info.value
    assert e.check == check, str(e)
    assert e.step == before.step + 1 and e.time == pytest.approx(before.time + before.dt)
    assert e.limit and e.detail
    if names_particles:
        assert e.particle_ids and (check in ("number_density", "courant") or pid in e.particle_ids)
    # rolled back: the state is the one the failed step started from
    assert sim.state.step == before.step and sim.state.time == before.time
    for k in ("x", "v", "p", "id"):
        assert np.array_equal(sim.state.arrays[k], before.arrays[k], equal_nan=True), k


def test_a_healthy_column_passes_every_check():
    sim = column()
    for _ in range(20):
        sim.step()
    a = sim.state.arrays
    rows = a["kind"] == MATERIAL
    # far from every bound: n within 1 % of n0 (measured 1.0017 n0 after 20 steps) against the
    # collapse check's 1.5 n0, speeds a hundredth of U (measured 0.0095 U) against its 5 U
    assert a["n"][rows].max() < 1.01 * sim.lattice.n0
    assert np.linalg.norm(a["v"][rows], axis=1).max() < 0.02 * sim.scene.velocity_scale


def test_a_particle_thrown_over_the_wall_escapes_and_the_run_goes_on():
    sim = column()
    a = sim.state.arrays
    i = deepest_particle(sim)
    pid = int(a["id"][i])
    lo, hi = sim.scene.domain
    n_before = sim.state.n
    e_before = sum(sim._energies())
    a["x"][i] = [hi[0] + sim.l0, sim.scene.escape_above + 0.05]  # beside the tank, above its walls
    a["v"][i] = [1.0, 0.0]
    sim.state.ledger["initial_energy"] += sum(sim._energies()) - e_before  # the work of the throw
    ke = 0.5 * 1.0 / a["inv_mass"][i]
    pe = -float(a["x"][i] @ sim.gravity) / a["inv_mass"][i]
    sim.step()
    assert sim.state.n == n_before - 1 and pid not in sim.state.arrays["id"]
    assert sim.state.ledger["escaped"] == 1 and sim.state.extra["escaped"][0][0] == pid
    # its energy leaves with it: the ledger holds it, so the budget still closes
    assert abs(sim.state.ledger["escaped_energy"] - (ke + pe)) < 0.05 * abs(ke + pe)


def test_errors_cross_process_boundaries():
    """A sweep or benchmark runs cells in a process pool: its errors must pickle."""
    import pickle

    from multiphase_mps.errors import InputError

    e = pickle.loads(pickle.dumps(InputError("l0", "got 5 m: allowed (0, 1] m")))
    assert (e.field, e.message) == ("l0", "got 5 m: allowed (0, 1] m")
    u = pickle.loads(pickle.dumps(SimulationUnstable("speed", 3, 0.1, [4, 5], "|u| <= 1", "2 m/s")))
    assert u.as_dict() == SimulationUnstable("speed", 3, 0.1, [4, 5], "|u| <= 1", "2 m/s").as_dict()


def test_water_over_a_wall_escapes_below_the_wall_top_but_not_through_the_floor():
    """Water that overtops an open tank's wall falls past the wall's outer face below its top
    (cargo_dump: the jet up the 0.3 m wall); out through a side it escapes, under the floor it is
    a blow-up."""
    sim = column()
    a = sim.state.arrays
    lo, hi = sim.scene.domain
    i = deepest_particle(sim)
    a["x"][i] = [hi[0] + 0.5 * sim.l0, sim.scene.escape_above - 3.0 * sim.l0]
    a["v"][i] = [0.0, -1.0]
    sim.step()
    assert sim.state.ledger["escaped"] == 1
    j = deepest_particle(sim)
    pid = int(sim.state.arrays["id"][j])
    sim.state.arrays["x"][j] = [hi[0] + 0.5 * sim.l0, lo[1] - sim.l0]
    with pytest.raises(SimulationUnstable) as info:
        sim.step()
    assert info.value.check == "domain" and pid in info.value.particle_ids
