"""Driving an arm through ros2_control's standard topics alone: one torque per joint state.

What the learning side asks of an arm (settle, hold, step profile, go home; see
:class:`isl_ros.ros.arm_client.ArmBackend`) done with nothing but ``joint_states`` in and
``effort_controller/commands`` out.  Plain numpy, no ROS: a *task* gets every joint state
(:class:`State`, on the arm's own clock) and answers with the next torque command or with
nothing; when it is done it holds one :class:`Outcome` per request row.
:class:`isl_ros.ros.standard_backend.StandardBackend` is the ROS shell around it.

* **Settle** (Alg. 1 l. 18): the torque row is commanded; the arm counts as *settled* when
  every |q̇_j| < ``vel_tol`` for ``dwell`` seconds judged on the joint-state stamps
  (:class:`isl_ros.static_pairs.StillnessDetector`), *joint_limit* when a joint rests within
  ``limit_margin`` of a limit of the URDF and does not move away for two states in a row
  (:func:`isl_ros.static_pairs.at_limit`: a limit is recognised from the positions), *timeout*
  after ``max_time`` sim seconds.  The outcome is the static pair at the state that ended the
  dwell: its q and the effort it reports (the torque the arm applied; without efforts, the
  command), as the simulator's own settle reports its last state.
* **Command latency.** A row judges only joint states produced after its command took effect.
  A state counts once its ``effort`` equals a command of this row (a ros2_control effort
  interface reports the applied effort, and the simulators here echo the command exactly), or
  else once its stamp is ``command_latency`` sim seconds after the newest stamp seen when the
  row's first command went out (for arms whose effort is a measured torque, or none).
* **Hold** (PD + feed-forward): τ = τ_ff + Kp (q_ref − q) − Kd q̇, one command per state,
  with q_ref moving from where the arm was to q* at ``move_speed`` rad/s (the arm is moved
  there physically, never teleported); then still for ``dwell`` = a measured static pair
  (at rest τ_applied = G(q)).
* **Step profile** (Alg. 3 l. 7-9): row k is commanded from t₀ + k·d to t₀ + (k+1)·d on the
  stamps (t₀: its first row took effect); outcome ``moving`` at each row's end, or
  ``joint_limit`` from the row at which a joint rests at a limit on.
* **Go home** (:class:`ResetTask`): a hold of q with the given feed-forward; while the arm
  is still farther than ``reset_tol`` from q, the torque it measured at rest becomes the new
  feed-forward (so the offset shrinks by about (∂G/∂q)/Kp each time, without a model); then
  the final torque (τ_home) is commanded alone and the arm settles under it.

Every command passes :func:`isl_ros.compensation.safe_command`, the gate the compensator uses
too (the right length, finite, clamped to the torque limits that are known), before it is
published.
"""
from collections import deque
from dataclasses import dataclass
from typing import Optional

import numpy as np

from isl_ros.compensation import Command, UnsafeCommand, safe_command  # noqa: F401  the one gate (compensator's)
from isl_ros.static_pairs import StillnessDetector, at_limit


@dataclass(frozen=True)
class Outcome:
    """What one request row did to the arm."""

    status: str               # 'settled', 'joint_limit', 'timeout' or 'moving' (wire.STATUS_NAMES)
    q: np.ndarray             # configuration at the end [rad]
    qd: np.ndarray            # velocity at the end [rad/s]
    tau_applied: np.ndarray   # torque applied at the end, after clamping [Nm]
    clamped: bool             # a torque was clamped to the limits
    sim_time: float           # the arm's clock at the end [s]

    @property
    def settled(self):
        return self.status == 'settled'


@dataclass(frozen=True)
class State:
    """One joint state in the client's joint order: stamp [s], q [rad], q̇ [rad/s], effort [Nm] or None."""

    t: float
    q: np.ndarray
    qd: np.ndarray
    effort: Optional[np.ndarray] = None


