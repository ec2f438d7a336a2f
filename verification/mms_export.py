"""The manufactured problems of the convergence studies, exported for other codes.

``growthref mms export STUDY --format json|python|c --out DIR`` writes, for a study of
``growthref converge --list``, the exact fields, the forcing terms, the boundary data and
the parameters, printed from the same sympy expressions the study solves with:

- ``json``: every quantity as ``sympy.srepr`` (exact: assumptions and full Float
  precision) and a plain infix form (sympy's ``str`` with ``^`` for powers: Floats to 15
  digits, ``Piecewise((value, condition), ..., (value, True))``), the symbol table
  (coordinates, time) with units, the parameter values with units, the domain, which
  quantity is the data of which boundary, and the gaps; a quantity given as a program
  (the body force) also has ``subexpressions``, ``[{name, srepr, infix}, ...]`` to
  evaluate in order (each of the symbols and the names before it), its components being
  of the symbols and those names;
- ``python``: a module of numpy functions ``name(coordinates..., t)`` that imports numpy
  only (``sympy.printing.numpy.NumPyPrinter``, common subexpressions as temporaries);
- ``c``: a header and a source (``sympy.printing.c.C99CodePrinter``), one double-precision
  function per quantity, ``double STEM_name(coordinates..., t)`` for a scalar and
  ``void STEM_name(coordinates..., t, double *out)`` (row-major) otherwise; it compiles
  with ``cc -O2 -c``.

Parameters are numbers inside the expressions (as in the studies); they are listed, with
units, for reference, not passed as arguments.

Families (equations by paper label; the sympy objects reused, never re-derived):

- solute ``(morestdform)`` / ``(stabilizedmassbal)``: ``verification.solute_studies``
  cases compiled by ``mms.solute.manufacture``;
- fluid ``(massbalcurr)`` / ``(massbalance1)``: ``verification.fluid_studies`` cases built
  by ``mms.fluid_transport.fluid_manufactured`` (through the study's own ``build``);
- mechanics ``(linearmombalance)``: ``verification.mechanics_studies`` (u, fields, axes,
  law); P is the study's sympy law evaluated on its F(X), fields and axes, and the body
  force b0 = -DIV P its exact X-derivative (:func:`_body_force`: 3D b0_i = -dP_iJ/dX_J;
  axisymmetric, components (r, z), b0_r = -(dP_rR/dR + dP_rZ/dZ + (P_rR - P_thTh)/R),
  b0_z = -(dP_zR/dR + dP_zZ/dZ + P_zR/R), as ``mms.mechanics``). The study computes b0 by
  complex-step differentiation of the compiled law; the export differentiates the
  common subexpressions w_k of P by the chain rule (forward mode, ``sympy.diff`` of each
  small w_k) and is a program of the w_k and their derivatives dw_k_dX (a few hundred
  lines; substituted back into one tree it would be 0.1-17 MB of text, the 3D lower
  bound's the largest). The tests hold it to 1e-12 against the study's body force;
- coupled ``(linearmombalance)`` + ``(massbalance1)``: ``mms.coupled.manufactured_coupled``
  (``verification.coupled_studies.case_for``), and the solute and collagen of
  ``mms.coupled_species``.

A quantity a study holds only as a compiled or numerical function is not exported: it is
listed under ``gaps`` with the reason (today the interface term of the solute of
``coupled-axi-q1-upper-species``). :data:`NOT_EXPORTABLE` names the studies with no sympy
form at all.

Registry: :func:`exporters` maps a study name to a function returning a
:class:`ManufacturedProblem` (``{name: Quantity}`` with sympy expressions, symbols, units,
parameters); :func:`to_json`, :func:`python_source`, :func:`c_sources` print it and
:func:`export` writes it (atomically).
"""

from __future__ import annotations

import functools
import json
import os
from collections.abc import Callable
from dataclasses import dataclass, field

import numpy as np
import sympy as sp
from sympy.printing.c import C99CodePrinter
from sympy.printing.numpy import NumPyPrinter

from reference.atomic import atomic_path

FORMATS = ("json", "python", "c")
SCHEMA = "growthref.mms-export/1"


# --------------------------------------------------------------------------- the problem


@dataclass(frozen=True)
class Quantity:
    """One exported quantity: a sympy expression (scalar) or ``sympy.Array`` of them.

    ``definitions`` (empty for most quantities): a straight-line program, ``((symbol,
    expression), ...)`` in evaluation order, each expression of the coordinates, the time
    and the symbols defined before it; ``expr`` is then written in those symbols too
    (:attr:`program`). The printers write the program as it is (its size is that of the
    program); :attr:`components` substitutes it back, exact but, printed as a tree, up to
    tens of MB for the body force of the WLC law: evaluate it through the program
    (``sympy.lambdify(args, q.program[1], cse=lambda _: q.program)``)."""

    expr: object
    unit: str
    description: str
    definitions: tuple = ()

    @property
    def shape(self) -> tuple[int, ...]:
        return tuple(int(n) for n in self.expr.shape) if isinstance(self.expr, sp.NDimArray) \
            else ()

    @property
    def program(self) -> tuple[list, list]:
        """(definitions, components in their symbols), the components row-major."""
        if isinstance(self.expr, sp.NDimArray):
            comps = [sp.sympify(c) for c in self.expr.reshape(len(self.expr))]
        else:
            comps = [sp.sympify(self.expr)]
        return list(self.definitions), comps

    @functools.cached_property
    def components(self) -> list:
        """The components, row-major, as expressions of the coordinates and time only."""
        definitions, comps = self.program
        if not definitions:
            return comps
        full: dict = {}
        for s, e in definitions:                 # a DAG in memory: linear in the program
            full[s] = sp.sympify(e).xreplace(full)
        return [c.xreplace(full) for c in comps]


@dataclass(frozen=True)
class Parameter:
    value: float | str
    unit: str
    description: str


