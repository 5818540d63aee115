"""compensator node: applies a learned Ĝ to any effort-controlled arm (contract: msgs_doc/compensator.md).

Every accepted ``joint_states`` message gives exactly one command on
``effort_controller/commands`` (no timer in between): ``compensate``
τ = Ĝ(q), or ``hold`` τ = Ĝ(q) + Kp (q_ref − q) − Kd q̇.  The law, the joint
matching and the safety gate are :mod:`isl_ros.compensation`; the model comes
from a file (reloaded when it changes) or from the live learner
(:mod:`isl_ros.ros.model_stream`).  With ``learn_while_working`` every still
segment under the compensator is a measured static pair, sent to the learner
on ``isl/samples`` (:mod:`isl_ros.static_pairs`).
"""
import time

import numpy as np
from rcl_interfaces.msg import SetParametersResult
from rclpy.node import Node
from rclpy.parameter import Parameter
from sensor_msgs.msg import JointState
from diagnostic_msgs.msg import DiagnosticArray
from std_msgs.msg import Float64MultiArray
from std_srvs.srv import SetBool

from isl_ros import wire
from isl_ros.compensation import (MODES, JointMatcher, ModelMismatch, Rejected, UnsafeCommand, VelocityEstimate,
                                  check_model, control_torque, model_joint_names, safe_command)
from isl_ros.ros.diagnostics import ERROR, OK, WARN, RejectCounter, status_array
from isl_ros.ros.model_stream import ModelFileWatcher, ModelFollower
from isl_ros.ros.params import Param, ParameterError, declare_params, per_joint
from isl_ros.ros.runtime import run_node
from isl_ros.static_pairs import DEFAULT_VEL_TOL, StillnessDetector

REFERENCE = '~/reference'
ENABLE = '~/enable'


def _positive(v):
    return bool(np.all(np.asarray(v) > 0))


PARAMS = (
    Param('mode', 'hold', "control law: 'compensate' τ = Ĝ(q) (hand guiding); 'hold' τ = Ĝ(q) + Kp (q_ref − q) − Kd q̇",
          choices=MODES, read_only=True),
    Param('model', '', 'model file written by learn, batch or the learner (reloaded when it changes on disk); '
          "'' = follow the live learner on isl/model", read_only=True),
    Param('kp', [5.0], 'hold: stiffness Kp [Nm/rad]', kind='floats', per_joint=True, range=(0, None),
          read_only=True),
    Param('kd', [0.1], 'hold: damping Kd [Nm s/rad] (a sampled velocity feedback needs Kd·Δt/I < ~1 on the '
          'lightest joint)', kind='floats', per_joint=True, range=(0, None), read_only=True),
    Param('joints', [''], "joint names, in the order of the commands; [''] = the order of the first joint state "
          '(joints are always matched by name)', kind='strs', read_only=True),
    Param('torque_limits', [], 'clamp |τ_j| to this [Nm] (counted); [] = no clamp (finite values only)',
          kind='floats', per_joint=True, check=_positive, message='must be > 0', read_only=True),
    Param('max_position', 100.0, 'joint states and references with any |q_j| beyond this [rad] are implausible '
          'and rejected', range=(1e-3, None), read_only=True),
    Param('max_velocity', 100.0, 'joint states with any |q̇_j| beyond this [rad/s] are implausible and rejected',
          range=(1e-3, None), read_only=True),
    Param('state_timeout', 0.25, 'no accepted joint state for this long [s, wall clock] = stale: nothing is '
          'commanded; when states return the compensator re-enables (hold: q_ref = the configuration then)',
          range=(1e-3, None), read_only=True),
    Param('enabled', True, 'commanding (also switched by the ~/enable service)'),
    Param('learn_while_working', False, 'publish every still segment under the compensator as a static pair '
          '(τ_applied, q) on isl/samples', read_only=True),
    Param('still_vel_tol', DEFAULT_VEL_TOL, 'learn_while_working: every |q̇_j| below this [rad/s] is still',
          range=(1e-9, None), read_only=True),
    Param('still_dwell', 0.5, 'learn_while_working: still for this long [s, on the stamps] = a static pair',
          range=(0.0, None), read_only=True),
    Param('still_pos_tol', 0.0, 'learn_while_working: no joint further than this [rad] from the segment mean '
          '(catches a slow creep); 0 = off', range=(0.0, None), read_only=True),
    Param('model_poll_period', 0.2, "seconds between checks of the 'model' file for a new version",
          range=(0.01, 1.0), read_only=True),
    Param('view', False, 'live view: a Foxglove WebSocket server on localhost streaming the joint states and '
          'Ĝ(q) next to the command sent (isl_ros/view.py)', read_only=True),
    Param('view_port', 8765, 'port of the view server (0 = any free port)', range=(0, 65535), read_only=True),
    Param('diagnostics_period', 1.0, 'seconds between diagnostics', range=(0.05, None), read_only=True),
)


