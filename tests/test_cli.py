"""The ``ros2`` shim (isl_ros.tools.ros2) and ``launch_graph``.

* message -> YAML against text written out by hand in the ros2cli format;
* cross-process: a publisher (the real ``arm`` if it exists, else a fake arm
  written below) on a private domain id, read with ``ros2 topic echo/list/hz/info``
  and ``ros2 node list`` run as subprocesses of the shim;
* ``ros2 run`` errors and exec, graph files, ``launch_graph`` process handling.
"""
import os
import queue
import re
import shlex
import signal
import subprocess
import sys
import textwrap
import threading
import time

import pytest
import yaml

from isl_ros.tools.msg_yaml import message_to_yaml

BIN = os.path.dirname(sys.executable)
ROS2 = os.path.join(BIN, 'ros2')
LAUNCH_GRAPH = os.path.join(BIN, 'launch_graph')

# --------------------------------------------------------------------------------------
# message -> YAML (pure)
# --------------------------------------------------------------------------------------


def joint_state():
    from sensor_msgs.msg import JointState
    m = JointState()
    m.header.stamp.sec = 12
    m.header.stamp.nanosec = 500000000
    m.name = ['j0', 'j1']
    m.position = [0.5, -1.25]
    m.effort = [0.0, 2.0]
    return m


def test_yaml_joint_state():
    assert message_to_yaml(joint_state()) + '---\n' == textwrap.dedent("""\
        header:
          stamp:
            sec: 12
            nanosec: 500000000
          frame_id: ''
        name:
        - j0
        - j1
        position:
        - 0.5
        - -1.25
        velocity: []
        effort:
        - 0.0
        - 2.0
        ---
        """)


def test_yaml_clock():
    from rosgraph_msgs.msg import Clock
    m = Clock()
    m.clock.sec = 3
    m.clock.nanosec = 250
    assert message_to_yaml(m) == 'clock:\n  sec: 3\n  nanosec: 250\n'


def test_yaml_float64_multi_array():
    from isl_ros import wire
    m = wire.SAMPLE.encode([[1.0, 2.5, 1e-05], [float('nan'), float('inf'), -3.0]])
    assert message_to_yaml(m) == textwrap.dedent("""\
        layout:
          dim:
          - label: isl_ros/sample/v2
            size: 2
            stride: 6
          - label: columns
            size: 3
            stride: 3
          data_offset: 0
        data:
        - 1.0
        - 2.5
        - 1.0e-05
        - .nan
        - .inf
        - -3.0
        """)


def test_yaml_options_and_quoting():
    from std_msgs.msg import Float64MultiArray, String
    m = joint_state()
    # --flow-style: sequences inline, messages still block mappings (as ros2cli)
    assert message_to_yaml(m, flow_style=True) == textwrap.dedent("""\
        header:
          stamp:
            sec: 12
            nanosec: 500000000
          frame_id: ''
        name: [j0, j1]
        position: [0.5, -1.25]
        velocity: []
        effort: [0.0, 2.0]
        """)
    assert message_to_yaml(m, no_arr=True).splitlines()[5:] == [
        "name: '<sequence type: string, length: 2>'",
        "position: '<sequence type: double, length: 2>'",
        "velocity: '<sequence type: double, length: 0>'",
        "effort: '<sequence type: double, length: 2>'"]
    long = Float64MultiArray(data=[float(i) for i in range(5)])
    assert message_to_yaml(long, truncate_length=2).endswith("data:\n- 0.0\n- 1.0\n- '...'\n")
    assert message_to_yaml(String(data='true')) == "data: 'true'\n"
    assert message_to_yaml(String(data='abcdef'), truncate_length=3) == 'data: abc...\n'
    assert message_to_yaml(String(data='x'), no_str=True) == "data: '<string length: <1>>'\n"


# --------------------------------------------------------------------------------------
# cross-process helpers
# --------------------------------------------------------------------------------------

