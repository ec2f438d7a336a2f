"""The linear-solver registry: every available solver solves small SPD and nonsymmetric
sparse systems, and mechanics tangents with Dirichlet rows, to its tolerance; the exact
rewrites (elimination of the known rows, the symmetry test) keep the solution; PARDISO
reuses its analysis only for an unchanged pattern and picks Cholesky, LDL^T or LU; unknown
names and a missing pypardiso fail clearly."""

from __future__ import annotations

import numpy as np
import pytest
import scipy.sparse as sp

from reference.fem.linsolve import (
    DEFAULT_LINEAR_SOLVER,
    LINEAR_SOLVERS,
    LinearSolveError,
    available_linear_solvers,
    eliminate_known_rows,
    get_linear_solver,
    is_symmetric,
    known_rows,
    pardiso_available,
    rigid_body_modes,
    upper_triangle,
)

TOLERANCE = {"superlu": 1e-12, "banded": 1e-12, "pardiso": 1e-12, "amg": 1e-10}


def _laplacian_2d(n: int) -> sp.csr_matrix:
    """The 5-point Laplacian on an n x n grid (SPD), n^2 unknowns."""
    T = sp.diags([-1.0, 2.0, -1.0], [-1, 0, 1], shape=(n, n))
    return (sp.kron(sp.eye(n), T) + sp.kron(T, sp.eye(n))).tocsr()


def _convection_diffusion_2d(n: int) -> sp.csr_matrix:
    """Upwinded convection-diffusion on an n x n grid (nonsymmetric, M-matrix)."""
    T = sp.diags([-1.0, 2.0, -1.0], [-1, 0, 1], shape=(n, n))
    C = sp.diags([-1.0, 1.0], [-1, 0], shape=(n, n))            # upwind d/dx, Peclet ~ 1
    return (sp.kron(sp.eye(n), T + 0.5 * C) + sp.kron(T, sp.eye(n))).tocsr()


def _relative_residual(K, x, r) -> float:
    return float(np.linalg.norm(K @ x - r) / np.linalg.norm(r))


def _with_dirichlet_rows(K: sp.csr_matrix, rows: np.ndarray, k_D: float = 3.0) -> sp.csr_matrix:
    """K with ``rows`` replaced by k_D times the identity (as MechanicsSolver.jacobian)."""
    mask = np.ones(K.shape[0])
    mask[rows] = 0.0
    D = sp.csr_matrix((np.full(rows.size, k_D), (rows, rows)), shape=K.shape)
    return (sp.diags(mask) @ K + D).tocsr()


def _mechanics(fluid: str = "upper", n: int = 2):
    """A small 3D F-bar mechanics solver (box, Dirichlet on three faces) and a state."""
    from reference.mechanics.solver import Dirichlet, MechanicsProblem, MechanicsSolver
    from reference.fem.spaces import box_mesh
    from reference.mechanics import TissueModel, WLCCollagen

    bcs = [Dirichlet(lambda x: np.isclose(x[2], 0.0), 2, 0.0),
           Dirichlet(lambda x: np.isclose(x[2], 1.0), 2, 0.1),
           Dirichlet(lambda x: np.isclose(x[0], 0.0), 0, 0.0),
           Dirichlet(lambda x: np.isclose(x[1], 0.0), 1, 0.0)]
    s = MechanicsSolver(MechanicsProblem(
        mesh=box_mesh(n), geometry="3d", order=1,
        model=TissueModel(WLCCollagen(), fluid=fluid),
        fields={"rho0_c": 500.0, "rho0_c_ini": 480.0, "rho0_f": 500.0, "rho0_f_sat": 500.0},
        dirichlet=bcs))
    X = s.doflocs
    u = np.stack([-0.03 * X[0], -0.03 * X[1] + 0.01 * np.sin(3 * X[2]), 0.1 * X[2]], axis=1)
    return s, u.ravel()


