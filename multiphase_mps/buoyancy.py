"""Buoyancy correction of the variable-density pressure gradient (method.md section 2 step 5).

The one PPE and its pressure correction use the pair density ``2/(rho_i + rho_j)`` (flux
continuity across an interface, method.md section 2 step 4). On a particle ``i`` that is heavier
than its neighbours that coefficient is larger than ``1/rho_i``, so an immersed heavy particle is
pushed up too hard. For one grain of density ``rho_s`` in a liquid at rest (``grad p = rho_f g``)
the pressure acceleration is

.. math::  \\frac{2 \\rho_f}{\\rho_s + \\rho_f} g \\quad\\text{instead of}\\quad \\frac{\\rho_f}{\\rho_s} g,

so sand (2650 kg/m3) in water keeps 0.45 g of buoyant weight instead of Archimedes' 0.62 g and
settles about a quarter too slowly in the drag-limited regime.

The correction adds, before the prediction of the next step, the difference between the momentum
equation's own density and the pair density, on the pairs where ``i`` is the heavier particle,
with the pressure of the step before:

.. math::

    \\Delta a_i = -\\frac{d}{n_0} \\sum_{j:\\ \\rho_j < \\rho_i}
        \\left(\\frac{1}{\\rho_i} - \\frac{2}{\\rho_i + \\rho_j}\\right)
        \\frac{p^n_j - \\hat p^n_i}{|r_{ij}|^2} r_{ij} w_{ij}.

With it, the pressure force on ``i`` is ``-(1/rho_i) <grad p>_i`` (exactly Archimedes for an
immersed particle in a resting liquid) while the PPE and the correction keep their symmetric pair
coefficient. Why explicit and in ``u*``: the PPE then projects the corrected prediction, so the
velocity it returns stays divergence-free; changing the coefficient in the correction alone would
break that consistency every step.

Why only on the heavier side: on a light particle next to a heavy liquid (air over water, ratio up
to 1000) ``1/rho_i`` times the heavy side's pressure gradient would give accelerations of order
``rho_heavy/rho_light`` g; the pair density is what keeps such interfaces stable (Hu & Adams 2006;
Khayyer & Gotoh 2013), so the light side keeps it.
"""
from __future__ import annotations

from numba import njit, prange

from .operators import DUMMY
from .periodic import distance2, separation
from .pressure_gradient import pair_pressure, reference_pressure


@njit(cache=True, parallel=True)
def buoyancy_correction(dest, x, p, rho, kind, mat, minimum_of, surface, start, nbr, w, grad_coef,
                        acc, period=None):
    """Add ``Delta a_i`` (module docstring) to ``acc[i]`` for ``i`` in ``dest`` [m/s^2].

    ``p`` is the pressure of the last solve, ``surface`` its free-surface flags and the neighbour
    list the one at the same positions; ``p_hat_i`` is that of the particle's gradient form
    (``minimum_of[mat[i]]``, :mod:`multiphase_mps.pressure_gradient`), and a free-surface row of
    the consistent form is skipped: its least-squares gradient already gives the heavier side
    ``1/rho_i``. Dummy particles take no part. ``period``: per-axis period of a periodic scene,
    or None (:mod:`multiphase_mps.periodic`).
    """
    dim = x.shape[1]
    for q in prange(dest.shape[0]):
        i = dest[q]
        minimum = minimum_of[mat[i]]
        if surface[i] and not minimum:
            continue
        phat = reference_pressure(i, p, kind, start, nbr, minimum)
        for k in range(start[i], start[i + 1]):
            j = nbr[k]
            if kind[j] == DUMMY or rho[j] >= rho[i]:
                continue
            r2 = distance2(x, i, j, period)
            pj = pair_pressure(p[j], minimum)  # as the pressure correction's sum
            f = (1.0 / rho[i] - 2.0 / (rho[i] + rho[j])) * (pj - phat) / r2 * w[k] * grad_coef
            for ax in range(dim):
                d = separation(x, i, j, ax, period)
                acc[i, ax] -= f * d
