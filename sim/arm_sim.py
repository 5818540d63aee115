"""Torque-controlled arm in a private pybullet DIRECT client (no ROS here).

Joint torques are the only input.  Viscous joint damping ``-d * qd`` is set
explicitly per joint (pybullet ``jointDamping``, applied inside every physics
step; the URDF's ``<dynamics damping>`` is only the default) and pybullet's
link linear/angular damping is switched off, so statics are exact.  (Do not
combine pybullet ``numSubSteps`` with ``jointDamping``: the damping torque
accumulates over substeps and goes unstable -- measured.)  Optional
Coulomb-like joint friction ``f``: each joint's velocity motor stays on at
target 0 with max force ``f`` and the commanded torques are applied as equal
and opposite external torques on child and parent links, so the arm stays
still wherever ``|tau - G(q)| <= f``.
"""
from dataclasses import dataclass

import numpy as np
import pybullet as pb

from ._client import OwnsClient
from .robots import RobotSpec, load_spec

GRAVITY = 9.81
DEFAULT_VEL_TOL = 5e-5         # rad/s
DEFAULT_HOLD_TIME = 0.2        # s (sim)
DEFAULT_MAX_TIME = 30.0        # s (sim): the slowest modes decay at ~1/s (sim/README.md)
LIMIT_MARGIN = 1e-3            # rad: closer than this to a limit counts as "at the limit"
PAYLOAD_RADIUS = 0.01          # m: the payload's inertia is a solid sphere's of this radius (statics ignore it)

@dataclass
class SettleResult:
    """Outcome of :meth:`ArmSim.settle` (sim_time is the time spent settling).

    ``status`` is 'settled', 'joint_limit' or 'timeout'; the codes on the wire are
    ``isl_ros.wire.STATUS_CODES`` (the arm node maps them).
    """

    status: str
    q: np.ndarray
    qd: np.ndarray
    tau_applied: np.ndarray
    clamped: np.ndarray
    sim_time: float
    steps: int


def _vector(value, n, name, default):
    if value is None:
        return np.array(default, dtype=float)
    v = np.asarray(value, dtype=float)
    if v.ndim == 0 or v.size == 1:
        v = np.full(n, float(v.reshape(-1)[0]))
    if v.shape != (n,) or not np.all(np.isfinite(v)) or np.any(v < 0):
        raise ValueError(f'{name} must be a non-negative scalar or {n} values, got {value!r}')
    return v


def check_payload(kg):
    """The payload as a float, or ValueError saying why not (negative, NaN, infinite, not a number)."""
    try:
        v = float(kg)
    except (TypeError, ValueError):
        raise ValueError(f'payload must be a number of kg, got {kg!r}') from None
    if not np.isfinite(v) or v < 0:
        raise ValueError(f'payload must be a finite mass >= 0 kg, got {kg!r}')
    return v


class TipLink:
    """The tip link of a loaded body, whose mass a payload adds to (pybullet ``changeDynamics``).

    The point mass sits at the link's inertial origin, which must be its frame
    origin (the tip) unless the link is massless: pybullet cannot move a link's
    centre of mass, so a payload on a tip whose own COM is elsewhere is refused.
    """

    def __init__(self, body, link_name, cid):
        self.body, self.cid = body, cid
        self.index = next((j for j in range(pb.getNumJoints(body, physicsClientId=cid))
                           if pb.getJointInfo(body, j, physicsClientId=cid)[12].decode() == link_name), None)
        if self.index is None:
            raise ValueError(f'tip link {link_name!r} not found')
        info = pb.getDynamicsInfo(body, self.index, physicsClientId=cid)
        self.mass0, self.inertia0 = float(info[0]), list(info[2])
        self.offset = np.asarray(info[3], dtype=float)
        self.link_name = link_name

    def set_payload(self, kg):
        kg = check_payload(kg)
        if kg > 0 and self.mass0 > 0 and np.linalg.norm(self.offset) > 1e-9:
            raise ValueError(f'payload: the tip link {self.link_name!r} has its own mass with its centre '
                             f'{self.offset.tolist()} m off its frame; a point mass at the tip cannot be added there')
        sphere = 0.4 * kg * PAYLOAD_RADIUS ** 2
        pb.changeDynamics(self.body, self.index, mass=self.mass0 + kg,
                          localInertiaDiagonal=[v + sphere for v in self.inertia0], physicsClientId=self.cid)


