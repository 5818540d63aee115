"""learner node: owns the inverse statics estimate Ĝ (configuration → torque).

Thin shell around :class:`isl_ros.learning_core.LearningCore`: it consumes samples
(τ+, q+, w) from the sample sources (babblers, Alg. 1 l. 20), publishes the model on
``isl/model`` (the babblers' replicas start from it), publishes the live estimate for the
arm's current configuration on ``learned_torque``, answers requests for Ĝ(q) from other
clients (the learning curve) and checkpoints the model atomically so that learning
resumes after a restart.  Topic contracts: ``msgs_doc/learning.md``.
"""
import os
import re
import time

import numpy as np
from diagnostic_msgs.msg import DiagnosticArray
from rclpy.node import Node
from sensor_msgs.msg import JointState
from std_msgs.msg import Float64MultiArray

from isl_ros import defaults, wire
from isl_ros.learners import change, load_learner
from isl_ros.learners.model_file import remove_stale_temporaries
from isl_ros.learners.llm import LOCAL_FITS, ONLINE_DEFAULTS as LLM
from isl_ros.learning_core import RELATION_MODES, CoreConfig, LearningCore
from isl_ros.ros.diagnostics import ERROR, OK, WARN, RejectCounter, status_array
from isl_ros.ros.model_stream import ModelPublisher
from isl_ros.ros.params import Config, Param, ParameterError, declare_params, per_joint
from isl_ros.ros.runtime import run_node
from isl_ros.symmetry import relations_from_rows
from isl_ros.wire import BadMessage

LLM_HYPER = ('radius', 'sigma', 'learning_rate', 'max_prototypes', 'matrix_rate', 'rate_decay', 'local_fit', 'rls_prior',
             'forgetting')
