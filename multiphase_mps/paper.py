"""``mps paper [--quick] [--out DIR]``: the paper's results regenerated, set beside its numbers.

Every run goes through :func:`multiphase_mps.sweep.run_sweep`, one sweep per scenario (so the
runs use every core, or the workers of ``--scheduler``), into ``DIR/sweeps/SCENARIO/RUN``:

====================  ========================================================  ===============
sweep                 grid                                                      paper
====================  ========================================================  ===============
``dam_break``         ``material`` = water, grains_mu02                          Figs. 2-3, 6a
``cargo_dump``        ``material`` = water, grains_mu01..03 x ``drop_height``    Figs. 5-8
                      = 0.17, 0.34 m
``lamination``        ``uniform_mu`` = none (Table 3), 0.2, 0.4                  Figs. 10-13
``liquid_layering``   ``nu`` = 1e-2, 1e-6 m2/s (Table 4)                         Fig. 14
====================  ========================================================  ===============

The common ``--set`` values of each sweep are the *preset*: ``paper`` (the default: the
scenarios' own resolutions, the paper's particle counts and times) or ``quick`` (coarse
l0 = 1 cm and short end times, under 15 minutes on 2 cores; the report says so at its top).
Running ``mps paper`` again into the same folder skips the finished runs (the sweep's resume),
re-renders the figures and rewrites the report; a folder holding another preset's report is
refused.

``DIR/report.md`` holds, per paper item, a table of our numbers beside the paper's ("not
given" where the paper has none), the figures (PNGs beside the report, ``figNN_*.png``) and the
settings of every run with the ``mps run`` line that makes it alone. Every number is read from
the run's ``summary.json``; ``DIR/report.json`` lists each with the run and the metric it came
from, and every figure with whether it was drawn. Particle snapshots are rendered by
:mod:`multiphase_mps.render` in child processes (a missing GL stack crashes a renderer, not
this process); the line charts (Fig. 6b, Fig. 8a) use matplotlib where it is installed and
pyvista's off-screen charts otherwise.

A run that fails (bad input, unstable) is a row marked failed with its diagnostic, its figures
are left out with the reason, and the rest of the report is still written. Exit code
(:attr:`PaperResult.exit_code`): 0 when every run completed and every figure was drawn, 1
otherwise, 2 for bad input (nothing run), 130 on Ctrl-C.
"""
from __future__ import annotations

import contextlib
import importlib.util
import json
import logging
import math
import os
import shlex
import shutil
import subprocess
import sys
import time
from dataclasses import dataclass, field
from pathlib import Path

from .errors import InputError

REPORT = "report.md"
REPORT_JSON = "report.json"
SWEEPS = "sweeps"
SCHEMA_VERSION = 1

#: the paper's own numbers (section 3 and 4 of Kim, Kim, Jang & Cho; method.md section 4)
PAPER_ANGLE_MPS = 22.3  # deg, cargo dump, mu 0.1, low drop (section 4, Fig. 8a)
PAPER_ANGLE_DEM = 22.5  # deg, the same case by DEM (LIGGGHTS)
PAPER_PARTICLES = {"dam_break water": 4300, "dam_break grains": 1800, "cargo_dump": 2938}
PAPER_WALL_PARTICLES_CARGO = 3652
NOT_GIVEN = "not given"

#: the times of the paper's snapshot figures (each figure also shows the run's end)
SNAPSHOT_TIMES = {
    "dam_break": (0.1, 0.2, 0.3, 0.4),   # Fig. 3 (its last column, 10 s, is the end)
    "cargo_dump": (1.0,),                # Figs. 5, 7 (1, 5, 10, 15 s; the text: 5 s in all)
    "lamination": (1.0, 5.0, 10.0),      # Figs. 11-12 (the end: 15 s)
    "liquid_layering": (1.0, 2.5, 5.0),  # Fig. 14 (times not given: the scenario's snapshots)
}


@dataclass(frozen=True)
class Study:
    """One sweep of the report: a scenario and its grid (the same in every preset)."""

    scenario: str
    grid: dict


STUDIES = (
    Study("dam_break", {"material": ["water", "grains_mu02"]}),
    Study("cargo_dump", {"material": ["water", "grains_mu01", "grains_mu02", "grains_mu03"],
                         "drop_height": ["0.17", "0.34"]}),
    Study("lamination", {"uniform_mu": ["none", "0.2", "0.4"]}),
    Study("liquid_layering", {"nu": ["1e-2", "1e-6"]}),
)


@dataclass(frozen=True)
class Preset:
    """The common ``--set`` values of each sweep, and how the report describes them."""

    name: str
    description: str
    sets: dict
    paper_resolution: bool = False


PRESETS = {
    "paper": Preset(
        "paper", "the paper's resolution and times: each scenario's default l0 (dam break "
        "0.15/46 m for water, 4,232 particles, and 5 mm for grains, 1,800; the dumping apparatus "
        "0.2/42 m, 2,982 particles), dam break 10 s, cargo dump 5 s, lamination 15 s, liquid "
        "layering 10 s",
        {"dam_break": {"end_time": "10"}, "cargo_dump": {}, "lamination": {},
         "liquid_layering": {}}, paper_resolution=True),
    "quick": Preset(
        "quick", "QUICK, NOT THE PAPER'S RESOLUTION: l0 = 1 cm in every scene (dam break 450 "
        "particles, dumping apparatus 680, against the paper's 4,300 / 1,800 / 2,938), dam break "
        "1.5 s, cargo dump 4 s, lamination and liquid layering 3 s (the paper: 10, 5, 15 s)",
        {"dam_break": {"l0": "0.01", "end_time": "1.5"},
         "cargo_dump": {"l0": "0.01", "end_time": "4"},
         "lamination": {"l0": "0.01", "end_time": "3"},
         "liquid_layering": {"l0": "0.01", "end_time": "3"}}),
    # the test suite's: the coarsest each scene allows, a fraction of a second (seconds a run)
    "tiny": Preset(
        "tiny", "TINY TEST PRESET, NOT THE PAPER'S RESOLUTION: the coarsest l0 each scene allows "
        "(dam break 1.875 cm, apparatus 1.5 cm) and 0.15 s",
        {"dam_break": {"l0": "0.01875", "end_time": "0.15", "frame_dt": "0.05"},
         "cargo_dump": {"l0": "0.015", "end_time": "0.15"},
         "lamination": {"l0": "0.015", "end_time": "0.15"},
         "liquid_layering": {"l0": "0.015", "end_time": "0.15"}}),
}


