"""Property-based fuzzing of every subscription of a node (hypothesis): well-typed messages that break
their contract, sent into real nodes on one in-process executor.

A *rig* holds one node under test (plus what it needs), publishers on each of its input topics and
an oracle: for every example it draws a topic and a *kind* (``good``, or a mutation that breaks the
contract: a wrong schema label, a lying layout, a wrong width, no rows, NaN/±inf, a value beyond
its plausibility bound, a duplicate or out-of-order sequence number, repeated or missing joint
names, ...), publishes it, waits until the node has handled it and checks that

* a bad message was rejected and counted exactly once, on its topic;
* a good one was taken, with the effect a reference computes (a mirror learner fed only the good
  samples, the control law on the model, ...);

and at the end (:meth:`Rig.finish`) that the node is alive, kept its last good state, logged its
rejections, and that no bad value reached a torque command or a model (the saved model is loaded
and compared with the mirror; every command seen is checked by :class:`TorqueWitness`).

``run(rig, examples, burst)`` drives one rig (``tests/test_fuzz.py`` with a small profile,
``bench/reliability.py`` with the full campaign) and returns its figures: messages sent,
rejected, accepted, crashes (exceptions out of a callback), wall time.
"""
import math
import time
import traceback
from dataclasses import dataclass, field

import numpy as np
import os

from hypothesis import HealthCheck, Phase, given, settings, strategies as st
from std_msgs.msg import Float64MultiArray, MultiArrayDimension

from isl_ros import wire

NONFINITE = (math.nan, math.inf, -math.inf)
HUGE = (1e300, -1e300)
TABLE_MUTATIONS = ('label', 'columns_label', 'no_layout', 'extra_dim', 'lying_rows', 'truncated', 'width',
                   'empty', 'nonfinite', 'absurd')
# values beyond each field's bound (wire.FIELD_BOUNDS), besides 1e300
ABSURD = {'q': (1e6, -1e6, 101.0), 'tau': (2e4, -1e5), 'tau_ff': (2e4,), 'qd': (1e4,), 'w': (-0.1, 1.5, 7.0),
          'seq': (0.0, -1.0, 1.5, 2.0 ** 60), 'id': (0.0, -5.0, 0.5, 2.0 ** 60), 'source': (-1.0, 2.0 ** 40, 0.5),
          'after_seq': (-2.0, 0.5), 'status': (7.0, -1.0, 0.5), 'clamped': (0.5, 2.0), 'teleport': (0.5, -1.0),
          'sim_time': (-1.0, 1e12), 'duration': (-0.1, 1e4), 'upsilon': (0.0, 2.0), 'exact': (0.5,),
          'rms': (-1.0,), 'support': (-1.0, 0.5), 'lower': (1e3,), 'upper': (1e3,), 'A': (1e3,), 'd': (1e3,)}


class Crash(AssertionError):
    """An exception escaped a node's callback (in a process it would have ended the node)."""


@dataclass
class Figures:
    """What one rig's fuzz run did."""

    node: str
    sent: int = 0
    rejected: int = 0
    accepted: int = 0
    crashes: int = 0
    burst: int = 0
    seconds: float = 0.0
    seconds_examples: float = 0.0
    seconds_burst: float = 0.0
    by_kind: dict = field(default_factory=dict)
    by_topic: dict = field(default_factory=dict)

    def count(self, topic, kind, bad):
        self.sent += 1
        self.rejected += bool(bad)
        self.accepted += not bad
        self.by_kind[kind] = self.by_kind.get(kind, 0) + 1
        self.by_topic[topic] = self.by_topic.get(topic, 0) + 1

    def as_dict(self):
        return {'node': self.node, 'sent': self.sent, 'rejected': self.rejected, 'accepted': self.accepted,
                'burst': self.burst, 'crashes': self.crashes, 'seconds': round(self.seconds, 2),
                'seconds_examples': round(self.seconds_examples, 2), 'seconds_burst': round(self.seconds_burst, 2),
                'by_kind': dict(sorted(self.by_kind.items())), 'by_topic': dict(sorted(self.by_topic.items()))}


# ------------------------------------------------------------------------------------------ messages
def table_msg(table, rows, n):
    return table.encode(np.asarray(rows, dtype=float).reshape(-1, table.columns(n)), n)


