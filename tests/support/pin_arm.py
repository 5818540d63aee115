"""A second, independent arm behind the standard topics, written for the tests.

Not pybullet: the rigid-body dynamics come from Pinocchio (``pin``; forward
dynamics by the articulated-body algorithm), integrated semi-implicitly at
``physics_rate``.  It speaks only what a ros2_control arm with a
joint_state_broadcaster and a JointGroupEffortController speaks:

* publishes ``joint_states`` (sensor_msgs/JointState; stamp = its own sim time;
  effort = the torque it applies) at ``publish_rate`` sim Hz and ``clock``;
* subscribes ``effort_controller/commands`` (std_msgs/Float64MultiArray, joints in
  URDF order); the last command stays applied, as the effort controller does;
  a command of the wrong length or with NaN/inf is ignored (and counted).

Its masses may differ from the URDF it was built from (``mass_scale``, a
``payload`` point mass at the tip link): the URDF a learner gets is then "off",
as a user's URDF usually is.  Joint limits are inelastic stops; torques are
clamped to the URDF effort limits.  Run it as a process
(``python tests/support/pin_arm.py --ros-args -p urdf:=...``) or compose
:class:`PinArmNode` in a test's executor.
"""
import math
import os
import sys
import time

import numpy as np
import pinocchio as pin
from rclpy.node import Node
from rosgraph_msgs.msg import Clock
from sensor_msgs.msg import JointState
from std_msgs.msg import Float64MultiArray

sys.path.insert(0, os.path.abspath(os.path.join(os.path.dirname(__file__), '..', '..')))
from isl_ros import wire  # noqa: E402
from isl_ros.ros.params import Param, ParameterError, declare_params  # noqa: E402
from isl_ros.ros.runtime import run_node  # noqa: E402

PARAMS = (
    Param('urdf', '', 'URDF the arm is built from (kinematics, inertias, limits, damping)'),
    Param('mass_scale', 1.0, 'every link mass (and inertia) times this: a URDF that is off', range=(0.01, 100.0)),
    Param('payload', 0.0, 'point mass [kg] at the origin of the last link frame', range=(0.0, 100.0)),
    Param('physics_rate', 1000.0, 'integration steps per sim second [Hz]', range=(50.0, 100000.0)),
    Param('publish_rate', 100.0, 'joint_states and clock rate [sim Hz]', range=(1.0, 10000.0)),
    Param('real_time_factor', 1.0, 'sim seconds per wall second', range=(0.01, 1000.0)),
    Param('home', [], 'start configuration [rad]; [] = all zero (clipped into the limits)', kind='floats'),
    Param('lockstep', False, 'step one publish period as soon as a command answered the last joint state (or '
          'after lockstep_timeout), never faster than real_time_factor: a controller closing its loop through '
          'the topics then acts one publish period late at any real_time_factor (free-running, a DDS round '
          'trip of ~1 ms wall costs real_time_factor ms of sim time, and PD holds at 20x go unstable)'),
    Param('lockstep_timeout', 0.005, 'lockstep: wall seconds to wait for a command before stepping on',
          range=(0.0, 10.0)),
)


TICK = 0.001          # s (wall) between physics ticks (a client closing a loop through the topics
                      # waits a tick for its command to act: at rtf 10 that is 10 ms of sim time)
MAX_LATE = 4          # a tick advances at most this many ticks' worth of sim time


def _stamp(t):
    sec = math.floor(t)
    return sec, min(int(round((t - sec) * 1e9)), 999_999_999)


class PinDynamics:
    """Forward dynamics of a URDF chain with Pinocchio; joint damping, inelastic limits, torque clamp."""

    def __init__(self, urdf, mass_scale=1.0, payload=0.0):
        self.model = pin.buildModelFromUrdf(urdf)
        for i in range(1, self.model.njoints):
            y = self.model.inertias[i]
            self.model.inertias[i] = pin.Inertia(y.mass * mass_scale, y.lever, y.inertia * mass_scale)
        if payload > 0:              # at the tip: the last frame fixed to the last joint
            last = self.model.njoints - 1
            frame = next((f for f in reversed(self.model.frames) if f.parentJoint == last), None)
            place = frame.placement if frame is not None else pin.SE3.Identity()
            self.model.inertias[last] = self.model.inertias[last] + place.act(pin.Inertia.FromSphere(payload, 0.01))
        self.data = self.model.createData()
        self.n = self.model.nq
        self.names = [self.model.names[i] for i in range(1, self.model.njoints)]
        self.lower = np.array(self.model.lowerPositionLimit)
        self.upper = np.array(self.model.upperPositionLimit)
        self.limits = np.array(self.model.effortLimit)
        self.damping = np.array(self.model.damping)

    def gravity(self, q):
        return np.array(pin.computeGeneralizedGravity(self.model, self.data, np.asarray(q, dtype=float)))

    def step(self, q, v, tau, dt):
        """One semi-implicit Euler step; returns (q, v) with the joint limits as inelastic stops."""
        a = pin.aba(self.model, self.data, q, v, tau - self.damping * v)
        v = v + dt * np.asarray(a)
        q = q + dt * v
        out = (q < self.lower) | (q > self.upper)
        if out.any():
            q = np.clip(q, self.lower, self.upper)
            v = np.where(out, 0.0, v)
        return q, v