FAKE_ARM = '''\
"""Stand-in for isl_ros.nodes.arm: fixed JointState on /joint_states and /clock at 50 Hz."""
import sys
import rclpy
from rclpy.node import Node
from rosgraph_msgs.msg import Clock
from sensor_msgs.msg import JointState
from std_msgs.msg import Float64MultiArray

from isl_ros.ros.runtime import run_node


class FakeArm(Node):
    def __init__(self, **kwargs):
        kwargs.setdefault('node_name', 'arm')
        super().__init__(**kwargs)
        self.rate = self.declare_parameter('rate', 50.0).value
        self.pub = self.create_publisher(JointState, '/joint_states', 10)
        self.clock_pub = self.create_publisher(Clock, '/clock', 10)
        self.create_subscription(Float64MultiArray, '/effort_controller/commands', lambda m: None, 10)
        self.create_timer(1.0 / self.rate, self.tick)
        self.t = 0
        print(f'fake arm {self.get_fully_qualified_name()} ready', flush=True)

    def tick(self):
        m = JointState()
        m.header.stamp.sec = 7
        m.name = ['j0', 'j1']
        m.position = [0.5, -1.25]
        m.effort = [0.0, 2.0]
        self.pub.publish(m)
        c = Clock()
        self.t += 1
        c.clock.nanosec = self.t
        self.clock_pub.publish(c)


NODE_CLASS = FakeArm


def main():
    # the same main() as the package's nodes: sliced spin, own signal handler, bounded teardown
    return run_node(FakeArm)


if __name__ == '__main__':
    sys.exit(main())
'''

_domain_counter = iter(range(1000))


def private_env(**extra):
    """Environment on a fresh private domain id (101..200: apart from conftest's 1..100)."""
    from conftest import fresh_domain_id
    domain = fresh_domain_id() if 'ISL_TEST_DOMAINS' in os.environ else \
        101 + (os.getpid() * 11 + next(_domain_counter) * 17) % 100
    env = dict(os.environ, ROS_DOMAIN_ID=str(domain), ROS_AUTOMATIC_DISCOVERY_RANGE='LOCALHOST',
               ISL_ROS2_SHIM='1', PYTHONUNBUFFERED='1')
    env.update(extra)
    return env


class Proc:
    """A subprocess whose merged output is read line by line on a thread."""

    def __init__(self, cmd, env, **kw):
        self.p = subprocess.Popen(cmd, env=env, stdout=subprocess.PIPE, stderr=subprocess.STDOUT,
                                  text=True, **kw)
        self.lines = []
        self.q = queue.Queue()
        threading.Thread(target=self._read, daemon=True).start()

    def _read(self):
        for line in self.p.stdout:
            self.q.put(line)
        self.q.put(None)

    def wait_for(self, pattern, timeout=15.0):
        """Collect lines until one matches ``pattern``; return the match (fail on timeout)."""
        end = time.monotonic() + timeout
        rx = re.compile(pattern)
        while time.monotonic() < end:
            try:
                line = self.q.get(timeout=max(0.01, end - time.monotonic()))
            except queue.Empty:
                break
            if line is None:
                break
            self.lines.append(line)
            m = rx.search(line)
            if m:
                return m
        pytest.fail(f'no line matching {pattern!r} within {timeout}s; output:\n{self.text()}')

    def finish(self, timeout=15.0):
        rc = self.p.wait(timeout=timeout)
        while True:
            try:
                line = self.q.get(timeout=2.0)
            except queue.Empty:
                break
            if line is None:
                break
            self.lines.append(line)
        return rc

    def text(self):
        return ''.join(self.lines)

    def kill(self):
        if self.p.poll() is None:
            self.p.kill()
            self.p.wait()


def ros2(env, *args, timeout=30):
    return subprocess.run([ROS2, *args], env=env, capture_output=True, text=True, timeout=timeout)


def ros2_parallel(env, *calls, timeout=30):
    """Run several ``ros2`` calls at once (each spins ~3.5 s for discovery)."""
    procs = [subprocess.Popen([ROS2, *a], env=env, stdout=subprocess.PIPE, stderr=subprocess.PIPE,
                              text=True) for a in calls]
    return [(p.wait(timeout=timeout),) + p.communicate() for p in procs]


def _stop(proc, timeout=5):
    proc.p.send_signal(signal.SIGINT)
    try:
        proc.p.wait(timeout=timeout)
    except subprocess.TimeoutExpired:
        proc.kill()


@pytest.fixture(scope='module')
def publisher(tmp_path_factory):
    """The fake arm (fixed messages, 50 Hz) on a private domain; yields (env, True)."""
    env = private_env()
    script = tmp_path_factory.mktemp('fake') / 'fake_arm.py'
    script.write_text(FAKE_ARM)
    proc = Proc([sys.executable, str(script)], env)
    try:
        yield env, True
    finally:
        _stop(proc)


