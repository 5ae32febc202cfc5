"""Scene declaration: materials, particle blocks, walls, gravity, domain; validated on build.

A scenario's ``build_scene(params)`` returns a :class:`Scene`. :meth:`Scene.validate` checks it
before any compute starts: materials present and unique, blocks not empty, every material particle
inside the domain and outside every solid wall, no two particles on top of each other.
"""
from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Callable

import numpy as np

from .errors import InputError
from .material import MaterialModel
from .neighbors import NeighborList
from .periodic import as_period


@dataclass
class ParticleBlock:
    """Material particles (positions, shape (n, dim)) of one scene material."""

    material: str
    x: np.ndarray
    label: str = ""
    #: initial velocity [m/s]: one vector for the whole block, or one row per particle (default 0)
    v: np.ndarray | None = None


@dataclass
class WallBlock:
    """Wall and dummy particles of one rigid wall; ``remove_at`` [s] removes it (a gate).

    ``friction``: a factor [-] on the grain-wall friction coefficient (a granular material's
    ``wall_mu``) against this wall's particles, one value or one per particle, in [0, 10];
    None: 1. A smooth wall (0), such as a flume's glass side, takes no friction from the grains.
    """

    name: str
    x: np.ndarray
    kind: np.ndarray
    solids: list = field(default_factory=list)
    remove_at: float | None = None
    friction: float | np.ndarray | None = None

    def friction_factors(self) -> np.ndarray:
        """The factor of each of the wall's particles (ones where ``friction`` is None)."""
        if self.friction is None:
            return np.ones(len(self.x))
        return np.broadcast_to(np.asarray(self.friction, float), (len(self.x),)).copy()


@dataclass
class Probe:
    """A diagnostic sampled every ``every`` seconds: ``fn(view) -> float`` (vectorised NumPy)."""

    name: str
    fn: Callable
    every: float = 0.0


