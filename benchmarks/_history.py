"""What the speed benchmarks share: the commit stamp of a record, the JSON history file that
records are appended to (``benchmarks/results/*.json``: a list, oldest first), and a measurement
run in a fresh interpreter (so that an environment variable such as ``PYTHONPATH`` or the OpenMP
wait policy, read once at start, applies to it)."""
from __future__ import annotations

import json
import os
import subprocess
import sys
from pathlib import Path


def measure_in_fresh_process(script: str | Path, args: list, env: dict[str, str]) -> dict:
    """Run ``script --_measure JSON(args)`` with ``env`` added to the environment and return the
    JSON record it prints last (the script's own measurement, see its ``--_measure``)."""
    out = subprocess.run([sys.executable, str(script), "--_measure", json.dumps(args)],
                         env={**os.environ, **env}, capture_output=True, text=True, check=True)
    return json.loads(out.stdout.strip().splitlines()[-1])


def commit() -> str:
    """The short hash of the checkout the benchmark ran from ("unknown" outside git)."""
    try:
        return subprocess.run(["git", "rev-parse", "--short", "HEAD"], capture_output=True, text=True,
                              cwd=Path(__file__).parent, check=True).stdout.strip()
    except (OSError, subprocess.CalledProcessError):
        return "unknown"


def append_history(path: str | Path, entries: list) -> Path:
    """Append ``entries`` to the JSON list at ``path`` (created with its folder if missing; a file
    holding one record, the first format, becomes a list) and return the path."""
    out = Path(path)
    out.parent.mkdir(parents=True, exist_ok=True)
    history = []
    if out.exists():
        old = json.loads(out.read_text())
        history = old if isinstance(old, list) else [old]
    history.extend(entries)
    out.write_text(json.dumps(history, indent=1))
    return out
