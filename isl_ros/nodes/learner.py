"""learner node: owns the inverse statics estimate Ĝ (configuration → torque).

Thin shell around :mod:`isl_ros.learners`: it consumes samples (τ+, q+, w)
from the babbler (Alg. 1 l. 20), answers requests for Ĝ(q*) (Alg. 1 l. 13),
publishes the live estimate for the arm's current configuration on
``/learned_torque`` and checkpoints the model atomically so that learning
resumes after a restart.  Topic contracts: ``msgs_doc/learning.md``.
"""
import os
import time

import numpy as np
from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus, KeyValue
from rclpy.node import Node
from rclpy.qos import DurabilityPolicy, QoSProfile, ReliabilityPolicy, HistoryPolicy
from sensor_msgs.msg import JointState
from std_msgs.msg import Float64MultiArray

from isl_ros.learners import load_learner, make_learner
from isl_ros.learners.llm import LOCAL_FITS, ONLINE_DEFAULTS as LLM
from isl_ros.nodes.common import (BadMessage, RejectCounter, declare, decode_rows,
                                  encode_rows, require, run_node)
from isl_ros.ros.model_stream import ModelPublisher  # model stream (wire.LEARNED_MODEL), issue 12

SAMPLE_SCHEMA = 'isl_ros/sample/v1'
REQUEST_SCHEMA = 'isl_ros/predict_request/v1'
REPLY_SCHEMA = 'isl_ros/predict_reply/v1'
SST_SCHEMA = 'isl_ros/sst/v1'
RELATIONS_SCHEMA = 'isl_ros/primary_relations/v1'

RELIABLE = QoSProfile(depth=1000, reliability=ReliabilityPolicy.RELIABLE,
                      history=HistoryPolicy.KEEP_LAST)
LATCHED = QoSProfile(depth=1, reliability=ReliabilityPolicy.RELIABLE,
                     durability=DurabilityPolicy.TRANSIENT_LOCAL,
                     history=HistoryPolicy.KEEP_LAST)


