"""``fit``: Ĝ from a rosbag's joint states (msgs_doc/data.md).

Bags are written with the library from synthetic joint states (noise, a moving
segment, joints in another order, the bad inputs), and recorded by the recorder
node from the simulated arm settling at a sequence of torques.
"""
import json
import os

import numpy as np
import pytest

from isl_ros import bag
from isl_ros.learners import load_learner
from isl_ros.tools import fit as fit_tool

NAMES = ['shoulder', 'elbow']


def G(Q):
    """A rigid 2R's gravity torques: exact in the trig basis."""
    Q = np.atleast_2d(Q)
    return np.column_stack([6.0 * np.cos(Q[:, 0]) + 1.5 * np.cos(Q[:, 0] + Q[:, 1]),
                            1.5 * np.cos(Q[:, 0] + Q[:, 1])])


def synthetic_states(n_segments=14, seed=0, rate=100.0, still=1.0, move=0.5, q_noise=0.0, tau_noise=0.0,
                     slow_move=False):
    """t, Q, QD, TAU of an arm going from one still configuration to the next (cosine blends)."""
    rng = np.random.default_rng(seed)
    targets = rng.uniform([-2.5, -1.5], [-0.6, 1.5], (n_segments, 2))
    t, Q, QD, TAU, now, q = [], [], [], [], 0.0, targets[0]
    dt = 1.0 / rate
    for k, goal in enumerate(targets):
        steps = int(move * rate) if k else 0
        for i in range(steps):                       # moving: |qd| well above any tolerance
            s = 0.5 - 0.5 * np.cos(np.pi * (i + 1) / steps)
            ds = 0.5 * np.pi / move * np.sin(np.pi * (i + 1) / steps)
            t.append(now), Q.append(q + s * (goal - q)), QD.append(ds * (goal - q)), TAU.append(G(q + s * (goal - q))[0])
            now += dt
        if slow_move and k == n_segments // 2:        # a long, slow drift: never still
            for i in range(int(2 * rate)):
                t.append(now), Q.append(goal + [0.01 * i * dt, 0.0]), QD.append([0.01, 0.0]), TAU.append(G(goal)[0])
                now += dt
        q = goal
        for _ in range(int(still * rate)):
            t.append(now)
            Q.append(goal + rng.normal(0, q_noise, 2))
            QD.append(rng.normal(0, q_noise, 2))
            TAU.append(G(goal)[0] + rng.normal(0, tau_noise, 2))
            now += dt
    return np.array(t), np.array(Q), np.array(QD), np.array(TAU), targets


def write_bag(path, t, Q, QD, TAU, names=NAMES, topic='/joint_states', storage='mcap', reorder_every=0,
              rename_from=None, drop_effort_at=None, gripper_every=0):
    """A rosbag2 of JointState messages written with the library (stamps = header stamps)."""
    ts = bag.typestore()
    JS, H, T = (ts.types[k] for k in ('sensor_msgs/msg/JointState', 'std_msgs/msg/Header',
                                      'builtin_interfaces/msg/Time'))
    with bag.BagWriter(path, storage) as w:
        w.add_topic(topic, 'sensor_msgs/msg/JointState')
        for i, (ti, q, qd, tau) in enumerate(zip(t, Q, QD, TAU)):
            order = [1, 0] if reorder_every and i % reorder_every == 1 else [0, 1]
            nm = [names[j] for j in order]
            if rename_from is not None and i >= rename_from:
                nm = [x + '_new' for x in nm]
            eff = np.array([], dtype=float) if drop_effort_at is not None and i >= drop_effort_at else tau[order]
            sec = int(ti)
            msg = JS(header=H(stamp=T(sec=100 + sec, nanosec=int(round((ti - sec) * 1e9))), frame_id=''), name=nm,
                     position=q[order], velocity=qd[order], effort=eff)
            w.write(topic, int((100 + ti) * 1e9), ts.serialize_cdr(msg, 'sensor_msgs/msg/JointState'))
            if gripper_every and i % gripper_every == 0:       # another publisher on the same topic
                g = JS(header=msg.header, name=['finger'], position=np.array([0.01]), velocity=np.array([0.0]),
                       effort=np.array([0.0]))
                w.write(topic, int((100 + ti) * 1e9) + 1, ts.serialize_cdr(g, 'sensor_msgs/msg/JointState'))
    return path


