"""Payload changes on the live graph: ``ros2 param list/get/set/describe`` (the shim, as separate
processes) against a running arm node, a refused value with the node's reason, a ``set`` of the
payload that changes the physics, and ``learn --payload-change`` recovering on the 2R."""
import json
import os
import subprocess
import sys

import numpy as np
import pytest
from sensor_msgs.msg import JointState
from std_msgs.msg import Float64MultiArray

from isl_ros import wire
from isl_ros.nodes.arm import ArmNode
from isl_ros.sim.ground_truth import GroundTruth
from isl_ros.sim.robots import ROBOTS

BIN = os.path.dirname(sys.executable)
ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))


def _env(domain_id):
    return dict(os.environ, ROS_DOMAIN_ID=str(domain_id), ROS_AUTOMATIC_DISCOVERY_RANGE='LOCALHOST',
                ISL_ROS2_SHIM='1', PYTHONUNBUFFERED='1')


def _ros2(graph, *calls, timeout=40):
    """Run ``ros2 ...`` calls at once as processes while the graph spins; [(rc, stdout, stderr)]."""
    env = _env(graph.domain_id)
    procs = [subprocess.Popen([os.path.join(BIN, 'ros2'), *c], env=env, stdout=subprocess.PIPE,
                              stderr=subprocess.PIPE, text=True) for c in calls]
    assert graph.spin_until(lambda: all(p.poll() is not None for p in procs), timeout)
    return [(p.returncode, *p.communicate()) for p in procs]


def test_param_verbs_against_the_arm_and_payload_physics(ros_graph):
    spec = ROBOTS['3r']
    arm = ros_graph.add(ArmNode, parameters={'robot': '3r', 'real_time_factor': 1.0, 'publish_rate': 50.0})
    client = ros_graph.node()
    states = []
    client.create_subscription(JointState, wire.JOINT_STATES, states.append, 100)
    cmd = client.create_publisher(Float64MultiArray, wire.EFFORT_COMMANDS, 10)
    reset = client.create_publisher(Float64MultiArray, wire.ARM_RESET, 10)
    assert ros_graph.spin_until(lambda: cmd.get_subscription_count() and reset.get_subscription_count(), 5)
    # hold q with the exact G (no payload): the arm stays (a reset brakes it until the next command)
    q = np.array([0.3, 0.2, 0.8])
    gt = GroundTruth(spec)
    reset.publish(Float64MultiArray(data=q.tolist()))
    assert ros_graph.spin_until(lambda: states and np.abs(np.array(states[-1].position) - q).max() < 1e-12, 5)
    cmd.publish(Float64MultiArray(data=gt.gravity_torque(q).tolist()))
    assert ros_graph.spin_until(lambda: arm.cmd_received == 1, 5)
    gt.close()
    (rc_l, listed, _), (rc_t, typed, _), (rc_d, described, _), (rc_g, got, _), (rc_b, ok_b, refused), \
        (rc_n, _, not_found) = _ros2(
            ros_graph, ['param', 'list'], ['param', 'list', '/arm', '--param-type'],
            ['param', 'describe', '/arm', 'payload', 'sim_services'], ['param', 'get', '/arm', 'payload'],
            ['param', 'set', '/arm', 'payload', '-0.5'], ['param', 'get', '/nobody', 'payload', '--spin-time', '1'])
    assert rc_l == 0 and '/arm:\n' in listed and '  payload\n' in listed and '  robot\n' in listed, listed
    assert rc_t == 0 and '  payload (type: double)\n' in typed and '  robot (type: string)\n' in typed
    assert not typed.startswith('/arm:')                    # with a node: names only, as ros2cli
    assert rc_d == 0 and described.startswith('Parameter name: payload\n  Type: double\n  Description: point mass')
    assert 'Additional constraints: must be a mass >= 0 kg' in described
    assert 'Parameter name: sim_services\n  Type: boolean\n' in described and 'Read only: true' in described
    assert rc_g == 0 and got == 'Double value is: 0.0\n'
    assert rc_b == 0 and ok_b == ''                          # ros2cli: the refusal on stderr, exit code 0
    assert refused == "Setting parameter failed: parameter 'payload': must be a mass >= 0 kg (got -0.5)\n"
    assert rc_n == 1 and not_found.strip() == 'Node not found'
    assert arm.sim.payload == 0.0 and arm.get_parameter('payload').value == 0.0
    held = np.array(states[-1].position)
    assert np.abs(held - q).max() < 1e-6                     # still held
    [(rc_s, set_out, _)] = _ros2(ros_graph, ['param', 'set', '/arm', 'payload', '0.5'])
    assert rc_s == 0 and set_out == 'Set parameter successful\n'
    assert arm.sim.payload == 0.5 and arm.cfg.payload == 0.5
    n0 = len(states)
    assert ros_graph.spin_until(lambda: len(states) > n0 + 25, 10)
    assert np.abs(np.array(states[-1].position) - q).max() > 0.01    # the same torque no longer holds it
    [(rc_g2, got2, _), (rc_f, _, friction)] = _ros2(ros_graph, ['param', 'get', '/arm', 'payload', '--hide-type'],
                                                   ['param', 'set', '/arm', 'friction', '0.5'])
    assert rc_g2 == 0 and got2 == '0.5\n'
    assert "parameter 'friction' is read at start only" in friction


