"""Order-of-accuracy helpers and the study contract shared by every convergence study.

- :func:`observed_orders`: per-pair rates p = ln(e_coarse / e_fine) / ln(h_coarse / h_fine).
- :func:`fitted_order`: least-squares slope of log e against log h over the finest
  ``last`` levels (three by default).
- :func:`order_from_three`: p = ln((f3 - f2) / (f2 - f1)) / ln r without an exact solution.
- :func:`richardson` and :func:`gci`: Richardson extrapolation and the Grid Convergence
  Index (Roache), Fs = 1.25 with three or more grids.
- :class:`StudyResult`: what ``growthref converge STUDY`` prints and writes as JSON.
- :func:`interpolant_caps` and :func:`truncation_caps`: a-priori caps on a study's
  finest-level error, computed from the exact solution (never from a measured error).
- :func:`register_study` / :data:`STUDIES`: the registry the CLI lists.
- :func:`observe_levels`: a callback for each :class:`Level` as a study completes it (the
  CLI's progress); :func:`records_to`: where ``write_json_atomic("-")`` writes.

Expected orders are data: ``StudyResult.expected_order = {"L2": 2.0, "H1": 1.0}``.
"""

from __future__ import annotations

import contextlib
import json
import math
import os
import sys
from collections.abc import Callable, Iterator, Mapping
from dataclasses import asdict, dataclass, field

import numpy as np

from reference.atomic import atomic_path


def observed_orders(h, e) -> np.ndarray:
    """Per-pair observed orders ln(e_i / e_{i+1}) / ln(h_i / h_{i+1}), coarse to fine."""
    h = np.asarray(h, dtype=float)
    e = np.asarray(e, dtype=float)
    if h.shape != e.shape or h.ndim != 1 or h.size < 2:
        raise ValueError("observed_orders needs two 1-D arrays of equal length >= 2")
    if np.any(h <= 0) or np.any(e <= 0):
        raise ValueError("observed_orders needs positive h and positive errors")
    return np.log(e[:-1] / e[1:]) / np.log(h[:-1] / h[1:])


def fitted_order(h, e, last: int = 3) -> float:
    """Slope of log e against log h, least squares over the finest ``last`` levels."""
    h = np.asarray(h, dtype=float)
    e = np.asarray(e, dtype=float)
    order = np.argsort(h)[::-1]            # coarse to fine
    h, e = h[order][-last:], e[order][-last:]
    if h.size < 2:
        raise ValueError("fitted_order needs at least two levels")
    if np.any(e <= 0):
        raise ValueError("fitted_order needs positive errors")
    slope, _ = np.polyfit(np.log(h), np.log(e), 1)
    return float(slope)


def order_from_three(f1: float, f2: float, f3: float, r: float) -> float:
    """Observed order from three solutions, f1 finest, constant refinement ratio r."""
    return math.log((f3 - f2) / (f2 - f1)) / math.log(r)


def richardson(f1: float, f2: float, r: float, p: float) -> float:
    """Richardson extrapolation f_exact ~ f1 + (f1 - f2) / (r^p - 1), f1 the finer."""
    return f1 + (f1 - f2) / (r**p - 1.0)


def gci(f_fine: float, f_coarse: float, r: float, p: float, Fs: float = 1.25) -> float:
    """Grid Convergence Index Fs |(f_coarse - f_fine) / f_fine| / (r^p - 1) (a fraction)."""
    return Fs * abs((f_coarse - f_fine) / f_fine) / (r**p - 1.0)


def gci_asymptotic_ratio(f1: float, f2: float, f3: float, r: float, p: float,
                         Fs: float = 1.25) -> float:
    """The asymptotic-range check GCI23 / (r^p GCI12), ~1 in the asymptotic range."""
    return gci(f2, f3, r, p, Fs) / (r**p * gci(f1, f2, r, p, Fs))


QUASI_OPTIMALITY = 10.0
"""The O(1) constant of the a-priori caps: Cea-type quasi-optimality (space) and the
stability constant of the global truncation-error bound (time), taken as 10."""


def interpolant_caps(interpolant_errors: Mapping[str, float], *,
                     factor: float = QUASI_OPTIMALITY) -> dict[str, float]:
    """A-priori cap on a spatial study's finest-level error, per norm.

    cap = factor x ||u - I_h u|| on the finest mesh, I_h the nodal interpolant of the
    exact field, in the same norm as the study's error (Cea: a quasi-optimal Galerkin
    error exceeds the best approximation, hence the interpolant, by an O(1) factor).
    """
    if not factor > 0:
        raise ValueError(f"factor must be positive, got {factor!r}")
    out = {}
    for norm, e in interpolant_errors.items():
        if not (np.isfinite(e) and e >= 0):
            raise ValueError(f"interpolant error {norm!r} must be finite and >= 0, got {e!r}")
        out[norm] = factor * float(e)
    return out


