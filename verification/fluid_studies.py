"""Convergence studies of the fluid and collagen mass balances (registered for the CLI).

Manufactured solutions come from :mod:`mms.fluid_transport` (forcing derived with sympy
from the twins of the laws). Nondimensional MMS parameters (D^f = 1, kappa^f = 1,
rho0_ini = 1, k^f = 0.5) keep every term of the same size, so none is hidden in the
error; the fields stay compressive (rho > rho0_ini, h < 0) so the cavitation kink is
never crossed (except in the ``fluid-*-cavitating`` studies), and the effective
diffusivity varies by a factor ~2 (nonlinear).

Spatial studies are steady (no time error); temporal studies use a field quadratic in
space on P2 (in the discrete space: no spatial error beyond quadrature).

Finest-level caps are a-priori bounds computed from the exact solution, never from a
measured error: space, 10 x the error of the nodal interpolant of the exact field on the
finest mesh (:func:`verification.convergence.interpolant_caps`); time,
10 t_end dt^p max_t ||d^(p+1) u / dt^(p+1)|| (:func:`verification.convergence.
truncation_caps`), in the study's own norms.

Study names: ``fluid-1d-p1-space``, ``fluid-1d-p2-space``, ``fluid-axi-p1-space``,
``fluid-axi-p2-space``, ``fluid-3d-p1-space``, ``fluid-1d-time-be``,
``fluid-1d-time-bdf2``, ``fluid-1d-time-cn``, ``fluid-axi-time-bdf2``, ``fluid-3d-time-bdf2``,
``fluid-ref-1d-p1-space``, ``fluid-ref-axi-p1-space``, ``fluid-ref-axi-p2-space``,
``collagen-time-be``, ``collagen-time-bdf2``, ``collagen-time-cn``, and across the
cavitation switch (stress evaluated at the dofs, see the section "crossing the cavitation
switch") ``fluid-1d-p1-cavitating``, ``fluid-1d-p2-cavitating``, ``fluid-axi-p1-cavitating``.
"""

from __future__ import annotations

import time
from dataclasses import dataclass

import numpy as np
import sympy as sp

from mms.fluid_transport import fluid_manufactured
from reference.fem.spaces import (
    box_mesh,
    interval_mesh,
    mesh_size,
    rectangle_mesh,
    scalar_basis,
    scalar_errors,
)
from reference.transport.fluid import (
    current_configuration_problem,
    first_order_sink,
    fluid_stress_law,
    march,
    reference_configuration_problem,
    steady_state,
)
from verification.convergence import (
    Level,
    StudyResult,
    interpolant_caps,
    register_study,
    study_provenance,
    study_units,
    truncation_caps,
)

MMS_PARAMS = {"D_f": 1.0, "kappa_f": 1.0, "rho0_f_ini": 1.0, "k_f": 0.5}

t_sym = sp.Symbol("t", real=True)
x_, y_, z_ = sp.symbols("x y z", real=True)
r_ = sp.Symbol("r", nonnegative=True)


@dataclass(frozen=True)
class Case:
    """A manufactured case: geometry, coordinates, F(X), exact field, boundary split."""

    name: str
    geometry: str
    coords: tuple
    F: sp.Matrix
    u: object
    div_v: object
    dirichlet: object      # predicate on doflocs (dim, n) -> bool mask
    neumann: object        # predicate on facet midpoints -> bool mask
    mesh: object           # n -> mesh


def case_1d(steady: bool = True) -> Case:
    x = x_
    F = sp.Matrix([[1 + sp.Rational(3, 10) * sp.sin(2 * x), sp.Rational(1, 10) * x, 0],
                   [0, 1 - sp.Rational(1, 5) * x, 0],
                   [0, 0, 1 + sp.Rational(1, 10) * x]])
    if steady:
        u = sp.Rational(13, 10) + sp.Rational(1, 5) * sp.cos(2 * x + sp.Rational(1, 2))
    else:   # quadratic in x: P2 has no spatial error
        u = (sp.Rational(13, 10) + sp.Rational(1, 5) * x - sp.Rational(3, 20) * x**2) * (
            1 + sp.Rational(1, 5) * sp.sin(3 * t_sym / 2))
    return Case("1d", "1d", (x,), F, u, sp.Rational(3, 10) * sp.sin(x),
                lambda p: np.isclose(p[0], 0.0), lambda p: np.isclose(p[0], 1.0),
                lambda n: interval_mesh(n))


def case_1d_reference() -> Case:
    """The 1D case posed on the reference configuration: the unknown is rho0^f = J rho^f
    with rho^f the current field of :func:`case_1d` (so rho^f > rho0_ini still)."""
    c = case_1d()
    return Case("1d-reference", "1d", c.coords, c.F, c.F.det() * c.u, 0, c.dirichlet,
                c.neumann, c.mesh)


def case_axi(steady: bool = True) -> Case:
    r, z = r_, z_
    F = sp.Matrix([[1 + sp.Rational(1, 5) * z, sp.Rational(1, 10) * r, 0],
                   [sp.Rational(1, 20) * r, 1 + sp.Rational(1, 10) * r**2, 0],
                   [0, 0, 1 + sp.Rational(1, 5) * z]])
    if steady:
        u = sp.Rational(13, 10) + sp.Rational(1, 5) * sp.cos(r**2 + z)
    else:   # in Q2: no spatial error
        u = (sp.Rational(13, 10) + r**2 / 10 - z / 10 + z**2 / 20) * (
            1 + sp.Rational(1, 5) * sp.sin(3 * t_sym / 2))
    return Case("axi", "axisymmetric", (r, z), F, u, sp.Rational(1, 5) * z * sp.cos(r),
                lambda p: np.isclose(p[0], 1.0) | np.isclose(p[1], 1.0),
                lambda p: np.isclose(p[1], 0.0), lambda n: rectangle_mesh(n, n))


def case_axi_reference() -> Case:
    """The axisymmetric case posed on the reference configuration (mesh = Omega_0, (R, Z)):
    the unknown is rho0^f = J rho^f with rho^f the current field of :func:`case_axi` as a
    function of X (J = det F including F_theta theta); Dirichlet on R = 1 and Z = 1, the
    flux M.N on Z = 0, the axis natural."""
    c = case_axi()
    return Case("axi-reference", "axisymmetric", c.coords, c.F, c.F.det() * c.u, 0,
                c.dirichlet, c.neumann, c.mesh)


def case_3d(steady: bool = True) -> Case:
    x, y, z = x_, y_, z_
    F = sp.Matrix([[1 + sp.Rational(1, 5) * y, sp.Rational(1, 10) * z, 0],
                   [0, 1 + sp.Rational(1, 10) * x, sp.Rational(1, 20) * x],
                   [sp.Rational(1, 10) * y, 0, 1 + sp.Rational(1, 5) * z]])
    if steady:
        u = sp.Rational(13, 10) + sp.Rational(1, 5) * sp.cos(x + y / 2 + 3 * z / 10)
    else:   # in Q2 (degree <= 2 per coordinate): no spatial error
        u = (sp.Rational(13, 10) + x / 10 - y**2 / 20 + x * z / 10 + z**2 / 20) * (
            1 + sp.Rational(1, 5) * sp.sin(3 * t_sym / 2))
    return Case("3d", "3d", (x, y, z), F, u, sp.Rational(1, 10) * sp.sin(y),
                lambda p: np.isclose(p[0], 0.0), lambda p: ~np.isclose(p[0], 0.0),
                lambda n: box_mesh(n))


# The cavitation switch inside the domain (studies fluid-*-cavitating, see the section
# "crossing the cavitation switch" below for the analysis): rho^f - rho0_ini changes sign
# on the surface s = 0, s = x - 0.43 (1D) or (r^2 + z)/2 - 0.43 (axisymmetric; r^2 keeps
# the field axis-regular, d rho/dr = 0 on r = 0, where the first attempt's (r + z)/2 made
# the forcing singular like 1/r), which cuts elements of every mesh used. Where
# rho^f < rho0_ini the fluid is cavitated (``(cavitation)``): h = 0, no flux, and the
# balance is the algebraic rho div v - pi^f = f.
CAVITATION_SURFACE = sp.Rational(43, 100)

CAVITATION_JUMP = sp.Rational(1, 20)
"""rho^f drops by 0.05 rho0_ini across the switch onto the cavitated side. A weak solution
needs only h(rho) in H^1 and a continuous flux (both zero at s = 0 with the cube); rho
itself may jump there (no flux acts on the cavitated side). Without the jump the
multiplier of the free-boundary problem, c (rho0_ini - rho) on the cavitated side,
vanishes like |s|^3 at the free boundary (a degenerate free boundary), and a perturbation
of size e of the data moves the discrete free boundary by up to ~(e / multiplier)^(1/2)
into the cavitated side: measured, the 1D P1 n = 16 discrete solution active down to
x = 0.06 (rho error 0.1) when the forcing too is taken at the nodes, and with the
forcing at the quadrature points the coarsest levels' errors at :data:`CAVITATED_POINTS`
off their asymptote (fitted orders 2.8 (P2), 3.8 (axisymmetric) against 2). With the jump
the multiplier is at least c 0.05 > 0."""


