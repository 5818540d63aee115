"""The compensator node in real ROS graphs (one in-process executor): matching, bad input, enable, clamps,
stale state, model files and the model topic, holding the 2R pointing up, learning while working.

Every command any compensator publishes in these tests is recorded; the last test fails on any
NaN/inf, over-limit or wrong-length one.
"""
import math
import os
import signal
import subprocess
import sys
import time

import numpy as np
import pytest
from sensor_msgs.msg import JointState
from std_msgs.msg import Float64MultiArray
from std_srvs.srv import SetBool
from diagnostic_msgs.msg import DiagnosticArray

from isl_ros import wire
from isl_ros.learners import make_learner
from isl_ros.nodes.compensator import CompensatorNode
from isl_ros.ros.params import ParameterError

NAMES = ['joint1', 'joint2']
UP = [math.pi / 2, 0.0]
AUDIT = []          # (command data, n, limits or None) of every command seen in this module


# ---------------------------------------------------------------------------------------- models
@pytest.fixture(scope='module')
def gt():
    from isl_ros.sim.ground_truth import GroundTruth
    from isl_ros.sim.robots import load_spec
    g = GroundTruth(load_spec('2r'))
    yield g
    g.close()


def _save(model, path, names=NAMES, **meta):
    model.save(path, meta={'joint_names': names, **meta})
    return str(path)


@pytest.fixture(scope='module')
def models(tmp_path_factory, gt):
    """exact: the 2R's G from a quick trig fit (exact for rigid arms); zero: Ĝ = 0; a, b: constants."""
    d = tmp_path_factory.mktemp('models')
    Q = np.random.default_rng(0).uniform(-math.pi, math.pi, (150, 2))
    exact = make_learner('trig', 2)
    exact.partial_fit(Q, gt.gravity_torque(Q))
    return {'exact': _save(exact, d / 'exact.npz', samples_applied=150),
            'zero': _save(make_learner('trig', 2), d / 'zero.npz'),
            'a': _save(make_learner('trig', 2, tau_home=[1.0, 2.0]), d / 'a.npz'),
            'b': _save(make_learner('trig', 2, tau_home=[3.0, 4.0]), d / 'b.npz'),
            'dir': d}


# ---------------------------------------------------------------------------------------- rig
class Rig:
    """A compensator plus a client that feeds joint states and references and records commands."""

    def __init__(self, graph, params, ns='', **kwargs):
        self.g = graph
        self.node = graph.add(CompensatorNode, parameters={'diagnostics_period': 0.1, **params},
                              namespace=ns or '/', **kwargs)
        self.ns = self.node.get_namespace().rstrip('/')
        self.client = graph.node(f'client{len(graph.nodes)}')
        self.cmds, self.diags = [], []
        self.client.create_subscription(Float64MultiArray, f'{self.ns}/effort_controller/commands', self._on_cmd,
                                        wire.STATE)
        self.client.create_subscription(DiagnosticArray, f'{self.ns}/diagnostics', self._on_diag, wire.STATE)
        self.pub_js = self.client.create_publisher(JointState, f'{self.ns}/joint_states', wire.STATE)
        self.pub_ref = self.client.create_publisher(JointState, f'{self.ns}/compensator/reference', wire.STATE)
        self.t = 100.0
        graph.spin_until(lambda: self.pub_js.get_subscription_count() > 0, 5.0)

    def _on_cmd(self, msg):
        self.cmds.append(list(msg.data))
        AUDIT.append((list(msg.data), self.node.matcher.n, self.node.limits))

    def _on_diag(self, msg):
        for st in msg.status:
            if st.name == 'isl_ros/compensator' and st.hardware_id == self.node.get_fully_qualified_name():
                self.diags.append((st.level, st.message, {kv.key: kv.value for kv in st.values}))

    def state(self, q, names=NAMES, vel=None, stamp=None, wait=True):
        """Publish one joint state; with ``wait`` spin until its command (or 1 s) and return it (or None)."""
        self.t = self.t + 0.01 if stamp is None else stamp
        msg = JointState(name=list(names), position=[float(v) for v in q],
                         velocity=[] if vel is None else [float(v) for v in vel])
        msg.header.stamp.sec, msg.header.stamp.nanosec = int(self.t), int(round((self.t % 1) * 1e9)) % 1_000_000_000
        k = len(self.cmds)
        self.pub_js.publish(msg)
        if not wait:
            return None
        self.g.spin_until(lambda: len(self.cmds) > k, 1.0)
        return np.array(self.cmds[-1]) if len(self.cmds) > k else None

    def quiet(self, q, names=NAMES, **kw):
        """Publish a state that must give no command."""
        k = len(self.cmds)
        self.state(q, names, wait=False, **kw)
        self.g.spin_for(0.15)
        return len(self.cmds) == k

    def reference(self, q, names=NAMES):
        self.pub_ref.publish(JointState(name=list(names), position=[float(v) for v in q]))
        self.g.spin_for(0.05)

    def diag(self):
        """The next diagnostics status (level, message, values)."""
        k = len(self.diags)
        assert self.g.spin_until(lambda: len(self.diags) > k, 2.0)
        return self.diags[-1]

    def enable(self, flag):
        cli = self.client.create_client(SetBool, f'{self.ns}/compensator/enable')
        assert self.g.spin_until(cli.service_is_ready, 3.0)
        fut = cli.call_async(SetBool.Request(data=flag))
        assert self.g.spin_until(fut.done, 3.0)
        return fut.result()


