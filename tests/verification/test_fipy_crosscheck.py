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
