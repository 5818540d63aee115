"""Goal sets Q* from what the arm itself showed -- no ground truth (issue 11).

Goal Babbling (Alg. 1) needs goal configurations.  For the paper's Table 1 they
are fixed, documented grids (:mod:`isl_ros.targets`).  For any other arm the
learning side knows only its URDF's kinematics and what it observed, so goals
come from one of:

* :func:`choose_goals`: a spread-out subset of the configurations the arm
  **settled at** (e.g. during the SST exploration, under constant torques).
  Each was held still open loop by a torque the arm was given, so each is an
  observed equilibrium -- nothing is judged by a model or by ground truth.
  The subset is chosen by farthest-point sampling, so the goals cover the
  region the arm showed instead of clustering where it rests most often.
* :func:`box_goals`: a task-space box given by the user, mapped to
  configurations by inverse kinematics on :class:`isl_ros.kinematics.Kinematics`
  (joint geometry only).  Whether a box goal is stable open loop is not known
  here (that needs the statics); Goal Babbling then learns what it can reach.

The babbler calls ``choose_goals(settled_q, k)`` when it has no goals.
"""
import numpy as np

from isl_ros.targets import AXES, grid_points, solve_grid

DEFAULT_GOALS = 25          # the Table 1 training sets have 25 goals (5 x 5)


def farthest_point_subset(X, k, first=None):
    """Indices of ``k`` rows of X chosen greedily, each the farthest from those chosen so far.

    Starts from row ``first`` (default: the row nearest the mean).  Deterministic.
    """
    X = np.asarray(X, dtype=float)
    if X.ndim != 2 or not len(X):
        raise ValueError('need at least one row')
    k = min(int(k), len(X))
    if k < 1:
        raise ValueError('k must be >= 1')
    i0 = int(np.argmin(np.linalg.norm(X - X.mean(axis=0), axis=1))) if first is None else int(first)
    chosen = [i0]
    d = np.linalg.norm(X - X[i0], axis=1)
    while len(chosen) < k:
        i = int(np.argmax(d))
        if d[i] <= 0:
            break                        # only duplicates left
        chosen.append(i)
        d = np.minimum(d, np.linalg.norm(X - X[i], axis=1))
    return np.array(chosen)


def choose_goals(settled_q, k=DEFAULT_GOALS, *, lower=None, upper=None, limit_margin=0.05, min_separation=1e-3):
    """``k`` spread-out goal configurations among those the arm settled at.

    ``settled_q`` (N, n): configurations where the arm came to rest (e.g. the
    SST exploration's settled samples).  Rows that are not finite, or within
    ``limit_margin`` rad of a joint limit (an arm resting against a stop is not
    an equilibrium of its torque alone), are left out; of configurations closer
    than ``min_separation`` rad only one is kept.  Returns a (m, n) array,
    m = min(k, what is left); raises ValueError if nothing is left.
    """
    Q = np.asarray(settled_q, dtype=float)
    if Q.ndim != 2 or Q.shape[0] == 0:
        raise ValueError('choose_goals needs settled configurations (N, n), got none')
    keep = np.all(np.isfinite(Q), axis=1)
    if lower is not None:
        keep &= np.all(Q >= np.asarray(lower, dtype=float) + limit_margin, axis=1)
    if upper is not None:
        keep &= np.all(Q <= np.asarray(upper, dtype=float) - limit_margin, axis=1)
    Q = Q[keep]
    if not len(Q):
        raise ValueError('no settled configuration is away from the joint limits: explore more before choosing goals')
    idx = farthest_point_subset(Q, k)
    goals = [Q[i] for i in idx]
    out = []
    for g in goals:
        if all(np.linalg.norm(g - h) >= min_separation for h in out):
            out.append(g)
    return np.array(out)


def spread_targets(Q, k, *, away_from=None, min_distance=0.05, lower=None, upper=None, limit_margin=0.05):
    """``k`` spread-out rows of Q (farthest-point subset) at least ``min_distance`` rad from every
    row of ``away_from`` and ``limit_margin`` inside the limits: e.g. test targets among the
    configurations an arm settled at, apart from its goals.  May return fewer (or none)."""
    Q = np.atleast_2d(np.asarray(Q, dtype=float))
    keep = np.all(np.isfinite(Q), axis=1)
    if lower is not None:
        keep &= np.all(Q >= np.asarray(lower, dtype=float) + limit_margin, axis=1)
    if upper is not None:
        keep &= np.all(Q <= np.asarray(upper, dtype=float) - limit_margin, axis=1)
    if away_from is not None and len(away_from):
        A = np.atleast_2d(np.asarray(away_from, dtype=float))
        keep &= np.linalg.norm(Q[:, None, :] - A[None], axis=2).min(axis=1) >= min_distance
    Q = Q[keep]
    if not len(Q):
        return Q
    return Q[farthest_point_subset(Q, k)]


def box_goals(kinematics, centre, size_m, counts, axes='xyz', *, q_start=None, settled_q=None,
              max_residual=1e-4):
    """Goal configurations for a user-given task-space box (a regular grid), by IK on the URDF's kinematics.

    ``centre`` [m] the box centre (3 values), ``size_m`` its extent along each
    of ``axes`` [m], ``counts`` grid points per axis.  IK starts from
    ``q_start``, or else from the configuration in ``settled_q`` whose tip is
    nearest the centre (what the arm showed).  Grid points the IK cannot reach
    within ``max_residual`` [m] are dropped.  Returns (Q (m, n), X (m, 3), dropped indices).
    """
    if len(size_m) != len(axes) or len(counts) != len(axes) or any(a not in AXES for a in axes):
        raise ValueError(f'size_m and counts need one value per axis of {axes!r}')
    centre = np.asarray(centre, dtype=float)
    if q_start is None:
        if settled_q is None or not len(settled_q):
            raise ValueError('box_goals needs q_start or settled configurations to start the IK from')
        S = np.asarray(settled_q, dtype=float)
        q_start = S[np.argmin(np.linalg.norm(kinematics.ee_position(S) - centre, axis=1))]
    P = grid_points(centre, [100.0 * s for s in size_m], counts, axes)
    Q, _ = solve_grid(kinematics, P, q_start, kinematics.lower, kinematics.upper)
    X = kinematics.ee_position(Q)
    res = np.linalg.norm(X - P, axis=1)
    ok = res <= max_residual
    return Q[ok], X[ok], [int(i) for i in np.flatnonzero(~ok)]
