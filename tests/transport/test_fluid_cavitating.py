"""The fluid balance across the cavitation switch (studies fluid-*-cavitating).

The quick form of each registered study passes; its negative control, the cavitation
switch dropped from the solver's law (the manufactured solution keeps it), fails the same
study for its reason: the order and the a-priori cap of rho in the cavitated region (and,
in 1D, of the stress). The analysis behind the studies' discretisation is pinned too: with
the quadrature-point stress of the other studies the steady discrete problem has several
roots or none (a discontinuous residual), with the nodal stress and lumped zeroth-order
terms exactly one; the L1-contraction bound of 1D P1 holds on every level; the Jacobian of
the new options is the derivative of their residual (a dropped term fails the check).
"""

import numpy as np
import pytest

from reference.fem.newton import NewtonError, newton
from reference.fem.spaces import scalar_errors
from reference.transport.fluid import FluidStressLaw, steady_state
from verification import fluid_studies as fs

from .jacobian_check import fluid_step_fd_error as _fd_error

STUDIES = {"fluid-1d-p1-cavitating": ("1d", 1, (8, 16, 32, 64)),
           "fluid-1d-p2-cavitating": ("1d", 2, (4, 8, 16, 32)),
           "fluid-axi-p1-cavitating": ("axisymmetric", 1, (8, 16, 32))}


@pytest.fixture(scope="module")
def quick():
    from verification.convergence import load_studies

    registry = load_studies()
    return {name: registry[name].run(True) for name in STUDIES}


@pytest.mark.parametrize("name", list(STUDIES))
def test_cavitating_study_quick_passes(name, quick):
    result = quick[name]
    assert result.passed, "\n" + result.table()
    assert set(result.expected_order) == set(fs.CAVITATING_NORMS)


@pytest.mark.parametrize("name", list(STUDIES))
def test_cavitation_switch_ignored_fails(name, quick):
    """The law without the switch (tension carried where rho < rho0_ini) in the solver,
    the same levels and the same a-priori caps: rho at the cavitated points is then set
    by a diffusion that is not there, so rho_cav fails both its order (~0, not 2) and its
    cap (measured by 80x to 460x); in 1D the stress fails too."""
    geometry, order, ns = STUDIES[name]
    result = fs.cavitating_study(fs.case_cavitating(geometry), order, ns,
                                 study="negative-control", solver_cavitation=False,
                                 caps=quick[name].finest_cap)
    assert not result.passed, "\n" + result.table()
    assert "rho_cav_max" in result.failing_norms(), "\n" + result.table()
    assert result.observed_order["rho_cav_max"] < 1.0, "\n" + result.table()
    assert result.finest_error("rho_cav_max") > 10 * result.finest_cap["rho_cav_max"], \
        "\n" + result.table()
    if geometry == "1d":
        assert {"h_L2", "h_H1"} <= result.failing_norms(), "\n" + result.table()


def test_l1_contraction_bound_holds_on_every_level(quick):
    """1D P1: the stiffness is an M-matrix with zero column sums, so the discrete L1
    contraction bounds sum_j m_j c_j |u_j - rho(x_j)| by ||F(I_h rho)||_1 (the residual of
    the exact field's interpolant) on every level, and the bound goes to zero (measured
    per-pair rates 2.0, 1.4, 1.7: the rows cut by the jump of rho are O(h) each)."""
    result = quick["fluid-1d-p1-cavitating"]
    errors = result.l1_errors
    assert all(e <= b for e, b in zip(errors, result.l1_bounds)), (errors, result.l1_bounds)
    rates = np.log2(np.array(result.l1_bounds[:-1]) / np.array(result.l1_bounds[1:]))
    assert np.all(rates > 1.0), rates


# --------------------------------------------------------------------------- the analysis
def _consistent_threshold_roots(order: int, n: int, stress: str, reaction: str):
    """Roots of the steady discrete problem of the first attempt's field (jump 0, 1D) with
    a cavitated interval [0, x*): for every x* between the law's evaluation points in
    [0.2, 0.7] hold that cavitation pattern fixed in the law (a smooth problem), solve, and
    keep the solutions whose own pattern is the one assumed. Returns their x*."""
    case = fs.case_cavitating("1d", jump=0)
    ms, basis, prob = fs.build(case, n, order, stress=stress, reaction=reaction)
    exact = ms.u(basis.doflocs, 0.0)
    nodal = stress == "nodal"
    x = basis.doflocs[0] if nodal else prob.x[0]
    ex_at = ms.u(basis.doflocs if nodal else prob.x, 0.0)
    band = (x > 0.2) & (x < 0.7)
    found = []
    for thr in np.append(np.sort(x[band]), 0.7):
        mask = np.where(band, x >= thr, ex_at >= 1.0)
        prob.law = FluidStressLaw(
            lambda r, m=mask: np.where(m, 1.0 / r - 1.0, 0.0),
            lambda r, m=mask: np.where(m, -1.0 / r**2, 0.0),
            lambda r, m=mask: np.where(m, 2.0 / r**3, 0.0))
        st = prob.step(exact, dt=np.inf, t_new=0.0, scheme="steady")
        try:
            u = newton(st.residual, st.jacobian, exact, atol=1e-12 * st.scale(exact),
                       rtol=0.0, max_iter=30).x
        except NewtonError:
            continue
        at = u if nodal else np.asarray(basis.interpolate(u))
        if np.array_equal(at >= 1.0, mask):
            found.append(float(thr))
    return found