def run_fit(tmp_path, bag_path, *extra, out='out'):
    out = tmp_path / out
    code = fit_tool.main(['--bag', str(bag_path), '--out', str(out), '--quiet', *map(str, extra)])
    return code, out


def hull_points(Q, k=3000, seed=1):
    from scipy.spatial import Delaunay
    X = np.random.default_rng(seed).uniform(Q.min(0), Q.max(0), (k, Q.shape[1]))
    return X[Delaunay(Q).find_simplex(X) >= 0]


def test_fit_on_noisy_synthetic_bag_recovers_G_and_reports(tmp_path, capsys):
    t, Q, QD, TAU, targets = synthetic_states(q_noise=2e-5, tau_noise=0.02)
    code, out = run_fit(tmp_path, write_bag(tmp_path / 'bag', t, Q, QD, TAU))
    assert code == 0, capsys.readouterr().err
    report = json.loads((out / 'fit.json').read_text())
    assert report['pairs_found'] == report['pairs_used'] == len(targets)
    assert report['joint_names'] == NAMES and report['stamps'] == 'header'
    model = load_learner(out / 'model.npz')
    assert model.meta['joint_names'] == NAMES and model.meta['samples_applied'] == len(targets)
    assert model.meta['learner'] == 'trig' and model.meta['n_joints'] == 2
    # each pair averages 100 states: torque noise 0.02 / sqrt(100) = 0.002 Nm per pair
    err = np.abs(model.predict(hull_points(targets)) - G(hull_points(targets))).max()
    assert err < 0.02, err
    assert 0.0005 < max(report['residual_rms']) < 0.005, report['residual_rms']
    assert report['n_holdout'] == 3 and max(report['holdout_rms']) < 0.02
    assert (out / 'coverage.png').stat().st_size > 5000 and 'static pairs used | 14' in (out / 'report.md').read_text()


def test_moving_segment_is_no_pair_and_sqlite3_bags_are_read(tmp_path):
    t, Q, QD, TAU, targets = synthetic_states(slow_move=True)
    code, out = run_fit(tmp_path, write_bag(tmp_path / 'bag', t, Q, QD, TAU, storage='sqlite3'))
    assert code == 0
    report = json.loads((out / 'fit.json').read_text())
    assert report['pairs_used'] == len(targets), 'the slow drift (0.01 rad/s) is not still'
    model = load_learner(out / 'model.npz')
    assert np.abs(model.predict(targets) - G(targets)).max() < 1e-6, 'exact data, exact basis'
    code, out = run_fit(tmp_path, tmp_path / 'bag', '--learner', 'llm', out='llm')
    llm = load_learner(out / 'model.npz')
    assert code == 0 and llm.kind == 'llm' and llm.local_fit == 'rls' and llm.meta['learner'] == 'llm'
    rep = json.loads((out / 'fit.json').read_text())
    assert rep['n_holdout'] == 3 and len(rep['holdout_rms']) == 2, 'measured, however poor: 14 pairs for an LLM'


def test_joints_listed_in_another_order_are_matched_by_name(tmp_path):
    t, Q, QD, TAU, _ = synthetic_states(q_noise=1e-5, tau_noise=0.01, seed=3)
    _, out_a = run_fit(tmp_path, write_bag(tmp_path / 'a', t, Q, QD, TAU), out='a_out')
    _, out_b = run_fit(tmp_path, write_bag(tmp_path / 'b', t, Q, QD, TAU, reorder_every=3), out='b_out')
    rep = json.loads((out_b / 'fit.json').read_text())
    assert rep['reordered'] == len(t[1::3]) and rep['joint_names'] == NAMES
    a, b = load_learner(out_a / 'model.npz'), load_learner(out_b / 'model.npz')
    assert np.array_equal(a.coef_, b.coef_)
    # --joints imposes another order: the model's outputs follow it
    _, out_c = run_fit(tmp_path, tmp_path / 'b', '--joints', 'elbow', 'shoulder', out='c_out')
    c = load_learner(out_c / 'model.npz')
    assert c.meta['joint_names'] == ['elbow', 'shoulder']
    q = np.array([[-1.2, 0.4]])
    assert np.allclose(c.predict(q[:, ::-1])[0, ::-1], a.predict(q)[0], atol=1e-9)


