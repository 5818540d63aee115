"""``ros2 run isl_ros learn``: one command to learn an inverse statics model live.

Starts the arm, learner and babbler nodes (separate processes by default; all
on one EventsExecutor with ``--in-process``; with ``--arm-process`` the arm in
its own process and the learning nodes composed here), shows progress (samples,
samples/s, current error estimate), stops at the sample budget, then evaluates
the saved model against the simulator's ground truth and writes into ``--out``:
``model.npz``, ``metrics.json``, ``samples.csv``, ``learning_curve.csv``,
``targets_train.csv``, ``targets_test.csv``, ``table.md`` and PNG plots.

The monitor in this process is the evaluation side: it may use ground truth
(to score the learner's answers for the learning curve), the nodes never do.
"""
import argparse
import os
import signal
import subprocess
import sys
import time

import numpy as np

from isl_ros import wire
from isl_ros.procutil import die_with_parent
from isl_ros.ros.arm_client import ArmClient
from isl_ros.ros.graph import published_by, subscribed_by
from isl_ros.ros.runtime import Runtime
from isl_ros.wire import BadMessage
from isl_ros.targets import DEFAULT_TASK, TABLE1, TAU_HOME, random_stable_task

# Valid torques collected to estimate the SST.  The SST is explored before
# bootstrapping and never grows afterwards (a τ+ outside it goes to its nearest
# vertex), so a hull from too few points starves targets whose torque lies
# outside it (measured on the 3R: 200 points -> 3.8 mm, 1000 points -> 0.4 mm).
SST_SAMPLES = {'2r': 200, '3r': 1000, '4r': 1000}


