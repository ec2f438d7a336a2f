"""Newton's method with a backtracking line search over an explicit state vector.

Used by every nonlinear solve (fluid mass balance, mechanics, the coupled solvers): the
caller supplies ``residual(x)`` and ``jacobian(x)`` (a scipy sparse matrix or dense array)
and, optionally, the linear solver. Nothing is hidden: the returned :class:`NewtonResult`
carries every residual norm, step length and linear-solve count.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass, field

import numpy as np
import scipy.sparse as sp
import scipy.sparse.linalg as spla


class NewtonError(RuntimeError):
    """Newton failed: diverged, stalled, or met an inadmissible state. ``history`` holds
    the residual norms seen so far."""

    def __init__(self, message: str, history: list[float]):
        super().__init__(message)
        self.history = history


@dataclass
class NewtonResult:
    x: np.ndarray
    converged: bool
    iterations: int
    residual_norms: list[float] = field(default_factory=list)
    step_lengths: list[float] = field(default_factory=list)


def residual_scale(J, u: np.ndarray, fixed: np.ndarray | None = None) -> float:
    """A magnitude of a residual's terms, || |J| 1 || max|u| over the free rows, for
    absolute tolerances that follow the problem's units and mesh size. max|u| (not |u|
    entrywise) keeps the scale right from a start that is zero away from the Dirichlet
    dofs; the rows of ``fixed`` Dirichlet dofs, u_i - g_i, would dominate it and are left
    out. 1 if it vanishes."""
    u = np.asarray(u, dtype=float)
    v = abs(J) @ np.full(u.shape, np.max(np.abs(u)) if u.size else 0.0)
    v = np.asarray(v, dtype=float).ravel()
    if fixed is not None and np.size(fixed):
        v[fixed] = 0.0
    s = float(np.linalg.norm(v))
    return s if s > 0 else 1.0


def default_linear_solve(J, r: np.ndarray) -> np.ndarray:
    """Solve J dx = r: sparse LU (SuperLU, MMD on A^T + A) or dense LAPACK."""
    if sp.issparse(J):
        return spla.spsolve(J.tocsc(), r, permc_spec="MMD_AT_PLUS_A")
    return np.linalg.solve(J, r)


def newton(residual: Callable[[np.ndarray], np.ndarray],
           jacobian: Callable[[np.ndarray], object],
           x0: np.ndarray, *,
           atol: float = 1e-10,
           rtol: float = 1e-10,
           max_iter: int = 25,
           line_search: bool = True,
           max_backtracks: int = 12,
           nonmonotone: int = 5,
           linear_solve: Callable[[object, np.ndarray], np.ndarray] = default_linear_solve,
           norm: Callable[[np.ndarray], float] = lambda r: float(np.linalg.norm(r)),
           admissible: Callable[[np.ndarray], bool] | None = None,
           callback: Callable[[int, np.ndarray, float], None] | None = None,
           fallback: str = "largest",
           ) -> NewtonResult:
    """Solve residual(x) = 0 from x0.

    Converged when ||R|| <= max(atol, rtol ||R(x0)||). With ``line_search`` the step is
    halved until ||R|| decreases (Armijo with c = 1e-4) and ``admissible`` (if given)
    accepts the trial state; a residual that raises ``ValueError`` or
    ``FloatingPointError`` (an inadmissible state, e.g. J <= 0 or a locked chain) counts
    as a rejected trial.

    The fluid stress has a kink at the cavitation switch det F^ef = 1 (register R4): its
    slope jumps from kappa^f to 0, and from a state on the kink the one-sided tangent
    gives a step that no backtracking can make decrease the residual. When the Armijo
    search fails, the largest admissible trial step with a finite residual is taken
    anyway (a non-monotone step), at most ``nonmonotone`` times in a row; this crosses
    the kink and Newton then converges on the smooth branch.

    ``fallback="best"`` takes the trial with the smallest residual instead of the largest
    step: from a state on one side of the kink the full step can land on a state whose
    full step leads back (a two-cycle, seen in the coupled upper bound at kappa^f = 1 GPa,
    ``reference.coupling.solvers``); the best trial breaks the cycle.

    Raises :class:`NewtonError` when no acceptable step is found or ``max_iter`` is
    exceeded.
    """
    if fallback not in ("largest", "best"):
        raise ValueError(f"fallback must be 'largest' or 'best', got {fallback!r}")
    fallback_rule = fallback
    x = np.array(x0, dtype=float, copy=True)
    R = residual(x)
    r0 = norm(R)
    if not np.isfinite(r0):
        raise NewtonError("initial residual is not finite", [r0])
    history = [r0]
    steps: list[float] = []
    tol = max(atol, rtol * r0)
    n_nonmonotone = 0
    if callback:
        callback(0, x, r0)
    for it in range(1, max_iter + 1):
        if history[-1] <= tol:
            return NewtonResult(x, True, it - 1, history, steps)
        dx = linear_solve(jacobian(x), -R)
        if not np.all(np.isfinite(dx)):
            raise NewtonError(f"linear solve gave a non-finite update at iteration {it}",
                              history)
        alpha = 1.0
        best = None              # the fallback trial (largest or best): (alpha, x, R, |R|)
        accepted = False
        for _ in range(max_backtracks + 1):
            xt = x + alpha * dx
            ok = admissible(xt) if admissible else True
            rt = np.inf
            if ok:
                try:
                    Rt = residual(xt)
                    rt = norm(Rt)
                except (ValueError, FloatingPointError):
                    ok = False
            if ok and np.isfinite(rt):
                if best is None or (fallback_rule == "best" and rt < best[3]):
                    best = (alpha, xt, Rt, rt)
                if not line_search or rt <= (1 - 1e-4 * alpha) * history[-1] or rt <= tol:
                    accepted = True
                    break
            alpha *= 0.5
        if accepted:
            n_nonmonotone = 0
        elif best is not None and n_nonmonotone < nonmonotone:
            n_nonmonotone += 1
            alpha, xt, Rt, rt = best
        else:
            raise NewtonError(f"line search found no acceptable step at iteration {it} "
                              f"(residual {history[-1]:.3e})", history)
        x, R = xt, Rt
        history.append(rt)
        steps.append(alpha)
        if callback:
            callback(it, x, rt)
    if history[-1] <= tol:
        return NewtonResult(x, True, max_iter, history, steps)
    raise NewtonError(f"no convergence in {max_iter} iterations (residual {history[-1]:.3e}, "
                      f"tolerance {tol:.3e})", history)
