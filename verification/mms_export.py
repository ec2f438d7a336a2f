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
  by ``mms.fluid_transport.fluid_manufactured`` (through the study's own ``build``); the
  ``fluid-*-cavitating`` studies' piecewise field from ``cavitating_manufactured``, whose
  two branches (each manufactured on its own smooth field) are joined here as sympy
  ``Piecewise((compressed, s >= 0), (cavitated, True))`` on the exact level set s
  (``cavitation_level_set``, exported as ``level_set``; no numerical root): numpy prints
  it with ``select``, C with ternaries;
- collagen ``(massbalance1)`` without transport, the ``collagen-time-*`` studies: the ODE
  d rho0^c/dt = Pi^c(t) of ``verification.fluid_studies.collagen_time_case`` (the study's
  sympy driver, Pi^c and its integral), no coordinates (functions of t only), the time
  interval [0, t_end] as the domain, the initial value as the "boundary", one vector
  component per point of the study's batch of three;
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
  (``verification.coupled_studies.case_for``; the upper bound's interface source f_Gamma =
  [[M^f . n]] from its sympy ``jump``), and the solute and collagen of
  ``mms.coupled_species`` (the five-field studies ``coupled-axi-q1-upper-species`` and
  ``coupled-axi-q1-upper-strain-energy``): ``species_forcing`` with the reaction the case
  carries (``spc.reaction``: Michaelis-Menten ``(enzymekineticseq)``, or the strain-energy
  source ``(strainsrc)``, whose psi_F is exported too), its constants with their units,
  Pi^s, Pi^c, and the solute's interface source advective_factor x f_Gamma on z = 1/2
  (what ``verification.coupled_studies.interface_supply`` integrates).

A quantity a study holds only as a compiled or numerical function is not exported: it is
listed under ``gaps`` with the reason (none today). :data:`NOT_EXPORTABLE` names the
studies with no sympy form at all (none today).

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
    value: float | str | tuple
    unit: str
    description: str


@dataclass
class ManufacturedProblem:
    """A study's manufactured problem: quantities of ``coordinates`` and ``time``.

    ``bounds``: the domain, (low, high) per coordinate (m); no coordinates (an ODE in
    time, ``coordinates == ()``): ``time_interval`` (low, high) (s) is the domain (None:
    not stated). ``boundary``: sentences naming the exported quantity that is the data of
    each part of the boundary (of an ODE: its initial value). ``gaps``:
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
    time_interval: tuple | None = None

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


def _join(compressed, cavitated, condition):
    """Piecewise((compressed, condition), (cavitated, True)), per component of a Matrix;
    an expression both branches share (F, J, a) stays as it is."""
    if isinstance(compressed, sp.MatrixBase):
        return sp.Matrix(compressed.shape[0], compressed.shape[1],
                         [_join(a, c, condition) for a, c in zip(compressed, cavitated)])
    a, c = sp.sympify(compressed), sp.sympify(cavitated)
    return a if a == c else sp.Piecewise((a, condition), (c, True))


def _cavitating_exprs(case, ms) -> tuple[dict, object]:
    """The joined expressions of a ``fluid-*-cavitating`` case and its level set s: each
    quantity Piecewise((compressed branch, s >= 0), (cavitated branch, True)), the two
    branches ``verification.fluid_studies.cavitating_manufactured`` built (``exprs``) and
    the condition of the case's own field (``case.u``)."""
    from verification import fluid_studies as fs

    (ua, on), (uc, _) = case.u.args
    ea, ec = ms.exprs["compressed"], ms.exprs["cavitated"]
    s = fs.cavitation_level_set(case.geometry, case.coords)
    if (sp.sympify(ea["u"]) != ua or sp.sympify(ec["u"]) != uc
            or case.u != sp.Piecewise((ua, s >= 0), (uc, True))):
        raise RuntimeError(f"{case.name}: the branches are not those of the case's field")
    e = {k: _join(ea[k], ec[k], on) for k in ea}
    e["u"] = case.u                               # the study's own Piecewise field
    return e, s


def _fluid(study: str, case_factory, configuration: str) -> ManufacturedProblem:
    """A fluid case of ``verification.fluid_studies``, built by the study's ``build``; a
    cavitating case (a Piecewise field) from ``cavitating_manufactured``, its branches
    joined as sympy Piecewise on the level set s (:func:`_cavitating_exprs`)."""
    from reference.transport.fluid import first_order_sink, fluid_stress_law
    from verification import fluid_studies as fs

    case = case_factory()
    cavitating = isinstance(case.u, sp.Piecewise)
    if cavitating:
        ms = fs.cavitating_manufactured(case)
        e, level = _cavitating_exprs(case, ms)
    else:
        ms = fs.build(case, 2, 1, configuration=configuration)[0]
        e = ms.exprs
    X, geo = case.coords, case.geometry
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
    notes = ("current (massbalcurr): f = d rho/dt + div_a(k grad h(rho)) + rho div v - "
             "Pi^f(J rho)/J; reference (massbalance1): f = d rho0/dt + DIV_a(K GRAD "
             "h(rho0/J)) - Pi^f(rho0), K = J F^-1 k F^-T; the solver solves du/dt = "
             "source - div_a(flux) - u div v + f. MMS values of order 1 (any consistent "
             "units)")
    if cavitating:
        quantities["level_set"] = _q(level, "1", "s: the compressed branch where s >= 0 "
                                                 "(rho^f >= rho0_f_ini), the cavitated where "
                                                 "s < 0; the switch s = 0")
        jump = sp.simplify(case.u.args[0][0] - case.u.args[1][0])
        params["cavitation_surface"] = Parameter(
            float(fs.CAVITATION_SURFACE), "m" if geo == "1d" else "(MMS units)",
            "the switch s = 0 at " + ("x = 43/100" if geo == "1d" else
                                      "(r^2 + z)/2 = 43/100") + " (exact, a rational)")
        params["cavitation_jump"] = Parameter(float(jump), "kg/m^3",
                                              "rho^f drops by this across s = 0 onto the "
                                              "cavitated side (CAVITATION_JUMP)")
        notes += ("; a piecewise field across the cavitation switch: rho^f - rho0_f_ini = "
                  f"2 s^3 where s >= 0, 2 s^3 - {jump} where s < 0, s = level_set = "
                  f"{level}. Every quantity is Piecewise((compressed branch, s >= 0), "
                  "(cavitated branch, True)), the two branches manufactured separately "
                  "(verification.fluid_studies.cavitating_manufactured, each with the "
                  "cavitation switch of h in its law, nested Piecewise) and joined on the "
                  "explicit level set: the switch location is exact (no root found "
                  "numerically). h and the flux are continuous and 0 on s = 0 (only rho^f "
                  "jumps), so the weak form has no interface term: the branch-wise forcing "
                  "is the whole data; grad_u is the branch-wise gradient (the jump's "
                  "Dirac part is not in it). The study discretises with stress nodal, "
                  "reaction lumped")
    eq, desc = _description(study)

    def study_functions():
        p = fs.MMS_PARAMS
        law = fluid_stress_law(rho0_f_ini=p["rho0_f_ini"], kappa_f=p["kappa_f"])
        if current:
            src = first_order_sink(J=ms.J, rho0_f_ini=p["rho0_f_ini"], k_f=p["k_f"])
            rho = ms.u
        else:
            src = first_order_sink(J=None, rho0_f_ini=p["rho0_f_ini"], k_f=p["k_f"],
                                   configuration="reference")
            rho = lambda x, tt: ms.u(x, tt) / ms.J(x)
        out = {"u": ms.u, "grad_u": ms.grad_u, "forcing": ms.forcing, "flux": ms.flux,
               "F": lambda x, tt: np.moveaxis(ms.F(x), (-2, -1), (0, 1)),
               "J": lambda x, tt: ms.J(x), "rho": rho,
               "h": lambda x, tt: law.h(rho(x, tt)),          # the solver's law
               "source": lambda x, tt: src(ms.u(x, tt), x, tt)[0]}
        if current:
            out["div_v"] = ms.div_v
        if cavitating:                               # the study's numerical switch
            out["level_set"] = lambda x, tt: fs._switch_distance(geo, x)
        return out

    return ManufacturedProblem(
        study=study, family="fluid", equation=eq, description=desc, geometry=geo,
        coordinates=tuple(X), time=fs.t_sym, bounds=_SOLUTE_BOX[geo],
        quantities=quantities, parameters=params, boundary=_FLUID_BOUNDARY[geo],
        notes=notes, study_functions=study_functions)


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
    for name, g in (("fluid-1d-p1-cavitating", "1d"), ("fluid-1d-p2-cavitating", "1d"),
                    ("fluid-axi-p1-cavitating", "axisymmetric")):
        table[name] = (functools.partial(fs.case_cavitating, g), "current")
    return {n: ("fluid", functools.partial(_fluid, n, f, c)) for n, (f, c) in table.items()}


# --------------------------------------------------------------------------- collagen


def _collagen(study: str, scheme: str, law: str = "first_order") -> ManufacturedProblem:
    """A collagen time study: the ODE d rho0^c/dt = Pi^c(t) of
    ``verification.fluid_studies.collagen_time_case`` (the study's sympy driver, Pi^c and
    its integral), on the study's batch of three points (vectors, one component each)."""
    from reference.parameters import SWELLING, TENDON
    from verification import fluid_studies as fs

    case = fs.collagen_time_case(law)
    t, c0 = case.t, case.rho0_c_ini
    amps = [sp.Integer(1) if a == 1 else sp.Float(float(a)) for a in case.amplitudes]
    gain = case.gain
    first = law == "first_order"
    if first:
        ini = SWELLING.rho0_f_ini
        drivers = [case.driver if a == 1 else ini + a * (case.driver - ini) for a in amps]
        drv_what = ("rho0^f(t), the fluid concentration driving Pi^c: rho0_f_ini + a_k 10 "
                    "(1 - exp(-t/5)) kg/m^3 at batch point k")
        law_what = "Pi^c = k_f (rho0^f - rho0_f_ini) (first_order_fluid_sink, section swelling)"
    else:
        drivers = [case.driver] * len(amps)
        drv_what = "rho^s(t), the solute concentration driving Pi^c: 0.05 + 0.95 exp(-t/4)"
        law_what = ("Pi^c = J pi^c, pi^c = k_max rho_cell rho^s / (rho^s_m + rho^s) "
                    "(enzymekineticseq)")
    quantities = {
        "rho0_c": _q([c0 + a * gain for a in amps], "kg/m^3",
                     "exact collagen concentration rho0^c(t) = rho0_c_ini + a_k int_0^t Pi^c "
                     "(per reference volume), one component per batch point; its value at "
                     "t = 0 is the initial value"),
        "source": _q([a * case.Pi for a in amps], "kg/m^3/s",
                     f"Pi^c(t), the right-hand side of d rho0^c/dt = Pi^c: {law_what} at the "
                     "driver, a_k Pi^c(amplitude 1) (Pi^c linear in the driver's deviation)"),
        case.driver_name: _q(drivers, "kg/m^3", drv_what),
    }
    dts = fs.COLLAGEN_TIME_DTS
    t_end = fs.COLLAGEN_TIME_T_END
    params = {"rho0_c_ini": Parameter(c0, "kg/m^3", "initial collagen concentration "
                                                    "(reference.parameters.SWELLING)"),
              "amplitudes": Parameter(tuple(float(a) for a in case.amplitudes), "1",
                                      "a_k of the three batch points"),
              "t_end": Parameter(t_end, "s", "the end time; the error is taken there "
                                            "(collagen_time_study's default)"),
              "scheme": Parameter(scheme, "-", "the study's time scheme (reference."
                                               "transport.collagen.integrate_collagen)"),
              "dt": Parameter(dts["full"], "s", f"the steps (quick: {dts['quick']})")}
    if first:
        params.update(
            k_f=Parameter(SWELLING.k_f, "1/s", "first-order rate (reference.parameters."
                                               "SWELLING, section swelling); 7/100 exactly "
                                               "in the sympy Pi^c"),
            rho0_f_ini=Parameter(ini, "kg/m^3", "initial fluid concentration (reference."
                                                "parameters.SWELLING)"),
            driver_rise=Parameter(10.0, "kg/m^3", "the driver's rise at amplitude 1 "
                                                  "(collagen_time_case)"),
            driver_time=Parameter(5.0, "s", "the driver's time constant (collagen_time_case)"))
    else:
        params.update(
            J=Parameter(case.J, "1", "det F, fixed (collagen_time_case)"),
            rho_cell=Parameter(TENDON.rho_cell, "kg/m^3", "fibroblast concentration "
                                                          "(reference.parameters.TENDON)"),
            k_max=Parameter(TENDON.k_max, "1/s", "Michaelis-Menten maximum rate (TENDON)"),
            rho_s_m=Parameter(TENDON.rho_s_m, "kg/m^3", "half-saturation constant (TENDON)"))
    eq, desc = _description(study)

    def study_functions():
        gain_at = functools.lru_cache(case.exact_gain)      # sympy, as the study's exact

        def per_time(f):
            def call(X, tt):
                tt = np.broadcast_to(np.asarray(tt, float), np.shape(X)[1:])
                return np.stack([np.asarray(f(float(v)), float) for v in tt], -1)
            return call
        return {"source": per_time(case.source),             # what the solver is given
                case.driver_name: per_time(case.driver_values),
                "rho0_c": per_time(lambda v: c0 + case.amplitudes * gain_at(v))}

    return ManufacturedProblem(
        study=study, family="collagen", equation=eq, description=desc, geometry="ode",
        coordinates=(), time=t, bounds=(), quantities=quantities, parameters=params,
        boundary=("initial value rho0_c(0) = rho0_c_ini at each batch point (the exported "
                  "rho0_c at t = 0); no spatial operator: no boundary",),
        notes=(f"the collagen balance (massbalance1) with no transport: d rho0^c/dt = "
               f"Pi^c(t) with Pi^c independent of rho0^c, a prescribed driver, on three "
               f"independent points (the batch, amplitudes {params['amplitudes'].value}); "
               f"no forcing is added: rho0^c is the exact integral of Pi^c (sympy). The "
               f"study marches it with {scheme} to t_end = {t_end:g} s and reports "
               f"max_k |rho0^c_k(t_end) - exact_k| / (a_k |int_0^t_end Pi^c|)"),
        study_functions=study_functions, time_interval=(0.0, t_end))


def _collagen_exporters() -> dict:
    return {f"collagen-time-{s}": ("collagen", functools.partial(_collagen,
                                                                 f"collagen-time-{s}", s))
            for s in ("be", "bdf2", "cn")}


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
               locking: bool = False, finite: bool = False,
               kappa_f: float | None = None) -> ManufacturedProblem:
    from verification import mechanics_studies as mst

    kappa = mst.KAPPA_F_MMS if kappa_f is None else kappa_f

    amplitude = mst.FINITE_AMPLITUDE if finite else 1
    X = mst.X3 if geometry == "3d" else mst.XA
    if locking:
        case = mst.locking_case()
        u, fields = mst.isochoric_displacement(), case.fields
        law = mst.symbolic_law("collagen")         # P^c only, as locking_case
    else:
        u = mst.exact_displacement(geometry, amplitude)
        fields = mst._exact_fields(geometry, True, interface, amplitude,
                                    mst._mismatch(kappa, interface))
        law = mst.symbolic_law(fluid, kappa)
    axes = mst._axes_sym(geometry)
    P = _first_piola(u, X, geometry, law, fields, axes)
    params = _wlc_parameters()
    params["rho_ini"] = Parameter(mst.RHO_INI, "kg/m^3", "initial concentrations")
    if fluid == "upper" and not locking:
        params["kappa_f"] = Parameter(kappa, "Pa", "fluid bulk modulus (Pf)" + (
            "" if kappa_f is None else ", the paper's (Table parameters)"))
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
    if kappa_f is not None:
        notes += (f"; kappa_f = {kappa:g} Pa, the fluid growth mismatch scaled by "
                  f"{mst.KAPPA_F_MMS:g} / kappa_f (the study's solver reaches this kappa_f by "
                  f"continuation from {mst.KAPPA_F_MMS:g} Pa; Newton from rest diverges)")
    eq, desc = _description(study)

    def study_functions():
        kw = {"amplitude": amplitude} if amplitude != 1 else {}
        if kappa_f is not None:
            kw["kappa_f"] = kappa_f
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
    from verification.mechanics_studies import PAPER_KAPPA_STAGES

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
    out["mech-axi-q1-paper-kappa-growing"] = ("axisymmetric", "upper",
                                              {"kappa_f": PAPER_KAPPA_STAGES[-1]})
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
             species: str | None = None) -> ManufacturedProblem:
    """A coupled study of ``verification.coupled_studies`` (``case_for``); ``species``: the
    name of the case factory of ``verification.coupled_species_studies`` (``species_case``,
    ``strain_energy_case``) for the five-field studies, whose solute, collagen and reaction
    are added (:func:`_species_quantities`)."""
    from mms.coupled import _level_set
    from mms.mechanics import FIELD_SYMBOLS
    from verification import coupled_studies as cst
    from verification import mechanics_studies as mst

    if species:
        from verification import coupled_species_studies as css

        spc = getattr(css, species)(geometry)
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
        boundary.append("interior: the interface source f_Gamma (interface_source) on "
                        "z = 1/2 (s = 0)")
    notes = ("reference configuration, DIV P + b0 = 0 and d rho0^f/dt = Pi^f - DIV M^f + f_f "
             "(mms.coupled)")
    if time_dependent:
        notes += "; u = (1 + t/2) u_0(X), q(t) = 1 + 0.3 sin(2t) in rho0^f"
    if species:
        sq = _species_quantities(spc, X, T, geometry)
        quantities.update(sq)
        params.update(_species_parameters(spc))
        boundary[0] = "Dirichlet u, rho0_f, p and rho_s on the whole boundary (rho0_c: none)"
        if fluid == "upper":
            if "interface_source" in quantities:
                quantities["solute_interface_source"] = _q(
                    sq["advective_factor"].expr * quantities["interface_source"].expr,
                    "kg/m^2/s", "the solute's interface source advective_factor x f_Gamma "
                    "= (J rho^s / rho0^f) [[M^f . n]] on the interface s = 0 (z = 1/2): the "
                    "jump of the advective solute flux, added as int_Gamma (it) w dA (dA "
                    "times R axisymmetric) to the solute balance's right-hand side")
                boundary.append("interior: the solute's interface source "
                                "(solute_interface_source) on z = 1/2 (s = 0)")
            else:
                gaps["solute_interface_source"] = (
                    "advective_factor x f_Gamma on z = 1/2: f_Gamma is a gap "
                    "(interface_source)")
        growth = float(spc.params["growth_rate"])
        notes += ("; solute d(J rho^s)/dt = Pi^s - DIV M^s + f_s, collagen d rho0^c/dt = "
                  f"Pi^c + f_c, rho0^c = rho0^c(X) (1 + {growth:g} t); the reaction: "
                  + _REACTION_NOTES[spc.reaction.name])
    eq, desc = _description(study)

    def study_functions():
        out = {"u": case.displacement, "grad_u": case.grad_displacement,
               "F": case.mechanics.deformation_gradient, "P": case.first_piola,
               "rho0_f": case.rho0_f, "grad_rho0_f": case.grad_rho0_f, "p": case.pressure,
               "grad_p": case.grad_pressure, "M": case.flux, "level_set": case.level_set,
               "body_force": case.body_force}
        if "fluid_forcing" in quantities:
            out["fluid_forcing"] = case.fluid_forcing
        if "interface_source" in quantities:
            out["interface_source"] = case.interface_source
        if species:
            out.update(rho_s=spc.rho_s, grad_rho_s=spc.grad_rho_s, rho0_c=spc.rho0_c,
                       grad_rho0_c=spc.grad_rho0_c, solute_forcing=spc.solute_forcing,
                       collagen_forcing=spc.collagen_forcing,
                       advective_factor=spc.advective_factor)
            if spc.collagen_source is not None:
                out["collagen_source"] = spc.collagen_source
                # Pi^s = -Pi^c for both reactions (mms.coupled_species)
                out["solute_source"] = lambda x, tt: -spc.collagen_source(x, tt)
            if "solute_interface_source" in quantities:
                # what verification.coupled_studies.interface_supply integrates on z = 1/2
                out["solute_interface_source"] = (
                    lambda x, tt: case.interface_source(x, tt) * spc.advective_factor(x, tt))
        return out

    return ManufacturedProblem(
        study=study, family="coupled", equation=eq, description=desc, geometry=geometry,
        coordinates=tuple(X), time=T, bounds=_MECH_BOX[geometry], quantities=quantities,
        parameters=params, boundary=tuple(boundary), gaps=gaps, notes=notes,
        study_functions=study_functions)


