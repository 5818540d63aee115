"""Symmetry discovery through the nodes: relation rows, the arm's step request, the learner's
augmentation, the discovery node on the 2R, bad relation messages, ``learn --symmetries``."""
import math

import numpy as np
import pytest
from std_msgs.msg import Float64MultiArray

from isl_ros import symmetry as sym
from isl_ros.symmetry import analytic
from isl_ros import wire
from isl_ros.nodes.learner import LearnerNode
from isl_ros.ros.params import ParameterError

from test_learning_nodes import Client

LIM = (np.full(2, -math.pi), np.full(2, math.pi))


def gravity(Q):
    return analytic.gravity_2r(Q, a=9.81, b=1.962)


# ---------------------------------------------------------------------------- rows
def test_relation_rows_round_trip_2r_and_3r():
    for rels, n in ((analytic.primary_relations_2r(False), 2),
                    (analytic.primary_relations_3r_hanging(False), 3)):
        lo, hi = -np.arange(1, n + 1, dtype=float), np.arange(1, n + 1, dtype=float)
        rows = sym.relations_to_rows(rels, lo, hi)
        assert rows.shape == (len(rels), (n + 2) ** 2)
        back, lo2, hi2 = sym.relations_from_rows(rows)
        assert np.array_equal(lo, lo2) and np.array_equal(hi, hi2)
        assert all(a.same_map(b, 1e-12) and b.exact and b.source == 'analytic' for a, b in zip(rels, back))
    assert sym.relations_from_rows(np.zeros((0, 16))) == ([], None, None)


@pytest.mark.parametrize('mutate, reason', [
    (lambda r: r.__setitem__((0, 0), 0.5), 'Upsilon'),                 # sign entry not +-1
    (lambda r: r.__setitem__((0, slice(2, 6)), [1, 1, 1, 1]), 'singular'),
    (lambda r: r.__setitem__((0, slice(0, 8)), [-1, -1, 1, 0, 0, 1, 0, 0]), 'identity map'),
    (lambda r: r.__setitem__((1, 0), -r[1, 0]) or r.__setitem__((1, 1), -r[1, 1])
     or r.__setitem__((1, slice(2, 8)), r[0, 2:8]), 'same map'),         # contradicting pair
    (lambda r: r.__setitem__((1, 8), -3.0), 'differ'),                 # limits differ between rows
])
def test_bad_relation_rows_are_refused_with_a_reason(mutate, reason):
    rows = sym.relations_to_rows(analytic.primary_relations_2r(False), *LIM)
    mutate(rows)
    with pytest.raises(ValueError, match=reason):
        sym.relations_from_rows(rows)
    with pytest.raises(ValueError, match='columns'):
        sym.relations_from_rows(np.zeros((1, 15)))


def test_augment_batch_gives_exact_partners():
    rng = np.random.default_rng(1)
    Q = rng.uniform(-3, 3, (20, 2))
    Qa, Ta, Wa = sym.augment_batch(Q, gravity(Q), np.full(20, 0.3), analytic.primary_relations_2r(), *LIM)
    assert len(Qa) == 20 * 7 and np.allclose(Wa, 0.3)
    assert np.abs(gravity(Qa) - Ta).max() < 1e-9


# ---------------------------------------------------------------------------- learner
def publish_relations(graph, rows):
    node = graph.node('relations_pub')
    pub = node.create_publisher(Float64MultiArray, wire.PRIMARY_RELATIONS, wire.LATCHED)
    pub.publish(wire.RELATIONS.encode(rows))
    return pub


def relations_of(msg):
    return wire.RELATIONS.decode(msg)[0]


def test_live_learner_teaches_partner_configurations(ros_graph):
    learner = ros_graph.add(LearnerNode, parameters={'learner': 'llm', 'n_joints': 2, 'checkpoint_period': 0.0,
                                                     'radius': 0.3, 'learning_rate': 1.0})
    c = Client(ros_graph)
    c.wait_connected()
    pub = publish_relations(ros_graph, sym.relations_to_rows(analytic.primary_relations_2r(False), *LIM))
    assert ros_graph.spin_until(lambda: len(learner.relations_obj) == 7, 10)
    q = np.array([[-1.2, 0.4]])
    tau = gravity(q)
    for _ in range(5):                       # the same sample a few times: the LLM converges to it
        c.send(q, tau)
    partners = sym.augment(q[0], tau[0], analytic.primary_relations_2r(False))[0][1:]
    pred = c.predict(partners, rid=3)
    assert learner.augmented_samples == 5 * 7
    ups_tau = np.array([np.asarray(r.upsilon) * tau[0] for r in analytic.primary_relations_2r(False)])
    assert np.abs(pred - ups_tau).max() < 0.05 * np.abs(tau).max()
    del pub


