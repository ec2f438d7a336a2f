"""The linear biphasic oracle (confined compression creep and relaxation) against a 1D solver.

Tolerances of the finite-difference check (``solve_1d_linear``: central differences with
dz = delta h, Crank-Nicolson with dt = eps tau, Rannacher start-up). Mode by mode, the
discrete decay rate of mode M is M^2 (1 - M^2 delta^2 / 12 + ...) and Crank-Nicolson's
amplification error is ~ (M^2 eps)^3 / 12 per step; summed over the modes still active at
T = t / tau (weights 1/M^2 for u, 1/M for the strain, the fluid stress and the platen stress)
this gives the estimates below. Their constants are set to one; the measured errors undercut
them by factors of about 5 (fluid stress in creep) to 100 (displacement in relaxation):

    |u_num - u_series|   <= U [delta^2 / sqrt(T) + eps^2 / T^(3/2)],
    |p_num - p_series|,
    |s_num - s_series|   <= S [delta^2 / T + eps^2 / T^2],

U and S the displacement and stress scales (q h/H_A, q in creep; V tau, H_A V tau/h in the
relaxation, V = eps0 h / t0) and T measured from the last kink of the boundary data (0 or
t0). The observed order (halving delta and eps) is checked to be two.
"""

from __future__ import annotations

import math

import numpy as np
import pytest

from verification import biphasic as bp

H = 2.0e-3          # m
HA = 0.4e6          # Pa
K = 5.0e-15         # m^4/(N s)
TAU = H**2 / (HA * K)   # 2000 s
Q = 1.0e4           # Pa
U_SCALE = Q * H / HA
GEO = dict(height=H, aggregate_modulus=HA, permeability=K)

T_OUT = np.array([0.01, 0.03, 0.1, 0.3, 1.0, 2.0])   # dimensionless output times
N_CELLS, EPS = 200, 1.0 / 2000                         # grid of the numerical check
DELTA = 1.0 / N_CELLS


def _u_tol(T, delta=DELTA, eps=EPS, scale=U_SCALE):
    return scale * (delta**2 / np.sqrt(T) + eps**2 / T**1.5)


def _s_tol(T, delta=DELTA, eps=EPS, scale=Q):
    return scale * (delta**2 / T + eps**2 / T**2)


@pytest.fixture(scope="module")
def creep_fd():
    return bp.solve_1d_linear(T_OUT * TAU, load=Q, n_cells=N_CELLS, dt=EPS * TAU, **GEO)


# relaxation: ramp to eps0 over T0 = 0.1, then hold
EPS0 = 0.05
T0 = 0.1 * TAU
V = EPS0 * H / T0
T_REL = np.array([0.02, 0.05, 0.1, 0.12, 0.2, 0.5, 1.0, 4.0])   # over tau


def _top(t: float) -> float:
    return -V * min(t, T0)


@pytest.fixture(scope="module")
def relax_fd():
    return bp.solve_1d_linear(T_REL * TAU, top_displacement=_top, breakpoints=[T0],
                              n_cells=N_CELLS, dt=EPS * TAU, **GEO)


def _since_kink(T):
    T0n = T0 / TAU
    return np.where(T > T0n, T - T0n, T)


# ------------------------------------------------------------------ creep

def test_creep_series_matches_finite_differences(creep_fd):
    u = bp.creep_displacement(T_OUT * TAU, load=Q, **GEO)
    err = np.abs(creep_fd.top_displacement - u)
    assert np.all(err <= _u_tol(T_OUT)), err / _u_tol(T_OUT)
    prof = bp.creep_profile(creep_fd.z[None, :], T_OUT[:, None] * TAU, load=Q, **GEO)
    err_u = np.abs(creep_fd.displacement - prof.displacement).max(axis=1)
    assert np.all(err_u <= _u_tol(T_OUT)), err_u / _u_tol(T_OUT)
    err_p = np.abs(creep_fd.fluid_stress - prof.fluid_stress).max(axis=1)
    assert np.all(err_p <= _s_tol(T_OUT)), err_p / _s_tol(T_OUT)


def test_creep_finite_differences_converge_at_second_order():
    T = np.array([0.05, 0.3])
    u = bp.creep_displacement(T * TAU, load=Q, **GEO)
    errs = []
    for n, eps in ((50, 1 / 500), (100, 1 / 1000)):
        fd = bp.solve_1d_linear(T * TAU, load=Q, n_cells=n, dt=eps * TAU, **GEO)
        errs.append(np.abs(fd.top_displacement - u))
    order = np.log2(errs[0] / errs[1])
    assert np.all(order > 1.8) and np.all(order < 2.3), order


