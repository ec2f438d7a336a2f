"""The table of implemented equations: paper label -> module and function.

Each layer-1 module lists what it implements in a module-level ``EQUATIONS`` tuple of
:class:`Equation`; :func:`all_equations` collects them for ``growthref equations`` and the
label table of ``docs/equations.md``. ``departs`` marks an implementation that deliberately differs from
the printed form; ``reading`` then names the register entry (``docs/interpretation.md``).
"""

from __future__ import annotations

import importlib
from dataclasses import dataclass

LAYER1_MODULES = (
    "reference.parameters",
    "reference.kinematics",
    "reference.collagen",
    "reference.fluid",
    "reference.fluxes",
    "reference.sources",
)
LAYER2_MODULES = (
    "reference.transport",
    "reference.mechanics",
)
COUPLED_MODULES = (
    "reference.coupling",
)


@dataclass(frozen=True)
class Equation:
    """One implemented equation."""

    label: str          # the paper's LaTeX label, e.g. "wlcmeq"; "" for an unlabelled one
    name: str           # short description
    function: str       # qualified name within its module, e.g. "WormLikeChainNetwork.energy"
    departs: bool = False  # True where the implementation deliberately differs from print
    reading: str = ""   # register item, e.g. "R1", when departs or when a reading was needed
    module: str = ""    # filled in by all_equations()


def all_equations() -> list[Equation]:
    """Every ``EQUATIONS`` entry of the modules that exist, with ``module`` filled in."""
    out: list[Equation] = []
    for modname in LAYER1_MODULES + LAYER2_MODULES + COUPLED_MODULES:
        try:
            mod = importlib.import_module(modname)
        except ModuleNotFoundError as exc:
            if exc.name == modname:
                continue
            raise
        for eq in getattr(mod, "EQUATIONS", ()):
            out.append(Equation(eq.label, eq.name, eq.function, eq.departs, eq.reading,
                                modname))
    return out
