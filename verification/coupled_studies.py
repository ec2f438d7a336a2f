"""Order-of-accuracy studies of the coupled mechanics-fluid problem (``reference.coupling``).

Manufactured solution ``mms.coupled.manufactured_coupled`` (u, rho0^f, p manufactured
together): every coupling term is active at once -- growth from the collagen
concentrations (rho0_c / rho0_c_ini = 1 + 0.15 z^2 x in the WLC law), saturation
(J^* = J rho0_f_sat / rho0^f), the fluid stress in the momentum balance
``(linearmombalance)`` (upper bound: P^f = J h(J^*) F^-T of ``(Pf)`` with ``(cavitation)``;
lower bound: the pressure term of ``(equalpr)``), the deformation in the flux
M^f = D^f J GRAD p of ``(fluidflux)`` and the mechanics in the driving stress p (both
bounds), and the first-order sink Pi^f = -k_f (rho0^f - rho0_f_ini) of ``(massbalance1)``
(k_f = 0.5 1/s: ~ 20-40 kg/m^3/s, of the size of the flux term). The exact fields are
imposed on the whole boundary (u, rho0^f, p). Upper bound: the kink of p on the plane
z = 1/2 (``(cavitation)``) is a face of every mesh (n even), and its flux jump
f_Gamma = [[M^f . n]] is supplied on those interior facets through
``CoupledProblem.fluid_supply`` (:func:`interface_supply`, measure R dA axisymmetric).

Space studies (``coupled-{axi,3d}-q{k}-{lower,upper}``) are steady: the BE residual with
dt = inf, so the rate term a_0 (rho0^f - rho0^f_n) / dt vanishes and the forcing is
f_f = DIV M^f - Pi^f (``time_dependent=False``). The steady balance makes the flux decide
the solution -- one short step (the previous form of this study, dt = 1e-4 s) left the
fluid content at its initial interpolant and could not see a 10 % error in D^f. In the
upper bound the fluid balance is an elliptic equation for p on the compressed side, so
D^f and J act on p directly; in the lower bound p = tr(sigma^c)/3 does not depend on the
flux, and D^f and J act on rho0^f only (through k_f (rho0^f - rho0_f_ini) = f_f + DIV M^f).

Norms (measure R dR dZ when axisymmetric): ||u - u_h||_L2, |u - u_h|_H1, the same for p,
and for rho0^f the weak norm ``rho_w`` = (sum_m (rho0^f_h - rho0^f, phi_m)^2)^(1/2) over the
four modes phi_m = sin(i pi (x - 1/2)) sin(j pi z) (sin(pi (y - 1/2)) in 3D), i, j in {1, 2}
(kg, per radian axisymmetric). Why weak: the steady rho0^f is the discrete divergence of
the projected stress, rho0^f_h = rho0_f_ini + M^-1 (F + A p_h) / k_f (M the consistent mass
matrix, A the flux form), and M^-1 A of the projection's error tail (sign-alternating,
next to the Dirichlet boundary and, upper bound, on the cavitated side of the interface,
where p_h = 0 does not hold exactly) is large in a layer of width h: measured rho_L2 rates
0.14, 0.38, 0.48, 0.50 (lower, n = 4..64) and 1.61, 0.97, 0.87, 1.38 (upper), rho_H1 not
converging. That is a property of the discrete formulation (the stress made continuous by
a consistent-mass L2 projection, section ``numericalimplementation``: "mixed methods ... for
stress gradient driven fluxes"), not a coding error; both norms are reported, not
asserted. Tested against smooth functions that vanish on the boundary the layer cancels:
(rho_h - rho, phi) = (rho_h - rho, phi - I_h phi) + a(p_h - p, I_h phi) / k_f + ..., of
order h^(k+1) for Q_k (duality; Q1: 2). Q2 is asserted on u and p only: its rho_w rates
4.02, 3.69, 2.62 (upper, n = 4..32) are not in an asymptotic range.

Expected orders (theory): Q1 L2 2 / H1 1, Q2 L2 3 / H1 2 (u and p; Q1 rho_w 2). Q1 uses
F-bar, Q2 the plain formulation (F-bar Q2 is pre-asymptotic on affordable meshes,
``verification.mechanics_studies``). Tolerance 0.25 (three-level fits on these meshes
scatter by ~0.1); finest-level caps 10 x the nodal interpolant's error in the same norm
(:func:`verification.convergence.interpolant_caps`, Cea-type quasi-optimality).

Transient space study (``coupled-axi-q1-upper-transient``): the steady studies leave the
rate term out, so the time-dependent upper bound (g = 1 + t/2, q = 1 + 0.3 sin 2t, the rate
d rho0^f/dt ~ 20 kg/m^3/s rms) is marched with BDF2 (BE start) from the exact state at
t = 0 to T = 0.5 s with a fixed dt = T/16 (quick; T/64 full) on refined meshes, errors
against the exact fields at T, norms, orders and caps as the Q1 space studies. The time
error is far below the spatial one: BDF2 at T/16 on n = 8 is 1.4e-2 Pa in p_L2 (the time
study below), against the spatial 0.96 Pa on n = 16.

Time studies (``coupled-axi-q1-upper-{be,bdf2}``): the same problem, axisymmetric Q1 n = 8,
marched to T with ``reference.coupling.march`` (monolithic Newton) at T/4, T/8, T/16
(quick). The error is measured against a dt -> 0 solution *on the same mesh* (Richardson
extrapolation of BDF2 at T/32 and T/64, error O(dt^3)), not against the exact fields: the
time error of u is ~ 1e-6 (the displacement sees the time error of rho0^f only through
P^f), below the spatial error of any affordable mesh (Q2 n = 16: 1.5e-6), so no mesh makes
the exact-solution error a time error for every field. The same-mesh reference removes
the spatial error exactly; it is the same code's dt -> 0 limit, so these studies are blind
to an error in a law that is consistent in time (a 10 % error in D^f, or in the rate
itself: the transient study above sees those) and see the time discretisation only. The
negative controls compute the reference with the unmutated problem and pass it in.
Expected 1 (BE), 2 (BDF2, BE start) for every field; tolerance 0.15 (smooth in time). Caps:
rho0^f and p, the a-priori global truncation bound 10 T dt^p max_t ||d^(p+1) y/dt^(p+1)||
of the exact fields (:func:`verification.convergence.truncation_caps`, derivatives by
central differences in t of the compiled fields, step 1e-2 s); u, whose own (p+1)-th
derivative vanishes (u = g(t) u_0, g linear), the response of the momentum balance to that
rho0^f error: |du|_H1 <= ||dP/drho0^f||_inf ||drho0^f||_L2 / K_c with K_c the network's
bulk modulus (register R1) as its stiffness and ||du||_L2 <= |du|_H1 / pi (Friedrichs in z,
width 1 m). These caps are loose (measured errors 60-1200 x below them); the orders are
the test.

Solver: :func:`newton_options`. Records: :func:`case_parameters`, :func:`discretisation`,
:func:`solver_settings` (``StudyResult.provenance``) and :data:`FIELD_UNITS`
(``StudyResult.units``).

Names: ``coupled-axi-q1-lower``, ``coupled-axi-q1-upper``, ``coupled-axi-q2-upper``,
``coupled-3d-q1-upper``, ``coupled-axi-q1-upper-transient``, ``coupled-axi-q1-upper-be``,
``coupled-axi-q1-upper-bdf2``.
"""