def test_trig_learner_with_relations_learns_from_fewer_samples(ros_graph):
    """Two samples + the 8 relations give the trig learner the whole 2R (it needs ~9 without)."""
    learner = ros_graph.add(LearnerNode, parameters={'learner': 'trig', 'n_joints': 2, 'checkpoint_period': 0.0})
    c = Client(ros_graph)
    c.wait_connected()
    publish_relations(ros_graph, sym.relations_to_rows(analytic.primary_relations_2r(False), *LIM))
    assert ros_graph.spin_until(lambda: len(learner.relations_obj) == 7, 10)
    Q = np.array([[-1.2, 0.4], [-0.5, -1.9]])
    c.send(Q, gravity(Q))
    grid = np.random.default_rng(0).uniform(-3, 3, (50, 2))
    err = np.abs(c.predict(grid, rid=4) - gravity(grid)).max()
    assert err < 1e-3, err


def test_bad_relation_messages_are_rejected_counted_and_learning_goes_on(ros_graph):
    learner = ros_graph.add(LearnerNode, parameters={'learner': 'trig', 'n_joints': 2, 'checkpoint_period': 0.0})
    c = Client(ros_graph)
    c.wait_connected()
    node = ros_graph.node('bad_pub')
    pub = node.create_publisher(Float64MultiArray, wire.PRIMARY_RELATIONS, wire.LATCHED)
    assert ros_graph.spin_until(lambda: pub.get_subscription_count() > 0, 10)
    good = sym.relations_to_rows(analytic.primary_relations_2r(False)[6:], *LIM)   # (pi - q1, -q2), -I
    singular = good.copy()
    singular[0, 2:6] = [1, 1, 1, 1]
    nan = good.copy()
    nan[0, 3] = float('nan')
    pub.publish(wire.RELATIONS.encode(good))
    assert ros_graph.spin_until(lambda: len(learner.relations_obj) == 1, 10)
    wrong_schema = wire.RELATIONS.encode(good)
    wrong_schema.layout.dim[0].label = 'isl_ros/wrong/v1'
    bads = (wrong_schema, wire.RELATIONS.encode(singular), wire.RELATIONS.encode(good[:, :15]),
            wire.RELATIONS.encode(nan))
    for k, bad in enumerate(bads, 1):       # latched, depth 1: one at a time
        pub.publish(bad)
        assert ros_graph.spin_until(lambda: learner.rejects.counts.get(wire.PRIMARY_RELATIONS, 0) == k, 10)
    assert len(learner.relations_obj) == 1, 'the last good relation set is kept'
    Q = np.array([[-1.0, 0.2]])
    c.send(Q, gravity(Q))
    c.predict(Q, rid=5)
    assert learner.samples_applied == 1 and learner.augmented_samples == 1


