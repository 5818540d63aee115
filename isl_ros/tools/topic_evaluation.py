"""Evaluation of a learned Ĝ on an arm that only speaks the standard topics: no ground truth.

``learn --interface standard --external --urdf FILE`` learns from an arm nobody modelled; its
URDF gives kinematics only (joint names, limits, the tip), its masses may be wrong and are never
read.  What can still be measured, through ``joint_states`` and ``effort_controller/commands``:

* **the open-loop task error** (the paper's measure, :class:`TopicEvaluator`): for each target
  q*, the arm is moved to q* physically (a PD hold with the feed-forward Ĝ(q*), refined by the
  torque it measured at rest), then Ĝ(q*) is commanded alone and the arm settles; the distance
  of the tip (URDF kinematics) from where q* puts it counts for **every** target, wherever the
  arm ended (a joint limit, or still creeping at the time limit);
* **the compensator's closed-loop hold error** (:func:`compensator_hold_errors`): the compensator
  node with the learned model in ``hold`` mode, at each target in turn.

Targets: training = the goals the babbler picked (``isl/goals``); testing =
configurations the arm settled at during learning, spread out, away from the goals
(:func:`isl_ros.goal_sets.spread_targets`: seen by the learner, but not goals).  Torque errors
against an exact G cannot be measured and are NaN in metrics.json (same keys).
"""
import time

import numpy as np

from isl_ros import wire
from isl_ros.effort_control import Tuning
from isl_ros.evaluation import outcome_summary, task_rmse
from isl_ros.goal_sets import spread_targets
from isl_ros.kinematics import Kinematics
from isl_ros.ros.arm_client import ArmClient, ArmGaveUp, StandardOptions
from isl_ros.targets import Task, TargetSet

N_TEST = 16
# the evaluation's settle: |qd| below this for the dwell, within the time limit (sim s)
EVAL_VEL_TOL = 1e-5
EVAL_MAX_TIME = 60.0


def own_goals_task(spec):
    """The task of an external arm: its own goals (filled in when the babbler publishes them)."""
    task = Task('own_goals', spec.name, (), (), 'xz', tuple(np.asarray(spec.home, dtype=float)), None, None, None)
    return task, TargetSet(task, None, None, None, None, 0.0)


class TopicEvaluator:
    """The ``Evaluator`` interface of :mod:`isl_ros.report`, measured on the live arm through its topics."""

    def __init__(self, node, spin_once, spec, *, vel_tol=EVAL_VEL_TOL, max_time=EVAL_MAX_TIME, quiet=True):
        self.spec, self.kin, self.spin_once, self.quiet = spec, Kinematics.from_spec(spec), spin_once, quiet
        tuning = Tuning(vel_tol=vel_tol, max_time=max_time)
        self.settle_kw = {'vel_tol': vel_tol, 'hold_time': tuning.dwell, 'max_time': max_time}
        self.client = ArmClient(node, 'standard', ids=wire.CLIENT_IDS, arm_node='', reply_timeout=max_time,
                                standard=StandardOptions.from_spec(spec, tuning))
        end = time.monotonic() + 30.0
        while not self.client.ready():
            if time.monotonic() > end:
                raise SystemExit('evaluation: no arm on joint_states / effort_controller/commands within 30 s')
            spin_once(0.05)

    @property
    def robot_time_s(self):
        return self.client.counters['robot_time_s']

    def hold_open_loop(self, q, tau):
        """Move the arm to q (PD + feed-forward), then command ``tau`` alone until it settles."""
        try:
            return self.client.wait(self.spin_once, lambda done: self.client.reset(q, done, tau_ff=tau),
                                    timeout=600.0)
        except ArmGaveUp as exc:
            raise SystemExit(f'evaluation through the arm: {exc}') from None

    def evaluate_targets(self, predict, Q, label):
        """Open-loop task errors at every target of Q (the dict of ``Evaluator.evaluate_targets``)."""
        Q = np.atleast_2d(Q)
        tau_hat = np.atleast_2d(predict(Q))
        outs = []
        for i, (q, t) in enumerate(zip(Q, tau_hat)):
            outs.append(self.hold_open_loop(q, t))
            if not self.quiet:
                print(f'[learn] evaluating through the arm: {label} {i + 1}/{len(Q)} {outs[-1].status}', flush=True)
        reached = np.array([o.q for o in outs])
        status = [o.status for o in outs]
        speed = np.array([float(np.max(np.abs(o.qd))) for o in outs])
        d = np.linalg.norm(self.kin.ee_position(reached) - self.kin.ee_position(Q), axis=1)
        summary = outcome_summary(d, status, speed)
        summary['unstable_targets'] = []            # unknown without the statics; every target counts anyway
        nan = np.full(len(Q), np.nan)
        return {
            'label': label, 'q': Q, 'x': self.kin.ee_position(Q), 'reached_q': reached,
            'reached_x': self.kin.ee_position(reached), 'task_error_m': d, 'status': status,
            'final_speed_rad_s': speed, 'stable': np.array([s == 'settled' for s in status]),
            'held': np.array([s == 'settled' for s in status]), 'tau_hat': tau_hat, 'G': np.full_like(tau_hat, np.nan),
            'torque_error_nm': nan, 'task_rmse_m': task_rmse(d), 'torque_rmse_nm': float('nan'),
            'unstable_targets': [], 'summary': summary,
        }

    def torque_rmse_grid(self, predict, *, visited=None, **_):
        """No exact G to compare with: NaN (the keys stay)."""
        return {'grid_points': 0, 'torque_rmse_full_nm': float('nan'), 'torque_rmse_visited_nm': float('nan'),
                'visited_grid_points': 0}


def external_targets(spec, samples, goals, n_test=N_TEST):
    """Training targets = the goals; testing = spread-out settled configurations away from them."""
    if goals is None or not len(goals):
        raise SystemExit('--external: the babbler published no goals (isl/goals); nothing to evaluate on')
    n = spec.n
    Q = np.asarray(samples, dtype=float)[:, 2 + n:] if len(samples) else np.zeros((0, n))
    kin = Kinematics.from_spec(spec)
    test = spread_targets(Q, n_test, away_from=goals, lower=spec.lower, upper=spec.upper)
    task, targets = own_goals_task(spec)
    goals = np.asarray(goals, dtype=float)
    return TargetSet(task, goals, kin.ee_position(goals), test, kin.ee_position(test) if len(test) else test, 0.0)


def evaluate_external(live, plan, samples, goals):
    """(evaluator, targets, metrics entries) of an external arm, measured through its topics."""
    targets = external_targets(plan.spec, samples, goals)
    ev = TopicEvaluator(live.monitor.node, lambda t: live.rt.spin_once(t), plan.spec, quiet=live.args.quiet)
    info = {'evaluation_through': 'the standard topics (no ground truth): open-loop task error of Ĝ(q*) held '
                                  'on the arm, tip by the URDF kinematics, every target counted',
            'test_targets_from': 'configurations the arm settled at while learning, away from the goals'}
    return ev, targets, info