def cavitation_level_set(geometry: str, coords: tuple):
    """s of the cavitating cases (sympy): x - 0.43 (1D), (r^2 + z)/2 - 0.43 (axisymmetric);
    the compressed branch on s >= 0, the cavitated on s < 0 (:func:`_switch_distance` is
    its numerical twin)."""
    if geometry == "1d":
        return coords[0] - CAVITATION_SURFACE
    r, z = coords
    return (r**2 + z) / 2 - CAVITATION_SURFACE


def case_cavitating(geometry: str, *, jump=CAVITATION_JUMP) -> Case:
    """:func:`case_1d` / :func:`case_axi` with the field crossing the cavitation switch:
    rho^f - rho0_ini = 2 s^3 on the compressed side s >= 0 and 2 s^3 - ``jump`` on the
    cavitated side (see :data:`CAVITATION_JUMP`; ``jump=0``: a continuous field, in 1D the
    first attempt's, whose free boundary is degenerate)."""
    base = {"1d": case_1d, "axisymmetric": case_axi}[geometry]()
    s = cavitation_level_set(geometry, base.coords)
    u = sp.Piecewise((1 + 2 * s**3, s >= 0), (1 - sp.sympify(jump) + 2 * s**3, True))
    return Case(base.name + "-cavitating", base.geometry, base.coords, base.F, u, base.div_v,
                base.dirichlet, base.neumann, base.mesh)


def cavitating_manufactured(case: Case, params: dict = MMS_PARAMS, **kw):
    """The manufactured solution of a :func:`case_cavitating` case: the two branches of
    its piecewise field built separately by :func:`mms.fluid_transport.fluid_manufactured`
    (each with the cavitation switch in the law, on its own side of it: rho >= rho0_ini
    on s >= 0, < rho0_ini on s < 0) and joined at s = 0 (nested sympy Piecewise
    conditions do not lambdify). The switch is the explicit level set
    :func:`cavitation_level_set`, no root found numerically: ``exprs`` keeps both branches'
    expressions (``compressed``, ``cavitated``) and ``verification.mms_export`` joins them
    as sympy ``Piecewise((compressed, s >= 0), (cavitated, True))``."""
    from mms.fluid_transport import ManufacturedFluid

    mk = lambda u: fluid_manufactured(u, case.F, case.coords, t_sym, geometry=case.geometry,
                                      div_v=case.div_v, **params, **kw)
    if not isinstance(case.u, sp.Piecewise):       # jump 0: one smooth field
        return mk(case.u)
    (ua, _), (uc, _) = case.u.args
    ma, mc = mk(ua), mk(uc)

    def join(fa, fc, vector=False):
        def f(x, *a):
            on = _switch_distance(case.geometry, x) >= 0
            return np.where(on, fa(x, *a), fc(x, *a))
        return f

    forcing = join(ma.forcing, mc.forcing)
    return ManufacturedFluid(
        u=join(ma.u, mc.u), grad_u=join(ma.grad_u, mc.grad_u),
        forcing=forcing, flux=join(ma.flux, mc.flux),
        normal_flux=lambda x, nrm, tt: np.where(_switch_distance(case.geometry, x) >= 0,
                                                ma.normal_flux(x, nrm, tt),
                                                mc.normal_flux(x, nrm, tt)),
        F=ma.F, J=ma.J, div_v=ma.div_v,
        exprs={"u": case.u, "compressed": ma.exprs, "cavitated": mc.exprs})


FLUID_UNITS = {"": "kg/m^3"}          # the unknown rho^f (or rho0^f), kg/m^3
MESHES = {"1d": "interval_mesh(n), x in [0, 1] m",
          "axisymmetric": "rectangle_mesh(n, n), (r, z) in [0, 1]^2 m (measure r dr dz)",
          "3d": "box_mesh(n), [0, 1]^3 m"}
NEWTON = {"nonlinear": "Newton, consistent Jacobian, line search (reference.fem.newton)",
          "linear_solver": "SuperLU, MMD ordering on A^T + A (scipy spsolve)",
          "rtol": 1e-12, "atol": "rtol x || |J| |u| || over the free rows (scale-aware)",
          "max_iter": 30}
"""The fluid solves' Newton settings (``steady_state`` / ``march``: rtol 1e-12, the
absolute tolerance rtol times the residual's scale), for the records."""


def case_parameters(case: Case, params: dict = MMS_PARAMS, **build_kw) -> dict:
    """A manufactured case's data for the records (sympy as text; SI units)."""
    return {"case": case.name, **params, "F": str(case.F), "rho_f": str(case.u),
            "div_v": str(case.div_v),
            "configuration": build_kw.get("configuration", "current"),
            "reading": build_kw.get("reading", "energy"),
            "solver_reading": build_kw.get("solver_reading"),
            "stress": build_kw.get("stress", "quadrature"),
            "reaction": build_kw.get("reaction", "consistent"),
            "units": "SI: rho kg/m^3, D_f s, kappa_f Pa, k_f 1/s"}


def build(case: Case, n: int, order: int, *, configuration: str = "current",
          mms_mobility=None, solver_mobility=None, reading: str = "energy",
          solver_reading: str | None = None, params: dict = MMS_PARAMS, ms=None,
          stress: str = "quadrature", reaction: str = "consistent",
          solver_cavitation: bool = True, lumped: bool = False):
    """The manufactured solution, the mesh basis and the discrete problem of ``case``
    (``ms``: a manufactured solution already built for this case, to skip sympy).

    ``stress``, ``reaction``, ``lumped``: the solver's discretisation options
    (``reference.transport.fluid.STRESS_EVALUATIONS`` / ``REACTION_QUADRATURES``, the
    lumped time mass);
    ``solver_cavitation=False`` (a negative control) drops the cavitation switch from the
    solver's law only (the manufactured solution keeps it)."""
    kw = {} if mms_mobility is None else {"mobility": mms_mobility}
    if ms is None:
        ms = fluid_manufactured(case.u, case.F, case.coords, t_sym, geometry=case.geometry,
                                configuration=configuration, div_v=case.div_v,
                                reading=reading, **params, **kw)
    mesh = case.mesh(n)
    basis = scalar_basis(mesh, order)
    law = fluid_stress_law(rho0_f_ini=params["rho0_f_ini"], kappa_f=params["kappa_f"],
                           reading=solver_reading or reading, cavitation=solver_cavitation)
    ddofs = np.flatnonzero(case.dirichlet(basis.doflocs))
    # boundary facets that are Neumann: facet midpoints
    bf = mesh.boundary_facets()
    mid = mesh.p[:, mesh.facets[:, bf]].mean(axis=1)
    nf = bf[case.neumann(mid) & ~case.dirichlet(mid)]
    if case.geometry == "axisymmetric":
        nf = nf[~np.isclose(mid[0][np.isin(bf, nf)], 0.0)]   # the axis carries no flux
    common = {"F": ms.F, "D_f": params["D_f"], "law": law, "forcing": ms.forcing,
                  "dirichlet_dofs": ddofs, "dirichlet_value": ms.u,
                  "neumann": [(nf, ms.normal_flux)] if nf.size else None,
                  "mobility": solver_mobility, "stress": stress, "reaction": reaction,
                  "lumped": lumped}
    if configuration == "current":
        src = first_order_sink(J=ms.J, rho0_f_ini=params["rho0_f_ini"], k_f=params["k_f"])
        prob = current_configuration_problem(basis, case.geometry, div_v=ms.div_v,
                                             source=src, **common)
    else:
        src = first_order_sink(J=None, rho0_f_ini=params["rho0_f_ini"], k_f=params["k_f"],
                               configuration="reference")
        prob = reference_configuration_problem(basis, case.geometry, source=src, **common)
    return ms, basis, prob