@dataclass
class ManufacturedProblem:
    """A study's manufactured problem: quantities of ``coordinates`` and ``time``.

    ``bounds``: the domain, (low, high) per coordinate (m). ``boundary``: sentences naming
    the exported quantity that is the data of each part of the boundary. ``gaps``:
    quantity -> why it is not exported. ``study_functions()``: the study's own numerical
    functions ``f(X, t)`` (X of shape (dim, n); result shape + (n,)) by quantity name,
    built on demand (the tests hold the exports against them)."""

    study: str
    family: str
    equation: str
    description: str
    geometry: str
    coordinates: tuple
    time: sp.Symbol
    bounds: tuple
    quantities: dict[str, Quantity]
    parameters: dict[str, Parameter]
    boundary: tuple[str, ...]
    gaps: dict[str, str] = field(default_factory=dict)
    notes: str = ""
    study_functions: Callable[[], dict] | None = None

    def __post_init__(self) -> None:
        known = set(self.coordinates) | {self.time}
        for name, q in self.quantities.items():
            if not name.isidentifier():
                raise ValueError(f"quantity name {name!r} is not an identifier")
            definitions, comps = q.program
            defined = set(known)
            for s, e in definitions:             # each uses the table and earlier names
                stray = sp.sympify(e).free_symbols - defined
                if stray or s in defined or not str(s).isidentifier():
                    raise ValueError(f"{self.study}: quantity {name!r}: definition {s} "
                                     f"uses {sorted(map(str, stray))} or redefines a name")
                defined.add(s)
            stray = set().union(*(c.free_symbols for c in comps)) - defined
            if stray:
                raise ValueError(f"{self.study}: quantity {name!r} depends on "
                                 f"{sorted(map(str, stray))}, not in the symbol table")

    @property
    def stem(self) -> str:
        """The file stem and C prefix: the study name as an identifier."""
        return self.study.replace("-", "_")

    @property
    def arguments(self) -> tuple[str, ...]:
        return tuple(str(s) for s in self.coordinates) + (str(self.time),)


def _q(expr, unit: str, description: str) -> Quantity:
    """A quantity from a sympy scalar, a list / tuple (vector) or a Matrix (a one-column
    Matrix is a vector)."""
    if isinstance(expr, sp.MatrixBase):
        expr = list(expr) if expr.shape[1] == 1 else expr.tolist()
    if isinstance(expr, (list, tuple)):
        expr = sp.ImmutableDenseNDimArray(sp.sympify(expr))
    else:
        expr = sp.sympify(expr)
    return Quantity(expr, unit, description)


def _grad(f, X) -> list:
    return [sp.diff(f, x) for x in X]


def _pointwise(f):
    """f(X, t) for a scalar t only -> f(X, t) with one t per point (X (dim, n), t (n,))."""
    def call(X, t):
        X, t = np.asarray(X, float), np.broadcast_to(np.asarray(t, float), X.shape[1:])
        return np.stack([f(X[:, k:k + 1], float(t[k]))[..., 0] for k in range(t.size)], -1)
    return call


def _description(study: str) -> tuple[str, str]:
    from verification.convergence import load_studies

    s = load_studies()[study]
    return s.equation, s.description


# --------------------------------------------------------------------------- solute


_SOLUTE_BOX = {"1d": ((0.0, 1.0),), "axisymmetric": ((0.0, 1.0), (0.0, 1.0)),
               "3d": ((0.0, 1.0),) * 3}
_SOLUTE_SIDES = {"1d": ("x = 0", "x = 1"), "axisymmetric": ("r = 1", "z = 0", "z = 1"),
                 "3d": ("the six faces",)}


def _solute(study: str, case, form: str = "standard") -> ManufacturedProblem:
    """A solute case of ``verification.solute_studies`` in the study's form (standard
    ``(morestdform)`` or original ``(massbalcurrsol)``)."""
    from mms import solute as ms
    from mms.fluxes import GAS_CONSTANT
    from verification import solute_studies as ss

    man, src_num = ss.compile_case(case, form)
    e, geo = man.expressions, case.geometry
    X, t = ms.coordinates(geo), ms.t
    rho = e["rho_s"]
    src_sym = ss._sources(case.source)[0]
    rho_sym = sp.Symbol("rho_s", positive=True)
    law = sp.sympify(src_sym(rho_sym))
    tensor = isinstance(case.D, sp.MatrixBase)
    quantities = {
        "rho_s": _q(rho, "kg/m^3", "exact solute concentration rho^s (Dirichlet data)"),
        "grad_rho_s": _q(ms.grad(rho, geo), "kg/m^4", "grad rho^s"),
        "forcing": _q(e["forcing"], "kg/m^3/s",
                      "f = d rho^s/dt + L_s(rho^s) - pi^s(rho^s), the right-hand side added "
                      f"to ({'massbalcurrsol' if form == 'original' else 'morestdform'})"),
        "source": _q(law.subs(rho_sym, rho), "kg/m^3/s",
                     f"pi^s at the exact solution; the law pi^s(rho_s) = {law}"),
        "m_f": _q(e["m_f"], "kg/m^2/s", "prescribed fluid flux m^f"),
        "rho_f": _q(e["rho_f"], "kg/m^3", "prescribed fluid concentration rho^f"),
        "grad_rho_f": _q(ms.grad(e["rho_f"], geo), "kg/m^4", "grad rho^f"),
        "div_m_f": _q(ms.div(e["m_f"], geo), "kg/m^3/s", "div m^f"),
        "div_v": _q(e["div_v"], "1/s", "div v, the solid velocity's divergence"),
        "diffusive_flux": _q(ms.diffusive_flux(case.D, ms.grad(rho, geo)), "kg/m^2/s",
                             "D grad rho^s; Neumann data h = n . diffusive_flux"),
    }
    params = {}
    if tensor:
        quantities["D"] = _q(case.D, "m^2/s", "D-bar = (R theta/M_s) F D^s F^T, in-plane "
                                              "block (r, z)")
        quantities["F"] = _q(case.F, "1", "the deformation gradient in D-bar, basis "
                                          "(e_r, e_z, e_theta)")
        params.update(D0=Parameter(case.D0, "m^2/s", "(R theta/M_s) D^s"),
                      M_s=Parameter(float(ss.M_S), "kg/mol", "solute molar mass"),
                      theta=Parameter(float(ss.THETA), "K", "temperature"),
                      R=Parameter(float(GAS_CONSTANT), "J/(mol K)", "gas constant"))
    else:
        params["D"] = Parameter(float(case.D), "m^2/s", "solute diffusivity")
    if case.source == "michaelis-menten":
        units = {"rho_cell": "kg/m^3", "k_max": "1/s", "rho_s_m": "kg/m^3"}
        params.update({k: Parameter(float(v), units[k], "Michaelis-Menten (enzymekineticseq)")
                       for k, v in ss.MM.items()})
    elif case.source == "first-order":
        params["k"] = Parameter(float(-law / rho_sym), "1/s", "first-order rate, "
                                                              "pi^s = -k rho^s")
    dirichlet = [s for s in _SOLUTE_SIDES[geo] if s.replace(" ", "") not in case.neumann]
    boundary = [f"Dirichlet rho_s on {', '.join(dirichlet)}"]
    boundary += [f"Neumann h = n . diffusive_flux (n the outward unit normal) on "
                 f"{side.replace('=', ' = ')}" for side in case.neumann]
    if geo == "axisymmetric":
        boundary.append("r = 0: the axis, natural (no condition)")
    eq, desc = _description(study)

    def study_functions():
        eye = np.eye(len(X))

        def flux(x, tt):
            return np.stack([man.neumann_flux(x, np.broadcast_to(eye[i][:, None], x.shape), tt)
                             for i in range(len(X))])

        out = {"rho_s": man.exact, "grad_rho_s": man.grad_exact, "forcing": man.forcing,
               "m_f": man.m_f, "rho_f": man.rho_f, "grad_rho_f": man.grad_rho_f,
               "div_m_f": man.div_m_f, "div_v": man.div_v, "diffusive_flux": flux,
               "source": lambda x, tt: src_num(man.exact(x, tt))[0]}
        if tensor:
            out["D"] = man.D_tensor
        return {k: _pointwise(f) for k, f in out.items()}

    return ManufacturedProblem(
        study=study, family="solute", equation=eq, description=desc, geometry=geo,
        coordinates=X, time=t, bounds=_SOLUTE_BOX[geo], quantities=quantities,
        parameters=params, boundary=tuple(boundary),
        notes=(("original form (massbalcurrsol): d rho/dt + div(rho m^f / rho^f - D grad rho) "
                "+ rho div v = pi^s(rho) + f" if form == "original" else
                "standard form (morestdform): d rho/dt - div(D grad rho) + m^f . grad rho / "
                "rho^f - rho m^f . grad rho^f / rho^f^2 = pi^s(rho) + f")
               + "; div and grad of the geometry (cylindrical without swirl when "
                 "axisymmetric)"),
        study_functions=study_functions)


