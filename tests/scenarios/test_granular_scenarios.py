"""Granular scenarios at coarse resolution (default lane); the default resolutions are slow-lane.

Bounds and the coarse resolutions come from the runs recorded in the issue notes and in
``benchmarks/results/granular_calibration``.
"""
import functools
import math

import numpy as np
import pytest

from multiphase_mps.operators import MATERIAL
from multiphase_mps.run import simulate


def _run(scenario, **overrides):
    res = simulate(scenario, {k: str(v) for k, v in overrides.items()}, out=None, progress=False,
                   log=lambda *a, **k: None)
    assert res.status == "completed", res.diagnostic
    return res


def _front_at(metrics, t):
    ts, xs = np.array(metrics["front"]["t"]), np.array(metrics["front"]["x"])
    return float(xs[np.argmin(np.abs(ts - t))])


@pytest.fixture(scope="module")
def dam_breaks():
    water = _run("dam_break", l0=0.01, end_time=0.5)
    grains = _run("dam_break", material="grains_mu02", l0=0.01, end_time=0.5)
    return water, grains


def test_granular_dam_break_front_stays_far_behind_the_water(dam_breaks):
    water, grains = dam_breaks
    assert grains.sim.plan.keys() == ["granular.accumulated_weight", "granular.friction"]
    # water reaches the far wall (0.6 m) within 0.4 s (paper section 3); the grains do not get
    # past twice the column width
    assert water.metrics["time_to_far_wall"] is not None and water.metrics["time_to_far_wall"] < 0.4
    assert _front_at(grains.metrics, 0.4) < 0.5 * _front_at(water.metrics, 0.4)
    assert _front_at(grains.metrics, 0.5) < 2 * 0.15


@pytest.mark.xfail(strict=True, reason="issue 3 note: with static friction on every pair the column "
                   "keeps a vertical face (slumps at its top only); the paper's dune face is a slope. "
                   "Eq. 10 loads the diagonal pairs across a vertical plane with the column above, so "
                   "a face stands from mu 0.15 at aspect ratios 1, 2 and 4 alike and only its top "
                   "rows, about 1/mu of them, slump (session 29, docs/grains.md)")
def test_granular_dam_break_dune_face_is_a_slope(dam_breaks):
    _, grains = dam_breaks
    dune = grains.metrics["dune"]
    assert dune["angle_mean_deg"] is not None and 15.0 < dune["angle_mean_deg"] < 60.0
    assert _front_at(grains.metrics, 0.5) > 0.15 + 0.05


def test_accumulated_weight_matches_the_ppe_pressure_of_a_resting_granular_layer():
    """Eq. 8 in N/m3 times l0, plus the half cell of the particle itself, is rho g (h - z).

    Within 7.5 % RMS: measured 5.5 % (session 30), most of it a mean offset of +4.9 %: the PPE's
    pressure is lower than the column's weight where friction on the two side walls carries part
    of it, about mu_wall h / W = 0.2 x 0.1 / 0.4 = 5 % at the base of this layer (the PPE's
    pressure is isotropic, so the walls feel the full rho g z). 7.5 % is that share and the PPE's
    2.5 % hydrostatic accuracy in a resting column (README, engine)."""
    res = _run("hydrostatic", material="grains_mu02", l0=0.01, width=0.4, water_height=0.1,
               end_time=0.6, settle_time=0.3)
    a = res.sim.state.arrays
    rows = a["kind"] == MATERIAL
    x, p, ph = a["x"][rows], a["p"][rows], a["accumulated_weight"][rows]
    l0, rho, g = 0.01, 1000.0, 9.81
    deep = x[:, -1] < x[:, -1].max() - 2.5 * l0
    column = ph[deep] * l0 + 0.5 * rho * g * l0
    rel = (column - p[deep]) / p[deep]
    assert np.sqrt(np.mean(rel ** 2)) < 0.075
    assert 0.0 < np.mean(rel) < 0.05 + 0.025  # the column is heavier by the walls' share
    # the layer is at rest: 99th-percentile speed under 0.01 sqrt(g l0) (method.md section 3)
    speed = np.linalg.norm(a["v"][rows], axis=1)
    assert np.percentile(speed, 99) < 0.01 * math.sqrt(g * l0)


def test_water_in_the_cargo_dump_spreads_over_the_whole_floor_and_ends_flat():
    res = _run("cargo_dump", material="water", l0=0.01, end_time=2.5, frame_dt=0.5)
    m = res.metrics
    # the container drains but for a film one particle thick on its ledges (2 x 7 cm x l0: 14
    # particles, 2 % of the fill at l0 = 1 cm)
    assert m["fraction_in_container"] < 0.03
    assert m["floor_coverage"] > 0.95
    # no angle of repose: the free surface is flat within 3 l0 (measured 1.85 l0 after 2.5 s,
    # session 30): a particle surface steps by l0 from bin to bin, and the spread water still
    # carries its waves; the fill spread over the 1 m floor is 0.068 m (6.8 l0) deep
    assert m["surface_range"] < 3 * 0.01


