"""rmse, task-space errors, LearningCurve."""
import numpy as np
import pytest

from isl_ros.metrics import (LearningCurve, planar_forward_kinematics, rmse, row_errors,
                             task_space_errors, task_space_rmse)


def test_rmse_is_euclidean_per_row_then_rms():
    a = np.array([[3.0, 4.0], [0.0, 0.0]])
    b = np.zeros((2, 2))
    np.testing.assert_allclose(row_errors(a, b), [5.0, 0.0])
    assert rmse(a, b) == pytest.approx(np.sqrt(12.5))
    assert rmse([3.0, 4.0], [0.0, 0.0]) == pytest.approx(5.0)     # 1-D: one row
    with pytest.raises(ValueError):
        rmse(np.zeros((2, 2)), np.zeros((3, 2)))


def test_task_space_helpers():
    fk = lambda q: planar_forward_kinematics(q, [1.0, 0.5])
    np.testing.assert_allclose(fk([[0.0, 0.0], [np.pi / 2, -np.pi / 2]]), [[1.5, 0.0], [0.5, 1.0]], atol=1e-12)
    e = task_space_errors(fk, [[0.0, 0.0]], [[0.0, np.pi]])
    np.testing.assert_allclose(e, [1.0])
    assert task_space_rmse(fk, [[0.0, 0.0], [0.0, 0.0]], [[0.0, np.pi], [0.0, 0.0]]) == pytest.approx(np.sqrt(0.5))


def test_learning_curve_csv_round_trip(tmp_path):
    c = LearningCurve()
    c.add(0, 3.0)
    c.add(500, 0.125)
    assert len(c) == 2
    np.testing.assert_array_equal(c.as_array(), [[0, 3.0], [500, 0.125]])
    path = tmp_path / 'curve.csv'
    c.to_csv(path)
    assert path.read_text().splitlines()[0] == 'samples,error'
    r = LearningCurve.from_csv(path)
    assert r.samples == [0, 500] and r.errors == [3.0, 0.125]
    with pytest.raises(ValueError):
        c.add(100, 1.0)            # samples decrease
    with pytest.raises(ValueError):
        c.add(600, float('nan'))
