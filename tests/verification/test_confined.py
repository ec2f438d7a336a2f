"""Confined compression: the coupled upper bound against linear biphasic theory.

What is held (``verification.confined`` and ``verification.confined_oracles`` docstrings
have the reasons):

- the BE-in-time oracle is right: it equals the exact BE creep modes to 1e-10 of the
  settlement, and tends to the series at order 1 in dt (creep and relaxation);
- the drained face is the bath: the cumulative outflow (the bath's reaction) equals the
  fluid mass lost to round-off, and the pointwise flux at the face does not (it misses by
  its discretisation error: the control that the check can tell);
- space (Q2, kappa^f = 1 GPa): the odd part of the load pair (extrapolated in the load)
  against the oracle falls with n_z = 2, 4, 8 at order 4 +- 0.5 (finest pair above 10x
  the model floor), under the caps 10 x the interpolant's mean fluid-stress error plus the
  model floor;
- time: against the series, n_t = 10, 20, 40, order 1 +- 0.2, under the caps |BE - series|
  + the space cap;
- negative controls: D^f x 1.1 in the finite elements only makes the space comparison fail
  by more than 10x the cap, as does H_A x 1.1 in the oracle only (creep and relaxation);
- the CLI writes DIR/summary.json (with the required keys and units), history.csv and the
  PNG; --out on a scene without it exits 2;
- slow: the full studies, and Q1's locking as kappa^f -> inf.
"""

from __future__ import annotations

import csv
import json
from dataclasses import replace

import numpy as np
import pytest
import skfem

from reference.cli import main
from reference.coupling.march import march
from verification import confined as cf
from verification import confined_oracles as co


def test_backward_euler_oracle_equals_the_exact_creep_modes():
    col = co.Column()
    times = co.time_grid(col, "creep", 20)
    u_fd, s_fd = co.backward_euler_oracle(col, times, "creep")
    u_modes = co.creep_backward_euler_modes(col, times)
    assert np.max(np.abs(u_fd - u_modes)) / co.scale_of(col, "creep") < 1e-10
    assert np.allclose(s_fd[1:], col.load, rtol=1e-12)     # creep: the stress is the load


@pytest.mark.parametrize("test", ["creep", "relaxation"])
def test_backward_euler_oracle_tends_to_the_series_at_order_one(test):
    col = co.Column()
    errs = []
    for n in (50, 100, 200):
        t = co.time_grid(col, test, n)
        u, s = co.backward_euler_oracle(col, t, test, n_cells=500)
        errs.append(co.history_error(col, test, t, u if test == "creep" else s,
                                     co.series(col, test, t)))
    orders = np.log2(np.asarray(errs[:-1]) / np.asarray(errs[1:]))
    # measured 0.98, 0.99 (creep) and 1.02, 0.98 (relaxation); BE is first order
    assert np.all(np.abs(orders - 1.0) < 0.1), (errs, orders)


def _face_flux(pb, col, x) -> float:
    """int_top D^f J dp/dZ R dR (kg/s per radian): the pointwise flux M^f . N at the face."""
    H = col.height
    fb = skfem.FacetBasis(pb.mesh, pb.asm.basis.elem, facets=pb.mesh.facets_satisfying(
        lambda X: np.abs(X[1] - H) < 1e-9 * H, boundaries_only=True))
    u = pb.layout.split(x)["u"]

    @skfem.Functional
    def flux(w):
        ur, uz, R = w.ur, w.uz, w.x[0]
        J = ((1 + ur.grad[0]) * (1 + uz.grad[1]) - ur.grad[1] * uz.grad[0]) * (1 + ur / R)
        return pb.D_f * J * w.p.grad[1] * R

    return flux.assemble(fb, p=fb.interpolate(pb.layout.split(x)["p"]),
                         ur=fb.interpolate(u[0::2]), uz=fb.interpolate(u[1::2]))


