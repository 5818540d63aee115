"""Recording a graph into a rosbag2 (MCAP) and replaying it into a learner (msgs_doc/data.md).

The bags are read back with two libraries: ``rosbags`` (what the tools use) and
Foxglove's ``mcap`` + ``mcap_ros2`` reader, which decodes every message from the
schema stored in the file, as ``ros2 bag play`` must.
"""
import json
import time

import numpy as np
import pytest
import yaml
from rclpy.qos import QoSProfile, ReliabilityPolicy
from sensor_msgs.msg import JointState
from std_msgs.msg import Float64MultiArray, String

from isl_ros import bag, wire
from isl_ros.nodes.recorder import RecorderNode

BEST_EFFORT = QoSProfile(depth=10, reliability=ReliabilityPolicy.BEST_EFFORT)


def read_back(path):
    """topic -> list of (stamp_ns, decoded message), and topic -> msgtype, with rosbags."""
    reader = bag.open_reader(path)
    out, types = {}, {}
    try:
        for topic, msgtype, stamp, raw in bag.messages(reader):
            out.setdefault(topic, []).append((stamp, reader.deserialize(raw, msgtype)))
            types[topic] = msgtype
    finally:
        reader.close()
    return out, types


def read_with_mcap(path):
    """Every message decoded by Foxglove's mcap reader from the file's own schemas; channel metadata."""
    from mcap.reader import make_reader
    from mcap_ros2.decoder import DecoderFactory
    files = list(path.glob('*.mcap'))
    assert len(files) == 1
    with open(files[0], 'rb') as f:
        reader = make_reader(f, decoder_factories=[DecoderFactory()])
        summary = reader.get_summary()
        assert summary is not None and summary.statistics is not None, 'indexed MCAP with a summary'
        decoded = {}
        for schema, channel, message, ros_msg in reader.iter_decoded_messages(log_time_order=True):
            assert schema.encoding == 'ros2msg' and channel.message_encoding == 'cdr'
            decoded.setdefault(channel.topic, []).append(ros_msg)
        meta = {c.topic: c.metadata for c in summary.channels.values()}
    return decoded, meta


def spin_until_subscribed(graph, recorder, topics, timeout=10):
    assert graph.spin_until(lambda: all(recorder.resolve_topic_name(t) in recorder.types for t in topics),
                            timeout), recorder.types


def test_recorder_writes_every_topic_with_types_counts_stamps_and_qos(ros_graph, tmp_path):
    out = tmp_path / 'bag'
    client = ros_graph.node('talker')
    latched = client.create_publisher(String, 'robot_description', wire.LATCHED)
    latched.publish(String(data='<robot name="x"/>'))           # before the recorder exists
    js_pub = client.create_publisher(JointState, wire.JOINT_STATES, wire.STATE)
    be_pub = client.create_publisher(Float64MultiArray, 'best_effort', BEST_EFFORT)
    samples_pub = client.create_publisher(Float64MultiArray, wire.SAMPLES, wire.RELIABLE)
    recorder = ros_graph.add(RecorderNode, parameters={'out': str(out), 'discovery_period': 0.05})
    spin_until_subscribed(ros_graph, recorder, ['robot_description', wire.JOINT_STATES, 'best_effort',
                                                wire.SAMPLES])
    assert ros_graph.spin_until(lambda: js_pub.get_subscription_count() and samples_pub.get_subscription_count()
                                and be_pub.get_subscription_count(), 10)
    t_before = time.time_ns()
    rows = [wire.SAMPLE.pack(2, source=7, seq=k + 1, w=1.0, tau=[k, -k], q=[0.1 * k, 0.2]) for k in range(20)]
    for k in range(20):
        js = JointState(name=['a', 'b'], position=[0.01 * k, 0.5], velocity=[0.0, 0.0], effort=[1.0, float(k)])
        js.header.stamp.sec, js.header.stamp.nanosec = 100 + k, 5
        js_pub.publish(js)
        samples_pub.publish(wire.SAMPLE.encode(rows[k]))
        be_pub.publish(Float64MultiArray(data=[float(k)]))
        ros_graph.spin_for(0.01)
    assert ros_graph.spin_until(lambda: recorder.counts.get('/joint_states', 0) == 20
                                and recorder.counts.get('/isl/samples', 0) == 20, 10), recorder.counts
    ros_graph.spin_for(0.2)
    recorder.close()
    t_after = time.time_ns()

    msgs, types = read_back(out)
    assert types['/joint_states'] == 'sensor_msgs/msg/JointState'
    assert types['/robot_description'] == 'std_msgs/msg/String'
    assert types['/isl/samples'] == 'std_msgs/msg/Float64MultiArray'
    assert [m.data for _, m in msgs['/robot_description']] == ['<robot name="x"/>'], 'latched value recorded'
    js = [m for _, m in msgs['/joint_states']]
    assert [m.header.stamp.sec for m in js] == list(range(100, 120))
    assert [list(m.effort) for m in js] == [[1.0, float(k)] for k in range(20)]
    got = np.vstack([wire.SAMPLE.decode(_as_rclpy(m))[0] for _, m in msgs['/isl/samples']])
    assert np.array_equal(got, np.vstack(rows)), 'rows recorded bit for bit'
    assert len(msgs['best_effort' if 'best_effort' in msgs else '/best_effort']) >= 15, 'best effort may drop a few'
    stamps = [s for topic in msgs for s, _ in msgs[topic]]
    assert all(t_before - 2e9 <= s <= t_after for s in stamps), 'receive times (latched: before t_before)'
    for topic in ('/joint_states', '/isl/samples'):
        s = [x for x, _ in msgs[topic]]
        assert s == sorted(s) and s[0] >= t_before

    meta = yaml.safe_load((out / 'metadata.yaml').read_text())['rosbag2_bagfile_information']
    assert meta['version'] == 9 and meta['storage_identifier'] == 'mcap'
    assert meta['relative_file_paths'] == ['bag.mcap']
    topics = {t['topic_metadata']['name']: t for t in meta['topics_with_message_count']}
    assert topics['/joint_states']['message_count'] == 20
    assert meta['message_count'] == sum(t['message_count'] for t in topics.values())
    qos = {name: t['topic_metadata']['offered_qos_profiles'] for name, t in topics.items()}
    assert qos['/robot_description'][0]['durability'] == 'transient_local'
    assert qos['/joint_states'][0]['durability'] == 'volatile'
    assert qos['/best_effort'][0]['reliability'] == 'best_effort'
    assert all(t['topic_metadata']['type_description_hash'].startswith('RIHS01_') for t in topics.values())

    decoded, channel_meta = read_with_mcap(out)
    assert len(decoded['/joint_states']) == 20 and decoded['/robot_description'][0].data == '<robot name="x"/>'
    assert 'transient_local' in channel_meta['/robot_description']['offered_qos_profiles']