def _solute_exporters() -> dict:
    from verification import solute_studies as ss

    out = {}
    for name, (geo, order, regime, *_levels) in ss._SPATIAL.items():
        out[name] = functools.partial(
            lambda n, g, k, r: _solute(n, ss.transitional_case(g, k) if r == "transitional"
                                       else ss.steady_case(g, r)), name, geo, order, regime)
    for name, (geo, *_rest) in ss._ORIGINAL.items():
        out[name] = functools.partial(
            lambda n, g: _solute(n, ss.original_case(g), form="original"), name, geo)
    for name, (factory, *_rest) in ss._VARIANTS.items():
        out[name] = functools.partial(lambda n, f: _solute(n, f()), name, factory)
    for name, (_scheme, geo, order, *_rest) in ss._TEMPORAL.items():
        out[name] = functools.partial(
            lambda n, g, k: _solute(n, ss.temporal_case(k, geometry=g)), name, geo, order)
    return {k: ("solute", v) for k, v in out.items()}


# --------------------------------------------------------------------------- fluid


_FLUID_BOUNDARY = {
    "1d": ("Dirichlet u on x = 0", "Neumann q_n = flux . n (n outward) on x = 1"),
    "axisymmetric": ("Dirichlet u on r = 1 and z = 1",
                     "Neumann q_n = flux . n (n outward) on z = 0",
                     "r = 0: the axis, natural (no flux)"),
    "3d": ("Dirichlet u on x = 0",
           "Neumann q_n = flux . n (n outward) on the other five faces"),
}


def _fluid(study: str, case_factory, configuration: str) -> ManufacturedProblem:
    """A fluid case of ``verification.fluid_studies``, built by the study's ``build``."""
    from verification import fluid_studies as fs

    case = case_factory()
    ms = fs.build(case, 2, 1, configuration=configuration)[0]
    e, X, geo = ms.exprs, case.coords, case.geometry
    current = configuration == "current"
    unknown = "rho^f (current)" if current else "rho0^f = J rho^f (reference)"
    a_unit = "m" if geo == "axisymmetric" else "1"
    quantities = {
        "u": _q(e["u"], "kg/m^3", f"the unknown {unknown} (Dirichlet data)"),
        "grad_u": _q(_grad(e["u"], X), "kg/m^4", "grad of the unknown"),
        "rho": _q(e["rho"], "kg/m^3", "the current concentration rho^f"),
        "h": _q(e["h"], "Pa", "fluid stress h(rho^f) of (Pf) with (cavitation)"),
        "flux": _q(e["flux"], "kg/m^2/s",
                   "the solver's flux k grad h (current) or K GRAD h (reference); Neumann "
                   "data q_n = flux . n"),
        "forcing": _q(e["forcing"], "kg/m^3/s", "f, the right-hand side added to the balance"),
        "source": _q(e["source"], "kg/m^3/s",
                     "Pi^f(J rho)/J (current) or Pi^f(rho0) (reference) at the exact "
                     "solution, Pi^f = -k_f (rho0^f - rho0_f_ini)"),
        "F": _q(case.F, "1", "deformation gradient (time independent)"
                + (", basis (e_r, e_z, e_theta)" if geo == "axisymmetric" else "")),
        "J": _q(e["J"], "1", "det F"),
        "a": _q(e["a"], a_unit, "measure weight of div_a m = (1/a) sum_i d(a m_i)/dx_i"),
    }
    if current:
        quantities["div_v"] = _q(case.div_v, "1/s", "div v, the solid velocity's divergence")
    params = {"D_f": Parameter(fs.MMS_PARAMS["D_f"], "s", "fluid mobility, k = D^f F F^T"),
              "kappa_f": Parameter(fs.MMS_PARAMS["kappa_f"], "Pa", "fluid bulk modulus"),
              "rho0_f_ini": Parameter(fs.MMS_PARAMS["rho0_f_ini"], "kg/m^3",
                                      "initial fluid concentration"),
              "k_f": Parameter(fs.MMS_PARAMS["k_f"], "1/s", "first-order sink rate"),
              "reading": Parameter("energy", "-", "h = kappa_f (J^* - 1), J^* <= 1")}
    eq, desc = _description(study)

    def study_functions():
        out = {"u": ms.u, "grad_u": ms.grad_u, "forcing": ms.forcing, "flux": ms.flux,
               "F": lambda x, tt: np.moveaxis(ms.F(x), (-2, -1), (0, 1)),
               "J": lambda x, tt: ms.J(x)}
        if current:
            out["div_v"] = ms.div_v
        return out

    return ManufacturedProblem(
        study=study, family="fluid", equation=eq, description=desc, geometry=geo,
        coordinates=tuple(X), time=fs.t_sym, bounds=_SOLUTE_BOX[geo],
        quantities=quantities, parameters=params, boundary=_FLUID_BOUNDARY[geo],
        notes=("current (massbalcurr): f = d rho/dt + div_a(k grad h(rho)) + rho div v - "
               "Pi^f(J rho)/J; reference (massbalance1): f = d rho0/dt + DIV_a(K GRAD "
               "h(rho0/J)) - Pi^f(rho0), K = J F^-1 k F^-T; the solver solves du/dt = "
               "source - div_a(flux) - u div v + f. MMS values of order 1 (any consistent "
               "units)"),
        study_functions=study_functions)


