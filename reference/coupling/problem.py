"""The coupled mechanics-fluid problem on the reference domain: residual and block Jacobian.

Unknowns (all on Omega_0, the same mesh and the same Lagrange order k):

- ``u``: displacement (vector Q_k), quasi-static ``(linearmombalance)`` summed over c, f
  with ``(qrelation)`` (``reference.mechanics``): DIV[P^c + P^f] + b0 = 0;
- ``rho0_f``: reference fluid concentration (scalar Q_k), ``(massbalance1)`` for iota = f,
  d rho0^f/dt = Pi^f - DIV M^f, with the flux of ``(fluidflux)`` (gravity dropped,
  mu^f = e^f in the saturated state, ideal fluid P^f = J p F^-T, Piola identity):
  M^f = J F^-1 (D^f F F^T) F^-T GRAD p = D^f J GRAD p for the isotropic mobility of
  Table ``parameters`` (register R11);
- ``p``: the fluid stress that drives the flux (scalar Q_k, Pa, tension positive), the L2
  projection of the pointwise stress p^ of the coupling bound (``TissueModel.fluid_pressure``:
  upper bound p^ = h(J^*) of ``(Pf)`` with ``(cavitation)``, J^* = theta rho0_sat / rho0^f;
  lower bound p^ = tr(sigma^c)/3 of ``(equalpr)``, reading LB-a). This is the paper's "mixed
  methods ... for stress gradient driven fluxes" (section ``numericalimplementation``): a
  stress lives at quadrature points and must be made continuous before GRAD acts on it.

Why the reference configuration (not rho^f on Omega_t): the reference form conserves mass
exactly, needs neither a moving mesh nor div v, and register R60 shows the two agree to
discretisation error when the bath is imposed consistently. The bath of section
``curr-ref-mb`` (rho^f = rho_bath on the current boundary) is imposed on ``p``: on the
compressive branch h is invertible, so rho^f = rho_bath  <=>  p = h(rho0_sat / rho_bath)
(= 0 for a bath at the saturation concentration, the paper's constriction). A p given where
rho0^f is free replaces the *fluid balance's* row of that node (:attr:`CoupledProblem.bath`),
not the projection's: the boundary flux is then the reaction of that row (the fluid drains,
:meth:`CoupledProblem.bath_outflow`), and rho0^f at the node follows the law through the
projection. (Replacing the projection's row instead leaves the fluid balance with its
natural no-flux condition: an impermeable face.) Lower bound: p = tr(sigma^c)/3 is set by
the mechanics, so the bath is a condition on rho0^f (a reference bath rho0^f = const, section
``pinching``'s "unbounded flow", R60), a p bath is refused. Two additive options for it:

- a lower bound whose flux is driven by the fluid's own h(J^*) (``TissueModel(lower_flux=
  "fluid")``, reading LB-c) takes the p bath exactly as the upper bound does (p is then the
  projection of h, a function of rho0^f);
- ``Constraint("rho0_f", where, rho_bath, current=True)`` holds the current concentration
  instead: rho0^f_a = J_a rho_bath at node a, J_a = int J N_a dV / int N_a dV the node's
  mean dilatation (:meth:`CoupledProblem.nodal_dilatation`), the pull-back rho0^f =
  J rho_bath of register R60 for a bound whose p is not the fluid's. Its row is
  k (rho0^f_a - J_a(u) rho_bath), so the Jacobian gains -k rho_bath dJ_a/du in the block
  (rho0_f, u) of those rows, dJ_a = int J (F^-T : dF) N_a dV / int N_a dV.

Weak forms (w scalar test functions, v vector test functions, dV = dX or R dR dZ):

    R_u   = int P(Fbar; rho0^f) : dF[v] dV - int b0 . v dV - int T0 . v dA
    R_rho = int (d rho0^f/dt - Pi^f - f) w dV - int D^f J GRAD p . GRAD w dV + int q_N w dA
    R_p   = int (p - p^(Fbar, rho0^f)) w dV

d rho0^f/dt from ``reference.fem.timeint`` (BE as in the paper, BDF2 with its BE start);
f an optional given forcing (manufactured solutions); q_N = M^f . N a given outward flux.
Dirichlet rows follow the one rule of ``reference.fem.field``.

Jacobian: every block is derived here by hand from the pointwise laws and their tangents
(``TissueModel.tangent``, ``fluid_content_derivative``, ``fluid_pressure``) and the F-bar
kinematics, and tested against central differences of the coupled residual
(``tests/coupling/test_jacobian.py``, with a dropped block as negative control):

    dR_u/du      the mechanics tangent (``reference.mechanics.fbar``)
    dR_u/drho    sum_p dS_p/dc_q : B_p N_q,  dS from dP/drho0^f through the F-bar stress
    dR_rho/du    -int D^f (dJ/du) GRAD p . GRAD w,  dJ = J F^-T : dF
    dR_rho/drho  int (a_0/dt - dPi/drho) N w
    dR_rho/dp    -int D^f J GRAD N . GRAD w
    dR_p/du      -int (dp^/dFbar : dFbar/du) w
    dR_p/drho    -int dp^/drho N w
    dR_p/dp      int N w

with dFbar = phi (dF - F (F^-T : dF)/3) + Fbar/(3 theta) Pm[J F^-T : dF] (``fbar``).

Lumped storage (``CoupledProblem(storage="lumped")``; default ``"consistent"``, the forms
above, unchanged bit for bit). The storage and the reaction sources of the fluid and
collagen balances with the row-sum lumped mass m_a = int N_a dV and the sources at the
nodes (nodal quadrature of the reaction):

    R_rho,a = m_a (d rho0^f_a/dt - Pi^f(rho0^f_a, rho0^c_a)) - int f w_a dV - flux terms
    R_c,a   = m_a (d rho0^c_a/dt - Pi^c(rho0^f_a, rho0^c_a)) - int f_c w_a dV

(the given forcings f, f_c stay load vectors: they do not depend on the unknowns; a
``fluid_source`` is evaluated at the nodes, X the nodal coordinates). Why: with the
consistent mass, a node next to a held bath in a region without transport (the LB-c flux
after the pores cavitate, register R93) obeys sum_b M_ab [(rho_b - rho_b^n)/dt
+ k^f (rho_b - 400)] = 0, in which the bath node's term M_ab k^f (410 - 400) > 0 drives
rho0^f_a below 400, where Pi^c = k^f (rho0^f - 400) < 0 consumes collagen. Lumped, each
free node is its own ODE, m_a [(rho_a - rho_a^n)/dt + k^f (rho_a - 400)] = 0: no undershoot
(an M-matrix storage; the sources do not couple nodes). Why the sources at the nodes and not
at the quadrature points: int Pi^f(rho0^f_h) w_a dV of a linear Pi is -k^f M (rho - 400),
the consistent mass again. Conservation is kept exactly: the row sums make
sum_a m_a rho_a = int rho0^f_h dV (the masses of :meth:`CoupledProblem.total_masses` are the
same numbers in either form), and sum_a m_a (Pi^f_a + Pi^c_a) = 0 node by node
(``(sourcebalance)``), so with no-flux boundaries fluid + collagen is conserved to
round-off. Restriction: the nodal sources need the rates' variables at the nodes, so a
reaction must exchange fluid and collagen only and depend on rho0^f, rho0^c only
(``FirstOrderFluid``; Michaelis-Menten and the strain-energy source depend on J or Fbar and
are refused). The lumped Jacobian blocks are diagonal: dR_rho/drho = diag(m_a (a_0/dt -
dPi^f/drho0^f)), dR_c/drho0^f = diag(-m_a dPi^c/drho0^f), dR_c/dc = diag(m_a a_0/dt)
(``tests/coupling/test_lumped_storage.py``: central differences, dropped-block controls).
The projection row of p keeps its consistent mass (it is not a balance).
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass, field
from typing import Any

import numpy as np
import scipy.sparse as sp

from reference.coupling.species import (SPECIES_BLOCK, VARIABLE_BLOCK, Solute,
                                        reaction_rates)
from reference.coupling.state import BlockLayout
from reference.fem.assembly import SparsityPattern
from reference.fem.field import DirichletRows, StepContext
from reference.mechanics.assembly import MechanicsAssembler
from reference.fem.timeint import weights
from reference.mechanics.fbar import FORMULATIONS, element_stress_and_tangent
from reference.mechanics.kinematics import unit_cell_axes
from reference.mechanics.solver import free_rigid_motions
from reference.mechanics.tissue import QuadratureFields, TissueModel
from reference.registry import Equation
from reference.tensor import cofactor_and_det, inv, transpose

NAMES = ("u", "rho0_f", "p")
STORAGES = ("consistent", "lumped")
"""The storage forms of the fluid and collagen balances (module docstring)."""
NETWORK_BULK_MODULUS = 1.947e4    # Pa, the WLC network's small-strain bulk modulus (R1)

EQUATIONS = (
    Equation("massbalance1", "coupled fluid balance on Omega_0, M^f = D^f J GRAD p",
             "problem.CoupledProblem.residual", reading="R11"),
    Equation("fluidflux", "driving fluid stress p: L2 projection of the bound's pointwise "
             "stress (mixed method)", "problem.CoupledProblem.residual", reading="R14"),
    Equation("linearmombalance", "coupled momentum balance with P(Fbar; rho0^f)",
             "problem.CoupledProblem.residual", reading="R13"),
)


class CoupledStateError(ValueError):
    """An inadmissible coupled state (inverted element, non-positive concentration),
    naming the field and the element."""

    def __init__(self, message: str, *, field: str, element: int):
        super().__init__(message)
        self.field, self.element = field, element


@dataclass(frozen=True)
class Constraint:
    """x = value(X, t) for the dofs of block ``field`` (component ``component`` of u)
    whose locations satisfy ``where``.

    where : X (dim, n) -> bool (n,); value : float or (X (dim, n), t) -> (n,).
    component : an integer in [0, dim) for u, 0 for a scalar field (checked when the
        problem is built, naming ``constraints[i]``). To be solved, the constraints on u
        must remove every rigid motion (axisymmetric: the axial translation; 3D: three
        translations and three rotations), as for the mechanics solver
        (:meth:`CoupledProblem.check_rigid_motions`, called by the solvers).
    current : field ``rho0_f`` only: ``value`` is a current concentration rho^f (a bath,
        section ``curr-ref-mb``), held as rho0^f = J_a value with J_a the node's mean
        dilatation (module docstring; default False: ``value`` is rho0^f itself).
    """

    field: str
    where: Callable[[np.ndarray], np.ndarray]
    value: float | Callable[[np.ndarray, float], np.ndarray] = 0.0
    component: int = 0
    current: bool = False


@dataclass(frozen=True)
class Load:
    """Dead traction T0(X) g(t) (Pa, per unit reference area) on the boundary facets whose
    midpoints satisfy ``where``; value : X (dim, ...) -> (dim, ...)."""

    where: Callable[[np.ndarray], np.ndarray]
    value: Callable[[np.ndarray], np.ndarray]
    time: Callable[[float], float] = lambda t: 1.0


def _at_points(value, X: np.ndarray, name: str) -> np.ndarray:
    out = np.asarray(value(X) if callable(value) else value, dtype=float)
    out = np.broadcast_to(out, X.shape[1:]).copy()
    if not np.all(np.isfinite(out)) or np.any(out <= 0.0):
        e = int(np.argwhere(~(np.isfinite(out) & (out > 0)))[0][0])
        raise ValueError(f"field {name!r} must be finite and > 0 (element {e})")
    return out


@dataclass
class CoupledProblem:
    """The coupled problem of the module docstring on one mesh.

    Parameters
    ----------
    mesh : skfem.MeshQuad (``geometry="axisymmetric"``, (R, Z)) or MeshHex (``"3d"``).
    order : 1 (Q1) or 2 (Q2), every field.
    model : :class:`reference.mechanics.TissueModel` (``fluid`` "upper" or "lower").
    D_f : fluid mobility, s (Table ``parameters``: 1e-14).
    fields : rho0_c, rho0_c_ini, rho0_f_sat (kg/m^3): float, callable of X, or (e, q).
    constraints : list of :class:`Constraint` (fields "u", "rho0_f", "p").
    loads : list of :class:`Load` (tractions on the momentum balance).
    body_force : (X, t) -> (dim, e, q), N/m^3 per reference volume, optional.
    fluid_forcing : (X, t) -> (e, q), kg/m^3/s, optional (manufactured solutions).
    fluid_source : (rho0_f (e, q), X, t) -> (Pi^f, dPi^f/drho0^f), optional.
    solute : :class:`reference.coupling.species.Solute`: adds the block ``rho_s`` (the
        current solute concentration, ``reference.coupling.species``), optional.
    collagen : True adds the block ``rho0_c`` (collagen an unknown, growth from it;
        ``fields["rho0_c"]`` is then only its initial value).
    collagen_forcing : (X, t) -> (e, q), kg/m^3/s, optional (manufactured solutions).
    reactions : sources of ``reference.coupling.species`` (MichaelisMenten,
        FirstOrderFluid); every species they produce or consume must be an unknown.
    fluid_supply : t -> (n_scalar,) assembled vector int q w dA (kg/s, axisymmetric per
        radian) added to the fluid balance's right-hand side, optional: a given supply on
        interior or boundary facets (the interface source of a manufactured solution).
    formulation : "fbar" (default) or "plain".
    storage : ``"consistent"`` (default) or ``"lumped"``: the storage and the reaction
        sources of the fluid and collagen balances with the consistent mass and the sources
        at the quadrature points, or with the row-sum lumped mass and the sources at the
        nodes (module docstring, "Lumped storage").
    """

    mesh: Any
    geometry: str
    order: int
    model: TissueModel
    D_f: float
    fields: dict = field(default_factory=dict)
    constraints: list = field(default_factory=list)
    loads: list = field(default_factory=list)
    body_force: Callable | None = None
    fluid_forcing: Callable | None = None
    fluid_source: Callable | None = None
    fluid_supply: Callable | None = None
    solute: Solute | None = None
    collagen: bool = False
    collagen_forcing: Callable | None = None
    reactions: tuple = ()
    axes: Any = "cylindrical"
    formulation: str = "fbar"
    intorder: int | None = None
    storage: str = "consistent"

    def __post_init__(self):
        if self.formulation not in FORMULATIONS:
            raise ValueError(f"formulation must be one of {FORMULATIONS}, "
                             f"got {self.formulation!r}")
        if self.storage not in STORAGES:
            raise ValueError(f"storage must be one of {STORAGES}, got {self.storage!r}")
        if self.model.fluid not in ("upper", "lower"):
            raise ValueError(f"model.fluid must be 'upper' or 'lower' for the coupled "
                             f"problem, got {self.model.fluid!r}")
        if not (np.isfinite(self.D_f) and self.D_f > 0):
            raise ValueError(f"D_f must be finite and > 0, got {self.D_f!r}")
        unknown = set(self.fields) - {"rho0_c", "rho0_c_ini", "rho0_f_sat"}
        if unknown:
            raise ValueError(f"unknown fields {sorted(unknown)}; the coupled problem takes "
                             f"rho0_c, rho0_c_ini, rho0_f_sat (rho0_f is an unknown)")
        missing = {"rho0_c", "rho0_f_sat"} - set(self.fields)
        if missing:
            raise ValueError(f"missing fields {sorted(missing)}")
        a = self.asm = MechanicsAssembler(self.mesh, self.geometry, self.order,
                                          intorder=self.intorder,
                                          fbar=(self.formulation == "fbar"))
        self.dim, self.n_scalar = a.dim, a.basis.N
        self.names = (NAMES + (("rho_s",) if self.solute is not None else ())
                      + (("rho0_c",) if self.collagen else ()))
        self.layout = BlockLayout(self.names, (a.n_dofs,) + (a.basis.N,) * (len(self.names) - 1))
        self.reactions = tuple(self.reactions)
        for r in self.reactions:
            for sp_ in r.species:
                if SPECIES_BLOCK[sp_] not in self.names:
                    raise ValueError(f"reaction {type(r).__name__} changes species {sp_!r} "
                                     f"but the problem has no block {SPECIES_BLOCK[sp_]!r} "
                                     f"(its mass would be lost); blocks: {self.names}")
            for v in r.depends:
                if VARIABLE_BLOCK[v] not in self.names:
                    raise ValueError(f"reaction {type(r).__name__} depends on {v!r}, which "
                                     f"is not an unknown; blocks: {self.names}")
        if self.storage == "lumped":
            for r in self.reactions:
                bad = (set(r.species) - {"f", "c"}) | (set(r.depends) - {"rho0_f", "rho0_c"})
                if bad:
                    raise ValueError(
                        f"storage='lumped': reaction {type(r).__name__} involves "
                        f"{sorted(bad)}; the lumped sources are evaluated at the nodes, so "
                        f"a reaction must exchange fluid and collagen only and depend on "
                        f"the nodal rho0_f, rho0_c only (not J, Fbar or the solute)")
        self.pairs = self._coupling_pairs()
        self.transport_names = tuple(n for n in self.names if n != "u")
        """The blocks of the transport half of a split: every block but the displacement."""
        X = a.X
        self._c = _at_points(self.fields["rho0_c"], X, "rho0_c")
        self._c_ini = _at_points(self.fields.get("rho0_c_ini", self._c), X, "rho0_c_ini")
        self._f_sat = _at_points(self.fields["rho0_f_sat"], X, "rho0_f_sat")
        if isinstance(self.axes, str):
            self._axes = unit_cell_axes(X, self.geometry, self.axes)
        else:
            self._axes = np.broadcast_to(np.asarray(self.axes, float), X.shape[1:] + (3, 3))
        self.sdofs = a.basis.element_dofs.T                    # (e, a) scalar dofs
        self.edofs = {"u": a.edofs}
        for n in self.names[1:]:
            self.edofs[n] = self.sdofs + self.layout.offsets[n]
        self._setup_constraints()
        self._loads = [(self._traction_vector(ld), ld.time) for ld in self.loads]
        L = float(np.max(np.ptp(self.mesh.p, axis=1)))
        self.resolution = {"u": 1e-9 * L, "rho0_f": 1e-9 * float(np.mean(self._f_sat)),
                           "p": 1e-6 * NETWORK_BULK_MODULUS,
                           "rho0_c": 1e-9 * float(np.mean(self._c))}
        if self.solute is not None:
            self.resolution["rho_s"] = 1e-9 * self.solute.rho_ref
        """The resolution c_b of each unknown (m, kg/m^3, Pa): 1 nm per m of the domain,
        1 ppb of the saturation concentration, the stress of a 1 ppm volume strain of the
        network (bulk modulus 1.947e4 Pa, register R1), 1 ppb of the collagen and of the
        solute's scale ``Solute.rho_ref``."""
        self._patterns: dict = {}
        self._k: dict[str, float] = {}

    # ------------------------------------------------------------------ data
    def _coupling_pairs(self) -> set:
        """The non-zero blocks of this problem's Jacobian."""
        pairs = set(COUPLING_PAIRS)
        if self.collagen:
            pairs |= {("u", "rho0_c"), ("rho0_c", "rho0_c")}
            if self.model.fluid == "lower":
                pairs.add(("p", "rho0_c"))
        if self.solute is not None:
            pairs |= {("rho_s", b) for b in ("rho_s", "u", "rho0_f", "p")}
        for r in self.reactions:
            for sp_ in r.species:
                for v in r.depends:
                    pairs.add((SPECIES_BLOCK[sp_], VARIABLE_BLOCK[v]))
        return pairs

    def _setup_constraints(self) -> None:
        self._cons: dict[str, list] = {n: [] for n in self.names}
        locs = self.asm.basis.doflocs
        current = []
        for i, c in enumerate(self.constraints):
            if c.field not in self.names:
                raise ValueError(f"constraints[{i}]: constraint field must be one of "
                                 f"{self.names}, got {c.field!r}")
            if c.current and c.field != "rho0_f":
                raise ValueError(f"constraints[{i}]: current=True is a bath on rho0_f (a "
                                 f"current concentration), not on {c.field!r}")
            k = c.component
            n_comp = self.dim if c.field == "u" else 1
            if (isinstance(k, (bool, np.bool_)) or not isinstance(k, (int, np.integer))
                    or not 0 <= k < n_comp):
                what = (f"an integer in [0, {self.dim}) for u" if c.field == "u"
                        else f"0 for the scalar field {c.field!r}")
                raise ValueError(f"constraints[{i}] (field {c.field!r}): component must be "
                                 f"{what}, got {k!r}")
            sel = np.flatnonzero(np.asarray(c.where(locs), dtype=bool))
            if sel.size == 0:
                raise ValueError(f"constraints[{i}]: constraint on {c.field!r} (component "
                                 f"{c.component}) selects no dof")
            if c.field == "u":
                local = self.dim * sel + int(k)
            else:
                local = sel
            self._cons[c.field].append((local, locs[:, sel], c.value))
            if c.field == "rho0_f":
                current.append((local, bool(c.current)))
        self._given = {}
        for n in self.names:
            self._given[n] = (np.unique(np.concatenate([loc for loc, _, _ in self._cons[n]]))
                              if self._cons[n] else np.zeros(0, dtype=int))
        d = self._given["rho0_f"]
        mask = np.zeros(d.size, dtype=bool)
        for local, cur in current:                    # the last constraint of a dof wins
            mask[np.searchsorted(d, local)] = cur
        self._current_mask = mask
        """Which of the rho0_f-constrained dofs (sorted) hold a current concentration."""
        self.constrained = dict(self._given)
        # p given where rho0^f is free: the bath. Its rows are the fluid balance's.
        self.bath = np.setdiff1d(self._given["p"], self._given["rho0_f"])
        self.constrained["p"] = np.intersect1d(self._given["p"], self._given["rho0_f"])
        if (self.bath.size and self.model.fluid == "lower"
                and getattr(self.model, "lower_flux", "mean-stress") == "mean-stress"):
            raise ValueError(
                "lower bound: the driving stress p = tr(sigma^c)/3 of (equalpr) is set by the "
                "mechanics, so a bath cannot be a condition on p (the fluid balance would "
                "lose rows that nothing replaces); give the bath as a Constraint on rho0_f "
                f"(p is given without rho0_f at {self.bath.size} dofs)")
        """``constrained[b]``: the dofs of block b whose own rows are replaced by
        k_b (x_d - g_d). ``bath``: the scalar dofs where p is given and rho0^f is free (a
        boundary in contact with a bath, section ``curr-ref-mb``): there the *fluid
        balance* row is replaced by k (p_d - g_d), so that the flux through the boundary is
        whatever the balance needs (the reaction, :meth:`bath_outflow`), and the
        projection row p = p^ stays, so that rho0^f at the node follows the law. (Where
        both p and rho0^f are given, each replaces its own rows.)"""

    def free_rigid_motions(self) -> list[str]:
        """The rigid motions the constraints on u leave free (empty: all removed): the
        mechanics solver's check (:func:`reference.mechanics.solver.free_rigid_motions`)
        on the constrained u dofs."""
        return free_rigid_motions(self.asm.basis.doflocs, self.geometry, self._given["u"])

    def check_rigid_motions(self) -> None:
        """``ValueError`` naming the rigid motions the constraints on u leave free (with
        one, the momentum tangent is singular). The solvers call it before their first
        residual, as ``MechanicsSolver.solve`` does; a problem built only to evaluate
        residuals or Jacobians at a given state needs no constraint on u."""
        free = self.free_rigid_motions()
        if free:
            raise ValueError(f"constraints: the constraints on u leave rigid motions free: "
                             f"{'; '.join(free)} (the tangent is singular; constrain them)")

    def _values(self, name: str, t: float, dofs: np.ndarray) -> np.ndarray:
        d = self._given[name]
        out = np.zeros(d.size)
        for local, x, value in self._cons[name]:
            v = value(x, t) if callable(value) else np.full(local.size, float(value))
            out[np.searchsorted(d, local)] = np.broadcast_to(np.asarray(v, float), local.shape)
        return out[np.searchsorted(d, dofs)]

    def dirichlet_values(self, name: str, t: float) -> np.ndarray:
        """g(t) on the constrained dofs of block ``name`` (sorted as ``constrained[name]``);
        a dof named by several constraints takes the last."""
        return self._values(name, t, self.constrained[name])

    def bath_values(self, t: float) -> np.ndarray:
        """The given p(t) on the bath dofs (sorted as :attr:`bath`)."""
        return self._values("p", t, self.bath)

    @property
    def current_bath(self) -> np.ndarray:
        """The rho0_f dofs held at a current concentration (``Constraint(current=True)``)."""
        return self.constrained["rho0_f"][self._current_mask]

    def nodal_dilatation(self, x: np.ndarray) -> np.ndarray:
        """J_a = int J N_a dV / int N_a dV at every scalar dof, J = det F: the node's mean
        dilatation (the pull-back of a current bath, module docstring), (n_scalar,)."""
        a = self.asm
        J = np.linalg.det(a.deformation_gradient(self.layout.split(x)["u"]))
        num, den = np.zeros(self.n_scalar), np.zeros(self.n_scalar)
        np.add.at(num, self.sdofs, np.einsum("eq,eqa->ea", a.w * J, a.N))
        np.add.at(den, self.sdofs, np.einsum("eq,eqa->ea", a.w, a.N))
        return num / den

    def dirichlet_targets(self, name: str, x: np.ndarray, t: float) -> np.ndarray:
        """The values the constrained dofs of block ``name`` are held at in state ``x``:
        :meth:`dirichlet_values`, times J_a at the dofs of a current bath."""
        g = self.dirichlet_values(name, t)
        if name == "rho0_f" and self._current_mask.any():
            g = g.copy()
            g[self._current_mask] *= self.nodal_dilatation(x)[self.current_bath]
        return g

    def _current_bath_entries(self, x: np.ndarray, ctx: StepContext) -> np.ndarray:
        """Element matrices (e, a, m) of -k g_a dJ_a/du_m in the rows of the current-bath
        dofs (zero elsewhere): the (rho0_f, u) block of their rows k (rho0^f_a - J_a g_a)."""
        a = self.asm
        u = self.layout.split(x)["u"]
        num = []
        for sl in a.chunks():
            F, J, _, _, _ = self._kinematics(u, sl)
            m9 = transpose(inv(F)).reshape(F.shape[:2] + (9,))
            num.append(_pair(a.w[sl] * J, a.N[sl], self._Bt(m9, sl)))
        num = np.concatenate(num)
        den = np.zeros(self.n_scalar)
        np.add.at(den, self.sdofs, np.einsum("eq,eqa->ea", a.w, a.N))
        coef = np.zeros(self.n_scalar)
        g = self.dirichlet_values("rho0_f", ctx.t)[self._current_mask]
        k = self.dirichlet_scale("rho0_f", ctx)
        coef[self.current_bath] = -k * g / den[self.current_bath]
        return coef[self.sdofs][..., None] * num

    def _traction_vector(self, ld: Load) -> np.ndarray:
        import skfem

        facets = self.mesh.facets_satisfying(ld.where, boundaries_only=True)
        if len(facets) == 0:
            raise ValueError("Load 'where' selects no boundary facet")
        fb = skfem.FacetBasis(self.mesh, skfem.ElementVector(self.asm.basis.elem),
                              facets=facets, intorder=self.asm.intorder)
        axi = self.geometry == "axisymmetric"

        @skfem.LinearForm
        def load(v, w):
            return (np.einsum("i...,i...->...", ld.value(w.x), np.asarray(v))
                    * (w.x[0] if axi else 1.0))
        return load.assemble(fb)

    def quadrature_fields(self, rho_q: np.ndarray, sl=slice(None), c_q=None) -> QuadratureFields:
        return QuadratureFields(rho0_c=self._c[sl] if c_q is None else c_q,
                                rho0_c_ini=self._c_ini[sl],
                                rho0_f=rho_q, rho0_f_sat=self._f_sat[sl],
                                axes=self._axes[sl])

    def initial_state(self, *, rho0_f, p=0.0, u=None, rho_s=0.0, rho0_c=None) -> np.ndarray:
        """A state vector from nodal values (arrays) or callables of X / constants
        (``rho0_c`` defaults to ``fields["rho0_c"]`` at the nodes)."""
        X = self.asm.basis.doflocs

        def nodal(name, v, n):
            a = np.asarray(v(X) if callable(v) else v, float)
            try:
                return np.broadcast_to(a, (n,)).copy()
            except ValueError:
                per = ("one per displacement dof, interleaved by component" if name == "u"
                       else "one per node of the scalar space")
                got = f"{name}(X) returned" if callable(v) else f"{name} has"
                raise ValueError(f"initial_state: {got} shape {a.shape}; field {name!r} "
                                 f"needs a scalar or shape ({n},) ({per})") from None
        uu = (np.zeros(self.layout.sizes[0]) if u is None
              else nodal("u", u, self.layout.sizes[0]))
        parts = {"u": uu, "rho0_f": nodal("rho0_f", rho0_f, self.n_scalar),
                 "p": nodal("p", p, self.n_scalar)}
        if "rho_s" in self.names:
            parts["rho_s"] = nodal("rho_s", rho_s, self.n_scalar)
        if "rho0_c" in self.names:
            parts["rho0_c"] = nodal("rho0_c", self.fields["rho0_c"] if rho0_c is None
                                    else rho0_c, self.n_scalar)
        return self.layout.join(parts)

    # ------------------------------------------------------------------ element terms
    def _kinematics(self, u, sl):
        a = self.asm
        F = a.deformation_gradient(u, sl)
        J = np.linalg.det(F)
        if np.any(~np.isfinite(J)) or np.any(J <= 0.0):
            e = sl.start + int(np.argwhere(~(J > 0))[0][0])
            raise CoupledStateError(f"element {e} inverted (det F = {np.nanmin(J):.3e})",
                                    field="u", element=e)
        if a.Pm is None:
            return F, J, J, np.ones_like(J), F
        theta = np.einsum("epq,eq->ep", a.Pm[sl], J)
        if np.any(theta <= 0.0):
            e = sl.start + int(np.argwhere(theta <= 0)[0][0])
            raise CoupledStateError(f"element {e}: projected dilatation <= 0",
                                    field="u", element=e)
        phi = np.cbrt(theta / J)
        return F, J, theta, phi, phi[..., None, None] * F

    def _element(self, x, ctx: StepContext, sl, want: set, jac: set, terms: dict | None = None,
                 extra: dict | None = None):
        """Element residuals (e, m) of the blocks in ``want`` and element matrices
        {(row, col): (e, m, n)} of the pairs in ``jac``. ``terms`` (optional) receives,
        per block, the second of the two terms whose difference is the residual (see
        :meth:`residual_scales`). ``extra`` (optional, with ("p", "rho0_f") in ``jac``)
        receives ``"fixed_stress"``: the element matrices (e, a, b) of
        :meth:`fixed_stress_coupling` from the same pass.

        Every product with dF/dU_m (B) goes through :meth:`_Bt` (B^T applied to an F-space
        field without forming B, ``MechanicsAssembler.apply_Bt``), and every element matrix
        sum_q f_qa g_qb is one batched matrix product over the points: the dense-B einsums
        took half of the coupled Jacobian on the 3840-hexahedron cylinder."""
        a = self.asm
        parts = self.layout.split(x)
        N, G, w = a.N[sl], a.G[sl], a.w[sl]
        rho_e = parts["rho0_f"][self.sdofs[sl]]
        p_e = parts["p"][self.sdofs[sl]]
        rho_q = self._positive(np.einsum("eqa,ea->eq", N, rho_e), "rho0_f", sl)
        c_q = None
        if self.collagen:
            c_q = self._positive(np.einsum("eqa,ea->eq", N, parts["rho0_c"][self.sdofs[sl]]),
                                 "rho0_c", sl)
        rs_q = rs_e = None
        if self.solute is not None:
            rs_e = parts["rho_s"][self.sdofs[sl]]
            rs_q = self._positive(np.einsum("eqa,ea->eq", N, rs_e), "rho_s", sl, strict=False)
        F, J, theta, phi, Fb = self._kinematics(parts["u"], sl)
        fields = self.quadrature_fields(rho_q, sl, c_q)
        res, mats = {}, {}
        m9 = mB = None
        if any("u" in k for k in jac):
            cof, detF = cofactor_and_det(F)
            m9 = (cof / detF[..., None, None]).reshape(F.shape[:2] + (9,))   # F^-T
            mB = self._Bt(m9, sl)                                              # F^-T : dF
        Pi, dPi = ({}, {})
        lumped = self.storage == "lumped"
        if lumped:                  # row sums m_a = int N_a dV; sources at the nodes
            m_e = np.einsum("eq,eqa->ea", w, N)
            c_e = parts["rho0_c"][self.sdofs[sl]] if self.collagen else None
            Pi_n, dPi_n = (reaction_rates(self.reactions,
                                          {"rho0_f": rho_e, "rho0_c": c_e, "model": self.model})
                           if self.reactions else ({}, {}))
        elif self.reactions:
            Pi, dPi = reaction_rates(self.reactions,
                                     {"J": J, "rho0_f": rho_q, "rho_s": rs_q, "rho0_c": c_q,
                                      "Fbar": Fb, "fields": fields, "model": self.model})
        kin = (sl, F, J, theta, phi, Fb, mB, m9)

        if "u" in want or ("u", "u") in jac:
            S, T = element_stress_and_tangent(F, w, self.model, fields,
                                              Pm=None if a.Pm is None else a.Pm[sl],
                                              tangent=("u", "u") in jac)
            if "u" in want:
                res["u"] = self._Bt(S.reshape(S.shape[:2] + (9,)), sl, sum_points=True)
                body = np.zeros_like(res["u"])
                if self.body_force is not None:
                    b0 = np.asarray(self.body_force(a.X[:, sl], ctx.t), float)
                    body = np.einsum("ieq,eqa,eq->eai", b0, N, w).reshape(w.shape[0], -1)
                    res["u"] -= body
                if terms is not None:
                    terms["u"] = body
            if ("u", "u") in jac:
                mats["u", "u"] = a.element_matrices(sl, T)
        if ("u", "rho0_f") in jac:
            Q = self.model.fluid_content_derivative(Fb, fields)
            mats["u", "rho0_f"] = self._stress_content_block(Q, kin)
        if ("u", "rho0_c") in jac or ("p", "rho0_c") in jac:
            Qc, dph_dc = self.model.collagen_content_derivative(Fb, fields)
            if ("u", "rho0_c") in jac:
                mats["u", "rho0_c"] = self._stress_content_block(Qc, kin)
            if ("p", "rho0_c") in jac:
                mats["p", "rho0_c"] = -_mass(w * dph_dc, N)

        sw = weights(ctx.scheme, ctx.step)
        hist = list(ctx.history[:len(sw.a) - 1])

        def rate(name, q_now, weight=None):
            """(a_0 q + sum_i a_i q_i) / dt at the quadrature points; ``weight`` (J) per
            state multiplies each term (the solute's storage J rho^s)."""
            r = sw.a[0] * q_now * (1.0 if weight is None else weight(x))
            for coeff, xh in zip(sw.a[1:], hist):
                qh = np.einsum("eqa,ea->eq", N, self.layout.split(xh)[name][self.sdofs[sl]])
                r = r + coeff * qh * (1.0 if weight is None else weight(xh))
            return r / ctx.dt

        def nodal_rate(name, q_e):
            """(a_0 q_a + sum_i a_i q_a,i) / dt at the element's nodes (lumped storage)."""
            r = sw.a[0] * q_e
            for coeff, xh in zip(sw.a[1:], hist):
                r = r + coeff * self.layout.split(xh)[name][self.sdofs[sl]]
            return r / ctx.dt

        def diagonal(d):
            """(e, a, b) element matrices with d (e, a) on the diagonal."""
            return np.einsum("ea,ab->eab", d, np.eye(d.shape[1]))

        gp = np.einsum("eqad,ea->eqd", G, p_e)                           # GRAD p
        DJ = self.D_f * J
        need_fluid = "rho0_f" in want or any(k[0] == "rho0_f" for k in jac)
        if need_fluid:
            if lumped:
                Xn = self.asm.basis.doflocs[:, self.sdofs[sl]]           # (dim, e, a)
            if "rho0_f" in want:
                flux = np.einsum("eq,eqd,eqad->ea", w * DJ, gp, G)
                if lumped:          # storage and sources at the nodes, the forcing a load
                    src = Pi_n.get("f", np.zeros_like(rho_e))
                    if self.fluid_source is not None:
                        src = src + self.fluid_source(rho_e, Xn, ctx.t)[0]
                    res["rho0_f"] = m_e * (nodal_rate("rho0_f", rho_e) - src) - flux
                    if self.fluid_forcing is not None:
                        f = np.asarray(self.fluid_forcing(a.X[:, sl], ctx.t), float)
                        res["rho0_f"] -= np.einsum("eq,eqa->ea", w * f, N)
                else:
                    src = Pi.get("f", np.zeros_like(rho_q))
                    if self.fluid_source is not None:
                        src = src + self.fluid_source(rho_q, a.X[:, sl], ctx.t)[0]
                    if self.fluid_forcing is not None:
                        src = src + np.asarray(self.fluid_forcing(a.X[:, sl], ctx.t), float)
                    res["rho0_f"] = np.einsum("eq,eqa->ea", w * (rate("rho0_f", rho_q) - src),
                                              N) - flux
                if terms is not None:
                    terms["rho0_f"] = flux
            if ("rho0_f", "u") in jac:
                gG = np.einsum("eqd,eqad->eqa", gp, G)
                mats["rho0_f", "u"] = -_pair(w * DJ, gG, mB)
            if ("rho0_f", "rho0_f") in jac:
                rho_at, X_at = (rho_e, Xn) if lumped else (rho_q, a.X[:, sl])
                c = np.full_like(rho_at, sw.a[0] / ctx.dt)
                if self.fluid_source is not None:
                    c = c - self.fluid_source(rho_at, X_at, ctx.t)[1]
                mats["rho0_f", "rho0_f"] = diagonal(m_e * c) if lumped else _mass(w * c, N)
            if ("rho0_f", "p") in jac:
                mats["rho0_f", "p"] = -_stiffness(w * DJ, G)

        need_p = "p" in want or any(k[0] == "p" for k in jac)
        if need_p:
            ph, dph_dF, dph_drho = self.model.fluid_pressure(Fb, fields)
            if "p" in want:
                p_q = np.einsum("eqa,ea->eq", N, p_e)
                res["p"] = np.einsum("eq,eqa->ea", w * (p_q - ph), N)
                if terms is not None:
                    terms["p"] = np.einsum("eq,eqa->ea", w * ph, N)
            if ("p", "p") in jac:
                mats["p", "p"] = _mass(w, N)
            if ("p", "rho0_f") in jac:
                mats["p", "rho0_f"] = -_mass(w * dph_drho, N)
                if extra is not None:
                    extra["fixed_stress"] = self._fixed_stress_elements(-dph_drho, theta,
                                                                        rho_q, sl)
            if ("p", "u") in jac:
                mats["p", "u"] = -_pair(w, N, self._fbar_chain(dph_dF, kin))

        if self.solute is not None and ("rho_s" in want or any(k[0] == "rho_s" for k in jac)):
            B = a.B(sl) if ("rho_s", "u") in jac else None
            self._solute_terms(x, ctx, sl, want, jac, terms, res, mats, N, G, w, F, J, mB, B,
                               rho_q, rs_q, rs_e, gp, Pi, sw, rate)
        if (lumped and self.collagen
                and ("rho0_c" in want or any(k[0] == "rho0_c" for k in jac))):
            if "rho0_c" in want:
                src = Pi_n.get("c", np.zeros_like(c_e))
                given = np.zeros_like(c_e)
                if self.collagen_forcing is not None:   # given data: its load vector
                    f = np.asarray(self.collagen_forcing(a.X[:, sl], ctx.t), float)
                    given = np.einsum("eq,eqa->ea", w * f, N)
                res["rho0_c"] = m_e * (nodal_rate("rho0_c", c_e) - src) - given
                if terms is not None:
                    terms["rho0_c"] = m_e * src + given
            if ("rho0_c", "rho0_c") in jac:
                mats["rho0_c", "rho0_c"] = diagonal(m_e * (sw.a[0] / ctx.dt))
        elif self.collagen and ("rho0_c" in want or any(k[0] == "rho0_c" for k in jac)):
            if "rho0_c" in want:
                src = Pi.get("c", np.zeros_like(c_q))
                if self.collagen_forcing is not None:
                    src = src + np.asarray(self.collagen_forcing(a.X[:, sl], ctx.t), float)
                res["rho0_c"] = np.einsum("eq,eqa->ea", w * (rate("rho0_c", c_q) - src), N)
                if terms is not None:
                    terms["rho0_c"] = np.einsum("eq,eqa->ea", w * src, N)
            if ("rho0_c", "rho0_c") in jac:
                mats["rho0_c", "rho0_c"] = _mass(w * (sw.a[0] / ctx.dt), N)
        # reaction sources: -int dPi/dv dv w in the row of the species' block
        if lumped:                  # -m_a dPi/dv at node a: diagonal (nodal unknowns only)
            for (sp_, v), d in dPi_n.items():
                row, col = SPECIES_BLOCK[sp_], VARIABLE_BLOCK[v]
                if (row, col) not in jac:
                    continue
                blk = -diagonal(m_e * d)
                mats[row, col] = mats[row, col] + blk if (row, col) in mats else blk
        for (sp_, v), d in dPi.items():
            row, col = SPECIES_BLOCK[sp_], VARIABLE_BLOCK[v]
            if (row, col) not in jac:
                continue
            if v == "J":
                blk = -_pair(w * d * J, N, mB)
            elif v == "Fbar":
                blk = -_pair(w, N, self._fbar_chain(d, kin))
            else:
                blk = -_mass(w * d, N)
            mats[row, col] = mats[row, col] + blk if (row, col) in mats else blk
        return res, mats

    def _Bt(self, V: np.ndarray, sl, sum_points: bool = False) -> np.ndarray:
        """sum_x B_p[x, m] V_p[x, ...] (e, q, m, ...) for an F-space field V (e, q, 9, ...)
        of the elements ``sl``, B_p = dF_p/dU (``sum_points``: also summed over p,
        (e, m, ...)): ``MechanicsAssembler.apply_Bt`` (no B formed), or the dense B when
        the assembler's kernel is the dense one (a subclass that overrides B, as the
        mechanics negative controls do)."""
        a = self.asm
        if a._use_structured_kernel():
            return a.apply_Bt(V, sl, sum_points=sum_points)
        out = np.einsum("eqx...,eqxm->eqm...", V, a.B(sl))
        return out.sum(axis=1) if sum_points else out

    def _fbar_chain(self, g, kin):
        """d s / d u_m (e, q, m) of a pointwise scalar s(Fbar) with ds/dFbar = g
        (e, q, 3, 3), through dFbar = phi (dF - F (F^-T : dF)/3) + Fbar/(3 theta)
        Pm[J F^-T : dF] (plain F: dFbar = dF). ``kin``: (sl, F, J, theta, phi, Fbar,
        F^-T : dF (e, q, m), F^-T (e, q, 9)) of :meth:`_element`."""
        sl, F, J, theta, phi, Fb, mB, _m9 = kin
        a = self.asm
        g9 = g.reshape(F.shape[:2] + (9,))
        gB = self._Bt(g9, sl)
        if a.Pm is None:
            return gB
        gF = np.einsum("eqx,eqx->eq", g9, F.reshape(g9.shape))
        gFb = np.einsum("eqx,eqx->eq", g9, Fb.reshape(g9.shape))
        dth = a.Pm[sl] @ (J[..., None] * mB)                 # d theta_q / d u_m
        return (phi[..., None] * (gB - gF[..., None] * mB / 3.0)
                + (gFb / (3.0 * theta))[..., None] * dth)

    def _positive(self, q, name, sl, strict=True):
        bad = ~np.isfinite(q) | ((q <= 0.0) if strict else (q < 0.0))
        if np.any(bad):
            e = sl.start + int(np.argwhere(bad)[0][0])
            raise CoupledStateError(f"{name} {'<=' if strict else '<'} 0 in element {e} "
                                    f"(min {np.nanmin(q):.4g} kg/m^3)", field=name, element=e)
        return q

    def _stress_content_block(self, Q, kin):
        """int dS/dc : B_a N_b: the momentum balance's derivative with respect to a nodal
        concentration c that the stress depends on pointwise (dP/dc = Q at Fbar), through
        the F-bar stress S = phi P(Fbar) - (P(Fbar) : Fbar / 3) F^-T + projected term:
        sum_q (B^T T1)_qm N_qb + sum_p J_p (F^-T : dF)_pm coef_pb, one batched product over
        the points of both sums (``kin`` as in :meth:`_fbar_chain`)."""
        sl, F, J, theta, phi, Fb, mB, m9 = kin
        a = self.asm
        w, N = a.w[sl], a.N[sl]
        Q = Q.reshape(F.shape[:2] + (9,))
        if a.Pm is None:
            return _pair(w, self._Bt(Q, sl), N)
        ds = w * np.einsum("eqx,eqx->eq", Q, Fb.reshape(Q.shape)) / 3.0
        T1 = (w * phi)[..., None] * Q - ds[..., None] * m9
        coef = np.swapaxes(a.Pm[sl], 1, 2) @ ((ds / theta)[..., None] * N)   # (e, p, b)
        left = np.concatenate([self._Bt(T1, sl), J[..., None] * mB], axis=1)  # (e, 2q, m)
        return np.swapaxes(left, 1, 2) @ np.concatenate([N, coef], axis=1)

    def _solute_terms(self, x, ctx, sl, want, jac, terms, res, mats, N, G, w, F, J, mB, B,
                      rho_q, rs_q, rs_e, gp, Pi, sw, rate):
        """The solute balance of ``reference.coupling.species`` and its Jacobian blocks."""
        d = self.dim
        D = self.solute.D
        grs = np.einsum("eqad,ea->eqd", G, rs_e)
        C = np.einsum("eqki,eqkj->eqij", F, F)
        Ci = inv(C)
        Kd = D * J[..., None, None] * Ci[..., :d, :d]                   # J D C^-1
        Mf = (self.D_f * J)[..., None] * gp                              # M^f
        flux = np.einsum("eqij,eqj->eqi", Kd, grs) - (J * rs_q / rho_q)[..., None] * Mf
        if "rho_s" in want:
            def detF(xs):
                return np.linalg.det(self.asm.deformation_gradient(self.layout.split(xs)["u"], sl))
            src = Pi.get("s", np.zeros_like(rs_q))
            if self.solute.forcing is not None:
                src = src + np.asarray(self.solute.forcing(self.asm.X[:, sl], ctx.t), float)
            ft = np.einsum("eq,eqd,eqad->ea", w, flux, G)
            res["rho_s"] = np.einsum("eq,eqa->ea", w * (rate("rho_s", rs_q, detF) - src), N) + ft
            if terms is not None:
                terms["rho_s"] = -ft
        a0 = sw.a[0] / ctx.dt
        if ("rho_s", "rho_s") in jac:
            mats["rho_s", "rho_s"] = (
                np.einsum("eq,eqa,eqb->eab", w * a0 * J, N, N)
                + np.einsum("eq,eqij,eqbj,eqai->eab", w, Kd, G, G)
                - np.einsum("eq,eqi,eqai,eqb->eab", w * J / rho_q, Mf, G, N))
        if ("rho_s", "rho0_f") in jac:
            mats["rho_s", "rho0_f"] = np.einsum("eq,eqi,eqai,eqb->eab",
                                                w * J * rs_q / rho_q**2, Mf, G, N)
        if ("rho_s", "p") in jac:
            mats["rho_s", "p"] = -np.einsum("eq,eqbi,eqai->eab",
                                            w * J * J * rs_q * self.D_f / rho_q, G, G)
        if ("rho_s", "u") in jac:
            n_m = B.shape[-1]
            dF = B.reshape(F.shape[:2] + (3, 3, n_m))
            dC = np.einsum("eqkim,eqkj->eqijm", dF, F)
            dC = dC + np.swapaxes(dC, 2, 3)
            dCi = -np.einsum("eqik,eqklm,eqlj->eqijm", Ci, dC, Ci)
            dJCi = J[..., None, None, None] * (Ci[..., None] * mB[:, :, None, None, :] + dCi)
            mats["rho_s", "u"] = (
                np.einsum("eq,eqa,eqm->eam", w * a0 * rs_q * J, N, mB)
                + D * np.einsum("eq,eqijm,eqj,eqai->eam", w, dJCi[:, :, :d, :d], grs, G)
                - np.einsum("eq,eqm,eqi,eqai->eam",
                            w * rs_q / rho_q * self.D_f * 2.0 * J * J, mB, gp, G))

    # ------------------------------------------------------------------ global
    def _scatter(self, name: str, Re_chunks) -> np.ndarray:
        n = self.layout.sizes[self.names.index(name)]
        local = self.edofs[name] - self.layout.offsets[name]
        if not Re_chunks:
            return np.zeros(n)
        # one bincount over the chunks in order: the same sums, in the same order, as
        # np.add.at chunk by chunk from zero (several times faster)
        idx = np.concatenate([local[sl].ravel() for sl, _ in Re_chunks])
        val = np.concatenate([np.asarray(Re, float).ravel() for _, Re in Re_chunks])
        return np.bincount(idx, weights=val, minlength=n)

    def _loads_at(self, t: float) -> np.ndarray:
        f = np.zeros(self.layout.sizes[0])
        for vec, g in self._loads:
            f += float(g(t)) * vec
        return f

    def _supply_at(self, t: float, name: str = "rho0_f") -> np.ndarray:
        fn = self.fluid_supply if name == "rho0_f" else self.solute.supply
        q = np.asarray(fn(t), dtype=float)
        if q.shape != (self.n_scalar,):
            raise ValueError(f"the supply of {name!r} must return shape ({self.n_scalar},), "
                             f"got {q.shape}")
        return q

    def _has_supply(self, name: str) -> bool:
        if name == "rho0_f":
            return self.fluid_supply is not None
        return name == "rho_s" and self.solute is not None and self.solute.supply is not None

    def _assembled(self, x: np.ndarray, ctx: StepContext, blocks: tuple[str, ...],
                   with_terms: bool = False):
        """One pass over the elements: {b: R_b} before any row is replaced (loads and
        supplies subtracted), and with ``with_terms`` {b: T_b}, the second of the two terms
        whose difference is R_b (u: body force and loads; rho0_f: flux and supply; p: int
        p^ w; rho_s: flux and supply; rho0_c: source), so that R_b = A_b - T_b."""
        acc = {b: [] for b in blocks}
        tacc = {b: [] for b in blocks}
        for sl in self.asm.chunks():
            terms: dict | None = {} if with_terms else None
            res, _ = self._element(x, ctx, sl, set(blocks), set(), terms=terms)
            for b in blocks:
                acc[b].append((sl, res[b]))
                if with_terms:
                    tacc[b].append((sl, terms[b]))
        R, T = {}, {}
        for b in blocks:
            given = np.zeros(self.layout.sizes[self.names.index(b)])
            if b == "u" and self._loads:
                given += self._loads_at(ctx.t)
            if self._has_supply(b):
                given += self._supply_at(ctx.t, b)
            R[b] = self._scatter(b, acc[b]) - given
            if with_terms:
                T[b] = self._scatter(b, tacc[b]) + given
        return (R, T) if with_terms else R

    def residual(self, x: np.ndarray, ctx: StepContext,
                 blocks: tuple[str, ...] | None = None) -> dict[str, np.ndarray]:
        """{name: R_name} for the blocks asked for (all by default), Dirichlet rows
        k_b (x_d - g_d(t)). Raises :class:`CoupledStateError` on an inadmissible state."""
        blocks = tuple(blocks or self.names)
        return self._with_rows(self._assembled(x, ctx, blocks), x, ctx, blocks)

    def _with_rows(self, out: dict, x: np.ndarray, ctx: StepContext,
                   blocks: tuple[str, ...]) -> dict[str, np.ndarray]:
        """``out`` (assembled residuals) with the Dirichlet and bath rows replaced."""
        parts = self.layout.split(x)
        for b in blocks:
            R = out[b]
            d = self.constrained[b]
            if d.size:
                R[d] = self.dirichlet_scale(b, ctx) * (parts[b][d]
                                                       - self.dirichlet_targets(b, x, ctx.t))
            if b == "rho0_f" and self.bath.size:
                R[self.bath] = self.bath_scale(ctx) * (parts["p"][self.bath]
                                                       - self.bath_values(ctx.t))
        return out

    def residual_scales(self, x: np.ndarray, ctx: StepContext, K=None,
                        residual_out: dict | None = None) -> dict[str, float]:
        """A force scale per block at state ``x``: the sum of the norms of the terms whose
        difference is the residual (u: int S : B, body force and loads; rho0_f: storage,
        sources and flux terms; p: int p w and int p^ w) over the free rows, plus
        k_b (|x_d| + |g_d|) over the Dirichlet rows. The coupled solvers measure each
        block's residual relative to it. Floor: || K_bb c_b 1 || over the free rows, the
        residual of a change of the unknown by its resolution c_b (:attr:`resolution`),
        so that a block at rest (p = 0 before any load) is not measured against zero.
        ``K``: the full Jacobian at x if already assembled (its diagonal blocks are the
        ones the floors need; otherwise each is assembled). ``residual_out``: a dict that
        receives :meth:`residual` at x from the same pass over the elements."""
        R, T = self._assembled(x, ctx, self.names, with_terms=True)
        if residual_out is not None:
            residual_out.update(self._with_rows({b: R[b].copy() for b in self.names}, x, ctx,
                                                tuple(self.names)))
        parts = self.layout.split(x)
        out = {}
        for b in self.names:
            free = np.ones(self.layout.sizes[self.names.index(b)], dtype=bool)
            free[self.constrained[b]] = False
            if b == "rho0_f":
                free[self.bath] = False
            total = float(np.linalg.norm((R[b] + T[b])[free]) + np.linalg.norm(T[b][free]))
            d = self.constrained[b]
            if d.size:                  # the Dirichlet rows k_b (x_d - g_d): both terms
                k = self.dirichlet_scale(b, ctx)
                total += k * (np.linalg.norm(parts[b][d])
                              + np.linalg.norm(self.dirichlet_targets(b, x, ctx.t)))
            if b == "rho0_f" and self.bath.size:
                total += self.bath_scale(ctx) * (np.linalg.norm(parts["p"][self.bath])
                                                 + np.linalg.norm(self.bath_values(ctx.t)))
            if K is None:
                Kb = self.jacobian(x, ctx, (b,), (b,))
            else:
                i = self.layout.indices((b,))
                Kb = K[i][:, i]
            floor = float(np.linalg.norm((Kb @ np.full(Kb.shape[1], self.resolution[b]))[free]))
            out[b] = max(total, floor, np.finfo(float).tiny)
        return out

    def dirichlet_scale(self, name: str, ctx: StepContext) -> float:
        """k_b of ``reference.fem.field``: mean |diagonal| of block b's Jacobian, computed
        once (at the first call) from the state at rest with rho0_f = rho0_f_sat."""
        if name not in self._k:
            x0 = self.initial_state(rho0_f=float(np.mean(self._f_sat)))
            K = self._assemble(x0, ctx, ((name, name),), raw=True)
            self._k[name] = float(np.mean(np.abs(K.diagonal())))
        return self._k[name]

    def bath_scale(self, ctx: StepContext) -> float:
        """k of the bath rows: mean |diagonal| of dR_rho/dp (the flux stiffness), computed
        once from the state at rest, so that k (p_d - g_d) is a fluid-balance residual."""
        if "bath" not in self._k:
            x0 = self.initial_state(rho0_f=float(np.mean(self._f_sat)))
            K = self._assemble(x0, ctx, (("rho0_f", "p"),), raw=True)
            self._k["bath"] = float(np.mean(np.abs(K.diagonal())))
        return self._k["bath"]

    def bath_outflow(self, x: np.ndarray, ctx: StepContext) -> np.ndarray:
        """int_Gamma M^f . N w dA at the bath dofs (kg/s, axisymmetric per radian; outward
        positive): the reaction of the replaced fluid-balance rows, minus their unreplaced
        residual (the weak balance with the boundary term is R_rho + int_Gamma M.N w = 0)."""
        return -self._assembled(x, ctx, ("rho0_f",))["rho0_f"][self.bath]

    def fluid_outflow(self, x: np.ndarray, ctx: StepContext) -> np.ndarray:
        """int_Gamma M^f . N w dA at every dof whose fluid-balance row is replaced, the bath
        dofs and the rho0_f-constrained ones (sorted, ``np.union1d`` of the two; kg/s,
        axisymmetric per radian; outward positive): as :meth:`bath_outflow`, the reaction
        of those rows."""
        d = np.union1d(self.bath, self.constrained["rho0_f"])
        return -self._assembled(x, ctx, ("rho0_f",))["rho0_f"][d]

    def _targets(self, rows, cols, r_off, c_off):
        """The replaced rows of a matrix with blocks ``rows`` x ``cols``: (matrix row,
        matrix column of its constraint or -1 when that block is absent, name of k)."""
        out = []
        for n in rows:
            for dofs, target, kname in ((self.constrained[n], n, n),
                                        (self.bath if n == "rho0_f" else (), "p", "bath")):
                dofs = np.asarray(dofs, dtype=np.int64)
                if dofs.size == 0:
                    continue
                col = dofs + c_off[target] if target in cols else np.full(dofs.size, -1)
                out.append((dofs + r_off[n], col, kname))
        return out

    def _pattern(self, rows: tuple[str, ...], cols: tuple[str, ...], pairs):
        key = (rows, cols, tuple(pairs))
        if key not in self._patterns:
            ri = {n: self.layout.indices((n,)) for n in rows}
            r_off, c_off = {}, {}
            o = 0
            for n in rows:
                r_off[n] = o
                o += ri[n].size
            n_rows = o
            o = 0
            for n in cols:
                c_off[n] = o
                o += self.layout.sizes[self.names.index(n)]
            n_cols = o
            R, C = [], []
            for (r, c) in pairs:
                er = self.edofs[r] - self.layout.offsets[r] + r_off[r]
                ec = self.edofs[c] - self.layout.offsets[c] + c_off[c]
                mr, mc = er.shape[1], ec.shape[1]
                R.append(np.repeat(er, mc, axis=1).ravel())
                C.append(np.tile(ec, (1, mr)).ravel())
            pat = SparsityPattern(np.concatenate(R), np.concatenate(C), (n_rows, n_cols))
            targets = self._targets(rows, cols, r_off, c_off)
            placed = [(r, c, k) for r, c, k in targets if c[0] >= 0]
            dr = None
            if placed:
                rr = np.concatenate([r for r, _, _ in placed])
                cc = np.concatenate([c for _, c, _ in placed])
                kn = np.concatenate([[k] * r.size for r, _, k in placed])
                order = np.argsort(rr)
                dr = (DirichletRows(pat.indptr, pat.indices, rr[order], cc[order]), kn[order])
            zero = [r for r, c, _ in targets if c[0] < 0]
            zr = None
            if zero:
                row_of = np.repeat(np.arange(n_rows), np.diff(pat.indptr))
                zr = np.flatnonzero(np.isin(row_of, np.concatenate(zero)))
            self._patterns[key] = (pat, dr, zr)
        return self._patterns[key]

    def _assemble(self, x, ctx, pairs, rows=None, cols=None, raw=False, fixed_stress_out=None):
        rows = rows or tuple(dict.fromkeys(r for r, _ in pairs))
        cols = cols or tuple(dict.fromkeys(c for _, c in pairs))
        pat, dr, zr = self._pattern(rows, cols, pairs)
        # the element matrices go straight into the pattern's entry order (pair by pair,
        # element by element): no list of chunks and no concatenation of 5 M entries
        size = {pc: self.edofs[pc[0]].shape[1] * self.edofs[pc[1]].shape[1] for pc in pairs}
        start, o = {}, 0
        for pc in pairs:
            start[pc] = o
            o += self.asm.n_elements * size[pc]
        data = np.empty(o)
        extra = {} if fixed_stress_out is not None else None
        fs = []
        for sl in self.asm.chunks():
            _, mats = self._element(x, ctx, sl, set(), set(pairs), extra=extra)
            for pc in pairs:
                b = start[pc] + sl.start * size[pc]
                data[b:b + (sl.stop - sl.start) * size[pc]] = mats[pc].ravel()
            if extra is not None and "fixed_stress" in extra:
                fs.append(extra.pop("fixed_stress"))
        K = pat.assemble(data)
        if fixed_stress_out is not None:
            fixed_stress_out["C"] = self._fixed_stress_matrix(fs) if fs else None
        if raw:
            return K
        if zr is not None:
            K.data[zr] = 0.0
        if dr is not None:
            rows_, names = dr
            scale = {n: (self.bath_scale(ctx) if n == "bath" else self.dirichlet_scale(n, ctx))
                     for n in set(names)}
            K = rows_.apply(K, np.array([scale[n] for n in names]))
        if self._current_mask.any() and ("rho0_f", "u") in pairs:
            vals = [np.zeros(self.edofs[r].size * self.edofs[c].shape[1])
                    if (r, c) != ("rho0_f", "u") else self._current_bath_entries(x, ctx).ravel()
                    for (r, c) in pairs]
            K.data += pat.assemble(np.concatenate(vals)).data
        return K

    def jacobian(self, x: np.ndarray, ctx: StepContext, rows: tuple[str, ...] | None = None,
                 cols: tuple[str, ...] | None = None, *, drop: tuple = (),
                 fixed_stress_out: dict | None = None) -> sp.csr_matrix:
        """dR_rows/dx_cols (CSR, blocks in the given order), Dirichlet rows of the diagonal
        blocks k_b e_d (and zero in the off-diagonal blocks). ``drop``: (row, col) pairs
        left out (negative controls only). ``fixed_stress_out``: a dict that receives
        ``"C"``, the fixed-stress coupling of :meth:`fixed_stress_coupling` at x from the
        same pass over the elements (None when the block (p, rho0_f) is not assembled or
        the bound has none), for the block preconditioner of
        ``reference.coupling.blocksolve``."""
        rows = tuple(rows or self.names)
        cols = tuple(cols or rows)
        pairs = [(r, c) for r in rows for c in cols if (r, c) in self.pairs
                 and (r, c) not in drop]
        return self._assemble(x, ctx, pairs, rows, cols, fixed_stress_out=fixed_stress_out)

    def fixed_stress_coupling(self, x: np.ndarray, ctx: StepContext) -> sp.csr_matrix | None:
        """The fixed-stress coupling C (n_scalar, n_scalar) at x, in the units of
        dR_p/drho0^f (m^3 Pa m^3/kg): the block the preconditioner of
        ``reference.coupling.blocksolve`` adds to dR_p/drho0^f to stand for the
        mechanics' response the transport block alone does not see,

            C_ab = -int c N_a Pm[N_b] dV,   c = M^2 / (M + K),

        M = -dp^/drho0^f at fixed Fbar (the fluid's own slope), K = K_0 theta / rho0^f with
        K_0 = NETWORK_BULK_MODULUS (the network's small-strain bulk modulus: the drained
        solid's stiffness against the dilatation), Pm the F-bar projection of the
        dilatation (identity for the plain formulation). This is the projected fixed-stress
        law of ``reference.coupling.solvers.ProjectedFixedStress`` on every p row that is
        not a Dirichlet row (the bath's rows included: there a preconditioner needs the
        response of the element mean, while a split pass must not drain it), with K_0 for
        the collagen's K^c (the preconditioner is insensitive to it: M / K ~ 5e4, measured
        spectrum of the preconditioned Jacobian within 5e-5 of 1 for K from 0 to K^c).
        None for a bound whose momentum balance does not read rho0^f (the exact Schur
        complement then has no such term) or without the block (p, rho0_f)."""
        out: dict = {}
        self.jacobian(x, ctx, fixed_stress_out=out)
        return out.get("C")

    def _fixed_stress_elements(self, M, theta, rho_q, sl):
        """Element matrices (e, a, b) of :meth:`fixed_stress_coupling` over the elements
        ``sl``: M = -dp^/drho0^f, theta, rho0^f at their quadrature points; None for a
        bound without the term."""
        if self.model.fluid != "upper":
            return None
        a = self.asm
        K = NETWORK_BULK_MODULUS * theta / rho_q
        with np.errstate(invalid="ignore", divide="ignore"):
            c = np.where(M > 0, M * M / (M + K), 0.0)
        N = a.N[sl]
        PN = N if a.Pm is None else a.Pm[sl] @ N                 # Pm applied to N_b
        return -_pair(a.w[sl] * c, N, PN)

    def _fixed_stress_matrix(self, chunks) -> sp.csr_matrix | None:
        """The (n_scalar, n_scalar) CSR matrix of the element matrices ``chunks``, rows of
        the constrained p dofs zeroed (their Dirichlet rows stay k e_d)."""
        if any(c is None for c in chunks):
            return None
        if "fixed_stress" not in self._patterns:
            pat = SparsityPattern.block(self.sdofs, self.sdofs, (self.n_scalar,) * 2)
            d = self.constrained["p"]
            row_of = np.repeat(np.arange(self.n_scalar), np.diff(pat.indptr))
            self._patterns["fixed_stress"] = (pat, np.flatnonzero(np.isin(row_of, d)))
        pat, zero = self._patterns["fixed_stress"]
        C = pat.assemble(np.concatenate([c.ravel() for c in chunks]))
        C.data[zero] = 0.0
        return C

    def fixed_stress(self, x: np.ndarray, ctx: StepContext, *, beta: float = 1.0):
        """The fixed-stress transport step at the displacement of ``x`` (see
        ``reference.coupling.solvers.accelerated``): R_rho unchanged and
        R_p^fs = int (p - p^_k - L (rho0^f - rho_k)) w, L = -beta K^c theta / rho_k, with
        p^_k, rho_k at the quadrature points of ``x`` and K^c = (1/9) 1 : A^c : 1 the
        solid's drained bulk modulus (collagen tangent at Fbar)."""
        ph, L, rk = [], [], []
        for rho_q, theta, Fb, f in self._points(x):
            ph.append(self.model.fluid_pressure(Fb, f)[0])
            A = self.model._c(Fb, f, "tangent")
            L.append(-beta * np.einsum("...iikk->...", A) / 9.0 * theta / rho_q)
            rk.append(rho_q)
        return FixedStress(self, ctx, np.concatenate(ph), np.concatenate(L), np.concatenate(rk))

    def _points(self, x: np.ndarray):
        """Per chunk: (rho0^f, theta, Fbar, QuadratureFields) at the quadrature points of x,
        the collagen from the unknown when it is one."""
        a = self.asm
        parts = self.layout.split(x)
        for sl in a.chunks():
            rho_q = np.einsum("eqa,ea->eq", a.N[sl], parts["rho0_f"][self.sdofs[sl]])
            c_q = (np.einsum("eqa,ea->eq", a.N[sl], parts["rho0_c"][self.sdofs[sl]])
                   if self.collagen else None)
            _, _, theta, _, Fb = self._kinematics(parts["u"], sl)
            yield rho_q, theta, Fb, self.quadrature_fields(rho_q, sl, c_q)

    def fluid_slopes(self, x: np.ndarray, *, beta: float = 1.0):
        """(M, K) at the quadrature points (e, q) of x: M = -dp^/drho0^f, the fluid's own
        slope at fixed F (0 on the cavitated branch and for the lower bound), and
        K = beta K^c theta / rho0^f, K^c = (1/9) 1 : A^c : 1 the drained solid's bulk
        modulus at Fbar, in the same units (Pa m^3/kg); for the fixed-stress splits."""
        M, K = [], []
        for rho_q, theta, Fb, f in self._points(x):
            M.append(-self.model.fluid_pressure(Fb, f)[2])
            A = self.model._c(Fb, f, "tangent")
            K.append(beta * np.einsum("...iikk->...", A) / 9.0 * theta / rho_q)
        return np.concatenate(M), np.concatenate(K)

    # ------------------------------------------------------------------ output
    def nodal_field(self, x: np.ndarray, name: str) -> np.ndarray:
        return self.layout.split(x)[name]

    def flux(self, x: np.ndarray) -> np.ndarray:
        """M^f = D^f J GRAD p at the quadrature points, (e, q, dim), kg/m^2/s."""
        parts = self.layout.split(x)
        F = self.asm.deformation_gradient(parts["u"])
        gp = np.einsum("eqad,ea->eqd", self.asm.G, parts["p"][self.sdofs])
        return self.D_f * np.linalg.det(F)[..., None] * gp

    def total_fluid_mass(self, x: np.ndarray) -> float:
        """int rho0^f dV (axisymmetric: per radian), kg."""
        return self.total_masses(x)["f"]

    def total_masses(self, x: np.ndarray) -> dict[str, float]:
        """{species: mass} over Omega_0 (axisymmetric: per radian), kg: fluid
        int rho0^f dV, collagen int rho0^c dV (the given field when it is not an
        unknown), solute int J rho^s dV."""
        a = self.asm
        parts = self.layout.split(x)

        def integral(q):
            return float(np.einsum("eq,eq->", a.w, q))

        def at_q(name):
            return np.einsum("eqa,ea->eq", a.N, parts[name][self.sdofs])
        out = {"f": integral(at_q("rho0_f")),
               "c": integral(at_q("rho0_c") if self.collagen else self._c)}
        if self.solute is not None:
            J = np.linalg.det(a.deformation_gradient(parts["u"]))
            out["s"] = integral(J * at_q("rho_s"))
        return out


