"""Three solvers of one coupled time step, written against the block contract only.

All three solve the same discrete equations R(x) = 0 of a coupled problem
(``reference.coupling.problem``) for one step t_n -> t_{n+1}, and measure convergence by the
same coupled norm

    ||R||_c = sqrt( sum_b (||R_b|| / S_b)^2 ),

S_b the force scale of block b at the step's start (``CoupledProblem.residual_scales``), so
that blocks in different units weigh alike.

Stopping test (the same for the three solvers). Block b is converged when
||R_b|| / S_b <= tau_b with

    tau_b = max(rtol ||R(x0)||_c, atol, floor_b),

floor_b the round-off floor of block b (:func:`round_off_floor`: eps || (|K| |x|)_b || / S_b,
what representing x in double precision alone can change the residual by). A step is
converged when every block is: ||R||_tau = max_b ||R_b|| / (S_b tau_b) <= 1.

Why per block: with kappa^f = 1 GPa and D^f = 1e-14 s (Table ``parameters``) the fluid
content changes by ~1e-7 of itself in a step (5e-5 of 500 kg/m^3 on the constriction), so
the rho0_f block cannot be resolved below ~5e-9 of its scale S_rho (the flux) and p not
below ~1e-9 (kappa^f eps against p ~ 300 Pa), while the mechanics block can be resolved to
1e-14. One combined tolerance set by the largest floor (the previous test, with a floor of
100 eps |K| |x|, 200 times the measured noise) let the partitioned solvers stop with the
mechanics 1e-6 short of equilibrium, and an unconverged mechanics block moves the fluid
stress p = kappa^f (J^* - 1) by kappa^f times its volume error: the 24 Pa of 300 Pa by
which they differed from the monolithic solver. Consequence: "1e-10 of the first residual"
is met by the mechanics block (and by p where its floor allows); the rho0_f block stops at
its floor, ~1e-9 of the first coupled residual on the constriction.

Sub-solves (the blocks of a split) converge each of their blocks to ``inner`` tau_b (0.1:
one decade below the step's test, so that a pass's residual measures the coupling error,
not the sub-solve's), never below the floor.

1. :func:`staggered` -- the paper's operator split (section ``numericalimplementation``,
   Table ``resnorms``; register R17, scene note section 2.2): per *pass*, the mechanics at
   fixed reference concentrations (undrained: rho0^f and every other transport block
   fixed), then the transport blocks (``transport_names``) at fixed displacement, each by
   Newton. ``sweep="MT"`` (mechanics first, the order of the text of Table ``resnorms``) or
   ``"TM"`` (transport first, as in section ``numericalimplementation``). Records per pass
   the mechanics Newton rows (Euclidean residual norm over the free rows, N, and cumulative
   wall time: the quantities of Table ``resnorms``) and the coupled norm after the pass.
   ``frozen="current"`` holds the fluid stress p (the current concentration rho^f of the
   upper bound, p = h(rho0_sat / rho^f)) fixed in the mechanics step instead: the drained
   split, offered to measure that it is *not* the paper's (it diverges on the
   constriction: spectral radius 3.6e4 on 6 x 24, ``verification.bench_coupled``).
2. :func:`monolithic` -- Newton on the full block Jacobian (every coupling block); a step
   that does not decrease ||R||_tau is replaced by one pass of the split (the safeguard
   for the ``(cavitation)`` kink).
3. :func:`accelerated` -- the undrained split with a fixed-stress transport step on the
   *projected* fluid content (:class:`ProjectedFixedStress`), the unmodified transport to
   finish each pass, and Anderson acceleration of the pass map (see its docstring for why
   the projection is what makes it converge without drainage, and why near a bath
   Anderson does the work).

Each returns a :class:`StepRecord`.
"""

from __future__ import annotations

import time
from collections.abc import Callable
from dataclasses import dataclass, field

import numpy as np
import scipy.sparse as sp

from reference.fem.field import StepContext
from reference.coupling.blocksolve import coupled_linear_solver
from reference.fem.newton import NewtonError, newton

SOLVERS = ("staggered", "monolithic", "accelerated")
EPS = np.finfo(float).eps
FLOOR_FACTOR = 10.0
"""The round-off floor is FLOOR_FACTOR eps || |K| |x| ||: measured noise is 0.2-0.6 of
eps || |K| |x| || on the 6 x 24 constriction but exceeds it on 12 x 48 (the u block stalls
at 3.4 of it: the safeguarded Newton then rejects every step), so one decade of margin."""


def transport_names(problem) -> tuple[str, ...]:
    """The blocks of the transport half of a split (``CoupledProblem.transport_names``)."""
    return problem.transport_names


