"""The wire contract of isl_ros, defined once: topic names, row tables, status codes, QoS, ids.

Every other module imports its names from here; ``msgs_doc/`` documents them for
people.  Nothing here knows about a node.

* **Topic names** are relative, so that a namespace (``__ns:=/arm1``) or a remap
  moves them.  In the root namespace they resolve to ``/joint_states``,
  ``/effort_controller/commands``, ``/clock``, ``/isl/samples``, ...
* **Row tables.** Internal topics carry tables of float64 rows in a
  ``std_msgs/Float64MultiArray``: ``layout.dim[0]`` is labelled with the schema name
  (for example ``isl_ros/sample/v1``) and its ``size`` is the number of rows;
  ``layout.dim[1]`` is labelled ``columns`` and its ``size`` is the row width;
  ``data`` holds the rows one after the other.  A :class:`Table` names the fields of
  a row, so that packing and unpacking happen here and nowhere else.
* **Status codes** of the arm's replies (and of settle detection on the standard
  topics): :data:`SETTLED`, :data:`JOINT_LIMIT`, :data:`TIMEOUT`, :data:`MOVING`.
* **QoS profiles** and **request-id ranges** of the requesters that share a reply topic.

The algorithm modules take row layouts from here too (``symmetry.relations`` packs
relation rows with :data:`RELATIONS`) and must import no ROS, so rclpy and std_msgs
are imported only where a QoS profile or a message is built.
"""
import array
import zlib
from dataclasses import dataclass

import numpy as np


class BadMessage(ValueError):
    """A message that does not follow its documented contract."""


# ---------------------------------------------------------------------------- topics
# ros2_control's standard interface (joint_state_broadcaster + JointGroupEffortController)
JOINT_STATES = 'joint_states'
EFFORT_COMMANDS = 'effort_controller/commands'
CLOCK = 'clock'
DIAGNOSTICS = 'diagnostics'
ROBOT_DESCRIPTION = 'robot_description'
# the simulator's accelerator topics (msgs_doc/arm.md): no real arm has them
ARM_SETTLE_REQUEST = 'arm/settle_request'
ARM_HOLD_REQUEST = 'arm/hold_request'
ARM_STEP_REQUEST = 'arm/step_request'
ARM_SETTLED = 'arm/settled'
ARM_RESET = 'arm/reset'
SIM_TOPICS = (ARM_SETTLE_REQUEST, ARM_HOLD_REQUEST, ARM_STEP_REQUEST, ARM_SETTLED, ARM_RESET)
# learning (msgs_doc/learning.md, msgs_doc/symmetry.md)
SAMPLES = 'isl/samples'
PREDICT_REQUEST = 'isl/predict_request'
PREDICT_REPLY = 'isl/predict_reply'
SST = 'isl/sst'
PRIMARY_RELATIONS = 'isl/primary_relations'
DISCOVERY_TRAJECTORY = 'isl/discovery_trajectory'
GOALS = 'isl/goals'
LEARNED_TORQUE = 'learned_torque'
LEARNED_MODEL = 'isl/model'
"""learner -> consumers (compensator, babbler replicas): ``std_msgs/UInt8MultiArray`` whose ``data``
is the bytes of a model file (the same npz the learner checkpoints), LATCHED; sent on every
checkpoint and at most ``model_period`` apart while learning."""

# ---------------------------------------------------------------------------- QoS
# name -> (depth, transient_local); every profile is RELIABLE and KEEP_LAST
QOS = {
    'RELIABLE': (1000, False),      # requests, replies and samples: nothing may be dropped, bursts are queued
    'LATCHED': (1, True),           # the last value for late joiners (SST, primary relations, robot description)
    'STATE': (10, False),           # streams of the current state: joint states, clock, commands, diagnostics
    'ARM_REQUESTS': (100, False),   # the arm's accelerator requests and replies
}


