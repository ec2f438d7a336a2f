"""The collagen network: worm-like-chain eight-chain energy ``(wlcmeq)``, its stresses and tangents.

Equations (paper labels)
------------------------
- ``(wlcmeq)``  W(F^e) = N k theta/(4A) (r^2/(2L) + L/(4(1 - r/L)) - r/4)
                        + (gamma/beta)(J^e^(-2 beta) - 1) + gamma 1:(C^e - 1)
                        - kappa ln(l_1^(a^2) l_2^(b^2) l_3^(c^2))
  with r = 1/2 sqrt(a^2 l_1^2 + b^2 l_2^2 + c^2 l_3^2), l_I^2 = N_I . C^e N_I,
  C^e = F^eT F^e, J^e = det F^e, and 1:(C^e - 1) = tr C^e - 3 (the double contraction
  with the identity).                                  -> :meth:`WormLikeChainNetwork.energy`
- section ``wlcm``  P^c = rho0^c d psi^c / d F^e      -> :meth:`WormLikeChainNetwork.first_piola`
  and, with respect to the total F through ``(isotropicgrowth)`` F^gc = (rho0^c/rho0^c_ini)^(1/3) 1,
  F^e = F F^gc^-1                                     -> :func:`collagen_first_piola`

Readings (``docs/readings``)
----------------------------
- R1: the printed log coefficient kappa = N k theta / (4 sqrt(2L/A)) (sqrt(2A/L)
  + 1/(4(1 - sqrt(2A/L))) - 1/4) does not make F^e = 1 stress free. The default is the
  coefficient that does, kappa = W_chain'(r0) / (4 r0), r0 = 1/2 sqrt(a^2 + b^2 + c^2);
  ``reference_coefficient="printed"`` selects the printed one.
- R2: the printed energy has no concentration dependence. Default
  ``scaling="mass-specific"``: psi^c = W / rho0^c_ini per unit mass, so the energy per
  reference volume is (rho0^c/rho0^c_ini) W(F^e), W being per unit intermediate volume;
  ``scaling="printed"`` uses W(F^e) per reference volume, whatever rho0^c.
- R20: the stretches l_I are taken along fixed material unit-cell axes N_I (the paper also
  calls them "principal stretch directions").
- R21: W(1) = W_chain(r0) != 0; :meth:`WormLikeChainNetwork.strain_energy` and
  :func:`collagen_mass_specific_energy` give the energy relative to F^e = 1.

Symbols -> names
----------------
F^e -> ``Fe``, C^e -> ``C``, J^e -> ``J``, l_I -> ``lam`` (I = 1, 2, 3), r -> ``r``,
N_I -> rows of ``axes``, a, b, c -> ``cell`` = (a, b, c), N k theta -> ``NkT``,
kappa (log coefficient) -> ``log_coefficient``, S = 2 dW/dC -> ``second_piola``,
CC = 4 d^2W/dC dC -> ``material_tangent``.

Units: N k theta, gamma, W and every stress and modulus in Pa (W per unit volume of the
intermediate, grown configuration); A, L, a, b, c in one common length unit (only ratios
enter with the stress-free coefficient, which has units Pa per length^2 so that kappa Z,
Z ~ length^2, is in Pa); beta dimensionless.

Shapes: ``Fe`` (..., 3, 3), ``axes`` (..., 3, 3) with rows N_1, N_2, N_3 (broadcast against
``Fe``; default the Cartesian basis, N_3 = e_z the tendon axis with the long side c),
energies (...,), stresses (..., 3, 3), tangents (..., 3, 3, 3, 3) with
``A[..., i, J, k, L] = dP_iJ / dFe_kL``.

Bad input raises ``ValueError``: a locked chain r >= L (naming r, L and the batch index),
J^e <= 0, non-finite Fe, non-orthonormal axes, non-positive concentrations.
"""

from __future__ import annotations

import math

import numpy as np

from reference import validation as check
from reference.parameters import TENDON, TissueParameters
from reference.registry import Equation

