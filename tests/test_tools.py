"""The learn and evaluate tools end to end (small budgets)."""
import re
import json
import os
import subprocess
import sys

import numpy as np
import pytest
import yaml

from conftest import fresh_domain_id

REQUIRED = ('task_rmse_m', 'torque_rmse_nm', 'samples', 'test_task_rmse_m', 'torque_rmse_full_range_nm')


def _env(**extra):
    """learn uses the environment's ROS_DOMAIN_ID, as every ROS tool: each test run gets its own."""
    return dict(os.environ, ROS_DOMAIN_ID=str(fresh_domain_id()), ROS_AUTOMATIC_DISCOVERY_RANGE='LOCALHOST', **extra)


def _run(args, **kw):
    env = _env()
    return subprocess.run([sys.executable, '-m'] + args, capture_output=True, text=True, env=env,
                          timeout=240, **kw)


@pytest.mark.timeout(300)
@pytest.mark.parametrize('way', [['--in-process'], [], ['--arm-process']],
                         ids=['in-process', 'processes', 'arm-process'])
def test_learn_writes_model_metrics_tables_and_plots(tmp_path, way):
    out = tmp_path / 'run'
    args = ['isl_ros.tools.learn', '--robot', '2r', '--learner', 'trig', '--max-samples', '120',
            '--sst-samples', '40', '--out', str(out), '--eval-every', '40'] + way
    r = _run(args)
    assert r.returncode == 0, r.stdout[-2000:] + r.stderr[-2000:]
    m = json.loads((out / 'metrics.json').read_text())
    for k in REQUIRED:
        assert k in m, k
    assert m['samples'] == 120
    assert m['task_rmse_m'] < 1e-4, 'trig is exact for the 2R after ~100 samples'
    for f in ('model.npz', 'samples.csv', 'learning_curve.csv', 'targets_train.csv', 'targets_test.csv',
              'table.md', 'targets.png', 'learning_curve.png', 'sst.png'):
        assert (out / f).stat().st_size > 0, f
    curve = (out / 'learning_curve.csv').read_text().splitlines()
    assert len(curve) >= 3, 'progress was recorded along the way'
    assert '| samples | 120 |' in r.stdout, 'the table is printed'
    assert re.search(r'learn: 100% 120/120 \[.*samples/s, train', r.stderr), 'progress lines are shown'
    if way == ['--arm-process']:
        assert (out / 'arm.log').exists() and not (out / 'learner.log').exists(), 'only the arm ran apart'

    ev = tmp_path / 'eval'
    r2 = _run(['isl_ros.tools.evaluate', '--model', str(out / 'model.npz'), '--out', str(ev)])
    assert r2.returncode == 0, r2.stderr[-2000:]
    m2 = json.loads((ev / 'metrics.json').read_text())
    assert m2['task'] == m['task'] and m2['robot'] == '2r'
    assert abs(m2['task_rmse_m'] - m['task_rmse_m']) < 1e-9, 'same model, same judge'
    assert (ev / 'targets.png').exists()


def test_evaluate_rejects_an_unreadable_model(tmp_path):
    bad = tmp_path / 'model.npz'
    bad.write_bytes(b'nonsense')
    r = _run(['isl_ros.tools.evaluate', '--model', str(bad), '--out', str(tmp_path / 'e')])
    assert r.returncode != 0 and '--model' in r.stderr


def test_learn_rejects_a_task_of_another_robot(tmp_path):
    r = _run(['isl_ros.tools.learn', '--robot', '2r', '--task', '3r_17x11', '--out', str(tmp_path)])
    assert r.returncode != 0 and "is for robot '3r'" in r.stderr


def test_learn_rejects_a_negative_respawn_delay(tmp_path):
    r = _run(['isl_ros.tools.learn', '--robot', '2r', '--respawn-delay', '-1', '--out', str(tmp_path)])
    assert r.returncode == 2 and '--respawn-delay must be >= 0' in r.stderr, r.stderr[-500:]


def test_learn_rejects_in_process_together_with_arm_process(tmp_path):
    r = _run(['isl_ros.tools.learn', '--robot', '2r', '--in-process', '--arm-process', '--out', str(tmp_path)])
    assert r.returncode != 0 and '--in-process and --arm-process exclude each other' in r.stderr


