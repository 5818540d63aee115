"""babbler node: modified online Goal Babbling (Alg. 1) or Direction Sampling (Alg. 2).

An event-driven shell around :mod:`isl_ros.goal_babbling` /
:mod:`isl_ros.direction_sampling`: every step is a chain of callbacks

  next target q*  →  Ĝ(q*) from the replica (:class:`isl_ros.replica.Replica`)
  →  τ+ = Ĝ(q*) + σ(q*, t), moved into the SST (Alg. 1 l. 13-17)
  →  settle τ+ on the arm (:class:`isl_ros.ros.arm_client.ArmClient`)  →  settled q+ (l. 18)
  →  w_dir (Eq. 3)  →  the replica learns it, the next target's settle request goes out,
     then the sample goes to the learner on isl/samples (l. 20), several to a message

The one round trip per sample is the arm's.  The replica is a copy of the learner
(:class:`isl_ros.learning_core.LearningCore`, the same code): it starts from the learner's
model on ``isl/model`` and learns every sample the learner learns (its own at once, other
sources' from ``isl/samples``), so Ĝ is updated with each sample before the next target
without asking the learner.

Before babbling, the arm is sent home (τ_home, observing q_home) and the SST is
explored by a random walk in torque space (:mod:`isl_ros.sst_exploration`)
unless an SST arrives on the latched ``isl/sst`` (e.g. from a resumed model).
Without ``goals``, Goal Babbling picks its own among the configurations the arm
settled at during that exploration (:func:`isl_ros.goal_sets.choose_goals`: no
model, no ground truth); the goals in use go out latched on ``isl/goals``.
The arm is driven through :class:`isl_ros.ros.arm_client.ArmClient`: the
simulator's accelerator topics (``interface:=sim``) or the two standard topics
alone (``interface:=standard``: homing is then physical, a PD hold plus τ_home).
Topic contracts: ``msgs_doc/learning.md``.

At about 620 lines this is the one node over the 500-line guide: a single state machine
(wait for the graph, home, explore the SST, choose goals, babble) whose steps share the
arm client, the replica and the counters; the algorithms themselves live in the modules
named above.
"""
import time

import numpy as np
from diagnostic_msgs.msg import DiagnosticArray
from rclpy.node import Node
from std_msgs.msg import Float64MultiArray

from isl_ros import defaults, wire
from isl_ros.direction_sampling import DirectionSampling
from isl_ros.goal_babbling import ExploratoryNoise, GoalBabbling
from isl_ros.replica import Replica
from isl_ros.goal_sets import DEFAULT_GOALS, choose_goals
from isl_ros.ros.arm_client import INTERFACES, ArmClient
from isl_ros.ros.standard_backend import STANDARD_PARAMS, StandardOptions
from isl_ros.ros.diagnostics import ERROR, OK, WARN, RejectCounter, status_array
from isl_ros.ros.graph import subscribed_by
from isl_ros.ros.model_stream import ModelFollower
from isl_ros.ros.params import Param, ParameterError, declare_params, joint_values
from isl_ros.ros.runtime import run_node
from isl_ros.sst import SST
from isl_ros.sst_exploration import SSTExploration
from isl_ros.symmetry import bcts_for, relations_from_rows, restrict_to_bcts
from isl_ros.wire import BadMessage