@pytest.mark.parametrize("name", available_linear_solvers())
@pytest.mark.parametrize("system", [_laplacian_2d, _convection_diffusion_2d])
def test_available_solver_reaches_its_tolerance(name, system):
    K = system(24)
    assert system is _laplacian_2d or abs(K - K.T).max() > 0.1      # really nonsymmetric
    r = np.random.default_rng(7).standard_normal(K.shape[0])
    x = get_linear_solver(name)(K, r)
    assert x.shape == r.shape
    assert _relative_residual(K, x, r) <= TOLERANCE[name]


def test_amg_with_rigid_body_modes_on_a_vector_problem():
    """Block size 2 and the rigid-body modes of the node coordinates (a 2D vector problem:
    two decoupled Laplacians on interleaved dofs)."""
    n = 16
    K = sp.kron(_laplacian_2d(n), sp.eye(2)).tocsr()
    g = np.linspace(0.0, 1.0, n)
    X = np.stack(np.meshgrid(g, g, indexing="ij")).reshape(2, -1)
    r = np.random.default_rng(3).standard_normal(K.shape[0])
    solve = get_linear_solver("amg", coordinates=X, block_size=2, rtol=1e-11)
    assert _relative_residual(K, solve(K, r), r) <= 1e-11
    assert solve.iterations > 0


def test_rigid_body_modes_span_the_kernel_of_linear_elasticity_strain():
    """Translations and infinitesimal rotations have zero symmetric gradient."""
    X = np.random.default_rng(1).standard_normal((3, 20))
    B = rigid_body_modes(X)
    assert B.shape == (60, 6)
    assert np.linalg.matrix_rank(B) == 6
    for k in range(6):
        U = B[:, k].reshape(20, 3)        # an affine field U = c + W X: recover W by fit
        A = np.hstack([np.ones((20, 1)), X.T])
        W = np.linalg.lstsq(A, U, rcond=None)[0][1:].T
        assert np.allclose(W + W.T, 0.0, atol=1e-12)


def test_amg_raises_naming_iterations_and_residual():
    K = _convection_diffusion_2d(24)
    r = np.ones(K.shape[0])
    solve = get_linear_solver("amg", rtol=1e-14, maxiter=2, restart=2)
    with pytest.raises(LinearSolveError, match=r"relative residual .* after \d+ iterations"):
        solve(K, r)


def test_amg_zero_right_hand_side():
    K = _laplacian_2d(8)
    assert np.all(get_linear_solver("amg")(K, np.zeros(64)) == 0.0)


def test_unknown_name_raises_value_error_naming_the_choices():
    with pytest.raises(ValueError) as info:
        get_linear_solver("umfpack")
    for name in LINEAR_SOLVERS:
        assert name in str(info.value)


def test_default_is_superlu_and_the_old_alias_still_imports():
    from reference.mechanics.solver import sparse_lu_solve

    assert DEFAULT_LINEAR_SOLVER == "superlu"
    K = _convection_diffusion_2d(10)
    r = np.arange(100.0)
    assert np.allclose(sparse_lu_solve(K, r), get_linear_solver()(K, r), rtol=0, atol=1e-12)


def test_unknown_option_raises_type_error():
    with pytest.raises(TypeError):
        get_linear_solver("superlu", rtol=1e-3)


def test_pardiso_missing_names_the_optional_extra(monkeypatch):
    import builtins

    real_import = builtins.__import__

    def no_pypardiso(name, *args, **kwargs):
        if name.startswith("pypardiso"):
            raise ImportError(f"No module named {name!r}")
        return real_import(name, *args, **kwargs)

    monkeypatch.setattr(builtins, "__import__", no_pypardiso)
    with pytest.raises(ImportError, match=r"growthref\[pardiso\]"):
        get_linear_solver("pardiso")


# ------------------------------------------------------------------ exact rewrites

def test_known_rows_are_the_rows_with_only_a_diagonal():
    K = _laplacian_2d(6)
    rows = np.array([0, 5, 17, 35])
    Kd = _with_dirichlet_rows(K, rows)
    assert np.array_equal(np.flatnonzero(known_rows(Kd)), rows)
    C = Kd.tocoo()                                # a stored zero does not make it unknown
    Kd_zeros = sp.coo_matrix((np.r_[C.data, 0.0], (np.r_[C.row, rows[0]], np.r_[C.col, 1])),
                             shape=Kd.shape).tocsr()
    assert Kd_zeros.nnz == Kd.nnz + 1
    assert np.array_equal(np.flatnonzero(known_rows(Kd_zeros)), rows)
    assert not known_rows(K).any()