# ---------------------------------------------------------------------------------------- tests
def test_joints_matched_by_name_reordered_partial_and_relative_names(ros_graph, models, gt):
    rig = Rig(ros_graph, {'model': models['exact'], 'mode': 'compensate', 'joints': NAMES})
    q = np.array([0.4, -1.1])
    assert rig.state(q) == pytest.approx(gt.gravity_torque(q), abs=1e-9)
    assert rig.state(q[::-1], names=NAMES[::-1]) == pytest.approx(gt.gravity_torque(q), abs=1e-9)
    assert rig.state([0.7, q[1], q[0]], names=['gripper', 'joint2', 'joint1']) == pytest.approx(
        gt.gravity_torque(q), abs=1e-9)
    assert rig.quiet([0.4], names=['joint1'])                                  # partial: rejected
    values = rig.diag()[2]
    assert values['rejected.joint_states.missing_joint'] == '1' and values['commands_sent'] == '3'
    # joints empty: the order of the first joint state; in a namespace, every name moves with it
    other = Rig(ros_graph, {'model': models['exact'], 'mode': 'compensate'}, ns='/arm2')
    assert other.node.resolve_topic_name(wire.EFFORT_COMMANDS) == '/arm2/effort_controller/commands'
    assert other.state(q[::-1], names=NAMES[::-1]) == pytest.approx(gt.gravity_torque(q)[::-1], abs=1e-9)
    assert other.state(q, names=NAMES) == pytest.approx(gt.gravity_torque(q)[::-1], abs=1e-9)
    assert len(rig.cmds) == 3