def test_real_arm_topic_list_right_after_start_and_echo_once():
    """The real arm (console script ``arm``) read through the shim.  A ``topic list`` started the moment
    the arm says it is up lists every topic it has (the shim waits until the graph stops changing, as
    ros2cli's daemon would know it): once it missed effort_controller/commands."""
    env = private_env()
    proc = Proc([os.path.join(BIN, 'arm'), '--ros-args', '-p', 'real_time_factor:=0.0'], env)
    try:
        proc.wait_for(r'arm 2r: 2 joints', timeout=30)
        (rc_l, listed, err_l), (rc_e, shown, err_e) = ros2_parallel(
            env, ['topic', 'list'], ['topic', 'echo', '--once', '--spin-time', '15', '/joint_states'], timeout=40)
        assert rc_l == 0, err_l
        for t in ('/joint_states', '/clock', '/diagnostics', '/robot_description', '/effort_controller/commands',
                  '/arm/settle_request', '/arm/settled'):
            assert t in listed.split(), listed
        assert rc_e == 0, err_e
        assert shown.startswith('header:\n  stamp:\n    sec: ') and shown.endswith('\n---\n')
        msg = yaml.safe_load(shown[:-len('---\n')])
        assert list(msg) == ['header', 'name', 'position', 'velocity', 'effort']
        assert len(msg['name']) == len(msg['position']) > 0
    finally:
        _stop(proc)


def test_standard_arm_topic_list_info_echo_right_after_start():
    """issue 12 §3: an arm with ``sim_services`` false (what a ros2_control arm has) read through the
    shim the moment it says it is up: ``topic list`` shows its four topics and no ``arm/*``, ``topic
    info`` of ``effort_controller/commands`` already counts the arm's subscription, ``topic echo``
    gets a joint state (each waits for discovery, as ros2cli's daemon would know the graph; 8 s: a
    loaded machine announces a new node's endpoints seconds apart)."""
    env = private_env()
    proc = Proc([os.path.join(BIN, 'arm'), '--ros-args', '-p', 'sim_services:=false',
                 '-p', 'real_time_factor:=0.0'], env)
    try:
        proc.wait_for(r'arm 2r: 2 joints', timeout=30)
        (rc_l, listed, err_l), (rc_i, info, err_i), (rc_e, shown, err_e) = ros2_parallel(
            env, ['topic', 'list', '--spin-time', '8'],
            ['topic', 'info', '--spin-time', '8', '/effort_controller/commands'],
            ['topic', 'echo', '--once', '--spin-time', '15', '/joint_states'], timeout=40)
        assert rc_l == 0 and rc_i == 0 and rc_e == 0, (err_l, err_i, err_e)
        topics = listed.split()
        for t in ('/joint_states', '/clock', '/diagnostics', '/effort_controller/commands'):
            assert t in topics, listed
        assert not [t for t in topics if t.startswith('/arm/')], listed
        assert 'Type: std_msgs/msg/Float64MultiArray' in info and 'Subscription count: 1' in info, info
        assert yaml.safe_load(shown[:-len('---\n')])['name'] == ['joint1', 'joint2'], shown
    finally:
        _stop(proc)


# --------------------------------------------------------------------------------------
# ros2 topic / node against a running publisher
# --------------------------------------------------------------------------------------

def test_topic_echo_once(publisher):
    env, fake = publisher
    r = ros2(env, 'topic', 'echo', '--once', '--spin-time', '15', '/joint_states')
    assert r.returncode == 0, r.stderr
    assert r.stdout.startswith('header:\n  stamp:\n    sec: ') and r.stdout.endswith('\n---\n'), r.stdout
    assert r.stdout.count('---\n') == 1
    msg = yaml.safe_load(r.stdout[:-len('---\n')])
    assert list(msg) == ['header', 'name', 'position', 'velocity', 'effort']
    if fake:
        assert r.stdout == textwrap.dedent("""\
            header:
              stamp:
                sec: 7
                nanosec: 0
              frame_id: ''
            name:
            - j0
            - j1
            position:
            - 0.5
            - -1.25
            velocity: []
            effort:
            - 0.0
            - 2.0
            ---
            """)
    else:
        assert len(msg['name']) == len(msg['position']) > 0