def test_elimination_keeps_the_solution_and_restores_symmetry():
    K = _laplacian_2d(8)
    rows = np.array([0, 7, 20, 63])
    Kd = _with_dirichlet_rows(K, rows)
    assert not is_symmetric(Kd)                   # Dirichlet rows break the symmetry
    r = np.random.default_rng(5).standard_normal(K.shape[0])
    A, b = eliminate_known_rows(Kd, r)
    assert is_symmetric(A)
    assert np.array_equal(np.flatnonzero(known_rows(A)), rows)
    assert A[rows].nnz == rows.size and A[:, rows].nnz == rows.size   # rows and columns gone
    x = np.linalg.solve(Kd.toarray(), r)
    assert np.allclose(np.linalg.solve(A.toarray(), b), x, rtol=0, atol=1e-12)
    A0, b0 = eliminate_known_rows(K, r)           # nothing known: unchanged
    assert A0 is K or (A0 != K).nnz == 0
    assert np.array_equal(b0, r)


def test_symmetry_test_tolerates_round_off_only():
    K = _laplacian_2d(6).astype(float)
    P = K.copy()
    P.data = P.data * (1.0 + 1e-15 * np.random.default_rng(2).standard_normal(P.nnz))
    assert is_symmetric(P)
    Q = K.copy().tolil()
    Q[0, 1] += 1e-6
    assert not is_symmetric(Q.tocsr())
    assert not is_symmetric(_convection_diffusion_2d(6))


def test_upper_triangle_keeps_the_diagonal_or_refuses():
    K = _laplacian_2d(5)
    U = upper_triangle(K)
    assert np.allclose((U + sp.triu(U, 1).T).toarray(), K.toarray())
    K0 = K.tolil()
    K0.setdiag(0.0)
    K0 = K0.tocsr()
    K0.eliminate_zeros()
    assert upper_triangle(K0) is None             # PARDISO's symmetric storage needs it


@pytest.mark.parametrize("name", available_linear_solvers())
@pytest.mark.parametrize("system", [_laplacian_2d, _convection_diffusion_2d])
def test_solver_with_dirichlet_rows_with_and_without_elimination(name, system):
    K = _with_dirichlet_rows(system(16), np.arange(0, 256, 17))
    r = np.random.default_rng(9).standard_normal(K.shape[0])
    x = np.linalg.solve(K.toarray(), r)
    for eliminate in (True, False):
        y = get_linear_solver(name, eliminate=eliminate)(K, r)
        assert _relative_residual(K, y, r) <= TOLERANCE[name]
        assert np.allclose(y, x, rtol=0, atol=1e-6 * np.abs(x).max())


# ------------------------------------------------------------------ mechanics tangents

@pytest.mark.parametrize("fluid,symmetric", [("upper", True), ("lower", False)])
def test_fbar_tangent_is_symmetric_after_elimination_only_when_variational(fluid, symmetric):
    """The upper bound has an energy (F-bar keeps the tangent symmetric); the lower bound
    (equalpr) has none: the automatic choice of Cholesky / CG must follow."""
    s, u = _mechanics(fluid)
    K, R = s.jacobian(u), s.residual(u)
    assert not is_symmetric(K)                    # the Dirichlet rows
    A, _ = eliminate_known_rows(K, -R)
    assert is_symmetric(A) == symmetric