def test_bad_states_and_references_rejected_counted_last_good_state_kept(ros_graph, models, gt):
    rig = Rig(ros_graph, {'model': models['exact'], 'mode': 'hold', 'kp': 5.0, 'kd': 0.0,
                          'torque_limits': [30.0, 10.0], 'state_timeout': 30.0})
    q0 = np.array([-1.0, 0.5])
    assert rig.state(q0) == pytest.approx(gt.gravity_torque(q0), abs=1e-9)     # q_ref latched at q0
    bad = [([math.nan, 0.5], NAMES, None), ([math.inf, 0.5], NAMES, None), ([0.1], NAMES, None),
           ([0.1, 0.2], ['joint1', 'joint1'], None), ([0.1, 0.2], [], None), ([1e300, 0.0], NAMES, None),
           ([0.1, 0.2], NAMES, [0.0, math.nan]), ([0.1, 0.2], NAMES, [0.0])]
    for pos, names, vel in bad:
        assert rig.quiet(pos, names=names, vel=vel), (pos, names, vel)
    rig.reference([math.nan, 0.0])
    rig.reference([0.0, 0.0], names=['joint1', 'wrist'])
    q1 = np.array([-0.9, 0.45])
    expect = gt.gravity_torque(q1) + 5.0 * (q0 - q1)                           # still q_ref = q0
    assert rig.state(q1) == pytest.approx(expect, abs=1e-6)
    values = rig.diag()[2]
    assert values['rejected'] == str(len(bad) + 2)
    for reason, k in (('non_finite', 3), ('sizes', 2), ('repeated_name', 1), ('no_names', 1), ('implausible', 1)):
        assert values[f'rejected.joint_states.{reason}'] == str(k), reason
    assert values['rejected.~/reference.non_finite'] == '1' and values['rejected.~/reference.unknown_joint'] == '1'


def test_fuzz_of_malformed_states_and_references_then_a_burst(ros_graph, models):
    """2000 well-typed, malformed messages: each is counted and only good states are commanded; then a burst."""
    rig = Rig(ros_graph, {'model': models['exact'], 'mode': 'hold', 'torque_limits': [30.0, 10.0],
                          'state_timeout': 30.0})
    node = rig.node
    rng = np.random.default_rng(3)
    specials = [math.nan, math.inf, -math.inf, 1e300, -1e300]
    good = refs = 0

    def seen():
        return node.counts['states'] + node.rejects.total
    for i in range(2000):
        kind = i % 8
        pos, names, vel = list(rng.uniform(-3, 3, 2)), list(NAMES), None
        if kind == 0:
            pos[int(rng.integers(2))] = specials[int(rng.integers(5))]
        elif kind == 1:
            pos = list(rng.uniform(-3, 3, int(rng.choice([0, 1, 3]))))
        elif kind == 2:
            names = [NAMES[int(rng.integers(2))]] * 2
        elif kind == 3:
            names, pos = ['joint1'], pos[:1]
        elif kind == 4:
            vel = [0.0, specials[int(rng.integers(5))]]
        elif kind == 5:                                                        # stamps from the past or future
            rig.t += float(rng.choice([-1e6, 1e6]))
        elif kind == 6:
            names = names[::-1]
        good += kind >= 5
        k = seen()
        rig.state(pos, names=names, vel=vel, wait=False)
        if kind == 7:
            refs += 1
            rig.pub_ref.publish(JointState(name=['joint1', 'joint1'] if i % 16 == 7 else ['x'],
                                           position=[0.1, 0.2] if i % 16 == 7 else [math.nan]))
        assert ros_graph.spin_until(lambda: seen() >= k + 1 + (kind == 7), 2.0), i
    ros_graph.spin_for(0.2)
    values = rig.diag()[2]
    assert len(rig.cmds) == good == int(values['commands_sent']) == int(values['states'])
    assert int(values['rejected']) == 2000 - good + refs
    assert int(values['time_resets']) > 0
    # a burst: KEEP_LAST 10 drops what the node cannot take in time (a state stream); it lives and commands
    for _ in range(3000):
        rig.state(rng.uniform(-3, 3, 2), wait=False)
    ros_graph.spin_for(0.5)
    assert node.counts['commands_sent'] > good and node.counts['commands_sent'] <= good + 3000
    assert rig.state([0.1, 0.2]) is not None