@pytest.mark.parametrize("test", ["creep", "relaxation"])
def test_the_bath_drains_and_its_outflow_is_the_mass_lost(test):
    """Cumulative bath outflow = fluid mass lost: measured 3.6e-12 (creep) and 3.0e-12
    (relaxation) of the loss, the round-off eps m_0 / (m_0 - m) ~ 2.2e-12 of a loss of 1e-4
    of the mass. Control: the outflow from the pointwise face flux D^f J dp/dZ misses it by
    1.7e-2 (its discretisation error at n_z = 4)."""
    col = co.Column(n_z=4)
    times = co.time_grid(col, test, 20)
    hist = cf.confined_march(col, times, test=test)
    lost = hist.fluid_mass[0] - hist.fluid_mass
    assert np.all(np.diff(lost) > 0), "the column drains at every step"
    # the volume lost is the fluid expelled, up to the fluid's compression: per unit area
    # lost / rho = -u_top + int p / kappa^f dz, |int p dz| <= h max |s| (measured: 0.93 of
    # the bound in creep, 0.55 in relaxation; at the end 2.5e-7 of the loss in creep)
    squeezed = col.rho * hist.area * col.height * np.max(np.abs(hist.top_stress)) / col.kappa_f
    assert np.max(np.abs(lost + col.rho * hist.top_displacement * hist.area)) <= squeezed
    assert hist.mass_balance_error <= cf.MASS_RTOL
    pb = cf.column_problem(col, test=test)
    run = march(pb, pb.initial_state(rho0_f=col.rho), times, **cf.SOLVER)
    assert np.allclose([pb.total_fluid_mass(x) for x in run.states], hist.fluid_mass,
                       rtol=0, atol=1e-12 * lost[-1])       # the same run
    q_face = np.array([0.0] + [_face_flux(pb, col, x) for x in run.states[1:]])
    cum_face = np.concatenate([[0.0], np.cumsum(np.diff(times) * q_face[1:])])
    assert np.max(np.abs(cum_face - lost)) / lost[-1] > 1e-3


@pytest.fixture(scope="module")
def space():
    return {test: cf.space_study(test) for test in ("creep", "relaxation")}


@pytest.fixture(scope="module")
def time_refinement():
    return {test: cf.time_study(test) for test in ("creep", "relaxation")}


def _check_study(st, kind: str) -> None:
    print(st.table())
    assert st.passed["monotone"], st.errors
    assert st.passed["caps"], (st.errors, st.caps)
    assert abs(st.asymptotic_order - cf.EXPECTED_ORDER[("Q2", kind)]) <= cf.ORDER_TOL[kind], \
        st.orders


@pytest.mark.parametrize("test", ["creep", "relaxation"])
def test_space_refinement_order_and_caps(space, test):
    _check_study(space[test], "space")


@pytest.mark.parametrize("test", ["creep", "relaxation"])
def test_time_refinement_order_and_caps(time_refinement, test):
    _check_study(time_refinement[test], "time")


@pytest.mark.parametrize("test", ["creep", "relaxation"])
def test_negative_controls_fail_the_space_comparison(test):
    """D^f x 1.1 in the FE run only, and H_A x 1.1 in the oracle only: the odd part leaves
    the BE oracle by far more than the space cap (measured: creep 2.7e-2 and 8.7e-2 against
    the cap 2.0e-3, the correct pair 1.4e-5; relaxation 9.5e-2 and 2.7e-1 against 3.6e-3,
    the correct pair 5.3e-5)."""
    col = co.Column(n_z=4)
    times = co.time_grid(col, test, 20)
    cap = co.space_cap(col, test, times)
    oracle = co.oracle_value(col, times, test)
    right = cf.linear_response(col, times, test).odd
    wrong_mobility = cf.linear_response(replace(col, D_f_factor=1.1), times, test).odd
    wrong_modulus = co.stiffer_oracle(col, times, test)
    assert co.history_error(col, test, times, right, oracle) <= cap
    assert co.history_error(col, test, times, wrong_mobility, oracle) > 10 * cap
    assert co.history_error(col, test, times, right, wrong_modulus) > 10 * cap