from __future__ import annotations

import functools
import inspect
import time

import numpy as np
import sympy as sp
import skfem

from mms.coupled import manufactured_coupled
from reference.coupling.march import march
from reference.coupling.problem import NETWORK_BULK_MODULUS, Constraint, CoupledProblem
from reference.coupling.solvers import monolithic, solve_step
from reference.coupling.state import BlockLayout
from reference.fem.field import StepContext
from reference.fem.newton import NewtonError
from reference.fem.spaces import box_mesh, element_for, rectangle_mesh
from reference.mechanics import TissueModel, WLCCollagen
from verification.convergence import (
    Level,
    StudyResult,
    interpolant_caps,
    register_study,
    study_provenance,
    study_units,
    truncation_caps,
)
from verification.mechanics_studies import NETWORK_KEYS, _numeric_field
from verification.provenance import settings_of

K_F = 0.5               # 1/s, sink rate (module docstring)
FORMULATION = {1: "fbar", 2: "plain"}
SPACE_LEVELS = {        # (geometry, order): (quick, full) elements per side, even (z = 1/2)
    ("axisymmetric", 1): ([4, 8, 16], [4, 8, 16, 32, 64]),
    ("axisymmetric", 2): ([4, 8, 16], [4, 8, 16, 32]),
    ("3d", 1): ([2, 4, 8], [2, 4, 8, 16]),
}
ORDER_TOL = 0.25        # as the mechanics studies: coarse three-level fits scatter ~0.1-0.2
MODES = ((1, 1), (1, 2), (2, 1), (2, 2))

