"""SUPG stabilisation parameter tau for the solute equation `(stabilizedmassbal)`.

Two definitions, both pointwise on arrays (no mesh, no scikit-fem):

1. **Element-matrix tau** of Tezduyar & Osawa (2000), the one the paper says it uses
   ("calculated from the L2 norms of element level matrices"). With the element matrices

       c_ab  = int_K N_a (a . grad N_b)             (advection)
       k_ab  = int_K grad N_a . D grad N_b          (diffusion)
       k~_ab = int_K (a . grad N_a)(a . grad N_b)   (streamline diffusion)

   the three limits are

       tau_S1 = ||c|| / ||k~||           advection limit            [s]
       tau_S2 = dt / 2                   transient limit            [s]
       tau_S3 = tau_S1 Re_K,  Re_K = ||c|| / ||k||   diffusion limit [s]

   combined as tau = (tau_S1^-r + tau_S2^-r + tau_S3^-r)^(-1/r), r = 2.
   ``||.||`` is the matrix 2-norm (largest singular value) by default; the Frobenius norm
   is selectable. For 1D P1 with constant a, D on an element of length h both norms give
   tau_S1 = h / (2|a|) and tau_S3 = h^2 / (4 D) (``tests/transport/test_supg_tau.py``).
   What was checked: the definitions above are the element-matrix ones of Tezduyar &
   Osawa (2000) as commonly restated, checked here by dimensions, not against the original
   text (c ~ |a| h^(d-1), k ~ D h^(d-2), k~ ~ |a|^2 h^(d-2), so tau_S1 and tau_S3 are times and
   Re_K is a cell Peclet number) and by their 1D P1 limits, which coincide with the
   well-known advective (h/2|a|) and diffusive (h^2/4D) limits of Tezduyar (2003).
   Note: tau_S3 is the *diffusive* limit although it is written tau_S1 Re_K.

2. **Brooks-Hughes tau** (Brooks & Hughes 1982):
   tau = h / (2|a|) (coth Pe_h - 1 / Pe_h), Pe_h = |a| h / (2 D), evaluated by its series
   Pe_h/3 - Pe_h^3/45 + ... for Pe_h < 0.1 (the closed form loses all digits as
   Pe_h -> 0), so tau -> h^2 / (12 D) as |a| -> 0, and tau -> h / (2|a|) as D -> 0.
   With P1 it makes steady 1D constant-coefficient problems without source nodally exact.
   In multi-D h is the streamline element length h_UGN = 2|a| / sum_a |a . grad N_a|
   (Tezduyar 2003), computed by :func:`streamline_length`.

3. **Transient limit optional**: ``SoluteProblem(tau_transient="steady")`` drops tau_S2
   (dt = inf in the formulas above), the remedy of John & Novo (2011) for the loss of
   accuracy of a tau that vanishes with dt; the default "paper" keeps it.

4. **YZbeta discontinuity capturing** (Tezduyar & Senga 2006; Bazilevs et al. 2007):
   :func:`yzbeta_viscosity`, an added diffusivity proportional to the residual, for
   layers SUPG leaves oscillating (``SoluteProblem(dc="yzbeta")``; off by default, the
   paper prints none).

Units: a in m/s, D in m^2/s, h in m, dt in s, tau in s.
"""

from __future__ import annotations

import numpy as np

from reference.registry import Equation

TAU_KINDS = ("tezduyar", "brooks-hughes", "none")


def _positive(name: str, x, *, allow_zero: bool = True) -> np.ndarray:
    x = np.asarray(x, dtype=float)
    if not np.all(np.isfinite(x)):
        raise ValueError(f"{name} must be finite")
    if np.any(x < 0) or (not allow_zero and np.any(x == 0)):
        raise ValueError(f"{name} must be {'>= 0' if allow_zero else '> 0'}")
    return x


