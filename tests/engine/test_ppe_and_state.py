"""The one PPE: AMG-CG agrees with the direct reference; a run's state round-trips and resumes exactly."""
import numpy as np
import pytest

from multiphase_mps.run import prepare
from multiphase_mps.state import RunState


def small(**sets):
    base = {"l0": "0.02", "end_time": "0.5", "settle_time": "0.1"}
    base.update(sets)
    return prepare("hydrostatic", base)[2]


def test_amg_cg_matches_direct_solve():
    sim = small(ppe_rtol="1e-8")  # the solver's agreement at a tight tolerance (a liquid's default is 1e-5)
    for _ in range(3):
        sim.step()
    a = sim.state.arrays
    A, b, rows = sim.ppe.assemble(a["x"], a["v"], a["n"], a["rho"], a["kind"], a["free_surface"],
                                  sim.nl_new, sim.state.dt)
    assert abs(A - A.T).max() < 1e-12 * abs(A).max()  # symmetric
    p_cg = a["p"].copy()
    p_direct = a["p"].copy()
    sim.ppe.solve(a["x"], a["v"], a["n"], a["rho"], a["kind"], a["free_surface"], sim.nl_new,
                  sim.state.dt, p_cg)
    sim.ppe.method = "direct"
    sim.ppe.solve(a["x"], a["v"], a["n"], a["rho"], a["kind"], a["free_surface"], sim.nl_new,
                  sim.state.dt, p_direct)
    assert np.abs(p_cg - p_direct).max() < 1e-6 * np.abs(p_direct).max()


def test_state_roundtrip_and_exact_resume(tmp_path):
    sim = small()
    for _ in range(5):
        sim.step()
    sim.state.save(tmp_path / "s.npz")
    back = RunState.load(tmp_path / "s.npz")
    for k, v in sim.state.arrays.items():
        assert np.array_equal(v, back.arrays[k]) and v.dtype == back.arrays[k].dtype
    assert (back.time, back.step, back.dt) == (sim.state.time, sim.state.step, sim.state.dt)
    for _ in range(5):
        sim.step()
    resumed = prepare("hydrostatic", {"l0": "0.02", "end_time": "0.5", "settle_time": "0.1"})[2]
    resumed.state = back
    for _ in range(5):
        resumed.step()
    for k in ("x", "v", "p", "id"):
        assert np.array_equal(sim.state.arrays[k], resumed.state.arrays[k]), k


def test_density_weight_keeps_the_default_and_grows_with_longer_steps():
    sim = small()
    dt0 = 0.2 * sim.l0 / sim.scene.velocity_scale  # the default step at U
    g0 = sim.gamma_base
    assert g0 == 0.05  # water: the default (config.GAMMA_DEFAULT, chosen from the stability map)
    assert sim.density_gamma(dt0) == g0 and sim.density_gamma(0.3 * dt0) == g0  # default unchanged
    assert abs(sim.density_gamma(2.5 * dt0) - 6.25 * g0) < 1e-12   # (dt / dt0)^2
    assert sim.density_gamma(20 * dt0) == 1.0                     # the pure density source


def test_grains_get_their_own_density_weight():
    """0.02 in a scene with friction: stronger loosens static friction, and from 0.02 on the mu 0.1
    low cargo dump already chokes (config.GAMMA_AFTER_CORRECTION)."""
    grains = prepare("cargo_dump", {"l0": "0.015"})[2]
    assert grains.gamma_base == 0.02
    assert prepare("cargo_dump", {"l0": "0.015", "ppe_gamma": "0.05"})[2].gamma_base == 0.05


def test_ppe_tolerance_is_picked_from_the_scene_unless_given():
    """``ppe_rtol`` None: 1e-5 without grains, 1e-8 with grains (config.rtol_for); a given value
    is kept. The resolved value is what the solver uses and what the summary records."""
    from multiphase_mps.config import GRANULAR_PPE_RTOL, LIQUID_PPE_RTOL

    water = prepare("dam_break", {"l0": "0.01"})[2]
    grains = prepare("dam_break", {"l0": "0.01", "material": "grains_mu02"})[2]
    sand_in_water = prepare("sediment_into_water", {"l0": "0.01"})[2]
    given = prepare("dam_break", {"l0": "0.01", "ppe_rtol": "1e-9"})[2]
    assert (LIQUID_PPE_RTOL, GRANULAR_PPE_RTOL) == (1e-5, 1e-8)
    assert water.cfg.ppe_rtol == water.ppe.rtol == LIQUID_PPE_RTOL
    assert grains.cfg.ppe_rtol == grains.ppe.rtol == GRANULAR_PPE_RTOL
    assert sand_in_water.cfg.ppe_rtol == GRANULAR_PPE_RTOL
    assert given.cfg.ppe_rtol == given.ppe.rtol == 1e-9
    for _ in range(3):  # every solve meets the tolerance it was given
        water.step()
        assert water.ppe.last.converged and water.ppe.last.residual <= 10 * LIQUID_PPE_RTOL