def _fluid_exporters() -> dict:
    from verification import fluid_studies as fs

    steady = {"1d": fs.case_1d, "axi": fs.case_axi, "3d": fs.case_3d}
    table = {f"fluid-{g}-p{k}-space": (steady[g], "current")
             for g, k in (("1d", 1), ("1d", 2), ("axi", 1), ("axi", 2), ("3d", 1))}
    table.update({"fluid-ref-1d-p1-space": (fs.case_1d_reference, "reference"),
                  "fluid-ref-axi-p1-space": (fs.case_axi_reference, "reference"),
                  "fluid-ref-axi-p2-space": (fs.case_axi_reference, "reference")})
    for name, g in (("fluid-1d-time-be", "1d"), ("fluid-1d-time-bdf2", "1d"),
                    ("fluid-1d-time-cn", "1d"), ("fluid-axi-time-bdf2", "axi"),
                    ("fluid-3d-time-bdf2", "3d")):
        table[name] = (functools.partial(steady[g], steady=False), "current")
    return {n: ("fluid", functools.partial(_fluid, n, f, c)) for n, (f, c) in table.items()}


# --------------------------------------------------------------------------- mechanics


_MECH_BOX = {"3d": ((0.5, 1.5), (0.5, 1.5), (0.0, 1.0)),
             "axisymmetric": ((0.5, 1.5), (0.0, 1.0))}


def _gradient(e, X, grads: dict, directions, name: str, defs: list) -> list:
    """Forward-mode d e/dX_K for K in ``directions``: e an expression of X (and t) and of
    symbols s defined before it, whose gradients ``grads[s]`` (atoms, one per coordinate)
    are known. Partials used in two or more directions are named (``d{name}_d{s}``); the
    new definitions are appended to ``defs``. Returns one expression per direction."""
    e = sp.sympify(e)
    inner = [v for v in e.free_symbols
             if v in grads and any(grads[v][K] != 0 for K in directions)]
    partial = {}
    for v in sorted(inner, key=str):
        pv = sp.diff(e, v)
        if not (pv.is_Atom or sum(grads[v][K] != 0 for K in directions) < 2):
            sym = sp.Symbol(f"d{name}_d{v}")
            defs.append((sym, pv))
            pv = sym
        partial[v] = pv
    out = []
    for K in directions:
        g = sp.diff(e, X[K]) + sp.Add(*(partial[v] * grads[v][K] for v in partial))
        if g.has(sp.Derivative, sp.Subs):
            raise RuntimeError(f"unevaluated derivative in d{name}/d{X[K]}: {g}")
        out.append(g)
    return out


def _body_force(P, X, geometry: str, *, hoop: bool = True) -> Quantity:
    """b0 = -DIV P of the 3x3 sympy matrix P(X[, t]) (the exported ``P``), as a program.

    P is split into common subexpressions w_k (``sympy.cse``) and each is differentiated
    in X by the chain rule (forward mode: dw_k/dX_J = d w_k/dX_J|explicit + sum_l
    (d w_k/d w_l) dw_l/dX_J, every partial from ``sympy.diff`` of one small expression),
    exact as ``sympy.diff`` of the substituted P and linear in its size. The divergence is
    that of ``mms.mechanics``: 3D (DIV P)_i = dP_iJ/dX_J; axisymmetric (r, z, no twist)
    (DIV P)_r = dP_rR/dR + dP_rZ/dZ + (P_rR - P_thTh)/R, (DIV P)_z = dP_zR/dR + dP_zZ/dZ
    + P_zR/R. t, if present, is a parameter (DIV in X only). ``hoop=False`` drops the
    hoop terms (the /R terms): a wrong body force, the tests' negative control."""
    X = list(X)
    dim = len(X)
    reps, exprs = sp.cse(list(P), symbols=sp.numbered_symbols("w"), order="none")
    defs: list = []
    grads: dict = {}

    def atom(g, sym):
        if g.is_Atom:
            return g
        defs.append((sym, g))
        return sym

    for s, e in reps:
        defs.append((s, e))
        g = _gradient(e, X, grads, range(dim), str(s), defs)
        grads[s] = [atom(gJ, sp.Symbol(f"d{s}_d{X[J]}")) for J, gJ in enumerate(g)]
    Pm = sp.Matrix(3, 3, exprs)

    def dP(i, J):
        return _gradient(Pm[i, J], X, grads, [J], f"P{i}{J}", defs)[0]

    if geometry == "3d":
        b = [-sum(dP(i, J) for J in range(3)) for i in range(3)]
    else:
        R = X[0]
        hoop_r, hoop_z = ((Pm[0, 0] - Pm[2, 2]) / R, Pm[1, 0] / R) if hoop else (0, 0)
        b = [-(dP(0, 0) + dP(0, 1) + hoop_r), -(dP(1, 0) + dP(1, 1) + hoop_z)]
    # keep the definitions the components need (no unused temporaries in the C)
    needed = set().union(*(sp.sympify(c).free_symbols for c in b))
    kept = []
    for sym, e in reversed(defs):
        if sym in needed:
            kept.append((sym, e))
            needed |= e.free_symbols
    basis = " (r, z)" if geometry == "axisymmetric" else ""
    what = ("body force b0 = -DIV P per unit reference volume" + basis + ", the source "
            "that makes u exact in DIV P + b0 = 0; ")
    what += ("(DIV P)_r = dP_rR/dR + dP_rZ/dZ + (P_rR - P_thTh)/R, (DIV P)_z = dP_zR/dR + "
             "dP_zZ/dZ + P_zR/R" if geometry == "axisymmetric" else "(DIV P)_i = dP_iJ/dX_J")
    what += "; a program: the subexpressions w_k of P and their derivatives dw_k_dX, in order"
    return Quantity(sp.ImmutableDenseNDimArray(b), "N/m^3", what, tuple(reversed(kept)))


