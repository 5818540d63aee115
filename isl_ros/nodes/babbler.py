"""babbler node: modified online Goal Babbling (Alg. 1) or Direction Sampling (Alg. 2).

An event-driven shell around :mod:`isl_ros.goal_babbling` /
:mod:`isl_ros.direction_sampling`: every step is a chain of callbacks

  next target q*  →  /isl/predict_request  →  Ĝ(q*) from the learner
  →  τ+ = Ĝ(q*) + σ(q*, t), moved into the SST (Alg. 1 l. 13-17)
  →  /arm/settle_request  →  settled q+ from the arm (l. 18)
  →  w_dir (Eq. 3)  →  /isl/samples to the learner (l. 20)

Before babbling, the arm is sent home (τ_home, observing q_home) and the SST is
explored by a random walk in torque space (:mod:`isl_ros.sst_exploration`)
unless an SST arrives on the latched ``/isl/sst`` (e.g. from a resumed model).
Topic contracts: ``msgs_doc/learning.md``.
"""
import time

import numpy as np
from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus, KeyValue
from rclpy.node import Node
from sensor_msgs.msg import JointState
from std_msgs.msg import Float64MultiArray

from isl_ros import symmetry as sym
from isl_ros import wire
from isl_ros.direction_sampling import DirectionSampling
from isl_ros.goal_babbling import ExploratoryNoise, GoalBabbling
from isl_ros.ros.diagnostics import RejectCounter
from isl_ros.ros.graph import subscribed_by
from isl_ros.ros.params import declare, require
from isl_ros.ros.runtime import run_node
from isl_ros.sst import SST
from isl_ros.sst_exploration import SSTExploration
from isl_ros.wire import BadMessage


