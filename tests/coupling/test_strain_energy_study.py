"""The five-field coupled study with the strain-energy source ``(strainsrc)``,
``coupled-axi-q1-upper-strain-energy`` (quick form), and its negative controls: the FE's
StrainEnergy reaction with a wrong constant, the forcings unchanged (from the sympy twins),
must fail the study in the field that carries the source -- the solute, the donor
(Pi^s = -Pi^c), and for the dropped weight the collagen too -- while the mechanics, which
the error reaches only through rho0^c's tiny change, still passes (so the study fails for
the reason named, not for a solver failure or an unrelated norm).

- k_psi 10 % high (and 10 % low) in the FE problem only;
- psi_F* 10 % high in the FE problem only;
- the weight (rho0^c/rho0^c_ini)^(-m) dropped (m = 0 in the FE problem only).

Also checked without a solve: the sympy Pi^c of the forcings equals the numpy
``StrainEnergy.rates`` at the exact fields (so the twin's options -- relative energy,
mass-specific scaling, F^e = F (rho0^c/rho0^c_ini)^(-1/3), the unit-cell axes -- are the
solver's), and the sizes the constants were chosen for (verification/coupled_species_studies).
"""

from __future__ import annotations

import types

import numpy as np
import pytest
import sympy as sp

from mms.coupled_species import StrainEnergyMMS, exact_solute, species_forcing
from reference.coupling.species import StrainEnergy
from reference.mechanics import TissueModel, WLCCollagen
from reference.mechanics.kinematics import unit_cell_axes
from verification import coupled_species_studies as css
from verification.convergence import load_studies

NAME = "coupled-axi-q1-upper-strain-energy"
MECHANICS = ("u_L2", "u_H1", "p_L2", "p_H1")


@pytest.fixture(scope="module")
def spc():
    return css.strain_energy_case()


@pytest.fixture(scope="module")
def result():
    return css.run_strain_energy_study(NAME, True)


def _run(**factors):
    return css.run_strain_energy_study(NAME, True, reaction_factors=factors)


def outside_tolerance(result, norm: str) -> bool:
    return abs(result.observed_order[norm] - result.expected_order[norm]) > \
        result.tolerance[norm]


def describe(result) -> dict:
    return {k: (round(result.observed_order[k], 3), result.finest_error(k),
                result.finest_cap[k]) for k in result.expected_order}


# --------------------------------------------------------------------------- the study

def test_strain_energy_study_is_registered():
    study = load_studies()[NAME]
    assert study.equation == "strainsrc"


def test_strain_energy_study_quick_passes(result):
    assert not result.failing_norms(), describe(result)
    assert len(result.levels) >= 3
    # the species study's orders, tolerance and caps
    assert result.expected_order == css.EXPECTED
    assert set(result.tolerance.values()) == {0.25}
    assert result.provenance["parameters"]["species"]["k_psi"] == css.SE_MMS.k_psi


def _numpy_pi_c(spc, X, t, reaction):
    case = spc.base
    G = np.moveaxis(case.grad_displacement(X, t), (0, 1), (-2, -1))
    F = np.zeros(G.shape[:-2] + (3, 3))
    F[..., :2, :2] = np.eye(2) + G
    F[..., 2, 2] = 1.0 + case.displacement(X, t)[0] / X[0]
    c = spc.rho0_c(X, t)
    model = TissueModel(WLCCollagen(), fluid="upper", kappa_f=float(case.fields["kappa_f"]))
    fields = types.SimpleNamespace(rho0_c_ini=np.full_like(c, float(case.fields["rho0_c_ini"])),
                                   axes=unit_cell_axes(X, "axisymmetric"))
    Pi, _ = reaction.rates({"model": model, "fields": fields, "Fbar": F, "rho0_c": c})
    return Pi


def _points():
    R, Z = np.meshgrid(np.linspace(0.5, 1.5, 31), np.linspace(0.0, 1.0, 31))
    return np.stack([R.ravel(), Z.ravel()])


