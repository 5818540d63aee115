"""Ĝ fitted offline from static pairs (q, τ) found in a recording (no rclpy): the core of ``fit``.

Each still segment of a joint-state recording gives one measured point of the
inverse statics model, (mean q, mean effort) (:mod:`isl_ros.static_pairs`).
:func:`fit_pairs` fits a learner of :mod:`isl_ros.learners` to them:

* ``trig``: weighted RLS over the products of {1, cos q_j, sin q_j}, exact for
  a rigid arm; it needs at least 3^n pairs (one per coefficient of a joint).
* ``llm``: the Local Linear Map with exact local fits (``local_fit='rls'``),
  at least n + 1 pairs.

Quality is measured twice: the fit residual (RMS per joint of τ − Ĝ(q) over
the pairs used) and a held-out residual: a model fitted without a random
``holdout`` fraction of the pairs predicts them.  The model returned is then
fitted to every pair.
"""
from dataclasses import dataclass

import numpy as np

from isl_ros.learners import make_learner

LEARNERS = ('trig', 'llm')


class TooFewPairs(ValueError):
    """Fewer static pairs than the learner needs."""


def min_pairs(learner, n):
    """Pairs a learner needs for n joints (trig: 3^n coefficients per joint; llm: an affine fit, n + 1)."""
    return 3 ** n if learner == 'trig' else n + 1


def make(learner, n, tau_home=None, **hyper):
    """A fresh learner as ``fit`` uses it (the LLM with exact local fits)."""
    if learner == 'llm':
        radius = float(hyper.pop('radius', 0.3))
        return make_learner('llm', n, radius=radius, sigma=radius / 2, local_fit='rls', tau_home=tau_home,
                            **hyper)
    if learner == 'trig':
        return make_learner('trig', n, tau_home=tau_home, **hyper)
    raise ValueError(f"learner must be one of {', '.join(LEARNERS)}, got {learner!r}")


def rms(residual):
    """Per-joint RMS of residual rows (None for no rows)."""
    R = np.atleast_2d(residual)
    return None if R.shape[0] == 0 else np.sqrt(np.mean(R ** 2, axis=0))


@dataclass
class Fit:
    model: object
    n_pairs: int
    residual_rms: np.ndarray          # (n,) Nm, model fitted to all pairs, on those pairs
    holdout_rms: object               # (n,) Nm, or None when too few pairs to hold some out
    n_holdout: int
    holdout_note: str


def fit_pairs(Q, TAU, learner='trig', *, holdout=0.2, seed=0, minimum=None, **hyper):
    """Fit ``learner`` to the pairs (rows of Q [rad] and TAU [Nm]) -> :class:`Fit`.

    Raises :class:`TooFewPairs` below ``minimum`` (default :func:`min_pairs`).
    The held-out check runs when the pairs left for fitting still reach the minimum.
    """
    Q, TAU = np.atleast_2d(np.asarray(Q, dtype=float)), np.atleast_2d(np.asarray(TAU, dtype=float))
    N, n = Q.shape
    need = min_pairs(learner, n) if minimum is None else int(minimum)
    if N < need:
        raise TooFewPairs(f'{N} static pairs found, the {learner} learner needs at least {need} for {n} joints')
    k = int(round(holdout * N))
    held_rms, note = None, ''
    if k >= 1 and N - k >= need:
        order = np.random.default_rng(seed).permutation(N)
        test, train = order[:k], np.sort(order[k:])
        m = make(learner, n, **dict(hyper)).partial_fit(Q[train], TAU[train])
        held_rms = rms(TAU[test] - m.predict(Q[test]))
    else:
        k, note = 0, f'not measured: holding out {holdout:.0%} would leave fewer than {need} pairs'
    model = make(learner, n, **dict(hyper)).partial_fit(Q, TAU)
    return Fit(model, N, rms(TAU - model.predict(Q)), held_rms, k, note)
