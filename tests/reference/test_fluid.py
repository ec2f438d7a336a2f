"""The fluid: stored energy, stress, tangent, cavitation, and the evidence for R3/R4.

Each check is a function returning a violation, applied to the law and, as a negative
control, to a deliberately wrong law that it must reject.
"""

import math

import numpy as np
import pytest
from hypothesis import assume, example, given
from hypothesis import strategies as st
from hypothesis.extra.numpy import arrays
from scipy.special import jn_zeros

from reference import fluid as fl
from reference import kinematics as kin
from reference.parameters import GEOMETRY, SWELLING, TENDON
from reference.tensor import det, inv, rotation, transpose

from ..strategies import rotations as wide_rotations
from ..strategies import wide_deformations

KAPPA = TENDON.kappa_f
small = arrays(float, (3, 3), elements=st.floats(-0.3, 0.3))
rho_fluid = st.floats(360.0, 440.0)
RHO_SAT = 400.0


def deformation(A):
    F = np.eye(3) + A
    assume(det(F) > 0.3)
    return F


def J_star_of(F, rho0_f):
    return det(F) / (rho0_f / RHO_SAT)


def away_from_kink(F, rho0_f, margin=1e-3):
    assume(abs(J_star_of(F, rho0_f) - 1.0) > margin)


# ------------------------------------------------------------------ finite differences

def fd_gradient(fun, F, h):
    """Central differences d fun / dF_kL, shape of F (scalar fun) or fun + (3, 3)."""
    cols = []
    for k in range(3):
        for L in range(3):
            dF = np.zeros((3, 3))
            dF[k, L] = h
            cols.append((fun(F + dF) - fun(F - dF)) / (2 * h))
    out = np.stack(cols, axis=-1)
    return out.reshape(out.shape[:-1] + (3, 3))


def piola_vs_energy_violation(piola, F, rho0_f):
    """max |P - dPsi/dF| / (|P| + kappa h-scale): P must derive from Psi^f per reference volume."""
    def psi(G):
        return fl.fluid_stored_energy(G, rho0_f=rho0_f, rho0_f_sat=RHO_SAT, kappa_f=KAPPA)
    dpsi = fd_gradient(psi, F, 1e-6)
    P = piola(F)
    return np.max(np.abs(P - dpsi)) / (KAPPA * 1e-3 + np.max(np.abs(P)))


def P_energy(F, rho0_f):
    return fl.fluid_first_piola(F, rho0_f=rho0_f, rho0_f_sat=RHO_SAT, kappa_f=KAPPA)


# Central differences with h = 1e-6 on an energy of size kappa ~ 1e9: the truncation error
# is O(h^2 kappa) ~ 1e-3 Pa and round-off O(eps kappa / h) ~ 2e2 Pa on stresses of 1e7-1e8
# Pa, so a relative 1e-5 is far above both and far below an O(1) error of a wrong law.
FD_TOL = 1e-5


@given(small, rho_fluid)
def test_first_piola_is_the_derivative_of_the_stored_energy(A, rho0_f):
    F = deformation(A)
    away_from_kink(F, rho0_f)
    assert piola_vs_energy_violation(lambda G: P_energy(G, rho0_f), F, rho0_f) < FD_TOL


def test_energy_check_rejects_the_printed_h_and_the_Fef_piola_transform():
    # negative controls: (a) h printed as 1/2 kappa (J-1)^2 is not dPsi/dJ;
    # (b) the printed transform with F^ef, P = J^ef h F^ef^-T, misses the factor J^gf
    F = np.diag([0.98, 0.97, 0.99])
    rho0_f = 410.0
    printed = lambda G: fl.fluid_first_piola(G, rho0_f=rho0_f, rho0_f_sat=RHO_SAT,
                                             kappa_f=KAPPA, reading="printed")
    assert piola_vs_energy_violation(printed, F, rho0_f) > 0.5

    def with_Fef(G):
        Fgf = kin.fluid_growth(rho0_f, rho0_f_sat=RHO_SAT, saturated=True)
        Fef, _ = kin.cavitation_split(G, Fgf)
        h = fl.fluid_mean_stress(det(Fef), kappa_f=KAPPA)
        return det(Fef) * h * transpose(inv(Fef))
    assert piola_vs_energy_violation(with_Fef, F, rho0_f) > 1e-3


