"""URDF kinematics (no masses): forward kinematics and tip Jacobian against pybullet and closed form."""
import numpy as np
import pytest

from isl_ros.kinematics import Kinematics
from isl_ros.sim.robots import load_spec


@pytest.mark.parametrize('robot', ['2r', '3r', '4r'])
def test_forward_kinematics_and_jacobian_match_pybullet(robot):
    from isl_ros.sim.ground_truth import GroundTruth        # evaluation side, as the reference
    spec = load_spec(robot)
    kin = Kinematics.from_spec(spec)
    gt = GroundTruth(spec)
    try:
        Q = np.random.default_rng(0).uniform(spec.lower, spec.upper, (20, spec.n))
        assert np.abs(kin.ee_position(Q) - gt.ee_position(Q)).max() < 1e-7     # pybullet's FK is float32-exact
        for q in Q[:5]:
            np.testing.assert_allclose(kin.ee_jacobian(q), gt.ee_jacobian(q), atol=1e-9)
            eps, num = 1e-6, np.empty((3, spec.n))
            for j in range(spec.n):
                d = np.zeros(spec.n)
                d[j] = eps
                num[:, j] = (kin.ee_position(q + d) - kin.ee_position(q - d)) / (2 * eps)
            np.testing.assert_allclose(kin.ee_jacobian(q), num, atol=1e-8)
    finally:
        gt.close()
    assert kin.n == spec.n and np.array_equal(kin.lower, spec.lower) and np.array_equal(kin.upper, spec.upper)


def test_2r_closed_form_exactly():
    kin = Kinematics.from_spec(load_spec('2r'))
    Q = np.random.default_rng(1).uniform(-3, 3, (30, 2))
    x = 0.5 * np.cos(Q[:, 0]) + 0.4 * np.cos(Q.sum(1))
    z = 0.5 * np.sin(Q[:, 0]) + 0.4 * np.sin(Q.sum(1))
    np.testing.assert_allclose(kin.ee_position(Q), np.stack([x, 0 * x, z], 1), atol=1e-14)
    assert kin.ee_position(Q[0]).shape == (3,)


def test_reads_no_masses_and_rejects_bad_input(tmp_path):
    """The same joints with different (or no) inertials give the same kinematics."""
    src = load_spec('2r').urdf
    text = open(src).read()
    import re
    stripped = re.sub(r'<inertial>.*?</inertial>', '', text, flags=re.S)
    heavy = text.replace('<mass value="2"/>', '<mass value="200"/>')
    p1, p2 = tmp_path / 'a.urdf', tmp_path / 'b.urdf'
    p1.write_text(stripped)
    p2.write_text(heavy)
    q = np.array([0.3, -0.7])
    a, b, c = Kinematics(src), Kinematics(str(p1)), Kinematics(str(p2))
    np.testing.assert_array_equal(a.ee_position(q), b.ee_position(q))
    np.testing.assert_array_equal(a.ee_jacobian(q), c.ee_jacobian(q))
    with pytest.raises(ValueError):
        a.ee_position([0.1, 0.2, 0.3])
    with pytest.raises(ValueError):
        a.ee_jacobian([np.nan, 0.0])
