"""Order-of-accuracy and locking studies of the finite-strain mechanics.

Manufactured solutions (``mms.mechanics``): a smooth displacement u(X), concentration
fields with growth where rho0_c != rho0_c_ini and fluid growth that puts part of the
domain on the cavitated branch of ``(cavitation)`` (J^* > 1, fluid stress 0) and part on
the compressed branch; the body force comes from the ``mms`` twins of the same laws
(WLC ``mms.collagen``, fluid ``mms.fluid``, lower bound ``mms.mechanics``). Exact u on the
whole boundary. Errors ||u - u_h||_L2 and |u - u_h|_H1 (measure R dR dZ when
axisymmetric), orders fitted over the finest three levels.

Domains: 3D box [0.5, 1.5]^2 x [0, 1] (m; off the z axis, so the cylindrical unit-cell axes
N_1 = e_r, N_2 = e_theta, N_3 = e_z vary smoothly inside it); axisymmetric rectangle
R in [0.5, 1.5], Z in [0, 1].

Fluid bulk modulus in the order studies: kappa_f = 2e4 Pa, about kappa^c (the network's
small-strain bulk modulus 1.95e4 Pa), so that both stresses are of one size and the error
of each term is visible on affordable meshes; the 5e4 ratio of Table ``parameters`` and
beyond (locking) is the subject of ``mech-locking``. (With kappa_f = 2e5 the 3D Q2 meshes
n <= 4 were pre-asymptotic: rates above the theoretical ones and errors ~20x the
interpolation error.)

Run: ``growthref converge mech-3d-q1-upper [--quick]`` etc.; ``growthref converge --list``.
"""

from __future__ import annotations

import functools
import time

import numpy as np
import skfem
import sympy as sp

import mms.collagen as mcol
import mms.fluid as mflu
from mms.mechanics import lower_bound_first_piola, manufactured_mechanics
from reference.mechanics.solver import Dirichlet, MechanicsProblem, MechanicsSolver, Traction
from reference.fem.spaces import box_mesh, element_for, rectangle_mesh
from reference.mechanics import TissueModel, WLCCollagen
from verification.convergence import (Level, StudyResult, register_study, study_provenance,
                                      study_units)

KAPPA_F_MMS = 2.0e4          # Pa, ~ the network bulk modulus (module docstring)
RHO_INI = 500.0              # kg/m^3, the examples' initial concentrations

X3 = sp.symbols("x y z", real=True)
XA = sp.symbols("R Z", positive=True)


def _exact_fields(geometry: str, growth: bool = True, interface: str = "aligned",
                  amplitude=1, mismatch=sp.Rational(3, 100)):
    """Concentrations (sympy): collagen growth rho0_c/rho0_c_ini = 1 + 0.15 z^2 x, and a
    fluid growth J^gf = J(u_exact) (1 - 0.1 s(X)), so that J^* = J/J^gf = 1/(1 - 0.1 s)
    > 1 (cavitated, fluid stress 0) where s > 0 and < 1 (compressed) where s < 0, about
    half the domain each. ``interface="aligned"``: s = cos(pi z), the switch is the plane
    z = 1/2, a face of every mesh with an even number of elements per side;
    ``"cut"``: s = cos(pi z) + 0.3 (x - 1), a surface that cuts elements."""
    if geometry == "3d":
        x, y, z = X3
        X = X3
    else:
        x, z = XA
        X = XA
    from mms.mechanics import deformation_gradient
    J = deformation_gradient(exact_displacement(geometry, amplitude), X, geometry).det()
    if interface not in ("aligned", "cut"):
        raise ValueError(f"interface must be 'aligned' or 'cut', got {interface!r}")
    s = sp.cos(sp.pi * z) + (sp.Rational(3, 10) * (x - 1) if interface == "cut" else 0)
    rc = RHO_INI * (1 + sp.Rational(3, 20) * z**2 * x) if growth else sp.Float(RHO_INI)
    rf = RHO_INI * J * (1 - mismatch * s)
    return {"rho0_c": rc, "rho0_c_ini": sp.Float(RHO_INI), "rho0_f": rf,
            "rho0_f_sat": sp.Float(RHO_INI)}


def exact_displacement(geometry: str, amplitude=1):
    """The manufactured displacement (m): smooth, non-polynomial, |GRAD u| ~ 5 % times
    ``amplitude`` (a sympy Rational or int)."""
    a = sp.sympify(amplitude)
    if geometry == "3d":
        x, y, z = X3
        return [a * sp.Rational(1, 25) * (sp.sin(sp.pi * y) * z + x**2 / 2),
                a * sp.Rational(1, 30) * sp.cos(sp.pi * x) * sp.sin(sp.pi * z),
                a * sp.Rational(1, 40) * sp.sin(sp.pi * (x + y)) * z]
    R, Z = XA
    return [a * sp.Rational(1, 25) * (sp.sin(sp.pi * Z) * R + R**2 / 3),
            a * sp.Rational(1, 30) * sp.cos(sp.pi * R) * Z]


def _axes_sym(geometry: str) -> sp.Matrix:
    if geometry == "3d":
        x, y, _ = X3
        rho = sp.sqrt(x**2 + y**2)
        return sp.Matrix([[x / rho, y / rho, 0], [-y / rho, x / rho, 0], [0, 0, 1]])
    return sp.Matrix([[1, 0, 0], [0, 0, 1], [0, 1, 0]])    # e_r, e_theta, e_z in (r, z, theta)