class ArmSim(OwnsClient):
    """One arm in its own pybullet DIRECT client; several instances coexist.

    ``physics_rate`` defaults to the robot's (spec.physics_rate); ``damping``
    (Nm s/rad, scalar or per joint) to the URDF's; ``friction`` (Nm, >= 0) to 0;
    ``torque_limits`` (Nm) to the URDF effort limits; ``payload`` (kg, >= 0) a
    point mass at the tip (:meth:`set_payload` changes it while running).
    """

    def __init__(self, spec, *, physics_rate=None, damping=None, friction=0.0,
                 torque_limits=None, limit_margin=LIMIT_MARGIN, payload=0.0):
        if not isinstance(spec, RobotSpec):
            spec = load_spec(spec)
        if physics_rate is None:
            physics_rate = spec.physics_rate
        if not (np.isfinite(physics_rate) and physics_rate > 0):
            raise ValueError(f'physics_rate must be > 0 Hz, got {physics_rate!r}')
        self.spec = spec
        self.n = spec.n
        self.joint_names = list(spec.joint_names)
        self.lower = np.array(spec.lower, dtype=float)
        self.upper = np.array(spec.upper, dtype=float)
        self.torque_limits = _vector(torque_limits, self.n, 'torque_limits', spec.torque_limits)
        if np.any(self.torque_limits <= 0):
            raise ValueError('torque_limits must be > 0')
        self.damping = _vector(damping, self.n, 'damping', spec.damping)
        self.friction = _vector(friction, self.n, 'friction', np.zeros(self.n))
        self.use_friction = bool(np.any(self.friction > 0))
        self.limit_margin = float(limit_margin)
        self.dt = 1.0 / float(physics_rate)
        self.physics_rate = float(physics_rate)

        self._cid = pb.connect(pb.DIRECT)
        c = self._cid
        pb.setGravity(0, 0, -GRAVITY, physicsClientId=c)
        pb.setPhysicsEngineParameter(fixedTimeStep=self.dt, numSubSteps=0, physicsClientId=c)
        try:
            self._body = pb.loadURDF(spec.urdf, useFixedBase=True, flags=pb.URDF_USE_INERTIA_FROM_FILE,
                                     physicsClientId=c)
        except pb.error as exc:
            pb.disconnect(c)
            raise ValueError(f'pybullet cannot load URDF {spec.urdf!r}: {exc}') from None
        self._joints, self._parents, self._axes = [], [], []
        by_name = {}
        for j in range(pb.getNumJoints(self._body, physicsClientId=c)):
            info = pb.getJointInfo(self._body, j, physicsClientId=c)
            by_name[info[1].decode()] = (j, info)
            pb.changeDynamics(self._body, j, linearDamping=0.0, angularDamping=0.0, jointDamping=0.0,
                              physicsClientId=c)
        pb.changeDynamics(self._body, -1, linearDamping=0.0, angularDamping=0.0, physicsClientId=c)
        for name in self.joint_names:
            j, info = by_name[name]
            self._joints.append(j)
            self._parents.append(info[16])
            self._axes.append(np.array(info[13], dtype=float))
            pb.changeDynamics(self._body, j, jointDamping=float(self.damping[len(self._joints) - 1]),
                              physicsClientId=c)
        # Release the default velocity motors (or keep them as friction).
        pb.setJointMotorControlArray(self._body, self._joints, pb.VELOCITY_CONTROL,
                                     targetVelocities=[0.0] * self.n, forces=list(self.friction),
                                     physicsClientId=c)
        self._tip = TipLink(self._body, spec.ee_link, c)
        self.payload = 0.0
        self.set_payload(payload)
        self._bounds = list(zip(self.lower.tolist(), self.upper.tolist()))
        self._tau = np.zeros(self.n)
        self._tau_list = [0.0] * self.n
        self._brake = False
        self.time = 0.0
        self._extra_time = 0.0     # sim time spent in fine-step PD holds
        self.steps = 0
        self.reset()

    # -- payload ---------------------------------------------------------
    def set_payload(self, kg):
        """Put a point mass of ``kg`` (>= 0, finite) at the tip, now (ValueError otherwise; nothing changes)."""
        self._tip.set_payload(kg)
        self.payload = float(kg)

    # -- state -----------------------------------------------------------
    def _read(self):
        js = pb.getJointStates(self._body, self._joints, physicsClientId=self._cid)
        self._q = np.array([s[0] for s in js])
        self._qd = np.array([s[1] for s in js])

    def reset(self, q=None, qd=None):
        """Teleport to q (default: home) with velocity qd (default 0).

        Engages a holding brake: the arm stays exactly there (time still runs)
        until the next :meth:`set_torque`.
        """
        q = np.array(self.spec.home if q is None else q, dtype=float)
        qd = np.zeros(self.n) if qd is None else np.array(qd, dtype=float)
        if q.shape != (self.n,) or qd.shape != (self.n,) or not (np.all(np.isfinite(q)) and np.all(np.isfinite(qd))):
            raise ValueError(f'reset needs {self.n} finite joint values')
        q = np.clip(q, self.lower, self.upper)
        for j, a, b in zip(self._joints, q, qd):
            pb.resetJointState(self._body, j, float(a), float(b), physicsClientId=self._cid)
        self._brake = not np.any(qd)
        self._read()

    def state(self):
        """(q, qd) now [rad, rad/s]."""
        return self._q.copy(), self._qd.copy()

    @property
    def tau(self):
        """The torque currently applied (after clamping)."""
        return self._tau.copy()

    def at_limit(self, tol=None):
        """Per joint: within ``tol`` (default limit_margin) of a joint limit."""
        tol = self.limit_margin if tol is None else tol
        return (self._q <= self.lower + tol) | (self._q >= self.upper - tol)

    # -- control ---------------------------------------------------------
    def set_torque(self, tau):
        """Command joint torques; returns (applied, clamped) after clamping to the limits."""
        tau = np.asarray(tau, dtype=float).reshape(-1)
        if tau.shape != (self.n,) or not np.all(np.isfinite(tau)):
            raise ValueError(f'tau must be {self.n} finite values')
        applied = np.clip(tau, -self.torque_limits, self.torque_limits)
        self._tau = applied
        self._tau_list = applied.tolist()
        self._brake = False
        return applied.copy(), applied != tau

    def step(self, k=1):
        """Advance k physics steps."""
        if self._brake:
            self.steps += int(k)
            self.time = self.steps * self.dt + self._extra_time
            return
        for _ in range(int(k)):
            self._step_once()
        self._sync()

    def _step_once(self):
        """One physics step; returns the raw pybullet joint states."""
        c, body = self._cid, self._body
        if self.use_friction:
            states = pb.getLinkStates(body, self._joints, physicsClientId=c)
            for i, s in enumerate(states):
                R = np.array(pb.getMatrixFromQuaternion(s[5])).reshape(3, 3)
                t = (self._tau[i] * (R @ self._axes[i])).tolist()
                pb.applyExternalTorque(body, self._joints[i], t, pb.WORLD_FRAME, physicsClientId=c)
                if self._parents[i] >= 0:
                    pb.applyExternalTorque(body, self._parents[i], [-x for x in t], pb.WORLD_FRAME,
                                           physicsClientId=c)
        else:
            pb.setJointMotorControlArray(body, self._joints, pb.TORQUE_CONTROL, forces=self._tau_list,
                                         physicsClientId=c)
        pb.stepSimulation(physicsClientId=c)
        self.steps += 1
        js = pb.getJointStates(body, self._joints, physicsClientId=c)
        # pybullet's own limit constraints are soft at these rates (measured: the 3R elbow
        # pushed with 20 Nm sinks 1.4 rad past its limit at 25 Hz), so enforce them here:
        # a joint past a limit is put back on it with zero joint velocity (inelastic stop).
        for i, (lo, hi) in enumerate(self._bounds):
            qi = js[i][0]
            if qi < lo or qi > hi:
                pb.resetJointState(body, self._joints[i], lo if qi < lo else hi, 0.0, physicsClientId=c)
                js = pb.getJointStates(body, self._joints, physicsClientId=c)
        self._js = js
        return js

    def _sync(self):
        js = self._js
        self._q = np.array([s[0] for s in js])
        self._qd = np.array([s[1] for s in js])
        self.time = self.steps * self.dt + self._extra_time

    def settle(self, tau, *, vel_tol=DEFAULT_VEL_TOL, hold_time=DEFAULT_HOLD_TIME, max_time=DEFAULT_MAX_TIME,
               abort=None):
        """Apply tau and step until still, stopped by a joint limit, or max_time.

        'settled': every |qd_j| < vel_tol at every step for hold_time (sim) seconds,
        no joint at a limit.  'joint_limit': a joint within limit_margin of a limit
        that is not moving away from it (ends at once; an arm that starts at a
        limit and is pulled off it, e.g. going home after a hit, is not stopped).
        'timeout': neither within max_time (or ``abort()`` became true: it is asked every 256 steps).
        """
        applied, clamped = self.set_torque(tau)
        start_steps = self.steps
        hold_steps = max(1, int(np.ceil(hold_time * self.physics_rate - 1e-9)))
        max_steps = max(1, int(np.ceil(max_time * self.physics_rate - 1e-9)))
        bounds = list(zip((self.lower + self.limit_margin).tolist(), (self.upper - self.limit_margin).tolist()))
        vt = float(vel_tol)
        still = 0
        status = 'timeout'
        step = self._step_once
        for i in range(max_steps):
            if abort is not None and not i & 255 and abort():
                break
            js = step()
            hit = False
            moving = False
            for (lo, hi), s in zip(bounds, js):
                if (s[0] <= lo and s[1] < vt) or (s[0] >= hi and s[1] > -vt):
                    hit = True
                if not -vt < s[1] < vt:
                    moving = True
            if hit:
                status = 'joint_limit'
                break
            if moving:
                still = 0
            else:
                still += 1
                if still >= hold_steps:
                    status = 'settled'
                    break
        self._sync()
        steps = self.steps - start_steps
        return SettleResult(status, self._q.copy(), self._qd.copy(), applied, clamped,
                            steps * self.dt, steps)

    def hold(self, q_target, *, kp, kd=None, tau_ff=None, vel_tol=DEFAULT_VEL_TOL,
             hold_time=DEFAULT_HOLD_TIME, max_time=DEFAULT_MAX_TIME, rate=1000.0, abort=None):
        """Hold ``q_target`` with a PD controller plus feed-forward, until still.

        tau = tau_ff + kp (q* - q) - kd qd, clamped to the torque limits and
        recomputed every physics step.  The steady state is a true static pair:
        ``tau_applied`` (the last torque) holds the settled ``q`` still, as a
        torque sensor would measure it.  With ``tau_ff`` = Ĝ(q*) the remaining
        offset q* - q shows how good the feed-forward is.  Status as in
        :meth:`settle`.  A stiff PD needs small steps: the hold runs at ``rate``
        Hz (the physics time step is restored afterwards; the time spent is added
        to the sim clock).  ``abort``: as in :meth:`settle`.
        """
        q_t = np.asarray(q_target, dtype=float)
        if q_t.shape != (self.n,) or not np.all(np.isfinite(q_t)):
            raise ValueError(f'q_target must be {self.n} finite values')
        kp = np.broadcast_to(np.asarray(kp, dtype=float), (self.n,))
        kd = 2.0 * np.sqrt(kp) if kd is None else np.broadcast_to(np.asarray(kd, dtype=float), (self.n,))
        ff = np.zeros(self.n) if tau_ff is None else np.asarray(tau_ff, dtype=float)
        hold_steps = max(1, int(np.ceil(hold_time * rate - 1e-9)))
        max_steps = max(1, int(np.ceil(max_time * rate - 1e-9)))
        pb.setTimeStep(1.0 / rate, physicsClientId=self._cid)
        steps0 = self.steps
        q, qd = self.state()
        clamped_any = np.zeros(self.n, dtype=bool)
        still, status, steps = 0, 'timeout', 0
        for i in range(max_steps):
            if abort is not None and not i & 255 and abort():
                break
            applied, clamped = self.set_torque(ff + kp * (q_t - q) - kd * qd)
            clamped_any |= clamped
            js = self._step_once()
            steps += 1
            q = np.array([s[0] for s in js])
            qd = np.array([s[1] for s in js])
            if np.any(((q <= self.lower + self.limit_margin) & (qd < vel_tol))
                      | ((q >= self.upper - self.limit_margin) & (qd > -vel_tol))):
                status = 'joint_limit'
                break
            if np.all(np.abs(qd) < vel_tol):
                still += 1
                if still >= hold_steps:
                    status = 'settled'
                    break
            else:
                still = 0
        pb.setTimeStep(self.dt, physicsClientId=self._cid)
        self.steps = steps0
        self._extra_time += steps / rate
        self._sync()
        return SettleResult(status, self._q.copy(), self._qd.copy(), applied, clamped_any,
                            steps / rate, steps)
