"""Static pairs from joint-state streams: when is an arm still, and what torque held it there.

At rest, the torque applied to an arm equals its gravity torque: (q, τ) is a
measured point of the inverse statics model G (the paper's samples).  Whether
the arm is at rest is judged on the joint states alone, as a real ros2_control
arm provides them: every |q̇_j| below ``vel_tol`` for at least ``dwell``
seconds, judged on the message stamps (never on wall time), and, optionally,
no joint drifting more than ``pos_tol`` from the segment's mean (a slow creep).

* :class:`StillnessDetector` works on a live stream (settle detection of the
  standard-topic arm client, learning while working in the compensator): it
  reports a segment once, the moment it has been still for ``dwell``.
* :func:`static_pairs` works on a recording (``fit`` on a rosbag2): one pair per
  still segment, the mean q and mean effort over the whole segment, and a report
  of what was rejected and why.

Missing velocities are estimated by finite differences of the positions over
the stamps.  A stamp that goes backwards (an arm restart, a looped bag) ends the
current segment and starts afresh.
"""
from dataclasses import dataclass
from typing import Optional

import numpy as np

DEFAULT_VEL_TOL = 1e-3      # rad/s
DEFAULT_DWELL = 0.2         # s


@dataclass
class StaticPair:
    """One still segment: mean configuration and mean torque over ``[t_start, t_end]``."""

    t_start: float
    t_end: float
    q: np.ndarray
    tau: Optional[np.ndarray]
    count: int

    @property
    def duration(self):
        return self.t_end - self.t_start


def at_limit(q, qd, lower, upper, margin=1e-3, vel_tol=DEFAULT_VEL_TOL):
    """Joints resting against a limit: within ``margin`` of it and not moving away (bool per joint)."""
    q, qd = np.asarray(q, dtype=float), np.asarray(qd, dtype=float)
    lo = (q <= np.asarray(lower) + margin) & (qd < vel_tol)
    hi = (q >= np.asarray(upper) - margin) & (qd > -vel_tol)
    return lo | hi


class _Segment:
    """Running sums of one still segment."""

    def __init__(self, t, q, tau):
        self.t0 = self.t1 = t
        self.n = 1
        self.sq = q.copy()
        self.st = None if tau is None else tau.copy()
        self.qmin, self.qmax = q.copy(), q.copy()

    def add(self, t, q, tau):
        self.t1 = t
        self.n += 1
        self.sq += q
        if self.st is not None:
            self.st = None if tau is None else self.st + tau
        np.minimum(self.qmin, q, out=self.qmin)
        np.maximum(self.qmax, q, out=self.qmax)

    def pair(self):
        return StaticPair(self.t0, self.t1, self.sq / self.n, None if self.st is None else self.st / self.n, self.n)


class StillnessDetector:
    """Streaming stillness: feed every joint state, get a :class:`StaticPair` once per still segment.

    ``update`` returns the pair (mean over the segment so far) the first time the
    current segment has lasted ``dwell`` seconds, and None otherwise.
    ``segment()`` is the current still segment so far (or None while moving).
    """

    def __init__(self, vel_tol=DEFAULT_VEL_TOL, dwell=DEFAULT_DWELL, pos_tol=None):
        if not vel_tol > 0 or not dwell >= 0 or (pos_tol is not None and not pos_tol > 0):
            raise ValueError('need vel_tol > 0, dwell >= 0 and pos_tol > 0 (or None)')
        self.vel_tol, self.dwell, self.pos_tol = float(vel_tol), float(dwell), pos_tol
        self.time_resets = 0
        self.reset()

    def reset(self):
        """Forget the current segment (e.g. after a new torque was commanded)."""
        self._seg = None
        self._reported = False
        self._last = None           # (t, q) of the previous state, for velocity estimates

    def _velocity(self, t, q, qd):
        if qd is not None and len(qd) == len(q):
            return np.asarray(qd, dtype=float)
        if self._last is None or t <= self._last[0]:
            return None
        return (q - self._last[1]) / (t - self._last[0])

    def update(self, t, q, qd=None, tau=None):
        t = float(t)
        q = np.asarray(q, dtype=float)
        tau = None if tau is None or len(tau) != len(q) else np.asarray(tau, dtype=float)
        if self._last is not None and t < self._last[0]:
            self.time_resets += 1
            self.reset()
        v = self._velocity(t, q, qd)
        self._last = (t, q)
        still = v is not None and bool(np.all(np.abs(v) < self.vel_tol))
        if still and self._seg is not None and self.pos_tol is not None:
            lo, hi = np.minimum(self._seg.qmin, q), np.maximum(self._seg.qmax, q)
            still = bool(np.all(hi - lo <= 2 * self.pos_tol))
        if not still:
            self._seg, self._reported = None, False
            return None
        if self._seg is None:
            self._seg = _Segment(t, q, tau)
        else:
            self._seg.add(t, q, tau)
        if not self._reported and self._seg.t1 - self._seg.t0 >= self.dwell - 1e-9:
            self._reported = True
            return self._seg.pair()
        return None

    def segment(self):
        return None if self._seg is None else self._seg.pair()


def static_pairs(t, Q, QD=None, TAU=None, *, vel_tol=DEFAULT_VEL_TOL, dwell=DEFAULT_DWELL, pos_tol=None):
    """All still segments of a recording -> (pairs, report).

    One pair per segment that lasted at least ``dwell``: the mean q and mean
    effort over the whole segment.  ``report`` counts the states, the segments
    found, the still stretches too short to count (``short``), and the states
    skipped because a value was NaN/inf (``non_finite``) or the stamp went back
    (``time_resets``).
    """
    t = np.asarray(t, dtype=float)
    Q = np.atleast_2d(np.asarray(Q, dtype=float))
    QD = None if QD is None else np.atleast_2d(np.asarray(QD, dtype=float))
    TAU = None if TAU is None else np.atleast_2d(np.asarray(TAU, dtype=float))
    det = StillnessDetector(vel_tol, dwell, pos_tol)
    pairs, report = [], {'states': len(t), 'segments': 0, 'short': 0, 'non_finite': 0, 'time_resets': 0}
    current = None

    def close():
        if current is None:
            return
        if current.duration >= dwell - 1e-9:
            pairs.append(current)
        else:
            report['short'] += 1

    for i in range(len(t)):
        row = [Q[i]] + ([] if QD is None else [QD[i]]) + ([] if TAU is None else [TAU[i]])
        if not np.isfinite(t[i]) or not all(np.all(np.isfinite(r)) for r in row):
            report['non_finite'] += 1
            close()
            current = None
            det.reset()
            continue
        resets = det.time_resets
        det.update(t[i], Q[i], None if QD is None else QD[i], None if TAU is None else TAU[i])
        seg = det.segment()
        if det.time_resets != resets or seg is None or (current is not None and seg.t_start != current.t_start):
            close()
            current = None
        if seg is not None:
            current = seg
    close()
    report['time_resets'] = det.time_resets
    report['segments'] = len(pairs)
    return pairs, report