def symbolic_law(fluid: str, kappa_f: float = KAPPA_F_MMS, cavitation: bool = True):
    """P(F, q, N) from the mms twins: WLC collagen plus the upper or lower fluid bound
    (``cavitation=False``: the upper bound's fluid bears tension too, no switch)."""
    def P(F, q, N):
        Pc = mcol.collagen_first_piola(F, rho0_c=q["rho0_c"], rho0_c_ini=q["rho0_c_ini"],
                                       axes=N)
        if fluid == "upper":
            return Pc + mflu.fluid_first_piola(F, rho0_f=q["rho0_f"],
                                               rho0_f_sat=q["rho0_f_sat"],
                                               kappa_f=sp.Float(kappa_f),
                                               cavitation=cavitation)
        if fluid == "lower":
            return lower_bound_first_piola(Pc, F)
        return Pc
    return P


@functools.lru_cache(maxsize=16)
def manufactured(geometry: str, fluid: str, *, growth: bool = True, hoop_sign: int = 1,
                 interface: str = "aligned", amplitude=1, kappa_f: float = KAPPA_F_MMS,
                 mismatch=None, cavitation: bool = True):
    """The manufactured problem (cached: building the compiled law takes seconds).
    ``mismatch``: the fluid growth mismatch of ``_exact_fields`` (a sympy number; default
    ``_mismatch(kappa_f, interface)``); ``cavitation``: the (cavitation) switch in the
    upper bound's law (:func:`symbolic_law`)."""
    X = X3 if geometry == "3d" else XA
    u = exact_displacement(geometry, amplitude)
    case = manufactured_mechanics(u, X, geometry=geometry,
                                  first_piola=symbolic_law(fluid, kappa_f, cavitation),
                                  fields=_exact_fields(geometry, growth, interface, amplitude,
                                                       _mismatch(kappa_f, interface)
                                                       if mismatch is None else mismatch),
                                  axes=_axes_sym(geometry), hoop_sign=hoop_sign)
    case.record = {"displacement": [str(c) for c in u], "amplitude": str(amplitude),
                   "growth": growth, "interface": interface, "hoop_sign": hoop_sign,
                   "kappa_f_of_the_law": kappa_f, "axes": "cylindrical (N_1 = e_r, "
                   "N_2 = e_theta, N_3 = e_z)"}
    return case


def _mismatch(kappa_f: float, interface: str = "aligned"):
    """The fluid growth mismatch 1 - J^*^-1 of ``_exact_fields``: 10 % at KAPPA_F_MMS, scaled
    by KAPPA_F_MMS / kappa_f above it so that the fluid stress kappa_f (J^* - 1) stays of
    the network's size (a 10 % compression at the paper's 1e9 Pa would be a 1e8 Pa stress,
    and the problem a test of that stress alone).

    Why 10 %: the fluid stress must move u by more than the Q1 discretisation error of the
    quick meshes when its law is 10 % wrong, or a Q1 study cannot see that error. At 3 %
    (fluid stress ~ 600 Pa) kappa_f x1.1 moved u by 1.5e-4 m in L2, the same in 3D and
    axisymmetric, below the Q1 errors of n = 8 (5.3e-4, 3D) and n = 16 (1.5e-4, axi): both
    quick Q1 studies passed with it. The shift is linear in the mismatch, so 10 % makes it
    ~ 5e-4 m, above the finest quick errors (3D n = 12: 2.3e-4, axi n = 32: 3.6e-5).

    ``interface="cut"`` keeps 3 %: there the quadrature of the elements the switch cuts
    commits a consistency error proportional to the kink of the fluid stress, i.e. to the
    mismatch (``mech-axi-q2-upper-cut``: at 10 % its L2 error on n = 64 exceeds the cap of
    100x the interpolation error, 4.0e-6 against 2.3e-6); that study is about the kink's
    orders, and its Q2 errors see a 10 % error in kappa_f at 3 %."""
    base = sp.Rational(3, 100) if interface == "cut" else sp.Rational(1, 10)
    if kappa_f <= KAPPA_F_MMS:
        return base
    return base * sp.nsimplify(KAPPA_F_MMS / kappa_f)


def mms_mesh(geometry: str, n: int):
    if geometry == "3d":
        return box_mesh(n, origin=(0.5, 0.5, 0.0))
    return rectangle_mesh(n, n, x0=0.5)


def _numeric_field(expr, X):
    f = sp.lambdify(X3 if len(X) == 3 else XA, expr, "numpy")
    return lambda x: np.broadcast_to(np.asarray(f(*x), float), x.shape[1:])


