"""The friction-sweeps benchmark (``benchmarks/friction_sweeps.py``, speed issue) end to end on a
coarse cargo dump: it captures the engine's own friction problem, its blocks cover every pair,
and the blocked order swept in one block, and in parallel blocks on one and two threads, ends
in the same state bit for bit (the timings themselves are
the benchmark's, never a test's)."""
import json
import subprocess
import sys

from tests.benchmark_scripts import script_path


def test_a_coarse_dump_problem_is_swept_the_same_on_one_and_two_threads(tmp_path):
    out = tmp_path / "fs.json"
    run = subprocess.run([sys.executable, str(script_path("friction_sweeps")), "--set", "l0=0.01",
                          "--time", "0.2", "--repeats", "1", "--json", str(out)],
                         capture_output=True, text=True, timeout=600)
    assert run.returncode == 0, run.stdout + run.stderr
    (entry,) = json.loads(out.read_text())
    assert entry["pairs"] > 1000 and sum(entry["block_sizes"]) == entry["pairs"]
    # the grains in the container, the stream and the pile are cut into two strips of space
    assert all(size > 0 for size in entry["block_sizes"]) and entry["interface_share"] < 0.2
    cases = entry["cases"]
    blocked = [c for name, c in cases.items() if name.startswith("blocks")]
    assert len(cases) == 4 and len(blocked) == 2
    assert all(c["same_result_as_block_order"] for c in blocked)
    assert blocked[0]["sweeps"] == blocked[1]["sweeps"] == cases["block order, one block"]["sweeps"]
