"""Scene S1 ``bolus`` (section ``enzyme_kinetics_eg``), quick form: what the run writes, the
collagen of figure ``eg3conc`` against the pointwise Michaelis-Menten ODE, the mass balance,
the diffusion-dominated transport, and a negative control (k_max 10 % too large).

Tolerances on the quick mesh (h = 25 um at the bulb, dt = 0.01 s, five BE steps), from the
run's own error budget:

- background (rho^s_0 = 0.05, on the axis at H/2): against the BE twin of the ODE at the
  scene's dt, 1e-3 (measured 6.5e-5: the pointwise det F of Q1 F-bar, +-7e-4 about the
  element mean, in the solute's storage J rho^s); against the exact ODE, 3 % (the BE time
  error alone is -1.50 % at dt = 0.01 s);
- bulb centre (rho^s_0 = 1, the cusp of the initial cone): against the exact ODE, 3 %
  (measured -0.95 %: diffusion over sqrt(D t) = 7 um lowers the cusp, BE adds -0.07 %);
- against the spherical reference with diffusion (what the FE converges to): centre and
  rho^s_0 = 0.5 within 1 %, the kink d = a within 5 % (measured +0.48 %, +0.46 %, -2.3 %;
  on h = 12.5, 10, 5 um: centre +0.17, +0.12, +0.04 %, kink -1.4, -0.9, -0.15 %).

A rate 10 % too large moves all of them by about +8 %, outside every tolerance.
"""

from __future__ import annotations

import json

import meshio
import numpy as np
import pytest
from scipy.integrate import solve_ivp

from verification.paper_scenes import SceneFileError, load_scene, parse_override, run_scene
from verification.paper_scenes.bolus import mesh_coordinates, solute_ode, solute_ode_be

TABLE = {"rho_cell": 0.2, "k_max": 5.0, "rho_s_m": 0.2}     # Table parameters
T_REPORT, DT = 0.05, 0.01                                     # figure eg3conc; the file's dt
TOL_EXACT, TOL_BE = 0.03, 1e-3


def _run(tmp_path_factory, name, **overrides):
    out = tmp_path_factory.mktemp(name)
    scene = load_scene("bolus", quick=True,
                       overrides=dict(parse_override(f"{k}={v}") for k, v in overrides.items()))
    return out, run_scene(scene, out, progress=False)


@pytest.fixture(scope="module")
def quick_run(tmp_path_factory):
    return _run(tmp_path_factory, "bolus")


def oracle_failures(headline: dict) -> list[str]:
    """The oracle comparison with the Table's rate (not the scene's): the nodal collagen
    increase at the bulb centre and in the background against the exact ODE, and the
    background against its BE twin at dt = 0.01 s (module docstring)."""
    bad = []
    for point, tol_exact in (("centre", TOL_EXACT), ("background", TOL_EXACT)):
        o = headline["oracle"][point]
        s0 = o["rho_s0"]
        exact = s0 - float(solute_ode(s0, T_REPORT, **TABLE))
        if abs(o["fe"] / exact - 1.0) > tol_exact:
            bad.append(f"{point}: {o['fe']:.6g} vs the ODE's {exact:.6g}")
    o = headline["oracle"]["background"]
    be = o["rho_s0"] - float(solute_ode_be(o["rho_s0"], DT, 5, **TABLE))
    if abs(o["fe"] / be - 1.0) > TOL_BE:
        bad.append(f"background: {o['fe']:.6g} vs the BE ODE's {be:.6g}")
    return bad


# ------------------------------------------------------------------ the oracle itself
def test_oracle_gives_the_printed_values_and_matches_a_numerical_integration():
    """The pointwise Michaelis-Menten ODE (no transport, J = 1): +0.04152 (centre, rho^s_0 =
    1), +0.03534 (0.5), +0.009222 (background) at 0.05 s;
    the closed form (Lambert W) against an ODE integrator; the BE twin converges to it at
    first order."""
    s0 = np.array([1.0, 0.5, 0.05])
    inc = s0 - solute_ode(s0, T_REPORT, **TABLE)
    np.testing.assert_allclose(inc, [0.04152, 0.03534, 0.009222], rtol=2e-4)
    K, m = TABLE["k_max"] * TABLE["rho_cell"], TABLE["rho_s_m"]
    num = solve_ivp(lambda t, s: -K * s / (m + s), (0.0, 1.0), s0, rtol=1e-12, atol=1e-15).y[:, -1]
    np.testing.assert_allclose(solute_ode(s0, 1.0, **TABLE), num, rtol=1e-9)
    e = [np.abs(solute_ode_be(s0, 1.0 / n, n, **TABLE) - num).max() for n in (100, 200)]
    assert 1.9 < e[0] / e[1] < 2.1


def test_mesh_has_node_lines_at_the_bulb_centre_and_the_mid_plane():
    r, z = mesh_coordinates(radius=0.5e-3, height=12e-3, z_bulb=9e-3, h_bulb=25e-6,
                            extent=0.2e-3, growth=1.6, h_max=1.5e-3)
    for c in (r, z):
        assert np.all(np.diff(c) > 0)
    assert r[0] == 0.0 and r[-1] == 0.5e-3 and z[0] == 0.0 and z[-1] == 12e-3
    assert np.min(np.abs(z - 9e-3)) < 1e-15 and np.min(np.abs(z - 6e-3)) < 1e-15
    box = (z > 9e-3 - 0.2e-3 - 1e-12) & (z < 9e-3 + 0.2e-3 + 1e-12)
    np.testing.assert_allclose(np.diff(z[box]), 25e-6, rtol=1e-9)
    r2, z2 = mesh_coordinates(radius=0.5e-3, height=12e-3, z_bulb=3e-3, h_bulb=25e-6,
                              extent=0.2e-3, growth=1.6, h_max=1.5e-3)     # mirrored
    np.testing.assert_allclose(z2, 12e-3 - z[::-1], atol=1e-15)
    np.testing.assert_array_equal(r2, r)


