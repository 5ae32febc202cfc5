"""Reuse of the PPE's algebraic-multigrid hierarchy over several time steps.

The Ruge–Stüben setup (strength graph, C/F splitting, interpolation, Galerkin coarse operators)
costs about as much as the CG solve it preconditions, every step. Between two steps the
particles move by at most a fraction of ``l0``, so the matrix changes little; what keeps a
hierarchy from being reused is only the numbering. The engine therefore

- numbers every fluid, grain and wall particle as an unknown, free-surface ones included as
  ``p_i = 0`` rows (:func:`~multiphase_mps.ppe.unknown_numbering`), so the system keeps its size
  while particles enter and leave the surface;
- cell-sorts the particle arrays only when the hierarchy is rebuilt, so row ``r`` stays the same
  particle in between.

A reused hierarchy is left exactly as built, a fixed symmetric positive-definite preconditioner,
so CG remains correct. (Swapping its fine level for the current matrix, pyamg's
``change_solve_matrix``, was measured to double the iterations: a hydrostatic column at l0 = 1 cm,
15 instead of 7 after one step, while the untouched hierarchy needed 7 even five steps on.)

When to rebuild is a cost balance counted in CG iterations, so that the decision is
deterministic (a resumed run makes the same ones): a setup costs about :data:`SETUP_COST`
iterations, and each solve with an aged hierarchy needs ``e_k`` iterations more than the first
solve after the build. The mean cost of a cycle of ``L`` solves, ``(SETUP_COST + sum e_k) / L``,
is smallest when the newest excess reaches it, so the hierarchy is rebuilt once
``e_L > (SETUP_COST + sum e_k) / L``. A calm scene (a resting column: about 0.3 extra iterations
after 20 steps) keeps its hierarchy for up to ``max_steps``; a splashing one, whose particles
enter and leave the free surface every step, rebuilds every few steps. It is also rebuilt when
there is none, when particles were added or removed, and, with ``rebuild_on_submerged`` (scenes
with grains, :func:`~multiphase_mps.config.submerged_rule_for`), when a particle that was a
surface row at the build is an interior one now (:meth:`HierarchyReuse.preconditioner`).

Exact resume: the matrix the hierarchy was built from is part of the run state
(:attr:`~multiphase_mps.state.RunState.store`), and the build step, particle count and iteration
counts are in :attr:`~multiphase_mps.state.RunState.extra`. The setup is deterministic, so a
resumed run rebuilds the very same hierarchy and makes the same rebuild decisions as an
uninterrupted one. The same path serves the roll-back of a step that failed detection.
"""
from __future__ import annotations

import time

import numpy as np
import scipy.sparse as sp

from .multigrid import preconditioner as multigrid_preconditioner

KEY = "ppe_hierarchy"
#: cost of one Ruge–Stüben setup in V-cycle-preconditioned CG iterations, measured on the dam
#: break (2D, 2 cores): 37 ms against 3.0 ms per iteration at 23.6k particles, 9.4 ms against
#: 1.0 ms at 5.9k. Remeasured in session 12 (``benchmarks/dam_break_speed.py``, compiled cycle,
#: direct interpolation): 34 ms against 3.2 ms at 23.6k (10.6 iterations), 14 ms against 0.79 ms
#: at 5.9k (18); kept at 10, not retuned
SETUP_COST = 10.0
_ARRAYS = ("data", "indices", "indptr")


