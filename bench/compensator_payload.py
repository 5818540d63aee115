"""The compensator holding references while the arm picks up a payload: learning while working vs the URDF.

The arm node (``real_time_factor`` 1.0, physics and joint states at ``--rate`` Hz) carries no payload;
the compensator (``mode:=hold``, Kp 50 Nm/rad, Kd 1 Nm s/rad) holds a reference; then the arm's ``payload`` parameter
is set to ``--kg`` through its parameter service (what ``ros2 param set /arm payload 0.5`` does)
and the hold error is followed for ``--after`` seconds.  Two Ĝ:

* ``learning``: the learner node (trig, change detection on: the defaults) resumed from the model
  ``learn --learner trig --max-samples 600`` writes, the compensator following it on ``isl/model``
  with ``learn_while_working``: every still segment is a sample for the learner;
* ``urdf``: a model-based gravity compensator that cannot adapt: Pinocchio's
  ``computeGeneralizedGravity`` on the URDF (no payload), served to the same compensator node as a
  trig model fitted to it exactly (its deviation from Pinocchio is reported).

Per reference, with a fresh learner and compensator: the steady-state error max_j |q_j - q_ref,j|
before the change, right after it (the first still segment: the arm has sagged under the old Ĝ),
and after recovery (the last still segment); the time and the learning samples until the error is
back within ``--tol`` for good.  Still = every |q̇_j| < 1e-4 rad/s for 0.5 s on the stamps.

    python bench/compensator_payload.py                    # 3R, 4 references, about 8 minutes
    python bench/compensator_payload.py --refs 2 --after 20 --out /tmp/cp   # a quick look

Writes ``compensator_payload.json``/``.md`` (isl_ros.results) and ``compensator_payload.png`` to ``--out``.
"""
import argparse
import os
import shutil
import subprocess
import sys
import time

import numpy as np

HERE = os.path.dirname(os.path.abspath(__file__))
ROOT = os.path.dirname(HERE)
sys.path.insert(0, HERE)
sys.path.insert(0, ROOT)
from compensator import references  # noqa: E402

from isl_ros.results import write_result  # noqa: E402

NS = '/bench_payload'
VARIANTS = ('learning', 'urdf')
NAMES = {'learning': 'learned Ĝ, learning while working', 'urdf': 'URDF (Pinocchio), no adaptation'}


def parse_args(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.split('\n')[0])
    ap.add_argument('--robot', default='3r')
    ap.add_argument('--refs', type=int, default=4, help='references (half stable, half not; default 4)')
    ap.add_argument('--kg', type=float, default=0.5, help='payload picked up [kg] (default 0.5)')
    ap.add_argument('--kp', type=float, default=50.0, help='Kp [Nm/rad] (default 50)')
    ap.add_argument('--kd', type=float, default=1.0, help='Kd [Nm s/rad] (default 1)')
    ap.add_argument('--rate', type=float, default=200.0, help='physics and joint-state rate [Hz]')
    ap.add_argument('--before-max', type=float, default=20.0, help='longest wait for the first still segment [s]')
    ap.add_argument('--after', type=float, default=40.0, help='seconds followed after the change (default 40)')
    ap.add_argument('--tol', type=float, default=2e-3, help='recovered: error within this [rad] (default 2 mrad)')
    ap.add_argument('--learn-samples', type=int, default=600)
    ap.add_argument('--seed', type=int, default=0)
    ap.add_argument('--out', default=os.path.join(HERE, 'results'))
    ap.add_argument('--work', default=os.path.join(ROOT, 'runs', 'bench_compensator_payload'))
    return ap.parse_args(argv)


# ------------------------------------------------------------------------------------ models
def learned_model(args):
    """``learn`` (trig, its defaults) in its own process, on this shell's ROS_DOMAIN_ID."""
    out = os.path.join(args.work, 'learn')
    cmd = [sys.executable, '-m', 'isl_ros.tools.learn', '--robot', args.robot, '--learner', 'trig',
           '--max-samples', str(args.learn_samples), '--seed', str(args.seed), '--in-process', '--quiet',
           '--out', out]
    r = subprocess.run(cmd, cwd=ROOT, capture_output=True, text=True)
    if r.returncode != 0:
        raise SystemExit(f'learn failed:\n{r.stdout[-2000:]}\n{r.stderr[-2000:]}')
    return os.path.join(out, 'model.npz'), 'learn ' + ' '.join(cmd[3:])