PARAMS = (
    Param('mode', 'goal_babbling', "'goal_babbling' (Alg. 1, towards goals) or 'direction_sampling' (Alg. 2, no "
          'goals)', choices=('goal_babbling', 'direction_sampling')),
    Param('goals', [], 'goal configurations Q* [rad], flattened row by row (n_goals x n_joints values); [] = '
          'goal_babbling picks n_goals of the configurations the arm settled at while exploring the SST',
          kind='floats'),
    Param('n_goals', DEFAULT_GOALS, 'goals to pick when none are given', positive=True),
    Param('n_joints', 0, "number of joints; 0 = from the arm's joint_states", range=(0, 64)),
    Param('tau_home', [0.0], 'torque that holds the home posture (Alg. 1 input); 0 = the arm hangs at rest',
          per_joint=True),
    Param('L', 10, 'intermediate targets per path between goals (Alg. 1 l. 5)', positive=True),
    Param('p_home', 0.0001, 'probability of choosing the home posture as the next target', range=(0, 1)),
    Param('noise_amplitude', 0.003, "exploratory noise σ(q*, t): stationary std of the random linear map's offset, "
          "as a fraction of the SST's torque range", range=(0, None)),
    Param('noise_slope', 0.003, "exploratory noise: stationary std of the slope (per rad) as a fraction of the "
          "SST's torque range", range=(0, None)),
    Param('noise_step', 0.1, 'exploratory noise: relative step δ of the variance-preserving random walk of its '
          'parameters', range=(0, None)),
    Param('epsilon', 0.05, 'Direction Sampling step width ε [rad] (Eq. 5)', positive=True),
    Param('lower', [], 'Direction Sampling: lower joint limits for targets [rad]; [] = -pi', kind='floats',
          per_joint=True),
    Param('upper', [], 'Direction Sampling: upper joint limits for targets [rad]; [] = +pi', kind='floats',
          per_joint=True),
    Param('max_samples', 0, 'stop after this many samples sent to the learner; 0 = never', range=(0, None)),
    Param('max_samples_scope', 'own', "what max_samples counts: 'own' = this babbler's samples; 'all' = the "
          "learner's (every source's on isl/samples, as the replica knows them, a resumed model's included): a "
          "fleet's shared total, the babbler stops as soon as the learner has it", choices=('own', 'all')),
    Param('robot', '', "robot whose published defaults (isl_ros/defaults.py) apply to sst_samples 0; '' = 2r, the "
          "arm node's default robot"),
    Param('sst_samples', 0, "valid torques to collect while exploring the SST; 0 = the published runs' number for "
          "robot and the learner's kind (isl_ros/defaults.py: 2r 200, 3r and 4r 1000 (llm), trig 200, other arms "
          '1000)', range=(0, None)),
    Param('sst_torque_box', [10.0], 'exploration box |τ_j| <= box_j [Nm] of the SST random walk', per_joint=True,
          positive=True),
    Param('sst_margin', 0.0, 'apply a noisy torque up to this far outside the SST estimate (in spans of the '
          'estimate) instead of moving it to the nearest vertex, and grow the estimate by it if the arm settles; '
          '0 = Alg. 1 l. 15-17 as in the paper', range=(0, None)),
    Param('sst_step', 0.1, 'SST random-walk step as a fraction of the torque box', range=(0, None)),
    Param('learn_from_sst', True, "also send the SST exploration's settled (τ, q) pairs to the learner as samples "
          '(weight 1)'),
    Param('use_latched_sst', True, 'skip SST exploration if an SST arrives on isl/sst within sst_wait seconds '
          '(resuming)'),
    Param('sst_wait', 0.5, 'seconds to wait for a latched SST before exploring', range=(0, None)),
    Param('interface', 'sim', "how the arm is driven: 'sim' = the simulator's accelerator topics arm/*; "
          "'standard' = joint_states and effort_controller/commands alone (any ros2_control arm)",
          choices=INTERFACES, read_only=True),
    Param('reply_timeout', 2.0, 'seconds before an unanswered arm request is sent again', positive=True),
    Param('max_resends', 10, 'resends of one unanswered arm request before the babbler gives up (state error)',
          range=(0, None)),
    Param('seed', 0, 'random seed (noise, goal order, exploration)'),
    Param('learner_node', 'learner', 'name of the learner node: babbling starts only once it subscribes '
          'isl/samples (so no sample is lost at start) and its model has arrived on isl/model (the replica '
          'starts from it)'),
    Param('sample_subscribers', [''], "further nodes that must subscribe isl/samples before babbling starts (e.g. a "
          "recorder; a name, or fully qualified as /arm2/babbler); [''] = none", kind='strs'),
    Param('peer_samples', True, "learn the samples other sources publish on isl/samples (a fleet's other babblers, "
          "a compensator learning while working) into the replica as they arrive; false = do not subscribe "
          "isl/samples (one message less per sample, for a babbler that is the only source): another "
          "source's samples then reach the replica with the learner's next model on isl/model", read_only=True),
    Param('samples_per_message', 16, 'samples per isl/samples message: a message goes out when seq reaches a multiple '
          'of this (so a consumer counting rows meets every such multiple exactly), when its oldest sample is '
          'samples_max_delay old, or when babbling ends; 1 = a message per sample (always with max_samples_scope '
          "'all': the fleet's babblers count each other's samples against the shared budget)", range=(1, 1000)),
    Param('samples_max_delay', 0.05, 'wall seconds a sample may wait for its message to fill (on a slow arm each '
          'sample goes out about this late)', range=(0, 10)),
    Param('bcts', False, 'restrict exploration to the BCTS (Sec. V-B-1) of the primary relations received on '
          'isl/primary_relations: direction_sampling keeps its targets inside it, goal_babbling replaces each goal '
          'by its representative inside it'),
    Param('bcts_reference', [], "BCTS = the configurations nearer (in the relations' invariant metric) to this "
          'point than any related one [rad]; [] = q_home, moved off any fixed point of the relations', kind='floats'),
    Param('arm_node', 'arm', "name of the arm node: babbling starts only once it subscribes its requests ('' = "
          'any node)'),
) + STANDARD_PARAMS


