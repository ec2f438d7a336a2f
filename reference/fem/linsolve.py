"""Linear solvers for the Newton steps: a small registry of ``solve(K, r) -> x``.

    solve = get_linear_solver("superlu")                  # the default
    solve = get_linear_solver("pardiso")                  # the fast one, if installed
    solve = get_linear_solver("amg", coordinates=X, block_size=3, rtol=1e-10)
    dx = solve(K, -R)

Every solver takes a scipy sparse matrix K (n, n) and a vector r (n,) and returns x (n,)
with K x = r; ``MechanicsSolver.solve(linear_solve=...)`` and :func:`reference.fem.newton.newton`
accept any of them.

Two exact rewrites of K x = r come first (``eliminate=True``, the default of every solver):

- known rows: a row whose only nonzero is its diagonal (a Dirichlet row k_D u_i = r_i, as
  ``MechanicsSolver.jacobian`` writes them) fixes x_i = r_i / K_ii; its column is moved to
  the right-hand side (:func:`eliminate_known_rows`). The solution is the same; the matrix
  left is the free-free block (plus the diagonal of the known rows), which for a
  hyperelastic (variational) tangent such as the F-bar one is symmetric.
- symmetry (``symmetric="auto"``): if that matrix is symmetric to ``rtol = 1e-12`` of its
  largest entry (:func:`is_symmetric`, one transpose), PARDISO factorizes its upper
  triangle by Cholesky (or LDL^T if it is indefinite) and AMG uses conjugate gradients,
  instead of a nonsymmetric LU / GMRES. Nonsymmetric matrices (the lower-bound fluid, the
  coupled problems) take the general path unchanged.

Choices (times measured by ``verification/bench_mechanics.py`` on the 3840-hexahedron Q1
cylinder, 13,167 dofs, 0.9 M nonzeros, F-bar tangent with Dirichlet rows, one core; the
machine is noisy, +-20 %):

``"superlu"`` (:data:`DEFAULT_LINEAR_SOLVER`)
    scipy's SuperLU, ``spsolve(A.tocsc(), b, permc_spec="COLAMD")`` on the eliminated
    system. Direct, deterministic (the same x on every run and machine up to the BLAS), exact
    to round-off, no tuning, always installed. The right choice for 2D / axisymmetric problems
    and small 3D meshes, and whenever reproducibility matters more than speed. Its fill-in
    grows fast in 3D: about 1.7-2.4 s on the cylinder (3.3-3.5 s without the elimination).
    COLAMD is the right ordering here: ``MMD_AT_PLUS_A`` on the un-eliminated tangent (its
    Dirichlet rows make the pattern nonsymmetric) took 113 s with 5.5x the fill, and on the
    eliminated one 2.3-3.2 s (less fill, slower factorization).
``"banded"``
    LAPACK's band LU with partial pivoting (``gbsv``) after a reverse Cuthill-McKee
    ordering, rows and columns equilibrated (:class:`BandedSolver`). Direct,
    deterministic, always installed; for 2D and axisymmetric meshes, whose band after RCM
    is a few node rows (the swelling scene: about 0.7x SuperLU's time per solve). It
    refuses bands whose storage exceeds ``max_bytes`` (3D meshes) with an error that names
    the bandwidth.
``"pardiso"``
    Intel MKL PARDISO through ``pypardiso`` (optional extra ``growthref[pardiso]``, pulls
    MKL, ~200 MB). Direct, exact to round-off (the relative residual is checked), with a
    nested-dissection (METIS) ordering and supernodal kernels. On a symmetric eliminated
    matrix it factorizes the upper triangle: Cholesky first, LDL^T with Bunch-Kaufman
    pivoting from the first matrix that is not positive definite on (``spd="auto"``; the
    inertia is kept in ``solve.inertia``). The symbolic analysis (ordering, elimination
    tree) is kept and reused while the pattern does not change, which over a Newton solve
    it does not (``reuse_analysis=True``); every call factorizes its own matrix (never a
    stale factorization). About 0.08-0.12 s per solve on the cylinder with the analysis
    reused, 0.16-0.2 s with a new analysis; 0.4 s as a nonsymmetric LU of the whole matrix
    (the original path, ``eliminate=False, symmetric=False, reuse_analysis=False``). The
    right choice for 3D meshes up to a few 10^5 dofs when it is installed. MKL's threading
    follows ``MKL_NUM_THREADS`` / ``OMP_NUM_THREADS``. The solver holds MKL memory for its
    factors until it is garbage collected or ``solve.free()`` is called. Every new
    analysis starts from PARDISO's defaults for its matrix type: PARDISO writes the
    controls it used back into ``iparm``, and an LU that inherited a Cholesky's (no
    weighted matching) perturbed the pivots of the coupled transport block's zero-diagonal
    bath rows (row-scaled residual 3.7e-7 on the 3D constriction; 2e-16 with the defaults).
``"amg"``
    pyamg smoothed aggregation (one V-cycle) as the preconditioner of conjugate gradients
    (symmetric eliminated matrix, symmetric Gauss-Seidel smoothing) or restarted GMRES
    (otherwise), to ``||K x - r|| <= rtol ||r||`` (default rtol 1e-10); raises
    :class:`LinearSolveError` naming the iteration count and the residual if it does not
    get there. Pass the dof coordinates and the block size (``coordinates=X (dim, n_nodes)``,
    ``block_size=dim``, interleaved dofs) to aggregate by node with the rigid-body modes as
    near-null space, or ``near_null_space=B (n, k)`` directly. ``reuse_hierarchy=True``
    keeps the aggregates and strength graph of the first matrix and rebuilds only the
    prolongators and coarse matrices for the next ones with the same pattern (it saved
    nothing measurable on the cylinder: the set-up is mostly the prolongator smoothing and
    the Galerkin products). Iterative, memory linear in n, and honest about its limits: with
    the fluid cavitated over most of the body (the benchmark state, axial stretch) it takes
    20-25 CG iterations to 1e-10 (0.5-0.9 s on the cylinder; 40-45 GMRES iterations and
    1.4-2.3 s on the un-eliminated matrix with pyamg's dense coarse solver, the original
    path), but wherever the fluid bears load (J^* <= 1, e.g. u = 0 or axial compression)
    kappa_f = 1 GPa makes the F-bar tangent nearly incompressible: its near-null space is the
    large set of isochoric fields, not the six rigid modes, and CG stagnates (relative
    residual 4e-7 at u = 0 and 4e-3 in compression after 1000 iterations; 100-600 iterations
    at kappa_f = 1e5 Pa, 45-50 with no fluid). It then raises :class:`LinearSolveError`.
    Use it only for cavitated (tensile) states on meshes too large to factorize; a robust
    iterative solver here needs a mixed (u, p) form with a block preconditioner.

:class:`Factorization` keeps one factorization (PARDISO or SuperLU) for many solves without
an accuracy check of its own: the blocks of a preconditioner, as the coupled block solver
``reference.coupling.blocksolve.BlockSolver`` (the registry of the coupled solvers,
``linear_solver="block"``) uses them.
"""

