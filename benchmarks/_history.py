"""What the speed benchmarks share: the commit stamp of a record and the JSON history file that
records are appended to (``benchmarks/results/*.json``: a list, oldest first)."""
from __future__ import annotations

import json
import subprocess
from pathlib import Path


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
