"""One client of the arm, owned by a node (babbler, symmetry_discovery) or a tool (batch, learn).

:class:`ArmClient` is a plain class, not a node.  It offers what the learning side asks of an
arm, each as an asynchronous request whose callback receives :class:`Outcome` s:

* ``settle(tau)`` / ``settle_batch(taus)``: apply a torque and wait until the arm is still
  (Alg. 1 l. 18); the outcome is a static pair (q, tau_applied) if it settled;
* ``hold(q, tau_ff)`` / ``hold_batch``: a PD hold of q plus feed-forward until still, optionally
  put there first (``teleport``); the torque that holds it is a measured static pair;
* ``step_profile(taus, duration)``: a torque profile, each row for ``duration`` (Alg. 3 l. 7-9);
  one outcome per row, status ``moving`` or ``joint_limit`` (the rest of the profile is skipped);
* ``reset(q)``: bring the arm to q at rest (None: the arm's own home);
* ``sst_step(explorer, home)``: one step of the SST random walk (:mod:`isl_ros.sst_exploration`);
* ``ready()``: the arm is discovered and every request would reach it.

One request is outstanding at a time.  The client owns the request ids (from a range of
:mod:`isl_ros.wire`), resends after ``reply_timeout`` and gives up after ``max_resends``
(``on_give_up(reason)``, and :class:`ArmGaveUp` from :meth:`ArmClient.wait`), and counts
requests, resends and the robot time the arm spent on them (sim seconds: what a real arm
would need).

How the requests reach the arm is a backend, chosen by the ``interface`` parameter of the nodes:

* ``'sim'`` (:class:`SimBackend`): the simulator's accelerator topics ``arm/settle_request``,
  ``arm/hold_request``, ``arm/step_request`` -> ``arm/settled``, and ``arm/reset`` (teleport);
* ``'standard'`` (:class:`isl_ros.ros.standard_backend.StandardBackend`): ros2_control's
  standard topics alone, ``joint_states`` in and ``effort_controller/commands`` out: settled =
  every |qd| below a tolerance for a dwell time, judged on the joint-state stamps, with a
  timeout; a joint limit recognised from the positions; holds, step profiles and going home
  (physically: PD + feed-forward, never a teleport) by one effort command per joint state
  (:mod:`isl_ros.effort_control`).  Works with any arm that has these two topics.

See :class:`ArmBackend` for the contract.
"""
import time

import numpy as np
from sensor_msgs.msg import JointState
from std_msgs.msg import Float64MultiArray

from isl_ros import wire
from isl_ros.effort_control import Outcome
from isl_ros.ros.graph import subscribed_by
from isl_ros.ros.params import ParameterError
from isl_ros.ros.requests import PendingRequest
from isl_ros.ros.standard_backend import StandardBackend, StandardOptions
from isl_ros.wire import BadMessage

RESET_TOL = 1e-9          # rad, rad/s: a reset is done when joint_states shows q at rest this exactly
RESET_HOME_WAIT = 0.5     # s (wall): reset to the arm's own (unknown) home is assumed done after this
ARM_SILENT = 1.0          # s (wall) without a joint state: the arm is gone (killed, restarting); requests wait


__all__ = ['ArmClient', 'ArmGaveUp', 'Outcome', 'INTERFACES', 'StandardOptions']


class ArmGaveUp(RuntimeError):
    """The arm did not answer a request (after every resend); the message says which and why."""


class ArmBackend:
    """How requests reach an arm.  One request at a time; the backend ends each one with
    ``client._complete(outcomes)`` (one :class:`Outcome` per row) or ``client._give_up(reason)``.

    ``settle``: apply each torque row in turn until still (or a joint limit, or a timeout).
    ``hold``: PD hold of each q row plus the feed-forward row until still; ``teleport`` = may put
    the arm at q first (a backend that cannot teleport moves it there physically).
    ``step_profile``: apply each row for ``duration`` s, status 'moving', or 'joint_limit' from
    the row where a joint stops at a limit on (the remaining rows repeat that state).
    ``reset``: the arm at q at rest (q None: its home); one outcome; ``tau_ff`` (or None) is
    the torque that holds q (a backend that moves the arm physically holds it with that and
    leaves it applied).
    """

    def __init__(self, client, node):
        self.client, self.node = client, node

    def ready(self):
        raise NotImplementedError

    def settle(self, taus):
        raise NotImplementedError

    def hold(self, Q, F, teleport):
        raise NotImplementedError

    def step_profile(self, taus, duration):
        raise NotImplementedError

    def reset(self, q, tau_ff=None):
        raise NotImplementedError

    def tick(self, now):
        """Called every 50 ms: timeouts, resends."""


