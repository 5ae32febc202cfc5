"""Inclined plane: a layer of grains on a floor tilted by ``tilt_deg``: rest or slide.

The static threshold of the granular model (method.md section 3): below a critical tilt the
layer stays at rest, above it it slides, and a sliding layer accelerates (or, launched with
``initial_speed`` below the threshold, decelerates) at ``g (sin(alpha) - mu_eff cos(alpha))``.

Setup: the frame is the floor's (x along the slope, z normal to it) and gravity is tilted by
``tilt_deg`` instead of the floor, so that walls stay on the lattice:
``g = 9.81 (sin(alpha), -cos(alpha))`` (3D: ``(sin(alpha), 0, -cos(alpha))``, ``depth`` deep). A
layer ``layer_length`` long and ``layer_depth`` deep (at least 10 particles) rests on a floor of
``floor_length`` against the up-slope wall, with room to slide down-slope. Its down-slope end is a
free face that slumps locally whatever the tilt, so the judgement uses the *central third* of the
layer: at rest if its 99th-percentile speed over the last ``judge_window`` seconds stays under
0.01 sqrt(g l0) (method.md section 3 "Rest"), and its downslope velocity history gives the
acceleration (a line fit after ``settle_time``; for a launched layer only while it still slides,
faster than ``LAUNCH_FIT_FLOOR`` times its launch speed: ``acceleration_fit_s``).

``periodic = true``: an infinite layer, the standard set-up for the threshold of a granular layer
on a slope (e.g. Silbert et al. 2001, Phys. Rev. E 64:051302). The scene is periodic along the
slope with period ``layer_length`` (3D: across it too, with period ``depth``, and no side walls),
the layer fills the period over a floor of the same length, and there is no end wall and no free
face. A finite layer's down-slope face takes the isotropic PPE pressure's thrust
rho g h^2 / 2, which its basal margin holds only over h / (2 (mu - sin(alpha))) of its length:
near the threshold the face fails first and the failure runs back through the layer
(docs/grains.md, "Session 20"), so a finite layer's critical tilt lies under the material's. The
periodic layer has no face, and the whole layer is judged.

``mu_eff``, the Coulomb coefficient the equations predict, is ``mu`` for the ``coulomb`` scaling
and ``K_wall mu`` (3 in 2D) for ``paper`` (see ``mps_materials.granular``); both are in the
metrics next to the measured values. The calibration report (``benchmarks/granular_calibration.py``)
sweeps the tilt to find the critical angle.
"""
from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from multiphase_mps import InputError, ParticleBlock, Probe, RunParams, Scene, param
from multiphase_mps.geometry import block, jitter
from multiphase_mps.operators import MATERIAL

from mps_scenarios.common import (OVERBURDENS, domain_around, fall_velocity, load_material,
                                  periodic_layer, require_resolution, script_main, tank_walls)

NAME = "inclined_plane"
#: a launched layer's deceleration is fitted while its central third is faster than this share
#: of the launch speed (``initial_speed``)
LAUNCH_FIT_FLOOR = 0.2
DESCRIPTION = "a layer of grains on a tilted floor: static threshold and Coulomb sliding"


