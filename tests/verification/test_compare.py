"""``growthref compare``: FiPy's solution of the 1D cross-check agrees with the exact one,
the same output perturbed by 1 % does not (and the report says where), a first-order
scheme is measured as first order, and bad input exits 2 naming the culprit."""

from __future__ import annotations

import csv
import json

import meshio
import numpy as np
import pytest

from reference.cli import main
from verification import compare as cmp
from verification import fipy_crosscheck as fc

STEADY = "crosscheck:steady-layer-source"


def _csv(path, cols: dict):
    with open(path, "w", newline="") as fh:
        w = csv.writer(fh)
        w.writerow(list(cols))
        w.writerows(zip(*cols.values()))
    return str(path)


@pytest.fixture(scope="module")
def fipy_runs(tmp_path_factory):
    d = tmp_path_factory.mktemp("fipy")
    out = {}
    for scheme, levels in (("exponential", (243,)), ("upwind", (243, 729, 2187))):
        for n in levels:
            x, u = fc.fipy_steady(n, scheme)
            out[(scheme, n)] = _csv(d / f"{scheme}_{n}.csv", {"x": x, "u": u})
    x, u = fc.fipy_steady(243, "exponential")
    bump = (x > 0.4) & (x < 0.6)
    out["perturbed"] = _csv(d / "perturbed.csv", {"x": x, "u": np.where(bump, 1.01 * u, u)})
    return out


# FiPy's exponential scheme at 243 cells is 1.7e-4 off the exact solution (a source term
# makes the scheme inexact: without one it is exact at the cell centres of a steady 1D
# constant-coefficient problem); 1e-3 is the tolerance a user would state for
# "agrees at this resolution", 6x that error and 1/5 of the 1 % perturbation's 5e-3
TOL = 1e-3


def test_fipy_output_agrees_and_a_one_percent_change_is_seen(fipy_runs, tmp_path, capsys):
    js = tmp_path / "r.json"
    assert main(["compare", fipy_runs[("exponential", 243)], "--against", STEADY,
                 "--tol", str(TOL), "--json", str(js)]) == 0
    r = json.loads(js.read_text())
    assert r["agrees"] and r["fields"]["u"]["max"] < TOL
    assert set(r["fields"]["u"]) >= {"L2", "max", "where_max", "tolerance"}
    assert main(["compare", fipy_runs["perturbed"], "--against", STEADY, "--tol", str(TOL),
                 "--json", str(js)]) == 1
    r = json.loads(js.read_text())
    assert not r["agrees"]
    assert 0.4 < r["fields"]["u"]["where_max"][0] < 0.6          # where it was changed
    assert r["fields"]["u"]["max"] == pytest.approx(0.01 * 0.5, rel=0.05)


def test_a_first_order_scheme_is_measured_first_order(fipy_runs):
    snaps = [s for n in (243, 729, 2187) for s in cmp.read_result(fipy_runs[("upwind", n)])]
    r = cmp.compare(snaps, cmp.reference(STEADY), {}, tol=1.0)
    order = r["observed_order"]["u"]
    # FiPy's upwind scheme is first order; with the Pe = 50 boundary layer the finest pair
    # gives 0.97, the fit over three levels 0.94 (pre-asymptotic at 243)
    assert abs(order["finest_pair"] - 1.0) < 0.1 and abs(order["fit"] - 1.0) < 0.15
    # control: the exponential scheme's three levels are not first order
    ex = [cmp.Snapshot("e", x[:, None], None, {"u": u}) for x, u in
          (fc.fipy_steady(n, "exponential") for n in (27, 81, 243))]
    assert cmp.compare(ex, cmp.reference(STEADY), {}, 1.0)["observed_order"]["u"]["fit"] > 1.5


def test_a_manufactured_study_on_a_mesh_with_l2_and_h1(tmp_path):
    """Nodal data on a VTU mesh against a study's exact field: exact data agrees to
    round-off, a perturbation is measured in L2 and H1 as well."""
    import skfem

    ref = cmp.reference("solute-axi-p1-diffusive")
    (lo_r, hi_r), (lo_z, hi_z) = ref.bounds[:2]
    m = skfem.MeshQuad.init_tensor(np.linspace(lo_r, hi_r, 9), np.linspace(lo_z, hi_z, 9))
    f, unit = ref.quantities["rho_s"]
    t = 0.5 if ref.time_dependent else None
    exact = f(m.p, t)
    for name, values, agrees in (("exact", exact, True), ("bumped", exact + 1e-3 * m.p[0] * m.p[1], False)):
        path = tmp_path / f"{name}.vtu"
        meshio.write(path, meshio.Mesh(np.vstack([m.p, np.zeros(m.p.shape[1])]).T,
                                       [("quad", m.t.T)], point_data={"c": values}))
        snaps = cmp.read_result(str(path), time=t)
        r = cmp.compare(snaps, ref, cmp.parse_field_map([f"c=rho_s:{unit}"]), tol=1e-10)
        assert r["agrees"] is agrees
        v = r["fields"]["c"]
        assert "H1_semi" in v and v["L2_kind"].startswith("finite-element")
        if not agrees:
            assert v["L2"] > 1e-5 and v["H1_semi"] > 1e-4


@pytest.mark.parametrize("argv,names", [
    (["--field", "u=u:m"], ["unit", "'1'"]),
    (["--field", "w=u"], ["no field 'w'"]),
    (["--field", "u=q"], ["no quantity 'q'"]),
])
def test_bad_input_exits_2_naming_it(fipy_runs, capsys, argv, names):
    assert main(["compare", fipy_runs[("exponential", 243)], "--against", STEADY, *argv]) == 2
    err = capsys.readouterr().err
    for n in names:
        assert n in err


