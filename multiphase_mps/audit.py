"""An auditor of a run's written output, independent of the engine's own detectors.

It reads only the output contract (``frames.pvd``, the frames and ``summary.json``; no engine
object, no kernel) and judges every frame:

- ``finite``: no NaN or Inf in positions, velocities or pressures;
- ``leak``: no material particle deeper than ``leak_depth`` (0.25 l0, half the engine's own
  bound) inside a solid wall of the scene (``summary.json`` → ``geometry``: the scenario's analytic
  wall boxes, a gate only until it is removed), and none beyond the walls' outer hull below or
  to the side (above an open tank is free);
- ``energy``: the mechanical energy E = sum m (|u|^2 / 2 + g z) never exceeds its first value
  by more than ``energy_tol`` (2 %) of the potential energy gravity can release, M g (z_mean(0) -
  z_floor): pressure, collisions, viscosity and friction only take energy out, so a gain beyond
  that is numerical (particles thrown out of the tank leave with theirs, which only lowers E).
  Not judged without gravity or with surface tension (``energy_excess_max`` NaN): a surface
  potential releases energy that positions and velocities alone cannot weigh;
- ``volume``: the volume per particle of the interior (material particles farther than 3 l0
  from any surface particle, one with n < 0.97 n0 and fewer than 0.85 N0 neighbours,
  :func:`interior`), measured geometrically (:func:`dual_volume`: each particle's share of the
  Delaunay triangulation of all particles), does not drift by more than ``volume_tol`` (1 %)
  from l0^dim. A frame is measured when its interior holds at least a tenth of the material (a
  flow in motion has no bulk). The drift is the mean over the measured frames of the second half
  of the run (:func:`volume_drift`), not one frame's value: one frame's estimate scatters by
  about ``0.2 N^-3/4`` over an interior of N particles in a disordered bulk (0.5 to 0.7 % at
  N = 100, 0.9 to 1.2 % at 50, measured on jittered lattices; ``tests/engine/test_audit.py``),
  which is the size of the bound itself for the hundred-odd interior particles of a coarse dam
  break after its surge. The mean is judged where its standard error (the larger of the frames'
  own scatter and that model's, over the square root of the frames) is at most a third of the
  bound; where it is larger (an interior of a few dozen particles, a run stopped early), the
  drift is reported but fails only when it exceeds the bound by three standard errors.
  ``volume_last`` (the last frame) and ``volume_max`` (the largest deviation of any frame) are
  reported too. The interior mean of n / n0 is reported as well (``n_ratio_last``,
  ``n_ratio_max``) but not judged: n depends on the arrangement as well as on the volume. At
  unchanged volume a hexagonal packing reads n / n0 - 1 = -1.3 % against the square lattice that
  defines n0, and a lattice jittered by 0.2 l0 +0.7 %, so a bulk that reorders (a column whose
  rows slide, a settled pile) reads a volume change that is not there.

``python -m multiphase_mps.audit RUN_DIR`` prints the verdict as JSON (exit 1 when it fails).
Particle masses are ``rho l0^dim`` from the summary's materials, gravity is ``summary.json`` →
``geometry.gravity``.
"""
from __future__ import annotations

import json
import sys
from dataclasses import asdict, dataclass, field
from pathlib import Path

import numpy as np

from .output import read_frame, read_pvd


@dataclass
class Audit:
    passed: bool
    frames: int
    failures: list[dict] = field(default_factory=list)
    energy_excess_max: float = 0.0   # max (E(t) - E(0)) / (M g dz), signed
    volume_last: float = float("nan")  # interior volume per particle / l0^dim - 1, last frame (NaN: no bulk)
    volume_max: float = 0.0          # its max |.| over the frames
    volume_drift: float = float("nan")  # its mean over the measured frames of the second half (judged)
    volume_drift_se: float = float("nan")  # its standard error (frames' scatter or noise model)
    volume_frames: int = 0           # measured frames in that window
    volume_judged: bool = False      # standard error small enough to judge the bound (volume_drift)
    n_ratio_last: float = float("nan")  # interior mean n / n0 - 1 in the last frame (reported, not judged)
    n_ratio_max: float = 0.0         # its max |.| over the frames
    leak_depth_max: float = 0.0      # deepest excursion into a wall or beyond the hull [l0]

    def as_dict(self) -> dict:
        return asdict(self)


