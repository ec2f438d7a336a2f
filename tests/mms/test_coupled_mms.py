"""The coupled manufactured solution of ``mms.coupled`` against independent evaluations.

The fluid forcing is checked against central finite differences (in X and t) of the
compiled flux and concentration, the pressure against the numpy laws of ``reference``
(fluid law with cavitation; lower bound from the numpy WLC law), the body force against the
existing mechanics MMS, and one negative control shows that the J of M^f = D^f J GRAD p is
visible above the tolerance.
"""

from __future__ import annotations

import numpy as np
import sympy as sp
import pytest

from mms.coupled import D_F_MMS, manufactured_coupled
from reference import fluid as rfl
from reference.kinematics import push_forward_stress
from reference.mechanics import WLCCollagen
from reference.mechanics.kinematics import deformation_gradient
from verification import mechanics_studies as ms

K_F = 0.5          # 1/s, a sink of the size of the other terms (mms.coupled docstring)
H_X, H_T = 1e-5, 1e-5
FD_RTOL = 1e-6     # central differences, h = 1e-5: truncation ~ h^2, rounding ~ eps/h
MARGIN = 1e-2      # |s| >= MARGIN keeps every FD stencil on one side of the kink
CASES = [("axisymmetric", "upper"), ("axisymmetric", "lower"), ("3d", "upper")]


def case(geometry, fluid, time_dependent=True):
    return manufactured_coupled(geometry, fluid, k_f=K_F, time_dependent=time_dependent)


def points(geometry, n, seed, c=None, margin=0.0):
    """n seeded random points of the domain (dim, n), |s| > margin if ``c`` is given."""
    rng = np.random.default_rng(seed)
    dim = 3 if geometry == "3d" else 2
    X = rng.uniform(0.0, 1.0, (dim, 4 * n))
    X[:dim - 1] += 0.5
    if c is not None:
        X = X[:, np.abs(c.level_set(X)) > margin]
    return X[:, :n]


def jacobian(c, X, t):
    """J = det F from the numpy kinematics of ``reference`` and the exact GRAD u."""
    G = np.moveaxis(c.grad_displacement(X, t), (0, 1), (-2, -1))
    if c.geometry == "3d":
        F = deformation_gradient(G)
    else:
        F = deformation_gradient(G, u_r=c.displacement(X, t)[0], R=X[0])
    return np.linalg.det(F), F


def fd_grad(f, X, t):
    """Central differences of the scalar callable f(X, t) in X, (dim, ...)."""
    out = []
    for J in range(X.shape[0]):
        E = np.zeros_like(X)
        E[J] = H_X
        out.append((f(X + E, t) - f(X - E, t)) / (2 * H_X))
    return np.stack(out)


def fd_forcing(c, X, t, flux=None):
    """f_f = d rho0/dt + DIV M - Pi from finite differences of compiled callables."""
    flux = flux or c.flux
    rate = (c.rho0_f(X, t + H_T) - c.rho0_f(X, t - H_T)) / (2 * H_T)
    div = sum(fd_grad(lambda Y, s, i=i: flux(Y, s)[i], X, t)[i] for i in range(X.shape[0]))
    if c.geometry == "axisymmetric":
        div = div + flux(X, t)[0] / X[0]                 # (1/R) d(R M_R)/dR
    Pi = -float(c.fields["k_f"]) * (c.rho0_f(X, t) - float(c.fields["rho0_f_ini"]))
    return rate + div - Pi


@pytest.mark.parametrize("geometry,fluid", CASES)
def test_fluid_forcing_equals_finite_differences(geometry, fluid):
    c = case(geometry, fluid)
    X = points(geometry, 200, 1, c, MARGIN)
    for t in (0.0, 0.37, 1.9):
        f = c.fluid_forcing(X, t)
        err = np.abs(f - fd_forcing(c, X, t)).max() / np.abs(f).max()
        assert err < FD_RTOL, (t, err)


@pytest.mark.parametrize("geometry,fluid", CASES)
def test_gradients_and_flux_definition(geometry, fluid):
    """GRAD p, GRAD rho0_f are the derivatives of p, rho0_f; M = D_f J GRAD p."""
    c = case(geometry, fluid)
    X = points(geometry, 100, 2, c, MARGIN)
    t = 0.8
    for f, g in ((c.pressure, c.grad_pressure), (c.rho0_f, c.grad_rho0_f)):
        exact = g(X, t)
        assert np.abs(exact - fd_grad(f, X, t)).max() < FD_RTOL * np.abs(exact).max()
    J, _ = jacobian(c, X, t)
    M = D_F_MMS[fluid] * J * c.grad_pressure(X, t)
    assert np.allclose(c.flux(X, t), M, rtol=1e-12, atol=1e-12 * np.abs(M).max())


@pytest.mark.parametrize("geometry", ["axisymmetric", "3d"])
def test_upper_pressure_is_the_numpy_fluid_law(geometry):
    """p = h(J^*), J^* = J rho0_f_sat / rho0_f, cavitated and compressed points both."""
    c = case(geometry, "upper")
    X = points(geometry, 300, 3)
    for t in (0.0, 1.1):
        J, _ = jacobian(c, X, t)
        J_star = J * ms.RHO_INI / c.rho0_f(X, t)
        assert np.any(J_star > 1.0) and np.any(J_star < 1.0)
        p = rfl.fluid_mean_stress(J_star, kappa_f=ms.KAPPA_F_MMS, cavitation=True)
        assert np.allclose(c.pressure(X, t), p, rtol=1e-10, atol=1e-9)


