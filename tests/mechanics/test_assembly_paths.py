"""The fast mechanics assembly (structured kernel, fixed sparsity pattern) equals the
original one (dense B, COO -> CSR) to round-off, with the same CSR structure; the fast
pointwise pieces (the collagen tangent term by term, cofactor inverses, the transposed
outer product) equal their plain numpy forms."""

from __future__ import annotations

import numpy as np
import pytest

from reference.collagen import WormLikeChainNetwork, _inverse_symmetric, _swap_outer
from reference.mechanics.solver import MechanicsProblem, MechanicsSolver
from reference.fem.spaces import box_mesh, rectangle_mesh
from reference.mechanics import TissueModel, WLCCollagen
from reference.mechanics.fbar import _inverse_transpose_and_det, _transposed_outer
from reference.parameters import TENDON
from reference.tensor import rotation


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


def _deformations(n: int, seed: int) -> np.ndarray:
    rng = np.random.default_rng(seed)
    return np.eye(3) + 0.08 * rng.standard_normal((n, 3, 3))


@pytest.mark.parametrize("coefficient", ["stress-free", "printed"])
def test_collagen_tangent_equals_the_contraction_with_the_material_tangent(coefficient):
    """A = delta_ik S_JL + Fe_iM Fe_kN CC_MJNL, the definition, for rotated unit cells."""
    net = WormLikeChainNetwork(TENDON, reference_coefficient=coefficient)
    F = _deformations(40, 3)
    rng = np.random.default_rng(4)
    Q = np.stack([rotation(rng.standard_normal(3), rng.uniform(0.0, 3.0)) for _ in F])
    for axes in (None, Q, Q[0]):
        S, CC = net.second_piola(F, axes), net.material_tangent(F, axes)
        A = (np.einsum("ik,...JL->...iJkL", np.eye(3), S)
             + np.einsum("...iM,...kN,...MJNL->...iJkL", F, F, CC))
        assert np.abs(net.tangent(F, axes) - A).max() <= 1e-13 * np.abs(A).max()
    assert net.tangent(F[0], Q).shape == (len(Q), 3, 3, 3, 3)     # axes broadcast over F


def test_cofactor_inverses_and_transposed_outer_product():
    F = _deformations(50, 8)
    m, J = _inverse_transpose_and_det(F)
    assert np.allclose(m, np.swapaxes(np.linalg.inv(F), -1, -2), rtol=0, atol=1e-13)
    assert np.allclose(J, np.linalg.det(F), rtol=1e-14, atol=0)
    C = np.swapaxes(F, -1, -2) @ F
    assert np.allclose(_inverse_symmetric(C), np.linalg.inv(C), rtol=0, atol=1e-12)
    a, b = F.reshape(-1, 9), m.reshape(-1, 9)
    T = np.einsum("...iL,...kJ->...iJkL", F, m).reshape(-1, 9, 9)
    for swap in (_swap_outer, _transposed_outer):
        assert np.array_equal(swap(a, b), T)
