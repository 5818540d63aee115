"""A fleet (``learn --arms K``, isl_ros/tools/fleet.py): K arms with their babblers in namespaces
arm1 ... armK as separate processes, one learner.  Short real runs: the samples of both sources
reach the learner, each arm's learned_torque answers for that arm only, a compensator in an arm's
namespace follows the shared model; and the fleet's small pieces."""
import json
import os
import subprocess
import sys
import time

import numpy as np
import pytest
from sensor_msgs.msg import JointState

from isl_ros import wire
from isl_ros.nodes.compensator import CompensatorNode
from isl_ros.nodes.learner import arm_namespaces
from isl_ros.ros.params import ParameterError
from isl_ros.tools import fleet
from isl_ros.tools.learn import parse_args

ARMS = ('arm1', 'arm2')


def _listen(node, topic, into):
    node.create_subscription(JointState, topic, lambda m: into.append(
        ((m.header.stamp.sec, m.header.stamp.nanosec), tuple(m.position), tuple(m.effort))), wire.STATE)


def test_two_arms_one_learner_per_arm_learned_torque_and_a_compensator_in_a_namespace(ros_graph, tmp_path):
    """learn --arms 2 (every node its own process): the fleet's 60 samples (a shared total: each arm's
    babbler stops when the learner has them) reach the one learner, each replica learns the other
    arm's; armK/learned_torque carries Ĝ at armK's own joint
    states (stamp and position of that arm, not of the other); a compensator in /arm2 with
    isl/model remapped to /isl/model follows the shared model."""
    node = ros_graph.node('fleet_probe')
    seen = {f'{ns}/{t}': [] for ns in ARMS for t in (wire.JOINT_STATES, wire.LEARNED_TORQUE)}
    for topic, into in seen.items():
        _listen(node, '/' + topic, into)
    comp = ros_graph.add(CompensatorNode, namespace='/arm2', parameters={'enabled': False},
                         cli_args=['--ros-args', '-r', f'{wire.LEARNED_MODEL}:=/{wire.LEARNED_MODEL}'])
    env = dict(os.environ, ROS_DOMAIN_ID=str(ros_graph.domain_id), ROS_AUTOMATIC_DISCOVERY_RANGE='LOCALHOST')
    out = tmp_path / 'run'
    p = subprocess.Popen([sys.executable, '-m', 'isl_ros.tools.learn', '--robot', '2r', '--learner', 'trig',
                          '--arms', '2', '--max-samples', '60', '--sst-samples', '10', '--eval-every', '20',
                          '--quiet', '--out', str(out)], env=env, stdout=subprocess.PIPE,
                         stderr=subprocess.STDOUT, text=True)
    try:
        ros_graph.spin_until(lambda: p.poll() is not None, 120)
        log = p.communicate(timeout=30)[0]
    finally:
        if p.poll() is None:
            p.kill()
    assert p.returncode == 0, log[-3000:]
    m = json.loads((out / 'metrics.json').read_text())
    f, status = m['run']['fleet'], m['run']['learner_status']
    # the budget is the fleet's: each arm babbles until the learner has the 60 (at most K - 1 = 1 more
    # when the two arms' last samples cross on the wire), each sends what its rate gives (with the
    # simulator's fast interface an arm that is matched first may send all 60 before the other starts)
    per_arm = [f['per_arm'][ns]['samples'] for ns in ARMS]
    assert 60 <= sum(per_arm) <= 61, f
    assert [f['per_arm'][ns]['state'] for ns in ARMS] == ['done', 'done'], f
    assert f['samples_other_sources'] == 0
    assert int(status['sources']) == sum(c > 0 for c in per_arm), status
    assert int(status['samples_applied']) == sum(per_arm), status
    assert [f['per_arm'][ns]['replica_others'] for ns in ARMS] == per_arm[::-1], f
    assert sorted(os.path.basename(x) for x in out.glob('arm*_*.log')) == [
        'arm1_arm.log', 'arm1_babbler.log', 'arm2_arm.log', 'arm2_babbler.log']
    # learned_torque per arm: the stamp and position of one of that arm's own joint states
    for ns, other in (ARMS, ARMS[::-1]):
        own = {(s, q) for s, q, _ in seen[f'{ns}/{wire.JOINT_STATES}']}
        theirs = {(s, q) for s, q, _ in seen[f'{other}/{wire.JOINT_STATES}']}
        learned = seen[f'{ns}/{wire.LEARNED_TORQUE}']
        assert len(learned) > 10, (ns, len(learned))
        # the test's own joint-state reader is best effort and may miss a state the learner answered; a
        # learned_torque at a position only the other arm was ever in would be cross-talk (two arms
        # resting at the same home publish equal states at equal sim times: those tell nothing)
        own_q = {q for _, q in own}
        assert not any((s, q) in theirs and q not in own_q for s, q, _ in learned), f'{ns}: cross-talk'
        # from the first state this test heard of the arm on (its reader may match after the learner's)
        heard = [x for x in learned if x[0] >= min(st for st, _ in own)]
        assert len(heard) > 10 and sum((s, q) in own for s, q, _ in heard) >= 0.9 * len(heard), ns
        assert any((s, q) not in theirs for s, q, _ in learned), f'{ns}: nothing told the arms apart'
        assert all(len(e) == 2 and np.all(np.isfinite(e)) for _, _, e in learned)
    assert comp.loaded is not None and comp.loaded.source.endswith('/isl/model'), comp.loaded
    assert comp.loaded.samples > 0, 'the compensator in /arm2 follows the learning model'


