"""Closed-loop discovery of level sets L(Upsilon tau*) by Newton steps on PD holds.

Alg. 3 finds level-set points by letting the arm settle under a constant
torque, so it only ever finds the configurations that hang stably (where
dG/dq is positive definite).  Most symmetric partners of a stable
configuration are unstable, which is why the profiles discover one primary
relation per robot.  A position-controlled arm can do better: a PD hold at a
configuration q comes to rest at a nearby q_s, and the torque that holds it
there is a measured static pair, tau_s = G(q_s), whether or not q_s is stable
open loop.  Solving G(q) = Upsilon tau* by Newton's method on these measured
pairs (Jacobian from forward differences, then Broyden updates) finds the
members of the level set from several starts, unstable ones included; no
model and no ground truth are used, only holds.

Ask/tell, batched so that a node sends one hold message per round::

    s = LevelSetSearch(targets, lower, upper, n_starts=6, rng=rng)
    while not s.done:
        Q, tau_ff = s.next_holds()        # (k, n) each: hold Q[i] with feed-forward tau_ff[i]
        ... hold each row, measure (q_s, tau_s, status) ...
        s.observe(Q_s, T_s, statuses)      # 'settled' | 'joint_limit' | 'timeout'
    s.level_sets()                         # as SymmetryDiscovery.level_sets()

Jobs are (tau*, Upsilon) pairs, taken one at a time; all starts of a job are
iterated side by side.  A start ends converged (max |tau_s - Upsilon tau*| <=
``tol``: the root, corrected by one more Newton step q_s - J^-1 r, goes into
L'(Upsilon tau*)), as a duplicate (it came within ``dedup_tol`` of a root this
job already has), or abandoned (a hold that did not settle, ``max_iter``
iterations, or a singular Jacobian).
"""
from dataclasses import dataclass, field

import numpy as np

from isl_ros.symmetry.angles import angle_dist, sign_key, sign_patterns, wrap_angle


@dataclass(eq=False)
class _Start:
    q: np.ndarray                   # the configuration to hold next
    ff: np.ndarray                  # its feed-forward torque
    J: np.ndarray = None            # estimate of dG/dq at the last settled point
    last: tuple = None              # (q_s, tau_s) of the last base hold
    need_fd: bool = True            # probe a forward-difference Jacobian this round
    iters: int = 0
    state: str = 'active'           # active | converged | duplicate | abandoned
    index: int = 0                  # which start of its job


@dataclass
class LevelSetResult:
    """The level sets found for one target torque tau* (same shape as symmetry.DiscoveryResult)."""
    tau_star: np.ndarray
    level_sets: dict = field(default_factory=dict)   # Upsilon tuple -> list of q
    residuals: dict = field(default_factory=dict)    # Upsilon tuple -> list of max |tau_s - Upsilon tau*|


