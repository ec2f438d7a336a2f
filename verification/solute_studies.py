"""Convergence studies of the solute equation (manufactured solutions from :mod:`mms.solute`).

Spatial studies are steady (no time error); temporal studies use an exact solution that
lies in the finite-element space at every time (rho = X(x) T(t), X of degree <= k), so
Galerkin orthogonality removes the space error and only the time error remains.

Regimes (the a-priori SUPG estimates; each study stays on one side of Pe_h = 1, since
tau changes regime under refinement and a study that crosses over measures neither rate):
"diffusive" keeps Pe_h = |a| h / (2D) < 1 on every grid
(Galerkin rates, L2 k+1, H1 k, SUPG norm k); "advective" keeps Pe_h > 1 on every grid
(SUPG norm k + 1/2; L2 between the SUPG bound k + 1/2 and the best-approximation order
k + 1, asserted as 0.75 + k +- 0.25 + slack); "transitional" spans Pe_h ~ 0.3 ... 3 over
its levels (3D P2: 0.7 ... 7, Pe_h ~ 1 on its finest level; :data:`TRANSITIONAL_D`),
where tau changes regime and the SUPG diffusive (Hessian) term is of the same size as the
advective one: only the envelope of the two limits can be asserted
(:data:`TRANSITIONAL_NOTES`).

Each ``run(quick)`` returns a :class:`verification.convergence.StudyResult` with its
units (SI: x in m, t in s, rho^s in kg/m^3, D in m^2/s, m^f in kg/m^2/s) and its record
(:func:`verification.convergence.study_provenance`: the case's data, the meshes or steps,
Newton's tolerances).
"""

from __future__ import annotations

import time
from dataclasses import dataclass

import numpy as np
import sympy as sp

from mms import solute as ms
from reference.fem.spaces import box_mesh, interval_mesh, mesh_size, rectangle_mesh, scalar_basis
from reference.parameters import TENDON
from reference.transport import solute as so
from verification.convergence import (
    QUASI_OPTIMALITY,
    Level,
    StudyResult,
    interpolant_caps,
    register_study,
    study_provenance,
    study_units,
    truncation_caps,
)

X1 = ms.coordinates("1d")[0]
R, Z = ms.coordinates("axisymmetric")
X3 = ms.coordinates("3d")
T = ms.t

MM = {"rho_cell": TENDON.rho_cell, "k_max": TENDON.k_max, "rho_s_m": TENDON.rho_s_m}


# --------------------------------------------------------------------------- problems


@dataclass(frozen=True)
class Case:
    """A manufactured case: data as sympy expressions, the source kind and the regime."""

    geometry: str
    rho_s: object
    m_f: tuple
    rho_f: object
    D: float
    source: str = "michaelis-menten"     # or "first-order" (k = 2 1/s), or "none"
    div_v: object = 0
    neumann: tuple = ()                  # boundary sides with flux data, keys of SIDES
    F: object = None                     # sympy 3x3 F: D is then the push-forward D-bar
    D0: float = 0.0                      # with F: (R theta / M_s) D^s, m^2/s


def _sources(kind: str):
    if kind == "michaelis-menten":
        return ms.michaelis_menten_source(**MM), so.michaelis_menten_source(**MM)
    if kind == "first-order":
        return ms.first_order_source(k=2.0), so.first_order_source(k=2.0)
    if kind == "none":
        return ms.no_source(), so.no_source
    raise ValueError(f"source must be 'michaelis-menten', 'first-order' or 'none', got {kind!r}")


def steady_case(geometry: str, regime: str) -> Case:
    """Smooth steady exact solution, variable rho^f (the extra source term is active),
    m^f with div m^f = 0 in 1D. ``regime`` "diffusive" (D = 1) or "advective" (D = 1e-5)."""
    D = {"diffusive": 1.0, "advective": 1.0e-5}[regime]
    if geometry == "1d":
        x = X1
        return Case("1d", 1 + sp.Rational(1, 2) * sp.sin(2 * sp.pi * x) + x / 4,
                    (sp.Rational(3, 2),), 2 + sp.sin(x), D)
    if geometry == "axisymmetric":
        return Case("axisymmetric",
                    1 + sp.Rational(1, 2) * sp.cos(sp.pi * R) * sp.sin(2 * Z) + Z / 4,
                    (R * (1 - R) / 2, 1 + R**2 / 2), 2 + R**2 / 2 + sp.sin(Z) / 2, D)
    if geometry == "3d":
        x, y, z = X3
        return Case("3d", 1 + sp.Rational(1, 2) * sp.sin(2 * x) * sp.cos(y) * sp.sin(z + 1),
                    (1 + y / 2, sp.Rational(1, 2), sp.Rational(1, 4) + x / 4),
                    2 + sp.sin(x + y + z) / 2, D)
    raise ValueError(f"geometry {geometry!r}")


# D of the transitional studies, per (geometry, order): the coarsest level has Pe_h ~ 3, the
# finest ~ 0.2-0.4 (element diameter h, |a| = |m^f / rho^f| over the quadrature points).
# 3D P2 instead puts Pe_h = 1 inside its finest level's range (n = 12: 0.68..1.15; n = 2:
# 6.7): D ~ max|a| h_12 / 2 = 0.056 (max|a| = 0.77, h_12 = sqrt(3)/12), taken 0.05. Why: its
# Q2 tau is near its diffusive limit tau_S3 ~ h^2/D on every level (element-matrix
# |c|/|k| <= 0.45), so a SUPG residual without div[D grad rho_h] is inconsistent by
# tau (a.grad w) D lap rho = O(h^2 |a| lap rho), and the wrong solution carries an extra L2
# error ~ |a| h^2 / D (L2 order 2 < k + 1/2) beside the correct C h^3, whose constant does
# not depend on D: the O(h^2) part's share grows as 1/(D h), so D is lowered until the
# finest affordable quick level reaches Pe_h ~ 1 (with D = 0.13 and n <= 8 the quick study
# could not see it: L2 2.60 with the term dropped, 2.37 to n = 12). The SUPG estimates the
# notes cite hold uniformly in Pe, so the envelope asserted is the same.
TRANSITIONAL_D = {("1d", 1): 0.015, ("1d", 2): 0.03, ("axisymmetric", 1): 0.035,
                  ("axisymmetric", 2): 0.07, ("3d", 1): 0.12, ("3d", 2): 0.05}