def copy_msg(msg):
    out = Float64MultiArray()
    out.layout.dim = [MultiArrayDimension(label=d.label, size=d.size, stride=d.stride) for d in msg.layout.dim]
    out.data = list(msg.data)
    return out


def _field_columns(table, n):
    """field name -> column indices."""
    out, c = {}, 0
    for name, w in table.fields:
        width = {'n': n, 'nn': n * n}.get(w, w)
        out[name] = list(range(c, c + width))
        c += width
    return out


def mutate_table(data, table, n, rows, kind):
    """A Float64MultiArray of ``table`` built from the good ``rows`` and broken by ``kind``."""
    rows = np.array(rows, dtype=float).reshape(-1, table.columns(n))
    if kind == 'width':
        extra = data.draw(st.sampled_from([-1, 1]), label='width')
        rows = rows[:, :-1] if extra < 0 else np.hstack([rows, np.zeros((len(rows), 1))])
        return table.encode(rows)
    if kind == 'empty':
        return table.encode(np.zeros((0, table.columns(n))), n)
    r = data.draw(st.integers(0, len(rows) - 1), label='row')
    if kind == 'nonfinite':
        c = data.draw(st.integers(0, rows.shape[1] - 1), label='column')
        rows[r, c] = data.draw(st.sampled_from(NONFINITE), label='value')
    elif kind == 'absurd':
        cols = _field_columns(table, n)
        name = data.draw(st.sampled_from(sorted(cols)), label='field')
        rows[r, data.draw(st.sampled_from(cols[name]), label='column')] = data.draw(
            st.sampled_from(HUGE + ABSURD.get(name, ())), label='value')
    msg = table.encode(rows, n)
    dims = msg.layout.dim
    if kind == 'label':
        other = [t for t in wire.TABLES if t != table.name] + ['', 'isl_ros/sample/v1', table.name + '/v9']
        dims[0].label = data.draw(st.sampled_from(other) | st.text(max_size=12).filter(lambda s: s != table.name),
                                  label='label')
    elif kind == 'columns_label':
        dims[1].label = data.draw(st.sampled_from(['', 'rows', 'cols', table.name]), label='columns label')
    elif kind == 'no_layout':
        msg.layout.dim = []
    elif kind == 'extra_dim':
        msg.layout.dim = list(dims) + [MultiArrayDimension(label='extra', size=1, stride=1)]
    elif kind == 'lying_rows':
        dims[0].size = max(0, dims[0].size + data.draw(st.sampled_from([-1, 1, 7]), label='rows'))
        if dims[0].size == len(rows):
            dims[0].size += 1
    elif kind == 'truncated':
        k = data.draw(st.integers(1, len(msg.data)), label='cut')
        msg.data = list(msg.data)[:-k]
    return msg


def table_kinds(table):
    return ('good',) * 4 + tuple(k for k in TABLE_MUTATIONS if k != 'empty' or table.min_rows >= 1)


def stamp_of(data):
    """A header stamp: now-ish, far in the past, or far in the future."""
    from builtin_interfaces.msg import Time
    sec = data.draw(st.sampled_from([0, 1, 100, 2 ** 31 - 1]) | st.integers(0, 2 ** 31 - 1), label='stamp')
    return Time(sec=int(sec), nanosec=int(data.draw(st.integers(0, 999_999_999), label='ns')))


JS_MUTATIONS = ('no_positions', 'sizes', 'repeated_name', 'missing_name', 'velocity_sizes', 'effort_sizes',
                'nonfinite', 'implausible_position', 'implausible_velocity', 'implausible_effort')