PARAMS = (
    Param('learner', 'llm', "regressor: 'llm' (Local Linear Map, online Goal Babbling) or 'trig' (recursive "
          'least squares over the products of {1, cos q_j, sin q_j})', choices=('llm', 'trig')),
    Param('n_joints', 0, 'number of joints; 0 = from the first sample or joint_states', range=(0, 64)),
    Param('joint_names', [''], "joint names the model is for (checked against a loaded model); [''] = from "
          'joint_states', kind='strs'),
    Param('robot', '', "robot name stored with the model (checked on load); it also picks the published runs' "
          "defaults of radius, sigma and local_fit (isl_ros/defaults.py) when those are left at 0 / 'auto'; "
          "'' = 2r, the arm node's default robot"),
    Param('task', '', 'task (Table 1 row) stored with the model, for evaluate'),
    Param('tau_home', [0.0], 'initial estimate Ĝ(q) = tau_home for every q (Alg. 1 l. 2)', per_joint=True),
    Param('radius', 0.0, 'LLM: insert a prototype when an input is farther than this [rad]; 0 = the published '
          "runs' value for robot (isl_ros/defaults.py: 2r 0.05, 3r 0.08, 4r 0.1, any other arm 0.05)",
          range=(0, None)),
    Param('sigma', 0.0, 'LLM: Gaussian activation width [rad]; 0 = radius/2 (as in every published run)',
          range=(0, None)),
    Param('learning_rate', LLM['learning_rate'], 'LLM: gradient step size of the weighted update (Eq. 4)',
          range=(0, 1), positive=True),
    Param('matrix_rate', LLM['matrix_rate'], 'LLM: step of the local linear maps relative to the offsets, in '
          'units of 1/sigma^2 (0 = plain gradient)', range=(0, None)),
    Param('rate_decay', LLM['rate_decay'], 'LLM: per-prototype rate eta/(1 + activity/rate_decay); 0 = constant',
          range=(0, None)),
    Param('max_prototypes', LLM['max_prototypes'], 'LLM: maximum number of prototypes', positive=True),
    Param('local_fit', defaults.AUTO, "LLM: 'gradient' (the paper's Eq. 4 step) or 'rls' (exact weighted least-squares fit "
          "of each local linear model, by recursive least squares); 'auto' = the published runs' fit for robot "
          "(isl_ros/defaults.py: 'rls' for every robot)", choices=(defaults.AUTO,) + LOCAL_FITS),
    Param('rls_prior', 100.0, "LLM with local_fit 'rls': initial P of each prototype (larger = weaker pull "
          'towards its value at insertion)', positive=True),
    Param('trig_prior', 1e-12, 'trig: ridge towards Ĝ = tau_home (the information every coefficient starts with). '
          'Tiny = exact interpolation of exact samples; measured static pairs carry an error (a settle judged still '
          'at |q̇| < tol), and while fewer samples than features are learned a tiny ridge interpolates that error '
          'into large coefficients (learn --interface standard uses 1e-9)', positive=True),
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
    Param('start_fresh', False, "a model_path file that cannot be resumed (corrupt, truncated, foreign, a future "
          "format version, another robot or other joints): false = stop with an error naming it; true = move it "
          "aside to '<model_path>.rejected-<time>' and start from scratch", read_only=True),
    Param('checkpoint_period', 5.0, 'seconds (wall clock) between atomic checkpoints; 0 = only on shutdown',
          range=(0, None)),
    Param('model_period', 1.0, 'seconds (wall clock) between publications of the model on isl/model while it '
          'changes and someone listens (and on every checkpoint); 0 = on checkpoints only. The babblers start '
          'their replicas from it', range=(0, None)),
    Param('state_rate', 50.0, 'max rate (Hz, wall clock) of learned_torque, one per joint_states received',
          positive=True),
    Param('arm_namespaces', [''], "the arms learned_torque is served for: NS/joint_states -> NS/learned_torque for "
          "each NS (relative to the learner's namespace; a fleet: [arm1, arm2, ...]); [''] = the learner's own "
          'namespace (one arm)', kind='strs', read_only=True),
    Param('request_timeout', 0.5, 'seconds a prediction request waits for the sample it names before it is '
          'answered anyway (and counted)', range=(0, None)),
    Param('use_relations', True, 'use the primary relations that arrive on isl/primary_relations (how: '
          'relation_mode)'),
    Param('relation_mode', 'augment', "'augment': each sample also teaches its related configurations (n_sym "
          "samples, Sec. IV-B; any learner); 'basis' (trig only): the relations constrain the coefficients, so "
          'fewer of them remain to learn (exact relations only; the samples already learned are kept)',
          choices=RELATION_MODES),
    Param('relation_tolerance', 0.05, "relation_mode 'basis': reject a relation that raises the weighted RMS "
          'residual of the samples learned so far by more than this [Nm]', positive=True),
)


def published_defaults(cfg):
    """``cfg`` with radius 0, sigma 0, local_fit 'auto' set as the published runs have them for its robot
    (:func:`isl_ros.defaults.node_llm`): a learner started by hand learns as ``learn --robot R`` does."""
    return Config({**cfg, **defaults.node_llm(cfg['robot'], cfg['radius'], cfg['sigma'], cfg['local_fit'])})


def core_config(cfg):
    """The :class:`~isl_ros.learning_core.CoreConfig` of these parameters."""
    cfg = published_defaults(cfg)
    if cfg.learner == 'llm':
        hyper = {k: cfg[k] for k in LLM_HYPER}
    else:
        hyper = {'prior': cfg.trig_prior}
    hyper.update(change.adaptation_hyper(cfg.learner, cfg))      # forgetting and change detection
    return CoreConfig(kind=cfg.learner, hyper=hyper, use_relations=cfg.use_relations,
                      relation_mode=cfg.relation_mode, relation_tolerance=cfg.relation_tolerance)


_NAMESPACE = re.compile(r'^/?([A-Za-z_][A-Za-z0-9_]*)(/[A-Za-z_][A-Za-z0-9_]*)*$')