def test_wrong_eigenvalues_are_caught(creep_fd):
    # negative control: Dirichlet-Neumann eigenvalues replaced by M_n = n pi (n >= 1)
    T = T_OUT
    n = np.arange(1, 4000)[None, :]
    M = n * math.pi
    wrong = -U_SCALE * (1.0 - np.sum(2.0 / M**2 * np.exp(-(M**2) * T[:, None]), axis=1))
    err = np.abs(creep_fd.top_displacement - wrong)
    assert np.all(err > 10 * _u_tol(T)), err / _u_tol(T)


def test_creep_limits():
    assert bp.creep_displacement(0.0, load=Q, **GEO) == 0.0
    small = bp.creep_displacement(np.array([1e-10, 1e-6]) * TAU, load=Q, **GEO)
    # u_top(0+) -> 0 like Terzaghi's -(q h/H_A) 2 sqrt(T/pi)
    assert np.allclose(small, -U_SCALE * 2 * np.sqrt(np.array([1e-10, 1e-6]) / math.pi),
                       rtol=1e-6, atol=0)
    late = bp.creep_displacement(np.array([15.0, 40.0]) * TAU, load=Q, **GEO)
    assert np.allclose(late, -Q * H / HA, rtol=1e-14, atol=0)
    # the approach is the slowest mode, (8/pi^2) exp(-pi^2 T/4), once the next has died out
    T = np.array([1.5, 3.0])
    rest = bp.creep_displacement(T * TAU, load=Q, **GEO) / U_SCALE + 1.0
    assert np.allclose(rest, 8 / math.pi**2 * np.exp(-math.pi**2 * T / 4), rtol=1e-13)
    u = bp.creep_displacement(np.linspace(0, 3, 61) * TAU, load=Q, **GEO)
    assert np.all(np.diff(u) < 0) and np.all(u <= 0)   # monotone settlement, downward


def test_short_time_form_matches_series():
    T = np.concatenate([np.logspace(-9, 0, 28), [1.5, 3.0]])
    u_ser = bp.creep_displacement(T * TAU, load=Q, **GEO)
    u_erf = bp.creep_displacement_short_time(T * TAU, load=Q, **GEO)
    assert np.allclose(u_erf, u_ser, rtol=0, atol=1e-13 * U_SCALE)
    # and a one-image truncation is already exact to ~exp(-1/T) at small T
    Ts = np.array([1e-3, 0.02])
    one = bp.creep_displacement_short_time(Ts * TAU, load=Q, n_images=0, **GEO)
    assert np.allclose(one, bp.creep_displacement(Ts * TAU, load=Q, **GEO), rtol=1e-12)


def test_series_truncation_from_t():
    assert bp.auto_terms(np.array([1e-8]), first=math.pi / 2) > 10_000
    assert bp.auto_terms(np.array([1.0]), first=math.pi / 2) < 5
    # the explicit truncation with few terms is poor at small T, the automatic one is not
    T = np.array([1e-4])
    ref = bp.creep_displacement_short_time(T * TAU, load=Q, **GEO)
    few = bp.creep_displacement(T * TAU, load=Q, n_terms=5, **GEO)
    auto = bp.creep_displacement(T * TAU, load=Q, **GEO)
    assert abs(few - ref)[0] > 1e-3 * U_SCALE
    assert abs(auto - ref)[0] < 1e-13 * U_SCALE


