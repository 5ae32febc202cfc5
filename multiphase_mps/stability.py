"""The stability map: one factor at a time around a scenario's default, each cell judged by the
run's exit code and by the frame auditor (:mod:`multiphase_mps.audit`), never by the engine alone.

A cell is one run of ``mps run`` in a child process (the user's path, one numba thread so two
cells can share the machine). Its verdict:

- ``stable``: exit 0 and the audit passes;
- ``detected``: the engine stopped the run (exit 3, with its diagnostic) and every frame written
  before the stop passes the audit;
- ``refused``: the input was rejected before compute (exit 2, its one-line reason);
- ``flagged``: the run went to its end, the audit fails on the volume drift alone, and the engine
  reported that very drift itself (``summary.json`` → ``warnings``, check ``volume``: the bulk
  watch of :mod:`multiphase_mps.bulk`, which warns rather than stops); a real defect of the
  result, but not a silent one;
- ``silent``: the audit fails (on a written frame, or the interior's volume drift over the second
  half of the frames) and the engine neither stopped nor reported it, whatever the exit code: a
  failure the engine did not catch (or caught late). There must be none;
- ``error``: any other exit code (a crash: a defect, counted apart).

Factors (``FACTORS``): the time step as a multiple of the Courant-1 step ``l0 / U`` (fixed ``dt``
with ``--unsafe-dt``), the resolution, the viscosity and the density ratio (through material
files written beside the map), friction, initial disorder (lattice jitter) and duration.
"""
from __future__ import annotations

import json
import os
import subprocess
import sys
import time
from dataclasses import asdict, dataclass, field
from pathlib import Path

from .audit import audit_run

VERDICTS = ("stable", "detected", "flagged", "refused", "silent", "error")


@dataclass
class Cell:
    scenario: str
    factor: str
    level: str
    sets: dict[str, str]
    unsafe_dt: bool = False
    #: the base point's name where it is not the scenario's (``SCENARIO_OF``)
    base: str = ""
    verdict: str = ""
    exit_code: int | None = None
    wall_s: float = 0.0
    steps: int = 0
    simulated_time: float = 0.0
    diagnostic: dict | None = None
    audit: dict = field(default_factory=dict)
    message: str = ""

    @property
    def row(self) -> str:
        """The map's row label: the base point's name."""
        return self.base or self.scenario

    @property
    def name(self) -> str:
        return f"{self.row}__{self.factor}__{self.level}".replace("/", "_")


#: each scenario's base point of the map (coarse, so that the whole map fits its run budget)
BASES = {
    "hydrostatic": {"l0": "0.02", "end_time": "2", "settle_time": "1", "frame_dt": "0.1"},
    "dam_break": {"l0": "0.01", "end_time": "0.6", "frame_dt": "0.05"},
    "cargo_dump": {"material": "grains_mu02", "l0": "0.01", "end_time": "1.5", "frame_dt": "0.1"},
    "lamination": {"l0": "0.01", "end_time": "1.5", "frame_dt": "0.1"},
    # the default cargo dump (grains mu 0.1, default l0): the coarse base above arches over the
    # orifice, so its time-step row never tests a flowing dump; this one flows from 0.1 s on and
    # is run for the time step only (its cells take minutes, not seconds)
    "cargo_dump_flowing": {"end_time": "0.6", "frame_dt": "0.05"},
}
#: base points named otherwise than their scenario
SCENARIO_OF = {"cargo_dump_flowing": "cargo_dump"}
#: the coarse base points, mapped for every factor
COARSE = ("hydrostatic", "dam_break", "cargo_dump", "lamination")

#: factor -> (levels, base points it applies to)
FACTORS = {
    "dt_over_courant_limit": (("0.1", "0.25", "0.5", "1", "1.5", "2"), tuple(BASES)),
    "l0_factor": (("1.5", "1", "0.7"), COARSE),
    "viscosity": (("1e-6", "1e-4", "1e-2", "1e-1"), ("hydrostatic", "dam_break")),
    "density_ratio": (("1", "2", "4", "10", "100"), ("lamination",)),
    "friction": (("0", "0.1", "0.4", "0.7", "1"), ("cargo_dump",)),
    "jitter": (("0", "0.05", "0.1", "0.2"), COARSE),
    "duration_factor": (("1", "4", "10"), ("hydrostatic", "cargo_dump")),
}

QUICK_FACTORS = {
    "dt_over_courant_limit": (("0.5", "2"), COARSE),
    "jitter": (("0.2",), COARSE),
}


def _material_file(folder: Path, name: str, text: str) -> str:
    folder.mkdir(parents=True, exist_ok=True)
    path = folder / f"{name}.toml"
    path.write_text(text)
    return str(path)


def courant_step(scenario: str, sets: dict[str, str]) -> float:
    """The Courant-1 time step l0 / U of a scene (U: its a-priori velocity scale)."""
    from .run import prepare

    _, _, sim = prepare(scenario, sets)
    return sim.l0 / sim.scene.velocity_scale


