"""The coupled manufactured-solution studies (quick forms) and their negative controls.

Every registered ``coupled-*`` study passes in its quick form, and fails when a law or
coupling term it covers is wrong (mutations applied without editing files: monkeypatch or
parameters), for the reason the docstring of each control names:

- a 10 % error in D^f (``D_f`` parameter);
- J dropped from the mobility M^f = D^f J GRAD p (:class:`MobilityWithoutJ`, with the
  block dR_rho/du, zero for that residual, left out of Newton's Jacobian);
- the fluid stress dropped from the momentum balance (P = P^c; monkeypatch);
- the driving stress p^ scaled by 1.1 (monkeypatch of ``TissueModel.fluid_pressure``);
- the rate d rho0^f/dt scaled by 1.1 (monkeypatch of the time-integration weights), which
  only the transient study, measured against the exact fields, can see.

Axisymmetric Q1 (both bounds) gets all four of the first; Q2, 3D, the transient and the
two time studies one each.

A level that does not converge makes its study fail (:class:`CoupledStudyError`); the
controls say which outcome they expect.
"""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

import reference.coupling.problem as coupled_problem
from reference.fem.field import StepContext
from reference.mechanics.tissue import TissueModel
from verification import coupled_studies as cs
from verification.convergence import load_studies

SPACE = ["coupled-axi-q1-lower", "coupled-axi-q1-upper", "coupled-axi-q2-upper",
         "coupled-3d-q1-upper", "coupled-axi-q1-upper-transient"]
TIME = ["coupled-axi-q1-upper-be", "coupled-axi-q1-upper-bdf2"]
Q1_STUDIES = {"lower": "coupled-axi-q1-lower", "upper": "coupled-axi-q1-upper"}
DROP_RHO_U = {"drop": (("rho0_f", "u"),)}


class MobilityWithoutJ(float):
    """D^f whose left product drops the factor: ``D * J -> D`` (so M^f = D^f GRAD p);
    right products (``w * D``, the residual scales) stay ordinary. The problem writes the
    mobility as ``self.D_f * J``; :func:`test_mobility_without_J_is_live` checks that this
    mutation reaches the residual."""

    def __mul__(self, other):
        return float(self) * np.ones_like(np.asarray(other, dtype=float))


def failing_norms(result) -> set[str]:
    """The asserted norms whose order is outside its tolerance or whose finest error is
    above its cap."""
    return result.failing_norms()


def space(fluid, **kw):
    return cs.run_space_study(Q1_STUDIES[fluid], "axisymmetric", 1, fluid, quick=True, **kw)


def without_fluid_stress(monkeypatch):
    """P = P^c in the momentum balance (its tangent and dP/drho0^f with it); the driving
    stress p^ of the flux is left as it is."""
    monkeypatch.setattr(TissueModel, "first_piola",
                        lambda self, F, f: self._c(F, f, "first_piola"))
    monkeypatch.setattr(TissueModel, "tangent", lambda self, F, f: self._c(F, f, "tangent"))
    monkeypatch.setattr(TissueModel, "fluid_content_derivative",
                        lambda self, F, f: np.zeros(np.shape(F)))


def scaled_driving_stress(monkeypatch, factor=1.1):
    original = TissueModel.fluid_pressure

    def wrong(self, F, fields):
        p, dp, dr = original(self, F, fields)
        return factor * p, factor * dp, factor * dr

    monkeypatch.setattr(TissueModel, "fluid_pressure", wrong)


@pytest.fixture(scope="module")
def reference():
    """The time studies' dt -> 0 state, computed before any control mutates the code."""
    return cs.time_reference(quick=True)


# --------------------------------------------------------------------------- studies

@pytest.mark.parametrize("name", SPACE)
def test_space_study_quick_passes(name):
    result = load_studies()[name].run(True)
    assert result.passed, result.table()
    assert len(result.levels) >= 3


