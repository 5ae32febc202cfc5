"""The ``mps`` command line: ``mps run SCENARIO [...]``, ``mps run --resume DIR``, ``mps list``,
``mps sweep SCENARIO --grid NAME=V1,V2 [...]``, ``mps paper [--quick] [--out DIR]`` and
``mps animate DIR``.

Bad input is one line on stderr naming the field and the allowed range, exit code 2, no
traceback, nothing written. A run stopped by the blow-up detection exits 3; Ctrl-C exits 130.
"""
from __future__ import annotations

import argparse
import math
import sys
import time
from pathlib import Path

from .errors import InputError, SimulationUnstable


class _Parser(argparse.ArgumentParser):
    """argparse's own errors (an unknown option, an option's value of the wrong type) as the one
    line of every other bad input, exit code 2 (argparse prints its usage block first)."""

    def error(self, message):
        self.exit(2, f"error: {message} (`{self.prog} --help` lists the options)\n")


def _parse_sets(items: list[str]) -> dict[str, str]:
    out = {}
    for item in items or []:
        if "=" not in item:
            raise InputError("--set", f"expected NAME=VALUE, got {item!r}")
        k, v = item.split("=", 1)
        k = k.strip()
        if not k:
            raise InputError("--set", f"expected NAME=VALUE, got {item!r}")
        if k in out:
            raise InputError(k, "given twice with --set")
        out[k] = v
    return out


def _log(*parts, **kw) -> None:
    """The run's log on stdout, but its ``error:`` line (a blow-up) on stderr, where a script
    that keeps only the errors of a run looks for it."""
    error = bool(parts) and str(parts[0]).startswith("error:")
    print(*parts, **kw, file=sys.stderr if error else sys.stdout)


def _cmd_list(args) -> int:
    from . import registry
    from .params import parameters_of

    # read every definition first: a bad file (MPS_MATERIALS_PATH) is one error line, not a list
    # cut off after its scenarios
    catalogue = registry.materials_catalogue()
    print("scenarios:")
    for name in sorted(registry.scenarios()):
        mod = registry.scenario(name)
        print(f"  {name:<22} {getattr(mod, 'DESCRIPTION', '')}")
        if args.details:
            for pname, p in parameters_of(mod.Params).items():
                unit = f" [{p.unit}]" if p.unit else ""
                print(f"      {pname:<18} = {p.default!s:<12} {p.doc}{unit}; {p.allowed()}")
    print("materials:")
    for row in catalogue:
        print(f"  {row['name']:<22} ({row['model']}) {row['description']}")
        if args.details:
            cls = registry.model(row["model"])
            vals = registry.read_definition(Path(row["path"]))["values"]
            for p in cls.all_parameters():
                unit = f" [{p.unit}]" if p.unit else ""
                print(f"      {p.name:<18} = {vals.get(p.name, p.default)!s:<12} {p.doc}{unit}; {p.allowed()}")
    print("material models:")
    for key, (cls, provider) in sorted(registry.models().items()):
        print(f"  {key:<22} {cls.description} [{provider}]")
    return 0


def _resume(args, argv, sets, log):
    """``mps run [SCENARIO] --resume DIR [--set end_time=T]``: continue a stopped or killed run."""
    import json

    from .run import resume

    run_dir = Path(args.resume)
    for flag, given in (("--out", args.out), ("--overwrite", args.overwrite),
                        ("--unsafe-dt", args.unsafe_dt)):
        if given:
            raise InputError(flag, "not allowed with --resume: the run continues in its own folder "
                                   "with its own settings")
    other = sorted(set(sets) - {"end_time"})
    if other:
        raise InputError(other[0], "cannot change on --resume; allowed: --set end_time=VALUE only")
    if args.scenario is not None:
        try:
            recorded = json.loads((run_dir / "summary.json").read_text()).get("scenario")
        except (OSError, ValueError):
            recorded = None
        if recorded is not None and recorded != args.scenario:
            raise InputError("scenario", f"{run_dir} is a run of {recorded!r}, not {args.scenario!r}")
    return resume(run_dir, sets.get("end_time"), progress=not args.quiet, max_steps=args.max_steps,
                  command=["mps"] + list(argv), log=log, checkpoint_wall_s=args.checkpoint_every)


