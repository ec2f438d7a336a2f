r"""Confined compression: the linear biphasic limit of the coupled upper bound.

The limit
---------
The coupled problem of ``reference.coupling.problem`` (u, rho0^f, p on Omega_0) with the
upper bound, in the small-strain limit and kappa^f -> infinity, is the linear biphasic
theory of :mod:`verification.biphasic`: momentum ``(linearmombalance)`` with
P = P^c + P^f, P^f = J h F^-T, h = kappa^f (J^* - 1) of ``(Pf)`` (reading R3); the fluid
balance ``(massbalance1)`` d rho0^f/dt = -DIV M^f with the flux of ``(fluidflux)``,
M^f = D^f J GRAD p; p the projection of h. Linearised about the rest state (rho0^f =
rho0^f_sat = rho, F = 1), with eps = du/dz, r = (rho0^f - rho)/rho, sigma the (uniform)
total stress:

    sigma = H_A eps + p,     p = kappa^f (eps - r),     dr/dt = -(D^f/rho) d^2p/dz^2,

i.e. consolidation with permeability k = D^f / rho^f_ini (m^4/(N s)) and aggregate
modulus H_A = A_zzzz of the network at F = 1 (``biphasic.network_aggregate_modulus(2)``,
22284.98 Pa, register note N3). With finite kappa^f it is exactly consolidation with a
compressible pore fluid, du/dt = beta c d^2u/dz^2 + (beta/kappa^f) z dsigma/dt,
c = H_A k, beta = kappa^f / (kappa^f + H_A): in creep the top displacement is
u_top(t) = -(q h/H_A) (1 - beta) + beta u_series(beta t) (:func:`creep_series`); beta -> 1
is the series of ``biphasic``. With kappa^f = 1 GPa, 1 - beta = 2.2e-5.

The column
----------
Axisymmetric, 0 <= R <= a, 0 <= Z <= h, one element across the radius and ``n_z`` along
it. The confined column is 1D: u_r = 0 on R = 0 and on R = a (frictionless confining
walls) makes every field independent of R, which one element represents exactly (the
fields are functions of Z times sum_a N_a(R) = 1). u_z = 0 and no flux (natural) at the
base Z = 0. The top Z = h is loaded -- creep: a dead compressive traction q (``Load``)
from t = 0+; relaxation: u_z(h, t) = -eps0 h min(t, t0)/t0 -- and drained (below).
Material: Table ``parameters`` (TENDON: D^f = 1e-14 s, kappa^f = 1 GPa, the WLC network),
rho0^c = rho0^c_ini = rho0^f_sat = rho0^f(0) = 500 kg/m^3, so k = 2e-17 m^4/(N s). The
height is chosen for tau = h^2 / (H_A k) = 100 s: h = 6.676 um (a = h / 8; the radius
does not enter the 1D solution).

Cavitation: the model uses ``cavitation=False``. Under compression J^* <= 1 everywhere,
so the cavitation branch of ``(cavitation)`` is inactive in the solution; but the state at
rest sits exactly on the kink J^* = 1, where the Newton tangent is one-sided (the
monolithic Newton two-cycles there, ``reference.coupling.solvers``). Without the switch
h = kappa^f (J^* - 1) is smooth on both sides, the solution is unchanged, and Newton
converges in 2-3 iterations from rest. It also makes the tension run of the load pair
below the same smooth law.

The drained face (why not a Dirichlet condition on p)
-----------------------------------------------------
The bath of section ``curr-ref-mb`` imposed as a Dirichlet condition p = 0 on the top
face (as ``verification.constriction`` does) replaces the *projection* rows R_p of the
face nodes but leaves their fluid-balance rows R_rho in place, with the natural boundary
term q_N = 0: the face is impermeable (measured: Q1, n_z = 8, kappa^f = 1e4 Pa, creep to
t = 2 tau: the total fluid mass changes by 3e-16 of itself and u_top stays at the
undrained -0.69 q h / H_A; drained theory: -> -1). A drained face needs p = 0 with the
face's fluid-balance rows released (the outflow is their reaction) and its projection rows
kept. The coupled problem takes only given data, so the column closes the condition per
step: a uniform outward flux q_N (kg/m^2/s; the 1D solution is uniform over the face)
enters as the ``fluid_supply`` -q_N int_top w R dR, p = 0 stays the Dirichlet condition on
the face, and q_N solves

    f(q_N) = sum_{face nodes} int (p - p^) w dV = 0,

the face's projection rows (read from a twin problem without the top conditions). f is
affine in q_N up to the nonlinearity, so the secant with the exact slope
df/dq_N = -g . K^-1 b (g: the rows of f; b: the supply; K's factorisation is already there)
converges in one or two corrections. Tolerance: the face's projected p^ within
max(FACE_RTOL q, 10 eps kappa^f) (1e-6 q = 2.2e-6 Pa; the round-off of
h = kappa^f (J^* - 1) is ~eps kappa^f = 2.2e-7 Pa). First guess of q_N: relaxation, the
volume lost, -rho du_top/dt, exact as kappa^f -> inf (with q_N = 0 the first step is an
undrained compression of the whole column by the prescribed displacement, p ~ kappa^f du/h,
from which Newton diverges); creep, extrapolated from the previous steps.

Newton: plain Newton on ``problem.residual`` / ``problem.jacobian`` (every block, i.e.
the monolithic system) with equilibrated linear solves, converged when every block's update
is below 1e-6 of its change over the step plus a noise floor (:class:`_Step`). The face
condition needs the momentum balance resolved to its round-off: the face p^ multiplies a
volume error by kappa^f. ``solver="monolithic"`` runs ``reference.coupling.solvers``
instead (its stopping test is relative to block scales at the step's start; measured on
the working tree of this module's writing: creep agrees with the Newton here to 4.7e-7 of
the settlement at 10x the cost, relaxation stalls at t = 4 s with the u block at 6.6e-6 of
its scale against a tolerance of 1.2e-10).

Discretisation: Q2, not Q1
--------------------------
Q1 locks in this limit: rho0^f is continuous Q1 while the dilatation (F-bar: the element
mean; in 1D J is element-constant anyway) is piecewise constant, so J^* =
theta rho_sat / rho0^f cannot stay 1 inside an element where rho0^f varies; the pointwise
h = kappa^f (J^* - 1) carries an intra-element sawtooth ~ kappa^f h_e |d rho0^f/dZ| / rho
whose projection enters the flux, an error ~ (kappa^f / H_A) (h_e / l)^2 (l: the length
over which the strain varies). Measured (Q1, creep, the space error below, n_z = 8, 32,
128): kappa^f = 1 GPa 8.4e-2, 8.3e-2, 5.8e-2 (locked); 1e7 Pa 7.1e-2, 2.1e-2, 1.9e-3;
1e6 Pa 2.8e-2, 2.8e-3, 1.9e-4; 1e4 Pa (n_z = 8 ... 64) 3.6e-4 ... 5.5e-6, order 2.00.
With Q2 the mismatch is between a quadratic rho0^f and a linear projected dilatation,
~ (kappa^f / H_A)(h_e / l)^4: Q2 is in the asymptotic range at 1 GPa from n_z = 4.

Small strain and the load pair
------------------------------
The strain is 1e-4 (q = 2.23 Pa). The nonlinearity residual expected: the drained
equilibrium P^c_zz(diag(1, 1 + e, 1)) = -q gives e / (-q/H_A) - 1 = -4.886e-4 at
eps = 1e-4 (-4.861e-3 at 1e-3; :func:`drained_settlement_nonlinearity`), so one run's
settlement differs from the linear theory by ~0.49 eps of itself (measured even part of
the pair: 4.5e-4 creep, 1.1e-3 relaxation). The studies therefore run the load pair +eps,
-eps (tension with the same smooth law) and compare the odd part, whose nonlinearity is
O(eps^2): 2.5e-7 of the settlement (:func:`odd_nonlinearity`, from the same drained
equilibrium); the space study extrapolates in the load (pairs at eps and 2 eps), leaving
~3e-8 (creep) and ~9e-8 (relaxation) (:func:`extrapolated_nonlinearity`), the round-off
of the network stress (~2e-7 Pa). Smaller strains would not help: that round-off and the
one of h (~2e-7 Pa) are 1e-7 of q at eps = 1e-4 and grow as 1/eps.

Oracles
-------
- :func:`creep_series`, :func:`relaxation_series`: the series of ``biphasic`` (Terzaghi;
  Mow et al. 1980), creep with the exact beta correction for kappa^f; relaxation without
  (its O(H_A / kappa^f) = 2.2e-5 effect stays in the time-study error, far below it).
- :func:`backward_euler_oracle`: the linear problem with the compressible fluid, backward
  Euler on the given time grid and exact in space (central differences on 2000 and 4000
  cells, Richardson: ~1e-12), creep and relaxation. The FE differs from it by its spatial
  error only (BE is the FE's time scheme), so the space study needs no small dt. Checked
  against the exact BE creep modes (:func:`creep_backward_euler_modes`, 5e-12) and, as
  dt -> 0, against the series (order 1).

Studies and expected orders
---------------------------
Errors are max over the measured times (:func:`measured`: t >= T_MIN tau = 0.1 tau and,
for relaxation, not within 0.1 tau after the kink t0 = 0.25 tau): each start of the
boundary data leaves a layer sqrt(c t) that is thinner than the coarse elements at first
(0.3 h at 0.1 tau, one n_z = 2 element), and the first steps after a kink are a BE
start-up; measured from there the orders are asymptotic. Relative to the settlement eps h
(creep) or H_A eps0 (relaxation).

- :func:`space_study`: n_z = 2, 4, 8 (16 in the full study) on one graded grid of 20
  steps, against :func:`backward_euler_oracle`. Expected 4: the top displacement is a
  nodal value and the platen stress a reaction, both superconvergent O(h_e^{2k}) for Q_k
  in 1D (Douglas & Dupont 1974); the locking term above is O(h_e^4) too. Cap per level:
  10 x the Q2 interpolant's mean fluid-stress error plus the model floor
  (:func:`space_cap`).
- :func:`time_study`: n_t = 10, 20, 40 (to 160 in the full study) on n_z = 4, against the
  series. Expected 1 (BE). Cap per level: the oracle's own distance from the series on
  that grid plus the space cap (triangle inequality).

Units: m, s, Pa, kg/m^3, kg/m^2/s; u_top positive upward (compression negative), the
platen stress compressive positive.
"""

