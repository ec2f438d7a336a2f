"""The collagen network law ``(wlcmeq)``: stress-free reference, derivatives, invariance,
locking, small-strain moduli and the concentration scaling (register R1, R2, R20).

Every property check is a function of a law; each is also run on a deliberately wrong law
(a negative control) and must reject it.
"""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import assume, find, given
from hypothesis import strategies as st
from hypothesis.extra.numpy import arrays
from scipy.optimize import brentq

from reference.collagen import (
    WormLikeChainNetwork,
    collagen_cauchy,
    collagen_energy,
    collagen_first_piola,
    collagen_growth_ratio,
    collagen_mass_specific_energy,
    collagen_tangent,
)
from reference.parameters import TENDON
from reference.tensor import rotation

from ..strategies import chain_ratio, rotations, wide_deformations

NETWORK = WormLikeChainNetwork()
PRINTED = WormLikeChainNetwork(reference_coefficient="printed")
GAMMA = TENDON.gamma

# ---------------------------------------------------------------- strategies

_perturbation = arrays(np.float64, (3, 3), elements=st.floats(-0.15, 0.15))
def _admissible(F, axes=None, margin=0.95):
    """det F > 0.3 and r < margin L: away from collapse and from locking."""
    return np.linalg.det(F) > 0.3 and chain_ratio(F, axes) < margin


@st.composite
def deformations(draw, margin=0.95):
    """F = R (1 + H), |H_ij| <= 0.15, R any rotation: finite rotations are part of every
    sample (the derivative, objectivity and growth checks must hold away from R = 1)."""
    F = draw(rotations()) @ (np.eye(3) + draw(_perturbation))
    assume(_admissible(F, margin=margin))
    return F


@st.composite
def near_locking(draw, lo=0.95, hi=0.995):
    """F = R (1 + H) diag(1, 1, s), |H_ij| <= 0.05, with s chosen so that r/L is drawn from
    [lo, hi]: the region where the chain term's derivatives grow like (1 - r/L)^-3."""
    F0 = np.eye(3) + draw(arrays(np.float64, (3, 3), elements=st.floats(-0.05, 0.05)))
    target = draw(st.floats(lo, hi)) * TENDON.L
    C0 = F0.T @ F0
    a, b, c = TENDON.a, TENDON.b, TENDON.c
    s2 = (4 * target**2 - a**2 * C0[0, 0] - b**2 * C0[1, 1]) / (c**2 * C0[2, 2])
    assume(s2 > 0.25)
    F = draw(rotations()) @ F0 @ np.diag([1.0, 1.0, math.sqrt(s2)])
    assume(np.linalg.det(F) > 0.3)
    return F


# ---------------------------------------------------------------- derivative checks

FD_STEP = 1e-6
# Central differences with h = 1e-6 on W ~ 1e3 Pa: truncation h^2 W'''/6 and round-off
# eps |W| / h are both below 1e-8 of max|P| for r <= 0.95 L (measured: 1e-10 relative).
# 1e-7 of the stress scale leaves margin; a wrong term changes P by >= 10 Pa, 1e-3 relative.
FD_RTOL = 1e-7


def _fd_first_piola(energy, F):
    P = np.zeros((3, 3))
    for k in range(3):
        for L in range(3):
            E = np.zeros((3, 3))
            E[k, L] = FD_STEP
            P[k, L] = (energy(F + E) - energy(F - E)) / (2 * FD_STEP)
    return P


def _fd_tangent(first_piola, F):
    A = np.zeros((3, 3, 3, 3))
    for k in range(3):
        for L in range(3):
            E = np.zeros((3, 3))
            E[k, L] = FD_STEP
            A[:, :, k, L] = (first_piola(F + E) - first_piola(F - E)) / (2 * FD_STEP)
    return A


def stress_matches_energy(energy, first_piola, F) -> bool:
    P = first_piola(F)
    scale = max(np.abs(P).max(), GAMMA)
    return np.abs(P - _fd_first_piola(energy, F)).max() <= FD_RTOL * scale


def tangent_matches_stress(first_piola, tangent, F) -> bool:
    A = tangent(F)
    scale = max(np.abs(A).max(), GAMMA)
    return np.abs(A - _fd_tangent(first_piola, F)).max() <= FD_RTOL * scale


class _FlippedLogStress(WormLikeChainNetwork):
    """Wrong law: the log term of S with the wrong sign."""

    def second_piola(self, Fe, axes=None):
        _C, _J, lam2, M, _r = self._invariants(Fe, axes)
        wrong = 2 * self.log_coefficient * np.einsum("I,...Ijk->...jk",
                                                     self.cell**2 / lam2, M)
        return super().second_piola(Fe, axes) + wrong


