"""Material and example parameters of the paper, in SI units.

Table ``parameters`` of the paper, plus each numerical example's own values
(sections ``enzyme_kinetics_eg``, ``pinching``, ``swelling``) and the geometry of the
engineered tendon (figure ``egmesh``).

Symbols -> names
----------------
N -> ``N`` (chains per m^3), theta -> ``theta`` (K), k -> ``k_B`` (J/K),
A -> ``A``, L -> ``L``, a, b, c -> ``a``, ``b``, ``c`` (all in one common length unit;
only their ratios enter ``(wlcmeq)``), gamma -> ``gamma`` (Pa), beta -> ``beta`` (-),
kappa^f -> ``kappa_f`` (Pa), D^f -> ``D_f`` (s, isotropic mobility D^f_ij = D^f delta_ij),
rho_cell -> ``rho_cell`` (kg/m^3), k_max -> ``k_max`` (1/s), rho^s_m -> ``rho_s_m``
(kg/m^3), D^s -> ``D_s`` (m^2/s; the Table prints m^-2 s, see the register, item 9).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, fields, replace

import numpy as np

BOLTZMANN = 1.380649e-23  # J/K, exact (SI 2019)


def _validate_fields(obj, skip: tuple[str, ...] = ()) -> None:
    """Validate every numeric field of a parameter dataclass with :func:`_require`.

    A numpy scalar (``np.float32(1e9)``, ``np.int64(500)``) is accepted and stored as the
    Python number of the same value, so that every parameter is a plain float or int.
    """
    for f in fields(obj):
        if f.name not in skip:
            value = getattr(obj, f.name)
            _require(f.name, value)
            if isinstance(value, np.generic):
                object.__setattr__(obj, f.name, value.item())


def _require(name: str, value: float, *, positive: bool = True, low: float | None = None,
             high: float | None = None) -> None:
    """Raise ``ValueError`` naming ``name`` unless ``value`` is finite and in range."""
    if (not isinstance(value, (int, float, np.integer, np.floating))
            or isinstance(value, (bool, np.bool_))):
        raise TypeError(f"parameter {name!r} must be a real number, got {value!r}")
    if not math.isfinite(value):
        raise ValueError(f"parameter {name!r} must be finite, got {value!r}")
    if positive and value <= 0.0:
        raise ValueError(f"parameter {name!r} must be > 0, got {value!r}")
    if low is not None and value < low:
        raise ValueError(f"parameter {name!r} must be >= {low}, got {value!r}")
    if high is not None and value > high:
        raise ValueError(f"parameter {name!r} must be <= {high}, got {value!r}")


@dataclass(frozen=True)
class TissueParameters:
    """Material parameters of Table ``parameters`` (SI units).

    Construction validates every value and raises ``ValueError`` naming the parameter.
    Use :meth:`replace` to derive a variant (it validates too).
    """

    N: float = 7.0e21          # chain density, 1/m^3
    theta: float = 310.6       # temperature, K
    k_B: float = BOLTZMANN     # Boltzmann's constant, J/K
    A: float = 2.10            # persistence length (common length unit)
    L: float = 2.125           # contour ("fully stretched") length (same unit)
    a: float = 1.95            # unit-cell side along N_1
    b: float = 1.95            # unit-cell side along N_2
    c: float = 2.43            # unit-cell side along N_3 (the tendon axis)
    gamma: float = 1000.0      # bulk compressibility factor, Pa
    beta: float = 4.5          # bulk compressibility exponent, -
    kappa_f: float = 1.0e9     # fluid bulk modulus, Pa
    D_f: float = 1.0e-14       # fluid mobility, s
    rho_cell: float = 0.2      # fibroblast concentration, kg/m^3
    k_max: float = 5.0         # Michaelis-Menten maximum rate, 1/s
    rho_s_m: float = 0.2       # Michaelis-Menten half-saturation constant, kg/m^3
    D_s: float = 1.0e-9        # solute diffusivity, m^2/s

    def __post_init__(self) -> None:
        _validate_fields(self)
        r0 = 0.5 * math.sqrt(self.a**2 + self.b**2 + self.c**2)
        if r0 >= self.L:
            raise ValueError(
                f"parameters 'a', 'b', 'c' give a reference chain length r0 = {r0:.6g} "
                f">= contour length 'L' = {self.L:.6g}: the network is locked at F = 1")

    @property
    def NkT(self) -> float:
        """N k theta, the network's energy scale, Pa."""
        return self.N * self.k_B * self.theta

    @property
    def r0(self) -> float:
        """Reference end-to-end chain length r0 = 1/2 sqrt(a^2 + b^2 + c^2) (length unit of A, L)."""
        return 0.5 * math.sqrt(self.a**2 + self.b**2 + self.c**2)

    def replace(self, **changes: float) -> TissueParameters:
        """A validated copy with ``changes`` applied."""
        return replace(self, **changes)