from __future__ import annotations

import csv
import math
import os
import tempfile
import time
from collections.abc import Callable
from dataclasses import asdict, dataclass, field, replace

import numpy as np
import scipy.sparse as sp
import skfem
from scipy.linalg import solve_banded
from scipy.sparse.linalg import splu

from reference.coupling.problem import Constraint, CoupledProblem, Load
from reference.coupling.solvers import solve_step
from reference.fem.field import StepContext
from reference.fem.spaces import rectangle_mesh
from reference.mechanics import TissueModel, WLCCollagen
from reference.parameters import TENDON, ConstrictionExample
from verification import biphasic as bp

RHO = ConstrictionExample().rho0_f_ini                  # kg/m^3
AGGREGATE_MODULUS = bp.network_aggregate_modulus(2)      # Pa, along N_3 = e_z (N3)
TAU = 100.0                                              # s, h^2 / (H_A k)
HEIGHT = math.sqrt(TAU * AGGREGATE_MODULUS * TENDON.D_f / RHO)   # m, 6.676e-6
STRAIN = 1e-4        # load / H_A (creep), final strain (relaxation)
RAMP = 0.25          # relaxation ramp time t0 / tau
T_END = 2.0          # t_end / tau
T_MIN = 0.1          # errors are measured over t >= T_MIN tau (module docstring)
FACE_RTOL = 1e-6     # drained face: projected p^ <= FACE_RTOL q (module docstring)
EPS = float(np.finfo(float).eps)
NEWTON_RTOL = 1e-6   # Newton: every block's update <= 1e-6 of its change over the step
NEWTON_FLOOR = {"u": 1e-7, "rho0_f": 1e-10, "p": 1e3 * EPS}
"""... plus its noise floor, relative to |u|, |rho0^f| and (p) kappa^f: ~10x the level at
which the updates stall on the Q2 column at kappa^f = 1 GPa (measured: 2-6e-18 m of
|u| = 7e-10 m, 3-10e-9 kg/m^3 of 500, 1-4e-8 Pa); the equilibrated Jacobian's condition
number there is ~1e17."""
NEWTON_MAX_ITER = 15
FACE_MAX_ITER = 6

EXPECTED_ORDER = {("creep", "space"): 4.0, ("creep", "time"): 1.0,
                  ("relaxation", "space"): 4.0, ("relaxation", "time"): 1.0}


# ----------------------------------------------------------------- the column

@dataclass(frozen=True)
class Column:
    """The confined column and its material (module docstring).

    n_z : elements along the height (one across the radius).
    order : Lagrange order of every field (2; 1 locks, module docstring).
    strain : q / H_A (creep) or the final strain eps0 (relaxation); negative: tension.
    kappa_f : fluid bulk modulus, Pa. D_f : fluid mobility, s.
    D_f_factor : multiplies D_f in the finite elements only (the negative control).
    height, radius : m. rho : rho0^f(0) = rho0^f_sat = rho0^c = rho0^c_ini, kg/m^3.
    aggregate_modulus : H_A, Pa (of the network: the oracles' modulus).
    """

    n_z: int = 8
    order: int = 2
    strain: float = STRAIN
    kappa_f: float = TENDON.kappa_f
    D_f: float = TENDON.D_f
    D_f_factor: float = 1.0
    height: float = HEIGHT
    radius: float = HEIGHT / 8.0
    rho: float = RHO
    aggregate_modulus: float = AGGREGATE_MODULUS

    @property
    def permeability(self) -> float:
        """k = D^f / rho^f_ini, m^4/(N s)."""
        return self.D_f / self.rho

    @property
    def tau(self) -> float:
        """h^2 / (H_A k), s."""
        return self.height**2 / (self.aggregate_modulus * self.permeability)

    @property
    def load(self) -> float:
        """q = H_A strain, Pa (compressive positive)."""
        return self.aggregate_modulus * self.strain

    @property
    def beta(self) -> float:
        """kappa^f / (kappa^f + H_A)."""
        return self.kappa_f / (self.kappa_f + self.aggregate_modulus)


@dataclass
class History:
    """The loaded face: t (s); top_displacement (m, positive upward); top_stress (Pa,
    compressive positive, the reaction per reference area); outflow q_N (kg/m^2/s);
    per step the Newton solves (1 + the face corrections) and Newton iterations; wall
    time (s)."""

    t: np.ndarray
    top_displacement: np.ndarray
    top_stress: np.ndarray
    outflow: np.ndarray
    solves: list = field(default_factory=list)
    newton: list = field(default_factory=list)
    wall_s: float = 0.0


