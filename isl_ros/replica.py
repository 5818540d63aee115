"""The babbler's replica of the learner: Ĝ updated with each sample before the next target (no ROS).

Alg. 1 reads the inverse estimate Ĝ(q*) for every target (l. 13) and needs it updated
with the previous sample first (l. 20, Sec. III-A).  Instead of asking the learner node
for it (a round trip per sample), the babbler keeps a :class:`Replica`: a
:class:`~isl_ros.learning_core.LearningCore` that starts from the learner's published
model (``isl/model``: its hyper-parameters, a resumed state, the relations) and learns
the samples after it with the same code as the learner -- its own at once, other
sources' (a fleet) as they arrive on ``isl/samples`` (or, with ``peers`` false, by taking over
the learner's model whenever it holds samples of another source the replica lacks).  Samples flow one way:
arm → babbler → learner → model → consumers.

How it stays equal to the learner:

* Every sample row is kept (``buffer``) until a model from the learner shows it learned.
  Each row carries the tag its source's bookkeeping had after it, ``(restarts, last_seq)``;
  the learner keeps the same bookkeeping with the same code, so a model whose ``sources``
  meta says ``(restarts, last_seq)`` for a source has learned exactly that source's rows up
  to that tag.  Rows that arrived before the first model are judged by ``seq`` alone.
* A model is taken over (a *sync*: the model, then the buffered rows it lacks, replayed in
  their order) when there is none yet, when the learner's relations, basis or relation
  settings differ from the replica's (they changed in the learner between two samples,
  and only its model says between which), or when the learner went back (restarted from
  a checkpoint).  Otherwise the model only confirms rows, which leave the buffer.
* A *check* compares, for each model whose bookkeeping equals the replica's at one of its
  recent predictions, the model's Ĝ at that prediction's q* with what the replica
  answered: 0 when the copies are equal (``max_diff``).  With one sample source they are
  bit-identical; with several, each copy learns the sources' rows in its own arrival
  order, so they agree up to that order (trig: rounding; the LLM: also where prototypes
  were inserted).
"""
from collections import deque

import numpy as np

from isl_ros import wire
from isl_ros.learning_core import CoreConfig, LearningCore, sources_key

CHECKS_KEPT = 4096          # recent predictions kept for the check


def _tag(st):
    """A source's bookkeeping as the tag its rows carry: (restarts, last_seq)."""
    return int(st.get('restarts', 0)), int(st.get('last_seq', 0))


