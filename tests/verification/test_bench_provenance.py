"""Each benchmark (``verification/bench_*.py``) writes a record whose provenance holds the
package version, the revision, the dependency versions and what was timed: its
parameters, its meshes and its solver settings with their tolerances. The timed work is
replaced by stand-ins (a benchmark takes minutes); the record and the printed lines are
the real ones."""

from __future__ import annotations

import importlib
import json
import re
import types

import numpy as np
import pytest


def tolerances(obj, path="") -> dict:
    """Every entry of a nested record whose key names a tolerance, by its path."""
    out = {}
    if isinstance(obj, dict):
        for k, v in obj.items():
            p = f"{path}.{k}" if path else str(k)
            if "tol" in str(k).lower():
                out[p] = v
            out.update(tolerances(v, p))
    elif isinstance(obj, list):
        for i, v in enumerate(obj):
            out.update(tolerances(v, f"{path}[{i}]"))
    return out


def check_record(prov: dict) -> list[str]:
    """What a benchmark's provenance lacks (empty: complete)."""
    gaps = [f"{k}: missing" for k in ("version", "git_revision", "dependencies")
            if k not in prov]
    if not (prov.get("dependencies") or {}).get("numpy"):
        gaps.append("dependencies: no numpy version")
    for k in ("parameters", "mesh", "solver"):
        if not prov.get(k):
            gaps.append(f"{k}: missing or empty")
    if not tolerances(prov.get("solver", {})):
        gaps.append("solver: no tolerance")
    return gaps


def test_the_record_check_names_what_is_missing():
    """Control: a complete record passes; without solver tolerances or a mesh it fails."""
    from verification.provenance import provenance

    good = provenance(parameters={"a": 1.0}, mesh={"n": 8}, solver={"rtol": 1e-10})
    assert check_record(good) == []
    assert check_record({**good, "solver": {"method": "lu"}}) == ["solver: no tolerance"]
    assert check_record({**good, "mesh": {}}) == ["mesh: missing or empty"]


def test_bench_transport_records_regimes_levels_and_solvers(tmp_path, monkeypatch, capsys):
    from verification import bench_transport as bt

    monkeypatch.setattr(bt, "run_ours", lambda n, D, **kw: 1.0 / n**2)
    monkeypatch.setattr(bt, "run_fipy", lambda n, D, **kw: 3.0 / n)
    path = tmp_path / "t.json"
    assert bt.main(json_path=str(path), plot_path=str(tmp_path / "t.png"), quick=True) == 0
    out = capsys.readouterr().out
    # the printed figures, as before: one line per curve, then the ratio table
    assert re.search(r"diffusive +SUPG P1 BE: n=8 e=1\.56e-02 t=\S+ms", out)
    assert re.search(r"regime +tol +ours best +t_ours", out)
    prov = json.loads(path.read_text())["provenance"]
    assert check_record(prov) == []
    assert prov["parameters"]["D"] == {"diffusive": 1.0, "advective": 1e-3}
    assert (prov["parameters"]["a"], prov["parameters"]["k"],
            prov["parameters"]["T_end"]) == (bt.A, bt.K, bt.T_END)
    assert prov["mesh"]["levels"] == [8, 16, 32, 64] and "T_end / n" in prov["mesh"]["dt"]
    assert prov["solver"]["ours"]["newton_rtol"] == 1e-12
    assert prov["solver"]["fipy"]["linear_solver"]["tolerance"] == 1e-14
    assert len(prov["solver"]["ours"]["methods"]) == 8
    assert prov["timing"]["repeats"] == 1 and prov["quick"] is True