def mechanics_reads(problem) -> tuple[str, ...]:
    """The transport blocks the momentum balance depends on (its non-zero coupling blocks
    ``("u", b)``, ``CoupledProblem.pairs``): rho0_f for the upper bound (F^gf, ``(Pf)``),
    rho0_c with growth; none for the lower bound of ``(equalpr)`` without growth
    (``TissueModel.fluid_content_derivative`` is zero there)."""
    pairs = getattr(problem, "pairs", None)
    if pairs is None:
        from reference.coupling.problem import COUPLING_PAIRS as pairs
    reads = tuple(b for b in transport_names(problem) if ("u", b) in pairs)
    if problem.model.fluid != "upper":
        reads = tuple(b for b in reads if b != "rho0_f")
    return reads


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
    blocks: dict[str, float] = field(default_factory=dict)   # ||R_b|| / S_b at the end
    tolerances: dict[str, float] = field(default_factory=dict)   # tau_b
    notes: list[str] = field(default_factory=list)
    x: np.ndarray | None = None

    @property
    def pass_start(self) -> list[float]:
        """The mechanics residual at the start of each pass (the first row of each pass:
        the quantity whose per-pass decrease Table ``resnorms`` shows)."""
        first: dict[int, float] = {}
        for k, r, _ in self.rows:
            first.setdefault(k, r)
        return [first[k] for k in sorted(first)]

    @property
    def contraction(self) -> float:
        """Per-iteration contraction: for the partitioned solvers the least-squares slope of
        log |R_u| at the start of passes >= 2 (pass 1 carries the new load; Table
        ``resnorms``: 5.308e-6, 5.186e-6, ... is 0.977 per pass); for Newton the same
        slope of the coupled norm over iterations >= 1. nan with fewer than two points."""
        r = np.asarray(self.pass_start[1:] if self.rows else self.residuals[1:], dtype=float)
        r = r[r > 0]
        if r.size < 2:
            return float("nan")
        return float(np.exp(np.polyfit(np.arange(r.size), np.log(r), 1)[0]))

    def to_json(self) -> dict:
        return {"solver": self.solver, "converged": self.converged,
                "iterations": self.iterations, "residuals": self.residuals,
                "wall_s": self.wall[-1] if self.wall else 0.0, "contraction": self.contraction,
                "newton_per_pass": self.newton_per_pass, "pass_start": self.pass_start,
                "blocks": self.blocks, "tolerances": self.tolerances, "notes": self.notes,
                "rows": [list(r) for r in self.rows]}


class CoupledNorm:
    """||R||_c of the module docstring with the block scales frozen at construction."""

    def __init__(self, problem, scales: dict[str, float]):
        self.problem, self.scales = problem, scales

    def __call__(self, R: dict[str, np.ndarray]) -> float:
        return float(np.sqrt(sum((np.linalg.norm(R[b]) / self.scales[b]) ** 2 for b in R)))

    def blocks(self, R: dict[str, np.ndarray]) -> dict[str, float]:
        return {b: float(np.linalg.norm(R[b]) / self.scales[b]) for b in R}

    def weighted(self, tau: dict[str, float]) -> BlockTest:
        """||R||_tau = max_b ||R_b|| / (S_b tau_b) (<= 1: every block converged)."""
        return BlockTest(self.problem, {b: self.scales[b] * tau[b] for b in self.scales})

    def flat(self, names: tuple[str, ...]) -> Callable[[np.ndarray], float]:
        sizes = [self.problem.layout.sizes[self.problem.names.index(n)] for n in names]
        cuts = np.cumsum(sizes)[:-1]

        def norm(r):
            return self({n: part for n, part in zip(names, np.split(r, cuts))})
        return norm


class BlockTest(CoupledNorm):
    """max_b ||R_b|| / T_b: <= 1 when every block is within its tolerance T_b."""

    def __call__(self, R: dict[str, np.ndarray]) -> float:
        return float(max(np.linalg.norm(R[b]) / self.scales[b] for b in R))


def round_off_floor(problem, x: np.ndarray, ctx: StepContext, norm: CoupledNorm,
                    K=None) -> dict[str, float]:
    """Per block, FLOOR_FACTOR eps || (|K| |x|)_b || / S_b: the round-off floor of block b.

    Why: x is held in double precision, so every unknown is known only to eps |x_j|; to
    first order the residual cannot be resolved below sum_j |K_ij| eps |x_j| (|K| |x|, the
    size of the terms whose cancellation is the residual: with kappa^f = 1 GPa, the fluid
    stress kappa^f (J^* - 1) of terms of size kappa^f; the rate (rho0^f - rho0^f_n) / dt of
    terms of size rho0^f / dt). Measured on the constriction step (6 x 24, t = 0.5 -> 0.6 s):
    perturbing x by one unit in the last place moves each block by 0.45-0.6 of this bound,
    and Newton continued past convergence stays at 0.2-0.4 of it (the previous floor,
    100 times this, was 200 times the noise), so no smaller residual can be asked for.
    ``K``: the Jacobian at x if already assembled (the solvers pass the one their first
    iteration needs anyway, so the floor costs one product instead of an assembly)."""
    if K is None:
        K = problem.jacobian(x, ctx)
    v = abs(K) @ np.abs(x)
    parts = problem.layout.split(v)
    return {b: float(FLOOR_FACTOR * EPS * np.linalg.norm(parts[b]) / norm.scales[b])
            for b in problem.names}


