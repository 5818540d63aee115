"""Evaluation of a learned inverse statics model Ĝ -- the only place (besides
benchmarks) that uses the simulator's ground truth.

* Task-space error (the paper's measure, Table 1): for each target q*, place
  the arm at q* at rest, command Ĝ(q*) open loop, let it settle, and measure
  the tip's distance from where q* puts it.  **Every target counts** (issue
  11): one where the arm does not settle counts with the distance of wherever
  it ended -- at the joint limit it ran into, or where it was when the settle's
  time limit ran out (``timeout``: still creeping).  ``task_rmse_m`` is the
  RMSE over all targets of a set; the counts (settled / joint limit / timeout)
  and the creeping targets are reported beside it.
* Targets that cannot be held open loop (∂G/∂q not positive definite, judged
  by ground truth) are named (``unstable_targets``) and still count in
  ``task_rmse_m`` with wherever the arm ended; ``task_rmse_holdable_m`` is the
  RMSE over the other targets, reported with how many it leaves out.  (All
  Table 1 targets are stable, so there both are the same.)
* Torque RMSE of Ĝ against the exact G [Nm], on a grid over the whole joint
  range and over the visited region (grid points within ``visit_radius`` of a
  configuration the learner was trained on).
"""
import numpy as np

from isl_ros.kinematics import Kinematics
from isl_ros.metrics import rmse
from isl_ros.sim.arm_sim import ArmSim
from isl_ros.sim.ground_truth import GroundTruth

# Sim seconds the evaluation's open-loop settle may take before a target counts
# as 'timeout' (still creeping; its error is taken where the arm is then).
# Measured (``python bench/settle_time.py``, bench/results/settle_time.md): the
# exact G plus a torque error of 1e-3, 1e-2 or 1e-1 Nm in 8 directions at every
# Table 1 target of the 2R/3R/4R settles (|qd| < 1e-6 rad/s for 0.2 s) within
# 53 s (the 4R's weakly stable targets at 0.1 Nm; within 15 s for errors up to
# 1e-2 Nm); the former 20 s left 6 of those settles creeping, 60 s none.  The
# random stable targets of arms without a Table 1 row (``learn --urdf``) include
# targets with stiffness down to 0.003 Nm/rad that need up to 233 s: those are
# reported as creeping, counted where they were.
SETTLE_MAX_TIME = 60.0
SETTLE_VEL_TOL = 1e-6
SETTLE_HOLD_TIME = 0.2
STATUSES = ('settled', 'joint_limit', 'timeout')


def joint_grid(lower, upper, points_per_joint):
    """A regular grid over the joint box (rows are configurations)."""
    lines = [np.linspace(lo, hi, points_per_joint) for lo, hi in zip(lower, upper)]
    return np.stack([m.ravel() for m in np.meshgrid(*lines, indexing='ij')], axis=1)


def task_rmse(errors):
    """RMSE [m] over every target's tip distance (failures included); nan for no target."""
    e = np.asarray(errors, dtype=float)
    return float(np.sqrt(np.mean(e ** 2))) if e.size else float('nan')


def outcome_summary(errors, status, speed=None, stable=None):
    """Counts and the all-target RMSE of one target set (the dict metrics.json holds per set).

    ``errors`` tip distances [m], ``status`` per target ('settled', 'joint_limit',
    'timeout'), ``speed`` max |qd| [rad/s] when the settle ended, ``stable``
    ground truth's open-loop stability per target.
    """
    e = np.asarray(errors, dtype=float)
    status = list(status)
    speed = np.zeros(len(e)) if speed is None else np.asarray(speed, dtype=float)
    out = {'n_targets': int(len(e)), **{s: int(sum(x == s for x in status)) for s in STATUSES},
           'task_rmse_m': task_rmse(e), 'task_max_m': float(e.max()) if e.size else float('nan'),
           'joint_limit_targets': [i for i, s in enumerate(status) if s == 'joint_limit'],
           'creeping': [{'i': i, 'task_error_m': float(e[i]), 'speed_rad_s': float(speed[i])}
                        for i, s in enumerate(status) if s == 'timeout']}
    if stable is not None:
        stable = np.asarray(stable, dtype=bool)
        out['unstable_targets'] = [int(i) for i in np.flatnonzero(~stable)]
        out['task_rmse_holdable_m'] = task_rmse(e[stable])
    return out