def test_lower_pressure_is_the_numpy_lower_bound():
    """p = tr(sigma^c)/3 with sigma^c from the numpy WLC law (growth, cylindrical axes)."""
    c = case("axisymmetric", "lower")
    X = points("axisymmetric", 100, 4)
    t = 0.6
    _, F = jacobian(c, X, t)
    rc = np.broadcast_to(np.asarray(
        ms._numeric_field(c.fields["rho0_c"], ms.XA)(X), float), X.shape[1:])
    axes = np.broadcast_to(np.array([[1.0, 0, 0], [0, 0, 1], [0, 1, 0]]), F.shape)
    Pc = WLCCollagen().first_piola(F, rho0_c=rc, rho0_c_ini=np.full_like(rc, ms.RHO_INI),
                                   axes=axes)
    p = rfl.lower_bound_fluid_pressure(push_forward_stress(Pc, F))
    assert np.allclose(c.pressure(X, t), p, rtol=1e-9, atol=1e-9 * np.abs(p).max())


@pytest.mark.parametrize("geometry,fluid,time_dependent", [
    ("axisymmetric", "upper", False), ("3d", "upper", False),
    ("axisymmetric", "lower", True)])   # g(0) = q(0) = 1: the same problem at t = 0
def test_body_force_is_the_mechanics_mms(geometry, fluid, time_dependent):
    c = case(geometry, fluid, time_dependent)
    X = points(geometry, 50, 5)
    # the coupled case keeps _exact_fields' default 3 % mismatch (the mechanics studies'
    # is 10 %, ms._mismatch): the mechanics case with that mismatch
    b = ms.manufactured(geometry, fluid, mismatch=sp.Rational(3, 100)).body_force(X)
    assert np.allclose(c.body_force(X, 0.0), b, rtol=1e-12, atol=1e-12 * np.abs(b).max())
    if not time_dependent:   # and nothing depends on t
        assert np.allclose(c.body_force(X, 2.0), b, rtol=1e-12, atol=1e-12 * np.abs(b).max())
        assert np.allclose(c.rho0_f(X, 2.0), c.rho0_f(X, 0.0), rtol=1e-14)


def test_time_dependence_is_active():
    c = case("axisymmetric", "upper")
    X = points("axisymmetric", 50, 6)
    for f in (c.displacement, c.rho0_f, c.pressure, c.body_force):
        assert np.abs(f(X, 1.0) - f(X, 0.0)).max() > 1e-3 * np.abs(f(X, 0.0)).max()


@pytest.mark.parametrize("geometry", ["axisymmetric", "3d"])
def test_cavitated_fraction(geometry):
    """30-70 % of the domain (measure R dR dZ when axisymmetric) is cavitated, J^* > 1."""
    c = case(geometry, "upper")
    X = points(geometry, 4000, 7)
    w = X[0] if geometry == "axisymmetric" else np.ones(X.shape[1])
    for t in (0.0, 0.9, 2.5):
        J, _ = jacobian(c, X, t)
        cav = J * ms.RHO_INI / c.rho0_f(X, t) > 1.0
        frac = np.sum(w * cav) / np.sum(w)
        assert 0.3 < frac < 0.7, (t, frac)
        assert np.all(c.pressure(X, t)[cav] == 0.0) and np.all(c.pressure(X, t)[~cav] < 0)


@pytest.mark.parametrize("geometry", ["axisymmetric", "3d"])
def test_interface_source_is_the_flux_jump(geometry):
    """f_Gamma = (M^+ - M^-) . n on z = 1/2 (+: cavitated, n = GRAD s/|GRAD s|) from
    one-sided evaluations of the flux; 0 for the lower bound."""
    c = case(geometry, "upper")
    X = points(geometry, 30, 8)
    X[-1] = 0.5
    t, e = 0.4, 1e-9
    n = fd_grad(c.level_set, X, t)
    n /= np.linalg.norm(n, axis=0)
    jump = np.einsum("i...,i...->...", c.flux(X + e * n, t) - c.flux(X - e * n, t), n)
    fg = c.interface_source(X, t)
    assert np.all(fg < 0) and np.allclose(fg, jump, rtol=1e-6)
    if geometry == "axisymmetric":
        assert np.all(case("axisymmetric", "lower").interface_source(X, t) == 0.0)


def test_negative_control_flux_without_J():
    """M = D_f GRAD p (J dropped) changes the forcing by far more than the FD tolerance."""
    c = case("axisymmetric", "upper")
    X = points("axisymmetric", 200, 9, c, MARGIN)
    t = 0.5
    wrong = fd_forcing(c, X, t, flux=lambda Y, s: D_F_MMS["upper"] * c.grad_pressure(Y, s))
    f = c.fluid_forcing(X, t)
    assert np.abs(f - fd_forcing(c, X, t)).max() < FD_RTOL * np.abs(f).max()
    assert np.abs(f - wrong).max() > 1e3 * FD_RTOL * np.abs(f).max()
