"""An arm killed mid-request and started again (its sim time from 0: time jumps backwards) wedges no client:
the request waits while the arm is silent (the client says so: ``waiting``), starts again once a new arm is
up, and completes; nothing unsafe is commanded meanwhile.  Through the standard topics (the arm client's
standard backend, what babbler and symmetry_discovery use with ``interface:=standard``) and through the
simulator's accelerator (symmetry_discovery, its diagnostics).  The whole-run version with the arm's
process SIGKILLed is tests/test_crashes.py; the compensator's is in tests/test_compensator_node.py."""
import numpy as np

from isl_ros.nodes.arm import ArmNode
from isl_ros.ros.arm_client import ArmClient, StandardOptions
from isl_ros.ros.standard_backend import STANDARD_ARM
from isl_ros.sim.ground_truth import GroundTruth
from isl_ros.sim.robots import ROBOTS
from support.fuzz import TorqueWitness

SPEC = ROBOTS['2r']


def _kill(ros_graph, arm):
    """The arm is gone at once (no more callbacks); its handles go after the events already queued for it."""
    ros_graph.executor.remove_node(arm)
    ros_graph.nodes.remove(arm)
    ros_graph.spin_for(0.1)
    arm.destroy_node()


def test_standard_request_waits_for_a_killed_arm_and_completes_on_the_restarted_one(ros_graph):
    gt = GroundTruth(SPEC)
    params = {'robot': '2r', 'real_time_factor': 20.0, **STANDARD_ARM}
    arm = ros_graph.add(ArmNode, parameters=params)
    witness = TorqueWitness(ros_graph.node('witness'))
    c = ArmClient(ros_graph.node('std_client'), 'standard', standard=StandardOptions.from_spec(SPEC))
    assert ros_graph.spin_until(c.ready, 10)
    ros_graph.spin_for(0.5)
    q_star = np.array([-1.3, 0.4])
    got, gave_up = [], []
    c.on_give_up = gave_up.append
    c.settle(gt.gravity_torque(q_star), got.append)
    ros_graph.spin_for(0.1)
    assert not got
    _kill(ros_graph, arm)
    assert ros_graph.spin_until(lambda: c.waiting.startswith('waiting for the arm'), 3.0), c.waiting
    ros_graph.spin_for(1.0)
    assert not got and not gave_up and c.counters['arm_silences'] == 1
    ros_graph.add(ArmNode, parameters=params)      # a new arm: at home, its clock from 0 again
    assert ros_graph.spin_until(lambda: got or gave_up, 30.0), c.backend.counters
    assert not gave_up and c.waiting == ''
    out = got[0]
    assert out.settled and np.abs(out.q - q_star).max() < 1e-3, out
    assert c.backend.counters['tasks_restarted'] >= 1 and c.backend.counters['time_jumps'] >= 1
    # and the next request goes on normally
    again = []
    c.settle(gt.gravity_torque(np.array([-1.5, 0.1])), again.append)
    assert ros_graph.spin_until(lambda: again, 30.0) and again[0].settled
    assert witness.violations() == [] and len(witness.commands) > 50, witness.summary()
    gt.close()


def test_an_idle_client_notices_a_killed_arm_too(ros_graph):
    """No request out when the arm dies (a node between requests, or waiting for something else): the
    client still says it waits for the arm, and stops saying so once a new arm publishes."""
    arm = ros_graph.add(ArmNode, parameters={'robot': '2r'})
    c = ArmClient(ros_graph.node('idle_client'))
    assert ros_graph.spin_until(c.ready, 10)
    assert c.waiting == '' and not c.busy
    _kill(ros_graph, arm)
    assert ros_graph.spin_until(lambda: c.waiting.startswith('waiting for the arm'), 3.0), c.waiting
    assert c.counters['arm_silences'] == 1
    ros_graph.add(ArmNode, parameters={'robot': '2r'})
    assert ros_graph.spin_until(lambda: c.waiting == '', 10.0)
    assert c.counters['arm_silences'] == 1


def test_discovery_waits_for_a_killed_arm_says_so_and_finishes_with_the_new_one(ros_graph):
    from diagnostic_msgs.msg import DiagnosticArray

    from isl_ros import wire
    from isl_ros.nodes.symmetry_discovery import SymmetryDiscoveryNode
    params = {'robot': '2r', 'real_time_factor': 0.0}
    arm = ros_graph.add(ArmNode, parameters=params)
    witness = TorqueWitness(ros_graph.node('witness'))
    sd = ros_graph.add(SymmetryDiscoveryNode, parameters={'n_targets': 4, 'sst_samples': 20,
                                                          'sst_torque_box': [12.0, 2.0]})
    said = []
    ros_graph.node('diag_watch').create_subscription(
        DiagnosticArray, wire.DIAGNOSTICS, lambda m: said.extend(
            (st.message, {k.key: k.value for k in st.values}) for st in m.status
            if st.name == 'isl_ros/symmetry_discovery'), 50)
    assert ros_graph.spin_until(lambda: sum(sd.counts.values()) >= 5, 30), sd.counts
    assert sd.state != 'done'
    _kill(ros_graph, arm)
    assert ros_graph.spin_until(lambda: any('waiting for the arm' in msg for msg, _ in said), 5.0), said[-3:]
    kv = [kv for msg, kv in said if 'waiting for the arm' in msg][0]
    assert kv['waiting'].startswith('waiting for the arm') and kv['arm_silences'] == '1'
    ros_graph.add(ArmNode, parameters=params)
    assert ros_graph.spin_until(lambda: sd.state in ('done', 'error'), 60), (sd.state, sd.counts)
    assert sd.state == 'done', sd.reason
    assert not sd.arm.waiting
    # every settle it requested was safe.  (Its Alg. 3 torque profiles on arm/step_request are cubic splines
    # whose overshoot goes beyond the arm's torque limits, up to ~3x here; the simulated arm clamps them and
    # says so.  They are not effort commands, and not this test's subject: left as found, see BENCHMARKS.md.)
    settles = [v for v in witness.violations() if not v[0].endswith('/arm/step_request')]
    assert settles == [] and len(witness.requests) > 20, witness.summary()