def transitional_case(geometry: str, order: int) -> Case:
    """The steady case of :func:`steady_case` with the D of :data:`TRANSITIONAL_D`, so that
    Pe_h crosses 1 over the study's levels: tau goes from h/(2|a|) to its diffusive limit
    and the SUPG term -tau (a . grad w) div[D grad rho_h] (non-zero for P2, and for Q1 in
    the axisymmetric geometry) is as large as the advective residual."""
    base = steady_case(geometry, "diffusive")
    return Case(base.geometry, base.rho_s, base.m_f, base.rho_f,
                TRANSITIONAL_D[(geometry, order)])


TRANSITIONAL_NOTES = (
    "Theory: for SUPG with tau ~ min(h/|a|, h^2/D) the error in the SUPG norm is "
    "O((D^1/2 + (|a| h)^1/2) h^k) uniformly in Pe (Johnson, Navert & Pitkaranta 1984; Roos, "
    "Stynes & Tobiska 2008, Part III, the streamline-diffusion estimates), hence L2 >= "
    "k + 1/2 on every grid; as Pe_h -> 0 the Galerkin rates L2 k + 1, H1 and SUPG norm k "
    "return. Asserted (guaranteed): the envelope of the two limits, L2 in [k + 1/2, k + 1], "
    "H1 and SUPG norm in [k, k + 1/2], each +- 0.2 (pre-asymptotic drift of a three-level "
    "fit), and the finest error <= 10 x the interpolant's (Cea-type). Reported (observed): "
    "the fitted orders in the table.")

# tensor D-bar^s = (R theta/M_s) F D^s F^T (R40): the solute's molar mass (glucose,
# kg/mol) and the Table's temperature; D^s is chosen so that (R theta/M_s) D^s = D0
M_S = sp.Rational(18016, 100000)
THETA = sp.Rational(str(TENDON.theta))
F_AXI = sp.Matrix([[1 + Z / 5, R / 2, 0],
                   [Z / 10, 1 + R**2 / 10, 0],
                   [0, 0, 1 + Z / 5]])


def tensor_case(regime: str) -> Case:
    """The axisymmetric steady case of :func:`steady_case` with the deformation-dependent
    D-bar = (R theta/M_s) F D^s F^T, F = F_AXI (shear r/2: b = F F^T and C = F^T F differ by
    up to 25 % in their rr components on the unit square, b has an r z-coupling), D0 = (R theta/M_s) D^s = 1 (diffusive) or
    1e-5 (advective)."""
    from mms.fluxes import GAS_CONSTANT

    base = steady_case("axisymmetric", regime)
    D_s = sp.Rational(str(base.D)) * M_S / (GAS_CONSTANT * THETA)
    D = ms.pushed_forward_diffusivity(D_s=D_s, F=F_AXI, theta=THETA, M_s=M_S, dim=2)
    return Case("axisymmetric", base.rho_s, base.m_f, base.rho_f, D, F=F_AXI, D0=base.D)


def neumann_case(geometry: str) -> Case:
    """The diffusive steady case of :func:`steady_case` with flux data
    h = n . D grad rho on x = 1 (1D, the outflow end) or on z = 0 and r = 1 (axisymmetric),
    and the linear first-order source (k = 2 1/s) so that a wrong flux gives a solution (not
    a Newton failure) for the negative controls."""
    base = steady_case(geometry, "diffusive")
    sides = ("x=1",) if geometry == "1d" else ("z=0", "r=1")
    return Case(base.geometry, base.rho_s, base.m_f, base.rho_f, base.D, source="first-order",
                neumann=sides)


def solver_diffusivity(case: Case, space: so.SoluteSpace, wrong: str = "") -> np.ndarray:
    """D-bar at quadrature points from the layer-1 law, F from the case's sympy F
    (``wrong="C"``: F^T in its place, so D = F^T D F, a negative control)."""
    from mms.fluxes import GAS_CONSTANT
    from reference.fem.axes import to_batch

    Ff = [[ms.lambdify(case.F[i, j], "axisymmetric") for j in range(3)] for i in range(3)]
    Fq = to_batch(np.array([[f(space.x) for f in row] for row in Ff]), 2)
    if wrong == "C":
        Fq = np.swapaxes(Fq, -1, -2)
    D_s = case.D0 * float(M_S) / (float(GAS_CONSTANT) * float(THETA))
    return so.pushed_forward_diffusivity(space, F=Fq, D_s=D_s, theta=float(THETA),
                                         M_s=float(M_S))


def compile_case(case: Case, form: str = "standard", forcing_form: str | None = None):
    src_sym, src_num = _sources(case.source)
    problem = ms.manufacture(geometry=case.geometry, form=form, rho_s=case.rho_s,
                             m_f=case.m_f, rho_f=case.rho_f, div_v=case.div_v, D=case.D,
                             source=src_sym, forcing_form=forcing_form)
    return problem, src_num


def make_space(geometry: str, order: int, n: int) -> so.SoluteSpace:
    if geometry == "1d":
        mesh = interval_mesh(n)
    elif geometry == "axisymmetric":
        mesh = rectangle_mesh(n, n)
    else:
        mesh = box_mesh(n)
    return so.SoluteSpace(scalar_basis(mesh, order, extra=2), geometry)


def fluid_of(man: ms.ManufacturedSolute, space: so.SoluteSpace, time_dependent=False):
    x = space.x
    cache = {}

    def fluid(t):
        key = t if time_dependent else 0.0
        if key not in cache:
            cache.clear()
            cache[key] = so.FluidField(m_f=man.m_f(x, t), rho_f=man.rho_f(x, t),
                                       grad_rho_f=man.grad_rho_f(x, t),
                                       div_m_f=man.div_m_f(x, t), div_v=man.div_v(x, t))
        return cache[key]

    return fluid


SIDES = {
    # boundary sides of the unit interval / square / cube by facet midpoint
    "x=1": lambda mid: np.isclose(mid[0], 1.0),
    "r=1": lambda mid: np.isclose(mid[0], 1.0),
    "z=0": lambda mid: np.isclose(mid[-1], 0.0),
}


def side_facets(space: so.SoluteSpace, sides) -> np.ndarray:
    """Boundary facets on the named sides (keys of :data:`SIDES`)."""
    mesh = space.basis.mesh
    facets = mesh.boundary_facets()
    mid = mesh.p[:, mesh.facets[:, facets]].mean(axis=1)
    mask = np.zeros(facets.size, bool)
    for side in sides:
        mask |= SIDES[side](mid)
    return facets[mask]