def _cmd_run(args, argv) -> int:
    from .render import render_in_subprocess
    from .run import simulate, warning_line

    sets = _parse_sets(args.set)
    log = (lambda *a, **k: None) if args.quiet else _log
    if not (math.isfinite(args.checkpoint_every) and args.checkpoint_every > 0):
        raise InputError("--checkpoint-every", f"got {args.checkpoint_every:g}; allowed (0, inf) seconds")
    if args.max_steps is not None and args.max_steps < 1:
        raise InputError("--max-steps", f"got {args.max_steps}; allowed an integer >= 1")
    if args.resume:
        res = _resume(args, argv, sets, log)
    elif args.scenario is None:
        raise InputError("scenario", "missing; allowed: a name from `mps list`, or --resume DIR")
    else:
        out = Path(args.out) if args.out else \
            Path("runs") / f"{args.scenario}_{time.strftime('%Y%m%d-%H%M%S')}"
        res = simulate(args.scenario, sets, out, overwrite=args.overwrite, unsafe_dt=args.unsafe_dt,
                       progress=not args.quiet, max_steps=args.max_steps,
                       command=["mps"] + list(argv), log=log, checkpoint_wall_s=args.checkpoint_every)
    if args.quiet:  # the log is off, but what the run reports is not: its warnings, a blow-up
        for w in res.warnings:
            print(warning_line(w), file=sys.stderr)
        if res.status == "unstable":
            print(f"error: {SimulationUnstable(**res.diagnostic)}", file=sys.stderr)
    if args.plot and res.out_dir is not None and res.status != "unstable":
        from . import registry

        mod = registry.scenario(res.scenario)
        times = list(getattr(mod, "SNAPSHOT_TIMES", ())) + [res.sim.state.time]
        ok, msg = render_in_subprocess(res.out_dir, times, pile=getattr(mod, "PILE_METRIC", None),
                                       populations=getattr(mod, "POPULATION_PLOTS", False))
        print(msg if ok else f"warning: {msg}", file=sys.stderr if not ok else sys.stdout)
        plot = getattr(mod, "plot", None)
        if ok and plot is not None:
            plot(res)
    print(f"output: {res.out_dir}")
    return res.exit_code


def _workers(text: str | None) -> int | None:
    """``--workers N`` of ``mps sweep`` and ``mps paper`` (None: one per core)."""
    if text is None:
        return None
    try:
        return int(text)
    except ValueError:
        raise InputError("--workers", f"cannot read {text!r}; allowed: an integer >= 1") from None


def _cmd_sweep(args) -> int:
    """``mps sweep``: every combination of the grids, one run each, on Dask (:mod:`.sweep`).

    Exit code 0 when every run completed, 1 when any did not (the table says which), 2 for bad
    input (nothing run), 130 on Ctrl-C."""
    from .sweep import parse_grid, run_sweep, sweep_exit_code

    rows = run_sweep(args.scenario, parse_grid(args.grid), _parse_sets(args.set), out=args.out,
                     workers=_workers(args.workers), scheduler=args.scheduler, progress=not args.quiet,
                     log=(lambda *a, **k: None) if args.quiet else print)
    for row in rows:
        if row["status"] != "completed":
            print(f"{row['run']}: {row['status']}: {row['error']}", file=sys.stderr)
    return sweep_exit_code(rows)


def _cmd_paper(args) -> int:
    """``mps paper``: every run of the paper's studies through ``mps sweep``, figures and
    ``report.md`` (:mod:`.paper`). Exit code 0 when every run completed and every figure was
    drawn, 1 otherwise (the report says which), 2 for bad input, 130 on Ctrl-C."""
    from .paper import build_paper, default_out, plan

    preset = "quick" if args.quick else "paper"
    if args.dry_run:
        for item in plan(preset):
            counts = ", ".join(f"{k} {v:,}" for k, v in item["particles"].items())
            print(f"{item['scenario']}/{item['run']}: l0 = {item['l0']:.4g} m, end {item['end_time']:g} s; "
                  f"{counts}\n    {item['command']}")
        return 0
    log = (lambda *a, **k: None) if args.quiet else print
    res = build_paper(args.out or default_out(preset), preset, workers=_workers(args.workers),
                      scheduler=args.scheduler, progress=not args.quiet, log=log)
    for name in res.failed:
        print(f"run not completed: {name} (see {res.report})", file=sys.stderr)
    if res.missing_figures:
        print(f"{len(res.missing_figures)} figures not drawn (see {res.report})", file=sys.stderr)
    print(f"report: {res.report}")
    return res.exit_code


def _cmd_animate(args) -> int:
    """``mps animate``: a GIF or MP4 of a run's frames, rendered in a child process (:mod:`.animate`)."""
    from .animate import animate_in_subprocess, check_animation

    out, fps = check_animation(Path(args.dir), args.by, args.out, args.fps)
    ok, msg = animate_in_subprocess(Path(args.dir), args.by, out, fps)
    print(msg if ok else f"error: {msg}", file=sys.stdout if ok else sys.stderr)
    return 0 if ok else 1


