"""mps sweep: a grid of runs on Dask (a local cluster of 2 workers, or a separately started
scheduler), the table, skipping what is complete, failed runs, resuming partial ones, bad input.

The runs are the cargo dump at its coarsest resolution (l0 = 1.5 cm: 4 particles across the
opening) for 0.04 s: about a second each once numba's cache is warm.
"""
import contextlib
import csv
import io
import json
import os
import subprocess
import sys
import time

import distributed  # noqa: F401  (loads dask's distributed defaults before any dask.config.set)
import pytest

from multiphase_mps import cli
from multiphase_mps.run import simulate
from multiphase_mps.sweep import (TABLE_CSV, TABLE_JSON, flatten_metrics, parse_grid, plan_runs,
                                  read_table, run_name, run_sweep)

from .conftest import run_mps

COARSE = {"l0": "0.015", "end_time": "0.04", "frame_dt": "0.02"}
GRID = {"mu": ["0.1", "0.3"], "drop_height": ["0.17", "0.34"]}


def _quiet(*a, **k):
    return None


def _summary(run_dir):
    return json.loads((run_dir / "summary.json").read_text())


def _assert_row_is_its_summary(row, run_dir, values):
    """The row holds the run's parameters, and its metrics are those of the run's summary.json."""
    s = _summary(run_dir)
    assert s["scenario"] == "cargo_dump" and s["status"] == "completed"
    assert s["overrides"] == {**COARSE, **values}
    for name, value in values.items():
        assert row[name] == value
        assert s["parameters"][name]["value"] == pytest.approx(float(value))
    metrics = flatten_metrics(s["metrics"])
    assert metrics and all(k.startswith("metrics.") for k in metrics)
    assert {k: row[k] for k in metrics} == metrics
    assert row["steps"] == s["steps"] and row["simulated_time"] == pytest.approx(0.04)
    assert row["wall_time_s"] == pytest.approx(s["wall_time"] + s["compile_time"])
    # what the run reported without stopping, and the bulk's drift (None: no bulk measured)
    assert row["warnings"] == " ".join(w["check"] for w in s["warnings"])
    assert row["bulk_volume_drift"] == s["bulk_volume"].get("drift")


@pytest.fixture(scope="module")
def two_by_two(tmp_path_factory):
    out = tmp_path_factory.mktemp("sweep") / "cargo"
    rows = run_sweep("cargo_dump", GRID, COARSE, out, workers=2, progress=False, log=_quiet)
    return out, rows


def test_two_by_two_sweep_on_two_workers_writes_the_table(two_by_two):
    out, rows = two_by_two
    combos = [("0.1", "0.17"), ("0.1", "0.34"), ("0.3", "0.17"), ("0.3", "0.34")]
    assert [(r["mu"], r["drop_height"]) for r in rows] == combos
    assert [r["run"] for r in rows] == [f"mu={m},drop_height={d}" for m, d in combos]
    for r in rows:
        assert (r["status"], r["exit_code"], r["action"], r["error"]) == ("completed", 0, "run", None)
        assert r["numba_threads"] == 1  # one numba thread per worker process
        _assert_row_is_its_summary(r, out / r["run"], {"mu": r["mu"], "drop_height": r["drop_height"]})
    assert len({r["worker"] for r in rows}) == 2
    # each run was built with its own values: the container floor of the high drop is 0.17 m higher
    low, high = ([min(lo[-1] for lo, _ in w["solids"]) for w in _summary(out / rows[k]["run"])
                  ["geometry"]["walls"] if w["name"] == "container"][0] for k in (0, 1))
    assert high - low == pytest.approx(0.17)
    assert read_table(out) == rows
    header = json.loads((out / TABLE_JSON).read_text())
    assert header["grid"] == GRID and header["sets"] == COARSE and header["counts"] == {"completed": 4}
    with open(out / TABLE_CSV) as fh:
        table = list(csv.DictReader(fh))
    assert [t["run"] for t in table] == [r["run"] for r in rows]
    for t, r in zip(table, rows):
        assert t["status"] == "completed" and t["error"] == ""
        for key in ("metrics.fraction_in_container", "metrics.max_speed", "metrics.pile.stack_height"):
            assert float(t[key]) == r[key]


