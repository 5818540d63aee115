"""``learn``'s monitor: the evaluation side of a live run (progress, the learning curve, the sample log).

It may use ground truth (the :class:`isl_ros.evaluation.Evaluator` scores the learner's
answers for the learning curve); the nodes never do.  It listens to what any ROS tool could
(samples, the SST, relations, goals, diagnostics, joint-state stamps) and asks the learner for
Ĝ at the targets.  It never commands the arm.  With ``interface='standard'`` it touches no
``arm/*`` topic; without an evaluator (an external arm: no ground truth) each learning-curve
point is the torque residual of Ĝ on the latest samples (``RESIDUAL_SAMPLES``), the task errors
are measured through the arm at the end.
"""
import time

import numpy as np
from diagnostic_msgs.msg import DiagnosticArray
from std_msgs.msg import Float64MultiArray

from isl_ros import wire
from isl_ros.progress import Progress
from isl_ros.metrics import rmse
from isl_ros.ros.graph import published_by, subscribed_by
from isl_ros.wire import BadMessage

RESIDUAL_SAMPLES = 50       # an external arm's curve point: Ĝ against the torques of the latest samples


class ArmSeen:
    """The simulated arm is up: the node ``arm`` subscribes ``arm/settle_request`` and publishes
    ``arm/settled``.  Judged on the graph: the monitor sends the arm nothing, and an ArmClient here
    would also receive every reply to the babbler's settle requests: one reader more for the arm's
    reply on every sample, and work for this process (BENCHMARKS.md, the one-way flow)."""

    def __init__(self, node, arm_node='arm'):
        self.node, self.arm_node = node, arm_node

    def ready(self):
        return (subscribed_by(self.node, wire.ARM_SETTLE_REQUEST, self.arm_node)
                and published_by(self.node, wire.ARM_SETTLED, self.arm_node))


