"""Hydrostatic column: water at rest in an open tank, checked against p = rho g (h - z).

Setup: a tank of inner width ``width`` (and ``width`` deep in 3D) filled with water to
``water_height``; no initial motion. After settling (``settle_time``, about 1 s) the pressure of
every particle is averaged over the remaining ``end_time - settle_time`` (0.5 s by default) and
compared with rho g (h - z), h the top particle's height plus l0/2 (method.md section 5).

``periodic = true``: an infinite layer instead of a column, periodic along the horizontal axes
with period ``width`` over a floor of the same length and no side walls (the test of the engine's
periodic boundaries, :mod:`multiphase_mps.periodic`: the same hydrostatic pressure everywhere,
the seam included).

Reference: the analytic hydrostatic pressure. Runtime: a few seconds at the default l0 = 10 mm
(400 particles in 2D); about a minute in 3D.
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from multiphase_mps import ParticleBlock, Probe, RunParams, Scene, param
from multiphase_mps.analysis import PressureAverager
from multiphase_mps.geometry import block, jitter
from multiphase_mps.operators import MATERIAL

from mps_scenarios.common import (fall_velocity, material, require_resolution, script_main,
                                  tank_or_periodic_layer)

NAME = "hydrostatic"
DESCRIPTION = "a resting water column in an open tank, against p = rho g (h - z)"


@dataclass(frozen=True)
class Params(RunParams):
    l0: float = param(0.01, "m", "initial particle spacing", lo=0.0, lo_open=True, hi=1.0)
    end_time: float = param(1.5, "s", "simulated time", lo=0.0, lo_open=True, hi=1e5)
    frame_dt: float = param(0.1, "s", "interval between output frames", lo=0.0, lo_open=True, hi=1e5)
    width: float = param(0.2, "m", "inner width of the tank (and depth in 3D)", lo=0.0, lo_open=True, hi=100.0)
    water_height: float = param(0.2, "m", "height of the water column", lo=0.0, lo_open=True, hi=100.0)
    tank_height: float = param(0.3, "m", "height of the tank walls", lo=0.0, lo_open=True, hi=100.0)
    settle_time: float = param(1.0, "s", "time after which pressures are averaged", lo=0.0, hi=1e5)
    material: str = param("water", "", "material of the column (a name from `mps list`)")
    periodic: bool = param(False, "", "an infinite layer: periodic along the horizontal axes with "
                           "period width, no side walls", type=bool)

    def __post_init__(self):
        super().__post_init__()
        from multiphase_mps import InputError

        if self.water_height > self.tank_height:
            raise InputError("water_height", f"got {self.water_height:g} m: allowed (0, "
                             f"{self.tank_height:g}] m (the tank is {self.tank_height:g} m high)")
        if self.settle_time >= self.end_time:
            raise InputError("settle_time", f"got {self.settle_time:g} s: allowed [0, {self.end_time:g}) s "
                                            "(it must end before end_time)")


def build_scene(p: Params) -> Scene:
    require_resolution(p.l0, min(p.width, p.water_height), "water column")
    dim = p.dim
    lo = np.zeros(dim)
    hi = np.full(dim, p.width)
    hi[-1] = p.tank_height
    fill_hi = hi.copy()
    fill_hi[-1] = p.water_height
    x = jitter(block(lo, fill_hi, p.l0), p.jitter * p.l0, p.seed)
    water = material(p.material)
    averager = PressureAverager(start=p.settle_time)
    walls, domain, periodic = tank_or_periodic_layer(lo, hi, p.l0, p.tank_height, p.periodic)
    return Scene(
        name=NAME, dim=dim, l0=p.l0, materials=[water],
        blocks=[ParticleBlock(water.name, x, "column")],
        walls=walls,
        domain=domain, escape_above=float(hi[-1]),
        periodic=periodic,
        velocity_scale=fall_velocity(p.water_height),
        velocity_scale_basis=f"sqrt(2 g H), H = water height {p.water_height:g} m",
        probes=[Probe("max_speed", averager, every=0.0)],
        info={"averager": averager, "tank_lo": lo, "tank_hi": hi},
    )


def postprocess(result) -> dict:
    sim, p = result.sim, result.params
    av: PressureAverager = sim.scene.info["averager"]
    rho = sim.materials[0].density
    err = av.error(rho, sim.scene.gravity)
    a = sim.state.arrays
    rows = a["kind"] == MATERIAL
    x = sim.wrapped(a["x"])[rows]
    lo, hi = sim.scene.info["tank_lo"], sim.scene.info["tank_hi"]
    outside = int(np.sum(np.any((x < lo) | (x > hi), axis=1)))
    h = err.get("water_level", p.water_height)
    scale = float(np.sqrt(sim.scene.gravity * h))
    return {"pressure": err, "max_speed_after_settling": av.max_speed_after_start,
            "speed_scale_sqrt_gh": scale,
            "max_speed_ratio": av.max_speed_after_start / scale,
            "particles_outside_tank": outside}


if __name__ == "__main__":
    script_main(NAME)