def truncation_caps(derivative_norms: Callable[[float], Mapping[str, float]], *,
                    t_end: float, dt: float, order: int, samples: int = 41,
                    factor: float = QUASI_OPTIMALITY) -> dict[str, float]:
    """A-priori cap on a temporal study's finest-level error, per norm.

    cap = factor x t_end x dt^p x max_t ||d^(p+1) u / dt^(p+1) (t)||, the global
    truncation-error bound of a stable one-step or BDF scheme of order p up to its O(1)
    constant. ``derivative_norms(t)`` returns the norms of d^(p+1) u / dt^(p+1) at time
    t (the caller's norms, the same as the study's errors); the maximum is sampled at
    ``samples`` equally spaced times in [0, t_end].
    """
    for name, v in (("t_end", t_end), ("dt", dt), ("factor", factor)):
        if not (np.isfinite(v) and v > 0):
            raise ValueError(f"{name} must be finite and positive, got {v!r}")
    if int(order) != order or order < 1:
        raise ValueError(f"order must be a positive integer, got {order!r}")
    if int(samples) != samples or samples < 2:
        raise ValueError(f"samples must be an integer >= 2, got {samples!r}")
    peak: dict[str, float] = {}
    for t in np.linspace(0.0, t_end, int(samples)):
        for norm, v in derivative_norms(float(t)).items():
            if not np.isfinite(v):
                raise ValueError(f"derivative norm {norm!r} at t = {t} is not finite")
            peak[norm] = max(peak.get(norm, 0.0), abs(float(v)))
    return {k: factor * t_end * dt ** int(order) * v for k, v in peak.items()}


@dataclass
class Level:
    """One refinement level of a study."""

    h: float
    dt: float | None
    dofs: int
    errors: dict[str, float]
    wall_s: float

    def __post_init__(self) -> None:
        for callback in _LEVEL_OBSERVERS:
            callback(self)


_LEVEL_OBSERVERS: list[Callable[[Level], None]] = []


@contextlib.contextmanager
def observe_levels(callback: Callable[[Level], None]) -> Iterator[None]:
    """Within the block, ``callback(level)`` is called for every :class:`Level` created,
    i.e. as a study completes each level (studies build their levels in order)."""
    _LEVEL_OBSERVERS.append(callback)
    try:
        yield
    finally:
        _LEVEL_OBSERVERS.remove(callback)


def level_header(norms) -> str:
    """The column header of a study table for the error norms ``norms``."""
    return f"{'lvl':>3} {'h':>10} {'dt':>10} {'dofs':>8} " + " ".join(
        f"{n:>11} {'rate':>6}" for n in norms) + f" {'wall_s':>8}"


def level_row(i: int, lv: Level, norms, rates: Mapping[str, float] | None = None) -> str:
    """Row ``i`` of a study table; ``rates[norm]`` the observed order from level i - 1
    (blank when None)."""
    dt = "-" if lv.dt is None else f"{lv.dt:.3e}"
    cells = []
    for n in norms:
        r = f"{rates[n]:6.2f}" if rates is not None and n in rates else f"{'':>6}"
        cells.append(f"{lv.errors[n]:11.4e} {r}")
    return (f"{i:>3} {lv.h:10.3e} {dt:>10} {lv.dofs:>8} " + " ".join(cells)
            + f" {lv.wall_s:8.3f}")


