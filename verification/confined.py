r"""Confined compression: the coupled upper bound in its linear biphasic limit.

The coupled problem of ``reference.coupling.problem`` (u, rho0^f, p on Omega_0, the upper
bound) on a confined column, against the linear biphasic theory of
:mod:`verification.confined_oracles` (the limit, the series, the backward-Euler oracle,
the model floors and the caps are there): Terzaghi creep and Mow ramp relaxation.

The column
----------
Axisymmetric, 0 <= R <= a, 0 <= Z <= h, one element across the radius and ``n_z`` along
it. u_r = 0 on R = 0 and on R = a (frictionless confining walls) makes every field
independent of R, which one element represents exactly. u_z = 0 and no flux (natural) at
the base Z = 0. The top Z = h is loaded -- creep: a dead compressive traction q (``Load``)
from t = 0+; relaxation: u_z(h, t) = -eps0 h min(t, t0)/t0 -- and drained: p = 0 there,
which the coupled problem makes a bath (``CoupledProblem.bath``: p given where rho0^f is
free replaces the fluid balance's rows of the face nodes by k (p - 0) and keeps their
projection rows). The outflow is the reaction of the replaced rows
(``CoupledProblem.bath_outflow``, kg/s per radian), here per unit reference area: divided
by int_top R dR = a^2/2. The mass check: the cumulative outflow sum_n dt_n Q_n equals the
fluid mass lost m_0 - m_n, because the fluid-balance rows summed (sum_i w_i = 1) are the
storage term alone, BE's (m_n - m_{n-1})/dt, and the free rows vanish; what is left is
round-off (:data:`MASS_RTOL`).

Cavitation: the model uses ``cavitation=False``. Under compression J^* <= 1 everywhere,
so the cavitation branch of ``(cavitation)`` is inactive in the solution; but the state at
rest sits exactly on the kink J^* = 1, where the Newton tangent is one-sided. Without the
switch h = kappa^f (J^* - 1) is smooth on both sides and the solution is unchanged; the
tension run of the load pair below follows the same smooth law.

The solver
----------
``reference.coupling.march.march`` with the monolithic Newton of
``reference.coupling.solvers`` (every block; per-block stopping test, rtol 1e-10 of the
step's first coupled residual, never below 10x the block's round-off estimate), with
``max_cuts=0`` (a cut would leave the oracle's time grid: a failure is raised, not
hidden) and two options (:data:`SOLVER`), each measured necessary (Q2, kappa^f = 1 GPa,
n_z = 4 and 16, +-eps, 20 steps):

- ``safeguard=None``: with the split safeguard the first creep step from rest fails in 3
  of the 4 creep runs: the Newton step raises ||R||_tau (1.2e5 -> 2.7e5 at n_z = 4,
  1.05e5 -> 8.8e5 at 16; the rho0^f block's scale at rest is the 6.3e-25 kg/s of nothing
  flowing), is rejected, and the split passes replacing it stall (30 of them, the coupled
  residual at 1.75e-2 throughout). Plain Newton converges in 2 iterations.
- ``linear_solver=``:func:`equilibrated_lu`: with plain SuperLU (condition number ~4e24,
  rows 1e20 apart) the rho0^f block stalls at 1.4-6.5x its tolerance in 6 of the 8 runs
  (at steps 6-17), and the other 2 take 5.1-7.3 iterations per step; with rows and columns
  equilibrated before the LU every run converges in 1.95-2.05 per step.

(Measured with the solvers' floor factor 10. With factor 1 the Q1 study of the next section
also stalled: its momentum block at 1.25-1.9x its floor in the tension runs, kappa^f >=
1e6 Pa; with 10 it converges in 2 iterations per step.)

The hand-written Newton this replaces (update test, chord, equilibrated LU) ran the 20
steps in 0.14 s (n_z = 4) and 0.24 s (16) against 0.27 s and 0.46 s here (the coupled
solver's per-step block scales and floors); the two agree to 1.0-2.2e-8 (creep, of eps h)
and 1.9-2.8e-7 (relaxation, of H_A eps0: the round-off of the platen reaction, which moves
by 0.7-3.6e-7 over further Newton iterations at a converged state).

Discretisation: Q2, not Q1
--------------------------
Q1 locks in the limit kappa^f -> inf: rho0^f is continuous Q1 while the dilatation (F-bar:
the element mean; in 1D J is element-constant anyway) is piecewise constant, so J^* =
theta rho_sat / rho0^f cannot stay 1 inside an element where rho0^f varies; the pointwise
h = kappa^f (J^* - 1) carries an intra-element sawtooth ~ kappa^f h_e |d rho0^f/dZ| / rho
whose projection enters the flux, an error ~ (kappa^f / H_A) (h_e / l)^2 (l: the length
over which the strain varies). Measured with the bath (Q1, creep, the space error of
:func:`space_study`, n_z = 8, 16, 32, 64, 128; :func:`q1_locking_study`):

    kappa^f (Pa)  n_z = 8   16       32       64       128      orders
    1e4           3.6e-4    8.9e-5   2.2e-5   5.5e-6   1.4e-6   2.03 2.01 2.00 2.00
    1e6           2.8e-2    9.8e-3   2.8e-3   7.4e-4   1.9e-4   1.52 1.80 1.93 1.98
    1e7           7.1e-2    4.8e-2   2.1e-2   6.7e-3   1.9e-3   0.56 1.20 1.64 1.86
    1e9           8.4e-2    8.4e-2   8.3e-2   7.6e-2   5.8e-2   0.00 0.03 0.12 0.41

(1e9 Pa: locked, 700x its cap at n_z = 128; 1e6 and 1e7 Pa: order 2 reached, 2.3x and
23x the cap at n_z = 128).

With Q2 the mismatch is between a quadratic rho0^f and a linear projected dilatation,
~ (kappa^f / H_A)(h_e / l)^4: Q2 is in the asymptotic range at 1 GPa from n_z = 4.

The load pair
-------------
One run's settlement differs from the linear theory by ~0.49 eps of itself (the network's
nonlinearity, ``confined_oracles``), so the studies compare the odd part of the load pair
+eps, -eps (tension with the same smooth law), and the space study its Richardson
extrapolation in the load (pairs at eps and 2 eps) (:func:`linear_response`).

Studies and expected orders
---------------------------
Errors are ``confined_oracles.history_error`` (max over the measured times, relative to
the settlement eps h or to H_A eps0).

- :func:`space_study`: n_z = 2, 4, 8 (16 in the full study) on one graded grid of 20
  steps, against the backward-Euler oracle (BE is the FE's time scheme, so only the space
  error is left). Expected 2k for Q_k (4 for Q2): the top displacement is a nodal value
  and the platen stress a reaction, both superconvergent O(h_e^{2k}) in 1D (Douglas &
  Dupont 1974); the Q2 locking term above is O(h_e^4) too. Cap per level: ``space_cap``
  with the extrapolated floor.
- :func:`time_study`: n_t = 10, 20, 40 (to 160 in the full study) on n_z = 4, against the
  series. Expected 1 (BE). Cap per level: the oracle's own distance from the series on
  that grid plus the space cap (triangle inequality).

Units: m, s, Pa, kg/m^3, kg/m^2/s (outflow per reference area); u_top positive upward
(compression negative), the platen stress compressive positive.
"""

