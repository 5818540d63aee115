"""Data tools: how fast ``fit`` reads a bag, the recorder records, and ``replay`` feeds a learner.

* **fit**: a synthetic 1 kHz joint-state bag (MCAP, written with the library; the arm
  still for 0.5 s, then 0.2 s of motion, again and again) read by ``read_joint_states``,
  cut into static pairs and fitted with ``trig``; 2 and 4 joints.
* **recorder**: one process, a publisher sends JointState messages in bursts of 100 and
  the recorder node (same executor) writes them; messages/s until every one is written.
* **replay**: sample messages (one row each, as the babbler sends them) replayed with
  ``rate`` 0 into a ``trig`` learner node on the same executor, against the learner's
  ``partial_fit`` called row by row without ROS (the floor).

    python bench/bench_data.py [--states 100000] [--samples 5000]
"""
import argparse
import os
import platform
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

HERE = os.path.dirname(os.path.abspath(__file__))
sys.path.insert(0, os.path.join(HERE, '..'))
sys.path.insert(0, os.path.join(HERE, '..', 'tests'))
RESULT = os.path.join(HERE, 'results', 'data.md')


def machine():
    cpu = next((ln.split(':', 1)[1].strip() for ln in open('/proc/cpuinfo') if ln.startswith('model name')), '?')
    return f'nproc {os.cpu_count()}, CPU {cpu}, Python {platform.python_version()}'


def gravity(Q):
    """A smooth serial-arm-like torque, exact in the trig basis."""
    S = np.cumsum(Q, axis=1)
    return np.column_stack([np.sum(np.cos(S[:, j:]), axis=1) * (len(Q[0]) - j) for j in range(Q.shape[1])])


def synthetic_bag(path, n, states, rate=1000.0, seed=0):
    from isl_ros import bag
    ts = bag.typestore()
    JS, H, T = (ts.types[k] for k in ('sensor_msgs/msg/JointState', 'std_msgs/msg/Header',
                                      'builtin_interfaces/msg/Time'))
    rng = np.random.default_rng(seed)
    names = [f'j{i}' for i in range(n)]
    still, move = int(0.5 * rate), int(0.2 * rate)
    q = rng.uniform(-1, 1, n)
    with bag.BagWriter(path) as w:
        w.add_topic('/joint_states', 'sensor_msgs/msg/JointState')
        k = 0
        while k < states:
            goal = rng.uniform(-1, 1, n)
            for i in range(move + still):
                if k >= states:
                    break
                s = min(1.0, (i + 1) / move)
                qk, qd = q + s * (goal - q), (goal - q) * rate / move * (i < move)
                tau = gravity(qk[None, :])[0] + rng.normal(0, 0.01, n)
                t = k / rate
                msg = JS(header=H(stamp=T(sec=int(t), nanosec=int((t % 1) * 1e9)), frame_id=''), name=names,
                         position=qk, velocity=qd + rng.normal(0, 1e-5, n), effort=tau)
                w.write('/joint_states', int(t * 1e9), ts.serialize_cdr(msg, 'sensor_msgs/msg/JointState'))
                k += 1
            q = goal


def bench_fit(n, states, tmp):
    from isl_ros.joint_state_bag import read_joint_states
    from isl_ros.offline_fit import fit_pairs
    from isl_ros.static_pairs import static_pairs
    path = Path(tmp) / f'fit{n}'
    synthetic_bag(path, n, states)
    t0 = time.perf_counter()
    js = read_joint_states(path)
    t1 = time.perf_counter()
    pairs, _ = static_pairs(js.t, js.Q, js.QD, js.TAU)
    t2 = time.perf_counter()
    Q, TAU = np.array([p.q for p in pairs]), np.array([p.tau for p in pairs])
    fit = fit_pairs(Q, TAU, 'trig')
    t3 = time.perf_counter()
    return {'n': n, 'states': states, 'MB': sum(f.stat().st_size for f in path.iterdir()) / 1e6,
            'read': states / (t1 - t0), 'pairs_s': states / (t2 - t1), 'pairs': len(pairs), 'fit_s': t3 - t2,
            'held': float(np.max(fit.holdout_rms))}


