"""Samples flow one way (arm → babbler → learner → model): live graphs on one executor.

The babbler predicts from its replica of the learner and sends no prediction request; after
a run the replica and the learner hold the same model, with primary relations (augment and
the trig basis), after a resume, and for a fleet (two arms, one learner) up to sample order.
"""
import numpy as np
from std_msgs.msg import Float64MultiArray

from isl_ros import symmetry as sym
from isl_ros import wire
from isl_ros.nodes.arm import ArmNode
from isl_ros.nodes.babbler import BabblerNode
from isl_ros.nodes.learner import LearnerNode
from isl_ros.ros.graph import published_by
from isl_ros.symmetry import analytic

GOALS = [-2.2, 1.3, -2.0, 1.0, -2.4, 1.5, -1.8, 0.6]
LIM = (np.full(2, -np.pi), np.full(2, np.pi))
Q_CHECK = np.random.default_rng(5).uniform(-np.pi, np.pi, (60, 2))


def babbler_params(**extra):
    p = {'goals': GOALS, 'n_joints': 2, 'max_samples': 80, 'sst_samples': 20, 'sst_torque_box': [20.0, 8.0], 'seed': 1}
    p.update(extra)
    return p


def publish_relations(graph):
    node = graph.node('relations')
    pub = node.create_publisher(Float64MultiArray, wire.PRIMARY_RELATIONS, wire.LATCHED)
    pub.publish(wire.RELATIONS.encode(sym.relations_to_rows(analytic.primary_relations_2r(False), *LIM), 2))
    return pub


def run_to_the_end(graph, learner, babblers, timeout=120):
    before = learner.samples_applied
    assert graph.spin_until(lambda: all(b.state == 'done' for b in babblers), timeout), \
        [(b.state, b.counts) for b in babblers]
    total = before + sum(b.counts['samples'] for b in babblers)
    assert graph.spin_until(lambda: learner.samples_applied == total, 10)
    graph.spin_for(0.2)


def assert_same_model(replica, learner):
    a, b = replica.core.model, learner.model
    for k, v in b._arrays().items():
        assert np.array_equal(a._arrays()[k], v), k
    assert np.array_equal(a.predict(Q_CHECK), b.predict(Q_CHECK))
    assert replica.core.sources == learner.sources and replica.core.relations == learner.relations


def test_the_babbler_predicts_from_its_replica_and_ends_with_the_learners_model(ros_graph):
    """LLM (local_fit rls) with the 2R's relations (augment): no prediction request is sent, the
    replica checks itself against every model of the learner it can, and the two end equal."""
    ros_graph.add(ArmNode, parameters={'robot': '2r', 'real_time_factor': 0.0})
    publish_relations(ros_graph)
    learner = ros_graph.add(LearnerNode, parameters={'learner': 'llm', 'n_joints': 2, 'checkpoint_period': 0.0,
                                                     'local_fit': 'rls', 'radius': 0.1, 'model_period': 0.2})
    spy = ros_graph.node('spy')
    requests = []
    spy.create_subscription(Float64MultiArray, wire.PREDICT_REQUEST, requests.append, wire.RELIABLE)
    babbler = ros_graph.add(BabblerNode, parameters=babbler_params(max_samples=150))
    run_to_the_end(ros_graph, learner, [babbler])
    assert requests == [] and not published_by(spy, wire.PREDICT_REQUEST, 'babbler')
    assert learner.augmented_samples > 0 and len(learner.relations) == 7
    assert_same_model(babbler.replica, learner)
    r = babbler.replica
    assert r.checks >= 2 and r.max_diff == 0.0, (r.checks, r.max_diff)
    assert r.samples_applied == learner.samples_applied == 150


