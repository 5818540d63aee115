"""Goal sets Q* for the paper's Table 1: task-space grids mapped to configurations.

The paper places its targets on regular grids in task space and uses "the
corresponding joint configurations" as goals (Sec. V-A).  Mapping a grid to
configurations needs the arm's *kinematics* only (:class:`isl_ros.kinematics.
Kinematics`: forward kinematics and tip Jacobian read from the URDF's joints,
never its masses), so the learner still starts from scratch.  Testing
targets sit on the interleaved grid (cell centres), so they are separate from
the training targets but inside the trained region.

**How the Table 1 layouts were chosen** (fixed, documented data, like an
experiment's design): the paper's Fig. 4 does not give its grid centres, so
``bench/find_task_centres.py`` searched, once, a centre configuration per row
with the simulator's ground truth, such that every grid point is reachable,
open-loop stable and needs a torque within 80 % of the largest |G_j| over the
joint range (an SST estimated from explored torques lies inside the true one,
so a target on its edge could never be commanded).  Its result is the
``centre_q`` column of :data:`TABLE1`; since then nothing reads ground truth
to make these goals, and nothing on the learning side (babbler, learner, goal
selection) evaluates stability or torques.  Goals for an arm without a Table 1
row come from what the arm itself shows (:mod:`isl_ros.goal_sets`).

The evaluation side checks every target's open-loop stability (∂G/∂q positive
definite) with ground truth; unstable ones are named, never dropped silently.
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


# Table 1 of the paper.  The centre configurations are our fixed design (module
# docstring: chosen once by `python bench/find_task_centres.py` with ground truth,
# stable and away from the SST's edge; the paper's Fig. 4 is not reproducible from
# its text).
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


def solve_grid(kinematics, P, q_start, lower, upper, *, q_rest=None):
    """IK of every task-space point of ``P`` (rows), each started from the nearest solved neighbour.

    Neighbouring points get neighbouring configurations; the first (nearest to
    the tip at ``q_start``) starts from ``q_start``.  Returns (Q, worst IK residual [m]).
    """
    q_c = np.asarray(q_start, dtype=float)
    centre = kinematics.ee_position(q_c)
    order = np.argsort(np.linalg.norm(P - centre, axis=1))
    Q = np.empty((len(P), len(q_c)))
    solved, worst = [], 0.0
    for i in order:
        q0 = Q[min(solved, key=lambda k: np.linalg.norm(P[k] - P[i]))] if solved else q_c
        Q[i], res = inverse_kinematics(kinematics.ee_position, kinematics.ee_jacobian, P[i], q0,
                                       lower, upper, axes='xyz', q_rest=q_c if q_rest is None else q_rest)
        worst = max(worst, res)
        solved.append(i)
    return Q, worst


def _kinematics(obj):
    """URDF kinematics for a spec; an object that also knows the statics (ground truth) gives only its spec."""
    from isl_ros.kinematics import Kinematics
    if hasattr(obj, 'gravity_torque'):             # e.g. GroundTruth: its kinematics, read from the URDF
        return Kinematics.from_spec(obj.spec)
    if hasattr(obj, 'ee_jacobian'):
        return obj
    return Kinematics.from_spec(obj)


def task_targets(task, spec, lower=None, upper=None):
    """Training and testing configurations for ``task`` (a Table 1 row).

    ``spec`` is the robot's :class:`RobotSpec` (its URDF's kinematics are used,
    :class:`isl_ros.kinematics.Kinematics`) or a kinematics object with
    ``ee_position(q)``, ``ee_jacobian(q)``, ``lower`` and ``upper``.  Given a
    ground-truth object (one with ``gravity_torque``), only its ``spec`` is
    used: goals never come from the statics.  ``lower``/``upper`` default to
    the joint limits.
    Each grid point is solved by IK starting from the nearest solved neighbour.
    """
    kin = _kinematics(spec)
    lower = np.asarray(kin.lower if lower is None else lower, dtype=float)
    upper = np.asarray(kin.upper if upper is None else upper, dtype=float)
    q_c = np.asarray(task.centre_q, dtype=float)
    centre = kin.ee_position(q_c)
    out, worst = [], 0.0
    for P in (grid_points(centre, task.size_cm, task.counts, task.axes),
              interleaved_points(centre, task.size_cm, task.counts, task.axes)):
        Q, res = solve_grid(kin, P, q_c, lower, upper)
        worst = max(worst, res)
        out.append((Q, kin.ee_position(Q)))
    (tq, tx), (sq, sx) = out
    return TargetSet(task, tq, tx, sq, sx, worst)