def solve_mms(geometry: str, order: int, fluid: str, n: int, *, formulation: str = "fbar",
              model: TissueModel | None = None, case=None, assembler_class=None,
              boundary: str = "all", n_steps: int = 1, line_search: bool = True,
              max_cuts: int = 4, initial: str = "rest"):
    """Solve the manufactured problem on an n-element-per-side mesh; return errors and info.

    ``boundary="all"``: exact u on the whole boundary; ``"bottom"``: exact u on the face
    z = min only, the exact traction P N on every other face (dead load).
    ``initial``: Newton's first iterate, ``"rest"`` (u = 0, load stepped from 0) or
    ``"interpolant"`` (the nodal interpolant of the exact u, one step at full load). The
    discrete solution is the same; the second is for problems whose intermediate loads
    have no solution (the fields are those of the final state: at the paper's kappa_f a
    partial displacement with the final fluid content is a stress of order kappa_f)."""
    case = case or manufactured(geometry, fluid)
    mesh = mms_mesh(geometry, n)
    X = X3 if geometry == "3d" else XA
    fields = {k: _numeric_field(v, X) for k, v in case.fields.items()}
    model = model or TissueModel(WLCCollagen(), fluid=fluid, kappa_f=KAPPA_F_MMS)
    dim = len(X)
    lo = mesh.p.min(axis=1)
    hi = mesh.p.max(axis=1)

    def on_boundary(x):
        return np.any(np.isclose(x, lo[:, None]) | np.isclose(x, hi[:, None]), axis=0)

    tractions = []
    where = on_boundary
    if boundary == "bottom":
        zi = dim - 1
        where = lambda x: np.isclose(x[zi], lo[zi])
        for i in range(dim):
            for side, val in ((-1.0, lo[i]), (1.0, hi[i])):
                if i == zi and side < 0:
                    continue
                normal = side * np.eye(dim)[i]
                tractions.append(Traction(
                    lambda x, i=i, val=val: np.isclose(x[i], val),
                    lambda x, normal=normal: case.traction(x, normal)))
    elif boundary != "all":
        raise ValueError(f"boundary must be 'all' or 'bottom', got {boundary!r}")
    bcs = [Dirichlet(where, c, (lambda x, c=c: case.displacement(x)[c])) for c in range(dim)]
    problem = MechanicsProblem(mesh=mesh, geometry=geometry, order=order, model=model,
                               fields=fields, axes="cylindrical", dirichlet=bcs,
                               body_force=case.body_force, traction=tractions,
                               formulation=formulation)
    t0 = time.perf_counter()
    solver = MechanicsSolver(problem)
    if assembler_class is not None:                  # negative controls swap the kernel
        solver.asm.__class__ = assembler_class
    u0 = None
    if isinstance(initial, np.ndarray):
        u0 = initial
    elif initial == "interpolant":
        u0 = case.displacement(solver.basis.doflocs).T.ravel()
    elif initial != "rest":
        raise ValueError(f"initial must be 'rest', 'interpolant' or a displacement vector, "
                         f"got {initial!r}")
    sol = solver.solve(n_steps=n_steps, max_cuts=max_cuts, line_search=line_search, u0=u0)
    wall = time.perf_counter() - t0
    return displacement_errors(mesh, geometry, order, sol.u, case), solver, sol, wall


def displacement_errors(mesh, geometry: str, order: int, u: np.ndarray, case) -> dict:
    """||u - u_h||_L2 and |u - u_h|_H1 with a quadrature two degrees above the solve's."""
    vb = skfem.Basis(mesh, skfem.ElementVector(element_for(mesh, order)),
                     intorder=2 * order + 3)
    uh = vb.interpolate(u)
    x = np.asarray(vb.global_coordinates())
    wgt = x[0] if geometry == "axisymmetric" else 1.0
    du = np.asarray(uh) - case.displacement(x)
    dg = uh.grad - case.grad_displacement(x)
    dx = vb.dx * wgt
    return {"L2": float(np.sqrt(np.sum(np.einsum("i...,i...->...", du, du) * dx))),
            "H1": float(np.sqrt(np.sum(np.einsum("ij...,ij...->...", dg, dg) * dx)))}


LEVELS = {  # (geometry, order): quick levels, full levels (elements per side)
    ("3d", 1): ([2, 4, 8], [4, 8, 16]),
    ("3d", 1, "upper"): ([4, 8, 12], [4, 8, 16]),   # finest quick error below kappa_f's shift
    ("axisymmetric", 1, "upper"): ([4, 8, 16, 32], [4, 8, 16, 32, 64]),   # (``_mismatch``)
    ("3d", 2): ([2, 4, 6], [2, 4, 6, 8]),
    ("axisymmetric", 1): ([4, 8, 16], [4, 8, 16, 32, 64]),
    ("axisymmetric", 2): ([4, 8, 16], [4, 8, 16, 32, 64]),
}

# Expected orders: L2 k+1, H1 k (Q_k; F-bar projection orthogonal to P_{k-1}, module doc).
# Tolerance 0.25: three-level fits on meshes this coarse scatter by ~0.1-0.2 (seen in the
# per-pair rates); a wrong term gives an order near 0, far outside it.
ORDER_TOL = 0.25
# Finest-level caps: CAP_FACTOR times the error of the nodal interpolant of the exact u on
# the finest mesh. Galerkin solutions are quasi-optimal (Cea-type bound, constant = ratio of
# the tangent's continuity to its coercivity); 10 allows the stiffness contrast of these
# problems (fluid bulk / network shear ~ 1e2) while a wrong term, whose error does not
# decay, exceeds it.
CAP_FACTOR = 10.0


def interpolation_errors(geometry: str, order: int, n: int, case) -> dict:
    """Errors of the Lagrange interpolant of the exact displacement on the n-mesh."""
    mesh = mms_mesh(geometry, n)
    b = skfem.Basis(mesh, element_for(mesh, order))
    uI = case.displacement(b.doflocs).T.ravel()
    return displacement_errors(mesh, geometry, order, uI, case)


