"""Off-screen PNG snapshots of a run's frames with pyvista.

Rendering runs in a child process (``python -m multiphase_mps.render RUN_DIR ...``): a machine
without an OpenGL stack segfaults at the first render instead of raising
(``shared/spec/ecosystem.md`` section 1), and a crash there must not take the run with it.
"""
from __future__ import annotations

import json
import os
import subprocess
import sys
from pathlib import Path

import numpy as np


def _nearest_frames(frames, times) -> list[int]:
    """Indices of the frames nearest to ``times`` (all frames if None), ascending, no repeats."""
    if not times:
        return list(range(len(frames)))
    ft = np.array([t for t, _ in frames])
    return sorted({int(np.argmin(np.abs(ft - t))) for t in times})


def colouring(materials: list[dict], color_by: str = "auto") -> str:
    """What the snapshots colour: ``color_by`` itself, or with ``"auto"`` the material where a
    scene has several and the speed where it has one (one colour would show nothing)."""
    if color_by != "auto":
        return color_by
    return "material" if len(materials) > 1 else "speed"


def render_frames(run_dir: Path, times: list[float] | None = None, color_by: str = "auto") -> list[Path]:
    """Render the frames nearest to ``times`` (all frames if None) to ``run_dir/snapshots``.

    Coloured as :func:`colouring` says: the materials in the animations' palette with a legend
    of their names, or pressure [Pa] or speed [m/s] over one colour range for every frame of the
    run, so that snapshots compare (:mod:`multiphase_mps.animate`)."""
    os.environ.setdefault("PYVISTA_OFF_SCREEN", "true")
    os.environ.setdefault("VTK_DEFAULT_OPENGL_WINDOW", "vtkEGLRenderWindow")
    import pyvista as pv

    from .animate import add_material_legend, extent, frame_layers, materials_of, set_view
    from .output import read_frame, read_pvd

    run_dir = Path(run_dir)
    frames = read_pvd(run_dir)
    chosen = _nearest_frames(frames, times)
    snap = run_dir / "snapshots"
    snap.mkdir(exist_ok=True)
    summary = json.loads((run_dir / "summary.json").read_text())
    dim = summary.get("dim", 2)
    materials = materials_of(run_dir)
    by = colouring(materials, color_by)
    clim, _bounds = extent(run_dir, by)
    out = []
    for k in chosen:
        t, path = frames[k]
        p = pv.Plotter(off_screen=True, window_size=(1000, 700))
        for _name, pts, style in frame_layers(read_frame(path), by, materials, clim):
            if len(pts):
                p.add_points(pv.PolyData(pts), **style)
        if by == "material":
            add_material_legend(p, materials)
        p.add_text(f"{summary.get('scenario', '')}  t = {t:.3f} s", font_size=12)
        set_view(p, dim)
        name = snap / f"snapshot_{k:05d}_t{t:.3f}.png"
        p.screenshot(str(name))
        p.close()
        out.append(name)
    return out


def render_pile(run_dir: Path, key: str = "pile") -> Path | None:
    """PNG of the final frame with the pile's surface profile and fitted flanks (summary metrics)."""
    os.environ.setdefault("PYVISTA_OFF_SCREEN", "true")
    os.environ.setdefault("VTK_DEFAULT_OPENGL_WINDOW", "vtkEGLRenderWindow")
    import pyvista as pv

    from .output import read_frame, read_pvd

    run_dir = Path(run_dir)
    summary = json.loads((run_dir / "summary.json").read_text())
    pile = summary.get("metrics", {}).get(key)
    if not pile or summary.get("dim", 2) != 2:
        return None
    t, path = read_pvd(run_dir)[-1]
    f = read_frame(path)
    pts = f["points"]
    p = pv.Plotter(off_screen=True, window_size=(1200, 700))
    wall = f["is_boundary"] == 1
    p.add_points(pts[wall], color="gray", point_size=3)
    p.add_points(pv.PolyData(pts[~wall]), color="goldenrod", point_size=5, render_points_as_spheres=True)
    xs = np.array(pile["profile_x"], float)
    hs = np.array([np.nan if h is None else h for h in pile["profile_h"]], float)
    ok = np.isfinite(hs)
    if ok.sum() > 1:
        line = np.column_stack([xs[ok], np.zeros(ok.sum()), hs[ok]])
        p.add_mesh(pv.lines_from_points(line), color="black", line_width=2)
    labels = []
    for side in ("left", "right"):
        fit, ang = pile.get(f"fit_{side}"), pile.get(f"angle_{side}_deg")
        if not fit:
            continue
        slope, icpt = fit
        lo, hi = 0.2 * pile["stack_height"], 0.8 * pile["stack_height"]
        za = np.array([lo, hi])
        xa = (za - icpt) / slope
        p.add_mesh(pv.Line((xa[0], 0.0, za[0]), (xa[1], 0.0, za[1])), color="red", line_width=4)
        labels.append(f"{side} {ang:.1f} deg")
    mean = pile.get("angle_mean_deg")
    p.add_text(f"{summary.get('scenario', '')}  t = {t:.2f} s  angle of repose: "
               + (", ".join(labels) + (f", mean {mean:.1f} deg" if mean is not None else "")), font_size=11)
    p.view_xz()
    out = run_dir / "snapshots" / f"{key}_final.png"
    out.parent.mkdir(exist_ok=True)
    p.screenshot(str(out))
    p.close()
    return out


