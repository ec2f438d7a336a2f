"""Plots a reader can read: the convergence plot (``StudyResult.figure``) and the FiPy
cross-check plot (``verification.fipy_crosscheck.figure``). Each check is a function that
names what is wrong, held against the real figure and against a control broken in that
one way."""

from __future__ import annotations

import re

import matplotlib

matplotlib.use("Agg")

import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402
import pytest  # noqa: E402

from verification import fipy_crosscheck as fc  # noqa: E402
from verification.convergence import StudyResult, study_units  # noqa: E402

from ..synthetic import synthetic_study  # noqa: E402

PLACEHOLDERS = ("the field's units", "the study's length unit", "units not recorded",
                "unit not recorded")


def fake_study(n_levels: int = 7, units: bool = True, fail: bool = False) -> StudyResult:
    """Seven levels, three norms (two with the same expected slope and nearly the same
    errors, whose labels would collide), one of them not asserted."""
    expected = {"L2": 2.0, "H1": 1.0, "SUPG": 1.0}
    if fail:
        expected["L2"] = 3.0
    return synthetic_study(
        0.5 ** np.arange(2, 2 + n_levels),
        lambda x: {"L2": 0.3 * x**2 * (1 + 0.05 * np.sin(9 * x)), "H1": 0.5 * x,
                   "SUPG": 0.47 * x},
        expected, {"L2": 0.2, "H1": 0.2, "SUPG": 0.2}, {"L2": 1e-3, "H1": 0.1, "SUPG": 0.1},
        name="fake-1d-p1", equation="stabilizedmassbal", wall_s=0.01,
        units=study_units("1d", {"": "kg/m^3"}, ["L2", "H1", "SUPG"]) if units else {})


@pytest.fixture
def figure():
    made = []

    def make(result):
        fig = result.figure()
        made.append(fig)
        return fig, fig.axes[0]
    yield make
    for f in made:
        plt.close(f)


def by_gid(ax, prefix):
    out = {}
    for a in ax.get_children():
        gid = a.get_gid() or ""
        if gid.startswith(prefix):
            out[gid[len(prefix):]] = a
    return out


def _boxes(fig, texts):
    r = fig.canvas.get_renderer()
    return [(t.get_text(), t.get_window_extent(r)) for t in texts
            if t.get_visible() and t.get_text()]


def _overlapping(boxes):
    return [(a, b) for i, (a, ba) in enumerate(boxes) for b, bb in boxes[i + 1:]
            if ba.overlaps(bb)]


# ---------------------------------------------------------------- the checks
def tick_overlaps(fig, ax) -> list:
    """Pairs of visible tick labels (major and minor) that overlap, per axis."""
    fig.canvas.draw()
    out = []
    for axis in (ax.xaxis, ax.yaxis):
        out += _overlapping(_boxes(fig, axis.get_majorticklabels()
                                   + axis.get_minorticklabels()))
    return out


def slopes_not_below_data(ax, result) -> list[str]:
    """Asserted norms whose expected-slope line is missing or not strictly below the data
    at every level (the line evaluated, in log-log, at each level's h)."""
    data, slopes = by_gid(ax, "data:"), by_gid(ax, "slope:")
    x = result.sizes()
    bad = []
    for norm in result.expected_order:
        if norm not in slopes:
            bad.append(f"{norm}: no slope line")
            continue
        xs, ys = (np.asarray(v, float) for v in slopes[norm].get_data())
        line = np.exp(np.interp(np.log(x), np.log(xs[np.argsort(xs)]),
                                np.log(ys[np.argsort(xs)])))
        e = np.asarray(data[norm].get_ydata(), float)
        if not np.all(line < e):
            bad.append(f"{norm}: slope line above the data at h = "
                       f"{x[line >= e].tolist()}")
    return bad


def slope_label_problems(fig, ax, result) -> list[str]:
    """A missing slope label (one per asserted norm, saying its slope) or two that
    overlap."""
    fig.canvas.draw()
    labels = by_gid(ax, "slope-label:")
    bad = [f"{n}: no slope label" for n in result.expected_order if n not in labels]
    for n, t in labels.items():
        if f"{result.expected_order[n]:g}" not in t.get_text():
            bad.append(f"{n}: label {t.get_text()!r} does not give the slope")
    bad += [f"slope labels overlap: {a!r}, {b!r}"
            for a, b in _overlapping(_boxes(fig, list(labels.values())))]
    return bad


