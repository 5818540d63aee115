"""Alg. 3 (DISCOVERSYM) as an ask/tell state machine for an event-driven node.

``next_command()`` / ``observe(q, status)``: the node executes each action on the arm (apply a
profile torque, settle, go home) and reports the configuration; settled configurations fill
the level sets L'(Upsilon tau*) of each target torque.
"""
from dataclasses import dataclass, field
from typing import Optional

import numpy as np

from isl_ros.symmetry.angles import angle_dist, sign_key, sign_patterns, wrap_angle
from isl_ros.symmetry.profiles import generate_torque_profile


@dataclass
class DiscoveryAction:
    """One command of :class:`SymmetryDiscovery`.

    kind: 'apply'  -- apply ``tau`` for one control step, then ``observe``
                      (Alg. 3 l. 8),
          'settle' -- keep applying ``tau`` until the arm settles, ``observe``
                      with status 'moving' meanwhile (Alg. 3 l. 15-16),
          'home'   -- drive the arm to q_home (any way the node likes), then
                      ``observe(q, 'settled')`` (Alg. 3 l. 11 / 19).
    """
    kind: str
    tau: Optional[np.ndarray] = None
    target_index: int = -1
    profile_index: int = -1
    upsilon: Optional[tuple] = None


@dataclass
class DiscoveryResult:
    """Discovered level sets L'(Upsilon tau*) of one target torque tau*."""
    tau_star: np.ndarray
    level_sets: dict = field(default_factory=dict)   # Upsilon tuple -> list of q
    hits: dict = field(default_factory=dict)         # Upsilon tuple -> list of counts
    n_joint_limit: int = 0
    n_settled: int = 0


