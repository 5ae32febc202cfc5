"""Two fluid layers at rest: a heavy liquid under a light one, against the piecewise rho g h.

Setup: an open tank of inner width ``width`` (and as deep in 3D); the ``lower`` fluid (a material
definition, water by default) fills it to ``lower_height``, a lighter ``upper`` fluid of density
``lower density / density_ratio`` and viscosity ``upper_viscosity`` lies on it to
``upper_height`` more. Both share the one variable-density PPE (method.md section 2 step 4: pair
coefficient 2/(rho_i + rho_j) in the matrix and in the correction). After ``settle_time`` the
pressure of every particle is averaged and compared with the piecewise hydrostatic pressure
(:meth:`multiphase_mps.analysis.PressureAverager.layered_error`), each layer's top the highest
averaged particle of that fluid plus l0/2.

The density ratio is the test of the multiphase PPE: 2 and 4 (the paper's mixes), 10, 100 and
1000 (water under air). Above the engine's limit
(:data:`multiphase_mps.config.MAX_DENSITY_RATIO`) a run is refused before any compute.

Metrics: the pressure error (overall and per layer), the interface level against its initial
height, the largest speed after settling against sqrt(g h), particles outside the tank, and how
many particles of each fluid are found on the wrong side of the interface (mixing).
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from multiphase_mps import InputError, ParticleBlock, Probe, RunParams, Scene, load_material, param
from multiphase_mps.analysis import PressureAverager
from multiphase_mps.config import MAX_DENSITY_RATIO
from multiphase_mps.geometry import block, jitter
from multiphase_mps.operators import MATERIAL

from mps_scenarios.common import (domain_around, fall_velocity, material, require_resolution,
                                  script_main, tank_walls)

NAME = "two_layer_hydrostatic"
DESCRIPTION = "a heavy liquid under a light one at rest, against the piecewise hydrostatic pressure"


@dataclass(frozen=True)
class Params(RunParams):
    l0: float = param(0.01, "m", "initial particle spacing", lo=0.0, lo_open=True, hi=1.0)
    end_time: float = param(2.0, "s", "simulated time", lo=0.0, lo_open=True, hi=1e5)
    frame_dt: float = param(0.1, "s", "interval between output frames", lo=0.0, lo_open=True, hi=1e5)
    width: float = param(0.2, "m", "inner width of the tank (and depth in 3D)", lo=0.0,
                         lo_open=True, hi=100.0)
    lower_height: float = param(0.1, "m", "thickness of the lower (heavy) layer", lo=0.0,
                                lo_open=True, hi=100.0)
    upper_height: float = param(0.1, "m", "thickness of the upper (light) layer", lo=0.0,
                                lo_open=True, hi=100.0)
    tank_height: float = param(0.3, "m", "height of the tank walls", lo=0.0, lo_open=True, hi=100.0)
    settle_time: float = param(1.0, "s", "time after which pressures are averaged", lo=0.0, hi=1e5)
    lower: str = param("water", "", "material of the lower layer (a fluid from `mps list`)")
    density_ratio: float = param(2.0, "", "density of the lower fluid over that of the upper",
                                 lo=1.0, lo_open=True, hi=MAX_DENSITY_RATIO)
    upper_viscosity: float = param(1e-6, "m2/s", "kinematic viscosity of the upper fluid",
                                   lo=0.0, hi=10.0)

    def __post_init__(self):
        super().__post_init__()
        if self.lower_height + self.upper_height > self.tank_height:
            raise InputError("upper_height", f"got {self.upper_height:g} m: allowed (0, "
                             f"{self.tank_height - self.lower_height:g}] m (both layers must fit "
                             f"in the {self.tank_height:g} m tank)")
        if self.settle_time >= self.end_time:
            raise InputError("settle_time", f"got {self.settle_time:g} s: allowed [0, "
                                            f"{self.end_time:g}) s (it must end before end_time)")


def _materials(p: Params):
    lower = material(p.lower)
    if lower.kind != "fluid":
        raise InputError("lower", f"got {p.lower!r}, a {lower.kind}: allowed a fluid material "
                                     "(e.g. water)")
    upper = load_material(p.lower, {"density": lower.density / p.density_ratio,
                                    "kinematic_viscosity": p.upper_viscosity}, name="upper")
    return lower, upper


def build_scene(p: Params) -> Scene:
    require_resolution(p.l0, min(p.width, p.lower_height, p.upper_height), "layers", minimum=6)
    dim = p.dim
    lower, upper = _materials(p)
    lo = np.zeros(dim)
    hi = np.full(dim, p.width)
    hi[-1] = p.tank_height
    x = jitter(block(lo, np.r_[hi[:-1], p.lower_height + p.upper_height], p.l0), p.jitter * p.l0, p.seed)
    below = x[:, -1] < p.lower_height
    averager = PressureAverager(start=p.settle_time)
    return Scene(
        name=NAME, dim=dim, l0=p.l0, materials=[lower, upper],
        blocks=[ParticleBlock(lower.name, x[below], "lower layer"),
                ParticleBlock(upper.name, x[~below], "upper layer")],
        walls=[tank_walls(lo, hi, p.l0)],
        domain=domain_around(lo, hi, p.l0, headroom=p.tank_height), escape_above=float(hi[-1]),
        velocity_scale=fall_velocity(p.lower_height + p.upper_height),
        velocity_scale_basis=f"sqrt(2 g H), H = both layers {p.lower_height + p.upper_height:g} m",
        probes=[Probe("max_speed", averager, every=0.0)],
        info={"averager": averager, "tank_lo": lo, "tank_hi": hi},
    )


def postprocess(result) -> dict:
    sim, p = result.sim, result.params
    av: PressureAverager = sim.scene.info["averager"]
    layers = [(k, m.density) for k, m in enumerate(sim.materials)]
    err = av.layered_error(layers, sim.scene.gravity)
    a = sim.state.arrays
    rows = a["kind"] == MATERIAL
    x, mat = a["x"][rows], a["mat"][rows]
    lo, hi = sim.scene.info["tank_lo"], sim.scene.info["tank_hi"]
    outside = int(np.sum(np.any((x < lo) | (x > hi), axis=1)))
    h = err.get("surface_level", p.lower_height + p.upper_height)
    interface = err["interfaces"][0] if err.get("interfaces") else float("nan")
    # mixing: particles more than 2 l0 on the wrong side of the interface
    z = x[:, -1]
    misplaced = int(np.sum((mat == 0) & (z > interface + 2 * p.l0)) +
                    np.sum((mat == 1) & (z < interface - 2 * p.l0)))
    scale = float(np.sqrt(sim.scene.gravity * h))
    return {"pressure": err, "density_ratio": p.density_ratio,
            "interface_level": interface, "interface_initial": p.lower_height,
            "misplaced_particles": misplaced,
            "max_speed_after_settling": av.max_speed_after_start, "speed_scale_sqrt_gh": scale,
            "max_speed_ratio": av.max_speed_after_start / scale, "particles_outside_tank": outside}


if __name__ == "__main__":
    script_main(NAME)
