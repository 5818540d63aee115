"""Error measures.

``rmse(a, b)``: rows are vectors (torques of one configuration, or task-space
positions); the error of a row is its Euclidean norm |a_i - b_i| and the RMSE
is sqrt(mean_i |a_i - b_i|^2) -- the paper's task-space RMSE in metres is this
over end-effector positions.  A 1-D input is one row.
"""
import numpy as np


def _rows(a, b):
    a = np.atleast_2d(np.asarray(a, dtype=float))
    b = np.atleast_2d(np.asarray(b, dtype=float))
    if a.shape != b.shape or a.ndim != 2:
        raise ValueError(f'shapes differ or are not (N, d): {a.shape} vs {b.shape}')
    if a.shape[0] == 0:
        raise ValueError('no rows')
    return a, b


def row_errors(a, b):
    """Euclidean error per row |a_i - b_i|, shape (N,)."""
    a, b = _rows(a, b)
    return np.linalg.norm(a - b, axis=1)


def rmse(a, b):
    """sqrt(mean_i |a_i - b_i|^2) over the rows (Euclidean per row, then root-mean-square)."""
    return float(np.sqrt(np.mean(row_errors(a, b) ** 2)))
