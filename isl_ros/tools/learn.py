"""``ros2 run isl_ros learn``: one command to learn an inverse statics model live.

Starts the graph of ``isl_ros/launch/learn.launch.yaml`` (arm, learner, babbler; with
``--symmetries`` first ``symmetry_discovery.launch.yaml``) with this run's parameters added,
as separate processes by default, all on one EventsExecutor with ``--in-process``, or with
``--arm-process`` the arm in its own process and the learning nodes composed here.  It shows
progress (samples, samples/s, current error estimate), stops at the sample budget, then
evaluates the saved model against the simulator's ground truth and writes into ``--out``:
``model.npz``, ``metrics.json``, ``samples.csv``, ``learning_curve.csv``,
``targets_train.csv``, ``targets_test.csv``, ``table.md`` and PNG plots.

A node process that dies is started again, as the launch file's ``respawn`` says (the learner
resumes from its checkpoint, a babbler gets the rest of the budget; :mod:`isl_ros.tools.session`);
metrics.json records ``run.respawns`` per node.

The graph runs on the environment's ``ROS_DOMAIN_ID`` (``--private-domain`` for a private
one), so other ROS tools see it while it learns.  The monitor in this process is the
evaluation side: it may use ground truth (to score the learner's answers for the learning
curve), the nodes never do.

``--interface sim`` (default) drives the simulated arm through its accelerator topics
``arm/*`` (settles as fast as pybullet steps); ``--interface standard`` through
``joint_states`` and ``effort_controller/commands`` alone (the arm started with
``sim_services:=false``), as any ros2_control arm; ``--external`` (with ``--urdf``) learns
from an arm that is already running on this domain and starts none: its evaluation goes
through the same two topics (:mod:`isl_ros.tools.topic_evaluation`), without ground truth.
With ``--urdf`` (and ``--external``) no goals are sent: the babbler picks its own, and they
are the training targets (``isl/goals``).

``--arms K``: a fleet, K arms with their babblers in namespaces ``arm1`` ... ``armK`` and one
learner for all (:mod:`isl_ros.tools.fleet`, ``docs/fleet.md``); ``--arms 1`` is the graph above.
"""
import argparse
import os
import sys
import time
from dataclasses import dataclass

import numpy as np
import yaml
from std_msgs.msg import Float64MultiArray

from isl_ros import defaults, wire
from isl_ros.evaluation import Evaluator, random_stable_targets
from isl_ros.kinematics import Kinematics
from isl_ros.ros.runtime import Runtime
from isl_ros.ros.standard_backend import MEASURED_TRIG_PRIOR, STANDARD_ARM, spec_params
from isl_ros.sim.robots import load_spec
from isl_ros.report import format_table, update_metrics, write_report
from isl_ros.symmetry import relations_to_rows
from isl_ros.targets import DEFAULT_TASK, TABLE1, TAU_HOME, task_targets
from isl_ros.tools.data_hooks import RunData, add_arguments
from isl_ros.tools import fleet, launch_file
from isl_ros.tools.learn_monitor import Monitor
from isl_ros.tools import payload_change
from isl_ros.tools.packages import find_launch_file
from isl_ros.tools.session import Session
from isl_ros.tools.topic_evaluation import evaluate_external, hold_summary, own_goals_task

LEARNING = ('arm', 'learner', 'babbler')