EQUATIONS = (
    Equation("wlcmeq", "WLC eight-chain network energy W(F^e) (stress-free log coefficient)",
             "WormLikeChainNetwork.energy", departs=True, reading="R1"),
    Equation("wlcmeq", "network first Piola P = dW/dF^e = F^e S, S = 2 dW/dC^e",
             "WormLikeChainNetwork.first_piola", departs=True, reading="R1"),
    Equation("wlcmeq", "network tangent dP/dF^e = 1 (x) S + F^e F^e : CC",
             "WormLikeChainNetwork.tangent", departs=True, reading="R1"),
    Equation("wlcmeq", "network Cauchy stress sigma = P F^eT / J^e",
             "WormLikeChainNetwork.cauchy", departs=True, reading="R1"),
    Equation("wlcmeq", "collagen energy per reference volume (rho0^c/rho0^c_ini) W(F^e)",
             "collagen_energy", departs=True, reading="R2"),
    Equation("wlcmeq", "collagen P^c = (rho0^c/rho0^c_ini) dW/dF^e F^gc^-T, F^e = F F^gc^-1",
             "collagen_first_piola", departs=True, reading="R2"),
    Equation("wlcmeq", "collagen tangent dP^c/dF", "collagen_tangent", departs=True,
             reading="R2"),
    Equation("wlcmeq", "collagen partial Cauchy stress sigma^c = P^c F^T / det F",
             "collagen_cauchy", departs=True, reading="R2"),
    Equation("wlcmeq", "network strain energy W(F^e) - W(1), zero at F^e = 1",
             "WormLikeChainNetwork.strain_energy", departs=True, reading="R21"),
    Equation("wlcmeq", "mass-specific collagen energy psi^c, relative to F^e = 1",
             "collagen_mass_specific_energy", departs=True, reading="R21"),
)

REFERENCE_COEFFICIENTS = ("stress-free", "printed")
SCALINGS = ("mass-specific", "printed")

_AXES_TOL = 1e-10  # rows of `axes` must be orthonormal to round-off of a normalised basis


# ---------------------------------------------------------------- validation helpers

def _axes(axes) -> np.ndarray:
    if axes is None:
        return np.eye(3)
    N = check.tensor("axes", axes)
    err = np.abs(N @ np.swapaxes(N, -1, -2) - np.eye(3))
    if err.max(initial=0.0) <= _AXES_TOL:          # the common case, one reduction
        return N
    err = err.max(axis=(-2, -1))
    bad = err > _AXES_TOL
    if bad.any():
        raise ValueError(f"'axes' rows must be orthonormal unit vectors N_1, N_2, N_3; "
                         f"|N N^T - 1| = {err[check.first_bad(bad)]:.3g} "
                         f"at batch index {check.first_bad(bad)}")
    return N


# ---------------------------------------------------------------- helpers of the tangent

def _inverse_symmetric(C: np.ndarray) -> np.ndarray:
    """C^-1 of symmetric (..., 3, 3) by cofactors, C^-1 = cof C / det C (symmetric by
    construction; 5-10x faster than np.linalg.inv on batches of 3 x 3, equal to round-off
    for the positive definite C = F^T F of an admissible state)."""
    a, b, c = C[..., 0, 0], C[..., 0, 1], C[..., 0, 2]
    d, e, f = C[..., 1, 1], C[..., 1, 2], C[..., 2, 2]
    cof = np.empty(np.shape(C))
    cof[..., 0, 0] = d * f - e * e
    cof[..., 0, 1] = cof[..., 1, 0] = c * e - b * f
    cof[..., 0, 2] = cof[..., 2, 0] = b * e - c * d
    cof[..., 1, 1] = a * f - c * c
    cof[..., 1, 2] = cof[..., 2, 1] = b * c - a * e
    cof[..., 2, 2] = a * d - b * b
    det = a * cof[..., 0, 0] + b * cof[..., 0, 1] + c * cof[..., 0, 2]
    return cof / det[..., None, None]


_i, _J, _k, _L = np.meshgrid(*(range(3),) * 4, indexing="ij")
# 0/1 matrices gathering a (..., 9) tensor a_xY into a_iL and a_kJ at the slots iJkL
_GATHER_iL = np.eye(9)[(3 * _i + _L).ravel()].T                     # (9, 81)
_GATHER_kJ = np.eye(9)[(3 * _k + _J).ravel()].T


def _swap_outer(a9: np.ndarray, b9: np.ndarray) -> np.ndarray:
    """T[..., iJ, kL] = a_iL b_kJ for (..., 9) tensors, (..., 9, 9).

    By two gathers as matrix products (contiguous, one BLAS call each) instead of a
    transposed broadcast, which numpy runs with inner loops of length 3 (3-5x slower).
    """
    return ((a9 @ _GATHER_iL) * (b9 @ _GATHER_kJ)).reshape(a9.shape[:-1] + (9, 9))