@pytest.mark.parametrize("name", TIME)
def test_time_study_quick_passes(name, reference):
    scheme = name.rsplit("-", 1)[1]
    result = cs.run_time_study(name, scheme, quick=True, reference=reference)
    assert result.passed, result.table()
    assert len(result.levels) >= 3


def test_coupled_studies_are_listed():
    names = {n for n in load_studies() if n.startswith("coupled-")}
    assert set(SPACE) | set(TIME) <= names


def test_mobility_without_J_is_live():
    """The mutation changes the fluid-balance residual by exactly int D^f (J - 1) GRAD p .
    GRAD w (the flux with J minus the flux without), and nothing else."""
    case = cs.case_for("axisymmetric", "upper")
    D = float(case.fields["D_f"])
    good, bad = cs.build(case, 4), cs.build(case, 4, D_f=MobilityWithoutJ(D))
    x = cs.exact_state(good, case, 0.0)
    ctx = StepContext(t=0.0, dt=np.inf, scheme="be", step=1, history=(x,))
    Rg, Rb = good.residual(x, ctx), bad.residual(x, ctx)
    assert np.array_equal(Rg["u"], Rb["u"]) and np.array_equal(Rg["p"], Rb["p"])
    a, parts = good.asm, good.layout.split(x)
    J = np.linalg.det(a.deformation_gradient(parts["u"]))
    gp = np.einsum("eqad,ea->eqd", a.G, parts["p"][good.sdofs])
    expected = np.zeros(good.n_scalar)
    np.add.at(expected, good.sdofs, np.einsum("eq,eqd,eqad->ea", a.w * D * (J - 1.0), gp, a.G))
    free = np.setdiff1d(np.arange(good.n_scalar), good.constrained["rho0_f"])
    diff = (Rb["rho0_f"] - Rg["rho0_f"])[free]
    assert np.abs(expected[free]).max() > 1e-2 * np.abs(Rg["rho0_f"][free]).max()
    assert np.allclose(diff, expected[free], rtol=1e-10, atol=1e-12 * np.abs(expected).max())
    assert np.allclose(bad.flux(x) * J[..., None], good.flux(x), rtol=1e-12)


# --------------------------------------------------------------------------- controls

@pytest.mark.parametrize("fluid,norm", [("upper", "p_L2"), ("lower", "rho_w")])
def test_control_mobility_10_percent(fluid, norm):
    """D^f x 1.1. Upper bound: the fluid balance decides p on the compressed side, p stops
    converging. Lower bound: p = tr(sigma^c)/3 does not see D^f; rho0^f does (rho_w)."""
    D = 1.1 * float(cs.case_for("axisymmetric", fluid).fields["D_f"])
    result = space(fluid, D_f=D)
    assert not result.passed
    assert norm in failing_norms(result), result.table()
    assert "u_L2" not in failing_norms(result), result.table()   # u does not see D^f


@pytest.mark.parametrize("fluid,norm", [("upper", "p_L2"), ("lower", "rho_w")])
def test_control_J_dropped_from_mobility(fluid, norm):
    """M^f = D^f GRAD p instead of D^f J GRAD p (J - 1 ~ 0.1 here)."""
    D = MobilityWithoutJ(float(cs.case_for("axisymmetric", fluid).fields["D_f"]))
    result = space(fluid, D_f=D, solver_options=DROP_RHO_U)
    assert not result.passed
    assert norm in failing_norms(result), result.table()


def test_control_fluid_stress_dropped_upper(monkeypatch):
    """P = P^c instead of P^c + J h(J^*) F^-T: u stops converging."""
    without_fluid_stress(monkeypatch)
    result = space("upper")
    assert not result.passed
    assert {"u_L2", "u_H1"} <= failing_norms(result), result.table()