def test_a_second_invocation_skips_the_complete_runs(two_by_two):
    out, first = two_by_two
    stamps = {p: p.stat().st_mtime_ns for p in out.rglob("*") if p.is_file() and p.parent != out}
    log = []
    again = run_sweep("cargo_dump", GRID, COARSE, out, workers=2, progress=False, log=log.append)
    assert [r["action"] for r in again] == ["skipped"] * 4
    assert not any("Dask workers" in line for line in log)  # no cluster was started
    assert "4 runs" in log[0] and "4 already complete" in log[0]
    assert {p: p.stat().st_mtime_ns for p in stamps} == stamps  # no run folder was touched
    keep = ("run", "mu", "drop_height", "status", "exit_code", "wall_time_s", "steps")
    assert [{k: r[k] for k in keep} for r in again] == [{k: r[k] for k in keep} for r in first]
    for r, f in zip(again, first):
        assert {k: v for k, v in r.items() if k.startswith("metrics.")} == \
               {k: v for k, v in f.items() if k.startswith("metrics.")}


@pytest.fixture(scope="module")
def with_a_bad_value(tmp_path_factory):
    """A grid with one value that fails in its run (an opening wider than the 0.2 m container:
    each value is in its own range, the combination is not), through the CLI in this process:
    (folder, arguments, exit code, stderr)."""
    out = tmp_path_factory.mktemp("sweep") / "bad"
    args = ["sweep", "cargo_dump", "--grid", "opening_width=0.06,0.3", "--out", str(out), "--workers", "2",
            "--quiet"] + [a for k, v in COARSE.items() for a in ("--set", f"{k}={v}")]
    err = io.StringIO()
    with contextlib.redirect_stderr(err):
        code = cli.main(args)
    return out, args, code, err.getvalue()


def test_a_bad_grid_value_fails_its_run_and_the_others_complete(with_a_bad_value):
    out, _, code, err = with_a_bad_value
    assert code == 1  # some run did not complete
    assert err.splitlines() == ["opening_width=0.3: failed: opening_width: got 0.3 m: allowed "
                                "(0, 0.2) m (narrower than the container)"]
    rows = {r["run"]: r for r in read_table(out)}
    good, bad = rows["opening_width=0.06"], rows["opening_width=0.3"]
    assert (good["run"], good["status"], good["exit_code"]) == ("opening_width=0.06", "completed", 0)
    _assert_row_is_its_summary(good, out / "opening_width=0.06", {"opening_width": "0.06"})
    assert (bad["run"], bad["status"], bad["exit_code"]) == ("opening_width=0.3", "failed", 2)
    assert bad["error"].startswith("opening_width: got 0.3") and "(0, 0.2)" in bad["error"]
    assert not (out / "opening_width=0.3").exists()  # refused before anything was written
    assert not any(k.startswith("metrics.") and bad[k] is not None for k in bad)


def test_a_rerun_resumes_a_partial_run_and_reruns_the_failed_one(with_a_bad_value):
    out, args, _, _ = with_a_bad_value
    partial = out / "opening_width=0.08"
    res = simulate("cargo_dump", {**COARSE, "opening_width": "0.08"}, partial, progress=False,
                   log=_quiet, max_steps=12)
    assert res.status == "stopped at max_steps" and (partial / "checkpoint.npz").exists()
    grid = args.index("opening_width=0.06,0.3")
    code = cli.main(args[:grid] + ["opening_width=0.06,0.3,0.08"] + args[grid + 1:])
    assert code == 1
    rows = {r["run"]: r for r in read_table(out)}
    runs = ("opening_width=0.06", "opening_width=0.3", "opening_width=0.08")
    assert [rows[k]["action"] for k in runs] == ["skipped", "run", "resumed"]
    assert rows["opening_width=0.3"]["status"] == "failed"
    s = _summary(partial)
    assert s["status"] == "completed" and s["resumed"][0]["step"] == 12
    _assert_row_is_its_summary(rows["opening_width=0.08"], partial, {"opening_width": "0.08"})


