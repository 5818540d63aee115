"""``learn --arms K``: a fleet of K simulated arms teaching one learner (issue 13, the fleet half).

The graph, from the real launch files:

* ``fleet_arm.launch.yaml`` once per arm, namespace ``arm1`` ... ``armK``: the arm and its
  babbler, each in its own process.  Everything of one arm stays in its namespace
  (``armK/joint_states``, ``armK/clock``, ``armK/effort_controller/commands``, ``armK/arm/*``,
  ``armK/diagnostics``, ``armK/isl/sst``, ``armK/isl/goals``).
* ``learn.launch.yaml``'s learner, in the root namespace, with ``arm_namespaces:=[arm1, ...]``:
  it reads every ``armK/joint_states`` and serves ``armK/learned_torque`` for that arm.

Shared (remapped to the root by ``fleet_arm.launch.yaml``): ``/isl/samples`` (every babbler ->
the learner, and each babbler's replica learns the other arms' samples from it) and
``/isl/model`` (the learner -> every replica, any compensator).  The learner's
``/isl/predict_*``, ``/diagnostics`` and ``/isl/sst`` stay in the root.

**The SST is per arm**: each babbler explores its own (``armK/isl/sst``).  Exploring is
learning (its settled pairs are samples, ``learn_from_sst``), so K arms explore K times as fast,
none of them waits for another, and real arms of one type still differ (payload, friction,
limits): an SST is a property of one arm, the model of the type.  Each arm's babbler gets its
own seed (``--seed`` + k - 1).  **The budget is the fleet's** (``--fleet-budget shared``, the default):
every babbler has ``max_samples`` = ``--max-samples`` with ``max_samples_scope:=all``, so it counts
every arm's samples (its own plus those its replica learned from ``/isl/samples``) and keeps babbling
until the learner has the total; then all stop at once (a settle still out is dropped).  The arms'
rates add up: a fast arm sends more, none waits for the slowest to finish a fixed share.  The
total can be exceeded by at most K - 1 samples that cross on the wire.  ``--fleet-budget per-arm``
gives each its fixed share instead (the run then ends with the slowest arm).

Not with ``--arms``: ``--symmetries``, ``--external``, ``--payload-change`` (one arm each).
"""
import os

import numpy as np
from diagnostic_msgs.msg import DiagnosticArray
from std_msgs.msg import Float64MultiArray

from isl_ros import wire
from isl_ros.ros.graph import published_by, subscribed_by
from isl_ros.tools import launch_file
from isl_ros.tools.learn_monitor import Monitor
from isl_ros.tools.packages import find_launch_file
from isl_ros.tools.session import Session
from isl_ros.tools.processes import NodeProcess

ARM_LAUNCH = 'fleet_arm.launch.yaml'
PER_ARM = ('arm', 'babbler')               # the nodes of one arm (fleet_arm.launch.yaml)
SUMMED = ('samples', 'settles', 'arm_settle_rows', 'arm_reset_rows', 'robot_time_s', 'samples_per_s',
          'sst_valid', 'sst_invalid', 'homed', 'resent', 'arm_requests')


def namespaces(k):
    return [f'arm{i}' for i in range(1, k + 1)]


def add_argument(ap):
    ap.add_argument('--arms', type=int, default=1, metavar='K',
                    help='a fleet: K simulated arms, each with its own babbler, in namespaces arm1 ... armK, one '
                         'learner for all (isl_ros/tools/fleet.py, docs/fleet.md); default 1 = one arm, as ever')
    ap.add_argument('--fleet-budget', choices=('shared', 'per-arm'), default='shared',
                    help="with --arms K: 'shared' (default) = --max-samples is the fleet's total, every arm babbles "
                         "until the learner has it; 'per-arm' = each arm sends its share (--max-samples / K), the run "
                         'ends with the slowest arm')


def check_args(ap, args):
    """argparse errors for what a fleet does not do."""
    if args.arms < 1:
        ap.error('--arms must be >= 1')
    if args.arms == 1:
        return
    for flag, value in (('--symmetries', args.symmetries), ('--external', args.external),
                        ('--payload-change', args.payload_change)):
        if value:
            ap.error(f'--arms {args.arms}: {flag} works with one arm only')


