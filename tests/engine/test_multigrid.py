"""The compiled CG and V-cycle (multiphase_mps.multigrid) against pyamg's cycle under scipy's CG,
the reference path: the same preconditioner to round-off, a symmetric one with parallel blocks,
results that do not depend on the thread count, and the same trajectory in a run."""
import numba
import numpy as np
import pyamg
import pytest
import scipy.sparse.linalg as spla

from multiphase_mps.multigrid import MIN_BLOCK_ROWS, SMOOTHERS, VCycle, hierarchy
from multiphase_mps.run import prepare


@pytest.fixture(scope="module")
def dam_break_system():
    """The PPE system of a collapsing dam break (water column 0.15 m, 70 across, after 20
    steps): free-surface rows, wall rows, a moving front; 8.7k unknowns."""
    sim = prepare("dam_break", {"l0": str(0.15 / 70), "end_time": "1"})[2]
    for _ in range(20):
        sim.step()
    a, st = sim.state.arrays, sim.state
    A, b, _rows = sim.ppe.assemble(a["x"], a["v"], a["n"], a["rho"], a["kind"], a["free_surface"],
                                   sim.nl_new, st.dt)
    return A, b


def _scipy_cg(A, b, M, rtol=1e-8):
    count = [0]
    x, _ = spla.cg(A, b, x0=np.zeros_like(b), rtol=rtol, atol=0.0, maxiter=500, M=M,
                   callback=lambda _x: count.__setitem__(0, count[0] + 1))
    return x, count[0]


@pytest.mark.parametrize("smoother", list(SMOOTHERS))
def test_sequential_cycle_is_pyamgs_to_round_off(dam_break_system, smoother):
    A, b = dam_break_system
    ml = hierarchy(A, smoother)
    assert len(ml.levels) >= 4  # a real hierarchy: the cycle visits several coarse levels
    vc = VCycle(ml, parallel_blocks=1)
    z_ref = ml.aspreconditioner(cycle="V") @ b
    assert np.linalg.norm(vc.apply(b) - z_ref) <= 1e-13 * np.linalg.norm(z_ref)  # measured 2e-16
    # and CG around it takes scipy's iterations to the same solution
    x_ref, it_ref = _scipy_cg(A, b, ml.aspreconditioner(cycle="V"))
    x, it, rel, broke = vc.cg(A, b, np.zeros_like(b), 1e-8, 500)
    assert not broke and it == it_ref
    assert np.linalg.norm(b - A @ x) <= 1e-8 * np.linalg.norm(b)
    assert np.linalg.norm(x - x_ref) <= 1e-10 * np.linalg.norm(x_ref)