from __future__ import annotations

import csv
import os
import sys
import time
from dataclasses import asdict, dataclass, field, replace

import numpy as np

from reference.atomic import atomic_path
from reference.coupling.march import march
from reference.coupling.problem import Constraint, CoupledProblem, Load
from reference.fem.field import StepContext
from reference.fem.linsolve import get_linear_solver
from reference.fem.spaces import rectangle_mesh
from reference.parameters import TENDON
from verification import confined_oracles as co
from verification.convergence import observed_orders

EXPECTED_ORDER = {("Q1", "space"): 2.0, ("Q2", "space"): 4.0,
                  ("Q1", "time"): 1.0, ("Q2", "time"): 1.0}
MASS_RTOL = 1e-9
"""|cumulative outflow - fluid mass lost| / mass lost: the round-off of the difference of two
masses, eps m_0 / (m_0 - m) = 2.2e-12 for a loss of 1e-4 of the mass (measured 2.0-3.9e-12
over the scene's and the tests' runs)."""


# ----------------------------------------------------------------- the FE run

def column_problem(col: co.Column, *, test: str | None = None,
                   ramp_time: float | None = None) -> CoupledProblem:
    """The coupled problem of the column (module docstring).

    test : "creep" (traction q on the top), "relaxation" (the top displaced) or None: the
        twin without top conditions, whose top rows of R_u are the platen reaction.
    ramp_time : t0, s (relaxation; default RAMP tau).
    """
    H, R = col.height, col.radius
    ramp_time = co.RAMP * col.tau if ramp_time is None else ramp_time
    tol = 1e-9 * H

    def top(X):
        return np.abs(X[1] - H) < tol

    cons = [Constraint("u", lambda X: X[0] < tol, 0.0, 0),
            Constraint("u", lambda X: np.abs(X[0] - R) < tol, 0.0, 0),
            Constraint("u", lambda X: X[1] < tol, 0.0, 1)]
    loads = []
    if test is not None:
        cons.append(Constraint("p", top, 0.0))                # the bath: drained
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
                          order=col.order, model=co.tissue_model(col),
                          D_f=col.D_f * col.D_f_factor,
                          fields={"rho0_c": col.rho, "rho0_c_ini": col.rho,
                                  "rho0_f_sat": col.rho},
                          constraints=cons, loads=loads)