def run_order_study(name: str, geometry: str, order: int, fluid: str, quick: bool, *,
                    formulation: str = "fbar", model=None, case=None,
                    assembler_class=None, levels=None, notes: str = "",
                    expected: dict | None = None, tolerance: float = ORDER_TOL,
                    cap_factor: float | None = None) -> StudyResult:
    case = case or manufactured(geometry, fluid)
    ns = levels or LEVELS.get((geometry, order, fluid),
                              LEVELS[(geometry, order)])[0 if quick else 1]
    lv = []
    for n in ns:
        err, solver, sol, wall = solve_mms(geometry, order, fluid, n, formulation=formulation,
                                           model=model, case=case,
                                           assembler_class=assembler_class)
        lv.append(Level(h=1.0 / n, dt=None, dofs=solver.n_dofs, errors=err, wall_s=wall))
    interp = interpolation_errors(geometry, order, max(ns), case)
    return StudyResult(
        study=name, equation="linearmombalance", levels=lv,
        expected_order=expected or {"L2": order + 1.0, "H1": float(order)},
        tolerance={"L2": tolerance, "H1": tolerance},
        finest_cap={k: (cap_factor or CAP_FACTOR) * v for k, v in interp.items()}, refine="h",
        notes=notes or (f"{geometry} Q{order} {fluid} bound, {formulation}, WLC collagen with "
                        f"growth" + (f", kappa_f = {KAPPA_F_MMS:g} Pa, cavitated in about half "
                                     f"the domain (switch on element faces)"
                                     if fluid == "upper" else "")),
        provenance=study_provenance(
            parameters={"material": _material(model, fluid), "fluid": fluid,
                        "kappa_f": getattr(model, "kappa_f", KAPPA_F_MMS),
                        "fields": _fields_record(case), "case": getattr(case, "record", {}),
                        "units": "SI: u m, stresses Pa, concentrations kg/m^3"},
            discretisation=_discretisation(geometry, order, formulation, ns),
            solver=SOLVER_SETTINGS),
        units=study_units(geometry, {"": "m"}, lv[0].errors))


SOLVER_SETTINGS = {"newton": "MechanicsSolver.solve", "n_steps": 1, "max_cuts": 4,
                   "line_search": True, "rtol": 1e-10, "eq_rtol": 1e-10, "max_iter": 30,
                   "linear_solve": "SuperLU (reference.fem.linsolve, COLAMD)"}
"""What every order study's solve uses (``solve_mms``' defaults), for the records."""


DOMAINS = {"3d": "[0.5, 1.5]^2 x [0, 1] m, box_mesh(n), hexahedra",
           "axisymmetric": "(R, Z) in [0.5, 1.5] x [0, 1] m, rectangle_mesh(n, n), "
                           "quadrilaterals (measure R dR dZ)"}


def _discretisation(geometry: str, order: int, formulation: str, ns, **extra) -> dict:
    return {"geometry": geometry, "order": order, "element": f"Q{order} Lagrange (vector)",
            "formulation": formulation, "levels": list(ns),
            "levels_are": "elements per side (h = 1/n m)", "domain": DOMAINS[geometry],
            "time": "static (one load step at load factor 1)",
            "quadrature_of_the_errors": "2 order + 3", **extra}


def _fields_record(case) -> dict:
    """The manufactured problem's concentration fields (sympy as text, kg/m^3)."""
    return {k: str(v) for k, v in getattr(case, "fields", {}).items()}


NETWORK_KEYS = ("N", "theta", "k_B", "A", "L", "a", "b", "c", "gamma", "beta")


def _material(model, fluid: str = "upper") -> dict:
    """The collagen law and coupling of a study's model, for the records (the default,
    ``model=None``: WLC with the network of Table ``parameters`` and the ``fluid`` bound
    at kappa_f = KAPPA_F_MMS, what :func:`solve_mms` builds)."""
    from dataclasses import asdict, is_dataclass

    from reference.parameters import TENDON

    if model is None:
        return {"model": "TissueModel", "collagen": "WLC eight-chain (WLCCollagen())",
                "network": {k: getattr(TENDON, k) for k in NETWORK_KEYS},
                "fluid": fluid, "kappa_f": KAPPA_F_MMS, "cavitation": True}
    out = {"model": type(model).__name__}
    for key in ("fluid", "kappa_f", "cavitation"):
        if hasattr(model, key):
            out[key] = getattr(model, key)
    law = getattr(model, "collagen", None)
    if law is not None and is_dataclass(law):
        out["collagen"] = {k: (v if isinstance(v, (int, float, str, bool)) else repr(v))
                           for k, v in asdict(law).items()}
    elif law is not None:
        out["collagen"] = type(law).__name__
    return out


# Q2 with F-bar: the projection of J onto span{1, X - X_e} perturbs the stress by
# O(h^2) with a large constant; on affordable meshes that term decays faster than the
# interpolation error (observed axisymmetric lower bound, n = 4..64: L2 3.56, 3.69, 3.57,
# 3.31; H1 2.34, 2.64, 2.66, 2.48, errors ~3x the plain ones) and the asymptotic rates
# (3, 2) are not reached. The Q2 order studies therefore verify the weak form with the plain
# formulation (which does not lock at kappa_f ~ kappa^c), and the F-bar Q2 studies
# (``-fbar``) assert the same orders with a tolerance of 0.75 that admits the measured
# pre-asymptotic excess (a wrong term gives orders near 0 or 1, outside it).
FORMULATION = {1: "fbar", 2: "plain"}
FBAR_Q2_TOL = 0.75
FBAR_Q2_3D_LEVELS = LEVELS[("3d", 2)]


