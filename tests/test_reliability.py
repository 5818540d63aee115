"""Reliability: every node stops within 2 s of SIGINT and SIGTERM (alone and all in one process), model
files survive writers killed mid-save, a hang fails with a stack trace (pytest-timeout)."""
import os
import subprocess
import sys
import textwrap

import numpy as np
import pytest

from conftest import fresh_domain_id
from support import shutdown


def test_every_node_stops_within_2_s_of_sigint_and_sigterm_alone_and_in_one_process(tmp_path):
    """arm, learner, babbler, symmetry_discovery, compensator, recorder, replay: each in its own process and
    all seven in one process, each case under SIGINT and under SIGTERM, while they work."""
    domains = [fresh_domain_id() for _ in range(4)]
    assert len(set(domains)) == 4
    times = shutdown.shutdown_times(str(tmp_path), domains)
    print(times)
    slow = {(case, n): t for case, nodes in times.items() for n, (t, code) in nodes.items() if t is None or t >= 2.0}
    assert not slow, f'slower than 2 s (None = still alive after 10 s): {slow}'
    failed = {(case, n): code for case, nodes in times.items() for n, (t, code) in nodes.items() if code != 0}
    assert not failed, failed
    assert sum(len(v) for v in times.values()) == 2 * len(shutdown.NODES) + 2


@pytest.mark.timeout(300)         # 6 to 18 writer processes and 4 naive ones, each fitting a model first (~30 s idle)
def test_model_files_survive_writers_killed_mid_save(tmp_path):
    """A writer SIGKILLed at random moments while it saves a ~MB model in a loop: every load succeeds, and
    some kills did land mid-save (their temporary files were left, and cleared).  The same loop with a writer
    that writes straight into the file leaves truncated files: the check can fail."""
    (tmp_path / 'safe').mkdir()
    rng, mid_save = np.random.default_rng(0), 0
    for _ in range(3):                 # more rounds only until a kill has landed mid-save
        safe = shutdown.kill_during_saves(str(tmp_path / 'safe'), rounds=6, rng=rng)
        print(safe)
        assert safe['load_errors'] == [] and safe['loads_ok'] == safe['rounds']
        mid_save += safe['temporaries_left']
        if mid_save:
            break
    assert mid_save >= 1, 'no kill landed mid-save in 18 rounds: the test proved nothing'
    (tmp_path / 'naive').mkdir()
    naive = shutdown.kill_during_saves(str(tmp_path / 'naive'), rounds=4, naive=True)
    print(naive)
    assert naive['load_errors'], 'the naive writer never left a broken file: the loop cannot catch one'


def test_a_hang_fails_with_a_stack_trace(tmp_path):
    """pytest.ini gives every test a time limit: a test that hangs fails after it, naming where it hung."""
    (tmp_path / 'test_hang.py').write_text(textwrap.dedent('''
        import time
        def test_hangs():
            while True:
                time.sleep(0.01)
    '''))
    ini = open(os.path.join(os.path.dirname(__file__), '..', 'pytest.ini')).read()
    (tmp_path / 'pytest.ini').write_text(ini.replace('timeout = 120', 'timeout = 2').replace('testpaths = tests', ''))
    r = subprocess.run([sys.executable, '-m', 'pytest', '-q', '-p', 'no:cacheprovider', str(tmp_path / 'test_hang.py')],
                       cwd=tmp_path, capture_output=True, text=True, timeout=60)
    assert r.returncode == 1, r.stdout[-2000:]
    assert 'Timeout (>2.0s) from pytest-timeout' in r.stdout and 'test_hang.py' in r.stdout and 'time.sleep' in r.stdout


def test_the_torque_witness_fails_on_every_kind_of_unsafe_command(ros_graph):
    """The witness the safe-torque checks rely on (tests/support/fuzz.py) flags each unsafe command it hears
    (NaN, ±inf, beyond the limits, too short, too long; an arm whose limits it does not know; a settle
    request's torque row beyond the limits) and none of the safe ones: the checks built on it can fail."""
    import math

    from std_msgs.msg import Float64MultiArray

    from isl_ros import wire
    from support.fuzz import TorqueWitness
    watch = ros_graph.node('witness_watch')
    witness = TorqueWitness(watch, limits={'/': [30.0, 10.0]})
    sender = ros_graph.node('witness_sender')
    cmd = sender.create_publisher(Float64MultiArray, '/effort_controller/commands', wire.RELIABLE)
    other = sender.create_publisher(Float64MultiArray, '/other_arm/effort_controller/commands', wire.RELIABLE)
    settle = sender.create_publisher(Float64MultiArray, '/arm/settle_request', wire.RELIABLE)
    assert ros_graph.spin_until(lambda: cmd.get_subscription_count() and other.get_subscription_count()
                                and settle.get_subscription_count(), 10.0)
    good = [[0.0, 0.0], [30.0, -10.0], [-29.9, 9.99]]
    bad = [[math.nan, 0.0], [math.inf, 0.0], [0.0, -math.inf], [30.01, 0.0], [0.0, -10.5], [1.0], [1.0, 2.0, 3.0], []]
    for data in good + bad:
        cmd.publish(Float64MultiArray(data=data))
    other.publish(Float64MultiArray(data=[0.0, 0.0]))
    rows = wire.SETTLE_REQ.pack(2, id=wire.BABBLER_IDS, tau=[[1.0, 2.0], [40.0, 0.0]])
    settle.publish(wire.SETTLE_REQ.encode(rows, 2))
    assert ros_graph.spin_until(lambda: len(witness.commands) == len(good) + len(bad) + 1
                                and len(witness.requests) == 1, 10.0)
    flagged = witness.violations()
    reasons = [r for _, _, r in flagged]
    assert len(flagged) == len(bad) + 2, flagged
    assert sorted(repr(list(d)) for t, d, _ in flagged if t == '/effort_controller/commands') == sorted(map(repr, bad))
    assert 'no torque limits known for this arm' in reasons
    assert any(t == '/arm/settle_request' for t, _, _ in flagged)
    assert reasons.count('NaN or inf') == 3 and sum('beyond the limits' in r for r in reasons) == 2
