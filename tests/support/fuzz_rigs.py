"""The fuzz rigs of the nodes (:mod:`tests.support.fuzz`): learner, arm, compensator, babbler,
symmetry_discovery, recorder, replay.  Each knows the node's input topics, what a good message
does and how a bad one must be refused."""
import math
import os

import numpy as np
from hypothesis import strategies as st
from sensor_msgs.msg import JointState
from std_msgs.msg import Float64MultiArray

from isl_ros import wire
from support.fuzz import (JS_MUTATIONS, MODEL_MUTATIONS, Rig, TorqueWitness, _field_columns, bad_model_bytes,
                          TABLE_MUTATIONS, joint_state_case, mutate_table, table_kinds, table_msg)

TABLE_MUTATIONS_NONEMPTY = tuple(k for k in TABLE_MUTATIONS if k != 'empty')

NAMES = ['joint1', 'joint2']


def floats(lo, hi):
    return st.floats(lo, hi, allow_nan=False, allow_infinity=False)


def draw_rows(data, k, n, **fields):
    """k rows of a table drawn field by field: ``fields`` maps a name to (strategy, width)."""
    cols = []
    for name, (strategy, width) in fields.items():
        cols.append(np.array([[data.draw(strategy, label=name) for _ in range(width)] for _ in range(k)]))
    return np.hstack(cols)


def good_relation_rows():
    """The 2R's analytic relation set (a valid isl/primary_relations table)."""
    from isl_ros.symmetry import relations_to_rows
    from isl_ros.symmetry.analytic import primary_relations_2r
    return relations_to_rows(primary_relations_2r(include_identity=False), -np.pi * np.ones(2), np.pi * np.ones(2))


