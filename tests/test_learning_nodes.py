"""Learner and babbler nodes: contracts, bad input, resume after a kill, a live graph."""
import os

import numpy as np
import pytest
from sensor_msgs.msg import JointState
from std_msgs.msg import Float64MultiArray

from isl_ros import wire
from isl_ros.nodes.learner import LearnerNode
from isl_ros.ros.params import ParameterError


def closed_form_2r(Q):
    """A smooth stand-in 'gravity' for learner-only tests (no simulator needed)."""
    Q = np.atleast_2d(Q)
    return np.column_stack([6.0 * np.cos(Q[:, 0]) + 1.5 * np.cos(Q[:, 0] + Q[:, 1]),
                            1.5 * np.cos(Q[:, 0] + Q[:, 1])])


class Client:
    """Publishes samples/requests to the learner and collects its replies."""

    def __init__(self, graph, name='client'):
        self.graph = graph
        self.node = graph.node(name)
        self.source = wire.source_id(self.node.get_fully_qualified_name())
        self.replies = []
        self.learned = []
        self.pub_samples = self.node.create_publisher(Float64MultiArray, wire.SAMPLES, wire.RELIABLE)
        self.pub_req = self.node.create_publisher(Float64MultiArray, wire.PREDICT_REQUEST, wire.RELIABLE)
        self.pub_js = self.node.create_publisher(JointState, wire.JOINT_STATES, wire.STATE)
        self.node.create_subscription(Float64MultiArray, wire.PREDICT_REPLY,
                                      lambda m: self.replies.append(wire.PREDICT_REP.decode(m)[0]), wire.RELIABLE)
        self.node.create_subscription(JointState, wire.LEARNED_TORQUE, self.learned.append, wire.STATE)
        self.seq = 0

    def wait_connected(self):
        assert self.graph.spin_until(lambda: self.pub_samples.get_subscription_count() > 0
                                     and self.pub_req.get_subscription_count() > 0
                                     and len(self.node.get_subscriptions_info_by_topic(wire.PREDICT_REPLY)) > 0
                                     and self.node.count_publishers(wire.PREDICT_REPLY) > 0, 10)

    def sample_rows(self, Q, T, w=None):
        Q = np.atleast_2d(Q)
        seq = self.seq + 1 + np.arange(len(Q))
        self.seq += len(Q)
        return wire.SAMPLE.pack(Q.shape[1], source=self.source, seq=seq, w=np.ones(len(Q)) if w is None else w,
                                tau=T, q=Q)

    def send(self, Q, T, w=None):
        self.pub_samples.publish(wire.SAMPLE.encode(self.sample_rows(Q, T, w)))

    def predict(self, Q, rid=1, after=None):
        Q = np.atleast_2d(Q)
        after = self.seq if after is None else after
        n0 = len(self.replies)
        rows = wire.PREDICT_REQ.pack(Q.shape[1], id=rid, source=self.source, after_seq=after, q=Q)
        self.pub_req.publish(wire.PREDICT_REQ.encode(rows))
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


def test_learner_tracks_sequences_per_source_gaps_and_restarts(ros_graph, tmp_path):
    """Two sample sources: seq counts per source; a jump is a gap, a seq that starts again at 1 is a
    restarted source (not a gap); a request waits for the sample of the source it names; the
    checkpoint keeps every source's last seq."""
    path = str(tmp_path / 'model.npz')
    learner = trig_learner(ros_graph, model_path=path)
    a, b = Client(ros_graph, 'source_a'), Client(ros_graph, 'source_b')
    a.wait_connected()
    b.wait_connected()
    Q = np.random.default_rng(5).uniform(-1, 1, (12, 2))
    a.send(Q[:5], closed_form_2r(Q[:5]))
    b.send(Q[5:8], closed_form_2r(Q[5:8]))
    b.predict(Q[:1], rid=1)                     # waits for b's seq 3, whatever a sent
    assert ros_graph.spin_until(lambda: learner.samples_applied == 8, 10)
    a.seq += 1                                  # a's seq 6 is lost on the way
    a.send(Q[8:9], closed_form_2r(Q[8:9]))
    b.seq = 0                                   # b restarts: its seq begins at 1 again
    b.send(Q[9:11], closed_form_2r(Q[9:11]))
    a.predict(Q[:1], rid=2)
    b.predict(Q[:1], rid=3)
    st_a, st_b = learner.sources[a.source], learner.sources[b.source]
    assert (st_a['last_seq'], st_a['gaps'], st_a['restarts']) == (7, 1, 0)
    assert (st_b['last_seq'], st_b['gaps'], st_b['restarts']) == (2, 0, 1)
    assert learner.sequence_gaps == 1 and learner.samples_applied == 11
    assert learner.checkpoint()
    again = LearnerNode(context=ros_graph.context, node_name='learner_again', parameter_overrides=[
        rclpy_param('learner', 'trig'), rclpy_param('model_path', path), rclpy_param('checkpoint_period', 0.0)])
    try:
        assert again.sources == learner.sources
    finally:
        again.destroy_node()


