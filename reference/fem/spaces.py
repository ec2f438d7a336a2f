"""Meshes and scalar Lagrange spaces for the three geometries of the project.

Geometries:

- ``"1d"``: an interval, measure dx;
- ``"axisymmetric"``: the meridian half-plane (r, z) = (x[0], x[1]), measure 2 pi r dr dz
  (the factor 2 pi is dropped: it cancels in every weak form and every relative error);
- ``"3d"``: a solid, measure dx.

``order`` 1 or 2 selects P1/P2 on intervals, Q1/Q2 on quadrilaterals and hexahedra (P1/P2 on
triangles and tetrahedra when such a mesh is given). The quadrature order is chosen
explicitly (scikit-fem's default for Hex1 is 64 points, where 8 integrate a Q1 Laplacian
exactly at 4-15 times less cost): exact for the
mass matrix of the element on affine cells plus ``extra`` for variable coefficients.
"""

from __future__ import annotations

import numpy as np
import skfem

from reference import validation as check

GEOMETRIES = ("1d", "axisymmetric", "3d")

_ELEMENTS = {
    (skfem.MeshLine, 1): skfem.ElementLineP1, (skfem.MeshLine, 2): skfem.ElementLineP2,
    (skfem.MeshQuad, 1): skfem.ElementQuad1, (skfem.MeshQuad, 2): skfem.ElementQuad2,
    (skfem.MeshTri, 1): skfem.ElementTriP1, (skfem.MeshTri, 2): skfem.ElementTriP2,
    (skfem.MeshHex, 1): skfem.ElementHex1, (skfem.MeshHex, 2): skfem.ElementHex2,
    (skfem.MeshTet, 1): skfem.ElementTetP1, (skfem.MeshTet, 2): skfem.ElementTetP2,
}


def check_geometry(geometry: str) -> str:
    if geometry not in GEOMETRIES:
        raise ValueError(f"geometry must be one of {GEOMETRIES}, got {geometry!r}")
    return geometry


def check_mesh(mesh, name: str = "mesh"):
    """``mesh`` if it has at least one element and finite vertex coordinates; else
    ``ValueError`` naming it (an empty mesh would otherwise fail inside scikit-fem with a
    bare numpy reduction error)."""
    t, p = getattr(mesh, "t", None), getattr(mesh, "p", None)
    if t is None or p is None:
        raise ValueError(f"{name!r} must be a scikit-fem mesh, got {type(mesh).__name__}")
    if np.shape(t)[-1] == 0 or np.shape(p)[-1] == 0:
        raise ValueError(f"{name!r} is empty: {np.shape(p)[-1]} vertices, "
                         f"{np.shape(t)[-1]} elements")
    if not np.all(np.isfinite(p)):
        i = int(np.flatnonzero(~np.isfinite(p).all(axis=0))[0])
        raise ValueError(f"{name!r}: vertex {i} has non-finite coordinates {p[:, i]}")
    return mesh


def interval_mesh(n: int, length: float = 1.0, start: float = 0.0) -> skfem.MeshLine:
    """n equal elements on [start, start + length].

    ``n`` an integer >= 1, ``length`` finite and > 0, ``start`` finite; ``ValueError``
    naming the argument otherwise.
    """
    n = check.count("n", n)
    check.number("start", start)
    check.number("length", length, positive=True)
    return skfem.MeshLine(np.linspace(start, start + length, n + 1))


def rectangle_mesh(nx: int, ny: int, lx: float = 1.0, ly: float = 1.0, x0: float = 0.0,
                   y0: float = 0.0) -> skfem.MeshQuad:
    """nx by ny equal quadrilaterals on [x0, x0+lx] x [y0, y0+ly] (axisymmetric: x = r, y = z).

    ``nx``, ``ny`` integers >= 1, ``lx``, ``ly`` finite and > 0, ``x0``, ``y0`` finite;
    ``ValueError`` naming the argument otherwise.
    """
    nx, ny = check.count("nx", nx), check.count("ny", ny)
    for name, v in (("lx", lx), ("ly", ly)):
        check.number(name, v, positive=True)
    for name, v in (("x0", x0), ("y0", y0)):
        check.number(name, v)
    return skfem.MeshQuad.init_tensor(np.linspace(x0, x0 + lx, nx + 1),
                                      np.linspace(y0, y0 + ly, ny + 1))


