"""The semi-implicit MPS step shared by every material (method.md section 2).

:class:`Simulation` owns the particle state, the plan, the neighbour lists and the one pressure
solve; it knows nothing about particular materials or files. One step:

1. events (a gate removed at its time), cell sort, neighbour list at ``x^n``;
2. PREPARE terms, then EXPLICIT terms and gravity: ``u* = u^n + dt a``, ``x* = x^n + dt u*``;
3. neighbour list at ``x*``, collision model (``x* += dt du``), number density ``n*``, free surface;
4. one PPE for all particles, pressure-gradient correction ``u** = u* - dt <grad p / rho>``;
5. CORRECT terms on ``u**`` (friction and other forces that must see every other force);
   ``u^{n+1}`` is final and ``x^{n+1} = x^n + dt u^{n+1}``;
6. blow-up detection: on failure the state is rolled back to the start of the step (the last good
   state) and :class:`~multiphase_mps.errors.SimulationUnstable` carries the diagnostic.
"""
from __future__ import annotations

import math
import time
from dataclasses import replace

import numpy as np
from numba import njit, prange

from . import health
from . import operators as ops
from .buoyancy import buoyancy_correction
from .collision import collide
from .config import (DENSITY_STIFF_AT, DENSITY_STIFFEN_FROM, GAMMA_AFTER_CORRECTION, GAMMA_DEFAULT,
                     GRAIN_REFERENCE_DEPTH, SolverConfig, check_density_ratio, check_fixed_dt,
                     gamma_rule_for, rtol_for, submerged_rule_for, viscous_dt_limit,
                     wall_rows_for)
from .errors import InputError, SimulationUnstable
from .kernel import lattice_constants
from .neighbors import NeighborList, cell_sort_permutation
from .operators import MATERIAL
from .periodic import as_period, check_period, wrap
from .plan import build_plan
from .ppe import PressureSolver
from .ppe_reuse import HierarchyReuse
from .pressure_gradient import GRADIENT_FORMS, pressure_acceleration
from .scene import Scene
from .state import RunState
from .terms import Context, Stage
from .timing import StageTimer


#: the energy ledger's sums run over this many fixed chunks of the particle rows, in parallel,
#: and add the chunks' partial sums in order: the same floating-point sum on any thread count
#: (a prange reduction into one scalar adds in the order the threads split the loop, so the
#: ledger's kinetic energies differed by 4e-10 between 1 and 2 threads)
LEDGER_CHUNKS = 64