def default_out(preset: str) -> Path:
    return Path("runs") / ("paper" if preset == "paper" else f"paper_{preset}")


def study_sets(preset: Preset, study: Study, extra_sets: dict | None = None) -> dict:
    return {**preset.sets.get(study.scenario, {}), **(extra_sets or {}).get(study.scenario, {})}


def single_run_command(scenario: str, overrides: dict) -> str:
    """The ``mps run`` line that makes one run of the report on its own."""
    return " ".join(["mps", "run", scenario] + [f"--set {shlex.quote(f'{k}={v}')}"
                                                for k, v in overrides.items()])


def plan(preset: str | Preset = "paper", only=None, extra_sets: dict | None = None) -> list[dict]:
    """Every run of the report with its resolved parameters and particle counts (nothing is run).

    Each item: ``scenario``, ``run`` (its folder name), ``overrides``, ``l0``, ``end_time``,
    ``particles`` (as in ``summary.json``: per material, ``wall``, ``dummy``, ``total``).
    Raises :class:`InputError` for a setting that a run would refuse.
    """
    from .run import particle_counts, prepare
    from .sweep import plan_runs

    preset = _preset(preset)
    items = []
    for study in _studies(only):
        for r in plan_runs(study.grid, study_sets(preset, study, extra_sets)):
            _, params, sim = prepare(study.scenario, r.overrides)
            items.append({"scenario": study.scenario, "run": r.name, "overrides": r.overrides,
                          "l0": params.l0, "end_time": params.end_time,
                          "particles": particle_counts(sim),
                          "command": single_run_command(study.scenario, r.overrides)})
    return items


def _preset(preset) -> Preset:
    if isinstance(preset, Preset):
        return preset
    if preset not in PRESETS:
        raise InputError("preset", f"got {preset!r}; allowed: {', '.join(PRESETS)}")
    return PRESETS[preset]


def _studies(only) -> list[Study]:
    if only is None:
        return list(STUDIES)
    names = [s.scenario for s in STUDIES]
    bad = [o for o in only if o not in names]
    if bad:
        raise InputError("only", f"got {bad[0]!r}; allowed: {', '.join(names)}")
    return [s for s in STUDIES if s.scenario in only]


# ------------------------------------------------------------------------------ the runs

class Run:
    """One run of the report: its grid values, its sweep row and its ``summary.json``."""

    def __init__(self, scenario: str, row: dict, run_dir: Path, grid: dict):
        self.scenario = scenario
        self.row = row
        self.dir = run_dir
        self.values = {k: row[k] for k in grid}
        self.name = row["run"]
        try:
            self.summary = json.loads((run_dir / "summary.json").read_text())
        except (OSError, ValueError):
            self.summary = None

    @property
    def ok(self) -> bool:
        return self.row.get("status") == "completed" and self.summary is not None

    @property
    def failure(self) -> str:
        return f"{self.row.get('status')}: {self.row.get('error') or 'no diagnostic'}"

    def metric(self, path: str):
        """The value at the dotted ``path`` in the summary's metrics (None where absent)."""
        if not self.ok:
            return None
        node = self.summary.get("metrics") or {}
        for key in path.split("."):
            if not isinstance(node, dict) or key not in node:
                return None
            node = node[key]
        return node

    def top(self, key: str):
        return None if self.summary is None else self.summary.get(key)

    @property
    def end_time(self) -> float | None:
        return self.top("simulated_time")

    def share(self, count_metric: str) -> float | None:
        """A count among the metrics (``grains_in_container``) as a share of the material."""
        count, total = self.metric(count_metric), self.material_particles()
        return None if count is None or not total else count / total

    def material_particles(self) -> int | None:
        p = self.top("particles")
        if not p:
            return None
        return sum(v for k, v in p.items() if k not in ("wall", "dummy", "total"))

    def frame_times(self) -> list[float]:
        from .output import read_pvd

        try:
            return [t for t, _ in read_pvd(self.dir)]
        except Exception:  # no frames.pvd or an unreadable one (failed before its first frame)
            return []


def _fmt(value, kind: str) -> str:
    """The text of one number in the report (``kind``: deg, m, s, pct, int, bool, g4; else g3)."""
    if value is None or (isinstance(value, float) and not math.isfinite(value)):
        return "–"
    if kind == "deg":
        return f"{value:.1f}"
    if kind == "m":
        return f"{value:.3f}"
    if kind == "s":
        return f"{value:.2f}"
    if kind == "pct":
        return f"{100 * value:.1f} %"
    if kind == "int":
        return f"{int(value):,}"
    if kind == "bool":
        return "yes" if value else "no"
    if kind == "g4":
        return f"{value:.4g}"
    return f"{value:.3g}"


# ------------------------------------------------------------------------------ the report's parts

@dataclass
class Panel:
    """One image of a figure: its file beside the report and the render job that draws it."""

    file: str | None
    label: str
    job: dict | None = None
    drawn: bool = False
    reason: str | None = None


@dataclass
class Figure:
    """A figure of the report: one image, or a grid of them (rows by case, columns by time)."""

    number: str
    caption: str
    rows: list  # [(row label, [Panel, ...])]
    columns: list | None = None


@dataclass
class Table:
    header: list
    rows: list = field(default_factory=list)


@dataclass
class Section:
    title: str
    text: list = field(default_factory=list)
    parts: list = field(default_factory=list)  # Tables, Figures and paragraphs in order
    runs: list = field(default_factory=list)