# ---------------------------------------------------------------- the network law

class WormLikeChainNetwork:
    """The anisotropic WLC eight-chain network of ``(wlcmeq)``, a hyperelastic law W(F^e).

    Parameters
    ----------
    params : material parameters (Table ``parameters``): N, theta, k_B, A, L, a, b, c,
        gamma (Pa), beta.
    reference_coefficient : ``"stress-free"`` (default, register R1): the log coefficient
        kappa = W_chain'(r0) / (4 r0) that makes F^e = 1 stress free; ``"printed"``: the
        printed N k theta / (4 sqrt(2L/A)) (sqrt(2A/L) + 1/(4(1 - sqrt(2A/L))) - 1/4).

    Notes
    -----
    With l_I^2 = N_I . C N_I, M_I = N_I (x) N_I, r^2 = 1/4 sum_I a_I^2 l_I^2 and
    dr/dC = sum_I a_I^2 / (8 r) M_I,

        S = 2 dW/dC = sum_I a_I^2 (W_chain'(r)/(4 r) - kappa / l_I^2) M_I
                      - 2 gamma J^(-2 beta) C^-1 + 2 gamma 1,

    so at C = 1 the bulk pair cancels (-2 gamma 1 + 2 gamma 1) and S = 0 iff
    kappa = W_chain'(r0) / (4 r0).
    """

    def __init__(self, params: TissueParameters = TENDON, *,
                 reference_coefficient: str = "stress-free") -> None:
        if not isinstance(params, TissueParameters):
            raise TypeError(f"'params' must be a TissueParameters, got {type(params)!r}")
        if reference_coefficient not in REFERENCE_COEFFICIENTS:
            raise ValueError(f"'reference_coefficient' must be one of {REFERENCE_COEFFICIENTS},"
                             f" got {reference_coefficient!r}")
        self.params = params
        self.reference_coefficient = reference_coefficient

    def __repr__(self) -> str:
        return (f"WormLikeChainNetwork(reference_coefficient={self.reference_coefficient!r}, "
                f"log_coefficient={self.log_coefficient:.6g})")

    # -- scalar pieces --------------------------------------------------------

    @property
    def NkT(self) -> float:
        """N k theta, Pa."""
        return self.params.NkT

    @property
    def cell(self) -> np.ndarray:
        """Unit-cell sides (a, b, c) along N_1, N_2, N_3 (length unit of A, L)."""
        p = self.params
        return np.array([p.a, p.b, p.c])

    @property
    def r0(self) -> float:
        """Reference chain length r0 = 1/2 sqrt(a^2 + b^2 + c^2)."""
        return self.params.r0

    def _chain_argument(self, r) -> np.ndarray:
        """``r`` as a float array with 0 < r < L, else ``ValueError`` naming r, L, the index."""
        r = check.positive("r", r)
        L = self.params.L
        bad = r >= L
        if bad.any():
            i = check.first_bad(bad)
            raise ValueError(f"chain length r = {float(r[i]):.6g} >= contour length "
                             f"L = {L:.6g} at index {i}: the chain is locked")
        return r

    def chain_energy(self, r) -> np.ndarray:
        """WLC chain energy W_chain(r) = N k theta/(4A) (r^2/(2L) + L/(4(1 - r/L)) - r/4), Pa.

        r : (...,) chain length, 0 < r < L (``ValueError`` otherwise, never inf or a
        negative energy beyond locking).
        """
        p = self.params
        r = self._chain_argument(r)
        return self.NkT / (4 * p.A) * (r**2 / (2 * p.L) + p.L / (4 * (1 - r / p.L)) - r / 4)

    def chain_force(self, r) -> np.ndarray:
        """dW_chain/dr = N k theta/(4A) (r/L + 1/(4(1 - r/L)^2) - 1/4), Pa per length; 0 < r < L."""
        p = self.params
        r = self._chain_argument(r)
        return self.NkT / (4 * p.A) * (r / p.L + 1 / (4 * (1 - r / p.L) ** 2) - 0.25)

    def chain_stiffness(self, r) -> np.ndarray:
        """d^2W_chain/dr^2 = N k theta/(4A) (1/L + 1/(2L (1 - r/L)^3)), Pa/length^2; 0 < r < L."""
        p = self.params
        r = self._chain_argument(r)
        return self.NkT / (4 * p.A) * (1 / p.L + 1 / (2 * p.L * (1 - r / p.L) ** 3))

    @property
    def stress_free_log_coefficient(self) -> float:
        """kappa_0 = W_chain'(r0) / (4 r0), Pa per length^2: makes F^e = 1 stress free (R1)."""
        return float(self.chain_force(self.r0)) / (4 * self.r0)

    @property
    def printed_log_coefficient(self) -> float:
        """The printed kappa = N k theta/(4 sqrt(2L/A)) (sqrt(2A/L) + 1/(4(1-sqrt(2A/L))) - 1/4)."""
        p = self.params
        x = math.sqrt(2 * p.A / p.L)
        if x == 1.0:
            raise ValueError("parameters 'A', 'L': sqrt(2A/L) = 1 makes the printed log "
                             "coefficient singular")
        return self.NkT / (4 * math.sqrt(2 * p.L / p.A)) * (x + 1 / (4 * (1 - x)) - 0.25)

    @property
    def log_coefficient(self) -> float:
        """The coefficient kappa of Z = ln(l_1^(a^2) l_2^(b^2) l_3^(c^2)) in use."""
        if self.reference_coefficient == "printed":
            return self.printed_log_coefficient
        return self.stress_free_log_coefficient

    # -- kinematic invariants -------------------------------------------------

    def _invariants(self, Fe, axes):
        """C, J, l_I^2, M_I, r for validated input; raises on J <= 0 or r >= L."""
        Fe = check.tensor("Fe", Fe)
        N = _axes(axes)
        J = np.linalg.det(Fe)
        bad = J <= 0.0
        if bad.any():
            i = check.first_bad(bad)
            raise ValueError(f"J^e = det Fe must be > 0, got {J[i]!r} "
                             f"at batch index {i}")
        C = np.swapaxes(Fe, -1, -2) @ Fe
        N = np.broadcast_to(N, np.broadcast_shapes(N.shape, C.shape))
        C = np.broadcast_to(C, N.shape)
        J = np.broadcast_to(J, N.shape[:-2])
        M = N[..., :, :, None] * N[..., :, None, :]            # M[..., I] = N_I (x) N_I
        lam2 = np.einsum("...Ij,...jk,...Ik->...I", N, C, N)   # l_I^2
        r = 0.5 * np.sqrt(np.einsum("I,...I->...", self.cell**2, lam2))
        L = self.params.L
        bad = r >= L
        if bad.any():
            i = check.first_bad(bad)
            lam = np.sqrt(lam2[i])
            raise ValueError(
                f"stretch beyond locking: chain length r = {r[i]:.6g} >= "
                f"contour length L = {L:.6g} at batch index {i} (stretches along N_1, N_2, "
                f"N_3: {lam[0]:.6g}, {lam[1]:.6g}, {lam[2]:.6g})")
        return C, J, lam2, M, r

    def chain_length(self, Fe, axes=None) -> np.ndarray:
        """End-to-end chain length r = 1/2 sqrt(a^2 l_1^2 + b^2 l_2^2 + c^2 l_3^2), (...,).

        Raises ``ValueError`` if r >= L (the chain is locked) or J^e <= 0.
        """
        return self._invariants(Fe, axes)[4]

    def chain_stretch_ratio(self, Fe, axes=None) -> np.ndarray:
        """The chain's fraction of its contour length, r / L, (...,): a diagnostic.

        r = 1/2 sqrt(a^2 l_1^2 + b^2 l_2^2 + c^2 l_3^2) as in :meth:`chain_length`, but
        without the locking check: r / L >= 1 at a locked or inadmissible state is
        returned, not raised, so that a failed solve can report how close to locking it
        was and where. Fe (..., 3, 3) finite; axes as everywhere in this module.
        """
        Fe = check.tensor("Fe", Fe)
        N = _axes(axes)
        C = np.swapaxes(Fe, -1, -2) @ Fe
        lam2 = np.einsum("...Ij,...jk,...Ik->...I", N, C, N)
        return 0.5 * np.sqrt(np.einsum("I,...I->...", self.cell**2, lam2)) / self.params.L

    def stretches(self, Fe, axes=None) -> np.ndarray:
        """Stretches along the unit-cell axes l_I = sqrt(N_I . C^e N_I), (..., 3)."""
        return np.sqrt(self._invariants(Fe, axes)[2])

    # -- energy, stresses, tangents -------------------------------------------

    def energy(self, Fe, axes=None) -> np.ndarray:
        """Network energy W(F^e) of ``(wlcmeq)``, Pa per unit intermediate volume, (...,).

        W = W_chain(r) + (gamma/beta)(J^(-2 beta) - 1) + gamma (tr C - 3)
            - kappa sum_I a_I^2 ln l_I.
        """
        C, J, lam2, _M, r = self._invariants(Fe, axes)
        p = self.params
        bulk = p.gamma / p.beta * (J ** (-2 * p.beta) - 1) + p.gamma * (np.trace(C, axis1=-2,
                                                                                axis2=-1) - 3)
        Z = 0.5 * np.einsum("I,...I->...", self.cell**2, np.log(lam2))
        return self.chain_energy(r) + bulk - self.log_coefficient * Z

    @property
    def reference_energy(self) -> float:
        """W at F^e = 1, = W_chain(r0), Pa (15.24 Pa for Table ``parameters``; register R21)."""
        return float(self.chain_energy(self.r0))

    def strain_energy(self, Fe, axes=None) -> np.ndarray:
        """Strain energy relative to the reference state, W(F^e) - W(1), Pa, (...,) (R21).

        Same stresses as :meth:`energy`; zero at F^e = 1, and with the stress-free coefficient
        positive near it (F^e = 1 is then a strict local minimum).
        """
        return self.energy(Fe, axes) - self.reference_energy

    def second_piola(self, Fe, axes=None) -> np.ndarray:
        """Second Piola stress S = 2 dW/dC^e, Pa, (..., 3, 3) (formula in the class notes)."""
        return self._second_piola(*self._invariants(Fe, axes))[0]

    def _second_piola(self, C, J, lam2, M, r, Cinv=None):
        """S from the invariants, with the pieces the tangent reuses: (S, C^-1, J^(-2 beta)).

        ``Cinv`` : C^-1 if already known (the tangent's, by cofactors); else
        ``np.linalg.inv(C)``, which keeps the stress bit-for-bit as it was.
        """
        p = self.params
        a2 = self.cell**2
        g = self.chain_force(r) / (4 * r)
        coef = a2 * (g[..., None] - self.log_coefficient / lam2)       # (..., I)
        Cinv = np.linalg.inv(C) if Cinv is None else Cinv
        Jb = J ** (-2 * p.beta)
        S = (np.einsum("...I,...Ijk->...jk", coef, M)
             - 2 * p.gamma * Jb[..., None, None] * Cinv
             + 2 * p.gamma * np.eye(3))
        return S, Cinv, Jb

    def material_tangent(self, Fe, axes=None) -> np.ndarray:
        """Material tangent CC = 2 dS/dC^e = 4 d^2W/dC dC, Pa, (..., 3, 3, 3, 3).

        CC = sum_IK a_I^2 a_K^2 g'(r)/(4 r) M_I (x) M_K + sum_I 2 kappa a_I^2 / l_I^4 M_I (x) M_I
             + 4 gamma beta J^(-2 beta) C^-1 (x) C^-1
             + 2 gamma J^(-2 beta) (C^-1_AC C^-1_BD + C^-1_AD C^-1_BC),
        g(r) = W_chain'(r)/(4 r), g'(r) = (r W_chain''(r) - W_chain'(r)) / (4 r^2).
        """
        C, J, lam2, M, r = self._invariants(Fe, axes)
        p = self.params
        a2 = self.cell**2
        dg = (r * self.chain_stiffness(r) - self.chain_force(r)) / (4 * r**2)
        Cinv = np.linalg.inv(C)
        Jb = J[..., None, None, None, None] ** (-2 * p.beta)
        aM = np.einsum("I,...Ijk->...jk", a2, M)                       # sum_I a_I^2 M_I
        chain = (dg / (4 * r))[..., None, None, None, None] * (aM[..., :, :, None, None]
                                                              * aM[..., None, None, :, :])
        log = 2 * self.log_coefficient * np.einsum("...I,...Iab,...Icd->...abcd",
                                                   a2 / lam2**2, M, M)
        bulk = Jb * (4 * p.gamma * p.beta * np.einsum("...ab,...cd->...abcd", Cinv, Cinv)
                     + 2 * p.gamma * (np.einsum("...ac,...bd->...abcd", Cinv, Cinv)
                                      + np.einsum("...ad,...bc->...abcd", Cinv, Cinv)))
        return chain + log + bulk

    def first_piola(self, Fe, axes=None) -> np.ndarray:
        """First Piola stress P = dW/dF^e = F^e S, Pa, (..., 3, 3)."""
        Fe = check.tensor("Fe", Fe)
        return Fe @ self.second_piola(Fe, axes)

    def tangent(self, Fe, axes=None) -> np.ndarray:
        """Tangent A_iJkL = dP_iJ/dFe_kL = delta_ik S_JL + Fe_iM Fe_kN CC_MJNL, Pa, (...,3,3,3,3).

        Evaluated term by term of :meth:`material_tangent` (one pass over the invariants,
        no fourth-order contraction): with F^e C^-1 = F^e^-T =: m and F^e C^-1 F^eT = 1,

            A = delta_ik (S + 2 gamma J^(-2 beta) C^-1)_JL
                + g'(r)/(4 r) (F^e aM)_iJ (F^e aM)_kL + sum_I 2 kappa a_I^2 / l_I^4
                  (F^e M_I)_iJ (F^e M_I)_kL
                + 4 gamma beta J^(-2 beta) m_iJ m_kL + 2 gamma J^(-2 beta) m_iL m_kJ,

        aM = sum_I a_I^2 M_I; equal to the contraction with CC to round-off.
        """
        Fe = check.tensor("Fe", Fe)
        C, J, lam2, M, r = self._invariants(Fe, axes)
        S, Cinv, Jb = self._second_piola(C, J, lam2, M, r, _inverse_symmetric(C))
        p = self.params
        a2 = self.cell**2
        Fe = np.broadcast_to(Fe, C.shape)
        dg = (r * self.chain_stiffness(r) - self.chain_force(r)) / (4 * r**2)
        m = Fe @ Cinv                                                  # F^e^-T
        FM = Fe[..., None, :, :] @ M                                   # F^e M_I, (..., I, 3, 3)
        FaM = np.einsum("I,...Iij->...ij", a2, FM)
        sh = C.shape[:-2]
        two_g_Jb = 2 * p.gamma * Jb
        # the rank-one terms: A9 += sum_t c_t v_t (x) v_t = V^T diag(c) V, V (..., 5, 9)
        V = np.concatenate([FaM[..., None, :, :], FM, m[..., None, :, :]],
                           axis=-3).reshape(sh + (5, 9))
        c = np.stack([dg / (4 * r)] + [2 * self.log_coefficient * a2[n] / lam2[..., n] ** 2
                                       for n in range(3)] + [2 * p.beta * two_g_Jb], axis=-1)
        A = np.swapaxes(c[..., None] * V, -1, -2) @ V                  # (..., 9, 9)
        A += _swap_outer(two_g_Jb[..., None] * m.reshape(sh + (9,)), m.reshape(sh + (9,)))
        A = A.reshape(sh + (3, 3, 3, 3))
        X = S + two_g_Jb[..., None, None] * Cinv
        for i in range(3):
            A[..., i, :, i, :] += X
        return A

    def cauchy(self, Fe, axes=None) -> np.ndarray:
        """Cauchy stress sigma = P F^eT / J^e = F^e S F^eT / J^e, Pa, (..., 3, 3)."""
        Fe = check.tensor("Fe", Fe)
        S = self.second_piola(Fe, axes)
        J = np.linalg.det(Fe)[..., None, None]
        return Fe @ S @ np.swapaxes(Fe, -1, -2) / J

    # -- small-strain and limiting properties at F^e = 1 ----------------------

    @property
    def reference_stress(self) -> np.ndarray:
        """P = S = sigma at F^e = 1, Pa, (3, 3): zero for the stress-free coefficient (R1)."""
        return self.first_piola(np.eye(3))

    @property
    def voigt_stiffness(self) -> np.ndarray:
        """Small-strain stiffness at F^e = 1 in Voigt form, Pa, (6, 6).

        Order (11, 22, 33, 23, 13, 12) along the unit-cell axes, engineering shear strains:
        D[I, J] = CC_ijkl at C = 1. It is the linear-elastic stiffness only when F^e = 1 is
        stress free (the default coefficient).
        """
        CC = self.material_tangent(np.eye(3))
        pairs = ((0, 0), (1, 1), (2, 2), (1, 2), (0, 2), (0, 1))
        return np.array([[CC[i, j, k, l] for (k, l) in pairs] for (i, j) in pairs])

    @property
    def mandel_eigenvalues(self) -> np.ndarray:
        """Eigenvalues of the Mandel (tensorial) form of the stiffness at F^e = 1, Pa, (6,)."""
        w = np.array([1, 1, 1, math.sqrt(2), math.sqrt(2), math.sqrt(2)])
        return np.linalg.eigvalsh(self.voigt_stiffness * np.outer(w, w))

    @property
    def bulk_modulus_voigt(self) -> float:
        """Bulk modulus under pure dilatation, K_V = 1/9 sum_ij CC_iijj, Pa."""
        return float(self.voigt_stiffness[:3, :3].sum() / 9)

    @property
    def bulk_modulus_reuss(self) -> float:
        """Bulk modulus under hydrostatic stress, K_R = 1 / sum_ij (CC^-1)_iijj, Pa."""
        return float(1.0 / np.linalg.inv(self.voigt_stiffness)[:3, :3].sum())

    @property
    def shear_moduli(self) -> np.ndarray:
        """Small-strain shear moduli (G_23, G_13, G_12) = Voigt D44, D55, D66, Pa."""
        return np.diag(self.voigt_stiffness)[3:].copy()

    @property
    def young_moduli(self) -> np.ndarray:
        """Small-strain Young's moduli (E_1, E_2, E_3) = 1 / (D^-1)_ii, Pa."""
        return 1.0 / np.diag(np.linalg.inv(self.voigt_stiffness))[:3]

    @property
    def locking_stretches(self) -> dict[str, float]:
        """Stretches at which r = L (other stretches along the cell axes held at 1).

        ``uniaxial_N3``: l_3 with l_1 = l_2 = 1; ``uniaxial_N1``: l_1 with l_2 = l_3 = 1;
        ``equibiaxial_N1N2``: l_1 = l_2 with l_3 = 1; ``equibiaxial_N1N3``: l_1 = l_3 with
        l_2 = 1; ``volumetric``: l_1 = l_2 = l_3 = L / r0 (and ``volumetric_J`` its cube).
        """
        a, b, c = self.cell
        L2 = 4 * self.params.L ** 2
        out = {
            "uniaxial_N3": math.sqrt((L2 - a**2 - b**2) / c**2),
            "uniaxial_N1": math.sqrt((L2 - b**2 - c**2) / a**2),
            "equibiaxial_N1N2": math.sqrt((L2 - c**2) / (a**2 + b**2)),
            "equibiaxial_N1N3": math.sqrt((L2 - b**2) / (a**2 + c**2)),
            "volumetric": self.params.L / self.r0,
        }
        out["volumetric_J"] = out["volumetric"] ** 3
        return out


