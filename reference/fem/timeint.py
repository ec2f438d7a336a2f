"""Time integration of the field problems: the one set of step weights every field uses.

Every transient field problem of the model is a balance du/dt = G(u, t) (weak form or
pointwise): the fluid ``(massbalcurr)`` / ``(massbalance1)`` (``reference.transport.fluid``),
the collagen ``(massbalance1)`` with iota = c (``reference.transport.collagen``) and the
solute ``(stabilizedmassbal)`` (``reference.transport.solute``). One step from t_n to
t_{n+1} = t_n + dt of every scheme here is

    (a[0] u^{n+1} + a[1] u^n + a[2] u^{n-1}) / dt = theta G^{n+1} + (1 - theta) G^n

with the coefficients (:class:`StepWeights`)

    scheme  a                    theta   order
    be      (1, -1, 0)           1       1      backward Euler (the paper, all transport)
    cn      (1, -1, 0)           1/2     2      Crank-Nicolson
    bdf2    (3/2, -2, 1/2)       1       2      BDF2, constant dt only

(consistency, exact for u = const and u = t: sum(a) = 0 and a[0] - a[2] = 1).

Where they are applied: the fluid ``(massbalcurr)`` / ``(massbalance1)`` in
``fluid.FluidStep`` (all three schemes, u the nodal values, G the weak rate), the collagen
``(massbalance1)`` pointwise in ``collagen.collagen_step`` (all three), the solute
``(stabilizedmassbal)`` in ``solute.SoluteProblem.march`` (BE and BDF2: theta = 1, the rate
written as (a[0] u^{n+1} - h) / dt with the history h of :meth:`StepWeights.history`).

Start rule
----------
BDF2 needs u^{n-1}, which the first step does not have. Its first step is one step of
:data:`BDF2_START` = "be", backward Euler, for every field. The global order stays 2: the
start's local error O(dt^2) enters once and BDF2 propagates it stably, so the error at a
fixed time is O(dt^2). Backward Euler rather than Crank-Nicolson because (i) BE is
L-stable, so the start damps stiff transients, and it is also safe for the quasi-static
mechanics constraint of the coupled system (an algebraic equation: CN would enforce it only
as the average of t_n and t_{n+1}, which leaves an undamped (-1)^n error mode; BE enforces
it at t_{n+1}), and (ii) with one shared rule two fields that exchange mass
(Pi^c = -Pi^s, Pi^c = -Pi^f) apply the same quadrature to the same source evaluations, so
their total mass is conserved to solver tolerance. With different
start rules (say the solute by BE and the collagen by CN) the first step's increments differ
by dt (G^1 - G^0) / 2 = O(dt^2), an error BDF2 then carries along
(``tests/transport/test_timeint.py`` has this as its negative control).

Variable steps: only constant-dt BDF2 is implemented. :func:`weights` raises ValueError
when a step that needs the history (:func:`history_needed`) has dt different from the
previous step's.

Mass bookkeeping
----------------
With a test function w = 1 (or pointwise, for a rate equation) the scheme applied to the
total m = int u is the same formula, with S the rate of the sources and boundary inflow,

    a[0] m_{n+1} + a[1] m_n + a[2] m_{n-1} = dt (theta S_{n+1} + (1 - theta) S_n).

Since sum(a) = 0 this is, for the increments c_{n+1} = m_{n+1} - m_n,

    a[0] c_{n+1} - a[2] c_n = dt (theta S_{n+1} + (1 - theta) S_n)

(:func:`increment`): the cumulative sum of these c is the mass the scheme itself converts or
lets in, equal to m_N - m_0 to solver tolerance when nothing else changes m.

Symbols -> names: u -> the field's unknown, G -> its rate, a -> ``StepWeights.a``,
theta -> ``StepWeights.theta``, dt (s).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

SCHEMES = ("be", "bdf2", "cn")

BDF2_START = "be"
"""The one-step scheme of BDF2's first step, for every field (see the module docstring)."""

_START_SCHEMES = ("be", "cn")

# constant-step test of BDF2: |dt_n - dt_{n-1}| <= CONSTANT_DT_ATOL + CONSTANT_DT_RTOL dt_{n-1}
# (numpy.isclose; the values of the fluid march's former check). Times built as t0 + n dt or
# by linspace differ from constant steps by round-off of t, ~1e-16 |t|, far below this.
CONSTANT_DT_RTOL = 1e-9
CONSTANT_DT_ATOL = 1e-8   # s


