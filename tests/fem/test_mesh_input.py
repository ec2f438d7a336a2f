"""Mesh constructors reject empty meshes, non-positive sizes and non-integer counts, naming
the argument (a negative length used to build a mesh that assembled and solved)."""

from __future__ import annotations

import re

import numpy as np
import pytest
import skfem

from reference.fem import meshes, spaces

BAD = [
    (spaces.interval_mesh, dict(n=4, length=-1.0), "'length'"),
    (spaces.interval_mesh, dict(n=4, length=0.0), "'length'"),
    (spaces.interval_mesh, dict(n=2.5), "'n'"),
    (spaces.interval_mesh, dict(n=3.0), "'n'"),
    (spaces.interval_mesh, dict(n=0), "'n'"),
    (spaces.interval_mesh, dict(n=4, start=np.inf), "'start'"),
    (spaces.rectangle_mesh, dict(nx=2, ny=2, lx=-1.0), "'lx'"),
    (spaces.rectangle_mesh, dict(nx=2, ny=2, ly=0.0), "'ly'"),
    (spaces.rectangle_mesh, dict(nx=2.5, ny=2), "'nx'"),
    (spaces.rectangle_mesh, dict(nx=2, ny=2, x0=np.nan), "'x0'"),
    (spaces.box_mesh, dict(n=2, lengths=(1.0, -1.0, 1.0)), "'lengths[1]'"),
    (spaces.box_mesh, dict(n=2, lengths=(1.0, 1.0)), "'lengths'"),
    (spaces.box_mesh, dict(n=(2, 2)), "'n'"),
    (spaces.box_mesh, dict(n=(2, 0, 2)), "'n[1]'"),
    (spaces.box_mesh, dict(n=2.0), "'n'"),
    (spaces.box_mesh, dict(n=True), "'n'"),
    (spaces.box_mesh, dict(n=2, origin=(0.0, 0.0)), "'origin'"),
    (meshes.axisymmetric_mesh, dict(nr=2, nz=2, radius=-1.0), "'radius'"),
    (meshes.axisymmetric_mesh, dict(nr=True, nz=2), "'nr'"),
    (meshes.cylinder_mesh, dict(length=-1.0), "'length'"),
    (meshes.cylinder_mesh, dict(area=0.0), "'area'"),
    (meshes.cylinder_mesh, dict(n_axial=2.0), "'n_axial'"),
    (meshes.cylinder_mesh, dict(n_axial=True), "'n_axial'"),
    (meshes.disc_mesh, dict(radius="1", n_radial=2), "'radius'"),
    (meshes.disc_mesh, dict(radius=1.0, n_radial=2, core_fraction=np.nan), "'core_fraction'"),
    (meshes.cylinder_level, dict(level=1.0), "'level'"),
]


@pytest.mark.parametrize("make, kwargs, name", BAD,
                         ids=[f"{m.__name__}-{sorted(k.items())}" for m, k, _ in BAD])
def test_bad_mesh_argument_is_named(make, kwargs, name):
    with pytest.raises(ValueError, match=re.escape(name)):
        make(**kwargs)


def test_valid_arguments_still_build_the_same_meshes():
    """Control: numpy integer and float scalars are counts and lengths like Python ones."""
    a = spaces.interval_mesh(np.int64(4), length=np.float64(2.0), start=-1.0)
    assert np.array_equal(a.p, spaces.interval_mesh(4, 2.0, -1.0).p)
    assert a.p.min() == -1.0 and a.p.max() == 1.0
    b = spaces.box_mesh(np.array([1, 2, 3]), lengths=[1.0, 2.0, 3.0])
    assert b.t.shape[1] == 6 and np.allclose(b.p.max(axis=1), [1.0, 2.0, 3.0])
    assert spaces.rectangle_mesh(2, 3, lx=0.5).t.shape[1] == 6
    assert meshes.cylinder_mesh(n_radial=np.int64(2), n_axial=2).t.shape[1] == 24


def test_empty_mesh_is_named_not_a_numpy_reduction_error():
    from reference.mechanics import TissueModel, WLCCollagen
    from reference.mechanics.solver import MechanicsProblem, MechanicsSolver

    empty = skfem.MeshQuad(np.zeros((2, 0)), np.zeros((4, 0), dtype=np.int64))
    with pytest.raises(ValueError, match="'mesh' is empty: 0 vertices, 0 elements"):
        spaces.scalar_basis(empty, 1)
    with pytest.raises(ValueError, match="'mesh' is empty"):
        MechanicsSolver(MechanicsProblem(mesh=empty, geometry="axisymmetric", order=1,
                                         model=TissueModel(WLCCollagen(), fluid="none"),
                                         fields=dict(rho0_c=500.0)))
    spaces.scalar_basis(spaces.rectangle_mesh(1, 1), 1)          # control: one element