class PinArmNode(Node):
    """The independent test arm on the standard topics."""

    def __init__(self, **kwargs):
        kwargs.setdefault('node_name', 'arm')
        super().__init__(**kwargs)
        self.cfg = cfg = declare_params(self, PARAMS)
        if not cfg.urdf or not os.path.exists(cfg.urdf):
            raise ParameterError(f"parameter 'urdf': no such file {cfg.urdf!r}")
        self.dyn = PinDynamics(cfg.urdf, cfg.mass_scale, cfg.payload)
        n = self.dyn.n
        home = np.zeros(n) if cfg.home.size == 0 else cfg.home
        if home.size != n:
            raise ParameterError(f"parameter 'home': needs {n} values, got {home.size}")
        self.q, self.v = np.clip(home, self.dyn.lower, self.dyn.upper), np.zeros(n)
        self.tau = np.zeros(n)
        self.t = 0.0
        self.dt = 1.0 / cfg.physics_rate
        self.commands, self.ignored = 0, 0
        self._next_pub = 0.0
        self.pub_js = self.create_publisher(JointState, wire.JOINT_STATES, wire.STATE)
        self.pub_clock = self.create_publisher(Clock, wire.CLOCK, wire.STATE)
        self.create_subscription(Float64MultiArray, wire.EFFORT_COMMANDS, self._on_command, wire.STATE)
        self._wall0, self._sim0 = time.monotonic(), 0.0
        self._commanded, self._last_state_wall = False, time.monotonic()
        self._lock_steps = max(1, int(round(cfg.physics_rate / cfg.publish_rate)))
        self.create_timer(TICK, self._on_lockstep if cfg.lockstep else self._on_timer)
        self._publish()

    def _on_command(self, msg):
        tau = np.asarray(msg.data, dtype=float)
        if tau.shape != (self.dyn.n,) or not np.all(np.isfinite(tau)):
            self.ignored += 1
            return
        self.commands += 1
        self.tau = np.clip(tau, -self.dyn.limits, self.dyn.limits)
        if self.cfg.lockstep:
            self._commanded = True
            self._on_lockstep()

    def _on_lockstep(self):
        """lockstep: one publish period once a command answered the last state (or it timed out)."""
        now = time.monotonic()
        if not self._commanded and now - self._last_state_wall < self.cfg.lockstep_timeout:
            return
        target = self._sim0 + self.cfg.real_time_factor * (now - self._wall0)
        period = self._lock_steps * self.dt
        if self.t + period > target + 1e-12:
            return                          # never faster than real_time_factor
        self._commanded = False
        for _ in range(self._lock_steps):
            self.q, self.v = self.dyn.step(self.q, self.v, self.tau, self.dt)
            self.t += self.dt
        self._publish()
        if target - self.t > 2 * period:    # behind (waiting for commands): no catching up later
            self._wall0, self._sim0 = now, self.t

    def _on_timer(self):
        target = self._sim0 + self.cfg.real_time_factor * (time.monotonic() - self._wall0)
        steps = int((target - self.t) / self.dt)
        # a late tick (machine load) must not run the arm open loop for long: past MAX_LATE ticks'
        # worth of sim time the arm falls behind real time instead (as a loaded simulator slows down)
        cap = max(1, int(MAX_LATE * TICK * self.cfg.real_time_factor / self.dt))
        if steps > cap:
            steps = cap
            self._wall0, self._sim0 = time.monotonic(), self.t + steps * self.dt
        for _ in range(max(0, steps)):
            self.q, self.v = self.dyn.step(self.q, self.v, self.tau, self.dt)
            self.t += self.dt
            if self.t + 1e-12 >= self._next_pub:
                self._publish()

    def _publish(self):
        sec, nsec = _stamp(self.t)
        js = JointState()
        js.header.stamp.sec, js.header.stamp.nanosec = sec, nsec
        js.name = list(self.dyn.names)
        js.position, js.velocity, js.effort = self.q.tolist(), self.v.tolist(), self.tau.tolist()
        self.pub_js.publish(js)
        clock = Clock()
        clock.clock.sec, clock.clock.nanosec = sec, nsec
        self.pub_clock.publish(clock)
        self._last_state_wall = time.monotonic()
        self._next_pub = self.t + 1.0 / self.cfg.publish_rate


def main(args=None):
    return run_node(PinArmNode, args)


if __name__ == '__main__':
    raise SystemExit(main())