def space_study(case: Case, order: int, ns, *, study: str, expected=None, caps=None,
                **build_kw) -> StudyResult:
    """Steady manufactured problem on refined meshes; L2 and H1 errors.

    ``caps`` None: the a-priori caps, 10 x the error of the nodal interpolant of the
    exact field on the finest mesh in the same norms (Cea-type quasi-optimality)."""
    levels, newton_info = [], []
    ms, interp = None, None
    for n in sorted(ns):
        t0 = time.perf_counter()
        ms, basis, prob = build(case, n, order, ms=ms, **build_kw)
        guess = ms.u(basis.doflocs, 0.0).mean() * np.ones(basis.N)
        res = steady_state(prob, guess, t=0.0)
        err = scalar_errors(basis, res.x, lambda x, m=ms: m.u(x, 0.0),
                            lambda x, m=ms: m.grad_u(x, 0.0), case.geometry)
        # nodal interpolant of the exact field (the last, finest level's is kept)
        interp = scalar_errors(basis, ms.u(basis.doflocs, 0.0), lambda x, m=ms: m.u(x, 0.0),
                               lambda x, m=ms: m.grad_u(x, 0.0), case.geometry)
        levels.append(Level(mesh_size(basis.mesh), None, basis.N, err,
                            time.perf_counter() - t0))
        newton_info.append(res.residual_norms)
    expected = expected or {"L2": order + 1.0, "H1": float(order)}
    # tolerance 0.25: the fit over the finest three levels of smooth solutions; pre-
    # asymptotic drift measured below 0.1 on these cases
    tol = {k: 0.25 for k in expected}
    if caps is None:
        # a-priori cap: a quasi-optimal Galerkin error exceeds the nodal interpolant's
        # error in the same norm by at most an O(1) factor, taken as 10
        caps = interpolant_caps({k: interp[k] for k in expected})
    return StudyResult(study, "massbalcurr" if build_kw.get("configuration", "current")
                       == "current" else "massbalance1", levels, expected, tol,
                       caps, "h",
                       notes=f"{case.name} P{order}, steady MMS; Newton residual norms of the "
                             f"finest level: {[f'{r:.2e}' for r in newton_info[-1]]}",
                       provenance=study_provenance(
                           parameters=case_parameters(case, **build_kw),
                           discretisation={"geometry": case.geometry, "order": order,
                                           "element": f"P{order} Lagrange",
                                           "levels": sorted(ns),
                                           "levels_are": "elements per direction",
                                           "mesh": MESHES[case.geometry], "time": "steady",
                                           "newton_guess": guess},
                           solver=NEWTON),
                       units=study_units(case.geometry, FLUID_UNITS, levels[0].errors))


# --------------------------------------------------------------------------- crossing the
# cavitation switch
#
# Why the default discretisation cannot be verified across the switch (measured on the
# first attempt's field, rho - rho0_ini = 2 s^3 throughout, s = x - 0.43, 1D, with the
# quadrature-point stress of every other study): the flux K h'(rho_q) grad rho_q is
# evaluated at quadrature points, and h' jumps from -kappa rho0_ini / rho^2 to 0 at
# rho0_ini, so the discrete residual JUMPS (by w_q a K h' grad rho_q . grad phi_i) whenever
# a quadrature point's rho crosses rho0_ini. The steady discrete problem is then a
# discontinuous system: holding the cavitation pattern of the quadrature points fixed (a
# smooth problem), solving it and keeping the patterns its own solution reproduces, P1 has
# 2, 3, 0, 3 roots with a cavitated interval [0, x*) at n = 8, 16, 32, 64 (x* from 0.35 to
# 0.49, exact 0.43); at n = 32 Newton converges (|R| = 3e-14, cond J = 3e4, every
# eigenvalue of (J, M) with Re >= 0.51: a stable equilibrium of the semi-discrete flow
# too) to a root with a dip to rho = 0.56 at x = 0.4375 (L2 error 6.5e-2, H1 3.6); P2 has
# none at n = 8, 16, 32 (none either among the 2^15 patterns of the band |rho - 1| < 3e-3
# at n = 16), hence Newton's no-convergence there. The continuous problem is well posed
# (c rho - div(K grad Phi(rho)) = g, Phi = -h nondecreasing, c = k^f + div v > 0: unique,
# Brezis & Strauss 1973): the ill-posedness is the discretisation's.
#
# The studies therefore use the solver's options stress="nodal" (K grad I_h h(u): the law
# at the dofs, the gradient of its interpolant; the paper's m = k grad h) and
# reaction="lumped" (src - u div v by nodal quadrature; the manufactured forcing stays at
# the quadrature points), with which the steady system is
#     F(u) = A Phi(u) + D u - b = 0,   A = stiffness (SPD on the free dofs), D = diag(m c) > 0,
# continuous and piecewise smooth in u. It has exactly one solution: F(u1) - F(u2) =
# (A S + D)(u1 - u2) with S = diag(secant slopes of Phi) >= 0, and A S + D = (A E + I) D,
# E = S D^-1 >= 0 diagonal, A E has the eigenvalues of E^1/2 A E^1/2 >= 0, so A S + D is
# nonsingular; existence from continuity and |F(u)| >= min D |u| - |A| kappa (Phi bounded
# by kappa). For P1 in 1D A is also an M-matrix with zero column sums, and then (the
# discrete L1 contraction, as Brezis-Strauss's) sum_j m_j c_j |u_j - rho(x_j)| <=
# ||F(I_h rho)||_1, the residual of the exact field's interpolant.
#
# The field (:func:`case_cavitating`): rho - rho0_ini = 2 s^3 on the compressed side (h is
# C^2, the flux C^1 and zero on the switch, as a weak solution needs) and 2 s^3 - 0.05 on
# the cavitated side (:data:`CAVITATION_JUMP`: a nondegenerate multiplier, see there).
# What converges at which order:
# - the stress h (the unknown of the monotone-graph problem -div K grad psi + c beta(psi)
#   = g, beta = Phi^-1 on psi > 0 and (0, rho0_ini] at psi = 0, an obstacle-type
#   variational inequality): H1 order p (Falk 1974, P1 obstacle problem; P2 too as the
#   stress is C^2 with a bounded third derivative, so the best approximation is O(h^2))
#   and L2 order p + 1 (P1: the maximum-norm O(h^2 |log h|) of maximum-principle P1
#   discretisations of such problems, Nitsche 1977, Baiocchi 1977; P2: the best-
#   approximation order, no duality argument exists for variational inequalities).
#   Measured 2.00 / 1.00 at every level n = 8 to 512 (1D P1), 2.00 / 1.00 (axisymmetric
#   Q1, n = 8 to 64), 3.0 / 2.0 (1D P2; the L2 pairs scatter 2.4 to 3.4 below 1e-7);
# - rho in the cavitated region, away from the switch and the boundary: the rows there
#   are the algebraic balance alone, so O(h^2) (:data:`CAVITATED_POINTS`);
# - rho near the free boundary is the multiplier of the variational inequality: a node
#   next to the discrete free boundary has u_j = (b_j - (A Phi(u))_j) / (m_j c_j), the
#   neighbour's stress error amplified by K / (c h^2) (measured on the first attempt's
#   field: an O(h) error on that layer of nodes, rho L2 ~3/2, H1 ~1/2 on average, erratic
#   per level; with the jump, rho's global L2 / H1 are those of interpolating a jump,
#   ~1/2 / ~-1/2). Reported, not asserted.
# Newton from the constant mean fails on the finer levels (1D P1 n >= 128, P2 n = 128,
# axisymmetric n = 32: cycling between the two branches at the nodes next to the free
# boundary, whose rows amplify a step by K / (c h^2)); from the interpolant it converges
# on every level tried; :func:`steady_by_continuation` from the interpolant is used.
def steady_by_continuation(prob, u0: np.ndarray, *, dt0: float = 1e-3, growth: float = 2.0,
                           max_steps: int = 200, rtol: float = 1e-12):
    """The steady state of ``prob`` by pseudo-transient continuation: backward-Euler steps
    of M du/dt = G(u) from ``u0`` (dt0, then dt x ``growth`` after each converged step, a
    failed step retried with dt / 4), stopped once the steady residual is below the steady
    solve's own tolerance (rtol x residual scale), then :func:`steady_state` from there
    (the returned result, its residual norms those of that last solve). The route does
    not select the root when the steady system has one (see above); it only makes Newton
    converge. Raises NewtonError after ``max_steps`` steps."""
    from reference.fem.newton import NewtonError

    u, dt = np.array(u0, dtype=float), dt0
    d = prob.dirichlet_dofs
    if d.size:
        u[d] = prob.dirichlet(0.0)
    steady = prob.step(u, dt=np.inf, t_new=0.0, scheme="steady")
    for _ in range(max_steps):
        if np.linalg.norm(steady.residual(u)) <= rtol * steady.scale(u):
            break
        try:
            u = prob.step(u, dt=dt, t_new=0.0, scheme="be").solve(u, rtol=rtol).x
            dt *= growth
        except NewtonError:
            dt /= 4.0
    else:
        raise NewtonError(f"continuation: steady residual not reached in {max_steps} steps",
                          [float(np.linalg.norm(steady.residual(u)))])
    return steady_state(prob, u, t=0.0, rtol=rtol)