def joint_state_case(data, names, kind, lower=-3.0, upper=3.0):
    """A sensor_msgs/JointState for ``names`` (shuffled, stamped anywhere in time), broken by ``kind``."""
    from sensor_msgs.msg import JointState
    n = len(names)
    order = data.draw(st.permutations(list(range(n))), label='order')
    q = np.array([data.draw(st.floats(lower, upper), label='q') for _ in range(n)])
    qd = np.array([data.draw(st.floats(-5, 5), label='qd') for _ in range(n)]) \
        if data.draw(st.booleans(), label='with velocity') else None
    eff = np.array([data.draw(st.floats(-20, 20), label='effort') for _ in range(n)]) \
        if data.draw(st.booleans(), label='with effort') else None
    msg_names = [names[i] for i in order]
    pos = q[order].tolist()
    vel = [] if qd is None else qd[order].tolist()
    effort = [] if eff is None else eff[order].tolist()
    j = data.draw(st.integers(0, n - 1), label='joint')
    if kind == 'no_positions':
        pos, vel, effort = [], [], []
    elif kind == 'sizes':
        pos = pos + [0.0] if data.draw(st.booleans(), label='longer') else pos[:-1]
    elif kind == 'repeated_name':
        msg_names[(j + 1) % n] = msg_names[j]
    elif kind == 'missing_name':
        msg_names[j] = 'not_a_joint'
    elif kind == 'velocity_sizes':
        vel = [0.0] * (n + 1)
    elif kind == 'effort_sizes':
        effort = [0.0] * (n - 1) if n > 1 else [0.0, 0.0]
    elif kind == 'nonfinite':
        target = data.draw(st.sampled_from(['position', 'velocity', 'effort']), label='field')
        arr = {'position': pos, 'velocity': vel, 'effort': effort}[target]
        if not arr:
            arr.extend([0.0] * n)
        arr[j] = data.draw(st.sampled_from(NONFINITE), label='value')
    elif kind == 'implausible_position':
        pos[j] = data.draw(st.sampled_from((1e6, -1e6, 1e300, 101.0)), label='value')
    elif kind == 'implausible_velocity':
        vel = vel or [0.0] * n
        vel[j] = data.draw(st.sampled_from((1e4, -1e300)), label='value')
    elif kind == 'implausible_effort':
        effort = effort or [0.0] * n
        effort[j] = data.draw(st.sampled_from((2e4, 1e300)), label='value')
    msg = JointState(name=msg_names, position=[float(v) for v in pos], velocity=[float(v) for v in vel],
                     effort=[float(v) for v in effort])
    msg.header.stamp = stamp_of(data)
    return msg, q, qd, eff