def _first_piola(u, X, geometry: str, law, fields: dict, axes) -> sp.Matrix:
    """P(F(u), q, N): the study's sympy law (F, q, N) -> P on its own F(X), fields and
    axes (the substitution ``mms.mechanics.manufactured_mechanics`` compiles)."""
    from mms.mechanics import FIELD_SYMBOLS, deformation_gradient

    Fs = sp.Matrix(3, 3, lambda i, j: sp.Symbol(f"F_{i}{j}", real=True))
    qs = {n: sp.Symbol(n, positive=True) for n in FIELD_SYMBOLS}
    Ns = sp.Matrix(3, 3, lambda i, j: sp.Symbol(f"N_{i}{j}", real=True))
    F = deformation_gradient(u, X, geometry)
    sub = {Fs[i, j]: F[i, j] for i in range(3) for j in range(3)}
    sub.update({qs[n]: sp.sympify(fields[n]) for n in FIELD_SYMBOLS})
    sub.update({Ns[i, j]: axes[i, j] for i in range(3) for j in range(3)})
    return law(Fs, qs, Ns).xreplace(sub)


def _wlc_parameters() -> dict:
    from reference.parameters import TENDON

    p = TENDON
    return {"NkT": Parameter(p.NkT, "Pa", "N k theta, the network's energy scale (wlcmeq)"),
            "A": Parameter(p.A, "length unit", "persistence length (ratios enter)"),
            "L": Parameter(p.L, "length unit", "contour length"),
            "a": Parameter(p.a, "length unit", "unit-cell side along N_1"),
            "b": Parameter(p.b, "length unit", "unit-cell side along N_2"),
            "c": Parameter(p.c, "length unit", "unit-cell side along N_3"),
            "gamma": Parameter(p.gamma, "Pa", "bulk compressibility factor"),
            "beta": Parameter(p.beta, "-", "bulk compressibility exponent"),
            "reference_coefficient": Parameter("stress-free", "-", "kappa = W_chain'(r0)/(4 r0)")}


def _mechanics_quantities(u, X, geometry: str, fields: dict, axes, P) -> dict:
    from mms.mechanics import FIELD_SYMBOLS, deformation_gradient

    basis = ", components (r, z, theta)" if geometry == "axisymmetric" else ""
    out = {"u": _q(u, "m", "exact displacement (Dirichlet data)"),
           "grad_u": _q([[sp.diff(ui, x) for x in X] for ui in u], "1",
                        "GRAD u, [i, J] = du_i/dX_J"),
           "F": _q(deformation_gradient(u, X, geometry), "1",
                   "deformation gradient" + basis + " (hoop stretch 1 + u_r/R)" * (
                       geometry == "axisymmetric"))}
    units = {"rho0_c": "kg/m^3", "rho0_c_ini": "kg/m^3", "rho0_f": "kg/m^3",
             "rho0_f_sat": "kg/m^3"}
    for n in FIELD_SYMBOLS:
        out[n] = _q(fields[n], units[n], f"the field {n} of the law")
    out["axes"] = _q(axes, "1", "unit-cell axes, rows N_1, N_2, N_3" + basis)
    out["P"] = _q(P, "Pa", "first Piola stress of the exact solution" + basis
                  + "; traction data T0 = P N")
    out["body_force"] = _body_force(P, X, geometry)
    return out


def _mechanics(study: str, geometry: str, fluid: str, interface: str = "aligned",
               locking: bool = False, finite: bool = False) -> ManufacturedProblem:
    from verification import mechanics_studies as mst

    amplitude = mst.FINITE_AMPLITUDE if finite else 1
    X = mst.X3 if geometry == "3d" else mst.XA
    if locking:
        case = mst.locking_case()
        u, fields = mst.isochoric_displacement(), case.fields
        law = mst.symbolic_law("collagen")         # P^c only, as locking_case
    else:
        u = mst.exact_displacement(geometry, amplitude)
        fields = mst._exact_fields(geometry, True, interface, amplitude)
        law = mst.symbolic_law(fluid)
    axes = mst._axes_sym(geometry)
    P = _first_piola(u, X, geometry, law, fields, axes)
    params = _wlc_parameters()
    params["rho_ini"] = Parameter(mst.RHO_INI, "kg/m^3", "initial concentrations")
    if fluid == "upper" and not locking:
        params["kappa_f"] = Parameter(mst.KAPPA_F_MMS, "Pa", "fluid bulk modulus (Pf)")
    boundary = ("Dirichlet u on the whole boundary",)
    notes = (f"DIV P + b0 = 0, P = WLC collagen with growth + the {fluid}-bound fluid "
             f"(verification.mechanics_studies.symbolic_law)")
    if locking:
        boundary = ("Dirichlet u on z = 0",
                    "traction T0 = P N (N the outward unit normal) on the other five faces")
        notes = ("isochoric u, no growth: the fluid stress (upper bound, no cavitation, "
                 "kappa_f = ratio x the network bulk modulus) is 0 at the exact solution for "
                 "every kappa_f, so P = P^c")
    elif interface == "cut":
        notes += "; the cavitation switch s = cos(pi Z) + 0.3 (R - 1) cuts elements"
    if amplitude != 1:
        notes += f"; finite strain: u = {amplitude} x the small-strain u"
    eq, desc = _description(study)

    def study_functions():
        kw = {"amplitude": amplitude} if amplitude != 1 else {}
        m = case if locking else mst.manufactured(geometry, fluid, interface=interface, **kw)
        return {"u": lambda x, tt: m.displacement(x),
                "grad_u": lambda x, tt: m.grad_displacement(x),
                "F": lambda x, tt: m.deformation_gradient(x),
                "P": lambda x, tt: m.first_piola(x),
                "body_force": lambda x, tt: m.body_force(x)}

    return ManufacturedProblem(
        study=study, family="mechanics", equation=eq, description=desc, geometry=geometry,
        coordinates=tuple(X), time=sp.Symbol("t", real=True), bounds=_MECH_BOX[geometry],
        quantities=_mechanics_quantities(u, X, geometry, fields, axes, P),
        parameters=params, boundary=boundary, notes=notes, study_functions=study_functions)