@dataclass(frozen=True)
class Tuning:
    """How the standard-topic client judges and drives the arm (the ``interface:=standard`` parameters)."""

    vel_tol: float = 5e-5          # rad/s: every |qd| below this is still
    dwell: float = 0.2             # sim s still = settled
    max_time: float = 30.0         # sim s before a settle or hold ends with timeout
    kp: object = 30.0              # Nm/rad: PD stiffness of holds (one value, or one per joint)
    kd: object = 1.0               # Nm s/rad: PD damping of holds (one value, or one per joint)
    move_speed: float = 1.0        # rad/s: the hold's reference moves at most this fast
    command_latency: float = 0.05  # sim s: a state this long after the command counts (no effort echo)
    limit_margin: float = 1e-3     # rad: this close to a limit and not moving away = at the limit
    reset_tol: float = 1e-3        # rad: going home ends this close to the home posture
    reset_refine: int = 6          # feed-forward refinements of going home
    effort_tol: float = 1e-9       # Nm: an effort this close to a command echoes it

    def __post_init__(self):
        for k in ('kp', 'kd'):
            object.__setattr__(self, k, np.atleast_1d(np.asarray(getattr(self, k), dtype=float)).copy())
        for k in ('vel_tol', 'max_time', 'kp', 'move_speed', 'limit_margin', 'reset_tol', 'effort_tol'):
            v = np.asarray(getattr(self, k))
            if not (v.size and np.all(np.isfinite(v)) and np.all(v > 0)):
                raise ValueError(f'{k} must be > 0 (got {getattr(self, k)!r})')
        for k in ('dwell', 'kd', 'command_latency'):
            v = np.asarray(getattr(self, k))
            if not (v.size and np.all(np.isfinite(v)) and np.all(v >= 0)):
                raise ValueError(f'{k} must be >= 0 (got {getattr(self, k)!r})')


class Effect:
    """Has a command of this row taken effect in a joint state?  (the module docstring: latency)"""

    def __init__(self, t_sent, latency, tol):
        self.t_sent, self.latency, self.tol = t_sent, latency, tol
        self.sent = deque(maxlen=256)
        self.seen = False

    def add(self, data):
        self.sent.append(np.asarray(data, dtype=float))

    def check(self, st):
        if not self.seen:
            if st.effort is not None and any(np.all(np.abs(st.effort - c) <= self.tol) for c in self.sent):
                self.seen = True
            elif self.t_sent is None or st.t >= self.t_sent + self.latency - 1e-12:
                self.seen = True
        return self.seen


class Judge:
    """One row's verdict on the states after its command took effect: joint limit, settled, timeout."""

    def __init__(self, tuning, lower, upper, t_sent):
        self.tu, self.lower, self.upper = tuning, lower, upper
        self.effect = Effect(t_sent, tuning.command_latency, tuning.effort_tol)
        self.still = StillnessDetector(tuning.vel_tol, tuning.dwell)
        self.t_effect = None
        self.at_limit = 0
        self.pair = None

    def verdict(self, st, settle=True, max_time=None, pulled=None):
        """'joint_limit', 'settled', 'timeout' or None (go on); ``settle`` False: no stillness yet;
        ``pulled``: per joint, a hold's reference pulls it off a limit it rests at (no hit)."""
        if not self.effect.check(st):
            return None
        if self.t_effect is None:
            self.t_effect = st.t
        resting = None if self.lower is None else at_limit(st.q, st.qd, self.lower, self.upper,
                                                           self.tu.limit_margin, self.tu.vel_tol)
        if resting is not None and pulled is not None:
            resting &= ~pulled
        if resting is not None and resting.any():
            self.at_limit += 1
            if self.at_limit >= 2:
                return 'joint_limit'
        else:
            self.at_limit = 0
        if settle:
            self.pair = self.still.update(st.t, st.q, st.qd, st.effort)
            if self.pair is not None:
                return 'settled'
        else:
            self.still.reset()
        if st.t - self.t_effect >= (self.tu.max_time if max_time is None else max_time):
            return 'timeout'
        return None