def make_cells(factors: dict, bases: dict, materials_dir: Path) -> list[Cell]:
    """Every (base point, factor, level) cell; a level equal to the base point is run once."""
    cells: list[Cell] = []
    seen = {}
    for factor, (levels, base_names) in factors.items():
        for base_name in base_names:
            sc = SCENARIO_OF.get(base_name, base_name)
            base = dict(bases[base_name])
            for level in levels:
                sets = dict(base)
                unsafe = False
                x = float(level)
                if factor == "dt_over_courant_limit":
                    sets["dt"] = f"{x * courant_step(sc, base):.6g}"
                    unsafe = True
                elif factor == "l0_factor":
                    sets["l0"] = f"{x * float(base['l0']):.6g}"
                elif factor == "viscosity":
                    sets["material"] = _material_file(
                        materials_dir, f"water_nu{level}",
                        f'model = "fluid"\ndescription = "water, nu {level}"\n[parameters]\n'
                        f"density = 1000.0\nkinematic_viscosity = {x}\n")
                elif factor == "density_ratio":
                    if x == 1.0:
                        sets["uniform_density"] = "3000"
                    else:  # heavy / light = x, the middle one between, Table 3's frictions
                        dens = (1000.0 * x, 1000.0 * x ** 0.5, 1000.0)
                        names = [_material_file(
                            materials_dir, f"grains_ratio{level}_{k}",
                            f'model = "granular"\ndescription = "ratio {level} population {k}"\n'
                            f"[parameters]\ndensity = {d}\nmu = {mu}\n")
                            for k, (d, mu) in enumerate(zip(dens, (0.4, 0.3, 0.2)))]
                        sets["populations"] = ",".join(names)
                elif factor == "friction":
                    sets["mu"] = level
                elif factor == "jitter":
                    sets["jitter"] = level
                    sets["seed"] = "1"
                elif factor == "duration_factor":
                    sets["end_time"] = f"{x * float(base['end_time']):.6g}"
                    sets["frame_dt"] = f"{x * float(base['frame_dt']):.6g}"
                else:
                    raise KeyError(factor)
                key = (base_name, tuple(sorted(sets.items())), unsafe)
                if key in seen:  # the base point, already in the map under another factor
                    continue
                seen[key] = True
                cells.append(Cell(sc, factor, level, sets, unsafe,
                                  base_name if base_name != sc else ""))
    return cells


def run_cell(cell: Cell, out_root: Path, keep_frames: bool = False, timeout: float = 1800) -> Cell:
    """Run one cell with ``mps run`` in a child process and judge it."""
    out = out_root / cell.name
    args = [sys.executable, "-m", "multiphase_mps.cli", "run", cell.scenario, "--out", str(out),
            "--overwrite", "--quiet"]
    for k, v in cell.sets.items():
        args += ["--set", f"{k}={v}"]
    if cell.unsafe_dt:
        args.append("--unsafe-dt")
    env = {**os.environ, "NUMBA_NUM_THREADS": "1"}
    t0 = time.perf_counter()
    try:
        r = subprocess.run(args, capture_output=True, text=True, timeout=timeout, env=env)
        cell.exit_code = r.returncode
        tail = (r.stderr.strip().splitlines() or [""])[-1]
    except subprocess.TimeoutExpired:
        cell.exit_code, tail = None, f"timed out after {timeout:g} s"
    cell.wall_s = time.perf_counter() - t0
    if cell.exit_code == 2:
        cell.verdict, cell.message = "refused", tail
        return cell
    try:
        s = json.loads((out / "summary.json").read_text())
        cell.steps, cell.simulated_time = s.get("steps", 0), s.get("simulated_time", 0.0)
        cell.diagnostic = s.get("diagnostic")
        a = audit_run(out)
        cell.audit = a.as_dict()
    except (OSError, ValueError, KeyError) as exc:
        cell.verdict, cell.message = "error", f"{tail} ({exc!r})"
        return cell
    classify(cell, s, a, tail)
    if not keep_frames:
        for f in (out / "frames").glob("*.vtp"):
            f.unlink()
        for f in out.glob("*.npz"):
            f.unlink()
    return cell


def classify(cell: Cell, summary: dict, audit, tail: str = "") -> Cell:
    """Set ``cell.verdict`` and ``cell.message`` from its exit code, its ``summary.json`` and the
    frame auditor's :class:`~multiphase_mps.audit.Audit` (the module docstring's rules)."""
    failed = {f["check"] for f in audit.failures}
    warned = [w for w in summary.get("warnings") or [] if w.get("check") == "volume"]
    if not audit.passed and cell.exit_code == 0 and failed == {"volume"} and warned:
        cell.verdict = "flagged"
        cell.message = f"engine warning: {warned[0].get('detail')}"
    elif not audit.passed:
        cell.verdict = "silent"
        cell.message = "; ".join(f"{f['check']} at t = {f['time']:.4g}: {f['detail']}"
                                 for f in audit.failures[:3])
    elif cell.exit_code == 0:
        cell.verdict = "stable"
    elif cell.exit_code == 3:
        cell.verdict = "detected"
        d = cell.diagnostic or {}
        cell.message = f"{d.get('check')} at step {d.get('step')}, t = {d.get('time', 0):.4g} s: {d.get('detail')}"
    else:
        cell.verdict, cell.message = "error", tail
    return cell


def as_row(cell: Cell) -> dict:
    return {**asdict(cell), "name": cell.name}
