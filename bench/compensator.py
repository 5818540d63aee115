"""The compensator on the simulated 2R, 3R and 4R in real time: hold error and compensate drift.

For each robot the arm node runs at ``real_time_factor`` 1.0 with its joint states and physics at
``--rate`` Hz, and the compensator node (``isl_ros.nodes.compensator``) closes the loop over the
standard topics, all in one executor.  Three Ĝ:

* ``learned``: the model ``learn --learner trig --max-samples 300`` writes (run by this script);
* ``kp_only``: Ĝ = 0 (a PD hold without gravity feed-forward);
* ``exact``: the true G (ground truth, benchmarks only), as a trig model fitted to noise-free G.

**Hold** (``mode:=hold``, low gains): for each of ``--refs`` references per robot (half stable
and half unstable under a constant torque, the 2R pointing straight up among them), the arm
starts at its home configuration, the compensator is enabled (``~/enable``) and the reference
is sent on ``~/reference``; the steady-state error is max_j |q_j - q_ref,j| over the still
segment (every |q̇_j| < 1e-4 rad/s for 0.5 s, judged on the stamps, ``static_pairs``) or, if
the arm is not still after ``--settle-max`` s, at that time (counted as ``timeout``).
**Drift** (``mode:=compensate``): from a few start configurations, at rest, max_j |q_j(t) - q_j(0)|
after ``--drift-time`` s.

    python bench/compensator.py                       # all three robots, about 25 minutes
    python bench/compensator.py --robots 2r --refs 4 --drift-time 3 --out /tmp/comp   # a quick look

Writes ``compensator.json`` (every reference and trace), ``compensator.md`` and ``compensator.png``
to ``--out`` (default ``bench/results``).
"""
import argparse
import json
import math
import os
import subprocess
import sys
import time

import numpy as np

HERE = os.path.dirname(os.path.abspath(__file__))
ROOT = os.path.dirname(HERE)
sys.path.insert(0, HERE)
from bench_learning import machine  # noqa: E402

VARIANTS = ('learned', 'kp_only', 'exact')
NS = '/bench_compensator'
"""Every topic of the bench's graph lives under this namespace: a stray graph on the same domain id (``learn``
picks its own, issue 12 section 3) must neither feed this arm nor command it."""
ARM_TOPICS = ('/joint_states', '/effort_controller/commands', '/clock', '/diagnostics', '/arm/settle_request',
              '/arm/hold_request', '/arm/step_request', '/arm/settled', '/arm/reset')
ROLL_MAX_4R = 1.2      # rad: near shoulder roll = pi/2 the 4R's pitch and yaw axes align (see docstring of refs)


def parse_args(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.split('\n')[0])
    ap.add_argument('--robots', nargs='+', default=['2r', '3r', '4r'])
    ap.add_argument('--refs', type=int, default=20, help='references per robot (default 20)')
    ap.add_argument('--kp', type=float, default=5.0, help='Kp [Nm/rad] (default 5)')
    ap.add_argument('--kd', type=float, default=0.1, help='Kd [Nm s/rad] (default 0.1)')
    ap.add_argument('--rate', type=float, default=200.0, help='physics and joint-state rate [Hz] (default 200)')
    ap.add_argument('--settle-max', type=float, default=15.0, help='give up after this long [s] (default 15)')
    ap.add_argument('--drift-time', type=float, default=10.0, help='compensate-mode drift window [s] (default 10)')
    ap.add_argument('--learn-samples', type=int, default=300)
    ap.add_argument('--seed', type=int, default=0)
    ap.add_argument('--out', default=os.path.join(HERE, 'results'))
    ap.add_argument('--work', default=os.path.join(ROOT, 'runs', 'bench_compensator'),
                    help='where the learned models are written')
    ap.add_argument('--replot', action='store_true', help='only rewrite the table and plot from --out/compensator.json')
    return ap.parse_args(argv)


