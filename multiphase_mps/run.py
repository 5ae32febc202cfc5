"""Run a scenario end to end: validate, simulate with progress, write the output contract.

Everything that can be wrong with the input is checked before the output folder is created and
before any compute starts; a run that goes unstable stops with a diagnostic and keeps what was
written plus its last good state (``DIR/last_good_state.npz``); Ctrl-C and SIGTERM stop cleanly
and keep the frames and a final state.
"""
from __future__ import annotations

import json
import math
import os
import signal
import sys
import time
from dataclasses import asdict, dataclass, field
from pathlib import Path

import numba
import numpy as np

from . import __version__, registry
from .bulk import BulkVolumeWatch
from .checkpoint import CHECKPOINT, Progress, load_checkpoint, save_checkpoint
from .config import SolverConfig
from .errors import InputError, SimulationUnstable
from .integrator import Simulation
from .operators import MATERIAL
from .output import VTKWriter, json_safe, write_json
from .params import from_overrides, parameters_of

SCHEMA_VERSION = 1


@dataclass
class RunResult:
    """What a run produced; scenarios' ``postprocess(result)`` reads it."""

    scenario: str
    params: object
    sim: Simulation
    out_dir: Path | None
    probes: dict = field(default_factory=dict)
    status: str = "running"
    exit_code: int = 0
    diagnostic: dict | None = None
    metrics: dict = field(default_factory=dict)
    #: the bulk's volume drift over the written frames (:class:`~multiphase_mps.bulk.BulkVolumeWatch`)
    bulk_volume: dict = field(default_factory=dict)
    #: what the run reports without stopping: dicts with check, time, particle_ids, limit, detail
    warnings: list = field(default_factory=list)
    wall_time: float = 0.0
    compile_time: float = 0.0
    summary: dict = field(default_factory=dict)


def solver_config(params, unsafe_dt: bool = False) -> SolverConfig:
    return SolverConfig(courant=params.courant, dt=params.dt, unsafe_dt=unsafe_dt,
                        ppe_rtol=params.ppe_rtol, ppe_gamma=params.ppe_gamma,
                        ppe_gamma_rule=params.ppe_gamma_rule,
                        ppe_reuse=params.ppe_reuse, ppe_reuse_submerged=params.ppe_reuse_submerged,
                        ppe_walls=params.ppe_walls,
                        ppe_method=params.ppe_method,
                        ppe_smoother=params.ppe_smoother,
                        ppe_smoother_blocks=params.ppe_smoother_blocks,
                        ds_distance=params.ds_distance,
                        buoyancy_correction=params.buoyancy_correction,
                        step_retries=params.step_retries)


def prepare(scenario: str, overrides: dict[str, str] | None = None, unsafe_dt: bool = False,
            params=None):
    """Resolve the scenario, its parameters and scene, and build the simulation (no output)."""
    mod = registry.scenario(scenario)
    if params is None:
        params = from_overrides(mod.Params, overrides or {})
    scene = mod.build_scene(params)
    sim = Simulation(scene, solver_config(params, unsafe_dt))
    return mod, params, sim


def check_writable(out: Path) -> None:
    """``out`` is a writable folder, or one that can be created (the folder of a run, a sweep or
    a report; raises :class:`InputError` on ``--out``)."""
    if out.exists():
        if not out.is_dir():
            raise InputError("--out", f"{out} exists and is not a folder")
        if not os.access(out, os.W_OK):
            raise InputError("--out", f"{out} is not writable")
    else:
        parent = out.parent
        while not parent.exists() and parent != parent.parent:
            parent = parent.parent
        if not parent.is_dir():
            raise InputError("--out", f"cannot create {out}: {parent} is a file, not a folder")
        if not os.access(parent, os.W_OK):
            raise InputError("--out", f"cannot create {out}: {parent} is not writable")


def check_out_dir(out: Path, overwrite: bool) -> None:
    """A run's folder is new, empty, or, with ``overwrite``, an earlier run's (it holds
    ``summary.json``): ``--overwrite`` empties it, so a folder of the user's own files (notes, a
    survey) given by mistake is refused, not wiped."""
    check_writable(out)
    if out.is_dir() and any(out.iterdir()):
        if not overwrite:
            raise InputError("--out", f"{out} already holds files; choose a new folder or pass "
                                      "--overwrite")
        if not (out / "summary.json").is_file():
            raise InputError("--out", f"{out} holds files but no summary.json: not a run folder; "
                                      "--overwrite replaces an earlier run only")


