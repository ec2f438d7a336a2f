"""The fast mechanics assembly (structured kernel, fixed sparsity pattern) equals the
original one (dense B, COO -> CSR) to round-off, with the same CSR structure."""

from __future__ import annotations

import numpy as np
import pytest

from reference.fem.mechanics_solver import MechanicsProblem, MechanicsSolver
from reference.fem.spaces import box_mesh, rectangle_mesh
from reference.mechanics import TissueModel, WLCCollagen


def _solver(geometry: str, order: int, formulation: str) -> MechanicsSolver:
    mesh = box_mesh(2) if geometry == "3d" else rectangle_mesh(3, 2, x0=0.5)
    return MechanicsSolver(MechanicsProblem(
        mesh=mesh, geometry=geometry, order=order,
        model=TissueModel(WLCCollagen(), fluid="upper"),
        fields=dict(rho0_c=500.0, rho0_c_ini=480.0, rho0_f=500.0, rho0_f_sat=500.0),
        formulation=formulation))


@pytest.mark.parametrize("geometry", ["3d", "axisymmetric"])
@pytest.mark.parametrize("order,formulation", [(1, "fbar"), (1, "plain"), (2, "fbar")])
def test_structured_pattern_assembly_equals_dense_coo(geometry, order, formulation):
    s = _solver(geometry, order, formulation)
    s.asm.chunk = 3                      # several chunks, the last one partial
    u = 0.01 * np.random.default_rng(11).standard_normal(s.n_dofs)
    R_new, K_new = s.internal_force(u), s.stiffness(u)
    s.asm.kernel, s.asm.sparse_assembly = "dense", "coo"
    R_old, K_old = s.internal_force(u), s.stiffness(u)
    assert np.abs(R_new - R_old).max() <= 1e-13 * np.abs(R_old).max()
    assert abs(K_new - K_old).max() <= 1e-13 * abs(K_old).max()
    assert np.array_equal(K_new.indptr, K_old.indptr)
    assert np.array_equal(K_new.indices, K_old.indices)


def test_unknown_paths_raise():
    s = _solver("3d", 1, "fbar")
    u = np.zeros(s.n_dofs)
    s.asm.sparse_assembly = "dok"
    with pytest.raises(ValueError, match="sparse_assembly"):
        s.stiffness(u)
    s.asm.sparse_assembly, s.asm.kernel = "pattern", "blas"
    with pytest.raises(ValueError, match="kernel"):
        s.stiffness(u)
