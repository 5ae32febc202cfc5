"""MPS weight function and the reference-lattice constants n0, lambda0 and N0.

.. math::

    w(r) = \\left(1 - \\frac{r}{r_e}\\right)^3 \\left(1 + \\frac{r}{r_e}\\right)^3
         = \\left(1 - \\frac{r^2}{r_e^2}\\right)^3 \\quad (0 \\le r < r_e), \\qquad 0 \\text{ otherwise}

(Kim et al., paper Eq. 4; the kernel of Lee et al. 2011). The second form needs no square root,
which is why the kernels below work with squared distances.

``n0`` (Eq. 5 on the initial lattice), ``lambda0`` (the Laplacian's normalisation,
:math:`\\lambda_0 = \\sum r^2 w / \\sum w`) and ``N0`` (the neighbour count) are measured once on a
full interior particle of a square (2D) or cubic (3D) lattice of the same ``l0`` and ``re``, as
method.md section 1 prescribes.

References
----------
Koshizuka S., Oka Y. (1996), Nucl. Sci. Eng. 123:421-434.
Lee B.-H., Park J.-C., Kim M.-H., Hwang S.-C. (2011), Comput. Methods Appl. Mech. Engrg. 200:1113-1125.
"""
from __future__ import annotations

import itertools
from dataclasses import dataclass

import numpy as np
from numba import njit


@njit(cache=True, inline="always")
def weight_r2(r2, re2):
    """Kernel weight from the squared distance ``r2`` [m^2] and squared radius ``re2`` [m^2]."""
    if r2 >= re2:
        return 0.0
    s = 1.0 - r2 / re2
    return s * s * s


def weight(r, re):
    """Vectorised kernel weight ``w(r)`` for NumPy arrays (tests, analysis; not the hot path)."""
    r = np.asarray(r, dtype=float)
    s = np.clip(1.0 - (r / re) ** 2, 0.0, None)
    return np.where(r < re, s**3, 0.0)


@dataclass(frozen=True)
class LatticeConstants:
    """Constants of the MPS operators, measured on the reference lattice.

    Attributes
    ----------
    dim : int
        Space dimension d (2 or 3).
    l0 : float
        Initial particle spacing [m].
    re : float
        Effective radius [m] (``re_factor * l0``).
    n0 : float
        Reference particle number density [-].
    lambda0 : float
        Laplacian normalisation [m^2].
    neighbor_count0 : int
        Neighbours of a full interior particle (N0).
    """

    dim: int
    l0: float
    re: float
    n0: float
    lambda0: float
    neighbor_count0: int

    @property
    def grad_coef(self) -> float:
        """d / n0, the prefactor of the gradient and divergence models (paper Eq. 6)."""
        return self.dim / self.n0

    @property
    def lap_coef(self) -> float:
        """2 d / (lambda0 n0) [1/m^2], the prefactor of the Laplacian model."""
        return 2.0 * self.dim / (self.lambda0 * self.n0)


def lattice_constants(dim: int, l0: float, re_factor: float = 2.1) -> LatticeConstants:
    """Measure n0, lambda0 and N0 around one particle of a perfect square/cubic lattice."""
    if dim not in (2, 3):
        raise ValueError(f"dim must be 2 or 3, got {dim}")
    re = re_factor * l0
    reach = int(np.ceil(re_factor)) + 1
    offsets = np.array(
        [k for k in itertools.product(range(-reach, reach + 1), repeat=dim) if any(k)], dtype=float
    )
    r = np.linalg.norm(offsets, axis=1) * l0
    w = weight(r, re)
    inside = r < re
    n0 = float(w.sum())
    lambda0 = float((r[inside] ** 2 * w[inside]).sum() / n0)
    return LatticeConstants(dim, float(l0), float(re), n0, lambda0, int(inside.sum()))