def test_trig_basis_and_a_resumed_run_end_with_the_learners_model(ros_graph, tmp_path):
    """relation_mode basis (trig): equal after a run; then the graph restarts, the learner
    resumes its checkpoint (relations, basis, SST), the new babbler's replica starts from it,
    and after the second run they are equal again."""
    from conftest import RosGraph, fresh_domain_id
    path = str(tmp_path / 'model.npz')
    params = {'learner': 'trig', 'n_joints': 2, 'checkpoint_period': 0.0, 'relation_mode': 'basis',
              'model_path': path, 'model_period': 0.2}
    first = RosGraph(fresh_domain_id())
    try:
        first.add(ArmNode, parameters={'robot': '2r', 'real_time_factor': 0.0})
        publish_relations(first)
        learner = first.add(LearnerNode, parameters=params)
        babbler = first.add(BabblerNode, parameters=babbler_params(max_samples=40))
        run_to_the_end(first, learner, [babbler])
        assert learner.model.restricted and len(learner.core.basis_rows) == 7
        assert_same_model(babbler.replica, learner)
    finally:
        first.close()                                # the learner checkpoints when it goes
    ros_graph.add(ArmNode, parameters={'robot': '2r', 'real_time_factor': 0.0})
    learner = ros_graph.add(LearnerNode, parameters=params)
    assert learner.samples_applied == 40 and learner.model.restricted
    babbler = ros_graph.add(BabblerNode, parameters=babbler_params(max_samples=40, seed=2))
    run_to_the_end(ros_graph, learner, [babbler])
    assert babbler.counts['sst_valid'] == 0, 'the SST came from the resumed learner'
    assert learner.samples_applied == 40 + 40
    src = learner.sources[wire.source_id('/babbler')]
    assert src['restarts'] == 1 and src['last_seq'] == 40
    assert_same_model(babbler.replica, learner)
    assert babbler.replica.core.basis_rows == learner.core.basis_rows


def test_fleet_two_arms_one_learner_each_replica_learns_the_other_arms_samples(ros_graph):
    """Two arms with their babblers in /arm1 and /arm2 send samples to one learner (isl/samples and
    isl/model remapped to the shared names).  Each replica learns its own samples at once and the
    other arm's as they arrive, so all three copies learn the same samples, in different orders:
    trig (least squares) ends equal up to rounding."""
    shared = ['--ros-args', '-r', f'{wire.SAMPLES}:=/{wire.SAMPLES}', '-r', f'{wire.LEARNED_MODEL}:=/{wire.LEARNED_MODEL}']
    learner = ros_graph.add(LearnerNode, parameters={'learner': 'trig', 'n_joints': 2, 'checkpoint_period': 0.0,
                                                     'model_period': 0.2})
    babblers = []
    for ns, seed in (('/arm1', 1), ('/arm2', 2)):
        ros_graph.add(ArmNode, namespace=ns, parameters={'robot': '2r', 'real_time_factor': 0.0})
        babblers.append(ros_graph.add(BabblerNode, namespace=ns, cli_args=shared, parameters=babbler_params(
            mode='direction_sampling', max_samples=60, seed=seed)))
    run_to_the_end(ros_graph, learner, babblers)
    assert set(learner.sources) == {wire.source_id(f'{ns}/babbler') for ns in ('/arm1', '/arm2')}
    for me, other in ((babblers[0], babblers[1]), (babblers[1], babblers[0])):
        assert ros_graph.spin_until(lambda: me.replica.samples_applied == learner.samples_applied == 120, 5)
        r = me.replica
        assert r.others == other.counts['samples'] == 60 and r.core.sources == learner.sources
        diff = np.abs(r.core.model.predict(Q_CHECK) - learner.model.predict(Q_CHECK)).max()
        assert diff < 1e-9, diff


