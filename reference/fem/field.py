"""The contract every field problem of the model follows, and the one rule for Dirichlet rows.

A *field problem* is one block of a coupled system over an explicit state vector: the
displacement (``(linearmombalance)``), the fluid content (``(massbalance1)``), the fluid
stress that drives the flux (``(fluidflux)``, a projected field: the paper's "mixed
methods ... for stress gradient driven fluxes"), and later the solute and the collagen. A
coupled problem exposes, for the whole state ``x`` and a :class:`StepContext`:

    residual(x, ctx, blocks)            -> {name: R_name}          (only the blocks asked for)
    jacobian(x, ctx, rows, cols)        -> sparse matrix of the blocks dR_rows / dx_cols

so that the diagonal blocks dR_i/dx_i are the field problems of a staggered split and the
off-diagonal blocks dR_i/dx_j are their couplings (the monolithic Newton uses all of them).

Dirichlet rows (one rule for every block): a constrained dof d of block b carries the row

    R_d = k_b (x_d - g_d(t)),       dR_d/dx = k_b e_d,

with k_b the mean |diagonal| of the block's own Jacobian at the initial state, so that
every row of a block has the units and the size of the block's other rows and a monolithic
matrix stays well conditioned (the mechanics block's k_b is its stiffness scale, as in
``reference.mechanics.solver``). :func:`apply_dirichlet_rows` applies it to an
assembled CSR matrix through precomputed positions (no change of the sparsity pattern).
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Protocol

import numpy as np
import scipy.sparse as sp


@dataclass(frozen=True)
class StepContext:
    """Where a residual is evaluated: the new time t (s), the step dt (s), the scheme and
    the step number (for the BDF2 start rule of ``reference.fem.timeint``), and the
    history: previous states of the whole vector, newest first."""

    t: float
    dt: float
    scheme: str = "be"
    step: int = 1
    history: tuple = field(default_factory=tuple)


class CoupledFieldProblem(Protocol):
    """What the coupled solvers need from a problem (``reference.coupling``)."""

    names: tuple[str, ...]

    def residual(self, x: np.ndarray, ctx: StepContext,
                 blocks: tuple[str, ...] | None = None) -> dict[str, np.ndarray]: ...

    def jacobian(self, x: np.ndarray, ctx: StepContext, rows: tuple[str, ...],
                 cols: tuple[str, ...]) -> sp.csr_matrix: ...


class DirichletRows:
    """Positions, in a fixed CSR pattern, of the rows of constrained dofs and of the entry
    that carries each row's constraint; :meth:`apply` zeroes the rows and puts ``k`` there.

    ``cols`` (optional, one per row): the column of that entry, the row itself by default
    (the diagonal). A row whose constraint is on another unknown than the row's own
    equation (the coupled problem's bath: a fluid-balance row constraining the fluid
    stress) names that unknown's column.
    """

    def __init__(self, indptr: np.ndarray, indices: np.ndarray, rows: np.ndarray,
                 cols: np.ndarray | None = None):
        rows = np.asarray(rows, dtype=np.int64)
        cols = rows if cols is None else np.asarray(cols, dtype=np.int64)
        n = indptr.size - 1
        row_of = np.repeat(np.arange(n), np.diff(indptr))
        target = np.full(n, -1, dtype=np.int64)
        target[rows] = cols
        self.entries = np.flatnonzero(target[row_of] >= 0)
        hit = self.entries[indices[self.entries] == target[row_of[self.entries]]]
        order = np.argsort(row_of[hit])
        self.diagonal = hit[order]
        self.rows = row_of[self.diagonal]
        if not np.array_equal(np.sort(np.unique(rows)), self.rows):
            missing = np.setdiff1d(rows, self.rows)
            raise ValueError(f"constrained rows {missing[:5].tolist()} have no entry in "
                             f"their constraint's column in the pattern")

    def apply(self, K: sp.csr_matrix, k: np.ndarray) -> sp.csr_matrix:
        """Row d -> k_d e_{c_d} for every constrained row (``k`` per row, in :attr:`rows`
        order)."""
        K.data[self.entries] = 0.0
        K.data[self.diagonal] = k
        return K


def apply_dirichlet_rows(K: sp.csr_matrix, rows: np.ndarray, k: np.ndarray) -> sp.csr_matrix:
    """One-off form of :class:`DirichletRows` for a matrix without a cached pattern."""
    return DirichletRows(K.indptr, K.indices, rows).apply(K, k)


def constrained_rows(J: sp.spmatrix, dofs: np.ndarray) -> sp.csr_matrix:
    """J with the rows ``dofs`` replaced by unit rows (Dirichlet constraints), CSR.

    The same matrix, entry for entry and in the same storage order, as
    ``J.tolil(); J[dofs, :] = 0; J[dofs, dofs] = 1; J.tocsr()`` for a canonical CSR J
    (sorted indices, no duplicates), built directly from the CSR arrays: the LIL round
    trip took a third of a 3D P2 solve.
    """
    J = sp.csr_matrix(J)
    if not J.has_canonical_format:
        J.sum_duplicates()
    n = J.shape[0]
    dofs = np.unique(np.asarray(dofs, dtype=np.int64))
    fixed = np.zeros(n, bool)
    fixed[dofs] = True
    rows = np.repeat(np.arange(n), np.diff(J.indptr))
    keep = ~fixed[rows]
    r = np.concatenate([rows[keep], dofs])
    c = np.concatenate([J.indices[keep].astype(np.int64), dofs])
    v = np.concatenate([J.data[keep], np.ones(dofs.size)])
    order = np.lexsort((c, r))
    indptr = np.concatenate([[0], np.cumsum(np.bincount(r, minlength=n))])
    return sp.csr_matrix((v[order], c[order].astype(J.indices.dtype),
                          indptr.astype(J.indptr.dtype)), shape=J.shape)