CAVITATING_NORMS = ("h_L2", "h_H1", "rho_cav_max")
"""The asserted norms of the cavitating studies: the fluid stress h (Pa) in L2 and H1 over
the domain, and rho^f's largest nodal error at :data:`CAVITATED_POINTS`, where the balance
is the algebraic c rho = g."""

CAVITATED_POINTS = {"1d": ((0.125,), (0.25,)), "axisymmetric": ((0.25, 0.25),)}
"""Fixed points deep in the cavitated region (s = -0.305, -0.18; s = -0.27), nodes of every
mesh used (n a multiple of 8 in 1D, 4 axisymmetric), off the axis and the Neumann face.
Their neighbours are cavitated on every mesh (s < -0.05 for the farthest, rho <= 0.95), so
their rows are m_j c_j u_j = int g phi_j a dx alone, g = f + k^f rho0_ini / J the
algebraic balance's data: u_j is the phi_j a-weighted mean of g over c_j, O(h^2) from
rho(x_j) for P1 and P2 alike (the second moment of phi_j; the first vanishes off the
boundary, and for the axis-regular axisymmetric field g_r = O(r))."""


def _switch_distance(geometry: str, x: np.ndarray) -> np.ndarray:
    """s(x) of :func:`case_cavitating` (points (dim, ...))."""
    c = float(CAVITATION_SURFACE)
    return x[0] - c if geometry == "1d" else (x[0] ** 2 + x[1]) / 2 - c


def cavitated_point_dofs(geometry: str, basis) -> np.ndarray:
    """The dofs at :data:`CAVITATED_POINTS` (ValueError if one is not a node)."""
    out = []
    for p in CAVITATED_POINTS[geometry]:
        hit = np.flatnonzero(np.all(np.isclose(basis.doflocs, np.array(p)[:, None],
                                               atol=1e-12), axis=0))
        if hit.size != 1:
            raise ValueError(f"{p} is not a node of this mesh")
        out.append(int(hit[0]))
    return np.array(out)


def cavitating_study(case: Case, order: int, ns, *, study: str, caps=None,
                     **build_kw) -> StudyResult:
    """Steady MMS crossing the cavitation switch (see the section comment above).

    Discretisation: ``stress="nodal"``, ``reaction="lumped"`` (and the lumped time mass of
    the continuation), unless ``build_kw`` says otherwise (the negative controls);
    Newton by :func:`steady_by_continuation` from the nodal interpolant of the exact field
    (the steady system has one solution, so the start selects nothing; from the constant
    mean the continuation also converges, measured, at ~10x the cost: 555 Newton
    iterations against 34 on the axisymmetric n = 32 mesh).
    Asserted (:data:`CAVITATING_NORMS`), expected orders and why:
    - h_L2 p + 1, h_H1 p: the stress is the unknown of the monotone-graph problem (the
      section comment; Falk 1974 H1, the maximum-norm estimates for L2);
    - rho_cav_max 2 (every p): the rows at :data:`CAVITATED_POINTS` are the algebraic balance
      alone, u_j the phi_j-weighted mean of g over c_j.
    Reported, not asserted: rho_L2, rho_H1 (those of interpolating the jump, ~1/2, ~-1/2)
    and, in the notes, rho_l1 = sum_j m_j c_j |u_j - rho(x_j)| with its bound
    ||F(I_h rho)||_1 per level (the L1 contraction; a test checks the bound in 1D P1).
    Caps (a priori, from the exact field on the finest mesh): h_L2, h_H1 10 x the nodal
    interpolant's error (the registered convention); rho_cav_max 10 x max over those points
    of |(int g phi_j a) / (m_j c_j) - rho(x_j)|, the error their rows predict.
    Tolerance 0.25 (the default)."""
    kw = {"stress": "nodal", "reaction": "lumped", "lumped": True, **build_kw}
    law = fluid_stress_law(rho0_f_ini=MMS_PARAMS["rho0_f_ini"], kappa_f=MMS_PARAMS["kappa_f"])
    levels, notes, bounds, l1s = [], [], [], []
    ms, interp = cavitating_manufactured(case), None
    for n in sorted(ns):
        t0 = time.perf_counter()
        ms, basis, prob = build(case, n, order, ms=ms, **kw)
        exact = ms.u(basis.doflocs, 0.0)
        res = steady_by_continuation(prob, exact)
        u = res.x
        rho = lambda x, m=ms: m.u(x, 0.0)
        grho = lambda x, m=ms: m.grad_u(x, 0.0)
        hx = lambda x, m=ms: law.h(m.u(x, 0.0))
        ghx = lambda x, m=ms: law.dh(m.u(x, 0.0)) * m.grad_u(x, 0.0)
        err = scalar_errors(basis, u, rho, grho, case.geometry)
        eh = scalar_errors(basis, law.h(u), hx, ghx, case.geometry)
        deep = cavitated_point_dofs(case.geometry, basis)
        predicted = _algebraic_row_values(prob, ms, u)
        free = np.setdiff1d(np.arange(basis.N), prob.dirichlet_dofs)
        mc = -_lumped_reaction_weights(prob, u)
        l1 = float(np.sum(mc[free] * np.abs(u - exact)[free]))
        steady = prob.step(exact, dt=np.inf, t_new=0.0, scheme="steady")
        tau = float(np.sum(np.abs(steady.residual(exact)[free])))
        bounds.append(tau)
        l1s.append(l1)
        interp = {**{f"h_{k}": v for k, v in scalar_errors(basis, law.h(exact), hx, ghx,
                                                          case.geometry).items()},
                  "rho_cav_max": float(np.max(np.abs(predicted - exact)[deep]))}
        levels.append(Level(mesh_size(basis.mesh), None, basis.N,
                            {"h_L2": eh["L2"], "h_H1": eh["H1"],
                             "rho_cav_max": float(np.max(np.abs(u - exact)[deep])),
                             "rho_L2": err["L2"], "rho_H1": err["H1"]},
                            time.perf_counter() - t0))
        notes.append(f"n={n}: rho_l1 {l1:.2e} <= ||F(I_h rho)||_1 {tau:.2e}")
    expected = {"h_L2": order + 1.0, "h_H1": float(order), "rho_cav_max": 2.0}
    tol = {k: 0.25 for k in expected}
    if caps is None:
        caps = interpolant_caps({k: interp[k] for k in expected})
    result = StudyResult(
        study, "massbalcurr", levels, expected, tol, caps, "h",
        notes=f"{case.name} P{order}, steady MMS across the cavitation switch, stress "
              f"{kw['stress']}, reaction {kw['reaction']}; rho_L2, rho_H1 (and rho_l1, "
              f"below) not asserted; " + "; ".join(notes),
        provenance=study_provenance(
            study=study, case=case.name,
            parameters={**MMS_PARAMS, "cavitation_surface": float(CAVITATION_SURFACE),
                        "cavitation_jump": float(sp.simplify(case.u.args[0][0]
                                                             - case.u.args[1][0]))
                        if isinstance(case.u, sp.Piecewise) else 0.0,
                        "solver_cavitation": kw.get("solver_cavitation", True)},
            discretisation={"geometry": case.geometry, "order": order,
                            "element": f"P{order} Lagrange" if case.geometry == "1d"
                            else f"Q{order} Lagrange", "levels": list(sorted(ns)),
                            "levels_are": "elements per direction", "time": "steady",
                            "stress": kw["stress"], "reaction": kw["reaction"]},
            solver={"method": "backward-Euler pseudo-transient continuation (lumped mass, "
                              "dt 1e-3 doubling) from the interpolant, then Newton",
                    "newton_rtol": 1e-12, "linear": "sparse LU"}),
        units=study_units(case.geometry, {"h": "Pa", "rho_cav": "kg/m^3", "rho": "kg/m^3"},
                          levels[0].errors))
    result.l1_errors, result.l1_bounds = l1s, bounds   # the L1-contraction test (not JSON)
    return result


def _algebraic_row_values(prob, ms, u: np.ndarray) -> np.ndarray:
    """(int g phi_j a dx) / (m_j c_j) at every dof: the value a row with no stress in it
    gives, g = f + (src - u dsrc) (the u-independent part of the zeroth-order terms: here
    f + k^f rho0_ini / J). From the data alone (``u`` only fixes the linearisation point
    of a nonlinear source; this source is affine)."""
    from skfem import LinearForm

    xq = prob.x
    uq = np.asarray(prob.basis.interpolate(u))
    f = ms.forcing(xq, 0.0)
    if prob.source is not None:
        src, dsrc = prob.source(uq, xq, 0.0)
        f = f + src - uq * dsrc

    @LinearForm
    def load(v, w):
        return w["g"] * v * w["a"]

    b = load.assemble(prob.basis, g=f, a=prob.weight)
    return b / -_lumped_reaction_weights(prob, u)