def _clear(out: Path) -> None:
    import shutil

    for p in out.iterdir():
        if p.is_dir():
            shutil.rmtree(p)
        else:
            p.unlink()


def parameter_table(params) -> dict:
    spec = parameters_of(type(params))
    return {k: {"value": getattr(params, k), "unit": spec[k].unit} for k in spec}


def materials_table(sim: Simulation) -> list[dict]:
    rows = [{"index": k, **m.describe()} for k, m in enumerate(sim.materials)]
    rows.append({"index": sim.wall_index, "name": "wall", "model": "wall", "kind": "wall",
                 "parameters": {}})
    return rows


def warning_line(w: dict) -> str:
    """One line for a warning of ``summary.json`` → ``warnings`` (the log's and the CLI's)."""
    return f"warning: {w['check']}: {w['detail']}; limit: {w['limit']}"


def geometry_table(sim: Simulation) -> dict:
    """The scene's analytic geometry, for tools that judge the frames (:mod:`.audit`); a periodic
    scene adds ``period``, per engine axis (0 where not periodic): its frames hold the wrapped
    positions and, in the point array ``image``, the periods each particle crossed."""
    table = {"domain": [np.asarray(b, float).tolist() for b in sim.scene.domain],
             "gravity": np.asarray(sim.gravity, float).tolist(),
             "walls": [{"name": w.name, "remove_at": w.remove_at,
                        "solids": [[np.asarray(lo, float).tolist(), np.asarray(hi, float).tolist()]
                                   for lo, hi in w.solids]} for w in sim.scene.walls]}
    if sim.period is not None:
        table["period"] = np.asarray(sim.period, float).tolist()
    return table


def particle_counts(sim: Simulation) -> dict:
    a = sim.state.arrays
    counts = {name: int(np.sum((a["kind"] == MATERIAL) & (a["mat"] == k)))
              for k, name in enumerate(sim.material_names)}
    counts["wall"] = int(np.sum(a["kind"] == 1))
    counts["dummy"] = int(np.sum(a["kind"] == 2))
    counts["total"] = int(a["kind"].shape[0])
    return counts


def _base(scenario, params, sim, overrides, unsafe_dt, command) -> dict:
    """The summary's fixed part: what was run, on what, with which settings."""
    return {"schema_version": SCHEMA_VERSION, "project_version": __version__,
            "command_line": command or [], "scenario": scenario, "dim": sim.dim,
            "parameters": parameter_table(params), "materials": materials_table(sim),
            "particles": particle_counts(sim),
            # as built, what the start banner counts: ``particles`` is the end's, without a wall
            # removed on the way (the dam break's gate at t = 0)
            "particles_at_start": particle_counts(sim),
            "solver": {k: v for k, v in asdict(sim.cfg).items()},
            "lattice": asdict(sim.lattice),
            "velocity_scale": {"value": sim.scene.velocity_scale, "unit": "m/s",
                               "basis": sim.scene.velocity_scale_basis,
                               **({} if sim.scene.peak_speed is None else
                                  {"peak_speed": sim.scene.peak_speed,
                                   "peak_speed_basis": sim.scene.peak_speed_basis})},
            "geometry": geometry_table(sim),
            # what `mps run --resume DIR` needs to rebuild the same simulation
            "overrides": None if overrides is None else dict(overrides),
            "run_options": {"unsafe_dt": bool(unsafe_dt)}}


def simulate(scenario: str, overrides: dict[str, str] | None = None, out: Path | None = None,
             overwrite: bool = False, unsafe_dt: bool = False, progress: bool = True,
             max_steps: int | None = None, params=None, command: list[str] | None = None,
             log=print, checkpoint_wall_s: float = 60.0) -> RunResult:
    """Run a scenario; returns a :class:`RunResult` (``out=None``: nothing is written).

    With ``out``, a checkpoint (:mod:`multiphase_mps.checkpoint`) is written after every frame,
    every ``checkpoint_wall_s`` seconds of wall time and when the run stops, so that
    :func:`resume` can continue it.
    """
    given_params = params is not None
    mod, params, sim = prepare(scenario, overrides, unsafe_dt, params)
    if out is not None:
        out = Path(out)
        check_out_dir(out, overwrite)
    # ---------------------------------------------------------------- nothing written before here
    # a run built from a Params object has no --set form to rebuild it from: not resumable
    base = _base(scenario, params, sim, None if given_params else (overrides or {}), unsafe_dt, command)
    writer = None
    if out is not None:
        try:
            out.mkdir(parents=True, exist_ok=True)
        except OSError as exc:
            raise InputError("--out", f"cannot create {out}: {exc.strerror}") from None
        if overwrite:
            _clear(out)
        (out / "plan.txt").write_text(str(sim.plan) + "\n")
        writer = VTKWriter(out, sim.plan.fields, period=sim.period, origin=sim.origin)
        write_json(out / "summary.json", {**base, "status": "running"})
    prog = Progress({p.name: ([], []) for p in sim.scene.probes},
                    {p.name: 0.0 for p in sim.scene.probes})
    prog.compile_time = sim.warmup()
    return _execute(mod, scenario, params, sim, out, writer, base, prog, fresh=True,
                    progress=progress, max_steps=max_steps, log=log,
                    checkpoint_wall_s=checkpoint_wall_s)


