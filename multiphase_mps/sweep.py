"""Parameter sweeps on Dask: every combination of a grid of ``--set`` values, one run each.

``mps sweep SCENARIO --grid NAME=V1,V2,... [--grid ...] [--set NAME=VALUE ...]`` (or
:func:`run_sweep`) runs each combination of the grids as an independent :func:`~.run.simulate`
on ``dask.distributed``: a :class:`~distributed.LocalCluster` sized to the machine by default
(one worker process per core, one thread per worker, one numba/OpenMP/BLAS thread each), or the
workers of an existing scheduler with ``scheduler=ADDRESS``, so that the same sweep runs on a
cluster (dask-jobqueue for SLURM/PBS: see the README). Each task gets plain strings (scenario,
overrides, folder) and hands back one small row; the frames stay on disk.

The sweep folder holds one run folder per combination, named after its grid values in grid
order (``mu=0.1,drop_height=0.34``; characters other than letters, digits and ``._+-=,`` become
``_``, and such a name, or one longer than :data:`MAX_NAME` characters, gets a hash of the exact
values appended), and the table of all runs, ``sweep.csv`` and ``sweep.json``, rewritten
atomically after every finished run. Its columns (:func:`summary_row`): ``run`` (the folder
name), one column per grid parameter (the value as given), ``status`` (``completed``,
``unstable``, ``interrupted`` as in ``summary.json``; ``failed`` for an exception, bad input
included; ``pending`` while not run), ``exit_code`` (the ``mps run`` code: 0, 2 bad input, 3
unstable, 130 interrupted; 1 for any other exception), ``action`` (``run``, ``rerun``,
``resumed``, ``skipped``), ``error`` (``FIELD: MESSAGE`` of bad input, the exception, or the
blow-up diagnostic), ``wall_time_s`` (the run's wall seconds with compilation, from its
summary; for a run that failed before writing one, the seconds until it failed), ``steps``,
``simulated_time``, ``warnings`` (the checks the run warned about without stopping, such as
``volume``; empty when none) and ``bulk_volume_drift`` (``summary.json`` → ``bulk_volume``),
``worker`` and ``numba_threads`` (where and with how many threads it ran), and
``metrics.KEY.SUBKEY``: every scalar of the summary's ``metrics``, flattened (lists such as
profiles and time series stay in the run's ``summary.json``).

Re-running a sweep into the same folder continues it:

- a run whose ``summary.json`` says ``completed`` for the same scenario and overrides is
  skipped (not submitted);
- a run that was stopped part-way (status ``running`` after a kill, ``interrupted``, or
  ``stopped at max_steps``, with its ``checkpoint.npz`` and the same overrides) is resumed from
  its checkpoint (:func:`~.run.resume`: the same frames as an uninterrupted run); if the
  resume fails, the run starts again from scratch;
- anything else (failed, unstable, missing, other settings) is run again from scratch in a
  cleared folder.

The sweep's scenario and ``--set`` values are recorded in ``sweep.json``; a folder holding a
sweep with other ones, or files that are not a sweep, is refused. Validated before anything
starts (one line, exit 2): the scenario, the ``--grid`` syntax, empty or repeated values,
parameter names, a name in both ``--grid`` and ``--set``, and each ``--set`` value on its own.
A bad *grid* value is left to its runs, which are recorded as failed while the others go on.

Ctrl-C cancels what has not started, closes the cluster (the local workers stop, so a run
caught part-way keeps its last checkpoint and is resumed next time), writes the table with the
runs not finished as ``pending`` and exits 130. Workers of an external scheduler finish the
run they are in. Run one sweep per folder at a time.
"""
from __future__ import annotations

import contextlib
import csv
import hashlib
import io
import itertools
import json
import logging
import os
import re
import sys
import time
from dataclasses import dataclass
from pathlib import Path

from .errors import InputError