@pytest.mark.parametrize("smoother", list(SMOOTHERS))
@pytest.mark.parametrize("blocks", [1, 8])
def test_preconditioner_is_symmetric_and_cg_converges(dam_break_system, blocks, smoother):
    A, b = dam_break_system
    ml = hierarchy(A, smoother)
    vc = VCycle(ml, parallel_blocks=blocks)
    if blocks > 1:  # the fine level really is swept in parallel blocks
        assert vc.blocks[0] == min(blocks, A.shape[0] // MIN_BLOCK_ROWS) > 1
    rng = np.random.default_rng(3)
    u, v = rng.standard_normal(b.size), rng.standard_normal(b.size)
    # CG needs a symmetric preconditioner: u.Mv = v.Mu to round-off
    uMv, vMu = u @ vc.apply(v), v @ vc.apply(u)
    assert abs(uMv - vMu) <= 1e-12 * abs(uMv)
    assert u @ vc.apply(u) > 0.0  # and positive
    x, it, _rel, broke = vc.cg(A, b, np.zeros_like(b), 1e-8, 500)
    assert not broke
    assert np.linalg.norm(b - A @ x) <= 2e-8 * np.linalg.norm(b)
    _x_ref, it_ref = _scipy_cg(A, b, ml.aspreconditioner(cycle="V"))
    # the blocks weaken the smoother only where a coupling crosses a block boundary
    assert it <= it_ref + 2


def test_result_does_not_depend_on_the_thread_count(dam_break_system):
    A, b = dam_break_system
    vc = VCycle(hierarchy(A), parallel_blocks=8)
    threads = numba.get_num_threads()
    try:
        numba.set_num_threads(1)
        x1 = vc.cg(A, b, np.zeros_like(b), 1e-8, 500)[0]
    finally:
        numba.set_num_threads(threads)
    x2 = vc.cg(A, b, np.zeros_like(b), 1e-8, 500)[0]
    assert np.array_equal(x1, x2)


def test_a_one_level_hierarchy_is_the_coarse_solve():
    A = pyamg.gallery.poisson((5, 5), format="csr")  # 25 unknowns: below max_coarse, one level
    ml = hierarchy(A)
    assert len(ml.levels) == 1
    b = np.arange(25.0)
    x = VCycle(ml).cg(A, b, np.zeros(25), 1e-8, 50)[0]
    assert np.allclose(A @ x, b, rtol=1e-12, atol=1e-12)


def test_a_run_follows_the_reference_path():
    """A dam break with the compiled solve and with scipy's CG and pyamg's cycle: both stop at
    rtol 1e-8 from the same iterates, so the trajectories agree to far below a spacing. (At a
    liquid's default 1e-5 a residual that lands within round-off of the tolerance can stop one
    path an iteration before the other: 219 against 218 iterations over these 40 steps.)"""
    runs = {}
    for method in ("amg-cg", "amg-cg-scipy"):
        sim = prepare("dam_break", {"l0": str(0.15 / 30), "end_time": "1", "ppe_method": method,
                                    "ppe_rtol": "1e-8"})[2]
        for _ in range(40):
            sim.step()
        runs[method] = sim
    fast, ref = runs["amg-cg"], runs["amg-cg-scipy"]
    assert fast.ppe_iterations == ref.ppe_iterations
    assert fast.hierarchy.builds == ref.hierarchy.builds
    af, ar = fast.state.arrays, ref.state.arrays
    assert np.array_equal(af["id"], ar["id"])
    assert np.abs(af["x"] - ar["x"]).max() < 1e-9 * fast.l0
    assert np.abs(af["p"] - ar["p"]).max() < 1e-7 * 1000 * 9.81 * 0.3


def test_split_matrix_and_the_fused_presmoothing_are_a_sweep_and_its_residual(dam_break_system):
    """The split level matrix (off-diagonal CSR + diagonal) is the matrix; the pre-smoothing from
    zero is pyamg's forward Gauss-Seidel sweep from zero, and its residual is b - A x, to
    round-off; a row with a zero diagonal keeps x = 0 and its whole residual."""
    import scipy.sparse as sp

    from multiphase_mps.multigrid import _presmooth_from_zero, split_diagonal

    A, b = dam_break_system
    A = A.tolil()
    A[5, 5] = 0.0  # a zero diagonal (its row kept), as pyamg's sweep leaves such a row alone
    A = A.tocsr()
    A.sort_indices()
    off_ptr, off_idx, off_val, diag, inv_diag, upper = split_diagonal(
        A.indptr.astype(np.int64), A.indices.astype(np.uint32), A.data)
    n = A.shape[0]
    rebuilt = sp.csr_matrix((off_val, off_idx, off_ptr), shape=A.shape) + sp.diags(diag)
    assert abs(rebuilt - A).max() == 0.0
    assert inv_diag[5] == 0.0 and np.all(inv_diag[diag != 0] == 1.0 / diag[diag != 0])
    for i in (0, 5, n // 2, n - 1):  # upper[i]: the row's first column above i
        cols = off_idx[off_ptr[i]:off_ptr[i + 1]]
        assert np.all(cols[: upper[i] - off_ptr[i]] < i) and np.all(cols[upper[i] - off_ptr[i]:] > i)
    x, r = np.zeros(n), np.empty(n)
    _presmooth_from_zero(off_ptr, off_idx, off_val, inv_diag, upper, x, b, r)
    x_ref = np.zeros(n)
    pyamg.relaxation.relaxation.gauss_seidel(A, x_ref, b, iterations=1, sweep="forward")
    assert np.linalg.norm(x - x_ref) <= 1e-13 * np.linalg.norm(x_ref)
    assert x[5] == 0.0
    assert np.linalg.norm(r - (b - A @ x)) <= 1e-12 * np.linalg.norm(b)


def test_split_refuses_unsorted_columns():
    from multiphase_mps.multigrid import split_diagonal

    with pytest.raises(ValueError, match="sorted"):
        split_diagonal(np.array([0, 2], np.int64), np.array([0, 0], np.uint32), np.ones(2))
