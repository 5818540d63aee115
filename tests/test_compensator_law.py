"""The compensator's pieces without ROS: joint matching by name, the law, the safety gate, model checks, model bytes."""
import math

import numpy as np
import pytest

from isl_ros.compensation import (JointMatcher, ModelMismatch, ModelView, Rejected, UnsafeCommand,
                                  VelocityEstimate, check_model, control_torque, safe_command)
from isl_ros.learners import make_learner

J = ['shoulder', 'elbow']


def _rejected(reason, fn, *args, **kwargs):
    with pytest.raises(Rejected) as info:
        fn(*args, **kwargs)
    assert info.value.reason == reason, str(info.value)


def test_state_matched_by_name_whatever_the_order_and_extra_joints():
    m = JointMatcher(J)
    q, qd = m.state(['gripper', 'elbow', 'shoulder'], [9.0, 2.0, 1.0], [0.9, 0.2, 0.1])
    assert q.tolist() == [1.0, 2.0] and qd.tolist() == [0.1, 0.2]
    q, qd = m.state(['elbow', 'shoulder'], [2.0, 1.0])
    assert q.tolist() == [1.0, 2.0] and qd is None


def test_empty_joints_take_the_first_state_order():
    m = JointMatcher()
    assert m.joints is None
    m.state(['b', 'a'], [1.0, 2.0])
    assert m.joints == ['b', 'a']
    _rejected('missing_joint', m.state, ['a'], [1.0])


@pytest.mark.parametrize('names,pos,vel,eff,reason', [
    (['elbow'], [1.0], [], [], 'missing_joint'),
    (['shoulder', 'shoulder', 'elbow'], [1.0, 1.0, 2.0], [], [], 'repeated_name'),
    ([], [1.0, 2.0], [], [], 'no_names'),
    (J, [1.0], [], [], 'sizes'),
    (J, [1.0, 2.0], [0.0], [], 'sizes'),
    (J, [1.0, 2.0], [], [0.0, 0.0, 0.0], 'sizes'),
    (J, [1.0, math.nan], [], [], 'non_finite'),
    (J, [1.0, 2.0], [math.inf, 0.0], [], 'non_finite'),
    (J, [1.0, 2.0], [], [-math.inf, 0.0], 'non_finite'),
    (J, [1e300, 2.0], [], [], 'implausible'),
    (J, [1.0, 2.0], [0.0, 1e300], [], 'implausible'),
])
def test_bad_states_are_rejected_with_a_reason(names, pos, vel, eff, reason):
    _rejected(reason, JointMatcher(J, 100.0, 100.0).state, names, pos, vel, eff)


def test_references_by_name_partial_only_with_a_base():
    m = JointMatcher(J)
    assert m.reference(['elbow', 'shoulder'], [2.0, 1.0]).tolist() == [1.0, 2.0]
    assert m.reference(['elbow'], [5.0], base=[1.0, 2.0]).tolist() == [1.0, 5.0]
    _rejected('partial', m.reference, ['elbow'], [5.0])
    _rejected('unknown_joint', m.reference, ['elbow', 'wrist'], [5.0, 1.0], base=[1.0, 2.0])
    _rejected('non_finite', m.reference, J, [math.nan, 1.0])
    _rejected('repeated_name', m.reference, ['elbow', 'elbow'], [1.0, 1.0])
    _rejected('no_joints_yet', JointMatcher().reference, J, [1.0, 2.0])


def test_velocity_estimated_on_stamps_when_missing():
    v = VelocityEstimate()
    assert v.update(1.0, [0.0, 0.0]).tolist() == [0.0, 0.0]
    assert v.update(1.5, [0.5, -1.0]) == pytest.approx([1.0, -2.0])
    assert v.update(1.5, [0.7, -1.0]).tolist() == [0.0, 0.0]          # same stamp: no estimate
    assert v.update(2.0, [0.0, 0.0], [3.0, 4.0]).tolist() == [3.0, 4.0]


def test_control_law():
    g, q, qd, q_ref = np.array([1.0, 2.0]), np.array([0.1, 0.2]), np.array([1.0, -1.0]), np.array([0.3, 0.0])
    assert control_torque('compensate', g, q, qd, q_ref, 5.0, 0.5).tolist() == [1.0, 2.0]
    assert control_torque('hold', g, q, qd, q_ref, np.array([5.0, 10.0]), 0.5) == pytest.approx(
        [1.0 + 1.0 - 0.5, 2.0 - 2.0 + 0.5])
    with pytest.raises(ValueError):
        control_torque('impedance', g, q, qd, q_ref, 5.0, 0.5)