def _register(geometry: str, order: int, fluid: str, formulation: str | None = None):
    tag = "3d" if geometry == "3d" else "axi"
    form = formulation or FORMULATION[order]
    name = f"mech-{tag}-q{order}-{fluid}" + ("-fbar" if formulation else "")
    tol = FBAR_Q2_TOL if (order, form) == (2, "fbar") else ORDER_TOL

    levels = None
    if formulation and geometry == "3d":
        levels = FBAR_Q2_3D_LEVELS[0]

    @register_study(name, "linearmombalance",
                    f"MMS orders, {geometry} Q{order}, {fluid}-bound fluid, {form}")
    def run(quick: bool = True) -> StudyResult:
        return run_order_study(name, geometry, order, fluid, quick, formulation=form,
                               tolerance=tol,
                               levels=levels if quick else (FBAR_Q2_3D_LEVELS[1] if levels
                                                            else None))
    return run


for _g in ("3d", "axisymmetric"):
    for _k in (1, 2):
        for _f in ("upper", "lower"):
            _register(_g, _k, _f)
    _register(_g, 2, "lower", "fbar")
    _register(_g, 2, "upper", "fbar")


# The cavitation switch across a surface that cuts elements. The fluid stress is only C^0
# in J^* there and the body force jumps, so Gauss quadrature of the cut elements commits a
# consistency error on a strip of width h: |e|_H1 ~ h^(3/2), ||e||_L2 ~ h^2 at best, which
# caps Q2 below its smooth rates (Q1's 1 and 2 are below the cap). Expected orders are that
# cap; tolerance 0.5 because the cut pattern changes from mesh to mesh (per-pair H1 rates
# measured 0.83-1.66 with the plain formulation). The error is then not quasi-optimal (a
# consistency error, not an approximation error): cap 100x the interpolation error.
CUT_LEVELS = ([8, 16, 32], [8, 16, 32, 64])


@register_study("mech-axi-q2-upper-cut", "linearmombalance",
                "Q2 rates with the cavitation switch cutting elements (C^0 fluid stress)")
def run_cut(quick: bool = True) -> StudyResult:
    case = manufactured("axisymmetric", "upper", interface="cut")
    return run_order_study("mech-axi-q2-upper-cut", "axisymmetric", 2, "upper", quick,
                           case=case, levels=CUT_LEVELS[0 if quick else 1], formulation="plain",
                           expected={"L2": 2.0, "H1": 1.5}, tolerance=0.5, cap_factor=100.0,
                           notes="axisymmetric Q2 upper, cavitation interface cutting "
                                 "elements; expected orders are the kink-limited ones")


# Finite strain: the same manufactured problem with the displacement doubled, max |GRAD u|
# = 0.377 on the domain (stretches of the network up to ~1.4, r/L up to ~0.9 in Newton's
# iterates), so that the WLC law's nonlinearity and the growth and fluid terms enter at
# large strain and not only linearised about the reference state. The a priori orders are
# those of the smooth case (a conforming Q_k approximation of an isolated, stable solution
# of a smooth nonlinear elliptic system: Ciarlet, Mathematical Elasticity I, sec. 6.10;
# quasi-optimal in H1, Aubin-Nitsche duality for L2), with the same tolerance and caps.
FINITE_AMPLITUDE = 2
FINITE_LEVELS = {1: ([4, 8, 16, 32], [4, 8, 16, 32, 64]),   # Q1: to n = 32, as the small-
                 2: ([4, 8, 16], [4, 8, 16, 32, 64])}       # strain study (``_mismatch``)


def _register_finite(order: int):
    name = f"mech-axi-q{order}-upper-finite"
    form = FORMULATION[order]

    @register_study(name, "linearmombalance",
                    f"MMS orders at finite strain (max |GRAD u| 0.38), axisymmetric Q{order}, "
                    f"upper-bound fluid, {form}")
    def run(quick: bool = True) -> StudyResult:
        case = manufactured("axisymmetric", "upper", amplitude=FINITE_AMPLITUDE)
        return run_order_study(name, "axisymmetric", order, "upper", quick, case=case,
                               formulation=form, levels=FINITE_LEVELS[order][0 if quick else 1],
                               notes=f"axisymmetric Q{order} upper bound, {form}, u doubled "
                                     f"(max |GRAD u| 0.38), kappa_f = {KAPPA_F_MMS:g} Pa, "
                                     f"growth and cavitation as in the small-strain studies")
    return run


for _k in (1, 2):
    _register_finite(_k)


# ------------------------------------------------------------------------- locking

def isochoric_displacement():
    """u of phi = phi_3 o phi_2 o phi_1, three shears with unit Jacobian (det F = 1 exactly)."""
    x, y, z = X3
    f = sp.Rational(1, 20) * sp.sin(sp.pi * y) * sp.sin(sp.pi * z)
    x1, y1, z1 = x + f, y, z
    g = sp.Rational(1, 20) * sp.sin(sp.pi * x1) * sp.sin(sp.pi * z1)
    x2, y2, z2 = x1, y1 + g, z1
    k = sp.Rational(1, 20) * sp.sin(sp.pi * x2) * sp.sin(sp.pi * y2)
    return [x2 - x, y2 - y, z2 + k - z]


