"""The scripts under ``benchmarks/`` as tests reach them: their path, and their module."""
import importlib.util
from pathlib import Path
from types import ModuleType

BENCHMARKS = Path(__file__).resolve().parent.parent / "benchmarks"


def script_path(name: str) -> Path:
    """``benchmarks/NAME.py``."""
    return BENCHMARKS / f"{name}.py"


def load_script(name: str) -> ModuleType:
    """Import ``benchmarks/NAME.py`` as a module (the folder is not a package)."""
    spec = importlib.util.spec_from_file_location(name, script_path(name))
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    return mod
