"""Animations of a run: ``mps animate DIR [--by material|pressure|speed] [--out FILE] [--fps N]``.

Every frame of ``DIR/frames.pvd`` is rendered off-screen with pyvista (walls grey, the material
particles coloured by material, pressure [Pa] or speed [m/s]) with one colour range and one
camera for the whole run, so that colours and positions compare between frames, and the
simulated time in the title; the images go to a GIF (pillow, looping) or an MP4 (H.264 through
imageio-ffmpeg), chosen by the suffix of ``--out`` (default ``DIR/animation_BY.mp4``).

Rendering runs in a child process (``python -m multiphase_mps.animate ...``,
:func:`animate_in_subprocess`), as :mod:`.render` does: a machine without an OpenGL stack
segfaults at the first render instead of raising (``shared/spec/ecosystem.md`` section 1).
"""
from __future__ import annotations

import json
import os
import subprocess
import sys
from pathlib import Path

import numpy as np

from .errors import InputError

COLOR_BY = ("material", "pressure", "speed")
SUFFIXES = (".gif", ".mp4")
#: both sides multiples of 16, so that the H.264 encoder takes the images without rescaling
WINDOW = (800, 560)
MAX_FPS = 120.0
#: colours of the materials (by their order in the summary), cycled past ten
PALETTE = ("tab:blue", "tab:orange", "tab:green", "tab:red", "tab:purple", "tab:brown", "tab:pink",
           "tab:olive", "tab:cyan", "black")
_CMAPS = {"pressure": "viridis", "speed": "plasma"}
_TITLES = {"pressure": "pressure [Pa]", "speed": "speed [m/s]"}


def check_animation(run_dir: Path, by: str, out: str | Path | None, fps: str | float) -> tuple[Path, float]:
    """Refuse bad input before anything renders (:class:`InputError`); returns (output file, fps)."""
    from .output import read_pvd

    run_dir = Path(run_dir)
    for name in ("frames.pvd", "summary.json"):
        if not (run_dir / name).is_file():
            raise InputError("DIR", f"{run_dir} has no {name}: not a run folder")
    try:
        frames = read_pvd(run_dir)
    except Exception as exc:  # a damaged collection file
        raise InputError("DIR", f"{run_dir / 'frames.pvd'} cannot be read: {exc}") from None
    if not frames:
        raise InputError("DIR", f"{run_dir / 'frames.pvd'} lists no frames")
    missing = [str(p) for _, p in frames if not p.is_file()]
    if missing:
        raise InputError("DIR", f"{len(missing)} frames listed in frames.pvd are missing, "
                                f"the first {missing[0]}")
    if by not in COLOR_BY:
        raise InputError("--by", f"got {by!r}; allowed: {', '.join(COLOR_BY)}")
    out = Path(out) if out else run_dir / f"animation_{by}.mp4"
    if out.suffix.lower() not in SUFFIXES:
        raise InputError("--out", f"got {out.name!r}; allowed: a file ending in {' or '.join(SUFFIXES)}")
    if not out.parent.is_dir() or not os.access(out.parent, os.W_OK):
        raise InputError("--out", f"{out.parent} is not a writable folder")
    try:
        rate = float(fps)
    except (TypeError, ValueError):
        raise InputError("--fps", f"cannot read {fps!r}; allowed: a number in (0, {MAX_FPS:g}]") from None
    if not 0.0 < rate <= MAX_FPS:
        raise InputError("--fps", f"got {fps}; allowed: a number in (0, {MAX_FPS:g}]")
    return out, rate


def scalars(frame: dict, by: str) -> np.ndarray:
    """The coloured quantity of a frame's material particles (walls excluded)."""
    mat = frame["is_boundary"] == 0
    if by == "speed":
        return np.linalg.norm(frame["velocity"][mat], axis=1)
    return frame[by][mat].astype(float)


def materials_of(run_dir: Path) -> list[dict]:
    """The material entries (walls excluded) of a run's summary."""
    summary = json.loads((Path(run_dir) / "summary.json").read_text())
    return [m for m in summary.get("materials", []) if m.get("kind") != "wall"]


def extent(run_dir: Path, by: str) -> tuple[tuple[float, float] | None, tuple[float, ...]]:
    """The colour range of ``by`` over every frame (None for ``material``: each material has its
    own colour, :data:`PALETTE`) and the bounds (x, y, z min and max) of every particle of every
    frame, for one camera."""
    from .output import read_frame, read_pvd

    lo, hi = np.inf, -np.inf
    pmin, pmax = np.full(3, np.inf), np.full(3, -np.inf)
    for _, path in read_pvd(run_dir):
        f = read_frame(path)
        pmin, pmax = np.minimum(pmin, f["points"].min(axis=0)), np.maximum(pmax, f["points"].max(axis=0))
        if by != "material":
            s = scalars(f, by)
            if s.size:
                lo, hi = min(lo, float(s.min())), max(hi, float(s.max()))
    bounds = tuple(float(v) for pair in zip(pmin, pmax) for v in pair)
    if by == "material":
        return None, bounds
    if not np.isfinite(lo):  # no material particle in any frame
        lo, hi = 0.0, 1.0
    if hi <= lo:  # a constant field (a run at rest): widen it so the colour map has a range
        hi = lo + max(abs(lo), 1.0) * 1e-6
    return (lo, hi), bounds


