"""The arm client's backend for ros2_control's standard topics alone (``interface:=standard``).

``joint_states`` (sensor_msgs/JointState) in, ``effort_controller/commands``
(std_msgs/Float64MultiArray, one torque per joint in ``joint_names`` order) out; nothing else
of the arm is used (``clock`` is not needed: every time is a joint-state stamp).  Each request
of :class:`isl_ros.ros.arm_client.ArmClient` becomes a task of :mod:`isl_ros.effort_control`
that answers every joint state with one command (settle, PD hold, step profile, going home
physically); when it is done its outcomes complete the request.  Every command passes
:func:`isl_ros.effort_control.safe_command`; a torque that fails it is not sent and the
request is given up with the reason.

What the backend must know about the arm comes from its URDF (kinematics only, never masses):
the joint names, the joint limits (a joint resting at one ends a settle with ``joint_limit``),
the torque limits (the gate clamps there) and a home posture (``reset(None)``).  Given as
parameters (``STANDARD_PARAMS``, which ``learn`` fills from the URDF) or, when the limits are
left empty, read from the arm's latched ``robot_description``.  Contract: ``msgs_doc/arm.md``.
"""
import os
import tempfile
import time
from dataclasses import dataclass, field
from typing import Optional

import numpy as np
from std_msgs.msg import Float64MultiArray, String

from isl_ros import effort_control as ec
from isl_ros import wire
from isl_ros.ros.graph import subscribed_by
from isl_ros.ros.params import Param

STANDARD_PARAMS = (
    Param('joint_names', [''], "interface standard: the arm's joints in the order of effort_controller/commands "
          "(its URDF's); joint states are matched by name; [''] = the order of the first joint state",
          kind='strs'),
    Param('limit_lower', [], "interface standard: the arm's lower joint limits [rad] (its URDF); [] = read them "
          'from robot_description', kind='floats'),
    Param('limit_upper', [], 'interface standard: upper joint limits [rad]; see limit_lower', kind='floats'),
    Param('torque_limits', [], 'interface standard: every command is clamped to these [Nm] (the URDF effort '
          'limits); [] = those of robot_description, or none', kind='floats', positive=True),
    Param('home', [], 'interface standard: the home posture [rad] an arm is moved to physically when it must '
          "go to its own home; [] = robot_description's zero posture clipped into the limits", kind='floats'),
    Param('hold_kp', [ec.Tuning.kp], 'interface standard: PD stiffness of holds and homing [Nm/rad]',
          per_joint=True, positive=True),
    Param('hold_kd', [ec.Tuning.kd], 'interface standard: PD damping of holds and homing [Nm s/rad]',
          per_joint=True, range=(0, None)),
    Param('move_speed', ec.Tuning.move_speed, 'interface standard: a hold moves its reference at most this fast '
          '[rad/s]', positive=True),
    Param('settle_vel_tol', ec.Tuning.vel_tol, 'interface standard: every |qd| below this [rad/s] is still',
          positive=True),
    Param('settle_dwell', ec.Tuning.dwell, 'interface standard: still this long on the joint-state stamps [s] = '
          'settled', range=(0, None)),
    Param('settle_max_time', ec.Tuning.max_time, 'interface standard: a settle or hold ends with timeout after '
          'this long [sim s]', positive=True),
    Param('command_latency', ec.Tuning.command_latency, 'interface standard: a joint state whose effort does '
          'not echo the command counts this long [sim s] after the command went out', range=(0, None)),
    Param('limit_margin', ec.Tuning.limit_margin, 'interface standard: this close to a joint limit [rad] and not '
          'moving away = resting at the limit', positive=True),
    Param('state_timeout', 120.0, 'interface standard: while no joint state arrives (the arm killed or restarting) '
          'a request waits (diagnostics: waiting) and starts again from its first row once a restarted arm is back (its '
          'time jumped backwards); it '
          'is given up after this long without a joint state [wall s]', positive=True),
)


