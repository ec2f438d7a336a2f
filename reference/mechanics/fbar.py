"""The weak form of the summed balance per element, plain and F-bar (projected dilatation).

Weak form (reference configuration, ``(linearmombalance)`` summed, quasi-static):

    G(u; v) = int_Omega0 P(F) : dF[v] dV - int_Omega0 b0 . v dV - int_Gamma T . v dA = 0,

dF[v] = GRAD v (3D; axisymmetric adds v_r / R in the hoop slot, dV = R dR dZ).

F-bar (the non-linear projection method of Simo, Taylor & Pister 1985 that the paper cites):
on each element the dilatation is replaced by its L2 projection onto a small space Q_e,

    theta = Pi_e[J],  Fbar = (theta / J)^(1/3) F,
    G(u; v) = d/du [ int W(Fbar(u)) dV ] . v        (variational; symmetric tangent),

with Q_e = span{1} for Q1 (the element-mean dilatation) and Q_e = span{1, X - X_e}
(linear, discontinuous) for Q2. ``plain`` is the same with theta = J (Fbar = F).

Everything is written at the quadrature points p of one element in F-space: the residual
is R_m = sum_p S_p : B_p[m], B_p[m] = dF_p / dU_m, with the "effective stress"

    S_p = w_p phi_p Pbar_p + (J_p D_p - sig_p) F_p^-T,
    phi_p = (theta_p / J_p)^(1/3),  sig_p = w_p (Pbar_p : Fbar_p) / 3,
    D_p = sum_q sig_q Pm_qp / theta_q,                theta_p = sum_q Pm_pq J_q,

and the consistent tangent dS_p / dF_r is a block-diagonal part plus three rank-one
couplings between quadrature points (see :func:`element_stress_and_tangent`; derived by
hand and checked against finite differences of the assembled residual in the tests).
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from reference.mechanics.tissue import QuadratureFields
from reference.tensor import cofactor_and_det

FORMULATIONS = ("fbar", "plain")


def projection_operator(phi: np.ndarray, w: np.ndarray) -> np.ndarray:
    """Element L2 projector onto span{phi_m}, as a matrix over quadrature points.

    Pm[e, p, q] = sum_mn phi[e, p, m] (M^-1)[e, m, n] phi[e, q, n] w[e, q],
    M[e] = sum_q w phi phi^T. ``phi`` (e, q, n_modes), ``w`` (e, q) quadrature weights
    (times R when axisymmetric). Returns (e, q, q).
    """
    M = np.einsum("eqm,eqn,eq->emn", phi, phi, w)
    Minv_phiT = np.linalg.solve(M, np.swapaxes(phi, 1, 2))       # (e, m, q)
    return np.einsum("epm,emq,eq->epq", phi, Minv_phiT, w)


def projected_dilatation(J: np.ndarray, Pm: np.ndarray) -> np.ndarray:
    """theta_p = sum_q Pm[e, p, q] J[e, q], the projected dilatation (e, q)."""
    return np.einsum("epq,eq->ep", Pm, J)


@dataclass
class ElementTangent:
    """dS_p/dF_r = delta_pr diag[p] + sum_t left_t[p] (x) right_t[r] * coupling_t[p, r].

    diag (e, q, 9, 9); each low-rank term is (left (e, q, 9), coupling (e, q, q),
    right (e, q, 9)). 9 = flattened (i, J).
    """

    diag: np.ndarray
    lowrank: list[tuple[np.ndarray, np.ndarray, np.ndarray]] = field(default_factory=list)

    def dense(self) -> np.ndarray:
        """The full (e, q, 9, q, 9) array (for tests)."""
        e, q = self.diag.shape[:2]
        K = np.zeros((e, q, 9, q, 9))
        idx = np.arange(q)
        K[:, idx, :, idx, :] = np.moveaxis(self.diag, 1, 0)
        for L, C, R in self.lowrank:
            K += np.einsum("epx,epr,ery->epxry", L, C, R)
        return K


def element_stress_and_tangent(F: np.ndarray, w: np.ndarray, model, fields: QuadratureFields,
                               *, Pm: np.ndarray | None = None, tangent: bool = True
                               ) -> tuple[np.ndarray, ElementTangent | None]:
    """Effective stress S (e, q, 3, 3) and its tangent dS/dF over one batch of elements.

    Parameters
    ----------
    F : (e, q, 3, 3) deformation gradient at the quadrature points.
    w : (e, q) quadrature weight times the measure (R for axisymmetric), m^3 (or m^2).
    model : an object with ``first_piola(F, fields)``, ``tangent(F, fields)``
        (:class:`reference.mechanics.tissue.TissueModel`).
    Pm : (e, q, q) projector of :func:`projection_operator` for F-bar; ``None`` = plain.
    """
    if Pm is None:
        S = w[..., None, None] * model.first_piola(F, fields)
        if not tangent:
            return S, None
        A = model.tangent(F, fields).reshape(F.shape[:-2] + (9, 9))
        return S, ElementTangent(w[..., None, None] * A)

    m, J = _inverse_transpose_and_det(F)                    # F^-T, det F
    if np.any(J <= 0.0):
        raise ValueError("det F <= 0 at a quadrature point (element inverted)")
    theta = projected_dilatation(J, Pm)
    if np.any(theta <= 0.0):
        raise ValueError("projected dilatation theta <= 0 (element inverted)")
    phi = (theta / J) ** (1.0 / 3.0)
    Fb = phi[..., None, None] * F
    Pb = model.first_piola(Fb, fields)
    sig = w * np.einsum("eqij,eqij->eq", Pb, Fb) / 3.0
    D = np.einsum("eq,eqp->ep", sig / theta, Pm)
    S = (w * phi)[..., None, None] * Pb + (J * D - sig)[..., None, None] * m
    if not tangent:
        return S, None

    A = model.tangent(Fb, fields)                           # (e, q, 3, 3, 3, 3)
    sh = F.shape[:-2]
    A9 = A.reshape(sh + (9, 9))
    F9, Pb9, m9 = F.reshape(sh + (9,)), Pb.reshape(sh + (9,)), m.reshape(sh + (9,))
    Fb9 = Fb.reshape(sh + (9,))
    n9 = J[..., None] * m9                                  # dJ/dF = J F^-T
    beta = phi / 3.0
    alpha = phi[..., :, None] * Pm / (3.0 * theta[..., :, None])   # d phi_p/d F_r part
    a9 = (A9 @ F9[..., None])[..., 0]                       # A : F
    g9 = (Fb9[..., None, :] @ A9)[..., 0, :] + Pb9          # d(Pbar:Fbar)/dFbar
    gF = np.einsum("eqx,eqx->eq", g9, F9)
    zeta = (w / 3.0)[..., None] * (phi[..., None] * g9 - (gF * beta)[..., None] * m9)
    eta = w * gF / 3.0
    Gamma = Pm.transpose(0, 2, 1) @ ((eta / theta)[..., None] * alpha
                                     - (sig / theta**2)[..., None] * Pm)
    # diag = w phi^2 A - w beta (Pbar + phi A:F) (x) m + m (x) (D n - zeta)
    #        + (J D - sig) d(F^-T)/dF,  d(F^-T)_iJ/dF_kL = -m_iL m_kJ;
    # the two outer products as one (9 x 2)(2 x 9) product per point
    left = np.stack([-(w * beta)[..., None] * (Pb9 + phi[..., None] * a9), m9], axis=-2)
    right = np.stack([m9, D[..., None] * n9 - zeta], axis=-2)
    diag = (w * phi**2)[..., None, None] * A9
    diag += np.swapaxes(left, -1, -2) @ right
    diag -= _transposed_outer((J * D - sig)[..., None] * m9, m9)
    u9 = w[..., None] * (Pb9 + phi[..., None] * a9) - eta[..., None] * m9
    lowrank = [(u9, alpha, n9),
               (n9, np.swapaxes(Pm, 1, 2) / theta[:, None, :], zeta),
               (n9, Gamma, n9)]
    return S, ElementTangent(diag, lowrank)


def _inverse_transpose_and_det(F: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """(F^-T, det F) of (..., 3, 3) by cofactors, F^-T = cof F / det F
    (``reference.tensor.cofactor_and_det``). det F <= 0 gives a meaningless F^-T (the
    caller raises)."""
    cof, J = cofactor_and_det(F)
    with np.errstate(divide="ignore", invalid="ignore"):
        m = cof / J[..., None, None]
    return m, J


_i, _J, _k, _L = np.meshgrid(*(range(3),) * 4, indexing="ij")
_GATHER_iL = np.eye(9)[(3 * _i + _L).ravel()].T                     # (9, 81) 0/1
_GATHER_kJ = np.eye(9)[(3 * _k + _J).ravel()].T


def _transposed_outer(a9: np.ndarray, b9: np.ndarray) -> np.ndarray:
    """T[..., iJ, kL] = a_iL b_kJ for (..., 9) tensors, (..., 9, 9): two gathers as BLAS
    matrix products and one contiguous product (a transposed broadcast runs numpy inner
    loops of length 3, 3-5x slower)."""
    return ((a9 @ _GATHER_iL) * (b9 @ _GATHER_kJ)).reshape(a9.shape[:-1] + (9, 9))