def __getattr__(name):
    """``wire.RELIABLE``, ``wire.LATCHED``, ``wire.STATE``, ``wire.ARM_REQUESTS``: rclpy QoS profiles
    (built on first use, see the module docstring)."""
    if name not in QOS:
        raise AttributeError(f"module 'isl_ros.wire' has no attribute '{name}'")
    from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy
    depth, latched = QOS[name]
    profile = QoSProfile(depth=depth, reliability=ReliabilityPolicy.RELIABLE, history=HistoryPolicy.KEEP_LAST,
                         durability=DurabilityPolicy.TRANSIENT_LOCAL if latched else DurabilityPolicy.VOLATILE)
    globals()[name] = profile
    return profile

# ---------------------------------------------------------------------------- status codes
SETTLED, JOINT_LIMIT, TIMEOUT, MOVING = 0, 1, 2, 3
STATUS_NAMES = {SETTLED: 'settled', JOINT_LIMIT: 'joint_limit', TIMEOUT: 'timeout', MOVING: 'moving'}
STATUS_CODES = {v: k for k, v in STATUS_NAMES.items()}


def status_name(code):
    """The name of a status code of ``arm/settled`` (raises :class:`BadMessage` for an unknown one)."""
    try:
        return STATUS_NAMES[int(code)]
    except (KeyError, ValueError):
        raise BadMessage(f'unknown status code {code!r}') from None


# how a primary relation was obtained: the 'source' column of RELATIONS
RELATION_SOURCES = {'analytic': 0, 'regression': 1, 'snapped': 2, 'composed': 3, 'identity': 4}
RELATION_SOURCE_NAMES = {v: k for k, v in RELATION_SOURCES.items()}

# ---------------------------------------------------------------------------- request ids
# Every requester sees every reply on a shared reply topic and keeps only its own ids.
BABBLER_IDS = 1                   # babbler: 1, 2, 3, ...
EVAL_IDS = 1_000_000_000          # learn's monitor (learning-curve requests to the learner)
DISCOVERY_IDS = 2_000_000_000     # symmetry_discovery
BATCH_IDS = 3_000_000_000         # the batch tool's lattice holds
CLIENT_IDS = 4_000_000_000        # any other client (tests, tools)


def source_id(fully_qualified_name):
    """The sample-source id of a node: a stable 31-bit number from its fully qualified name.

    Exact in a float64 column; the same node name gives the same id after a restart.
    """
    return zlib.crc32(fully_qualified_name.encode()) & 0x7FFFFFFF


# ---------------------------------------------------------------------------- plausibility
# A finite but absurd value (a torque of 1e300 Nm, a position of 1e6 rad) would poison a model
# as surely as a NaN, so every decoded value must also be plausible: these bounds are part of the
# contract (msgs_doc/learning.md, "Plausibility bounds") and enforced where a message is decoded
# (Table.decode, joint_state).  They are sanity bounds of a measurement, not control limits.
MAX_POSITION = 100.0        # rad: |q| (16 turns; also joint limits and relation offsets)
MAX_VELOCITY = 1000.0       # rad/s: |q̇| of a joint state
MAX_TORQUE = 1.0e4          # Nm: |τ| of a sample, request, reply, command or joint state effort
MAX_TIME = 1.0e9            # s: sim time stamps in tables (about 32 years)
MAX_DURATION = 1.0e3        # s: a step-request row
MAX_COUNT = 2 ** 53         # ids and sequence numbers: integers exact in float64
MAX_ROWS = 100_000          # rows of one table message


@dataclass(frozen=True)
class Bound:
    """The plausible values of one table field: ``lo <= v <= hi``, an integer if ``integer``, one of
    ``values`` if given."""

    lo: float
    hi: float
    integer: bool = False
    values: tuple = ()

    def violation(self, v):
        """None, or why the array ``v`` breaks the bound (the first offending value named)."""
        v = np.asarray(v, dtype=float)
        if self.values:
            bad = ~np.isin(v, self.values)
            want = f'one of {list(self.values)}'
        else:
            bad = (v < self.lo) | (v > self.hi)
            want = f'in [{self.lo:g}, {self.hi:g}]'
            if self.integer:
                bad |= v != np.round(v)
                want = f'an integer {want}'
        if not bad.any():
            return None
        return f'{v[bad].ravel()[0]!r} is not {want}'


