"""Parameters, source constants and the shared checks: checked at construction, numpy
scalars accepted, shape mismatches and bad indices named."""

from __future__ import annotations

import numpy as np
import pytest

from reference import sources
from reference import validation as check
from reference.collagen import WormLikeChainNetwork, collagen_chain_stretch_ratio
from reference.parameters import SwellingExample, TissueParameters


# --------------------------------------------------------------------------- parameters
@pytest.mark.parametrize("value", [np.float32(1e9), np.float64(1e9), np.int64(10**9)])
def test_numpy_scalar_parameters_are_accepted_as_python_numbers(value):
    """Before: TissueParameters(kappa_f=np.float32(1e9)) raised TypeError."""
    p = TissueParameters(kappa_f=value)
    assert p.kappa_f == 1e9 and type(p.kappa_f) in (float, int)
    assert SwellingExample(k_f=np.float32(0.5)).k_f == 0.5


def test_bad_parameters_are_named_at_construction():
    with pytest.raises(ValueError, match="parameter 'kappa_f' must be > 0, got 0"):
        TissueParameters(kappa_f=0)
    with pytest.raises(TypeError, match="parameter 'kappa_f' must be a real number"):
        TissueParameters(kappa_f=np.bool_(True))
    with pytest.raises(ValueError, match="parameter 'k_f' must be > 0"):
        SwellingExample(k_f=-0.07)
    assert TissueParameters() == TissueParameters(kappa_f=1.0e9)          # control


# --------------------------------------------------------------------------- sources
@pytest.mark.parametrize("validate, kwargs, name", [
    (sources.first_order_constants, dict(rho0_f_ini=400.0, k_f=-0.07), "'k_f'"),
    (sources.first_order_constants, dict(rho0_f_ini=0.0, k_f=0.07), "'rho0_f_ini'"),
    (sources.michaelis_menten_constants, dict(rho_cell=0.2, k_max=-5.0, rho_s_m=0.2),
     "'k_max'"),
    (sources.michaelis_menten_constants, dict(rho_cell=-0.2, k_max=5.0, rho_s_m=0.2),
     "'rho_cell'"),
    (sources.strain_energy_constants, dict(psi_F_star=1.0, m=2.0, k_psi=-1.0), "'k_psi'"),
    (sources.strain_energy_constants, dict(psi_F_star=1.0, m=np.nan, k_psi=1.0), "'m'"),
])
def test_rate_constants_are_validated_by_one_function_per_law(validate, kwargs, name):
    """The construction-time check of a source's constants (used by the transport
    closures); the laws call the same function at every evaluation."""
    with pytest.raises(ValueError, match=name):
        validate(**kwargs)
    with pytest.raises(ValueError, match=name):
        law = {sources.first_order_constants: lambda **k: sources.first_order_fluid_sink(
                   rho0_f=400.0, **k),
               sources.michaelis_menten_constants: lambda **k: sources.michaelis_menten(
                   rho_s=0.1, **k),
               sources.strain_energy_constants: lambda **k: sources.strain_energy_source(
                   rho0_c=500.0, rho0_c_ini=500.0, psi_F=1.0, **k)}[validate]
        law(**kwargs)


def test_source_shape_mismatch_names_both_arguments():
    with pytest.raises(ValueError, match=r"'rho_cell' has shape \(4,\), which does not "
                                         r"broadcast against 'rho_s' of shape \(3,\)"):
        sources.michaelis_menten(rho_s=np.ones(3), rho_cell=np.ones(4), k_max=5.0,
                                 rho_s_m=0.2)
    with pytest.raises(ValueError, match=r"'rho0_f_ini' has shape \(2,\).*'rho0_f' of shape "
                                         r"\(3,\)"):
        sources.first_order_fluid_sink(rho0_f=np.ones(3), rho0_f_ini=np.ones(2), k_f=0.1)
    with pytest.raises(ValueError, match=r"'f' has shape \(3,\).*'c' of shape \(2,\)"):
        sources.SpeciesSources(c=np.ones(2), f=np.ones(3), s=0.0)
    # control: broadcasting shapes pass, numpy scalar constants too
    s = sources.michaelis_menten(rho_s=np.ones((2, 3)), rho_cell=np.ones(3),
                                 k_max=np.float32(5.0), rho_s_m=0.2)
    assert s.s.shape == (2, 3)


# --------------------------------------------------------------------------- shared checks
def test_count_and_number():
    assert check.count("n", np.int64(3)) == 3 and type(check.count("n", np.int64(3))) is int
    for bad in (2.0, 2.5, True, 0, "2"):
        with pytest.raises(ValueError, match=r"'n' must be an integer >= 1"):
            check.count("n", bad)
    assert check.number("L", np.float32(2.5), positive=True) == 2.5
    assert check.number("L", np.array(2.5)) == 2.5
    for bad in (0.0, -1.0, np.nan, np.inf, np.bool_(True), "1", None):
        with pytest.raises(ValueError, match=r"'L' must be a finite real number > 0"):
            check.number("L", bad, positive=True)