class _FlippedGeometricTangent(WormLikeChainNetwork):
    """Wrong tangent: the geometric term delta_ik S_JL with the wrong sign."""

    def tangent(self, Fe, axes=None):
        S = self.second_piola(Fe, axes)
        return super().tangent(Fe, axes) - 2 * np.einsum("ik,...JL->...iJkL", np.eye(3), S)


@given(F=deformations(), Q=rotations())
@pytest.mark.parametrize("net", [NETWORK, PRINTED], ids=["stress-free", "printed"])
def test_first_piola_is_the_derivative_of_the_energy(net, F, Q):
    axes = Q  # rows of a rotation are an orthonormal unit-cell basis
    assume(_admissible(F, axes))
    assert stress_matches_energy(lambda G: net.energy(G, axes),
                                 lambda G: net.first_piola(G, axes), F)


@given(F=deformations(), Q=rotations())
@pytest.mark.parametrize("net", [NETWORK, PRINTED], ids=["stress-free", "printed"])
def test_tangent_is_the_derivative_of_the_stress(net, F, Q):
    axes = Q
    assume(_admissible(F, axes))
    assert tangent_matches_stress(lambda G: net.first_piola(G, axes),
                                  lambda G: net.tangent(G, axes), F)


@pytest.mark.parametrize("r_over_L", [0.99, 0.995])
@pytest.mark.parametrize("net", [NETWORK, PRINTED], ids=["stress-free", "printed"])
def test_derivatives_hold_near_locking_and_in_strong_compression(net, r_over_L):
    # hard cases: the chain term's derivatives grow like (1 - r/L)^-3 and the FD truncation
    # (h^2/6 times the third derivative) with them: measured 1.5e-8 relative at r/L = 0.995
    # (inside FD_RTOL = 1e-7; at 0.999 it is 4e-7, the differences' error, not the law's),
    # 1e-10 at J = 0.3. Axial stretch to r = r_over_L * L with a small shear, rotated.
    a, b, c, L = TENDON.a, TENDON.b, TENDON.c, TENDON.L
    lam = math.sqrt((4 * (r_over_L * L) ** 2 - a**2 - b**2) / c**2)
    F = rotation(np.array([0.3, -0.5, 1.0]), 0.4) @ np.array(
        [[1.0, 0.01, 0.0], [0.0, 1.0, 0.0], [0.0, 0.0, lam]])
    assert net.chain_length(F) / L == pytest.approx(r_over_L, abs=2e-4)
    compressed = np.cbrt(0.3) * np.eye(3) + np.diag([0.01, -0.02, 0.0])
    for G in (F, compressed):
        assert stress_matches_energy(net.energy, net.first_piola, G)
        assert tangent_matches_stress(net.first_piola, net.tangent, G)


@given(F=near_locking())
def test_derivatives_hold_near_locking(F):
    # r/L in [0.95, 0.995]: FD truncation measured <= 1.5e-8 relative at 0.995 (see above),
    # inside FD_RTOL = 1e-7
    r_over_L = NETWORK.chain_length(F) / TENDON.L
    assert 0.95 - 1e-12 <= r_over_L <= 0.995 + 1e-12   # the strategy reaches the region
    assert stress_matches_energy(NETWORK.energy, NETWORK.first_piola, F)
    assert tangent_matches_stress(NETWORK.first_piola, NETWORK.tangent, F)


def test_derivative_checks_reject_wrong_laws():
    # negative controls: a flipped log term in the stress, a flipped geometric tangent term
    F = np.array([[1.05, 0.04, -0.02], [0.01, 0.97, 0.03], [-0.03, 0.02, 1.08]])
    good, bad_s, bad_a = NETWORK, _FlippedLogStress(), _FlippedGeometricTangent()
    assert stress_matches_energy(good.energy, good.first_piola, F)
    assert not stress_matches_energy(bad_s.energy, bad_s.first_piola, F)
    assert tangent_matches_stress(good.first_piola, good.tangent, F)
    assert not tangent_matches_stress(bad_a.first_piola, bad_a.tangent, F)


# ---------------------------------------------------------------- reference state (R1)

# S at F = 1 is a sum of terms ~ gamma = 1e3 Pa cancelling; 1e-9 Pa is round-off with margin.
STRESS_FREE_ATOL = 1e-9


def is_stress_free(net, F=None) -> bool:
    F = np.eye(3) if F is None else F
    return np.abs(net.first_piola(F)).max() <= STRESS_FREE_ATOL


def test_reference_state_is_stress_free_with_the_derived_coefficient():
    assert is_stress_free(NETWORK)
    # the coefficient is W_chain'(r0) / (4 r0), and W_chain' matches a difference of W_chain
    r0, h = NETWORK.r0, 1e-6
    dW = (NETWORK.chain_energy(r0 + h) - NETWORK.chain_energy(r0 - h)) / (2 * h)
    assert NETWORK.stress_free_log_coefficient == pytest.approx(dW / (4 * r0), rel=1e-8)