class Monitor:
    """Evaluation-side observer: progress, the learning curve, the sample log."""

    def __init__(self, node, evaluator, targets, n, eval_every, budget, quiet, interface='sim', arm_node='arm'):
        self.node, self.ev, self.targets, self.n = node, evaluator, targets, n
        self.interface, self.arm_node = interface, arm_node
        self.eval_every, self.budget, self.quiet = eval_every, budget, quiet
        # a bar on a terminal; plain lines every 10 s in a log or with --quiet (isl_ros.progress)
        self.bar = Progress(total=budget or None, desc='learn', unit='samples', quiet=quiet)
        self.data = None                 # learn --record/--view (isl_ros.tools.data_hooks.RunData)
        self.payload_for = None          # learn --payload-change: count -> the payload its samples had
        self.samples = []            # rows (seq, w, tau, q) of the babbler's samples, in arrival order
        self.last = (-1, -1)         # (source, seq) of the latest sample
        self.sst_points = None
        self.curve = []
        self.babbler = {}
        self.learner = {}
        self.next_eval = eval_every
        self.pending_eval = None
        self.t0 = time.monotonic()
        self.t_first_sample = self.t_last_sample = None    # wall s after t0 (samples per wall second)
        self.arm_rtf = []            # the arms' real_time_factor_achieved, each second (their diagnostics)
        self.last_print = 0.0
        self.pub_req = node.create_publisher(Float64MultiArray, wire.PREDICT_REQUEST, wire.RELIABLE)
        node.create_subscription(Float64MultiArray, wire.SAMPLES, self._on_samples, wire.RELIABLE)
        node.create_subscription(Float64MultiArray, wire.PREDICT_REPLY, self._on_reply, wire.RELIABLE)
        node.create_subscription(Float64MultiArray, wire.SST, self._on_sst, wire.LATCHED)
        node.create_subscription(DiagnosticArray, wire.DIAGNOSTICS, self._on_diag, 50)
        node.create_subscription(Float64MultiArray, wire.PRIMARY_RELATIONS, self._on_relations, wire.LATCHED)
        node.create_subscription(Float64MultiArray, wire.GOALS, self._on_goals, wire.LATCHED)
        self.relation_rows = None
        self.goals = None            # the babbler's goals (isl/goals)
        self.on_goals = None         # callback(goals) when they arrive
        self.discovery = {}
        # the simulator's accelerator: sends nothing, sees the arm come up
        self.arm = ArmSeen(node) if interface == 'sim' else None
        node.create_timer(0.5, self._progress)

    def learner_ready(self):
        """The learner answers predictions: it subscribes the requests and publishes the replies."""
        return (subscribed_by(self.node, wire.PREDICT_REQUEST, 'learner')
                and published_by(self.node, wire.PREDICT_REPLY, 'learner')
                and self.pub_req.get_subscription_count() > 0)

    def arm_ready(self):
        """The arm is up: (sim) it answers the accelerator topics; (standard, judged on the graph: the
        monitor reads no joint state) something publishes joint_states and, for a named arm node, it
        subscribes the effort commands."""
        if self.arm is not None:
            return self.arm.ready()
        node = self.node
        if node.count_publishers(node.resolve_topic_name(wire.JOINT_STATES)) == 0:
            return False
        return not self.arm_node or subscribed_by(node, wire.EFFORT_COMMANDS, self.arm_node)

    @property
    def clock_span(self):
        """Sim seconds the arm's clock advanced from the first joint state a learning node saw to the last
        (their diagnostics' ``arm_clock``), or None."""
        spans = [kv.get('arm_clock', '') for kv in (self.discovery, self.babbler)]
        stamps = [[float(x) for x in s.strip('[]').split(',')] for s in spans if s and s.count(',') == 1]
        return None if not stamps else max(b for _, b in stamps) - min(a for a, _ in stamps)

    def _on_goals(self, msg):
        try:
            goals = wire.GOALS_TABLE.decode(msg, self.n)[0]
        except BadMessage:
            return
        if self.goals is None and self.on_goals is not None:
            self.on_goals(goals)
        self.goals = goals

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
        self.t_last_sample = time.monotonic() - self.t0
        if self.t_first_sample is None:
            self.t_first_sample = self.t_last_sample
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
            elif 'real_time_factor_achieved' in kv:         # an arm's
                self.arm_rtf.append(float(kv['real_time_factor_achieved']))

    def timing(self):
        """metrics.json ``run``: when the first and the last sample arrived (wall s after the monitor
        started) and the real-time factor the arm(s) achieved (median, min over their 1 s reports)."""
        rtf = np.asarray(self.arm_rtf[1:] or self.arm_rtf)          # the first report spans the start-up
        return {'first_sample_wall_s': self.t_first_sample, 'last_sample_wall_s': self.t_last_sample,
                'arm_rtf_achieved': None if not len(rtf) else
                {'median': float(np.median(rtf)), 'min': float(rtf.min()), 'reports': int(len(rtf))}}

    def _eval_points(self):
        """Where a curve point asks Ĝ: the targets, or (no evaluator) the latest samples; None = not yet."""
        if self.ev is None:
            if not self.samples:
                return None
            recent = np.asarray(self.samples[-RESIDUAL_SAMPLES:])
            self._eval_tau = recent[:, 2:2 + self.n]
            return recent[:, 2 + self.n:]
        if self.targets.train_q is None or not len(self.targets.train_q):
            return None                  # training targets = the babbler's goals, not yet received
        return np.vstack([self.targets.train_q, self.targets.test_q])

    def _curve_values(self, Q, tau):
        """(train task RMSE, test task RMSE, torque RMSE) of one curve point."""
        if self.ev is None:
            return float('nan'), float('nan'), rmse(tau, self._eval_tau)
        return self.ev.curve_point(Q, tau, len(self.targets.train_q))

    def _request_eval(self):
        if not subscribed_by(self.node, wire.PREDICT_REQUEST, 'learner'):
            return                       # not discovered yet: _progress asks again
        Q = self._eval_points()
        if Q is None:
            return
        self._eval_q = Q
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
        if self.payload_for is not None and self.ev is not None:     # judged with the payload the arm carried then
            self.ev.set_payload(self.payload_for(count))
        train, test, torque = self._curve_values(self._eval_q, f['tau'])
        self.curve.append([count, train, test, torque,
                           time.monotonic() - self.t0])
        if self.data is not None:        # learn --view: the live view's curve and targets
            self.data.curve_point(*self.curve[-1])
            self.data.targets(f['tau'])
        self.pending_eval = None
        self.next_eval = count + self.eval_every
        if self.babbler.get('state') == 'done' or (self.budget and count >= self.budget):
            self.next_eval = float('inf')

    def final_eval_needed(self):
        return not self.curve or self.curve[-1][0] < len(self.samples)

    def request_final_eval(self):
        """Ask for a curve point of every sample seen (if there is none yet, and none pending)."""
        self.next_eval = len(self.samples)
        if self.pending_eval is None and self.final_eval_needed():
            self._request_eval()

    def _progress(self):
        if self.pending_eval is not None and time.monotonic() - self._eval_sent > 3.0:
            self._eval_sent = time.monotonic()          # a request lost during discovery: send again
            self.pub_req.publish(self._eval_msg)
        elif self.pending_eval is None and len(self.samples) >= self.next_eval:
            self._request_eval()
        self.bar.set(len(self.samples), f"{self.babbler.get('state', 'starting')}, {self._error_text()}")

    def close_progress(self):
        """The last progress line (or the finished bar), with the last curve point."""
        if self.curve:
            self.bar.set(len(self.samples), self._error_text())
        self.bar.close()

    def _error_text(self):
        if not self.curve:
            return 'no estimate yet'
        c = self.curve[-1]
        return f'train {c[1] * 1e3:.3f} mm, test {c[2] * 1e3:.3f} mm, torque {c[3]:.4f} Nm'
