"""Modified online Goal Babbling for inverse statics (paper Sec. III-A, Alg. 1).

Small pieces (noise, path, goal selection, direction weight) plus the
ask/tell state machine :class:`GoalBabbling`, which an event-driven caller
drives without a blocking loop::

    q_star = gb.next_target()                  # Alg. 1 l. 5-6 (None when finished)
    tau_plus, moved = gb.command(learner.predict(q_star))   # l. 13-17, Eq. 1
    ... apply tau_plus, wait until the arm settles, read q_plus ...
    sample = gb.observe(q_plus, status)        # l. 18-19: (tau_plus, q_plus, w_dir) or None
    if sample: learner.partial_fit([sample.q_plus], [sample.tau_plus], [sample.weight])  # l. 20
"""
from collections import namedtuple

import numpy as np

Sample = namedtuple('Sample', 'tau_plus q_plus weight')
Sample.__doc__ = 'A training sample (tau_plus, q_plus, w_dir) for the learner: X row q_plus, y row tau_plus.'

SETTLED = 'settled'


def _vec(v, n, name):
    v = np.asarray(v, dtype=float)
    if v.shape != (n,):
        raise ValueError(f'{name} must have shape ({n},), got {v.shape}')
    if not np.all(np.isfinite(v)):
        raise ValueError(f'{name} contains NaN or infinite values')
    return v


class ExploratoryNoise:
    """Correlated exploratory noise sigma(q*, t) = A_t q* + b_t (Rolf et al. 2010; paper Eq. 1).

    A_t (m, n) and b_t (m,) start from their stationary distribution and do a
    variance-preserving random walk at every :meth:`step`:
    x <- sqrt(1 - delta^2) x + delta N(0, s^2), so std(x) stays s for all t.
    ``scale_b`` [Nm] and ``scale_A`` [Nm/rad] may be scalars or per-output
    vectors (m,); ``delta`` in (0, 1] sets how fast the noise changes
    (correlation time ~ 1/delta^2 steps).
    """

    def __init__(self, n_joints, n_outputs=None, scale_A=0.05, scale_b=0.1, delta=0.1, rng=None):
        self.n_joints = int(n_joints)
        self.n_outputs = self.n_joints if n_outputs is None else int(n_outputs)
        m = self.n_outputs
        self.scale_A = np.broadcast_to(np.asarray(scale_A, dtype=float), (m,)).copy()
        self.scale_b = np.broadcast_to(np.asarray(scale_b, dtype=float), (m,)).copy()
        if np.any(~np.isfinite(self.scale_A)) or np.any(self.scale_A < 0) or \
                np.any(~np.isfinite(self.scale_b)) or np.any(self.scale_b < 0):
            raise ValueError('noise scales must be finite and >= 0')
        self.delta = float(delta)
        if not (0 < self.delta <= 1):
            raise ValueError(f'delta must be in (0, 1], got {delta}')
        self.rng = rng if isinstance(rng, np.random.Generator) else np.random.default_rng(rng)
        self.A = self.scale_A[:, None] * self.rng.standard_normal((m, self.n_joints))
        self.b = self.scale_b * self.rng.standard_normal(m)

    def __call__(self, q_star):
        """sigma(q*, t) = A_t q* + b_t for the current t."""
        return self.A @ _vec(q_star, self.n_joints, 'q_star') + self.b

    def step(self):
        """t -> t+1: one variance-preserving random-walk step of A and b."""
        keep = np.sqrt(1.0 - self.delta ** 2)
        m, n = self.A.shape
        self.A = keep * self.A + self.delta * self.scale_A[:, None] * self.rng.standard_normal((m, n))
        self.b = keep * self.b + self.delta * self.scale_b * self.rng.standard_normal(m)