TABLE_CSV = "sweep.csv"
TABLE_JSON = "sweep.json"
SCHEMA_VERSION = 1
#: longest run-folder name kept as it is; longer ones are cut and get a hash
MAX_NAME = 120
#: the environment of each local worker process (the nanny's ``env``). numba reads its variable
#: once, at import, and a spawned worker has imported numba before the nanny applies this
#: (multiprocessing re-imports the main module, ``mps``, which imports this package), so each
#: task also lowers numba to one thread itself (:func:`run_one`). Setting the variable in this
#: process instead could stop a numba already running here ("Cannot set NUMBA_NUM_THREADS to a
#: different value once the threads have been launched", at its next compilation).
WORKER_ENV = {"NUMBA_NUM_THREADS": "1", "OMP_NUM_THREADS": "1", "OPENBLAS_NUM_THREADS": "1",
              "MKL_NUM_THREADS": "1"}
#: statuses of a run stopped part-way with a checkpoint: resumable
PARTIAL = ("running", "interrupted", "stopped at max_steps")
#: columns before the grid parameters and after them, in table order
_LEAD = ("run",)
_FIXED = ("status", "exit_code", "action", "error", "wall_time_s", "steps", "simulated_time",
          "worker", "numba_threads")


@dataclass(frozen=True)
class Run:
    """One combination of the grid: its folder name, its grid values and all its overrides."""

    name: str
    values: dict
    overrides: dict


# ------------------------------------------------------------------------------ input

def parse_grid(items: list[str]) -> dict[str, list[str]]:
    """``["mu=0.1,0.2", "drop_height=0.17,0.34"]`` to ``{"mu": ["0.1", "0.2"], ...}``.

    Values are split on ``,``, or on ``;`` where the text holds one (for values that contain
    commas themselves: ``--grid "populations=a,b,c;d,e,f"``); each is stripped of spaces.
    """
    grid: dict[str, list[str]] = {}
    for item in items or []:
        name, sep, text = item.partition("=")
        name = name.strip()
        if not sep or not name:
            raise InputError("--grid", f"expected NAME=V1,V2,..., got {item!r}")
        if name in grid:
            raise InputError(name, "given twice with --grid")
        grid[name] = [v.strip() for v in text.split(";" if ";" in text else ",")]
    return grid


def check_sweep(scenario: str, grid: dict[str, list[str]], sets: dict[str, str]) -> None:
    """Refuse, before anything runs, what would spoil every run of the sweep (:class:`InputError`).

    Every value is parsed against its parameter's type and range, so a typo (``dim=2,5``,
    ``mu=0.2,-1``) is refused before the valid runs take their time; what fails only in its
    combination (an opening wider than the container, an l0 too coarse for one geometry) fails
    its own runs, which the table records.
    """
    from . import registry
    from .params import parameters_of

    spec = parameters_of(registry.scenario(scenario).Params)
    if not grid:
        raise InputError("--grid", "missing; give at least one --grid NAME=V1,V2,...")
    for name, values in grid.items():
        if name in sets:
            raise InputError(name, "given both in --grid and --set; allowed: one of them")
        if not values or any(v == "" for v in values):
            raise InputError(name, f"empty value in --grid {name}={','.join(values)}; allowed: "
                                   "NAME=V1,V2,... with no empty value")
        if len(set(values)) != len(values):
            twice = next(v for v in values if values.count(v) > 1)
            raise InputError(name, f"value {twice!r} given twice in --grid")
    for name in (*grid, *sets):
        if name not in spec:
            raise InputError(name, f"unknown parameter; this scenario has: {', '.join(spec)}")
    for name, text in sets.items():
        spec[name].parse(text)
    for name, values in grid.items():
        for text in values:
            spec[name].parse(text)


def run_name(values: dict[str, str]) -> str:
    """The folder name of a run: ``NAME=VALUE`` pairs in grid order, joined by commas, sanitised."""
    raw = ",".join(f"{k}={v}" for k, v in values.items())
    name = re.sub(r"[^A-Za-z0-9._+\-=,]", "_", raw)
    if name != raw or len(name) > MAX_NAME:
        digest = hashlib.sha1(json.dumps(values).encode()).hexdigest()[:8]
        name = f"{name[:MAX_NAME - 9]}-{digest}"
    return name


