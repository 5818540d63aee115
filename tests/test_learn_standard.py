"""learn --interface standard end to end: the live nodes drive the arm through joint_states and
effort_controller/commands alone, and reach the Table 1 error over all targets (trig).

While the 2R run goes, a probe in this process watches the ROS graph: the learning side
(learner, babbler, learn's monitor) must never publish or subscribe an ``arm/*`` topic.
The arm runs faster than real time (``--real-time-factor``): the point here is the pipeline,
not real time; its measured robot time is in metrics.json.
"""
import json
import os
import subprocess
import sys
import time

import pytest

from conftest import RosGraph, fresh_domain_id

LEARNING_SIDE = ('learner', 'babbler', 'learn_monitor', 'symmetry_discovery')


def _learn(out, domain, *args):
    env = dict(os.environ, ROS_DOMAIN_ID=str(domain), ROS_AUTOMATIC_DISCOVERY_RANGE='LOCALHOST')
    return subprocess.Popen([sys.executable, '-m', 'isl_ros.tools.learn', '--interface', 'standard', '--in-process',
                             '--learner', 'trig', '--quiet', '--out', str(out), *args],
                            env=env, stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True)


def _watch(proc, domain, timeout, witness=None):
    """Every (node, 'pub'/'sub', topic) of the graph seen while ``proc`` runs; ``witness`` (a list) gets the
    :class:`TorqueWitness` that heard every effort command of the run."""
    from support.fuzz import TorqueWitness
    graph = RosGraph(domain)
    probe = graph.node('graph_probe')
    if witness is not None:
        witness.append(TorqueWitness(probe))
    seen = set()
    try:
        end = time.monotonic() + timeout
        while proc.poll() is None and time.monotonic() < end:
            for name, ns in probe.get_node_names_and_namespaces():
                try:
                    pubs = probe.get_publisher_names_and_types_by_node(name, ns)
                    subs = probe.get_subscriber_names_and_types_by_node(name, ns)
                except Exception:          # the node went away between the two calls
                    continue
                seen |= {(name, 'pub', t) for t, _ in pubs} | {(name, 'sub', t) for t, _ in subs}
            graph.spin_for(0.3)
    finally:
        graph.close()
    return seen


def _finish(proc, timeout=120):
    out, _ = proc.communicate(timeout=timeout)
    assert proc.returncode == 0, out[-3000:]
    return out


def test_learn_standard_2r_touches_no_arm_topic_and_meets_table1(tmp_path):
    domain = fresh_domain_id()
    proc = _learn(tmp_path / 'run', domain, '--robot', '2r', '--real-time-factor', '20', '--max-samples', '40',
                  '--sst-samples', '12')
    witness = []
    try:
        seen = _watch(proc, domain, 150, witness)
        _finish(proc)
    finally:
        if proc.poll() is None:
            proc.kill()
    # safe torques across the whole run: every command any node sent, checked against the URDF's limits
    assert witness[0].violations() == [] and len(witness[0].commands) > 1000, witness[0].summary()
    learning = {s for s in seen if s[0] in LEARNING_SIDE}
    assert {('babbler', 'pub', '/effort_controller/commands'), ('babbler', 'sub', '/joint_states'),
            ('learn_monitor', 'sub', '/isl/samples')} <= learning, 'the probe saw the learning side'
    assert not [s for s in learning if s[2].startswith('/arm/')], sorted(learning)
    assert not [s for s in seen if s[2].startswith('/arm/')], 'the arm runs with sim_services false'
    m = json.loads((tmp_path / 'run' / 'metrics.json').read_text())
    assert m['meets_paper'] is True and m['samples'] == 40
    assert m['targets']['train']['n_targets'] == 25 and m['targets']['test']['n_targets'] == 16
    assert m['run']['interface'] == 'standard' and m['robot_time_s'] > 60
    assert m['arm_clock_s'] >= m['robot_time_s'] - 1e-6
    t = m['totals']
    assert t['learning_samples'] == 40 and t['discovery_probes'] == 0 and t['samples_and_probes'] == 40
    assert t['learning']['settles'] >= 40 and t['learning']['homings'] > 0, 'homing through the topics happened'


def test_learn_standard_3r_meets_table1(tmp_path):
    domain = fresh_domain_id()
    proc = _learn(tmp_path / 'run', domain, '--robot', '3r', '--task', '3r_6x5x1.8', '--real-time-factor', '15',
                  '--max-samples', '30', '--sst-samples', '16')
    try:
        _finish(proc, 240)
    finally:
        if proc.poll() is None:
            proc.kill()
    m = json.loads((tmp_path / 'run' / 'metrics.json').read_text())
    assert m['meets_paper'] is True, (m['task_rmse_m'], m['test_task_rmse_m'])
    assert m['targets']['train']['n_targets'] == 60 and m['targets']['test']['n_targets'] == 24
    assert m['robot_time_s'] > 100 and m['totals']['learning']['homings'] > 0


@pytest.mark.parametrize('argv, message', [
    (['--external'], '--external needs --interface standard'),
    (['--external', '--interface', 'standard'], '--urdf'),
])
def test_learn_external_needs_the_standard_interface_and_a_urdf(tmp_path, argv, message):
    r = subprocess.run([sys.executable, '-m', 'isl_ros.tools.learn', '--out', str(tmp_path), *argv],
                       capture_output=True, text=True, timeout=60)
    assert r.returncode == 2 and message in r.stderr
