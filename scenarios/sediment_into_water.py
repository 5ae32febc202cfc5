"""Sediment in water: sand dumped from the container into a water-filled tank, or a settling suspension.

Two layouts (``--set layout=...``):

``dump`` (the default; multiphase issue): the cargo-dump apparatus (:mod:`mps_scenarios.apparatus`)
with the tank filled with ``fluid`` to ``water_depth`` below the container and the container
filled with ``material`` (``sand_1mm``: 2650 kg/m3, 1 mm grains) to ``fill_height``; the opening is
released at t = 0. The grains fall through the air, enter the water and settle through it under
their buoyant weight and the granular drag (physical grain diameter, concentration-dependent
hindrance), and build a submerged pile. Metrics: where the grains end (on the floor, under the
water, covered by it), the submerged pile's profile and flank angles, grains left in the container.

``suspension`` (batch settling, the reference check): an open tank of inner width ``width`` filled
with water to ``water_height``; in the column below ``suspension_height`` a share ``concentration``
of the lattice sites, drawn at random (``seed``), holds a grain instead of water. Reference
(Richardson & Zaki 1954): the top of a uniform suspension of concentration c falls at
``w = w0 (1 - c)^n``, w0 the settling velocity of one grain (Ferguson & Church 2004) and n the
exponent of Rowe (1987). The top of the suspension is tracked as the 95th percentile of the
grains' heights; its speed is fitted over the middle of the descent (from 90 % to 40 % of its
starting height), before the grains reach the bed. Over the same window the interior (between a
quarter and three quarters of the top's height) gives the grains' mean settling speed, the
water's counterflow and their volume-flux balance, and the spread of the grains' vertical
velocities (:func:`interior_settling`; none where the band holds fewer than
:data:`MIN_INTERIOR_GRAINS` grains on average): a top that falls slower than the interior is a
diffuse one.

Both depend on the buoyancy correction of the shared pressure force
(:mod:`multiphase_mps.buoyancy`): without it an immersed grain keeps 0.45 g of buoyant weight
instead of 0.62 g and the suspension settles about 30 % too slowly.
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from multiphase_mps import InputError, ParticleBlock, Probe, Scene, param
from multiphase_mps.geometry import block, jitter
from multiphase_mps.operators import MATERIAL
from multiphase_mps.pile import repose, speed_stats, surface_profile

from mps_materials.drag_kernels import richardson_zaki_exponent, terminal_velocity

from mps_scenarios.apparatus import (WALL_CELLS, ApparatusParams, build_apparatus, fill_lattice,
                                     in_container)
from mps_scenarios.common import (fall_velocity, granular_material, material, script_main,
                                  tank_or_periodic_layer)

NAME = "sediment_into_water"
DESCRIPTION = "sand dumped into a water-filled tank (or a settling suspension, against Richardson-Zaki)"
TOP_QUANTILE = 95  # [%] the suspension's top: this percentile of the grains' heights
FIT_BAND = (0.9, 0.4)  # share of the starting top height over which the descent is fitted
#: the suspension's interior: grains and water between these shares of the current top height
#: (clear of the bed below and of the diffuse top above)
INTERIOR_BAND = (0.25, 0.75)
#: grains the band must hold on average for its figures (fewer: a few lone grains, whose speed
#: the top gives); the grains' vertical velocities spread about as much as their mean, so one
#: sample's mean over 10 of them scatters by about 30 %, which the window's 50 to 100 samples
#: average down (``w_interior_se``)
MIN_INTERIOR_GRAINS = 10
SNAPSHOT_TIMES = (0.25, 0.5, 1.0, 2.0)
PILE_METRIC = "pile"  # --plot draws the submerged pile (dump layout) with its fitted flanks


@dataclass(frozen=True)
class Params(ApparatusParams):
    layout: str = param("dump", "", "dump: sand from the container into a water-filled tank; "
                        "suspension: a uniform suspension settles (Richardson-Zaki check)",
                        choices=("dump", "suspension"))
    # the apparatus for the dump: the container's floor well above a water layer deep enough to
    # cover the pile the fill makes (0.02 m^2 of sand, a mound under 0.1 m high); an opening
    # nearly as wide as the container, so that little sand stays on the ledges (with the cargo
    # dump's 0.06 m two thirds of this shallow fill stay there), and a tank narrower than the
    # cargo dump's (the mound spreads about 0.2 m; the water bath is most of the cost)
    opening_width: float = param(0.14, "m", "width of the central opening in the container floor",
                                 lo=0.0, lo_open=True, hi=100.0)
    tank_width: float = param(0.6, "m", "inner width of the tank", lo=0.0, lo_open=True, hi=1000.0)
    drop_height: float = param(0.25, "m", "height of the container floor above the tank floor (dump)",
                               lo=0.0, lo_open=True, hi=100.0)
    fill_height: float = param(0.10, "m", "height of the sand above the container floor (dump)",
                               lo=0.0, lo_open=True, hi=100.0)
    tank_height: float = param(0.4, "m", "height of the tank walls", lo=0.0, lo_open=True, hi=1000.0)
    water_depth: float = param(0.15, "m", "depth of the water in the tank (dump)", lo=0.0,
                               lo_open=True, hi=100.0)
    # the suspension
    width: float = param(0.1, "m", "inner width of the tank (and depth in 3D) (suspension)",
                         lo=0.0, lo_open=True, hi=100.0)
    water_height: float = param(0.2, "m", "height of the water column (suspension)", lo=0.0,
                                lo_open=True, hi=100.0)
    suspension_height: float = param(0.15, "m", "height up to which the grains are suspended "
                                     "(suspension)", lo=0.0, lo_open=True, hi=100.0)
    concentration: float = param(0.1, "", "share of the suspension's sites holding a grain "
                                 "(suspension)", lo=0.0, lo_open=True, hi=0.5)
    periodic: bool = param(False, "", "the suspension without side walls: periodic along the "
                           "horizontal axes with period width (suspension)", type=bool)
    material: str = param("sand_1mm", "", "the grains (a granular material with grain_diameter > 0)")
    mu: float = param(None, "", "override of the grains' friction coefficient", lo=0.0, hi=10.0,
                      optional=True)
    fluid: str = param("water", "", "the liquid (a fluid from `mps list`)")
    ds_distance: float = param(0.0, "l0", "pair stabilisation below this distance (0: off, the "
                               "default here: between the water particles it hinders the water's "
                               "counterflow through the settling grains, -53 % against "
                               "Richardson-Zaki at l0 = 5 mm against -2.7 % without)",
                               lo=0.0, hi=1.0)

    def resolution_checks(self) -> list[tuple[float, str, int]]:
        if self.layout == "suspension":  # no apparatus: the column of suspension only
            return [(min(self.width, self.suspension_height), "suspension", 8)]
        return super().resolution_checks() + [(self.water_depth, "water layer", 4)]

    def __post_init__(self):
        super().__post_init__()
        if self.layout == "suspension":
            if self.suspension_height > self.water_height:
                raise InputError("suspension_height", f"got {self.suspension_height:g} m: allowed "
                                 f"(0, {self.water_height:g}] m (inside the water)")
            return
        if self.periodic:
            raise InputError("periodic", "got true with layout dump: allowed with layout "
                                         "suspension only (the dump's tank has side walls)")
        # the water's surface stays a particle below the underside of the container floor
        under = self.drop_height - (WALL_CELLS + 1) * self.l0
        if self.water_depth > under:
            raise InputError("water_depth", f"got {self.water_depth:g} m: allowed (0, {under:.4g}] m "
                             f"(below the container floor at drop_height {self.drop_height:g} m)")


def reference(grains, fluid, g: float, c: float) -> dict:
    """Richardson-Zaki settling speed of a suspension of concentration ``c`` [m/s], with w0 and n."""
    d = float(grains.values["grain_diameter"])
    nu = float(fluid.values["kinematic_viscosity"])
    R = (grains.density - fluid.density) / fluid.density
    w0 = float(terminal_velocity(d, R, g, nu))
    n = float(richardson_zaki_exponent(w0, d, nu))
    return {"w0": w0, "n": n, "reynolds": w0 * d / nu, "w_richardson_zaki": w0 * (1.0 - c) ** n}


def _materials(p: Params):
    grains, water = material(p.material), material(p.fluid)
    if grains.kind == "granular" and p.mu is not None:
        grains = granular_material(p.material, p.mu)
    if grains.kind != "granular" or grains.values.get("grain_diameter", 0.0) <= 0:
        raise InputError("material", f"got {p.material!r}: allowed a granular material with "
                                     "grain_diameter > 0 (e.g. sand_1mm)")
    if water.kind != "fluid":
        raise InputError("fluid", f"got {p.fluid!r}, a {water.kind}: allowed a fluid (e.g. water)")
    if grains.density <= water.density:
        raise InputError("material", f"got {grains.density:g} kg/m3: allowed a grain denser than "
                                     f"the {water.density:g} kg/m3 liquid")
    return grains, water


def build_scene(p: Params) -> Scene:
    grains, water = _materials(p)
    return _suspension_scene(p, grains, water) if p.layout == "suspension" else \
        _dump_scene(p, grains, water)


def _dump_scene(p: Params, grains, water) -> Scene:
    """The apparatus with water in the tank and sand in the container (module docstring)."""
    half = p.tank_width / 2
    lo = np.array([-half] + ([0.0] if p.dim == 3 else []) + [0.0])
    hi = np.array([half] + ([p.depth] if p.dim == 3 else []) + [p.water_depth])
    bath = jitter(block(lo, hi, p.l0), p.jitter * p.l0, p.seed + 1)
    blocks = [ParticleBlock(grains.name, fill_lattice(p), "sand in the container"),
              ParticleBlock(water.name, bath, "water in the tank")]
    return build_apparatus(p, NAME, [grains, water], blocks, info={"water_depth": p.water_depth})


def _suspension_scene(p: Params, grains, water) -> Scene:
    dim = p.dim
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
        return top_height(sim.state.arrays)

    walls, domain, periodic = tank_or_periodic_layer(lo, hi, p.l0, p.water_height, p.periodic)

    band = {"step": None}

    def interior(sim, population):
        """:func:`interior_rows` of ``population``, found once per sample for all the probes."""
        if band["step"] != sim.state.step:
            band.update(interior_rows(sim.state.arrays), step=sim.state.step)
        return band[population]

    def vertical_velocity(sim, population, stat):
        w = sim.state.arrays["v"][interior(sim, population), -1]
        return float(stat(w)) if len(w) else float("nan")

    return Scene(
        name=NAME, dim=dim, l0=p.l0, materials=[grains, water],
        blocks=[ParticleBlock(grains.name, x[grain], "suspended grains"),
                ParticleBlock(water.name, x[~grain], "water")],
        walls=walls,
        domain=domain, escape_above=float(hi[-1]),
        periodic=periodic,
        velocity_scale=fall_velocity(p.water_height),
        velocity_scale_basis=f"sqrt(2 g H), H = water height {p.water_height:g} m",
        probes=[Probe("suspension_top", suspension_top, every=0.01),
                # the interior's grains and water (mass balance and settling speed away from the
                # top; the spread of the grains' vertical velocities about their mean)
                Probe("interior_grains", lambda sim: float(len(interior(sim, 0))), every=0.01),
                Probe("interior_grain_w", lambda sim: vertical_velocity(sim, 0, np.mean), every=0.01),
                Probe("interior_grain_w_std", lambda sim: vertical_velocity(sim, 0, np.std),
                      every=0.01),
                # volume fluxes through the band (every particle carries l0^dim)
                Probe("interior_grain_flux", lambda sim: vertical_velocity(sim, 0, np.sum), every=0.01),
                Probe("interior_water_flux", lambda sim: vertical_velocity(sim, 1, np.sum), every=0.01)],
        info={"concentration": c, "tank_lo": lo, "tank_hi": hi},
    )


def top_height(arrays) -> float:
    """The suspension's top [m]: the :data:`TOP_QUANTILE` percentile of the grains' heights."""
    grain = (arrays["kind"] == MATERIAL) & (arrays["mat"] == 0)
    return float(np.percentile(arrays["x"][grain, -1], TOP_QUANTILE))


def interior_rows(arrays) -> dict:
    """Rows of the grains (key 0) and the water (key 1) inside :data:`INTERIOR_BAND` of the top."""
    z = arrays["x"][:, -1]
    top = top_height(arrays)
    inside = (arrays["kind"] == MATERIAL) & (z > INTERIOR_BAND[0] * top) & (z < INTERIOR_BAND[1] * top)
    return {pop: np.flatnonzero(inside & (arrays["mat"] == pop)) for pop in (0, 1)}


def fit_window(top: np.ndarray, band=FIT_BAND) -> np.ndarray:
    """The samples at which the top lies between ``band`` shares of its starting height."""
    if len(top) == 0:
        return np.zeros(0, dtype=bool)
    return (top <= band[0] * top[0]) & (top >= band[1] * top[0])


def settling_speed(t: np.ndarray, top: np.ndarray, band=FIT_BAND) -> float | None:
    """Speed [m/s] of the line fitted to the top's descent between ``band`` shares of its start."""
    sel = fit_window(top, band)
    if sel.sum() < 3:
        return None
    return float(-np.polyfit(t[sel], top[sel], 1)[0])


