"""Segregated lamination: three grain populations dumped together sort into laminae (paper Figs. 10-13).

The cargo-dump apparatus (:mod:`mps_scenarios.apparatus`) with its fill in six horizontal layers
of equal thickness, from the bottom up populations 1, 2, 3, 1, 2, 3 of ``populations`` (the
paper's Table 3 by default: ``lamination_4000`` 4000 kg/m3 mu 0.4, ``lamination_3000`` 3000/0.3,
``lamination_2000`` 2000/0.2; equal grain size, i.e. one l0). The paper gives neither the
layer order nor the container (its Fig. 10 is missing from the text): this order is the
project's and stays fixed. When the opening is released the layers fall as one mixture and stack
on the tank floor.

Variants: ``--set uniform_mu=0.2`` or ``0.4`` gives every population that friction (Fig. 13);
``--set uniform_density=3000`` gives every population that density while they keep their labels
and friction (a passive-tracer control: whatever "segregation" it shows comes from the flow, not
from density).

Metrics: the segregation index of the pile and of the falling stream (0: random mixture,
1: fully sorted; :func:`multiphase_mps.mixing.segregation_index` over neighbours within 2.1 l0),
the laminae counted along three transects normal to each flank
(:func:`multiphase_mps.mixing.flank_laminae`), the pile's shape (angle of repose, height,
spread), grains left in the container, and each population's share in the stream.
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from multiphase_mps import InputError, Probe, Scene, load_material, param
from multiphase_mps.mixing import flank_laminae, segregation_index
from multiphase_mps.operators import MATERIAL
from multiphase_mps.pile import repose, speed_stats

from mps_scenarios.apparatus import (ApparatusParams, below_container, build_apparatus,
                                     container_history, in_container, layered_fill, pile_and_flight)
from mps_scenarios.common import OVERBURDENS, script_main

NAME = "lamination"
DESCRIPTION = "three grain populations dumped as six layers sort into density-specific laminae"
POPULATION_PLOTS = True  # --plot also draws each population on its own (paper Fig. 12)
SNAPSHOT_TIMES = (1.0, 5.0, 10.0)
PILE_METRIC = "pile"
NEIGHBOURHOOD = 2.1  # [l0] radius of the segregation index: one MPS neighbourhood


@dataclass(frozen=True)
class Params(ApparatusParams):
    end_time: float = param(15.0, "s", "simulated time (the paper's last snapshot)", lo=0.0,
                            lo_open=True, hi=1e5)
    populations: str = param("lamination_4000,lamination_3000,lamination_2000", "",
                             "the grain populations, comma-separated material names (layers 1, 2, 3 "
                             "from the bottom, repeated)")
    layers: int = param(6, "", "number of horizontal fill layers (cycling through the populations)",
                        lo=1, hi=1000)
    uniform_mu: float = param(None, "", "give every population this friction coefficient (Fig. 13)",
                              lo=0.0, hi=10.0, optional=True)
    scaling: str = param(None, "", "override of the populations' friction scaling (paper or coulomb)",
                         choices=("paper", "coulomb"), optional=True, type=str)
    uniform_density: float = param(None, "kg/m3", "give every population this density (passive-"
                                   "tracer control)", lo=0.0, lo_open=True, hi=1e5, optional=True)
    overburden: str = param(None, "", "override of the populations' pair overburden: above (Eq. 8 "
                            "as written), contact or pressure (the PPE's pressure, not the "
                            "paper's)", type=str, choices=OVERBURDENS, optional=True)

    def __post_init__(self):
        super().__post_init__()
        names = [n.strip() for n in self.populations.split(",") if n.strip()]
        if len(names) < 2 or len(set(names)) != len(names):
            raise InputError("populations", f"got {self.populations!r}: allowed two or more distinct "
                                            "material names, comma-separated")


def population_materials(p: Params):
    mats = []
    for name in (n.strip() for n in p.populations.split(",") if n.strip()):
        overrides = {}
        if p.uniform_mu is not None:
            overrides["mu"] = p.uniform_mu
        if p.uniform_density is not None:
            overrides["density"] = p.uniform_density
        if p.scaling is not None:
            overrides["scaling"] = p.scaling
        if p.overburden is not None:
            overrides["overburden"] = p.overburden
        try:
            m = load_material(name)
        except InputError as exc:
            raise InputError("populations", f"{name!r}: {exc.message}") from None
        if m.kind != "granular":
            raise InputError("populations", f"got {name!r}, a {m.kind}: allowed granular materials "
                                            "only, e.g. lamination_4000 (liquid_layering is for fluids)")
        mats.append(load_material(name, overrides) if overrides else m)
    return mats


class StreamMixing:
    """Probe: segregation index of the grains falling under the container (speed above 0.2 m/s)."""

    def __init__(self, p: Params):
        self.p = p
        self.values = []
        self.shares = []

    def __call__(self, sim) -> float:
        a = sim.state.arrays
        rows = a["kind"] == MATERIAL
        x, v, mat = a["x"][rows], a["v"][rows], a["mat"][rows]
        falling = below_container(x, self.p) & (np.linalg.norm(v, axis=1) > 0.2)
        if falling.sum() < 30 or len(np.unique(mat[falling])) < 2:
            return float("nan")
        s = segregation_index(x[falling], mat[falling], NEIGHBOURHOOD * sim.l0)
        self.values.append(s)
        self.shares.append(np.bincount(mat[falling], minlength=len(sim.materials)) / falling.sum())
        return s


def build_scene(p: Params) -> Scene:
    mats = population_materials(p)
    stream = StreamMixing(p)
    return build_apparatus(p, NAME, mats, layered_fill(p, mats, p.layers),
                           probes=[Probe("stream_segregation", stream, every=0.05)],
                           info={"stream": stream})


def postprocess(result) -> dict:
    sim, p = result.sim, result.params
    a = sim.state.arrays
    rows = a["kind"] == MATERIAL
    x, v, mat = a["x"][rows], a["v"][rows], a["mat"][rows]
    pile, flying = pile_and_flight(sim, p)
    half = sim.scene.info["tank_half_width"]
    shape = repose(x[pile], p.l0, floor=0.0, x_range=(-half, half))
    m = {"populations": [{"name": mm.name, "density": mm.density, "mu": mm.values["mu"]}
                         for mm in sim.materials],
         "layer_order": "bottom up: " + ", ".join(mm.name for mm in sim.materials) + ", repeated",
         "grains_in_container": int(in_container(x, p).sum()), "grains_in_flight": int(flying.sum()),
         "pile": shape, **speed_stats(v)}
    m["pile_segregation"] = segregation_index(x[pile], mat[pile], NEIGHBOURHOOD * p.l0) \
        if pile.sum() > 1 else None
    stream: StreamMixing = sim.scene.info["stream"]
    vals = [s for s in stream.values if np.isfinite(s)]
    m["stream_segregation_mean"] = float(np.mean(vals)) if vals else None
    m["stream_samples"] = len(vals)
    m["stream_population_shares"] = np.mean(stream.shares, axis=0).tolist() if stream.shares else None
    # laminae along both flanks, to a depth of half the stack height
    depth = 0.5 * shape.get("stack_height", 0.0)
    flanks = {}
    for side in ("left", "right"):
        fit = shape.get(f"fit_{side}")
        if fit is None or depth < 2 * p.l0:
            continue
        band = _fitted_x_band(shape, side)
        flanks[side] = flank_laminae(x[pile], mat[pile], fit, band, p.l0, depth)
    m["laminae"] = flanks
    counts = [f["laminae_mean"] for f in flanks.values()]
    m["laminae_mean"] = float(np.mean(counts)) if counts else 0.0
    m["in_container_history"] = container_history(result)
    return m


def _fitted_x_band(shape: dict, side: str) -> tuple[float, float]:
    """x-range of the profile points of one flank inside the 20-80 % height band."""
    xc = np.asarray(shape["profile_x"], float)
    h = np.array([np.nan if q is None else q for q in shape["profile_h"]], float)
    H = shape["stack_height"]
    lo_b, hi_b = shape["fit_band"]
    k = int(np.argmin(np.abs(xc - shape["peak_x"])))
    part = slice(0, k + 1) if side == "left" else slice(k, None)
    xs, hs = xc[part], h[part]
    sel = np.isfinite(hs) & (hs >= lo_b * H) & (hs <= hi_b * H)
    return (float(xs[sel].min()), float(xs[sel].max())) if sel.any() else (float(xs[0]), float(xs[-1]))


if __name__ == "__main__":
    script_main(NAME)