def _start(args, tmp_path, name):
    log = open(tmp_path / f"{name}.log", "w")
    env = {**os.environ, "NUMBA_NUM_THREADS": "1"}
    return subprocess.Popen([sys.executable, "-m", "dask", *args], stdout=log, stderr=subprocess.STDOUT,
                            cwd=tmp_path, env=env)


def test_the_same_sweep_runs_on_a_separately_started_scheduler(tmp_path):
    """`dask scheduler` and `dask worker` started apart, `mps sweep --scheduler ADDRESS`."""
    info = tmp_path / "scheduler.json"
    procs = [_start(["scheduler", "--scheduler-file", str(info), "--port", "0", "--no-dashboard"],
                    tmp_path, "scheduler")]
    try:
        deadline = time.time() + 60
        while not info.exists() and time.time() < deadline:
            time.sleep(0.1)
        address = json.loads(info.read_text())["address"]
        # without a nanny: SIGTERM then stops the worker at once (a nanny waits 8 s for its child)
        procs.append(_start(["worker", address, "--nthreads", "1", "--no-nanny", "--no-dashboard",
                             "--local-directory", str(tmp_path)], tmp_path, "worker"))
        out = tmp_path / "sweep"
        r = run_mps(["sweep", "cargo_dump", "--grid", "mu=0.1,0.2", "--scheduler", address,
                     "--out", str(out), "--quiet"]
                    + [a for k, v in COARSE.items() for a in ("--set", f"{k}={v}")], timeout=300)
        assert r.returncode == 0, r.stderr
        rows = read_table(out)
        assert [(x["run"], x["status"]) for x in rows] == [("mu=0.1", "completed"), ("mu=0.2", "completed")]
        assert len({x["worker"] for x in rows}) == 1 and rows[0]["worker"].startswith("tcp://")
        assert rows[0]["numba_threads"] == 1  # the worker's own setting (its NUMBA_NUM_THREADS)
        for x in rows:
            _assert_row_is_its_summary(x, out / x["run"], {"mu": x["mu"]})
    finally:
        for p in reversed(procs):
            p.terminate()
        for p in procs:
            try:
                p.wait(timeout=20)
            except subprocess.TimeoutExpired:
                p.kill()


def test_grid_syntax_and_run_names():
    assert parse_grid(["mu=0.1, 0.2", "populations=a,b;c,d"]) == {
        "mu": ["0.1", "0.2"], "populations": ["a,b", "c,d"]}
    runs = plan_runs({"mu": ["0.1", "0.2"], "drop_height": ["0.17", "0.34"]}, {"l0": "0.02"})
    assert [r.name for r in runs][:2] == ["mu=0.1,drop_height=0.17", "mu=0.1,drop_height=0.34"]
    assert runs[3].overrides == {"l0": "0.02", "mu": "0.2", "drop_height": "0.34"}
    # a path as a value: sanitised, with a hash of the exact value so that names stay distinct
    a, b = run_name({"material": "/x/my sand.toml"}), run_name({"material": "/x/my_sand.toml"})
    assert a != b and a.startswith("material=_x_my_sand.toml-") and "/" not in a and " " not in a
    long = run_name({"material": "m" * 300})
    assert len(long) <= 120 and long != run_name({"material": "m" * 301})


