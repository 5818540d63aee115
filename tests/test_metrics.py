"""rmse: Euclidean per row, then root-mean-square."""
import numpy as np
import pytest

from isl_ros.metrics import rmse, row_errors


def test_rmse_is_euclidean_per_row_then_rms():
    a = np.array([[3.0, 4.0], [0.0, 0.0]])
    b = np.zeros((2, 2))
    np.testing.assert_allclose(row_errors(a, b), [5.0, 0.0])
    assert rmse(a, b) == pytest.approx(np.sqrt(12.5))
    assert rmse([3.0, 4.0], [0.0, 0.0]) == pytest.approx(5.0)     # 1-D: one row
    with pytest.raises(ValueError):
        rmse(np.zeros((2, 2)), np.zeros((3, 2)))
    with pytest.raises(ValueError):
        rmse(np.zeros((0, 2)), np.zeros((0, 2)))
