"""SUPG tau: 1D P1 closed forms, limits, series, nodal exactness, small-dt behaviour."""

from __future__ import annotations

import mpmath
import numpy as np
import pytest

from reference.fem.spaces import interval_mesh, scalar_basis
from reference.transport import solute as so
from reference.transport import supg


def element_matrices_1d(h: float, a: float, D: float, order: int = 1, n: int = 4):
    """c, k, k~ of a uniform 1D mesh with constant a, D (via the production space)."""
    space = so.SoluteSpace(scalar_basis(interval_mesh(n, length=n * h), order), "1d")
    A = np.full((1,) + space.dx.shape, a)
    aG = np.einsum("ieq,nieq->neq", A, space.G)
    c = np.einsum("aeq,beq,eq->eab", space.N, aG, space.dx)
    k = np.einsum("aieq,bieq,eq->eab", space.G, space.G, D * space.dx)
    kt = np.einsum("aeq,beq,eq->eab", aG, aG, space.dx)
    return space, c, k, kt


@pytest.mark.parametrize("norm", ["2", "fro"])
@pytest.mark.parametrize("h,a,D", [(0.1, 1.0, 1e-3), (1e-3, 2.5, 1e-9), (0.5, -3.0, 10.0)])
def test_tezduyar_p1_closed_forms(norm, h, a, D):
    _, c, k, kt = element_matrices_1d(h, a, D)
    t1, t2, t3 = supg.tezduyar_tau_components(c=c, k=k, k_tilde=kt, dt=0.3, matrix_norm=norm)
    # the 1D P1 closed forms (register R50); rtol 1e-12: only round-off separates them
    np.testing.assert_allclose(t1, h / (2 * abs(a)), rtol=1e-12)
    np.testing.assert_allclose(t3, h**2 / (4 * D), rtol=1e-12)
    np.testing.assert_allclose(t2, 0.15, rtol=0)
    tau = supg.tezduyar_tau(c=c, k=k, k_tilde=kt, dt=0.3, matrix_norm=norm)
    np.testing.assert_allclose(tau, (t1**-2 + t2**-2 + t3**-2) ** -0.5, rtol=1e-14)


def test_tezduyar_closed_form_rejects_wrong_reynolds_number():
    """Negative control: Re_K = ||c||^2 / (||k|| ||k~||) (a plausible misreading) breaks
    tau_S3 = h^2 / (4D), and the same check detects it."""
    h, a, D = 0.1, 1.0, 1e-3
    _, c, k, kt = element_matrices_1d(h, a, D)
    n = lambda M: np.linalg.norm(M, 2, axis=(-2, -1))
    t1 = n(c) / n(kt)
    wrong_t3 = t1 * n(c) ** 2 / (n(k) * n(kt))
    assert not np.allclose(wrong_t3, h**2 / (4 * D), rtol=1e-6)


def test_tau_small_dt_is_dt_over_two():
    """As dt -> 0 the transient limit dominates: tau / (dt/2) -> 1 (both tau kinds)."""
    h, a, D = 0.05, 1.0, 1e-4
    _, c, k, kt = element_matrices_1d(h, a, D)
    for dt in (1e-8, 1e-6):
        tau = supg.tezduyar_tau(c=c, k=k, k_tilde=kt, dt=dt)
        # relative deviation ~ (dt/2 / tau_S1)^2 / 2 < 1e-9 at these dt
        np.testing.assert_allclose(tau / (dt / 2), 1.0, rtol=1e-8)
    tau_big = supg.tezduyar_tau(c=c, k=k, k_tilde=kt, dt=1e8)
    tau_steady = supg.tezduyar_tau(c=c, k=k, k_tilde=kt, dt=np.inf)
    np.testing.assert_allclose(tau_big, tau_steady, rtol=1e-15)