class Report:
    """The report being built: its folder, the values it prints and the figures it draws."""

    def __init__(self, out: Path, preset: Preset):
        self.out = out
        self.preset = preset
        self.values: list[dict] = []
        self.figures: list[Figure] = []

    def value(self, section: str, run: Run | None, quantity: str, path: str, kind: str,
              value=None) -> str:
        """The text of a metric of ``run`` (``path`` in its metrics, or ``value`` given), recorded
        in ``report.json`` with where it came from."""
        if run is not None and not run.ok:
            return "failed"
        if value is None and run is not None:
            value = run.metric(path)
        text = _fmt(value, kind)
        self.values.append({"section": section, "run": None if run is None else run.name,
                            "scenario": None if run is None else run.scenario,
                            "quantity": quantity, "metric": path, "value": value, "text": text})
        return text

    def frame(self, run: Run, t: float, stem: str, color_by: str = "material") -> Panel:
        """A particle snapshot of ``run`` at the frame nearest ``t``."""
        if not run.ok:
            return Panel(None, f"{t:g} s", reason=f"run {run.failure}")
        ft = _nearest(run.frame_times(), t)
        name = f"{stem}_t{ft:.2f}.png"
        return Panel(name, f"{ft:.2f} s", {"kind": "frame", "run": str(run.dir), "time": ft,
                                           "color_by": color_by, "dest": str(self.out / name)})

    def populations(self, run: Run, t: float, stem: str) -> Panel:
        if not run.ok:
            return Panel(None, f"{t:g} s", reason=f"run {run.failure}")
        ft = _nearest(run.frame_times(), t)
        name = f"{stem}_t{ft:.2f}.png"
        return Panel(name, f"{ft:.2f} s", {"kind": "populations", "run": str(run.dir), "time": ft,
                                           "dest": str(self.out / name)})

    def pile(self, run: Run, key: str, stem: str) -> Panel:
        if not run.ok:
            return Panel(None, "final pile", reason=f"run {run.failure}")
        name = f"{stem}.png"
        return Panel(name, "final pile, fitted flanks",
                     {"kind": "pile", "run": str(run.dir), "key": key, "dest": str(self.out / name)})

    def chart(self, spec: dict, stem: str, label: str) -> Panel:
        name = f"{stem}.png"
        return Panel(name, label, {"kind": "chart", "spec": spec, "dest": str(self.out / name)})

    def figure(self, number: str, caption: str, rows: list, columns=None) -> Figure:
        fig = Figure(number, caption, rows, columns)
        self.figures.append(fig)
        return fig

    def panels(self) -> list[Panel]:
        return [p for f in self.figures for _, ps in f.rows for p in ps if p is not None]


def _nearest(times: list[float], t: float) -> float:
    return min(times, key=lambda s: abs(s - t)) if times else t


def _snapshot_times(scenario: str, end: float | None) -> list[float]:
    """The paper's snapshot times within the run, and its end."""
    if end is None:
        return list(SNAPSHOT_TIMES[scenario])
    return [t for t in SNAPSHOT_TIMES[scenario] if t < end - 1e-9] + [end]


def _by(runs: list[Run], **values) -> Run:
    return next(r for r in runs if all(r.values.get(k) == v for k, v in values.items()))


# ------------------------------------------------------------------------------ sections

def _dam_break(rep: Report, runs: list[Run]) -> Section:
    sec = Section("Dam break: water against grains (paper Figs. 2, 3, 6a)")
    water, grains = _by(runs, material="water"), _by(runs, material="grains_mu02")
    name = "dam_break"
    sec.text.append(
        "A 0.15 m x 0.3 m column against the left wall of an open 0.6 m x 0.6 m tank, its gate "
        "removed at t = 0: water (Table 1: 1000 kg/m3, nu 1e-6 m2/s) and grains (1000 kg/m3, "
        "mu 0.2). The paper: the water crosses the tank in under 0.4 s and settles flat; the "
        "grains form a dune whose face stands at an angle of repose.")
    t = Table(["quantity", "case", "ours", "paper"])
    t.rows += [
        ["material particles", "water", rep.value(name, water, "material particles", "particles",
                                                   "int", water.material_particles()),
         f"about {PAPER_PARTICLES['dam_break water']:,}"],
        ["material particles", "grains", rep.value(name, grains, "material particles", "particles",
                                                    "int", grains.material_particles()),
         f"{PAPER_PARTICLES['dam_break grains']:,}"],
        ["time for the surge front to reach the far wall [s]", "water",
         rep.value(name, water, "time to far wall", "time_to_far_wall", "s"), "under 0.4"],
        ["RMS of Z(T) against Koshizuka & Oka's MPS, T <= 2.8", "water",
         rep.value(name, water, "RMS vs KO MPS", "rms_Z_vs_koshizuka_oka_mps", "g3"), NOT_GIVEN],
        ["RMS of Z(T) against Martin & Moyce's experiment, T <= 2.8", "water",
         rep.value(name, water, "RMS vs Martin-Moyce", "rms_Z_vs_martin_moyce", "g3"), NOT_GIVEN],
        ["final front x [m]", "grains", rep.value(name, grains, "final front", "final_front", "m"),
         NOT_GIVEN],
        ["dune face angle (mean of the fitted flanks) [deg]", "grains",
         rep.value(name, grains, "dune angle", "dune.angle_mean_deg", "deg"),
         f"{NOT_GIVEN} (Fig. 6a draws it, the text gives no value)"],
        ["dune height [m]", "grains", rep.value(name, grains, "dune height", "dune.stack_height", "m"),
         NOT_GIVEN],
        ["largest speed at the end [m/s]", "grains",
         rep.value(name, grains, "max speed end", "max_speed", "g3"),
         "at rest (no number)"],
        ["simulated time [s]", "both", rep.value(name, water, "end", "simulated_time", "s",
                                                  water.end_time), "10 (Fig. 3's last column)"],
    ]
    sec.parts.append(t)
    columns, rows = None, []
    for run, label, colour in ((water, "water", "speed"), (grains, "grains mu 0.2", "speed")):
        times = _snapshot_times(name, run.end_time)
        panels = [rep.frame(run, tt, f"fig03_{label.split()[0]}", colour) for tt in times]
        columns = columns or [f"{tt:g} s" if k < len(times) - 1 else "end" for k, tt in enumerate(times)]
        rows.append((label, panels))
    sec.parts.append(rep.figure(
        "Fig. 3", "snapshots of the dam break, water (top) and grains (bottom), coloured by speed, "
        "at the paper's 0.1, 0.2, 0.3, 0.4 s and the end (the paper's last column is 10 s)",
        rows, columns))
    sec.parts.append(rep.figure(
        "Fig. 6a", "the grains' final dune with its fitted face (the dam-break pile of the paper's "
        "Fig. 6a; compare the cargo dump at mu 0.2 below)",
        [("grains mu 0.2", [rep.pile(grains, "dune", "fig06a_dam_break_dune")])]))
    sec.runs = [water, grains]
    return sec