def _stamp(msg):
    return msg.header.stamp.sec + 1e-9 * msg.header.stamp.nanosec


class CompensatorNode(Node):
    """Gravity compensation / PD hold with a learned Ĝ, one command per joint state."""

    def __init__(self, **kwargs):
        kwargs.setdefault('node_name', 'compensator')
        super().__init__(**kwargs)
        try:
            self._setup()
        except ParameterError:
            self.destroy_node()
            raise

    # ------------------------------------------------------------------ set-up
    def _setup(self):
        self.cfg = cfg = declare_params(self, PARAMS)
        self.rejects = RejectCounter(self)
        self.matcher = JointMatcher(cfg.joints, cfg.max_position, cfg.max_velocity, adopt=self._adopt_joints)
        self.vel = VelocityEstimate()
        self.detector = StillnessDetector(cfg.still_vel_tol, cfg.still_dwell, cfg.still_pos_tol or None)
        self.source = wire.source_id(self.get_fully_qualified_name())
        self.enabled, self.error = cfg.enabled, ''
        self.view = self.loaded = self.pending = None
        self.kp = self.kd = self.limits = None
        self.q_ref, self.last_cmd, self.last_stamp = None, None, None
        self.last_good, self.stale = None, False
        self.counts = dict(states=0, commands_sent=0, clamps=0, unsafe_refused=0, stale_periods=0,
                           time_resets=0, references=0, samples_published=0, states_without_model=0)
        self.seq = 0
        if self.matcher.joints is not None:
            self._expand_gains(raise_errors=True)
        self._setup_model()
        self.pub_cmd = self.create_publisher(Float64MultiArray, wire.EFFORT_COMMANDS, wire.STATE)
        self.pub_diag = self.create_publisher(DiagnosticArray, wire.DIAGNOSTICS, wire.STATE)
        self.pub_samples = self.create_publisher(Float64MultiArray, wire.SAMPLES, wire.RELIABLE)
        self.create_subscription(JointState, wire.JOINT_STATES, self._on_state, wire.STATE)
        self.create_subscription(JointState, REFERENCE, self._on_reference, wire.STATE)
        self.create_service(SetBool, ENABLE, self._on_enable)
        self.add_on_set_parameters_callback(self._on_set_parameters)
        self.create_timer(min(0.5, max(0.02, cfg.state_timeout / 2)), self._check_stale)
        self.create_timer(cfg.diagnostics_period, self._publish_diagnostics)
        self.get_logger().info(f"compensator: mode {cfg.mode}, model {self._model_source()}, "
                               f"joints {self.matcher.joints or '(from the first joint state)'}, "
                               f"{'enabled' if self.enabled else 'disabled'}")
        if cfg.torque_limits.size == 0:
            self.get_logger().warning("no 'torque_limits': commands are checked for finiteness only, not clamped")
        self.live_view = self._start_view() if cfg.view else None

    def _start_view(self):
        """``view``: the Foxglove server; a port in use stops the node naming the parameter."""
        from isl_ros.view import LiveView           # optional: foxglove-sdk is loaded only for a view
        try:
            view = LiveView(None, port=self.cfg.view_port, name='isl_ros compensator')
        except ValueError as exc:
            raise ParameterError(f"parameter 'view_port': {exc}") from None
        self.get_logger().info(f'live view: Foxglove WebSocket server on {view.url}')
        return view

    def destroy_node(self):
        if getattr(self, 'live_view', None) is not None:
            self.live_view.close()
            self.live_view = None
        return super().destroy_node()

    def _model_source(self):
        return f"file:{self.cfg.model}" if self.cfg.model else f'topic:{self.resolve_topic_name(wire.LEARNED_MODEL)}'

    def _setup_model(self):
        """A file (loaded now: a missing or bad one stops the node) or the live learner's topic."""
        if not self.cfg.model:
            self.follower = ModelFollower(self, self._use_model, self._accept_model)
            return
        self.follower = ModelFileWatcher(self, self.cfg.model, self._use_model, self._accept_model,
                                         self.cfg.model_poll_period)
        try:
            self.follower.load_now()
        except (ValueError, OSError) as exc:
            raise ParameterError(f"parameter 'model': cannot use {self.cfg.model!r}: {exc}") from None

    def _expand_gains(self, raise_errors=False):
        """Per-joint kp, kd, torque_limits once the joints are known; False (and an error) if they do not fit."""
        n, cfg = self.matcher.n, self.cfg
        try:
            self.kp, self.kd = per_joint(cfg.kp, n, 'kp'), per_joint(cfg.kd, n, 'kd')
            self.limits = per_joint(cfg.torque_limits, n, 'torque_limits') if cfg.torque_limits.size else None
        except ParameterError as exc:
            if raise_errors:
                raise
            self._fail(f'{exc} (joints {self.matcher.joints})')
            return False
        return True

    def _fail(self, message):
        self.error = message
        self.get_logger().error(f'{message}: commanding nothing')

    # ------------------------------------------------------------------ model
    def _accept_model(self, model):
        if self.matcher.joints is not None:
            check_model(model, self.matcher.joints)          # ModelMismatch (a ValueError) refuses it

    def _use_model(self, loaded):
        self.loaded = loaded
        if self.matcher.joints is None:
            self.pending = loaded                             # checked at the first joint state
            return
        self.view = check_model(loaded.model, self.matcher.joints)
        self.detector.reset()
        self.get_logger().info(f'model revision {loaded.revision} from {loaded.source} in use '
                               f'(samples_applied {loaded.samples})')

    def _adopt_joints(self, names):
        """``joints`` empty: the first good state's order; only the model's joints if it names them, and
        only a joint count that fits the per-joint parameters (else the state is refused, not adopted)."""
        model = self.pending.model if self.pending is not None else None
        known = model_joint_names(model) if model is not None else None
        joints = [nm for nm in names if known is None or nm in known]
        if known is not None and len(joints) != len(known):
            raise Rejected('missing_joint', f'joint state {list(names)} lacks joints of the model {known}')
        n_model = getattr(model, 'n_joints', len(joints)) if model is not None else len(joints)
        sizes = {p: self.cfg[p].size for p in ('kp', 'kd', 'torque_limits') if self.cfg[p].size > 1}
        if n_model != len(joints) or any(k != len(joints) for k in sizes.values()):
            raise Rejected('joint_count', f'{len(joints)} joints {joints} fit neither the model ({n_model}) '
                                          f'nor the per-joint parameters {sizes}')
        return joints

    def _joints_known(self):
        """First accepted joint state with ``joints`` empty: expand the gains, check a model seen before."""
        if not self._expand_gains():
            return
        if self.pending is not None:
            pending, self.pending = self.pending, None
            try:
                self._use_model(pending)
            except ModelMismatch as exc:
                self.follower.rejected += 1
                self.loaded = None
                self._fail(f'{pending.source}: {exc}')

    # ------------------------------------------------------------------ inputs
    def _on_state(self, msg):
        first = self.matcher.joints is None
        try:
            q, qd_msg = self.matcher.state(msg.name, msg.position, msg.velocity, msg.effort)
        except Rejected as exc:
            self.rejects.reject(f'{wire.JOINT_STATES}.{exc.reason}', str(exc))
            return
        self.counts['states'] += 1
        if first:
            self._joints_known()
        self._freshness(_stamp(msg))
        qd = self.vel.update(self.last_stamp, q, qd_msg)
        if not self.enabled or self.error:
            return
        if self.view is None:
            self.counts['states_without_model'] += 1
            return
        if self.q_ref is None:
            self.q_ref = q.copy()                             # the configuration seen on enabling
        if self.cfg.learn_while_working:
            self._observe(self.last_stamp, q, qd_msg)
        g_hat = None
        try:
            g_hat = self.view.predict(q)
            tau = control_torque(self.cfg.mode, g_hat, q, qd, self.q_ref, self.kp, self.kd)
        except Exception as exc:                              # a model that fails must not take the node down
            tau = exc
        sent = self._send(tau)
        if self.live_view is not None:
            self._show(msg, q, qd, g_hat if sent else None)

    def _show(self, msg, q, qd, g_hat):
        """The live view: the state, and Ĝ(q) next to the command just sent for it."""
        names = self.matcher.joints
        self.live_view.joint_state(self.last_stamp, names, q, [] if qd is None else qd, list(msg.effort))
        if g_hat is not None:
            self.live_view.torque(self.last_stamp, names, self.last_cmd, np.asarray(g_hat, dtype=float).ravel())

    def _freshness(self, t):
        """A good state after a stale period re-enables; a stamp that went back (an arm restart, a
        replayed message) restarts the estimates on stamps (velocity, stillness) and keeps q_ref."""
        now = time.monotonic()
        if self.last_good is not None and now - self.last_good > self.cfg.state_timeout and not self.stale:
            self.counts['stale_periods'] += 1                # the timer had not seen it yet
            self.stale = True
        if self.stale:
            self.get_logger().info('joint states are back: re-enabling')
            self._rearm()
        elif self.last_stamp is not None and t < self.last_stamp:
            self.counts['time_resets'] += 1
            self.get_logger().warning(f'joint state stamps went back ({self.last_stamp:.3f} -> {t:.3f} s): '
                                      'velocity and stillness estimates restart', throttle_duration_sec=2.0)
            self.vel.reset()
            self.detector.reset()
        self.stale, self.last_good, self.last_stamp = False, now, t

    def _rearm(self):
        """As on enabling: hold latches the next configuration; estimates start afresh."""
        self.q_ref, self.last_cmd = None, None
        self.vel.reset()
        self.detector.reset()

    def _check_stale(self):
        if self.stale or self.last_good is None:
            return
        if time.monotonic() - self.last_good > self.cfg.state_timeout:
            self.stale = True
            self.counts['stale_periods'] += 1
            self.get_logger().warning(f'no fresh joint state for {self.cfg.state_timeout:g} s: commanding nothing '
                                      'until states return')

    def _on_reference(self, msg):
        try:
            q_ref = self.matcher.reference(msg.name, msg.position, base=self.q_ref)
        except Rejected as exc:
            self.rejects.reject(f'{REFERENCE}.{exc.reason}', str(exc))
            return
        self.q_ref = q_ref
        self.counts['references'] += 1
        self.detector.reset()

    # ------------------------------------------------------------------ enable
    def _on_enable(self, request, response):
        result = self.set_parameters([Parameter('enabled', value=bool(request.data))])[0]
        response.success = result.successful
        response.message = ('enabled' if self.enabled else 'disabled') if result.successful else result.reason
        return response

    def _on_set_parameters(self, params):
        for p in params:
            if p.name == 'enabled':
                if p.type_ != Parameter.Type.BOOL:
                    return SetParametersResult(successful=False, reason="'enabled' must be a bool")
                self._set_enabled(p.value)
        return SetParametersResult(successful=True)

    def _set_enabled(self, flag):
        if flag and not self.enabled:
            self._rearm()
        self.enabled = bool(flag)
        self.get_logger().info('enabled' if flag else 'disabled: commanding nothing')

    # ------------------------------------------------------------------ outputs
    def _send(self, tau):
        """Every command goes through :func:`safe_command`; an unsafe one is counted and not sent."""
        try:
            if isinstance(tau, Exception):
                raise UnsafeCommand(f'the model failed to predict: {tau!r}')
            cmd = safe_command(tau, self.matcher.n, self.limits)
        except UnsafeCommand as exc:
            self.counts['unsafe_refused'] += 1
            self.get_logger().error(f'not sent (#{self.counts["unsafe_refused"]}): {exc}', throttle_duration_sec=2.0)
            return False
        self.pub_cmd.publish(Float64MultiArray(data=cmd.data))
        self.counts['commands_sent'] += 1
        if cmd.any_clamped:
            self.counts['clamps'] += 1
            self.get_logger().warning(f'torque clamped on joints {np.flatnonzero(cmd.clamped).tolist()} '
                                      f'(#{self.counts["clamps"]})', throttle_duration_sec=2.0)
        self.last_cmd = np.array(cmd.data)
        return True

    def _observe(self, t, q, qd):
        """Learning while working: still under the torque in force -> one sample per still segment."""
        if self.last_cmd is None:
            return
        pair = self.detector.update(t, q, qd, self.last_cmd)
        if pair is None or pair.tau is None:
            return
        self.seq += 1
        n, v = self.matcher.n, self.view
        rows = wire.SAMPLE.pack(n, source=self.source, seq=self.seq, w=1.0,
                                tau=v.to_model_order(pair.tau), q=v.to_model_order(pair.q))
        self.pub_samples.publish(wire.SAMPLE.encode(rows, n))
        self.counts['samples_published'] += 1

    def _state_word(self):
        if self.error:
            return ERROR, self.error
        if not self.enabled:
            return OK, 'disabled'
        if self.last_good is None:
            return WARN, 'waiting for joint states'
        if self.stale:
            return WARN, f'no fresh joint states for {time.monotonic() - self.last_good:.1f} s: commanding nothing'
        if self.view is None:
            return WARN, f'waiting for a model ({self._model_source()})'
        return OK, f'{self.cfg.mode}: commanding'

    def _publish_diagnostics(self):
        level, message = self._state_word()
        loaded = self.loaded
        values = {'mode': self.cfg.mode, 'enabled': self.enabled, 'joints': ','.join(self.matcher.joints or []),
                  'model_source': loaded.source if loaded else self._model_source(),
                  'model_revision': loaded.revision if loaded else 0,
                  'model_samples': loaded.samples if loaded else '',
                  'models_rejected': self.follower.rejected, 'model_error': self.follower.last_error,
                  **self.counts, 'rejected': self.rejects.total}
        values.update({f'rejected.{k}': v for k, v in sorted(self.rejects.counts.items())})
        self.pub_diag.publish(status_array(self, 'isl_ros/compensator', level, message, values,
                                           hardware_id=self.get_fully_qualified_name()))


NODE_CLASS = CompensatorNode


def main(args=None):
    return run_node(CompensatorNode, args)


if __name__ == '__main__':
    raise SystemExit(main())
