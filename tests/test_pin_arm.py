"""The independent test arm (Pinocchio, not pybullet) behind the standard topics."""
import os
import sys

import numpy as np
from sensor_msgs.msg import JointState
from std_msgs.msg import Float64MultiArray

from isl_ros import wire

sys.path.insert(0, os.path.join(os.path.dirname(__file__), 'support'))
from pin_arm import PinArmNode, PinDynamics  # noqa: E402

URDF = os.path.join(os.path.dirname(__file__), '..', 'sim', 'urdf', '2r.urdf')


def test_dynamics_agree_with_pybullet_ground_truth_and_scale():
    from isl_ros.sim.ground_truth import GroundTruth
    from isl_ros.sim.robots import load_spec
    gt = GroundTruth(load_spec('2r'))
    Q = np.random.default_rng(1).uniform(-3, 3, (6, 2))
    d = PinDynamics(URDF)
    assert np.allclose([d.gravity(q) for q in Q], gt.gravity_torque(Q), atol=1e-9)
    heavy = PinDynamics(URDF, mass_scale=1.5)
    assert np.allclose([heavy.gravity(q) for q in Q], 1.5 * gt.gravity_torque(Q), atol=1e-9)
    gt.close()


def test_node_holds_under_its_gravity_torque_and_ignores_bad_commands(ros_graph):
    q0 = np.array([-1.4, 0.2])            # stable (hanging side): G(q0) brings it back there
    arm = ros_graph.add(PinArmNode, parameters={'urdf': URDF, 'home': q0.tolist(), 'real_time_factor': 5.0,
                                                'publish_rate': 50.0})
    client = ros_graph.node()
    states = []
    client.create_subscription(JointState, wire.JOINT_STATES, states.append, wire.STATE)
    pub = client.create_publisher(Float64MultiArray, wire.EFFORT_COMMANDS, wire.STATE)
    assert ros_graph.spin_until(lambda: pub.get_subscription_count() > 0 and states, 5.0)
    pub.publish(Float64MultiArray(data=[float('nan'), 0.0]))
    pub.publish(Float64MultiArray(data=[1.0]))
    pub.publish(Float64MultiArray(data=arm.dyn.gravity(q0).tolist()))
    assert ros_graph.spin_until(lambda: arm.commands == 1 and arm.ignored == 2, 5.0)
    assert ros_graph.spin_until(lambda: np.allclose(states[-1].position, q0, atol=1e-4)
                                and np.allclose(states[-1].velocity, 0.0, atol=1e-3), 15.0)
    last = states[-1]
    assert list(last.name) == ['joint1', 'joint2']
    assert np.allclose(last.effort, arm.dyn.gravity(q0))
    stamps = [s.header.stamp.sec + 1e-9 * s.header.stamp.nanosec for s in states]
    assert np.all(np.diff(stamps) > 0)
