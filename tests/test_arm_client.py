"""ArmClient against the live arm node: every request kind, ids, resends, give-up, counters."""
import math

import numpy as np
import pytest

from isl_ros import wire
from isl_ros.nodes.arm import ArmNode
from isl_ros.ros.arm_client import ArmClient, ArmGaveUp, Outcome
from isl_ros.ros.params import ParameterError
from isl_ros.sim.ground_truth import GroundTruth
from isl_ros.sim.robots import ROBOTS

GT = GroundTruth(ROBOTS['2r'])


def _client(ros_graph, **kw):
    node = ros_graph.node('arm_client_test')
    return ArmClient(node, 'sim', ids=wire.CLIENT_IDS, **kw)


def _wait(ros_graph, client, start):
    return client.wait(lambda t: ros_graph.executor.spin_once(timeout_sec=t), start, timeout=20)


def test_every_request_kind_reaches_the_arm_and_comes_back_as_outcomes(ros_graph):
    arm = ros_graph.add(ArmNode, parameters={'robot': '2r', 'real_time_factor': 0.0})
    c = _client(ros_graph)
    assert not c.ready() or c.n == 2
    assert ros_graph.spin_until(c.ready, 10) and c.n == 2
    q_star = np.array([-1.3, 0.4])
    out = _wait(ros_graph, c, lambda done: c.settle(GT.gravity_torque(q_star), done))
    assert isinstance(out, Outcome) and out.settled and np.abs(out.q - q_star).max() < 1e-3
    outs = _wait(ros_graph, c, lambda done: c.settle_batch(GT.gravity_torque(np.array([q_star, q_star + 0.05])),
                                                           done))
    assert [o.status for o in outs] == ['settled', 'settled'] and outs[1].sim_time > outs[0].sim_time
    q_up = np.array([0.5, 1.0])              # unstable open loop: the PD + feed-forward holds it
    held = _wait(ros_graph, c, lambda done: c.hold(q_up, GT.gravity_torque(q_up), done, teleport=True))
    assert held.settled and np.abs(held.q - q_up).max() < 1e-3
    assert np.allclose(held.tau_applied, GT.gravity_torque(held.q), atol=1e-3), 'a held pair is a static pair'
    prof = _wait(ros_graph, c, lambda done: c.step_profile([[3.0, 0.5], [0.0, 0.0]], 0.2, done))
    assert [o.status for o in prof] == ['moving', 'moving']
    back = _wait(ros_graph, c, lambda done: c.reset([-1.0, 0.2], done))
    assert back.settled and np.allclose(back.q, [-1.0, 0.2], atol=1e-9)
    home = _wait(ros_graph, c, lambda done: c.reset(None, done))
    assert np.allclose(arm.sim.state()[0], ROBOTS['2r'].home, atol=1e-9) and home.settled
    limit = _wait(ros_graph, c, lambda done: c.settle([1e3, 0.0], done))
    assert limit.status == 'joint_limit' and limit.clamped
    assert c.counters['requests'] == 7 and c.counters['rows'] == 9 and c.counters['resends'] == 0
    assert c.counters['robot_time_s'] > 0.5


def test_one_request_at_a_time_and_only_known_interfaces(ros_graph):
    ros_graph.add(ArmNode, parameters={'robot': '2r', 'real_time_factor': 0.0})
    c = _client(ros_graph)
    assert ros_graph.spin_until(c.ready, 10)
    c.settle([0.0, 0.0], lambda out: None)
    with pytest.raises(RuntimeError, match='one request at a time'):
        c.settle([0.0, 0.0], lambda out: None)
    with pytest.raises(ParameterError, match="'interface'"):
        ArmClient(ros_graph.node('other'), 'hardware')


def test_an_unanswered_request_is_resent_then_given_up(ros_graph):
    """Holds outside the arm's joint limits are rejected by the arm: the client resends, then gives up."""
    ros_graph.add(ArmNode, parameters={'robot': '2r', 'real_time_factor': 0.0})
    reasons = []
    c = _client(ros_graph, reply_timeout=0.2, max_resends=2, on_give_up=reasons.append)
    assert ros_graph.spin_until(c.ready, 10)
    with pytest.raises(ArmGaveUp, match='after 2 resends'):
        _wait(ros_graph, c, lambda done: c.hold([4.0, 0.0], None, done, teleport=True))
    assert c.counters['resends'] == 2 and len(reasons) == 1 and not c.busy
    out = _wait(ros_graph, c, lambda done: c.settle([0.0, 0.0], done))      # the client is usable again
    assert np.allclose(out.q, [-math.pi / 2, 0.0], atol=1e-3)
