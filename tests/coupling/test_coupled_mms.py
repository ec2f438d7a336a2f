"""The coupled manufactured-solution study (quick form) and its negative control."""

import numpy as np

from reference.mechanics.tissue import TissueModel
from verification.coupled_studies import run_study


def test_coupled_axi_q1_lower_orders():
    result = run_study("coupled-axi-q1-lower", quick=True)
    assert result.passed, result.table()


def test_negative_control_wrong_driving_stress_fails(monkeypatch):
    """The lower bound's p = tr(sigma^c)/3 scaled by 1.1 (a 10 % error in the law of
    (equalpr) that drives the flux): the p error stops converging and the study fails on
    p, for that reason."""
    original = TissueModel.fluid_pressure

    def wrong(self, F, fields):
        p, dp, dr = original(self, F, fields)
        return 1.1 * p, 1.1 * dp, 1.1 * dr

    monkeypatch.setattr(TissueModel, "fluid_pressure", wrong)
    result = run_study("coupled-axi-q1-lower", quick=True)
    assert not result.passed
    assert result.observed_order["p_L2"] < 1.0, result.table()
    assert result.observed_order["u_L2"] > 1.75, result.table()   # u does not see p