def rclpy_param(name, value):
    from rclpy.parameter import Parameter
    return Parameter(name, value=value)


def test_learner_rejects_malformed_samples_and_keeps_its_state(ros_graph):
    learner = trig_learner(ros_graph)
    c = Client(ros_graph)
    c.wait_connected()
    Q = np.random.default_rng(1).uniform(-1, 1, (20, 2))
    c.send(Q, closed_form_2r(Q))
    ref = c.predict(Q[:3], rid=1)
    src = c.source
    bad = [
        wire.SAMPLE.encode([[src, 99, 1.0, 1.0, np.nan, 0.1, 0.2]]),          # NaN
        wire.SAMPLE.encode([[src, 99, -1.0, 1.0, 1.0, 0.1, 0.2]]),            # negative weight
        wire.SAMPLE.encode([[src, 99, 1.0, 1.0, 1.0, 1.0, 0.1, 0.2, 0.3]]),   # 3 joints
        wire.SAMPLE.encode([[99, 1.0, 1.0, 1.0, 0.1, 0.2]]),                  # the v1 layout (no source)
        wire.SST_TABLE.encode([[99, 1.0, 1.0, 1.0, 0.1, 0.2, 0.3]]),          # wrong schema
        Float64MultiArray(data=[1.0, 2.0, 3.0]),                               # no layout
    ]
    for m in bad:
        c.pub_samples.publish(m)
    assert ros_graph.spin_until(lambda: learner.rejects.counts.get(wire.SAMPLES, 0) == len(bad), 10)
    assert learner.samples_applied == 20
    assert np.array_equal(c.predict(Q[:3], rid=2), ref)
    c.pub_req.publish(wire.PREDICT_REQ.encode([[5, src, -1, np.inf, 0.0]]))
    assert ros_graph.spin_until(lambda: learner.rejects.counts.get(wire.PREDICT_REQUEST, 0) == 1, 10)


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
    assert learner2.samples_applied == 25 and learner2.sources[c.source]['last_seq'] == 25
    c.replies.clear()
    assert np.allclose(c.predict(Q[:4], rid=2), ref)
    # learning goes on from there: the next sample is seq 26, no gap is reported
    c.send(Q[:1], closed_form_2r(Q[:1]))
    assert ros_graph.spin_until(lambda: learner2.samples_applied == 26, 10)
    assert learner2.sequence_gaps == 0
    learner.destroy_node()


