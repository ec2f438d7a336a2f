"""One finite-strain mechanics solve: problem, Dirichlet data, Newton with load stepping, VTU.

The state is the displacement vector u (n_dofs,), interleaved by component. The residual
over that explicit state is

    R(u; lambda) = int S(F(u)) : B dV - lambda int b0 . v dV      (free rows)
    R_D          = k_D (u_D - lambda g_D)                          (Dirichlet rows)

with k_D a stiffness scale (mean diagonal of the tangent at u = 0) so that both kinds of
row carry force units, and the Jacobian is its exact derivative (consistent tangent,
``reference.mechanics.fbar``). ``lambda`` in (0, 1] is the load factor: it scales the
Dirichlet values and the body force and, with ``ramp_growth``, moves the concentrations
from their stress-free values (rho0_c_ini, rho0_f_sat) to the given ones.

Load stepping: equal increments; the predictor is the secant extrapolation of the last two
converged states. A step whose Newton iteration fails (no decrease, too many iterations,
an inverted element J <= 0 or a locked chain r >= L in every trial) is halved, up to
``max_cuts`` times in a row (the increment regrows after two successes); then
:class:`MechanicsSolveError` names the step, the load, the first bad element and, for the
WLC network, the largest chain stretch r/L of the last Newton iterate and where it is (a
step that fails near locking says so). Output files are written to a temporary name and
renamed.

Input is checked where it enters, naming the culprit: the mesh (not empty), the fields
(every concentration the model needs, :func:`required_fields`, at the quadrature points'
shape), the axes and body force shapes, each Dirichlet condition (an integer component,
a boolean ``where`` of one entry per dof location, a finite value per selected dof), and,
at ``solve``, the initial state's length, the counts and tolerances, and that the
Dirichlet conditions remove every rigid motion (:func:`free_rigid_motions`;
otherwise the tangent is singular).
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass, field
from typing import Any

import numpy as np
import scipy.sparse as sp

from reference import validation as check
from reference.atomic import atomic_path
from reference.fem.linsolve import DEFAULT_LINEAR_SOLVER, get_linear_solver
from reference.fem.newton import NewtonError, NewtonResult, newton
from reference.fem.spaces import check_mesh
from reference.mechanics.assembly import MechanicsAssembler
from reference.mechanics.fbar import FORMULATIONS, element_stress_and_tangent
from reference.mechanics.kinematics import fbar as fbar_of
from reference.mechanics.kinematics import unit_cell_axes
from reference.mechanics.tissue import QuadratureFields

FIELD_NAMES = ("rho0_c", "rho0_c_ini", "rho0_f", "rho0_f_sat")
NEAR_LOCKING = 0.98   # r/L from which a failure message says "near locking"


def required_fields(model) -> tuple[str, ...]:
    """The concentrations a mechanics problem must be given for ``model``.

    ``model.required_fields`` if the model declares it; otherwise rho0_c always (the
    collagen law's), and rho0_f unless the model's stress does not depend on the fluid
    content (``fluid`` "none", or "lower" without the fluid growth of ``lower_growth``
    "product"). rho0_c_ini defaults to rho0_c (no growth) and rho0_f_sat to rho0_f (the
    fluid at saturation): those are not required.
    """
    declared = getattr(model, "required_fields", None)
    if declared is not None:
        return tuple(declared)
    fluid = getattr(model, "fluid", None)
    if fluid in ("none", "lower") and not getattr(model, "fluid_growth", False):
        return ("rho0_c",)
    return ("rho0_c", "rho0_f")


class MechanicsSolveError(RuntimeError):
    """The load step could not be completed even after ``max_cuts`` halvings.

    ``chain_stretch``: the largest r/L of the last Newton iterate with its place,
    ``{"ratio", "element", "point", "X"}``, or None (no WLC network in the model).
    """

    def __init__(self, message: str, *, step: int, load: float, element: int | None,
                 reason: str, history: list | None = None, chain_stretch: dict | None = None):
        super().__init__(message)
        self.step, self.load, self.element, self.reason = step, load, element, reason
        self.history = history or []
        self.chain_stretch = chain_stretch


@dataclass(frozen=True)
class Dirichlet:
    """u_component = lambda * value at every dof whose location satisfies ``where``.

    where : callable x (dim, n) -> bool (n,), evaluated at the dof locations (vertices and,
        for Q2, edge/face/cell nodes). value : float or callable x (dim, n) -> (n,), m.
    """

    where: Callable[[np.ndarray], np.ndarray]
    component: int
    value: float | Callable[[np.ndarray], np.ndarray] = 0.0


@dataclass(frozen=True)
class Traction:
    """Dead load T0 (force per unit reference area, Pa) on the boundary facets whose
    midpoints satisfy ``where``: adds -lambda int T0 . v dA to the residual.
    value : callable x (dim, ...) -> (dim, ...) at facet quadrature points (reference)."""

    where: Callable[[np.ndarray], np.ndarray]
    value: Callable[[np.ndarray], np.ndarray]


@dataclass
class MechanicsProblem:
    """A mechanics problem on a mesh with given concentration fields (docs/api-mechanics.md).

    ``fields`` maps names of :data:`FIELD_NAMES` to concentrations, kg/m^3 (a float, a
    callable of the reference points X (dim, e, q), or an (e, q) array). Those the model
    needs (:func:`required_fields`) must be given: there is no default value; rho0_c_ini
    defaults to rho0_c and rho0_f_sat to rho0_f.
    """

    mesh: Any
    geometry: str
    order: int
    model: Any
    fields: dict = field(default_factory=dict)
    axes: Any = "cylindrical"
    dirichlet: list = field(default_factory=list)
    body_force: Callable[[np.ndarray], np.ndarray] | None = None
    traction: list = field(default_factory=list)
    formulation: str = "fbar"
    ramp_growth: bool = True
    intorder: int | None = None

    def __post_init__(self) -> None:
        if self.formulation not in FORMULATIONS:
            raise ValueError(f"formulation must be one of {FORMULATIONS}, "
                             f"got {self.formulation!r}")
        unknown = set(self.fields) - set(FIELD_NAMES)
        if unknown:
            raise ValueError(f"unknown fields {sorted(unknown)}; known: {FIELD_NAMES}")


@dataclass
class MechanicsSolution:
    u: np.ndarray
    loads: list[float]
    newton: list[NewtonResult]
    cuts: int = 0
    # per accepted step: (out-of-balance force on the free rows, the target it was held
    # to), N; empty when solve(eq_rtol=None)
    equilibrium: list[tuple[float, float]] = field(default_factory=list)


# The default linear solver of the Newton steps (SuperLU, COLAMD ordering: measured 1.5x
# faster than MMD on the 3D Q2 systems here; see docs/api-mechanics.md). The old name is
# kept as an alias; other choices: reference.fem.linsolve.get_linear_solver.
sparse_lu_solve = get_linear_solver(DEFAULT_LINEAR_SOLVER)


def _at_points(value, X: np.ndarray, name: str) -> np.ndarray:
    shape = X.shape[1:]
    if callable(value):
        out = np.asarray(value(X), dtype=float)
    else:
        out = np.asarray(value, dtype=float)
    if out.shape != shape:
        try:
            out = np.broadcast_to(out, shape).copy()
        except ValueError:
            raise ValueError(f"field {name!r} has shape {out.shape}, which does not broadcast "
                             f"to the quadrature points (n_elements, n_points) = {shape}"
                             ) from None
    if not np.all(np.isfinite(out)):
        raise ValueError(f"field {name!r} is not finite at every quadrature point")
    if np.any(out <= 0.0):
        e = int(np.argwhere(out <= 0.0)[0][0])
        raise ValueError(f"field {name!r} must be > 0 (element {e})")
    return out


def rigid_motions(doflocs: np.ndarray, geometry: str) -> tuple[np.ndarray, list[str]]:
    """The infinitesimal rigid motions at the displacement dofs, (n_dofs, k), and their
    names, for dof locations ``doflocs`` (dim, n) and dofs interleaved by component
    (dof ``dim * a + c`` is component c at location a).

    3D (k = 6): the translations along x, y, z and the rotations w x (X - X_c) about the
    axes through the centroid X_c of the dof locations (scaled by the mesh extent, so
    each column's entries are at most about 1). Axisymmetric (k = 1): the translation
    along z; a radial translation is not rigid (it strains the hoop direction).
    """
    X = np.asarray(doflocs, float)
    n = X.shape[1]
    if geometry == "axisymmetric":
        modes = np.zeros((2 * n, 1))
        modes[1::2, 0] = 1.0
        return modes, ["translation along z"]
    Y = (X - X.mean(axis=1, keepdims=True)) / max(float(np.max(np.ptp(X, axis=1))), 1e-300)
    modes = np.zeros((3 * n, 6))
    for i in range(3):
        modes[i::3, i] = 1.0
        modes[:, 3 + i] = np.cross(np.eye(3)[i], Y.T).reshape(3 * n)
    names = ["translation along x", "translation along y", "translation along z",
             "rotation about x", "rotation about y", "rotation about z"]
    return modes, names


def free_rigid_motions(doflocs: np.ndarray, geometry: str,
                       dirichlet_dofs: np.ndarray) -> list[str]:
    """The rigid motions (:func:`rigid_motions`) that Dirichlet conditions on the
    displacement dofs ``dirichlet_dofs`` leave free (empty: all removed).

    A rigid motion m is removed iff it is nonzero at some Dirichlet dof; a combination
    of them is free iff the Dirichlet rows of the modes, (n_D, k), have a null vector.
    The modes that vanish at every Dirichlet dof are named singly, a remaining null
    vector as the combination (coefficients of the unit-scaled modes of
    :func:`rigid_motions`). With a free rigid motion the tangent is singular.
    """
    modes, names = rigid_motions(doflocs, geometry)
    A = modes[np.asarray(dirichlet_dofs, dtype=int)]
    tol = 1e-10                       # the modes' entries are 0 or of order 1
    single = np.linalg.norm(A, axis=0) <= tol
    free = [names[j] for j in np.flatnonzero(single)]
    rest = np.flatnonzero(~single)
    if rest.size:
        _, sv, Vt = np.linalg.svd(A[:, rest], full_matrices=True)
        sv = np.concatenate([sv, np.zeros(rest.size - sv.size)])
        for v in Vt[sv <= tol * sv.max()]:
            v = v / v[np.argmax(np.abs(v))]
            free.append(" + ".join(f"{c:.3g} {names[j]}" for c, j in zip(v, rest)
                                   if abs(c) > 1e-6))
    return free


class MechanicsSolver:
    """Residual, Jacobian, load stepping and output of a :class:`MechanicsProblem`."""

    def __init__(self, problem: MechanicsProblem):
        self.problem = p = problem
        check_mesh(p.mesh)
        self.asm = MechanicsAssembler(p.mesh, p.geometry, p.order, intorder=p.intorder,
                                      fbar=(p.formulation == "fbar"))
        self.basis, self.dim, self.n_dofs = self.asm.basis, self.asm.dim, self.asm.n_dofs
        self.doflocs = self.basis.doflocs
        X = self.asm.X
        self._setup_dirichlet()
        f = dict(p.fields)
        # a missing concentration the model needs is an error at its first use (fields(),
        # so every residual, tangent and solve; a solver built only for its mesh data, dofs
        # or Dirichlet rows does not need them); one the model does not use (rho0_f of the
        # collagen alone or the lower bound) is None when not given, never a made-up value
        self._missing = [k for k in required_fields(p.model) if k not in f]
        self._c = _at_points(f["rho0_c"], X, "rho0_c") if "rho0_c" in f else None
        self._c_ini = (None if "rho0_c_ini" not in f and self._c is None
                       else _at_points(f.get("rho0_c_ini", self._c), X, "rho0_c_ini"))
        self._f = _at_points(f["rho0_f"], X, "rho0_f") if "rho0_f" in f else None
        self._f_sat = (None if "rho0_f_sat" not in f and self._f is None
                       else _at_points(f.get("rho0_f_sat", self._f), X, "rho0_f_sat"))
        if isinstance(p.axes, str):
            self._axes = unit_cell_axes(X, p.geometry, p.axes)
        else:
            axes = np.asarray(p.axes, float)
            try:
                self._axes = np.broadcast_to(axes, X.shape[1:] + (3, 3))
            except ValueError:
                raise ValueError(f"axes has shape {axes.shape}, which does not broadcast to "
                                 f"(n_elements, n_points, 3, 3) = {X.shape[1:] + (3, 3)}"
                                 ) from None
        self._b0 = None
        if p.body_force is not None:
            b0 = np.asarray(p.body_force(X), float)
            want = (self.dim,) + X.shape[1:]
            if b0.shape != want:
                raise ValueError(f"body_force(X) must return shape (dim, n_elements, "
                                 f"n_points) = {want}, got {b0.shape}")
            self._b0 = np.moveaxis(b0, 0, -1)
        self._traction = self._traction_vector()
        self._bc_scale = None
        self.last_failure: tuple[np.ndarray, float] | None = None

    # ---------------------------------------------------------------- data
    def _setup_dirichlet(self) -> None:
        dofs, vals = [], []
        n_loc = self.doflocs.shape[1]
        for k, bc in enumerate(self.problem.dirichlet):
            c = bc.component
            if (isinstance(c, (bool, np.bool_)) or not isinstance(c, (int, np.integer))
                    or not 0 <= c < self.dim):
                raise ValueError(f"dirichlet[{k}]: Dirichlet component must be an integer in "
                                 f"[0, {self.dim}), got {c!r}")
            mask = np.asarray(bc.where(self.doflocs))
            if mask.dtype != bool or mask.shape != (n_loc,):
                raise ValueError(f"dirichlet[{k}] (component {c}): 'where' must return a "
                                 f"boolean array of shape ({n_loc},), one entry per dof "
                                 f"location, got dtype {mask.dtype}, shape {mask.shape}")
            sel = np.flatnonzero(mask)
            if sel.size == 0:
                raise ValueError(f"dirichlet[{k}]: Dirichlet 'where' selects no dof "
                                 f"(component {c})")
            x = self.doflocs[:, sel]
            v = np.asarray(bc.value(x) if callable(bc.value)
                           else np.full(sel.size, float(bc.value)), float)
            if v.shape not in ((), (1,), sel.shape):
                raise ValueError(f"dirichlet[{k}] (component {c}): 'value' must be a scalar "
                                 f"or shape {sel.shape} (one per selected dof), got shape "
                                 f"{v.shape}")
            v = np.broadcast_to(v, sel.shape)
            if not np.all(np.isfinite(v)):
                i = int(np.flatnonzero(~np.isfinite(v))[0])
                raise ValueError(f"dirichlet[{k}] (component {c}): 'value' is not finite at "
                                 f"dof {self.dim * sel[i] + c}, x = {x[:, i].tolist()}")
            dofs.append(self.dim * sel + c)
            vals.append(v)
        if dofs:
            d = np.concatenate(dofs)
            v = np.concatenate(vals)
            self.dirichlet_dofs, idx = np.unique(d, return_index=True)
            self.dirichlet_values = v[idx]
        else:
            self.dirichlet_dofs = np.zeros(0, dtype=int)
            self.dirichlet_values = np.zeros(0)

    def _traction_vector(self) -> np.ndarray:
        """int T0 . v dA over the traction facets (dead load), (n_dofs,)."""
        import skfem

        out = np.zeros(self.n_dofs)
        mesh, p = self.problem.mesh, self.problem
        for k, tr in enumerate(p.traction):
            facets = mesh.facets_satisfying(tr.where, boundaries_only=True)
            if len(facets) == 0:
                raise ValueError(f"traction[{k}]: Traction 'where' selects no boundary facet")
            fb = skfem.FacetBasis(mesh, skfem.ElementVector(self.basis.elem), facets=facets,
                                  intorder=self.asm.intorder)
            xf = np.asarray(fb.global_coordinates())
            T0 = np.shape(tr.value(xf))
            if T0 != xf.shape:
                raise ValueError(f"traction[{k}]: 'value(x)' must return shape (dim, "
                                 f"n_facets, n_points) = {xf.shape}, got {T0}")
            geom = p.geometry

            @skfem.LinearForm
            def load(v, w, value=tr.value, axi=(geom == "axisymmetric")):
                wgt = w.x[0] if axi else 1.0
                return np.einsum("i...,i...->...", value(w.x), np.asarray(v)) * wgt
            out += load.assemble(fb)
        return out

    def quadrature_points(self) -> np.ndarray:
        """Reference coordinates of the quadrature points, (dim, n_elements, n_points)."""
        return self.asm.X

    def fields(self, load: float = 1.0, sl: slice = slice(None)) -> QuadratureFields:
        """Concentrations and axes at the quadrature points at load factor ``load``.

        Raises ``ValueError`` naming every concentration the model needs
        (:func:`required_fields`) that the problem's ``fields`` lack.
        """
        self.check_fields()
        lam = load if self.problem.ramp_growth else 1.0
        c = self._c_ini[sl] + lam * (self._c[sl] - self._c_ini[sl])
        if self._f is None:                        # not used by the model (required_fields)
            f, f_sat = None, None if self._f_sat is None else self._f_sat[sl]
        else:
            f = self._f_sat[sl] + lam * (self._f[sl] - self._f_sat[sl])
            f_sat = self._f_sat[sl]
        return QuadratureFields(rho0_c=c, rho0_c_ini=self._c_ini[sl], rho0_f=f,
                                rho0_f_sat=f_sat, axes=self._axes[sl])

    def _element_terms(self, u, load, tangent: bool):
        Pm = self.asm.Pm
        for sl in self.asm.chunks():
            F = self.asm.deformation_gradient(u, sl)
            J = np.linalg.det(F)
            if np.any(J <= 0.0):
                e = sl.start + int(np.argwhere(J <= 0.0)[0][0])
                raise ValueError(f"element {e} inverted (det F = {J.min():.3e} <= 0)")
            S, T = element_stress_and_tangent(F, self.asm.w[sl], self.problem.model,
                                              self.fields(load, sl),
                                              Pm=None if Pm is None else Pm[sl],
                                              tangent=tangent)
            yield sl, (T if tangent else S)

    # ---------------------------------------------------------------- residual, Jacobian
    def internal_force(self, u: np.ndarray, load: float = 1.0) -> np.ndarray:
        """int S : B dV (no Dirichlet rows, no body force), (n_dofs,) N."""
        return self.asm.assemble_vector(self._element_terms(u, load, tangent=False))

    def external_force(self, load: float = 1.0) -> np.ndarray:
        """lambda (int b0 . v dV + int T0 . v dA), (n_dofs,) N."""
        f = load * self._traction
        if self._b0 is not None:
            f = f + load * self.asm.load_vector(self._b0)
        return f

    def stiffness(self, u: np.ndarray, load: float = 1.0) -> sp.csr_matrix:
        """d(internal force)/du, consistent tangent without Dirichlet rows."""
        return self.asm.assemble_matrix(self._element_terms(u, load, tangent=True))

    @property
    def bc_scale(self) -> float:
        """k_D: mean |diagonal| of the stiffness at u = 0 (force per length)."""
        if self._bc_scale is None:
            K0 = self.stiffness(np.zeros(self.n_dofs), 0.0)
            self._bc_scale = float(np.mean(np.abs(K0.diagonal())))
        return self._bc_scale

    def residual(self, u: np.ndarray, load: float = 1.0) -> np.ndarray:
        """R(u; lambda), Dirichlet rows k_D (u_D - lambda g_D). Raises ValueError if inadmissible."""
        try:
            R = self.internal_force(u, load) - self.external_force(load)
        except (ValueError, FloatingPointError):
            self.last_failure = (np.array(u, copy=True), load)
            raise
        d = self.dirichlet_dofs
        R[d] = self.bc_scale * (u[d] - load * self.dirichlet_values)
        return R

    def jacobian(self, u: np.ndarray, load: float = 1.0) -> sp.csr_matrix:
        """dR/du (sparse CSR), Dirichlet rows k_D times the identity."""
        K = self.stiffness(u, load)
        d = self.dirichlet_dofs
        if d.size:
            mask = np.ones(self.n_dofs)
            mask[d] = 0.0
            K = sp.diags(mask) @ K
            K = K + sp.csr_matrix((np.full(d.size, self.bc_scale), (d, d)),
                                  shape=K.shape)
        return K.tocsr()

    # ---------------------------------------------------------------- checks, diagnostics
    def check_fields(self) -> None:
        """``ValueError`` naming the concentrations the model needs that were not given."""
        if self._missing:
            need = required_fields(self.problem.model)
            raise ValueError(f"fields: {', '.join(map(repr, self._missing))} missing: the "
                             f"model needs {need} (kg/m^3: a float, a callable of X or an "
                             f"(n_elements, n_points) array); got {sorted(self.problem.fields)}")

    def free_rigid_motions(self) -> list[str]:
        """The rigid motions the Dirichlet conditions leave free (empty: all removed;
        :func:`free_rigid_motions`). With a free rigid motion the tangent is singular."""
        return free_rigid_motions(self.doflocs, self.problem.geometry, self.dirichlet_dofs)

    def chain_stretch(self, u: np.ndarray, load: float = 1.0) -> dict | None:
        """The largest chain stretch r/L over the quadrature points, and where.

        r / L of the WLC network (``reference.collagen.collagen_chain_stretch_ratio``) on
        the F the weak form uses (F-bar for the F-bar formulation) and F^e = F F^g^-1 of
        the model's growth; 1 is locking. Returns {"ratio", "element", "point", "X"} or
        None if the model has no WLC network. Elements where the state is not admissible
        (J <= 0) are skipped.
        """
        from reference.collagen import WormLikeChainNetwork, collagen_chain_stretch_ratio

        model, Pm = self.problem.model, self.asm.Pm
        network = getattr(getattr(model, "collagen", None), "network", None)
        if not isinstance(network, WormLikeChainNetwork):
            return None
        best: dict | None = None
        for sl in self.asm.chunks():
            try:
                F = self.asm.deformation_gradient(u, sl)
                if Pm is not None:
                    F = fbar_of(F, np.einsum("epq,eq->ep", Pm[sl], np.linalg.det(F)))
                f = self.fields(load, sl)
                c = np.asarray(f.rho0_c, float)
                if getattr(model, "fluid_growth", False):
                    c = c * np.asarray(f.rho0_f, float) / np.asarray(f.rho0_f_sat, float)
                ratio = collagen_chain_stretch_ratio(network, F, rho0_c=c,
                                                     rho0_c_ini=f.rho0_c_ini, axes=f.axes)
            except (ValueError, FloatingPointError):
                continue
            e, q = np.unravel_index(int(np.argmax(ratio)), ratio.shape)
            if best is None or ratio[e, q] > best["ratio"]:
                best = {"ratio": float(ratio[e, q]), "element": sl.start + int(e),
                        "point": int(q), "X": self.asm.X[:, sl.start + e, q].tolist()}
        return best

    @staticmethod
    def _describe_chain_stretch(cs: dict | None) -> str:
        if cs is None:
            return ""
        near = " (near locking at r/L = 1)" if cs["ratio"] >= NEAR_LOCKING else ""
        X = ", ".join(f"{v:.6g}" for v in cs["X"])
        return (f"; largest chain stretch r/L = {cs['ratio']:.6g}{near} at element "
                f"{cs['element']}, quadrature point {cs['point']}, X = ({X}), in the last "
                f"Newton iterate")

    # ---------------------------------------------------------------- solve
    def locate_bad_element(self, u: np.ndarray, load: float) -> tuple[int | None, str]:
        """The first element where the state is inadmissible, and why (J <= 0, locked chain)."""
        model, Pm = self.problem.model, self.asm.Pm
        for sl in self.asm.chunks():
            F = self.asm.deformation_gradient(u, sl)
            J = np.linalg.det(F)
            if np.any(J <= 0.0):
                return sl.start + int(np.argwhere(J <= 0.0)[0][0]), "det F <= 0 (inverted)"
            lo, hi = sl.start, sl.stop
            def bad(a, b):
                s = slice(a, b)
                Fs = self.asm.deformation_gradient(u, s)
                if Pm is not None:
                    th = np.einsum("epq,eq->ep", Pm[s], np.linalg.det(Fs))
                    if np.any(th <= 0.0):
                        return "projected dilatation <= 0"
                    Fs = fbar_of(Fs, th)
                try:
                    model.first_piola(Fs, self.fields(load, s))
                except (ValueError, FloatingPointError) as exc:
                    return str(exc)
                return None
            why = bad(lo, hi)
            if why is None:
                continue
            while hi - lo > 1:                     # bisect to the first bad element
                mid = (lo + hi) // 2
                w = bad(lo, mid)
                if w is not None:
                    hi, why = mid, w
                else:
                    lo, why = mid, bad(mid, hi)
            return lo, why
        return None, "no inadmissible element (Newton did not converge)"

    def solve(self, *, n_steps: int = 1, max_cuts: int = 6, u0: np.ndarray | None = None,
              rtol: float = 1e-10, atol: float | None = None, max_iter: int = 30,
              callback=None, linear_solve=sparse_lu_solve,
              line_search: bool = True, eq_rtol: float | None = 1e-10) -> MechanicsSolution:
        """Load stepping from u0 (default 0) to load 1 with step cutting (module docstring).

        Newton's own test is relative to the first residual of a step, which the Dirichlet
        rows k_D (u_D - lambda g_D) dominate (k_D carries the fluid's kappa_f in the upper
        bound). With ``eq_rtol`` each converged step is then held to equilibrium in force
        units: ||R_free|| <= eq_rtol (||f_int|| + ||f_ext||) (f_int includes the
        reactions), or the residual's round-off floor if that is larger (see
        ``_equilibrate``); Newton continues from the step's solution until it holds, and
        ``MechanicsSolution.equilibrium`` records the (error, target) of every step.
        """
        self.check_fields()
        n_steps = check.count("n_steps", n_steps)
        max_cuts = check.count("max_cuts", max_cuts, minimum=0)
        max_iter = check.count("max_iter", max_iter)
        for name, v in (("rtol", rtol), ("atol", atol), ("eq_rtol", eq_rtol)):
            if v is not None and check.number(name, v) < 0:
                raise ValueError(f"{name!r} must be >= 0, got {v!r}")
        u = (np.zeros(self.n_dofs) if u0 is None
             else check.state_vector("u0", u0, self.n_dofs).copy())
        free = self.free_rigid_motions()
        if free:
            raise ValueError(f"the Dirichlet conditions leave rigid motions free: "
                             f"{'; '.join(free)} (the tangent is singular; constrain them)")
        if atol is None:
            L = float(np.max(np.ptp(self.problem.mesh.p, axis=1)))
            atol = 1e-12 * self.bc_scale * L
        load, dl, step, cuts, cuts_here = 0.0, 1.0 / n_steps, 0, 0, 0
        loads, results, equilibrium = [], [], []
        prev: tuple[float, np.ndarray] | None = None
        while load < 1.0 - 1e-14:
            target = min(1.0, load + dl)
            step += 1
            # predictor: secant extrapolation of the last two accepted states (proportional
            # loading makes it close to the new equilibrium); the Dirichlet rows of the
            # residual then carry the remaining boundary increment
            x0 = u.copy()
            if prev is not None and load > prev[0]:
                x0 = u + (target - load) / (load - prev[0]) * (u - prev[1])
                try:
                    self.residual(x0, target)
                except (ValueError, FloatingPointError):
                    x0 = u.copy()               # inadmissible predictor: start from u
            last = [x0]                         # the last accepted Newton iterate

            def track(it, x, r, last=last):
                last[0] = x
                if callback is not None:
                    callback(it, x, r)
            try:
                res = newton(lambda x, t=target: self.residual(x, t),
                             lambda x, t=target: self.jacobian(x, t), x0,
                             atol=atol, rtol=rtol, max_iter=max_iter, callback=track,
                             linear_solve=linear_solve, line_search=line_search)
            except (NewtonError, ValueError, FloatingPointError) as exc:
                cuts += 1
                cuts_here += 1
                if cuts_here > max_cuts:
                    state = self.last_failure or (u, target)
                    elem, why = self.locate_bad_element(*state)
                    cs = self.chain_stretch(last[0], target)
                    raise MechanicsSolveError(
                        f"mechanics load step {step} (load {load:.6g} -> {target:.6g}) failed "
                        f"after {max_cuts} cuts: {exc}; first bad element: {elem} ({why})"
                        f"{self._describe_chain_stretch(cs)}",
                        step=step, load=target, element=elem, reason=why,
                        history=getattr(exc, "history", []), chain_stretch=cs) from exc
                dl *= 0.5
                step -= 1
                self.last_failure = None
                continue
            if eq_rtol is not None:
                res, eq = self._equilibrate(res, target, eq_rtol, max_iter=max_iter,
                                            linear_solve=linear_solve, callback=callback)
                equilibrium.append(eq)
            prev = (load, u)
            u, load = res.x, target
            loads.append(load)
            results.append(res)
            self.last_failure = None
            if cuts_here == 0:                  # two successes in a row: regrow the step
                dl = min(2.0 * dl, 1.0 / n_steps)
            cuts_here = 0
        return MechanicsSolution(u, loads, results, cuts, equilibrium)

    def equilibrium_error(self, u: np.ndarray, load: float = 1.0) -> tuple[float, float]:
        """(||R_free||, ||f_int|| + ||f_ext||): the out-of-balance force on the free rows
        and the force scale of the solution (internal forces include the reactions), N."""
        f_int = self.internal_force(u, load)
        f_ext = self.external_force(load)
        r = f_int - f_ext
        r[self.dirichlet_dofs] = 0.0
        return float(np.linalg.norm(r)), float(np.linalg.norm(f_int) + np.linalg.norm(f_ext))

    def _equilibrate(self, res: NewtonResult, load: float, eq_rtol: float, *, max_iter: int,
                     linear_solve, callback) -> tuple[NewtonResult, tuple[float, float]]:
        """Continue Newton from ``res.x`` until equilibrium holds in force units.

        The target is max(eq_rtol (||f_int|| + ||f_ext||), floor). The floor is the
        residual's round-off: F = 1 + GRAD u carries rounding eps, i.e. a displacement
        perturbation eps h, so nodal forces carry about eps || |K| 1 || h (h the largest
        element extent; the fluid's kappa_f makes this the binding limit near
        incompressibility); 1e3 times that is allowed. If Newton cannot reach the target
        the step's solution is kept: the returned (error, target) pair records it.
        """
        from reference.fem.newton import residual_scale

        err, scale = self.equilibrium_error(res.x, load)
        J = self.jacobian(res.x, load)
        h = float(np.max(np.ptp(self.problem.mesh.p[:, self.problem.mesh.t], axis=1)))
        floor = 1e3 * np.finfo(float).eps * residual_scale(
            J, np.full(self.n_dofs, h), self.dirichlet_dofs)
        target = max(eq_rtol * scale, floor)
        if err <= target:
            return res, (err, target)
        free = np.ones(self.n_dofs, dtype=bool)
        free[self.dirichlet_dofs] = False      # Dirichlet rows are linear: already exact
        try:
            more = newton(lambda x: self.residual(x, load), lambda x: self.jacobian(x, load),
                          res.x, atol=target, rtol=0.0, max_iter=max_iter,
                          callback=callback, linear_solve=linear_solve, line_search=False,
                          norm=lambda r: float(np.linalg.norm(r[free])))
        except (NewtonError, ValueError, FloatingPointError):
            return res, (err, target)
        res = NewtonResult(more.x, more.converged, res.iterations + more.iterations,
                           res.residual_norms + more.residual_norms[1:],
                           res.step_lengths + more.step_lengths)
        return res, (self.equilibrium_error(res.x, load)[0], target)

    # ---------------------------------------------------------------- output
    def postprocess(self, u: np.ndarray, load: float = 1.0) -> dict[str, np.ndarray]:
        """At the quadrature points: J = det F, theta, and the stresses of
        ``model.partial_stresses`` evaluated on the F the weak form uses (Fbar for F-bar)."""
        out: dict[str, list] = {}
        for sl in self.asm.chunks():
            F = self.asm.deformation_gradient(u, sl)
            J = np.linalg.det(F)
            theta = J if self.asm.Pm is None else np.einsum("epq,eq->ep", self.asm.Pm[sl], J)
            Fs = F if self.asm.Pm is None else fbar_of(F, theta)
            d = self.problem.model.partial_stresses(Fs, self.fields(load, sl))
            d.update(J=J, theta=theta, F=F)
            for k, v in d.items():
                out.setdefault(k, []).append(v)
        return {k: np.concatenate(v, axis=0) for k, v in out.items()}

    def element_means(self, q: np.ndarray) -> np.ndarray:
        """Volume mean over each element of a quadrature-point field (e, q, ...)."""
        w = self.asm.w
        return np.einsum("eq,eq...->e...", w, q) / w.sum(axis=1).reshape(
            (-1,) + (1,) * (q.ndim - 2))

    def write_vtu(self, path: str, u: np.ndarray, load: float = 1.0) -> None:
        """Displacement (vertices), J, theta and stresses (element means) to VTU, atomically."""
        import meshio
        from skfem.io.meshio import to_meshio

        post = self.postprocess(u, load)
        U = u.reshape(-1, self.dim)[self.basis.nodal_dofs[0]]
        disp = np.zeros((U.shape[0], 3))
        disp[:, :self.dim] = U
        m = to_meshio(self.problem.mesh)
        m.point_data["displacement"] = disp
        for k in ("J", "theta"):
            m.cell_data[k] = [self.element_means(post[k])]
        for k in ("sigma", "sigma_c", "sigma_f", "P"):
            m.cell_data[k] = [self.element_means(post[k]).reshape(-1, 9)]
        with atomic_path(path, suffix=".vtu") as tmp:
            meshio.write(tmp, m, file_format="vtu")
