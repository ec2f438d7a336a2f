"""Fluid mass balance, current and reference configuration, with the deformation given.

Equations (paper labels)
------------------------
``(massbalcurr)``, iota = f, on the current configuration Omega_t (the mesh):

    d rho^f/dt = pi^f - div m^f - rho^f div v,     m^f = k grad h(rho^f),  k = D^f F F^T

(the ideal-fluid reduction of ``(fluidflux)`` by the Piola identity, register R11; gravity
off and mu^f = e^f uniform in the saturated state, so only the stress-divergence term
drives the flux). ``h`` is the fluid's Cauchy stress scalar, sigma^f = h 1
(``reference.fluid.fluid_stress``), by default the energy reading
h = kappa^f (rho0_ini / rho^f - 1) (register R3): then m^f = k h'(rho) grad rho with
h' = -kappa^f rho0_ini / rho^2 < 0, a nonlinear down-gradient (Fickian-like) flux.

``(massbalance1)``, iota = f, on the reference configuration Omega_0 (the mesh):

    d rho0^f/dt = Pi^f - DIV M^f,   M^f = J F^-1 m^f = K GRAD h(rho0^f / J),
    K = J F^-1 k F^-T  (= J D^f 1 for an isotropic D^f).

Both are one generic scalar balance on the mesh, unknown u (rho^f or rho0^f),
concentration in the stress law rho = u s with s = 1 (current) or 1/J (reference):

    weak form, every test function w (zero on the Dirichlet boundary):
    int du/dt w a dx = G(u)[w] := int [ (K grad h(u s)) . grad w + (src(u) - u div v) w ] a dx
                                  - int_{Gamma_N} q_n w a ds

with ``a`` the measure weight (r on the axisymmetric meridian; for a current-
configuration ``"1d"`` column, the lateral area ratio J |F^-T e_1|, so that the 1D
problem is the exact reduction of a laterally deformed column; 1 otherwise) and
q_n = m . n the prescribed outward flux. Dirichlet rows: u = g (section ``curr-ref-mb``:
rho^f = bath value on a bath boundary, current configuration).

Time (``scheme``): "be" backward Euler (the paper), "bdf2" (constant dt, started by one
backward-Euler step, the shared start rule ``reference.fem.timeint.BDF2_START``), "cn"
Crank-Nicolson; "steady" solves G(u) = 0. The step weights are those of
``reference.fem.timeint`` (the one set every field uses)::

    M (a[0] u + a[1] u_n + a[2] u_{n-1}) / dt = theta G(u, t_{n+1}) + (1 - theta) G(u_n, t_n)

The residual and the consistent Jacobian (with h'' from :func:`fluid_stress_law`) are
exposed over the explicit state vector by :class:`FluidStep` for Newton
(``reference.fem.newton``), so a coupled solver can reuse them.

Time derivative: du/dt is the derivative of the nodal values, i.e. the material derivative
relative to the solid (fixed X) when the mesh nodes move with the solid (the coupled solver
passes the current mesh of each step); on a fixed mesh it is the material derivative only
for v = 0, and a given ``div_v`` then tests the term, not a moving solid.

Axes: in the axisymmetric geometry the mesh coordinates are (r, z) and F is given in the
orthonormal basis ordered (e_r, e_z, e_theta); the in-plane mobility is k[:2, :2]. In 1D
and 3D the in-plane block is k[:d, :d] of the Cartesian components.

Symbols -> names: rho^f -> ``rho``, rho0^f -> ``rho0``, D^f -> ``D_f`` (s), kappa^f ->
``kappa_f`` (Pa), rho0^f_ini -> ``rho0_f_ini`` (kg/m^3), pi^f / Pi^f -> ``source``
(kg/m^3/s per mesh volume), div v -> ``div_v`` (1/s).
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass, field

import numpy as np
import scipy.sparse as sp
import skfem
from skfem import BilinearForm, LinearForm

from reference import validation as check
from reference.fem import timeint
from reference.fem.axes import from_batch
from reference.fem.field import constrained_rows
from reference.fem.newton import NewtonError, NewtonResult, newton, residual_scale
from reference.fem.spaces import check_geometry, measure_weight
from reference.registry import Equation
from reference.tensor import det, inv, transpose
from reference.validation import ConcentrationError  # noqa: F401 (re-exported here)

SCHEMES = (*timeint.SCHEMES, "steady")

STRESS_EVALUATIONS = ("quadrature", "nodal")
"""Where the fluid stress h of the flux K grad h is evaluated: "quadrature" (default)
h'(rho_q) grad rho_q at the quadrature points; "nodal" K grad I_h h(u s), the interpolant of
the nodal stresses (the group / product finite element of the Kirchhoff variable h). The
law h is the same; across the cavitation switch h' jumps (kappa^f rho0_ini / rho^2 to 0),
so the "quadrature" residual jumps whenever a quadrature point's rho crosses rho0_ini
(wherever grad rho_q != 0), while the "nodal" residual is continuous and piecewise smooth
in u (the kink of h at each dof): see verification/fluid_studies.py, the cavitating
studies, for what the jump does to the steady discrete problem."""

REACTION_QUADRATURES = ("consistent", "lumped")
"""The u-dependent zeroth-order terms src(u) - u div v: "consistent" (default) at the
quadrature points; "lumped" at the dofs weighted by the mass matrix's row sums (nodal
quadrature: the trapezoidal rule for P1/Q1, Simpson's for P2/Q2); a given forcing stays
at the quadrature points either way. With stress="nodal" and reaction="lumped" the steady
residual is A Phi(u) + m (u div v - src(u)) - data, Phi = -h nondecreasing, A the
stiffness (symmetric positive definite on the free dofs): for an affine src with
div v - dsrc > 0 it has exactly one root (verification/fluid_studies.py, the cavitating
studies)."""

EQUATIONS = (
    Equation("massbalcurr", "fluid mass balance, current configuration, Galerkin FE + Newton",
             "fluid.current_configuration_problem", reading="R60"),
    Equation("massbalance1", "fluid mass balance, reference configuration (for comparison)",
             "fluid.reference_configuration_problem", reading="R60"),
    Equation("", "time schemes be | bdf2 | cn for the fluid balance", "fluid.FluidStep"),
    Equation("fluidflux", "driving force with -rho0 GRAD e^f kept (variant, h -> kappa ln J^ef)",
             "fluid.fluid_chemical_potential_law", reading="R61"),
)


# --------------------------------------------------------------------------- stress law
@dataclass(frozen=True)
class FluidStressLaw:
    """The fluid stress scalar h(rho) (Pa) and its first two derivatives in rho^f."""

    h: Callable[[np.ndarray], np.ndarray]
    dh: Callable[[np.ndarray], np.ndarray]
    d2h: Callable[[np.ndarray], np.ndarray]
    name: str = ""


def fluid_stress_law(*, rho0_f_ini: float, kappa_f: float, reading: str = "energy",
                     cavitation: bool = True) -> FluidStressLaw:
    """The fluid stress law of ``reference.fluid`` with its second derivative.

    h and h' are ``reference.fluid.fluid_stress`` / ``fluid_stress_derivative``
    (``(Pf)``, register R3). h'' (needed by the consistent Jacobian only) is written here:
    energy reading h = kappa (a - 1), a = rho0_ini / rho: h'' = 2 kappa rho0_ini / rho^3;
    printed h = 1/2 kappa (a - 1)^2: h'' = kappa (rho0_ini/rho^2)^2 + 2 kappa (a - 1)
    rho0_ini / rho^3; zero where the law is flat (the cavitated branch, h' = 0). A test
    checks h'' against central differences of h'.
    """
    from reference import fluid

    if reading not in ("energy", "printed"):
        raise ValueError(f"reading must be 'energy' or 'printed', got {reading!r}")
    check.number("rho0_f_ini", rho0_f_ini, positive=True)   # at construction, not at the
    check.number("kappa_f", kappa_f, positive=True)         # first evaluation
    kw = {"rho0_f_ini": rho0_f_ini, "kappa_f": kappa_f, "reading": reading, "cavitation": cavitation}

    def h(rho):
        return fluid.fluid_stress(rho, **kw)

    def dh(rho):
        return fluid.fluid_stress_derivative(rho, **kw)

    def d2h(rho):
        rho = np.asarray(rho, dtype=float)
        a = rho0_f_ini / rho
        if reading == "energy":
            val = 2.0 * kappa_f * rho0_f_ini / rho**3
        else:
            val = kappa_f * (rho0_f_ini / rho**2) ** 2 + 2.0 * kappa_f * (a - 1.0) * rho0_f_ini / rho**3
        return np.where(dh(rho) == 0.0, 0.0, val)

    return FluidStressLaw(h, dh, d2h, f"{reading}{'+cavitation' if cavitation else ''}")


def fluid_chemical_potential_law(*, rho0_f_ini: float, kappa_f: float,
                                 cavitation: bool = True) -> FluidStressLaw:
    """The driving force of ``(fluidflux)`` with its -rho0^f GRAD mu^f term kept (R61).

    With mu^f = e^f (saturated, ``(fickeanmobility)``) and e^f the stored energy per unit
    mass, e^f = J^gf W^f(J^ef) / rho0^f = W^f(J^ef) / rho0_ini (R30's Psi^f = J^gf W^f),
    F^T DIV[P^f] - rho0^f GRAD e^f = J kappa GRAD J^ef - rho0^f kappa (J^ef - 1) GRAD J^ef
    / rho0_ini = J kappa GRAD ln J^ef, i.e. the stress-divergence form with h replaced by
    h_mu = kappa ln(rho0_ini / rho) (0 on the cavitated branch, where W^f = 0):
    h_mu' = -kappa / rho = h' / J^ef, a flux larger by 1/J^ef = rho / rho0_ini.
    """
    if not (np.isfinite(kappa_f) and kappa_f > 0):
        raise ValueError(f"kappa_f must be > 0, got {kappa_f!r}")
    if not (np.isfinite(rho0_f_ini) and rho0_f_ini > 0):
        raise ValueError(f"rho0_f_ini must be > 0, got {rho0_f_ini!r}")

    def _rho(rho):
        rho = np.asarray(rho, dtype=float)
        if np.any(~np.isfinite(rho)) or np.any(rho <= 0):
            raise ValueError("'rho_f' must be finite and > 0")
        return rho

    def active(rho):
        return (rho >= rho0_f_ini) if cavitation else np.ones(rho.shape, dtype=bool)

    def h(rho):
        rho = _rho(rho)
        return np.where(active(rho), kappa_f * np.log(rho0_f_ini / rho), 0.0)

    def dh(rho):
        rho = _rho(rho)
        return np.where(active(rho), -kappa_f / rho, 0.0)

    def d2h(rho):
        rho = _rho(rho)
        return np.where(active(rho), kappa_f / rho**2, 0.0)

    return FluidStressLaw(h, dh, d2h, f"chemical-potential{'+cavitation' if cavitation else ''}")


# --------------------------------------------------------------------------- the problem
Source = Callable[[np.ndarray, np.ndarray, float], tuple[np.ndarray, np.ndarray]]
"""``source(u_q, x_q, t) -> (value, d value / d u)`` at quadrature points (e, q),
per unit mesh volume."""


@BilinearForm
def _RATE_JACOBIAN(du, v, w):
    """d(rate)/du at the quadrature points: the flux K (h'' grad rho drho + h' d grad rho)
    with rho = u s, and the zeroth-order terms (dsrc - div v) du (``MassBalance``)."""
    drho = du * w["s"]
    dgrad = du.grad * w["s"] + du * w["gs"]
    dflux = np.einsum("ij...,j...->i...", w["K"], w["d2h"] * w["gr"] * drho
                      + w["dh"] * dgrad)
    return (np.einsum("i...,i...->...", dflux, v.grad)
            + (w["dsrc"] - w["dv"]) * du * v) * w["a"]


@dataclass
class MassBalance:
    """One scalar fluid mass balance on a mesh (see the module docstring).

    Build it with :func:`current_configuration_problem` or
    :func:`reference_configuration_problem`; the fields are quadrature-point data in
    scikit-fem's layout (tensor axes first).
    """

    basis: skfem.CellBasis
    geometry: str
    law: FluidStressLaw
    K: np.ndarray                      # (d, d, e, q) mobility in mesh coordinates
    s: np.ndarray                      # (e, q) rho = u * s
    grad_s: np.ndarray                 # (d, e, q)
    weight: np.ndarray                 # (e, q) measure weight a
    configuration: str                 # "current" or "reference"
    div_v: Callable[[np.ndarray, float], np.ndarray] | None = None
    source: Source | None = None
    forcing: Callable[[np.ndarray, float], np.ndarray] | None = None
    dirichlet_dofs: np.ndarray = field(default_factory=lambda: np.zeros(0, dtype=int))
    dirichlet_value: Callable[[np.ndarray, float], np.ndarray] | None = None
    neumann: list = field(default_factory=list)   # [(FacetBasis, weight (e,q), q_n(x, n, t))]
    lumped: bool = False
    stress: str = "quadrature"         # "quadrature" | "nodal" (see STRESS_EVALUATIONS)
    reaction: str = "consistent"       # "consistent" | "lumped" (see REACTION_QUADRATURES)
    s_nodal: np.ndarray | None = None  # (N,) s at the dofs, for stress="nodal" (None: 1)
    _mass: object = None
    _x: object = None
    _stiffness: object = None
    _load: object = None

    def __post_init__(self) -> None:
        self.dirichlet_dofs = check.dof_indices("dirichlet_dofs", self.dirichlet_dofs,
                                                self.basis.N)
        if self.dirichlet_dofs.size and self.dirichlet_value is None:
            raise ValueError("dirichlet_value must be given with dirichlet_dofs")
        if self.stress not in STRESS_EVALUATIONS:
            raise ValueError(f"stress must be one of {STRESS_EVALUATIONS}, got {self.stress!r}")
        if self.reaction not in REACTION_QUADRATURES:
            raise ValueError(f"reaction must be one of {REACTION_QUADRATURES}, got "
                             f"{self.reaction!r}")
        if self.s_nodal is not None:
            self.s_nodal = check.state_vector("s_nodal", self.s_nodal, self.basis.N)

    def _state(self, name: str, u) -> None:
        """``u`` must be one value per dof (a bare scikit-fem error otherwise)."""
        if np.shape(u) != (self.basis.N,):
            raise ValueError(f"{name!r} must have shape ({self.basis.N},) (one value per "
                             f"dof), got shape {np.shape(u)}")

    # --- data at quadrature points -------------------------------------------------
    @property
    def x(self) -> np.ndarray:
        """Quadrature points, (dim, e, q)."""
        if self._x is None:
            self._x = _points(self.basis)
        return self._x

    def mass_matrix(self):
        """M_ij = int phi_j phi_i a dx (consistent), or its row sums on the diagonal
        (``lumped``: for P1 this restores the discrete maximum principle at small dt,
        which the consistent mass violates; see tests/transport/test_fluid_stability.py)."""
        if self._mass is None:
            @BilinearForm
            def mass(u, v, w):
                return u * v * w["a"]
            M = mass.assemble(self.basis, a=self.weight).tocsr()
            if self.lumped:
                M = sp.diags(np.asarray(M.sum(axis=1)).ravel()).tocsr()
            self._mass = M
        return self._mass

    def _fields(self, u: np.ndarray, t: float):
        self._state("u", u)
        uq = self.basis.interpolate(u)
        rho = np.asarray(uq) * self.s
        if not np.all(np.isfinite(rho)) or np.any(rho <= 0.0):
            raise ValueError("fluid concentration must be finite and > 0 at every quadrature point")
        grad_rho = uq.grad * self.s + np.asarray(uq) * self.grad_s
        if self.reaction == "lumped":
            # the u-dependent zeroth-order terms go to the nodes (:meth:`_nodal_terms`);
            # the given forcing stays at the quadrature points
            zero = np.zeros_like(rho)
            f = zero if self.forcing is None else self.forcing(self.x, t)
            return uq, rho, grad_rho, zero, f, zero
        dv = np.zeros_like(rho) if self.div_v is None else self.div_v(self.x, t)
        if self.source is None:
            src, dsrc = np.zeros_like(rho), np.zeros_like(rho)
        else:
            src, dsrc = self.source(np.asarray(uq), self.x, t)
        if self.forcing is not None:
            src = src + self.forcing(self.x, t)
        return uq, rho, grad_rho, dv, src, dsrc

    # --- stress="nodal" / reaction="lumped" (the cavitating studies) ----------------
    def _nodal_rho(self, u: np.ndarray) -> np.ndarray:
        rho = u if self.s_nodal is None else u * self.s_nodal
        if not np.all(np.isfinite(rho)) or np.any(rho <= 0.0):
            raise ValueError("fluid concentration must be finite and > 0 at every dof")
        return rho

    def stiffness(self):
        """A_ij = int (K grad phi_j) . grad phi_i a dx, so that the ``stress="nodal"`` flux
        term of G is A h(u s) (nodal values)."""
        if self._stiffness is None:
            @BilinearForm
            def stiff(du, v, w):
                return np.einsum("i...,i...->...",
                                 np.einsum("ij...,j...->i...", w["K"], du.grad), v.grad) * w["a"]
            self._stiffness = stiff.assemble(self.basis, K=self.K, a=self.weight).tocsr()
        return self._stiffness

    def _nodal_terms(self, u: np.ndarray, t: float):
        """``reaction="lumped"``: (m_i (src(u_i, x_i) - u_i div v(x_i)), its u-derivative),
        m_i = int phi_i a dx the row sums of the mass matrix (nodal quadrature)."""
        xn = self.basis.doflocs
        m = np.asarray(self.mass_matrix().sum(axis=1)).ravel()
        dv = np.zeros(u.shape) if self.div_v is None else np.broadcast_to(
            np.asarray(self.div_v(xn, t), dtype=float), u.shape)
        if self.source is None:
            src, dsrc = np.zeros(u.shape), np.zeros(u.shape)
        else:
            src, dsrc = self.source(u, xn, t)
        return m * (src - u * dv), m * (dsrc - dv)

    def flux(self, u: np.ndarray, t: float = 0.0) -> np.ndarray:
        """The flux K grad h(u s) at quadrature points, (d, e, q) (m^f or M^f);
        ``stress="nodal"``: K grad I_h h(u s), I_h the interpolant of the nodal values."""
        _, rho, grad_rho, *_ = self._fields(u, t)
        if self.stress == "nodal":
            gh = self.basis.interpolate(self.law.h(self._nodal_rho(u))).grad
            return np.einsum("ij...,j...->i...", self.K, gh)
        return np.einsum("ij...,j...->i...", self.K, self.law.dh(rho) * grad_rho)

    def _data_load(self, t: float) -> np.ndarray:
        """The u-independent part of G with stress="nodal" and reaction="lumped": the
        forcing's load int f phi_i a dx and the Neumann data, at time t (kept for the last
        (t, forcing) pair)."""
        key = (t, id(self.forcing))
        if self._load is None or self._load[0] != key:
            G = np.zeros(self.basis.N)
            if self.forcing is not None:
                @LinearForm
                def load(v, w):
                    return w["f"] * v * w["a"]
                G = G + load.assemble(self.basis, f=self.forcing(self.x, t), a=self.weight)
            for fb, a_f, q_n in self.neumann:
                @LinearForm
                def qn(v, w):
                    return -w["q"] * v * w["a"]
                G = G + qn.assemble(fb, q=q_n(_points(fb), fb.normals, t), a=a_f)
            self._load = (key, G)
        return self._load[1]

    def rate(self, u: np.ndarray, t: float) -> np.ndarray:
        """G(u)[w_i], the right-hand side of M du/dt = G(u) (before Dirichlet rows)."""
        if self.stress == "nodal" and self.reaction == "lumped":
            self._state("u", u)
            return (self.stiffness() @ self.law.h(self._nodal_rho(u))
                    + self._nodal_terms(u, t)[0] + self._data_load(t))
        uq, rho, grad_rho, dv, src, _ = self._fields(u, t)
        if self.stress == "nodal":
            flux = np.zeros_like(grad_rho)      # A h(u s) added below
        else:
            flux = np.einsum("ij...,j...->i...", self.K, self.law.dh(rho) * grad_rho)

        @LinearForm
        def g(v, w):
            return (np.einsum("i...,i...->...", w["m"], v.grad)
                    + (w["src"] - w["u"] * w["dv"]) * v) * w["a"]

        G = g.assemble(self.basis, m=flux, src=src, u=np.asarray(uq), dv=dv, a=self.weight)
        for fb, a_f, q_n in self.neumann:
            @LinearForm
            def qn(v, w):
                return -w["q"] * v * w["a"]
            G = G + qn.assemble(fb, q=q_n(_points(fb), fb.normals, t),
                                      a=a_f)
        if self.stress == "nodal":
            G = G + self.stiffness() @ self.law.h(self._nodal_rho(u))
        if self.reaction == "lumped":
            G = G + self._nodal_terms(u, t)[0]
        return G

    def rate_jacobian(self, u: np.ndarray, t: float):
        """dG/du (the Neumann data do not depend on u). ``stress="nodal"``: A diag(h'(u_j
        s_j) s_j), h' the one-sided (compressive-branch) slope at the switch, an element
        of the B-subdifferential of the piecewise-smooth residual (semismooth Newton)."""
        if self.stress == "nodal" and self.reaction == "lumped":
            self._state("u", u)
            s_n = np.ones(u.shape) if self.s_nodal is None else self.s_nodal
            return (self.stiffness() @ sp.diags(self.law.dh(self._nodal_rho(u)) * s_n)
                    + sp.diags(self._nodal_terms(u, t)[1])).tocsr()
        _, rho, grad_rho, dv, _, dsrc = self._fields(u, t)
        if self.stress == "nodal" or self.reaction == "lumped":
            return self._jacobian_nodal(u, t, dv, dsrc, rho, grad_rho)
        dh, d2h = self.law.dh(rho), self.law.d2h(rho)

        return _RATE_JACOBIAN.assemble(self.basis, s=self.s, gs=self.grad_s, K=self.K,
                                       d2h=d2h, gr=grad_rho, dh=dh, dsrc=dsrc, dv=dv,
                                       a=self.weight).tocsr()

    def _jacobian_nodal(self, u, t, dv, dsrc, rho, grad_rho):
        """:meth:`rate_jacobian` with ``stress="nodal"`` and/or ``reaction="lumped"``."""
        if self.stress == "nodal":
            s_n = np.ones(u.shape) if self.s_nodal is None else self.s_nodal
            Jm = self.stiffness() @ sp.diags(self.law.dh(self._nodal_rho(u)) * s_n)
            # no quadrature-point flux term: the law is evaluated at the dofs only
            K, dh, d2h = np.zeros_like(self.K), np.zeros_like(rho), np.zeros_like(rho)
        else:
            Jm, K = None, self.K
            dh, d2h = self.law.dh(rho), self.law.d2h(rho)

        Jq = _RATE_JACOBIAN.assemble(self.basis, s=self.s, gs=self.grad_s, K=K, d2h=d2h,
                                     gr=grad_rho, dh=dh, dsrc=dsrc, dv=dv,
                                     a=self.weight).tocsr()
        if Jm is not None:
            Jq = Jq + Jm
        if self.reaction == "lumped":
            Jq = Jq + sp.diags(self._nodal_terms(u, t)[1])
        return Jq.tocsr()

    def dirichlet(self, t: float) -> np.ndarray:
        if self.dirichlet_value is None or self.dirichlet_dofs.size == 0:
            return np.zeros(0)
        xd = self.basis.doflocs[:, self.dirichlet_dofs]
        g = np.asarray(self.dirichlet_value(xd, t), dtype=float)
        n = self.dirichlet_dofs.size
        if g.shape not in ((), (n,), (1,)):
            raise ValueError(f"dirichlet_value(x, t) must return a scalar or shape ({n},) "
                             f"(one value per dirichlet dof), got shape {g.shape}")
        return np.broadcast_to(g, (n,)).copy()

    def total_mass(self, u: np.ndarray) -> float:
        """int u a dx (the fluid mass, up to the dropped 2 pi of the axisymmetric measure)."""
        return float(np.sum(self.mass_matrix() @ u))

    def step(self, u_old: np.ndarray, *, dt: float, t_new: float, scheme: str = "be",
             u_older: np.ndarray | None = None, step: int | None = None) -> FluidStep:
        """The nonlinear system of one time step (or the steady problem).

        ``step`` (1-based step number, optional): take the weights
        ``timeint.weights(scheme, step)``, so "bdf2" step 1 is the shared start (backward
        Euler) and needs no ``u_older``. None: the scheme's own formula
        (``timeint.formula``), so "bdf2" needs ``u_older``.
        """
        if scheme not in SCHEMES:
            raise ValueError(f"scheme must be one of {SCHEMES}, got {scheme!r}")
        if scheme != "steady" and not (np.isfinite(dt) and dt > 0):
            raise ValueError(f"dt must be finite and > 0, got {dt!r}")
        self._state("u_old", u_old)
        if u_older is not None:
            self._state("u_older", u_older)
        if scheme == "steady":
            w = None
        else:
            w = timeint.formula(scheme) if step is None else timeint.weights(scheme, step)
            if w.uses_history and u_older is None:
                raise ValueError(f"scheme {scheme!r} needs u_older (its first step is one "
                                 f"{timeint.BDF2_START!r} step: pass step=1)")
        G_old = self.rate(u_old, t_new - dt) if w is not None and w.uses_old_rate else None
        return FluidStep(self, np.asarray(u_old, float), dt, t_new,
                         "steady" if w is None else w.scheme,
                         None if u_older is None else np.asarray(u_older, float), G_old)


@dataclass
class FluidStep:
    """Residual and Jacobian of one step over the explicit state ``u`` (new time level).

    With the weights (a, theta) = ``timeint.formula(scheme)`` (``(massbalcurr)`` /
    ``(massbalance1)`` discretised in time):

    M (a[0] u + a[1] u_n + a[2] u_{n-1}) / dt - theta G(u, t_{n+1}) - (1 - theta) G(u_n, t_n)

    be:    M (u - u_n) / dt - G(u, t_{n+1})
    bdf2:  M (3/2 u - 2 u_n + 1/2 u_{n-1}) / dt - G(u, t_{n+1})
    cn:    M (u - u_n) / dt - (G(u, t_{n+1}) + G(u_n, t_n)) / 2
    steady: -G(u)
    Dirichlet rows: u_i - g_i(t_{n+1}).
    """

    problem: MassBalance
    u_old: np.ndarray
    dt: float
    t: float
    scheme: str
    u_older: np.ndarray | None = None
    G_old: np.ndarray | None = None

    @property
    def weights(self) -> timeint.StepWeights | None:
        """The step weights of ``scheme`` (None for "steady")."""
        return None if self.scheme == "steady" else timeint.formula(self.scheme)

    def residual(self, u: np.ndarray) -> np.ndarray:
        P, M = self.problem, self.problem.mass_matrix()
        G = P.rate(u, self.t)
        w = self.weights
        if w is None:
            R = -G
        else:
            if w.uses_old_rate:
                if self.G_old is None:
                    raise ValueError(f"scheme {w.scheme!r} needs G_old (the rate at t_n)")
                G = w.theta * G + (1.0 - w.theta) * self.G_old
            R = M @ w.difference(u, self.u_old, self.u_older) / self.dt - G
        d = P.dirichlet_dofs
        if d.size:
            R[d] = u[d] - P.dirichlet(self.t)
        return R

    def jacobian(self, u: np.ndarray):
        P, M = self.problem, self.problem.mass_matrix()
        dG = P.rate_jacobian(u, self.t)
        w = self.weights
        Jm = -dG if w is None else (w.a[0] / self.dt) * M - w.theta * dG
        d = P.dirichlet_dofs
        return constrained_rows(Jm, d) if d.size else Jm

    def scale(self, u: np.ndarray) -> float:
        """A magnitude of the residual's terms, || |J| |u| || over the free rows (the
        Dirichlet rows u_i - g_i would dominate it), for absolute tolerances."""
        return residual_scale(self.jacobian(u), u, self.problem.dirichlet_dofs)

    def solve(self, u_guess: np.ndarray | None = None, *, rtol: float = 1e-12,
              max_iter: int = 30) -> NewtonResult:
        """Newton with the consistent Jacobian from ``u_guess`` (default: u_old with the
        new Dirichlet values)."""
        if u_guess is not None:
            self.problem._state("u_guess", u_guess)
        u0 = np.array(self.u_old if u_guess is None else u_guess, dtype=float)
        d = self.problem.dirichlet_dofs
        if d.size:
            u0[d] = self.problem.dirichlet(self.t)
        atol = rtol * self.scale(u0)
        return newton(self.residual, self.jacobian, u0, atol=atol, rtol=0.0,
                      max_iter=max_iter, line_search=True)


@dataclass
class FluidRun:
    """A time march: times, states (one per time, the initial included), Newton records."""

    times: np.ndarray
    states: list
    newton: list


def check_concentration(u: np.ndarray, basis, *, step: int, t: float, name: str = "rho^f",
                        rtol: float = 0.0):
    """Raise :class:`ConcentrationError` naming step, time, dof and place if ``u`` has a
    non-finite entry or one below -rtol max|u| (``rtol`` the relative round-off tolerance;
    0: every negative value). The shared check ``reference.validation.nonnegative_concentration``.
    """
    locs = basis.doflocs
    check.nonnegative_concentration(
        name, u, rtol=rtol, context=f"step {step} (t = {t:.6g} s)",
        location=lambda i: f"dof {i}, x = {tuple(float(c) for c in locs[:, i])}")


def march(problem: MassBalance, u0: np.ndarray, times, *, scheme: str = "be",
          rtol: float = 1e-12) -> FluidRun:
    """Integrate from ``u0`` at times[0] through ``times`` (``(massbalcurr)`` /
    ``(massbalance1)``).

    Step n uses ``timeint.weights(scheme, n)``: "bdf2" starts with the shared rule
    ``timeint.BDF2_START``, one backward-Euler step (its local error O(dt^2) enters once, so
    the global order stays 2), and needs a constant time step after it (ValueError).
    Every converged state is checked (:func:`check_concentration`)."""
    times = timeint.check_times(times)
    if scheme == "steady":
        raise ValueError("march needs a time scheme; use steady_state for 'steady'")
    timeint.formula(scheme)                      # ValueError naming the scheme
    states = [check.state_vector("u0", u0, problem.basis.N, finite=False).copy()]
    records = []
    check_concentration(states[0], problem.basis, step=0, t=times[0])
    for n in range(1, times.size):
        dt = times[n] - times[n - 1]
        w = timeint.weights(scheme, n, dt=dt,
                            dt_prev=times[n - 1] - times[n - 2] if n >= 2 else None)
        st = problem.step(states[-1], dt=dt, t_new=times[n], scheme=w.scheme,
                          u_older=states[-2] if w.uses_history else None)
        try:
            res = st.solve(states[-1], rtol=rtol)
        except NewtonError as exc:
            raise NewtonError(f"fluid step {n} (t = {times[n]:.6g} s, dt = {dt:.3g} s): {exc}",
                              exc.history) from exc
        check_concentration(res.x, problem.basis, step=n, t=times[n])
        states.append(res.x)
        records.append(res)
    return FluidRun(times, states, records)


def steady_state(problem: MassBalance, u_guess: np.ndarray, *, t: float = 0.0,
                 rtol: float = 1e-12) -> NewtonResult:
    """Solve G(u) = 0 (with the Dirichlet rows) by Newton from ``u_guess``."""
    problem._state("u_guess", u_guess)
    st = problem.step(np.asarray(u_guess, float), dt=np.inf, t_new=t, scheme="steady")
    res = st.solve(u_guess, rtol=rtol)
    check_concentration(res.x, problem.basis, step=0, t=t)
    return res


# --------------------------------------------------------------------------- builders
def _points(basis) -> np.ndarray:
    """Quadrature points of a cell or facet basis, (dim, e, q)."""
    return np.asarray(basis.global_coordinates())


def _in_plane(T: np.ndarray, d: int) -> np.ndarray:
    """The in-plane (d x d) block of (..., 3, 3) tensors, as scikit-fem layout (d, d, e, q)."""
    return from_batch(T[..., :d, :d], 2)


def _boundary_data(basis, geometry, neumann):
    out = []
    mesh = basis.mesh
    on_boundary = np.zeros(mesh.facets.shape[1], dtype=bool)
    on_boundary[mesh.boundary_facets()] = True
    for k, (facets, q_n) in enumerate(neumann or []):
        facets = check.dof_indices(f"neumann[{k}] facets", facets, mesh.facets.shape[1],
                                   what="facet")
        if not np.all(on_boundary[facets]):
            bad = int(facets[~on_boundary[facets]][0])
            raise ValueError(f"neumann[{k}]: facet {bad} is not a boundary facet")
        fb = skfem.FacetBasis(basis.mesh, basis.elem, facets=facets,
                              intorder=basis.intorder if hasattr(basis, "intorder") else 6)
        out.append((fb, measure_weight(_points(fb), geometry) *
                    np.ones(_points(fb).shape[1:]), q_n))
    return out


def _quadrature_F(basis, F: Callable) -> np.ndarray:
    x = _points(basis)
    Fq = np.asarray(F(x), dtype=float)
    if Fq.shape != x.shape[1:] + (3, 3):
        raise ValueError(f"F(x) must return shape {x.shape[1:] + (3, 3)}, got {Fq.shape}")
    J = det(Fq)
    if np.any(~np.isfinite(J)) or np.any(J <= 0):
        raise ValueError("F must have det F > 0 at every quadrature point")
    return Fq


def current_configuration_problem(basis, geometry: str, *, F: Callable, D_f: float,
                                  law: FluidStressLaw, div_v=None, source: Source | None = None,
                                  forcing=None, dirichlet_dofs=None, dirichlet_value=None,
                                  neumann=None, mobility: Callable | None = None,
                                  lumped: bool = False, stress: str = "quadrature",
                                  reaction: str = "consistent") -> MassBalance:
    """``(massbalcurr)`` for the fluid on the current-configuration mesh ``basis``.

    Parameters
    ----------
    basis : scikit-fem CellBasis on Omega_t (``reference.fem.spaces.scalar_basis``).
    geometry : "1d" | "axisymmetric" | "3d".
    F : callable x (dim, e, q) -> (e, q, 3, 3)
        Deformation gradient at the current points (axisymmetric: basis (e_r, e_z, e_theta)).
    D_f : float, s. Fluid mobility (isotropic).
    law : :class:`FluidStressLaw` (``fluid_stress_law(...)``).
    div_v : callable (x, t) -> (e, q), 1/s, optional. Divergence of the solid velocity.
    source : :data:`Source`, optional. pi^f(rho) per current volume.
    forcing : callable (x, t) -> (e, q), optional. An extra given source (manufactured).
    dirichlet_dofs, dirichlet_value : bath boundary dofs (integers in [0, basis.N), checked:
        ValueError naming a bad one) and g(x (dim, n), t) -> (n,) or a scalar.
    neumann : list of (facet indices, q_n(x, n, t)), prescribed outward flux m.n, kg/m^2/s.
    mobility : callable (D_f=, F=) -> (..., 3, 3), optional. Default
        ``reference.fluxes.spatial_fluid_mobility`` (D^f F F^T); tests pass a wrong one.
    lumped : bool. Row-sum lumped mass matrix (default consistent).
    stress : "quadrature" (default) | "nodal", :data:`STRESS_EVALUATIONS`.
    reaction : "consistent" (default) | "lumped", :data:`REACTION_QUADRATURES`.
    """
    check_geometry(geometry)
    if mobility is None:
        from reference.fluxes import spatial_fluid_mobility as mobility
    d = basis.mesh.p.shape[0]
    Fq = _quadrature_F(basis, F)
    K = _in_plane(mobility(D_f=D_f, F=Fq), d)
    x = _points(basis)
    a = measure_weight(x, geometry) * np.ones(x.shape[1:])
    if geometry == "1d":
        # lateral area ratio da/dA = J |F^-T e1| (Nanson) of the deformed column
        Finv_T = transpose(inv(Fq))
        a = a * det(Fq) * np.linalg.norm(Finv_T[..., :, 0], axis=-1)
    nb = _boundary_data(basis, geometry, neumann)
    if geometry == "1d":
        nb = [(fb, w * _lateral_area(fb, F), q) for fb, w, q in nb]
    return MassBalance(basis, geometry, law, K, np.ones(x.shape[1:]), np.zeros(x.shape),
                       a, "current", div_v, source, forcing,
                       [] if dirichlet_dofs is None else dirichlet_dofs, dirichlet_value, nb,
                       lumped, stress, reaction)


def _lateral_area(fb, F):
    Fq = _quadrature_F(fb, F)
    return det(Fq) * np.linalg.norm(transpose(inv(Fq))[..., :, 0], axis=-1)


def reference_configuration_problem(basis, geometry: str, *, F: Callable, D_f: float,
                                    law: FluidStressLaw, source: Source | None = None,
                                    forcing=None, dirichlet_dofs=None, dirichlet_value=None,
                                    neumann=None, mobility: Callable | None = None,
                                    lumped: bool = False, stress: str = "quadrature",
                                    reaction: str = "consistent") -> MassBalance:
    """``(massbalance1)`` for the fluid on the reference mesh ``basis``, unknown rho0^f.

    M^f = J F^-1 k F^-T GRAD h(rho0^f / J), k = ``mobility(D_f=, F=)``; 1/J is represented
    by its nodal interpolant in the same space (its gradient then converges at the order
    of the space, so the discretisation order is kept; ``stress="nodal"`` uses its nodal
    values, h(rho0_j / J_j)). ``F`` is a callable of X;
    ``source`` is Pi^f(rho0^f) per reference volume; ``neumann`` q_N = M.N. Other
    arguments as in :func:`current_configuration_problem`.
    """
    check_geometry(geometry)
    if mobility is None:
        from reference.fluxes import spatial_fluid_mobility as mobility
    d = basis.mesh.p.shape[0]
    Fq = _quadrature_F(basis, F)
    J = det(Fq)
    Finv = inv(Fq)
    Kfull = J[..., None, None] * (Finv @ mobility(D_f=D_f, F=Fq) @ transpose(Finv))
    K = _in_plane(Kfull, d)
    # 1/J as a finite-element field: nodal interpolant
    X = basis.doflocs
    Fn = np.asarray(F(X[:, :, None]), dtype=float)[:, 0]
    sJ = basis.interpolate(1.0 / det(Fn))
    x = _points(basis)
    a = measure_weight(x, geometry) * np.ones(x.shape[1:])
    return MassBalance(basis, geometry, law, K, np.asarray(sJ), sJ.grad, a, "reference", None,
                       source, forcing, [] if dirichlet_dofs is None else dirichlet_dofs,
                       dirichlet_value, _boundary_data(basis, geometry, neumann), lumped,
                       stress, reaction, 1.0 / det(Fn))


def first_order_sink(*, J: Callable | None, rho0_f_ini: float, k_f: float,
                     configuration: str = "current") -> Source:
    """The swelling example's fluid sink as a :data:`Source`.

    Pi^f = -k^f (rho0^f - rho0^f_ini) (``reference.sources.first_order_fluid_sink``);
    current configuration: pi^f(rho) = Pi^f(J rho) / J, d pi/d rho = -k^f; reference
    configuration: Pi^f(rho0), d Pi/d rho0 = -k^f. ``J`` is a callable of x giving det F
    (e, q) (current configuration only).
    """
    from reference.sources import first_order_fluid_sink, first_order_fluid_sink_derivative

    if configuration not in ("current", "reference"):
        raise ValueError(f"configuration must be 'current' or 'reference', got {configuration!r}")
    from reference.sources import first_order_constants

    first_order_constants(rho0_f_ini=rho0_f_ini, k_f=k_f)   # at construction, named
    if configuration == "current" and not callable(J):
        raise ValueError(f"J must be a callable x -> det F (e, q) for the current "
                         f"configuration, got {J!r}")

    def src(u, x, t):
        Jx = 1.0 if configuration == "reference" else J(x)
        Pi = first_order_fluid_sink(rho0_f=Jx * u, rho0_f_ini=rho0_f_ini, k_f=k_f).f
        return Pi / Jx, first_order_fluid_sink_derivative(k_f=k_f) * np.ones_like(u)

    return src