def plan_runs(grid: dict[str, list[str]], sets: dict[str, str]) -> list[Run]:
    """Every combination of the grid (the first grid varies slowest), with the common ``sets``."""
    runs = []
    for combo in itertools.product(*grid.values()):
        values = dict(zip(grid, combo))
        runs.append(Run(run_name(values), values, {**sets, **values}))
    return runs


def check_sweep_folder(out: Path, scenario: str, sets: dict[str, str]) -> None:
    """A sweep folder is new, empty, or holds a sweep of the same scenario and ``--set`` values."""
    from .run import check_writable

    check_writable(out)
    if not out.is_dir() or not any(out.iterdir()):
        return
    try:
        old = json.loads((out / TABLE_JSON).read_text())
    except FileNotFoundError:
        raise InputError("--out", f"{out} holds files but no {TABLE_JSON}: not a sweep folder; "
                                  "choose a new or empty folder") from None
    except ValueError as exc:
        raise InputError("--out", f"{out / TABLE_JSON} is not readable JSON ({exc})") from None
    if old.get("scenario") != scenario or old.get("sets") != sets:
        raise InputError("--out", f"{out} holds a sweep of {old.get('scenario')!r} with --set "
                                  f"{old.get('sets')}; allowed: the same scenario and --set values, "
                                  "or a new folder")


def run_state(run_dir: Path, scenario: str, overrides: dict[str, str]) -> str:
    """What a re-run does with ``run_dir``: ``skip``, ``resume``, ``run`` (new) or ``rerun``."""
    try:
        s = json.loads((run_dir / "summary.json").read_text())
    except FileNotFoundError:
        return "rerun" if run_dir.exists() and any(run_dir.iterdir()) else "run"
    except ValueError:
        return "rerun"
    if s.get("scenario") != scenario or s.get("overrides") != overrides:
        return "rerun"
    if s.get("status") == "completed":
        return "skip"
    if s.get("status") in PARTIAL and (run_dir / "checkpoint.npz").exists():
        return "resume"
    return "rerun"


# ------------------------------------------------------------------------------ one run

def flatten_metrics(metrics: dict, prefix: str = "metrics") -> dict:
    """The scalars of a nested metrics dict as ``{"metrics.pile.stack_height": 0.15, ...}``."""
    out = {}
    for key, value in metrics.items():
        name = f"{prefix}.{key}"
        if isinstance(value, dict):
            out.update(flatten_metrics(value, name))
        elif value is None or isinstance(value, (bool, int, float, str)):
            out[name] = value
    return out


def summary_row(summary: dict) -> dict:
    """The table columns that come from a run's ``summary.json``."""
    diag = summary.get("diagnostic")
    error = None
    if diag:
        error = (f"unstable at step {diag.get('step')}, t = {diag.get('time')} s: "
                 f"{diag.get('check')}: {diag.get('detail')}")
    bulk = summary.get("bulk_volume") or {}
    return {"status": summary.get("status"), "exit_code": summary.get("exit_code"), "error": error,
            "wall_time_s": summary.get("wall_time", 0.0) + summary.get("compile_time", 0.0),
            "steps": summary.get("steps"), "simulated_time": summary.get("simulated_time"),
            # what the run reported without stopping (its checks, e.g. "volume"), and the bulk's
            # volume drift it is judged on (summary.json → warnings, bulk_volume)
            "warnings": " ".join(w.get("check", "") for w in summary.get("warnings") or []),
            "bulk_volume_drift": bulk.get("drift"),
            **flatten_metrics(summary.get("metrics") or {})}


def failure_row(exc: BaseException, seconds: float | None = None) -> dict:
    """The columns of a run that raised: bad input exits 2 (``FIELD: MESSAGE``), anything else 1."""
    if isinstance(exc, InputError):
        return {"status": "failed", "exit_code": 2, "error": f"{exc.field}: {exc.message}",
                "wall_time_s": seconds}
    return {"status": "failed", "exit_code": 1, "error": f"{type(exc).__name__}: {exc}",
            "wall_time_s": seconds}


def run_command(scenario: str, overrides: dict[str, str], run_dir: str) -> list[str]:
    """The ``mps run`` line that makes the same run (recorded in its ``summary.json``)."""
    return ["mps", "run", scenario, "--out", run_dir] + [
        a for k, v in overrides.items() for a in ("--set", f"{k}={v}")]