def _mechanics_exporters() -> dict:
    out = {}
    for g, tag in (("3d", "3d"), ("axisymmetric", "axi")):
        for k in (1, 2):
            for f in ("upper", "lower"):
                out[f"mech-{tag}-q{k}-{f}"] = (g, f, {})
        for f in ("lower", "upper"):
            out[f"mech-{tag}-q2-{f}-fbar"] = (g, f, {})
    out["mech-axi-q2-upper-cut"] = ("axisymmetric", "upper", {"interface": "cut"})
    for k in (1, 2):
        out[f"mech-axi-q{k}-upper-finite"] = ("axisymmetric", "upper", {"finite": True})
    out["mech-locking"] = ("3d", "upper", {"locking": True})
    out["mech-3d-q1-paper-kappa"] = ("3d", "upper", {"locking": True})   # the same case
    return {n: ("mechanics", functools.partial(_mechanics, n, g, f, **kw))
            for n, (g, f, kw) in out.items()}


# --------------------------------------------------------------------------- coupled


# keys of ``ManufacturedCoupled.exprs`` exported when present, with their gap otherwise
_COUPLED_OPTIONAL = {
    "fluid_forcing": ("forcing", "kg/m^3/s",
                      "f_f = d rho0_f/dt + div_M - Pi^f, Pi^f = -k_f (rho0_f - rho0_f_ini)"),
    "interface_source": ("jump", "kg/m^2/s",
                         "f_Gamma = [[M . n]] on the interface s = 0 (upper bound)"),
}


def _coupled(study: str, geometry: str, fluid: str, time_dependent: bool,
             species: bool = False) -> ManufacturedProblem:
    from mms.coupled import _level_set
    from mms.mechanics import FIELD_SYMBOLS
    from verification import coupled_studies as cst
    from verification import mechanics_studies as mst

    if species:
        from verification.coupled_species_studies import species_case

        spc = species_case(geometry)
        case = spc.base
    else:
        case = cst.case_for(geometry, fluid, time_dependent=time_dependent)
    (X, T), e, fl = case.symbols, case.exprs, case.fields
    fields = {n: fl[n] for n in FIELD_SYMBOLS}
    axes = mst._axes_sym(geometry)
    law = mst.symbolic_law(fluid, float(fl["kappa_f"]))
    P = _first_piola(e["u"], X, geometry, law, fields, axes)
    quantities = _mechanics_quantities(e["u"], X, geometry, fields, axes, P)
    quantities["rho0_f"] = _q(e["rho0_f"], "kg/m^3",
                              "exact reference fluid concentration rho0^f (Dirichlet data)")
    quantities["grad_rho0_f"] = _q(_grad(e["rho0_f"], X), "kg/m^4", "GRAD rho0^f")
    quantities["p"] = _q(e["p"], "Pa", "exact fluid pressure p, tension positive "
                                       "(Dirichlet data): " + (
                                           "h(J^*) with (cavitation)" if fluid == "upper"
                                           else "tr(sigma^c)/3 (equalpr)"))
    quantities["grad_p"] = _q(_grad(e["p"], X), "Pa/m", "GRAD p")
    quantities["M"] = _q(e["M"], "kg/m^2/s", "fluid flux M^f = D_f J GRAD p (fluidflux)")
    quantities["div_M"] = _q(e["div_M"], "kg/m^3/s", "DIV M^f (reference divergence)")
    gaps = {}
    for name, (key, unit, what) in _COUPLED_OPTIONAL.items():
        if name == "interface_source" and fluid != "upper":
            continue
        if key in e:
            quantities[name] = _q(e[key], unit, what)
        else:
            gaps[name] = (f"{what}: mms.coupled.manufactured_coupled compiles it and keeps no "
                          f"sympy expression (not in ManufacturedCoupled.exprs)")
    if fluid == "upper":
        quantities["level_set"] = _q(_level_set(geometry, case.interface, X), "1",
                                     "s(X): cavitated (p = 0) where s > 0, compressed where "
                                     "s < 0; the interface s = 0")
    params = _wlc_parameters()
    units = {"kappa_f": ("Pa", "fluid bulk modulus"), "D_f": ("s", "fluid mobility"),
             "k_f": ("1/s", "first-order sink rate"),
             "rho0_f_ini": ("kg/m^3", "initial fluid concentration")}
    params.update({k: Parameter(float(fl[k]), *units[k]) for k in units})
    boundary = ["Dirichlet u, rho0_f and p on the whole boundary"]
    if fluid == "upper":
        boundary.append("interior: the interface source f_Gamma on z = 1/2 (s = 0)")
    notes = ("reference configuration, DIV P + b0 = 0 and d rho0^f/dt = Pi^f - DIV M^f + f_f "
             "(mms.coupled)")
    if time_dependent:
        notes += "; u = (1 + t/2) u_0(X), q(t) = 1 + 0.3 sin(2t) in rho0^f"
    if species:
        quantities.update(_species_quantities(spc, X, T, geometry))
        units = {"D_s": "m^2/s", "rho_cell": "kg/m^3", "k_max": "1/s", "rho_s_m": "kg/m^3",
                 "growth_rate": "1/s"}
        params.update({k: Parameter(float(v), units[k], "solute / collagen "
                                                        "(mms.coupled_species)")
                       for k, v in spc.params.items()})
        boundary[0] = "Dirichlet u, rho0_f, p and rho_s on the whole boundary (rho0_c: none)"
        if fluid == "upper":
            gaps["solute_interface_source"] = ("advective_factor x f_Gamma on z = 1/2: "
                                               "f_Gamma is a gap (interface_source)")
        notes += ("; solute d(J rho^s)/dt = Pi^s - DIV M^s + f_s, collagen d rho0^c/dt = "
                  "-Pi^s + f_c, rho0^c = rho0^c(X) (1 + growth_rate t)")
    eq, desc = _description(study)

    def study_functions():
        out = {"u": case.displacement, "grad_u": case.grad_displacement,
               "F": case.mechanics.deformation_gradient, "P": case.first_piola,
               "rho0_f": case.rho0_f, "grad_rho0_f": case.grad_rho0_f, "p": case.pressure,
               "grad_p": case.grad_pressure, "M": case.flux, "level_set": case.level_set,
               "body_force": case.body_force}
        if species:
            out.update(rho_s=spc.rho_s, grad_rho_s=spc.grad_rho_s, rho0_c=spc.rho0_c,
                       grad_rho0_c=spc.grad_rho0_c, solute_forcing=spc.solute_forcing,
                       collagen_forcing=spc.collagen_forcing,
                       advective_factor=spc.advective_factor)
        return out

    return ManufacturedProblem(
        study=study, family="coupled", equation=eq, description=desc, geometry=geometry,
        coordinates=tuple(X), time=T, bounds=_MECH_BOX[geometry], quantities=quantities,
        parameters=params, boundary=tuple(boundary), gaps=gaps, notes=notes,
        study_functions=study_functions)


