"""Small tensor helpers over batches, tensor axes last.

A second-order tensor is ``(..., 3, 3)``, a fourth-order one ``(..., 3, 3, 3, 3)`` with
index order ``A[..., i, J, k, L] = dP_iJ / dF_kL``. Every helper works on one tensor and
on any batch shape.
"""

from __future__ import annotations

import numpy as np


def identity(batch_shape: tuple[int, ...] = (), dim: int = 3) -> np.ndarray:
    """The identity 1, broadcast to ``batch_shape + (dim, dim)``."""
    return np.broadcast_to(np.eye(dim), tuple(batch_shape) + (dim, dim)).copy()


def transpose(A: np.ndarray) -> np.ndarray:
    """A^T, swapping the last two axes."""
    return np.swapaxes(A, -1, -2)


def dot(A: np.ndarray, B: np.ndarray) -> np.ndarray:
    """The single contraction A B (matrix product on the last two axes)."""
    return A @ B


def ddot(A: np.ndarray, B: np.ndarray) -> np.ndarray:
    """The double contraction A : B = A_ij B_ij."""
    return np.einsum("...ij,...ij->...", A, B)


def trace(A: np.ndarray) -> np.ndarray:
    """tr A."""
    return np.einsum("...ii->...", A)


def det(A: np.ndarray) -> np.ndarray:
    """det A."""
    return np.linalg.det(A)


def cofactor_and_det(A: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """(cof A, det A) of (..., 3, 3), cof A = det A A^-T, in closed form."""
    a, b, c = A[..., 0, 0], A[..., 0, 1], A[..., 0, 2]
    d, e, f = A[..., 1, 0], A[..., 1, 1], A[..., 1, 2]
    g, h, i = A[..., 2, 0], A[..., 2, 1], A[..., 2, 2]
    cof = np.empty(np.shape(A))
    cof[..., 0, 0], cof[..., 0, 1], cof[..., 0, 2] = e * i - f * h, f * g - d * i, d * h - e * g
    cof[..., 1, 0], cof[..., 1, 1], cof[..., 1, 2] = c * h - b * i, a * i - c * g, b * g - a * h
    cof[..., 2, 0], cof[..., 2, 1], cof[..., 2, 2] = b * f - c * e, c * d - a * f, a * e - b * d
    return cof, a * cof[..., 0, 0] + b * cof[..., 0, 1] + c * cof[..., 0, 2]


def inv(A: np.ndarray) -> np.ndarray:
    """A^-1 (``np.linalg.inv``: LAPACK with pivoting). The closed form of
    :func:`cofactor_and_det` is 10x faster on batches of 3 x 3 but rounds differently, and
    the stored reference results (``verification/data``) reproduce bit for bit only with
    the same arithmetic: the stress and the fluid keep this one."""
    return np.linalg.inv(A)


def sym(A: np.ndarray) -> np.ndarray:
    """The symmetric part (A + A^T) / 2."""
    return 0.5 * (A + transpose(A))


def outer(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """a (x) b for vectors, ``(..., 3) x (..., 3) -> (..., 3, 3)``."""
    return a[..., :, None] * b[..., None, :]


def outer4(A: np.ndarray, B: np.ndarray) -> np.ndarray:
    """A (x) B for second-order tensors: ``C_ijkl = A_ij B_kl``."""
    return A[..., :, :, None, None] * B[..., None, None, :, :]


def matvec(A: np.ndarray, v: np.ndarray) -> np.ndarray:
    """A v."""
    return np.einsum("...ij,...j->...i", A, v)


def contract4(C: np.ndarray, B: np.ndarray) -> np.ndarray:
    """C : B for a fourth-order C, ``(C:B)_ij = C_ijkl B_kl``."""
    return np.einsum("...ijkl,...kl->...ij", C, B)


def rotation(axis: np.ndarray, angle: float | np.ndarray) -> np.ndarray:
    """The proper rotation about ``axis`` by ``angle`` (Rodrigues), ``(..., 3, 3)``."""
    axis = np.asarray(axis, dtype=float)
    n = axis / np.linalg.norm(axis, axis=-1, keepdims=True)
    angle = np.asarray(angle, dtype=float)[..., None, None]
    K = np.zeros(n.shape[:-1] + (3, 3))
    K[..., 0, 1], K[..., 0, 2] = -n[..., 2], n[..., 1]
    K[..., 1, 0], K[..., 1, 2] = n[..., 2], -n[..., 0]
    K[..., 2, 0], K[..., 2, 1] = -n[..., 1], n[..., 0]
    return np.eye(3) + np.sin(angle) * K + (1.0 - np.cos(angle)) * (K @ K)
