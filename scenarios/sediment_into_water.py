"""Sediment in water: a suspension of grains settles through a water column (batch settling).

Setup: an open tank of inner width ``width`` filled with water to ``water_height``; in the
column below ``suspension_height`` a share ``concentration`` of the lattice sites, drawn at
random (``seed``), holds a grain of ``material`` (``sand_1mm`` by default: 2650 kg/m3, 1 mm)
instead of water. The grains feel the granular drag of the granular plugin (physical grain
diameter, Richardson-Zaki hindrance) and their buoyant weight; all share the one PPE.

Reference (Richardson & Zaki 1954): the top of a uniform suspension of concentration c falls at
``w = w0 (1 - c)^n``, w0 the settling velocity of one grain (Ferguson & Church 2004) and n the
exponent of Rowe (1987). The top of the suspension is tracked as the 95th percentile of the
grains' heights; its speed is fitted over the middle of the descent (from 90 % to 40 % of its
starting height), before the grains reach the bed.

Metrics: the measured settling speed against R-Z, w0, n and the grain Reynolds number, where the
grains end (on the floor, under the water) and the water on top.
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from multiphase_mps import InputError, ParticleBlock, Probe, RunParams, Scene, param
from multiphase_mps.geometry import block, jitter
from multiphase_mps.operators import MATERIAL

from mps_materials.drag_kernels import richardson_zaki_exponent, terminal_velocity

from .common import domain_around, fall_velocity, material, require_resolution, script_main, tank_walls

NAME = "sediment_into_water"
DESCRIPTION = "a suspension of sand settles through water, against Richardson-Zaki hindered settling"
TOP_QUANTILE = 95  # [%] the suspension's top: this percentile of the grains' heights
FIT_BAND = (0.9, 0.4)  # share of the starting top height over which the descent is fitted


@dataclass(frozen=True)
class Params(RunParams):
    l0: float = param(0.005, "m", "initial particle spacing", lo=0.0, lo_open=True, hi=1.0)
    end_time: float = param(4.0, "s", "simulated time", lo=0.0, lo_open=True, hi=1e5)
    frame_dt: float = param(0.05, "s", "interval between output frames", lo=0.0, lo_open=True, hi=1e5)
    width: float = param(0.1, "m", "inner width of the tank (and depth in 3D)", lo=0.0, lo_open=True, hi=100.0)
    water_height: float = param(0.2, "m", "height of the water column", lo=0.0, lo_open=True, hi=100.0)
    suspension_height: float = param(0.15, "m", "height up to which the grains are suspended",
                                     lo=0.0, lo_open=True, hi=100.0)
    concentration: float = param(0.1, "", "share of the suspension's sites holding a grain",
                                 lo=0.0, lo_open=True, hi=0.5)
    material: str = param("sand_1mm", "", "the grains (a granular material with grain_diameter > 0)")
    fluid: str = param("water", "", "the liquid (a fluid from `mps list`)")
    ds_distance: float = param(0.0, "l0", "pair stabilisation below this distance (0: off, the "
                               "default here: it keeps grains and water from passing each other, "
                               "settling 0.014 m/s with it against 0.057 without, l0 5 mm)",
                               lo=0.0, hi=1.0)

    def __post_init__(self):
        super().__post_init__()
        if self.suspension_height > self.water_height:
            raise InputError("suspension_height", f"got {self.suspension_height:g} m: allowed (0, "
                             f"{self.water_height:g}] m (inside the water)")


def reference(grains, fluid, g: float, c: float) -> dict:
    """Richardson-Zaki settling speed of a suspension of concentration ``c`` [m/s], with w0 and n."""
    d = float(grains.values["grain_diameter"])
    nu = float(fluid.values["kinematic_viscosity"])
    R = (grains.density - fluid.density) / fluid.density
    w0 = float(terminal_velocity(d, R, g, nu))
    n = float(richardson_zaki_exponent(w0, d, nu))
    return {"w0": w0, "n": n, "reynolds": w0 * d / nu, "w_richardson_zaki": w0 * (1.0 - c) ** n}


def build_scene(p: Params) -> Scene:
    require_resolution(p.l0, min(p.width, p.suspension_height), "suspension")
    dim = p.dim
    grains, water = material(p.material), material(p.fluid)
    if grains.kind != "granular" or grains.values.get("grain_diameter", 0.0) <= 0:
        raise InputError("material", f"got {p.material!r}: allowed a granular material with "
                                     "grain_diameter > 0 (e.g. sand_1mm)")
    if water.kind != "fluid":
        raise InputError("fluid", f"got {p.fluid!r}, a {water.kind}: allowed a fluid (e.g. water)")
    if grains.density <= water.density:
        raise InputError("material", f"got {grains.density:g} kg/m3: allowed a grain denser than "
                                     f"the {water.density:g} kg/m3 liquid")
    lo = np.zeros(dim)
    hi = np.full(dim, p.width)
    hi[-1] = 1.5 * p.water_height
    top = hi.copy()
    top[-1] = p.water_height
    x = jitter(block(lo, top, p.l0), p.jitter * p.l0, p.seed)
    rng = np.random.default_rng(p.seed)
    grain = (x[:, -1] < p.suspension_height) & (rng.random(len(x)) < p.concentration)
    c = float(grain.sum() / max(np.sum(x[:, -1] < p.suspension_height), 1))

    def suspension_top(sim):
        a = sim.state.arrays
        r = (a["kind"] == MATERIAL) & (a["mat"] == 0)
        return float(np.percentile(a["x"][r, -1], TOP_QUANTILE))

    return Scene(
        name=NAME, dim=dim, l0=p.l0, materials=[grains, water],
        blocks=[ParticleBlock(grains.name, x[grain], "suspended grains"),
                ParticleBlock(water.name, x[~grain], "water")],
        walls=[tank_walls(lo, hi, p.l0)],
        domain=domain_around(lo, hi, p.l0, headroom=p.water_height), escape_above=float(hi[-1]),
        velocity_scale=fall_velocity(p.water_height),
        velocity_scale_basis=f"sqrt(2 g H), H = water height {p.water_height:g} m",
        probes=[Probe("suspension_top", suspension_top, every=0.01)],
        info={"concentration": c, "tank_lo": lo, "tank_hi": hi},
    )


def settling_speed(t: np.ndarray, top: np.ndarray, band=FIT_BAND) -> float | None:
    """Speed [m/s] of the line fitted to the top's descent between ``band`` shares of its start."""
    if len(top) < 3:
        return None
    z0 = top[0]
    sel = (top <= band[0] * z0) & (top >= band[1] * z0)
    if sel.sum() < 3:
        return None
    return float(-np.polyfit(t[sel], top[sel], 1)[0])


