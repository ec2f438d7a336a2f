"""Observed orders of the manufactured-solution studies (quick forms), with negative controls."""

from __future__ import annotations

import numpy as np
import pytest
import sympy as sp

from mms.mechanics import lower_bound_first_piola as lower_bound_sym
from mms.mechanics import manufactured_mechanics
from reference.mechanics.assembly import MechanicsAssembler
from reference.mechanics import TissueModel, WLCCollagen
from reference.mechanics.tissue import lower_bound_first_piola
from verification import mechanics_studies as ms
from verification.convergence import load_studies

from .standins import CavitatingFluid, NeoHookeanGrowth

ORDER_STUDIES = [f"mech-{g}-q{k}-{f}" for g in ("3d", "axi") for k in (1, 2)
                 for f in ("upper", "lower")] + ["mech-axi-q2-upper-cut"] + [
    f"mech-{g}-q2-{f}-fbar" for g in ("3d", "axi") for f in ("upper", "lower")] + [
    f"mech-axi-q{k}-upper-finite" for k in (1, 2)] + ["mech-3d-q1-paper-kappa",
                                                      "mech-axi-q1-paper-kappa-growing"]


@pytest.mark.parametrize("name", ORDER_STUDIES)
def test_order_study_quick(name):
    result = load_studies()[name].run(True)
    assert result.passed, "\n" + result.table()


def test_cavitation_is_active_in_part_of_the_domain():
    """The upper-bound studies exercise both branches of (cavitation): 30-70 % cavitated."""
    for geometry, n in (("axisymmetric", 8), ("3d", 4)):
        _, solver, sol, _ = ms.solve_mms(geometry, 1, "upper", n)
        post = solver.postprocess(sol.u)
        f = solver.fields()
        frac = np.mean(post["theta"] / (f.rho0_f / f.rho0_f_sat) > 1.0)
        assert 0.3 < frac < 0.7, (geometry, frac)


class FlippedHoop(MechanicsAssembler):
    hoop_sign = -1.0


def test_order_negative_control_flipped_hoop_term():
    r = ms.run_order_study("control", "axisymmetric", 1, "upper", True,
                           assembler_class=FlippedHoop)
    assert not r.passed, r.table()


class NoGrowth(WLCCollagen):
    """A dropped growth factor: the collagen law ignores rho0_c (control)."""

    def first_piola(self, F, *, rho0_c, rho0_c_ini, axes):
        return super().first_piola(F, rho0_c=rho0_c_ini, rho0_c_ini=rho0_c_ini, axes=axes)

    def tangent(self, F, *, rho0_c, rho0_c_ini, axes):
        return super().tangent(F, rho0_c=rho0_c_ini, rho0_c_ini=rho0_c_ini, axes=axes)


def test_order_negative_control_dropped_growth():
    r = ms.run_order_study("control", "3d", 1, "lower", True,
                           model=TissueModel(NoGrowth(), fluid="lower"))
    assert not r.passed, r.table()


class LinearisedWLC(WLCCollagen):
    """The WLC law linearised about F = I (its stress and tangent at I, growth kept): right
    to first order in the strain, wrong at finite strain (control)."""

    def _at_identity(self, F, **q):
        eye = np.broadcast_to(np.eye(3), F.shape).copy()
        return (super().first_piola(eye, **q), super().tangent(eye, **q))

    def first_piola(self, F, *, rho0_c, rho0_c_ini, axes):
        P0, A = self._at_identity(F, rho0_c=rho0_c, rho0_c_ini=rho0_c_ini, axes=axes)
        return P0 + np.einsum("...iJkL,...kL->...iJ", A, F - np.eye(3))

    def tangent(self, F, *, rho0_c, rho0_c_ini, axes):
        return self._at_identity(F, rho0_c=rho0_c, rho0_c_ini=rho0_c_ini, axes=axes)[1]


def test_finite_strain_study_rejects_a_law_right_only_to_first_order():
    """The finite-strain quick study (max |GRAD u| 0.38) fails with the WLC law linearised
    about the reference state: its error then does not decay with h (a consistency error of
    second order in the strain)."""
    case = ms.manufactured("axisymmetric", "upper", amplitude=ms.FINITE_AMPLITUDE)
    r = ms.run_order_study("control", "axisymmetric", 2, "upper", True, case=case,
                           formulation="plain", levels=ms.FINITE_LEVELS[2][0],
                           model=TissueModel(LinearisedWLC(), fluid="upper",
                                             kappa_f=ms.KAPPA_F_MMS))
    assert not r.passed, r.table()
    assert r.observed_order["L2"] < 1.5, r.table()    # no convergence, not a marginal miss


def test_lower_bound_twin_matches_numpy():
    rng = np.random.default_rng(3)
    F = np.eye(3) + 0.2 * rng.standard_normal((3, 3))
    Pc = rng.standard_normal((3, 3))
    sym = lower_bound_sym(sp.Matrix(Pc), sp.Matrix(F))
    assert np.allclose(np.array(sym, dtype=float), lower_bound_first_piola(Pc, F), atol=1e-13)