CARGO_LABELS = {"water": "water", "grains_mu01": "mu 0.1", "grains_mu02": "mu 0.2",
                "grains_mu03": "mu 0.3"}
CARGO_MU = {"grains_mu01": 0.1, "grains_mu02": 0.2, "grains_mu03": 0.3}


def _cargo_dump(rep: Report, runs: list[Run]) -> Section:
    name = "cargo_dump"
    sec = Section("Cargo dump: water and grains of mu 0.1, 0.2, 0.3 from two heights "
                  "(paper Figs. 5-8)")
    sec.text.append(
        "A container 0.2 m wide filled 0.34 m deep empties through a central 0.06 m opening in "
        "its floor (released at t = 0) onto a tank floor 0.17 m (low drop) or 0.34 m (high drop) "
        "below it (method.md section 4's reading of the paper's missing Fig. 4). Angle of repose: "
        "the mean of both flanks' line fits between 20 % and 80 % of the stack height; tan(theta) "
        "= mu is the paper's Eq. 12, which the paper's own 22.3 deg at mu 0.1 does not follow.")
    t = Table(["case", "drop [m]", "angle of repose [deg]", "paper [deg]", "Eq. 12 atan(mu) [deg]",
               "stack height [m]", "width at half height [m]", "spread [m]",
               "left in container", "largest speed at the end [m/s]"])
    for run in runs:
        mat, drop = run.values["material"], run.values["drop_height"]
        mu = CARGO_MU.get(mat)
        if mat == "grains_mu01" and drop == "0.17":
            paper = f"{PAPER_ANGLE_MPS} (MPS), {PAPER_ANGLE_DEM} (DEM)"
        elif mat == "water":
            paper = "no pile: spreads flat (no number)"
        else:
            paper = f"{NOT_GIVEN} (Fig. 6b: values not in the text)"
        t.rows.append([
            CARGO_LABELS[mat], drop,
            rep.value(name, run, "angle of repose", "pile.angle_mean_deg", "deg"), paper,
            "–" if mu is None else f"{math.degrees(math.atan(mu)):.1f}",
            rep.value(name, run, "stack height", "pile.stack_height", "m"),
            rep.value(name, run, "width at half height", "pile.width_at_half_height", "m"),
            rep.value(name, run, "spread", "pile.spread", "m"),
            rep.value(name, run, "fraction in container", "fraction_in_container", "pct"),
            rep.value(name, run, "max speed end", "max_speed", "g3")])
    sec.parts.append(t)
    low01, high01 = _by(runs, material="grains_mu01", drop_height="0.17"), \
        _by(runs, material="grains_mu01", drop_height="0.34")
    water_low = _by(runs, material="water", drop_height="0.17")
    t2 = Table(["quantity", "ours", "paper"])
    t2.rows += [
        ["material particles", rep.value(name, low01, "material particles", "particles", "int",
                                         low01.material_particles()),
         f"{PAPER_PARTICLES['cargo_dump']:,}"],
        ["wall and dummy particles",
         rep.value(name, low01, "wall and dummy particles", "particles", "int",
                   None if not low01.top("particles") else
                   low01.top("particles")["wall"] + low01.top("particles")["dummy"]),
         f"{PAPER_WALL_PARTICLES_CARGO:,}"],
        ["angle of repose, mu 0.1, low drop [deg]",
         rep.value(name, low01, "angle of repose", "pile.angle_mean_deg", "deg"),
         f"{PAPER_ANGLE_MPS} (MPS), {PAPER_ANGLE_DEM} (DEM)"],
        ["stack height, mu 0.1, low / high drop [m]",
         rep.value(name, low01, "stack height", "pile.stack_height", "m") + " / "
         + rep.value(name, high01, "stack height", "pile.stack_height", "m"),
         "the high drop's is lower (no number)"],
        ["width at half height, mu 0.1, low / high drop [m]",
         rep.value(name, low01, "width at half height", "pile.width_at_half_height", "m") + " / "
         + rep.value(name, high01, "width at half height", "pile.width_at_half_height", "m"),
         "the high drop's is wider, its top rounder (no number)"],
        ["water: floor covered / range of the surface height [m]",
         rep.value(name, water_low, "floor coverage", "floor_coverage", "pct") + " / "
         + rep.value(name, water_low, "surface range", "surface_range", "m"),
         "spreads over the floor and settles (no number)"],
        ["simulated time [s]", rep.value(name, low01, "end", "simulated_time", "s", low01.end_time),
         "5"],
    ]
    sec.parts.append(t2)
    for number, drop, height in (("Fig. 5", "0.17", "low"), ("Fig. 7", "0.34", "high")):
        rows, columns = [], None
        for mat in CARGO_LABELS:
            run = _by(runs, material=mat, drop_height=drop)
            times = _snapshot_times(name, run.end_time)
            stem = f"fig{number[-1]:0>2}_{mat}_{height}"
            panels = [rep.frame(run, tt, stem, "speed") for tt in times]
            panels.append(rep.pile(run, "pile", f"{stem}_pile") if mat != "water" else None)
            columns = columns or ([f"{tt:g} s" for tt in times[:-1]] + ["end", "final pile"])
            rows.append((CARGO_LABELS[mat], panels))
        sec.parts.append(rep.figure(
            number, f"the cargo dump from the {height} drop ({drop} m), water and grains of mu "
            "0.1, 0.2, 0.3, coloured by speed, at 1 s and the end, and the final pile with its "
            "fitted flanks (red) and surface profile (black)", rows, columns))
    # Fig. 8a: the stack shapes of both heights, mu 0.1, from the summaries' profile h(x)
    series = []
    for run, label, colour in ((low01, "drop 0.17 m", "#1f77b4"), (high01, "drop 0.34 m", "#d62728")):
        x, h = run.metric("pile.profile_x"), run.metric("pile.profile_h")
        if x and h:
            series.append({"kind": "points+line", "x": x, "marker": ".",
                           "y": [math.nan if v is None else v for v in h],
                           "label": label, "color": colour})
    sec.parts.append(rep.figure(
        "Fig. 8a", "final stack shapes of mu 0.1 from both heights overlaid: the surface profile "
        "h(x) of each run's summary (bins of l0, true scale)",
        [("mu 0.1", [rep.chart({"title": "Fig. 8a: final stack shape, mu 0.1", "xlabel": "x [m]",
                               "ylabel": "h [m]", "series": series, "equal": True,
                               "ylim": [0.0, None]},
                              "fig08a_stack_shapes", "profiles")
                     if series else Panel(None, "profiles", reason="no profile: "
                                          + (low01.failure if not low01.ok else high01.failure))])]))
    # Fig. 6b: angle of repose against mu, both heights, the paper's point and Eq. 12
    series, missing = [], []
    for drop, label, colour, marker in (("0.17", "ours, drop 0.17 m", "#1f77b4", "o"),
                                        ("0.34", "ours, drop 0.34 m", "#d62728", "s")):
        pts = []
        for mat, mu in CARGO_MU.items():
            a = _by(runs, material=mat, drop_height=drop).metric("pile.angle_mean_deg")
            (pts.append((mu, a)) if a is not None else missing.append(f"mu {mu:g} drop {drop} m"))
        if pts:
            series.append({"kind": "points+line", "x": [p[0] for p in pts], "y": [p[1] for p in pts],
                           "label": label, "color": colour, "marker": marker})
    mus = [0.4 * k / 40 for k in range(41)]
    series.append({"kind": "line", "x": mus, "y": [math.degrees(math.atan(m)) for m in mus],
                   "label": "Eq. 12: tan(theta) = mu", "color": "#000000", "dash": True})
    series.append({"kind": "points", "x": [0.1], "y": [PAPER_ANGLE_MPS], "color": "#2ca02c",
                   "label": f"paper MPS {PAPER_ANGLE_MPS} deg", "marker": "*"})
    series.append({"kind": "points", "x": [0.1], "y": [PAPER_ANGLE_DEM], "color": "#9467bd",
                   "label": f"paper DEM {PAPER_ANGLE_DEM} deg", "marker": "^"})
    caption = ("angle of repose against mu (the paper's Fig. 6b), both drops, with the paper's "
               "22.3 deg (MPS) and 22.5 deg (DEM) at mu 0.1 and Eq. 12's tan(theta) = mu")
    if missing:
        caption += "; no angle (no pile with two fitted flanks): " + ", ".join(missing)
    sec.parts.append(rep.figure("Fig. 6b", caption, [("", [rep.chart(
        {"title": "Fig. 6b: angle of repose against mu", "xlabel": "mu", "ylabel": "angle [deg]",
         "series": series, "xlim": [0.0, 0.4]}, "fig06b_angle_vs_mu", "angle against mu")])]))
    sec.runs = runs
    return sec