def _stub_scene_runs(monkeypatch, runner, *, steps, failing=None):
    """Scene runs replaced by one that builds the scene's problem (the benchmark records
    what it builds) and returns ``steps``, or raises SceneRunError(failing[name]); the
    fields-saving march replaced by a two-state one."""
    failing = failing or {}

    def fake_run(scene, out, progress=False):
        runner.kind_for(scene)
        if scene.name in failing:
            raise runner.SceneRunError(failing[scene.name])
        return {"steps": steps}
    monkeypatch.setattr(runner, "run_scene", fake_run)
    marching = importlib.import_module("reference.coupling.march")
    monkeypatch.setattr(marching, "march", lambda pb, x0, times, **kw:
                        types.SimpleNamespace(states=[x0, x0 + 1e-3]))


def test_bench_scenes_records_each_scene_as_resolved(tmp_path, monkeypatch, capsys):
    from verification import bench_scenes as bs
    from verification.paper_scenes import runner

    _stub_scene_runs(monkeypatch, runner, steps=[{"iterations": 3, "cuts": 0}] * 4)
    path = tmp_path / "s.json"
    assert bs.main(["--scenes", "constriction-upper", "resnorms", "--repeat", "1",
                    "--json", str(path)]) == 0
    out = capsys.readouterr().out
    assert re.search(r"constriction-upper +\S+ s \(median of 1\), 4 steps, iterations/step "
                     r"median 3\.0 max 3, cuts 0; last run: residual", out)
    assert re.search(r"fields: constriction to 2\.0 s with needed \(u, rho0_f, p\)", out)
    rec = json.loads(path.read_text())
    prov = rec["provenance"]
    assert check_record(prov) == []
    upper = prov["parameters"]["constriction-upper"]
    assert upper["parameters"]["model"]["kappa_f"] == {
        "value": 1.0e9, "unit": "Pa", "source": "Table parameters"}
    assert upper["quick"] is False
    assert prov["mesh"]["constriction-upper"]["n_r"] == 6
    assert prov["mesh"]["constriction-upper"]["unknowns"] > 0
    assert prov["solver"]["constriction-upper"] == {"method": "monolithic",
                                                    "linear_solver": "superlu", "rtol": 1e-10}
    assert prov["solver"]["resnorms"]["method"] == "staggered"
    assert prov["solver"]["resnorms"]["rtol"] == 1e-10
    fs = prov["fields_saving"]
    assert fs["parameters"]["n_r"] == 6 and fs["parameters"]["kappa_f"] == 1e9
    assert fs["mesh"] == {"n_r": 6, "n_z": 24, "order": 1, "t_end_s": 2.0, "dt_s": 0.1,
                          "scheme": "be"}
    assert fs["solver"]["rtol"] == 1e-10 and fs["solver"]["method"] == "monolithic"


def test_bench_coupled_records_problem_mesh_and_each_solver(tmp_path, monkeypatch, capsys):
    from verification import bench_coupled as bc

    pb = types.SimpleNamespace(layout=types.SimpleNamespace(size=700), D_f=1e-14,
                               model=types.SimpleNamespace(kappa_f=1e9))
    monkeypatch.setattr(bc, "run_case", lambda fluid, **kw: ([], pb))
    path = tmp_path / "c.json"
    assert bc.main(["--json", str(path), "--repeat", "1"]) == 0
    out = capsys.readouterr().out
    assert ("constriction step 0.5 -> 0.6 s, axisymmetric Q1 F-bar 6 x 24 (700 unknowns), "
            "kappa_f = 1e+09 Pa, D_f = 1e-14 s, cavitation off, linear solver superlu") in out
    prov = json.loads(path.read_text())["provenance"]
    assert check_record(prov) == []
    p = prov["parameters"]
    assert (p["kappa_f"], p["D_f"], p["cavitation"], p["n_r"]) == (1e9, 1e-14, False, 6)
    assert prov["mesh"]["n_r"] == 6 and prov["mesh"]["n_z"] == 24
    assert prov["mesh"]["step_s"] == [0.5, 0.6] and prov["mesh"]["dt_s"] == 0.1
    for solver in ("staggered", "monolithic", "accelerated"):
        assert prov["solver"][solver]["rtol"] == 1e-10, solver
        assert prov["solver"][solver]["linear_solver"] == "superlu"
    assert prov["solver"]["staggered"]["max_passes"] == 50
    assert prov["solver"]["variants"]["staggered[current]"] == {"solver": "staggered",
                                                                "frozen": "current"}