class Task:
    """A request to the arm: ``next(state)`` -> the torque to command now or None; ``sent(command)``
    tells it what went out; ``done`` and ``outcomes`` (one per row) when finished."""

    def __init__(self, tuning, lower=None, upper=None):
        self.tu = tuning
        self.lower = None if lower is None else np.asarray(lower, dtype=float)
        self.upper = None if upper is None else np.asarray(upper, dtype=float)
        self.outcomes = []
        self.done = False
        self.clamped = False
        self.last_sent = None

    def sent(self, command):
        self.last_sent = np.asarray(command.data, dtype=float)
        self.clamped |= bool(np.any(command.clamped))

    def _outcome(self, status, st, pair=None):
        """The row's outcome at state ``st``: its q and the effort it reports (else the last command)."""
        tau = st.effort if st.effort is not None else self.last_sent
        self.outcomes.append(Outcome(status, np.array(st.q), np.array(st.qd), np.array(tau, dtype=float),
                                     self.clamped, float(st.t)))
        self.clamped = False


class SettleTask(Task):
    """Each torque row in turn until still, a joint limit or a timeout (one command per state)."""

    def __init__(self, taus, tuning, lower=None, upper=None):
        super().__init__(tuning, lower, upper)
        self.taus = np.atleast_2d(np.asarray(taus, dtype=float))
        self.k = 0
        self.judge = None

    def next(self, st):
        if self.done:
            return None
        if self.judge is None:
            self.judge = Judge(self.tu, self.lower, self.upper, st.t)
            return self.taus[self.k]
        verdict = self.judge.verdict(st)
        if verdict is None:
            return self.taus[self.k]
        self._outcome(verdict, st)
        self.k += 1
        if self.k == len(self.taus):
            self.done = True
            return None
        self.judge = Judge(self.tu, self.lower, self.upper, st.t)
        return self.taus[self.k]

    def sent(self, command):
        super().sent(command)
        self.judge.effect.add(command.data)


class Ramp:
    """A reference from q0 (at t0) to q1, straight in joint space, starting and ending at rest
    (smoothstep s = 3u² − 2u³), no joint faster than ``speed``."""

    def __init__(self, q0, q1, t0, speed):
        self.q0, self.q1, self.t0 = np.asarray(q0, dtype=float), np.asarray(q1, dtype=float), float(t0)
        dist = float(np.max(np.abs(self.q1 - self.q0))) if len(self.q0) else 0.0
        self.duration = 1.5 * dist / speed            # the peak speed of a smoothstep is 1.5x its mean

    def __call__(self, t):
        if self.duration <= 0 or t >= self.t0 + self.duration:
            return self.q1
        u = max(0.0, (t - self.t0) / self.duration)
        return self.q0 + (3 * u * u - 2 * u ** 3) * (self.q1 - self.q0)

    def finished(self, t):
        return t >= self.t0 + self.duration


def pd_torque(ff, kp, kd, q_ref, q, qd):
    """The hold law: τ = τ_ff + Kp (q_ref − q) − Kd q̇."""
    return np.asarray(ff) + kp * (np.asarray(q_ref) - q) - kd * np.asarray(qd)


