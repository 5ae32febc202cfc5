"""The two pressure-gradient forms on perfect lattices in a hydrostatic field p = rho g (z_top - z).

- interior: both forms give exactly +g (the lattice is symmetric);
- free-surface row (p = 0, the column below it linear): the consistent form's least-squares
  plane gives exactly +g, the one-sided sum only half of it;
- a row displaced sideways by delta in the frozen field: the minimum form pushes it further
  (the sliding-row instability, stiffness +0.18 g/l0 in 2D), the consistent form does not.

Reference: the analytic field; the stiffness figures are those quoted in
multiphase_mps/pressure_gradient.py.
"""
import numpy as np
import pytest

from multiphase_mps.kernel import lattice_constants
from multiphase_mps.neighbors import NeighborList
from multiphase_mps.pressure_gradient import pressure_acceleration

from ..conftest import lattice

RHO, G = 1000.0, 9.81
FORMS = {"consistent": np.array([False, False]), "minimum": np.array([True, False])}


def column(dim, n, shift_row=None, delta=0.0):
    """A lattice n wide and n deep (l0 = 1), the top row flagged surface; optionally the row
    ``shift_row`` below the top moved sideways by ``delta``."""
    x = lattice(dim, n, 1.0)
    top = x[:, -1].max()
    surface = np.isclose(x[:, -1], top)
    p = RHO * G * (top - x[:, -1])  # linear, and p = 0 on the surface row (its Dirichlet value)
    if shift_row is not None:
        x[np.isclose(x[:, -1], top - shift_row), 0] += delta
    L = lattice_constants(dim, 1.0)
    nl = NeighborList(L.re)
    nl.build(x)
    return x, p, surface, L, nl


def accel(x, p, surface, L, nl, form, dest):
    out = np.zeros_like(x)
    n = len(x)
    pressure_acceleration(dest, x, p, np.full(n, RHO), np.zeros(n, np.int8), np.zeros(n, np.int32),
                          FORMS[form], surface, False, nl.start, nl.j, nl.w, L.grad_coef, out)
    return out


def middle(x, depth, n):
    """Particles ``depth`` rows below the top, at least 3 spacings from the sides."""
    top = x[:, -1].max()
    side = np.all((x[:, :-1] > 3.0) & (x[:, :-1] < n - 3.0), axis=1)
    return np.flatnonzero(side & np.isclose(x[:, -1], top - depth))


@pytest.mark.parametrize("form", ["consistent", "minimum"])
def test_interior_gets_exactly_g(dim, form):
    n = 12 if dim == 2 else 8
    x, p, surface, L, nl = column(dim, n)
    dest = middle(x, 4, n)
    out = accel(x, p, surface, L, nl, form, dest)
    expect = np.zeros(dim)
    expect[-1] = G
    assert dest.size and np.allclose(out[dest], expect, rtol=1e-10, atol=1e-9)


def test_surface_row_carries_exactly_its_weight_with_the_plane_fit(dim):
    n = 12 if dim == 2 else 8
    x, p, surface, L, nl = column(dim, n)
    dest = middle(x, 0, n)
    fit = accel(x, p, surface, L, nl, "consistent", dest)
    summed = accel(x, p, surface, L, nl, "minimum", dest)  # p_i = 0 is the minimum: the plain sum
    assert np.allclose(fit[dest, -1], G, rtol=1e-9)
    assert np.allclose(fit[dest, :-1], 0.0, atol=1e-9)
    # the one-sided sum misses the upper half of the support: half the weight
    assert np.allclose(summed[dest, -1] / G, 0.5, rtol=1e-9)


@pytest.mark.parametrize("form,unstable", [("minimum", True), ("consistent", False)])
def test_a_sliding_row_is_pushed_on_only_by_the_minimum_form(form, unstable):
    """Frozen field, 2D, the row 4 below the surface moved by delta: d a_x / d delta [g/l0]."""
    n, delta = 16, 1e-4
    base = column(2, n)
    moved = column(2, n, shift_row=4, delta=delta)
    dest = middle(base[0], 4, n)
    a0 = accel(*base, form, dest)[dest, 0]
    a1 = accel(*moved, form, dest)[dest, 0]
    stiffness = (a1 - a0) / delta / G
    if unstable:
        assert np.allclose(stiffness, 0.18, atol=0.01)
    else:
        assert np.all(stiffness <= 0.0)


def test_surface_plane_fit_is_the_weighted_least_squares_plane(dim):
    """On a jittered lattice with a random pressure field, every row flagged free surface: the
    consistent form's closed-form plane fit against numpy's weighted least squares of
    ``p_j = a + G . r_ij`` over the neighbours (``-G / rho``), and the pair sum where the fit is
    rejected (neighbours spanning too little: ``det(A) < 0.1 prod(diag A)``)."""
    rng = np.random.default_rng(7 + dim)
    n = 9 if dim == 2 else 6
    x = lattice(dim, n, 1.0) + rng.uniform(-0.25, 0.25, size=(n ** dim, dim))
    p = rng.uniform(0.0, 500.0, size=len(x))
    L = lattice_constants(dim, 1.0)
    nl = NeighborList(L.re)
    nl.build(x)
    surface = np.ones(len(x), dtype=bool)
    dest = np.arange(len(x))
    fit = accel(x, p, surface, L, nl, "consistent", dest)
    pair_sum = accel(x, p, np.zeros(len(x), dtype=bool), L, nl, "consistent", dest)
    fitted = 0
    for i in dest:
        js = nl.j[nl.start[i]:nl.start[i + 1]].astype(np.int64)
        w = nl.w[nl.start[i]:nl.start[i + 1]]
        phi = np.column_stack([np.ones(len(js)), x[js] - x[i]])
        A = (phi * w[:, None]).T @ phi
        if abs(np.linalg.det(A)) < 0.1 * np.prod(np.diag(A)):
            np.testing.assert_allclose(fit[i], pair_sum[i], rtol=1e-12, atol=1e-12)
            continue
        sol = np.linalg.solve(A, (phi * w[:, None]).T @ p[js])
        np.testing.assert_allclose(fit[i], -sol[1:] / RHO, rtol=1e-9, atol=1e-9)
        fitted += 1
    assert fitted > 0.9 * len(dest)  # the corners of the cloud may fall back; the rest fit
