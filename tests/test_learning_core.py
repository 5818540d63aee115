"""The learning core (what a sample does to Ĝ) and the babbler's replica of the learner, without ROS.

The replica must end with exactly the learner's model: from the learner's published model
(its bytes, as on ``isl/model``) plus the samples after it, through relation changes,
resumes and restarts; with two sample sources the copies agree up to the order in which
each learned the other's samples.
"""
import numpy as np
import pytest

from isl_ros import wire
from isl_ros.learners import load_learner
from isl_ros.learners.model_file import ModelBytes
from isl_ros.learning_core import CoreConfig, LearningCore
from isl_ros.replica import Replica
from isl_ros.symmetry import analytic, augment_batch, relations_to_rows

LIM = (np.full(2, -np.pi), np.full(2, np.pi))
RELATIONS = relations_to_rows(analytic.primary_relations_2r(False), *LIM)
KINDS = {'trig': {}, 'llm': {'radius': 0.3, 'sigma': 0.15},
         'llm_rls': {'radius': 0.3, 'sigma': 0.15, 'local_fit': 'rls'}}
A, B = 11, 22                           # two sample sources


def g2(Q):
    """A 2R-like gravity torque (closed form): the samples' torques."""
    return np.column_stack([3 * np.cos(Q[:, 0]) + np.cos(Q[:, 0] + Q[:, 1]), np.cos(Q[:, 0] + Q[:, 1])])


def rows_for(source, seqs, seed):
    Q = np.random.default_rng(seed).uniform(-np.pi, np.pi, (len(seqs), 2))
    return wire.SAMPLE.pack(2, source=source, seq=seqs, w=np.linspace(0.5, 1, len(seqs)), tau=g2(Q), q=Q)


def make_core(kind='trig', relation_mode='augment'):
    cfg = CoreConfig(kind=kind.split('_')[0], hyper=KINDS[kind], relation_mode=relation_mode)
    core = LearningCore(cfg)
    core.create(2, np.array([0.5, -0.2]))
    return core


def learn(core, rows):
    for row in np.atleast_2d(rows):
        core.learn_rows(wire.SAMPLE.unpack(row[None, :], 2))


def published(core):
    """The core's model as the learner publishes it: the bytes of its model file, loaded back."""
    import os
    import tempfile
    with tempfile.TemporaryDirectory() as d:
        path = os.path.join(d, 'model.npz')
        core.model.save(path, meta=dict(core.meta(), n_joints=core.n))
        data = open(path, 'rb').read()
    return load_learner(ModelBytes(data, 'isl/model'))


def same_model(a, b):
    """Exactly the same state: every array of the model file, and the predictions."""
    pa, pb = a._arrays(), b._arrays()
    assert pa.keys() == pb.keys()
    for k in pa:
        assert np.array_equal(pa[k], pb[k]), k
    Q = np.random.default_rng(9).uniform(-np.pi, np.pi, (40, 2))
    assert np.array_equal(a.predict(Q), b.predict(Q))


@pytest.mark.parametrize('kind,mode', [(k, 'augment') for k in KINDS] + [('trig', 'basis')])
def test_core_learns_a_sample_and_its_partners_as_the_learner_did(kind, mode):
    """learn_rows = partial_fit of the sample, then of its related samples (augment), row by row;
    a batch of rows gives the same model."""
    core = make_core(kind, mode)
    core.set_relations(RELATIONS)
    ref_core = make_core(kind, mode)
    ref_core.set_relations(RELATIONS)            # basis: the same confinement
    ref = ref_core.model
    rows = rows_for(A, range(1, 31), 1)
    learn(core, rows)
    f = wire.SAMPLE.unpack(rows, 2)
    rels = core.relations_obj
    for q, tau, w in zip(f['q'], f['tau'], f['w']):
        ref.partial_fit(q[None], tau[None], sample_weight=[w])
        if mode == 'augment':
            Qa, Ta, Wa = augment_batch(q[None], tau[None], [w], rels, *LIM)
            ref.partial_fit(Qa, Ta, sample_weight=Wa)
    same_model(core.model, ref)
    assert core.samples_applied == 30 and core.augmented_samples == (30 * 7 if mode == 'augment' else 0)
    assert core.sources[A] == {'last_seq': 30, 'gaps': 0, 'restarts': 0}
    batch = make_core(kind, mode)           # all rows in one message: the same model
    batch.set_relations(RELATIONS)
    batch.learn_rows(f)
    same_model(batch.model, ref)
    assert batch.sources == core.sources and batch.augmented_samples == core.augmented_samples


