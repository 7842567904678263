"""eri3d.core.rows.unique_rows and the graph's edges give numpy's results exactly."""

import numpy as np
import pytest

from eri3d.core.rows import unique_rows
from eri3d.geometry.graph import boundary_edges, edges


@pytest.mark.parametrize(
    "rows",
    [
        np.random.default_rng(0).integers(0, 5, (1000, 3)),
        np.random.default_rng(1).integers(-50, 50, (20000, 2)),
        np.round(np.random.default_rng(2).normal(size=(30000, 3)), 1),
        np.r_[np.zeros((3, 3)), -np.zeros((2, 3)), np.ones((1, 3))],  # -0.0 == 0.0, as numpy merges them
        np.zeros((1, 4)),
        np.zeros((0, 3)),
    ],
)
def test_unique_rows_is_numpys_unique_on_axis_0(rows):
    want = np.unique(rows, axis=0, return_index=True, return_inverse=True, return_counts=True)
    got = unique_rows(rows, return_index=True, return_inverse=True, return_counts=True)
    for w, g in zip(want, got):
        np.testing.assert_array_equal(g, w.reshape(g.shape))
    np.testing.assert_array_equal(unique_rows(rows), want[0])


def test_unique_rows_refuses_other_shapes():
    with pytest.raises(ValueError, match="2-D"):
        unique_rows(np.zeros(5))


def test_edges_and_borders_are_the_sorted_unique_rows():
    faces = np.random.default_rng(3).integers(0, 300, (2000, 3))
    e = np.sort(np.concatenate([faces[:, [0, 1]], faces[:, [1, 2]], faces[:, [2, 0]]]), axis=1)
    unique, count = np.unique(e, axis=0, return_counts=True)
    np.testing.assert_array_equal(edges(faces), unique)
    np.testing.assert_array_equal(boundary_edges(faces), unique[count == 1])
    assert edges(np.zeros((0, 3), np.int64)).shape == (0, 2)