def tangent_violation(piola, tangent, F):
    A_fd = fd_gradient(piola, F, 1e-6)
    A = tangent(F)
    return np.max(np.abs(A - A_fd)) / (KAPPA * 1e-3 + np.max(np.abs(A)))


@pytest.mark.parametrize("reading", ["energy", "printed"])
@pytest.mark.parametrize("cavitation", [True, False])
@given(A=small, rho0_f=rho_fluid)
def test_tangent_matches_central_differences_of_the_stress(A, rho0_f, reading, cavitation):
    F = deformation(A)
    away_from_kink(F, rho0_f)
    kw = {"rho0_f": rho0_f, "rho0_f_sat": RHO_SAT, "kappa_f": KAPPA, "reading": reading,
              "cavitation": cavitation}
    assert tangent_violation(lambda G: fl.fluid_first_piola(G, **kw),
                             lambda G: fl.fluid_tangent(G, **kw), F) < FD_TOL


def test_tangent_check_rejects_a_dropped_term():
    # negative control: a tangent without the J^* h' term (stiffness of the fluid) fails
    F, rho0_f = np.diag([0.97, 0.99, 0.98]), 400.0
    kw = {"rho0_f": rho0_f, "rho0_f_sat": RHO_SAT, "kappa_f": KAPPA}

    def wrong(G):
        J, h = det(G), fl.fluid_mean_stress(det(G), kappa_f=KAPPA)
        Fi = inv(G)
        return J * h * (np.einsum("Ji,Lk->iJkL", Fi, Fi) - np.einsum("Jk,Li->iJkL", Fi, Fi))
    assert tangent_violation(lambda G: fl.fluid_first_piola(G, **kw), wrong, F) > 0.5


# ------------------------------------------------------------------ objectivity, symmetry

# Round-off floor of P^f = J kappa (J^* - 1) F^-T: J^* = det(Q F)/J^gf carries a few ulps
# even where it is exactly 1 (Q is orthogonal only to round-off), so kappa (J^* - 1) has an
# absolute error ~ kappa * 1e-15 = 1e-6 Pa whatever |P|. (A floor of 1 Pa made the check
# fail at F = 1, rho0_f = rho0_f_sat, where |P| = 0 and the error 1e-7 Pa was compared with
# 1e-12 Pa.) The objectivity check allows 1e-12 of |P| plus 64 eps kappa (1.4e-5 Pa).
P_ROUNDOFF = 64 * np.finfo(float).eps * KAPPA


def objectivity_violation(piola, F, Q):
    """max |P(QF) - Q P(F)| in units of the allowed round-off 1e-12 |P| + 64 eps kappa."""
    allowed = 1e-12 * np.max(np.abs(piola(F))) + P_ROUNDOFF
    return np.max(np.abs(piola(Q @ F) - Q @ piola(F))) / allowed


@given(small, rho_fluid, arrays(float, 3, elements=st.floats(-1, 1)), st.floats(0.1, 3.0))
@example(np.zeros((3, 3)), RHO_SAT, np.array([0.0, 1.0, 1.0]), 0.5)  # J^* = 1: P = 0 exactly
def test_fluid_stress_is_objective_and_its_cauchy_stress_spherical(A, rho0_f, axis, angle):
    assume(np.linalg.norm(axis) > 0.1)
    F = deformation(A)
    Q = rotation(axis, angle)
    assert objectivity_violation(lambda G: P_energy(G, rho0_f), F, Q) < 1.0
    sigma = kin.push_forward_stress(P_energy(F, rho0_f), F)
    h = fl.fluid_mean_stress(J_star_of(F, rho0_f), kappa_f=KAPPA)
    scale = KAPPA * 1e-12 + abs(h)
    assert np.max(np.abs(sigma - sigma.T)) < 1e-9 * scale
    assert np.max(np.abs(sigma - h * np.eye(3))) < 1e-9 * scale


