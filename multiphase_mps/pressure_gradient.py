"""The pressure acceleration of the correction step, per material (method.md section 2 step 5).

Two forms of the MPS gradient, chosen by each material model (``MaterialModel.pressure_gradient``):

``"minimum"`` (Koshizuka & Oka 1996; method.md section 1, the granular models):

.. math::

    a_i = -\\frac{d}{n_0} \\sum_j \\frac{2}{\\rho_i + \\rho_j}
        \\frac{p_j - \\hat p_i}{|r_{ij}|^2} r_{ij} w_{ij},
    \\qquad \\hat p_i = \\min(p_i, \\min_j p_j).

Every pair term is repulsive, as a cohesionless contact is: grains never pull on each other.

``"consistent"`` (the fluids): the same sum with ``\\hat p_i = p_i`` (the paper's Eq. 6 with the
particle's own value subtracted, exact for a linear field on a full lattice), and on a
free-surface particle ``-c_i G_i``, where ``G_i`` is the gradient of the plane
``p = a + G . (x - x_i)`` fitted by kernel-weighted least squares to the pressures of its
fluid and grain neighbours (the least-squares MPS gradient of Tamai & Koshizuka 2014, Comput.
Part. Mech. 1:277-305, with a free intercept because the particle's own ``p = 0`` is a boundary
value, not a sample of the field) and ``c_i`` the kernel-weighted mean of its pair coefficients.
Wall particles are left out of the fit: their pressure is a boundary row of the PPE, not a sample
of the liquid's field; with them in the fit (and the Neumann wall rows of
:mod:`multiphase_mps.ppe`) the particle diagonal to each corner of a 3D tank was lifted out of
the resting surface (l0 = 2.5 cm: max speed 0.05 m/s at 0.75 s, against 0.011 without them).

Why a fluid does not use the minimum form: ``p_i - \\hat p_i`` is about ``2 rho g l0`` everywhere
in a liquid at rest, a uniform pair repulsion that acts like a pre-stress on the lattice and gives
rows and columns sliding past each other a negative stiffness. For a square lattice in a linear
pressure field (2D, re = 2.1 l0) the frozen-pressure stiffness of one sliding row is
``+0.18 g/l0`` (growth ``sqrt(0.18 g / l0)``, 13 /s at l0 = 1 cm, as measured in the runs); with
``\\hat p_i = p_i`` it is ``-0.02 g/l0`` (stable) below the surface row. The surface row of the
sum form, pushed only from below, keeps ``+0.07 g/l0`` and in a linear field through its own
``p = 0`` carries only half its weight, so the water under it must push harder and its top rows
slide; the least-squares gradient is exact for any one-sided linear field, so the surface row
carries exactly its weight and is neutral. Measured on
the resting column (``hydrostatic``, 2D l0 = 5 mm, with the pair stabilisation): max speed after
1 s 0.13 sqrt(g h) with the minimum form, 0.0009 with this one. What keeps liquid particles
apart instead of ``\\hat p`` is the pair stabilisation of Tsuruta, Khayyer & Gotoh (2013),
:func:`multiphase_mps.operators.dynamic_stabilization`, which was proposed for that purpose.

In the consistent form a negative pressure counts as zero (``max(p, 0)``, as Koshizuka & Oka
1996 set it): without tension in the pair terms nothing pulls liquid particles together.
Measured (``cargo_dump`` of water, 2D l0 = 1 cm, Neumann wall rows): the jet that runs up the
tank wall after the impact had interior pressures down to -475 Pa, and their pull collapsed a pair
(n = 1.5 n0 at t = 0.46 s, the run stopped); with the clamp it completes and spreads flat. The
minimum form needs no clamp: its pair terms are never negative.

The buoyancy correction (:mod:`multiphase_mps.buoyancy`) uses the same ``\\hat p_i``; on a
free-surface particle of the consistent form the least-squares coefficient already gives the
heavier side of an unlike pair ``1/rho_i`` (``heavy_own``), so the correction skips that row.
"""
from __future__ import annotations