@pytest.mark.parametrize("newton_only", [False, True])
def test_bench_mechanics_records_model_meshes_and_solvers(tmp_path, monkeypatch, capsys,
                                                          newton_only):
    from verification import bench_mechanics as bm

    names = ("superlu", "amg")
    newton = {"mesh": "cylinder_mesh(n_radial=8, n_axial=20)", "n_elements": 3840,
              "n_dofs": 13167, "nnz": 1, "repeats": 1, "threads": {},
              "median_s": {"residual": 0.1, "tangent_old": 0.4, "tangent_new": 0.2,
                           **{n: 0.5 for n in names}},
              "first_call_s": {n: 0.6 for n in names},
              "relative_residual": {n: 1e-12 for n in names},
              "iterations": {n: 1 for n in names},
              "newton_iteration_s": {n: 0.8 for n in names}}
    monkeypatch.setattr(bm, "bench_newton_iteration", lambda **kw: newton)

    def row(name, mesh, geometry, order, **kw):
        return {"mesh": name, "geometry": geometry, "order": order, "n_elements": 1,
                "n_dofs": 1, "residual_s": 0.1, "jacobian_s": 0.1, "laplacian_s": 0.1,
                "assembly_ratio": 2.0, "solves": {}, "newton_iteration_s": 0.3}
    monkeypatch.setattr(bm, "bench_mesh", row)
    path = tmp_path / "m.json"
    assert bm.main(str(path), repeats=1, newton_only=newton_only, load_steps=False) == 0
    out = capsys.readouterr().out
    assert "residual                                    0.100 s" in out
    prov = json.loads(path.read_text())["provenance"]
    assert check_record(prov) == []
    assert prov["parameters"]["kappa_f"] == 1e9 and prov["parameters"]["N"] == 7e21
    assert prov["model"]["fluid"] == "upper" and prov["model"]["formulation"] == "fbar"
    assert prov["mesh"]["table"]["cylinder_levels"] == [0, 1, 2]
    assert "3840" in prov["mesh"]["newton_iteration"]
    s = prov["solver"]
    assert s["amg"]["rtol"] == 1e-10 and s["load_steps"]["rtol"] == 1e-10
    assert s["load_steps"]["eq_rtol"] == 1e-10 and s["load_steps"]["n_steps"] == 2
    assert s["linear_solvers"]["superlu-original"] == {"solver": "superlu",
                                                        "eliminate": False}
    assert np.isclose(prov["geometry"]["length"], 12e-3)


def test_bench_scenes_reports_a_scene_that_fails_and_goes_on(tmp_path, monkeypatch, capsys):
    """A scene whose reading does not reach t_end (the LB-c swelling readings, R93) is
    reported as failed with its message and the benchmark times the others."""
    from verification import bench_scenes as bs
    from verification.paper_scenes import runner

    _stub_scene_runs(monkeypatch, runner, steps=[{"iterations": 2, "cuts": 0}] * 3,
                     failing={"swelling-lbc": "scene swelling-lbc: step 7 failed; the "
                                              "last state ..."})
    path = tmp_path / "s.json"
    assert bs.main(["--scenes", "swelling-lbc", "constriction-upper", "--repeat", "1",
                    "--json", str(path)]) == 0
    out = capsys.readouterr().out
    assert "swelling-lbc                   failed: scene swelling-lbc: step 7 failed" in out
    rec = json.loads(path.read_text())
    assert [r["scene"] for r in rec["scenes"]] == ["constriction-upper"]
    assert rec["failed"] == [{"scene": "swelling-lbc",
                              "error": "scene swelling-lbc: step 7 failed"}]