def test_enable_and_disable_by_service(ros_graph, models, gt):
    rig = Rig(ros_graph, {'model': models['exact'], 'mode': 'hold', 'kp': 5.0, 'kd': 0.0})
    q0, q1, q2 = np.array([-1.0, 0.2]), np.array([-0.8, 0.1]), np.array([-0.7, 0.0])
    assert rig.state(q0) is not None
    assert rig.enable(False).success and rig.node.get_parameter('enabled').value is False
    assert rig.quiet(q1)
    assert rig.diag()[1] == 'disabled'
    assert rig.enable(True).success
    assert rig.state(q1) == pytest.approx(gt.gravity_torque(q1), abs=1e-9)     # q_ref = the configuration on enabling
    assert rig.state(q2) == pytest.approx(gt.gravity_torque(q2) + 5.0 * (q1 - q2), abs=1e-6)
    rig.reference([0.0, 0.0])
    assert rig.state(q2) == pytest.approx(gt.gravity_torque(q2) - 5.0 * q2, abs=1e-6)


def test_clamps_counted_and_within_limits(ros_graph, models, gt):
    rig = Rig(ros_graph, {'model': models['exact'], 'mode': 'compensate', 'torque_limits': [3.0, 0.5]})
    q = np.array([0.0, 0.0])                                                    # stretched out: G = (11.8, 1.96)
    assert rig.state(q).tolist() == [3.0, 0.5]
    small = np.array([-1.5, -0.05])                                             # hanging: |G| small
    assert rig.state(small) == pytest.approx(gt.gravity_torque(small), abs=1e-9)
    assert rig.diag()[2]['clamps'] == '1'


def test_a_model_gone_bad_commands_nothing_and_the_node_lives(ros_graph, models):
    """Whatever the model returns (NaN, inf, the wrong length) or raises, the gate sends nothing."""
    rig = Rig(ros_graph, {'model': models['a'], 'mode': 'hold', 'torque_limits': [5.0, 5.0]})
    assert rig.state([0.1, 0.2]).tolist() == [1.0, 2.0]

    class Bad:
        def __init__(self, out):
            self.out = out

        def predict(self, X):
            if isinstance(self.out, Exception):
                raise self.out
            return np.array([self.out])
    good = rig.node.view.model
    for out in ([math.nan, 0.0], [math.inf, 0.0], [1.0], [1.0, 2.0, 3.0], RuntimeError('boom')):
        rig.node.view.model = Bad(out)
        assert rig.quiet([0.1, 0.2]), out
    rig.node.view.model = good
    assert rig.state([0.1, 0.2]).tolist() == [1.0, 2.0]
    assert rig.diag()[2]['unsafe_refused'] == '5'


def test_stale_states_command_nothing_and_recover_after_an_arm_restart(ros_graph, models):
    """The arm dies: diagnostics say so, nothing is commanded; a new arm (sim time from 0): commands again."""
    from isl_ros.nodes.arm import ArmNode
    from support.fuzz import TorqueWitness
    from isl_ros.sim.robots import ROBOTS
    witness = TorqueWitness(ros_graph.node('witness'), limits={'/': ROBOTS['2r'].torque_limits})   # the URDF's
    arm_params = {'robot': '2r', 'physics_rate': 100.0, 'publish_rate': 100.0, 'home': [-1.2, 0.3]}
    arm = ros_graph.add(ArmNode, parameters=arm_params)
    rig = Rig(ros_graph, {'model': models['exact'], 'mode': 'hold', 'state_timeout': 0.15,
                          'torque_limits': [30.0, 10.0]})
    assert ros_graph.spin_until(lambda: len(rig.cmds) > 20, 3.0)
    ros_graph.executor.remove_node(arm)
    arm.destroy_node()
    ros_graph.spin_for(0.3)
    k = len(rig.cmds)
    level, message, values = rig.diag()
    assert 'no fresh joint states' in message and values['stale_periods'] == '1'
    ros_graph.spin_for(0.3)
    assert len(rig.cmds) == k
    arm_params['home'] = [-1.0, -0.2]
    arm2 = ros_graph.add(ArmNode, parameters=arm_params)
    assert ros_graph.spin_until(lambda: len(rig.cmds) > k + 50, 3.0)
    q = np.array(arm2.sim.state()[0])
    assert np.abs(q - [-1.0, -0.2]).max() < 2e-3                                 # held where it came back
    assert rig.diag()[2]['stale_periods'] == '1'
    # both read the commands best-effort (STATE QoS), and the witness subscribes once it discovers the
    # command topic (its first commands may come before that, on a loaded machine): it must have seen
    # at least as many as were sent after the restart, less a few
    assert witness.violations() == [] and len(witness.commands) >= 0.9 * (len(rig.cmds) - k), witness.summary()