@dataclass
class _Step:
    """What every solver sets up at the step's start."""

    norm: CoupledNorm          # the coupled norm ||.||_c
    r0: float                  # ||R(x0)||_c
    tau: dict[str, float]      # per-block tolerance (module docstring)
    floor: dict[str, float]
    solve: Callable
    K0: object                 # the full Jacobian at x0
    x0: np.ndarray
    R0: dict | None = None     # the residual at x0
    C0: object = None          # the fixed-stress coupling at x0 (block linear solvers)

    def newton_step(self, K, C, rhs: np.ndarray) -> np.ndarray:
        """K dx = rhs for the whole coupled Jacobian K; C (the fixed-stress coupling of
        the state K was assembled at) goes to a solver that takes it
        (``reference.coupling.blocksolve.BlockSolver``)."""
        if getattr(self.solve, "wants_fixed_stress", False):
            return self.solve(K, rhs, fixed_stress=C)
        return self.solve(K, rhs)

    def inner(self, names, factor: float) -> BlockTest:
        """The norm an inner Newton solve of the blocks ``names`` stops at (<= 1): each of
        its blocks to ``factor`` tau_b, but never below its floor."""
        t = {b: max(factor * self.tau[b], self.floor[b]) for b in self.tau}
        return self.norm.weighted(t)

    def jacobian(self, problem, ctx, names):
        """problem.jacobian restricted to ``names``, taken from K0 at x0 (no assembly)."""
        idx = problem.layout.indices(names)
        K0 = self.K0

        def jac(y):
            if np.array_equal(y, self.x0):
                return K0[idx][:, idx].tocsr()
            return problem.jacobian(y, ctx, names, names)
        return jac


def _start(problem, x0, ctx, linear_solver, rtol, atol) -> _Step:
    problem.check_rigid_motions()            # a free rigid motion: a singular tangent
    solve = coupled_linear_solver(linear_solver, problem)
    fs = {} if getattr(solve, "wants_fixed_stress", False) else None
    K0 = (problem.jacobian(x0, ctx) if fs is None
          else problem.jacobian(x0, ctx, fixed_stress_out=fs))
    R0: dict = {}                                # R(x0), from the scales' pass
    scales = problem.residual_scales(x0, ctx, K=K0, residual_out=R0)  # floors from K0
    norm = CoupledNorm(problem, scales)
    floor = round_off_floor(problem, x0, ctx, norm, K0)
    r0 = norm(R0)
    tau = {b: max(rtol * r0, atol, floor[b]) for b in problem.names}
    return _Step(norm, r0, tau, floor, solve, K0, x0.copy(), R0,
                 None if fs is None else fs.get("C"))


def _block_solve(problem, x, ctx, names, norm, *, max_iter, linear_solve,
                 line_search=True, record=None, t0=None, p_index=0, residual=None,
                 jacobian=None):
    """Newton on the blocks ``names`` with the other blocks frozen, until ``norm`` (an
    ||.||_tau of the inner tolerances) <= 1; returns (x, iterations)."""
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

    out = newton(R, lambda xs: jac(full(xs)), x[idx], atol=1.0, rtol=0.0,
                 max_iter=max_iter, linear_solve=linear_solve, line_search=line_search,
                 norm=norm.flat(names), callback=cb if record is not None else None,
                 fallback="best")
    return full(out.x), out.iterations


def _end_pass(problem, x, ctx, st: _Step, rec: StepRecord, t0: float, k: int) -> bool:
    """Record pass k (coupled norm, per-block residuals, cumulative wall time); True when
    every block meets its tolerance."""
    R = problem.residual(x, ctx)
    rec.residuals.append(st.norm(R))
    rec.blocks = st.norm.blocks(R)
    rec.wall.append(time.perf_counter() - t0)
    rec.iterations = k
    rec.converged = st.norm.weighted(st.tau)(R) <= 1.0
    return rec.converged