def _as_rclpy(m):
    """A rosbags-deserialized Float64MultiArray as the rclpy message the wire module decodes."""
    from std_msgs.msg import MultiArrayDimension
    msg = Float64MultiArray(data=list(m.data))
    msg.layout.dim = [MultiArrayDimension(label=d.label, size=d.size, stride=d.stride) for d in m.layout.dim]
    return msg


def test_recorder_refuses_an_existing_bag_directory(ros_graph, tmp_path):
    from isl_ros.ros.params import ParameterError
    with pytest.raises(ParameterError, match="'out'.*exists"):
        ros_graph.add(RecorderNode, parameters={'out': str(tmp_path)})


def _learner_state(model):
    return {k: np.array(v) for k, v in model._arrays().items()}


def test_live_graph_recorded_and_replayed_gives_the_same_model(ros_graph, tmp_path):
    """arm + learner + babbler recorded in one process; a fresh learner fed by replay ends bit-identical."""
    from conftest import RosGraph, fresh_domain_id
    from isl_ros.nodes.arm import ArmNode
    from isl_ros.nodes.babbler import BabblerNode
    from isl_ros.nodes.learner import LearnerNode
    from isl_ros.nodes.replay import ReplayNode
    out = tmp_path / 'bag'
    witness = ros_graph.node('witness')              # what the nodes sent, as another subscriber saw it
    seen_js, seen_samples = [], []
    witness.create_subscription(JointState, wire.JOINT_STATES, seen_js.append, wire.STATE)
    witness.create_subscription(Float64MultiArray, wire.SAMPLES, seen_samples.append, wire.RELIABLE)
    recorder = ros_graph.add(RecorderNode, parameters={'out': str(out), 'discovery_period': 0.1})
    ros_graph.add(ArmNode, parameters={'robot': '2r', 'real_time_factor': 1.0})
    learner_params = {'learner': 'trig', 'n_joints': 2, 'checkpoint_period': 0.0}
    learner = ros_graph.add(LearnerNode, parameters=learner_params)
    babbler = ros_graph.add(BabblerNode, parameters={
        'goals': [-2.2, 1.3, -2.0, 1.0, -2.4, 1.5, -1.8, 0.6], 'n_joints': 2, 'max_samples': 40,
        'sst_samples': 20, 'sst_torque_box': [20.0, 8.0], 'seed': 1, 'sample_subscribers': ['recorder']})
    assert ros_graph.spin_until(lambda: babbler.state == 'done', 120), babbler.counts
    rows_seen = lambda: sum(len(wire.SAMPLE.decode(m, 2)[0]) for m in seen_samples)  # noqa: E731 (several a message)
    assert ros_graph.spin_until(lambda: learner.samples_applied == babbler.counts['samples'] == rows_seen()
                                and recorder.counts.get('/isl/samples', 0) == len(seen_samples), 10)
    ros_graph.spin_for(0.3)
    counts = recorder.close()
    assert counts['/joint_states'] > 20 and counts['/clock'] == counts['/joint_states']
    assert counts['/isl/sst'] >= 1 and '/learned_torque' in counts and '/arm/settled' in counts
    reference = _learner_state(learner.model)
    n_samples = learner.samples_applied

    msgs, types = read_back(out)
    assert types['/joint_states'] == 'sensor_msgs/msg/JointState' and types['/clock'] == 'rosgraph_msgs/msg/Clock'
    assert types['/isl/samples'] == 'std_msgs/msg/Float64MultiArray'
    assert types['/diagnostics'] == 'diagnostic_msgs/msg/DiagnosticArray'
    rows = np.vstack([wire.SAMPLE.decode(_as_rclpy(m))[0] for _, m in msgs['/isl/samples']])
    seqs = wire.SAMPLE.unpack(rows, 2)['seq']
    assert len(rows) == n_samples and list(seqs) == list(range(1, n_samples + 1)), 'every sample, in order'
    assert np.array_equal(rows.ravel(), np.concatenate([m.data for m in seen_samples]))
    # joint states: from the moment the recorder subscribed, every one the arm sent, same header stamps
    stamps = [(m.header.stamp.sec, m.header.stamp.nanosec) for _, m in msgs['/joint_states']]
    sent = [(m.header.stamp.sec, m.header.stamp.nanosec) for m in seen_js]
    assert len(stamps) >= len(sent) - 5 and stamps == sent[len(sent) - len(stamps):]
    recv = [t for t, _ in msgs['/joint_states']]
    assert recv == sorted(recv), 'receive stamps in order'
    meta = yaml.safe_load((out / 'metadata.yaml').read_text())['rosbag2_bagfile_information']
    qos = {t['topic_metadata']['name']: t['topic_metadata']['offered_qos_profiles'][0]['durability']
           for t in meta['topics_with_message_count']}
    assert qos['/isl/sst'] == 'transient_local' and qos['/isl/samples'] == 'volatile'

    replay_graph = RosGraph(fresh_domain_id())
    try:
        fresh = replay_graph.add(LearnerNode, parameters=learner_params)
        replay = replay_graph.add(ReplayNode, parameters={'bag': str(out), 'rate': 0.0})
        assert sorted(replay.topics) == ['/isl/samples', '/isl/sst']
        assert replay_graph.spin_until(lambda: replay.state == 'done', 30), (replay.state, replay.error)
        assert replay_graph.spin_until(lambda: fresh.samples_applied == n_samples, 10)
        assert replay.published['/isl/samples'] == counts['/isl/samples']
        state = _learner_state(fresh.model)
        assert state.keys() == reference.keys()
        for k in reference:
            if k == 'change_state':       # the detector's running noise level: summed in another batching order
                np.testing.assert_allclose(state[k], reference[k], rtol=1e-9, atol=0, err_msg=k)
                continue
            assert np.array_equal(state[k], reference[k]), f'{k} differs after replay'
        assert fresh.sst_rows is not None and np.array_equal(fresh.sst_rows, learner.sst_rows), 'SST replayed latched'
        assert fresh.rejects.total == 0 and fresh.sequence_gaps == 0
    finally:
        replay_graph.close()


