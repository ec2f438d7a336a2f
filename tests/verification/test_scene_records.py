"""The ``uniaxial`` scene's record: the cases' parameters, the FE meshes and the Newton
settings of the FE points, and how the semi-analytic curve was solved. The FE solves are
replaced by the semi-analytic values (the record, not the agreement, is tested here;
tests/mechanics/test_uniaxial_fe.py runs the FE)."""

from __future__ import annotations

import json

from verification import scenes
from verification.uniaxial import solve_lateral


def test_uniaxial_records_cases_meshes_and_newton_settings(tmp_path, monkeypatch):
    def semi_analytic_fe(case, stretches, *, geometry="axisymmetric", order=1, **kw):
        out = []
        for s in stretches:
            pt = solve_lateral(s, case)
            out.append({"stretch": s, "P33": pt.P33, "lateral": pt.lateral[0]})
        return out
    monkeypatch.setattr(scenes, "fe_uniaxial", semi_analytic_fe)
    path = tmp_path / "u.json"
    assert scenes.run_uniaxial(json_path=str(path), quick=True) == 0
    rec = json.loads(path.read_text())
    prov = rec["provenance"]
    # the cases: coupling and concentrations before and after growth, with the Table
    cases = prov["cases"]
    assert [(c["coupling"], c["rho0_c"]) for c in cases] == [
        (c, r) for c in ("none", "upper", "lower") for r in (500.0, 600.0)]
    assert all(c["params"]["kappa_f"] == 1e9 and c["params"]["N"] == 7e21 for c in cases)
    assert [c["rho0_c"] for c in cases] == [r["case"]["rho0_c"] for r in rec["results"]]
    # the FE meshes of the comparison (quick: axisymmetric Q1 and the 3D cylinder)
    mesh = prov["mesh"]
    assert set(mesh) == {"axisymmetric-Q1", "3d-Q1"}
    axi = mesh["axisymmetric-Q1"]
    assert (axi["order"], axi["formulation"], axi["axes"]) == (1, "fbar", "cylindrical")
    assert axi["n_elements"] == 8 and axi["n_nodes"] == 15
    assert mesh["3d-Q1"]["n_elements"] == 144
    # Newton of the FE points and the semi-analytic root finding
    fe = prov["solver"]["fe"]
    assert fe["rtol"] == 0.0 and fe["max_iter"] == 40 and fe["halvings"] == 8
    assert "1e-10 N k theta A" in fe["atol"]
    assert "Brent" in prov["solver"]["semi_analytic"]["lateral_stretch"]
    assert prov["solver"]["fe_rtol"] == scenes.FE_RTOL == rec["fe_rtol"]
    assert prov["points"]["semi_analytic"] == 12 and prov["points"]["fe_every"] == 4
    assert "R2" in prov["readings"] and prov["parameters"]["kappa_f"] == 1e9


def test_the_recorded_newton_settings_are_the_ones_used(monkeypatch):
    """Control: fe_uniaxial calls Newton with the recorded rtol and iteration cap."""
    import reference.fem.newton as nw

    seen = {}
    real = nw.newton

    def spy(*a, **kw):
        seen.update(kw)
        return real(*a, **kw)
    monkeypatch.setattr(nw, "newton", spy)
    from verification.uniaxial import UniaxialCase

    scenes.fe_uniaxial(UniaxialCase(), [1.05])
    assert seen["rtol"] == scenes.FE_NEWTON["rtol"]
    assert seen["max_iter"] == scenes.FE_NEWTON["max_iter"]
