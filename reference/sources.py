"""Mass sources of the species c (collagen), f (fluid), s (solute).

Equations (paper labels)
------------------------
``(sourcebalance)``     sum_iota Pi^iota = 0: every law here returns a
                        :class:`SpeciesSources` whose species sum to zero by construction
``swelling`` section    Pi^f = -k^f (rho0^f - rho0^f_ini), Pi^c = -Pi^f, Pi^s = 0
``(enzymekineticseq)``  pi^s = -k_max rho^s rho_cell / (rho^s_m + rho^s), pi^c = -pi^s
                        (current configuration, register R7)
``(strainsrc)``         Pi^c = k_psi [(rho0^c/rho0^c_ini)^(-m) psi_F - psi_F*],
                        Pi^donor = -Pi^c (k_psi and the donor added, register R8)

Configurations: Pi^iota is per reference volume ("reference"), pi^iota = Pi^iota / J per
current volume ("current"); ``(massbalcurr)``.

Symbols -> names
----------------
rho0^iota -> ``rho0_<iota>`` (kg/m^3 reference), rho^iota -> ``rho_<iota>`` (kg/m^3
current), k^f -> ``k_f`` (1/s), k_max -> ``k_max`` (1/s), rho_cell -> ``rho_cell``
(kg/m^3), rho^s_m -> ``rho_s_m`` (kg/m^3, the half-saturation constant), psi_F ->
``psi_F`` (J/kg), psi_F* -> ``psi_F_star`` (J/kg), m -> ``m`` (-), k_psi -> ``k_psi``
(kg s/m^5).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from reference import validation as check
from reference.registry import Equation

CONFIGURATIONS = ("reference", "current")
SPECIES = ("c", "f", "s")


@dataclass(frozen=True)
class SpeciesSources:
    """Mass sources of the three species at a batch of points, kg/m^3/s.

    Attributes
    ----------
    c, f, s : arrays broadcast to one common shape
        Pi^c, Pi^f, Pi^s (``configuration="reference"``, per reference volume) or
        pi^c, pi^f, pi^s (``"current"``, per current volume).
    configuration : {"reference", "current"}
    """

    c: np.ndarray
    f: np.ndarray
    s: np.ndarray
    configuration: str = "reference"

    def __post_init__(self) -> None:
        if self.configuration not in CONFIGURATIONS:
            raise ValueError(f"'configuration' must be one of {CONFIGURATIONS}, "
                             f"got {self.configuration!r}")
        values = {k: check.finite(k, getattr(self, k)) for k in SPECIES}
        check.broadcast_shape(**values)
        arrays = np.broadcast_arrays(*values.values())
        for k, a in zip(SPECIES, arrays, strict=True):
            object.__setattr__(self, k, np.array(a, dtype=float))

    def total(self) -> np.ndarray:
        """sum_iota Pi^iota (zero for every law of this module: ``(sourcebalance)``)."""
        return self.c + self.f + self.s

    def push_forward(self, J) -> SpeciesSources:
        """pi^iota = Pi^iota / J (reference -> current), ``(massbalcurr)``."""
        if self.configuration != "reference":
            raise ValueError("push_forward needs configuration 'reference'")
        J = check.positive("J", J)
        return SpeciesSources(self.c / J, self.f / J, self.s / J, "current")

    def pull_back(self, J) -> SpeciesSources:
        """Pi^iota = J pi^iota (current -> reference), ``(massbalcurr)``."""
        if self.configuration != "current":
            raise ValueError("pull_back needs configuration 'current'")
        J = check.positive("J", J)
        return SpeciesSources(J * self.c, J * self.f, J * self.s, "reference")

    def as_dict(self) -> dict[str, np.ndarray]:
        """{"c": ..., "f": ..., "s": ...}."""
        return {k: getattr(self, k) for k in SPECIES}


# --------------------------------------------------------------------------- constants
# The admissible range of each law's constants, in one place: the laws check them at every
# evaluation, and a source object built once (a solver's closure, a reaction of the coupled
# problem) calls these at construction, so that a bad constant is named before any solve.

def first_order_constants(*, rho0_f_ini, k_f) -> dict[str, np.ndarray]:
    """The constants of :func:`first_order_fluid_sink`, validated: rho0_f_ini > 0 (kg/m^3),
    k_f >= 0 (1/s); ``ValueError`` naming the constant otherwise."""
    return {"rho0_f_ini": check.positive("rho0_f_ini", rho0_f_ini),
            "k_f": check.nonnegative("k_f", k_f)}


def michaelis_menten_constants(*, rho_cell, k_max, rho_s_m) -> dict[str, np.ndarray]:
    """The constants of :func:`michaelis_menten`, validated: rho_cell >= 0 (kg/m^3),
    k_max >= 0 (1/s), rho_s_m > 0 (kg/m^3); ``ValueError`` naming the constant otherwise."""
    return {"rho_cell": check.nonnegative("rho_cell", rho_cell),
            "k_max": check.nonnegative("k_max", k_max),
            "rho_s_m": check.positive("rho_s_m", rho_s_m)}


def strain_energy_constants(*, psi_F_star, m, k_psi) -> dict[str, np.ndarray]:
    """The constants of :func:`strain_energy_source`, validated: psi_F_star >= 0 (J/kg),
    m >= 0, k_psi >= 0 (kg s/m^5); ``ValueError`` naming the constant otherwise."""
    return {"psi_F_star": check.nonnegative("psi_F_star", psi_F_star),
            "m": check.nonnegative("m", m), "k_psi": check.nonnegative("k_psi", k_psi)}


# --------------------------------------------------------------------------- first order
def first_order_fluid_sink(*, rho0_f, rho0_f_ini, k_f) -> SpeciesSources:
    """First-order fluid sink and collagen source of the swelling example (reference).

    Pi^f = -k^f (rho0^f - rho0^f_ini),  Pi^c = -Pi^f,  Pi^s = 0      (section ``swelling``)

    Collagen is produced where rho0^f > rho0^f_ini.

    Parameters
    ----------
    rho0_f : float or array
        Fluid concentration per reference volume, kg/m^3.
    rho0_f_ini : float or array
        Initial fluid concentration per reference volume, kg/m^3 (> 0).
    k_f : float
        Rate constant, 1/s (>= 0; the example's 0.07).
    """
    rho0 = check.nonnegative("rho0_f", rho0_f)
    const = first_order_constants(rho0_f_ini=rho0_f_ini, k_f=k_f)
    rho0_ini, k = const["rho0_f_ini"], const["k_f"]
    check.broadcast_shape(rho0_f=rho0, rho0_f_ini=rho0_ini, k_f=k)
    Pi_f = -k * (rho0 - rho0_ini)
    return SpeciesSources(c=-Pi_f, f=Pi_f, s=np.zeros_like(Pi_f), configuration="reference")


def first_order_fluid_sink_derivative(*, k_f) -> np.ndarray:
    """d Pi^f / d rho0^f = -k^f (1/s), for Newton; d Pi^c / d rho0^f = +k^f."""
    return -check.nonnegative("k_f", k_f)


# --------------------------------------------------------------------------- Michaelis-Menten
MICHAELIS_MENTEN_READINGS = ("current", "printed")


def michaelis_menten(*, rho_s, rho_cell, k_max, rho_s_m,
                     reading: str = "current") -> SpeciesSources:
    """Michaelis-Menten solute consumption and collagen production.

    pi^s = -k_max rho^s rho_cell / (rho^s_m + rho^s),  pi^c = -pi^s,  pi^f = 0
                                                              ``(enzymekineticseq)``

    rho^s_m is the half-saturation constant: |pi^s| = k_max rho_cell / 2 at
    rho^s = rho^s_m, and |pi^s| -> k_max rho_cell as rho^s -> infinity (register R7).
    Units: k_max (1/s) x rho_cell (kg/m^3) = kg/m^3/s; the ratio is dimensionless.

    Parameters
    ----------
    rho_s : float or array
        Solute concentration, kg/m^3 (>= 0): per current volume in the adopted reading.
    rho_cell : float or array
        Fibroblast concentration, kg/m^3 (>= 0).
    k_max : float
        Maximum rate constant, 1/s (>= 0).
    rho_s_m : float
        Half-saturation constant, kg/m^3 (> 0).
    reading : {"current", "printed"}
        ``"current"`` (adopted, R7): rho^s and rho_cell per current volume and the result
        pi per current volume (``configuration="current"``; Pi = J pi).
        ``"printed"``: the label's literal Pi^s (per reference volume) evaluated with the
        same expression (``configuration="reference"``); the two differ by the factor J.
    """
    if reading not in MICHAELIS_MENTEN_READINGS:
        raise ValueError(f"'reading' must be one of {MICHAELIS_MENTEN_READINGS}, "
                         f"got {reading!r}")
    rho = check.nonnegative("rho_s", rho_s)
    const = michaelis_menten_constants(rho_cell=rho_cell, k_max=k_max, rho_s_m=rho_s_m)
    cell, k, rho_m = const["rho_cell"], const["k_max"], const["rho_s_m"]
    check.broadcast_shape(rho_s=rho, rho_cell=cell, k_max=k, rho_s_m=rho_m)
    pi_s = -k * rho * cell / (rho_m + rho)
    configuration = "current" if reading == "current" else "reference"
    return SpeciesSources(c=-pi_s, f=np.zeros_like(pi_s), s=pi_s, configuration=configuration)


def michaelis_menten_derivative(*, rho_s, rho_cell, k_max, rho_s_m) -> np.ndarray:
    """d pi^s / d rho^s = -k_max rho_cell rho^s_m / (rho^s_m + rho^s)^2, 1/s (for Newton).

    Same arguments as :func:`michaelis_menten`; d pi^c / d rho^s is its negative.
    """
    rho = check.nonnegative("rho_s", rho_s)
    const = michaelis_menten_constants(rho_cell=rho_cell, k_max=k_max, rho_s_m=rho_s_m)
    cell, k, rho_m = const["rho_cell"], const["k_max"], const["rho_s_m"]
    check.broadcast_shape(rho_s=rho, rho_cell=cell, k_max=k, rho_s_m=rho_m)
    return -k * cell * rho_m / (rho_m + rho) ** 2


# --------------------------------------------------------------------------- strain energy
DONOR_SPECIES = ("f", "s")


def strain_energy_source(*, rho0_c, rho0_c_ini, psi_F, psi_F_star, m, k_psi,
                         donor: str = "f") -> SpeciesSources:
    """Strain-energy-driven collagen source (Harrigan-Hamilton form), reference config.

    Pi^c = k_psi [(rho0^c / rho0^c_ini)^(-m) psi_F - psi_F*],  Pi^donor = -Pi^c
                                                                   ``(strainsrc)``

    The printed law has no rate constant: its left side is kg/m^3/s, its right side
    J/kg = m^2/s^2, so a constant k_psi in kg s/m^5 is missing (register R8). The printed
    law is the special case k_psi = 1 kg s m^-5 in SI units. The mass comes from a donor
    species (``"f"``, as in the swelling example's Pi^c = -Pi^f, or ``"s"``), so that
    ``(sourcebalance)`` holds; the third species has no source.

    Parameters
    ----------
    rho0_c, rho0_c_ini : float or array
        Collagen concentration and its initial value per reference volume, kg/m^3 (> 0).
    psi_F : float or array
        Mass-specific strain energy, J/kg (>= 0).
    psi_F_star : float or array
        Reference (homeostatic) value of psi_F, J/kg (>= 0).
    m : float
        Harrigan-Hamilton exponent, - (>= 0; m > 0 makes an equilibrium at fixed psi_F
        stable: d Pi^c / d rho0^c < 0).
    k_psi : float
        Rate constant, kg s/m^5 (>= 0).
    donor : {"f", "s"}
        Species that supplies (or receives) the collagen's mass.
    """
    if donor not in DONOR_SPECIES:
        raise ValueError(f"'donor' must be one of {DONOR_SPECIES}, got {donor!r}")
    rho0, rho0_ini = check.positive("rho0_c", rho0_c), check.positive("rho0_c_ini", rho0_c_ini)
    psi = check.nonnegative("psi_F", psi_F)
    const = strain_energy_constants(psi_F_star=psi_F_star, m=m, k_psi=k_psi)
    psi_star, m, k = const["psi_F_star"], const["m"], const["k_psi"]
    check.broadcast_shape(rho0_c=rho0, rho0_c_ini=rho0_ini, psi_F=psi, psi_F_star=psi_star,
                          m=m, k_psi=k)
    ratio = rho0 / rho0_ini
    Pi_c = k * (ratio ** (-m) * psi - psi_star)
    zero = np.zeros_like(Pi_c)
    if donor == "f":
        return SpeciesSources(c=Pi_c, f=-Pi_c, s=zero, configuration="reference")
    return SpeciesSources(c=Pi_c, f=zero, s=-Pi_c, configuration="reference")


def strain_energy_source_derivative(*, rho0_c, rho0_c_ini, psi_F, m, k_psi) -> np.ndarray:
    """d Pi^c / d rho0^c at fixed psi_F = -m k_psi psi_F (rho0^c/rho0^c_ini)^(-m) / rho0^c.

    Units 1/s. Same arguments as :func:`strain_energy_source`.
    """
    rho0 = check.positive("rho0_c", rho0_c)
    ratio = rho0 / check.positive("rho0_c_ini", rho0_c_ini)
    m = check.nonnegative("m", m)
    return -m * check.nonnegative("k_psi", k_psi) * check.nonnegative("psi_F", psi_F) * ratio ** (-m) / rho0


EQUATIONS = (
    Equation("sourcebalance", "sum of the species sources is zero (by construction)",
             "SpeciesSources.total"),
    Equation("", "swelling example: first-order fluid sink Pi^f = -k^f (rho0^f - rho0^f_ini), "
             "Pi^c = -Pi^f", "first_order_fluid_sink"),
    Equation("enzymekineticseq", "Michaelis-Menten solute consumption and collagen "
             "production, current configuration pi (printed as Pi), rho^s_m the "
             "half-saturation constant", "michaelis_menten", departs=True, reading="R7"),
    Equation("enzymekineticseq", "derivative d pi^s / d rho^s", "michaelis_menten_derivative",
             departs=True, reading="R7"),
    Equation("strainsrc", "strain-energy collagen source with rate constant k_psi "
             "(kg s/m^5) and a donor species", "strain_energy_source", departs=True,
             reading="R8"),
)
