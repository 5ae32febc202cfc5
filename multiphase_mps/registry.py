"""String-keyed registries of material models, material definitions and scenarios.

- Material **models** are classes registered under the entry-point group
  ``multiphase_mps.materials`` (the project registers its own ``fluid`` model there too, so the
  plugin path is exercised on every install), or in code with :func:`register_material`. They are
  discovered lazily, on first use. A key provided twice is an error naming both providers.
- Material **definitions** are TOML files (``materials/*.toml`` in the package ``mps_materials``,
  every ``*.toml`` in the folders of ``MPS_MATERIALS_PATH``, or a path given directly); each names
  a model and gives its parameters with units.
- **Scenarios** are modules registered under the entry-point group ``multiphase_mps.scenarios``,
  or in code with :func:`register_scenario`.

What is registered in code lasts for the Python process (a script, a notebook, a test) and can be
taken back with :func:`unregister_material` / :func:`unregister_scenario`; the entry points are
what every process, and the ``mps`` command line, sees.
"""
from __future__ import annotations

import importlib
import importlib.metadata as md
import importlib.resources
import os
import tomllib
from pathlib import Path
from types import ModuleType

from .errors import InputError
from .material import MaterialModel

MODEL_GROUP = "multiphase_mps.materials"
SCENARIO_GROUP = "multiphase_mps.scenarios"

_models: dict[str, tuple[type[MaterialModel], str]] | None = None
_code_models: dict[str, tuple[type[MaterialModel], str]] = {}


def register_material(cls: type[MaterialModel], provider: str = "code") -> type[MaterialModel]:
    """Register a material model class in code (usable as a decorator)."""
    key = cls.model
    if not key:
        raise InputError("model", f"{cls.__name__} declares no model name")
    prior = _code_models.get(key) or (_models or {}).get(key)
    if prior is not None and prior[0] is not cls:
        raise InputError("model", f"model {key!r} is provided twice: by {prior[1]} and by {provider}")
    _code_models[key] = (cls, provider)
    if _models is not None:
        _models[key] = (cls, provider)
    return cls


def _forget(table: dict, key: str, field: str) -> None:
    """Drop ``key`` from a table of code registrations, or say what is registered."""
    if key not in table:
        raise InputError(field, f"{field} {key!r} was not registered in code; registered: "
                                f"{', '.join(sorted(table)) or 'none'}")
    del table[key]


def unregister_material(key: str) -> None:
    """Forget a model registered in code with :func:`register_material` (entry points stay)."""
    _forget(_code_models, key, "model")
    reset()


def reset() -> None:
    """Forget discovered entry points (tests that install a plugin on the fly call this)."""
    global _models
    _models = None


def models() -> dict[str, tuple[type[MaterialModel], str]]:
    global _models
    if _models is None:
        found: dict[str, tuple[type[MaterialModel], str]] = {}
        for ep in md.entry_points(group=MODEL_GROUP):
            provider = f"{ep.dist.name if ep.dist else '?'} ({ep.value})"
            if ep.name in found and found[ep.name][1] != provider:
                raise InputError("model", f"model {ep.name!r} is provided twice: by "
                                          f"{found[ep.name][1]} and by {provider}")
            try:
                cls = ep.load()
            except Exception as exc:  # a broken plugin names itself, it does not crash the CLI
                raise InputError("model", f"plugin {provider} failed to load: {exc}") from None
            if not (isinstance(cls, type) and issubclass(cls, MaterialModel)):
                raise InputError("model", f"plugin {provider} is not a MaterialModel subclass")
            if cls.model != ep.name:
                raise InputError("model", f"plugin {provider} is registered as {ep.name!r} but "
                                          f"declares model {cls.model!r}")
            found[ep.name] = (cls, provider)
        for key, val in _code_models.items():
            if key in found and found[key][0] is not val[0]:
                raise InputError("model", f"model {key!r} is provided twice: by {found[key][1]} "
                                          f"and by {val[1]}")
            found[key] = val
        _models = found
    return _models


def model(name: str) -> type[MaterialModel]:
    table = models()
    if name not in table:
        raise InputError("model", f"unknown material model {name!r}; known: {', '.join(sorted(table))}")
    return table[name][0]


# ---------------------------------------------------------------------------- definitions

def _definition_dirs() -> list[Path]:
    dirs = [Path(str(importlib.resources.files("mps_materials")))]
    for part in os.environ.get("MPS_MATERIALS_PATH", "").split(os.pathsep):
        if part:
            # a mistyped folder would otherwise leave its materials "unknown", naming the wrong cause
            if not Path(part).is_dir():
                raise InputError("MPS_MATERIALS_PATH", f"{part} is not a folder; allowed: folders of "
                                                       f"material .toml files, separated by {os.pathsep!r}")
            dirs.append(Path(part))
    return dirs


def definition_files() -> dict[str, Path]:
    """Material name -> TOML file, over all definition folders (later folders may not shadow)."""
    out: dict[str, Path] = {}
    for d in _definition_dirs():
        for f in sorted(d.glob("*.toml")):
            if f.stem in out:
                raise InputError("material", f"material {f.stem!r} is defined twice: {out[f.stem]} and {f}")
            out[f.stem] = f
    return out