def dirichlet_dofs(space: so.SoluteSpace, neumann=()) -> np.ndarray:
    """All boundary dofs, except the axis r = 0 in the axisymmetric geometry (natural) and
    the facets of the ``neumann`` sides (their corner dofs shared with a Dirichlet facet
    stay Dirichlet)."""
    b = space.basis
    facets = b.mesh.boundary_facets()
    mid = b.mesh.p[:, b.mesh.facets[:, facets]].mean(axis=1)
    keep = np.ones(facets.size, bool)
    if space.geometry == "axisymmetric":
        keep &= mid[0] > 1e-12
    for side in neumann:
        keep &= ~SIDES[side](mid)
    return np.unique(b.get_dofs(facets=facets[keep]).all())


def diffusivity_data(man, space) -> dict:
    """D (and div_D) at quadrature points: the float, or the tensor D-bar and its row
    divergence compiled from the same sympy expression."""
    if man.D_tensor is None:
        return {"D": man.D}
    return {"D": man.D_tensor(space.x), "div_D": man.div_D(space.x)}


def build_problem(man, space, source, *, tau: str, problem_cls=so.SoluteProblem,
                  time_dependent=False, neumann=(), neumann_sign: float = 1.0,
                  **kw) -> so.SoluteProblem:
    """The discrete problem of a manufactured case; ``neumann`` sides get the exact flux
    data h = n . D grad rho (``neumann_sign`` -1 flips it: a negative control)."""
    dd = dirichlet_dofs(space, neumann)
    locs = space.basis.doflocs[:, dd]
    bc = []
    if neumann:
        bc = [(side_facets(space, neumann),
               lambda x, n, t: neumann_sign * man.neumann_flux(x, n, t))]
    data = diffusivity_data(man, space)
    data.update(kw)
    return problem_cls(space=space, fluid=fluid_of(man, space, time_dependent),
                       source=source, forcing=lambda t: man.forcing(space.x, t),
                       dirichlet_dofs=dd, dirichlet_values=lambda t: man.exact(locs, t),
                       form=man.form, tau=tau, neumann=bc or None, **data)


def errors_at(problem: so.SoluteProblem, u, man, t: float, dt: float = np.inf):
    """L2, H1 and the SUPG norm with its reaction part (sigma = -d pi^s / d rho^s at the
    exact solution)."""
    S = problem.space
    fl = problem.fluid(t)
    tau = problem.stabilisation(fl, dt)
    exact = man.exact(S.x, t)
    return so.solute_errors(S, u, exact=exact, grad_exact=man.grad_exact(S.x, t),
                            a=fl.velocity, D=diffusivity_data(man, S)["D"], tau=tau,
                            sigma=so.reaction_coefficient(problem.source, exact))


def peclet_range(problem: so.SoluteProblem) -> tuple[float, float]:
    """Min and max element Peclet number |a| h / (2 D) over quadrature points (h the
    element's largest edge; order-independent so that a study stays on one side)."""
    from reference.transport.supg import element_peclet
    S = problem.space
    vel = problem.fluid(0.0).velocity
    a = np.linalg.norm(vel, axis=0)
    h = mesh_size(S.basis.mesh)
    Pe = element_peclet(a_norm=a, h=h, D=so.streamline_diffusivity(problem.D, vel, a.shape))
    return float(Pe.min()), float(Pe.max())


def _solver_settings(prob) -> dict:
    """The solute problem's Newton settings, for the records."""
    out = {"nonlinear": "Newton (reference.fem.newton.newton, line search)",
           "linear_solver": "SuperLU, MMD ordering on A^T + A (scipy spsolve)",
           "max_iter": 25}
    out.update({k: getattr(prob, k) for k in ("newton_rtol", "newton_atol")
                if hasattr(prob, k)})
    if out.get("newton_atol") is None:
        out["newton_atol"] = "newton_rtol x || |J| |u| || (scale-aware)"
    return out


DOMAINS = {"1d": "x in [0, 1] m", "axisymmetric": "(r, z) in [0, 1]^2 m (measure r dr dz)",
           "3d": "[0, 1]^3 m"}
MESHES = {"1d": "interval_mesh(n)", "axisymmetric": "rectangle_mesh(n, n), quadrilaterals",
          "3d": "box_mesh(n), hexahedra"}


def case_parameters(case: Case) -> dict:
    """A manufactured case's data for the records (sympy as text; SI units)."""
    src = {"michaelis-menten": {"source": "Michaelis-Menten", **MM},
           "first-order": {"source": "first-order", "k": 2.0},
           "none": {"source": "none"}}[case.source]
    out = {"rho_s": str(case.rho_s), "m_f": [str(c) for c in case.m_f],
           "rho_f": str(case.rho_f), "div_v": str(case.div_v),
           "D": float(case.D) if not hasattr(case.D, "shape") else str(case.D), **src,
           "neumann": list(case.neumann),
           "units": "SI: rho kg/m^3, m^f kg/m^2/s, D m^2/s, k and k_max 1/s"}
    if case.F is not None:
        out.update(F=str(case.F), D0=float(case.D0))
    return out


SOLUTE_UNITS = {"": "kg/m^3"}