def _b(hi, lo=None, integer=False):
    return Bound(-hi if lo is None else lo, hi, integer)


FIELD_BOUNDS = {
    'q': _b(MAX_POSITION), 'qd': _b(MAX_VELOCITY), 'tau': _b(MAX_TORQUE), 'tau_ff': _b(MAX_TORQUE),
    'id': _b(MAX_COUNT, 1, True), 'source': _b(2 ** 31 - 1, 0, True), 'seq': _b(MAX_COUNT, 1, True),
    'after_seq': _b(MAX_COUNT, -1, True), 'w': _b(1.0, 0.0),
    'teleport': Bound(0, 1, values=(0.0, 1.0)), 'duration': _b(MAX_DURATION, 0.0),
    'status': Bound(0, 3, values=tuple(float(c) for c in sorted(STATUS_NAMES))),
    'clamped': Bound(0, 1, values=(0.0, 1.0)), 'sim_time': _b(MAX_TIME, 0.0),
    'target': _b(MAX_COUNT, 0, True), 'profile': _b(MAX_COUNT, 0, True),
    'upsilon': Bound(-1, 1, values=(-1.0, 1.0)), 'A': _b(MAX_POSITION), 'd': _b(MAX_POSITION),
    'lower': _b(MAX_POSITION), 'upper': _b(MAX_POSITION), 'exact': Bound(0, 1, values=(0.0, 1.0)),
    'rms': _b(MAX_TORQUE, 0.0), 'support': _b(MAX_COUNT, 0, True),
}
"""Default bound of each field name; a :class:`Table` overrides one with its own ``bounds``."""


# ---------------------------------------------------------------------------- row tables
_WIDTHS = {}                       # (fields, n) -> the column widths of a row
_LIMITS = {}                       # (name, fields, bounds, n) -> Table._limits