# ============================================================================================ learner
class LearnerRig(Rig):
    """A trig learner (exact mirror: the same partial_fit calls on a reference learner)."""

    name = 'learner'
    topics = {wire.SAMPLES: table_kinds(wire.SAMPLE) + ('duplicate', 'out_of_order', 'gap', 'new_source'),
              wire.PREDICT_REQUEST: table_kinds(wire.PREDICT_REQ),
              wire.JOINT_STATES: ('good',) * 3 + JS_MUTATIONS,
              wire.SST: table_kinds(wire.SST_TABLE),
              wire.PRIMARY_RELATIONS: table_kinds(wire.RELATIONS) + ('singular', 'limits')}

    def __init__(self, graph, tmp_path):
        super().__init__(graph, tmp_path)
        from isl_ros.learners import make_learner
        from isl_ros.nodes.learner import LearnerNode
        self.path = str(tmp_path / 'fuzz_learner.npz')
        self.node = graph.add(LearnerNode, parameters={
            'learner': 'trig', 'n_joints': 2, 'joint_names': NAMES, 'tau_home': [0.5, -0.5],
            'model_path': self.path, 'checkpoint_period': 0.0, 'model_period': 0.0, 'state_rate': 1e6,
            'use_relations': False, 'request_timeout': 0.0,
            'change_detection': False})       # random samples look like a changed arm: the mirror has no detector
        self.mirror = make_learner('trig', 2, tau_home=[0.5, -0.5])
        c = self.client
        self.pubs = {t: c.create_publisher(JointState if t == wire.JOINT_STATES else Float64MultiArray, t,
                                           wire.LATCHED if t in (wire.SST, wire.PRIMARY_RELATIONS) else
                                           (wire.STATE if t == wire.JOINT_STATES else wire.RELIABLE))
                     for t in self.topics}
        self.replies, self.learned = [], []
        c.create_subscription(Float64MultiArray, wire.PREDICT_REPLY, self.replies.append, wire.RELIABLE)
        c.create_subscription(JointState, wire.LEARNED_TORQUE, self.learned.append, wire.STATE)
        self.sources = {}                     # source -> last seq sent in a good message
        self.gaps = 0
        self.next_id = 1
        self.good_samples = 0
        self.sst = self.relations = None
        self.wait_matched(list(self.pubs.values()))
        self.relation_rows = good_relation_rows()

    # ---------------------------------------------------------------- cases
    def _sample_rows(self, data, source=None, seq0=None):
        k = data.draw(st.integers(1, 3), label='rows')
        source = source if source is not None else data.draw(st.sampled_from([11, 12]), label='source')
        seq0 = self.sources.get(source, 0) + 1 if seq0 is None else seq0
        rows = draw_rows(data, k, 2, w=(floats(0, 1), 1), tau=(floats(-30, 30), 2), q=(floats(-3.2, 3.2), 2))
        return source, np.column_stack([np.full(k, source), seq0 + np.arange(k), rows])

    def send(self, data, topic, kind):
        return getattr(self, '_send_' + {wire.SAMPLES: 'samples', wire.PREDICT_REQUEST: 'request',
                                  wire.JOINT_STATES: 'state', wire.SST: 'sst',
                                  wire.PRIMARY_RELATIONS: 'relations'}[topic])(data, topic, kind)

    def _send_samples(self, data, topic, kind):
        node = self.node
        source, rows = self._sample_rows(data)
        if kind in ('duplicate', 'out_of_order'):
            last = self.sources.get(source, 0)
            if last < 2:                       # nothing to repeat yet: a fresh source's seq 1 is good
                kind = 'good'
            else:
                rows[:, 1] = last if kind == 'duplicate' else data.draw(st.integers(2, last), label='old seq')
                rows = rows[:1]
        elif kind == 'gap':
            skip = data.draw(st.integers(1, 50), label='skip')
            rows[:, 1] += skip
            self.gaps += skip
        elif kind == 'new_source':
            source, rows = self._sample_rows(data, source=data.draw(st.integers(13, 2 ** 31 - 1), label='source'),
                                             seq0=1)
        good = kind in ('good', 'gap', 'new_source')
        msg = table_msg(wire.SAMPLE, rows, 2) if good or kind in ('duplicate', 'out_of_order') \
            else mutate_table(data, wire.SAMPLE, 2, rows, kind)
        before, rej = node.samples_received, node.rejects.counts.get(topic, 0)
        self.pubs[topic].publish(msg)
        if good:
            assert self.spin_until(lambda: node.samples_received == before + len(rows)), \
                f'good samples not taken ({kind})'
            f = wire.SAMPLE.unpack(rows, 2)
            self.mirror.partial_fit(f['q'], f['tau'], sample_weight=f['w'])
            self.sources[source] = int(rows[-1, 1])
            self.good_samples += len(rows)
        else:
            self.expect_reject(node.rejects, topic, rej, kind)
            assert node.samples_received == before
        return not good

    def _send_request(self, data, topic, kind):
        k = data.draw(st.integers(1, 4), label='rows')
        rid = self.next_id
        self.next_id += 1
        q = draw_rows(data, k, 2, q=(floats(-3.2, 3.2), 2))
        rows = np.column_stack([np.full(k, rid), np.full(k, 11), np.full(k, -1), q])
        n_rep, rej = len(self.replies), self.node.rejects.counts.get(topic, 0)
        if kind == 'good':
            self.pubs[topic].publish(table_msg(wire.PREDICT_REQ, rows, 2))
            assert self.spin_until(lambda: any(m.data and m.data[0] == rid for m in self.replies[n_rep:])), \
                'no reply to a good request'
            reply = [m for m in self.replies[n_rep:] if m.data[0] == rid][0]
            tau = wire.PREDICT_REP.decode(reply, 2)[0][:, 1:]
            np.testing.assert_allclose(tau, self.mirror.predict(q), atol=1e-8)
        else:
            self.pubs[topic].publish(mutate_table(data, wire.PREDICT_REQ, 2, rows, kind))
            self.expect_reject(self.node.rejects, topic, rej, kind)
            self.spin_for(0.002)
            assert not any(m.data and m.data[0] == rid for m in self.replies[n_rep:]), 'a bad request was answered'

    def _send_state(self, data, topic, kind):
        msg, q, _, _ = joint_state_case(data, NAMES, kind)
        n_out, rej = len(self.learned), self.node.rejects.counts.get(topic, 0)
        self.pubs[topic].publish(msg)
        if kind == 'good':
            assert self.spin_until(lambda: len(self.learned) > n_out), 'no learned_torque for a good joint state'
            out = self.learned[-1]
            assert list(out.name) == NAMES and np.allclose(out.position, q)
            np.testing.assert_allclose(out.effort, self.mirror.predict(q[None, :])[0], atol=1e-8)
        else:
            self.expect_reject(self.node.rejects, topic, rej, kind)
            assert len(self.learned) == n_out

    def _send_sst(self, data, topic, kind):
        k = data.draw(st.integers(3, 8), label='rows')
        rows = draw_rows(data, k, 2, tau=(floats(-30, 30), 2))
        rej = self.node.rejects.counts.get(topic, 0)
        if kind == 'good':
            self.pubs[topic].publish(table_msg(wire.SST_TABLE, rows, 2))
            assert self.spin_until(lambda: self.node.sst_rows is not None
                                   and np.array_equal(self.node.sst_rows, rows)), 'good SST not taken'
            self.sst = rows
        else:
            self.pubs[topic].publish(mutate_table(data, wire.SST_TABLE, 2, rows, kind))
            self.expect_reject(self.node.rejects, topic, rej, kind)
            assert (self.sst is None and self.node.sst_rows is None) or np.array_equal(self.node.sst_rows, self.sst)

    def _send_relations(self, data, topic, kind):
        rows = self.relation_rows.copy()
        k = data.draw(st.integers(0 if kind == 'good' else 1, len(rows)), label='relations')
        rows = rows[:k]
        rej = self.node.rejects.counts.get(topic, 0)
        cols = _field_columns(wire.RELATIONS, 2)
        if kind == 'singular':
            rows[0, cols['A']] = 0.0
        elif kind == 'limits':                                               # lower >= upper
            rows[:, cols['lower']], rows[:, cols['upper']] = 1.0, 0.5
        if kind == 'good':
            self.pubs[topic].publish(table_msg(wire.RELATIONS, rows, 2))
            assert self.spin_until(lambda: self.node.relations == rows.tolist()), 'good relations not taken'
            self.relations = rows.tolist()
        else:
            msg = table_msg(wire.RELATIONS, rows, 2) if kind in ('singular', 'limits') \
                else mutate_table(data, wire.RELATIONS, 2, rows, kind)
            self.pubs[topic].publish(msg)
            self.expect_reject(self.node.rejects, topic, rej, kind)
            assert self.node.relations == (self.relations or [])

    def burst(self, rng, k):
        """k sample messages back to back (a tenth of them bad), in chunks the RELIABLE queue holds."""
        node = self.node
        for chunk in range(0, k, 500):
            before, rej = node.samples_received, node.rejects.counts.get(wire.SAMPLES, 0)
            good_rows = n_bad = 0
            for i in range(chunk, min(k, chunk + 500)):
                source = int(rng.choice([11, 12]))
                seq = self.sources.get(source, 0) + 1
                q, tau = rng.uniform(-3, 3, 2), rng.uniform(-30, 30, 2)
                rows = wire.SAMPLE.pack(2, source=source, seq=seq, w=rng.uniform(), tau=tau, q=q)
                if i % 10 == 9:
                    rows[0, 3 + int(rng.integers(4))] = float(rng.choice([1e300, -1e6, np.nan]))
                    n_bad += 1
                else:
                    self.mirror.partial_fit(rows[:, 5:7], rows[:, 3:5], sample_weight=rows[:, 2])
                    self.sources[source] = seq
                    good_rows += 1
                self.pubs[wire.SAMPLES].publish(table_msg(wire.SAMPLE, rows, 2))
            assert self.spin_until(lambda: node.samples_received == before + good_rows
                                   and node.rejects.counts.get(wire.SAMPLES, 0) == rej + n_bad, 30.0), \
                (node.samples_received - before, good_rows)
            self.good_samples += good_rows
            self.fig.rejected += n_bad
            self.fig.accepted += good_rows

    # ---------------------------------------------------------------- after
    def finish(self):
        from isl_ros.learners import load_learner
        node = self.node
        assert node.checkpoint() or not node._dirty
        model = load_learner(self.path)                 # read back what was saved: the same checks as a resume
        probe = np.random.default_rng(0).uniform(-3, 3, (50, 2))
        np.testing.assert_allclose(model.predict(probe), self.mirror.predict(probe), atol=1e-8)
        assert np.all(np.isfinite(model.predict(probe)))
        meta = model.meta
        assert meta['samples_applied'] == self.good_samples == node.samples_applied
        assert {int(k): v['last_seq'] for k, v in meta['sources'].items()} == self.sources
        assert node.sequence_gaps >= self.gaps
        assert (meta['sst'] is None and self.sst is None) or np.array_equal(meta['sst'], self.sst)
        assert meta['relations'] == (self.relations or [])
        assert node.rejects.total == self.fig.rejected, (node.rejects.counts, self.fig.rejected)
        return {'checkpoint_equals_mirror': True, 'rejected_by_topic': dict(node.rejects.counts)}


