"""Three solvers of one coupled time step, written against the block contract only.

All three solve the same discrete equations R(x) = 0 of a coupled problem
(``reference.coupling.problem``) for one step t_n -> t_{n+1}, and measure convergence by the
same coupled norm

    ||R||_c = sqrt( sum_b (||R_b|| / S_b)^2 ),

S_b the force scale of block b at the step's start (``CoupledProblem.residual_scales``), so
that blocks in different units weigh alike. A step converges when ||R||_c <= rtol ||R(x0)||_c
(or <= atol).

1. :func:`staggered` -- the paper's operator split (section ``numericalimplementation``,
   Table ``resnorms``; register R17): per *pass*, the mechanics at fixed reference
   concentrations (undrained: rho0^f fixed, register scene note 2.2), then the transport
   (rho0^f, p) at fixed displacement, each by Newton to its own tolerance. ``sweep="MT"``
   (mechanics first, the order of the text of Table ``resnorms``) or ``"TM"`` (transport
   first, as in section ``numericalimplementation``). Records per pass the mechanics
   Newton rows (Euclidean residual norm over the free rows, N, and cumulative wall time:
   the quantities of Table ``resnorms``) and the coupled norm after the pass.
2. :func:`monolithic` -- Newton on the full block Jacobian (every coupling block).
3. :func:`accelerated` -- the same split with a fixed-stress transport step (the fluid
   stress responds to the fluid content with the solid's drained bulk modulus K^c instead
   of the fluid's kappa^f, so the transport step anticipates the mechanics' relaxation;
   ``beta`` scales K^c) and Anderson acceleration (window ``window``, mixing ``mixing``)
   of the pass map on rho0^f (the only field the mechanics reads).

Each returns a :class:`StepRecord`.
"""

from __future__ import annotations

import time
from collections.abc import Callable
from dataclasses import dataclass, field

import numpy as np

from reference.fem.field import StepContext
from reference.fem.newton import NewtonError, newton
from reference.fem.linsolve import get_linear_solver

SOLVERS = ("staggered", "monolithic", "accelerated")


def transport_names(problem) -> tuple[str, ...]:
    """The blocks of the transport half of a split: every block but the displacement."""
    return tuple(n for n in problem.names if n != "u")


@dataclass
class StepRecord:
    """What one coupled step did (``converged``, ``iterations``: passes or Newton steps)."""

    solver: str
    converged: bool
    iterations: int
    residuals: list[float] = field(default_factory=list)     # coupled norm, per iteration
    wall: list[float] = field(default_factory=list)          # cumulative wall time, s
    rows: list[tuple[int, float, float]] = field(default_factory=list)  # (pass, |R_u|, wall)
    newton_per_pass: list[int] = field(default_factory=list)
    x: np.ndarray | None = None

    @property
    def contraction(self) -> float:
        """Per-iteration contraction of the coupled norm: least-squares slope of
        log ||R||_c against the iteration, over iterations >= 2 (the first carries the new
        load); nan with fewer than three points."""
        r = np.asarray(self.residuals[1:], dtype=float)
        r = r[r > 0]
        if r.size < 2:
            return float("nan")
        return float(np.exp(np.polyfit(np.arange(r.size), np.log(r), 1)[0]))

    def to_json(self) -> dict:
        return {"solver": self.solver, "converged": self.converged,
                "iterations": self.iterations, "residuals": self.residuals,
                "wall_s": self.wall[-1] if self.wall else 0.0, "contraction": self.contraction,
                "newton_per_pass": self.newton_per_pass,
                "rows": [list(r) for r in self.rows]}


class CoupledNorm:
    """||R||_c of the module docstring with the block scales frozen at construction."""

    def __init__(self, problem, scales: dict[str, float]):
        self.problem, self.scales = problem, scales

    def __call__(self, R: dict[str, np.ndarray]) -> float:
        return float(np.sqrt(sum((np.linalg.norm(R[b]) / self.scales[b]) ** 2 for b in R)))

    def flat(self, names: tuple[str, ...]) -> Callable[[np.ndarray], float]:
        sizes = [self.problem.layout.sizes[self.problem.names.index(n)] for n in names]
        cuts = np.cumsum(sizes)[:-1]

        def norm(r):
            return self({n: part for n, part in zip(names, np.split(r, cuts))})
        return norm