class SimBackend(ArmBackend):
    """The simulated arm's accelerator topics (msgs_doc/arm.md): one message per request, one reply."""

    def __init__(self, client, node):
        super().__init__(client, node)
        pub = lambda topic, qos: node.create_publisher(Float64MultiArray, topic, qos)  # noqa: E731
        self.pubs = {'settle': pub(wire.ARM_SETTLE_REQUEST, wire.ARM_REQUESTS),
                     'hold': pub(wire.ARM_HOLD_REQUEST, wire.ARM_REQUESTS),
                     'step': pub(wire.ARM_STEP_REQUEST, wire.ARM_REQUESTS),
                     'reset': pub(wire.ARM_RESET, wire.STATE)}
        node.create_subscription(Float64MultiArray, wire.ARM_SETTLED, self._on_settled, wire.ARM_REQUESTS)
        self.pending = None          # PendingRequest
        self.rows = 0
        self.reset_target = None     # q of an outstanding reset, or None
        self.reset_until = None      # wall time a reset to the arm's home is assumed done

    def ready(self):
        node = self.node
        if not all(p.get_subscription_count() > 0 for p in self.pubs.values()):
            return False
        if node.count_publishers(node.resolve_topic_name(wire.ARM_SETTLED)) == 0:
            return False
        arm = self.client.arm_node
        return arm is None or subscribed_by(node, wire.ARM_SETTLE_REQUEST, arm)

    def _send(self, kind, table, rows, **fields):
        c = self.client
        msg = table.encode(table.pack(c.n, id=c.next_id, **fields), c.n)
        self.rows = rows
        timeout = c.reply_timeout + c.row_timeout * rows
        self.pending = PendingRequest(c.next_id, msg, self.pubs[kind], timeout, c.max_resends,
                                      f'arm {kind} request', on_resend=c._on_resend)
        c.next_id += 1

    def settle(self, taus):
        self._send('settle', wire.SETTLE_REQ, len(taus), tau=taus)

    def hold(self, Q, F, teleport):
        self._send('hold', wire.HOLD_REQ, len(Q), teleport=1.0 if teleport else 0.0, q=Q, tau_ff=F)

    def step_profile(self, taus, duration):
        self._send('step', wire.STEP_REQ, len(taus), duration=duration, tau=taus)

    def reset(self, q, tau_ff=None):
        c = self.client
        msg = Float64MultiArray(data=[] if q is None else [float(v) for v in q])
        if q is None:                # the arm's own home: nothing in joint_states tells us it is there
            self.reset_until = time.monotonic() + RESET_HOME_WAIT
            self.pubs['reset'].publish(msg)
            return
        self.reset_target = np.asarray(q, dtype=float)
        self.pending = PendingRequest(0, msg, self.pubs['reset'], c.reply_timeout, c.max_resends,
                                      'arm reset', on_resend=c._on_resend)

    def on_joint_state(self, js):
        """A reset is done when joint_states shows its q at rest."""
        if self.reset_target is None or len(js.position) != len(self.reset_target):
            return
        q = np.asarray(js.position, dtype=float)
        qd = np.asarray(js.velocity, dtype=float) if len(js.velocity) else np.zeros(len(q))
        if np.allclose(q, self.reset_target, atol=RESET_TOL) and np.allclose(qd, 0.0, atol=RESET_TOL):
            self.reset_target = self.pending = None
            self.client._complete([self.client.state_outcome(js)])

    def _on_settled(self, msg):
        c = self.client
        try:
            rows, n = wire.SETTLED_REP.decode(msg, c.n)
            f = wire.SETTLED_REP.unpack(rows, n)
            status = [wire.status_name(s) for s in f['status']]
        except BadMessage as exc:
            c._reject(wire.ARM_SETTLED, str(exc))
            return
        if self.pending is None or self.reset_target is not None or int(f['id'][0]) != self.pending.rid \
                or len(rows) != self.rows:
            return                   # a reply to somebody else's request, or a stale one
        self.pending = None
        c._complete([Outcome(s, q, qd, tau, bool(cl > 0.5), float(t))
                     for s, q, qd, tau, cl, t in zip(status, f['q'], f['qd'], f['tau'], f['clamped'],
                                                     f['sim_time'])])

    def tick(self, now):
        if self.reset_until is not None and now >= self.reset_until:
            self.reset_until = None
            self.client._complete([self.client.state_outcome(None)])
        elif self.pending is not None:
            if self.client.arm_silent(now):          # the arm is gone: wait for it (no resend used up); once
                self.pending.postpone(now)           # it is back, the request is resent after reply_timeout
                return
            reason = self.pending.check(now)
            if reason is not None:
                self.pending = self.reset_target = None
                self.client._give_up(reason)


