"""The live Foxglove view: a WebSocket client sees the channels advertised and the messages arrive.

foxglove-sdk 0.30 speaks the Foxglove WebSocket protocol under the subprotocol name
``foxglove.sdk.v1`` (the same protocol as ``foxglove.websocket.v1``, renamed by Foxglove).
"""
import json
import struct
import time

import numpy as np
from sensor_msgs.msg import JointState

from isl_ros import wire
from isl_ros.view import CHANNELS, LiveView, hull_segments

SUBPROTOCOL = 'foxglove.sdk.v1'


class Client:
    """A minimal Foxglove WebSocket client (JSON control messages, binary message data)."""

    def __init__(self, ws):
        self.ws = ws
        self.info, self.channels, self.data = None, {}, {}

    def _handle(self, frame):
        if isinstance(frame, bytes):
            assert frame[0] == 1, 'opcode 1: message data'
            sub, _ = struct.unpack_from('<IQ', frame, 1)
            self.data.setdefault(sub, []).append(frame[13:])
            return
        msg = json.loads(frame)
        if msg['op'] == 'serverInfo':
            self.info = msg
        elif msg['op'] == 'advertise':
            self.channels.update({c['topic']: c for c in msg['channels']})

    def pump(self, until, timeout=5.0):
        end = time.monotonic() + timeout
        while not until() and time.monotonic() < end:
            try:
                self._handle(self.ws.recv(timeout=0.05))
            except TimeoutError:
                pass
        return until()

    def subscribe(self, topics):
        subs = [{'id': i + 1, 'channelId': self.channels[t]['id']} for i, t in enumerate(topics)]
        self.ws.send(json.dumps({'op': 'subscribe', 'subscriptions': subs}))
        return {t: i + 1 for i, t in enumerate(topics)}


def test_view_streams_joint_states_torque_curve_and_the_sst(ros_graph):
    node = ros_graph.node('viewer')
    view = LiveView(node, port=0, max_rate=1000.0)
    try:
        from websockets.sync.client import connect
        with connect(f'ws://127.0.0.1:{view.port}', subprotocols=[SUBPROTOCOL], open_timeout=5) as ws:
            check_stream(ros_graph, view, Client(ws))
    finally:
        view.close()


def check_stream(ros_graph, view, client):
    """Channels advertised with their schemas; joint states, torque pairs, the curve and the SST arrive."""
    assert client.pump(lambda: client.info and len(client.channels) == len(CHANNELS))
    assert client.info['name'] == 'isl_ros'
    ch = client.channels
    assert ch[CHANNELS['sst']]['schemaName'] == 'foxglove.SceneUpdate' and ch[CHANNELS['sst']]['encoding'] == 'protobuf'
    for key in ('joint_states', 'torque', 'learning_curve'):
        c = ch[CHANNELS[key]]
        assert c['encoding'] == 'json' and c['schemaEncoding'] == 'jsonschema'
        assert json.loads(c['schema'])['title'] == c['schemaName'].strip()
    sub = client.subscribe(list(CHANNELS.values()))
    time.sleep(0.2)                                   # the server registers the subscriptions

    talker = ros_graph.node('talker')
    pub_js = talker.create_publisher(JointState, wire.JOINT_STATES, wire.STATE)
    pub_learned = talker.create_publisher(JointState, wire.LEARNED_TORQUE, wire.STATE)
    pub_sst = talker.create_publisher(type(wire.SST_TABLE.encode([[0.0, 0.0]])), wire.SST, wire.LATCHED)
    sst = np.array([[-10.0, -3.0], [10.0, -3.0], [10.0, 3.0], [-10.0, 3.0], [0.0, 0.0]])
    pub_sst.publish(wire.SST_TABLE.encode(sst))
    assert ros_graph.spin_until(lambda: pub_js.get_subscription_count() and pub_learned.get_subscription_count(), 10)
    for k in range(5):
        js = JointState(name=['j1', 'j2'], position=[0.1 * k, -0.2], velocity=[0.0, 0.0], effort=[5.0, 1.0 + k])
        js.header.stamp.sec = 10 + k
        pub_js.publish(js)
        ros_graph.spin_for(0.02)
        learned = JointState(name=['j1', 'j2'], position=list(js.position), effort=[4.5, 1.0])
        learned.header.stamp = js.header.stamp
        pub_learned.publish(learned)
        ros_graph.spin_for(0.02)
    view.curve_point(100, 1.5e-3, 2.0e-3, 0.05, wall_s=3.0)
    ros_graph.spin_for(0.3)

    def got(key, k=1):
        return len(client.data.get(sub[CHANNELS[key]], [])) >= k
    assert client.pump(lambda: got('joint_states', 5) and got('torque', 5) and got('learning_curve')
                       and got('sst')), {k: len(v) for k, v in client.data.items()}
    js = [json.loads(b) for b in client.data[sub[CHANNELS['joint_states']]]]
    assert [m['stamp'] for m in js] == [10.0, 11.0, 12.0, 13.0, 14.0] and js[2]['position'] == [0.2, -0.2]
    tq = json.loads(client.data[sub[CHANNELS['torque']]][-1])
    assert tq['stamp'] == 14.0 and tq['applied'] == [5.0, 5.0] and tq['g_hat'] == [4.5, 1.0]
    assert tq['error'] == [0.5, 4.0], 'applied paired with G_hat of the same state'
    curve = json.loads(client.data[sub[CHANNELS['learning_curve']]][-1])
    assert curve == {'samples': 100, 'train_error_mm': 1.5, 'test_error_mm': 2.0, 'torque_rmse_nm': 0.05,
                     'wall_s': 3.0}
    scene = client.data[sub[CHANNELS['sst']]][-1]
    assert b'sst_boundary' in scene and b'sst_points' in scene
    assert view.logged['sst'] >= 1


def test_hull_segments_draw_the_sst_boundary():
    square = np.array([[0, 0], [1, 0], [1, 1], [0, 1], [0.5, 0.5]], dtype=float)
    edges = hull_segments(square)
    assert len(edges) == 4 and all(4 not in e for e in edges), 'the inner point is not on the boundary'
    cube = np.array([[x, y, z] for x in (0, 1) for y in (0, 1) for z in (0, 1)] + [[0.5, 0.5, 0.5]], dtype=float)
    edges = hull_segments(cube)
    assert all(8 not in e for e in edges) and len(edges) == 18, '12 cube edges + 6 facet diagonals'
    assert hull_segments(np.array([[2.0], [-1.0], [0.5]])) == [(1, 0)]


def test_a_port_in_use_is_a_clear_error():
    import pytest
    first = LiveView(port=0)
    try:
        with pytest.raises(ValueError, match=f'127.0.0.1:{first.port}.*another view'):
            LiveView(port=first.port)
    finally:
        first.close()