equilibrated_lu = get_linear_solver("superlu", equilibrate=True)
"""SuperLU of the row- then column-equilibrated system (module docstring: why)."""


SOLVER = {"solver": "monolithic", "safeguard": None, "linear_solver": equilibrated_lu,
          "max_cuts": 0}
"""The options of ``march`` (module docstring)."""


@dataclass
class History:
    """The loaded face per time: t (s); top_displacement (m, positive upward); top_stress
    (Pa, compressive positive, the reaction per reference area); outflow (kg/m^2/s, outward
    positive, the bath's reaction per reference area); fluid_mass (kg per radian); per
    step the Newton iterations; wall time (s); area: int_top R dR (m^2 per radian)."""

    t: np.ndarray
    top_displacement: np.ndarray
    top_stress: np.ndarray
    outflow: np.ndarray
    fluid_mass: np.ndarray
    area: float
    iterations: list = field(default_factory=list)
    wall_s: float = 0.0

    @property
    def cumulative_outflow(self) -> np.ndarray:
        """sum_{k <= n} dt_k Q_k, kg per radian (Q the outflow per radian)."""
        return np.concatenate([[0.0], np.cumsum(np.diff(self.t) * self.outflow[1:])]) * self.area

    @property
    def mass_balance_error(self) -> float:
        """max_n |cumulative outflow - (m_0 - m_n)| / max_n |m_0 - m_n|."""
        lost = self.fluid_mass[0] - self.fluid_mass
        return float(np.max(np.abs(self.cumulative_outflow - lost)) / np.max(np.abs(lost)))

    def value(self, test: str) -> np.ndarray:
        """The compared quantity: u_top (creep) or the platen stress (relaxation)."""
        return self.top_displacement if test == "creep" else self.top_stress


def top_dofs(pb: CoupledProblem, col: co.Column) -> np.ndarray:
    """The scalar dofs on the top face Z = h."""
    return np.flatnonzero(np.abs(pb.asm.basis.doflocs[1] - col.height) < 1e-9 * col.height)


