"""Collagen mass balance, reference configuration: a pointwise rate equation.

Equation (paper label)
----------------------
``(massbalance1)``, iota = c, with M^c = 0 (the solid does not move relative to itself):

    d rho0^c / dt = Pi^c

at every material point (node or quadrature point), with the sources of
``reference.sources``:

- first order (section ``swelling``): Pi^c = -Pi^f = k^f (rho0^f - rho0^f_ini);
- Michaelis-Menten ``(enzymekineticseq)``: pi^c = -pi^s = k_max rho^s rho_cell /
  (rho^s_m + rho^s) per current volume, Pi^c = J pi^c (register R7: current-configuration
  reading of ``reference.sources``).

Pi^c does not depend on rho0^c in either law, so each scheme is an explicit update in
the given source history (implicit in the species that drive it), with the step weights
(a, theta) of ``reference.fem.timeint`` (the one set every field uses):

    rho^{n+1} = [dt (theta Pi^{n+1} + (1 - theta) Pi^n) - a[1] rho^n - a[2] rho^{n-1}] / a[0]

i.e.

    be:    rho^{n+1} = rho^n + dt Pi^{n+1}
    cn:    rho^{n+1} = rho^n + dt (Pi^{n+1} + Pi^n) / 2
    bdf2:  rho^{n+1} = (4 rho^n - rho^{n-1} + 2 dt Pi^{n+1}) / 3   (constant dt)

BDF2's first step is the shared start rule ``timeint.BDF2_START`` (backward Euler), the same
as the fluid's and the solute's, so that a species and the collagen it feeds apply the same
quadrature to the same source evaluations.

Conservation: with the fluid balance stepped by the same scheme and the same source
evaluations, int (rho0^c + rho0^f) dV changes only by the boundary flux
(:func:`total_mass_drift` measures it).

Symbols -> names: rho0^c -> ``rho0_c`` (kg/m^3 reference), Pi^c -> ``Pi_c``
(kg/m^3/s reference), k^f -> ``k_f`` (1/s).
"""

from __future__ import annotations

from collections.abc import Callable, Sequence

import numpy as np

from reference import validation as check
from reference.fem import timeint
from reference.registry import Equation

SCHEMES = timeint.SCHEMES

EQUATIONS = (
    Equation("massbalance1", "collagen mass balance d rho0^c/dt = Pi^c (be | bdf2 | cn)",
             "collagen.collagen_step"),
    Equation("", "first-order collagen source of the swelling example, Pi^c = -Pi^f",
             "collagen.first_order_collagen_source"),
    Equation("enzymekineticseq", "Michaelis-Menten collagen source, Pi^c = J pi^c",
             "collagen.michaelis_menten_collagen_source", reading="R7"),
)


def first_order_collagen_source(*, rho0_f, rho0_f_ini, k_f) -> np.ndarray:
    """Collagen source of the swelling example, Pi^c = k^f (rho0^f - rho0^f_ini).

    ``reference.sources.first_order_fluid_sink(...).c`` (kg/m^3/s, reference volume);
    rho0_f, rho0_f_ini in kg/m^3 (any shape), k_f in 1/s.
    """
    from reference.sources import first_order_fluid_sink

    return first_order_fluid_sink(rho0_f=rho0_f, rho0_f_ini=rho0_f_ini, k_f=k_f).c


def michaelis_menten_collagen_source(*, rho_s, J, rho_cell, k_max, rho_s_m) -> np.ndarray:
    """Collagen source of ``(enzymekineticseq)`` per reference volume, Pi^c = J pi^c.

    pi^c = -pi^s from ``reference.sources.michaelis_menten`` (current configuration:
    rho^s, rho_cell per current volume, kg/m^3; k_max 1/s); J = det F.
    """
    from reference.sources import michaelis_menten

    J = np.asarray(J, dtype=float)
    if np.any(~np.isfinite(J)) or np.any(J <= 0):
        raise ValueError("'J' must be finite and > 0")
    src = michaelis_menten(rho_s=rho_s, rho_cell=rho_cell, k_max=k_max, rho_s_m=rho_s_m)
    return src.pull_back(J).c