def _model(col: Column) -> TissueModel:
    return TissueModel(WLCCollagen(), fluid="upper", kappa_f=col.kappa_f, cavitation=False)


def column_problem(col: Column, *, test: str | None = None, ramp_time: float | None = None,
                   supply: Callable | None = None) -> CoupledProblem:
    """The coupled problem of the column (module docstring).

    test : "creep" (traction q on the top), "relaxation" (the top displaced) or None: the
        twin without top conditions, whose residual rows of the top face are the
        projection rows and the reaction forces.
    ramp_time : t0, s (relaxation; default RAMP tau). supply : the ``fluid_supply`` of the
        drained face.
    """
    H, R = col.height, col.radius
    ramp_time = RAMP * col.tau if ramp_time is None else ramp_time
    tol = 1e-9 * H

    def top(X):
        return np.abs(X[1] - H) < tol

    cons = [Constraint("u", lambda X: X[0] < tol, 0.0, 0),
            Constraint("u", lambda X: np.abs(X[0] - R) < tol, 0.0, 0),
            Constraint("u", lambda X: X[1] < tol, 0.0, 1)]
    loads = []
    if test is not None:
        cons.append(Constraint("p", top, 0.0))
    if test == "creep":
        q = col.load
        loads.append(Load(top, lambda X: np.stack([np.zeros_like(X[0]),
                                                   np.full_like(X[0], -q)])))
    elif test == "relaxation":
        V = col.strain * H / ramp_time
        cons.append(Constraint("u", top, lambda X, t: np.full(X.shape[1], -V * min(t, ramp_time)),
                               1))
    elif test is not None:
        raise ValueError(f"test must be 'creep' or 'relaxation', got {test!r}")
    return CoupledProblem(mesh=rectangle_mesh(1, col.n_z, lx=R, ly=H), geometry="axisymmetric",
                          order=col.order, model=_model(col), D_f=col.D_f * col.D_f_factor,
                          fields={"rho0_c": col.rho, "rho0_c_ini": col.rho,
                                  "rho0_f_sat": col.rho},
                          constraints=cons, loads=loads, fluid_supply=supply)


class _Step:
    """One backward-Euler step of the column's coupled problem at a given outflow q_N:
    Newton on ``problem.residual`` / ``problem.jacobian`` (every block: the monolithic
    system), the linear solves with rows and columns equilibrated (the blocks differ by
    1e20 in size) and the factorisation reused while it contracts (the problem is linear to
    O(eps): a chord iteration converges in one or two updates; it is refactorised when an
    update shrinks by less than 10x). Converged when every block's update is below
    NEWTON_RTOL of that block's change over the step plus its noise floor
    (:data:`NEWTON_FLOOR`).

    ``solver`` other than "newton": ``reference.coupling.solvers.solve_step`` with
    ``options`` instead (for comparison, module docstring)."""

    def __init__(self, pb, ctx, x_prev, solver="newton", options=None):
        self.pb, self.ctx, self.x_prev = pb, ctx, x_prev
        self.solver, self.options = solver, dict(options or {})
        self.iterations = 0
        self._lu = None

    def factor(self, x) -> None:
        K = sp.csr_matrix(self.pb.jacobian(x, self.ctx))
        dr = 1.0 / abs(K).max(axis=1).toarray().ravel()
        Ks = sp.diags(dr) @ K
        dc = 1.0 / abs(Ks).max(axis=0).toarray().ravel()
        self._lu = (splu(sp.csc_matrix(Ks @ sp.diags(dc))), dr, dc)

    def solve(self, rhs: np.ndarray) -> np.ndarray:
        """K^-1 rhs with the current factorisation."""
        lu, dr, dc = self._lu
        return dc * lu.solve(dr * rhs)

    def __call__(self, x0: np.ndarray) -> np.ndarray:
        pb, ctx = self.pb, self.ctx
        if self.solver != "newton":
            rec = solve_step(self.solver, pb, x0.copy(), ctx, **self.options)
            if not rec.converged or rec.x is None:
                raise RuntimeError(f"{self.solver} step to t = {ctx.t:.4g} s did not converge: "
                                   f"residuals {[f'{r:.2e}' for r in rec.residuals]}, blocks "
                                   f"{rec.blocks}, tolerances {rec.tolerances}")
            self.iterations += rec.iterations
            self.factor(rec.x)
            return rec.x
        lay = pb.layout
        x = x0.copy()
        previous = np.inf
        for _ in range(NEWTON_MAX_ITER):
            R = pb.residual(x, ctx)
            if self._lu is None:
                self.factor(x)
            dx = self.solve(-np.concatenate([R[n] for n in pb.names]))
            if not np.all(np.isfinite(dx)):
                raise RuntimeError(f"Newton step to t = {ctx.t:.4g} s: non-finite update")
            x = x + dx
            self.iterations += 1
            d, chg, val = lay.split(dx), lay.split(x - self.x_prev), lay.split(x)
            floor = {"u": NEWTON_FLOOR["u"] * np.abs(val["u"]).max(),
                     "rho0_f": NEWTON_FLOOR["rho0_f"] * np.abs(val["rho0_f"]).max(),
                     "p": NEWTON_FLOOR["p"] * pb.model.kappa_f}
            ratio = max(np.abs(d[b]).max() / (NEWTON_RTOL * np.abs(chg[b]).max() + floor[b])
                        for b in pb.names)
            if ratio <= 1.0:
                return x
            if ratio > 0.1 * previous:
                self._lu = None                 # not contracting fast: a fresh tangent
            previous = ratio
        raise RuntimeError(f"Newton step to t = {ctx.t:.4g} s: no convergence in "
                           f"{NEWTON_MAX_ITER} iterations")