def test_safe_command_clamps_counts_and_refuses():
    c = safe_command([1.0, -30.0, 3.0], 3, [10.0, 10.0, 2.0])
    assert c.data == [1.0, -10.0, 2.0] and c.clamped.tolist() == [False, True, True]
    assert safe_command([1e200, 0.0], 2).data == [1e200, 0.0]                # no limits: finite only
    for bad in ([1.0, math.nan], [math.inf, 0.0], [1.0], [1.0, 2.0, 3.0], [], 'ab', None, [[1.0, 2.0], [3.0, 4.0]]):
        with pytest.raises(UnsafeCommand):
            safe_command(bad, 2, [5.0, 5.0])
    for limits in ([5.0], [5.0, -1.0], [5.0, math.inf], [5.0, math.nan]):
        with pytest.raises(UnsafeCommand):
            safe_command([1.0, 1.0], 2, limits)


def test_safe_command_fuzz_never_lets_anything_unsafe_through():
    """Seeded fuzz: whatever goes in, what comes out is n finite values within the limits, or nothing."""
    rng = np.random.default_rng(7)
    specials = np.array([np.nan, np.inf, -np.inf, 1e300, -1e300, 0.0, -0.0, 5e-324])
    out = refused = 0
    for _ in range(5000):
        n = int(rng.integers(1, 8))
        size = n if rng.random() < 0.8 else int(rng.integers(0, 10))
        tau = rng.normal(0, 10 ** rng.uniform(-3, 4), size)
        mask = rng.random(size) < 0.1
        tau[mask] = rng.choice(specials, mask.sum())
        limits = None if rng.random() < 0.2 else rng.uniform(0.1, 50, n)
        try:
            c = safe_command(tau, n, limits)
        except UnsafeCommand:
            refused += 1
            continue
        out += 1
        d = np.array(c.data)
        assert d.shape == (n,) and np.all(np.isfinite(d))
        if limits is not None:
            assert np.all(np.abs(d) <= limits)
    assert out > 1000 and refused > 1000


def _trig(n, tau_home, names=None):
    m = make_learner('trig', n, tau_home=tau_home)
    m.meta = {} if names is None else {'joint_names': names}
    return m


def test_model_view_reorders_to_the_model_joint_order():
    m = make_learner('trig', 2)
    Q = np.random.default_rng(0).uniform(-3, 3, (60, 2))
    m.partial_fit(Q, np.column_stack([np.cos(Q[:, 0]), 2 * np.sin(Q[:, 1])]))   # model order: shoulder, elbow
    m.meta = {'joint_names': ['shoulder', 'elbow']}
    v = check_model(m, ['elbow', 'shoulder'])                                    # commands in the other order
    q = np.array([0.3, 1.1])                                                     # elbow, shoulder
    assert v.predict(q) == pytest.approx([2 * np.sin(0.3), np.cos(1.1)], abs=1e-6)
    assert v.to_model_order([10.0, 20.0]).tolist() == [20.0, 10.0]


def test_models_for_other_joints_are_refused():
    with pytest.raises(ModelMismatch, match='joints'):
        check_model(_trig(2, [1.0, 2.0], ['a', 'b']), ['a', 'c'])
    with pytest.raises(ModelMismatch, match='3 joints'):
        check_model(_trig(3, [1.0, 2.0, 3.0]), ['a', 'b'])
    assert check_model(_trig(2, [1.0, 2.0]), ['x', 'y']).predict([0.0, 0.0]) == pytest.approx([1.0, 2.0])


def test_a_model_predicting_nan_is_refused():
    class Broken:
        n_joints = 2
        meta = {}

        def predict(self, X):
            return np.full((1, 2), np.nan)
    with pytest.raises(ModelMismatch, match='finite'):
        check_model(Broken(), ['a', 'b'])
    assert not np.all(np.isfinite(ModelView(Broken(), ['a', 'b']).predict([0.0, 0.0])))


def test_model_bytes_go_through_the_file_validation(tmp_path):
    from isl_ros.ros.model_stream import load_model_bytes, model_bytes
    m = _trig(2, [1.5, -0.5], ['a', 'b'])
    data = model_bytes(m, {'joint_names': ['a', 'b'], 'samples_applied': 7})
    back = load_model_bytes(data, 'topic:/isl/model')
    assert back.meta['samples_applied'] == 7 and back.predict(np.zeros((1, 2)))[0] == pytest.approx([1.5, -0.5])
    m.save(tmp_path / 'm.npz', meta={'joint_names': ['a', 'b']})
    assert (tmp_path / 'm.npz').read_bytes()[:2] == data[:2] == b'PK'
    for bad in (b'', b'not a model', data[: len(data) // 2]):
        with pytest.raises(ValueError, match='topic:/isl/model'):
            load_model_bytes(bad, 'topic:/isl/model')
