"""Where the time of one babbling sample goes: the plain loop, the graph in one process, the graph
across processes (CPU time per sample of the babbling phase, by step, callback or process).

* plain: ``isl_ros.reference_loop`` with its steps timed (settle, the learner's update and
  prediction, the babbling scheme), learning with the learner node's learner
  (``bench_learning.node_hyper``: change detection on);
* in-process: arm, learner and babbler nodes on one EventsExecutor (as ``learn --in-process``,
  without learn's monitor), each node callback timed; "executor" is the rest of the process's
  CPU time (rclpy taking messages, timers);
* processes: ``learn`` (the nodes as processes); the CPU time of each process from /proc,
  sampled at the babbling phase's start and end (the babbler's diagnostics say when).

CPU time, not wall time: on this shared machine wall time also counts the other users' load.
The goals of issue 16 are wall-time ratios (bench_learning.py); this says what the ratio is
made of.  Writes bench/results/flow_profile.{json,md}.

    python bench/bench_flow_profile.py [--samples 1500] [--tasks 2r_6x3 3r_17x11 4r_16x16x2.5]
"""
import argparse
import collections
import json
import os
import re
import subprocess
import sys
import time

HERE = os.path.dirname(os.path.abspath(__file__))
sys.path.insert(0, os.path.join(HERE, '..'))
import isl_ros  # noqa: E402,F401  one BLAS thread here as in the nodes (isl_ros/__init__.py), before numpy


class Timer:
    """CPU seconds per named step while ``on``."""

    def __init__(self):
        self.acc, self.calls, self.on = collections.Counter(), collections.Counter(), False
        self.saved = []

    def wrap(self, owner, name, key):
        """Time ``owner.name`` (a class: before its instances bind it as a callback)."""
        f = getattr(owner, name)
        self.saved.append((owner, name, owner.__dict__.get(name)))

        def timed(*a, **k):
            t = time.process_time()
            try:
                return f(*a, **k)
            finally:
                if self.on:
                    self.acc[key] += time.process_time() - t
                    self.calls[key] += 1
        setattr(owner, name, timed)

    def restore(self):
        for owner, name, f in reversed(self.saved):
            if f is None:
                delattr(owner, name)
            else:
                setattr(owner, name, f)
        self.saved = []


def _task(task):
    from isl_ros.sim.robots import load_spec
    from isl_ros.targets import TABLE1, task_targets
    spec = load_spec(TABLE1[task].robot)
    return spec, task_targets(TABLE1[task], spec)


def plain(task, learner, samples):
    """CPU ms per babbling sample of the plain loop, by step."""
    from isl_ros import goal_babbling, reference_loop
    from isl_ros.sim.arm_sim import ArmSim
    spec, ts = _task(task)
    t = Timer()
    make = reference_loop.make_learner

    def timed_learner(*a, **k):
        m = make(*a, **k)
        t.wrap(m, 'partial_fit', 'learner update')
        t.wrap(m, 'predict', 'learner predict')
        return m
    reference_loop.make_learner = timed_learner
    for k in ('next_target', 'command', 'observe'):
        t.wrap(goal_babbling.GoalBabbling, k, 'babbling scheme')
    sim = ArmSim(spec)
    t.wrap(sim, 'settle', 'settle (physics)')
    mark = {}

    def at(model, k):
        if k == 201:                            # the first babbling sample (200 from the SST phase)
            t.on, mark['cpu'] = True, time.process_time()
    try:
        from bench_learning import node_hyper
        hyper = node_hyper(spec.name, learner)       # the learner node's learner (change detection on)
        reference_loop.run(spec, sim, ts.train_q, learner=learner, max_samples=samples, sst_samples=200, seed=0,
                           hyper=hyper, callback=at, every=1)
    finally:
        reference_loop.make_learner = make
        t.restore()
    n = samples - 201
    total = time.process_time() - mark['cpu']
    parts = {k: 1e3 * v / n for k, v in t.acc.items()}
    parts['rest'] = 1e3 * total / n - sum(parts.values())
    return 1e3 * total / n, parts