def _block_solve(problem, x, ctx, names, norm, *, rtol, atol, max_iter, linear_solve,
                 line_search=True, record=None, t0=None, p_index=0, residual=None,
                 jacobian=None):
    """Newton on the blocks ``names`` with the other blocks frozen; returns (x, iterations)."""
    idx = problem.layout.indices(names)
    base = x.copy()

    def full(xs):
        y = base.copy()
        y[idx] = xs
        return y

    res = residual or (lambda y: problem.residual(y, ctx, names))
    jac = jacobian or (lambda y: problem.jacobian(y, ctx, names, names))

    evaluated: dict[int, np.ndarray] = {}     # id(trial state) -> its residual

    def R(xs):
        r = np.concatenate([res(full(xs))[n] for n in names])
        if record is not None:
            evaluated.clear()
            evaluated[id(xs)] = r
        return r

    def cb(it, xs, r):
        if names == ("u",):
            # the accepted state is the last one evaluated, unless the line search fell
            # back to an earlier trial: only then is its residual computed again
            Ru = evaluated.get(id(xs))
            Ru = (problem.residual(full(xs), ctx, ("u",))["u"] if Ru is None else Ru).copy()
            Ru[problem.constrained["u"]] = 0.0
            record.rows.append((p_index, float(np.linalg.norm(Ru)),
                                time.perf_counter() - t0))

    out = newton(R, lambda xs: jac(full(xs)), x[idx], atol=atol, rtol=rtol,
                 max_iter=max_iter, linear_solve=linear_solve, line_search=line_search,
                 norm=norm.flat(names), callback=cb if record is not None else None,
                 fallback="best")
    return full(out.x), out.iterations


def round_off_floor(problem, x: np.ndarray, ctx: StepContext, norm: CoupledNorm) -> float:
    """100 eps || (|K| |x|)_b / S_b ||_c: the coupled norm's round-off floor at x (a
    residual assembled from terms of size |K| |x| cannot be resolved below eps times them;
    with kappa^f = 1 GPa this is what limits the mechanics block)."""
    K = problem.jacobian(x, ctx)
    v = abs(K) @ np.abs(x)
    parts = problem.layout.split(v)
    return 100.0 * np.finfo(float).eps * norm(parts)


def _start(problem, x0, ctx, linear_solver):
    scales = problem.residual_scales(x0, ctx)
    norm = CoupledNorm(problem, scales)
    solve = get_linear_solver(linear_solver) if isinstance(linear_solver, str) else linear_solver
    floor = round_off_floor(problem, x0, ctx, norm)
    return x0, norm, norm(problem.residual(x0, ctx)), solve, floor


def _end_pass(problem, x, ctx, norm, rec: StepRecord, t0: float, k: int, tol: float) -> bool:
    """Record pass k (coupled norm, cumulative wall time); True when it meets ``tol``."""
    r = norm(problem.residual(x, ctx))
    rec.residuals.append(r)
    rec.wall.append(time.perf_counter() - t0)
    rec.iterations = k
    rec.converged = r <= tol
    return rec.converged


def staggered(problem, x0: np.ndarray, ctx: StepContext, *, sweep: str = "MT",
              rtol: float = 1e-10, atol: float = 1e-14, max_passes: int = 50,
              newton_rtol: float = 1e-12, max_iter: int = 30,
              linear_solver="superlu", use_floor: bool = True) -> StepRecord:
    """The paper's staggered split for one step (module docstring). ``use_floor=False``
    keeps passing below the round-off floor (to measure the contraction per pass)."""
    if sweep not in ("MT", "TM"):
        raise ValueError(f"sweep must be 'MT' or 'TM', got {sweep!r}")
    t0 = time.perf_counter()
    x0, norm, r0, solve, floor = _start(problem, x0, ctx, linear_solver)
    atol = max(atol, floor) if use_floor else atol
    rec = StepRecord("staggered", False, 0, [r0], [0.0])
    tr = transport_names(problem)
    order = [("u",), tr] if sweep == "MT" else [tr, ("u",)]
    x = x0.copy()
    for k in range(1, max_passes + 1):
        n_newton = 0
        for names in order:
            x, it = _block_solve(problem, x, ctx, names, norm, rtol=newton_rtol,
                                 atol=floor, max_iter=max_iter, linear_solve=solve,
                                 record=rec, t0=t0, p_index=k)
            n_newton += it if names == ("u",) else 0
        rec.newton_per_pass.append(n_newton)
        if _end_pass(problem, x, ctx, norm, rec, t0, k, max(rtol * r0, atol)):
            break
    rec.x = x
    return rec