TIME_T_END = 0.5        # s
TIME_MESH = 8           # axisymmetric Q1, elements per side
TIME_STEPS = {"be": ([4, 8, 16], [4, 8, 16, 32, 64]), "bdf2": ([4, 8, 16], [4, 8, 16, 32])}
REFERENCE_STEPS = {True: 32, False: 128}   # quick / full: BDF2 at T/N and T/(2N), Richardson
TIME_TOL = 0.15         # smooth in time, fit over the finest three dts


class CoupledStudyError(RuntimeError):
    """A level of a coupled study did not converge (its study fails)."""


def newton_options(**extra) -> dict:
    """Options of the monolithic solver in every coupled study: Newton on every block with a
    backtracking line search, without the split safeguard where the solver offers one.
    From the exact state's interpolant the full steps converge in 2-4 iterations on every
    level (the line search never acts). The negative controls move the solution across the
    ``(cavitation)`` kink, where full steps 2-cycle (Q2, J dropped from the mobility, n = 8:
    coupled residual 8e-5 <-> 2e-2) and the safeguarded solver took 50 s without converging
    (Q2, n = 16); the line search converges there (8 iterations). The studies verify the
    discretisation: the discrete solution does not depend on the path Newton takes."""
    out = {"line_search": True}
    if "safeguard" in inspect.signature(monolithic).parameters:
        out["safeguard"] = None
    out.update(extra)
    return out


def solver_settings(**options) -> dict:
    """The monolithic solver's settings as the studies call it: its defaults (tolerances,
    iteration cap, linear solver) with :func:`newton_options` applied, for the records."""
    out = {"solver": "monolithic (reference.coupling.solvers.monolithic): Newton on the "
                     "full block Jacobian",
           "test": "each block's residual within rtol of the first coupled residual, or at "
                   "its round-off floor"}
    out.update(settings_of(monolithic, **newton_options(**options)))
    out.pop("fallback", None)                  # accepted by monolithic, ignored
    return out


FIELD_UNITS = {"u": "m", "p": "Pa", "rho": "kg/m^3", "s": "kg/m^3", "c": "kg/m^3"}
"""Units of the fields whose norms the coupled studies report (u_L2, p_H1, rho_w, ...):
displacement, fluid pressure, rho0^f, the solute rho^s and the collagen rho0^c."""


def case_parameters(case, **extra) -> dict:
    """The manufactured coupled problem's data for the records (sympy as text, SI)."""
    from reference.parameters import TENDON

    fields = {k: (float(v) if getattr(v, "is_number", False) else str(v))
              for k, v in case.fields.items()}
    exprs = {k: (str(v) if not isinstance(v, (list, tuple)) else [str(c) for c in v])
             for k, v in getattr(case, "exprs", {}).items() if k in ("u", "rho0_f", "p")}
    return {"fluid": case.fluid, "interface": getattr(case, "interface", None),
            "time_dependent": getattr(case, "time_dependent", None),
            "material": {"collagen": "WLC eight-chain (WLCCollagen())",
                         "network": {k: getattr(TENDON, k) for k in NETWORK_KEYS}},
            "fields": fields, "exact": exprs, "sink": "Pi^f = -k_f (rho0^f - rho0_f_ini)",
            "units": "SI: u m, p Pa, concentrations kg/m^3, D_f s, k_f 1/s", **extra}


def discretisation(geometry: str, order: int, levels, **extra) -> dict:
    return {"geometry": geometry, "order": order, "element": f"Q{order} Lagrange",
            "formulation": FORMULATION[order], "levels": list(levels),
            "levels_are": "elements per side (h = 1/n m)",
            "domain": ("[0.5, 1.5]^2 x [0, 1] m, box_mesh(n)" if geometry == "3d" else
                       "(R, Z) in [0.5, 1.5] x [0, 1] m, rectangle_mesh(n, n) (measure "
                       "R dR dZ)"),
            "boundary": "exact u, rho0^f, p on the whole boundary",
            "quadrature_of_the_errors": "2 order + 3", **extra}


# --------------------------------------------------------------------------- problems

def mesh_for(geometry: str, n: int):
    """n elements per side: R in [0.5, 1.5], Z in [0, 1]; or [0.5, 1.5]^2 x [0, 1]."""
    if geometry == "3d":
        return box_mesh(n, origin=(0.5, 0.5, 0.0))
    return rectangle_mesh(n, n, x0=0.5)


