"""Helpers shared by the scenario scripts: tanks, material selection, resolution checks."""
from __future__ import annotations

import math
import sys

import numpy as np

from multiphase_mps import InputError, WallBlock, load_material
from multiphase_mps.geometry import WALL_LAYERS, open_tank, periodic_floor, tank_solids
from mps_materials.granular import OVERBURDENS  # noqa: F401  (the scenarios' overburden choices)


def tank_walls(lo, hi, l0: float, name: str = "tank") -> WallBlock:
    """An open tank (no lid) whose inner faces are the box [lo, hi]."""
    x, kind = open_tank(lo, hi, l0)
    return WallBlock(name, x, kind, solids=tank_solids(lo, hi, l0))


def domain_around(lo, hi, l0: float, headroom: float) -> tuple[np.ndarray, np.ndarray]:
    """The tank with its wall layers, extended upwards by ``headroom`` [m] for splashes."""
    lo = np.asarray(lo, float) - (WALL_LAYERS + 1) * l0
    hi = np.asarray(hi, float) + (WALL_LAYERS + 1) * l0
    hi[-1] += headroom
    return lo, hi


def periodic_layer(hi, l0: float, headroom: float, fields: tuple[str, ...]):
    """The walls, domain and periodic flags of a scene periodic along every horizontal axis:
    a floor tiling one period (``multiphase_mps.geometry.periodic_floor``) and no side wall, the
    domain exactly ``[0, hi]`` along those axes (``domain_around`` above, ``headroom`` up).
    ``fields`` names the parameter that sets each horizontal length, for the error that refuses
    a period that is not a whole number of ``l0`` (the lattice must tile it).

    Returns ``(walls, domain, periodic)`` for the ``Scene``."""
    hi = np.asarray(hi, float)
    for name, length in zip(fields, hi[:-1]):
        if abs(length / l0 - round(length / l0)) > 1e-6:
            raise InputError(name, f"got {length:g} m: a periodic scene's {name} must be a whole "
                                   f"number of l0 = {l0:g} m (the lattice tiles the period)")
    fx, fkind, fsolids = periodic_floor(hi[:-1], l0)
    domain = domain_around(np.zeros(len(hi)), hi, l0, headroom=headroom)
    domain[0][:-1], domain[1][:-1] = 0.0, hi[:-1]  # exactly one period
    return ([WallBlock("floor", fx, fkind, solids=fsolids)], domain,
            tuple([True] * (len(hi) - 1) + [False]))


def tank_or_periodic_layer(lo, hi, l0: float, headroom: float, periodic: bool):
    """The walls, domain and periodic flags of a box ``[lo, hi]`` of material: an open tank
    around it, or (``periodic``) :func:`periodic_layer`, periodic along every horizontal axis
    with the box's lengths as periods (each set by the parameter ``width``, lo at 0).

    Returns ``(walls, domain, periodic)`` for the ``Scene``."""
    if periodic:
        return periodic_layer(hi, l0, headroom, ("width",) * (len(hi) - 1))
    return [tank_walls(lo, hi, l0)], domain_around(lo, hi, l0, headroom=headroom), None


def require_resolution(l0: float, length: float, what: str, minimum: int = 8, *more) -> None:
    """Refuse an l0 that puts fewer than ``minimum`` particles across ``length`` (or across any
    of the ``more`` triples ``(length, what, minimum)``).

    The error names the tightest of all the bounds, so that the l0 it allows passes every one
    (naming the first that failed sent a user from one refusal to the next), rounded down to
    four digits, so that the printed value itself is allowed (0.1 / 6 printed as 0.01667 was
    refused)."""
    checks = [(length, what, minimum), *more]
    if all(n / l0 >= m - 1e-9 for n, _, m in checks):
        return
    n, w, m = min(checks, key=lambda c: c[0] / c[2])
    raise InputError("l0", f"got {l0:g} m, too coarse for the geometry: allowed (0, "
                           f"{_round_down(n / m):.4g}] m (at least {m} particles across the "
                           f"{n:g} m {w})")


def _round_down(x: float, digits: int = 4) -> float:
    """``x`` > 0 rounded down to ``digits`` significant digits."""
    q = 10.0 ** (math.floor(math.log10(x)) - digits + 1)
    return math.floor(round(x / q, 6)) * q


def material(name: str, overrides: dict | None = None):
    """A scene material from a definition name or TOML path (errors name the ``material`` field)."""
    return load_material(name, overrides)


def granular_material(name: str, mu: float | None, overburden: str | None = None,
                      friction_blocks: int | None = None):
    """A scene material with ``--set mu=VALUE``, ``--set overburden=...`` and ``--set
    friction_blocks=N`` applied (only a granular material has them)."""
    over = {k: v for k, v in (("mu", mu), ("overburden", overburden),
                              ("friction_blocks", friction_blocks)) if v is not None}
    if not over:
        return load_material(name)
    mat = load_material(name)
    if mat.kind != "granular":
        field, value = next(iter(over.items()))
        raise InputError(field, f"got {value}: {field} applies to a granular material only, and "
                                f"{name!r} is a {mat.kind} (model {mat.model!r}); leave {field} unset")
    return load_material(name, over)


def fall_velocity(height: float, g: float = 9.81) -> float:
    """The a-priori velocity scale U = sqrt(2 g H) of method.md section 2."""
    return math.sqrt(2.0 * g * height)


def script_main(scenario: str) -> None:
    """``python scenarios/NAME.py [--set ...]`` behaves as ``mps run NAME [--set ...]``."""
    from multiphase_mps.cli import main

    sys.exit(main(["run", scenario] + sys.argv[1:]))
