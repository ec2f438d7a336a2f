"""Linear solvers for the Newton steps: a small registry of ``solve(K, r) -> x``.

    solve = get_linear_solver("superlu")                  # the default
    solve = get_linear_solver("amg", coordinates=X, block_size=3, rtol=1e-10)
    dx = solve(K, -R)

Every solver takes a scipy sparse matrix K (n, n) and a vector r (n,) and returns x (n,)
with K x = r; ``MechanicsSolver.solve(linear_solve=...)`` and :func:`reference.fem.newton.newton`
accept any of them.

Choices (times measured by ``verification/bench_mechanics.py`` on the 3840-hexahedron Q1
cylinder, 13,167 dofs, 0.9 M nonzeros, F-bar tangent with Dirichlet rows, one core):

``"superlu"`` (:data:`DEFAULT_LINEAR_SOLVER`)
    scipy's SuperLU, ``spsolve(K.tocsc(), r, permc_spec="COLAMD")``. Direct, deterministic
    (the same x on every run and machine up to the BLAS), exact to round-off, no tuning,
    always installed. The right choice for 2D / axisymmetric problems and small 3D meshes,
    and whenever reproducibility matters more than speed. Its fill-in grows fast in 3D:
    about 1.7-1.9 s on the cylinder, and memory-bound on finer 3D meshes.
``"pardiso"``
    Intel MKL PARDISO through ``pypardiso`` (optional extra ``growthref[pardiso]``, pulls
    MKL, ~200 MB). Direct, exact to round-off, with a much better fill-reducing ordering
    (METIS) and supernodal kernels: about 0.4-0.6 s on the cylinder, i.e. 3-4x faster than
    SuperLU. The right choice for 3D meshes up to a few 10^5 dofs when it is installed.
    It factorizes every call (a Newton tangent is never the previous one), so timings are
    honest; MKL's threading follows ``MKL_NUM_THREADS`` / ``OMP_NUM_THREADS``.
``"amg"``
    pyamg smoothed aggregation (one V-cycle) as the preconditioner of restarted GMRES, to
    ``||K x - r|| <= rtol ||r||`` (default rtol 1e-10); raises :class:`LinearSolveError`
    naming the iteration count and the residual if it does not get there. Pass the dof
    coordinates and the block size (``coordinates=X (dim, n_nodes)``, ``block_size=dim``,
    interleaved dofs) to aggregate by node with the rigid-body modes as near-null space, or
    ``near_null_space=B (n, k)`` directly. Iterative: memory linear in n, but the nearly
    incompressible fluid makes the tangent hard for AMG (about 45 GMRES iterations to 1e-10
    on the cylinder, ~0.9-1.4 s), so at this size it does not beat a good direct solver; it
    is the choice for meshes too large to factorize (e.g. cylinder level 3, 73,728
    hexahedra, where SuperLU runs out of memory).
"""

from __future__ import annotations

from collections.abc import Callable

import numpy as np
import scipy.sparse as sp
import scipy.sparse.linalg as spla

LinearSolver = Callable[[sp.spmatrix, np.ndarray], np.ndarray]

LINEAR_SOLVERS = ("superlu", "pardiso", "amg")
DEFAULT_LINEAR_SOLVER = "superlu"   # direct, deterministic, always installed


class LinearSolveError(RuntimeError):
    """An iterative solver did not reach its tolerance."""


# -------------------------------------------------------------------- SuperLU

def make_superlu(*, permc_spec: str = "COLAMD") -> LinearSolver:
    """SuperLU with the column ordering ``permc_spec`` (scipy's names)."""

    def solve(K, r: np.ndarray) -> np.ndarray:
        return spla.spsolve(sp.csc_matrix(K), r, permc_spec=permc_spec)

    solve.__doc__ = f"K x = r by SuperLU (permc_spec={permc_spec!r})."
    return solve


superlu_solve = make_superlu()


# -------------------------------------------------------------------- PARDISO

def pardiso_available() -> bool:
    """Whether the optional ``pypardiso`` (``growthref[pardiso]``) is importable."""
    try:
        import pypardiso  # noqa: F401
    except ImportError:
        return False
    return True


def make_pardiso() -> LinearSolver:
    """MKL PARDISO via pypardiso; ImportError naming the extra if it is not installed."""
    try:
        import pypardiso
        from pypardiso.scipy_aliases import pypardiso_solver
    except ImportError as exc:
        raise ImportError("linear solver 'pardiso' needs the optional dependency pypardiso: "
                          "pip install 'growthref[pardiso]'") from exc

    def solve(K, r: np.ndarray) -> np.ndarray:
        # pypardiso reuses the factorization of an identical matrix; a Newton tangent is
        # never the previous one, so drop it and always factorize (no stale state)
        pypardiso_solver.remove_stored_factorization()
        x = pypardiso.spsolve(sp.csr_matrix(K, dtype=float), np.asarray(r, dtype=float))
        return np.asarray(x).reshape(np.shape(r))

    solve.__doc__ = "K x = r by MKL PARDISO (pypardiso), factorized every call."
    return solve


# -------------------------------------------------------------------- AMG

