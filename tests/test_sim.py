"""Simulator (no ROS): URDF statics, settling, limits, friction, errors."""
import math

import numpy as np
import pytest

from isl_ros.sim.arm_sim import ArmSim
from isl_ros.sim.ground_truth import GroundTruth
from isl_ros.sim.robots import ROBOTS, load_spec, parse_urdf

import xml.etree.ElementTree as ET


@pytest.fixture(scope='module')
def gts():
    return {name: GroundTruth(spec) for name, spec in ROBOTS.items()}


def _urdf_mass_com(path, link):
    inertial = ET.parse(path).getroot().find(f"link[@name='{link}']/inertial")
    m = float(inertial.find('mass').get('value'))
    com = [float(v) for v in inertial.find('origin').get('xyz').split()]
    return m, com


def test_2r_gravity_matches_closed_form(gts):
    path = ROBOTS['2r'].urdf
    m1, c1 = _urdf_mass_com(path, 'link1')
    m2, c2 = _urdf_mass_com(path, 'link2')
    l1 = float(ET.parse(path).getroot().find("joint[@name='joint2']/origin").get('xyz').split()[0])
    g = 9.81
    rng = np.random.default_rng(0)
    Q = rng.uniform(-math.pi, math.pi, (50, 2))
    q1, q12 = Q[:, 0], Q[:, 0] + Q[:, 1]
    tau2 = g * m2 * c2[0] * np.cos(q12)
    tau1 = g * (m1 * c1[0] + m2 * l1) * np.cos(q1) + tau2
    G = gts['2r'].gravity_torque(Q)
    np.testing.assert_allclose(G, np.c_[tau1, tau2], atol=1e-9)
    # plane convention: q = 0 stretched along +x, q1 = +pi/2 points up (paper y)
    xy = gts['2r'].ee_position_plane([[0.0, 0.0], [math.pi / 2, 0.0]])
    np.testing.assert_allclose(xy, [[0.9, 0.0], [0.0, 0.9]], atol=1e-6)


@pytest.mark.parametrize('name', ['2r', '3r', '4r'])
def test_home_is_stable_and_inside_limits(name, gts):
    spec = ROBOTS[name]
    assert np.all(spec.home > spec.lower) and np.all(spec.home < spec.upper)
    assert gts[name].is_stable(spec.home)


def test_unstable_targets_are_reported(gts):
    assert not gts['2r'].is_stable([math.pi / 2, 0.0])      # upright
    assert not gts['2r'].is_stable([0.0, 0.0])              # horizontal: dG/dq singular
    assert gts['2r'].is_stable([-math.pi / 2, 0.0])
    assert not gts['3r'].is_stable([math.pi, 0.0, 0.0])     # arm straight up


def _stable_target(gt, spec, rng, min_eig=0.5, radius=0.6):
    for _ in range(1000):
        q = spec.home + rng.uniform(-radius, radius, spec.n)
        if np.all(q > spec.lower + 0.05) and np.all(q < spec.upper - 0.05) \
                and gt.stiffness_eigenvalues(q).min() > min_eig:
            return q
    raise AssertionError('no stable target found')


@pytest.mark.parametrize('name', ['2r', '3r', '4r'])
def test_commanding_exact_G_settles_at_target(name, gts):
    spec, gt = ROBOTS[name], gts[name]
    sim = ArmSim(spec)
    rng = np.random.default_rng(1)
    for _ in range(3):
        q_star = _stable_target(gt, spec, rng, min_eig=0.1 if name == '4r' else 0.5)
        # start 0.1 rad away (a large jump from home may overshoot into a limit: physics)
        sim.reset(np.clip(q_star + rng.uniform(-0.1, 0.1, spec.n), spec.lower, spec.upper))
        r = sim.settle(gt.gravity_torque(q_star), max_time=30.0)
        assert r.status == 'settled', r
        assert np.abs(r.q - q_star).max() < 1e-4
        assert np.all(np.abs(r.qd) < 5e-5) and not r.clamped.any()
    sim.close()


def test_zero_torque_hangs_2r():
    sim = ArmSim(ROBOTS['2r'])
    sim.reset([-1.2, 0.5])
    r = sim.settle(np.zeros(2), max_time=30.0)
    assert r.status == 'settled'
    np.testing.assert_allclose(r.q, [-math.pi / 2, 0.0], atol=1e-4)


