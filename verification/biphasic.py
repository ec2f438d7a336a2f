r"""Analytic oracle for the linear biphasic limit: confined compression creep and stress relaxation.

The limit
---------
In the upper bound of the model (collagen and fluid share one F; the ideal-fluid flux of
``(fluidflux)`` with the gravity and chemical-potential terms dropped, M^f = D^f J GRAD p in
the reference configuration, p the fluid stress, tension positive), at small strain and
kappa^f -> infinity (an incompressible fluid), the mixture reduces to the linear biphasic
theory of Mow, Kuei, Lai & Armstrong (1980), which in 1D is Terzaghi's consolidation. The
volumetric fluid flux relative to the solid is w = M^f / rho^f = (D^f / rho^f_ini) GRAD p,
so the permeability is

    k = D^f / rho^f_ini                m^4/(N s)   (D^f in s, rho^f_ini in kg/m^3),

and the aggregate (confined, constrained) modulus H_A, Pa, is the network's small-strain
stiffness dP_33/dF_33 at F = 1 along the loading axis, all other strain components held at
zero (:func:`network_aggregate_modulus`).

The 1D problem
--------------
A layer 0 <= z <= h sits on a rigid, impermeable, fixed base at z = 0, is laterally
confined, and is loaded through a free-draining platen at z = h. Unknowns: the solid
displacement u(z, t) (positive upward, so compression gives u < 0) and the fluid stress
p(z, t) (tension positive: p < 0 is a pore pressure). With the strain eps = du/dz:

- total stress          sigma_zz = H_A eps + p;
- equilibrium           d sigma_zz / dz = 0, so sigma_zz = sigma(t) is uniform;
- Darcy                 w = k dp/dz (fluid moves towards higher fluid stress, i.e. lower
                        pressure);
- mixture continuity    d/dz (du/dt + w) = 0, and du/dt = w = 0 at the base, so
                        du/dt + k dp/dz = 0 everywhere.

With dp/dz = -H_A d^2u/dz^2 this is the consolidation (diffusion) equation

    du/dt = c d^2u/dz^2,    c = H_A k  (m^2/s),    tau = h^2 / c  (s),

and likewise d eps/dt = c d^2 eps/dz^2. Boundary conditions: u(0, t) = 0 (and so
d eps/dz (0, t) = 0); at z = h, p = 0, so sigma(t) = H_A eps(h, t). Dimensionless
x = z / h, T = t / tau.

Creep (Terzaghi 1943; Mow et al. 1980)
--------------------------------------
A compressive traction ``load`` q > 0 is applied at t = 0+: sigma = -q, eps(h, t) = -q/H_A,
u(z, 0+) = 0 (the undrained response is rigid in 1D: the fluid carries the whole load,
p(z, 0+) = -q). Separating u = -(q/H_A) z + v with v(0) = 0, dv/dz(h) = 0 gives the modes
sin(M_n x), M_n = (2n + 1) pi / 2, n >= 0, and the coefficients of (q/H_A) z,
(2/h) int_0^h z sin(M_n z/h) dz = 2 h (-1)^n / M_n^2:

    u(z, t)  = -(q/H_A) [z - 2 h sum_n (-1)^n sin(M_n x) exp(-M_n^2 T) / M_n^2],
    p(z, t)  = sigma - H_A du/dz = -2 q sum_n (-1)^n cos(M_n x) exp(-M_n^2 T) / M_n,
    u_top(t) = -(q h/H_A) [1 - sum_n 2 exp(-M_n^2 T) / M_n^2]        (sum_n 2/M_n^2 = 1).

Short time (the image series of the plane sheet, Crank 1975, section 4.3.1; Carslaw &
Jaeger 1959, section 3.3): reflecting the drained face about the impermeable base,

    eps(z, t) = -(q/H_A) sum_{m>=0} (-1)^m [erfc((h - z + 2 m h)/(2 sqrt(c t)))
                                           + erfc((h + z + 2 m h)/(2 sqrt(c t)))],
    u_top(t)  = int_0^h eps dz
              = -(q h/H_A) 2 sqrt(T) [1/sqrt(pi) + 2 sum_{m>=1} (-1)^m ierfc(m / sqrt(T))],

ierfc(x) = exp(-x^2)/sqrt(pi) - x erfc(x); the leading term -(q h/H_A) 2 sqrt(T/pi) is
Terzaghi's U = sqrt(4 T / pi). The image series converges fast for small T, the Fourier
series for large T; both are exact.

Stress relaxation (Mow et al. 1980)
-----------------------------------
The top surface is displaced at constant speed V = eps0 h / t0 to the final compressive
strain eps0 > 0 over 0 <= t <= t0 and then held: u(h, t) = -V min(t, t0). The response to a
unit step of the top displacement, u(h, t) = -H(t), is (modes sin(n pi x), n >= 1)

    U1(z, t) = -[x + 2 sum_{n>=1} (-1)^n sin(n pi x) exp(-n^2 pi^2 T) / (n pi)].

Duhamel's superposition integral u(z, t) = int_0^t V U1(z, t - s) ds gives the response
R(z, t) to an unbounded ramp (the sums in closed form: sum (-1)^n sin(n pi x)/n^3 =
-(pi^3/12) x (1 - x^2), sum 1/n^2 = pi^2/6, sum (1 - (-1)^n cos(n pi x))/n^2 =
(pi^2/4)(1 - x^2)):

    R(z, t) = -V [x t - (tau/6) x (1 - x^2)
                  - (2 tau/pi^3) sum (-1)^n sin(n pi x) exp(-n^2 pi^2 T) / n^3],

and the ramp-and-hold response is the ramp minus a ramp delayed by t0,

    u(z, t) = R(z, t) - H(t - t0) R(z, t - t0).

The reaction (compressive-positive total) stress at the platen, s(t) = -sigma(t) =
-H_A du/dz(h, t), is s_R(t) - H(t - t0) s_R(t - t0) with

    s_R(t) = (H_A eps0 / t0) [t + tau/3 - (2 tau/pi^2) sum_{n>=1} exp(-n^2 pi^2 T) / n^2],

which is Mow et al. (1980)'s series,

    0 <= t <= t0:  s(t) = H_A eps0 [t/t0 + (2 tau/(pi^2 t0)) sum (1 - exp(-n^2 pi^2 T))/n^2],
    t >= t0:       s(t) = H_A eps0 [1 + (2 tau/(pi^2 t0))
                              sum (exp(-n^2 pi^2 (T - T0)) - exp(-n^2 pi^2 T))/n^2],

so s(t0) > H_A eps0 (the peak) and s -> H_A eps0 (the equilibrium stress) as t -> inf. The
fluid stress of the ramp is p_R = -(H_A V tau/h) [(1 - x^2)/2 - (2/pi^2) sum (1 - (-1)^n
cos(n pi x)) exp(-n^2 pi^2 T) / n^2], p = p_R(t) - H(t - t0) p_R(t - t0).

Series truncation
-----------------
Every series here is sum_n a_n exp(-lambda_n T) with |a_n| <= a_0 and, with the closed forms
above, all remaining sums vanish as T -> inf. ``n_terms=None`` takes the smallest N with
lambda_N T_min >= ln(1/rtol) (T_min the smallest positive T asked for), plus two, capped at
``max_terms``: each neglected term is then below rtol |a_n|, and the tail is below
rtol sum_{n>=N} |a_n|. At T = 0 the closed forms give the exact 0+ values directly. Small T
needs many terms (N ~ sqrt(ln(1/rtol)/T)/pi): 2 x 10^4 at T = 10^-8; below that the cap
leaves a tail of at most ~ 1/max_terms of the scale; use :func:`creep_displacement_short_time`.

Independent numerical check
---------------------------
:func:`solve_1d_linear` integrates du/dt = c d^2u/dz^2 by second-order central differences
on a uniform grid of ``n_cells`` cells (ghost node at a traction boundary) and
Crank-Nicolson in time with Rannacher start-up (backward-Euler half steps after t = 0 and
after each kink of the boundary data; Rannacher 1984), so its error is
O((dz/h)^2 + (dt/tau)^2). It shares no code with the project's finite elements.

Sources
-------
- V. C. Mow, S. C. Kuei, W. M. Lai, C. G. Armstrong (1980), Biphasic creep and stress
  relaxation of articular cartilage in compression: theory and experiments. J. Biomech.
  Eng. 102:73-84 (the confined-compression creep and ramp-relaxation series).
- K. Terzaghi (1943), Theoretical Soil Mechanics, Wiley, ch. XIII (1D consolidation).
- J. Crank (1975), The Mathematics of Diffusion, 2nd ed., Oxford, section 4.3.1 (plane
  sheet: Fourier and ierfc series for the uptake).
- H. S. Carslaw, J. C. Jaeger (1959), Conduction of Heat in Solids, 2nd ed., Oxford.
- R. Rannacher (1984), Finite element solution of diffusion problems with irregular data,
  Numer. Math. 43:309-327.
- The paper, ``(fluidflux)`` and section ``flux const``, for M^f; ``(wlcmeq)`` for the
  network (:mod:`reference.collagen`).

Units: lengths m, times s, stresses and moduli Pa, permeability m^4/(N s), D^f s,
concentrations kg/m^3.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Sequence
from dataclasses import dataclass

import numpy as np
from scipy.linalg import solve_banded
from scipy.special import erfc

DEFAULT_RTOL = 1e-14   # relative size of the first neglected series term
MAX_TERMS = 200_000    # cap on the number of series terms (tail <= ~1/MAX_TERMS of the scale)
_BLOCK = 1 << 21       # elements per block when summing series (memory bound)


# ---------------------------------------------------------------- parameters

@dataclass(frozen=True)
class BiphasicParameters:
    """Linear biphasic parameters of the model's small-strain, kappa^f -> inf limit.

    Attributes
    ----------
    permeability : k = D^f / rho^f_ini, m^4/(N s) (= m^3 s/kg).
    aggregate_modulus : H_A, Pa.
    consolidation_coefficient : c = H_A k, m^2/s.
    height : layer height h, m, or None.
    tau : time constant h^2 / (H_A k), s, or None without a height.
    """

    permeability: float
    aggregate_modulus: float
    consolidation_coefficient: float
    height: float | None = None
    tau: float | None = None

    def time_constant(self, height: float) -> float:
        """tau = h^2 / (H_A k), s, for a layer of height ``height`` (m)."""
        _positive("height", height)
        return height**2 / self.consolidation_coefficient


def biphasic_parameters(D_f: float, rho_f_ini: float, aggregate_modulus: float,
                        height: float | None = None) -> BiphasicParameters:
    """Permeability and time constant of the linear biphasic limit.

    Parameters
    ----------
    D_f : fluid mobility D^f of ``(fluidflux)``, s (M^f = D^f GRAD p, kg/(m^2 s)).
    rho_f_ini : initial fluid concentration rho^f_ini, kg/m^3.
    aggregate_modulus : H_A, Pa (e.g. :func:`network_aggregate_modulus`).
    height : optional layer height h, m, for tau.

    Returns
    -------
    BiphasicParameters with k = D_f / rho_f_ini (m^4/(N s)), c = H_A k (m^2/s) and, with a
    height, tau = h^2 / (H_A k) (s).
    """
    _positive("D_f", D_f)
    _positive("rho_f_ini", rho_f_ini)
    _positive("aggregate_modulus", aggregate_modulus)
    k = D_f / rho_f_ini
    c = aggregate_modulus * k
    tau = None
    if height is not None:
        _positive("height", height)
        tau = height**2 / c
    return BiphasicParameters(permeability=k, aggregate_modulus=float(aggregate_modulus),
                              consolidation_coefficient=c,
                              height=None if height is None else float(height), tau=tau)


def network_aggregate_modulus(axis: int = 2, *, params=None, axes=None) -> float:
    """Small-strain constrained (aggregate) modulus of the WLC network along a unit-cell axis.

    H_A = N_a,i N_a,J N_a,k N_a,L A_iJkL at F = 1, A = dP/dF^e from
    :meth:`reference.collagen.WormLikeChainNetwork.tangent`, N_a the unit-cell axis ``axis``
    (row ``axis`` of ``axes``). With the default Cartesian axes this is A[a, a, a, a], e.g.
    dP_33/dF_33 for ``axis=2`` (N_3 = e_z, the tendon axis). It is the linear confined
    modulus because F^e = 1 is stress free with the default log coefficient (register R1),
    so A = CC there; with rho0^c = rho0^c_ini the mass-specific scaling (R2) is 1.

    Parameters
    ----------
    axis : 0, 1 or 2 for N_1, N_2, N_3.
    params : :class:`reference.parameters.TissueParameters`; default ``TENDON``.
    axes : (3, 3) rows N_1, N_2, N_3; default the Cartesian basis.

    Returns
    -------
    H_A in Pa (about 22285 Pa along N_3 and 22137 Pa along N_1 for ``TENDON``).
    """
    from reference.collagen import WormLikeChainNetwork
    from reference.parameters import TENDON

    if axis not in (0, 1, 2):
        raise ValueError(f"'axis' must be 0, 1 or 2, got {axis!r}")
    net = WormLikeChainNetwork(TENDON if params is None else params)
    N = np.eye(3) if axes is None else np.asarray(axes, dtype=float)
    A = net.tangent(np.eye(3), axes=N)
    n = N[axis]
    return float(np.einsum("i,j,k,l,ijkl->", n, n, n, n, A))


# ---------------------------------------------------------------- helpers

def _positive(name: str, value: float) -> None:
    if not isinstance(value, (int, float, np.floating)) or isinstance(value, bool):
        raise TypeError(f"{name!r} must be a real number, got {value!r}")
    if not math.isfinite(value) or value <= 0:
        raise ValueError(f"{name!r} must be finite and > 0, got {value!r}")


def _times(t) -> np.ndarray:
    t = np.asarray(t, dtype=float)
    if not np.all(np.isfinite(t)) or np.any(t < 0):
        raise ValueError("times 't' must be finite and >= 0 (t = 0 means 0+)")
    return t


def _heights(z, height: float) -> np.ndarray:
    x = np.asarray(z, dtype=float) / height
    if not np.all(np.isfinite(x)) or np.any(x < -1e-12) or np.any(x > 1 + 1e-12):
        raise ValueError("'z' must lie in [0, height]")
    return np.clip(x, 0.0, 1.0)


def auto_terms(T, *, first: float, spacing: float = math.pi, rtol: float = DEFAULT_RTOL,
               max_terms: int = MAX_TERMS) -> int:
    """Number of terms N for sum_{n<N} a_n exp(-M_n^2 T), M_n = first + spacing n.

    Smallest N with M_N^2 T_min >= ln(1/rtol), plus two, capped at ``max_terms``; T_min is
    the smallest positive dimensionless time in ``T`` (1 if none is positive).
    """
    T = np.asarray(T, dtype=float)
    pos = T[T > 0]
    if pos.size == 0:
        return 1
    Mneed = math.sqrt(math.log(1.0 / rtol) / float(pos.min()))
    N = math.ceil(max(Mneed - first, 0.0) / spacing) + 2
    return int(min(max(N, 1), max_terms))


def _mode_sum(T: np.ndarray, x: np.ndarray, weight: Callable[[np.ndarray, np.ndarray],
              np.ndarray], M: np.ndarray) -> np.ndarray:
    """sum_n weight(M_n, x) exp(-M_n^2 T) over broadcast (T, x), summed in memory blocks."""
    T, x = np.broadcast_arrays(T, x)
    shape = T.shape
    Tf, xf = T.ravel(), x.ravel()
    out = np.zeros(Tf.size)
    if Tf.size == 0:
        return out.reshape(shape)
    step = max(1, _BLOCK // Tf.size)
    for s in range(0, M.size, step):
        m = M[None, s:s + step]
        out += np.sum(weight(m, xf[:, None]) * np.exp(-(m**2) * Tf[:, None]), axis=1)
    return out.reshape(shape)


def _eigen(n_terms: int, first: float) -> np.ndarray:
    if not isinstance(n_terms, (int, np.integer)) or n_terms < 1:
        raise ValueError(f"'n_terms' must be a positive integer, got {n_terms!r}")
    return first + math.pi * np.arange(n_terms, dtype=float)


# ---------------------------------------------------------------- creep

def creep_displacement(t, *, load: float, height: float, aggregate_modulus: float,
                       permeability: float, n_terms: int | None = None,
                       rtol: float = DEFAULT_RTOL) -> np.ndarray:
    """Top-surface displacement u(h, t) in confined-compression creep (Terzaghi series).

    u_top(t) = -(q h/H_A) [1 - sum_{n>=0} 2 exp(-M_n^2 t/tau) / M_n^2], M_n = (2n+1) pi/2,
    tau = h^2 / (H_A k).

    Parameters
    ----------
    t : times, s, >= 0 (any shape); t = 0 means 0+ (u_top = 0 exactly).
    load : compressive traction q > 0 applied at t = 0+, Pa.
    height : layer height h, m.
    aggregate_modulus : H_A, Pa.
    permeability : k, m^4/(N s).
    n_terms : number of series terms; None chooses it from t (see the module docstring).
    rtol : relative size of the first neglected term when ``n_terms`` is None.

    Returns
    -------
    u_top, m, shape of ``t``: positive upward, so compression gives u_top <= 0, tending to
    -q h / H_A as t -> inf.
    """
    for name, v in (("load", load), ("height", height), ("aggregate_modulus", aggregate_modulus),
                    ("permeability", permeability)):
        _positive(name, v)
    t = _times(t)
    T = t * aggregate_modulus * permeability / height**2
    N = auto_terms(T, first=math.pi / 2, rtol=rtol) if n_terms is None else n_terms
    M = _eigen(N, math.pi / 2)
    s = _mode_sum(T, np.zeros_like(T), lambda m, _x: 2.0 / m**2, M)
    s = np.where(T == 0, 1.0, s)
    return -(load * height / aggregate_modulus) * (1.0 - s)


def _ierfc(x: np.ndarray) -> np.ndarray:
    """First repeated integral of erfc, ierfc(x) = exp(-x^2)/sqrt(pi) - x erfc(x)."""
    return np.exp(-x**2) / math.sqrt(math.pi) - x * erfc(x)


def creep_displacement_short_time(t, *, load: float, height: float, aggregate_modulus: float,
                                  permeability: float, n_images: int | None = None,
                                  rtol: float = DEFAULT_RTOL) -> np.ndarray:
    """Top displacement in creep from the image (complementary-error-function) series.

    u_top = -(q h/H_A) 2 sqrt(T) [1/sqrt(pi) + 2 sum_{m>=1} (-1)^m ierfc(m/sqrt(T))],
    T = t/tau (Crank 1975, section 4.3.1). Exact for every T; fast for T <~ 1, where a few
    images suffice (the m-th is ~ exp(-m^2/T)).

    Parameters
    ----------
    t, load, height, aggregate_modulus, permeability : as :func:`creep_displacement`.
    n_images : number of image terms m = 1..n_images; None: smallest with
        m^2/T_max >= ln(1/rtol), plus one.

    Returns
    -------
    u_top, m, shape of ``t`` (negative in compression).
    """
    for name, v in (("load", load), ("height", height), ("aggregate_modulus", aggregate_modulus),
                    ("permeability", permeability)):
        _positive(name, v)
    t = _times(t)
    T = t * aggregate_modulus * permeability / height**2
    if n_images is None:
        Tmax = float(T.max()) if T.size else 0.0
        n_images = math.ceil(math.sqrt(Tmax * math.log(1.0 / rtol))) + 1
    rT = np.sqrt(T)
    safe = np.where(rT > 0, rT, 1.0)   # T = 0: the prefactor sqrt(T) makes u_top = 0
    acc = np.full(T.shape, 1.0 / math.sqrt(math.pi))
    for m in range(1, n_images + 1):
        acc = acc + 2.0 * (-1) ** m * _ierfc(m / safe)
    return -(load * height / aggregate_modulus) * 2.0 * rT * acc


@dataclass(frozen=True)
class Profile:
    """Displacement and fluid stress fields u(z, t), m, and p(z, t), Pa (tension positive)."""

    displacement: np.ndarray
    fluid_stress: np.ndarray


def creep_profile(z, t, *, load: float, height: float, aggregate_modulus: float,
                  permeability: float, n_terms: int | None = None,
                  rtol: float = DEFAULT_RTOL) -> Profile:
    """Fields in confined-compression creep (Terzaghi series), broadcast over ``z`` and ``t``.

    u = -(q/H_A) [z - 2 h sum (-1)^n sin(M_n z/h) exp(-M_n^2 T)/M_n^2],
    p = -2 q sum (-1)^n cos(M_n z/h) exp(-M_n^2 T)/M_n, M_n = (2n+1) pi/2.

    Parameters
    ----------
    z : heights in [0, h], m (broadcast against ``t``).
    t : times, s, >= 0; t = 0 means 0+: u = 0, p = -q below the top, p(h) = 0.
    load, height, aggregate_modulus, permeability, n_terms, rtol : as
        :func:`creep_displacement`.

    Returns
    -------
    Profile: u (m, positive upward) and p (Pa, tension positive, so p < 0 is a pressure);
    the total stress is -q throughout.
    """
    for name, v in (("load", load), ("height", height), ("aggregate_modulus", aggregate_modulus),
                    ("permeability", permeability)):
        _positive(name, v)
    x = _heights(z, height)
    T = _times(t) * aggregate_modulus * permeability / height**2
    x, T = np.broadcast_arrays(x, T)
    N = auto_terms(T, first=math.pi / 2, rtol=rtol) if n_terms is None else n_terms
    M = _eigen(N, math.pi / 2)
    # (-1)^n = round(sin(M_n)) for M_n = (2n+1) pi/2
    su = _mode_sum(T, x, lambda m, xx: np.round(np.sin(m)) * np.sin(m * xx) / m**2, M)
    sp = _mode_sum(T, x, lambda m, xx: np.round(np.sin(m)) * np.cos(m * xx) / m, M)
    u = -(load / aggregate_modulus) * height * (x - 2.0 * su)
    p = -2.0 * load * sp
    zero = T == 0
    u = np.where(zero, 0.0, u)
    p = np.where(zero, np.where(x < 1.0, -load, 0.0), p)
    p = np.where(x == 1.0, 0.0, p)
    return Profile(displacement=u, fluid_stress=p)


# ---------------------------------------------------------------- stress relaxation

def _check_relaxation(t0, final_strain, height, aggregate_modulus, permeability) -> None:
    for name, v in (("t0", t0), ("final_strain", final_strain), ("height", height),
                    ("aggregate_modulus", aggregate_modulus), ("permeability", permeability)):
        _positive(name, v)


def _ramp_stress_unit(T: np.ndarray, n_terms: int | None, rtol: float) -> np.ndarray:
    """T + 1/3 - (2/pi^2) sum_{n>=1} exp(-n^2 pi^2 T)/n^2 (zero at T = 0), for T >= 0."""
    N = auto_terms(T, first=math.pi, rtol=rtol) if n_terms is None else n_terms
    M = _eigen(N, math.pi)          # n pi, n = 1..N
    s = _mode_sum(T, np.zeros_like(T), lambda m, _x: 2.0 / m**2, M)   # 2/(n pi)^2
    s = np.where(T == 0, 1.0 / 3.0, s)
    return T + 1.0 / 3.0 - s


def relaxation_stress(t, *, t0: float, final_strain: float, height: float,
                      aggregate_modulus: float, permeability: float,
                      n_terms: int | None = None, rtol: float = DEFAULT_RTOL) -> np.ndarray:
    """Reaction stress at the platen in ramp-and-hold confined compression (Mow et al. 1980).

    s(t) = s_R(t) - H(t - t0) s_R(t - t0),
    s_R(t) = (H_A eps0 tau/t0) [T + 1/3 - (2/pi^2) sum_{n>=1} exp(-n^2 pi^2 T)/n^2],
    i.e. H_A eps0 [t/t0 + 2 tau/(pi^2 t0) sum (1 - e^{-n^2 pi^2 T})/n^2] during the ramp and
    H_A eps0 [1 + 2 tau/(pi^2 t0) sum (e^{-n^2 pi^2 (T - T0)} - e^{-n^2 pi^2 T})/n^2] after.

    Parameters
    ----------
    t : times, s, >= 0.
    t0 : ramp duration, s (top surface moves at eps0 h / t0, then is held).
    final_strain : final compressive strain eps0 > 0 (u_top = -eps0 h at the end).
    height, aggregate_modulus, permeability : h (m), H_A (Pa), k (m^4/(N s)).
    n_terms, rtol : series truncation (see the module docstring).

    Returns
    -------
    s(t), Pa, compressive positive (s = -sigma_zz, the total stress being uniform); peak at
    t = t0, tending to the equilibrium stress H_A eps0.
    """
    _check_relaxation(t0, final_strain, height, aggregate_modulus, permeability)
    tau = height**2 / (aggregate_modulus * permeability)
    T = _times(t) / tau
    T0 = t0 / tau
    scale = aggregate_modulus * final_strain * tau / t0
    out = _ramp_stress_unit(T, n_terms, rtol)
    late = T > T0
    if np.any(late):
        out = out - np.where(late, _ramp_stress_unit(np.where(late, T - T0, 0.0), n_terms,
                                                     rtol), 0.0)
    return scale * out


def _ramp_fields_unit(x: np.ndarray, T: np.ndarray, n_terms: int | None,
                      rtol: float) -> tuple[np.ndarray, np.ndarray]:
    """Unbounded-ramp fields per unit V tau: (u / (V tau), p h / (H_A V tau)), T >= 0."""
    N = auto_terms(T, first=math.pi, rtol=rtol) if n_terms is None else n_terms
    M = _eigen(N, math.pi)
    # (-1)^n = round(cos(n pi)) for M = n pi
    su = _mode_sum(T, x, lambda m, xx: np.round(np.cos(m)) * np.sin(m * xx) / m**3, M)
    sp = _mode_sum(T, x, lambda m, xx: (1.0 - np.round(np.cos(m)) * np.cos(m * xx)) / m**2, M)
    u = -(x * T - x * (1.0 - x**2) / 6.0 - 2.0 * su)
    p = -((1.0 - x**2) / 2.0 - 2.0 * sp)
    zero = T == 0
    return np.where(zero, 0.0, u), np.where(zero, 0.0, p)


def relaxation_profile(z, t, *, t0: float, final_strain: float, height: float,
                       aggregate_modulus: float, permeability: float,
                       n_terms: int | None = None, rtol: float = DEFAULT_RTOL) -> Profile:
    """Fields in ramp-and-hold confined compression, broadcast over ``z`` and ``t``.

    u(z, t) = R(z, t) - H(t - t0) R(z, t - t0), with the unbounded-ramp response
    R = -V [x t - (tau/6) x (1 - x^2) - (2 tau/pi^3) sum (-1)^n sin(n pi x) e^{-n^2 pi^2 T}/n^3],
    V = eps0 h / t0, and p likewise from
    p_R = -(H_A V tau/h) [(1 - x^2)/2 - (2/pi^2) sum (1 - (-1)^n cos(n pi x)) e^{-n^2 pi^2 T}/n^2].

    Parameters
    ----------
    z : heights in [0, h], m; t : times, s, >= 0; the rest as :func:`relaxation_stress`.

    Returns
    -------
    Profile: u (m, positive upward; u(h, t) = -eps0 h min(t, t0)/t0) and p (Pa, tension
    positive; p(h, t) = 0).
    """
    _check_relaxation(t0, final_strain, height, aggregate_modulus, permeability)
    tau = height**2 / (aggregate_modulus * permeability)
    x = _heights(z, height)
    T = _times(t) / tau
    x, T = np.broadcast_arrays(x, T)
    T0 = t0 / tau
    V = final_strain * height / t0
    u, p = _ramp_fields_unit(x, T, n_terms, rtol)
    late = T > T0
    if np.any(late):
        u2, p2 = _ramp_fields_unit(x, np.where(late, T - T0, 0.0), n_terms, rtol)
        u = u - np.where(late, u2, 0.0)
        p = p - np.where(late, p2, 0.0)
    return Profile(displacement=V * tau * u, fluid_stress=aggregate_modulus * V * tau / height * p)


# ---------------------------------------------------------------- numerical check

@dataclass(frozen=True)
class Linear1DSolution:
    """Finite-difference solution of the 1D linear biphasic problem.

    Attributes
    ----------
    times : output times, s, (nt,).
    z : grid nodes, m, (n_cells + 1,).
    displacement : u(z, t), m, (nt, n_cells + 1), positive upward.
    fluid_stress : p(z, t), Pa, tension positive, (nt, n_cells + 1).
    stress : compressive-positive total stress -sigma_zz(t), Pa, (nt,).
    dz : grid spacing, m; dt : nominal time step, s.
    """

    times: np.ndarray
    z: np.ndarray
    displacement: np.ndarray
    fluid_stress: np.ndarray
    stress: np.ndarray
    dz: float
    dt: float

    @property
    def top_displacement(self) -> np.ndarray:
        """u(h, t), m, (nt,)."""
        return self.displacement[:, -1]


def solve_1d_linear(times: Sequence[float] | np.ndarray, *, height: float,
                    aggregate_modulus: float, permeability: float, load: float | None = None,
                    top_displacement: Callable[[float], float] | None = None,
                    breakpoints: Sequence[float] = (), n_cells: int = 200,
                    dt: float | None = None, startup_steps: int = 2) -> Linear1DSolution:
    """Crank-Nicolson / central-difference solution of du/dt = H_A k d^2u/dz^2, u(0) = 0.

    Top boundary: either a step compressive traction ``load`` q (Pa) from t = 0+, i.e.
    H_A du/dz(h) = -q through a ghost node, or a prescribed displacement history
    ``top_displacement(t)`` (m, positive upward, zero at t = 0). Initial state u = 0.

    Parameters
    ----------
    times : output times, s, >= 0.
    height, aggregate_modulus, permeability : h (m), H_A (Pa), k (m^4/(N s)).
    load : step compressive traction, Pa (exclusive with ``top_displacement``).
    top_displacement : callable t (s) -> u(h, t) (m).
    breakpoints : times (s) of kinks in the boundary data (e.g. the end of a ramp); the time
        grid lands on them and restarts with backward-Euler half steps there.
    n_cells : number of uniform cells, dz = h / n_cells.
    dt : nominal time step, s; default tau / 2000.
    startup_steps : Crank-Nicolson steps replaced by two backward-Euler half steps each at
        t = 0 and after each breakpoint (Rannacher 1984), damping the non-smooth start.

    Returns
    -------
    Linear1DSolution. Discretisation error O((dz/h)^2 + (dt/tau)^2) away from t = 0.
    """
    for name, v in (("height", height), ("aggregate_modulus", aggregate_modulus),
                    ("permeability", permeability)):
        _positive(name, v)
    if (load is None) == (top_displacement is None):
        raise ValueError("give exactly one of 'load' and 'top_displacement'")
    if load is not None:
        _positive("load", load)
    if not isinstance(n_cells, int) or n_cells < 3:
        raise ValueError(f"'n_cells' must be an integer >= 3, got {n_cells!r}")
    times = _times(np.atleast_1d(times))
    c = aggregate_modulus * permeability
    tau = height**2 / c
    dt = tau / 2000.0 if dt is None else float(dt)
    _positive("dt", dt)
    dz = height / n_cells
    z = np.linspace(0.0, height, n_cells + 1)
    traction = load is not None
    n = n_cells if traction else n_cells - 1   # unknowns: nodes 1..n
    r = c / dz**2
    main = np.full(n, -2.0 * r)
    upper = np.full(n - 1, r)                  # A[i, i+1]
    lower = np.full(n - 1, r)                  # A[i+1, i]
    if traction:
        lower[-1] = 2.0 * r                    # ghost node u_{N+1} = u_{N-1} + 2 dz g

    def apply(v: np.ndarray) -> np.ndarray:
        out = main * v
        out[:-1] += upper * v[1:]
        out[1:] += lower * v[:-1]
        return out

    def forcing(tt: float) -> np.ndarray:
        b = np.zeros(n)
        if traction:
            b[-1] = 2.0 * c * (-load / aggregate_modulus) / dz
        else:
            b[-1] = r * top_displacement(tt)
        return b

    def step(v: np.ndarray, ta: float, h: float, theta: float) -> np.ndarray:
        ab = np.zeros((3, n))
        ab[0, 1:] = -theta * h * upper
        ab[1] = 1.0 - theta * h * main
        ab[2, :-1] = -theta * h * lower
        rhs = v + (1.0 - theta) * h * (apply(v) + forcing(ta)) + theta * h * forcing(ta + h)
        return solve_banded((1, 1), ab, rhs)

    def full(v: np.ndarray, tt: float) -> np.ndarray:
        tail = [] if traction else [top_displacement(tt)]
        return np.concatenate([[0.0], v, tail])

    tmax = float(times.max())
    kinks = sorted({float(b) for b in breakpoints if 0.0 < b < tmax})
    marks = np.unique(np.concatenate([[0.0], times, kinks]))
    restart = {0.0, *kinks}
    v = np.zeros(n)
    states = {0.0: full(v, 0.0)}
    fresh = 0
    for ta, tb in zip(marks[:-1], marks[1:]):
        if ta in restart:
            fresh = startup_steps
        m = max(1, math.ceil((tb - ta) / dt - 1e-9))
        h = (tb - ta) / m
        tt = ta
        for k in range(m):
            if fresh > 0:
                v = step(v, tt, h / 2, 1.0)
                v = step(v, tt + h / 2, h / 2, 1.0)
                fresh -= 1
            else:
                v = step(v, tt, h, 0.5)
            tt = ta + (k + 1) * h
        states[float(tb)] = full(v, float(tb))

    U = np.array([states[float(tk)] for tk in times])
    eps = np.gradient(U, dz, axis=1, edge_order=2)
    if traction:
        sigma = np.full(times.shape, -float(load))
    else:
        sigma = aggregate_modulus * eps[:, -1]
    p = sigma[:, None] - aggregate_modulus * eps
    return Linear1DSolution(times=times, z=z, displacement=U, fluid_stress=p, stress=-sigma,
                            dz=dz, dt=dt)


def main() -> None:
    """Print the model's biphasic parameters for the tendon (Table ``parameters``)."""
    from reference.parameters import GEOMETRY, TENDON, ConstrictionExample

    H3 = network_aggregate_modulus(2)
    H1 = network_aggregate_modulus(0)
    bp = biphasic_parameters(TENDON.D_f, ConstrictionExample().rho0_f_ini, H3,
                             height=GEOMETRY.length)
    print(f"H_A along N_3 = {H3:.6g} Pa, along N_1 = {H1:.6g} Pa")
    print(f"k = {bp.permeability:.4g} m^4/(N s), c = {bp.consolidation_coefficient:.4g} m^2/s, "
          f"tau(h = {GEOMETRY.length} m) = {bp.tau:.4g} s")


if __name__ == "__main__":
    main()