SWEEP_BAD = [
    (["nope", "--grid", "mu=0.1"], "scenario"),
    (["cargo_dump"], "--grid"),
    (["cargo_dump", "--grid", "mu"], "--grid"),
    (["cargo_dump", "--grid", "=0.1"], "--grid"),
    (["cargo_dump", "--grid", "mu=0.1,,0.2"], "mu"),
    (["cargo_dump", "--grid", "mu="], "mu"),
    (["cargo_dump", "--grid", "mu=0.1,0.1"], "mu"),
    (["cargo_dump", "--grid", "mu=0.1", "--grid", "mu=0.2"], "mu"),
    (["cargo_dump", "--grid", "mu=0.1", "--set", "mu=0.2"], "mu"),
    (["cargo_dump", "--grid", "colour=red"], "colour"),
    (["cargo_dump", "--grid", "mu=0.1", "--set", "colour=red"], "colour"),
    (["cargo_dump", "--grid", "mu=0.1", "--set", "l0=abc"], "l0"),
    # a grid value out of its range or of the wrong type, refused before the valid runs start
    (["cargo_dump", "--grid", "mu=0.2,-1"], "mu"),
    (["cargo_dump", "--grid", "dim=2,5"], "dim"),
    (["cargo_dump", "--grid", "l0=abc,0.01"], "l0"),
    (["cargo_dump", "--grid", "mu=0.1", "--set", "end_time=-1"], "end_time"),
    (["cargo_dump", "--grid", "mu=0.1", "--set", "l0"], "--set"),
    (["cargo_dump", "--grid", "mu=0.1", "--workers", "0"], "--workers"),
    (["cargo_dump", "--grid", "mu=0.1", "--workers", "two"], "--workers"),
    (["cargo_dump", "--grid", "mu=0.1", "--workers", "2", "--scheduler", "tcp://127.0.0.1:1"], "--workers"),
    (["cargo_dump", "--grid", "mu=0.1", "--scheduler", "localhost"], "--scheduler"),
    (["cargo_dump", "--grid", "mu=0.1", "--scheduler", "tcp://127.0.0.1:1"], "--scheduler"),
]


@pytest.mark.parametrize("args, field", SWEEP_BAD)
def test_bad_sweep_input_is_one_line_exit_2_nothing_written(tmp_path, capsys, args, field):
    import dask

    out = tmp_path / "sweep"
    with dask.config.set({"distributed.comm.timeouts.connect": "1s"}):
        code = cli.main(["sweep", *args, "--out", str(out), "--quiet"])
    err = capsys.readouterr().err.strip().splitlines()
    assert code == 2 and len(err) == 1, err
    assert err[0].startswith(f"error: {field}: ")
    assert not out.exists()


def test_a_folder_that_is_not_this_sweep_is_refused(tmp_path, capsys):
    other = tmp_path / "other"
    other.mkdir()
    (other / "notes.txt").write_text("mine")
    earlier = tmp_path / "earlier"
    earlier.mkdir()
    (earlier / TABLE_JSON).write_text(json.dumps({"scenario": "cargo_dump", "sets": {"l0": "0.02"}}))
    for out, words in ((other, "not a sweep folder"), (earlier, "holds a sweep of 'cargo_dump'")):
        code = cli.main(["sweep", "cargo_dump", "--grid", "mu=0.1", "--set", "l0=0.015", "--out", str(out)])
        err = capsys.readouterr().err.strip().splitlines()
        assert code == 2 and len(err) == 1 and err[0].startswith("error: --out: ") and words in err[0]
    assert sorted(p.name for p in other.iterdir()) == ["notes.txt"]
    assert sorted(p.name for p in earlier.iterdir()) == [TABLE_JSON]


def test_a_run_that_warned_says_so_in_its_row():
    """A summary with the engine's volume warning (the compacted bulk of a granular run): the
    row names the check and carries the drift, so a sweep over friction shows which runs
    compacted without opening each summary."""
    from multiphase_mps.sweep import summary_row

    s = {"status": "completed", "exit_code": 0, "wall_time": 1.0, "compile_time": 0.5, "steps": 10,
         "simulated_time": 0.1, "metrics": {},
         "bulk_volume": {"drift": -0.0182, "drift_se": 0.0008, "judged": True},
         "warnings": [{"check": "volume", "time": 1.5, "particle_ids": [1], "limit": "x", "detail": "y"}]}
    row = summary_row(s)
    assert row["warnings"] == "volume" and row["bulk_volume_drift"] == -0.0182
    quiet = summary_row({**s, "warnings": [], "bulk_volume": {"frames": 0}})
    assert quiet["warnings"] == "" and quiet["bulk_volume_drift"] is None