HOME_TRIES = 3        # physical homing attempts before the babbler gives up
HOME_TOL = 1e-2       # rad: home is reached this close to q_home


def joint_config(cfg, n):
    """The per-joint parameters for n joints (ParameterError naming a parameter that does not fit)."""
    out = joint_values(cfg, PARAMS, n)
    out.goals = None                   # none given: picked after the SST exploration
    if cfg.mode == 'goal_babbling' and cfg.goals.size:
        if cfg.goals.size % n:
            raise ParameterError(f"parameter 'goals': {n} values per goal (got {cfg.goals.size} values)")
        out.goals = cfg.goals.reshape(-1, n)
    out.lower = out.lower if out.lower.size else np.full(n, -np.pi)
    out.upper = out.upper if out.upper.size else np.full(n, np.pi)
    if cfg.bcts_reference.size not in (0, n):
        raise ParameterError(f"parameter 'bcts_reference': needs {n} values or none (got {cfg.bcts_reference.size})")
    return out


class BabblerNode(Node):
    """Drives the arm through Alg. 1 / Alg. 2 and streams samples to the learner."""

    def __init__(self, **kwargs):
        kwargs.setdefault('node_name', 'babbler')
        super().__init__(**kwargs)
        p = self.p = declare_params(self, PARAMS)
        self.joints = joint_config(p, p.n_joints) if p.n_joints else None
        self.rng = np.random.default_rng(p.seed)
        self.rejects = RejectCounter(self)
        self.source = wire.source_id(self.get_fully_qualified_name())
        self.arm = ArmClient(self, p.interface, ids=wire.BABBLER_IDS, n=p.n_joints or None, arm_node=p.arm_node,
                             reply_timeout=p.reply_timeout, max_resends=p.max_resends, on_give_up=self._fail,
                             on_reject=self.rejects.reject, on_joints=self._on_joints,
                             on_waiting=self._publish_diagnostics,
                             standard=StandardOptions.from_config(p) if p.interface == 'standard' else None)
        self._create_topics()
        self.state, self.reason = 'wait_graph', ''
        self.replica = Replica(self.source, log=self._log, peers=p.peer_samples)
        self.seq = 0                         # last sample sequence number sent
        self._unsent = []                    # sample rows to publish once the next request is out
        self._t_unsent = 0.0                 # when the oldest of them was learned (wall, monotonic)
        # a shared budget (scope 'all') is counted from the peers' samples: each goes out at once
        self._per_message = 1 if p.max_samples_scope == 'all' else p.samples_per_message
        self.counts = {'samples': 0, 'settles': 0, 'joint_limit': 0, 'timeouts': 0, 'moved_to_sst': 0,
                       'sst_valid': 0, 'sst_invalid': 0, 'homed': 0, 'goals_chosen': 0, 'change_homes': 0}
        self._changes_seen = 0               # the replica learner's changes_detected, last seen
        self.sst = self.scheme = self.q_home = self.bcts = self._relations = None
        self.sst_target = p.sst_samples
        self.t_start, self.t_babble, self._t_done = time.monotonic(), None, None
        self._sst_grown_published, self._t_sst_published = 0, 0.0    # sst_margin: growths republished
        self._sst_wait_until = None
        self.create_timer(0.02, self._tick)
        self.create_timer(0.5, self._publish_diagnostics)

    def _create_topics(self):
        self.pub_samples = self.create_publisher(Float64MultiArray, wire.SAMPLES, wire.RELIABLE)
        self.pub_sst = self.create_publisher(Float64MultiArray, wire.SST, wire.LATCHED)
        self.pub_goals = self.create_publisher(Float64MultiArray, wire.GOALS, wire.LATCHED)
        self.pub_diag = self.create_publisher(DiagnosticArray, wire.DIAGNOSTICS, wire.STATE)
        self.model_follower = ModelFollower(self, lambda loaded: self.replica.on_model(loaded.model),
                                            accept=self._accept_model)
        if self.p.peer_samples:
            self.create_subscription(Float64MultiArray, wire.SAMPLES, self._on_samples, wire.RELIABLE)
        self.create_subscription(Float64MultiArray, wire.SST, self._on_sst, wire.LATCHED)
        if self.p.bcts:
            self.create_subscription(Float64MultiArray, wire.PRIMARY_RELATIONS, self._on_relations, wire.LATCHED)

    @property
    def n(self):
        return self.arm.n

    @property
    def busy(self):
        return self.arm.busy

    def _fail(self, reason):
        """Stop for good: log, state error (a per-joint size that fits no joint count, an arm that gave up)."""
        self.state, self.reason = 'error', reason
        self.get_logger().error(f'{reason}: the babbler stays idle')

    def _log(self, level, text):
        log = self.get_logger()
        if level == 'warning':
            log.warning(f'replica: {text}', throttle_duration_sec=2.0)
        else:
            getattr(log, level)(f'replica: {text}')

    # ---------------------------------------------------------- the replica
    def _accept_model(self, model):
        """A model on isl/model for another number of joints is refused (counted, logged)."""
        n = int(getattr(model, 'n_joints', 0))
        if self.n is not None and n != self.n:
            raise ValueError(f'a model for {n} joints, the arm has {self.n}')

    def _on_samples(self, msg):
        """isl/samples: other sources' samples (a fleet) are learned by the replica too; ours it has."""
        cols = msg.layout.dim[1].size if len(msg.layout.dim) == 2 else 0
        if cols and msg.data and all(msg.data[i] == self.source for i in range(0, len(msg.data), cols)):
            return                  # our own, learned already (the fast path: most messages here are)
        try:
            rows, _ = wire.SAMPLE.decode(msg, self.n)
            if np.any(rows[:, 2] < 0):
                raise BadMessage('negative sample weight')
        except BadMessage as exc:
            self.rejects.reject(wire.SAMPLES, str(exc))
            return
        others = rows[rows[:, 0] != self.source]
        if len(others):
            self.replica.learn(others)
            self._check_shared_budget()

    def _on_sst(self, msg):
        try:                          # checked even when it is not needed: a bad message is always counted
            rows = wire.SST_TABLE.decode(msg, self.n)[0]
            if self.sst is not None:
                return
            self.sst = SST(rows)
            self.get_logger().info(f'using the SST received on {wire.SST}')
        except (BadMessage, ValueError) as exc:
            self.rejects.reject(wire.SST, str(exc))

    def _on_relations(self, msg):
        try:
            rels, _, _ = relations_from_rows(wire.RELATIONS.decode(msg, self.n)[0])
        except (BadMessage, ValueError) as exc:
            self.rejects.reject(wire.PRIMARY_RELATIONS, str(exc))
            return
        self._relations = rels
        self._update_bcts()

    def _update_bcts(self):
        """Build the BCTS once relations and q_home are known; apply it to the running scheme."""
        if self._relations is None or self.q_home is None:
            return
        self.bcts, note = bcts_for(self._relations, self.q_home, self.p.bcts_reference)
        (self.get_logger().info if self.bcts is not None else self.get_logger().warning)(f'bcts: {note}')
        if self.scheme is not None and self.bcts is not None:
            self.get_logger().info(f'bcts: {restrict_to_bcts(self.scheme, self.bcts)}')

    # ----------------------------------------------------------- state machine
    def _continue(self):
        """Start the next step at once when a chain of callbacks ends (the timer is only a fallback);
        then send the samples of this step (the arm settles the next torque meanwhile)."""
        if not self.busy:
            self._step()
        self._flush_samples()

    def _arm_then(self, callback):
        """A request callback that counts the reply and goes on with the next step."""
        def done(result):
            callback(result)
            self._continue()
        return done

    def _tick(self):
        self._check_shared_budget()
        self._step()
        self._flush_samples()

    def _step(self):
        if self.busy or self.state in ('error', 'done'):
            return
        if self.state == 'wait_graph':
            self._wait_graph()
        elif self.state == 'wait_sst':
            if self.sst is not None:
                self._start_babbling()
            elif time.monotonic() > self._sst_wait_until:
                self._start_sst()
        elif self.state == 'sst':
            self._sst_step()
        elif self.state == 'babble':
            self._babble_step()

    def _on_joints(self, n):
        """n is known (from joint_states): check the per-joint parameters, or idle in state error."""
        try:
            self.joints = joint_config(self.p, n)
        except ParameterError as exc:
            self._fail(str(exc))

    def _wait_graph(self):
        if self.joints is None:
            return
        readers = [self.p.learner_node] + list(self.p.sample_subscribers)
        # the graph shows a subscription before its reader is matched to our writer (across
        # processes, up to seconds): wait for both, or the first samples are lost to that reader;
        # the matched count includes our own replica's subscription to isl/samples (+ 1 with peer_samples)
        if self.replica.ready and self.replica.core.n != self.n:
            self._fail(f'the learner has a model for {self.replica.core.n} joints, the arm has {self.n}')
            return
        if self.arm.ready() and self.replica.ready \
                and all(subscribed_by(self, wire.SAMPLES, name) for name in readers) \
                and self.pub_samples.get_subscription_count() >= len(readers) + int(self.p.peer_samples):
            self.state = 'home'
            self.tau_home = self.joints.tau_home
            self._go_home(self._after_first_home)

    def _settle(self, tau, callback):
        def settled(out):
            self.counts['settles'] += 1
            callback(out)
        self.arm.settle(tau, self._arm_then(settled))

    def _go_home(self, then):
        self._settle(self.tau_home, then)

    def _reset_home(self, then, tries=0):
        """Go home after a joint-limit hit: the arm is put back at q_home at rest.

        Physically, τ_home cannot always bring the arm home from a limit (a 2R
        resting against q1 = ±π would have to swing up through the top), so the
        babbler asks the arm client to move it home (ArmClient.reset): on the
        simulator's accelerator a teleport, the counterpart of a position-controlled
        homing routine; through the standard topics a PD hold of q_home plus τ_home
        that moves it there, then τ_home alone.  That can fail (a hold that keeps hitting a limit):
        it is tried ``HOME_TRIES`` times, then the babbler stops in state error.
        """
        self.counts['homed'] += 1

        def back(out):
            off = float(np.max(np.abs(out.q - self.q_home)))
            if out.settled and off <= HOME_TOL:
                then(out)
            elif tries + 1 < HOME_TRIES:
                self.get_logger().warning(f'homing ended {out.status} {off:.3g} rad from q_home; again',
                                          throttle_duration_sec=2.0)
                self._reset_home(then, tries + 1)
            else:
                self._fail(f'the arm did not come home in {HOME_TRIES} tries (last: {out.status}, '
                           f'{off:.3g} rad from q_home)')
        self.arm.reset(self.q_home, self._arm_then(back), tau_ff=self.tau_home)

    def _after_first_home(self, out):
        if out.status == 'joint_limit':
            # the arm rests against a limit (left there by an earlier client): from there tau_home
            # cannot bring it back, so ask the arm to reset to its own home, then settle again
            self.get_logger().error('tau_home ran the arm into a joint limit; resetting the arm to its home '
                                    'and settling again', throttle_duration_sec=2.0)
            self.counts['homed'] += 1
            self.arm.reset(None, self._arm_then(lambda _: self._go_home(self._after_first_home)))
            return
        if not out.settled:
            self.get_logger().error(f'tau_home does not hold the arm still ({out.status}); retrying',
                                    throttle_duration_sec=2.0)
            self._go_home(self._after_first_home)
            return
        self.q_home = out.q
        self.get_logger().info(f'home posture q_home = {np.round(out.q, 4).tolist()}')
        if self.p.mode == 'goal_babbling' and self.joints.goals is None:
            self._start_sst()        # its own goals come from the exploration's settled configurations
        elif self.p.use_latched_sst:
            self.state = 'wait_sst'
            self._sst_wait_until = time.monotonic() + self.p.sst_wait
        else:
            self._start_sst()

    # SST exploration ---------------------------------------------------------
    def _start_sst(self):
        self.sst_target = self.sst_target or defaults.sst_samples(
            self.p.robot or defaults.DEFAULT_ROBOT, self.replica.core.config.kind if self.replica.ready else 'llm')
        self.explorer = SSTExploration(self.tau_home, self.joints.sst_torque_box, step=self.p.sst_step, rng=self.rng)
        self.state = 'sst'
        self.get_logger().info(f'exploring the SST ({self.sst_target} valid torques)')

    def _sst_step(self):
        if self.counts['sst_valid'] >= self.sst_target:
            self._finish_sst()
            return

        def done(out):
            self.counts['settles'] += 1
            if self.state == 'done':        # the fleet's total came in while this settle was out
                return
            if out.settled:
                self.counts['sst_valid'] += 1
                if self.p.learn_from_sst:
                    self._emit(out.tau_applied, out.q, 1.0)
            else:
                self.counts['sst_invalid'] += 1
            self._continue()
        self.arm.sst_step(self.explorer, done, home=lambda: self._reset_home(lambda _: None))

    def _finish_sst(self):
        try:
            self.sst = SST(self.explorer.points)
        except ValueError as exc:
            self.get_logger().error(f'SST estimate failed ({exc}); exploring more')
            self.sst_target += 50
            return
        if self.p.mode == 'goal_babbling' and self.joints.goals is None and not self._choose_goals():
            self.sst_target += 50
            return
        self.pub_sst.publish(wire.SST_TABLE.encode(self.explorer.points, self.n))
        self.get_logger().info(f"SST estimated from {len(self.explorer.points)} torques "
                               f"({self.counts['sst_invalid']} outside)")
        self._start_babbling()

    def _choose_goals(self):
        """Goals among the configurations the arm settled at while exploring (issue 11: no ground truth)."""
        lower, upper = self._joint_limits()
        try:
            goals = choose_goals(np.array(self.explorer.valid_q).reshape(-1, self.n), self.p.n_goals,
                                 lower=lower, upper=upper)
        except ValueError as exc:
            self.get_logger().warning(f'choosing goals: {exc}; exploring 50 more torques')
            return False
        self.joints.goals = goals
        self.counts['goals_chosen'] = len(goals)
        self.get_logger().info(f'{len(goals)} goals chosen among the {len(self.explorer.valid_q)} configurations '
                               'the arm settled at')
        return True

    def _joint_limits(self):
        """The arm's joint limits as far as the babbler knows them (standard options, else lower/upper)."""
        std = getattr(self.arm.backend, 'opt', None)
        if std is not None and std.lower is not None:
            return std.lower, std.upper
        return self.joints.lower, self.joints.upper

    # babbling ----------------------------------------------------------------
    def _start_babbling(self):
        p = self.p
        span = self.sst.span if hasattr(self.sst, 'span') else np.ptp(self.sst.points, axis=0)
        noise = ExploratoryNoise(self.n, scale_b=p.noise_amplitude * span, scale_A=p.noise_slope * span,
                                 delta=p.noise_step, rng=self.rng)
        common = dict(q_home=self.q_home, tau_home=self.tau_home, p_home=p.p_home, noise=noise, sst=self.sst,
                      rng=self.rng, sst_margin=p.sst_margin)
        if p.mode == 'goal_babbling':
            self.scheme = GoalBabbling(self.joints.goals, L=p.L, **common)
            self.pub_goals.publish(wire.GOALS_TABLE.encode(self.joints.goals, self.n))
        else:
            self.scheme = DirectionSampling(epsilon=p.epsilon, lower=self.joints.lower, upper=self.joints.upper,
                                            **common)
        self._update_bcts()
        self.state = 'babble'
        self._learner_started_over()            # changes of a resumed model are not this run's
        self.t_babble = time.monotonic()
        self._samples_at_babble = self.counts['samples']
        self.get_logger().info(f'babbling ({p.mode})')

    def _budget_reached(self):
        """max_samples reached: this babbler's samples, or (scope 'all') the learner's as the replica knows."""
        done = self.counts['samples']
        if self.p.max_samples_scope == 'all':
            done = max(done + self.replica.others, self.replica.learner_samples)
        return bool(self.p.max_samples) and done >= self.p.max_samples

    def _check_shared_budget(self):
        """Scope 'all': done the moment the fleet's total is in, in the SST exploration too and with a
        settle still out (its outcome is then dropped: the learner has the total, the run ends now)."""
        if self.p.max_samples_scope == 'all' and self.state in ('sst', 'babble') and self._budget_reached():
            self._done()

    def _done(self):
        self.state = 'done'
        self._t_done = time.monotonic()
        if self.scheme is not None:
            self._publish_grown_sst(force=True)
        self.get_logger().info(f"done: {self.counts['samples']} samples"
                               + (f' ({self.replica.others} of other sources)' if self.replica.others else ''))
        self._flush_samples(force=True)    # the last samples before the 'done' that ends a run (learn stops then)
        self._publish_diagnostics()

    def _babble_step(self):
        if self._budget_reached():
            self._done()
            return
        if self._learner_started_over():
            self.counts['change_homes'] += 1    # Alg. 1 from home again, as the learner learns from scratch
            self._reset_home(lambda back: self.scheme.reset(back.q))
            return
        q_star = self.scheme.next_target()
        self._on_estimate(self.replica.predict(q_star))      # Ĝ updated with every sample so far (l. 13)

    def _learner_started_over(self):
        """The replica's learner detected a change and re-learns from scratch (``restarts_on_change``, the
        LLM; the replica runs the learner's code on the same samples): once per change."""
        model = self.replica.core.model if self.replica.ready else None
        seen, self._changes_seen = self._changes_seen, getattr(model, 'changes_detected', 0)
        return bool(getattr(model, 'restarts_on_change', False)) and self._changes_seen > seen

    def _on_estimate(self, tau_hat):
        tau_plus, moved = self.scheme.command(tau_hat)
        self.counts['moved_to_sst'] += int(moved)
        self._settle(tau_plus, self._on_outcome)

    def _on_outcome(self, out):
        if self.state == 'done':            # the fleet's total came in while this settle was out
            return
        sample = self.scheme.observe(out.q, out.status)
        self._publish_grown_sst()
        if out.status == 'joint_limit':
            self.counts['joint_limit'] += 1
            self._reset_home(lambda back: self.scheme.reset(back.q))    # babbling restarts from home
            return
        if not out.settled:
            # not still within the arm's settle time: the sample is dropped, babbling goes on from here
            self.counts['timeouts'] += 1
            self.scheme.reset(out.q)
            return
        if sample is not None:
            self._emit(out.tau_applied, sample[1], sample[2])

    def _publish_grown_sst(self, force=False):
        """sst_margin: republish the grown SST estimate's torques on isl/sst (latched; at most
        once a second, and at the end), so the learner stores it and a resumed run starts from it."""
        grown = self.scheme.counters['sst_grown']
        now = time.monotonic()
        if grown == self._sst_grown_published or (not force and now - self._t_sst_published < 1.0):
            return
        self._sst_grown_published, self._t_sst_published = grown, now
        self.pub_sst.publish(wire.SST_TABLE.encode(self.scheme.sst.points, self.n))

    def _emit(self, tau, q, w):
        """A sample (Alg. 1 l. 20): the replica learns it now, the learner once it is sent (_flush_samples)."""
        self.seq += 1
        self.counts['samples'] += 1
        rows = wire.SAMPLE.pack(self.n, source=self.source, seq=self.seq, w=w, tau=tau, q=q)
        self.replica.learn(rows)
        if not self._unsent:
            self._t_unsent = time.monotonic()
        self._unsent.append(rows)

    def _flush_samples(self, force=False):
        """The samples learned since the last message, in one message once the next request is out: when
        seq is a multiple of samples_per_message, the oldest waited samples_max_delay, or ``force``."""
        if not self._unsent:
            return
        if not (force or self.seq % self._per_message == 0
                or time.monotonic() - self._t_unsent >= self.p.samples_max_delay):
            return
        rows = self._unsent[0] if len(self._unsent) == 1 else np.vstack(self._unsent)
        self._unsent = []
        self.pub_samples.publish(wire.SAMPLE.encode(rows, self.n))

    def before_teardown(self):
        """Stopping: the samples still waiting for their message go out (isl_ros.ros.runtime.Runtime.close)."""
        self._flush_samples(force=True)

    # ------------------------------------------------------------ diagnostics
    def _replica_status(self):
        r = self.replica
        return {'replica_samples': r.samples_applied, 'replica_models': r.models, 'replica_syncs': r.syncs,
                'replica_checks': r.checks, 'replica_max_diff': r.max_diff, 'replica_others': r.others,
                'replica_buffered': len(r.buffer), 'replica_models_rejected': self.model_follower.rejected}

    def _publish_diagnostics(self):
        if self.state == 'error':
            level, message = ERROR, f'error: {self.reason}'
        elif self.arm.waiting:
            level, message = WARN, f'{self.state}: {self.arm.waiting}'
        else:
            level, message = (OK if not self.rejects.total else WARN), self.state
        if self.t_babble is None:
            elapsed, done = time.monotonic() - self.t_start, self.counts['samples']
        else:
            end = self._t_done or time.monotonic()
            elapsed, done = end - self.t_babble, self.counts['samples'] - self._samples_at_babble
        arm = self.arm.counters
        kv = dict(self.counts)
        kv.update({'state': self.state, 'reason': self.reason, 'mode': self.p.mode, 'max_samples': self.p.max_samples,
                   'max_samples_scope': self.p.max_samples_scope,
                   'samples_per_s': round(done / max(elapsed, 1e-9), 1),
                   'resent': arm['resends'], 'arm_requests': arm['requests'],
                   'robot_time_s': round(arm['robot_time_s'], 3), 'arm_clock': self.arm.clock,
                   'arm_settle_rows': arm['settle_rows'],
                   'arm_reset_rows': arm['reset_rows'], 'robot_time_settles_s': round(arm['settle_s'], 3),
                   'robot_time_homing_s': round(arm['reset_s'], 3), 'interface': self.p.interface,
                   **self.rejects.values(), 'waiting': self.arm.waiting, 'arm_silences': arm['arm_silences'],
                   'bcts_order': self.bcts.order if self.bcts is not None else 0,
                   **{k: getattr(self.scheme, 'counters', {}).get(k, 0)
                      for k in ('projected', 'beyond_sst', 'sst_grown')},
                   'bcts_reference': (np.round(self.bcts.reference, 6).tolist() if self.bcts is not None else ''),
                   **self._replica_status()})
        self.pub_diag.publish(status_array(self, 'isl_ros/babbler', level, message, kv, hardware_id='arm'))


NODE_CLASS = BabblerNode


def main(args=None):
    return run_node(BabblerNode, args)


if __name__ == '__main__':
    raise SystemExit(main())
