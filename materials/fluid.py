"""The Newtonian fluid: viscosity by the MPS Laplacian model.

.. math::

    \\left.\\frac{Du}{Dt}\\right|_{visc,i} = \\nu \\langle \\nabla^2 u \\rangle_i
      = \\frac{2d}{\\lambda_0 n_0} \\sum_j \\nu_{ij} (u_j - u_i) w_{ij}

(paper Eq. 2, :math:`\\mu \\nabla^2 u / \\rho`; Koshizuka & Oka 1996). With several fluids the
pair viscosity is the harmonic mean :math:`\\nu_{ij} = 2\\nu_i\\nu_j/(\\nu_i+\\nu_j)` (the mixing
rule of Shakibaeinia & Jin 2012 for multiphase MPS); against a wall particle, at rest, the fluid's
own value (no slip). The term is in the plan only when ``kinematic_viscosity > 0``.

Surface tension (``surface_tension`` sigma > 0 only) by the inter-particle potential of Kondo,
Koshizuka & Takimoto (2007): particles of the same fluid attract with the pair force
``-C P'(r) e_ij``, ``P(r) = (r - 3/2 l0 + 1/2 re)(r - re)^2 / 3`` (zero beyond ``re``, largest at
``l0``), and ``C`` is fixed by the surface energy of a flat lattice surface,

.. math::  \\sigma = \\frac{C}{2 l_0^{d-1}} \\sum_{o_z > 0} o_z P(|o| l_0)

(breaking the pairs that cross a plane makes two surfaces; :func:`potential_coefficient`). The
model needs neither curvature nor surface normals, conserves momentum pair by pair, and lets the
PPE build the Laplace pressure inside a drop, on top of a cohesive pressure that does not depend
on R: like any pair attraction the potential pulls the surface layer inward with its attraction
across a lattice plane per unit area, :func:`cohesive_pressure`, 2.25 sigma / l0 in 2D (51.8 Pa
at sigma 0.023 N/m and l0 1 mm, where the fit over two drops gives 56.5 Pa: 34 times the
Laplace pressure of a drop of 15 l0), and the PPE, whose surface rows are ``p = 0``, holds it
with that much more pressure inside.

It was chosen over the paper's continuum surface force because curvature from number density
is noisy at R of 15 l0 (Nomura et al. 2001 report tens of percent). The sharp form of the CSF
was also tried (session 19, not kept): the Young-Laplace jump ``p = sigma kappa`` as the value of
the free-surface rows of the PPE, kappa the divergence along the surface of the number-density
normal, both smoothed along the surface. It gives the inside pressure of a resting drop with no
offset (mirror surface rows): within 1 % of sigma/R at R = 15 l0 (nu = 1e-5 and 1e-4 m2/s), 8 %
low at 25 l0 (nu = 1e-4). But nothing then holds the surface particles to the drop: with
water's nu = 1e-6 the drop pairs up (with mirror rows the mean nearest-neighbour distance fell
from 1.0 to 0.88 l0 in 0.9 s) and sheds particles, after 0.2 s with ``p = sigma kappa`` Dirichlet
rows and after 0.85 s with mirror rows, and a square drop sheds its corners even at nu = 1e-5.
The potential's pair cohesion is what a drop of particles needs.

Only particles of one fluid attract each other (no potential with walls or other materials: a
90-degree-like contact and, between two fluids, no adhesion). Time step: the capillary limit
``dt <= sqrt(rho l0^3 / (2 pi sigma))`` (Brackbill et al. 1992).

Parameters
----------
density : float
    [kg/m^3], (0, 100000].
kinematic_viscosity : float
    nu [m^2/s], [0, 10]; 0 means an inviscid fluid and no viscosity term.
surface_tension : float
    sigma [N/m], [0, 10]; 0 (the default) means no surface-tension term.
collision_distance, restitution
    The collision model's ``a`` [l0] and ``b`` (method.md section 2 step 2). Fluids default to
    ``a = 0.85``: at the grains' 0.97 the model fires on a large share of ordinary pairs of a
    compressed fluid and damps the flow (method.md allows 0.5 to 0.85 for fluids).

References
----------
Koshizuka S., Oka Y. (1996), Nucl. Sci. Eng. 123:421-434.
Shakibaeinia A., Jin Y.-C. (2012), Int. J. Numer. Meth. Fluids 69:1049-1071.
Kondo M., Koshizuka S., Takimoto M. (2007), Surface tension model using inter-particle force in
particle method, ASME/JSME Fluids Engineering Conference, FEDSM2007-37215.
Brackbill J.U., Kothe D.B., Zemach C. (1992), J. Comput. Phys. 100:335-354.
"""
from __future__ import annotations

