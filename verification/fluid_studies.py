"""Convergence studies of the fluid and collagen mass balances (registered for the CLI).

Manufactured solutions come from :mod:`mms.fluid_transport` (forcing derived with sympy
from the twins of the laws). Nondimensional MMS parameters (D^f = 1, kappa^f = 1,
rho0_ini = 1, k^f = 0.5) keep every term of the same size, so none is hidden in the
error; the fields stay compressive (rho > rho0_ini, h < 0) so the cavitation kink is
never crossed, and the effective diffusivity varies by a factor ~2 (nonlinear).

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
``collagen-time-be``, ``collagen-time-bdf2``, ``collagen-time-cn``.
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
    truncation_caps,
)
from verification.provenance import provenance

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


def build(case: Case, n: int, order: int, *, configuration: str = "current",
          mms_mobility=None, solver_mobility=None, reading: str = "energy",
          solver_reading: str | None = None, params: dict = MMS_PARAMS, ms=None):
    """The manufactured solution, the mesh basis and the discrete problem of ``case``
    (``ms``: a manufactured solution already built for this case, to skip sympy)."""
    kw = {} if mms_mobility is None else {"mobility": mms_mobility}
    if ms is None:
        ms = fluid_manufactured(case.u, case.F, case.coords, t_sym, geometry=case.geometry,
                                configuration=configuration, div_v=case.div_v,
                                reading=reading, **params, **kw)
    mesh = case.mesh(n)
    basis = scalar_basis(mesh, order)
    law = fluid_stress_law(rho0_f_ini=params["rho0_f_ini"], kappa_f=params["kappa_f"],
                           reading=solver_reading or reading)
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
                  "mobility": solver_mobility}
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
                       provenance=provenance(case=case.name, order=order, params=MMS_PARAMS))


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
                       provenance=provenance(scheme=scheme, params=MMS_PARAMS))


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
def collagen_time_study(scheme: str, dts, *, study: str, law: str = "first_order",
                        caps=None, t_end: float = 20.0, lag_source: bool = False) -> StudyResult:
    """d rho0^c/dt = Pi^c with a prescribed driver; exact rho0^c by sympy integration.

    first_order: rho0^f(t) = 400 + 10 (1 - exp(-t/5)) (the bath filling the pores),
    Pi^c = k^f (rho0^f - 400), k^f = 0.07 1/s (SWELLING values).
    michaelis_menten: rho^s(t) = 0.05 + 0.95 exp(-t/4), J = 1.05, TENDON k_max, rho_cell,
    rho^s_m. The error is |rho0^c(t_end) - exact| (relative, on a batch of 3 points with
    different amplitudes), relative to the exact collagen gained. ``lag_source`` (a
    negative control) feeds the source one step late, an O(dt) consistency error.
    ``caps`` None: the a-priori cap 10 t_end dt_min^p max_t |d^(p+1) rho0^c / dt^(p+1)|
    relative to the gain, i.e. 10 t_end dt_min^p max_t |d^p Pi^c / dt^p| / |gain|.
    """
    from mms.sources import first_order_fluid_sink as sink_twin
    from mms.sources import michaelis_menten as mm_twin
    from reference.parameters import SWELLING, TENDON
    from reference.transport.collagen import (
        first_order_collagen_source,
        integrate_collagen,
        michaelis_menten_collagen_source,
    )

    tt = sp.Symbol("t", nonnegative=True)
    amp = np.array([0.5, 1.0, 2.0])
    if law == "first_order":
        rho_f = SWELLING.rho0_f_ini + 10 * (1 - sp.exp(-tt / 5))
        Pi = sink_twin(rho0_f=rho_f, rho0_f_ini=SWELLING.rho0_f_ini, k_f=sp.Rational(7, 100))["c"]
        drv = sp.lambdify(tt, rho_f)
        source = lambda t: first_order_collagen_source(
            rho0_f=SWELLING.rho0_f_ini + amp * (drv(t) - SWELLING.rho0_f_ini),
            rho0_f_ini=SWELLING.rho0_f_ini, k_f=SWELLING.k_f)
    elif law == "michaelis_menten":
        rho_s = sp.Rational(1, 20) + sp.Rational(19, 20) * sp.exp(-tt / 4)
        J = 1.05
        Pi = J * mm_twin(rho_s=rho_s, rho_cell=TENDON.rho_cell, k_max=TENDON.k_max,
                         rho_s_m=TENDON.rho_s_m)["c"]
        drv = sp.lambdify(tt, rho_s)
        amp = np.ones(3)
        source = lambda t: michaelis_menten_collagen_source(
            rho_s=drv(t) * np.ones(3), J=J, rho_cell=TENDON.rho_cell, k_max=TENDON.k_max,
            rho_s_m=TENDON.rho_s_m)
    else:
        raise ValueError(f"law must be 'first_order' or 'michaelis_menten', got {law!r}")
    exact_gain = float(sp.integrate(Pi, (tt, 0, t_end)))
    c0 = SWELLING.rho0_c_ini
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
                       provenance=provenance(scheme=scheme, law=law))


# caps: the a-priori truncation bound of collagen_time_study (caps None)
for _s in ("be", "bdf2", "cn"):
    def _make(s=_s):
        @register_study(f"collagen-time-{s}", "massbalance1",
                        f"collagen rate equation, first-order source, scheme {s}")
        def run(quick: bool = True) -> StudyResult:
            dts = (1.0, 0.5, 0.25) if quick else (1.0, 0.5, 0.25, 0.125, 0.0625)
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
