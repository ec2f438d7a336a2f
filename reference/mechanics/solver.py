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
:class:`MechanicsSolveError` names the step, the load and the first bad element. Output
files are written to a temporary name and renamed.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass, field
from typing import Any

import numpy as np
import scipy.sparse as sp

from reference.atomic import atomic_path
from reference.fem.linsolve import DEFAULT_LINEAR_SOLVER, get_linear_solver
from reference.mechanics.assembly import MechanicsAssembler
from reference.fem.newton import NewtonError, NewtonResult, newton
from reference.mechanics.fbar import FORMULATIONS, element_stress_and_tangent
from reference.mechanics.kinematics import fbar as fbar_of
from reference.mechanics.kinematics import unit_cell_axes
from reference.mechanics.tissue import QuadratureFields

FIELD_NAMES = ("rho0_c", "rho0_c_ini", "rho0_f", "rho0_f_sat")


class MechanicsSolveError(RuntimeError):
    """The load step could not be completed even after ``max_cuts`` halvings."""

    def __init__(self, message: str, *, step: int, load: float, element: int | None,
                 reason: str, history: list | None = None):
        super().__init__(message)
        self.step, self.load, self.element, self.reason = step, load, element, reason
        self.history = history or []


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
    """A mechanics problem on a mesh with given concentration fields (docs/api-mechanics.md)."""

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
    out = np.broadcast_to(out, shape).copy() if out.shape != shape else out
    if not np.all(np.isfinite(out)):
        raise ValueError(f"field {name!r} is not finite at every quadrature point")
    if np.any(out <= 0.0):
        e = int(np.argwhere(out <= 0.0)[0][0])
        raise ValueError(f"field {name!r} must be > 0 (element {e})")
    return out


class MechanicsSolver:
    """Residual, Jacobian, load stepping and output of a :class:`MechanicsProblem`."""

    def __init__(self, problem: MechanicsProblem):
        self.problem = p = problem
        self.asm = MechanicsAssembler(p.mesh, p.geometry, p.order, intorder=p.intorder,
                                      fbar=(p.formulation == "fbar"))
        self.basis, self.dim, self.n_dofs = self.asm.basis, self.asm.dim, self.asm.n_dofs
        self.doflocs = self.basis.doflocs
        X = self.asm.X
        f = dict(p.fields)
        target = {"rho0_c": f.get("rho0_c", 1.0), "rho0_f": f.get("rho0_f", 1.0)}
        self._c = _at_points(target["rho0_c"], X, "rho0_c")
        self._c_ini = _at_points(f.get("rho0_c_ini", self._c), X, "rho0_c_ini")
        self._f = _at_points(target["rho0_f"], X, "rho0_f")
        self._f_sat = _at_points(f.get("rho0_f_sat", self._f), X, "rho0_f_sat")
        if isinstance(p.axes, str):
            self._axes = unit_cell_axes(X, p.geometry, p.axes)
        else:
            self._axes = np.broadcast_to(np.asarray(p.axes, float), X.shape[1:] + (3, 3))
        self._b0 = None
        if p.body_force is not None:
            self._b0 = np.moveaxis(np.asarray(p.body_force(X), float), 0, -1)
        self._setup_dirichlet()
        self._traction = self._traction_vector()
        self._bc_scale = None
        self.last_failure: tuple[np.ndarray, float] | None = None

    # ---------------------------------------------------------------- data
    def _setup_dirichlet(self) -> None:
        dofs, vals = [], []
        for bc in self.problem.dirichlet:
            if not 0 <= bc.component < self.dim:
                raise ValueError(f"Dirichlet component must be in [0, {self.dim}), "
                                 f"got {bc.component}")
            sel = np.flatnonzero(np.asarray(bc.where(self.doflocs), dtype=bool))
            if sel.size == 0:
                raise ValueError(f"Dirichlet 'where' selects no dof (component {bc.component})")
            x = self.doflocs[:, sel]
            v = bc.value(x) if callable(bc.value) else np.full(sel.size, float(bc.value))
            dofs.append(self.dim * sel + bc.component)
            vals.append(np.broadcast_to(np.asarray(v, float), sel.shape))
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
        for tr in p.traction:
            facets = mesh.facets_satisfying(tr.where, boundaries_only=True)
            if len(facets) == 0:
                raise ValueError("Traction 'where' selects no boundary facet")
            fb = skfem.FacetBasis(mesh, skfem.ElementVector(self.basis.elem), facets=facets,
                                  intorder=self.asm.intorder)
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
        """Concentrations and axes at the quadrature points at load factor ``load``."""
        lam = load if self.problem.ramp_growth else 1.0
        c = self._c_ini[sl] + lam * (self._c[sl] - self._c_ini[sl])
        f = self._f_sat[sl] + lam * (self._f[sl] - self._f_sat[sl])
        return QuadratureFields(rho0_c=c, rho0_c_ini=self._c_ini[sl], rho0_f=f,
                                rho0_f_sat=self._f_sat[sl], axes=self._axes[sl])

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
        if n_steps < 1:
            raise ValueError(f"n_steps must be >= 1, got {n_steps}")
        u = np.zeros(self.n_dofs) if u0 is None else np.array(u0, dtype=float)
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
            try:
                res = newton(lambda x, t=target: self.residual(x, t),
                             lambda x, t=target: self.jacobian(x, t), x0,
                             atol=atol, rtol=rtol, max_iter=max_iter, callback=callback,
                             linear_solve=linear_solve, line_search=line_search)
            except (NewtonError, ValueError, FloatingPointError) as exc:
                cuts += 1
                cuts_here += 1
                if cuts_here > max_cuts:
                    state = self.last_failure or (u, target)
                    elem, why = self.locate_bad_element(*state)
                    raise MechanicsSolveError(
                        f"mechanics load step {step} (load {load:.6g} -> {target:.6g}) failed "
                        f"after {max_cuts} cuts: {exc}; first bad element: {elem} ({why})",
                        step=step, load=target, element=elem, reason=why,
                        history=getattr(exc, "history", [])) from exc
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
