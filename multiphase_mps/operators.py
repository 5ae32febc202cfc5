"""The shared MPS particle-interaction models, as gather-form numba kernels.

Every kernel takes ``dest`` (the particle indices whose row it writes) and the CSR neighbour list
(``start``, ``nbr``, ``w``); it loops ``prange`` over ``dest`` and writes only row ``i``.

Particle kinds: ``MATERIAL`` (fluid or grain), ``WALL`` (a wall particle that takes part in the
PPE) and ``DUMMY`` (behind the wall layer, counts in the number density only; method.md
section 2 "Walls").

Models (method.md section 1; ``d`` the dimension, ``r_ij = x_j - x_i``):

.. math::

    n_i = \\sum_{j \\ne i} w_{ij}                                         \\quad\\text{(Eq. 5)}

    \\langle \\nabla \\phi \\rangle_i = \\frac{d}{n_0} \\sum_j \\frac{\\phi_j - \\phi_i}{|r_{ij}|^2} r_{ij} w_{ij}

    \\langle \\nabla^2 \\phi \\rangle_i = \\frac{2d}{\\lambda_0 n_0} \\sum_j (\\phi_j - \\phi_i) w_{ij}

    \\langle \\nabla \\cdot u \\rangle_i = \\frac{d}{n_0} \\sum_j \\frac{(u_j - u_i) \\cdot r_{ij}}{|r_{ij}|^2} w_{ij}

The pressure acceleration of the correction step, in the form each material declares (the
consistent form above for fluids, the minimum-pressure form of Koshizuka & Oka 1996 for grains),
is in :mod:`multiphase_mps.pressure_gradient`.
"""
from __future__ import annotations

import numpy as np
from numba import njit, prange

from .kernel import weight_r2
from .periodic import distance2, separation

MATERIAL = 0
WALL = 1
DUMMY = 2


@njit(cache=True, parallel=True)
def refresh_number_density(x, start, nbr, w, re2, n_out, period=None):
    """Recompute the pair weights at the current positions and the number density n_i (Eq. 5).

    Used after the collision model has moved particles slightly since the list was built.
    ``period``: per-axis period of a periodic scene (:mod:`multiphase_mps.periodic`), or None;
    the same in every kernel of this module.
    """
    for i in prange(x.shape[0]):
        s = 0.0
        for k in range(start[i], start[i + 1]):
            j = nbr[k]
            r2 = distance2(x, i, j, period)
            wij = weight_r2(r2, re2)
            w[k] = wij
            s += wij
        n_out[i] = s


@njit(cache=True, parallel=True)
def number_density(start, w, n_out):
    """n_i = sum_j w_ij over all neighbours (walls and dummies included)."""
    for i in prange(n_out.shape[0]):
        s = 0.0
        for k in range(start[i], start[i + 1]):
            s += w[k]
        n_out[i] = s


@njit(cache=True, parallel=True)
def gradient(dest, x, phi, start, nbr, w, grad_coef, out, period=None):
    """<grad phi>_i = d/n0 sum_j (phi_j - phi_i) r_ij / |r_ij|^2 w_ij, for scalar ``phi``."""
    dim = x.shape[1]
    for q in prange(dest.shape[0]):
        i = dest[q]
        for ax in range(dim):
            out[i, ax] = 0.0
        for k in range(start[i], start[i + 1]):
            j = nbr[k]
            r2 = distance2(x, i, j, period)
            f = (phi[j] - phi[i]) / r2 * w[k]
            for ax in range(dim):
                d = separation(x, i, j, ax, period)
                out[i, ax] += f * d
        for ax in range(dim):
            out[i, ax] *= grad_coef


@njit(cache=True, parallel=True)
def laplacian(dest, phi, start, nbr, w, lap_coef, out):
    """<lap phi>_i = 2d/(lambda0 n0) sum_j (phi_j - phi_i) w_ij, for ``phi`` of shape (N, k)."""
    ncomp = phi.shape[1]
    for q in prange(dest.shape[0]):
        i = dest[q]
        for c in range(ncomp):
            out[i, c] = 0.0
        for k in range(start[i], start[i + 1]):
            j = nbr[k]
            for c in range(ncomp):
                out[i, c] += (phi[j, c] - phi[i, c]) * w[k]
        for c in range(ncomp):
            out[i, c] *= lap_coef


@njit(cache=True, inline="always")
def divergence_sum(i, x, u, kind, start, nbr, w, materials_only=False, period=None):
    """sum_j (u_j - u_i).r_ij / |r_ij|^2 w_ij over non-dummy neighbours (times d/n0: <div u>_i);
    over fluid and grain neighbours only if ``materials_only``."""
    dim = x.shape[1]
    s = 0.0
    for k in range(start[i], start[i + 1]):
        j = nbr[k]
        if kind[j] == DUMMY or (materials_only and kind[j] != MATERIAL):
            continue
        r2 = 0.0
        dot = 0.0
        for ax in range(dim):
            d = separation(x, i, j, ax, period)
            r2 += d * d
            dot += (u[j, ax] - u[i, ax]) * d
        s += dot / r2 * w[k]
    return s