def unit_problems(ax, result) -> list[str]:
    """The x label must give the study's unit of h (or dt) in parentheses, the y label
    (with the legend, when the norms' units differ) each norm's unit; no placeholder."""
    bad = []
    xl, yl = ax.get_xlabel(), ax.get_ylabel()
    legend = " ".join(t.get_text() for t in ax.get_legend().get_texts())
    for text in (xl, yl):
        if any(p in text for p in PLACEHOLDERS):
            bad.append(f"placeholder in {text!r}")
        if not re.search(r"\([^)]+\)", text):
            bad.append(f"no unit in parentheses in {text!r}")
    units = result.units or {}
    unit = units.get(result.refine)
    if not unit or f"({unit}" not in xl:
        bad.append(f"x label {xl!r} lacks the unit {unit!r} of {result.refine}")
    for norm in result.levels[0].errors:
        u = units.get(norm)
        tex = re.sub(r"\^\(?(-?\d+(?:/\d+)?)\)?", r"$^{\1}$", u) if u else None
        if not tex or (tex not in yl.replace("\n", " ") and tex not in legend):
            bad.append(f"the unit {u!r} of {norm} is in neither the y label nor the legend")
    return bad


def cap_problems(ax, result) -> list[str]:
    """Each asserted norm with a cap needs its marker at the finest h, at the cap."""
    caps = by_gid(ax, "cap:")
    x = result.sizes()
    bad = []
    for norm, cap in result.finest_cap.items():
        if norm not in result.expected_order:
            continue
        if norm not in caps:
            bad.append(f"{norm}: no cap marker")
            continue
        cx, cy = caps[norm].get_data()
        if not (np.isclose(cx[0], x.min()) and np.isclose(cy[0], cap)):
            bad.append(f"{norm}: cap marker at ({cx[0]}, {cy[0]}), not (h_min, {cap})")
    if "fit-window" not in by_gid(ax, ""):
        bad.append("the levels of the fitted order are not marked")
    return bad


def verdict_problems(ax, result) -> list[str]:
    title = ax.get_title()
    verdict = "PASS" if result.passed else "FAIL"
    return [] if verdict in title else [f"title {title!r} does not say {verdict}"]


# ---------------------------------------------------------------- the real plot
@pytest.mark.parametrize("n_levels", [4, 7])
def test_convergence_plot_is_readable(figure, n_levels):
    result = fake_study(n_levels)
    fig, ax = figure(result)
    assert tick_overlaps(fig, ax) == []
    assert slopes_not_below_data(ax, result) == []
    assert slope_label_problems(fig, ax, result) == []
    assert unit_problems(ax, result) == []
    assert cap_problems(ax, result) == []
    assert verdict_problems(ax, result) == []


def test_a_failing_study_says_fail(figure):
    result = fake_study(fail=True)
    assert not result.passed
    fig, ax = figure(result)
    assert "FAIL" in ax.get_title() and verdict_problems(ax, result) == []
    assert any("(FAIL)" in t.get_text() for t in ax.get_legend().get_texts())


def test_a_real_study_plot_carries_its_units(figure):
    from verification.convergence import load_studies

    result = load_studies()["solute-1d-p1-advective"].run(True)
    fig, ax = figure(result)
    assert unit_problems(ax, result) == []
    assert "kg/m$^{3}$" in ax.get_ylabel() + ax.get_legend().get_texts()[0].get_text()
    assert ax.get_xlabel() == "h, element size (m)"


# ---------------------------------------------------------------- controls
def test_control_overlapping_tick_labels_are_seen(figure):
    fig, ax = figure(fake_study())
    ax.set_xticks(np.linspace(0.01, 0.011, 5), ["0.0100000"] * 5)
    assert tick_overlaps(fig, ax)


def test_control_a_slope_on_the_data_is_seen(figure):
    result = fake_study()
    fig, ax = figure(result)
    line = by_gid(ax, "slope:")["H1"]
    line.set_ydata(np.asarray(line.get_ydata()) * 3.5)     # through the data
    assert any(b.startswith("H1") for b in slopes_not_below_data(ax, result))


def test_control_overlapping_or_missing_slope_labels_are_seen(figure):
    result = fake_study()
    fig, ax = figure(result)
    labels = by_gid(ax, "slope-label:")
    labels["SUPG"].set_position(labels["H1"].get_position())
    assert any("overlap" in b for b in slope_label_problems(fig, ax, result))
    labels["SUPG"].remove()
    assert "SUPG: no slope label" in slope_label_problems(fig, ax, result)


def test_control_a_plot_without_units_is_seen(figure):
    result = fake_study(units=False)
    fig, ax = figure(result)
    assert any("placeholder" in b for b in unit_problems(ax, result))
    fig2, ax2 = figure(fake_study())
    ax2.set_ylabel("error norm (the field's units)")
    assert any("placeholder" in b for b in unit_problems(ax2, fake_study()))


