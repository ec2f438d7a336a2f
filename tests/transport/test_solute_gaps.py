"""Tensor D-bar, Neumann flux data, the SUPG norm's reaction part and the BDF2 mass
bookkeeping of the solute solver (the gaps a review found), each with its negative control."""

from __future__ import annotations

import numpy as np
import pytest
import sympy as sp

from mms import solute as ms
from mms.fluxes import GAS_CONSTANT
from reference.fem.spaces import interval_mesh, scalar_basis
from reference.transport import solute as so
from verification import solute_studies as st

from .jacobian_check import assert_jacobian_matches, jacobian_without_rate_term

R, Z = ms.coordinates("axisymmetric")


# --------------------------------------------------------------------------- order studies


@pytest.mark.parametrize("name", sorted(st.VARIANT_RUNS))
def test_variant_study_quick(name):
    result = st.VARIANT_RUNS[name](True)
    assert result.passed, result.table()


@pytest.mark.slow
@pytest.mark.parametrize("name", sorted(st.VARIANT_RUNS))
def test_variant_study_full(name):
    result = st.VARIANT_RUNS[name](False)
    assert result.passed, result.table()


@pytest.mark.parametrize("order,levels", [(1, (4, 8, 16)), (2, (2, 4, 8))])
@pytest.mark.parametrize("wrong", ["C", "isotropic"])
def test_wrong_diffusivity_fails_tensor_order_study(order, levels, wrong):
    """Negative controls of the tensor study: C = F^T F in place of b = F F^T in the solver,
    or the paper's constant isotropic D0 (R40) against the pushed-forward D-bar."""
    case = st.tensor_case("diffusive")
    kw = {"wrong_F": "C"} if wrong == "C" else {"D": case.D0, "div_D": None}
    result = st.spatial_study("neg", "axisymmetric", order, "diffusive", levels, case=case,
                              build_kw=kw)
    assert not result.passed, result.table()


def _polynomial_tensor_problem(drop_div_D: bool = False, order: int = 2,
                               tau: str = "tezduyar"):
    """Axisymmetric Q2 problem whose exact solution lies in the space, with the tensor
    D-bar of F_AXI (polynomial, so div D is not zero) and variable rho^f."""
    rho = 1 + R**2 / 2 + Z / 2 + R * Z / 4
    D_s = sp.Rational(1, 10) * st.M_S / (GAS_CONSTANT * st.THETA)
    D = ms.pushed_forward_diffusivity(D_s=D_s, F=st.F_AXI, theta=st.THETA, M_s=st.M_S, dim=2)
    case = st.Case("axisymmetric", rho, (R * (1 - R) / 2, 1 + R**2 / 2), 2 + R**2 / 2 + Z / 3,
                   D, F=st.F_AXI, D0=0.1)
    man, src = st.compile_case(case)
    space = st.make_space("axisymmetric", order, 3)
    kw = {"D": st.solver_diffusivity(case, space)}
    if drop_div_D:
        kw["div_D"] = None
    prob = st.build_problem(man, space, src, tau=tau, **kw)
    return man, space, prob


def test_strong_residual_of_exact_solution_vanishes_with_tensor_D():
    """R(rho_h) = drho/dt + A(rho) - div[D grad rho] - pi^s - f at every quadrature point is
    zero for the interpolant of an exact solution in Q2: the SUPG residual carries the
    whole div[D-bar grad rho] = D : grad grad rho + (div D) . grad rho + (D grad rho)_r / r.
    Negative control: without div D the same check fails."""
    man, space, prob = _polynomial_tensor_problem()
    u = man.exact(space.basis.doflocs)
    T = prob._terms(u, 0.0, 0.0, u, np.inf)
    scale = np.abs(man.forcing(space.x)).max()
    # 1e-11 relative: round-off of the central-difference Hessians (1/eps) and the 1/r term
    assert np.abs(T["strong"]).max() < 1e-11 * scale
    _, space, bad = _polynomial_tensor_problem(drop_div_D=True)
    Tb = bad._terms(u, 0.0, 0.0, u, np.inf)
    assert np.abs(Tb["strong"]).max() > 1e-3 * scale


@pytest.mark.parametrize("tau", ["tezduyar", "brooks-hughes"])
def test_jacobian_with_tensor_D_matches_finite_differences(tau):
    _, _, prob = _polynomial_tensor_problem(order=2, tau=tau)
    assert_jacobian_matches(prob, seed=1)