def test_printed_coefficient_leaves_a_reference_stress():
    # negative control for the stress-free check, and the evidence of register R1
    assert not is_stress_free(PRINTED)
    P0 = PRINTED.reference_stress
    print("printed reference stress at F = 1 (Pa):\n", P0)
    # S(1) = sum_I a_I^2 (kappa_0 - kappa_printed) N_I (x) N_I: diagonal along the cell
    # axes, tensile, ratio c^2 / a^2 between the axial and lateral components
    assert np.allclose(P0 - np.diag(np.diag(P0)), 0.0, atol=STRESS_FREE_ATOL)
    assert (np.diag(P0) > 0).all()
    assert P0[2, 2] / P0[0, 0] == pytest.approx(TENDON.c**2 / TENDON.a**2, rel=1e-12)
    # the printed coefficient's argument sqrt(2A/L) exceeds 1 (a chain longer than L),
    # while the actual reference chain is shorter than L
    assert math.sqrt(2 * TENDON.A / TENDON.L) > 1 > NETWORK.r0 / TENDON.L


def test_bulk_pair_is_stress_free_only_if_one_colon_C_minus_one_is_trace():
    # (gamma/beta)(J^(-2 beta) - 1) + gamma 1:(C - 1): its slope at F = 1 vanishes when
    # 1:(C - 1) = tr C - 3 = delta_IJ (C_IJ - delta_IJ). Negative control: the reading
    # 1:E with E = (C - 1)/2 (Green strain) leaves a stress.
    p = TENDON

    def bulk(F, trace_factor):
        C = F.T @ F
        return (p.gamma / p.beta * (np.linalg.det(F) ** (-2 * p.beta) - 1)
                + p.gamma * trace_factor * (np.trace(C) - 3))

    one = np.eye(3)
    # slope ~ gamma (1e3 Pa); central difference of a 1e3 Pa function, h=1e-6: 1e-6 Pa noise
    assert np.abs(_fd_first_piola(lambda F: bulk(F, 1.0), one)).max() < 1e-5
    assert np.abs(_fd_first_piola(lambda F: bulk(F, 0.5), one)).max() > 100.0


def test_log_coefficient_is_invariant_under_a_change_of_length_unit():
    # A, L, a, b, c are "in one common length unit": measuring all of them in a unit ten
    # times smaller must not change W. It does not for the derived coefficient (kappa ~ 1/len^2,
    # Z ~ len^2); the printed coefficient is dimensionless and fails (evidence for R1).
    F = np.array([[1.04, 0.02, 0.0], [0.0, 0.98, 0.01], [0.03, 0.0, 1.06]])
    s = 10.0
    scaled = TENDON.replace(A=s * TENDON.A, L=s * TENDON.L, a=s * TENDON.a, b=s * TENDON.b,
                            c=s * TENDON.c)

    def unit_invariant(coefficient):
        W1 = WormLikeChainNetwork(TENDON, reference_coefficient=coefficient).energy(F)
        W2 = WormLikeChainNetwork(scaled, reference_coefficient=coefficient).energy(F)
        return abs(W2 - W1) <= 1e-9 * abs(W1)   # round-off of ~1e3 Pa terms

    assert unit_invariant("stress-free")
    assert not unit_invariant("printed")


# ---------------------------------------------------------------- reference energy (R21)

def test_printed_energy_is_not_zero_at_the_reference_state():
    # W(1) = W_chain(r0): the bulk and log terms vanish at F = 1, the chain term does not
    W1 = NETWORK.energy(np.eye(3))
    print("W(F = 1) =", W1, "Pa")
    assert W1 == pytest.approx(NETWORK.chain_energy(NETWORK.r0), rel=1e-14)
    assert W1 > 1.0
    assert NETWORK.strain_energy(np.eye(3)) == 0.0


def has_nonnegative_strain_energy(net, F) -> bool:
    return bool(net.strain_energy(F) >= -1e-9 * GAMMA)   # round-off of 1e3 Pa terms


@given(F=deformations())
def test_strain_energy_is_nonnegative_near_the_stress_free_state(F):
    assert has_nonnegative_strain_energy(NETWORK, F)


def test_printed_coefficient_gives_negative_strain_energy():
    # negative control: the printed reference state is under axial tension, so a small
    # axial contraction releases energy, W(F) < W(1)
    F = np.diag([1.0, 1.0, 0.999])
    assert has_nonnegative_strain_energy(NETWORK, F)
    assert not has_nonnegative_strain_energy(PRINTED, F)


