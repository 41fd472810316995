"""Frame pairs: distances through the Gram matrix, the |i - j| > 1 upper-triangle pairs, the overlap checks."""

from __future__ import annotations

import numpy as np
import pytest
from scipy.spatial.distance import cdist

from synthloc import pairs
from synthloc.contracts import overlap as overlap_file
from synthloc.utils import SynthlocError


def test_distance_matrix_matches_cdist():
    X = np.random.default_rng(1).normal(size=(30, 7))
    np.testing.assert_allclose(pairs.distance_matrix(X), cdist(X, X), atol=1e-9)
    assert (np.diag(pairs.distance_matrix(X)) == 0).all()


def test_pairs_skip_neighbours_and_use_upper_triangle():
    i, j = pairs.pair_index(5)
    assert set(zip(i, j)) == {(0, 2), (0, 3), (0, 4), (1, 3), (1, 4), (2, 4)}
    O = np.array([[1, 0.5, 0.2], [0.4, 1, 0.3], [0.1, 0.9, 1]])
    S = overlap_file.mirrored(O)
    np.testing.assert_allclose(S, [[1, 0.5, 0.2], [0.5, 1, 0.3], [0.2, 0.3, 1]])
    with pytest.raises(SynthlocError, match="square"):
        overlap_file.mirrored(np.zeros((2, 3)))
    with pytest.raises(SynthlocError, match=r"\[0, 1\]"):
        overlap_file.mirrored(np.full((2, 2), 2.0))