def confined_march(col: co.Column, times, *, test: str = "creep",
                   ramp_time: float | None = None) -> History:
    """Backward Euler through ``times`` (s) with the drained top (module docstring).
    Raises ``reference.coupling.march.CoupledStepError`` if a step does not converge."""
    times = np.asarray(times, dtype=float)
    pb = column_problem(col, test=test, ramp_time=ramp_time)
    twin = column_problem(col)
    face = top_dofs(pb, col)
    t0 = time.perf_counter()
    run = march(pb, pb.initial_state(rho0_f=col.rho), times, **SOLVER)
    wall = time.perf_counter() - t0
    zeros = np.zeros(times.size)
    hist = History(times, zeros.copy(), zeros.copy(), zeros.copy(), zeros.copy(),
                   area=col.radius**2 / 2.0, iterations=[r.iterations for r in run.records],
                   wall_s=wall)
    for n, x in enumerate(run.states):
        hist.top_displacement[n] = pb.layout.split(x)["u"][2 * face + 1].mean()
        hist.fluid_mass[n] = pb.total_fluid_mass(x)
        if n:
            ctx = StepContext(t=times[n], dt=times[n] - times[n - 1], scheme="be",
                              history=(run.states[n - 1],))
            hist.top_stress[n] = -twin.residual(x, ctx, ("u",))["u"][2 * face + 1].sum() / hist.area
            hist.outflow[n] = pb.bath_outflow(x, ctx).sum() / hist.area
    return hist


# ----------------------------------------------------------------- the load pair

@dataclass
class Response:
    """The load pair +-strain (module docstring): the odd part (the linear response) and the
    even part (the nonlinearity residual) of :meth:`History.value`; the runs (+eps, -eps,
    then +-2 eps if extrapolated)."""

    odd: np.ndarray
    even: np.ndarray
    runs: list


def linear_response(col: co.Column, times, test: str = "creep", *,
                    extrapolate: bool = False) -> Response:
    """Run +strain and -strain; return the odd and even parts (module docstring).

    extrapolate : also run +-2 strain and return (4 odd(eps) - odd(2 eps) / 2) / 3, whose
        nonlinearity is O(eps^4) instead of O(eps^2) (Richardson in the load: the odd part
        per unit strain is L + c eps^2 + O(eps^4)).
    """
    def pair(strain):
        a, b = (confined_march(replace(col, strain=s), times, test=test)
                for s in (abs(strain), -abs(strain)))
        return [a, b], (a.value(test) - b.value(test)) / 2, (a.value(test) + b.value(test)) / 2

    runs, odd, even = pair(col.strain)
    if extrapolate:
        runs2, odd2, _ = pair(2.0 * col.strain)
        odd, runs = (4.0 * odd - odd2 / 2.0) / 3.0, runs + runs2
    return Response(odd, even, runs)


# ----------------------------------------------------------------- studies

SPACE_LEVELS = {"quick": (2, 4, 8), "full": (2, 4, 8, 16)}
SPACE_STEPS = 20
TIME_LEVELS = {"quick": (10, 20, 40), "full": (10, 20, 40, 80, 160)}
TIME_MESH = 4        # space error 1.4e-5 (creep), 5.3e-5 (relaxation): < 1/600 of the
                     # quick study's time errors, 1/175 of the full study's finest
Q1_KAPPAS = (1e4, 1e6, 1e7, 1e9)
Q1_LEVELS = (8, 16, 32, 64, 128)

FLOOR_MARGIN = 10.0
"""Orders are read from the finest pair whose finer error is above 10 x the model floor."""
ORDER_TOL = {"space": 0.5, "time": 0.2}
"""Tolerances on that order. Space 0.5: the coarse Q2 levels are pre-asymptotic (the layer
sqrt(c t) at t = T_MIN tau is 0.3 h, one n_z = 2 element; measured pairs 5.36, 4.11, 4.06
in creep and 5.92, 4.19, 3.98 in relaxation for n_z = 2 ... 16, the last ones below 10x
the model floor). Time 0.2: BE's O(dt^2) remainder on the graded grid (measured pairs 0.90,
0.95, 0.98, 0.99 in creep and 0.84, 0.86, 0.95, 0.98 in relaxation for n_t = 10 ... 160)."""


