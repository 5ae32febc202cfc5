"""Writers of the output contract, and readers for post-processing.

The contract (read by tools outside the project; change it only by extending it):

- ``DIR/frames/frame_NNNNN.vtp``: one point cloud per output time (VTK XML PolyData, via pyvista),
  with point arrays ``id`` (int64, stable for the whole run), ``material`` (int32, index into the
  summary's ``materials`` list; walls carry the index of the ``wall`` entry), ``velocity``
  (3 components, also in 2D), ``pressure`` [Pa], ``is_boundary`` (1 for wall and dummy particles),
  ``number_density``, ``free_surface`` (0/1), plus any material field declared for output;
  coordinates x, y, z with z up (2D: y = 0); in a periodic scene (``summary.json`` →
  ``geometry.period``) the coordinates are wrapped into the domain and the point array ``image``
  (int32, 3 components) counts the periods each particle crossed, so that the unwrapped position
  is ``points + image * period``;
- ``DIR/frames.pvd``: the ParaView collection of all frames with their times, rewritten
  atomically after every frame so that a killed run still leaves a valid series;
- ``DIR/summary.json``: see :func:`write_json` callers in :mod:`multiphase_mps.run`;
- ``DIR/snapshots/*.png`` with ``--plot``.
"""
from __future__ import annotations

import json
import math
import os
from pathlib import Path

import numpy as np

from .operators import MATERIAL
from .periodic import wrap


def to_3d(x: np.ndarray) -> np.ndarray:
    """(N, 2) engine coordinates (x, z) to (N, 3) output coordinates (x, 0, z)."""
    if x.shape[1] == 3:
        return x
    out = np.zeros((x.shape[0], 3))
    out[:, 0] = x[:, 0]
    out[:, 2] = x[:, 1]
    return out


def write_json(path: Path, data: dict) -> None:
    tmp = path.with_name(path.name + ".tmp")
    tmp.write_text(json.dumps(data, indent=1, default=_json_default))
    os.replace(tmp, path)


def json_safe(obj):
    """JSON has no NaN: replace non-finite numbers by None."""
    if isinstance(obj, dict):
        return {k: json_safe(v) for k, v in obj.items()}
    if isinstance(obj, (list, tuple)):
        return [json_safe(v) for v in obj]
    if isinstance(obj, np.ndarray):
        return json_safe(obj.tolist())
    if isinstance(obj, (float, np.floating)) and not math.isfinite(obj):
        return None
    return obj


def _json_default(o):
    if isinstance(o, np.integer):
        return int(o)
    if isinstance(o, np.floating):
        return float(o)
    if isinstance(o, np.ndarray):
        return o.tolist()
    raise TypeError(type(o))


class VTKWriter:
    """Writes frames and keeps ``frames.pvd`` up to date (HOOMD-style writer on a trigger)."""

    def __init__(self, out_dir: Path, extra_fields: dict | None = None, period=None, origin=None):
        import pyvista  # noqa: F401  (fail early if the output dependency is missing)

        self.out = Path(out_dir)
        self.frames_dir = self.out / "frames"
        self.frames_dir.mkdir(parents=True, exist_ok=True)
        self.entries: list[tuple[float, str]] = []
        self.extra = extra_fields or {}
        self.seconds = 0.0
        #: a periodic scene's per-axis period and domain corner: frames hold wrapped positions
        self.period, self.origin = period, origin

    def write(self, arrays: dict, time: float, index: int) -> Path:
        import pyvista as pv

        x, image = wrap(arrays["x"], self.origin, self.period)
        cloud = pv.PolyData(to_3d(x))
        if image is not None:
            cloud.point_data["image"] = to_3d(image).astype(np.int32)
        cloud.point_data["id"] = arrays["id"].astype(np.int64)
        cloud.point_data["material"] = arrays["mat"].astype(np.int32)
        cloud.point_data["velocity"] = to_3d(arrays["v"])
        cloud.point_data["pressure"] = arrays["p"].astype(np.float64)
        cloud.point_data["is_boundary"] = (arrays["kind"] != MATERIAL).astype(np.int8)
        cloud.point_data["number_density"] = arrays["n"].astype(np.float64)
        cloud.point_data["free_surface"] = arrays["free_surface"].astype(np.int8)
        for name, spec in self.extra.items():
            if spec.output:
                a = arrays[name]
                cloud.point_data[name] = to_3d(a) if a.ndim == 2 and a.shape[1] in (2, 3) else a
        name = f"frame_{index:05d}.vtp"
        path = self.frames_dir / name
        tmp = self.frames_dir / (name + ".tmp.vtp")
        cloud.save(tmp)
        os.replace(tmp, path)
        self.entries = [e for e in self.entries if e[1] != f"frames/{name}"]
        self.entries.append((time, f"frames/{name}"))
        self._write_pvd()
        return path

    def reopen(self, next_frame: int) -> None:
        """Continue a series: keep the frames numbered below ``next_frame``, drop later ones.

        A run killed after writing a frame but before its checkpoint has one frame more than the
        checkpoint knows; the resumed run writes it again, identical."""
        kept = []
        if (self.out / "frames.pvd").exists():
            for t, path in read_pvd(self.out):
                if int(path.stem.split("_")[-1]) < next_frame:
                    kept.append((t, f"frames/{path.name}"))
        for path in self.frames_dir.glob("frame_*.vtp"):
            if int(path.stem.split("_")[-1].split(".")[0]) >= next_frame:
                path.unlink()
        self.entries = kept
        self._write_pvd()

    def _write_pvd(self) -> None:
        lines = ['<?xml version="1.0"?>',
                 '<VTKFile type="Collection" version="0.1" byte_order="LittleEndian">',
                 "  <Collection>"]
        for t, f in self.entries:
            lines.append(f'    <DataSet timestep="{t:.9g}" group="" part="0" file="{f}"/>')
        lines += ["  </Collection>", "</VTKFile>", ""]
        path = self.out / "frames.pvd"
        tmp = self.out / "frames.pvd.tmp"
        tmp.write_text("\n".join(lines))
        os.replace(tmp, path)


def read_pvd(run_dir: Path) -> list[tuple[float, Path]]:
    """(time, frame path) of every frame of a run, in order."""
    import xml.etree.ElementTree as ET

    run_dir = Path(run_dir)
    root = ET.parse(run_dir / "frames.pvd").getroot()
    return [(float(d.get("timestep")), run_dir / d.get("file")) for d in root.iter("DataSet")]


def read_frame(path: Path) -> dict:
    """Point arrays of one frame as NumPy arrays (``points`` included)."""
    import pyvista as pv

    mesh = pv.read(str(path))
    out = {k: np.asarray(mesh.point_data[k]) for k in mesh.point_data.keys()}
    out["points"] = np.asarray(mesh.points)
    return out
