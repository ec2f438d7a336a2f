"""Meshes of the engineered tendon: a hexahedral O-grid cylinder and the (r, z) rectangle.

The paper's geometry (section ``numericalimplementation``, figure ``egmesh``) is a cylinder
12 mm long with a 1 mm^2 cross-section (radius R = sqrt(area / pi) = 0.5642 mm), meshed
with hexahedra. Its examples are axisymmetric, so the meridian rectangle
[0, R] x [0, L] in (r, z) is the companion mesh.

The cylinder's cross-section is an O-grid (no element touches the axis with a collapsed
edge, so no element is degenerate):

- a *core*: a (2 m) x (2 m) grid on the logical square (xi, eta) in [-1, 1]^2 mapped by
  ``x = s [(1 - b) (xi, eta) + b sqrt(2) (xi sqrt(1 - eta^2/2), eta sqrt(1 - xi^2/2))]``
  (b = ``core_bulge`` blends the square, b = 0, towards the disc map, b = 1, whose corner
  cells would be flat); s is set so that the core's edge midpoints sit at radius
  ``core_fraction * R``;
- a *ring* of n layers joining each of the 8 m core-boundary nodes straight to a node on
  the circle, the circle nodes spaced at equal angles (the equiangular map
  theta = atan2(tan(pi eta / 4), tan(pi xi / 4)) of the square's boundary).

``n_radial = m + n`` counts the elements from the axis to the lateral surface along a ray
through a core edge midpoint; ``m = max(1, round(core_fraction * n_radial))``. Levels of
refinement double ``n_radial`` and ``n_axial``; every level's nodes are nodes of the next
(the maps are fixed and the logical grids are nested). The lateral surface is the
inscribed polyhedron through the circle nodes, so the volume converges at order 2 in h.

Boundary tags (scikit-fem ``mesh.boundaries``, facet indices): ``bottom`` (z = 0), ``top``
(z = length), ``lateral`` (r = R); for the rectangle also ``axis`` (r = 0). meshio I/O
(VTU and other formats) keeps them through scikit-fem's cell-data encoding.
"""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import skfem
from skfem.io.meshio import from_file, to_file

from reference import validation as check
from reference.parameters import GEOMETRY

#: (n_radial, n_axial) of refinement level 0; level k multiplies both by 2^k.
LEVEL0 = (2, 12)


def _core_map(xi: np.ndarray, eta: np.ndarray, s: float, b: float) -> np.ndarray:
    """The core's map from the logical square [-1, 1]^2 to the plane, shape (2, ...)."""
    sq = np.stack([xi, eta])
    disc = math.sqrt(2.0) * np.stack([xi * np.sqrt(1.0 - 0.5 * eta**2),
                                      eta * np.sqrt(1.0 - 0.5 * xi**2)])
    return s * ((1.0 - b) * sq + b * disc)


def _perimeter(m: int) -> tuple[np.ndarray, np.ndarray]:
    """Logical (i, l) grid indices of the 8 m core-boundary nodes, counter-clockwise from
    (xi, eta) = (1, 0)."""
    n = 2 * m
    idx = []
    # right edge from the midpoint up, top edge leftwards, left edge down, bottom edge right,
    # right edge up to just below the midpoint
    for l in range(m, n):
        idx.append((n, l))
    for i in range(n, 0, -1):
        idx.append((i, n))
    for l in range(n, 0, -1):
        idx.append((0, l))
    for i in range(n):
        idx.append((i, 0))
    for l in range(m):
        idx.append((n, l))
    ij = np.array(idx)
    return ij[:, 0], ij[:, 1]


