"""Surface tension (multiphase issue): the fluid plugin's inter-particle potential on drops.

Default lane, 2D, l0 = 1 mm, no gravity, 1 s, the paper's sigma = 0.023 N/m (``water_st``).
Measured: a square drop (outline spread 0.117 R) keeps a mean spread of 0.042 to 0.056 R after
settling, one piece; round drops of R = 15 and 25 l0 end at 0.04 to 0.09 R. Inside pressure
57.0 to 57.4 Pa at both radii against the Laplace 1.52 and 0.92 Pa: the potential holds the
fluid with a cohesive pressure of about 56 Pa that does not depend on R (its pull across a
lattice plane, 51.8 Pa, test below), and the R-dependence
(0.61 Pa) is within the run-to-run spread of about 0.3 Pa per drop (see the xfail below).
"""
import functools

import numpy as np
import pytest

from multiphase_mps.run import prepare, simulate


def run(**sets):
    res = simulate("droplet", {k: str(v) for k, v in sets.items()}, out=None, progress=False,
                   log=lambda *a, **k: None)
    assert res.status == "completed", res.diagnostic
    return res.metrics


@functools.lru_cache(maxsize=None)
def round_drop(radius: float) -> dict:
    """The round drop of radius ``radius`` at the defaults, run once for the tests below."""
    return run(radius=radius)


def test_square_drop_rounds_without_breaking_up():
    m = run(shape="square", radius=0.015)
    assert m["outline_spread_initial"] > 0.1          # a square: 0.117 R
    # the time-mean after settling: the outline oscillates, and its spread at the last instant
    # is 0.042 to 0.072 R over runs that differ only by the PPE tolerance (1e-7 to 1e-10), the
    # mean 0.042 to 0.056 R
    assert m["outline_spread_mean"] < 0.6 * m["outline_spread_initial"]
    assert m["pieces"] == 1


@pytest.mark.xfail(strict=True, reason="multiphase issue note: the Kondo potential adds a cohesive "
                   "pressure of about 56 Pa (sigma 0.023 N/m, l0 1 mm) and pressure noise of tens of "
                   "Pa; the absolute inside pressure is 37 to 61 times sigma/R")
def test_round_drop_inside_pressure_is_laplace():
    for radius in (0.015, 0.025):
        m = round_drop(radius)
        assert m["pieces"] == 1
        assert abs(m["pressure_relative_error"]) <= 0.10


def test_cohesive_offset_is_the_potentials_pull_across_a_lattice_plane():
    """The R-independent part of the inside pressure (``laplace_fit`` over the two drops) is the
    potential's attraction across a lattice plane per unit area, 2.25 sigma / l0 = 51.8 Pa here,
    within 15 %: the analytic value counts the pairs of an unrelaxed lattice surface, and the
    fitted offset moves by about 1 Pa between realizations (0.3 Pa per drop, times R/(R2-R1)).
    Measured: 56.5 Pa (9 % above). The analytic value follows from the potential's coefficient
    and the lattice alone, so this pins the offset to its mechanism, not to a fitted constant."""
    from mps_scenarios.droplet import laplace_fit

    drops = [round_drop(r) for r in (0.015, 0.025)]
    fit = laplace_fit([m["radius_equivalent"] for m in drops], [m["inside_pressure"] for m in drops])
    expected = drops[0]["cohesive_pressure_lattice"]
    assert expected == pytest.approx(2.2516 * 0.023 / 0.001, rel=1e-3)
    assert abs(fit["cohesive_pressure"] - expected) <= 0.15 * expected, (fit, expected)


