"""Total first Piola stress of the tissue, P = P^c + P^f, under the two coupling bounds.

Equations
---------
- ``(linearmombalance)`` summed over iota = c, f with ``(qrelation)``: the stress that
  enters the quasi-static balance DIV[P] + b0 = 0 is P = P^c + P^f.
- Collagen: P^c(F) = d W^c / dF of ``(wlcmeq)`` on F^e = F (F^gc)^-1,
  F^gc from ``(isotropicgrowth)`` (the collagen law owns both; see ``reference.collagen``).
- Upper bound (strain homogenisation, common F): P^f from F^ef of ``(cavitation)``,
  ``(Pf)`` (the fluid law owns it; see ``reference.fluid``).
- Lower bound ``(equalpr)`` (register R14): the fluid carries the solid's mean stress,
  sigma^f = p^f 1 with p^f = tr(sigma^c) / 3 (tension positive, the sign of sigma^f = h 1
  in ``(Pf)``), sigma^c = P^c F^T / J. Then sigma = sigma^c + tr(sigma^c)/3 1 and, pulled
  back with P = J sigma F^-T,

      P = P^c + s F^-T,   s = J tr(sigma^c) / 3 = (P^c : F) / 3,
      dP/dF = A^c + F^-T (x) (A^c^T : F + P^c) / 3 + s d(F^-T)/dF,
      d(F^-T)_iJ / dF_kL = -F^-1_Jk F^-1_Li.

Two additive options of the lower bound (defaults: the reading R14, bit-identical):

- ``lower_flux="fluid"`` (reading LB-c of the flux driver, register R93): the momentum
  balance keeps ``(equalpr)``, but the stress that drives the fluid flux is the fluid's own
  h(J^*) of ``(Pf)`` with ``(cavitation)``, J^* = det F rho0_sat / rho0^f (R3), as in the
  upper bound: the "pressure difference, induced by the concentration difference" of
  section ``swelling``. Default ``"mean-stress"``: p^f = tr(sigma^c)/3 (LB-a).
- ``lower_growth="product"`` (register R16, option "product"): the fluid content enters
  the collagen's kinematics through the fluid growth of ``(saturation)``,
  F^g = F^gc F^gf, F^gf = (rho0^f / rho0_sat)^(1/3) 1, so that the stress-free state
  swells with the fluid as with the collagen. With g_f = rho0^f / rho0_sat and the
  collagen law evaluated at the effective content rho0^c g_f (its growth ratio becomes
  J^gc g_f, its mass factor (rho0^c g_f / rho0^c_ini)^m, m the law's ``mass_exponent``):

      P^c = g_f^(-m) P^c_law(F; rho0^c g_f),   A^c = g_f^(-m) A^c_law(F; rho0^c g_f),
      dP^c/drho0^f = -(P^c + A^c : F) / (3 rho0^f),

  (the mass factor rho0^c / rho0^c_ini is the collagen's: the fluid adds no network), and
  dP^c/drho0^c keeps its form ((m - 1/3) P^c - A^c : F / 3) / rho0^c in these P^c, A^c.
  Default ``"collagen"``: F^g = F^gc, the fluid content does not enter (R14).

Units: stresses Pa, tangents Pa; F dimensionless; concentrations kg/m^3.
Shapes: F ``(..., 3, 3)``, P ``(..., 3, 3)``, A ``(..., 3, 3, 3, 3)`` with
A[..., i, J, k, L] = dP_iJ / dF_kL.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any, Protocol

import numpy as np

from reference.parameters import TENDON
from reference.tensor import inv, transpose

FLUID_MODELS = ("upper", "lower", "none")
LOWER_FLUXES = ("mean-stress", "fluid")
LOWER_GROWTHS = ("collagen", "product")


class CollagenLaw(Protocol):
    """Collagen partial stress w.r.t. the total F (growth inside)."""

    def first_piola(self, F: np.ndarray, *, rho0_c: Any, rho0_c_ini: Any,
                    axes: Any) -> np.ndarray: ...

    def tangent(self, F: np.ndarray, *, rho0_c: Any, rho0_c_ini: Any,
                axes: Any) -> np.ndarray: ...


class FluidLaw(Protocol):
    """Upper-bound fluid partial stress P^f(F) and its tangent."""

    def first_piola(self, F: np.ndarray, *, rho0_f: Any, rho0_f_sat: Any, kappa_f: float,
                    cavitation: bool) -> np.ndarray: ...

    def tangent(self, F: np.ndarray, *, rho0_f: Any, rho0_f_sat: Any, kappa_f: float,
                cavitation: bool) -> np.ndarray: ...


@dataclass(frozen=True)
class QuadratureFields:
    """The given concentrations and unit-cell axes at the quadrature points.

    rho0_c, rho0_c_ini, rho0_f, rho0_f_sat : (...,) kg/m^3 (reference configuration);
    axes : (..., 3, 3), rows N_1, N_2, N_3. All broadcast against the batch of F.
    """

    rho0_c: Any = 1.0
    rho0_c_ini: Any = 1.0
    rho0_f: Any = 1.0
    rho0_f_sat: Any = 1.0
    axes: Any = None

    def take(self, index) -> QuadratureFields:
        """The fields restricted to ``index`` of the leading (element) axis."""
        def pick(a):
            a = np.asarray(a) if a is not None else None
            return a if a is None or a.ndim == 0 else a[index]
        return QuadratureFields(pick(self.rho0_c), pick(self.rho0_c_ini), pick(self.rho0_f),
                                pick(self.rho0_f_sat), pick(self.axes))


class WLCCollagen:
    """The worm-like-chain network of ``(wlcmeq)`` with growth, from ``reference.collagen``."""

    def __init__(self, network=None, **options):
        from reference.collagen import WormLikeChainNetwork  # the collagen law (layer 1)

        self.network = network if network is not None else WormLikeChainNetwork(TENDON)
        self.options = options   # e.g. scaling=..., passed through

    def first_piola(self, F, *, rho0_c, rho0_c_ini, axes):
        from reference.collagen import collagen_first_piola
        return collagen_first_piola(self.network, F, rho0_c=rho0_c, rho0_c_ini=rho0_c_ini,
                                    axes=axes, **self.options)

    def tangent(self, F, *, rho0_c, rho0_c_ini, axes):
        from reference.collagen import collagen_tangent
        return collagen_tangent(self.network, F, rho0_c=rho0_c, rho0_c_ini=rho0_c_ini,
                                axes=axes, **self.options)

    @property
    def mass_exponent(self) -> int:
        """m in P^c = (rho0^c/rho0^c_ini)^(m - 1/3) P^(F F^gc^-1): 1 for the mass-specific
        energy (R2, default), 0 for the printed one."""
        return 0 if self.options.get("scaling", "mass-specific") == "printed" else 1


class PaperFluid:
    """The fluid partial stress of ``(Pf)`` with ``(cavitation)``, from ``reference.fluid``."""

    def first_piola(self, F, *, rho0_f, rho0_f_sat, kappa_f, cavitation):
        from reference.fluid import fluid_first_piola
        return fluid_first_piola(F, rho0_f=rho0_f, rho0_f_sat=rho0_f_sat, kappa_f=kappa_f,
                                 cavitation=cavitation)

    def tangent(self, F, *, rho0_f, rho0_f_sat, kappa_f, cavitation):
        from reference.fluid import fluid_tangent
        return fluid_tangent(F, rho0_f=rho0_f, rho0_f_sat=rho0_f_sat, kappa_f=kappa_f,
                             cavitation=cavitation)


def inverse_transpose_derivative(F: np.ndarray) -> np.ndarray:
    """d(F^-T)/dF: D[..., i, J, k, L] = -F^-1_Jk F^-1_Li, ``(..., 3, 3, 3, 3)``."""
    Fi = inv(F)
    return -np.einsum("...Jk,...Li->...iJkL", Fi, Fi)


def lower_bound_first_piola(P_c: np.ndarray, F: np.ndarray) -> np.ndarray:
    """Total first Piola stress of the lower bound ``(equalpr)``: P = P^c + (P^c:F/3) F^-T.

    Parameters
    ----------
    P_c : (..., 3, 3) collagen partial first Piola stress, Pa. F : (..., 3, 3).
    """
    s = np.einsum("...ij,...ij->...", P_c, F) / 3.0
    return P_c + s[..., None, None] * transpose(inv(F))


def lower_bound_tangent(P_c: np.ndarray, A_c: np.ndarray, F: np.ndarray) -> np.ndarray:
    """dP/dF of :func:`lower_bound_first_piola` (formula in the module docstring), Pa."""
    s = np.einsum("...ij,...ij->...", P_c, F) / 3.0
    ds = (np.einsum("...iJkL,...iJ->...kL", A_c, F) + P_c) / 3.0
    FiT = transpose(inv(F))
    return (A_c + np.einsum("...iJ,...kL->...iJkL", FiT, ds)
            + s[..., None, None, None, None] * inverse_transpose_derivative(F))


class TissueModel:
    """Total stress of the collagen-fluid mixture, P = P^c + P^f (module docstring).

    Parameters
    ----------
    collagen : a :class:`CollagenLaw` (default :class:`WLCCollagen`).
    fluid : ``"upper"`` (common F, ``(cavitation)``), ``"lower"`` (``(equalpr)``) or
        ``"none"`` (collagen alone).
    fluid_law : a :class:`FluidLaw` for the upper bound (default :class:`PaperFluid`).
    kappa_f : fluid bulk modulus, Pa (Table ``parameters``: 1 GPa).
    cavitation : apply the ``(cavitation)`` switch of F^ef (upper bound, and the lower
        bound's flux driver with ``lower_flux="fluid"``).
    lower_flux : lower bound only: ``"mean-stress"`` (LB-a, default) or ``"fluid"`` (LB-c),
        the stress that drives the fluid flux (module docstring).
    lower_growth : lower bound only: ``"collagen"`` (F^g = F^gc, default) or ``"product"``
        (F^g = F^gc F^gf, module docstring).
    """

    def __init__(self, collagen: CollagenLaw | None = None, *, fluid: str = "upper",
                 fluid_law: FluidLaw | None = None, kappa_f: float = TENDON.kappa_f,
                 cavitation: bool = True, lower_flux: str = "mean-stress",
                 lower_growth: str = "collagen"):
        if fluid not in FLUID_MODELS:
            raise ValueError(f"fluid must be one of {FLUID_MODELS}, got {fluid!r}")
        if lower_flux not in LOWER_FLUXES:
            raise ValueError(f"lower_flux must be one of {LOWER_FLUXES}, got {lower_flux!r}")
        if lower_growth not in LOWER_GROWTHS:
            raise ValueError(f"lower_growth must be one of {LOWER_GROWTHS}, "
                             f"got {lower_growth!r}")
        if fluid != "lower" and (lower_flux != "mean-stress" or lower_growth != "collagen"):
            raise ValueError(f"lower_flux and lower_growth are options of fluid='lower', "
                             f"got fluid={fluid!r}")
        if not (np.isfinite(kappa_f) and kappa_f > 0):
            raise ValueError(f"kappa_f must be finite and > 0, got {kappa_f!r}")
        self.collagen = collagen if collagen is not None else WLCCollagen()
        self.fluid = fluid
        self.fluid_law = fluid_law if fluid_law is not None or fluid != "upper" else PaperFluid()
        self.kappa_f = float(kappa_f)
        self.cavitation = bool(cavitation)
        self.lower_flux = lower_flux
        self.lower_growth = lower_growth

    @property
    def fluid_growth(self) -> bool:
        """Whether the fluid content enters the collagen's kinematics (``lower_growth``
        "product")."""
        return self.lower_growth == "product"

    def _mass_exponent(self) -> int:
        m = getattr(self.collagen, "mass_exponent", None)
        if m is None:
            raise NotImplementedError(f"{type(self.collagen).__name__} has no mass_exponent: "
                                      f"the growth derivatives of P^c are not known")
        return m

    def _c(self, F, f: QuadratureFields, what: str):
        law = getattr(self.collagen, what)
        if not self.fluid_growth:
            return law(F, rho0_c=f.rho0_c, rho0_c_ini=f.rho0_c_ini, axes=f.axes)
        g_f = np.asarray(f.rho0_f, dtype=float) / np.asarray(f.rho0_f_sat, dtype=float)
        out = law(F, rho0_c=np.asarray(f.rho0_c, dtype=float) * g_f,
                  rho0_c_ini=f.rho0_c_ini, axes=f.axes)
        scale = g_f ** (-self._mass_exponent())
        return out * np.reshape(scale, np.shape(scale) + (1,) * (out.ndim - np.ndim(scale)))

    def _collagen_fluid_derivative(self, F, f: QuadratureFields) -> np.ndarray:
        """dP^c/drho0^f = -(P^c + A^c : F) / (3 rho0^f) of the product growth (module
        docstring), (..., 3, 3)."""
        P_c = self._c(F, f, "first_piola")
        A_c = self._c(F, f, "tangent")
        rho = np.asarray(f.rho0_f, dtype=float)[..., None, None]
        return -(P_c + np.einsum("...iJkL,...kL->...iJ", A_c, F)) / (3.0 * rho)

    def _f(self, F, f: QuadratureFields, what: str):
        law = getattr(self.fluid_law, what)
        return law(F, rho0_f=f.rho0_f, rho0_f_sat=f.rho0_f_sat, kappa_f=self.kappa_f,
                   cavitation=self.cavitation)

    def first_piola(self, F: np.ndarray, fields: QuadratureFields) -> np.ndarray:
        """Total first Piola stress P(F), (..., 3, 3), Pa."""
        P_c = self._c(F, fields, "first_piola")
        if self.fluid == "upper":
            return P_c + self._f(F, fields, "first_piola")
        if self.fluid == "lower":
            return lower_bound_first_piola(P_c, F)
        return P_c

    def tangent(self, F: np.ndarray, fields: QuadratureFields) -> np.ndarray:
        """dP/dF, (..., 3, 3, 3, 3), Pa."""
        A_c = self._c(F, fields, "tangent")
        if self.fluid == "upper":
            return A_c + self._f(F, fields, "tangent")
        if self.fluid == "lower":
            return lower_bound_tangent(self._c(F, fields, "first_piola"), A_c, F)
        return A_c

    def fluid_content_derivative(self, F: np.ndarray, fields: QuadratureFields) -> np.ndarray:
        """dP/drho0^f at fixed F, (..., 3, 3), Pa m^3/kg: the coupling of the momentum
        balance to the fluid content (the block dR_u/drho0^f of the coupled problem).

        Upper bound: P^f = J h(J^*) F^-T with J^* = J rho0_f_sat / rho0^f (``(Pf)``,
        ``(saturation)``, ``(cavitation)``), so dP/drho0^f = -J h'(J^*) J^* / rho0^f F^-T
        (zero on the cavitated branch). Lower bound ``(equalpr)`` (R14) and collagen alone:
        zero, the stress does not depend on the fluid content; with ``lower_growth``
        "product" dP = dP^c + (dP^c : F / 3) F^-T, dP^c from the module docstring.
        """
        if self.fluid == "lower" and self.fluid_growth:
            dPc = self._collagen_fluid_derivative(F, fields)
            s = np.einsum("...ij,...ij->...", dPc, F) / 3.0
            return dPc + s[..., None, None] * transpose(inv(F))
        if self.fluid != "upper":
            return np.zeros(np.shape(F))
        from reference.fluid import fluid_mean_stress_derivative

        J = np.linalg.det(F)
        rho = np.asarray(fields.rho0_f, dtype=float)
        J_star = J * np.asarray(fields.rho0_f_sat, dtype=float) / rho
        dh = fluid_mean_stress_derivative(J_star, kappa_f=self.kappa_f,
                                          cavitation=self.cavitation)
        return (-J * dh * J_star / rho)[..., None, None] * transpose(inv(F))

    def collagen_content_derivative(self, F: np.ndarray, fields: QuadratureFields
                                    ) -> tuple[np.ndarray, np.ndarray]:
        """(dP/drho0^c, dp/drho0^c) at fixed F: the coupling of the momentum balance and of
        the driving fluid stress to the collagen content (growth, ``(isotropicgrowth)``).

        With P^c = (rho0^c/rho0^c_ini)^(m - 1/3) P^(F (rho0^c/rho0^c_ini)^(-1/3)) (m of the
        collagen law's ``mass_exponent``, R2), dP^c/drho0^c = ((m - 1/3) P^c
        - (1/3) A^c : F) / rho0^c, A^c = dP^c/dF. Upper bound: the fluid stress does not
        depend on rho0^c. Lower bound ``(equalpr)``: dP = dP^c + (dP^c : F / 3) F^-T and
        p = P^c : F / (3 J), so dp = dP^c : F / (3 J); with ``lower_flux`` "fluid" the
        driving stress is the fluid's h(J^*): dp = 0. Shapes (..., 3, 3) and (...,).
        """
        m = self._mass_exponent()
        P_c = self._c(F, fields, "first_piola")
        A_c = self._c(F, fields, "tangent")
        c = np.asarray(fields.rho0_c, dtype=float)[..., None, None]
        dPc = ((m - 1.0 / 3.0) * P_c - np.einsum("...iJkL,...kL->...iJ", A_c, F) / 3.0) / c
        s = np.einsum("...ij,...ij->...", dPc, F) / 3.0
        if self.fluid == "lower":
            dp = (np.zeros(s.shape) if self.lower_flux == "fluid" else s / np.linalg.det(F))
            return dPc + s[..., None, None] * transpose(inv(F)), dp
        return dPc, np.zeros(s.shape)

    def fluid_pressure(self, F: np.ndarray, fields: QuadratureFields
                       ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """The fluid stress that drives the flux of ``(fluidflux)``, with its derivatives.

        Returns (p, dp/dF (..., 3, 3), dp/drho0^f (...,)); p in Pa, tension positive
        (sigma^f = p 1).

        - Upper bound: p = h(J^*), J^* = det F rho0_f_sat / rho0^f, the fluid's own stress
          of ``(Pf)`` with ``(cavitation)`` (R3, R4): dp/dF = h' J^* F^-T,
          dp/drho0^f = -h' J^* / rho0^f.
        - Lower bound: p = tr(sigma^c) / 3, ``(equalpr)`` (R14, R31; the reading LB-a of the
          flux driver): with s = P^c : F / 3, p = s / J and
          dp/dF = (A^c^T : F + P^c) / (3 J) - p F^-T; it does not depend on rho0^f
          (with ``lower_growth`` "product": dp/drho0^f = (dP^c/drho0^f : F) / (3 J)).
        - Lower bound with ``lower_flux`` "fluid" (LB-c): the upper bound's h(J^*).
        """
        J = np.linalg.det(F)
        FiT = transpose(inv(F))
        if self.fluid == "upper" or (self.fluid == "lower" and self.lower_flux == "fluid"):
            from reference.fluid import fluid_mean_stress, fluid_mean_stress_derivative

            rho = np.asarray(fields.rho0_f, dtype=float)
            J_star = J * np.asarray(fields.rho0_f_sat, dtype=float) / rho
            kw = dict(kappa_f=self.kappa_f, cavitation=self.cavitation)
            h = fluid_mean_stress(J_star, **kw)
            dh = fluid_mean_stress_derivative(J_star, **kw)
            return h, (dh * J_star)[..., None, None] * FiT, -dh * J_star / rho
        if self.fluid == "lower":
            P_c = self._c(F, fields, "first_piola")
            A_c = self._c(F, fields, "tangent")
            p = np.einsum("...ij,...ij->...", P_c, F) / (3.0 * J)
            dp = ((np.einsum("...iJkL,...iJ->...kL", A_c, F) + P_c) / (3.0 * J)[..., None, None]
                  - p[..., None, None] * FiT)
            if self.fluid_growth:
                dPc = self._collagen_fluid_derivative(F, fields)
                return p, dp, np.einsum("...ij,...ij->...", dPc, F) / (3.0 * J)
            return p, dp, np.zeros(np.shape(J))
        raise ValueError("fluid='none' has no fluid pressure")

    def partial_stresses(self, F: np.ndarray, fields: QuadratureFields) -> dict[str, np.ndarray]:
        """P_c, P_f, P and the Cauchy stresses sigma_c, sigma_f, sigma = P F^T / J; J."""
        J = np.linalg.det(F)
        P_c = self._c(F, fields, "first_piola")
        P = self.first_piola(F, fields)
        P_f = P - P_c
        cauchy = lambda P_: P_ @ transpose(F) / J[..., None, None]
        return {"J": J, "P_c": P_c, "P_f": P_f, "P": P, "sigma_c": cauchy(P_c),
                "sigma_f": cauchy(P_f), "sigma": cauchy(P)}
