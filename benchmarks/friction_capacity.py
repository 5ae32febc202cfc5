"""What bulk friction the granular equations give a resting layer, plane by plane.

    python benchmarks/friction_capacity.py [--tilts 0,5,10,15,20,25] [--out DIR]

A layer ``--rows`` particles deep rests on a floor tilted by alpha (scenario ``inclined_plane``,
its initial lattice after one step, so that the accumulated weight of Eq. 8 is computed by the
engine). For every plane parallel to the floor (the floor face and the planes between rows) the
script sums the static-friction budget of every pair that crosses it (``granular_kernels.
friction_budget``, the engine's own Eqs. 7, 9-11, inertial part zero at rest), projected on the
slope direction, over the central third of the layer:

    tau_cap = sum_pairs |F_f,ij| V sqrt(1 - e_x^2) / area,      ratio = tau_cap / (mu_eff sigma_n)

with ``sigma_n = rho g cos(alpha) x (rows above)`` the normal stress of an infinite slope and
``mu_eff`` the Coulomb coefficient the scaling promises (``coulomb``: ``mu``; ``paper``: the
lattice factor times ``mu``, K_bulk between grains and K_wall at the floor, see
``mps_materials.granular``). A ratio of 1 on every plane is a layer that yields at
``tan(alpha) = mu_eff`` everywhere at once; a plane below 1 fails first. Prints a table (planes
from the floor up) and writes ``friction_capacity.json``.
"""
from __future__ import annotations

import argparse
import json
import math
import time
from pathlib import Path

import numpy as np
from multiphase_mps.neighbors import NeighborList
from multiphase_mps.operators import MATERIAL
from multiphase_mps.run import simulate