def test_learn_any_urdf_uses_random_stable_targets(tmp_path):
    """--urdf: a robot without a Table 1 row learns on random open-loop-stable goals."""
    src = os.path.join(os.path.dirname(__file__), '..', 'sim', 'urdf', '2r.urdf')
    text = open(src).read()
    import re
    urdf = tmp_path / 'my_arm.urdf'
    urdf.write_text(re.sub(r'<robot name="[^"]*"', '<robot name="my_arm"', text, count=1))
    out = tmp_path / 'run'
    r = _run(['isl_ros.tools.learn', '--urdf', str(urdf), '--learner', 'trig', '--max-samples', '100',
              '--sst-samples', '40', '--out', str(out), '--in-process', '--quiet'])
    assert r.returncode == 0, r.stdout[-2000:] + r.stderr[-2000:]
    m = json.loads((out / 'metrics.json').read_text())
    assert m['robot'] == 'my_arm' and m['task'] == 'random_stable'
    assert m['n_train_targets'] == 25 and m['unstable_targets'] == {'train': [], 'test': []}
    assert m['task_rmse_m'] < 1e-3


@pytest.mark.timeout(300)
def test_symmetry_experiment_quick_writes_its_tables_and_figures(tmp_path):
    out = tmp_path / 'sym'
    r = _run(['isl_ros.tools.symmetry_experiment', '--quick', '--out', str(out)])
    assert r.returncode == 0, r.stderr[-2000:]
    text = (out / 'table.md').read_text()
    assert '## 2. Reduction factor, 2R Direction Sampling' in text and 'basis confined' in text
    for f in ('bcts_2r.png', 'curves_2r.png', 'ds_targets_2r.png', 'results.json'):
        assert (out / f).stat().st_size > 0, f


def test_reduction_on_the_3r_with_the_analytic_relations():
    """3R Direction Sampling: with the 16 relations trig reaches 1e-3 Nm within a few samples; without,
    exploring the whole range, it does not within ten times the budget (section 2b of EXPERIMENTS.md)."""
    from isl_ros.tools.symmetry_experiment import reduction_3r
    rows = [line for line in reduction_3r(60, 0) if line.startswith('| trig')]
    none, augmented, basis = rows
    n_aug, n_basis = int(augmented.split('|')[5]), int(basis.split('|')[5])
    assert n_basis <= n_aug <= 60
    assert int(none.split('|')[3]) == 600 and float(none.split('|')[4]) > 1e-3, none


def test_learn_discovery_feedback_configures_the_discovery_node():
    from types import SimpleNamespace

    from isl_ros.sim.robots import load_spec
    from isl_ros.tools import learn
    spec = load_spec('3r')
    targets = SimpleNamespace(train_q=np.zeros((2, 3)))
    def params(*extra):
        args = learn.parse_args(['--robot', '3r', '--symmetries', '--out', 'x', *extra])
        args.task_name = 'random_stable'
        return learn.build_params(args, spec, targets)['symmetry_discovery']
    fb = params('--discovery', 'feedback')
    assert fb['method'] == 'feedback'
    assert fb['joint_lower'] == spec.lower.tolist() and fb['joint_upper'] == spec.upper.tolist()
    plain = params()
    assert 'method' not in plain          # the node's default: Alg. 3 profiles
    with pytest.raises(SystemExit):
        learn.parse_args(['--robot', '3r', '--symmetries', '--discovery', 'magic', '--out', 'x'])


def test_learn_babblers_take_peer_samples_only_in_a_fleet():
    """One arm: its babbler is the only sample source and does not subscribe isl/samples
    (peer_samples false); a fleet's babblers learn each other's samples."""
    from types import SimpleNamespace
    from isl_ros.sim.robots import load_spec
    from isl_ros.tools import learn
    spec, targets = load_spec('2r'), SimpleNamespace(train_q=np.zeros((2, 2)))

    def babbler(*extra):
        args = learn.parse_args(['--robot', '2r', '--out', 'x', *extra])
        args.task_name = '2r_6x3'
        return learn.build_params(args, spec, targets)['babbler']
    assert babbler()['peer_samples'] is False
    assert babbler('--arms', '2')['peer_samples'] is True