def coth_minus_inverse(Pe: np.ndarray) -> np.ndarray:
    """The upwind function xi(Pe) = coth Pe - 1/Pe, with its series for Pe < 0.1.

    xi(Pe) = Pe/3 - Pe^3/45 + 2 Pe^5/945 - Pe^7/4725 + 2 Pe^9/93555 + O(Pe^11); the
    truncation error is < 1e-15 relative at Pe = 0.1. Above, the closed form loses about
    3/Pe^2 ulps to cancellation (< 1e-13 relative). xi(0) = 0, xi -> 1 as Pe -> inf.
    Dimensionless, any shape.
    """
    Pe = _positive("Pe", Pe)
    out = np.empty_like(Pe)
    small = Pe < 0.1
    p = Pe[small]
    p2 = p * p
    out[small] = p * (1 / 3 + p2 * (-1 / 45 + p2 * (2 / 945 + p2 * (-1 / 4725 + p2 * 2 / 93555))))
    q = Pe[~small]
    # coth q = 1 + 2 / (exp(2q) - 1); expm1 keeps digits, exp overflow beyond q ~ 355
    with np.errstate(over="ignore"):
        out[~small] = 1.0 + 2.0 / np.expm1(np.minimum(2.0 * q, 700.0)) - 1.0 / q
    return out


def element_peclet(*, a_norm, h, D) -> np.ndarray:
    """Element Peclet number Pe_h = |a| h / (2 D), dimensionless. D = 0 gives inf."""
    a_norm = _positive("a_norm", a_norm)
    h = _positive("h", h, allow_zero=False)
    D = _positive("D", D)
    with np.errstate(divide="ignore", invalid="ignore"):
        Pe = np.where(D > 0, a_norm * h / (2.0 * np.where(D > 0, D, 1.0)), np.inf)
    return np.where(a_norm == 0, 0.0, Pe)


def brooks_hughes_tau(*, a_norm, h, D) -> np.ndarray:
    """Brooks-Hughes SUPG parameter tau = h/(2|a|) (coth Pe_h - 1/Pe_h) [s].

    Parameters: ``a_norm`` |a| (m/s), ``h`` element length along the stream (m), ``D``
    diffusivity (m^2/s); broadcastable arrays. Limits: |a| -> 0 gives h^2/(12 D); D -> 0
    gives h/(2|a|). |a| = D = 0 raises ValueError (tau undefined).
    """
    a_norm = _positive("a_norm", a_norm)
    D = _positive("D", D)
    h = _positive("h", h, allow_zero=False)
    a_norm, h, D = np.broadcast_arrays(a_norm, h, D)
    if np.any((a_norm == 0) & (D == 0)):
        raise ValueError("a_norm and D are both zero somewhere: tau undefined")
    tau = np.empty(a_norm.shape)
    adv = a_norm > 0
    Pe = element_peclet(a_norm=a_norm[adv], h=h[adv], D=D[adv])
    xi = np.where(np.isinf(Pe), 1.0, coth_minus_inverse(np.where(np.isinf(Pe), 1.0, Pe)))
    tau[adv] = h[adv] / (2.0 * a_norm[adv]) * xi
    tau[~adv] = h[~adv] ** 2 / (12.0 * D[~adv])
    return tau


def _matrix_norm(M: np.ndarray, kind: str) -> np.ndarray:
    if kind == "2":
        return np.linalg.norm(M, ord=2, axis=(-2, -1))
    if kind == "fro":
        return np.linalg.norm(M, ord="fro", axis=(-2, -1))
    raise ValueError(f"matrix_norm must be '2' or 'fro', got {kind!r}")


def tezduyar_tau_components(*, c, k, k_tilde, dt, matrix_norm: str = "2"):
    """The limits (tau_S1, tau_S2, tau_S3) of Tezduyar & Osawa (2000) from element matrices.

    Parameters
    ----------
    c, k, k_tilde : (..., n, n) element advection, diffusion and streamline-diffusion
        matrices (see the module docstring), one per element.
    dt : time step (s), or ``inf`` for a steady problem (tau_S2 = inf, no transient limit).
    Returns three arrays of shape (...); inf where a limit does not constrain (no
    advection: tau_S1 = inf; no diffusion: tau_S3 = inf).
    """
    nc = _matrix_norm(np.asarray(c, float), matrix_norm)
    nk = _matrix_norm(np.asarray(k, float), matrix_norm)
    nkt = _matrix_norm(np.asarray(k_tilde, float), matrix_norm)
    dt = float(dt)
    if not dt > 0:
        raise ValueError(f"dt must be > 0 (inf for steady), got {dt!r}")
    with np.errstate(divide="ignore", invalid="ignore"):
        tau_S1 = np.where(nkt > 0, nc / np.where(nkt > 0, nkt, 1.0), np.inf)
        Re = np.where(nk > 0, nc / np.where(nk > 0, nk, 1.0), np.inf)
        tau_S3 = np.where(nk > 0, tau_S1 * Re, np.inf)
    tau_S3 = np.where((nkt == 0) & (nk > 0), np.inf, tau_S3)
    tau_S2 = np.full(nc.shape, dt / 2.0)
    return tau_S1, tau_S2, tau_S3