# The simulated arm node behind the standard topics (learn, batch, tests): PD holds close their
# loop through the topics, one command per joint state, so the physics steps finer than the
# robot default (25 Hz) and states come often (measured: bench/standard_interface.py).
STANDARD_ARM = {'sim_services': False, 'physics_rate': 500.0, 'publish_rate': 100.0}


# The trig learner's ridge for static pairs measured through the standard topics.  A settle is
# judged still at |q̇| < settle_vel_tol, so a pair carries an error of about D·vel_tol + M·q̈
# (~1e-4 Nm on the simulated arms, more on hardware).  While fewer samples than trig features
# (3^n) are learned, the default ridge (1e-12) interpolates that error exactly; two pairs the
# babbler gets 1e-5 rad apart (one SST vertex commanded twice) then demand a slope of ~10 Nm/rad
# along their difference, and the coefficients that give it spoil Ĝ everywhere else (the 3R
# standard run went from 0.5 mm to 28 mm at its 21st sample).  A ridge of (noise / coefficient
# scale)^2 ~ (1e-4 / 3)^2 ~ 1e-9 leaves those directions at Ĝ's prior; once the samples determine
# the coefficients its bias is below 1e-8 Nm (tests/test_learn_standard.py, msgs_doc/arm.md).
MEASURED_TRIG_PRIOR = 1e-9


def spec_params(spec, arm_node='arm'):
    """The ``STANDARD_PARAMS`` values for an arm described by a RobotSpec (its URDF's joints only)."""
    out = {'interface': 'standard', 'joint_names': list(spec.joint_names), 'limit_lower': spec.lower.tolist(),
           'limit_upper': spec.upper.tolist(), 'home': np.asarray(spec.home, dtype=float).tolist(),
           'arm_node': arm_node}
    if np.all(np.isfinite(spec.torque_limits)):      # else none known: commands are not clamped
        out['torque_limits'] = [float(v) for v in spec.torque_limits]
    return out


@dataclass
class StandardOptions:
    """What the standard backend knows about the arm and how it drives it."""

    tuning: ec.Tuning = field(default_factory=ec.Tuning)
    joint_names: tuple = ()
    lower: Optional[np.ndarray] = None
    upper: Optional[np.ndarray] = None
    torque_limits: Optional[np.ndarray] = None
    home: Optional[np.ndarray] = None
    state_timeout: float = 120.0

    @classmethod
    def from_spec(cls, spec, tuning=None):
        """From a RobotSpec: its URDF's joint names, limits, torque limits and home posture."""
        lim = np.asarray(spec.torque_limits, dtype=float)
        return cls(tuning or ec.Tuning(), tuple(spec.joint_names), np.asarray(spec.lower, dtype=float),
                   np.asarray(spec.upper, dtype=float), lim if np.all(np.isfinite(lim)) else None,
                   np.asarray(spec.home, dtype=float))

    @classmethod
    def from_config(cls, cfg):
        """From a node's values of ``STANDARD_PARAMS``."""
        tuning = ec.Tuning(vel_tol=cfg.settle_vel_tol, dwell=cfg.settle_dwell, max_time=cfg.settle_max_time,
                           kp=cfg.hold_kp, kd=cfg.hold_kd, move_speed=cfg.move_speed,
                           command_latency=cfg.command_latency, limit_margin=cfg.limit_margin)
        arr = lambda v: np.asarray(v, dtype=float) if len(v) else None   # noqa: E731
        return cls(tuning, tuple(cfg.joint_names), arr(cfg.limit_lower), arr(cfg.limit_upper),
                   arr(cfg.torque_limits), arr(cfg.home), cfg.state_timeout)


