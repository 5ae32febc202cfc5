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
the familiar :math:`\\nabla^2 p = \\rho/\\Delta t\\,\\ldots` multiplied by ``1/rho``. The
weight ``gamma`` of the density term is the simulation's for the step
(:meth:`~multiphase_mps.integrator.Simulation.density_gamma`); under its grain rule a row
compressed past a threshold gets a stiffer weight (:meth:`PressureSolver.set_density_weight`).

Walls. The rows of the wall particles are one of two models; a run picks them from its
materials (``SolverConfig.ppe_walls="auto"``, :func:`multiphase_mps.config.wall_rows_for`):
Neumann rows for a scene of liquids, Poisson rows for a scene with grains.

With ``walls="neumann"`` a wall row is the wall's Neumann condition,
``(1/rho) dp/dn = (u* - u_wall) . n / dt``, in pairwise form over its fluid and grain neighbours
only (no wall-wall pair; :func:`_source`); fluid rows leave their wall pairs out of the
divergence (the wall row carries that flux), and a wall is a ``p = 0`` row only when none of its
material neighbours is an interior particle. In one solve on a perfect resting lattice
(u* = -g dt, gamma 0) it gives 0.998 to 0.999 rho g l0 per layer (2D at 10 and 20 across, 3D at
8 and 12 across).

The Neumann row alone does not answer a compression: a particle driven into the wall (the water
dumped from the container in ``cargo_dump`` meets the tank's corner at 2.4 m/s) raises its own
pressure through its density source, but the wall's pressure stays the extrapolation of its
neighbours', lower than the intruder's, and with the liquids' consistent gradient a lower
pressure pulls: measured, a water particle 0.42 l0 above the floor wall layer at 1.5 n0, the
run stopped at 0.34 s. So a wall row also asks that a material neighbour closer than ``l0``
separates at ``wall_gap_rate (l0 - r_ij) / dt`` (a Baumgarte-type position term, the walls'
counterpart of the density source of the material rows): zero on the resting lattice, whose
nearest pairs are ``l0`` apart, and a wall pressure above the intruder's otherwise. With 0.1 (the
default; 0.3 was also stable) the water cargo dump runs its 5 s (2D, l0 = 4.8 mm).

``walls="poisson"`` (Koshizuka et al. 1998; every scene's until session 8, and still that of
scenes with grains, whose minimum-form gradient was validated with it): a wall particle's
row is a Poisson row like a fluid's, and a wall is a ``p = 0`` row when it is flagged free
surface (by its number density alone, :func:`multiphase_mps.operators.free_surface`). Known
defect: the side-wall columns carry vertical flux without a source at their base, so the
discrete solution of a resting column is not the hydrostatic field: the pressure drop per layer
against rho g l0 is 0.93 (2D, 20 across), 0.86 (2D, 10 across), 0.70 (3D, 8 across), 0.78 (3D,
12 across), and in runs the 3D column was 13.4 % RMS low at 8 across (6.3 % with Neumann rows,
all of it the surface offset below).