class _FrozenStress:
    """The mechanics step of the drained split (``staggered(frozen="current")``): unknowns
    (u, rho0^f), equations (R_u, R_p) at fixed p, i.e. the fluid content follows the
    deformation so that the projected fluid stress, hence (upper bound) the current
    concentration rho^f = rho0_sat / J^*, stays fixed. On the p-Dirichlet dofs (the bath)
    R_p does not involve rho0^f; there rho0^f is held at its value."""

    def __init__(self, problem, ctx, x):
        self.pb, self.ctx = problem, ctx
        self.d = problem.constrained["p"]
        self.rho_k = problem.layout.split(x)["rho0_f"][self.d].copy()
        self.k = problem.dirichlet_scale("rho0_f", ctx)

    def residual(self, y):
        R = self.pb.residual(y, self.ctx, ("u", "p"))
        Rp = R["p"].copy()
        Rp[self.d] = self.k * (self.pb.layout.split(y)["rho0_f"][self.d] - self.rho_k)
        return {"u": R["u"], "rho0_f": Rp}

    def jacobian(self, y):
        K = self.pb.jacobian(y, self.ctx, ("u", "p"), ("u", "rho0_f")).tolil()
        nu = self.pb.layout.sizes[0]
        for j in self.d:
            K[nu + j, :] = 0.0
            K[nu + j, nu + j] = self.k
        return K.tocsr()


def staggered(problem, x0: np.ndarray, ctx: StepContext, *, sweep: str = "MT",
              frozen: str = "reference", rtol: float = 1e-10, atol: float = 0.0,
              max_passes: int = 50, inner: float = 0.1, max_iter: int = 30,
              linear_solver="superlu", newton_rtol: float | None = None) -> StepRecord:
    """The paper's staggered split for one step (module docstring).

    ``frozen``: ``"reference"`` (the paper's: mechanics at fixed rho0^f and every other
    transport block) or ``"current"`` (mechanics at fixed fluid stress p, the drained
    split; upper bound only). ``inner``: each sub-solve converges its blocks to
    ``inner`` tau_b (or their floor), one decade below the step's test so that the pass
    residual measures the coupling error, not the sub-solves'. ``newton_rtol`` is
    accepted for backward compatibility and ignored."""
    if sweep not in ("MT", "TM"):
        raise ValueError(f"sweep must be 'MT' or 'TM', got {sweep!r}")
    if frozen not in ("reference", "current"):
        raise ValueError(f"frozen must be 'reference' or 'current', got {frozen!r}")
    if frozen == "current" and problem.model.fluid != "upper":
        raise ValueError("frozen='current' (fixed p) needs the upper bound: the lower "
                         "bound's p does not depend on the fluid content")
    t0 = time.perf_counter()
    st = _start(problem, x0, ctx, linear_solver, rtol, atol)
    rec = StepRecord("staggered", False, 0, [st.r0], [0.0], tolerances=st.tau)
    tr = transport_names(problem)
    order = [("u",), tr] if sweep == "MT" else [tr, ("u",)]
    x = x0.copy()
    try:
        _staggered_passes(problem, x, ctx, st, rec, t0, order, frozen, inner, max_iter,
                          max_passes)
    except NewtonError as exc:
        rec.notes.append(f"pass {rec.iterations + 1}: {exc}")
        rec.converged = False
    return rec


def _staggered_passes(problem, x, ctx, st, rec, t0, order, frozen, inner, max_iter,
                      max_passes):
    for k in range(1, max_passes + 1):
        n_newton = 0
        for names in order:
            if names == ("u",) and frozen == "current":
                Ru = problem.residual(x, ctx, ("u",))["u"]
                Ru[problem.constrained["u"]] = 0.0
                rec.rows.append((k, float(np.linalg.norm(Ru)), time.perf_counter() - t0))
                fs = _FrozenStress(problem, ctx, x)
                t = st.inner(("u", "p"), inner).scales      # its rows are R_u and R_p
                rows = BlockTest(problem, {**t, "rho0_f": t["p"]})
                x, it = _block_solve(problem, x, ctx, ("u", "rho0_f"), rows, max_iter=max_iter,
                                     linear_solve=st.solve, residual=fs.residual,
                                     jacobian=fs.jacobian)
            else:
                jac = st.jacobian(problem, ctx, names) if k == 1 else None
                x, it = _block_solve(problem, x, ctx, names, st.inner(names, inner),
                                     max_iter=max_iter, linear_solve=st.solve,
                                     record=rec, t0=t0, p_index=k, jacobian=jac)
            n_newton += it if names == ("u",) else 0
        rec.newton_per_pass.append(n_newton)
        rec.x = x
        if _end_pass(problem, x, ctx, st, rec, t0, k):
            break