@dataclass(frozen=True)
class Params(RunParams):
    l0: float = param(0.005, "m", "initial particle spacing", lo=0.0, lo_open=True, hi=1.0)
    end_time: float = param(1.0, "s", "simulated time", lo=0.0, lo_open=True, hi=1e5)
    frame_dt: float = param(0.05, "s", "interval between output frames", lo=0.0, lo_open=True, hi=1e5)
    material: str = param("grains_mu02", "", "granular material of the layer (a name from `mps list`)")
    mu: float = param(None, "", "override of the friction coefficient", lo=0.0, hi=10.0, optional=True)
    scaling: str = param(None, "", "override of the friction scaling (paper or coulomb)", type=str,
                         choices=("paper", "coulomb"), optional=True)
    overburden: str = param(None, "", "override of the pair overburden: above (Eq. 8 as written), "
                            "contact (plus half the grain's own weight) or pressure (the PPE's "
                            "pressure, not the paper's)", type=str, choices=OVERBURDENS,
                            optional=True)
    column: str = param(None, "", "override of the accumulated-weight column: step (Eq. 8 as "
                        "written) or tent (one grain per row at any tilt)", type=str,
                        choices=("step", "tent"), optional=True)
    tilt_deg: float = param(10.0, "deg", "tilt alpha of the floor", lo=0.0, hi=80.0)
    initial_speed: float = param(0.0, "m/s", "initial down-slope speed of the layer", lo=0.0, hi=20.0)
    layer_length: float = param(0.2, "m", "length of the layer along the slope (the period if "
                                "periodic)", lo=0.0, lo_open=True, hi=100.0)
    layer_depth: float = param(0.05, "m", "depth of the layer normal to the floor", lo=0.0, lo_open=True, hi=100.0)
    floor_length: float = param(0.5, "m", "length of the floor", lo=0.0, lo_open=True, hi=1000.0)
    depth: float = param(0.02, "m", "depth across the slope (3D only; the period across it if "
                         "periodic)", lo=0.0, lo_open=True, hi=100.0, dims=(3,))
    periodic: bool = param(False, "", "an infinite layer: periodic along the slope (3D: and across "
                           "it), no end walls, no free face; floor_length is then not used",
                           type=bool)
    side_wall_friction: float = param(1.0, "", "factor on the grains' wall friction against the "
                                      "two side walls (3D only; 0: smooth sides, plane strain)",
                                      lo=0.0, hi=10.0, dims=(3,))
    settle_time: float = param(0.3, "s", "start of the velocity fit (after the pressure settles)",
                               lo=0.0, hi=1e5)
    judge_window: float = param(0.2, "s", "the rest criterion is applied over the last this long",
                                lo=0.0, lo_open=True, hi=1e5)

    def __post_init__(self):
        super().__post_init__()
        if not self.periodic and self.layer_length >= self.floor_length:
            raise InputError("layer_length", f"got {self.layer_length:g} m: allowed (0, "
                             f"{self.floor_length:g}) m (shorter than the floor, to leave room to slide)")
        if self.settle_time >= self.end_time:
            raise InputError("settle_time", f"got {self.settle_time:g} s: allowed [0, {self.end_time:g}) s")


def _material(p: Params):
    over = {}
    if p.mu is not None:
        over["mu"] = p.mu
    if p.scaling is not None:
        over["scaling"] = p.scaling
    if p.overburden is not None:
        over["overburden"] = p.overburden
    if p.column is not None:
        over["column"] = p.column
    mat = load_material(p.material)
    if mat.kind != "granular":
        raise InputError("material", f"got {p.material!r}, a {mat.kind}: the inclined plane needs a "
                                     "granular material (see `mps list`)")
    return load_material(p.material, over) if over else mat