def shares(total, k):
    """``total`` samples split over k babblers (the first get one more); 0 = unlimited each."""
    return [0] * k if not total else [total // k + (1 if i < total % k else 0) for i in range(k)]


def fleet_graph(args, params):
    """Node entries keyed ``learner`` and ``armK/arm``, ``armK/babbler``: the learner of learn.launch.yaml
    (root namespace) and fleet_arm.launch.yaml per arm, with this run's parameters added."""
    learn_desc = launch_file.load(find_launch_file('isl_ros', 'learn.launch.yaml'),
                                  {'robot': args.robot, 'learner': args.learner, 'mode': args.mode})
    learner = learn_desc.node('learner')
    learner.params.update(params['learner'])
    learner.params['arm_namespaces'] = namespaces(args.arms)
    graph = {'learner': learner}
    path = find_launch_file('isl_ros', ARM_LAUNCH)
    shared = getattr(args, 'fleet_budget', 'shared') == 'shared'
    budgets = [args.max_samples] * args.arms if shared else shares(args.max_samples, args.arms)
    scope = 'all' if shared else 'own'
    for i, (ns, budget) in enumerate(zip(namespaces(args.arms), budgets)):
        desc = launch_file.load(path, {'namespace': ns, 'robot': args.robot, 'mode': args.mode,
                                       'seed': str(args.seed + i), 'max_samples': str(budget),
                                       'max_samples_scope': scope,
                                       'real_time_factor': str(float(args.real_time_factor))})
        for spec in desc.nodes:
            spec.params.update(params.get(spec.name, {}))
            if spec.name == 'babbler':
                # every other arm's replica must hear this arm's samples from the first (as the learner
                # must): a replica that missed some would count the fleet's total short and differ
                others = [f'/{o}/babbler' for o in namespaces(args.arms) if o != ns]
                spec.params.update(seed=args.seed + i, max_samples=budget, max_samples_scope=scope,
                                   sample_subscribers=list(spec.params.get('sample_subscribers', [])) + others)
            graph[f'{ns}/{spec.name}'] = spec
    return graph


class FleetSession(Session):
    """A :class:`Session` whose nodes are keyed ``armK/NAME``: ``stop('babbler')`` stops every arm's."""

    def start(self, specs, in_process):
        for spec in specs:
            key = f'{spec.namespace}/{spec.name}' if spec.namespace else spec.name
            if in_process:
                self.local[key] = self.rt.add(spec.node_class()(context=self.rt.context, cli_args=spec.ros_args()))
            else:
                log = os.path.join(self.log_dir, f"{key.replace('/', '_')}.log")
                self.procs[key] = NodeProcess(spec.command(), key, log=log).start(self.rt.env())

    def keys(self, name):
        return [k for k in list(self.procs) + list(self.local) if k == name or k.endswith('/' + name)]

    def stop(self, *names, timeout=10.0):
        super().stop(*[k for name in names for k in self.keys(name)], timeout=timeout)


def _span(text):
    """'[a, b]' (an arm_clock diagnostic) -> (a, b), or None."""
    try:
        a, b = (float(x) for x in text.strip('[]').split(','))
        return a, b
    except (ValueError, AttributeError):
        return None


def aggregate(per_arm):
    """The fleet's babbler status from each arm's: counts summed, the state the slowest arm's ('error'
    if any arm failed, 'done' when all are), ``arm_clock`` the widest span."""
    states = [kv.get('state', 'starting') for kv in per_arm.values()]
    out = {}
    for key in SUMMED:
        out[key] = round(sum(float(kv.get(key, 0) or 0) for kv in per_arm.values()), 3)
    failed = [(ns, kv) for ns, kv in per_arm.items() if kv.get('state') == 'error']
    if failed:
        out['state'], out['reason'] = 'error', f"{failed[0][0]}: {failed[0][1].get('reason', '')}"
    elif states and all(s == 'done' for s in states):
        out['state'] = 'done'
    else:
        out['state'] = next((s for s in states if s != 'done'), 'starting')
    spans = [s for s in (_span(kv.get('arm_clock', '')) for kv in per_arm.values()) if s]
    out['arm_clock'] = f'[{min(a for a, _ in spans):.6f}, {max(b for _, b in spans):.6f}]' if spans else ''
    return out


class FleetMonitor(Monitor):
    """``learn``'s monitor for a fleet: every arm's babbler status (``armK/diagnostics``), the samples
    per source, every arm up before babbling starts; the learning curve counts all samples."""

    def __init__(self, node, *args, arms=(), **kwargs):
        super().__init__(node, *args, **kwargs)
        self.arms = list(arms)
        self.per_arm = {ns: {} for ns in self.arms}
        self.per_source = {}                 # source id -> samples received
        self.per_arm_rtf = {}                # namespace -> the arm's real_time_factor_achieved reports
        self.sources = {wire.source_id(f'/{ns}/babbler'): ns for ns in self.arms}
        for ns in self.arms:
            node.create_subscription(DiagnosticArray, f'{ns}/{wire.DIAGNOSTICS}',
                                     lambda msg, ns=ns: self._on_arm_diag(ns, msg), 50)
        # the first arm's SST and goals stand for the fleet's (plots, training targets of --urdf runs)
        node.create_subscription(Float64MultiArray, f'{self.arms[0]}/{wire.SST}', self._on_sst, wire.LATCHED)
        node.create_subscription(Float64MultiArray, f'{self.arms[0]}/{wire.GOALS}', self._on_goals, wire.LATCHED)

    def arm_ready(self):
        """Every arm is up (in its namespace), judged on the graph as :meth:`Monitor.arm_ready`."""
        node = self.node
        for ns in self.arms:
            if self.interface == 'sim':
                up = (subscribed_by(node, f'{ns}/{wire.ARM_SETTLE_REQUEST}', 'arm')
                      and published_by(node, f'{ns}/{wire.ARM_SETTLED}', 'arm'))
            else:
                up = (node.count_publishers(node.resolve_topic_name(f'{ns}/{wire.JOINT_STATES}')) > 0
                      and subscribed_by(node, f'{ns}/{wire.EFFORT_COMMANDS}', 'arm'))
            if not up:
                return False
        return True

    def _on_arm_diag(self, ns, msg):
        for st in msg.status:
            kv = {k.key: k.value for k in st.values}
            if st.name == 'isl_ros/babbler':
                self.per_arm[ns] = kv
                self.babbler = aggregate(self.per_arm)
            elif 'real_time_factor_achieved' in kv:         # the arm's
                rtf = float(kv['real_time_factor_achieved'])
                self.arm_rtf.append(rtf)
                self.per_arm_rtf.setdefault(ns, []).append(rtf)

    def _on_samples(self, msg):
        before = len(self.samples)
        super()._on_samples(msg)
        if len(self.samples) == before:
            return
        src = np.asarray(msg.data).reshape(-1, msg.layout.dim[1].size)[:, 0].astype(int)
        for s, c in zip(*np.unique(src, return_counts=True)):
            self.per_source[int(s)] = self.per_source.get(int(s), 0) + int(c)

    def fleet_info(self):
        """metrics.json ``run.fleet``: per arm its samples (as the learner's monitor received them), robot
        time and samples per robot-second."""
        arms = {}
        for ns in self.arms:
            kv = self.per_arm.get(ns, {})
            samples = self.per_source.get(wire.source_id(f'/{ns}/babbler'), 0)
            rt = float(kv.get('robot_time_s', 0) or 0)
            arms[ns] = {'samples': samples, 'robot_time_s': rt, 'samples_per_robot_s': samples / rt if rt else None,
                        'state': kv.get('state', ''), 'sst_valid': int(float(kv.get('sst_valid', 0) or 0)),
                        'replica_others': int(float(kv.get('replica_others', 0) or 0)),
                        'rtf_achieved_median': (float(np.median(self.per_arm_rtf[ns][1:] or self.per_arm_rtf[ns]))
                                                if self.per_arm_rtf.get(ns) else None)}
        other = sum(c for s, c in self.per_source.items() if s not in self.sources)
        return {'arms': len(self.arms), 'namespaces': self.arms, 'per_arm': arms, 'samples_other_sources': other,
                'shared_topics': ['/' + wire.SAMPLES, '/' + wire.LEARNED_MODEL],
                'per_arm_topics': [wire.JOINT_STATES, wire.CLOCK, wire.EFFORT_COMMANDS, 'arm/*', wire.DIAGNOSTICS,
                                   wire.SST, wire.GOALS, wire.LEARNED_TORQUE]}


def fleet_run_class(base):
    """The fleet's live run on ``learn``'s :class:`LearnRun` (passed in: this module does not import
    learn, learn imports it)."""

    class FleetRun(base):
        """K arms and babblers, one learner: ``start('arm')`` starts every arm, ``start('babbler')`` every
        babbler; the rest of the run is ``learn``'s."""

        def build_graph(self, args, params):
            return fleet_graph(args, params)

        def make_session(self, rt, out):
            return FleetSession(rt, out)

        def make_monitor(self, *args, **kwargs):
            return FleetMonitor(*args, arms=namespaces(self.args.arms), **kwargs)

        def start(self, *names):
            for name in names:
                keys = [name] if name in self.graph else [k for k in self.graph if k.endswith('/' + name)]
                here = self.args.in_process or (self.args.arm_process and name != 'arm')
                self.session.start([self.graph[k] for k in keys], in_process=here)

        def finish(self, interrupted):
            """As ``learn``'s, after every babbler's replica reports the other arms' samples learned (an arm
            that finished first keeps learning them; its diagnostics come at 2 Hz): at most 3 s."""
            m = self.monitor

            def replicas_caught_up():
                info = m.fleet_info()['per_arm']
                total = sum(a['samples'] for a in info.values())
                return all(a['replica_others'] >= total - a['samples'] for a in info.values())
            self.rt.spin_until(replicas_caught_up, 3.0, allowed=1)
            return super().finish(interrupted)

        def run_extra(self):
            return {'fleet': self.monitor.fleet_info()}

    return FleetRun
