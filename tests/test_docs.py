"""The documentation is the code's: the parameter reference is the one the code generates now."""
from __future__ import annotations

from pathlib import Path

from multiphase_mps import reference, registry

DOCS = Path(__file__).resolve().parents[1] / "docs"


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