def test_topic_echo_field_and_type(publisher):
    env, fake = publisher
    r = ros2(env, 'topic', 'echo', '/joint_states', 'sensor_msgs/msg/JointState', '--once',
             '--field', 'header.stamp', '--spin-time', '15')
    assert r.returncode == 0, r.stderr
    assert re.fullmatch(r'sec: \d+\nnanosec: \d+\n---\n', r.stdout), r.stdout


def test_topic_list_info_node_list(publisher):
    env, fake = publisher
    ros2(env, 'topic', 'echo', '--once', '--spin-time', '15', '/clock')   # the node is up
    calls = {'list': ['topic', 'list'], 'list_t': ['topic', 'list', '-t'],
             'info': ['topic', 'info', '/joint_states'],
             'unknown': ['topic', 'info', '/no_such_topic', '--spin-time', '0.5'],
             'nodes': ['node', 'list']}
    procs = {k: subprocess.Popen([ROS2, *a], env=env, stdout=subprocess.PIPE, stderr=subprocess.PIPE,
                                 text=True) for k, a in calls.items()}     # in parallel: ~4 s
    res = {k: (p.wait(timeout=30),) + p.communicate() for k, p in procs.items()}
    rc, out, err = res['list']
    assert rc == 0, err
    topics = out.split()
    for t in ('/joint_states', '/clock', '/effort_controller/commands', '/parameter_events', '/rosout'):
        assert t in topics, out
    assert topics == sorted(topics)
    lines = res['list_t'][1].splitlines()
    assert '/joint_states [sensor_msgs/msg/JointState]' in lines, lines
    assert '/clock [rosgraph_msgs/msg/Clock]' in lines
    assert '/effort_controller/commands [std_msgs/msg/Float64MultiArray]' in lines
    rc, out, err = res['info']
    assert rc == 0, err
    assert out == 'Type: sensor_msgs/msg/JointState\nPublisher count: 1\nSubscription count: 0\n'
    rc, out, err = res['unknown']
    assert rc == 1 and "Unknown topic '/no_such_topic'" in err
    rc, out, err = res['nodes']
    assert rc == 0, err
    assert '/arm' in out.split(), out
    assert '_ros2cli' not in out          # the shim's own node is hidden


def test_topic_hz_and_ctrl_c(publisher):
    env, fake = publisher
    p = Proc([ROS2, 'topic', 'hz', '/joint_states', '--window', '20'], env)
    try:
        p.wait_for(r'^average rate: ', timeout=20)
        p.wait_for(r'window: \d+$', timeout=5)
        first = ''.join(p.lines[-2:])
        m = re.fullmatch(r'average rate: (\d+\.\d{3})\n\tmin: (\d+\.\d{3})s max: (\d+\.\d{3})s '
                         r'std dev: (\d+\.\d{5})s window: (\d+)\n', first)
        assert m, first
        rate, lo, hi, _std, window = (float(g) for g in m.groups())
        assert 0 < window <= 20 and lo <= hi and rate > 0
        if fake:
            assert 20 < rate < 80      # published at 50 Hz
        p.p.send_signal(signal.SIGINT)
        assert p.finish(timeout=10) == 0
        assert 'Traceback' not in p.text(), p.text()
    finally:
        p.kill()


# --------------------------------------------------------------------------------------
# ros2 run / pkg
# --------------------------------------------------------------------------------------

def test_run_unknown_executable_and_package():
    env = private_env()
    r = ros2(env, 'run', 'isl_ros', 'no_such_exe')
    assert r.returncode == 1 and 'Traceback' not in r.stderr
    assert "No executable 'no_such_exe' found in package 'isl_ros'" in r.stderr
    assert 'launch_graph' in r.stderr and 'learner' in r.stderr      # lists what exists
    r = ros2(env, 'run', 'no_such_pkg', 'x')
    assert r.returncode == 1 and "Package 'no_such_pkg' not found" in r.stderr
    r = ros2(env, 'run', 'isl_ros')
    assert r.returncode == 1 and 'executable_name' in r.stderr


