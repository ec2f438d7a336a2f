"""Shared test configuration: floating-point errors raise, hypothesis profiles."""

import os

import numpy as np
import pytest
from hypothesis import HealthCheck, settings

settings.register_profile("dev", deadline=None, max_examples=60,
                          suppress_health_check=[HealthCheck.too_slow])
settings.register_profile("ci", deadline=None, max_examples=60, derandomize=True,
                          suppress_health_check=[HealthCheck.too_slow])
# derandomized unless asked otherwise (HYPOTHESIS_PROFILE=dev draws new examples each run):
# the same suite gives the same verdict on every machine and every run
settings.load_profile(os.environ.get("HYPOTHESIS_PROFILE", "ci"))


@pytest.fixture(autouse=True)
def _raise_on_floating_point_errors():
    old = np.seterr(all="raise", under="ignore")
    yield
    np.seterr(**old)


# ----------------------------------------------------------------- mutation testing
def pytest_configure(config):
    """GROWTHREF_MUTANT=NAME applies one mutant of ``verification.mutants`` to this session,
    before any test module is imported (unset: nothing happens)."""
    if os.environ.get("GROWTHREF_MUTANT"):
        from verification.mutants import apply_requested

        apply_requested(config)