def read_definition(path: Path) -> dict:
    """Parse one TOML material definition into {name, model, description, values}."""
    field = f"material file {path}"
    try:
        data = tomllib.loads(Path(path).read_text())
    except FileNotFoundError:
        raise InputError("material", f"no such material file: {path}") from None
    except IsADirectoryError:
        raise InputError("material", f"{path} is a folder; allowed: a material name from `mps list` "
                                     "or a .toml material file") from None
    except OSError as exc:
        raise InputError("material", f"cannot read material file {path}: {exc.strerror}") from None
    except (tomllib.TOMLDecodeError, UnicodeDecodeError) as exc:
        raise InputError(field, f"not valid TOML: {exc}") from None
    if not isinstance(data.get("model"), str):
        raise InputError(f"{field}: model", "a model name is required, e.g. model = \"fluid\"")
    cls = model(data["model"])
    units = {p.name: p.unit for p in cls.all_parameters()}
    raw = data.get("parameters", {})
    if not isinstance(raw, dict):
        raise InputError(f"{field}: parameters", "must be a table of name = value or {value, unit}")
    values = {}
    for key, val in raw.items():
        if isinstance(val, dict):
            if "value" not in val:
                raise InputError(f"{field}: parameters.{key}", "a table needs a 'value'")
            unit = val.get("unit", units.get(key, ""))
            if key in units and unit != units[key]:
                raise InputError(f"{field}: parameters.{key}",
                                 f"unit {unit!r} is not the declared unit {units[key]!r}")
            val = val["value"]
        values[key] = val
    name = data.get("name", Path(path).stem)
    return {"name": name, "model": data["model"], "description": data.get("description", ""),
            "values": values, "path": str(path)}


def load_material(spec: str, overrides: dict | None = None, name: str | None = None) -> MaterialModel:
    """Make a scene material from a definition name (``water``) or a TOML path, plus overrides."""
    if spec.endswith(".toml") or os.sep in spec:
        path = Path(spec)
    else:
        files = definition_files()
        if spec not in files:
            raise InputError("material", f"unknown material {spec!r}; known: {', '.join(sorted(files))}")
        path = files[spec]
    d = read_definition(path)
    values = dict(d["values"])
    values.update(overrides or {})
    return model(d["model"])(name or d["name"], values, source=d["path"])


def materials_catalogue() -> list[dict]:
    rows = []
    for mname, path in sorted(definition_files().items()):
        d = read_definition(path)
        rows.append({"name": mname, "model": d["model"], "description": d["description"],
                     "path": str(path)})
    return rows


# ---------------------------------------------------------------------------- scenarios

#: what :func:`multiphase_mps.run.prepare` and the CLI read from a scenario module
SCENARIO_REQUIRES = ("NAME", "DESCRIPTION", "Params", "build_scene")

_code_scenarios: dict[str, tuple[ModuleType, str]] = {}


def _entry_point_scenarios() -> dict[str, md.EntryPoint]:
    return {ep.name: ep for ep in md.entry_points(group=SCENARIO_GROUP)}


def register_scenario(module: ModuleType | str, provider: str = "code") -> ModuleType:
    """Register a scenario module (or its import path) in code, under its ``NAME``.

    The module needs ``NAME``, ``DESCRIPTION``, ``Params`` and ``build_scene`` (the scenario
    guide, ``docs/writing_a_scenario.md``); a name an entry point or another module already holds
    is an error naming both. A run of it resumes (``mps run --resume``) only in a process that
    registered it again; the entry point makes it known to every process."""
    if isinstance(module, str):
        try:
            module = importlib.import_module(module)
        except ImportError as exc:
            raise InputError("scenario", f"cannot import scenario module {module!r}: {exc}") from None
    missing = [a for a in SCENARIO_REQUIRES if not hasattr(module, a)]
    if missing:
        raise InputError("scenario", f"module {module.__name__} lacks {', '.join(missing)}; a "
                                     f"scenario module needs {', '.join(SCENARIO_REQUIRES)}")
    name = module.NAME
    eps = _entry_point_scenarios()
    if name in eps and eps[name].value != module.__name__:
        raise InputError("scenario", f"scenario {name!r} is provided twice: by the entry point "
                                     f"{eps[name].value} and by {provider} ({module.__name__})")
    prior = _code_scenarios.get(name)
    if prior is not None and prior[0] is not module:
        raise InputError("scenario", f"scenario {name!r} is provided twice: by {prior[1]} "
                                     f"({prior[0].__name__}) and by {provider} ({module.__name__})")
    _code_scenarios[name] = (module, provider)
    return module


def unregister_scenario(name: str) -> None:
    """Forget a scenario registered in code with :func:`register_scenario`."""
    _forget(_code_scenarios, name, "scenario")


def scenarios() -> dict[str, str]:
    """Scenario name -> where it comes from (the entry point's module, or the code provider)."""
    table = {name: ep.value for name, ep in _entry_point_scenarios().items()}
    table.update({name: f"{prov} ({mod.__name__})" for name, (mod, prov) in _code_scenarios.items()})
    return table


def scenario(name: str):
    if name in _code_scenarios:
        return _code_scenarios[name][0]
    eps = _entry_point_scenarios()
    if name not in eps:
        known = sorted(set(eps) | set(_code_scenarios))
        raise InputError("scenario", f"unknown scenario {name!r}; known: {', '.join(known)}")
    return importlib.import_module(eps[name].value)