def interior_settling(probes: dict) -> dict:
    """The suspension's interior over the top's fit window (:func:`fit_window`).

    ``w_interior``: the grains' mean settling speed there [m/s], with ``w_interior_se`` the
    standard deviation of the samples' means over the square root of their number (a lower bound
    of its standard error: successive samples are not independent) and ``interior_grains`` the
    mean number of grains in the band; ``volume_flux_balance``: the water's upward volume flux
    through the band over the grains' downward one (the sums of the vertical velocities, every
    particle carrying ``l0^dim``), 1 when the counterflow carries back the volume the grains
    bring down, as in a closed tank; ``grain_w_spread``: the standard deviation of the grains'
    vertical velocities over their mean settling speed. A top that falls slower than the
    interior's grains is a diffuse top (grains lagging behind the suspension), which a quantile
    of the heights reads as a slower settling. Figures that the record cannot give are None."""
    out = dict.fromkeys(("w_interior", "w_interior_se", "interior_grains", "volume_flux_balance",
                         "grain_w_spread"))
    t, top = probes.get("suspension_top", (np.zeros(0), np.zeros(0)))
    sel = fit_window(top)
    if sel.sum() < 3 or "interior_grain_w" not in probes:
        return out
    w = probes["interior_grain_w"][1][sel]
    held = np.isfinite(w)  # samples with grains in the band (a few lone grains leave it empty)
    out["interior_grains"] = count = float(np.mean(probes["interior_grains"][1][sel]))
    if not held.any() or count < MIN_INTERIOR_GRAINS:
        return out
    wg = -float(np.mean(w[held]))
    down = -float(np.mean(probes["interior_grain_flux"][1][sel][held]))
    up = float(np.mean(probes["interior_water_flux"][1][sel][held]))
    spread = float(np.mean(probes["interior_grain_w_std"][1][sel][held]))
    return {"w_interior": wg, "w_interior_se": float(np.std(w[held]) / np.sqrt(held.sum())),
            "interior_grains": count, "volume_flux_balance": up / down if down > 0 else None,
            "grain_w_spread": spread / wg if wg > 0 else None}


