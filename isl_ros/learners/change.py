"""Detecting that the arm changed (a payload picked up or put down) from the residuals of new samples.

A learner that keeps learning while the arm works sees every new sample (tau, q, w)
before it learns it.  Its *a priori* residual e = tau - Ĝ(q) is noise while the arm
is the one the model was learned on, and jumps when the arm changes: a payload
adds m g J_tip(q)^T e_z to G.  Early in learning, or where the arm has not been,
large residuals are expected, so each residual is normalised by the learner's own
predictive spread (its leverage h = phi^T P phi for an RLS, P the covariance of
the coefficients per unit noise)::

    r = |e| / sqrt(m (1/w + h))          (m outputs, w the sample weight)

:class:`ChangeDetector` is a threshold test with hysteresis on r:

* a sample is **suspicious** when r > max(``threshold``, ``sigmas`` s), s the
  running RMS of r over normal samples (its noise level, exponential average at
  rate ``noise_rate``) and ``threshold`` [Nm] an absolute floor (below it no
  change is worth re-learning; on the simulated arms r is ~5e-5 Nm in normal
  learning and ~0.05 Nm after a 0.05 kg payload on the 3R);
* ``confirm`` suspicious samples in a row are a **change**: the learner then
  resets its confidence (an RLS: the information matrix back to a small prior
  around the current estimate, "covariance resetting") and learns the
  suspicious samples again on top of it, so that the new data outweigh the old
  at once;
* afterwards the detector is **disarmed** until ``confirm`` samples in a row
  have r below half the current level (hysteresis), so one change resets
  once.  It also starts disarmed: while the first samples teach a learner
  from scratch its residuals say nothing about a change (an LLM's first
  prototypes answer ``tau_home``).  The noise level learns from every sample
  but the suspicious ones.

Everything here is deterministic in the samples, so a replica of a learner
that sees the same samples detects the same changes.  Plain numpy, no ROS,
and no ground truth: only the learner's samples and its own predictions.
"""
import numpy as np

NORMAL, SUSPICIOUS, CHANGE = 'normal', 'suspicious', 'change'

# Defaults (measured, msgs_doc/learning.md "Forgetting"): r stays below 1.5e-4 Nm in
# normal learning of the 2R/3R trig (exact basis, settle tolerance as the only noise).
DEFAULT_THRESHOLD = 0.01      # Nm
DEFAULT_SIGMAS = 10.0
DEFAULT_CONFIRM = 3
DEFAULT_NOISE_RATE = 0.02
DEFAULT_FLOOR = 1e-9          # information per unit sample weight a reset (and forgetting) leaves


def normalised_residual(e, w, h):
    """r = |e| / sqrt(m (1/w + h)) for one sample (e: m residuals, w > 0 its weight, h >= 0 its leverage)."""
    e = np.asarray(e, dtype=float)
    return float(np.sqrt(e @ e / (e.size * (1.0 / w + max(float(h), 0.0)))))