def case_for(geometry: str, fluid: str, *, time_dependent: bool = False):
    """The manufactured problem of the studies (cached by ``manufactured_coupled``)."""
    # the keywords of tests/mms/test_coupled_mms.py (kappa_f = KAPPA_F_MMS by default), so
    # that one process builds each case once
    return manufactured_coupled(geometry, fluid, k_f=K_F, time_dependent=time_dependent)


def interface_supply(basis, case, *, intorder: int = 7, factor=None):
    """t -> int_Gamma f_Gamma w dA (kg/s; dA times R axisymmetric), Gamma the facets z = 1/2.

    f_Gamma = [[M^f . n]] (``mms.coupled``): the distributional part of DIV M^f where p of
    ``(cavitation)`` has its kink; times ``factor(X, t)`` if given (the solute's advective
    flux (J rho^s / rho0^f) M^f jumps by that factor times the fluid's jump). One assembly
    per time (cached)."""
    mesh = basis.mesh
    zi = mesh.p.shape[0] - 1
    facets = mesh.facets_satisfying(lambda x: np.isclose(x[zi], 0.5))
    if len(facets) == 0:
        raise ValueError("no mesh facet on the interface z = 1/2 (use an even n)")
    fb = skfem.FacetBasis(mesh, basis.elem, facets=facets, intorder=intorder)
    axi = case.geometry == "axisymmetric"

    @functools.lru_cache(maxsize=8)
    def at(t: float) -> np.ndarray:
        @skfem.LinearForm
        def source(w, d):
            f = case.interface_source(d.x, t) * (1.0 if factor is None else factor(d.x, t))
            return f * w * (d.x[0] if axi else 1.0)
        return source.assemble(fb)

    return lambda t: at(float(t))


def build(case, n: int, *, order: int = 1, D_f=None, supply: bool = True,
          constraints=(), **options) -> CoupledProblem:
    """The coupled problem of ``case`` on the n-mesh (exact fields on the whole boundary).

    ``D_f``: the mobility passed to the problem (default the case's; negative controls pass
    a wrong one). ``supply``: the interface source (upper bound). ``constraints`` and
    ``options`` (e.g. ``solute=``, ``collagen=``): added to the problem's (the species
    studies). Given fields that depend on t (a growing collagen) take their t = 0 value
    (then ``rho0_c`` is an unknown and only its initial value is needed)."""
    mesh = mesh_for(case.geometry, n)
    X, T = case.symbols
    dim = len(X)
    fields = {k: _numeric_field(sp.sympify(case.fields[k]).subs(T, 0), X)
              for k in ("rho0_c", "rho0_c_ini", "rho0_f_sat")}
    model = TissueModel(WLCCollagen(), fluid=case.fluid, kappa_f=float(case.fields["kappa_f"]))
    lo, hi = mesh.p.min(axis=1), mesh.p.max(axis=1)

    def boundary(Xv):
        return np.any(np.isclose(Xv, lo[:, None]) | np.isclose(Xv, hi[:, None]), axis=0)

    cons = [Constraint("u", boundary, (lambda Xv, t, c=c: case.displacement(Xv, t)[c]), c)
            for c in range(dim)]
    cons += [Constraint("rho0_f", boundary, lambda Xv, t: case.rho0_f(Xv, t)),
             Constraint("p", boundary, lambda Xv, t: case.pressure(Xv, t))]
    cons += [c if not callable(c) else c(boundary) for c in constraints]
    k_f, rho_ini = float(case.fields["k_f"]), float(case.fields["rho0_f_ini"])

    def sink(rho, Xq, t):                      # Pi^f and dPi^f/drho0^f
        return -k_f * (rho - rho_ini), np.full_like(rho, -k_f)

    pb = CoupledProblem(mesh=mesh, geometry=case.geometry, order=order, model=model,
                        D_f=float(case.fields["D_f"]) if D_f is None else D_f,
                        fields=fields, constraints=cons,
                        body_force=lambda Xq, t: case.body_force(Xq, t),
                        fluid_forcing=lambda Xq, t: case.fluid_forcing(Xq, t),
                        fluid_source=sink, formulation=FORMULATION[order], **options)
    if supply and case.fluid == "upper":
        pb.fluid_supply = interface_supply(pb.asm.basis, case)
    return pb


def exact_state(pb, case, t: float) -> np.ndarray:
    """The nodal interpolant of the exact (u, rho0^f, p) at time t."""
    Xd = pb.asm.basis.doflocs
    return pb.layout.join({"u": case.displacement(Xd, t).T.ravel(),
                           "rho0_f": case.rho0_f(Xd, t), "p": case.pressure(Xd, t)})