def test_run_execs_with_arguments():
    env = private_env()
    r = ros2(env, 'run', 'isl_ros', 'launch_graph', 'arm.launch.yaml', 'robot:=3r', '--print')
    assert r.returncode == 0, r.stderr
    assert re.search(r'^arm-1: \S*arm --ros-args -r __node:=arm -p robot:=3r '
                     r'-p real_time_factor:=1.0 -p sim_services:=true$', r.stdout, re.M), r.stdout
    r = ros2(env, 'pkg', 'executables', 'isl_ros')
    assert r.returncode == 0
    for exe in ('arm', 'learner', 'babbler', 'learn', 'evaluate', 'launch_graph'):
        assert f'isl_ros {exe}' in r.stdout.splitlines()


# --------------------------------------------------------------------------------------
# launch files and launch_graph
# --------------------------------------------------------------------------------------

def test_launch_file_arguments_substitutions_and_errors(tmp_path):
    g = tmp_path / 'g.launch.yaml'
    g.write_text(textwrap.dedent("""\
        launch:
        - arg: {name: robot, default: 2r, description: the robot}
        - arg: {name: rtf, default: '1.0'}
        - arg: {name: tag, description: required one}
        - node:
            pkg: isl_ros
            exec: arm
            name: arm_$(var tag)
            namespace: $(var tag)
            param:
            - {name: robot, value: $(var robot)}
            - {name: real_time_factor, value: $(var rtf)}
            - {name: label, value: 'r-$(var robot)'}
            - {name: gains, value: [1.0, 2.5]}
            - {name: flag, value: true}
            - {name: quoted, value: 'true'}
            remap:
            - {from: joint_states, to: /robot/joint_states}
        - node: {pkg: isl_ros, exec: babbler}
        """))
    env = private_env()
    run = lambda f, *a: subprocess.run([LAUNCH_GRAPH, str(f), *a], env=env, capture_output=True,
                                       text=True, timeout=30)
    r = run(g, 'tag:=x', 'robot:=3r', 'rtf:=0.0', '--print')
    assert r.returncode == 0, r.stderr
    arm, babbler = r.stdout.splitlines()
    assert shlex.split(arm.split(': ', 1)[1])[1:] == [
        '--ros-args', '-r', '__node:=arm_x', '-r', '__ns:=/x', '-p', 'robot:=3r', '-p', 'real_time_factor:=0.0',
        '-p', 'label:=r-3r', '-p', 'gains:=[1.0, 2.5]', '-p', 'flag:=true', '-p', "quoted:='true'",
        '-r', 'joint_states:=/robot/joint_states'], arm
    assert babbler.startswith('babbler-1: ')
    r = run(g, '--print')
    assert r.returncode == 1 and "argument 'tag' has no default" in r.stderr
    r = run(g, 'tag:=x', 'bogus:=1', '--print')
    assert r.returncode == 1 and "unknown launch argument 'bogus'" in r.stderr
    r = run(g, '--show-args')
    assert "'robot':" in r.stdout and "(default: '2r')" in r.stdout and '(required)' in r.stdout
    # anything outside the subset is refused, naming what is not supported
    for text, what in (("launch:\n- include: {file: x.launch.yaml}\n", "unsupported action 'include'"),
                       ("launch:\n- node: {pkg: isl_ros, exec: arm, if: 'true'}\n", "unsupported key 'if'"),
                       ("launch:\n- node: {pkg: isl_ros, exec: arm, param: [{name: a, value: $(arg x)}]}\n",
                        "unsupported substitution '$(arg x)'"),
                       ("nodes: []\n", "root 'launch:'")):
        bad = tmp_path / 'bad.launch.yaml'
        bad.write_text(text)
        r = run(bad, '--print')
        assert r.returncode == 1 and what in r.stderr, (text, r.stderr)