Free-surface particles are Dirichlet rows (``p = 0``): they stay in the system as decoupled rows
``d_i p_i = 0`` and their columns are dropped from their neighbours' rows, so every non-dummy
particle keeps its unknown while it enters and leaves the surface (which lets the multigrid
hierarchy be reused, :mod:`~multiphase_mps.ppe_reuse`). The ``p = 0`` sits at the surface
particles' centres, half a spacing below the surface of the particle volume, so at rest every
pressure is low by about ``rho g l0/2``: an error of ``l0/(2h)`` against ``rho g (h - z)`` with
``h`` the top particle plus ``l0/2`` (2.5 % at 20 layers), first order in ``l0``. Multiplied by ``-lambda0 n0 / (2d)`` the
system ``A p = b`` is symmetric positive definite and is assembled as CSR straight from the neighbour list (columns sorted, diagonal included), then solved
by CG preconditioned with a Ruge–Stüben algebraic multigrid (hierarchy built by pyamg), the fastest
pairing measured on these machines (``shared/spec/ecosystem.md`` section 3); the CG loop and the
V-cycle run compiled (:mod:`~multiphase_mps.multigrid`), scipy's ``cg`` with pyamg's own cycle being
the reference path. A sparse direct solve is offered as the reference for tests only.
"""
from __future__ import annotations

import time
from dataclasses import dataclass

import numpy as np
import scipy.sparse as sp
import scipy.sparse.linalg as spla
from numba import njit, prange

from .multigrid import VCycle
from .multigrid import preconditioner as multigrid_preconditioner
from .operators import DUMMY, MATERIAL, WALL, divergence_sum
from .periodic import separation

#: the solve methods (:class:`PressureSolver`)
METHODS = ("amg-cg", "amg-cg-scipy", "direct")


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
def _dirichlet_rows(rows, kind, surface, start, nbr, neumann_walls, mirror_surface, out):
    """Which unknowns are ``p = 0`` rows.

    A fluid or grain is one when it is a free-surface particle, unless the surface is the mirror
    (Robin) condition. A wall is one, with Neumann walls, when none of its material neighbours is
    an interior particle (above the water line, or dry); with the wall rows of the Poisson
    equation, when it is flagged free surface like any particle.
    """
    for r in prange(rows.shape[0]):
        i = rows[r]
        if kind[i] == WALL and neumann_walls:
            wet = False
            for k in range(start[i], start[i + 1]):
                j = nbr[k]
                if kind[j] == MATERIAL and not surface[j]:
                    wet = True
                    break
            out[i] = not wet
        elif kind[i] == WALL:
            out[i] = surface[i]
        else:
            out[i] = surface[i] and not mirror_surface


@njit(cache=True, inline="always")
def _coupled(kind, i, j, neumann_walls):
    """Whether the pair i-j enters the operator (no dummy; no wall-wall pair with Neumann walls)."""
    if kind[j] == DUMMY:
        return False
    if neumann_walls and kind[i] == WALL and kind[j] == WALL:
        return False
    return True


@njit(cache=True, parallel=True)
def _row_lengths(rows, unknown_of, dirichlet, kind, neumann_walls, start, nbr, length):
    for r in prange(rows.shape[0]):
        i = rows[r]
        m = 1
        if not dirichlet[i]:
            for k in range(start[i], start[i + 1]):
                j = nbr[k]
                if unknown_of[j] >= 0 and not dirichlet[j] and _coupled(kind, i, j, neumann_walls):
                    m += 1
        length[r] = m


@njit(cache=True, parallel=True)
def _fill_matrix(rows, unknown_of, dirichlet, kind, rho, start, nbr, w, diag_extra, mirror_diag,
                 neumann_walls, indptr, indices, data):
    """Row r (particle i): sum_j c_ij w_ij (p_i - p_j) + diag_extra p_i, columns ascending.

    A ``p = 0`` row is ``d_i p_i = 0`` with ``d_i`` the diagonal its Laplacian row would have
    (so the matrix stays well scaled for the multigrid); a ``p = 0`` neighbour leaves only its
    share on the diagonal, so the matrix stays symmetric. ``mirror_diag[i]`` adds the virtual
    neighbours of a free-surface row (mirror condition).
    """
    for r in prange(rows.shape[0]):
        i = rows[r]
        pos = indptr[r]
        diag_pos = -1
        diag = diag_extra + mirror_diag[i]
        for k in range(start[i], start[i + 1]):
            j = nbr[k]
            if not _coupled(kind, i, j, neumann_walls):
                continue
            cw = 2.0 / (rho[i] + rho[j]) * w[k]
            diag += cw
            if dirichlet[i] or dirichlet[j]:
                continue  # p = 0 row, or p = 0 neighbour: diagonal only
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
def _source(rows, dirichlet, surface, x, u, u_old, n, kind, start, nbr, w, grad_coef, n0, gamma,
            dt, scale, neumann_walls, l0, gap_rate, b, period=None, gamma_stiff=0.0,
            stiffen_from=1.0, stiff_at=2.0):
    """Right-hand side of each row (0 on ``p = 0`` rows).

    Material row: ``-lambda0 n0/(2d) [ (1-gamma)/dt div u* - gamma/dt^2 (n* - n0)/n0 ]``, the
    divergence over its non-dummy neighbours (with Neumann walls: its material neighbours, the
    wall's share being the wall row's flux) and, on a free-surface (mirror) row, without the
    density term (its deficit is the missing virtual neighbours, not a compression).
    Where ``gamma_stiff > gamma``, a row compressed beyond ``stiffen_from`` ((n* - n0)/n0) gets
    a density weight that rises linearly to ``gamma_stiff`` at ``stiff_at`` and stays there
    (:meth:`PressureSolver.set_density_weight`).

    Neumann wall row, over its material neighbours j, the pairwise form of
    ``(1/rho) dp/dn = (u* - u_wall) . n / dt``:
    ``-(1/dt) sum_j w_ij [ (u*_j - u^n_j) . r_ij + ((u^n_j - u_i) . n_i) (r_ij . n_i) ]``: the
    step's explicit change (gravity, viscosity: the body-force term of Adami et al. 2012, whole
    vector, which makes the wall's pressure the hydrostatic extrapolation of its neighbours') and
    the normal part of the approach velocity (no penetration; its tangential part, a fluid
    sliding along the wall, must not set the wall's pressure). ``n_i``: away from the dummies.
    A neighbour closer than ``l0`` adds ``-rate (l0 - |r_ij|)/dt`` to its approach velocity (it
    is asked to separate; ``rate``: ``gap_rate``).
    """
    dim = x.shape[1]
    for r in prange(rows.shape[0]):
        i = rows[r]
        if dirichlet[i]:
            b[r] = 0.0
            continue
        if neumann_walls and kind[i] == WALL:
            # wall normal (into the material): away from the dummies behind the wall layer, or,
            # on a wall without dummies, towards its material neighbours
            nrm = np.zeros(dim)
            for k in range(start[i], start[i + 1]):
                j = nbr[k]
                if kind[j] == DUMMY:
                    for ax in range(dim):
                        nrm[ax] -= separation(x, i, j, ax, period) * w[k]  # x_i - x_j
            nn = 0.0
            for ax in range(dim):
                nn += nrm[ax] * nrm[ax]
            if nn == 0.0:
                for k in range(start[i], start[i + 1]):
                    j = nbr[k]
                    if kind[j] == MATERIAL:
                        for ax in range(dim):
                            d = separation(x, i, j, ax, period)
                            nrm[ax] += d * w[k]
                for ax in range(dim):
                    nn += nrm[ax] * nrm[ax]
            nn = np.sqrt(nn) if nn > 0.0 else 1.0
            s = 0.0
            for k in range(start[i], start[i + 1]):
                j = nbr[k]
                if kind[j] != MATERIAL:
                    continue
                acc = 0.0  # (u*_j - u^n_j) . r_ij: the step's explicit velocity change, whole
                un = 0.0   # (u^n_j - u_i) . n: the approach velocity, normal part only
                rn = 0.0
                r2 = 0.0
                for ax in range(dim):
                    d = separation(x, i, j, ax, period)
                    acc += (u[j, ax] - u_old[j, ax]) * d
                    un += (u_old[j, ax] - u[i, ax]) * nrm[ax] / nn
                    rn += d * nrm[ax] / nn
                    r2 += d * d
                dist = np.sqrt(r2)
                if rn > 0.0 and dist < l0:
                    un -= gap_rate * (l0 - dist) / dt
                s += (acc + un * rn) * w[k]
            b[r] = -s / dt
            continue
        div_u = grad_coef * divergence_sum(i, x, u, kind, start, nbr, w, neumann_walls, period)
        src = (1.0 - gamma) / dt * div_u
        if not surface[i]:
            g = gamma
            if gamma_stiff > gamma:
                deviation = (n[i] - n0) / n0
                if deviation > stiffen_from:
                    g += (gamma_stiff - gamma) * min(1.0, (deviation - stiffen_from)
                                                     / (stiff_at - stiffen_from))
            src -= g / (dt * dt) * (n[i] - n0) / n0  # the order of the unstiffened form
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
        ``"amg-cg"`` (default: CG and the V-cycle compiled, :mod:`~multiphase_mps.multigrid`),
        ``"amg-cg-scipy"`` (the same method through scipy's ``cg`` and pyamg's own cycle, the
        reference path) or ``"direct"`` (sparse LU, a reference for small tests).
    smoother, smoother_blocks
        The multigrid smoother (:data:`~multiphase_mps.multigrid.SMOOTHERS`) and the Gauss–Seidel
        blocks of the compiled V-cycle (1: sequential, as pyamg's).
    walls : str
        ``"neumann"``: a wall row is the Neumann condition, coupled to its material neighbours
        only; ``"poisson"``: the wall row is a Poisson row like a fluid's (Koshizuka et al.
        1998). The module docstring says what each gets right and wrong; the simulation picks
        one per scene.
    spacing, wall_gap_rate : float
        The particle spacing l0 [m] and the share of a wall gap (a material neighbour closer
        than l0 to a wall particle) that a Neumann wall row closes per step (module docstring).
    surface : str
        ``"dirichlet"`` (default): ``p_i = 0``; ``"mirror"``: a free-surface row keeps its
        neighbours and adds virtual ones with ``p_v = -p_i`` for its number-density deficit
        (``p = 0`` half-way, l0/2 above it). Exact for the resting column in one solve (RMS
        0.08 % in 2D, 0.28 % in 3D); in runs (``hydrostatic``, consistent liquid gradient, pair
        stabilisation) 0.11 % RMS in 2D at l0 = 1 cm against 2.7 % with ``"dirichlet"``, but in 3D
        at l0 = 2.5 cm the column no longer rests (max speed 0.024 m/s at 2 s against 0.011):
        kept for study, not the default.
    """

    def __init__(self, lap_coef, grad_coef, n0, gamma=0.01, rtol=1e-8, compressibility=1e-9,
                 method="amg-cg", maxiter=500, walls="neumann", surface="dirichlet", spacing=0.0,
                 wall_gap_rate=0.0, smoother="forward-backward", smoother_blocks=1):
        if method not in METHODS:
            raise ValueError(f"method must be one of {METHODS}, got {method!r}")
        if walls not in ("neumann", "poisson"):
            raise ValueError(f"walls must be 'neumann' or 'poisson', got {walls!r}")
        if surface not in ("mirror", "dirichlet"):
            raise ValueError(f"surface must be 'mirror' or 'dirichlet', got {surface!r}")
        self.walls = walls
        self.spacing = spacing
        self.wall_gap_rate = wall_gap_rate
        self.surface = surface
        self.scale = 1.0 / lap_coef
        self.grad_coef = grad_coef
        self.n0 = n0
        self.gamma = gamma
        self.gamma_stiff = 0.0  # no stiffening (set_density_weight)
        self.stiffen_from, self.stiff_at = 1.0, 2.0
        self.rtol = rtol
        self.compressibility = compressibility
        self.method = method
        self.smoother = smoother
        self.smoother_blocks = int(smoother_blocks)
        self.maxiter = maxiter
        self.last: PPEResult | None = None

    def dirichlet(self, kind, surface, nl):
        """Per particle: whether its row is ``p = 0`` (see :func:`_dirichlet_rows`)."""
        if self.walls == "poisson" and self.surface == "dirichlet":
            return surface  # exactly the free-surface flags: no pass over the particles
        _unknown_of, rows = unknown_numbering(kind)
        out = np.zeros(kind.shape[0], dtype=np.bool_)
        _dirichlet_rows(rows, kind, surface, nl.start, nl.j, self.walls == "neumann",
                        self.surface == "mirror", out)
        return out

    def assemble(self, x, u, n, rho, kind, surface, nl, dt, dirichlet=None, u_old=None):
        """Return (A, b, rows) of the SPD system for the current state (every non-dummy particle
        an unknown, ``p = 0`` ones as ``d_i p_i = 0`` rows)."""
        unknown_of, rows = unknown_numbering(kind)
        m = rows.shape[0]
        neumann = self.walls == "neumann"
        if dirichlet is None:
            dirichlet = self.dirichlet(kind, surface, nl)
        if self.surface == "mirror":
            # virtual neighbours p_v = -p_i for the deficit n0 - n_i of a free-surface material row
            mirror_diag = np.where(surface & (kind == MATERIAL) & ~dirichlet,
                                   2.0 * np.maximum(self.n0 - n, 0.0) / rho, 0.0)
        else:
            mirror_diag = np.zeros(kind.shape[0])
        length = np.empty(m, dtype=np.int64)
        _row_lengths(rows, unknown_of, dirichlet, kind, neumann, nl.start, nl.j, length)
        indptr = np.zeros(m + 1, dtype=np.int64)
        np.cumsum(length, out=indptr[1:])
        nnz = int(indptr[-1])
        indices = np.empty(nnz, dtype=np.int32)
        data = np.empty(nnz, dtype=np.float64)
        diag_extra = self.scale * self.compressibility / (dt * dt)
        _fill_matrix(rows, unknown_of, dirichlet, kind, rho, nl.start, nl.j, nl.w, diag_extra,
                     mirror_diag, neumann, indptr, indices, data)
        if nnz < 2**31:
            indptr = indptr.astype(np.int32)
        A = sp.csr_matrix((data, indices, indptr), shape=(m, m))
        A.has_sorted_indices = True
        b = np.empty(m, dtype=np.float64)
        if u_old is None:  # read by the Neumann wall rows only
            u_old = u
        _source(rows, dirichlet, surface, x, u, u_old, n, kind, nl.start, nl.j, nl.w, self.grad_coef,
                self.n0, self.gamma, dt, self.scale, neumann, self.spacing, self.wall_gap_rate, b,
                nl.period, self.gamma_stiff, self.stiffen_from, self.stiff_at)
        return A, b, rows

    def set_density_weight(self, gamma: float, gamma_stiff: float = 0.0, stiffen_from: float = 1.0,
                           stiff_at: float = 2.0) -> None:
        """The weight ``gamma`` of the density-deviation source for the next solves, and its
        stiffening: a row compressed by more than ``stiffen_from`` (a share of n0) gets a weight
        rising linearly to ``gamma_stiff`` at ``stiff_at`` compression (none where
        ``gamma_stiff <= gamma``). A packing at rest settles at a small compression that a soft
        weight leaves in place, while a jam of the dense stream, a grain pressed onto another, is
        pushed back at the stiff weight (:meth:`~multiphase_mps.integrator.Simulation.density_gamma`
        says why and with which values)."""
        if not 0.0 < stiffen_from < stiff_at:
            raise ValueError(f"need 0 < stiffen_from < stiff_at, got {stiffen_from}, {stiff_at}")
        self.gamma, self.gamma_stiff = gamma, gamma_stiff
        self.stiffen_from, self.stiff_at = stiffen_from, stiff_at

    def solve(self, x, u, n, rho, kind, surface, nl, dt, p, preconditioner=None, u_old=None):
        """Solve for the pressure and write it into ``p`` (surface and dummies get 0).

        ``p`` on entry holds the last pressure, used as the initial guess (warm start).
        ``preconditioner(A, dirichlet) -> (M, seconds)`` (``dirichlet``: the unknowns that are
        surface rows) supplies the multigrid preconditioner (a reused
        hierarchy, :class:`~multiphase_mps.ppe_reuse.HierarchyReuse`); None builds a new one.
        """
        t0 = time.perf_counter()
        dirichlet = self.dirichlet(kind, surface, nl)
        A, b, rows = self.assemble(x, u, n, rho, kind, surface, nl, dt, dirichlet, u_old)
        t1 = time.perf_counter()
        m = rows.shape[0]
        x0 = np.where(dirichlet[rows], 0.0, p[rows])
        iterations = 0
        t_setup = 0.0
        if m == 0:
            sol = x0
        elif self.method == "direct":
            sol = spla.spsolve(A.tocsc(), b)
        else:
            if preconditioner is None:
                ts = time.perf_counter()
                M = multigrid_preconditioner(A, self.smoother, self.smoother_blocks,
                                             compiled=self.method == "amg-cg")
                t_setup = time.perf_counter() - ts
            else:
                M, t_setup = preconditioner(A, dirichlet[rows])
            if isinstance(M, VCycle):
                sol, iterations, _rel, _breakdown = M.cg(A, b, x0, self.rtol, self.maxiter)
            else:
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
        p[dirichlet] = 0.0
        interior = int(m - np.count_nonzero(dirichlet[rows]))
        self.last = PPEResult(interior, iterations, res, converged, t1 - t0, t_setup,
                              t3 - t1 - t_setup)
        return self.last