def _worker_name() -> str | None:
    try:
        from distributed import get_worker

        return get_worker().address
    except (ImportError, ValueError):
        return None


def run_one(scenario: str, overrides: dict[str, str], run_dir: str, action: str,
            numba_threads: int | None = None) -> dict:
    """The Dask task: one run into ``run_dir`` (``action``: ``run``, ``rerun`` or ``resume``).

    ``numba_threads``: lower numba's thread count to this (the local cluster passes 1); None
    keeps the worker's own. Never raises: an exception becomes a ``failed`` row, so that the
    sweep goes on.
    """
    import numba

    from .run import resume, simulate

    def quiet(*a, **k):
        return None

    t0 = time.perf_counter()
    if numba_threads is not None:
        numba.set_num_threads(max(1, min(numba_threads, numba.config.NUMBA_NUM_THREADS)))
    info = {"action": action, "worker": _worker_name(), "numba_threads": numba.get_num_threads()}
    command = run_command(scenario, overrides, run_dir)
    try:
        res = None
        if action == "resume":
            try:
                res = resume(Path(run_dir), progress=False, log=quiet, command=command)
                info["action"] = "resumed"
            except Exception:  # a checkpoint that cannot be continued: start the run again
                info["action"] = "rerun"
        if res is None:
            res = simulate(scenario, overrides, Path(run_dir), overwrite=True, progress=False,
                           log=quiet, command=command)
        return {**info, **summary_row(res.summary)}
    except Exception as exc:
        return {**info, **failure_row(exc, time.perf_counter() - t0)}


# ------------------------------------------------------------------------------ the table

def write_table(out: Path, header: dict, rows: list[dict]) -> None:
    """``sweep.csv`` (one row per run, the union of all columns) and ``sweep.json``, atomically."""
    from .output import json_safe, write_json

    columns: dict[str, None] = {}
    for row in rows:
        columns.update(dict.fromkeys(row))
    buf = io.StringIO()
    w = csv.DictWriter(buf, fieldnames=list(columns), lineterminator="\n")
    w.writeheader()
    w.writerows({k: ("" if v is None else v) for k, v in row.items()} for row in rows)
    tmp = out / (TABLE_CSV + ".tmp")
    tmp.write_text(buf.getvalue())
    os.replace(tmp, out / TABLE_CSV)
    counts: dict[str, int] = {}
    for row in rows:
        counts[row["status"]] = counts.get(row["status"], 0) + 1
    write_json(out / TABLE_JSON, json_safe({**header, "counts": counts, "runs": rows}))


def read_table(out: Path) -> list[dict]:
    """The rows of ``out/sweep.json``."""
    return json.loads((Path(out) / TABLE_JSON).read_text())["runs"]


def sweep_exit_code(rows: list[dict]) -> int:
    """0 when every run completed, 1 when any did not (the table says which and why)."""
    return 0 if all(r["status"] == "completed" for r in rows) else 1


# ------------------------------------------------------------------------------ the sweep

def machine_cores() -> int:
    """Cores this process may use (its affinity mask where the OS has one)."""
    try:
        return len(os.sched_getaffinity(0))
    except AttributeError:
        return os.cpu_count() or 1


@contextlib.contextmanager
def dask_client(workers: int | None, scheduler: str | None, tasks: int):
    """A client of ``scheduler``, or of a local cluster of ``workers`` processes (default: one per
    core, at most one per task), each with one thread and :data:`WORKER_ENV`; closed on exit."""
    from dask.distributed import Client, LocalCluster

    if scheduler:
        try:
            client = Client(scheduler)
        except (OSError, TimeoutError, ValueError, TypeError) as exc:
            raise InputError("--scheduler", f"cannot connect to {scheduler!r}: {exc}") from None
        with client:
            yield client
        return
    n = workers or max(1, min(machine_cores(), tasks))
    with LocalCluster(n_workers=n, threads_per_worker=1, processes=True, dashboard_address=None,
                      env=WORKER_ENV, silence_logs=logging.ERROR) as cluster, Client(cluster) as client:
        yield client