def resume(run_dir: Path, end_time: str | None = None, progress: bool = True,
           max_steps: int | None = None, command: list[str] | None = None, log=print,
           checkpoint_wall_s: float = 60.0) -> RunResult:
    """Continue the run in ``run_dir`` from its checkpoint, with the run's own parameters.

    ``end_time`` (optional) extends or shortens the run; nothing else can change, since the
    frames already written must stay those of one run. Frames written after the checkpoint (a run
    killed between a frame and its checkpoint) are written again.
    """
    run_dir = Path(run_dir)
    if not run_dir.is_dir():
        raise InputError("--resume", f"{run_dir} is not a folder; allowed: a run folder (it holds "
                                     "summary.json and checkpoint.npz)")
    try:
        old = json.loads((run_dir / "summary.json").read_text())
        scenario, overrides = old["scenario"], dict(old["overrides"])  # None: not resumable
        unsafe_dt = bool(old["run_options"]["unsafe_dt"])
    except FileNotFoundError:
        raise InputError("--resume", f"{run_dir} has no summary.json: not a run folder") from None
    except (ValueError, KeyError, TypeError) as exc:
        raise InputError("--resume", f"{run_dir}/summary.json lacks what a resume needs ({exc!r}); "
                                     "a run written before resume support cannot be resumed") from None
    if end_time is not None:
        overrides["end_time"] = end_time
    mod, params, sim = prepare(scenario, overrides, unsafe_dt)
    prog = load_checkpoint(run_dir / CHECKPOINT, sim)
    # a run killed after its last checkpoint but before its summary (status still "running")
    # has reached its end: the resume takes no step and writes what the run left unwritten
    if sim.state.time >= params.end_time - 1e-12 and old.get("status") != "running":
        raise InputError("--resume", f"{run_dir} already reached t = {sim.state.time:g} s; allowed: "
                                     f"an end_time past it (--set end_time=VALUE)")
    # ---------------------------------------------------------------- nothing written before here
    base = _base(scenario, params, sim, overrides, unsafe_dt, old.get("command_line"))
    # the run's start, not the checkpoint's state
    base["particles_at_start"] = old.get("particles_at_start", base["particles_at_start"])
    prog.resumed.append({"step": sim.state.step, "time": sim.state.time,
                         "command_line": command or []})
    writer = VTKWriter(run_dir, sim.plan.fields, period=sim.period, origin=sim.origin)
    writer.reopen(sim.state.next_frame)
    write_json(run_dir / "summary.json", {**base, "status": "running", "resumed": prog.resumed})
    prog.compile_time += sim.warmup()
    return _execute(mod, scenario, params, sim, run_dir, writer, base, prog, fresh=False,
                    progress=progress, max_steps=max_steps, log=log,
                    checkpoint_wall_s=checkpoint_wall_s)


def landing_step(t: float, dt: float, t_next: float) -> float:
    """The step that lands on the next frame (or end) time ``t_next`` in equal steps.

    The k = ceil((t_next - t) / dt) steps left to it are made equal, so every step is between
    (k - 1)/k and 1 of the nominal ``dt``; shortening only the last step instead would leave an
    arbitrarily short one just before each frame, and the pressure written in the frame would
    be that step's: the PPE's density term goes as 1/dt^2 (a resting column's frames read
    27 % of rho g h too high that way).
    """
    left = t_next - t
    if left <= 0.0:
        return dt
    return left / max(1, math.ceil(left / dt - 1e-9))


