"""Manufactured solutions for the coupled mechanics-fluid problem (reference configuration).

Problem (``reference.coupling``; reference configuration Omega_0, coordinates X, measure
R dR dZ when axisymmetric), three fields u, rho0^f, p:

- ``(linearmombalance)`` + ``(qrelation)``, quasi-static: DIV P + b0 = 0 with
  P = P^c(F; rho0_c, rho0_c_ini, N) + P^f(F; rho0^f, rho0_f_sat) (upper bound) or
  P = P^c + (P^c : F / 3) F^-T (lower bound), exactly
  :func:`verification.mechanics_studies.symbolic_law`;
- ``(massbalance1)``, iota = f: d rho0^f/dt = Pi^f - DIV M^f + f_f with
  M^f = D^f J GRAD p (``(fluidflux)`` without gravity, mu^f = e^f, P^f = J p F^-T and an
  isotropic mobility: K = J F^-1 (D^f F F^T) F^-T = J D^f 1) and the first-order sink
  Pi^f = -k_f (rho0^f - rho0_f_ini);
- p, tension positive: upper bound p = h(J^*), J^* = J rho0_f_sat / rho0^f, the twin
  :func:`mms.fluid.fluid_mean_stress` with cavitation (``(Pf)``, ``(cavitation)``); lower
  bound p = tr(sigma^c)/3, sigma^c = P^c F^T / J (``(equalpr)``, the twins
  :func:`mms.kinematics.push_forward_stress`, :func:`mms.fluid.lower_bound_fluid_pressure`).

Exact fields (sympy, the existing mechanics MMS of ``verification.mechanics_studies`` made
time dependent): u = g(t) u_0(X) with u_0 = ``exact_displacement``; the collagen growth of
``_exact_fields``; rho0^f = 500 J(u) (1 - 0.03 s(X) q(t)) with the level set s of
``_exact_fields`` (recovered from its rho0^f, not retyped), so that J^* = 1/(1 - 0.03 s q):
cavitated (p = 0) where s > 0, compressed where s < 0, about half the domain each and the
switch fixed in time (q > 0). ``time_dependent=True``: g = 1 + t/2, q = 1 + 0.3 sin(2t);
otherwise g = q = 1 (then the mechanics problem is exactly ``manufactured(geometry, fluid,
mismatch=3/100)``: the coupled studies keep the 3 % mismatch, the mechanics studies use 10 %,
``_mismatch``).
p is the law on these fields (the p equation has no forcing); b0 = -DIV P (complex step of
the compiled law, :func:`mms.mechanics.manufactured_mechanics`); f_f = d rho0^f/dt
+ DIV M^f - Pi^f with every derivative from ``sympy.diff`` (axisymmetric
DIV M = (1/R) d(R M_R)/dR + dM_Z/dZ).

Interface source (upper bound). p is continuous at s = 0 but GRAD p is not: on the
compressed side M^f.n -> -D^f J kappa_f 0.03 q |GRAD s| != 0, on the cavitated side
M^f = 0. The distributional DIV M^f therefore carries a surface term [[M^f . n]] on the
interface Gamma = {s = 0}, and the exact fields satisfy the weak fluid balance only with
the extra source ``int_Gamma f_Gamma w dA`` (dA times R when axisymmetric) on the
right-hand side, f_Gamma = (M^+ - M^-) . n, n = GRAD s/|GRAD s| pointing into the
cavitated side (+). f_Gamma < 0 (the flux towards the front must be removed there);
``interface_source`` returns it (evaluate it on Gamma; with ``interface="aligned"`` Gamma is
the mesh-face plane z = 1/2). It is 0 for the lower bound (p smooth).

Parameters (m, s, Pa, kg/m^3): domains R in [0.5, 1.5], Z in [0, 1] (axisymmetric),
[0.5, 1.5]^2 x [0, 1] (3D); kappa_f = 2e4 Pa (``KAPPA_F_MMS``, about the network's bulk
modulus). Default D_f (``D_F_MMS``) by bound, so that the flux term is of the size of the
rate d rho0^f/dt = 500 (dJ/dt (1 - 0.03 s q) - 0.03 J s dq/dt), ~ 20 kg/m^3/s rms
(dJ/dt ~ g' tr GRAD u_0 ~ 0.5 x 0.1, 0.03 |dq/dt| <= 0.018):

- upper, D_f = 5e-3 s: on the compressed side p ~ 0.03 kappa_f q s (|p| <= 750 Pa) with
  s = cos(pi z), so |DIV(D_f J GRAD p)| ~ D_f 0.03 kappa_f q pi^2 cos(pi z) <= 6e3 D_f q
  ~ 30 kg/m^3/s (rms ~ 15 over the compressed half; measured at D_f = 2e-3: rms 6-8 over
  the whole domain, max 12-16);
- lower, D_f = 3e-4 s: p = tr(sigma^c)/3 in [-5.3e3, 1.4e3] Pa with |GRAD p| ~ 1e4 Pa/m
  rms, |DIV M| ~ 20 rms (measured at D_f = 2e-3: rms 120-160, max ~ 600).

A sink rate k_f ~ 0.5 1/s makes Pi^f = -k_f 500 (J (1 - 0.03 s q) - 1) ~ 20-40 kg/m^3/s,
of the same size (default k_f = 0: no sink). With time_dependent=False the rate term is 0
and f_f = DIV M - Pi.

Cost: the upper bound compiles in ~2 s; the lower bound differentiates the WLC trace twice
in X by ``sympy.diff``: ~10 s axisymmetric, ~70 s in 3D (measured; cached per argument set;
the 3D lower bound is checked once by hand, not in the fast tests).
"""