def test_arm_namespaces_parameter():
    assert arm_namespaces(['']) == [''] and arm_namespaces([]) == ['']
    assert arm_namespaces(['arm1', 'arm2/']) == ['arm1/', 'arm2/'] and arm_namespaces(['/a/b']) == ['/a/b/']
    for bad in (['arm1', 'arm1'], ['arm 1'], ['1arm']):
        with pytest.raises(ParameterError, match='arm_namespaces'):
            arm_namespaces(bad)


def test_shares_and_the_fleet_status():
    assert fleet.shares(60, 4) == [15] * 4 and fleet.shares(7, 3) == [3, 2, 2] and fleet.shares(0, 2) == [0, 0]
    a = fleet.aggregate({'arm1': {'state': 'done', 'samples': '30', 'robot_time_s': '10.5', 'arm_clock': '[1, 9]'},
                         'arm2': {'state': 'babbling', 'samples': '20', 'robot_time_s': '8', 'arm_clock': '[2, 12]'}})
    assert a['state'] == 'babbling' and a['samples'] == 50 and a['robot_time_s'] == 18.5
    assert a['arm_clock'] == '[1.000000, 12.000000]'
    assert fleet.aggregate({'a': {'state': 'done'}, 'b': {'state': 'done'}})['state'] == 'done'
    bad = fleet.aggregate({'a': {'state': 'done'}, 'b': {'state': 'error', 'reason': 'arm gave up'}})
    assert bad['state'] == 'error' and bad['reason'] == 'b: arm gave up'


def test_fleet_graph_and_what_a_fleet_refuses(tmp_path):
    args = parse_args(['--out', str(tmp_path), '--arms', '3', '--max-samples', '10', '--seed', '4'])
    params = {'learner': {'learner': 'llm'}, 'arm': {'robot': '2r'}, 'babbler': {'seed': 4, 'max_samples': 10}}
    g = fleet.fleet_graph(args, params)
    assert sorted(g) == ['arm1/arm', 'arm1/babbler', 'arm2/arm', 'arm2/babbler', 'arm3/arm', 'arm3/babbler',
                         'learner']
    assert g['learner'].namespace in (None, '') and g['learner'].params['arm_namespaces'] == ['arm1', 'arm2', 'arm3']
    babblers = [g[f'arm{i}/babbler'].params for i in (1, 2, 3)]
    assert [(b['max_samples'], b['max_samples_scope']) for b in babblers] == [(10, 'all')] * 3   # the fleet's total
    split = fleet.fleet_graph(parse_args(['--out', str(tmp_path), '--arms', '3', '--max-samples', '10',
                                          '--fleet-budget', 'per-arm']), params)
    assert [(split[f'arm{i}/babbler'].params['max_samples'], split[f'arm{i}/babbler'].params['max_samples_scope'])
            for i in (1, 2, 3)] == [(4, 'own'), (3, 'own'), (3, 'own')]
    assert [g[f'arm{i}/babbler'].params['seed'] for i in (1, 2, 3)] == [4, 5, 6]
    ros = g['arm2/babbler'].ros_args()
    assert '__ns:=/arm2' in ros and 'isl/samples:=/isl/samples' in ros and 'isl/model:=/isl/model' in ros
    assert not any(':=/' in a for a in g['arm2/arm'].ros_args() if not a.startswith('__'))
    for flags in (['--symmetries'], ['--payload-change', '10:0.5'], ['--arms', '0']):
        with pytest.raises(SystemExit):
            parse_args(['--out', str(tmp_path), '--arms', '2', *flags])
