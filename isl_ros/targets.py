"""Goal sets Q* for the paper's Table 1: task-space grids mapped to configurations.

The paper places its targets on regular grids in task space and uses "the
corresponding joint configurations" as goals (Sec. V-A).  Mapping a grid to
configurations needs the arm's *kinematics* (forward kinematics and its
Jacobian), never its statics: the learner still starts from scratch.  Testing
targets sit on the interleaved grid (cell centres), so they are separate from
the training targets but inside the trained region.

Every target is checked for open-loop stability (∂G/∂q positive definite) by
the evaluation side; unstable ones are reported, never dropped silently.
"""
from dataclasses import dataclass

import numpy as np

AXES = {'x': 0, 'y': 1, 'z': 2}


@dataclass(frozen=True)
class Task:
    """One row of the paper's Table 1."""

    name: str
    robot: str
    size_cm: tuple          # grid extent along each axis [cm]
    counts: tuple           # grid points along each axis (training targets = product)
    axes: str               # world axes the grid spans, e.g. 'xz'
    centre_q: tuple         # a configuration whose tip is the grid centre (stable)
    paper_train_m: float    # paper's training error [m]
    paper_test_m: float     # paper's testing error [m]
    paper_samples: int      # samples the paper used

    @property
    def n_targets(self):
        return int(np.prod(self.counts))


# Table 1 of the paper.  The centre configurations are our choice (the paper's
# Fig. 4 is not reproducible from the text); `python bench/find_task_centres.py`
# found them so that every grid point is reachable, open-loop stable and needs
# no torque near the edge of the SST.
TABLE1 = {
    '2r_6x3': Task('2r_6x3', '2r', (6, 3), (5, 5), 'xz', (-2.2, 1.3), 1e-4, 1e-4, 60_000),
    '2r_15x12': Task('2r_15x12', '2r', (15, 12), (5, 5), 'xz', (-2.2, 1.3), 8e-4, 5e-4, 80_000),
    '3r_17x11': Task('3r_17x11', '3r', (17, 11), (5, 5), 'xz', (-0.589, 0.192, 1.172), 4e-4, 3e-4, 300_000),
    '3r_6x5x1.8': Task('3r_6x5x1.8', '3r', (6, 5, 1.8), (5, 4, 3), 'xyz', (-0.044, 0.174, 0.623), 5e-4, 5e-4, 300_000),
    '3r_17x4x11': Task('3r_17x4x11', '3r', (17, 4, 11), (5, 2, 5), 'xyz', (-0.502, 0.037, 1.111), 5e-4, 6e-4, 300_000),
    '4r_16x16x2.5': Task('4r_16x16x2.5', '4r', (16, 16, 2.5), (4, 4, 2), 'xyz', (-0.961, -0.093, -0.174, 1.351),
                         6e-3, 4e-3, 200_000),
}
# Torque that holds the home posture (Alg. 1's input τ_home).  Zero lets the arm
# hang at rest; the 3R/4R get a small elbow torque so the resting forearm is off
# the elbow's mechanical stop (a resting arm against a stop is not "settled").
# The home configuration q_home is then observed, not given.
TAU_HOME = {'2r': [0.0, 0.0], '3r': [0.0, 0.0, 0.6], '4r': [0.0, 0.0, 0.0, 0.6]}
DEFAULT_TASK = {'2r': '2r_6x3', '3r': '3r_17x11', '4r': '4r_16x16x2.5'}


def _points(centre, axes, lines):
    """The tensor grid of per-axis offsets ``lines`` around ``centre`` (rows are points)."""
    mesh = np.meshgrid(*lines, indexing='ij')
    P = np.tile(np.asarray(centre, dtype=float), (mesh[0].size, 1))
    for k, a in enumerate(axes):
        P[:, AXES[a]] += mesh[k].ravel()
    return P


def grid_points(centre, size, counts, axes):
    """Regular grid (training) in task space: ``prod(counts)`` points around ``centre``."""
    lines = [np.linspace(-s / 200.0, s / 200.0, c) if c > 1 else np.zeros(1)
             for s, c in zip(size, counts)]
    return _points(centre, axes, lines)