def urdf_model(spec, path, seed):
    """Pinocchio's G on the URDF (no payload) as an exact trig model; -> (path, pinocchio model, data)."""
    import pinocchio as pin
    from isl_ros.learners import make_learner
    model = pin.buildModelFromUrdf(spec.urdf)
    data = model.createData()
    Q = np.random.default_rng(seed).uniform(spec.lower, spec.upper, (max(400, 6 * 3 ** spec.n), spec.n))
    G = np.array([pin.computeGeneralizedGravity(model, data, q) for q in Q])
    m = make_learner('trig', spec.n, prior=1e-20)
    m.partial_fit(Q, G)
    m.save(path, meta={'joint_names': list(spec.joint_names), 'robot': spec.name,
                       'source': 'pinocchio computeGeneralizedGravity on the URDF'})
    return path, (model, data)


def urdf_deviation(path, pin_model, Q):
    """max |Ĝ_urdf(q) - Pinocchio G(q)| [Nm] over Q: the served model is Pinocchio's G."""
    import pinocchio as pin
    from isl_ros.learners import load_learner
    model, data = pin_model
    G = np.array([pin.computeGeneralizedGravity(model, data, q) for q in Q])
    return float(np.abs(load_learner(path).predict(Q) - G).max())


# ------------------------------------------------------------------------------------ the graph
class Graph:
    """Arm + (learner) + compensator + a client on one executor, all under NS."""

    def __init__(self, spec, args):
        import rclpy
        from rclpy.experimental import EventsExecutor
        from rcl_interfaces.srv import SetParameters
        from sensor_msgs.msg import JointState
        from std_msgs.msg import Float64MultiArray
        from isl_ros.nodes.arm import ArmNode
        self.ctx = rclpy.Context()
        rclpy.init(context=self.ctx, domain_id=int(os.environ.get('ROS_DOMAIN_ID', '0')))
        self.ex = EventsExecutor(context=self.ctx)
        self.spec, self.args = spec, args
        self.arm = self._add(ArmNode, {'robot': spec.name, 'physics_rate': args.rate, 'publish_rate': args.rate,
                                       'real_time_factor': 1.0})
        self.client = rclpy.create_node('bench_client', context=self.ctx, namespace=NS)
        self.ex.add_node(self.client)
        self.states, self.samples, self.sample_stamps = [], 0, []
        self.client.create_subscription(JointState, 'joint_states', self._on_state, 100)
        self.client.create_subscription(Float64MultiArray, 'isl/samples', self._on_sample, 100)
        self.pub_reset = self.client.create_publisher(Float64MultiArray, 'arm/reset', 10)
        self.pub_ref = self.client.create_publisher(JointState, 'compensator/reference', 10)
        self.param_cli = self.client.create_client(SetParameters, f'{NS}/arm/set_parameters')
        self.learner = self.comp = None

    def _add(self, cls, params, **kwargs):
        from rclpy.parameter import Parameter
        node = cls(context=self.ctx, parameter_overrides=[Parameter(k, value=v) for k, v in params.items()],
                   namespace=NS, **kwargs)
        self.ex.add_node(node)
        return node

    def _on_state(self, msg):
        t = msg.header.stamp.sec + 1e-9 * msg.header.stamp.nanosec
        self.states.append((t, np.array(msg.position), np.array(msg.velocity)))
        del self.states[:-20000]

    def _on_sample(self, msg):
        self.samples += 1
        self.sample_stamps.append(self.states[-1][0] if self.states else None)

    def spin(self, seconds):
        end = time.monotonic() + seconds
        while time.monotonic() < end:
            self.ex.spin_once(timeout_sec=0.005)

    def wait(self, future, timeout=10.0):
        end = time.monotonic() + timeout
        while not future.done() and time.monotonic() < end:
            self.ex.spin_once(timeout_sec=0.005)
        return future.result()

    def set_payload(self, kg):
        """The arm's ``payload`` through its parameter service (as ``ros2 param set``)."""
        from rcl_interfaces.msg import Parameter, ParameterType, ParameterValue
        from rcl_interfaces.srv import SetParameters
        while not self.param_cli.service_is_ready():
            self.spin(0.05)
        req = SetParameters.Request(parameters=[Parameter(name='payload', value=ParameterValue(
            type=ParameterType.PARAMETER_DOUBLE, double_value=float(kg)))])
        res = self.wait(self.param_cli.call_async(req))
        if res is None or not res.results[0].successful:
            raise SystemExit(f'payload {kg} refused: {res}')

    def setup(self, variant, models, tmp):
        """A fresh learner (learning) and compensator for one reference."""
        from isl_ros.nodes.compensator import CompensatorNode
        from isl_ros.nodes.learner import LearnerNode
        from std_srvs.srv import SetBool
        self.teardown()
        comp = {'mode': 'hold', 'kp': self.args.kp, 'kd': self.args.kd, 'joints': list(self.spec.joint_names),
                'torque_limits': list(self.spec.torque_limits), 'state_timeout': 1.0, 'enabled': False}
        if variant == 'learning':
            path = os.path.join(tmp, 'learner.npz')
            shutil.copyfile(models['learned'], path)
            self.learner = self._add(LearnerNode, {'learner': 'trig', 'robot': self.spec.name, 'model_path': path,
                                                   'model_period': 0.2, 'checkpoint_period': 0.0})
            comp.update(model='', learn_while_working=True, still_vel_tol=1e-4, still_dwell=0.5)
        else:
            comp.update(model=models['urdf'])
        self.comp = self._add(CompensatorNode, comp)
        self.enable_cli = self.client.create_client(SetBool, f'{NS}/compensator/enable')
        while not self.enable_cli.service_is_ready():
            self.spin(0.05)
        self.spin(0.5)                                # the compensator receives the learner's model

    def teardown(self):
        for attr in ('comp', 'learner'):
            node = getattr(self, attr)
            if node is None:
                continue
            if attr == 'comp':
                self.enable(False)
                self.spin(0.2)
            self.ex.remove_node(node)
            setattr(self, attr, None)
            self.spin(0.2)               # events queued for it before the removal drain first
            node.destroy_node()

    def enable(self, flag):
        from std_srvs.srv import SetBool
        self.wait(self.enable_cli.call_async(SetBool.Request(data=flag)))

    def start_at(self, q):
        """Disabled, the arm put at q at rest (the simulator's reset), enabled: hold latches q."""
        from std_msgs.msg import Float64MultiArray
        self.enable(False)
        self.pub_reset.publish(Float64MultiArray(data=[float(v) for v in q]))
        self.spin(0.1)
        self.states.clear()
        self.enable(True)

    def close(self):
        import rclpy
        self.teardown()
        for n in (self.arm, self.client):
            self.ex.remove_node(n)
            n.destroy_node()
        self.ex.shutdown()
        rclpy.try_shutdown(context=self.ctx)