from __future__ import annotations

import functools
from collections.abc import Callable
from dataclasses import dataclass

import numpy as np
import sympy as sp

import mms.collagen as mcol
import mms.fluid as mflu
from mms.kinematics import push_forward_stress
from mms.mechanics import (ManufacturedMechanics, _compile, deformation_gradient,
                           manufactured_mechanics)
from verification.mechanics_studies import (KAPPA_F_MMS, RHO_INI, X3, XA, _axes_sym,
                                            _exact_fields, exact_displacement, symbolic_law)

T = sp.Symbol("t", real=True)
D_F_MMS = {"upper": 5.0e-3, "lower": 3.0e-4}   # s, flux term ~ rate term (module docstring)
GEOMETRIES = ("3d", "axisymmetric")
FLUIDS = ("upper", "lower")


@dataclass(frozen=True)
class ManufacturedCoupled:
    """Exact fields and forcings of the coupled problem, numpy callables of (X, t).

    X in scikit-fem layout (dim, ...) (m), t (s) a scalar or an array broadcastable to
    X.shape[1:]. Shapes: ``displacement`` (dim, ...) m; ``grad_displacement`` (dim, dim, ...)
    [i, J] = du_i/dX_J; ``rho0_f`` (...) kg/m^3; ``grad_rho0_f`` (dim, ...) kg/m^4;
    ``pressure`` (...) Pa (p exact, tension positive); ``grad_pressure`` (dim, ...) Pa/m;
    ``flux`` (dim, ...) kg/m^2/s (M^f exact, meridian components (R, Z) when axisymmetric);
    ``body_force`` (dim, ...) N/m^3; ``fluid_forcing`` (...) kg/m^3/s (f_f);
    ``interface_source`` (...) kg/m^2/s (f_Gamma, module docstring; meaningful on s = 0);
    ``level_set`` (...) s(X), cavitated where > 0 (upper bound); ``first_piola``
    (3, 3, ...) Pa, components (r, z, theta) when axisymmetric.

    ``fields``: sympy expressions of X (and t) for rho0_c, rho0_c_ini, rho0_f_sat (as in
    ``_exact_fields``), rho0_f (the exact rho0^f(X, t)), and the numbers kappa_f (Pa),
    D_f (s), k_f (1/s), rho0_f_ini (kg/m^3). ``symbols``: (X symbols, t). ``exprs``: the
    sympy expressions u (list), rho0_f, p, M (the flux, list), div_M (its reference
    divergence) and rho0_c, for problems built on this one (``mms.coupled_species``).
    """

    geometry: str
    fluid: str
    interface: str
    time_dependent: bool
    displacement: Callable
    grad_displacement: Callable
    rho0_f: Callable
    grad_rho0_f: Callable
    pressure: Callable
    grad_pressure: Callable
    flux: Callable
    body_force: Callable
    fluid_forcing: Callable
    interface_source: Callable
    level_set: Callable
    first_piola: Callable
    fields: dict
    symbols: tuple
    mechanics: ManufacturedMechanics
    exprs: dict


