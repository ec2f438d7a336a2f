"""The solute and collagen of the coupled problem: the solute's data and the reactions.

Solute unknown: the *current* concentration rho^s (kg per m^3 of current volume) as a nodal
field on the reference mesh, balanced on Omega_0 in conservative form. Why rho^s and not
rho0^s = J rho^s: rho^s is the variable of the bath condition (section ``curr-ref-mb``: a
boundary in contact with a bath keeps its current concentration), of the paper's Fickian law
m~^s = -D-bar grad rho^s (register R40, constant D-bar) and of the Michaelis-Menten rate
(``(enzymekineticseq)``, register R7: rho^s per current volume). With rho0^s as the unknown
the flux would need GRAD(rho0^s / J), a gradient of J, which a Q1 displacement gives only
elementwise and O(1) wrong; with rho^s it is the nodal gradient. Mass is still conserved
exactly: the storage term is d(J rho^s)/dt, and the test functions sum to one.

``(massbalance1)`` for iota = s, pulled back from ``(massbalcurrsol)`` (M = J F^-1 m,
d/dt at fixed X): d(J rho^s)/dt = Pi^s - DIV M^s with

    M^s = M~^s + (rho0^s / rho0^f) M^f,     M~^s = -J D-bar C^-1 GRAD rho^s,

the advection by the fluid flux M^f = D^f J GRAD p of the coupled fluid balance (the solute
moves with the fluid, V^s = V~^s + V^f, section ``solutespecies``) and the pull-back of the
current-configuration Fickian flux (J F^-1 D-bar F^-T = J D-bar C^-1 for an isotropic D-bar).
Weak form (w scalar test functions, dV = dX or R dR dZ):

    R_s = int (d(J rho^s)/dt - Pi^s - f_s) w dV
          + int (J D-bar C^-1 GRAD rho^s - (J rho^s / rho0^f) M^f) . GRAD w dV + int Q_N w dA

(Galerkin: the Peclet numbers of the paper's examples, |M^f / rho^f| h / D-bar, are far
below one; the SUPG form of ``(stabilizedmassbal)`` is the current-configuration solver's,
``reference.transport.solute``.) The current-configuration form is checked against this one
in ``tests/coupling/test_species.py``.

Collagen unknown rho0^c (kg per m^3 of reference volume, nodal, the L2 projection of the
pointwise balance): ``(massbalance1)`` with M^c = 0, int (d rho0^c/dt - Pi^c) w dV = 0. It
enters the mechanics through ``(isotropicgrowth)`` (F^gc = (rho0^c/rho0^c_ini)^(1/3) 1).

Reactions (``reference.sources``; Pi per reference volume, ``(sourcebalance)`` by
construction, every species evaluated at the same quadrature points so that the discrete
sum of the sources vanishes too):

- :class:`MichaelisMenten` ``(enzymekineticseq)`` (reading R7: pi per current volume,
  Pi = J pi): Pi^s = -J k_max rho_cell rho^s / (rho^s_m + rho^s), Pi^c = -Pi^s;
- :class:`FirstOrderFluid` (section ``swelling``): Pi^f = -k^f (rho0^f - rho0^f_ini),
  Pi^c = -Pi^f;
- :class:`StrainEnergy` ``(strainsrc)`` (register R8: rate constant k_psi, a donor
  species): Pi^c = k_psi [(rho0^c/rho0^c_ini)^(-m) psi_F - psi_F*], Pi^donor = -Pi^c, with
  psi_F the collagen's mass-specific strain energy (R2, R21) at the F-bar deformation the
  momentum balance uses.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass

import numpy as np

from reference import sources
from reference.registry import Equation

EQUATIONS = (
    Equation("massbalance1", "solute balance on Omega_0 in the current concentration, "
             "d(J rho^s)/dt = Pi^s - DIV M^s", "problem.CoupledProblem._solute_terms",
             reading="R40"),
    Equation("massbalcurrsol", "pulled-back advective and Fickian solute fluxes",
             "problem.CoupledProblem._solute_terms", reading="R40"),
    Equation("massbalance1", "collagen balance d rho0^c/dt = Pi^c (M^c = 0)",
             "problem.CoupledProblem.residual"),
    Equation("enzymekineticseq", "Michaelis-Menten solute -> collagen, Pi = J pi",
             "species.MichaelisMenten.rates", reading="R7"),
    Equation("sourcebalance", "first-order fluid -> collagen exchange",
             "species.FirstOrderFluid.rates"),
    Equation("strainsrc", "strain-energy collagen source at Fbar, with k_psi and a donor",
             "species.StrainEnergy.rates", reading="R8"),
)


@dataclass(frozen=True)
class Solute:
    """The solute of a coupled problem.

    D : isotropic current-configuration diffusivity D-bar^s, m^2/s (Table ``parameters``:
        1e-9; register R40).
    rho_ref : a concentration scale, kg/m^3 (the resolution of the unknown is 1e-9 of it).
    forcing : (X, t) -> (e, q), kg/m^3/s per reference volume, optional (manufactured
        solutions).
    supply : t -> (n_scalar,) assembled vector int q w dA (kg/s, axisymmetric per
        radian) added to the right-hand side, optional (interface sources).
    """

    D: float
    rho_ref: float = 1.0
    forcing: Callable | None = None
    supply: Callable | None = None

    def __post_init__(self):
        if not (np.isfinite(self.D) and self.D > 0):
            raise ValueError(f"Solute D must be finite and > 0, got {self.D!r}")
        if not (np.isfinite(self.rho_ref) and self.rho_ref > 0):
            raise ValueError(f"Solute rho_ref must be finite and > 0, got {self.rho_ref!r}")


VARIABLES = ("J", "Fbar", "rho0_f", "rho_s", "rho0_c")
"""What a reaction rate may depend on at a quadrature point (J = det F; Fbar the F-bar
deformation gradient of the momentum balance, a derivative dPi/dFbar is (..., 3, 3))."""

SPECIES_BLOCK = {"f": "rho0_f", "s": "rho_s", "c": "rho0_c"}
"""The block whose balance carries each species' source."""

