"""Newton for the fluid balance: consistent Jacobian (checked by finite differences),
quadratic convergence, and h'' against central differences of the layer-1 h'.

Negative control for each: the Picard Jacobian (h'' dropped) fails the finite-difference
check and converges only linearly, so the same order check rejects it."""

import numpy as np
import pytest

from reference.fluid import fluid_stress_derivative
from reference.transport.fluid import FluidStressLaw, fluid_stress_law
from verification import fluid_studies as fs

from .jacobian_check import fluid_step_fd_error as _fd_check


def _picard(law: FluidStressLaw) -> FluidStressLaw:
    return FluidStressLaw(law.h, law.dh, lambda rho: 0.0 * np.asarray(rho), "picard")


@pytest.mark.parametrize("reading", ["energy", "printed"])
def test_second_derivative_matches_central_differences(reading):
    law = fluid_stress_law(rho0_f_ini=400.0, kappa_f=1e9, reading=reading, cavitation=False)
    rho = np.linspace(405.0, 600.0, 40)
    eps = 1e-4 * rho
    kw = {"rho0_f_ini": 400.0, "kappa_f": 1e9, "reading": reading, "cavitation": False}
    fd = (fluid_stress_derivative(rho + eps, **kw) - fluid_stress_derivative(rho - eps, **kw)) / (2 * eps)
    # central differences: truncation O(eps^2 h'''') ~ 1e-8 relative, round-off ~1e-12/1e-4
    # atol: the printed h'' has a root at rho = 1.5 rho0_ini = 600 (cancellation there)
    np.testing.assert_allclose(law.d2h(rho), fd, rtol=1e-6, atol=1e-6 * np.abs(fd).max())


def test_second_derivative_is_zero_on_the_cavitated_branch():
    law = fluid_stress_law(rho0_f_ini=400.0, kappa_f=1e9)
    assert np.all(law.d2h(np.array([300.0, 399.0])) == 0.0)
    assert np.all(law.d2h(np.array([401.0])) > 0.0)


@pytest.mark.parametrize("case,configuration,scheme", [
    (fs.case_1d, "current", "be"), (fs.case_axi, "current", "cn"),
    (fs.case_3d, "current", "steady"), (fs.case_1d_reference, "reference", "bdf2")])
def test_jacobian_matches_finite_differences(case, configuration, scheme):
    ms, basis, prob = fs.build(case(), 4, 2 if case is not fs.case_3d else 1,
                               configuration=configuration)
    u = ms.u(basis.doflocs, 0.3) * (1 + 0.02 * np.sin(7 * basis.doflocs[0]))
    step = prob.step(u * 0.99, dt=0.1, t_new=0.3, scheme=scheme, u_older=u * 0.98)
    # relative FD error of a smooth residual with eps = 1e-6: ~1e-9
    assert _fd_check(step, u) < 1e-7
    prob.law = _picard(prob.law)
    assert _fd_check(step, u) > 1e-4   # negative control: h'' dropped


def _newton_orders(norms, floor):
    r = np.asarray([n for n in norms if n > floor])
    return np.log(r[2:] / r[1:-1]) / np.log(r[1:-1] / r[:-2])


def _is_quadratic(norms, rel_floor=1e-10):
    """The check: every convergence order ln(r_k+1/r_k)/ln(r_k/r_k-1) above the round-off
    floor is > 1.7 (2 in theory; 1.7 allows the first, pre-asymptotic pair)."""
    p = _newton_orders(norms, rel_floor * norms[0])
    return bool(p.size and p.min() > 1.7), p


def test_newton_converges_quadratically_mms():
    _, basis, prob = fs.build(fs.case_1d(), 32, 1)
    guess = np.full(basis.N, 1.2)      # far from the solution (range 1.1-1.5)
    res = prob.step(guess, dt=np.inf, t_new=0.0, scheme="steady").solve(guess)
    ok, p = _is_quadratic(res.residual_norms)
    print("residual norms", res.residual_norms, "orders", p)
    assert res.converged and ok
    # negative control: the Picard Jacobian (h'' dropped) converges linearly
    prob.law = _picard(prob.law)
    res_p = prob.step(guess, dt=np.inf, t_new=0.0, scheme="steady").solve(guess, max_iter=60)
    ok_p, p_p = _is_quadratic(res_p.residual_norms)
    print("picard", res_p.residual_norms, p_p)
    assert not ok_p


def test_newton_quadratic_with_tendon_values():
    """One backward-Euler step of the swelling bath problem (TENDON, SWELLING values),
    dt = 1 s, 1D P1: the residual norms are reported and quadratic."""
    from verification.fluid_studies import swelling_problem

    prob, u0 = swelling_problem(n=16, geometry="1d")
    res = prob.step(u0, dt=1.0, t_new=1.0, scheme="be").solve(u0)
    ok, p = _is_quadratic(res.residual_norms)
    print("residual norms", [f"{r:.3e}" for r in res.residual_norms], "orders", p)
    assert res.converged and ok
