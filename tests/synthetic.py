"""A StudyResult with made-up levels, for the tests of what is done with a study's result
(its verdict, its record, its figures, the CLI's report): nothing is solved."""

from __future__ import annotations

from collections.abc import Callable, Sequence

from verification.convergence import Level, StudyResult


def synthetic_study(h: Sequence[float], errors: Callable[[float], dict], expected: dict,
                    tolerance: dict, cap: dict | None = None, *, name: str = "synthetic",
                    equation: str = "none", dofs: Callable[[float], int] = lambda x: int(4 / x),
                    wall_s: float = 0.0, **fields) -> StudyResult:
    """Levels at the mesh sizes ``h`` with the norms ``errors(h)``; ``fields`` go to
    StudyResult (provenance, units, ...)."""
    levels = [Level(h=float(x), dt=None, dofs=dofs(x), errors=errors(x), wall_s=wall_s)
              for x in h]
    return StudyResult(study=name, equation=equation, levels=levels,
                       expected_order=expected, tolerance=tolerance,
                       finest_cap={} if cap is None else cap, **fields)
