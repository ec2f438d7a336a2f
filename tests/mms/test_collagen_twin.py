"""The sympy twin ``mms.collagen`` equals the numpy law ``reference.collagen``.

The twin is lambdified once per module (with symbolic unit-cell axes) and compared on random
admissible F^e and random orthonormal axes: energy and first Piola stress, for both log
coefficients; and the growth-scaled collagen stress for both scalings.
"""

from __future__ import annotations

import math

import numpy as np
import pytest
import sympy as sp
from hypothesis import assume, given
from hypothesis import strategies as st
from hypothesis.extra.numpy import arrays

import mms.collagen as twin
from reference.collagen import WormLikeChainNetwork, collagen_first_piola
from reference.parameters import TENDON
from reference.tensor import rotation

from ..strategies import chain_ratio, wide_deformations
from ..strategies import rotations as wide_rotations

FE = sp.Matrix(3, 3, lambda i, j: sp.Symbol(f"F{i}{j}", real=True))
AX = sp.Matrix(3, 3, lambda i, j: sp.Symbol(f"N{i}{j}", real=True))
SYMBOLS = list(FE) + list(AX)


def _lambdify(expr):
    return sp.lambdify(SYMBOLS, expr, modules="numpy", cse=True)


COEFFICIENTS = ("stress-free", "printed")
W_TWIN = {k: _lambdify(twin.energy(FE, AX, TENDON, k)) for k in COEFFICIENTS}
P_TWIN = {k: _lambdify(twin.first_piola(FE, AX, TENDON, k)) for k in COEFFICIENTS}
LAW = {k: WormLikeChainNetwork(TENDON, reference_coefficient=k) for k in COEFFICIENTS}

# Both sides evaluate the same closed forms in double precision in a different order; the
# terms are ~1e3 Pa and cancel to W ~ 0 near F = 1, so compare with 1e-9 of max(value, gamma).
RTOL = 1e-9


def _agree(x, y) -> bool:
    return np.abs(np.asarray(x, dtype=float) - y).max() <= RTOL * max(np.abs(y).max(),
                                                                     TENDON.gamma)


@st.composite
def states(draw):
    F = np.eye(3) + draw(arrays(np.float64, (3, 3), elements=st.floats(-0.15, 0.15)))
    axis = draw(arrays(np.float64, (3,), elements=st.floats(-1, 1)))
    assume(np.linalg.norm(axis) > 0.1)
    Q = rotation(axis, draw(st.floats(-math.pi, math.pi)))
    assume(np.linalg.det(F) > 0.3)
    lam2 = np.einsum("Ij,jk,Ik->I", Q, F.T @ F, Q)
    assume(0.5 * math.sqrt(float(np.dot(LAW["stress-free"].cell ** 2, lam2))) < 0.95 * TENDON.L)
    return F, Q


def _args(F, Q):
    return list(F.ravel()) + list(Q.ravel())


@given(state=states())
@pytest.mark.parametrize("coefficient", COEFFICIENTS)
def test_twin_energy_and_stress_equal_the_numpy_law(coefficient, state):
    F, Q = state
    law = LAW[coefficient]
    assert _agree(W_TWIN[coefficient](*_args(F, Q)), law.energy(F, Q))
    assert _agree(P_TWIN[coefficient](*_args(F, Q)), law.first_piola(F, Q))


@st.composite
def wide_states(draw):
    """F from strong compression (r/L 0.3) to near locking (0.995) for the axes Q, any
    rotations (``tests.strategies``): F is drawn in the cell frame and rotated into the
    frame of the drawn axes, F_Q = Q^T F Q, so that r/L is the drawn one."""
    Q = draw(wide_rotations())
    F = draw(wide_deformations())
    return Q.T @ F @ Q, Q


@given(state=wide_states())
@pytest.mark.parametrize("coefficient", COEFFICIENTS)
def test_twin_equals_the_numpy_law_from_compression_to_locking(coefficient, state):
    """As above over the wide range; near locking the terms grow like (1 - r/L)^-1 and both
    sides lose digits alike, so the same 1e-9 of max(value, gamma) holds (measured)."""
    F, Q = state
    assert 0.3 - 1e-9 <= chain_ratio(F, Q) <= 0.995 + 1e-9
    law = LAW[coefficient]
    assert _agree(W_TWIN[coefficient](*_args(F, Q)), law.energy(F, Q))
    assert _agree(P_TWIN[coefficient](*_args(F, Q)), law.first_piola(F, Q))


def test_twin_comparison_rejects_a_different_law():
    # negative control: the stress-free twin against the printed-coefficient numpy law
    F = np.array([[1.05, 0.04, -0.02], [0.01, 0.97, 0.03], [-0.03, 0.02, 1.08]])
    Q = rotation(np.array([1.0, 2.0, 0.5]), 0.7)
    assert _agree(P_TWIN["stress-free"](*_args(F, Q)), LAW["stress-free"].first_piola(F, Q))
    assert not _agree(P_TWIN["stress-free"](*_args(F, Q)), LAW["printed"].first_piola(F, Q))
    assert not _agree(W_TWIN["stress-free"](*_args(F, Q)), LAW["printed"].energy(F, Q))


