"""The arm client through ros2_control's standard topics alone (interface standard).

Against the simulated arm with sim_services false (faster than real time, PD holds closed
through the topics) and against the independent Pinocchio arm (tests/support/pin_arm.py):
every request kind, static pairs, joint limits from positions, homing physically, joints
matched by name, and the one gate every command passes.
"""
import os
import sys

import numpy as np
import pytest
from sensor_msgs.msg import JointState
from std_msgs.msg import Float64MultiArray

from isl_ros import wire
from isl_ros.effort_control import Tuning
from isl_ros.nodes.arm import ArmNode
from isl_ros.ros.arm_client import ArmClient, ArmGaveUp, StandardOptions
from isl_ros.ros.standard_backend import STANDARD_ARM
from isl_ros.sim.ground_truth import GroundTruth
from isl_ros.sim.robots import ROBOTS

sys.path.insert(0, os.path.join(os.path.dirname(__file__), 'support'))
from pin_arm import PinArmNode  # noqa: E402

SPEC = ROBOTS['2r']
GT = GroundTruth(SPEC)
RTF = 20.0


def _arm(ros_graph, **kw):
    # lockstep: a hold closed through the topics acts one state late at 20x (free-running, a loaded
    # machine's DDS latency times 20 is tens of ms of sim time, and the PD holds go unstable)
    return ros_graph.add(ArmNode, parameters={'robot': '2r', 'real_time_factor': RTF, 'lockstep': True,
                                              **STANDARD_ARM, **kw})


def _client(ros_graph, name='std_client', **kw):
    c = ArmClient(ros_graph.node(name), 'standard', standard=StandardOptions.from_spec(SPEC), **kw)
    assert ros_graph.spin_until(c.ready, 10) and c.n == 2
    return c


def _wait(ros_graph, c, start, timeout=30):
    return c.wait(lambda t: ros_graph.executor.spin_once(timeout_sec=t), start, timeout=timeout)


def _commands(ros_graph):
    got = []
    ros_graph.node('command_listener').create_subscription(Float64MultiArray, wire.EFFORT_COMMANDS,
                                                            lambda m: got.append(list(m.data)), 1000)
    return got


def test_every_request_kind_through_the_two_topics(ros_graph):
    arm = _arm(ros_graph)
    sent = _commands(ros_graph)
    c = _client(ros_graph)
    q_star = np.array([-1.3, 0.4])
    out = _wait(ros_graph, c, lambda done: c.settle(GT.gravity_torque(q_star), done))
    assert out.settled and np.abs(out.q - q_star).max() < 2e-4
    assert np.allclose(out.tau_applied, GT.gravity_torque(out.q), atol=2e-4), 'a settled state is a static pair'
    q_up = np.array([0.5, 1.0])                    # unstable open loop: PD + feed-forward through the topics
    held = _wait(ros_graph, c, lambda done: c.hold(q_up, GT.gravity_torque(q_up), done, teleport=True))
    assert held.settled and np.abs(held.q - q_up).max() < 1e-3
    assert np.allclose(held.tau_applied, GT.gravity_torque(held.q), atol=1e-3), 'a held pair is a static pair'
    prof = _wait(ros_graph, c, lambda done: c.step_profile([[3.0, 0.5], [0.0, 0.0]], 0.2, done))
    assert [o.status for o in prof] == ['moving', 'moving']
    assert prof[1].sim_time - prof[0].sim_time == pytest.approx(0.2, abs=0.03), 'rows timed on the stamps'
    limit = _wait(ros_graph, c, lambda done: c.settle([1e3, 0.0], done))
    assert limit.status == 'joint_limit' and limit.clamped and abs(abs(limit.q[0]) - np.pi) < 2e-3
    # from the limit tau_home alone cannot bring it back: homing is a PD hold there, then tau_home
    home = _wait(ros_graph, c, lambda done: c.reset(SPEC.home, done, tau_ff=[0.0, 0.0]))
    assert home.settled and np.abs(home.q - SPEC.home).max() < 2e-3
    assert arm.rejects.total == 0 and arm.cmd_received == len(sent) > 100, 'one command per state, all valid'
    assert c.counters['requests'] == 5 and c.counters['reset_rows'] == 1 and c.counters['robot_time_s'] > 5
    topics = {name for name, _ in ros_graph.nodes[0].get_topic_names_and_types()}
    assert not any(t.startswith('/arm/') for t in topics), topics


