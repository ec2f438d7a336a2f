"""Table ``resnorms`` (register R17): the data file is the printed table, and the figures
of ``verification.resnorms`` are what the data say. Each check has a negative control."""

from __future__ import annotations

import re
from dataclasses import replace
from pathlib import Path

import numpy as np
import pytest

from verification import resnorms as rn

# the table as printed: the paper's LaTeX source of Table resnorms, kept verbatim here
PRINTED = Path(__file__).resolve().parent / "data" / "resnorms-table.tex"
ROWS = rn.load()


def parse_latex_table(text: str) -> list[tuple[str, int, int, str, str]]:
    """(case, pass, iteration, residual as printed 'm e x', cpu as printed) from the tex."""
    body = text[text.index(r"Pass & \multicolumn{2}"):text.index(r"\label{resnorms}")]
    out, p, it = [], 0, {"strong": 0, "weak": 0}
    num = re.compile(r"\$\s*([\d.]+)\s*\\times\s*10\^\{(-?\d+)\}\s*\$")
    for line in body.splitlines():
        cells = [c.strip() for c in line.split(r"\\")[0].split("&")]
        if len(cells) != 5 or "Residual" in line or "Pass" in line:
            continue
        if cells[0]:
            p, it = int(cells[0]), {"strong": 0, "weak": 0}
        for case, res, cpu in (("strong", cells[1], cells[2]), ("weak", cells[3], cells[4])):
            m = num.match(res)
            if m:
                it[case] += 1
                out.append((case, p, it[case], f"{m.group(1)}e{m.group(2)}", cpu))
    return out


def is_the_printed_table(printed, rows) -> bool:
    """The rows hold exactly the printed entries, in the printed order."""
    return len(printed) == len(rows) and all(
        (row.case, row.pass_, row.iteration) == (case, p, k)
        and row.residual == float(res) and row.cpu_s == float(cpu)
        for (case, p, k, res, cpu), row in zip(printed, rows, strict=True))


def test_data_file_is_the_printed_table():
    printed = parse_latex_table(PRINTED.read_text())
    assert len(printed) == 56            # 8 passes: 34 strong and 22 weak iterations
    assert is_the_printed_table(printed, ROWS)


def test_printed_table_check_rejects_a_changed_entry():
    # negative control: one residual mistyped in the transcription, or one row dropped
    printed = parse_latex_table(PRINTED.read_text())
    assert not is_the_printed_table(printed, [replace(ROWS[3], residual=1.076e-4)
                                              if i == 3 else r for i, r in enumerate(ROWS)])
    assert not is_the_printed_table(printed, ROWS[:-1])


# ----------------------------------------------------------------------------- CPU
@pytest.mark.parametrize("case", rn.CASES)
def test_cpu_column_is_cumulative(case):
    assert rn.cpu_is_cumulative(ROWS, case)


def test_cumulative_check_rejects_per_iteration_times():
    # negative control: the same column as per-row increments is not a running total
    by_case = [r for r in ROWS if r.case == "strong"]
    incr = [replace(r, cpu_s=r.cpu_s - (by_case[i - 1].cpu_s if i else 0.0))
            for i, r in enumerate(by_case)]
    assert not rn.cpu_is_cumulative(incr, "strong")


def test_cpu_gap_between_passes_is_one_iteration_longer_when_weakly_coupled():
    # every row costs one Newton iteration (~27 s) in both cases; between passes the strong
    # case spends 3.6 s (the fluid transport solve), the weak case one iteration more
    it_s, gap_s = rn.cpu_increments(ROWS, "strong")
    it_w, gap_w = rn.cpu_increments(ROWS, "weak")
    # tolerance: the printed CPU times scatter by about +-1 s (machine noise)
    assert np.median(it_s) == pytest.approx(np.median(it_w), abs=1.0)
    assert np.all(gap_s < 0.2 * np.median(it_s))
    assert np.median(gap_w) == pytest.approx(np.median(it_w) + np.median(gap_s), abs=1.0)


# ----------------------------------------------------------------------------- contraction
def is_geometric(rows, case, tol) -> bool:
    """The first residuals of passes 2-8 follow C q^p within the relative ``tol``."""
    return rn.contraction_factor(rows, case)[1] < tol


@pytest.mark.parametrize("case", rn.CASES)
def test_first_residuals_decrease_linearly(case):
    # the text: "the initial mechanics residual norms in successive passes are decreasing
    # linearly in both cases": a geometric sequence; tolerance: 4 significant digits
    # printed (strong, 0.05 %) and the weak case's visible scatter (5 %)
    assert is_geometric(ROWS, case, tol=5e-4 if case == "strong" else 5e-2)
    q, _ = rn.contraction_factor(ROWS, case)
    r = rn.first_residuals(ROWS, case)
    np.testing.assert_allclose(r[2:] / r[1:-1], q, rtol=0.1 if case == "weak" else 1e-3)


def test_geometric_check_rejects_an_algebraic_decay():
    # negative control: r_p = r_2 (2/p)^2 decays algebraically, not geometrically
    alg = [replace(r, residual=5e-6 * (2.0 / r.pass_) ** 2) if r.iteration == 1 else r
           for r in ROWS]
    assert not is_geometric(alg, "strong", tol=5e-2)


def test_strongly_coupled_case_contracts_far_more_slowly():
    q_s, _ = rn.contraction_factor(ROWS, "strong")
    q_w, _ = rn.contraction_factor(ROWS, "weak")
    assert q_s > 0.95 and q_w < 0.1  # "rapid decrease ... in the weakly coupled case"
    # it would take the strong case about a thousand passes to reach the weak pass-8 level
    target = rn.first_residuals(ROWS, "weak")[-1]
    last = rn.first_residuals(ROWS, "strong")[-1]
    n = rn.passes_to_reach(ROWS, "strong", target)
    assert n == pytest.approx(8 + np.log(target / last) / np.log(q_s), rel=1e-12)
    assert n > 500
    # negative control: swapping the case labels breaks the claim
    swapped = [replace(r, case={"strong": "weak", "weak": "strong"}[r.case]) for r in ROWS]
    assert rn.contraction_factor(swapped, "strong")[0] < 0.95


# ----------------------------------------------------------------------------- Newton
def converges_linearly(orders: np.ndarray) -> bool:
    """First observed order of a pass near 1 (below 1.5), not Newton's 2."""
    return bool(orders.size and orders[0] < 1.5)


def test_mechanics_iterations_converge_linearly_after_the_first_pass():
    # passes 2-8 of the strong case: ratios ~7e-5 then ~3.5e-5 (orders ~1.1), the
    # signature of an inexact Newton (a relative linear-solver tolerance), not r ~ C r^2
    orders = rn.newton_orders(ROWS, "strong")
    assert all(converges_linearly(orders[p]) for p in range(2, 9))
    # negative control: an exactly quadratic sequence r_{k+1} = r_k^2 / 1e-2 is rejected
    r = [5e-6]
    for _ in range(3):
        r.append(r[-1] ** 2 / 1e-2)
    q = np.array(r[1:]) / np.array(r[:-1])
    assert not converges_linearly(np.log(q[1:]) / np.log(q[:-1]))


def test_figures_runs_and_main_prints(capsys):
    f = rn.figures()
    assert set(f) == {"strong", "weak"} and f["strong"]["rows"] == len(
        [r for r in ROWS if r.case == "strong"])
    assert rn.main() == 0
    assert "contraction per pass" in capsys.readouterr().out