@functools.lru_cache(maxsize=4)
def locking_case():
    """Isochoric u, no growth, fluid without cavitation: P^f = 0 at the exact solution for
    every kappa_f, so the exact solution and body force do not depend on kappa_f."""
    def P(F, q, N):
        return mcol.collagen_first_piola(F, rho0_c=q["rho0_c"], rho0_c_ini=q["rho0_c_ini"],
                                         axes=N)
    fields = {"rho0_c": sp.Float(RHO_INI), "rho0_c_ini": sp.Float(RHO_INI),
              "rho0_f": sp.Float(RHO_INI), "rho0_f_sat": sp.Float(RHO_INI)}
    u = isochoric_displacement()
    case = manufactured_mechanics(u, X3, geometry="3d", first_piola=P, fields=fields,
                                  axes=_axes_sym("3d"))
    case.record = {"displacement": [str(c) for c in u], "growth": False,
                   "axes": "cylindrical (N_1 = e_r, N_2 = e_theta, N_3 = e_z)"}
    return case


LOCKING_RATIOS = (1e0, 1e2, 1e4, 1e5, 1e6, 1e9)
# Exact u on the bottom face only, the exact traction P N on the other five (a clamped
# block cannot show locking: with u prescribed everywhere on the boundary of a coarse mesh
# the error is the boundary interpolation's whatever the formulation). Newton without the
# norm-based line search: at kappa_f/kappa^c >= 1e4 the residual norm is dominated by the
# penalty kappa_f (theta - 1) and Armijo backtracking stalls (measured: no convergence in
# 30 iterations at 1e6 and 1e9), while full Newton steps with load-step cutting converge.
LOCKING_SOLVE = dict(boundary="bottom", line_search=False, max_cuts=6, n_steps=8)


def locking_table(n: int = 4, order: int = 1, ratios=LOCKING_RATIOS,
                  formulations=("plain", "fbar")) -> list[dict]:
    """H1 and L2 errors of plain and F-bar solutions vs kappa_f / kappa^c (3D, Q_order)."""
    from reference.collagen import WormLikeChainNetwork

    kappa_c = WormLikeChainNetwork().bulk_modulus_voigt
    case = locking_case()
    rows = []
    for ratio in ratios:
        row = {"ratio": ratio, "kappa_f": ratio * kappa_c}
        for form in formulations:
            model = TissueModel(WLCCollagen(), fluid="upper", kappa_f=ratio * kappa_c,
                                cavitation=False)
            err, solver, sol, wall = solve_mms("3d", order, "upper", n, formulation=form,
                                               model=model, case=case, **LOCKING_SOLVE)
            row[f"{form}_H1"], row[f"{form}_L2"] = err["H1"], err["L2"]
            row[f"{form}_newton"] = sum(r.iterations for r in sol.newton)
            row[f"{form}_wall"] = wall
            row[f"{form}_errors"], row[f"{form}_dofs"] = err, solver.n_dofs
        rows.append(row)
    return rows


def format_locking_table(rows) -> str:
    forms = [f for f in ("plain", "fbar") if any(f"{f}_H1" in r for r in rows)]
    head = f"{'kf/kc':>8} " + " ".join(f"{f + ' H1':>11} {f + ' L2':>11} {'newton':>6}"
                                        for f in forms)
    lines = [head]
    for r in rows:
        cells = [f"{r[f + '_H1']:11.4e} {r[f + '_L2']:11.4e} {r[f + '_newton']:>6}"
                 if f + "_H1" in r else f"{'-':>11} {'-':>11} {'-':>6}" for f in forms]
        lines.append(f"{r['ratio']:8.0e} " + " ".join(cells))
    return "\n".join(lines)


@register_study("mech-locking", "linearmombalance",
                "plain vs F-bar error against kappa_f/kappa^c up to 1e9 (3D Q1, isochoric MMS)")
def run_locking(quick: bool = True) -> StudyResult:
    """A StudyResult whose 'levels' are F-bar orders on the stiffest ratio (1e9)."""
    n_table = 3 if quick else 4
    table = locking_table(n=n_table)
    print(format_locking_table(table))
    ratio = 1e9
    from reference.collagen import WormLikeChainNetwork
    kc = WormLikeChainNetwork().bulk_modulus_voigt
    model = TissueModel(WLCCollagen(), fluid="upper", kappa_f=ratio * kc, cavitation=False)
    case = locking_case()
    # three levels in both forms (the order fitted over the finest three): n = 8 did not
    # finish within 25 min on this machine, Newton needing hundreds of full steps at
    # kappa_f/kappa^c = 1e9 (register R72). The table's F-bar solve at 1e9 on its mesh is
    # the same solve as that level's, and is reused.
    ns = [2, 3, 4] if quick else [2, 3, 4, 5]
    stiffest = next(r for r in table if r["ratio"] == ratio)
    lv = []
    for n in ns:
        if n == n_table:
            err, dofs, wall = stiffest["fbar_errors"], stiffest["fbar_dofs"], \
                stiffest["fbar_wall"]
        else:
            err, solver, sol, wall = solve_mms("3d", 1, "upper", n, model=model, case=case,
                                               **LOCKING_SOLVE)
            dofs = solver.n_dofs
        lv.append(Level(h=1.0 / n, dt=None, dofs=dofs, errors=err, wall_s=wall))
    return _isochoric_result("mech-locking", lv, ns, model, case, "fbar",
                             notes="F-bar Q1 at kappa_f/kappa^c = 1e9 on the isochoric MMS",
                             parameters={"ratio": ratio, "kappa_c": kc, "kappa_f": ratio * kc,
                                         "table_ratios": list(LOCKING_RATIOS)},
                             discretisation={"table_mesh": n_table,
                                             "table_formulations": ["plain", "fbar"]})