class LevelSetSearch:
    """Newton-Broyden search for the members of L(Upsilon tau*) on measured PD holds (see module doc)."""

    def __init__(self, targets, lower, upper, *, n_starts=6, upsilons=None, tol=2e-3, fd_step=0.05,
                 max_step=0.6, max_iter=12, dedup_tol=0.02, margin=0.02, rng=None):
        self.lower = np.asarray(lower, dtype=float)
        self.upper = np.asarray(upper, dtype=float)
        self.n = self.lower.size
        if self.upper.shape != (self.n,) or np.any(self.upper - self.lower <= 2 * margin):
            raise ValueError('lower/upper must be n joint limits with upper > lower')
        self.targets = [np.asarray(t, dtype=float).reshape(self.n) for t in targets]
        if not self.targets:
            raise ValueError('no target torques')
        if n_starts < 1 or max_iter < 1 or tol <= 0 or fd_step <= 0 or max_step <= 0:
            raise ValueError('n_starts, max_iter, tol, fd_step, max_step must be positive')
        self.upsilons = [sign_key(u) for u in (sign_patterns(self.n) if upsilons is None else upsilons)]
        self.n_starts, self.tol, self.fd_step = int(n_starts), float(tol), float(fd_step)
        self.max_step, self.max_iter, self.dedup_tol = float(max_step), int(max_iter), float(dedup_tol)
        self.lo, self.hi = self.lower + margin, self.upper - margin
        self.rng = rng if rng is not None else np.random.default_rng()
        self.results = [LevelSetResult(tau_star=t) for t in self.targets]
        self.static_samples = []    # every settled hold: an exact static pair (q_s, tau_s)
        self.history = []           # (job index, start index, iteration, max |tau_s - Upsilon tau*|) per base hold
        self.counts = {'holds': 0, 'rounds': 0, 'converged': 0, 'duplicate': 0, 'abandoned': 0,
                       'not_settled': 0}
        self._jobs = [(i, u) for i in range(len(self.targets)) for u in self.upsilons]
        self._job = -1
        self._rows = None
        self.done = False
        self._next_job()

    # -- jobs ------------------------------------------------------------------
    def _next_job(self):
        self._job += 1
        if self._job >= len(self._jobs):
            self.done = True
            self._starts = []
            return
        i, u = self._jobs[self._job]
        self.goal = np.asarray(u, dtype=float) * self.targets[i]
        self._roots = []
        Q0 = self.rng.uniform(self.lo, self.hi, size=(self.n_starts, self.n))
        # first holds have no model of G: the feed-forward is the goal torque itself
        self._starts = [_Start(q=q, ff=self.goal.copy(), index=k) for k, q in enumerate(Q0)]

    @property
    def targets_done(self):
        """Target torques whose every sign pattern is finished."""
        return len(self.targets) if self.done else self._job // len(self.upsilons)

    @property
    def job(self):
        """(target index, Upsilon) of the job in progress (None when done)."""
        return None if self.done else self._jobs[self._job]

    def _active(self):
        return [s for s in self._starts if s.state == 'active']

    def _probe(self, q, j):
        h = self.fd_step if q[j] + self.fd_step <= self.hi[j] else -self.fd_step
        p = q.copy()
        p[j] += h
        return p

    # -- public ----------------------------------------------------------------
    def next_holds(self):
        """The holds of the next round: (Q, tau_ff), each (k, n); same arrays until ``observe``."""
        if self.done:
            return np.zeros((0, self.n)), np.zeros((0, self.n))
        if self._rows is None:
            Q, F, rows = [], [], []
            for s in self._active():
                Q.append(s.q)
                F.append(s.ff)
                rows.append((s, -1))
                if s.need_fd:
                    for j in range(self.n):
                        p = self._probe(s.q, j)
                        Q.append(p)
                        F.append(s.ff if s.J is None else s.ff + s.J @ (p - s.q))
                        rows.append((s, j))
            self._rows = (np.array(Q).reshape(-1, self.n), np.array(F).reshape(-1, self.n), rows)
        return self._rows[0].copy(), self._rows[1].copy()

    def observe(self, Q_s, T_s, statuses):
        """Report the settled configurations, holding torques and statuses of the round's holds."""
        if self.done:
            return
        if self._rows is None:
            self.next_holds()
        rows = self._rows[2]
        Q_s = np.asarray(Q_s, dtype=float).reshape(-1, self.n)
        T_s = np.asarray(T_s, dtype=float).reshape(-1, self.n)
        if len(Q_s) != len(rows) or len(T_s) != len(rows) or len(statuses) != len(rows):
            raise ValueError(f'expected {len(rows)} hold results, got {len(Q_s)}/{len(T_s)}/{len(statuses)}')
        self._rows = None
        self.counts['rounds'] += 1
        self.counts['holds'] += len(rows)
        per = {}
        for (s, j), q, t, st in zip(rows, Q_s, T_s, statuses):
            ok = st == 'settled' and np.all(np.isfinite(q)) and np.all(np.isfinite(t))
            if ok:
                self.static_samples.append((q.copy(), t.copy()))
            per.setdefault(id(s), (s, {}))[1][j] = (q, t) if ok else None
        for s, res in per.values():
            self._update(s, res)
        if not self._active():
            self._next_job()

    def _update(self, s, res):
        base = res.get(-1)
        if base is None:
            self._end(s, 'abandoned', not_settled=True)
            return
        q_s, t_s = base
        r = t_s - self.goal
        self.history.append((self._job, s.index, s.iters, float(np.max(np.abs(r)))))
        if s.need_fd:
            dQ, dT = [], []
            for j in range(self.n):
                p = res.get(j)
                if p is None:
                    self._end(s, 'abandoned', not_settled=True)
                    return
                dQ.append(p[0] - q_s)
                dT.append(p[1] - t_s)
            dQ, dT = np.array(dQ).T, np.array(dT).T      # columns: the probes
            if abs(np.linalg.det(dQ)) < 1e-12:
                self._end(s, 'abandoned')
                return
            s.J = dT @ np.linalg.inv(dQ)
            s.need_fd = False
        elif s.last is not None:
            dq, dt = q_s - s.last[0], t_s - s.last[1]
            nn = float(dq @ dq)
            if nn > 1e-14:
                s.J = s.J + np.outer(dt - s.J @ dq, dq) / nn          # Broyden's update
            if np.max(np.abs(r)) > np.max(np.abs(s.last[1] - self.goal)):
                s.need_fd = True                                     # no progress: fresh Jacobian
        s.last = (q_s, t_s)
        try:
            step = -np.linalg.solve(s.J, r)
        except np.linalg.LinAlgError:
            self._end(s, 'abandoned')
            return
        if np.max(np.abs(r)) <= self.tol:
            root = wrap_angle(q_s + step) if np.max(np.abs(step)) < 10 * self.dedup_tol else q_s
            self._record(root, float(np.max(np.abs(r))))
            self._end(s, 'converged')
            return
        if self._roots and np.min(angle_dist(np.array(self._roots), q_s)) < max(self.dedup_tol, 0.05):
            self._end(s, 'duplicate')
            return
        s.iters += 1
        if s.iters > self.max_iter:
            self._end(s, 'abandoned')
            return
        scale = min(1.0, self.max_step / max(np.max(np.abs(step)), 1e-300))
        q_new = np.clip(q_s + scale * step, self.lo, self.hi)
        s.ff = t_s + s.J @ (q_new - q_s)          # the torque Newton expects there
        s.q = q_new

    def _end(self, s, state, not_settled=False):
        s.state = state
        self.counts[state] += 1
        if not_settled:
            self.counts['not_settled'] += 1

    def _record(self, q, resid):
        i, u = self._jobs[self._job]
        res = self.results[i]
        lst = res.level_sets.setdefault(u, [])
        rs = res.residuals.setdefault(u, [])
        if lst and np.min(angle_dist(np.array(lst), q)) <= self.dedup_tol:
            return
        lst.append(q)
        rs.append(resid)
        self._roots.append(q)

    def level_sets(self):
        """Found level sets as a list (one per tau*) of {Upsilon: (m, n) array}."""
        return [{k: np.array(v) for k, v in r.level_sets.items() if len(v)} for r in self.results]
