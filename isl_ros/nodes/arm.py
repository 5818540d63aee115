"""The simulated arm as a ROS 2 node (contract: msgs_doc/arm.md).

What a ros2_control arm with a joint_state_broadcaster and an effort controller
offers: torque commands in (``effort_controller/commands``), ``joint_states``,
``clock`` (sim time), ``diagnostics``, and the URDF on ``robot_description`` (as
robot_state_publisher has it).  With ``sim_services`` (default) also the
simulator's accelerator topics ``arm/*`` (settle, hold, step, reset) for
sample-hungry learners.  Physics runs from timers only; pybullet lives in
:mod:`isl_ros.sim.arm_sim`.  All names are relative (``__ns:=/arm1`` moves them).
"""
import math
import time

import numpy as np
from builtin_interfaces.msg import Time
from diagnostic_msgs.msg import DiagnosticArray
from rclpy.node import Node
from rosgraph_msgs.msg import Clock
from sensor_msgs.msg import JointState
from std_msgs.msg import Float64MultiArray, String

from isl_ros import wire
from isl_ros.ros.diagnostics import OK, WARN, RejectCounter, status_array
from isl_ros.ros.params import Param, ParameterError, declare_params, dynamic_params
from isl_ros.ros.runtime import run_node, stop_requested
from isl_ros.sim import arm_sim
from isl_ros.sim.arm_sim import ArmSim
from isl_ros.sim.robots import ROBOTS, load_spec
from isl_ros.wire import BadMessage

FREE_RUN_BATCH_WALL = 0.002   # s of wall time per physics timer tick when rtf = 0
MAX_LATE_TICKS = 4            # sim_services false: a tick advances at most this many periods' worth

PARAMS = (
    Param('robot', '2r', 'robot model (ignored if urdf is set)', choices=tuple(sorted(ROBOTS))),
    Param('urdf', '', 'path to a URDF to simulate instead of a built-in robot ("" = use robot)'),
    Param('real_time_factor', 1.0, 'sim seconds per wall second; 0 = as fast as possible', range=(0, None)),
    Param('physics_rate', 0.0, 'physics steps per sim second [Hz]; 0 = robot default', range=(0, 1e5),
          check=lambda v: v == 0 or v >= 1, message='must be 0 (default) or in [1, 1e5] Hz'),
    Param('publish_rate', 50.0, 'joint_states and clock rate in sim time [Hz]', positive=True),
    Param('torque_limits', [], 'per-joint torque limits [Nm]; [] = URDF effort limits', kind='floats',
          positive=True),
    Param('damping', [], 'viscous joint damping [Nm s/rad], one value or one per joint; [] or < 0 = robot default',
          kind='floats'),
    Param('friction', 0.0, 'joint friction torque f [Nm] (the arm holds where |tau - G(q)| <= f)', range=(0, None)),
    Param('home', [], 'home configuration [rad]; [] = robot default', kind='floats'),
    Param('settle_vel_tol', arm_sim.DEFAULT_VEL_TOL, 'settle: every |qd| below this [rad/s] counts as still',
          positive=True),
    Param('settle_hold_time', arm_sim.DEFAULT_HOLD_TIME, 'settle: still for this long [sim s] = settled',
          range=(0, None)),
    Param('settle_max_time', arm_sim.DEFAULT_MAX_TIME, 'settle: give up (timeout) after this long [sim s]',
          positive=True),
    Param('hold_kp', 100.0, 'hold requests: PD stiffness [Nm/rad]', positive=True),
    Param('hold_kd', 5.0, 'hold requests: PD damping [Nm s/rad]; 0 = 2 sqrt(kp)', range=(0, None)),
    Param('lockstep', False, 'step one publish period per effort command received (or after lockstep_timeout '
          'without one), as a simulator whose controllers run in its own loop: the arm waits for its controller, '
          'so a loaded machine slows it down instead of delaying the control; real_time_factor caps its speed',
          read_only=True),
    Param('lockstep_timeout', 0.005, 'lockstep: wall seconds the arm waits for a command before it steps on',
          positive=True, read_only=True),
    Param('payload', 0.0, 'point mass at the tip [kg]; dynamic: `ros2 param set /arm payload 0.5` changes the '
          'physics at once (a negative or non-finite mass is refused, the old one kept)', check=lambda v: v >= 0,
          message='must be a mass >= 0 kg'),
    Param('sim_services', True, 'offer the simulator accelerator topics arm/* (settle, hold, step and reset '
          'requests); false = only what a ros2_control arm has: joint_states, effort_controller/commands, clock, '
          'diagnostics, robot_description', read_only=True),
)

