"""The settling benchmark (``benchmarks/settling.py``, multiphase issue): its case list and table,
and one tiny case end to end (the settling figures themselves are judged by the slow lane)."""
import json
import subprocess
import sys

from tests.benchmark_scripts import load_script, script_path


def test_cases_are_suspensions_one_factor_from_the_base():
    settling = load_script("settling")
    base = settling.CASES["base (l0 5 mm, C 0.2, c 0.1)"]
    assert base == {"l0": "0.005"}
    allowed = {"l0", "courant", "concentration", "mu"}
    assert all(set(sets) <= allowed for sets in settling.CASES.values())


def test_table_prints_a_dash_where_a_figure_is_missing():
    settling = load_script("settling")
    rows = {"a": {"dt_mean": 5e-4, "concentration": 0.1, "w_richardson_zaki": 0.1, "w_measured": 0.09,
                  "relative_error": -0.1, "w_interior": None, "wall_time_s": 3.0}}
    lines = settling.table(rows).splitlines()
    assert len(lines) == 2 and len(lines[1]) == len(lines[0])  # the columns stay aligned
    assert "-10.0 %" in lines[1] and " - " in lines[1]


def test_unknown_case_is_refused(tmp_path):
    out = subprocess.run([sys.executable, str(script_path("settling")), "--cases", "no such case",
                          "--json", str(tmp_path / "s.json")], capture_output=True, text=True)
    assert out.returncode == 2 and "unknown case" in out.stderr
    assert not (tmp_path / "s.json").exists()


def test_one_coarse_case_runs_end_to_end():
    """The suspension at l0 = 1 cm for 0.3 s through the script's own fresh-process measurement."""
    settling = load_script("settling")
    r = settling.measure_in_process({"l0": "0.01"}, 0.3)
    assert r["status"] == "completed", r
    assert r["steps"] > 0 and 0 < r["dt_mean"] < 0.01
    assert r["concentration"] > 0 and r["w_richardson_zaki"] > 0
    json.dumps(r)  # a JSON record


def test_stage_support_attributes_each_velocity_change_to_its_stage():
    """A coarse suspension (l0 = 1 cm), 0.05 to 0.25 s: gravity comes out as exactly -g for grains
    and water alike (the wrappers sit where the step applies it), the buoyancy correction acts on
    the heavy grains only and downwards (the pair density pushes an immersed grain up too hard,
    README, Multiphase), and the drag holds the settling grains up while its reaction
    pushes the water down. The integrator's functions are restored afterwards."""
    import multiphase_mps.integrator as integ

    settling = load_script("settling")
    before = integ._predict
    r = settling.stage_support({"l0": "0.01"}, t_from=0.05, t_to=0.25)
    assert integ._predict is before
    assert r["steps"] > 10
    for ph in ("grain", "water"):
        assert abs(r[f"{ph}_gravity"] + 9.81) < 1e-9
    assert r["water_buoyancy"] == 0.0 and r["grain_buoyancy"] < 0.0
    assert r["grain_w"] < 0.0 < r["water_w"]  # the grains settle, the water rises
    assert r["grain_drag"] > 0.0 > r["water_drag"]
    assert "grain_friction" in r and "drag" in settling.stage_table(r)