def _pair(c: np.ndarray, A: np.ndarray, B: np.ndarray) -> np.ndarray:
    """sum_q c_q A_qa B_qm per element, (e, a, m), as one batched matrix product:
    c (e, q) a weight (quadrature weight times a coefficient), A (e, q, a), B (e, q, m)."""
    return np.swapaxes(c[..., None] * A, 1, 2) @ B


def _mass(c: np.ndarray, N: np.ndarray) -> np.ndarray:
    """int c N_a N_b per element, (e, a, b): :func:`_pair` with the basis N (e, q, a)."""
    return _pair(c, N, N)


def _stiffness(c: np.ndarray, G: np.ndarray) -> np.ndarray:
    """int c GRAD N_a . GRAD N_b per element, (e, a, b), G (e, q, a, d): one batched
    product over (point, direction)."""
    e, q, n, d = G.shape
    Gt = np.swapaxes(G, 1, 2).reshape(e, n, q * d)
    Gc = np.swapaxes(c[..., None, None] * G, 1, 2).reshape(e, n, q * d)
    return Gc @ np.swapaxes(Gt, 1, 2)


COUPLING_PAIRS = {("u", "u"), ("u", "rho0_f"), ("rho0_f", "u"), ("rho0_f", "rho0_f"),
                  ("rho0_f", "p"), ("p", "u"), ("p", "rho0_f"), ("p", "p")}