def test_nothing_unsafe_is_ever_published(ros_graph):
    _arm(ros_graph)
    sent = _commands(ros_graph)
    reasons = []
    c = _client(ros_graph, on_give_up=reasons.append)
    with pytest.raises(ArmGaveUp, match='unsafe torque not sent'):
        _wait(ros_graph, c, lambda done: c.settle([float('nan'), 0.0], done))
    with pytest.raises(ArmGaveUp, match='unsafe'):
        _wait(ros_graph, c, lambda done: c.hold([0.1, 0.2], [float('inf'), 0.0], done))
    out = _wait(ros_graph, c, lambda done: c.settle([-500.0, 50.0], done))        # clamped, then sent
    ros_graph.spin_for(0.2)
    assert out.clamped and len(reasons) == 2 and c.backend.counters['unsafe'] == 2
    data = np.array(sent)
    assert data.shape[1] == 2 and np.all(np.isfinite(data))
    assert np.all(np.abs(data) <= SPEC.torque_limits + 1e-12) and np.any(np.abs(data) == SPEC.torque_limits)


def test_joints_matched_by_name_and_bad_states_rejected(ros_graph):
    """A broadcaster may list joints in another order, with others mixed in; NaN states are dropped."""
    node = ros_graph.node('fake_arm')
    pub = node.create_publisher(JointState, wire.JOINT_STATES, wire.STATE)
    node.create_subscription(Float64MultiArray, wire.EFFORT_COMMANDS, lambda m: None, wire.STATE)
    rejected = []
    c = ArmClient(ros_graph.node('c'), 'standard', standard=StandardOptions.from_spec(SPEC), arm_node='',
                  on_reject=lambda topic, why: rejected.append(why))

    def send(names, pos, t):
        js = JointState(name=names, position=pos, velocity=[0.0] * len(pos), effort=[0.0] * len(pos))
        js.header.stamp.sec = t
        pub.publish(js)
    send(['gripper', 'joint2', 'joint1'], [0.01, 0.2, -1.0], 1)
    assert ros_graph.spin_until(lambda: c.backend.state is not None, 5)
    assert c.n == 2 and c.backend.state.q.tolist() == [-1.0, 0.2]
    send(['joint2', 'joint1'], [float('nan'), -1.0], 2)
    send(['joint1'], [-1.0], 3)
    assert ros_graph.spin_until(lambda: len(rejected) == 2, 5)
    assert 'NaN' in rejected[0] and 'lacks' in rejected[1] and c.backend.state.t == 1.0
    assert c.ready(), 'ready: a joint state and a subscriber of the commands'


def test_the_independent_pinocchio_arm_through_the_same_backend(ros_graph):
    """Not pybullet, masses 30 % off its URDF: static pairs are its own gravity torques."""
    pin = ros_graph.add(PinArmNode, parameters={'urdf': SPEC.urdf, 'real_time_factor': 10.0, 'mass_scale': 1.3,
                                                'home': [-1.5, 0.3]})
    c = ArmClient(ros_graph.node('c'), 'standard', standard=StandardOptions.from_spec(SPEC, Tuning(vel_tol=1e-4)))
    assert ros_graph.spin_until(c.ready, 10)
    q = np.array([0.4, -0.8])                       # unstable: held, then the pair is measured
    held = _wait(ros_graph, c, lambda done: c.hold(q, np.zeros(2), done), timeout=60)
    assert held.settled and np.allclose(held.tau_applied, pin.dyn.gravity(held.q), atol=2e-3)
    assert not np.allclose(held.tau_applied, GT.gravity_torque(held.q), atol=0.1), 'its masses are not the URDF\'s'
    out = _wait(ros_graph, c, lambda done: c.reset([-1.2, 0.5], done, tau_ff=pin.dyn.gravity([-1.2, 0.5])))
    assert out.settled and np.abs(out.q - [-1.2, 0.5]).max() < 1e-3
