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
- :func:`norm_units`: the unit of each error norm (``StudyResult.units``, the plot's axes);
  :func:`study_provenance`: the record of a study's parameters, discretisation and solver
  settings (``StudyResult.provenance``).

Expected orders are data: ``StudyResult.expected_order = {"L2": 2.0, "H1": 1.0}``.
"""

from __future__ import annotations

import contextlib
import json
import math
import os
import re
import sys
import textwrap
from collections.abc import Callable, Iterator, Mapping
from dataclasses import asdict, dataclass, field
from fractions import Fraction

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


# ----------------------------------------------------------------------------- units
MEASURES = {"1d": ("dx", 1), "axisymmetric": ("r dr dz, per radian", 3), "3d": ("dV", 3)}
"""The measure of each geometry's norms and its length dimension (axisymmetric: the
integral over the meridian weighted by R, per radian of the full body)."""

_UNIT_ORDER = ("kg", "Pa", "N", "J", "m", "s")
_FACTOR = re.compile(r"^([A-Za-z]+)(?:\^\(?(-?\d+(?:/\d+)?)\)?)?$")


def _unit_powers(unit: str) -> dict[str, Fraction]:
    """``"kg/m^3/s"`` -> {kg: 1, m: -3, s: -1}; ``"1"`` and ``"-"`` -> {}."""
    out: dict[str, Fraction] = {}
    parts = str(unit).strip().split("/")
    for i, part in enumerate(parts):
        for factor in part.split():
            if factor in ("1", "-"):
                continue
            m = _FACTOR.match(factor)
            if not m:
                raise ValueError(f"cannot read the unit {unit!r} (factor {factor!r})")
            p = Fraction(m.group(2) or 1) * (-1 if i else 1)
            out[m.group(1)] = out.get(m.group(1), Fraction(0)) + p
    return {k: v for k, v in out.items() if v != 0}


def _unit_text(powers: Mapping[str, Fraction]) -> str:
    """{kg: 1, m: -3, s: -1/2} -> ``"kg/m^3/s^(1/2)"`` (``"1"`` when dimensionless)."""
    keys = sorted((k for k in powers if powers[k] != 0),
                  key=lambda k: (_UNIT_ORDER.index(k) if k in _UNIT_ORDER
                                 else len(_UNIT_ORDER), k))

    def power(k, p):
        return k if p == 1 else f"{k}^{p}" if p.denominator == 1 else f"{k}^({p})"
    num = " ".join(power(k, powers[k]) for k in keys if powers[k] > 0)
    den = "".join(f"/{power(k, -powers[k])}" for k in keys if powers[k] < 0)
    return (num or "1") + den if (num or den) else "1"


def norm_units(field_unit: str, geometry: str, norms, *, length: str = "m",
               time: str = "s") -> dict[str, str]:
    """The unit of each error norm of a field of unit ``field_unit`` on ``geometry``, as
    the integrand's unit times the measure's square root (``"kg/m^3 · m^(1/2)"``).

    ``norms``: names whose last ``_``-separated part says the kind: ``L2``
    (||e|| = (int e^2 dmu)^(1/2): field x length^(d/2), d the measure's dimension,
    :data:`MEASURES`), ``H1`` (the seminorm ||grad e||: field/length x length^(d/2)),
    ``SUPG`` (|||e|||^2 = int D |grad e|^2 + sum tau |a . grad e|^2 + int sigma e^2, D in
    length^2/time: field/time^(1/2) x length^(d/2)), ``w`` (a weak norm
    (sum_m (e, phi_m)^2)^(1/2) with dimensionless phi_m: field x length^d), ``max`` (a
    pointwise maximum: the field's unit). ``field_unit="1"``: a relative error."""
    if geometry not in MEASURES:
        raise ValueError(f"geometry must be one of {sorted(MEASURES)}, got {geometry!r}")
    d = MEASURES[geometry][1]
    base = _unit_powers(field_unit)
    kinds = {"L2": ({}, Fraction(d, 2)), "H1": ({length: Fraction(-1)}, Fraction(d, 2)),
             "SUPG": ({time: Fraction(-1, 2)}, Fraction(d, 2)), "w": ({}, Fraction(d)),
             "max": ({}, Fraction(0))}
    out = {}
    for name in norms:
        kind = str(name).rsplit("_", 1)[-1]
        if kind not in kinds:
            raise ValueError(f"norm {name!r}: its kind {kind!r} is not one of {sorted(kinds)}")
        change, measure = kinds[kind]
        integrand = dict(base)
        for k, v in change.items():
            integrand[k] = integrand.get(k, Fraction(0)) + v
        text = field_unit if not change else _unit_text(integrand)
        if measure:
            m = _unit_text({length: measure})
            text = m if text in ("1", "-") else f"{text} · {m}"
        out[name] = text
    return out


def study_units(geometry: str, fields: Mapping[str, str], norms, *, refine: str = "h",
                length: str = "m", time: str = "s") -> dict[str, str]:
    """``StudyResult.units``: the refinement parameter's unit (``h``: length, ``dt``:
    time), the measure of the integrals (unless every norm is a pointwise ``max``), and
    each norm's unit (:func:`norm_units`). ``fields`` maps a
    norm-name prefix to the field's unit (``{"": "kg/m^3"}`` for norms named ``L2``,
    ``H1``; ``{"u": "m", "p": "Pa"}`` for ``u_L2``, ``p_H1``)."""
    out = {"h": length, "dt": time}
    if any(str(n).rsplit("_", 1)[-1] != "max" for n in norms):
        out["measure"] = MEASURES[geometry][0]
    for name in norms:
        prefix = name.rsplit("_", 1)[0] if "_" in name else ""
        if prefix not in fields:
            raise ValueError(f"norm {name!r}: no unit given for the field {prefix!r}")
        out.update(norm_units(fields[prefix], geometry, [name], length=length, time=time))
    if refine not in ("h", "dt"):
        raise ValueError(f"refine must be 'h' or 'dt', got {refine!r}")
    return out


def study_provenance(*, parameters: Mapping, discretisation: Mapping, solver: Mapping,
                     **extra) -> dict:
    """The provenance of a study (:func:`verification.provenance.provenance`) with the three
    entries every study records: ``parameters`` (the physical constants of its
    manufactured problem, SI units), ``discretisation`` (geometry, element order, the
    levels: elements per direction or time steps, the domain and end time) and ``solver``
    (the nonlinear and linear solver with their tolerances); ``extra`` as the study
    likes."""
    from verification.provenance import provenance

    return provenance(parameters=dict(parameters), discretisation=dict(discretisation),
                      solver=dict(solver), **extra)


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
    units: dict = field(default_factory=dict)  # "h", "dt", "measure", each norm (study_units)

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
        """Save :meth:`figure` (PNG, PDF or SVG by the extension of ``path``)."""
        import matplotlib.pyplot as plt

        fig = self.figure()
        try:
            save_figure_atomic(fig, path)
        finally:
            plt.close(fig)

    def unit_of(self, key: str) -> str | None:
        """The unit of ``key`` (``"h"``, ``"dt"`` or a norm) from :attr:`units`, or None."""
        u = (self.units or {}).get(key)
        return str(u) if u else None

    def figure(self):
        """Log-log error against h (or dt), one curve per norm, with what decides the
        verdict marked: the expected slope of each asserted norm (dotted, below the data at
        every level, labelled), the cap on its finest error (a triangle), the levels the
        order is fitted over (shaded), the tolerance in the legend and PASS / FAIL in the
        title. Axis labels carry the study's units (:attr:`units`). Artists carry ids
        (``get_gid``): ``data:NORM``, ``slope:NORM``, ``slope-label:NORM``, ``cap:NORM``,
        ``fit-window``."""
        import matplotlib

        matplotlib.use("Agg")
        import matplotlib.pyplot as plt
        import matplotlib.ticker

        x = self.sizes()
        fine = int(np.argmin(x))
        norms = list(self.levels[0].errors)
        fig, ax = plt.subplots(figsize=(10.0 if len(norms) > 2 else 9.0, 5.0))
        slope_labels = []
        span = float(x.max() / x.min()) if x.min() > 0 and x.max() > x.min() else 10.0
        units = {n: self.unit_of(n) for n in norms}
        several = len(set(units.values())) > 3 and None not in units.values()
        for i, norm in enumerate(norms):
            e = np.array([lv.errors[norm] for lv in self.levels])
            p_obs = self.observed_order.get(norm, fitted_order(x, e))
            name = f"{norm} [{_tex(units[norm])}]" if several else norm
            if norm in self.expected_order:
                p, tol = self.expected_order[norm], self.tolerance.get(norm, 0.2)
                cap = self.finest_cap.get(norm)
                ok = norm not in self.failing_norms()
                label = (f"{name}: fitted {p_obs:.2f}, expected {p:g} +/- {tol:g}"
                         + (f"; finest {e[fine]:.2g} <= cap {cap:.2g}" if cap is not None
                            else "") + (" (pass)" if ok else " (FAIL)"))
            else:
                label = f"{name}: fitted {p_obs:.2f} (reported, not asserted)"
            # a marker and line style per norm, open and smaller for the later ones, so
            # that norms with equal errors (H1 and SUPG at D = 1) stay visible
            (line,) = ax.loglog(x, e, linestyle=_STYLES[i % len(_STYLES)],
                                marker=_MARKERS[i % len(_MARKERS)], ms=max(7.0 - 0.7 * i, 3.5),
                                mfc=None if i == 0 else "none", label=label,
                                gid=f"data:{norm}")
            if norm not in self.expected_order:
                continue
            # the expected slope beside the data: through a third of the smallest
            # e_i / (x_i / x_fine)^p, so below every level by at least that factor
            scale = float(np.min(e / (x / x[fine]) ** p)) / 3.0
            xs = np.array([x.min(), x.max()])
            ys = scale * (xs / x[fine]) ** p
            ax.loglog(xs, ys, ":", color=line.get_color(), lw=1.2, gid=f"slope:{norm}")
            # labelled beyond its coarse end, right of the data (the x axis is extended)
            slope_labels.append(ax.text(
                xs[1] * span ** 0.03, ys[1],
                f"slope {p:g}" + (f" ({norm})" if len(self.expected_order) > 1 else ""),
                color=line.get_color(), fontsize=7, ha="left", va="center",
                gid=f"slope-label:{norm}"))
            if cap is not None and np.isfinite(cap):
                ax.plot([x[fine]], [cap], "v", color=line.get_color(), ms=max(7.0 - i, 3.0),
                        mfc="none", gid=f"cap:{norm}")
        if slope_labels:          # room for the slope labels right of the coarsest level
            ax.set_xlim(x.min() / span ** 0.06, x.max() * span ** 0.4)
        # the levels the fitted order uses (the finest three)
        window = np.sort(x)[:3]
        ax.axvspan(window[0] / 1.12, window[-1] * 1.12, color="0.5", alpha=0.12, lw=0,
                   gid="fit-window", label="levels of the fitted order (finest three)")
        ax.plot([], [], "k:", lw=1.2, label="expected slope (dotted), below the data")
        ax.plot([], [], "kv", mfc="none", ms=6, label="cap on the finest error")
        which = "dt" if self.refine == "dt" else "h"
        what = "time step" if which == "dt" else "element size"
        ax.set_xlabel(f"{which}, {what} ({_tex(self.unit_of(which)) or 'unit not recorded'})")
        # one labelled tick per level (the default minor labels 3x10^-2, 4x10^-2 collide)
        ax.set_xticks(x, [f"{v:.3g}" for v in x])
        ax.xaxis.set_minor_formatter(matplotlib.ticker.NullFormatter())
        ax.set_ylabel(_error_label(norms, self.unit_of, self.unit_of("measure")), fontsize=8)
        verdict = "PASS" if self.passed else "FAIL"
        ax.set_title(f"{self.study}: {verdict}", fontsize=10)
        ax.legend(fontsize=7, loc="upper left", bbox_to_anchor=(1.02, 1.0),
                  title="pass: each asserted norm's order, fitted over\nthe finest three "
                        "levels, within expected +/- tolerance,\nand its finest error "
                        "below its cap", title_fontsize=7, alignment="left")
        ax.grid(True, which="both", lw=0.3)
        fig.tight_layout()
        fig.canvas.draw()
        _thin_tick_labels(ax.xaxis, fig)
        _thin_tick_labels(ax.yaxis, fig)
        _separate_labels(slope_labels, ax, fig)
        return fig


_MARKERS = ("o", "s", "^", "D", "v", "P", "X", "*")
_STYLES = ("-", "--", "-.", (0, (3, 1, 1, 1, 1, 1)))


def _error_label(norms, unit_of, measure: str | None) -> str:
    """The y-axis label: "error norm (UNIT)" when every norm has one unit; the unit of each
    norm for up to three units (each is also in the norm's legend entry); the measure of the
    integrals when given."""
    units = {n: _tex(unit_of(n)) for n in norms}
    if any(u is None for u in units.values()):
        return "error norm (units not recorded by the study)"
    where = f"; norms over {measure}" if measure else ""
    if len(set(units.values())) == 1:
        return f"error norm ({next(iter(units.values()))}{where})"
    if len(set(units.values())) <= 3:
        text = "error norm (" + "; ".join(f"{n}: {u}" for n, u in units.items()) + where + ")"
    else:
        text = f"error norm (in each norm's unit, [ ] in the legend{where})"
    return "\n".join(textwrap.wrap(text, 60))


def _tex(unit: str | None) -> str | None:
    """A unit with its powers as mathtext superscripts (``m^(3/2)`` -> ``m$^{3/2}$``)."""
    if unit is None:
        return None
    return re.sub(r"\^\(?(-?\d+(?:/\d+)?)\)?", r"$^{\1}$", unit)


def _overlap(a, b, pad: float = 0.0) -> bool:
    return (a.x0 < b.x1 + pad and b.x0 < a.x1 + pad and a.y0 < b.y1 + pad
            and b.y0 < a.y1 + pad)


def _thin_tick_labels(axis, fig) -> None:
    """Blank every other tick label of ``axis`` (major and minor) until no two visible
    labels overlap."""
    renderer = fig.canvas.get_renderer()
    for _ in range(6):
        labels = [t for t in axis.get_majorticklabels() + axis.get_minorticklabels()
                  if t.get_visible() and t.get_text()]
        boxes = [t.get_window_extent(renderer) for t in labels]
        if not any(_overlap(a, b) for i, a in enumerate(boxes) for b in boxes[i + 1:]):
            return
        for t in labels[1::2]:
            t.set_visible(False)
        fig.canvas.draw()


def _separate_labels(labels, ax, fig, pad: float = 2.0) -> None:
    """Move text labels down (in display units, then back to data coordinates) until no
    two overlap; the highest keeps its place."""
    if len(labels) < 2:
        return
    renderer = fig.canvas.get_renderer()
    order = sorted(labels, key=lambda t: -t.get_window_extent(renderer).y1)
    placed = []
    for t in order:
        for _ in range(50):
            box = t.get_window_extent(renderer)
            hit = [b for b in placed if _overlap(box, b, pad)]
            if not hit:
                break
            dy = box.y1 - min(b.y0 for b in hit) + pad
            X, Y = ax.transData.transform(t.get_position())
            t.set_position(ax.transData.inverted().transform((X, Y - dy)))
        placed.append(t.get_window_extent(renderer))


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