def steady_solution(pb, case, **options) -> np.ndarray:
    """The steady discrete solution: one BE residual with dt = inf (rate term 0), Newton
    from the exact state's interpolant. Raises :class:`CoupledStudyError`."""
    x0 = exact_state(pb, case, 0.0)
    ctx = StepContext(t=0.0, dt=np.inf, scheme="be", step=1, history=(x0,))
    try:
        rec = solve_step("monolithic", pb, x0, ctx, **newton_options(**options))
    except NewtonError as exc:
        raise CoupledStudyError(f"steady coupled MMS did not converge ({case.geometry} "
                                f"Q{pb.order} {case.fluid}, {pb.asm.basis.N} nodes): "
                                f"{exc}") from exc
    if not rec.converged:
        raise CoupledStudyError(f"steady coupled MMS did not converge ({case.geometry} "
                                f"Q{pb.order} {case.fluid}, {pb.asm.basis.N} nodes): coupled "
                                f"residuals {[f'{r:.2e}' for r in rec.residuals]}")
    return rec.x


# --------------------------------------------------------------------------- norms

def _bases(mesh, order: int):
    q = 2 * order + 3            # two degrees above the solve's quadrature
    vb = skfem.Basis(mesh, skfem.ElementVector(element_for(mesh, order)), intorder=q)
    sb = skfem.Basis(mesh, element_for(mesh, order), intorder=q)
    X = np.asarray(sb.global_coordinates())
    dx = sb.dx * (X[0] if X.shape[0] == 2 else 1.0)   # axisymmetric meshes are 2D
    return vb, sb, X, dx


def _modes(X):
    out = []
    for i, j in MODES:
        phi = np.sin(i * np.pi * (X[0] - 0.5)) * np.sin(j * np.pi * X[-1])
        out.append(phi * (np.sin(np.pi * (X[1] - 0.5)) if X.shape[0] == 3 else 1.0))
    return out


def field_norms(mesh, order: int, layout, x, exact: dict) -> dict[str, float]:
    """u_L2, u_H1, p_L2, p_H1, rho_L2, rho_H1 and rho_w of x minus the exact fields.

    exact: {"u": (value, grad), "p": (...), "rho0_f": (...)} callables of X (dim, ...)."""
    vb, sb, X, dx = _bases(mesh, order)
    parts = layout.split(x)

    def l2(a):
        return float(np.sqrt(np.sum(a * dx)))

    out = {}
    uh = vb.interpolate(parts["u"])
    du, dg = np.asarray(uh) - exact["u"][0](X), uh.grad - exact["u"][1](X)
    out["u_L2"] = l2(np.einsum("i...,i...->...", du, du))
    out["u_H1"] = l2(np.einsum("ij...,ij...->...", dg, dg))
    for name, key in (("p", "p"), ("rho", "rho0_f")):
        fh = sb.interpolate(parts[key])
        d, g = np.asarray(fh) - exact[key][0](X), fh.grad - exact[key][1](X)
        out[f"{name}_L2"] = l2(d**2)
        out[f"{name}_H1"] = l2(np.einsum("i...,i...->...", g, g))
        if key == "rho0_f":
            out["rho_w"] = float(np.sqrt(sum(np.sum(d * phi * dx) ** 2 for phi in _modes(X))))
    return out


def exact_fields(case, t: float) -> dict:
    return {"u": (lambda X: case.displacement(X, t), lambda X: case.grad_displacement(X, t)),
            "p": (lambda X: case.pressure(X, t), lambda X: case.grad_pressure(X, t)),
            "rho0_f": (lambda X: case.rho0_f(X, t), lambda X: case.grad_rho0_f(X, t))}


def interpolant_errors(case, n: int, order: int, t: float = 0.0) -> dict[str, float]:
    """The norms of the nodal interpolant of the exact fields on the n-mesh."""
    mesh = mesh_for(case.geometry, n)
    Xd = skfem.Basis(mesh, element_for(mesh, order)).doflocs
    dim, m = Xd.shape
    lay = BlockLayout(("u", "rho0_f", "p"), (dim * m, m, m))
    x = lay.join({"u": case.displacement(Xd, t).T.ravel(), "rho0_f": case.rho0_f(Xd, t),
                  "p": case.pressure(Xd, t)})
    return field_norms(mesh, order, lay, x, exact_fields(case, t))


# --------------------------------------------------------------------------- space