def monolithic(problem, x0: np.ndarray, ctx: StepContext, *, rtol: float = 1e-10,
               atol: float = 0.0, max_iter: int = 30, linear_solver="superlu",
               line_search: bool = False, drop: tuple = (), safeguard: str | None = "split",
               fallback: str = "best", beta: float = 1.0,
               stall: int | None = 8) -> StepRecord:
    """Newton on the full block Jacobian, safeguarded by the split at the cavitation kink.

    Each iteration solves K dx = -R (K: every block, ``drop`` leaves coupling blocks out,
    as negative controls). A step is accepted when it decreases ||R||_tau (the max over
    blocks of ||R_b|| / (S_b tau_b), so that blocks already at their round-off floor do not
    decide) or meets the test. Otherwise, with ``safeguard="split"`` (default), the
    iteration is one pass of the split of :func:`accelerated` from the current state
    (undrained mechanics, projected fixed-stress transport, unmodified transport), whose
    sub-problems meet the kink one field at a time (the mechanics through J at fixed
    rho0^f, the fluid through rho0^f at fixed u); Newton resumes from its result. If that
    pass fails too, the Newton step is taken.
    ``safeguard=None`` accepts every full step (plain Newton; ``line_search`` halves a step
    that does not decrease ||R||_tau, up to 12 times); an inadmissible trial (inverted
    element, rho0^f <= 0) is always halved. ``fallback`` is accepted for backward
    compatibility and ignored. ``stall``: give up (not converged) when ||R||_tau has not
    fallen below its best value for ``stall`` iterations (None: run to ``max_iter``); a
    step that is not going to converge then costs a quarter of the iterations before
    ``march`` cuts dt (measured on the 12 x 48 constriction: failed attempts of 30
    iterations took 40-70 s each, three quarters of the run). ``linear_solver``: a name of
    ``reference.fem.linsolve``'s registry, a callable, or ``"block"``
    (``reference.coupling.blocksolve``: FGMRES with the fixed-stress block preconditioner,
    for 3D meshes; each Jacobian is then assembled with its fixed-stress coupling, and the
    factorizations the solver keeps are dropped after a split pass).

    Why: with ``(cavitation)`` the fluid stress h(J^*) has a kink at J^* = 1 where its slope
    jumps from kappa^f = 1 GPa to 0 (register R4). On the constriction the solution has
    quadrature points within 1e-8 of the kink (46 of 576 on 6 x 24 at t = 0.6 s), so
    Newton's linear model is wrong by kappa^f times the distance a step carries a point
    across it: from the state at t = 0.5 s plain Newton two-cycles (residual 1e2 <-> 1e-2,
    growing), and a line search crawls. Measured: Newton converges in 2-3 iterations from
    states within 1e-4 of the solution (coupled residual ~2e-2), not from 1e-2; one pass of
    the split brings the state to ~1e-6. ``iterations`` counts every coupled iteration:
    Newton steps tried (accepted or not) and split passes; ``notes`` says which.
    Limitation (measured): on the 3D cylinder (3840 hexahedra) the first step from rest
    with cavitation on fails with every solver -- the split's own mechanics Newton stalls
    (residual ~3e8 times its tolerance after 30 iterations); ``march`` then cuts dt.
    """
    if safeguard not in ("split", None):
        raise ValueError(f"safeguard must be 'split' or None, got {safeguard!r}")
    t0 = time.perf_counter()
    st = _start(problem, x0, ctx, linear_solver, rtol, atol)
    rec = StepRecord("monolithic", False, 0, [], [], tolerances=st.tau)
    names = tuple(problem.names)
    test = st.norm.weighted(st.tau)

    wants_fs = getattr(st.solve, "wants_fixed_stress", False)

    def jacobian(x):
        """(K, C): the Jacobian at x and, for a block solver, its fixed-stress coupling."""
        if not drop and np.array_equal(x, st.x0):
            return st.K0, st.C0
        if not wants_fs:
            return problem.jacobian(x, ctx, names, names, drop=drop), None
        fs: dict = {}
        K = problem.jacobian(x, ctx, names, names, drop=drop, fixed_stress_out=fs)
        return K, fs.get("C")

    def evaluate(x):
        """(R as a dict, ||R||_tau), or (None, inf) on an inadmissible state."""
        if st.R0 is not None and x is x0:           # computed by _start
            R = {b: v.copy() for b, v in st.R0.items()}
            w = test(R)
            return (R, w) if np.isfinite(w) else (None, np.inf)
        try:
            R = problem.residual(x, ctx)
        except (ValueError, FloatingPointError):
            return None, np.inf
        w = test(R)
        return (R, w) if np.isfinite(w) else (None, np.inf)

    def log(R):
        rec.residuals.append(st.norm(R))
        rec.blocks = st.norm.blocks(R)
        rec.wall.append(time.perf_counter() - t0)

    R, w = evaluate(x0)
    x = x0.copy()
    if R is None:
        rec.x = None
        return rec
    log(R)
    best, best_it = w, 0
    for it in range(1, max_iter + 1):
        if w <= 1.0:
            rec.converged = True
            break
        if w < best:
            best, best_it = w, it - 1
        if stall is not None and it - 1 - best_it >= stall:
            rec.notes.append(f"{it - 1}: stalled (no decrease of ||R||_tau below "
                             f"{best:.2e} in {stall} iterations)")
            break
        rec.iterations = it
        dx = st.newton_step(*jacobian(x), -np.concatenate([R[n] for n in names]))
        xt, Rt, wt, alpha = None, None, np.inf, 1.0
        if np.all(np.isfinite(dx)):
            for j in range(13):          # halvings: of an inadmissible step always, of a
                alpha = 0.5 ** j         # non-decreasing one with line_search
                xt = x + alpha * dx
                Rt, wt = evaluate(xt)
                if Rt is not None and (wt < w or wt <= 1.0 or not line_search):
                    break
        xs = None
        if Rt is None or not (wt < w or wt <= 1.0 or safeguard is None):
            if safeguard == "split":
                try:
                    xs, _, _ = _split_pass(problem, x, ctx, st, None, t0, it, beta=beta,
                                           fixed_stress="projected", finish=True,
                                           inner=0.1, max_iter=30)
                    Rs, ws = evaluate(xs)
                    xs = xs if Rs is not None else None
                except (NewtonError, ValueError) as exc:
                    rec.notes.append(f"{it}: split pass failed ({exc})")
        if xs is not None:
            rec.notes.append(f"{it}: split pass (the Newton step gave ||R||_tau = "
                             f"{wt:.2e} from {w:.2e})")
            x, R, w = xs, Rs, ws
            # a pass moves the state by a whole step: factorizations a block solver kept
            # for the Jacobian of the last iterate no longer precondition the next one
            getattr(st.solve, "forget", lambda: None)()
        elif Rt is not None:
            x, R, w = xt, Rt, wt
            rec.notes.append(f"{it}: Newton" + (f" (step {alpha:g})" if alpha < 1 else ""))
        else:
            rec.notes.append(f"{it}: inadmissible Newton step and no safeguard")
            break
        log(R)
    else:
        rec.converged = w <= 1.0
    rec.converged = bool(w <= 1.0)
    rec.x = x if rec.converged else None
    return rec