def interleaved_points(centre, size, counts, axes):
    """Testing grid: the centres of the training grid's cells (one fewer per axis, at least 1)."""
    lines = []
    for s, c in zip(size, counts):
        h = s / 200.0
        if c > 1:
            step = 2 * h / (c - 1)
            lines.append(np.linspace(-h + step / 2, h - step / 2, c - 1))
        else:
            lines.append(np.zeros(1))
    return _points(centre, axes, lines)


def inverse_kinematics(fk, jac, x_target, q0, lower, upper, *, axes='xyz', q_rest=None,
                       iters=200, damping=1e-3, tol=1e-9, null_gain=0.1):
    """Damped least-squares IK of the tip position on the given axes.

    ``fk(q) -> 3-vector``, ``jac(q) -> 3 x n``.  Redundant arms are pulled
    towards ``q_rest`` in the Jacobian's null space.  Returns (q, residual [m]).
    """
    rows = [AXES[a] for a in axes]
    q = np.array(q0, dtype=float)
    q_rest = q if q_rest is None else np.asarray(q_rest, dtype=float)
    for _ in range(iters):
        e = (np.asarray(x_target) - fk(q))[rows]
        if e @ e < tol ** 2:
            break
        J = jac(q)[rows]
        JJt = J @ J.T + damping ** 2 * np.eye(len(rows))
        dq = J.T @ np.linalg.solve(JJt, e)
        N = np.eye(len(q)) - J.T @ np.linalg.solve(JJt, J)
        dq += null_gain * N @ (q_rest - q)
        q = np.clip(q + dq, lower, upper)
    e = (np.asarray(x_target) - fk(q))[rows]
    return q, float(np.linalg.norm(e))


@dataclass
class TargetSet:
    """Configurations for a task, with their task-space positions."""

    task: Task
    train_q: np.ndarray
    train_x: np.ndarray
    test_q: np.ndarray
    test_x: np.ndarray
    ik_residual_m: float


def random_stable_task(spec, gt, n_train=25, n_test=16, seed=0, max_tries=20000):
    """Targets for a robot without a Table 1 row (e.g. any URDF): random configurations
    in the joint box that are stable open loop (∂G/∂q positive definite, judged by the
    evaluation's ground truth ``gt``).  Returns (Task, TargetSet)."""
    rng = np.random.default_rng(seed)
    lo, hi = spec.lower + 0.1, spec.upper - 0.1
    Q = []
    for _ in range(max_tries):
        q = rng.uniform(lo, hi)
        if gt.is_stable(q):
            Q.append(q)
            if len(Q) == n_train + n_test:
                break
    if len(Q) < 2:
        raise ValueError(f'no configuration of {spec.name} is stable open loop in {max_tries} tries')
    Q = np.array(Q)
    k = max(1, min(n_train, len(Q) - 1))
    task = Task('random_stable', spec.name, (), (), 'xz', tuple(Q[0]), None, None, None)
    return task, TargetSet(task, Q[:k], gt.ee_position(Q[:k]), Q[k:], gt.ee_position(Q[k:]), 0.0)


def task_targets(task, kinematics, lower, upper):
    """Training and testing configurations for ``task``.

    ``kinematics`` provides ``ee_position(q)`` and ``ee_jacobian(q)`` (e.g.
    :class:`isl_ros.sim.ground_truth.GroundTruth`, used here for kinematics only).
    Each grid point is solved by IK starting from the nearest solved neighbour,
    so neighbouring targets get neighbouring configurations.
    """
    q_c = np.asarray(task.centre_q, dtype=float)
    centre = kinematics.ee_position(q_c)
    out = []
    worst = 0.0
    for P in (grid_points(centre, task.size_cm, task.counts, task.axes),
              interleaved_points(centre, task.size_cm, task.counts, task.axes)):
        order = np.argsort(np.linalg.norm(P - centre, axis=1))
        Q = np.empty((len(P), len(q_c)))
        solved = []
        for i in order:
            if solved:
                j = min(solved, key=lambda k: np.linalg.norm(P[k] - P[i]))
                q0 = Q[j]
            else:
                q0 = q_c
            Q[i], res = inverse_kinematics(kinematics.ee_position, kinematics.ee_jacobian, P[i], q0,
                                           lower, upper, axes='xyz', q_rest=q_c)
            worst = max(worst, res)
            solved.append(i)
        out.append((Q, kinematics.ee_position(Q)))
    (tq, tx), (sq, sx) = out
    return TargetSet(task, tq, tx, sq, sx, worst)
