"""Rows of a sparse weight matrix replaced or built from a solve (core.rows), against dense arrays."""

import numpy as np
import pytest
import scipy.sparse as sp

from usd_skin_transfer.core.rows import dense_rows_as_csr, set_rows


def sparse_weights(n, J, seed):
    W = np.random.default_rng(seed).random((n, J))
    W[W < 0.6] = 0.0
    return W


@pytest.mark.parametrize("count", [0, 3, 10])   # none, some, and every row (in a shuffled order)
def test_replaced_rows_match_the_dense_assignment(count):
    rng = np.random.default_rng(count)
    W, values = sparse_weights(10, 5, 1), sparse_weights(count, 5, 2)
    rows = rng.permutation(10)[:count]
    expected = W.copy()
    expected[rows] = values
    got = set_rows(sp.csr_matrix(W), rows, sp.csr_matrix(values))
    assert np.array_equal(got.toarray(), expected)
    assert got.shape == W.shape and np.array_equal(W, sparse_weights(10, 5, 1))   # the input kept


def test_dense_rows_become_sparse_rows_on_their_columns():
    X = np.array([[0.5, 0.0], [0.25, 0.75]])
    got = dense_rows_as_csr(X, np.array([1, 3]), 4)
    assert np.array_equal(got.toarray(), [[0.0, 0.5, 0.0, 0.0], [0.0, 0.25, 0.0, 0.75]])
    assert got.nnz == 3   # the exact zero dropped