# Parameters that may change while the arm runs (isl_ros.ros.params.dynamic_params): the payload and
# what each settle or hold request reads afresh.  Every other one is read at start only (a set is refused).
DYNAMIC = ('payload', 'settle_vel_tol', 'settle_hold_time', 'settle_max_time', 'hold_kp', 'hold_kd')


def _stamp(t):
    sec = math.floor(t)
    return Time(sec=int(sec), nanosec=min(int(round((t - sec) * 1e9)), 999_999_999))


def robot_spec(cfg):
    """The :class:`RobotSpec` the parameters name (robot or urdf, home), or ParameterError."""
    where = 'urdf' if cfg.urdf else 'robot'
    try:
        spec = load_spec(robot=None if cfg.urdf else cfg.robot, urdf=cfg.urdf or None)
        if cfg.home.size:
            where = 'home'
            spec = load_spec(robot=None if cfg.urdf else cfg.robot, urdf=cfg.urdf or None, home=cfg.home)
    except ValueError as exc:
        raise ParameterError(f"parameter '{where}': {exc}") from None
    if cfg.torque_limits.size not in (0, spec.n):
        raise ParameterError(f"parameter 'torque_limits': must be empty or {spec.n} values "
                             f'(got {cfg.torque_limits.tolist()})')
    if cfg.damping.size not in (0, 1, spec.n):
        raise ParameterError(f"parameter 'damping': must be empty, one value or {spec.n} values")
    return spec


