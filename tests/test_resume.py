"""Checkpoint and resume: a run killed at a random step and resumed writes the frames of an
uninterrupted run, bit for bit (same machine; the thread count does not matter); SIGTERM stops
between steps with a final checkpoint; accumulating probes and friction impulses survive a
resume; the same input gives the same output, on 1 and 2 threads alike."""
import json
import os
import random
import signal
import subprocess
import sys
import time

import numpy as np
import pytest

from multiphase_mps.checkpoint import CHECKPOINT
from multiphase_mps.errors import InputError
from multiphase_mps.output import read_frame, read_pvd
from multiphase_mps.run import resume, simulate

from .conftest import run_mps

DAM = ["dam_break", "--set", "l0=0.01", "--set", "end_time=0.2", "--set", "frame_dt=0.02", "--quiet"]


def same_frames(a, b):
    fa, fb = read_pvd(a), read_pvd(b)
    assert [t for t, _ in fa] == [t for t, _ in fb]
    for (t, pa), (_, pb) in zip(fa, fb):
        x, y = read_frame(pa), read_frame(pb)
        assert x.keys() == y.keys()
        for k in x:
            assert np.array_equal(x[k], y[k]), f"frame at t = {t}: {k} differs"


def same_summaries(a, b):
    sa, sb = (json.loads((d / "summary.json").read_text()) for d in (a, b))
    assert sb["status"] == sa["status"] == "completed"
    for key in ("steps", "simulated_time", "last_dt", "metrics", "energy", "particles",
                "particles_at_start", "bulk_volume", "warnings"):
        assert sa[key] == sb[key], key
    assert [t["calls"] for t in sa["plan"]["terms"]] == [t["calls"] for t in sb["plan"]["terms"]]
    assert sb["resumed"] and "resumed" not in sa


def start(args):
    return subprocess.Popen([sys.executable, "-m", "multiphase_mps.cli", *args],
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)


def wait_for_frames(out, count, proc, timeout=300):
    t0 = time.time()
    while time.time() - t0 < timeout:
        if (out / "frames.pvd").exists() and len(read_pvd(out)) >= count and (out / CHECKPOINT).exists():
            return
        assert proc.poll() is None, proc.communicate()
        time.sleep(0.02)
    raise TimeoutError


@pytest.fixture(scope="module")
def uninterrupted(tmp_path_factory):
    out = tmp_path_factory.mktemp("ref") / "run"
    r = run_mps(["run", *DAM, "--out", str(out)])
    assert r.returncode == 0, r.stderr
    return out


def test_killed_at_a_random_step_and_resumed_gives_the_same_frames(tmp_path, uninterrupted):
    seed = random.randrange(10**6)
    rng = random.Random(seed)
    out = tmp_path / "killed"
    proc = start(["run", *DAM, "--out", str(out)])
    wait_for_frames(out, rng.randint(2, 5), proc)
    time.sleep(rng.uniform(0.0, 0.3))  # somewhere inside a frame interval
    proc.send_signal(signal.SIGKILL)
    proc.wait()
    assert json.loads((out / "summary.json").read_text())["status"] == "running"
    r = run_mps(["run", "--resume", str(out), "--quiet"])
    assert r.returncode == 0, (seed, r.stderr)
    same_frames(uninterrupted, out)
    same_summaries(uninterrupted, out)


def test_sigterm_stops_between_steps_with_a_checkpoint_and_resumes_exactly(tmp_path, uninterrupted):
    out = tmp_path / "term"
    # a checkpoint every step's worth of wall time, so the final one is not the last frame's
    proc = start(["run", *DAM, "--out", str(out), "--checkpoint-every", "1e-6"])
    wait_for_frames(out, 3, proc)
    proc.send_signal(signal.SIGTERM)
    _, err = proc.communicate(timeout=120)
    assert proc.returncode == 130, err
    s = json.loads((out / "summary.json").read_text())
    assert s["status"] == "interrupted" and 0 < s["steps"] < 250
    r = run_mps(["run", "dam_break", "--resume", str(out), "--quiet"])
    assert r.returncode == 0, r.stderr
    same_frames(uninterrupted, out)
    same_summaries(uninterrupted, out)