@pytest.mark.parametrize("fluid", ["upper", "lower"])
@pytest.mark.parametrize("name", available_linear_solvers())
def test_every_solver_gives_the_newton_step_of_a_mechanics_tangent(name, fluid):
    s, u = _mechanics(fluid)
    K, R = s.jacobian(u), s.residual(u)
    dx = np.linalg.solve(K.toarray(), -R)
    options = {"coordinates": s.doflocs, "block_size": 3} if name == "amg" else {}
    solve = get_linear_solver(name, **options)
    y = solve(K, -R)
    assert _relative_residual(K, y, -R) <= TOLERANCE[name]
    assert np.allclose(y, dx, rtol=0, atol=1e-7 * np.abs(dx).max())
    assert np.array_equal(y[s.dirichlet_dofs], dx[s.dirichlet_dofs]) or name == "amg"
    if name == "amg":
        assert solve.krylov == ("cg" if fluid == "upper" else "gmres")


# ------------------------------------------------------------------ PARDISO and AMG state

@pytest.mark.skipif(not pardiso_available(), reason="pypardiso is not installed")
def test_pardiso_matrix_type_follows_the_matrix():
    solve = get_linear_solver("pardiso")
    n = 12
    K = _with_dirichlet_rows(_laplacian_2d(n), np.arange(n))
    r = np.ones(K.shape[0])
    assert _relative_residual(K, solve(K, r), r) <= 1e-12
    assert solve.matrix_type == 2 and solve.inertia == (K.shape[0], 0)      # Cholesky
    shifted = (K - 1.5 * sp.eye(K.shape[0])).tocsr()                        # indefinite
    assert _relative_residual(shifted, solve(shifted, r), r) <= 1e-12
    assert solve.matrix_type == -2 and solve.inertia[1] > 0                 # LDL^T
    C = _convection_diffusion_2d(n)
    assert _relative_residual(C, solve(C, r), r) <= 1e-12
    assert solve.matrix_type == 11 and solve.inertia is None                # LU
    solve.free()


@pytest.mark.skipif(not pardiso_available(), reason="pypardiso is not installed")
@pytest.mark.parametrize("matrix", [_laplacian_2d, _convection_diffusion_2d],
                         ids=["symmetric", "nonsymmetric"])
def test_pardiso_reuses_the_analysis_only_for_an_unchanged_pattern(matrix):
    """A second matrix with the same pattern gets its own factorization (no stale reuse)
    on the kept analysis, for Cholesky and LU; a new pattern is analysed anew; with reuse
    off, every call."""
    solve = get_linear_solver("pardiso")
    K1 = matrix(12)
    K2 = (K1 + sp.eye(K1.shape[0], format="csr")).tocsr()
    r = np.ones(K1.shape[0])
    for K in (K1, K2, K1):
        assert _relative_residual(K, solve(K, r), r) <= 1e-12
    assert (solve.analyses, solve.factorizations) == (1, 3)
    K3 = _laplacian_2d(13)
    r3 = np.ones(K3.shape[0])
    assert _relative_residual(K3, solve(K3, r3), r3) <= 1e-12
    assert solve.analyses == 2
    fresh = get_linear_solver("pardiso", reuse_analysis=False)
    for K in (K1, K2):
        assert _relative_residual(K, fresh(K, r), r) <= 1e-12
    assert fresh.analyses == 2


def _zero_diagonal_saddle(n: int) -> sp.csr_matrix:
    """[[0, C], [C^T, 0]], C the convection-diffusion matrix: every diagonal entry is zero,
    so an LU without PARDISO's weighted matching (iparm(13)) perturbs its pivots (as the
    coupled transport block's bath rows, whose diagonal is zero)."""
    C = _convection_diffusion_2d(n)
    Z = sp.csr_matrix(C.shape)
    return sp.bmat([[Z, C], [C.T, Z]]).tocsr()