def spatial_study(name: str, geometry: str, order: int, regime: str, levels, *,
                  tau: str = "tezduyar", form: str = "standard", problem_cls=so.SoluteProblem,
                  case: Case | None = None, expected=None, tolerance=None, caps=None,
                  notes: str = "", build_kw: dict | None = None) -> StudyResult:
    """Steady manufactured study over meshes with ``levels`` elements per direction
    (``build_kw``: extra arguments of :func:`build_problem`, e.g. a flipped Neumann sign)."""
    build_kw = build_kw or {}
    if case is None:
        case = (transitional_case(geometry, order) if regime == "transitional"
                else steady_case(geometry, regime))
    man, src = compile_case(case, form)
    out, pes = [], []
    for n in levels:
        t0 = time.perf_counter()
        space = make_space(geometry, order, n)
        kw = dict(build_kw)
        if case.F is not None and "D" not in kw:
            kw["D"] = solver_diffusivity(case, space, kw.pop("wrong_F", ""))
        prob = build_problem(man, space, src, tau=tau, problem_cls=problem_cls,
                             neumann=case.neumann, **kw)
        u, _res = prob.solve_steady(u_guess=np.ones(space.ndofs))
        err = errors_at(prob, u, man, 0.0)
        interp = errors_at(prob, man.exact(space.basis.doflocs, 0.0), man, 0.0)
        pes.append(peclet_range(prob))
        out.append(Level(h=mesh_size(space.basis.mesh), dt=None, dofs=space.ndofs, errors=err,
                         wall_s=time.perf_counter() - t0))
    k = order
    if expected is None:
        if regime == "diffusive":
            expected = {"L2": k + 1.0, "H1": float(k), "SUPG": float(k)}
        elif regime == "transitional":
            # the envelope of the two limits: L2 [k+1/2, k+1], H1 and SUPG [k, k+1/2]
            expected = {"L2": k + 0.75, "H1": k + 0.25, "SUPG": k + 0.25}
        else:
            expected = {"L2": k + 1.0, "SUPG": k + 0.5}
    if tolerance is None and regime == "transitional":
        # half the envelope's width (0.25) plus the 0.2 slack of a three-level fit
        tolerance = {"L2": 0.45, "H1": 0.45, "SUPG": 0.45}
    if tolerance is None:
        # 0.2: pre-asymptotic drift of a three-level fit on these grids. Advective L2: the
        # claim is one-sided, L2 >= k + 1/2 (SUPG theory); k + 1 +- 0.7 accepts
        # [k + 0.3, k + 1.7] = the bound less the same 0.2 slack, with room above for the
        # superconvergent L2 rates that are common on uniform grids (the L2 rate above
        # the SUPG bound k + 1/2 is often observed higher)
        tolerance = {"L2": 0.2 if regime == "diffusive" else 0.7, "H1": 0.2, "SUPG": 0.2}
    if caps is None:
        # Cea-type cap: the finest-grid error may exceed the nodal interpolant's error in
        # the same norm by at most QUASI_OPTIMALITY (an a-priori constant, not a fit)
        caps = interpolant_caps({k_: interp[k_] for k_ in expected}, factor=QUASI_OPTIMALITY)
    side = {"diffusive": "< 1", "advective": "> 1",
            "transitional": "spanning 1, within 0.1..10"}[regime]
    lo, hi = min(p[0] for p in pes), max(p[1] for p in pes)
    if regime == "transitional":
        ok_side = 0.1 <= lo < 1 < hi <= 10
    else:
        ok_side = all((p[1] < 1) if regime == "diffusive" else (p[0] > 1) for p in pes)
    notes = (notes + f" Pe_h range over levels: {lo:.3g}.."
             f"{hi:.3g} (required {side}: {'ok' if ok_side else 'VIOLATED'});"
             f" tau={tau}, form={form}, source={case.source}"
             f"{', Neumann on ' + '/'.join(case.neumann) if case.neumann else ''}"
             f"{', tensor D-bar' if hasattr(case.D, 'shape') else ''}.").strip()
    result = StudyResult(study=name, equation="stabilizedmassbal", levels=out,
                         expected_order=expected, tolerance=tolerance,
                         finest_cap=caps, refine="h", notes=notes,
                         provenance=study_provenance(
                             study=name, regime=regime,
                             parameters={**case_parameters(case), "form": form},
                             discretisation={"geometry": geometry, "order": order,
                                             "element": f"P{order} Lagrange",
                                             "levels": list(levels),
                                             "levels_are": "elements per direction",
                                             "mesh": MESHES[geometry],
                                             "domain": DOMAINS[geometry], "time": "steady",
                                             "stabilisation": f"SUPG, tau {tau}"},
                             solver=_solver_settings(prob)),
                         units=study_units(geometry, SOLUTE_UNITS, out[0].errors))
    if not ok_side:
        result.passed = False
    return result


# --------------------------------------------------------------------------- time


def temporal_case(order: int, D: float = 0.05, geometry: str = "1d") -> Case:
    """rho = X(x) T(t) with X in the finite-element space (degree <= ``order`` per
    coordinate): Galerkin orthogonality removes the space error."""
    Tt = 1 + sp.sin(4 * T) / 2
    if geometry == "1d":
        x = X1
        Xs = 1 + x / 2 if order == 1 else 1 + x - x**2 / 2
        return Case("1d", Xs * Tt, (sp.Rational(1, 2),), 2 + x / 2, D, source="first-order")
    if geometry == "axisymmetric":
        Xs = 1 + R**2 / 2 + Z / 2 if order == 2 else 1 + Z / 2 + R * Z / 4
        return Case("axisymmetric", Xs * Tt, (R * (1 - R) / 2, sp.Rational(1, 2)),
                    2 + Z / 2, D, source="first-order")
    if geometry == "3d":
        x, y, z = X3
        Xs = 1 + x / 2 + y * z / 4 if order == 1 else 1 + x**2 / 2 + y * z / 4
        return Case("3d", Xs * Tt, (sp.Rational(1, 2), sp.Rational(1, 4), 0), 2 + x / 2, D,
                    source="first-order")
    raise ValueError(f"geometry {geometry!r}")


def _time_caps(case: Case, space, *, order_in_time: int, t_end: float, dt: float) -> dict:
    """A-priori cap on the finest temporal error (:func:`verification.convergence.
    truncation_caps`): QUASI_OPTIMALITY x t_end x dt^p x max_t ||d^(p+1) rho / dt^(p+1)||,
    in L2 and H1, sampled at 41 times."""
    d = sp.diff(case.rho_s, T, order_in_time + 1)
    f = ms.lambdify(d, case.geometry)
    g = ms.lambdify_vector(ms.grad(d, case.geometry), case.geometry)

    def norms(t: float) -> dict:
        gv = g(space.x, t)
        return {"L2": space.integrate(f(space.x, t) ** 2) ** 0.5,
                "H1": space.integrate(np.einsum("ieq,ieq->eq", gv, gv)) ** 0.5}

    return truncation_caps(norms, t_end=t_end, dt=dt, order=order_in_time,
                           factor=QUASI_OPTIMALITY)