@dataclass
class Scene:
    """Everything a run needs besides the solver settings.

    Attributes
    ----------
    velocity_scale : float
        The a-priori velocity scale U [m/s] (``sqrt(2 g H)``, H the largest fall or column height;
        method.md section 2 "Time step"); it sets the up-front time-step check, the time step's
        floor of speed (an adaptive step is ``C l0 / max(U, max |u|)``) and the blow-up bound.
    peak_speed : float or None
        The largest speed [m/s] the scene's physics allows when it exceeds U, for a scene that
        speeds up without end (an infinite layer sliding down a slope, ``g sin(alpha) t``): the
        blow-up bound is ``speed_bound`` times it instead of U, while the step keeps following
        the actual speeds. ``None``: U.
    escape_above : float or None
        See the attribute: water thrown over the side walls of an open tank leaves the scene.
    """

    name: str
    dim: int
    l0: float
    materials: list[MaterialModel]
    blocks: list[ParticleBlock]
    walls: list[WallBlock]
    domain: tuple[np.ndarray, np.ndarray]
    velocity_scale: float
    velocity_scale_basis: str = ""
    peak_speed: float | None = None
    peak_speed_basis: str = ""
    gravity: float = 9.81
    #: unit vector of gravity; ``None`` is straight down (-z). A tilted vector stands for a tilted
    #: scene (the inclined plane tilts gravity instead of the floor, so walls stay axis-aligned).
    gravity_direction: tuple | None = None
    probes: list[Probe] = field(default_factory=list)
    info: dict = field(default_factory=dict)
    #: the top of an open tank's walls [m]: a material particle that leaves the domain above it,
    #: or through a side of the domain (over a wall, :func:`~multiphase_mps.health.scan`), has
    #: splashed out of the tank: it is removed and counted (``summary.json`` -> ``escaped``)
    #: instead of stopping the run; ``None``: leaving the domain anywhere is a blow-up
    escape_above: float | None = None
    #: per axis, whether the scene is periodic along it (None: along none). The domain's extent
    #: along such an axis is one period: a particle leaving through one side comes back through
    #: the other, and pairs interact across the seam (:mod:`multiphase_mps.periodic`). Walls and
    #: blocks must then tile the period themselves (a floor of whole lattice spacings).
    periodic: tuple | None = None

    def material(self, name: str) -> MaterialModel:
        for m in self.materials:
            if m.name == name:
                return m
        raise KeyError(name)

    def validate(self) -> None:
        names = [m.name for m in self.materials]
        if not self.materials:
            raise InputError("materials", "a scene needs at least one material")
        if len(set(names)) != len(names):
            raise InputError("materials", f"material names must be unique, got {names}")
        if not (isinstance(self.l0, float) and self.l0 > 0 and math.isfinite(self.l0)):
            raise InputError("l0", f"got {self.l0!r}: expected a number in (0, 1] m")
        if not self.blocks or sum(len(b.x) for b in self.blocks) == 0:
            raise InputError("geometry", "the scene holds no material particles (empty geometry)")
        lo, hi = (np.asarray(a, float) for a in self.domain)
        for b in self.blocks:
            if b.material not in names:
                raise InputError("material", f"block {b.label or b.material!r} uses unknown material "
                                             f"{b.material!r}; scene materials: {', '.join(names)}")
            if b.x.ndim != 2 or b.x.shape[1] != self.dim:
                raise InputError("geometry", f"block {b.label or b.material!r} has positions of shape "
                                             f"{b.x.shape}, expected (n, {self.dim})")
            if len(b.x) == 0:
                raise InputError("geometry", f"block {b.label or b.material!r} is empty")
            if not np.all(np.isfinite(b.x)):
                raise InputError("geometry", f"block {b.label or b.material!r} has non-finite positions")
            out = np.any((b.x < lo) | (b.x > hi), axis=1)
            if out.any():
                k = int(np.argmax(out))
                raise InputError("geometry", f"particle at {b.x[k].tolist()} of block "
                                 f"{b.label or b.material!r} is outside the domain "
                                 f"{lo.tolist()} .. {hi.tolist()} (outside the tank)")
            for w in self.walls:
                for s_lo, s_hi in w.solids:
                    inside = np.all((b.x > s_lo) & (b.x < s_hi), axis=1)
                    if inside.any():
                        k = int(np.argmax(inside))
                        raise InputError("geometry", f"particle at {b.x[k].tolist()} of block "
                                         f"{b.label or b.material!r} is inside wall {w.name!r}")
        for w in self.walls:
            if w.friction is None:
                continue
            f = np.asarray(w.friction, float)
            if f.ndim > 1 or (f.ndim == 1 and len(f) != len(w.x)) or not np.all(np.isfinite(f)) \
                    or np.any(f < 0.0) or np.any(f > 10.0):
                raise InputError(f"walls.{w.name}.friction", "expected one number or one per wall "
                                 f"particle ({len(w.x)}), each in [0, 10]")
        if self.gravity_direction is not None:
            gd = np.asarray(self.gravity_direction, float)
            if gd.shape != (self.dim,) or not np.all(np.isfinite(gd)) or not np.isclose(np.linalg.norm(gd), 1.0):
                raise InputError("gravity_direction", f"got {self.gravity_direction!r}: expected a unit "
                                                      f"vector of {self.dim} components")
        if self.periodic is not None:
            flags = tuple(self.periodic)
            if len(flags) != self.dim or not all(isinstance(f, (bool, np.bool_)) for f in flags):
                raise InputError("periodic", f"got {self.periodic!r}: expected {self.dim} booleans, "
                                             "one per axis")
            if flags[-1] and self.gravity_direction is None:
                raise InputError("periodic", "the vertical axis cannot be periodic under gravity "
                                             "straight down (a particle would fall forever)")
        if not (self.velocity_scale > 0 and math.isfinite(self.velocity_scale)):
            raise InputError("velocity_scale", "the a-priori velocity scale must be positive")
        if self.peak_speed is not None and not (math.isfinite(self.peak_speed)
                                                and self.peak_speed >= self.velocity_scale):
            raise InputError("peak_speed", f"got {self.peak_speed!r} m/s: expected a finite speed "
                                           f"of at least the velocity scale U = {self.velocity_scale:g} m/s")
        self._check_overlap()

    def _check_overlap(self) -> None:
        """No two particles closer than l0/2 (overlapping blocks or walls)."""
        xs = [b.x for b in self.blocks] + [w.x for w in self.walls]
        x = np.ascontiguousarray(np.concatenate(xs, axis=0))
        lo, hi = (np.asarray(a, float) for a in self.domain)
        period = as_period(self.periodic, lo, hi)
        nl = NeighborList(0.5 * self.l0, period=period, origin=lo)
        nl.build(x)
        if nl.n_pairs:
            i = int(np.argmax(nl.count > 0))
            j = int(nl.j[nl.start[i]])
            raise InputError("geometry", f"overlapping geometry: particles at {x[i].tolist()} and "
                                         f"{x[j].tolist()} are closer than l0/2")
