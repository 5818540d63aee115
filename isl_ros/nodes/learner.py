"""learner node: owns the inverse statics estimate Ĝ (configuration → torque).

Thin shell around :mod:`isl_ros.learners`: it consumes samples (τ+, q+, w)
from the babbler (Alg. 1 l. 20), answers requests for Ĝ(q*) (Alg. 1 l. 13),
publishes the live estimate for the arm's current configuration on
``learned_torque`` and checkpoints the model atomically so that learning
resumes after a restart.  Topic contracts: ``msgs_doc/learning.md``.
"""
import os
import time

import numpy as np
from diagnostic_msgs.msg import DiagnosticArray
from rclpy.node import Node
from sensor_msgs.msg import JointState
from std_msgs.msg import Float64MultiArray

from isl_ros import wire
from isl_ros.learners import change, load_learner, make_learner
from isl_ros.learners.llm import LOCAL_FITS, ONLINE_DEFAULTS as LLM
from isl_ros.learners.trig import relation_subspaces
from isl_ros.ros.model_stream import ModelPublisher
from isl_ros.ros.diagnostics import ERROR, OK, WARN, RejectCounter, status_array
from isl_ros.ros.params import Param, ParameterError, declare_params, per_joint
from isl_ros.ros.runtime import run_node
from isl_ros.symmetry import augment_batch, relations_from_rows
from isl_ros.wire import BadMessage

LLM_HYPER = ('radius', 'learning_rate', 'max_prototypes', 'matrix_rate', 'rate_decay', 'local_fit', 'rls_prior',
             'forgetting')
PARAMS = (
    Param('learner', 'llm', "regressor: 'llm' (Local Linear Map, online Goal Babbling) or 'trig' (recursive "
          'least squares over the products of {1, cos q_j, sin q_j})', choices=('llm', 'trig')),
    Param('n_joints', 0, 'number of joints; 0 = from the first sample or joint_states', range=(0, 64)),
    Param('joint_names', [''], "joint names the model is for (checked against a loaded model); [''] = from "
          'joint_states', kind='strs'),
    Param('robot', '', 'robot name stored with the model (checked on load)'),
    Param('task', '', 'task (Table 1 row) stored with the model, for evaluate'),
    Param('tau_home', [0.0], 'initial estimate Ĝ(q) = tau_home for every q (Alg. 1 l. 2)', per_joint=True),
    Param('radius', LLM['radius'], 'LLM: insert a prototype when an input is farther than this [rad]', positive=True),
    Param('sigma', 0.0, 'LLM: Gaussian activation width [rad]; 0 = radius/2', range=(0, None)),
    Param('learning_rate', LLM['learning_rate'], 'LLM: gradient step size of the weighted update (Eq. 4)',
          range=(0, 1), positive=True),
    Param('matrix_rate', LLM['matrix_rate'], 'LLM: step of the local linear maps relative to the offsets, in '
          'units of 1/sigma^2 (0 = plain gradient)', range=(0, None)),
    Param('rate_decay', LLM['rate_decay'], 'LLM: per-prototype rate eta/(1 + activity/rate_decay); 0 = constant',
          range=(0, None)),
    Param('max_prototypes', LLM['max_prototypes'], 'LLM: maximum number of prototypes', positive=True),
    Param('local_fit', 'gradient', "LLM: 'gradient' (the paper's Eq. 4 step) or 'rls' (exact weighted "
          'least-squares fit of each local linear model, by recursive least squares)', choices=LOCAL_FITS),
    Param('rls_prior', 100.0, "LLM with local_fit 'rls': initial P of each prototype (larger = weaker pull "
          'towards its value at insertion)', positive=True),
    Param('forgetting', 1.0, "RLS forgetting factor (trig, and the LLM with local_fit 'rls'); 1 = none",
          range=(0, 1), positive=True),
    # -- forgetting and change detection (isl_ros.learners.change; msgs_doc/learning.md "Forgetting") --
    Param('forgetting_floor', change.DEFAULT_FLOOR, 'trig: the information forgetting leaves in every direction '
          'and a detected change resets to, around the current estimate', positive=True),
    Param('change_detection', True, "detect a change of the arm (a payload) from the a priori residuals of new "
          "samples and re-learn at once (trig, and the LLM with local_fit 'rls'; the gradient LLM forgets by its "
          'rate)'),
    Param('change_threshold', change.DEFAULT_THRESHOLD, 'change detection: a normalised residual above this [Nm] '
          '(and above change_sigmas times its running noise level) is suspicious', positive=True),
    Param('change_sigmas', change.DEFAULT_SIGMAS, 'change detection: times the running noise level of the '
          'normalised residuals', range=(0, None)),
    Param('change_confirm', change.DEFAULT_CONFIRM, 'change detection: this many suspicious samples in a row are '
          'a change', range=(1, 1000)),
    Param('model_path', '', "file the model is loaded from at start (if it exists) and checkpointed to; '' = "
          'no persistence'),
    Param('checkpoint_period', 5.0, 'seconds (wall clock) between atomic checkpoints; 0 = only on shutdown',
          range=(0, None)),
    Param('model_period', 1.0, 'seconds (wall clock) between publications of the model on isl/model while it '
          'changes and someone listens (and on every checkpoint); 0 = on checkpoints only', range=(0, None)),
    Param('state_rate', 50.0, 'max rate (Hz, wall clock) of learned_torque, one per joint_states received',
          positive=True),
    Param('request_timeout', 0.5, 'seconds a prediction request waits for the sample it names before it is '
          'answered anyway (and counted)', range=(0, None)),
    Param('use_relations', True, 'use the primary relations that arrive on isl/primary_relations (how: '
          'relation_mode)'),
    Param('relation_mode', 'augment', "'augment': each sample also teaches its related configurations (n_sym "
          "samples, Sec. IV-B; any learner); 'basis' (trig only): the relations constrain the coefficients, so "
          'fewer of them remain to learn (exact relations only; the samples already learned are kept)',
          choices=('augment', 'basis')),
    Param('relation_tolerance', 0.05, "relation_mode 'basis': reject a relation that raises the weighted RMS "
          'residual of the samples learned so far by more than this [Nm]', positive=True),
)


