"""The shared time integration (``reference.fem.timeint``): the step weights, the one BDF2
start rule every field uses, and the source balance it buys between two fields that
exchange mass (solute -> collagen, Pi^c = -Pi^s), with its negative control (the old CN
start of the collagen)."""

from __future__ import annotations

import numpy as np
import pytest
import sympy as sp

from mms import solute as ms
from reference.fem import timeint
from reference.fem.spaces import interval_mesh, scalar_basis
from reference.transport import solute as so
from reference.transport.collagen import (
    collagen_step,
    integrate_collagen,
    michaelis_menten_collagen_source,
)
from reference.transport.fluid import march
from verification import solute_studies as st
from verification.fluid_studies import swelling_problem

# Source balance tolerance, relative to the total (solute + collagen) mass. Each solute step
# is solved by Newton to 1e-12 of its residual's scale (SoluteProblem.newton_rtol); the sum of
# its rows (test function w = 1) is dt times the step's mass defect, and Newton's quadratic
# convergence leaves far less than its tolerance (measured <= 6e-14 relative over 10 steps,
# round-off 1e-16 at 20 and 40). The collagen update is explicit (round-off). 1e-12 is
# therefore the solver tolerance, while the mismatched start of the control leaves
# >= 1.1e-4 (measured at 40 steps).
BALANCE_RTOL = 1e-12
T_END = 1.0


# --------------------------------------------------------------------------- (a) weights


def test_formulas():
    be, cn, bdf2 = (timeint.formula(s) for s in ("be", "cn", "bdf2"))
    assert (be.a, be.theta) == ((1.0, -1.0, 0.0), 1.0)
    assert (cn.a, cn.theta) == ((1.0, -1.0, 0.0), 0.5)
    assert (bdf2.a, bdf2.theta) == ((1.5, -2.0, 0.5), 1.0)
    for w in (be, cn, bdf2):
        # consistency: exact for u = 1 (sum a = 0) and u = t (a[0] - a[2] = 1)
        assert sum(w.a) == 0.0 and w.a[0] - w.a[2] == 1.0
    assert [w.uses_history for w in (be, cn, bdf2)] == [False, False, True]
    assert [w.uses_old_rate for w in (be, cn, bdf2)] == [False, True, False]


def test_bdf2_start_rule_is_backward_euler():
    assert timeint.BDF2_START == "be"
    assert timeint.weights("bdf2", 1) == timeint.formula("be")
    for n in (2, 3, 50):
        assert timeint.weights("bdf2", n) == timeint.formula("bdf2")
    for s in ("be", "cn"):
        assert all(timeint.weights(s, n) == timeint.formula(s) for n in (1, 2, 7))
    assert timeint.weights("bdf2", 1, start="cn") == timeint.formula("cn")
    assert [timeint.history_needed("bdf2", n) for n in (1, 2, 3)] == [False, True, True]
    assert not any(timeint.history_needed(s, n) for s in ("be", "cn") for n in (1, 2))


@pytest.mark.parametrize("kwargs,name", [
    ({"scheme": "rk4", "step": 1}, "scheme"),
    ({"scheme": "steady", "step": 1}, "scheme"),
    ({"scheme": "bdf2", "step": 0}, "step"),
    ({"scheme": "bdf2", "step": -2}, "step"),
    ({"scheme": "be", "step": 1.5}, "step"),
    ({"scheme": "be", "step": True}, "step"),
    ({"scheme": "bdf2", "step": 1, "start": "bdf2"}, "start"),
    ({"scheme": "bdf2", "step": 2, "dt": 0.1, "dt_prev": 0.2}, "dt"),
])
def test_bad_arguments_raise_naming_them(kwargs, name):
    with pytest.raises(ValueError, match=rf"^{name}\b"):
        timeint.weights(**kwargs)