def test_a_babbler_without_peer_samples_takes_another_sources_samples_from_the_model(ros_graph):
    """peer_samples:=false (what learn sets for one arm): the babbler does not subscribe
    isl/samples; samples of another source (here a second publisher) reach its replica with the
    learner's next model, and the two end with the same model."""
    ros_graph.add(ArmNode, parameters={'robot': '2r', 'real_time_factor': 0.0})
    learner = ros_graph.add(LearnerNode, parameters={'learner': 'trig', 'n_joints': 2, 'checkpoint_period': 0.0,
                                                     'model_period': 0.2})
    babbler = ros_graph.add(BabblerNode, parameters=babbler_params(max_samples=120, peer_samples=False))
    other = ros_graph.node('other_source')
    pub = other.create_publisher(Float64MultiArray, wire.SAMPLES, wire.RELIABLE)
    assert ros_graph.spin_until(lambda: babbler.counts['samples'] >= 40, 120), babbler.state
    assert not any(babbler.get_fully_qualified_name() == i.node_namespace.rstrip('/') + '/' + i.node_name
                   for i in babbler.get_subscriptions_info_by_topic('/' + wire.SAMPLES))
    rng = np.random.default_rng(2)
    q = rng.uniform(-2.5, -0.5, (5, 2))
    rows = wire.SAMPLE.pack(2, source=wire.source_id('/other_source'), seq=np.arange(1, 6), w=1.0,
                            tau=rng.uniform(-5, 5, (5, 2)), q=q)
    pub.publish(wire.SAMPLE.encode(rows, 2))
    assert ros_graph.spin_until(lambda: babbler.state == 'done', 120), (babbler.state, babbler.counts)
    assert ros_graph.spin_until(lambda: learner.samples_applied == 125, 10), learner.samples_applied
    assert ros_graph.spin_until(lambda: babbler.replica.samples_applied == 125 and not babbler.replica.buffer, 10), \
        (babbler.replica.samples_applied, len(babbler.replica.buffer))
    assert babbler.replica.syncs >= 2 and babbler.replica.others == 0
    assert_same_model(babbler.replica, learner)


def test_samples_go_out_several_to_a_message_each_ending_at_a_multiple_and_none_is_lost(ros_graph):
    """samples_per_message 8: every message but a late one (samples_max_delay) or the last ends at a
    seq that is a multiple of 8, the seqs run 1, 2, 3, ... without a gap, and the learner has them all."""
    ros_graph.add(ArmNode, parameters={'robot': '2r', 'real_time_factor': 0.0})
    learner = ros_graph.add(LearnerNode, parameters={'learner': 'trig', 'n_joints': 2, 'checkpoint_period': 0.0})
    spy = ros_graph.node('spy')
    messages = []
    spy.create_subscription(Float64MultiArray, wire.SAMPLES,
                            lambda m: messages.append(wire.SAMPLE.decode(m, 2)[0][:, 1]), wire.RELIABLE)
    babbler = ros_graph.add(BabblerNode, parameters=babbler_params(
        max_samples=120, samples_per_message=8, samples_max_delay=10.0, sample_subscribers=['spy']))
    run_to_the_end(ros_graph, learner, [babbler])
    seqs = np.concatenate(messages)
    assert np.array_equal(seqs, np.arange(1, 121)), seqs
    ends = [int(m[-1]) for m in messages]
    assert all(e % 8 == 0 for e in ends[:-1]) and ends[-1] == 120, ends
    assert max(len(m) for m in messages) == 8 and len(messages) == 15
    assert_same_model(babbler.replica, learner)


def test_a_sample_waits_for_its_message_at_most_samples_max_delay(ros_graph):
    """samples_per_message 1000 > the budget: samples still reach the learner while babbling, each
    message once its oldest sample is samples_max_delay old (here 0.05 s), not only at the end."""
    ros_graph.add(ArmNode, parameters={'robot': '2r', 'real_time_factor': 0.0})
    learner = ros_graph.add(LearnerNode, parameters={'learner': 'trig', 'n_joints': 2, 'checkpoint_period': 0.0})
    babbler = ros_graph.add(BabblerNode, parameters=babbler_params(
        max_samples=100000, samples_per_message=1000, samples_max_delay=0.05))
    assert ros_graph.spin_until(lambda: learner.samples_received > 0, 60)
    assert babbler.state in ('sst', 'babble') and 0 < learner.samples_received < 1000
    assert babbler.seq - learner.samples_received < 1000
