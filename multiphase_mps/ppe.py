"""The one pressure Poisson equation shared by every material (method.md section 2, step 4).

All fluid, granular and wall particles take part; dummies do not. With several densities the
operator is :math:`\\nabla\\cdot(\\rho^{-1}\\nabla p)` and the source carries no density:

.. math::

    \\frac{2d}{\\lambda_0 n_0} \\sum_j \\frac{2}{\\rho_i + \\rho_j} (p_j - p_i) w_{ij}
      - \\frac{\\alpha}{\\Delta t^2} p_i
      = \\frac{1 - \\gamma}{\\Delta t} \\langle \\nabla\\cdot u^* \\rangle_i
        - \\frac{\\gamma}{\\Delta t^2} \\frac{n^*_i - n_0}{n_0}

(mixed source of Tanaka & Masunaga 2010 and Lee et al. 2011; the pair coefficient
``2/(rho_i + rho_j)`` keeps the flux continuous across an interface and is the same one that the
correction of step 5 uses; ``alpha`` [1/Pa] is the optional quasi-compressibility of Ikeda et al.
2001 that keeps a closed, surface-free region solvable). With a single density the equation is
the familiar :math:`\\nabla^2 p = \\rho/\\Delta t\\,\\ldots` multiplied by ``1/rho``.

Free-surface particles are Dirichlet rows (``p = 0``): they stay in the system as decoupled rows
``d_i p_i = 0`` and their columns are dropped from their neighbours' rows, so every non-dummy
particle keeps its unknown while it enters and leaves the surface (which lets the multigrid
hierarchy be reused, :mod:`~multiphase_mps.ppe_reuse`). Multiplied by ``-lambda0 n0 / (2d)`` the
system ``A p = b`` is symmetric positive definite and is assembled as CSR straight from the neighbour list (columns sorted, diagonal included), then solved
by CG preconditioned with a Ruge–Stüben algebraic multigrid (pyamg), the fastest pairing measured
on these machines (``shared/spec/ecosystem.md`` section 3). A sparse direct solve is offered as the
reference for tests only.
"""
from __future__ import annotations

import time
from dataclasses import dataclass

import numpy as np
import pyamg
import scipy.sparse as sp
import scipy.sparse.linalg as spla
from numba import njit, prange

from .operators import DUMMY, divergence_sum


@njit(cache=True)
def unknown_numbering(kind):
    """Unknown index of each particle (-1 for a dummy) and the particle of each unknown.

    Every fluid, grain and wall particle is an unknown, free-surface ones included (their rows
    are ``p_i = 0``): the numbering then changes only when particles are added or removed, which
    lets a multigrid hierarchy be reused over several steps (:mod:`~multiphase_mps.ppe_reuse`).
    """
    n = kind.shape[0]
    unknown_of = np.full(n, -1, dtype=np.int64)
    m = 0
    for i in range(n):
        if kind[i] != DUMMY:
            unknown_of[i] = m
            m += 1
    rows = np.empty(m, dtype=np.int64)
    for i in range(n):
        if unknown_of[i] >= 0:
            rows[unknown_of[i]] = i
    return unknown_of, rows


@njit(cache=True, parallel=True)
def _row_lengths(rows, unknown_of, surface, start, nbr, length):
    for r in prange(rows.shape[0]):
        i = rows[r]
        m = 1
        if not surface[i]:
            for k in range(start[i], start[i + 1]):
                j = nbr[k]
                if unknown_of[j] >= 0 and not surface[j]:
                    m += 1
        length[r] = m


@njit(cache=True, parallel=True)
def _fill_matrix(rows, unknown_of, surface, kind, rho, start, nbr, w, diag_extra, indptr, indices,
                 data):
    """Row r (particle i): sum_j c_ij w_ij (p_i - p_j) + diag_extra p_i, columns ascending.

    A free-surface row is ``d_i p_i = 0`` with ``d_i`` the diagonal its Laplacian row would have
    (so the matrix stays well scaled for the multigrid); a surface neighbour's ``p_j = 0`` leaves
    only its share on the diagonal, so the matrix stays symmetric.
    """
    for r in prange(rows.shape[0]):
        i = rows[r]
        pos = indptr[r]
        diag_pos = -1
        diag = diag_extra
        for k in range(start[i], start[i + 1]):
            j = nbr[k]
            if kind[j] == DUMMY:
                continue
            cw = 2.0 / (rho[i] + rho[j]) * w[k]
            diag += cw
            if surface[i] or surface[j]:
                continue  # Dirichlet row, or Dirichlet neighbour p_j = 0: diagonal only
            cj = unknown_of[j]
            if diag_pos < 0 and cj > r:
                diag_pos = pos
                indices[pos] = r
                pos += 1
            indices[pos] = cj
            data[pos] = -cw
            pos += 1
        if diag_pos < 0:
            diag_pos = pos
            indices[pos] = r
        if diag <= 0.0:
            diag = 1.0 / rho[i]  # an isolated particle (always a surface one): any positive value
        data[diag_pos] = diag