def render_populations(run_dir: Path, times: list[float] | None = None) -> list[Path]:
    """One PNG per chosen frame with a panel per material, that material highlighted (paper Fig. 12).

    In panel k the particles of material k are coloured, the other materials light grey and the
    walls dark grey, so each grain population's laminae can be read on their own. 2D only.
    """
    os.environ.setdefault("PYVISTA_OFF_SCREEN", "true")
    os.environ.setdefault("VTK_DEFAULT_OPENGL_WINDOW", "vtkEGLRenderWindow")
    import pyvista as pv

    from .output import read_frame, read_pvd

    run_dir = Path(run_dir)
    summary = json.loads((run_dir / "summary.json").read_text())
    mats = [m for m in summary.get("materials", []) if m.get("kind") != "wall"]
    if summary.get("dim", 2) != 2 or len(mats) < 2:
        return []
    frames = read_pvd(run_dir)
    snap = run_dir / "snapshots"
    snap.mkdir(exist_ok=True)
    colours = ["tab:red", "tab:blue", "tab:green", "tab:orange", "tab:purple", "tab:brown"]
    out = []
    for k in _nearest_frames(frames, times):
        t, path = frames[k]
        f = read_frame(path)
        pts = f["points"]
        wall = f["is_boundary"] == 1
        p = pv.Plotter(off_screen=True, shape=(len(mats), 1), window_size=(1000, 320 * len(mats)))
        for row, m in enumerate(mats):
            p.subplot(row, 0)
            mine = ~wall & (f["material"] == m["index"])
            others = ~wall & ~mine
            for sel, colour, size in ((wall, "dimgray", 2), (others, "lightgray", 3),
                                      (mine, colours[row % len(colours)], 4)):
                if sel.any():
                    p.add_points(pts[sel], color=colour, point_size=size)
            p.add_text(f"{m['name']}  t = {t:.3f} s", font_size=10)
            p.view_xz()
        name = snap / f"populations_{k:05d}_t{t:.3f}.png"
        p.screenshot(str(name))
        p.close()
        out.append(name)
    return out


def render_in_subprocess(run_dir: Path, times: list[float] | None, timeout: float = 600,
                         pile: str | None = None, populations: bool = False) -> tuple[bool, str]:
    """Render in a child process (a missing GL stack cannot crash the run); returns (ok, message).

    ``pile``: also draw the final pile with its fitted flanks from the summary metric of that name.
    ``populations``: also draw each material on its own (:func:`render_populations`).
    """
    args = [sys.executable, "-m", "multiphase_mps.render", str(run_dir)]
    if pile:
        args += ["--pile", pile]
    if populations:
        args += ["--populations"]
    if times:
        args += ["--times", ",".join(f"{t:g}" for t in times)]
    try:
        r = subprocess.run(args, capture_output=True, text=True, timeout=timeout)
    except subprocess.TimeoutExpired:
        return False, "rendering timed out"
    if r.returncode != 0:
        tail = (r.stderr or r.stdout).strip().splitlines()[-1:] or [f"exit code {r.returncode}"]
        return False, f"rendering failed (exit {r.returncode}): {tail[0]}; off-screen OpenGL needs " \
                      "libEGL/libGL (apt-get install libegl1 libgl1)"
    return True, r.stdout.strip()


def main(argv=None) -> int:
    import argparse

    ap = argparse.ArgumentParser(description=__doc__)
    ap.add_argument("run_dir")
    ap.add_argument("--times", default="")
    ap.add_argument("--color-by", default="auto", choices=("auto", "material", "pressure", "speed"))
    ap.add_argument("--pile", default="", help="summary metric holding a pile analysis to draw")
    ap.add_argument("--populations", action="store_true", help="also one panel per material")
    a = ap.parse_args(argv)
    times = [float(t) for t in a.times.split(",") if t] or None
    paths = render_frames(Path(a.run_dir), times, a.color_by)
    if a.populations:
        paths += render_populations(Path(a.run_dir), times)
    if a.pile:
        extra = render_pile(Path(a.run_dir), a.pile)
        if extra is not None:
            paths.append(extra)
    print(f"{len(paths)} snapshots in {Path(a.run_dir) / 'snapshots'}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