@dataclass
class StudyResult:
    """A convergence study's outcome, the JSON contract of ``growthref converge``."""

    study: str
    equation: str
    levels: list[Level]
    expected_order: dict[str, float]
    tolerance: dict[str, float]               # allowed |observed - expected|, per norm
    finest_cap: dict[str, float]              # cap on the finest-level error, per norm
    refine: str = "h"                         # "h" (space) or "dt" (time)
    observed_order: dict[str, float] = field(default_factory=dict)
    observed_order_finest_pair: dict[str, float] = field(default_factory=dict)
    passed: bool = False
    notes: str = ""
    provenance: dict = field(default_factory=dict)

    def __post_init__(self) -> None:
        self.evaluate()

    def sizes(self) -> np.ndarray:
        """The refinement parameter of each level (h, or dt for a time study)."""
        if self.refine == "dt":
            return np.array([lv.dt for lv in self.levels], dtype=float)
        return np.array([lv.h for lv in self.levels], dtype=float)

    def evaluate(self) -> None:
        """Fit the orders over the finest three levels and decide ``passed``."""
        if len(self.levels) < 2:
            self.observed_order, self.passed = {}, False
            return
        x = self.sizes()
        self.observed_order, self.observed_order_finest_pair = {}, {}
        fine = np.argsort(x)[:2]                       # the two finest levels
        for norm in self.expected_order:
            e = np.array([lv.errors[norm] for lv in self.levels])
            self.observed_order[norm] = fitted_order(x, e)
            self.observed_order_finest_pair[norm] = float(
                observed_orders(x[fine[::-1]], e[fine[::-1]])[0])
        self.passed = not self.failing_norms()

    def failing_norms(self) -> set[str]:
        """The asserted norms whose fitted order is outside its tolerance or whose finest
        error is above its cap (all of them with fewer than two levels)."""
        if len(self.levels) < 2 or not self.observed_order:
            return set(self.expected_order)
        out = set()
        for norm, p_exp in self.expected_order.items():
            tol = self.tolerance.get(norm, 0.2)
            cap = self.finest_cap.get(norm, math.inf)
            if not (abs(self.observed_order[norm] - p_exp) <= tol
                    and self.finest_error(norm) <= cap):
                out.add(norm)
        return out

    def rates(self, norm: str) -> np.ndarray:
        """Per-pair observed orders of ``norm``."""
        return observed_orders(self.sizes(), [lv.errors[norm] for lv in self.levels])

    def table(self) -> str:
        """The level / h / dt / dofs / errors / rates table, then fitted and expected orders."""
        norms = list(self.levels[0].errors)
        lines = [f"study {self.study}: {self.equation}", level_header(norms)]
        rates = {n: self.rates(n) if len(self.levels) > 1 else [] for n in norms}
        for i, lv in enumerate(self.levels):
            lines.append(level_row(i, lv, norms,
                                   {n: rates[n][i - 1] for n in norms} if i > 0 else None))
        for n, p in self.observed_order.items():
            pair = self.observed_order_finest_pair.get(n, float("nan"))
            lines.append(f"  {n}: observed {p:.3f} (finest pair {pair:.3f}), expected "
                         f"{self.expected_order[n]:.2f} "
                         f"+- {self.tolerance.get(n, 0.2):.2f}, finest {self.finest_error(n):.3e}"
                         f" <= cap {self.finest_cap.get(n, math.inf):.1e}")
        lines.append(f"  passed: {self.passed}")
        if self.notes:
            lines.append(f"  notes: {self.notes}")
        return "\n".join(lines)

    def finest_error(self, norm: str) -> float:
        x = self.sizes()
        return float(self.levels[int(np.argmin(x))].errors[norm])

    def to_json(self) -> dict:
        """The JSON record (``growthref.study/1``, docs/schemas.md)."""
        from verification.schemas import tagged

        return tagged("growthref.study/1", asdict(self))

    def write_json(self, path: str) -> None:
        write_json_atomic(path, self.to_json())

    def plot(self, path: str) -> None:
        """Log-log error against h (or dt) with reference slopes (PNG, PDF or SVG by the
        extension of ``path``)."""
        import matplotlib

        matplotlib.use("Agg")
        import matplotlib.pyplot as plt
        import matplotlib.ticker

        x = self.sizes()
        many = len(self.levels[0].errors) > 2        # the legend then goes beside the axes
        fig, ax = plt.subplots(figsize=(9.5 if many else 7.0, 4.4))
        for norm in self.levels[0].errors:
            e = np.array([lv.errors[norm] for lv in self.levels])
            p_obs = self.observed_order.get(norm, fitted_order(x, e))
            if norm in self.expected_order:
                p, tol = self.expected_order[norm], self.tolerance.get(norm, np.nan)
                cap = self.finest_cap.get(norm)
                ok = abs(p_obs - p) <= tol and (cap is None or e[-1] <= cap)
                label = (f"{norm}: obs. {p_obs:.2f}, expected {p:g} +/- {tol:g}"
                         + (f", finest <= {cap:.2g}" if cap is not None else "")
                         + (" (pass)" if ok else " (FAIL)"))
            else:
                label = f"{norm}: obs. {p_obs:.2f} (not asserted)"
            (line,) = ax.loglog(x, e, "o-", label=label)
            if norm in self.expected_order:
                # the expected slope beside the data (a third of the finest error below
                # it), not on top of it; the cap on the finest error as a marker
                ax.loglog(x, e[-1] / 3.0 * (x / x[-1]) ** p, ":", color=line.get_color(),
                          lw=1.0)
                ax.annotate(f"{p:g}", (x[0], e[-1] / 3.0 * (x[0] / x[-1]) ** p),
                            color=line.get_color(), fontsize=7, ha="left", va="top")
                if cap is not None:
                    ax.plot([x[-1]], [cap], "v", color=line.get_color(), ms=5, mfc="none")
        ax.plot([], [], "k:", lw=1.0, label="expected slope (dotted, labelled), beside the data")
        ax.plot([], [], "kv", mfc="none", ms=5, label="cap on the finest error")
        ax.set_xlabel("dt (s)" if self.refine == "dt"
                      else "h (element size, in the study's length unit)")
        # one labelled tick per level (the default minor labels 3x10^-2, 4x10^-2 collide)
        ax.set_xticks(x, [f"{v:.3g}" for v in x])
        ax.xaxis.set_minor_formatter(matplotlib.ticker.NullFormatter())
        ax.set_ylabel("error norm (the field's units)")
        verdict = "pass" if self.passed else "FAIL"
        ax.set_title(f"{self.study}: {verdict}", fontsize=9)
        ax.legend(fontsize=7, loc="upper left", bbox_to_anchor=(1.02, 1.0))
        ax.grid(True, which="both", lw=0.3)
        fig.tight_layout()
        save_figure_atomic(fig, path)
        plt.close(fig)