def _lumped_reaction_weights(prob, u: np.ndarray) -> np.ndarray:
    """-(m_j c_j): the u-derivative of the nodal zeroth-order terms m_j (src - u div v)
    (whatever the problem's own ``reaction``: the weights of the l1 norm)."""
    xn = prob.basis.doflocs
    m = np.asarray(prob.mass_matrix().sum(axis=1)).ravel()
    dv = np.zeros(u.shape) if prob.div_v is None else np.broadcast_to(
        np.asarray(prob.div_v(xn, 0.0), dtype=float), u.shape)
    dsrc = np.zeros(u.shape) if prob.source is None else prob.source(u, xn, 0.0)[1]
    return m * (dsrc - dv)


def time_study(scheme: str, dts, *, study: str, n: int = 8, t_end: float = 1.0,
               caps=None, lag_forcing: bool = False, geometry: str = "1d",
               **build_kw) -> StudyResult:
    """Quadratic-in-space field on P2: the error at t_end is the time error.

    ``lag_forcing`` (a negative control) evaluates the manufactured forcing one step
    late, an O(dt) consistency error. ``caps`` None: the a-priori caps
    10 t_end dt_min^p max_t ||d^(p+1) rho / dt^(p+1)|| in L2 and H1 (the global
    truncation-error bound of a stable scheme of order p, up to its O(1) constant)."""
    case = {"1d": case_1d, "axisymmetric": case_axi, "3d": case_3d}[geometry](steady=False)
    levels = []
    ms = None
    for dt in dts:
        t0 = time.perf_counter()
        ms, basis, prob = build(case, n, 2, ms=ms, **build_kw)
        if lag_forcing:
            prob.forcing = lambda x, tt, f=ms.forcing, dt=dt: f(x, tt - dt)
        u0 = ms.u(basis.doflocs, 0.0)
        times = np.linspace(0.0, t_end, round(t_end / dt) + 1)
        run = march(prob, u0, times, scheme=scheme)
        err = scalar_errors(basis, run.states[-1], lambda x, m=ms: m.u(x, t_end),
                            lambda x, m=ms: m.grad_u(x, t_end), case.geometry)
        levels.append(Level(1.0 / n, dt, basis.N, err, time.perf_counter() - t0))
    p = 1.0 if scheme == "be" else 2.0
    equation = "massbalcurr"
    if caps is None:
        caps = _time_caps(case, basis, order=round(p), t_end=t_end, dt=min(dts))
    # tolerance 0.15 on the time order: smooth in time, fit over the finest three dts
    return StudyResult(study, equation, levels, {"L2": p, "H1": p},
                       {"L2": 0.15, "H1": 0.15}, caps, "dt",
                       notes=f"{geometry} P2 n={n}, field quadratic in space, scheme {scheme}",
                       provenance=study_provenance(
                           parameters=case_parameters(case, **build_kw),
                           discretisation={"geometry": geometry, "order": 2,
                                           "element": "P2 Lagrange", "n_elements": n,
                                           "mesh": MESHES[geometry], "scheme": scheme,
                                           "dt": list(dts), "t_end": t_end,
                                           "steps": [round(t_end / dt) for dt in dts]},
                           solver=NEWTON),
                       units=study_units(geometry, FLUID_UNITS, levels[0].errors,
                                         refine="dt"))


def _time_caps(case: Case, basis, *, order: int, t_end: float, dt: float) -> dict:
    """A-priori caps of a time study (:func:`verification.convergence.truncation_caps`):
    10 t_end dt^p max_t ||d^(p+1) rho / dt^(p+1)||, L2 and H1 on ``basis``'s mesh with
    the geometry's measure (the norms of the study's errors), sampled at 41 times."""
    d = sp.diff(case.u, t_sym, order + 1)
    args = (*case.coords, t_sym)
    fd = sp.lambdify(args, d, modules="numpy")
    fg = [sp.lambdify(args, sp.diff(d, c), modules="numpy") for c in case.coords]
    zero = np.zeros(basis.N)

    def norms(t: float) -> dict:
        # ||0 - f|| = ||f||: the same quadrature and measure as the study's errors
        return scalar_errors(
            basis, zero, lambda x: np.broadcast_to(fd(*x, t), x.shape[1:]),
            lambda x: np.stack([np.broadcast_to(g(*x, t), x.shape[1:]) for g in fg]),
            case.geometry)

    return truncation_caps(norms, t_end=t_end, dt=dt, order=order)


# --------------------------------------------------------------------------- registry
# caps: every registered study leaves ``caps`` None, so they are the a-priori bounds of
# space_study / time_study / collagen_time_study, computed from the exact solution


@register_study("fluid-1d-p1-cavitating", "massbalcurr",
                "steady MMS crossing the cavitation switch (x = 0.43), 1D P1, nodal stress")
def fluid_1d_p1_cavitating(quick: bool = True) -> StudyResult:
    ns = (8, 16, 32, 64) if quick else (8, 16, 32, 64, 128, 256, 512)
    return cavitating_study(case_cavitating("1d"), 1, ns, study="fluid-1d-p1-cavitating")


@register_study("fluid-1d-p2-cavitating", "massbalcurr",
                "steady MMS crossing the cavitation switch (x = 0.43), 1D P2, nodal stress")
def fluid_1d_p2_cavitating(quick: bool = True) -> StudyResult:
    ns = (4, 8, 16, 32) if quick else (4, 8, 16, 32, 64, 128, 256)
    return cavitating_study(case_cavitating("1d"), 2, ns, study="fluid-1d-p2-cavitating")


@register_study("fluid-axi-p1-cavitating", "massbalcurr",
                "steady MMS crossing the cavitation switch ((r^2 + z)/2 = 0.43), axisymmetric "
                "Q1, nodal stress")
def fluid_axi_p1_cavitating(quick: bool = True) -> StudyResult:
    ns = (8, 16, 32) if quick else (8, 16, 32, 64)
    return cavitating_study(case_cavitating("axisymmetric"), 1, ns,
                            study="fluid-axi-p1-cavitating")


@register_study("fluid-1d-p1-space", "massbalcurr", "steady MMS, 1D P1, L2 2 / H1 1")
def fluid_1d_p1_space(quick: bool = True) -> StudyResult:
    ns = (8, 16, 32, 64) if quick else (8, 16, 32, 64, 128, 256)
    return space_study(case_1d(), 1, ns, study="fluid-1d-p1-space")


@register_study("fluid-1d-p2-space", "massbalcurr", "steady MMS, 1D P2, L2 3 / H1 2")
def fluid_1d_p2_space(quick: bool = True) -> StudyResult:
    ns = (4, 8, 16, 32) if quick else (4, 8, 16, 32, 64, 128)
    return space_study(case_1d(), 2, ns, study="fluid-1d-p2-space")


@register_study("fluid-axi-p1-space", "massbalcurr", "steady MMS, axisymmetric Q1")
def fluid_axi_p1_space(quick: bool = True) -> StudyResult:
    ns = (4, 8, 16) if quick else (4, 8, 16, 32, 64)
    return space_study(case_axi(), 1, ns, study="fluid-axi-p1-space")


@register_study("fluid-axi-p2-space", "massbalcurr", "steady MMS, axisymmetric Q2")
def fluid_axi_p2_space(quick: bool = True) -> StudyResult:
    ns = (4, 8, 16) if quick else (4, 8, 16, 32, 64)
    return space_study(case_axi(), 2, ns, study="fluid-axi-p2-space")


@register_study("fluid-3d-p1-space", "massbalcurr", "steady MMS, 3D Q1 (coarse)")
def fluid_3d_p1_space(quick: bool = True) -> StudyResult:
    ns = (2, 4, 8) if quick else (2, 4, 8, 16)
    return space_study(case_3d(), 1, ns, study="fluid-3d-p1-space")


@register_study("fluid-ref-axi-p1-space", "massbalance1",
                "steady MMS, reference configuration, axisymmetric Q1")
def fluid_ref_axi_p1_space(quick: bool = True) -> StudyResult:
    ns = (4, 8, 16) if quick else (4, 8, 16, 32, 64)
    return space_study(case_axi_reference(), 1, ns, study="fluid-ref-axi-p1-space",
                       configuration="reference")


@register_study("fluid-ref-axi-p2-space", "massbalance1",
                "steady MMS, reference configuration, axisymmetric Q2")
def fluid_ref_axi_p2_space(quick: bool = True) -> StudyResult:
    ns = (4, 8, 16) if quick else (4, 8, 16, 32, 64)
    return space_study(case_axi_reference(), 2, ns, study="fluid-ref-axi-p2-space",
                       configuration="reference")


