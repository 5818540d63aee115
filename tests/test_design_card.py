"""The design card's three commands, started by hand as three processes, learn (issue 11).

``ros2 run isl_ros arm``, ``ros2 run isl_ros learner``, ``ros2 run isl_ros babbler``
through the repository's ``ros2`` shim (the console scripts), on a private test
domain, exactly as the card writes them: no goals, no parameters (the arm in
real time; ``real_time_factor:=0`` floods the two cores with joint states and
is slower here).  About 30 s.  The test listens on the graph like any other node: the babbler picks its own goals
(``isl/goals``), babbles, the learner receives its samples (its diagnostics)
and ``/learned_torque`` moves away from the value it had before the babbler
was started.
"""
import numpy as np
import pytest
from diagnostic_msgs.msg import DiagnosticArray
from sensor_msgs.msg import JointState
from std_msgs.msg import Float64MultiArray

from isl_ros import wire

from conftest import RosGraph
from test_cli import ROS2, Proc, _stop, private_env


def _diag_values(store):
    def on(msg):
        for st in msg.status:
            store[st.name] = {kv.key: kv.value for kv in st.values}
    return on


@pytest.mark.timeout(180)
def test_three_ros2_run_commands_learn_with_no_goals_given():
    env = private_env()
    graph = RosGraph(int(env['ROS_DOMAIN_ID']))
    procs = []
    torques, goals, diags = [], [], {}
    try:
        node = graph.node('card_listener')
        node.create_subscription(JointState, '/' + wire.LEARNED_TORQUE,
                                 lambda m: torques.append(np.array(m.effort, dtype=float)), 10)
        node.create_subscription(Float64MultiArray, '/' + wire.GOALS, goals.append, wire.LATCHED)
        node.create_subscription(DiagnosticArray, '/' + wire.DIAGNOSTICS, _diag_values(diags), 50)

        arm = Proc([ROS2, 'run', 'isl_ros', 'arm'], env)
        procs.append(arm)
        learner = Proc([ROS2, 'run', 'isl_ros', 'learner'], env)
        procs.append(learner)
        # before the babbler: the learner answers its start value Ĝ = tau_home (0) for the arm's q
        assert graph.spin_until(lambda: len(torques) >= 3, 60), (arm.text(), learner.text())
        start = torques[-1].copy()
        assert np.allclose(start, 0.0), start
        assert goals == []

        babbler = Proc([ROS2, 'run', 'isl_ros', 'babbler'], env)
        procs.append(babbler)
        babbler.wait_for(r'goals chosen among the \d+ configurations the arm settled at', timeout=90)
        babbler.wait_for(r'babbling \(goal_babbling\)', timeout=30)

        def learned():
            lv = diags.get('isl_ros/learner', {})
            bv = diags.get('isl_ros/babbler', {})
            return (int(lv.get('samples_received', 0)) >= 400 and int(bv.get('samples', 0)) >= 400
                    and bv.get('state') == 'babble' and len(torques) and np.abs(torques[-1] - start).max() > 0.1)
        assert graph.spin_until(learned, 60), (diags, torques[-1:], babbler.text())

        # the babbler's own goals, latched on isl/goals: spread out, inside the joint range
        assert goals, 'no goals on isl/goals'
        G, _ = wire.GOALS_TABLE.decode(goals[-1], 2)
        assert G.shape == (int(diags['isl_ros/babbler']['goals_chosen']), 2) and len(G) >= 10
        assert np.all(np.abs(G) < np.pi) and np.min(np.ptp(G, axis=0)) > 0.5
        # samples went to the learner and its estimate moved: no state error anywhere
        lv, bv = diags['isl_ros/learner'], diags['isl_ros/babbler']
        assert int(lv['samples_applied']) > 0 and bv['reason'] == '', (lv, bv)
        assert all(p.p.poll() is None for p in procs), [p.text() for p in procs]
    finally:
        for p in reversed(procs):
            _stop(p)
        graph.close()
    for p in procs:
        assert p.p.returncode == 0, p.text()
