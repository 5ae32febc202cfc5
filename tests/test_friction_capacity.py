"""The friction a resting layer can hold, plane by plane (``benchmarks/friction_capacity.py``).

Analytic reference, a square lattice aligned with gravity, R rows above a plane, weights in
rho g, l0 units:
- a grain with m rows above it has p_h = m (Eq. 8 leaves out the grain itself);
- a one-row pair across the plane has p_s = R - 1/2 (Eq. 9);
- the two two-row pairs have p_s = R and R - 1.
The lattice factor weighs the one-row pairs by 2 and each two-row pair by 1 (K = 4). So the plane
holds 4 (R - 1/2) mu rho g l0 against the mu sigma_n = 4 R mu rho g l0 that the coulomb scaling's
K = 4 promises: a ratio of (R - 1/2) / R. The top plane has no two-row pair from above, so 2/4.
"""
import math

import pytest

from tests.benchmark_scripts import load_script


@pytest.fixture(scope="module")
def level_layer():
    """Eq. 9 as written (``overburden = above``), divided by the coulomb scaling's K."""
    return load_script("friction_capacity").plane_ratios(0.0, "coulomb", mu=0.4, rows=10,
                                                         overburden="above")


def test_each_plane_holds_what_eqs_8_and_9_give_a_lattice(level_layer):
    ratios = level_layer["plane_ratio_floor_up"]  # plane k from the floor has R = 10 - k rows above
    for k in range(2, 9):  # clear of the floor's grain-wall pairs
        r = 10 - k
        assert ratios[k] == pytest.approx((r - 0.5) / r, abs=2e-3), k
    assert ratios[9] == pytest.approx(0.5, abs=2e-3)  # the top plane


@pytest.mark.parametrize("tilt", [0.0, 5.0])
def test_the_coulomb_scaling_holds_mu_sigma_n_on_every_interior_plane(tilt):
    """The coulomb scaling's own settings (contact overburden, tent column; session 20): every
    plane clear of the floor and the top holds mu sigma_n, level and on a slope. On
    the slope the column is the vertical one, 1/cos(alpha) of the depth, against sigma_n's
    cos(alpha): 1/cos(5 deg) = 1.004 above the level value. (With Eq. 9 as written and the step
    window the same planes held 0.75 to 1.30 at 5 deg, docs/grains.md; with the tent column at
    20 deg they hold 0.92 to 1.07, the column's top found by a chain that leaves the vertical.)"""
    r = load_script("friction_capacity").plane_ratios(tilt, "coulomb", mu=0.4, rows=10)
    assert (r["overburden"], r["column"]) == ("contact", "tent")
    ratios = r["plane_ratio_floor_up"]
    expected = 1.0 / math.cos(math.radians(tilt))
    for k in range(2, 9):
        # within 0.2 %: measured 1.0000 level and 1.0040 to 1.0048 at 5 deg, so a lost (or
        # doubled) 1/cos factor, 0.4 %, shows
        assert ratios[k] == pytest.approx(expected, abs=2e-3), (k, ratios)


def test_the_contact_overburden_holds_mu_sigma_n_on_every_interior_plane():
    """Half of each grain's own weight on each side of Eq. 9: the one-row pair across the plane
    under R rows carries R, the two two-row pairs R + 1/2 and R - 1/2, so the plane holds 4 R of
    4 R; the top plane 2 x 1 + 1.5 = 3.5 of 4 (no two-row pair from above)."""
    r = load_script("friction_capacity").plane_ratios(0.0, "coulomb", mu=0.4, rows=10,
                                                       overburden="contact")
    ratios = r["plane_ratio_floor_up"]
    for k in range(2, 9):
        assert ratios[k] == pytest.approx(1.0, abs=2e-3), k
    assert ratios[9] == pytest.approx(0.875, abs=2e-3)
