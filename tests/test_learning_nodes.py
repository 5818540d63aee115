"""Learner and babbler nodes: contracts, bad input, resume after a kill, a live graph."""
import os

import numpy as np
import pytest
from sensor_msgs.msg import JointState
from std_msgs.msg import Float64MultiArray

from isl_ros.nodes.common import ParameterError, decode_rows, encode_rows
from isl_ros.nodes.learner import (RELIABLE, REPLY_SCHEMA, REQUEST_SCHEMA, SAMPLE_SCHEMA,
                                   LearnerNode)


def closed_form_2r(Q):
    """A smooth stand-in 'gravity' for learner-only tests (no simulator needed)."""
    Q = np.atleast_2d(Q)
    return np.column_stack([6.0 * np.cos(Q[:, 0]) + 1.5 * np.cos(Q[:, 0] + Q[:, 1]),
                            1.5 * np.cos(Q[:, 0] + Q[:, 1])])


class Client:
    """Publishes samples/requests to the learner and collects its replies."""

    def __init__(self, graph):
        self.graph = graph
        self.node = graph.node('client')
        self.replies = []
        self.learned = []
        self.pub_samples = self.node.create_publisher(Float64MultiArray, '/isl/samples', RELIABLE)
        self.pub_req = self.node.create_publisher(Float64MultiArray, '/isl/predict_request', RELIABLE)
        self.pub_js = self.node.create_publisher(JointState, '/joint_states', 10)
        self.node.create_subscription(Float64MultiArray, '/isl/predict_reply',
                                      lambda m: self.replies.append(decode_rows(m, REPLY_SCHEMA)), RELIABLE)
        self.node.create_subscription(JointState, '/learned_torque', self.learned.append, 10)
        self.seq = 0

    def wait_connected(self):
        assert self.graph.spin_until(lambda: self.pub_samples.get_subscription_count() > 0
                                     and self.pub_req.get_subscription_count() > 0
                                     and len(self.node.get_subscriptions_info_by_topic('/isl/predict_reply')) > 0
                                     and self.node.count_publishers('/isl/predict_reply') > 0, 10)

    def send(self, Q, T, w=None):
        rows = []
        for q, t, wi in zip(Q, T, np.ones(len(Q)) if w is None else w):
            self.seq += 1
            rows.append(np.concatenate([[self.seq, wi], t, q]))
        self.pub_samples.publish(encode_rows(SAMPLE_SCHEMA, np.array(rows)))

    def predict(self, Q, rid=1, after=None):
        Q = np.atleast_2d(Q)
        after = self.seq if after is None else after
        n0 = len(self.replies)
        self.pub_req.publish(encode_rows(REQUEST_SCHEMA, np.column_stack(
            [np.full(len(Q), rid), np.full(len(Q), after), Q])))
        assert self.graph.spin_until(lambda: any(r[0, 0] == rid for r in self.replies[n0:]), 10)
        return [r for r in self.replies[n0:] if r[0, 0] == rid][-1][:, 1:]


def trig_learner(graph, **extra):
    params = {'learner': 'trig', 'n_joints': 2, 'checkpoint_period': 0.0}
    params.update(extra)
    return graph.add(LearnerNode, parameters=params)


def test_learner_learns_from_samples_and_answers_after_the_named_sample(ros_graph):
    learner = trig_learner(ros_graph)
    c = Client(ros_graph)
    c.wait_connected()
    rng = np.random.default_rng(0)
    Q = rng.uniform(-np.pi, np.pi, (40, 2))
    before = c.predict(Q[:5], rid=7, after=-1)
    assert np.allclose(before, 0.0), 'starts at tau_home = 0 (Alg. 1 l. 2)'
    c.send(Q, closed_form_2r(Q))
    after = c.predict(Q[:5], rid=8)          # waits for seq 40
    assert learner.samples_applied == 40
    assert np.abs(after - closed_form_2r(Q[:5])).max() < 1e-6
    assert learner.sequence_gaps == 0