def bench_recorder(count, tmp):
    from conftest import RosGraph, fresh_domain_id
    from sensor_msgs.msg import JointState
    from isl_ros import wire
    from isl_ros.nodes.recorder import RecorderNode
    g = RosGraph(fresh_domain_id())
    try:
        pub = g.node('talker').create_publisher(JointState, wire.JOINT_STATES, wire.STATE)
        rec = g.add(RecorderNode, parameters={'out': str(Path(tmp) / 'rec'), 'topics': [wire.JOINT_STATES],
                                              'learning_topics': False, 'discovery_period': 0.05})
        assert g.spin_until(lambda: '/joint_states' in rec.types and pub.get_subscription_count(), 10)
        msg = JointState(name=['a', 'b'], position=[0.1, 0.2], velocity=[0.0, 0.0], effort=[1.0, 2.0])
        t0 = time.perf_counter()
        for k in range(count // 100):
            for _ in range(100):
                pub.publish(msg)
            assert g.spin_until(lambda: rec.counts.get('/joint_states', 0) >= (k + 1) * 100, 10)
        dt = time.perf_counter() - t0
        rec.close()
        return {'count': count, 'rate': count / dt, 'written': rec.counts['/joint_states']}
    finally:
        g.close()


def _sample_rows(count, seed=0):
    """Sample rows in the schema today's learner node reads (v1 without a source column, else v2)."""
    from isl_ros import wire
    rng = np.random.default_rng(seed)
    Q = rng.uniform(-np.pi, np.pi, (count, 2))
    T = gravity(Q)
    try:
        from isl_ros.nodes.learner import SAMPLE_SCHEMA
    except ImportError:
        SAMPLE_SCHEMA = None
    if SAMPLE_SCHEMA == 'isl_ros/sample/v1':
        return SAMPLE_SCHEMA, [np.concatenate([[k + 1, 1.0], T[k], Q[k]]) for k in range(count)], Q, T
    return wire.SAMPLE.name, [wire.SAMPLE.pack(2, source=1, seq=k + 1, w=1.0, tau=T[k], q=Q[k])[0]
                              for k in range(count)], Q, T


def bench_replay(count, tmp):
    from conftest import RosGraph, fresh_domain_id
    from isl_ros import bag, wire
    from isl_ros.learners import make_learner
    from isl_ros.nodes.learner import LearnerNode
    from isl_ros.nodes.replay import ReplayNode
    schema, rows, Q, T = _sample_rows(count)
    ts = bag.typestore()
    F, D = ts.types['std_msgs/msg/Float64MultiArray'], ts.types['std_msgs/msg/MultiArrayDimension']
    L = ts.types['std_msgs/msg/MultiArrayLayout']
    path = Path(tmp) / 'samples'
    with bag.BagWriter(path) as w:
        w.add_topic('/' + wire.SAMPLES, 'std_msgs/msg/Float64MultiArray')
        for k, r in enumerate(rows):
            m = F(layout=L(dim=[D(label=schema, size=1, stride=len(r)), D(label='columns', size=len(r), stride=len(r))],
                           data_offset=0), data=np.asarray(r, dtype=float))
            w.write('/' + wire.SAMPLES, k * 1_000_000, ts.serialize_cdr(m, 'std_msgs/msg/Float64MultiArray'))
    t0 = time.perf_counter()
    model = make_learner('trig', 2)
    for q, tau in zip(Q, T):
        model.partial_fit(q[None, :], tau[None, :])
    floor = count / (time.perf_counter() - t0)
    g = RosGraph(fresh_domain_id())
    try:
        learner = g.add(LearnerNode, parameters={'learner': 'trig', 'n_joints': 2, 'checkpoint_period': 0.0})
        replay = g.add(ReplayNode, parameters={'bag': str(path), 'rate': 0.0})
        assert g.spin_until(lambda: replay.state == 'playing', 20)
        t0 = time.perf_counter()
        assert g.spin_until(lambda: learner.samples_applied == count, 600), (learner.samples_applied, replay.state)
        dt = time.perf_counter() - t0
        exact = np.array_equal(learner.model.coef_, model.coef_)
    finally:
        g.close()
    return {'count': count, 'rate': count / dt, 'floor': floor, 'exact': exact}


def main():
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument('--states', type=int, default=100000)
    ap.add_argument('--samples', type=int, default=5000)
    args = ap.parse_args()
    os.environ.setdefault('ROS_AUTOMATIC_DISCOVERY_RANGE', 'LOCALHOST')
    with tempfile.TemporaryDirectory() as tmp:
        fits = [bench_fit(n, args.states, tmp) for n in (2, 4)]
        rec = bench_recorder(20000, tmp)
        rep = bench_replay(args.samples, tmp)
    lines = ['# Data tools: fit, recorder, replay', '',
             f'Machine: {machine()}.  Command: `python bench/bench_data.py --states {args.states} '
             f'--samples {args.samples}`.', '',
             '## `fit` on a synthetic 1 kHz joint-state bag (MCAP)', '',
             '| joints | states | bag [MB] | read [states/s] | static pairs [states/s] | pairs | trig fit [s] '
             '| held-out RMS [Nm] |', '|---|---|---|---|---|---|---|---|']
    lines += [f"| {f['n']} | {f['states']:,} | {f['MB']:.1f} | {f['read']:,.0f} | {f['pairs_s']:,.0f} | {f['pairs']} "
              f"| {f['fit_s']:.2f} | {f['held']:.4f} |" for f in fits]
    lines += ['', '## Recorder and replay (one process, EventsExecutor)', '',
              '| what | messages | rate [msg/s] | note |', '|---|---|---|---|',
              f"| recorder: JointState written | {rec['count']:,} | {rec['rate']:,.0f} | publisher on the same "
              f"executor; {rec['written']:,} written |",
              f"| replay rate 0 -> trig learner node | {rep['count']:,} | {rep['rate']:,.0f} | model bit-identical "
              f"to partial_fit row by row: {rep['exact']} |",
              f"| partial_fit row by row, no ROS (floor) | {rep['count']:,} | {rep['floor']:,.0f} | |", '',
              'Replay at rate 0 is bounded by its own flow control, not by the learner: it sends at most `window` = '
              "800 messages beyond the `samples_received` of the learner's diagnostics, which come once a second, so "
              f"about 800 messages/s ({rep['floor'] / rep['rate']:.1f}x below the floor here).  With `--rate R` "
              '(the recorded timing sped up R times) this bound does not apply.', '']
    os.makedirs(os.path.dirname(RESULT), exist_ok=True)
    with open(RESULT, 'w') as f:
        f.write('\n'.join(lines))
    print('\n'.join(lines))


if __name__ == '__main__':
    main()