def parse_args(argv=None):
    ap = argparse.ArgumentParser(prog='ros2 run isl_ros learn', description=__doc__,
                                 formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument('--robot', default='2r', help='2r, 3r or 4r (default 2r)')
    ap.add_argument('--urdf', default='', help='any other URDF (goals and test targets: random open-loop-stable '
                    'configurations, task random_stable)')
    ap.add_argument('--task', default='', help=f'Table 1 row: {", ".join(TABLE1)} (default per robot)')
    ap.add_argument('--out', required=True, help='output directory')
    ap.add_argument('--max-samples', type=int, default=5000, help='sample budget (default 5000)')
    ap.add_argument('--learner', default='llm', choices=['llm', 'trig'], help='regressor (default llm)')
    ap.add_argument('--mode', default='goal_babbling', choices=['goal_babbling', 'direction_sampling'])
    ap.add_argument('--in-process', action='store_true', help='all nodes on one executor in this process')
    ap.add_argument('--arm-process', action='store_true',
                    help='the arm node in its own process (as a robot driver would be), the learning nodes '
                         'composed on one executor in this process')
    ap.add_argument('--seed', type=int, default=0)
    ap.add_argument('--eval-every', type=int, default=0,
                    help='samples between learning-curve points (default: budget/20)')
    ap.add_argument('--sst-samples', type=int, default=0,
                    help='valid torques for the SST estimate (default per robot: 2r 200, 3r/4r 1000)')
    ap.add_argument('--param', action='append', default=[], metavar='NODE.NAME:=VALUE',
                    help='extra node parameter, e.g. learner.radius:=0.2 (YAML value)')
    ap.add_argument('--quiet', action='store_true', help='no progress lines')
    ap.add_argument('--symmetries', action='store_true',
                    help='symmetry discovery (Alg. 3) first, then learning with the discovered primary relations')
    ap.add_argument('--relations', default='discovered', choices=['discovered', 'analytic'],
                    help="with --symmetries: 'discovered' (default) or 'analytic' = the robot's analytic relation "
                         'set published instead of discovery (an upper bound, labelled as such)')
    ap.add_argument('--discovery', default='profiles', choices=['profiles', 'feedback'],
                    help="with --symmetries: how level-set points are found: 'profiles' = Alg. 3 (open-loop "
                         "torque profiles, stable configurations only), 'feedback' = Newton steps on PD holds "
                         '(unstable partners too; symmetry_discovery method:=feedback)')
    return ap.parse_args(argv)


# Alg. 3 p_tau: via torques in the SST's box scaled by this.  With the full box most 3R
# profiles end at a joint limit and nothing is discovered (EXPERIMENTS.md section 2.1).
DISCOVERY_VIA_SCALE = {'3r': 0.3}


def _yaml_value(text):
    import yaml
    return yaml.safe_load(text)


def build_params(args, spec, targets):
    """Parameters of the three nodes for this run."""
    tau_home = TAU_HOME.get(spec.name, [0.0] * spec.n)
    box = np.minimum(spec.torque_limits, 50.0).tolist()
    params = {
        'arm': {'robot': args.robot, 'urdf': args.urdf, 'real_time_factor': 1.0},
        'learner': {'learner': args.learner, 'robot': spec.name, 'task': args.task_name, 'n_joints': spec.n,
                    'joint_names': list(spec.joint_names), 'tau_home': list(map(float, tau_home)),
                    'model_path': os.path.join(os.path.abspath(args.out), 'model.npz'),
                    'checkpoint_period': 5.0},
        'babbler': {'mode': args.mode, 'goals': targets.train_q.ravel().tolist(), 'n_joints': spec.n,
                    'tau_home': list(map(float, tau_home)), 'max_samples': args.max_samples,
                    'sst_samples': args.sst_samples, 'sst_torque_box': box, 'seed': args.seed,
                    'lower': spec.lower.tolist(), 'upper': spec.upper.tolist(),
                    'sample_subscribers': ['learn_monitor']},
    }
    if getattr(args, 'symmetries', False):
        params['symmetry_discovery'] = {'tau_home': list(map(float, tau_home)), 'sst_torque_box': list(box),
                                        'seed': args.seed, 'via_scale': DISCOVERY_VIA_SCALE.get(spec.name, 1.0)}
        if getattr(args, 'discovery', 'profiles') == 'feedback':
            params['symmetry_discovery'].update({'method': 'feedback', 'n_targets': 8, 'joint_lower': spec.lower.tolist(),
                                                 'joint_upper': spec.upper.tolist()})
    for item in args.param:
        key, _, value = item.partition(':=')
        node, _, name = key.partition('.')
        if node not in params or not name:
            raise SystemExit(f'--param {item!r}: expected NODE.NAME:=VALUE with NODE in {list(params)}')
        params[node][name] = _yaml_value(value)
    return params


class Monitor:
    """Evaluation-side observer: progress, the learning curve, the sample log."""

    def __init__(self, node, evaluator, targets, n, eval_every, budget, quiet):
        from diagnostic_msgs.msg import DiagnosticArray
        from std_msgs.msg import Float64MultiArray
        self.node, self.ev, self.targets, self.n = node, evaluator, targets, n
        self.eval_every, self.budget, self.quiet = eval_every, budget, quiet
        self.samples = []            # rows (seq, w, tau, q) of the babbler's samples, in arrival order
        self.last = (-1, -1)         # (source, seq) of the latest sample
        self.sst_points = None
        self.curve = []
        self.babbler = {}
        self.learner = {}
        self.next_eval = eval_every
        self.pending_eval = None
        self.t0 = time.monotonic()
        self.last_print = 0.0
        self.pub_req = node.create_publisher(Float64MultiArray, wire.PREDICT_REQUEST, wire.RELIABLE)
        node.create_subscription(Float64MultiArray, wire.SAMPLES, self._on_samples, wire.RELIABLE)
        node.create_subscription(Float64MultiArray, wire.PREDICT_REPLY, self._on_reply, wire.RELIABLE)
        node.create_subscription(Float64MultiArray, wire.SST, self._on_sst, wire.LATCHED)
        node.create_subscription(DiagnosticArray, wire.DIAGNOSTICS, self._on_diag, 50)
        node.create_subscription(Float64MultiArray, wire.PRIMARY_RELATIONS, self._on_relations, wire.LATCHED)
        self.relation_rows = None
        self.discovery = {}
        self.arm = ArmClient(node, 'sim', ids=wire.CLIENT_IDS, n=n)   # sends nothing: sees the arm come up
        node.create_timer(0.5, self._progress)

    def learner_ready(self):
        """The learner answers predictions: it subscribes the requests and publishes the replies."""
        return (subscribed_by(self.node, wire.PREDICT_REQUEST, 'learner')
                and published_by(self.node, wire.PREDICT_REPLY, 'learner')
                and self.pub_req.get_subscription_count() > 0)

    @property
    def done(self):
        return self.babbler.get('state') == 'done' and self.pending_eval is None

    def _on_samples(self, msg):
        try:
            rows, n = wire.SAMPLE.decode(msg, self.n)
        except BadMessage:
            return
        f = wire.SAMPLE.unpack(rows, n)
        self.samples.extend(np.column_stack([f['seq'], f['w'], f['tau'], f['q']]).tolist())
        self.last = (int(f['source'][-1]), int(f['seq'][-1]))
        if len(self.samples) >= self.next_eval and self.pending_eval is None:
            self._request_eval()

    def _on_sst(self, msg):
        try:
            self.sst_points = wire.SST_TABLE.decode(msg, self.n)[0]
        except BadMessage:
            return

    def _on_relations(self, msg):
        try:
            self.relation_rows = wire.RELATIONS.decode(msg, self.n)[0]
        except BadMessage:
            return

    def _on_diag(self, msg):
        for st in msg.status:
            kv = {k.key: k.value for k in st.values}
            if st.name == 'isl_ros/symmetry_discovery':
                self.discovery = kv
            elif st.name == 'isl_ros/babbler':
                self.babbler = kv
            elif st.name == 'isl_ros/learner':
                self.learner = kv

    def _request_eval(self):
        if not subscribed_by(self.node, wire.PREDICT_REQUEST, 'learner'):
            return                       # not discovered yet: _progress asks again
        Q = np.vstack([self.targets.train_q, self.targets.test_q])
        rid = wire.EVAL_IDS + len(self.curve)
        source, seq = self.last
        rows = wire.PREDICT_REQ.pack(self.n, id=rid, source=source, after_seq=seq, q=Q)
        self.pending_eval = (rid, len(self.samples))
        self._eval_msg = wire.PREDICT_REQ.encode(rows, self.n)
        self._eval_sent = time.monotonic()
        self.pub_req.publish(self._eval_msg)

    def _on_reply(self, msg):
        if self.pending_eval is None:
            return
        try:
            rows, n = wire.PREDICT_REP.decode(msg, self.n)
        except BadMessage:
            return
        f = wire.PREDICT_REP.unpack(rows, n)
        rid, count = self.pending_eval
        if int(f['id'][0]) != rid:
            return
        k = len(self.targets.train_q)
        Q = np.vstack([self.targets.train_q, self.targets.test_q])
        train, test, torque = self.ev.curve_point(Q, f['tau'], k)
        self.curve.append([count, train, test, torque,
                           time.monotonic() - self.t0])
        self.pending_eval = None
        self.next_eval = count + self.eval_every
        if self.babbler.get('state') == 'done' or (self.budget and count >= self.budget):
            self.next_eval = float('inf')

    def final_eval_needed(self):
        return not self.curve or self.curve[-1][0] < len(self.samples)

    def _progress(self):
        if self.pending_eval is not None and time.monotonic() - self._eval_sent > 3.0:
            self._eval_sent = time.monotonic()          # a request lost during discovery: send again
            self.pub_req.publish(self._eval_msg)
        elif self.pending_eval is None and len(self.samples) >= self.next_eval:
            self._request_eval()
        if self.quiet:
            return
        s = len(self.samples)
        el = time.monotonic() - self.t0
        err = f'train {self.curve[-1][1] * 1e3:.3f} mm, test {self.curve[-1][2] * 1e3:.3f} mm, ' \
              f'torque {self.curve[-1][3]:.4f} Nm' if self.curve else 'no estimate yet'
        state = self.babbler.get('state', 'starting')
        rate = self.babbler.get('samples_per_s', '-')
        pct = f'{100 * s / self.budget:5.1f}%' if self.budget else ''
        print(f'[learn {el:7.1f}s] {state:10s} samples {s:7d}/{self.budget} {pct} '
              f'({rate}/s)  error: {err}', flush=True)


def _write_params_file(params, path):
    import yaml
    doc = {f'/{node}': {'ros__parameters': p} for node, p in params.items()}
    with open(path, 'w') as f:
        yaml.safe_dump(doc, f)


def _start_processes(params, domain_id, out, nodes=('arm', 'learner', 'babbler')):
    pfile = os.path.join(out, 'params.yaml')
    _write_params_file(params, pfile)
    env = dict(os.environ, ROS_DOMAIN_ID=str(domain_id))
    env.setdefault('ROS_AUTOMATIC_DISCOVERY_RANGE', 'LOCALHOST')
    procs = {}
    for node in nodes:
        log = open(os.path.join(out, f'{node}.log'), 'w')
        procs[node] = subprocess.Popen(
            [sys.executable, '-m', f'isl_ros.nodes.{node}', '--ros-args', '-r', f'__node:={node}',
             '--params-file', pfile], env=env, stdout=log, stderr=subprocess.STDOUT, preexec_fn=die_with_parent)
    return procs


def _stop_processes(procs, timeout=10.0):
    for name in ('babbler', 'symmetry_discovery', 'learner', 'arm'):
        p = procs.get(name)
        if p and p.poll() is None:
            p.send_signal(signal.SIGINT)
            try:
                p.wait(timeout)
            except subprocess.TimeoutExpired:
                p.kill()


def _publish_analytic_relations(node, spec):
    """Publish the robot's ANALYTIC primary relation set latched (an upper bound, not discovered)."""
    from std_msgs.msg import Float64MultiArray
    from isl_ros import symmetry as sym
    table = {'2r': (sym.analytic_primary_relations_2r, 'analytic 2R set S_A (8, upper bound)'),
             '3r': (sym.analytic_primary_relations_3r_hanging,
                    'analytic 3R set for sim/urdf/3r.urdf (16, assumes link COMs on the link axes; upper bound)')}
    if spec.name not in table:
        raise SystemExit(f"--relations analytic: no analytic relation set for robot '{spec.name}' (2r, 3r)")
    fn, label = table[spec.name]
    rows = sym.relations_to_rows(fn(include_identity=False), spec.lower, spec.upper)
    node._analytic_pub = node.create_publisher(Float64MultiArray, wire.PRIMARY_RELATIONS, wire.LATCHED)
    node._analytic_pub.publish(wire.RELATIONS.encode(rows, spec.n))
    return {'source': label}


def run(args):
    from rclpy.parameter import Parameter

    from isl_ros.evaluation import Evaluator
    from isl_ros.sim.robots import load_spec
    from isl_ros.targets import task_targets

    os.makedirs(args.out, exist_ok=True)
    spec = load_spec(robot=None if args.urdf else args.robot, urdf=args.urdf or None)
    task_name = args.task or DEFAULT_TASK.get(spec.name) or 'random_stable'
    ev = Evaluator(spec)
    if task_name == 'random_stable':     # any URDF: random open-loop-stable goals and test targets
        try:
            task, targets = random_stable_task(spec, ev.gt, seed=args.seed)
        except ValueError as exc:
            raise SystemExit(f'--urdf: {exc}')
    else:
        if task_name not in TABLE1:
            raise SystemExit(f"--task: unknown task '{task_name}'; known: {', '.join(TABLE1)}, random_stable")
        task = TABLE1[task_name]
        if task.robot != spec.name:
            raise SystemExit(f"--task {task_name} is for robot '{task.robot}', not '{spec.name}'")
        targets = task_targets(task, ev.gt, spec.lower, spec.upper)
    model_path = os.path.join(os.path.abspath(args.out), 'model.npz')
    if os.path.exists(model_path):
        os.replace(model_path, model_path + '.previous')   # a fresh run, but keep the old model
    args.task_name = task_name
    if not args.sst_samples:
        args.sst_samples = SST_SAMPLES.get(spec.name, 1000)
    params = build_params(args, spec, targets)
    eval_every = args.eval_every or max(1, args.max_samples // 20)

    domain_id = 1 + (os.getpid() % 100)
    # Ctrl-C / SIGTERM only count (isl_ros.ros.runtime): while babbling, the first stops the run
    # and the model so far is evaluated and reported; a second one, or one earlier, aborts
    rt = Runtime(domain_id=domain_id, name='learn')
    ctx = rt.context
    spin = rt.spin_once
    monitor_node = rt.create_node('learn_monitor')
    monitor = Monitor(monitor_node, ev, targets, spec.n, eval_every, args.max_samples, args.quiet)
    nodes, procs = [], {}
    symmetries = bool(getattr(args, 'symmetries', False))
    use_analytic = symmetries and args.relations == 'analytic'
    first = ['arm', 'learner'] + (['symmetry_discovery'] if symmetries and not use_analytic else [])
    later = ['babbler']
    if args.in_process and args.arm_process:
        raise SystemExit('--in-process and --arm-process exclude each other')
    local = set(params) if args.in_process else (set(params) - {'arm'} if args.arm_process else set())
    classes = {}
    if local:
        from isl_ros.nodes.arm import ArmNode
        from isl_ros.nodes.babbler import BabblerNode
        from isl_ros.nodes.learner import LearnerNode
        from isl_ros.nodes.symmetry_discovery import SymmetryDiscoveryNode
        classes = {'arm': ArmNode, 'learner': LearnerNode, 'babbler': BabblerNode,
                   'symmetry_discovery': SymmetryDiscoveryNode}

    def start(names):
        for name in [n for n in names if n in local]:
            overrides = [Parameter(k, value=v) for k, v in params[name].items()]
            node = classes[name](context=ctx, parameter_overrides=overrides)
            rt.add(node)
            nodes.append(node)
        remote = [n for n in names if n not in local]
        if remote:
            procs.update(_start_processes(params, domain_id, args.out, remote))

    relation_info = None
    interrupted = False
    t_start = time.monotonic()
    try:
        start(first)
        if use_analytic:
            relation_info = _publish_analytic_relations(monitor_node, spec)
        if symmetries:
            t_sym = time.monotonic()
            while monitor.relation_rows is None:
                spin()
                dead = [k for k, p in procs.items() if p.poll() is not None]
                if dead:
                    raise SystemExit(f'node(s) {dead} exited early; see {args.out}/<node>.log')
            if relation_info is None:
                # the node reports at 1 Hz: wait (briefly) for its final counts
                t_done = time.monotonic()
                while monitor.discovery.get('state') not in ('done', 'error') and time.monotonic() - t_done < 3.0:
                    spin()
                relation_info = {'source': f'discovered (symmetry_discovery node, {args.discovery})',
                                 'discovery': dict(monitor.discovery)}
            relation_info.update({'count': int(len(monitor.relation_rows)), 'rows': monitor.relation_rows.tolist(),
                                  'wall_s': time.monotonic() - t_sym})
            if not args.quiet:
                print(f"[learn] relations ({relation_info['source']}): {relation_info['count']} published", flush=True)
        # the monitor must hear the learner before babbling starts, or the first
        # learning-curve points are lost to discovery (seconds across processes)
        t_wait = time.monotonic()
        while not (monitor.learner_ready() and monitor.arm.ready()):
            spin()
            if time.monotonic() - t_wait > 30:
                who = 'learner' if not monitor.learner_ready() else 'arm'
                raise SystemExit(f'the {who} node did not appear within 30 s; see {args.out}/{who}.log')
        start(later)
        learner_node = next((nd for nd in nodes if nd.get_name() == 'learner'), None)
        while not monitor.done and not rt.stops.count:
            rt.executor.spin_once(timeout_sec=0.05)
            dead = [k for k, p in procs.items() if p.poll() is not None]
            if dead and not rt.stops.count:
                raise SystemExit(f'node(s) {dead} exited early; see {args.out}/<node>.log')
            if monitor.babbler.get('state') == 'error':
                raise SystemExit(f"the babbler stopped: {monitor.babbler.get('reason', '')}")
        if rt.stops.count:
            interrupted = True
            print(f'[learn] interrupted after {len(monitor.samples)} samples: stopping and reporting the model '
                  'so far (Ctrl-C again to abort)', flush=True)
            babbler_node = next((nd for nd in nodes if nd.get_name() == 'babbler'), None)
            if babbler_node is not None:
                rt.detach(babbler_node)
            _stop_processes({k: procs.pop(k) for k in ('babbler',) if k in procs})
        if monitor.final_eval_needed() and not interrupted:
            monitor.next_eval = len(monitor.samples)
            while monitor.final_eval_needed() or monitor.pending_eval is not None:
                if monitor.pending_eval is None:
                    monitor._request_eval()
                spin()
        # the learner reports at 1 Hz: wait for a status that has seen every sample, so
        # metrics.json does not carry a stale snapshot
        t_status = time.monotonic()
        while int(monitor.learner.get('samples_applied', -1)) < len(monitor.samples) \
                and time.monotonic() - t_status < 3.0:
            spin(allowed=1)
        wall = time.monotonic() - t_start
        if learner_node is not None:
            learner_node.checkpoint()
        else:
            _stop_processes({k: procs.pop(k) for k in ('babbler', 'symmetry_discovery', 'learner') if k in procs})
    finally:
        _stop_processes(procs)
        rt.close()
    from isl_ros.report import write_report
    metrics = write_report(args.out, spec, task, targets, ev, model_path, np.asarray(monitor.samples),
                           monitor.curve, monitor.sst_points,
                           run_info={'wall_s': wall, 'in_process': bool(args.in_process),
                                     'arm_process': bool(args.arm_process),
                                     'learner': args.learner, 'mode': args.mode, 'seed': args.seed,
                                     'babbler': monitor.babbler, 'learner_status': monitor.learner,
                                     'symmetries': relation_info, 'interrupted': interrupted})
    ev.close()
    return metrics


def main(argv=None):
    args = parse_args(argv)
    try:
        metrics = run(args)
    except KeyboardInterrupt:
        print('[learn] aborted', file=sys.stderr, flush=True)
        return 130
    from isl_ros.report import format_table
    print(format_table(metrics))
    return 130 if metrics.get('run', {}).get('interrupted') else 0


if __name__ == '__main__':
    raise SystemExit(main())