def linear_path(q_from, q_to, L):
    """L intermediate targets from q_from (excluded) to q_to (included) (Alg. 1 l. 5-6), shape (L, n)."""
    q_from = np.asarray(q_from, dtype=float)
    q_to = np.asarray(q_to, dtype=float)
    if q_from.shape != q_to.shape or q_from.ndim != 1:
        raise ValueError(f'q_from and q_to must be vectors of one length, got {q_from.shape}, {q_to.shape}')
    L = int(L)
    if L < 1:
        raise ValueError(f'L must be >= 1, got {L}')
    s = np.arange(1, L + 1)[:, None] / L
    return q_from + s * (q_to - q_from)


def direction_weight(q_star_t, q_star_prev, q_plus_t, q_plus_prev, eps=1e-9):
    """w_dir = 1/2 (1 + cos angle(q*_t - q*_{t-1}, q+_t - q+_{t-1})) (paper Eq. 3).

    Zero-length movements (norm <= eps), where the angle is undefined:
    intended and observed both zero -> 1 (the arm stayed, as intended);
    observed zero but intended non-zero -> 0 (the arm did not follow);
    intended zero but observed non-zero -> 0.5 (no intended direction: neutral,
    the expected value of w_dir for a random direction).
    """
    d_star = np.asarray(q_star_t, dtype=float) - np.asarray(q_star_prev, dtype=float)
    d_plus = np.asarray(q_plus_t, dtype=float) - np.asarray(q_plus_prev, dtype=float)
    n_star, n_plus = np.linalg.norm(d_star), np.linalg.norm(d_plus)
    if n_star <= eps:
        return 1.0 if n_plus <= eps else 0.5
    if n_plus <= eps:
        return 0.0
    cos = float(np.clip(d_star @ d_plus / (n_star * n_plus), -1.0, 1.0))
    return 0.5 * (1.0 + cos)


def _goal_array(goals, n_joints=None):
    """Q* as a finite (n_goals >= 1, n_joints) float array (a copy), or ValueError."""
    goals = np.array(goals, dtype=float)
    if goals.ndim != 2 or goals.shape[0] < 1 or (n_joints is not None and goals.shape[1] != n_joints):
        raise ValueError(f"goals must have shape (n_goals, {n_joints or 'n_joints'}), got {goals.shape}")
    if not np.all(np.isfinite(goals)):
        raise ValueError('goals contain NaN or infinite values')
    return goals


class GoalSelector:
    """Goals of Q* in a fresh random order per iteration (Alg. 1 l. 3-4); q_home with probability p_home.

    :meth:`next_goal` returns (goal, is_home); choosing home does not consume a goal.
    ``n_iterations`` None means endless; when the iterations are used up
    :meth:`next_goal` returns (None, False).
    """

    def __init__(self, goals, q_home, p_home=1e-4, n_iterations=None, rng=None):
        self.goals = _goal_array(goals)
        self.q_home = _vec(q_home, self.goals.shape[1], 'q_home')
        self.p_home = float(p_home)
        if not (0 <= self.p_home <= 1):
            raise ValueError(f'p_home must be in [0, 1], got {p_home}')
        self.n_iterations = None if n_iterations is None else int(n_iterations)
        self.rng = rng if isinstance(rng, np.random.Generator) else np.random.default_rng(rng)
        self.iteration = 0              # completed iterations over Q*
        self._order = []

    def set_goals(self, goals):
        """Replace Q* (same joints); the current iteration restarts with the new set."""
        self.goals = _goal_array(goals, self.goals.shape[1])
        self._order = []

    def next_goal(self):
        if self.n_iterations is not None and self.iteration >= self.n_iterations and not self._order:
            return None, False
        if self.p_home > 0 and self.rng.random() < self.p_home:
            return self.q_home.copy(), True
        if not self._order:
            self._order = list(self.rng.permutation(self.goals.shape[0]))
        goal = self.goals[self._order.pop(0)].copy()
        if not self._order:
            self.iteration += 1
        return goal, False