def test_trig_basis_mode_confines_the_coefficients_and_rejects_bad_relations(ros_graph, tmp_path):
    """relation_mode 'basis': exact relations shrink the trig basis (2 of 9 coefficients per joint on
    the 2R); a relation that is not exact, and one that contradicts the learned samples, are rejected,
    counted, and learning goes on with the rest.  The restricted model survives a restart."""
    path = str(tmp_path / 'model.npz')
    params = {'learner': 'trig', 'n_joints': 2, 'checkpoint_period': 0.0, 'relation_mode': 'basis',
              'model_path': path}
    learner = ros_graph.add(LearnerNode, parameters=params)
    c = Client(ros_graph)
    c.wait_connected()
    Q = np.array([[-1.2, 0.4], [-0.5, -1.9], [0.7, 2.2]])
    c.send(Q, gravity(Q))                                   # learned before any relation is known
    c.predict(Q[:1], rid=1)
    good = analytic.primary_relations_2r(False)
    wrong = sym.PrimaryRelation((1, -1), -np.eye(2), [math.pi, 0.0], exact=True)     # Upsilon flipped
    fuzzy = sym.PrimaryRelation((1, 1), [[0.9, 0.1], [0.0, 1.1]], [0.3, 0.0], exact=False)
    rows = sym.relations_to_rows(good[:6] + [wrong, fuzzy], *LIM)
    publish_relations(ros_graph, rows)
    assert ros_graph.spin_until(lambda: learner.relations_rejected == 2, 10)
    assert len(learner.basis_relations) == 6 and learner.model.n_free == [2, 2]
    assert learner.augmented_samples == 0, "'basis' does not augment"
    grid = np.random.default_rng(0).uniform(-3, 3, (50, 2))
    err = np.abs(c.predict(grid, rid=2) - gravity(grid)).max()
    assert err < 1e-6, f'three samples and the confined basis give the whole 2R: {err} Nm'
    assert learner.checkpoint()
    ros_graph.executor.remove_node(learner)
    ros_graph.nodes.remove(learner)
    learner.destroy_node()
    again = ros_graph.add(LearnerNode, parameters=params)
    assert again.model.restricted and again.model.n_free == [2, 2]
    assert np.abs(again.model.predict(grid) - gravity(grid)).max() < 1e-6


def test_basis_mode_needs_the_trig_learner(ros_graph):
    with pytest.raises(ParameterError, match="'relation_mode'"):
        ros_graph.add(LearnerNode, parameters={'learner': 'llm', 'relation_mode': 'basis'})
    with pytest.raises(ParameterError, match="'relation_mode'"):
        ros_graph.add(LearnerNode, parameters={'learner': 'trig', 'relation_mode': 'shrink'})


# ---------------------------------------------------------------------------- arm + discovery
def test_arm_step_request_applies_a_profile_and_reports_each_row(ros_graph):
    from isl_ros.nodes.arm import ArmNode
    arm = ros_graph.add(ArmNode, parameters={'robot': '2r', 'real_time_factor': 0.0})
    node = ros_graph.node('stepper')
    replies = []
    pub = node.create_publisher(Float64MultiArray, wire.ARM_STEP_REQUEST, wire.RELIABLE)
    node.create_subscription(Float64MultiArray, wire.ARM_SETTLED,
                             lambda m: replies.append(wire.SETTLED_REP.decode(m)[0]), wire.RELIABLE)
    assert ros_graph.spin_until(lambda: pub.get_subscription_count() > 0, 10)
    t0 = arm.sim.time
    rows = np.array([[7, 0.2, 3.0, 0.5], [8, 0.2, 3.0, 0.0], [9, 0.4, 0.0, 0.0]])
    pub.publish(wire.STEP_REQ.encode(rows))
    assert ros_graph.spin_until(lambda: replies, 10)
    r = replies[0]
    assert r[:, 0].tolist() == [7, 8, 9] and set(r[:, 1]) == {3}
    assert np.allclose(r[:, 3] - t0, [0.2, 0.4, 0.8], atol=1e-6)
    assert abs(r[0, 4] - (-math.pi / 2)) > 1e-3, 'the arm moved'
    pub.publish(wire.STEP_REQ.encode(np.array([[1, -1.0, 0.0, 0.0]])))      # negative duration
    assert ros_graph.spin_until(lambda: arm.rejects.counts.get(wire.ARM_STEP_REQUEST, 0) == 1, 10)
    # a torque that throws the arm against a limit: status 1, the rest not executed
    pub.publish(wire.STEP_REQ.encode(np.array([[20, 5.0, 30.0, 10.0], [21, 5.0, 30.0, 10.0]])))
    assert ros_graph.spin_until(lambda: len(replies) == 2, 10)
    assert replies[1][:, 1].tolist() == [1, 1]