class ProjectedFixedStress:
    """The transport step of :func:`accelerated`: the transport blocks at fixed u with the
    fluid stress of the projected fixed-stress law

        p^_fs(rho) = p^(u, rho) + c (Pm[rho - rho_k]),   c = M^2 / (M + beta K),

    M = -dp^/drho0^f (the fluid's own slope at fixed F: kappa^f J^* / rho0^f for the upper
    bound, 0 on the cavitated branch and for the lower bound), K = K^c theta / rho0^f (the
    solid's drained bulk modulus K^c = (1/9) 1 : A^c : 1 at Fbar, in the same units), Pm the
    F-bar projection of the dilatation (``MechanicsAssembler.Pm``: the element mean for Q1),
    all at the state x_k after the mechanics step. On the projected part of a change of
    fluid content the fluid stress responds with the series slope M K / (M + beta K) (fluid
    and drained solid in series: the mechanics will relax it), on the rest with the
    fluid's own slope M (the projected dilatation cannot follow a fluid content that varies
    inside an element, so the mechanics cannot relax it). At rho = rho_k the correction
    vanishes: a fixed point solves the unmodified equations. The transport residual is the
    problem's own (every transport block) plus the correction on the p rows."""

    def __init__(self, problem, ctx, x, beta: float = 1.0):
        self.pb, self.ctx = problem, ctx
        self.names = transport_names(problem)
        a = problem.asm
        self.rho_k = problem.layout.split(x)["rho0_f"].copy()
        M, K = problem.fluid_slopes(x, beta=beta)
        with np.errstate(invalid="ignore", divide="ignore"):
            self.c = np.where(M > 0, M * M / (M + K), 0.0)
        Pm = a.Pm if a.Pm is not None else np.broadcast_to(np.eye(a.w.shape[1]),
                                                           a.w.shape + a.w.shape[1:])
        PN = np.einsum("eqr,erb->eqb", Pm, a.N)                   # Pm applied to N_b
        Ke = -np.einsum("eq,eqa,eqb->eab", a.w * self.c, a.N, PN)
        n = problem.n_scalar
        rows = np.repeat(problem.sdofs, problem.sdofs.shape[1], axis=1).ravel()
        cols = np.tile(problem.sdofs, (1, problem.sdofs.shape[1])).ravel()
        C = sp.csr_matrix((Ke.ravel(), (rows, cols)), shape=(n, n))
        # rows left with the fluid's own slope: the replaced p rows, and the bath's, where
        # p is held: the drained solid cannot relax a stress the bath fixes
        d = np.union1d(problem.constrained["p"], problem.bath)
        if d.size:
            mask = np.ones(n)
            mask[d] = 0.0
            C = sp.diags(mask) @ C
        self.C = C.tocsr()               # dR_p^fs/drho0^f - dR_p/drho0^f, (n, n)
        nb = len(self.names)
        i, j = self.names.index("p"), self.names.index("rho0_f")
        blocks = [[None] * nb for _ in range(nb)]
        blocks[i][j] = self.C
        for b in range(nb):
            if blocks[b][b] is None:
                blocks[b][b] = sp.csr_matrix((n, n))
        self.C_full = sp.bmat(blocks, format="csr")

    def residual(self, y):
        R = self.pb.residual(y, self.ctx, self.names)
        d_rho = self.pb.layout.split(y)["rho0_f"] - self.rho_k
        R["p"] = R["p"] + self.C @ d_rho
        return R

    def jacobian(self, y):
        return (self.pb.jacobian(y, self.ctx, self.names, self.names) + self.C_full).tocsr()