@pytest.mark.skipif(not pardiso_available(), reason="pypardiso is not installed")
def test_pardiso_lu_after_a_cholesky_keeps_the_weighted_matching():
    """One PardisoSolver, a Cholesky and then an LU of a zero-diagonal matrix: the LU is
    accurate (row-scaled residual at round-off). PARDISO writes the controls it used into
    iparm, so before the fix the LU ran with the Cholesky's (no scaling, no matching).
    Negative control: that old sequence on PyPardisoSolver itself perturbs pivots and
    leaves a residual of order 1e-4."""
    from pypardiso import PyPardisoSolver

    from reference.fem.linsolve import _equilibrate, _prepare, _row_scaled_residual

    solve = get_linear_solver("pardiso")
    L = _laplacian_2d(20)
    solve(L, np.ones(L.shape[0]))
    assert solve.matrix_type == 2
    Zs = _zero_diagonal_saddle(20)
    b = np.random.default_rng(0).standard_normal(Zs.shape[0])
    x = solve(Zs, b)
    assert solve.matrix_type == 11 and solve.relative_residual <= 1e-12
    assert np.linalg.norm(Zs @ x - b) <= 1e-12 * np.linalg.norm(b)
    old = PyPardisoSolver(mtype=2)
    old.set_phase(13)
    old._call_pardiso(upper_triangle(L), np.ones((L.shape[0], 1)))
    old.free_memory(everything=True)
    old.set_matrix_type(11)
    old.set_phase(13)
    A, bb, _, _ = _prepare(Zs, b, True, False)
    M, dr, dc = _equilibrate(A)
    y = dc * old._call_pardiso(M, np.asfortranarray((dr * bb).reshape(-1, 1))).ravel()
    assert old.get_iparm(14) > 0 and _row_scaled_residual(A, y, bb) > 1e-8
    old.free_memory(everything=True)


@pytest.mark.parametrize("backend", ["superlu"] + (["pardiso"] if pardiso_available()
                                                   else []))
@pytest.mark.parametrize("symmetric", [True, False], ids=["symmetric", "nonsymmetric"])
def test_kept_factorization_solves_until_refactorized(backend, symmetric):
    """``Factorization``: solves a vector and a block of columns to round-off; a second
    matrix of the same pattern is factorized on the kept analysis (PARDISO: one analysis).
    Negative control: before ``factorize`` is called again, its solve is the old
    matrix's (a kept factorization is exactly as stale as its matrix)."""
    from reference.fem.linsolve import Factorization

    K1 = _laplacian_2d(12) if symmetric else _convection_diffusion_2d(12)
    K2 = (K1 + 0.5 * sp.eye(K1.shape[0], format="csr")).tocsr()
    n = K1.shape[0]
    B = np.random.default_rng(1).standard_normal((n, 3))
    f = Factorization(symmetric=symmetric, backend=backend).factorize(K1)
    assert _relative_residual(K1, f.solve(B[:, 0]), B[:, 0]) <= 1e-12
    X = f.solve(B)
    assert X.shape == (n, 3) and np.linalg.norm(K1 @ X - B) <= 1e-12 * np.linalg.norm(B)
    assert _relative_residual(K2, f.solve(B[:, 1]), B[:, 1]) > 1e-3        # stale
    f.factorize(K2)
    assert _relative_residual(K2, f.solve(B[:, 1]), B[:, 1]) <= 1e-12
    assert f.factorizations == 2
    if backend == "pardiso":
        assert f.analyses == 1 and f.matrix_type == (2 if symmetric else 11)
        f.free()


@pytest.mark.skipif(not pardiso_available(), reason="pypardiso is not installed")
def test_kept_factorization_switches_to_ldlt_when_indefinite():
    from reference.fem.linsolve import Factorization

    K = _laplacian_2d(12)
    shifted = (K - 1.5 * sp.eye(K.shape[0])).tocsr()
    r = np.ones(K.shape[0])
    f = Factorization(symmetric=True).factorize(K)
    assert f.matrix_type == 2
    f.factorize(shifted)
    assert f.matrix_type == -2 and _relative_residual(shifted, f.solve(r), r) <= 1e-12
    f.free()


def test_amg_reuses_the_aggregation_for_an_unchanged_pattern():
    n = 16
    K = sp.kron(_laplacian_2d(n), sp.eye(2)).tocsr()
    g = np.linspace(0.0, 1.0, n)
    X = np.stack(np.meshgrid(g, g, indexing="ij")).reshape(2, -1)
    r = np.random.default_rng(4).standard_normal(K.shape[0])
    solve = get_linear_solver("amg", coordinates=X, block_size=2, reuse_hierarchy=True,
                              max_coarse=20)
    for scale in (1.0, 1.5):
        Ks = (K * scale).tocsr()
        assert _relative_residual(Ks, solve(Ks, r), r) <= 1e-10
    assert solve.setups == 1 and solve.krylov == "cg"


