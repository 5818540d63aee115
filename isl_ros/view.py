"""A live view of learning for the Foxglove app: a Foxglove WebSocket server on localhost (``foxglove-sdk``).

Open the Foxglove app, *Open connection* -> *Foxglove WebSocket* ->
``ws://localhost:8765`` (the port given), and add panels for the channels:

=============================  ============================  ==========================================
channel                        schema (encoding)              panel
=============================  ============================  ==========================================
``/isl/view/joint_states``     ``isl_ros.view.JointStates``   Plot ``.position[0]``, ``.effort[1]``, ...
                               (JSON schema)
``/isl/view/torque``           ``isl_ros.view.Torque``        Plot ``.applied[0]`` next to ``.g_hat[0]``
                               (JSON schema)                  (and ``.error[i]``): Ĝ(q) vs the torque applied
``/isl/view/learning_curve``   ``isl_ros.view.LearningCurve`` Plot ``.train_error_mm`` over ``.samples``
                               (JSON schema)
``/isl/view/sst``              ``foxglove.SceneUpdate``       3D: the SST's torque samples (grey), its
                               (protobuf, well-known)         boundary (the convex hull of the Delaunay
                                                              triangulation, blue), the targets (orange),
                                                              the last sample τ+ (green); axes in Nm
                                                              times ``torque_scale`` m/Nm, frame ``sst``
=============================  ============================  ==========================================

:class:`LiveView` is the one class: with a node it subscribes the topics itself
(``joint_states``, ``learned_torque``, ``isl/samples``, ``isl/sst``); its
methods log directly for callers that have the values at hand (the learning
curve and the targets come from ``learn``'s monitor, which may use ground
truth; the view never does).  :func:`start_view` is what ``learn --view``
calls.  Streams are rate-limited (``max_rate`` per channel, wall clock).
"""
import time
from collections import OrderedDict

import numpy as np

from isl_ros import wire

DEFAULT_PORT = 8765
CHANNELS = {
    'joint_states': '/isl/view/joint_states',
    'torque': '/isl/view/torque',
    'learning_curve': '/isl/view/learning_curve',
    'sst': '/isl/view/sst',
}


def _array(title):
    return {'type': 'array', 'items': {'type': 'number'}, 'description': title}


SCHEMAS = {
    'joint_states': {'title': 'isl_ros.view.JointStates', 'type': 'object', 'properties': {
        'stamp': {'type': 'number', 'description': 'header stamp [s] (sim time)'},
        'name': {'type': 'array', 'items': {'type': 'string'}},
        'position': _array('q [rad]'), 'velocity': _array('qd [rad/s]'), 'effort': _array('applied torque [Nm]')}},
    'torque': {'title': 'isl_ros.view.Torque', 'type': 'object', 'properties': {
        'stamp': {'type': 'number', 'description': 'header stamp [s] (sim time)'},
        'name': {'type': 'array', 'items': {'type': 'string'}},
        'applied': _array('torque applied [Nm]'), 'g_hat': _array('the estimate G_hat(q) [Nm]'),
        'error': _array('applied - G_hat(q) [Nm]')}},
    'learning_curve': {'title': 'isl_ros.view.LearningCurve', 'type': 'object', 'properties': {
        'samples': {'type': 'number'}, 'train_error_mm': {'type': 'number'}, 'test_error_mm': {'type': 'number'},
        'torque_rmse_nm': {'type': 'number'}, 'wall_s': {'type': 'number'}}},
}


def _colour(r, g, b, a=1.0):
    from foxglove.messages import Color
    return Color(r=r, g=g, b=b, a=a)


def _xyz(tau, scale):
    """The first three torque components times ``scale`` (zeros for fewer joints)."""
    t = list(np.asarray(tau, dtype=float)[:3] * scale) + [0.0] * 3
    return float(t[0]), float(t[1]), float(t[2])


def _point(tau, scale):
    from foxglove.messages import Point3
    x, y, z = _xyz(tau, scale)
    return Point3(x=x, y=y, z=z)