def test_learner_rejects_malformed_samples_and_keeps_its_state(ros_graph):
    learner = trig_learner(ros_graph)
    c = Client(ros_graph)
    c.wait_connected()
    Q = np.random.default_rng(1).uniform(-1, 1, (20, 2))
    c.send(Q, closed_form_2r(Q))
    ref = c.predict(Q[:3], rid=1)
    bad = [
        encode_rows(SAMPLE_SCHEMA, [[99, 1.0, 1.0, np.nan, 0.1, 0.2]]),          # NaN
        encode_rows(SAMPLE_SCHEMA, [[99, -1.0, 1.0, 1.0, 0.1, 0.2]]),            # negative weight
        encode_rows(SAMPLE_SCHEMA, [[99, 1.0, 1.0, 1.0, 0.1, 0.2, 0.3, 0.4]]),   # 3 joints
        encode_rows('isl_ros/other/v1', [[99, 1.0, 1.0, 1.0, 0.1, 0.2]]),        # wrong schema
        Float64MultiArray(data=[1.0, 2.0, 3.0]),                                  # no layout
    ]
    for m in bad:
        c.pub_samples.publish(m)
    assert ros_graph.spin_until(lambda: learner.rejects.counts.get('/isl/samples', 0) == len(bad), 10)
    assert learner.samples_applied == 20
    assert np.array_equal(c.predict(Q[:3], rid=2), ref)
    c.pub_req.publish(encode_rows(REQUEST_SCHEMA, [[5, -1, np.inf, 0.0]]))
    assert ros_graph.spin_until(lambda: learner.rejects.counts.get('/isl/predict_request', 0) == 1, 10)


def test_learned_torque_follows_joint_states(ros_graph):
    trig_learner(ros_graph)
    c = Client(ros_graph)
    c.wait_connected()
    Q = np.random.default_rng(2).uniform(-1, 1, (30, 2))
    c.send(Q, closed_form_2r(Q))
    c.predict(Q[:1])
    js = JointState(name=['a', 'b'], position=[0.3, -0.2])
    assert ros_graph.spin_until(lambda: (c.pub_js.publish(js), bool(c.learned))[1], 10)
    m = c.learned[-1]
    assert list(m.position) == [0.3, -0.2]
    assert np.allclose(m.effort, closed_form_2r([0.3, -0.2])[0], atol=1e-6)


def test_learner_resumes_from_its_checkpoint_after_a_kill(ros_graph, tmp_path):
    path = str(tmp_path / 'model.npz')
    learner = trig_learner(ros_graph, model_path=path, robot='2r')
    c = Client(ros_graph)
    c.wait_connected()
    Q = np.random.default_rng(3).uniform(-1, 1, (25, 2))
    c.send(Q, closed_form_2r(Q))
    ref = c.predict(Q[:4], rid=1)
    assert learner.checkpoint() and os.path.exists(path)
    # "kill": the node goes away without a clean shutdown; only the checkpoint survives.
    ros_graph.executor.remove_node(learner)
    ros_graph.nodes.remove(learner)
    learner2 = trig_learner(ros_graph, model_path=path, robot='2r')
    assert learner2.samples_applied == 25 and learner2.last_seq == 25
    c.replies.clear()
    assert np.allclose(c.predict(Q[:4], rid=2), ref)
    # learning goes on from there: the next sample is seq 26, no gap is reported
    c.send(Q[:1], closed_form_2r(Q[:1]))
    assert ros_graph.spin_until(lambda: learner2.samples_applied == 26, 10)
    assert learner2.sequence_gaps == 0
    learner.destroy_node()


@pytest.mark.parametrize('content', [b'not a model', None])
def test_unreadable_or_foreign_model_is_moved_aside_not_lost(ros_graph, tmp_path, content):
    path = tmp_path / 'model.npz'
    if content is None:   # a valid model, saved for another robot
        from isl_ros.learners import make_learner
        make_learner('trig', 2).save(str(path), meta={'robot': '3r', 'joint_names': ['x', 'y']})
    else:
        path.write_bytes(content)
    learner = trig_learner(ros_graph, model_path=str(path), robot='2r')
    assert learner.load_error
    assert learner.samples_applied == 0
    aside = [p for p in os.listdir(tmp_path) if p.startswith('model.npz.rejected-')]
    assert len(aside) == 1, 'the bad file is kept for the user'
    c = Client(ros_graph)
    c.wait_connected()
    assert np.allclose(c.predict([[0.1, 0.2]], rid=3, after=-1), 0.0), 'still answering'


