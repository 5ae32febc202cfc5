"""Numba kernels of the Newtonian-fluid terms (arrays in, arrays out; no classes)."""
from __future__ import annotations

import numpy as np
from numba import njit, prange

from multiphase_mps.periodic import distance2, separation

MATERIAL = 0
DUMMY = 2


@njit(cache=True, parallel=True)
def viscosity_laplacian(dest, v, mat, kind, start, nbr, w, src_mask, nu, lap_coef, acc):
    """acc_i += 2d/(lambda0 n0) sum_j nu_ij (u_j - u_i) w_ij over the source neighbours.

    ``nu`` [m^2/s] is indexed by material; the pair value is the harmonic mean of two fluids'
    viscosities, and the fluid's own against a wall particle (no slip: walls are at rest).
    """
    dim = v.shape[1]
    for q in prange(dest.shape[0]):
        i = dest[q]
        nui = nu[mat[i]]
        for k in range(start[i], start[i + 1]):
            j = nbr[k]
            if kind[j] == DUMMY or not src_mask[mat[j]]:
                continue
            if kind[j] == MATERIAL and mat[j] != mat[i]:
                nuj = nu[mat[j]]
                s = nui + nuj
                nuij = 2.0 * nui * nuj / s if s > 0.0 else 0.0
            else:
                # a wall, or the same fluid (its harmonic mean is its own value): no division per
                # pair; the kernel on the 23.6k dam break 1.49 to 1.18 ms, the same sums here
                # (minima of 100, one process, session 21)
                nuij = nui
            f = lap_coef * nuij * w[k]
            for ax in range(dim):
                acc[i, ax] += f * (v[j, ax] - v[i, ax])


@njit(cache=True, inline="always")
def potential_derivative(r, l0, re):
    """dP/dr of the inter-particle potential of Kondo et al. (2007), ``(r - l0)(r - re)`` [m^2].

    ``P(r) = (r - 3/2 l0 + 1/2 re)(r - re)^2 / 3`` for ``r < re``: its maximum is at the lattice
    spacing ``l0``, so pairs attract between ``l0`` and ``re`` and repel closer than ``l0``.
    """
    return (r - l0) * (r - re)


@njit(cache=True, parallel=True)
def surface_tension_potential(dest, x, mat, kind, start, nbr, coef, l0, re, acc, period=None):
    """acc_i -= coef[m_i] sum_j P'(r_ij) e_ij over material neighbours of i's own material.

    ``coef = C / (rho l0^d)`` [1/(m s^2) per m^2 of P'] turns the pair force ``-C P'(r) e_ij`` into
    an acceleration. The pair force is equal and opposite (same material, same mass), so momentum
    is conserved exactly; only particles of one material attract each other. ``period``: per-axis
    period of a periodic scene, or None (``multiphase_mps.periodic``).
    """
    dim = x.shape[1]
    for q in prange(dest.shape[0]):
        i = dest[q]
        c = coef[mat[i]]
        for k in range(start[i], start[i + 1]):
            j = nbr[k]
            if kind[j] != MATERIAL or mat[j] != mat[i]:
                continue
            r2 = distance2(x, i, j, period)
            r = np.sqrt(r2)
            if r >= re or r == 0.0:
                continue
            f = -c * potential_derivative(r, l0, re) / r
            for ax in range(dim):
                d = separation(x, i, j, ax, period)
                acc[i, ax] += f * d