class HierarchyReuse:
    """Decides when to rebuild the multigrid hierarchy and hands out its preconditioner.

    Parameters
    ----------
    max_steps : int
        Most steps one hierarchy serves (1: rebuild every step, the plain method).
    setup_cost : float
        Cost of a setup in CG iterations (the module docstring).
    compiled : bool
        Hand out the hierarchy as a compiled :class:`~multiphase_mps.multigrid.VCycle` (the
        default) or as pyamg's own V-cycle operator for scipy's ``cg`` (the reference path).
    smoother : str
        The multigrid smoother (:data:`~multiphase_mps.multigrid.SMOOTHERS`).
    smoother_blocks : int
        Gauss–Seidel blocks of the compiled cycle (:mod:`~multiphase_mps.multigrid`).
    rebuild_on_submerged : bool
        Rebuild as soon as a particle that was a surface row at the build is an interior one
        (:meth:`preconditioner`); False leaves that to the cost balance.
    """

    def __init__(self, max_steps: int = 20, setup_cost: float = SETUP_COST, compiled: bool = True,
                 smoother: str = "forward-backward", smoother_blocks: int = 1,
                 rebuild_on_submerged: bool = True):
        if max_steps < 1:
            raise ValueError("max_steps must be at least 1")
        self.rebuild_on_submerged = bool(rebuild_on_submerged)
        self.max_steps = int(max_steps)
        self.setup_cost = float(setup_cost)
        self.compiled = bool(compiled)
        self.smoother = smoother
        self.smoother_blocks = int(smoother_blocks)
        self._M = None
        self._token = None
        #: hierarchies built in this process (reported in the summary)
        self.builds = 0

    def due(self, state) -> bool:
        """Whether the next solve gets a new hierarchy; decide before the step's cell sort."""
        h = state.extra.get(KEY)
        if self.max_steps == 1 or h is None or h["particles"] != state.n:
            return True
        if state.step - h["step"] >= self.max_steps:
            return True
        if h["solves"] == 0:
            return False
        newest = h["last_iterations"] - h["first_iterations"]
        return newest > (self.setup_cost + h["excess"]) / h["solves"]

    def preconditioner(self, A, dirichlet, state, rebuild: bool):
        """Return (M, seconds): the V-cycle preconditioner for ``A``, new or reused (a
        :class:`~multiphase_mps.multigrid.VCycle`, or with ``compiled=False`` pyamg's operator).

        ``dirichlet`` flags the unknowns that are free-surface (``p = 0``) rows now. The
        hierarchy holds a particle that was a surface row at its build as an isolated point, so
        its coarse levels cannot correct it once it is interior, and CG needs more iterations.
        With ``rebuild_on_submerged`` such a particle forces a rebuild (the rule since commit 7a28def,
        set from one run per case: a dam break's front error at l0 = 0.15/30 read 0.108 against
        0.093 with a rebuild every step, within the 0.068 to 0.111 that round-off alone gives);
        without it the cost balance decides (:func:`~multiphase_mps.config.submerged_rule_for`
        has the measurements over realizations).
        """
        t0 = time.perf_counter()
        h = state.extra.get(KEY)
        if self.rebuild_on_submerged and not rebuild and h is not None \
                and h["unknowns"] == A.shape[0]:
            was_surface = state.store.get(f"{KEY}.surface")
            rebuild = was_surface is None or bool(np.any(was_surface & ~dirichlet))
        if rebuild or h is None or h["unknowns"] != A.shape[0]:
            if self.rebuild_on_submerged:
                state.store[f"{KEY}.surface"] = dirichlet.copy()
            token = h["token"] + 1 if h is not None else 1
            for name in _ARRAYS:
                state.store[f"{KEY}.{name}"] = getattr(A, name).copy()
            state.extra[KEY] = {"token": token, "step": state.step, "particles": state.n,
                                "unknowns": int(A.shape[0]), "solves": 0, "first_iterations": 0,
                                "last_iterations": 0, "excess": 0}
            self._M, self._token = self._build(A), token
            self.builds += 1
        else:
            if self._token != h["token"]:
                # resumed, or a failed step rolled back: the state's matrix, not ours
                A0 = sp.csr_matrix(tuple(state.store[f"{KEY}.{name}"] for name in _ARRAYS),
                                   shape=A.shape)
                self._M, self._token = self._build(A0), h["token"]
        return self._M, time.perf_counter() - t0

    def _build(self, A):
        """The preconditioner of a new hierarchy for ``A``, in the form :meth:`preconditioner`
        hands out."""
        return multigrid_preconditioner(A, self.smoother, self.smoother_blocks, self.compiled)

    @staticmethod
    def record(state, iterations: int) -> None:
        """Note a solve's iteration count for the next :meth:`due`."""
        h = state.extra.get(KEY)
        if h is None:
            return
        if h["solves"] == 0:
            h["first_iterations"] = int(iterations)
        h["solves"] += 1
        h["last_iterations"] = int(iterations)
        h["excess"] += int(iterations) - h["first_iterations"]
