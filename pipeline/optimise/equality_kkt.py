"""The exact solve of a QP whose working set holds no inequality row: one sparse LDLᵀ of its KKT
matrix (``QpSettings.equality_kkt``, off by default).

    minimise ½ xᵀ H x + gᵀ x   subject to   A x = b      ⇔      [H  Aᵀ] [x]   [−g]
                                                                [A  0 ] [y] = [ b]

On the tap dancer every QP of the SQP is of this kind: no inequality row is active, so
``qp.solve_qp_once``'s working set is empty and ProxQP spends its 20–30 ms (N = 200) on a linear
system. Here the quasi-definite matrix [H  Aᵀ; A  −δI] (δ = ``DELTA``) is factorised by QDLDL
(AMD ordering; the factor's fill is linear in N: 9.3·10⁴ entries at N = 200, 3.7·10⁵ at N = 800)
and the solution refined on the exact system until its residual stops falling, so the result is
the QP's solution to round-off, also along the directions that only the SQP's 10⁻⁹ proximal
weight pins down, which ProxQP's fixed-μ solve leaves 10⁻⁸–10⁻⁶ off. The KKT pattern is built
once (``ProxqpReuse``'s tracing, for H's and A's stored values) and the factorisation's symbolic
part kept while the pattern holds.

That difference is why it is not the default: the SQP's orbit moves with it by up to 3.3·10⁻⁶
(tap dancer N = 200, accelerations of 16 m/s²), within how well the SQP's step test (10⁻⁴
scaled) fixes the orbit (both are 1.6–1.9·10⁻⁵ from the SQP's solution iterated to round-off),
but above the 10⁻⁸ at which the downstream figures were checked. QDLDL is the optional extra
``kkt`` of the package; without it this setting raises ``ImportError``.
"""
from __future__ import annotations

import numpy as np
import scipy.sparse as sp

from pipeline.optimise.value_layout import ValueLayout, coded, pattern_copy, same_pattern

# the (2, 2) block's regularisation −δ I of the factorised matrix; the refinement solves the
# system without it
DELTA = 1e-9
# iterative refinement: at most this many steps, stopped when the residual no longer falls below
# ``REFINE_FALL`` × the previous one
MAX_REFINEMENTS = 20
REFINE_FALL = 0.5


class EqualityKkt:
    """The factorisation and the KKT pattern of the QPs of one SQP solve (their H and A keep one
    sparsity pattern; a new pattern is traced again)."""

    def __init__(self):
        self._pattern = None      # (H's, A's) patterns the layout was traced for
        self._layout = None       # where H's upper triangle's and A's values land in K
        self._solver = None

    def _trace(self, H: sp.csc_matrix, A: sp.csc_matrix) -> None:
        """The upper triangle [triu(H)  Aᵀ; 0  −δ I] with H's and A's values as position codes."""
        m = A.shape[0]
        Hu = sp.triu(H, format="csc")
        offset = 1.0 + DELTA
        K = sp.bmat([[coded(Hu, offset), coded(A, offset, Hu.nnz).T], [None, -DELTA * sp.identity(m)]],
                    format="csc")
        K.sort_indices()
        layout = ValueLayout.trace(K, Hu.nnz + A.nnz, offset)
        if layout is None or H.shape[0] + m != K.shape[0]:
            raise RuntimeError("the KKT matrix does not hold each of H's and A's entries once")
        self._layout, self._pattern, self._solver = layout, (pattern_copy(H), pattern_copy(A)), None

    def _same_pattern(self, H: sp.csc_matrix, A: sp.csc_matrix) -> bool:
        return self._pattern is not None and same_pattern(H, self._pattern[0]) and same_pattern(A, self._pattern[1])

    def solve(self, H: sp.spmatrix, g: np.ndarray, A: sp.spmatrix, b: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """(x, y) with H x + g + Aᵀ y = 0 and A x = b (the multipliers' sign as ``qp``'s: the dual
        residual is H x + g + Aᵀ y)."""
        import qdldl

        H, A = sp.csc_matrix(H), sp.csc_matrix(A)
        H.sort_indices()
        A.sort_indices()
        n = H.shape[0]
        if not self._same_pattern(H, A):
            self._trace(H, A)
        Hu = sp.triu(H, format="csc")
        K = self._layout.fill(np.concatenate([Hu.data, A.data]))
        if self._solver is None:
            self._solver = qdldl.Solver(K, upper=True)
        else:
            self._solver.update(K, upper=True)
        rhs = np.concatenate([-np.asarray(g, dtype=float), np.asarray(b, dtype=float)])
        sol = self._solver.solve(rhs)
        At = A.T.tocsr()
        best, best_size = sol, np.inf
        for _ in range(MAX_REFINEMENTS + 1):
            r = rhs - np.concatenate([H @ sol[:n] + At @ sol[n:], A @ sol[:n]])
            size = float(np.max(np.abs(r), initial=0.0))
            falling = size <= REFINE_FALL * best_size
            if size < best_size:
                best, best_size = sol, size
            if size == 0.0 or not falling:
                break
            sol = sol + self._solver.solve(r)
        return best[:n], best[n:]