# ============================================================================================ arm
class ArmRig(Rig):
    """The simulated 2R (cheap settles: 200 Hz physics, 0.3 s settle limit)."""

    name = 'arm'
    REQUESTS = {wire.ARM_SETTLE_REQUEST: wire.SETTLE_REQ, wire.ARM_HOLD_REQUEST: wire.HOLD_REQ,
                wire.ARM_STEP_REQUEST: wire.STEP_REQ}
    topics = {wire.EFFORT_COMMANDS: ('good',) * 3 + ('length', 'nonfinite', 'implausible'),
              wire.ARM_SETTLE_REQUEST: table_kinds(wire.SETTLE_REQ),
              wire.ARM_HOLD_REQUEST: table_kinds(wire.HOLD_REQ) + ('outside_limits',),
              wire.ARM_STEP_REQUEST: table_kinds(wire.STEP_REQ) + ('long_duration',),
              wire.ARM_RESET: ('good', 'good', 'length', 'nonfinite', 'implausible', 'outside_limits')}

    def __init__(self, graph, tmp_path):
        super().__init__(graph, tmp_path)
        from isl_ros.nodes.arm import ArmNode
        self.node = graph.add(ArmNode, parameters={'robot': '2r', 'physics_rate': 200.0, 'settle_max_time': 0.3,
                                                   'settle_hold_time': 0.05})
        c = self.client
        self.pubs = {t: c.create_publisher(Float64MultiArray, t, wire.STATE if t in (wire.EFFORT_COMMANDS,
                                                                                   wire.ARM_RESET)
                                           else wire.ARM_REQUESTS) for t in self.topics}
        self.replies, self.states = [], []
        c.create_subscription(Float64MultiArray, wire.ARM_SETTLED, self.replies.append, wire.ARM_REQUESTS)
        c.create_subscription(JointState, wire.JOINT_STATES, self.states.append, wire.STATE)
        self.next_id = 1
        self.limits = self.node.sim.torque_limits
        self.wait_matched(list(self.pubs.values()))
        assert self.spin_until(lambda: len(self.states) > 0, 5.0)

    def send(self, data, topic, kind):
        node = self.node
        rej = node.rejects.counts.get(topic, 0)
        tau_before = node.sim.tau.copy()
        if topic == wire.EFFORT_COMMANDS:
            return self._command(data, kind, rej, tau_before)
        if topic == wire.ARM_RESET:
            return self._reset(data, kind, rej, tau_before)
        table = self.REQUESTS[topic]
        rid = self.next_id
        self.next_id += 1
        k = data.draw(st.integers(1, 3), label='rows')
        lo, hi = node.sim.lower, node.sim.upper
        if topic == wire.ARM_SETTLE_REQUEST:
            rows = np.column_stack([np.full(k, rid), draw_rows(data, k, 2, tau=(floats(-5, 5), 2))])
        elif topic == wire.ARM_HOLD_REQUEST:
            q = np.array([[data.draw(floats(lo[j] + 0.01, hi[j] - 0.01), label='q') for j in range(2)]
                          for _ in range(k)])
            rows = np.column_stack([np.full(k, rid), np.full(k, float(data.draw(st.booleans(), label='teleport'))),
                                    q, draw_rows(data, k, 2, tau_ff=(floats(-2, 2), 2))])
            if kind == 'outside_limits':
                rows[0, 2] = hi[0] + data.draw(floats(0.01, 50), label='beyond')
        else:
            rows = np.column_stack([np.full(k, rid), draw_rows(data, k, 2, duration=(floats(0, 0.03), 1),
                                                               tau=(floats(-5, 5), 2))])
            if kind == 'long_duration':
                rows[0, 1] = data.draw(floats(0.31, 999), label='duration')
        n_rep = len(self.replies)
        special = kind in ('outside_limits', 'long_duration')
        self.pubs[topic].publish(table_msg(table, rows, 2) if kind == 'good' or special
                                 else mutate_table(data, table, 2, rows, kind))
        mine = lambda: [m for m in self.replies[n_rep:] if m.data and m.data[0] == rid]  # noqa: E731
        if kind == 'good':
            assert self.spin_until(mine, 5.0), f'no reply to a good {topic}'
            got, _ = wire.SETTLED_REP.decode(mine()[0], 2)
            assert len(got) == k and np.all(np.isfinite(got))
            return False
        self.expect_reject(node.rejects, topic, rej, kind)
        assert not mine() and np.array_equal(node.sim.tau, tau_before), 'a bad request moved the arm'
        return True

    def _command(self, data, kind, rej, tau_before):
        node = self.node
        tau = [data.draw(floats(-50, 50), label='tau') for _ in range(2)]
        if kind == 'length':
            tau = tau[:data.draw(st.sampled_from([0, 1]), label='k')] if data.draw(st.booleans()) else tau + [0.0]
        elif kind == 'nonfinite':
            tau[data.draw(st.integers(0, 1))] = data.draw(st.sampled_from([math.nan, math.inf, -math.inf]))
        elif kind == 'implausible':
            tau[data.draw(st.integers(0, 1))] = data.draw(st.sampled_from([1e300, -1e300, 2e4, -1e5]))
        before = node.cmd_received
        self.pubs[wire.EFFORT_COMMANDS].publish(Float64MultiArray(data=[float(v) for v in tau]))
        if kind == 'good':
            assert self.spin_until(lambda: node.cmd_received == before + 1)
            np.testing.assert_allclose(node.sim.tau, np.clip(tau, -self.limits, self.limits))
            return False
        self.expect_reject(node.rejects, wire.EFFORT_COMMANDS, rej, kind)
        assert node.cmd_received == before and np.array_equal(node.sim.tau, tau_before), 'last command not kept'
        return True

    def _reset(self, data, kind, rej, tau_before):
        node = self.node
        lo, hi = node.sim.lower, node.sim.upper
        q = [data.draw(floats(lo[j] + 0.01, hi[j] - 0.01), label='q') for j in range(2)]
        if kind == 'good' and data.draw(st.booleans(), label='home'):
            q = []
        elif kind == 'length':
            q = q[:1] if data.draw(st.booleans()) else q + [0.0]
        elif kind == 'nonfinite':
            q[0] = math.nan
        elif kind == 'implausible':
            q[1] = data.draw(st.sampled_from([1e300, -1e6]))
        elif kind == 'outside_limits':
            q[0] = hi[0] + 0.5
        n_js = len(self.states)
        self.pubs[wire.ARM_RESET].publish(Float64MultiArray(data=[float(v) for v in q]))
        if kind == 'good':
            want = node.spec.home if not q else np.array(q)
            assert self.spin_until(lambda: any(np.allclose(m.position, want, atol=1e-9)
                                               for m in self.states[n_js:])), 'a good reset did not teleport'
            return False
        self.expect_reject(node.rejects, wire.ARM_RESET, rej, kind)
        return True

    def burst(self, rng, k):
        """k effort commands back to back (a third of them bad): the state stream keeps the newest (KEEP_LAST 10)."""
        node = self.node
        c0, r0 = node.cmd_received, node.rejects.total
        for i in range(k):
            tau = rng.uniform(-20, 20, 2)
            if i % 3 == 2:
                tau[int(rng.integers(2))] = float(rng.choice([np.nan, 1e300, -np.inf]))
            self.pubs[wire.EFFORT_COMMANDS].publish(Float64MultiArray(data=tau.tolist()))
        self.spin_for(0.5)
        taken, refused = node.cmd_received - c0, node.rejects.total - r0
        assert taken + refused <= k and taken <= k - k // 3 and refused <= k // 3
        self.fig.accepted += taken
        self.fig.rejected += refused
        self.burst_lost = k - taken - refused

    def finish(self):
        node = self.node
        assert np.all(np.isfinite(node.sim.tau)) and np.all(np.abs(node.sim.tau) <= self.limits + 1e-12)
        q, qd = node.sim.state()
        assert np.all(np.isfinite(q)) and np.all(np.isfinite(qd))
        good = Float64MultiArray(data=[1.0, 0.5])
        before = node.cmd_received
        self.pubs[wire.EFFORT_COMMANDS].publish(good)
        assert self.spin_until(lambda: node.cmd_received == before + 1), 'the arm takes no command after the fuzz'
        assert all(np.all(np.isfinite(m.position)) for m in self.states)
        return {'rejected_by_topic': dict(node.rejects.counts), 'burst_dropped_by_qos': getattr(self, 'burst_lost', 0)}