@pytest.mark.parametrize('kind,mode', [('trig', 'augment'), ('llm', 'augment'), ('llm_rls', 'augment'),
                                       ('trig', 'basis')])
def test_a_published_model_continues_exactly_like_the_learner(kind, mode):
    """Bytes -> model -> resume, then the same samples: the same model, bit for bit."""
    learner = make_core(kind, mode)
    learn(learner, rows_for(A, range(1, 21), 2))
    learner.set_relations(RELATIONS)
    if mode == 'basis':
        assert learner.model.restricted and len(learner.basis_rows) == 7
    copy = LearningCore(CoreConfig.from_meta(learner.meta()))
    copy.resume(published(learner), evaluate=False)
    assert copy.config.relation_settings() == learner.config.relation_settings()
    assert copy.basis_rows == learner.basis_rows and copy.relations == learner.relations
    more = rows_for(A, range(21, 61), 3)
    learn(learner, more)
    learn(copy, more)
    same_model(copy.model, learner.model)
    assert copy.sources == learner.sources and copy.samples_applied == learner.samples_applied == 60


def stream(learner, replica, rows, delay, events=(), model_lag=3):
    """The learner gets each row ``delay`` rows after the replica and publishes its model after
    every 7th row the replica sent, which reaches the replica ``model_lag`` rows later;
    ``events`` {index: callable(learner)} happen in the learner."""
    inbox, models = [], []
    for i, row in enumerate(np.atleast_2d(rows)):
        replica.learn(row[None, :])
        inbox.append(row)
        if i >= delay:
            learn(learner, inbox.pop(0))
            if i in events:
                events[i](learner)
        if i % 7 == 0:
            models.append((i + model_lag, published(learner)))
        while models and models[0][0] <= i:
            replica.on_model(models.pop(0)[1])
        if replica.ready:
            replica.predict(row[4:6] * 0.5)
    for row in inbox:
        learn(learner, row)
    for _, model in models:
        replica.on_model(model)
    replica.on_model(published(learner))


@pytest.mark.parametrize('kind', list(KINDS))
def test_replica_follows_the_learner_exactly_through_a_relation_change(kind):
    """The replica starts from the learner's model, learns its own samples at once and syncs
    when the learner's relations change between two of its samples: the same model at the end."""
    learner = make_core(kind)
    learn(learner, rows_for(B, range(1, 6), 4))         # learned before the replica started
    replica = Replica(A)
    replica.on_model(published(learner))
    rows = rows_for(A, range(1, 81), 5)
    stream(learner, replica, rows, delay=3, events={30: lambda c: c.set_relations(RELATIONS)})
    same_model(replica.core.model, learner.model)
    assert replica.syncs == 2                           # the first model, the relation change
    assert replica.core.relations == learner.relations and learner.augmented_samples > 0
    assert replica.checks > 5 and replica.max_diff == 0.0
    assert len(replica.buffer) == 0 and replica.core.sources == learner.sources


def test_replica_follows_a_trig_basis_confined_in_the_learner():
    learner = make_core('trig', 'basis')
    replica = Replica(A)
    replica.on_model(published(learner))
    stream(learner, replica, rows_for(A, range(1, 61), 6), delay=2, events={25: lambda c: c.set_relations(RELATIONS)})
    assert learner.model.restricted and replica.core.model.restricted
    same_model(replica.core.model, learner.model)
    assert replica.core.basis_rows == learner.basis_rows and replica.max_diff == 0.0


def test_replica_of_a_resumed_learner_and_a_restarted_source():
    """The learner resumed a checkpoint that holds this babbler's earlier run (seq up to 40);
    the new run starts again at seq 1: the replica tells its rows apart by the restart count."""
    learner = make_core('llm_rls')
    learn(learner, rows_for(A, range(1, 41), 7))
    resumed = LearningCore(learner.config)
    resumed.resume(published(learner))
    replica = Replica(A)
    replica.on_model(published(resumed))
    stream(resumed, replica, rows_for(A, range(1, 31), 8), delay=4, events={12: lambda c: c.set_relations(RELATIONS)})
    same_model(replica.core.model, resumed.model)
    assert resumed.sources[A] == {'last_seq': 30, 'gaps': 0, 'restarts': 1} == replica.core.sources[A]
    assert replica.syncs == 2 and replica.max_diff == 0.0