# the reactions of ``mms.coupled_species``, by ``reaction.name``: their constants (unit,
# what) and a sentence for the notes
_REACTION_CONSTANTS = {
    "rho_cell": ("kg/m^3", "fibroblast concentration, Michaelis-Menten (enzymekineticseq)"),
    "k_max": ("1/s", "maximum rate, Michaelis-Menten (enzymekineticseq)"),
    "rho_s_m": ("kg/m^3", "half-saturation constant, Michaelis-Menten (enzymekineticseq)"),
    "k_psi": ("kg s/m^5", "rate constant of the strain-energy source (strainsrc)"),
    "psi_F_star": ("J/kg", "homeostatic mass-specific energy psi_F* (strainsrc)"),
    "m": ("1", "exponent of the concentration weight (rho0^c/rho0^c_ini)^(-m) (strainsrc)"),
}
_REACTION_NOTES = {
    "michaelis-menten": ("Michaelis-Menten (enzymekineticseq, reading R7), Pi^s = J pi^s, "
                         "pi^s = -k_max rho_cell rho^s / (rho_s_m + rho^s), Pi^c = -Pi^s"),
    "strain-energy": ("the strain-energy source (strainsrc, reading R8), the solute the "
                      "donor: Pi^c = k_psi [(rho0^c/rho0^c_ini)^(-m) psi_F - psi_F*], "
                      "Pi^s = -Pi^c, per reference volume (no J); psi_F = (W(F^e) - W(1)) / "
                      "rho0^c_ini, F^e = F (rho0^c/rho0^c_ini)^(-1/3), W the WLC network "
                      "energy with the stress-free log coefficient, on the unit-cell axes "
                      "(exported as psi_F)"),
}