@dataclass(frozen=True)
class Table:
    """A row-table schema: its name and the fields of a row, in order.

    ``fields`` is a tuple of ``(name, width)``; a width is an int, ``'n'`` (one
    value per joint) or ``'nn'`` (an n x n matrix, row-major).  ``bounds``: ``(field, Bound)``
    pairs that override :data:`FIELD_BOUNDS` for this table; ``min_rows``: the fewest rows a
    message may have (0 where an empty table means something, e.g. an empty relation set).
    """

    name: str
    fields: tuple
    bounds: tuple = ()
    min_rows: int = 1

    def bound(self, field):
        """The :class:`Bound` of ``field`` in this table (None: only finiteness is checked)."""
        return dict(self.bounds).get(field, FIELD_BOUNDS.get(field))

    def check(self, rows, n):
        """Raise :class:`BadMessage` unless every field of ``rows`` is within its bound."""
        if len(rows) < self.min_rows:
            raise BadMessage(f"'{self.name}' needs at least {self.min_rows} row(s), got {len(rows)}")
        if len(rows) > MAX_ROWS:
            raise BadMessage(f"'{self.name}' has {len(rows)} rows (at most {MAX_ROWS})")
        if not len(rows):
            return
        lo, hi, integer, sets = self._limits(n)
        rows = np.asarray(rows, dtype=float)
        bad = (rows < lo) | (rows > hi)
        if integer is not None:
            cols = rows[:, integer]
            bad[:, integer] |= cols != np.round(cols)
        if not bad.any() and all((rows[:, c, None] == allowed).any(axis=1).all() for c, allowed in sets):
            return                       # the common case, in one pass; else say which field and value
        for field, values in self.unpack(rows, n).items():
            b = self.bound(field)
            why = None if b is None else b.violation(values)
            if why is not None:
                raise BadMessage(f"'{self.name}' field '{field}': {why} (plausibility bound, msgs_doc/learning.md)")

    def _limits(self, n):
        """Per column for n joints: lo, hi, the integer columns (or None) and (column, allowed values)
        pairs: every field's :class:`Bound` at once (:meth:`check`'s fast pass; cached)."""
        key = (self.name, self.fields, self.bounds, n)
        out = _LIMITS.get(key)
        if out is None:
            lo, hi, integer, sets, c = [], [], [], [], 0
            for (field, _), w in zip(self.fields, self._widths(n)):
                b = self.bound(field)
                for col in range(c, c + w):
                    if b is not None and b.values:
                        sets.append((col, np.asarray(b.values, dtype=float)))
                    lo.append(-np.inf if b is None or b.values else b.lo)
                    hi.append(np.inf if b is None or b.values else b.hi)
                    if b is not None and b.integer and not b.values:
                        integer.append(col)
                c += w
            out = _LIMITS[key] = (np.asarray(lo, dtype=float), np.asarray(hi, dtype=float),
                                  np.asarray(integer, dtype=int) if integer else None, tuple(sets))
        return out

    def _widths(self, n):
        key = (self.fields, n)
        widths = _WIDTHS.get(key)
        if widths is None:
            widths = _WIDTHS[key] = tuple({'n': n, 'nn': n * n}.get(w, w) for _, w in self.fields)
        return widths

    def columns(self, n):
        """Row width for n joints."""
        return int(sum(self._widths(n)))

    def joints(self, columns):
        """The n for a row width (raises :class:`BadMessage` if there is none)."""
        for n in range(1, 65):
            if self.columns(n) == columns:
                return n
        raise BadMessage(f"'{self.name}': {columns} columns fit no number of joints "
                         f"(row: {', '.join(f'{k}({w})' for k, w in self.fields)})")

    def pack(self, n, **values):
        """Rows from per-field values: per-row arrays, or one value broadcast over the rows."""
        blocks, rows, c = [], 1, 0
        for (k, _), w in zip(self.fields, self._widths(n)):
            if k not in values:
                raise KeyError(f"'{self.name}': field '{k}' missing")
            v = np.asarray(values[k], dtype=float)
            if v.size != 1:
                v = v.reshape(-1, w)
                rows = max(rows, len(v))
            blocks.append((c, w, v))
            c += w
        out = np.empty((rows, c))
        for c, w, v in blocks:           # a single value fills its columns; ValueError if row counts differ
            out[:, c:c + w] = v.reshape(()) if v.size == 1 else v
        return out

    def unpack(self, rows, n):
        """Field name -> array: a column (rows,) for width 1, (rows, w) otherwise, (rows, n, n) for 'nn'."""
        rows = np.atleast_2d(rows)
        out, c = {}, 0
        for (k, w0), w in zip(self.fields, self._widths(n)):
            block = rows[:, c:c + w]
            out[k] = block[:, 0] if w0 == 1 else (block.reshape(-1, n, n) if w0 == 'nn' else block)
            c += w
        return out

    def encode(self, rows, n=None):
        """Pack a 2-D float array (rows x columns) into a Float64MultiArray.

        With ``n`` given, the width is checked (an empty table gets the right width).
        """
        from std_msgs.msg import Float64MultiArray, MultiArrayDimension
        rows = np.asarray(rows, dtype=float)
        if n is not None:
            rows = rows.reshape(-1, self.columns(n))
        else:
            rows = np.atleast_2d(rows)
        msg = Float64MultiArray()
        msg.layout.dim = [
            MultiArrayDimension(label=self.name, size=rows.shape[0], stride=rows.size),
            MultiArrayDimension(label='columns', size=rows.shape[1], stride=rows.shape[1]),
        ]
        msg.data = array.array('d', np.ascontiguousarray(rows, dtype=float).tobytes())
        return msg

    def decode(self, msg, n=None):
        """Unpack a Float64MultiArray written by :meth:`encode` -> (rows, n).

        Raises :class:`BadMessage` if the schema label, the sizes or the number of
        columns do not match (for ``n`` joints, when given), if any value is NaN
        or infinite, or if a field is beyond its plausibility bound (:meth:`check`).
        """
        dims = msg.layout.dim
        if not dims or dims[0].label != self.name:
            got = dims[0].label if dims else '<no layout>'
            raise BadMessage(f"expected schema '{self.name}', got '{got}'")
        if len(dims) != 2:
            raise BadMessage(f"'{self.name}': the layout must have 2 dimensions (rows, columns), got {len(dims)}")
        if dims[1].label != 'columns':
            raise BadMessage(f"'{self.name}': layout.dim[1] must be labelled 'columns', got '{dims[1].label}'")
        n_rows, n_cols = int(dims[0].size), int(dims[1].size)
        if n is not None and n_cols != self.columns(n):
            raise BadMessage(f"'{self.name}' needs {self.columns(n)} columns for {n} joints, got {n_cols}")
        data = np.asarray(msg.data, dtype=float)
        if data.size != n_rows * n_cols:
            raise BadMessage(f"'{self.name}' layout says {n_rows}x{n_cols} but data has {data.size} values")
        if not np.all(np.isfinite(data)):
            raise BadMessage(f"'{self.name}' contains NaN or infinite values")
        found = self.joints(n_cols) if n is None else n
        rows = data.reshape(n_rows, n_cols)
        self.check(rows, found)
        return rows, found