def postprocess(result) -> dict:
    return _suspension_metrics(result) if result.params.layout == "suspension" else \
        _dump_metrics(result)


def covered_by_water(x_grains: np.ndarray, x_water: np.ndarray, l0: float, x_range) -> float:
    """Share of the columns (bins 2 l0 wide across ``x_range``) holding grains whose top particle
    is water: the bed lies under the water, not poking out of it (1 if there are no grains)."""
    _, top_g = surface_profile(x_grains, 2 * l0, x_range)
    _, top_w = surface_profile(x_water, 2 * l0, x_range)
    has = np.isfinite(top_g)
    if not has.any():
        return 1.0
    return float(np.mean(np.nan_to_num(top_w[has], nan=-np.inf) > top_g[has]))


def _dump_metrics(result) -> dict:
    sim, p = result.sim, result.params
    a = sim.state.arrays
    rows = a["kind"] == MATERIAL
    x, v, mat = a["x"][rows], a["v"][rows], a["mat"][rows]
    grain, water = mat == 0, mat == 1
    inside = in_container(x, p) & grain
    out = grain & ~inside
    xg, xw = x[out], x[water]
    # the water's surface: the median over the tank of each column's top water particle + l0/2
    half = sim.scene.info["tank_half_width"]
    _, h_water = surface_profile(xw, p.l0, (-half, half))
    level = float(np.nanmedian(h_water)) if np.isfinite(h_water).any() else 0.0
    return {"grains": int(grain.sum()), "grains_in_container": int(inside.sum()),
            "fraction_in_container": float(inside.sum() / max(grain.sum(), 1)),
            "water_level": level, "water_depth_initial": p.water_depth,
            "grain_height_mean": float(xg[:, -1].mean()) if len(xg) else None,
            "grain_height_max": float(xg[:, -1].max()) if len(xg) else None,
            "grains_under_water": float(np.mean(xg[:, -1] < level)) if len(xg) else None,
            "bed_covered_by_water": covered_by_water(xg, xw, p.l0, (-half, half)),
            "water_height_mean": float(xw[:, -1].mean()),
            "grain_speed": speed_stats(v[out]) if len(xg) else None,
            "pile": repose(xg, p.l0, floor=0.0, x_range=(-half, half)),
            "particles_outside_tank": int(np.sum(np.abs(x[:, 0]) > half) + np.sum(x[:, -1] < 0.0))}