@njit(cache=True, parallel=True)
def divergence(dest, x, u, kind, start, nbr, w, grad_coef, out, period=None):
    """<div u>_i = d/n0 sum_j (u_j - u_i).r_ij / |r_ij|^2 w_ij, dummies excluded."""
    for q in prange(dest.shape[0]):
        i = dest[q]
        out[i] = grad_coef * divergence_sum(i, x, u, kind, start, nbr, w, False, period)


@njit(cache=True, parallel=True)
def dynamic_stabilization(dest, x0, v, inv_mass, kind, mat, minimum_of, start, nbr, l_ds, coef, du_max,
                          dt, dv, period=None):
    """Pairwise stabilisation of the particle arrangement (writes ``dv[i]`` only).

    For every pair whose end-of-step distance ``s = |r_ij + dt (u_j - u_i)|`` (``r_ij`` at the
    start of the step ``x0``, ``u`` the corrected velocity) is below ``l_ds``, the normal relative
    velocity that would bring it back to ``l_ds`` within the step, times ``coef`` and capped at
    ``du_max``,

    .. math::  \\Delta u_{ij} = \\min\\bigl(c\\,(l_{DS} - s)/\\Delta t,\\ \\Delta u_{max}\\bigr),

    is shared by inverse mass along ``e = s_ij/|s_ij|`` (``u_i -= m_j/(m_i+m_j) du e``): momentum
    exact, walls (1/m = 0) take none of it, dummies take no part; all pairs see the same velocities
    (Jacobi), so the result does not depend on the particle order. A pair with a particle of a
    material of the minimum-pressure gradient form (``minimum_of[mat]``: the grains, whose pair
    terms repel already) takes no part: measured, with it the cargo dump of grains mu 0.1 (2D
    l0 = 1.5 cm) let out 4.9 % of the fill in 0.15 s against 6.3 % without, and grains sinking
    through water must not be held apart from it.

    Why: it keeps liquid particles apart where the consistent pressure gradient of the fluids
    (:mod:`multiphase_mps.pressure_gradient`) has no pair repulsion, without the uniform repulsion
    ``p_i - p_hat_i`` of the minimum-pressure form, which makes the resting lattice unstable to
    rows sliding past each other. This is the dynamic stabilisation of Tsuruta, Khayyer & Gotoh
    (2013, Comput. Fluids 82:158-164), proposed for that purpose; its distance (l0), share (0.3)
    and cap (3 g dt: nothing in a scene without gravity, see ``SolverConfig``) were set in this
    project on the hydrostatic column and the dam break, not taken from that paper.
    """
    dim = x0.shape[1]
    l2 = l_ds * l_ds
    # the end-of-step positions x0 + dt u once per particle, not once per pair and axis (the
    # same values bit for bit; the pair loop then reads one array instead of two)
    xe = np.empty_like(x0)
    for i in prange(x0.shape[0]):
        for ax in range(dim):
            xe[i, ax] = x0[i, ax] + dt * v[i, ax]
    for q in prange(dest.shape[0]):
        i = dest[q]
        for ax in range(dim):
            dv[i, ax] = 0.0
        if minimum_of[mat[i]]:
            continue
        for k in range(start[i], start[i + 1]):
            j = nbr[k]
            if kind[j] == DUMMY or minimum_of[mat[j]]:
                continue
            s2 = 0.0
            for ax in range(dim):
                d = separation(xe, i, j, ax, period)
                s2 += d * d
            if s2 >= l2 or s2 == 0.0:
                continue
            s = np.sqrt(s2)
            du = coef * (l_ds - s) / dt
            if du > du_max:
                du = du_max
            f = du * inv_mass[i] / (inv_mass[i] + inv_mass[j]) / s
            for ax in range(dim):
                d = separation(xe, i, j, ax, period)
                dv[i, ax] -= f * d


@njit(cache=True, parallel=True)
def free_surface(n, count, kind, n_threshold, count_threshold, out):
    """Free-surface flag by two criteria combined with AND (Lee et al. 2011).

    ``n_i < beta n0`` AND ``count_i < 0.85 N0`` for fluid and grain particles; a wall particle by
    its number density alone. Dummy particles are never in the PPE and are not flagged.

    Why walls by density alone: a wall particle's neighbour count includes the wall and dummy
    particles around it, so the count criterion (made to tell splashes from the bulk) keeps a wall
    particle at the water line an interior row although half its support is dry. Measured on the
    resting column (2D, l0 = 5 mm): such a particle had n = 0.94 n0 and solved to
    p = -0.25 rho g l0, whose pull drove a circulation up the second column from each wall at
    1.5 cm/s, with the Poisson wall rows of the PPE. (With its default Neumann wall rows a
    wall's ``p = 0`` row is decided by its neighbours instead,
    :func:`multiphase_mps.ppe._dirichlet_rows`.)
    """
    for i in prange(n.shape[0]):
        out[i] = kind[i] != DUMMY and n[i] < n_threshold and (count[i] < count_threshold
                                                                or kind[i] == WALL)