def plane_ratios(tilt_deg: float, scaling: str, mu: float = 0.4, rows: int = 10, l0: float = 0.01,
                 length: int = 120, dim: int = 2, overburden: str | None = None,
                 column: str | None = None) -> dict:
    """Per-plane ratio tau_cap / (mu_eff sigma_n) of the layer at rest (module docstring).

    3D: the layer is 4 l0 wide across the slope (the scenario's least). ``overburden``: the
    granular material's parameter (``contact`` adds half of each grain's weight to Eq. 9; None:
    the scaling's, ``above`` for paper and ``contact`` for coulomb). The accumulated weight is
    the engine's, with ``column`` (None: the scaling's, ``step`` for paper, ``tent`` for coulomb).
    """
    from mps_materials import granular_kernels as gk
    from mps_materials.granular import shear_neighbour_factors

    res = simulate("inclined_plane", {
        "mu": str(mu), "scaling": scaling, "tilt_deg": str(tilt_deg), "l0": str(l0),
        "layer_depth": str(rows * l0), "layer_length": str(length * l0),
        "floor_length": str(2 * length * l0), "end_time": "1e-4", "frame_dt": "1e-4",
        "settle_time": "0", "dim": str(dim), **({"depth": str(4 * l0)} if dim == 3 else {}),
        **({} if overburden is None else {"overburden": overburden}),
        **({} if column is None else {"column": column})},
        out=None, progress=False, log=lambda *a, **k: None)
    sim = res.sim
    a = sim.state.arrays
    x, kind, mat, rho = a["x"], a["kind"], a["mat"], a["rho"]
    grain = kind == MATERIAL
    # the engine's friction pairs: grain-grain once, grain-wall with the grain first
    nl = NeighborList(sim.lattice.re)
    nl.build(x)
    pi = np.empty(int(nl.start[-1]), dtype=np.uint32)
    pj = np.empty_like(pi)
    n = gk.friction_pairs(np.flatnonzero(grain), kind, mat, np.array([True, False]), nl.start, nl.j,
                          pi, pj)
    pi, pj = pi[:n], pj[:n]
    material = sim.materials[0]
    mu_table = np.array([material.values["mu"], 0.0])
    wall_mu_table = np.array([material.wall_mu, 0.0])
    k_bulk, k_wall = shear_neighbour_factors(sim.dim)
    k_b, k_w = (k_bulk, k_wall) if scaling == "coulomb" else (1.0, 1.0)
    g = sim.scene.gravity
    g_hat = np.asarray(sim.scene.gravity_direction, float)
    g_hat /= np.linalg.norm(g_hat)
    normal = np.empty((n, sim.dim))
    budget = np.empty(n)
    # half of each grain's own weight where the material counts the overburden at the contact
    overburden = material.overburden
    half = np.where(grain, 0.5 * rho * g, 0.0) if overburden == "contact" else np.zeros(len(x))
    gk.friction_budget(pi, pj, n, x, rho, kind, mat, np.zeros_like(x), a["accumulated_weight"],
                       half, mu_table, wall_mu_table, k_b, k_w, g_hat, 1.0, normal, budget,
                       a.get("wall_friction", np.zeros(0)))
    # central third along the slope, each pair counted in the column of its lower particle (so
    # that every lattice offset counts once per column); planes z = k l0 (k = 0: the floor face)
    lower = np.where(x[pi, -1] < x[pj, -1], pi, pj)
    xm = x[lower, 0]
    central = (xm > length * l0 / 3) & (xm < 2 * length * l0 / 3)
    z_lo = np.minimum(x[pi, -1], x[pj, -1])
    z_hi = np.maximum(x[pi, -1], x[pj, -1])
    across = 1.0 if sim.dim == 2 else float(np.ptp(x[grain, 1])) + l0  # 3D: the layer's width
    area = length * l0 / 3 * across
    shear = budget * l0 ** sim.dim * np.sqrt(np.maximum(1.0 - normal[:, 0] ** 2, 0.0))
    alpha = math.radians(tilt_deg)
    rho_g = float(rho[grain][0]) * g
    ratios = []
    for k in range(rows):
        z = k * l0
        cross = central & (z_lo < z) & (z_hi > z)
        tau = float(shear[cross].sum()) / area
        sigma_n = rho_g * math.cos(alpha) * (rows - k) * l0
        mu_eff = mu * (1.0 if scaling == "coulomb" else (k_wall if k == 0 else k_bulk))
        ratios.append(tau / (mu_eff * sigma_n))
    return {"tilt_deg": tilt_deg, "scaling": scaling, "overburden": overburden,
            "column": material.column, "mu": mu,
            "rows": rows, "l0": l0, "dim": dim,
            "plane_ratio_floor_up": ratios, "weakest_plane": int(np.argmin(ratios)),
            "weakest_ratio": float(min(ratios))}


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--tilts", default="0,5,10,15,20,25", help="tilts [deg], comma-separated")
    ap.add_argument("--scalings", default="coulomb,paper")
    ap.add_argument("--mu", type=float, default=0.4)
    ap.add_argument("--rows", type=int, default=10)
    ap.add_argument("--dims", default="2,3")
    ap.add_argument("--overburden", default=None, choices=("above", "contact"),
                    help="the material's pair overburden (default: the scaling's)")
    ap.add_argument("--column", default=None, choices=("step", "tent"),
                    help="the material's accumulated-weight column (default: the scaling's)")
    ap.add_argument("--out", default="benchmarks/results/friction_capacity")
    args = ap.parse_args(argv)
    t0 = time.perf_counter()
    results = []
    print(f"dim {'scaling':8s} {'tilt':>5s}  tau_cap / (mu_eff sigma_n), planes from the floor up")
    for dim in (int(d) for d in args.dims.split(",")):
        for scaling in args.scalings.split(","):
            for tilt in (float(t) for t in args.tilts.split(",")):
                r = plane_ratios(tilt, scaling, args.mu, args.rows, dim=dim, overburden=args.overburden,
                                 column=args.column)
                results.append(r)
                print(f"{dim:3d} {scaling:8s} {tilt:5.1f}  "
                      + " ".join(f"{v:5.3f}" for v in r["plane_ratio_floor_up"]))
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    (out / "friction_capacity.json").write_text(json.dumps(
        {"date": time.strftime("%Y-%m-%d %H:%M"), "wall_s": time.perf_counter() - t0,
         "results": results}, indent=1))
    print(f"wrote {out / 'friction_capacity.json'}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
