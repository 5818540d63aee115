"""What the learner does to a sample, in one plain class shared by every copy of the learner (no ROS).

:class:`LearningCore` owns the estimate Ĝ and everything a sample changes: per-source
sequence bookkeeping, the online update (Eq. 4, Alg. 1 l. 20), primary-relation
augmentation (n_sym samples from one, Sec. IV-B) and the confinement of the trig basis by
exact relations.  Two copies run it:

* the learner node (``nodes/learner.py``), the source of the published model
  (``isl/model``), ``learned_torque``, the predict replies and the checkpoints;
* the babbler's replica (:class:`isl_ros.replica.Replica`), the estimate Alg. 1 l. 13
  reads, updated with each sample before the next target is generated.

Both start from the same state (the replica from the learner's model and the meta
written by :meth:`LearningCore.meta`) and apply the same samples with the same code, so
they cannot drift apart.
"""
from dataclasses import dataclass, field

import numpy as np

from isl_ros.learners import make_learner
from isl_ros.learners.trig import relation_subspaces
from isl_ros.symmetry import augment, relations_from_rows

RELATION_MODES = ('augment', 'basis')


@dataclass(frozen=True)
class CoreConfig:
    """How a core learns: the regressor (``kind`` and its hyper-parameters, for a fresh model)
    and how primary relations are used (``relation_mode`` 'augment' or 'basis')."""

    kind: str = 'llm'
    hyper: dict = field(default_factory=dict)
    use_relations: bool = True
    relation_mode: str = 'augment'
    relation_tolerance: float = 0.05

    def relation_settings(self):
        """The part a replica must share with the learner (stored in the model's meta as ``core``)."""
        return {'use_relations': bool(self.use_relations), 'relation_mode': self.relation_mode,
                'relation_tolerance': float(self.relation_tolerance)}

    @classmethod
    def from_meta(cls, meta):
        """The config stored in a model's meta (the learner's defaults where a key is missing)."""
        s = dict((meta or {}).get('core') or {})
        return cls(kind=(meta or {}).get('learner', 'llm'), use_relations=bool(s.get('use_relations', True)),
                   relation_mode=s.get('relation_mode', 'augment'),
                   relation_tolerance=float(s.get('relation_tolerance', 0.05)))


def _no_log(level, text):
    return None


def sources_key(sources):
    """The per-source bookkeeping as a comparable value: ((source, restarts, last_seq), ...)."""
    return tuple(sorted((int(s), int(st.get('restarts', 0)), int(st.get('last_seq', 0)))
                        for s, st in sources.items()))