def test_variable_dt_only_where_bdf2_needs_the_history():
    # BDF2's start, BE and CN have no history: a change of dt is fine there
    timeint.weights("bdf2", 1, dt=0.1, dt_prev=0.2)
    timeint.weights("cn", 5, dt=0.1, dt_prev=0.2)
    timeint.weights("bdf2", 2, dt=0.1, dt_prev=0.1 * (1 + 1e-12))   # round-off of times
    with pytest.raises(ValueError, match="constant time step"):
        integrate_collagen(np.ones(2), lambda t: 0.0, [0.0, 0.1, 0.3], scheme="bdf2")
    prob, u0 = swelling_problem(n=4, geometry="1d")
    with pytest.raises(ValueError, match="constant time step"):
        march(prob, u0, [0.0, 0.1, 0.3], scheme="bdf2")


@pytest.mark.parametrize("scheme,order", [("be", 1.0), ("cn", 2.0), ("bdf2", 2.0)])
def test_weights_give_the_order_and_their_own_mass_balance(scheme, order):
    """u' = G(t) = cos t (a pure source): the weights integrate it at the scheme's order,
    and the increments of :func:`timeint.increment` add up to u_N - u_0 (round-off)."""
    errs = []
    for N in (20, 40, 80):
        dt = T_END / N
        u, c, cum = [0.0], 0.0, 0.0
        for n in range(1, N + 1):
            w = timeint.weights(scheme, n)
            r_new, r_old = dt * np.cos(n * dt), dt * np.cos((n - 1) * dt)
            rate = w.theta * r_new + (1.0 - w.theta) * r_old
            u.append(float((rate + w.history(u[-1], u[-2] if w.uses_history else None))
                           / w.a[0]))
            c = timeint.increment(w, r_new, c, r_old)
            cum += c
        assert cum == pytest.approx(u[-1] - u[0], rel=1e-13)
        errs.append(abs(u[-1] - np.sin(T_END)))
    rates = np.log2(np.array(errs[:-1]) / errs[1:])
    assert np.all(np.abs(rates - order) < 0.1), rates


def test_every_field_starts_bdf2_with_the_shared_rule(monkeypatch):
    """BDF2's first step is one BE step in the fluid, the collagen and the solute (the same
    state to round-off), and a changed ``timeint.BDF2_START`` reaches the fluid and the
    collagen, i.e. neither keeps a private start rule."""
    prob, u0 = swelling_problem(n=8, geometry="1d")
    times = [0.0, 0.5, 1.0]
    first = {s: march(prob, u0, times, scheme=s).states[1] for s in ("be", "bdf2", "cn")}
    np.testing.assert_allclose(first["bdf2"], first["be"], rtol=1e-14)
    # without a step number the BDF2 formula needs the history; with step=1 it is the start
    with pytest.raises(ValueError, match="u_older"):
        prob.step(u0, dt=0.5, t_new=0.5, scheme="bdf2")
    assert prob.step(u0, dt=0.5, t_new=0.5, scheme="bdf2", step=1).scheme == "be"

    def source(t):
        return np.array([np.cos(t), 2.0 + t])

    col = {s: integrate_collagen(np.ones(2), source, times, scheme=s)[1] for s in ("be", "bdf2")}
    np.testing.assert_array_equal(col["bdf2"], col["be"])
    np.testing.assert_array_equal(
        collagen_step(np.ones(2), Pi_c_new=source(0.5), dt=0.5, scheme="bdf2", step=1), col["be"])

    sol, u0s = _closed_solute_problem()
    one = {s: sol.march(u0s, t0=0.0, dt=0.1, n_steps=1, scheme=s).u for s in ("be", "bdf2")}
    np.testing.assert_array_equal(one["bdf2"], one["be"])

    monkeypatch.setattr(timeint, "BDF2_START", "cn")
    np.testing.assert_allclose(march(prob, u0, times, scheme="bdf2").states[1], first["cn"],
                               rtol=1e-14)
    cn = integrate_collagen(np.ones(2), source, times, scheme="cn")[1]
    np.testing.assert_array_equal(integrate_collagen(np.ones(2), source, times,
                                                     scheme="bdf2")[1], cn)
    # the solute steps are implicit only: a CN start is refused, not silently replaced
    with pytest.raises(ValueError, match="implicit"):
        sol.march(u0s, t0=0.0, dt=0.1, n_steps=1, scheme="bdf2")


# --------------------------------------------------------------------------- (b), (c) balance