@given(F=wide_deformations(), Q=wide_rotations(), rho0_f=rho_fluid)
def test_fluid_stress_is_objective_and_a_derivative_over_the_wide_range(F, Q, rho0_f):
    """Any rotation times stretches from strong compression (J ~ 0.03) to the network's
    locking stretch (J up to ~1.5; ``tests.strategies``): objectivity as above, and the
    tangent against central differences with the same FD_TOL (the checks' controls are the
    tests beside them)."""
    assume(abs(J_star_of(F, rho0_f) - 1.0) > 1e-3)
    assert objectivity_violation(lambda G: P_energy(G, rho0_f), F, Q) < 1.0
    kw = {"rho0_f": rho0_f, "rho0_f_sat": RHO_SAT, "kappa_f": KAPPA}
    assert tangent_violation(lambda G: fl.fluid_first_piola(G, **kw),
                             lambda G: fl.fluid_tangent(G, **kw), F) < FD_TOL


def test_objectivity_check_rejects_a_piola_without_transpose():
    # negative control: J h F^-1 (no transpose) is not objective
    F, Q = np.array([[1.0, 0.2, 0.0], [0.0, 0.9, 0.1], [0.0, 0.0, 0.95]]), rotation([0, 0, 1], 0.7)
    wrong = lambda G: det(G) * fl.fluid_mean_stress(det(G), kappa_f=KAPPA) * inv(G)
    assert objectivity_violation(wrong, F, Q) > 1e6   # measured 1.1e12: a wide margin
    sigma_wrong = kin.push_forward_stress(wrong(F), F)  # h F^-1 F^T: not symmetric either
    assert np.max(np.abs(sigma_wrong - sigma_wrong.T)) > 1e-3 * np.max(np.abs(sigma_wrong))


# ------------------------------------------------------------------ stress-free grown state

@given(rho_fluid, arrays(float, 3, elements=st.floats(-1, 1)), st.floats(0.0, 3.0))
def test_grown_state_is_stress_free(rho0_f, axis, angle):
    # F = Q F^gf: the fluid sits in its stress-free grown state (J^ef = 1)
    assume(np.linalg.norm(axis) > 0.1)
    Fgf = kin.fluid_growth(rho0_f, rho0_f_sat=RHO_SAT, saturated=True)
    F = rotation(axis, angle) @ Fgf
    for cav in (True, False):
        P = fl.fluid_first_piola(F, rho0_f=rho0_f, rho0_f_sat=RHO_SAT, kappa_f=KAPPA,
                                 cavitation=cav)
        assert np.max(np.abs(P)) < KAPPA * 1e-13  # round-off of kappa (J^* - 1)


def test_stress_free_check_rejects_ignoring_fluid_growth():
    # negative control: J^ef = det F (F^gf forgotten) leaves a stress at F = F^gf
    rho0_f = 380.0
    Fgf = kin.fluid_growth(rho0_f, rho0_f_sat=RHO_SAT, saturated=True)
    h_wrong = fl.fluid_mean_stress(det(Fgf), kappa_f=KAPPA)
    assert abs(h_wrong) > 1e7


# ------------------------------------------------------------------ R3: the sign of h

def compression_sign_violation(h, rho_f, rho_ini):
    """A fluid packed denser than its initial state must be in compression (h < 0) and
    one packed looser in tension (h > 0, before cavitation): sign h = -sign(rho - rho_ini)."""
    return np.any(np.sign(h) != -np.sign(rho_f - rho_ini))


def test_R3_energy_reading_is_compressive_when_densified_with_slope_kappa():
    rho_ini = SWELLING.rho0_f_ini
    rho = np.array([390.0, 395.0, 405.0, 410.0])
    h = fl.fluid_stress(rho, rho0_f_ini=rho_ini, kappa_f=KAPPA, cavitation=False)
    assert not compression_sign_violation(h, rho, rho_ini)
    dh = fl.fluid_stress_derivative(rho_ini, rho0_f_ini=rho_ini, kappa_f=KAPPA)
    assert dh == pytest.approx(-KAPPA / rho_ini, rel=1e-15)  # large |h'|: near incompressible