def urdf_limits(text):
    """(joint names, lower, upper, torque limits, home) of a URDF given as text (joints only)."""
    from isl_ros.sim.robots import parse_urdf
    fd, path = tempfile.mkstemp(suffix='.urdf')
    try:
        with os.fdopen(fd, 'w') as f:
            f.write(text)
        info = parse_urdf(path)
    finally:
        os.unlink(path)
    home = np.clip(np.zeros(len(info['joint_names'])), info['lower'], info['upper'])
    return list(info['joint_names']), info['lower'], info['upper'], info['torque_limits'], home


class StandardBackend:
    """Requests as event-driven effort commands (see the module docstring); one task at a time."""

    def __init__(self, client, node, options=None):
        self.client, self.node = client, node
        self.opt = options or StandardOptions()
        o = self.opt
        if (o.lower is None) != (o.upper is None):
            raise ValueError('limit_lower and limit_upper go together')
        self.pub = node.create_publisher(Float64MultiArray, wire.EFFORT_COMMANDS, wire.STATE)
        if o.lower is None:
            node.create_subscription(String, wire.ROBOT_DESCRIPTION, self._on_description, wire.LATCHED)
        self.task = None
        self._make_task = None         # builds the task again (a restart after the arm came back)
        self.state = None              # the latest State (client order)
        self._last = None              # (t, q) for velocities by finite differences
        self._t_state = None           # wall time of the latest joint state (or of the task's start)
        self.counters = {'commands': 0, 'clamped': 0, 'unsafe': 0, 'states': 0, 'states_rejected': 0,
                         'time_jumps': 0, 'tasks_restarted': 0}

    # ------------------------------------------------------------ what is known
    @property
    def n(self):
        return self.client.n

    def _on_description(self, msg):
        if self.opt.lower is not None:
            return
        try:
            names, lower, upper, limits, home = urdf_limits(msg.data)
        except ValueError as exc:
            self.client._reject(wire.ROBOT_DESCRIPTION, str(exc))
            return
        o = self.opt
        if o.joint_names and set(o.joint_names) != set(names):
            self.client._reject(wire.ROBOT_DESCRIPTION, f'names joints {names}, not {list(o.joint_names)}')
            return
        order = [names.index(j) for j in o.joint_names] if o.joint_names else list(range(len(names)))
        o.joint_names = o.joint_names or tuple(names)
        o.lower, o.upper = lower[order], upper[order]
        if o.torque_limits is None and np.all(np.isfinite(limits)):
            o.torque_limits = limits[order]
        if o.home is None:
            o.home = home[order]
        if self.client.n is None:
            self.client._set_n(len(names))
        self.node.get_logger().info(f'standard interface: joints {list(o.joint_names)} and their limits from '
                                    f'{wire.ROBOT_DESCRIPTION}')

    def ready(self):
        node, arm = self.node, self.client.arm_node
        if self.opt.lower is None or self.state is None or self.pub.get_subscription_count() == 0:
            return False
        return not arm or subscribed_by(node, wire.EFFORT_COMMANDS, arm)

    # ------------------------------------------------------------ joint states
    def state_of(self, js):
        """A :class:`State` in the client's joint order from a JointState, or ValueError."""
        names = list(js.name)
        pos = np.asarray(js.position, dtype=float)
        if self.opt.joint_names:
            if len(names) != len(pos):
                raise ValueError(f'{len(pos)} positions for {len(names)} names')
            try:
                idx = [names.index(j) for j in self.opt.joint_names]
            except ValueError:
                raise ValueError(f'joint state lacks a joint of {list(self.opt.joint_names)} (has {names})') from None
        else:
            idx = list(range(len(pos)))
        if self.n is not None and len(idx) != self.n:
            raise ValueError(f'{len(idx)} joints, expected {self.n}')
        k = len(pos)
        vel = np.asarray(js.velocity, dtype=float) if len(js.velocity) == k else None
        eff = np.asarray(js.effort, dtype=float) if len(js.effort) == k else None
        q = pos[idx]
        if not np.all(np.isfinite(q)) or (vel is not None and not np.all(np.isfinite(vel[idx]))):
            raise ValueError('NaN or infinite position or velocity')
        t = js.header.stamp.sec + js.header.stamp.nanosec * 1e-9
        if vel is not None:
            qd = vel[idx]
        elif self._last is not None and t > self._last[0]:
            qd = (q - self._last[1]) / (t - self._last[0])
        else:
            qd = np.zeros(len(q))
        self._last = (t, q)
        effort = eff[idx] if eff is not None and np.all(np.isfinite(eff[idx])) else None
        return ec.State(t, q, qd, effort)

    def on_joint_state(self, js):
        try:
            st = self.state_of(js)
        except ValueError as exc:
            self.counters['states_rejected'] += 1
            self.client._reject(wire.JOINT_STATES, str(exc))
            return
        jumped = self.state is not None and st.t < self.state.t - 1e-9     # a new arm: its clock from 0 again
        self.state, self._t_state = st, time.monotonic()
        self.counters['states'] += 1
        if jumped:          # (an arm that was only silent for a while goes on with its clock: the task too)
            self.counters['time_jumps'] += 1
            self.restart_task(f'the arm\'s time jumped back to {st.t:.3f} s (a restarted arm)')
        if self.task is not None:
            self._drive(st)

    # ------------------------------------------------------------ tasks
    def _drive(self, st):
        task = self.task
        tau = task.next(st)
        if tau is not None:
            try:
                cmd = ec.safe_command(tau, self.n, self.opt.torque_limits)
            except ec.UnsafeCommand as exc:
                self.counters['unsafe'] += 1
                self.task = None
                self.client._give_up(f'unsafe torque not sent ({exc})')
                return
            self.pub.publish(Float64MultiArray(data=cmd.data))
            self.counters['commands'] += 1
            self.counters['clamped'] += int(np.any(cmd.clamped))
            task.sent(cmd)
        if task.done:
            self.task = None
            self.client._complete(task.outcomes)

    def restart_task(self, why):
        """Start the outstanding request again from its first row (the arm was gone: its state is new)."""
        if self.task is None or self._make_task is None:
            return
        self.counters['tasks_restarted'] += 1
        self.node.get_logger().warning(f'{why}: the outstanding request starts again', throttle_duration_sec=2.0)
        self.task = self._make_task()

    def _run(self, make):
        self._make_task = make
        self.task = task = make()
        self._t_state = self._t_state if self.state is not None else time.monotonic()
        if self.state is not None:
            self._drive(self.state)

    def _limits(self):
        return self.opt.lower, self.opt.upper

    def settle(self, taus):
        self._run(lambda: ec.SettleTask(taus, self.opt.tuning, *self._limits()))

    def hold(self, Q, F, teleport):
        """A PD hold of each row; ``teleport`` means: move there physically (the reference is ramped anyway)."""
        self._run(lambda: ec.HoldTask(Q, F, self.opt.tuning, *self._limits()))

    def step_profile(self, taus, duration):
        self._run(lambda: ec.StepTask(taus, duration, self.opt.tuning, *self._limits()))

    def reset(self, q, tau_ff=None):
        """Go to q physically (q None: the home posture) and settle there under ``tau_ff`` (None: the
        torque that held it)."""
        if q is None:
            q = self.opt.home
            if q is None:
                self.client._give_up('reset to the arm\'s home: no home posture known (parameter \'home\')')
                return
        ff = np.zeros(self.n) if tau_ff is None else np.asarray(tau_ff, dtype=float)
        self._run(lambda: ec.ResetTask(q, ff, self.opt.tuning, *self._limits(), tau_release=tau_ff))

    def tick(self, now):
        # (a silent arm is noticed by ArmClient._tick, just before this, with or without a task)
        if self.task is not None and self._t_state is not None and now - self._t_state > self.opt.state_timeout:
            self.task = None
            self.client._give_up(f'no joint state for {now - self._t_state:.1f} s (is the arm running?)')
