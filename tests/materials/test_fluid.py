"""The Newtonian fluid plugin: viscosity is a plan term only when nu > 0, and conserves momentum."""
import numpy as np

from multiphase_mps.plan import build_plan
from multiphase_mps.registry import load_material
from multiphase_mps.run import prepare


def test_viscosity_term_only_when_active():
    water = load_material("water")
    assert build_plan([water], 2, 0.01, []).keys() == ["fluid.viscosity"]
    inviscid = load_material("water", {"kinematic_viscosity": 0.0})
    assert build_plan([inviscid], 2, 0.01, []).keys() == []


def test_viscosity_conserves_momentum_between_fluid_particles():
    sim = prepare("hydrostatic", {"l0": "0.02", "end_time": "0.5", "settle_time": "0.1"})[2]
    sim.step()
    a = sim.state.arrays
    rows = np.flatnonzero(a["kind"] == 0)
    inner = rows[np.all((a["x"][rows] > 0.06) & (a["x"][rows] < 0.14), axis=1)]
    rng = np.random.default_rng(2)
    a["v"][:] = 0.0
    a["v"][inner] = rng.normal(size=(len(inner), 2))
    acc = np.zeros_like(a["v"])
    ctx = sim.context(sim.nl_new, sim.state.dt, acc, {"water": rows})
    sim.plan.terms[0].term.run(ctx)
    # the viscous force is antisymmetric between fluid particles far from the walls
    assert np.abs(acc[rows].sum(0)).max() < 1e-9 * np.abs(acc[rows]).max()
    # and it dissipates: sum m v . a <= 0
    assert np.sum(a["v"][rows] * acc[rows]) < 0
