"""The batch tool: lattice -> /arm/hold_request (live arm node) -> batch fit -> saved model.

Small N so that it runs in seconds; the noise is seeded, the saved models load
with ``load_learner`` and predict exactly what was evaluated, and a learner node
serves the batch-trained model on /learned_torque.
"""
import csv
import json
import os
import shutil

import numpy as np
import pytest


from isl_ros.learners import load_learner, make_learner
from isl_ros.tools import batch


@pytest.fixture(scope='module')
def batch_run(tmp_path_factory):
    out = str(tmp_path_factory.mktemp('batch'))
    args = batch.parse_args(['--robot', '3r', '--lattice', '40', '--symmetries', '--learner', 'mlp',
                             '--compare', 'trig,trig_basis', '--seed', '3', '--out', out, '--quiet',
                             '--hyper', 'mlp.max_iter=200', '--hyper', 'mlp.n_init=1'])
    return out, batch.run(args)


def _samples(out):
    with open(os.path.join(out, 'samples.csv')) as fh:
        rows = list(csv.reader(fh))
    return np.array(rows[1:], dtype=float)


def test_pipeline_holds_augments_fits_and_writes_everything(batch_run):
    out, m = batch_run
    for f in ('model.npz', 'model_trig.npz', 'metrics.json', 'table.md', 'batch.png', 'samples.csv',
              'test_targets.csv'):
        assert os.path.exists(os.path.join(out, f)), f
    assert 35 <= m['held_samples'] <= 45 and m['dropped']['timeout'] == 0
    assert m['training_samples'] > 2 * m['held_samples'], 'augmentation adds the related samples'
    assert m['test_targets'] == 64
    assert m['measured_torque_rmse_vs_exact_nm'] < 1e-3, 'a held pair is a true static pair'
    chk = m['relation_check']
    assert chk['ok'] and chk['max_dtau_nm'] < 0.01 and chk['max_dq_rad'] < 1e-3
    assert chk['control_wrong_upsilon_min_dtau_nm'] > 0.5, 'the check can fail: a wrong sign pattern is seen'
    # trig is exact for this arm: with ~120 noisy samples it is well below the noise level on the grid
    assert m['learners']['trig']['test_rmse_nm'] < 0.25
    assert 0.2 < m['learners']['trig']['train_rmse_nm'] < 0.5, 'training RMSE is against the noisy torques'
    with open(os.path.join(out, 'metrics.json')) as fh:
        assert json.load(fh)['learners'].keys() == {'mlp', 'trig', 'trig_basis'}
    # the relations confine trig's basis (3, 2, 3 of 27): fewer coefficients to fit, less noise in them
    basis = load_learner(os.path.join(out, 'model_trig_basis.npz'))
    assert basis.restricted and basis.n_free == [3, 2, 3]
    assert m['learners']['trig_basis']['test_rmse_nm'] < m['learners']['trig']['test_rmse_nm']


def test_noise_is_seeded_gaussian(batch_run):
    out, m = batch_run
    S = _samples(out)
    noise = S[:, 6:9] - S[:, 3:6]
    rng = np.random.default_rng(3)
    rng.uniform(size=3)                      # the lattice shift is drawn first
    assert np.allclose(noise, rng.normal(0.0, 0.2, size=noise.shape), atol=1e-8)


def test_saved_models_load_and_predict_what_was_evaluated(batch_run):
    from isl_ros.metrics import rmse
    from isl_ros.sim.ground_truth import GroundTruth
    from isl_ros.sim.robots import load_spec
    out, m = batch_run
    spec = load_spec('3r')
    Q = batch.grid_targets(spec.lower, spec.upper, 4)
    gt = GroundTruth(spec)
    G = gt.gravity_torque(Q)
    gt.close()
    mlp = load_learner(os.path.join(out, 'model.npz'))
    assert mlp.kind == 'mlp' and mlp.meta['robot'] == '3r' and mlp.meta['symmetries'] == 'analytic'
    assert rmse(mlp.predict(Q), G) == pytest.approx(m['learners']['mlp']['test_rmse_nm'], rel=1e-12)
    # trig refitted here from samples.csv (noisy torques, augmented the same way) = the saved one
    S = _samples(out)
    group = batch.analytic_group('3r')
    X, Y, _ = batch.augment_rows(S[:, :3], S[:, 6:9], group, spec.lower, spec.upper)
    ref = make_learner('trig', 3).partial_fit(X, Y)
    trig = load_learner(os.path.join(out, 'model_trig.npz'))
    assert np.allclose(trig.predict(Q), ref.predict(Q), atol=1e-6)


