"""Where a sparse matrix's stored values land in a matrix built from it, traced once.

An SQP builds the same matrices at every iteration from inputs whose sparsity pattern does not
change: the equality rows stacked and ordered (``sqp``), ProxQP's form of a QP (``proxqp_reuse``),
the KKT matrix of an equality-constrained QP (``equality_kkt``). Building the matrix once from
*position codes* — the inputs' stored values replaced by ``offset + 0, 1, 2, …``, ``offset`` above
any value the build adds of its own — shows where each stored value lands; afterwards a matrix of
the same pattern is built by copying its values there (``ValueLayout.fill``). The result is the
built matrix entry for entry, in the same order, so nothing downstream changes.
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import scipy.sparse as sp


def same_pattern(a: sp.spmatrix | None, b: sp.spmatrix | None) -> bool:
    """Whether two CSC (or CSR) matrices have the same shape and stored positions."""
    return (a is not None and b is not None and a.shape == b.shape and a.nnz == b.nnz
            and np.array_equal(a.indptr, b.indptr) and np.array_equal(a.indices, b.indices))


def pattern_copy(m: sp.csc_matrix) -> sp.csc_matrix:
    """``m``'s pattern with zero values (its index arrays copied): what ``same_pattern`` compares
    a later matrix with."""
    return sp.csc_matrix((np.zeros(m.nnz), m.indices.copy(), m.indptr.copy()), shape=m.shape)


def coded(m: sp.csc_matrix, offset: float, start: int = 0) -> sp.csc_matrix:
    """``m``'s pattern with its stored values replaced by ``offset + start + 0, 1, 2, …``."""
    return sp.csc_matrix((offset + start + np.arange(m.nnz, dtype=float), m.indices, m.indptr), shape=m.shape)


@dataclass(frozen=True)
class ValueLayout:
    """``template``: the built matrix with the traced positions zeroed; ``target``: those
    positions in its ``data``; ``source``: which input value lands at each."""

    template: sp.csc_matrix
    target: np.ndarray
    source: np.ndarray

    @staticmethod
    def trace(built: sp.csc_matrix, n_values: int, offset: float) -> "ValueLayout | None":
        """The layout of ``built`` (the matrix built from codes of ``offset``, ``coded``) for
        ``n_values`` input values; None unless each of them landed exactly once. The codes are
        read back rounded: with a non-integer offset, (offset + k) − offset can fall short of k
        (a truncation read 4.999… as 4, and the trace was refused)."""
        target = np.flatnonzero(built.data >= offset)
        source = np.rint(built.data[target] - offset).astype(np.int64)    # offset + k − offset ≠ k in floats
        if target.size != n_values or not np.array_equal(np.sort(source), np.arange(n_values)):
            return None
        template = built.copy()
        template.data[target] = 0.0
        return ValueLayout(template=template, target=target, source=source)

    def fill(self, values: np.ndarray) -> sp.csc_matrix:
        """The matrix built from inputs whose stored values (concatenated in the traced order)
        are ``values``."""
        data = self.template.data.copy()
        data[self.target] = values[self.source]
        return sp.csc_matrix((data, self.template.indices, self.template.indptr), shape=self.template.shape)
