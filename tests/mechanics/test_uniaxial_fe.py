"""The uniaxial scene: FE solver against the semi-analytic homogeneous solution, and the
scene's outputs (JSON with provenance, CSV, PNG)."""

from __future__ import annotations

import csv
import json

import numpy as np
import pytest

from verification.scenes import FE_RTOL, SCENES, compare_fe, fe_uniaxial, run_uniaxial
from verification.uniaxial import UniaxialCase, grown, locking_stretch, uniaxial_curve


def _check(rows) -> bool:
    """The scene's acceptance check: every FE point within FE_RTOL of the semi-analytic one."""
    return all(r["rel_diff_P33"] <= FE_RTOL and r["rel_diff_lateral"] <= FE_RTOL for r in rows)


@pytest.mark.parametrize("coupling", ["none", "upper", "lower"])
@pytest.mark.parametrize("rho0_c", [500.0, 600.0])
def test_axisymmetric_fe_matches_semi_analytic_up_to_near_locking(coupling, rho0_c):
    case = grown(UniaxialCase(coupling=coupling), rho0_c)
    g = case.growth_stretch
    # a moderate stretch and the near-locking one (r/L = 0.99)
    stretches = [1.2 * g, locking_stretch(case)]
    curve = uniaxial_curve(case, n_points=2)
    rows = compare_fe(curve, fe_uniaxial(case, stretches, geometry="axisymmetric"))
    assert _check(rows), [(r["rel_diff_P33"], r["rel_diff_lateral"]) for r in rows]
    assert rows[-1]["P33"] > 4 * rows[0]["P33"]   # the stiffening near locking is reached


@pytest.mark.parametrize("coupling", ["none", "upper"])
def test_3d_cylinder_fe_matches_semi_analytic(coupling):
    case = grown(UniaxialCase(coupling=coupling), 600.0)
    rows = compare_fe(uniaxial_curve(case, n_points=2),
                      fe_uniaxial(case, [1.3 * case.growth_stretch], geometry="3d"))
    assert _check(rows)


def test_q2_and_cartesian_axes_give_the_same_homogeneous_answer():
    case = UniaxialCase(coupling="lower")
    curve = uniaxial_curve(case, n_points=2)
    assert _check(compare_fe(curve, fe_uniaxial(case, [1.25], geometry="axisymmetric",
                                                order=2)))
    assert _check(compare_fe(curve, fe_uniaxial(case, [1.25], geometry="3d",
                                                axes="cartesian")))


def test_comparison_rejects_a_confined_specimen(monkeypatch):
    # negative control: the FE specimen with its lateral surface held (u_r = 0 on r = R)
    # carries a different axial stress; the same acceptance check must reject it
    import reference.mechanics.solver as ms
    from verification import scenes

    original = scenes._grip_conditions

    def confined(geometry, stretch, length, radius):
        bcs = original(geometry, stretch, length, radius)
        return bcs + [ms.Dirichlet(lambda x: np.abs(x[0] - radius) <= 1e-12 * radius, 0, 0.0)]

    monkeypatch.setattr(scenes, "_grip_conditions", confined)
    case = UniaxialCase()
    rows = compare_fe(uniaxial_curve(case, n_points=2),
                      fe_uniaxial(case, [1.2], geometry="axisymmetric"))
    assert not _check(rows)
    assert rows[0]["rel_diff_P33"] > 0.1


def test_comparison_rejects_the_printed_energy_scaling():
    # negative control: FE with the printed (concentration-free) collagen energy held against
    # the semi-analytic curve of the adopted mass-specific reading, grown tissue
    case = grown(UniaxialCase(), 600.0)
    wrong = grown(UniaxialCase(scaling="printed"), 600.0)
    rows = compare_fe(uniaxial_curve(case, n_points=2),
                      fe_uniaxial(wrong, [1.3 * case.growth_stretch], geometry="axisymmetric"))
    assert not _check(rows)


def test_run_uniaxial_writes_json_csv_png(tmp_path, capsys):
    assert SCENES["uniaxial"] is run_uniaxial
    j, c, p = tmp_path / "u.json", tmp_path / "u.csv", tmp_path / "u.png"
    assert run_uniaxial(json_path=str(j), csv_path=str(c), plot_path=str(p), quick=True) == 0
    out = capsys.readouterr().out
    assert "PASS" in out and "near-locking" in out
    data = json.loads(j.read_text())
    assert data["passed"] and data["max_relative_difference"] <= FE_RTOL
    assert data["provenance"]["package"] == "growthref"
    assert "R2" in data["provenance"]["readings"]
    assert len(data["results"]) == 6
    for res in data["results"]:
        assert res["semi_analytic"][-1]["chain_fraction"] == pytest.approx(0.99, abs=1e-9)
        assert "axisymmetric-Q1" in res["fe"]
    for coupling, g in data["growth"].items():
        assert g["P33_ratio_min"] == pytest.approx(g["g_squared"], rel=1e-8), coupling
    with open(c) as fh:
        rows = list(csv.DictReader(fh))
    assert {r["source"] for r in rows} >= {"semi-analytic", "fe-axisymmetric-Q1", "fe-3d-Q1"}
    assert p.stat().st_size > 10_000 and p.read_bytes()[:4] == b"\x89PNG"
    assert sorted(x.name for x in tmp_path.iterdir()) == ["u.csv", "u.json", "u.png"]