def test_points_outside_the_domain_and_unknown_targets_exit_2(tmp_path, capsys):
    p = _csv(tmp_path / "out.csv", {"x": np.array([0.5, 1.5]), "u": np.array([0.0, 0.0])})
    assert main(["compare", p, "--against", STEADY]) == 2
    assert "outside our domain" in capsys.readouterr().err
    assert main(["compare", p, "--against", "no-such-study"]) == 2
    assert "not a manufactured study" in capsys.readouterr().err
    assert main(["compare", str(tmp_path / "missing.csv"), "--against", STEADY]) == 2


def test_a_mechanics_reference_evaluates_the_studys_body_force():
    """`compare --against mech-*` evaluates the exported body force (a program of common
    subexpressions) to the study's own complex-step b0 (1e-12 relative: both exact to
    rounding); a body force without the hoop terms differs by > 1e-3 of it."""
    from verification import compare as cmp
    from verification.mechanics_studies import manufactured

    ref = cmp.reference("mech-axi-q1-upper")
    X = np.random.default_rng(5).uniform(0.5, 1.5, (2, 40))
    X[1] -= 0.5
    b_ref = ref.quantities["body_force"][0](X, None)
    b = manufactured("axisymmetric", "upper").body_force(X)
    assert np.abs(b_ref - b).max() < 1e-12 * np.abs(b).max()
    P = manufactured("axisymmetric", "upper").first_piola(X)
    hoop = np.stack([(P[0, 0] - P[2, 2]) / X[0], P[1, 0] / X[0]])
    assert np.abs(b_ref - (b + hoop)).max() > 1e-3 * np.abs(b).max()


# ------------------------------------------------------------------ against a scene run
@pytest.fixture(scope="module")
def scene_run(tmp_path_factory):
    """The constriction scene's quick form to 0.5 s with its refinement triple."""
    out = tmp_path_factory.mktemp("scene") / "run"
    assert main(["run", "constriction-upper", "--quick", "--set", "time.t_end=0.5",
                 "--set", "time.output_times=[0.25,0.5]", "--set", "time.figure_time=0.5",
                 "--out", str(out), "--convergence", "--quiet"]) == 0
    return out


def _perturbed_copy(src, dst, field, factor, node):
    m = meshio.read(src)
    m.point_data[field] = m.point_data[field].copy()
    m.point_data[field][node] *= factor
    meshio.write(dst, m)
    return m.points[node]


def test_compare_against_our_scene_run(scene_run, tmp_path, capsys):
    """Our own fields agree with themselves at --tol 0 (the band's round-off term covers
    the interpolation at our nodes); the same file with one value of rho0^f raised by 1 %
    disagrees and the report says where; a time we did not output and a directory that is
    not a run are bad input, named."""
    assert main(["compare", str(scene_run / "fields.pvd"), "--against", f"scene:{scene_run}",
                 "--json", str(tmp_path / "same.json")]) == 0
    same = json.loads((tmp_path / "same.json").read_text())
    assert same["agrees"] and {"displacement", "rho0_f", "p"} <= set(same["fields"])
    node = 7
    where = _perturbed_copy(scene_run / "fields_0001.vtu", tmp_path / "theirs.vtu", "rho0_f",
                            1.01, node)
    assert main(["compare", str(tmp_path / "theirs.vtu"), "--time", "0.5", "--against",
                 f"scene:{scene_run}", "--field", "rho0_f=rho0_f:kg/m^3",
                 "--json", str(tmp_path / "off.json")]) == 1
    off = json.loads((tmp_path / "off.json").read_text())["fields"]["rho0_f"]
    assert off["max"] == pytest.approx(0.01 * 500.0, rel=0.02)       # 1 % of ~500 kg/m^3
    assert np.allclose(off["where_max"][:2], where[:2])
    capsys.readouterr()
    assert main(["compare", str(tmp_path / "theirs.vtu"), "--time", "0.3", "--against",
                 f"scene:{scene_run}"]) == 2
    assert "no output at t = 0.3 s (ours: 0.25, 0.5 s)" in capsys.readouterr().err
    assert main(["compare", str(tmp_path / "theirs.vtu"), "--time", "0.5", "--against",
                 f"scene:{tmp_path}"]) == 2
    assert "not a scene run directory" in capsys.readouterr().err


def test_scene_band_comes_from_the_refinement_triple(scene_run):
    """Where the triple converges (the displacement) the band is the GCI estimate of the
    run's error, larger than the x2 level's difference from it; without a triple the band
    is only the round-off term."""
    ref = cmp.reference(f"scene:{scene_run}")
    run = cmp._SceneRun(scene_run)
    fine = cmp._SceneRun(scene_run / "levels" / "x2")
    d = max(float(np.max(np.abs(fine.interpolate("displacement", run.mesh.p, t).T
                                - run.at_time(t)["displacement"]))) for t in (0.25, 0.5))
    assert ref.band["displacement"] > d > 1e-3 * ref.band["displacement"]
    bare = scene_run.parent / "bare"
    bare.mkdir()
    for f in ("summary.json", "fields.pvd", "fields_0000.vtu", "fields_0001.vtu"):
        (bare / f).write_bytes((scene_run / f).read_bytes())
    ref0 = cmp.reference(f"scene:{bare}")
    assert ref0.band["displacement"] < 1e-12 and "no refinement triple" in ref0.note