def in_process(task, learner, samples):
    """CPU ms per babbling sample of the graph on one executor, by node callback."""
    import numpy as np
    import rclpy
    from rclpy.experimental import EventsExecutor
    from rclpy.parameter import Parameter
    from isl_ros import defaults
    from isl_ros.nodes import arm, babbler, learner as learner_node
    from isl_ros.ros import arm_client
    from isl_ros.targets import TAU_HOME
    spec, ts = _task(task)
    t = Timer()
    for cls, names in ((arm.ArmNode, ('_on_settle', '_on_physics')),
                       (learner_node.LearnerNode, ('_on_samples', '_on_joint_states', '_on_timer')),
                       (arm_client.SimBackend, ('_on_settled',)), (babbler.BabblerNode, ('_tick', '_on_samples'))):
        for name in names:
            if hasattr(cls, name):
                t.wrap(cls, name, f'{cls.__name__}.{name}')
    ctx = rclpy.Context()
    rclpy.init(context=ctx, domain_id=int(os.environ.get('ROS_DOMAIN_ID', '0')))
    ex = EventsExecutor(context=ctx)
    tau_home = [float(v) for v in TAU_HOME.get(spec.name, [0.0] * spec.n)]
    lp = {'learner': learner, 'n_joints': spec.n, 'checkpoint_period': 0.0, 'tau_home': tau_home}
    lp.update(defaults.learner_params(spec.name, learner))
    bp = {'goals': ts.train_q.ravel().tolist(), 'n_joints': spec.n, 'max_samples': samples, 'sst_samples': 200,
          'sst_torque_box': np.minimum(spec.torque_limits, 50.0).tolist(), 'seed': 0, 'tau_home': tau_home,
          'lower': spec.lower.tolist(), 'upper': spec.upper.tolist(), 'peer_samples': False}   # as learn sets it
    nodes = []
    for cls, params in ((arm.ArmNode, {'robot': spec.name, 'real_time_factor': 1.0}),
                        (learner_node.LearnerNode, lp), (babbler.BabblerNode, bp)):
        nodes.append(cls(context=ctx, parameter_overrides=[Parameter(k, value=v) for k, v in params.items()]))
        ex.add_node(nodes[-1])
    b = nodes[-1]

    def spin_until(pred, timeout):
        end = time.monotonic() + timeout
        while not pred() and time.monotonic() < end:
            ex.spin_once(timeout_sec=0.01)
    try:
        spin_until(lambda: b.state == 'babble', 120)
        t.on, cpu0, s0 = True, time.process_time(), b.counts['samples']
        spin_until(lambda: b.state == 'done', 600)
        n = b.counts['samples'] - s0
        total = time.process_time() - cpu0
    finally:
        for node in nodes:
            ex.remove_node(node)
            node.destroy_node()
        ex.shutdown()
        rclpy.try_shutdown(context=ctx)
        t.restore()
    parts = {k: 1e3 * v / n for k, v in t.acc.items()}
    parts['executor (the rest)'] = 1e3 * total / n - sum(parts.values())
    return 1e3 * total / n, parts


def _cpu_by_role(root):
    """CPU seconds of the node processes under ``root`` (and root itself: learn and its monitor)."""
    out = collections.Counter()
    todo = [root]
    children = collections.defaultdict(list)
    for d in os.listdir('/proc'):
        if d.isdigit():
            try:
                st = open(f'/proc/{d}/stat').read().rsplit(')', 1)[1].split()
                children[int(st[1])].append(int(d))
            except OSError:
                pass
    while todo:
        pid = todo.pop()
        todo += children.get(pid, [])
        try:
            st = open(f'/proc/{pid}/stat').read().rsplit(')', 1)[1].split()
            cmd = open(f'/proc/{pid}/cmdline').read().replace('\0', ' ')
        except OSError:
            continue
        m = re.search(r'bin/(arm|learner|babbler) |isl_ros\.nodes\.(arm|learner|babbler)', cmd)
        role = (m.group(1) or m.group(2)) if m else ('learn (monitor)' if pid == root else None)
        if role:
            out[role] += (int(st[11]) + int(st[12])) / os.sysconf('SC_CLK_TCK')
    return out