# ---------------------------------------------------------------- collagen with growth

def collagen_growth_ratio(rho0_c, rho0_c_ini) -> np.ndarray:
    """Growth volume ratio J^gc = det F^gc = rho0^c / rho0^c_ini, ``(isotropicgrowth)``, (...,)."""
    return check.positive("rho0_c", rho0_c) / check.positive("rho0_c_ini", rho0_c_ini)


def _split(F, rho0_c, rho0_c_ini, scaling):
    if scaling not in SCALINGS:
        raise ValueError(f"'scaling' must be one of {SCALINGS}, got {scaling!r}")
    F = check.tensor("F", F)
    Jg = collagen_growth_ratio(rho0_c, rho0_c_ini)
    g = np.cbrt(Jg)                                   # F^gc = g 1
    Fe = F / g[..., None, None]
    mass = Jg if scaling == "mass-specific" else np.ones_like(Jg)
    return Fe, g, mass


def collagen_chain_stretch_ratio(network: WormLikeChainNetwork, F, *, rho0_c, rho0_c_ini,
                                 axes=None) -> np.ndarray:
    """r / L of the network on F^e = F F^gc^-1 (``(isotropicgrowth)``), (...,): how close the
    chains are to locking at a total deformation F (a diagnostic; never raises for r >= L).

    Arguments as :func:`collagen_energy` (the energy scaling does not change F^e).
    """
    Fe, _g, _mass = _split(F, rho0_c, rho0_c_ini, "mass-specific")
    return network.chain_stretch_ratio(Fe, axes)