class SymmetryDiscovery:
    """Alg. 3 (DISCOVERSYM) for a sequence of target torques, ask/tell style.

    Usage by a node::

        sd = SymmetryDiscovery(targets, n_pr=8, p_n=..., p_tau=..., rng=rng)
        while not sd.done:
            act = sd.next_command()          # idempotent until observe()
            ... execute act, measure q, classify status ...
            sd.observe(q, status)            # 'moving' | 'settled' | 'joint_limit'
        sd.results                           # list of DiscoveryResult

    For each tau* (``targets``: list/array or any iterable, consumed lazily),
    n_pr profiles are run; profile i uses the sign pattern
    Upsilon = upsilons[i % len(upsilons)] (cycling, default all 2^n patterns)
    and starts/ends at Upsilon tau* (Alg. 3 l. 5-6).  A 'joint_limit' status (or
    q outside [lower, upper] if given) at any time -> 'home', then the next
    profile (nothing recorded).  After a profile the end torque is held
    ('settle'); the settled q is wrapped and added to L'(Upsilon tau*) unless
    within ``dedup_tol`` (wrapped distance) of a stored one (Alg. 3 l. 21-22).
    ``max_settle_steps`` bounds the number of 'moving' reports while settling
    (then: home).  Every settled (q, Upsilon tau*) is also an exact static
    sample of G and is kept in ``static_samples``.
    """

    STATUSES = ('moving', 'settled', 'joint_limit')

    def __init__(self, targets, n_pr, p_n, p_tau, rng=None, upsilons=None,
                 lower=None, upper=None, dedup_tol=1e-2, max_settle_steps=None,
                 home_between_targets=True):
        self.rng = rng if rng is not None else np.random.default_rng()
        self._targets = iter(targets)
        self.n_pr = int(n_pr)
        if self.n_pr < 1:
            raise ValueError('n_pr must be >= 1')
        self.p_n = p_n if callable(p_n) else (lambda rng, _v=int(p_n): _v)
        self.p_tau = p_tau
        self._upsilons = None if upsilons is None else [sign_key(u) for u in upsilons]
        self.lower = None if lower is None else np.asarray(lower, dtype=float)
        self.upper = None if upper is None else np.asarray(upper, dtype=float)
        self.dedup_tol = float(dedup_tol)
        self.max_settle_steps = max_settle_steps
        self.home_between_targets = home_between_targets
        self.results: list[DiscoveryResult] = []
        self.static_samples: list[tuple] = []       # (q, tau) settled samples
        self.done = False
        self._pending: Optional[DiscoveryAction] = None
        self._state = 'start_target'
        self._profile = None
        self._j = 0
        self._i = 0
        self._settle_steps = 0
        self._upsilon = None
        self._advance_target()

    # -- internals ------------------------------------------------------------
    def _advance_target(self):
        try:
            tau = np.atleast_1d(np.asarray(next(self._targets), dtype=float))
        except StopIteration:
            self.done = True
            self._state = 'done'
            return
        self.results.append(DiscoveryResult(tau_star=tau))
        if self._upsilons is None:
            self._upsilons = [tuple(u) for u in sign_patterns(tau.size)]
        self._i = 0
        self._state = 'home' if (self.home_between_targets or len(self.results) == 1) else 'new_profile'

    def _new_profile(self):
        res = self.results[-1]
        self._upsilon = self._upsilons[self._i % len(self._upsilons)]
        n_s = max(1, int(self.p_n(self.rng)))
        self._profile = generate_torque_profile(res.tau_star, self._upsilon, self.p_tau,
                                                n_s, self.rng)
        self._j = 0
        self._settle_steps = 0
        self._state = 'apply'

    def _end_profile(self):
        self._i += 1
        if self._i >= self.n_pr:
            self._advance_target()
        else:
            self._state = 'new_profile'

    def _outside(self, q):
        if self.lower is None or self.upper is None:
            return False
        return bool(np.any(q < self.lower) or np.any(q > self.upper))

    def _record(self, q):
        res = self.results[-1]
        qw = wrap_angle(q)
        tau = np.asarray(self._upsilon, dtype=float) * res.tau_star
        self.static_samples.append((qw.copy(), tau))
        res.n_settled += 1
        lst = res.level_sets.setdefault(self._upsilon, [])
        hits = res.hits.setdefault(self._upsilon, [])
        if lst:
            d = angle_dist(np.array(lst), qw)
            k = int(np.argmin(d))
            if d[k] <= self.dedup_tol:
                hits[k] += 1
                return
        lst.append(qw)
        hits.append(1)

    # -- public ---------------------------------------------------------------
    def next_command(self) -> Optional[DiscoveryAction]:
        """The next action (same object until ``observe`` is called); None when done."""
        if self.done:
            return None
        if self._pending is not None:
            return self._pending
        if self._state == 'new_profile':
            self._new_profile()
        ti, pi = len(self.results) - 1, self._i
        if self._state == 'home':
            act = DiscoveryAction('home', None, ti, pi, self._upsilon)
        elif self._state == 'apply':
            act = DiscoveryAction('apply', self._profile[self._j].copy(), ti, pi, self._upsilon)
        elif self._state == 'settle':
            act = DiscoveryAction('settle', self._profile[-1].copy(), ti, pi, self._upsilon)
        else:  # pragma: no cover - defensive
            raise RuntimeError(f'bad state {self._state}')
        self._pending = act
        return act

    def observe(self, q, status):
        """Report the configuration after the pending action (Alg. 3 l. 9, 17)."""
        if status not in self.STATUSES:
            raise ValueError(f'status must be one of {self.STATUSES}, got {status!r}')
        if self.done:
            return
        if self._pending is None:
            self.next_command()
        act, self._pending = self._pending, None
        q = np.atleast_1d(np.asarray(q, dtype=float))
        limit = status == 'joint_limit' or self._outside(q)
        if act.kind == 'home':
            if status == 'settled':
                self._state = 'new_profile'
            return                         # keep homing otherwise
        if limit:                          # Alg. 3 l. 10-12 / 18-20: go home
            self.results[-1].n_joint_limit += 1
            self._end_profile()
            if not self.done:
                self._state = 'home'
            return
        if act.kind == 'apply':
            self._j += 1
            if self._j >= len(self._profile):
                self._state = 'settle'
            return
        # settle
        if status == 'settled':
            self._record(q)
            self._end_profile()
            return
        self._settle_steps += 1
        if self.max_settle_steps is not None and self._settle_steps >= self.max_settle_steps:
            self._end_profile()
            if not self.done:
                self._state = 'home'

    @property
    def targets_done(self):
        """Target torques whose profiles are all finished."""
        return max(0, len(self.results) - (0 if self.done else 1))

    def remaining_profile(self):
        """The torques of the pending profile still to be applied ((m, n); empty unless applying).

        Lets a node send the rest of a profile in one message and then replay the
        per-sample outcomes with ``observe`` in order (stopping at a joint limit).
        """
        if self._state != 'apply' or self._profile is None:
            return np.zeros((0, 0))
        return self._profile[self._j:].copy()

    def level_sets(self):
        """Discovered level sets as a list (one per tau*) of {Upsilon: (m, n) array}."""
        return [{k: np.array(v) for k, v in r.level_sets.items() if len(v)} for r in self.results]