class LearnerNode(Node):
    """Online learner of Ĝ; see ``msgs_doc/learning.md`` for its topics."""

    def __init__(self, **kwargs):
        kwargs.setdefault('node_name', 'learner')
        super().__init__(**kwargs)
        p = {}
        p['learner'] = declare(self, 'learner', 'llm',
                               "Regressor: 'llm' (Local Linear Map, online Goal Babbling) or "
                               "'trig' (recursive least squares over the products of {1, cos q_j, sin q_j})")
        p['n_joints'] = declare(self, 'n_joints', 0,
                                'Number of joints; 0 = take it from the first sample or /joint_states')
        p['joint_names'] = declare(self, 'joint_names', [''],
                                   'Joint names the model is for (checked against a loaded model); '
                                   "[''] = take them from /joint_states")
        p['robot'] = declare(self, 'robot', '', 'Robot name stored with the model (informational and checked on load)')
        p['task'] = declare(self, 'task', '', 'Task (Table 1 row) stored with the model, for evaluate')
        p['tau_home'] = declare(self, 'tau_home', [0.0],
                                'Initial estimate Ĝ(q) = tau_home for every q (Alg. 1 l. 2); one value per joint, '
                                'or one value for all')
        p['radius'] = declare(self, 'radius', LLM['radius'], "LLM: insert a prototype when an input is farther than this (rad)")
        p['sigma'] = declare(self, 'sigma', 0.0, 'LLM: Gaussian activation width (rad); 0 = radius/2')
        p['learning_rate'] = declare(self, 'learning_rate', LLM['learning_rate'], 'LLM: gradient step size of the weighted update (Eq. 4)')
        p['matrix_rate'] = declare(self, 'matrix_rate', LLM['matrix_rate'], 'LLM: step of the local linear maps relative to the '
                                   'offsets, in units of 1/sigma^2 (0 = plain gradient)')
        p['rate_decay'] = declare(self, 'rate_decay', LLM['rate_decay'], 'LLM: per-prototype rate eta/(1 + activity/rate_decay); '
                                  '0 = constant rate')
        p['max_prototypes'] = declare(self, 'max_prototypes', LLM['max_prototypes'], 'LLM: maximum number of prototypes')
        p['local_fit'] = declare(self, 'local_fit', 'gradient', "LLM: 'gradient' (the paper's Eq. 4 step) or 'rls' "
                                 '(exact weighted least-squares fit of each local linear model, by recursive least squares)')
        p['rls_prior'] = declare(self, 'rls_prior', 100.0, "LLM with local_fit 'rls': initial P of each prototype "
                                 '(> 0; larger = weaker pull towards its value at insertion)')
        p['forgetting'] = declare(self, 'forgetting', 1.0, "RLS forgetting factor in (0, 1] (trig, and the LLM with "
                                  "local_fit 'rls'); 1 = none")
        p['model_path'] = declare(self, 'model_path', '',
                                  'File the model is loaded from at start (if it exists) and checkpointed to; '
                                  "'' = no persistence")
        p['checkpoint_period'] = declare(self, 'checkpoint_period', 5.0,
                                         'Seconds (wall clock) between atomic checkpoints; 0 = only on shutdown')
        p['state_rate'] = declare(self, 'state_rate', 50.0,
                                  'Max rate (Hz, wall clock) of /learned_torque, one per /joint_states received')
        p['request_timeout'] = declare(self, 'request_timeout', 0.5,
                                       'Seconds a prediction request waits for the sample it names before it is '
                                       'answered anyway (and counted)')
        p['use_relations'] = declare(self, 'use_relations', True,
                                     'Use the primary relations that arrive on /isl/primary_relations '
                                     '(how: relation_mode)')
        p['relation_mode'] = declare(self, 'relation_mode', 'augment',
                                     "'augment': each sample also teaches its related configurations (n_sym "
                                     "samples, Sec. IV-B; any learner).  'basis' (trig only): the relations "
                                     'constrain the coefficients, so fewer of them remain to learn '
                                     '(exact relations only; the samples already learned are kept)')
        p['relation_tolerance'] = declare(self, 'relation_tolerance', 0.05,
                                          "relation_mode 'basis': reject a relation that raises the weighted RMS "
                                          'residual of the samples learned so far by more than this (Nm)')
        # --- model stream (wire.LEARNED_MODEL, isl_ros/ros/model_stream.py) ---
        p['model_period'] = declare(self, 'model_period', 1.0,
                                    'Seconds (wall clock) between publications of the model on isl/model while it '
                                    'changes and someone listens (and on every checkpoint); 0 = on checkpoints only')
        require(p['model_period'] >= 0, 'model_period', 'must be >= 0')
        # --- end model stream ---
        self.p = p
        require(p['learner'] in ('llm', 'trig'), 'learner', f"must be 'llm' or 'trig', got '{p['learner']}'")
        require(p['relation_mode'] in ('augment', 'basis'), 'relation_mode',
                f"must be 'augment' or 'basis', got '{p['relation_mode']}'")
        require(p['relation_mode'] != 'basis' or p['learner'] == 'trig', 'relation_mode',
                "'basis' needs learner 'trig' (the LLM has no fixed basis to shrink)")
        require(p['relation_tolerance'] > 0, 'relation_tolerance', 'must be > 0')
        require(p['n_joints'] >= 0, 'n_joints', 'must be >= 0')
        require(p['radius'] > 0, 'radius', 'must be > 0')
        require(p['sigma'] >= 0, 'sigma', 'must be >= 0')
        require(0 < p['learning_rate'] <= 1, 'learning_rate', 'must be in (0, 1]')
        require(p['max_prototypes'] > 0, 'max_prototypes', 'must be > 0')
        require(p['matrix_rate'] >= 0, 'matrix_rate', 'must be >= 0')
        require(p['rate_decay'] >= 0, 'rate_decay', 'must be >= 0')
        require(0 < p['forgetting'] <= 1, 'forgetting', 'must be in (0, 1]')
        require(p['local_fit'] in LOCAL_FITS, 'local_fit', f"must be one of {', '.join(LOCAL_FITS)}, got '{p['local_fit']}'")
        require(p['rls_prior'] > 0, 'rls_prior', 'must be > 0')
        require(p['checkpoint_period'] >= 0, 'checkpoint_period', 'must be >= 0')
        require(p['state_rate'] > 0, 'state_rate', 'must be > 0')
        require(all(np.isfinite(p['tau_home'])), 'tau_home', 'must be finite')

        self.rejects = RejectCounter(self)
        self.model = None
        self.joint_names = [n for n in p['joint_names'] if n]
        self.samples_received = 0
        self.samples_applied = 0
        self.augmented_samples = 0
        self.sequence_gaps = 0
        self.last_seq = None
        self.pending = []          # prediction requests waiting for a sample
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
        if self.model is None and p['n_joints'] > 0:
            self._create_model(p['n_joints'])

        self.pub_reply = self.create_publisher(Float64MultiArray, '/isl/predict_reply', RELIABLE)
        self.pub_learned = self.create_publisher(JointState, '/learned_torque', 10)
        self.pub_diag = self.create_publisher(DiagnosticArray, '/diagnostics', 10)
        self.pub_sst = self.create_publisher(Float64MultiArray, '/isl/sst', LATCHED)
        self.model_pub = ModelPublisher(self, p['model_period'],     # model stream (wire.LEARNED_MODEL)
                                        lambda: None if self.model is None else (self.model, self._meta()))
        self.create_subscription(Float64MultiArray, '/isl/samples', self._on_samples, RELIABLE)
        self.create_subscription(Float64MultiArray, '/isl/predict_request', self._on_request, RELIABLE)
        self.create_subscription(JointState, '/joint_states', self._on_joint_states, 10)
        self.create_subscription(Float64MultiArray, '/isl/sst', self._on_sst, LATCHED)
        self.create_subscription(Float64MultiArray, '/isl/primary_relations', self._on_relations, LATCHED)
        self.create_timer(0.05, self._check_pending)
        self.create_timer(1.0, self._publish_diagnostics)
        if p['checkpoint_period'] > 0 and p['model_path']:
            self.create_timer(p['checkpoint_period'], self.checkpoint)
        if self.sst_rows is not None:
            self.pub_sst.publish(encode_rows(SST_SCHEMA, self.sst_rows))
        self.get_logger().info(
            f"learner ready: kind={p['learner']} "
            f"{'resumed ' + str(self.samples_applied) + ' samples from ' + p['model_path'] if self.samples_applied else 'from scratch'}")

    # ---------------------------------------------------------------- model
    def _tau_home(self, n):
        t = np.asarray(self.p['tau_home'], dtype=float)
        return np.full(n, t[0]) if t.size == 1 else t

    def _create_model(self, n):
        tau_home = self._tau_home(n)
        if tau_home.size != n:
            self.get_logger().error(f"parameter 'tau_home' has {tau_home.size} values for {n} joints; using zeros")
            tau_home = np.zeros(n)
        if self.p['learner'] == 'llm':
            sigma = self.p['sigma'] or self.p['radius'] / 2
            self.model = make_learner('llm', n, radius=self.p['radius'], sigma=sigma,
                                      learning_rate=self.p['learning_rate'], tau_home=tau_home,
                                      max_prototypes=self.p['max_prototypes'],
                                      matrix_rate=self.p['matrix_rate'], rate_decay=self.p['rate_decay'],
                                      local_fit=self.p['local_fit'], rls_prior=self.p['rls_prior'],
                                      forgetting=self.p['forgetting'])
        else:
            self.model = make_learner('trig', n, tau_home=tau_home, forgetting=self.p['forgetting'])
        self.n = n
        if self.relations_obj:
            self._apply_relations()

    def _try_resume(self):
        path = self.p['model_path']
        if not path or not os.path.exists(path):
            return
        try:
            model = load_learner(path)
            meta = dict(getattr(model, 'meta', {}) or {})
            names = meta.get('joint_names') or []
            if self.p['robot'] and meta.get('robot') and meta['robot'] != self.p['robot']:
                raise ValueError(f"model is for robot '{meta['robot']}', this learner is for '{self.p['robot']}'")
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
        self.last_seq = meta.get('last_seq')
        if meta.get('sst') is not None:
            self.sst_rows = np.asarray(meta['sst'], dtype=float)
        if meta.get('relations'):
            from isl_ros.symmetry import relations_from_rows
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
        return {'robot': self.p['robot'], 'task': self.p['task'], 'joint_names': self.joint_names, 'n_joints': self.n,
                'samples_applied': self.samples_applied, 'last_seq': self.last_seq,
                'learner': self.p['learner'],
                'sst': None if self.sst_rows is None else self.sst_rows.tolist(),
                'relations': [r for r in self.relations]}

    def checkpoint(self):
        """Write the model atomically to ``model_path`` (if set and changed)."""
        if self.model is None or not self.p['model_path'] or not self._dirty:
            return False
        self.model.save(self.p['model_path'], meta=self._meta())
        self.model_pub.publish_file(self.p['model_path'])        # model stream (wire.LEARNED_MODEL)
        self._dirty = False
        return True

    # ------------------------------------------------------------ callbacks
    def _ensure_model(self, n, topic):
        if self.model is None:
            self._create_model(n)
            self.get_logger().info(f'model created for {n} joints (from {topic})')
        return self.n == n

    def _on_samples(self, msg):
        try:
            rows = decode_rows(msg, SAMPLE_SCHEMA)
            cols = rows.shape[1]
            if cols < 4 or (cols - 2) % 2:
                raise BadMessage(f'{cols} columns is not 2 + 2n')
            n = (cols - 2) // 2
            if not self._ensure_model(n, '/isl/samples'):
                raise BadMessage(f'sample has {n} joints, model has {self.n}')
            w = rows[:, 1]
            if np.any(w < 0):
                raise BadMessage('negative sample weight')
        except BadMessage as exc:
            self.rejects.reject('/isl/samples', str(exc))
            return
        seqs, tau, q = rows[:, 0], rows[:, 2:2 + n], rows[:, 2 + n:]
        for s in seqs:
            s = int(s)
            if self.last_seq is not None and s > self.last_seq + 1:
                self.sequence_gaps += s - self.last_seq - 1
                self.get_logger().warning(f'sample sequence gap: {self.last_seq} -> {s}',
                                          throttle_duration_sec=2.0)
            self.last_seq = s if self.last_seq is None else max(self.last_seq, s)
        self.samples_received += len(rows)
        self._learn(q, tau, w)
        self._check_pending()

    def _learn(self, q, tau, w):
        """Eq. 4 update; with primary relations, each sample also teaches its partners."""
        self.model.partial_fit(q, tau, sample_weight=w)
        self.samples_applied += len(q)
        self._dirty = True
        if self.relations_obj and self.p['use_relations'] and self.p['relation_mode'] == 'augment':
            from isl_ros.symmetry import augment_batch
            Qa, Ta, Wa = augment_batch(q, tau, w, self.relations_obj, self.lower, self.upper)
            if len(Qa):
                self.model.partial_fit(Qa, Ta, sample_weight=Wa)
                self.augmented_samples += len(Qa)

    def _on_request(self, msg):
        try:
            rows = decode_rows(msg, REQUEST_SCHEMA)
            n = rows.shape[1] - 2
            if n < 1:
                raise BadMessage('a request row is [id, after_seq, q_1..q_n]')
            if not self._ensure_model(n, '/isl/predict_request'):
                raise BadMessage(f'request has {n} joints, model has {self.n}')
        except BadMessage as exc:
            self.rejects.reject('/isl/predict_request', str(exc))
            return
        self.pending.append((time.monotonic(), rows))
        self._check_pending()

    def _check_pending(self):
        if not self.pending:
            return
        now = time.monotonic()
        keep = []
        for t0, rows in self.pending:
            need = rows[:, 1].max()
            ready = need < 0 or (self.last_seq is not None and self.last_seq >= need)
            if not ready and now - t0 < self.p['request_timeout']:
                keep.append((t0, rows))
                continue
            if not ready:
                self.late_replies += 1
                self.get_logger().warning(f'answering a request that waited for sample {int(need)} '
                                          f'(last seen {self.last_seq})', throttle_duration_sec=2.0)
            tau_hat = self.model.predict(rows[:, 2:])
            self.pub_reply.publish(encode_rows(REPLY_SCHEMA, np.column_stack([rows[:, 0], tau_hat])))
        self.pending = keep

    def _on_joint_states(self, msg):
        n = len(msg.position)
        if n == 0:
            return
        if not self.joint_names and msg.name:
            self.joint_names = list(msg.name)
        if self.model is None:
            self._create_model(n)
        if n != self.n or not np.all(np.isfinite(msg.position)):
            self.rejects.reject('/joint_states', f'{n} positions (model has {self.n}) or non-finite values')
            return
        now = time.monotonic()
        if now - self._last_state_pub < 1.0 / self.p['state_rate']:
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
            rows = decode_rows(msg, SST_SCHEMA)
        except BadMessage as exc:
            self.rejects.reject('/isl/sst', str(exc))
            return
        if self.sst_rows is None or not np.array_equal(rows, self.sst_rows):
            self.sst_rows = rows
            self._dirty = True

    def _on_relations(self, msg):
        from isl_ros.symmetry import relations_from_rows
        try:
            rows = decode_rows(msg, RELATIONS_SCHEMA)
            rels, lower, upper = relations_from_rows(rows)
        except (BadMessage, ValueError) as exc:
            self.rejects.reject('/isl/primary_relations', str(exc))
            return
        self.relations = rows.tolist()
        self.relations_obj, self.lower, self.upper = rels, lower, upper
        self._dirty = True
        if not rels:
            self.get_logger().warning('an empty primary relation set was received: nothing to exploit')
        elif not self.p['use_relations']:
            self.get_logger().info(f'{len(rels)} primary relations received; not used (use_relations false)')
        elif self.p['relation_mode'] == 'augment':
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
        if not (self.p['use_relations'] and self.p['relation_mode'] == 'basis' and self.relations_obj):
            return
        if not hasattr(self.model, 'restrict'):       # e.g. a resumed model of another kind
            self.get_logger().error(f"relation_mode 'basis': the model ({type(self.model).__name__}) has no basis "
                                    'to confine; the relations are not used')
            return
        from isl_ros.learners.trig import relation_subspaces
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
                    if worst > self.p['relation_tolerance']:
                        why = (f'contradicts the samples learned so far (RMS residual +{worst:.3g} Nm '
                               f"> relation_tolerance {self.p['relation_tolerance']})")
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

    def _publish_diagnostics(self):
        st = DiagnosticStatus(name='isl_ros/learner', hardware_id=self.p['robot'] or 'arm')
        st.level = DiagnosticStatus.OK if not self.rejects.total else DiagnosticStatus.WARN
        st.message = 'learning' if self.model is not None else 'waiting for the first sample'
        kv = {
            'samples_received': self.samples_received, 'samples_applied': self.samples_applied,
            'augmented_samples': self.augmented_samples, 'sequence_gaps': self.sequence_gaps,
            'prototypes': getattr(self.model, 'n_prototypes', 0) if self.model is not None else 0,
            'rejected': self.rejects.total, 'late_replies': self.late_replies,
            'relations': len(self.relations), 'relation_mode': self.p['relation_mode'],
            'relations_rejected': self.relations_rejected,
            'free_coefficients': (getattr(self.model, 'n_free', '') if self.model is not None else ''),
            'load_error': self.load_error,
        }
        st.values = [KeyValue(key=k, value=str(v)) for k, v in kv.items()]
        arr = DiagnosticArray(status=[st])
        arr.header.stamp = self.get_clock().now().to_msg()
        self.pub_diag.publish(arr)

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