def test_cli_writes_the_summary_history_and_plot(tmp_path, capsys):
    out = tmp_path / "run"
    assert main(["run", "confined-compression", "--quick", "--out", str(out)]) == 0
    summary = json.loads((out / "summary.json").read_text())
    from verification.schemas import validate

    validate(summary)                    # growthref.confined/1 (docs/schemas.md)
    par = summary["parameters"]
    col = co.Column()
    for key in ("load", "height", "permeability", "aggregate_modulus", "D_f", "kappa_f", "mesh",
                "dt_schedule", "solver"):
        assert key in par, key
    assert par["load"] == pytest.approx(co.AGGREGATE_MODULUS * co.STRAIN, rel=1e-12)
    assert par["load_unit"].startswith("Pa") and par["height_unit"] == "m"
    assert par["permeability"] == pytest.approx(col.D_f / col.rho, rel=1e-12)
    assert par["permeability_unit"].startswith("m^4/(N s)")
    assert par["aggregate_modulus"] == pytest.approx(22284.98, rel=1e-6)
    assert par["height"] ** 2 / (par["aggregate_modulus"] * par["permeability"]) == \
        pytest.approx(co.TAU, rel=1e-12)
    h = summary["history"]
    assert len(h["t"]) == len(h["top_displacement"]) == cf.SCENE["quick"]["n_t"] + 1
    u = np.asarray(h["top_displacement"])
    assert u[0] == 0.0 and np.all(u[1:] < 0.0), "compression is negative (upward positive)"
    assert "positive upward" in summary["sign_convention"]
    assert abs(u[-1] / (par["load"] * par["height"] / par["aggregate_modulus"]) + 1) < 0.02
    assert np.all(np.asarray(h["outflow"][1:]) > 0.0), "outward positive, the column drains"
    assert np.allclose(h["cumulative_outflow"], h["fluid_mass_lost"], rtol=0,
                       atol=cf.MASS_RTOL * h["fluid_mass_lost"][-1])
    rel = summary["relaxation"]["history"]
    assert len(rel["t"]) == len(rel["top_stress"]) and max(rel["top_stress"]) > par["load"]
    assert summary["passed"] and all(summary["checks"].values())
    assert summary["provenance"]["package"] == "growthref"
    with open(out / "history.csv", newline="") as fh:
        rows = list(csv.DictReader(fh))
    assert {r["test"] for r in rows} == {"creep", "relaxation"}
    for key in ("top_displacement_m", "top_stress_Pa", "outflow_kg_m2_s"):
        assert key in rows[0], key
    assert (out / "confined_compression.png").stat().st_size > 10_000


def test_cli_out_on_a_scene_without_it_is_a_clear_error(tmp_path, capsys):
    assert main(["run", "uniaxial", "--out", str(tmp_path)]) == 2
    assert "does not take --out" in capsys.readouterr().err
    assert not any(tmp_path.iterdir())


@pytest.mark.slow
@pytest.mark.parametrize("test", ["creep", "relaxation"])
def test_full_refinement(test):
    for st in (cf.space_study(test, cf.SPACE_LEVELS["full"]),
               cf.time_study(test, cf.TIME_LEVELS["full"])):
        print(st.table())
        assert all(st.passed.values()), (st.errors, st.caps, st.orders)


@pytest.mark.slow
def test_q1_locks_as_the_fluid_becomes_incompressible():
    """Q1 equal order (``verification.confined`` docstring; measured, creep, n_z = 8 ... 128):
    at kappa^f = 1e4 Pa order 2 (2.03, 2.01, 2.00, 2.00) under the caps; at 1e9 Pa locked,
    8.4e-2 ... 5.8e-2 (the error falls by 0.68 over a 16x refinement, 10^3 x the cap at
    n_z = 128); at every n_z the error grows with kappa^f (the locking term ~ kappa^f / H_A)."""
    studies = cf.q1_locking_study()
    for k, st in studies.items():
        print(f"kappa_f = {k:g} Pa\n{st.table()}")
    soft, stiff = studies[min(studies)], studies[max(studies)]
    assert all(soft.passed.values()), (soft.errors, soft.caps, soft.orders)
    assert stiff.errors[-1] / stiff.errors[0] > 0.5, stiff.errors
    assert stiff.errors[-1] > 100 * stiff.caps[-1], (stiff.errors, stiff.caps)
    errors = np.array([studies[k].errors for k in sorted(studies)])     # (kappa, n_z)
    assert np.all(np.diff(errors, axis=0) > 0), errors