# ============================================================================================ compensator
class CompensatorRig(Rig):
    """A compensator in compensate mode following isl/model, torque limits [30, 10]; the witness reads every
    command and each must be the clamped Ĝ(q) of the model in use."""

    name = 'compensator'
    LIMITS = np.array([30.0, 10.0])
    REF_MUTATIONS = ('repeated_name', 'unknown_name', 'sizes', 'nonfinite', 'implausible', 'no_names')
    topics = {wire.JOINT_STATES: ('good',) * 4 + JS_MUTATIONS,
              '~/reference': ('good', 'good') + REF_MUTATIONS,
              '~/enable': ('good', 'good', 'bad_type'),
              wire.LEARNED_MODEL: ('good', 'good', 'other_joints', 'wrong_n', 'nan_model') + MODEL_MUTATIONS}

    def __init__(self, graph, tmp_path):
        super().__init__(graph, tmp_path)
        from std_msgs.msg import UInt8MultiArray
        from std_srvs.srv import SetBool
        from rclpy.parameter_client import AsyncParameterClient
        from isl_ros.nodes.compensator import CompensatorNode
        self.node = graph.add(CompensatorNode, parameters={
            'mode': 'compensate', 'model': '', 'joints': NAMES, 'torque_limits': self.LIMITS.tolist(),
            'state_timeout': 60.0, 'diagnostics_period': 0.5})
        c = self.client
        self.witness = TorqueWitness(c, limits={'/': self.LIMITS})
        self.pub_js = c.create_publisher(JointState, wire.JOINT_STATES, wire.STATE)
        self.pub_ref = c.create_publisher(JointState, '/compensator/reference', wire.STATE)
        self.pub_model = c.create_publisher(UInt8MultiArray, wire.LEARNED_MODEL, wire.LATCHED)
        self.enable = c.create_client(SetBool, '/compensator/enable')
        self.params = AsyncParameterClient(c, 'compensator')
        self.UInt8MultiArray, self.SetBool = UInt8MultiArray, SetBool
        self.wait_matched([self.pub_js, self.pub_ref, self.pub_model])
        assert self.spin_until(self.enable.service_is_ready, 5.0)
        assert self.spin_until(lambda: self.params.services_are_ready(), 5.0)
        self.model = None
        self.enabled = True
        self.q_ref = None
        self.n_cmds = 0
        self._publish_model(self._model(np.array([1.0, 2.0]), NAMES))
        assert self.spin_until(lambda: self.node.follower.revision == 1)
        self._send_good_state(np.array([0.1, 0.2]))          # q_ref latched

    # ---------------------------------------------------------------- helpers
    def _model(self, tau_home, names):
        from isl_ros.learners import make_learner
        m = make_learner('trig', 2, tau_home=list(tau_home))
        m.partial_fit(np.array([[0.3, -0.2], [1.0, 2.0], [-1.5, 0.5]]), np.array([[3.0, 1.0], [-2.0, 0.5],
                                                                                    [5.0, -1.0]]) + tau_home)
        m.meta = {'joint_names': list(names)}
        return m

    def _publish_model(self, model, raw=None):
        from isl_ros.ros.model_stream import model_bytes
        msg = self.UInt8MultiArray()
        msg.data = raw if raw is not None else model_bytes(model, model.meta)
        self.pub_model.publish(msg)
        if raw is None:
            self.model = model

    def expected(self, q):
        names = self.model.meta['joint_names']
        idx = [NAMES.index(nm) for nm in names]
        tau_model = self.model.predict(q[idx][None, :])[0]
        tau = np.empty(2)
        tau[idx] = tau_model
        return np.clip(tau, -self.LIMITS, self.LIMITS)

    def _send_good_state(self, q):
        msg = JointState(name=NAMES, position=[float(v) for v in q])
        msg.header.stamp.sec = 5
        k = len(self.witness.commands)
        self.pub_js.publish(msg)
        assert self.spin_until(lambda: len(self.witness.commands) > k)
        if self.q_ref is None:
            self.q_ref = q.copy()

    # ---------------------------------------------------------------- cases
    def send(self, data, topic, kind):
        return {wire.JOINT_STATES: self._state, '~/reference': self._reference, '~/enable': self._enable,
                wire.LEARNED_MODEL: self._model_case}[topic](data, kind)

    def _state(self, data, kind):
        node = self.node
        msg, q, _, _ = joint_state_case(data, NAMES, kind)
        k, rej, states = len(self.witness.commands), node.rejects.total, node.counts['states']
        self.pub_js.publish(msg)
        if kind == 'good':
            if not self.enabled:
                assert self.spin_until(lambda: node.counts['states'] == states + 1)
                self.spin_for(0.01)
                assert len(self.witness.commands) == k, 'a command while disabled'
                return False
            assert self.spin_until(lambda: len(self.witness.commands) > k), 'no command for a good state'
            np.testing.assert_allclose(self.witness.commands[-1][1], self.expected(q), atol=1e-9)
            if self.q_ref is None:
                self.q_ref = q.copy()
            return False
        assert self.spin_until(lambda: node.rejects.total == rej + 1), f'{kind} joint state not rejected'
        self.spin_for(0.005)
        assert node.rejects.total == rej + 1 and len(self.witness.commands) == k, 'a bad state commanded'
        return True

    def _reference(self, data, kind):
        node = self.node
        k = data.draw(st.integers(1, 2), label='joints')
        names = list(data.draw(st.permutations(NAMES), label='names'))[:k]
        pos = [data.draw(floats(-3, 3), label='q') for _ in names]
        if kind == 'repeated_name':
            names, pos = [names[0], names[0]], pos[:1] * 2
        elif kind == 'unknown_name':
            names[0] = 'elbow'
        elif kind == 'sizes':
            pos = pos + [0.0]
        elif kind == 'nonfinite':
            pos[0] = data.draw(st.sampled_from([math.nan, math.inf]))
        elif kind == 'implausible':
            pos[-1] = data.draw(st.sampled_from([1e6, -1e300, 100.5]))
        elif kind == 'no_names':
            names = []
        rej, refs = node.rejects.total, node.counts['references']
        self.pub_ref.publish(JointState(name=names, position=[float(v) for v in pos]))
        if kind == 'good':
            if self.q_ref is None and len(names) < len(NAMES):
                assert self.spin_until(lambda: node.rejects.total == rej + 1)   # no base to complete yet
                return True
            assert self.spin_until(lambda: node.counts['references'] == refs + 1), 'good reference not taken'
            if self.q_ref is None:
                self.q_ref = np.zeros(len(NAMES))
            for nm, v in zip(names, pos):
                self.q_ref[NAMES.index(nm)] = v
            np.testing.assert_allclose(node.q_ref, self.q_ref)
            return False
        assert self.spin_until(lambda: node.rejects.total == rej + 1), f'{kind} reference not rejected'
        assert self.q_ref is None and node.q_ref is None or np.allclose(node.q_ref, self.q_ref)
        return True

    def _enable(self, data, kind):
        from rclpy.parameter import Parameter
        if kind == 'bad_type':
            fut = self.params.set_parameters([Parameter('enabled', value=data.draw(
                st.sampled_from(['yes', '1', 'true']), label='value'))])
            assert self.spin_until(fut.done, 3.0)
            assert not fut.result().results[0].successful and self.node.enabled == self.enabled
            return True
        flag = data.draw(st.booleans(), label='enable')
        fut = self.enable.call_async(self.SetBool.Request(data=flag))
        assert self.spin_until(fut.done, 3.0) and fut.result().success
        if flag and not self.enabled:
            self.q_ref = None                                 # re-enabling latches the next configuration
        self.enabled = flag
        assert self.node.enabled == flag
        return False

    def _model_case(self, data, kind):
        from isl_ros.learners import make_learner
        from isl_ros.ros.model_stream import model_bytes
        node = self.node
        rev, rej = node.follower.revision, node.follower.rejected
        tau_home = np.array([data.draw(floats(-5, 5), label='tau_home') for _ in range(2)])
        if kind == 'good':
            self._publish_model(self._model(tau_home, data.draw(st.permutations(NAMES), label='order')))
            assert self.spin_until(lambda: node.follower.revision == rev + 1), 'good model not taken'
            return False
        if kind == 'other_joints':
            m = self._model(tau_home, ['x', 'y'])
            raw = model_bytes(m, m.meta)
        elif kind == 'wrong_n':
            m = make_learner('trig', 3)
            raw = model_bytes(m, {'joint_names': NAMES + ['joint3']})
        elif kind == 'nan_model':                  # valid file, absurd content: predicts beyond any plausible torque
            m = make_learner('trig', 2, tau_home=[1e300, 0.0])
            raw = model_bytes(m, {'joint_names': NAMES})
        else:
            good = model_bytes(self._model(tau_home, NAMES), {'joint_names': NAMES})
            raw = bad_model_bytes(good, kind, data)
        self._publish_model(None, raw)
        assert self.spin_until(lambda: node.follower.rejected == rej + 1), f'{kind} model not rejected'
        assert node.follower.revision == rev
        return True

    # ---------------------------------------------------------------- after
    def burst(self, rng, k):
        """k joint states back to back, a third of them bad: KEEP_LAST 10 keeps the newest; no bad one commands."""
        node = self.node
        s0, r0 = node.counts['states'], node.rejects.total
        for i in range(k):
            q = rng.uniform(-3, 3, 2)
            if i % 3 == 2:
                q[int(rng.integers(2))] = float(rng.choice([np.nan, 1e300, -np.inf, 1e6]))
            self.pub_js.publish(JointState(name=NAMES, position=q.tolist()))
        self.spin_for(0.5)
        self.fig.accepted += node.counts['states'] - s0
        self.fig.rejected += node.rejects.total - r0

    def finish(self):
        node = self.node
        if not self.enabled:
            fut = self.enable.call_async(self.SetBool.Request(data=True))
            assert self.spin_until(fut.done, 3.0)
            self.enabled = True
        self._send_good_state(np.array([0.3, 0.4]))          # alive and commanding
        np.testing.assert_allclose(self.witness.commands[-1][1], self.expected(np.array([0.3, 0.4])), atol=1e-9)
        assert self.witness.violations() == []
        assert len(self.witness.commands) == node.counts['commands_sent']
        return {'commands_checked': len(self.witness.commands), 'rejected_by_topic': dict(node.rejects.counts),
                'models_rejected': node.follower.rejected}


