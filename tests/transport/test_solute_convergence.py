"""Observed orders of the solute discretisation (quick forms of the registered studies),
each with a negative control that the same assertion rejects."""

from __future__ import annotations

import numpy as np
import pytest

from reference.transport import solute as so
from verification import solute_studies as st


@pytest.mark.parametrize("name", [pytest.param(n, marks=pytest.mark.slow) if n in st.SLOW_QUICK
                                  else n for n in sorted(st.SPATIAL_RUNS)])
def test_spatial_study_quick(name):
    result = st.SPATIAL_RUNS[name](True)
    assert result.passed, result.table()


@pytest.mark.parametrize("name", sorted(st.ORIGINAL_RUNS))
def test_original_form_study_quick(name):
    result = st.ORIGINAL_RUNS[name](True)
    assert result.passed, result.table()


def test_original_form_study_sees_the_div_v_term(monkeypatch):
    """Negative control: the solver's fluid field without div v (the manufactured forcing
    keeps rho^s div v) fails the 1D P1 original-form study by its order: the term the
    standard-form studies cannot see is seen here."""
    real = st.compile_case

    def without_div_v(case, form="standard", forcing_form=None):
        man, src = real(case, form, forcing_form)

        class NoDivV:
            def __getattr__(self, name):
                return getattr(man, name)

            def div_v(self, x, t):
                return 0.0 * man.div_v(x, t)
        return NoDivV(), src
    monkeypatch.setattr(st, "compile_case", without_div_v)
    r = st.ORIGINAL_RUNS["solute-1d-p1-original"](True)
    assert not r.passed and r.observed_order["L2"] < 1.5, r.table()


@pytest.mark.parametrize("name", sorted(st.TEMPORAL_RUNS))
def test_temporal_study_quick(name):
    result = st.TEMPORAL_RUNS[name](True)
    assert result.passed, result.table()


@pytest.mark.slow
@pytest.mark.parametrize("name", sorted(st.SPATIAL_RUNS) + sorted(st.TEMPORAL_RUNS))
def test_study_full(name):
    run = {**st.SPATIAL_RUNS, **st.TEMPORAL_RUNS}[name]
    result = run(False)
    assert result.passed, result.table()


# --------------------------------------------------------------------------- negative controls


class DroppedExtraSource(so.SoluteProblem):
    """Wrong law: (morestdform) without its rho^s-dependent source rho m^f.grad rho^f/rho^f^2."""

    def advection_operator(self, fl, val, grad):
        return np.zeros_like(fl.rho_f)


class FlippedAdvection(so.SoluteProblem):
    """Wrong law: advective velocity -a (in the Galerkin, SUPG and residual terms)."""

    def _terms(self, u, t, alpha0, hist, dt):
        fl = self.fluid(t)
        flipped = so.FluidField(m_f=-fl.m_f, rho_f=fl.rho_f, grad_rho_f=fl.grad_rho_f,
                                div_m_f=-fl.div_m_f, div_v=fl.div_v)
        real = self.fluid
        self.fluid = lambda _t: flipped
        try:
            return super()._terms(u, t, alpha0, hist, dt)
        finally:
            self.fluid = real


@pytest.mark.parametrize("geometry,order,regime,levels", [
    ("1d", 1, "diffusive", (8, 16, 32, 64)),
    ("1d", 2, "advective", (4, 8, 16, 32)),
    ("axisymmetric", 1, "diffusive", (4, 8, 16)),
])
def test_dropped_extra_source_fails_order(geometry, order, regime, levels):
    result = st.spatial_study("neg", geometry, order, regime, levels,
                              problem_cls=DroppedExtraSource)
    assert not result.passed, result.table()


@pytest.mark.parametrize("geometry,order,regime,levels", [
    ("1d", 1, "advective", (8, 16, 32, 64)),
    ("3d", 1, "diffusive", (2, 4, 8)),
])
def test_flipped_advection_fails_order(geometry, order, regime, levels):
    result = st.spatial_study("neg", geometry, order, regime, levels,
                              problem_cls=FlippedAdvection)
    assert not result.passed, result.table()


class InconsistentBDF2(so.SoluteProblem):
    """Wrong law: BDF2 leading coefficient 1.4 instead of 3/2 (inconsistent scheme)."""

    def solve_level(self, u_guess, t, alpha0, hist, dt):
        return super().solve_level(u_guess, t, 1.4 if alpha0 == 1.5 else alpha0, hist, dt)


class MisscaledBE(so.SoluteProblem):
    """Wrong law: backward Euler with the rate divided by 1.1 dt."""

    def solve_level(self, u_guess, t, alpha0, hist, dt):
        return super().solve_level(u_guess, t, alpha0, hist, 1.1 * dt)


def test_temporal_negative_controls_fail():
    bdf2 = st.temporal_study("neg", "bdf2", (10, 20, 40, 80), problem_cls=InconsistentBDF2)
    assert not bdf2.passed, bdf2.table()
    be = st.temporal_study("neg", "be", (10, 20, 40, 80), problem_cls=MisscaledBE)
    assert not be.passed, be.table()
