"""mps paper: the paper's studies through mps sweep, figures and the Markdown report.

The report here is built with the hidden ``tiny`` preset (the coarsest l0 each scene allows,
0.15 s: about a second a run, 15 runs on 2 workers) so that the whole pipeline runs in the
default lane: every sweep, every figure, the report's numbers against a single run of the same
settings, a re-run that reuses the finished runs, and a failed run. The paper preset is only
resolved (particle counts through ``prepare``), never run.
"""
import json
import os
import re
import shutil

import numpy as np
import pytest

from multiphase_mps import cli
from multiphase_mps.paper import (PRESETS, REPORT, REPORT_JSON, STUDIES, SWEEPS, build_paper,
                                  chart_matplotlib, plan)

from .conftest import run_mps
from .scenarios.test_render import _can_render

needs_gl = pytest.mark.skipif(not _can_render(), reason="no off-screen OpenGL (apt-get install libegl1 libgl1)")
PNG_MAGIC = b"\x89PNG\r\n\x1a\n"
#: every figure of the paper the report must draw (issue 7)
FIGURES = ("Fig. 3", "Fig. 5", "Fig. 6a", "Fig. 6b", "Fig. 7", "Fig. 8a", "Fig. 10", "Fig. 11",
           "Fig. 12", "Fig. 13", "Fig. 14")


def _quiet(*a, **k):
    return None


def _valid_png(path):
    from PIL import Image

    data = path.read_bytes()
    assert data[:8] == PNG_MAGIC, path
    with Image.open(path) as im:
        im.verify()
    with Image.open(path) as im:
        assert im.size[0] > 100 and im.size[1] > 100, (path, im.size)
        assert len(np.unique(np.asarray(im.convert("L")))) > 2, f"{path} is blank"


@pytest.fixture(scope="module")
def tiny(tmp_path_factory):
    out = tmp_path_factory.mktemp("paper") / "report"
    res = build_paper(out, "tiny", workers=2, progress=False, log=_quiet)
    return out, res


@needs_gl
def test_report_lists_every_figure_and_each_is_a_png(tiny):
    out, res = tiny
    assert res.exit_code == 0 and not res.failed and not res.missing_figures
    text = (out / REPORT).read_text()
    assert "TINY TEST PRESET, NOT THE PAPER'S RESOLUTION" in text
    for fig in FIGURES:
        assert f"**{fig}**" in text, fig
    listed = re.findall(r"!\[[^\]]*\]\(([^)]+)\)", text)
    meta = json.loads((out / REPORT_JSON).read_text())
    drawn = [f["file"] for f in meta["figures"] if f["drawn"]]
    assert sorted(listed) == sorted(drawn) and len(listed) == len(set(listed))
    assert {f["figure"] for f in meta["figures"]} == set(FIGURES)
    assert all(f["drawn"] for f in meta["figures"])
    for name in listed:
        assert (out / name).parent == out  # beside the report
        _valid_png(out / name)
    # Fig. 3: water and grains at 0.1 s and the end; Figs. 5 and 7: four materials each
    assert any(re.fullmatch(r"fig03_water_t0\.10\.png", n) for n in listed)
    assert len([n for n in listed if n.startswith("fig05_")]) == 4 + 3  # snapshots + 3 piles
    assert len([n for n in listed if n.startswith("fig07_")]) == 4 + 3


def test_every_run_went_through_the_sweeps(tiny):
    out, res = tiny
    assert list(res.rows) == [s.scenario for s in STUDIES]
    for study in STUDIES:
        table = json.loads((out / SWEEPS / study.scenario / "sweep.json").read_text())
        assert table["grid"] == study.grid and table["sets"] == PRESETS["tiny"].sets[study.scenario]
        n = 1
        for values in study.grid.values():
            n *= len(values)
        assert len(table["runs"]) == n
        for row in table["runs"]:
            assert row["status"] == "completed" and row["action"] == "run"
            assert row["numba_threads"] == 1  # one cluster of single-threaded workers for all
    workers = {r["worker"] for rows in res.rows.values() for r in rows}
    assert len(workers) == 2