def test_control_a_missing_cap_or_verdict_is_seen(figure):
    result = fake_study()
    fig, ax = figure(result)
    by_gid(ax, "cap:")["L2"].remove()
    assert cap_problems(ax, result) == ["L2: no cap marker"]
    ax.set_title("fake-1d-p1")
    assert verdict_problems(ax, result)


# ---------------------------------------------------------------- the cross-check plot
def fake_records() -> list[dict]:
    x = ((np.arange(81) + 0.5) / 81).tolist()
    out = []
    for case in ("steady-layer-source", "fluid-nonlinear-diffusion"):
        schemes = fc.SCHEMES if case != "fluid-nonlinear-diffusion" else ("diffusion",)
        ours = np.sin(np.pi * np.asarray(x))
        for i, s in enumerate(schemes):
            d = 1e-4 * (i + 1) * np.cos(3 * np.asarray(x))
            out.append({"case": case, "scheme": s, "n_cells": 81, "agreement": 1e-4 * (i + 1),
                        "tolerance": 3e-4 * (i + 1), "passed": True, "profile_x": x,
                        "profile_ours": ours.tolist(), "profile_fipy": (ours + d).tolist()})
    return out


def axis_label_problems(fig) -> list[str]:
    """Every axis needs a y label with a unit in parentheses (no placeholder), and each
    bottom axis an x label with one."""
    bad = []
    for ax in fig.axes:
        for what, text in (("y", ax.get_ylabel()), ("x", ax.get_xlabel())):
            if what == "x" and not text:
                continue                         # the top row shares the bottom's x
            if not re.search(r"\(([^)]+)\)\s*$", text) or any(p in text for p in PLACEHOLDERS):
                bad.append(f"{what} label {text!r} has no unit")
    return bad


def indistinct_curves(fig) -> list[str]:
    """Pairs of data curves of one panel with the same colour, line style and marker."""
    bad = []
    for k, ax in enumerate(fig.axes):
        seen = {}
        for line in ax.get_lines():
            gid = line.get_gid() or ""
            if not gid.split(":")[0] in ("ours", "fipy", "diff"):
                continue
            key = (matplotlib.colors.to_hex(line.get_color()), str(line.get_linestyle()),
                   str(line.get_marker()))
            if key in seen:
                bad.append(f"panel {k}: {seen[key]} and {gid} look the same")
            seen[key] = gid
    return bad


def test_crosscheck_plot_axes_are_labelled_and_curves_distinct():
    recs = fake_records()
    fig = fc.figure(recs)
    try:
        assert len(fig.axes) == 4
        assert axis_label_problems(fig) == []
        assert indistinct_curves(fig) == []
        bottom = fig.axes[2]                        # (2, n) grid: row 1, column 0
        assert bottom.get_ylabel() == "|FiPy - ours| (nondimensional)"
        assert "kg/m$^{3}$" in fig.axes[3].get_ylabel()
        # each scheme's difference and its tolerance line, in the same colour
        diffs, tols = by_gid(bottom, "diff:"), by_gid(bottom, "tolerance:")
        assert set(diffs) == set(tols) == set(fc.SCHEMES)
        for s in fc.SCHEMES:
            assert diffs[s].get_color() == tols[s].get_color()
            assert np.allclose(tols[s].get_ydata(), [r["tolerance"] for r in recs
                                                     if r["scheme"] == s][0])
    finally:
        plt.close(fig)


def test_control_unlabelled_difference_axis_and_identical_curves_are_seen():
    fig = fc.figure(fake_records())
    try:
        fig.axes[2].set_ylabel("FiPy - ours")
        assert axis_label_problems(fig) == ["y label 'FiPy - ours' has no unit"]
        a, b = list(by_gid(fig.axes[0], "fipy:").values())[:2]
        b.set_color(a.get_color())
        b.set_linestyle(a.get_linestyle())
        b.set_marker(a.get_marker())
        assert len(indistinct_curves(fig)) == 1
    finally:
        plt.close(fig)


@pytest.mark.parametrize("step", ["_separate_labels", "_thin_tick_labels"])
def test_control_without_the_layout_steps_labels_collide(figure, monkeypatch, step):
    """The fake study's labels do collide (H1 and SUPG share a slope and nearly their
    errors; seven levels' tick labels crowd the axis): the checks above see what the
    plot's layout steps remove."""
    from verification import convergence

    monkeypatch.setattr(convergence, step, lambda *a, **k: None)
    result = fake_study()
    fig, ax = figure(result)
    if step == "_separate_labels":
        assert any("overlap" in b for b in slope_label_problems(fig, ax, result))
    else:
        assert tick_overlaps(fig, ax)