def test_creep_profile_satisfies_the_field_equations():
    z = np.array([0.1, 0.4, 0.8]) * H
    t = np.array([0.02, 0.2, 1.0]) * TAU
    Z, Tm = np.meshgrid(z, t)
    hz, ht = 1e-5 * H, 1e-5 * TAU

    def f(zz, tt):
        return bp.creep_profile(zz, tt, load=Q, **GEO)

    mid = f(Z, Tm)
    du_dz = (f(Z + hz, Tm).displacement - f(Z - hz, Tm).displacement) / (2 * hz)
    dp_dz = (f(Z + hz, Tm).fluid_stress - f(Z - hz, Tm).fluid_stress) / (2 * hz)
    du_dt = (f(Z, Tm + ht).displacement - f(Z, Tm - ht).displacement) / (2 * ht)
    # equilibrium: the total stress H_A eps + p is the applied -q everywhere
    assert np.allclose(HA * du_dz + mid.fluid_stress, -Q, rtol=0, atol=1e-6 * Q)
    # continuity + Darcy: du/dt + k dp/dz = 0
    assert np.allclose(du_dt, -K * dp_dz, rtol=0, atol=1e-6 * U_SCALE / TAU)
    # boundary and initial values
    edge = bp.creep_profile(np.array([0.0, H]), 0.3 * TAU, load=Q, **GEO)
    assert edge.displacement[0] == 0.0 and edge.fluid_stress[1] == 0.0
    start = bp.creep_profile(np.array([0.0, 0.5 * H, H]), 0.0, load=Q, **GEO)
    assert np.all(start.displacement == 0.0)
    assert np.allclose(start.fluid_stress, [-Q, -Q, 0.0])   # undrained: fluid takes the load
    early = bp.creep_profile(0.5 * H, 1e-6 * TAU, load=Q, **GEO)
    assert np.isclose(early.fluid_stress, -Q, rtol=1e-9)


# ------------------------------------------------------------------ relaxation

def test_relaxation_series_matches_finite_differences(relax_fd):
    s = bp.relaxation_stress(T_REL * TAU, t0=T0, final_strain=EPS0, **GEO)
    Tk = _since_kink(T_REL)
    s_scale = HA * V * TAU / H
    err = np.abs(relax_fd.stress - s)
    assert np.all(err <= _s_tol(Tk, scale=s_scale)), err / _s_tol(Tk, scale=s_scale)
    prof = bp.relaxation_profile(relax_fd.z[None, :], T_REL[:, None] * TAU, t0=T0,
                                 final_strain=EPS0, **GEO)
    err_u = np.abs(relax_fd.displacement - prof.displacement).max(axis=1)
    assert np.all(err_u <= _u_tol(Tk, scale=V * TAU)), err_u / _u_tol(Tk, scale=V * TAU)
    err_p = np.abs(relax_fd.fluid_stress - prof.fluid_stress).max(axis=1)
    assert np.all(err_p <= _s_tol(Tk, scale=s_scale)), err_p / _s_tol(Tk, scale=s_scale)


def test_relaxation_peak_and_equilibrium():
    eq = HA * EPS0
    s_peak = bp.relaxation_stress(T0, t0=T0, final_strain=EPS0, **GEO)
    assert s_peak > 1.5 * eq
    s_late = bp.relaxation_stress(np.array([5.0, 20.0]) * TAU, t0=T0, final_strain=EPS0, **GEO)
    assert np.allclose(s_late, eq, rtol=1e-9, atol=0)
    t = np.linspace(0, 3, 301) * TAU
    s = bp.relaxation_stress(t, t0=T0, final_strain=EPS0, **GEO)
    assert s[0] == 0.0
    assert np.argmax(s) == np.searchsorted(t, T0)   # the peak is at the end of the ramp
    assert np.all(np.diff(s[t <= T0]) > 0) and np.all(np.diff(s[t > T0]) < 0)
    assert np.all(s >= 0)


def test_relaxation_equals_mow_1980_two_phase_form():
    # Mow et al. (1980): the ramp and hold phases written out separately
    n = np.arange(1, 20001)[None, :]
    lam = n**2 * math.pi**2
    t = np.array([0.003, 0.05, 0.1, 0.1001, 0.3, 1.0])[:, None] * TAU
    T, T0n = t / TAU, T0 / TAU
    ramp = t[:, 0] / T0 + 2 * TAU / (math.pi**2 * T0) * np.sum(
        (1 - np.exp(-lam * T)) / n**2, axis=1)
    hold = 1 + 2 * TAU / (math.pi**2 * T0) * np.sum(
        (np.exp(-lam * np.maximum(T - T0n, 0)) - np.exp(-lam * T)) / n**2, axis=1)
    mow = HA * EPS0 * np.where(t[:, 0] <= T0, ramp, hold)
    s = bp.relaxation_stress(t[:, 0], t0=T0, final_strain=EPS0, **GEO)
    # the explicit (1 - exp) sum is truncated at 20000 terms: tail ~ 2 tau/(pi^2 t0) / 20000
    assert np.allclose(s, mow, rtol=0, atol=2e-4 * HA * EPS0)


