"""Hydrostatic column (foundation issue): pressure against rho g (h - z), no leakage, at rest.

Default lane: coarse (2D l0 = 10 mm, 20 x 20 particles; 3D l0 = 25 mm, 8^3). Slow lane: finer.
"""
import pytest

from multiphase_mps.run import simulate


def run(**sets):
    res = simulate("hydrostatic", {k: str(v) for k, v in sets.items()}, out=None, progress=False,
                   log=lambda *a, **k: None)
    assert res.status == "completed"
    return res.metrics


@pytest.fixture(scope="module")
def coarse_2d():
    return run(l0=0.01)


@pytest.fixture(scope="module")
def coarse_3d():
    return run(dim=3, l0=0.025)


def test_hydrostatic_pressure_within_3_percent(coarse_2d):
    m = coarse_2d
    assert m["pressure"]["samples"] > 100  # averaged over the last 0.5 s
    assert m["pressure"]["rms_relative"] <= 0.03
    assert m["particles_outside_tank"] == 0


def test_hydrostatic_3d_coarse_pressure_is_the_surface_offset_alone(coarse_3d):
    """At 8 layers the l0/2 offset of the surface's p = 0 (multiphase_mps/ppe.py) alone is
    l0/(2h) = 6.25 %, past the 3 % of the default resolution, so the coarse bound comes from the
    recorded convergence run (Neumann wall rows, 3D, RMS against l0/(2h)): 6.27 % / 6.25 % at 8
    across, 4.2 % / 4.17 % at 12, 2.55 % / 2.5 % at 20 (test_hydrostatic_3d_default_resolution).
    Everything but the offset stays within 0.5 % (13.4 % with the former Poisson wall rows)."""
    m = coarse_3d
    h = 0.2  # the scenario's water height: 8 layers of 25 mm
    assert m["pressure"]["samples"] > 100
    assert m["pressure"]["rms_relative"] <= 0.025 / (2 * h) + 0.005
    assert m["particles_outside_tank"] == 0


@pytest.mark.parametrize("case", ["coarse_2d", "coarse_3d"])
def test_hydrostatic_column_at_rest(case, request):
    """Max speed after settling under 1 % of sqrt(g h) (the liquids' consistent gradient and the
    pair stabilisation; before them the inviscid column never rested: 0.18 sqrt(g h) in 2D)."""
    m = request.getfixturevalue(case)
    assert m["max_speed_ratio"] < 0.01


def test_hydrostatic_2d_column_without_the_pair_stabilisation_does_not_rest():
    """ds_distance = 0 switches it off: the consistent gradient alone has no pair repulsion and
    the column does not come to rest (measured: 0.30 sqrt(g h) at l0 = 1 cm, thirty times the
    rest bound); this is why the stabilisation is on by default."""
    res = simulate("hydrostatic", {"l0": "0.01", "ds_distance": "0"}, out=None, progress=False,
                   log=lambda *a, **k: None)
    assert res.status == "completed" and res.metrics["max_speed_ratio"] > 0.1


@pytest.mark.slow
def test_hydrostatic_3d_default_resolution():
    """The foundation issue's bound at the default l0 = 1 cm, 20 x 20 x 20 (measured: 2.55 % RMS,
    max speed 5e-6 sqrt(g h), about 80 s)."""
    m = run(dim=3, l0=0.01)
    assert m["pressure"]["rms_relative"] <= 0.03
    assert m["max_speed_ratio"] < 0.01
    assert m["particles_outside_tank"] == 0


@pytest.mark.slow
def test_hydrostatic_fine_2d():
    m = run(l0=0.005)
    assert m["pressure"]["rms_relative"] <= 0.03
    assert m["particles_outside_tank"] == 0