def _closed_solute_problem(n: int = 16):
    """1D original form, a . n = 0 at both ends (m^f = x (1 - x)), no Dirichlet or Neumann
    data (no flux through the boundary), the Michaelis-Menten sink of TENDON (as in
    tests/transport/test_solute_gaps.py), and a nonuniform start."""
    x = sp.Symbol("x", real=True)
    man = ms.manufacture(geometry="1d", form="original", rho_s=sp.Integer(0),
                         m_f=(x * (1 - x),), rho_f=2 + x / 2, D=1e-3, source=ms.no_source())
    space = so.SoluteSpace(scalar_basis(interval_mesh(n), 1, extra=4), "1d")
    prob = so.SoluteProblem(space=space, D=1e-3, fluid=st.fluid_of(man, space),
                            source=so.michaelis_menten_source(**st.MM), form="original",
                            tau="tezduyar")
    return prob, 0.5 + 0.4 * np.cos(3 * np.pi * space.basis.doflocs[0])


def _solute_and_collagen(n_steps: int, *, collagen_start: str | None = None):
    """The solute marched by BDF2, then the collagen it feeds (Pi^c = J pi^c = -pi^s at the
    solute's quadrature points, J = 1) integrated by BDF2 at the same times from the same
    source evaluations. ``collagen_start`` replaces the shared start rule for the collagen
    only (the negative control). Returns (total masses, solute mass change)."""
    prob, u0 = _closed_solute_problem()
    space = prob.space
    mar = prob.march(u0, t0=0.0, dt=T_END / n_steps, n_steps=n_steps, scheme="bdf2",
                     record=True)
    state_at = dict(zip(mar.times, mar.states))

    def Pi_c(t):
        return michaelis_menten_collagen_source(rho_s=space.interpolate(state_at[t])[0],
                                                J=1.0, **st.MM)

    c0 = np.full(space.dx.shape, 1.0)
    with pytest.MonkeyPatch.context() as mp:
        if collagen_start is not None:
            mp.setattr(timeint, "BDF2_START", collagen_start)
        collagen = integrate_collagen(c0, Pi_c, mar.times, scheme="bdf2")
    total = np.asarray(mar.mass) + np.array([space.integrate(c) for c in collagen])
    return total, mar.mass[-1] - mar.mass[0]


def assert_source_balance(total: np.ndarray, rtol: float = BALANCE_RTOL) -> float:
    """Assert the total mass history is constant to ``rtol`` (relative); returns the drift."""
    drift = float(np.max(np.abs(total - total[0])) / abs(total[0]))
    assert drift <= rtol, f"source balance violated: relative drift {drift:.3e} > {rtol:.0e}"
    return drift


@pytest.mark.parametrize("n_steps", [10, 20, 40])
def test_solute_plus_collagen_mass_is_conserved(n_steps):
    """The bug: the solute started BDF2 by BE, the collagen by CN, leaving an O(dt^2)
    source-balance error. With the shared start rule, int (rho^s + rho0^c) is conserved to
    solver tolerance while the sink converts 0.44 of the solute's 0.5 (total 1.5, kg/m^2)."""
    total, change = _solute_and_collagen(n_steps)
    assert abs(change) > 0.2 * total[0]                   # the source did convert mass
    assert_source_balance(total)


def test_old_cn_start_of_the_collagen_fails_the_balance():
    """Negative control: the collagen started by CN (the old rule), the solute by BE. The
    first step's increments differ by dt (Pi^1 - Pi^0) / 2 = O(dt^2): the balance check
    fails for that reason (its own message), with the drift falling by 4 per halving."""
    drifts = []
    for n_steps in (10, 20, 40):
        total, _ = _solute_and_collagen(n_steps, collagen_start="cn")
        with pytest.raises(AssertionError, match="source balance violated"):
            assert_source_balance(total)
        drifts.append(float(np.max(np.abs(total - total[0])) / abs(total[0])))
    rates = np.log2(np.array(drifts[:-1]) / drifts[1:])
    assert np.all(np.abs(rates - 2.0) < 0.1), (drifts, rates)
    assert min(drifts) > 1e7 * BALANCE_RTOL, drifts        # measured >= 1.1e-4
