"""ArmNode over ROS: commands, joint states, settle service, rejects, limits, parameters."""
import math

import numpy as np
import pytest
from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus
from sensor_msgs.msg import JointState
from std_msgs.msg import Float64MultiArray

from isl_ros import wire
from isl_ros.nodes.arm import ArmNode
from isl_ros.ros.params import ParameterError
from isl_ros.sim.ground_truth import GroundTruth
from isl_ros.sim.robots import ROBOTS

GT = GroundTruth(ROBOTS['2r'])


def _client(ros_graph):
    c = ros_graph.node()
    got = {'js': [], 'settled': [], 'diag': []}
    c.create_subscription(JointState, wire.JOINT_STATES, got['js'].append, 100)
    c.create_subscription(Float64MultiArray, wire.ARM_SETTLED, got['settled'].append, 100)
    c.create_subscription(DiagnosticArray, wire.DIAGNOSTICS, got['diag'].append, 10)
    pubs = {t: c.create_publisher(Float64MultiArray, t, 100)
            for t in (wire.EFFORT_COMMANDS, wire.ARM_SETTLE_REQUEST, wire.ARM_RESET)}
    ros_graph.spin_until(lambda: all(p.get_subscription_count() for p in pubs.values()), 5)
    return c, pubs, got


def test_command_G_settles_and_zero_hangs(ros_graph):
    arm = ros_graph.add(ArmNode, parameters={'robot': '2r', 'real_time_factor': 0.0})
    _, pubs, got = _client(ros_graph)
    q_star = np.array([-1.3, 0.4])
    assert GT.is_stable(q_star)
    pubs[wire.EFFORT_COMMANDS].publish(Float64MultiArray(data=GT.gravity_torque(q_star).tolist()))

    def settled_at(q):
        return bool(got['js']) and np.abs(np.array(got['js'][-1].position) - q).max() < 1e-4 \
            and np.abs(got['js'][-1].velocity).max() < 1e-4
    assert ros_graph.spin_until(lambda: settled_at(q_star), 20)
    js = got['js'][-1]
    assert list(js.name) == ['joint1', 'joint2']
    np.testing.assert_allclose(js.effort, GT.gravity_torque(q_star))
    pubs[wire.EFFORT_COMMANDS].publish(Float64MultiArray(data=[0.0, 0.0]))
    assert ros_graph.spin_until(lambda: settled_at(np.array([-math.pi / 2, 0.0])), 20)
    assert arm.cmd_received == 2


def test_malformed_commands_rejected_last_valid_kept(ros_graph):
    arm = ros_graph.add(ArmNode, parameters={'robot': '2r', 'real_time_factor': 0.0})
    _, pubs, got = _client(ros_graph)
    good = GT.gravity_torque([-1.4, 0.2])
    pub = pubs[wire.EFFORT_COMMANDS]
    pub.publish(Float64MultiArray(data=good.tolist()))
    for bad in ([1.0], [1.0, 2.0, 3.0], [float('nan'), 0.0], [0.0, float('inf')]):
        pub.publish(Float64MultiArray(data=bad))
    assert ros_graph.spin_until(lambda: arm.rejects.total == 4, 5)
    assert arm.cmd_received == 1
    np.testing.assert_allclose(arm.sim.tau, good)
    ros_graph.spin_until(lambda: got['diag'], 3)
    vals = {kv.key: kv.value for kv in got['diag'][-1].status[0].values}
    assert vals['commands_rejected'] == '4' and vals['commands_received'] == '1'