@pytest.mark.parametrize("scaling, per_mass", [("mass-specific", 500.0), ("printed", 600.0)])
def test_mass_specific_energy(scaling, per_mass):
    # psi^c = rho0^c psi^c / rho0^c: W / rho0^c_ini (mass-specific) or W / rho0^c (printed)
    Fe = np.diag([0.98, 0.99, 1.05])
    F = np.cbrt(1.2) * Fe
    kw = {"rho0_c": 600.0, "rho0_c_ini": 500.0, "scaling": scaling}
    psi = collagen_mass_specific_energy(NETWORK, F, **kw)
    psi_abs = collagen_mass_specific_energy(NETWORK, F, relative=False, **kw)
    assert psi == pytest.approx(NETWORK.strain_energy(Fe) / per_mass, rel=1e-12)
    assert psi_abs == pytest.approx(NETWORK.energy(Fe) / per_mass, rel=1e-12)
    assert psi_abs == pytest.approx(collagen_energy(NETWORK, F, **kw) / 600.0, rel=1e-12)


# ---------------------------------------------------------------- invariance

# W ~ 1e3-1e4 Pa, P ~ 1e4 Pa; a rotation costs a few ulps per product: 1e-9 relative to
# the larger of the value and gamma (W and P vanish at F = 1, their round-off does not).
INV_RTOL = 1e-9


def _close(x, y) -> bool:
    return np.abs(np.asarray(x) - y).max() <= INV_RTOL * max(np.abs(y).max(), GAMMA)


def is_objective(net, F, Q) -> bool:
    W, P = net.energy(F), net.first_piola(F)
    return _close(net.energy(Q @ F), W) and _close(net.first_piola(Q @ F), Q @ P)


class _NonObjective(WormLikeChainNetwork):
    """Wrong law: l_3^2 = F_33^2 instead of (F^T F)_33."""

    def _invariants(self, Fe, axes):
        C, J, lam2, M, r = super()._invariants(Fe, axes)
        lam2 = lam2.copy()
        lam2[..., 2] = np.asarray(Fe)[..., 2, 2] ** 2
        r = 0.5 * np.sqrt(np.einsum("I,...I->...", self.cell**2, lam2))
        return C, J, lam2, M, r


@given(F=deformations(), Q=rotations())
def test_energy_and_stress_are_objective(F, Q):
    assert is_objective(NETWORK, F, Q)


@given(F=wide_deformations(), Q=rotations())
def test_energy_and_stress_are_objective_from_compression_to_locking(F, Q):
    """Any rotation, principal stretches with r/L from 0.3 (J ~ 0.04) to 0.995."""
    assert 0.3 - 1e-9 <= chain_ratio(F) <= 0.995 + 1e-9
    assert is_objective(NETWORK, F, Q)


@given(F=wide_deformations())
@pytest.mark.parametrize("net", [NETWORK, PRINTED], ids=["stress-free", "printed"])
def test_derivatives_hold_from_compression_to_locking(net, F):
    """Stress = dW/dF and tangent = dP/dF by central differences over the whole range of
    the strategy. FD_RTOL = 1e-7 holds there: the truncation error measured 1.5e-8 of the
    stress scale at r/L = 0.995 and 1e-10 at J = 0.3 (see the hard cases above); the
    checks reject wrong laws (test_derivative_checks_reject_wrong_laws)."""
    assert stress_matches_energy(net.energy, net.first_piola, F)
    assert tangent_matches_stress(net.first_piola, net.tangent, F)


def test_the_wide_strategy_reaches_both_ends():
    """The strategy can produce strong compression and near locking (hypothesis.find
    raises if it cannot), so the properties above are tried there."""
    locked = find(wide_deformations(), lambda F: chain_ratio(F) > 0.99)
    squashed = find(wide_deformations(), lambda F: np.linalg.det(F) < 0.1)
    assert chain_ratio(locked) <= 0.995 + 1e-9 and np.linalg.det(squashed) > 0


@given(F=near_locking(hi=0.9999), Q=rotations())
def test_energy_and_stress_are_objective_near_locking(F, Q):
    assert is_objective(NETWORK, F, Q)


def test_objectivity_check_rejects_a_non_objective_law():
    F = np.array([[1.05, 0.04, -0.02], [0.01, 0.97, 0.03], [-0.03, 0.02, 1.08]])
    Q = rotation(np.array([1.0, 2.0, 0.5]), 0.7)
    assert is_objective(NETWORK, F, Q)
    assert not is_objective(_NonObjective(), F, Q)


def is_symmetric(sigma) -> bool:
    return _close(sigma.T, sigma)


@given(F=deformations(), Q=rotations())
def test_cauchy_stress_is_symmetric(F, Q):
    assume(_admissible(F, Q))
    assert is_symmetric(NETWORK.cauchy(F, Q))