def rigid_body_modes(coordinates: np.ndarray) -> np.ndarray:
    """Translations and rotations at nodes ``coordinates`` (dim, n), interleaved dofs.

    Returns (dim * n, 3) in 2D or (dim * n, 6) in 3D; the rotations are scaled by the
    extent of the node cloud so every column has entries of order one.
    """
    X = np.asarray(coordinates, dtype=float)
    dim, n = X.shape
    if dim not in (2, 3):
        raise ValueError(f"coordinates must be (2, n) or (3, n), got {X.shape}")
    Xc = X - X.mean(axis=1, keepdims=True)
    scale = float(np.max(np.abs(Xc))) or 1.0
    x = Xc / scale
    modes = [np.eye(dim)[i] * np.ones((n, 1)) for i in range(dim)]    # translations
    pairs = [(0, 1)] if dim == 2 else [(0, 1), (1, 2), (2, 0)]
    for i, j in pairs:                                                 # rotation in (i, j)
        m = np.zeros((n, dim))
        m[:, i], m[:, j] = -x[j], x[i]
        modes.append(m)
    return np.stack([m.ravel() for m in modes], axis=1)


def make_amg(*, rtol: float = 1e-10, maxiter: int = 400, restart: int = 50,
             coordinates: np.ndarray | None = None, block_size: int = 1,
             near_null_space: np.ndarray | None = None, symmetry: str = "nonsymmetric",
             max_coarse: int = 500) -> LinearSolver:
    """Smoothed-aggregation AMG preconditioned GMRES to ``||K x - r|| <= rtol ||r||``.

    Parameters
    ----------
    rtol : relative tolerance on the true residual.
    maxiter : total GMRES iterations allowed (inner iterations, over all restarts).
    restart : GMRES restart length.
    coordinates : (dim, n_nodes) dof locations, dofs interleaved (dof = dim * node + i):
        the rigid-body modes become the near-null space (needs ``block_size = dim``).
    block_size : dofs per node; > 1 aggregates nodes (K as BSR with blocks of this size).
    near_null_space : (n, k) candidate vectors, instead of ``coordinates``.
    symmetry : pyamg's ``"nonsymmetric"`` (general, the default) or ``"hermitian"``.
    max_coarse : size of the coarsest (directly solved) level.
    """
    if not 0.0 < rtol < 1.0:
        raise ValueError(f"rtol must be in (0, 1), got {rtol!r}")
    if coordinates is not None and near_null_space is not None:
        raise ValueError("give coordinates or near_null_space, not both")
    if coordinates is not None:
        if np.shape(coordinates)[0] != block_size:
            raise ValueError(f"coordinates of dimension {np.shape(coordinates)[0]} need "
                             f"block_size={np.shape(coordinates)[0]}, got {block_size}")
        near_null_space = rigid_body_modes(coordinates)
    import pyamg

    def solve(K, r: np.ndarray) -> np.ndarray:
        r = np.asarray(r, dtype=float)
        r_norm = float(np.linalg.norm(r))
        if r_norm == 0.0:
            return np.zeros_like(r)
        A = sp.csr_matrix(K, dtype=float)
        A_amg = A.tobsr(blocksize=(block_size, block_size)) if block_size > 1 else A
        ml = pyamg.smoothed_aggregation_solver(A_amg, B=near_null_space, symmetry=symmetry,
                                               max_coarse=max_coarse)
        residuals: list[float] = []
        x, _ = spla.gmres(A, r, M=ml.aspreconditioner(), rtol=rtol, atol=0.0,
                          restart=restart, maxiter=max(1, -(-maxiter // restart)),
                          callback=residuals.append, callback_type="pr_norm")
        rel = float(np.linalg.norm(A @ x - r)) / r_norm
        if not rel <= rtol:
            raise LinearSolveError(f"amg-gmres did not converge: relative residual {rel:.3e}"
                                   f" > rtol {rtol:.1e} after {len(residuals)} iterations")
        solve.iterations = len(residuals)
        return x

    solve.iterations = 0
    solve.__doc__ = f"K x = r by SA-AMG preconditioned GMRES to rtol {rtol:g}."
    return solve


# -------------------------------------------------------------------- registry

_FACTORIES: dict[str, Callable[..., LinearSolver]] = {
    "superlu": make_superlu,
    "pardiso": make_pardiso,
    "amg": make_amg,
}


def available_linear_solvers() -> tuple[str, ...]:
    """The names in :data:`LINEAR_SOLVERS` usable here (pardiso only if installed)."""
    return tuple(n for n in LINEAR_SOLVERS if n != "pardiso" or pardiso_available())


def get_linear_solver(name: str = DEFAULT_LINEAR_SOLVER, **options) -> LinearSolver:
    """The solver ``name`` (one of :data:`LINEAR_SOLVERS`) configured with ``options``.

    Raises
    ------
    ValueError : unknown name (the message lists the choices).
    ImportError : ``"pardiso"`` without pypardiso (the message names ``growthref[pardiso]``).
    TypeError : an option the solver does not take.
    """
    if name not in _FACTORIES:
        raise ValueError(f"unknown linear solver {name!r}; choose one of {LINEAR_SOLVERS}")
    return _FACTORIES[name](**options)