def test_shipped_launch_files():
    env = private_env()
    r = ros2(env, 'launch', 'isl_ros', 'learn.launch.yaml', 'robot:=3r', '--print')
    assert r.returncode == 0, r.stderr
    labels = [line.split(':')[0] for line in r.stdout.splitlines()]
    assert labels == ['arm-1', 'learner-1', 'babbler-1']
    assert r.stdout.count('-p robot:=3r') == 3          # arm, learner and babbler (their per-robot defaults)
    assert '-p mode:=direction_sampling' in r.stdout      # the graph babbles without predefined goals
    r = ros2(env, 'launch', 'isl_ros', 'learn', 'namespace:=arm1', '--print')
    assert r.returncode == 0 and r.stdout.count('-r __ns:=/arm1') == 3, r.stdout + r.stderr
    r = subprocess.run([LAUNCH_GRAPH, 'arm.launch.yaml', '--print'], env=env, capture_output=True,
                       text=True, timeout=30)
    assert r.returncode == 0 and r.stdout.count('\n') == 1 and '__node:=arm' in r.stdout
    for name in ('arm', 'learn', 'symmetry_discovery'):
        doc = yaml.safe_load(open(os.path.join(os.path.dirname(__file__), '..', 'isl_ros', 'launch',
                                               f'{name}.launch.yaml')))
        assert list(doc) == ['launch'] and all(len(a) == 1 and set(a) <= {'arg', 'node'} for a in doc['launch'])


def _script(tmp_path, name, text):
    """An executable script run by this interpreter (a launch node without pkg: exec is a path)."""
    path = tmp_path / name
    path.write_text(f'#!{sys.executable}\n' + text)
    path.chmod(0o755)
    return path


def _fake_launch(tmp_path, extra_nodes=''):
    script = _script(tmp_path, 'fake_arm.py', FAKE_ARM)
    g = tmp_path / 'two.launch.yaml'
    g.write_text(textwrap.dedent(f"""\
        launch:
        - node:
            exec: {script}
            name: a
            param: [{{name: rate, value: 20.0}}]
        - node:
            exec: {script}
            name: b
            remap: [{{from: /joint_states, to: /b/joint_states}}]
        """) + extra_nodes)
    return g


def _gone(pid):
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return True
    try:    # a zombie of ours? launch_graph reaps its children, so it must not be one
        with open(f'/proc/{pid}/stat') as f:
            return f.read().split()[2] == 'Z'
    except OSError:
        return True


def test_launch_graph_two_processes_stop_cleanly(tmp_path):
    env = private_env()
    p = Proc([LAUNCH_GRAPH, str(_fake_launch(tmp_path))], env)
    try:
        pids = [int(p.wait_for(r'^\[INFO\] \[fake_arm.py-1\]: process started with pid \[(\d+)\]').group(1)),
                int(p.wait_for(r'^\[INFO\] \[fake_arm.py-2\]: process started with pid \[(\d+)\]').group(1))]
        p.wait_for(r'^\[fake_arm.py-[12]\] fake arm /[ab] ready')
        p.wait_for(r'^\[fake_arm.py-[12]\] fake arm /[ab] ready')
        (_, nodes, _), (_, topics, _) = ros2_parallel(env, ['node', 'list'], ['topic', 'list'])
        assert {'/a', '/b'} <= set(nodes.split()), nodes
        assert '/b/joint_states' in topics.split(), topics
        p.p.send_signal(signal.SIGINT)
        assert p.finish() == 0, p.text()
        out = p.text()
        assert out.count('process has finished cleanly') == 2, out
        assert 'Traceback' not in out
        assert all(_gone(pid) for pid in pids)
    finally:
        p.kill()


def test_launch_graph_node_failure_stops_the_others(tmp_path):
    crash = _script(tmp_path, 'crash.py', 'import sys, time\ntime.sleep(1.5)\nprint("crashing", flush=True)\n'
                                          'sys.exit(3)\n')
    env = private_env()
    p = Proc([LAUNCH_GRAPH, str(_fake_launch(tmp_path, f'- node: {{exec: {crash}}}\n'))], env)
    try:
        rc = p.finish(timeout=30)
        out = p.text()
        assert rc == 3, out
        assert re.search(r'^\[crash.py-1\] crashing$', out, re.M), out
        assert re.search(r"^\[ERROR\] \[crash.py-1\]: process has died \[pid \d+, exit code 3,", out, re.M)
        assert out.count('process has finished cleanly') == 2, out
    finally:
        p.kill()