def test_discovery_node_finds_the_physically_discoverable_2r_relation(ros_graph):
    from isl_ros.nodes.arm import ArmNode
    from isl_ros.nodes.symmetry_discovery import SymmetryDiscoveryNode
    ros_graph.add(ArmNode, parameters={'robot': '2r', 'real_time_factor': 0.0})
    sd = ros_graph.add(SymmetryDiscoveryNode, parameters={'n_targets': 12, 'sst_samples': 60,
                                                          'sst_torque_box': [12.0, 2.0]})
    assert ros_graph.spin_until(lambda: sd.state == 'done', 60), (sd.state, sd.counts)
    # a late subscriber still gets the latched set
    late = ros_graph.node('late')
    got, sst = [], []
    late.create_subscription(Float64MultiArray, wire.PRIMARY_RELATIONS, lambda m: got.append(relations_of(m)),
                             wire.LATCHED)
    late.create_subscription(Float64MultiArray, wire.SST, lambda m: sst.append(m), wire.LATCHED)
    assert ros_graph.spin_until(lambda: got and sst, 10)
    rels, lo, hi = sym.relations_from_rows(got[0])
    assert len(rels) == 1
    r = rels[0]
    assert r.upsilon == (-1, -1) and r.exact
    assert np.array_equal(r.A, -np.eye(2)) and np.allclose(r.d, [math.pi, 0])
    assert r.rms < 1e-3 and r.support >= 6
    assert sd.counts['settled'] > 20


def test_discovery_with_profiles_that_always_hit_limits_reports_and_publishes_nothing(ros_graph):
    from isl_ros.nodes.arm import ArmNode
    from isl_ros.nodes.symmetry_discovery import SymmetryDiscoveryNode
    ros_graph.add(ArmNode, parameters={'robot': '2r', 'real_time_factor': 0.0})
    sd = ros_graph.add(SymmetryDiscoveryNode, parameters={
        'n_targets': 4, 'sst_samples': 20, 'sst_torque_box': [12.0, 2.0], 'via_scale': 50.0,
        'p_n_min': 30, 'p_n_max': 30, 'step_duration': 0.5})
    assert ros_graph.spin_until(lambda: sd.state == 'done', 60), (sd.state, sd.counts)
    assert sd.published == [] and sd.reason
    assert sd.counts['joint_limit'] > 0


def test_learn_symmetries_in_process_smoke(tmp_path, monkeypatch):
    import json
    from conftest import fresh_domain_id
    monkeypatch.setenv('ROS_DOMAIN_ID', str(fresh_domain_id()))      # learn uses the environment's domain
    from isl_ros.tools import learn
    out = tmp_path / 'run'
    learn.main(['--robot', '2r', '--symmetries', '--in-process', '--max-samples', '40', '--mode',
                'direction_sampling', '--learner', 'trig', '--out', str(out), '--quiet', '--sst-samples', '30'])
    m = json.loads((out / 'metrics.json').read_text())
    info = m['run']['symmetries']
    assert info['source'].startswith('discovered') and info['count'] == 1
    assert int(m['run']['learner_status']['augmented_samples']) > 0


@pytest.mark.timeout(300)
def test_learn_symmetries_feedback_discovery_in_process(tmp_path, monkeypatch):
    import json
    from conftest import fresh_domain_id
    monkeypatch.setenv('ROS_DOMAIN_ID', str(fresh_domain_id()))      # learn uses the environment's domain
    from isl_ros.tools import learn
    out = tmp_path / 'run'
    learn.main(['--robot', '2r', '--symmetries', '--discovery', 'feedback', '--in-process', '--max-samples', '40',
                '--mode', 'direction_sampling', '--learner', 'trig', '--out', str(out), '--quiet',
                '--sst-samples', '30', '--param', 'symmetry_discovery.n_targets:=4',
                '--param', 'symmetry_discovery.feedback_starts:=5'])
    m = json.loads((out / 'metrics.json').read_text())
    info = m['run']['symmetries']
    assert 'feedback' in info['source'] and info['count'] == 7           # the whole analytic 2R group
    assert int(m['run']['learner_status']['augmented_samples']) > 0
    # every probe of the arm is counted: discovery's settles and PD holds apart from the samples, and the sum
    t, d = m['totals'], m['run']['symmetries']['discovery']
    assert t['learning_samples'] == m['samples'] == 40
    assert t['discovery']['settles'] > 0 and t['discovery']['holds'] > 0
    assert t['discovery']['settles'] == int(d['probe_settles']) and t['discovery']['holds'] == int(d['probe_holds'])
    assert t['discovery_probes'] == t['discovery']['settles'] + t['discovery']['holds'] + t['discovery']['steps']
    assert t['samples_and_probes'] == 40 + t['discovery_probes']
    assert f"| {t['samples_and_probes']} |" in (out / 'table.md').read_text()