from __future__ import annotations

from collections.abc import Callable

import numpy as np
import scipy.sparse as sp
import scipy.sparse.linalg as spla

LinearSolver = Callable[[sp.spmatrix, np.ndarray], np.ndarray]

LINEAR_SOLVERS = ("superlu", "banded", "pardiso", "amg")
DEFAULT_LINEAR_SOLVER = "superlu"   # direct, deterministic, always installed
SYMMETRY_RTOL = 1e-12               # |K - K^T| <= this * max|K| counts as symmetric


class LinearSolveError(RuntimeError):
    """An iterative solver did not reach its tolerance, or a direct one lost accuracy."""


# -------------------------------------------------------------------- exact rewrites

def _csr(K) -> sp.csr_matrix:
    """K as canonical CSR float64 (sorted indices, no duplicates); no copy if it is one."""
    A = K if sp.issparse(K) and K.format == "csr" else sp.csr_matrix(K)
    if A.dtype != np.float64:
        A = A.astype(np.float64)
    if not A.has_canonical_format:
        A = A.copy()
        A.sum_duplicates()
    return A


def _rows(A: sp.csr_matrix) -> np.ndarray:
    """The row index of every stored entry of a CSR matrix, (nnz,)."""
    return np.repeat(np.arange(A.shape[0]), np.diff(A.indptr))


def known_rows(K) -> np.ndarray:
    """Rows whose only nonzero entry is a nonzero diagonal, as a bool mask (n,).

    Such a row (a Dirichlet row k_D x_i = r_i) fixes x_i = r_i / K_ii on its own.
    """
    A = _csr(K)
    return _known(A, _rows(A))[0]