def _row_of(text, first_cells):
    """The cells of the Markdown table row that starts with ``first_cells``."""
    for line in text.splitlines():
        cells = [c.strip() for c in line.strip().strip("|").split("|")]
        if cells[:len(first_cells)] == list(first_cells):
            return cells
    raise AssertionError(f"no row {first_cells}")


def test_report_numbers_are_those_of_the_single_runs(tiny, tmp_path):
    """A run of the report made alone with `mps run` and the same settings gives the numbers
    the report prints (read from its summary.json, formatted the same way)."""
    out, _ = tiny
    text = (out / REPORT).read_text()
    values = json.loads((out / REPORT_JSON).read_text())["values"]
    cases = [("cargo_dump", "material=grains_mu01,drop_height=0.17", "max_speed",
              ("mu 0.1", "0.17"), -1),
             ("dam_break", "material=water", "rms_Z_vs_koshizuka_oka_mps", None, None)]
    for scenario, run, metric, row_start, column in cases:
        entry = next(v for v in values if v["scenario"] == scenario and v["run"] == run
                     and v["metric"] == metric)
        sets = dict(PRESETS["tiny"].sets[scenario])
        sets.update(kv.split("=", 1) for kv in run.split(","))
        single = tmp_path / run
        args = ["run", scenario, "--out", str(single), "--quiet"]
        args += [a for k, v in sets.items() for a in ("--set", f"{k}={v}")]
        r = run_mps(args, env={"NUMBA_NUM_THREADS": "1"})
        assert r.returncode == 0, r.stderr
        s = json.loads((single / "summary.json").read_text())
        assert s["metrics"][metric] == entry["value"]
        assert isinstance(entry["value"], float) and entry["value"] > 0
        if row_start:
            assert _row_of(text, row_start)[column] == entry["text"]
        else:
            assert f"| {entry['text']} |" in text
        assert entry["text"] == f"{s['metrics'][metric]:.3g}"


def test_a_second_call_reuses_the_finished_runs(tiny, tmp_path):
    out, res = tiny
    again = tmp_path / "again"
    shutil.copytree(out, again)
    res2 = build_paper(again, "tiny", progress=False, log=_quiet, only=["dam_break"])
    assert [r["action"] for r in res2.rows["dam_break"]] == ["skipped", "skipped"]
    old = [v for v in json.loads((out / REPORT_JSON).read_text())["values"] if v["section"] == "dam_break"]
    new = json.loads((again / REPORT_JSON).read_text())["values"]
    assert new == old
    # another preset into the same folder is refused before anything runs
    with pytest.raises(cli.InputError, match="tiny"):
        build_paper(again, "quick", progress=False, log=_quiet)


def test_a_failed_run_is_reported_and_the_rest_is_written(tmp_path):
    """dt = 3.7 ms is past the viscous limit of nu = 1e-2 at l0 = 1.5 cm (3.556 ms: refused, bad
    input) and within that of nu = 1e-6: one run fails, the other completes, the report says which.
    (4 ms, 0.84 of the Courant-1 step, was used before; there the nu = 1e-6 run is marginal with or
    without the buoyancy correction: it stops on the Courant check at 4.2 and 4.5 ms without it.)"""
    out = tmp_path / "report"
    res = build_paper(out, "tiny", workers=2, progress=False, log=_quiet, only=["liquid_layering"],
                      extra_sets={"liquid_layering": {"dt": "0.0037"}})
    assert res.exit_code == 1 and res.failed == ["liquid_layering/nu=1e-2"]
    text = (out / REPORT).read_text()
    assert "1 failed" in text
    assert _row_of(text, ["case 1, nu 1e-2 (mud-like)"])[1] == "failed"
    assert _row_of(text, ["case 2, nu 1e-6 (water-like)"])[1] in ("yes", "no")
    assert "`nu=1e-2`: failed: dt: got 0.0037 s, past its stability limit" in text
    assert "not drawn (run failed: dt: got 0.0037 s" in text
    assert "**Fig. 14**" in text


