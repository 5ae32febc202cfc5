"""A drop without gravity: Laplace pressure of a round drop, relaxation of a square one.

Setup: no gravity, no walls; the drop is cut from the square lattice, a disc (``shape=round``,
a ball in 3D) of radius ``radius`` or a square (cube) of the same area (volume). Its fluid
(``water_st`` by default: the paper's water with its surface tension 0.023 N/m, Table 1) has
the surface-tension term of the fluid plugin (:mod:`mps_materials.fluid`); ``--set sigma=``
overrides it.

Reference (Laplace): the pressure inside a drop at rest is ``sigma / R`` in 2D and ``2 sigma / R``
in 3D, R the radius of the disc (ball) of the drop's area (volume). The pressure of the interior
particles (closer than ``R - 3 l0`` to the centre, clear of the surface layer) is averaged over
time after ``settle_time``.

Metrics: the averaged inside pressure against the Laplace pressure, the drop's roundness at the
start and the end (spread of its outline radius r(theta), relative to R), how many pieces it is
in (1: it did not break up) and the largest speed after settling. The inter-particle potential
adds a cohesive pressure that does not depend on R (:func:`laplace_fit`): the Laplace law is
checked on drops of two radii, ``p_in(R1) - p_in(R2)`` against ``sigma (1/R1 - 1/R2)``, and the
offset against the potential's attraction across a lattice plane (``cohesive_pressure_lattice``,
:func:`mps_materials.fluid.cohesive_pressure`).
"""
from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from scipy.sparse import coo_matrix
from scipy.sparse.csgraph import connected_components
from scipy.spatial import cKDTree

from multiphase_mps import InputError, ParticleBlock, Probe, RunParams, Scene, param
from multiphase_mps.geometry import block, jitter
from multiphase_mps.operators import MATERIAL

from mps_materials.fluid import cohesive_pressure

from mps_scenarios.common import material, script_main

NAME = "droplet"
DESCRIPTION = "a drop without gravity: Laplace pressure of a round drop, a square drop that rounds"


@dataclass(frozen=True)
class Params(RunParams):
    l0: float = param(0.001, "m", "initial particle spacing", lo=0.0, lo_open=True, hi=1.0)
    end_time: float = param(1.0, "s", "simulated time", lo=0.0, lo_open=True, hi=1e5)
    frame_dt: float = param(0.05, "s", "interval between output frames", lo=0.0, lo_open=True, hi=1e5)
    radius: float = param(0.015, "m", "radius R of the drop (a square drop has the same area)",
                          lo=0.0, lo_open=True, hi=10.0)
    shape: str = param("round", "", "initial shape of the drop", choices=("round", "square"))
    material: str = param("water_st", "", "fluid of the drop (a name from `mps list`)")
    sigma: float = param(None, "N/m", "override of the fluid's surface tension", lo=0.0,
                         lo_open=True, hi=10.0, optional=True)
    settle_time: float = param(0.4, "s", "time after which the inside pressure is averaged",
                               lo=0.0, hi=1e5)

    def __post_init__(self):
        super().__post_init__()
        if self.radius / self.l0 < 8:
            raise InputError("l0", f"got {self.l0:g} m, too coarse for the geometry: allowed (0, "
                                   f"{self.radius / 8:.4g}] m (at least 8 l0 in the drop's radius)")
        if self.settle_time >= self.end_time:
            raise InputError("settle_time", f"got {self.settle_time:g} s: allowed [0, "
                                            f"{self.end_time:g}) s (it must end before end_time)")


def _drop(p: Params) -> np.ndarray:
    R, dim, l0 = p.radius, p.dim, p.l0
    if p.shape == "round":
        half = R
    else:  # a square (cube) of the disc's (ball's) area (volume)
        half = 0.5 * (math.pi * R * R if dim == 2 else 4.0 / 3.0 * math.pi * R ** 3) ** (1.0 / dim)
    x = block(np.full(dim, -half), np.full(dim, half), l0)
    if p.shape == "round":
        x = x[np.einsum("ij,ij->i", x, x) <= R * R]
    return jitter(x, p.jitter * l0, p.seed)


def equivalent_radius(count: int, l0: float, dim: int) -> float:
    """Radius of the disc (ball) of the drop's area (volume) ``count l0^d`` [m]."""
    v = count * l0 ** dim
    return math.sqrt(v / math.pi) if dim == 2 else (3.0 * v / (4.0 * math.pi)) ** (1.0 / 3.0)


class InsidePressure:
    """Probe: mean pressure of the particles within ``R - 3 l0`` of the centre, after ``start``;
    also the time-mean of the outline spread after ``start`` (a drop's outline oscillates, so its
    spread at one instant depends on the phase it ends at: 0.037 to 0.093 R for the same round
    drop in runs that differ only by round-off)."""

    def __init__(self, start: float, radius: float, l0: float):
        self.start, self.radius, self.l0 = start, radius, l0
        self.sum = 0.0
        self.samples = 0
        self.max_speed = 0.0
        self.spread_sum = 0.0

    def __call__(self, sim) -> float:
        a = sim.state.arrays
        rows = a["kind"] == MATERIAL
        x, v, pr = a["x"][rows], a["v"][rows], a["p"][rows]
        r = np.linalg.norm(x - x.mean(axis=0), axis=1)
        inside = r < self.radius - 3.0 * self.l0
        mean_p = float(pr[inside].mean()) if inside.any() else float("nan")
        if sim.state.time + 1e-12 >= self.start:
            self.sum += mean_p
            self.samples += 1
            self.max_speed = max(self.max_speed, float(np.sqrt(np.max(np.einsum("ij,ij->i", v, v)))))
            self.spread_sum += outline_spread(x, self.l0) / self.radius
        return mean_p


