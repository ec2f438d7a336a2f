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


# ------------------------------------------------------------------ an ODE in t (no coordinates)
ODE = "collagen-time-be"          # d rho0_c/dt = Pi^c(t) at three batch points, t in [0, 20] s


def _collagen_case():
    from verification import fluid_studies as fs

    return fs.collagen_time_case("first_order")


def _collagen_exact(times):
    """The study's own exact rho0_c (its exact_gain: sympy's integral, not the export)."""
    case = _collagen_case()
    return case.rho0_c_ini + np.outer([case.exact_gain(t) for t in times], case.amplitudes)


def _components(name: str, values) -> dict:
    """One CSV column per component, NAME[k]."""
    return {f"{name}[{k}]": values[:, k] for k in range(values.shape[1])}


def test_an_ode_study_takes_a_csv_of_t_and_fields(tmp_path, capsys):
    """collagen-time-be has no coordinates: a CSV of t and the field columns (one per
    component, rho0_c[k]). The study's exact rho0_c at 41 times agrees to round-off (--tol
    1e-9 kg/m^3 on ~500); the reference's own values agree at --tol 0; the source agrees
    through --field with its unit; rho0_c[1] 1 % high at t = 10 s disagrees, the report
    naming t = 10 (the other components still agree)."""
    t = np.linspace(0.0, 20.0, 41)
    c = _collagen_exact(t)
    js = tmp_path / "r.json"
    p = _csv(tmp_path / "ours.csv", {"t": t, **_components("rho0_c", c)})
    assert main(["compare", p, "--against", ODE, "--tol", "1e-9", "--json", str(js)]) == 0
    r = json.loads(js.read_text())
    assert r["agrees"] and set(r["fields"]) == {"rho0_c[0]", "rho0_c[1]", "rho0_c[2]"}
    assert max(v["max"] for v in r["fields"].values()) < 1e-12 * c.max()
    assert r["results"][0]["t_range"] == [0.0, 20.0] and r["results"][0]["t"] is None
    ref = cmp.reference(ODE)
    assert ref.dim == 0 and ref.time_interval == (0.0, 20.0) and ref.time_dependent
    own = ref.quantities["rho0_c"][0](np.zeros((0, t.size)), t).T      # (41, 3)
    p0 = _csv(tmp_path / "own.csv", {"t": t, **_components("rho0_c", own)})
    assert main(["compare", p0, "--against", ODE]) == 0                   # --tol 0
    import sympy as sp

    case = _collagen_case()
    Pi = sp.lambdify(case.t, case.Pi)(t) * case.amplitudes[2]
    ps = _csv(tmp_path / "source.csv", {"t": t, "Pi": Pi})
    assert main(["compare", ps, "--against", ODE, "--field", "Pi=source[2]:kg/m^3/s",
                 "--tol", "1e-12"]) == 0
    bad = c.copy()
    bad[20, 1] *= 1.01                                                   # t = 10 s
    pb = _csv(tmp_path / "bad.csv", {"t": t, **_components("rho0_c", bad)})
    capsys.readouterr()
    assert main(["compare", pb, "--against", ODE, "--tol", "1e-9", "--json", str(js),
                 "--plot", str(tmp_path / "diff.png")]) == 1                # plotted along t
    out = capsys.readouterr().out
    assert (tmp_path / "diff.png").stat().st_size > 0
    r = json.loads(js.read_text())
    off = r["fields"]["rho0_c[1]"]
    assert not off["agrees"] and off["where_max"] == [10.0]
    assert off["max"] == pytest.approx(0.01 * c[20, 1], rel=1e-9)
    assert r["fields"]["rho0_c[0]"]["agrees"] and r["fields"]["rho0_c[2]"]["agrees"]
    assert f"bad.csv rho0_c[1] (ours rho0_c[1]): max {off['max']:.3e} at t = 10, " in out


def test_an_ode_solver_is_measured_first_order(tmp_path):
    """Backward Euler solutions of the collagen ODE at dt = 1, 0.5, 0.25 s (the other
    code's, here ours: integrate_collagen), one CSV each: the observed order in the time
    step (h = time range / rows) is 1."""
    import sympy as sp

    from reference.transport.collagen import integrate_collagen

    case = _collagen_case()
    Pi = sp.lambdify(case.t, case.Pi)
    snaps = []
    for dt in (1.0, 0.5, 0.25):
        t = np.linspace(0.0, 20.0, round(20.0 / dt) + 1)
        c = np.array(integrate_collagen(np.full(3, case.rho0_c_ini),
                                        lambda s: case.amplitudes * Pi(s), t, scheme="be"))
        p = _csv(tmp_path / f"be_{dt}.csv", {"t": t, **_components("rho0_c", c)})
        snaps += cmp.read_result(p)
    r = cmp.compare(snaps, cmp.reference(ODE), {}, tol=1.0)
    for k in range(3):
        order = r["observed_order"][f"rho0_c[{k}]"]
        assert abs(order["fit"] - 1.0) < 0.1 and abs(order["finest_pair"] - 1.0) < 0.1, order


@pytest.mark.parametrize("columns,argv,names", [
    # coordinates for an ODE: the problem named
    ({"x": [0.0, 0.0], "t": [0.0, 1.0], "rho0_c[0]": [500.0, 500.0]}, [],
     ["collagen-time-be is an ODE in t with no coordinates", "t in [0, 20] s",
      "a column t and the field columns only"]),
    ({"x": [0.0], "t": [1.0], "rho0_c[0]": [500.0]}, [],
     ["collagen-time-be is an ODE in t", "1 coordinate(s) (x)"]),
    ({"t": [0.0, 25.0], "rho0_c[0]": [500.0, 500.0]}, [],
     ["row 1 at t = 25 s is outside the time interval of collagen-time-be"]),
    ({"t": [0.0, 1.0], "rho0_c": [500.0, 500.0]}, [], ["name it rho0_c[k]"]),
    ({"t": [0.0, 1.0], "c": [500.0, 500.0]}, ["--field", "c=rho0_c[3]"],
     ["our rho0_c has 3 component(s)"]),
])
def test_bad_ode_input_exits_2_naming_it(tmp_path, capsys, columns, argv, names):
    p = _csv(tmp_path / "in.csv", {k: np.asarray(v) for k, v in columns.items()})
    assert main(["compare", p, "--against", ODE, *argv]) == 2
    err = capsys.readouterr().err
    for n in names:
        assert n in err, err


def test_a_csv_of_t_and_fields_against_a_study_with_coordinates_exits_2(tmp_path, capsys):
    """Columns t and fields alone are for an ODE: against a study with coordinates the
    former message (a header row starting with x), naming the study; a CSV with x and
    several times is still refused as before."""
    p = _csv(tmp_path / "t.csv", {"t": np.array([0.0, 0.5]), "rho_s": np.array([1.0, 1.0])})
    assert main(["compare", p, "--against", "solute-1d-p1-diffusive"]) == 2
    err = capsys.readouterr().err
    assert "expected a header row starting with column 'x'" in err
    assert "solute-1d-p1-diffusive has 1 coordinates" in err
    q = _csv(tmp_path / "xt.csv", {"x": np.array([0.2, 0.4]), "t": np.array([0.0, 0.5]),
                                   "rho_s": np.array([1.0, 1.0])})
    assert main(["compare", q, "--against", "solute-1d-p1-diffusive"]) == 2
    assert "column t holds 2 times; give one time per file" in capsys.readouterr().err
