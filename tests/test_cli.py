"""The command line: the output contract, bad input (exit 2, one line, nothing written), blow-ups."""
import json
import os
import subprocess
import sys
import xml.etree.ElementTree as ET
from pathlib import Path

import numpy as np
import pytest

from multiphase_mps.output import read_frame, read_pvd
from multiphase_mps.state import RunState

from .conftest import run_mps

COARSE = ["--set", "l0=0.01", "--set", "end_time=0.05", "--set", "frame_dt=0.02", "--quiet"]


def test_list_names_scenarios_and_materials():
    r = run_mps(["list", "--details"])
    assert r.returncode == 0
    for word in ("dam_break", "hydrostatic", "water", "fluid", "kinematic_viscosity"):
        assert word in r.stdout


def test_run_writes_the_output_contract(tmp_path):
    out = tmp_path / "run"
    r = run_mps(["run", "dam_break", "--out", str(out), *COARSE])
    assert r.returncode == 0, r.stderr
    frames = read_pvd(out)
    assert [round(t, 6) for t, _ in frames][:3] == [0.0, 0.02, 0.04] and frames[-1][0] == pytest.approx(0.05)
    f0 = read_frame(frames[0][1])
    f1 = read_frame(frames[-1][1])
    for k in ("id", "material", "velocity", "pressure", "is_boundary", "number_density", "free_surface"):
        assert k in f1
    assert f1["id"].dtype == np.int64 and f1["velocity"].shape[1] == 3
    assert np.all(f1["points"][:, 1] == 0.0)  # 2D: y = 0, z up
    # frame 0 carries the initial state's free surface (it read 0 everywhere): the column's top
    # row and its face, not its interior
    water0 = f0["is_boundary"] == 0
    top = water0 & (f0["points"][:, 2] > f0["points"][water0, 2].max() - 1e-9)
    assert f0["free_surface"][top].all() and 0 < f0["free_surface"][water0].mean() < 0.5
    s = json.loads((out / "summary.json").read_text())
    assert s["schema_version"] == 1 and s["status"] == "completed"
    # the gate (a wall removed at t = 0) is counted as built, not at the end
    start, end = s["particles_at_start"], s["particles"]
    assert start["water"] == end["water"] and start["total"] > end["total"]
    for key in ("project_version", "command_line", "scenario", "parameters", "materials", "particles",
                "steps", "simulated_time", "wall_time", "compile_time", "performance", "plan",
                "energy", "metrics"):
        assert key in s
    assert s["parameters"]["l0"] == {"value": 0.01, "unit": "m"}
    assert s["materials"][f1["material"][f1["is_boundary"] == 0][0]]["name"] == "water"
    assert s["particles"]["water"] == int(np.sum(f1["is_boundary"] == 0))
    # the gate is removed at t = 0: present in the first frame, gone in the last; ids stable
    assert len(f0["id"]) > len(f1["id"]) and set(f1["id"]) <= set(f0["id"])
    assert [t["key"] for t in s["plan"]["terms"]] == ["fluid.viscosity"]
    assert s["plan"]["terms"][0]["calls"] == s["steps"]
    assert "rms_Z_vs_koshizuka_oka_mps" in s["metrics"] and "front" in s["metrics"]
    assert (out / "plan.txt").read_text().startswith("plan:")


def _bad(tmp_path, args, field):
    out = tmp_path / "bad"
    r = run_mps(["run", *args, "--out", str(out), "--quiet"])
    lines = r.stderr.strip().splitlines()
    assert r.returncode == 2, r.stderr
    assert len(lines) == 1 and "Traceback" not in r.stderr
    assert lines[0].startswith("error: ") and field in lines[0]
    assert not out.exists()
    return lines[0]


