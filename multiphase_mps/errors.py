"""Errors that the command line turns into one-line messages and exit codes."""
from __future__ import annotations


class InputError(ValueError):
    """Bad input, found before any compute starts. The CLI prints one line and exits 2.

    ``field`` names what was wrong (``l0``, ``materials.water.density``, ``--out``); the message
    says the allowed range or choices.
    """

    def __init__(self, field: str, message: str):
        self.field = field
        self.message = message
        super().__init__(f"{field}: {message}")

    def __reduce__(self):  # picklable, so a process pool can hand it back
        return (InputError, (self.field, self.message))


class SimulationUnstable(RuntimeError):
    """A run stopped by the blow-up detection; carries the diagnostic (exit code 3)."""

    def __init__(self, check: str, step: int, time: float, particle_ids, limit: str, detail: str):
        self.check = check
        self.step = step
        self.time = time
        self.particle_ids = [int(i) for i in particle_ids]
        self.limit = limit
        self.detail = detail
        ids = ", ".join(str(i) for i in self.particle_ids[:10])
        more = f" (+{len(self.particle_ids) - 10} more)" if len(self.particle_ids) > 10 else ""
        super().__init__(
            f"unstable at step {step}, t = {time:.6g} s: {check}: {detail}; limit: {limit}; "
            f"particle ids: [{ids}]{more}"
        )

    def __reduce__(self):
        return (SimulationUnstable, (self.check, self.step, self.time, self.particle_ids, self.limit,
                                     self.detail))

    def as_dict(self) -> dict:
        return {"check": self.check, "step": self.step, "time": self.time,
                "particle_ids": self.particle_ids, "limit": self.limit, "detail": self.detail}
