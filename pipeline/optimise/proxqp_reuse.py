"""What an SQP's ProxQP solves can share from one QP to the next: the ProxQP form's sparsity
work and the solver object (and, with ``QpSettings.equality_kkt``, the KKT factorisation's,
``equality_kkt.EqualityKkt``).

An SQP's QPs keep H (the cost's Hessian, hence one ``HessianSplit``) and the pattern of their
equality rows: only the values of the linearised rows change. ``qp.proxqp_form`` rebuilds the
form from scratch (the split's rows w − Lᵀ x_J = 0 stacked under A, the rows ordered by
``band_order``, CSR/CSC conversions) for every QP. ``ProxqpReuse.form`` builds it once, recording where each of A's stored
values lands in the form's A, and afterwards only copies the new values there; the result is the
same matrices, entry for entry and in the same order, as ``proxqp_form`` gives.

``ProxqpReuse.solve`` keeps the ProxQP object of the previous solve and, for a warm-started QP
of the same form (same shapes and sparsity pattern, same settings), gives it the new matrices with
``update`` (the preconditioner recomputed from them) instead of building a new object with
``init``. Measured on the tap dancer's QPs (N = 200): the iterates are the same to the last bit
as with ``init``, and it saves 1–2 ms per QP (the symbolic analysis of a KKT matrix whose
pattern has not changed). With the form's tracing (and ``sqp``'s stacked rows filled in place)
an SQP iteration of the tap dancer at N = 200 takes 31 ms instead of 33 ms; ProxQP's own
equilibration, factorisation and iterations are the rest of its 22 ms QP.

Neither changes what ProxQP computes: the solution of every QP, and so the SQP's path, is the
one without them.
"""
from __future__ import annotations

import numpy as np
import proxsuite
import scipy.sparse as sp

from pipeline.optimise import qp as qp_module
from pipeline.optimise.equality_kkt import EqualityKkt
from pipeline.optimise.value_layout import ValueLayout, coded, pattern_copy, same_pattern

# a value above any the ProxQP form holds of its own (the split's L entries and 1), added to the
# position codes that trace where A's values land in the form
_CODE_OFFSET = 1e12


class ProxqpReuse:
    """The ProxQP form's pattern and the ProxQP object, shared by the QPs of one SQP solve."""

    def __init__(self):
        self._key = None          # (split,) the layout was traced for
        self._A_pattern = None    # the original A's CSC pattern the layout was traced for
        self._layout = None       # where A's values land in the form's A (``value_layout``)
        self._H = self._order = None
        self._qp = None
        self._qp_key = None
        self.kkt = EqualityKkt()   # the exact solves of ``QpSettings.equality_kkt``

    def form(self, problem: qp_module.QpProblem, split: qp_module.HessianSplit | None,
             rows: np.ndarray) -> qp_module.ProxqpForm:
        """``qp.proxqp_form(problem, split, rows)``, its A filled into the pattern made for the
        first QP of this A pattern and split."""
        A = sp.csc_matrix(problem.A)
        if split is None:
            return qp_module.proxqp_form(problem, split, rows)
        if self._key is None or self._key[0] is not split or not same_pattern(A, self._A_pattern):
            self._trace(problem, split, A)
        n, n_eq, k = problem.n, A.shape[0], split.coupled.size
        form_A = self._layout.fill(A.data)
        l, u = problem.l[rows], problem.u[rows]
        if rows.size:
            C = sp.hstack([sp.csr_matrix(problem.C)[rows], sp.csr_matrix((rows.size, k))], format="csc")
        else:   # no inequality row in the working set (the tap dancer's QPs): nothing to slice
            C = sp.csc_matrix((0, n + k))
        b = np.concatenate([problem.b, np.zeros(k)])[self._order]
        g = np.concatenate([problem.g, np.zeros(k)])
        return qp_module.ProxqpForm(
            problem=qp_module.QpProblem(H=self._H, g=g, A=form_A, b=b, C=C, l=l, u=u),
            n=n, n_eq=n_eq, eq_order=self._order, split=split)

    def _trace(self, problem: qp_module.QpProblem, split: qp_module.HessianSplit, A: sp.csc_matrix) -> None:
        """Build the form once with A's values replaced by position codes and record where they land."""
        traced = qp_module.proxqp_form(qp_module.QpProblem(H=problem.H, g=problem.g, A=coded(A, _CODE_OFFSET),
                                                           b=problem.b, C=problem.C[:0], l=problem.l[:0],
                                                           u=problem.u[:0]),
                                       split, None)
        layout = ValueLayout.trace(traced.problem.A, A.nnz, _CODE_OFFSET)
        if layout is None:
            raise RuntimeError("the ProxQP form does not hold each of A's entries once")
        self._layout = layout
        self._H, self._order = traced.problem.H, traced.eq_order
        self._A_pattern = pattern_copy(A)
        self._key = (split,)

    def solve(self, P: qp_module.QpProblem, settings: qp_module.QpSettings, guess=None):
        """``qp._proxqp(P, settings, guess)``, with the previous ProxQP object updated when the
        QP is warm-started, μ is held fixed (``QpSettings.mu_eq``/``mu_in``: no μ the previous
        solve adapted is carried over) and the QP has the previous one's shapes, patterns and
        settings."""
        fixed = settings.mu_eq is not None and settings.mu_in is not None
        key = (settings, P.n, P.A.shape[0], P.C.shape[0])
        same = (guess is not None and fixed and self._qp is not None and self._qp_key[0] == key
                and same_pattern(P.H, self._qp_key[1]) and same_pattern(P.A, self._qp_key[2])
                and same_pattern(P.C, self._qp_key[3]))
        if not same:
            self._qp = qp_module._proxqp_solver(P, settings, guess)
        else:
            self._qp.settings.initial_guess = proxsuite.proxqp.InitialGuess.WARM_START
            self._qp.update(P.H, P.g, P.A, P.b, P.C, P.l, P.u, update_preconditioner=True)
            self._qp.solve(*guess)
        self._qp_key = (key, P.H, P.A, P.C)
        return self._qp.results