@pytest.mark.parametrize('node, name, value', [
    ('learner', 'learner', 'gp'), ('learner', 'radius', -1.0), ('learner', 'forgetting', 2.0),
    ('babbler', 'mode', 'random'), ('babbler', 'goals', [0.1, 0.2, 0.3]), ('babbler', 'L', 0),
    ('babbler', 'sst_torque_box', [-1.0]), ('learner', 'local_fit', 'newton'), ('learner', 'rls_prior', 0.0),
    ('babbler', 'sst_margin', -0.5),
])
def test_bad_parameters_stop_the_node_naming_the_parameter(ros_graph, node, name, value):
    from isl_ros.nodes.babbler import BabblerNode
    cls = LearnerNode if node == 'learner' else BabblerNode
    params = {name: value}
    if node == 'babbler':
        params.setdefault('n_joints', 2)
        if name != 'goals':
            params['goals'] = [0.1, 0.2, 0.3, 0.4]
    with pytest.raises(ParameterError, match=f"'{name}'"):
        ros_graph.add(cls, parameters=params)


def test_live_graph_learns_the_2r_with_trig(ros_graph):
    """arm + learner + babbler on one executor: samples flow, the model becomes exact."""
    from isl_ros.nodes.arm import ArmNode
    from isl_ros.nodes.babbler import BabblerNode
    from isl_ros.sim.ground_truth import GroundTruth
    from isl_ros.sim.robots import load_spec
    spec = load_spec('2r')
    goals = np.array([[-2.2, 1.3], [-2.0, 1.0], [-2.4, 1.5], [-1.8, 0.6]])
    ros_graph.add(ArmNode, parameters={'robot': '2r', 'real_time_factor': 1.0})
    learner = trig_learner(ros_graph)
    babbler = ros_graph.add(BabblerNode, parameters={
        'goals': goals.ravel().tolist(), 'n_joints': 2, 'max_samples': 60, 'sst_samples': 30,
        'sst_torque_box': [20.0, 8.0], 'seed': 1})
    assert ros_graph.spin_until(lambda: babbler.state == 'done', 120), babbler.counts
    assert ros_graph.spin_until(lambda: learner.samples_applied == babbler.counts['samples'], 10)
    assert learner.sequence_gaps == 0 and learner.rejects.total == 0
    assert babbler.counts['sst_valid'] >= 30 and babbler.sst is not None
    gt = GroundTruth(spec)
    err = np.abs(learner.model.predict(goals) - gt.gravity_torque(goals)).max()
    assert err < 1e-3, f'trig should be (nearly) exact after 60 samples, error {err} Nm'


def test_live_graph_llm_rls_and_a_growing_sst(ros_graph):
    """Direction Sampling with sst_margin: noisy torques just outside the SST estimate are applied,
    the settled ones grow the babbler's estimate; the LLM learns with local_fit:=rls."""
    from isl_ros.nodes.arm import ArmNode
    from isl_ros.nodes.babbler import BabblerNode
    ros_graph.add(ArmNode, parameters={'robot': '2r', 'real_time_factor': 1.0})
    learner = ros_graph.add(LearnerNode, parameters={'learner': 'llm', 'n_joints': 2, 'checkpoint_period': 0.0,
                                                     'local_fit': 'rls', 'radius': 0.1})
    babbler = ros_graph.add(BabblerNode, parameters={
        'mode': 'direction_sampling', 'n_joints': 2, 'max_samples': 300, 'sst_samples': 20,
        'sst_torque_box': [20.0, 8.0], 'sst_margin': 0.05, 'noise_amplitude': 0.03, 'seed': 2})
    assert ros_graph.spin_until(lambda: babbler.state == 'done', 180), babbler.counts
    assert ros_graph.spin_until(lambda: learner.samples_applied == babbler.counts['samples'], 10)
    assert learner.model.local_fit == 'rls' and learner.model.precisions_.shape[0] == learner.model.n_prototypes
    c = babbler.scheme.counters
    assert c['beyond_sst'] > 0 and c['sst_grown'] > 0, c
    assert len(babbler.scheme.sst.points) == len(babbler.sst.points) + c['sst_grown']
    assert babbler.scheme.sst.volume > babbler.sst.volume
    # the grown estimate is republished on /isl/sst, so the learner stores it with the model
    assert ros_graph.spin_until(lambda: learner.sst_rows is not None
                                and len(learner.sst_rows) == len(babbler.scheme.sst.points), 5)


