"""mps animate: a GIF or MP4 of every frame of a run (rendered in a child process, guarded as the
snapshots are: a missing GL stack segfaults, so the rendering tests skip without one)."""
import imageio.v2 as iio2
import imageio.v3 as iio
import numpy as np
import pytest

from multiphase_mps import cli
from multiphase_mps.animate import WINDOW, animate_in_subprocess, extent, scalars
from multiphase_mps.output import read_frame, read_pvd
from multiphase_mps.run import simulate

from .scenarios.test_render import _can_render

needs_gl = pytest.mark.skipif(not _can_render(), reason="no off-screen OpenGL (apt-get install libegl1 libgl1)")


@pytest.fixture(scope="module")
def tiny_run(tmp_path_factory):
    """Three frames (t = 0, 0.02, 0.04 s) of the coarse cargo dump: the grains start to fall."""
    out = tmp_path_factory.mktemp("animate") / "run"
    res = simulate("cargo_dump", {"l0": "0.015", "end_time": "0.04", "frame_dt": "0.02"}, out,
                   progress=False, log=lambda *a, **k: None)
    assert res.status == "completed"
    return out


@needs_gl
def test_animate_writes_a_gif_with_every_frame(tiny_run, capsys):
    gif = tiny_run / "speed.gif"
    assert cli.main(["animate", str(tiny_run), "--by", "speed", "--out", str(gif), "--fps", "5"]) == 0
    assert capsys.readouterr().out.strip() == f"3 frames coloured by speed in {gif}"
    images = iio.imread(gif, index=None)
    assert images.shape == (len(read_pvd(tiny_run)), WINDOW[1], WINDOW[0], 3) and len(images) == 3
    assert iio.immeta(gif, index=0)["duration"] == 200  # ms, 5 frames per second
    # below the title line: the grains at rest in the first frame, falling faster in each later one
    body = images[:, 40:].astype(int)
    assert all(np.abs(body[k + 1] - body[k]).mean() > 0.1 for k in range(len(images) - 1))
    # the particles are drawn, not just the walls: more than grey and white in the picture
    assert len(np.unique(images[-1].reshape(-1, 3), axis=0)) > 10


@needs_gl
def test_animate_writes_an_mp4_by_default(tiny_run):
    assert cli.main(["animate", str(tiny_run)]) == 0
    reader = iio2.get_reader(tiny_run / "animation_material.mp4")
    try:
        assert reader.count_frames() == 3 and reader.get_meta_data()["size"] == WINDOW
    finally:
        reader.close()


def test_one_colour_range_and_one_camera_for_the_whole_run(tiny_run):
    frames = [read_frame(p) for _, p in read_pvd(tiny_run)]
    pts = np.concatenate([f["points"] for f in frames])
    whole = tuple(v for a, b in zip(pts.min(axis=0), pts.max(axis=0)) for v in (a, b))
    for by in ("speed", "pressure"):
        (lo, hi), bounds = extent(tiny_run, by)
        values = np.concatenate([scalars(f, by) for f in frames])
        assert (lo, hi) == (values.min(), values.max()) and hi > lo
        assert bounds == whole
    assert extent(tiny_run, "speed")[0][0] == 0.0  # the first frame is at rest
    assert extent(tiny_run, "material") == (None, whole)  # a fixed colour per material


def test_a_crashing_renderer_is_one_error_line_not_a_crash(tiny_run, tmp_path, monkeypatch, capsys):
    """What a machine without OpenGL does (a segfault at the first render), through a stand-in."""
    fake = tmp_path / "python"
    fake.write_text("#!/bin/sh\nkill -SEGV $$\n")
    fake.chmod(0o755)
    monkeypatch.setattr("sys.executable", str(fake))
    ok, msg = animate_in_subprocess(tiny_run, "material", tmp_path / "a.gif", 10.0)
    assert not ok and "exit -11" in msg and "libegl1" in msg
    assert cli.main(["animate", str(tiny_run), "--out", str(tmp_path / "a.gif")]) == 1
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and err[0].startswith("error: animation failed (exit -11)")
    assert not (tmp_path / "a.gif").exists()


def _part_of(run, tmp_path, summary: bool, frames: bool):
    """A folder with the run's frames.pvd and, as asked, its summary.json and frames."""
    part = tmp_path / "part"
    part.mkdir()
    (part / "frames.pvd").write_text((run / "frames.pvd").read_text())
    if summary:
        (part / "summary.json").write_text((run / "summary.json").read_text())
    if frames:
        (part / "frames").symlink_to(run / "frames")
    return [str(part)]


@pytest.mark.parametrize("args, field, words", [
    (lambda run, tmp: [str(tmp / "nowhere")], "DIR", "no frames.pvd"),
    (lambda run, tmp: [str(tmp)], "DIR", "no frames.pvd"),
    (lambda run, tmp: _part_of(run, tmp, summary=False, frames=True), "DIR", "no summary.json"),
    (lambda run, tmp: _part_of(run, tmp, summary=True, frames=False), "DIR", "3 frames listed"),
    (lambda run, tmp: [str(run), "--by", "colour"], "--by", "material, pressure, speed"),
    (lambda run, tmp: [str(run), "--out", str(tmp / "a.avi")], "--out", ".gif or .mp4"),
    (lambda run, tmp: [str(run), "--out", str(tmp / "no" / "a.gif")], "--out", "not a writable folder"),
    (lambda run, tmp: [str(run), "--fps", "0"], "--fps", "(0, 120]"),
    (lambda run, tmp: [str(run), "--fps", "fast"], "--fps", "cannot read 'fast'"),
])
def test_bad_animate_input_is_one_line_exit_2_nothing_written(tiny_run, tmp_path, capsys, args, field,
                                                              words):
    before = sorted(p.name for p in tiny_run.iterdir())
    assert cli.main(["animate", *args(tiny_run, tmp_path)]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and err[0].startswith(f"error: {field}: ") and words in err[0], err
    assert sorted(p.name for p in tiny_run.iterdir()) == before
    assert not list(tmp_path.rglob("*.gif")) and not list(tmp_path.rglob("*.avi"))

