"""Modified Direction Sampling for inverse statics (paper Sec. III-B, Alg. 2).

Targets move along a random direction Delta q from q_home (Eq. 5)::

    q*_t = q*_{t-1} + eps / |w . Delta q| Delta q

read as the w-weighted norm |w * Delta q| (element-wise; with w = 1 the step
length is eps [rad]) -- the literal scalar w^T Delta q could be ~0 and give an
unbounded step.  Targets are clipped to the joint limits [lower, upper].  After
each sample (Eq. 6) alpha = (q*_t - q*_{t-1})^T (q+_t - q+_{t-1}); if alpha < 0
the next target is the previous configuration q+_{t-1} and a new random
direction is chosen from there (Alg. 2 l. 7-9).  The rule applies to steps
along a direction only, not to the return / home targets themselves (their
intended movement is a jump, not a direction to follow).  With probability p_home per
step the target is q_home (and a new direction starts there).

Same ask/tell interface as :class:`isl_ros.goal_babbling.GoalBabbling`.
A non-settled observation (joint limit) is dropped and counted like there;
the next target is the last settled configuration and a new direction is drawn.
"""
import numpy as np

from .goal_babbling import (SETTLED, BabblingScheme, ExploratoryNoise, Sample, _vec, check_sst_margin,
                            direction_weight)


class DirectionSampling(BabblingScheme):
    """Ask/tell state machine of Alg. 2: ``next_target()``, ``command(tau_hat)``, ``observe(q_plus, status)``."""

    def __init__(self, q_home, tau_home, lower, upper, epsilon=0.05, weights=None, p_home=1e-4,
                 noise=None, sst=None, rng=None, max_samples=None, region=None, project=None,
                 sst_margin=0.0):
        self.q_home = np.asarray(q_home, dtype=float)
        n = self.q_home.shape[0] if self.q_home.ndim == 1 else -1
        self.q_home = _vec(q_home, n, 'q_home')
        self.n_joints = n
        self.tau_home = _vec(tau_home, n, 'tau_home')
        self.lower = _vec(lower, n, 'lower')
        self.upper = _vec(upper, n, 'upper')
        if np.any(self.lower >= self.upper):
            raise ValueError('lower must be < upper for every joint')
        self.epsilon = float(epsilon)
        if not self.epsilon > 0:
            raise ValueError(f'epsilon must be > 0, got {epsilon}')
        self.weights = np.ones(n) if weights is None else _vec(weights, n, 'weights')
        if np.any(self.weights <= 0):
            raise ValueError('weights must be > 0')
        self.p_home = float(p_home)
        if not (0 <= self.p_home <= 1):
            raise ValueError(f'p_home must be in [0, 1], got {p_home}')
        self.rng = rng if isinstance(rng, np.random.Generator) else np.random.default_rng(rng)
        self.noise = noise if noise is not None else ExploratoryNoise(n, scale_A=0.0, scale_b=0.0, rng=self.rng)
        self.sst = sst
        self.sst_margin = check_sst_margin(sst_margin)
        self.max_samples = None if max_samples is None else int(max_samples)
        self.set_region(region, project)
        self.counters = {'targets': 0, 'samples': 0, 'dropped_limit': 0, 'moved_to_sst': 0,
                         'beyond_sst': 0, 'sst_grown': 0,
                         'returns': 0, 'directions': 0, 'projected': 0}
        self.going_home = False
        self.finished = False
        self.reset(self.q_home)

    def reset(self, q_plus):
        """Restart from the observed configuration q_plus with a new random direction."""
        q_plus = _vec(q_plus, self.n_joints, 'q_plus')
        self.q_star_prev = np.clip(q_plus, self.lower, self.upper)
        self.q_plus_prev = q_plus.copy()
        self.q_star = self.tau_plus = None
        self._return_to = None
        self.new_direction()

    def set_region(self, region=None, project=None):
        """Keep the targets inside a region (Sec. V-B-1: exploration restricted to the BCTS).

        ``region(Q) -> bool array`` (e.g. :meth:`isl_ros.symmetry.BCTS.contains`):
        a step that would leave it draws a new direction instead.  ``project(q)``
        (e.g. ``BCTS.canonical``) maps a target outside the region to its
        representative inside; used when the walk finds itself outside (after
        homing, or when the region is set late).  None = no restriction.
        """
        self.region, self.project = region, project

    def _inside(self, q):
        return self.region is None or bool(self.region(q[None, :])[0])

    def _projected(self, q):
        """q's representative from ``project``, clipped to the limits (None without ``project``)."""
        return None if self.project is None else np.clip(self.project(q), self.lower, self.upper)

    def new_direction(self):
        """Draw a random unit direction Delta q (Alg. 2 l. 3 / l. 9)."""
        d = self.rng.standard_normal(self.n_joints)
        self.direction = d / np.linalg.norm(d)
        self.counters['directions'] += 1

    def _step_target(self):
        """Eq. 5 from q*_{t-1}, clipped to the limits; a fresh direction if clipping stalls it
        or the step would leave the region."""
        start = self.q_star_prev
        if not self._inside(start):
            q = self._projected(start)
            if q is not None and self._inside(q):
                self.counters['projected'] += 1
                self.new_direction()
                return q
        inside = self._inside(start)
        for _ in range(200):
            step = self.epsilon / np.linalg.norm(self.weights * self.direction) * self.direction
            q = np.clip(start + step, self.lower, self.upper)
            if np.linalg.norm(q - start) > 1e-3 * self.epsilon and (not inside or self._inside(q)):
                return q
            self.new_direction()
        return start.copy() if inside else q

    def next_target(self):
        """The next target q*_t, or None after ``max_samples`` samples."""
        if self.q_star is not None:
            raise RuntimeError('next_target() called again before observe()')
        if self.max_samples is not None and self.counters['samples'] >= self.max_samples:
            self.finished = True
            return None
        self.going_home = False
        self._jump = True                             # return/home targets: no alpha rule
        if self._return_to is not None:              # Alg. 2 l. 8: go to q+_{t-1}
            q = np.clip(self._return_to, self.lower, self.upper)
            self._return_to = None
            self.new_direction()                      # l. 9
            p = None if self._inside(q) else self._projected(q)    # stay in the region
            if p is not None:
                q = p
                self.counters['projected'] += 1
        elif self.p_home > 0 and self.rng.random() < self.p_home:
            q = self.q_home.copy()
            self.going_home = True
            self.new_direction()
        else:
            q = self._step_target()
            self._jump = False
        self.q_star = q
        self.counters['targets'] += 1
        return q.copy()

    def observe(self, q_plus, status=SETTLED):
        """Sample(tau_plus, q_plus, w_dir) or None (dropped); applies the alpha < 0 rule (Eq. 6)."""
        q_star, tau_plus, q_plus = self._outcome(q_plus, status)
        if status != SETTLED:
            self._return_to = self.q_plus_prev.copy()    # back to the last settled configuration
            self.q_star_prev = q_star
            self.q_plus_prev = q_plus.copy()
            self.last_alpha = None
            return None
        alpha = float((q_star - self.q_star_prev) @ (q_plus - self.q_plus_prev))
        self.last_alpha = alpha
        w = direction_weight(q_star, self.q_star_prev, q_plus, self.q_plus_prev)
        if alpha < 0 and not self._jump:
            self._return_to = self.q_plus_prev.copy()
            self.counters['returns'] += 1
        self.q_star_prev, self.q_plus_prev = q_star, q_plus.copy()
        self.counters['samples'] += 1
        return Sample(tau_plus, q_plus, w)