def box_mesh(n: int | tuple[int, int, int], lengths=(1.0, 1.0, 1.0),
             origin=(0.0, 0.0, 0.0)) -> skfem.MeshHex:
    """A box of n^3 (or nx*ny*nz) equal hexahedra.

    ``n`` an integer >= 1 or three of them; ``lengths`` three finite values > 0;
    ``origin`` three finite values; ``ValueError`` naming the argument otherwise.
    """
    ns = (check.count("n", n),) * 3 if np.ndim(n) == 0 else n
    for name, v in (("n", ns), ("lengths", lengths), ("origin", origin)):
        if np.ndim(v) != 1 or len(v) != 3:
            raise ValueError(f"{name!r} must have 3 entries (x, y, z), got {v!r}")
    ns = tuple(check.count(f"n[{i}]", k) for i, k in enumerate(ns))
    for i, (o, length) in enumerate(zip(origin, lengths)):
        check.number(f"lengths[{i}]", length, positive=True)
        check.number(f"origin[{i}]", o)
    axes = [np.linspace(o, o + l, k + 1) for o, l, k in zip(origin, lengths, ns)]
    return skfem.MeshHex.init_tensor(*axes)


def element_for(mesh, order: int):
    """The Lagrange element of ``order`` (1 or 2) for ``mesh``'s cell type."""
    for (mesh_type, k), elem in _ELEMENTS.items():
        if isinstance(mesh, mesh_type) and k == order:
            return elem()
    raise ValueError(f"no Lagrange element of order {order} for {type(mesh).__name__}")


def scalar_basis(mesh, order: int, *, extra: int = 2) -> skfem.CellBasis:
    """A scalar Lagrange basis with quadrature exact to degree 2*order + extra per direction."""
    check_mesh(mesh)
    return skfem.Basis(mesh, element_for(mesh, order), intorder=2 * order + extra)


def measure_weight(x: np.ndarray, geometry: str) -> np.ndarray | float:
    """The measure's weight at quadrature points ``x`` (scikit-fem layout (dim, e, q)):
    r = x[0] for axisymmetric problems, 1 otherwise."""
    check_geometry(geometry)
    return x[0] if geometry == "axisymmetric" else 1.0


def mesh_size(mesh) -> float:
    """The largest element diameter (for intervals, the largest element length)."""
    p, t = mesh.p, mesh.t
    h = 0.0
    for i in range(t.shape[0]):
        for j in range(i + 1, t.shape[0]):
            h = max(h, float(np.max(np.linalg.norm(p[:, t[i]] - p[:, t[j]], axis=0))))
    return h


def scalar_errors(basis, u_h: np.ndarray, exact, grad_exact, geometry: str) -> dict[str, float]:
    """L2 and H1-seminorm errors of ``u_h`` against ``exact(x)`` and ``grad_exact(x)``
    (callables on scikit-fem-layout points, ``grad_exact`` returning (dim, e, q))."""
    from skfem import Functional

    @Functional
    def l2(w):
        return (w["uh"] - exact(w.x)) ** 2 * measure_weight(w.x, geometry)

    @Functional
    def h1(w):
        d = w["uh"].grad - grad_exact(w.x)
        return np.einsum("i...,i...->...", d, d) * measure_weight(w.x, geometry)

    uh = basis.interpolate(u_h)
    return {"L2": float(np.sqrt(l2.assemble(basis, uh=uh))),
            "H1": float(np.sqrt(h1.assemble(basis, uh=uh)))}
