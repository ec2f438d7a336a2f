"""Imports go one way: pointwise laws -> generic FE machinery -> physics (integrands and the
field problems of one physics) -> the coupled problem.

- layer 1 (``reference/*.py``): numpy only, no scikit-fem, no ``reference.fem`` and nothing
  above;
- ``reference/fem/``: generic discretisation (spaces, assembly patterns, the field-problem
  contract, time integration, Newton, linear solvers, meshes, output); it imports layer 1
  and scikit-fem, never a physics package or the coupling;
- ``reference/transport/``, ``reference/mechanics/``: the integrands of one physics and its
  field problems (``mechanics.assembly``, ``mechanics.solver``, ``transport.fluid``,
  ``transport.solute``); they import layer 1 and ``fem``, the mechanics never the
  transport, and neither ``reference.coupling``;
- ``reference/coupling/``: anything below.

Checked on the source (the import statements of every module, including function-level
imports), with a negative control: the checker flags a planted upward import.
"""

from __future__ import annotations

import ast
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[2] / "reference"
LAYER1 = {"parameters", "tensor", "validation", "kinematics", "collagen", "fluid", "fluxes",
          "sources", "registry"}
FORBIDDEN = {
    "layer1": ("skfem", "reference.fem", "reference.transport", "reference.mechanics",
               "reference.coupling"),
    "fem": ("reference.transport", "reference.mechanics", "reference.coupling"),
    "transport": ("reference.coupling",),
    "mechanics": ("reference.coupling", "reference.transport"),
}


def imports(source: str) -> set[str]:
    out = set()
    for node in ast.walk(ast.parse(source)):
        if isinstance(node, ast.Import):
            out |= {a.name for a in node.names}
        elif isinstance(node, ast.ImportFrom) and node.module and node.level == 0:
            out.add(node.module)
    return out


def layer_of(path: Path) -> str | None:
    rel = path.relative_to(ROOT)
    if len(rel.parts) == 1:
        return "layer1" if rel.stem in LAYER1 else None
    return rel.parts[0] if rel.parts[0] in FORBIDDEN else None


def violations(path: Path, source: str | None = None) -> list[str]:
    layer = layer_of(path)
    if layer is None:
        return []
    src = path.read_text() if source is None else source
    return sorted(m for m in imports(src)
                  if any(m == f or m.startswith(f + ".") for f in FORBIDDEN[layer]))


MODULES = sorted(p for p in ROOT.rglob("*.py") if layer_of(p) is not None)


@pytest.mark.parametrize("path", MODULES, ids=lambda p: str(p.relative_to(ROOT)))
def test_imports_go_one_way(path):
    assert not violations(path), f"{path.relative_to(ROOT)} imports {violations(path)}"


def test_every_layer_is_checked():
    assert {layer_of(p) for p in MODULES} == set(FORBIDDEN)


def test_checker_flags_an_upward_import():
    fem = ROOT / "fem" / "assembly.py"
    planted = fem.read_text() + "\n\ndef f():\n    from reference.mechanics.fbar import x\n"
    assert violations(fem, planted) == ["reference.mechanics.fbar"]