@pytest.mark.parametrize("args, field", [
    (["nope"], "scenario"),
    (["dam_break", "--set", "material=granite"], "material"),
    (["dam_break", "--set", "colour=blue"], "colour"),
    (["dam_break", "--set", "l0=-0.01"], "l0"),
    (["dam_break", "--set", "l0=0"], "l0"),
    (["dam_break", "--set", "l0=abc"], "l0"),
    (["dam_break", "--set", "l0=0.05"], "l0"),          # too coarse for the 0.15 m column
    (["dam_break", "--set", "dt=0.01"], "dt"),           # past the Courant limit
    (["dam_break", "--set", "dim=4"], "dim"),
    (["dam_break", "--set", "column_width=0.7"], "column_width"),
    (["hydrostatic", "--set", "end_time=-1"], "end_time"),
    (["two_layer_hydrostatic", "--set", "density_ratio=5000"], "density_ratio"),
    (["two_layer_hydrostatic", "--set", "lower=grains_mu01"], "lower"),
    (["lamination", "--set", "populations=water,lamination_2000"], "populations"),
    (["lamination", "--set", "populations=foo,lamination_2000"], "populations"),
    (["lamination", "--set", "scaling=linear"], "scaling"),
    (["liquid_layering", "--set", "densities=abc"], "densities"),
    (["liquid_layering", "--set", "densities=4000,1"], "densities"),
    (["droplet", "--set", "material=water"], "material"),
    (["droplet", "--set", "sigma=-0.1"], "sigma"),
    (["sediment_into_water", "--set", "concentration=0.9"], "concentration"),
    (["sediment_into_water", "--set", "material=grains_mu02"], "material"),
    (["sediment_into_water", "--set", "fluid=sand_1mm"], "fluid"),
])
def test_bad_input_is_one_line_exit_2_nothing_written(tmp_path, args, field):
    line = _bad(tmp_path, args, field)
    assert "allowed" in line or "known" in line or "expected" in line or "has:" in line


@pytest.mark.parametrize("param, value, field", [
    ("density", "-1000.0", "density"),
    ("kinematic_viscosity", "-1e-6", "kinematic_viscosity"),
])
def test_bad_material_values(tmp_path, param, value, field):
    f = tmp_path / "m.toml"
    f.write_text(f'model = "fluid"\n[parameters]\n{param} = {value}\n')
    line = _bad(tmp_path, ["dam_break", "--set", f"material={f}"], field)
    assert "allowed" not in line or "(0" in line or "[0" in line