def _species_parameters(spc) -> dict:
    """D_s, growth_rate and the reaction's constants (``spc.reaction.params()``), with
    units; the strain-energy source's donor."""
    r = spc.reaction
    out = {"D_s": Parameter(float(spc.params["D_s"]), "m^2/s",
                            "solute diffusivity D (D-bar = J D C^-1 pulled back)"),
           "growth_rate": Parameter(float(spc.params["growth_rate"]), "1/s",
                                    "rho0^c = rho0^c(X) (1 + growth_rate t)")}
    for k, v in r.params().items():
        if float(v) != float(spc.params[k]):
            raise RuntimeError(f"{k}: the reaction's {v} is not the case's {spc.params[k]}")
        out[k] = Parameter(float(v), *_REACTION_CONSTANTS[k])
    if hasattr(r, "donor"):
        out["donor"] = Parameter(r.donor, "-", "the donor species, Pi^donor = -Pi^c")
    return out


def _species_quantities(spc, X, T, geometry: str) -> dict:
    """The solute, collagen and reaction of ``mms.coupled_species``: ``species_forcing``
    called as ``manufactured_species`` calls it with the case's reaction
    (``spc.reaction``: Michaelis-Menten or the strain-energy source, rho0^c_ini and the
    unit-cell axes for the latter's psi_F); the strain-energy source's psi_F too."""
    from mms.coupled_species import StrainEnergyMMS, exact_solute, species_forcing
    from mms.mechanics import deformation_gradient
    from verification.mechanics_studies import _axes_sym

    e, prm, r = spc.base.exprs, spc.params, spc.reaction
    if r is None or r.name not in _REACTION_NOTES:
        raise TypeError(f"unknown reaction {r!r} of the species case")
    rho0_c_ini, axes = spc.base.fields["rho0_c_ini"], _axes_sym(geometry)
    rs = exact_solute(X, T, geometry)
    out = species_forcing(geometry=geometry, X=X, T=T, u=e["u"], rho0_f=e["rho0_f"],
                          M_f=e["M"], div_M_f=e["div_M"], rho_s=rs, rho0_c=e["rho0_c"],
                          D_s=sp.Float(prm["D_s"]), reaction=r, rho0_c_ini=rho0_c_ini,
                          axes=axes)
    strain = isinstance(r, StrainEnergyMMS)
    what_s = ("Pi^s = -Pi^c, the donor's (strainsrc), per reference volume" if strain else
              "Pi^s = J pi^s (enzymekineticseq)")
    what_c = ("Pi^c = k_psi [(rho0^c/rho0^c_ini)^(-m) psi_F - psi_F*] (strainsrc), per "
              "reference volume" if strain else "Pi^c = -Pi^s (enzymekineticseq)")
    q = {"rho_s": _q(rs, "kg/m^3", "exact solute concentration rho^s (current; "
                                   "Dirichlet data)"),
         "grad_rho_s": _q(_grad(rs, X), "kg/m^4", "GRAD rho^s"),
         "grad_rho0_c": _q(_grad(e["rho0_c"], X), "kg/m^4", "GRAD rho0^c"),
         "solute_flux": _q(out["flux_s"], "kg/m^2/s",
                           "M^s = -J D C^-1 GRAD rho^s + (J rho^s/rho0^f) M^f"),
         "solute_source": _q(out["Pi_s"], "kg/m^3/s", what_s),
         "collagen_source": _q(out["Pi_c"], "kg/m^3/s", what_c),
         "solute_forcing": _q(out["f_s"], "kg/m^3/s", "f_s, the solute balance's forcing"),
         "collagen_forcing": _q(out["f_c"], "kg/m^3/s", "f_c, the collagen balance's "
                                                        "forcing"),
         "advective_factor": _q(out["advective_factor"], "1", "J rho^s / rho0^f")}
    if strain:
        F = deformation_gradient(e["u"], X, geometry)
        q["psi_F"] = _q(r.psi_F(F=F, rho0_c=e["rho0_c"], rho0_c_ini=rho0_c_ini, axes=axes),
                        "J/kg", "psi_F, the collagen's mass-specific strain energy "
                                "(W(F^e) - W(1)) / rho0^c_ini in Pi^c (strainsrc)")
    return q


