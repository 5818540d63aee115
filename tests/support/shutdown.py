"""Every node stops within 2 s of SIGINT and of SIGTERM: each in its own process, and all seven in one
process (``launch_graph --in-process``).  Used by ``tests/test_reliability.py`` and ``bench/reliability.py``."""
import os
import signal
import subprocess
import sys
import time

import numpy as np

NODES = ('arm', 'learner', 'babbler', 'symmetry_discovery', 'compensator', 'recorder', 'replay')


def node_params(tmp):
    """Parameters with which each node starts for real (files it needs are made in ``tmp``)."""
    from isl_ros import bag, wire
    from isl_ros.learners import make_learner
    os.makedirs(tmp, exist_ok=True)
    model = os.path.join(tmp, 'comp_model.npz')
    make_learner('trig', 2, tau_home=[1.0, 0.5]).save(model, meta={'joint_names': ['joint1', 'joint2']})
    bag_dir = os.path.join(tmp, 'replay_bag')
    if not os.path.exists(bag_dir):
        with bag.BagWriter(bag_dir) as w:
            w.add_topic('/isl/samples', 'std_msgs/msg/Float64MultiArray')
            ts = bag.typestore()
            T = ts.types
            rows = wire.SAMPLE.pack(2, source=5, seq=1, w=1.0, tau=[0.0, 0.0], q=[0.1, 0.2])
            m = T['std_msgs/msg/Float64MultiArray'](layout=T['std_msgs/msg/MultiArrayLayout'](dim=[
                T['std_msgs/msg/MultiArrayDimension'](label=wire.SAMPLE.name, size=1, stride=7),
                T['std_msgs/msg/MultiArrayDimension'](label='columns', size=7, stride=7)], data_offset=0),
                data=np.asarray(rows, dtype=float).ravel())
            w.write('/isl/samples', 1, ts.serialize_cdr(m, 'std_msgs/msg/Float64MultiArray'))
    return {
        'arm': {'robot': '2r'},
        'learner': {'learner': 'trig', 'n_joints': 2, 'model_path': os.path.join(tmp, 'learner.npz'),
                    'checkpoint_period': 1.0},
        'babbler': {'mode': 'direction_sampling', 'n_joints': 2, 'sst_samples': 20},
        'symmetry_discovery': {'sst_samples': 10, 'n_targets': 2},
        'compensator': {'model': model, 'torque_limits': [30.0, 10.0]},
        'recorder': {'out': os.path.join(tmp, f'bag_{time.monotonic_ns()}')},
        'replay': {'bag': bag_dir, 'wait_timeout': 0.0},
    }


def _ros_args(name, params):
    from isl_ros.tools.launch_file import param_text
    out = ['--ros-args', '-r', f'__node:={name}']
    for k, v in params.items():
        out += ['-p', f'{k}:={param_text(v)}']
    return out


def _env(domain):
    return dict(os.environ, ROS_DOMAIN_ID=str(domain), ROS_AUTOMATIC_DISCOVERY_RANGE='LOCALHOST',
                PYTHONUNBUFFERED='1')


def wait_nodes(domain, names, timeout=60.0):
    """Wait until every node in ``names`` is in the graph of ``domain`` (a private context)."""
    import rclpy
    ctx = rclpy.Context()
    rclpy.init(context=ctx, domain_id=domain)
    node = rclpy.create_node('shutdown_watch', context=ctx)
    try:
        end = time.monotonic() + timeout
        while time.monotonic() < end:
            if set(names) <= set(node.get_node_names()):
                return True
            time.sleep(0.1)
        return False
    finally:
        node.destroy_node()
        rclpy.try_shutdown(context=ctx)


def stop_time(proc, sig, limit=10.0):
    """Seconds from ``sig`` to the exit of ``proc`` (None: still alive after ``limit``; then killed)."""
    t0 = time.monotonic()
    proc.send_signal(sig)
    try:
        proc.wait(limit)
    except subprocess.TimeoutExpired:
        proc.kill()
        proc.wait()
        return None
    return time.monotonic() - t0