@pytest.mark.parametrize("scenario, sets, stop_at", [
    # friction impulses (RunState.store) and the grains' column sums
    ("cargo_dump", {"material": "grains_mu02", "l0": "0.01", "end_time": "0.12", "frame_dt": "0.04"}, 31),
    # an accumulating probe (PressureAverager): its time average must survive the resume
    ("hydrostatic", {"l0": "0.02", "end_time": "0.3", "settle_time": "0.1", "frame_dt": "0.1"}, 40),
    # a periodic scene: unwrapped positions, wrapped frames with their image counts, a layer
    # that crosses the seam (sliding at 14 deg)
    ("inclined_plane", {"periodic": "true", "l0": "0.01", "layer_length": "0.2",
                        "layer_depth": "0.1", "tilt_deg": "14", "scaling": "coulomb",
                        "end_time": "0.3", "frame_dt": "0.1", "settle_time": "0.1",
                        "initial_speed": "1.0"}, 90),
])
def test_resume_in_process_keeps_term_stores_and_probe_averages(tmp_path, scenario, sets, stop_at):
    quiet = dict(progress=False, log=lambda *a, **k: None)
    ref = simulate(scenario, sets, tmp_path / "ref", **quiet)
    part = simulate(scenario, sets, tmp_path / "part", max_steps=stop_at, **quiet)
    assert part.status == "stopped at max_steps" and part.sim.state.step == stop_at
    done = resume(tmp_path / "part", **quiet)
    assert done.status == "completed"
    for k in ("x", "v", "p", "id"):
        assert np.array_equal(ref.sim.state.arrays[k], done.sim.state.arrays[k]), k
    assert json.dumps(ref.metrics, sort_keys=True) == json.dumps(done.metrics, sort_keys=True)
    same_frames(tmp_path / "ref", tmp_path / "part")


def test_same_input_same_output():
    quiet = dict(progress=False, log=lambda *a, **k: None)
    sets = {"material": "grains_mu02", "l0": "0.01", "end_time": "0.05", "seed": "3"}
    a = simulate("dam_break", sets, None, **quiet)
    b = simulate("dam_break", sets, None, **quiet)
    for k, v in a.sim.state.arrays.items():
        assert np.array_equal(v, b.sim.state.arrays[k]), k
    assert a.sim.state.step == b.sim.state.step > 0


@pytest.mark.parametrize("sets", [
    ["dam_break", "--set", "material=grains_mu02", "--set", "l0=0.01", "--set", "end_time=0.1"],
    ["sediment_into_water", "--set", "end_time=0.05"],
], ids=["granular_dam_break", "sediment_into_water"])
def test_the_same_output_on_one_and_two_threads(tmp_path, sets):
    """Every kernel writes its own row, pair or block (gather form), the PPE solve does not depend
    on the thread count, and the energy ledger adds fixed chunks in order (``LEDGER_CHUNKS``):
    the frames and the summary's energy are the same bit for bit on 1 and 2 numba threads (the
    ledger's kinetic energies differed by 4e-10 before, session 30)."""
    runs = {}
    for threads in (1, 2):
        out = tmp_path / f"t{threads}"
        r = run_mps(["run", *sets, "--set", "frame_dt=0.05", "--out", str(out), "--quiet"],
                    env={"NUMBA_NUM_THREADS": str(threads)})
        assert r.returncode == 0, r.stderr
        runs[threads] = out
    same_frames(runs[1], runs[2])
    s1, s2 = (json.loads((runs[t] / "summary.json").read_text()) for t in (1, 2))
    assert s1["performance"]["numba_threads"] == 1 and s2["performance"]["numba_threads"] == 2
    for key in ("steps", "simulated_time", "last_dt", "metrics", "energy", "bulk_volume", "warnings"):
        assert s1[key] == s2[key], key