def _species_quantities(spc, X, T, geometry: str) -> dict:
    """The solute and collagen of ``mms.coupled_species``: ``species_forcing`` called with
    the arguments ``manufactured_species`` passes it."""
    from mms.coupled_species import exact_solute, species_forcing

    e, prm = spc.base.exprs, spc.params
    rs = exact_solute(X, T, geometry)
    out = species_forcing(geometry=geometry, X=X, T=T, u=e["u"], rho0_f=e["rho0_f"],
                          M_f=e["M"], div_M_f=e["div_M"], rho_s=rs, rho0_c=e["rho0_c"],
                          D_s=sp.Float(prm["D_s"]), rho_cell=sp.Float(prm["rho_cell"]),
                          k_max=sp.Float(prm["k_max"]), rho_s_m=sp.Float(prm["rho_s_m"]))
    return {"rho_s": _q(rs, "kg/m^3", "exact solute concentration rho^s (current; "
                                      "Dirichlet data)"),
            "grad_rho_s": _q(_grad(rs, X), "kg/m^4", "GRAD rho^s"),
            "grad_rho0_c": _q(_grad(e["rho0_c"], X), "kg/m^4", "GRAD rho0^c"),
            "solute_flux": _q(out["flux_s"], "kg/m^2/s",
                              "M^s = -J D C^-1 GRAD rho^s + (J rho^s/rho0^f) M^f"),
            "solute_source": _q(out["Pi_s"], "kg/m^3/s", "Pi^s = J pi^s (enzymekineticseq)"),
            "solute_forcing": _q(out["f_s"], "kg/m^3/s", "f_s, the solute balance's forcing"),
            "collagen_forcing": _q(out["f_c"], "kg/m^3/s", "f_c, the collagen balance's "
                                                           "forcing"),
            "advective_factor": _q(out["advective_factor"], "1", "J rho^s / rho0^f")}


def _coupled_exporters() -> dict:
    table = {"coupled-axi-q1-lower": ("axisymmetric", "lower", False),
             "coupled-axi-q1-upper": ("axisymmetric", "upper", False),
             "coupled-axi-q2-upper": ("axisymmetric", "upper", False),
             "coupled-3d-q1-upper": ("3d", "upper", False),
             "coupled-axi-q1-upper-transient": ("axisymmetric", "upper", True),
             "coupled-axi-q1-upper-be": ("axisymmetric", "upper", True),
             "coupled-axi-q1-upper-bdf2": ("axisymmetric", "upper", True)}
    out = {n: ("coupled", functools.partial(_coupled, n, *spec)) for n, spec in table.items()}
    out["coupled-axi-q1-upper-species"] = (
        "coupled", functools.partial(_coupled, "coupled-axi-q1-upper-species", "axisymmetric",
                                     "upper", True, species=True))
    return out


# --------------------------------------------------------------------------- registry


NOT_EXPORTABLE = {
    f"collagen-time-{s}": ("the driver rho0^f(t), the source Pi^c(t) and the exact rho0^c "
                           "are local variables of verification.fluid_studies."
                           "collagen_time_study (no module-level sympy object to import)")
    for s in ("be", "bdf2", "cn")}
NOT_EXPORTABLE.update({
    f"fluid-{g}-cavitating": ("a piecewise field (rho^f drops by 0.05 across the cavitation "
                              "switch): its two branches are manufactured separately and "
                              "joined numerically (verification.fluid_studies."
                              "cavitating_manufactured); no single sympy expression")
    for g in ("1d-p1", "1d-p2", "axi-p1")})


@functools.cache
def exporters() -> dict[str, tuple[str, Callable[[], ManufacturedProblem]]]:
    """study name -> (family, function building its :class:`ManufacturedProblem`)."""
    out = {}
    for part in (_solute_exporters, _fluid_exporters, _mechanics_exporters,
                 _coupled_exporters):
        out.update(part())
    return out


def manufactured_problem(study: str) -> ManufacturedProblem:
    """The exported form of ``study``'s manufactured problem (KeyError naming it)."""
    table = exporters()
    if study not in table:
        why = NOT_EXPORTABLE.get(study)
        raise KeyError(f"{study!r} is not exportable" + (f": {why}" if why else ""))
    return table[study][1]()


# --------------------------------------------------------------------------- printing


def _cse(components: list):
    return sp.cse(components, symbols=sp.numbered_symbols("tmp"), order="none")


class _NumPyPrinter(NumPyPrinter):
    def _print_Float(self, expr):                  # every bit of a double
        return repr(float(expr))


class _CPrinter(C99CodePrinter):
    def _print_Float(self, expr):
        return repr(float(expr))


def _infix(expr) -> str:
    """sympy's ``str`` with ``^`` for ``**``."""
    return str(expr).replace("**", "^")


def to_json(problem: ManufacturedProblem) -> dict:
    """The JSON record of a problem (module docstring)."""
    from reference import __version__

    def symbol(s, unit, what):
        return {"name": str(s), "unit": unit, "description": what,
                "assumptions": {k: v for k, v in s.assumptions0.items()
                                if k in ("real", "positive", "nonnegative")}}

    def quantity(q: Quantity) -> dict:
        definitions, comps = q.program
        free = set().union(*(c.free_symbols for c in comps),
                           *(sp.sympify(e).free_symbols for _, e in definitions))
        out = {"unit": q.unit, "description": q.description, "shape": list(q.shape),
               "depends_on": [a for a in problem.arguments
                              if any(str(s) == a for s in free)]}
        if definitions:
            out["subexpressions"] = [{"name": str(s), "srepr": sp.srepr(e),
                                      "infix": _infix(e)} for s, e in definitions]
        out["components"] = [{"srepr": sp.srepr(c), "infix": _infix(c)} for c in comps]
        return out

    return {
        "schema": SCHEMA, "study": problem.study, "family": problem.family,
        "equation": problem.equation, "description": problem.description,
        "geometry": problem.geometry, "notes": problem.notes,
        "symbols": {"coordinates": [symbol(s, "m", "coordinate") for s in problem.coordinates],
                    "time": symbol(problem.time, "s", "time")},
        "domain": {str(s): list(b) for s, b in zip(problem.coordinates, problem.bounds)},
        "boundary": list(problem.boundary),
        "parameters": {k: vars(p) for k, p in problem.parameters.items()},
        "quantities": {k: quantity(q) for k, q in problem.quantities.items()},
        "layout": ("components row-major; vectors (dim,), tensors (3, 3) [i, J]; a quantity "
                   "with subexpressions is a program: evaluate them in order (each of the "
                   "symbols and the names before it), then the components (of the symbols "
                   "and the names)"),
        "gaps": dict(problem.gaps),
        "generated_by": {"growthref": __version__, "sympy": sp.__version__},
    }