def test_R3_printed_h_is_tensile_on_both_sides_with_zero_slope():
    # R3 evidence (and the negative control of the sign check): printed h >= 0 always
    rho_ini = SWELLING.rho0_f_ini
    rho = np.array([390.0, 395.0, 405.0, 410.0])
    h = fl.fluid_stress(rho, rho0_f_ini=rho_ini, kappa_f=KAPPA, reading="printed",
                        cavitation=False)
    assert np.all(h > 0.0)
    assert compression_sign_violation(h, rho, rho_ini)
    dh = fl.fluid_stress_derivative(rho_ini, rho0_f_ini=rho_ini, kappa_f=KAPPA,
                                    reading="printed", cavitation=False)
    assert dh == 0.0


def test_R3_effective_diffusivity_is_positive_only_under_the_energy_reading():
    rho_ini, rho_bath = SWELLING.rho0_f_ini, SWELLING.rho_f_bath
    rho = np.linspace(rho_ini, rho_bath, 11)
    kw = {"rho0_f_ini": rho_ini, "kappa_f": KAPPA, "D_f": TENDON.D_f}
    D_energy = fl.effective_fluid_diffusivity(rho, **kw)
    assert np.all(D_energy > 0.0)
    assert np.allclose(D_energy, TENDON.D_f * KAPPA * rho_ini / rho**2, rtol=1e-14)
    D_printed = fl.effective_fluid_diffusivity(rho, reading="printed", **kw)
    assert D_printed[0] == 0.0 and np.all(D_printed[1:] < 0.0)  # backward-parabolic
    # without cavitation the printed law is forward-parabolic only where rho < rho_ini
    D_below = fl.effective_fluid_diffusivity(390.0, reading="printed", cavitation=False, **kw)
    assert D_below > 0.0
    D_cav = fl.effective_fluid_diffusivity(390.0, reading="printed", **kw)
    assert D_cav == 0.0


def spatial_flux_at_identity(h_of_rho, rho_left, rho_right, dx):
    """m = D^f grad h at F = 1 (from (fluidflux) via the Piola identity), 1D two-point."""
    return TENDON.D_f * (h_of_rho(rho_right) - h_of_rho(rho_left)) / dx


def test_R3_fluid_flows_into_a_richer_bath_only_under_the_energy_reading():
    # tissue at 400 kg/m^3 inside (x < R), bath 410 kg/m^3 at the surface x = R:
    # influx means m < 0 (towards the inside)
    rho_in, rho_bath, R = SWELLING.rho0_f_ini, SWELLING.rho_f_bath, GEOMETRY.radius
    kw = {"rho0_f_ini": rho_in, "kappa_f": KAPPA}
    m_energy = spatial_flux_at_identity(lambda r: fl.fluid_stress(r, **kw), rho_in, rho_bath, R)
    m_printed = spatial_flux_at_identity(
        lambda r: fl.fluid_stress(r, reading="printed", **kw), rho_in, rho_bath, R)
    assert m_energy < 0.0   # into the tissue, down the compressive pressure gradient
    assert m_printed > 0.0  # out of the tissue, against the bath


def test_R3_swelling_time_scale_under_the_energy_reading():
    # R^2 / D_eff at rho_ini, and the time to 99 % of the uptake for constant-D radial
    # diffusion into a cylinder (Crank: 1 - sum 4/a_n^2 exp(-a_n^2 D t / R^2))
    rho_ini, R = SWELLING.rho0_f_ini, GEOMETRY.radius
    D = float(fl.effective_fluid_diffusivity(rho_ini, rho0_f_ini=rho_ini, kappa_f=KAPPA,
                                             D_f=TENDON.D_f))
    t_scale = R**2 / D
    a = jn_zeros(0, 50)

    def uptake(t):
        return 1.0 - np.sum(4.0 / a**2 * np.exp(-a**2 * D * t / R**2))
    lo, hi = 0.0, 10 * t_scale
    for _ in range(80):
        mid = 0.5 * (lo + hi)
        lo, hi = (mid, hi) if uptake(mid) < 0.99 else (lo, mid)
    t99 = 0.5 * (lo + hi)
    print(f"D_eff = {D:.4g} m^2/s, R^2/D_eff = {t_scale:.4g} s, t(99% uptake) = {t99:.4g} s,"
          f" paper: ~{SWELLING.t_transport} s")
    # the same order as the paper's 25 s (within a factor 10 both ways), unlike the
    # printed reading whose D_eff vanishes at rho_ini and is negative above it
    assert SWELLING.t_transport / 10 < t99 < SWELLING.t_transport * 10
    assert math.isclose(t_scale, R**2 * rho_ini / (TENDON.D_f * KAPPA), rel_tol=1e-14)


