"""The coupled Jacobian solved by FGMRES with a fixed-stress block preconditioner.

A monolithic Newton step of the coupled problem (``reference.coupling.problem``, blocks
u, rho0_f, p and the optional species) solves K dx = -R with

    K = [ K_uu  K_ut ]        u: displacement (vector Q_k),
        [ K_tu  K_tt ]        t: the transport blocks (rho0_f, p, ...), scalar Q_k.

A direct LU of the whole of K factorizes five unknowns per node together: on the
3840-hexahedron cylinder (21,945 unknowns, 2.4 M nonzeros) PARDISO's LU does 28.6 GFlop
(28 M nonzeros in the factors), against 3.2 GFlop for the Cholesky factorization of the
displacement block alone and 2.1 GFlop for the LU of the transport block (measured with
``iparm(19)``). The unknowns per node enter the factorization's work as their cube, so the
blocks factorized apart cost a fifth of the whole.

Preconditioner (block upper triangular, applied on the right):

    P = [ K_uu  K_ut ]        S~ = K_tt + C e_p e_rho^T,
        [ 0     S~   ]

P^-1 v: z_t = S~^-1 v_t, then z_u = K_uu^-1 (v_u - K_ut z_t). K_uu^-1 is exact: its
Dirichlet rows (the rows of ``reference.fem.field`` whose only entry is k_b on the
diagonal) are eliminated as ``reference.fem.linsolve.eliminate_known_rows`` does, which
leaves the free-free block symmetric for the hyperelastic F-bar tangent, so it is
factorized by Cholesky (LDL^T if it is not positive definite, LU if not symmetric).
S~ stands for the Schur complement K_tt - K_tu K_uu^-1 K_ut: the transport block plus the
fixed-stress coupling C in its block (p, rho0_f)
(:meth:`reference.coupling.problem.CoupledProblem.fixed_stress_coupling`,
C_ab = -int c N_a Pm[N_b], c = M^2 / (M + K)). Why that is nearly exact: with the F-bar
kinematics the momentum balance reads the fluid content, and the fluid stress reads the
displacement, only through the projected dilatation theta = Pm[J], so K_tu K_uu^-1 K_ut
acts on the projected part of a change of rho0^f; there the mechanics relaxes the fluid's
stiff slope M = kappa^f J^* / rho0^f (2e6 Pa m^3/kg) to the solid's K (~40), which is
what c = M^2 / (M + K) subtracts. Measured (4 x 10 cylinder, 3135 unknowns, dense
eigenvalues of P^-1 K at the state of ``verification.bench_coupled --size large``): every
eigenvalue within 7e-6 of 1 (within 5e-5 for K anywhere from 0 to the collagen's K^c);
without C (the undrained split as a preconditioner) they fill [0.30, 1], and with C
withheld from the bath's p rows (as :class:`reference.coupling.solvers.ProjectedFixedStress`
must, for a split pass) 181 of them are more than 0.05 from 1. FGMRES then converges in
3 iterations on the 3840-hexahedron cylinder (row-scaled residual 6e-14), against 9 (to
5e-11) with the undrained preconditioner.

FGMRES (restarted, right-preconditioned: the residual it minimises is the residual of the
system) runs on the row-scaled system D K x = D r, D = 1 / max_j |K_ij| per row, so that
the norm it reduces is the row-scaled residual of the registry's accuracy contract
(``reference.fem.linsolve``): the blocks' rows carry different units. It stops at
``rtol`` (default 1e-10: a Newton step then leaves 1e-10 of the residual it started
from, below every block tolerance of ``reference.coupling.solvers`` from the second
iteration on, and costs the same iterations as 1e-12 here); the true residual is
recomputed after every cycle, and a solve that does not reach ``rtol`` in ``maxiter``
iterations raises :class:`~reference.fem.linsolve.LinearSolveError` naming the
iterations, the residual and the preconditioner.

Matrices that are not the whole coupled Jacobian (the sub-problems of the split passes,
``reference.coupling.solvers``) go to the direct solver ``base`` of the registry.

Factorizations kept across Newton iterations (``reuse``, :class:`BlockSolver`): FGMRES is
flexible, so the factors of an earlier Jacobian may precondition this one for a few
iterations before this one's blocks are factorized; a Newton iterate's factors serve the
next iterate. Costs (3840-hexahedron cylinder, one core, the interleaved medians of
``verification.bench_coupled --size large``): the block solve with its own factorizations
0.3-0.4 s against 1.2-1.6 s for PARDISO's LU of the whole Jacobian, 0.1 s with kept factors.

Use: ``linear_solver="block"`` in ``reference.coupling.solvers`` (and ``march``), which
then assembles each Jacobian with its fixed-stress coupling
(``CoupledProblem.jacobian(..., fixed_stress_out=...)``) and passes it to the solve.
"""