@pytest.mark.parametrize('bcts', [True, False])
def test_babbler_explores_only_the_bcts_when_asked(ros_graph, bcts):
    """Direction Sampling with babbler.bcts: every target the babbler asks Ĝ for (of its replica of
    the learner) lies in the BCTS of the relations it received (without: the walk leaves it)."""
    from isl_ros.nodes.arm import ArmNode
    from isl_ros.nodes.babbler import BabblerNode
    ros_graph.add(ArmNode, parameters={'robot': '2r', 'real_time_factor': 0.0})
    ros_graph.add(LearnerNode, parameters={'learner': 'trig', 'n_joints': 2, 'checkpoint_period': 0.0})
    targets = []
    ref = [-1.4, -0.5]
    publish_relations(ros_graph, sym.relations_to_rows(analytic.primary_relations_2r(False), *LIM))
    babbler = ros_graph.add(BabblerNode, parameters={
        'mode': 'direction_sampling', 'n_joints': 2, 'max_samples': 200, 'sst_samples': 20,
        'sst_torque_box': [20.0, 8.0], 'seed': 2, 'epsilon': 0.2, 'bcts': bcts, 'bcts_reference': ref})
    predict = babbler.replica.predict
    babbler.replica.predict = lambda q: (targets.append(np.array(q)), predict(q))[1]
    assert ros_graph.spin_until(lambda: babbler.state == 'done', 120), babbler.counts
    region = sym.BCTS(analytic.primary_relations_2r(False), reference=ref)
    T = np.array(targets[-150:])                       # babbling-phase targets
    inside = region.contains(T).mean()
    if bcts:
        assert babbler.bcts is not None and babbler.bcts.order == 8
        assert inside == 1.0, inside
    else:
        assert inside < 0.9, inside


def test_goal_babbling_with_bcts_babbles_towards_the_goals_representatives(ros_graph):
    from isl_ros.nodes.arm import ArmNode
    from isl_ros.nodes.babbler import BabblerNode
    ros_graph.add(ArmNode, parameters={'robot': '2r', 'real_time_factor': 0.0})
    ros_graph.add(LearnerNode, parameters={'learner': 'trig', 'n_joints': 2, 'checkpoint_period': 0.0})
    ref = [-1.4, -0.5]
    region = sym.BCTS(analytic.primary_relations_2r(False), reference=ref)
    goals = np.array([[-1.5, -0.5], [-1.0, -1.0], [1.6, -0.3], [-1.6 + math.pi, -0.3]])   # two outside
    assert region.contains(goals).tolist() == [True, True, False, False]
    publish_relations(ros_graph, sym.relations_to_rows(analytic.primary_relations_2r(False), *LIM))
    babbler = ros_graph.add(BabblerNode, parameters={
        'goals': goals.ravel().tolist(), 'n_joints': 2, 'max_samples': 30, 'sst_samples': 10,
        'sst_torque_box': [20.0, 8.0], 'seed': 1, 'bcts': True, 'bcts_reference': ref})
    assert ros_graph.spin_until(lambda: babbler.state == 'done', 120), babbler.counts
    G = babbler.scheme.goals
    assert region.contains(G).all()
    np.testing.assert_allclose(np.sort(G, axis=0), np.sort(region.canonical(goals), axis=0), atol=1e-9)


def test_babbler_bcts_rejects_bad_relation_messages_and_keeps_exploring_everywhere(ros_graph):
    from isl_ros.nodes.babbler import BabblerNode
    babbler = ros_graph.add(BabblerNode, parameters={'goals': [0.1, 0.2], 'n_joints': 2, 'bcts': True})
    good = sym.relations_to_rows(analytic.primary_relations_2r(False), *LIM)
    bad = good.copy()
    bad[0, 0] = 0.5                                       # Upsilon entry not +-1
    pub = publish_relations(ros_graph, bad)
    assert ros_graph.spin_until(lambda: babbler.rejects.counts.get(wire.PRIMARY_RELATIONS, 0) == 1, 10)
    assert babbler.bcts is None and babbler._relations is None, 'nothing half-applied'
    pub.publish(wire.RELATIONS.encode(good))
    assert ros_graph.spin_until(lambda: babbler._relations is not None and len(babbler._relations) == 7, 10)
    assert babbler.bcts is None, 'the BCTS is built once q_home is known (after homing)'


