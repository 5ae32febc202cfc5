"""Dam break: a water column collapses in an open tank (the paper's Fig. 2 and 3).

Setup (paper section 3; method.md section 4): tank 0.6 m long x 0.6 m high, no lid; a column
0.15 m wide x 0.3 m high against the left wall, held by a gate removed at t = 0 (an instant
release). At the default l0 = 0.15/46 m (3.26 mm) the column holds 46 x 92 = 4,232 particles
(the paper: about 4,300). In 3D (``--set dim=3``) the tank and column are ``depth`` deep.

Reference: the surge front Z = x_front / a against T = t sqrt(2 g / a) (a = column width) of the
original MPS simulation (Koshizuka & Oka 1996) and of the experiment of Martin & Moyce (1952); the
RMS differences over T <= 2.8 go into the summary metrics. Snapshots at 0.1, 0.2, 0.3, 0.4 s and
the end (``--plot``).

Grains (``--set material=grains_mu02``, the paper's solid case): l0 defaults to 5 mm (30 x 60 =
1,800 particles) and the run to the paper's 10 s; ``--set mu=...`` overrides the friction. The
metrics then add the dune's surface profile and the angle of its face (``metrics.dune``; the front
stops far short of the water's).

Runtime: about a minute on 2 cores for the default 1 s of water; the grains' 10 s take several
minutes.
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from multiphase_mps import InputError, ParticleBlock, Probe, RunParams, Scene, WallBlock, param
from multiphase_mps.analysis import front_rms, reference_front, surge_front
from multiphase_mps.geometry import block, jitter, plate
from multiphase_mps.operators import MATERIAL
from multiphase_mps.pile import repose, speed_stats

from mps_scenarios.common import (OVERBURDENS, domain_around, fall_velocity, granular_material,
                                  require_resolution, script_main, tank_walls)

NAME = "dam_break"
DESCRIPTION = "a water column collapses in an open tank; surge front against Koshizuka-Oka and Martin-Moyce"
SNAPSHOT_TIMES = (0.1, 0.2, 0.3, 0.4)
PILE_METRIC = "dune"  # grains: --plot draws the final dune with its fitted face
#: the default Courant number of a liquid column (issue 5: the largest C whose errors stay within
#: 10 % of those at C = 0.1, with a step of margin). ``benchmarks/accuracy_cost.py --cases
#: hydrostatic,dam_break --vary courant=0.1,0.2,0.3,0.4,0.5,0.7 --level 3 --realizations 8`` (the
#: default l0, lattices jittered by 0.01 l0, session 22): the mean front error against Koshizuka &
#: Oka is 0.0619 +- 0.0024 at C = 0.1, 0.0629, 0.0611, 0.0576 and 0.0565 +- 0.0019 at 0.2 to 0.5,
#: with every run completed, and at 0.7 four runs of eight stop on detection; at l0 = 0.15/15,
#: 0.15/20 and 0.15/30 (six runs each) C = 0.4 is within 4 % of C = 0.2, and at 0.15/70 and in 3D it
#: completes to T = 3.1; the default 1 s completes at 0.15/30, /46 and /70. The step costs more at
#: C = 0.4 (more CG
#: iterations from the warm start, more hierarchy rebuilds): the run to T = 3.1 took 0.66 of its
#: time at C = 0.2 for half the steps, and about 0.55 once a submerged surface row no longer
#: forces a rebuild (``multiphase_mps.config.submerged_rule_for``; 0.66 times 0.84, each ratio
#: measured within one run). Grains keep 0.2: their cargo dump stops
#: on detection from C = 0.3 on (docs/speed.md)
LIQUID_COURANT = 0.4


@dataclass(frozen=True)
class Params(RunParams):
    l0: float = param(None, "m", "initial particle spacing (none: 0.15/46 m for a fluid, giving "
                      "4,232 particles; 5 mm for grains, 1,800 particles, as in the paper)",
                      lo=0.0, lo_open=True, hi=1.0, optional=True)
    end_time: float = param(None, "s", "simulated time (none: 1 s for a fluid, 10 s for grains, "
                            "the paper's last snapshot)", lo=0.0, lo_open=True, hi=1e5, optional=True)
    frame_dt: float = param(0.02, "s", "interval between output frames", lo=0.0, lo_open=True, hi=1e5)
    tank_length: float = param(0.6, "m", "inner length of the tank", lo=0.0, lo_open=True, hi=100.0)
    tank_height: float = param(0.6, "m", "height of the tank walls", lo=0.0, lo_open=True, hi=100.0)
    column_width: float = param(0.15, "m", "width a of the column", lo=0.0, lo_open=True, hi=100.0)
    column_height: float = param(0.3, "m", "height of the column", lo=0.0, lo_open=True, hi=100.0)
    depth: float = param(0.15, "m", "depth of tank and column (3D only)", lo=0.0, lo_open=True, hi=100.0,
                         dims=(3,))
    material: str = param("water", "", "material of the column (a name from `mps list`)")
    mu: float = param(None, "", "override of the friction coefficient of a granular material",
                      lo=0.0, hi=10.0, optional=True)
    overburden: str = param(None, "", "override of a granular material's pair overburden: above "
                            "(Eq. 8 as written), contact (plus half the grain's own weight) or "
                            "pressure (the PPE's pressure, not the paper's)",
                            type=str, choices=OVERBURDENS, optional=True)
    friction_blocks: int = param(None, "", "override of a granular material's friction_blocks: "
                                 "blocks of grains whose friction pairs are swept in parallel",
                                 type=int, lo=1, hi=64, optional=True)
    courant: float = param(None, "", "Courant number C of the adaptive step dt = C l0 / U (none: "
                           f"{LIQUID_COURANT:g} for a liquid column, chosen from the front error, "
                           "0.2 for grains)", lo=0.0, lo_open=True, hi=1.0, optional=True, type=float)

    def __post_init__(self):
        super().__post_init__()
        # defaults that depend on the material: the paper's water and grain cases differ
        if self.l0 is None or self.end_time is None or self.courant is None:
            granular = granular_material(self.material, self.mu).kind == "granular"
            if self.l0 is None:
                object.__setattr__(self, "l0", 0.005 if granular else 0.15 / 46)
            if self.end_time is None:
                object.__setattr__(self, "end_time", 10.0 if granular else 1.0)
            if self.courant is None:
                object.__setattr__(self, "courant", 0.2 if granular else LIQUID_COURANT)
        if self.column_width >= self.tank_length:
            raise InputError("column_width", f"got {self.column_width:g} m: allowed (0, "
                             f"{self.tank_length:g}) m (the column must fit in the tank)")
        if self.column_height > self.tank_height:
            raise InputError("column_height", f"got {self.column_height:g} m: allowed (0, "
                             f"{self.tank_height:g}] m (the column must fit in the tank)")


def build_scene(p: Params) -> Scene:
    dim = p.dim
    require_resolution(p.l0, min(p.column_width, p.column_height), "column", 8,
                       *([(p.depth, "tank depth", 8)] if dim == 3 else []))
    lo = np.zeros(dim)
    hi = np.array([p.tank_length] + ([p.depth] if dim == 3 else []) + [p.tank_height])
    col_hi = hi.copy()
    col_hi[0] = p.column_width
    col_hi[-1] = p.column_height
    x = jitter(block(lo, col_hi, p.l0), p.jitter * p.l0, p.seed)
    mat = granular_material(p.material, p.mu, p.overburden, p.friction_blocks)
    # the gate: a plate on the column's right face, up to a little above the column, removed at t=0
    g_lo, g_hi = lo.copy(), hi.copy()
    g_hi[-1] = min(p.column_height + 3 * p.l0, p.tank_height)
    gx, gkind, gbox = plate(0, p.column_width, +1, g_lo, g_hi, p.l0)
    gate = WallBlock("gate", gx, gkind, solids=[gbox], remove_at=0.0)
    tank = tank_walls(lo, hi, p.l0)
    l0 = p.l0
    a = p.column_width

    def front(sim):
        arr = sim.state.arrays
        return surge_front(arr["x"], arr["kind"], arr["neighbor_count"], l0,
                           sim.lattice.neighbor_count0)

    return Scene(
        name=NAME, dim=dim, l0=p.l0, materials=[mat],
        blocks=[ParticleBlock(mat.name, x, "column")],
        walls=[tank, gate],
        domain=domain_around(lo, hi, p.l0, headroom=p.tank_height), escape_above=float(hi[-1]),
        velocity_scale=fall_velocity(p.column_height),
        velocity_scale_basis=f"sqrt(2 g H), H = column height {p.column_height:g} m",
        probes=[Probe("front", front, every=0.0)],
        info={"column_width": a, "tank_length": p.tank_length, "column_cells": [int(round(c)) for c in (col_hi - lo) / l0]},
    )


def postprocess(result) -> dict:
    sim = result.sim
    a = sim.scene.info["column_width"]
    t, xf = result.probes["front"]
    T = t * np.sqrt(2.0 * sim.scene.gravity / a)
    Z = xf / a
    metrics = {"front": {"t": t.tolist(), "x": xf.tolist(), "T": T.tolist(), "Z": Z.tolist(),
                         "definition": "largest x of material particles within 2 l0 of the floor "
                                       "with at least half the interior neighbour count"},
               "column_width": a}
    for key, name in (("ko_mps", "rms_Z_vs_koshizuka_oka_mps"),
                      ("martin_moyce", "rms_Z_vs_martin_moyce"),
                      ("ko_experiment", "rms_Z_vs_koshizuka_oka_experiment")):
        Tr, Zr = reference_front(key)
        metrics[name] = front_rms(T, Z, Tr, Zr, T_max=2.8)
    metrics["T_range"] = [float(T.min()), float(T.max())] if T.size else []
    reach = np.flatnonzero(xf >= sim.scene.info.get("tank_length", 0.6) - 2 * sim.l0)
    metrics["time_to_far_wall"] = float(t[reach[0]]) if reach.size else None
    metrics["material_kind"] = sim.materials[0].kind
    if sim.materials[0].kind == "granular":
        arr = sim.state.arrays
        rows = arr["kind"] == MATERIAL
        L = sim.scene.info.get("tank_length", 0.6)
        packed = rows & (arr["neighbor_count"] >= 0.25 * sim.lattice.neighbor_count0)
        metrics["dune"] = repose(arr["x"][packed], sim.l0, floor=0.0, x_range=(0.0, L))
        metrics["final_front"] = float(xf[-1]) if xf.size else None
        metrics.update(speed_stats(arr["v"][rows]))
    return metrics


if __name__ == "__main__":
    script_main(NAME)