def _isochoric_result(study: str, lv, ns, model, case, formulation: str, *, notes: str,
                      parameters: dict, discretisation: dict | None = None) -> StudyResult:
    """The StudyResult of a 3D Q1 study on the isochoric MMS of :func:`locking_case` solved
    with ``LOCKING_SOLVE`` (mech-locking, mech-3d-q1-paper-kappa): orders L2 2 and H1 1,
    caps from the interpolant on the finest level, the shared provenance record."""
    solver = {**SOLVER_SETTINGS, **{k: v for k, v in LOCKING_SOLVE.items()
                                    if k != "boundary"}}
    return StudyResult(study=study, equation="linearmombalance", levels=lv,
                       expected_order={"L2": 2.0, "H1": 1.0},
                       tolerance={"L2": ORDER_TOL, "H1": ORDER_TOL},
                       finest_cap={k: CAP_FACTOR * v for k, v in
                                   interpolation_errors("3d", 1, max(ns), case).items()},
                       notes=notes,
                       provenance=study_provenance(
                           parameters={"material": _material(model), **parameters,
                                       "fields": _fields_record(case),
                                       "case": getattr(case, "record", {}),
                                       "units": "SI: u m, stresses Pa, concentrations "
                                                "kg/m^3"},
                           discretisation=_discretisation(
                               "3d", 1, formulation, ns, **(discretisation or {}),
                               boundary="exact u on the bottom face, the exact traction "
                                        "P N on the other five",
                               time=f"static, {LOCKING_SOLVE['n_steps']} load steps"),
                           solver=solver),
                       units=study_units("3d", {"": "m"}, lv[0].errors))


# The paper's fluid bulk modulus kappa_f = 1e9 Pa (Table parameters, kappa_f / kappa^c =
# 5.1e4). Two studies:
# - mech-3d-q1-paper-kappa, the isochoric case of mech-locking (no fluid stress at the exact
#   solution, so u and b0 do not depend on kappa_f): the locking-free rates of F-bar Q1;
# - mech-axi-q1-paper-kappa-growing, the growing, half-cavitated case of the other studies
#   at the paper's modulus. There Newton from rest or from the interpolant of the exact u
#   diverges (the interpolant's residual ~3e5 grows to 1e6-4e7, chains driven to r/L -> 1:
#   a nearly incompressible problem whose deviatoric steps overshoot into the network's
#   locking); it converges by continuation in kappa_f (PAPER_KAPPA_STAGES: each stage's
#   solution is the next stage's first iterate; every stage is the same exact u).
PAPER_KAPPA_LEVELS = ([2, 3, 4], [2, 3, 4, 6])


def run_paper_kappa(quick: bool = True, formulation: str = "fbar",
                    levels=None) -> StudyResult:
    """F-bar Q1 (or ``formulation``, on ``levels``) at the paper's kappa_f on the isochoric
    MMS."""
    from reference.collagen import WormLikeChainNetwork
    from reference.parameters import TENDON

    kc = WormLikeChainNetwork().bulk_modulus_voigt
    model = TissueModel(WLCCollagen(), fluid="upper", kappa_f=TENDON.kappa_f,
                        cavitation=False)
    case = locking_case()
    ns = levels or PAPER_KAPPA_LEVELS[0 if quick else 1]
    lv = []
    for n in ns:
        err, solver, sol, wall = solve_mms("3d", 1, "upper", n, model=model, case=case,
                                           formulation=formulation, **LOCKING_SOLVE)
        lv.append(Level(h=1.0 / n, dt=None, dofs=solver.n_dofs, errors=err, wall_s=wall))
    return _isochoric_result(
        "mech-3d-q1-paper-kappa", lv, ns, model, case, formulation,
        notes=f"{formulation} Q1 at the paper's kappa_f = {TENDON.kappa_f:g} Pa "
              f"(kappa_f / kappa^c = {TENDON.kappa_f / kc:.2g}) on the isochoric MMS of "
              f"mech-locking",
        parameters={"kappa_c": kc, "kappa_f": TENDON.kappa_f})


register_study("mech-3d-q1-paper-kappa", "linearmombalance",
               "MMS orders at the paper's kappa_f = 1e9 Pa (3D Q1 F-bar, isochoric MMS)")(
    run_paper_kappa)


PAPER_KAPPA_STAGES = (2e4, 2e5, 2e6, 2e7, 2e8, 1e9)    # Pa, continuation to TENDON.kappa_f
# n = 64 in the quick form: on 8, 16, 32 a 10 % error in the network's stress is not
# decisive against the L2 order 1 that is all theory guarantees here (orders 1.16 vs 1.41)
PAPER_KAPPA_GROWING_LEVELS = ([16, 32, 64], [16, 32, 64, 128])
# Poincare constant of the error norms on (R, Z) in [0.5, 1.5] x [0, 1] for e = 0 on the
# boundary, measure R dR dZ: ||e||^2 <= 1.5 ||e||_0^2 <= 1.5 C0^2 |e|_1,0^2 <= 3 C0^2 |e|_H1^2
# (R between 0.5 and 1.5), C0 = 1 / (pi sqrt(1/1 + 1/1)) the unweighted unit square's
POINCARE_AXI = np.sqrt(3.0) / (np.pi * np.sqrt(2.0))