def test_learn_record_and_view_write_a_bag_of_the_run(tmp_path, monkeypatch, capfd):
    """``learn --record --view`` (in one process, on a test domain): OUT/bag holds the run, every sample."""
    import rclpy
    from conftest import fresh_domain_id
    from isl_ros.tools import learn
    domain, init = fresh_domain_id(), rclpy.init
    monkeypatch.setattr(rclpy, 'init', lambda *a, **k: init(*a, **dict(k, domain_id=domain)))
    out = tmp_path / 'run'
    code = learn.main(['--robot', '2r', '--learner', 'trig', '--max-samples', '30', '--sst-samples', '20',
                       '--eval-every', '15', '--in-process', '--quiet', '--record', '--view', '--view-port', '0',
                       '--out', str(out)])
    assert code == 0
    assert '[view] Foxglove WebSocket server on ws://localhost:' in capfd.readouterr().out
    metrics = json.loads((out / 'metrics.json').read_text())
    info = metrics['run']['data']
    assert info['bag']['path'] == str(out / 'bag') and info['view']['logged']['learning_curve'] >= 2
    msgs, types = read_back(out / 'bag')
    recorded = sum(len(wire.SAMPLE.decode(_as_rclpy(m))[0]) for _, m in msgs['/isl/samples'])
    assert recorded == metrics['samples'] == 30, 'the recorder was matched before babbling'
    for topic in ('/joint_states', '/clock', '/isl/sst', '/isl/predict_request', '/isl/predict_reply',
                  '/arm/settle_request', '/arm/settled', '/learned_torque', '/diagnostics'):
        assert topic in msgs, topic
    assert info['bag']['topics'] == {t: len(m) for t, m in msgs.items()}