@given(F=wide_deformations(), Q=rotations())
def test_cauchy_stress_is_symmetric_from_compression_to_locking(F, Q):
    assume(chain_ratio(F, Q) < 0.999)        # F is drawn for the basis axes, Q rotates them
    assert is_symmetric(NETWORK.cauchy(F, Q))


def test_symmetry_check_rejects_a_wrong_cauchy_stress():
    # negative control: S C / J (the product in the wrong order) is not symmetric
    F = np.array([[1.05, 0.04, -0.02], [0.01, 0.97, 0.03], [-0.03, 0.02, 1.08]])
    S = NETWORK.second_piola(F)
    assert is_symmetric(NETWORK.cauchy(F))
    assert not is_symmetric(S @ F.T @ F / np.linalg.det(F))


def rotates_with_its_axes(net, F, Q, axes=None) -> bool:
    """Material frame: W(F Q^T, axes Q^T) = W(F, axes) and P(F Q^T, axes Q^T) = P(F, axes) Q^T."""
    axes = np.eye(3) if axes is None else axes
    W, P = net.energy(F, axes), net.first_piola(F, axes)
    W2, P2 = net.energy(F @ Q.T, axes @ Q.T), net.first_piola(F @ Q.T, axes @ Q.T)
    return _close(W2, W) and _close(P2, P @ Q.T)


class _IgnoresAxes(WormLikeChainNetwork):
    """Wrong law: always measures stretches along the Cartesian basis."""

    def _invariants(self, Fe, axes):
        return super()._invariants(Fe, None)


@given(F=deformations(), Q=rotations())
def test_energy_rotates_with_the_unit_cell(F, Q):
    assume(_admissible(F @ Q.T, Q.T))
    assert rotates_with_its_axes(NETWORK, F, Q)


def test_unit_cell_check_rejects_a_law_that_ignores_the_axes():
    F = np.array([[1.05, 0.04, -0.02], [0.01, 0.97, 0.03], [-0.03, 0.02, 1.08]])
    Q = rotation(np.array([1.0, 2.0, 0.5]), 0.7)
    assert rotates_with_its_axes(NETWORK, F, Q)
    assert not rotates_with_its_axes(_IgnoresAxes(), F, Q)


def _symmetric_under(net, F, Q) -> bool:
    return _close(net.energy(F @ Q.T), net.energy(F))


def test_material_symmetry_group_is_tetragonal_about_the_tendon_axis():
    # fixed axes, a = b: invariant under quarter turns about N_3, half turns about N_1, N_2
    # and about N_1 + N_2 (which swaps N_1, N_2: allowed as a = b); not under a 45-degree turn
    # about N_3 nor a quarter turn about N_1 (register R20). (Reflections would make
    # det(F Q^T) < 0, outside the law's domain.)
    F = np.array([[1.05, 0.04, -0.02], [0.01, 0.97, 0.03], [-0.03, 0.02, 1.08]])
    ez, ex = np.array([0.0, 0.0, 1.0]), np.array([1.0, 0.0, 0.0])
    for Q in (rotation(ez, math.pi / 2), rotation(ez, math.pi), rotation(ex, math.pi),
              rotation(np.array([0.0, 1.0, 0.0]), math.pi),
              rotation(np.array([1.0, 1.0, 0.0]), math.pi)):
        assert _symmetric_under(NETWORK, F, Q)
    assert not _symmetric_under(NETWORK, F, rotation(ez, math.pi / 4))
    assert not _symmetric_under(NETWORK, F, rotation(ex, math.pi / 2))


def test_equal_cell_sides_with_fixed_axes_are_not_isotropic():
    # the paper: "isotropic only if a = b = c". With fixed axes N_I and a = b = c the log term
    # a^2/2 ln(C_11 C_22 C_33) still depends on the orientation (register R20); it becomes
    # a^2 ln J (isotropic) only if l_I are the principal stretches.
    cubic = WormLikeChainNetwork(TENDON.replace(a=2.0, b=2.0, c=2.0))
    F = np.diag([1.1, 1.0, 0.95])
    Q = rotation(np.array([1.0, 1.0, 1.0]), 0.6)
    dW = cubic.energy(F @ Q.T) - cubic.energy(F)
    print("a = b = c = 2, fixed axes: W(F Q^T) - W(F) =", dW, "Pa")
    assert not _symmetric_under(cubic, F, Q)
    assert _symmetric_under(cubic, F, rotation(np.array([0.0, 0.0, 1.0]), math.pi / 2))


# ---------------------------------------------------------------- locking and bad input

def test_locked_chain_raises_naming_r_L_and_the_batch_index():
    F = np.broadcast_to(np.eye(3), (2, 3, 3, 3)).copy()
    F[1, 0] = np.diag([1.0, 1.0, 1.4])          # r = 2.19 > L = 2.125
    for call in (NETWORK.energy, NETWORK.first_piola, NETWORK.tangent, NETWORK.chain_length):
        with pytest.raises(ValueError, match=r"chain length r = 2\.1.*L = 2\.125.*"
                                             r"batch index \(1, 0\)"):
            call(F)