def tezduyar_tau(*, c, k, k_tilde, dt, r: float = 2.0, matrix_norm: str = "2") -> np.ndarray:
    """Element-matrix SUPG parameter tau = (tau_S1^-r + tau_S2^-r + tau_S3^-r)^(-1/r) [s].

    Arguments as :func:`tezduyar_tau_components`; ``r`` = 2 as in Tezduyar & Osawa (2000).
    Returns shape (...) (one value per element). Raises ValueError where every limit is
    infinite (no advection, no diffusion, steady): tau undefined.
    """
    if not r > 0:
        raise ValueError(f"r must be > 0, got {r!r}")
    t1, t2, t3 = tezduyar_tau_components(c=c, k=k, k_tilde=k_tilde, dt=dt,
                                         matrix_norm=matrix_norm)
    inv = sum(np.where(np.isinf(t), 0.0, 1.0 / np.where(np.isinf(t), 1.0, t)) ** r
              for t in (t1, t2, t3))
    if np.any(inv == 0):
        raise ValueError("tau undefined: no advection, no diffusion and dt = inf")
    return inv ** (-1.0 / r)


def streamline_length(*, a, grad_N) -> np.ndarray:
    """Streamline element length h_UGN = 2 |a| / sum_b |a . grad N_b| (Tezduyar 2003) [m].

    ``a`` (..., dim), ``grad_N`` (..., n, dim) gradients of the element's n shape
    functions. Where a = 0 returns nan (the caller then uses the element diameter).
    """
    a = np.asarray(a, float)
    s = np.abs(np.einsum("...i,...bi->...b", a, np.asarray(grad_N, float))).sum(axis=-1)
    an = np.linalg.norm(a, axis=-1)
    with np.errstate(divide="ignore", invalid="ignore"):
        return np.where(an > 0, 2.0 * an / np.where(s > 0, s, 1.0), np.nan)


def yzbeta_viscosity(*, Z, grad_rho, h, Y: float, beta: float = 1.0) -> np.ndarray:
    """YZbeta discontinuity-capturing diffusivity [m^2/s] (Tezduyar & Senga 2006;
    Bazilevs, Calo, Tezduyar & Hughes 2007, for a scalar unknown)::

        nu = |Y^-1 Z| (|Y^-1 grad rho|^2)^(beta/2 - 1) (h_JGN / 2)^beta

    ``Z`` (...) the strong residual of the equation (kg/m^3/s), ``grad_rho`` (dim, ...)
    (kg/m^4), ``h`` (...) the element length along j = grad rho / |grad rho|,
    h_JGN = 2 / sum_b |j . grad N_b| (:func:`streamline_length` with a = grad rho; m),
    ``Y`` > 0 the scale of rho (kg/m^3; it cancels for beta = 1), ``beta`` 1 (smoother
    layers) or 2 (sharper). nu = 0 where grad rho = 0 (no layer direction). Added to the
    weak form as sum_K int_K nu grad w . grad rho: it vanishes with the residual, so it is
    consistent in the sense that an exact solution makes it zero.
    """
    if beta not in (1.0, 2.0):
        raise ValueError(f"beta must be 1 or 2, got {beta!r}")
    if not (np.isfinite(Y) and Y > 0):
        raise ValueError(f"Y must be finite and > 0, got {Y!r}")
    Z = np.asarray(Z, float)
    g = np.linalg.norm(np.asarray(grad_rho, float), axis=0)
    h = np.asarray(h, float)
    live = (g > 0) & np.isfinite(h)
    with np.errstate(divide="ignore", invalid="ignore"):
        nu = (np.abs(Z) / Y) * (np.where(live, g, 1.0) / Y) ** (beta - 2.0) \
            * (np.where(live, h, 0.0) / 2.0) ** beta
    return np.where(live, nu, 0.0)


EQUATIONS = (
    Equation("stabilizedmassbal", "SUPG tau from element-matrix norms (Tezduyar & Osawa 2000)",
             "supg.tezduyar_tau", reading="R50"),
    Equation("", "Brooks-Hughes SUPG tau h/(2|a|)(coth Pe - 1/Pe)", "supg.brooks_hughes_tau"),
)