def _level_set(geometry: str, interface: str, X) -> sp.Expr:
    """s(X) of ``_exact_fields``, recovered from its rho0_f = 500 J (1 - 0.03 s)."""
    J0 = deformation_gradient(exact_displacement(geometry), X, geometry).det()
    rf = _exact_fields(geometry, True, interface)["rho0_f"]
    s = sp.expand((1 - rf / (RHO_INI * J0)) * sp.Rational(100, 3))
    if s.free_symbols - set(X) or sp.sympify(s).has(sp.Piecewise):   # J must have cancelled
        raise RuntimeError(f"could not recover the level set from _exact_fields: {s}")
    return s


def _divergence(M, X, geometry: str) -> sp.Expr:
    if geometry == "axisymmetric":
        R, Z = X
        return sp.diff(R * M[0], R) / R + sp.diff(M[1], Z)
    return sum(sp.diff(M[i], X[i]) for i in range(3))


def _callable(exprs, args, shape=(), compiled=None, rows=None):
    """Compiled exprs as f(X, t) -> shape + broadcast(X.shape[1:], t.shape); with
    ``compiled`` (a ``_compile`` of several expressions sharing one cse), the ``rows``
    slice of its output."""
    f = compiled or _compile(exprs, args)
    rows = rows or slice(None)

    def call(X, t=0.0):
        out = f(*np.asarray(X, dtype=float), np.asarray(t, dtype=float))[rows]
        return out.reshape(shape + out.shape[1:])
    return call