#: more of the bad-input suite, run in process (``cli.main``) since nothing may be computed:
#: (arguments, material files to write first {name: text}, the field the error must name)
MORE_BAD = [
    (["hydrostatic", "--set", "l0=1e-6"], {}, "l0"),                 # 4e10 particles
    (["hydrostatic", "--set", "seed=1.5"], {}, "seed"),              # wrong type
    (["hydrostatic", "--set", "jitter=0.5"], {}, "jitter"),
    (["hydrostatic", "--set", "courant=0"], {}, "courant"),
    (["hydrostatic", "--set", "courant=abc"], {}, "courant"),
    (["hydrostatic", "--set", "frame_dt=0"], {}, "frame_dt"),
    (["hydrostatic", "--set", "ppe_rtol=1"], {}, "ppe_rtol"),
    (["hydrostatic", "--set", "step_retries=-1"], {}, "step_retries"),
    (["hydrostatic", "--set", "step_retries=2.5"], {}, "step_retries"),  # wrong type
    (["hydrostatic", "--set", "dim=2.5"], {}, "dim"),
    (["hydrostatic", "--set", "end_time=1e9"], {}, "end_time"),
    (["hydrostatic", "--set", "dt=0"], {}, "dt"),
    (["hydrostatic", "--set", "settle_time=5"], {}, "settle_time"),
    (["hydrostatic", "--set", "water_height=0.4"], {}, "water_height"),   # above the walls
    (["hydrostatic", "--set", "width=0.001"], {}, "l0"),             # empty geometry
    (["hydrostatic", "--set", "l0"], {}, "--set"),                   # no value
    (["hydrostatic", "--set", "=3"], {}, "--set"),
    (["hydrostatic", "--set", "l0=0.02", "--set", "l0=0.01"], {}, "l0"),  # given twice
    (["hydrostatic", "--checkpoint-every", "0"], {}, "--checkpoint-every"),
    (["hydrostatic", "--checkpoint-every", "nan"], {}, "--checkpoint-every"),
    (["hydrostatic", "--max-steps", "-5"], {}, "--max-steps"),
    (["hydrostatic", "--max-steps", "0"], {}, "--max-steps"),
    (["dam_break", "--set", "material={folder}"], {}, "material"),     # a folder, not a file
    (["dam_break", "--set", "material={plasma}"], {"plasma": 'model = "plasma"\n'}, "model"),
    (["dam_break", "--set", "material={nomodel}"], {"nomodel": "[parameters]\ndensity = 1.0\n"}, "model"),
    (["dam_break", "--set", "material={colour}"],
     {"colour": 'model = "fluid"\n[parameters]\ncolour = 3\n'}, "colour"),
    (["dam_break", "--set", "material={heavy}"],
     {"heavy": 'model = "fluid"\n[parameters]\ndensity = "heavy"\n'}, "density"),
    (["cargo_dump", "--set", "material={rf}"],
     {"rf": 'model = "granular"\n[parameters]\ndensity = 2000.0\nr_f = 2.0\n'}, "r_f"),
    (["dam_break", "--set", "material=/nonexistent/m.toml"], {}, "material"),
    (["dam_break", "--set", "column_height=0.7"], {}, "column_height"),   # taller than the tank
    (["dam_break", "--set", "column_width=0"], {}, "column_width"),
    (["cargo_dump", "--set", "opening_width=0.3"], {}, "opening_width"),  # wider than the container
    (["cargo_dump", "--set", "container_width=2"], {}, "container_width"),  # outside the tank
    (["cargo_dump", "--set", "l0=0.2"], {}, "l0"),  # named container_width, a default, before
    # a 3D-only parameter given in 2D, where it would be ignored
    (["dam_break", "--set", "depth=0.05"], {}, "depth"),
    (["cargo_dump", "--set", "depth=0.2"], {}, "depth"),
    (["inclined_plane", "--set", "side_wall_friction=0"], {}, "side_wall_friction"),
    (["inclined_plane", "--set", "depth=0.05"], {}, "depth"),
    (["cargo_dump", "--set", "mu=-0.1"], {}, "mu"),
    (["cargo_dump", "--set", "material=water", "--set", "mu=0.3"], {}, "mu"),
    (["inclined_plane", "--set", "tilt_deg=90"], {}, "tilt_deg"),
    (["inclined_plane", "--set", "layer_depth=0.02"], {}, "l0"),     # under 10 grains deep
    (["lamination", "--set", "layers=0"], {}, "layers"),
    (["lamination", "--set", "uniform_density=0"], {}, "uniform_density"),
    (["lamination", "--set", "uniform_mu=11"], {}, "uniform_mu"),
    (["droplet", "--set", "radius=0"], {}, "radius"),
    (["droplet", "--set", "shape=triangle"], {}, "shape"),
    (["two_layer_hydrostatic", "--set", "lower_height=0"], {}, "lower_height"),
    (["sediment_into_water", "--set", "concentration=0"], {}, "concentration"),
    (["liquid_layering", "--set", "nu=-1"], {}, "nu"),
    (["lamination", "--set", "overburden=upward"], {}, "overburden"),
    # the PPE's pressure as the grains' load is for dry grains only (materials/granular.py)
    (["sediment_into_water", "--set", "material={wetsand}"],
     {"wetsand": 'model = "granular"\n[parameters]\ndensity = 2650.0\ngrain_diameter = 0.001\n'
                 'overburden = "pressure"\n'}, "overburden"),
    # ... and a choice for every granular material of the scene
    (["lamination", "--set", "populations=lamination_4000,{pressand}"],
     {"pressand": 'model = "granular"\n[parameters]\ndensity = 2000.0\noverburden = "pressure"\n'},
     "overburden"),
]


@pytest.mark.parametrize("args, files, field", MORE_BAD, ids=[" ".join(a[0][1:] or a[0]) for a in MORE_BAD])
def test_more_bad_input_in_process(tmp_path, capsys, args, files, field):
    from multiphase_mps.cli import main

    paths = {"folder": tmp_path}
    for name, text in files.items():
        paths[name] = tmp_path / f"{name}.toml"
        paths[name].write_text(text)
    out = tmp_path / "bad"
    code = main(["run", *[a.format(**paths) for a in args], "--out", str(out), "--quiet"])
    err = capsys.readouterr().err.strip().splitlines()
    assert code == 2 and len(err) == 1 and err[0].startswith("error: ") and field in err[0], err
    assert "Traceback" not in err[0] and not out.exists()


