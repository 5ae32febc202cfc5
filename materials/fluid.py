"""The Newtonian fluid: viscosity by the MPS Laplacian model.

.. math::

    \\left.\\frac{Du}{Dt}\\right|_{visc,i} = \\nu \\langle \\nabla^2 u \\rangle_i
      = \\frac{2d}{\\lambda_0 n_0} \\sum_j \\nu_{ij} (u_j - u_i) w_{ij}

(paper Eq. 2, :math:`\\mu \\nabla^2 u / \\rho`; Koshizuka & Oka 1996). With several fluids the
pair viscosity is the harmonic mean :math:`\\nu_{ij} = 2\\nu_i\\nu_j/(\\nu_i+\\nu_j)` (the mixing
rule of Shakibaeinia & Jin 2012 for multiphase MPS); against a wall particle, at rest, the fluid's
own value (no slip). The term is in the plan only when ``kinematic_viscosity > 0``.

Parameters
----------
density : float
    [kg/m^3], (0, 100000].
kinematic_viscosity : float
    nu [m^2/s], [0, 10]; 0 means an inviscid fluid and no viscosity term.
collision_distance, restitution
    The collision model's ``a`` [l0] and ``b`` (method.md section 2 step 2). Fluids default to
    ``a = 0.85``: at the grains' 0.97 the model fires on a large share of ordinary pairs of a
    compressed fluid and damps the flow (method.md allows 0.5 to 0.85 for fluids).

References
----------
Koshizuka S., Oka Y. (1996), Nucl. Sci. Eng. 123:421-434.
Shakibaeinia A., Jin Y.-C. (2012), Int. J. Numer. Meth. Fluids 69:1049-1071.
"""
from __future__ import annotations

from types import MappingProxyType

from multiphase_mps.material import MaterialModel, SceneInfo
from multiphase_mps.params import Parameter
from multiphase_mps.terms import Form, Stage, Term

from .fluid_kernels import viscosity_laplacian


class NewtonianFluid(MaterialModel):
    """A Newtonian liquid (see the module docstring)."""

    model = "fluid"
    kind = "fluid"
    description = "Newtonian fluid: viscosity (MPS Laplacian)"
    parameters = (
        Parameter("density", 1000.0, "kg/m3", "mass density", lo=0.0, lo_open=True, hi=1e5),
        Parameter("kinematic_viscosity", 1e-6, "m2/s", "kinematic viscosity nu", lo=0.0, hi=10.0),
    )
    mixing = MappingProxyType({
        "kinematic_viscosity": "harmonic mean of the two fluids; the fluid's own against a wall",
        "collision": "arithmetic mean of a and b; the material's own against a wall",
    })

    def terms(self, scene: SceneInfo):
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