def _metric_table(rep: Report, section: str, runs: list[Run], label, columns: list,
                  paper: str) -> Table:
    """A row per run: its ``label(run)``, one metric per column (header, metric, kind; kind
    ``share``: a count among the metrics as a share of the material particles) and the paper's."""
    t = Table(["case"] + [c[0] for c in columns] + ["paper"])
    for run in runs:
        cells = [rep.value(section, run, header, metric, "pct", run.share(metric)) if kind == "share"
                 else rep.value(section, run, header, metric, kind) for header, metric, kind in columns]
        t.rows.append([label(run)] + cells + [paper])
    return t


LAM_LABELS = {"none": "Table 3 (mu 0.4 / 0.3 / 0.2)", "0.2": "all mu 0.2", "0.4": "all mu 0.4"}


def _lamination(rep: Report, runs: list[Run]) -> Section:
    name = "lamination"
    sec = Section("Segregated lamination: three grain populations (paper Figs. 10-13, Table 3)")
    sec.text.append(
        "The cargo-dump apparatus (low drop) with its fill in six horizontal layers, from the "
        "bottom up populations 1, 2, 3, 1, 2, 3 (Table 3: 4000 kg/m3 mu 0.4, 3000 / 0.3, "
        "2000 / 0.2, one grain size); the variants give all three mu 0.2 or 0.4 (Fig. 13). The "
        "paper: the grains fall as one mixture and sort into repeated, density-specific laminae "
        "along the slope, whatever the friction (no number given). Segregation index: 0 for a "
        "random mixture, 1 for fully sorted; laminae: runs of one population counted along "
        "three transects normal to each flank.")
    t = _metric_table(rep, name, runs, lambda r: LAM_LABELS[r.values["uniform_mu"]], [
        ("pile segregation index", "pile_segregation", "g3"),
        ("stream segregation (mean)", "stream_segregation_mean", "g3"),
        ("laminae per transect", "laminae_mean", "g3"),
        ("angle of repose [deg]", "pile.angle_mean_deg", "deg"),
        ("stack height [m]", "pile.stack_height", "m"),
        ("left in container", "grains_in_container", "share")], "laminae form (no number)")
    sec.parts.append(t)
    base = _by(runs, uniform_mu="none")
    sec.parts.append(rep.figure(
        "Fig. 10", "the initial arrangement: six layers of the three populations (red 4000, "
        "blue 3000, green 2000 kg/m3 in the per-population panels below)",
        [("Table 3", [rep.frame(base, 0.0, "fig10_initial_layers")])]))
    times = _snapshot_times(name, base.end_time)
    columns = [f"{tt:g} s" for tt in times[:-1]] + ["end"]
    sec.parts.append(rep.figure(
        "Fig. 11", "snapshots of the Table 3 run, coloured by population",
        [("Table 3", [rep.frame(base, tt, "fig11_lamination") for tt in times])], columns))
    sec.parts.append(rep.figure(
        "Fig. 12", "each population on its own (that population coloured, the others grey), "
        "at the times of Fig. 11",
        [("Table 3", [rep.populations(base, tt, "fig12_populations") for tt in times])], columns))
    rows = []
    for mu in ("0.2", "0.4"):
        run = _by(runs, uniform_mu=mu)
        rows.append((LAM_LABELS[mu], [rep.frame(run, run.end_time or 0.0, f"fig13_uniform_mu{mu}"),
                                      rep.populations(run, run.end_time or 0.0,
                                                      f"fig13_uniform_mu{mu}_populations")]))
    sec.parts.append(rep.figure(
        "Fig. 13", "the variants with one friction for all populations (the paper: left all 0.2, "
        "right all 0.4, at 15 s), at the end: coloured by population, and each on its own",
        rows, ["end", "each population, end"]))
    sec.runs = runs
    return sec


