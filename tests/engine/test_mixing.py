"""Mixture analysis (multiphase issue) on synthetic arrangements with known answers."""
import math

import numpy as np
import pytest

from multiphase_mps.mixing import flank_laminae, interface, laminae_along_transect, segregation_index


def lattice(nx, nz, l0=1.0):
    i, k = np.meshgrid(np.arange(nx), np.arange(nz), indexing="ij")
    return np.stack([i.ravel() * l0, k.ravel() * l0], axis=1).astype(float)


def test_segregation_index_zero_for_random_one_for_sorted():
    x = lattice(60, 60)
    rng = np.random.default_rng(1)
    random = rng.integers(0, 3, len(x))
    # a random mixture: 0 within the sampling noise (3,600 points, about 0.01)
    assert abs(segregation_index(x, random, 2.1)) < 0.03
    # three bands 20 rows thick: only the pairs across the two band edges are unlike
    bands = (x[:, 1] // 20).astype(int)
    s = segregation_index(x, bands, 2.1)
    assert 0.85 < s < 1.0
    # one population: undefined
    assert math.isnan(segregation_index(x, np.zeros(len(x), int), 2.1))


def test_segregation_index_is_higher_for_thinner_mixing():
    x = lattice(40, 40)
    thick = (x[:, 1] // 8).astype(int) % 3
    thin = (x[:, 1] // 2).astype(int) % 3
    assert segregation_index(x, thick, 2.1) > segregation_index(x, thin, 2.1) > 0.0


def test_laminae_along_a_transect_count_bands_not_noise():
    x = lattice(20, 30)
    bands = (x[:, 1] // 5).astype(int) % 3          # six bands of 5 rows from the bottom
    res = laminae_along_transect(x, bands, origin=[10.0, 29.5], inward=[0.0, -1.0], l0=1.0,
                                 depth=30.0, half_width=3.0)
    assert res["laminae"] == 6
    assert res["sequence"] == [2, 1, 0, 2, 1, 0]
    rng = np.random.default_rng(0)
    noise = rng.integers(0, 3, len(x))
    res = laminae_along_transect(x, noise, origin=[10.0, 29.5], inward=[0.0, -1.0], l0=1.0,
                                 depth=30.0, half_width=3.0)
    assert res["laminae"] <= 2                       # a random mixture: few spurious runs


def test_flank_laminae_follow_a_sloped_flank():
    """Bands parallel to a 30-degree flank are laminae along its normal."""
    x = lattice(80, 40) * 0.5
    slope = math.tan(math.radians(30.0))
    pile = x[x[:, 1] <= slope * x[:, 0] + 1e-9]
    depth_normal = (slope * pile[:, 0] - pile[:, 1]) / math.hypot(1.0, slope)
    labels = (depth_normal // 1.5).astype(int) % 3
    res = flank_laminae(pile, labels, (slope, 0.0), (15.0, 30.0), l0=0.5, depth=9.0)
    assert res["laminae_mean"] == 6


@pytest.mark.parametrize("tilt", [0.0, 5.0])
def test_interface_tilt_and_level(tilt):
    x = lattice(100, 20, 0.01)
    z_int = 0.1 + math.tan(math.radians(tilt)) * (x[:, 0] - 0.5)
    heavy = x[:, 1] < z_int
    res = interface(x, heavy, ~heavy, 0.01)
    assert res["tilt_deg"] == pytest.approx(tilt, abs=0.5)
    assert res["roughness"] < 0.01


def test_layering_disorder_zero_when_layered_two_thirds_when_random():
    from multiphase_mps.mixing import layering_disorder

    x = lattice(50, 30, 0.01)
    assert layering_disorder(x, (x[:, 1] // 0.1).astype(int), 0.01) == 0.0
    inverted = 2 - (x[:, 1] // 0.1).astype(int)     # lightest at the bottom
    assert layering_disorder(x, inverted, 0.01) == pytest.approx(2 / 3, abs=0.01)
    rng = np.random.default_rng(3)
    assert layering_disorder(x, rng.integers(0, 3, len(x)), 0.01) == pytest.approx(2 / 3, abs=0.05)
