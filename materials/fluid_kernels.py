"""Numba kernels of the Newtonian-fluid terms (arrays in, arrays out; no classes)."""
from __future__ import annotations

from numba import njit, prange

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
            if kind[j] == MATERIAL:
                nuj = nu[mat[j]]
                s = nui + nuj
                nuij = 2.0 * nui * nuj / s if s > 0.0 else 0.0
            else:
                nuij = nui
            f = lap_coef * nuij * w[k]
            for ax in range(dim):
                acc[i, ax] += f * (v[j, ax] - v[i, ax])
