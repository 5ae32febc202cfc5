"""Per-stage wall-clock timers and the end-of-run table (SPlisHSPlasH ``START_TIMING`` idea)."""
from __future__ import annotations

import time
from contextlib import contextmanager


class StageTimer:
    """Accumulates seconds per named stage, in first-use order."""

    def __init__(self):
        self.seconds: dict[str, float] = {}

    @contextmanager
    def __call__(self, name: str):
        t0 = time.perf_counter()
        try:
            yield
        finally:
            self.seconds[name] = self.seconds.get(name, 0.0) + time.perf_counter() - t0

    def add(self, name: str, seconds: float) -> None:
        self.seconds[name] = self.seconds.get(name, 0.0) + seconds

    def reset(self) -> None:
        self.seconds.clear()

    def table(self, total: float | None = None, steps: int | None = None) -> str:
        tot = total if total is not None else sum(self.seconds.values())
        lines = [f"{'stage':<18}{'seconds':>10}{'share':>8}" + (f"{'ms/step':>10}" if steps else "")]
        for k, v in sorted(self.seconds.items(), key=lambda kv: -kv[1]):
            row = f"{k:<18}{v:>10.3f}{(100 * v / tot if tot else 0):>7.1f}%"
            if steps:
                row += f"{1e3 * v / steps:>10.3f}"
            lines.append(row)
        lines.append(f"{'total':<18}{tot:>10.3f}")
        return "\n".join(lines)