import numpy as np
from numba import njit, prange

from .operators import DUMMY, MATERIAL
from .periodic import distance2, nearest_image, separation

#: the forms a material model may declare
GRADIENT_FORMS = ("consistent", "minimum")


@njit(cache=True, inline="always")
def pair_pressure(pj, minimum):
    """A neighbour's pressure in the pair terms: as is in the minimum form, ``max(p_j, 0)`` in the
    consistent (tension-free) form."""
    return pj if (minimum or pj > 0.0) else 0.0


@njit(cache=True, inline="always")
def reference_pressure(i, p, kind, start, nbr, minimum):
    """``p_hat_i``: ``min(p_i, min_j p_j)`` over the non-dummy neighbours if ``minimum``, else
    ``max(p_i, 0)`` (:func:`pair_pressure`)."""
    phat = p[i]
    if not minimum:
        return pair_pressure(phat, minimum)
    for k in range(start[i], start[i + 1]):
        j = nbr[k]
        if kind[j] != DUMMY and p[j] < phat:
            phat = p[j]
    return phat


@njit(cache=True, inline="always")
def _pair_sum(i, x, p, rho, kind, start, nbr, w, phat, minimum, grad_coef, out, period=None):
    dim = x.shape[1]
    for ax in range(dim):
        out[i, ax] = 0.0
    for k in range(start[i], start[i + 1]):
        j = nbr[k]
        if kind[j] == DUMMY:
            continue
        r2 = distance2(x, i, j, period)
        # one division per pair, not two (2/(rho_i + rho_j) and 1/r^2): the correction of the
        # 23.6k-particle dam break 2.01 to 1.83 ms on one thread, 1.93 to 1.60 on two (minima
        # of 100, old and new in one process, session 21)
        f = 2.0 * (pair_pressure(p[j], minimum) - phat) * w[k] / ((rho[i] + rho[j]) * r2)
        for ax in range(dim):
            d = separation(x, i, j, ax, period)
            out[i, ax] -= f * d
    for ax in range(dim):
        out[i, ax] *= grad_coef


