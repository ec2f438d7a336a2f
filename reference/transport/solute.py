"""Solute mass balance in the current configuration, Galerkin and SUPG.

Equations (paper labels)
------------------------
``(massbalcurrsol)`` original form::

    d rho^s/dt = pi^s - div[m~^s + (rho^s/rho^f) m^f] - rho^s div v

``(stdform)`` / ``(morestdform)`` standard advection-diffusion form, a = m^f / rho^f::

    d rho^s/dt - div[D grad rho^s] - pi^s = -a . grad rho^s
                                            + rho^s m^f . grad rho^f / rho^f^2

The two advective terms of ``(morestdform)`` together are m^f . grad(rho^s / rho^f), which
is what the printed weak form ``(stabilizedmassbal)`` carries (checked symbolically in
``tests/transport/test_solute_forms.py``). The two forms differ by
(rho^s / rho^f) (div m^f + rho^f div v): they agree only when ``(incomprimpl)`` holds
(register R10, ``docs/readings/R10-standard-form.md``).

``(stabilizedmassbal)`` term by term, with the residual of the strong form
R(rho) = drho/dt + A(rho) - div[D grad rho] - pi^s - f::

    int w (drho/dt + A(rho)) + int grad w . D grad rho              Galerkin
    + sum_K int_K tau (a . grad w) (drho/dt + A(rho))                SUPG, transient+advective
    - sum_K int_K tau (a . grad w) div[D grad rho]                   SUPG, diffusive
    = int w pi^s + sum_K int_K tau (a . grad w) pi^s                  sources

where A(rho) = m^f . grad(rho / rho^f) (standard form) or
A(rho) = div(rho a) + rho div v (original form, advection kept in divergence form).
``f`` is an optional given forcing (manufactured solutions). The natural boundary
condition is on the *diffusive* flux in both forms (the advective term is not integrated by
parts): the right side int_Gamma_h w h dGamma of ``(stabilizedmassbal)`` with
h = n . D grad rho = -m~^s . n the inward diffusive flux (kg/m^2/s), given per facet set
(``neumann``); a boundary without Dirichlet or Neumann data has h = 0, so with a . n = 0 it
is no-flux.

Diffusivity: an isotropic D (float or (e, q) field, with ``grad_D`` (dim, e, q) for the
SUPG term when it varies) or a tensor D-bar (dim, dim, e, q), e.g. the push-forward
(R theta / M_s) F D^s F^T of ``(soluteflux)`` (register R40,
:func:`pushed_forward_diffusivity`), with ``div_D`` (dim, e, q) its Cartesian row divergence
(div D)_j = d_i D_ij. The SUPG residual then carries the whole
div[D grad rho] = D : grad grad rho + (div D) . grad rho (+ (D grad rho)_r / r axisymmetric).

The SUPG diffusive term needs second derivatives of the trial functions. scikit-fem's
Lagrange elements give no Hessians (``.hess`` is None), so they are computed here by central
differences of the reference-element gradients: exact (to round-off) because every Lagrange
basis used (P1/P2 lines, Q1/Q2 quads and hexahedra) is at most quadratic in each reference
coordinate, mapped with the constant Jacobian of an affine cell (parallelepipeds only;
other cells raise ValueError). For P1/Q1 the trace of the Hessian vanishes identically,
so in Cartesian coordinates the diffusive SUPG term vanishes elementwise for constant D; in
the axisymmetric geometry div[D grad rho] keeps D (d rho/dr)/r, which does not vanish.

Time: steady, backward Euler ("be", as in the paper) or BDF2 ("bdf2", constant dt, started
by one BE step: the shared start rule ``reference.fem.timeint.BDF2_START`` of every field).
The step weights are those of ``reference.fem.timeint``: drho/dt ~ (a[0] rho^{n+1} - h)/dt
with the history h = -(a[1] rho^n + a[2] rho^{n-1}), and theta = 1 (both schemes are
implicit in the rate). With v = 0 the material derivative is d/dt at fixed x; ``div_v`` is
accepted as data (the mesh is the current configuration).

Beyond the printed form (both off by default): ``tau_transient="steady"`` leaves the
transient limit dt/2 out of tau, ``dc="yzbeta"`` adds YZbeta discontinuity capturing; what
each costs and buys on a travelling front is measured by ``verification.supg_transient``.

Symbols -> names: rho^s -> ``rho_s`` (kg/m^3), rho^f -> ``rho_f`` (kg/m^3), m^f -> ``m_f``
(kg/m^2/s), D-bar^s -> ``D`` (m^2/s, isotropic or tensor), h -> ``neumann`` data, v -> ``div_v`` (1/s), pi^s -> ``source``
(kg/m^3/s), tau (s). Fields at quadrature points are in scikit-fem layout (dim, e, q).
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from dataclasses import dataclass, field

import numpy as np
import scipy.sparse as sp

from reference import validation as check
from reference.fem import timeint
from reference.fem.field import constrained_rows  # noqa: F401 (the solute's Jacobian rows)
from reference.fem.newton import NewtonResult, newton, residual_scale
from reference.fem.spaces import check_geometry, measure_weight
from reference.registry import Equation
from reference.transport import supg

FORMS = ("standard", "original")
TAU_TRANSIENT = ("paper", "steady")   # tau with or without the transient limit dt/2
DC_KINDS = ("none", "yzbeta")          # discontinuity capturing
SCHEMES = ("be", "bdf2")   # the subset of timeint.SCHEMES with theta = 1 (implicit rate)
SIGN_RTOL = 1e-12          # round-off tolerance of the sign check (relative, and kg/m^3 floor)

# --------------------------------------------------------------------------- data


@dataclass(frozen=True)
class FluidField:
    """Given fluid and solid data at quadrature points (scikit-fem layout).

    m_f (dim, e, q) fluid flux m^f, kg/m^2/s; rho_f (e, q) current fluid concentration,
    kg/m^3 (> 0); grad_rho_f (dim, e, q); div_m_f (e, q) (only the original form needs it);
    div_v (e, q) divergence of the solid velocity, 1/s (0 for fixed mechanics).
    """

    m_f: np.ndarray
    rho_f: np.ndarray
    grad_rho_f: np.ndarray
    div_m_f: np.ndarray
    div_v: np.ndarray

    def __post_init__(self):
        for name in ("m_f", "rho_f", "grad_rho_f", "div_m_f", "div_v"):
            if not np.all(np.isfinite(getattr(self, name))):
                raise ValueError(f"fluid field {name!r} is not finite")
        if np.any(np.asarray(self.rho_f) <= 0):
            raise ValueError("fluid field 'rho_f' must be > 0")
        # vectors (dim, e, q) against each other, scalars (e, q) against each other and
        # against one component of the vectors
        check.broadcast_shape(m_f=self.m_f, grad_rho_f=self.grad_rho_f)
        check.broadcast_shape(rho_f=self.rho_f, div_m_f=self.div_m_f, div_v=self.div_v)
        if np.ndim(self.m_f) < 1:
            raise ValueError(f"fluid field 'm_f' must have shape (dim, e, q), "
                             f"got {np.shape(self.m_f)}")
        check.broadcast_shape(**{"m_f[0]": np.asarray(self.m_f)[0], "rho_f": self.rho_f})

    @property
    def velocity(self) -> np.ndarray:
        """Advective velocity a = m^f / rho^f, m/s, (dim, e, q)."""
        return self.m_f / self.rho_f

    @property
    def extra_source_coefficient(self) -> np.ndarray:
        """m^f . grad rho^f / rho^f^2, 1/s: the rho^s-dependent source of (morestdform)."""
        return np.einsum("i...,i...->...", self.m_f, self.grad_rho_f) / self.rho_f**2

    @property
    def incompressibility_defect(self) -> np.ndarray:
        """div m^f + rho^f div v, kg/m^3/s: zero exactly when (incomprimpl) holds."""
        return self.div_m_f + self.rho_f * self.div_v


def uniform_flow(shape, dim: int, *, velocity, rho_f: float = 1.0) -> FluidField:
    """A constant advective velocity with constant rho^f and v = 0 (div m^f = 0)."""
    if np.size(velocity) != dim:
        raise ValueError(f"'velocity' must have {dim} components (dim), got "
                         f"{np.size(velocity)}: {velocity!r}")
    a = np.asarray(velocity, float).reshape(dim, *([1] * len(shape)))
    zero = np.zeros(shape)
    return FluidField(m_f=np.broadcast_to(rho_f * a, (dim, *shape)).copy(),
                      rho_f=np.full(shape, float(rho_f)),
                      grad_rho_f=np.zeros((dim, *shape)), div_m_f=zero, div_v=zero)


Source = Callable[[np.ndarray], tuple[np.ndarray, np.ndarray]]


def first_order_source(*, k: float) -> Source:
    """pi^s = -k rho^s (first-order consumption, k in 1/s, k may be negative for
    production); returns (pi, d pi / d rho)."""
    k = check.number("k", k)

    def source(rho_s):
        return -k * rho_s, np.full(np.shape(rho_s), -k)

    return source


def michaelis_menten_source(*, rho_cell: float, k_max: float, rho_s_m: float) -> Source:
    """pi^s of ``(enzymekineticseq)`` (per current volume, register R7) and its derivative,
    from :mod:`reference.sources`. Negative rho^s raises ValueError there (Newton then
    backtracks)."""
    from reference.sources import (
        michaelis_menten,
        michaelis_menten_constants,
        michaelis_menten_derivative,
    )

    michaelis_menten_constants(rho_cell=rho_cell, k_max=k_max, rho_s_m=rho_s_m)  # named now

    def source(rho_s):
        pi = michaelis_menten(rho_s=rho_s, rho_cell=rho_cell, k_max=k_max, rho_s_m=rho_s_m).s
        dpi = michaelis_menten_derivative(rho_s=rho_s, rho_cell=rho_cell, k_max=k_max,
                                          rho_s_m=rho_s_m)
        return pi, dpi

    return source


def no_source(rho_s):
    """pi^s = 0."""
    z = np.zeros(np.shape(rho_s))
    return z, z


# --------------------------------------------------------------------------- discretisation


def _reference_hessians(basis) -> np.ndarray:
    """Physical Hessians of every local basis function at quadrature points,
    (n, dim, dim, e, q), by central differences of the reference gradients (exact for
    bases at most quadratic per reference coordinate; affine cells only)."""
    X = basis.X
    dim = X.shape[0]
    invDF = basis.mapping.invDF(X)                      # (k, a, e, q): dX_k / dx_a
    if np.ptp(invDF, axis=-1).max() > 1e-12 * max(1.0, np.abs(invDF).max()):
        raise ValueError("mesh: SUPG second derivatives need affine (parallelepiped) cells")
    eps = 0.25
    n = basis.Nbfun
    H = np.empty((n, dim, dim) + invDF.shape[2:])
    for i in range(n):
        Hloc = np.empty((dim, dim, X.shape[1]))
        for j in range(dim):
            d = np.zeros_like(X)
            d[j] = eps
            _, gp = basis.elem.lbasis(X + d, i)
            _, gm = basis.elem.lbasis(X - d, i)
            Hloc[:, j] = (np.asarray(gp) - np.asarray(gm)) / (2 * eps)
        H[i] = np.einsum("kaeq,kjq,jbeq->abeq", invDF, Hloc, invDF)
    return H


@dataclass
class SoluteSpace:
    """Basis data of one scalar Lagrange space, precomputed once.

    N (n, e, q) values, G (n, dim, e, q) gradients, H (n, dim, dim, e, q) Hessians of the
    n local basis functions; dx (e, q) quadrature weights times |det DF| times the
    geometry's measure weight (r for axisymmetric); x (dim, e, q) quadrature points;
    dofs (n, e) global dof of each local function.
    """

    basis: object
    geometry: str
    N: np.ndarray = field(init=False)
    G: np.ndarray = field(init=False)
    H: np.ndarray = field(init=False)
    dx: np.ndarray = field(init=False)
    x: np.ndarray = field(init=False)
    dofs: np.ndarray = field(init=False)

    def __post_init__(self):
        check_geometry(self.geometry)
        b = self.basis
        self.N = np.array([np.asarray(phi[0]) for phi in b.basis])
        self.G = np.array([phi[0].grad for phi in b.basis])
        self.H = _reference_hessians(b)
        self.x = np.array(np.asarray(b.global_coordinates()))
        self.dx = b.dx * measure_weight(self.x, self.geometry)
        self.dofs = b.element_dofs
        if self.geometry == "axisymmetric" and self.x.shape[0] != 2:
            raise ValueError("geometry 'axisymmetric' needs a 2D (r, z) mesh")

    @property
    def ndofs(self) -> int:
        return self.basis.N

    @property
    def dim(self) -> int:
        return self.x.shape[0]

    def interpolate(self, u: np.ndarray):
        """(u_h, grad u_h, div grad u_h) at quadrature points."""
        ue = u[self.dofs]                                             # (n, e)
        val = np.einsum("ne,neq->eq", ue, self.N)
        grad = np.einsum("ne,nieq->ieq", ue, self.G)
        lap = np.einsum("ne,neq->eq", ue, self.laplacian_basis())
        return val, grad, lap

    def hessian(self, u: np.ndarray) -> np.ndarray:
        """Cartesian Hessian grad grad u_h at quadrature points, (dim, dim, e, q)."""
        return np.einsum("ne,nijeq->ijeq", u[self.dofs], self.H)

    def boundary(self, facets) -> BoundarySpace:
        """The facet space on the given boundary facets (for Neumann data)."""
        return BoundarySpace(self, facets)

    def laplacian_basis(self) -> np.ndarray:
        """div grad N_a at quadrature points (n, e, q), with the (1/r) d/dr term in the
        axisymmetric geometry."""
        if not hasattr(self, "_lap"):
            lap = np.einsum("niieq->neq", self.H)
            if self.geometry == "axisymmetric":
                lap = lap + self.G[:, 0] / self.x[0]
            self._lap = lap
        return self._lap

    def integrate(self, f: np.ndarray) -> float:
        """int f dOmega (with the geometry's measure)."""
        return float(np.sum(f * self.dx))

    def assemble_matrix(self, Ae: np.ndarray) -> sp.csr_matrix:
        """Scatter element matrices (e, n, n) into a global CSR matrix."""
        rows = np.broadcast_to(self.dofs.T[:, :, None], Ae.shape).ravel()
        cols = np.broadcast_to(self.dofs.T[:, None, :], Ae.shape).ravel()
        return sp.coo_matrix((Ae.ravel(), (rows, cols)), shape=(self.ndofs,) * 2).tocsr()

    def assemble_vector(self, be: np.ndarray) -> np.ndarray:
        """Scatter element vectors (n, e) into a global vector."""
        out = np.zeros(self.ndofs)
        np.add.at(out, self.dofs, be)
        return out


@dataclass
class BoundarySpace:
    """Facet quadrature on a set of boundary facets of a :class:`SoluteSpace`'s mesh:
    points ``x`` and outward unit normals ``normals`` (dim, f, q), weights ``ds`` (f, q)
    times the geometry's measure weight, and the traces N (n, f, q) with their dofs."""

    space: SoluteSpace
    facets: np.ndarray
    x: np.ndarray = field(init=False)
    normals: np.ndarray = field(init=False)
    ds: np.ndarray = field(init=False)

    def __post_init__(self):
        import skfem

        b = self.space.basis
        mesh = b.mesh
        self.facets = check.dof_indices("neumann facets", self.facets, mesh.facets.shape[1],
                                        what="facet")
        bnd = np.zeros(mesh.facets.shape[1], bool)
        bnd[mesh.boundary_facets()] = True
        if self.facets.size and not np.all(bnd[self.facets]):
            bad = self.facets[~bnd[self.facets]][0]
            raise ValueError(f"neumann: facet {int(bad)} is not a boundary facet")
        # exact for the trace mass matrix plus a smooth datum (maxdeg: the element's total
        # polynomial degree, 2 for P2, 4 for Q2)
        fb = skfem.FacetBasis(mesh, b.elem, facets=self.facets,
                              intorder=2 * b.elem.maxdeg + 2)
        self._fb = fb
        self.x = np.asarray(fb.global_coordinates())
        self.normals = np.asarray(fb.normals)
        self.ds = fb.dx * measure_weight(self.x, self.space.geometry)
        self.N = np.array([np.asarray(phi[0]) for phi in fb.basis])
        self.dofs = fb.element_dofs

    def load(self, h: np.ndarray) -> np.ndarray:
        """int_Gamma w_a h dGamma at every dof of the space."""
        h = np.broadcast_to(np.asarray(h, float), self.ds.shape)
        if not np.all(np.isfinite(h)):
            raise ValueError("neumann: flux data h are not finite")
        out = np.zeros(self.space.ndofs)
        np.add.at(out, self.dofs, np.einsum("nfq,fq->nf", self.N, h * self.ds))
        return out

    def integrate(self, h: np.ndarray) -> float:
        """int_Gamma h dGamma."""
        return float(np.sum(np.broadcast_to(h, self.ds.shape) * self.ds))


def element_matrix_tau(space: SoluteSpace, *, a: np.ndarray, D, dt: float,
                       matrix_norm: str = "2") -> np.ndarray:
    """Tezduyar-Osawa tau per element, from the element matrices c, k, k~ (see
    :mod:`reference.transport.supg`), integrated with the geometry's measure; (e, 1)."""
    aG = np.einsum("ieq,nieq->neq", a, space.G)                      # a . grad N_a
    c = np.einsum("aeq,beq,eq->eab", space.N, aG, space.dx)
    D = np.asarray(D, float)
    if D.ndim == 4:                                                   # tensor D-bar
        k = np.einsum("aieq,ijeq,bjeq,eq->eab", space.G, D, space.G, space.dx)
    else:
        D = np.broadcast_to(D, space.dx.shape)
        k = np.einsum("aieq,bieq,eq->eab", space.G, space.G, D * space.dx)
    kt = np.einsum("aeq,beq,eq->eab", aG, aG, space.dx)
    tau = np.zeros(c.shape[0])
    # elements without advection carry no streamline term: tau = 0 there (and tau would be
    # undefined for a steady problem without diffusion either)
    adv = np.linalg.norm(kt, axis=(-2, -1)) > 0
    if np.isfinite(dt) or np.any(adv):
        live = adv | np.isfinite(dt)
        tau[live] = supg.tezduyar_tau(c=c[live], k=k[live], k_tilde=kt[live], dt=dt,
                                      matrix_norm=matrix_norm)
        tau[~adv] = 0.0
    return tau[:, None]


def pushed_forward_diffusivity(space: SoluteSpace, *, F: np.ndarray, D_s, theta: float,
                               M_s: float) -> np.ndarray:
    """Tensor solute diffusivity D-bar^s = (R theta / M_s) F D^s F^T at quadrature points.

    The push-forward of ``(soluteflux)`` for an ideal dilute solute (register R40), by
    ``reference.fluxes.pushed_forward_solute_diffusivity``. ``F`` (e, q, 3, 3) in our layout
    (axisymmetric: components in (e_r, e_z, e_theta)); D_s mobility (s), theta (K), M_s
    (kg/mol). Returns the in-plane block (dim, dim, e, q), m^2/s, for ``SoluteProblem(D=...)``.
    """
    from reference.fem.axes import from_batch
    from reference.fluxes import pushed_forward_solute_diffusivity

    F = np.asarray(F, float)
    want = space.dx.shape + (3, 3)
    if F.shape != want:
        raise ValueError(f"F must have shape {want} (quadrature points, our layout), "
                         f"got {F.shape}")
    Db = pushed_forward_solute_diffusivity(D_s=D_s, F=F, theta=theta, M_s=M_s)
    d = space.dim
    return np.ascontiguousarray(from_batch(Db[..., :d, :d], 2))


def streamline_diffusivity(D, a: np.ndarray, shape) -> np.ndarray:
    """The diffusivity along the stream, (e, q): D itself if isotropic, a . D a / |a|^2 for
    a tensor (dim, dim, e, q) (trace / dim where a = 0)."""
    D = np.asarray(D, float)
    if D.ndim != 4:
        return np.broadcast_to(D, shape)
    a2 = np.einsum("ieq,ieq->eq", a, a)
    aDa = np.einsum("ieq,ijeq,jeq->eq", a, D, a)
    iso = np.einsum("iieq->eq", D) / D.shape[0]
    return np.where(a2 > 0, aDa / np.where(a2 > 0, a2, 1.0), iso)


def brooks_hughes_tau_field(space: SoluteSpace, *, a: np.ndarray, D) -> np.ndarray:
    """Brooks-Hughes tau at quadrature points (e, q), with the streamline length h_UGN
    (the element's largest edge where a = 0); a tensor D enters through its streamline
    component a . D a / |a|^2 (trace / dim where a = 0)."""
    D = streamline_diffusivity(D, a, space.dx.shape)
    h = supg.streamline_length(a=np.moveaxis(a, 0, -1),
                               grad_N=np.moveaxis(space.G, (0, 1), (-2, -1)))
    p = space.basis.mesh.p[:, space.basis.mesh.t]                      # (dim, nverts, e)
    diam = np.max(np.linalg.norm(p[:, :, None, :] - p[:, None, :, :], axis=0), axis=(0, 1))
    h = np.where(np.isnan(h), diam[:, None], h)
    return supg.brooks_hughes_tau(a_norm=np.linalg.norm(a, axis=0), h=h, D=D)


# --------------------------------------------------------------------------- problem


@dataclass
class SoluteProblem:
    """One solute transport problem on a fixed current configuration.

    Parameters
    ----------
    space : SoluteSpace
    D : diffusivity, m^2/s: float or (e, q) array (isotropic), or (dim, dim, e, q) tensor
        D-bar (symmetric positive semi-definite; :func:`pushed_forward_diffusivity`).
        ``grad_D`` (dim, e, q) for a varying isotropic D, ``div_D`` (dim, e, q) the row
        divergence d_i D_ij of a varying tensor; None means zero. Only the SUPG diffusive
        term needs them.
    fluid : callable t -> FluidField (the given m^f, rho^f, div v at time t).
    source : callable rho_s -> (pi^s, d pi^s/d rho^s) at quadrature points.
    forcing : callable t -> (e, q) array, or None (manufactured forcing f).
    dirichlet_dofs : indices of constrained dofs (integers in [0, ndofs), checked: ValueError
        naming a bad one); ``dirichlet_values`` t -> values there (required with them).
    neumann : sequence of (facet indices, h) with h(x (dim, f, q), n (dim, f, q), t) ->
        (f, q) the inward diffusive flux n . D grad rho^s, kg/m^2/s, on those boundary
        facets: the right side int_Gamma_h w h dGamma of ``(stabilizedmassbal)``.
    form : "standard" ``(morestdform)`` or "original" ``(massbalcurrsol)``.
    tau : "tezduyar" (paper), "brooks-hughes", or "none" (Galerkin).
    tau_transient : "paper" (default): in a time step tau includes the transient limit
        tau_S2 = dt/2, (tau_S1^-2 + (dt/2)^-2 + tau_S3^-2)^(-1/2), as Tezduyar & Osawa (2000)
        and the paper; "steady": tau from the steady limits only (dt = inf in tau), the
        choice of John & Novo (2011), whose estimates need a tau that does not vanish
        with dt. Changes nothing in a steady solve.
    dc : "none" (default, the paper prints no discontinuity capturing) or "yzbeta": the
        YZbeta shock-capturing term sum_K int_K nu (grad w . grad rho) of Tezduyar & Senga
        (2006) and Bazilevs, Calo, Tezduyar & Hughes (2007), nu from
        :func:`reference.transport.supg.yzbeta_viscosity` with ``dc_beta`` (1 smooth,
        2 sharp) and the scale ``dc_reference`` Y (kg/m^3, e.g. the front's jump,
        required). nu is evaluated from the last two converged states (lagged by one step,
        so each step stays linear in rho and Newton keeps its exact Jacobian); zero on the
        first step, which has no rate to evaluate; transient marches only.
    check_sign : raise ``ConcentrationError`` (a ValueError) on negative (below
        -1e-12 max(1 kg/m^3, max|rho|)) or non-finite concentrations after each solve,
        naming the step and the location (``reference.validation.nonnegative_concentration``).
    """

    space: SoluteSpace
    D: float | np.ndarray
    fluid: Callable[[float], FluidField]
    source: Source = no_source
    forcing: Callable[[float], np.ndarray] | None = None
    dirichlet_dofs: np.ndarray = field(default_factory=lambda: np.zeros(0, int))
    dirichlet_values: Callable[[float], np.ndarray] | None = None
    form: str = "standard"
    tau: str = "tezduyar"
    grad_D: np.ndarray | None = None
    div_D: np.ndarray | None = None
    neumann: Sequence | None = None
    check_sign: bool = True
    matrix_norm: str = "2"
    tau_transient: str = "paper"
    dc: str = "none"
    dc_beta: float = 1.0
    dc_reference: float | None = None
    newton_atol: float | None = None   # None: newton_rtol * || |J| |u| || (scale-aware)
    newton_rtol: float = 1e-12

    def __post_init__(self):
        if self.form not in FORMS:
            raise ValueError(f"form must be one of {FORMS}, got {self.form!r}")
        if self.tau not in supg.TAU_KINDS:
            raise ValueError(f"tau must be one of {supg.TAU_KINDS}, got {self.tau!r}")
        if self.tau_transient not in TAU_TRANSIENT:
            raise ValueError(f"tau_transient must be one of {TAU_TRANSIENT}, got "
                             f"{self.tau_transient!r}")
        if self.dc not in DC_KINDS:
            raise ValueError(f"dc must be one of {DC_KINDS}, got {self.dc!r}")
        if self.dc != "none":
            if self.dc_reference is None or not check.number("dc_reference",
                                                             self.dc_reference) > 0:
                raise ValueError(f"dc={self.dc!r} needs dc_reference > 0 (the scale Y of "
                                 f"rho_s, kg/m^3), got {self.dc_reference!r}")
            if check.number("dc_beta", self.dc_beta) not in (1.0, 2.0):
                raise ValueError(f"dc_beta must be 1 or 2, got {self.dc_beta!r}")
        D = np.asarray(self.D, float)
        if not np.all(np.isfinite(D)):
            raise ValueError("D must be finite")
        S = self.space
        self.tensor_D = D.ndim == 4
        if self.tensor_D:
            want = (S.dim, S.dim) + S.dx.shape
            if D.shape != want:
                raise ValueError(f"tensor D must have shape {want}, got {D.shape}")
            if not np.allclose(D, np.swapaxes(D, 0, 1), rtol=1e-12,
                               atol=1e-14 * np.abs(D).max()):
                raise ValueError("tensor D must be symmetric")
            lam = np.linalg.eigvalsh(np.moveaxis(D, (0, 1), (-2, -1)))
            if lam.min() < -1e-12 * max(np.abs(lam).max(), 1e-300):
                raise ValueError(f"tensor D must be positive semi-definite (eigenvalue "
                                 f"{lam.min():.3e} m^2/s)")
            if self.grad_D is not None:
                raise ValueError("grad_D is for an isotropic D; give div_D with a tensor D")
        else:
            if np.any(D < 0):
                raise ValueError("D must be >= 0")
            if self.div_D is not None:
                raise ValueError("div_D is for a tensor D; give grad_D with an isotropic D")
            self._shape("D", D, S.dx.shape, "(e, q) quadrature points")
        vec = (S.dim,) + S.dx.shape
        if self.grad_D is not None:
            self._shape("grad_D", self.grad_D, vec, "(dim, e, q)")
        if self.div_D is not None:
            self._shape("div_D", self.div_D, vec, "(dim, e, q)")
        self.dirichlet_dofs = check.dof_indices("dirichlet_dofs", self.dirichlet_dofs,
                                                S.ndofs)
        if self.dirichlet_dofs.size and self.dirichlet_values is None:
            raise ValueError("dirichlet_values must be given with dirichlet_dofs")
        for name in ("newton_rtol", "newton_atol"):
            v = getattr(self, name)
            if v is not None and check.number(name, v) < 0:
                raise ValueError(f"{name!r} must be >= 0, got {v!r}")
        if self.newton_atol is None and not self.newton_rtol > 0:
            raise ValueError(f"'newton_rtol' must be > 0 without newton_atol, "
                             f"got {self.newton_rtol!r}")
        self._boundaries = [(S.boundary(facets), h) for facets, h in (self.neumann or [])]

    @staticmethod
    def _shape(name: str, a, want: tuple, what: str) -> None:
        """``a`` must broadcast to ``want`` (named, both shapes; never numpy's message)."""
        try:
            np.broadcast_to(np.asarray(a), want)
        except ValueError:
            raise ValueError(f"{name!r} has shape {np.shape(a)}, which does not broadcast to "
                             f"the space's {what} shape {want}") from None

    def _check_fluid(self, fl: FluidField, t: float) -> None:
        """The fluid data at time t must live on the space's quadrature points."""
        S = self.space
        vec = (S.dim,) + S.dx.shape
        for name in ("m_f", "grad_rho_f"):
            self._shape(f"fluid({t:.6g}).{name}", getattr(fl, name), vec, "(dim, e, q)")
        for name in ("rho_f", "div_m_f", "div_v"):
            self._shape(f"fluid({t:.6g}).{name}", getattr(fl, name), S.dx.shape, "(e, q)")

    # ---- pointwise pieces
    def advection_operator(self, fl: FluidField, val, grad):
        """A(rho) and its linear coefficients: A = a . grad rho + c0 rho, returns c0 (e, q).

        standard: A = m^f . grad(rho/rho^f) = a . grad rho - rho m^f.grad rho^f / rho^f^2;
        original: A = div(rho a) + rho div v = a . grad rho + rho (div a + div v),
        div a = div m^f / rho^f - m^f . grad rho^f / rho^f^2.
        """
        if self.form == "standard":
            c0 = -fl.extra_source_coefficient
        else:
            c0 = fl.div_m_f / fl.rho_f - fl.extra_source_coefficient + fl.div_v
        return c0

    def stabilisation(self, fl: FluidField, dt: float) -> np.ndarray:
        """tau at quadrature points, broadcastable to (e, q); zero for Galerkin."""
        key = (id(fl), dt)
        cached = getattr(self, "_tau_cache", None)
        if cached is not None and cached[0] == key and cached[1] is fl:
            return cached[2]
        tau = self._stabilisation(fl, dt)
        self._tau_cache = (key, fl, tau)
        return tau

    def _stabilisation(self, fl: FluidField, dt: float) -> np.ndarray:
        a = fl.velocity
        if self.tau == "none":
            return np.zeros((1, 1))
        if self.tau_transient == "steady":
            dt = np.inf
        if self.tau == "tezduyar":
            return element_matrix_tau(self.space, a=a, D=self.D, dt=dt,
                                      matrix_norm=self.matrix_norm)
        tau = brooks_hughes_tau_field(self.space, a=a, D=self.D)
        if np.isfinite(dt):   # transient: the same r = 2 combination with dt/2
            tau = (tau**-2 + (dt / 2.0) ** -2) ** -0.5
        return tau

    # ---- residual and Jacobian of one (implicit) time level
    def _terms(self, u, t, alpha0, hist, dt):
        S = self.space
        fl = self.fluid(t)
        self._check_fluid(fl, t)
        a = fl.velocity
        val, grad, lap = S.interpolate(u)
        c0 = self.advection_operator(fl, val, grad)
        try:
            pi, dpi = self.source(val)
        except ValueError as exc:   # e.g. Michaelis-Menten at rho < 0 (P2 dips between nodes)
            e, q = np.unravel_index(int(np.argmin(val)), val.shape)
            raise ValueError(f"solute source undefined at t = {t:.6g} s, quadrature point "
                             f"x = {S.x[:, e, q].tolist()} where rho_s = {val[e, q]:.3e}: "
                             f"{exc}") from exc
        f = 0.0 if self.forcing is None else self.forcing(t)
        if np.isfinite(dt):
            h_val = S.interpolate(hist)[0]
            rate = (alpha0 * val - h_val) / dt
            rate_coef = alpha0 / dt
        else:
            rate, rate_coef = 0.0, 0.0
        a_grad = np.einsum("ieq,ieq->eq", a, grad)
        if self.tensor_D:
            D = np.asarray(self.D, float)
            Dgrad = np.einsum("ijeq,jeq->ieq", D, grad)
            div_D_grad = np.einsum("ijeq,ijeq->eq", D, S.hessian(u))
            if self.div_D is not None:
                div_D_grad = div_D_grad + np.einsum("ieq,ieq->eq", self.div_D, grad)
            if S.geometry == "axisymmetric":
                div_D_grad = div_D_grad + Dgrad[0] / S.x[0]
        else:
            D = np.broadcast_to(np.asarray(self.D, float), S.dx.shape)
            Dgrad = D * grad
            div_D_grad = D * lap
            if self.grad_D is not None:
                div_D_grad = div_D_grad + np.einsum("ieq,ieq->eq", self.grad_D, grad)
        strong = rate + a_grad + c0 * val - div_D_grad - pi - f        # R(rho_h)
        galerkin_pointwise = rate + a_grad + c0 * val - pi - f
        tau = self.stabilisation(fl, dt)
        return {"fl": fl, "a": a, "D": D, "c0": c0, "dpi": dpi, "rate_coef": rate_coef,
                "grad": grad, "Dgrad": Dgrad, "t": t, "strong": strong, "galerkin": galerkin_pointwise, "tau": tau}

    def residual_vector(self, u, t, alpha0, hist, dt, nu_dc=None) -> np.ndarray:
        """Weak residual of (stabilizedmassbal) at every dof (Dirichlet rows not yet set);
        ``nu_dc`` (e, q), m^2/s: a given discontinuity-capturing diffusivity (``dc``)."""
        S = self.space
        T = self._terms(u, t, alpha0, hist, dt)
        aGw = np.einsum("ieq,nieq->neq", T["a"], S.G)                   # a . grad w_a
        be = (np.einsum("neq,eq->ne", S.N, T["galerkin"] * S.dx)          # int w (...)
              + np.einsum("nieq,ieq->ne", S.G, T["Dgrad"] * S.dx)         # int grad w.D grad
              + np.einsum("neq,eq->ne", aGw, T["tau"] * T["strong"] * S.dx))  # SUPG
        if nu_dc is not None:                                           # int nu grad w.grad
            be = be + np.einsum("nieq,ieq->ne", S.G, nu_dc * T["grad"] * S.dx)
        return S.assemble_vector(be) - self.boundary_vector(t)

    def boundary_vector(self, t: float) -> np.ndarray:
        """int_Gamma_h w h dGamma at every dof (zero without Neumann data)."""
        out = np.zeros(self.space.ndofs)
        for fb, h in self._boundaries:
            out += fb.load(h(fb.x, fb.normals, t))
        return out

    def boundary_inflow(self, t: float) -> float:
        """int_Gamma_h h dGamma, kg/s (axisymmetric: per radian): the mass entering by the
        Neumann data per unit time."""
        return float(sum(fb.integrate(h(fb.x, fb.normals, t)) for fb, h in self._boundaries))

    def jacobian_matrix(self, u, t, alpha0, hist, dt, nu_dc=None) -> sp.csr_matrix:
        S = self.space
        T = self._terms(u, t, alpha0, hist, dt)
        aGw = np.einsum("ieq,nieq->neq", T["a"], S.G)
        lin = T["rate_coef"] + T["c0"] - T["dpi"]                         # (e, q)
        dgal = aGw + lin[None] * S.N
        if self.tensor_D:
            D = T["D"]
            DG = np.einsum("ijeq,njeq->nieq", D, S.G)                    # D grad N_b
            ddiv = np.einsum("ijeq,nijeq->neq", D, S.H)                  # d div(D grad)/du_b
            if self.div_D is not None:
                ddiv = ddiv + np.einsum("ieq,nieq->neq", self.div_D, S.G)
            if S.geometry == "axisymmetric":
                ddiv = ddiv + DG[:, 0] / S.x[0]
            kmat = np.einsum("aieq,bieq,eq->eab", S.G, DG, S.dx)
        else:
            ddiv = T["D"][None] * S.laplacian_basis()
            if self.grad_D is not None:
                ddiv = ddiv + np.einsum("ieq,nieq->neq", self.grad_D, S.G)
            kmat = np.einsum("aieq,bieq,eq->eab", S.G, S.G, T["D"] * S.dx)
        dstrong = aGw + lin[None] * S.N - ddiv                          # d R / d u_b, (n, e, q)
        Ae = (np.einsum("aeq,beq,eq->eab", S.N, dgal, S.dx) + kmat
              + np.einsum("aeq,beq,eq->eab", aGw, dstrong, T["tau"] * S.dx))
        if nu_dc is not None:
            Ae = Ae + np.einsum("aieq,bieq,eq->eab", S.G, S.G, nu_dc * S.dx)
        return S.assemble_matrix(Ae)

    def _constrain(self, t):
        if self.dirichlet_dofs.size == 0:
            return None
        g = np.asarray(self.dirichlet_values(t), float)
        n = self.dirichlet_dofs.size
        if g.shape not in ((), (1,), (n,)):
            raise ValueError(f"dirichlet_values(t) must return a scalar or shape ({n},) (one "
                             f"value per dirichlet dof), got shape {g.shape}")
        return np.broadcast_to(g, self.dirichlet_dofs.shape)

    def solve_level(self, u_guess, t, alpha0, hist, dt, nu_dc=None) -> NewtonResult:
        """Solve one implicit level (steady when dt = inf) by Newton (``nu_dc``: a given
        discontinuity-capturing diffusivity, see :meth:`dc_viscosity`)."""
        dd = self.dirichlet_dofs
        g = self._constrain(t)
        kw = {} if nu_dc is None else {"nu_dc": nu_dc}
        u0 = np.array(u_guess, float)
        if g is not None:
            u0[dd] = g

        def residual(u):
            r = self.residual_vector(u, t, alpha0, hist, dt, **kw)
            if g is not None:
                r[dd] = u[dd] - g
            return r

        def jacobian(u):
            J = self.jacobian_matrix(u, t, alpha0, hist, dt, **kw)
            return J if g is None else constrained_rows(J, dd)

        atol = self.newton_atol
        if atol is None:     # relative to the size of the residual's terms (units, mesh)
            atol = self.newton_rtol * residual_scale(jacobian(u0), u0, dd if g is not None
                                                     else None)
        return newton(residual, jacobian, u0, atol=atol, rtol=self.newton_rtol)

    def dc_viscosity(self, u, u_prev, t: float, dt: float) -> np.ndarray:
        """YZbeta diffusivity nu (e, q), m^2/s, from the state u at time t and u_prev at
        t - dt: the residual Z = (u - u_prev)/dt + A(u) - div[D grad u] - pi^s - f at t,
        the shock direction j = grad u / |grad u| and h_JGN = 2 / sum_b |j . grad N_b|
        (:func:`reference.transport.supg.yzbeta_viscosity`)."""
        S = self.space
        T = self._terms(u, t, 1.0, u_prev, dt)
        h = supg.streamline_length(a=np.moveaxis(T["grad"], 0, -1),
                                   grad_N=np.moveaxis(S.G, (0, 1), (-2, -1)))
        return supg.yzbeta_viscosity(Z=T["strong"], grad_rho=T["grad"], h=h,
                                     Y=self.dc_reference, beta=self.dc_beta)

    def check(self, u, step: int, t: float) -> None:
        """Raise ValueError naming the step, time and location of a NaN or negative value."""
        if not self.check_sign:
            return
        locs = self.space.basis.doflocs
        # round-off: 1e-12 of max|rho| with a floor of 1e-12 kg/m^3
        check.nonnegative_concentration(
            "solute concentration", u, rtol=SIGN_RTOL, atol=SIGN_RTOL,
            context=f"step {step} (t = {t:.6g} s)",
            location=lambda i: f"dof {i} at x = {locs[:, i].tolist()}")

    def solve_steady(self, u_guess=None, t: float = 0.0) -> tuple[np.ndarray, NewtonResult]:
        """The steady solution (drho/dt = 0)."""
        u0 = (np.zeros(self.space.ndofs) if u_guess is None
              else check.state_vector("u_guess", u_guess, self.space.ndofs))
        res = self.solve_level(u0, t, 0.0, np.zeros_like(u0), np.inf)
        self.check(res.x, 0, t)
        return res.x, res

    def march(self, u0: np.ndarray, *, t0: float, dt: float, n_steps: int,
              scheme: str = "be", record: bool = False) -> March:
        """Advance n_steps of size dt by backward Euler or BDF2 (``(stabilizedmassbal)``).

        Step n uses ``timeint.weights(scheme, n)``: BDF2's first step is the shared start
        rule ``timeint.BDF2_START`` (backward Euler), as for the fluid and the collagen.

        Returns a :class:`March` with the final state, (``record``) every state, and at
        every t_n the total mass m_n = int rho dOmega, the cumulative converted mass
        (sources pi^s + f) and the cumulative inflow through the Neumann data.

        Bookkeeping: with w = 1 every diffusive and SUPG term drops out of the weak form
        (grad 1 = 0), so the scheme's own quadrature of the sources is exact: BE
        m_n - m_{n-1} = dt S_n, BDF2 (3/2)(m_n - m_{n-1}) - (1/2)(m_{n-1} - m_{n-2}) = dt S_n,
        i.e. the increment c_n = (dt S_n + c_{n-1} / 2) / (3/2), started by the BE step
        (``timeint.increment``: a[0] c_n - a[2] c_{n-1} = dt S_n).
        S_n = int (pi^s + f)(t_n) (converted) + int_Gamma_h h(t_n) (inflow). For the
        original form with a . n = 0 and no Dirichlet data, m_N - m_0 = converted_N +
        inflow_N to solver tolerance (tests/transport/test_solute_solver.py).
        """
        if scheme not in SCHEMES:
            raise ValueError(f"scheme must be one of {SCHEMES}, got {scheme!r}")
        if not (dt > 0 and np.isfinite(dt)):
            raise ValueError(f"dt must be finite and > 0, got {dt!r}")
        n_steps = check.count("n_steps", n_steps)
        check.number("t0", t0)
        u_prev, u = None, check.state_vector("u0", u0, self.space.ndofs).copy()
        out = March(times=[t0], states=[u.copy()] if record else [],
                    mass=[self.mass(u)], converted=[0.0], newton_iterations=[], inflow=[0.0])
        c_prev = (0.0, 0.0)
        for n in range(1, n_steps + 1):
            t = t0 + n * dt
            w = timeint.weights(scheme, n)
            if w.uses_old_rate:   # only a changed start rule could give one (e.g. "cn")
                raise ValueError(f"scheme {scheme!r}: step {n} would be {w.scheme!r}; the "
                                 f"solute steps are implicit (theta = 1) only")
            alpha0, hist = w.a[0], w.history(u, u_prev if w.uses_history else None)
            if self.dc == "none":
                res = self.solve_level(u, t, alpha0, hist, dt)
            else:   # lagged: from the two last converged states (none on the first step)
                nu = (np.zeros(self.space.dx.shape) if u_prev is None
                      else self.dc_viscosity(u, u_prev, t - dt, dt))
                res = self.solve_level(u, t, alpha0, hist, dt, nu_dc=nu)
            self.check(res.x, n, t)
            u_prev, u = u, res.x
            out.times.append(t)
            out.newton_iterations.append(res.iterations)
            if record:
                out.states.append(u.copy())
            out.mass.append(self.mass(u))
            pi = self.source(self.space.interpolate(u)[0])[0]
            f = 0.0 if self.forcing is None else self.forcing(t)
            rates = (dt * self.space.integrate(pi + f), dt * self.boundary_inflow(t))
            # the increment of the scheme's own discrete mass balance (BE: c = dt S exactly)
            c_prev = tuple(timeint.increment(w, r, c) for r, c in zip(rates, c_prev))
            out.converted.append(out.converted[-1] + c_prev[0])
            out.inflow.append(out.inflow[-1] + c_prev[1])
        out.u = u
        return out

    def mass(self, u) -> float:
        """Total solute mass int rho^s dOmega (axisymmetric: per radian)."""
        return self.space.integrate(self.space.interpolate(u)[0])


@dataclass
class March:
    """Result of :meth:`SoluteProblem.march`."""

    times: list
    states: list
    mass: list
    converted: list
    newton_iterations: list
    u: np.ndarray | None = None
    inflow: list = field(default_factory=list)


def reaction_coefficient(source: Source, rho_s: np.ndarray) -> np.ndarray:
    """The linearised reaction coefficient sigma = -d pi^s / d rho^s (1/s) at rho_s, (e, q):
    >= 0 for consumption (first order with k >= 0, Michaelis-Menten). The rho^s-dependent
    term of ``(morestdform)`` belongs to the advection m^f . grad(rho^s / rho^f), not here."""
    return -np.asarray(source(rho_s)[1], float)


def solute_errors(space: SoluteSpace, u: np.ndarray, *, exact: np.ndarray,
                  grad_exact: np.ndarray, a: np.ndarray | None = None, D=0.0,
                  tau: np.ndarray | float = 0.0,
                  sigma: np.ndarray | float | None = None) -> dict[str, float]:
    """L2, H1-seminorm and SUPG-norm errors of u_h against exact values at quadrature points.

    |||e|||^2 = |e|_D^2 + sum_K tau_K ||a . grad e||_K^2 + ||sigma^(1/2) e||^2
    (the norm of the SUPG error estimates, register R50), |e|_D^2 = int grad e . D grad e
    (D isotropic or tensor (dim, dim, e, q)),
    with the geometry's measure; the reaction part only when ``sigma`` (the linearised
    reaction coefficient, :func:`reaction_coefficient`, >= 0) is given.
    ``exact`` (e, q), ``grad_exact`` (dim, e, q).
    """
    val, grad, _ = space.interpolate(u)
    e = val - exact
    ge = grad - grad_exact
    l2 = space.integrate(e**2)
    h1 = space.integrate(np.einsum("ieq,ieq->eq", ge, ge))
    out = {"L2": float(np.sqrt(l2)), "H1": float(np.sqrt(h1))}
    if a is not None:
        D = np.asarray(D, float)
        if D.ndim == 4:
            dterm = np.einsum("ieq,ijeq,jeq->eq", ge, D, ge)
        else:
            dterm = np.broadcast_to(D, space.dx.shape) * np.einsum("ieq,ieq->eq", ge, ge)
        s = space.integrate(dterm + tau * np.einsum("ieq,ieq->eq", a, ge) ** 2)
        if sigma is not None:
            sigma = np.asarray(sigma, float)
            if not np.all(np.isfinite(sigma)) or np.any(sigma < 0):
                raise ValueError("sigma (linearised reaction coefficient) must be finite "
                                 "and >= 0")
            s += space.integrate(sigma * e**2)
        out["SUPG"] = float(np.sqrt(s))
    return out


EQUATIONS = (
    Equation("massbalcurrsol", "solute mass balance, original (conservative) form",
             "solute.SoluteProblem(form='original')", reading="R10"),
    Equation("morestdform", "solute mass balance, standard advection-diffusion form",
             "solute.SoluteProblem(form='standard')", reading="R10"),
    Equation("stabilizedmassbal", "SUPG weak form of the solute equation, term by term",
             "solute.SoluteProblem.residual_vector", reading="R51"),
    Equation("morestdform", "tensor D-bar^s = (R theta/M_s) F D^s F^T in the solute equation",
             "solute.pushed_forward_diffusivity", departs=True, reading="R40"),
)
