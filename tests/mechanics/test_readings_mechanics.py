"""Evidence for the mechanics readings R14 (lower bound) and R70 (unit-cell axes)."""

from __future__ import annotations

import numpy as np

from reference.collagen import WormLikeChainNetwork
from reference.mechanics import QuadratureFields, TissueModel, WLCCollagen
from reference.mechanics.kinematics import unit_cell_axes
from reference.tensor import rotation

FIELDS = QuadratureFields(rho0_c=550.0, rho0_c_ini=500.0, rho0_f=500.0, rho0_f_sat=500.0)


def test_R14_lower_bound_total_stress_is_collagen_plus_its_mean():
    """sigma = sigma^c + tr(sigma^c)/3 1, sigma^f = p^f 1, p^f = tr(sigma^c)/3 (R14)."""
    F = np.eye(3) + 0.05 * np.random.default_rng(11).standard_normal((6, 3, 3))
    d = TissueModel(WLCCollagen(), fluid="lower").partial_stresses(F, FIELDS)
    p_f = np.trace(d["sigma_c"], axis1=-2, axis2=-1) / 3
    assert np.allclose(d["sigma_f"], p_f[:, None, None] * np.eye(3), atol=1e-9)
    assert np.allclose(d["sigma"], d["sigma_c"] + d["sigma_f"], atol=1e-9)


def _mean_stress_slope(model, h=1e-6):
    """d(tr sigma/3)/dJ under a pure dilation F = J^(1/3) 1 at F = 1 (a bulk modulus)."""
    def mean(J):
        F = np.cbrt(J) * np.eye(3)
        s = model.partial_stresses(F[None], QuadratureFields(500.0, 500.0, 500.0, 500.0))
        return np.trace(s["sigma"][0]) / 3
    return (mean(1 + h) - mean(1 - h)) / (2 * h)


class OppositeSign(TissueModel):
    """sigma^f = -tr(sigma^c)/3 1 (p^f read as a compression-positive pressure): control."""

    def first_piola(self, F, fields):
        P_c = self._c(F, fields, "first_piola")
        s = np.einsum("...ij,...ij->...", P_c, F) / 3.0
        return P_c - s[..., None, None] * np.swapaxes(np.linalg.inv(F), -1, -2)


def test_R14_sign_reading_doubles_the_bulk_modulus_the_other_sign_removes_it():
    """Tension-positive p^f: total bulk modulus 2 K^c. Compression-positive reading: the
    total stress is deviatoric, zero bulk modulus, no unique solution under confinement."""
    K_c = WormLikeChainNetwork().bulk_modulus_voigt
    K_lower = _mean_stress_slope(TissueModel(WLCCollagen(), fluid="lower"))
    K_none = _mean_stress_slope(TissueModel(WLCCollagen(), fluid="none"))
    K_opp = _mean_stress_slope(OppositeSign(WLCCollagen(), fluid="lower"))
    assert np.isclose(K_none, K_c, rtol=1e-5)
    assert np.isclose(K_lower, 2 * K_c, rtol=1e-5)
    assert abs(K_opp) < 1e-6 * K_c


def test_R14_lower_bound_does_not_see_kappa_f():
    F = np.eye(3) + 0.05 * np.random.default_rng(12).standard_normal((4, 3, 3))
    a = TissueModel(WLCCollagen(), fluid="lower", kappa_f=1e9).first_piola(F, FIELDS)
    b = TissueModel(WLCCollagen(), fluid="lower", kappa_f=1e3).first_piola(F, FIELDS)
    assert np.array_equal(a, b)


def _axisymmetric_F_at(phi, lam=(0.97, 1.03, 1.05)):
    """F = Q diag(l_r, l_theta, l_z) Q^T in Cartesian components at azimuth phi."""
    Q = rotation(np.array([0.0, 0.0, 1.0]), phi)
    return Q @ np.diag(lam) @ Q.T


def test_R70_cylindrical_axes_keep_an_axisymmetric_state_axisymmetric():
    """WLC energy of the same axisymmetric deformation at 12 azimuths: constant with
    cylindrical axes (N_1 = e_r, N_2 = e_theta), varying with Cartesian axes (the log term
    ln(l_1^a^2 l_2^b^2 l_3^c^2) is not invariant under a rotation of N_1, N_2 even for a = b).
    So 3D runs must use cylindrical axes to agree with the axisymmetric ones."""
    net = WormLikeChainNetwork()
    phis = np.linspace(0, np.pi, 12, endpoint=False)
    F = np.stack([_axisymmetric_F_at(p) for p in phis])
    X = np.stack([np.cos(phis), np.sin(phis), np.zeros_like(phis)])
    W_cyl = net.energy(F, unit_cell_axes(X, "3d", "cylindrical"))
    W_cart = net.energy(F, unit_cell_axes(X, "3d", "cartesian"))
    assert np.ptp(W_cyl) < 1e-12 * np.abs(W_cyl).max()
    assert np.ptp(W_cart) > 1e-3 * np.abs(W_cart).max()
