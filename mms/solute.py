"""Sympy twins of the solute equation's strong operators, and manufactured problems.

Twins of :mod:`reference.transport.solute`:

- :func:`original_form_operator`: L_o(rho) = div[m~ + (rho/rho^f) m^f] + rho div v,
  m~ = -D grad rho, so ``(massbalcurrsol)`` reads d rho/dt + L_o(rho) = pi^s;
- :func:`standard_form_operator`: L_s(rho) = -div[D grad rho] + m^f . grad rho / rho^f
  - rho m^f . grad rho^f / rho^f^2, so ``(morestdform)`` reads d rho/dt + L_s(rho) = pi^s;
- :func:`incompressibility_defect`: div m^f + rho^f div v (zero iff ``(incomprimpl)``);
- :func:`manufactured_forcing`: f = d rho/dt + L(rho) - pi^s(rho) for a chosen exact rho,
  so the forcing is never typed by hand.

div and grad are those of the geometry: Cartesian for "1d" (x) and "3d" (x, y, z),
cylindrical without swirl for "axisymmetric" (r, z): div u = (1/r) d(r u_r)/dr + du_z/dz.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import sympy as sp

t = sp.Symbol("t", real=True)
_COORDS = {
    "1d": (sp.Symbol("x", real=True),),
    "axisymmetric": (sp.Symbol("r", positive=True), sp.Symbol("z", real=True)),
    "3d": (sp.Symbol("x", real=True), sp.Symbol("y", real=True), sp.Symbol("z", real=True)),
}


def coordinates(geometry: str) -> tuple:
    """The coordinate symbols of a geometry."""
    if geometry not in _COORDS:
        raise ValueError(f"geometry must be one of {tuple(_COORDS)}, got {geometry!r}")
    return _COORDS[geometry]


def grad(f, geometry: str) -> tuple:
    """Gradient (tuple of components)."""
    return tuple(sp.diff(f, q) for q in coordinates(geometry))


def div(u, geometry: str):
    """Divergence of a vector (tuple of components) in the geometry's coordinates."""
    X = coordinates(geometry)
    if len(u) != len(X):
        raise ValueError(f"vector has {len(u)} components, geometry {geometry!r} needs {len(X)}")
    if geometry == "axisymmetric":
        r = X[0]
        return sp.diff(r * u[0], r) / r + sp.diff(u[1], X[1])
    return sum(sp.diff(ui, q) for ui, q in zip(u, X))


def _dot(u, v):
    return sum(ui * vi for ui, vi in zip(u, v))


def diffusive_flux(D, g) -> tuple:
    """D grad rho for a scalar D or a (dim x dim) ``sympy.Matrix`` D-bar (in-plane block)."""
    if isinstance(D, sp.MatrixBase):
        if D.shape != (len(g), len(g)):
            raise ValueError(f"D has shape {D.shape}, the gradient has {len(g)} components")
        return tuple(D * sp.Matrix(g))
    return tuple(D * gi for gi in g)


def pushed_forward_diffusivity(*, D_s, F: sp.Matrix, theta, M_s, dim: int) -> sp.Matrix:
    """In-plane block of D-bar^s = (R theta / M_s) F D^s F^T (register R40), built from the
    twin :func:`mms.fluxes.spatial_fluid_mobility` (F D F^T); axisymmetric F in the basis
    (e_r, e_z, e_theta), so the block is the (r, z) one."""
    from mms.fluxes import GAS_CONSTANT, spatial_fluid_mobility

    full = GAS_CONSTANT * theta / M_s * spatial_fluid_mobility(D_f=D_s, F=F)
    return full[:dim, :dim]


def divergence_of_tensor(D: sp.Matrix, geometry: str) -> tuple:
    """Cartesian row divergence (div D)_j = sum_i d D_ij / d x_i (the metric terms of the
    axisymmetric divergence are added where D grad rho is divided, not here)."""
    X = coordinates(geometry)
    return tuple(sum(sp.diff(D[i, j], X[i]) for i in range(len(X))) for j in range(len(X)))


def original_form_operator(rho_s, *, D, m_f, rho_f, div_v, geometry: str):
    """L_o(rho) = div[-D grad rho + (rho/rho^f) m^f] + rho div v  ``(massbalcurrsol)``;
    D a scalar or a (dim x dim) ``sympy.Matrix`` D-bar."""
    g = grad(rho_s, geometry)
    flux = tuple(-qi + rho_s / rho_f * mi for qi, mi in zip(diffusive_flux(D, g), m_f))
    return div(flux, geometry) + rho_s * div_v


def standard_form_operator(rho_s, *, D, m_f, rho_f, div_v=0, geometry: str):
    """L_s(rho) = -div[D grad rho] + m^f.grad rho/rho^f - rho m^f.grad rho^f/rho^f^2
    ``(morestdform)`` (div_v is accepted and unused: the form assumes (incomprimpl))."""
    g = grad(rho_s, geometry)
    return (-div(diffusive_flux(D, g), geometry) + _dot(m_f, g) / rho_f
            - rho_s * _dot(m_f, grad(rho_f, geometry)) / rho_f**2)


def printed_weak_advection(rho_s, *, m_f, rho_f, geometry: str):
    """The advective term of the printed weak form ``(stabilizedmassbal)``:
    m^f . grad(rho^s / rho^f)."""
    return _dot(m_f, grad(rho_s / rho_f, geometry))


