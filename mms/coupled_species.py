"""Manufactured solute and collagen on top of a manufactured mechanics-fluid solution.

The solute and collagen balances of ``reference.coupling.species`` (reference
configuration Omega_0, X = (R, Z) with the measure R dR dZ when axisymmetric):

- solute, current concentration rho^s: d(J rho^s)/dt = Pi^s - DIV M^s + f_s with
  M^s = -J D C^-1 GRAD rho^s + (J rho^s / rho0^f) M^f (``(massbalance1)`` pulled back from
  ``(massbalcurrsol)``, register R40's constant current-configuration D-bar);
- collagen: d rho0^c/dt = Pi^c + f_c;
- the reaction, per reference volume (the sources of ``(massbalance1)``), one of:
  :class:`MichaelisMentenMMS` ``(enzymekineticseq)`` (reading R7): Pi^s = J pi^s(rho^s),
  Pi^c = -Pi^s, pi^s from the twin :func:`mms.sources.michaelis_menten` (the default);
  :class:`StrainEnergyMMS` ``(strainsrc)`` (reading R8): Pi^c = k_psi [(rho0^c /
  rho0^c_ini)^(-m) psi_F - psi_F*], Pi^s = -Pi^c, from the twins
  :func:`mms.sources.strain_energy_source` and :func:`mms.collagen.collagen_mass_specific_energy`.

Why the two differ by J. ``(enzymekineticseq)`` is a law of the current concentration
rho^s per current volume (R7), so its rate is per current volume and enters the
reference balance as Pi = J pi (as ``reference.coupling.species.MichaelisMenten``).
``(strainsrc)`` is written in reference quantities -- rho0^c, rho0^c_ini and the
mass-specific psi_F -- for the Pi^c of ``(massbalance1)`` itself (section ``bomass``:
"the balance of mass ... in the reference configuration", d rho0^iota/dt = Pi^iota -
DIV M^iota), so its Pi^c is per reference volume and so is the donor's Pi^s = -Pi^c
(``(sourcebalance)`` pointwise in Omega_0), without a J: exactly what
``reference.coupling.species.StrainEnergy`` adds to the solute balance.

Given the exact u, rho0^f, M^f (and DIV M^f, to reuse a divergence already computed) of the
mechanics-fluid solution, :func:`species_forcing` returns f_s and f_c for chosen exact
rho^s(X, t), rho0^c(X, t); every derivative by ``sympy.diff``. Where M^f jumps across an
interface (the upper bound's cavitation front), the advective solute flux jumps by
(J rho^s / rho0^f) [[M^f . n]]: the weak form then needs the interface source
(J rho^s / rho0^f) f_Gamma, f_Gamma the fluid's (``mms.coupled``); ``advective_factor`` is
that factor.
"""

from __future__ import annotations

import functools
from collections.abc import Callable
from dataclasses import dataclass

import sympy as sp

import mms.collagen as mcol
import mms.sources as msrc
from mms.coupled import ManufacturedCoupled, _callable, _divergence, manufactured_coupled
from mms.mechanics import deformation_gradient
from verification.mechanics_studies import _axes_sym

D_S_MMS = 0.04          # m^2/s: DIV(J D C^-1 GRAD rho^s) ~ D pi^2 0.25 ~ 0.1 kg/m^3/s, the
                        # size of the storage d(J rho^s)/dt ~ 0.1 and of Pi^s ~ 0.1
MM_MMS = {"rho_cell": 1.0, "k_max": 0.2, "rho_s_m": 0.5}   # Pi^s ~ 0.2 rho/(0.5 + rho) ~ 0.1
GROWTH_MMS = 0.1        # 1/s: rho0^c grows 5 % by t = 0.5 s