def build_scene(p: Params) -> Scene:
    dim, l0 = p.dim, p.l0
    # a periodic axis must be longer than 2 re = 4.2 l0
    across = [(p.depth, "depth across the slope", 5 if p.periodic else 4)] if dim == 3 else []
    along = [(p.layer_length, "layer length (the period)", 5)] if p.periodic else []
    require_resolution(l0, p.layer_depth, "layer depth", 10, *across, *along)
    mat = _material(p)
    a = math.radians(p.tilt_deg)
    g_dir = np.zeros(dim)
    g_dir[0], g_dir[-1] = math.sin(a), -math.cos(a)
    lo = np.zeros(dim)
    floor_length = p.layer_length if p.periodic else p.floor_length
    hi = np.array([floor_length] + ([p.depth] if dim == 3 else []) + [p.layer_depth + 4 * l0])
    l_hi = hi.copy()
    l_hi[0], l_hi[-1] = p.layer_length, p.layer_depth
    x = jitter(block(lo, l_hi, l0), p.jitter * l0, p.seed)
    v0 = np.zeros(dim)
    v0[0] = p.initial_speed

    def central(sim):
        """Velocities of the central third of the layer as it is now (it may have slid)."""
        arr = sim.state.arrays
        r = arr["kind"] == MATERIAL
        xs, vs = arr["x"][r], arr["v"][r]
        if p.periodic:  # an infinite layer has no ends: all of it
            return vs
        return vs[np.abs(xs[:, 0] - np.median(xs[:, 0])) < p.layer_length / 6]

    def central_velocity(sim):
        vs = central(sim)
        return float(vs[:, 0].mean()) if len(vs) else 0.0

    def central_p99(sim):
        vs = central(sim)
        return float(np.percentile(np.linalg.norm(vs, axis=1), 99)) if len(vs) else 0.0

    if p.periodic:
        walls, domain, periodic = periodic_layer(hi, l0, p.layer_depth,
                                                 ("layer_length", "depth")[:dim - 1])
        # the step's speed floor is the layer's own (its fall over its depth, the initial speed),
        # as for the finite layer, so that a layer at rest near its threshold takes the same
        # step whatever the run's length; nothing stops an infinite layer, and free sliding over
        # the whole run bounds its speed, which sets only the blow-up bound (the adaptive step
        # follows the actual speeds)
        U = max(fall_velocity(p.layer_depth), p.initial_speed)
        basis = "max of sqrt(2 g depth) and the initial speed"
        peak = max(U, p.initial_speed + 9.81 * max(math.sin(a), 0.0) * p.end_time)
        peak_basis = "the initial speed plus g sin(alpha) end_time (free sliding)"
    else:
        tank = tank_walls(lo, hi, l0)
        if dim == 3 and p.side_wall_friction != 1.0:
            # the particles beside the layer, across the slope (corners under them included)
            beside = (tank.x[:, 1] < lo[1]) | (tank.x[:, 1] > hi[1])
            tank.friction = np.where(beside, p.side_wall_friction, 1.0)
        walls, periodic = [tank], None
        domain = domain_around(lo, hi, l0, headroom=p.layer_depth)
        U = max(fall_velocity(p.layer_depth), p.initial_speed,
                math.sqrt(2 * 9.81 * max(math.sin(a), 0.0) * p.floor_length))
        basis = "max of sqrt(2 g depth), the initial speed and sqrt(2 g sin(alpha) floor_length)"
        peak, peak_basis = None, ""
    return Scene(
        name=NAME, dim=dim, l0=l0, materials=[mat],
        blocks=[ParticleBlock(mat.name, x, "layer", v=v0)],
        walls=walls,
        domain=domain,
        velocity_scale=U,
        velocity_scale_basis=basis,
        peak_speed=peak,
        peak_speed_basis=peak_basis,
        gravity_direction=tuple(g_dir),
        periodic=periodic,
        probes=[Probe("central_velocity", central_velocity, every=0.0),
                Probe("central_p99_speed", central_p99, every=0.0)],
        info={"central_third_of": None if p.periodic else p.layer_length,
              "periodic": bool(p.periodic)},
    )


def postprocess(result) -> dict:
    sim, p = result.sim, result.params
    from mps_materials.granular import shear_neighbour_factors

    mat = sim.materials[0]
    a = math.radians(p.tilt_deg)
    g = sim.scene.gravity
    k_bulk, k_wall = shear_neighbour_factors(sim.dim)
    mu = float(mat.values["mu"])
    mu_w = mat.wall_mu
    coulomb = mat.values["scaling"] == "coulomb"
    mu_eff = mu_w if coulomb else mu_w * k_wall
    t, u = result.probes["central_velocity"]
    _, s99 = result.probes["central_p99_speed"]
    fit = t >= p.settle_time
    if p.initial_speed > 0.0:
        # a launched layer: Coulomb's law holds while it slides; once the central third has
        # slowed to a fifth of its launch speed it is stopping (and then at rest, u = 0), so the
        # fit ends at the first sample below that
        slow = np.flatnonzero(fit & (u < LAUNCH_FIT_FLOOR * p.initial_speed))
        if slow.size:
            fit &= t < t[slow[0]]
    accel = float(np.polyfit(t[fit], u[fit], 1)[0]) if fit.sum() >= 3 else None
    window = t >= t[-1] - p.judge_window
    p99 = float(s99[window].max()) if window.any() else None
    threshold = 0.01 * math.sqrt(g * sim.l0)
    at_rest = p99 is not None and p99 < threshold
    predicted = g * (math.sin(a) - mu_eff * math.cos(a))
    if p.initial_speed == 0.0:
        predicted = max(predicted, 0.0)  # a layer at rest stays at rest below the threshold
    return {"tilt_deg": p.tilt_deg, "mu": mu, "wall_mu": mu_w, "scaling": mat.values["scaling"],
            "mu_eff_predicted": mu_eff, "critical_tilt_predicted_deg": math.degrees(math.atan(mu_eff)),
            "central_p99_speed_last_window": p99, "rest_threshold": threshold, "at_rest": at_rest,
            "state": "rest" if at_rest else "sliding",
            "acceleration_measured": accel, "acceleration_coulomb": predicted,
            "acceleration_fit_s": [float(t[fit][0]), float(t[fit][-1])] if fit.any() else None,
            "velocity_history": {"t": t[::10].tolist(), "u": u[::10].tolist()}}


if __name__ == "__main__":
    script_main(NAME)