def temporal_study(name: str, scheme: str, steps, *, order: int = 2, n_elements: int = 8,
                   geometry: str = "1d", t_end: float = 1.0, tau: str = "tezduyar",
                   problem_cls=so.SoluteProblem, expected: float | None = None) -> StudyResult:
    case = temporal_case(order, geometry=geometry)
    man, src = compile_case(case, "standard")
    space = make_space(geometry, order, n_elements)
    out = []
    for n_steps in steps:
        t0 = time.perf_counter()
        dt = t_end / n_steps
        prob = build_problem(man, space, src, tau=tau, problem_cls=problem_cls)
        u0 = man.exact(space.basis.doflocs, 0.0)
        mar = prob.march(u0, t0=0.0, dt=dt, n_steps=n_steps, scheme=scheme)
        err = errors_at(prob, mar.u, man, t_end, dt)
        err = {k: v for k, v in err.items() if k in ("L2", "H1")}
        out.append(Level(h=mesh_size(space.basis.mesh), dt=dt, dofs=space.ndofs, errors=err,
                         wall_s=time.perf_counter() - t0))
    p = {"be": 1.0, "bdf2": 2.0}[scheme] if expected is None else expected
    caps = _time_caps(case, space, order_in_time=round(p), t_end=t_end,
                      dt=t_end / max(steps))
    # 0.15: a three-level fit of a smooth problem at these dt is within 0.1 of the
    # asymptotic order (BDF2 started by one BE step keeps order 2)
    return StudyResult(study=name, equation="stabilizedmassbal", levels=out,
                       expected_order={"L2": p, "H1": p}, tolerance={"L2": 0.15, "H1": 0.15},
                       finest_cap=caps, refine="dt",
                       notes=f"{geometry}, P{order}, {n_elements} elements per direction, exact"
                             f" solution in the space; scheme={scheme}, tau={tau}",
                       provenance=study_provenance(
                           study=name,
                           parameters={**case_parameters(case), "form": "standard"},
                           discretisation={"geometry": geometry, "order": order,
                                           "element": f"P{order} Lagrange",
                                           "n_elements": n_elements,
                                           "mesh": MESHES[geometry],
                                           "domain": DOMAINS[geometry], "scheme": scheme,
                                           "steps": list(steps), "t_end": t_end,
                                           "dt": [t_end / n for n in steps],
                                           "stabilisation": f"SUPG, tau {tau}"},
                           solver=_solver_settings(prob)),
                       units=study_units(geometry, SOLUTE_UNITS, out[0].errors,
                                         refine="dt"))


# ------------------------------------------- the original and the standard form (R10)


def forms_case(holds: bool) -> Case:
    """1D data for comparing (massbalcurrsol) and (morestdform). ``holds=False``: a fluid
    source pi^f = div m^f = 1 kg/m^3/s with steady rho^f (div m^f + rho^f div v = 1 != 0);
    ``holds=True``: the same m^f with div v = -div m^f / rho^f, so (incomprimpl) holds but
    every term of the defect is non-zero."""
    x = X1
    rho_f = 2 + sp.sin(x)
    m_f = (1 + x,)
    div_v = -1 / rho_f if holds else 0
    return Case("1d", 1 + sp.Rational(1, 2) * sp.sin(2 * sp.pi * x) + x / 4, m_f, rho_f, 1.0,
                source="first-order", div_v=div_v)


def forms_comparison(holds: bool, levels=(8, 16, 32, 64, 128), order: int = 1) -> dict:
    """Solve the same manufactured problem (forcing from the original form, i.e. the
    physics) with both forms; return the errors, fitted L2 orders and their difference."""
    case = forms_case(holds)
    out = {"holds": holds, "levels": list(levels), "order": order}
    sols = {}
    for form in ("original", "standard"):
        man, src = compile_case(case, form=form, forcing_form="original")
        errs, hs, us = [], [], []
        for n in levels:
            space = make_space("1d", order, n)
            prob = build_problem(man, space, src, tau="tezduyar")
            u, _ = prob.solve_steady(np.ones(space.ndofs))
            errs.append(errors_at(prob, u, man, 0.0))
            hs.append(mesh_size(space.basis.mesh))
            us.append((space, u))
        from verification.convergence import fitted_order
        out[form] = {"L2": [e["L2"] for e in errs], "H1": [e["H1"] for e in errs],
                     "L2_order": fitted_order(hs, [e["L2"] for e in errs])}
        sols[form] = us
    out["h"] = hs
    diff = []
    for (space, uo), (_, us_) in zip(sols["original"], sols["standard"]):
        diff.append(space.integrate((space.interpolate(uo - us_)[0]) ** 2) ** 0.5)
    out["difference_L2"] = diff
    # size of the term the standard form drops: (rho^s / rho^f)(div m^f + rho^f div v)
    man, _ = compile_case(case, form="original")
    space = make_space("1d", order, levels[-1])
    defect = (man.exact(space.x) / man.rho_f(space.x)
              * (man.div_m_f(space.x) + man.rho_f(space.x) * man.div_v(space.x)))
    out["dropped_term_L2"] = space.integrate(defect**2) ** 0.5
    return out


def transient_forms_comparison(n: int = 32, n_steps: int = 40, t_end: float = 1.0) -> dict:
    """Non-steady rho^f without fluid source: rho^f = 2 + x t / 2, m^f = 1 - x^2/4 so that
    d rho^f/dt + div m^f = 0 (fluid balance with pi^f = 0, v = 0) but d rho^f/dt != 0:
    (incomprimpl) fails. Forcing from the original form; both forms by P2 + BDF2."""
    x = X1
    case = Case("1d", (1 + x / 2 + x**2 / 4) * (1 + T / 2), (1 - x**2 / 4,), 2 + x * T / 2,
                0.1, source="first-order")
    res = {}
    for form in ("original", "standard"):
        man, src = compile_case(case, form=form, forcing_form="original")
        space = make_space("1d", 2, n)
        prob = build_problem(man, space, src, tau="tezduyar", time_dependent=True)
        mar = prob.march(man.exact(space.basis.doflocs, 0.0), t0=0.0, dt=t_end / n_steps,
                         n_steps=n_steps, scheme="bdf2")
        res[form] = errors_at(prob, mar.u, man, t_end, t_end / n_steps)["L2"]
    return res


# --------------------------------------------------------------------------- extremes


PECLETS = tuple(float(10.0**k) for k in range(-3, 7))