import itertools
import math
from types import MappingProxyType

import numpy as np

from multiphase_mps.material import MaterialModel, SceneInfo
from multiphase_mps.params import Parameter
from multiphase_mps.terms import Form, Stage, Term

from .fluid_kernels import potential_derivative, surface_tension_potential, viscosity_laplacian


def _offsets_above(dim: int, re_factor: float):
    """Lattice offsets o (in l0) with o_z > 0 and |o| < re_factor, each with its length |o|."""
    reach = int(math.ceil(re_factor))
    for o in itertools.product(range(-reach, reach + 1), repeat=dim):
        r = float(np.linalg.norm(o))
        if o[-1] > 0 and r < re_factor:
            yield o, r


def potential_sum(dim: int, re_factor: float = 2.1) -> float:
    """sum_{o_z > 0} o_z P(|o|) over lattice offsets within re, in units of l0^3 (module doc)."""
    return sum(o[-1] * (r - 1.5 + 0.5 * re_factor) * (r - re_factor) ** 2 / 3.0
               for o, r in _offsets_above(dim, re_factor))


def cohesive_pressure(sigma: float, l0: float, dim: int, re_factor: float = 2.1) -> float:
    """The potential's cohesive pressure [Pa]: its attraction across a lattice plane per unit
    area, ``C sum_{o_z > 0} (o_z^2 / |o|) max(-P'(|o| l0), 0) / l0^(d-1)`` (the normal component
    of each pair force that crosses the plane, counted once per plane it crosses: o_z of them).

    A flat surface layer is pulled inward by this much per unit area, so the PPE pressure of the
    fluid under it (surface rows ``p = 0``) is this, and that of a drop this plus sigma/R: the
    offset that the droplet scenario fits as ``cohesive_pressure`` (module docstring). 2D:
    2.25 sigma / l0 at re = 2.1 l0; 3D: 3.04 sigma / l0.
    """
    C = potential_coefficient(sigma, l0, dim, re_factor)
    re = re_factor * l0
    # the kernel's Python function, not its compiled dispatcher: a call from Python compiles and
    # caches an entry that names the module it was imported as, and a cache written under
    # another name (the plugins import as ``mps_materials``, a checkout's folder is ``materials``)
    # made ``mps run droplet`` fail with "No module named 'materials'" (session 21)
    dP = potential_derivative.py_func
    s = sum(o[-1] ** 2 / r * max(-dP(r * l0, l0, re), 0.0)
            for o, r in _offsets_above(dim, re_factor))
    return C * s / l0 ** (dim - 1)


def potential_coefficient(sigma: float, l0: float, dim: int, re_factor: float = 2.1) -> float:
    """C of the Kondo potential that gives a flat surface the tension ``sigma`` [N/m].

    2D: [N/m^3] (energies per unit depth); 3D: [N/m^2].
    """
    return 2.0 * sigma * l0 ** (dim - 1) / (potential_sum(dim, re_factor) * l0 ** 3)


def capillary_dt_limit(density: float, sigma: float, l0: float) -> float:
    """dt <= sqrt(rho l0^3 / (2 pi sigma)) [s] (Brackbill et al. 1992); infinite for sigma = 0."""
    return math.sqrt(density * l0 ** 3 / (2.0 * math.pi * sigma)) if sigma > 0 else math.inf