def _suspension_metrics(result) -> dict:
    sim, p = result.sim, result.params
    grains, water = sim.materials
    ref = reference(grains, water, sim.scene.gravity, sim.scene.info["concentration"])
    t, top = result.probes.get("suspension_top", (np.zeros(0), np.zeros(0)))
    w = settling_speed(t, top)
    a = sim.state.arrays
    rows = a["kind"] == MATERIAL
    x, mat = sim.wrapped(a["x"])[rows], a["mat"][rows]
    zg, zw = x[mat == 0, -1], x[mat == 1, -1]
    lo, hi = sim.scene.info["tank_lo"], sim.scene.info["tank_hi"]
    inner = interior_settling(result.probes)
    w_rz = ref["w_richardson_zaki"]
    return {"concentration": sim.scene.info["concentration"], **ref, "w_measured": w,
            "relative_error": (w - w_rz) / w_rz if w else None, **inner,
            "interior_relative_error": (inner["w_interior"] - w_rz) / w_rz
            if inner["w_interior"] else None,
            "suspension_top_history": {"t": t.tolist(), "z": top.tolist()},
            "grain_height_mean": float(zg.mean()), "grain_height_max": float(zg.max()),
            "water_height_mean": float(zw.mean()),
            "water_above_grains": bool(np.median(zw) > np.percentile(zg, 90)),
            "particles_outside_tank": int(np.sum(np.any((x < lo) | (x > hi), axis=1)))}


if __name__ == "__main__":
    script_main(NAME)