def smear_width(x: np.ndarray, u: np.ndarray, lo: float = 0.1, hi: float = 0.9) -> float:
    """Width of a rising layer: from the last point with u <= lo to the first point after
    it with u >= hi (linear interpolation between samples)."""
    below = np.nonzero(u <= lo)[0]
    i = below[-1] if below.size else 0
    above = np.nonzero(u[i:] >= hi)[0]
    if above.size == 0:
        return float("nan")
    j = i + above[0]

    def cross(k, level):
        if k + 1 >= u.size or u[k + 1] == u[k]:
            return x[k]
        return x[k] + (level - u[k]) * (x[k + 1] - x[k]) / (u[k + 1] - u[k])

    x_lo = cross(i, lo)
    x_hi = cross(j - 1, hi) if j > 0 else x[j]
    return float(x_hi - x_lo)


def boundary_layer_extremes(*, n: int = 32, order: int = 1,
                            peclets=PECLETS,
                            taus=("none", "brooks-hughes", "tezduyar")) -> list[dict]:
    """-D u'' + a u' = 0 on (0, 1), u(0) = 0, u(1) = 1, a = 1, D = 1/Pe; exact
    u = (exp(Pe (x - 1)) - exp(-Pe)) / (1 - exp(-Pe)). Over/undershoot beyond [0, 1] and
    the 10-90 % smear width, sampled at 40 points per element."""
    rows = []
    xs = np.linspace(0.0, 1.0, 40 * n + 1)
    for Pe in peclets:
        D = 1.0 / Pe
        exact = (np.exp(Pe * (xs - 1)) - np.exp(-Pe)) / (1 - np.exp(-Pe))
        for tau in taus:
            space = make_space("1d", order, n)
            fl = so.uniform_flow(space.dx.shape, 1, velocity=[1.0])
            left = int(np.argmin(space.basis.doflocs[0]))
            right = int(np.argmax(space.basis.doflocs[0]))
            prob = so.SoluteProblem(space=space, D=D, fluid=lambda t, fl=fl: fl,
                                    dirichlet_dofs=[left, right],
                                    dirichlet_values=lambda t: np.array([0.0, 1.0]),
                                    tau=tau, check_sign=False)
            u, _ = prob.solve_steady()
            uh = space.basis.probes(xs[None]) @ u
            rows.append({"Pe": Pe, "Pe_h": Pe / (2 * n), "tau": tau, "order": order, "n": n,
                         "overshoot": float(max(0.0, uh.max() - 1.0)),
                         "undershoot": float(max(0.0, -uh.min())),
                         "nodal_undershoot": float(max(0.0, -u.min())),
                         "max_error": float(np.max(np.abs(uh - exact))),
                         "smear_width": smear_width(xs, uh),
                         "exact_smear_width": smear_width(xs, exact)})
    return rows


MONOTONICITY_PE_H = (0.5, 1.0, 1.25, 1.5, 1.75, 2.0, 3.0, 5.0, 10.0, 15.0, 20.0, 50.0, 100.0,
                     1e3, 1e4)


def supg_monotonicity(*, n: int = 32, pe_h=MONOTONICITY_PE_H) -> list[dict]:
    """Report (register R51): over/undershoot of SUPG (Brooks-Hughes and Tezduyar tau) for
    P1 and P2 on the boundary-layer problem of :func:`boundary_layer_extremes` against the
    element Peclet number Pe_h = |a| h / (2 D), h the element length (P2: nodal spacing
    h / 2), sampled at 40 points per element and at the nodes."""
    rows = []
    for order in (1, 2):
        rows += boundary_layer_extremes(n=n, order=order, peclets=tuple(2 * n * p for p in pe_h),
                                        taus=("brooks-hughes", "tezduyar"))
    return rows


def time_step_extremes(*, n: int = 32, Pe: float = 1e4,
                       dts=(1e-8, 1e-6, 1e-3, 1.0, 1e8)) -> list[dict]:
    """One BE step of the boundary-layer problem from u = 0 (u(1) = 1): tau against dt/2,
    the over/undershoot, and the distance to the steady solution."""
    rows = []
    for tau_kind in ("none", "tezduyar", "brooks-hughes"):
        space = make_space("1d", 1, n)
        fl = so.uniform_flow(space.dx.shape, 1, velocity=[1.0])
        prob = so.SoluteProblem(space=space, D=1.0 / Pe, fluid=lambda t, fl=fl: fl,
                                dirichlet_dofs=[0, n],
                                dirichlet_values=lambda t: np.array([0.0, 1.0]),
                                tau=tau_kind, check_sign=False)
        steady, _ = prob.solve_steady()
        for dt in dts:
            u0 = np.zeros(space.ndofs)
            mar = prob.march(u0, t0=0.0, dt=dt, n_steps=1)
            tau = np.broadcast_to(prob.stabilisation(fl, dt), space.dx.shape)
            rows.append({"tau": tau_kind, "dt": dt, "tau_over_half_dt": float(tau.max() / (dt / 2)),
                         "min": float(mar.u.min()), "max": float(mar.u.max()),
                         "distance_to_steady": float(np.max(np.abs(mar.u - steady)))})
    return rows


# --------------------------------------------------------------------------- registry

