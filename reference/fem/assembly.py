"""Sparse assembly into a pattern computed once.

Every element matrix of a mesh contributes at the same (row, col) positions at every Newton
iteration, so the CSR structure (indptr, indices) and the map from each element-matrix
entry to its slot in the CSR data array are computed once; each assembly is then one
``np.bincount`` of the element data into the slots, with no COO -> CSR conversion (no sort,
no duplicate summation) per iteration.

    pattern = SparsityPattern(rows, cols, shape)     # rows, cols: (n_entries,) int
    K = pattern.assemble(data)                       # data: (n_entries,) float -> CSR

``rows``/``cols`` are the global indices of every element-matrix entry (duplicates allowed:
they are summed, as in a COO matrix). ``SparsityPattern.block(...)`` builds the pattern of
a coupling block between two dof maps, e.g. the (displacement, fluid) block of the coupled
problem.
"""

from __future__ import annotations

import numpy as np
import scipy.sparse as sp


class SparsityPattern:
    """A fixed CSR pattern and the entry -> slot map of a set of element contributions."""

    def __init__(self, rows: np.ndarray, cols: np.ndarray, shape: tuple[int, int]):
        rows = np.asarray(rows, dtype=np.int64).ravel()
        cols = np.asarray(cols, dtype=np.int64).ravel()
        if rows.shape != cols.shape:
            raise ValueError(f"rows {rows.shape} and cols {cols.shape} must have one shape")
        n_rows, n_cols = int(shape[0]), int(shape[1])
        if rows.size and (rows.min() < 0 or rows.max() >= n_rows
                          or cols.min() < 0 or cols.max() >= n_cols):
            raise ValueError(f"entries outside the matrix shape {shape}")
        self.shape = (n_rows, n_cols)
        self.n_entries = rows.size
        key = rows * n_cols + cols
        unique, self.slot = np.unique(key, return_inverse=True)
        self.slot = self.slot.ravel()
        r, c = np.divmod(unique, n_cols)
        self.indices = c.astype(np.int32 if n_cols < 2**31 else np.int64)
        self.indptr = np.zeros(n_rows + 1, dtype=self.indices.dtype)
        np.cumsum(np.bincount(r, minlength=n_rows), out=self.indptr[1:])
        self.nnz = unique.size

    @classmethod
    def block(cls, row_dofs: np.ndarray, col_dofs: np.ndarray,
              shape: tuple[int, int]) -> SparsityPattern:
        """Pattern of element blocks: row_dofs (e, m), col_dofs (e, n); entries ordered
        (e, m, n) as ``np.einsum('emn')`` element matrices are."""
        row_dofs = np.asarray(row_dofs)
        col_dofs = np.asarray(col_dofs)
        m, n = row_dofs.shape[1], col_dofs.shape[1]
        rows = np.repeat(row_dofs, n, axis=1).ravel()
        cols = np.tile(col_dofs, (1, m)).ravel()
        return cls(rows, cols, shape)

    def assemble(self, data: np.ndarray) -> sp.csr_matrix:
        """The CSR matrix with the summed ``data`` (n_entries,) in this pattern."""
        data = np.asarray(data, dtype=float).ravel()
        if data.size != self.n_entries:
            raise ValueError(f"data has {data.size} entries, the pattern {self.n_entries}")
        values = np.bincount(self.slot, weights=data, minlength=self.nnz)
        return sp.csr_matrix((values, self.indices, self.indptr), shape=self.shape)