def processes(task, learner, samples, out):
    """CPU ms per babbling sample of each process of ``learn`` (the babbling phase, from /proc)."""
    from isl_ros import defaults
    cmd = [sys.executable, '-m', 'isl_ros.tools.learn', '--task', task, '--robot', task.split('_')[0],
           '--learner', learner, '--max-samples', str(samples), '--seed', '0', '--out', out, '--quiet',
           '--sst-samples', '200', '--eval-every', str(samples)]
    if learner == 'llm':
        h = defaults.llm_hyper(task.split('_')[0])
        cmd += [a for k in ('radius', 'sigma', 'local_fit') for a in ('--param', f'learner.{k}:={h[k]}')]
    p = subprocess.Popen(cmd, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    log = os.path.join(out, 'babbler.log')
    # CPU snapshots (wall clock, per-role CPU) all along; the babbling phase's start and end are
    # then read off the stamps of the babbler's log lines "babbling (...)" and "done: N samples",
    # so a log that reaches its file late does not matter
    snaps = []
    while p.poll() is None:
        snaps.append((time.time(), _cpu_by_role(p.pid)))
        time.sleep(0.05)
    text = open(log).read() if os.path.exists(log) else ''
    stamp = {}
    for key, pattern in (('start', r'\[(\d+\.\d+)\] \[babbler\]: babbling \('), ('end', r'\[(\d+\.\d+)\] \[babbler\]: done:')):
        m = re.search(pattern, text)
        if m:
            stamp[key] = float(m.group(1))
    if p.returncode or len(stamp) < 2 or not snaps:
        raise RuntimeError(f'learn failed or was not observed (exit {p.returncode}); see {out}')
    before = [sn for sn in snaps if sn[0] <= stamp['start']]
    after = [sn for sn in snaps if sn[0] >= stamp['end']]
    if not before or not after:
        raise RuntimeError(f'no CPU snapshot before the babbling phase or after it; see {out}')
    marks = {'start': (stamp['start'], before[-1][1]), 'end': (stamp['end'], after[0][1])}
    with open(os.path.join(out, 'metrics.json')) as f:
        m = json.load(f)
    n = samples - 200
    (w0, c0), (w1, c1) = marks['start'], marks['end']
    parts = {k: 1e3 * (c1[k] - c0.get(k, 0.0)) / n for k in c1}
    return 1e3 * (w1 - w0) / n, parts, float(m['run']['babbler']['samples_per_s'])


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument('--samples', type=int, default=1500)
    ap.add_argument('--tasks', nargs='*', default=['2r_6x3', '3r_17x11', '4r_16x16x2.5'])
    ap.add_argument('--learners', nargs='*', default=['trig', 'llm'])
    ap.add_argument('--out', default=os.path.join(HERE, 'results'))
    args = ap.parse_args(argv)
    rows, lines, ratios = [], [], []
    for task in args.tasks:
        for learner in args.learners:
            p_total, p_parts = plain(task, learner, args.samples)
            i_total, i_parts = in_process(task, learner, args.samples)
            wall, x_parts, rate = processes(task, learner, args.samples,
                                            os.path.abspath(os.path.join('runs', 'bench', f'profile-{task}-{learner}')))
            row = {'task': task, 'learner': learner, 'plain_cpu_ms': p_total, 'plain': p_parts,
                   'in_process_cpu_ms': i_total, 'in_process': i_parts, 'processes_wall_ms': wall,
                   'processes_cpu_ms': x_parts, 'processes_samples_per_s': rate}
            update = p_parts.get('learner update', 0.0)
            row.update(in_process_over_plain=i_total / p_total, floor=(p_total + update) / p_total,
                       ros_cpu_ms=i_total - p_total - update)
            rows.append(row)
            print(json.dumps(row), flush=True)
            ratios.append(f"| {task} | {learner} | {p_total:.2f} | {i_total:.2f} | {row['in_process_over_plain']:.2f} | "
                          f"{row['floor']:.2f} | {row['ros_cpu_ms']:.2f} |")
            fmt = lambda d: ', '.join(f'{k} {v:.2f}' for k, v in sorted(d.items(), key=lambda kv: -kv[1]))  # noqa: E731
            lines.append(f'| {task} | {learner} | {p_total:.2f}: {fmt(p_parts)} | {i_total:.2f}: {fmt(i_parts)} | '
                         f'{wall:.2f} wall; {fmt(x_parts)} |')
    head = ['| task | learner | plain loop: CPU ms per sample | in one process: CPU ms per sample | '
            'across processes: ms per sample (wall) and CPU ms per sample of each process |', '|---|---|---|---|---|']
    head2 = ['', 'In one process, against the plain loop (CPU time; the floor: the learner node learns every sample '
             'too, so (plain + the learner\'s update) ÷ plain is the ratio before any ROS cost; ROS = in one process '
             '- plain - that update):', '',
             '| task | learner | plain [CPU ms] | in one process [CPU ms] | ratio | floor | ROS [CPU ms] |',
             '|---|---|---|---|---|---|---|']
    from bench_learning import machine
    from isl_ros.results import write_result
    write_result(os.path.join(args.out, 'flow_profile'), {'samples': args.samples}, rows,
                 command='python bench/bench_flow_profile.py ' + ' '.join(argv if argv is not None else sys.argv[1:]),
                 title='Where the time of one babbling sample goes', table='\n'.join(head + lines + head2 + ratios),
                 notes=f'Machine: {machine()}.  CPU time of the babbling phase per sample (the same Goal Babbling '
                 'run as bench_learning.py), one run each.')
    print('\n'.join(head + lines + head2 + ratios))


if __name__ == '__main__':
    sys.path.insert(0, HERE)
    main()
