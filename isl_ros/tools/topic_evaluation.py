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
from rclpy.parameter import Parameter
from sensor_msgs.msg import JointState

from isl_ros import wire
from isl_ros.effort_control import Tuning
from isl_ros.evaluation import outcome_summary, task_rmse
from isl_ros.goal_sets import spread_targets
from isl_ros.kinematics import Kinematics
from isl_ros.ros.arm_client import ArmClient, ArmGaveUp, StandardOptions
from isl_ros.static_pairs import StillnessDetector
from isl_ros.targets import Task, TargetSet

N_TEST = 16
# the compensator's hold (issue 12 section 1: low gains); still = |qd| below HOLD_VEL_TOL for HOLD_DWELL
HOLD_KP, HOLD_KD = 5.0, 0.1
HOLD_VEL_TOL, HOLD_DWELL, HOLD_MAX_TIME = 1e-4, 0.5, 60.0
# the evaluation's settle: |qd| below this for the dwell, within the time limit (sim s)
EVAL_VEL_TOL = 1e-5
EVAL_MAX_TIME = 60.0


def own_goals_task(spec):
    """The task of an external arm: its own goals (filled in when the babbler publishes them)."""
    task = Task('own_goals', spec.name, (), (), 'xz', tuple(np.asarray(spec.home, dtype=float)), None, None, None)
    return task, TargetSet(task, None, None, None, None, 0.0)


class TopicEvaluator:
    """The ``Evaluator`` interface of :mod:`isl_ros.report`, measured on the live arm through its topics."""

    def __init__(self, node, spin_once, spec, *, vel_tol=EVAL_VEL_TOL, max_time=EVAL_MAX_TIME, quiet=True,
                 compensator=None):
        self.spec, self.kin, self.spin_once, self.quiet = spec, Kinematics.from_spec(spec), spin_once, quiet
        self.compensator = compensator        # a CompensatorHold: its hold error at every target, too
        self.holds = []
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
            held = ''
            if self.compensator is not None:          # from where Ĝ(q*) left it: the compensator holds q*
                self.holds.append({'set': label, 'i': i, **self.compensator.measure(q, self.spin_once)})
                held = f", compensator {self.holds[-1]['status']} {self.holds[-1]['err_rad'] * 1e3:.3f} mrad"
            if not self.quiet:
                print(f'[learn] evaluating through the arm: {label} {i + 1}/{len(Q)} {outs[-1].status}{held}',
                      flush=True)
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


class CompensatorHold:
    """The compensator node (``hold``, the learned model file) at one target after another: its
    steady-state error max_j |q_j − q*_j|, still judged on the joint-state stamps."""

    def __init__(self, rt, node, spec, model_path, kp=HOLD_KP, kd=HOLD_KD):
        from isl_ros.nodes.compensator import CompensatorNode      # the node of issue 12 section 1
        limits = np.asarray(spec.torque_limits, dtype=float)
        params = {'model': model_path, 'mode': 'hold', 'kp': [float(kp)], 'kd': [float(kd)],
                  'joints': list(spec.joint_names), 'enabled': False, 'state_timeout': 1.0}
        if np.all(np.isfinite(limits)):
            params['torque_limits'] = limits.tolist()
        self.kp, self.kd, self.names = kp, kd, list(spec.joint_names)
        self.node = rt.add(CompensatorNode(context=rt.context, parameter_overrides=[
            Parameter(k, value=v) for k, v in params.items()]))
        self.pub_ref = node.create_publisher(JointState, 'compensator/reference', wire.STATE)
        node.create_subscription(JointState, wire.JOINT_STATES, self._on_state, wire.STATE)
        self.states = []

    def _on_state(self, js):
        if self.states is not None and list(js.name) == self.names:
            self.states.append((js.header.stamp.sec + js.header.stamp.nanosec * 1e-9, np.array(js.position),
                                np.array(js.velocity) if len(js.velocity) else None))

    def measure(self, q_ref, spin_once, max_time=HOLD_MAX_TIME):
        """Enable the compensator at q_ref (it latches the arm's configuration), send q_ref as its
        reference, wait until still (after 0.5 s) or ``max_time`` sim s; disable it again."""
        self.states = []
        self.node.set_parameters([Parameter('enabled', value=True)])
        self.pub_ref.publish(JointState(name=self.names, position=[float(v) for v in q_ref]))
        det, t0, pair, seen = StillnessDetector(HOLD_VEL_TOL, HOLD_DWELL), None, None, 0
        end = time.monotonic() + 600.0
        while pair is None and time.monotonic() < end:
            spin_once(0.02)
            for t, q, qd in self.states[seen:]:
                t0 = t if t0 is None else t0
                if t - t0 >= 0.5:
                    pair = pair or det.update(t, q, qd)
            seen = len(self.states)
            if t0 is not None and self.states and self.states[-1][0] - t0 > max_time:
                break
        self.node.set_parameters([Parameter('enabled', value=False)])
        q = pair.q if pair is not None else (self.states[-1][1] if self.states else np.full(len(q_ref), np.nan))
        return {'status': 'settled' if pair is not None else 'timeout',
                'err_rad': float(np.max(np.abs(q - np.asarray(q_ref)))), 'q': np.asarray(q).tolist()}


def hold_summary(holds, kp, kd):
    """The compensator's hold errors over every target (failures counted with their error)."""
    err = np.array([h['err_rad'] for h in holds], dtype=float)
    return {'kp': kp, 'kd': kd, 'n_targets': len(holds), 'settled': sum(h['status'] == 'settled' for h in holds),
            'max_err_rad': float(np.max(err)) if len(err) else None,
            'rms_err_rad': float(np.sqrt(np.mean(err ** 2))) if len(err) else None,
            'median_err_rad': float(np.median(err)) if len(err) else None, 'targets': holds,
            'measure': 'max_j |q_j - q*_j| once still (|qd| < 1e-4 rad/s for 0.5 s), compensator hold mode'}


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
    targets = external_targets(plan.spec, samples, goals, getattr(live.args, 'test_targets', N_TEST))
    comp = CompensatorHold(live.rt, live.monitor.node, plan.spec, plan.model_path)
    ev = TopicEvaluator(live.monitor.node, lambda t: live.rt.spin_once(t), plan.spec, quiet=live.args.quiet,
                        compensator=comp)
    info = {'evaluation_through': 'the standard topics (no ground truth): open-loop task error of Ĝ(q*) held '
                                  'on the arm, tip by the URDF kinematics, every target counted',
            'test_targets_from': 'configurations the arm settled at while learning, away from the goals'}
    return ev, targets, info
