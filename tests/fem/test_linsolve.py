"""The linear-solver registry: every available solver solves small SPD and nonsymmetric
sparse systems to its tolerance; unknown names and a missing pypardiso fail clearly."""

from __future__ import annotations

import numpy as np
import pytest
import scipy.sparse as sp

from reference.fem.linsolve import (
    DEFAULT_LINEAR_SOLVER,
    LINEAR_SOLVERS,
    LinearSolveError,
    available_linear_solvers,
    get_linear_solver,
    pardiso_available,
    rigid_body_modes,
)

TOLERANCE = {"superlu": 1e-12, "pardiso": 1e-12, "amg": 1e-10}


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
    from reference.fem.mechanics_solver import sparse_lu_solve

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


@pytest.mark.skipif(not pardiso_available(), reason="pypardiso is not installed")
def test_pardiso_factorizes_every_call():
    """A second matrix with the same pattern gets its own factorization (no stale reuse)."""
    solve = get_linear_solver("pardiso")
    K1 = _convection_diffusion_2d(12)
    K2 = K1 + sp.eye(K1.shape[0], format="csr")
    r = np.ones(K1.shape[0])
    for K in (K1, K2, K1):
        assert _relative_residual(K, solve(K, r), r) <= 1e-12
