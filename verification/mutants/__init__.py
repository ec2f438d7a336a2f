"""Mutation testing: a catalogue of deliberate errors and the tests and studies that see them.

An oracle is worth what its tests can detect. Each mutant of
:mod:`verification.mutants.catalogue` is one plausible error (a coefficient x1.1 or x0.9, a
sign, a dropped term, a perturbed step weight, a weakened solver), applied without editing
a file: the environment variable ``GROWTHREF_MUTANT=NAME`` makes a fresh process replace
one object at its start (:mod:`verification.mutants.patching`). For a pytest session the
hook is ``pytest_configure`` in ``tests/conftest.py``, which calls :func:`apply_requested`.

:mod:`verification.mutants.runner` runs, per mutant and each in a fresh subprocess, the
test files mapped to it (``pytest -x``: killed or survived, and the first test that failed)
and the quick forms of the studies of its equation (which of them see it), and writes the
kill score. ``growthref mutants --list`` / ``growthref mutants [--quick] [--only NAME ...]
[--json PATH]``.
"""

from __future__ import annotations

from verification.mutants.catalogue import (ALIASES, EQUIVALENT, LAYERS, Equivalent, Mutant,
                                            apply, by_name, catalogue)
from verification.mutants.patching import ENV_VAR, MutantError, requested

__all__ = ["ALIASES", "ENV_VAR", "EQUIVALENT", "LAYERS", "Equivalent", "Mutant", "MutantError",
           "apply", "apply_requested", "by_name", "catalogue", "requested"]


class _Header:
    """A pytest plugin that names the applied mutant in the session header."""

    def __init__(self, name: str):
        self.name = name

    def pytest_report_header(self, config):
        return f"mutant: {self.name} ({ENV_VAR})"


def apply_requested(config=None) -> Mutant | None:
    """Apply the mutant named by ``GROWTHREF_MUTANT`` (none if unset); with a pytest
    ``config``, name it in the session header and turn a bad name into a usage error."""
    name = requested()
    if name is None:
        return None
    try:
        m = apply(name)
    except MutantError as exc:
        if config is None:
            raise
        import pytest

        raise pytest.UsageError(f"{ENV_VAR}={name}: {exc}") from None
    if config is not None:
        config.pluginmanager.register(_Header(name), "growthref-mutant")
    return m