def asserted_norms(order: int) -> dict[str, float]:
    """Expected orders (module docstring): u, p L2 k+1 / H1 k; Q1 also rho_w 2."""
    out = {"u_L2": order + 1.0, "u_H1": float(order), "p_L2": order + 1.0,
           "p_H1": float(order)}
    if order == 1:
        out["rho_w"] = 2.0
    return out


def space_result(name: str, levels, expected: dict, interp: dict, *, notes: str,
                 provenance: dict, geometry: str = "axisymmetric") -> StudyResult:
    """A space study's record: orders within ``ORDER_TOL``, finest errors capped by the
    interpolant's (``interpolant_caps``)."""
    return StudyResult(
        study=name, equation="massbalance1", levels=levels, expected_order=dict(expected),
        tolerance={k: ORDER_TOL for k in expected},
        finest_cap=interpolant_caps({k: interp[k] for k in expected}), refine="h",
        notes=notes, provenance=provenance,
        units=study_units(geometry, FIELD_UNITS, levels[0].errors))


def run_space_study(name: str, geometry: str, order: int, fluid: str, quick: bool, *,
                    levels=None, D_f=None, solver_options=None) -> StudyResult:
    """The steady study (module docstring); ``D_f`` and ``solver_options`` (passed to the
    monolithic solver, e.g. ``drop``) exist for the negative controls."""
    case = case_for(geometry, fluid)
    ns = levels or SPACE_LEVELS[(geometry, order)][0 if quick else 1]
    lv = []
    for n in ns:
        t0 = time.perf_counter()
        pb = build(case, n, order=order, D_f=D_f)
        x = steady_solution(pb, case, **(solver_options or {}))
        lv.append(Level(h=1.0 / n, dt=None, dofs=pb.layout.size,
                        errors=field_norms(pb.mesh, order, pb.layout, x, exact_fields(case, 0.0)),
                        wall_s=time.perf_counter() - t0))
    expected = asserted_norms(order)
    interp = interpolant_errors(case, max(ns), order)
    D = float(case.fields["D_f"]) if D_f is None else float(D_f)
    return space_result(
        name, lv, expected, interp,
        notes=(f"steady coupled u, rho0^f, p, {geometry} Q{order} {FORMULATION[order]}, "
               f"{fluid} bound, WLC with growth, M^f = D^f J GRAD p (D^f = {D:g} s), sink "
               f"k_f = {K_F:g} 1/s" + (", interface source on z = 1/2" if fluid == "upper"
                                        else "") + "; rho_L2, rho_H1 reported, not asserted"),
        provenance=study_provenance(
            parameters=case_parameters(case, D_f_solver=D),
            discretisation=discretisation(geometry, order, ns,
                                          time="steady: one BE residual with dt = inf"),
            solver=solver_settings(**(solver_options or {}))),
        geometry=geometry)


def _space(name: str, geometry: str, order: int, fluid: str, description: str):
    @register_study(name, "massbalance1", description)
    def run(quick: bool = True) -> StudyResult:
        return run_space_study(name, geometry, order, fluid, quick)
    return run


coupled_axi_q1_lower = _space("coupled-axi-q1-lower", "axisymmetric", 1, "lower",
                              "steady coupled u + rho0^f + p, lower bound, axisymmetric Q1")
coupled_axi_q1_upper = _space("coupled-axi-q1-upper", "axisymmetric", 1, "upper",
                              "steady coupled u + rho0^f + p, upper bound (interface source), "
                              "axisymmetric Q1")
coupled_axi_q2_upper = _space("coupled-axi-q2-upper", "axisymmetric", 2, "upper",
                              "steady coupled u + rho0^f + p, upper bound, axisymmetric Q2")
coupled_3d_q1_upper = _space("coupled-3d-q1-upper", "3d", 1, "upper",
                             "steady coupled u + rho0^f + p, upper bound, 3D Q1")


# --------------------------------------------------------------------------- time

def march_to(pb, case, steps: int, scheme: str, t_end: float = TIME_T_END,
             **options) -> np.ndarray:
    """The state at t_end after ``steps`` equal steps from the exact state at t = 0."""
    x0 = exact_state(pb, case, 0.0)
    try:
        run = march(pb, x0, np.linspace(0.0, t_end, steps + 1), scheme=scheme,
                    max_cuts=0, **newton_options(**options))
    except (RuntimeError, NewtonError) as exc:
        raise CoupledStudyError(f"{scheme} with {steps} steps: {exc}") from exc
    return run.states[-1]