def explore_torque(tau_hat, q_star, noise, sst, counters, sst_margin=0.0):
    """Eq. 1 plus Alg. 1 l. 15-17: tau+ = tau_hat + sigma(q*, t), replaced by the nearest
    SST vertex if outside the SST; advances the noise and counts ``moved_to_sst``.
    ``sst_margin`` > 0: a tau+ at most that far outside (:meth:`SST.outside_by`, in spans) is
    applied as it is, to probe whether the SST reaches further (counted ``beyond_sst``; the
    caller grows the estimate if it settles, :func:`grow_sst`).  Returns (tau_plus, moved_to_sst)."""
    tau_plus = tau_hat + noise(q_star)
    noise.step()
    moved = False
    if sst is not None:
        if sst_margin > 0 and not sst.contains(tau_plus) and sst.outside_by(tau_plus) <= sst_margin:
            counters['beyond_sst'] += 1
            return tau_plus, False
        tau_plus, moved = sst.project(tau_plus)
        if moved:
            counters['moved_to_sst'] += 1
    return tau_plus, moved


def check_sst_margin(sst_margin):
    """``sst_margin`` as a float >= 0 (spans of the SST estimate); ValueError otherwise."""
    m = float(sst_margin)
    if not (np.isfinite(m) and m >= 0):
        raise ValueError(f'sst_margin must be a finite number >= 0, got {sst_margin!r}')
    return m


def grow_sst(sst, tau_plus, status, counters):
    """The SST estimate after tau+ was applied: extended by tau+ if it lay outside and the arm
    settled (a settled torque is a static torque, paper Sec. IV), else unchanged."""
    if sst is None or status != 'settled' or sst.contains(tau_plus):
        return sst
    counters['sst_grown'] += 1
    return sst.extended(tau_plus[None])


class BabblingScheme:
    """What Alg. 1 and Alg. 2 share: the exploratory command and taking the arm's outcome.

    A subclass sets ``n_joints``, ``noise``, ``sst``, ``sst_margin``, ``counters`` and
    ``q_star`` (by ``next_target``).
    """

    def command(self, tau_hat):
        """Eq. 1 plus Alg. 1 l. 15-17: tau+ = tau_hat + sigma(q*, t), replaced by the nearest
        SST vertex if outside; returns (tau_plus, moved_to_sst).  ``tau_hat`` = G_hat(q*_t)."""
        if self.q_star is None:
            raise RuntimeError('command() needs a target: call next_target() first')
        tau_plus, moved = explore_torque(_vec(tau_hat, self.n_joints, 'tau_hat'), self.q_star, self.noise,
                                         self.sst, self.counters, self.sst_margin)
        self.tau_plus = tau_plus
        return tau_plus.copy(), moved

    def _outcome(self, q_plus, status):
        """(q*, tau+, q+) of the pending command; the SST grows by a settled tau+ (sst_margin) and a
        dropped sample is counted."""
        if self.tau_plus is None:
            raise RuntimeError('observe() needs a command: call next_target() and command() first')
        q_plus = _vec(q_plus, self.n_joints, 'q_plus')
        q_star, tau_plus = self.q_star, self.tau_plus
        self.q_star = self.tau_plus = None
        if self.sst_margin:
            self.sst = grow_sst(self.sst, tau_plus, status, self.counters)
        if status != SETTLED:
            self.counters['dropped_limit'] += 1
        return q_star, tau_plus, q_plus