@dataclass
class Study:
    """A refinement study: levels (n_z or n_t), errors and their caps, the even part of the
    load pair, observed orders, wall time (s)."""

    test: str
    refine: str
    element: str
    levels: list
    errors: list
    caps: list
    nonlinearity: list
    wall_s: float
    floor: float = 0.0

    @property
    def expected(self) -> float:
        return EXPECTED_ORDER[(self.element, self.refine)]

    @property
    def orders(self) -> list[float]:
        return list(observed_orders(1.0 / np.asarray(self.levels, float), self.errors))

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
        return {"order": bool(abs(self.asymptotic_order - self.expected)
                              <= ORDER_TOL[self.refine]),
                "caps": bool(all(e <= c for e, c in zip(self.errors, self.caps))),
                "monotone": bool(all(np.diff(self.errors) < 0))}

    def to_json(self) -> dict:
        return {**asdict(self), "expected": self.expected, "orders": self.orders,
                "asymptotic_order": self.asymptotic_order,
                "order_tolerance": ORDER_TOL[self.refine], "passed": self.passed}

    def table(self) -> str:
        head = "n_z" if self.refine == "space" else "n_t"
        rows = [f"{self.test}, {self.refine}, {self.element} (expected order {self.expected:g} "
                f"+- {ORDER_TOL[self.refine]:g}; asymptotic {self.asymptotic_order:.2f}; "
                f"model floor {self.floor:.1e}; {self.wall_s:.1f} s)",
                f"  {head:>5} {'error':>11} {'order':>6} {'cap':>10} {'even part':>10}"]
        for i, (n, e) in enumerate(zip(self.levels, self.errors)):
            o = f"{self.orders[i - 1]:6.2f}" if i else "      "
            rows.append(f"  {n:5d} {e:11.3e} {o} {self.caps[i]:10.2e} {self.nonlinearity[i]:10.2e}")
        return "\n".join(rows)


def space_study(test: str = "creep", levels=SPACE_LEVELS["quick"], *, n_steps: int = SPACE_STEPS,
                column: co.Column | None = None) -> Study:
    """The load-extrapolated odd part of the load pair against the BE oracle on one time
    grid (n_steps), over n_z ``levels``; caps ``space_cap`` with the extrapolated floor."""
    base = column or co.Column()
    floor = co.extrapolated_nonlinearity(test, base.strain)
    t0 = time.perf_counter()
    errs, caps, nl = [], [], []
    for n_z in levels:
        col = replace(base, n_z=n_z)
        times = co.time_grid(col, test, n_steps)
        r = linear_response(col, times, test, extrapolate=True)
        errs.append(co.history_error(col, test, times, r.odd, co.oracle_value(col, times, test)))
        caps.append(co.space_cap(col, test, times, floor=floor))
        nl.append(co.history_error(col, test, times, r.even, 0.0))
    return Study(test, "space", f"Q{base.order}", list(levels), errs, caps, nl,
                 time.perf_counter() - t0, floor)


def time_study(test: str = "creep", levels=TIME_LEVELS["quick"], *, n_z: int = TIME_MESH,
               column: co.Column | None = None) -> Study:
    """The odd part of the load pair against the series over n_t ``levels`` on an n_z mesh.
    Cap (triangle inequality): the BE oracle's own distance from the series on the same
    grid plus ``space_cap``."""
    col = replace(column or co.Column(), n_z=n_z)
    t0 = time.perf_counter()
    errs, caps, nl = [], [], []
    for n_t in levels:
        times = co.time_grid(col, test, n_t)
        r = linear_response(col, times, test)
        exact = co.series(col, test, times)
        errs.append(co.history_error(col, test, times, r.odd, exact))
        caps.append(co.history_error(col, test, times, co.oracle_value(col, times, test), exact)
                    + co.space_cap(col, test, times))
        nl.append(co.history_error(col, test, times, r.even, 0.0))
    return Study(test, "time", f"Q{col.order}", list(levels), errs, caps, nl,
                 time.perf_counter() - t0, co.odd_nonlinearity(test, col.strain))


def q1_locking_study(kappas=Q1_KAPPAS, levels=Q1_LEVELS) -> dict[float, Study]:
    """Q1 creep space studies at the fluid bulk moduli ``kappas`` (Pa): the locking of the
    module docstring."""
    return {k: space_study("creep", levels, column=co.Column(order=1, kappa_f=k))
            for k in kappas}


# ----------------------------------------------------------------- the scene