def collagen_energy(network: WormLikeChainNetwork, F, *, rho0_c, rho0_c_ini, axes=None,
                    scaling: str = "mass-specific") -> np.ndarray:
    """Collagen energy per reference volume rho0^c psi^c, Pa, (...,) (R2).

    ``"mass-specific"``: (rho0^c/rho0^c_ini) W(F F^gc^-1); ``"printed"``: W(F F^gc^-1).
    F^gc = (rho0^c/rho0^c_ini)^(1/3) 1 ``(isotropicgrowth)``.

    Parameters
    ----------
    network : the network law W.
    F : (..., 3, 3) total deformation gradient.
    rho0_c, rho0_c_ini : (...,) reference and initial collagen concentrations, kg/m^3, > 0.
    axes : (..., 3, 3) rows N_1, N_2, N_3 (default Cartesian).
    scaling : ``"mass-specific"`` (default) or ``"printed"``.
    """
    Fe, _g, mass = _split(F, rho0_c, rho0_c_ini, scaling)
    return mass * network.energy(Fe, axes)


def collagen_first_piola(network: WormLikeChainNetwork, F, *, rho0_c, rho0_c_ini, axes=None,
                         scaling: str = "mass-specific") -> np.ndarray:
    """Collagen first Piola stress w.r.t. the total F, P^c = d(rho0^c psi^c)/dF, Pa, (..., 3, 3).

    P^c = (rho0^c/rho0^c_ini) dW/dF^e F^gc^-T (``"mass-specific"``, R2), without the factor
    for ``"printed"``. Arguments as :func:`collagen_energy`.
    """
    Fe, g, mass = _split(F, rho0_c, rho0_c_ini, scaling)
    return (mass / g)[..., None, None] * network.first_piola(Fe, axes)