class GoalBabbling(BabblingScheme):
    """Ask/tell state machine of modified online Goal Babbling (Alg. 1).

    ``goals`` Q* (G, n); ``q_home``, ``tau_home`` (the learner's initial
    output); ``L`` intermediate targets per path; ``p_home``; ``noise`` an
    :class:`ExploratoryNoise` (default: scales 0 -> no exploration); ``sst``
    an optional :class:`isl_ros.sst.SST`; ``rng``; ``n_iterations`` (None:
    endless); ``sst_margin`` (spans, default 0 = Alg. 1 as in the paper): a
    noisy torque at most that far outside the SST estimate is applied as it is,
    and the estimate grows by it if the arm settles (:func:`explore_torque`).
    The arm is assumed to start at q_home (call :meth:`reset` otherwise).

    A non-settled observation (e.g. status 'limit': a joint limit was hit) is
    dropped -- no sample is returned, ``counters['dropped_limit']`` counts it --
    the current path is abandoned and a path from the observed configuration
    to q_home is scheduled (``going_home`` becomes True).
    """

    def __init__(self, goals, q_home, tau_home, L=10, p_home=1e-4, noise=None, sst=None, rng=None,
                 n_iterations=None, sst_margin=0.0):
        self.rng = rng if isinstance(rng, np.random.Generator) else np.random.default_rng(rng)
        self.selector = GoalSelector(goals, q_home, p_home, n_iterations, self.rng)
        self.n_joints = self.selector.goals.shape[1]
        self.q_home = self.selector.q_home
        self.tau_home = _vec(tau_home, self.n_joints, 'tau_home')
        self.L = int(L)
        if self.L < 1:
            raise ValueError(f'L must be >= 1, got {L}')
        self.noise = noise if noise is not None else ExploratoryNoise(self.n_joints, scale_A=0.0,
                                                                      scale_b=0.0, rng=self.rng)
        if self.noise.n_joints != self.n_joints:
            raise ValueError('noise has another number of joints than the goals')
        self.sst = sst
        self.sst_margin = check_sst_margin(sst_margin)
        self.counters = {'targets': 0, 'samples': 0, 'dropped_limit': 0, 'moved_to_sst': 0,
                         'beyond_sst': 0, 'sst_grown': 0}
        self.going_home = False
        self.finished = False
        self.reset(self.q_home)

    @property
    def goals(self):
        return self.selector.goals

    def set_goals(self, goals):
        """Replace Q* (e.g. by their BCTS representatives); paths to the old goals are finished first."""
        self.selector.set_goals(goals)

    def reset(self, q_plus):
        """Restart from the observed configuration q_plus (no pending target, empty path)."""
        q_plus = _vec(q_plus, self.n_joints, 'q_plus')
        self.q_star_prev = q_plus.copy()
        self.q_plus_prev = q_plus.copy()
        self.q_star = None
        self.tau_plus = None
        self._path = []
        self.going_home = False
        self._home_scheduled = False

    def next_target(self):
        """The next intermediate target q*_t (Alg. 1 l. 6), or None when all iterations are done."""
        if self.q_star is not None:
            raise RuntimeError('next_target() called again before observe()')
        if not self._path:
            if self._home_scheduled:             # after a dropped sample: back to q_home
                goal, home = self.q_home.copy(), True
                self._home_scheduled = False
            else:
                goal, home = self.selector.next_goal()
                if goal is None:
                    self.finished = True
                    return None
            self.going_home = home
            self._path = list(linear_path(self.q_star_prev, goal, self.L))
        self.q_star = self._path.pop(0)
        self.tau_plus = None
        self.counters['targets'] += 1
        return self.q_star.copy()

    def observe(self, q_plus, status=SETTLED):
        """Alg. 1 l. 18-19: the outcome q+_t of tau+_t -> Sample(tau_plus, q_plus, w_dir) or None.

        For status != 'settled' the sample is dropped and going home is scheduled.
        """
        q_star, tau_plus, q_plus = self._outcome(q_plus, status)
        if status != SETTLED:
            self.q_star_prev = q_plus.copy()     # the home path starts where the arm is
            self.q_plus_prev = q_plus.copy()
            self._path = []
            self._home_scheduled = True
            self.going_home = True
            return None
        w = direction_weight(q_star, self.q_star_prev, q_plus, self.q_plus_prev)
        self.q_star_prev, self.q_plus_prev = q_star, q_plus.copy()
        self.counters['samples'] += 1
        return Sample(tau_plus, q_plus, w)
