"""Declared parameters: name, unit, allowed range, type and help, checked on construction.

Both material models and scenarios declare their parameters with :class:`Parameter`; a value that
is of the wrong type or out of range raises :class:`~multiphase_mps.errors.InputError` naming the
field and the allowed range, before any compute starts (HOOMD's ``ParameterDict`` idea).

Scenario parameters are frozen dataclasses whose fields are made with :func:`param`; call
:func:`check_dataclass` from ``__post_init__`` (the :class:`RunParams` base does it).
"""
from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass, field
from typing import Any

from .config import GAMMA_RULES
from .errors import InputError


@dataclass(frozen=True)
class Parameter:
    """One declared parameter.

    ``lo``/``hi`` bound the value (``lo_open``/``hi_open`` make a bound exclusive); ``choices``
    lists the allowed values of a string or integer parameter; ``optional`` lets the value be
    ``None`` (for example ``dt = None``: adaptive time step); ``dims``: the space dimensions in
    which the parameter means something (None: all), so that a value given in another one is
    refused rather than ignored (a tank's depth in 2D).
    """

    name: str
    default: Any
    unit: str = ""
    doc: str = ""
    type: type = float
    lo: float | None = None
    hi: float | None = None
    lo_open: bool = False
    hi_open: bool = False
    choices: tuple | None = None
    optional: bool = False
    dims: tuple | None = None

    def allowed(self) -> str:
        if self.choices is not None:
            return "one of " + ", ".join(str(c) for c in self.choices)
        if self.type is bool:
            return "true or false"
        if self.type is str:
            return "a string"
        lo = "-inf" if self.lo is None else f"{self.lo:g}"
        hi = "inf" if self.hi is None else f"{self.hi:g}"
        left = "(" if (self.lo_open or self.lo is None) else "["
        right = ")" if (self.hi_open or self.hi is None) else "]"
        unit = f" {self.unit}" if self.unit else ""
        kind = "an integer" if self.type is int else "a number"
        return f"{kind} in {left}{lo}, {hi}{right}{unit}"

    def parse(self, text: str, field_name: str | None = None):
        """Convert a command-line string to the declared type, then check it."""
        name = field_name or self.name
        t = text.strip()
        if self.optional and t.lower() in ("none", "null", "auto", ""):
            return None
        try:
            if self.type is bool:
                if t.lower() in ("1", "true", "yes", "on"):
                    value = True
                elif t.lower() in ("0", "false", "no", "off"):
                    value = False
                else:
                    raise ValueError
            elif self.type is int:
                value = int(t)
            elif self.type is float:
                value = float(t)
            else:
                value = t
        except ValueError:
            raise InputError(name, f"cannot read {text!r}: expected {self.allowed()}") from None
        return self.check(value, name)

    def check(self, value, field_name: str | None = None):
        name = field_name or self.name
        if value is None:
            if self.optional:
                return None
            raise InputError(name, f"a value is required: {self.allowed()}")
        if self.type is float:
            if isinstance(value, bool) or not isinstance(value, (int, float)):
                raise InputError(name, f"got {value!r}: expected {self.allowed()}")
            value = float(value)
            if not math.isfinite(value):
                raise InputError(name, f"got {value!r}: expected {self.allowed()}")
        elif self.type is int:
            if isinstance(value, bool) or not isinstance(value, int):
                if isinstance(value, float) and value.is_integer():
                    value = int(value)
                else:
                    raise InputError(name, f"got {value!r}: expected {self.allowed()}")
        elif self.type is bool:
            if not isinstance(value, bool):
                raise InputError(name, f"got {value!r}: expected {self.allowed()}")
        elif self.type is str and not isinstance(value, str):
            raise InputError(name, f"got {value!r}: expected {self.allowed()}")
        if self.choices is not None and value not in self.choices:
            raise InputError(name, f"got {value!r}: expected {self.allowed()}")
        if self.type in (int, float):
            bad = (self.lo is not None and (value < self.lo or (self.lo_open and value == self.lo))) or \
                  (self.hi is not None and (value > self.hi or (self.hi_open and value == self.hi)))
            if bad:
                raise InputError(name, f"got {value:g}: expected {self.allowed()}")
        return value

    def describe(self) -> dict:
        return {"default": self.default, "unit": self.unit, "allowed": self.allowed(), "doc": self.doc}


def param(default, unit: str = "", doc: str = "", **spec) -> Any:
    """A dataclass field carrying a :class:`Parameter` in its metadata."""
    if "type" not in spec:
        spec["type"] = type(default) if default is not None else float
    return field(default=default, metadata={"parameter": (unit, doc, spec)})


def parameters_of(cls) -> dict[str, Parameter]:
    """The declared parameters of a params dataclass, by name, in declaration order."""
    out = {}
    for f in dataclasses.fields(cls):
        meta = f.metadata.get("parameter")
        if meta is None:
            continue
        unit, doc, spec = meta
        out[f.name] = Parameter(name=f.name, default=f.default, unit=unit, doc=doc, **spec)
    return out


def check_dataclass(obj) -> None:
    for name, p in parameters_of(type(obj)).items():
        object.__setattr__(obj, name, p.check(getattr(obj, name)))