_SPATIAL = {
    # name: (geometry, order, regime, quick levels, full levels, caps)
    "solute-1d-p1-diffusive": ("1d", 1, "diffusive", (8, 16, 32, 64), (8, 16, 32, 64, 128, 256)),
    "solute-1d-p2-diffusive": ("1d", 2, "diffusive", (4, 8, 16, 32), (4, 8, 16, 32, 64, 128)),
    "solute-1d-p1-advective": ("1d", 1, "advective", (8, 16, 32, 64), (8, 16, 32, 64, 128, 256)),
    "solute-1d-p2-advective": ("1d", 2, "advective", (4, 8, 16, 32), (4, 8, 16, 32, 64, 128)),
    "solute-axi-p1-diffusive": ("axisymmetric", 1, "diffusive", (4, 8, 16), (4, 8, 16, 32, 64)),
    "solute-axi-p2-diffusive": ("axisymmetric", 2, "diffusive", (2, 4, 8), (2, 4, 8, 16, 32)),
    "solute-axi-p1-advective": ("axisymmetric", 1, "advective", (8, 16, 32),
                                (4, 8, 16, 32, 64, 128)),
    "solute-axi-p2-advective": ("axisymmetric", 2, "advective", (16, 32, 64),
                                (2, 4, 8, 16, 32, 64)),
    "solute-3d-p1-diffusive": ("3d", 1, "diffusive", (2, 4, 8), (2, 4, 8, 16)),
    "solute-3d-p2-diffusive": ("3d", 2, "diffusive", (1, 2, 4), (1, 2, 4, 8)),
    "solute-3d-p1-advective": ("3d", 1, "advective", (2, 4, 8), (2, 4, 8, 16)),
    "solute-3d-p2-advective": ("3d", 2, "advective", (2, 4, 8), (1, 2, 4, 8)),
    # transitional: the same Pe_h span in quick and full form (full: ratio ~ sqrt 2)
    "solute-1d-p1-transitional": ("1d", 1, "transitional", (8, 16, 32, 64),
                                  (8, 11, 16, 23, 32, 45, 64)),
    "solute-1d-p2-transitional": ("1d", 2, "transitional", (4, 8, 16, 32),
                                  (4, 6, 8, 11, 16, 23, 32)),
    "solute-axi-p1-transitional": ("axisymmetric", 1, "transitional", (4, 8, 16, 32),
                                   (4, 6, 8, 11, 16, 23, 32)),
    "solute-axi-p2-transitional": ("axisymmetric", 2, "transitional", (2, 4, 8, 16),
                                   (2, 3, 4, 6, 8, 11, 16)),
    "solute-3d-p1-transitional": ("3d", 1, "transitional", (2, 4, 8, 16),
                                  (2, 3, 4, 6, 8, 11, 16)),
    # 3D P2: n = 12 in the quick form too (the fit is over 4, 8, 12), the level on which
    # Pe_h ~ 1 and the dropped SUPG Hessian term is seen (TRANSITIONAL_D); ~11 s
    "solute-3d-p2-transitional": ("3d", 2, "transitional", (2, 4, 8, 12),
                                  (2, 3, 4, 6, 8, 12)),
}
# the Pe_h range each transitional study spans over its quick levels and over its full
# levels (the same), as printed in its notes
TRANSITIONAL_PE = {"solute-1d-p1-transitional": ((0.28, 3.1), (0.28, 3.1)),
                   "solute-1d-p2-transitional": ((0.28, 3.1), (0.28, 3.1)),
                   "solute-axi-p1-transitional": ((0.26, 3.0), (0.26, 3.0)),
                   "solute-axi-p2-transitional": ((0.26, 3.0), (0.26, 3.0)),
                   "solute-3d-p1-transitional": ((0.21, 2.7), (0.21, 2.7)),
                   "solute-3d-p2-transitional": ((0.68, 6.7), (0.68, 6.7))}
# quick forms too slow for the default test suite (> 5 s each): run behind `slow`. Not
# solute-3d-p2-transitional (~11 s): its n = 12 level is what lets the default suite see a
# dropped SUPG Hessian term in 3D (test_supg_regimes.py), within a 30 s budget per study
SLOW_QUICK = ("solute-3d-p2-advective",)


def _register_spatial(name, spec):
    geometry, order, regime, quick_levels, full_levels = spec
    if regime == "transitional":
        (lo, hi), (lo_full, hi_full) = TRANSITIONAL_PE[name]
        span = f"Pe_h {lo:g}..{hi:g} over the levels" + (
            "" if (lo, hi) == (lo_full, hi_full) else f" ({lo_full:g}..{hi_full:g} full)")
        what = (f"{span}, D = "
                f"{TRANSITIONAL_D[(geometry, order)]:g}; asserted: L2 in [k+1/2, k+1], "
                "H1/SUPG in [k, k+1/2]")
        notes = TRANSITIONAL_NOTES
    else:
        what = f"Pe_h {'< 1' if regime == 'diffusive' else '> 1'} on every grid"
        notes = ""

    @register_study(name, "stabilizedmassbal",
                    f"steady MMS, {geometry}, P{order}, {regime} ({what}), "
                    "SUPG (Tezduyar tau)")
    def run(quick: bool = True) -> StudyResult:
        return spatial_study(name, geometry, order, regime,
                             quick_levels if quick else full_levels, notes=notes)

    return run


SPATIAL_RUNS = {name: _register_spatial(name, spec) for name, spec in _SPATIAL.items()}

_VARIANTS = {
    # name: (case factory, geometry, order, regime, quick levels, full levels)
    "solute-axi-p1-tensor-diffusive": (lambda: tensor_case("diffusive"), "axisymmetric", 1,
                                       "diffusive", (4, 8, 16), (4, 8, 16, 32, 64)),
    "solute-axi-p2-tensor-diffusive": (lambda: tensor_case("diffusive"), "axisymmetric", 2,
                                       "diffusive", (2, 4, 8), (2, 4, 8, 16, 32)),
    "solute-axi-p1-tensor-advective": (lambda: tensor_case("advective"), "axisymmetric", 1,
                                       "advective", (8, 16, 32), (8, 16, 32, 64, 128)),
    "solute-axi-p2-tensor-advective": (lambda: tensor_case("advective"), "axisymmetric", 2,
                                       "advective", (8, 16, 32), (4, 8, 16, 32, 64)),
    "solute-1d-p1-neumann": (lambda: neumann_case("1d"), "1d", 1, "diffusive",
                             (8, 16, 32, 64), (8, 16, 32, 64, 128, 256)),
    "solute-1d-p2-neumann": (lambda: neumann_case("1d"), "1d", 2, "diffusive",
                             (4, 8, 16, 32), (4, 8, 16, 32, 64, 128)),
    "solute-axi-p1-neumann": (lambda: neumann_case("axisymmetric"), "axisymmetric", 1,
                              "diffusive", (4, 8, 16), (4, 8, 16, 32, 64)),
    "solute-axi-p2-neumann": (lambda: neumann_case("axisymmetric"), "axisymmetric", 2,
                              "diffusive", (2, 4, 8), (2, 4, 8, 16, 32)),
}


def _register_variant(name, spec):
    factory, geometry, order, regime, quick_levels, full_levels = spec
    what = "tensor D-bar = (R theta/M_s) F D^s F^T" if "tensor" in name else \
        "Neumann flux data h = n . D grad rho"
    equation = "morestdform" if "tensor" in name else "stabilizedmassbal"

    @register_study(name, equation,
                    f"steady MMS, {geometry}, P{order}, {regime}, {what}, SUPG (Tezduyar tau)")
    def run(quick: bool = True) -> StudyResult:
        return spatial_study(name, geometry, order, regime,
                             quick_levels if quick else full_levels, case=factory())

    return run


VARIANT_RUNS = {name: _register_variant(name, spec) for name, spec in _VARIANTS.items()}