@functools.lru_cache(maxsize=4)
def _reference(quick: bool) -> np.ndarray:
    case = case_for("axisymmetric", "upper", time_dependent=True)
    pb = build(case, TIME_MESH)
    N = REFERENCE_STEPS[quick]
    x1, x2 = march_to(pb, case, N, "bdf2"), march_to(pb, case, 2 * N, "bdf2")
    return x2 + (x2 - x1) / 3.0


def time_reference(quick: bool) -> np.ndarray:
    """The dt -> 0 state at T on the time studies' mesh: Richardson extrapolation of BDF2
    at T/N and T/(2N), N = ``REFERENCE_STEPS[quick]`` (cached; unmutated problem)."""
    return _reference(bool(quick)).copy()


def _time_caps(case, pb, order: int, dt: float) -> dict[str, float]:
    """A-priori caps of a time study (module docstring)."""
    dim = pb.dim
    h_t = 1e-2                                  # s, central differences in t

    def dt_k(f, k):
        c = {2: (1.0, -2.0, 1.0), 3: (-0.5, 1.0, 0.0, -1.0, 0.5)}[k]
        m = (len(c) - 1) // 2
        return lambda X, t: sum(ci * f(X, t + (i - m) * h_t) for i, ci in enumerate(c)) / h_t**k

    k = order + 1
    zero = {"u": (lambda X: np.zeros((dim,) + X.shape[1:]),
                  lambda X: np.zeros((dim, dim) + X.shape[1:]))}

    def norms(t):
        ex = dict(zero)
        ex["p"] = (lambda X: dt_k(case.pressure, k)(X, t),
                   lambda X: dt_k(case.grad_pressure, k)(X, t))
        ex["rho0_f"] = (lambda X: dt_k(case.rho0_f, k)(X, t),
                        lambda X: dt_k(case.grad_rho0_f, k)(X, t))
        e = field_norms(pb.mesh, 1, pb.layout, np.zeros(pb.layout.size), ex)
        return {n: e[n] for n in ("p_L2", "p_H1", "rho_L2", "rho_H1")}

    caps = truncation_caps(norms, t_end=TIME_T_END, dt=dt, order=order)
    # u: the momentum balance's response to the rho0^f error, ||dP/drho0^f||_inf / K_c
    vb, sb, X, dx = _bases(pb.mesh, 1)
    dPdr = 0.0
    for t in np.linspace(0.0, TIME_T_END, 11):
        G = np.moveaxis(case.grad_displacement(X, t), (0, 1), (-2, -1))
        F = np.zeros(G.shape[:-2] + (3, 3))
        F[..., :2, :2] = np.eye(2) + G
        F[..., 2, 2] = 1.0 + case.displacement(X, t)[0] / X[0]
        J = np.linalg.det(F)
        rho = case.rho0_f(X, t)
        J_star = J * float(case.fields["rho0_f_sat"]) / rho
        FiT = np.linalg.norm(np.linalg.inv(F), axis=(-2, -1))
        val = float(case.fields["kappa_f"]) * J * J_star / rho * FiT * (J_star <= 1.0)
        dPdr = max(dPdr, float(val.max()))
    caps["u_H1"] = dPdr / NETWORK_BULK_MODULUS * caps["rho_L2"]
    caps["u_L2"] = caps["u_H1"] / np.pi
    return caps