class HoldTask(Task):
    """Each row of Q held with PD + feed-forward (the reference ramped there) until still."""

    def __init__(self, Q, F, tuning, lower=None, upper=None):
        super().__init__(tuning, lower, upper)
        self.Q = np.atleast_2d(np.asarray(Q, dtype=float))
        self.F = np.atleast_2d(np.asarray(F, dtype=float))
        self.k = 0
        self.judge = self.ramp = None

    def _begin(self, st):
        self.judge = Judge(self.tu, self.lower, self.upper, st.t)
        self.ramp = Ramp(st.q, self.Q[self.k], st.t, self.tu.move_speed)

    def _law(self, st):
        return pd_torque(self.F[self.k], self.tu.kp, self.tu.kd, self.ramp(st.t), st.q, st.qd)

    def next(self, st):
        if self.done:
            return None
        if self.judge is None:
            self._begin(st)
            return self._law(st)
        # a joint resting at a limit while the hold's target lies inside is being pulled off it: no hit
        ref, m = self.Q[self.k], self.tu.limit_margin
        pulled = None if self.lower is None else (((st.q <= self.lower + m) & (ref > st.q + m))
                                                  | ((st.q >= self.upper - m) & (ref < st.q - m)))
        verdict = self.judge.verdict(st, settle=self.ramp.finished(st.t),
                                     max_time=self.tu.max_time + self.ramp.duration, pulled=pulled)
        if verdict is None:
            return self._law(st)
        self._outcome(verdict, st)
        self.k += 1
        if self.k == len(self.Q):
            self.done = True
            return None
        self._begin(st)
        return self._law(st)

    def sent(self, command):
        super().sent(command)
        self.judge.effect.add(command.data)


class StepTask(Task):
    """A torque profile: each row for ``duration`` s on the stamps; 'moving' per row, or 'joint_limit' on."""

    def __init__(self, taus, duration, tuning, lower=None, upper=None):
        super().__init__(tuning, lower, upper)
        self.taus = np.atleast_2d(np.asarray(taus, dtype=float))
        self.duration = float(duration)
        self.k = 0
        self.judge = None

    def next(self, st):
        if self.done:
            return None
        if self.judge is None:
            self.judge = Judge(self.tu, self.lower, self.upper, st.t)
            return self.taus[0]
        verdict = self.judge.verdict(st, settle=False, max_time=np.inf)
        if verdict == 'joint_limit':
            while len(self.outcomes) < len(self.taus):
                self._outcome('joint_limit', st)
            self.done = True
            return None
        if self.judge.t_effect is not None:
            while self.k < len(self.taus) and st.t >= self.judge.t_effect + (self.k + 1) * self.duration - 1e-9:
                self._outcome('moving', st)
                self.k += 1
            if self.k == len(self.taus):
                self.done = True
                return None
        return self.taus[self.k]

    def sent(self, command):
        super().sent(command)
        if self.k == 0:
            self.judge.effect.add(command.data)


class ResetTask(Task):
    """Go to q physically: a hold with ``tau_ff``, refined by the torque measured at rest (and
    started again from where it ended if it hit a limit or timed out; ``reset_refine`` tries in
    all), then the arm settles under ``tau_release`` (default: the last holding torque).  One outcome."""

    def __init__(self, q, tau_ff, tuning, lower=None, upper=None, tau_release=None):
        super().__init__(tuning, lower, upper)
        self.q = np.asarray(q, dtype=float)
        self.ff = np.asarray(tau_ff, dtype=float)
        self.release = None if tau_release is None else np.asarray(tau_release, dtype=float)
        self.refined = 0
        self.sub = HoldTask(self.q, self.ff, tuning, lower, upper)
        self.holding = True

    def next(self, st):
        if self.done:
            return None
        tau = self.sub.next(st)
        if not self.sub.done:
            return tau
        out = self.sub.outcomes[-1]
        if self.holding:
            off = float(np.max(np.abs(out.q - self.q)))
            if self.refined < self.tu.reset_refine and (out.status != 'settled' or off > self.tu.reset_tol):
                self.refined += 1
                if out.status == 'settled':
                    self.ff = out.tau_applied      # G at the offset configuration, measured
                # else: the hold ran into a limit (a transient) or did not settle: start it again from here
                self.sub = HoldTask(self.q, self.ff, self.tu, self.lower, self.upper)
                return self.sub.next(st)
            if out.status != 'settled':
                self.outcomes = [out]
                self.done = True
                return None
            self.holding = False
            release = self.release if self.release is not None else out.tau_applied
            self.sub = SettleTask(release, self.tu, self.lower, self.upper)
            return self.sub.next(st)
        self.outcomes = [out]
        self.done = True
        return None

    def sent(self, command):
        super().sent(command)
        self.sub.sent(command)