# The original (conservative) form (massbalcurrsol), which carries rho^s div v: the steady
# diffusive cases with a velocity of nonzero divergence (the standard form's studies do
# not see that term: the two forms differ in it, R10).
ORIGINAL_DIV_V = {"1d": sp.sin(X1) / 2, "axisymmetric": sp.cos(R) * Z / 4 + R / 5}

_ORIGINAL = {
    # name: (geometry, order, quick levels, full levels)
    "solute-1d-p1-original": ("1d", 1, (8, 16, 32, 64), (8, 16, 32, 64, 128, 256)),
    "solute-1d-p2-original": ("1d", 2, (4, 8, 16, 32), (4, 8, 16, 32, 64, 128)),
    "solute-axi-p1-original": ("axisymmetric", 1, (4, 8, 16), (4, 8, 16, 32, 64)),
}


def original_case(geometry: str) -> Case:
    """:func:`steady_case` (diffusive) with div v = ORIGINAL_DIV_V[geometry]."""
    import dataclasses

    return dataclasses.replace(steady_case(geometry, "diffusive"), div_v=ORIGINAL_DIV_V[geometry])


def _register_original(name, spec):
    geometry, order, quick_levels, full_levels = spec

    @register_study(name, "massbalcurrsol",
                    f"steady MMS, {geometry}, P{order}, diffusive, the original form "
                    f"(massbalcurrsol) with div v != 0, SUPG (Tezduyar tau)")
    def run(quick: bool = True) -> StudyResult:
        return spatial_study(name, geometry, order, "diffusive",
                             quick_levels if quick else full_levels, form="original",
                             case=original_case(geometry))

    return run


ORIGINAL_RUNS = {name: _register_original(name, spec) for name, spec in _ORIGINAL.items()}

_TEMPORAL = {
    # name: (scheme, geometry, order, n_elements, quick steps, full steps)
    "solute-1d-time-be": ("be", "1d", 2, 8, (10, 20, 40, 80), (10, 20, 40, 80, 160, 320)),
    "solute-1d-time-bdf2": ("bdf2", "1d", 2, 8, (10, 20, 40, 80), (10, 20, 40, 80, 160, 320)),
    "solute-1d-p1-time-bdf2": ("bdf2", "1d", 1, 8, (10, 20, 40, 80), (10, 20, 40, 80, 160, 320)),
    "solute-axi-time-be": ("be", "axisymmetric", 2, 3, (10, 20, 40, 80), (10, 20, 40, 80, 160)),
    "solute-axi-time-bdf2": ("bdf2", "axisymmetric", 2, 3, (10, 20, 40, 80), (10, 20, 40, 80, 160)),
    "solute-3d-time-bdf2": ("bdf2", "3d", 1, 2, (10, 20, 40, 80), (10, 20, 40, 80, 160)),
}


def _register_temporal(name, spec):
    scheme, geometry, order, n_el, quick_steps, full_steps = spec

    @register_study(name, "stabilizedmassbal",
                    f"{geometry} P{order} temporal MMS (space error removed), {scheme}, SUPG "
                    "(Tezduyar tau)")
    def run(quick: bool = True) -> StudyResult:
        return temporal_study(name, scheme, quick_steps if quick else full_steps, order=order,
                              n_elements=n_el, geometry=geometry)

    return run


TEMPORAL_RUNS = {name: _register_temporal(name, spec) for name, spec in _TEMPORAL.items()}


def main(argv=None) -> int:
    """Run every solute study in quick form and print the tables."""
    ok = True
    for run in (list(SPATIAL_RUNS.values()) + list(VARIANT_RUNS.values())
                + list(ORIGINAL_RUNS.values()) + list(TEMPORAL_RUNS.values())):
        r = run(True)
        print(r.table())
        ok &= r.passed
    for holds in (False, True):
        c = forms_comparison(holds)
        print(f"forms, (incomprimpl) {'holds' if holds else 'violated'}: "
              f"L2 order original {c['original']['L2_order']:.3f}, standard "
              f"{c['standard']['L2_order']:.3f}; finest L2 original {c['original']['L2'][-1]:.3e},"
              f" standard {c['standard']['L2'][-1]:.3e}; ||u_o - u_s|| = "
              + ", ".join(f"{d:.3e}" for d in c["difference_L2"])
              + f"; dropped term L2 {c['dropped_term_L2']:.3e}")
    print("transient forms (non-steady rho^f):", transient_forms_comparison())
    print(f"{'Pe':>8} {'Pe_h':>9} {'tau':>14} {'over':>10} {'under':>10} {'maxerr':>10} "
          f"{'smear':>8} {'exact':>8}")
    for order in (1, 2):
        for r in boundary_layer_extremes(order=order):
            print(f"{r['Pe']:8.0e} {r['Pe_h']:9.2e} {r['tau']:>12}P{order} {r['overshoot']:10.3e} "
                  f"{r['undershoot']:10.3e} {r['max_error']:10.3e} {r['smear_width']:8.4f} "
                  f"{r['exact_smear_width']:8.4f}")
    print("SUPG monotonicity (R51): undershoot sampled / at nodes, 32 elements")
    print(f"{'Pe_h':>8} {'P1 BH':>10} {'P1 TO':>10} {'P2 BH':>19} {'P2 TO':>19}")
    rows = supg_monotonicity()
    for peh in MONOTONICITY_PE_H:
        sel = {(r["order"], r["tau"]): r for r in rows if np.isclose(r["Pe_h"], peh)}
        cells = [f"{sel[(1, t)]['undershoot']:10.2e}" for t in ("brooks-hughes", "tezduyar")]
        cells += [f"{sel[(2, t)]['undershoot']:9.2e}/{sel[(2, t)]['nodal_undershoot']:9.2e}"
                  for t in ("brooks-hughes", "tezduyar")]
        print(f"{peh:8.3g} " + " ".join(cells))
    print(f"{'tau':>14} {'dt':>8} {'tau/(dt/2)':>11} {'min':>10} {'max':>10} {'|u-u_ss|':>10}")
    for r in time_step_extremes():
        print(f"{r['tau']:>14} {r['dt']:8.0e} {r['tau_over_half_dt']:11.4e} {r['min']:10.3e} "
              f"{r['max']:10.3e} {r['distance_to_steady']:10.3e}")
    return 0 if ok else 1


if __name__ == "__main__":
    raise SystemExit(main())