def test_learner_process_killed_with_sigkill_resumes_from_checkpoint(ros_graph, tmp_path):
    """A real learner process, SIGKILLed mid-run, restarts from its last atomic checkpoint."""
    import signal
    import subprocess
    import sys
    from diagnostic_msgs.msg import DiagnosticArray
    path = str(tmp_path / 'model.npz')
    env = dict(os.environ, ROS_DOMAIN_ID=str(ros_graph.domain_id), ROS_AUTOMATIC_DISCOVERY_RANGE='LOCALHOST')
    cmd = [sys.executable, '-m', 'isl_ros.nodes.learner', '--ros-args', '-p', 'learner:=trig',
           '-p', 'n_joints:=2', '-p', f'model_path:={path}', '-p', 'checkpoint_period:=0.2', '-p', 'robot:=2r']
    status = {}
    c = Client(ros_graph)
    c.node.create_subscription(DiagnosticArray, '/diagnostics', lambda m: status.update(
        {k.key: k.value for s in m.status if s.name == 'isl_ros/learner' for k in s.values}), 10)
    proc = subprocess.Popen(cmd, env=env, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    try:
        c.wait_connected()
        Q = np.random.default_rng(4).uniform(-1, 1, (30, 2))
        c.send(Q, closed_form_2r(Q))
        ref = c.predict(Q[:3], rid=1)
        assert ros_graph.spin_until(lambda: os.path.exists(path), 10)
        ros_graph.spin_for(0.5)                      # let a checkpoint with all 30 samples land
        proc.send_signal(signal.SIGKILL)
        proc.wait(10)
        status.clear()
        proc = subprocess.Popen(cmd, env=env, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
        assert ros_graph.spin_until(lambda: status.get('samples_applied') == '30', 30), status
        c.replies.clear()
        assert np.allclose(c.predict(Q[:3], rid=2), ref)
    finally:
        proc.send_signal(signal.SIGINT)
        try:
            proc.wait(10)
        except subprocess.TimeoutExpired:
            proc.kill()


def test_babbler_recovers_an_arm_left_against_a_joint_limit(ros_graph):
    """The arm was left where tau_home runs it into a limit: the babbler resets it home and goes on."""
    from isl_ros.nodes.arm import ArmNode
    from isl_ros.nodes.babbler import BabblerNode
    arm = ros_graph.add(ArmNode, parameters={'robot': '2r', 'real_time_factor': 0.0})
    arm.sim.reset(np.array([3.0, 0.0]))        # from here zero torque swings it into q1 = +pi
    trig_learner(ros_graph)
    babbler = ros_graph.add(BabblerNode, parameters={
        'goals': [-2.2, 1.3, -2.0, 1.0], 'n_joints': 2, 'max_samples': 5, 'sst_samples': 10,
        'sst_torque_box': [20.0, 8.0], 'seed': 1})
    assert ros_graph.spin_until(lambda: babbler.q_home is not None, 30), (babbler.state, babbler.counts)
    assert babbler.counts['homed'] >= 1
    assert np.allclose(babbler.q_home, [-np.pi / 2, 0.0], atol=1e-3)