# ------------------------------------------------------------------------------------ one reference
def follow(graph, q_ref, seconds, stop_when_still=False):
    """Trace max_j |q_j - q_ref,j| on the stamps for ``seconds`` (sim s); the still segments in it."""
    from isl_ros.static_pairs import StillnessDetector
    det, trace, stills, seen, t0 = StillnessDetector(vel_tol=1e-4, dwell=0.5), [], [], len(graph.states), None
    while True:
        graph.spin(0.05)
        new, seen = graph.states[seen:], len(graph.states)
        for t, q, qd in new:
            t0 = t if t0 is None else t0
            e = float(np.abs(q - q_ref).max())
            if not trace or t - t0 >= trace[-1][0] + 0.05:
                trace.append((t - t0, e))
            pair = det.update(t, q, qd)
            if pair is not None:
                stills.append((pair.t_end - t0, float(np.abs(pair.q - q_ref).max())))
        if t0 is not None and graph.states and (graph.states[-1][0] - t0 >= seconds or (stop_when_still and stills)):
            return trace, stills, t0


def one_reference(graph, variant, models, q_ref, args, tmp):
    graph.setup(variant, models, tmp)
    graph.set_payload(0.0)
    graph.start_at(q_ref)
    _, stills0, _ = follow(graph, q_ref, args.before_max, stop_when_still=True)
    samples0 = graph.samples
    graph.set_payload(args.kg)
    trace, stills, t0 = follow(graph, q_ref, args.after)
    stamps = [t - t0 for t in graph.sample_stamps[samples0:] if t is not None]
    learner = graph.learner
    out = {'before_rad': stills0[-1][1] if stills0 else None,
           'right_after_rad': stills[0][1] if stills else None, 'right_after_t': stills[0][0] if stills else None,
           'after_rad': stills[-1][1] if stills else trace[-1][1], 'final_rad': trace[-1][1],
           'still_segments': len(stills), 'samples_after_change': graph.samples - samples0,
           'changes_detected': learner.model.changes_detected if learner is not None else None,
           'trace': [[round(t, 3), float(f'{e:.4g}')] for t, e in trace],
           'stills': [[round(t, 3), float(f'{e:.4g}')] for t, e in stills]}
    bad = [t for t, e in trace if e > args.tol]
    out['recovered_s'] = (None if trace[-1][1] > args.tol else (bad[-1] if bad else 0.0))
    out['samples_to_recover'] = (None if out['recovered_s'] is None or learner is None
                                 else sum(1 for t in stamps if t <= out['recovered_s']))
    return out