class Evaluator:
    """Ground-truth judge for one robot (owns a private ArmSim and GroundTruth).

    Tip positions come from the URDF's kinematics (:class:`isl_ros.kinematics.Kinematics`,
    exact), torques and stability from ground truth.  ``payload`` [kg]: the point mass at
    the tip the arm carries (the judge's arm and G carry it too; ``learn --payload-change``
    judges with the final one).
    """

    def __init__(self, spec, *, settle_max_time=SETTLE_MAX_TIME, vel_tol=SETTLE_VEL_TOL,
                 hold_time=SETTLE_HOLD_TIME, payload=0.0):
        self.spec = spec
        self.gt = GroundTruth(spec, payload=payload)
        self.kin = Kinematics.from_spec(spec)
        self.sim = ArmSim(spec, payload=payload)
        self.settle_kw = dict(vel_tol=vel_tol, hold_time=hold_time, max_time=settle_max_time)

    @property
    def payload(self):
        return self.gt.payload

    def set_payload(self, kg):
        """Judge an arm carrying ``kg`` at the tip from now on (ValueError if negative or not finite)."""
        self.gt.set_payload(kg)
        self.sim.set_payload(kg)

    def close(self):
        self.gt.close()
        self.sim.close()

    def stable_mask(self, Q):
        return np.array([self.gt.is_stable(q) for q in np.atleast_2d(Q)], dtype=bool)

    def hold(self, Q, tau, *, with_speed=False):
        """Place the arm at each q, command tau open loop; settled (or final) configurations and statuses.

        With ``with_speed`` also the max joint speed [rad/s] when each settle ended.
        """
        Q = np.atleast_2d(Q)
        out, status, speed = np.empty_like(Q), [], np.empty(len(Q))
        for i, (q, t) in enumerate(zip(Q, np.atleast_2d(tau))):
            self.sim.reset(q)
            r = self.sim.settle(t, **self.settle_kw)
            out[i] = r.q
            status.append(r.status)
            speed[i] = float(np.max(np.abs(r.qd)))
        return (out, status, speed) if with_speed else (out, status)

    def task_errors(self, Q, tau_hat, *, with_speed=False):
        """Per-target tip distance [m] after holding Ĝ(q*) open loop (wherever the arm ended), and statuses."""
        Q = np.atleast_2d(Q)
        reached, status, speed = self.hold(Q, tau_hat, with_speed=True)
        d = np.linalg.norm(self.kin.ee_position(reached) - self.kin.ee_position(Q), axis=1)
        return (d, reached, status, speed) if with_speed else (d, reached, status)

    def curve_point(self, Q, tau_hat, n_train):
        """One learning-curve point: (training task RMSE [m], testing task RMSE [m], torque RMSE [Nm]).

        ``Q`` stacks the training targets (the first ``n_train`` rows) and the testing
        targets; ``tau_hat`` is Ĝ at each.  Both task RMSEs are over **every**
        target of the set, as :meth:`evaluate_targets` (a target that hits a limit
        or creeps counts where the arm ended).  The one place the learning curve's
        measure is defined (``learn``'s monitor and the benchmarks call it).
        """
        d, _, _ = self.task_errors(Q, tau_hat)
        return (task_rmse(d[:n_train]), task_rmse(d[n_train:]),
                rmse(tau_hat, self.gt.gravity_torque(Q)))

    def evaluate_targets(self, predict, Q, label):
        """Everything about one target set: errors, stability, statuses, counts (a dict).

        ``task_rmse_m`` and ``summary`` (:func:`outcome_summary`) count every target;
        ``held`` (stable and settled) only marks targets, it is no measure.
        """
        Q = np.atleast_2d(Q)
        tau_hat = predict(Q)
        G = self.gt.gravity_torque(Q)
        stable = self.stable_mask(Q)
        d, reached, status, speed = self.task_errors(Q, tau_hat, with_speed=True)
        summary = outcome_summary(d, status, speed, stable)
        return {
            'label': label, 'q': Q, 'x': self.kin.ee_position(Q), 'reached_q': reached,
            'reached_x': self.kin.ee_position(reached), 'task_error_m': d, 'status': status,
            'final_speed_rad_s': speed, 'stable': stable, 'held': stable & np.array([s == 'settled' for s in status]),
            'tau_hat': tau_hat, 'G': G, 'torque_error_nm': np.linalg.norm(tau_hat - G, axis=1),
            'task_rmse_m': summary['task_rmse_m'], 'torque_rmse_nm': rmse(tau_hat, G),
            'unstable_targets': summary['unstable_targets'], 'summary': summary,
        }

    def torque_rmse_grid(self, predict, *, points_per_joint=None, visited=None, visit_radius=0.3):
        """Torque RMSE over a joint grid (whole range) and over its visited part."""
        n = self.spec.n
        ppj = points_per_joint or {1: 200, 2: 41, 3: 15, 4: 9}.get(n, 6)
        Q = joint_grid(self.spec.lower, self.spec.upper, ppj)
        G = self.gt.gravity_torque(Q)
        P = predict(Q)
        res = {'grid_points': len(Q), 'torque_rmse_full_nm': rmse(P, G)}
        if visited is not None and len(visited):
            from scipy.spatial import cKDTree
            dist, _ = cKDTree(np.atleast_2d(visited)).query(Q)
            m = dist <= visit_radius
            res['visited_grid_points'] = int(m.sum())
            res['torque_rmse_visited_nm'] = rmse(P[m], G[m]) if m.any() else float('nan')
        return res


def random_stable_targets(spec, gt, n_train=25, n_test=16, seed=0, max_tries=20000):
    """EVALUATION ONLY: random configurations in the joint box that are stable open loop
    (∂G/∂q positive definite, judged by the ground truth ``gt``), as targets to judge a
    model on a robot without a Table 1 row (e.g. any URDF).  Returns (Task, TargetSet).

    These must never become the babbler's goals: they were chosen with the
    statics.  Goals come from what the arm shows (:mod:`isl_ros.goal_sets`).
    """
    from isl_ros.targets import Task, TargetSet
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
    kin = Kinematics.from_spec(spec)
    task = Task('random_stable', spec.name, (), (), 'xz', tuple(Q[0]), None, None, None)
    return task, TargetSet(task, Q[:k], kin.ee_position(Q[:k]), Q[k:], kin.ee_position(Q[k:]), 0.0)