@pytest.mark.timeout(300)
@pytest.mark.parametrize('way', [['--in-process'], []], ids=['in-process', 'processes'])
def test_learn_is_visible_to_other_ros_tools_and_ctrl_c_reports_the_model_so_far(tmp_path, way):
    """learn runs on the environment's domain: another process's `ros2 topic echo /learned_torque --once`
    receives the live estimate (checked with the graph in learn's process).  Then Ctrl-C while babbling:
    babbling stops, the model so far is evaluated and reported, exit code 130."""
    import re
    import signal
    import time
    out = tmp_path / 'run'
    env = _env(PYTHONUNBUFFERED='1', ISL_PROGRESS='lines', ISL_PROGRESS_INTERVAL='0.5')
    p = subprocess.Popen([sys.executable, '-m', 'isl_ros.tools.learn', '--robot', '2r', '--learner', 'trig',
                          '--max-samples', '1000000', '--sst-samples', '30', '--out', str(out)] + way,
                         env=env, stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True)
    try:
        lines, end = [], time.monotonic() + 120
        echo, look = None, way == ['--in-process']
        while time.monotonic() < end:
            line = p.stdout.readline()
            lines.append(line)
            if look and echo is None and line.startswith('learn:'):     # the graph is up: a second terminal looks
                echo = subprocess.Popen([os.path.join(os.path.dirname(sys.executable), 'ros2'), 'topic', 'echo',
                                         '/learned_torque', '--once', '--spin-time', '20'],
                                        env=dict(env, ISL_ROS2_SHIM='1'), stdout=subprocess.PIPE,
                                        stderr=subprocess.PIPE, text=True)
            m = re.search(r'^learn: .* (\d+)/1000000 \[.*, babble, ', line)
            if m and int(m.group(1)) >= 100:
                break
        else:
            pytest.fail(''.join(lines[-20:]))
        shown, err = echo.communicate(timeout=40) if look else ('', '')
        p.send_signal(signal.SIGINT)
        rest, _ = p.communicate(timeout=90)
    finally:
        for proc in (p, echo):
            if proc is not None and proc.poll() is None:
                proc.kill()
    if look:
        assert echo.returncode == 0, err
        msg = yaml.safe_load(shown[:-len('---\n')])
        assert msg['name'] == ['joint1', 'joint2'] and len(msg['effort']) == 2, shown
    text = ''.join(lines) + rest
    assert p.returncode == 130, text[-3000:]
    assert re.search(r'\[learn\] interrupted after \d+ samples', text), text[-3000:]
    assert 'Traceback' not in text
    m = json.loads((out / 'metrics.json').read_text())
    assert m['run']['interrupted'] is True
    assert 100 <= m['samples'] < 1000000
    assert m['task_rmse_m'] < 1e-4, 'trig after 100+ samples'
    assert (out / 'model.npz').exists() and (out / 'table.md').exists()


def test_learn_private_domain_is_opt_in():
    from isl_ros.tools import learn
    assert not learn.parse_args(['--out', 'x']).private_domain
    assert learn.parse_args(['--out', 'x', '--private-domain']).private_domain


def test_ds_row_counts_every_stable_target_failures_included():
    """The DS row judges open loop every target that is stable under a constant torque, whatever
    the arm does: with the true G all of them stay put; with G off by 0.5 Nm some run into a limit,
    and those count (they are not dropped from the RMSE)."""
    import numpy as np
    from isl_ros import symmetry as sym
    from isl_ros.sim.ground_truth import GroundTruth
    from isl_ros.sim.robots import load_spec
    from isl_ros.tools.symmetry_experiment import ANALYTIC, BCTS_REFERENCE_2R, ds_row
    gt = GroundTruth(load_spec('2r'))

    class Model:
        def __init__(self, offset):
            self.offset = offset

        def predict(self, Q):
            return gt.gravity_torque(Q) + self.offset

    bcts = sym.BCTS(ANALYTIC['2r'](), reference=BCTS_REFERENCE_2R)
    exact = ds_row(Model(0.0), bcts, np.zeros((1, 2)))
    off = ds_row(Model(np.array([0.5, 0.0])), bcts, np.zeros((1, 2)))
    for row in (exact, off):
        for part in ('inside', 'outside'):
            p = row[part]
            assert len(p['open_loop_errors_m']) == p['open_loop_stable'] == sum(p['open_loop_status'].values())
    assert exact['inside']['open_loop_stable'] == 15 and exact['inside']['open_loop_rmse_m'] < 1e-4
    assert exact['inside']['torque_rmse_nm'] == 0.0
    assert off['inside']['open_loop_status'].get('joint_limit', 0) > 0
    assert off['inside']['open_loop_rmse_m'] > 0.1
