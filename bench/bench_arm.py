"""Arm simulator throughput: physics steps/s and settled samples/s (direct, in-process, cross-process).

Small moves: a random walk of stable targets (step 0.05 rad per joint), commanding the exact
G(q*) from ground truth (fine in a benchmark; learners never do this).
Writes bench/results/arm.md.  Usage: python bench/bench_arm.py [--quick]
"""
import os
import platform
import subprocess
import sys
import time

import numpy as np

HERE = os.path.dirname(os.path.abspath(__file__))
sys.path.insert(0, os.path.join(HERE, '..', 'tests'))
os.environ.setdefault('ROS_AUTOMATIC_DISCOVERY_RANGE', 'LOCALHOST')

from isl_ros.procutil import die_with_parent  # noqa: E402
from isl_ros.sim.arm_sim import ArmSim  # noqa: E402
from isl_ros.sim.ground_truth import GroundTruth  # noqa: E402
from isl_ros.sim.robots import ROBOTS  # noqa: E402

QUICK = '--quick' in sys.argv


def walk(name, n, step=0.05, seed=0):
    spec, gt = ROBOTS[name], GroundTruth(ROBOTS[name])
    rng, q, out = np.random.default_rng(seed), ROBOTS[name].home.copy(), []
    while len(out) < n:
        c = q + rng.normal(0, step, spec.n)
        if np.all(c > spec.lower + 0.05) and np.all(c < spec.upper - 0.05) and gt.stiffness_eigenvalues(c).min() > 0.1:
            q = c
            out.append(q)
    T = np.array(out)
    return T, gt.gravity_torque(T)


def physics_rate(name, friction):
    sim = ArmSim(ROBOTS[name], friction=friction)
    sim.set_torque(GroundTruth(ROBOTS[name]).gravity_torque(ROBOTS[name].home))
    n = 20000 if QUICK else 100000
    t = time.perf_counter()
    sim.step(n)
    return n / (time.perf_counter() - t)


def direct(name, T, G):
    sim = ArmSim(ROBOTS[name])
    t, steps, errs, bad = time.perf_counter(), 0, [], 0
    for q, g in zip(T, G):
        r = sim.settle(g)
        steps += r.steps
        errs.append(np.abs(r.q - q).max())
        bad += r.status != 'settled'
    dt = time.perf_counter() - t
    return len(T) / dt, steps / len(T), float(np.max(errs)), bad


def ros_client(graph_or_ctx, n_joints, T, G, batch):
    """Send settle batches and wait for each reply; returns samples/s."""
    from std_msgs.msg import Float64MultiArray
    from isl_ros.wire import SETTLE_REQ
    graph = graph_or_ctx
    c = graph.node('bench_client')
    replies = []
    c.create_subscription(Float64MultiArray, '/arm/settled', replies.append, 100)
    pub = c.create_publisher(Float64MultiArray, '/arm/settle_request', 100)
    assert graph.spin_until(lambda: pub.get_subscription_count() > 0 and c.count_publishers('/arm/settled') > 0, 30)
    graph.spin_for(0.5)
    # warm-up one request
    pub.publish(SETTLE_REQ.encode(np.r_[0.0, G[0]][None]))
    assert graph.spin_until(lambda: replies, 30), 'no reply from arm'
    replies.clear()
    t = time.perf_counter()
    k = 0
    while k < len(T):
        rows = np.c_[np.arange(k, min(k + batch, len(T))), G[k:k + batch]]
        want = len(replies) + 1
        pub.publish(SETTLE_REQ.encode(rows))
        assert graph.spin_until(lambda: len(replies) >= want, 30), 'reply lost'
        k += len(rows)
    return len(T) / (time.perf_counter() - t)


def in_process(name, T, G, batch):
    from conftest import RosGraph, fresh_domain_id
    from isl_ros.nodes.arm import ArmNode
    g = RosGraph(fresh_domain_id())
    try:
        g.add(ArmNode, parameters={'robot': name})
        return ros_client(g, ROBOTS[name].n, T, G, batch)
    finally:
        g.close()


def cross_process(name, T, G, batch):
    from conftest import RosGraph
    dom = 150 + os.getpid() % 50
    env = dict(os.environ, ROS_DOMAIN_ID=str(dom), ROS_AUTOMATIC_DISCOVERY_RANGE='LOCALHOST')
    proc = subprocess.Popen([sys.executable, '-m', 'isl_ros.nodes.arm', '--ros-args', '-p', f'robot:={name}',
                             '--log-level', 'warn'], env=env, stdout=subprocess.DEVNULL,
                            preexec_fn=die_with_parent)
    g = RosGraph(dom)
    try:
        return ros_client(g, ROBOTS[name].n, T, G, batch)
    finally:
        g.close()
        proc.terminate()
        proc.wait(10)


def machine():
    cpu = next((ln.split(':', 1)[1].strip() for ln in open('/proc/cpuinfo') if ln.startswith('model name')), '?')
    return f'nproc {os.cpu_count()}, CPU {cpu}, Python {platform.python_version()}, {platform.platform()}'


def main():
    lines = ['# Arm simulator benchmark', '', f'Machine: {machine()}', '',
             'Small moves: random walk of stable targets, N(0, 0.05 rad) per joint, exact G(q*) commanded.', '',
             '## Physics steps/s (DIRECT, one process)', '', '| robot | physics rate [Hz] | no friction | friction 1 Nm |',
             '|---|---|---|---|']
    for name in ROBOTS:
        lines.append(f'| {name} | {ROBOTS[name].physics_rate:g} | {physics_rate(name, 0.0):,.0f} | '
                     f'{physics_rate(name, 1.0):,.0f} |')
    lines += ['', '## Settled samples/s (command -> settled state)', '',
              '| robot | path | batch | samples/s | mean steps/settle | max err [rad] | not settled |',
              '|---|---|---|---|---|---|---|']
    n = 200 if QUICK else 600
    for name in ROBOTS:
        T, G = walk(name, n)
        r, steps, err, bad = direct(name, T, G)
        lines.append(f'| {name} | ArmSim direct | - | {r:,.0f} | {steps:.0f} | {err:.1e} | {bad} |')
    T, G = walk('2r', n)
    for batch in (1, 32):
        lines.append(f'| 2r | node, same process (EventsExecutor) | {batch} | {in_process("2r", T, G, batch):,.0f} | | | |')
    for batch in (1, 32):
        lines.append(f'| 2r | node, separate process | {batch} | {cross_process("2r", T, G, batch):,.0f} | | | |')
    text = '\n'.join(lines) + '\n'
    print(text)
    os.makedirs(os.path.join(HERE, 'results'), exist_ok=True)
    with open(os.path.join(HERE, 'results', 'arm.md'), 'w') as f:
        f.write(text)


if __name__ == '__main__':
    main()