VARIABLE_BLOCK = {"J": "u", "Fbar": "u", "rho0_f": "rho0_f", "rho_s": "rho_s",
                  "rho0_c": "rho0_c"}
"""The block each rate variable comes from."""


@dataclass(frozen=True)
class MichaelisMenten:
    """``(enzymekineticseq)``, reading R7 (current configuration): solute -> collagen.

    rho_cell (kg/m^3), k_max (1/s), rho_s_m (kg/m^3, half-saturation)."""

    rho_cell: float
    k_max: float
    rho_s_m: float
    species = ("s", "c")
    needs = ("rho_s", "rho0_c")
    depends = ("rho_s", "J")

    def __post_init__(self):        # the constants, at construction (ValueError naming one)
        sources.michaelis_menten_constants(rho_cell=self.rho_cell, k_max=self.k_max,
                                           rho_s_m=self.rho_s_m)

    def rates(self, q: dict) -> tuple[dict, dict]:
        """({species: Pi}, {(species, variable): dPi/dvariable}) at the quadrature points."""
        J, rs = q["J"], q["rho_s"]
        kw = dict(rho_cell=self.rho_cell, k_max=self.k_max, rho_s_m=self.rho_s_m)
        pi_s = sources.michaelis_menten(rho_s=rs, reading="current", **kw).s
        dpi = sources.michaelis_menten_derivative(rho_s=rs, **kw)
        Pi = {"s": J * pi_s, "c": -J * pi_s}
        dPi = {("s", "rho_s"): J * dpi, ("c", "rho_s"): -J * dpi,
               ("s", "J"): pi_s, ("c", "J"): -pi_s}
        return Pi, dPi


