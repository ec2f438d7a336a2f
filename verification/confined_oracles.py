r"""Confined compression: the column, its linear biphasic oracles and the a-priori caps.

The finite-element runs are in :mod:`verification.confined`; this module holds what they
are compared with, computed without them.

The linear limit
----------------
The coupled upper bound (``reference.coupling.problem``: momentum ``(linearmombalance)``
with P = P^c + P^f, P^f = J h F^-T, h = kappa^f (J^* - 1) of ``(Pf)``, reading R3; the
fluid balance ``(massbalance1)`` with the flux of ``(fluidflux)``, M^f = D^f J GRAD p; p
the projection of h) linearised about rest (rho0^f = rho0^f_sat = rho, F = 1), with
eps = du/dz, r = (rho0^f - rho)/rho and sigma the (uniform) total stress, is

    sigma = H_A eps + p,     p = kappa^f (eps - r),     dr/dt = -(D^f/rho) d^2p/dz^2,

consolidation with permeability k = D^f / rho (m^4/(N s)) and aggregate modulus H_A =
A_zzzz of the network at F = 1 (``biphasic.network_aggregate_modulus(2)``, 22284.98 Pa,
register note N3). With finite kappa^f it is consolidation with a compressible pore fluid,
du/dt = beta c d^2u/dz^2 + (beta/kappa^f) z dsigma/dt, c = H_A k,
beta = kappa^f / (kappa^f + H_A): in creep u_top(t) = -(q h/H_A)(1 - beta) +
beta u_series(beta t); beta -> 1 is the series of ``biphasic`` (kappa^f = 1 GPa:
1 - beta = 2.2e-5).

The column (:class:`Column`): Table ``parameters`` (TENDON: D^f = 1e-14 s, kappa^f = 1 GPa,
the WLC network), rho0^c = rho0^c_ini = rho0^f_sat = rho0^f(0) = 500 kg/m^3, so
k = 2e-17 m^4/(N s); the height gives tau = h^2 / (H_A k) = 100 s: h = 6.676 um. Creep:
a dead compressive traction q = H_A eps from t = 0+; relaxation: u_top = -eps0 h
min(t, t0)/t0, t0 = RAMP tau. Drained at the top, impermeable and fixed at the base.

Oracles
-------
- :func:`creep_series`, :func:`relaxation_series`: the series of ``biphasic`` (Terzaghi;
  Mow et al. 1980), creep with the exact beta correction; relaxation without (its
  O(H_A / kappa^f) = 2.2e-5 effect stays in the time-study error, far below it).
- :func:`backward_euler_oracle`: the linear compressible problem, backward Euler on the
  given time grid and exact in space (central differences on 2000 and 4000 cells,
  Richardson: ~1e-12), creep and relaxation. The FE differs from it by its spatial error
  only (BE is the FE's time scheme). Checked against the exact BE creep modes
  (:func:`creep_backward_euler_modes`) and, as dt -> 0, against the series (order 1).

Model floors (the load pair)
----------------------------
The strain is 1e-4 (q = 2.23 Pa). The drained equilibrium P^c_zz(diag(1, 1 + e, 1)) = -q
gives e / (-q/H_A) - 1 = -4.886e-4 at eps = 1e-4 (:func:`drained_settlement_nonlinearity`):
one run's settlement differs from the linear theory by ~0.49 eps of itself. The studies
run the load pair +eps, -eps and compare its odd part, whose nonlinearity is O(eps^2):
2.5e-7 of the settlement (:func:`odd_nonlinearity`); extrapolated in the load (pairs at
eps and 2 eps) ~3e-8 (creep) and ~9e-8 (relaxation) (:func:`extrapolated_nonlinearity`).
Below that sits the round-off of the network stress and of h = kappa^f (J^* - 1)
(~2e-7 Pa, 1e-7 of q at eps = 1e-4, growing as 1/eps: smaller strains would not help).

Errors and caps
---------------
:func:`history_error`: max over the :func:`measured` times (t >= T_MIN tau = 0.1 tau and,
for relaxation, not within 0.1 tau after the kink t0 = 0.25 tau: each start of the
boundary data leaves a layer sqrt(c t) thinner than the coarse elements at first, 0.3 h at
0.1 tau, and the first steps after a kink are a BE start-up) of |value - oracle|, relative
to the settlement eps h (creep) or H_A eps0 (relaxation). :func:`space_cap`: CAP_FACTOR x
the Q_k interpolant's mean fluid-stress error plus the model floor.

Units: m, s, Pa, kg/m^3; u_top positive upward (compression negative), the platen stress
compressive positive.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, replace

import numpy as np
from scipy.linalg import solve_banded

from reference.mechanics import TissueModel, WLCCollagen
from reference.parameters import TENDON, ConstrictionExample
from verification import biphasic as bp

RHO = ConstrictionExample().rho0_f_ini                  # kg/m^3
AGGREGATE_MODULUS = bp.network_aggregate_modulus(2)      # Pa, along N_3 = e_z (N3)
TAU = 100.0                                              # s, h^2 / (H_A k)
HEIGHT = math.sqrt(TAU * AGGREGATE_MODULUS * TENDON.D_f / RHO)   # m, 6.676e-6
STRAIN = 1e-4        # load / H_A (creep), final strain (relaxation)
RAMP = 0.25          # relaxation ramp time t0 / tau
T_END = 2.0          # t_end / tau
T_MIN = 0.1          # errors are measured over t >= T_MIN tau (module docstring)
EPS = float(np.finfo(float).eps)


@dataclass(frozen=True)
class Column:
    """The confined column and its material (module docstring).

    n_z : elements along the height (one across the radius).
    order : Lagrange order of every field (2; 1 locks, ``verification.confined``).
    strain : q / H_A (creep) or the final strain eps0 (relaxation); negative: tension.
    kappa_f : fluid bulk modulus, Pa. D_f : fluid mobility, s.
    D_f_factor : multiplies D_f in the finite elements only (the negative control).
    height, radius : m. rho : rho0^f(0) = rho0^f_sat = rho0^c = rho0^c_ini, kg/m^3.
    aggregate_modulus : H_A, Pa (of the network: the oracles' modulus).
    """

    n_z: int = 8
    order: int = 2
    strain: float = STRAIN
    kappa_f: float = TENDON.kappa_f
    D_f: float = TENDON.D_f
    D_f_factor: float = 1.0
    height: float = HEIGHT
    radius: float = HEIGHT / 8.0
    rho: float = RHO
    aggregate_modulus: float = AGGREGATE_MODULUS

    @property
    def permeability(self) -> float:
        """k = D^f / rho^f_ini, m^4/(N s)."""
        return self.D_f / self.rho

    @property
    def tau(self) -> float:
        """h^2 / (H_A k), s."""
        return self.height**2 / (self.aggregate_modulus * self.permeability)

    @property
    def load(self) -> float:
        """q = H_A strain, Pa (compressive positive)."""
        return self.aggregate_modulus * self.strain

    @property
    def beta(self) -> float:
        """kappa^f / (kappa^f + H_A)."""
        return self.kappa_f / (self.kappa_f + self.aggregate_modulus)


def tissue_model(col: Column) -> TissueModel:
    """The column's material: the WLC network with the upper-bound fluid, no cavitation
    (``verification.confined`` says why)."""
    return TissueModel(WLCCollagen(), fluid="upper", kappa_f=col.kappa_f, cavitation=False)


def graded_times(t_start: float, t_end: float, n: int, grading: float = 2.0) -> np.ndarray:
    """t_i = t_start + (t_end - t_start) (i / n)^grading, i = 0..n, s."""
    if n < 1:
        raise ValueError(f"n must be >= 1, got {n}")
    return t_start + (t_end - t_start) * (np.arange(n + 1) / n) ** grading


def time_grid(col: Column, test: str, n: int) -> np.ndarray:
    """The time grid of a test with n steps, s: creep graded over [0, T_END tau];
    relaxation graded over the ramp [0, t0] (n/4 steps, its stress rate is singular at
    t = 0+) and again from the kink t0 to T_END tau (the rest)."""
    tau = col.tau
    if test == "creep":
        return graded_times(0.0, T_END * tau, n)
    n_ramp = max(1, n // 4)
    t0 = RAMP * tau
    return np.concatenate([graded_times(0.0, t0, n_ramp),
                           graded_times(t0, T_END * tau, n - n_ramp)[1:]])


# ----------------------------------------------------------------- series and BE oracle

def creep_series(col: Column, t, *, compressible: bool = True) -> np.ndarray:
    """u_top(t) in creep, m: -(q h/H_A)(1 - beta) + beta u_series(beta t) with the Terzaghi
    series u_series of ``biphasic.creep_displacement`` (beta = 1: the series itself)."""
    beta = col.beta if compressible else 1.0
    u = bp.creep_displacement(beta * np.asarray(t, float), load=col.load, height=col.height,
                              aggregate_modulus=col.aggregate_modulus,
                              permeability=col.permeability)
    return -col.strain * col.height * (1.0 - beta) + beta * u


def relaxation_series(col: Column, t, *, ramp_time: float | None = None) -> np.ndarray:
    """Platen stress s(t) in ramp-and-hold relaxation, Pa, compressive positive (Mow et al.
    1980, ``biphasic.relaxation_stress``; incompressible: its O(H_A/kappa^f) correction is
    not in it)."""
    t0 = RAMP * col.tau if ramp_time is None else ramp_time
    return bp.relaxation_stress(np.asarray(t, float), t0=t0, final_strain=col.strain,
                                height=col.height, aggregate_modulus=col.aggregate_modulus,
                                permeability=col.permeability)


def series(col: Column, test: str, times) -> np.ndarray:
    """creep_series (m) or relaxation_series (Pa) at ``times``."""
    return creep_series(col, times) if test == "creep" else relaxation_series(col, times)


def creep_backward_euler_modes(col: Column, times, *, n_modes: int = 20000) -> np.ndarray:
    """u_top on the grid ``times`` of backward Euler in time, exact in space, m.

    The fluid stress p obeys dp/dt = beta c d^2p/dz^2 from p(0+) = -beta q (p(h) = 0,
    dp/dz(0) = 0); mode M_m = (2m + 1) pi / 2 is multiplied by (1 + beta M_m^2 dt/tau)^-1
    per step, and u_top = -(q h / H_A) [1 - beta sum_m (2 / M_m^2) prod_k (...)^-1]. The
    neglected modes (m >= n_modes, after at least one step) are below
    2 / (M^4 dt_1 / tau) summed, ~1e-12 for the grids here.
    """
    times = np.asarray(times, float)
    M2 = ((2 * np.arange(n_modes) + 1) * math.pi / 2) ** 2
    damping = np.cumsum(np.log1p(col.beta * np.outer(np.diff(times) / col.tau, M2)), axis=0)
    s = (2.0 / M2 * np.exp(-damping)).sum(axis=1)
    return np.concatenate([[0.0], -col.strain * col.height * (1.0 - col.beta * s)])


def _fd_backward_euler(col: Column, times, test: str, ramp_time: float, n: int):
    """du/dt = beta c u_zz + (beta/kappa^f) z dsigma/dt on n cells, BE on ``times``;
    returns (u_top, s_top) per time (module docstring: the compressible linear problem)."""
    h, HA = col.height, col.aggregate_modulus
    dz = h / n
    z = np.linspace(0.0, h, n + 1)
    beta, c = col.beta, HA * col.permeability
    m = n if test == "creep" else n - 1            # unknowns: nodes 1..n (creep) or 1..n-1
    zz = z[1:m + 1]
    V = col.strain * h / ramp_time
    u = np.zeros(m)
    sigma_old = 0.0
    u_top, s_top = [0.0], [0.0]

    def solve(r_dt, rhs, top_value):
        """(I - r_dt D2) v = rhs with u(0) = 0 and the top condition."""
        ab = np.zeros((3, m))
        ab[0, 1:] = -r_dt
        ab[1] = 1.0 + 2.0 * r_dt
        ab[2, :-1] = -r_dt
        rhs = rhs.copy()
        if test == "creep":               # ghost node: u_{n+1} = u_{n-1} + 2 dz eps_top
            ab[2, -2] = -2.0 * r_dt
            rhs[-1] += 2.0 * r_dt * dz * top_value
        else:                             # u_n = top_value
            rhs[-1] += r_dt * top_value
        return solve_banded((1, 1), ab, rhs)

    def slope(v, top_v):
        return (3.0 * top_v - 4.0 * v[-1] + v[-2]) / (2.0 * dz)

    for k in range(1, len(times)):
        r_dt = beta * c * (times[k] - times[k - 1]) / dz**2
        if test == "creep":
            sigma = -col.load
            u = solve(r_dt, u + (beta / col.kappa_f) * zz * (sigma - sigma_old), sigma / HA)
            top = u[-1]
        else:
            top = -V * min(times[k], ramp_time)
            # u = A + sigma B, sigma = H_A du/dz(h) (second-order one-sided difference)
            A = solve(r_dt, u - (beta / col.kappa_f) * zz * sigma_old, top)
            B = solve(r_dt, (beta / col.kappa_f) * zz, 0.0)
            sigma = HA * slope(A, top) / (1.0 - HA * slope(B, 0.0))
            u = A + sigma * B
        sigma_old = sigma
        u_top.append(top)
        s_top.append(-sigma)
    return np.array(u_top), np.array(s_top)


def backward_euler_oracle(col: Column, times, test: str = "creep", *,
                          ramp_time: float | None = None, n_cells: int = 2000
                          ) -> tuple[np.ndarray, np.ndarray]:
    """(u_top (m), s_top (Pa)) of the linear problem with the compressible fluid, backward
    Euler on ``times``, exact in space: central differences on n_cells and 2 n_cells with
    Richardson extrapolation (second order -> fourth; error ~1e-12 of the scale)."""
    t0 = RAMP * col.tau if ramp_time is None else ramp_time
    times = np.asarray(times, float)
    u1, s1 = _fd_backward_euler(col, times, test, t0, n_cells)
    u2, s2 = _fd_backward_euler(col, times, test, t0, 2 * n_cells)
    return (4.0 * u2 - u1) / 3.0, (4.0 * s2 - s1) / 3.0


def oracle_value(col: Column, times, test: str) -> np.ndarray:
    """The compared quantity of :func:`backward_euler_oracle`: u_top (creep), s_top
    (relaxation)."""
    return backward_euler_oracle(col, times, test)[0 if test == "creep" else 1]


# ----------------------------------------------------------------- error measure

def scale_of(col: Column, test: str) -> float:
    """The error scale: the final settlement eps h (creep, m) or H_A eps0 (relaxation, Pa)."""
    return abs(col.strain) * col.height if test == "creep" else abs(col.load)


def measured(col: Column, test: str, t, t_min: float = T_MIN) -> np.ndarray:
    """The times an error is measured at (bool mask): t >= t_min tau, and for relaxation
    not within t_min tau after the kink t0 either (module docstring)."""
    T = np.asarray(t, float) / col.tau
    mask = T >= t_min
    if test == "relaxation":
        mask &= ~((T > RAMP) & (T < RAMP + t_min))
    return mask


def history_error(col: Column, test: str, t, value, oracle, t_min: float = T_MIN) -> float:
    """max over :func:`measured` times of |value - oracle| / scale_of(col, test)."""
    sel = measured(col, test, t, t_min)
    return float(np.max(np.abs(np.asarray(value) - np.asarray(oracle))[sel])) / scale_of(col, test)


# ----------------------------------------------------------------- model floors

def _network_P_zz(e: float) -> float:
    """P^c_zz(diag(1, 1 + e, 1)) of the column's network at J^* = 1 (drained, h = 0), Pa
    (dead load per reference area; tension positive)."""
    from reference.mechanics.kinematics import unit_cell_axes
    from reference.mechanics.tissue import QuadratureFields

    axes = unit_cell_axes(np.zeros((2, 1)), "axisymmetric")[0]
    f = QuadratureFields(rho0_c=RHO, rho0_c_ini=RHO, rho0_f=RHO * (1.0 + e), rho0_f_sat=RHO,
                         axes=axes)
    return float(tissue_model(Column()).first_piola(np.diag([1.0, 1.0 + e, 1.0]), f)[1, 1])


def drained_settlement_nonlinearity(strain: float = STRAIN) -> float:
    """e / (-q/H_A) - 1 for the drained equilibrium P^c_zz(diag(1, 1 + e, 1)) = -q,
    q = H_A strain: the relative deviation of the final settlement from the linear theory."""
    from scipy.optimize import brentq

    q = AGGREGATE_MODULUS * strain
    e = brentq(lambda e: _network_P_zz(e) + q, -10 * abs(strain),
               10 * abs(strain) * (strain < 0), xtol=1e-30, rtol=4 * EPS)
    return e / (-strain) - 1.0


def _odd_deviation(test: str, e: float) -> float:
    """The signed relative deviation of the odd part of the load pair +-e from the linear
    response: creep, of the final settlement; relaxation, of the final stress."""
    if test == "creep":
        return (drained_settlement_nonlinearity(e) + drained_settlement_nonlinearity(-e)) / 2.0
    return (_network_P_zz(e) - _network_P_zz(-e)) / 2.0 / (AGGREGATE_MODULUS * e) - 1.0


def odd_nonlinearity(test: str, strain: float = STRAIN) -> float:
    """|relative O(eps^2) nonlinearity left in the odd part of the load pair| (the
    transient value of relaxation is of the same order as the final one)."""
    return abs(_odd_deviation(test, strain))


def extrapolated_nonlinearity(test: str, strain: float = STRAIN) -> float:
    """The same after the Richardson extrapolation in the load (pairs at eps and 2 eps):
    |(4 d(eps) - d(2 eps)) / 3| with d the signed odd-part deviation (O(eps^4))."""
    return abs(4.0 * _odd_deviation(test, strain) - _odd_deviation(test, 2.0 * strain)) / 3.0


# ----------------------------------------------------------------- caps

CAP_FACTOR = 10.0
"""Space caps: 10 x the error of the Q_k interpolant (:func:`interpolant_error`; the
convention of ``verification.coupled_studies``, a Cea-type bound: the FE's top
displacement and platen stress are nodal / reaction quantities, at least as accurate as
the interpolant's mean fluid stress), plus the model floor of the comparison."""


def interpolant_error(col: Column, test: str, times) -> float:
    """max over the measured times of (1/h) int_0^h |p - I_h p| dz / q, I_h the Q_k
    interpolant of the exact linear fluid stress p(z, t) on the column's mesh.

    Why p: in the linear theory the total stress is uniform, so u_top = -(q h + int p)/H_A
    (creep) and s = -(H_A u_top + int p)/h (relaxation): both errors are mean fluid-stress
    errors (stress scale q = H_A eps in both, so it is relative to scale_of)."""
    k = col.order
    h_e = col.height / col.n_z
    t = np.asarray(times, float)[measured(col, test, times)]
    kw = dict(height=col.height, aggregate_modulus=col.aggregate_modulus,
              permeability=col.permeability)

    def p_exact(z):
        if test == "creep":
            return bp.creep_profile(z[:, None], t[None, :], load=col.load, **kw).fluid_stress
        return bp.relaxation_profile(z[:, None], t[None, :], t0=RAMP * col.tau,
                                     final_strain=col.strain, **kw).fluid_stress

    xi = (np.arange(40) + 0.5) / 40                      # midpoints: mean over each element
    L = (np.stack([2 * (xi - 0.5) * (xi - 1), -4 * xi * (xi - 1), 2 * xi * (xi - 0.5)])
         if k == 2 else np.stack([1 - xi, xi]))
    pn = p_exact(np.linspace(0.0, col.height, k * col.n_z + 1))            # (nodes, t)
    worst = np.zeros(t.size)
    for e in range(col.n_z):
        Ih = np.einsum("aq,at->qt", L, pn[k * e:k * e + k + 1])
        worst += np.abs(p_exact((e + xi) * h_e) - Ih).mean(axis=0) / col.n_z
    return float(worst.max()) / abs(col.load)


def space_cap(col: Column, test: str, times, *, floor: float | None = None) -> float:
    """CAP_FACTOR x interpolant_error + the model floor (default odd_nonlinearity),
    relative to scale_of."""
    floor = odd_nonlinearity(test, col.strain) if floor is None else floor
    return CAP_FACTOR * interpolant_error(col, test, times) + floor


def stiffer_oracle(col: Column, times, test: str, factor: float = 1.1) -> np.ndarray:
    """The negative control of the oracle: :func:`oracle_value` with H_A x factor at the
    same load (creep) or the same final strain (relaxation)."""
    strain = col.strain / factor if test == "creep" else col.strain
    return oracle_value(replace(col, aggregate_modulus=factor * col.aggregate_modulus,
                                strain=strain), times, test)