def _solids_at(geometry: dict, t: float):
    for wall in geometry["walls"]:
        if wall["remove_at"] is not None and t >= wall["remove_at"] - 1e-12:
            continue
        for lo, hi in wall["solids"]:
            yield np.asarray(lo, float), np.asarray(hi, float)


def _hull(geometry: dict):
    boxes = [(np.asarray(lo, float), np.asarray(hi, float))
             for w in geometry["walls"] if w["remove_at"] is None for lo, hi in w["solids"]]
    if not boxes:
        return None
    return np.min([b[0] for b in boxes], axis=0), np.max([b[1] for b in boxes], axis=0)


def number_density(x: np.ndarray, others: np.ndarray, re: float,
                   with_count: bool = False) -> np.ndarray | tuple[np.ndarray, np.ndarray]:
    """n_i = sum_j (1 - r_ij^2 / re^2)^3 over every particle j (material and wall) within re of
    material particle i (the paper's weight, Eq. 4), from positions alone; with ``with_count``
    also the number of those neighbours."""
    from scipy.spatial import cKDTree

    pts = np.concatenate([x, others])
    pairs = cKDTree(pts).query_pairs(re, output_type="ndarray")
    r2 = np.sum((pts[pairs[:, 0]] - pts[pairs[:, 1]]) ** 2, axis=1)
    w = (1.0 - r2 / re ** 2) ** 3
    n = np.bincount(pairs[:, 0], w, len(pts)) + np.bincount(pairs[:, 1], w, len(pts))
    if not with_count:
        return n[: len(x)]
    count = np.bincount(pairs[:, 0], minlength=len(pts)) + np.bincount(pairs[:, 1], minlength=len(pts))
    return n[: len(x)], count[: len(x)]


def dual_volume(points: np.ndarray) -> np.ndarray:
    """Each point's share [m^dim] of the Delaunay triangulation of ``points`` (rows: 2D or 3D):
    every simplex's volume split equally among its dim + 1 vertices.

    The shares sum to the triangulated volume, so the mean share over a bulk (points whose
    simplices all lie inside the material) is its volume per particle whatever the arrangement:
    l0^dim on a square lattice, on a hexagonal packing of the same density and on a jittered
    lattice alike. A 3D lattice's cospherical points are cut into simplices that give its points
    unequal shares; they average out over a bulk (within 0.1 % over 3,375 points, up to 3 % off over
    125; ``tests/engine/test_audit.py``)."""
    from math import factorial

    from scipy.spatial import Delaunay

    dim = points.shape[1]
    share = np.zeros(len(points))
    if len(points) < dim + 2:
        return share
    simplices = Delaunay(points).simplices
    edges = points[simplices[:, 1:]] - points[simplices[:, :1]]
    vol = np.abs(np.linalg.det(edges)) / factorial(dim)
    np.add.at(share, simplices.ravel(), np.repeat(vol / (dim + 1), dim + 1))
    return share


#: frames the volume drift needs at least to be judged
DRIFT_MIN_FRAMES = 3


def frame_volume_scatter(count: float) -> float:
    """Scatter (standard deviation) of one frame's interior volume estimate over ``count``
    particles of a disordered bulk: ``0.22 count^-3/4``, the upper end of what was measured on
    lattices jittered by 0.1 and 0.2 l0 (0.16 and 0.22 count^-3/4: 0.52 and 0.69 % at 100
    particles; ``tests/engine/test_audit.py``). A region's shares sum to its area, so only its
    rim, about ``count^1/2`` particles, scatters: hence the power -3/4 rather than -1/2."""
    return 0.22 * max(float(count), 1.0) ** -0.75