@njit(cache=True, parallel=True)
def _mass_dot(dest, inv_mass, v, a, b):
    """sum_i m_i v_i . (a_i - b_i) over ``dest``, in fixed chunks (``LEDGER_CHUNKS``); ``b`` with no
    rows: none (sum_i m_i v_i . a_i)."""
    n = dest.shape[0]
    dim = v.shape[1]
    minus_b = b.shape[0] > 0
    part = np.zeros(LEDGER_CHUNKS)
    for c in prange(LEDGER_CHUNKS):
        s = 0.0
        for q in range(c * n // LEDGER_CHUNKS, (c + 1) * n // LEDGER_CHUNKS):
            i = dest[q]
            d = 0.0
            for ax in range(dim):
                d += v[i, ax] * ((a[i, ax] - b[i, ax]) if minus_b else a[i, ax])
            s += d / inv_mass[i]
        part[c] = s
    s = 0.0
    for c in range(LEDGER_CHUNKS):
        s += part[c]
    return s


#: ``b`` of :func:`_mass_dot` with no rows: no second field
_NONE = np.zeros((0, 3))


def _kinetic_work(dest, inv_mass, v, a_before, a_after, dt):
    """sum_i m_i v_i . (a_after - a_before)_i dt: the work a term does in the prediction."""
    return _mass_dot(dest, inv_mass, v, a_after, a_before) * dt


def _kinetic_energy(dest, inv_mass, v):
    """sum_i m_i |v_i|^2 / 2 over ``dest`` [J/m in 2D, J in 3D]."""
    return 0.5 * _mass_dot(dest, inv_mass, v, v, _NONE)


@njit(cache=True)
def _potential_energy(dest, inv_mass, x, gravity):
    """-sum_i m_i x_i . g over ``dest`` [J/m in 2D, J in 3D], in one pass: numpy's form
    (``-dot(1/inv_mass[rows], x[rows] @ g)``) made four temporary arrays, and the energy check
    runs it every step."""
    s = 0.0
    dim = x.shape[1]
    for q in range(dest.shape[0]):
        i = dest[q]
        h = 0.0
        for ax in range(dim):
            h += x[i, ax] * gravity[ax]
        s -= h / inv_mass[i]
    return s


@njit(cache=True)
def _predict(dest, gravity, dt, acc, v, x):
    """Step 2 on the material particles ``dest``: ``a += g``, ``u* = u^n + dt a``,
    ``x* = x^n + dt u*`` (method.md section 2; in place). Sequential: at 20k particles a parallel
    region costs more than the loop, which replaced numpy's gathers and scatters of the same
    arithmetic (3 to 4 ms per step at 23.6k particles, the "predict" stage)."""
    dim = x.shape[1]
    for q in range(dest.shape[0]):
        i = dest[q]
        for ax in range(dim):
            acc[i, ax] += gravity[ax]
            v[i, ax] += dt * acc[i, ax]
            x[i, ax] += dt * v[i, ax]


@njit(cache=True)
def _add_scaled(dest, target, rate, dt):
    """``target[i] += dt rate[i]`` for the particles ``dest`` (in place; see :func:`_predict`)."""
    dim = target.shape[1]
    for q in range(dest.shape[0]):
        i = dest[q]
        for ax in range(dim):
            target[i, ax] += dt * rate[i, ax]


@njit(cache=True)
def _advance(dest, x_n, v, dt, x):
    """Step 5's positions ``x^{n+1} = x^n + dt u^{n+1}`` of the particles ``dest`` (in place)."""
    dim = x.shape[1]
    for q in range(dest.shape[0]):
        i = dest[q]
        for ax in range(dim):
            x[i, ax] = x_n[i, ax] + dt * v[i, ax]


@njit(cache=True, parallel=True)
def _wall_density(kind, mat, rho, start, nbr, out):
    """Density of each wall particle: the mean of its material neighbours' (unchanged if none).

    Keeps the PPE pair coefficient 2/(rho_i + rho_j) equal to 1/rho against a wall in contact with
    a single material, whatever the other materials of the scene.
    """
    for i in prange(kind.shape[0]):
        if kind[i] == MATERIAL:
            out[i] = rho[i]
            continue
        s = 0.0
        m = 0
        for k in range(start[i], start[i + 1]):
            j = nbr[k]
            if kind[j] == MATERIAL:
                s += rho[j]
                m += 1
        out[i] = s / m if m > 0 else rho[i]


class Simulation:
    """One run of a scene under a solver configuration (see the module docstring)."""

    def __init__(self, scene: Scene, config: SolverConfig, state: RunState | None = None):
        scene.validate()
        self.scene = scene
        self.cfg = config
        self.dim = scene.dim
        self.l0 = scene.l0
        self.lattice = lattice_constants(scene.dim, scene.l0, config.re_factor)
        self.materials = list(scene.materials)
        self.material_names = tuple(m.name for m in self.materials)
        self.material_index = {n: k for k, n in enumerate(self.material_names)}
        self.wall_index = len(self.materials)
        down = np.zeros(self.dim)
        down[-1] = -1.0
        self.gravity_direction = down if scene.gravity_direction is None else \
            np.asarray(scene.gravity_direction, float)
        self.gravity = scene.gravity * self.gravity_direction
        # a material declared but given no particles takes no part: no term, no field, no limit
        present = {b.material for b in scene.blocks if len(b.x)}
        self.active_materials = [m for m in self.materials if m.name in present]
        check_density_ratio({m.name: m.density for m in self.active_materials})
        densities = {m.density for m in self.active_materials}
        self.multi_density = len(densities) > 1
        for m in self.materials:
            if m.pressure_gradient not in GRADIENT_FORMS:
                raise InputError(f"material {m.name}: pressure_gradient",
                                 f"got {m.pressure_gradient!r}: allowed {', '.join(GRADIENT_FORMS)}")
        # per material index (walls last): the minimum-pressure gradient form
        self.minimum_gradient = np.array([m.pressure_gradient == "minimum" for m in self.materials]
                                         + [False])
        if config.ppe_walls == "auto":
            config = self.cfg = replace(config, ppe_walls=wall_rows_for(self.active_materials))
        if config.ppe_rtol is None:
            config = self.cfg = replace(config, ppe_rtol=rtol_for(self.active_materials))
        if config.ppe_reuse_submerged == "auto":
            config = self.cfg = replace(
                config, ppe_reuse_submerged=submerged_rule_for(self.active_materials))
        # the pair stabilisation acts on pairs of consistent-form particles only: none, none run
        self.stabilized = config.ds_distance > 0.0 and scene.gravity > 0.0 and any(
            m.pressure_gradient == "consistent" for m in self.active_materials)
        engine_terms = ["gravity", "collision", "free_surface", "ppe", "pressure_correction"]
        if self.stabilized:
            engine_terms.append("pair_stabilization")
        if self.multi_density:
            engine_terms.insert(3, "wall_density")
            if config.buoyancy_correction:
                engine_terms.insert(0, "buoyancy_correction")
        self.buoyancy_corrected = self.multi_density and config.buoyancy_correction
        self.plan = build_plan(self.active_materials, self.dim, self.l0, engine_terms)
        self.keep_acc_last = self.plan.reads("acc_last")
        self._energy_supplied = any(pt.term.supplies_energy for pt in self.plan.terms)
        self.nu_max = max((float(m.values.get("kinematic_viscosity", 0.0)) for m in self.active_materials),
                          default=0.0)
        material_limits = {k: v for m in self.active_materials
                           for k, v in m.time_step_limits(self.dim, self.l0).items()}
        check_fixed_dt(config, self.lattice, scene.velocity_scale, self.nu_max,
                       scene.velocity_scale_basis, material_limits)
        # explicit limits of the viscous term and of the materials' own terms
        self.dt_explicit = min([viscous_dt_limit(self.lattice, self.nu_max), *material_limits.values()])
        # the blow-up bound: speed_bound times U, or times the scene's peak speed where its
        # physics accelerates past U without end (Scene.peak_speed)
        self.speed_bound = config.speed_bound * (scene.peak_speed or scene.velocity_scale)
        self.collision_distance = np.array(
            [m.values["collision_distance"] for m in self.materials] + [0.0])
        self.restitution = np.array([m.values["restitution"] for m in self.materials] + [0.0])
        after_correction = any("v" in pt.term.writes for pt in self.plan.stage(Stage.CORRECT))
        self.gamma_base = config.ppe_gamma if config.ppe_gamma is not None else \
            (GAMMA_AFTER_CORRECTION if after_correction else GAMMA_DEFAULT)
        #: how the density weight follows the step (density_gamma): "courant" or "grain"
        g = float(np.linalg.norm(self.gravity))
        self.gamma_rule = gamma_rule_for(config.ppe_gamma_rule, g)
        #: the reference steps of the two rules (density_gamma): the scene's default step, and
        #: (grain rule only) the default step at the grain scale sqrt(2 g D l0)
        self._courant_reference_step = 0.2 * self.l0 / scene.velocity_scale
        self._grain_reference_step = None if self.gamma_rule != "grain" else \
            0.2 * self.l0 / math.sqrt(2.0 * g * GRAIN_REFERENCE_DEPTH * self.l0)
        self.ppe = PressureSolver(self.lattice.lap_coef, self.lattice.grad_coef, self.lattice.n0,
                                  gamma=self.gamma_base, rtol=config.ppe_rtol,
                                  compressibility=config.compressibility, method=config.ppe_method,
                                  walls=config.ppe_walls, surface=config.ppe_surface,
                                  spacing=self.l0, wall_gap_rate=config.ppe_wall_gap_rate,
                                  smoother=config.ppe_smoother,
                                  smoother_blocks=config.ppe_smoother_blocks)
        self.hierarchy = None if config.ppe_method == "direct" else \
            HierarchyReuse(config.ppe_reuse, compiled=config.ppe_method == "amg-cg",
                           smoother=config.ppe_smoother, smoother_blocks=config.ppe_smoother_blocks,
                           rebuild_on_submerged=config.ppe_reuse_submerged == "rebuild")
        #: per-axis period of a periodic scene (0 along the other axes), None if no axis is; the
        #: positions stay unwrapped and every pair kernel takes its separations to the nearest
        #: image (:mod:`multiphase_mps.periodic`)
        self.origin = np.asarray(scene.domain[0], float)
        self.period = as_period(scene.periodic, *scene.domain)
        try:
            check_period(self.period, self.lattice.re)
        except ValueError as exc:
            raise InputError("periodic", f"{exc}: a periodic axis must be longer than 2 re "
                                         f"= {2 * self.lattice.re:g} m") from None
        if self.period is not None:
            for m in self.active_materials:
                if not m.periodic_ready:
                    raise InputError("periodic", f"material {m.name!r} (model {m.model!r}) does not "
                                                 "declare periodic support (MaterialModel."
                                                 "periodic_ready): its pair terms would not see "
                                                 "the pairs across the seam; allowed: a scene that "
                                                 "is not periodic")
        self.nl_old = NeighborList(self.lattice.re, period=self.period, origin=self.origin)
        self.nl_new = NeighborList(self.lattice.re, period=self.period, origin=self.origin)
        #: set by the run loop for a step that ends on a frame: the dummies' rows are built too,
        #: for their number density and neighbour count in the frame (:meth:`_step`)
        self.boundary_rows_due = False
        self.timers = StageTimer()
        self.state = state if state is not None else self._initial_state()
        if self.state.dt == 0.0:
            self.state.dt = self._next_dt(0.0)
        self.collisions = 0
        #: steps taken again with half the step after failing the Courant check (:meth:`step`)
        self.step_retries = 0
        self.ppe_iterations = 0
        self.ppe_max_iterations = 0

    # ------------------------------------------------------------------ set-up

    def _flag_free_surface(self, a: dict, count) -> None:
        """``a["free_surface"]`` from the number density and neighbour counts (method.md section 2)."""
        ops.free_surface(a["n"], count, a["kind"], self.cfg.beta(self.dim) * self.lattice.n0,
                         self.cfg.surface_count_ratio * self.lattice.neighbor_count0,
                         a["free_surface"])

    def _initial_state(self) -> RunState:
        sc = self.scene
        xs, vs, mats, kinds, groups = [], [], [], [], []
        for b in sc.blocks:
            xs.append(b.x)
            vs.append(np.broadcast_to(np.zeros(self.dim) if b.v is None else np.asarray(b.v, float),
                                      b.x.shape))
            mats.append(np.full(len(b.x), self.material_index[b.material], np.int32))
            kinds.append(np.full(len(b.x), MATERIAL, np.int8))
            groups.append(np.full(len(b.x), -1, np.int32))
        for g, w in enumerate(sc.walls):
            xs.append(w.x)
            vs.append(np.zeros_like(w.x))
            mats.append(np.full(len(w.x), self.wall_index, np.int32))
            kinds.append(np.asarray(w.kind, np.int8))
            groups.append(np.full(len(w.x), g, np.int32))
        x = np.ascontiguousarray(np.concatenate(xs).astype(np.float64))
        n = x.shape[0]
        mat = np.concatenate(mats)
        kind = np.concatenate(kinds)
        dens = np.array([m.density for m in self.materials] + [max(m.density for m in self.active_materials)])
        rho = dens[mat].astype(np.float64)
        volume = self.l0 ** self.dim
        inv_mass = np.where(kind == MATERIAL, 1.0 / (rho * volume), 0.0)
        arrays = {
            "id": np.arange(n, dtype=np.int64), "x": x,
            "v": np.ascontiguousarray(np.concatenate(vs).astype(np.float64)),
            "p": np.zeros(n), "n": np.zeros(n), "rho": rho, "inv_mass": inv_mass,
            "mat": mat, "kind": kind, "group": np.concatenate(groups),
            "free_surface": np.zeros(n, np.bool_), "neighbor_count": np.zeros(n, np.int64),
        }
        for name, spec in self.plan.fields.items():
            arrays[name] = spec.allocate(n, self.dim)
        if self.keep_acc_last:
            arrays["acc_last"] = np.zeros_like(x)
        if any(w.friction is not None for w in sc.walls):
            # a factor on the grain-wall friction per particle (1 for materials and plain walls);
            # a scene without one has no such array, so its state is what it was before walls had it
            arrays["wall_friction"] = np.concatenate(
                [np.ones(sum(len(b.x) for b in sc.blocks))] + [w.friction_factors() for w in sc.walls])
        st = RunState(arrays)
        # number density and free-surface flag of the initial state, for the first frame (the
        # flag was 0 everywhere there; the first step sets both again before it uses them)
        self.nl_new.build(x)
        ops.number_density(self.nl_new.start, self.nl_new.w, arrays["n"])
        arrays["neighbor_count"][:] = self.nl_new.count
        self._flag_free_surface(arrays, self.nl_new.count)
        st.ledger["initial_energy"] = sum(self._energies(st))
        # the potential energy gravity can release: M |g| (mean height - lowest particle)
        rows = kind == MATERIAL
        up = -self.gravity_direction
        heights = x @ up
        st.ledger["energy_scale"] = float(np.sum(1.0 / inv_mass[rows]) * np.linalg.norm(self.gravity)
                                          * (heights[rows].mean() - heights.min()))
        return st

    # ------------------------------------------------------------------ helpers

    def _rows(self):
        a = self.state.arrays
        mat_rows = np.flatnonzero(a["kind"] == MATERIAL)
        by_material = {name: mat_rows[a["mat"][mat_rows] == k]
                       for k, name in enumerate(self.material_names)}
        return mat_rows, by_material

    def _energies(self, st: RunState | None = None, rows: np.ndarray | None = None):
        """Kinetic and potential energy of the material particles (``rows``, default all)."""
        a = (st or self.state).arrays
        if rows is None:
            rows = np.flatnonzero(a["kind"] == MATERIAL)
        ke = _kinetic_energy(rows, a["inv_mass"], a["v"])
        pe = _potential_energy(rows, a["inv_mass"], a["x"], np.asarray(self.gravity, np.float64))
        return float(ke), float(pe)

    def _next_dt(self, vmax: float) -> float:
        if self.cfg.dt is not None:
            return float(self.cfg.dt)
        u = max(self.scene.velocity_scale, vmax)
        return float(min(self.cfg.courant * self.l0 / u, self.dt_explicit))

    def stabilization_step(self, dt: float) -> float:
        """The step [s] that scales the pair stabilisation's velocity cap (``ds_velocity_cap g``
        times it): ``dt`` itself, or, in an adaptive run whose explicit limit (viscous, capillary)
        is below the Courant step at the velocity scale U, that Courant step ``C l0 / U``.

        Why: the cap was set at Courant-limited steps; under the viscous limit the step shrinks
        (5.2 times for the dam break with nu = 0.1 m2/s at l0 = 1 cm) and the viscous term damps
        most of a pair's relative velocity every step, so a cap that shrinks with dt no longer
        holds pairs apart. Measured on that dam break (stability map cell, 0.6 s): with the cap at
        3 g dt the interior paired up (mean nearest-neighbour distance 0.72 to 0.75 l0 from 0.3 s
        on, against 0.90 in the inviscid run) and its volume drifted by -2.2 %; with the cap at
        3 g C l0 / U (15.6 g dt there), 0.86 to 0.90 l0 and -0.9 %. Courant-limited and fixed
        steps keep ``dt``, so those runs are unchanged bit for bit."""
        courant_step = self.cfg.courant * self.l0 / self.scene.velocity_scale
        if self.cfg.dt is None and self.dt_explicit < courant_step:
            return max(dt, courant_step)
        return dt

    def density_gamma(self, dt: float) -> float:
        """Weight gamma of the density-deviation source for a step of ``dt``.

        Each solve removes about a share gamma of the number-density error, while the prediction
        adds compression that grows as dt^2 (gravity moves a particle by g dt^2 in one step), so
        the density error a packing settles at goes as dt^2 / gamma: the packing's stiffness.
        The base value (``ppe_gamma``, or the default of
        :class:`~multiphase_mps.config.SolverConfig`) is meant at a reference step, and gamma
        follows (dt / dt_ref)^2, up to 1 (the pure density-invariance source of the original MPS).

        ``"courant"`` rule (the default): dt_ref is the default step, Courant number 0.2
        at the scene's velocity scale U, and only a longer step (a fixed ``dt``, a larger Courant
        number) raises gamma; shorter steps keep the base value. Measured (stability map,
        cargo-dump pile, l0 = 1 cm, fixed dt of half the Courant-1 step, 1.5 s): interior
        n/n0 - 1 of +2.8 % with gamma fixed at 0.01, +1.2 % with gamma raised in proportion to
        dt, +0.5 % with this rule; at twice the Courant-1 step, +1.1 % with gamma capped at 0.5
        and +0.5 % at 1.

        ``"grain"`` rule (``--set ppe_gamma_rule=grain``, for grains): dt_ref is the step of the
        grain scale instead, Courant number 0.2 at U_g = sqrt(2 g D l0) with D =
        :data:`~multiphase_mps.config.GRAIN_REFERENCE_DEPTH` (10 rows), and gamma follows
        (dt / dt_ref)^2 both ways, so that dt^2 / gamma = 0.02 l0 / (g D gamma_base), 0.1 l0 / g
        at the defaults, whatever the scene's U and step. The static friction of a
        packing is set by that stiffness (docs/grains.md, session 27: the paper's mu 0.1 grains at
        the cargo dump's l0 rest up to 17.25 deg at its default step under the courant rule,
        up to 21.0 deg at the inclined plane's), so under the courant rule the same material
        held at a steeper angle in a shallow scene (small U, long step) than in a deep one. The
        grain rule gives every scene the stiffness of the inclined plane's 10-row calibration
        layer at its default step (README, the calibration table), where both rules agree.
        Where the compression is a jam rather than a resting packing, the weight is stiffened
        (:meth:`density_gamma_stiff`). Opt-in: with it the paper's mu 0.1 cargo dump stands at
        20.4 deg (three packings; 16.3 under the courant rule) but keeps 10 to 19 % of its fill
        in the container, and its pile is dilated by 8 % in volume (docs/grains.md, session
        28)."""
        if self.gamma_rule == "grain":
            return min(1.0, self.gamma_base * (dt / self._grain_reference_step) ** 2)
        return self._courant_gamma(dt)

    def _courant_gamma(self, dt: float) -> float:
        """The courant rule's weight for a step of ``dt`` (:meth:`density_gamma`)."""
        return min(1.0, self.gamma_base * max(1.0, dt / self._courant_reference_step) ** 2)

    def density_gamma_stiff(self, dt: float) -> float:
        """Under the ``"grain"`` rule, the density weight of a jammed particle: one compressed by
        more than :data:`~multiphase_mps.config.DENSITY_STIFFEN_FROM` of n0 gets a weight rising
        to this value at :data:`~multiphase_mps.config.DENSITY_STIFF_AT`
        (:meth:`~multiphase_mps.ppe.PressureSolver.set_density_weight`): the courant rule's
        weight for this step, the stiffness the dense stream had before the grain rule; 0 (no
        stiffening) under the courant rule.

        Why: at the cargo dump's default step the grain rule's weight is a tenth of the courant
        rule's (0.0019 against 0.02 at l0 = 0.2/42 m), and with a weight that soft alone the dump
        stops within 0.3 s: a grain pressed onto another at 1.50 n0 in the container's fill, or
        one through a wall (``--set ppe_gamma=0.003``, seeds 0 and 1). With the stiffening the
        dump runs its 5 s (docs/grains.md, session 28). A resting layer stays below the threshold
        (10 rows at the dump's l0 and the grain rule's stiffness: n/n0 - 1 of 0.7 % on the mean,
        8.4 % at the 99th percentile); the container's fill reaches 20 to 29 % in its densest
        spots at the courant rule's weight, 44 % at the soft weight before a grain went through
        a wall."""
        return self._courant_gamma(dt) if self.gamma_rule == "grain" else 0.0

    def context(self, nbr, dt, acc, by_material) -> Context:
        return Context(arrays={**self.state.arrays, "acc": acc}, fields=self.state.arrays, nbr=nbr,
                       lattice=self.lattice, gravity=self.gravity, dt=dt, time=self.state.time,
                       material_names=self.material_names, material_index_of=self.material_index,
                       _indices=by_material,
                       _tables={"__materials__": {m.name: m for m in self.materials}},
                       store=self.state.store)

    def wrapped(self, x: np.ndarray) -> np.ndarray:
        """Positions wrapped into the domain along its periodic axes (``x`` itself if none)."""
        return x if self.period is None else wrap(x, self.origin, self.period)[0]

    def _events(self) -> None:
        st = self.state
        for g, w in enumerate(self.scene.walls):
            if w.remove_at is not None and g not in st.removed_groups and st.time >= w.remove_at - 1e-12:
                st.keep(st.arrays["group"] != g)
                st.removed_groups.append(g)

    def solids(self):
        return [s for g, w in enumerate(self.scene.walls) if g not in self.state.removed_groups
                for s in w.solids]

    # ------------------------------------------------------------------ the step

    def step(self) -> None:
        """Advance by one time step ``state.dt`` (see the module docstring).

        A step that fails detection leaves the state as it was (the last good state). With an
        adaptive step, one that fails only the Courant check (a particle would move more than
        ``courant_bound`` l0: a splash that speeds up within the step, which the step length,
        set from the speeds at its start, could not foresee) is taken again from its start
        with half the length, up to ``step_retries`` times, before the run stops on it: the
        step rejection of adaptive time stepping (e.g. Hairer, Norsett & Wanner, *Solving
        Ordinary Differential Equations I*, II.4). A fixed ``dt`` is the user's, and stops at
        once. Deterministic, so a resumed run makes the same retries."""
        backup = self.state.copy()
        dt0 = self.state.dt
        for attempt in range(self.cfg.step_retries + 1):
            try:
                self._step()
                return
            except SimulationUnstable as exc:
                self.state = backup
                if exc.check != "courant" or self.cfg.dt is not None \
                        or attempt == self.cfg.step_retries:
                    raise
                backup = self.state.copy()  # the next attempt works on self.state in place
                self.state.dt = dt0 * 0.5 ** (attempt + 1)
                self.step_retries += 1

    def _step(self) -> None:
        T = self.timers
        st = self.state
        dt = st.dt
        with T("events"):
            self._events()
        # --- 1. cell sort and neighbours at x^n -------------------------------------------
        # the arrays are cell-sorted when the PPE gets a new multigrid hierarchy; in between the
        # order is kept so that the reused hierarchy's rows stay the same particles (ppe_reuse)
        rebuild = self.hierarchy is None or self.hierarchy.due(st)
        with T("neighbours"):
            if rebuild:
                st.permute(cell_sort_permutation(self.wrapped(st.arrays["x"]), self.lattice.re))
            a = st.arrays
            # no term reads a dummy's own row (a dummy counts only in its neighbours' number
            # density), so both lists leave those rows empty; the dummies' own number density
            # and neighbour count, written in the frames, are computed in the steps that end on a
            # frame (boundary_rows_due) and kept from the last such step in between
            dummy = a["kind"] == ops.DUMMY
            full_rows = self.boundary_rows_due or not dummy.any()
            kept_n = a["n"][dummy]
            self.nl_old.build(a["x"], empty=dummy)
        mat_rows, by_material = self._rows()
        x, v = a["x"], a["v"]
        x_n = x.copy()
        # u^n: where read, acc_last, and the Neumann wall rows of the PPE (the default)
        v_n = v.copy() if (self.keep_acc_last or self.ppe.walls == "neumann") else None
        acc = np.zeros_like(v)
        ctx = self.context(self.nl_old, dt, acc, by_material)
        # --- 2. PREPARE and EXPLICIT terms, gravity, prediction ------------------------------
        if self.plan.terms:
            with T("prepare"):
                ops.number_density(self.nl_old.start, self.nl_old.w, a["n"])
                a["n"][dummy] = kept_n  # their rows are empty in nl_old: keep the last values
                for pt in self.plan.stage(Stage.PREPARE):
                    self._run_term(pt, ctx)
            with T("explicit"):
                for pt in self.plan.stage(Stage.EXPLICIT):
                    before = acc.copy()
                    self._run_term(pt, ctx)
                    rows = self._term_rows(pt, by_material)
                    pt.work += _kinetic_work(rows, a["inv_mass"], v, before, acc, dt)
        if self.buoyancy_corrected:
            with T("buoyancy"):
                # the heavier side of unlike pairs gets -(1/rho_i) grad p, with the last pressure
                before = acc.copy()
                buoyancy_correction(mat_rows, x, a["p"], a["rho"], a["kind"], a["mat"],
                                    self.minimum_gradient, a["free_surface"], self.nl_old.start,
                                    self.nl_old.j, self.nl_old.w, self.lattice.grad_coef, acc,
                                    self.period)
                st.ledger["buoyancy"] = st.ledger.get("buoyancy", 0.0) + \
                    _kinetic_work(mat_rows, a["inv_mass"], v, before, acc, dt)
        with T("predict"):
            _predict(mat_rows, self.gravity, dt, acc, v, x)
        # --- 3. neighbours at x*, collisions, number density, free surface ---------------------
        with T("neighbours"):
            self.nl_new.build(x, empty=None if full_rows else dummy)
        with T("collision"):
            v_pre = v.copy() if self.keep_acc_last else None
            nc, de = collide(x, v, a["inv_mass"], a["kind"], a["mat"], self.nl_new.start,
                             self.nl_new.j, self.collision_distance, self.restitution, self.l0, dt,
                             self.period)
            v_post_collision = v.copy() if self.keep_acc_last else None
            self.collisions += nc
            st.ledger["collisions"] = st.ledger.get("collisions", 0.0) - de
        with T("number_density"):
            nl = self.nl_new
            if nc:  # the collisions moved particles since the list was built: new weights
                ops.refresh_number_density(x, nl.start, nl.j, nl.w, nl.re2, a["n"], self.period)
            else:  # the list's weights are those of x* (the same sums, bit for bit)
                ops.number_density(nl.start, nl.w, a["n"])
            if full_rows:
                a["neighbor_count"][:] = nl.count
            else:
                a["n"][dummy] = kept_n
                np.copyto(a["neighbor_count"], nl.count, where=~dummy)
            if self.multi_density:
                _wall_density(a["kind"], a["mat"], a["rho"].copy(), nl.start, nl.j, a["rho"])
            self._flag_free_surface(a, nl.count)
        # --- 4. one PPE for every material, pressure correction -------------------------------
        self.ppe.set_density_weight(self.density_gamma(dt), self.density_gamma_stiff(dt),
                                    DENSITY_STIFFEN_FROM, DENSITY_STIFF_AT)
        pre = None if self.hierarchy is None else \
            (lambda A, dirichlet: self.hierarchy.preconditioner(A, dirichlet, st, rebuild))
        res = self.ppe.solve(x, v, a["n"], a["rho"], a["kind"], a["free_surface"], nl, dt, a["p"],
                             pre, u_old=v_n)
        if self.hierarchy is not None:
            self.hierarchy.record(st, res.iterations)
        T.add("ppe_assembly", res.t_assembly)
        T.add("ppe_setup", res.t_setup)
        T.add("ppe_solve", res.t_solve)
        self.ppe_iterations += res.iterations
        self.ppe_max_iterations = max(self.ppe_max_iterations, res.iterations)
        with T("correction"):
            ke0 = _kinetic_energy(mat_rows, a["inv_mass"], v)
            acc[:] = 0.0
            pressure_acceleration(mat_rows, x, a["p"], a["rho"], a["kind"], a["mat"],
                                  self.minimum_gradient, a["free_surface"], self.buoyancy_corrected,
                                  nl.start, nl.j, nl.w, self.lattice.grad_coef, acc, self.period)
            _add_scaled(mat_rows, v, acc, dt)
            st.ledger["pressure"] = st.ledger.get("pressure", 0.0) + \
                _kinetic_energy(mat_rows, a["inv_mass"], v) - ke0
        if self.stabilized:
            with T("stabilization"):
                ke0 = _kinetic_energy(mat_rows, a["inv_mass"], v)
                dv = np.zeros_like(v)
                ops.dynamic_stabilization(mat_rows, x_n, v, a["inv_mass"], a["kind"], a["mat"],
                                          self.minimum_gradient, nl.start, nl.j,
                                          self.cfg.ds_distance * self.l0, self.cfg.ds_coefficient,
                                          self.cfg.ds_velocity_cap * self.scene.gravity
                                          * self.stabilization_step(dt), dt, dv, self.period)
                _add_scaled(mat_rows, v, dv, 1.0)
                st.ledger["stabilization"] = st.ledger.get("stabilization", 0.0) + \
                    _kinetic_energy(mat_rows, a["inv_mass"], v) - ke0
        # --- 5. CORRECT terms on u**, final positions ------------------------------------------
        correct = self.plan.stage(Stage.CORRECT)
        if correct:
            with T("correct"):
                ctx = self.context(nl, dt, acc, by_material)
                for pt in correct:
                    rows = self._term_rows(pt, by_material)
                    ke0 = _kinetic_energy(rows, a["inv_mass"], v)
                    self._run_term(pt, ctx)
                    pt.work += _kinetic_energy(rows, a["inv_mass"], v) - ke0
        with T("update"):
            _advance(mat_rows, x_n, v, dt, x)
            if self.keep_acc_last:
                # (u^{n+1} - u^n)/dt without the collision impulses (v - v_pre after collide)
                a["acc_last"][mat_rows] = (v[mat_rows] - v_n[mat_rows]
                                           - (v_post_collision[mat_rows] - v_pre[mat_rows])) / dt
        # --- 6. detection -------------------------------------------------------------------
        with T("detection"):
            vmax, escaped = self._detect(mat_rows, res)
            if escaped.size:
                self._remove_escaped(escaped, st.time + dt)
        st.time += dt
        st.step += 1
        st.dt = self._next_dt(vmax)

    @staticmethod
    def _term_rows(pt, by_material):
        names = pt.term.acts_on
        if len(names) == 1:
            return by_material[names[0]]
        return np.concatenate([by_material[n] for n in names])

    def _run_term(self, pt, ctx) -> None:
        t0 = time.perf_counter()
        pt.term.run(ctx)
        pt.calls += 1
        pt.seconds += time.perf_counter() - t0

    # ------------------------------------------------------------------ detection

    def _detect(self, rows, res) -> float:
        """Cheap checks every step; raise SimulationUnstable naming step, time, ids and limit.

        One pass (:func:`~multiphase_mps.health.scan`) flags every material particle; the
        particles of a failed check are picked out only when its flag is set."""
        st = self.state
        a = st.arrays
        t_end = st.time + st.dt
        n_limit = self.cfg.density_bound * self.lattice.n0
        lo, hi = (np.asarray(b, float) for b in self.scene.domain)
        escape = np.inf if self.scene.escape_above is None else float(self.scene.escape_above)
        solid_lo, solid_hi = health.solid_boxes(self.solids(), self.dim)
        flags = np.empty(rows.shape[0], np.int64)
        speed2 = np.empty(rows.shape[0], np.float64)
        health.scan(rows, self.wrapped(a["x"]), a["v"], a["p"], a["n"], n_limit, lo, hi, escape, solid_lo,
                    solid_hi, 0.5 * self.l0, flags, speed2)
        raised = int(np.bitwise_or.reduce(flags)) if flags.size else 0

        def failing(bit):
            return a["id"][rows[(flags & bit) != 0]]

        if raised & health.NONFINITE:
            bad = failing(health.NONFINITE)
            raise SimulationUnstable("nan", st.step + 1, t_end, bad, "finite x, u and p",
                                     f"{bad.size} particles with NaN or Inf")
        if raised & health.CROWDED:
            bad = failing(health.CROWDED)
            raise SimulationUnstable(
                "number_density", st.step + 1, t_end, bad,
                f"n <= {self.cfg.density_bound:g} n0 = {n_limit:.4g}",
                f"number density collapse: max n = {a['n'][rows].max() / self.lattice.n0:.3f} n0 "
                f"on {bad.size} particles")
        vmax = float(np.sqrt(speed2.max())) if speed2.size else 0.0
        if vmax > self.speed_bound:
            over = speed2 > self.speed_bound ** 2
            raise SimulationUnstable(
                "speed", st.step + 1, t_end, a["id"][rows[over]],
                f"|u| <= {self.cfg.speed_bound:g} {'U_peak' if self.scene.peak_speed else 'U'} = "
                f"{self.speed_bound:.4g} m/s",
                f"max speed {vmax:.4g} m/s")
        if vmax * st.dt > self.cfg.courant_bound * self.l0:
            over = speed2 * st.dt ** 2 > (self.cfg.courant_bound * self.l0) ** 2
            raise SimulationUnstable(
                "courant", st.step + 1, t_end, a["id"][rows[over]],
                f"|u| dt <= {self.cfg.courant_bound:g} l0 = {self.cfg.courant_bound * self.l0:.4g} m "
                f"(dt = {st.dt:.4g} s)",
                f"{int(over.sum())} particles moved up to {vmax * st.dt / self.l0:.3g} l0 in one step: "
                "the time step is past its stability limit")
        self._check_energy(rows, st.step + 1, t_end)
        escaped = rows[(flags & health.ESCAPING) != 0] if raised & health.ESCAPING else \
            np.zeros(0, np.int64)
        if raised & health.OUTSIDE:
            bad = failing(health.OUTSIDE)
            raise SimulationUnstable("domain", st.step + 1, t_end, bad,
                                     f"inside the domain {np.round(lo, 6).tolist()} .. "
                                     f"{np.round(hi, 6).tolist()} m",
                                     f"{bad.size} particles left the domain")
        if raised & health.IN_WALL:
            bad = failing(health.IN_WALL)
            raise SimulationUnstable("wall", st.step + 1, t_end, bad,
                                     "no material particle deeper than l0/2 inside a wall",
                                     f"{bad.size} particles went through a wall")
        if not res.converged:
            raise SimulationUnstable("ppe", st.step + 1, t_end, [],
                                     f"relative residual <= {10 * self.ppe.rtol:.1e} within "
                                     f"{self.ppe.maxiter} iterations",
                                     f"PPE not converged: residual {res.residual:.3e} after "
                                     f"{res.iterations} iterations ({res.unknowns} unknowns)")
        return vmax, escaped

    def _remove_escaped(self, escaped: np.ndarray, t: float) -> None:
        """Remove particles thrown over the walls (``Scene.escape_above``); their energy goes to
        the ledger's ``escaped`` entry and their ids (the first 1,000) to ``extra``."""
        st = self.state
        a = st.arrays
        ke = _kinetic_energy(escaped, a["inv_mass"], a["v"])
        pe = -float(np.sum(a["x"][escaped] @ self.gravity / a["inv_mass"][escaped]))
        st.ledger["escaped_energy"] = st.ledger.get("escaped_energy", 0.0) + float(ke) + pe
        st.ledger["escaped"] = st.ledger.get("escaped", 0.0) + float(escaped.size)
        log = st.extra.setdefault("escaped", [])
        log.extend([int(i), t] for i in a["id"][escaped][: max(0, 1000 - len(log))])
        keep = np.ones(st.n, bool)
        keep[escaped] = False
        st.keep(keep)

    def _check_energy(self, rows, step, t_end) -> None:
        """Mechanical energy may not grow past its start by more than ``energy_bound`` M g dz:
        pressure, collisions, viscosity, friction and drag only take it out (particles thrown out
        of the tank take theirs along, the ledger's ``escaped_energy``).

        Off without gravity (no scale) and in scenes with a term that releases stored energy
        (surface tension): its work is tracked to first order in dt only (``PlannedTerm.work``),
        so the bound would be a guess there; the speed check still guards those scenes."""
        led = self.state.ledger
        scale = led.get("energy_scale", 0.0)
        if scale <= 0.0 or self._energy_supplied:
            return
        ke, pe = self._energies(rows=rows)
        excess = ke + pe + led.get("escaped_energy", 0.0) - led["initial_energy"]
        bound = self.cfg.energy_bound * scale
        if excess > bound and excess > 0.0:
            a = self.state.arrays
            v = a["v"][rows]
            fast = np.argsort(np.einsum("ij,ij->i", v, v))[-10:][::-1]
            raise SimulationUnstable(
                "energy", step, t_end, a["id"][rows][fast],
                f"kinetic + potential energy <= start + {self.cfg.energy_bound:g} M g dz = "
                f"start + {bound:.4g} {self.energy_unit}",
                f"energy created: {excess:.4g} {self.energy_unit} above the start "
                f"({excess / max(scale, 1e-300):.3g} M g dz); the fastest particles listed")

    @property
    def energy_unit(self) -> str:
        return "J/m" if self.dim == 2 else "J"

    # ------------------------------------------------------------------ bookkeeping

    def reset_counters(self) -> None:
        for pt in self.plan.terms:
            pt.calls, pt.seconds, pt.work = 0, 0.0, 0.0
        self.timers.reset()
        self.collisions = 0
        self.step_retries = 0
        self.ppe_iterations = 0
        self.ppe_max_iterations = 0
        if self.hierarchy is not None:
            self.hierarchy.builds = 0

    def counters(self) -> dict:
        """The run's counters (per-term calls, seconds and work, collisions, PPE, timers)."""
        return {"terms": [[pt.calls, pt.seconds, pt.work] for pt in self.plan.terms],
                "collisions": self.collisions, "ppe_iterations": self.ppe_iterations,
                "ppe_max_iterations": self.ppe_max_iterations, "timers": dict(self.timers.seconds),
                "ppe_hierarchies": self.hierarchy.builds if self.hierarchy is not None else 0,
                "regrowths": [self.nl_old.regrowths, self.nl_new.regrowths]}

    def restore_counters(self, c: dict) -> None:
        for pt, (calls, seconds, work) in zip(self.plan.terms, c["terms"]):
            pt.calls, pt.seconds, pt.work = int(calls), float(seconds), float(work)
        self.collisions = int(c["collisions"])
        self.ppe_iterations = int(c["ppe_iterations"])
        self.ppe_max_iterations = int(c["ppe_max_iterations"])
        if self.hierarchy is not None:
            self.hierarchy.builds = int(c.get("ppe_hierarchies", 0))
        self.timers.seconds.clear()
        self.timers.seconds.update({k: float(v) for k, v in c["timers"].items()})
        self.nl_old.regrowths, self.nl_new.regrowths = (int(r) for r in c["regrowths"])

    def warmup(self) -> float:
        """Compile every kernel by running one step on a copy; returns the seconds it took.

        The state and the counters are those from before the call."""
        t0 = time.perf_counter()
        saved, kept = self.state.copy(), self.counters()
        try:
            self.step()
        except SimulationUnstable:
            pass
        self.state = saved
        self.restore_counters(kept)
        return time.perf_counter() - t0

    def energy_budget(self) -> dict:
        ke, pe = self._energies()
        led = self.state.ledger
        e0 = led.get("initial_energy", 0.0)
        terms = {f"{pt.term.key}[{pt.term.material}]": pt.work for pt in self.plan.terms}
        budget = {"kinetic": ke, "potential": pe, "initial_total": e0,
                  "collisions": led.get("collisions", 0.0), "pressure": led.get("pressure", 0.0),
                  "stabilization": led.get("stabilization", 0.0),
                  "buoyancy": led.get("buoyancy", 0.0), "terms": terms,
                  "escaped": led.get("escaped_energy", 0.0)}
        budget["unaccounted"] = (ke + pe + budget["escaped"] - e0) - budget["collisions"] - budget["pressure"] - \
            budget["stabilization"] - budget["buoyancy"] - sum(terms.values())
        budget["unit"] = self.energy_unit
        return budget