@functools.lru_cache(maxsize=16)
def manufactured_coupled(geometry: str, fluid: str = "upper", *,
                         kappa_f: float = KAPPA_F_MMS, D_f: float | None = None,
                         k_f: float = 0.0, time_dependent: bool = False,
                         interface: str = "aligned",
                         growth_rate: float = 0.0) -> ManufacturedCoupled:
    """Build (and cache) the coupled manufactured problem.

    Parameters
    ----------
    geometry : ``"3d"`` (X = (x, y, z)) or ``"axisymmetric"`` (X = (R, Z)).
    fluid : ``"upper"`` (P^f and p = h(J^*) with cavitation) or ``"lower"`` (equal
        pressures, p = tr(sigma^c)/3).
    kappa_f : fluid bulk modulus, Pa (enters the upper bound only).
    D_f : isotropic fluid mobility, s (M^f = D_f J GRAD p); None: ``D_F_MMS[fluid]``.
    k_f : sink rate, 1/s (Pi^f = -k_f (rho0^f - rho0_f_ini), rho0_f_ini = 500 kg/m^3).
    time_dependent : g(t) = 1 + t/2, q(t) = 1 + 0.3 sin(2t) if True, else g = q = 1.
    interface : ``"aligned"`` (s = cos(pi z), switch on the mesh-face plane z = 1/2) or
        ``"cut"`` (s = cos(pi z) + 0.3 (x - 1), cuts elements), as in ``_exact_fields``.
    growth_rate : 1/s; rho0^c(X, t) = rho0^c(X) (1 + growth_rate t), so that the collagen
        grows during a transient (the mechanics and the lower bound's p then see the
        growth through ``(isotropicgrowth)``); 0 (default): the static field.

    Returns
    -------
    ManufacturedCoupled
    """
    if geometry not in GEOMETRIES:
        raise ValueError(f"geometry must be one of {GEOMETRIES}, got {geometry!r}")
    if fluid not in FLUIDS:
        raise ValueError(f"fluid must be one of {FLUIDS}, got {fluid!r}")
    X = X3 if geometry == "3d" else XA
    dim = len(X)
    args = list(X) + [T]
    D_f = D_F_MMS[fluid] if D_f is None else D_f
    kap, Df, kf = sp.Float(kappa_f), sp.Float(D_f), sp.Float(k_f)
    rho_ini = sp.Float(RHO_INI)

    g = 1 + T / 2 if time_dependent else sp.Integer(1)
    q = 1 + sp.Rational(3, 10) * sp.sin(2 * T) if time_dependent else sp.Integer(1)
    u = [g * ui for ui in exact_displacement(geometry)]
    F = deformation_gradient(u, X, geometry)
    J = F.det()
    s = _level_set(geometry, interface, X)
    base = _exact_fields(geometry, True, interface)
    rho_sat = base["rho0_f_sat"]
    rho0_f = RHO_INI * J * (1 - sp.Rational(3, 100) * s * q)
    rho0_c = base["rho0_c"] * (1 + sp.Float(growth_rate) * T) if growth_rate else base["rho0_c"]
    fields = {"rho0_c": rho0_c, "rho0_c_ini": base["rho0_c_ini"], "rho0_f": rho0_f,
              "rho0_f_sat": rho_sat}
    axes = _axes_sym(geometry)

    if fluid == "upper":
        p = mflu.fluid_mean_stress(J * rho_sat / rho0_f, kappa_f=kap, cavitation=True)
        if not (isinstance(p, sp.Piecewise) and len(p.args) == 2):
            raise RuntimeError(f"expected the twin's two-branch Piecewise, got {p}")
        (p_comp, _), (p_cav, _) = p.args          # compressive branch first (J^* <= 1)
    else:
        Pc = mcol.collagen_first_piola(F, rho0_c=fields["rho0_c"],
                                       rho0_c_ini=fields["rho0_c_ini"], axes=axes)
        p = mflu.lower_bound_fluid_pressure(push_forward_stress(Pc, F))
        p_comp = p_cav = p

    def flux_of(pe):
        return [Df * J * sp.diff(pe, x) for x in X]

    grad_p = [sp.diff(p, x) for x in X]
    M = flux_of(p)
    Pi = -kf * (rho0_f - rho_ini)
    div_M = _divergence(M, X, geometry)
    forcing = sp.diff(rho0_f, T) + div_M - Pi
    grad_s = sp.Matrix([sp.diff(s, x) for x in X])
    n = grad_s / sp.sqrt(grad_s.dot(grad_s))
    jump = (sp.Matrix(flux_of(p_cav)) - sp.Matrix(flux_of(p_comp))).dot(n)

    mech = manufactured_mechanics(u, X, geometry=geometry,
                                  first_piola=symbolic_law(fluid, kappa_f), fields=fields,
                                  axes=axes, parameters=(T,))

    # p, GRAD p, M and f_f share the (large, lower bound) pressure: one cse, one compile
    fluid_terms = _compile([p] + grad_p + M + [forcing], args)

    def part(k, n, shape=()):
        return _callable(None, args, shape, compiled=fluid_terms, rows=slice(k, k + n))

    def with_t(f):
        return lambda Xv, t=0.0: f(Xv, np.asarray(t, dtype=float))

    all_fields = dict(fields, kappa_f=kap, D_f=Df, k_f=kf, rho0_f_ini=rho_ini)
    return ManufacturedCoupled(
        geometry=geometry, fluid=fluid, interface=interface, time_dependent=time_dependent,
        displacement=with_t(mech.displacement),
        grad_displacement=with_t(mech.grad_displacement),
        rho0_f=_callable([rho0_f], args),
        grad_rho0_f=_callable([sp.diff(rho0_f, x) for x in X], args, (dim,)),
        pressure=part(0, 1),
        grad_pressure=part(1, dim, (dim,)),
        flux=part(1 + dim, dim, (dim,)),
        body_force=with_t(mech.body_force),
        fluid_forcing=part(1 + 2 * dim, 1),
        interface_source=_callable([jump], args),
        level_set=_callable([s], args),
        first_piola=with_t(mech.first_piola),
        fields=all_fields, symbols=(tuple(X), T), mechanics=mech,
        exprs={"u": u, "rho0_f": rho0_f, "p": p, "M": M, "div_M": div_M, "rho0_c": rho0_c,
               "forcing": forcing, "jump": jump})
