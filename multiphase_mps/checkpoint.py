"""Checkpoints: everything a run needs to continue exactly where it stopped.

A checkpoint is ``DIR/checkpoint.npz``, written atomically (temporary file, then rename; see
:meth:`multiphase_mps.state.RunState.save`) after every frame, every ``checkpoint_wall_s`` seconds
of wall time, and when a run stops (end, Ctrl-C, SIGTERM, blow-up: then it holds the last good
state). It is the :class:`~multiphase_mps.state.RunState` plus what lives outside it during a
run:

- the probes' time series and their next sampling times;
- the state of probe objects that accumulate (time averages such as
  :class:`~multiphase_mps.analysis.PressureAverager`), pickled into one byte array: a checkpoint
  is a file of your own run, load only checkpoints you trust;
- the counters the summary reports (per-term calls, seconds and energy work, collisions, PPE
  iterations, stage timers, wall time), so that a resumed run's summary is that of one run.

Because the state holds the PPE warm start (the pressure) and every term's persistent arrays
(``RunState.store``), and each step rebuilds the cell sort and neighbour lists from positions, a
resumed run repeats the uninterrupted one bit for bit at a fixed thread count
(``tests/test_resume.py``).
"""
from __future__ import annotations

import pickle
import types
import zipfile
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from .errors import InputError
from .state import RunState

CHECKPOINT = "checkpoint.npz"
_PROBE_BLOB = "__probe_state__"


@dataclass
class Progress:
    """What a run keeps beside its state: probe series, counters, wall time so far."""

    series: dict[str, tuple[list, list]] = field(default_factory=dict)
    next_probe: dict[str, float] = field(default_factory=dict)
    wall_time: float = 0.0
    compile_time: float = 0.0
    resumed: list[dict] = field(default_factory=list)


def _stateful(fn) -> bool:
    """A probe object that carries data between samples (a plain function does not)."""
    return not isinstance(fn, (types.FunctionType, types.BuiltinFunctionType, types.MethodType)) \
        and hasattr(fn, "__dict__")


def save_checkpoint(path: Path, sim, progress: Progress) -> None:
    """Write the run's state and progress to ``path`` atomically (``sim.state`` is not changed)."""
    st = sim.state
    objects = {p.name: vars(p.fn) for p in sim.scene.probes if _stateful(p.fn)}
    blob = np.frombuffer(pickle.dumps(objects, protocol=pickle.HIGHEST_PROTOCOL), np.uint8)
    extra = {**st.extra, "checkpoint": {
        "series": {k: [list(map(float, t)), list(map(float, v))] for k, (t, v) in progress.series.items()},
        "next_probe": progress.next_probe, "wall_time": progress.wall_time,
        "compile_time": progress.compile_time, "resumed": progress.resumed,
        "counters": sim.counters(), "particles": st.n}}
    RunState(st.arrays, st.time, st.step, st.dt, st.next_frame, st.removed_groups, st.ledger,
             extra, {**st.store, _PROBE_BLOB: blob}).save(path)


def load_checkpoint(path: Path, sim) -> Progress:
    """Put the checkpoint at ``path`` into ``sim`` (state, probe objects, counters)."""
    path = Path(path)
    if not path.is_file():
        raise InputError("--resume", f"no {path.name} in {path.parent}: not a run folder, or the run "
                                     "stopped before its first checkpoint")
    try:
        st = RunState.load(path)
        info = st.extra.pop("checkpoint")
        blob = st.store.pop(_PROBE_BLOB)
        objects = pickle.loads(blob.tobytes())
    except (OSError, ValueError, KeyError, EOFError, zipfile.BadZipFile, pickle.UnpicklingError) as exc:
        # a checkpoint cut short (a full disk, a copy interrupted) is not a zip archive any more
        raise InputError("--resume", f"{path} is not a readable checkpoint ({exc})") from None
    if st.n != info["particles"] or set(np.unique(st.arrays["mat"])) - set(range(sim.wall_index + 1)):
        raise InputError("--resume", f"{path} does not belong to this scene")
    for p in sim.scene.probes:
        if p.name in objects and _stateful(p.fn):
            vars(p.fn).update(objects[p.name])
    sim.state = st
    sim.restore_counters(info["counters"])
    return Progress({k: (list(t), list(v)) for k, (t, v) in info["series"].items()},
                    {k: float(v) for k, v in info["next_probe"].items()}, float(info["wall_time"]),
                    float(info["compile_time"]), list(info["resumed"]))