@pytest.mark.timeout(300)
def test_feedback_discovery_finds_the_whole_analytic_2r_group(ros_graph):
    """method=feedback: Newton on PD holds finds the unstable partners too -> all 8 analytic relations."""
    from isl_ros.nodes.arm import ArmNode
    from isl_ros.nodes.symmetry_discovery import SymmetryDiscoveryNode
    arm = ros_graph.add(ArmNode, parameters={'robot': '2r', 'real_time_factor': 0.0})
    sd = ros_graph.add(SymmetryDiscoveryNode, parameters={
        'method': 'feedback', 'n_targets': 4, 'sst_samples': 30, 'sst_torque_box': [12.0, 2.0],
        'feedback_starts': 5})
    assert ros_graph.spin_until(lambda: sd.state == 'done', 240), (sd.state, sd.counts)
    got = []
    late = ros_graph.node('late_fb')
    late.create_subscription(Float64MultiArray, wire.PRIMARY_RELATIONS, lambda m: got.append(relations_of(m)),
                             wire.LATCHED)
    assert ros_graph.spin_until(lambda: got, 10)
    rels, lo, hi = sym.relations_from_rows(got[0])
    expected = analytic.primary_relations_2r(include_identity=False)
    assert len(rels) == len(expected) == 7, [(r.upsilon, r.A.tolist(), r.d.tolist()) for r in rels]
    for a in expected:
        assert any(r.upsilon == a.upsilon and r.same_map(a) for r in rels), a
    assert sd.counts['holds'] > 0 and sd.sd.counts['converged'] > 0
    q, qd = arm.sim.state()              # the arm is left at home, at rest, for whoever comes next
    assert np.allclose(q, sd.q_home, atol=1e-3) and np.all(np.abs(qd) < 1e-3), (q, qd)
    # every hold is a measured static pair and never a joint-limit sample
    assert all(np.all(np.abs(q) < math.pi) for q, _ in sd.sd.static_samples)


def test_feedback_discovery_bad_limits_stop_the_node_idle(ros_graph):
    from isl_ros.nodes.arm import ArmNode
    from isl_ros.nodes.symmetry_discovery import SymmetryDiscoveryNode
    with pytest.raises(ParameterError, match="'method'"):
        ros_graph.add(SymmetryDiscoveryNode, parameters={'method': 'magic'})
    ros_graph.add(ArmNode, parameters={'robot': '2r', 'real_time_factor': 0.0})
    sd = ros_graph.add(SymmetryDiscoveryNode, parameters={
        'method': 'feedback', 'joint_lower': [1.0, 1.0, 1.0], 'sst_samples': 10})
    assert ros_graph.spin_until(lambda: sd.state == 'error', 20), sd.state
    assert 'joint_lower' in sd.reason


def test_discovery_gives_up_on_an_arm_that_rejects_its_holds_and_publishes_an_empty_set(ros_graph):
    """Joint limits wider than the arm's: the arm rejects every hold; discovery gives up, learning can go on."""
    from isl_ros.nodes.arm import ArmNode
    from isl_ros.nodes.symmetry_discovery import SymmetryDiscoveryNode
    arm = ros_graph.add(ArmNode, parameters={'robot': '2r', 'real_time_factor': 0.0})
    sd = ros_graph.add(SymmetryDiscoveryNode, parameters={
        'method': 'feedback', 'n_targets': 2, 'sst_samples': 10, 'sst_torque_box': [12.0, 2.0],
        'joint_lower': [-4.0], 'joint_upper': [4.0], 'reply_timeout': 0.3, 'max_resends': 2})
    got = []
    late = ros_graph.node('late_gu')
    late.create_subscription(Float64MultiArray, wire.PRIMARY_RELATIONS, lambda m: got.append(relations_of(m)),
                             wire.LATCHED)
    assert ros_graph.spin_until(lambda: sd.state == 'error' and got, 60), (sd.state, sd.counts)
    assert got[0].shape[0] == 0 and 'joint_lower' in sd.reason
    assert sd.arm.counters['resends'] == 2
    assert arm.rejects.total > 0                    # the arm said why, on its side