def postprocess(result) -> dict:
    sim, p = result.sim, result.params
    grains, water = sim.materials
    ref = reference(grains, water, sim.scene.gravity, sim.scene.info["concentration"])
    t, top = result.probes.get("suspension_top", (np.zeros(0), np.zeros(0)))
    w = settling_speed(t, top)
    a = sim.state.arrays
    rows = a["kind"] == MATERIAL
    x, mat = a["x"][rows], a["mat"][rows]
    zg, zw = x[mat == 0, -1], x[mat == 1, -1]
    lo, hi = sim.scene.info["tank_lo"], sim.scene.info["tank_hi"]
    return {"concentration": sim.scene.info["concentration"], **ref, "w_measured": w,
            "relative_error": (w - ref["w_richardson_zaki"]) / ref["w_richardson_zaki"] if w else None,
            "suspension_top_history": {"t": t.tolist(), "z": top.tolist()},
            "grain_height_mean": float(zg.mean()), "grain_height_max": float(zg.max()),
            "water_height_mean": float(zw.mean()),
            "water_above_grains": bool(np.median(zw) > np.percentile(zg, 90)),
            "particles_outside_tank": int(np.sum(np.any((x < lo) | (x > hi), axis=1)))}


if __name__ == "__main__":
    script_main(NAME)