SCENE = {"quick": {"n_z": 4, "n_t": 20}, "full": {"n_z": 8, "n_t": 40}}
SIGN_CONVENTION = ("top_displacement: m, positive upward (Z axis), so compression is "
                   "negative; top_stress: Pa, the platen reaction per reference area, "
                   "compressive positive; outflow: kg/m^2/s per reference area, outward "
                   "positive; t: s")


def scene_test(col: co.Column, test: str, n_t: int) -> dict:
    """One test of the scene: the load pair (its compressive run is the history), the
    series and the BE oracle at the same times, errors and checks."""
    times = co.time_grid(col, test, n_t)
    r = linear_response(col, times, test)
    run = r.runs[0]
    exact, be = co.series(col, test, times), co.oracle_value(col, times, test)
    cap = co.space_cap(col, test, times)

    def err(a, b, t_min=co.T_MIN):
        return co.history_error(col, test, times, a, b, t_min)

    e_odd_be, e_odd_series, e_be_series = err(r.odd, be), err(r.odd, exact), err(be, exact)
    mass_error = max(h.mass_balance_error for h in r.runs)
    return {
        "history": {"t": times, "top_displacement": run.top_displacement,
                    "top_stress": run.top_stress, "outflow": run.outflow,
                    "cumulative_outflow": run.cumulative_outflow,
                    "fluid_mass_lost": run.fluid_mass[0] - run.fluid_mass},
        "quantity": "top_displacement" if test == "creep" else "top_stress", "tau": col.tau,
        "series": exact, "backward_euler": be, "linear_part": r.odd, "even_part": r.even,
        "error": {
            "measured_from": f"t >= {co.T_MIN} tau" + (f", not within {co.T_MIN} tau after t0"
                                                       if test == "relaxation" else ""),
            "scale": co.scale_of(col, test),
            "history_vs_series": err(run.value(test), exact),
            "history_vs_series_all_times": err(run.value(test), exact, 0.0),
            "linear_part_vs_series": e_odd_series,
            "linear_part_vs_backward_euler": e_odd_be,
            "backward_euler_vs_series": e_be_series,
            "even_part_max": err(r.even, 0.0, 0.0),
            "space_cap": cap,
            "mass_balance": mass_error, "mass_balance_tolerance": MASS_RTOL,
        },
        "checks": {"space: |linear part - BE| <= space_cap": bool(e_odd_be <= cap),
                   "time: |linear part - series| <= |BE - series| + space_cap":
                       bool(e_odd_series <= e_be_series + cap),
                   "mass: |cumulative outflow - mass lost| <= MASS_RTOL mass lost":
                       bool(mass_error <= MASS_RTOL)},
        "iterations_per_step": float(np.mean([i for h in r.runs for i in h.iterations])),
        "wall_s": sum(h.wall_s for h in r.runs),
    }


CSV_COLUMNS = (("t_s", None), ("top_displacement_m", "top_displacement"),
               ("top_stress_Pa", "top_stress"), ("outflow_kg_m2_s", "outflow"),
               ("cumulative_outflow_kg", "cumulative_outflow"),
               ("fluid_mass_lost_kg", "fluid_mass_lost"))


def _write_csv(path: str, results: dict) -> None:
    extra = ("series", "backward_euler", "linear_part", "even_part")
    with atomic_path(path, suffix=".csv") as tmp:
        with open(tmp, "w", newline="") as fh:
            w = csv.writer(fh)
            w.writerow(["test", "T", *(c for c, _ in CSV_COLUMNS), *extra])
            for test, r in results.items():
                h = r["history"]
                for i, t in enumerate(h["t"]):
                    w.writerow([test, repr(float(t / r["tau"])), repr(float(t)),
                                *(repr(float(h[k][i])) for _, k in CSV_COLUMNS[1:]),
                                *(repr(float(r[k][i])) for k in extra)])