def _cluster_args(parser) -> None:
    """``--workers`` and ``--scheduler`` of ``mps sweep`` and ``mps paper``."""
    parser.add_argument("--workers", default=None,
                        help="worker processes of the local cluster (default: one per core)")
    parser.add_argument("--scheduler", metavar="ADDRESS",
                        help="use the Dask scheduler at ADDRESS (tcp://host:8786) instead of a local cluster")


def main(argv: list[str] | None = None) -> int:
    argv = list(sys.argv[1:] if argv is None else argv)
    ap = _Parser(prog="mps", description="multiphase-mps: grains and liquids with MPS")
    sub = ap.add_subparsers(dest="command", required=True)
    r = sub.add_parser("run", help="run a scenario")
    r.add_argument("scenario", nargs="?", help="a scenario from `mps list` (optional with --resume)")
    r.add_argument("--out", help="output folder (default: runs/SCENARIO_TIMESTAMP)")
    r.add_argument("--set", action="append", metavar="NAME=VALUE", default=[],
                   help="set a scenario parameter (repeatable); `mps list --details` lists them")
    r.add_argument("--plot", action="store_true", help="render PNG snapshots (pyvista, off-screen)")
    r.add_argument("--overwrite", action="store_true",
                   help="replace the earlier run in the output folder (one that holds summary.json)")
    r.add_argument("--unsafe-dt", action="store_true", help="let a fixed dt pass its stability limit")
    r.add_argument("--max-steps", type=int, default=None, help="stop after this many steps")
    r.add_argument("--resume", metavar="DIR",
                   help="continue the stopped or killed run in DIR from its checkpoint")
    r.add_argument("--checkpoint-every", type=float, default=60.0, metavar="SECONDS",
                   help="wall seconds between checkpoints besides the one after every frame (60)")
    r.add_argument("--quiet", action="store_true", help="no progress bar or tables")
    sw = sub.add_parser("sweep", help="run every combination of a parameter grid on Dask")
    sw.add_argument("scenario", help="a scenario from `mps list`")
    sw.add_argument("--grid", action="append", metavar="NAME=V1,V2,...", default=[],
                    help="values of one parameter (repeatable; every combination is one run; "
                         "separate with ';' instead where a value holds commas)")
    sw.add_argument("--set", action="append", metavar="NAME=VALUE", default=[],
                    help="a parameter common to every run (repeatable)")
    sw.add_argument("--out", help="sweep folder (default: runs/sweep_SCENARIO); re-running into it "
                                  "skips the completed runs")
    _cluster_args(sw)
    sw.add_argument("--quiet", action="store_true", help="no progress bar")
    pa = sub.add_parser("paper", help="regenerate the paper's results (through mps sweep) into a "
                                      "Markdown report beside the paper's numbers")
    pa.add_argument("--quick", action="store_true",
                    help="coarse resolution (l0 = 1 cm) and short runs, under 15 minutes on 2 cores; "
                         "not the paper's resolution (default: the paper's particle counts and times)")
    pa.add_argument("--out", help="report folder (default: runs/paper, with --quick runs/paper_quick); "
                                  "re-running into it reuses the finished runs")
    _cluster_args(pa)
    pa.add_argument("--dry-run", action="store_true",
                    help="list every run with its resolved l0, end time and particle counts; run nothing")
    pa.add_argument("--quiet", action="store_true", help="no progress bars")
    an = sub.add_parser("animate", help="a GIF or MP4 of a run's frames (pyvista, off-screen)")
    an.add_argument("dir", metavar="DIR", help="a run folder (with frames.pvd)")
    an.add_argument("--by", default="material", help="colour by material, pressure or speed")
    an.add_argument("--out", help="FILE.gif or FILE.mp4 (default: DIR/animation_BY.mp4)")
    an.add_argument("--fps", default="10", help="frames per second of the animation (10)")
    lst = sub.add_parser("list", help="list scenarios and materials")
    lst.add_argument("--details", action="store_true", help="every parameter with unit and range")
    args = ap.parse_args(argv)
    try:
        if args.command == "list":
            return _cmd_list(args)
        if args.command == "sweep":
            return _cmd_sweep(args)
        if args.command == "paper":
            return _cmd_paper(args)
        if args.command == "animate":
            return _cmd_animate(args)
        return _cmd_run(args, argv)
    except InputError as exc:
        print(f"error: {exc.field}: {exc.message}", file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        print("interrupted", file=sys.stderr)
        return 130


if __name__ == "__main__":
    sys.exit(main())