# ------------------------------------------------------------------ R4: the kink at J^* = 1

def test_R4_stress_is_continuous_but_its_slope_jumps_at_det_one():
    eps = 1e-6
    J = np.array([1.0 - eps, 1.0, 1.0 + eps])
    h = fl.fluid_mean_stress(J, kappa_f=KAPPA)
    assert abs(h[0] - h[1]) <= 1.01 * KAPPA * eps and h[1] == 0.0 and h[2] == 0.0
    slope_left = (h[1] - h[0]) / eps
    slope_right = (h[2] - h[1]) / eps
    jump = slope_left - slope_right
    print(f"d sigma/dJ: left {slope_left:.6g} Pa, right {slope_right:.6g} Pa, jump {jump:.6g} Pa")
    assert jump == pytest.approx(KAPPA, rel=1e-6)
    d = fl.fluid_mean_stress_derivative(J, kappa_f=KAPPA)
    assert list(d) == [KAPPA, KAPPA, 0.0]  # the compressive branch at J^* = 1 (det <= 1)
    # without cavitation there is no kink: the check above would find no jump
    h_nocav = fl.fluid_mean_stress(J, kappa_f=KAPPA, cavitation=False)
    assert (h_nocav[1] - h_nocav[0]) / eps == pytest.approx((h_nocav[2] - h_nocav[1]) / eps,
                                                            rel=1e-6)


def test_R4_fluid_bears_no_tension_with_cavitation():
    J = np.linspace(0.9, 1.2, 31)
    for reading in ("energy", "printed"):
        h = fl.fluid_mean_stress(J, kappa_f=KAPPA, reading=reading)
        assert np.all(h[J > 1.0] == 0.0)
    assert np.all(fl.fluid_mean_stress(J, kappa_f=KAPPA)[J < 1.0] < 0.0)
    # negative control: without cavitation the energy reading is tensile for J > 1
    assert np.all(fl.fluid_mean_stress(J, kappa_f=KAPPA, cavitation=False)[J > 1.0] > 0.0)


# ------------------------------------------------------------------ lower bound (equalpr)

@given(small, rho_fluid)
def test_lower_bound_pressure_is_the_mean_stress_tension_positive(A, rho0_f):
    # applied to the upper-bound fluid's Cauchy stress h 1, it must return h itself
    F = deformation(A)
    sigma = kin.push_forward_stress(P_energy(F, rho0_f), F)
    h = fl.fluid_mean_stress(J_star_of(F, rho0_f), kappa_f=KAPPA)
    p = fl.lower_bound_fluid_pressure(sigma)
    assert abs(p - h) <= 1e-9 * (abs(h) + KAPPA * 1e-12)
    # negative control: a compression-positive pressure -tr/3 would not give sigma^f = p 1
    if abs(h) > 1.0:
        assert abs(-np.trace(sigma) / 3 - h) > abs(h)


def test_fluid_laws_reject_bad_input():
    with pytest.raises(ValueError, match="'reading'"):
        fl.fluid_stress(400.0, rho0_f_ini=400.0, kappa_f=KAPPA, reading="energetic")
    with pytest.raises(ValueError, match="'kappa_f'"):
        fl.fluid_energy(1.0, kappa_f=-1.0)
    with pytest.raises(ValueError, match="'rho_f'"):
        fl.fluid_stress(np.array([400.0, 0.0]), rho0_f_ini=400.0, kappa_f=KAPPA)
    with pytest.raises(ValueError, match="det F"):
        fl.fluid_first_piola(np.diag([1.0, 1.0, -1.0]), rho0_f=400.0, rho0_f_sat=400.0,
                             kappa_f=KAPPA)
    with pytest.raises(ValueError, match="'sigma_c'"):
        fl.lower_bound_fluid_pressure(np.ones(3))


