"""Shared fixtures: lattices, subprocess CLI runs, the dimension parametrisation."""
from __future__ import annotations

import os
import subprocess
import sys

# first: the package sets one BLAS thread before numpy loads (see multiphase_mps/__init__.py);
# imported after numpy, as before, the suite ran with BLAS threads fighting numba's workers
import multiphase_mps  # noqa: F401  isort: skip

import numpy as np
import pytest

from multiphase_mps.geometry import block


@pytest.fixture(params=[2, 3], ids=["2d", "3d"])
def dim(request):
    return request.param


def lattice(dim: int, n: int, l0: float = 1.0) -> np.ndarray:
    """A perfect n^dim lattice of spacing l0 starting at the origin."""
    return np.ascontiguousarray(block(np.zeros(dim), np.full(dim, n * l0), l0))


def run_mps(args, cwd=None, env=None, timeout=900):
    """Run the ``mps`` CLI in a child process; returns CompletedProcess (text)."""
    e = dict(os.environ)
    e.update(env or {})
    return subprocess.run([sys.executable, "-m", "multiphase_mps.cli", *args], cwd=cwd, env=e,
                          capture_output=True, text=True, timeout=timeout)