def test_settle_batch_limit_and_clamp(ros_graph):
    arm = ros_graph.add(ArmNode, parameters={'robot': '2r', 'torque_limits': [20.0, 5.0]})
    _, pubs, got = _client(ros_graph)
    targets = np.array([[-1.5, 0.1], [-1.45, 0.15], [-1.4, 0.2]])
    rows = np.c_[np.arange(3) + 10, GT.gravity_torque(targets)]
    rows = np.vstack([rows, [99, 25.0, 0.0]])        # clamped to 20 and driven over the top
    pubs[wire.ARM_SETTLE_REQUEST].publish(wire.SETTLE_REQ.encode(rows))
    assert ros_graph.spin_until(lambda: got['settled'], 20)
    out, _ = wire.SETTLED_REP.decode(got['settled'][0], 2)
    assert out.shape == (4, 10)
    assert out[:, 0].tolist() == [10, 11, 12, 99]
    assert out[:3, 1].tolist() == [0, 0, 0] and out[:3, 2].tolist() == [0, 0, 0]
    assert np.abs(out[:3, 4:6] - targets).max() < 1e-4
    assert out[3, 1] == 1 and out[3, 2] == 1           # joint_limit, clamped
    assert out[3, 8] == 20.0
    assert np.all(np.diff(out[:, 3]) > 0)               # sim time advances
    assert arm.clamped_count == 1 and arm.limit_hits == 1
    # go home
    pubs[wire.ARM_RESET].publish(Float64MultiArray(data=[]))
    assert ros_graph.spin_until(
        lambda: got['js'] and np.abs(np.array(got['js'][-1].position) - ROBOTS['2r'].home).max() < 1e-9, 5)
    # bad settle request is rejected (wrong columns)
    pubs[wire.ARM_SETTLE_REQUEST].publish(wire.SETTLE_REQ.encode([[1.0, 2.0]]))
    assert ros_graph.spin_until(lambda: arm.rejects.total == 1, 5)


def test_joint_limit_in_diagnostics(ros_graph):
    ros_graph.add(ArmNode, parameters={'robot': '3r', 'real_time_factor': 0.0})
    _, pubs, got = _client(ros_graph)
    pubs[wire.EFFORT_COMMANDS].publish(Float64MultiArray(data=[0.0, 0.0, -20.0]))

    def at_limit():
        return any(d.status[0].level == DiagnosticStatus.WARN and 'elbow_flexion' in d.status[0].message for d in got['diag'])
    assert ros_graph.spin_until(at_limit, 5)


@pytest.mark.parametrize('params,name', [
    ({'robot': '7r'}, 'robot'),
    ({'urdf': '/nonexistent/arm.urdf'}, 'urdf'),
    ({'physics_rate': -5.0}, 'physics_rate'),
    ({'real_time_factor': -1.0}, 'real_time_factor'),
    ({'torque_limits': [1.0]}, 'torque_limits'),
    ({'home': [0.0, 0.0, 0.0]}, 'home'),
    ({'friction': -1.0}, 'friction'),
])
def test_bad_parameters(ros_graph, params, name):
    with pytest.raises(ParameterError, match=f"'{name}'"):
        ros_graph.add(ArmNode, parameters=params)


@pytest.mark.parametrize('sim_services', [True, False])
def test_robot_description_and_sim_services(ros_graph, sim_services):
    """The URDF is latched on robot_description; sim_services false leaves only the standard topics."""
    from std_msgs.msg import String
    arm = ros_graph.add(ArmNode, parameters={'robot': '2r', 'real_time_factor': 0.0, 'sim_services': sim_services})
    late = ros_graph.node('late_viewer')
    got = []
    late.create_subscription(String, wire.ROBOT_DESCRIPTION, got.append, wire.LATCHED)
    assert ros_graph.spin_until(lambda: got, 10)
    assert got[0].data == open(ROBOTS['2r'].urdf).read() and '<robot' in got[0].data
    ns = arm.get_namespace()
    pubs = {t for t, _ in arm.get_publisher_names_and_types_by_node(arm.get_name(), ns)}
    subs = {t for t, _ in arm.get_subscriber_names_and_types_by_node(arm.get_name(), ns)}
    standard = {'/joint_states', '/clock', '/diagnostics', '/robot_description', '/effort_controller/commands'}
    sim = {'/' + t for t in wire.SIM_TOPICS}
    ours = (pubs | subs) - {'/rosout', '/parameter_events'}
    if sim_services:
        assert ours == standard | sim, ours
    else:
        assert ours == standard, ours
        assert not any(t.startswith('/arm/') for t in pubs | subs)
