"""--plot renders PNG snapshots off-screen (guarded: a missing GL stack segfaults, so probe in a child)."""
import subprocess
import sys

import pytest

from ..conftest import run_mps


def _can_render():
    code = ("import pyvista as pv; p=pv.Plotter(off_screen=True); "
            "p.add_points(pv.PolyData([[0.,0,0]])); p.screenshot(return_img=True)")
    try:
        return subprocess.run([sys.executable, "-c", code], capture_output=True, timeout=120).returncode == 0
    except subprocess.TimeoutExpired:
        return False


@pytest.mark.skipif(not _can_render(), reason="no off-screen OpenGL (apt-get install libegl1 libgl1)")
def test_plot_writes_snapshots(tmp_path):
    out = tmp_path / "run"
    r = run_mps(["run", "dam_break", "--out", str(out), "--set", "l0=0.01", "--set", "end_time=0.2",
                 "--set", "frame_dt=0.1", "--plot", "--quiet"])
    assert r.returncode == 0, r.stderr
    pngs = sorted((out / "snapshots").glob("*.png"))
    assert len(pngs) >= 2
    assert all(p.stat().st_size > 5000 for p in pngs)


@pytest.mark.skipif(not _can_render(), reason="no off-screen OpenGL (apt-get install libegl1 libgl1)")
def test_plot_of_a_mixture_draws_each_population_on_its_own(tmp_path):
    """lamination --plot: besides the snapshots, one populations_*.png per chosen time (Fig. 12);
    a one-material scene (the dam break above) gets none."""
    out = tmp_path / "run"
    r = run_mps(["run", "lamination", "--out", str(out), "--set", "l0=0.01", "--set", "end_time=0.1",
                 "--set", "frame_dt=0.05", "--plot", "--quiet"])
    assert r.returncode == 0, r.stderr
    panels = sorted((out / "snapshots").glob("populations_*.png"))
    assert len(panels) >= 1 and all(p.stat().st_size > 5000 for p in panels)
    single = tmp_path / "water"
    r = run_mps(["run", "dam_break", "--out", str(single), "--set", "l0=0.01", "--set", "end_time=0.05",
                 "--set", "frame_dt=0.05", "--plot", "--quiet"])
    assert r.returncode == 0, r.stderr
    assert not list((single / "snapshots").glob("populations_*.png"))


def test_snapshots_colour_a_one_material_scene_by_speed_and_a_mixture_by_material():
    """One colour for the only material would show nothing of the flow; --color-by still rules."""
    from multiphase_mps.render import colouring

    water = [{"name": "water", "index": 0}]
    mixture = water + [{"name": "grains_mu02", "index": 1}]
    assert colouring(water) == "speed"
    assert colouring(mixture) == "material"
    assert colouring(water, "pressure") == "pressure" and colouring(mixture, "speed") == "speed"