@dataclass(frozen=True)
class FirstOrderFluid:
    """Section ``swelling``: Pi^f = -k^f (rho0^f - rho0^f_ini), Pi^c = -Pi^f.

    k_f (1/s), rho0_f_ini (kg/m^3)."""

    k_f: float
    rho0_f_ini: float
    species = ("f", "c")
    needs = ("rho0_c",)
    depends = ("rho0_f",)

    def __post_init__(self):
        sources.first_order_constants(rho0_f_ini=self.rho0_f_ini, k_f=self.k_f)

    def rates(self, q: dict) -> tuple[dict, dict]:
        s = sources.first_order_fluid_sink(rho0_f=q["rho0_f"], rho0_f_ini=self.rho0_f_ini,
                                           k_f=self.k_f)
        d = sources.first_order_fluid_sink_derivative(k_f=self.k_f) * np.ones_like(q["rho0_f"])
        return {"f": s.f, "c": s.c}, {("f", "rho0_f"): d, ("c", "rho0_f"): -d}


@dataclass(frozen=True)
class StrainEnergy:
    """``(strainsrc)``, register R8: Pi^c = k_psi [(rho0^c/rho0^c_ini)^(-m) psi_F - psi_F*],
    Pi^donor = -Pi^c.

    k_psi (kg s/m^5), psi_F_star (J/kg), m (-), donor "f" or "s". psi_F is the collagen's
    mass-specific strain energy W(F^e)/rho0^c_ini relative to F^e = 1 (R2, R21) of the
    problem's collagen law at Fbar; with it dpsi_F/dFbar = P^c/rho0^c and
    dpsi_F/drho0^c = -(P^c : Fbar)/(3 rho0^c^2) (F^e = Fbar (rho0^c/rho0^c_ini)^(-1/3)).
    Only the mass-specific energy scaling (R2's default) is supported.
    """

    k_psi: float
    psi_F_star: float
    m: float = 0.0
    donor: str = "f"
    needs = ("rho0_c",)
    depends = ("Fbar", "rho0_c")

    def __post_init__(self):
        sources.strain_energy_constants(psi_F_star=self.psi_F_star, m=self.m,
                                        k_psi=self.k_psi)
        if self.donor not in sources.DONOR_SPECIES:
            raise ValueError(f"StrainEnergy donor must be one of {sources.DONOR_SPECIES}, "
                             f"got {self.donor!r}")

    @property
    def species(self) -> tuple[str, ...]:
        return ("c", self.donor)

    def rates(self, q: dict) -> tuple[dict, dict]:
        from reference.collagen import collagen_mass_specific_energy

        model, f, Fb, c = q["model"], q["fields"], q["Fbar"], q["rho0_c"]
        law = model.collagen
        if getattr(law, "mass_exponent", None) != 1:
            raise ValueError("StrainEnergy needs the mass-specific collagen energy (R2)")
        psi = collagen_mass_specific_energy(law.network, Fb, rho0_c=c, rho0_c_ini=f.rho0_c_ini,
                                            axes=f.axes, **law.options)
        kw = dict(rho0_c=c, rho0_c_ini=f.rho0_c_ini, psi_F=psi, m=self.m, k_psi=self.k_psi)
        Pi = sources.strain_energy_source(psi_F_star=self.psi_F_star, donor=self.donor, **kw)
        P_c = law.first_piola(Fb, rho0_c=c, rho0_c_ini=f.rho0_c_ini, axes=f.axes)
        ratio_m = self.k_psi * (c / np.asarray(f.rho0_c_ini, float)) ** (-self.m)
        dpsi_dc = -np.einsum("...ij,...ij->...", P_c, Fb) / (3.0 * c * c)
        d_c = sources.strain_energy_source_derivative(**kw) + ratio_m * dpsi_dc
        d_F = (ratio_m / c)[..., None, None] * P_c
        dn = self.donor
        return ({"c": Pi.c, dn: getattr(Pi, dn)},
                {("c", "rho0_c"): d_c, (dn, "rho0_c"): -d_c,
                 ("c", "Fbar"): d_F, (dn, "Fbar"): -d_F})


def reaction_rates(reactions, q: dict) -> tuple[dict, dict]:
    """Sum of the reactions' rates and derivatives (missing entries are zero)."""
    Pi: dict = {}
    dPi: dict = {}
    for r in reactions:
        a, b = r.rates(q)
        for k, v in a.items():
            Pi[k] = Pi.get(k, 0.0) + v
        for k, v in b.items():
            dPi[k] = dPi.get(k, 0.0) + v
    return Pi, dPi