def disc_mesh(radius: float, n_radial: int, *, core_fraction: float = 0.5,
              core_bulge: float = 0.25) -> skfem.MeshQuad:
    """The O-grid quadrilateral mesh of a disc of ``radius`` (the cylinder's cross-section).

    Parameters
    ----------
    radius : float
        Disc radius, m (> 0).
    n_radial : int
        Elements from the centre to the rim along a core edge-midpoint ray (>= 2).
    core_fraction : float
        Radius of the core's edge midpoints as a fraction of ``radius``, in (0.1, 0.9).
    core_bulge : float
        Blend of the core from a square (0) towards the disc map (1), in [0, 0.6].

    Returns
    -------
    skfem.MeshQuad with (2 m)^2 + 8 m n elements, every element counter-clockwise.
    """
    n_radial = check.count("n_radial", n_radial, minimum=2)
    check.number("radius", radius, positive=True)
    check.number("core_fraction", core_fraction)
    check.number("core_bulge", core_bulge)
    if not 0.1 <= core_fraction <= 0.9:
        raise ValueError(f"core_fraction must be in [0.1, 0.9], got {core_fraction!r}")
    if not 0.0 <= core_bulge <= 0.6:
        raise ValueError(f"core_bulge must be in [0, 0.6], got {core_bulge!r}")
    m = max(1, int(round(core_fraction * n_radial)))
    if m >= n_radial:
        m = n_radial - 1
    n_ring = n_radial - m
    b = core_bulge
    s = core_fraction * radius / ((1.0 - b) + b * math.sqrt(2.0))

    # core nodes: (2m+1)^2, index i + (2m+1) l
    nc = 2 * m + 1
    g = np.linspace(-1.0, 1.0, nc)
    XI, ETA = np.meshgrid(g, g, indexing="xy")          # XI[l, i], ETA[l, i]
    p_core = _core_map(XI.ravel(), ETA.ravel(), s, b)  # index l * nc + i
    core_id = np.arange(nc * nc).reshape(nc, nc)       # core_id[l, i]
    ci, cl = np.meshgrid(np.arange(2 * m), np.arange(2 * m), indexing="xy")
    ci, cl = ci.ravel(), cl.ravel()
    t_core = np.stack([core_id[cl, ci], core_id[cl, ci + 1],
                       core_id[cl + 1, ci + 1], core_id[cl + 1, ci]])

    # ring nodes: layer k = 1..n_ring at perimeter position j = 0..8m-1
    pi_, pl_ = _perimeter(m)
    n_per = 8 * m
    inner = p_core[:, core_id[pl_, pi_]]
    xi_b, eta_b = g[pi_], g[pl_]
    theta = np.arctan2(np.tan(0.25 * np.pi * eta_b), np.tan(0.25 * np.pi * xi_b))
    outer = radius * np.stack([np.cos(theta), np.sin(theta)])
    # snap the circle nodes on the axes exactly (so symmetric meshes stay symmetric)
    outer[np.abs(outer) < 1e-15 * radius] = 0.0
    tk = np.arange(1, n_ring + 1) / n_ring
    p_ring = ((1.0 - tk)[:, None, None] * inner[None] + tk[:, None, None] * outer[None])
    p_ring = p_ring.transpose(1, 0, 2).reshape(2, -1)  # index (k-1) * n_per + j
    ring_id = np.vstack([core_id[pl_, pi_][None, :],
                         nc * nc + np.arange(n_ring * n_per).reshape(n_ring, n_per)])
    jj, kk = np.meshgrid(np.arange(n_per), np.arange(n_ring), indexing="xy")
    jj, kk = jj.ravel(), kk.ravel()
    j1 = (jj + 1) % n_per
    # (radial, tangential) is right-handed: corners (j,k), (j,k+1), (j+1,k+1), (j+1,k)
    t_ring = np.stack([ring_id[kk, jj], ring_id[kk + 1, jj], ring_id[kk + 1, j1],
                       ring_id[kk, j1]])
    p = np.hstack([p_core, p_ring])
    t = np.hstack([t_core, t_ring]).astype(np.int64)
    return skfem.MeshQuad(p, t)