def test_mu_for_a_fluid_is_refused_before_any_compute():
    from multiphase_mps import InputError

    with pytest.raises(InputError) as e:
        simulate("cargo_dump", {"material": "water", "mu": "0.2"}, out=None, progress=False,
                 log=lambda *a, **k: None)
    assert e.value.field == "mu"


def test_parallel_friction_blocks_give_the_same_run_on_one_and_two_threads():
    """``--set friction_blocks=2``: the blocks share no grain, so the dump's state after 0.2 s
    (about 300 steps, the fill flowing out of the orifice) is the same bit for bit whether one
    thread or two sweep them."""
    import numba

    ends = []
    threads = numba.get_num_threads()
    try:
        for n in (1, min(2, threads)):
            numba.set_num_threads(n)
            a = _run("cargo_dump", l0=0.01, end_time=0.2, friction_blocks=2).sim.state.arrays
            order = np.argsort(a["id"])
            ends.append((a["x"][order], a["v"][order]))
    finally:
        numba.set_num_threads(threads)
    (x1, v1), (x2, v2) = ends
    assert np.array_equal(x1, x2) and np.array_equal(v1, v2)
    assert np.abs(v1).max() > 0.1  # the grains were moving: the friction had work to do


@functools.lru_cache(maxsize=None)
def _tilted(mu, tilt, scaling="coulomb", l0=0.01):
    """A layer 10 rows deep and 240 long with a free down-slope face, 1 s. Why so long: the PPE's
    pressure is isotropic, so the face takes the thrust rho g h^2 / 2 of a liquid, which the
    front's basal friction, (mu - sin(alpha)) rho g h per unit length on the tent column, holds
    only over h / (2 (mu - sin(alpha))) = 1.1 m at mu 0.2, 2.5 deg below atan(mu). A 1.2 m layer
    fails from its face backwards into its central third (0.065 m/s there at 8.8 deg); 2.4 m
    rests (0.4 mm/s; session 20)."""
    res = _run("inclined_plane", mu=mu, scaling=scaling, tilt_deg=round(tilt, 3), l0=l0,
               layer_depth=10 * l0, layer_length=240 * l0, floor_length=480 * l0, end_time=1.0)
    return res.metrics


@pytest.mark.parametrize("mu", [
    0.2,
    pytest.param(0.4, marks=[pytest.mark.slow, pytest.mark.xfail(
        strict=True, reason="issue 3 note (session 20): at 19.3 deg the layer fails from its free "
                            "face backwards (the central third creeps at 0.018 m/s in the last "
                            "0.2 s, the face's grains leave at 1.4 m/s): the face's liquid-like "
                            "thrust against a basal margin mu - sin(alpha) of 0.07; at 21.0 and "
                            "21.8 deg the same layer rests")]),
])
def test_coulomb_scaling_holds_the_layer_below_atan_mu_and_lets_it_slide_above(mu):
    """Static threshold with mu as the bulk tan(phi): rest 2.5 deg below atan(mu), slide 2.5 above
    (a transition within 5 deg that brackets atan(mu); the calibration script narrows it)."""
    critical = math.degrees(math.atan(mu))
    below = _tilted(mu, critical - 2.5)
    assert below["state"] == "rest", below["central_p99_speed_last_window"]
    above = _tilted(mu, critical + 2.5)
    assert above["state"] == "sliding"


@functools.lru_cache(maxsize=None)
def _infinite(mu, tilt, dim=2, end_time=1.5):
    """An infinite layer (``periodic=true``): 10 rows deep, a period of 20 rows along the slope
    (3D: 5 across it), no face and no end wall, judged whole over its last 0.2 s."""
    extra = {"depth": 0.05} if dim == 3 else {}
    res = _run("inclined_plane", mu=mu, scaling="coulomb", tilt_deg=round(tilt, 3), l0=0.01,
               layer_depth=0.1, layer_length=0.2, periodic="true", end_time=end_time, dim=dim,
               **extra)
    return res.metrics


