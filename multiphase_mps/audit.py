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
  about ``0.2 N^-3/4`` over an interior of N particles in a disordered 2D bulk (0.5 to 0.7 % at
  N = 100, 0.9 to 1.2 % at 50, measured on jittered lattices; ``tests/engine/test_audit.py``;
  in 3D ``0.3 N^-2/3``, :func:`frame_volume_scatter`),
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

from .bulk import (DRIFT_MIN_FRAMES, VOLUME_TOL, drift_beyond, dual_volume, frame_volume,  # noqa: F401
                   frame_volume_scatter, interior, interior_volume, number_density, volume_drift)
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


def audit_run(run_dir: Path, leak_depth: float = 0.25, energy_tol: float = 0.02,
              volume_tol: float = VOLUME_TOL) -> Audit:
    """Judge the frames of ``run_dir`` (see the module docstring); never raises on bad physics."""
    run_dir = Path(run_dir)
    summary = json.loads((run_dir / "summary.json").read_text())
    geometry = summary["geometry"]
    dim = summary["dim"]
    l0 = summary["lattice"]["l0"]
    n0 = summary["lattice"]["n0"]
    g = np.asarray(geometry["gravity"], float)
    period = np.asarray(geometry["period"], float) if "period" in geometry else None
    origin = np.asarray(geometry["domain"][0], float)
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
        if period is not None:  # the frames hold wrapped positions; the energy needs them whole
            image = f["image"][mat][:, [0, 2]] if dim == 2 else f["image"][mat]
            x_whole = x + image * period
        else:
            x_whole = x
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
        e = float(np.sum(m * (0.5 * np.einsum("ij,ij->i", v, v) - x_whole @ g)))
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
        lat = summary["lattice"]
        fv = frame_volume(x, walls, lat["re"], n0, lat.get("neighbor_count0"), l0, period, origin)
        counts.append(fv.count)
        times.append(t)
        volumes.append(fv.volume)
        n_ratios.append(fv.n_ratio)
    if volumes:
        res.volume_last, res.n_ratio_last = volumes[-1], n_ratios[-1]
        if np.isfinite(volumes).any():
            res.volume_max = float(np.nanmax(np.abs(volumes)))
            res.n_ratio_max = float(np.nanmax(np.abs(n_ratios)))
        else:
            res.volume_max = res.n_ratio_max = float("nan")
        drift, se, k, judged = volume_drift(times, volumes, counts, volume_tol, dim)
        res.volume_drift, res.volume_drift_se, res.volume_frames, res.volume_judged = drift, se, k, judged
        # unjudged (too few frames, or too small an interior): fails only when clearly past it
        beyond = drift_beyond(drift, se, judged, volume_tol)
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
