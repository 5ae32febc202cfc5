"""The thread-scaling probe (``benchmarks/thread_scaling.py``, issue 5): it runs end to end and
records both thread counts per probe (the timings themselves are never judged)."""
import json
import subprocess
import sys

import pytest

from tests.benchmark_scripts import script_path


def test_the_probe_records_one_and_two_threads_for_each_kernel(tmp_path):
    out = tmp_path / "thread_scaling.json"
    r = subprocess.run([sys.executable, str(script_path("thread_scaling")), "--repeats", "1",
                        "--json", str(out)], capture_output=True, text=True, timeout=600)
    assert r.returncode == 0, r.stderr
    (entry,) = json.loads(out.read_text())
    assert set(entry["probes"]) == {"arithmetic", "csr_product", "neighbour_search"}
    for probe in entry["probes"].values():
        assert probe["one_thread_min_ms"] > 0 and probe["two_threads_min_ms"] > 0
        ratio = probe["one_thread_min_ms"] / probe["two_threads_min_ms"]
        assert probe["speedup_of_minima"] == pytest.approx(ratio, rel=1e-12)