@pytest.mark.parametrize("mu, dim", [
    (0.2, 2),
    pytest.param(0.4, 2, marks=[pytest.mark.slow, pytest.mark.xfail(strict=True, reason=(
        "at the layer's own step (session 27) the 2D layer rests at 23.7 deg and the "
        "calibration brackets its threshold at 24.8 to 25.55 deg, 3 to 3.75 deg over atan(mu): "
        "the 2D layer holds past its friction budget (friction_capacity.py), part of it by the "
        "lattice's order (jittered by 0.2 l0 it slides at 24.8 deg)"))]),
    pytest.param(0.2, 3, marks=pytest.mark.slow),
    pytest.param(0.4, 3, marks=pytest.mark.slow),
])
def test_an_infinite_layer_rests_and_slides_within_2_degrees_of_atan_mu(mu, dim):
    """The issue's "with the coulomb scaling the critical tilt is within 2 degrees of atan(mu)",
    on the layer that has no face (the finite layer's face fails first, test above): at rest
    1.5 deg under atan(mu), sliding 1.9 deg over it, so the threshold lies within 2 deg of it.
    Measured at the layer's own step (session 27, C = 0.2 at U = sqrt(2 g depth), period 40
    rows, 2 s; before, the step shrank with the run's length): at mu 0.2 rest at 12.06, sliding
    at 12.81 deg (atan 11.31); at mu 0.4 rest at 24.8, sliding at 25.55 deg (atan 21.80), over
    the 2 deg in 2D (near sin(alpha) = mu, 23.58 deg, as every 2D threshold from mu 0.1 to 0.7),
    while in 3D 23.30 / 24.05; the step's realization moves a threshold by about a degree
    (docs/grains.md, "Session 27")."""
    critical = math.degrees(math.atan(mu))
    below = _infinite(mu, critical - 1.5, dim)
    assert below["state"] == "rest", below["central_p99_speed_last_window"]
    above = _infinite(mu, critical + 1.9, dim)
    assert above["state"] == "sliding", above["central_p99_speed_last_window"]


def test_a_sliding_layer_accelerates_as_coulombs_law_says():
    """Above the threshold (2.5 deg) the central third accelerates at g (sin(alpha) - mu cos(alpha))
    = 0.44 m/s^2: 0.371 measured (sessions 20 and 30; the run of the test above), 15 % short.
    Within 20 %: the 2D layer slides against the friction of a lattice tilted against gravity,
    whose tent column holds mu sigma_n on its planes within 3 % (tests/test_friction_capacity.py),
    plus the thrust of the layer's free faces, which the PPE's isotropic pressure makes a
    liquid's (rho g h^2 / 2 on each face, docs/grains.md). The acceleration is a small difference
    of gravity and friction: 20 % of it is 4.5 % of the friction force."""
    m = _tilted(0.2, math.degrees(math.atan(0.2)) + 2.5)
    assert m["acceleration_measured"] == pytest.approx(m["acceleration_coulomb"], rel=0.20)


def test_a_launched_layer_decelerates_as_coulombs_law_says():
    """The issue's "a sliding block decelerates as Coulomb's law says": below the threshold
    (5 deg against atan(0.2) = 11.3 deg) a layer launched down the slope slows at
    g (sin(alpha) - mu cos(alpha)) = -1.10 m/s^2 until it stops. The fit covers the sliding phase
    only (``LAUNCH_FIT_FLOOR``); 20 % as for the accelerating layer. About 12 s. Measured
    (sessions 20 and 30): -1.27 m/s^2, 15.5 % over; -1.57 with Eq. 8's step window, whose 1.3 grains per row
    on the tilted lattice made the friction stage take -2.27 m/s^2 of the layer's momentum
    against mu g cos(alpha) = 1.96 (docs/grains.md)."""
    res = _run("inclined_plane", mu=0.2, scaling="coulomb", tilt_deg=5, initial_speed=0.5, l0=0.01,
               layer_depth=0.1, layer_length=1.2, floor_length=2.4, end_time=0.6, settle_time=0.02)
    m = res.metrics
    assert m["acceleration_coulomb"] == pytest.approx(9.81 * (math.sin(math.radians(5)) - 0.2 * math.cos(math.radians(5))))
    assert m["acceleration_measured"] == pytest.approx(m["acceleration_coulomb"], rel=0.20)


def test_a_launched_layer_between_smooth_side_walls_decelerates_as_coulombs_law_says_in_3d():
    """The 3D half: a layer 4 l0 wide between side walls that take no friction
    (``side_wall_friction=0``, plane strain), launched as in 2D, 0.6 m long. Measured when written
    (sessions 20 and 30): -1.15 m/s^2 against Coulomb's -1.10, 4.7 % over; with rough side walls
    -2.23, their friction counting too. Within 10 %: the 3D tent column's planes hold mu sigma_n
    within 3 % and the layer's free faces push as in 2D (a smaller share here: 4.7 % against
    15 %). 10 % of the deceleration is 5.6 % of the friction force (20 % in 2D: 11 %); the side
    walls' friction counted fails by far. About 25 s."""
    res = _run("inclined_plane", dim=3, depth=0.04, side_wall_friction=0.0, mu=0.2, scaling="coulomb",
               tilt_deg=5, initial_speed=0.5, l0=0.01, layer_depth=0.1, layer_length=0.6,
               floor_length=1.2, end_time=0.5, settle_time=0.02)
    m = res.metrics
    assert "wall_friction" in res.sim.state.arrays  # the smooth sides are in the run's state
    assert m["acceleration_measured"] == pytest.approx(m["acceleration_coulomb"], rel=0.10)