def solve_by_kappa_continuation(geometry: str, n: int, *, stages=PAPER_KAPPA_STAGES,
                                cavitation: bool = True, solver_cavitation: bool | None = None,
                                formulation: str = "fbar", collagen=None):
    """The growing upper-bound MMS at kappa_f = stages[-1], solved stage by stage (module
    comment above); returns what :func:`solve_mms` returns for the last stage, the wall
    time summed over the stages. ``cavitation``: the (cavitation) switch in the
    manufactured law and (unless ``solver_cavitation`` says otherwise) in the solver's;
    ``collagen`` the solver's collagen law (default ``WLCCollagen()``; controls swap it)."""
    u, wall = None, 0.0
    solver_cavitation = cavitation if solver_cavitation is None else solver_cavitation
    for k in stages:
        case = manufactured(geometry, "upper", kappa_f=k, cavitation=cavitation)
        model = TissueModel(collagen or WLCCollagen(), fluid="upper", kappa_f=k,
                            cavitation=solver_cavitation)
        err, solver, sol, w = solve_mms(geometry, 1, "upper", n, model=model, case=case,
                                        formulation=formulation,
                                        initial="interpolant" if u is None else u)
        u, wall = sol.u, wall + w
    return err, solver, sol, wall


def run_paper_kappa_growing(quick: bool = True, *, cavitation: bool = True,
                            levels=None, collagen=None) -> StudyResult:
    """Axisymmetric F-bar Q1 at the paper's kappa_f on the growing, half-cavitated MMS.

    At kappa_f -> infinity the upper bound becomes a unilateral constraint (J^* >= 1 with
    the pressure its multiplier, zero where cavitated), and this MMS a degenerate one: the
    exact J^* - 1 = O(1/kappa_f) on both halves (``_mismatch``), so the discrete contact set
    is decided by J_h's own O(h^2) error. What theory guarantees there is the variational
    inequality's H1 estimate (Falk, Math. Comp. 28 (1974) 963-971: |e|_H1 = O(h) for
    conforming linear elements), asserted (1 +- 0.25, cap 10x the interpolant's H1 error:
    quasi-optimality as in the other studies); the L2 error is then O(h) at least (Poincare:
    ||e|| <= POINCARE_AXI |e|_H1), and O(h^2) at most (the interpolant's), asserted as the
    range [1, 2] with the studies' 0.2 slack and capped by POINCARE_AXI times the H1 cap.
    Observed: L2 ~1 (register R99); with the switch
    removed (``cavitation=False``, the contrast) L2 is 2: the loss is the constraint's, not
    F-bar's."""
    from reference.parameters import TENDON

    ns = levels or PAPER_KAPPA_GROWING_LEVELS[0 if quick else 1]
    if PAPER_KAPPA_STAGES[-1] != TENDON.kappa_f:
        raise RuntimeError("PAPER_KAPPA_STAGES must end at the paper's kappa_f")
    lv = []
    for n in ns:
        err, solver, sol, wall = solve_by_kappa_continuation(
            "axisymmetric", n, cavitation=cavitation, collagen=collagen)
        lv.append(Level(h=1.0 / n, dt=None, dofs=solver.n_dofs, errors=err, wall_s=wall))
    case = manufactured("axisymmetric", "upper", kappa_f=TENDON.kappa_f)
    interp = interpolation_errors("axisymmetric", 1, max(ns), case)
    h1_cap = CAP_FACTOR * interp["H1"]
    name = "mech-axi-q1-paper-kappa-growing"
    return StudyResult(
        study=name, equation="linearmombalance", levels=lv,
        expected_order={"L2": 1.5, "H1": 1.0}, tolerance={"L2": 0.7, "H1": ORDER_TOL},
        finest_cap={"L2": POINCARE_AXI * h1_cap, "H1": h1_cap},
        notes=f"axisymmetric F-bar Q1, upper bound {'with' if cavitation else 'WITHOUT'} the "
              f"(cavitation) switch, growing MMS at the paper's kappa_f = "
              f"{TENDON.kappa_f:g} Pa by continuation {list(PAPER_KAPPA_STAGES)}; asserted: "
              f"H1 1 (Falk), L2 in [1, 2] (Poincare, interpolant)",
        provenance=study_provenance(
            parameters={"material": _material(TissueModel(WLCCollagen(), fluid="upper",
                                                          kappa_f=TENDON.kappa_f,
                                                          cavitation=cavitation)),
                        "kappa_f": TENDON.kappa_f, "mismatch": str(_mismatch(TENDON.kappa_f)),
                        "fields": _fields_record(case), "case": getattr(case, "record", {}),
                        "units": "SI: u m, stresses Pa, concentrations kg/m^3"},
            discretisation=_discretisation("axisymmetric", 1, "fbar", ns),
            solver={**SOLVER_SETTINGS, "continuation_in_kappa_f": list(PAPER_KAPPA_STAGES)}),
        units=study_units("axisymmetric", {"": "m"}, lv[0].errors))


register_study("mech-axi-q1-paper-kappa-growing", "linearmombalance",
               "MMS orders at the paper's kappa_f = 1e9 Pa on the growing, half-cavitated "
               "case (axisymmetric Q1 F-bar, continuation in kappa_f)")(run_paper_kappa_growing)


def main() -> None:   # pragma: no cover - CLI convenience
    print(format_locking_table(locking_table()))