def run_sweep(scenario: str, grid: dict[str, list[str]], sets: dict[str, str] | None = None,
              out: Path | str | None = None, workers: int | None = None, scheduler: str | None = None,
              progress: bool = True, log=print) -> list[dict]:
    """Run every combination of ``grid`` (with the common ``sets``) on Dask; returns the table.

    ``out``: the sweep folder (default ``runs/sweep_SCENARIO``); run ``row["run"]`` is in
    ``out / row["run"]``. ``workers``: size of the local cluster (default: the cores, at most
    one per run to do); ``scheduler``: the address of a running scheduler to use instead
    (its workers must see ``out`` at the same path). Raises :class:`InputError` for bad input
    before anything runs; a failed run is a row with ``status`` ``failed``. The rows are in
    grid order (:func:`plan_runs`); see the module docstring for the columns.
    """
    sets = dict(sets or {})
    grid = {k: [str(v) for v in vs] for k, vs in grid.items()}
    check_sweep(scenario, grid, sets)
    if workers is not None and scheduler:
        raise InputError("--workers", "sizes the local cluster; not allowed with --scheduler")
    if workers is not None and workers < 1:
        raise InputError("--workers", f"got {workers}; allowed: an integer >= 1")
    out = Path(out if out is not None else Path("runs") / f"sweep_{scenario}").resolve()
    check_sweep_folder(out, scenario, sets)
    runs = plan_runs(grid, sets)
    rows = {r.name: {"run": r.name, **r.values, "status": "pending"} for r in runs}
    todo = []
    for r in runs:
        action = run_state(out / r.name, scenario, r.overrides)
        if action == "skip":
            summary = json.loads((out / r.name / "summary.json").read_text())
            rows[r.name].update(action="skipped", **summary_row(summary))
        else:
            todo.append((r, action))
    header = {"schema_version": SCHEMA_VERSION, "scenario": scenario, "grid": grid, "sets": sets}

    def table() -> list[dict]:
        ordered = [{c: row.get(c) for c in (*_LEAD, *grid, *_FIXED)} | row for row in rows.values()]
        write_table(out, header, ordered)
        return ordered

    log(f"sweep of {scenario}: {len(runs)} runs into {out}, {len(runs) - len(todo)} already complete")
    with dask_client(workers, scheduler, len(todo)) if todo else contextlib.nullcontext() as client:
        # ------------------------------------------------------------ nothing written before here
        out.mkdir(parents=True, exist_ok=True)
        table()
        if todo:
            _compute(client, scenario, todo, out, rows, table, None if scheduler else 1, progress, log)
    final = table()
    done = sum(r["status"] == "completed" for r in final)
    log(f"{done} of {len(final)} runs completed; table: {out / TABLE_CSV}")
    return final


def _compute(client, scenario, todo, out, rows, table, threads, progress, log) -> None:
    """Submit the runs to do, fill their rows as they finish (rewriting the table each time)."""
    from dask.distributed import as_completed
    from tqdm import tqdm

    n_workers = len(client.scheduler_info(n_workers=-1)["workers"])
    log(f"{len(todo)} runs on {n_workers} Dask workers ({client.scheduler.address})")
    futures = {client.submit(run_one, scenario, r.overrides, str(out / r.name), action, threads,
                             pure=False): r.name for r, action in todo}
    bar = tqdm(total=len(rows), initial=len(rows) - len(todo), unit="run", file=sys.stderr,
               disable=not progress, desc=scenario)
    failed = 0
    try:
        for fut in as_completed(futures):
            try:
                result = fut.result()
            except Exception as exc:  # the worker died (KilledWorker) or the task was lost
                result = failure_row(exc)
            rows[futures[fut]].update(result)
            failed += result["status"] != "completed"
            bar.set_postfix_str(f"{failed} not completed", refresh=False)
            bar.update(1)
            table()
    except BaseException:  # Ctrl-C, or the scheduler lost: keep what finished, stop the rest
        client.cancel(list(futures))
        table()
        raise
    finally:
        bar.close()