@njit(cache=True, parallel=True)
def _source(rows, surface, x, u, n, kind, start, nbr, w, grad_coef, n0, gamma, dt, scale, b):
    """b = -lambda0 n0/(2d) [ (1-gamma)/dt div u* - gamma/dt^2 (n* - n0)/n0 ]; 0 on the surface."""
    for r in prange(rows.shape[0]):
        i = rows[r]
        if surface[i]:
            b[r] = 0.0
            continue
        div_u = grad_coef * divergence_sum(i, x, u, kind, start, nbr, w)
        src = (1.0 - gamma) / dt * div_u - gamma / (dt * dt) * (n[i] - n0) / n0
        b[r] = -scale * src


@dataclass
class PPEResult:
    """Outcome of one pressure solve (kept for diagnostics and the summary)."""

    unknowns: int
    iterations: int
    residual: float
    converged: bool
    t_assembly: float
    t_setup: float
    t_solve: float


class PressureSolver:
    """Assembles and solves the PPE; materials only feed it per-particle density and flags.

    Parameters
    ----------
    lap_coef : float
        2d / (lambda0 n0) [1/m^2].
    grad_coef : float
        d / n0 [-].
    n0 : float
        Reference number density.
    gamma : float
        Weight of the density-deviation source, 0.01 to 0.1 (Lee et al. 2011 use 0.01).
    rtol : float
        Relative residual ||b - A p|| / ||b|| at which CG stops.
    compressibility : float
        Quasi-compressibility alpha [1/Pa] on the diagonal (0 to disable).
    method : str
        ``"amg-cg"`` (default) or ``"direct"`` (sparse LU, a reference for small tests).
    """

    def __init__(self, lap_coef, grad_coef, n0, gamma=0.01, rtol=1e-8, compressibility=1e-9,
                 method="amg-cg", maxiter=500):
        self.scale = 1.0 / lap_coef
        self.grad_coef = grad_coef
        self.n0 = n0
        self.gamma = gamma
        self.rtol = rtol
        self.compressibility = compressibility
        self.method = method
        self.maxiter = maxiter
        self.last: PPEResult | None = None

    def assemble(self, x, u, n, rho, kind, surface, nl, dt):
        """Return (A, b, rows) of the SPD system for the current state (every non-dummy particle
        an unknown, surface ones as ``p_i = 0`` rows)."""
        unknown_of, rows = unknown_numbering(kind)
        m = rows.shape[0]
        length = np.empty(m, dtype=np.int64)
        _row_lengths(rows, unknown_of, surface, nl.start, nl.j, length)
        indptr = np.zeros(m + 1, dtype=np.int64)
        np.cumsum(length, out=indptr[1:])
        nnz = int(indptr[-1])
        indices = np.empty(nnz, dtype=np.int32)
        data = np.empty(nnz, dtype=np.float64)
        diag_extra = self.scale * self.compressibility / (dt * dt)
        _fill_matrix(rows, unknown_of, surface, kind, rho, nl.start, nl.j, nl.w, diag_extra,
                     indptr, indices, data)
        if nnz < 2**31:
            indptr = indptr.astype(np.int32)
        A = sp.csr_matrix((data, indices, indptr), shape=(m, m))
        A.has_sorted_indices = True
        b = np.empty(m, dtype=np.float64)
        _source(rows, surface, x, u, n, kind, nl.start, nl.j, nl.w, self.grad_coef, self.n0,
                self.gamma, dt, self.scale, b)
        return A, b, rows

    def solve(self, x, u, n, rho, kind, surface, nl, dt, p, preconditioner=None):
        """Solve for the pressure and write it into ``p`` (surface and dummies get 0).

        ``p`` on entry holds the last pressure, used as the initial guess (warm start).
        ``preconditioner(A, dirichlet) -> (M, seconds)`` (``dirichlet``: the unknowns that are
        surface rows) supplies the multigrid preconditioner (a reused
        hierarchy, :class:`~multiphase_mps.ppe_reuse.HierarchyReuse`); None builds a new one.
        """
        t0 = time.perf_counter()
        A, b, rows = self.assemble(x, u, n, rho, kind, surface, nl, dt)
        t1 = time.perf_counter()
        m = rows.shape[0]
        x0 = np.where(surface[rows], 0.0, p[rows])
        iterations = 0
        t_setup = 0.0
        if m == 0:
            sol = x0
        elif self.method == "direct":
            sol = spla.spsolve(A.tocsc(), b)
        else:
            if preconditioner is None:
                ts = time.perf_counter()
                M = pyamg.ruge_stuben_solver(A, max_coarse=50).aspreconditioner(cycle="V")
                t_setup = time.perf_counter() - ts
            else:
                M, t_setup = preconditioner(A, surface[rows])
            counter = [0]

            def _count(_xk):
                counter[0] += 1

            sol, _info = spla.cg(A, b, x0=x0, rtol=self.rtol, atol=0.0, maxiter=self.maxiter,
                                 M=M, callback=_count)
            iterations = counter[0]
        t3 = time.perf_counter()
        bnorm = float(np.linalg.norm(b)) if m else 0.0
        res = float(np.linalg.norm(b - A @ sol)) / bnorm if bnorm > 0 else 0.0
        converged = bool(np.all(np.isfinite(sol))) and res <= max(10 * self.rtol, 1e-12) \
            if self.method != "direct" else bool(np.all(np.isfinite(sol)))
        p[:] = 0.0
        p[rows] = sol
        p[surface] = 0.0
        interior = int(m - np.count_nonzero(surface[rows]))
        self.last = PPEResult(interior, iterations, res, converged, t1 - t0, t_setup,
                              t3 - t1 - t_setup)
        return self.last