def test_joint_limit_is_detected_and_enforced():
    spec = ROBOTS['3r']
    sim = ArmSim(spec)
    # push the elbow hard against its lower limit (0 rad)
    r = sim.settle([0.0, 0.0, -20.0], max_time=5.0)
    assert r.status == 'joint_limit'
    assert sim.at_limit()[2]
    sim.step(200)          # pybullet keeps the joint at its limit
    q, _ = sim.state()
    assert q[2] >= spec.lower[2] - 1e-9
    # a 2R pushed over the top rests against +-pi: joint_limit, never 'settled'
    sim2 = ArmSim(ROBOTS['2r'])
    r = sim2.settle([30.0, 0.0], max_time=10.0)
    assert r.status == 'joint_limit'


def test_clamping_reported():
    sim = ArmSim(ROBOTS['2r'], torque_limits=[5.0, 1.0])
    applied, clamped = sim.set_torque([10.0, -0.5])
    np.testing.assert_allclose(applied, [5.0, -0.5])
    assert clamped.tolist() == [True, False]


def test_friction_holds_an_unstable_configuration(gts):
    gt = gts['2r']
    q_up = np.array([math.pi / 2 - 0.3, 0.2])       # above the joints: unstable without friction
    assert not gt.is_stable(q_up)
    G = gt.gravity_torque(q_up)
    sim = ArmSim(ROBOTS['2r'], friction=1.0)
    sim.reset(q_up)
    sim.set_torque(G + np.array([0.5, -0.5]))       # within the friction band
    sim.step(int(2 * sim.physics_rate))
    # KNOWN LIMITATION: pybullet's velocity-motor friction lets joint 2 creep at ~7e-4 rad/s
    # when joint 1 carries an excess torque, so 'held' here means within 3e-3 rad over 2 s.
    assert np.abs(sim.state()[0] - q_up).max() < 3e-3
    # without friction the same torque lets it fall far away
    sim0 = ArmSim(ROBOTS['2r'])
    sim0.reset(q_up)
    sim0.set_torque(G + np.array([0.5, -0.5]))
    sim0.step(int(2 * sim0.physics_rate))
    assert np.abs(sim0.state()[0] - q_up).max() > 0.1


def test_instances_coexist(gts):
    a, b = ArmSim(ROBOTS['2r']), ArmSim(ROBOTS['4r'])
    gt = gts['2r']
    q1 = np.array([-1.2, 0.3])
    ra = a.settle(gt.gravity_torque(q1))
    b.settle(np.zeros(4), max_time=1.0)
    a2 = ArmSim(ROBOTS['2r'])
    assert np.abs(ra.q - q1).max() < 1e-4
    np.testing.assert_allclose(a2.state()[0], ROBOTS['2r'].home)
    a.close()
    b.close()
    a2.close()


def test_bad_robot_and_urdf(tmp_path):
    with pytest.raises(ValueError, match='unknown robot'):
        load_spec('7r')
    with pytest.raises(ValueError, match='not found'):
        load_spec(urdf=str(tmp_path / 'missing.urdf'))
    bad = tmp_path / 'bad.urdf'
    bad.write_text('<robot><link name="a"/><joint name="j" type="revolute"><parent link="a"/>')
    with pytest.raises(ValueError, match='not valid XML'):
        load_spec(urdf=str(bad))
    with pytest.raises(ValueError, match='home'):
        load_spec('2r', home=[0.0])


def test_custom_urdf_defaults():
    spec = load_spec(urdf=ROBOTS['3r'].urdf)
    np.testing.assert_allclose(spec.home, [0.0, 0.0, 0.0])
    assert spec.ee_link == 'hand' and spec.n == 3
    assert parse_urdf(ROBOTS['4r'].urdf)['joint_names'][2] == 'shoulder_yaw'


def test_pd_hold_measures_the_static_torque_anywhere_2r():
    """hold(): a stiff PD holds even unstable configurations; its torque is G(q) at the settled q."""
    from isl_ros.sim.arm_sim import ArmSim
    from isl_ros.sim.ground_truth import GroundTruth
    from isl_ros.sim.robots import load_spec
    spec = load_spec('2r')
    sim, gt = ArmSim(spec), GroundTruth(spec)
    rng = np.random.default_rng(5)
    for _ in range(5):
        q = rng.uniform(spec.lower + 0.3, spec.upper - 0.3)
        sim.reset(q)
        t0 = sim.time
        r = sim.hold(q, kp=100.0, kd=5.0)
        assert r.status == 'settled'
        assert np.abs(r.tau_applied - gt.gravity_torque(r.q)).max() < 1e-3
        assert sim.time > t0
    q = np.array([0.5, 0.3])                  # above the base: unstable open loop
    sim.reset(q)
    r = sim.hold(q, kp=100.0, kd=5.0, tau_ff=gt.gravity_torque(q))
    assert r.status == 'settled' and np.abs(r.q - q).max() < 1e-6, 'exact feed-forward: no offset'