def _extrude(disc: skfem.MeshQuad, z: np.ndarray) -> skfem.MeshHex:
    """Hexahedra from the quadrilaterals of ``disc`` and the layers at heights ``z``."""
    npt = disc.p.shape[1]
    nz = len(z)
    p = np.vstack([np.tile(disc.p, nz), np.repeat(z, npt)[None, :]])
    q00, q10, q11, q01 = disc.t
    layers = []
    for k in range(nz - 1):
        lo, hi = k * npt, (k + 1) * npt
        # scikit-fem's Hex1 vertex order: (0,0,0) (0,0,1) (0,1,0) (1,0,0) (0,1,1) (1,0,1)
        # (1,1,0) (1,1,1) in (xi, eta, zeta)
        layers.append(np.stack([q00 + lo, q00 + hi, q01 + lo, q10 + lo,
                                q01 + hi, q10 + hi, q11 + lo, q11 + hi]))
    return skfem.MeshHex(p, np.hstack(layers).astype(np.int64))


def _tag_facets(mesh, tests: dict) -> dict[str, np.ndarray]:
    """Boundary facets all of whose vertices satisfy ``tests[name](x)``."""
    bf = mesh.boundary_facets()
    xv = mesh.p[:, mesh.facets[:, bf]]  # (dim, nverts, nbf)
    return {name: bf[np.all(test(xv), axis=0)] for name, test in tests.items()}


def cylinder_mesh(length: float = GEOMETRY.length, area: float = GEOMETRY.area,
                  n_radial: int = LEVEL0[0], n_axial: int = LEVEL0[1], *,
                  core_fraction: float = 0.5, core_bulge: float = 0.25) -> skfem.MeshHex:
    """The hexahedral O-grid mesh of the tendon cylinder, axis along z from 0 to ``length``.

    Parameters
    ----------
    length : float
        Cylinder length, m (the paper: 12 mm).
    area : float
        Cross-sectional area of the exact circle, m^2 (the paper: 1 mm^2).
    n_radial, n_axial : int
        Elements from the axis to the lateral surface (>= 2), and along the axis (>= 1).
    core_fraction, core_bulge : float
        Shape of the O-grid core (see :func:`disc_mesh`).

    Returns
    -------
    skfem.MeshHex with boundary tags ``bottom``, ``top``, ``lateral``.
    """
    check.number("length", length, positive=True)
    check.number("area", area, positive=True)
    n_axial = check.count("n_axial", n_axial)
    radius = math.sqrt(area / math.pi)
    disc = disc_mesh(radius, n_radial, core_fraction=core_fraction, core_bulge=core_bulge)
    z = np.linspace(0.0, length, n_axial + 1)
    mesh = _extrude(disc, z)
    tol = 1e-9
    tags = _tag_facets(mesh, {
        "bottom": lambda x: np.abs(x[2]) <= tol * length,
        "top": lambda x: np.abs(x[2] - length) <= tol * length,
        "lateral": lambda x: np.abs(np.hypot(x[0], x[1]) - radius) <= tol * radius,
    })
    return mesh.with_boundaries(tags)


def cylinder_level(level: int, *, length: float = GEOMETRY.length,
                   area: float = GEOMETRY.area, **shape) -> skfem.MeshHex:
    """Refinement ``level`` >= 0 of the cylinder: ``n_radial, n_axial = LEVEL0 * 2**level``.

    Element counts: 144, 1152, 9216, 73728, ... (8x per level).
    """
    level = check.count("level", level, minimum=0)
    return cylinder_mesh(length, area, LEVEL0[0] * 2**level, LEVEL0[1] * 2**level, **shape)


def axisymmetric_mesh(nr: int, nz: int, radius: float = GEOMETRY.radius,
                      length: float = GEOMETRY.length) -> skfem.MeshQuad:
    """The meridian rectangle [0, radius] x [0, length] in (r, z) = (x[0], x[1]).

    ``nr`` by ``nz`` equal quadrilaterals; tags ``axis`` (r = 0), ``lateral`` (r = radius),
    ``bottom`` (z = 0), ``top`` (z = length).
    """
    nr, nz = check.count("nr", nr), check.count("nz", nz)
    for name, v in (("radius", radius), ("length", length)):
        check.number(name, v, positive=True)
    mesh = skfem.MeshQuad.init_tensor(np.linspace(0.0, radius, nr + 1),
                                      np.linspace(0.0, length, nz + 1))
    tol = 1e-9
    tags = _tag_facets(mesh, {
        "axis": lambda x: np.abs(x[0]) <= tol * radius,
        "lateral": lambda x: np.abs(x[0] - radius) <= tol * radius,
        "bottom": lambda x: np.abs(x[1]) <= tol * length,
        "top": lambda x: np.abs(x[1] - length) <= tol * length,
    })
    return mesh.with_boundaries(tags)