def frame_layers(frame: dict, by: str, materials: list[dict], clim) -> list[tuple[str, np.ndarray, dict]]:
    """What to draw of one frame: (actor name, points, pyvista style) for the walls and the
    particles (one actor per material with ``by="material"``, else one coloured by ``by``)."""
    wall = frame["is_boundary"] == 1
    pts = frame["points"]
    walls = pts[wall]
    if len(walls) and np.ptp(pts[:, 1]) > 0.0 and (~wall).any():
        # 3D, seen from the -y side (set_view): a cut-away, without the wall and dummy layers in
        # front of the material, which would hide it
        walls = walls[walls[:, 1] >= pts[~wall, 1].min()]
    layers = [("walls", walls, {"color": "gray", "point_size": 3})]
    dots = {"point_size": 5, "render_points_as_spheres": True}
    if by == "material":
        for k, m in enumerate(materials):
            sel = ~wall & (frame["material"] == m["index"])
            layers.append((f"material {k}", pts[sel], {"color": PALETTE[k % len(PALETTE)], **dots}))
    else:
        layers.append(("particles", pts[~wall], {"scalars": scalars(frame, by), "clim": clim,
                                                 "cmap": _CMAPS[by], **dots,
                                                 "scalar_bar_args": {"title": _TITLES[by]}}))
    return layers


def set_view(plotter, dim: int) -> None:
    """The camera: the x-z plane in 2D; in 3D from the front (-y), raised and a little to the
    right, so that x runs to the right and z up as in 2D (pyvista's isometric view looks from +y,
    which mirrors x: a dam-break column at the left wall showed on the right)."""
    if dim == 2:
        plotter.view_xz()
    else:
        plotter.view_vector((0.35, -1.0, 0.45), viewup=(0.0, 0.0, 1.0))


def add_material_legend(plotter, materials: list[dict]) -> None:
    """A legend of the materials' names in their :data:`PALETTE` colours."""
    plotter.add_legend([[m["name"], PALETTE[i % len(PALETTE)]] for i, m in enumerate(materials)],
                       face="circle", size=(0.25, 0.05 * (len(materials) + 1)))


def animate(run_dir: Path, by: str = "material", out: Path | None = None, fps: float = 10.0) -> Path:
    """Render every frame of ``run_dir`` and write the animation (in this process: see
    :func:`animate_in_subprocess` for the guarded call); returns the file written."""
    os.environ.setdefault("PYVISTA_OFF_SCREEN", "true")
    os.environ.setdefault("VTK_DEFAULT_OPENGL_WINDOW", "vtkEGLRenderWindow")
    import imageio.v2 as iio
    import pyvista as pv

    from .output import read_frame, read_pvd

    run_dir = Path(run_dir)
    out, fps = check_animation(run_dir, by, out, fps)
    summary = json.loads((run_dir / "summary.json").read_text())
    materials = materials_of(run_dir)
    clim, bounds = extent(run_dir, by)
    if out.suffix.lower() == ".gif":
        writer = iio.get_writer(out, mode="I", duration=1000.0 / fps, loop=0)
    else:
        writer = iio.get_writer(out, fps=fps, codec="libx264", macro_block_size=16)
    p = pv.Plotter(off_screen=True, window_size=WINDOW)
    try:
        for k, (t, path) in enumerate(read_pvd(run_dir)):
            for name, pts, style in frame_layers(read_frame(path), by, materials, clim):
                if len(pts):
                    p.add_points(pv.PolyData(pts), name=name, reset_camera=False, **style)
                else:  # none left (the gate once removed, every particle escaped)
                    p.remove_actor(name)
            p.add_text(f"{summary.get('scenario', '')}  t = {t:.3f} s", name="title", font_size=12)
            if k == 0:
                if by == "material":
                    add_material_legend(p, materials)
                set_view(p, summary.get("dim", 2))
                p.reset_camera(bounds=bounds)
            writer.append_data(p.screenshot(return_img=True))
    finally:
        p.close()
        writer.close()
    return out


def animate_in_subprocess(run_dir: Path, by: str = "material", out: Path | None = None,
                          fps: float = 10.0, timeout: float = 3600) -> tuple[bool, str]:
    """:func:`animate` in a child process (a missing GL stack cannot crash the caller);
    returns (ok, message)."""
    args = [sys.executable, "-m", "multiphase_mps.animate", str(run_dir), "--by", by, "--fps", f"{fps:g}"]
    if out is not None:
        args += ["--out", str(out)]
    try:
        r = subprocess.run(args, capture_output=True, text=True, timeout=timeout)
    except subprocess.TimeoutExpired:
        return False, f"animation timed out after {timeout:g} s"
    if r.returncode == 0:
        return True, r.stdout.strip()
    last = ((r.stderr or r.stdout).strip().splitlines() or [f"exit code {r.returncode}"])[-1]
    return False, (f"animation failed (exit {r.returncode}): {last}; off-screen OpenGL needs "
                   "libEGL/libGL (apt-get install libegl1 libgl1)")


def main(argv=None) -> int:
    import argparse

    ap = argparse.ArgumentParser(description=__doc__)
    ap.add_argument("run_dir")
    ap.add_argument("--by", default="material")
    ap.add_argument("--out", default=None)
    ap.add_argument("--fps", default="10")
    a = ap.parse_args(argv)
    from .output import read_pvd

    path = animate(Path(a.run_dir), a.by, a.out, a.fps)
    print(f"{len(read_pvd(Path(a.run_dir)))} frames coloured by {a.by} in {path}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