@register_study("fluid-3d-time-bdf2", "massbalcurr", "temporal MMS, 3D Q2 (coarse, n = 2), BDF2")
def fluid_3d_time_bdf2(quick: bool = True) -> StudyResult:
    dts = (1 / 8, 1 / 16, 1 / 32) if quick else (1 / 8, 1 / 16, 1 / 32, 1 / 64, 1 / 128)
    return time_study("bdf2", dts, study="fluid-3d-time-bdf2", n=2, t_end=0.5,
                      geometry="3d")


@register_study("fluid-ref-1d-p1-space", "massbalance1", "steady MMS, reference config, 1D P1")
def fluid_ref_1d_p1_space(quick: bool = True) -> StudyResult:
    ns = (8, 16, 32, 64) if quick else (8, 16, 32, 64, 128, 256)
    return space_study(case_1d_reference(), 1, ns, study="fluid-ref-1d-p1-space",
                       configuration="reference")


for _scheme, _label in (("be", "backward Euler, order 1"), ("bdf2", "BDF2, order 2"),
                        ("cn", "Crank-Nicolson, order 2")):
    def _make_time(scheme=_scheme, label=_label):
        @register_study(f"fluid-1d-time-{scheme}", "massbalcurr", f"temporal MMS, {label}")
        def run(quick: bool = True) -> StudyResult:
            dts = (1 / 8, 1 / 16, 1 / 32) if quick else (1 / 8, 1 / 16, 1 / 32, 1 / 64, 1 / 128)
            return time_study(scheme, dts, study=f"fluid-1d-time-{scheme}")
        return run
    _make_time()


@register_study("fluid-axi-time-bdf2", "massbalcurr", "temporal MMS, axisymmetric Q2, BDF2")
def fluid_axi_time_bdf2(quick: bool = True) -> StudyResult:
    dts = (1 / 16, 1 / 32, 1 / 64) if quick else (1 / 16, 1 / 32, 1 / 64, 1 / 128, 1 / 256)
    return time_study("bdf2", dts, study="fluid-axi-time-bdf2", n=4, t_end=0.5,
                      geometry="axisymmetric")


# --------------------------------------------------------------------------- configurations
def _column_F(lateral, axial=None):
    """F(X) = diag(lambda_z(Z), lambda_l(Z), lambda_l(Z)) of a 1D column (X[0] = Z), as a
    callable on scikit-fem points returning (..., 3, 3)."""
    def F(X):
        Z = X[0]
        lz = np.ones_like(Z) if axial is None else axial(Z)
        ll = lateral(Z)
        out = np.zeros(Z.shape + (3, 3))
        out[..., 0, 0], out[..., 1, 1], out[..., 2, 2] = lz, ll, ll
        return out
    return F


def configuration_agreement(n: int, *, order: int = 1, consistent: bool = True,
                            params: dict | None = None) -> dict:
    """Steady fluid balance with a sink on a deformed 1D column, posed twice.

    Column Z in [0, 1], axial stretch lambda_z = 1 + Z/5 (z = Z + Z^2/10), lateral
    stretch lambda_l = 1 - Z/10, J = lambda_z lambda_l^2; bath rho^f = 1.2 at both ends;
    sink Pi^f = -k^f (rho0^f - rho0_ini). Current configuration: mesh x_i = phi(X_i),
    Dirichlet rho^f = 1.2. Reference configuration: Dirichlet rho0^f = J rho_bath
    (``consistent``) or rho0^f = rho_bath (the inconsistent ``rho0 = const`` condition).
    Returns the nodal difference max |rho0_ref - J rho_cur| and both solutions.
    """
    p = dict(MMS_PARAMS, k_f=1.0) if params is None else params
    bath = 1.2
    lat = lambda Z: 1.0 - 0.1 * Z
    ax = lambda Z: 1.0 + 0.2 * Z
    FX = _column_F(lat, ax)
    phi = lambda Z: Z + 0.1 * Z**2
    phi_inv = lambda z: (-1.0 + np.sqrt(1.0 + 0.4 * z)) / 0.2
    Fx = lambda x: FX(np.asarray([phi_inv(x[0])]))
    law = fluid_stress_law(rho0_f_ini=p["rho0_f_ini"], kappa_f=p["kappa_f"])
    ref_mesh = interval_mesh(n)
    cur_mesh = type(ref_mesh)(phi(ref_mesh.p), ref_mesh.t)
    bref, bcur = scalar_basis(ref_mesh, order), scalar_basis(cur_mesh, order)
    ends_r = np.flatnonzero(np.isclose(bref.doflocs[0], 0) | np.isclose(bref.doflocs[0], 1))
    ends_c = np.flatnonzero(np.isclose(bcur.doflocs[0], 0) | np.isclose(bcur.doflocs[0], phi(1.0)))
    J_of_x = lambda x: np.prod(np.diagonal(Fx(x), axis1=-2, axis2=-1), axis=-1)
    cur = current_configuration_problem(
        bcur, "1d", F=Fx, D_f=p["D_f"], law=law,
        source=first_order_sink(J=J_of_x, rho0_f_ini=p["rho0_f_ini"], k_f=p["k_f"]),
        dirichlet_dofs=ends_c, dirichlet_value=lambda x, t: bath * np.ones(x.shape[1]))
    J_of_X = lambda X: np.prod(np.diagonal(FX(X), axis1=-2, axis2=-1), axis=-1)
    ref_bc = (lambda X, t: bath * J_of_X(X)) if consistent else (lambda X, t: bath + 0 * X[0])
    ref = reference_configuration_problem(
        bref, "1d", F=FX, D_f=p["D_f"], law=law,
        source=first_order_sink(J=None, rho0_f_ini=p["rho0_f_ini"], k_f=p["k_f"],
                                configuration="reference"),
        dirichlet_dofs=ends_r, dirichlet_value=ref_bc)
    rc = steady_state(cur, np.full(bcur.N, bath)).x
    r0 = steady_state(ref, bath * J_of_X(bref.doflocs)).x
    # the same nodes: x_i = phi(X_i) (P1/P2 dofs of the mapped mesh are not mapped dofs
    # for P2 midpoints; compare at vertices)
    nv = ref_mesh.p.shape[1]
    diff = r0[:nv] - J_of_X(ref_mesh.p) * rc[:nv]
    return {"n": n, "order": order, "consistent": consistent,
            "max_difference": float(np.max(np.abs(diff))),
            "rho0_reference": r0, "rho_current": rc, "h": 1.0 / n}