def volume_drift(times, volumes, counts, tol: float) -> tuple[float, float, int, bool]:
    """(mean, standard error, frames, judged) of the measured ``volumes`` (NaN: no bulk; over
    ``counts`` interior particles) at ``times`` in the second half of the run
    (``t >= t_last / 2``). The standard error is the larger of the frames' own scatter and
    :func:`frame_volume_scatter`, over the square root of the frames (a few frames can agree
    by chance). Judged when at least :data:`DRIFT_MIN_FRAMES` frames were measured and the
    standard error is at most ``tol / 3`` (the module docstring says why one frame is not
    enough)."""
    t = np.asarray(times, float)
    v = np.asarray(volumes, float)
    c = np.asarray(counts, float)
    keep = (t >= 0.5 * t[-1]) & np.isfinite(v) if len(t) else np.zeros(0, bool)
    v, c = v[keep], c[keep]
    k = len(v)
    if k == 0:
        return float("nan"), float("nan"), 0, False
    mean = float(np.mean(v))
    own = float(np.std(v, ddof=1)) if k > 1 else 0.0
    se = max(own, frame_volume_scatter(float(np.mean(c)))) / np.sqrt(k)
    return mean, se, k, bool(k >= DRIFT_MIN_FRAMES and se <= tol / 3.0)


def interior_volume(x: np.ndarray, walls: np.ndarray, inner: np.ndarray, l0: float) -> float:
    """Mean volume per particle of the material particles ``inner`` over l0^dim, less 1
    (:func:`dual_volume` of the material ``x`` and the wall particles ``walls`` together)."""
    share = dual_volume(np.concatenate([x, walls]))[: len(x)]
    return float(np.mean(share[inner]) / l0 ** x.shape[1] - 1.0)


def interior(x: np.ndarray, n: np.ndarray, n0: float, reach: float, beta: float = 0.97,
             count: np.ndarray | None = None, count0: float | None = None,
             count_ratio: float = 0.85) -> np.ndarray:
    """Particles farther than ``reach`` from any surface particle: n < beta n0 and, where the
    neighbour counts are given, fewer than ``count_ratio count0`` neighbours too (the two
    criteria of method.md section 2). The count keeps a disordered bulk a bulk: in a lattice
    jittered by 0.1 to 0.2 l0 many inner particles have n below 0.97 n0 (the weight is steep at
    close range) but a full neighbourhood; by n alone the cargo dump's jittered pile (0.2 l0,
    1.5 s) had no interior at all and its volume went unjudged, with both criteria 83 % of it is
    interior, at n/n0 - 1 = -0.17 %."""
    from scipy.spatial import cKDTree

    surface = n < beta * n0
    if count is not None and count0 is not None:
        surface &= count < count_ratio * count0
    if not surface.any():
        return np.ones(len(x), bool)
    d, _ = cKDTree(x[surface]).query(x, k=1, distance_upper_bound=reach)
    return ~np.isfinite(d)