LAYER_LABELS = {"1e-2": "case 1, nu 1e-2 (mud-like)", "1e-6": "case 2, nu 1e-6 (water-like)"}


def _liquid_layering(rep: Report, runs: list[Run]) -> Section:
    name = "liquid_layering"
    sec = Section("Liquid layering: the two three-liquid cases (paper Fig. 14, Table 4)")
    sec.text.append(
        "The start of the lamination case with three Newtonian liquids of 4000, 3000 and 2000 "
        "kg/m3 (Table 4), one viscosity for all: 1e-2 m2/s (case 1) or 1e-6 m2/s (case 2). The "
        "paper: both end in flat, horizontal layers ordered by density, no angle of repose, the "
        "low viscosity sooner (no number given). Layering time: after it fewer than 25 % of the "
        "dumped liquid stay out of density order; rest time: after it the RMS speed stays under "
        "2 % of the velocity scale.")
    t = _metric_table(rep, name, runs, lambda r: LAYER_LABELS[r.values["nu"]], [
        ("ordered by density", "ordered_by_density", "bool"),
        ("largest interface tilt [deg]", "max_interface_tilt_deg", "deg"),
        ("surface height range [m]", "surface_range", "m"),
        ("floor covered", "floor_coverage", "pct"),
        ("out of order at the end", "disorder_final", "pct"),
        ("layering time [s]", "layering_time", "s"),
        ("rest time [s]", "rest_time", "s"),
        ("left in container", "liquid_in_container", "share")],
        "flat horizontal layers by density (no number)")
    sec.parts.append(t)
    sec.text.append("A dash: not reached within the run (layering or rest time), or not "
                    "measurable (no interface).")
    rows, columns = [], None
    for run in runs:
        times = _snapshot_times(name, run.end_time)
        columns = columns or [f"{tt:g} s" for tt in times[:-1]] + ["end", "each liquid, end"]
        stem = f"fig14_nu{run.values['nu']}"
        rows.append((LAYER_LABELS[run.values["nu"]],
                     [rep.frame(run, tt, stem) for tt in times]
                     + [rep.populations(run, times[-1], f"{stem}_populations")]))
    sec.parts.append(rep.figure(
        "Fig. 14", "the two three-liquid cases, coloured by liquid, and each liquid on its own "
        "at the end", rows, columns))
    sec.runs = runs
    return sec


SECTIONS = {"dam_break": _dam_break, "cargo_dump": _cargo_dump, "lamination": _lamination,
            "liquid_layering": _liquid_layering}


# ------------------------------------------------------------------------------ drawing

def has_matplotlib() -> bool:
    return importlib.util.find_spec("matplotlib") is not None


def chart_matplotlib(spec: dict, dest: Path) -> None:
    """A line/point chart (``spec``: title, xlabel, ylabel, series, xlim, equal) with matplotlib's
    object API (no pyplot state, the Agg canvas: no display needed)."""
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure as MplFigure

    fig = MplFigure(figsize=(9, 5), dpi=110)
    FigureCanvasAgg(fig)
    ax = fig.add_subplot()
    for s in spec["series"]:
        kind = s.get("kind", "line")
        style = {"color": s.get("color"), "label": s.get("label")}
        if kind == "points":
            ax.plot(s["x"], s["y"], ls="none", marker=s.get("marker", "o"), ms=11, **style)
        elif kind == "points+line":
            ax.plot(s["x"], s["y"], ls="-", marker=s.get("marker", "o"),
                    ms=4 if s.get("marker") == "." else 8, **style)
        else:
            ax.plot(s["x"], s["y"], ls="--" if s.get("dash") else "-", lw=2, **style)
    ax.set_xlabel(spec.get("xlabel", ""))
    ax.set_ylabel(spec.get("ylabel", ""))
    ax.set_title(spec.get("title", ""))
    if spec.get("xlim"):
        ax.set_xlim(*spec["xlim"])
    if spec.get("ylim"):
        ax.set_ylim(*spec["ylim"])
    if spec.get("equal"):
        ax.set_aspect("equal", adjustable="box")
    ax.grid(alpha=0.3)
    if any(s.get("label") for s in spec["series"]):
        ax.legend(loc="best", fontsize=9)
    fig.tight_layout()
    fig.savefig(str(dest))