def test_another_publisher_on_the_topic_is_skipped_once_the_joints_are_named(tmp_path, capsys):
    t, Q, QD, TAU, targets = synthetic_states()
    path = write_bag(tmp_path / 'bag', t, Q, QD, TAU, gripper_every=10)
    code, _ = run_fit(tmp_path, path)
    assert code == 2 and '--joints selects' in capsys.readouterr().err
    code, out = run_fit(tmp_path, path, '--joints', *NAMES)
    rep = json.loads((out / 'fit.json').read_text())
    assert code == 0 and rep['other_joints'] == len(t[::10]) and rep['pairs_used'] == len(targets)


@pytest.mark.parametrize('case, message', [
    ('no_topic', "no topic '/joint_states'; JointState topics in the bag: ['/arm/joint_states']"),
    ('no_efforts', 'has efforts'),
    ('renamed', 'joints renamed half-way'),
    ('nan', 'non_finite'),
    ('too_few', 'the trig learner needs at least 9'),
    ('not_a_bag', 'not a readable rosbag'),
])
def test_bad_input_exits_2_with_a_message_and_writes_no_model(tmp_path, capsys, case, message):
    t, Q, QD, TAU, _ = synthetic_states(n_segments=5 if case == 'too_few' else 12)
    kwargs = {'no_topic': {'topic': '/arm/joint_states'}, 'no_efforts': {'drop_effort_at': 0},
              'renamed': {'rename_from': len(t) // 2}}.get(case, {})
    if case == 'nan':
        Q[50, 1] = np.nan                              # in the middle of the first still second
    if case == 'not_a_bag':
        path = tmp_path / 'bag'
        path.mkdir()
        (path / 'metadata.yaml').write_text('not: [a bag')
    else:
        path = write_bag(tmp_path / 'bag', t, Q, QD, TAU, **kwargs)
    code, out = run_fit(tmp_path, path)
    err = capsys.readouterr().err
    assert code == 2 and message in err, err
    assert not (out / 'model.npz').exists() and not out.exists()
    if case == 'nan':                                  # dropped and counted on request
        code, out = run_fit(tmp_path, path, '--skip-bad')
        rep = json.loads((out / 'fit.json').read_text())
        assert code == 0 and rep['bad_states']['non_finite'] == 1
        assert rep['pairs_used'] == 13, 'the NaN state splits one segment; both halves are longer than dwell'


def record_arm_settling(graph, path, torques, hold=8.0, rtf=10.0):
    """The simulated 2R commanded each torque for ``hold`` sim seconds, /joint_states recorded by the recorder."""
    from sensor_msgs.msg import JointState
    from std_msgs.msg import Float64MultiArray
    from isl_ros import wire
    from isl_ros.nodes.arm import ArmNode
    from isl_ros.nodes.recorder import RecorderNode
    graph.add(ArmNode, parameters={'robot': '2r', 'real_time_factor': rtf})
    rec = graph.add(RecorderNode, parameters={'out': str(path), 'topics': [wire.JOINT_STATES],
                                              'learning_topics': False, 'discovery_period': 0.05})
    client = graph.node('operator')
    pub = client.create_publisher(Float64MultiArray, wire.EFFORT_COMMANDS, wire.STATE)
    now = {}
    client.create_subscription(JointState, wire.JOINT_STATES, lambda m: now.update(
        t=m.header.stamp.sec + 1e-9 * m.header.stamp.nanosec), 10)
    assert graph.spin_until(lambda: '/joint_states' in rec.types and pub.get_subscription_count() and 't' in now, 10)
    for tau in torques:
        pub.publish(Float64MultiArray(data=[float(x) for x in tau]))
        start = now['t']
        assert graph.spin_until(lambda: now['t'] - start >= hold, 30)
    return rec.close()


def test_fit_on_a_bag_recorded_from_the_simulated_arm_matches_its_G(ros_graph, tmp_path, capsys):
    """Ground truth picks the commanded torques (the operator's choice) and judges the model, nothing else."""
    from isl_ros.nodes.learner import LearnerNode
    from isl_ros.sim.ground_truth import GroundTruth
    from isl_ros.sim.robots import load_spec
    gt = GroundTruth(load_spec('2r'))
    rng = np.random.default_rng(0)
    Q = [q for q in np.array([-np.pi / 2, 0.0]) + rng.uniform([-1.0, -1.2], [1.0, 1.2], (60, 2)) if gt.is_stable(q)]
    targets = np.array(Q[:13])
    counts = record_arm_settling(ros_graph, tmp_path / 'bag', gt.gravity_torque(targets))
    assert counts['/joint_states'] > 13 * 8 * 10, counts   # up to 25 states per sim s (fewer when the arm lags)
    code, out = run_fit(tmp_path, tmp_path / 'bag', '--robot', '2r')
    assert code == 0, capsys.readouterr().err
    rep = json.loads((out / 'fit.json').read_text())
    assert rep['pairs_used'] == 13 and rep['joint_names'] == ['joint1', 'joint2']
    assert rep['joint_range']['from'] == 'robot limits'
    pairs = np.loadtxt(out / 'pairs.csv', delimiter=',', skiprows=1)
    Qp, Tp = pairs[:, 3:5], pairs[:, 5:7]
    assert np.abs(Qp - targets).max() < 1e-3, 'one pair per commanded torque, where the arm came to rest'
    # Tolerance: the trig basis is exact for the rigid 2R, so the fit is only as wrong as its pairs.  A
    # pair's torque is the applied one (exact); its q is the mean over the still segment, which begins
    # once |qd| < vel_tol (1e-3 rad/s) and so carries a little of the settling tail (e_pair, per joint).
    # A least-squares fit on an exact basis errs at x by h(x)^T e with h(x) = Phi (Phi^T Phi)^-1 phi(x)
    # (Phi: the pairs' features), so |error_j(x)| <= |h(x)|_1 max_i |e_ij|: the bound is computed from the
    # pair configurations alone.  And in absolute terms: below 1e-3 Nm (1e-4 of the largest |G|, 11.8 Nm).
    from isl_ros.learners.trig import trig_features
    e_pair = np.abs(Tp - gt.gravity_torque(Qp)).max(axis=0)
    assert e_pair.max() < 1e-3, e_pair
    model = load_learner(out / 'model.npz')
    X = hull_points(Qp)
    Phi = trig_features(Qp, model.features)
    H = Phi @ np.linalg.solve(Phi.T @ Phi, trig_features(X, model.features).T)      # (pairs, points)
    bound = np.abs(H).sum(axis=0)[:, None] * e_pair[None, :]
    err = np.abs(model.predict(X) - gt.gravity_torque(X))
    assert np.all(err <= bound * 1.01 + 1e-9), (err.max(axis=0), bound.max(axis=0))
    assert err.max() < 1e-3, err.max(axis=0)
    # the model file is the learner's: evaluate judges it, the learner node resumes from it
    from isl_ros.tools import evaluate
    assert evaluate.main(['--model', str(out / 'model.npz'), '--out', str(tmp_path / 'eval')]) == 0
    assert json.loads((tmp_path / 'eval' / 'metrics.json').read_text())
    learner = ros_graph.add(LearnerNode, name='learner', parameters={
        'learner': 'trig', 'robot': '2r', 'model_path': str(out / 'model.npz'), 'checkpoint_period': 0.0})
    assert learner.load_error == '' and learner.samples_applied == 13
    assert learner.joint_names == ['joint1', 'joint2'] and learner.sst_rows is not None
    assert np.array_equal(learner.model.coef_, model.coef_)