class ChangeDetector:
    """Threshold test with hysteresis on normalised residuals (module docstring).

    ``update(r)`` -> 'normal', 'suspicious' or 'change'.  ``threshold`` [Nm] > 0
    (the absolute floor), ``sigmas`` >= 0 (times the running noise level),
    ``confirm`` >= 1 suspicious samples in a row, ``noise_rate`` in (0, 1].
    ``changes`` counts the changes detected, ``last_change`` is the sample count
    (``seen``) at the last one.
    """

    STATE = ('noise2', 'run', 'armed', 'level', 'seen', 'changes', 'last_change', 'calm')

    def __init__(self, threshold=DEFAULT_THRESHOLD, sigmas=DEFAULT_SIGMAS, confirm=DEFAULT_CONFIRM,
                 noise_rate=DEFAULT_NOISE_RATE):
        self.threshold = float(threshold)
        self.sigmas = float(sigmas)
        self.confirm = int(confirm)
        self.noise_rate = float(noise_rate)
        if not (np.isfinite(self.threshold) and self.threshold > 0):
            raise ValueError(f'change threshold must be > 0 Nm, got {threshold}')
        if not (np.isfinite(self.sigmas) and self.sigmas >= 0):
            raise ValueError(f'change sigmas must be >= 0, got {sigmas}')
        if self.confirm < 1:
            raise ValueError(f'change confirm must be >= 1 sample, got {confirm}')
        if not (np.isfinite(self.noise_rate) and 0 < self.noise_rate <= 1):
            raise ValueError(f'change noise_rate must be in (0, 1], got {noise_rate}')
        self.noise2 = 0.0          # running mean of r^2 over normal samples
        self.run = 0               # suspicious samples in a row (armed)
        self.armed = False         # armed after `confirm` calm samples (see the module docstring)
        self.level = 0.0           # the level that fired the last change
        self.seen = 0
        self.changes = 0
        self.last_change = -1
        self.calm = 0

    @property
    def noise(self):
        """The running noise level s of r [Nm]."""
        return float(np.sqrt(self.noise2))

    @property
    def level_now(self):
        """The level above which a sample is suspicious now [Nm]."""
        return max(self.threshold, self.sigmas * self.noise)

    def update(self, r):
        """Judge one sample's normalised residual r [Nm]; returns NORMAL, SUSPICIOUS or CHANGE."""
        r = float(r)
        self.seen += 1
        if not np.isfinite(r):
            return NORMAL
        level = self.level_now
        if not self.armed:                   # hysteresis: calm for `confirm` samples re-arms
            self.calm = self.calm + 1 if r < 0.5 * level else 0
            self.armed, self.calm = (True, 0) if self.calm >= self.confirm else (False, self.calm)
            self._learn_noise(r)
            return NORMAL
        if r <= level:
            self.run = 0
            self._learn_noise(r)
            return NORMAL
        self.run += 1
        if self.run < self.confirm:
            return SUSPICIOUS
        self.changes += 1
        self.last_change = self.seen
        self.armed, self.run, self.calm, self.level = False, 0, 0, level
        return CHANGE

    def _learn_noise(self, r):
        self.noise2 += self.noise_rate * (r * r - self.noise2)

    # -- persistence (a model file carries it) -----------------------------------
    def get_params(self):
        return {'threshold': self.threshold, 'sigmas': self.sigmas, 'confirm': self.confirm,
                'noise_rate': self.noise_rate}

    def state_array(self):
        return np.array([float(getattr(self, k)) for k in self.STATE])

    def restore(self, a):
        a = np.asarray(a, dtype=float).reshape(-1)
        if a.shape != (len(self.STATE),) or not np.all(np.isfinite(a)):
            raise ValueError('change detector state has the wrong shape or is not finite')
        for k, v in zip(self.STATE, a):
            setattr(self, k, bool(v) if k == 'armed' else (float(v) if k in ('noise2', 'level') else int(v)))


class Suspects:
    """The last samples the detector found suspicious (at most ``confirm``): learned again after a reset."""

    def __init__(self, n_in, n_out):
        self.n_in, self.n_out = n_in, n_out
        self.clear()

    def clear(self):
        self.X, self.y, self.w = [], [], []

    def add(self, x, y, w, keep):
        self.X.append(np.asarray(x, dtype=float))
        self.y.append(np.asarray(y, dtype=float))
        self.w.append(float(w))
        del self.X[:-keep], self.y[:-keep], self.w[:-keep]

    def take(self):
        out = (np.array(self.X).reshape(-1, self.n_in), np.array(self.y).reshape(-1, self.n_out),
               np.array(self.w))
        self.clear()
        return out

    def arrays(self):
        return {'suspects_X': np.array(self.X).reshape(-1, self.n_in),
                'suspects_y': np.array(self.y).reshape(-1, self.n_out), 'suspects_w': np.array(self.w)}

    def restore(self, arrays):
        X, y, w = (np.asarray(arrays[k], dtype=float) for k in ('suspects_X', 'suspects_y', 'suspects_w'))
        if X.ndim != 2 or X.shape[1] != self.n_in or y.shape != (len(X), self.n_out) or w.shape != (len(X),):
            raise ValueError('suspect samples have inconsistent shapes')
        self.X, self.y, self.w = list(X), list(y), [float(v) for v in w]


def restore_state(path, detector, suspects, arrays):
    """A learner file's detector state and suspicious samples into ``detector`` / ``suspects``
    (nothing if the learner has no detector or the file predates it: a fresh detector);
    ValueError naming ``path`` if they are corrupt."""
    if detector is None or 'change_state' not in arrays:
        return
    try:
        detector.restore(arrays['change_state'])
        suspects.restore(arrays)
    except (KeyError, ValueError) as exc:
        raise ValueError(f'{path}: corrupt learner file (change detector: {exc})') from None


def adaptation_hyper(kind, cfg):
    """The constructor arguments of forgetting and change detection a learner of ``kind`` takes from
    a node's parameters ``cfg`` (``forgetting``, ``forgetting_floor``, ``change_*``): trig all of them,
    the LLM with local_fit 'rls' the detector (its ``forgetting`` is among its own hyper-parameters),
    the gradient LLM none (it forgets by its rate)."""
    detect = {'change_detection': bool(cfg['change_detection']), 'change_threshold': cfg['change_threshold'],
              'change_sigmas': cfg['change_sigmas'], 'change_confirm': int(cfg['change_confirm'])}
    if kind == 'trig':
        return {'forgetting': cfg['forgetting'], 'forgetting_floor': cfg['forgetting_floor'], **detect}
    if kind == 'llm' and cfg.get('local_fit') == 'rls':
        return detect
    return {}