@dataclass(frozen=True)
class MichaelisMentenMMS:
    """``(enzymekineticseq)``, reading R7: Pi^s = J pi^s(rho^s), Pi^c = -Pi^s (sympy side
    of ``reference.coupling.species.MichaelisMenten``). rho_cell (kg/m^3), k_max (1/s),
    rho_s_m (kg/m^3)."""

    rho_cell: float = MM_MMS["rho_cell"]
    k_max: float = MM_MMS["k_max"]
    rho_s_m: float = MM_MMS["rho_s_m"]
    name = "michaelis-menten"

    def sources(self, *, J, F, rho_s, rho0_c, rho0_c_ini, axes) -> dict:
        """{"s": Pi^s, "c": Pi^c} per reference volume (sympy)."""
        pi_s = msrc.michaelis_menten(rho_s=rho_s, rho_cell=sp.Float(self.rho_cell),
                                     k_max=sp.Float(self.k_max),
                                     rho_s_m=sp.Float(self.rho_s_m))["s"]
        Pi_s = J * pi_s
        return {"s": Pi_s, "c": -Pi_s}

    def params(self) -> dict:
        return {"rho_cell": self.rho_cell, "k_max": self.k_max, "rho_s_m": self.rho_s_m}


@dataclass(frozen=True)
class StrainEnergyMMS:
    """``(strainsrc)``, reading R8, the solute the donor: Pi^c = k_psi [(rho0^c /
    rho0^c_ini)^(-m) psi_F - psi_F*], Pi^s = -Pi^c, per reference volume (module
    docstring). psi_F is the twin :func:`mms.collagen.collagen_mass_specific_energy` with
    the options ``reference.coupling.species.StrainEnergy`` evaluates the numpy law with
    (``WLCCollagen()``: TENDON, the stress-free log coefficient R1, the mass-specific scaling
    R2, ``relative=True`` R21: W(F^e) - W(1) over rho0^c_ini, F^e = F (rho0^c /
    rho0^c_ini)^(-1/3), the case's unit-cell axes). k_psi (kg s/m^5), psi_F_star (J/kg),
    m (-). Only donor "s": the fluid's forcing comes from ``mms.coupled``, which has no
    reaction in it."""

    k_psi: float
    psi_F_star: float
    m: float
    donor: str = "s"
    name = "strain-energy"

    def __post_init__(self):
        if self.donor != "s":
            raise ValueError(f"StrainEnergyMMS supports donor 's' only, got {self.donor!r}")

    def psi_F(self, *, F, rho0_c, rho0_c_ini, axes):
        """The collagen's mass-specific strain energy, J/kg (sympy)."""
        return mcol.collagen_mass_specific_energy(
            F, rho0_c=rho0_c, rho0_c_ini=rho0_c_ini, axes=axes,
            reference_coefficient="stress-free", scaling="mass-specific", relative=True)

    def sources(self, *, J, F, rho_s, rho0_c, rho0_c_ini, axes) -> dict:
        """{"s": Pi^s, "c": Pi^c} per reference volume (sympy); J and rho_s unused."""
        psi = self.psi_F(F=F, rho0_c=rho0_c, rho0_c_ini=rho0_c_ini, axes=axes)
        Pi = msrc.strain_energy_source(rho0_c=rho0_c, rho0_c_ini=rho0_c_ini, psi_F=psi,
                                       psi_F_star=sp.Float(self.psi_F_star),
                                       m=sp.Float(self.m), k_psi=sp.Float(self.k_psi),
                                       donor=self.donor)
        return {"s": Pi["s"], "c": Pi["c"]}

    def params(self) -> dict:
        return {"k_psi": self.k_psi, "psi_F_star": self.psi_F_star, "m": self.m}