# ------------------------------------------------------------------------------------------ the torque witness
class TorqueWitness:
    """Records every message on every ``effort_controller/commands`` of the graph (any namespace, found by
    looking at the graph every 0.1 s), and the torques of the simulator's accelerator requests; checks each:
    finite, the arm's joint count, within its torque limits.  ``limits``: {namespace: per-joint limits}
    (default: the URDF effort limits from each namespace's latched ``robot_description``)."""

    SUFFIX = 'effort_controller/commands'

    def __init__(self, node, limits=None, sim_requests=True):
        from std_msgs.msg import String
        self.node = node
        self.limits = dict(limits or {})
        self.commands = []              # (topic, data)
        self.requests = []              # (topic, rows of tau)
        self._subs = {}
        self._sim = sim_requests
        self._descriptions = {}
        self._String = String
        node.create_timer(0.1, self.discover)
        self.discover()

    def _ns(self, topic, suffix):
        return topic[:-len(suffix)].rstrip('/') or '/'

    def discover(self):
        from rclpy.qos import QoSProfile, ReliabilityPolicy
        best_effort = QoSProfile(depth=1000, reliability=ReliabilityPolicy.BEST_EFFORT)
        for topic, types in self.node.get_topic_names_and_types():
            if topic in self._subs:
                continue
            if topic.endswith('/' + self.SUFFIX) and 'std_msgs/msg/Float64MultiArray' in types:
                # best effort matches every publisher (reliable ones too); depth 1000: a burst is kept
                self._subs[topic] = self.node.create_subscription(
                    Float64MultiArray, topic, lambda m, t=topic: self.commands.append((t, list(m.data))),
                    best_effort)
            elif self._sim and topic.endswith(('/arm/settle_request', '/arm/step_request', '/arm/hold_request')):
                self._subs[topic] = self.node.create_subscription(
                    Float64MultiArray, topic, lambda m, t=topic: self._on_request(t, m), best_effort)
            elif topic.endswith('/robot_description') and topic not in self._descriptions:
                from isl_ros import wire as w
                ns = self._ns(topic, 'robot_description')
                self._subs[topic] = self.node.create_subscription(
                    self._String, topic, lambda m, ns=ns: self._on_description(ns, m.data), w.LATCHED)
                self._descriptions[topic] = True

    def _on_description(self, ns, urdf_text):
        import os
        import tempfile
        from isl_ros.sim.robots import load_spec
        if ns in self.limits:
            return
        with tempfile.TemporaryDirectory() as d:
            path = os.path.join(d, 'robot.urdf')
            with open(path, 'w') as fh:
                fh.write(urdf_text)
            try:
                self.limits[ns] = load_spec(urdf=path).torque_limits
            except ValueError:
                pass

    def _on_request(self, topic, msg):
        """The torque rows of a settle/step/hold request (as sent: even one the arm rejects)."""
        table = {'settle_request': wire.SETTLE_REQ, 'step_request': wire.STEP_REQ,
                 'hold_request': wire.HOLD_REQ}[topic.rsplit('/', 1)[1]]
        dims = msg.layout.dim
        cols = dims[1].size if len(dims) == 2 else 0
        try:
            n = table.joints(cols)
        except wire.BadMessage:
            self.requests.append((topic, None))
            return
        data = np.asarray(msg.data, dtype=float)
        if data.size % max(cols, 1):
            self.requests.append((topic, None))
            return
        f = table.unpack(data.reshape(-1, cols), n)
        self.requests.append((topic, f['tau_ff'] if 'tau_ff' in f else f['tau']))

    def violations(self, expect_ns=None):
        """Every command (and accelerator torque row) that is not finite, of the wrong length, or beyond
        the limits of its arm; ``expect_ns`` restricts the check to what the project's nodes sent there."""
        bad = []
        for topic, data in self.commands:
            ns = self._ns(topic, self.SUFFIX)
            lim = self.limits.get(ns)
            v = np.asarray(data, dtype=float)
            if lim is None:
                bad.append((topic, data, 'no torque limits known for this arm'))
            elif v.shape != (len(lim),):
                bad.append((topic, data, f'{v.size} values for {len(lim)} joints'))
            elif not np.all(np.isfinite(v)):
                bad.append((topic, data, 'NaN or inf'))
            elif np.any(np.abs(v) > np.asarray(lim) + 1e-9):
                bad.append((topic, data, f'beyond the limits {list(lim)}'))
        for topic, rows in self.requests:
            ns = self._ns(topic, topic.rsplit('/', 2)[-2] + '/' + topic.rsplit('/', 1)[1])
            lim = self.limits.get(ns)
            if rows is None or lim is None:
                bad.append((topic, rows, 'unreadable request' if rows is None else 'no limits known'))
                continue
            if rows.shape[1:] != (len(lim),) or not np.all(np.isfinite(rows)) \
                    or np.any(np.abs(rows) > np.asarray(lim) + 1e-9):
                bad.append((topic, rows.tolist(), f'a torque row that is not {len(lim)} finite values '
                                                  f'within {list(lim)}'))
        return bad

    def summary(self):
        return {'commands': len(self.commands), 'requests': len(self.requests), 'violations': len(self.violations())}


# ------------------------------------------------------------------------------------------ rig
class Rig:
    """One node under test.  Subclasses define ``name``, ``topics`` (topic -> kinds), :meth:`send` (publish one
    case and check its outcome; it may return whether the case was bad, default: kind != 'good'), and may
    extend :meth:`finish`."""

    name = 'node'
    topics = {}
    handle_timeout = 3.0

    def __init__(self, graph, tmp_path):
        self.g, self.tmp = graph, tmp_path
        self.fig = Figures(self.name)
        self.crashes = []
        self.client = graph.node(f'fuzz_{self.name}')

    # spinning that records an exception out of a callback as a crash (and goes on)
    def spin_until(self, predicate, timeout=None):
        end = time.monotonic() + (self.handle_timeout if timeout is None else timeout)
        while time.monotonic() < end:
            if predicate():
                return True
            self.spin_once(0.005)
        return bool(predicate())

    def spin_for(self, seconds):
        end = time.monotonic() + seconds
        while time.monotonic() < end:
            self.spin_once(0.005)

    def spin_once(self, timeout):
        try:
            self.g.executor.spin_once(timeout_sec=timeout)
        except Exception:           # an exception out of a node's callback: in a process, a crash
            self.fig.crashes += 1
            self.crashes.append(traceback.format_exc())

    def wait_matched(self, publishers, timeout=10.0):
        assert self.spin_until(lambda: all(p.get_subscription_count() > 0 for p in publishers), timeout), \
            f'{self.name}: not all fuzz publishers matched'

    def pairs(self):
        """Every (topic, kind) pair of this rig ('good' as often as it is listed)."""
        return [(t, k) for t in sorted(self.topics) for k in self.topics[t]]

    def example(self, data, topic, kind):
        """One case of (topic, kind), the message's contents drawn by hypothesis."""
        bad = self.send(data, topic, kind)
        self.fig.count(topic, kind, kind != 'good' if bad is None else bad)

    def expect_reject(self, counter, key, before, what=''):
        assert self.spin_until(lambda: counter.counts.get(key, 0) >= before + 1), \
            f'{self.name}: {what or key} was not rejected (counted {counter.counts.get(key, 0)}, was {before})'
        assert counter.counts.get(key, 0) == before + 1, f'{self.name}: {key} counted more than once'

    def burst(self, rng, k):
        """``k`` messages back to back, drawn with the numpy ``rng`` (subclasses)."""

    def finish(self):
        """Checks after the run (subclasses extend); returns extra figures."""
        return {}