def parse_args(argv=None):
    ap = argparse.ArgumentParser(prog='ros2 run isl_ros learn', description=__doc__,
                                 formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument('--robot', default='2r', help='2r, 3r or 4r (default 2r)')
    ap.add_argument('--urdf', default='', help='any other URDF (goals and test targets: random open-loop-stable '
                    'configurations, task random_stable)')
    ap.add_argument('--task', default='', help=f'Table 1 row: {", ".join(TABLE1)} (default per robot)')
    ap.add_argument('--out', required=True, help='output directory')
    ap.add_argument('--max-samples', type=int, default=0,
                    help="sample budget (default: the Table 1 row's documented budget for the learner, "
                         'isl_ros/defaults.py; 5000 for other tasks)')
    ap.add_argument('--learner', default='llm', choices=['llm', 'trig'], help='regressor (default llm)')
    ap.add_argument('--mode', default='goal_babbling', choices=['goal_babbling', 'direction_sampling'])
    ap.add_argument('--in-process', action='store_true', help='all nodes on one executor in this process')
    ap.add_argument('--arm-process', action='store_true',
                    help='the arm node in its own process (as a robot driver would be), the learning nodes '
                         'composed on one executor in this process')
    ap.add_argument('--interface', default='sim', choices=['sim', 'standard'],
                    help="how the learning nodes drive the arm: 'sim' = the simulator's accelerator topics arm/* "
                         "(default), 'standard' = joint_states and effort_controller/commands alone (the arm "
                         'node runs with sim_services:=false)')
    ap.add_argument('--external', action='store_true',
                    help='learn from the arm already running on this domain (with --interface standard and '
                         '--urdf: its joints, limits, tip); no arm node is started, nothing reads ground truth')
    ap.add_argument('--test-targets', type=int, default=16,
                    help='--external: testing targets among the configurations the arm settled at (default 16)')
    ap.add_argument('--real-time-factor', type=float, default=1.0,
                    help="the simulated arm's speed in sim seconds per wall second (default 1.0; robot time is "
                         'reported in sim seconds either way)')
    ap.add_argument('--seed', type=int, default=0)
    ap.add_argument('--eval-every', type=int, default=0,
                    help='samples between learning-curve points (default: budget/20)')
    ap.add_argument('--sst-samples', type=int, default=0,
                    help='valid torques for the SST estimate (default: isl_ros/defaults.py per robot and learner)')
    ap.add_argument('--param', action='append', default=[], metavar='NODE.NAME:=VALUE',
                    help='extra node parameter, e.g. learner.radius:=0.2 (YAML value)')
    ap.add_argument('--respawn-delay', type=float, default=0.5, metavar='S',
                    help='seconds before a node process that died is started again (default 0.5; '
                         "learn.launch.yaml's respawn_delay)")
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
    ap.add_argument('--private-domain', action='store_true',
                    help='run the graph on a private ROS_DOMAIN_ID (default: the environment\'s, so that '
                         '`ros2 topic echo /learned_torque` in another terminal sees it)')
    ap.add_argument('--payload-change', type=payload_change.argument, default=None, metavar='SAMPLES:KG',
                    help="after SAMPLES learning samples set the arm's payload to KG kg (its parameter service, as "
                         '`ros2 param set /arm payload KG`); the model is judged with the final payload and '
                         'metrics.json reports adaptation.samples_to_recover (isl_ros/tools/payload_change.py)')
    add_arguments(ap)                   # --record, --view (isl_ros.tools.data_hooks)
    fleet.add_argument(ap)              # --arms K (isl_ros.tools.fleet)
    args = ap.parse_args(argv)
    fleet.check_args(ap, args)
    if args.in_process and args.arm_process:
        ap.error('--in-process and --arm-process exclude each other')
    if args.external and (args.interface != 'standard' or not args.urdf):
        ap.error('--external needs --interface standard and --urdf FILE (the arm\'s kinematics)')
    if args.external and args.arm_process:
        ap.error('--external starts no arm node (--arm-process does not apply)')
    if args.external and args.symmetries and args.relations == 'analytic':
        ap.error('--external: no analytic relations of an unknown arm (--relations discovered)')
    if not args.real_time_factor > 0:
        ap.error('--real-time-factor must be > 0')
    if not args.respawn_delay >= 0:
        ap.error('--respawn-delay must be >= 0')
    return args


# Alg. 3 p_tau: via torques in the SST's box scaled by this.  With the full box most 3R
# profiles end at a joint limit and nothing is discovered (EXPERIMENTS.md section 2.1).
DISCOVERY_VIA_SCALE = {'3r': 0.3}

def eval_every_for(args):
    """Samples between learning-curve points: --eval-every, else a twentieth of the budget."""
    return args.eval_every or max(1, args.max_samples // 20)


def samples_per_message(args, most=16):
    """The babbler's samples per isl/samples message: the largest divisor of the curve's spacing up to
    ``most``, so that the monitor's sample count meets each curve point exactly; 1 for a payload change
    (its dense points follow the change, not the spacing) and for a fleet (each replica learns the other
    arms' samples as they come, and the babblers count them against the shared budget)."""
    if getattr(args, 'payload_change', None) or args.arms > 1:
        return 1
    every = eval_every_for(args)
    return max(d for d in range(1, most + 1) if every % d == 0)


def build_params(args, spec, targets):
    """Parameters of the three nodes for this run (``targets.train_q`` None: the babbler picks its goals)."""
    tau_home = TAU_HOME.get(spec.name, [0.0] * spec.n)
    box = np.minimum(spec.torque_limits, 50.0).tolist()
    goals = [] if targets.train_q is None else targets.train_q.ravel().tolist()
    params = {
        'arm': {'robot': args.robot, 'urdf': args.urdf, 'real_time_factor': float(args.real_time_factor)},
        'learner': {'learner': args.learner, 'robot': spec.name, 'task': args.task_name, 'n_joints': spec.n,
                    'joint_names': list(spec.joint_names), 'tau_home': list(map(float, tau_home)),
                    'model_path': os.path.join(os.path.abspath(args.out), 'model.npz'),
                    'checkpoint_period': 5.0},
        'babbler': {'robot': spec.name, 'mode': args.mode, 'goals': goals, 'n_joints': spec.n,
                    'tau_home': list(map(float, tau_home)), 'max_samples': args.max_samples,
                    'sst_samples': args.sst_samples, 'sst_torque_box': box, 'seed': args.seed,
                    'lower': spec.lower.tolist(), 'upper': spec.upper.tolist(),
                    'sample_subscribers': ['learn_monitor'], 'samples_per_message': samples_per_message(args),
                    # a fleet's babblers learn each other's samples; one arm's is the only source
                    'peer_samples': args.arms > 1},
    }
    if getattr(args, 'symmetries', False):
        params['symmetry_discovery'] = {'tau_home': list(map(float, tau_home)), 'sst_torque_box': list(box),
                                        'seed': args.seed, 'via_scale': DISCOVERY_VIA_SCALE.get(spec.name, 1.0)}
        if getattr(args, 'discovery', 'profiles') == 'feedback':
            params['symmetry_discovery'].update({'method': 'feedback', 'n_targets': 8, 'joint_lower': spec.lower.tolist(),
                                                 'joint_upper': spec.upper.tolist()})
    if args.interface == 'standard':
        params['arm'].update(STANDARD_ARM)
        if args.learner == 'trig':          # measured static pairs: a ridge at their error (standard_backend)
            params['learner']['trig_prior'] = MEASURED_TRIG_PRIOR
        for node in ('babbler', 'symmetry_discovery'):
            if node in params:
                params[node].update(spec_params(spec, '' if args.external else 'arm'))
    if not goals:
        del params['babbler']['goals']           # none: the babbler picks its own (an empty list has no type)
    params['learner'].update(defaults.learner_params(spec.name, args.learner))   # the published runs' defaults
    for item in args.param:
        key, _, value = item.partition(':=')
        node, _, name = key.partition('.')
        if node not in params or not name:
            raise SystemExit(f'--param {item!r}: expected NODE.NAME:=VALUE with NODE in {list(params)}')
        params[node][name] = yaml.safe_load(value)
    return params


def _publish_analytic_relations(node, spec):
    """Publish the robot's ANALYTIC primary relation set latched (an upper bound, not discovered)."""
    from isl_ros.symmetry import analytic     # the evaluation side only; the learning side never imports it
    table = {'2r': (analytic.primary_relations_2r, 'analytic 2R set S_A (8, upper bound)'),
             '3r': (analytic.primary_relations_3r_hanging,
                    'analytic 3R set for sim/urdf/3r.urdf (16, assumes link COMs on the link axes; upper bound)')}
    if spec.name not in table:
        raise SystemExit(f"--relations analytic: no analytic relation set for robot '{spec.name}' (2r, 3r)")
    fn, label = table[spec.name]
    rows = relations_to_rows(fn(include_identity=False), spec.lower, spec.upper)
    node._analytic_pub = node.create_publisher(Float64MultiArray, wire.PRIMARY_RELATIONS, wire.LATCHED)
    node._analytic_pub.publish(wire.RELATIONS.encode(rows, spec.n))
    return {'source': label}


@dataclass
class Plan:
    """What one run learns and is judged on (evaluation side: the targets come with ground truth)."""

    spec: object
    task: object
    targets: object
    evaluator: object
    model_path: str
    params: dict


def plan_run(args):
    """Robot, task, targets, the evaluator and the nodes' parameters of this run.

    Table 1 rows: the fixed goal grids (``isl_ros.targets``) are goals and training targets.
    ``--urdf``: the babbler picks its goals (``isl/goals``, they become the training targets
    when they arrive); test targets are random open-loop-stable configurations chosen with
    ground truth (evaluation side only).  ``--external``: no evaluator (no ground truth), test
    targets from the configurations the arm settled at (``topic_evaluation``).
    """
    os.makedirs(args.out, exist_ok=True)
    spec = load_spec(robot=None if args.urdf else args.robot, urdf=args.urdf or None)
    if args.external:
        args.task_name = args.task or 'own_goals'
    else:
        args.task_name = args.task or DEFAULT_TASK.get(spec.name) or 'random_stable'
    ev = None if args.external else Evaluator(spec)
    if args.external:
        if args.task_name != 'own_goals':
            raise SystemExit('--external: the targets are the goals the babbler picks (no --task)')
        task, targets = own_goals_task(spec)
    elif args.task_name == 'random_stable':     # any URDF: the babbler's own goals, random stable test targets
        try:
            task, targets = random_stable_targets(spec, ev.gt, seed=args.seed)
        except ValueError as exc:
            raise SystemExit(f'--urdf: {exc}')
        targets.train_q = targets.train_x = None          # the babbler's goals, when they arrive
    else:
        if args.task_name not in TABLE1:
            raise SystemExit(f"--task: unknown task '{args.task_name}'; known: {', '.join(TABLE1)}, random_stable")
        task = TABLE1[args.task_name]
        if task.robot != spec.name:
            raise SystemExit(f"--task {args.task_name} is for robot '{task.robot}', not '{spec.name}'")
        targets = task_targets(task, spec)
    model_path = os.path.join(os.path.abspath(args.out), 'model.npz')
    if os.path.exists(model_path):
        os.replace(model_path, model_path + '.previous')   # a fresh run, but keep the old model
    args.sst_samples = args.sst_samples or defaults.sst_samples(spec.name, args.learner)
    if not args.max_samples:
        try:
            args.max_samples = defaults.for_task(args.task_name, args.learner)['budget']
        except ValueError:
            args.max_samples = 5000
    params = build_params(args, spec, targets)
    if getattr(args, 'payload_change', None):
        payload_change.check_args(args, params)
    return Plan(spec, task, targets, ev, model_path, params)


def learn_graph(args, params):
    """The node entries of learn.launch.yaml (+ symmetry_discovery.launch.yaml), this run's parameters added."""
    run_args = {'robot': args.robot, 'learner': args.learner, 'mode': args.mode, 'seed': str(args.seed),
                'max_samples': str(args.max_samples), 'respawn_delay': str(args.respawn_delay)}
    desc = launch_file.load(find_launch_file('isl_ros', 'learn.launch.yaml'), run_args)
    specs = list(desc.nodes)
    if 'symmetry_discovery' in params:
        specs += launch_file.load(find_launch_file('isl_ros', 'symmetry_discovery.launch.yaml'),
                                  {'seed': str(args.seed)}).nodes
    for spec in specs:
        spec.params.update(params.get(spec.name, {}))
    return {spec.name: spec for spec in specs}


class LearnRun:
    """One live run: the session of nodes, the monitor, and the phases of ``run``."""

    def __init__(self, args, plan):
        self.args, self.plan = args, plan
        self.data = RunData(args)           # --record / --view
        plan.params['babbler']['sample_subscribers'] += self.data.sample_subscribers
        self.graph = self.build_graph(args, plan.params)
        # Ctrl-C / SIGTERM only count (isl_ros.ros.runtime): while babbling, the first stops the run
        # and the model so far is evaluated and reported; a second one, or one earlier, aborts
        self.rt = Runtime(domain_id=1 + os.getpid() % 100 if args.private_domain else None, name='learn')
        self.session = self.make_session(self.rt, args.out)
        self.session.before_respawn = self._before_respawn       # launch's respawn (isl_ros/tools/session.py)
        eval_every = eval_every_for(args)
        self.monitor = self.make_monitor(self.rt.create_node('learn_monitor'), plan.evaluator, plan.targets,
                                         plan.spec.n, eval_every, args.max_samples, args.quiet,
                                         interface=args.interface, arm_node='' if args.external else 'arm')
        self.monitor.data = self.data
        self.monitor.on_goals = self._goals_arrived
        self.data.start(self.rt.context, self.rt.executor, self.monitor.node)   # recorder and view first
        self.payload = (payload_change.attach(self.monitor, self.graph['arm'], args, plan.evaluator, plan.params)
                        if args.payload_change else None)
        self.data_info = {}
        self.t_start = time.monotonic()

    # what a fleet (isl_ros.tools.fleet, --arms K) replaces
    def build_graph(self, args, params):
        return learn_graph(args, params)

    def make_session(self, rt, out):
        return Session(rt, out)

    def make_monitor(self, *args, **kwargs):
        return Monitor(*args, **kwargs)

    def run_extra(self):
        """Further entries of metrics.json's ``run``."""
        return {}

    def _before_respawn(self, name, spec):
        """A babbler that died and is started again sends only the rest of the budget (its seqs restart at 1,
        the learner counts a source restart); every other node restarts as it was (the learner resumes from
        its model file)."""
        if name == 'babbler' and self.args.max_samples:
            spec.params['max_samples'] = max(1, self.args.max_samples - len(self.monitor.samples))

    def _goals_arrived(self, goals):
        """The babbler picked its goals (no goals were sent): they are the training targets."""
        t = self.plan.targets
        if t.train_q is None:
            kin = Kinematics.from_spec(self.plan.spec)
            t.train_q, t.train_x = np.array(goals), kin.ee_position(np.array(goals))
            if not self.args.quiet:
                print(f'[learn] {len(goals)} goals from the babbler (isl/goals) are the training targets', flush=True)

    def start(self, *names):
        """Start these nodes: here with --in-process (and all but the arm with --arm-process), else as processes."""
        for name in names:
            here = self.args.in_process or (self.args.arm_process and name != 'arm')
            self.session.start([self.graph[name]], in_process=here)

    def spin_until(self, predicate, timeout=None, what='', allowed=0):
        """Spin until ``predicate()``; SystemExit if a node process died or ``timeout`` passed."""
        def done():
            dead = self.session.dead()
            if dead:
                raise SystemExit(f'node(s) {dead} exited early; see {self.args.out}/<node>.log')
            return predicate()
        if not self.rt.spin_until(done, timeout, allowed=allowed):
            raise SystemExit(f'{what} did not happen within {timeout:g} s; see {self.args.out}/<node>.log')

    def relations(self):
        """Primary relations first (discovered, or the analytic set); their info for metrics.json."""
        t0, m = time.monotonic(), self.monitor
        if self.args.relations == 'analytic':
            info = _publish_analytic_relations(m.node, self.plan.spec)
        else:
            self.start('symmetry_discovery')
        self.spin_until(lambda: m.relation_rows is not None)
        if self.args.relations != 'analytic':
            # the node reports at 1 Hz: wait (briefly) for its final counts
            self.rt.spin_until(lambda: m.discovery.get('state') in ('done', 'error'), 3.0)
            info = {'source': f'discovered (symmetry_discovery node, {self.args.discovery})',
                    'discovery': dict(m.discovery)}
        info.update({'count': int(len(m.relation_rows)), 'rows': m.relation_rows.tolist(),
                     'wall_s': time.monotonic() - t0})
        if not self.args.quiet:
            print(f"[learn] relations ({info['source']}): {info['count']} published", flush=True)
        return info

    def babble(self):
        """Start the babbler once the monitor hears the learner and the arm; run to the budget.

        (Without that wait the first learning-curve points are lost to discovery, seconds
        across processes.)  Returns whether a Ctrl-C stopped it early.
        """
        m = self.monitor
        self.spin_until(lambda: m.learner_ready() and m.arm_ready(), 30.0, 'the learner and the arm appearing')
        self.start('babbler')

        def finished():
            if m.babbler.get('state') == 'error':
                raise SystemExit(f"the babbler stopped: {m.babbler.get('reason', '')}")
            return m.done or self.rt.stops.count > 0
        self.spin_until(finished, allowed=1)
        if not self.rt.stops.count:
            return False
        print(f'[learn] interrupted after {len(m.samples)} samples: stopping and reporting the model '
              'so far (Ctrl-C again to abort)', flush=True)
        self.session.stop('babbler')
        return True

    def finish(self, interrupted):
        """The last learning-curve point, a learner status that has seen every sample, the checkpoint."""
        m = self.monitor
        if not interrupted and m.final_eval_needed():
            self.spin_until(lambda: (m.request_final_eval(), not m.final_eval_needed() and m.pending_eval is None)[1])
        # the learner reports at 1 Hz: wait for a status that has seen every sample, so
        # metrics.json does not carry a stale snapshot
        self.rt.spin_until(lambda: int(m.learner.get('samples_applied', -1)) >= len(m.samples), 3.0, allowed=1)
        wall = time.monotonic() - self.t_start
        m.close_progress()
        learner = self.session.node('learner')
        if learner is not None:
            learner.checkpoint()
        else:
            self.session.stop('babbler', 'symmetry_discovery', 'learner')
        return wall

    def close(self):
        try:
            self.data_info = self.data.stop(self.rt.executor)     # the bag is complete before the nodes go
        finally:
            self.session.close()


def robot_time(m):
    """Sim seconds the arm spent (what a real arm would need) and every probe of it, counted."""
    b, d = m.babbler, m.discovery
    f = lambda kv, k: float(kv.get(k, 0) or 0)                       # noqa: E731  (diagnostics are strings)
    learning = {'samples': len(m.samples), 'settles': int(f(b, 'arm_settle_rows')),
                'homings': int(f(b, 'arm_reset_rows')), 'robot_time_s': f(b, 'robot_time_s')}
    discovery = {'settles': int(f(d, 'probe_settles')), 'holds': int(f(d, 'probe_holds')),
                 'steps': int(f(d, 'probe_steps')), 'robot_time_s': f(d, 'robot_time_s')}
    discovery['probes'] = discovery['settles'] + discovery['holds'] + discovery['steps']
    totals = {'learning_samples': learning['samples'], 'discovery_probes': discovery['probes'],
              'samples_and_probes': learning['samples'] + discovery['probes'],
              'learning': learning, 'discovery': discovery}
    rt = learning['robot_time_s'] + discovery['robot_time_s']
    return {'robot_time_s': rt, 'arm_clock_s': m.clock_span, 'totals': totals}


def run(args):
    plan = plan_run(args)
    live = (fleet.fleet_run_class(LearnRun) if args.arms > 1 else LearnRun)(args, plan)
    relation_info, interrupted, metrics = None, False, None
    try:
        live.start(*(('learner',) if args.external else ('arm', 'learner')))
        if args.symmetries:
            relation_info = live.relations()
        interrupted = live.babble()
        wall = live.finish(interrupted)
        if args.external:          # through the arm, while the graph is up (no ground truth)
            metrics = report(args, plan, live, wall, relation_info, interrupted)
    finally:
        live.close()
    if metrics is None:
        metrics = report(args, plan, live, wall, relation_info, interrupted)
        plan.evaluator.close()
    return metrics


def report(args, plan, live, wall, relation_info, interrupted):
    """Evaluate the saved model and write the run's results (metrics.json, CSVs, plots)."""
    m = live.monitor
    run_info = {'wall_s': wall, 'in_process': bool(args.in_process), 'arm_process': bool(args.arm_process),
                'interface': args.interface, 'external': bool(args.external),
                'real_time_factor': args.real_time_factor, 'learner': args.learner, 'mode': args.mode,
                'seed': args.seed, 'babbler': m.babbler, 'learner_status': m.learner,
                'symmetries': relation_info, 'interrupted': interrupted, 'data': live.data_info,
                'arms': args.arms, **m.timing(), **live.run_extra(),
                'respawns': dict(live.session.respawns), 'respawn_events': list(live.session.events)}
    extra, ev, targets = robot_time(m), plan.evaluator, plan.targets
    if args.external:
        ev, targets, ext = evaluate_external(live, plan, np.asarray(m.samples), m.goals)
        extra.update(ext)
    elif live.payload is not None:            # judged with the payload the arm carries at the end
        plan.evaluator.set_payload(live.payload.payload_for(float('inf')))
    metrics = write_report(args.out, plan.spec, plan.task, targets, ev, plan.model_path, np.asarray(m.samples),
                           m.curve, m.sst_points, run_info=run_info, extra=extra)
    if args.external:                 # what the evaluation through the arm cost, and the compensator's holds
        metrics = update_metrics(args.out, metrics, evaluation_robot_time_s=ev.robot_time_s,
                                 compensator_hold=hold_summary(ev.holds, ev.compensator.kp, ev.compensator.kd))
    elif live.payload is not None:
        payload_change.report(args.out, metrics, live.payload, m.curve, plan.task, plan.evaluator)
    return metrics


def main(argv=None):
    args = parse_args(argv)
    try:
        metrics = run(args)
    except KeyboardInterrupt:
        print('[learn] aborted', file=sys.stderr, flush=True)
        return 130
    print(format_table(metrics))
    return 130 if metrics.get('run', {}).get('interrupted') else 0


if __name__ == '__main__':
    raise SystemExit(main())
