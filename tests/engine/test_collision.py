"""The collision model conserves momentum and never raises kinetic energy."""
import numpy as np
import pytest

from multiphase_mps.collision import collide
from multiphase_mps.neighbors import NeighborList


def run(x, v, inv_mass, kind, a=0.97, b=0.2, l0=1.0, dt=0.01):
    nl = NeighborList(2.1 * l0)
    nl.build(x)
    mat = np.zeros(len(x), np.int32)
    mat[kind != 0] = 1
    return collide(x, v, inv_mass, kind, mat, nl.start, nl.j, np.array([a, 0.0]),
                   np.array([b, 0.0]), l0, dt)


def momentum(v, inv_mass):
    m = np.where(inv_mass > 0, 1.0 / np.where(inv_mass > 0, inv_mass, 1.0), 0.0)
    return (m[:, None] * v).sum(0), 0.5 * (m * (v ** 2).sum(1)).sum()


def test_two_particles_head_on():
    x = np.array([[0.0, 0.0], [0.9, 0.0]])
    v = np.array([[1.0, 0.0], [-0.5, 0.0]])
    inv_mass = np.array([1.0, 0.5])
    p0, e0 = momentum(v, inv_mass)
    nc, de = run(x, v, inv_mass, np.zeros(2, np.int8))
    p1, e1 = momentum(v, inv_mass)
    assert nc == 1
    assert np.allclose(p0, p1, atol=1e-14)
    assert e1 < e0 and np.isclose(e0 - e1, de)
    assert np.isclose(v[1, 0] - v[0, 0], 0.2 * 1.5)  # approach speed 1.5 reversed times b


def test_separating_or_distant_pairs_untouched():
    x = np.array([[0.0, 0.0], [0.9, 0.0], [5.0, 0.0], [6.5, 0.0]])
    v = np.array([[-1.0, 0.0], [1.0, 0.0], [1.0, 0.0], [-1.0, 0.0]])
    v0 = v.copy()
    nc, _ = run(x, v, np.ones(4), np.zeros(4, np.int8))
    assert nc == 0 and np.array_equal(v, v0)


def test_random_cloud_of_many_contacts():
    rng = np.random.default_rng(11)
    x = rng.uniform(0, 6, size=(400, 2))
    v = rng.normal(size=(400, 2))
    inv_mass = rng.uniform(0.5, 2.0, size=400)
    p0, e0 = momentum(v, inv_mass)
    nc, de = run(x, v, inv_mass, np.zeros(400, np.int8))
    p1, e1 = momentum(v, inv_mass)
    assert nc > 100
    assert np.allclose(p0, p1, atol=1e-10)
    assert e1 <= e0 + 1e-12
    assert np.isclose(e0 - e1, de)


def test_a_particle_hitting_a_wall_rebounds_with_b_and_the_wall_stays():
    """A wall particle (inverse mass 0) takes no impulse: the fluid particle's normal velocity
    is reversed times b, its tangential one kept."""
    x = np.array([[0.0, 0.4], [0.0, -0.5]])   # 0.9 apart, inside a = 0.97
    v = np.array([[0.3, -1.0], [0.0, 0.0]])
    nc, de = run(x, v, np.array([1.0, 0.0]), np.array([0, 1], np.int8))
    assert nc == 1
    np.testing.assert_allclose(v[0], [0.3, 0.2], atol=1e-14)   # -b times the approach, 1 m/s
    assert np.array_equal(v[1], [0.0, 0.0]) and np.array_equal(x[1], [0.0, -0.5])
    assert de == pytest.approx(0.5 * (1 - 0.2 ** 2) * 1.0)


def test_wall_particles_do_not_move_and_energy_does_not_rise():
    rng = np.random.default_rng(5)
    xw = np.stack([np.arange(20) * 1.0, np.full(20, -0.5)], 1)
    xf = np.stack([rng.uniform(0, 19, 40), rng.uniform(0.0, 0.4, 40)], 1)
    x = np.concatenate([xf, xw])
    v = np.concatenate([rng.normal(size=(40, 2)) - [0, 2.0], np.zeros((20, 2))])
    kind = np.concatenate([np.zeros(40, np.int8), np.ones(20, np.int8)])
    inv_mass = np.concatenate([np.ones(40), np.zeros(20)])
    _, e0 = momentum(v, inv_mass)
    xw0 = x[40:].copy()
    nc, _ = run(x, v, inv_mass, kind)
    _, e1 = momentum(v, inv_mass)
    assert nc > 0 and e1 < e0  # contacts happened (the checks below are not vacuous)
    assert e1 <= e0 + 1e-12
    assert np.array_equal(x[40:], xw0) and np.all(v[40:] == 0)
