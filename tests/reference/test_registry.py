"""The table of layer-1 equations behind ``growthref equations``: complete and resolvable.

Every pointwise law of the paper must be implemented and appear with its paper
label, and those that depart from the printed form must say so and name a register entry.
"""

from __future__ import annotations

import importlib
from pathlib import Path

import pytest

from reference.registry import LAYER1_MODULES, all_equations

READINGS = Path(__file__).resolve().parents[2] / "docs" / "readings"

# (module, function, label, departs) for every pointwise law of the paper
REQUIRED = [
    ("reference.kinematics", "jacobian", "massbalcurr", False),
    ("reference.kinematics", "isotropic_growth", "isotropicgrowth", False),
    ("reference.kinematics", "unidirectional_growth", "isotropicgrowth", True),
    ("reference.kinematics", "fluid_growth", "saturation", False),
    ("reference.kinematics", "cavitation_split", "cavitation", False),
    ("reference.kinematics", "push_forward_concentration", "massbalcurr", False),
    ("reference.kinematics", "push_forward_source", "massbalcurr", False),
    ("reference.kinematics", "push_forward_flux", "massbalcurr", False),
    ("reference.collagen", "WormLikeChainNetwork.energy", "wlcmeq", True),
    ("reference.collagen", "WormLikeChainNetwork.first_piola", "wlcmeq", True),
    ("reference.collagen", "WormLikeChainNetwork.tangent", "wlcmeq", True),
    ("reference.collagen", "collagen_first_piola", "wlcmeq", True),
    ("reference.fluid", "fluid_stress", "Pf", True),
    ("reference.fluid", "fluid_first_piola", "Pf", True),
    ("reference.fluid", "fluid_mean_stress", "cavitation", False),
    ("reference.fluid", "lower_bound_fluid_pressure", "equalpr", False),
    ("reference.fluxes", "fluid_flux", "fluidflux", False),
    ("reference.fluxes", "gravity_driving_force", "fluidflux", False),
    ("reference.fluxes", "spatial_fluid_flux", "fluidflux", False),
    ("reference.fluxes", "mixing_entropy", "fickeanmobility", True),
    ("reference.fluxes", "fluid_chemical_potential", "fickeanmobility", True),
    ("reference.fluxes", "solute_flux_relative", "soluteflux", False),
    ("reference.fluxes", "acceleration_driving_force", "dropping_accn", False),
    ("reference.sources", "SpeciesSources.total", "sourcebalance", False),
    ("reference.sources", "first_order_fluid_sink", "", False),
    ("reference.sources", "michaelis_menten", "enzymekineticseq", True),
    ("reference.sources", "strain_energy_source", "strainsrc", True),
]

LAYER1 = [eq for eq in all_equations() if eq.module in LAYER1_MODULES]


def _table_has(module, function, label, departs, table) -> bool:
    return any(eq.module == module and eq.function == function and eq.label == label
               and eq.departs == departs for eq in table)


@pytest.mark.parametrize("module, function, label, departs", REQUIRED,
                         ids=[f"{m.split('.')[-1]}.{f}" for m, f, _l, _d in REQUIRED])
def test_every_issue_2_law_is_listed_with_its_label(module, function, label, departs):
    assert _table_has(module, function, label, departs, LAYER1)


def test_listing_check_rejects_a_missing_law_or_a_wrong_flag():
    # negative control: the same check against a table without `jacobian`, and with the
    # R6 departure of the unidirectional growth tensor unmarked
    without = [eq for eq in LAYER1 if eq.function != "jacobian"]
    assert not _table_has("reference.kinematics", "jacobian", "massbalcurr", False, without)
    assert not _table_has("reference.kinematics", "unidirectional_growth", "isotropicgrowth",
                          False, LAYER1)


def _resolve(module: str, function: str):
    obj = importlib.import_module(module)
    for part in function.split("."):
        obj = getattr(obj, part)
    return obj


@pytest.mark.parametrize("eq", LAYER1, ids=lambda eq: f"{eq.module.split('.')[-1]}.{eq.function}")
def test_every_listed_function_exists_and_departures_name_a_reading(eq):
    assert callable(_resolve(eq.module, eq.function)) or isinstance(
        _resolve(eq.module, eq.function), property)
    if eq.departs:
        assert eq.reading, f"{eq.function} departs from print without a register entry"
    if eq.reading:
        assert list(READINGS.glob(f"{eq.reading}-*.md")), f"no docs/readings/{eq.reading}-*.md"


def test_resolution_check_rejects_a_misspelt_function():
    # negative control: a table entry naming a function that does not exist
    with pytest.raises(AttributeError):
        _resolve("reference.kinematics", "cavitation_splitt")


COUPLED = [eq for eq in all_equations() if eq.module == "reference.coupling"]


def test_coupled_problem_lists_its_equations():
    labels = {eq.label for eq in COUPLED}
    assert {"massbalance1", "fluidflux", "linearmombalance", "enzymekineticseq"} <= labels


@pytest.mark.parametrize("eq", COUPLED, ids=lambda eq: f"coupling.{eq.function}")
def test_every_coupled_entry_resolves_and_names_a_reading(eq):
    assert callable(_resolve(eq.module, eq.function))
    if eq.reading:
        assert list(READINGS.glob(f"{eq.reading}-*.md")), f"no docs/readings/{eq.reading}-*.md"
