"""The parameter reference: every scenario, material definition and material model, as Markdown.

Generated from the registry, from the same declarations ``mps list --details`` prints (the
scenarios' ``Params``, the material models' ``all_parameters()``, the definition files), so it
cannot say anything the code does not::

    python -m multiphase_mps.reference --out docs/parameters.md   # regenerate the checked-in file
    python -m multiphase_mps.reference                            # print it

``tests/test_docs.py`` fails when ``docs/parameters.md`` differs from a fresh generation. The
output holds no install paths (the default test lane installs the package non-editable), only
module and file names, so the same code gives the same text on every machine.
"""
from __future__ import annotations

import argparse
import sys
from pathlib import Path

from . import registry
from .errors import InputError
from .params import Parameter, RunParams, parameters_of

HEADER = """\
# Parameter reference

Generated from the code by `python -m multiphase_mps.reference --out docs/parameters.md`: do not
edit by hand (`tests/test_docs.py` fails when this file is out of date). `mps list --details`
prints the same in a terminal. A scenario parameter is set with `mps run SCENARIO --set
NAME=VALUE` (or `simulate(SCENARIO, {NAME: "VALUE"})` from Python), a material parameter in the
material's TOML definition file. A value outside its allowed range is refused before anything is
computed. How to add your own: [writing a material](writing_a_material.md),
[writing a scenario](writing_a_scenario.md).
"""

# where the project's own import packages live in the repository (pyproject's package-dir), for
# links from docs/; modules of other packages are named without a link
_SOURCE_DIRS = {"mps_scenarios": "scenarios", "mps_materials": "materials",
                "multiphase_mps": "multiphase_mps"}


def _cell(text) -> str:
    return str(text).replace("|", "\\|").replace("\n", " ")


def _value(v) -> str:
    if v is None:
        return "none"
    if isinstance(v, bool):
        return "true" if v else "false"
    if isinstance(v, float):
        return f"{v:.6g}"
    return str(v)


def _sentence(text: str) -> str:
    """A one-line description as a sentence: capital first letter, full stop."""
    text = text.strip()
    if not text:
        return ""
    return text[0].upper() + text[1:] + ("" if text.endswith(".") else ".")


def _source(module: str) -> str:
    """``module`` (``mps_scenarios.dam_break``), linked to its file when it is the project's."""
    package, _, rest = module.partition(".")
    if package in _SOURCE_DIRS and rest:
        return f"[`{module}`](../{_SOURCE_DIRS[package]}/{rest.replace('.', '/')}.py)"
    return f"`{module}`"


def _table(params, with_value=None) -> list[str]:
    """A Markdown table of declared parameters; ``with_value(parameter)``, when given, is the text
    of the value column in place of the default."""
    head = "default" if with_value is None else "value"
    rows = [f"| parameter | {head} | unit | allowed | meaning |", "|---|---|---|---|---|"]
    for p in params:
        shown = _value(p.default) if with_value is None else with_value(p)
        rows.append(f"| `{p.name}` | {_cell(shown)} | {_cell(p.unit) or '-'} "
                    f"| {_cell(p.allowed())} | {_cell(p.doc)} |")
    return rows


def _anchor(prefix: str, name: str) -> str:
    return f"{prefix}-{name}".lower().replace("_", "-")


def _scenarios() -> list[str]:
    common = parameters_of(RunParams)
    lines = ["## Scenarios", "",
             "Each scenario has the parameters of the "
             "[common table](#parameters-every-scenario-has) and its own, listed under its name; "
             "where a scenario gives a common parameter another default or meaning, it is listed "
             "there too.", ""]
    table = registry.scenarios()
    mods = {name: registry.scenario(name) for name in sorted(table)}
    for name, mod in mods.items():
        lines.append(f"- [`{name}`](#{_anchor('scenario', name)}): "
                     f"{getattr(mod, 'DESCRIPTION', '')}")
    lines += ["", "### Parameters every scenario has", "",
              "Resolution, time, output and solver settings (`multiphase_mps.params.RunParams`).",
              ""]
    lines += _table(common.values())
    for name, mod in mods.items():
        own: list[Parameter] = [p for pname, p in parameters_of(mod.Params).items()
                                if common.get(pname) != p]
        lines += ["", f'<a id="{_anchor("scenario", name)}"></a>', "", f"### Scenario `{name}`",
                  "", f"{_sentence(getattr(mod, 'DESCRIPTION', ''))} "
                  f"Source: {_source(mod.__name__)}.", ""]
        lines += _table(own) if own else ["No parameters besides the common ones."]
    return lines


def _definitions() -> list[str]:
    lines = ["## Material definitions", "",
             "The materials a scene can name (`--set material=NAME`): TOML files in `materials/` "
             "(and in the folders of `MPS_MATERIALS_PATH`). Each names a model and sets its "
             "parameters; a parameter the file leaves out takes the model's default.", ""]
    rows = registry.materials_catalogue()
    for row in rows:
        lines.append(f"- [`{row['name']}`](#{_anchor('material', row['name'])}) "
                     f"(model `{row['model']}`): {row['description']}")
    for row in rows:
        cls = registry.model(row["model"])
        values = registry.read_definition(Path(row["path"]))["values"]

        def shown(p, values=values):
            if p.name in values:
                return _value(values[p.name])
            return f"{_value(p.default)} (model default)"

        lines += ["", f'<a id="{_anchor("material", row["name"])}"></a>', "",
                  f"### Material `{row['name']}`", "",
                  f"{_sentence(row['description'])} Model "
                  f"[`{row['model']}`](#{_anchor('model', row['model'])}), "
                  f"file `{Path(row['path']).name}`.", ""]
        lines += _table(cls.all_parameters(), with_value=shown)
    return lines


def _models() -> list[str]:
    lines = ["## Material models", "",
             "The code behind the definitions, registered under the entry-point group "
             f"`{registry.MODEL_GROUP}` (or in code with `register_material`). Every model also "
             "has the collision model's two parameters, with a default of its own.", ""]
    for key, (cls, provider) in sorted(registry.models().items()):
        lines += [f'<a id="{_anchor("model", key)}"></a>', "",
                  f"### Model `{key}` (kind `{cls.kind}`)", "",
                  f"{_sentence(cls.description)} Provided by {_cell(provider)}; source "
                  f"{_source(cls.__module__)}.", ""]
        lines += _table(cls.all_parameters())
        if cls.mixing:
            lines += ["", "Mixing rules (how a pair parameter meets another material's):", ""]
            lines += [f"- `{k}`: {v}" for k, v in cls.mixing.items()]
        lines.append("")
    return lines


def generate() -> str:
    """The whole reference as Markdown text (ends with one newline)."""
    parts = [HEADER.rstrip("\n"), "", *_scenarios(), "", *_definitions(), "", *_models()]
    return "\n".join(parts).rstrip("\n") + "\n"


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(prog="python -m multiphase_mps.reference",
                                 description="write the parameter reference (Markdown)")
    ap.add_argument("--out", help="file to write (default: print to stdout)")
    args = ap.parse_args(argv)
    try:
        text = generate()
    except InputError as exc:  # a broken plugin or definition names itself, as in `mps list`
        print(f"error: {exc.field}: {exc.message}", file=sys.stderr)
        return 2
    if args.out:
        Path(args.out).parent.mkdir(parents=True, exist_ok=True)
        Path(args.out).write_text(text)
    else:
        sys.stdout.write(text)
    return 0


if __name__ == "__main__":
    sys.exit(main())