def _plot(path: str, col: co.Column, results: dict) -> None:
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
        ax = axs[0, j]
        ax.plot(Tf, sign * co.series(col, test, Tf * col.tau) / scale, "k-", lw=1.2,
                label="series (verification.biphasic)")
        ax.plot(T, sign * np.asarray(r["backward_euler"]) / scale, "c--", lw=1,
                label="BE in time, exact in space")
        ax.plot(T, sign * value / scale, "o", ms=3.5, mfc="none", color="tab:red",
                label=f"FE Q{col.order}, n_z = {col.n_z}")
        ax.set_ylabel("-u_top / (eps h)" if test == "creep" else "s / (H_A eps0)")
        ax.set_title(f"{test}: kappa_f = {col.kappa_f:g} Pa, eps = {abs(col.strain):g}, "
                     f"tau = {col.tau:g} s")
        ax.legend(fontsize=7)
        ax.grid(True, lw=0.3)
        ax = axs[1, j]
        low = np.inf
        for y, lab, sty in ((np.abs(value - np.asarray(r["series"])), "|FE - series|", "-"),
                            (np.abs(np.asarray(r["linear_part"]) - np.asarray(r["backward_euler"])),
                             "|odd part of +-eps - BE| (space error)", "-"),
                            (np.abs(np.asarray(r["even_part"])), "|even part| (nonlinearity)",
                             ":")):
            y = np.maximum(y[1:] / scale, 1e-12)
            low = min(low, float(y.min()))
            ax.semilogy(T[1:], y, sty, label=lab)
        ax.set_ylim(bottom=0.5 * low)
        ax.axvspan(0.0, co.T_MIN, color="0.9", lw=0)
        if test == "relaxation":
            ax.axvspan(co.RAMP, co.RAMP + co.T_MIN, color="0.9", lw=0)
        ax.set_xlabel("T = t / tau")
        ax.set_ylabel("error / scale (grey: not measured)")
        ax.legend(fontsize=7)
        ax.grid(True, which="both", lw=0.3)
    fig.suptitle("Confined compression: the coupled upper bound against linear biphasic theory")
    fig.tight_layout()
    save_figure_atomic(fig, path)
    plt.close(fig)


def _parameters(col: co.Column, results: dict, n_t: int) -> dict:
    schedule = {test: {"scheme": "backward Euler (BE)", "n_steps": n_t,
                       "times_s": r["history"]["t"],
                       "rule": ("t_i = t_end (i/n)^2, t_end = 2 tau" if test == "creep" else
                                "graded (i/n)^2 over [0, t0] (n/4 steps) and over [t0, 2 tau]"),
                       "first_dt_s": float(np.diff(r["history"]["t"])[0]),
                       "last_dt_s": float(np.diff(r["history"]["t"])[-1])}
                for test, r in results.items()}
    return {
        "load": col.load, "load_unit": "Pa (compressive traction, creep)",
        "height": col.height, "height_unit": "m",
        "permeability": col.permeability, "permeability_unit": "m^4/(N s) = D_f / rho",
        "aggregate_modulus": col.aggregate_modulus, "aggregate_modulus_unit": "Pa",
        "D_f": col.D_f, "D_f_unit": "s", "kappa_f": col.kappa_f, "kappa_f_unit": "Pa",
        "rho": col.rho, "rho_unit": "kg/m^3 (rho0^f_ini = rho0^f_sat = rho0^c)",
        "tau": col.tau, "tau_unit": "s (h^2 / (H_A k))",
        "strain": col.strain, "final_strain": col.strain, "ramp_time": co.RAMP * col.tau,
        "ramp_time_unit": "s", "radius": col.radius, "radius_unit": "m", "cavitation": False,
        "mesh": {"geometry": "axisymmetric", "n_r": 1, "n_z": col.n_z, "order": col.order,
                 "element": f"Q{col.order}", "formulation": "fbar"},
        "dt_schedule": schedule,
        "solver": {"name": "reference.coupling.march.march, monolithic Newton of "
                           "reference.coupling.solvers (every block), rtol 1e-10",
                   "options": {k: getattr(v, "__name__", v) for k, v in SOLVER.items()},
                   "drained_face": "p = 0 on the top face: a bath (CoupledProblem.bath); "
                                   "outflow = bath_outflow summed / (radius^2 / 2)"},
    }


