"""Time stepping of a coupled problem: BE (the paper) or BDF2 (BE start), dt cutting.

``march(problem, x0, times, solver=..., scheme=...)`` steps through ``times`` with one of
the solvers of :mod:`reference.coupling.solvers`. A step that does not converge (or meets
an inadmissible state) is retried with dt halved, up to ``max_cuts`` times (BDF2 restarts
from its BE start after a cut, since its history assumes a constant dt); after the last
cut :class:`CoupledStepError` names the step, the time, the culprit (field and element
where the state became inadmissible, else the block with the largest scaled residual) and
the residual history, and the last converged state is written to ``checkpoint`` (an
``.npz``, written to a temporary name and renamed: never half a file).
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from reference.atomic import atomic_path
from reference.coupling.problem import CoupledStateError
from reference.coupling.solvers import StepRecord, solve_step
from reference.fem.field import StepContext
from reference.fem.timeint import SCHEMES


class CoupledStepError(RuntimeError):
    """A coupled step failed after every dt cut; ``x`` is the last converged state."""

    def __init__(self, message, *, step, t, field, element, history, x):
        super().__init__(message)
        self.step, self.t, self.field, self.element = step, t, field, element
        self.history, self.x = history, x


@dataclass
class CoupledRun:
    times: list[float]
    states: list[np.ndarray]
    records: list[StepRecord] = field(default_factory=list)
    cuts: int = 0


def _write_npz_atomic(path: str, **arrays) -> None:
    with atomic_path(path, suffix=".npz") as tmp:
        np.savez(tmp, **arrays)


def _worst_block(rec) -> str | None:
    """The block of a step that did not converge farthest from its tolerance at the
    solver's last iterate: max_b (||R_b|| / S_b) / tau_b of the record (``blocks``,
    ``tolerances``), or None when the solver recorded neither."""
    ratios = {b: r / rec.tolerances[b] for b, r in rec.blocks.items()
              if rec.tolerances.get(b, 0.0) > 0.0}
    return max(ratios, key=ratios.get) if ratios else None


def march(problem, x0: np.ndarray, times, *, solver: str = "monolithic", scheme: str = "be",
          max_cuts: int = 4, checkpoint: str | None = None, progress=None,
          **options) -> CoupledRun:
    """Integrate from ``x0`` at times[0] through ``times`` (module docstring)."""
    if scheme not in ("be", "bdf2"):
        raise ValueError(f"coupled scheme must be 'be' or 'bdf2' (CN is not offered: the "
                         f"momentum balance is an algebraic constraint), got {scheme!r}"
                         if scheme in SCHEMES else f"unknown scheme {scheme!r}")
    times = np.asarray(times, dtype=float)
    if times.ndim != 1 or times.size < 2 or np.any(np.diff(times) <= 0):
        raise ValueError("times must be an increasing 1-D array of at least two entries")
    run = CoupledRun([float(times[0])], [np.array(x0, dtype=float)])
    step_in_scheme = 0                   # steps since the last (re)start of the scheme
    for n in range(1, times.size):
        t_target = float(times[n])
        dt = t_target - run.times[-1]
        cuts_here = 0
        while run.times[-1] < t_target - 1e-12 * abs(t_target):
            t_new = min(run.times[-1] + dt, t_target)
            h = t_new - run.times[-1]
            if step_in_scheme >= 1 and scheme == "bdf2" and not np.isclose(
                    h, run.times[-1] - run.times[-2], rtol=1e-9):
                step_in_scheme = 0                      # new dt: restart with the BE step
            ctx = StepContext(t=t_new, dt=h, scheme=scheme, step=step_in_scheme + 1,
                              history=tuple(run.states[::-1][:2]))
            x_prev = run.states[-1]
            culprit, element = None, None
            try:
                rec = solve_step(solver, problem, x_prev.copy(), ctx, **options)
                ok = rec.converged and rec.x is not None
            except CoupledStateError as exc:
                rec, ok = None, False
                culprit, element = exc.field, exc.element
            if ok:
                run.times.append(t_new)
                run.states.append(rec.x)
                run.records.append(rec)
                step_in_scheme += 1
                if progress is not None:
                    progress(len(run.times) - 1, t_new, rec)
                continue
            cuts_here += 1
            run.cuts += 1
            if cuts_here > max_cuts:
                if checkpoint:
                    _write_npz_atomic(checkpoint, x=x_prev, t=run.times[-1])
                if culprit is None and rec is not None:
                    culprit = _worst_block(rec)
                hist = [] if rec is None else rec.residuals
                raise CoupledStepError(
                    f"coupled step to t = {t_new:.6g} s failed after {max_cuts} cuts of dt "
                    f"(last dt {h:.3g} s); culprit: field {culprit!r}"
                    + (f", element {element}" if element is not None else "")
                    + f"; residual history {[f'{r:.2e}' for r in hist]}",
                    step=len(run.times), t=t_new, field=culprit, element=element,
                    history=hist, x=x_prev)
            dt = 0.5 * h
            step_in_scheme = 0
    return run