def test_a_late_model_from_before_the_restart_confirms_none_of_the_new_rows():
    """A model published before the learner heard the new run (seq 1, 2, ... again) arrives late:
    by seq alone it would seem to hold the new rows 1..10; by (restarts, seq) it holds none, so a
    sync to a later model (relations changed) replays them."""
    learner = make_core('trig')
    learn(learner, rows_for(A, range(1, 41), 13))
    resumed = LearningCore(learner.config)
    resumed.resume(published(learner))
    stale = published(resumed)
    replica = Replica(A)
    replica.on_model(published(resumed))
    rows = rows_for(A, range(1, 11), 14)
    replica.learn(rows)
    replica.on_model(stale)
    assert len(replica.buffer) == 10
    learn(resumed, rows[:3])
    resumed.set_relations(RELATIONS)
    replica.on_model(published(resumed))
    learn(resumed, rows[3:])
    assert replica.syncs == 2
    same_model(replica.core.model, resumed.model)


def test_replica_syncs_when_the_learner_goes_back_to_a_checkpoint():
    learner = make_core('trig')
    replica = Replica(A)
    replica.on_model(published(learner))
    stream(learner, replica, rows_for(A, range(1, 21), 9), delay=1)
    checkpoint = published(learner)
    rows = rows_for(A, range(21, 41), 10)
    stream(learner, replica, rows, delay=1)
    replica.on_model(checkpoint)                        # the learner restarted from an older file
    assert replica.syncs == 2
    assert replica.core.samples_applied == 20


@pytest.mark.parametrize('kind', ['trig', 'llm_rls'])
def test_fleet_two_sources_one_learner_each_replica_learns_the_others(kind):
    """Two babblers (sources A and B) and one learner: each replica learns its own samples at
    once and the other's as they arrive; the learner gets them in yet another order.  All
    learn the same samples; trig ends equal up to rounding (least squares does not depend on
    the order), the LLM also where the order decides which sample inserts a prototype."""
    learner = make_core(kind)
    ra, rb = Replica(A), Replica(B)
    for r in (ra, rb):
        r.on_model(published(learner))
    rows_a, rows_b = rows_for(A, range(1, 61), 11), rows_for(B, range(1, 61), 12)
    for i in range(60):
        ra.learn(rows_a[i:i + 1])
        rb.learn(rows_b[i:i + 1])
        learn(learner, rows_b[i:i + 1])                 # the learner hears B first
        learn(learner, rows_a[i:i + 1])
        if i >= 2:                                      # each replica hears the other two rows late
            ra.learn(rows_b[i - 2:i - 1])
            rb.learn(rows_a[i - 2:i - 1])
        if i % 10 == 0:
            for r in (ra, rb):
                r.on_model(published(learner))
    ra.learn(rows_b[58:])
    rb.learn(rows_a[58:])
    for r in (ra, rb):
        r.on_model(published(learner))
        assert r.core.samples_applied == learner.samples_applied == 120
        assert r.core.sources == learner.sources and r.others == 60 and r.syncs == 1
        assert len(r.buffer) == 0
    Q = np.random.default_rng(3).uniform(-np.pi, np.pi, (100, 2))
    diff = max(np.abs(r.core.model.predict(Q) - learner.model.predict(Q)).max() for r in (ra, rb))
    if kind == 'trig':
        assert diff < 1e-9, diff
    else:
        assert diff > 0 and ra.core.model.n_prototypes > 0     # an order effect, not equality


@pytest.mark.parametrize('kind', ['trig', 'llm_rls'])
def test_replica_without_peer_samples_takes_another_sources_rows_from_the_learners_model(kind):
    """``peers`` false (the babbler's ``peer_samples:=false``: no subscription to isl/samples):
    the replica learns only its own rows; when the learner's model holds rows of another source
    it lacks, the replica takes that model over and replays its own unconfirmed rows."""
    learner = make_core(kind)
    replica = Replica(A, peers=False)
    replica.on_model(published(learner))
    stream(learner, replica, rows_for(A, range(1, 31), 15), delay=2)
    assert replica.syncs == 1                           # one source: the first model only
    learn(learner, rows_for(B, range(1, 6), 16))         # another source the replica never hears
    own = rows_for(A, range(31, 36), 17)
    replica.learn(own)
    replica.on_model(published(learner))                 # holds B's rows, not yet A's 31..35
    assert replica.syncs == 2
    assert replica.core.sources[B] == learner.sources[B] and len(replica.buffer) == 5
    learn(learner, own)
    replica.on_model(published(learner))
    assert replica.syncs == 2 and len(replica.buffer) == 0
    same_model(replica.core.model, learner.model)