def species_forcing(*, geometry: str, X, T, u, rho0_f, M_f, div_M_f=None, rho_s, rho0_c,
                    D_s, rho_cell=None, k_max=None, rho_s_m=None, reaction=None,
                    rho0_c_ini=None, axes=None) -> dict:
    """Forcings of the solute and collagen balances for the exact fields given.

    Parameters: ``X`` the coordinate symbols, ``T`` time; ``u`` (list, dim) the exact
    displacement; ``rho0_f`` the exact reference fluid concentration; ``M_f`` (list, dim)
    the exact fluid flux (reference, meridian components when axisymmetric); ``div_M_f``
    its reference divergence (computed here when None); ``rho_s``, ``rho0_c`` the exact
    solute (current) and collagen (reference) concentrations; D_s (m^2/s). The reaction:
    ``reaction`` (:class:`MichaelisMentenMMS`, :class:`StrainEnergyMMS`), or, when None,
    Michaelis-Menten with the constants ``rho_cell``, ``k_max``, ``rho_s_m`` (sympy numbers;
    the original signature). ``rho0_c_ini`` and ``axes`` (3x3 sympy Matrix, rows N_I in the
    geometry's basis): the strain-energy source's psi_F needs them.

    Returns a dict of sympy expressions: ``J``, ``flux_s`` (M^s, list), ``Pi_s``, ``Pi_c``,
    ``f_s``, ``f_c``, ``advective_factor`` (J rho^s / rho0^f).
    """
    if reaction is None:
        if None in (rho_cell, k_max, rho_s_m):
            raise ValueError("species_forcing needs a reaction or the Michaelis-Menten "
                             "constants rho_cell, k_max, rho_s_m")
        reaction = MichaelisMentenMMS(rho_cell=rho_cell, k_max=k_max, rho_s_m=rho_s_m)
    elif not isinstance(reaction, (MichaelisMentenMMS, StrainEnergyMMS)):
        raise TypeError(f"unknown reaction {reaction!r}")
    if isinstance(reaction, StrainEnergyMMS) and (rho0_c_ini is None or axes is None):
        raise ValueError("the strain-energy source needs rho0_c_ini and axes")
    dim = len(X)
    F = deformation_gradient(u, X, geometry)
    J = F.det()
    Ci = (F.T * F).adjugate() / (J * J)      # C^-1 = adj(C) / det C (sympy's inv: minutes)
    g = [sp.diff(rho_s, x) for x in X]
    Md = [-J * D_s * sum(Ci[i, j] * g[j] for j in range(dim)) for i in range(dim)]
    a = J * rho_s / rho0_f
    flux = [Md[i] + a * M_f[i] for i in range(dim)]
    if div_M_f is None:
        div_M_f = _divergence(M_f, X, geometry)
    # DIV(a M^f) = GRAD a . M^f + a DIV M^f: DIV M^f is reused, not differentiated again
    div_adv = sum(sp.diff(a, X[i]) * M_f[i] for i in range(dim)) + a * div_M_f
    div_flux = _divergence(Md, X, geometry) + div_adv
    Pi = reaction.sources(J=J, F=F, rho_s=rho_s, rho0_c=rho0_c, rho0_c_ini=rho0_c_ini,
                          axes=axes)
    Pi_s, Pi_c = Pi["s"], Pi["c"]
    f_s = sp.diff(J * rho_s, T) + div_flux - Pi_s
    # Pi^c = -Pi^s for both reactions; written -Pi^c so that f_c is the collagen balance's
    # (for Michaelis-Menten -(-Pi^s) is the same sympy expression as the former + Pi^s)
    f_c = sp.diff(rho0_c, T) - Pi_c
    return {"J": J, "flux_s": flux, "Pi_s": Pi_s, "Pi_c": Pi_c, "f_s": f_s, "f_c": f_c,
            "advective_factor": a}


def exact_solute(X, T, geometry: str) -> sp.Expr:
    """rho^s = 0.5 + 0.25 (1 + t/2) cos(pi (R - 1/2)) cos(pi Z) (axisymmetric; 3D with an
    extra cos(pi (y - 1/2))): in [0.19, 0.81] kg/m^3 up to t = 0.5 s, smooth, time
    dependent, not zero on the boundary."""
    shape = sp.cos(sp.pi * (X[0] - sp.Rational(1, 2))) * sp.cos(sp.pi * X[-1])
    if geometry == "3d":
        shape = shape * sp.cos(sp.pi * (X[1] - sp.Rational(1, 2)))
    return sp.Rational(1, 2) + sp.Rational(1, 4) * (1 + T / 2) * shape