def test_R4_newton_across_the_kink():
    # A homogeneous mixture: fluid h(J) plus a soft solid of bulk stiffness K_s, loaded by a
    # mean stress t: R(J) = h(J) + K_s (J - 1) - t. The tangent jumps from kappa + K_s to
    # K_s at J = 1. Measured behaviour of reference.fem.newton (evidence for R4):
    from reference.fem.newton import NewtonError, newton
    K_s = 1.0e4  # Pa, of the order of the network's bulk factor gamma

    def solve(t, J0, line_search, nonmonotone=5):
        R = lambda x: np.atleast_1d(fl.fluid_mean_stress(x[0], kappa_f=KAPPA) + K_s * (x[0] - 1) - t)
        dR = lambda x: np.array([[fl.fluid_mean_stress_derivative(x[0], kappa_f=KAPPA) + K_s]])
        return newton(R, dR, np.array([J0]), atol=1e-6, rtol=1e-12, max_iter=60,
                      line_search=line_search, nonmonotone=nonmonotone)

    # tension from the compressive side: crosses the kink, 2 iterations, J = 1 + t/K_s
    res = solve(100.0, 0.999, True)
    assert res.converged and res.iterations == 2 and res.x[0] == pytest.approx(1.01, rel=1e-12)
    # from J = 1 exactly (every problem's initial state) the compressive-branch tangent
    # gives a step of t/kappa ~ 1e-7, which a monotone Armijo line search cannot accept;
    # compression from the cavitated side: the soft tangent overshoots by kappa/K_s
    for t, J0 in ((100.0, 1.0), (-1.0e5, 1.01)):
        with pytest.raises(NewtonError):
            solve(t, J0, True, nonmonotone=0)
    # the non-monotone fallback of reference.fem.newton (take the largest admissible
    # trial when Armijo fails), and plain full steps, both converge
    for t, J0, J_exact in ((100.0, 1.0, 1.0 + 100.0 / K_s),
                           (-1.0e5, 1.01, 1.0 - 1.0e5 / (KAPPA + K_s))):
        res = solve(t, J0, False)
        assert res.converged and res.iterations == 2
        assert res.x[0] == pytest.approx(J_exact, rel=1e-12)
        res = solve(t, J0, True)
        assert res.converged and res.iterations <= 6
        assert res.x[0] == pytest.approx(J_exact, rel=1e-9)


def test_R5_a_content_based_switch_would_stop_drained_tissue_relaxing():
    # A constricted tendon (J = 0.95, rho0_ini = rho0_sat = 500) drains until the current
    # concentration is back at the bath's 500 kg/m^3 (rho0_f = 475): with the saturated
    # kinematics the fluid relaxes to h = 0 (figure topdisp); with the switch
    # "saturated iff rho0_f >= rho0_f_sat" F^gf = 1 and h = kappa (J - 1) whatever the
    # fluid content, so drainage could never relax the tissue.
    F = np.diag([0.95 ** 0.5, 0.95 ** 0.5, 1.0])
    kw = {"rho0_f_sat": 500.0, "kappa_f": KAPPA}
    drained = 0.95 * 500.0
    sigma_sat = kin.push_forward_stress(
        fl.fluid_first_piola(F, rho0_f=drained, saturated=True, **kw), F)
    sigma_switch = kin.push_forward_stress(
        fl.fluid_first_piola(F, rho0_f=drained, saturated=drained >= 500.0, **kw), F)
    assert np.max(np.abs(sigma_sat)) < 1e-6 * KAPPA * 1e-3  # relaxed, to round-off
    assert sigma_switch[0, 0] == pytest.approx(KAPPA * (0.95 - 1.0), rel=1e-12)
    print(f"drained tissue: h = {sigma_sat[0, 0]:.3g} Pa (saturated), "
          f"{sigma_switch[0, 0]:.4g} Pa (content switch)")
