"""Error measures and a learning-curve accumulator.

``rmse(a, b)``: rows are vectors (torques of one configuration, or task-space
positions); the error of a row is its Euclidean norm |a_i - b_i| and the RMSE
is sqrt(mean_i |a_i - b_i|^2) -- the paper's task-space RMSE in metres is this
over end-effector positions.  A 1-D input is one row.
"""
import csv
import os
import tempfile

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


def planar_forward_kinematics(q, link_lengths):
    """End-effector positions (N, 2) of a planar serial arm, joint angles q (N, n) [rad]."""
    q = np.atleast_2d(np.asarray(q, dtype=float))
    lengths = np.asarray(link_lengths, dtype=float)
    if q.shape[1] != lengths.shape[0]:
        raise ValueError(f'q has {q.shape[1]} joints but {lengths.shape[0]} link lengths given')
    phi = np.cumsum(q, axis=1)
    return np.stack([np.cos(phi) @ lengths, np.sin(phi) @ lengths], axis=1)


def task_space_errors(forward_kinematics, q_reached, q_goal):
    """Per-row task-space distance |fk(q_reached_i) - fk(q_goal_i)|; fk maps (N, n) -> (N, d)."""
    return row_errors(forward_kinematics(np.atleast_2d(q_reached)), forward_kinematics(np.atleast_2d(q_goal)))


def task_space_rmse(forward_kinematics, q_reached, q_goal):
    """Task-space RMSE (e.g. metres) between reached and goal configurations."""
    return float(np.sqrt(np.mean(task_space_errors(forward_kinematics, q_reached, q_goal) ** 2)))


class LearningCurve:
    """Accumulates (samples, error) points; ``to_csv`` writes ``samples,error`` rows atomically."""

    def __init__(self):
        self.samples = []
        self.errors = []

    def add(self, samples, error):
        samples, error = int(samples), float(error)
        if samples < 0 or not np.isfinite(error):
            raise ValueError(f'bad learning-curve point ({samples}, {error})')
        if self.samples and samples < self.samples[-1]:
            raise ValueError('samples must not decrease along a learning curve')
        self.samples.append(samples)
        self.errors.append(error)

    def __len__(self):
        return len(self.samples)

    def as_array(self):
        """(K, 2) array of [samples, error]."""
        return np.column_stack([self.samples, self.errors]) if self.samples else np.empty((0, 2))

    def to_csv(self, path):
        path = os.fspath(path)
        fd, tmp = tempfile.mkstemp(prefix='.' + os.path.basename(path) + '.', suffix='.tmp',
                                   dir=os.path.dirname(os.path.abspath(path)))
        try:
            with os.fdopen(fd, 'w', newline='') as fh:
                w = csv.writer(fh)
                w.writerow(['samples', 'error'])
                for s, e in zip(self.samples, self.errors):
                    w.writerow([s, repr(e)])
            os.replace(tmp, path)
        except BaseException:
            if os.path.exists(tmp):
                os.unlink(tmp)
            raise

    @classmethod
    def from_csv(cls, path):
        curve = cls()
        with open(path, newline='') as fh:
            rows = list(csv.reader(fh))
        if not rows or rows[0] != ['samples', 'error']:
            raise ValueError(f'{path}: not a learning-curve csv (header samples,error)')
        for r in rows[1:]:
            curve.add(int(r[0]), float(r[1]))
        return curve