def _header_lines(problem: ManufacturedProblem) -> list[str]:
    domain = " x ".join(f"{s} in [{a:g}, {b:g}]"
                        for s, (a, b) in zip(problem.coordinates, problem.bounds))
    lines = [(f"Manufactured problem of the study {problem.study} ({problem.family}, "
              f"{problem.equation}): {problem.description}."),
             (f"Coordinates {', '.join(map(str, problem.coordinates))} (m), time "
              f"{problem.time} (s); domain {domain}."),
             f"Notes: {problem.notes}.", "Boundary:"]
    lines += [f"  {b}" for b in problem.boundary]
    lines.append("Parameters (fixed in the expressions):")
    lines += [f"  {k} = {p.value} {p.unit}: {p.description}"
              for k, p in problem.parameters.items()]
    if problem.gaps:
        lines.append("Not exported (gaps):")
        lines += [f"  {k}: {why}" for k, why in problem.gaps.items()]
    return lines


def python_source(problem: ManufacturedProblem) -> str:
    """A module of numpy functions, one per quantity, importing numpy only."""
    from reference import __version__

    printer = _NumPyPrinter({"fully_qualified_modules": True})
    args = ", ".join(problem.arguments)
    doc = _header_lines(problem) + [
        "", (f"Every function takes ({args}): floats or numpy arrays broadcast together, and "
             "returns an array of shape SHAPE + the broadcast shape "
             "(QUANTITIES[name]['shape'])."),
        f"Generated by growthref {__version__} with sympy {sp.__version__}; do not edit."]
    meta = {k: {"shape": q.shape, "unit": q.unit, "description": q.description}
            for k, q in problem.quantities.items()}
    out = ['"""' + "\n".join(doc).replace('"""', "'''").replace("\\", "\\\\") + '\n"""',
           "", "import numpy", "",
           f"STUDY = {problem.study!r}", f"ARGUMENTS = {problem.arguments!r}",
           f"PARAMETERS = {({k: vars(p) for k, p in problem.parameters.items()})!r}",
           f"QUANTITIES = {meta!r}", f"GAPS = {dict(problem.gaps)!r}", "", "",
           "def _result(shape, components, *args):",
           "    base = numpy.broadcast_shapes(*(numpy.shape(a) for a in args))",
           "    flat = [numpy.broadcast_to(numpy.asarray(c, dtype=float), base)",
           "            for c in components]",
           "    return numpy.stack(flat).reshape(tuple(shape) + base)"]
    for name, q in problem.quantities.items():
        definitions, comps = q.program
        reps, exprs = _cse(comps)
        out += ["", "", f"def {name}({args}):", f'    """{q.description} ({q.unit}); '
                f'shape {q.shape}."""'.replace("\\", "\\\\")]
        out += [f"    {s} = {printer.doprint(v)}" for s, v in definitions + reps]
        body = ", ".join(printer.doprint(v) for v in exprs)
        out.append(f"    return _result({q.shape!r}, [{body}], {args})")
    return "\n".join(out) + "\n"


def c_sources(problem: ManufacturedProblem) -> tuple[str, str]:
    """(header, source): one C99 function per quantity, double precision."""
    from reference import __version__

    printer = _CPrinter()
    stem, guard = problem.stem, problem.stem.upper() + "_H"
    params = ", ".join(f"double {a}" for a in problem.arguments)
    doc = _header_lines(problem) + [
        "", ("Scalars: double STEM_name(coordinates..., t); otherwise void STEM_name("
             "coordinates..., t, double *out), out row-major with the number of components "
             "given."),
        f"Generated by growthref {__version__} with sympy {sp.__version__}; do not edit."]
    comment = "/*\n" + "\n".join(f" * {line}".rstrip() for line in doc).replace("*/", "* /") \
        + "\n */"
    head = [comment, f"#ifndef {guard}", f"#define {guard}", ""]
    src = [comment, "#include <math.h>", f'#include "{stem}.h"', "",
           "#ifndef M_PI", "#define M_PI 3.14159265358979323846", "#endif",
           "#ifndef M_E", "#define M_E 2.71828182845904523536", "#endif"]
    for name, q in problem.quantities.items():
        n = len(q.program[1])
        what = f"{name}: {q.description} ({q.unit})".replace("*/", "* /")
        if q.shape:
            sig = f"void {stem}_{name}({params}, double *out)"
            what += f"; shape {q.shape}, out[{n}] row-major"
        else:
            sig = f"double {stem}_{name}({params})"
        head += [f"/* {what} */", sig + ";", ""]
        definitions, comps = q.program
        reps, exprs = _cse(comps)
        reps = definitions + reps
        used = set().union(*(v.free_symbols for v in exprs),
                           *(sp.sympify(v).free_symbols for _, v in reps))
        body = [f"   const double {s} = {printer.doprint(v)};" for s, v in reps]
        body += [f"   (void){a};" for a in problem.arguments
                 if a not in {str(s) for s in used}]
        if q.shape:
            body += [f"   out[{i}] = {printer.doprint(v)};" for i, v in enumerate(exprs)]
        else:
            body.append(f"   return {printer.doprint(exprs[0])};")
        src += ["", sig, "{", *body, "}"]
    head.append(f"#endif /* {guard} */")
    return "\n".join(head) + "\n", "\n".join(src) + "\n"


def _write_text(path: str, text: str) -> None:
    with atomic_path(path) as tmp, open(tmp, "w") as fh:
        fh.write(text)


def export(study: str | ManufacturedProblem, fmt: str, out_dir: str) -> list[str]:
    """Write ``study``'s problem in format ``fmt`` into ``out_dir``; returns the paths
    (``STEM.json``; ``STEM.py``; ``STEM.h`` and ``STEM.c``; STEM the study name with
    ``-`` -> ``_``)."""
    if fmt not in FORMATS:
        raise ValueError(f"format must be one of {FORMATS}, got {fmt!r}")
    problem = study if isinstance(study, ManufacturedProblem) else manufactured_problem(study)
    base = os.path.join(out_dir, problem.stem)
    if fmt == "json":
        files = {base + ".json": json.dumps(to_json(problem), indent=1) + "\n"}
    elif fmt == "python":
        files = {base + ".py": python_source(problem)}
    else:
        header, source = c_sources(problem)
        files = {base + ".h": header, base + ".c": source}
    for path, text in files.items():
        _write_text(path, text)
    return list(files)