def incompressibility_defect(*, m_f, rho_f, div_v, geometry: str):
    """div m^f + rho^f div v; ``(incomprimpl)`` sets it to zero."""
    return div(tuple(m_f), geometry) + rho_f * div_v


OPERATORS = {"original": original_form_operator, "standard": standard_form_operator}


def manufactured_forcing(rho_s, *, form: str, D, m_f, rho_f, div_v, source, geometry: str):
    """f = d rho/dt + L(rho) - pi^s(rho), with pi^s = source(rho) (a sympy callable)."""
    if form not in OPERATORS:
        raise ValueError(f"form must be one of {tuple(OPERATORS)}, got {form!r}")
    L = OPERATORS[form](rho_s, D=D, m_f=m_f, rho_f=rho_f, div_v=div_v, geometry=geometry)
    return sp.diff(rho_s, t) + L - source(rho_s)


def first_order_source(*, k):
    """Twin of :func:`reference.transport.solute.first_order_source`: pi^s = -k rho^s."""
    return lambda rho: -k * rho


def michaelis_menten_source(*, rho_cell, k_max, rho_s_m):
    """pi^s of ``(enzymekineticseq)`` from the twin in :mod:`mms.sources`."""
    from mms.sources import michaelis_menten

    return lambda rho: michaelis_menten(rho_s=rho, rho_cell=rho_cell, k_max=k_max,
                                        rho_s_m=rho_s_m)["s"]


def no_source():
    return lambda rho: sp.Integer(0)


# --------------------------------------------------------------------------- numeric


def lambdify(expr, geometry: str):
    """expr(x, t) -> numpy array broadcast to x's point shape; x is (dim, ...)."""
    X = coordinates(geometry)
    fn = sp.lambdify((X, t), expr, modules="numpy")

    def f(x, time=0.0):
        x = np.asarray(x, float)
        return np.broadcast_to(np.asarray(fn(tuple(x), float(time)), float), x.shape[1:]).copy()

    return f


def lambdify_vector(exprs, geometry: str):
    """A vector of expressions -> f(x, t) with shape (dim, ...)."""
    fs = [lambdify(e, geometry) for e in exprs]
    return lambda x, time=0.0: np.stack([f(x, time) for f in fs])


@dataclass
class ManufacturedSolute:
    """A manufactured solute problem: the exact solution, the data and the forcing, as
    numpy callables (x, t) compiled from one set of sympy expressions."""

    geometry: str
    form: str
    exact: object
    grad_exact: object
    forcing: object
    m_f: object
    rho_f: object
    grad_rho_f: object
    div_m_f: object
    div_v: object
    D: object
    expressions: dict
    D_tensor: object = None
    div_D: object = None
    neumann_flux: object = None

    def diffusivity(self, x, time=0.0):
        """D at points x: the float, or the tensor (dim, dim, ...) for a Matrix D-bar."""
        return self.D if self.D_tensor is None else self.D_tensor(x, time)


def manufacture(*, geometry: str, form: str, rho_s, m_f, rho_f, div_v=0, D, source,
                forcing_form: str | None = None) -> ManufacturedSolute:
    """Compile a manufactured problem. ``forcing_form`` (default ``form``) selects the
    operator the forcing is derived from: deriving it from the original form and solving
    the standard form measures the difference between the two (register R10)."""
    ff = form if forcing_form is None else forcing_form
    m_f = tuple(sp.sympify(m) for m in m_f)
    rho_f = sp.sympify(rho_f)
    div_v = sp.sympify(div_v)
    f = manufactured_forcing(rho_s, form=ff, D=D, m_f=m_f, rho_f=rho_f, div_v=div_v,
                             source=source, geometry=geometry)
    tensor = isinstance(D, sp.MatrixBase)
    q = diffusive_flux(D, grad(rho_s, geometry))
    qf = lambdify_vector(q, geometry)
    if tensor:
        comps = [[lambdify(D[i, j], geometry) for j in range(D.shape[1])]
                 for i in range(D.shape[0])]
        D_tensor = lambda x, time=0.0: np.stack([np.stack([c(x, time) for c in row])
                                                  for row in comps])
        div_D = lambdify_vector(divergence_of_tensor(D, geometry), geometry)
    else:
        D_tensor = div_D = None
    return ManufacturedSolute(
        geometry=geometry, form=form,
        exact=lambdify(rho_s, geometry),
        grad_exact=lambdify_vector(grad(rho_s, geometry), geometry),
        forcing=lambdify(f, geometry),
        m_f=lambdify_vector(m_f, geometry),
        rho_f=lambdify(rho_f, geometry),
        grad_rho_f=lambdify_vector(grad(rho_f, geometry), geometry),
        div_m_f=lambdify(div(m_f, geometry), geometry),
        div_v=lambdify(div_v, geometry),
        D=D if tensor else float(D),
        expressions={"rho_s": rho_s, "m_f": m_f, "rho_f": rho_f, "div_v": div_v, "forcing": f},
        D_tensor=D_tensor, div_D=div_D,
        # Neumann data of (stabilizedmassbal): h = n . D grad rho (inward diffusive flux)
        neumann_flux=lambda x, n, time=0.0: np.einsum("i...,i...->...", n, qf(x, time)),
    )
