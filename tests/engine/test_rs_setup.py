"""The lean Ruge–Stüben set-up (multiphase_mps.rs_setup) against pyamg's ``ruge_stuben_solver``:
the same levels bit for bit (matrices, interpolation, restriction, C/F splitting), on PPE systems
of the engine and on the input forms its Python steps treat differently, and a run that follows
the pyamg set-up's trajectory exactly."""
import numpy as np
import pyamg
import pytest
import scipy.sparse as sp

from multiphase_mps import multigrid
from multiphase_mps.multigrid import hierarchy, lean_hierarchy
from multiphase_mps.rs_setup import same_levels
from multiphase_mps.run import prepare


def _system(scenario, sets, steps):
    sim = prepare(scenario, sets)[2]
    for _ in range(steps):
        sim.step()
    a, st = sim.state.arrays, sim.state
    A, _b, _rows = sim.ppe.assemble(a["x"], a["v"], a["n"], a["rho"], a["kind"], a["free_surface"],
                                    sim.nl_new, st.dt)
    return A


@pytest.fixture(scope="module")
def systems():
    """A 2D dam break's front, a cargo dump of grains whose stream is falling (identity rows of
    free-surface grains among interior ones), a 3D tank."""
    return {
        "dam_break": _system("dam_break", {"l0": str(0.15 / 40), "end_time": "1"}, 30),
        "cargo_dump": _system("cargo_dump", {"l0": "0.01", "end_time": "1"}, 150),
        "dam_break_3d": _system("dam_break", {"dim": "3", "l0": "0.015", "end_time": "1"}, 5),
    }


def _assert_levels_equal(A):
    ref, lean = hierarchy(A), lean_hierarchy(A)
    assert same_levels(ref, lean)
    return lean.levels


@pytest.mark.parametrize("name", ["dam_break", "cargo_dump", "dam_break_3d"])
def test_levels_are_pyamgs_bit_for_bit(systems, name):
    lean = _assert_levels_equal(systems[name])
    assert len(lean) >= 3  # a real hierarchy: coarse levels from unsorted Galerkin products
    assert not lean[1].A.has_sorted_indices or not lean[2].A.has_sorted_indices


def test_an_unsorted_matrix_with_explicit_zeros_gives_pyamgs_levels(systems):
    """The fine level in the form the coarse ones come in (rows not sorted), and with entries
    stored as zeros: the element-wise product and the diagonal removal take their other paths."""
    A = systems["dam_break"].copy()
    rng = np.random.default_rng(7)
    off = np.flatnonzero(np.repeat(np.arange(A.shape[0]), np.diff(A.indptr)) != A.indices)
    A.data[rng.choice(off, 40, replace=False)] = 0.0
    for i in range(A.shape[0]):  # each row's entries in a random order
        lo, hi = A.indptr[i], A.indptr[i + 1]
        p = lo + rng.permutation(hi - lo)
        A.indices[lo:hi], A.data[lo:hi] = A.indices[p], A.data[p]
    U = sp.csr_matrix((A.data, A.indices, A.indptr), shape=A.shape)
    assert not U.has_sorted_indices and (U.data == 0).sum() == 40
    _assert_levels_equal(U)


def test_the_comparison_sees_one_ulp_and_one_index_type(systems):
    """``same_levels``, which the tests above rest on, tells apart hierarchies that differ by one
    unit in the last place of one interpolation weight, or only in an index dtype."""
    A = systems["cargo_dump"]
    ref, lean = hierarchy(A), lean_hierarchy(A)
    lean.levels[1].P.data[3] = np.nextafter(lean.levels[1].P.data[3], np.inf)
    assert not same_levels(ref, lean)
    lean = lean_hierarchy(A)
    lean.levels[0].R.indices = lean.levels[0].R.indices.astype(np.int64)
    assert not same_levels(ref, lean)
    assert same_levels(ref, lean_hierarchy(A))


def test_a_matrix_below_the_coarse_size_is_one_level():
    A = pyamg.gallery.poisson((5, 5), format="csr")
    assert len(lean_hierarchy(A).levels) == len(hierarchy(A).levels) == 1


def test_refuses_what_it_does_not_build():
    with pytest.raises(ValueError):
        lean_hierarchy(sp.csr_matrix(np.eye(3)), smoother="jacobi")
    with pytest.raises(ValueError):
        lean_hierarchy(sp.csc_matrix(np.eye(3)))


def test_a_cargo_dump_follows_the_pyamg_set_up_exactly(monkeypatch):
    """Grains flowing out of the container for 120 steps, with the hierarchy rebuilt several times
    on the way (9 times since the particles are kept in search-cell order): the same positions and
    velocities to the bit with either set-up."""
    finals = []
    for lean in (True, False):
        if not lean:
            monkeypatch.setattr(multigrid, "lean_hierarchy", hierarchy)
        sim = prepare("cargo_dump", {"l0": "0.01", "end_time": "1"})[2]
        for _ in range(120):
            sim.step()
        a = sim.state.arrays
        finals.append((a["x"].copy(), a["v"].copy(), sim.hierarchy.builds))
    (x1, v1, b1), (x2, v2, b2) = finals
    assert b1 == b2 and b1 >= 5  # several set-ups compared, not just the first
    assert np.array_equal(x1, x2) and np.array_equal(v1, v2)