def _start_separate(tmp, domain):
    params = node_params(tmp)
    return {name: subprocess.Popen([sys.executable, '-m', f'isl_ros.nodes.{name}'] + _ros_args(name, params[name]),
                                   env=_env(domain), stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
            for name in NODES}


def _start_one(tmp, domain):
    import json
    params = node_params(tmp)
    specs = [(name, _ros_args(name, params[name])) for name in NODES]
    return {'all': subprocess.Popen([sys.executable, '-c', ONE_PROCESS, json.dumps(specs)], env=_env(domain),
                                    stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)}


def shutdown_times(tmp, domains, settle=1.5):
    """The four cases at once, each on its own domain: every node in its own process (SIGINT; SIGTERM) and
    all in one process (SIGINT; SIGTERM); -> {case: {node or 'all': (seconds to stop or None, exit code)}}.

    Everything starts together (one start-up cost), works for ``settle`` s, then each process gets its
    signal in turn and the time to its exit is measured."""
    cases = {'separate/SIGINT': (_start_separate, signal.SIGINT), 'separate/SIGTERM': (_start_separate, signal.SIGTERM),
             'one_process/SIGINT': (_start_one, signal.SIGINT), 'one_process/SIGTERM': (_start_one, signal.SIGTERM)}
    procs = {}
    try:
        for (case, (start, _)), domain in zip(cases.items(), domains):
            procs[case] = start(os.path.join(tmp, case.replace('/', '_')), domain)
        for case, domain in zip(cases, domains):
            assert wait_nodes(domain, NODES), f'{case}: not every node came up'
        time.sleep(settle)                         # working: babbling, discovering, recording ...
        dead = {(c, n): p.returncode for c, ps in procs.items() for n, p in ps.items() if p.poll() is not None}
        assert not dead, f'died before the signal: {dead}'
        return {case: {name: (stop_time(p, cases[case][1]), p.returncode) for name, p in ps.items()}
                for case, ps in procs.items()}
    finally:
        for ps in procs.values():
            for p in ps.values():
                if p.poll() is None:
                    p.kill()
                    p.wait()


ONE_PROCESS = """
import importlib, json, sys
from isl_ros.ros.runtime import Runtime, exit_now
specs = json.loads(sys.argv[1])
rt = Runtime([sys.argv[0]], own_context=False, name='all_nodes')     # as launch_graph --in-process
try:
    for name, args in specs:
        rt.add(importlib.import_module(f'isl_ros.nodes.{name}').NODE_CLASS(cli_args=args))
    rt.spin_until_stopped()
finally:
    rt.close()
exit_now(rt.code)
"""


SIGNALS = {'SIGINT': signal.SIGINT, 'SIGTERM': signal.SIGTERM}


# ------------------------------------------------------------------------------------------ model files
SAVER = """
import sys, numpy as np
from isl_ros.learners import make_learner
from isl_ros.learners.model_file import save_npz
path, naive = sys.argv[1], sys.argv[2] == 'naive'
m = make_learner('llm', 3, radius=0.05, max_prototypes=20000)
rng = np.random.default_rng(0)
Q = rng.uniform(-3, 3, (4000, 3))
m.partial_fit(Q, np.cos(Q))
print('ready', flush=True)
i = 0
while True:
    i += 1
    meta = {'i': i}
    if naive:                        # what an unsafe writer does: straight into the file
        with open(path, 'wb') as fh:
            np.savez(fh, header=np.array('{}'), **m._arrays())
    else:
        m.save(path, meta=meta)
"""


def kill_during_saves(tmp, rounds=10, naive=False, rng=None):
    """Start a process that saves a ~MB model to one file in a loop, SIGKILL it at a random moment, load the
    file; ``rounds`` times.  -> {'rounds', 'loads_ok', 'load_errors', 'temporaries_left'}."""
    from isl_ros.learners import load_learner
    from isl_ros.learners.model_file import remove_stale_temporaries
    rng = rng or np.random.default_rng(0)
    path = os.path.join(tmp, 'killed.npz')
    out = {'rounds': rounds, 'loads_ok': 0, 'load_errors': [], 'temporaries_left': 0, 'writer': 'naive' if naive
           else 'save_npz'}
    for _ in range(rounds):
        p = subprocess.Popen([sys.executable, '-c', SAVER, path, 'naive' if naive else 'atomic'],
                             stdout=subprocess.PIPE, text=True)
        try:
            assert p.stdout.readline().strip() == 'ready'
            time.sleep(float(rng.uniform(0.05, 0.4)))
        finally:
            p.kill()
            p.wait()
        out['temporaries_left'] += len(remove_stale_temporaries(path))
        if not os.path.exists(path):
            continue
        try:
            if naive:
                np.load(path)['header']
            else:
                load_learner(path)
            out['loads_ok'] += 1
        except Exception as exc:           # noqa: BLE001 - any failure to load counts
            out['load_errors'].append(f'{type(exc).__name__}: {str(exc)[:80]}')
    return out