SAMPLE = Table('isl_ros/sample/v2', (('source', 1), ('seq', 1), ('w', 1), ('tau', 'n'), ('q', 'n')))
"""sample sources (babblers, compensators, replay) -> learner, one row per static pair (Alg. 1 l. 20).

``source`` is the publisher's :func:`source_id`, ``seq`` counts 1, 2, 3, ... per source
and run (a source whose seq starts again at 1 has restarted); w = w_dir (Eq. 3)."""
PREDICT_REQ = Table('isl_ros/predict_request/v2', (('id', 1), ('source', 1), ('after_seq', 1), ('q', 'n')))
"""anyone -> learner: answer Ĝ(q) once sample ``after_seq`` of ``source`` was learned (after_seq -1 = now)."""
PREDICT_REP = Table('isl_ros/predict_reply/v1', (('id', 1), ('tau', 'n')))
"""learner -> requester."""
SST_TABLE = Table('isl_ros/sst/v1', (('tau', 'n'),))
"""The torques whose convex hull is the SST estimate (Sec. IV-A)."""
GOALS_TABLE = Table('isl_ros/goals/v1', (('q', 'n'),))
"""babbler -> anyone (LATCHED): the goal configurations Q* it babbles towards (Alg. 1), given or its own."""
SETTLE_REQ = Table('isl_ros/settle_request/v1', (('id', 1), ('tau', 'n')))
"""client -> simulated arm: apply tau, reply once the arm is still."""
HOLD_REQ = Table('isl_ros/hold_request/v1', (('id', 1), ('teleport', 1), ('q', 'n'), ('tau_ff', 'n')))
"""client -> simulated arm: PD hold of q (+ feed-forward) until still; teleport = 1 puts it at q first."""
STEP_REQ = Table('isl_ros/step_request/v1', (('id', 1), ('duration', 1), ('tau', 'n')))
"""client -> simulated arm: apply each tau for duration sim seconds, in order (a torque profile)."""
SETTLED_REP = Table('isl_ros/settled/v1', (('id', 1), ('status', 1), ('clamped', 1), ('sim_time', 1),
                                           ('q', 'n'), ('qd', 'n'), ('tau', 'n')))
"""simulated arm -> client: one row per request row; status is a status code."""
TRAJECTORY = Table('isl_ros/discovery_trajectory/v1', (('target', 1), ('profile', 1), ('sim_time', 1),
                                                       ('q', 'n'), ('tau', 'n')), min_rows=0)
"""symmetry_discovery -> anyone: the joint trajectory of one Alg. 3 profile (Fig. 10 data)."""
RELATIONS = Table('isl_ros/primary_relations/v1', (('upsilon', 'n'), ('A', 'nn'), ('d', 'n'), ('lower', 'n'),
                                                   ('upper', 'n'), ('exact', 1), ('rms', 1), ('support', 1),
                                                   ('source', 1)),
                  bounds=(('source', Bound(0, 4, values=tuple(float(v) for v in sorted(RELATION_SOURCE_NAMES)))),),
                  min_rows=0)