def from_overrides(cls, overrides: dict[str, str]):
    """Build a params dataclass from ``--set NAME=VALUE`` strings; unknown names are errors."""
    spec = parameters_of(cls)
    values = {}
    for name, text in overrides.items():
        if name not in spec:
            known = ", ".join(spec)
            raise InputError(name, f"unknown parameter; this scenario has: {known}")
        values[name] = spec[name].parse(text)
    dim = values.get("dim", spec["dim"].default if "dim" in spec else None)
    for name in values:
        if spec[name].dims is not None and dim not in spec[name].dims:
            raise InputError(name, f"applies with dim {' or '.join(map(str, spec[name].dims))} only; "
                                   f"got dim {dim}, where it would be ignored")
    return cls(**values)


@dataclass(frozen=True)
class RunParams:
    """Parameters every scenario has: resolution, time, output and solver settings."""

    dim: int = param(2, "", "space dimension", choices=(2, 3))
    l0: float = param(0.01, "m", "initial particle spacing", lo=0.0, lo_open=True, hi=1.0)
    end_time: float = param(1.0, "s", "simulated time", lo=0.0, lo_open=True, hi=1e5)
    frame_dt: float = param(0.05, "s", "interval between output frames", lo=0.0, lo_open=True,
                            hi=1e5)
    dt: float = param(None, "s", "fixed time step (none: adaptive from the Courant limit)",
                      lo=0.0, lo_open=True, hi=1.0, optional=True, type=float)
    courant: float = param(0.2, "", "Courant number C of the adaptive step dt = C l0 / U",
                           lo=0.0, lo_open=True, hi=1.0)
    ppe_rtol: float = param(None, "", "relative residual at which the PPE solve stops (none: "
                            "1e-5 in a scene without grains, 1e-8 with grains; see "
                            "multiphase_mps.config.rtol_for)", lo=1e-14, hi=1e-2, optional=True,
                            type=float)
    ppe_gamma: float = param(None, "",
                             "weight of the density-deviation source in the mixed PPE source (none: "
                             "0.05, or 0.02 in a scene with grains, whose friction changes velocities "
                             "after the pressure correction), at the reference step of "
                             "ppe_gamma_rule", lo=0.0, hi=1.0, optional=True, type=float)
    ppe_gamma_rule: str = param("courant", "", "how the density weight follows the time step: courant "
                                "(from the scene's default step, Courant 0.2 at U) or grain (from "
                                "the grain scale's step, Courant 0.2 at sqrt(20 g l0): the same "
                                "packing stiffness, and so the same static friction, in every "
                                "scene, with jams stiffened; see multiphase_mps.integrator."
                                "Simulation.density_gamma)", type=str, choices=GAMMA_RULES)
    ppe_walls: str = param("auto", "", "the PPE's wall rows: neumann (exact hydrostatics), poisson "
                           "(Koshizuka et al. 1998), or auto: neumann in a scene of liquids, poisson "
                           "with grains (see multiphase_mps.ppe)", type=str,
                           choices=("auto", "neumann", "poisson"))
    ppe_reuse: int = param(20, "steps", "most time steps one multigrid hierarchy of the PPE is reused "
                           "(1: rebuilt every step; see multiphase_mps.ppe_reuse)", lo=1, hi=1000)
    ppe_reuse_submerged: str = param("auto", "", "when a free-surface particle of the hierarchy's "
                                     "build is interior now: rebuild the hierarchy, or keep it "
                                     "(the iteration cost balance decides); auto: keep without "
                                     "grains, rebuild with grains (see multiphase_mps.config)",
                                     type=str, choices=("auto", "keep", "rebuild"))
    ppe_method: str = param("amg-cg", "", "the PPE solve: amg-cg (CG and the multigrid V-cycle "
                            "compiled), or amg-cg-scipy (scipy's CG with pyamg's own cycle, the "
                            "reference path; see multiphase_mps.multigrid)", type=str,
                            choices=("amg-cg", "amg-cg-scipy"))
    ppe_smoother: str = param("forward-backward", "", "the multigrid smoother: forward-backward (one "
                              "Gauss-Seidel sweep before the coarse correction, one backward after) "
                              "or symmetric (two on each side, pyamg's default; see "
                              "multiphase_mps.multigrid)", type=str,
                              choices=("forward-backward", "symmetric"))
    ppe_smoother_blocks: int = param(1, "", "Gauss-Seidel blocks swept in parallel in the compiled "
                                     "V-cycle (1: sequential, as pyamg; see multiphase_mps.multigrid)",
                                     lo=1, hi=64)
    jitter: float = param(0.0, "l0", "random displacement of the initial lattice (max, per axis)",
                          lo=0.0, hi=0.2)
    seed: int = param(0, "", "random seed of the jitter", lo=0, hi=2**31 - 1)
    buoyancy_correction: bool = param(True, "", "in a scene of several densities, the heavier "
                                      "particle of an unlike pair feels -(1/rho_i) grad p (Archimedes; "
                                      "see multiphase_mps.buoyancy)", type=bool)
    ds_distance: float = param(1.0, "l0", "pair stabilisation below this distance (0: off; it keeps "
                               "liquid particles apart, see operators.dynamic_stabilization)",
                               lo=0.0, hi=1.0)
    step_retries: int = param(3, "", "times a step in which a particle would move more than one "
                              "spacing (the Courant check) is taken again with half the step before "
                              "the run stops; adaptive steps only (0: stop at once)", lo=0, hi=10)

    def __post_init__(self):
        check_dataclass(self)