def _execute(mod, scenario, params, sim, out, writer, base, prog: Progress, fresh: bool, progress,
             max_steps, log, checkpoint_wall_s) -> RunResult:
    """The run loop shared by :func:`simulate` and :func:`resume`."""
    res = RunResult(scenario, params, sim, out)
    counts = particle_counts(sim)
    log(f"multiphase-mps {__version__}: {scenario}, dim {sim.dim}, l0 = {sim.l0:.5g} m, "
        f"{counts['total']} particles ({', '.join(f'{k} {v}' for k, v in counts.items() if k != 'total')})"
        + ("" if fresh else f"; resumed at step {sim.state.step}, t = {sim.state.time:.6g} s"))
    log(str(sim.plan))
    frame_dt = params.frame_dt
    end_time = params.end_time
    probes = prog.series
    watch = BulkVolumeWatch(sim.lattice, end_time, period=sim.period, origin=sim.origin)

    def sample():
        st = sim.state
        for p in sim.scene.probes:
            if st.time >= prog.next_probe[p.name] - 1e-12:
                probes[p.name][0].append(st.time)
                probes[p.name][1].append(float(p.fn(sim)))
                prog.next_probe[p.name] = st.time + p.every

    last_checkpoint = [time.perf_counter()]

    def checkpoint():
        if out is None:
            return
        t0 = time.perf_counter()
        save_checkpoint(out / CHECKPOINT, sim, prog)
        last_checkpoint[0] = time.perf_counter()
        sim.timers.add("output", last_checkpoint[0] - t0)

    def frame():
        # the frame counter advances without output too: the steps land on the frame times
        # (landing_step) either way, so a run without a folder is the same run as one with
        if writer is not None:
            t0 = time.perf_counter()
            writer.write(sim.state.arrays, sim.state.time, sim.state.next_frame)
            t1 = time.perf_counter()
            sim.timers.add("output", t1 - t0)
            # the bulk's volume, a property of the frames (a run without output has none); a
            # frame it cannot measure counts as one without a bulk
            if watch.due(sim.state.time):
                watch.sample(probes, sim.state.time, sim.state.arrays)
                sim.timers.add("bulk_volume", time.perf_counter() - t1)
        sim.state.next_frame += 1

    def due_frame(t: float | None = None) -> bool:
        """Whether time ``t`` (default: now) reaches the next frame's time."""
        t = sim.state.time if t is None else t
        return t >= sim.state.next_frame * frame_dt - 1e-9 * frame_dt

    # Ctrl-C and SIGTERM ask the loop to stop between steps (never inside one, so that the final
    # checkpoint is a whole step); a second Ctrl-C interrupts at once
    stop = []

    def _on_signal(signum, _frame):
        if stop and signum == signal.SIGINT:
            raise KeyboardInterrupt
        stop.append(signum)

    old_handlers = {}
    for sig in (signal.SIGTERM, signal.SIGINT):
        try:
            old_handlers[sig] = signal.signal(sig, _on_signal)
        except ValueError:  # not in the main thread
            pass
    bar = None
    if progress:
        from tqdm import tqdm

        bar = tqdm(total=end_time, initial=min(sim.state.time, end_time), unit="s",
                   unit_scale=False, file=sys.stderr,
                   bar_format="{l_bar}{bar}| t={n:.3f}/{total:.3f} s [{elapsed}<{remaining}{postfix}]",
                   mininterval=0.5)
    t_start = time.perf_counter()
    step0 = sim.state.step
    if fresh:
        sample()
        frame()
        checkpoint()
    try:
        while sim.state.time < end_time - 1e-12 and (max_steps is None or sim.state.step < max_steps):
            if stop:
                raise KeyboardInterrupt
            sim.state.dt = landing_step(sim.state.time, sim.state.dt,
                                        min(end_time, sim.state.next_frame * frame_dt))
            # a step that ends on a frame (or the end) builds the dummies' rows too, for their
            # number density in the frame
            t_after = sim.state.time + sim.state.dt
            sim.boundary_rows_due = due_frame(t_after) or t_after >= end_time - 1e-12
            sim.step()
            with sim.timers("probes"):
                sample()
            if due_frame():
                frame()
                checkpoint()
            elif out is not None and time.perf_counter() - last_checkpoint[0] > checkpoint_wall_s:
                checkpoint()
            if bar is not None:
                el = time.perf_counter() - t_start
                bar.n = min(sim.state.time, end_time)
                bar.set_postfix_str(f"{(sim.state.step - step0) / max(el, 1e-9):.1f} steps/s",
                                    refresh=False)
                bar.update(0)
        res.status = "completed" if sim.state.time >= end_time - 1e-12 else "stopped at max_steps"
    except SimulationUnstable as exc:
        res.status = "unstable"
        res.exit_code = 3
        res.diagnostic = exc.as_dict()
        log(f"error: {exc}")
    except KeyboardInterrupt:
        res.status = "interrupted"
        res.exit_code = 130
        log("interrupted: keeping the frames written and the last state; "
            f"`mps run --resume {out}` continues" if out is not None else "interrupted")
    finally:
        if bar is not None:
            bar.close()
        for sig, h in old_handlers.items():
            try:
                signal.signal(sig, h)
            except ValueError:
                pass
    prog.wall_time += time.perf_counter() - t_start
    res.wall_time = prog.wall_time
    res.compile_time = prog.compile_time
    res.probes = {k: (np.array(t), np.array(v)) for k, (t, v) in probes.items()
                  if k not in BulkVolumeWatch.SERIES}
    if writer is not None:
        if res.status == "unstable":
            sim.state.save(out / "last_good_state.npz")
        else:
            if res.status == "completed" and writer.entries[-1][0] < sim.state.time - 1e-12:
                frame()  # the end time always has a frame
            sim.state.save(out / "state.npz")
        checkpoint()  # the state a resume continues from (after a blow-up: the last good one)
    try:
        res.bulk_volume, warning = watch.report(probes, sim.state.arrays, sim.state.arrays["id"][
            sim.state.arrays["kind"] == MATERIAL])
    except Exception as exc:  # a measure must not lose the run (as postprocess below)
        res.bulk_volume, warning = {"error": f"bulk volume failed: {exc!r}"}, None
    if warning is not None:
        res.warnings.append(warning)
        log(f"{warning_line(warning)}; particle ids: {warning['particle_ids']}")
    if res.status in ("completed", "stopped at max_steps"):
        try:
            res.metrics = mod.postprocess(res) if hasattr(mod, "postprocess") else {}
        except Exception as exc:  # analysis must not lose the run
            res.metrics = {"error": f"postprocess failed: {exc!r}"}
    res.summary = summary(res, base)
    if prog.resumed:
        res.summary["resumed"] = prog.resumed
    if out is not None:
        write_json(out / "summary.json", res.summary)
    log(f"{res.status}: {sim.state.step} steps to t = {sim.state.time:.4g} s in {res.wall_time:.2f} s "
        f"(+{res.compile_time:.2f} s compilation and first step), "
        f"{res.summary['performance']['particle_steps_per_s']:.4g} particle-steps/s")
    log(sim.timers.table(res.wall_time, max(sim.state.step, 1)))
    return res


