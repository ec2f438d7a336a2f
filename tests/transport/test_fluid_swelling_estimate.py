"""Register R16 figures (verification.swelling_estimate), checked where a closed form
exists, with the geometry as negative control."""

import math

import pytest

from verification import swelling_estimate as se


def test_time_scale_figures():
    ts = se.fluid_time_scale()
    # D_eff = D^f kappa^f / rho0_ini at rho = rho0_ini = 400: 1e-14 * 1e9 / 400
    assert ts["D_eff_400"] == pytest.approx(2.5e-8, rel=1e-12)
    assert 10.0 < ts["tau_R2_over_D"] < 15.0 and ts["tau_slowest_mode"] < 25.0 / 10


def test_ode_bound_is_the_surface_value_of_the_transport_solve():
    """The bath pins rho^f = 410 at r = R for t > 0, so the surface collagen equals the
    ODE bound 500 + k^f 10 T exactly (BE sums k dt (410 - 400)); the axis lags."""
    t = se.transport_estimate(n=12, T=180.0, dt_early=1.0, dt_late=20.0)
    assert t["rho_c_max"] == pytest.approx(se.ode_bound(T=180.0), rel=1e-12)
    assert t["rho_c_min"] < t["rho_c_max"] - 10.0


@pytest.mark.parametrize("geometry,closed_form", [("radial", "bessel"), ("1d", "cosh")])
def test_steady_profile_matches_the_closed_form_of_its_geometry(geometry, closed_form):
    """At T = 180 s (>> the 2.2 s slowest mode) the fluid excess over 400 at the axis /
    centre relative to the surface is the linearised steady value 1/I0(R/l) (cylinder) or
    1/cosh(R/l) (slab), l = sqrt(D_eff/k^f). Tolerance 3 %: D_eff varies by 5 % between
    400 and 410 (nonlinear), P1 on 24 elements. Negative control: each geometry is
    checked against the other's closed form, which must fail (0.809 vs 0.676)."""
    ts = se.fluid_time_scale()
    t = se.transport_estimate(n=24, T=180.0, dt_early=1.0, dt_late=20.0, geometry=geometry)
    ratio = (t["rho_f_axis_T"] - 400.0) / (t["rho_f_surface_T"] - 400.0)
    expect = {"bessel": ts["axis_over_surface_steady"],
              "cosh": ts["slab_centre_over_surface_steady"]}
    other = "cosh" if closed_form == "bessel" else "bessel"
    print(geometry, ratio, expect)
    assert ratio == pytest.approx(expect[closed_form], rel=0.03)
    assert ratio != pytest.approx(expect[other], rel=0.03)


def test_growth_arithmetic():
    a = se.growth_arithmetic()
    assert a["J_gc_585"] == pytest.approx(1.17) and a["J_gc_626"] == pytest.approx(1.252)
    assert a["linear_from_8.4pct"] == pytest.approx(math.cbrt(1.084) - 1.0)
    assert abs(a["linear_from_8.4pct"] - 0.027) < 5e-4      # 2.7 % is consistent with 8.4 %


def test_main_prints(capsys):
    assert se.main(quick=True) == 0
    out = capsys.readouterr().out
    assert "ODE bound" in out and "sharing one F" in out


def test_printed_parameters_overshoot_the_printed_collagen_range():
    """The measured discrepancy (R16): with k^f = 0.07 1/s over 1800 s the collagen
    reaches > 1400 kg/m^3 everywhere (printed: 585-626); k^f T = 12.6 s (T = 180 s) with
    D^f = 0.58e-14 s reproduces 585-626 to 2 kg/m^3 (measured 585.0-626.0 on n = 24;
    coarse quick solve here, n = 12)."""
    kw = {"n": 12, "dt_early": 1.0, "dt_late": 20.0}
    printed = se.transport_estimate(**kw)
    assert printed["rho_c_min"] > 1400.0 and printed["rho_c_max"] == pytest.approx(1760.0)
    fit = se.transport_estimate(T=180.0, D_f=0.58e-14, **kw)
    assert abs(fit["rho_c_min"] - 585.0) < 2.0 and abs(fit["rho_c_max"] - 626.0) < 1e-9