@pytest.mark.parametrize("args", [["run", "dam_break", "--max-steps", "abc"],
                                  ["run", "dam_break", "--no-such-option"], []],
                         ids=["wrong type", "unknown option", "no command"])
def test_what_argparse_refuses_is_one_line_too(tmp_path, args):
    r = run_mps([*args, "--out", str(tmp_path / "bad")] if args else [])
    lines = r.stderr.strip().splitlines()
    assert r.returncode == 2 and len(lines) == 1 and lines[0].startswith("error: "), r.stderr
    assert "--help" in lines[0] and not (tmp_path / "bad").exists()


def test_malformed_material_file(tmp_path):
    f = tmp_path / "m.toml"
    f.write_text("model = \n")
    _bad(tmp_path, ["dam_break", "--set", f"material={f}"], "TOML")


def test_used_or_unwritable_output_folder(tmp_path):
    used = tmp_path / "used"
    used.mkdir()
    (used / "keep.txt").write_text("mine")
    r = run_mps(["run", "dam_break", "--out", str(used), *COARSE])
    assert r.returncode == 2 and "--out" in r.stderr and "overwrite" in r.stderr
    assert (used / "keep.txt").read_text() == "mine" and len(list(used.iterdir())) == 1
    if os.geteuid() != 0:  # root writes anywhere
        ro = tmp_path / "ro"
        ro.mkdir()
        ro.chmod(0o500)
        r = run_mps(["run", "dam_break", "--out", str(ro / "x"), *COARSE])
        assert r.returncode == 2 and "--out" in r.stderr
    blocker = tmp_path / "file"
    blocker.write_text("x")
    r = run_mps(["run", "dam_break", "--out", str(blocker / "x"), *COARSE])
    assert r.returncode == 2 and "--out" in r.stderr
    # a folder the system will not let anyone create (root passes the permission checks there)
    if os.path.isdir("/proc/self"):
        r = run_mps(["run", "dam_break", "--out", "/proc/mps_no_such/x", *COARSE])
        assert r.returncode == 2 and "--out" in r.stderr and "Traceback" not in r.stderr


def test_overwrite_replaces_a_run_only(tmp_path):
    """--overwrite empties the folder: a folder of the user's own files is refused, not wiped."""
    mine = tmp_path / "mine"
    (mine / "sub").mkdir(parents=True)
    (mine / "notes.txt").write_text("field notes")
    (mine / "sub" / "survey.csv").write_text("x,z\n")
    r = run_mps(["run", "dam_break", "--out", str(mine), "--overwrite", *COARSE])
    assert r.returncode == 2 and "--out" in r.stderr and "summary.json" in r.stderr, r.stderr
    assert (mine / "notes.txt").read_text() == "field notes"
    assert (mine / "sub" / "survey.csv").exists() and len(list(mine.iterdir())) == 2


def test_unstable_run_stops_with_diagnostic_and_keeps_its_state(tmp_path):
    out = tmp_path / "blow"
    r = run_mps(["run", "dam_break", "--out", str(out), "--set", "l0=0.01", "--set", "dt=0.02",
                 "--unsafe-dt", "--set", "end_time=1", "--set", "frame_dt=0.02", "--quiet"])
    assert r.returncode == 3, (r.stdout, r.stderr)
    # --quiet silences the log, not the error: the diagnostic's line is on stderr
    assert "error: unstable at step" in r.stderr and "limit:" in r.stderr, r.stderr
    s = json.loads((out / "summary.json").read_text())
    d = s["diagnostic"]
    assert s["status"] == "unstable" and d["step"] >= 1 and d["time"] > 0
    assert d["check"] in ("speed", "domain", "wall", "nan", "ppe", "number_density", "courant") \
        and d["limit"]
    assert d["check"] == "ppe" or d["particle_ids"]
    assert (out / "frames" / "frame_00000.vtp").exists()
    last = RunState.load(out / "last_good_state.npz")
    assert last.step == d["step"] - 1 and np.all(np.isfinite(last.arrays["x"]))
    ET.parse(out / "frames.pvd")  # still a valid series