def accelerated(problem, x0: np.ndarray, ctx: StepContext, *, rtol: float = 1e-10,
                atol: float = 0.0, max_passes: int = 50, window: int = 5,
                mixing: float = 1.0, beta: float = 1.0, fixed_stress="projected",
                anderson_on: tuple[str, ...] | None = None, inner: float = 0.1,
                finish: bool = True,
                max_iter: int = 30, linear_solver="superlu",
                newton_rtol: float | None = None) -> StepRecord:
    """Undrained split + projected fixed-stress transport + Anderson acceleration.

    One pass: (1) the mechanics at fixed transport blocks (undrained, as
    :func:`staggered`); (2) the transport blocks at fixed u with the fluid stress of
    :class:`ProjectedFixedStress`: its rho0^f (and the other blocks the mechanics reads)
    is the image G(y) of the pass map; (3) with ``finish`` (default) the unmodified
    transport at fixed u from there (1-2 Newton steps of the scalar blocks); the
    convergence test is made on this state, which is the one returned; (4) Anderson mixing
    (type II, Walker & Ni 2011; for mixing 1 the same iterates as IQN-ILS, Degroote et al.
    2009) of y -> G(y) on the blocks the mechanics reads (``mechanics_reads``: rho0_f for
    the upper bound, plus rho0_c with growth), each weighted by 1/``problem.resolution``,
    over the last ``window`` differences, with ``mixing`` (1: no damping), gives the next
    pass's y.

    Why (3): the fixed-stress state solves R_p only up to c Pm[rho - rho_k], and with
    c ~ kappa^f / rho0^f = 2e6 Pa m^3/kg a change of rho0^f by 1e-13 kg/m^3 (two units in
    the last place of 500) already exceeds the p block's tolerance; without (3) the test
    waits for pass-to-pass round-off of rho0^f to die out (5 passes on the constriction
    step instead of 2).

    Why the projection (measured on the constriction, 6 x 24, step 0.5 -> 0.6 s, without
    the bath, i.e. no drainage; spectral radius of the linearised pass map): the undrained
    split alone contracts by 0.34 per pass (the fluid stress in the transport step at
    fixed u responds with the fluid's stiff slope, while the mechanics then relaxes the
    element-mean dilatation with the solid's soft one); the pointwise fixed-stress law of
    ``CoupledProblem.fixed_stress`` (slope -K^c theta/rho on every change of fluid content)
    diverges: the F-bar dilatation is one value per element, so a fluid content that varies
    inside an element cannot be followed by the mechanics and keeps the fluid's slope
    kappa^f; treating it as soft is wrong by kappa^f / K^c = 5e4. With the projected law the
    radius is 1.4e-6 and the step takes 2 passes.

    With the bath (``CoupledProblem.bath``: p held on the top and lateral faces, the fluid
    drains) the slow mode is the drainage boundary layer, thinner than an element
    (sqrt(D_eff dt) = 45 um against h = 94 um): the fixed stress is not applied on the
    bath's rows (where p is held, a drained response of the element mean would empty the
    element in one pass: measured divergence), and the element-mean law cannot anticipate
    a sub-element layer, so the projected law contracts no faster than the undrained split
    (radius 0.724 vs 0.716 on 6 x 24); Anderson then does the work: 7 passes (the undrained
    split with Anderson: 8; the paper's split: 23).

    Options and defaults: ``fixed_stress`` ``"projected"`` (default), ``"pointwise"`` (the
    problem's ``fixed_stress``, kept as the measured control) or ``None`` (the plain
    undrained split, Anderson-accelerated); ``beta = 1`` scales K (the solid's bulk
    modulus; the series slope makes the step exact for a single element-mean mode);
    ``window = 5`` (0 turns Anderson off), ``mixing = 1`` (undamped);
    ``anderson_on`` (default :func:`mechanics_reads`); ``finish = True``; ``inner = 0.1``.
    Measured with ``verification.bench_coupled`` (bathed constriction, 6 x 24,
    0.5 -> 0.6 s): 7 passes; the weak (lower-bound) step: 1 pass.
    """
    if fixed_stress not in ("projected", "pointwise", None, False):
        raise ValueError(f"fixed_stress must be 'projected', 'pointwise' or None, "
                         f"got {fixed_stress!r}")
    t0 = time.perf_counter()
    st = _start(problem, x0, ctx, linear_solver, rtol, atol)
    rec = StepRecord("accelerated", False, 0, [st.r0], [0.0], tolerances=st.tau)
    on = mechanics_reads(problem) if anderson_on is None else tuple(anderson_on)
    idx = problem.layout.indices(on) if on else np.zeros(0, dtype=int)
    wgt = (np.concatenate([np.full(problem.layout.sizes[problem.names.index(b)],
                                   1.0 / problem.resolution[b]) for b in on])
           if on else np.zeros(0))
    x = x0.copy()
    Y, Gs = [], []                       # iterates and their images, weighted
    for k in range(1, max_passes + 1):
        y_raw = x[idx].copy()
        try:
            x, g_raw, it = _split_pass(problem, x, ctx, st, rec, t0, k, beta=beta,
                                       fixed_stress=fixed_stress, finish=finish,
                                       inner=inner, max_iter=max_iter, on=on)
        except NewtonError as exc:
            rec.notes.append(f"pass {k}: {exc}")
            rec.converged = False
            break
        rec.newton_per_pass.append(it)
        if _end_pass(problem, x, ctx, st, rec, t0, k):
            break
        if not on:
            continue
        x[idx] = g_raw                   # the map's image G(y), unless mixed below
        y, g = y_raw * wgt, g_raw * wgt
        Y.append(y)
        Gs.append(g)
        if len(Y) > window + 1:
            Y.pop(0)
            Gs.pop(0)
        if len(Y) >= 2 and window > 0:
            F = np.stack([gg - yy for gg, yy in zip(Gs, Y)], axis=1)
            dF = np.diff(F, axis=1)
            dG = np.diff(np.stack(Gs, axis=1), axis=1)
            gamma, *_ = np.linalg.lstsq(dF, F[:, -1], rcond=None)
            mixed = (Gs[-1] - dG @ gamma) - (1.0 - mixing) * (F[:, -1] - dF @ gamma)
            x[idx] = mixed / wgt
        elif mixing != 1.0:
            x[idx] = (mixing * g + (1.0 - mixing) * y) / wgt
    rec.x = x
    return rec