def pinching_measurement(*, n: int = 48, strain: float | None = None, geometry: str = "1d",
                         nr: int = 8) -> dict:
    """Steady fluid flux in a constricted tendon with the two bath conditions (R60).

    TENDON and CONSTRICTION values (D^f, kappa^f, rho0_ini = rho_bath = 500 kg/m^3),
    Pi^f = 0, F held at the end of the ramp, bath on every face:
    - ``geometry="1d"``: a column Z in [0, H] (H = 12 mm) with lateral strain
      eps(Z) = eps_max Z / H (linear, no decay), F = diag(1, 1 - eps, 1 - eps), baths
      at both ends;
    - ``geometry="axisymmetric"``: (R, Z) in [0, R0] x [0, H], r = R (1 - eps(Z)),
      eps = eps_max (1 - |2 Z / H - 1|) (the example's profile), bath on the lateral
      face and both ends.
    Current-configuration condition rho^f = rho_bath versus reference-configuration
    condition rho0^f = rho_bath (= const). Both posed on the reference mesh
    (``(massbalance1)``; the current condition is rho0^f = J rho_bath there, which is
    exactly the current-configuration bath condition pulled back).
    Returns max and volume-mean |M^f| at steady state, kg/m^2/s, for both, and the
    max |m^f| of the current-configuration problem solved on the deformed mesh
    (``current_configuration``: rho^f = rho_bath is in the discrete space, flux 0).
    """
    from reference.parameters import CONSTRICTION, GEOMETRY, TENDON

    eps_max = CONSTRICTION.max_radial_strain if strain is None else strain
    H, R0 = GEOMETRY.length, GEOMETRY.radius
    bath, rho_ini = CONSTRICTION.rho_f_bath, CONSTRICTION.rho0_f_ini
    law = fluid_stress_law(rho0_f_ini=rho_ini, kappa_f=TENDON.kappa_f)
    if geometry == "1d":
        FX = _column_F(lambda Z: 1.0 - eps_max * Z / H)
        mesh = interval_mesh(n, H)
    elif geometry == "axisymmetric":
        def FX(X):
            R, Z = X[0], X[1]
            s = np.where(Z < H / 2, 1.0, -1.0)
            eps = eps_max * (1.0 - np.abs(2 * Z / H - 1.0))
            deps = eps_max * 2.0 / H * s
            out = np.zeros(R.shape + (3, 3))
            out[..., 0, 0] = 1.0 - eps
            out[..., 0, 1] = -R * deps
            out[..., 1, 1] = 1.0
            out[..., 2, 2] = 1.0 - eps
            return out
        mesh = rectangle_mesh(nr, n, R0, H)
    else:
        raise ValueError(f"geometry must be '1d' or 'axisymmetric', got {geometry!r}")
    basis = scalar_basis(mesh, 1)
    d = basis.doflocs
    on_bath = np.isclose(d[-1], 0.0) | np.isclose(d[-1], H)
    if geometry == "axisymmetric":
        on_bath |= np.isclose(d[0], R0)
    bath_dofs = np.flatnonzero(on_bath)
    J_of_X = lambda X: np.linalg.det(FX(X))
    out = {"geometry": geometry, "eps_max": eps_max, "n": n}
    # the current-configuration problem itself, on the deformed mesh x = phi(X)
    if geometry == "1d":
        cur_mesh, Fx = mesh, FX          # axial stretch 1: z = Z
    else:
        eps_of = lambda Z: eps_max * (1.0 - np.abs(2 * Z / H - 1.0))
        p_cur = mesh.p.copy()
        p_cur[0] = mesh.p[0] * (1.0 - eps_of(mesh.p[1]))
        cur_mesh = type(mesh)(p_cur, mesh.t)
        Fx = lambda x: FX(np.stack([x[0] / (1.0 - eps_of(x[1])), x[1]]))
    bc = scalar_basis(cur_mesh, 1)
    dc = bc.doflocs
    on_c = np.isclose(dc[-1], 0.0) | np.isclose(dc[-1], H)
    if geometry == "axisymmetric":
        on_c |= np.isclose(dc[0], R0 * (1.0 - eps_of(dc[1])))
    cprob = current_configuration_problem(bc, geometry, F=Fx, D_f=TENDON.D_f, law=law,
                                          dirichlet_dofs=np.flatnonzero(on_c),
                                          dirichlet_value=lambda x, t: bath + 0.0 * x[0])
    cres = steady_state(cprob, np.full(bc.N, bath))
    m = cprob.flux(cres.x)
    out["current_configuration"] = {
        "max_flux": float(np.sqrt(np.einsum("i...,i...->...", m, m)).max()),
        "rho_range": (float(cres.x.min()), float(cres.x.max()))}
    for label, g in (("current_bath", lambda X, t: bath * J_of_X(X)),
                     ("reference_bath", lambda X, t: bath + 0.0 * X[0])):
        prob = reference_configuration_problem(basis, geometry, F=FX, D_f=TENDON.D_f,
                                               law=law, dirichlet_dofs=bath_dofs,
                                               dirichlet_value=g)
        res = steady_state(prob, bath * J_of_X(d))
        M = prob.flux(res.x)
        Mn = np.sqrt(np.einsum("i...,i...->...", M, M))
        vol = np.sum(basis.dx * prob.weight)
        out[label] = {"max_flux": float(Mn.max()),
                      "mean_flux": float(np.sum(Mn * basis.dx * prob.weight) / vol),
                      "rho0_range": (float(res.x.min()), float(res.x.max())),
                      "newton_residuals": res.residual_norms}
    return out


# --------------------------------------------------------------------------- swelling
def swelling_problem(*, n: int = 32, geometry: str = "radial", k_f: float | None = None,
                     D_f: float | None = None, bath: float | None = None, nz: int = 8,
                     order: int = 1, lumped: bool = False):
    """The swelling example's fluid problem with F = 1 (section ``swelling``).

    TENDON (D^f, kappa^f) and SWELLING values (rho0_ini = rho(0) = 400, bath 410 kg/m^3,
    sink k^f = 0.07 1/s). ``geometry``: "radial" (the cross-section r in [0, R]: an
    axisymmetric strip one element high with no-flux ends, i.e. the 1D radial problem),
    "1d" (a slab [0, R], bath at x = R, no flux at 0), "axisymmetric" (half the tendon,
    r in [0, R], z in [0, H/2], bath on r = R and z = H/2, symmetry at z = 0).
    Returns (problem, initial state).
    """
    from reference.parameters import GEOMETRY, SWELLING, TENDON

    R, H = GEOMETRY.radius, GEOMETRY.length
    rho_ini = SWELLING.rho0_f_ini
    law = fluid_stress_law(rho0_f_ini=rho_ini, kappa_f=TENDON.kappa_f)
    if geometry == "radial":
        mesh, geo = rectangle_mesh(n, 1, R, R / n), "axisymmetric"
    elif geometry == "1d":
        mesh, geo = interval_mesh(n, R), "1d"
    elif geometry == "axisymmetric":
        mesh, geo = rectangle_mesh(n, nz, R, H / 2), "axisymmetric"
    else:
        raise ValueError(f"geometry must be 'radial', '1d' or 'axisymmetric', got {geometry!r}")
    basis = scalar_basis(mesh, order)
    dl = basis.doflocs
    on_bath = np.isclose(dl[0], R)
    if geometry == "axisymmetric":
        on_bath |= np.isclose(dl[1], H / 2)
    identity = lambda x: np.broadcast_to(np.eye(3), x.shape[1:] + (3, 3)).copy()
    kf = SWELLING.k_f if k_f is None else k_f
    src = None if kf == 0 else first_order_sink(J=lambda x: np.ones(x.shape[1:]),
                                                rho0_f_ini=rho_ini, k_f=kf)
    g = SWELLING.rho_f_bath if bath is None else bath
    prob = current_configuration_problem(
        basis, geo, F=identity, D_f=TENDON.D_f if D_f is None else D_f, law=law, source=src,
        dirichlet_dofs=np.flatnonzero(on_bath),
        dirichlet_value=lambda x, t: g * np.ones(x.shape[1]), lumped=lumped)
    return prob, np.full(basis.N, rho_ini)


# --------------------------------------------------------------------------- collagen
def collagen_parameters(law: str, t_end: float) -> dict:
    """The collagen study's data for the records (SI units)."""
    from reference.parameters import SWELLING, TENDON

    if law == "first_order":
        out = {"law": law, "k_f": SWELLING.k_f, "rho0_f_ini": SWELLING.rho0_f_ini,
               "driver": "rho0^f(t) = 400 + a 10 (1 - exp(-t/5)) kg/m^3, a = 0.5, 1, 2"}
    else:
        out = {"law": law, "J": 1.05, "rho_cell": TENDON.rho_cell, "k_max": TENDON.k_max,
               "rho_s_m": TENDON.rho_s_m,
               "driver": "rho^s(t) = 0.05 + 0.95 exp(-t/4) kg/m^3"}
    out.update(rho0_c_ini=SWELLING.rho0_c_ini, t_end=t_end,
               error="max |rho0^c(t_end) - exact| / (amplitude x the exact gain)",
               units="SI: concentrations kg/m^3, rates 1/s, t s; the error is relative")
    return out


@dataclass(frozen=True)
class CollagenTimeCase:
    """The manufactured ODE of the collagen time studies, d rho0^c/dt = Pi^c(t),
    rho0^c(0) = ``rho0_c_ini``, on a batch of three points (:func:`collagen_time_case`).

    Sympy (amplitude 1): ``t`` (nonnegative), ``driver`` (rho0^f(t) or rho^s(t), named
    ``driver_name``), ``Pi`` = Pi^c(t) (the twin law at the driver), ``gain`` = int_0^t
    Pi^c (rho0^c(t) = rho0_c_ini + a gain(t)). Batch point k has amplitude
    ``amplitudes[k]``: first_order, the driver's deviation rho0^f - rho0_f_ini scaled by
    a_k (Pi^c is linear in it, so Pi^c and the gain scale by a_k); michaelis_menten,
    a_k = 1. Numerical (what the solver is given, t a float -> (3,)): ``driver_values``
    and ``source``; ``drv`` is the lambdified driver (amplitude 1)."""

    law: str
    t: sp.Symbol
    driver_name: str
    driver: object
    Pi: object
    amplitudes: np.ndarray
    rho0_c_ini: float
    driver_values: object
    source: object
    drv: object
    J: float | None = None

    def exact_gain(self, t_end: float) -> float:
        """int_0^t_end Pi^c dt by sympy (the study's exact gain)."""
        return float(sp.integrate(self.Pi, (self.t, 0, t_end)))

    @property
    def gain(self):
        """int_0^t Pi^c(s) ds, a sympy expression of ``t``."""
        s = sp.Dummy("s", nonnegative=True)
        return sp.integrate(self.Pi.subs(self.t, s), (s, 0, self.t))