SCENARIO_SCRIPTS = sorted(p for p in (Path(__file__).resolve().parent.parent / "scenarios").glob("*.py")
                          if "script_main(NAME)" in p.read_text())


@pytest.mark.parametrize("script", SCENARIO_SCRIPTS, ids=[p.stem for p in SCENARIO_SCRIPTS])
def test_a_scenario_file_runs_as_a_script(tmp_path, script):
    """README "Running": ``python scenarios/NAME.py --set ...`` is ``mps run NAME --set ...``
    (each file imports its siblings by the installed package's name, so it runs as a script)."""
    out = tmp_path / "bad"
    r = subprocess.run([sys.executable, str(script), "--set", "no_such_parameter=1", "--out", str(out)],
                       capture_output=True, text=True, timeout=300, cwd=tmp_path)
    lines = r.stderr.strip().splitlines()
    assert r.returncode == 2 and len(lines) == 1 and "no_such_parameter" in lines[0], r.stderr
    assert not out.exists()


def test_the_script_form_runs_a_scenario(tmp_path):
    out = tmp_path / "run"
    script = Path(__file__).resolve().parent.parent / "scenarios" / "dam_break.py"
    r = subprocess.run([sys.executable, str(script), "--out", str(out), *COARSE], capture_output=True,
                       text=True, timeout=600, cwd=tmp_path)
    assert r.returncode == 0, r.stderr
    assert json.loads((out / "summary.json").read_text())["status"] == "completed"


def test_a_materials_path_that_is_not_a_folder_is_named(tmp_path, monkeypatch, capsys):
    """A mistyped MPS_MATERIALS_PATH would otherwise surface as an "unknown material"."""
    from multiphase_mps.cli import main

    monkeypatch.setenv("MPS_MATERIALS_PATH", str(tmp_path / "no_such_folder"))
    code = main(["run", "dam_break", "--out", str(tmp_path / "run"), "--quiet"])
    err = capsys.readouterr().err.strip().splitlines()
    assert code == 2 and len(err) == 1 and err[0].startswith("error: MPS_MATERIALS_PATH"), err
    assert not (tmp_path / "run").exists()


def test_list_with_a_bad_material_file_is_one_error_line(tmp_path, monkeypatch, capsys):
    """`mps list` reads every definition before it prints: a broken file in MPS_MATERIALS_PATH is
    one error line naming it (exit 2), not a list cut off after its scenarios."""
    from multiphase_mps.cli import main

    (tmp_path / "broken.toml").write_text("model = \n")
    monkeypatch.setenv("MPS_MATERIALS_PATH", str(tmp_path))
    code = main(["list"])
    out, err = capsys.readouterr()
    assert code == 2 and out == "" and len(err.strip().splitlines()) == 1
    assert "broken.toml" in err and "TOML" in err


@pytest.mark.parametrize("scenario, sets", [
    ("cargo_dump", {"dim": "3", "l0": "0.03"}),           # opening 0.015, tank depth 0.0125
    ("two_layer_hydrostatic", {"dim": "3", "l0": "0.02"}),  # 0.1 m / 6 = 0.016666...
    ("inclined_plane", {"dim": "3", "periodic": "true", "l0": "0.02"}),
], ids=["cargo_dump_3d", "two_layer_3d", "inclined_plane_periodic_3d"])
def test_a_too_coarse_l0_names_the_bound_that_runs(scenario, sets):
    """The l0 error names the tightest of the scene's bounds, rounded down, so that the printed
    value itself is accepted (before: the first bound that failed, then the next on retry; and
    0.1 / 6 printed as 0.01667, which was refused)."""
    import re

    from multiphase_mps import InputError
    from multiphase_mps.run import prepare

    with pytest.raises(InputError) as e:
        prepare(scenario, sets)
    assert e.value.field == "l0"
    bound = re.search(r"allowed \(0, ([0-9.e-]+)\] m", e.value.message).group(1)
    prepare(scenario, {**sets, "l0": bound})  # builds the scene: no error
