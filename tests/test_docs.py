"""The documentation runs: both guides are executed block by block, and the parameter reference
is the one the code generates now.

A guide's fenced blocks are taken in order: ```` ```python file=PATH ```` and ```` ```toml file=PATH ````
blocks are files, saved under the test's empty working folder (blocks with the same path are
appended, so a module can be shown in parts); every other ```` ```python ```` block runs in one
namespace, as a reader would run them in a script. Every ``toml`` block must parse. The guides'
own ``assert`` statements state what they claim; the tests below repeat the central ones, so
that a claim removed from a guide is still checked.

Nothing leaks into the rest of the suite: the working folder, ``sys.path``, the code-registered
models and ``MPS_MATERIALS_PATH`` are restored, the registry's entry-point discovery is reset,
and the guides' modules are dropped from ``sys.modules``.
"""
from __future__ import annotations

import re
import sys
import tomllib
from pathlib import Path

import pytest

from multiphase_mps import reference, registry

DOCS = Path(__file__).resolve().parents[1] / "docs"
FENCE = re.compile(r"^```(\w+)([^\n]*)\n(.*?)^```[ \t]*$", re.S | re.M)


def blocks(path: Path):
    """(language, saved-file path or None, code) of each fenced block, in order."""
    out = []
    for lang, info, code in FENCE.findall(path.read_text()):
        m = re.search(r"\bfile=(\S+)", info)
        out.append((lang, m.group(1) if m else None, code))
    return out


def run_guide(name: str, workdir: Path) -> dict:
    """Execute the guide ``docs/NAME`` in ``workdir`` (the caller's current folder)."""
    path = DOCS / name
    ns: dict = {"__name__": f"docs_{Path(name).stem}"}
    written: set[str] = set()
    for k, (lang, target, code) in enumerate(blocks(path)):
        if lang == "toml":
            tomllib.loads(code)  # a broken TOML example fails here, saved or not
        if target is not None:
            f = workdir / target
            f.parent.mkdir(parents=True, exist_ok=True)
            with f.open("a" if target in written else "w") as fh:
                fh.write(code)
            written.add(target)
        elif lang == "python":
            exec(compile(code, f"{path.name}, block {k + 1}", "exec"), ns)
    return ns


@pytest.fixture
def guide_env(tmp_path, monkeypatch):
    """An empty working folder and a registry that forgets everything the guide registers."""
    monkeypatch.chdir(tmp_path)
    monkeypatch.setattr(sys, "path", list(sys.path))
    monkeypatch.setattr(registry, "_code_models", dict(registry._code_models))
    monkeypatch.setattr(registry, "_code_scenarios", dict(registry._code_scenarios))
    monkeypatch.delenv("MPS_MATERIALS_PATH", raising=False)
    before = set(sys.modules)
    registry.reset()
    yield tmp_path
    for mod in set(sys.modules) - before:
        f = getattr(sys.modules[mod], "__file__", None) or ""
        if f.startswith(str(tmp_path)):
            del sys.modules[mod]
    registry.reset()  # rediscovered after monkeypatch restores sys.path and the code models


def test_material_guide_runs(guide_env):
    ns = run_guide("writing_a_material.md", guide_env)
    # the power-law term pair is in the run's plan, at its stages, once a step
    s = ns["summary"]
    calls = {t["key"]: (t["stage"], t["calls"]) for t in s["plan"]["terms"]}
    assert calls == {"powerlaw.shear_rate": ("PREPARE", s["steps"]),
                     "powerlaw.viscosity": ("EXPLICIT", s["steps"])}
    assert s["steps"] > 50 and s["status"] == "completed"
    assert s["materials"][0]["model"] == "powerlaw"
    # the viscous term dissipates; the paste flows slower than water; water's plan skips it
    assert s["energy"]["terms"]["powerlaw.viscosity[paste]"] < 0
    assert ns["front_paste"] < 0.95 * ns["front_water"]
    assert ns["water"].sim.plan.keys() == ["fluid.viscosity"]
    # the entry point was found by a fresh process
    assert "my-fluids (powerlaw_fluid:PowerLawFluid)" in ns["line"]


def test_scenario_guide_runs(guide_env):
    ns = run_guide("writing_a_scenario.md", guide_env)
    s = ns["summary"]
    m = s["metrics"]
    assert s["scenario"] == "free_fall" and s["status"] == "completed"
    # the centre of mass falls as g t^2 / 2, up to the first-order lead of the time stepping
    assert m["free_fall_time"] > 0.1
    assert abs(m["com_drop"] - m["com_drop_exact"]) < 0.01 * m["com_drop_exact"]
    # and the falling block carries no pressure to speak of
    assert m["max_pressure_ratio"] < 0.01
    assert s["parameters"]["drop_height"] == {"value": 0.2, "unit": "m"}


def test_guides_leave_the_registry_as_it_was():
    assert "powerlaw" not in registry.models()
    assert "free_fall" not in registry.scenarios()


def test_parameter_reference_is_current(monkeypatch):
    monkeypatch.delenv("MPS_MATERIALS_PATH", raising=False)
    fresh = reference.generate()
    checked_in = (DOCS / "parameters.md").read_text()
    assert checked_in == fresh, (
        "docs/parameters.md is out of date with the code's parameters; regenerate it with "
        "`.venv/bin/python -m multiphase_mps.reference --out docs/parameters.md` and commit it")


def test_parameter_reference_covers_everything():
    text = (DOCS / "parameters.md").read_text()
    for name in registry.scenarios():
        assert f"### Scenario `{name}`" in text
    for row in registry.materials_catalogue():
        assert f"### Material `{row['name']}`" in text
    for key, (cls, _) in registry.models().items():
        assert f"### Model `{key}`" in text
        for p in cls.all_parameters():
            assert f"| `{p.name}` |" in text
    assert "/work/" not in text and "site-packages" not in text  # no install paths