class BabblerNode(Node):
    """Drives the arm through Alg. 1 / Alg. 2 and streams samples to the learner."""

    def __init__(self, **kwargs):
        kwargs.setdefault('node_name', 'babbler')
        super().__init__(**kwargs)
        d = lambda *a, **k: declare(self, *a, **k)  # noqa: E731
        p = self.p = {}
        p['mode'] = d('mode', 'goal_babbling', "'goal_babbling' (Alg. 1, needs goals) or "
                      "'direction_sampling' (Alg. 2, no goals)")
        p['goals'] = d('goals', [0.0], 'Goal configurations Q* (rad), flattened row by row '
                       '(n_goals x n_joints values); required for goal_babbling')
        p['n_joints'] = d('n_joints', 0, 'Number of joints; 0 = from the arm\'s first settled reply')
        p['tau_home'] = d('tau_home', [0.0], 'Torque that holds the home posture (Alg. 1 input); '
                          'one value per joint or one for all. 0 = the arm hangs at rest')
        p['L'] = d('L', 10, 'Intermediate targets per path between goals (Alg. 1 l. 5)')
        p['p_home'] = d('p_home', 0.0001, 'Probability of choosing the home posture as the next target')
        p['noise_amplitude'] = d('noise_amplitude', 0.003, 'Exploratory noise σ(q*, t): stationary std of the '
                                 'random linear map\'s offset, as a fraction of the SST\'s torque range')
        p['noise_slope'] = d('noise_slope', 0.003, 'Exploratory noise: stationary std of the slope (per rad) as '
                             'a fraction of the SST\'s torque range')
        p['noise_step'] = d('noise_step', 0.1, 'Exploratory noise: relative step δ of the variance-preserving '
                            'random walk of its parameters')
        p['epsilon'] = d('epsilon', 0.05, 'Direction Sampling step width ε (rad, Eq. 5)')
        p['lower'] = d('lower', [0.0], 'Direction Sampling: lower joint limits for targets (rad); [0] = -pi')
        p['upper'] = d('upper', [0.0], 'Direction Sampling: upper joint limits for targets (rad); [0] = +pi')
        p['max_samples'] = d('max_samples', 0, 'Stop after this many samples sent to the learner; 0 = never')
        p['sst_samples'] = d('sst_samples', 300, 'Valid torques to collect while exploring the SST')
        p['sst_torque_box'] = d('sst_torque_box', [10.0], 'Exploration box |τ_j| <= box_j (Nm) for the SST '
                                'random walk; one value per joint or one for all')
        p['sst_margin'] = d('sst_margin', 0.0, 'Apply a noisy torque up to this far outside the SST estimate (in '
                            'spans of the estimate) instead of moving it to the nearest vertex, and grow the '
                            'estimate by it if the arm settles; 0 = Alg. 1 l. 15-17 as in the paper')
        p['sst_step'] = d('sst_step', 0.1, 'SST random-walk step as a fraction of the torque box')
        p['learn_from_sst'] = d('learn_from_sst', True, 'Also send the SST exploration\'s settled (τ, q) '
                                'pairs to the learner as samples (weight 1)')
        p['use_latched_sst'] = d('use_latched_sst', True, 'Skip SST exploration if an SST arrives on /isl/sst '
                                 'within sst_wait seconds (resuming)')
        p['sst_wait'] = d('sst_wait', 0.5, 'Seconds to wait for a latched SST before exploring')
        p['reply_timeout'] = d('reply_timeout', 2.0, 'Seconds before an unanswered request is sent again')
        p['seed'] = d('seed', 0, 'Random seed (noise, goal order, exploration)')
        p['learner_node'] = d('learner_node', 'learner', 'Name of the learner node: babbling starts only once it '
                              'subscribes /isl/samples and /isl/predict_request (so no sample is lost at start)')
        p['sample_subscribers'] = d('sample_subscribers', [''], 'Further nodes that must subscribe /isl/samples '
                                    "before babbling starts (e.g. a recorder); [''] = none")
        p['bcts'] = d('bcts', False, 'Restrict exploration to the BCTS (Sec. V-B-1) of the primary relations '
                      'received on /isl/primary_relations: direction_sampling keeps its targets inside it, '
                      'goal_babbling replaces each goal by its representative inside it')
        p['bcts_reference'] = d('bcts_reference', [0.0], 'BCTS = the configurations nearer (in the relations\' '
                                'invariant metric) to this point than any related one (rad); [0] = q_home, '
                                'moved off any fixed point of the relations')
        p['arm_node'] = d('arm_node', 'arm', 'Name of the arm node: babbling starts only once it subscribes '
                          '/arm/settle_request')
        self._validate()

        self.rng = np.random.default_rng(p['seed'])
        self.rejects = RejectCounter(self)
        self.source = wire.source_id(self.get_fully_qualified_name())
        self.pub_settle = self.create_publisher(Float64MultiArray, wire.ARM_SETTLE_REQUEST, wire.RELIABLE)
        self.pub_predict = self.create_publisher(Float64MultiArray, wire.PREDICT_REQUEST, wire.RELIABLE)
        self.pub_samples = self.create_publisher(Float64MultiArray, wire.SAMPLES, wire.RELIABLE)
        self.pub_sst = self.create_publisher(Float64MultiArray, wire.SST, wire.LATCHED)
        self.pub_reset = self.create_publisher(Float64MultiArray, wire.ARM_RESET, wire.RELIABLE)
        self.pub_diag = self.create_publisher(DiagnosticArray, wire.DIAGNOSTICS, wire.STATE)
        self.create_subscription(Float64MultiArray, wire.ARM_SETTLED, self._on_settled, wire.RELIABLE)
        self.create_subscription(Float64MultiArray, wire.PREDICT_REPLY, self._on_reply, wire.RELIABLE)
        self.create_subscription(Float64MultiArray, wire.SST, self._on_sst, wire.LATCHED)
        self.create_subscription(JointState, wire.JOINT_STATES, self._on_joint_states, wire.STATE)
        self.bcts = None
        self._relations = None
        if p['bcts']:
            self.create_subscription(Float64MultiArray, wire.PRIMARY_RELATIONS, self._on_relations, wire.LATCHED)

        self.state = 'wait_graph'
        self.n = p['n_joints'] or None
        self.next_id = wire.BABBLER_IDS
        self.outstanding = None      # (kind, id, message, t_sent, callback)
        self.seq = 0                 # last sample sequence number sent
        self.counts = {'samples': 0, 'settles': 0, 'joint_limit': 0, 'timeouts': 0, 'moved_to_sst': 0,
                       'resent': 0, 'sst_valid': 0, 'sst_invalid': 0, 'homed': 0}
        self.sst = None
        self.scheme = None
        self.q_home = None
        self.t_start = time.monotonic()
        self.t_babble = None
        self._t_done = None
        self._sst_grown_published = 0     # sst_margin: growths already republished on /isl/sst
        self._t_sst_published = 0.0
        self._sst_wait_until = None
        self.create_timer(0.02, self._tick)
        self.create_timer(0.5, self._publish_diagnostics)

    # ------------------------------------------------------------ parameters
    def _validate(self):
        p = self.p
        require(p['mode'] in ('goal_babbling', 'direction_sampling'), 'mode',
                f"must be 'goal_babbling' or 'direction_sampling', got '{p['mode']}'")
        require(p['L'] >= 1, 'L', 'must be >= 1')
        require(0 <= p['p_home'] <= 1, 'p_home', 'must be a probability')
        require(p['max_samples'] >= 0, 'max_samples', 'must be >= 0')
        require(p['sst_samples'] >= 0, 'sst_samples', 'must be >= 0')
        require(p['epsilon'] > 0, 'epsilon', 'must be > 0')
        require(p['reply_timeout'] > 0, 'reply_timeout', 'must be > 0')
        for k in ('noise_amplitude', 'noise_slope', 'noise_step', 'sst_step', 'sst_margin'):
            require(np.isfinite(p[k]) and p[k] >= 0, k, 'must be finite and >= 0')
        for k in ('goals', 'tau_home', 'sst_torque_box', 'lower', 'upper'):
            require(all(np.isfinite(p[k])), k, 'must be finite')
        require(all(b > 0 for b in p['sst_torque_box']), 'sst_torque_box', 'must be > 0')
        if p['mode'] == 'goal_babbling':
            require(len(p['goals']) > 1, 'goals', 'goal_babbling needs goal configurations')
        if p['n_joints']:
            self._check_sizes(p['n_joints'])

    def _per_joint(self, name, n):
        v = np.asarray(self.p[name], dtype=float)
        if v.size == 1:
            return np.full(n, v[0])
        require(v.size == n, name, f'needs 1 or {n} values, got {v.size}')
        return v

    def _check_sizes(self, n):
        if self.p['mode'] == 'goal_babbling':
            require(len(self.p['goals']) % n == 0, 'goals',
                    f'{len(self.p["goals"])} values is not a multiple of {n} joints')
        for k in ('tau_home', 'sst_torque_box'):
            self._per_joint(k, n)

    # ---------------------------------------------------------- request plumbing
    def _send(self, kind, table, pub, callback, **fields):
        rid = self.next_id
        self.next_id += 1
        msg = table.encode(table.pack(self.n, id=rid, **fields), self.n)
        self.outstanding = (kind, rid, msg, time.monotonic(), callback)
        pub.publish(msg)

    def _settle(self, tau, callback):
        self._send('settle', wire.SETTLE_REQ, self.pub_settle, callback, tau=tau)

    def _predict(self, q, callback):
        self._send('predict', wire.PREDICT_REQ, self.pub_predict, callback, source=self.source,
                   after_seq=self.seq, q=q)

    def _take(self, kind, rid):
        if self.outstanding is None or self.outstanding[0] != kind or self.outstanding[1] != rid:
            return None
        cb = self.outstanding[4]
        self.outstanding = None
        return cb

    def _on_settled(self, msg):
        try:
            rows, n = wire.SETTLED_REP.decode(msg, self.n)
            f = wire.SETTLED_REP.unpack(rows, n)
            status = wire.status_name(f['status'][0])
        except BadMessage as exc:
            self.rejects.reject(wire.ARM_SETTLED, str(exc))
            return
        cb = self._take('settle', int(f['id'][0]))
        if cb is None:
            return  # a reply to somebody else's request, or a stale one
        self.counts['settles'] += 1
        cb(status, f['q'][0].copy(), f['tau'][0].copy(), bool(f['clamped'][0]))
        self._continue()

    def _on_reply(self, msg):
        try:
            rows, n = wire.PREDICT_REP.decode(msg, self.n)
        except BadMessage as exc:
            self.rejects.reject(wire.PREDICT_REPLY, str(exc))
            return
        f = wire.PREDICT_REP.unpack(rows, n)
        cb = self._take('predict', int(f['id'][0]))
        if cb is not None:
            cb(f['tau'][0].copy())
            self._continue()

    def _continue(self):
        """Start the next step at once when a chain of callbacks ends (the timer is only a fallback)."""
        if self.outstanding is None:
            self._tick()

    def _on_sst(self, msg):
        if self.sst is not None:
            return
        try:
            self.sst = SST(wire.SST_TABLE.decode(msg, self.n)[0])
            self.get_logger().info(f'using the SST received on {wire.SST}')
        except (BadMessage, ValueError) as exc:
            self.rejects.reject(wire.SST, str(exc))

    def _on_relations(self, msg):
        try:
            rels, _, _ = sym.relations_from_rows(wire.RELATIONS.decode(msg, self.n)[0])
        except (BadMessage, ValueError) as exc:
            self.rejects.reject(wire.PRIMARY_RELATIONS, str(exc))
            return
        self._relations = rels
        self._update_bcts()

    def _update_bcts(self):
        """Build the BCTS once relations and q_home are known; apply it to the running scheme."""
        if self._relations is None or self.q_home is None:
            return
        if not self._relations:
            self.get_logger().warning('bcts: an empty relation set was received; exploring the whole space')
            self.bcts = None
            return
        ref = np.asarray(self.p['bcts_reference'], dtype=float)
        candidates = [ref] if not (ref.size == 1 and ref[0] == 0.0) else \
            [self.q_home + k * 0.05 * np.arange(1, self.n + 1) for k in range(4)]
        for c in candidates:
            try:
                self.bcts = sym.BCTS(self._relations, reference=c)
                break
            except ValueError as exc:
                why = str(exc)
        else:
            self.get_logger().error(f'bcts: no usable reference point ({why}); exploring the whole space')
            self.bcts = None
            return
        self.get_logger().info(f'exploring the BCTS of {len(self._relations)} relations (group order '
                               f'{self.bcts.order}, reference {np.round(self.bcts.reference, 3).tolist()})')
        self._apply_bcts()

    def _apply_bcts(self):
        if self.scheme is None or self.bcts is None:
            return
        if hasattr(self.scheme, 'set_region'):
            self.scheme.set_region(self.bcts.contains, self.bcts.canonical)
        elif hasattr(self.scheme, 'set_goals'):
            goals = self.bcts.canonical(self.scheme.goals)
            keep = [g for i, g in enumerate(goals) if not any(np.allclose(g, h, atol=1e-6) for h in goals[:i])]
            self.scheme.set_goals(np.array(keep))
            self.get_logger().info(f'bcts: {len(self.scheme.goals)} goals, each its representative in the BCTS')

    # ----------------------------------------------------------- state machine
    def _tick(self):
        if self.outstanding is not None:
            kind, rid, msg, t0, cb = self.outstanding
            if time.monotonic() - t0 > self.p['reply_timeout']:
                self.counts['resent'] += 1
                self.get_logger().warning(f'no reply to {kind} request {rid}; sending it again',
                                          throttle_duration_sec=2.0)
                self.outstanding = (kind, rid, msg, time.monotonic(), cb)
                {'settle': self.pub_settle, 'predict': self.pub_predict, 'reset': self.pub_reset}[kind].publish(msg)
            return
        if self.state == 'wait_graph':
            sample_readers = [self.p['learner_node']] + [x for x in self.p['sample_subscribers'] if x]
            # the graph shows a subscription before its reader is matched to our writer (across
            # processes, up to seconds): wait for both, or the first samples are lost to that reader
            if self.n and subscribed_by(self, wire.ARM_SETTLE_REQUEST, self.p['arm_node']) \
                    and subscribed_by(self, wire.PREDICT_REQUEST, self.p['learner_node']) \
                    and all(subscribed_by(self, wire.SAMPLES, name) for name in sample_readers) \
                    and self.pub_settle.get_subscription_count() >= 1 \
                    and self.pub_predict.get_subscription_count() >= 1 \
                    and self.pub_samples.get_subscription_count() >= len(sample_readers):
                self.state = 'home'
                self.tau_home = self._per_joint('tau_home', self.n)
                self._go_home(self._after_first_home)
        elif self.state == 'wait_sst':
            if self.sst is not None:
                self._start_babbling()
            elif time.monotonic() > self._sst_wait_until:
                self._start_sst()
        elif self.state == 'error':
            return
        elif self.state == 'sst':
            self._sst_step()
        elif self.state == 'babble':
            self._babble_step()

    def _on_joint_states(self, msg):
        if self.n is None and len(msg.position):
            self.n = len(msg.position)
            try:
                self._check_sizes(self.n)
            except ValueError as exc:
                self.get_logger().error(f'{exc}: the babbler stays idle')
                self.state = 'error'
            return
        if self.outstanding is not None and self.outstanding[0] == 'reset' and len(msg.position) == self.n:
            q = np.asarray(msg.position)
            if np.allclose(q, self.q_home, atol=1e-9) and np.allclose(msg.velocity or 0.0, 0.0, atol=1e-9):
                cb = self._take('reset', 0)
                cb('settled', q, self.tau_home, False)
                self._continue()

    def _reset_home(self, then):
        """Go home after a joint-limit hit: the arm is put back at q_home at rest (/arm/reset).

        Physically, τ_home cannot always bring the arm home from a limit (a 2R
        resting against q1 = ±π would have to swing up through the top), so the
        babbler asks the arm node to move it home -- the simulated counterpart of
        a position-controlled homing routine.  Done when /joint_states shows
        q_home at zero velocity.
        """
        msg = Float64MultiArray(data=[float(v) for v in self.q_home])
        self.outstanding = ('reset', 0, msg, time.monotonic(), then)
        self.counts['homed'] += 1
        self.pub_reset.publish(msg)

    def _go_home(self, then):
        self._settle(self.tau_home, then)

    def _retry_first_home(self):
        """One-shot: half a second after the reset (a different topic, so give the arm time to take it)."""
        self.destroy_timer(self._retry_timer)
        self._go_home(self._after_first_home)

    def _after_first_home(self, status, q, tau, clamped):
        if status == 'joint_limit':
            # the arm rests against a limit (left there by an earlier client): from there tau_home
            # cannot bring it back, so ask the arm to reset to its own home, then settle again
            self.get_logger().error('tau_home ran the arm into a joint limit; resetting the arm to its home '
                                    'and settling again', throttle_duration_sec=2.0)
            self.counts['homed'] += 1
            self.pub_reset.publish(Float64MultiArray())
            self._retry_timer = self.create_timer(0.5, self._retry_first_home)
            return
        if status != 'settled':
            self.get_logger().error(f'tau_home does not hold the arm still ({status}); retrying',
                                    throttle_duration_sec=2.0)
            self._go_home(self._after_first_home)
            return
        self.q_home = q
        self.get_logger().info(f'home posture q_home = {np.round(q, 4).tolist()}')
        if self.p['use_latched_sst']:
            self.state = 'wait_sst'
            self._sst_wait_until = time.monotonic() + self.p['sst_wait']
        else:
            self._start_sst()

    # SST exploration ---------------------------------------------------------
    def _start_sst(self):
        self.explorer = SSTExploration(self.tau_home, self._per_joint('sst_torque_box', self.n),
                                       step=self.p['sst_step'], rng=self.rng)
        self.state = 'sst'
        self.get_logger().info(f"exploring the SST ({self.p['sst_samples']} valid torques)")

    def _sst_step(self):
        if self.counts['sst_valid'] >= self.p['sst_samples']:
            self._finish_sst()
            return
        tau = self.explorer.next_torque()

        def done(status, q, tau_applied, clamped):
            home = self.explorer.observe(tau_applied, status, q)
            if status == 'settled':
                self.counts['sst_valid'] += 1
                if self.p['learn_from_sst']:
                    self._emit(tau_applied, q, 1.0)
            else:
                self.counts['sst_invalid'] += 1
            if home:
                self._reset_home(lambda *a: None)
        self._settle(tau, done)

    def _finish_sst(self):
        try:
            self.sst = SST(self.explorer.points)
        except ValueError as exc:
            self.get_logger().error(f'SST estimate failed ({exc}); exploring more')
            self.p['sst_samples'] += 50
            return
        self.pub_sst.publish(wire.SST_TABLE.encode(self.explorer.points, self.n))
        self.get_logger().info(f"SST estimated from {len(self.explorer.points)} torques "
                               f"({self.counts['sst_invalid']} outside)")
        self._start_babbling()

    # babbling ----------------------------------------------------------------
    def _start_babbling(self):
        span = self.sst.span if hasattr(self.sst, 'span') else np.ptp(self.sst.points, axis=0)
        noise = ExploratoryNoise(self.n, scale_b=self.p['noise_amplitude'] * span,
                                 scale_A=self.p['noise_slope'] * span, delta=self.p['noise_step'], rng=self.rng)
        if self.p['mode'] == 'goal_babbling':
            goals = np.asarray(self.p['goals'], dtype=float).reshape(-1, self.n)
            self.scheme = GoalBabbling(goals, q_home=self.q_home, tau_home=self.tau_home, L=self.p['L'],
                                       p_home=self.p['p_home'], noise=noise, sst=self.sst, rng=self.rng,
                                       sst_margin=self.p['sst_margin'])
        else:
            lower = self._limits('lower', -np.pi)
            upper = self._limits('upper', np.pi)
            self.scheme = DirectionSampling(q_home=self.q_home, tau_home=self.tau_home,
                                            epsilon=self.p['epsilon'], lower=lower, upper=upper,
                                            p_home=self.p['p_home'], noise=noise, sst=self.sst, rng=self.rng,
                                       sst_margin=self.p['sst_margin'])
        self._update_bcts()
        self.state = 'babble'
        self.t_babble = time.monotonic()
        self._samples_at_babble = self.counts['samples']
        self.get_logger().info(f"babbling ({self.p['mode']})")

    def _limits(self, name, default):
        v = np.asarray(self.p[name], dtype=float)
        if v.size == 1 and v[0] == 0.0:
            return np.full(self.n, default)
        return self._per_joint(name, self.n)

    def _babble_step(self):
        if self.p['max_samples'] and self.counts['samples'] >= self.p['max_samples']:
            if self.state != 'done':
                self.state = 'done'
                self._t_done = time.monotonic()
                self._publish_grown_sst(force=True)
                self.get_logger().info(f"done: {self.counts['samples']} samples")
                self._publish_diagnostics()
            return
        q_star = self.scheme.next_target()
        self._predict(q_star, self._on_estimate)

    def _on_estimate(self, tau_hat):
        tau_plus, moved = self.scheme.command(tau_hat)
        self.counts['moved_to_sst'] += int(moved)
        self._settle(tau_plus, self._on_outcome)

    def _on_outcome(self, status, q_plus, tau_applied, clamped):
        sample = self.scheme.observe(q_plus, status)
        self._publish_grown_sst()
        if status == 'joint_limit':
            self.counts['joint_limit'] += 1
            self._reset_home(self._after_home)
            return
        if status != 'settled':
            # not still within settle_max_time: the sample is dropped, babbling goes on from here
            self.counts['timeouts'] += 1
            self.scheme.reset(q_plus)
            return
        if sample is not None:
            tau_plus, q, w = sample
            self._emit(tau_applied, q, w)

    def _publish_grown_sst(self, force=False):
        """sst_margin: republish the grown SST estimate's torques on /isl/sst (latched; at most
        once a second, and at the end), so the learner stores it and a resumed run starts from it."""
        grown = self.scheme.counters['sst_grown']
        now = time.monotonic()
        if grown == self._sst_grown_published or (not force and now - self._t_sst_published < 1.0):
            return
        self._sst_grown_published, self._t_sst_published = grown, now
        self.pub_sst.publish(wire.SST_TABLE.encode(self.scheme.sst.points, self.n))

    def _after_home(self, status, q, tau, clamped):
        """Back home physically (τ_home) after a dropped sample: babbling restarts from there."""
        self.scheme.reset(q)

    def _emit(self, tau, q, w):
        self.seq += 1
        self.counts['samples'] += 1
        rows = wire.SAMPLE.pack(self.n, source=self.source, seq=self.seq, w=w, tau=tau, q=q)
        self.pub_samples.publish(wire.SAMPLE.encode(rows, self.n))

    # ------------------------------------------------------------ diagnostics
    def _publish_diagnostics(self):
        st = DiagnosticStatus(name='isl_ros/babbler', hardware_id='arm')
        st.level = DiagnosticStatus.OK if not self.rejects.total else DiagnosticStatus.WARN
        st.message = self.state
        if self.t_babble is None:
            elapsed, done = time.monotonic() - self.t_start, self.counts['samples']
        else:
            end = self._t_done or time.monotonic()
            elapsed, done = end - self.t_babble, self.counts['samples'] - self._samples_at_babble
        kv = dict(self.counts)
        kv.update({'state': self.state, 'mode': self.p['mode'], 'max_samples': self.p['max_samples'],
                   'samples_per_s': round(done / max(elapsed, 1e-9), 1),
                   'rejected': self.rejects.total, 'bcts_order': self.bcts.order if self.bcts is not None else 0,
                   **{k: getattr(self.scheme, 'counters', {}).get(k, 0)
                      for k in ('projected', 'beyond_sst', 'sst_grown')},
                   'bcts_reference': (np.round(self.bcts.reference, 6).tolist() if self.bcts is not None else '')})
        st.values = [KeyValue(key=k, value=str(v)) for k, v in kv.items()]
        arr = DiagnosticArray(status=[st])
        arr.header.stamp = self.get_clock().now().to_msg()
        self.pub_diag.publish(arr)


NODE_CLASS = BabblerNode


def main(args=None):
    return run_node(BabblerNode, args)


if __name__ == '__main__':
    raise SystemExit(main())