def test_a_run_without_output_is_the_same_run(tmp_path):
    """Without an output folder the steps land on the frame times all the same: same steps,
    same end time (not one step past it), same particles."""
    quiet = dict(progress=False, log=lambda *a, **k: None)
    sets = {"l0": "0.02", "end_time": "0.13", "frame_dt": "0.05", "settle_time": "0.05"}
    a = simulate("hydrostatic", sets, None, **quiet)
    b = simulate("hydrostatic", sets, tmp_path / "run", **quiet)
    assert a.sim.state.time == b.sim.state.time == pytest.approx(0.13, abs=1e-12)
    assert a.sim.state.step == b.sim.state.step
    for k in ("x", "v", "p"):
        assert np.array_equal(a.sim.state.arrays[k], b.sim.state.arrays[k]), k


def test_resume_refuses_what_it_cannot_continue(tmp_path, uninterrupted):
    with pytest.raises(InputError, match="summary.json"):
        resume(tmp_path)
    with pytest.raises(InputError, match="end_time"):
        resume(uninterrupted)  # already complete
    for args, field in ((["--resume", str(uninterrupted), "--set", "l0=0.02"], "l0"),
                        (["--resume", str(uninterrupted), "--out", str(tmp_path / "x")], "--out"),
                        (["hydrostatic", "--resume", str(uninterrupted)], "scenario"),
                        (["--resume", str(tmp_path)], "--resume"),
                        (["--resume", str(uninterrupted / "frames.pvd")], "--resume")):
        r = run_mps(["run", *args, "--quiet"])
        lines = r.stderr.strip().splitlines()
        assert r.returncode == 2 and len(lines) == 1 and field in lines[0], r.stderr
    # a checkpoint cut short (a full disk, an interrupted copy) is refused, not a zipfile traceback
    cut = tmp_path / "cut"
    subprocess.run(["cp", "-r", str(uninterrupted), str(cut)], check=True)
    data = (cut / "checkpoint.npz").read_bytes()
    (cut / "checkpoint.npz").write_bytes(data[:1000])
    r = run_mps(["run", "--resume", str(cut), "--set", "end_time=0.3", "--quiet"])
    lines = r.stderr.strip().splitlines()
    assert r.returncode == 2 and len(lines) == 1 and "not a readable checkpoint" in lines[0], r.stderr
    assert (cut / "checkpoint.npz").read_bytes() == data[:1000]  # nothing written
    # extending a finished run is allowed: it goes on from its final checkpoint
    frames = len(read_pvd(uninterrupted))
    copy = tmp_path / "extended"
    subprocess.run(["cp", "-r", str(uninterrupted), str(copy)], check=True)
    done = resume(copy, end_time="0.24", progress=False, log=lambda *a, **k: None)
    assert done.status == "completed" and len(read_pvd(copy)) == frames + 2


def test_steps_land_on_frames_in_equal_steps():
    from multiphase_mps.run import landing_step

    dt = landing_step(0.0, 0.003, 0.1)  # 34 steps of 0.1/34, not 33 of 0.003 and one of 0.001
    assert abs(dt - 0.1 / 34) < 1e-15 and dt <= 0.003
    t, steps = 0.0, 0
    while t < 0.1 - 1e-12:
        t += landing_step(t, 0.003, 0.1)
        steps += 1
    assert steps == 34 and abs(t - 0.1) < 1e-12
    assert landing_step(0.0, 0.05, 0.1) == 0.05  # lands already
    assert landing_step(0.0999999, 0.05, 0.1) == pytest.approx(1e-7)  # only a sliver left


def test_a_run_killed_after_its_last_checkpoint_is_finished_by_the_resume(tmp_path, uninterrupted):
    """Killed after the checkpoint at its end time but before its summary (which still says
    "running"), a run resumes with no step left: the resume writes the summary, and frames and
    summary are those of the uninterrupted run. (The random kill above lands there when the run
    is fast enough to finish within the kill's window.)"""
    copy = tmp_path / "killed_at_the_end"
    subprocess.run(["cp", "-r", str(uninterrupted), str(copy)], check=True)
    s = json.loads((copy / "summary.json").read_text())
    for key in ("status", "exit_code", "diagnostic", "steps", "metrics", "performance"):
        s.pop(key, None)
    (copy / "summary.json").write_text(json.dumps({**s, "status": "running"}))
    r = run_mps(["run", "--resume", str(copy), "--quiet"])
    assert r.returncode == 0, r.stderr
    same_frames(uninterrupted, copy)
    same_summaries(uninterrupted, copy)
