"""Liquid layering: three liquids dumped as six layers separate into flat layers by buoyancy (Fig. 14).

The same start as ``lamination`` (the cargo-dump apparatus, six fill layers from the bottom up
liquids 1, 2, 3, 1, 2, 3) with three Newtonian liquids of the paper's Table 4: densities
``densities`` (4000, 3000, 2000 kg/m3) and one kinematic viscosity ``nu``: ``1e-2`` m2/s (case 1,
mud-like) or ``1e-6`` (case 2, water-like, the default). The liquids are made from the ``water``
definition with those two values changed. All three share the one variable-density PPE.

The paper's point: fluids, viscous or not, end in flat horizontal layers ordered by density (no
angle of repose), the low-viscosity case sooner.

Metrics: the order of the layers (mean height of each liquid, heaviest lowest), the tilt and
roughness of each interface at the end (:func:`multiphase_mps.mixing.interface`), the free
surface's range, liquid left in the container, and two times: the *layering time*, after which
fewer than 25 % of the dumped liquid stays out of density order
(:func:`multiphase_mps.mixing.layering_disorder`; a random mixture of three is at about 2/3), and
the *rest time*, after which the RMS speed stays below 2 % of the a-priori velocity scale.
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from multiphase_mps import InputError, Probe, Scene, load_material, param
from multiphase_mps.config import MAX_DENSITY_RATIO
from multiphase_mps.mixing import interface, layering_disorder
from multiphase_mps.operators import MATERIAL
from multiphase_mps.pile import repose, speed_stats

from mps_scenarios.apparatus import (ApparatusParams, below_container, build_apparatus,
                                     container_history, in_container, layered_fill)
from mps_scenarios.common import script_main

NAME = "liquid_layering"
DESCRIPTION = "three liquids dumped as six layers separate into flat layers ordered by density"
POPULATION_PLOTS = True  # --plot also draws each population on its own (paper Fig. 12)
SNAPSHOT_TIMES = (1.0, 2.5, 5.0)
SETTLED_RMS = 0.02  # at rest: RMS speed below this share of the a-priori velocity scale
LAYERED = 0.25      # layered: fewer than this share of the liquid out of density order


@dataclass(frozen=True)
class Params(ApparatusParams):
    end_time: float = param(10.0, "s", "simulated time", lo=0.0, lo_open=True, hi=1e5)
    densities: str = param("4000,3000,2000", "kg/m3", "densities of liquids 1, 2, 3 (comma-separated)")
    nu: float = param(1e-6, "m2/s", "kinematic viscosity of all three liquids (paper: 1e-2 or 1e-6)",
                      lo=0.0, hi=10.0)
    layers: int = param(6, "", "number of horizontal fill layers (cycling through the liquids)",
                        lo=1, hi=1000)

    def __post_init__(self):
        super().__post_init__()
        try:
            rho = [float(v) for v in self.densities.split(",")]
        except ValueError:
            raise InputError("densities", f"cannot read {self.densities!r}: expected comma-separated "
                                          "numbers in (0, 100000] kg/m3") from None
        if len(rho) < 2 or len(set(rho)) != len(rho) or not all(0 < r <= 1e5 for r in rho):
            raise InputError("densities", f"got {self.densities!r}: allowed two or more distinct "
                                          "densities in (0, 100000] kg/m3")
        if max(rho) / min(rho) > MAX_DENSITY_RATIO:
            raise InputError("densities", f"got {self.densities!r}: density ratio allowed up to "
                                          f"{MAX_DENSITY_RATIO:g}")

    @property
    def density_values(self) -> list[float]:
        return [float(v) for v in self.densities.split(",")]


def build_scene(p: Params) -> Scene:
    mats = [load_material("water", {"density": rho, "kinematic_viscosity": p.nu},
                          name=f"liquid_{k + 1}_{rho:g}") for k, rho in enumerate(p.density_values)]
    blocks = layered_fill(p, mats, p.layers)

    def rms_speed(sim):
        a = sim.state.arrays
        v = a["v"][a["kind"] == MATERIAL]
        return float(np.sqrt(np.mean(np.einsum("ij,ij->i", v, v))))

    rank = np.argsort(np.argsort(-np.array(p.density_values)))  # 0 for the heaviest

    def disorder(sim):
        a = sim.state.arrays
        r = (a["kind"] == MATERIAL)
        x = a["x"][r]
        out = below_container(x, p)  # only what has left the container
        if out.sum() < 10:
            return float("nan")
        return layering_disorder(x[out], rank[a["mat"][r][out]], p.l0)

    return build_apparatus(p, NAME, mats, blocks, probes=[Probe("rms_speed", rms_speed, every=0.05),
                                                          Probe("disorder", disorder, every=0.05)])


def settling_time(t: np.ndarray, series: np.ndarray, threshold: float) -> float | None:
    """First time after which ``series`` stays below ``threshold`` (None if it never does)."""
    above = np.flatnonzero(~(series < threshold))
    if len(above) == 0:
        return float(t[0]) if len(t) else None
    k = above[-1] + 1
    return float(t[k]) if k < len(t) else None


def postprocess(result) -> dict:
    sim, p = result.sim, result.params
    a = sim.state.arrays
    rows = a["kind"] == MATERIAL
    x, v, mat = a["x"][rows], a["v"][rows], a["mat"][rows]
    below = below_container(x, p)
    rho = np.array([m.density for m in sim.materials])
    order = np.argsort(-rho)  # heaviest first
    heights = {sim.materials[q].name: float(x[below & (mat == q), -1].mean())
               if np.any(below & (mat == q)) else None for q in range(len(rho))}
    hs = [heights[sim.materials[q].name] for q in order]
    ordered = all(h is not None for h in hs) and all(h1 < h2 for h1, h2 in zip(hs, hs[1:]))
    interfaces = {}
    for q_heavy, q_light in zip(order, order[1:]):
        key = f"{sim.materials[q_heavy].name}/{sim.materials[q_light].name}"
        res = interface(x[below], mat[below] == q_heavy, mat[below] == q_light, p.l0)
        interfaces[key] = {k: v for k, v in res.items() if not k.startswith("profile")}
    half = sim.scene.info["tank_half_width"]
    surface = repose(x[below], p.l0, floor=0.0, x_range=(-half, half))
    h = np.array([np.nan if q is None else q for q in surface["profile_h"]], float)
    t, rms = result.probes.get("rms_speed", (np.zeros(0), np.zeros(0)))
    threshold = SETTLED_RMS * sim.scene.velocity_scale
    td, dis = result.probes.get("disorder", (np.zeros(0), np.zeros(0)))
    tilts = [i["tilt_deg"] for i in interfaces.values() if i["tilt_deg"] is not None]
    return {"densities": rho.tolist(), "nu": p.nu, "mean_heights": heights, "ordered_by_density": ordered,
            "interfaces": interfaces, "max_interface_tilt_deg": max(tilts) if tilts else None,
            "surface_range": float(np.nanmax(h) - np.nanmin(h)) if np.isfinite(h).any() else None,
            # no liquid under the container yet (a run stopped early): no profile, nothing covered
            "floor_coverage": float(np.isfinite(h).mean()) if h.size else 0.0,
            "liquid_in_container": int(in_container(x, p).sum()),
            "rest_time": settling_time(t, rms, threshold), "rest_threshold_rms_speed": threshold,
            "layering_time": settling_time(td, dis, LAYERED), "layering_threshold": LAYERED,
            "disorder_final": float(dis[-1]) if len(dis) else None,
            "disorder_history": {"t": td.tolist(), "disorder": dis.tolist()},
            "rms_speed_history": {"t": t.tolist(), "rms": rms.tolist()}, **speed_stats(v),
            "in_container_history": container_history(result)}


if __name__ == "__main__":
    script_main(NAME)