@pytest.mark.parametrize("which", ["uniaxial_N3", "uniaxial_N1", "equibiaxial_N1N2",
                                   "equibiaxial_N1N3", "volumetric"])
def test_locking_stretches_are_where_the_law_locks(which):
    # the closed-form locking stretches against the law's own r >= L check
    lam = NETWORK.locking_stretches[which]
    stretch = {"uniaxial_N3": lambda s: np.diag([1, 1, s]),
               "uniaxial_N1": lambda s: np.diag([s, 1, 1]),
               "equibiaxial_N1N2": lambda s: np.diag([s, s, 1]),
               "equibiaxial_N1N3": lambda s: np.diag([s, 1, s]),
               "volumetric": lambda s: s * np.eye(3)}[which]
    assert np.isfinite(NETWORK.energy(stretch(lam * (1 - 1e-9))))
    with pytest.raises(ValueError, match="chain length"):
        NETWORK.energy(stretch(lam * (1 + 1e-9)))
    print(which, lam)


@pytest.mark.parametrize("Fe, message", [
    (np.diag([1.0, 1.0, -1.0]), r"J\^e = det Fe must be > 0"),
    (np.zeros((3, 3)), r"J\^e = det Fe must be > 0"),
    (np.full((3, 3), np.nan), r"'Fe' is not finite"),
    (np.eye(2), r"'Fe' must have shape"),
])
def test_bad_deformation_raises(Fe, message):
    with pytest.raises(ValueError, match=message):
        NETWORK.first_piola(Fe)


@pytest.mark.parametrize("r, message", [
    (2.125, r"chain length r = 2\.125 >= contour length L = 2\.125"),
    (np.array([1.9, 3.0]), r"r = 3 >= contour length .* index \(1,\)"),
    (0.0, r"'r' must be finite and > 0"),
    (np.nan, r"'r' must be finite and > 0"),
])
def test_chain_functions_reject_locked_or_invalid_lengths(r, message):
    # beyond r = L the printed chain energy is negative and its derivatives change sign;
    # at r = L it divides by zero: each raises instead of returning a number
    for call in (NETWORK.chain_energy, NETWORK.chain_force, NETWORK.chain_stiffness):
        with pytest.raises(ValueError, match=message):
            call(r)


def test_bad_axes_concentrations_and_options_raise():
    with pytest.raises(ValueError, match="'axes' rows must be orthonormal"):
        NETWORK.energy(np.eye(3), axes=2 * np.eye(3))
    with pytest.raises(ValueError, match="'rho0_c' must be finite and > 0"):
        collagen_first_piola(NETWORK, np.eye(3), rho0_c=-1.0, rho0_c_ini=500.0)
    with pytest.raises(ValueError, match="'rho0_c_ini' must be finite and > 0"):
        collagen_energy(NETWORK, np.eye(3), rho0_c=500.0, rho0_c_ini=np.nan)
    with pytest.raises(ValueError, match="'scaling'"):
        collagen_energy(NETWORK, np.eye(3), rho0_c=500.0, rho0_c_ini=500.0, scaling="x")
    with pytest.raises(ValueError, match="'reference_coefficient'"):
        WormLikeChainNetwork(reference_coefficient="bischoff")


def test_batches_and_broadcast_axes_match_pointwise_calls():
    rng = np.random.default_rng(3)
    F = np.eye(3) + 0.05 * rng.standard_normal((2, 4, 3, 3))
    axes = rotation(rng.standard_normal((4, 3)), rng.uniform(-3, 3, 4))   # one per column
    W, P, A = NETWORK.energy(F, axes), NETWORK.first_piola(F, axes), NETWORK.tangent(F, axes)
    assert W.shape == (2, 4) and P.shape == (2, 4, 3, 3) and A.shape == (2, 4, 3, 3, 3, 3)
    for i in range(2):
        for j in range(4):
            assert W[i, j] == pytest.approx(NETWORK.energy(F[i, j], axes[j]), rel=1e-13)
            assert np.allclose(A[i, j], NETWORK.tangent(F[i, j], axes[j]), rtol=1e-13,
                               atol=0)


# ---------------------------------------------------------------- small-strain moduli