@dataclass(frozen=True)
class StepWeights:
    """The coefficients of one step (see the module docstring).

    du/dt ~ (a[0] u^{n+1} + a[1] u^n + a[2] u^{n-1}) / dt, and the rate is
    theta G(t_{n+1}) + (1 - theta) G(t_n).

    Attributes
    ----------
    scheme : str
        The formula applied at this step ("be", "cn" or "bdf2"): "be" for BDF2's first step.
    a : tuple of float
        (a[0], a[1], a[2]); a[2] = 0 for one-step formulas.
    theta : float
        Weight of the rate at t_{n+1}: 1 for BE and BDF2, 1/2 for CN.
    """

    scheme: str
    a: tuple[float, float, float]
    theta: float

    @property
    def uses_history(self) -> bool:
        """True if the step needs u^{n-1} (a[2] != 0)."""
        return self.a[2] != 0.0

    @property
    def uses_old_rate(self) -> bool:
        """True if the step needs the rate G at t_n (theta != 1)."""
        return self.theta != 1.0

    def history(self, u_old, u_older=None):
        """h = -(a[1] u^n + a[2] u^{n-1}), so that du/dt ~ (a[0] u^{n+1} - h) / dt."""
        h = -self.a[1] * np.asarray(u_old, dtype=float)
        if self.uses_history:
            if u_older is None:
                raise ValueError(f"scheme {self.scheme!r} needs u_older (the state at t_{{n-1}})")
            h = h - self.a[2] * np.asarray(u_older, dtype=float)
        return h

    def difference(self, u_new, u_old, u_older=None):
        """a[0] u^{n+1} + a[1] u^n + a[2] u^{n-1} (dt times the discrete du/dt)."""
        return self.a[0] * np.asarray(u_new, dtype=float) - self.history(u_old, u_older)


_FORMULAS = {
    "be": StepWeights("be", (1.0, -1.0, 0.0), 1.0),
    "cn": StepWeights("cn", (1.0, -1.0, 0.0), 0.5),
    "bdf2": StepWeights("bdf2", (1.5, -2.0, 0.5), 1.0),
}


def _check_scheme(scheme: str) -> None:
    if scheme not in SCHEMES:
        raise ValueError(f"scheme must be one of {SCHEMES}, got {scheme!r}")


def _check_step(step: int) -> None:
    if isinstance(step, bool) or not isinstance(step, (int, np.integer)) or step < 1:
        raise ValueError(f"step must be an integer >= 1 (1-based step number), got {step!r}")


def formula(scheme: str) -> StepWeights:
    """The scheme's own formula, i.e. its steps after the start (every step of BE and CN)."""
    _check_scheme(scheme)
    return _FORMULAS[scheme]


def weights(scheme: str, step: int, *, dt: float | None = None, dt_prev: float | None = None,
            start: str | None = None) -> StepWeights:
    """The StepWeights of step number ``step`` (1-based) of ``scheme``.

    Parameters
    ----------
    scheme : "be" | "bdf2" | "cn".
    step : int >= 1. BDF2's step 1 is one step of the start scheme.
    dt, dt_prev : float, optional. This step's and the previous step's size; when both are
        given and the step needs the history, they must agree (constant-dt BDF2).
    start : "be" | "cn", optional. BDF2's start scheme; None (always, except in negative
        controls) means the shared rule :data:`BDF2_START`.

    Raises
    ------
    ValueError
        naming ``scheme``, ``step``, ``start`` or ``dt`` when that argument is invalid.
    """
    _check_scheme(scheme)
    _check_step(step)
    start = BDF2_START if start is None else start
    if start not in _START_SCHEMES:
        raise ValueError(f"start must be one of {_START_SCHEMES}, got {start!r}")
    w = _FORMULAS[start] if scheme == "bdf2" and step == 1 else _FORMULAS[scheme]
    if w.uses_history and dt is not None and dt_prev is not None:
        if not np.isclose(dt, dt_prev, rtol=CONSTANT_DT_RTOL, atol=CONSTANT_DT_ATOL):
            raise ValueError(f"dt: scheme {scheme!r} needs a constant time step (step {step}: "
                             f"dt = {dt!r}, previous dt = {dt_prev!r})")
    return w


def history_needed(scheme: str, step: int, *, start: str | None = None) -> bool:
    """True if step number ``step`` of ``scheme`` needs u^{n-1} (BDF2 after its start)."""
    return weights(scheme, step, start=start).uses_history


def increment(w: StepWeights, rate_new: float, previous: float = 0.0,
              rate_old: float = 0.0) -> float:
    """The mass increment c_{n+1} of one step, from the scheme's own discrete balance.

    a[0] c_{n+1} - a[2] c_n = theta r_{n+1} + (1 - theta) r_n, with r = dt S the rates
    already multiplied by dt (``rate_new`` at t_{n+1}, ``rate_old`` at t_n, only used when
    theta != 1) and ``previous`` = c_n (only used by BDF2). BE: c = r_{n+1} exactly.
    """
    r = rate_new if not w.uses_old_rate else w.theta * rate_new + (1.0 - w.theta) * rate_old
    if w.uses_history:
        r = r + w.a[2] * previous
    return r / w.a[0]


def check_times(times) -> np.ndarray:
    """``times`` as an increasing 1-D float array of at least two entries (else ValueError)."""
    times = np.asarray(times, dtype=float)
    if times.ndim != 1 or times.size < 2 or np.any(np.diff(times) <= 0):
        raise ValueError("times must be an increasing 1-D array of at least two entries")
    return times
