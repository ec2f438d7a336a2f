"""Deliberately wrong laws shared by the negative controls of several test modules."""

from __future__ import annotations

from dataclasses import dataclass

from reference.coupling.species import FirstOrderFluid


@dataclass(frozen=True)
class LeakyFirstOrder(FirstOrderFluid):
    """Negative control: Pi^c = -0.9 Pi^f (a tenth of the consumed fluid is lost)."""

    def rates(self, q):
        Pi, dPi = super().rates(q)
        return ({"f": Pi["f"], "c": 0.9 * Pi["c"]},
                {("f", "rho0_f"): dPi["f", "rho0_f"], ("c", "rho0_f"): 0.9 * dPi["c", "rho0_f"]})