def node_nearest(mesh, point) -> int:
    """Index of the mesh vertex nearest ``point`` (e.g. the centre of the bottom face)."""
    point = np.asarray(point, dtype=float).reshape(-1, 1)
    if point.shape[0] != mesh.p.shape[0]:
        raise ValueError(f"point must have {mesh.p.shape[0]} coordinates, got {point.ravel()}")
    return int(np.argmin(np.sum((mesh.p - point) ** 2, axis=0)))


def scaled_jacobians(mesh) -> np.ndarray:
    """Scaled Jacobian at each corner of each hexahedron (or quadrilateral), shape (nel, ncorner).

    At a corner with edge vectors e_1, e_2 (, e_3) along the element's logical directions,
    det[e_1/|e_1|, e_2/|e_2|(, e_3/|e_3|)]: 1 for a right-angled corner, 0 for a degenerate
    one, negative for an inverted one.
    """
    x = mesh.p[:, mesh.t]  # (dim, ncorner, nel)
    if isinstance(mesh, skfem.MeshHex):
        ref = skfem.MeshHex().p  # reference corners (3, 8) in scikit-fem's order
        neighbours = []
        for c in range(8):
            nb = []
            for d in range(3):
                target = ref[:, c].copy()
                target[d] = 1.0 - target[d]
                nb.append(int(np.flatnonzero(np.all(ref.T == target, axis=1))[0]))
            neighbours.append(nb)
    elif isinstance(mesh, skfem.MeshQuad):
        neighbours = [[1, 3], [2, 0], [3, 1], [0, 2]]  # counter-clockwise corners
    else:
        raise ValueError(f"scaled_jacobians needs a MeshHex or MeshQuad, got {type(mesh).__name__}")
    out = np.empty((x.shape[2], len(neighbours)))
    for c, nb in enumerate(neighbours):
        E = np.stack([x[:, k, :] - x[:, c, :] for k in nb], axis=-1)  # (dim, nel, d)
        norm = np.linalg.norm(E, axis=0, keepdims=True)
        collapsed = np.any(norm[0] == 0.0, axis=-1)  # a zero-length edge: degenerate corner
        E = E / np.where(norm == 0.0, 1.0, norm)
        out[:, c] = np.where(collapsed, 0.0, np.linalg.det(np.moveaxis(E, 0, 1)))
    if isinstance(mesh, skfem.MeshHex):
        # scikit-fem's corner triples are not all right-handed in logical (xi, eta, zeta)
        # order; orient each by the reference element's own sign.
        sign = np.array([np.sign(np.linalg.det(np.stack(
            [ref[:, k] - ref[:, c] for k in nb], axis=-1))) for c, nb in enumerate(neighbours)])
        out = out * sign[None, :]
    return out


def mesh_volume(mesh) -> float:
    """The measure of the mesh (volume in 3D, area in 2D): the integral of 1 over its elements.

    Uses the Q1 geometry map with a quadrature exact for its Jacobian.
    """
    elem = skfem.ElementHex1() if isinstance(mesh, skfem.MeshHex) else skfem.ElementQuad1()
    basis = skfem.Basis(mesh, elem, intorder=3)
    return float(np.sum(basis.dx))


def write_mesh(mesh, path: str | Path) -> None:
    """Write ``mesh`` with its boundary tags through meshio (format from the suffix).

    Written to a temporary name and renamed, so a failed write leaves nothing half-done.
    """
    path = Path(path)
    tmp = path.with_name(f".{path.stem}.tmp{path.suffix}")
    try:
        to_file(mesh, tmp)
        tmp.replace(path)
    finally:
        if tmp.exists():
            tmp.unlink()


def read_mesh(path: str | Path):
    """Read a mesh (and its boundary tags) written by :func:`write_mesh`."""
    return from_file(str(path), None)