BACKENDS = {'sim': SimBackend, 'standard': StandardBackend}
INTERFACES = tuple(BACKENDS)


class ArmClient:
    """Requests to the arm with ids, resends, give-up and counters (see the module docstring).

    ``ids``: the first request id (a range of :mod:`isl_ros.wire`); ``n``: the number of joints
    (None: from the first joint_states); ``arm_node``: name of the arm node that must subscribe
    the requests before :meth:`ready` (None: any); ``reply_timeout`` (+ ``row_timeout`` per row
    of a request) before a resend; ``max_resends`` before giving up.  ``on_joints(n)`` is called
    once the first joint state tells n (when it was not given); ``on_waiting()`` when the arm falls
    silent and when it is back (:attr:`waiting` changed: publish diagnostics now).  ``standard``: the
    :class:`StandardOptions` of ``interface='standard'`` (joint names, limits, gains, tolerances).
    """

    def __init__(self, node, interface='sim', *, ids=wire.CLIENT_IDS, n=None, arm_node='arm', reply_timeout=2.0,
                 row_timeout=0.0, max_resends=3, on_give_up=None, on_reject=None, on_joints=None, on_waiting=None,
                 standard=None):
        if interface not in BACKENDS:
            raise ParameterError(f"parameter 'interface': must be one of {', '.join(INTERFACES)} (got {interface!r})")
        self.node, self.interface, self.n, self.arm_node = node, interface, n, arm_node
        self.next_id = int(ids)
        self.reply_timeout, self.row_timeout, self.max_resends = reply_timeout, row_timeout, max_resends
        self.on_give_up, self.on_reject, self.on_joints = on_give_up, on_reject, on_joints
        self.on_waiting = on_waiting   # called when the arm falls silent and when it is back (diagnostics now)
        # rows per kind: what the arm was asked (settles, holds, profile steps, resets)
        self.counters = {'requests': 0, 'rows': 0, 'resends': 0, 'robot_time_s': 0.0, 'rejected': 0,
                         'arm_silences': 0, 'settle_rows': 0, 'hold_rows': 0, 'step_rows': 0, 'reset_rows': 0,
                         'settle_s': 0.0, 'hold_s': 0.0, 'step_s': 0.0, 'reset_s': 0.0}
        self._kind = None
        self.gave_up = ''
        self.last_state = None       # the latest JointState (checked, in the arm's joint order)
        self.joint_names = None      # the arm's joint names (from the first joint state that has them)
        self.last_state_wall = None  # monotonic time of the latest joint state
        self.waiting_since = None    # monotonic time the arm fell silent (None: it is there)
        self.sim_time = None         # the latest arm time seen (joint_states stamps, replies) [s]
        self.first_time = None       # the first one [s]
        self._done = None            # (callback, one outcome or a list)
        self._t_request = None       # sim time when the outstanding request was sent
        if interface == 'standard':
            self.backend = StandardBackend(self, node, standard or StandardOptions())
        else:
            self.backend = BACKENDS[interface](self, node)
        if interface == 'standard' and self.backend.opt.joint_names:    # the joints it drives, by name
            self.joint_names = list(self.backend.opt.joint_names)
        node.create_subscription(JointState, wire.JOINT_STATES, self._on_joint_state, wire.STATE)
        node.create_timer(0.05, self._tick)

    def _tick(self):
        """Every 50 ms: notice a silent arm whether or not a request is out (a node between requests,
        or waiting for something else, must still say it waits for the arm), then the backend's timeouts."""
        now = time.monotonic()
        self.arm_silent(now)
        self.backend.tick(now)

    # ------------------------------------------------------------ state
    @property
    def busy(self):
        return self._done is not None


    def ready(self):
        """The arm is discovered: n is known and every request would reach it."""
        return self.n is not None and self.backend.ready()

    def _set_n(self, n):
        self.n = n
        if self.on_joints is not None:
            self.on_joints(n)

    def _on_joint_state(self, msg):
        """A checked joint state (wire.joint_state; bad ones are rejected and counted), in the arm's order."""
        try:
            checked = wire.joint_state(msg, n=self.n, names=self.joint_names)
        except BadMessage as exc:
            self._reject(wire.JOINT_STATES, str(exc))
            return
        js = JointState(header=msg.header, name=list(checked.names), position=checked.q.tolist(),
                        velocity=[] if checked.qd is None else checked.qd.tolist(),
                        effort=[] if checked.effort is None else checked.effort.tolist())
        if self.joint_names is None and checked.names:
            self.joint_names = list(checked.names)
        now = time.monotonic()
        if self.waiting_since is not None:
            self.node.get_logger().info(f'the arm is back after {now - self.waiting_since:.1f} s without joint '
                                        'states: going on')
            self.waiting_since = None
            if self.on_waiting is not None:
                self.on_waiting()
        self.last_state_wall = now
        if self.n is None:
            self._set_n(checked.n)
        self.last_state = js
        self._see_time(js.header.stamp.sec + js.header.stamp.nanosec * 1e-9)
        if hasattr(self.backend, 'on_joint_state'):
            self.backend.on_joint_state(js)

    def arm_silent(self, now=None):
        """True while no joint state came for ``ARM_SILENT`` s (the arm was killed or restarts): outstanding
        requests then wait instead of using up their resends (logged once, shown by :attr:`waiting`)."""
        now = time.monotonic() if now is None else now
        if self.last_state_wall is None or now - self.last_state_wall <= ARM_SILENT:
            return False
        if self.waiting_since is None:
            self.waiting_since = self.last_state_wall
            self.counters['arm_silences'] += 1
            self.node.get_logger().warning(f'no joint states from the arm for {now - self.last_state_wall:.1f} s: '
                                           'waiting for it (requests are resent when it is back)')
            if self.on_waiting is not None:
                self.on_waiting()
        return True

    @property
    def waiting(self):
        """'' while the arm is there, else what the node waits for (for its diagnostics)."""
        if self.waiting_since is None:
            return ''
        return f'waiting for the arm: no joint states for {time.monotonic() - self.waiting_since:.1f} s'

    def _see_time(self, t):
        self.sim_time = t if self.sim_time is None else max(self.sim_time, t)
        if self.first_time is None:
            self.first_time = t

    @property
    def clock(self):
        """[first, latest] arm time seen [s] (for diagnostics: the arm's clock span), or ''."""
        return '' if self.first_time is None else f'[{self.first_time:.6f}, {self.sim_time:.6f}]'


    def state_outcome(self, js):
        """An outcome from a joint state (the latest one if None): status 'settled', at rest."""
        js = js or self.last_state
        n = self.n or 0
        q = np.asarray(js.position, dtype=float) if js is not None else np.zeros(n)
        tau = np.asarray(js.effort, dtype=float) if js is not None and len(js.effort) else np.zeros(len(q))
        t = js.header.stamp.sec + js.header.stamp.nanosec * 1e-9 if js is not None else 0.0
        return Outcome('settled', q, np.zeros(len(q)), tau, False, t)

    # ------------------------------------------------------------ requests
    def _start(self, done, single, rows, kind):
        if self._done is not None:
            raise RuntimeError('ArmClient: one request at a time (the previous one has not been answered)')
        if self.n is None:
            raise RuntimeError('ArmClient: the number of joints is not known yet (wait for ready())')
        self.gave_up = ''
        self._done = (done, single)
        self._t_request = self.sim_time
        self.counters['requests'] += 1
        self.counters['rows'] += rows
        self.counters[f'{kind}_rows'] += rows
        self._kind = kind

    def settle(self, tau, done):
        """Apply tau until the arm is still; ``done(Outcome)``."""
        self.settle_batch(np.atleast_2d(tau), done, _single=True)

    def settle_batch(self, taus, done, _single=False):
        """Each torque row in turn; ``done([Outcome])``."""
        taus = np.atleast_2d(np.asarray(taus, dtype=float))
        self._start(done, _single, len(taus), 'settle')
        self.backend.settle(taus)

    def hold(self, q, tau_ff, done, teleport=False):
        """PD hold of q (+ feed-forward tau_ff) until still; ``done(Outcome)``."""
        self.hold_batch(np.atleast_2d(q), done, None if tau_ff is None else np.atleast_2d(tau_ff), teleport,
                        _single=True)

    def hold_batch(self, Q, done, tau_ff=None, teleport=False, _single=False):
        """Each row of Q held in turn; ``done([Outcome])``."""
        Q = np.atleast_2d(np.asarray(Q, dtype=float))
        F = np.zeros_like(Q) if tau_ff is None else np.atleast_2d(np.asarray(tau_ff, dtype=float))
        self._start(done, _single, len(Q), 'hold')
        self.backend.hold(Q, F, teleport)

    def step_profile(self, taus, duration, done):
        """A torque profile, each row for ``duration`` s; ``done([Outcome])`` (status moving/joint_limit)."""
        taus = np.atleast_2d(np.asarray(taus, dtype=float))
        self._start(done, False, len(taus), 'step')
        self.backend.step_profile(taus, float(duration))

    def reset(self, q, done, tau_ff=None):
        """The arm at q at rest (q None: the arm's own home); ``done(Outcome)``.  ``tau_ff``: the
        torque that holds q (``tau_home``), which a physical homing holds it with and leaves applied."""
        self._start(done, True, 1, 'reset')
        self.backend.reset(None if q is None else np.asarray(q, dtype=float),
                           None if tau_ff is None else np.asarray(tau_ff, dtype=float))

    def sst_step(self, explorer, done, home):
        """One step of the SST random walk: settle its next torque, tell it the outcome, call
        ``home()`` if it asks to go home (a joint limit), then ``done(Outcome)``."""
        def settled(out):
            if explorer.observe(out.tau_applied, out.status, out.q):
                home()
            done(out)
        self.settle(explorer.next_torque(), settled)

    def wait(self, spin_once, start, timeout=None):
        """Blocking use (tools): ``start(done)`` issues a request; spin until it completes.

        Raises :class:`ArmGaveUp` when the client gives up (or after ``timeout`` seconds).
        """
        box = []
        start(box.append)
        end = None if timeout is None else time.monotonic() + timeout
        while not box:
            if self.gave_up:
                raise ArmGaveUp(self.gave_up)
            if end is not None and time.monotonic() > end:
                raise ArmGaveUp(f'no answer from the arm within {timeout:g} s')
            spin_once(0.01)
        return box[0]

    # ------------------------------------------------------------ backend callbacks
    def _complete(self, outcomes):
        done, single = self._done
        self._done = None
        if outcomes:
            self._see_time(outcomes[-1].sim_time)
            if self._t_request is not None:
                spent = max(0.0, outcomes[-1].sim_time - self._t_request)
                self.counters['robot_time_s'] += spent
                self.counters[f'{self._kind}_s'] += spent
        done(outcomes[0] if single else outcomes)

    def _give_up(self, reason):
        self._done = None
        self.gave_up = reason
        if self.on_give_up is not None:
            self.on_give_up(reason)

    def _on_resend(self, request):
        self.counters['resends'] += 1
        self.node.get_logger().warning(f'no reply to {request.what} {request.rid}; sending it again',
                                       throttle_duration_sec=2.0)

    def _reject(self, topic, reason):
        self.counters['rejected'] += 1
        if self.on_reject is not None:
            self.on_reject(topic, reason)