def test_record_and_replay_commands_across_processes(ros_graph, tmp_path):
    """``record`` and ``replay`` as separate processes: the messages come back byte for byte, in order."""
    import os
    import signal
    import subprocess
    import sys
    from isl_ros.ros.graph import subscribed_by
    env = dict(os.environ, ROS_DOMAIN_ID=str(ros_graph.domain_id), ROS_AUTOMATIC_DISCOVERY_RANGE='LOCALHOST')
    out = tmp_path / 'bag'
    node = ros_graph.node('talker')
    pub = node.create_publisher(Float64MultiArray, wire.SAMPLES, wire.RELIABLE)
    pub_sst = node.create_publisher(Float64MultiArray, wire.SST, wire.LATCHED)
    rec = subprocess.Popen([sys.executable, '-m', 'isl_ros.tools.record', '--out', str(out), '--topics',
                            wire.SAMPLES, wire.SST], env=env, stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True)
    try:
        assert ros_graph.spin_until(lambda: subscribed_by(node, wire.SAMPLES, 'recorder')
                                    and pub.get_subscription_count() > 0, 20)
        sent = [wire.SAMPLE.encode(wire.SAMPLE.pack(2, source=3, seq=k + 1, w=0.5, tau=[k, 1.0], q=[0.0, -k]))
                for k in range(30)]
        pub_sst.publish(wire.SST_TABLE.encode([[0.0, 0.0], [1.0, 0.0], [0.0, 1.0]]))
        for m in sent:
            pub.publish(m)
        ros_graph.spin_for(0.5)
        rec.send_signal(signal.SIGINT)
        assert ros_graph.spin_until(lambda: rec.poll() is not None, 20) and rec.returncode == 0, rec.stdout.read()
    finally:
        rec.kill() if rec.poll() is None else None
    assert 'isl/samples' in rec.stdout.read()

    got, sst = [], []
    listener = ros_graph.node('learner')            # replay waits for a node of this name
    listener.create_subscription(Float64MultiArray, wire.SAMPLES, got.append, wire.RELIABLE)
    listener.create_subscription(Float64MultiArray, wire.SST, sst.append, wire.LATCHED)
    rep = subprocess.Popen([sys.executable, '-m', 'isl_ros.tools.replay', '--bag', str(out), '--rate', '20',
                            '--hold', '0.2'],
                           env=env, stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True)
    try:
        assert ros_graph.spin_until(lambda: len(got) == 30 and sst, 30), (len(got), rep.poll())
        assert ros_graph.spin_until(lambda: rep.poll() is not None, 20) and rep.returncode == 0
    finally:
        rep.kill() if rep.poll() is None else None
    assert [list(m.data) for m in got] == [list(m.data) for m in sent]
    assert [m.layout.dim[0].label for m in got] == [wire.SAMPLE.name] * 30, 'rows not re-encoded'
    assert list(sst[0].data) == [0.0, 0.0, 1.0, 0.0, 0.0, 1.0]


def test_replay_refuses_a_bag_without_the_topics(ros_graph, tmp_path):
    from isl_ros.nodes.replay import ReplayNode
    from isl_ros.ros.params import ParameterError
    with bag.BagWriter(tmp_path / 'b') as w:
        w.add_topic('/chatter', 'std_msgs/msg/String')
        w.write('/chatter', 1, bag.typestore().serialize_cdr(bag.typestore().types['std_msgs/msg/String'](data='x'),
                                                              'std_msgs/msg/String'))
    with pytest.raises(ParameterError, match="holds none of the topics.*'/chatter'"):
        ros_graph.add(ReplayNode, parameters={'bag': str(tmp_path / 'b')})
    with pytest.raises(ParameterError, match="'bag'.*no such bag"):
        ros_graph.add(ReplayNode, parameters={'bag': str(tmp_path / 'nothing')})