TENDON = TissueParameters()
"""The paper's Table ``parameters``."""


@dataclass(frozen=True)
class TendonGeometry:
    """The engineered tendon construct: a cylinder 12 mm long, 1 mm^2 cross-section."""

    length: float = 12.0e-3    # m
    area: float = 1.0e-6       # m^2

    def __post_init__(self) -> None:
        _validate_fields(self)

    @property
    def radius(self) -> float:
        """Radius sqrt(area / pi), m (0.5642 mm; the figure prints the diameter 1.1284 mm)."""
        return math.sqrt(self.area / math.pi)


GEOMETRY = TendonGeometry()


@dataclass(frozen=True)
class EnzymeKineticsExample:
    """Section ``enzyme_kinetics_eg``: constriction, bath, a solute-rich bulb, Michaelis-Menten."""

    rho0_c_ini: float = 500.0      # kg/m^3
    rho0_f_ini: float = 500.0      # kg/m^3
    rho_f_bath: float = 500.0      # kg/m^3, current-configuration bath value
    rho_s_background: float = 0.05  # kg/m^3
    rho_s_bulb_centre: float = 1.0  # kg/m^3, linear in radius down to the background
    bulb_radius: float = 0.15e-3   # m
    bulb_depth: float = 3.0e-3     # m, centre on the axis, below the upper face
    max_radial_strain: float = 0.10  # at mid-height, linear to zero at both faces
    t_report: float = 5.0e-2       # s, figure eg3conc

    def __post_init__(self) -> None:
        _validate_fields(self)


@dataclass(frozen=True)
class ConstrictionExample:
    """Section ``pinching``: biphasic tendon under constriction, Pi^c = 0."""

    rho0_c_ini: float = 500.0
    rho0_f_ini: float = 500.0
    rho_f_bath: float = 500.0
    max_radial_strain: float = 0.10
    ramp_time: float = 1.0         # s, strain ramps linearly to its maximum
    duration: float = 10.0         # s
    dt: float = 0.1                # s, Table ``resnorms``

    def __post_init__(self) -> None:
        _validate_fields(self)


@dataclass(frozen=True)
class SwellingExample:
    """Section ``swelling``: immersion in a richer bath, first-order fluid sink / collagen source."""

    rho0_c_ini: float = 500.0
    rho0_f_ini: float = 400.0
    rho_f_bath: float = 410.0
    k_f: float = 0.07              # 1/s
    duration: float = 1800.0       # s
    t_transport: float = 25.0      # s, end of the transport-dominated swelling
    reported_volume_change_transport: float = 0.016
    reported_volume_change_growth: float = 0.068
    reported_volume_change_total: float = 0.084
    reported_rho0_c_range: tuple[float, float] = (585.0, 626.0)

    def __post_init__(self) -> None:
        _validate_fields(self, skip=("reported_rho0_c_range",))


ENZYME_KINETICS = EnzymeKineticsExample()
CONSTRICTION = ConstrictionExample()
SWELLING = SwellingExample()