def test_jacobian_check_rejects_dropped_rate_term_with_tensor_D():
    """Negative control of the check above: the Jacobian without (alpha0/dt) M fails it."""
    _, _, prob = _polynomial_tensor_problem(order=2, tau="tezduyar")
    with pytest.raises(AssertionError):
        assert_jacobian_matches(prob, seed=1, jacobian=jacobian_without_rate_term(prob))


def test_pushed_forward_diffusivity_field_is_D0_b():
    """At every quadrature point the layer-1 push-forward gives D0 (F F^T)[:2, :2] (the
    sympy twin's value); C = F^T F (negative control) does not."""
    case = st.tensor_case("diffusive")
    space = st.make_space("axisymmetric", 1, 3)
    man, _ = st.compile_case(case)
    D = st.solver_diffusivity(case, space)
    # 1e-12: float evaluation of the same product, R theta / M_s cancelled in float
    np.testing.assert_allclose(D, man.D_tensor(space.x), rtol=1e-12, atol=1e-14)
    assert not np.allclose(st.solver_diffusivity(case, space, "C"), man.D_tensor(space.x),
                           rtol=1e-2)


def test_neumann_negative_controls_fail():
    """The Neumann studies with the flux data flipped (-h) or dropped (h = 0) fail."""
    for geometry, order, levels in (("1d", 1, (8, 16, 32, 64)), ("axisymmetric", 2, (2, 4, 8))):
        for sign in (-1.0, 0.0):
            result = st.spatial_study("neg", geometry, order, "diffusive", levels,
                                      case=st.neumann_case(geometry),
                                      build_kw={"neumann_sign": sign, "check_sign": False})
            assert not result.passed, result.table()


# --------------------------------------------------------------------------- bookkeeping


def _closed_problem(n=32, order=1, inflow=0.0):
    """Original form, a . n = 0 at both ends (m^f = x (1 - x)), Michaelis-Menten sink, and
    an optional constant inward diffusive flux h = ``inflow`` at x = 1."""
    x = sp.Symbol("x", real=True)
    man = ms.manufacture(geometry="1d", form="original", rho_s=sp.Integer(0),
                         m_f=(x * (1 - x),), rho_f=2 + x / 2, D=1e-3, source=ms.no_source())
    space = so.SoluteSpace(scalar_basis(interval_mesh(n), order, extra=4), "1d")
    neumann = None
    if inflow:
        neumann = [(st.side_facets(space, ("x=1",)),
                    lambda xq, nq, t: np.full(xq.shape[1:], inflow))]
    prob = so.SoluteProblem(space=space, D=1e-3, fluid=st.fluid_of(man, space),
                            source=so.michaelis_menten_source(**st.MM), form="original",
                            tau="tezduyar", neumann=neumann)
    xd = space.basis.doflocs[0]
    return prob, 0.5 + 0.4 * np.cos(3 * np.pi * xd)


@pytest.mark.parametrize("scheme", ["be", "bdf2"])
@pytest.mark.parametrize("order,inflow", [(1, 0.0), (2, 0.0), (1, 0.05), (2, 0.05)])
def test_mass_balance_exact_for_be_and_bdf2(scheme, order, inflow):
    """No Dirichlet data, a . n = 0: m_N - m_0 = converted_N + inflow_N to solver tolerance
    (Newton residual 1e-11 per step, 20 steps: 1e-10), for BE and BDF2, with and without
    Neumann inflow."""
    prob, u0 = _closed_problem(order=order, inflow=inflow)
    mar = prob.march(u0, t0=0.0, dt=0.05, n_steps=20, scheme=scheme)
    assert abs(mar.converted[-1]) > 1e-2                    # the source did convert mass
    if inflow:
        # 20 steps x 0.05 s x 0.05 kg/m^2/s = 0.05: the bookkeeping of a constant inflow
        assert mar.inflow[-1] == pytest.approx(0.05, rel=1e-12)
    balance = mar.mass[-1] - mar.mass[0] - mar.converted[-1] - mar.inflow[-1]
    assert abs(balance) < 1e-10 * max(1.0, abs(mar.mass[0]))


def test_rectangle_rule_bookkeeping_fails_for_bdf2():
    """Negative control: the BE rectangle rule sum_n dt S_n (the old bookkeeping) applied to
    a BDF2 march misses the balance by far more than solver tolerance."""
    prob, u0 = _closed_problem(order=1)
    mar = prob.march(u0, t0=0.0, dt=0.05, n_steps=20, scheme="bdf2", record=True)
    rect = sum(0.05 * prob.space.integrate(prob.source(prob.space.interpolate(u)[0])[0])
               for u in mar.states[1:])
    assert abs(mar.mass[-1] - mar.mass[0] - rect) > 1e-6