def test_learn_payload_change_recovers_on_the_2r(tmp_path):
    """The whole graph in one process: 0.5 kg after 300 of 450 samples (2r_15x12, trig)."""
    from conftest import fresh_domain_id
    out = tmp_path / 'run'
    r = subprocess.run([sys.executable, '-m', 'isl_ros.tools.learn', '--robot', '2r', '--task', '2r_15x12',
                        '--learner', 'trig', '--max-samples', '450', '--payload-change', '300:0.5', '--in-process',
                        '--out', str(out)], cwd=ROOT, env=_env(fresh_domain_id()), capture_output=True, text=True,
                       timeout=180)
    assert r.returncode == 0, r.stdout[-3000:] + r.stderr[-3000:]
    assert 'payload 0 kg -> 0.5 kg' in r.stdout + r.stderr                     # the arm's own log
    assert 'the arm changed' in r.stdout + r.stderr                            # the learner's detector
    m = json.loads((out / 'metrics.json').read_text())
    a = m['adaptation']
    assert a['requested_after'] == 300 and 300 <= a['applied_after'] <= 310 and a['kg'] == 0.5
    assert a['evaluated_with_payload_kg'] == 0.5
    assert a['right_after']['payload_kg'] == 0.5 and a['right_after']['train_m'] > 10 * m['paper']['train_m']
    assert a['before']['payload_kg'] == 0.0 and a['before']['train_m'] <= m['paper']['train_m']
    assert a['samples_to_recover'] is not None and a['samples_to_recover'] <= 150, a
    assert m['meets_paper'] and int(m['run']['learner_status']['changes_detected']) >= 1
    assert (out / 'adaptation.png').stat().st_size > 0
    rows = (out / 'adaptation.csv').read_text().splitlines()
    assert rows[0].endswith('payload_kg') and len(rows) > 10


def test_real_ros2cli_gets_the_param_verbs(tmp_path):
    """Where ros2cli is importable the shim hands every verb over unchanged (here a stand-in ros2cli)."""
    pkg = tmp_path / 'ros2cli'
    pkg.mkdir()
    (pkg / '__init__.py').write_text('')
    (pkg / 'cli.py').write_text('import sys\n\ndef main():\n    print("real ros2cli:", sys.argv[1:])\n    return 3\n')
    env = dict(os.environ, PYTHONPATH=str(tmp_path))
    env.pop('ISL_ROS2_SHIM', None)
    r = subprocess.run([os.path.join(BIN, 'ros2'), 'param', 'set', '/arm', 'payload', '0.5'], env=env,
                       capture_output=True, text=True, timeout=30)
    assert r.returncode == 3 and r.stdout == "real ros2cli: ['param', 'set', '/arm', 'payload', '0.5']\n", r