@dataclass(frozen=True)
class ManufacturedSpecies:
    """The coupled case (``base``) with the solute and collagen added; numpy callables of
    (X, t): ``rho_s``, ``grad_rho_s`` (dim, ...), ``rho0_c``, ``grad_rho0_c`` (dim, ...),
    ``solute_forcing`` f_s and ``collagen_forcing`` f_c (kg/m^3/s), ``advective_factor``
    J rho^s / rho0^f (multiplies the fluid's interface source into the solute's);
    ``params``: D_s, growth_rate and the reaction's constants (floats); ``reaction``: the
    sympy-side reaction (:class:`MichaelisMentenMMS` or :class:`StrainEnergyMMS`);
    ``collagen_source``: its Pi^c at the exact fields (kg/m^3/s, for checks and sizes)."""

    base: ManufacturedCoupled
    rho_s: Callable
    grad_rho_s: Callable
    rho0_c: Callable
    grad_rho0_c: Callable
    solute_forcing: Callable
    collagen_forcing: Callable
    advective_factor: Callable
    params: dict
    reaction: object = None
    collagen_source: Callable | None = None


@functools.lru_cache(maxsize=8)
def manufactured_species(geometry: str, fluid: str = "upper", *, D_s: float = D_S_MMS,
                         growth_rate: float = GROWTH_MMS, k_f: float = 0.0,
                         rho_cell: float = MM_MMS["rho_cell"], k_max: float = MM_MMS["k_max"],
                         rho_s_m: float = MM_MMS["rho_s_m"],
                         reaction=None) -> ManufacturedSpecies:
    """All five fields manufactured together: the time-dependent coupled case of
    :func:`mms.coupled.manufactured_coupled` (with the collagen growing at ``growth_rate``,
    which the mechanics sees) plus rho^s of :func:`exact_solute`, converted into collagen
    by ``reaction`` (a :class:`StrainEnergyMMS`, hashable) or, when None, by
    Michaelis-Menten with ``rho_cell``, ``k_max``, ``rho_s_m`` (module docstring)."""
    base = manufactured_coupled(geometry, fluid, k_f=k_f, time_dependent=True,
                                growth_rate=growth_rate)
    X, T = base.symbols
    e = base.exprs
    rs = exact_solute(X, T, geometry)
    reaction = reaction or MichaelisMentenMMS(rho_cell=rho_cell, k_max=k_max, rho_s_m=rho_s_m)
    out = species_forcing(geometry=geometry, X=X, T=T, u=e["u"], rho0_f=e["rho0_f"],
                          M_f=e["M"], div_M_f=e["div_M"], rho_s=rs, rho0_c=e["rho0_c"],
                          D_s=sp.Float(D_s), reaction=reaction,
                          rho0_c_ini=base.fields["rho0_c_ini"], axes=_axes_sym(geometry))
    params = {"D_s": D_s, **reaction.params(), "growth_rate": growth_rate}
    args = list(X) + [T]
    dim = len(X)
    return ManufacturedSpecies(
        base=base, rho_s=_callable([rs], args),
        grad_rho_s=_callable([sp.diff(rs, x) for x in X], args, (dim,)),
        rho0_c=_callable([e["rho0_c"]], args),
        grad_rho0_c=_callable([sp.diff(e["rho0_c"], x) for x in X], args, (dim,)),
        solute_forcing=_callable([out["f_s"]], args),
        collagen_forcing=_callable([out["f_c"]], args),
        advective_factor=_callable([out["advective_factor"]], args),
        params=params, reaction=reaction,
        collagen_source=_callable([out["Pi_c"]], args))