# --------------------------------------------------------------------------- SUPG norm


def test_supg_norm_reaction_part_closed_form():
    """u_h = 0 against exact x on (0, 1): |||e|||^2 = D + tau a^2 + sigma / 3 for constant
    D, tau, a, sigma. Negative control: without the reaction part the closed form fails."""
    space = so.SoluteSpace(scalar_basis(interval_mesh(8), 2), "1d")
    x = space.x[0]
    D, tau, a, sigma = 0.3, 0.2, 1.5, 2.0
    kw = {"exact": x, "grad_exact": np.ones((1,) + x.shape), "a": np.full((1,) + x.shape, a),
          "D": D, "tau": tau}
    full = so.solute_errors(space, np.zeros(space.ndofs), sigma=sigma, **kw)["SUPG"]
    # 1e-14: the integrands are polynomials of degree <= 2, integrated exactly
    assert full == pytest.approx(np.sqrt(D + tau * a**2 + sigma / 3), rel=1e-14)
    without = so.solute_errors(space, np.zeros(space.ndofs), **kw)["SUPG"]
    assert without != pytest.approx(np.sqrt(D + tau * a**2 + sigma / 3), rel=1e-3)
    with pytest.raises(ValueError, match="sigma"):
        so.solute_errors(space, np.zeros(space.ndofs), sigma=-1.0, **kw)


def test_reaction_coefficient_of_sources():
    rho = np.linspace(0.0, 2.0, 5)
    np.testing.assert_allclose(so.reaction_coefficient(so.first_order_source(k=2.0), rho), 2.0)
    sig = so.reaction_coefficient(so.michaelis_menten_source(**st.MM), rho)
    assert np.all(sig > 0)                               # consumption: sigma > 0


# --------------------------------------------------------------------------- bad input


def test_bad_tensor_and_neumann_input():
    space = st.make_space("axisymmetric", 1, 2)
    fl = so.uniform_flow(space.dx.shape, 2, velocity=[0.0, 1.0])
    eye = np.broadcast_to(np.eye(2)[:, :, None, None], (2, 2) + space.dx.shape).copy()
    kw = {"space": space, "fluid": lambda t: fl}
    so.SoluteProblem(D=eye, **kw)                              # fine
    skew = eye.copy()
    skew[0, 1] += 0.5
    with pytest.raises(ValueError, match="symmetric"):
        so.SoluteProblem(D=skew, **kw)
    with pytest.raises(ValueError, match="positive semi-definite"):
        so.SoluteProblem(D=-eye, **kw)
    with pytest.raises(ValueError, match="shape"):
        so.SoluteProblem(D=eye[:, :, :1], **kw)
    with pytest.raises(ValueError, match="div_D"):
        so.SoluteProblem(D=eye, grad_D=np.zeros((2,) + space.dx.shape), **kw)
    with pytest.raises(ValueError, match="div_D"):
        so.SoluteProblem(D=1.0, div_D=np.zeros((2,) + space.dx.shape), **kw)
    interior = np.setdiff1d(np.arange(space.basis.mesh.facets.shape[1]),
                            space.basis.mesh.boundary_facets())
    with pytest.raises(ValueError, match="neumann: facet"):
        so.SoluteProblem(D=1.0, neumann=[(interior[:1], lambda x, n, t: 0.0)], **kw)
    with pytest.raises(ValueError, match="F must have shape"):
        so.pushed_forward_diffusivity(space, F=np.eye(3), D_s=1.0, theta=300.0, M_s=0.1)


# --------------------------------------------------------------------------- R51 report


def test_supg_monotonicity_report_p1_monotone_p2_not():
    """The facts R51 quotes from :func:`verification.solute_studies.supg_monotonicity`:
    P1 SUPG (both tau) has no undershoot beyond round-off at any Pe_h, P2 SUPG undershoots
    by more than 1 % between nodes from Pe_h = 2 and at the nodes at Pe_h = 5 and 15 (the
    P1 rows are the metric's negative control: the same threshold passes them)."""
    rows = st.supg_monotonicity(pe_h=(1.0, 2.0, 5.0, 15.0))
    for r in rows:
        assert r["overshoot"] < 1e-12, r
        if r["order"] == 1 or r["Pe_h"] <= 1.0:
            assert r["undershoot"] < 1e-12, r
        else:
            assert r["undershoot"] > 1e-2, r
            if r["Pe_h"] >= 5.0:
                assert r["nodal_undershoot"] > 1e-2, r