# no shrinking by default: a rig is stateful (shrinking replays against a node that moved on) and a
# failure already names its case; ISL_FUZZ_SHRINK=1 turns it on
PHASES = (Phase.explicit, Phase.reuse, Phase.generate) + ((Phase.shrink,) if os.environ.get('ISL_FUZZ_SHRINK') else ())


def run(rig, examples, burst=0, seed=0):
    """Fuzz ``rig``: about ``examples`` hypothesis examples spread over all its (topic, kind) pairs (each
    pair its own hypothesis search), then a burst of ``burst`` messages; -> its figures as a dict.

    Raises AssertionError on the first example whose outcome is wrong (hypothesis then shrinks it)
    and :class:`Crash` if a callback raised."""
    t0 = time.monotonic()
    pairs = rig.pairs()
    per_pair = {}
    for p in pairs:
        per_pair[p] = per_pair.get(p, 0) + 1
    unit = max(1, round(examples / len(pairs)))
    for (topic, kind), weight in per_pair.items():
        @settings(max_examples=unit * weight, deadline=None, database=None, derandomize=True,
                  suppress_health_check=list(HealthCheck), report_multiple_bugs=False, phases=PHASES)
        @given(data=st.data())
        def one(data):
            rig.example(data, topic, kind)
        one()
    rig.fig.seconds_examples = time.monotonic() - t0
    if burst:
        t1 = time.monotonic()
        rig.burst(np.random.default_rng(seed), burst)
        rig.fig.burst += burst
        rig.fig.seconds_burst = time.monotonic() - t1
    extra = rig.finish()
    rig.fig.seconds = time.monotonic() - t0
    if rig.crashes:
        raise Crash(f'{rig.name}: {len(rig.crashes)} exception(s) out of callbacks; first:\n{rig.crashes[0]}')
    out = rig.fig.as_dict()
    out.update(extra)
    return out


# ------------------------------------------------------------------------------------------ model files
MODEL_MUTATIONS = ('garbage', 'truncated', 'foreign', 'future_version', 'empty_bytes', 'not_json_header')


def bad_model_bytes(good, kind, data=None):
    """The bytes of a model file broken by ``kind`` (from the bytes ``good`` of a valid one)."""
    import io
    import json
    import zipfile
    cut = (data.draw(st.integers(1, len(good) - 1), label='cut') if data is not None else len(good) // 2)
    if kind == 'garbage':
        return bytes(data.draw(st.binary(min_size=1, max_size=64), label='bytes')) if data is not None \
            else b'not a model'
    if kind == 'truncated':
        return good[:cut]
    if kind == 'empty_bytes':
        return b''
    if kind == 'foreign':
        buf = io.BytesIO()
        np.savez(buf, weights=np.zeros(3))
        return buf.getvalue()
    with zipfile.ZipFile(io.BytesIO(good)) as z:
        entries = {n: z.read(n) for n in z.namelist()}
    if kind == 'future_version':
        header = json.loads(str(np.load(io.BytesIO(entries['header.npy']))))
        header['version'] = 2
        text = json.dumps(header)
    elif kind == 'not_json_header':
        text = '{"format": "isl_ros.learner", "version": 1, '
    else:
        raise ValueError(kind)
    buf = io.BytesIO()
    np.save(buf, np.array(text))
    entries['header.npy'] = buf.getvalue()
    out = io.BytesIO()
    with zipfile.ZipFile(out, 'w') as z:
        for n, b in entries.items():
            z.writestr(n, b)
    return out.getvalue()