from __future__ import annotations

import numpy as np
import scipy.sparse as sp

from reference.fem.linsolve import (SYMMETRY_RTOL, Factorization, LinearSolveError, _csr,
                                    _row_max, _rows, get_linear_solver, pardiso_available)

COUPLED_LINEAR_SOLVERS = ("block",)
"""Linear solvers that need the problem's block layout (:func:`coupled_linear_solver`)."""
BLOCK_RTOL = 1e-10
"""Default tolerance of :class:`BlockSolver` on the row-scaled relative residual."""
EPS = np.finfo(float).eps
FLOOR_FACTOR = 10.0
"""A solve whose residual stalls above ``rtol`` is accepted within this factor of its
round-off floor (:meth:`BlockSolver.round_off_floor`): measured on the 4 x 10 cylinder, a
Newton step from a state 2e-6 from the solution stalls at 7e-10, 2-3 x the floor, while
FGMRES's own estimate fell to 3e-14 (the estimate is exact only in exact arithmetic)."""


def fgmres(matvec, b: np.ndarray, precondition, *, rtol: float, restart: int = 30,
           maxiter: int = 60, accept=None, x0: np.ndarray | None = None
           ) -> tuple[np.ndarray, int, list[float], list[float]]:
    """Restarted flexible GMRES (Saad 1993) for A x = b, right-preconditioned.

    Each iteration z_j = precondition(v_j), w = A z_j, orthogonalised against the Krylov
    basis by classical Gram-Schmidt twice (CGS2: orthogonal to round-off in one pass of
    matrix products), the least-squares problem by Givens rotations. The iterate
    x = x_0 + Z y minimises ||b - A x|| over the span of the z_j: the residual estimate
    is that of the system itself, not of a preconditioned one. After every cycle the
    true residual b - A x is recomputed; the solve stops when its norm is <= rtol ||b||,
    when ``accept(x, relative residual)`` (optional) returns True (a residual at its
    round-off floor), or after ``maxiter`` iterations. ``x0``: the initial iterate
    (default 0; relative residuals are relative to ||b|| either way).

    Returns (x, iterations, estimated relative residual per iteration, true relative
    residual per cycle (the first: that of x0)).

    Why not scipy's ``gmres`` or pyamg's ``fgmres``: neither stops on a test of the
    iterate itself (``accept``: the true residual at its round-off floor, which depends
    on x), so a Newton step near the solution, whose residual stalls 2-3 x above that
    floor, would run to ``maxiter`` preconditioner applications before the floor could be
    checked; and neither returns the true residual per cycle that the accuracy contract
    reports.
    """
    b = np.asarray(b, dtype=float)
    n = b.size
    x = np.zeros(n) if x0 is None else np.array(x0, dtype=float)
    bnorm = float(np.linalg.norm(b))
    if bnorm == 0.0:
        return x, 0, [0.0], [0.0]
    r = b.copy() if x0 is None else b - matvec(x)
    beta = float(np.linalg.norm(r))
    estimates: list[float] = [beta / bnorm]
    true: list[float] = [beta / bnorm]
    total = 0
    while beta > rtol * bnorm and total < maxiter:
        m = min(restart, maxiter - total)
        V = np.empty((m + 1, n))
        Z = np.empty((m, n))
        H = np.zeros((m + 1, m))
        cs, sn = np.zeros(m), np.zeros(m)
        g = np.zeros(m + 1)
        g[0] = beta
        V[0] = r / beta
        k = 0
        for j in range(m):
            Z[j] = precondition(V[j])
            w = matvec(Z[j])
            total += 1
            h = V[:j + 1] @ w
            w -= h @ V[:j + 1]
            h2 = V[:j + 1] @ w                  # the second pass (CGS2)
            w -= h2 @ V[:j + 1]
            H[:j + 1, j] = h + h2
            hn = float(np.linalg.norm(w))
            H[j + 1, j] = hn
            for i in range(j):                  # the previous rotations on column j
                a_, b_ = H[i, j], H[i + 1, j]
                H[i, j], H[i + 1, j] = cs[i] * a_ + sn[i] * b_, -sn[i] * a_ + cs[i] * b_
            d = float(np.hypot(H[j, j], H[j + 1, j]))
            cs[j], sn[j] = (H[j, j] / d, H[j + 1, j] / d) if d > 0 else (1.0, 0.0)
            H[j, j], H[j + 1, j] = d, 0.0
            g[j + 1], g[j] = -sn[j] * g[j], cs[j] * g[j]
            k = j + 1
            estimates.append(abs(g[j + 1]) / bnorm)
            if abs(g[j + 1]) <= rtol * bnorm or hn == 0.0 or not np.isfinite(g[j + 1]):
                break                           # converged, or an exact (lucky) breakdown
            V[j + 1] = w / hn
        y = _upper_solve(H[:k, :k], g[:k])
        x += y @ Z[:k]
        r = b - matvec(x)
        beta = float(np.linalg.norm(r))
        true.append(beta / bnorm)
        if not np.isfinite(beta) or (accept is not None and beta > rtol * bnorm
                                     and accept(x, beta / bnorm)):
            break
    return x, total, estimates, true