def test_control_fluid_stress_dropped_lower(monkeypatch):
    """P = P^c instead of P^c + (P^c : F / 3) F^-T (the lower bound's pressure, up to
    5e3 Pa in compression against a network bulk modulus of 2e4 Pa). On n = 4 Newton
    converges (u_L2 5 x the interpolant's); on n = 8 its steps from the exact state reach
    inadmissible states and it stops at a coupled residual of 1.7e-3: the study fails by
    not converging (measured; the weakest outcome among the controls)."""
    without_fluid_stress(monkeypatch)
    with pytest.raises(cs.CoupledStudyError, match="did not converge"):
        space("lower")


@pytest.mark.parametrize("fluid,norm", [("upper", "rho_w"), ("lower", "p_L2")])
def test_control_driving_stress_scaled(monkeypatch, fluid, norm):
    """p^ x 1.1 in the projection R_p. Lower bound: p_h = 1.1 tr(sigma^c)/3, p stops
    converging. Upper bound: the fluid balance still fixes p (its order degrades to ~1.7)
    and the content follows the wrong law rho0^f = J rho0_f_sat / h^-1(p / 1.1): rho_w."""
    scaled_driving_stress(monkeypatch)
    result = space(fluid)
    assert not result.passed
    assert norm in failing_norms(result), result.table()


def test_control_q2_fluid_stress_dropped(monkeypatch):
    """Q2: P = P^c. (J dropped from the mobility moves the cavitation front across
    quadrature points: Newton stalls on n = 16, a weaker outcome than this one.)"""
    without_fluid_stress(monkeypatch)
    result = cs.run_space_study("coupled-axi-q2-upper", "axisymmetric", 2, "upper", True)
    assert not result.passed
    assert {"u_L2", "p_L2"} <= failing_norms(result), result.table()


def test_control_3d_fluid_stress_dropped(monkeypatch):
    without_fluid_stress(monkeypatch)
    result = cs.run_space_study("coupled-3d-q1-upper", "3d", 1, "upper", True)
    assert not result.passed
    assert "u_L2" in failing_norms(result), result.table()


def test_control_transient_rate_term_10_percent(monkeypatch):
    """d rho0^f/dt x 1.1 (every BDF2/BE weight scaled: a consistent scheme for 1.1 times
    the rate). The time studies cannot see this (their reference is the same code's
    dt -> 0 limit); the transient space study, against the exact fields, does."""
    original = coupled_problem.weights

    def wrong(*args, **kwargs):
        w = original(*args, **kwargs)
        return dataclasses.replace(w, a=tuple(1.1 * a for a in w.a))

    monkeypatch.setattr(coupled_problem, "weights", wrong)
    result = cs.run_transient_study("coupled-axi-q1-upper-transient", True)
    assert not result.passed
    assert {"p_L2", "rho_w"} <= failing_norms(result), result.table()


def test_control_be_J_dropped_from_mobility(reference):
    """Against the correct dt -> 0 reference the mutated runs converge to another limit:
    the error stops decaying with dt."""
    D = MobilityWithoutJ(float(cs.case_for("axisymmetric", "upper", time_dependent=True)
                               .fields["D_f"]))
    result = cs.run_time_study("coupled-axi-q1-upper-be", "be", True, reference=reference,
                               D_f=D, solver_options=DROP_RHO_U)
    assert not result.passed
    assert {"p_L2", "rho_L2"} <= failing_norms(result), result.table()


def test_control_bdf2_fluid_stress_dropped(monkeypatch, reference):
    """BDF2 with P = P^c: every field converges in dt to another limit (order ~0)."""
    without_fluid_stress(monkeypatch)
    result = cs.run_time_study("coupled-axi-q1-upper-bdf2", "bdf2", True, reference=reference)
    assert not result.passed
    assert {"u_L2", "p_L2", "rho_L2"} <= failing_norms(result), result.table()


@pytest.mark.slow
@pytest.mark.parametrize("name", SPACE + TIME)
def test_full_form_passes(name):
    result = load_studies()[name].run(False)
    assert result.passed, result.table()
