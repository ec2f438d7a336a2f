"""The five-field coupled study ``coupled-axi-q1-upper-species`` (quick form) and its
negative controls: a coupling term of the solute or the collagen dropped or a rate scaled
makes it fail (mutations without editing files: monkeypatch or a parameter).

- growth not fed to the mechanics (the momentum balance sees the initial collagen, not the
  unknown): ``CoupledProblem.quadrature_fields`` ignores the collagen at the points;
- the solute's advection by the fluid flux dropped (GRAD p replaced by 0 in the solute
  balance only);
- J dropped from the solute storage (d rho^s/dt instead of d(J rho^s)/dt);
- the Michaelis-Menten rate 10 % high in the finite-element problem only.
"""

from __future__ import annotations

import numpy as np
import pytest

from reference.coupling.problem import CoupledProblem
from verification import coupled_species_studies as css
from verification.convergence import load_studies

NAME = "coupled-axi-q1-upper-species"


def failing_norms(result) -> set[str]:
    return result.failing_norms()


@pytest.fixture(scope="module")
def result():
    return css.run_species_study(NAME, True)


def test_species_study_is_registered():
    assert NAME in load_studies()


def test_species_study_quick_passes(result):
    assert not failing_norms(result), {k: (result.observed_order[k], result.finest_error(k),
                                           result.finest_cap[k]) for k in result.expected_order}
    assert len(result.levels) >= 3


def _run(**kw):
    return css.run_species_study(NAME, True, **kw)


def test_control_growth_not_fed_to_the_mechanics(monkeypatch):
    original = CoupledProblem.quadrature_fields
    monkeypatch.setattr(CoupledProblem, "quadrature_fields",
                        lambda self, rho_q, sl=slice(None), c_q=None: original(self, rho_q, sl))
    bad = failing_norms(_run())
    assert {"u_L2", "u_H1"} & bad, bad


def _patch_solute_arguments(monkeypatch, change):
    """Call the solute terms with ``change(args)`` instead of their arguments."""
    original = CoupledProblem._solute_terms
    monkeypatch.setattr(CoupledProblem, "_solute_terms",
                        lambda self, *args: original(self, *change(list(args))))


def test_control_solute_advection_dropped(monkeypatch):
    def no_advection(args):
        args[18] = np.zeros_like(args[18])           # gp: GRAD p in the solute balance
        return args
    _patch_solute_arguments(monkeypatch, no_advection)
    bad = failing_norms(_run())
    assert {"s_L2", "s_H1"} & bad, bad


def test_control_solute_storage_without_J(monkeypatch):
    def no_J(args):
        rate = args[-1]                              # rate(name, q, weight=J of each state)
        args[-1] = lambda name, q, weight=None: rate(name, q)
        return args
    _patch_solute_arguments(monkeypatch, no_J)
    bad = failing_norms(_run())
    assert {"s_L2", "s_H1", "c_L2"} & bad, bad


def test_control_michaelis_menten_rate_10_percent():
    bad = failing_norms(_run(k_max_factor=1.1))
    assert {"s_L2", "c_L2"} & bad, bad


def test_michaelis_menten_as_a_reaction_object_is_the_original_forcing():
    """species_forcing generalised to a reaction: MichaelisMentenMMS gives the same sympy
    expressions (srepr) as the original keyword call, so the study's numbers are unchanged."""
    import sympy as sp

    from mms.coupled_species import MM_MMS, MichaelisMentenMMS, exact_solute, species_forcing

    spc = css.species_case()
    X, T = spc.base.symbols
    e = spc.base.exprs
    kw = dict(geometry="axisymmetric", X=X, T=T, u=e["u"], rho0_f=e["rho0_f"], M_f=e["M"],
              div_M_f=e["div_M"], rho_s=exact_solute(X, T, "axisymmetric"),
              rho0_c=e["rho0_c"], D_s=sp.Float(spc.params["D_s"]))
    old = species_forcing(**kw, **{k: sp.Float(v) for k, v in MM_MMS.items()})
    new = species_forcing(**kw, reaction=MichaelisMentenMMS())
    for k in ("Pi_s", "Pi_c", "f_s", "f_c", "advective_factor"):
        assert sp.srepr(old[k]) == sp.srepr(new[k]), k
    assert spc.params == {"D_s": 0.04, "rho_cell": 1.0, "k_max": 0.2, "rho_s_m": 0.5,
                          "growth_rate": 0.1}