def _upper_solve(R: np.ndarray, g: np.ndarray) -> np.ndarray:
    """y with R y = g, R upper triangular (k, k); a zero pivot (an exact breakdown at the
    last column) contributes nothing."""
    k = g.size
    y = np.zeros(k)
    for i in range(k - 1, -1, -1):
        s = g[i] - R[i, i + 1:] @ y[i + 1:]
        y[i] = s / R[i, i] if R[i, i] != 0 else 0.0
    return y


class _Layout:
    """Where the blocks of one coupled Jacobian pattern sit in its CSR data (computed once
    per pattern and set of Dirichlet rows of u, then reused: every solve of a Newton run
    gathers the blocks' values by index, with no sparse slicing)."""

    def __init__(self, K: sp.csr_matrix, nu: int, known: np.ndarray):
        n = K.shape[0]
        self.nu, self.nt = nu, n - nu
        self.key = (K.indptr.copy(), K.indices.copy(), known.copy())
        rows, cols = _rows(K), K.indices.astype(np.int64)
        urow, ucol = rows < nu, cols < nu
        self.known = known
        kr = np.zeros(n, dtype=bool)
        kr[:nu] = known
        offdiag = rows != cols
        # A: the eliminated displacement block (free-free, and the known rows' diagonal)
        uu = urow & ucol
        in_a = uu & ~(kr[cols] & offdiag) & ~(kr[rows] & offdiag)
        moved = uu & kr[cols] & ~kr[rows] & offdiag          # free rows, known columns
        self.a_pos, self.A = self._block(rows, cols, in_a, 0, 0, (nu, nu))
        self.fd_pos, self.Afd = self._block(rows, cols, moved, 0, 0, (nu, nu))
        self.ut_pos, self.Kut = self._block(rows, cols, urow & ~ucol, 0, nu, (nu, n - nu))
        self.tt_pos, self.T = self._block(rows, cols, ~urow & ~ucol, nu, nu, (n - nu, n - nu))
        # the mirror of every entry of A (its pattern is symmetric): the symmetry check
        # compares the data with its gathered transpose
        Ai = sp.csr_matrix((np.arange(self.A.nnz, dtype=float), self.A.indices,
                            self.A.indptr), shape=self.A.shape)
        At = Ai.T.tocsr()
        At.sort_indices()
        self.mirror = (At.data.astype(np.int64)
                       if (np.array_equal(At.indptr, self.A.indptr)
                           and np.array_equal(At.indices, self.A.indices)) else None)
        self.diag_known = np.flatnonzero(known)
        # the upper triangle of A (positions in K.data), and for each of its entries the
        # position in K.data of its transpose: factorization and symmetry check use them
        # without forming a triangle or a transpose per solve
        ar = _rows(self.A)
        up = self.A.indices >= ar
        self.up_pos, self.U = self._block(ar, self.A.indices.astype(np.int64), up, 0, 0,
                                          (nu, nu))
        self.up_pos = self.a_pos[self.up_pos]
        self.up_mirror = None if self.mirror is None else self.a_pos[self.mirror[up]]
        self._c_key = None
        self._c_pos = None

    @staticmethod
    def _block(rows, cols, mask, r0, c0, shape):
        pos = np.flatnonzero(mask)
        r, c = rows[pos] - r0, cols[pos] - c0
        indptr = np.zeros(shape[0] + 1, dtype=np.int64)
        np.cumsum(np.bincount(r, minlength=shape[0]), out=indptr[1:])
        M = sp.csr_matrix((np.zeros(pos.size), c.astype(np.int32), indptr), shape=shape)
        M.has_sorted_indices = True
        return pos, M

    def matches(self, K: sp.csr_matrix, known: np.ndarray) -> bool:
        ip, ix, kn = self.key
        return (np.array_equal(ip, K.indptr) and np.array_equal(ix, K.indices)
                and np.array_equal(kn, known))

    def coupling_positions(self, C: sp.csr_matrix, r0: int, c0: int) -> np.ndarray | None:
        """Positions in T.data of the entries of C placed at (r0, c0) of T, or None if C
        has an entry outside T's pattern."""
        key = (C.indptr.tobytes(), C.indices.tobytes(), r0, c0)
        if key != self._c_key:
            rc = _rows(C).astype(np.int64) + r0
            cc = C.indices.astype(np.int64) + c0
            T = self.T
            tkey = _rows(T).astype(np.int64) * T.shape[1] + T.indices
            want = rc * T.shape[1] + cc
            pos = np.searchsorted(tkey, want)
            ok = pos < tkey.size
            ok[ok] = tkey[pos[ok]] == want[ok]
            self._c_key, self._c_pos = key, (pos if ok.all() else None)
        return self._c_pos