# ============================================================================================ babbler, discovery
class _ArmClientRig(Rig):
    """A node that drives the real arm through an ArmClient, fuzzed while it works: bad joint states and arm
    replies, foreign-id replies (well-formed, somebody else's: ignored).  Every torque it requests is read by
    the witness; it must go on working."""

    def _arm(self):
        from isl_ros.nodes.arm import ArmNode
        self.arm = self.g.add(ArmNode, parameters={'robot': '2r'})
        c = self.client
        self.witness = TorqueWitness(c, limits={'/': self.arm.sim.torque_limits})
        self.pubs = {wire.JOINT_STATES: c.create_publisher(JointState, wire.JOINT_STATES, wire.STATE),
                     wire.ARM_SETTLED: c.create_publisher(Float64MultiArray, wire.ARM_SETTLED, wire.ARM_REQUESTS)}

    def _counter(self, topic):
        return self.node.rejects

    def _settled_case(self, data, kind):
        k = data.draw(st.integers(1, 3), label='rows')
        rid = data.draw(st.integers(wire.CLIENT_IDS + 10 ** 6, wire.CLIENT_IDS + 2 * 10 ** 6), label='id')
        rows = np.column_stack([np.full(k, rid), np.zeros(k), np.zeros(k), np.full(k, 1.0),
                                draw_rows(data, k, 2, q=(floats(-3, 3), 2), qd=(floats(-1, 1), 2),
                                          tau=(floats(-5, 5), 2))])
        return table_msg(wire.SETTLED_REP, rows, 2) if kind == 'foreign_id' \
            else mutate_table(data, wire.SETTLED_REP, 2, rows, kind)

    def send(self, data, topic, kind):
        if topic == wire.JOINT_STATES:
            msg = joint_state_case(data, NAMES, kind)[0]
        elif topic == wire.ARM_SETTLED:
            msg = self._settled_case(data, kind)
        else:
            msg = self.case(data, topic, kind)
        counter = self._counter(topic)
        rej = counter.counts.get(topic, 0)
        before = getattr(self.node, '_relations', None)
        self.pubs[topic].publish(msg)
        if kind == 'good' and topic == wire.PRIMARY_RELATIONS:
            # latched (KEEP_LAST 1): a good set must be taken before the next case could replace it unread
            assert self.spin_until(lambda: self.node._relations is not before), 'a good relation set was not taken'
        if kind in ('foreign_id', 'good'):
            self.spin_for(0.01)
            assert counter.counts.get(topic, 0) == rej, f'a good {topic} message was rejected'
            return False
        self.expect_reject(counter, topic, rej, kind)
        return True

    def check_torques(self):
        bad = self.witness.violations()
        assert not bad, bad[:3]
        assert self.witness.requests, 'the node requested nothing'