def chart_pyvista(spec: dict, dest: Path) -> None:
    """The same chart with pyvista's off-screen 2D charts (where matplotlib is not installed)."""
    import numpy as np
    import pyvista as pv

    chart = pv.Chart2D(x_label=spec.get("xlabel", ""), y_label=spec.get("ylabel", ""))
    xs, ys = [], []
    for s in spec["series"]:
        x, y = np.asarray(s["x"], float), np.asarray(s["y"], float)
        ok = np.isfinite(x) & np.isfinite(y)
        x, y = x[ok], y[ok]
        if not len(x):
            continue
        xs.append(x)
        ys.append(y)
        kind, colour, label = s.get("kind", "line"), s.get("color", "#000000"), s.get("label", "")
        if kind in ("line", "points+line"):
            chart.line(x, y, color=colour, width=2, style="--" if s.get("dash") else "-",
                       label=label if kind == "line" else "")
        if kind in ("points", "points+line"):
            marker = {"o": "o", "s": "s", "^": "d", "*": "+"}.get(s.get("marker", "o"), "o")
            chart.scatter(x, y, color=colour, size=4 if s.get("marker") == "." else 10,
                          style=marker, label=label)
    if xs:
        x_all, y_all = np.concatenate(xs), np.concatenate(ys)
        lo, hi = spec.get("xlim") or (float(x_all.min()), float(x_all.max()))
        chart.x_range = [lo, hi if hi > lo else lo + 1.0]
        y_lo, y_hi = float(min(0.0, y_all.min())), float(y_all.max())
        chart.y_range = [y_lo, y_hi * 1.1 if y_hi > y_lo else y_lo + 1.0]
    chart.title = spec.get("title", "")
    chart.legend_visible = True
    p = pv.Plotter(off_screen=True, window_size=(1000, 600))
    p.add_chart(chart)
    p.screenshot(str(dest))
    p.close()


def _run_render_job(job: dict) -> None:
    from . import render

    dest, kind = Path(job["dest"]), job["kind"]
    if kind == "chart":
        chart_pyvista(job["spec"], dest)
        return
    if kind == "frame":
        paths = render.render_frames(Path(job["run"]), [job["time"]], job.get("color_by", "material"))
    elif kind == "populations":
        paths = render.render_populations(Path(job["run"]), [job["time"]])
    elif kind == "pile":
        paths = [render.render_pile(Path(job["run"]), job["key"])]
    else:
        raise ValueError(f"unknown render job {kind!r}")
    if not paths or paths[0] is None:
        raise RuntimeError(f"nothing to draw ({kind}: 2D only, a pile metric, two or more materials)")
    shutil.copyfile(paths[0], dest)


def render_jobs_main(path: Path) -> int:
    """Child process: run the render jobs listed in ``path``, one JSON line per job on stdout."""
    os.environ.setdefault("PYVISTA_OFF_SCREEN", "true")
    os.environ.setdefault("VTK_DEFAULT_OPENGL_WINDOW", "vtkEGLRenderWindow")
    for job in json.loads(Path(path).read_text()):
        try:
            _run_render_job(job)
            line = {"dest": job["dest"], "ok": True}
        except Exception as exc:  # one figure that cannot be drawn does not stop the others
            line = {"dest": job["dest"], "ok": False, "error": f"{type(exc).__name__}: {exc}"}
        print(json.dumps(line), flush=True)
    return 0


def draw(rep: Report, chart_backend: str = "auto", processes: int | None = None,
         timeout: float = 1800, log=print) -> None:
    """Draw every panel of the report: charts here with matplotlib (where installed), everything
    else in child processes (``processes`` at a time, one run's snapshots in one child)."""
    from .sweep import machine_cores

    panels = [p for p in rep.panels() if p.job is not None]
    for p in panels:  # a stale figure of an earlier report must not pass for a new one
        Path(p.job["dest"]).unlink(missing_ok=True)
    use_mpl = chart_backend == "matplotlib" or (chart_backend == "auto" and has_matplotlib())
    child = []
    for p in panels:
        if p.job["kind"] == "chart" and use_mpl:
            try:
                chart_matplotlib(p.job["spec"], Path(p.job["dest"]))
                p.drawn = True
            except Exception as exc:
                p.reason = f"chart failed: {type(exc).__name__}: {exc}"
        else:
            child.append(p)
    groups: dict[str, list[Panel]] = {}
    for p in child:
        groups.setdefault(p.job.get("run", "charts"), []).append(p)
    n = max(1, min(processes or machine_cores(), len(groups) or 1))
    chunks = [[] for _ in range(n)]
    for g in sorted(groups.values(), key=len, reverse=True):  # greedy: the largest first
        min(chunks, key=len).extend(g)
    chunks = [c for c in chunks if c]
    if chunks:
        log(f"rendering {len(child)} figures in {len(chunks)} child processes")
    procs = []
    for k, chunk in enumerate(chunks):
        jobs_file = rep.out / f".render_jobs_{k}.json"
        jobs_file.write_text(json.dumps([p.job for p in chunk]))
        procs.append((chunk, jobs_file, subprocess.Popen(
            [sys.executable, "-m", "multiphase_mps.paper", "--render-jobs", str(jobs_file)],
            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)))
    t0 = time.monotonic()
    for chunk, jobs_file, proc in procs:
        try:
            stdout, stderr = proc.communicate(timeout=max(1.0, timeout - (time.monotonic() - t0)))
            crash = None if proc.returncode == 0 else \
                f"renderer exited with {proc.returncode} ({_last_line(stderr)}); off-screen " \
                "OpenGL needs libEGL/libGL (apt-get install libegl1 libgl1)"
        except subprocess.TimeoutExpired:
            proc.kill()
            stdout, _ = proc.communicate()
            crash = "rendering timed out"
        results = {}
        for line in stdout.splitlines():
            try:
                d = json.loads(line)
                results[d["dest"]] = d
            except (ValueError, KeyError, TypeError):
                continue
        for p in chunk:
            d = results.get(p.job["dest"])
            if d and d.get("ok") and Path(p.job["dest"]).is_file():
                p.drawn = True
            else:
                p.reason = (d or {}).get("error") or crash or "not drawn"
        jobs_file.unlink(missing_ok=True)