def monolithic(problem, x0: np.ndarray, ctx: StepContext, *, rtol: float = 1e-10,
               atol: float = 1e-14, max_iter: int = 30, linear_solver="superlu",
               line_search: bool = False, drop: tuple = (), fallback: str = "best") -> StepRecord:
    """Newton on the full block Jacobian; ``drop`` leaves coupling blocks out (controls)."""
    t0 = time.perf_counter()
    x0, norm, r0, solve, floor = _start(problem, x0, ctx, linear_solver)
    atol = max(atol, floor)
    rec = StepRecord("monolithic", False, 0, [], [])
    names = tuple(problem.names)

    def cb(it, xs, r):
        rec.residuals.append(r)
        rec.wall.append(time.perf_counter() - t0)

    try:
        out = newton(lambda x: np.concatenate([problem.residual(x, ctx)[n] for n in names]),
                     lambda x: problem.jacobian(x, ctx, names, names, drop=drop), x0,
                     atol=max(atol, rtol * r0), rtol=0.0, max_iter=max_iter,
                     linear_solve=solve, line_search=line_search, norm=norm.flat(names),
                     callback=cb, fallback=fallback)
        rec.converged, rec.iterations, rec.x = True, out.iterations, out.x
    except NewtonError as exc:
        rec.converged, rec.iterations = False, len(exc.history) - 1
        rec.x = None
    return rec


def accelerated(problem, x0: np.ndarray, ctx: StepContext, *, rtol: float = 1e-10,
                atol: float = 1e-14, max_passes: int = 50, window: int = 5,
                mixing: float = 1.0, beta: float = 1.0, fixed_stress: bool = True,
                newton_rtol: float = 1e-12, max_iter: int = 30,
                linear_solver="superlu") -> StepRecord:
    """Fixed-stress split with Anderson acceleration (module docstring).

    One pass: mechanics at fixed (rho0^f, p) -> transport at fixed u with the fixed-stress
    fluid law p^_fs(rho) = p^(u_k, rho_k) + beta L (rho - rho_k), L = -K^c theta / rho_k
    (``CoupledProblem.fixed_stress_slope``), then Anderson mixing of the map
    y_k = rho0^f -> G(y_k) over the last ``window`` differences (type II, Walker & Ni
    2011). At a fixed point rho = rho_k,
    so the converged state solves the unmodified equations.
    """
    t0 = time.perf_counter()
    x0, norm, r0, solve, floor = _start(problem, x0, ctx, linear_solver)
    atol = max(atol, floor)
    rec = StepRecord("accelerated", False, 0, [r0], [0.0])
    idx = problem.layout.indices(("rho0_f",))
    x = x0.copy()
    Y, Gs = [], []                       # iterates and their images, weighted
    for k in range(1, max_passes + 1):
        x, it = _block_solve(problem, x, ctx, ("u",), norm, rtol=newton_rtol,
                             atol=floor, max_iter=max_iter, linear_solve=solve,
                             record=rec, t0=t0, p_index=k)
        rec.newton_per_pass.append(it)
        y = x[idx].copy()
        if fixed_stress:
            fs = problem.fixed_stress(x, ctx, beta=beta)
            x, _ = _block_solve(problem, x, ctx, transport_names(problem), norm, rtol=newton_rtol,
                                atol=floor, max_iter=max_iter, linear_solve=solve,
                                residual=fs.residual, jacobian=fs.jacobian)
        else:
            x, _ = _block_solve(problem, x, ctx, transport_names(problem), norm, rtol=newton_rtol,
                                atol=floor, max_iter=max_iter, linear_solve=solve)
        g = x[idx].copy()
        Y.append(y)
        Gs.append(g)
        if len(Y) > window + 1:
            Y.pop(0)
            Gs.pop(0)
        if len(Y) >= 2:
            F = np.stack([gg - yy for gg, yy in zip(Gs, Y)], axis=1)
            dF = np.diff(F, axis=1)
            dG = np.diff(np.stack(Gs, axis=1), axis=1)
            gamma, *_ = np.linalg.lstsq(dF, F[:, -1], rcond=None)
            x[idx] = (Gs[-1] - dG @ gamma) - (1.0 - mixing) * (F[:, -1] - dF @ gamma)
        if _end_pass(problem, x, ctx, norm, rec, t0, k, max(rtol * r0, atol)):
            break
    rec.x = x
    return rec


def solve_step(solver: str, problem, x0, ctx, **options) -> StepRecord:
    """Dispatch by name ("staggered" | "monolithic" | "accelerated")."""
    if solver not in SOLVERS:
        raise ValueError(f"solver must be one of {SOLVERS}, got {solver!r}")
    return {"staggered": staggered, "monolithic": monolithic,
            "accelerated": accelerated}[solver](problem, x0, ctx, **options)