@pytest.mark.parametrize("key,value,names", [
    ("geometry.bulb_depth", 6.1e-3, ["mid-plane"]),
    ("mesh.refined_extent", 1e-4, ["mesh.refined_extent", "bulb"]),
    ("time.figure_time", 0.033, ["time.figure_time", "step time"]),
    ("mesh.order", 2, ["mesh.order"]),
])
def test_inconsistent_values_are_refused_before_any_computation(key, value, names):
    with pytest.raises(SceneFileError) as exc:
        load_scene("bolus", quick=True, overrides={key: value})
    for n in names:
        assert n in str(exc.value), (n, str(exc.value))


# ------------------------------------------------------------------ the quick run
def test_quick_run_writes_its_files(quick_run):
    out, _ = quick_run
    for name in ("summary.json", "history.csv", "fields.pvd", "eg3menten.png", "eg3ini.png",
                 "eg3conc.png", "checkpoint.npz"):
        assert (out / name).stat().st_size > 0, name
    s = json.loads((out / "summary.json").read_text())
    assert s["scene"]["scene"]["kind"] == "bolus"
    assert len(s["steps"]) == 5 and all(r["converged"] and r["cuts"] == 0 for r in s["steps"])
    m = meshio.read(out / s["outputs"]["vtu"][-1])
    assert {"displacement", "rho_s", "rho0_c", "collagen_increase", "rho_s_initial"} <= set(
        m.point_data)
    assert {"J", "peclet"} <= set(m.cell_data)
    ini = s["headline"]["initial_solute"]
    assert ini["min"] == 0.05 and ini["max"] == 1.0          # figure eg3ini: 0.05-1.0
    assert abs(ini["relative_difference"]) < 1e-3            # the cone on the 25 um mesh


def test_collagen_matches_the_ode_oracle(quick_run):
    _, s = quick_run
    h = s["headline"]
    assert oracle_failures(h) == []
    # figure eg3conc's range, about 500.009-500.042 kg/m^3, its maximum at the bulb centre
    assert 500.0085 < h["collagen"]["min"] < h["collagen"]["max"] < 500.042
    assert h["collagen"]["where_max_m"] == h["oracle"]["centre"]["where_m"]
    # "nominal growth": det F^gc - 1 = (rho0^c / 500) - 1 ~ 8e-5
    assert 7e-5 < h["max_det_Fgc_minus_1"] < 9e-5


def test_collagen_matches_the_reference_with_diffusion(quick_run):
    """The ODE misses the transport: at the kink d = a the background's collagen is fed by
    the bulb (+21 % over the ODE on this mesh, +24 % converged), at the cusp it is lowered
    (-1.3 % converged); the spherical reference has both."""
    _, s = quick_run
    o = s["headline"]["oracle"]
    for point, tol in (("centre", 0.01), ("rho_s0_0.5", 0.01), ("kink", 0.05)):
        assert abs(o[point]["rel_diff_reference_1d"]) < tol, (point, o[point])
    assert o["kink"]["rel_diff_ode"] > 0.15


def test_mass_is_conserved(quick_run):
    """Collagen produced + solute = initial solute: Pi^c = -Pi^s at the same quadrature
    points, the test functions sum to one, no flux through the faces; what remains is the
    Newton tolerance (1e-10 of the step's first residual; measured 2e-12)."""
    _, s = quick_run
    m = s["headline"]["mass"]
    assert m["collagen_produced"] > 0.1 * m["initial_solute"]
    assert abs(m["relative_error"]) < 1e-10


def test_the_solute_is_diffusion_dominated(quick_run):
    """Section enzyme_kinetics_eg: "the transport of the solute is diffusion dominated ...
    no observable advection": cell Peclet (measured 7e-6) and the solute centroid's axial
    displacement against sqrt(D t) (measured 1e-6) far below one; why Galerkin suffices."""
    _, s = quick_run
    h = s["headline"]
    assert h["peclet"]["max"] < 1e-3 and h["peclet"]["advective_to_diffusive_bulb"] < 1e-3
    assert abs(h["solute_centroid"]["ratio"]) < 1e-3


def test_a_rate_ten_percent_too_large_fails_the_oracle(tmp_path_factory):
    _, s = _run(tmp_path_factory, "bolus-kmax", **{"reaction.k_max": 5.5})
    bad = oracle_failures(s["headline"])
    assert any(b.startswith("centre") for b in bad) and any(
        b.startswith("background") for b in bad), bad
    # the spherical reference follows the scene's k_max; the Table's would fail it too
    o = s["headline"]["oracle"]["centre"]
    assert abs(o["rel_diff_reference_1d"]) < 0.01


def test_solute_bath_variant_closes_the_mass_balance_with_its_inflow(tmp_path_factory):
    """solute.boundary = 'bath' (rho^s = 0.05 on every face): the faces feed the
    background's consumption, the inflow (the reaction of the replaced rows) closes the
    balance."""
    _, s = _run(tmp_path_factory, "bolus-bath", **{
        "solute.boundary": '"bath"', "time.t_end": 0.02, "time.output_times": "[0.0, 0.02]",
        "time.figure_time": 0.02})
    m = s["headline"]["mass"]
    assert m["boundary_inflow"] > 0.0
    assert abs(m["relative_error"]) < 1e-10