# ------------------------------------------------------------------------------------ models
def learn_model(robot, args):
    """``learn --learner trig`` in its own process, on this shell's ROS_DOMAIN_ID.

    learn picks its own domain from its pid (issue 12 section 3); the wrapper pins the pid it sees so
    that the run stays on the domain this benchmark was given and hears nobody else.
    """
    out = os.path.join(args.work, f'learn_{robot}')
    argv = ['--robot', robot, '--learner', 'trig', '--max-samples', str(args.learn_samples), '--in-process',
            '--quiet', '--seed', str(args.seed), '--out', out]
    pin = (int(os.environ.get('ROS_DOMAIN_ID', '71')) - 1) % 100
    code = (f'import os, sys; os.getpid = lambda: {pin}; from isl_ros.tools.learn import main; '
            f'sys.exit(main({argv!r}))')
    t0 = time.monotonic()
    r = subprocess.run([sys.executable, '-c', code], cwd=ROOT, capture_output=True, text=True)
    if r.returncode != 0:
        raise SystemExit(f'learn failed for {robot}:\n{r.stdout[-2000:]}\n{r.stderr[-2000:]}')
    with open(os.path.join(out, 'metrics.json')) as fh:
        metrics = json.load(fh)
    info = {'command': 'learn ' + ' '.join(argv), 'wall_s': time.monotonic() - t0,
            'samples': metrics.get('samples'), 'task_rmse_m': metrics.get('task_rmse_m'),
            'torque_rmse_nm': metrics.get('torque_rmse_nm')}
    return os.path.join(out, 'model.npz'), info


def exact_model(spec, gt, path, seed):
    """The true G as a trig model (exact for rigid arms): fitted to noise-free G at random q."""
    from isl_ros.learners import make_learner
    Q = np.random.default_rng(seed).uniform(spec.lower, spec.upper, (max(400, 6 * 3 ** spec.n), spec.n))
    m = make_learner('trig', spec.n)
    m.partial_fit(Q, gt.gravity_torque(Q))
    m.save(path, meta={'joint_names': list(spec.joint_names), 'robot': spec.name, 'source': 'ground truth fit'})
    return path


def zero_model(spec, path):
    from isl_ros.learners import make_learner
    make_learner('trig', spec.n).save(path, meta={'joint_names': list(spec.joint_names), 'robot': spec.name})
    return path


def nearest_sample(learn_dir, Q):
    """Joint-space distance [rad] from each row of Q to the nearest sample ``learn`` took (its samples.csv)."""
    S = np.genfromtxt(os.path.join(learn_dir, 'samples.csv'), delimiter=',', names=True)
    X = np.column_stack([S[f'q{j + 1}'] for j in range(Q.shape[1])])
    return [float(np.linalg.norm(X - q, axis=1).min()) for q in Q]


def model_error(path, gt, Q):
    """max |Ĝ(q) - G(q)| [Nm] over the configurations Q (ground truth: benchmark only)."""
    from isl_ros.learners import load_learner
    return float(np.abs(load_learner(path).predict(Q) - gt.gravity_torque(Q)).max())