"""The non-zero blocks (dR_u/dp = 0: the momentum balance uses the pointwise stress)."""


class FixedStress:
    """Residual and Jacobian of the fixed-stress transport step (``CoupledProblem.fixed_stress``)."""

    def __init__(self, problem: CoupledProblem, ctx: StepContext, ph, L, rho_k):
        self.pb, self.ctx, self.ph, self.L, self.rho_k = problem, ctx, ph, L, rho_k

    @property
    def names(self) -> tuple[str, ...]:
        """The blocks of the transport step (``CoupledProblem.transport_names``)."""
        return self.pb.transport_names

    def residual(self, x: np.ndarray) -> dict[str, np.ndarray]:
        pb, a = self.pb, self.pb.asm
        out = pb.residual(x, self.ctx, tuple(n for n in self.names if n != "p"))
        parts = pb.layout.split(x)
        N, w = a.N, a.w
        rho_q = np.einsum("eqa,ea->eq", N, parts["rho0_f"][pb.sdofs])
        p_q = np.einsum("eqa,ea->eq", N, parts["p"][pb.sdofs])
        Re = np.einsum("eq,eqa->ea", w * (p_q - self.ph - self.L * (rho_q - self.rho_k)), N)
        R = np.zeros(pb.n_scalar)
        np.add.at(R, pb.sdofs, Re)
        d = pb.constrained["p"]
        if d.size:
            R[d] = pb.dirichlet_scale("p", self.ctx) * (parts["p"][d]
                                                         - pb.dirichlet_values("p", self.ctx.t))
        out["p"] = R
        return {n: out[n] for n in self.names}

    def jacobian(self, x: np.ndarray) -> sp.csr_matrix:
        pb = self.pb
        names = self.names
        K = pb.jacobian(x, self.ctx, names, names, drop=(("p", "rho0_f"),))
        a = pb.asm
        Ke = -np.einsum("eq,eqa,eqb->eab", a.w * self.L, a.N, a.N)
        n = pb.n_scalar
        r0, c0 = n * names.index("p"), n * names.index("rho0_f")   # scalar blocks, size n
        rows = np.repeat(pb.sdofs, pb.sdofs.shape[1], axis=1).ravel()
        cols = np.tile(pb.sdofs, (1, pb.sdofs.shape[1])).ravel()
        C = sp.csr_matrix((Ke.ravel(), (rows + r0, cols + c0)), shape=K.shape)
        d = pb.constrained["p"]
        if d.size:
            mask = np.ones(K.shape[0])
            mask[d + r0] = 0.0
            C = sp.diags(mask) @ C
        return (K + C).tocsr()
