"""Register R10: (massbalcurrsol) against (stdform)/(morestdform), symbolically and by
manufactured solutions (register R10)."""

from __future__ import annotations

import sympy as sp

from mms import solute as ms
from verification import solute_studies as st


def _generic(geometry):
    X = ms.coordinates(geometry)
    f = lambda name: sp.Function(name)(*X, ms.t)
    return X, f("rho_s"), tuple(f(f"m_{i}") for i in range(len(X))), f("rho_f"), f("div_v")


def test_forms_differ_exactly_by_incompressibility_defect():
    """L_o - L_s = (rho^s / rho^f)(div m^f + rho^f div v) for arbitrary fields, in every
    geometry: the derivation of (stdform) needs exactly (incomprimpl), nothing else."""
    for geometry in ("1d", "axisymmetric", "3d"):
        _, rho, m, rho_f, div_v = _generic(geometry)
        D = sp.Symbol("D", positive=True)
        Lo = ms.original_form_operator(rho, D=D, m_f=m, rho_f=rho_f, div_v=div_v, geometry=geometry)
        Ls = ms.standard_form_operator(rho, D=D, m_f=m, rho_f=rho_f, geometry=geometry)
        defect = ms.incompressibility_defect(m_f=m, rho_f=rho_f, div_v=div_v, geometry=geometry)
        assert sp.simplify(Lo - Ls - rho / rho_f * defect) == 0


def test_forms_identity_negative_control():
    """The same check rejects a wrong defect (div m^f - rho^f div v, flipped sign)."""
    _, rho, m, rho_f, div_v = _generic("1d")
    Lo = ms.original_form_operator(rho, D=1, m_f=m, rho_f=rho_f, div_v=div_v, geometry="1d")
    Ls = ms.standard_form_operator(rho, D=1, m_f=m, rho_f=rho_f, geometry="1d")
    wrong = ms.div(m, "1d") - rho_f * div_v
    assert sp.simplify(Lo - Ls - rho / rho_f * wrong) != 0


def test_printed_weak_form_advection_is_both_morestdform_terms():
    """(stabilizedmassbal) carries m^f . grad(rho^s/rho^f) = the advection term plus the
    extra rho^s-dependent source of (morestdform)."""
    for geometry in ("1d", "axisymmetric", "3d"):
        _, rho, m, rho_f, _ = _generic(geometry)
        weak = ms.printed_weak_advection(rho, m_f=m, rho_f=rho_f, geometry=geometry)
        g, gf = ms.grad(rho, geometry), ms.grad(rho_f, geometry)
        two_terms = (sum(mi * gi for mi, gi in zip(m, g)) / rho_f
                     - rho * sum(mi * gi for mi, gi in zip(m, gf)) / rho_f**2)
        assert sp.simplify(weak - two_terms) == 0
        # negative control: the advection term alone is not the printed weak term
        assert sp.simplify(weak - sum(mi * gi for mi, gi in zip(m, g)) / rho_f) != 0


def test_forms_disagree_when_incompressibility_fails():
    """Fluid source pi^f = div m^f = 1 (steady rho^f): the original form converges at
    order 2 (P1, L2); the standard form converges to the solution of another problem."""
    c = st.forms_comparison(holds=False)
    # 0.2: as the spatial studies (pre-asymptotic drift of the fit)
    assert abs(c["original"]["L2_order"] - 2.0) < 0.2
    assert c["standard"]["L2_order"] < 0.2            # no convergence
    assert c["standard"]["L2"][-1] > 100 * c["original"]["L2"][-1]
    d = c["difference_L2"]
    # the difference tends to a non-zero limit: it changes by < 1 % over the last level
    assert d[-1] > 1e-2 and abs(d[-1] - d[-2]) < 1e-2 * d[-1]


def test_forms_agree_when_incompressibility_holds():
    """div v = -div m^f / rho^f: the defect vanishes pointwise, both forms converge at order
    2 and their discrete solutions coincide to round-off."""
    c = st.forms_comparison(holds=True)
    for form in ("original", "standard"):
        assert abs(c[form]["L2_order"] - 2.0) < 0.2
    assert max(c["difference_L2"]) < 1e-12


def test_forms_disagree_for_non_steady_fluid():
    """No fluid source but d rho^f/dt != 0: the exact solution is quadratic in x and linear
    in t, so P2 + BDF2 reproduce it to round-off in the original form; the standard form
    misses by O(1e-2)."""
    r = st.transient_forms_comparison()
    assert r["original"] < 1e-10
    assert r["standard"] > 1e-3
