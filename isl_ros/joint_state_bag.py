"""A robot's ``sensor_msgs/JointState`` stream read from any rosbag (no rclpy): the input of ``fit``.

:func:`read_joint_states` returns the stamps (the messages' header stamps, in
seconds), positions, velocities and efforts as arrays with one column per
joint, in a fixed joint order: the first message's, or ``joints`` if given.
Joints are matched **by name**, so messages listing them in another order are
permuted (counted as ``reordered``); with ``joints`` given, messages that hold
none of them (another publisher on the topic, e.g. a gripper) are skipped
(``other_joints``).  What makes a bag unusable raises
:class:`JointStateError` with a message saying what and where: no such topic
(the JointState topics there are named), another type, no message, no joint
names, joints renamed half-way, no efforts at all.  Single bad states -- NaN or
inf values, a missing effort or position vector, lengths that do not match the
names -- are refused too unless ``skip_bad`` is set; then they are kept as NaN
rows, so that :func:`isl_ros.static_pairs.static_pairs` ends the still segment
there and counts them.  A stream without velocities is allowed (they are
estimated from the positions over the stamps).
"""
from dataclasses import dataclass, field

import numpy as np

from isl_ros.bag import BagError, messages, open_reader

JOINT_STATE = 'sensor_msgs/msg/JointState'


class JointStateError(ValueError):
    """The bag's joint states cannot give static pairs; the message says why."""


@dataclass
class JointStates:
    """Joint states in one joint order: ``t`` (N,) [s], ``Q``/``QD``/``TAU`` (N, n); QD None if never sent."""

    names: list
    t: np.ndarray
    Q: np.ndarray
    QD: object
    TAU: np.ndarray
    report: dict = field(default_factory=dict)

    @property
    def n(self):
        return len(self.names)


def _stamp(msg):
    return msg.header.stamp.sec + 1e-9 * msg.header.stamp.nanosec


class _Collector:
    """Turns messages into rows in the reference joint order, counting what is wrong."""

    def __init__(self, joints):
        self.names = list(joints) if joints else None
        self.chosen = bool(joints)
        self.other = 0                 # messages of another publisher (none of the chosen joints)
        self.rows, self.t_header, self.t_recv = [], [], []
        self.bad = {'non_finite': 0, 'no_effort': 0, 'no_position': 0, 'bad_length': 0}
        self.first_bad = {}
        self.reordered = 0
        self.any_velocity = False
        self.any_effort = False

    def _mark(self, kind, i, t):
        self.bad[kind] += 1
        self.first_bad.setdefault(kind, (i, t))

    def _order(self, msg, i, t):
        names = list(msg.name)
        if not names:
            raise JointStateError(f'message {i} (t = {t:.3f} s) has no joint names: joints cannot be matched')
        if self.names is None:
            if len(set(names)) != len(names):
                raise JointStateError(f'message {i} names a joint twice: {names}')
            self.names = names
        if names == self.names:
            return None
        missing = [n for n in self.names if n not in names]
        if self.chosen and len(missing) == len(self.names):
            return 'other'
        if missing:
            hint = '' if self.chosen else ' (several publishers on the topic? --joints selects the arm\'s joints)'
            raise JointStateError(f'joints renamed half-way: message {i} (t = {t:.3f} s) has joints {names}, '
                                  f'expected {self.names} (missing {missing}){hint}')
        self.reordered += 1
        return [names.index(n) for n in self.names]

    def add(self, msg, i, recv_ns):
        t = _stamp(msg)
        idx = self._order(msg, i, t)
        if idx == 'other':
            self.other += 1
            return
        k = len(msg.name)
        n = len(self.names)
        pos, vel, eff = (np.asarray(v, dtype=float) for v in (msg.position, msg.velocity, msg.effort))
        row = np.full(3 * n, np.nan)
        if len(pos) == 0:
            self._mark('no_position', i, t)
        elif len(eff) == 0:
            self._mark('no_effort', i, t)
        elif len(pos) != k or len(eff) != k or len(vel) not in (0, k):
            self._mark('bad_length', i, t)
        else:
            sel = (lambda v: v) if idx is None else (lambda v: v[idx])
            self.any_effort = True
            row[:n], row[2 * n:] = sel(pos), sel(eff)
            if len(vel):
                self.any_velocity = True
                row[n:2 * n] = sel(vel)
            if not (np.all(np.isfinite(row[:n])) and np.all(np.isfinite(row[2 * n:]))
                    and (not len(vel) or np.all(np.isfinite(row[n:2 * n])))):
                self._mark('non_finite', i, t)
                row[:] = np.nan
        self.rows.append(row)
        self.t_header.append(t)
        self.t_recv.append(recv_ns * 1e-9)


def _topic_of(reader, topic):
    conns = [c for c in reader.connections if c.topic == topic]
    if not conns:
        js = sorted({c.topic for c in reader.connections if c.msgtype == JOINT_STATE})
        hint = f'; JointState topics in the bag: {js}' if js else '; the bag has no sensor_msgs/JointState topic'
        raise JointStateError(f"the bag has no topic '{topic}'{hint}")
    types = {c.msgtype for c in conns}
    if types != {JOINT_STATE}:
        raise JointStateError(f"topic '{topic}' has type {sorted(types)}, not {JOINT_STATE}")
    return sum(c.msgcount for c in conns)


def read_joint_states(path, topic='/joint_states', *, joints=None, skip_bad=False, progress=None):
    """All joint states of ``topic`` in ``path`` -> :class:`JointStates` (JointStateError if unusable).

    ``progress``: optional callable(done, total) called while reading.
    """
    try:
        reader = open_reader(path)
    except BagError as exc:
        raise JointStateError(str(exc)) from None
    try:
        total = _topic_of(reader, topic)
        col = _Collector(joints)
        for i, (_, msgtype, recv, raw) in enumerate(messages(reader, {topic})):
            col.add(reader.deserialize(raw, msgtype), i, recv)
            if progress is not None and i % 500 == 0:
                progress(i, total)
    finally:
        reader.close()
    if progress is not None:
        progress(len(col.rows), total)
    return _finish(col, topic, skip_bad)


def _finish(col, topic, skip_bad):
    if not col.rows:
        raise JointStateError(f"no message on '{topic}' has the joints {col.names}" if col.other
                              else f"topic '{topic}' has no messages")
    if not col.any_effort:
        raise JointStateError(f"no message on '{topic}' has efforts: a static pair needs the torque that held "
                              'the arm (a joint_state_broadcaster with effort interfaces records it)')
    bad = {k: v for k, v in col.bad.items() if v}
    if bad and not skip_bad:
        where = '; '.join(f'{k} {v} (first: message {col.first_bad[k][0]}, t = {col.first_bad[k][1]:.3f} s)'
                          for k, v in bad.items())
        raise JointStateError(f"bad joint states on '{topic}': {where}. Nothing was fitted; --skip-bad drops "
                              'these states (each ends a still segment) and reports them')
    n = len(col.names)
    A = np.vstack(col.rows)
    t = np.asarray(col.t_header)
    stamps = 'header'
    if np.all(t == t[0]):             # a driver that leaves the header empty: the receive time instead
        t, stamps = np.asarray(col.t_recv), 'receive'
    report = {'topic': topic, 'messages': len(col.rows), 'joints': list(col.names), 'reordered': col.reordered,
              'other_joints': col.other,
              'bad_states': dict(col.bad), 'velocities': 'recorded' if col.any_velocity else 'estimated',
              'stamps': stamps}
    return JointStates(list(col.names), t, A[:, :n], A[:, n:2 * n] if col.any_velocity else None, A[:, 2 * n:],
                       report)