def test_voigt_stiffness_is_the_linearised_stress_response():
    # S(1 + eps) ~ D : eps for a small symmetric strain, each Voigt direction; the quadratic
    # remainder is ~ |eps|^2 * (third derivative ~ 1e5 Pa): 1e-12 relative at eps = 1e-6,
    # round-off 1e-16 * 1e3 / 1e-6 = 1e-7 Pa.
    D = NETWORK.voigt_stiffness
    pairs = ((0, 0), (1, 1), (2, 2), (1, 2), (0, 2), (0, 1))
    eps = 1e-6
    for J, (k, l) in enumerate(pairs):
        E = np.zeros((3, 3))
        E[k, l] = E[l, k] = eps / (1 if k == l else 2)      # engineering shear eps
        S = NETWORK.second_piola(np.eye(3) + E) - NETWORK.second_piola(np.eye(3) - E)
        col = np.array([S[i, j] for (i, j) in pairs]) / (2 * eps)
        assert np.allclose(col, D[:, J], rtol=0, atol=1e-7 * np.abs(D).max())
    print("Voigt stiffness at F = 1 (Pa):\n", D)
    print("Mandel eigenvalues (Pa):", NETWORK.mandel_eigenvalues)
    print("K_Voigt, K_Reuss (Pa):", NETWORK.bulk_modulus_voigt, NETWORK.bulk_modulus_reuss)
    print("kappa_f / K_Voigt:", TENDON.kappa_f / NETWORK.bulk_modulus_voigt)


def test_shear_moduli_come_from_the_bulk_pair_alone():
    # at C = 1 the chain and log terms act only on the normal strains along N_I
    # (M_I (x) M_K), so the shear moduli are 2 gamma; the axial/lateral normal stiffnesses
    # differ (anisotropy from c != a). A law without the trace term would lose them.
    assert np.allclose(NETWORK.shear_moduli, 2 * GAMMA, rtol=1e-12)
    D = NETWORK.voigt_stiffness
    assert D[2, 2] > D[0, 0] == pytest.approx(D[1, 1], rel=1e-12)
    assert NETWORK.bulk_modulus_reuss <= NETWORK.bulk_modulus_voigt


# ---------------------------------------------------------------- concentration (R2)

RATIOS = (1.17, 1.25)   # rho0^c / rho0^c_ini in the swelling example's range 585-626 / 500


@pytest.mark.parametrize("scaling", ["mass-specific", "printed"])
@pytest.mark.parametrize("ratio", RATIOS)
def test_grown_state_is_stress_free(ratio, scaling):
    Fg = np.cbrt(ratio) * np.eye(3)
    for Q in (np.eye(3), rotation(np.array([0.4, -1.0, 0.7]), 2.5)):   # F = Q F^gc
        P = collagen_first_piola(NETWORK, Q @ Fg, rho0_c=500.0 * ratio, rho0_c_ini=500.0,
                                 scaling=scaling)
        assert np.abs(P).max() <= STRESS_FREE_ATOL
    # negative control: the same F without removing growth (F^e = F) is stressed
    assert np.abs(NETWORK.first_piola(Fg)).max() > 1.0


def test_growth_split_agrees_with_kinematics_module():
    kin = pytest.importorskip("reference.kinematics")
    Fg = kin.isotropic_growth(np.array(600.0), np.array(500.0))
    F = np.array([[1.15, 0.02, 0.0], [0.0, 1.05, 0.01], [0.03, 0.0, 1.12]])
    P = collagen_first_piola(NETWORK, F, rho0_c=600.0, rho0_c_ini=500.0)
    expected = 1.2 * NETWORK.first_piola(F @ np.linalg.inv(Fg)) @ np.linalg.inv(Fg).T
    assert np.allclose(P, expected, rtol=1e-12, atol=0)
    assert collagen_growth_ratio(600.0, 500.0) == pytest.approx(np.linalg.det(Fg))


@given(F=deformations())
@pytest.mark.parametrize("scaling", ["mass-specific", "printed"])
def test_collagen_stress_and_tangent_are_derivatives(scaling, F):
    ratio = 1.2
    kw = {"rho0_c": 500.0 * ratio, "rho0_c_ini": 500.0, "scaling": scaling}
    G = F * np.cbrt(ratio)        # same F^e admissibility, grown body
    assert stress_matches_energy(lambda H: collagen_energy(NETWORK, H, **kw),
                                 lambda H: collagen_first_piola(NETWORK, H, **kw), G)
    assert tangent_matches_stress(lambda H: collagen_first_piola(NETWORK, H, **kw),
                                  lambda H: collagen_tangent(NETWORK, H, **kw), G)