class NewtonianFluid(MaterialModel):
    """A Newtonian liquid (see the module docstring)."""

    model = "fluid"
    kind = "fluid"
    description = "Newtonian fluid: viscosity (MPS Laplacian)"
    #: its pair kernels take ``ctx.period`` (the surface tension's; the viscosity reads only the
    #: neighbour list's weights)
    periodic_ready = True
    parameters = (
        Parameter("density", 1000.0, "kg/m3", "mass density", lo=0.0, lo_open=True, hi=1e5),
        Parameter("kinematic_viscosity", 1e-6, "m2/s", "kinematic viscosity nu", lo=0.0, hi=10.0),
        Parameter("surface_tension", 0.0, "N/m", "surface tension sigma (0: no surface-tension term)",
                  lo=0.0, hi=10.0),
    )
    mixing = MappingProxyType({
        "kinematic_viscosity": "harmonic mean of the two fluids; the fluid's own against a wall",
        "collision": "arithmetic mean of a and b; the material's own against a wall",
        "surface_tension": "cohesion within one fluid only: no potential with walls or other materials",
    })

    @property
    def pressure_gradient(self) -> str:
        """``"consistent"``, or ``"minimum"`` with surface tension (multiphase_mps.pressure_gradient).

        The Kondo potential pulls every pair of the fluid together; the minimum form's pair
        repulsion is what holds the particles apart against it. Measured (``droplet``, square,
        R = 15 mm, 2D l0 = 1 mm): with the consistent form the drop sheds a particle at t = 0.28 s
        (0.83 s without the surface plane fit); with the minimum form it rounds in one piece.
        """
        return "minimum" if self.values["surface_tension"] > 0.0 else "consistent"

    def time_step_limits(self, dim: int, l0: float) -> dict[str, float]:
        """Explicit limits this material puts on dt [s] (the engine takes the smallest)."""
        sigma = self.values["surface_tension"]
        if sigma <= 0:
            return {}
        return {"capillary limit sqrt(rho l0^3 / (2 pi sigma)) of " + self.name:
                capillary_dt_limit(self.density, sigma, l0)}

    def terms(self, scene: SceneInfo):
        terms = self._viscosity(scene)
        sigma = self.values["surface_tension"]
        if sigma > 0.0:
            terms.append(self._surface_tension(scene, sigma))
        return terms

    def _surface_tension(self, scene: SceneInfo, sigma: float) -> Term:
        C = potential_coefficient(sigma, scene.l0, scene.dim)
        per_volume = C / (self.density * scene.l0 ** scene.dim)
        name = self.name

        def run(ctx):
            nbr = ctx.nbr
            coef = np.zeros(len(ctx.material_names) + 1)
            coef[ctx.material_index_of[name]] = per_volume
            surface_tension_potential(ctx.indices(name), ctx.x, ctx.mat, ctx.kind, nbr.start, nbr.j,
                                      coef, ctx.lattice.l0, ctx.lattice.re, ctx.acc, ctx.period)

        return Term(key="fluid.surface_tension", stage=Stage.EXPLICIT, material=name, run=run,
                    sources=(name,), form=Form.PAIR, reads=("x",), writes=("acc",),
                    supplies_energy=True,
                    doc="inter-particle potential of Kondo et al. 2007, C from the flat-surface energy",
                    parameters={"sigma": sigma, "C": C})

    def _viscosity(self, scene: SceneInfo) -> list[Term]:
        nu = self.values["kinematic_viscosity"]
        if nu <= 0.0:
            return []
        sources = scene.names_of_kind("fluid") + ("wall",)

        def run(ctx, sources=sources):
            nbr = ctx.nbr
            viscosity_laplacian(ctx.indices(self.name), ctx.v, ctx.mat, ctx.kind, nbr.start, nbr.j,
                                nbr.w, ctx.source_mask(sources), ctx.table("kinematic_viscosity"),
                                ctx.lattice.lap_coef, ctx.acc)

        return [Term(key="fluid.viscosity", stage=Stage.EXPLICIT, material=self.name, run=run,
                     sources=sources, form=Form.PAIR, reads=("v",), writes=("acc",),
                     doc="nu <lap u> (MPS Laplacian), harmonic-mean pair viscosity",
                     parameters={"nu": nu})]