def test_sympy_source_is_the_solvers_law_at_the_exact_fields(spc):
    """Pi^c of the forcings (sympy twins) = StrainEnergy.rates (numpy) at the exact F and
    rho0^c; Pi^s = -Pi^c, no J (both per reference volume)."""
    X = _points()
    r = spc.reaction
    law = StrainEnergy(k_psi=r.k_psi, psi_F_star=r.psi_F_star, m=r.m, donor="s")
    for t in (0.0, 0.3, 0.5):
        Pi = _numpy_pi_c(spc, X, t, law)
        ref = spc.collagen_source(X, t)
        np.testing.assert_allclose(Pi["c"], ref, rtol=1e-11, atol=1e-13)
        np.testing.assert_allclose(Pi["s"], -ref, rtol=1e-11, atol=1e-13)


def test_the_regime_the_constants_were_chosen_for(spc):
    """(verification.coupled_species_studies.SE_MMS) Pi^c of the size of d rho0^c/dt;
    the psi_F* term neither 0 nor dominant; the weight (rho0^c/rho0^c_ini)^(-m) matters."""
    X = _points()
    w = X[0] / X[0].mean()

    def rms(a):
        return float(np.sqrt(np.mean(a**2 * w)))
    r = spc.reaction
    for t in (0.0, 0.5):
        Pc = spc.collagen_source(X, t)
        ratio = spc.rho0_c(X, t) / float(spc.base.fields["rho0_c_ini"])
        psi_term = Pc + r.k_psi * r.psi_F_star              # k_psi ratio^-m psi_F
        dc = css.SE_GROWTH * spc.rho0_c(X, 0.0)             # d rho0^c/dt
        assert 0.5 < rms(Pc) / rms(dc) < 3.0
        assert 0.2 < r.k_psi * r.psi_F_star / rms(psi_term) < 0.6
        assert 0.0 < np.mean(Pc < 0) < 0.5                  # both signs, production mostly
        assert rms(psi_term * (ratio ** r.m - 1.0)) > 0.15 * rms(psi_term)


def test_strain_energy_reaction_options_are_checked():
    with pytest.raises(ValueError, match="donor 's'"):
        StrainEnergyMMS(k_psi=1.0, psi_F_star=0.0, m=1.0, donor="f")
    X = sp.symbols("R Z", positive=True)
    T = sp.Symbol("t")
    u = [sp.Integer(0), sp.Integer(0)]
    with pytest.raises(ValueError, match="rho0_c_ini and axes"):
        species_forcing(geometry="axisymmetric", X=X, T=T, u=u, rho0_f=sp.Integer(500),
                        M_f=[0, 0], rho_s=exact_solute(X, T, "axisymmetric"),
                        rho0_c=sp.Integer(500), D_s=sp.Float(0.04),
                        reaction=StrainEnergyMMS(k_psi=1.0, psi_F_star=0.0, m=1.0))
    with pytest.raises(ValueError, match="not constants"):
        css.fe_reaction(css.strain_energy_case(), {"k_max": 1.1})


# --------------------------------------------------------------------------- controls

@pytest.mark.parametrize("factor", [1.1, 0.9])
def test_control_k_psi_10_percent(factor):
    bad = _run(k_psi=factor)
    assert outside_tolerance(bad, "s_L2"), describe(bad)
    assert not set(MECHANICS) & bad.failing_norms(), describe(bad)


def test_control_psi_F_star_10_percent():
    bad = _run(psi_F_star=1.1)
    assert outside_tolerance(bad, "s_L2"), describe(bad)
    assert not set(MECHANICS) & bad.failing_norms(), describe(bad)


def test_control_concentration_weight_dropped():
    bad = _run(m=0.0)
    assert outside_tolerance(bad, "s_L2"), describe(bad)
    assert outside_tolerance(bad, "c_L2"), describe(bad)
    assert not set(MECHANICS) & bad.failing_norms(), describe(bad)