def audit_run(run_dir: Path, leak_depth: float = 0.25, energy_tol: float = 0.02,
              volume_tol: float = 0.01) -> Audit:
    """Judge the frames of ``run_dir`` (see the module docstring); never raises on bad physics."""
    run_dir = Path(run_dir)
    summary = json.loads((run_dir / "summary.json").read_text())
    geometry = summary["geometry"]
    dim = summary["dim"]
    l0 = summary["lattice"]["l0"]
    n0 = summary["lattice"]["n0"]
    g = np.asarray(geometry["gravity"], float)
    density = {m["index"]: m["parameters"]["density"]["value"] for m in summary["materials"]
               if m["kind"] != "wall"}
    frames = read_pvd(run_dir)
    hull = _hull(geometry)
    # a surface potential releases energy the frames cannot weigh: energy is then not judged
    judge_energy = not any(m["parameters"].get("surface_tension", {}).get("value", 0.0) > 0
                           for m in summary["materials"])
    res = Audit(True, len(frames))
    e0 = scale = None
    volumes, n_ratios, counts, times = [], [], [], []

    def fail(check, t, detail):
        res.passed = False
        if sum(f["check"] == check for f in res.failures) < 5:  # the first few of each kind
            res.failures.append({"check": check, "time": t, "detail": detail})

    for t, path in frames:
        f = read_frame(path)
        mat = f["is_boundary"] == 0
        x = f["points"][mat][:, [0, 2]] if dim == 2 else f["points"][mat]
        v = f["velocity"][mat][:, [0, 2]] if dim == 2 else f["velocity"][mat]
        p = f["pressure"][mat]
        ok = np.all(np.isfinite(x), axis=1) & np.all(np.isfinite(v), axis=1) & np.isfinite(p)
        if not ok.all():
            fail("finite", t, f"{int((~ok).sum())} particles with NaN or Inf, ids "
                              f"{f['id'][mat][~ok][:5].tolist()}")
            continue
        # walls: depth inside each solid box, and beyond the outer hull (not above)
        depth = np.zeros(len(x))
        for lo, hi in _solids_at(geometry, t):
            d = np.min(np.minimum(x - lo, hi - x), axis=1)  # > 0 inside, the distance to leave
            depth = np.maximum(depth, d)
        if hull is not None:  # below the floor, or beside the tank lower than its walls' top
            beyond = np.maximum(hull[0] - x, 0.0)
            beyond[:, :-1] = np.maximum(beyond[:, :-1], x[:, :-1] - hull[1][:-1])
            beyond[x[:, -1] > hull[1][-1], :-1] = 0.0  # thrown over the walls: escaped, not leaked
            depth = np.maximum(depth, beyond.max(axis=1))
        res.leak_depth_max = max(res.leak_depth_max, float(depth.max() / l0) if len(x) else 0.0)
        leaked = depth > leak_depth * l0
        if leaked.any():
            fail("leak", t, f"{int(leaked.sum())} particles up to {depth.max() / l0:.2f} l0 inside "
                            f"or beyond a wall (bound {leak_depth:g} l0), ids {f['id'][mat][leaked][:5].tolist()}")
        # energy
        m = np.array([density[k] for k in f["material"][mat]]) * l0 ** dim
        e = float(np.sum(m * (0.5 * np.einsum("ij,ij->i", v, v) - x @ g)))
        if e0 is None:
            e0 = e
            floor = hull[0][-1] if hull is not None else float(x[:, -1].min())
            scale = float(np.linalg.norm(g)) * float(m.sum()) * (float(np.mean(x[:, -1])) - floor)
        if judge_energy and scale > 0.0:
            excess = (e - e0) / scale
            res.energy_excess_max = max(res.energy_excess_max, excess)
            if excess > energy_tol:
                fail("energy", t, f"mechanical energy {100 * excess:.2f} % of M g dz above its "
                                  f"start (bound {100 * energy_tol:g} %)")
        else:
            res.energy_excess_max = float("nan")
        walls = f["points"][~mat][:, [0, 2]] if dim == 2 else f["points"][~mat]
        n, count = number_density(x, walls, summary["lattice"]["re"], with_count=True)
        inner = interior(x, n, n0, 3.0 * l0, count=count,
                         count0=summary["lattice"].get("neighbor_count0"))
        # a flow in motion has no bulk to speak of (a splash or a thin sheet counts as surface)
        bulk = inner.sum() >= 0.1 * len(x)
        counts.append(int(inner.sum()))
        times.append(t)
        if bulk:
            volumes.append(interior_volume(x, walls, inner, l0))
            n_ratios.append(float(np.mean(n[inner]) / n0 - 1.0))
        else:
            volumes.append(float("nan"))
            n_ratios.append(float("nan"))
    if volumes:
        res.volume_last, res.n_ratio_last = volumes[-1], n_ratios[-1]
        if np.isfinite(volumes).any():
            res.volume_max = float(np.nanmax(np.abs(volumes)))
            res.n_ratio_max = float(np.nanmax(np.abs(n_ratios)))
        else:
            res.volume_max = res.n_ratio_max = float("nan")
        drift, se, k, judged = volume_drift(times, volumes, counts, volume_tol)
        res.volume_drift, res.volume_drift_se, res.volume_frames, res.volume_judged = drift, se, k, judged
        # unjudged (too few frames, or too small an interior): fails only when clearly past it
        beyond = abs(drift) > volume_tol if judged else \
            bool(np.isfinite(drift) and abs(drift) > volume_tol + 3.0 * se)
        if beyond:
            fail("volume", frames[-1][0], f"interior volume per particle / l0^{dim} - 1 = "
                                          f"{drift:+.4f} +- {se:.4f} (mean of {k} frames of the "
                                          f"second half; bound {volume_tol:g})")
    return res


def main(argv=None) -> int:
    argv = sys.argv[1:] if argv is None else argv
    if len(argv) != 1:
        print("usage: python -m multiphase_mps.audit RUN_DIR", file=sys.stderr)
        return 2
    a = audit_run(Path(argv[0]))
    print(json.dumps(a.as_dict(), indent=1))
    return 0 if a.passed else 1


if __name__ == "__main__":
    sys.exit(main())