# ------------------------------------------------------------------------------------ references
def references(spec, gt, k, seed):
    """k references in the joint box (0.15 rad from the limits): half stable, half not; the 2R's up first.

    4R: shoulder roll <= ROLL_MAX_4R.  Near roll = pi/2 the shoulder pitch and yaw axes align and
    their difference mode has almost no inertia (the 0.3 kg actuator link); a joint-space PD
    sampled at 100-200 Hz goes unstable there even with the exact G (measured with the plain
    ArmSim loop: 8 of 20 references with roll up to 1.94 rad failed at 200 Hz, none up to 1.2).
    """
    rng = np.random.default_rng(seed)
    lo, hi = spec.lower + 0.15, spec.upper - 0.15
    if spec.name == '4r':
        hi[1] = min(hi[1], ROLL_MAX_4R)
    out = [(np.array([math.pi / 2, 0.0]), False)] if spec.name == '2r' else []
    want = {True: k // 2, False: k - k // 2}
    for _, s in out:
        want[s] -= 1
    while want[True] > 0 or want[False] > 0:
        q = rng.uniform(lo, hi)
        s = gt.is_stable(q)
        if want[s] > 0:
            out.append((q, s))
            want[s] -= 1
    return out


def drift_starts(spec, gt, refs):
    """home (stable), the first stable reference, the first unstable one (the 2R: pointing up)."""
    first = {s: next(q for q, st in refs if st == s) for s in (True, False)}
    return [('home', spec.home.copy()), ('stable', first[True]), ('unstable', first[False])]


def singularity_check(args, k=20, seconds=10.0):
    """Why the 4R's roll is capped: the plain ArmSim loop (no ROS), exact G + the same PD at ``--rate``,
    from home to k references with roll up to the joint box's and to ROLL_MAX_4R -> failures (> 1 mrad)."""
    from isl_ros.sim.arm_sim import ArmSim
    from isl_ros.sim.ground_truth import GroundTruth
    from isl_ros.sim.robots import load_spec
    spec = load_spec('4r')
    sim, gt = ArmSim(spec, physics_rate=args.rate), GroundTruth(spec)
    out = {}
    for label, roll_max in (('roll_full', spec.upper[1] - 0.15), ('roll_capped', ROLL_MAX_4R)):
        rng = np.random.default_rng(1)
        lo, hi = spec.lower + 0.15, spec.upper - 0.15
        hi[1] = roll_max
        failed = 0
        for _ in range(k):
            r = rng.uniform(lo, hi)
            sim.reset(spec.home)
            q, qd = sim.state()
            for _ in range(int(seconds * args.rate)):
                tau = gt.gravity_torque(q) + args.kp * (r - q) - args.kd * qd
                sim.set_torque(np.clip(tau, -spec.torque_limits, spec.torque_limits))
                sim.step(1)
                q, qd = sim.state()
            failed += bool(np.abs(q - r).max() > 1e-3)
        out[label] = {'roll_max': float(roll_max), 'references': k, 'failed': failed}
    sim.close()
    gt.close()
    return out


# ------------------------------------------------------------------------------------ the graph
class Graph:
    """Arm + compensator + a client on one executor, on this shell's ROS_DOMAIN_ID."""

    def __init__(self, spec, args):
        import rclpy
        from rclpy.experimental import EventsExecutor
        from sensor_msgs.msg import JointState
        from diagnostic_msgs.msg import DiagnosticArray
        from isl_ros.nodes.arm import ArmNode
        self.ctx = rclpy.Context()
        rclpy.init(context=self.ctx, domain_id=int(os.environ.get('ROS_DOMAIN_ID', '0')))
        self.ex = EventsExecutor(context=self.ctx)
        self.spec, self.args = spec, args
        self.arm = self._add(ArmNode, {'robot': spec.name, 'physics_rate': args.rate, 'publish_rate': args.rate,
                                       'real_time_factor': 1.0},
                             cli_args=['--ros-args'] + [a for t in ARM_TOPICS for a in ('-r', f'{t}:={NS}{t}')])
        self.client = rclpy.create_node('bench_client', context=self.ctx)
        self.ex.add_node(self.client)
        self.states, self.rtf, self.foreign_states = [], [], 0
        self.client.create_subscription(JointState, f'{NS}/joint_states', self._on_state, 100)
        self.client.create_subscription(DiagnosticArray, f'{NS}/diagnostics', self._on_diag, 10)
        from std_msgs.msg import Float64MultiArray
        self.pub_reset = self.client.create_publisher(Float64MultiArray, f'{NS}/arm/reset', 10)
        self.pub_ref = self.client.create_publisher(JointState, f'{NS}/compensator/reference', 10)
        self.comp = None

    def _add(self, cls, params, **kwargs):
        from rclpy.parameter import Parameter
        node = cls(context=self.ctx, parameter_overrides=[Parameter(k, value=v) for k, v in params.items()], **kwargs)
        self.ex.add_node(node)
        return node

    def _on_state(self, msg):
        if list(msg.name) != list(self.spec.joint_names):
            self.foreign_states += 1           # not this arm's: never measured
            return
        t = msg.header.stamp.sec + 1e-9 * msg.header.stamp.nanosec
        self.states.append((t, np.array(msg.position), np.array(msg.velocity)))
        del self.states[:-5000]

    def _on_diag(self, msg):
        for st in msg.status:
            for kv in st.values:
                if kv.key == 'real_time_factor_achieved':
                    self.rtf.append(float(kv.value))

    def spin(self, seconds):
        end = time.monotonic() + seconds
        while time.monotonic() < end:
            self.ex.spin_once(timeout_sec=0.005)

    def compensator(self, model, mode):
        """A fresh compensator node (mode and model are read-only parameters)."""
        from isl_ros.nodes.compensator import CompensatorNode
        from std_srvs.srv import SetBool
        self.drop_compensator()
        self.comp = self._add(CompensatorNode, {
            'model': model, 'mode': mode, 'kp': self.args.kp, 'kd': self.args.kd,
            'joints': list(self.spec.joint_names), 'torque_limits': list(self.spec.torque_limits),
            'state_timeout': 1.0}, namespace=NS)
        self.enable_cli = self.client.create_client(SetBool, f'{NS}/compensator/enable')
        while not self.enable_cli.service_is_ready():
            self.spin(0.05)

    def drop_compensator(self):
        """Disabled first: the executor may still deliver events queued for it after removal."""
        if self.comp is not None:
            self.enable(False)
            self.spin(0.2)
            self.ex.remove_node(self.comp)
            self.comp.destroy_node()
            self.comp = None

    def enable(self, flag):
        from std_srvs.srv import SetBool
        fut = self.enable_cli.call_async(SetBool.Request(data=flag))
        while not fut.done():
            self.ex.spin_once(timeout_sec=0.01)

    def start_at(self, q):
        """Disable, put the arm at q at rest (the simulator's reset), enable: hold latches q."""
        from std_msgs.msg import Float64MultiArray
        self.enable(False)
        self.pub_reset.publish(Float64MultiArray(data=[float(v) for v in q]))
        self.spin(0.1)
        self.states.clear()
        self.enable(True)

    def close(self):
        import rclpy
        self.drop_compensator()
        for n in (self.arm, self.client):
            self.ex.remove_node(n)
            n.destroy_node()
        self.ex.shutdown()
        rclpy.try_shutdown(context=self.ctx)


# ------------------------------------------------------------------------------------ runs
def retried(run):
    """Run again (at most twice) when joint states went stale during the run.

    On this shared 2-core machine the arm can miss real time for over a second; the
    compensator then (as documented) stops and, when states return, holds where the arm
    is, which would be measured as a hold error.  Such runs are recorded and repeated.
    """
    def wrapped(graph, *a):
        stale = []
        for _ in range(3):
            s0, r0 = graph.comp.counts['stale_periods'], len(graph.rtf)
            out = run(graph, *a)
            stale.append(graph.comp.counts['stale_periods'] - s0)
            out['rtf_min'] = min(graph.rtf[r0:], default=None)
            if not stale[-1]:
                break
        out['stale_runs'] = sum(1 for k in stale if k)
        return out
    return wrapped


@retried
def hold_one(graph, q_ref, args):
    """Reference from home: -> dict(status, err_rad, settle_s, q)."""
    from sensor_msgs.msg import JointState
    from isl_ros.static_pairs import StillnessDetector
    graph.start_at(graph.spec.home)
    graph.spin(0.05)
    graph.pub_ref.publish(JointState(name=list(graph.spec.joint_names), position=[float(v) for v in q_ref]))
    det, seen, t0, pair = StillnessDetector(vel_tol=1e-4, dwell=0.5), 0, None, None
    while pair is None:
        graph.spin(0.05)
        new, seen = graph.states[seen:], len(graph.states)
        for t, q, qd in new:
            t0 = t if t0 is None else t0
            if t - t0 >= 1.0:                          # the reference has certainly arrived
                pair = pair or det.update(t, q, qd)
        if t0 is not None and graph.states and graph.states[-1][0] - t0 > args.settle_max:
            break
    if pair is not None:
        return {'status': 'settled', 'err_rad': float(np.abs(pair.q - q_ref).max()),
                'settle_s': float(pair.t_end - t0), 'q': pair.q.tolist()}
    q = graph.states[-1][1]
    return {'status': 'timeout', 'err_rad': float(np.abs(q - q_ref).max()), 'settle_s': None, 'q': q.tolist()}


@retried
def drift_one(graph, q0, args):
    """compensate mode from q0 at rest -> dict(drift_rad after drift_time, trace [(t, err)])."""
    graph.start_at(q0)
    t0, trace = None, []
    while not trace or trace[-1][0] < args.drift_time:
        graph.spin(0.05)
        for t, q, _ in graph.states:
            t0 = t if t0 is None else t0
            if not trace or t - t0 > trace[-1][0] + 0.02:
                trace.append((t - t0, float(np.abs(q - q0).max())))
        graph.states.clear()
    return {'drift_rad': trace[-1][1], 'max_rad': max(e for _, e in trace), 'trace': trace}


def run_robot(robot, args):
    from isl_ros.sim.ground_truth import GroundTruth
    from isl_ros.sim.robots import load_spec
    spec = load_spec(robot)
    gt = GroundTruth(spec)
    work = os.path.join(args.work, robot)
    os.makedirs(work, exist_ok=True)
    learned, learn_info = learn_model(robot, args)
    models = {'learned': learned, 'kp_only': zero_model(spec, os.path.join(work, 'zero.npz')),
              'exact': exact_model(spec, gt, os.path.join(work, 'exact.npz'), args.seed)}
    refs = references(spec, gt, args.refs, args.seed)
    Q = np.array([q for q, _ in refs])
    res = {'spec': {'joints': list(spec.joint_names), 'torque_limits': spec.torque_limits.tolist(),
                    'home': spec.home.tolist()},
           'learn': learn_info, 'model_error_nm': {v: model_error(p, gt, Q) for v, p in models.items()},
           'references': [{'q': q.tolist(), 'stable': bool(s), 'nearest_sample_rad': d}
                          for (q, s), d in zip(refs, nearest_sample(os.path.dirname(learned), Q))],
           'hold': {}, 'drift': {}}
    graph = Graph(spec, args)
    try:
        for v in VARIANTS:
            graph.compensator(models[v], 'hold')
            rows = []
            for i, (q, s) in enumerate(refs):
                rows.append(hold_one(graph, q, args))
                print(f"[bench] {robot} {v:8s} ref {i + 1:2d}/{len(refs)} {'stable  ' if s else 'unstable'} "
                      f"{rows[-1]['status']:8s} error {rows[-1]['err_rad'] * 1e3:9.4f} mrad", flush=True)
            res['hold'][v] = rows
        for v in ('learned', 'exact'):
            graph.compensator(models[v], 'compensate')
            res['drift'][v] = []
            for name, q0 in drift_starts(spec, gt, refs):
                d = drift_one(graph, q0, args)
                d.update(start=name, q0=np.asarray(q0).tolist(), stable=bool(gt.is_stable(q0)))
                res['drift'][v].append(d)
                print(f"[bench] {robot} drift {v:8s} from {name:8s}: {d['drift_rad'] * 1e3:9.4f} mrad "
                      f"after {args.drift_time:g} s", flush=True)
        res['rtf_achieved'] = {'min': min(graph.rtf) if graph.rtf else None,
                               'median': float(np.median(graph.rtf)) if graph.rtf else None}
        res['commands_sent_last'] = graph.comp.counts['commands_sent'] if graph.comp else None
        res['foreign_states'] = graph.foreign_states
    finally:
        graph.close()
        gt.close()
    return res


# ------------------------------------------------------------------------------------ report
def summary_rows(result):
    rows = []
    for robot, r in result['robots'].items():
        stable = np.array([ref['stable'] for ref in r['references']])
        for v in VARIANTS:
            h = r['hold'][v]
            e = np.array([x['err_rad'] for x in h]) * 1e3
            rows.append({'robot': robot, 'variant': v, 'refs': len(h),
                         'settled': sum(x['status'] == 'settled' for x in h),
                         'median': float(np.median(e)), 'max': float(e.max()),
                         'max_stable': float(e[stable].max()), 'max_unstable': float(e[~stable].max()),
                         'within_2mrad': int((e <= 2.0).sum()), 'model_error_nm': r['model_error_nm'][v],
                         'stale_runs': sum(x.get('stale_runs', 0) for x in h),
                         'stale_left': sum(x.get('stale_runs', 0) == 3 for x in h)})
    return rows


def dump(result, path):
    """The raw result file: traces rounded to what a plot shows (t to 1 ms, errors to 4 digits), compact."""
    for r in result['robots'].values():
        for ds in r['drift'].values():
            for d in ds:
                d['trace'] = [[round(t, 3), float(f'{e:.4g}')] for t, e in d['trace']]
    with open(path, 'w') as fh:
        json.dump(result, fh, separators=(',', ':'))


def write_markdown(result, path):
    a = result['args']
    lines = ['# Compensator: hold error and drift on the simulated arms', '',
             f"Machine: {result['machine']}.  Command: `{result['command']}`.  ",
             f"Arm node in real time (real_time_factor 1.0; achieved, median/min per robot: "
             + ', '.join(f"{k} {v['rtf_achieved']['median']:.2f}/{v['rtf_achieved']['min']:.2f}"
                         for k, v in result['robots'].items() if v.get('rtf_achieved', {}).get('min') is not None)
             + f"), physics and joint states at {a['rate']:g} Hz, one command per joint state.  "
             f"Gains: Kp = {a['kp']:g} Nm/rad, Kd = {a['kd']:g} Nm s/rad on every joint (added to the arm's own "
             "joint damping; a sampled velocity feedback needs Kd·Δt/I ≲ 1 on the lowest-inertia mode, the 4R's "
             "shoulder yaw with a straight elbow, I ≈ 1e-3 kg m²).  Torque limits: the URDF effort limits.", '',
             f"## Hold: steady-state error at {a['refs']} references per robot (from home)", '',
             'Error = max_j |q_j − q_ref,j| [mrad], over every reference, timeouts included (their error at '
             f"{a['settle_max']:g} s).  Half the references are stable under a constant torque, half are not "
             '(the 2R pointing straight up is one of them).  `model error` = max |Ĝ − G| over the references [Nm].  '
             f'The 4R\'s references keep its shoulder roll ≤ {ROLL_MAX_4R} rad: near roll = π/2 its pitch and yaw '
             'axes align, their difference mode has almost no inertia, and a joint-space PD sampled at 100-200 Hz '
             'goes unstable there even with the exact G ' + _singular_text(result), '',
             '`repeated`: runs repeated because joint states went stale (the arm missed real time on this '
             'shared machine; the compensator then holds where it finds the arm); a reference still stale '
             'after 3 runs would be counted with its last run\'s error.', '',
             '| robot | Ĝ | references | settled | median [mrad] | max [mrad] | max, stable [mrad] | '
             'max, unstable [mrad] | within 2 mrad | model error [Nm] | repeated |',
             '|---|---|---|---|---|---|---|---|---|---|---|']
    names = {'learned': 'learned (`learn`, trig)', 'kp_only': 'none (Kp alone)', 'exact': 'exact G'}
    for r in summary_rows(result):
        repeated = str(r['stale_runs']) + (f" ({r['stale_left']} still stale)" if r['stale_left'] else '')
        lines.append(f"| {r['robot']} | {names[r['variant']]} | {r['refs']} | {r['settled']} | {r['median']:.4g} | "
                     f"{r['max']:.4g} | {r['max_stable']:.4g} | {r['max_unstable']:.4g} | "
                     f"{r['within_2mrad']}/{r['refs']} | {r['model_error_nm']:.2g} | {repeated} |")
    lines += ['', f"## Drift in compensate mode (τ = Ĝ(q)) over {a['drift_time']:g} s", '',
              'max_j |q_j(t) − q_j(0)| [mrad], the arm released at rest at q(0).', '',
              '| robot | Ĝ | start | stable | after %g s [mrad] | max over the window [mrad] |' % a['drift_time'],
              '|---|---|---|---|---|---|']
    for robot, r in result['robots'].items():
        for v, ds in r['drift'].items():
            for d in ds:
                lines.append(f"| {robot} | {names[v]} | {d['start']} {np.round(d['q0'], 2).tolist()} | "
                             f"{'yes' if d['stable'] else 'no'} | {d['drift_rad'] * 1e3:.4g} | {d['max_rad'] * 1e3:.4g} |")
    lines += ['', 'Learned models: ' + '; '.join(
        f"{k}: {v['learn']['samples']} samples, torque RMSE {v['learn']['torque_rmse_nm']:.2g} Nm"
        for k, v in result['robots'].items()) + ' (metrics.json `samples`; with `--max-samples '
        f"{a['learn_samples']}` the 3R's and 4R's SST exploration alone takes 1000 settles, all of them learned).  "
        'A trig model is exact where its samples pin it down and extrapolates elsewhere: ' + extrapolation(result),
        '',
        'Plot: `bench/results/compensator.png`; every reference, trace and setting: '
        '`bench/results/compensator.json`.', '']
    with open(path, 'w') as fh:
        fh.write('\n'.join(lines))


def _singular_text(result):
    c = result.get('singularity_check')
    if not c:
        return ''
    f, p = c['roll_full'], c['roll_capped']
    return (f"(the ArmSim loop without ROS, exact G, same gains and rate, 10 s from home: {f['failed']} of "
            f"{f['references']} references with roll up to {f['roll_max']:.2f} rad not held within 1 mrad, "
            f"{p['failed']} of {p['references']} with roll ≤ {p['roll_max']:.2f} rad).")


def extrapolation(result):
    """Where the learned Ĝ's hold errors are large: distance of those references to learn's samples."""
    parts = []
    for robot, r in result['robots'].items():
        d = [ref.get('nearest_sample_rad') for ref in r['references']]
        if None in d:
            continue
        e = [h['err_rad'] * 1e3 for h in r['hold']['learned']]
        far = [(ei, di) for ei, di in zip(e, d) if ei > 2.0]
        parts.append(f"{robot}: median distance of a reference to the nearest sample {np.median(d):.2f} rad"
                     + (f"; the {len(far)} references above 2 mrad lie {min(x for _, x in far):.2f}-"
                        f"{max(x for _, x in far):.2f} rad from it" if far else ''))
    return '; '.join(parts) + '.'


def plot(result, path):
    import matplotlib
    matplotlib.use('Agg')
    import matplotlib.pyplot as plt
    robots = list(result['robots'])
    fig, axes = plt.subplots(2, len(robots), figsize=(5 * len(robots), 8), squeeze=False)
    style = {'learned': ('o', 'C0'), 'kp_only': ('s', 'C3'), 'exact': ('^', 'C2')}
    for c, robot in enumerate(robots):
        r = result['robots'][robot]
        ax = axes[0, c]
        idx = np.arange(len(r['references']))
        for v in VARIANTS:
            m, col = style[v]
            e = np.maximum([x['err_rad'] for x in r['hold'][v]], 1e-9)
            ok = np.array([x['status'] == 'settled' for x in r['hold'][v]])
            ax.semilogy(idx[ok], e[ok], m, color=col, label=v)
            ax.semilogy(idx[~ok], e[~ok], m, color=col, mfc='none')
        for i, ref in enumerate(r['references']):
            if not ref['stable']:
                ax.axvspan(i - 0.5, i + 0.5, color='0.92', zorder=0)
        ax.axhline(2e-3, color='k', lw=0.6, ls='--')
        ax.set(title=f'{robot}: hold error (grey: unstable refs, hollow: timeout)', xlabel='reference (< 1e-9: at 1e-9)',
               ylabel='max |q - q_ref| [rad]')
        ax.legend(fontsize=8)
        ax = axes[1, c]
        for v, ds in r['drift'].items():
            for d in ds:
                t, e = np.array(d['trace']).T
                ax.semilogy(t, np.maximum(e, 1e-9), color=style[v][1], ls='-' if d['stable'] else '--',
                            label=f"{v}, {d['start']}")
        ax.set(title=f'{robot}: compensate-mode drift', xlabel='t [s] (< 1e-9: drawn at 1e-9)',
               ylabel='max |q - q(0)| [rad]')
        ax.legend(fontsize=7)
    fig.tight_layout()
    fig.savefig(path, dpi=110)


def main(argv=None):
    args = parse_args(argv)
    os.makedirs(args.out, exist_ok=True)
    if args.replot:
        with open(os.path.join(args.out, 'compensator.json')) as fh:
            result = json.load(fh)
        if '4r' in result['robots'] and 'singularity_check' not in result:    # older result files
            result['singularity_check'] = singularity_check(argparse.Namespace(**result['args']))
        for robot, r in result['robots'].items():          # older result files: from learn's samples.csv
            learn_dir = os.path.join(args.work, f'learn_{robot}')
            if 'nearest_sample_rad' not in r['references'][0] and os.path.isdir(learn_dir):
                d = nearest_sample(learn_dir, np.array([ref['q'] for ref in r['references']]))
                for ref, di in zip(r['references'], d):
                    ref['nearest_sample_rad'] = di
        dump(result, os.path.join(args.out, 'compensator.json'))
        write_markdown(result, os.path.join(args.out, 'compensator.md'))
        plot(result, os.path.join(args.out, 'compensator.png'))
        return 0
    result = {'machine': machine(), 'command': ' '.join(['python bench/compensator.py'] + (argv or sys.argv[1:])),
              'args': vars(args), 'robots': {}}
    t0 = time.monotonic()
    if '4r' in args.robots:
        result['singularity_check'] = singularity_check(args)
    for robot in args.robots:
        result['robots'][robot] = run_robot(robot, args)
    result['wall_s'] = time.monotonic() - t0
    dump(result, os.path.join(args.out, 'compensator.json'))
    write_markdown(result, os.path.join(args.out, 'compensator.md'))
    plot(result, os.path.join(args.out, 'compensator.png'))
    print(f"[bench] wrote {args.out}/compensator.{{json,md,png}} in {result['wall_s']:.0f} s")
    return 0


if __name__ == '__main__':
    sys.exit(main())