"""Primary relations (Sec. IV-B): q' = A q + d with G(q') = Upsilon G(q); the joint limits in every row."""

TABLES = {t.name: t for t in (SAMPLE, PREDICT_REQ, PREDICT_REP, SST_TABLE, GOALS_TABLE, SETTLE_REQ, HOLD_REQ, STEP_REQ,
                              SETTLED_REP, TRAJECTORY, RELATIONS)}


# ---------------------------------------------------------------------------- joint states
@dataclass(frozen=True)
class JointStateArrays:
    """A checked ``sensor_msgs/JointState``: names (maybe empty), q, q̇ and effort (None when absent)."""

    names: tuple
    q: np.ndarray
    qd: object
    effort: object

    @property
    def n(self):
        return len(self.q)


def joint_state(msg, n=None, names=None):
    """Check a ``sensor_msgs/JointState`` against its contract (``msgs_doc/learning.md``,
    "Plausibility bounds") -> :class:`JointStateArrays`, in the order of ``names`` when given.

    Raises :class:`BadMessage` for: no positions; names neither empty nor one per position, or
    repeated; velocity or effort neither empty nor one per position; NaN/inf; |q| >
    :data:`MAX_POSITION`, |q̇| > :data:`MAX_VELOCITY`, |effort| > :data:`MAX_TORQUE`; a joint count
    other than ``n``; with ``names``: a joint of ``names`` missing (the message's names may be in any
    order, extra joints are ignored; a message without names must then have them in this order).
    """
    q = np.asarray(msg.position, dtype=float)
    k = q.size
    if k == 0:
        raise BadMessage('joint state without positions')
    got = tuple(str(v) for v in msg.name)
    if got and len(got) != k:
        raise BadMessage(f'joint state: {k} positions for {len(got)} names')
    if len(set(got)) != len(got):
        raise BadMessage(f'joint state names a joint twice: {list(got)}')
    arrays = {}
    for field, values, limit in (('velocity', msg.velocity, MAX_VELOCITY), ('effort', msg.effort, MAX_TORQUE)):
        v = np.asarray(values, dtype=float)
        if v.size not in (0, k):
            raise BadMessage(f'joint state: {v.size} {field} values for {k} positions')
        arrays[field] = v if v.size else None
    for field, v, limit in (('position', q, MAX_POSITION), ('velocity', arrays['velocity'], MAX_VELOCITY),
                            ('effort', arrays['effort'], MAX_TORQUE)):
        if v is None:
            continue
        if not np.all(np.isfinite(v)):
            raise BadMessage(f'joint state {field} holds NaN or infinite values')
        if np.any(np.abs(v) > limit):
            raise BadMessage(f'joint state {field} beyond the plausibility bound {limit:g} '
                             f'({float(np.abs(v).max()):g})')
    qd, effort = arrays['velocity'], arrays['effort']
    if names:
        names = tuple(names)
        if got:
            missing = [nm for nm in names if nm not in got]
            if missing:
                raise BadMessage(f'joint state lacks joints {missing} (has {list(got)})')
            idx = [got.index(nm) for nm in names]
            q, qd, effort = q[idx], None if qd is None else qd[idx], None if effort is None else effort[idx]
        elif k != len(names):
            raise BadMessage(f'joint state without names has {k} positions, expected {len(names)}')
        got = names
    if n is not None and len(q) != n:
        raise BadMessage(f'joint state has {len(q)} joints, expected {n}')
    return JointStateArrays(got, q, qd, effort)


def check_values(values, n, limit, what):
    """``values`` as n finite floats within ±limit (a plain command array), or :class:`BadMessage`."""
    v = np.asarray(values, dtype=float)
    if v.shape != (n,):
        raise BadMessage(f'{what}: expected {n} values, got {v.size}')
    if not np.all(np.isfinite(v)):
        raise BadMessage(f'{what}: NaN or infinite value')
    if np.any(np.abs(v) > limit):
        raise BadMessage(f'{what}: beyond the plausibility bound {limit:g} ({float(np.abs(v).max()):g})')
    return v
