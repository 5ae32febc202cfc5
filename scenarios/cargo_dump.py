"""Cargo dump: grains (or water) fall through the opening of a container and stack on a floor.

The paper's dumping problem (Kim et al., Figs. 4-8): a container whose bottom opening is released
at t = 0 empties onto a tank floor 0.17 m below it (``--set drop_height=0.34`` for the second case).
The apparatus (tank, container, opening, fill; every dimension a parameter) is
:mod:`mps_scenarios.apparatus`, method.md section 4's reading of the paper's missing Fig. 4. The
ledges beside the opening stay: grains of high friction stay on them, and the low dump's pile can
grow up to the mouth and choke it.

Metrics (``summary.json``): the final pile's surface profile, the angle of repose of each flank
(line fit between 20 % and 80 % of the stack height) and their mean, the stack height, spread and
width at half height, grains left in the container, the largest and 99th-percentile grain speed;
for water, how much of the floor it covers and how flat it ends. The paper's point: mu 0.1, low
dump, 22.3 deg (MPS) against 22.5 deg (DEM).

Runtime: the default 5 s is a long run (about 6,600 particles including walls); the test suite
uses ``--set l0=0.01``.
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from multiphase_mps import ParticleBlock, Scene, param
from multiphase_mps.operators import MATERIAL
from multiphase_mps.pile import repose, speed_stats

from mps_scenarios.apparatus import (ApparatusParams, build_apparatus, container_history,
                                     fill_lattice, in_container, pile_and_flight)
from mps_scenarios.common import OVERBURDENS, granular_material, script_main

NAME = "cargo_dump"
DESCRIPTION = "grains or water dumped from a container through a bottom opening; angle of repose"
SNAPSHOT_TIMES = (0.25, 0.5, 1.0, 2.0)
PILE_METRIC = "pile"  # --plot draws the final pile with its fitted flanks


@dataclass(frozen=True)
class Params(ApparatusParams):
    material: str = param("grains_mu01", "", "material in the container (a name from `mps list`)")
    mu: float = param(None, "", "override of the friction coefficient of a granular material",
                      lo=0.0, hi=10.0, optional=True)
    overburden: str = param(None, "", "override of a granular material's pair overburden: above "
                            "(Eq. 8 as written), contact (plus half the grain's own weight) or "
                            "pressure (the PPE's pressure, not the paper's)",
                            type=str, choices=OVERBURDENS, optional=True)
    friction_blocks: int = param(None, "", "override of a granular material's friction_blocks: "
                                 "blocks of grains whose friction pairs are swept in parallel",
                                 type=int, lo=1, hi=64, optional=True)


def build_scene(p: Params) -> Scene:
    mat = granular_material(p.material, p.mu, p.overburden, p.friction_blocks)
    return build_apparatus(p, NAME, [mat], [ParticleBlock(mat.name, fill_lattice(p), "fill")])


def postprocess(result) -> dict:
    sim, p = result.sim, result.params
    a = sim.state.arrays
    rows = a["kind"] == MATERIAL
    x, v = a["x"][rows], a["v"][rows]
    inside = in_container(x, p)
    pile, flying = pile_and_flight(sim, p)
    half = sim.scene.info["tank_half_width"]
    m = {"opening_width": sim.scene.info["opening"], "material": sim.materials[0].name,
         "material_kind": sim.materials[0].kind,
         "grains_in_container": int(inside.sum()), "fraction_in_container": float(inside.mean()),
         **speed_stats(v)}
    m["pile"] = repose(x[pile], p.l0, floor=0.0, x_range=(-half, half))
    m["grains_in_flight"] = int(flying.sum())
    if sim.materials[0].kind == "fluid":
        h = np.array([np.nan if q is None else q for q in m["pile"]["profile_h"]], float)
        m["floor_coverage"] = float(np.isfinite(h).mean())
        m["surface_range"] = float(np.nanmax(h) - np.nanmin(h)) if np.isfinite(h).any() else None
    m["in_container_history"] = container_history(result)
    return m


if __name__ == "__main__":
    script_main(NAME)
