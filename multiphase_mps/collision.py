"""The collision model of MPS (paper section 2; method.md section 2 step 2).

Two particles closer than ``a l0`` that approach each other exchange normal momentum with
restitution ``b``. For a pair with unit normal :math:`e = r_{ij}/|r_{ij}|` and approach speed
:math:`v_n = (u_j - u_i)\\cdot e < 0`, the impulse

.. math::

    J = \\frac{(1 + b)\\, v_n}{1/m_i + 1/m_j}, \\qquad
    u_i \\mathrel{+}= \\frac{J}{m_i} e, \\quad u_j \\mathrel{-}= \\frac{J}{m_j} e,
    \\quad x \\mathrel{+}= \\Delta t\\, \\Delta u

leaves the approach speed at :math:`-b v_n`: momentum is conserved exactly and the pair's kinetic
energy falls by :math:`\\tfrac12 (1-b^2) v_n^2 / (1/m_i + 1/m_j) \\ge 0`. Walls and dummies have
infinite mass (``1/m = 0``).

The pairs are resolved one after another (a Gauss–Seidel sweep in particle order, deterministic)
rather than all at once: with many simultaneous contacts a Jacobi update can overshoot and raise
the kinetic energy, a sequential sweep of energy-non-increasing pair updates cannot. The sweep is
a serial loop over the close pairs only; it is a small share of a step.

Pair parameters come from the declared mixing rule: the arithmetic mean of the two materials'
``a`` and ``b``; against a wall, the material's own.

References
----------
Koshizuka S., Oka Y. (1996); Lee B.-H. et al. (2011), section 2.4.
"""
from __future__ import annotations

import numpy as np
from numba import njit

from .operators import MATERIAL
from .periodic import separation


@njit(cache=True)
def collide(x, v, inv_mass, kind, mat, start, nbr, dist_l0, restitution, l0, dt, period=None):
    """Apply the collision model in place; returns (pairs that collided, kinetic energy removed [J/m^(3-d)]).

    ``period``: per-axis period of a periodic scene, or None (:mod:`multiphase_mps.periodic`)."""
    dim = x.shape[1]
    ncoll = 0
    de = 0.0
    e = np.empty(dim)
    # no pair collides beyond the largest collision distance: most pairs of the list (re is
    # 2.1 l0, a at most about l0) are passed over before their material's a and b are looked up
    a_max = dist_l0.max() * l0 if dist_l0.shape[0] else 0.0
    a_max2 = a_max * a_max
    for i in range(x.shape[0]):
        if kind[i] != MATERIAL:
            continue
        mi = mat[i]
        for k in range(start[i], start[i + 1]):
            j = nbr[k]
            jm = kind[j] == MATERIAL
            if jm and j < i:
                continue  # a material pair is handled once, from its lower index
            r2 = 0.0
            for ax in range(dim):
                d = separation(x, i, j, ax, period)
                e[ax] = d
                r2 += d * d
            if r2 >= a_max2:
                continue
            if jm:
                mj = mat[j]
                a = 0.5 * (dist_l0[mi] + dist_l0[mj]) * l0
                b = 0.5 * (restitution[mi] + restitution[mj])
            else:
                a = dist_l0[mi] * l0
                b = restitution[mi]
            if r2 >= a * a or r2 == 0.0:
                continue
            r = np.sqrt(r2)
            vn = 0.0
            for ax in range(dim):
                e[ax] /= r
                vn += (v[j, ax] - v[i, ax]) * e[ax]
            if vn >= 0.0:
                continue
            sum_inv = inv_mass[i] + inv_mass[j]
            if sum_inv == 0.0:
                continue
            J = (1.0 + b) * vn / sum_inv
            de += 0.5 * (1.0 - b * b) * vn * vn / sum_inv
            for ax in range(dim):
                du_i = J * inv_mass[i] * e[ax]
                du_j = -J * inv_mass[j] * e[ax]
                v[i, ax] += du_i
                x[i, ax] += dt * du_i
                v[j, ax] += du_j
                x[j, ax] += dt * du_j
            ncoll += 1
    return ncoll, de