def _last_line(text: str) -> str:
    lines = [ln for ln in (text or "").strip().splitlines() if ln.strip()]
    return lines[-1] if lines else "no message"


# ------------------------------------------------------------------------------ writing

def _md_cell(text) -> str:
    return str(text).replace("|", "\\|").replace("\n", " ")


def _md_table(header: list, rows: list) -> list[str]:
    out = ["| " + " | ".join(_md_cell(h) for h in header) + " |",
           "|" + "---|" * len(header)]
    out += ["| " + " | ".join(_md_cell(c) for c in row) + " |" for row in rows]
    return out


def _md_panel(p: Panel | None) -> str:
    if p is None:
        return ""
    if p.drawn:
        return f"![{p.label}]({p.file})"
    return f"not drawn ({p.reason})"


def _md_figure(fig: Figure) -> list[str]:
    out = [f"**{fig.number}** (ours): {fig.caption}.", ""]
    if fig.columns is None and len(fig.rows) == 1 and len(fig.rows[0][1]) == 1:
        return out + [_md_panel(fig.rows[0][1][0]), ""]
    header = [""] + list(fig.columns or [p.label for p in fig.rows[0][1] if p is not None])
    rows = [[label] + [_md_panel(p) for p in panels] for label, panels in fig.rows]
    return out + _md_table(header, rows) + [""]


def _settings(study: Study, sets: dict, runs: list[Run]) -> list[str]:
    out = [f"Settings: `mps sweep {study.scenario} "
           + " ".join(f"--grid {k}={','.join(v)}" for k, v in study.grid.items())
           + "".join(f" --set {k}={v}" for k, v in sets.items()) + "`"
           + (" (no --set: the scenario's defaults)" if not sets else "") + ".", ""]
    rows = []
    for r in runs:
        p = r.summary.get("parameters", {}) if r.summary else {}
        parts = r.top("particles") or {}
        rows.append([f"`{r.name}`", r.row.get("status"), r.row.get("action"),
                     _fmt(p.get("l0", {}).get("value"), "g4"),
                     _fmt(p.get("end_time", {}).get("value"), "g3"),
                     _fmt(r.material_particles(), "int"), _fmt(parts.get("total"), "int"),
                     _fmt(r.top("steps"), "int"), _fmt(r.row.get("wall_time_s"), "s"),
                     f"`{single_run_command(study.scenario, {**sets, **r.values})}`"])
    out += _md_table(["run", "status", "this time", "l0 [m]", "end [s]", "material particles",
                      "all particles", "steps", "wall [s]", "the same run alone"], rows)
    failed = [r for r in runs if not r.ok]
    if failed:
        out += ["", "Failed runs: " + "; ".join(f"`{r.name}`: {r.failure}" for r in failed) + "."]
    return out + [""]


def write_report(rep: Report, sections: list[tuple[Study, dict, Section]], elapsed: float) -> Path:
    """``report.md`` and ``report.json`` from the built sections (after :func:`draw`)."""
    preset = rep.preset
    runs = [r for _, _, s in sections for r in s.runs]
    failed = [r for r in runs if not r.ok]
    lines = ["# Kim, Kim, Jang & Cho with multiphase-mps: the paper's results regenerated", ""]
    if preset.paper_resolution:
        lines += [f"Preset `{preset.name}`: {preset.description}.", ""]
    else:
        lines += [f"> **Preset `{preset.name}`. {preset.description}.** The numbers below are "
                  "those of coarse, short runs and are not the paper's resolution; "
                  "`mps paper` without `--quick` runs the paper's particle counts and times.", ""]
    lines += [f"{len(runs)} runs in {len(sections)} sweeps (`{SWEEPS}/SCENARIO/RUN`), "
              f"{len(runs) - len(failed)} completed"
              + (f", **{len(failed)} failed** (marked in the tables, diagnostics under each "
                 "section's settings)" if failed else "")
              + f"; this report took {elapsed:.0f} s to make (runs reused from an earlier call "
              "are not run again). Every number is read from the run's `summary.json` (the list "
              f"with its source: `{REPORT_JSON}`); the paper's column says \"{NOT_GIVEN}\" where "
              "the paper has no number. The figures are ours; the paper's figure they stand for "
              "is named in each caption.", ""]
    for study, sets, sec in sections:
        lines += [f"## {sec.title}", ""]
        for text in sec.text[:1]:
            lines += [text, ""]
        for part in sec.parts:
            if isinstance(part, Table):
                lines += _md_table(part.header, part.rows) + [""]
            elif isinstance(part, Figure):
                lines += _md_figure(part)
        for text in sec.text[1:]:
            lines += [text, ""]
        lines += _settings(study, sets, sec.runs)
    path = rep.out / REPORT
    tmp = path.with_suffix(".md.tmp")
    tmp.write_text("\n".join(lines) + "\n")
    os.replace(tmp, path)
    from .output import json_safe, write_json

    figures = [{"figure": f.number, "file": p.file, "label": label, "panel": p.label,
                "drawn": p.drawn, "reason": p.reason}
               for f in rep.figures for label, ps in f.rows for p in ps if p is not None]
    write_json(rep.out / REPORT_JSON, json_safe({
        "schema_version": SCHEMA_VERSION, "preset": preset.name, "paper_resolution":
        preset.paper_resolution, "description": preset.description,
        "sweeps": {study.scenario: {"grid": study.grid, "sets": sets} for study, sets, _ in sections},
        "runs": [{"scenario": r.scenario, "run": r.name, "dir": str(r.dir), "status": r.row.get("status"),
                  "error": r.row.get("error"), "action": r.row.get("action")} for r in runs],
        "values": rep.values, "figures": figures}))
    return path


# ------------------------------------------------------------------------------ the command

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
    from .run import check_out_dir

    check_out_dir(out, overwrite=True)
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

    from .sweep import WORKER_ENV, machine_cores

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
    from .sweep import check_sweep, check_sweep_folder, plan_runs, run_state, run_sweep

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
    from .cli import main as cli_main

    return cli_main(["paper", *argv])


if __name__ == "__main__":
    sys.exit(main())