@njit(cache=True, inline="always")
def _surface_plane_fit(i, x, p, rho, kind, start, nbr, w, heavy_own, out, period=None):
    """Least-squares plane gradient on a free-surface row; False (row untouched) if ill-posed.

    The fit of ``p = a + G . r`` is written without arrays: the intercept is eliminated, so
    ``G`` solves the weighted covariance system ``C G = c`` with ``C = S_rr - S_r S_r^T / S_0``
    and ``c = S_rp - S_r S_p / S_0`` (the Schur complement of the normal equations), in closed
    form for 2 or 3 unknowns. The same solution as the (d+1)-square normal equations to
    round-off, with no allocation and no LAPACK call per particle. Measured (dam break at 23,618
    particles, 1,198 of them on the surface): the array version took 1.2 ms per step more than
    the plain pair sum on those rows; the correction stage went from 3.21 to 2.70 ms per step
    (``benchmarks/dam_break_speed.py``, session 19).
    """
    dim = x.shape[1]
    s0 = 0.0
    sx = sy = sz = 0.0
    sxx = sxy = sxz = syy = syz = szz = 0.0
    sp = sxp = syp = szp = 0.0
    coef = 0.0
    for k in range(start[i], start[i + 1]):
        j = nbr[k]
        if kind[j] != MATERIAL:  # the liquid's own field only (module docstring)
            continue
        wk = w[k]
        dx = x[j, 0] - x[i, 0]
        dy = x[j, 1] - x[i, 1]
        dz = x[j, 2] - x[i, 2] if dim == 3 else 0.0
        if period is not None:
            dx = nearest_image(dx, period[0])
            dy = nearest_image(dy, period[1])
            if dim == 3:
                dz = nearest_image(dz, period[2])
        pj = pair_pressure(p[j], False)  # tension-free, as the pair sum
        s0 += wk
        sx += wk * dx
        sy += wk * dy
        sz += wk * dz
        sxx += wk * dx * dx
        sxy += wk * dx * dy
        sxz += wk * dx * dz
        syy += wk * dy * dy
        syz += wk * dy * dz
        szz += wk * dz * dz
        sp += wk * pj
        sxp += wk * dx * pj
        syp += wk * dy * pj
        szp += wk * dz * pj
        c_ij = 1.0 / rho[i] if (heavy_own and rho[j] < rho[i]) else 2.0 / (rho[i] + rho[j])
        coef += wk * c_ij
    if s0 <= 0.0:
        return False
    # covariance (Schur complement of the intercept) and right-hand side
    cxx = sxx - sx * sx / s0
    cxy = sxy - sx * sy / s0
    cyy = syy - sy * sy / s0
    bx = sxp - sx * sp / s0
    by = syp - sy * sp / s0
    # the neighbours must span every direction: det(A) over the product of its diagonal (at most
    # 1, Hadamard; det(A) = s0 det(C)) is 0.54 on a flat 2D surface (0.67 in 3D) and 0 for a
    # line of neighbours; a poorly spanned fit (below 0.1: a sparse splash) falls back to the
    # pair sum. Measured (hydrostatic, 2D l0 = 2 cm, lattice jittered by 0.2 l0): max speed after
    # 0.5 s 0.15 to 0.2 m/s with 0.1, up to 0.95 m/s with 1e-3 (only singular fits rejected)
    if dim == 2:
        diag = sxx * syy
        det = cxx * cyy - cxy * cxy
        if diag <= 0.0 or abs(det) < 0.1 * diag:
            return False
        gx = (cyy * bx - cxy * by) / det
        gy = (cxx * by - cxy * bx) / det
        c = coef / s0
        out[i, 0] = -c * gx
        out[i, 1] = -c * gy
        return True
    cxz = sxz - sx * sz / s0
    cyz = syz - sy * sz / s0
    czz = szz - sz * sz / s0
    bz = szp - sz * sp / s0
    diag = sxx * syy * szz
    # adjugate of the symmetric 3x3 C
    a00 = cyy * czz - cyz * cyz
    a01 = cxz * cyz - cxy * czz
    a02 = cxy * cyz - cxz * cyy
    a11 = cxx * czz - cxz * cxz
    a12 = cxy * cxz - cxx * cyz
    a22 = cxx * cyy - cxy * cxy
    det = cxx * a00 + cxy * a01 + cxz * a02
    if diag <= 0.0 or abs(det) < 0.1 * diag:
        return False
    c = coef / s0
    out[i, 0] = -c * (a00 * bx + a01 * by + a02 * bz) / det
    out[i, 1] = -c * (a01 * bx + a11 * by + a12 * bz) / det
    out[i, 2] = -c * (a02 * bx + a12 * by + a22 * bz) / det
    return True


@njit(cache=True, parallel=True)
def pressure_acceleration(dest, x, p, rho, kind, mat, minimum_of, surface, heavy_own, start, nbr,
                          w, grad_coef, out, period=None):
    """``-(1/rho) <grad p>_i`` [m/s^2] for ``i`` in ``dest``, in its material's form.

    ``minimum_of[m]``: material ``m`` uses the minimum form (module docstring); ``surface``: the
    free-surface flags of the step (the consistent form's plane fit there); ``heavy_own``: the
    buoyancy correction is on. Dummy particles take no part. ``period``: per-axis period of a
    periodic scene, or None (:mod:`multiphase_mps.periodic`).
    """
    for q in prange(dest.shape[0]):
        i = dest[q]
        minimum = minimum_of[mat[i]]
        if not minimum and surface[i]:
            if _surface_plane_fit(i, x, p, rho, kind, start, nbr, w, heavy_own, out, period):
                continue
        phat = reference_pressure(i, p, kind, start, nbr, minimum)
        _pair_sum(i, x, p, rho, kind, start, nbr, w, phat, minimum, grad_coef, out, period)