def _split_pass(problem, x, ctx, st: _Step, rec, t0, k, *, beta, fixed_stress, finish,
                inner, max_iter, on=None):
    """One pass of :func:`accelerated` without the mixing: mechanics at fixed transport
    blocks, fixed-stress transport (its state's blocks ``on`` are the map's image), then
    with ``finish`` the unmodified transport. Returns (state, image of the blocks ``on``,
    mechanics Newton steps)."""
    on = mechanics_reads(problem) if on is None else on
    idx = problem.layout.indices(on) if on else np.zeros(0, dtype=int)
    tr = transport_names(problem)
    jac = st.jacobian(problem, ctx, ("u",)) if np.array_equal(x, st.x0) else None
    x, it = _block_solve(problem, x, ctx, ("u",), st.inner(("u",), inner),
                         max_iter=max_iter, linear_solve=st.solve, record=rec, t0=t0,
                         p_index=k, jacobian=jac)
    tnorm = st.inner(tr, inner)
    fs = None
    if fixed_stress == "projected" and problem.model.fluid == "upper":
        fs = ProjectedFixedStress(problem, ctx, x, beta=beta)
    elif fixed_stress == "pointwise":
        fs = problem.fixed_stress(x, ctx, beta=beta)
    if fs is not None:
        x, _ = _block_solve(problem, x, ctx, tr, tnorm, max_iter=max_iter,
                            linear_solve=st.solve, residual=fs.residual, jacobian=fs.jacobian)
        g_raw = x[idx].copy()
    if fs is None or finish:
        x, it_t = _block_solve(problem, x, ctx, tr, tnorm, max_iter=max_iter,
                               linear_solve=st.solve)
        if rec is not None and fs is not None:
            rec.notes.append(f"pass {k}: {it_t} Newton steps of the unmodified transport")
    if fs is None:
        g_raw = x[idx].copy()
    return x, g_raw, it


def solve_step(solver: str, problem, x0, ctx, **options) -> StepRecord:
    """Dispatch by name ("staggered" | "monolithic" | "accelerated")."""
    if solver not in SOLVERS:
        raise ValueError(f"solver must be one of {SOLVERS}, got {solver!r}")
    return {"staggered": staggered, "monolithic": monolithic,
            "accelerated": accelerated}[solver](problem, x0, ctx, **options)