def run_time_study(name: str, scheme: str, quick: bool, *, steps=None, reference=None,
                   D_f=None, solver_options=None) -> StudyResult:
    """BE or BDF2 against the same-mesh dt -> 0 reference (module docstring).

    ``reference``: the reference state (default :func:`time_reference`); negative controls
    compute it before mutating the code. ``D_f``, ``solver_options``: as the space study."""
    case = case_for("axisymmetric", "upper", time_dependent=True)
    ref = time_reference(quick) if reference is None else reference
    Ns = steps or TIME_STEPS[scheme][0 if quick else 1]
    pb = build(case, TIME_MESH, D_f=D_f)
    parts = pb.layout.split(ref)
    vb, sb, _, _ = _bases(pb.mesh, 1)

    def interp(b, v):   # at the quadrature points of field_norms (the same bases)
        f = b.interpolate(v)
        return (lambda X: np.asarray(f)), (lambda X: f.grad)

    exact = {"u": interp(vb, parts["u"]), "p": interp(sb, parts["p"]),
             "rho0_f": interp(sb, parts["rho0_f"])}
    lv = []
    for N in Ns:
        t0 = time.perf_counter()
        x = march_to(pb, case, N, scheme, **(solver_options or {}))
        err = field_norms(pb.mesh, 1, pb.layout, x, exact)
        err.pop("rho_w")
        lv.append(Level(h=1.0 / TIME_MESH, dt=TIME_T_END / N, dofs=pb.layout.size, errors=err,
                        wall_s=time.perf_counter() - t0))
    p = {"be": 1.0, "bdf2": 2.0}[scheme]
    expected = {k: p for k in lv[0].errors}
    return StudyResult(
        study=name, equation="massbalance1", levels=lv, expected_order=expected,
        tolerance={k: TIME_TOL for k in expected},
        finest_cap=_time_caps(case, pb, int(p), TIME_T_END / max(Ns)), refine="dt",
        notes=(f"coupled u, rho0^f, p, upper bound, axisymmetric Q1 n = {TIME_MESH}, "
               f"{scheme} to T = {TIME_T_END:g} s, errors against the same-mesh dt -> 0 "
               f"reference (Richardson of BDF2 at T/{REFERENCE_STEPS[bool(quick)]} and "
               f"T/{2 * REFERENCE_STEPS[bool(quick)]})"),
        provenance=study_provenance(
            parameters=case_parameters(case),
            discretisation=discretisation(
                "axisymmetric", 1, [TIME_MESH], scheme=scheme, steps=list(Ns),
                t_end=TIME_T_END, dt=[TIME_T_END / N for N in Ns],
                reference=f"Richardson of BDF2 at T/{REFERENCE_STEPS[bool(quick)]} and "
                          f"T/{2 * REFERENCE_STEPS[bool(quick)]} on the same mesh",
                reference_steps=REFERENCE_STEPS[bool(quick)]),
            solver=solver_settings(max_cuts=0, **(solver_options or {}))),
        units=study_units("axisymmetric", FIELD_UNITS, lv[0].errors, refine="dt"))


# --------------------------------------------------------------------------- transient

TRANSIENT_STEPS = {True: 16, False: 64}    # BDF2 steps to T (quick, full)


def run_transient_study(name: str, quick: bool, *, levels=None, steps=None, D_f=None,
                        solver_options=None) -> StudyResult:
    """Space refinement of the transient problem: BDF2 to T with the rate term active,
    errors against the exact fields at T (module docstring)."""
    case = case_for("axisymmetric", "upper", time_dependent=True)
    ns = levels or SPACE_LEVELS[("axisymmetric", 1)][0 if quick else 1]
    N = steps or TRANSIENT_STEPS[bool(quick)]
    lv = []
    for n in ns:
        t0 = time.perf_counter()
        pb = build(case, n, D_f=D_f)
        x = march_to(pb, case, N, "bdf2", **(solver_options or {}))
        lv.append(Level(h=1.0 / n, dt=TIME_T_END / N, dofs=pb.layout.size,
                        errors=field_norms(pb.mesh, 1, pb.layout, x,
                                           exact_fields(case, TIME_T_END)),
                        wall_s=time.perf_counter() - t0))
    expected = asserted_norms(1)
    interp = interpolant_errors(case, max(ns), 1, TIME_T_END)
    return space_result(
        name, lv, expected, interp,
        notes=(f"transient coupled u, rho0^f, p, upper bound, axisymmetric Q1 fbar, BDF2 "
               f"{N} steps to T = {TIME_T_END:g} s, errors against the exact fields at T; "
               f"rho_L2, rho_H1 reported, not asserted"),
        provenance=study_provenance(
            parameters=case_parameters(case),
            discretisation=discretisation("axisymmetric", 1, ns, scheme="bdf2 (BE start)",
                                          steps=N, t_end=TIME_T_END, dt=TIME_T_END / N),
            solver=solver_settings(max_cuts=0, **(solver_options or {}))))


@register_study("coupled-axi-q1-upper-transient", "massbalance1",
                "transient coupled u + rho0^f + p (rate term active), upper bound, "
                "axisymmetric Q1, BDF2, space orders")
def coupled_axi_q1_upper_transient(quick: bool = True) -> StudyResult:
    return run_transient_study("coupled-axi-q1-upper-transient", quick)


def _time(name: str, scheme: str, description: str):
    @register_study(name, "massbalance1", description)
    def run(quick: bool = True) -> StudyResult:
        return run_time_study(name, scheme, quick)
    return run


coupled_axi_q1_upper_be = _time("coupled-axi-q1-upper-be", "be",
                                "coupled time order, BE (1), upper bound, axisymmetric Q1")
coupled_axi_q1_upper_bdf2 = _time("coupled-axi-q1-upper-bdf2", "bdf2",
                                  "coupled time order, BDF2 (2), upper bound, axisymmetric Q1")