def test_dof_indices_and_state_vector():
    assert check.dof_indices("d", [3, 0, 0.0 + 2], 4).tolist() == [3, 0, 2]
    assert check.dof_indices("d", None, 4).size == 0 and check.dof_indices("d", [], 4).size == 0
    with pytest.raises(ValueError, match=r"'d'\[1\] = 4 is out of range: the dofs are 0 .. 3"):
        check.dof_indices("d", [0, 4], 4)
    with pytest.raises(ValueError, match=r"'d' must be a 1D sequence of dof indices"):
        check.dof_indices("d", [[0, 1]], 4)
    with pytest.raises(ValueError, match=r"'d' must be integer dof indices, got dtype <U1"):
        check.dof_indices("d", ["a"], 4)
    with pytest.raises(ValueError, match=r"'u' must have shape \(4,\) \(one value per dof\), "
                                         r"got shape \(2, 2\)"):
        check.state_vector("u", np.zeros((2, 2)), 4)
    with pytest.raises(ValueError, match=r"'u' is not finite at dof 1"):
        check.state_vector("u", [0.0, np.nan], 2)
    assert check.state_vector("u", [0.0, np.nan], 2, finite=False).shape == (2,)


def test_broadcast_shape_names_both():
    assert check.broadcast_shape(a=np.ones((2, 1)), b=np.ones(3), c=1.0) == (2, 3)
    with pytest.raises(ValueError, match=r"'c' has shape \(2,\), which does not broadcast "
                                         r"against 'b' of shape \(3,\)"):
        check.broadcast_shape(a=np.ones((2, 1)), b=np.ones(3), c=np.ones(2))


def test_nonnegative_concentration():
    check.nonnegative_concentration("rho", [1.0, 0.0])
    with pytest.raises(check.ConcentrationError, match=r"negative rho -1.000e-300 kg/m\^3 at "
                                                       r"step 1, index 1"):
        check.nonnegative_concentration("rho", [1.0, -1e-300], context="step 1")
    check.nonnegative_concentration("rho", [1.0, -1e-13], rtol=1e-12)     # round-off
    with pytest.raises(check.ConcentrationError, match=r"negative rho -2.000e-12"):
        check.nonnegative_concentration("rho", [1.0, -2e-12], rtol=1e-12)
    check.nonnegative_concentration("rho", [0.01, -5e-13], rtol=1e-12, atol=1e-12)
    with pytest.raises(check.ConcentrationError, match=r"rho not finite, dof 0: got nan"):
        check.nonnegative_concentration("rho", [np.nan, -1.0], location=lambda i: f"dof {i}")
    with pytest.raises(ValueError, match=r"'rtol' and 'atol' must be >= 0"):
        check.nonnegative_concentration("rho", [1.0], rtol=-1.0)


# --------------------------------------------------------------------------- r / L
def test_chain_stretch_ratio_is_r_over_L_and_does_not_raise_beyond_locking():
    net = WormLikeChainNetwork()
    rng = np.random.default_rng(0)
    Fe = np.eye(3) + 0.05 * rng.standard_normal((6, 3, 3))
    np.testing.assert_allclose(net.chain_stretch_ratio(Fe),
                               net.chain_length(Fe) / net.params.L, rtol=1e-15)
    assert np.isclose(net.chain_stretch_ratio(np.eye(3)), net.r0 / net.params.L)
    locked = np.diag([1.0, 1.0, 1.05 * net.locking_stretches["uniaxial_N3"]])
    assert net.chain_stretch_ratio(locked) > 1.0
    with pytest.raises(ValueError, match="locking"):
        net.chain_length(locked)
    # growth: rho0_c = rho0_c_ini / 8 halves F^gc, doubling F^e
    np.testing.assert_allclose(
        collagen_chain_stretch_ratio(net, np.eye(3), rho0_c=62.5, rho0_c_ini=500.0),
        2.0 * net.r0 / net.params.L, rtol=1e-14)


@pytest.mark.parametrize("cls,kwargs,name", [
    ("MichaelisMenten", dict(rho_cell=0.2, k_max=-5.0, rho_s_m=0.2), "k_max"),
    ("MichaelisMenten", dict(rho_cell=0.2, k_max=5.0, rho_s_m=0.0), "rho_s_m"),
    ("FirstOrderFluid", dict(k_f=-0.07, rho0_f_ini=400.0), "k_f"),
    ("StrainEnergy", dict(k_psi=1.0, psi_F_star=-1.0), "psi_F_star"),
])
def test_coupled_reactions_check_their_constants_at_construction(cls, kwargs, name):
    from reference.coupling import species

    with pytest.raises(ValueError, match=name):
        getattr(species, cls)(**kwargs)


def test_coupled_reactions_with_valid_constants_build():
    from reference.coupling.species import FirstOrderFluid, MichaelisMenten, StrainEnergy

    MichaelisMenten(rho_cell=0.2, k_max=5.0, rho_s_m=0.2)
    FirstOrderFluid(k_f=0.07, rho0_f_ini=400.0)
    StrainEnergy(k_psi=1.0, psi_F_star=0.0)