def test_complex_step_body_force_equals_symbolic_chain_rule():
    """The two derivative routes of mms.mechanics agree (neo-Hookean + cavitating fluid,
    cylindrical axes varying in X, growth and fluid growth varying)."""
    x, y, z = ms.X3
    u = [sp.Rational(1, 20) * sp.sin(x + 2 * y) * z, sp.Rational(1, 25) * sp.cos(x * z),
         sp.Rational(1, 30) * sp.exp(-x) * y]
    nh, cf = NeoHookeanGrowth(), CavitatingFluid()

    def P(F, q, N):
        return (nh.first_piola_sym(F, rho0_c=q["rho0_c"], rho0_c_ini=q["rho0_c_ini"], axes=N)
                + cf.first_piola_sym(F, rho0_f=q["rho0_f"], rho0_f_sat=q["rho0_f_sat"],
                                     kappa_f=3, cavitation=True))
    fields = dict(rho0_c=1 + x * y / 5, rho0_c_ini=1, rho0_f=1 + sp.sin(3 * x) / 20,
                  rho0_f_sat=1)
    X = np.random.default_rng(0).uniform(0.5, 1.5, (3, 20, 4))
    b = [manufactured_mechanics(u, ms.X3, geometry="3d", first_piola=P, fields=fields,
                                axes=ms._axes_sym("3d"), method=m).body_force(X)
         for m in ("symbolic", "complex-step")]
    assert np.abs(b[0] - b[1]).max() < 1e-12 * np.abs(b[0]).max()   # both exact to rounding


@pytest.mark.slow
@pytest.mark.parametrize("name", ORDER_STUDIES + ["mech-locking"])
def test_order_study_full(name):
    """The full forms (more and finer levels); minutes each for 3D."""
    result = load_studies()[name].run(False)
    assert result.passed, "\n" + result.table()


def test_paper_kappa_study_rejects_the_locking_plain_formulation():
    """At the paper's kappa_f = 1e9 Pa plain Q1 locks: its error grows from n = 2 to 3
    (L2 0.022 -> 0.031, measured), so the study's order test fails (and on n = 4 Newton
    no longer converges); F-bar passes the same study (test_order_study_quick)."""
    r = ms.run_paper_kappa(True, "plain", levels=[2, 3])
    assert not r.passed and r.observed_order["L2"] < 0.0, r.table()


@pytest.mark.parametrize("geometry, factor, amplitude", [
    ("axisymmetric", 1.1, 1), ("axisymmetric", 0.9, 1), ("3d", 1.1, 1),
    ("axisymmetric", 1.1, ms.FINITE_AMPLITUDE)])
def test_q1_quick_studies_see_a_10_percent_error_in_kappa_f(geometry, factor, amplitude):
    """The Q1 upper-bound quick studies (small and finite strain) fail when the solver's
    kappa_f is 10 % off the manufactured one: the fluid growth mismatch (``_mismatch``)
    and the finest quick levels are chosen so that kappa_f's shift of u exceeds the Q1
    error there. Measured: axi L2 order 0.35 (x1.1), 3D finest pair 0.73, finite 0.77."""
    case = ms.manufactured(geometry, "upper", amplitude=amplitude)
    model = TissueModel(WLCCollagen(), fluid="upper", kappa_f=factor * ms.KAPPA_F_MMS)
    levels = (ms.FINITE_LEVELS[1][0] if amplitude != 1 else None)
    r = ms.run_order_study("control", geometry, 1, "upper", True, case=case, model=model,
                           levels=levels)
    assert "L2" in r.failing_norms(), r.table()
    assert r.observed_order["L2"] < 2.0 - ms.ORDER_TOL, r.table()   # the order, not a cap


def test_paper_kappa_growing_loses_l2_order_to_the_switch_not_to_fbar():
    """Register R99: with the (cavitation) switch removed from both the manufactured law
    and the solver, F-bar Q1 at the paper's kappa_f keeps L2 order 2 on the same growing
    MMS (measured 2.00 on n = 16, 32, 64 and on 8, 16, 32), while with the
    switch the quick L2 order is 1.11 (finest pair 1.02): the loss is the unilateral
    constraint's."""
    r = ms.run_paper_kappa_growing(True, cavitation=False, levels=[8, 16, 32])
    assert r.passed and r.observed_order["L2"] > 1.8, r.table()


class ScaledNetwork(WLCCollagen):
    """The network's stress (and tangent) 10 % too stiff (control)."""

    def first_piola(self, F, **kw):
        return 1.1 * super().first_piola(F, **kw)

    def tangent(self, F, **kw):
        return 1.1 * super().tangent(F, **kw)


def test_paper_kappa_growing_sees_a_10_percent_error_in_the_network():
    """Control: at the paper's kappa_f the fluid fixes the volume, but a 10 % error in
    the network's (deviatoric) stress still moves u by more than the Q1 error: the study
    fails by its L2 order (measured 0.61, finest pair 0.36, against 1.11 and 1.02)."""
    r = ms.run_paper_kappa_growing(True, collagen=ScaledNetwork())
    assert "L2" in r.failing_norms() and r.observed_order["L2"] < 0.8, r.table()


def test_the_switch_moves_u_by_o_of_one_over_kappa_f_only():
    """Register R99: the solver without the switch on the switched MMS converges at L2
    order 2 (errors 5.1e-4, 1.3e-4, 3.2e-5 on n = 8, 16, 32, measured), below the errors
    with the switch: the exact solutions with and without the switch differ by
    O(kappa_f^-1) (the fluid's gap J^* - 1 is 2e-6 here), which the discrete contact set
    does not resolve."""
    errs = [ms.solve_by_kappa_continuation("axisymmetric", n, solver_cavitation=False)[0]["L2"]
            for n in (8, 16, 32)]
    assert np.log2(errs[-2] / errs[-1]) > 1.8, errs
