"""Every study records what it solved and how: its parameters, its discretisation (the
levels or steps it refined, with mesh, order and end time) and its solver settings with
their tolerances (``StudyResult.provenance``), and the unit of every norm it reports
(``StudyResult.units``). One fast study per family, in its quick form; the slow ones
(``mech-locking``, the coupled time studies) with their expensive solves replaced."""

from __future__ import annotations

import json
import types

import numpy as np
import pytest

from verification.convergence import StudyResult, load_studies, study_provenance

from ..synthetic import synthetic_study

FAST = ("solute-1d-p1-advective", "solute-1d-time-be", "fluid-1d-p1-space",
        "fluid-1d-time-be", "collagen-time-bdf2", "mech-axi-q2-upper",
        "coupled-axi-q2-upper")


def record_gaps(result: StudyResult) -> list[str]:
    """What a study's record lacks (empty: complete)."""
    prov, gaps = result.provenance or {}, []
    params = prov.get("parameters")
    if not isinstance(params, dict) or not params:
        gaps.append("provenance.parameters: missing or empty")
    d = prov.get("discretisation")
    if not isinstance(d, dict) or not d:
        gaps.append("provenance.discretisation: missing or empty")
        d = {}
    n = len(result.levels)
    if result.refine == "h":
        for key in ("geometry", "order", "levels"):
            if key not in d:
                gaps.append(f"provenance.discretisation.{key}: missing (a space study)")
        if "levels" in d and len(d["levels"]) != n:
            gaps.append(f"provenance.discretisation.levels: {len(d['levels'])} for {n} "
                        f"levels")
    else:
        if "t_end" not in d:
            gaps.append("provenance.discretisation.t_end: missing (a time study)")
        steps = d.get("dt", d.get("steps"))
        if not isinstance(steps, (list, tuple)) or len(steps) != n:
            gaps.append(f"provenance.discretisation.dt or .steps: not a list of the {n} "
                        f"levels' steps (got {steps!r})")
    solver = prov.get("solver")
    if not isinstance(solver, dict) or not solver:
        gaps.append("provenance.solver: missing or empty")
    elif not any("tol" in str(k).lower() for k in solver):
        gaps.append(f"provenance.solver: no tolerance among {sorted(solver)}")
    units = result.units or {}
    for key in [result.refine, *result.levels[0].errors]:
        if not units.get(key):
            gaps.append(f"units[{key!r}]: missing")
    return gaps


@pytest.fixture(scope="module")
def studies():
    return load_studies()


@pytest.mark.parametrize("name", FAST)
def test_every_study_records_parameters_discretisation_and_solver(studies, name):
    result = studies[name].run(True)
    assert record_gaps(result) == [], f"{name}:\n" + "\n".join(record_gaps(result))
    # the record is JSON as written by `growthref converge --json`, and meets its schema
    from verification.convergence import _json_default
    from verification.schemas import validate

    rec = json.loads(json.dumps(result.to_json(), default=_json_default))
    validate(rec)
    assert rec["units"] == result.units


def _synthetic(**changes) -> StudyResult:
    prov = {"parameters": {"D": 1.0},
            "discretisation": {"geometry": "1d", "order": 1, "levels": [2, 4, 8]},
            "solver": {"newton_rtol": 1e-12}}
    prov.update(changes)
    return synthetic_study([0.5, 0.25, 0.125], lambda x: {"L2": x**2}, {"L2": 2.0},
                           {"L2": 0.2}, dofs=lambda x: 10, provenance=prov,
                           units={"h": "m", "L2": "kg/m^3 · m^(1/2)"})


@pytest.mark.parametrize("change,gap", [
    ({"solver": {"method": "newton"}}, "no tolerance"),
    ({"solver": {}}, "provenance.solver"),
    ({"parameters": {}}, "provenance.parameters"),
    ({"discretisation": {"geometry": "1d", "order": 1, "levels": [2, 4]}}, "2 for 3 levels"),
    ({"discretisation": {"levels": [2, 4, 8]}}, "discretisation.geometry")])
def test_the_record_check_names_what_is_missing(change, gap):
    """Controls: a complete synthetic record passes; each omission is named."""
    assert record_gaps(_synthetic()) == []
    gaps = record_gaps(_synthetic(**change))
    assert any(gap in g for g in gaps), gaps


def test_a_record_without_units_is_named():
    r = _synthetic()
    r.units = {"h": "m"}
    assert record_gaps(r) == ["units['L2']: missing"]


def test_study_provenance_holds_the_three_entries():
    rec = study_provenance(parameters={"D": 1.0}, discretisation={"levels": [2]},
                           solver={"rtol": 1e-10}, study="x")
    assert rec["parameters"] == {"D": 1.0} and rec["solver"] == {"rtol": 1e-10}
    assert rec["discretisation"] == {"levels": [2]} and rec["study"] == "x"
    assert {"version", "git_revision", "dependencies"} <= set(rec)


def test_mech_locking_records_its_ratio_meshes_and_solver(monkeypatch):
    """``mech-locking`` (about a minute) with its solves replaced by stand-ins: the record
    it builds around them."""
    import verification.mechanics_studies as ms

    def solve(geometry, order, fluid, n, **kw):
        sol = types.SimpleNamespace(newton=[types.SimpleNamespace(iterations=3)])
        return ({"L2": 1.0 / n**2, "H1": 1.0 / n}, types.SimpleNamespace(n_dofs=3 * n**3),
                sol, 0.0)
    monkeypatch.setattr(ms, "solve_mms", solve)
    monkeypatch.setattr(ms, "interpolation_errors", lambda *a: {"L2": 1.0, "H1": 1.0})
    monkeypatch.setattr(ms, "locking_case", lambda: types.SimpleNamespace(
        fields={"rho0_c": 500.0}, record={"displacement": ["..."]}))
    result = ms.run_locking(True)
    assert record_gaps(result) == [], record_gaps(result)
    p = result.provenance
    assert p["parameters"]["ratio"] == 1e9 and p["parameters"]["kappa_f"] > 1e12
    assert p["discretisation"]["levels"] == [2, 3, 4]
    assert p["solver"]["line_search"] is False and p["solver"]["n_steps"] == 8
    assert p["solver"]["rtol"] == 1e-10


def test_coupled_time_study_records_its_steps_and_reference(monkeypatch):
    """A coupled time study (its dt -> 0 reference alone takes a minute) against a
    stand-in reference (the exact state at T): the record, not the orders."""
    from verification import coupled_studies as cs

    case = cs.case_for("axisymmetric", "upper", time_dependent=True)
    pb = cs.build(case, cs.TIME_MESH)
    ref = cs.exact_state(pb, case, cs.TIME_T_END)
    result = cs.run_time_study("coupled-axi-q1-upper-be", "be", True, steps=[2, 4, 8],
                               reference=ref)
    assert record_gaps(result) == [], record_gaps(result)
    d = result.provenance["discretisation"]
    assert d["steps"] == [2, 4, 8] and d["t_end"] == cs.TIME_T_END
    assert np.allclose(d["dt"], [cs.TIME_T_END / n for n in (2, 4, 8)])
    assert "Richardson" in d["reference"]
    s = result.provenance["solver"]
    assert s["rtol"] == 1e-10 and s["line_search"] is True and s["max_iter"] == 30