# ------------------------------------------------------------------------------------ report
def summary(rows, args):
    out = {}
    for v in VARIANTS:
        rs = [r for r in rows if r['variant'] == v]
        mr = lambda k: [r[k] * 1e3 for r in rs if r[k] is not None]        # noqa: E731
        out[v] = {'references': len(rs), 'before_max_mrad': max(mr('before_rad'), default=None),
                  'right_after_median_mrad': float(np.median(mr('right_after_rad'))) if mr('right_after_rad') else None,
                  'right_after_max_mrad': max(mr('right_after_rad'), default=None),
                  'after_max_mrad': max(mr('after_rad'), default=None),
                  'recovered': sum(r['recovered_s'] is not None for r in rs),
                  'recovered_s_max': max((r['recovered_s'] for r in rs if r['recovered_s'] is not None), default=None)}
    return out


def table(rows, summ, args):
    lines = ['| reference | stable | Ĝ | before [mrad] | right after [mrad] | after recovery [mrad] | '
             f'back within {args.tol * 1e3:g} mrad after [s] | samples until then | samples in {args.after:g} s | '
             'changes detected |', '|---|---|---|---|---|---|---|---|---|---|']
    f = lambda v: '-' if v is None else f'{v * 1e3:.4g}'                  # noqa: E731
    for r in rows:
        rec = '-' if r['recovered_s'] is None else f"{r['recovered_s']:.1f}"
        lines.append(f"| {r['ref']} {np.round(r['q_ref'], 2).tolist()} | {'yes' if r['stable'] else 'no'} | "
                     f"{NAMES[r['variant']]} | {f(r['before_rad'])} | {f(r['right_after_rad'])} | {f(r['after_rad'])} | "
                     f"{rec} | {'-' if r['samples_to_recover'] is None else r['samples_to_recover']} | "
                     f"{r['samples_after_change']} | {'-' if r['changes_detected'] is None else r['changes_detected']} |")
    return '\n'.join(lines)