def test_cohesive_pressure_is_the_planar_sum_of_the_pair_forces():
    """cohesive_pressure against the sum written out by hand for the 2D lattice at re = 2.1 l0:
    pairs crossing a plane at |o| = sqrt(2) (two offsets, o_z = 1) and 2 (one, o_z = 2); the pair
    at l0 sits at the potential's maximum and pulls nothing."""
    from mps_materials.fluid import cohesive_pressure, potential_coefficient

    sigma, l0 = 0.023, 0.001
    C = potential_coefficient(sigma, l0, 2)
    force = lambda r: C * (r - 1.0) * (2.1 - r) * l0 ** 2  # noqa: E731  (|P'|, r in l0)
    by_hand = (2 * 1 / np.sqrt(2) * force(np.sqrt(2)) + 4 / 2 * force(2.0)) / l0
    assert cohesive_pressure(sigma, l0, 2) == pytest.approx(by_hand, rel=1e-12)


#: PPE tolerances of the realizations: runs that differ only by solver round-off
REALIZATIONS = ("1e-7", "1e-8", "1e-9", "1e-10")


@pytest.mark.slow
@pytest.mark.xfail(strict=True, reason="multiphase issue note (session 16): the R-dependence of the "
                   "inside pressure is not resolved above the run-to-run spread: over four runs "
                   "that differ only by the PPE tolerance, p(15 l0) - p(25 l0) = 0.18 to 0.89 Pa, "
                   "mean 0.50 Pa with a standard error of 0.16 Pa, against sigma (1/R1 - 1/R2) = "
                   "0.61 Pa; each drop's mean moves by about 0.3 Pa")
def test_laplace_law_holds_for_the_radius_dependent_part():
    """p_in(R1) - p_in(R2) = sigma (1/R1 - 1/R2) within 20 %: the part of the pressure that the
    surface tension makes (the cohesive offset cancels), resolved: the mean over realizations
    that differ only by round-off, with a standard error of at most a tenth of the expected
    difference. (A single pair of runs is a coin toss: it passed at 0.52 Pa in one realization
    and failed at -0.14 Pa in the next, so the test was moved here from the default lane.)"""
    pairs = [(run(radius=0.015, ppe_rtol=tol), run(radius=0.025, ppe_rtol=tol))
             for tol in REALIZATIONS]
    assert all(small["pieces"] == large["pieces"] == 1 for small, large in pairs)
    expected = pairs[0][0]["laplace_pressure"] - pairs[0][1]["laplace_pressure"]
    diffs = np.array([small["inside_pressure"] - large["inside_pressure"] for small, large in pairs])
    standard_error = diffs.std(ddof=1) / np.sqrt(len(diffs))
    assert standard_error <= 0.10 * expected, (diffs, standard_error)
    assert abs(diffs.mean() - expected) <= 0.20 * expected, (diffs, expected)


def test_no_surface_tension_term_without_sigma():
    _mod, _p, sim = prepare("hydrostatic", {})
    assert "fluid.surface_tension" not in sim.plan.keys()
    _mod, _p, sim = prepare("droplet", {})
    assert "fluid.surface_tension" in sim.plan.keys()


def test_capillary_time_step_limit_refuses_a_fixed_dt_past_it():
    from multiphase_mps import InputError

    with pytest.raises(InputError) as e:
        prepare("droplet", {"dt": "0.01"})
    assert "capillary" in str(e.value)


def test_a_coarse_3d_ball_reads_round():
    """The 3D outline is sampled in a slab through the centre at least l0 thick: at R = 8 l0 the
    sector's arc alone (0.065 R, half a spacing) held so few particles that a ball read 0.21 R."""
    from mps_scenarios.droplet import outline_spread

    # a ball cut from a lattice jittered by 0.2 l0: round to within its jitter
    sim = prepare("droplet", {"dim": "3", "l0": "0.001875", "jitter": "0.2"})[2]
    R = sim.scene.info["R"]
    assert R / 0.001875 == pytest.approx(8.0, rel=0.05)
    assert sim.scene.info["initial_spread"] < 0.05      # measured 0.035
    a = sim.state.arrays
    x = a["x"][a["kind"] == 0]
    assert outline_spread(x, 0.0) / R > 0.06             # the arc alone: 0.084