class BabblerRig(_ArmClientRig):
    """Babbler (Direction Sampling, BCTS on) + arm + trig learner, fuzzed while it babbles."""

    name = 'babbler'
    topics = {wire.JOINT_STATES: JS_MUTATIONS,
              wire.ARM_SETTLED: ('foreign_id',) + tuple(k for k in TABLE_MUTATIONS_NONEMPTY),
              wire.SAMPLES: TABLE_MUTATIONS_NONEMPTY,       # other sources' samples feed its replica
              wire.SST: ('good',) + tuple(k for k in TABLE_MUTATIONS_NONEMPTY),
              wire.PRIMARY_RELATIONS: ('good',) + tuple(k for k in TABLE_MUTATIONS_NONEMPTY)}
    handle_timeout = 5.0

    def __init__(self, graph, tmp_path):
        super().__init__(graph, tmp_path)
        from isl_ros.nodes.babbler import BabblerNode
        from isl_ros.nodes.learner import LearnerNode
        self._arm()
        self.learner = graph.add(LearnerNode, parameters={'learner': 'trig', 'n_joints': 2, 'checkpoint_period': 0.0})
        self.node = graph.add(BabblerNode, parameters={
            'mode': 'direction_sampling', 'n_joints': 2, 'sst_samples': 15, 'sst_torque_box': [20.0, 8.0],
            'bcts': True, 'seed': 1, 'use_latched_sst': False})
        c = self.client
        self.samples = []
        c.create_subscription(Float64MultiArray, wire.SAMPLES, self.samples.append, wire.RELIABLE)
        for t in (wire.SAMPLES, wire.SST, wire.PRIMARY_RELATIONS):
            self.pubs[t] = c.create_publisher(Float64MultiArray, t, wire.RELIABLE if t == wire.SAMPLES
                                              else wire.LATCHED)
        assert self.spin_until(lambda: self.node.state == 'babble', 60.0), self.node.state
        self.sst = self.node.sst
        self.relation_rows = good_relation_rows()
        self.relations = None
        self.samples_at_start = self.node.counts['samples']

    def case(self, data, topic, kind):
        if topic == wire.SAMPLES:        # another source's samples (a fleet's babbler), malformed
            k = data.draw(st.integers(1, 3), label='rows')
            rows = np.column_stack([np.full(k, 77), 1 + np.arange(k),
                                    draw_rows(data, k, 2, w=(floats(0, 1), 1), tau=(floats(-5, 5), 2),
                                              q=(floats(-3, 3), 2))])
            return mutate_table(data, wire.SAMPLE, 2, rows, kind)
        if topic == wire.SST:
            rows = draw_rows(data, data.draw(st.integers(3, 6), label='rows'), 2, tau=(floats(-5, 5), 2))
            return table_msg(wire.SST_TABLE, rows, 2) if kind == 'good' \
                else mutate_table(data, wire.SST_TABLE, 2, rows, kind)
        rows = self.relation_rows[:data.draw(st.integers(1, len(self.relation_rows)), label='relations')]
        if kind == 'good':
            self.relations = len(rows)
            return table_msg(wire.RELATIONS, rows, 2)
        return mutate_table(data, wire.RELATIONS, 2, rows, kind)

    def finish(self):
        node = self.node
        k = node.counts['samples']
        assert self.spin_until(lambda: node.counts['samples'] >= k + 5, 20.0), 'the babbler stopped babbling'
        assert node.state == 'babble' and node.sst is self.sst, 'the SST it explored was replaced'
        if self.relations is not None:
            assert len(node._relations) == self.relations
        own = [m for m in self.samples      # the topic also carries the rig's malformed ones (source 77)
               if len(m.data) and m.layout.dim and m.layout.dim[0].label == wire.SAMPLE.name
               and m.data[0] == node.source]
        assert own, 'the babbler sent no samples'
        for m in own:                     # every sample it sent: within the contract, q inside the joint limits
            rows, _ = wire.SAMPLE.decode(m, 2)
            f = wire.SAMPLE.unpack(rows, 2)
            assert np.all(f['q'] >= self.arm.sim.lower - 1e-6) and np.all(f['q'] <= self.arm.sim.upper + 1e-6)
        probe = np.random.default_rng(1).uniform(-3, 3, (20, 2))
        assert np.all(np.isfinite(self.learner.model.predict(probe)))
        self.check_torques()
        return {'samples_during_fuzz': node.counts['samples'] - self.samples_at_start,
                'rejected_by_topic': dict(node.rejects.counts), 'requests_checked': len(self.witness.requests)}