def arm_namespaces(values):
    """The ``arm_namespaces`` parameter as topic prefixes ('' = the node's own namespace, 'arm1/', '/arm1/');
    ParameterError naming it for a name ROS would refuse or a repeated one."""
    out = []
    for v in (values or ['']):
        ns = v.strip().rstrip('/')
        if ns and not _NAMESPACE.match(ns):
            raise ParameterError(f"parameter 'arm_namespaces': {v!r} is no valid namespace")
        out.append(f'{ns}/' if ns else ('/' if v.strip() == '/' else ''))
    if len(set(out)) != len(out):
        raise ParameterError(f"parameter 'arm_namespaces': a namespace is repeated in {list(values)}")
    return out


QUEUE_ROWS = 64          # sample rows learned in one batch at most (see LearnerNode.learned)


class LearnerNode(Node):
    """Online learner of Ĝ; see ``msgs_doc/learning.md`` for its topics.

    What a sample does to the model is :class:`isl_ros.learning_core.LearningCore`'s (the
    babbler's replica runs the same); this node adds the topics, the checkpoints and the
    published model.
    """

    def __init__(self, **kwargs):
        kwargs.setdefault('node_name', 'learner')
        super().__init__(**kwargs)
        self.p = cfg = published_defaults(declare_params(self, PARAMS))
        if cfg.relation_mode == 'basis' and cfg.learner != 'trig':
            raise ParameterError("parameter 'relation_mode': 'basis' needs learner 'trig' (the LLM has no fixed "
                                 'basis to shrink)')
        if cfg.n_joints:
            per_joint(cfg.tau_home, cfg.n_joints, 'tau_home')
        self.arm_prefixes = arm_namespaces(cfg.arm_namespaces)
        self.rejects = RejectCounter(self)
        self.core = LearningCore(core_config(cfg), log=self._log)
        self.error = ''                # a per-joint size that fits no joint count: the node idles
        self.joint_names = list(cfg.joint_names)
        self.samples_received = 0
        self._queue, self._queued = [], 0   # sample rows received, not learned yet (see learned())
        self.pending = []              # prediction requests waiting for a sample
        self.late_replies = 0
        self.sst_rows = None
        self.load_error = ''
        self.resumed = None            # what was resumed from model_path (samples, per-source last seq)
        self._last_state_pub = {}      # arm namespace -> wall time of its last learned_torque
        self._accepted_seq = {}        # per source: the last sample seq accepted (queued or learned)
        self._sst_version = 0
        self._saved = None             # (core revision, SST version) of the last checkpoint
        self._gaps_at_start = 0        # sequence gaps already in the resumed model (see samples_lost)
        try:
            self._try_resume()
        except ParameterError:
            self.destroy_node()
            raise
        if self.model is None and cfg.n_joints > 0:
            self._create_model(cfg.n_joints)
        self._create_topics()
        if self.sst_rows is not None:
            self.pub_sst.publish(wire.SST_TABLE.encode(self.sst_rows))
        resumed = (f"resumed {self.samples_applied} samples from {cfg.model_path} (last seq per source "
                   f"{self.resumed['last_seq']})" if self.samples_applied else '')
        self.get_logger().info(f'learner ready: kind={cfg.learner} {resumed or "from scratch"}')

    def _create_topics(self):
        self.pub_reply = self.create_publisher(Float64MultiArray, wire.PREDICT_REPLY, wire.RELIABLE)
        self.pub_learned = {}          # arm namespace -> its learned_torque publisher
        for prefix in self.arm_prefixes:
            self.pub_learned[prefix] = self.create_publisher(JointState, prefix + wire.LEARNED_TORQUE, wire.STATE)
            self.create_subscription(JointState, prefix + wire.JOINT_STATES,
                                     lambda msg, prefix=prefix: self._on_joint_states(msg, prefix), wire.STATE)
        self.pub_diag = self.create_publisher(DiagnosticArray, wire.DIAGNOSTICS, wire.STATE)
        self.pub_sst = self.create_publisher(Float64MultiArray, wire.SST, wire.LATCHED)
        self.model_pub = ModelPublisher(self, self.p.model_period, self.snapshot)
        self.create_subscription(Float64MultiArray, wire.SAMPLES, self._on_samples, wire.RELIABLE)
        self.create_subscription(Float64MultiArray, wire.PREDICT_REQUEST, self._on_request, wire.RELIABLE)
        self.create_subscription(Float64MultiArray, wire.SST, self._on_sst, wire.LATCHED)
        self.create_subscription(Float64MultiArray, wire.PRIMARY_RELATIONS, self._on_relations, wire.LATCHED)
        self.create_timer(0.05, self._on_timer)
        self.create_timer(1.0, self._publish_diagnostics)
        if self.p.checkpoint_period > 0 and self.p.model_path:
            self.create_timer(self.p.checkpoint_period, self.checkpoint)

    def _log(self, level, text):
        log = self.get_logger()
        if level == 'warning':
            log.warning(text, throttle_duration_sec=2.0)
        else:
            getattr(log, level)(text)

    # the learning state (isl_ros.learning_core), with every sample received learned
    model = property(lambda self: self.learned().model)
    n = property(lambda self: self.core.n)
    sources = property(lambda self: self.learned().sources)
    samples_applied = property(lambda self: self.learned().samples_applied)
    augmented_samples = property(lambda self: self.learned().augmented_samples)
    sequence_gaps = property(lambda self: self.learned().sequence_gaps)
    relations = property(lambda self: self.core.relations)
    relations_obj = property(lambda self: self.core.relations_obj)
    relations_rejected = property(lambda self: self.core.relations_rejected)
    basis_relations = property(lambda self: relations_from_rows(np.asarray(self.core.basis_rows))[0]
                               if self.core.basis_rows else [])

    # ---------------------------------------------------------------- model
    def _create_model(self, n):
        """A fresh model for n joints; a tau_home that fits neither 1 nor n puts the node in error."""
        try:
            tau_home = per_joint(self.p.tau_home, n, 'tau_home')
        except ParameterError as exc:
            self.error = str(exc)
            self.get_logger().error(f'{exc}: the learner stays idle')
            return False
        self.core.create(n, tau_home)
        return True

    def _try_resume(self):
        """Resume from ``model_path`` if it exists.  A file that cannot be used (corrupt, truncated,
        foreign, a future format version, another robot or other joints) stops the node naming it
        (ParameterError); only with ``start_fresh`` is it moved aside and learning starts from scratch."""
        path = self.p.model_path
        if not path:
            return
        removed = remove_stale_temporaries(path)
        if removed:
            self.get_logger().warning(f'removed {len(removed)} temporary file(s) of interrupted checkpoints: {removed}')
        if not os.path.exists(path):
            return
        try:
            model = load_learner(path)
            meta = dict(getattr(model, 'meta', {}) or {})
            names = list(meta.get('joint_names') or [])
            if self.p.robot and meta.get('robot') and meta['robot'] != self.p.robot:
                raise ValueError(f"model is for robot '{meta['robot']}', this learner is for '{self.p.robot}'")
            if self.joint_names and names and names != self.joint_names:
                raise ValueError(f'model is for joints {names}, this learner is for {self.joint_names}')
            samples = int(meta.get('samples_applied', 0))
            sources = {int(k): {key: int(v[key]) for key in ('last_seq', 'gaps', 'restarts')}
                       for k, v in (meta.get('sources') or {}).items()}
            sst = None if meta.get('sst') is None else np.asarray(meta['sst'], dtype=float)
        except (ValueError, OSError, KeyError, TypeError) as exc:
            self._refuse_model(path, exc)
            return
        self.joint_names = names or self.joint_names
        self.sst_rows = sst
        self.core.resume(model, meta)
        self._gaps_at_start = self.core.sequence_gaps
        self.resumed = {'path': path, 'samples_applied': samples,
                        'last_seq': {str(k): v['last_seq'] for k, v in sources.items()}}
        self._saved = self._version

    def _refuse_model(self, path, exc):
        """A model file that cannot be resumed: stop naming it, or (start_fresh) move it aside."""
        if not self.p.start_fresh:
            raise ParameterError(f"parameter 'model_path': cannot resume from '{path}': {exc}. Nothing was "
                                 'changed; remove or fix the file, or set start_fresh:=true to move it aside '
                                 'and start from scratch')
        bad = f'{path}.rejected-{int(time.time())}'
        os.replace(path, bad)
        self.load_error = str(exc)
        self.get_logger().error(f"cannot resume from model_path '{path}': {exc}; start_fresh: moved it to {bad} "
                                '(nothing deleted) and starting from scratch')

    @property
    def _version(self):
        return self.core.revision, self._sst_version

    def _meta(self):
        meta = {'robot': self.p.robot, 'task': self.p.task, 'joint_names': self.joint_names, 'n_joints': self.n,
                'sst': None if self.sst_rows is None else self.sst_rows.tolist()}
        meta.update(self.core.meta())
        return meta

    def snapshot(self):
        """(model, meta) as a checkpoint would store them; None before the model exists."""
        return None if self.model is None else (self.model, self._meta())

    def checkpoint(self):
        """Write the model atomically to ``model_path`` (if set and changed), and publish it."""
        if self.model is None or not self.p.model_path or self._saved == self._version:
            return False
        self.model.save(self.p.model_path, meta=self._meta())
        self._saved = self._version
        self.model_pub.publish_file(self.p.model_path)
        return True

    # ------------------------------------------------------------ callbacks
    def _ensure_model(self, n, topic):
        """The model for n joints, created on first use; BadMessage if n does not fit it (or the node idles)."""
        if self.core.model is None and not self.error and self._create_model(n):
            self.get_logger().info(f'model created for {n} joints (from {topic})')
        if self.error:
            raise BadMessage(f'the learner is idle: {self.error}')
        if self.n != n:
            raise BadMessage(f'{n} joints, the model has {self.n}')

    def _on_samples(self, msg):
        try:
            rows, n = wire.SAMPLE.decode(msg, None if self.core.model is None else self.n)
            self._ensure_model(n, wire.SAMPLES)
            f = wire.SAMPLE.unpack(rows, n)
            if np.any(f['w'] < 0):
                raise BadMessage('negative sample weight')
            self._check_order(f['source'], f['seq'])
        except BadMessage as exc:
            self.rejects.reject(wire.SAMPLES, str(exc))
            return
        self.samples_received += len(rows)
        self._queue.append(rows)
        self._queued += len(rows)
        if self._queued >= QUEUE_ROWS:
            self.learned()
        self._check_pending()

    def _check_order(self, sources, seqs):
        """BadMessage for a row whose seq is not new for its source: a duplicate or an out-of-order row
        (seq <= the last one accepted, other than 1, which is a restarted source) would be learned twice.
        The last seq accepted counts rows still queued for the core."""
        last = {}
        for source, seq in zip(sources.astype(int), seqs.astype(int)):
            prev = last.get(source, self._accepted_seq.get(
                source, self.core.sources.get(source, {}).get('last_seq', 0)))
            if seq <= prev and seq != 1:
                raise BadMessage(f'sample seq {seq} of source {source} is not after {prev} '
                                 '(a duplicate or out of order)')
            last[source] = seq
        self._accepted_seq.update(last)

    def learned(self):
        """The core, with the samples received so far learned (in order, one batch: the same model
        as one update per message).  Learning waits until the model is read (a prediction,
        learned_torque, the published model, a checkpoint, relations), QUEUE_ROWS rows wait or
        the 50 ms timer fires: one call for many samples costs less than one per sample."""
        if self._queue:
            rows = self._queue[0] if len(self._queue) == 1 else np.vstack(self._queue)
            self._queue, self._queued = [], 0
            changes = getattr(self.core.model, 'changes_detected', 0)
            self.core.learn_rows(wire.SAMPLE.unpack(rows, self.core.n))
            if getattr(self.core.model, 'changes_detected', 0) > changes:      # isl_ros.learners.change
                self.get_logger().warning(f'the arm changed (a priori residuals, by sample {self.core.samples_applied}):'
                                          ' the old data are forgotten, re-learning')
        return self.core

    def _on_request(self, msg):
        try:
            rows, n = wire.PREDICT_REQ.decode(msg, None if self.core.model is None else self.n)
            self._ensure_model(n, wire.PREDICT_REQUEST)
        except BadMessage as exc:
            self.rejects.reject(wire.PREDICT_REQUEST, str(exc))
            return
        self.pending.append((time.monotonic(), wire.PREDICT_REQ.unpack(rows, n)))
        self._check_pending()

    def _learned_up_to(self, f):
        """Every row's sample (after_seq of its source) is learned (after_seq < 0: now)."""
        core = self.learned()
        return all(core.learned_up_to(src, after) for src, after in zip(f['source'], f['after_seq']))

    def _on_timer(self):
        self.learned()
        self._check_pending()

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

    def _on_joint_states(self, msg, prefix=''):
        """``prefix``joint_states of one arm -> Ĝ(q) on its ``prefix``learned_torque (at most state_rate)."""
        try:
            js = wire.joint_state(msg, names=self.joint_names or None)
            self._ensure_model(js.n, wire.JOINT_STATES)
        except BadMessage as exc:
            self.rejects.reject(wire.JOINT_STATES, str(exc))
            return
        if not self.joint_names and js.names:
            self.joint_names = list(js.names)
        now = time.monotonic()
        if now - self._last_state_pub.get(prefix, 0.0) < 1.0 / self.p.state_rate:
            return
        self._last_state_pub[prefix] = now
        out = JointState()
        out.header = msg.header
        out.name = list(js.names)
        out.position = js.q.tolist()
        out.effort = self.model.predict(js.q[None, :])[0].tolist()
        self.pub_learned[prefix].publish(out)

    def _on_sst(self, msg):
        try:
            rows, _ = wire.SST_TABLE.decode(msg, None if self.core.model is None else self.n)
        except BadMessage as exc:
            self.rejects.reject(wire.SST, str(exc))
            return
        if self.sst_rows is None or not np.array_equal(rows, self.sst_rows):
            self.sst_rows = rows
            self._sst_version += 1

    def _on_relations(self, msg):
        try:
            rows, _ = wire.RELATIONS.decode(msg, None if self.core.model is None else self.n)
            rels = self.learned().set_relations(rows)     # after the samples that came before them
        except (BadMessage, ValueError) as exc:
            self.rejects.reject(wire.PRIMARY_RELATIONS, str(exc))
            return
        if not rels:
            self.get_logger().warning('an empty primary relation set was received: nothing to exploit')
        elif not self.p.use_relations:
            self.get_logger().info(f'{len(rels)} primary relations received; not used (use_relations false)')
        elif self.p.relation_mode == 'augment':
            self.get_logger().info(f'{len(rels)} primary relations received; samples are augmented from now on')

    @property
    def samples_lost(self):
        """Samples this learner process will never learn: sequence gaps since it started.  After a crash
        they are the samples learned after the last checkpoint plus those sent while no learner ran
        (the first seq that arrives after a resume minus the checkpoint's last one, minus 1)."""
        return self.sequence_gaps - self._gaps_at_start

    @property
    def state(self):
        return 'error' if self.error else ('learning' if self.core.model is not None else 'waiting')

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
            **self.rejects.values(), 'late_replies': self.late_replies,
            'relations': len(self.relations), 'relation_mode': self.p.relation_mode,
            'relations_rejected': self.relations_rejected,
            'free_coefficients': (getattr(self.model, 'n_free', '') if self.model is not None else ''),
            'load_error': self.load_error, 'models_published': self.model_pub.published,
            'resumed_samples': self.resumed['samples_applied'] if self.resumed else 0,
            'samples_lost': self.samples_lost,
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