def test_paper_preset_has_the_papers_particle_counts():
    """Not run: the resolved settings of every run of `mps paper` without --quick."""
    items = plan("paper")
    assert len(items) == 2 + 8 + 3 + 2
    counts = {(i["scenario"], i["run"]): i for i in items}
    water, grains = counts["dam_break", "material=water"], counts["dam_break", "material=grains_mu02"]
    assert water["particles"]["water"] == 4232 and water["end_time"] == 10.0    # paper: ~4,300
    assert grains["particles"]["grains_mu02"] == 1800 and grains["end_time"] == 10.0  # paper: 1,800
    for i in items:
        if i["scenario"] == "dam_break":
            continue
        material = sum(v for k, v in i["particles"].items() if k not in ("wall", "dummy", "total"))
        assert material == 2982  # paper: 2,938
        assert i["l0"] == pytest.approx(0.2 / 42)
        assert i["end_time"] == {"cargo_dump": 5.0, "lamination": 15.0, "liquid_layering": 10.0}[i["scenario"]]
    quick = plan("quick")
    assert [(i["scenario"], i["run"]) for i in quick] == [(i["scenario"], i["run"]) for i in items]
    assert all(i["l0"] == 0.01 for i in quick)


@needs_gl
def test_charts_without_matplotlib_are_drawn_by_pyvista(tmp_path):
    """Where matplotlib is not installed the line charts come from pyvista's off-screen charts
    (in the rendering child): each back end draws the same spec into a valid PNG."""
    from multiphase_mps.paper import Report, _preset, draw

    spec = {"title": "angle against mu", "xlabel": "mu", "ylabel": "angle [deg]", "xlim": [0, 0.4],
            "series": [{"kind": "line", "x": [0, 0.2, 0.4], "y": [0, 11.3, 21.8], "label": "Eq. 12",
                        "dash": True, "color": "#000000"},
                       {"kind": "points", "x": [0.1], "y": [22.3], "label": "paper", "marker": "*",
                        "color": "#2ca02c"},
                       {"kind": "points+line", "x": [0.1, 0.2], "y": [25.0, float("nan")],
                        "label": "ours", "marker": "o", "color": "#1f77b4"}]}
    rep = Report(tmp_path, _preset("tiny"))
    panel = rep.chart(spec, "by_pyvista", "chart")
    rep.figure("Fig. X", "test", [("", [panel])])
    draw(rep, chart_backend="pyvista", log=_quiet)
    assert panel.drawn, panel.reason
    _valid_png(tmp_path / "by_pyvista.png")
    chart_matplotlib(spec, tmp_path / "by_matplotlib.png")
    _valid_png(tmp_path / "by_matplotlib.png")


def test_cli_bad_input_and_dry_run(tmp_path, capsys):
    out = tmp_path / "p"
    assert cli.main(["paper", "--out", str(out), "--workers", "x"]) == 2
    assert cli.main(["paper", "--out", str(out), "--workers", "0"]) == 2
    assert cli.main(["paper", "--out", str(out), "--workers", "2", "--scheduler", "tcp://127.0.0.1:1"]) == 2
    err = capsys.readouterr().err
    assert err.count("error: --workers") == 3
    assert not out.exists()
    (tmp_path / "file").write_text("x")
    assert cli.main(["paper", "--out", str(tmp_path / "file")]) == 2
    assert cli.main(["paper", "--quick", "--dry-run"]) == 0
    printed = capsys.readouterr().out
    assert printed.count("\n    mps run ") == 15 and "water 450" in printed
    assert os.path.isfile(tmp_path / "file")