def _bad_model_file(path, what):
    """A model file that must not be resumed: corrupt, truncated, foreign, a future version, another robot."""
    import io
    import json
    import zipfile
    from isl_ros.learners import make_learner
    good = make_learner('trig', 2)
    good.partial_fit([[0.1, 0.2]], [[1.0, 2.0]])
    if what == 'other_robot':
        good.save(str(path), meta={'robot': '3r', 'joint_names': ['x', 'y']})
        return
    good.save(str(path), meta={'robot': '2r'})
    data = path.read_bytes()
    if what == 'corrupt':
        path.write_bytes(b'not a model')
    elif what == 'truncated':
        path.write_bytes(data[:len(data) // 2])
    elif what == 'foreign':                      # an npz, but not a learner file
        buf = io.BytesIO()
        np.savez(buf, weights=np.zeros(3))
        path.write_bytes(buf.getvalue())
    elif what == 'future_version':
        with zipfile.ZipFile(io.BytesIO(data)) as z:
            entries = {n: z.read(n) for n in z.namelist()}
        header = json.loads(str(np.load(io.BytesIO(entries['header.npy']))))
        header['version'] = 2
        buf = io.BytesIO()
        np.save(buf, np.array(json.dumps(header)))
        entries['header.npy'] = buf.getvalue()
        out = io.BytesIO()
        with zipfile.ZipFile(out, 'w') as z:
            for n, b in entries.items():
                z.writestr(n, b)
        path.write_bytes(out.getvalue())


BAD_MODELS = {'corrupt': 'not a readable learner file', 'truncated': 'not a readable learner file',
              'foreign': 'not a learner file', 'future_version': 'format version 2 is not supported',
              'other_robot': "model is for robot '3r'"}


@pytest.mark.parametrize('what', sorted(BAD_MODELS))
def test_an_unusable_model_file_stops_the_learner_naming_it_and_changes_nothing(ros_graph, tmp_path, what):
    path = tmp_path / 'model.npz'
    _bad_model_file(path, what)
    before = path.read_bytes()
    with pytest.raises(ParameterError, match="parameter 'model_path'") as info:
        trig_learner(ros_graph, model_path=str(path), robot='2r')
    assert str(path) in str(info.value) and BAD_MODELS[what] in str(info.value) and 'start_fresh' in str(info.value)
    assert path.read_bytes() == before and os.listdir(tmp_path) == ['model.npz'], 'never a silent fallback'


@pytest.mark.parametrize('what', ['corrupt', 'other_robot'])
def test_start_fresh_moves_an_unusable_model_aside_and_starts_from_scratch(ros_graph, tmp_path, what):
    path = tmp_path / 'model.npz'
    _bad_model_file(path, what)
    learner = trig_learner(ros_graph, model_path=str(path), robot='2r', start_fresh=True)
    assert learner.load_error
    assert learner.samples_applied == 0
    aside = [p for p in os.listdir(tmp_path) if p.startswith('model.npz.rejected-')]
    assert len(aside) == 1, 'the bad file is kept for the user'
    c = Client(ros_graph)
    c.wait_connected()
    assert np.allclose(c.predict([[0.1, 0.2]], rid=3, after=-1), 0.0), 'still answering'


def test_bad_model_file_exits_with_code_2_naming_it(tmp_path):
    import subprocess
    import sys
    from conftest import fresh_domain_id
    path = tmp_path / 'model.npz'
    _bad_model_file(path, 'truncated')
    env = dict(os.environ, ROS_DOMAIN_ID=str(fresh_domain_id()))
    r = subprocess.run([sys.executable, '-m', 'isl_ros.nodes.learner', '--ros-args', '-p', f'model_path:={path}'],
                       env=env, capture_output=True, text=True, timeout=60)
    assert r.returncode == 2 and "parameter 'model_path'" in r.stderr and str(path) in r.stderr, r.stderr[-500:]


@pytest.mark.parametrize('node, name, value', [
    ('learner', 'learner', 'gp'), ('learner', 'radius', -1.0), ('learner', 'forgetting', 2.0),
    ('babbler', 'mode', 'random'), ('babbler', 'goals', [0.1, 0.2, 0.3]), ('babbler', 'L', 0),
    ('babbler', 'sst_torque_box', [-1.0]), ('learner', 'local_fit', 'newton'), ('learner', 'rls_prior', 0.0),
    ('babbler', 'sst_margin', -0.5), ('babbler', 'tau_home', [1.0, 2.0, 3.0]), ('learner', 'tau_home', [1.0, 2.0, 3.0]),
    ('babbler', 'lower', [0.0, 0.0, 0.0]), ('babbler', 'samples_per_message', 0),
    ('babbler', 'samples_max_delay', -0.1),
])
def test_bad_parameters_stop_the_node_naming_the_parameter(ros_graph, node, name, value):
    from isl_ros.nodes.babbler import BabblerNode
    cls = LearnerNode if node == 'learner' else BabblerNode
    params = {name: value}
    if node == 'learner' and name == 'tau_home':
        params['n_joints'] = 2            # n known at start: a per-joint size is checked there
    if node == 'babbler':
        params.setdefault('n_joints', 2)
        if name != 'goals':
            params['goals'] = [0.1, 0.2, 0.3, 0.4]
    with pytest.raises(ParameterError, match=f"'{name}'"):
        ros_graph.add(cls, parameters=params)


def test_per_joint_size_found_wrong_at_run_time_idles_the_learner_in_error(ros_graph):
    """n unknown at start: a tau_home that fits neither 1 nor n is logged, the node idles in state error."""
    learner = ros_graph.add(LearnerNode, parameters={'learner': 'trig', 'tau_home': [1.0, 2.0, 3.0],
                                                     'checkpoint_period': 0.0})
    c = Client(ros_graph)
    c.wait_connected()
    Q = np.zeros((2, 2))
    c.send(Q, closed_form_2r(Q))
    assert ros_graph.spin_until(lambda: learner.rejects.counts.get(wire.SAMPLES, 0) == 1, 10)
    assert learner.state == 'error' and "'tau_home'" in learner.error
    assert learner.model is None and learner.samples_applied == 0


def test_parameter_descriptors_show_ranges_and_choices(ros_graph):
    learner = trig_learner(ros_graph)
    d = {x.name: x for x in learner.describe_parameters(['radius', 'forgetting', 'learner', 'tau_home'])}
    assert d['radius'].floating_point_range[0].from_value == 0.0 and '0 = the published' in d['radius'].description
    assert d['forgetting'].floating_point_range[0].to_value == 1.0
    assert 'one of: llm, trig' in d['learner'].additional_constraints
    assert 'one per joint' in d['tau_home'].additional_constraints


def test_nodes_started_by_hand_use_the_published_runs_defaults_of_their_robot(ros_graph):
    """Issue 11: the parameters the published runs need are the defaults for that robot.  A learner
    and a babbler started without them (robot given, or '' = 2r) learn as ``learn --robot R`` does
    (isl_ros/defaults.py: the exact local fit, the robot's radius; the SST exploration's size);
    explicit values are kept.  Before, a hand-started learner took the gradient step (Eq. 4) and
    radius 0.05 on every robot, and the babbler explored 300 torques."""
    from isl_ros import defaults
    from isl_ros.nodes.babbler import BabblerNode
    for i, (robot, n) in enumerate((('', 2), ('3r', 3), ('4r', 4))):
        m = ros_graph.add(LearnerNode, name=f'learner{i}', parameters={'robot': robot, 'n_joints': n,
                                                                      'checkpoint_period': 0.0}).model
        want = defaults.llm_hyper(robot or '2r')
        assert (m.local_fit, m.radius, m.sigma) == ('rls', want['radius'], want['sigma']), robot
        b = ros_graph.add(BabblerNode, name=f'babbler{i}', parameters={'robot': robot, 'n_joints': n})
        b.tau_home = np.zeros(n)
        b._start_sst()                       # the learner's kind unknown yet: the LLM's number
        assert b.sst_target == defaults.sst_samples(robot or '2r') == {'': 200, '3r': 1000, '4r': 1000}[robot]
    m = ros_graph.add(LearnerNode, name='learner_x', parameters={
        'robot': '3r', 'n_joints': 3, 'radius': 0.2, 'local_fit': 'gradient', 'checkpoint_period': 0.0}).model
    assert (m.local_fit, m.radius, m.sigma) == ('gradient', 0.2, 0.1)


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


def test_two_namespaced_graphs_in_one_process_never_cross_talk(ros_graph):
    """arm + learner + babbler in /arm1 and in /arm2 on one executor: relative names keep them apart."""
    from isl_ros.nodes.arm import ArmNode
    from isl_ros.nodes.babbler import BabblerNode
    from isl_ros.ros.graph import published_by, subscribed_by
    graphs = {}
    for ns, seed in (('/arm1', 1), ('/arm2', 2)):
        arm = ros_graph.add(ArmNode, parameters={'robot': '2r', 'real_time_factor': 0.0}, namespace=ns)
        learner = ros_graph.add(LearnerNode, parameters={'learner': 'trig', 'n_joints': 2, 'checkpoint_period': 0.0},
                                namespace=ns)
        babbler = ros_graph.add(BabblerNode, namespace=ns, parameters={
            'mode': 'direction_sampling', 'n_joints': 2, 'max_samples': 25, 'sst_samples': 10,
            'sst_torque_box': [20.0, 8.0], 'seed': seed})
        graphs[ns] = (arm, learner, babbler)
    assert ros_graph.spin_until(lambda: all(b.state == 'done' for _, _, b in graphs.values()), 120), \
        {ns: (b.state, b.counts) for ns, (_, _, b) in graphs.items()}
    for ns, (arm, learner, babbler) in graphs.items():
        assert ros_graph.spin_until(lambda: learner.samples_applied == babbler.counts['samples'], 10)
        assert set(learner.sources) == {wire.source_id(f'{ns}/babbler')}, (ns, learner.sources)
        assert babbler.arm.counters['resends'] == 0 and babbler.replica.others == 0
        assert arm.settle_requests == babbler.counts['settles'], (ns, arm.settle_requests, babbler.counts)
        assert arm.resolve_topic_name(wire.JOINT_STATES) == f'{ns}/joint_states'
        assert published_by(learner, wire.LEARNED_TORQUE, 'learner')
        assert subscribed_by(arm, wire.EFFORT_COMMANDS, 'arm')
    # a command on /arm1's effort topic reaches /arm1's arm only
    node = ros_graph.node('commander')
    pub = node.create_publisher(Float64MultiArray, '/arm1/' + wire.EFFORT_COMMANDS, wire.STATE)
    arm1, arm2 = graphs['/arm1'][0], graphs['/arm2'][0]
    assert ros_graph.spin_until(lambda: pub.get_subscription_count() == 1, 10)
    pub.publish(Float64MultiArray(data=[0.0, 0.0]))
    assert ros_graph.spin_until(lambda: arm1.cmd_received == 1, 10)
    ros_graph.spin_for(0.2)
    assert arm2.cmd_received == 0
