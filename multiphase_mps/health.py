"""The per-step health scan of the blow-up detection, in one pass over the material particles.

:meth:`~multiphase_mps.integrator.Simulation._detect` needs, every step, whether any particle is
non-finite, crowded, out of the domain (or thrown over the walls), or inside a solid, and the
largest speed. One numba pass writes a bit per failed check into ``flags`` and the squared speed
into ``speed2``; the Python side only looks further (which particles, how many) when a bit is
set, which is the rare, failing step. The checks and their order are those of ``_detect``.
"""
from __future__ import annotations

import numpy as np
from numba import njit, prange

NONFINITE = 1
CROWDED = 2
OUTSIDE = 4
ESCAPING = 8
IN_WALL = 16


@njit(cache=True, parallel=True)
def scan(rows, x, v, p, n, n_limit, lo, hi, escape_above, solid_lo, solid_hi, margin, flags,
         speed2):
    """Flag bits and squared speed of each material particle ``rows[q]``.

    ``n_limit`` is the crowding bound on the number density; a particle outside ``lo .. hi``
    is ESCAPING if its height is above ``escape_above`` (``inf``: never, a closed scene) or, in
    an open tank (``escape_above`` finite), if it left through a side of the domain above its
    floor, else OUTSIDE; IN_WALL if it lies deeper than ``margin`` inside one of the boxes
    ``solid_lo[k] .. solid_hi[k]``. A side of the domain lies a spacing beyond the walls' outer
    faces, so a particle out through one went over a wall's top: it cannot have gone through the
    wall, where IN_WALL flags it first (a wall is three spacings thick and the Courant bound stops
    a particle that moves one spacing in a step). Water that overtops the 0.3 m tank wall of
    ``cargo_dump`` falls past the wall's outer face below its top, and was wrongly a failure.
    """
    dim = x.shape[1]
    for q in prange(rows.shape[0]):
        i = rows[q]
        f = 0
        s2 = 0.0
        finite = np.isfinite(p[i])
        for ax in range(dim):
            finite = finite and np.isfinite(x[i, ax]) and np.isfinite(v[i, ax])
            s2 += v[i, ax] * v[i, ax]
        if not finite:
            f |= NONFINITE
        if n[i] > n_limit:
            f |= CROWDED
        out = False
        beside = False  # out through a side of the domain, not its floor or top
        for ax in range(dim):
            if x[i, ax] < lo[ax] or x[i, ax] > hi[ax]:
                out = True
                if ax < dim - 1:
                    beside = True
        if out:
            # over a wall: above its top, or out through a side (not under the floor)
            thrown = x[i, dim - 1] > escape_above or (
                beside and escape_above < np.inf and x[i, dim - 1] >= lo[dim - 1])
            f |= ESCAPING if thrown else OUTSIDE
        for k in range(solid_lo.shape[0]):
            inside = True
            for ax in range(dim):
                if not (solid_lo[k, ax] + margin < x[i, ax] < solid_hi[k, ax] - margin):
                    inside = False
                    break
            if inside:
                f |= IN_WALL
                break
        flags[q] = f
        speed2[q] = s2


def solid_boxes(solids, dim: int) -> tuple[np.ndarray, np.ndarray]:
    """The walls' solid boxes as two (k, dim) arrays for :func:`scan`."""
    if not solids:
        return np.zeros((0, dim)), np.zeros((0, dim))
    return (np.array([np.asarray(s_lo, float) for s_lo, _ in solids]),
            np.array([np.asarray(s_hi, float) for _, s_hi in solids]))