class DiscoveryRig(_ArmClientRig):
    """symmetry_discovery (Alg. 3 profiles, 2 targets) + arm, fuzzed while it discovers; it must finish."""

    name = 'symmetry_discovery'
    topics = {wire.JOINT_STATES: JS_MUTATIONS,
              wire.ARM_SETTLED: ('foreign_id',) * 2 + tuple(k for k in TABLE_MUTATIONS_NONEMPTY)}
    handle_timeout = 8.0

    def __init__(self, graph, tmp_path):
        super().__init__(graph, tmp_path)
        from isl_ros.nodes.symmetry_discovery import SymmetryDiscoveryNode
        self._arm()
        self.node = graph.add(SymmetryDiscoveryNode, parameters={'n_targets': 2, 'n_pr': 2, 'sst_samples': 10,
                                                                 'sst_torque_box': [20.0, 8.0], 'seed': 0})
        self.relations = []
        self.client.create_subscription(Float64MultiArray, wire.PRIMARY_RELATIONS, self.relations.append,
                                        wire.LATCHED)
        assert self.spin_until(lambda: self.node.state not in ('wait_graph', 'home'), 30.0), self.node.state

    complete = False          # True (the bench): wait until discovery is done and has published its relations

    def finish(self):
        node = self.node
        k = node.arm.counters['requests']
        assert self.spin_until(lambda: node.arm.counters['requests'] >= k + 5 or node.state == 'done', 20.0), \
            'discovery stopped working'
        assert node.state != 'error', node.reason
        out = {'rejected_by_topic': dict(node.rejects.counts), 'requests_checked': len(self.witness.requests)}
        if self.complete:
            assert self.spin_until(lambda: node.state in ('done', 'error'), 300.0), node.state
            assert node.state == 'done', node.reason
            assert self.spin_until(lambda: self.relations, 5.0), 'no relation set published'
            wire.RELATIONS.decode(self.relations[-1], 2)
            out['relations'] = len(node.published)
        self.check_torques()
        return out


