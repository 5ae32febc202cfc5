"""Stages, terms, field specifications and the context handed to a term; nothing physical.

A material contributes *terms*. A term states its stage of the step (method.md section 2), the
material it acts on (``material``), the materials it reads as neighbours (``sources``, the word
``"wall"`` for wall particles), its form (a pair term over neighbours, or a whole-scene pass such
as a column sum), the fields it reads and writes, and a ``run(ctx)`` callable that does nothing but
call one numba kernel with arrays from the :class:`Context`.
"""
from __future__ import annotations

import enum
from dataclasses import dataclass, field
from typing import Callable

import numpy as np

from .kernel import LatticeConstants


class Stage(enum.IntEnum):
    """Where in the semi-implicit step a term runs (method.md section 2)."""

    PREPARE = 0   # before the explicit prediction, e.g. a column sum of accumulated weight
    EXPLICIT = 1  # adds an acceleration [m/s^2] to ctx.acc before u* = u^n + dt a
    CORRECT = 2   # after the pressure correction, acts on the velocity u** (ctx.v), step 6


class Form(str, enum.Enum):
    PAIR = "pair"      # a gather loop over each particle's neighbours
    SCENE = "scene"    # a whole-scene pass (binning, column sums, reductions)


#: Fields the engine owns; a term may read these without declaring them.
CORE_FIELDS = ("x", "v", "acc", "p", "n", "rho", "mat", "kind", "id", "free_surface",
               "neighbor_count", "inv_mass", "acc_last")
# ``acc_last`` is kept only when a term reads it: the total acceleration of the previous step,
# ``(u^{n+1} - u^n)/dt`` without the collision impulses [m/s^2].


@dataclass(frozen=True)
class FieldSpec:
    """A per-particle field a material needs: ``components`` 1 (scalar) or ``"dim"`` (vector)."""

    name: str
    components: int | str = 1
    dtype: str = "float64"
    default: float = 0.0
    doc: str = ""
    output: bool = True

    def allocate(self, n: int, dim: int) -> np.ndarray:
        shape = (n,) if self.components == 1 else (n, dim if self.components == "dim" else int(self.components))
        return np.full(shape, self.default, dtype=self.dtype)


@dataclass(frozen=True)
class Term:
    """One active term of the plan (see the module docstring)."""

    key: str
    stage: Stage
    material: str
    run: Callable[["Context"], None]
    sources: tuple[str, ...] = ()
    form: Form = Form.PAIR
    reads: tuple[str, ...] = ()
    writes: tuple[str, ...] = ()
    doc: str = ""
    parameters: dict = field(default_factory=dict)
    #: materials whose particles the term acts on, when more than its owner ``material`` (a term
    #: shared by several materials, such as friction between all grain populations)
    group: tuple[str, ...] = ()
    #: the term releases stored energy into motion (a surface potential): the engine's check on
    #: created energy is then off (every other term may only take energy out)
    supplies_energy: bool = False

    @property
    def acts_on(self) -> tuple[str, ...]:
        return self.group or (self.material,)


@dataclass
class Context:
    """What a term may use: particle arrays, the neighbour list, constants and lookups.

    ``nbr`` is the neighbour list at the positions the stage works on: ``x^n`` for PREPARE and
    EXPLICIT, the predicted ``x*`` for CORRECT (after the pressure correction).
    """

    arrays: dict
    fields: dict
    nbr: object
    lattice: LatticeConstants
    gravity: np.ndarray
    dt: float
    time: float
    material_names: tuple[str, ...]
    material_index_of: dict
    _indices: dict
    _tables: dict
    #: per-run arrays a term keeps between steps (checkpointed with the state)
    store: dict = field(default_factory=dict)

    def __getattr__(self, name):
        arrays = self.__dict__.get("arrays")
        if arrays is not None and name in arrays:
            return arrays[name]
        raise AttributeError(name)

    @property
    def period(self):
        """Per-axis period [m] of a periodic scene (0 along the other axes), or None: pass it to
        every pair kernel, whose separations are then taken to the nearest image
        (:mod:`multiphase_mps.periodic`)."""
        return getattr(self.nbr, "period", None)

    @property
    def origin(self):
        """The domain's low corner, where a periodic axis's period starts (None if none is)."""
        return getattr(self.nbr, "origin", None)

    @property
    def wall_index(self) -> int:
        """Material index that wall and dummy particles carry (one past the materials)."""
        return len(self.material_names)

    def indices(self, material: str) -> np.ndarray:
        """Indices (into the particle arrays, as sorted now) of one material's particles."""
        return self._indices[material]

    def source_mask(self, sources: tuple[str, ...]) -> np.ndarray:
        """Boolean array over material indices (walls last): which ones a term reads."""
        mask = np.zeros(len(self.material_names) + 1, dtype=np.bool_)
        for s in sources:
            mask[self.wall_index if s == "wall" else self.material_index_of[s]] = True
        return mask

    def table(self, parameter: str, default: float = 0.0) -> np.ndarray:
        """Per-material-index values of a material parameter (``default`` where absent)."""
        key = (parameter, default)
        if key not in self._tables:
            self._tables[key] = np.array(
                [self._tables["__materials__"][m].values.get(parameter, default)
                 for m in self.material_names] + [default], dtype=np.float64)
        return self._tables[key]