class BlockSolver:
    """K x = r for the coupled Jacobian (module docstring); other matrices by ``base``.

    Parameters
    ----------
    problem : a coupled problem whose first block is ``"u"`` (``layout``, ``names``).
    base : the registry solver of the factorizations and of every matrix that is not the
        whole coupled Jacobian: ``"pardiso"`` (default, if installed) or ``"superlu"``.
    rtol : tolerance on the row-scaled relative residual ||D (K x - r)|| / ||D r||
        (default :data:`BLOCK_RTOL`).
    restart, maxiter : FGMRES restart length and total iterations.
    reuse : keep the factorizations of the last Jacobian and precondition the next one
        (same pattern) with them (default True): FGMRES runs up to ``keep_iterations``
        (default 4: a fresh factorization converges in 3) iterations with the kept
        factors, and only if that does not converge are this Jacobian's blocks
        factorized and FGMRES continued from where it stopped (a flexible method accepts
        the change of preconditioner). Measured on the 3840-hexahedron constriction
        (``verification.bench_coupled --size large``): the factors of a Newton iterate
        serve the next Newton iterate (3 iterations) and the first iterate of the next
        step (4), not the iterate after a split pass (no progress in 10 iterations: the
        pass moves the state by a whole step), so :meth:`forget` drops them there
        (``reference.coupling.solvers.monolithic`` calls it after a split pass). False:
        every call factorizes its own Jacobian, as the direct solvers do.

    Call ``solve(K, r, fixed_stress=C)``: C the fixed-stress coupling of the state K was
    assembled at (``CoupledProblem.jacobian(..., fixed_stress_out=...)``), or None (the
    undrained preconditioner: converges, in ~3x the iterations). Attributes of the last
    call: ``iterations``, ``relative_residual`` (row-scaled), ``floor`` (its round-off
    floor, when computed), ``estimates`` (FGMRES's residual per iteration), ``path``
    ("block" or the base solver's name), ``reused`` (served by kept factors); totals
    ``calls``, ``block_calls``, ``factorizations`` (preconditioners built),
    ``kept_calls`` (calls that tried kept factors).
    """

    wants_fixed_stress = True

    def __init__(self, problem, *, base: str | None = None, rtol: float = BLOCK_RTOL,
                 restart: int = 30, maxiter: int = 60, reuse: bool = True,
                 keep_iterations: int = 4):
        if tuple(problem.names[:1]) != ("u",):
            raise ValueError(f"the block solver needs the displacement as the first block, "
                             f"got blocks {problem.names}")
        if not 0.0 < rtol < 1.0:
            raise ValueError(f"rtol must be in (0, 1), got {rtol!r}")
        base = base or ("pardiso" if pardiso_available() else "superlu")
        if base not in ("pardiso", "superlu"):
            raise ValueError(f"base must be 'pardiso' or 'superlu', got {base!r}")
        self.base, self.rtol = base, float(rtol)
        self.restart, self.maxiter = int(restart), int(maxiter)
        self.layout, self.names = problem.layout, tuple(problem.names)
        self.nu = int(problem.layout.sizes[0])
        self._candidates = np.asarray(getattr(problem, "constrained", {}).get(
            "u", np.zeros(0, dtype=np.int64)), dtype=np.int64)
        off = problem.layout.offsets
        self._c_at = ((int(off["p"]) - self.nu, int(off["rho0_f"]) - self.nu)
                      if {"p", "rho0_f"} <= set(self.names) else None)
        self.direct = get_linear_solver(base)
        self._uu = {True: Factorization(symmetric=True, backend=base),
                    False: Factorization(symmetric=False, backend=base)}
        self._tt = Factorization(symmetric=False, backend=base)
        self._map: _Layout | None = None
        self.reuse, self.keep_iterations = bool(reuse), int(keep_iterations)
        self._kept = None
        self.iterations = 0
        self.relative_residual = float("nan")
        self.floor = float("nan")
        self.estimates: list[float] = []
        self.path = ""
        self.reused = False
        self.calls = self.block_calls = self.factorizations = self.kept_calls = 0

    def __repr__(self) -> str:
        return (f"BlockSolver(base={self.base!r}, rtol={self.rtol:g}, "
                f"restart={self.restart}, maxiter={self.maxiter}, reuse={self.reuse}, "
                f"keep_iterations={self.keep_iterations})")

    def __call__(self, K, r: np.ndarray, *, fixed_stress: sp.spmatrix | None = None
                 ) -> np.ndarray:
        self.calls += 1
        n = self.layout.size
        if K.shape != (n, n):
            self.path = self.base
            return self.direct(K, r)
        self.path = "block"
        self.block_calls += 1
        K = _csr(K)
        r = np.asarray(r, dtype=float)
        d = _row_max(K)
        d = np.where(d > 0, 1.0 / np.where(d > 0, d, 1.0), 1.0)
        self.floor = float("nan")

        def at_floor(x, rel):
            self.floor = self.round_off_floor(K, x, r, d)
            return rel <= FLOOR_FACTOR * self.floor

        def run(apply, maxiter, x0=None):
            return fgmres(lambda z: d * (K @ z), d * r, lambda v: apply(v / d),
                          rtol=self.rtol, restart=self.restart, maxiter=maxiter,
                          accept=at_floor, x0=x0)
        known = self._known_u(K)
        kept = (self._kept if self.reuse and self._kept is not None
                and self._map is not None and self._map.matches(K, known) else None)
        x, its, est, true = None, 0, [], [1.0]
        self.reused = kept is not None
        if kept is not None:                # the factorizations of an earlier Jacobian
            x, its, est, true = run(kept, self.keep_iterations)
            ok = true[-1] <= self.rtol or true[-1] <= FLOOR_FACTOR * self.floor
            self.kept_calls += 1
            if not ok:                      # too far from it now: factorize this one
                self.reused = False
        if not self.reused:
            apply = self._kept = self.preconditioner(K, fixed_stress, known)
            x, its2, est2, true = run(apply, self.maxiter, x0=x)
            its, est = its + its2, est + est2
        self.iterations, self.estimates = its, est
        self.relative_residual = true[-1]
        if not self.relative_residual <= self.rtol:
            if not self.relative_residual <= FLOOR_FACTOR * self.floor:
                raise LinearSolveError(
                    f"block solver: FGMRES with the fixed-stress block preconditioner "
                    f"({'with' if fixed_stress is not None else 'without'} the "
                    f"fixed-stress coupling, factorizations by {self.base}) did not "
                    f"converge: row-scaled relative residual {self.relative_residual:.3e} "
                    f"> rtol {self.rtol:.1e} and > {FLOOR_FACTOR:g} x its round-off floor "
                    f"{self.floor:.1e}, after {its} iterations")
        return x.reshape(np.shape(r))

    @staticmethod
    def round_off_floor(K, x, r, d) -> float:
        """eps ||D (|K| |x| + |r|)|| / ||D r||: the row-scaled residual that evaluating
        r - K x in double precision alone can leave (the terms whose cancellation is the
        residual are that large), below which no solver can certify more."""
        nb = float(np.linalg.norm(d * r))
        v = d * (abs(K) @ np.abs(x) + np.abs(r))
        return float(EPS * np.linalg.norm(v) / nb) if nb > 0 else 0.0

    def forget(self) -> None:
        """Drop the kept factorizations: the next solve factorizes its own Jacobian (the
        state has moved too far for them, e.g. by a pass of a split)."""
        self._kept = None

    # ---------------------------------------------------------------- the preconditioner
    def _known_u(self, K: sp.csr_matrix) -> np.ndarray:
        """The displacement rows to eliminate: the problem's constrained u dofs whose rows
        in K have their diagonal as the only nonzero (the Dirichlet rows of
        ``reference.fem.field``), checked on those rows only. Any other row is kept
        (exact either way: keeping a row only costs the symmetric factorization if it
        made the block nonsymmetric)."""
        nu, cand = self.nu, self._candidates
        known = np.zeros(nu, dtype=bool)
        if cand.size == 0:
            return known
        lo, hi = K.indptr[cand], K.indptr[cand + 1]
        count = hi - lo
        pos = np.repeat(lo - np.cumsum(np.concatenate([[0], count[:-1]])), count) \
            + np.arange(int(count.sum()))
        rows = np.repeat(cand, count)
        cols, vals = K.indices[pos], K.data[pos]
        bad = np.zeros(nu, dtype=bool)
        bad[rows[(cols != rows) & (vals != 0.0)]] = True
        diag = np.zeros(nu)
        on = cols == rows
        diag[rows[on]] = vals[on]
        known[cand] = ~bad[cand] & (diag[cand] != 0.0)
        return known

    def preconditioner(self, K: sp.csr_matrix, fixed_stress=None, known=None):
        """Factorize the blocks of K (canonical CSR, the whole coupled Jacobian) and return
        v -> P^-1 v (module docstring)."""
        self.factorizations += 1
        self._kept = None                 # its factors are about to be replaced
        known = self._known_u(K) if known is None else known
        if self._map is None or not self._map.matches(K, known):
            self._map = _Layout(K, self.nu, known)
        L = self._map
        A = L.A.copy()
        A.data = K.data[L.a_pos]
        sym = L.up_mirror is not None and _symmetric(K.data[L.up_pos], K.data[L.up_mirror])
        if sym:
            U = L.U.copy()
            U.data = K.data[L.up_pos]
            fu = self._uu[True].factorize(A, upper=U)
        else:
            fu = self._uu[False].factorize(A)
        Afd = L.Afd.copy()
        Afd.data = K.data[L.fd_pos]
        Kut = L.Kut.copy()
        Kut.data = K.data[L.ut_pos]
        T = L.T.copy()
        T.data = K.data[L.tt_pos]
        if fixed_stress is not None and self._c_at is not None:
            C = _csr(fixed_stress)
            pos = L.coupling_positions(C, *self._c_at)
            if pos is not None:
                np.add.at(T.data, pos, C.data)
            else:                                # not in T's pattern: add as matrices
                pad = sp.csr_matrix((C.data, C.indices + self._c_at[1], C.indptr),
                                    shape=(C.shape[0], T.shape[1]))
                T = (T + sp.vstack([sp.csr_matrix((self._c_at[0], T.shape[1])), pad,
                                    sp.csr_matrix((T.shape[0] - self._c_at[0] - C.shape[0],
                                                   T.shape[1]))])).tocsr()
        ft = self._tt.factorize(T)
        nu, kd = self.nu, L.diag_known
        dk = A.diagonal()[kd]

        def apply(v):
            zt = ft.solve(v[nu:])
            w = v[:nu] - Kut @ zt
            zk = np.zeros(nu)
            zk[kd] = w[kd] / dk
            zu = fu.solve(w - Afd @ zk)
            zu[kd] = zk[kd]
            return np.concatenate([zu, zt])
        return apply


