"""The order helpers on a worked Richardson/GCI example (register V1) and on synthetic
data."""

import math

import numpy as np
import pytest

from verification.convergence import (
    fitted_order,
    gci,
    gci_asymptotic_ratio,
    observed_orders,
    order_from_three,
    richardson,
)

from ..synthetic import synthetic_study


def test_known_gci_fixture():
    # h = 1, 2, 4 with f = 0.97050, 0.96854, 0.96178 (register V1). The printed
    # p = 1.78618479 differs from the exact ln(0.00676/0.00196)/ln 2 = 1.7861696 by
    # 1.5e-5 (the fixture was made with rounded intermediates), so p is checked to 2e-5
    # and every derived figure to the digits the fixture prints, relative 2e-5.
    f1, f2, f3, r = 0.97050, 0.96854, 0.96178, 2.0
    p = order_from_three(f1, f2, f3, r)
    assert p == pytest.approx(math.log(0.00676 / 0.00196) / math.log(2.0), rel=1e-12)
    assert p == pytest.approx(1.78618479, abs=2e-5)
    assert richardson(f1, f2, r, p) == pytest.approx(0.971300304, abs=1e-7)
    g12 = gci(f1, f2, r, p)
    g23 = gci(f2, f3, r, p)
    # the 1.5e-5 difference in p moves the GCIs by up to 2.5e-5 relative: checked to 5e-5
    assert 100 * g12 == pytest.approx(0.103080, rel=5e-5)
    assert 100 * g23 == pytest.approx(0.356244, rel=5e-5)
    # The fixture's asymptotic ratio 0.997980 is the reciprocal of GCI23 / (r^p GCI12)
    # computed from its own printed GCIs (0.356244 / (3.44898 * 0.103080) = 1.00203):
    # the ratio is exactly f1 / f2 here. Register item V1.
    ratio = gci_asymptotic_ratio(f1, f2, f3, r, p)
    assert ratio == pytest.approx(0.356244 / (2.0**1.78618479 * 0.103080), rel=5e-5)
    assert ratio == pytest.approx(f1 / f2, rel=1e-12)
    assert 1.0 / ratio == pytest.approx(0.997980, rel=5e-6)


def test_orders_on_synthetic_power_law():
    h = 0.5 ** np.arange(1, 6)
    e = 3.0 * h**2.5 * (1 + 0.1 * h)
    assert np.all(np.abs(observed_orders(h, e) - 2.5) < 0.1)
    assert fitted_order(h, e) == pytest.approx(2.5, abs=0.02)


def test_fit_uses_only_finest_three_levels():
    h = 0.5 ** np.arange(1, 7)
    e = np.where(h > 0.1, h**1.0, 0.1 * h**2 / 0.01)   # pre-asymptotic coarse levels
    assert fitted_order(h, e) == pytest.approx(2.0, abs=1e-9)


def _result(p_true, p_expected, cap=math.inf):
    return synthetic_study(0.5 ** np.arange(1, 6), lambda x: {"L2": float(x**p_true)},
                           {"L2": p_expected}, {"L2": 0.1}, {"L2": cap}, dofs=lambda x: 10)


def test_study_result_passes_and_fails():
    assert _result(2.0, 2.0).passed
    # negative controls: a wrong order, and a finest error above its cap
    assert not _result(1.0, 2.0).passed
    assert not _result(2.0, 2.0, cap=1e-9).passed


def test_a_priori_caps():
    from verification.convergence import interpolant_caps, truncation_caps

    assert interpolant_caps({"L2": 2e-4, "H1": 3e-2}) == pytest.approx({"L2": 2e-3, "H1": 0.3})
    # 10 T dt^p max ||d^3 u/dt^3||, u = e^t on [0, 1]: the maximum e is at t = 1
    cap = truncation_caps(lambda t: {"L2": math.exp(t)}, t_end=1.0, dt=0.1, order=2)
    assert cap["L2"] == pytest.approx(10 * 0.01 * math.e, rel=1e-12)
    for bad in ({"dt": 0.0}, {"dt": float("nan")}, {"t_end": -1.0}):
        kw = {"t_end": 1.0, "dt": 0.1, **bad}
        with pytest.raises(ValueError):
            truncation_caps(lambda t: {"L2": 1.0}, order=2, **kw)
    with pytest.raises(ValueError):
        interpolant_caps({"L2": float("nan")})