class Replica:
    """The learner's state in another process: its last model plus the samples after it.

    ``own`` is the babbler's sample source id; ``log(level, text)`` as for the core.
    ``predict`` needs :attr:`ready` (a model has arrived).
    """

    def __init__(self, own, log=None, keep=200_000, peers=True):
        self.own = int(own)
        self.peers = bool(peers)       # other sources' rows arrive (learn); False: they come with models only
        self.log = log
        self.core = None
        self.keep = int(keep)
        self.buffer = deque()          # (source, tag or None, row) learned since they were confirmed
        self.syncs = self.models = self.checks = self.dropped = 0
        self.max_diff = 0.0
        self.others = 0                # rows of other sources received (a fleet)
        self._probes = {}              # sources key -> (q*, Ĝ(q*)) of recent predictions
        self._probe_order = deque()
        self._last_applied = -1

    @property
    def ready(self):
        return self.core is not None

    @property
    def samples_applied(self):
        return 0 if self.core is None else self.core.samples_applied

    @property
    def learner_samples(self):
        """The samples the learner has as far as this replica knows: its own count (the learner's last
        model plus every sample since), or the learner's count in that model if higher."""
        return max(self.samples_applied, self._last_applied)

    # ------------------------------------------------------------ samples
    def learn(self, rows):
        """Sample rows (2-D, ``wire.SAMPLE`` columns): learned now if a model is there, kept until confirmed."""
        rows = np.atleast_2d(np.asarray(rows, dtype=float))
        for row in rows:
            source = int(row[0])
            tag = self._apply(row) if self.core is not None else None
            self.buffer.append((source, tag, row))
            self.others += source != self.own
        while len(self.buffer) > self.keep:          # no model for a long time: a later sync cannot be exact
            self.buffer.popleft()
            self.dropped += 1

    def _apply(self, row):
        n = self.core.n
        f = wire.SAMPLE.unpack(row[None, :], n)
        self.core.learn_rows(f)
        return _tag(self.core.sources[int(row[0])])

    def predict(self, q):
        """Ĝ(q) of the replica (recorded for the check)."""
        tau = self.core.predict(np.asarray(q, dtype=float)[None, :])[0]
        key = sources_key(self.core.sources)
        if key not in self._probes:
            self._probes[key] = (np.array(q, dtype=float), tau.copy())
            self._probe_order.append(key)
            if len(self._probe_order) > CHECKS_KEPT:
                self._probes.pop(self._probe_order.popleft(), None)
        return tau

    # ------------------------------------------------------------- models
    def on_model(self, model):
        """A model from the learner (with its ``meta``): sync to it, or confirm and check."""
        meta = dict(getattr(model, 'meta', {}) or {})
        self.models += 1
        applied = int(meta.get('samples_applied', 0))
        why = self._sync_reason(meta, applied)
        self._last_applied = max(self._last_applied, applied) if why is None else applied
        if why is not None:
            self._sync(model, meta, why)
            return
        self._check(model, meta)
        self._confirm(meta.get('sources') or {})

    def _sync_reason(self, meta, applied):
        core = self.core
        if core is None:
            return 'the first model'
        if applied < self._last_applied:
            return 'the learner went back (restarted from a checkpoint?)'
        if [list(r) for r in meta.get('relations') or []] != core.relations \
                or [list(r) for r in meta.get('basis') or []] != core.basis_rows \
                or CoreConfig.from_meta(meta).relation_settings() != core.config.relation_settings():
            return "the learner's relations changed"
        if not self.peers and self._other_rows(meta.get('sources') or {}):
            return "the learner has other sources' samples"
        return None

    def _other_rows(self, sources):
        """Rows of another source that the model has and this replica does not (without ``peers``
        the replica learns only its own samples; another source's come with the learner's model)."""
        mine = self.core.sources
        return any(int(key) != self.own and _tag(st) != _tag(mine.get(int(key), {})) for key, st in sources.items())

    def _sync(self, model, meta, why):
        core = LearningCore(CoreConfig.from_meta(meta), log=self.log)
        core.resume(model, meta, evaluate=False)
        learned = self._learned_mask(meta.get('sources') or {})
        old, self.buffer = self.buffer, deque()
        self.core = core
        for (source, _, row), done in zip(old, learned):
            if not done:
                self.buffer.append((source, self._apply(row), row))
        self._probes.clear()
        self._probe_order.clear()
        self.syncs += 1
        if self.log is not None:
            self.log('info', f'replica synced to the learner ({why}): {core.samples_applied} samples in its model, '
                     f'{len(self.buffer)} replayed')

    def _learned_mask(self, sources):
        """Per buffered row: does a model with this ``sources`` meta hold it?"""
        out = []
        for source, tag, row in self.buffer:
            have = _tag(sources.get(str(source)) or sources.get(source) or {})
            out.append(tag <= have if tag is not None else int(row[1]) <= have[1])
        return out

    def _confirm(self, sources):
        learned = self._learned_mask(sources)
        self.buffer = deque(item for item, done in zip(self.buffer, learned) if not done)

    def _check(self, model, meta):
        key = sources_key({int(k): v for k, v in (meta.get('sources') or {}).items()})
        probe = self._probes.get(key)
        if probe is None:
            return
        q, tau = probe
        diff = float(np.max(np.abs(model.predict(q[None, :])[0] - tau)))
        self.checks += 1
        self.max_diff = max(self.max_diff, diff)