@pytest.mark.parametrize('what', ['missing', 'garbage', 'truncated', 'foreign', 'future', 'other_joints'])
def test_missing_or_bad_model_file_stops_the_node_naming_model(ros_graph, models, what):
    d = models['dir']
    path = str(d / f'{what}.npz')
    data = open(models['a'], 'rb').read()
    if what == 'garbage':
        open(path, 'wb').write(b'\x00' * 100)
    elif what == 'truncated':
        open(path, 'wb').write(data[: len(data) // 2])
    elif what == 'foreign':
        np.savez(path, x=np.arange(3))
    elif what == 'future':
        import json
        np.savez(path, header=np.array(json.dumps({'format': 'isl_ros.learner', 'version': 99, 'kind': 'trig'})))
    elif what == 'other_joints':
        _save(make_learner('trig', 2), path, names=['x', 'y'])
    client = ros_graph.node('watch')
    with pytest.raises(ParameterError, match="parameter 'model'"):
        ros_graph.add(CompensatorNode, parameters={'model': path, 'joints': NAMES})
    assert client.get_publishers_info_by_topic('/effort_controller/commands') == []


def test_bad_model_exits_with_code_2_and_sigint_sigterm_stop_within_2_s(models, tmp_path):
    env = dict(os.environ, ROS_DOMAIN_ID=str(_domain()))
    cmd = [sys.executable, '-m', 'isl_ros.nodes.compensator', '--ros-args', '-p']
    procs = [subprocess.Popen(cmd + [f"model:={models['a']}", '-r', f'__node:=comp_{sig.name}'], env=env,
                              stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True)
             for sig in (signal.SIGINT, signal.SIGTERM)]
    try:
        r = subprocess.run(cmd + [f'model:={tmp_path}/none.npz'], env=env, capture_output=True, text=True,
                           timeout=30)
        assert r.returncode == 2 and "parameter 'model'" in r.stderr
        for p, sig in zip(procs, (signal.SIGINT, signal.SIGTERM)):
            for line in p.stdout:
                if 'compensator: mode' in line:
                    break
            t0 = time.monotonic()
            p.send_signal(sig)
            assert p.wait(timeout=5) == 0, sig
            assert time.monotonic() - t0 < 2.0, sig
    finally:
        for p in procs:
            p.kill()


def _domain():
    from conftest import fresh_domain_id
    return fresh_domain_id()


def _until_command(rig, want, timeout=1.0):
    """Feed states at ~100 Hz until the command equals ``want``; -> seconds it took (or None)."""
    t0 = time.monotonic()
    while time.monotonic() - t0 < timeout:
        c = rig.state([0.1, 0.2])
        if c is not None and np.allclose(c, want):
            return time.monotonic() - t0
        rig.g.spin_for(0.01)
    return None


def test_model_file_rewritten_is_in_use_within_1_s(ros_graph, models):
    path = str(models['dir'] / 'live.npz')
    os.replace(_save(make_learner('trig', 2, tau_home=[1.0, 2.0]), str(path) + '.x'), path)
    rig = Rig(ros_graph, {'model': path, 'mode': 'compensate'})
    assert rig.state([0.1, 0.2]).tolist() == [1.0, 2.0]
    _save(make_learner('trig', 2, tau_home=[3.0, 4.0]), path)                   # atomic replace, as a checkpoint
    assert _until_command(rig, [3.0, 4.0]) < 1.0
    with open(path + '.tmp', 'wb') as fh:
        fh.write(b'PK\x03\x04 truncated')
    os.replace(path + '.tmp', path)
    ros_graph.spin_for(0.5)
    assert rig.state([0.1, 0.2]).tolist() == [3.0, 4.0]                         # the last good model stays
    values = rig.diag()[2]
    assert values['models_rejected'] == '1' and values['model_revision'] == '2'


def test_model_topic_followed_within_1_s_bad_ones_rejected(ros_graph, models):
    from isl_ros.ros.model_stream import ModelPublisher, model_bytes
    rig = Rig(ros_graph, {'mode': 'compensate', 'joints': NAMES})
    assert rig.quiet([0.1, 0.2])                                                # no model yet: nothing
    pub = ModelPublisher(rig.client, 0.0, lambda: None)
    for tau in ([1.0, 2.0], [3.0, 4.0]):
        m = make_learner('trig', 2, tau_home=tau)
        pub.publish_bytes(model_bytes(m, {'joint_names': NAMES[::-1]}))        # model order: joint2, joint1
        assert _until_command(rig, tau[::-1]) < 1.0
    pub.publish_bytes(b'PK\x03\x04 not a model')                           # latched depth 1: one at a time
    assert ros_graph.spin_until(lambda: rig.node.follower.rejected == 1, 1.0)
    pub.publish_bytes(model_bytes(make_learner('trig', 2), {'joint_names': ['x', 'y']}))
    assert ros_graph.spin_until(lambda: rig.node.follower.rejected == 2, 1.0)
    assert rig.state([0.1, 0.2]).tolist() == [4.0, 3.0]
    values = rig.diag()[2]
    assert values['models_rejected'] == '2' and values['states_without_model'] == '1'
    assert values['model_source'] == 'topic:/isl/model'


def test_the_learner_publishes_its_model_and_the_compensator_uses_it(ros_graph):
    from isl_ros.nodes.learner import LearnerNode
    ros_graph.add(LearnerNode, parameters={'learner': 'trig', 'n_joints': 2, 'tau_home': [1.5, -0.5],
                                           'model_period': 0.2})
    rig = Rig(ros_graph, {'mode': 'compensate', 'joints': NAMES})
    assert _until_command(rig, [1.5, -0.5], timeout=3.0) is not None


def _arm_rig(ros_graph, model, home, **params):
    from isl_ros.nodes.arm import ArmNode
    arm = ros_graph.add(ArmNode, parameters={'robot': '2r', 'physics_rate': 100.0, 'publish_rate': 100.0,
                                             'home': home})
    rig = Rig(ros_graph, {'model': model, 'mode': 'hold', 'torque_limits': [30.0, 10.0], **params})
    states = []
    rig.client.create_subscription(JointState, '/joint_states', lambda m: states.append(list(m.position)),
                                   wire.STATE)
    assert ros_graph.spin_until(lambda: len(rig.cmds) > 0, 3.0)        # joints known: references are taken
    return arm, rig, states


def test_hold_keeps_the_2r_pointing_up_and_learns_while_working(ros_graph, models, gt):
    """Up is unstable: Ĝ + PD holds it; each still segment gives one static pair with τ = G(q)."""
    arm, rig, states = _arm_rig(ros_graph, models['exact'], [UP[0] - 0.15, 0.15], learn_while_working=True,
                                still_vel_tol=2e-4, still_dwell=0.3, kp=20.0, kd=1.0)
    samples = []
    rig.client.create_subscription(Float64MultiArray, '/isl/samples',
                                   lambda m: samples.append(wire.SAMPLE.decode(m, 2)[0]), wire.RELIABLE)
    rig.reference(UP)
    t0 = time.monotonic()
    ros_graph.spin_until(lambda: len(samples) >= 1, 5.0)
    ros_graph.spin_for(0.5)
    tail = np.array(states[-50:])
    assert np.abs(tail - UP).max() < 2e-3, tail[-1]
    assert len(samples) == 1
    second = [UP[0] + 0.3, -0.4]
    rig.reference(second)
    t0 = time.monotonic()
    ros_graph.spin_until(lambda: len(samples) >= 2, 5.0)
    ros_graph.spin_for(0.7)                                                     # still: no further sample
    assert len(samples) == 2
    rows = np.vstack(samples)
    s = wire.SAMPLE.unpack(rows, 2)
    assert s['source'].tolist() == [wire.source_id('/compensator')] * 2 and s['seq'].tolist() == [1, 2]
    assert np.abs(s['q'][0] - UP).max() < 2e-3 and np.abs(s['q'][1] - second).max() < 2e-3
    assert np.abs(s['tau'] - gt.gravity_torque(s['q'])).max() < 2e-3
    assert rig.diag()[2]['samples_published'] == '2'


def test_kp_alone_lets_the_2r_fall_from_up(ros_graph, models):
    """The same set-up without Ĝ cannot hold the unstable configuration (so the test above can fail)."""
    arm, rig, states = _arm_rig(ros_graph, models['zero'], [UP[0] - 0.15, 0.15], kp=5.0, kd=0.5)
    rig.reference(UP)
    ros_graph.spin_for(2.5)
    assert np.abs(np.array(states[-1]) - UP).max() > 0.3


def test_every_command_published_was_safe():
    """Reads every command of this module's runs: n finite values, within the limits."""
    if not AUDIT:
        pytest.skip('no compensator ran in this session')
    bad = [(d, n, lim) for d, n, lim in AUDIT
           if len(d) != n or not np.all(np.isfinite(d)) or (lim is not None and np.any(np.abs(d) > lim))]
    assert not bad, bad[:5]
    assert len(AUDIT) > 500


def test_view_streams_the_state_and_g_hat_next_to_each_command(ros_graph, models):
    """view:=true: a Foxglove client sees the joint states and, per command, Ĝ(q) next to the torque sent."""
    import json
    from websockets.sync.client import connect
    from test_view import SUBPROTOCOL, Client
    from isl_ros.view import CHANNELS
    arm, rig, states = _arm_rig(ros_graph, models['exact'], [0.3, -0.2], view=True, view_port=0, kp=20.0, kd=1.0)
    view = rig.node.live_view
    with connect(f'ws://127.0.0.1:{view.port}', subprotocols=[SUBPROTOCOL], open_timeout=5) as ws:
        client = Client(ws)
        assert client.pump(lambda: client.info and len(client.channels) == len(CHANNELS))
        sub = client.subscribe([CHANNELS['joint_states'], CHANNELS['torque']])
        time.sleep(0.2)
        ros_graph.spin_for(0.5)
        assert client.pump(lambda: len(client.data.get(sub[CHANNELS['torque']], [])) >= 3
                           and len(client.data.get(sub[CHANNELS['joint_states']], [])) >= 3)
    tq = [json.loads(b) for b in client.data[sub[CHANNELS['torque']]]]
    sent = {tuple(np.round(c, 9)) for c in rig.cmds}
    for m in tq:
        assert tuple(np.round(m['applied'], 9)) in sent, 'applied = a command the compensator sent'
        np.testing.assert_allclose(np.subtract(m['applied'], m['g_hat']), m['error'], atol=1e-12)
    js = json.loads(client.data[sub[CHANNELS['joint_states']]][-1])
    assert js['name'] == ['joint1', 'joint2'] and len(js['position']) == 2


def test_view_port_in_use_stops_the_compensator_naming_it(ros_graph, models):
    import socket
    with socket.socket() as s:
        s.bind(('127.0.0.1', 0))
        s.listen()
        port = s.getsockname()[1]
        with pytest.raises(ParameterError, match="view_port"):
            Rig(ros_graph, {'model': models['exact'], 'view': True, 'view_port': port})