class LearningCore:
    """The model Ĝ and the learning state a sample changes.

    ``log(level, text)`` (level 'info', 'warning' or 'error') reports what happened;
    ``revision`` counts the changes (the learner checkpoints when it moved on).
    """

    def __init__(self, config, log=None):
        self.config = config
        self.log = log or _no_log
        self.model = None
        self.n = None
        self.sources = {}               # sample source id -> {'last_seq', 'gaps', 'restarts'}
        self.samples_applied = self.augmented_samples = 0
        self.relations = []             # the rows of isl/primary_relations received (what meta stores)
        self.relations_obj, self.lower, self.upper = [], None, None
        self.basis_rows = []            # relation_mode 'basis': the rows of the relations the basis obeys
        self.relations_rejected = 0
        self.revision = 0

    # ---------------------------------------------------------------- state
    def create(self, n, tau_home):
        """A fresh model for n joints: Ĝ(q) = tau_home for every q (Alg. 1 l. 2)."""
        c = self.config
        self.model = make_learner(c.kind, n, tau_home=tau_home, **c.hyper)
        self.n = int(n)
        self.revision += 1
        self._apply_basis()

    def resume(self, model, meta=None, evaluate=True):
        """Take over a loaded model and the learning state its ``meta`` stores.

        The relations in the meta are used again; with ``evaluate`` (the learner resuming
        a checkpoint) those the basis does not obey yet are checked against the samples
        as on arrival; without (a replica) the basis is exactly the stored one.
        """
        meta = dict(getattr(model, 'meta', {}) or {}) if meta is None else dict(meta)
        self.model = model
        self.n = int(meta.get('n_joints') or 0) or int(getattr(model, 'n_joints', 0))
        self.samples_applied = int(meta.get('samples_applied', 0))
        self.sources = {int(k): dict(v) for k, v in (meta.get('sources') or {}).items()}
        self.basis_rows = [list(r) for r in (meta.get('basis') or [])]
        self.revision += 1
        if meta.get('relations'):
            try:
                self.set_relations(np.asarray(meta['relations'], dtype=float), evaluate=evaluate)
            except ValueError as exc:
                self.log('error', f'relations stored in the model are unusable ({exc}); ignoring them')

    def meta(self):
        """The learning state to store with the model (checkpoints, ``isl/model``)."""
        return {'samples_applied': self.samples_applied,
                'sources': {str(k): dict(v) for k, v in self.sources.items()},
                'learner': self.config.kind, 'relations': [list(r) for r in self.relations],
                'basis': [list(r) for r in self.basis_rows], 'core': self.config.relation_settings()}

    def predict(self, Q):
        return self.model.predict(Q)

    # -------------------------------------------------------------- samples
    def track(self, source, seq):
        """Per source: the last seq seen, gaps (a seq beyond last + 1), restarts (seq 1 again)."""
        st = self.sources.setdefault(int(source), {'last_seq': 0, 'gaps': 0, 'restarts': 0})
        if seq == 1 and st['last_seq'] >= 1:
            st['restarts'] += 1
            st['last_seq'] = 0
            self.log('info', f'sample source {source} restarted (seq 1 again)')
        elif seq > st['last_seq'] + 1:
            st['gaps'] += seq - st['last_seq'] - 1
            self.log('warning', f"sample sequence gap from source {source}: {st['last_seq']} -> {seq}")
        st['last_seq'] = max(st['last_seq'], int(seq))
        return st

    @property
    def sequence_gaps(self):
        return sum(st['gaps'] for st in self.sources.values())

    @property
    def augmenting(self):
        c = self.config
        return bool(self.relations_obj) and c.use_relations and c.relation_mode == 'augment'

    def learn_rows(self, f):
        """Sample rows (``wire.SAMPLE.unpack``: source, seq, w, tau, q): bookkeeping, then the update."""
        for source, seq in zip(f['source'], f['seq']):
            self.track(int(source), int(seq))
        self.learn(f['q'], f['tau'], f['w'])

    def learn(self, q, tau, w):
        """Eq. 4 update, sample after sample; with primary relations (augment), each sample is
        followed by its partners (n_sym samples from one, Sec. IV-B).

        One ``partial_fit`` call for all of them: the learners fold rows in one after the other,
        so a batch gives exactly the model that one call per row gives (the learner node learns
        in batches, the babbler's replica sample by sample).
        """
        q, tau = np.atleast_2d(q), np.atleast_2d(tau)
        w = np.broadcast_to(np.asarray(w, dtype=float), (len(q),))
        n = len(q)
        if self.augmenting:
            parts = [augment(qi, ti, self.relations_obj, self.lower, self.upper, dedup_tol=1e-6)
                     for qi, ti in zip(q, tau)]
            w = np.concatenate([np.full(len(Qi), wi) for (Qi, _), wi in zip(parts, w)])
            q, tau = np.vstack([Qi for Qi, _ in parts]), np.vstack([Ti for _, Ti in parts])
            self.augmented_samples += len(q) - n
        if getattr(self.model, 'restricted', False):
            # a confined trig basis projects the features of a batch by one matrix product, whose
            # rounding depends on the batch size: row by row, every copy computes the same
            for i in range(len(q)):
                self.model.partial_fit(q[i:i + 1], tau[i:i + 1], sample_weight=w[i:i + 1])
        else:
            self.model.partial_fit(q, tau, sample_weight=w)
        self.samples_applied += n
        self.revision += 1

    def learned_up_to(self, source, seq):
        """Sample ``seq`` of ``source`` was learned (seq < 0: always)."""
        return seq < 0 or self.sources.get(int(source), {}).get('last_seq', 0) >= seq

    # ------------------------------------------------------------ relations
    def set_relations(self, rows, evaluate=True):
        """Primary relations (rows of ``wire.RELATIONS``) from now on; ValueError for unusable rows
        (nothing changes then).  Returns the relations."""
        rows = np.asarray(rows, dtype=float)
        rels, lower, upper = relations_from_rows(rows)
        self.relations = rows.tolist()
        self.relations_obj, self.lower, self.upper = rels, lower, upper
        self.revision += 1
        if evaluate and self.model is not None:
            self._apply_basis()
        return rels

    def _apply_basis(self):
        """relation_mode 'basis': confine the trig coefficients to what the relations allow.

        One relation after the other: a relation that is not exact, forces a torque to
        vanish, or contradicts the samples learned so far (RMS residual up by more than
        relation_tolerance) is rejected, counted and logged; learning goes on with the others.
        """
        c = self.config
        if not (c.use_relations and c.relation_mode == 'basis' and self.relations_obj):
            return
        if not hasattr(self.model, 'restrict'):       # e.g. a resumed model of another kind
            self.log('error', f"relation_mode 'basis': the model ({type(self.model).__name__}) has no basis "
                     'to confine; the relations are not used')
            return
        applied = relations_from_rows(np.asarray(self.basis_rows))[0] if self.basis_rows else []
        for row, rel in zip(self.relations, self.relations_obj):
            if any(rel.same_map(b) for b in applied):     # same Upsilon, A, d
                continue
            subs, why = self._basis_check(rel)
            if why:
                self.relations_rejected += 1
                self.log('error', f'primary relation Upsilon={rel.upsilon} A={rel.A.tolist()} '
                         f'd={np.round(rel.d, 4).tolist()} not used for the basis: {why}')
                continue
            self.model.restrict(subs)
            applied.append(rel)
            self.basis_rows.append(list(row))
            self.revision += 1
        self.log('info', f'trig basis confined by {len(self.basis_rows)} relations: '
                 f'{self.model.n_free} free coefficients per joint (of {self.model.n_features})')

    def _basis_check(self, rel):
        """(subspaces, None) if the relation may confine the basis, else (None, why not)."""
        if not rel.exact:
            return None, 'not exact (A not integer or d not a multiple of pi)'
        try:
            subs = relation_subspaces(self.model.features, [rel], self.n)
            worst = max(i['rms_increase'] for i in self.model.restrict(subs, dry_run=True))
        except ValueError as exc:
            return None, str(exc)
        if worst > self.config.relation_tolerance:
            return None, (f'contradicts the samples learned so far (RMS residual +{worst:.3g} Nm '
                          f'> relation_tolerance {self.config.relation_tolerance})')
        return subs, None