def test_relaxation_profile_boundaries_and_equilibrium():
    t = np.array([0.0, 0.04, 0.1, 0.5]) * TAU
    top = bp.relaxation_profile(H, t, t0=T0, final_strain=EPS0, **GEO)
    assert np.allclose(top.displacement, -EPS0 * H * np.minimum(t, T0) / T0, rtol=0,
                       atol=1e-14 * EPS0 * H)
    assert np.allclose(top.fluid_stress, 0.0, atol=1e-12 * HA * EPS0)
    assert np.all(bp.relaxation_profile(0.0, t, t0=T0, final_strain=EPS0,
                                        **GEO).displacement == 0.0)
    z = np.array([0.2, 0.6, 0.95]) * H
    Z, Tm = np.meshgrid(z, t[1:])
    hz = 1e-5 * H

    def f(zz):
        return bp.relaxation_profile(zz, Tm, t0=T0, final_strain=EPS0, **GEO)

    du_dz = (f(Z + hz).displacement - f(Z - hz).displacement) / (2 * hz)
    total = HA * du_dz + f(Z).fluid_stress
    s = bp.relaxation_stress(t[1:], t0=T0, final_strain=EPS0, **GEO)
    assert np.allclose(total, -s[:, None], rtol=0, atol=1e-6 * HA * EPS0)
    # the fluid is in pressure (p < 0) while the solid is being squeezed
    assert np.all(f(Z).fluid_stress < 0)


# ------------------------------------------------------------------ parameters

def test_network_aggregate_modulus_from_the_tangent():
    from reference.collagen import WormLikeChainNetwork

    H3 = bp.network_aggregate_modulus(2)
    H1 = bp.network_aggregate_modulus(0)
    print(f"H_A(N_3) = {H3:.6f} Pa, H_A(N_1) = {H1:.6f} Pa")
    assert math.isclose(H3, 22284.98, rel_tol=1e-6)
    assert math.isclose(H1, 22137.00, rel_tol=1e-6)
    assert math.isclose(bp.network_aggregate_modulus(1), H1, rel_tol=1e-12)   # a = b
    D = WormLikeChainNetwork().voigt_stiffness
    assert math.isclose(H3, D[2, 2], rel_tol=1e-12) and math.isclose(H1, D[0, 0], rel_tol=1e-12)
    # rotating the unit cell rotates the loading axis with it: the modulus is unchanged
    c, s = math.cos(0.7), math.sin(0.7)
    Qr = np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]]) @ np.array(
        [[1.0, 0.0, 0.0], [0.0, c, -s], [0.0, s, c]])
    assert math.isclose(bp.network_aggregate_modulus(2, axes=Qr), H3, rel_tol=1e-10)
    with pytest.raises(ValueError):
        bp.network_aggregate_modulus(3)


def test_biphasic_parameters():
    from reference.parameters import TENDON

    HA3 = bp.network_aggregate_modulus(2)
    p = bp.biphasic_parameters(TENDON.D_f, 500.0, HA3, height=12e-3)
    assert math.isclose(p.permeability, 1e-14 / 500.0)              # m^4/(N s)
    assert math.isclose(p.consolidation_coefficient, HA3 * 2e-17)   # m^2/s
    assert math.isclose(p.tau, 12e-3**2 / (HA3 * 2e-17))            # s, ~3.2e8
    assert math.isclose(p.time_constant(12e-3), p.tau)
    assert bp.biphasic_parameters(1e-14, 500.0, HA3).tau is None
    for bad in ((0.0, 500.0, HA3), (1e-14, -1.0, HA3), (1e-14, 500.0, float("nan"))):
        with pytest.raises(ValueError):
            bp.biphasic_parameters(*bad)


def test_bad_input():
    with pytest.raises(ValueError):
        bp.creep_displacement(-1.0, load=Q, **GEO)
    with pytest.raises(ValueError):
        bp.creep_displacement(1.0, load=-Q, **GEO)
    with pytest.raises(ValueError):
        bp.creep_profile(1.5 * H, 1.0, load=Q, **GEO)
    with pytest.raises(ValueError):
        bp.relaxation_stress(1.0, t0=0.0, final_strain=EPS0, **GEO)
    with pytest.raises(ValueError):
        bp.solve_1d_linear([1.0], load=Q, top_displacement=_top, **GEO)