def plot(rows, args, path):
    import matplotlib
    matplotlib.use('Agg')
    import matplotlib.pyplot as plt
    refs = sorted({r['ref'] for r in rows})
    fig, axes = plt.subplots(1, len(refs), figsize=(4.2 * len(refs), 3.8), squeeze=False)
    for ax, k in zip(axes[0], refs):
        for r in (r for r in rows if r['ref'] == k):
            t, e = np.array(r['trace']).T
            col = 'C0' if r['variant'] == 'learning' else 'C3'
            ax.semilogy(t, np.maximum(e, 1e-6), color=col, label=NAMES[r['variant']])
            if r['stills']:
                ts, es = np.array(r['stills']).T
                ax.semilogy(ts, np.maximum(es, 1e-6), 'o', color=col, ms=3)
        ax.axhline(args.tol, color='k', lw=0.6, ls='--')
        ax.set(title=f"reference {k} ({'stable' if rows[2 * k]['stable'] else 'unstable'})",
               xlabel=f'sim s after picking up {args.kg:g} kg (dots: still segments)',
               ylabel='max |q - q_ref| [rad] (< 1e-6 at 1e-6)')
        ax.legend(fontsize=7)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)


def main(argv=None):
    args = parse_args(argv)
    from isl_ros.sim.ground_truth import GroundTruth
    from isl_ros.sim.robots import load_spec
    os.makedirs(args.work, exist_ok=True)
    spec = load_spec(args.robot)
    gt = GroundTruth(spec)
    refs = references(spec, gt, args.refs, args.seed)
    gt.close()
    t0 = time.monotonic()
    learned, learn_cmd = learned_model(args)
    urdf, pin_model = urdf_model(spec, os.path.join(args.work, 'urdf.npz'), args.seed)
    models = {'learned': learned, 'urdf': urdf}
    rows = []
    graph = Graph(spec, args)
    try:
        for k, (q_ref, stable) in enumerate(refs):
            for v in VARIANTS:
                r = one_reference(graph, v, models, q_ref, args, args.work)
                r.update(ref=k, variant=v, q_ref=q_ref.tolist(), stable=bool(stable))
                rows.append(r)
                print(f"[bench] ref {k} {'stable  ' if stable else 'unstable'} {v:8s}: before "
                      f"{(r['before_rad'] or 0) * 1e3:8.4f} right after {(r['right_after_rad'] or 0) * 1e3:8.3f} "
                      f"after {r['after_rad'] * 1e3:8.4f} mrad, recovered {r['recovered_s']} s", flush=True)
    finally:
        graph.close()
    summ = summary(rows, args)
    metrics = {'robot': args.robot, 'kg': args.kg, 'kp': args.kp, 'kd': args.kd, 'rate_hz': args.rate,
               'tol_rad': args.tol, 'after_s': args.after, 'learn_command': learn_cmd,
               'urdf_vs_pinocchio_max_nm': urdf_deviation(urdf, pin_model, np.array([q for q, _ in refs])),
               'summary': summ, 'wall_s': time.monotonic() - t0}
    notes = (f"{args.robot}: hold (Kp {args.kp:g} Nm/rad, Kd {args.kd:g} Nm s/rad), real time, physics and joint "
             f"states at {args.rate:g} Hz; at t = 0 the arm's payload goes 0 -> {args.kg:g} kg "
             "(its parameter service).  Errors max_j |q_j - q_ref,j| of still segments (|q̇| < 1e-4 rad/s for 0.5 s).  "
             f"URDF baseline: Pinocchio computeGeneralizedGravity on the URDF served as an exact trig model "
             f"(max deviation {metrics['urdf_vs_pinocchio_max_nm']:.1e} Nm).  Plot: compensator_payload.png.")
    out = os.path.join(args.out, 'compensator_payload')
    write_result(out, metrics, rows=[{k: v for k, v in r.items() if k not in ('trace', 'stills')} for r in rows],
                 title='Compensator: picking up a payload while holding', notes=notes, table=table(rows, summ, args))
    import json
    with open(out + '_traces.json', 'w') as fh:
        json.dump([{k: r[k] for k in ('ref', 'variant', 'trace', 'stills')} for r in rows], fh, separators=(',', ':'))
    plot(rows, args, out + '.png')
    print(f'[bench] wrote {out}.{{json,md,png}} in {time.monotonic() - t0:.0f} s')
    return 0


if __name__ == '__main__':
    sys.exit(main())