class ArmNode(Node):
    """Torque-controlled simulated arm (pybullet DIRECT)."""

    def __init__(self, **kwargs):
        kwargs.setdefault('node_name', 'arm')
        super().__init__(**kwargs)
        try:
            self.cfg = cfg = declare_params(self, PARAMS)
            self.spec = robot_spec(cfg)
            self.sim = self._make_sim(cfg)
        except ParameterError:
            self.destroy_node()
            raise
        self.n = self.spec.n
        self.rtf = cfg.real_time_factor
        self.pub_period = 1.0 / cfg.publish_rate
        self.rejects = RejectCounter(self)
        self.cmd_received = self.clamped_count = self.limit_hits = 0
        self.settle_requests = self.settle_rows = self.step_requests = 0
        self.payload_changes = 0
        self._next_pub = 0.0
        self._last_state_wall = 0.0
        self._last_clamped = np.zeros(self.n, dtype=bool)
        self._create_topics(cfg.sim_services)
        dynamic_params(self, PARAMS, cfg, DYNAMIC, self._on_param)
        self._rebase()
        self._diag_wall, self._diag_sim = time.monotonic(), self.sim.time
        if self.rtf > 0:
            period = min(0.02, max(0.001, self.pub_period / self.rtf))
        else:
            period = 0.001
            self._batch = 64
        # sim seconds one physics tick may advance before the arm falls behind real time: a late
        # tick (machine load) must not run it open loop for long when clients close their loops
        # through the topics (sim_services false); the accelerator path keeps its half second
        self._max_tick_sim = 0.5 if cfg.sim_services else MAX_LATE_TICKS * period * self.rtf
        self._lock_steps = max(1, int(round(self.pub_period * self.sim.physics_rate)))
        self._commanded = False                   # lockstep: a command arrived since the last state
        self.create_timer(0.001 if cfg.lockstep else period, self._on_lockstep if cfg.lockstep else self._on_physics)
        self.create_timer(1.0, self._on_diagnostics)
        self.get_logger().info(
            f'arm {self.spec.name}: {self.n} joints {list(self.spec.joint_names)}, physics '
            f'{self.sim.physics_rate:g} Hz, rtf {self.rtf:g}, friction {cfg.friction:g} Nm, payload {cfg.payload:g} kg, '
            f"sim services {'on' if cfg.sim_services else 'off'}")
        self._publish_state()

    def _make_sim(self, cfg):
        damping = cfg.damping if cfg.damping.size and np.all(cfg.damping >= 0) else None
        try:
            sim = ArmSim(self.spec, physics_rate=cfg.physics_rate or None, damping=damping, friction=cfg.friction,
                         torque_limits=cfg.torque_limits if cfg.torque_limits.size else None)
        except ValueError as exc:
            raise ParameterError(f"parameter '{'urdf' if cfg.urdf else 'robot'}': {exc}") from None
        try:
            sim.set_payload(cfg.payload)
        except ValueError as exc:
            sim.close()
            raise ParameterError(f"parameter 'payload': {exc}") from None
        return sim

    # -- parameters changed while running (ros2 param set) ------------------
    def _on_param(self, name, value):
        """A dynamic parameter's new value, checked by its row (``DYNAMIC``); ValueError refuses it."""
        if name == 'payload':
            old = self.sim.payload
            self.sim.set_payload(value)
            self.payload_changes += 1
            self.get_logger().info(f'payload {old:g} kg -> {value:g} kg at sim time {self.sim.time:.3f} s')

    def _create_topics(self, sim_services):
        self.pub_js = self.create_publisher(JointState, wire.JOINT_STATES, wire.STATE)
        self.pub_clock = self.create_publisher(Clock, wire.CLOCK, wire.STATE)
        self.pub_diag = self.create_publisher(DiagnosticArray, wire.DIAGNOSTICS, wire.STATE)
        self.pub_description = self.create_publisher(String, wire.ROBOT_DESCRIPTION, wire.LATCHED)
        with open(self.spec.urdf) as f:
            self.pub_description.publish(String(data=f.read()))
        self.create_subscription(Float64MultiArray, wire.EFFORT_COMMANDS, self._on_command, wire.STATE)
        self.pub_settled = None
        if not sim_services:
            return
        self.pub_settled = self.create_publisher(Float64MultiArray, wire.ARM_SETTLED, wire.ARM_REQUESTS)
        self.create_subscription(Float64MultiArray, wire.ARM_SETTLE_REQUEST, self._on_settle, wire.ARM_REQUESTS)
        self.create_subscription(Float64MultiArray, wire.ARM_RESET, self._on_reset, wire.STATE)
        self.create_subscription(Float64MultiArray, wire.ARM_HOLD_REQUEST, self._on_hold, wire.ARM_REQUESTS)
        self.create_subscription(Float64MultiArray, wire.ARM_STEP_REQUEST, self._on_step, wire.ARM_REQUESTS)

    # -- physics ---------------------------------------------------------
    def _rebase(self):
        self._wall0 = time.monotonic()
        self._sim0 = self.sim.time

    def _on_lockstep(self):
        """lockstep: one publish period as soon as a command answered the last state (or it timed out)."""
        now = time.monotonic()
        if not self._commanded and now - self._last_state_wall < self.cfg.lockstep_timeout:
            return
        target = self._sim0 + self.rtf * (now - self._wall0)
        if self.rtf > 0 and self.sim.time + self.pub_period > target:
            return                   # never faster than real_time_factor
        self._commanded = False
        self.sim.step(self._lock_steps)
        self._publish_state()
        if self.rtf > 0 and target - self.sim.time > 2 * self.pub_period:
            self._rebase()           # behind (waiting for commands): no catching up later

    def _on_physics(self):
        sim = self.sim
        if self.rtf > 0:
            target = self._sim0 + self.rtf * (time.monotonic() - self._wall0)
            k = int((target - sim.time) * sim.physics_rate + 1e-9)
            max_k = int(sim.physics_rate * self._max_tick_sim) + 1
            if k > max_k:            # cannot keep up: drop the backlog instead of spiralling
                k = max_k
                self._rebase()
            if k <= 0:
                return
        else:
            t0 = time.perf_counter()
            sim.step(self._batch)
            dt = time.perf_counter() - t0
            # adapt the batch so one tick costs about FREE_RUN_BATCH_WALL
            self._batch = int(min(5000, max(8, self._batch * FREE_RUN_BATCH_WALL / max(dt, 1e-6))))
            k = 0
        if k:
            sim.step(k)
        if sim.time + 1e-12 >= self._next_pub:
            self._publish_state()

    def _publish_state(self):
        q, qd = self.sim.state()
        stamp = _stamp(self.sim.time)
        js = JointState()
        js.header.stamp = stamp
        js.name = list(self.spec.joint_names)
        js.position = q.tolist()
        js.velocity = qd.tolist()
        js.effort = self.sim.tau.tolist()
        self.pub_js.publish(js)
        self.pub_clock.publish(Clock(clock=stamp))
        self._next_pub = self.sim.time + self.pub_period
        self._last_state_wall = time.monotonic()

    # -- inputs ----------------------------------------------------------
    def _apply(self, tau):
        applied, clamped = self.sim.set_torque(tau)
        if clamped.any():
            self.clamped_count += 1
            self.get_logger().warning(
                f'torque clamped to limits on joints {np.flatnonzero(clamped).tolist()} (#{self.clamped_count})',
                throttle_duration_sec=2.0)
        self._last_clamped = clamped
        return applied, clamped

    def _on_command(self, msg):
        try:                          # n finite values within the plausibility bound (then clamped)
            data = wire.check_values(msg.data, self.n, wire.MAX_TORQUE, 'torque command')
        except BadMessage as exc:
            self.rejects.reject(wire.EFFORT_COMMANDS, str(exc))
            return
        self.cmd_received += 1
        self._apply(data)
        if self.cfg.lockstep:
            self._commanded = True
            self._on_lockstep()

    def _decode(self, table, msg, topic, check=None):
        """The fields of a request table, or None (rejected and counted) if it breaks its contract."""
        try:
            rows, n = table.decode(msg, self.n)
            f = table.unpack(rows, n)
            if check is not None:
                check(f)
        except BadMessage as exc:
            self.rejects.reject(topic, str(exc))
            return None
        f['rows'] = len(rows)
        return f

    def _reply(self, ids, outcomes):
        """One ``arm/settled`` message: a row (id, status, clamped, sim_time, q, qd, tau) per outcome."""
        cols = {k: [] for k in ('status', 'clamped', 'sim_time', 'q', 'qd', 'tau')}
        for outcome in outcomes:
            for k, v in zip(cols, outcome):
                cols[k].append(v)
        rows = wire.SETTLED_REP.pack(self.n, id=np.asarray(ids, dtype=float), **cols)
        self.pub_settled.publish(wire.SETTLED_REP.encode(rows, self.n))

    def _on_settle(self, msg):
        f = self._decode(wire.SETTLE_REQ, msg, wire.ARM_SETTLE_REQUEST)
        if f is None:
            return
        self.settle_requests += 1
        out = []
        for tau in f['tau']:
            if stop_requested():          # the process is stopping: no reply, the rows are not run
                return
            self._apply(tau)
            r = self.sim.settle(self.sim.tau, vel_tol=self.cfg.settle_vel_tol, hold_time=self.cfg.settle_hold_time,
                                max_time=self.cfg.settle_max_time, abort=stop_requested)
            if r.status == 'joint_limit':
                self.limit_hits += 1
            code = wire.STATUS_CODES[r.status]
            out.append((code, self._last_clamped.any(), self.sim.time, r.q, r.qd, r.tau_applied))
        self.settle_rows += f['rows']
        if out:                       # the reply first: the babbler's next request waits for it
            self._reply(f['id'], out)
        # joint_states + clock for the settled state, at most publish_rate per wall second: a
        # skipped state goes out on the physics timer's next tick (its sim time is already due).
        if time.monotonic() - self._last_state_wall >= self.pub_period:
            self._publish_state()
        self._rebase()

    def _inside_limits(self, f):
        if np.any(f['q'] < self.sim.lower) or np.any(f['q'] > self.sim.upper):
            raise BadMessage('target outside the joint limits')

    def _on_hold(self, msg):
        """Rows (id, teleport, q*, tau_ff): PD hold of q* (+ feed-forward) until still.

        teleport = 1 puts the arm at q* at rest first.  The reply on arm/settled has
        the settled q and the torque that holds it (PD + feed-forward, clamped).
        """
        f = self._decode(wire.HOLD_REQ, msg, wire.ARM_HOLD_REQUEST, self._inside_limits)
        if f is None:
            return
        c = self.cfg
        out = []
        for teleport, q_t, ff in zip(f['teleport'], f['q'], f['tau_ff']):
            if stop_requested():
                return
            if teleport > 0.5:
                self.sim.reset(q_t)
            r = self.sim.hold(q_t, kp=c.hold_kp, kd=c.hold_kd or None, tau_ff=ff, vel_tol=c.settle_vel_tol,
                              hold_time=c.settle_hold_time, max_time=c.settle_max_time, abort=stop_requested)
            if r.status == 'joint_limit':
                self.limit_hits += 1
            out.append((wire.STATUS_CODES[r.status], r.clamped.any(), self.sim.time, r.q, r.qd,
                        r.tau_applied))
        self.sim.set_torque(self.sim.tau)      # keep applying the last torque, PD off
        self._reply(f['id'], out)
        self._publish_state()
        self._rebase()

    def _durations_ok(self, f):
        if np.any(f['duration'] < 0) or np.any(f['duration'] > self.cfg.settle_max_time):
            raise BadMessage(f'durations must be in [0, settle_max_time = {self.cfg.settle_max_time:g}] s')

    def _on_step(self, msg):
        """Rows (id, duration, tau): apply each tau for duration sim s, in order (no settling).

        A whole torque profile in one message (Alg. 3 l. 7-9).  One reply row per request
        row on arm/settled: status MOVING after the row's duration, or JOINT_LIMIT as soon
        as a joint is at a limit and not moving away (the remaining rows are not executed
        and repeat that state with JOINT_LIMIT).  The last torque stays applied.
        """
        f = self._decode(wire.STEP_REQ, msg, wire.ARM_STEP_REQUEST, self._durations_ok)
        if f is None:
            return
        sim = self.sim
        lo, hi = sim.lower + sim.limit_margin, sim.upper - sim.limit_margin
        vt = self.cfg.settle_vel_tol
        out = []
        hit = False
        for duration, tau in zip(f['duration'], f['tau']):
            if stop_requested():
                return
            if not hit:
                self._apply(tau)
                for _ in range(int(round(duration * sim.physics_rate))):
                    sim.step(1)
                    q, qd = sim.state()
                    if np.any(((q <= lo) & (qd < vt)) | ((q >= hi) & (qd > -vt))):
                        hit = True
                        self.limit_hits += 1
                        break
            q, qd = sim.state()
            out.append((wire.JOINT_LIMIT if hit else wire.MOVING, self._last_clamped.any(), sim.time, q, qd, sim.tau))
        self.step_requests += 1
        if out:
            self._reply(f['id'], out)
        self._publish_state()
        self._rebase()

    def _on_reset(self, msg):
        data = np.asarray(msg.data, dtype=float)
        if data.size == 0:
            q = self.spec.home
        elif data.shape != (self.n,) or not np.all(np.isfinite(data)):
            self.rejects.reject(wire.ARM_RESET, f'expected 0 or {self.n} finite values, got {data.size}')
            return
        elif np.any(data < self.sim.lower) or np.any(data > self.sim.upper):
            self.rejects.reject(wire.ARM_RESET, 'configuration outside the joint limits')
            return
        else:
            q = data
        self.sim.reset(q)
        self._rebase()
        self._publish_state()

    # -- diagnostics -----------------------------------------------------
    def _on_diagnostics(self):
        now, sim_t = time.monotonic(), self.sim.time
        rtf_achieved = (sim_t - self._diag_sim) / max(now - self._diag_wall, 1e-9)
        self._diag_wall, self._diag_sim = now, sim_t
        at_limit = self.sim.at_limit()
        names = [self.spec.joint_names[i] for i in np.flatnonzero(at_limit)]
        if at_limit.any():
            level, message = WARN, f'joints at limit: {names}'
        elif self._last_clamped.any():
            level, message = WARN, 'last torque command was clamped'
        else:
            level, message = OK, 'ok'
        values = {
            'commands_received': self.cmd_received, 'commands_rejected': self.rejects.total,
            'clamped_count': self.clamped_count, 'joints_at_limit': ','.join(names),
            'joints_at_limit_count': int(at_limit.sum()), 'settle_requests': self.settle_requests,
            'settle_rows': self.settle_rows, 'settle_joint_limit_hits': self.limit_hits,
            'sim_time': f'{sim_t:.6f}', 'real_time_factor_target': self.rtf,
            'real_time_factor_achieved': f'{rtf_achieved:.3f}',
            'payload_kg': self.sim.payload, 'payload_changes': self.payload_changes,
        }
        arr = status_array(self, f'{self.get_name()}: arm', level, message, values, hardware_id=self.spec.name)
        arr.header.stamp = _stamp(sim_t)
        self.pub_diag.publish(arr)


NODE_CLASS = ArmNode


def main(args=None):
    return run_node(ArmNode, args)


if __name__ == '__main__':
    raise SystemExit(main())