def pieces(x: np.ndarray, l0: float) -> int:
    """Number of connected pieces, pairs closer than 1.5 l0 counting as connected."""
    pairs = cKDTree(x).query_pairs(1.5 * l0, output_type="ndarray")
    n = x.shape[0]
    graph = coo_matrix((np.ones(len(pairs)), (pairs[:, 0], pairs[:, 1])), shape=(n, n))
    return int(connected_components(graph, directed=False)[0])


def outline_spread(x: np.ndarray, l0: float, bins: int = 48) -> float:
    """Spread (std) of the outline radius r(theta) [m]: the farthest particle in each of ``bins``
    sectors around the centre (2D; in 3D the sectors are taken in the x-z plane through the
    centre, from particles within one sector's arc of it, and at least l0: at R = 8 l0 the arc,
    0.065 R, is half a spacing, and its slab held so few particles that a round drop read 0.21 R)."""
    c = x.mean(axis=0)
    d = x - c
    if x.shape[1] == 3:
        half = max(np.max(np.linalg.norm(d, axis=1)) * np.pi / bins, l0)
        d = d[np.abs(d[:, 1]) < half]
        d = d[:, [0, 2]]
    theta = np.arctan2(d[:, 1], d[:, 0])
    k = np.minimum(((theta + np.pi) / (2 * np.pi) * bins).astype(np.int64), bins - 1)
    r = np.linalg.norm(d, axis=1)
    outline = np.zeros(bins)
    np.maximum.at(outline, k, r)
    return float(np.std(outline[outline > 0]))


def laplace_fit(radii, pressures) -> dict:
    """Fit ``p_in = p_0 + B / R`` (2D; ``2B/R`` in 3D reads as B = sigma) over several drops.

    The inter-particle potential holds the fluid together with a bulk cohesive pressure ``p_0``
    that does not depend on R (the van der Waals-like internal pressure of a pair potential,
    about 56 Pa at sigma = 0.023 N/m, l0 = 1 mm, 2D); the Laplace law is then the slope B.
    """
    inv = 1.0 / np.asarray(radii, float)
    A = np.stack([np.ones_like(inv), inv], axis=1)
    (p0, B), *_ = np.linalg.lstsq(A, np.asarray(pressures, float), rcond=None)
    return {"cohesive_pressure": float(p0), "slope": float(B)}


def build_scene(p: Params) -> Scene:
    overrides = {} if p.sigma is None else {"surface_tension": p.sigma}
    fluid = material(p.material, overrides)
    if fluid.kind != "fluid" or fluid.values.get("surface_tension", 0.0) <= 0:
        raise InputError("material", f"got {p.material!r}: allowed a fluid with surface_tension "
                                     "> 0 (e.g. water_st), or --set sigma=VALUE")
    x = _drop(p)
    R = equivalent_radius(len(x), p.l0, p.dim)
    sigma = float(fluid.values["surface_tension"])
    u_cap = math.sqrt(sigma / (fluid.density * R))
    # a-priori scale: the capillary velocity of one spacing, sqrt(2 sigma / (rho l0)); the corners
    # of a lattice-cut surface relax at that scale in the first steps (R-based: 5 times too small)
    u_scale = math.sqrt(2.0 * sigma / (fluid.density * p.l0))
    probe = InsidePressure(p.settle_time, R, p.l0)
    reach = 3.0 * p.radius + 4 * p.l0
    return Scene(
        name=NAME, dim=p.dim, l0=p.l0, materials=[fluid],
        blocks=[ParticleBlock(fluid.name, x, "drop")], walls=[],
        domain=(np.full(p.dim, -reach), np.full(p.dim, reach)),
        velocity_scale=u_scale,
        velocity_scale_basis=f"capillary velocity of one spacing sqrt(2 sigma / (rho l0)), l0 = {p.l0:g} m",
        gravity=0.0, probes=[Probe("inside_pressure", probe, every=0.0)],
        info={"probe": probe, "R": R, "sigma": sigma, "u_cap": u_cap,
              # the built-in fluid's potential only; a plugin's surface model has its own offset
              "cohesive": cohesive_pressure(sigma, p.l0, p.dim) if fluid.model == "fluid" else None,
              "initial_spread": outline_spread(x, p.l0) / R},
    )


def postprocess(result) -> dict:
    sim, p = result.sim, result.params
    info = sim.scene.info
    probe: InsidePressure = info["probe"]
    R, sigma = info["R"], info["sigma"]
    laplace = sigma / R if p.dim == 2 else 2.0 * sigma / R
    a = sim.state.arrays
    rows = a["kind"] == MATERIAL
    x = a["x"][rows]
    p_in = probe.sum / probe.samples if probe.samples else float("nan")
    return {"shape": p.shape, "radius_equivalent": R, "radius_in_l0": R / p.l0,
            "laplace_pressure": laplace, "inside_pressure": p_in, "pressure_samples": probe.samples,
            "pressure_relative_error": (p_in - laplace) / laplace,
            "cohesive_pressure_lattice": info["cohesive"],
            "outline_spread": outline_spread(x, p.l0) / R,
            "outline_spread_mean": probe.spread_sum / probe.samples if probe.samples else float("nan"),
            "outline_spread_initial": info["initial_spread"],
            "pieces": pieces(x, p.l0), "max_speed_after_settling": probe.max_speed,
            "capillary_velocity": info["u_cap"]}


if __name__ == "__main__":
    script_main(NAME)