# ============================================================================================ recorder, replay
class RecorderRig(Rig):
    """The recorder takes every message as it is (it never decodes): each one, malformed or not, must be in
    the bag, byte for byte, and the bag must be readable."""

    name = 'recorder'
    topics = {t: ('good',) + TABLE_MUTATIONS for t in (wire.SAMPLES, wire.SST, wire.PRIMARY_RELATIONS)}
    TABLES = {wire.SAMPLES: wire.SAMPLE, wire.SST: wire.SST_TABLE, wire.PRIMARY_RELATIONS: wire.RELATIONS}

    def __init__(self, graph, tmp_path):
        super().__init__(graph, tmp_path)
        from isl_ros.nodes.recorder import RecorderNode
        self.out = str(tmp_path / 'fuzz_bag')
        self.node = graph.add(RecorderNode, parameters={'out': self.out, 'topics': [wire.SAMPLES, wire.SST,
                                                                                   wire.PRIMARY_RELATIONS]})
        c = self.client
        self.pubs = {t: c.create_publisher(Float64MultiArray, t, wire.RELIABLE if t == wire.SAMPLES else wire.LATCHED)
                     for t in self.topics}
        self.sent = {t: [] for t in self.topics}
        self.wait_matched(list(self.pubs.values()))

    def send(self, data, topic, kind):
        table = self.TABLES[topic]
        if topic == wire.PRIMARY_RELATIONS:
            rows = good_relation_rows()[:1]
        else:
            k = data.draw(st.integers(1, 3), label='rows')
            rows = draw_rows(data, k, 2, **{f: (floats(-3, 3), {'n': 2}.get(w, w)) for f, w in table.fields})
        msg = table_msg(table, rows, 2) if kind == 'good' else mutate_table(data, table, 2, rows, kind)
        topic_fq = '/' + topic
        before = self.node.counts.get(topic_fq, 0)
        self.pubs[topic].publish(msg)
        assert self.spin_until(lambda: self.node.counts.get(topic_fq, 0) == before + 1), f'{kind} not recorded'
        self.sent[topic].append(msg)
        return False

    def finish(self):
        from isl_ros import bag
        self.node.close()
        reader = bag.open_reader(self.out)
        got = {}
        for topic, msgtype, _, raw in bag.messages(reader):
            got.setdefault(topic.lstrip('/'), []).append(bag.typestore().deserialize_cdr(raw, msgtype))
        reader.close()
        for topic, msgs in self.sent.items():
            back = got.get(topic, [])
            assert len(back) == len(msgs), (topic, len(back), len(msgs))
            for a, b in zip(msgs, back):
                assert [d.label for d in a.layout.dim] == [d.label for d in b.layout.dim]
                np.testing.assert_array_equal(np.asarray(a.data), np.asarray(b.data))   # NaN == NaN here
        return {'recorded': {t: len(m) for t, m in self.sent.items()}}


class ReplayRig(Rig):
    """The replay node reads the learner's progress from /diagnostics: garbage counts are rejected, counted,
    and never move its idea of how many samples the learner has."""

    name = 'replay'
    BAD = ('nan', '', '1e300', '12abc', '-5', '9' * 400, '٣', ' 7', '0x10')
    topics = {wire.DIAGNOSTICS: ('good',) * 3 + tuple(f'bad:{i}' for i in range(len(BAD))) + ('no_key', 'other_status')}

    def __init__(self, graph, tmp_path):
        super().__init__(graph, tmp_path)
        from diagnostic_msgs.msg import DiagnosticArray
        from isl_ros import bag
        from isl_ros.nodes.replay import ReplayNode
        path = str(tmp_path / 'replay_bag')
        with bag.BagWriter(path) as w:
            w.add_topic('/isl/samples', 'std_msgs/msg/Float64MultiArray')
            ts = bag.typestore()
            for i in range(3):
                rows = wire.SAMPLE.pack(2, source=5, seq=i + 1, w=1.0, tau=[0.0, 0.0], q=[0.1, 0.2])
                m = ts.types['std_msgs/msg/Float64MultiArray'](
                    layout=ts.types['std_msgs/msg/MultiArrayLayout'](dim=[
                        ts.types['std_msgs/msg/MultiArrayDimension'](label=wire.SAMPLE.name, size=1, stride=7),
                        ts.types['std_msgs/msg/MultiArrayDimension'](label='columns', size=7, stride=7)],
                        data_offset=0), data=rows.ravel())
                w.write('/isl/samples', i + 1, ts.serialize_cdr(m, 'std_msgs/msg/Float64MultiArray'))
        self.node = graph.add(ReplayNode, parameters={'bag': path, 'wait_timeout': 0.0})
        self.DiagnosticArray = DiagnosticArray
        self.pub = self.client.create_publisher(DiagnosticArray, wire.DIAGNOSTICS, 50)
        self.wait_matched([self.pub])
        self.received = None

    def send(self, data, topic, kind):
        from diagnostic_msgs.msg import DiagnosticStatus, KeyValue
        node = self.node
        value = str(data.draw(st.integers(0, 10 ** 9), label='count'))
        if kind.startswith('bad:'):
            value = self.BAD[int(kind[4:])]
        values = [] if kind == 'no_key' else [KeyValue(key='samples_received', value=value)]
        name = 'isl_ros/babbler' if kind == 'other_status' else 'isl_ros/learner'
        msg = self.DiagnosticArray(status=[DiagnosticStatus(name=name, values=values)])
        rej = node.rejects.total
        self.pub.publish(msg)
        if kind in ('good', 'other_status'):
            if kind == 'good':
                self.received = max(self.received or -1, int(value))
                assert self.spin_until(lambda: node.learner_received == self.received), 'a good count was not read'
            else:
                self.spin_for(0.01)
            assert node.rejects.total == rej
            return False
        assert self.spin_until(lambda: node.rejects.total == rej + 1), f'{kind} count not rejected'
        assert node.learner_received == self.received
        return True

    def finish(self):
        assert self.node.state == 'waiting'           # no learner here: it waits, nothing was replayed
        return {'rejected_by_topic': dict(self.node.rejects.counts)}
