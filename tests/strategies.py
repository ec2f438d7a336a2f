"""Hypothesis strategies shared by the property tests: rotations anywhere in SO(3) and
deformation gradients from strong compression to the edge of chain locking.

``wide_deformations()`` draws F = R Q diag(l) Q^T (R, Q any rotations, l principal
stretches) and then scales the stretch U = Q diag(l) Q^T so that the worm-like chain's
end-to-end length r = 1/2 sqrt(a^2 l_1^2 + b^2 l_2^2 + c^2 l_3^2) (``reference.collagen``)
is a drawn fraction of the contour length L: from ``r_lo`` (strong compression: the
reference state is at r0/L = 0.865 for the tendon's cell, r/L = 0.3 is a uniform
compression to 0.35) to ``r_hi`` (0.995: the chain term's derivatives there are ~1e7 times
their reference size). r scales linearly with U, so the target is met exactly.
"""

from __future__ import annotations

import math

import numpy as np
from hypothesis import assume
from hypothesis import strategies as st

from reference.parameters import TENDON

CELL = np.array([TENDON.a, TENDON.b, TENDON.c])
R0_OVER_L = 0.5 * float(np.linalg.norm(CELL)) / TENDON.L      # 0.865


def chain_ratio(F: np.ndarray, axes: np.ndarray | None = None) -> float:
    """r/L of the network's chain for F (axes: rows N_1, N_2, N_3; default the basis)."""
    N = np.eye(3) if axes is None else axes
    lam2 = np.einsum("Ij,jk,Ik->I", N, F.T @ F, N)
    return 0.5 * math.sqrt(float(np.dot(CELL**2, lam2))) / TENDON.L


@st.composite
def rotations(draw) -> np.ndarray:
    """A rotation from a unit quaternion with normally distributed components (uniform on
    SO(3) when the components are; any rotation can be drawn)."""
    q = np.array(draw(st.lists(st.floats(-1.0, 1.0), min_size=4, max_size=4)))
    n = float(np.linalg.norm(q))
    assume(n > 0.1)
    w, x, y, z = q / n
    return np.array([[1 - 2 * (y * y + z * z), 2 * (x * y - z * w), 2 * (x * z + y * w)],
                     [2 * (x * y + z * w), 1 - 2 * (x * x + z * z), 2 * (y * z - x * w)],
                     [2 * (x * z - y * w), 2 * (y * z + x * w), 1 - 2 * (x * x + y * y)]])


@st.composite
def wide_deformations(draw, r_lo: float = 0.3, r_hi: float = 0.995, axes=None,
                      max_anisotropy: float = 3.0) -> np.ndarray:
    """F = R U with r/L(F) drawn from [r_lo, r_hi] (module docstring); the ratio of the
    largest to the smallest principal stretch is at most ``max_anisotropy``."""
    R, Q = draw(rotations()), draw(rotations())
    lam = np.array(draw(st.lists(st.floats(1.0, max_anisotropy), min_size=3, max_size=3)))
    U = Q @ np.diag(lam) @ Q.T
    target = draw(st.floats(r_lo, r_hi))
    U *= target / chain_ratio(U, axes)
    return R @ U

