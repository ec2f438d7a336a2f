"""Confined compression: the coupled upper bound against linear biphasic theory.

What is held (``verification.confined`` docstring has the reasons):

- the BE-in-time oracle is right: it equals the exact BE creep modes to 1e-10 of the
  settlement, and tends to the series at order 1 in dt (creep and relaxation);
- space (Q2, kappa^f = 1 GPa): the odd part of the load pair (extrapolated in the load)
  against the oracle falls with n_z = 2, 4, 8 at order 4 +- 0.5 (finest pair above 10x
  the model floor), under the caps 10 x the interpolant's mean fluid-stress error plus the
  model floor;
- time: against the series, n_t = 10, 20, 40, order 1 +- 0.2, under the caps |BE - series|
  + the space cap;
- negative control: D^f x 1.1 in the finite elements only makes the space comparison fail
  by orders of magnitude, as does H_A x 1.1 in the oracle only;
- the CLI writes DIR/summary.json (with the required keys and units), history.csv and the
  PNG; --out on a scene without it exits 2.
"""

from __future__ import annotations

import csv
import json
from dataclasses import replace

import numpy as np
import pytest

from reference.cli import main
from verification import confined as cf


def test_backward_euler_oracle_equals_the_exact_creep_modes():
    col = cf.Column()
    times = cf.time_grid(col, "creep", 20)
    u_fd, s_fd = cf.backward_euler_oracle(col, times, "creep")
    u_modes = cf.creep_backward_euler_modes(col, times)
    assert np.max(np.abs(u_fd - u_modes)) / cf.scale_of(col, "creep") < 1e-10
    assert np.allclose(s_fd[1:], col.load, rtol=1e-12)     # creep: the stress is the load


@pytest.mark.parametrize("test", ["creep", "relaxation"])
def test_backward_euler_oracle_tends_to_the_series_at_order_one(test):
    col = cf.Column()
    errs = []
    for n in (50, 100, 200):
        t = cf.time_grid(col, test, n)
        u, s = cf.backward_euler_oracle(col, t, test, n_cells=500)
        errs.append(cf.history_error(col, test, t, u if test == "creep" else s,
                                     cf.series(col, test, t)))
    orders = np.log2(np.asarray(errs[:-1]) / np.asarray(errs[1:]))
    # measured 0.98, 0.99 (creep) and 1.02, 0.98 (relaxation); BE is first order
    assert np.all(np.abs(orders - 1.0) < 0.1), (errs, orders)


@pytest.fixture(scope="module")
def space():
    return {test: cf.space_study(test) for test in ("creep", "relaxation")}


@pytest.fixture(scope="module")
def time_refinement():
    return {test: cf.time_study(test) for test in ("creep", "relaxation")}


@pytest.mark.parametrize("test", ["creep", "relaxation"])
def test_space_refinement_order_and_caps(space, test):
    st = space[test]
    print(st.table())
    assert st.passed["monotone"], st.errors
    assert st.passed["caps"], (st.errors, st.caps)
    assert abs(st.asymptotic_order - cf.EXPECTED_ORDER[(test, "space")]) <= cf.ORDER_TOL["space"], \
        st.orders


@pytest.mark.parametrize("test", ["creep", "relaxation"])
def test_time_refinement_order_and_caps(time_refinement, test):
    st = time_refinement[test]
    print(st.table())
    assert st.passed["monotone"], st.errors
    assert st.passed["caps"], (st.errors, st.caps)
    assert abs(st.asymptotic_order - cf.EXPECTED_ORDER[(test, "time")]) <= cf.ORDER_TOL["time"], \
        st.orders


def test_negative_controls_fail_the_space_comparison():
    """D^f x 1.1 in the FE run only, and H_A x 1.1 (same load) in the oracle only: the odd
    part of the creep top displacement leaves the BE oracle by far more than the space cap
    (measured 2.7e-2 and 8.7e-2 against the cap 2.0e-3; the correct pair: 1.4e-5)."""
    col = cf.Column(n_z=4)
    times = cf.time_grid(col, "creep", 20)
    cap = cf.space_cap(col, "creep", times)
    oracle = cf.backward_euler_oracle(col, times, "creep")[0]
    right = cf.linear_response(col, times).top_displacement
    wrong_mobility = cf.linear_response(replace(col, D_f_factor=1.1), times).top_displacement
    stiffer = replace(col, aggregate_modulus=1.1 * col.aggregate_modulus, strain=col.strain / 1.1)
    wrong_modulus = cf.backward_euler_oracle(stiffer, times, "creep")[0]
    assert cf.history_error(col, "creep", times, right, oracle) <= cap
    assert cf.history_error(col, "creep", times, wrong_mobility, oracle) > 3 * cap
    assert cf.history_error(col, "creep", times, right, wrong_modulus) > 3 * cap


def test_cli_writes_the_summary_history_and_plot(tmp_path, capsys):
    out = tmp_path / "run"
    assert main(["run", "confined-compression", "--quick", "--out", str(out)]) == 0
    summary = json.loads((out / "summary.json").read_text())
    par = summary["parameters"]
    col = cf.Column()
    for key in ("load", "height", "permeability", "aggregate_modulus", "D_f", "kappa_f", "mesh",
                "dt_schedule", "solver"):
        assert key in par, key
    assert par["load"] == pytest.approx(cf.AGGREGATE_MODULUS * cf.STRAIN, rel=1e-12)
    assert par["load_unit"].startswith("Pa") and par["height_unit"] == "m"
    assert par["permeability"] == pytest.approx(col.D_f / col.rho, rel=1e-12)
    assert par["permeability_unit"].startswith("m^4/(N s)")
    assert par["aggregate_modulus"] == pytest.approx(22284.98, rel=1e-6)
    assert par["height"] ** 2 / (par["aggregate_modulus"] * par["permeability"]) == \
        pytest.approx(cf.TAU, rel=1e-12)
    h = summary["history"]
    assert len(h["t"]) == len(h["top_displacement"]) == cf.SCENE["quick"]["n_t"] + 1
    u = np.asarray(h["top_displacement"])
    assert u[0] == 0.0 and np.all(u[1:] < 0.0), "compression is negative (upward positive)"
    assert "positive upward" in summary["sign_convention"]
    assert abs(u[-1] / (par["load"] * par["height"] / par["aggregate_modulus"]) + 1) < 0.02
    rel = summary["relaxation"]["history"]
    assert len(rel["t"]) == len(rel["top_stress"]) and max(rel["top_stress"]) > par["load"]
    assert summary["passed"] and all(summary["checks"].values())
    assert summary["provenance"]["package"] == "growthref"
    with open(out / "history.csv", newline="") as fh:
        rows = list(csv.DictReader(fh))
    assert {r["test"] for r in rows} == {"creep", "relaxation"}
    assert "top_displacement_m" in rows[0] and "top_stress_Pa" in rows[0]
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