def _known(A: sp.csr_matrix, rows: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """(known rows (n,), off-diagonal entries (nnz,)) of a canonical CSR matrix."""
    offdiag = A.indices != rows
    has_offdiag = np.bincount(rows[offdiag & (A.data != 0.0)], minlength=A.shape[0]) > 0
    return ~has_offdiag & (A.diagonal() != 0.0), offdiag


def eliminate_known_rows(K, r: np.ndarray) -> tuple[sp.csr_matrix, np.ndarray]:
    """The system (A, b) with the solution of K x = r and the known rows' columns removed.

    x_k = r_k / K_kk for the rows k of :func:`known_rows`; A = K without the entries
    K_ik (i != k) of those columns, b = r - sum_k K_ik x_k. Exact (no approximation): the
    rows k of A x = b still read K_kk x_k = r_k. Returns K (as CSR) and r unchanged when
    no row is known.
    """
    A, b, _mask = _eliminate(K, r)
    return A, b


def _eliminate(K, r) -> tuple[sp.csr_matrix, np.ndarray, np.ndarray]:
    """:func:`eliminate_known_rows` and the mask of the known rows."""
    A = _csr(K)
    r = np.asarray(r, dtype=float)
    rows = _rows(A)
    known, offdiag = _known(A, rows)
    if not known.any():
        return A, r, known
    moved = known[A.indices] & offdiag                 # K_ik x_k -> right-hand side
    x_known = np.zeros(A.shape[0])
    x_known[known] = r[known] / A.diagonal()[known]
    b = r - np.bincount(rows[moved], weights=A.data[moved] * x_known[A.indices[moved]],
                        minlength=A.shape[0])
    keep = ~(moved | (known[rows] & offdiag))          # and the stored zeros of known rows
    indptr = np.zeros_like(A.indptr)
    np.cumsum(np.bincount(rows[keep], minlength=A.shape[0]), out=indptr[1:])
    out = sp.csr_matrix((A.data[keep], A.indices[keep], indptr), shape=A.shape)
    out.has_canonical_format = True
    return out, b, known


def is_symmetric(K, rtol: float = SYMMETRY_RTOL) -> bool:
    """Whether max|K - K^T| <= rtol max|K| (a square sparse matrix)."""
    A = _csr(K)
    if A.shape[0] != A.shape[1]:
        return False
    if A.nnz == 0:
        return True
    At = A.T.tocsr()
    scale = float(np.abs(A.data).max())
    if (np.array_equal(A.indptr, At.indptr) and np.array_equal(A.indices, At.indices)):
        diff = float(np.abs(A.data - At.data).max())
    else:
        D = (A - At).tocsr()
        diff = float(np.abs(D.data).max()) if D.nnz else 0.0
    return diff <= rtol * scale


def upper_triangle(A: sp.csr_matrix) -> sp.csr_matrix | None:
    """The upper triangle (diagonal included) of a canonical CSR matrix, or None if a
    diagonal entry is not stored (PARDISO's symmetric storage needs every one)."""
    rows = _rows(A)
    upper = A.indices >= rows
    on_diag = np.bincount(rows[A.indices == rows], minlength=A.shape[0])
    if not np.all(on_diag == 1):
        return None
    indptr = np.zeros_like(A.indptr)
    np.cumsum(np.bincount(rows[upper], minlength=A.shape[0]), out=indptr[1:])
    U = sp.csr_matrix((A.data[upper], A.indices[upper], indptr), shape=A.shape)
    U.has_canonical_format = True
    return U


def _prepare(K, r, eliminate: bool, symmetric):
    """(A, b, known, symmetric): the eliminated system, its known rows (a bool mask, all
    False without ``eliminate``) and whether to treat it as symmetric."""
    if symmetric not in ("auto", True, False):
        raise ValueError(f"symmetric must be 'auto', True or False, got {symmetric!r}")
    if eliminate:
        A, b, known = _eliminate(K, r)
    else:
        A, b = _csr(K), np.asarray(r, dtype=float)
        known = np.zeros(A.shape[0], dtype=bool)
    sym = is_symmetric(A) if symmetric == "auto" else bool(symmetric)
    return A, b, known, sym


def _set_known(x: np.ndarray, A: sp.csr_matrix, b: np.ndarray, known: np.ndarray) -> None:
    """x_k = b_k / A_kk on the known rows, exactly (the solvers give it to round-off)."""
    if known.any():
        x[known] = b[known] / A.diagonal()[known]


def _relative_residual(A, x, b) -> float:
    nb = float(np.linalg.norm(b))
    return float(np.linalg.norm(A @ x - b)) / nb if nb > 0 else float(np.linalg.norm(A @ x))


def _row_scaled_residual(A, x, b) -> float:
    """||D (A x - b)|| / ||D b||, D = 1 / max_j |A_ij| per row: the backward error of a
    solve whose rows carry different units (the coupled problem's blocks), where the
    plain relative residual is dominated by the largest rows."""
    d = _row_max(A)
    d = np.where(d > 0, 1.0 / np.where(d > 0, d, 1.0), 1.0)
    rb = d * np.asarray(b, float)
    nb = float(np.linalg.norm(rb))
    res = float(np.linalg.norm(d * (A @ x) - rb))
    return res / nb if nb > 0 else res


def _row_max(A: sp.csr_matrix, data: np.ndarray | None = None) -> np.ndarray:
    """max_j |A_ij| per row of a CSR matrix (0 for an empty row); ``data`` replaces
    |A.data| (same pattern)."""
    a = np.abs(A.data) if data is None else data
    nonempty = np.diff(A.indptr) > 0
    out = np.zeros(A.shape[0])
    if a.size:
        out[nonempty] = np.maximum.reduceat(a, A.indptr[:-1][nonempty])
    return out


def _equilibration_scales(A: sp.csr_matrix) -> tuple[np.ndarray, np.ndarray]:
    """(D_r, D_c) of :func:`_equilibrate`: 1 / the row maxima of |A|, then 1 / the column
    maxima of |D_r A| (inf where a row or column is empty)."""
    a = np.abs(A.data)
    with np.errstate(divide="ignore"):
        dr = 1.0 / _row_max(A, a)
        a *= dr[_rows(A)]
        dc = np.zeros(A.shape[1])
        np.maximum.at(dc, A.indices, a)
        return dr, 1.0 / dc


def _equilibrate(A: sp.csr_matrix, *, keep_pattern: bool = False
                 ) -> tuple[sp.csr_matrix, np.ndarray, np.ndarray]:
    """(D_r A D_c, D_r, D_c): rows, then columns, scaled to unit maximum, by scaling the
    data. ``keep_pattern``: A's pattern kept entry for entry, stored zeros too (so that a
    factorization's analysis stays valid across matrices of one pattern); otherwise the
    stored zeros are dropped and the indices sorted. A row of stored zeros (NaN scales:
    the matrix is singular) raises."""
    dr, dc = _equilibration_scales(A)
    with np.errstate(invalid="ignore"):
        data = A.data * dr[_rows(A)] * dc[A.indices]
    if not np.all(np.isfinite(data)):
        raise LinearSolveError("equilibration: a row or column of the matrix has only "
                               "zero entries (the matrix is singular)")
    As = sp.csr_matrix((data, A.indices.copy(), A.indptr.copy()), shape=A.shape)
    if keep_pattern:
        As.has_sorted_indices = A.has_sorted_indices
    else:
        As.eliminate_zeros()
        As.sort_indices()
    return As, dr, dc


# -------------------------------------------------------------------- SuperLU

def make_superlu(*, permc_spec: str = "COLAMD", eliminate: bool = True,
                 equilibrate: bool = False) -> LinearSolver:
    """SuperLU with the column ordering ``permc_spec`` (scipy's names) on the system with
    the known rows eliminated (``eliminate``, module docstring). ``equilibrate``: solve
    D_r A D_c y = D_r b, x = D_c y, D_r scaling every row and then D_c every column to unit
    maximum: for block systems whose rows differ by many decades (the coupled problem's
    u, rho0^f, p rows; a confined column's condition number 4e24 unscaled), where the
    unscaled factorisation leaves a block's residual above its round-off floor."""

    def solve(K, r: np.ndarray) -> np.ndarray:
        A, b, known, _ = _prepare(K, r, eliminate, False)
        if equilibrate:
            As, dr, dc = _equilibrate(A)
            x = dc * np.asarray(spla.spsolve(As.tocsc(), dr * b, permc_spec=permc_spec),
                                dtype=float)
        else:
            x = np.asarray(spla.spsolve(A.tocsc(), b, permc_spec=permc_spec), dtype=float)
        _set_known(x, A, b, known)
        return x.reshape(np.shape(r))

    solve.__doc__ = (f"K x = r by SuperLU (permc_spec={permc_spec!r}, "
                     f"eliminate={eliminate}, equilibrate={equilibrate}).")
    return solve


superlu_solve = make_superlu()


# -------------------------------------------------------------------- banded LU

DIRECT_RTOL = 1e-8   # a direct solve worse than this is an error (never in practice)
BANDED_MAX_BYTES = 2 ** 28    # 256 MiB of LAPACK band storage: wider bands are an error


class BandedSolver:
    """K x = r by LAPACK's banded LU with partial pivoting (``gbsv`` through
    :func:`scipy.linalg.solve_banded`) after a reverse Cuthill-McKee ordering of the
    eliminated system (:func:`scipy.sparse.csgraph.reverse_cuthill_mckee` on the pattern of
    |A| + |A^T|).

    Direct, deterministic, no optional dependency. On the 2D and axisymmetric meshes of the
    scenes the bandwidth after RCM is a few node rows, and the dense BLAS kernels of the band
    factorisation beat SuperLU's sparse ones (the swelling scene's 1625 unknowns, bandwidth
    125, on a quiet machine: gbsv 7.9 ms against SuperLU's 13.7 ms; the whole call, with
    the ordering reused, scaling and the residual check, about 0.7x SuperLU's). In 3D the band
    grows like n^(2/3) and the storage like n^(5/3): beyond ``max_bytes`` of band storage
    the solve raises :class:`LinearSolveError` naming the bandwidth (use ``"superlu"`` or
    ``"pardiso"`` there), never a silent change of method.

    The rows and then the columns are scaled to unit maximum before the factorisation (the
    coupled blocks' rows differ by up to 16 decades: on the swelling scene's Jacobian the
    row-scaled residual is then 1e-16 instead of 4e-8; SuperLU unscaled gives 5e-7). The
    ordering is computed once per sparsity pattern (a Newton solve keeps it) and reused;
    ``orderings`` counts how often it was computed. The relative residual of every solve is
    checked against ``DIRECT_RTOL`` (row-scaled, as the coupled blocks' rows carry
    different units).
    """

    def __init__(self, *, eliminate: bool = True, max_bytes: int = BANDED_MAX_BYTES):
        self.eliminate = bool(eliminate)
        self.max_bytes = int(max_bytes)
        self._pattern: tuple | None = None
        self._order = None
        self.orderings = 0
        self.bandwidth: tuple[int, int] | None = None
        self.relative_residual = float("nan")

    def __repr__(self) -> str:
        return f"BandedSolver(eliminate={self.eliminate}, max_bytes={self.max_bytes})"

    def _ordering(self, A: sp.csr_matrix):
        from scipy.sparse.csgraph import reverse_cuthill_mckee

        key = (A.shape, A.indptr.tobytes(), A.indices.tobytes())
        if key != self._pattern:
            G = (abs(A) + abs(A.T)).tocsr()
            perm = reverse_cuthill_mckee(G, symmetric_mode=True).astype(np.int64)
            inv = np.empty_like(perm)
            inv[perm] = np.arange(perm.size)
            rows = _rows(A)
            d = inv[rows] - inv[A.indices]              # row - column in the new order
            kl, ku = int(max(d.max(), 0)), int(max((-d).max(), 0))
            self._pattern, self._order = key, (perm, inv, kl, ku)
            self.orderings += 1
        return self._order

    def __call__(self, K, r: np.ndarray) -> np.ndarray:
        import scipy.linalg as sla

        A, b, known, _ = _prepare(K, r, self.eliminate, False)
        A.sort_indices()
        n = A.shape[0]
        perm, inv, kl, ku = self._ordering(A)
        empty = np.diff(A.indptr) == 0
        if empty.any():
            raise LinearSolveError(f"banded solve: row {int(np.argmax(empty))} of the matrix "
                                   f"is empty (the matrix is singular)")
        rows = _rows(A)
        dr, dc = _equilibration_scales(A)      # rows, then columns, to unit maximum
        data = A.data * dr[rows] * dc[A.indices]
        self.bandwidth = (kl, ku)
        need = (2 * kl + ku + 1) * n * 8
        if need > self.max_bytes:
            raise LinearSolveError(
                f"banded solve: bandwidth (lower {kl}, upper {ku}) after reverse "
                f"Cuthill-McKee needs {need / 2**20:.0f} MiB of band storage, above max_bytes "
                f"= {self.max_bytes / 2**20:.0f} MiB; use linear solver 'superlu' or "
                f"'pardiso' for this mesh")
        ab = np.zeros((kl + ku + 1, n))
        ab[ku + inv[rows] - inv[A.indices], inv[A.indices]] = data
        y = sla.solve_banded((kl, ku), ab, (dr * np.asarray(b, float))[perm],
                             overwrite_ab=True, overwrite_b=True, check_finite=False)
        x = np.empty(n)
        x[perm] = y
        x *= dc
        _set_known(x, A, b, known)
        self.relative_residual = _row_scaled_residual(A, x, b)
        if not self.relative_residual <= DIRECT_RTOL:
            raise LinearSolveError(f"banded solve lost accuracy: row-scaled relative "
                                   f"residual {self.relative_residual:.3e} > {DIRECT_RTOL:g}")
        return x.reshape(np.shape(r))


def make_banded(*, eliminate: bool = True, max_bytes: int = BANDED_MAX_BYTES) -> LinearSolver:
    """A :class:`BandedSolver` (its own ordering cache: one per problem)."""
    return BandedSolver(eliminate=eliminate, max_bytes=max_bytes)


# -------------------------------------------------------------------- PARDISO

def pardiso_available() -> bool:
    """Whether the optional ``pypardiso`` (``growthref[pardiso]``) is importable."""
    try:
        import pypardiso  # noqa: F401
    except ImportError:
        return False
    return True




class _Pardiso:
    """One PyPardisoSolver whose symbolic analysis is kept while the matrix type and
    pattern stay the same, shared by :class:`PardisoSolver` and :class:`Factorization`:
    ``call`` runs a phase (analysis included when the type or pattern changed), ``spd``
    the Cholesky of a symmetric matrix's upper triangle, switching to LDL^T for good at
    the first matrix that is not positive definite (``switch``), ``free`` releases MKL's
    memory."""

    def __init__(self, who: str):
        try:
            from pypardiso import PyPardisoSolver
        except ImportError as exc:
            raise ImportError(f"{who} needs the optional dependency pypardiso: "
                              f"pip install 'growthref[pardiso]'") from exc
        self.s = PyPardisoSolver()
        self.analysed: tuple | None = None       # (matrix type, indptr, indices)
        self.analyses = 0
        self.indefinite = False

    def call(self, M: sp.csr_matrix, b: np.ndarray, mtype: int, *, phases: tuple[int, int],
             reuse: bool = True, iparm: dict | None = None) -> np.ndarray:
        """PARDISO on M with the right-hand sides b (n, k): phase ``phases[0]`` with a new
        analysis, ``phases[1]`` when the analysis is kept (``reuse`` and the same type and
        pattern). ``iparm``: controls {1-based index: value} set on PARDISO's zeroed
        array before every call; without it a new analysis starts from PARDISO's defaults
        (iparm(1) = 0): PARDISO writes the controls it used back into iparm, so after a
        Cholesky (no scaling, no matching) an LU would run without the weighted matching
        that the coupled transport block's zero diagonal at the bath rows needs (measured:
        739 perturbed pivots and a row-scaled residual 3.7e-7 on the 3D constriction's
        transport block after the displacement block's Cholesky, 2e-16 with the
        defaults)."""
        s, key = self.s, self.analysed
        same = (reuse and key is not None and key[0] == mtype
                and np.array_equal(key[1], M.indptr) and np.array_equal(key[2], M.indices))
        if not same:
            self.free()
            s.iparm[:] = 0
        if iparm is not None:
            s.iparm[:] = 0
            for i, v in iparm.items():
                s.iparm[i - 1] = v
        s.set_matrix_type(mtype)
        s.set_phase(phases[1] if same else phases[0])
        try:
            x = s._call_pardiso(M, b)
        except Exception:
            self.analysed = (mtype, None, None)     # release what the failed call holds
            self.free()
            raise
        if not same:
            self.analysed = (mtype, M.indptr.copy(), M.indices.copy())
            self.analyses += 1
        return x

    def spd(self, U: sp.csr_matrix, b: np.ndarray, *, switch: bool, iparm=None,
            **kw) -> tuple[np.ndarray, int]:
        """``call`` on the upper triangle U by Cholesky (type 2), or LDL^T (type -2) once
        ``indefinite``; ``switch``: a Cholesky that meets a zero or negative pivot (error
        -4: not positive definite) makes the solver indefinite and is redone by LDL^T.
        ``iparm``: a function of the matrix type. Returns (x, matrix type)."""
        from pypardiso.pardiso_wrapper import PyPardisoError

        if not self.indefinite:
            try:
                return self.call(U, b, 2, iparm=iparm and iparm(2), **kw), 2
            except PyPardisoError as exc:
                if not (switch and getattr(exc, "value", None) == -4):
                    raise
                self.indefinite = True
        return self.call(U, b, -2, iparm=iparm and iparm(-2), **kw), -2

    def free(self) -> None:
        if self.analysed is not None:
            self.s.set_matrix_type(self.analysed[0])
            self.s.free_memory(everything=True)
            self.analysed = None

    def __del__(self):
        try:
            self.free()
        except Exception:  # noqa: BLE001 - interpreter shutdown: nothing to release into
            pass


class PardisoSolver:
    """K x = r by MKL PARDISO (pypardiso) with the analysis reused across calls.

    Parameters
    ----------
    eliminate : eliminate the known (Dirichlet) rows first (module docstring).
    symmetric : ``"auto"`` (check), ``True`` (trust: factorize the upper triangle) or
        ``False`` (nonsymmetric LU, matrix type 11).
    spd : for symmetric matrices, ``"auto"`` (Cholesky, matrix type 2, switching to LDL^T,
        type -2, for good at the first matrix that is not positive definite), ``True``
        (Cholesky only) or ``False`` (LDL^T only).
    reuse_analysis : keep the symbolic analysis while the matrix pattern and type are the
        same (phase 23, factorize and solve); otherwise analyse every call (phase 13).

    Attributes: ``analyses`` and ``factorizations`` (counts), ``matrix_type`` (of the
    last call), ``inertia`` ((positive, negative) eigenvalue counts of the last symmetric
    factorization: (n, 0) after a Cholesky; ``None`` for LU), ``relative_residual`` (last call).
    """

    def __init__(self, *, eliminate: bool = True, symmetric="auto", spd="auto",
                 reuse_analysis: bool = True):
        if symmetric not in ("auto", True, False):
            raise ValueError(f"symmetric must be 'auto', True or False, got {symmetric!r}")
        if spd not in ("auto", True, False):
            raise ValueError(f"spd must be 'auto', True or False, got {spd!r}")
        self._p = _Pardiso("linear solver 'pardiso'")
        self.eliminate, self.symmetric, self.spd = eliminate, symmetric, spd
        self.reuse_analysis = bool(reuse_analysis)
        self._p.indefinite = spd is False
        self.factorizations = 0
        self.matrix_type: int | None = None
        self.inertia: tuple[int, int] | None = None
        self.relative_residual = float("nan")

    @property
    def analyses(self) -> int:
        return self._p.analyses

    def __repr__(self) -> str:
        return (f"PardisoSolver(eliminate={self.eliminate}, symmetric={self.symmetric!r}, "
                f"spd={self.spd!r}, reuse_analysis={self.reuse_analysis})")

    def __call__(self, K, r: np.ndarray) -> np.ndarray:
        A, b, known, sym = _prepare(K, r, self.eliminate, self.symmetric)
        U = upper_triangle(A) if sym else None
        # one call: analysis + factorization + solve, or only the last two
        opts = {"phases": (13, 23), "reuse": self.reuse_analysis}
        rhs = np.asfortranarray(b.reshape(-1, 1))
        if U is None:
            mtype = 11
            if not np.diff(A.indptr).all():       # PARDISO crashes on an empty row
                raise LinearSolveError("pardiso: the matrix has an empty row (singular)")
            # nonsymmetric: factorize the equilibrated matrix (same pattern, so the analysis
            # is kept): the coupled problem's blocks differ by many decades
            M, dr, dc = _equilibrate(A)
            x = dc * self._p.call(M, dr[:, None] * rhs, 11, **opts).ravel()
        else:
            x, mtype = self._p.spd(U, rhs, switch=self.spd == "auto", **opts)
            x = x.ravel()
        self.factorizations += 1
        _set_known(x, A, b, known)
        self.matrix_type = mtype
        self.inertia = {2: (A.shape[0], 0), 11: None}.get(
            mtype, (int(self._p.s.get_iparm(22)), int(self._p.s.get_iparm(23))))
        self.relative_residual = _row_scaled_residual(A, x, b)
        if not self.relative_residual <= DIRECT_RTOL:
            raise LinearSolveError(f"pardiso: row-scaled relative residual "
                                   f"{self.relative_residual:.3e}"
                                   f" > {DIRECT_RTOL:.0e} (matrix type {mtype})")
        return x.reshape(np.shape(r))

    def free(self) -> None:
        """Release PARDISO's memory (factors and analysis); the next call analyses anew."""
        self._p.free()


def make_pardiso(**options) -> LinearSolver:
    """A :class:`PardisoSolver`; ImportError naming the extra if pypardiso is missing."""
    return PardisoSolver(**options)


# -------------------------------------------------------------------- kept factorizations

FACTOR_BACKENDS = ("pardiso", "superlu")


class Factorization:
    """A sparse factorization kept for many solves: the blocks of a preconditioner
    (``reference.coupling.blocksolve``), where one factorization serves every Krylov
    iteration. ``factorize(A)`` (canonical CSR) replaces the factors; ``solve(b)`` applies
    A^-1 to a vector or to the columns of an (n, k) array. No accuracy check here: a
    preconditioner's solve need not be exact, and the Krylov solver that uses it checks
    the residual of the system it solves.

    ``symmetric``: A is symmetric (the eliminated displacement block of a hyperelastic
    tangent); PARDISO then factorizes its upper triangle by Cholesky, or LDL^T (Bunch-
    Kaufman) from the first matrix that is not positive definite on; SuperLU factorizes
    the whole matrix either way. Nonsymmetric: LU of the equilibrated matrix (rows, then
    columns, to unit maximum, as ``make_superlu(equilibrate=True)`` and the PARDISO path
    of :class:`PardisoSolver`), for blocks whose rows differ by many decades.

    Attributes: ``factorizations``, ``analyses`` (PARDISO: symbolic analyses; reused while
    the pattern is the same), ``backend``, ``matrix_type`` (PARDISO).
    """

    def __init__(self, *, symmetric: bool, backend: str = "pardiso"):
        if backend not in FACTOR_BACKENDS:
            raise ValueError(f"backend must be one of {FACTOR_BACKENDS}, got {backend!r}")
        self.symmetric, self.backend = bool(symmetric), backend
        self.factorizations = 0
        self.matrix_type: int | None = None
        self._M = self._lu = self._scale = None
        self._p = _Pardiso("backend 'pardiso'") if backend == "pardiso" else None

    @property
    def analyses(self) -> int:
        return 0 if self._p is None else self._p.analyses

    def __repr__(self) -> str:
        return f"Factorization(symmetric={self.symmetric}, backend={self.backend!r})"

    @staticmethod
    def _iparm(mtype: int) -> dict:
        """PARDISO's controls, set explicitly (iparm(1) = 1): METIS ordering; no iterative
        refinement unless pivots were perturbed (iparm(8) = 0: a preconditioner's solve
        need not be refined, and two refinement steps doubled the solve time of the
        3840-hexahedron displacement block); pivot perturbation 1e-13 (LU) or 1e-8
        (symmetric), PARDISO's defaults; for LU the scaling and weighted matching that
        put large entries on the diagonal (the bath rows' zero diagonal), its defaults."""
        lu = mtype == 11
        return {1: 1, 2: 2, 8: 0, 10: 13 if lu else 8, 11: 1 if lu else 0,
                13: 1 if lu else 0, 21: 1}

    def factorize(self, A: sp.csr_matrix, *, upper: sp.csr_matrix | None = None
                  ) -> "Factorization":
        """Factorize A (canonical CSR, square); returns self. ``upper``: A's upper
        triangle (:func:`upper_triangle`), if the caller has it (symmetric PARDISO)."""
        A = _csr(A)
        if not np.diff(A.indptr).all():
            raise LinearSolveError(f"factorization: row {int(np.argmin(np.diff(A.indptr)))} "
                                   f"of the matrix is empty (singular)")
        zero = np.zeros((A.shape[0], 1))
        opts = {"phases": (12, 22)}            # analysis + factorization, or factorization
        if self.backend == "superlu":
            M, dr, dc = _equilibrate(A, keep_pattern=True)
            self._scale = (dr, dc)
            self._lu = spla.splu(M.tocsc(), permc_spec="COLAMD")
        elif self.symmetric:
            M = upper_triangle(A) if upper is None else upper
            if M is None:
                raise LinearSolveError("factorization: a diagonal entry of the symmetric "
                                       "matrix is not stored")
            self._scale = None
            _, self.matrix_type = self._p.spd(M, zero, switch=True, iparm=self._iparm,
                                              **opts)
            self._M = M
        else:
            M, dr, dc = _equilibrate(A, keep_pattern=True)
            self._scale = (dr, dc)
            self._p.call(M, zero, 11, iparm=self._iparm(11), **opts)
            self._M, self.matrix_type = M, 11
        self.factorizations += 1
        return self

    def solve(self, b: np.ndarray) -> np.ndarray:
        """A^-1 b for the last factorized A; b (n,) or (n, k)."""
        b = np.asarray(b, dtype=float)
        rhs = b if self._scale is None else self._scale[0].reshape((-1,) + (1,) * (b.ndim - 1)) * b
        if self.backend == "superlu":
            y = self._lu.solve(rhs)
        else:
            s = self._p.s
            s.set_matrix_type(self.matrix_type)
            s.set_phase(33)
            y = s._call_pardiso(self._M, np.asfortranarray(rhs.reshape(b.shape[0], -1)))
            y = y.reshape(b.shape)
        if self._scale is not None:
            y = self._scale[1].reshape((-1,) + (1,) * (b.ndim - 1)) * y
        return y

    def free(self) -> None:
        """Release PARDISO's memory (factors and analysis); the next factorization analyses
        anew."""
        if self._p is not None:
            self._p.free()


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


class AMGSolver:
    """Smoothed-aggregation AMG preconditioned CG / GMRES to ``||K x - r|| <= rtol ||r||``.

    Parameters
    ----------
    rtol : relative tolerance on the true residual of K x = r.
    maxiter : total Krylov iterations allowed (GMRES: inner iterations, over all restarts).
    restart : GMRES restart length.
    coordinates : (dim, n_nodes) dof locations, dofs interleaved (dof = dim * node + i):
        the rigid-body modes become the near-null space (needs ``block_size = dim``).
    block_size : dofs per node; > 1 aggregates nodes (K as BSR with blocks of this size).
    near_null_space : (n, k) candidate vectors, instead of ``coordinates``.
    symmetry : ``"auto"`` (CG with a symmetric hierarchy if the eliminated matrix is
        symmetric, else GMRES with a nonsymmetric one), ``"hermitian"`` or
        ``"nonsymmetric"`` (forced).
    max_coarse : size of the coarsest (directly solved) level.
    coarse_solver : pyamg's solver of the coarsest level; ``"splu"`` (sparse LU, the
        default here) instead of pyamg's ``"pinv"``, whose dense pseudo-inverse of the
        ~1000-dof coarse level of the cylinder cost 0.47 s at the first V-cycle.
    eliminate : eliminate the known (Dirichlet) rows first (module docstring).
    reuse_hierarchy : keep the aggregates and tentative prolongators of the first matrix
        and rebuild only the smoothed prolongators and coarse matrices for the next ones
        with the same pattern.

    Attributes: ``iterations`` (Krylov iterations of the last call), ``krylov`` (``"cg"``
    or ``"gmres"``), ``setups`` (hierarchies built from scratch).
    """

    def __init__(self, *, rtol: float = 1e-10, maxiter: int = 400, restart: int = 50,
                 coordinates: np.ndarray | None = None, block_size: int = 1,
                 near_null_space: np.ndarray | None = None, symmetry: str = "auto",
                 max_coarse: int = 500, coarse_solver: str = "splu",
                 eliminate: bool = True, reuse_hierarchy: bool = False):
        if not 0.0 < rtol < 1.0:
            raise ValueError(f"rtol must be in (0, 1), got {rtol!r}")
        if symmetry not in ("auto", "hermitian", "nonsymmetric"):
            raise ValueError(f"symmetry must be 'auto', 'hermitian' or 'nonsymmetric', "
                             f"got {symmetry!r}")
        if coordinates is not None and near_null_space is not None:
            raise ValueError("give coordinates or near_null_space, not both")
        if coordinates is not None:
            if np.shape(coordinates)[0] != block_size:
                raise ValueError(f"coordinates of dimension {np.shape(coordinates)[0]} need "
                                 f"block_size={np.shape(coordinates)[0]}, got {block_size}")
            near_null_space = rigid_body_modes(coordinates)
        import pyamg  # noqa: F401 - fail at construction, not at the first solve

        self.rtol, self.maxiter, self.restart = rtol, maxiter, restart
        self.block_size, self.B = block_size, near_null_space
        self.symmetry, self.max_coarse, self.coarse_solver = symmetry, max_coarse, coarse_solver
        self.eliminate, self.reuse_hierarchy = eliminate, reuse_hierarchy
        self.iterations = 0
        self.krylov: str | None = None
        self.setups = 0
        self._kept: tuple | None = None     # (symmetry, indptr, indices, aggregates, C)

    def _hierarchy(self, A: sp.csr_matrix, symmetry: str):
        import pyamg

        A_amg = A.tobsr(blocksize=(self.block_size,) * 2) if self.block_size > 1 else A
        # pyamg's default smoother, symmetric block Gauss-Seidel: a symmetric V-cycle
        kw = dict(B=self.B, symmetry=symmetry, max_coarse=self.max_coarse,
                  coarse_solver=self.coarse_solver)
        kept = self._kept
        if (self.reuse_hierarchy and kept is not None and kept[0] == symmetry
                and np.array_equal(kept[1], A.indptr) and np.array_equal(kept[2], A.indices)):
            kw["aggregate"] = [("predefined", {"AggOp": agg}) for agg in kept[3]]
            kw["strength"] = [("predefined", {"C": C}) for C in kept[4]]
            kw["max_levels"] = len(kept[3]) + 1
            return pyamg.smoothed_aggregation_solver(A_amg, **kw)
        ml = pyamg.smoothed_aggregation_solver(A_amg, keep=self.reuse_hierarchy, **kw)
        self.setups += 1
        if self.reuse_hierarchy and len(ml.levels) > 1:      # one level: nothing to keep
            aggs = [lvl.AggOp.tocsr() for lvl in ml.levels[:-1]]
            strength = [lvl.C.tocsr() for lvl in ml.levels[:-1]]
            self._kept = (symmetry, A.indptr.copy(), A.indices.copy(), aggs, strength)
        return ml

    def __call__(self, K, r: np.ndarray) -> np.ndarray:
        r = np.asarray(r, dtype=float)
        if float(np.linalg.norm(r)) == 0.0:
            self.iterations = 0
            return np.zeros_like(r)
        sym = {"hermitian": True, "nonsymmetric": False}.get(self.symmetry, "auto")
        A, b, known, sym = _prepare(K, r, self.eliminate, sym)
        symmetry = "hermitian" if sym else "nonsymmetric"
        ml = self._hierarchy(A, symmetry)
        # the tolerance is on the original system, ||K x - r|| <= rtol ||r||: with the known
        # rows set exactly afterwards, its residual is that of A x = b on the free rows
        b_norm = float(np.linalg.norm(b))
        r_norm = float(np.linalg.norm(r))
        krylov_rtol = self.rtol * r_norm / b_norm if b_norm > 0 else self.rtol
        residuals: list[float] = []
        M = ml.aspreconditioner()
        if sym:
            x, _ = spla.cg(A, b, M=M, rtol=krylov_rtol, atol=0.0,
                           maxiter=self.maxiter, callback=lambda xk: residuals.append(0.0))
            self.krylov = "cg"
        else:
            x, _ = spla.gmres(A, b, M=M, rtol=krylov_rtol, atol=0.0,
                              restart=self.restart,
                              maxiter=max(1, -(-self.maxiter // self.restart)),
                              callback=residuals.append, callback_type="pr_norm")
            self.krylov = "gmres"
        self.iterations = len(residuals)
        _set_known(x, A, b, known)
        K_csr = _csr(K)
        rel = float(np.linalg.norm(K_csr @ x - r)) / r_norm
        if not rel <= self.rtol:
            raise LinearSolveError(f"amg-{self.krylov} did not converge: relative residual "
                                   f"{rel:.3e} > rtol {self.rtol:.1e} after "
                                   f"{len(residuals)} iterations")
        return x


def make_amg(**options) -> LinearSolver:
    """An :class:`AMGSolver` (options as its parameters)."""
    return AMGSolver(**options)


# -------------------------------------------------------------------- registry

_FACTORIES: dict[str, Callable[..., LinearSolver]] = {
    "superlu": make_superlu,
    "banded": make_banded,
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