def test_brooks_hughes_limits_and_series():
    h = 0.1
    # advective limit D -> 0 and diffusive limit a -> 0
    np.testing.assert_allclose(supg.brooks_hughes_tau(a_norm=2.0, h=h, D=0.0), h / 4.0, rtol=0)
    np.testing.assert_allclose(supg.brooks_hughes_tau(a_norm=0.0, h=h, D=0.5),
                               h**2 / (12 * 0.5), rtol=1e-15)
    # xi(Pe) against 40-digit mpmath on both sides of the series switch at 0.1; rtol
    # 2e-13: the closed form just above the switch loses ~3/Pe^2 = 300 ulps (docstring)
    Pe = np.array([1e-12, 1e-6, 1e-3, 1e-2, 0.0999, 0.1, 0.1001, 0.3, 1.0, 30.0, 400.0, 1e6])
    mpmath.mp.dps = 40
    ref = np.array([float(mpmath.coth(mpmath.mpf(p)) - 1 / mpmath.mpf(p)) for p in Pe])
    np.testing.assert_allclose(supg.coth_minus_inverse(Pe), ref, rtol=2e-13)


def test_brooks_hughes_series_switch_needed():
    """Negative control: the closed form without the series loses the value near 0."""
    Pe = 1e-9
    naive = 1.0 / np.tanh(Pe) - 1.0 / Pe
    assert abs(naive - Pe / 3) / (Pe / 3) > 1e-3
    assert abs(supg.coth_minus_inverse(np.array([Pe]))[0] - Pe / 3) / (Pe / 3) < 1e-14


def _layer_problem(n, Pe_h, tau):
    """-D u'' + a u' = 0 on (0, 1), u(0) = 0, u(1) = 1, P1, n elements."""
    a, h = 1.0, 1.0 / n
    D = a * h / (2 * Pe_h)
    space = so.SoluteSpace(scalar_basis(interval_mesh(n), 1), "1d")
    fl = so.uniform_flow(space.dx.shape, 1, velocity=[a])
    p = so.SoluteProblem(space=space, D=D, fluid=lambda t: fl, dirichlet_dofs=[0, n],
                         dirichlet_values=lambda t: np.array([0.0, 1.0]), tau=tau,
                         check_sign=False)
    u, _ = p.solve_steady()
    x = space.basis.doflocs[0]
    Pe = a / D
    exact = (np.exp(Pe * (x - 1)) - np.exp(-Pe)) / (1 - np.exp(-Pe))
    return u, exact


@pytest.mark.parametrize("Pe_h", [0.1, 1.0, 7.0, 1e3])
def test_brooks_hughes_p1_nodally_exact(Pe_h):
    u, exact = _layer_problem(16, Pe_h, "brooks-hughes")
    # 1e-11: a few hundred ulps of the banded-free sparse LU at 17 dofs
    assert np.max(np.abs(u[np.argsort(np.arange(u.size))] - exact)) < 1e-11


def test_nodal_exactness_check_rejects_tezduyar_and_galerkin():
    """Negative control for the nodal-exactness check: the element-matrix tau (r = 2
    combination) and Galerkin are not nodally exact at Pe_h = 1."""
    for tau in ("tezduyar", "none"):
        u, exact = _layer_problem(16, 1.0, tau)
        assert np.max(np.abs(u - exact)) > 1e-4


def test_streamline_length_1d_p1_is_h():
    space = so.SoluteSpace(scalar_basis(interval_mesh(5, length=2.0), 1), "1d")
    h = supg.streamline_length(a=np.moveaxis(np.full((1,) + space.dx.shape, -3.0), 0, -1),
                               grad_N=np.moveaxis(space.G, (0, 1), (-2, -1)))
    np.testing.assert_allclose(h, 0.4, rtol=1e-14)


def test_tau_bad_input():
    with pytest.raises(ValueError, match="D"):
        supg.brooks_hughes_tau(a_norm=1.0, h=0.1, D=-1.0)
    with pytest.raises(ValueError, match="both zero"):
        supg.brooks_hughes_tau(a_norm=0.0, h=0.1, D=0.0)
    with pytest.raises(ValueError, match="dt"):
        supg.tezduyar_tau(c=np.eye(2), k=np.eye(2), k_tilde=np.eye(2), dt=0.0)
    with pytest.raises(ValueError, match="matrix_norm"):
        supg.tezduyar_tau(c=np.eye(2), k=np.eye(2), k_tilde=np.eye(2), dt=1.0, matrix_norm="1")
    with pytest.raises(ValueError, match="h"):
        supg.brooks_hughes_tau(a_norm=1.0, h=0.0, D=1.0)