class LearnerNode(Node):
    """Online learner of Ĝ; see ``msgs_doc/learning.md`` for its topics."""

    def __init__(self, **kwargs):
        kwargs.setdefault('node_name', 'learner')
        super().__init__(**kwargs)
        self.p = cfg = declare_params(self, PARAMS)
        if cfg.relation_mode == 'basis' and cfg.learner != 'trig':
            raise ParameterError("parameter 'relation_mode': 'basis' needs learner 'trig' (the LLM has no fixed "
                                 'basis to shrink)')
        if cfg.n_joints:
            per_joint(cfg.tau_home, cfg.n_joints, 'tau_home')
        self.rejects = RejectCounter(self)
        self.model = None
        self.n = None
        self.error = ''                # a per-joint size that fits no joint count: the node idles
        self.joint_names = list(cfg.joint_names)
        self.samples_received = self.samples_applied = self.augmented_samples = 0
        self.sources = {}              # sample source id -> {'last_seq', 'gaps', 'restarts'}
        self.pending = []              # prediction requests waiting for a sample
        self.late_replies = 0
        self.sst_rows = None
        self.relations = []
        self.relations_obj, self.lower, self.upper = [], None, None
        self.basis_relations = []      # relation_mode 'basis': the relations the coefficients obey
        self.relations_rejected = 0
        self.load_error = ''
        self._last_state_pub = 0.0
        self._dirty = False
        self._try_resume()
        if self.model is None and cfg.n_joints > 0:
            self._create_model(cfg.n_joints)
        self._create_topics()
        if self.sst_rows is not None:
            self.pub_sst.publish(wire.SST_TABLE.encode(self.sst_rows))
        resumed = f'resumed {self.samples_applied} samples from {cfg.model_path}' if self.samples_applied else ''
        self.get_logger().info(f'learner ready: kind={cfg.learner} {resumed or "from scratch"}')

    def _create_topics(self):
        self.pub_reply = self.create_publisher(Float64MultiArray, wire.PREDICT_REPLY, wire.RELIABLE)
        self.pub_learned = self.create_publisher(JointState, wire.LEARNED_TORQUE, wire.STATE)
        self.pub_diag = self.create_publisher(DiagnosticArray, wire.DIAGNOSTICS, wire.STATE)
        self.pub_sst = self.create_publisher(Float64MultiArray, wire.SST, wire.LATCHED)
        self.model_pub = ModelPublisher(self, self.p.model_period,       # the model on isl/model (wire.LEARNED_MODEL)
                                        lambda: None if self.model is None else (self.model, self._meta()))
        self.create_subscription(Float64MultiArray, wire.SAMPLES, self._on_samples, wire.RELIABLE)
        self.create_subscription(Float64MultiArray, wire.PREDICT_REQUEST, self._on_request, wire.RELIABLE)
        self.create_subscription(JointState, wire.JOINT_STATES, self._on_joint_states, wire.STATE)
        self.create_subscription(Float64MultiArray, wire.SST, self._on_sst, wire.LATCHED)
        self.create_subscription(Float64MultiArray, wire.PRIMARY_RELATIONS, self._on_relations, wire.LATCHED)
        self.create_timer(0.05, self._check_pending)
        self.create_timer(1.0, self._publish_diagnostics)
        if self.p.checkpoint_period > 0 and self.p.model_path:
            self.create_timer(self.p.checkpoint_period, self.checkpoint)

    # ---------------------------------------------------------------- model
    def _create_model(self, n):
        """A fresh model for n joints; a tau_home that fits neither 1 nor n puts the node in error."""
        try:
            tau_home = per_joint(self.p.tau_home, n, 'tau_home')
        except ParameterError as exc:
            self.error = str(exc)
            self.get_logger().error(f'{exc}: the learner stays idle')
            return False
        if self.p.learner == 'llm':
            hyper = {k: self.p[k] for k in LLM_HYPER}
            self.model = make_learner('llm', n, sigma=self.p.sigma or self.p.radius / 2, tau_home=tau_home, **hyper,
                                      **change.adaptation_hyper('llm', self.p))
        else:
            self.model = make_learner('trig', n, tau_home=tau_home, **change.adaptation_hyper('trig', self.p))
        self.n = n
        if self.relations_obj:
            self._apply_relations()
        return True

    def _try_resume(self):
        path = self.p.model_path
        if not path or not os.path.exists(path):
            return
        try:
            model = load_learner(path)
            meta = dict(getattr(model, 'meta', {}) or {})
            names = meta.get('joint_names') or []
            if self.p.robot and meta.get('robot') and meta['robot'] != self.p.robot:
                raise ValueError(f"model is for robot '{meta['robot']}', this learner is for '{self.p.robot}'")
            if self.joint_names and names and list(names) != self.joint_names:
                raise ValueError(f'model is for joints {names}, this learner is for {self.joint_names}')
        except (ValueError, OSError, KeyError) as exc:
            bad = f'{path}.rejected-{int(time.time())}'
            os.replace(path, bad)
            self.load_error = str(exc)
            self.get_logger().error(f"cannot resume from model_path '{path}': {exc}; "
                                    f'moved it to {bad} (nothing deleted) and starting from scratch')
            return
        self.model = model
        self.n = int(meta.get('n_joints', len(names) or 0)) or self._infer_n(model)
        self.joint_names = list(names) or self.joint_names
        self.samples_applied = int(meta.get('samples_applied', 0))
        self.sources = {int(k): dict(v) for k, v in (meta.get('sources') or {}).items()}
        if meta.get('sst') is not None:
            self.sst_rows = np.asarray(meta['sst'], dtype=float)
        if meta.get('relations'):
            try:
                rels, lo, hi = relations_from_rows(np.asarray(meta['relations'], dtype=float))
                self.relations = list(meta['relations'])
                self.relations_obj, self.lower, self.upper = rels, lo, hi
            except ValueError as exc:
                self.get_logger().error(f'relations stored in the model are unusable ({exc}); ignoring them')
            else:
                self._apply_relations()

    @staticmethod
    def _infer_n(model):
        return int(getattr(model, 'n_joints', 0))

    def _meta(self):
        return {'robot': self.p.robot, 'task': self.p.task, 'joint_names': self.joint_names, 'n_joints': self.n,
                'samples_applied': self.samples_applied,
                'sources': {str(k): v for k, v in self.sources.items()},
                'learner': self.p.learner,
                'sst': None if self.sst_rows is None else self.sst_rows.tolist(),
                'relations': [r for r in self.relations]}

    def checkpoint(self):
        """Write the model atomically to ``model_path`` (if set and changed)."""
        if self.model is None or not self.p.model_path or not self._dirty:
            return False
        self.model.save(self.p.model_path, meta=self._meta())
        self.model_pub.publish_file(self.p.model_path)        # the model on isl/model (wire.LEARNED_MODEL)
        self._dirty = False
        return True

    # ------------------------------------------------------------ callbacks
    def _ensure_model(self, n, topic):
        """The model for n joints, created on first use; BadMessage if n does not fit it (or the node idles)."""
        if self.model is None and not self.error and self._create_model(n):
            self.get_logger().info(f'model created for {n} joints (from {topic})')
        if self.error:
            raise BadMessage(f'the learner is idle: {self.error}')
        if self.n != n:
            raise BadMessage(f'{n} joints, the model has {self.n}')

    def _on_samples(self, msg):
        try:
            rows, n = wire.SAMPLE.decode(msg, None if self.model is None else self.n)
            self._ensure_model(n, wire.SAMPLES)
            f = wire.SAMPLE.unpack(rows, n)
            if np.any(f['w'] < 0):
                raise BadMessage('negative sample weight')
        except BadMessage as exc:
            self.rejects.reject(wire.SAMPLES, str(exc))
            return
        for source, seq in zip(f['source'], f['seq']):
            self._track(int(source), int(seq))
        self.samples_received += len(rows)
        self._learn(f['q'], f['tau'], f['w'])
        self._check_pending()

    def _track(self, source, seq):
        """Per source: the last seq seen, gaps (a seq beyond last + 1), restarts (seq 1 again)."""
        st = self.sources.setdefault(source, {'last_seq': 0, 'gaps': 0, 'restarts': 0})
        if seq == 1 and st['last_seq'] >= 1:
            st['restarts'] += 1
            st['last_seq'] = 0
            self.get_logger().info(f'sample source {source} restarted (seq 1 again)')
        elif seq > st['last_seq'] + 1:
            st['gaps'] += seq - st['last_seq'] - 1
            self.get_logger().warning(f"sample sequence gap from source {source}: {st['last_seq']} -> {seq}",
                                      throttle_duration_sec=2.0)
        st['last_seq'] = max(st['last_seq'], seq)

    @property
    def sequence_gaps(self):
        return sum(st['gaps'] for st in self.sources.values())

    def _learn(self, q, tau, w):
        """Eq. 4 update; with primary relations, each sample also teaches its partners."""
        changes = getattr(self.model, 'changes_detected', 0)
        self.model.partial_fit(q, tau, sample_weight=w)
        if getattr(self.model, 'changes_detected', 0) > changes:      # isl_ros.learners.change
            self.get_logger().warning(f'the arm changed (a priori residuals, sample {self.samples_applied + len(q)}): '
                                      'the old data are forgotten, re-learning')
        self.samples_applied += len(q)
        self._dirty = True
        if self.relations_obj and self.p.use_relations and self.p.relation_mode == 'augment':
            Qa, Ta, Wa = augment_batch(q, tau, w, self.relations_obj, self.lower, self.upper)
            if len(Qa):
                self.model.partial_fit(Qa, Ta, sample_weight=Wa)
                self.augmented_samples += len(Qa)

    def _on_request(self, msg):
        try:
            rows, n = wire.PREDICT_REQ.decode(msg, None if self.model is None else self.n)
            self._ensure_model(n, wire.PREDICT_REQUEST)
        except BadMessage as exc:
            self.rejects.reject(wire.PREDICT_REQUEST, str(exc))
            return
        self.pending.append((time.monotonic(), wire.PREDICT_REQ.unpack(rows, n)))
        self._check_pending()

    def _learned_up_to(self, f):
        """Every row's sample (after_seq of its source) is learned (after_seq < 0: now)."""
        return all(after < 0 or self.sources.get(int(src), {}).get('last_seq', 0) >= after
                   for src, after in zip(f['source'], f['after_seq']))

    def _check_pending(self):
        if not self.pending:
            return
        now = time.monotonic()
        keep = []
        for t0, f in self.pending:
            ready = self._learned_up_to(f)
            if not ready and now - t0 < self.p.request_timeout:
                keep.append((t0, f))
                continue
            if not ready:
                self.late_replies += 1
                self.get_logger().warning(f"answering a request that waited for sample {int(f['after_seq'].max())} "
                                          'of its source', throttle_duration_sec=2.0)
            rows = wire.PREDICT_REP.pack(self.n, id=f['id'], tau=self.model.predict(f['q']))
            self.pub_reply.publish(wire.PREDICT_REP.encode(rows, self.n))
        self.pending = keep

    def _on_joint_states(self, msg):
        n = len(msg.position)
        if n == 0:
            return
        if not self.joint_names and msg.name:
            self.joint_names = list(msg.name)
        try:
            self._ensure_model(n, wire.JOINT_STATES)
            if not np.all(np.isfinite(msg.position)):
                raise BadMessage('non-finite positions')
        except BadMessage as exc:
            self.rejects.reject(wire.JOINT_STATES, str(exc))
            return
        now = time.monotonic()
        if now - self._last_state_pub < 1.0 / self.p.state_rate:
            return
        self._last_state_pub = now
        out = JointState()
        out.header = msg.header
        out.name = list(msg.name)
        out.position = list(msg.position)
        out.effort = self.model.predict(np.asarray(msg.position)[None, :])[0].tolist()
        self.pub_learned.publish(out)

    def _on_sst(self, msg):
        try:
            rows, _ = wire.SST_TABLE.decode(msg, None if self.model is None else self.n)
        except BadMessage as exc:
            self.rejects.reject(wire.SST, str(exc))
            return
        if self.sst_rows is None or not np.array_equal(rows, self.sst_rows):
            self.sst_rows = rows
            self._dirty = True

    def _on_relations(self, msg):
        try:
            rows, _ = wire.RELATIONS.decode(msg, None if self.model is None else self.n)
            rels, lower, upper = relations_from_rows(rows)
        except (BadMessage, ValueError) as exc:
            self.rejects.reject(wire.PRIMARY_RELATIONS, str(exc))
            return
        self.relations = rows.tolist()
        self.relations_obj, self.lower, self.upper = rels, lower, upper
        self._dirty = True
        if not rels:
            self.get_logger().warning('an empty primary relation set was received: nothing to exploit')
        elif not self.p.use_relations:
            self.get_logger().info(f'{len(rels)} primary relations received; not used (use_relations false)')
        elif self.p.relation_mode == 'augment':
            self.get_logger().info(f'{len(rels)} primary relations received; samples are augmented from now on')
        if self.model is not None:
            self._apply_relations()

    def _apply_relations(self):
        """relation_mode 'basis': confine the trig coefficients to what the relations allow.

        One relation after the other: a relation that is not exact, forces a
        torque to vanish, or contradicts the samples learned so far (RMS
        residual up by more than relation_tolerance) is rejected, counted and
        logged; learning goes on with the others.
        """
        if not (self.p.use_relations and self.p.relation_mode == 'basis' and self.relations_obj):
            return
        if not hasattr(self.model, 'restrict'):       # e.g. a resumed model of another kind
            self.get_logger().error(f"relation_mode 'basis': the model ({type(self.model).__name__}) has no basis "
                                    'to confine; the relations are not used')
            return
        for rel in self.relations_obj:
            if any(rel.same_map(b) for b in self.basis_relations):     # same Upsilon, A, d
                continue
            why = None
            if not rel.exact:
                why = 'not exact (A not integer or d not a multiple of pi)'
            else:
                try:
                    subs = relation_subspaces(self.model.features, [rel], self.n)
                    info = self.model.restrict(subs, dry_run=True)
                    worst = max(i['rms_increase'] for i in info)
                    if worst > self.p.relation_tolerance:
                        why = (f'contradicts the samples learned so far (RMS residual +{worst:.3g} Nm '
                               f"> relation_tolerance {self.p.relation_tolerance})")
                except ValueError as exc:
                    why = str(exc)
            if why:
                self.relations_rejected += 1
                self.get_logger().error(f'primary relation Upsilon={rel.upsilon} A={rel.A.tolist()} '
                                        f'd={np.round(rel.d, 4).tolist()} not used for the basis: {why}')
                continue
            self.model.restrict(subs)
            self.basis_relations.append(rel)
            self._dirty = True
        self.get_logger().info(f'trig basis confined by {len(self.basis_relations)} relations: '
                               f'{self.model.n_free} free coefficients per joint (of {self.model.n_features})')

    @property
    def state(self):
        return 'error' if self.error else ('learning' if self.model is not None else 'waiting')

    def _publish_diagnostics(self):
        if self.error:
            level, message = ERROR, f'error: {self.error}'
        else:
            level = OK if not self.rejects.total else WARN
            message = 'learning' if self.model is not None else 'waiting for the first sample'
        kv = {
            'state': self.state, 'samples_received': self.samples_received, 'samples_applied': self.samples_applied,
            'augmented_samples': self.augmented_samples, 'sequence_gaps': self.sequence_gaps,
            'sources': len(self.sources), 'source_restarts': sum(st['restarts'] for st in self.sources.values()),
            'prototypes': getattr(self.model, 'n_prototypes', 0) if self.model is not None else 0,
            'rejected': self.rejects.total, 'late_replies': self.late_replies,
            'relations': len(self.relations), 'relation_mode': self.p.relation_mode,
            'relations_rejected': self.relations_rejected,
            'free_coefficients': (getattr(self.model, 'n_free', '') if self.model is not None else ''),
            'load_error': self.load_error,
            'changes_detected': getattr(self.model, 'changes_detected', 0) if self.model is not None else 0,
        }
        self.pub_diag.publish(status_array(self, 'isl_ros/learner', level, message, kv,
                                           hardware_id=self.p.robot or 'arm'))

    def before_teardown(self):
        """Final checkpoint, before run_node bounds the ROS teardown in time."""
        self.checkpoint()

    def destroy_node(self):
        try:
            self.checkpoint()
        finally:
            return super().destroy_node()


NODE_CLASS = LearnerNode


def main(args=None):
    return run_node(LearnerNode, args)


if __name__ == '__main__':
    raise SystemExit(main())