def _coupled_exporters() -> dict:
    table = {"coupled-axi-q1-lower": ("axisymmetric", "lower", False),
             "coupled-axi-q1-upper": ("axisymmetric", "upper", False),
             "coupled-axi-q2-upper": ("axisymmetric", "upper", False),
             "coupled-3d-q1-upper": ("3d", "upper", False),
             "coupled-axi-q1-upper-transient": ("axisymmetric", "upper", True),
             "coupled-axi-q1-upper-be": ("axisymmetric", "upper", True),
             "coupled-axi-q1-upper-bdf2": ("axisymmetric", "upper", True)}
    out = {n: ("coupled", functools.partial(_coupled, n, *spec)) for n, spec in table.items()}
    for name, factory in (("coupled-axi-q1-upper-species", "species_case"),
                          ("coupled-axi-q1-upper-strain-energy", "strain_energy_case")):
        out[name] = ("coupled", functools.partial(_coupled, name, "axisymmetric", "upper",
                                                  True, species=factory))
    return out


# --------------------------------------------------------------------------- registry


NOT_EXPORTABLE: dict[str, str] = {}
"""Studies with no exportable sympy form, with the reason (none today: the collagen time
studies and the cavitating fluid studies are exported since their sympy objects are
module-level, ``collagen_time_case`` and ``cavitating_manufactured``'s branches)."""


@functools.cache
def exporters() -> dict[str, tuple[str, Callable[[], ManufacturedProblem]]]:
    """study name -> (family, function building its :class:`ManufacturedProblem`)."""
    out = {}
    for part in (_solute_exporters, _fluid_exporters, _collagen_exporters,
                 _mechanics_exporters, _coupled_exporters):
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
        "time_interval": None if problem.time_interval is None else list(problem.time_interval),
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
    when = ("" if problem.time_interval is None else
            "{} in [{:g}, {:g}] s".format(problem.time, *problem.time_interval))
    if problem.coordinates:
        where = (f"Coordinates {', '.join(map(str, problem.coordinates))} (m), time "
                 f"{problem.time} (s); domain {domain}" + (f", {when}" if when else "") + ".")
    else:
        where = (f"No coordinates: an ODE in the time {problem.time} (s)"
                 + (f", {when}" if when else "") + ".")
    lines = [(f"Manufactured problem of the study {problem.study} ({problem.family}, "
              f"{problem.equation}): {problem.description}."), where,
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