def confined_march(col: Column, times, *, test: str = "creep", ramp_time: float | None = None,
                   solver: str = "newton", options: dict | None = None) -> History:
    """Backward Euler through ``times`` (s) with the drained top (module docstring).

    Per step: Newton at a guess of the outflow q_N (relaxation: the volume lost,
    -rho du_top/dt, exact as kappa^f -> inf; creep: extrapolated from the previous steps),
    then secant corrections of q_N with the exact slope df/dq_N = g . dx/dq_N,
    dx/dq_N = -K^-1 b, each predicting x + dq_N dx/dq_N before Newton.

    solver : "newton" (:class:`_Step`) or a ``reference.coupling.solvers`` name with
        ``options``. Raises RuntimeError if a step or the face condition does not converge.
    """
    times = np.asarray(times, dtype=float)
    ramp_time = RAMP * col.tau if ramp_time is None else ramp_time
    V = col.strain * col.height / ramp_time

    def top_u(t):
        return -V * min(t, ramp_time)

    state = {"q": 0.0}
    box: dict = {}
    pb = column_problem(col, test=test, ramp_time=ramp_time,
                        supply=lambda t: -state["q"] * box["b"])
    twin = column_problem(col)
    H, tol = col.height, 1e-9 * col.height
    face = np.flatnonzero(np.abs(pb.asm.basis.doflocs[1] - H) < tol)
    fb = skfem.FacetBasis(pb.mesh, pb.asm.basis.elem, facets=pb.mesh.facets_satisfying(
        lambda X: np.abs(X[1] - H) < tol, boundaries_only=True))
    box["b"] = b = skfem.LinearForm(lambda v, w: v * w.x[0]).assemble(fb)   # int w R dR
    lay = pb.layout
    b_full = np.zeros(lay.size)
    b_full[lay.slice("rho0_f")] = b                    # dR/dq_N: the fluid rows
    mass = skfem.BilinearForm(lambda u, v, w: u * v * w.x[0]).assemble(pb.asm.basis)
    V_face = float(np.asarray(mass.sum(axis=1)).ravel()[face].sum())
    face_tol = max(FACE_RTOL * abs(col.load), 10 * EPS * col.kappa_f) * V_face
    area = col.radius**2 / 2.0
    hist = History(t=times, top_displacement=np.zeros(times.size),
                   top_stress=np.zeros(times.size), outflow=np.zeros(times.size))
    x_prev = pb.initial_state(rho0_f=col.rho)
    t_start = time.perf_counter()
    for n in range(1, times.size):
        dt = float(times[n] - times[n - 1])
        ctx = StepContext(t=float(times[n]), dt=dt, scheme="be", step=1, history=(x_prev,))
        step = _Step(pb, ctx, x_prev, solver, options)
        if test == "relaxation":
            qn = -col.rho * (top_u(times[n]) - top_u(times[n - 1])) / dt
        elif n >= 3:
            qn = hist.outflow[n - 1] + (hist.outflow[n - 1] - hist.outflow[n - 2]) * dt / (
                times[n - 1] - times[n - 2])
        else:
            qn = hist.outflow[n - 1]
        state["q"] = qn
        x = step(x_prev)
        solves, g = 1, None
        f = float(twin.residual(x, ctx, ("p",))["p"][face].sum())
        while abs(f) > face_tol:
            if solves > FACE_MAX_ITER:
                raise RuntimeError(f"{test} step {n} (t = {times[n]:.4g} s): drained face not "
                                   f"converged (|f| = {abs(f):.3e} > {face_tol:.3e})")
            if g is None:
                g = twin.jacobian(x, ctx, ("p",), pb.names).tocsr()[face].sum(axis=0).A1
            dxdq = -step.solve(b_full)
            dq = -f / float(g @ dxdq)
            qn += dq
            state["q"] = qn
            x = step(x + dq * dxdq)
            solves += 1
            f = float(twin.residual(x, ctx, ("p",))["p"][face].sum())
        x_prev = x
        Ru = twin.residual(x, ctx, ("u",))["u"]
        hist.top_displacement[n] = lay.split(x)["u"][2 * face + 1].mean()
        hist.top_stress[n] = -Ru[2 * face + 1].sum() / area
        hist.outflow[n] = qn
        hist.solves.append(solves)
        hist.newton.append(step.iterations)
    hist.wall_s = time.perf_counter() - t_start
    return hist


def graded_times(t_start: float, t_end: float, n: int, grading: float = 2.0) -> np.ndarray:
    """t_i = t_start + (t_end - t_start) (i / n)^grading, i = 0..n, s."""
    if n < 1:
        raise ValueError(f"n must be >= 1, got {n}")
    return t_start + (t_end - t_start) * (np.arange(n + 1) / n) ** grading