def summary(res: RunResult, base: dict) -> dict:
    sim = res.sim
    steps = sim.state.step
    n = sim.state.n
    plan = sim.plan.as_dict()
    perf = {"wall_time_s": res.wall_time, "compile_time_s": res.compile_time,
            "particle_steps_per_s": (n * steps / res.wall_time) if res.wall_time > 0 and steps else 0.0,
            "steps_per_s": steps / res.wall_time if res.wall_time > 0 else 0.0,
            "stages_s": dict(sim.timers.seconds),
            "ppe_iterations_mean": sim.ppe_iterations / steps if steps else 0.0,
            "ppe_iterations_max": sim.ppe_max_iterations,
            "ppe_hierarchies": sim.hierarchy.builds if sim.hierarchy is not None else steps,
            "collisions": sim.collisions,
            "step_retries": sim.step_retries,
            "neighbour_list_regrowths": sim.nl_old.regrowths + sim.nl_new.regrowths,
            # of the process that wrote this summary (a resumed run: the last one's)
            "numba_threads": numba.get_num_threads()}
    return {**base, "status": res.status, "exit_code": res.exit_code, "diagnostic": res.diagnostic,
            "particles": particle_counts(sim), "steps": steps, "simulated_time": sim.state.time,
            "last_dt": sim.state.dt, "wall_time": res.wall_time, "compile_time": res.compile_time,
            "performance": perf, "plan": plan, "energy": sim.energy_budget(),
            # material particles thrown over the walls of an open tank (Scene.escape_above)
            "escaped": {"count": int(sim.state.ledger.get("escaped", 0)),
                        "first": sim.state.extra.get("escaped", [])[:100]},
            "metrics": json_safe(res.metrics),
            # extensions of the contract: the bulk's volume over the frames, and what the run
            # reported without stopping (each warning as a diagnostic: check, time, particle
            # ids, limit, detail)
            "bulk_volume": json_safe(res.bulk_volume), "warnings": json_safe(res.warnings)}