def test_twin_log_coefficient_is_rebuilt_symbolically():
    for k in COEFFICIENTS:
        assert float(twin.log_coefficient(TENDON, k)) == pytest.approx(
            LAW[k].log_coefficient, rel=1e-12)


@pytest.mark.parametrize("scaling", ["mass-specific", "printed"])
def test_twin_collagen_stress_with_growth_equals_the_numpy_law(scaling):
    # a manufactured-solution style use: F and rho0^c as expressions of a coordinate X
    X = sp.Symbol("X", real=True)
    F = sp.Matrix([[1 + X / 10, X / 50, 0], [0, 1 - X / 20, X / 40], [X / 30, 0, 1 + X / 8]])
    rho0_c = 500 + 100 * X
    P = twin.collagen_first_piola(F, rho0_c=rho0_c, rho0_c_ini=500, scaling=scaling)
    P_of_X = sp.lambdify(X, P, modules="numpy")
    for x in (0.3, 0.8):
        Fx = np.array(F.subs(X, x), dtype=float)
        expected = collagen_first_piola(LAW["stress-free"], Fx, rho0_c=500 + 100 * x,
                                        rho0_c_ini=500.0, scaling=scaling)
        assert _agree(P_of_X(x), expected)


def test_twin_rejects_bad_options():
    with pytest.raises(ValueError, match="reference_coefficient"):
        twin.energy(sp.eye(3), None, TENDON, "bischoff")
    with pytest.raises(ValueError, match="scaling"):
        twin.collagen_energy(sp.eye(3), rho0_c=1, rho0_c_ini=1, scaling="x")
    with pytest.raises(ValueError, match="3x3"):
        twin.energy(sp.eye(2))


# ---------------------------------------------------------------- tangent and energies

# The tangent twin is built with the Cartesian cell axes (with symbolic axes its second
# derivatives take ~10 s to build; the axes enter A only through l_I, which the energy and
# stress twins above already check for general axes, and the numpy tangent is checked
# against differences of the stress for general axes in tests/reference/test_collagen.py).
A_TWIN = sp.lambdify(list(FE), twin.tangent(FE, None, TENDON, "stress-free"),
                     modules="numpy", cse=True)
# The numpy tangent is assembled from S and CC (terms ~1e4 Pa); the twin is sympy's second
# derivative. Same tolerance as the stress: 1e-9 of max(|A|, gamma).


def _tangent_agrees(tangent_law, F) -> bool:
    return _agree(np.array(A_TWIN(*F.ravel()), dtype=float), tangent_law(F))


@given(state=states())
def test_twin_tangent_equals_the_hand_derived_numpy_tangent(state):
    F, Q = state
    F = Q @ F            # a finite rotation of the sample, Cartesian cell axes
    assume(0.5 * math.sqrt(float(np.dot(LAW["stress-free"].cell ** 2,
                                        np.diag(F.T @ F)))) < 0.95 * TENDON.L)
    assert _tangent_agrees(LAW["stress-free"].tangent, F)


def test_tangent_comparison_rejects_a_tangent_without_its_geometric_term():
    # negative control: dropping delta_ik S_JL (a common slip) is rejected
    F = np.array([[1.05, 0.04, -0.02], [0.01, 0.97, 0.03], [-0.03, 0.02, 1.08]])
    Q = rotation(np.array([1.0, 2.0, 0.5]), 0.7)
    law = LAW["stress-free"]

    def no_geometric(G):
        return law.tangent(G) - np.einsum("ik,JL->iJkL", np.eye(3), law.second_piola(G))
    assert _tangent_agrees(law.tangent, Q @ F)
    assert not _tangent_agrees(no_geometric, Q @ F)


@pytest.mark.parametrize("relative", [True, False])
@pytest.mark.parametrize("scaling", ["mass-specific", "printed"])
def test_twin_mass_specific_energy_equals_the_numpy_law(scaling, relative):
    from reference.collagen import collagen_mass_specific_energy
    X = sp.Symbol("X", real=True)
    F = sp.Matrix([[1 + X / 10, X / 50, 0], [0, 1 - X / 20, X / 40], [X / 30, 0, 1 + X / 8]])
    rho0_c = 500 + 100 * X
    psi = sp.lambdify(X, twin.collagen_mass_specific_energy(
        F, rho0_c=rho0_c, rho0_c_ini=500, scaling=scaling, relative=relative))
    for x in (0.3, 0.8):
        Fx = np.array(F.subs(X, x), dtype=float)
        expected = collagen_mass_specific_energy(LAW["stress-free"], Fx, rho0_c=500 + 100 * x,
                                                 rho0_c_ini=500.0, scaling=scaling,
                                                 relative=relative)
        # J/kg: W ~ 1e1-1e3 Pa over 500-600 kg/m^3; 1e-9 relative to the value or gamma/rho
        assert abs(psi(x) - expected) <= 1e-9 * max(abs(expected), TENDON.gamma / 500.0)
    # the twin's strain energy vanishes at the reference state exactly (sympy)
    assert abs(float(twin.strain_energy(sp.eye(3)))) < 1e-12