def hull_segments(points):
    """Pairs of hull vertices (row indices) that draw the SST boundary, in up to 3 torque dimensions.

    1 joint: the interval's two ends; 2: the hull polygon's edges; 3+: the edges of the hull's facets
    (of the first three torque components).
    """
    from scipy.spatial import ConvexHull, QhullError
    P = np.asarray(points, dtype=float)
    m = min(P.shape[1], 3)
    if m == 1:
        return [(int(np.argmin(P[:, 0])), int(np.argmax(P[:, 0])))]
    try:
        hull = ConvexHull(P[:, :m])
    except QhullError:
        return []
    edges = set()
    for simplex in hull.simplices:
        s = [int(i) for i in simplex]
        for a in range(len(s)):
            for b in range(a + 1, len(s)):
                edges.add((min(s[a], s[b]), max(s[a], s[b])))
    return sorted(edges)


class LiveView:
    """Foxglove WebSocket server streaming the live learning state; see the module docstring.

    ``port`` 0 picks a free port (see :attr:`port`).  ``node``: an rclpy node to subscribe on
    (None or ``subscribe=False``: log only through the methods).
    """

    def __init__(self, node=None, *, host='127.0.0.1', port=DEFAULT_PORT, name='isl_ros', subscribe=True,
                 max_rate=30.0, torque_scale=0.05):
        import foxglove
        from foxglove.channels import SceneUpdateChannel
        self.context = foxglove.Context()
        try:
            self.server = foxglove.start_server(name=name, host=host, port=port, context=self.context)
        except RuntimeError as exc:
            raise ValueError(f'cannot start the Foxglove WebSocket server on {host}:{port} ({exc}); '
                             'is another view running there? choose another port') from None
        self.channels = {k: foxglove.Channel(CHANNELS[k], schema=SCHEMAS[k], context=self.context)
                         for k in SCHEMAS}
        self.channels['sst'] = SceneUpdateChannel(CHANNELS['sst'], context=self.context)
        self.min_period = 1.0 / max_rate if max_rate > 0 else 0.0
        self.scale = float(torque_scale)
        self.logged = {k: 0 for k in CHANNELS}
        self._last = {}
        self._applied = OrderedDict()          # stamp -> applied torque, to pair with G_hat(q)
        self._scene = {'sst': None, 'targets': None, 'sample': None}
        self._subs = []
        if node is not None and subscribe:
            self._subscribe(node)

    @property
    def port(self):
        return self.server.port

    @property
    def url(self):
        return f'ws://localhost:{self.port}'

    # ------------------------------------------------------------ ROS side
    def _subscribe(self, node):
        from rclpy.qos import qos_profile_sensor_data
        from sensor_msgs.msg import JointState
        from std_msgs.msg import Float64MultiArray
        # best effort for the state streams: matches reliable and best-effort publishers (real drivers)
        self._subs = [
            node.create_subscription(JointState, wire.JOINT_STATES, self._on_joint_states, qos_profile_sensor_data),
            node.create_subscription(JointState, wire.LEARNED_TORQUE, self._on_learned, qos_profile_sensor_data),
            node.create_subscription(Float64MultiArray, wire.SST, self._on_sst, wire.LATCHED),
            node.create_subscription(Float64MultiArray, wire.SAMPLES, self._on_samples, wire.RELIABLE),
        ]

    @staticmethod
    def _stamp(msg):
        return msg.header.stamp.sec + 1e-9 * msg.header.stamp.nanosec

    def _on_joint_states(self, msg):
        t = self._stamp(msg)
        if len(msg.effort) == len(msg.position):
            self._applied[t] = list(msg.effort)
            while len(self._applied) > 200:
                self._applied.popitem(last=False)
        self.joint_state(t, list(msg.name), msg.position, msg.velocity, msg.effort)

    def _on_learned(self, msg):
        t = self._stamp(msg)
        applied = self._applied.get(t)
        if applied is None and self._applied:
            applied = next(reversed(self._applied.values()))      # the latest applied torque
        if applied is not None and len(applied) == len(msg.effort):
            self.torque(t, list(msg.name), applied, msg.effort)

    def _on_sst(self, msg):
        try:
            rows, _ = wire.SST_TABLE.decode(msg)
        except wire.BadMessage:
            return
        self.sst(rows)

    def _on_samples(self, msg):
        label = msg.layout.dim[0].label if msg.layout.dim else ''
        if label.startswith('isl_ros/sample/') and len(msg.layout.dim) == 2:
            cols, data = int(msg.layout.dim[1].size), np.asarray(msg.data, dtype=float)
            first = 3 if label == wire.SAMPLE.name else 2       # v2 has a source column, v1 does not
            n = (cols - first) // 2
            if n >= 1 and data.size >= cols and np.all(np.isfinite(data[-cols:])):
                self.sample(data[-cols:][first:first + n])

    # ------------------------------------------------------------ logging
    def _due(self, key):
        now = time.monotonic()
        if now - self._last.get(key, -1e9) < self.min_period:
            return False
        self._last[key] = now
        return True

    def _log(self, key, payload, force=False):
        if force or self._due(key):
            self.channels[key].log(payload)
            self.logged[key] += 1

    def joint_state(self, stamp, names, position, velocity=(), effort=()):
        self._log('joint_states', {'stamp': float(stamp), 'name': list(names), 'position': list(map(float, position)),
                                   'velocity': list(map(float, velocity)), 'effort': list(map(float, effort))})

    def torque(self, stamp, names, applied, g_hat):
        """Ĝ(q) next to the torque applied at the same state."""
        a, g = np.asarray(applied, dtype=float), np.asarray(g_hat, dtype=float)
        self._log('torque', {'stamp': float(stamp), 'name': list(names), 'applied': a.tolist(),
                             'g_hat': g.tolist(), 'error': (a - g).tolist()})

    def curve_point(self, samples, train_error_m, test_error_m, torque_rmse_nm, wall_s=None):
        """One point of the learning curve (never rate-limited)."""
        self._log('learning_curve', {'samples': int(samples), 'train_error_mm': float(train_error_m) * 1e3,
                                     'test_error_mm': float(test_error_m) * 1e3,
                                     'torque_rmse_nm': float(torque_rmse_nm),
                                     'wall_s': None if wall_s is None else float(wall_s)}, force=True)

    def sst(self, points):
        """The SST estimate: its torque samples and the boundary of their convex hull."""
        self._scene['sst'] = np.atleast_2d(np.asarray(points, dtype=float))
        self._publish_scene(force=True)

    def targets(self, torques):
        """Torques of the targets (e.g. Ĝ(q*) of the task's goals), drawn in the SST scene."""
        self._scene['targets'] = np.atleast_2d(np.asarray(torques, dtype=float))
        self._publish_scene(force=True)

    def sample(self, tau):
        """The last applied torque τ+ of a sample."""
        self._scene['sample'] = np.atleast_2d(np.asarray(tau, dtype=float))
        self._publish_scene()

    def _publish_scene(self, force=False):
        if force or self._due('sst'):
            self.channels['sst'].log(self.scene())
            self.logged['sst'] += 1

    def scene(self):
        """The SST scene as a ``foxglove.SceneUpdate``."""
        from foxglove.messages import LinePrimitive, LinePrimitiveLineType, SceneEntity, SceneUpdate
        entities = [self._spheres('targets', self._scene['targets'], _colour(1.0, 0.55, 0.0), 0.02),
                    self._spheres('sample', self._scene['sample'], _colour(0.1, 0.8, 0.2), 0.03)]
        P = self._scene['sst']
        if P is not None:
            entities.append(self._spheres('sst_points', P, _colour(0.6, 0.6, 0.6, 0.8), 0.01))
            pts = [_point(P[i], self.scale) for e in hull_segments(P) for i in e]
            entities.append(SceneEntity(id='sst_boundary', frame_id='sst', lines=[LinePrimitive(
                type=LinePrimitiveLineType.LineList, points=pts, thickness=2.0, scale_invariant=True,
                color=_colour(0.2, 0.4, 1.0))]))
        return SceneUpdate(entities=[e for e in entities if e is not None])

    def _spheres(self, ident, rows, colour, size):
        from foxglove.messages import Pose, SceneEntity, SpherePrimitive, Vector3
        if rows is None:
            return None
        spheres = [SpherePrimitive(pose=Pose(position=Vector3(x=x, y=y, z=z)),
                                   size=Vector3(x=size, y=size, z=size), color=colour)
                   for x, y, z in (_xyz(r, self.scale) for r in rows)]
        return SceneEntity(id=ident, frame_id='sst', spheres=spheres)

    def close(self):
        """Stop the server (the ROS subscriptions go with their node)."""
        if self.server is not None:
            self.server.stop()
            self.server = None


def start_view(node, port=DEFAULT_PORT, host='127.0.0.1', quiet=False):
    """``learn --view``: a :class:`LiveView` on ``node``; prints where to connect.  Call ``.close()`` at the end."""
    view = LiveView(node, host=host, port=port)
    if not quiet:
        print(f'[view] Foxglove WebSocket server on {view.url}: in the Foxglove app, Open connection -> '
              f'Foxglove WebSocket -> {view.url}', flush=True)
    return view