def test_learner_node_serves_the_batch_model(batch_run, ros_graph, tmp_path):
    from sensor_msgs.msg import JointState

    from isl_ros.nodes.learner import LearnerNode
    out, _ = batch_run
    path = str(tmp_path / 'served.npz')
    shutil.copy(os.path.join(out, 'model.npz'), path)
    learner = ros_graph.add(LearnerNode, parameters={'model_path': path, 'robot': '3r', 'checkpoint_period': 0.0})
    assert not learner.load_error and learner.model.kind == 'mlp'
    client = ros_graph.node('client')
    got = []
    client.create_subscription(JointState, '/learned_torque', got.append, 10)
    pub = client.create_publisher(JointState, '/joint_states', 10)
    js = JointState(name=['shoulder_flexion', 'shoulder_abduction', 'elbow_flexion'], position=[0.4, 0.3, 0.9])
    assert ros_graph.spin_until(lambda: (pub.publish(js), bool(got))[1], 10)
    expect = load_learner(os.path.join(out, 'model.npz')).predict(np.array([0.4, 0.3, 0.9]))
    assert np.allclose(got[-1].effort, expect, atol=1e-12)


@pytest.mark.parametrize('argv, msg', [
    (['--robot', '5r', '--lattice', '50'], 'unknown or unsupported robot'),
    (['--robot', '4r', '--lattice', '50'], 'unsupported robot'),
    (['--robot', '3r', '--lattice', '3'], 'N must be an integer >= 8'),
    (['--robot', '3r', '--lattice', 'many'], 'invalid int value'),
    (['--robot', '3r', '--lattice', '50', '--learner', 'svm'], 'unknown learner kind'),
    (['--robot', '3r', '--lattice', '50', '--noise', '-1'], '--noise'),
])
def test_cli_errors(argv, msg, capsys, tmp_path):
    with pytest.raises(SystemExit) as exc:
        batch.main(argv + ['--out', str(tmp_path)])
    assert exc.value.code == 2
    assert msg in capsys.readouterr().err


def test_separate_process_arm(tmp_path):
    """The arm node as a subprocess (whole range, no symmetries, trig only)."""
    args = batch.parse_args(['--robot', '2r', '--lattice', '16', '--learner', 'trig', '--compare', '',
                             '--noise', '0', '--separate-process', '--out', str(tmp_path), '--quiet'])
    m = batch.run(args)
    assert m['held_samples'] >= 14 and m['arm'] == 'separate process'
    assert m['learners']['trig']['test_rmse_nm'] < 1e-3, 'noise-free held pairs: trig is exact for the 2R'


@pytest.mark.parametrize('robot', ['2r', '3r'])
def test_bcts_in_the_joint_range_has_one_representative_per_orbit(robot):
    from isl_ros.sim.robots import load_spec
    spec = load_spec(robot)
    group = batch.analytic_group(robot)
    contains = batch.domain_for(spec, group)
    Q = np.random.default_rng(0).uniform(spec.lower, spec.upper, (400, spec.n))
    orb, inside = batch.orbit_in_range(Q, group, spec.lower, spec.upper)
    counts = [int(contains(orb[i][inside[i]]).sum()) for i in range(len(Q))]
    assert set(counts) == {1}
    X, T, src = batch.augment_rows(Q[:5], np.ones((5, spec.n)), group, spec.lower, spec.upper)
    assert np.all((X >= spec.lower - 1e-9) & (X <= spec.upper + 1e-9)) and set(src) == set(range(5))