def time_grid(col: Column, test: str, n: int) -> np.ndarray:
    """The time grid of a test with n steps, s: creep graded over [0, T_END tau];
    relaxation graded over the ramp [0, t0] (n/4 steps, its stress rate is singular at
    t = 0+) and again from the kink t0 to T_END tau (the rest)."""
    tau = col.tau
    if test == "creep":
        return graded_times(0.0, T_END * tau, n)
    n_ramp = max(1, n // 4)
    t0 = RAMP * tau
    return np.concatenate([graded_times(0.0, t0, n_ramp),
                           graded_times(t0, T_END * tau, n - n_ramp)[1:]])


# ----------------------------------------------------------------- oracles

def creep_series(col: Column, t, *, compressible: bool = True) -> np.ndarray:
    """u_top(t) in creep, m: -(q h/H_A)(1 - beta) + beta u_series(beta t) with the Terzaghi
    series u_series of ``biphasic.creep_displacement`` (beta = 1: the series itself)."""
    beta = col.beta if compressible else 1.0
    u = bp.creep_displacement(beta * np.asarray(t, float), load=col.load, height=col.height,
                              aggregate_modulus=col.aggregate_modulus,
                              permeability=col.permeability)
    return -col.strain * col.height * (1.0 - beta) + beta * u


def relaxation_series(col: Column, t, *, ramp_time: float | None = None) -> np.ndarray:
    """Platen stress s(t) in ramp-and-hold relaxation, Pa, compressive positive (Mow et al.
    1980, ``biphasic.relaxation_stress``; incompressible: its O(H_A/kappa^f) correction is
    not in it)."""
    t0 = RAMP * col.tau if ramp_time is None else ramp_time
    return bp.relaxation_stress(np.asarray(t, float), t0=t0, final_strain=col.strain,
                                height=col.height, aggregate_modulus=col.aggregate_modulus,
                                permeability=col.permeability)


def creep_backward_euler_modes(col: Column, times, *, n_modes: int = 20000) -> np.ndarray:
    """u_top on the grid ``times`` of backward Euler in time, exact in space, m.

    The fluid stress p obeys dp/dt = beta c d^2p/dz^2 from p(0+) = -beta q (p(h) = 0,
    dp/dz(0) = 0); mode M_m = (2m + 1) pi / 2 is multiplied by (1 + beta M_m^2 dt/tau)^-1
    per step, and u_top = -(q h / H_A) [1 - beta sum_m (2 / M_m^2) prod_k (...)^-1]. The
    neglected modes (m >= n_modes, after at least one step) are below
    2 / (M^4 dt_1 / tau) summed, ~1e-12 for the grids here.
    """
    times = np.asarray(times, float)
    M2 = ((2 * np.arange(n_modes) + 1) * math.pi / 2) ** 2
    damping = np.cumsum(np.log1p(col.beta * np.outer(np.diff(times) / col.tau, M2)), axis=0)
    s = (2.0 / M2 * np.exp(-damping)).sum(axis=1)
    return np.concatenate([[0.0], -col.strain * col.height * (1.0 - col.beta * s)])


def _fd_backward_euler(col: Column, times, test: str, ramp_time: float, n: int):
    """du/dt = beta c u_zz + (beta/kappa^f) z dsigma/dt on n cells, BE on ``times``;
    returns (u_top, s_top) per time (module docstring: the compressible linear problem)."""
    h, HA = col.height, col.aggregate_modulus
    dz = h / n
    z = np.linspace(0.0, h, n + 1)
    beta, c = col.beta, HA * col.permeability
    m = n if test == "creep" else n - 1            # unknowns: nodes 1..n (creep) or 1..n-1
    zz = z[1:m + 1]
    V = col.strain * h / ramp_time
    u = np.zeros(m)
    sigma_old = 0.0
    u_top, s_top = [0.0], [0.0]

    def solve(r_dt, rhs, top_value):
        """(I - r_dt D2) v = rhs with u(0) = 0 and the top condition."""
        ab = np.zeros((3, m))
        ab[0, 1:] = -r_dt
        ab[1] = 1.0 + 2.0 * r_dt
        ab[2, :-1] = -r_dt
        rhs = rhs.copy()
        if test == "creep":               # ghost node: u_{n+1} = u_{n-1} + 2 dz eps_top
            ab[2, -2] = -2.0 * r_dt
            rhs[-1] += 2.0 * r_dt * dz * top_value
        else:                             # u_n = top_value
            rhs[-1] += r_dt * top_value
        return solve_banded((1, 1), ab, rhs)

    for k in range(1, len(times)):
        dt = times[k] - times[k - 1]
        r_dt = beta * c * dt / dz**2
        if test == "creep":
            sigma = -col.load
            u = solve(r_dt, u + (beta / col.kappa_f) * zz * (sigma - sigma_old), sigma / HA)
            top = u[-1]
        else:
            U = -V * min(times[k], ramp_time)
            # u = A + sigma B, sigma = H_A du/dz(h) (second-order one-sided difference)
            A = solve(r_dt, u - (beta / col.kappa_f) * zz * sigma_old, U)
            B = solve(r_dt, (beta / col.kappa_f) * zz, 0.0)

            def slope(v, top_v):
                return (3.0 * top_v - 4.0 * v[-1] + v[-2]) / (2.0 * dz)
            sigma = HA * slope(A, U) / (1.0 - HA * slope(B, 0.0))
            u = A + sigma * B
            top = U
        sigma_old = sigma
        u_top.append(top)
        s_top.append(-sigma)
    return np.array(u_top), np.array(s_top)


def backward_euler_oracle(col: Column, times, test: str = "creep", *,
                          ramp_time: float | None = None, n_cells: int = 2000
                          ) -> tuple[np.ndarray, np.ndarray]:
    """(u_top (m), s_top (Pa)) of the linear problem with the compressible fluid, backward
    Euler on ``times``, exact in space: central differences on n_cells and 2 n_cells with
    Richardson extrapolation (second order -> fourth; error ~1e-12 of the scale)."""
    t0 = RAMP * col.tau if ramp_time is None else ramp_time
    times = np.asarray(times, float)
    u1, s1 = _fd_backward_euler(col, times, test, t0, n_cells)
    u2, s2 = _fd_backward_euler(col, times, test, t0, 2 * n_cells)
    return (4.0 * u2 - u1) / 3.0, (4.0 * s2 - s1) / 3.0


# ----------------------------------------------------------------- the load pair, errors

@dataclass
class Response:
    """The load pair +-strain (module docstring): the odd part (linear response) and the
    even part (the nonlinearity residual) of the top displacement (m) and stress (Pa)."""

    t: np.ndarray
    top_displacement: np.ndarray
    top_stress: np.ndarray
    even_displacement: np.ndarray
    even_stress: np.ndarray
    wall_s: float
    newton_per_step: float


def linear_response(col: Column, times, test: str = "creep", *, extrapolate: bool = False,
                    **kw) -> Response:
    """Run +strain and -strain; return the odd and even parts (module docstring).

    extrapolate : also run +-2 strain and return (4 odd(eps) - odd(2 eps) / 2) / 3, whose
        nonlinearity is O(eps^4) instead of O(eps^2) (Richardson in the load: the odd part
        per unit strain is L + c eps^2 + O(eps^4)).
    """
    def pair(strain):
        a = confined_march(replace(col, strain=abs(strain)), times, test=test, **kw)
        b = confined_march(replace(col, strain=-abs(strain)), times, test=test, **kw)
        odd = {k: (getattr(a, k) - getattr(b, k)) / 2 for k in ("top_displacement", "top_stress")}
        even = {k: (getattr(a, k) + getattr(b, k)) / 2 for k in ("top_displacement", "top_stress")}
        return odd, even, a.wall_s + b.wall_s, a.newton + b.newton

    odd, even, wall, newton = pair(col.strain)
    if extrapolate:
        odd2, _, wall2, newton2 = pair(2.0 * col.strain)
        odd = {k: (4.0 * odd[k] - odd2[k] / 2.0) / 3.0 for k in odd}
        wall, newton = wall + wall2, newton + newton2
    return Response(t=np.asarray(times, float), top_displacement=odd["top_displacement"],
                    top_stress=odd["top_stress"], even_displacement=even["top_displacement"],
                    even_stress=even["top_stress"], wall_s=wall,
                    newton_per_step=float(np.mean(newton)))


def scale_of(col: Column, test: str) -> float:
    """The error scale: the final settlement eps h (creep, m) or H_A eps0 (relaxation, Pa)."""
    return abs(col.strain) * col.height if test == "creep" else abs(col.load)


def measured(col: Column, test: str, t, t_min: float = T_MIN) -> np.ndarray:
    """The times an error is measured at (bool mask): t >= t_min tau, and for relaxation
    not within t_min tau after the kink t0 either (each kink of the boundary data starts a
    new layer sqrt(c (t - t0)), module docstring)."""
    T = np.asarray(t, float) / col.tau
    mask = T >= t_min
    if test == "relaxation":
        mask &= ~((T > RAMP) & (T < RAMP + t_min))
    return mask


def history_error(col: Column, test: str, t, value, oracle, t_min: float = T_MIN) -> float:
    """max over :func:`measured` times of |value - oracle| / scale_of(col, test)."""
    sel = measured(col, test, t, t_min)
    return float(np.max(np.abs(np.asarray(value) - np.asarray(oracle))[sel])) / scale_of(col, test)


def drained_settlement_nonlinearity(strain: float = STRAIN) -> float:
    """e / (-q/H_A) - 1 for the drained equilibrium P^c_zz(diag(1, 1 + e, 1)) = -q, q = H_A
    strain (the WLC network of the column, dead load per reference area): the relative
    deviation of the final settlement from the linear theory."""
    from scipy.optimize import brentq

    from reference.mechanics.kinematics import unit_cell_axes
    from reference.mechanics.tissue import QuadratureFields

    model = _model(Column())
    axes = unit_cell_axes(np.zeros((2, 1)), "axisymmetric")[0]
    fields = QuadratureFields(rho0_c=RHO, rho0_c_ini=RHO, rho0_f=RHO, rho0_f_sat=RHO, axes=axes)

    def P_zz(e):
        F = np.diag([1.0, 1.0 + e, 1.0])                 # (r, z, theta)
        f = replace(fields, rho0_f=RHO * (1.0 + e))       # J^* = 1: drained, h = 0
        return float(model.first_piola(F, f)[1, 1])

    q = AGGREGATE_MODULUS * strain
    e = brentq(lambda e: P_zz(e) + q, -10 * abs(strain), 10 * abs(strain) * (strain < 0),
               xtol=1e-30, rtol=4 * EPS)
    return e / (-strain) - 1.0


# ----------------------------------------------------------------- caps

CAP_FACTOR = 10.0
"""Space caps: 10 x the error of the Q_k interpolant (:func:`interpolant_error`; the
convention of ``verification.coupled_studies``, a Cea-type bound: the FE's top
displacement and platen stress are nodal / reaction quantities, at least as accurate as
the interpolant's mean fluid stress), plus the model floor of the comparison."""


def odd_nonlinearity(test: str, strain: float = STRAIN) -> float:
    """|relative O(eps^2) nonlinearity left in the odd part of the load pair|, from the
    drained equilibrium of the network: creep, the final settlement under q = H_A eps;
    relaxation, the final stress at eps0 = eps (its transient value is of the same order)."""
    if test == "creep":
        return abs(drained_settlement_nonlinearity(strain)
                   + drained_settlement_nonlinearity(-strain)) / 2.0
    P = _network_stress
    return abs((P(-strain) - P(strain)) / 2.0 / (AGGREGATE_MODULUS * strain) - 1.0)


def extrapolated_nonlinearity(test: str, strain: float = STRAIN) -> float:
    """The same after the Richardson extrapolation in the load of :func:`linear_response`:
    |(4 d(eps) - d(2 eps)) / 3| with d the signed odd-part deviation (O(eps^4))."""
    def d(e):
        if test == "creep":
            return (drained_settlement_nonlinearity(e) + drained_settlement_nonlinearity(-e)) / 2
        return (_network_stress(-e) - _network_stress(e)) / 2.0 / (AGGREGATE_MODULUS * e) - 1.0
    return abs(4.0 * d(strain) - d(2.0 * strain)) / 3.0


def _network_stress(e: float) -> float:
    """-P_zz(diag(1, 1 + e, 1)) at J^* = 1 (drained), Pa: compressive positive for e < 0."""
    from reference.mechanics.kinematics import unit_cell_axes
    from reference.mechanics.tissue import QuadratureFields

    axes = unit_cell_axes(np.zeros((2, 1)), "axisymmetric")[0]
    f = QuadratureFields(rho0_c=RHO, rho0_c_ini=RHO, rho0_f=RHO * (1.0 + e), rho0_f_sat=RHO,
                         axes=axes)
    return -float(_model(Column()).first_piola(np.diag([1.0, 1.0 + e, 1.0]), f)[1, 1])


def interpolant_error(col: Column, test: str, times) -> float:
    """max over the measured times of (1/h) int_0^h |p - I_h p| dz / scale, I_h the Q_k
    interpolant of the exact linear fluid stress p(z, t) on the column's mesh.

    Why p: in the linear theory the total stress is uniform, so u_top = -(q h + int p)/H_A
    (creep) and s = -(H_A u_top + int p)/h (relaxation): both errors are mean fluid-stress
    errors, which this bounds (stress scale q = H_A eps in both, so it is relative to
    scale_of)."""
    k = col.order
    h_e = col.height / col.n_z
    t = np.asarray(times, float)[measured(col, test, times)]
    kw = dict(height=col.height, aggregate_modulus=col.aggregate_modulus,
              permeability=col.permeability)

    def p_exact(z):
        if test == "creep":
            return bp.creep_profile(z[:, None], t[None, :], load=col.load, **kw).fluid_stress
        return bp.relaxation_profile(z[:, None], t[None, :], t0=RAMP * col.tau,
                                     final_strain=col.strain, **kw).fluid_stress

    xi = (np.arange(40) + 0.5) / 40                      # midpoints: mean over each element
    L = (np.stack([2 * (xi - 0.5) * (xi - 1), -4 * xi * (xi - 1), 2 * xi * (xi - 0.5)])
         if k == 2 else np.stack([1 - xi, xi]))
    pn = p_exact(np.linspace(0.0, col.height, k * col.n_z + 1))            # (nodes, t)
    worst = np.zeros(t.size)
    for e in range(col.n_z):
        Ih = np.einsum("aq,at->qt", L, pn[k * e:k * e + k + 1])
        worst += np.abs(p_exact((e + xi) * h_e) - Ih).mean(axis=0) / col.n_z
    return float(worst.max()) / abs(col.load)


def space_cap(col: Column, test: str, times) -> float:
    """CAP_FACTOR x interpolant_error + odd_nonlinearity (relative to scale_of)."""
    return CAP_FACTOR * interpolant_error(col, test, times) + odd_nonlinearity(test, col.strain)


# ----------------------------------------------------------------- studies

SPACE_LEVELS = {"quick": (2, 4, 8), "full": (2, 4, 8, 16)}
SPACE_STEPS = 20
TIME_LEVELS = {"quick": (10, 20, 40), "full": (10, 20, 40, 80, 160)}
TIME_MESH = 4        # its space error (1.4e-5, 5.3e-5) is < 1/500 of the time errors


FLOOR_MARGIN = 10.0
"""Orders are read from the finest pair whose finer error is above 10 x the model floor."""
ORDER_TOL = {"space": 0.5, "time": 0.2}
"""Tolerances on that order. Space 0.5: the coarse Q2 levels are pre-asymptotic (the layer
sqrt(c t) at t = T_MIN tau is 0.3 h, one n_z = 2 element; measured pairs 5.36, 4.10, 3.97
in creep and 5.92, 4.06, 3.88 in relaxation for n_z = 2 ... 16). Time 0.2: BE's O(dt^2)
remainder on the graded grid (measured pairs 0.90, 0.95, 0.98, 0.99 in creep and 0.84,
0.86, 0.95, 0.98 in relaxation for n_t = 10 ... 160)."""


@dataclass
class Study:
    """A refinement study: levels (n_z or n_t), errors and their caps, the even part of the
    load pair, observed orders, wall time (s)."""

    test: str
    refine: str
    levels: list
    errors: list
    caps: list
    nonlinearity: list
    wall_s: float
    expected: float
    floor: float = 0.0

    @property
    def orders(self) -> list[float]:
        e = np.asarray(self.errors)
        n = np.asarray(self.levels, float)
        return list(np.log(e[:-1] / e[1:]) / np.log(n[1:] / n[:-1]))

    @property
    def asymptotic_order(self) -> float:
        """The order of the finest pair whose finer error is above FLOOR_MARGIN x floor
        (below it the a-priori model floor, not the discretisation, is measured)."""
        ok = [i for i in range(len(self.orders))
              if self.errors[i + 1] > FLOOR_MARGIN * self.floor]
        return float(self.orders[ok[-1]]) if ok else float("nan")

    @property
    def passed(self) -> dict[str, bool]:
        """asymptotic_order within ORDER_TOL of the expected one; every error <= its cap;
        the error falls at every refinement."""
        o = self.asymptotic_order
        return {"order": bool(abs(o - self.expected) <= ORDER_TOL[self.refine]),
                "caps": bool(all(e <= c for e, c in zip(self.errors, self.caps))),
                "monotone": bool(all(np.diff(self.errors) < 0))}

    def to_json(self) -> dict:
        return {**asdict(self), "orders": self.orders, "asymptotic_order": self.asymptotic_order,
                "order_tolerance": ORDER_TOL[self.refine], "passed": self.passed}

    def table(self) -> str:
        head = "n_z" if self.refine == "space" else "n_t"
        rows = [f"{self.test}, {self.refine} (expected order {self.expected:g} "
                f"+- {ORDER_TOL[self.refine]:g}; asymptotic {self.asymptotic_order:.2f}; "
                f"model floor {self.floor:.1e})",
                f"  {head:>5} {'error':>11} {'order':>6} {'cap':>10} {'even part':>10}"]
        for i, (n, e) in enumerate(zip(self.levels, self.errors)):
            o = f"{self.orders[i - 1]:6.2f}" if i else "      "
            rows.append(f"  {n:5d} {e:11.3e} {o} {self.caps[i]:10.2e} {self.nonlinearity[i]:10.2e}")
        return "\n".join(rows)


def _parts(col: Column, test: str, times, extrapolate: bool = False):
    r = linear_response(col, times, test, extrapolate=extrapolate)
    if test == "creep":
        return r, r.top_displacement, r.even_displacement
    return r, r.top_stress, r.even_stress


def space_study(test: str = "creep", levels=SPACE_LEVELS["quick"], *, n_steps: int = SPACE_STEPS,
                column: Column | None = None) -> Study:
    """The odd part of the load pair against :func:`backward_euler_oracle` on one time grid
    (n_steps), over n_z ``levels``; caps :func:`space_cap`."""
    base = column or Column()
    t0 = time.perf_counter()
    errs, caps, nl = [], [], []
    for n_z in levels:
        col = replace(base, n_z=n_z)
        times = time_grid(col, test, n_steps)
        _, value, even = _parts(col, test, times, extrapolate=True)
        oracle = backward_euler_oracle(col, times, test)[0 if test == "creep" else 1]
        errs.append(history_error(col, test, times, value, oracle))
        caps.append(CAP_FACTOR * interpolant_error(col, test, times)
                    + extrapolated_nonlinearity(test, col.strain))
        nl.append(history_error(col, test, times, even, 0.0 * even))
    return Study(test, "space", list(levels), errs, caps, nl, time.perf_counter() - t0,
                 EXPECTED_ORDER[(test, "space")], extrapolated_nonlinearity(test, base.strain))


def series(col: Column, test: str, times) -> np.ndarray:
    """creep_series (m) or relaxation_series (Pa) at ``times``."""
    return creep_series(col, times) if test == "creep" else relaxation_series(col, times)


def time_study(test: str = "creep", levels=TIME_LEVELS["quick"], *, n_z: int = TIME_MESH,
               column: Column | None = None) -> Study:
    """The odd part of the load pair against the series over n_t ``levels`` on an n_z mesh.
    Cap (triangle inequality): the BE-in-time oracle's own distance from the series on the
    same grid (computed without the finite elements) plus :func:`space_cap`."""
    col = replace(column or Column(), n_z=n_z)
    t0 = time.perf_counter()
    errs, caps, nl = [], [], []
    for n_t in levels:
        times = time_grid(col, test, n_t)
        _, value, even = _parts(col, test, times)
        exact = series(col, test, times)
        be = backward_euler_oracle(col, times, test)[0 if test == "creep" else 1]
        errs.append(history_error(col, test, times, value, exact))
        caps.append(history_error(col, test, times, be, exact) + space_cap(col, test, times))
        nl.append(history_error(col, test, times, even, 0.0 * even))
    return Study(test, "time", list(levels), errs, caps, nl, time.perf_counter() - t0,
                 EXPECTED_ORDER[(test, "time")], odd_nonlinearity(test, col.strain))


# ----------------------------------------------------------------- the scene

SCENE = {"quick": {"n_z": 4, "n_t": 20}, "full": {"n_z": 8, "n_t": 40}}
SIGN_CONVENTION = ("top_displacement: m, positive upward (Z axis), so compression is "
                   "negative; top_stress: Pa, the platen reaction per reference area, "
                   "compressive positive; t: s")


def scene_test(col: Column, test: str, n_t: int) -> dict:
    """One test of the scene: the compressive run (the history), the tension run of the load
    pair, the series and the BE-in-time oracle at the same times, errors and checks."""
    times = time_grid(col, test, n_t)
    run = confined_march(col, times, test=test)
    pair = confined_march(replace(col, strain=-col.strain), times, test=test)
    key = "top_displacement" if test == "creep" else "top_stress"
    value = getattr(run, key)
    odd = (value - getattr(pair, key)) / 2.0
    even = (value + getattr(pair, key)) / 2.0
    exact = series(col, test, times)
    be = backward_euler_oracle(col, times, test)[0 if test == "creep" else 1]
    cap = space_cap(col, test, times)
    e_odd_be = history_error(col, test, times, odd, be)
    e_odd_series = history_error(col, test, times, odd, exact)
    e_be_series = history_error(col, test, times, be, exact)
    return {
        "history": {"t": times, "top_displacement": run.top_displacement,
                    "top_stress": run.top_stress, "outflow": run.outflow},
        "quantity": key,
        "series": exact, "backward_euler": be, "linear_part": odd, "even_part": even,
        "error": {
            "measured_from": f"t >= {T_MIN} tau" + (f", not within {T_MIN} tau after t0"
                                                    if test == "relaxation" else ""),
            "scale": scale_of(col, test),
            "history_vs_series": history_error(col, test, times, value, exact),
            "history_vs_series_all_times": history_error(col, test, times, value, exact, 0.0),
            "linear_part_vs_series": e_odd_series,
            "linear_part_vs_backward_euler": e_odd_be,
            "backward_euler_vs_series": e_be_series,
            "even_part_max": history_error(col, test, times, even, 0.0 * even, 0.0),
            "space_cap": cap,
        },
        "checks": {"space: |linear part - BE| <= space_cap": bool(e_odd_be <= cap),
                   "time: |linear part - series| <= |BE - series| + space_cap":
                       bool(e_odd_series <= e_be_series + cap)},
        "newton_per_step": float(np.mean(run.newton)), "wall_s": run.wall_s + pair.wall_s,
    }


def _write_csv(path: str, results: dict) -> None:
    directory = os.path.dirname(os.path.abspath(path))
    os.makedirs(directory, exist_ok=True)
    fd, tmp = tempfile.mkstemp(dir=directory, suffix=".csv")
    try:
        with os.fdopen(fd, "w", newline="") as fh:
            w = csv.writer(fh)
            w.writerow(["test", "t_s", "T", "top_displacement_m", "top_stress_Pa",
                        "outflow_kg_m2_s", "series", "backward_euler", "linear_part",
                        "even_part"])
            for test, r in results.items():
                h = r["history"]
                tau = r["tau"]
                for i, t in enumerate(h["t"]):
                    w.writerow([test, repr(float(t)), repr(float(t / tau)),
                                repr(float(h["top_displacement"][i])),
                                repr(float(h["top_stress"][i])), repr(float(h["outflow"][i])),
                                repr(float(r["series"][i])), repr(float(r["backward_euler"][i])),
                                repr(float(r["linear_part"][i])), repr(float(r["even_part"][i]))])
        os.replace(tmp, path)
    except BaseException:
        if os.path.exists(tmp):
            os.unlink(tmp)
        raise


def _plot(path: str, col: Column, results: dict) -> None:
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    from verification.convergence import save_figure_atomic

    fig, axs = plt.subplots(2, 2, figsize=(11, 7), sharex="col")
    for j, (test, r) in enumerate(results.items()):
        T = np.asarray(r["history"]["t"]) / col.tau
        scale = r["error"]["scale"]
        value = np.asarray(r["history"][r["quantity"]])
        sign = -1.0 if test == "creep" else 1.0          # plot compression positive
        Tf = np.linspace(0.0, T[-1], 400)
        axs[0, j].plot(Tf, sign * series(col, test, Tf * col.tau) / scale, "k-", lw=1.2,
                       label="series (verification.biphasic)")
        axs[0, j].plot(T, sign * np.asarray(r["backward_euler"]) / scale, "c--", lw=1,
                       label="BE in time, exact in space")
        axs[0, j].plot(T, sign * value / scale, "o", ms=3.5, mfc="none", color="tab:red",
                       label=f"FE Q{col.order}, n_z = {col.n_z}")
        axs[0, j].set_ylabel("-u_top / (eps h)" if test == "creep" else "s / (H_A eps0)")
        axs[0, j].set_title(f"{test}: kappa_f = {col.kappa_f:g} Pa, eps = {abs(col.strain):g}, "
                            f"tau = {col.tau:g} s")
        axs[0, j].legend(fontsize=7)
        axs[0, j].grid(True, lw=0.3)
        low = np.inf
        for y, lab, sty in ((np.abs(value - np.asarray(r["series"])), "|FE - series|", "-"),
                            (np.abs(np.asarray(r["linear_part"]) - np.asarray(r["backward_euler"])),
                             "|odd part of +-eps - BE| (space error)", "-"),
                            (np.abs(np.asarray(r["even_part"])), "|even part| (nonlinearity)",
                             ":")):
            y = np.maximum(y[1:] / scale, 1e-12)
            low = min(low, float(y.min()))
            axs[1, j].semilogy(T[1:], y, sty, label=lab)
        axs[1, j].set_ylim(bottom=0.5 * low)
        axs[1, j].axvspan(0.0, T_MIN, color="0.9", lw=0)
        if test == "relaxation":
            axs[1, j].axvspan(RAMP, RAMP + T_MIN, color="0.9", lw=0)
        axs[1, j].set_xlabel("T = t / tau")
        axs[1, j].set_ylabel("error / scale (grey: not measured)")
        axs[1, j].legend(fontsize=7)
        axs[1, j].grid(True, which="both", lw=0.3)
    fig.suptitle("Confined compression: the coupled upper bound against linear biphasic theory")
    fig.tight_layout()
    save_figure_atomic(fig, path)
    plt.close(fig)


def run_confined(json_path: str | None = None, csv_path: str | None = None,
                 plot_path: str | None = None, quick: bool = False,
                 out_dir: str | None = None) -> int:
    """The ``confined-compression`` scene: creep and relaxation against the series; without
    ``quick`` also the four quick refinement studies. ``out_dir``: DIR/summary.json,
    DIR/history.csv, DIR/confined_compression.png (explicit paths take precedence).
    Returns 0 if every check passes, else 1."""
    from verification.convergence import write_json_atomic
    from verification.provenance import provenance

    if out_dir:
        json_path = json_path or os.path.join(out_dir, "summary.json")
        csv_path = csv_path or os.path.join(out_dir, "history.csv")
        plot_path = plot_path or os.path.join(out_dir, "confined_compression.png")
    cfg = SCENE["quick" if quick else "full"]
    col = Column(n_z=cfg["n_z"])
    t_wall = time.perf_counter()
    results = {}
    for test in ("creep", "relaxation"):
        results[test] = scene_test(col, test, cfg["n_t"])
        results[test]["tau"] = col.tau
    studies = {}
    if not quick:
        for test in ("creep", "relaxation"):
            studies[f"{test}_space"] = space_study(test)
            studies[f"{test}_time"] = time_study(test)
    checks = {f"{t}: {k}": v for t, r in results.items() for k, v in r["checks"].items()}
    checks.update({f"{name}: {k}": v for name, st in studies.items()
                   for k, v in st.passed.items()})
    passed = all(checks.values())
    _print(col, results, studies, checks, passed)
    creep, relax = results["creep"], results["relaxation"]
    schedule = {test: {"scheme": "backward Euler (BE)", "n_steps": cfg["n_t"],
                       "times_s": results[test]["history"]["t"],
                       "rule": ("t_i = t_end (i/n)^2, t_end = 2 tau" if test == "creep" else
                                "graded (i/n)^2 over [0, t0] (n/4 steps) and over [t0, 2 tau]"),
                       "first_dt_s": float(np.diff(results[test]["history"]["t"])[0]),
                       "last_dt_s": float(np.diff(results[test]["history"]["t"])[-1])}
                for test in results}
    summary = {
        "scene": "confined-compression", "quick": quick, "passed": passed, "checks": checks,
        "sign_convention": SIGN_CONVENTION,
        "parameters": {
            "load": col.load, "load_unit": "Pa (compressive traction, creep)",
            "height": col.height, "height_unit": "m",
            "permeability": col.permeability, "permeability_unit": "m^4/(N s) = D_f / rho",
            "aggregate_modulus": col.aggregate_modulus, "aggregate_modulus_unit": "Pa",
            "D_f": col.D_f, "D_f_unit": "s", "kappa_f": col.kappa_f, "kappa_f_unit": "Pa",
            "rho": col.rho, "rho_unit": "kg/m^3 (rho0^f_ini = rho0^f_sat = rho0^c)",
            "tau": col.tau, "tau_unit": "s (h^2 / (H_A k))",
            "strain": col.strain, "final_strain": col.strain, "ramp_time": RAMP * col.tau,
            "ramp_time_unit": "s", "radius": col.radius, "cavitation": False,
            "mesh": {"geometry": "axisymmetric", "n_r": 1, "n_z": col.n_z, "order": col.order,
                     "element": f"Q{col.order}", "formulation": "fbar"},
            "dt_schedule": schedule,
            "solver": {"name": "newton (monolithic: every block of the coupled Jacobian)",
                       "newton_rtol": NEWTON_RTOL, "newton_floor": NEWTON_FLOOR,
                       "drained_face": "p = 0 on the face, outflow q_N by secant with the exact "
                                       "slope until the face's projected p^ <= face tolerance",
                       "face_rtol": FACE_RTOL},
        },
        "history": {"t": creep["history"]["t"],
                    "top_displacement": creep["history"]["top_displacement"],
                    "series": creep["series"], "error_vs_series":
                        np.asarray(creep["history"]["top_displacement"]) - creep["series"]},
        "creep": {k: v for k, v in creep.items() if k != "tau"},
        "relaxation": {"history": {"t": relax["history"]["t"],
                                   "top_stress": relax["history"]["top_stress"],
                                   "top_displacement": relax["history"]["top_displacement"]},
                       **{k: v for k, v in relax.items() if k not in ("tau", "history")}},
        "nonlinearity": {"drained_settlement_relative": drained_settlement_nonlinearity(col.strain),
                         "odd_part_floor": {t: odd_nonlinearity(t, col.strain) for t in results}},
        "refinement": {name: st.to_json() for name, st in studies.items()},
        "wall_s": time.perf_counter() - t_wall,
        "provenance": provenance(parameters=TENDON, column=asdict(col),
                                 equations=["linearmombalance", "massbalance1", "fluidflux",
                                            "Pf", "cavitation"],
                                 readings={"R3": "h = kappa_f (J^ef - 1)",
                                           "R11": "M^f = D^f J GRAD p on Omega_0",
                                           "N3": "H_A = network small-strain A_zzzz"}),
    }
    if json_path:
        write_json_atomic(json_path, summary)
        print(f"wrote {json_path}")
    if csv_path:
        _write_csv(csv_path, results)
        print(f"wrote {csv_path}")
    if plot_path:
        _plot(plot_path, col, results)
        print(f"wrote {plot_path}")
    return 0 if passed else 1


def _print(col, results, studies, checks, passed) -> None:
    print(f"Confined compression, Q{col.order} n_z = {col.n_z}, kappa_f = {col.kappa_f:g} Pa, "
          f"H_A = {col.aggregate_modulus:.6g} Pa, k = {col.permeability:.4g} m^4/(N s), "
          f"h = {col.height:.4g} m, tau = {col.tau:g} s, eps = {col.strain:g}")
    for test, r in results.items():
        e = r["error"]
        print(f"  {test:<10} |FE - series| {e['history_vs_series']:.3e}  "
              f"|odd - series| {e['linear_part_vs_series']:.3e}  "
              f"|BE - series| {e['backward_euler_vs_series']:.3e}  "
              f"|odd - BE| {e['linear_part_vs_backward_euler']:.3e} (cap {e['space_cap']:.2e})  "
              f"even part {e['even_part_max']:.2e}")
    for st in studies.values():
        print(st.table())
    failed = [k for k, v in checks.items() if not v]
    print("PASS" if passed else f"FAIL: {failed}")


def main() -> int:
    return run_confined(quick=True)


if __name__ == "__main__":
    raise SystemExit(main())