def _symmetric(upper: np.ndarray, lower: np.ndarray) -> bool:
    """Whether a matrix with a symmetric pattern is symmetric to SYMMETRY_RTOL of its
    largest entry (``reference.fem.linsolve.is_symmetric``), from the data of its upper
    triangle and of the transposed entries (the diagonal compares with itself)."""
    if upper.size == 0:
        return True
    return (float(np.abs(upper - lower).max())
            <= SYMMETRY_RTOL * max(float(np.abs(upper).max()), float(np.abs(lower).max())))


def coupled_linear_solver(name, problem, **options):
    """The linear solver ``name`` for a coupled problem's solvers: a name of
    :data:`COUPLED_LINEAR_SOLVERS` (``"block"``: the :class:`BlockSolver` of this problem,
    ``options`` its parameters, one per problem and options, so that the steps of a march
    share it), any name of ``reference.fem.linsolve``'s registry (a new solver per call),
    or a callable (returned as it is)."""
    if callable(name):
        return name
    if name == "block":
        # one per problem and options, kept on the problem (as its sparsity patterns):
        # the steps of a march then share the PARDISO analyses and the kept factors
        cache = problem.__dict__.setdefault("_block_solvers", {})
        key = tuple(sorted(options.items()))
        if key not in cache:
            cache[key] = BlockSolver(problem, **options)
        return cache[key]
    return get_linear_solver(name, **options)