_RECORD_STREAMS: list = []

PLOT_FORMATS = {".png": "png", ".pdf": "pdf", ".svg": "svg"}
"""Plot formats by file extension."""


@contextlib.contextmanager
def records_to(stream) -> Iterator[None]:
    """Within the block, ``write_json_atomic("-", data)`` writes to ``stream`` (default:
    the ``sys.stdout`` of the moment), so a caller can send everything else elsewhere."""
    _RECORD_STREAMS.append(stream)
    try:
        yield
    finally:
        _RECORD_STREAMS.pop()


def write_json_atomic(path: str, data) -> None:
    """Write ``data`` as JSON to ``path`` whole or not at all (temp file + rename);
    ``path == "-"``: to standard output (see :func:`records_to`)."""
    if path == "-":
        stream = _RECORD_STREAMS[-1] if _RECORD_STREAMS else sys.stdout
        stream.write(json.dumps(data, indent=2, default=_json_default) + "\n")
        stream.flush()
        return
    with atomic_path(path) as tmp, open(tmp, "w") as fh:
        json.dump(data, fh, indent=2, default=_json_default)


def plot_format(path: str) -> str:
    """The matplotlib format of a plot path, from its extension (.png, .pdf, .svg)."""
    ext = os.path.splitext(str(path))[1].lower()
    if ext not in PLOT_FORMATS:
        raise ValueError(f"unknown plot format {ext or '(none)'!r} of {path}: "
                         f"use {', '.join(PLOT_FORMATS)}")
    return PLOT_FORMATS[ext]


def save_figure_atomic(fig, path: str) -> None:
    """Save a matplotlib figure whole or not at all, in the format of its extension."""
    fmt = plot_format(path)
    with atomic_path(path, suffix=f".{fmt}") as tmp:
        fig.savefig(tmp, dpi=120, format=fmt)


def _json_default(obj):
    if isinstance(obj, (np.floating, np.integer)):
        return obj.item()
    if isinstance(obj, np.ndarray):
        return obj.tolist()
    if isinstance(obj, np.bool_):
        return bool(obj)
    raise TypeError(f"not JSON serialisable: {type(obj)}")


@dataclass(frozen=True)
class Study:
    """A registered study: ``run(quick)`` returns a :class:`StudyResult`."""

    name: str
    equation: str
    run: Callable[[bool], StudyResult]
    description: str = ""


STUDIES: dict[str, Study] = {}

STUDY_MODULES = (
    "verification.solute_studies",
    "verification.fluid_studies",
    "verification.mechanics_studies",
    "verification.coupled_studies",
    "verification.coupled_species_studies",
)


def register_study(name: str, equation: str, description: str = ""):
    """Decorator: register ``run(quick: bool) -> StudyResult`` under ``name``."""

    def deco(fn: Callable[[bool], StudyResult]):
        if name in STUDIES:
            raise ValueError(f"study {name!r} registered twice")
        STUDIES[name] = Study(name, equation, fn, description)
        return fn

    return deco


def load_studies() -> dict[str, Study]:
    """Import every study module that exists, filling :data:`STUDIES`."""
    import importlib

    for modname in STUDY_MODULES:
        try:
            importlib.import_module(modname)
        except ModuleNotFoundError as exc:
            if exc.name != modname:
                raise
    return STUDIES