def collagen_time_case(law: str = "first_order") -> CollagenTimeCase:
    """The collagen time studies' problem (:class:`CollagenTimeCase`).

    first_order: rho0^f(t) = 400 + 10 (1 - exp(-t/5)) (the bath filling the pores),
    Pi^c = k^f (rho0^f - 400), k^f = 0.07 1/s (SWELLING values), amplitudes 0.5, 1, 2.
    michaelis_menten: rho^s(t) = 0.05 + 0.95 exp(-t/4), J = 1.05, TENDON k_max, rho_cell,
    rho^s_m, amplitudes 1, 1, 1."""
    from mms.sources import first_order_fluid_sink as sink_twin
    from mms.sources import michaelis_menten as mm_twin
    from reference.parameters import SWELLING, TENDON
    from reference.transport.collagen import (
        first_order_collagen_source,
        michaelis_menten_collagen_source,
    )

    tt = sp.Symbol("t", nonnegative=True)
    amp = np.array([0.5, 1.0, 2.0])
    if law == "first_order":
        rho_f = SWELLING.rho0_f_ini + 10 * (1 - sp.exp(-tt / 5))
        Pi = sink_twin(rho0_f=rho_f, rho0_f_ini=SWELLING.rho0_f_ini, k_f=sp.Rational(7, 100))["c"]
        drv = sp.lambdify(tt, rho_f)
        driver_values = lambda t: SWELLING.rho0_f_ini + amp * (drv(t) - SWELLING.rho0_f_ini)
        source = lambda t: first_order_collagen_source(
            rho0_f=driver_values(t), rho0_f_ini=SWELLING.rho0_f_ini, k_f=SWELLING.k_f)
        return CollagenTimeCase(law, tt, "rho0_f", rho_f, Pi, amp, SWELLING.rho0_c_ini,
                                driver_values, source, drv)
    if law == "michaelis_menten":
        rho_s = sp.Rational(1, 20) + sp.Rational(19, 20) * sp.exp(-tt / 4)
        J = 1.05
        Pi = J * mm_twin(rho_s=rho_s, rho_cell=TENDON.rho_cell, k_max=TENDON.k_max,
                         rho_s_m=TENDON.rho_s_m)["c"]
        drv = sp.lambdify(tt, rho_s)
        amp = np.ones(3)
        driver_values = lambda t: drv(t) * np.ones(3)
        source = lambda t: michaelis_menten_collagen_source(
            rho_s=driver_values(t), J=J, rho_cell=TENDON.rho_cell, k_max=TENDON.k_max,
            rho_s_m=TENDON.rho_s_m)
        return CollagenTimeCase(law, tt, "rho_s", rho_s, Pi, amp, SWELLING.rho0_c_ini,
                                driver_values, source, drv, J)
    raise ValueError(f"law must be 'first_order' or 'michaelis_menten', got {law!r}")


COLLAGEN_TIME_T_END = 20.0      # s, the collagen time studies' end time


def collagen_time_study(scheme: str, dts, *, study: str, law: str = "first_order",
                        caps=None, t_end: float = COLLAGEN_TIME_T_END,
                        lag_source: bool = False) -> StudyResult:
    """d rho0^c/dt = Pi^c with a prescribed driver; exact rho0^c by sympy integration
    (the problem: :func:`collagen_time_case`, also exported by ``growthref mms export``).

    first_order: rho0^f(t) = 400 + 10 (1 - exp(-t/5)) (the bath filling the pores),
    Pi^c = k^f (rho0^f - 400), k^f = 0.07 1/s (SWELLING values).
    michaelis_menten: rho^s(t) = 0.05 + 0.95 exp(-t/4), J = 1.05, TENDON k_max, rho_cell,
    rho^s_m. The error is |rho0^c(t_end) - exact| (relative, on a batch of 3 points with
    different amplitudes), relative to the exact collagen gained. ``lag_source`` (a
    negative control) feeds the source one step late, an O(dt) consistency error.
    ``caps`` None: the a-priori cap 10 t_end dt_min^p max_t |d^(p+1) rho0^c / dt^(p+1)|
    relative to the gain, i.e. 10 t_end dt_min^p max_t |d^p Pi^c / dt^p| / |gain|.
    """
    from reference.transport.collagen import integrate_collagen

    case = collagen_time_case(law)
    tt, Pi, amp, source = case.t, case.Pi, case.amplitudes, case.source
    exact_gain = case.exact_gain(t_end)
    c0 = case.rho0_c_ini
    exact = c0 + amp * exact_gain
    levels = []
    for dt in dts:
        t0 = time.perf_counter()
        times = np.linspace(0.0, t_end, round(t_end / dt) + 1)
        src = (lambda t, f=source, dt=dt: f(max(t - dt, 0.0))) if lag_source else source
        out = integrate_collagen(np.full(3, c0), src, times, scheme=scheme)[-1]
        e = float(np.max(np.abs(out - exact) / (amp * abs(exact_gain))))   # relative to the gain
        levels.append(Level(0.0, dt, 3, {"max": e}, time.perf_counter() - t0))
    p = 1.0 if scheme == "be" else 2.0
    if caps is None:
        # a-priori cap: the global truncation-error bound of a stable order-p scheme,
        # d^(p+1) rho0^c / dt^(p+1) = amp d^p Pi^c / dt^p, over the error's scale amp |gain|
        dPi = sp.lambdify(tt, sp.diff(Pi, tt, round(p)), modules="numpy")
        caps = truncation_caps(lambda t: {"max": abs(float(dPi(t))) / abs(exact_gain)},
                               t_end=t_end, dt=min(dts), order=round(p))
    # tolerance 0.1: an ODE with smooth data; the fit uses the finest three steps
    return StudyResult(study, "massbalance1", levels, {"max": p}, {"max": 0.1}, caps,
                       "dt", notes=f"collagen, {law} source, scheme {scheme}, t_end {t_end} s; "
                                   f"exact gain {exact_gain:.6g} kg/m^3",
                       provenance=study_provenance(
                           parameters=collagen_parameters(law, t_end),
                           discretisation={"scheme": scheme, "dt": list(dts),
                                           "t_end": t_end,
                                           "steps": [round(t_end / dt) for dt in dts],
                                           "points": "3 (a batch with amplitudes "
                                                     f"{amp.tolist()})"},
                           solver={"solver": "integrate_collagen: each step's update is "
                                             "closed-form (Pi^c does not depend on "
                                             "rho0^c): no iteration",
                                   "tolerance": None}),
                       units=study_units("1d", {"": "1"}, ["max"], refine="dt"))


COLLAGEN_TIME_DTS = {"quick": (1.0, 0.5, 0.25), "full": (1.0, 0.5, 0.25, 0.125, 0.0625)}
"""The registered collagen time studies' steps (s), quick and full; t_end the default 20 s
of :func:`collagen_time_study`, the law first_order."""

# caps: the a-priori truncation bound of collagen_time_study (caps None)
for _s in ("be", "bdf2", "cn"):
    def _make(s=_s):
        @register_study(f"collagen-time-{s}", "massbalance1",
                        f"collagen rate equation, first-order source, scheme {s}")
        def run(quick: bool = True) -> StudyResult:
            dts = COLLAGEN_TIME_DTS["quick" if quick else "full"]
            return collagen_time_study(s, dts, study=f"collagen-time-{s}")
        return run
    _make()


def coupled_swelling(prob, u0, times, *, scheme: str = "be", collagen_scheme: str | None = None,
                     rho0_c_ini: float | None = None, k_f: float | None = None):
    """Fluid balance with the first-order sink and the collagen it feeds (F = 1, so
    rho0^f = rho^f), collagen at the quadrature points, both stepped by ``scheme``
    (``collagen_scheme`` differs only in a negative control).

    Returns dict(times, fluid_mass, collagen_mass, rho0_c (last, at quadrature points),
    states (fluid))."""
    from reference.parameters import SWELLING
    from reference.transport.collagen import collagen_step, first_order_collagen_source
    from reference.transport.fluid import march

    kf = SWELLING.k_f if k_f is None else k_f
    cs = collagen_scheme or scheme
    run = march(prob, u0, times, scheme=scheme)
    b = prob.basis
    w = b.dx * prob.weight

    def Pi_c(u):
        return first_order_collagen_source(rho0_f=np.asarray(b.interpolate(u)),
                                           rho0_f_ini=SWELLING.rho0_f_ini, k_f=kf)

    c = [np.full(w.shape, SWELLING.rho0_c_ini if rho0_c_ini is None else rho0_c_ini)]
    for n in range(1, len(times)):
        # step n: the shared weights of reference.fem.timeint (BDF2 starts by one BE step)
        c.append(collagen_step(c[-1], Pi_c_new=Pi_c(run.states[n]), dt=times[n] - times[n - 1],
                               scheme=cs, step=n, Pi_c_old=Pi_c(run.states[n - 1]),
                               rho0_c_older=c[-2] if n >= 2 else None))
    return {"times": np.asarray(times), "states": run.states, "newton": run.newton,
            "fluid_mass": [prob.total_mass(u) for u in run.states],
            "collagen_mass": [float(np.sum(ci * w)) for ci in c], "rho0_c": c[-1]}