def test_launch_graph_respawns_a_node_that_dies_up_to_its_retries(tmp_path):
    """respawn: true (launch's): the process is started again after respawn_delay, respawn_max_retries times;
    then its death ends the launch as any other; exit code 2 (a bad parameter) is never respawned."""
    from isl_ros.tools.launch_file import LaunchError, load
    from isl_ros.tools.launch_graph import _may_respawn
    crash = _script(tmp_path, 'crash.py', 'import sys, time\ntime.sleep(0.2)\nprint("crashing", flush=True)\n'
                                          'sys.exit(3)\n')
    g = tmp_path / 'respawn.launch.yaml'
    g.write_text(f'launch:\n- node: {{exec: {crash}, respawn: true, respawn_delay: 0.1, respawn_max_retries: 2}}\n')
    p = Proc([LAUNCH_GRAPH, str(g)], private_env())
    try:
        rc = p.finish(timeout=60)
        out = p.text()
        assert rc == 3, out
        assert out.count('] crashing') == 3, out
        assert len(re.findall(r'process has died \[pid \d+, exit code 3\]: respawning it in 0.1 s', out)) == 2, out
        assert re.search(r"^\[ERROR\] \[crash.py-1\]: process has died \[pid \d+, exit code 3,", out, re.M), out
    finally:
        p.kill()
    spec = load(str(g)).nodes[0]
    assert (spec.respawn, spec.respawn_delay, spec.respawn_max_retries) == (True, 0.1, 2)
    assert _may_respawn(spec, 3, 1) and not _may_respawn(spec, 3, 2) and not _may_respawn(spec, 2, 0)
    bad = tmp_path / 'bad.launch.yaml'
    for text, what in (('respawn: maybe', 'respawn must be true or false'),
                       ('respawn: true, respawn_max_retries: 1.5', 'respawn_max_retries an integer'),
                       ('respawn: true, respawn_delay: -1', 'respawn_delay must be >= 0')):
        bad.write_text(f'launch:\n- node: {{exec: {crash}, {text}}}\n')
        with pytest.raises(LaunchError, match=what):
            load(str(bad))


HANGING_NODE = """\
import sys, time
from rclpy.node import Node
from isl_ros.ros.runtime import run_node


class Hangs(Node):
    def __init__(self):
        super().__init__('hangs')
        self.saved = False
        print('up', flush=True)

    def before_teardown(self):
        time.sleep(0.5)                  # the node's own last work is not cut short
        print('saved', flush=True)

    def destroy_node(self):
        time.sleep(1000)                 # stands in for a teardown stuck inside DDS


sys.exit(run_node(Hangs))
"""


def test_node_main_ends_a_hung_ros_teardown(tmp_path):
    """run_node: Ctrl-C, the node's before_teardown runs whole, a hung teardown is cut after 3 s."""
    script = tmp_path / 'hangs.py'
    script.write_text(HANGING_NODE)
    p = Proc([sys.executable, str(script)], private_env())
    try:
        p.wait_for(r'^up$')
        t0 = time.monotonic()
        p.p.send_signal(signal.SIGINT)
        assert p.finish(timeout=20) == 0, p.text()
        took = time.monotonic() - t0
        out = p.text()
        assert 'saved' in out and 'ROS teardown did not finish in 3 s' in out, out
        assert 3.0 <= took < 10.0, took
    finally:
        p.kill()


def test_ros2_launch_learn_launch_file_in_process_sigterm():
    """The shipped learn.launch.yaml, run for real by the shim (3R, in a namespace, one process):
    arm, learner and babbler come up under /a, the learner publishes /a/learned_torque; SIGTERM stops it."""
    env = private_env()
    p = Proc([ROS2, 'launch', 'isl_ros', 'learn.launch.yaml', 'robot:=3r', 'tau_home:=[0.0, 0.0, 0.6]',
              'learner:=trig', 'namespace:=a', '--in-process'], env)
    try:
        p.wait_for(r'babbler-1: /a/babbler \(isl_ros\.nodes\.babbler\.BabblerNode\) in process', timeout=30)
        (_, nodes, _), (_, topics, _) = ros2_parallel(env, ['node', 'list'], ['topic', 'list', '-t'])
        assert {'/a/arm', '/a/learner', '/a/babbler'} <= set(nodes.split()), nodes
        assert '/a/learned_torque [sensor_msgs/msg/JointState]' in topics.splitlines(), topics
        assert '/a/arm/settle_request [std_msgs/msg/Float64MultiArray]' in topics.splitlines(), topics
        p.wait_for(r'exploring the SST', timeout=30)          # the babbler drives the arm
        p.p.send_signal(signal.SIGTERM)
        assert p.finish() == 0, p.text()
        assert 'Traceback' not in p.text() and 'remap rule' not in p.text()
    finally:
        p.kill()