def test_derivative_check_rejects_the_stress_conjugate_to_Fe():
    # negative control (and R2 evidence): the printed P^c = rho0^c d psi^c / dF^e, used as
    # the stress w.r.t. the total F (without F^gc^-T), is not d(rho0^c psi^c)/dF; it is
    # larger by g = (rho0^c/rho0^c_ini)^(1/3) (1.2^(1/3) = 1.0627 here)
    ratio = 1.2
    kw = {"rho0_c": 500.0 * ratio, "rho0_c_ini": 500.0}
    F = np.cbrt(ratio) * np.array([[1.05, 0.04, -0.02], [0.01, 0.97, 0.03], [-0.03, 0.02, 1.08]])

    def conjugate_to_Fe(H):
        return ratio * NETWORK.first_piola(H / np.cbrt(ratio))
    energy = lambda H: collagen_energy(NETWORK, H, **kw)
    assert stress_matches_energy(energy, lambda H: collagen_first_piola(NETWORK, H, **kw), F)
    assert not stress_matches_energy(energy, conjugate_to_Fe, F)
    P, P_e = collagen_first_piola(NETWORK, F, **kw), conjugate_to_Fe(F)
    assert np.allclose(P_e, np.cbrt(ratio) * P, rtol=1e-13, atol=0)


def cauchy_unchanged_by_growth(scaling, Fe, ratio) -> bool:
    F = Fe * np.cbrt(ratio)
    s_grown = collagen_cauchy(NETWORK, F, rho0_c=500.0 * ratio, rho0_c_ini=500.0,
                              scaling=scaling)
    s = NETWORK.cauchy(Fe)
    return _close(s_grown, s)


@given(Fe=deformations())
def test_cauchy_stress_as_a_function_of_Fe_is_unchanged_by_growth(Fe):
    assume(np.abs(NETWORK.cauchy(Fe)).max() > 1.0)
    for ratio in RATIOS:
        assert cauchy_unchanged_by_growth("mass-specific", Fe, ratio)


def test_printed_scaling_changes_the_cauchy_stress_with_growth():
    # negative control: without the mass factor sigma^c(F^e) drops by rho0^c/rho0^c_ini
    Fe = np.diag([0.98, 0.98, 1.1])
    assert not cauchy_unchanged_by_growth("printed", Fe, RATIOS[0])


def _uniaxial_nominal_stress(stretch, ratio, scaling):
    """P^c_33 (force per original, ungrown area) in uniaxial tension along N_3.

    The specimen is the grown, stress-free body F^gc; it is stretched by ``stretch``
    relative to its own unloaded length, laterally traction free (P_11 = P_22 = 0,
    transverse symmetry a = b gives F^e = diag(mu, mu, stretch)).
    """
    g = np.cbrt(ratio)
    kw = {"rho0_c": 500.0 * ratio, "rho0_c_ini": 500.0, "scaling": scaling}

    def F(mu):
        return g * np.diag([mu, mu, stretch])

    def lateral(mu):
        return collagen_first_piola(NETWORK, F(mu), **kw)[0, 0]

    a, c, L = TENDON.a, TENDON.c, TENDON.L
    mu_lock = math.sqrt((4 * L**2 - c**2 * stretch**2) / (2 * a**2))
    mu = brentq(lateral, 0.5, min(1.2, 0.999 * mu_lock), xtol=1e-14)
    return collagen_first_piola(NETWORK, F(mu), **kw)[2, 2]


def grown_tissue_is_stiffer(scaling, ratio=RATIOS[1]) -> bool:
    """Nominal force per original area at the same stretch relative to the unloaded specimen
    is larger after growth, at every stretch of a tension test up to 20 %."""
    stretches = np.linspace(1.02, 1.2, 10)
    before = np.array([_uniaxial_nominal_stress(s, 1.0, scaling) for s in stretches])
    after = np.array([_uniaxial_nominal_stress(s, ratio, scaling) for s in stretches])
    return bool((before > 0).all() and (after > before).all())


def test_grown_tissue_is_stiffer_with_mass_specific_scaling():
    assert grown_tissue_is_stiffer("mass-specific")
    # the measure scales exactly as (rho0^c/rho0^c_ini)^(2/3): the grown cross-section
    ratio = RATIOS[1]
    P0, P1 = (_uniaxial_nominal_stress(1.1, r, "mass-specific") for r in (1.0, ratio))
    print("P_33 at stretch 1.1, before / after growth (Pa):", P0, P1, "ratio", P1 / P0)
    assert P1 / P0 == pytest.approx(ratio ** (2 / 3), rel=1e-9)


def test_printed_scaling_makes_the_grown_tissue_softer():
    # negative control (and evidence for R2): without the mass factor the grown tissue
    # carries less force, P1/P0 = (rho0^c/rho0^c_ini)^(-1/3), contradicting the text
    assert not grown_tissue_is_stiffer("printed")
    ratio = RATIOS[1]
    P0, P1 = (_uniaxial_nominal_stress(1.1, r, "printed") for r in (1.0, ratio))
    print("printed scaling, P_33 at stretch 1.1, before / after (Pa):", P0, P1)
    assert P1 / P0 == pytest.approx(ratio ** (-1 / 3), rel=1e-9)
