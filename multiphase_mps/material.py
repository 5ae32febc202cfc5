"""The material-model base class: declared parameters, fields, terms and mixing rules.

A material *model* (``fluid``, ``granular``, a user's own) is a subclass of
:class:`MaterialModel`; a material *definition* (``materials/water.toml``) names a model and gives
its parameter values; a *scene material* is a model instance with a unique scene name.

A model declares
- ``parameters``: :class:`~multiphase_mps.params.Parameter` specs with units and ranges, checked
  when the instance is made (bad values fail before any compute);
- ``fields()``: the per-particle fields its active terms need (allocated only then);
- ``terms(scene)``: its *active* terms only; a zero coefficient means no term;
- ``mixing``: the documented rule by which each of its pair parameters meets another material's.

Materials never touch the PPE matrix: they give it a density (and the collision model its
distance ``a`` and restitution ``b``, and the pressure correction its gradient form).
"""
from __future__ import annotations

from dataclasses import dataclass, replace
from types import MappingProxyType
from typing import ClassVar, Mapping, Sequence

from .errors import InputError
from .params import Parameter
from .terms import FieldSpec, Term

COLLISION_PARAMETERS = (
    Parameter("collision_distance", 0.85, "l0",
              "distance a (in l0) below which approaching pairs collide", lo=0.0, hi=1.0),
    Parameter("restitution", 0.2, "", "restitution coefficient b of the collision model",
              lo=0.0, hi=1.0),
)


@dataclass(frozen=True)
class SceneInfo:
    """What a material may know of the scene when it chooses its terms."""

    dim: int
    l0: float
    materials: tuple["MaterialModel", ...]

    def names_of_kind(self, kind: str) -> tuple[str, ...]:
        return tuple(m.name for m in self.materials if m.kind == kind)


class MaterialModel:
    """Base class of material models (see the module docstring)."""

    model: ClassVar[str] = ""
    kind: ClassVar[str] = ""
    description: ClassVar[str] = ""
    parameters: ClassVar[tuple[Parameter, ...]] = ()
    mixing: ClassVar[Mapping[str, str]] = MappingProxyType({})
    #: a model's own defaults of the collision parameters (grains: the paper's a = 0.97)
    collision_defaults: ClassVar[Mapping[str, float]] = MappingProxyType({})
    #: form of the pressure gradient on this material's particles, one of
    #: :data:`~multiphase_mps.pressure_gradient.GRADIENT_FORMS`: ``"consistent"`` (liquids: a
    #: resting liquid is neutral to shear) or ``"minimum"`` (Koshizuka & Oka's repulsive form:
    #: cohesionless grains never pull on each other); see :mod:`multiphase_mps.pressure_gradient`
    pressure_gradient: ClassVar[str] = "consistent"
    #: whether every pair kernel of the model's terms takes a periodic scene's separations to the
    #: nearest image (``ctx.period``, :mod:`multiphase_mps.periodic`); a periodic scene refuses a
    #: material that does not say so, rather than let its pairs across the seam go wrong silently
    periodic_ready: ClassVar[bool] = False

    def __init__(self, name: str, values: Mapping | None = None, source: str = ""):
        if not isinstance(name, str) or not name:
            raise InputError("material.name", "a non-empty string is required")
        self.name = name
        self.source = source
        values = dict(values or {})
        spec = {p.name: p for p in self.all_parameters()}
        unknown = sorted(set(values) - set(spec))
        if unknown:
            raise InputError(f"materials.{name}.{unknown[0]}",
                             f"unknown parameter of model {self.model!r}; it has: {', '.join(spec)}")
        resolved = {}
        for pname, p in spec.items():
            resolved[pname] = p.check(values.get(pname, p.default), f"materials.{name}.{pname}")
        self.values = MappingProxyType(resolved)
        self.validate()

    @classmethod
    def all_parameters(cls) -> tuple[Parameter, ...]:
        collision = tuple(replace(p, default=cls.collision_defaults[p.name])
                          if p.name in cls.collision_defaults else p for p in COLLISION_PARAMETERS)
        return tuple(cls.parameters) + collision

    def validate(self) -> None:
        """Cross-parameter checks; override where a model has them."""

    @property
    def density(self) -> float:
        """Density [kg/m^3], the one number the shared PPE needs from a material."""
        return float(self.values["density"])

    def fields(self) -> Mapping[str, FieldSpec]:
        return {}

    def time_step_limits(self, dim: int, l0: float) -> Mapping[str, float]:
        """Explicit stability limits this material's terms put on dt: {description: seconds}.

        The engine takes the smallest of these, the Courant and the viscous limit, and checks a
        fixed dt against them before any compute.
        """
        return {}

    def terms(self, scene: SceneInfo) -> Sequence[Term]:
        return ()

    def describe(self) -> dict:
        units = {p.name: p.unit for p in self.all_parameters()}
        return {"name": self.name, "model": self.model, "kind": self.kind,
                "parameters": {k: {"value": v, "unit": units[k]} for k, v in self.values.items()},
                "source": self.source}

    def __repr__(self) -> str:
        vals = ", ".join(f"{k}={v:g}" if isinstance(v, float) else f"{k}={v}"
                         for k, v in self.values.items())
        return f"{type(self).__name__}({self.name!r}, {vals})"