def test_quadrature_stress_has_several_roots_nodal_stress_one():
    """P1, n = 16: the quadrature-point stress (the default) gives three discrete roots
    with the free boundary before x = 0.445, 0.469, 0.493 (measured); the nodal stress with
    lumped zeroth-order terms exactly one (the injectivity argument of the section
    comment). The same enumeration, only the discretisation differs."""
    quad = _consistent_threshold_roots(1, 16, "quadrature", "consistent")
    nodal = _consistent_threshold_roots(1, 16, "nodal", "lumped")
    assert len(quad) >= 2, quad
    assert len(nodal) == 1, nodal


def test_quadrature_stress_p2_has_no_root_near_the_field():
    """P2, n = 8: no cavitated interval [0, x*) reproduces itself with the quadrature-point
    stress (the residual jumps across every candidate; the first attempt's Newton did not
    converge there in 30 iterations, as here); with the nodal stress and lumped terms
    the (unique) root is found by the same Newton from the same start, its cavitated set
    not an interval (x = 0.3125, 0.375 active by 1e-5, x = 0.4375 cavitated: the layer next
    to the free boundary), so the enumeration finds no interval for either."""
    assert _consistent_threshold_roots(2, 8, "quadrature", "consistent") == []
    case = fs.case_cavitating("1d", jump=0)
    ms, basis, prob = fs.build(case, 8, 2)
    with pytest.raises(NewtonError):
        steady_state(prob, ms.u(basis.doflocs, 0.0))
    ms, basis, prob = fs.build(case, 8, 2, ms=ms, stress="nodal", reaction="lumped",
                               lumped=True)
    res = steady_state(prob, ms.u(basis.doflocs, 0.0))     # the same solver as above
    assert res.converged


def test_quadrature_stress_spurious_root_at_n32():
    """P1, n = 32, Newton from the interpolant (the first attempt's run): it converges,
    to a genuine root (|R| ~ 1e-14) that is not the discrete solution of the field: a dip
    to rho = 0.56 at x = 0.4375, L2 error 6.5e-2 against 1e-3 at n = 16."""
    case = fs.case_cavitating("1d", jump=0)
    ms, basis, prob = fs.build(case, 32, 1)
    exact = ms.u(basis.doflocs, 0.0)
    res = steady_state(prob, exact)
    err = scalar_errors(basis, res.x, lambda x: ms.u(x, 0.0), lambda x: ms.grad_u(x, 0.0),
                        "1d")
    assert res.converged and res.residual_norms[-1] < 1e-12
    assert err["L2"] > 5e-2, err
    dip = int(np.flatnonzero(np.isclose(basis.doflocs[0], 0.4375))[0])
    assert res.x[dip] < 0.6, res.x[dip]


# --------------------------------------------------------------------------- the options
@pytest.mark.parametrize("stress,reaction,order", [
    ("nodal", "lumped", 1), ("nodal", "lumped", 2), ("nodal", "consistent", 2),
    ("quadrature", "lumped", 2)])
def test_option_jacobian_matches_finite_differences(stress, reaction, order):
    """Away from the kink (the compressive 1D field, rho > rho0_ini) the Jacobian of each
    option is the derivative of its residual; negative control: the law's derivative that
    only the Jacobian uses dropped (nodal stress: the residual interpolates h(rho_a), its
    Jacobian needs h'; quadrature stress: the residual's h'(rho) GRAD rho, its Jacobian
    h''), the residual itself unchanged, fails the check."""
    ms, basis, prob = fs.build(fs.case_1d(), 4, order, stress=stress, reaction=reaction)
    u = ms.u(basis.doflocs, 0.0) * (1 + 0.02 * np.sin(7 * basis.doflocs[0]))
    step = prob.step(u * 0.99, dt=0.1, t_new=0.3, scheme="be")
    # relative FD error of a smooth residual with eps = 1e-6: ~1e-9
    assert _fd_error(step, u) < 1e-7
    law = prob.law
    r0 = step.residual(u)
    zero = lambda r: 0.0 * np.asarray(r)                                    # noqa: E731
    prob.law = (FluidStressLaw(law.h, zero, law.d2h, "no-dh") if stress == "nodal" else
                FluidStressLaw(law.h, law.dh, zero, "no-d2h"))
    assert np.array_equal(step.residual(u), r0)          # only the Jacobian is wrong
    assert _fd_error(step, u) > 1e-3


def test_options_are_checked():
    ms, basis, _ = fs.build(fs.case_1d(), 4, 1)
    with pytest.raises(ValueError, match="stress must be one of"):
        fs.build(fs.case_1d(), 4, 1, ms=ms, stress="nodes")
    with pytest.raises(ValueError, match="reaction must be one of"):
        fs.build(fs.case_1d(), 4, 1, ms=ms, reaction="lump")
