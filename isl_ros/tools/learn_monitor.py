"""``learn``'s monitor: the evaluation side of a live run (progress, the learning curve, the sample log).

It may use ground truth (the :class:`isl_ros.evaluation.Evaluator` scores the learner's
answers for the learning curve); the nodes never do.  It listens to what any ROS tool could
(samples, the SST, relations, diagnostics) and asks the learner for Ĝ at the targets.
"""
import time

import numpy as np
from diagnostic_msgs.msg import DiagnosticArray
from std_msgs.msg import Float64MultiArray

from isl_ros import wire
from isl_ros.ros.arm_client import ArmClient
from isl_ros.ros.graph import published_by, subscribed_by
from isl_ros.wire import BadMessage


class Monitor:
    """Evaluation-side observer: progress, the learning curve, the sample log."""

    def __init__(self, node, evaluator, targets, n, eval_every, budget, quiet):
        self.node, self.ev, self.targets, self.n = node, evaluator, targets, n
        self.eval_every, self.budget, self.quiet = eval_every, budget, quiet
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
        if self.payload_for is not None:         # judged with the payload the arm carried then
            self.ev.set_payload(self.payload_for(count))
        train, test, torque = self.ev.curve_point(Q, f['tau'], k)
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
