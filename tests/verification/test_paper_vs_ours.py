"""The paper-vs-ours table: current with the stored results, the stored results
reproduced by a fresh run of the fast scenes, and the error band's arithmetic."""

from __future__ import annotations

import math

import pytest

from verification import paper_vs_ours as pvo


def test_the_doc_is_current_with_the_stored_results():
    assert pvo.DOC.read_text() == pvo.markdown(pvo.load_results()), (
        "docs/paper-vs-ours.md is stale: run python -m verification.paper_vs_ours")


def test_every_row_has_results_and_a_verdict():
    results = pvo.load_results()
    for row in pvo.ROWS:
        assert {row.scene, *row.needs} <= set(results), row
        ours, verdict, why = row.evaluate(results)
        assert verdict in ("agree", "differ", "not comparable") and ours and why


def mismatches(stored: dict, fresh: dict, rtol: float) -> list[str]:
    a, b = pvo.flat_scalars(stored), pvo.flat_scalars(fresh)
    bad = sorted(set(a) ^ set(b))
    for k in set(a) & set(b):
        if not math.isclose(a[k], b[k], rel_tol=rtol, abs_tol=1e-300):
            bad.append(f"{k}: stored {a[k]!r}, fresh {b[k]!r}")
    return bad


@pytest.fixture(scope="module")
def fresh(tmp_path_factory):
    from verification.paper_scenes import load_scene, run_scene

    out = tmp_path_factory.mktemp("fast")
    return {n: pvo.compact(run_scene(load_scene(n), out / n, progress=False))
            for n in pvo.FAST_SCENES}


@pytest.mark.parametrize("name", pvo.FAST_SCENES)
def test_a_fresh_full_run_reproduces_the_stored_results(fresh, name):
    stored = pvo.load_results()[name]
    key = "headline" if "headline" in stored else "result"
    assert stored["provenance"]["mesh"] == fresh[name]["provenance"]["mesh"]
    assert mismatches(stored[key], fresh[name][key], pvo.RTOL_REPRODUCE) == []


def test_the_reproduction_check_sees_a_ten_percent_change(fresh):
    """Negative control: one headline number 10 % off is reported."""
    stored = pvo.load_results()["constriction-upper"]["headline"]
    changed = {**stored, "relaxation_after_ramp_m": 1.1 * stored["relaxation_after_ramp_m"]}
    bad = mismatches(changed, fresh["constriction-upper"]["headline"], pvo.RTOL_REPRODUCE)
    assert len(bad) == 1 and bad[0].startswith("relaxation_after_ramp_m")


def test_gci_of_a_second_order_triple_bounds_the_error():
    """f(h) = 1 + h^2 at h = 0.4, 0.2, 0.1: observed order 2, GCI = 1.25 * 0.03 / 3, which
    bounds the fine level's true error 0.01; a first-order triple gets order 1."""
    g = pvo.gci(1.16, 1.04, 1.01)
    assert g["order"] == pytest.approx(2.0) and not g["oscillating"]
    assert g["band"] == pytest.approx(0.0125) and g["band"] >= 0.01
    g1 = pvo.gci(1.4, 1.2, 1.1)
    assert g1["order"] == pytest.approx(1.0) and g1["band"] == pytest.approx(0.125)
    osc = pvo.gci(1.0, 1.2, 1.1)
    assert osc["oscillating"] and osc["band"] == pytest.approx(0.1)