def collagen_tangent(network: WormLikeChainNetwork, F, *, rho0_c, rho0_c_ini, axes=None,
                     scaling: str = "mass-specific") -> np.ndarray:
    """Collagen tangent dP^c_iJ/dF_kL = (rho0^c/rho0^c_ini) g^-2 A_iJkL(F^e), Pa, (..., 3,3,3,3).

    g = (rho0^c/rho0^c_ini)^(1/3); A the network tangent. Arguments as :func:`collagen_energy`.
    """
    Fe, g, mass = _split(F, rho0_c, rho0_c_ini, scaling)
    A = network.tangent(Fe, axes)
    A *= (mass / g**2)[..., None, None, None, None]
    return A


def collagen_cauchy(network: WormLikeChainNetwork, F, *, rho0_c, rho0_c_ini, axes=None,
                    scaling: str = "mass-specific") -> np.ndarray:
    """Collagen partial Cauchy stress sigma^c = P^c F^T / det F, Pa, (..., 3, 3).

    With ``"mass-specific"`` it equals the network's sigma(F^e): growth leaves the Cauchy
    stress as a function of F^e unchanged (R2); ``"printed"`` divides it by rho0^c/rho0^c_ini.
    """
    F = check.tensor("F", F)
    P = collagen_first_piola(network, F, rho0_c=rho0_c, rho0_c_ini=rho0_c_ini, axes=axes,
                             scaling=scaling)
    return P @ np.swapaxes(F, -1, -2) / np.linalg.det(F)[..., None, None]


def collagen_mass_specific_energy(network: WormLikeChainNetwork, F, *, rho0_c, rho0_c_ini,
                                  axes=None, scaling: str = "mass-specific",
                                  relative: bool = True) -> np.ndarray:
    """Mass-specific collagen energy psi^c = (rho0^c psi^c) / rho0^c, J/kg, (...,) (R2, R21).

    ``"mass-specific"``: psi^c = W(F^e) / rho0^c_ini; ``"printed"``: W(F^e) / rho0^c.
    ``relative=True`` (default) uses W(F^e) - W(1), the strain energy that vanishes in the
    unloaded (grown) state, as a strain-energy-driven source ``(strainsrc)`` needs;
    ``relative=False`` the printed W, which is W_chain(r0) = 15.24 Pa at F^e = 1.
    Other arguments as :func:`collagen_energy`.
    """
    Fe, _g, mass = _split(F, rho0_c, rho0_c_ini, scaling)
    W = network.strain_energy(Fe, axes) if relative else network.energy(Fe, axes)
    return mass * W / check.positive("rho0_c", rho0_c)