def collagen_step(rho0_c, *, Pi_c_new, dt: float, scheme: str = "be", Pi_c_old=None,
                  rho0_c_older=None, step: int | None = None) -> np.ndarray:
    """One step of d rho0^c/dt = Pi^c (``(massbalance1)``; formulas in the module docstring).

    Parameters
    ----------
    rho0_c : (...) kg/m^3, the state at t_n.
    Pi_c_new, Pi_c_old : (...) kg/m^3/s at t_{n+1} and t_n (``Pi_c_old`` for ``cn`` only).
    dt : float, s.
    scheme : "be" | "bdf2" | "cn".
    rho0_c_older : the state at t_{n-1} (``bdf2`` after its start, constant dt).
    step : int, optional. The 1-based step number: the weights are then
        ``timeint.weights(scheme, step)``, so ``bdf2`` step 1 is the shared start (BE) and
        needs no ``rho0_c_older``. None: the scheme's own formula (``timeint.formula``).

    Raises ValueError for a negative or non-finite result (naming the first bad index).
    """
    w = timeint.formula(scheme) if step is None else timeint.weights(scheme, step)
    if not (np.isfinite(dt) and dt > 0):
        raise ValueError(f"dt must be finite and > 0, got {dt!r}")
    return _apply(w, rho0_c, Pi_c_new=Pi_c_new, dt=dt, Pi_c_old=Pi_c_old,
                  rho0_c_older=rho0_c_older)


def _apply(w: timeint.StepWeights, rho0_c, *, Pi_c_new, dt: float, Pi_c_old,
           rho0_c_older) -> np.ndarray:
    """rho^{n+1} = [dt (theta Pi^{n+1} + (1 - theta) Pi^n) + h] / a[0], h the history."""
    if w.uses_old_rate and Pi_c_old is None:
        raise ValueError(f"scheme {w.scheme!r} needs Pi_c_old")
    if w.uses_history and rho0_c_older is None:
        raise ValueError(f"scheme {w.scheme!r} needs rho0_c_older")
    named = {"rho0_c": rho0_c, "Pi_c_new": Pi_c_new}
    if w.uses_old_rate:
        named["Pi_c_old"] = Pi_c_old
    if w.uses_history:
        named["rho0_c_older"] = rho0_c_older
    check.broadcast_shape(**named)               # names both arguments and their shapes
    rate = np.asarray(Pi_c_new, dtype=float)
    if w.uses_old_rate:
        rate = w.theta * rate + (1.0 - w.theta) * np.asarray(Pi_c_old, dtype=float)
    out = (dt * rate + w.history(rho0_c, rho0_c_older)) / w.a[0]
    bad = ~np.isfinite(out) | (out < 0)
    if np.any(bad):
        idx = tuple(int(i) for i in np.unravel_index(int(np.flatnonzero(bad)[0]), out.shape))
        raise ValueError(f"rho0_c = {float(out[idx])!r} at index {idx} after the step "
                         f"(negative or not finite)")
    return out


def integrate_collagen(rho0_c0, source: Callable[[float], np.ndarray],
                       times: Sequence[float], *, scheme: str = "be") -> list[np.ndarray]:
    """March d rho0^c/dt = source(t) through ``times`` (``(massbalance1)``).

    Step n uses ``timeint.weights(scheme, n)``: "bdf2" starts with the shared rule
    ``timeint.BDF2_START`` (one backward-Euler step) and needs constant steps after it.
    ``source(t)`` is called at t_{n+1} (and at t_n for CN steps).
    """
    timeint.formula(scheme)                      # ValueError naming the scheme
    times = timeint.check_times(times)
    states = [np.asarray(rho0_c0, dtype=float)]
    for n in range(1, times.size):
        dt = times[n] - times[n - 1]
        w = timeint.weights(scheme, n, dt=dt,
                            dt_prev=times[n - 1] - times[n - 2] if n >= 2 else None)
        states.append(_apply(w, states[-1], Pi_c_new=source(times[n]), dt=dt,
                             Pi_c_old=source(times[n - 1]) if w.uses_old_rate else None,
                             rho0_c_older=states[-2] if w.uses_history else None))
    return states


def total_mass_drift(masses: Sequence[float]) -> float:
    """max |m_n - m_0| / |m_0| of a history of total masses."""
    m = np.asarray(masses, dtype=float)
    return float(np.max(np.abs(m - m[0])) / abs(m[0]))