def test_equilibrated_superlu_solves_a_badly_scaled_block_system():
    """Rows in units 1e12 apart (as the coupled problem's blocks): equilibrated SuperLU
    returns the same solution as the plain one where the plain one is accurate, and its
    scaled residual is at round-off."""
    rng = np.random.default_rng(3)
    n = 40
    A = sp.random(n, n, density=0.2, random_state=rng, format="csr") + 10 * sp.eye(n)
    D = sp.diags(np.where(np.arange(n) < n // 2, 1e12, 1.0))
    K = (D @ A).tocsr()
    r = D @ rng.standard_normal(n)
    x = get_linear_solver("superlu", equilibrate=True)(K, r)
    y = get_linear_solver("superlu")(K, r)
    rhs = np.linalg.solve(D.toarray(), r)                      # A x = D^-1 r, O(1)
    assert np.abs(A @ x - rhs).max() < 1e-12 * np.abs(rhs).max()
    assert np.allclose(x, y, rtol=1e-10, atol=0)


# ------------------------------------------------------------------ banded LU


def test_banded_matches_superlu_on_a_badly_scaled_block_system():
    """Rows 1e12 apart: the banded solve (equilibrated) gives the solution, its scaled
    residual at round-off, the same x as equilibrated SuperLU to 1e-10."""
    rng = np.random.default_rng(3)
    n = 60
    A = (sp.random(n, n, density=0.05, random_state=rng, format="csr") + 10 * sp.eye(n)
         + sp.diags([1.0, 1.0], [-1, 1], shape=(n, n)))
    D = sp.diags(np.where(np.arange(n) < n // 2, 1e12, 1.0))
    K = (D @ A).tocsr()
    r = D @ rng.standard_normal(n)
    solve = get_linear_solver("banded")
    x = solve(K, r)
    y = get_linear_solver("superlu", equilibrate=True)(K, r)
    assert solve.relative_residual < 1e-14
    assert np.allclose(x, y, rtol=1e-10, atol=0)


def test_banded_orders_once_per_pattern_and_reports_the_bandwidth():
    """RCM turns the 2D Laplacian's natural bandwidth n into n (it is optimal there); a
    random permutation of it (bandwidth ~ n^2) is ordered back to a band of O(n); the
    ordering is reused while the pattern is unchanged."""
    n = 20
    K = _laplacian_2d(n)
    rng = np.random.default_rng(1)
    P = sp.eye(n * n, format="csr")[rng.permutation(n * n)]
    Kp = (P @ K @ P.T).tocsr()
    r = rng.standard_normal(n * n)
    solve = get_linear_solver("banded")
    for scale in (1.0, 2.0):
        assert _relative_residual(Kp, solve(scale * Kp, scale * r), r) <= 1e-12
    assert solve.orderings == 1 and max(solve.bandwidth) <= 2 * n
    solve(K, r)
    assert solve.orderings == 2


def test_banded_refuses_a_band_too_wide_naming_it():
    K = _laplacian_2d(30)
    r = np.ones(K.shape[0])
    with pytest.raises(LinearSolveError, match=r"bandwidth \(lower 30, upper 30\).*superlu"):
        get_linear_solver("banded", max_bytes=10_000)(K, r)


def test_banded_accuracy_check_is_not_vacuous(monkeypatch):
    """Control: a band solve that returns a wrong x is reported, not returned."""
    import scipy.linalg as sla

    real = sla.solve_banded
    monkeypatch.setattr(sla, "solve_banded", lambda *a, **k: 1.01 * real(*a, **k))
    K = _convection_diffusion_2d(10)
    with pytest.raises(LinearSolveError, match="lost accuracy"):
        get_linear_solver("banded")(K, np.ones(K.shape[0]))