def run_confined(json_path: str | None = None, csv_path: str | None = None,
                 plot_path: str | None = None, quick: bool = False,
                 out_dir: str | None = None, progress: bool = False) -> int:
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
    col = co.Column(n_z=cfg["n_z"])
    t_wall = time.perf_counter()
    jobs = [("creep", lambda: scene_test(col, "creep", cfg["n_t"])),
            ("relaxation", lambda: scene_test(col, "relaxation", cfg["n_t"]))]
    if not quick:
        for test in ("creep", "relaxation"):
            jobs += [(f"{test}_space", lambda test=test: space_study(test)),
                     (f"{test}_time", lambda test=test: time_study(test))]
    done = {}
    from tqdm import tqdm

    for name, job in tqdm(jobs, desc="confined-compression", unit="run", file=sys.stderr,
                          disable=not progress, leave=False):
        done[name] = job()
    results = {t: done[t] for t in ("creep", "relaxation")}
    studies = {k: v for k, v in done.items() if k not in results}
    checks = {f"{t}: {k}": v for t, r in results.items() for k, v in r["checks"].items()}
    checks.update({f"{name}: {k}": v for name, st in studies.items()
                   for k, v in st.passed.items()})
    passed = all(checks.values())
    _print(col, results, studies, passed, checks)
    creep, relax = results["creep"], results["relaxation"]
    summary = {
        "schema": "growthref.confined/1",
        "scene": "confined-compression", "quick": quick, "passed": passed, "checks": checks,
        "sign_convention": SIGN_CONVENTION,
        "parameters": _parameters(col, results, cfg["n_t"]),
        "history": {**creep["history"], "series": creep["series"],
                    "error_vs_series": creep["history"]["top_displacement"] - creep["series"]},
        "creep": {k: v for k, v in creep.items() if k != "tau"},
        "relaxation": {k: v for k, v in relax.items() if k != "tau"},
        "nonlinearity": {"drained_settlement_relative":
                             co.drained_settlement_nonlinearity(col.strain),
                         "odd_part_floor": {t: co.odd_nonlinearity(t, col.strain)
                                            for t in results}},
        "refinement": {name: st.to_json() for name, st in studies.items()},
        "wall_s": time.perf_counter() - t_wall,
        "provenance": provenance(parameters=TENDON, column=asdict(col),
                                 equations=["linearmombalance", "massbalance1", "fluidflux",
                                            "Pf", "cavitation"],
                                 readings={"R3": "h = kappa_f (J^ef - 1)",
                                           "R11": "M^f = D^f J GRAD p on Omega_0",
                                           "N3": "H_A = network small-strain A_zzzz"}),
    }
    for path, write in ((json_path, lambda p: write_json_atomic(p, summary)),
                        (csv_path, lambda p: _write_csv(p, results)),
                        (plot_path, lambda p: _plot(p, col, results))):
        if path:
            write(path)
            print(f"wrote {path}")
    return 0 if passed else 1


def _print(col, results, studies, passed, checks) -> None:
    print(f"Confined compression, Q{col.order} n_z = {col.n_z}, kappa_f = {col.kappa_f:g} Pa, "
          f"H_A = {col.aggregate_modulus:.6g} Pa, k = {col.permeability:.4g} m^4/(N s), "
          f"h = {col.height:.4g} m, tau = {col.tau:g} s, eps = {col.strain:g}")
    for test, r in results.items():
        e = r["error"]
        print(f"  {test:<10} |FE - series| {e['history_vs_series']:.3e}  "
              f"|odd - series| {e['linear_part_vs_series']:.3e}  "
              f"|BE - series| {e['backward_euler_vs_series']:.3e}  "
              f"|odd - BE| {e['linear_part_vs_backward_euler']:.3e} (cap {e['space_cap']:.2e})  "
              f"even part {e['even_part_max']:.2e}  mass balance {e['mass_balance']:.1e}  "
              f"{r['iterations_per_step']:.2f} it/step  {r['wall_s']:.1f} s")
    for st in studies.values():
        print(st.table())
    failed = [k for k, v in checks.items() if not v]
    print("PASS" if passed else f"FAIL: {failed}")


def main() -> int:
    return run_confined(quick=True)


if __name__ == "__main__":
    raise SystemExit(main())
