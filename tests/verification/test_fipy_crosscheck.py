"""FiPy cross-check: agreement within a tolerance derived from both discretisation errors."""

from __future__ import annotations

import json

import numpy as np

from verification import fipy_crosscheck as fc


def test_crosscheck_main_quick(tmp_path, monkeypatch):
    # the fluid case is its own test's business; here only its wiring is checked
    stub = {"case": "fluid-stub", "scheme": "-", "n_cells": 0, "agreement": 0.0,
            "tolerance": 1.0, "passed": True, "our_order": 2.0, "fipy_order": 2.0}
    monkeypatch.setattr(fc, "fluid_records", lambda quick: [stub])
    js, png = tmp_path / "x.json", tmp_path / "x.png"
    rc = fc.main(str(js), str(png), quick=True)
    data = json.loads(js.read_text())
    recs = data["records"]
    assert png.stat().st_size > 1000
    assert "provenance" in data
    from verification.schemas import validate

    validate(data)                       # growthref.crosscheck/1 (docs/schemas.md)
    keys = {"case", "scheme", "n_cells", "agreement", "tolerance", "passed", "our_order",
            "fipy_order"}
    assert all(keys <= set(r) for r in recs)
    assert {r["scheme"] for r in recs if r["case"] == "transient-mm"} == set(fc.SCHEMES)
    assert recs[-1]["case"] == "fluid-stub"
    for r in recs:
        assert r["passed"], r
        assert r["agreement"] <= r["tolerance"]
    assert rc == 0
    # both converge to the same (exact) limit in the steady case
    for r in recs:
        if r["case"] == "steady-layer-source":
            assert np.all(np.diff(r["fipy_errors_vs_exact"]) < 0), r["scheme"]
            assert np.all(np.diff(r["our_errors_vs_exact"]) < 0)
    # each record says what it solved and how: D, velocity, dt, both codes' solvers
    for r in recs[:-1]:
        st = r["settings"]
        assert st["D"] > 0 and st["velocity"] == 1.0 and st["units"], r["case"]
        assert st["fipy"]["linear_solver"] == {
            "class": "fipy.solvers.scipy.LinearLUSolver", "tolerance": 1e-14, "iterations": 10}
        assert st["fipy"]["cells"] == r["levels"] == [27, 81, 243]
        assert st["ours"]["newton_rtol"] == 1e-12 and st["ours"]["levels"] == [9, 27, 81, 243]
        assert st["ours"]["element"].startswith("P2")
    steady = next(r["settings"] for r in recs if r["case"] == "steady-layer-source")
    transient = next(r["settings"] for r in recs if r["case"] == "transient-mm")
    assert steady["D"] == 1 / 50 and steady["dt"] is None and steady["ours"]["time"] == "steady"
    assert transient["D"] == fc.D2 and transient["t_end"] == fc.T_END
    assert transient["steps"]["243"] == 40 and transient["dt"]["243"] == fc.T_END / 40
    assert transient["fipy"]["sweeps"] == {"change_below": 1e-10, "max_sweeps": 50}
    assert transient["k_max"] == 5.0 and transient["ours"]["time"].startswith("BDF2")
    prov = data["provenance"]
    for key in ("parameters", "mesh", "solver"):
        assert set(prov[key]) == {"steady-layer-source", "transient-mm"}, key
    assert prov["solver"]["transient-mm"]["fipy"]["linear_solver"]["tolerance"] == 1e-14
    assert prov["mesh"]["steady-layer-source"]["fipy_cells"] == [27, 81, 243]
    assert prov["parameters"]["transient-mm"]["D"] == fc.D2


def test_the_fluid_record_holds_its_data_grids_and_solvers():
    from verification.fipy_fluid import fluid_case

    rec = fluid_case(quick=True)
    st = rec["settings"]
    assert st["D_f"] == 1e-14 and st["kappa_f"] == 1e9 and st["k_f"] == 0.07
    assert st["rho_ini"] == 400.0 and st["bath"] == 410.0 and st["velocity"] == 0.0
    assert st["dt"] is None and "Gamma" in st["D"]
    assert st["fipy"]["cells"] == st["ours"]["levels"] == rec["levels"]
    assert st["fipy"]["linear_solver"]["tolerance"] == 1e-14
    assert st["fipy"]["sweeps"] == {"kind": "Picard", "change_below": 1e-10,
                                    "max_sweeps": 200}
    assert st["ours"]["newton_rtol"] == 1e-12 and st["ours"]["element"].startswith("P1")


def test_crosscheck_rejects_wrong_diffusivity(monkeypatch):
    """Negative control: our solver with D multiplied by 1.5 (a wrong law) fails the
    agreement check against the exponential, power-law and central schemes. (Upwind at the
    quick levels is pre-asymptotic, observed order ~0.6, so its Richardson-based tolerance,
    ~0.14, is too loose to see this error: a measured limitation, not asserted away.)"""
    real = fc._steady_exact

    def wrong_ours(n, Pe=50.0, order=2):
        u_ex, s_ex, a, D = real(Pe)
        monkeypatch.setattr(fc, "_steady_exact", lambda Pe: (u_ex, s_ex, a, 1.5 * D))
        try:
            return ours_real(n, Pe, order)
        finally:
            monkeypatch.setattr(fc, "_steady_exact", real)

    ours_real = fc.ours_steady
    monkeypatch.setattr(fc, "ours_steady", wrong_ours)
    recs = fc.run_case("steady-layer-source", quick=True)
    sharp = [r for r in recs if r["scheme"] != "upwind"]
    assert len(sharp) == 3 and not any(r["passed"] for r in sharp), \
        [(r["agreement"], r["tolerance"]) for r in recs]
