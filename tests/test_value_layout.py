"""A build traced once and refilled (``pipeline.optimise.value_layout``) gives the built matrix
entry for entry; a build that merges or drops values is refused."""
from __future__ import annotations

import numpy as np
import scipy.sparse as sp

from pipeline.optimise.value_layout import ValueLayout, coded, pattern_copy, same_pattern


def _stack(fixed, varying, order):
    return sp.vstack([fixed, varying], format="csr")[order].tocsc()


def test_a_refilled_stack_is_the_stack_entry_for_entry():
    rng = np.random.default_rng(3)
    fixed = sp.random(4, 9, density=0.4, format="csc", random_state=1)
    varying = sp.random(6, 9, density=0.3, format="csc", random_state=2)
    order = rng.permutation(10)
    offset = 1.0 + np.abs(fixed.data).max()
    layout = ValueLayout.trace(_stack(fixed, coded(varying, offset), order), varying.nnz, offset)
    assert layout is not None
    for _ in range(3):                                    # new values, the same pattern
        varying = sp.csc_matrix((rng.normal(size=varying.nnz), varying.indices, varying.indptr), shape=varying.shape)
        want, got = _stack(fixed, varying, order), layout.fill(varying.data)
        assert same_pattern(want, got) and np.array_equal(want.data, got.data)
    assert same_pattern(pattern_copy(varying), varying) and not same_pattern(varying, fixed)
    assert not same_pattern(None, varying)


def test_a_build_that_merges_values_is_refused():
    m = sp.csc_matrix(np.array([[1.0, 2.0], [3.0, 4.0]]))
    summed = sp.csc_matrix(coded(m, 10.0).sum(axis=0))    # two values land on one entry
    assert ValueLayout.trace(summed, m.nnz, 10.0) is None
    assert ValueLayout.trace(coded(m, 10.0)[:1].tocsc(), m.nnz, 10.0) is None   # two are dropped
