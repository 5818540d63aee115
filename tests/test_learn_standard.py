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

import numpy as np
import pytest

from conftest import RosGraph, fresh_domain_id

LEARNING_SIDE = ('learner', 'babbler', 'learn_monitor', 'symmetry_discovery')
# the top-level keys of a run's metrics.json (report.write_report + learn's robot time); --external adds
# how it evaluated (evaluation_through, test_targets_from, evaluation_robot_time_s, compensator_hold)
RUN_KEYS = {'arm_clock_s', 'evaluation', 'grid_points', 'meets_paper', 'model', 'n_test_targets', 'n_train_targets',
            'not_settled_targets', 'paper', 'robot', 'robot_time_s', 'run', 'samples', 'targets', 'task', 'task_max_m',
            'task_rmse_m', 'test_task_max_m', 'test_task_rmse_m', 'torque_rmse_full_range_nm', 'torque_rmse_nm',
            'torque_rmse_targets_nm', 'torque_rmse_test_targets_nm', 'torque_rmse_visited_nm', 'totals',
            'unstable_targets', 'visited_grid_points'}
EXTERNAL_KEYS = {'evaluation_through', 'test_targets_from', 'evaluation_robot_time_s', 'compensator_hold'}
PIN_ARM = os.path.join(os.path.dirname(__file__), 'support', 'pin_arm.py')
URDF_2R = os.path.join(os.path.dirname(__file__), '..', 'sim', 'urdf', '2r.urdf')


def _env(domain):
    return dict(os.environ, ROS_DOMAIN_ID=str(domain), ROS_AUTOMATIC_DISCOVERY_RANGE='LOCALHOST')


def _learn(out, domain, *args, in_process=True):
    return subprocess.Popen([sys.executable, '-m', 'isl_ros.tools.learn', '--interface', 'standard',
                             *(['--in-process'] if in_process else []),
                             '--learner', 'trig', '--quiet', '--out', str(out), *args],
                            env=_env(domain), stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True)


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


@pytest.mark.timeout(300)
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
    assert set(m) == RUN_KEYS
    assert m['meets_paper'] is True and m['samples'] == 40
    assert m['targets']['train']['n_targets'] == 25 and m['targets']['test']['n_targets'] == 16
    assert m['run']['interface'] == 'standard' and m['robot_time_s'] > 60
    assert m['arm_clock_s'] >= m['robot_time_s'] - 1e-6
    t = m['totals']
    assert t['learning_samples'] == 40 and t['discovery_probes'] == 0 and t['samples_and_probes'] == 40
    assert t['learning']['settles'] >= 40 and t['learning']['homings'] > 0, 'homing through the topics happened'


@pytest.mark.timeout(450)
def test_learn_standard_3r_meets_table1(tmp_path):
    domain = fresh_domain_id()
    # 24 SST samples + 16 babbling ones: more pairs than the 27 trig features of a 3R (with fewer, whether the
    # error ends below 0.5 mm depends on which pairs the run happens to get: 0.53-0.57 mm at 16 + 14).  The arm
    # steps in lockstep with the commands, so holds closed through the topics act one state late at 40x.
    proc = _learn(tmp_path / 'run', domain, '--robot', '3r', '--task', '3r_6x5x1.8', '--real-time-factor', '40',
                  '--param', 'arm.lockstep:=true', '--max-samples', '40', '--sst-samples', '24')
    try:
        _finish(proc, 420)          # ~930 s of robot time, 100 s wall alone, 3-6 min on a loaded 2-core machine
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


@pytest.mark.timeout(240)
def test_learn_external_against_the_pinocchio_arm_process(tmp_path):
    """issue 12 §2b: an arm already running (the Pinocchio arm, another process, its masses 1.3x the
    URDF's), ``learn --external --urdf`` learns and evaluates it through the two standard topics alone."""
    domain = fresh_domain_id()
    arm = subprocess.Popen([sys.executable, PIN_ARM, '--ros-args', '-p', f'urdf:={URDF_2R}', '-p', 'mass_scale:=1.3',
                            '-p', 'real_time_factor:=40.0', '-p', 'lockstep:=true'],
                           env=_env(domain), stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True)
    try:
        proc = _learn(tmp_path / 'run', domain, '--external', '--urdf', URDF_2R, '--max-samples', '20',
                      '--sst-samples', '10', in_process=False)
        try:
            seen = _watch(proc, domain, 200)
            _finish(proc, 30)
        finally:
            if proc.poll() is None:
                proc.kill()
    finally:
        arm.terminate()
        arm.communicate(timeout=10)
    assert not [s for s in seen if s[2].startswith('/arm/')], sorted(s for s in seen if s[2].startswith('/arm/'))
    assert ('arm', 'sub', '/effort_controller/commands') in seen and ('babbler', 'sub', '/joint_states') in seen
    m = json.loads((tmp_path / 'run' / 'metrics.json').read_text())
    assert set(m) == RUN_KEYS | EXTERNAL_KEYS
    assert m['run']['external'] is True and m['samples'] == 20
    n_train, n_test = m['targets']['train']['n_targets'], m['targets']['test']['n_targets']
    assert n_train > 0 and n_test > 0 and m['n_train_targets'] == n_train
    assert np.isfinite(m['task_rmse_m']) and np.isfinite(m['test_task_rmse_m'])   # open loop, over every target
    hold = m['compensator_hold']
    assert hold['n_targets'] == n_train + n_test and len(hold['targets']) == hold['n_targets']
    assert hold['settled'] == hold['n_targets'], hold
    assert hold['max_err_rad'] < 2e-3, hold          # "within a couple of milliradians", every target
    assert m['robot_time_s'] > 0 and m['evaluation_robot_time_s'] > 0


def test_standard_interface_gives_trig_the_ridge_of_measured_pairs():
    """Measured static pairs carry the settle tolerance's error: under --interface standard the trig
    learner gets a ridge at it (standard_backend.MEASURED_TRIG_PRIOR), the simulator's path keeps
    the node's default; the learner node builds its model with the parameter's value."""
    from types import SimpleNamespace

    from isl_ros.nodes.learner import PARAMS, core_config
    from isl_ros.ros.standard_backend import MEASURED_TRIG_PRIOR
    from isl_ros.sim.robots import load_spec
    from isl_ros.tools import learn
    spec, targets = load_spec('2r'), SimpleNamespace(train_q=np.zeros((2, 2)))

    def learner_params(*extra):
        args = learn.parse_args(['--robot', '2r', '--learner', 'trig', '--out', 'x', *extra])
        args.task_name = '2r_6x3'
        return learn.build_params(args, spec, targets)['learner']
    assert learner_params('--interface', 'standard')['trig_prior'] == MEASURED_TRIG_PRIOR
    assert 'trig_prior' not in learner_params()
    cfg = {p.name: p.default for p in PARAMS}
    cfg.update(learner='trig', trig_prior=MEASURED_TRIG_PRIOR)
    core = core_config(_Cfg(cfg))
    assert core.hyper['prior'] == MEASURED_TRIG_PRIOR


class _Cfg(dict):
    __getattr__ = dict.__getitem__
