"""``mps paper``: every sweep run (or reused) on one local Dask cluster, then the report's
sections built, drawn and written (:func:`build_paper`)."""
from __future__ import annotations

import contextlib
import json
import logging
import os
import sys
import time
from dataclasses import dataclass
from pathlib import Path

from ..errors import InputError
from .drawing import draw, render_jobs_main
from .report import Report, Run
from .sections import SECTIONS
from .studies import REPORT_JSON, SWEEPS, Preset, _preset, _studies, default_out, study_sets
from .writing import write_report


@dataclass
class PaperResult:
    report: Path
    rows: dict           # scenario -> the sweep's rows
    failed: list         # names "scenario/run" of the runs that did not complete
    missing_figures: list  # figure files not drawn

    @property
    def exit_code(self) -> int:
        return 1 if self.failed or self.missing_figures else 0


def check_out(out: Path, preset: Preset) -> None:
    """The report folder is new, or holds a report of the same preset."""
    from ..run import check_writable

    check_writable(out)
    try:
        old = json.loads((out / REPORT_JSON).read_text()).get("preset")
    except (OSError, ValueError, AttributeError):
        return
    if old != preset.name:
        raise InputError("--out", f"{out} holds the report of the {old!r} preset; allowed: a new "
                                  f"folder, or the same preset ({'--quick' if old == 'quick' else 'no --quick'})")


@contextlib.contextmanager
def local_cluster(workers: int | None, tasks: int):
    """One local Dask cluster for all the report's sweeps (its address), as ``mps sweep``'s own:
    ``workers`` processes (default: one per core, at most one per run to do), one thread and one
    numba/OpenMP/BLAS thread each. Its workers start once, not once per sweep.

    A spawned worker imports numba before its nanny applies the environment, so the variables
    are set in this process while the workers are spawned (they inherit them) and restored at
    once (this process compiles nothing meanwhile)."""
    from dask.distributed import LocalCluster

    from ..sweep import WORKER_ENV, machine_cores

    n = workers or max(1, min(machine_cores(), tasks))
    saved = {k: os.environ.get(k) for k in WORKER_ENV}
    os.environ.update(WORKER_ENV)
    try:
        cluster = LocalCluster(n_workers=n, threads_per_worker=1, processes=True,
                               dashboard_address=None, env=WORKER_ENV, silence_logs=logging.ERROR)
    finally:
        for k, v in saved.items():
            if v is None:
                os.environ.pop(k, None)
            else:
                os.environ[k] = v
    with cluster:
        yield cluster.scheduler_address


def build_paper(out: Path | str | None = None, preset: str | Preset = "paper", workers: int | None = None,
                scheduler: str | None = None, progress: bool = True, log=print, only=None,
                extra_sets: dict | None = None, chart_backend: str = "auto") -> PaperResult:
    """Run (or reuse) every sweep of the report, draw its figures, write ``report.md``.

    ``preset``: ``paper``, ``quick`` or a :class:`Preset`; ``only``: a subset of the scenarios
    (the report then has only their sections); ``extra_sets``: ``{scenario: {NAME: VALUE}}``
    added to a sweep's common values. Raises :class:`InputError` for bad input before any run.
    """
    from ..sweep import check_sweep, check_sweep_folder, plan_runs, run_state, run_sweep

    t0 = time.perf_counter()
    preset = _preset(preset)
    studies = _studies(only)
    if chart_backend not in ("auto", "matplotlib", "pyvista"):
        raise InputError("chart_backend", f"got {chart_backend!r}; allowed: auto, matplotlib, pyvista")
    out = Path(out if out is not None else default_out(preset.name)).resolve()
    check_out(out, preset)
    plans = [(s, study_sets(preset, s, extra_sets)) for s in studies]
    for study, sets in plans:  # every sweep's input before the first one runs
        check_sweep(study.scenario, study.grid, sets)
        check_sweep_folder(out / SWEEPS / study.scenario, study.scenario, sets)
    if workers is not None and scheduler:
        raise InputError("--workers", "sizes the local cluster; not allowed with --scheduler")
    if workers is not None and workers < 1:
        raise InputError("--workers", f"got {workers}; allowed: an integer >= 1")
    todo = sum(run_state(out / SWEEPS / study.scenario / r.name, study.scenario, r.overrides) != "skip"
               for study, sets in plans for r in plan_runs(study.grid, sets))
    # ------------------------------------------------------------ nothing written before here
    (out / SWEEPS).mkdir(parents=True, exist_ok=True)
    rows = {}
    with local_cluster(workers, todo) if todo and not scheduler else contextlib.nullcontext(scheduler) \
            as address:
        for study, sets in plans:
            rows[study.scenario] = run_sweep(study.scenario, study.grid, sets,
                                             out / SWEEPS / study.scenario, scheduler=address,
                                             progress=progress, log=log)
    rep = Report(out, preset)
    sections = []
    for study, sets in plans:
        runs = [Run(study.scenario, row, out / SWEEPS / study.scenario / row["run"], study.grid)
                for row in rows[study.scenario]]
        sections.append((study, sets, SECTIONS[study.scenario](rep, runs)))
    draw(rep, chart_backend, log=log)
    path = write_report(rep, sections, time.perf_counter() - t0)
    failed = [f"{s}/{r['run']}" for s, rs in rows.items() for r in rs if r["status"] != "completed"]
    missing = [p.file or p.label for p in rep.panels() if p.job is not None and not p.drawn]
    log(f"report: {path} ({len(rep.panels())} figure panels, {len(missing)} not drawn; "
        f"{sum(len(r) for r in rows.values()) - len(failed)} of {sum(len(r) for r in rows.values())} "
        "runs completed)")
    return PaperResult(path, rows, failed, missing)


def main(argv=None) -> int:
    """``python -m multiphase_mps.paper [...]``: as ``mps paper``; ``--render-jobs FILE`` is the
    rendering child's entry."""
    argv = list(sys.argv[1:] if argv is None else argv)
    if argv[:1] == ["--render-jobs"] and len(argv) == 2:
        return render_jobs_main(Path(argv[1]))
    from ..cli import main as cli_main

    return cli_main(["paper", *argv])
