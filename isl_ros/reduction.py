"""Reduction factors at equal accuracy (issue 11).

A factor "B needs k x fewer samples than A" compares the samples each run
needs to reach **the same error**, and that error must be one both runs reach.

Definitions, for a learning curve of points (samples s_i, error e_i), s ascending:

* **reach and stay below E**: the run needs ``s_i`` samples if e_i <= E and
  e_j <= E at every later point j > i (the first point from which the curve
  never goes back above E).  A curve whose last point is above E has not
  reached E: "not reached in N samples", N its last point's samples.  Errors
  may be vectors (e.g. training and testing task RMSE): a point is below E if
  every component is at or below E's.  A NaN error is never below E.
* **the common error E**: ``target`` if given (e.g. the paper's figure);
  otherwise the worse of the two runs' final errors (component-wise max),
  which both runs reach by construction at their last points.
* **the factor**: samples(A) / samples(B), only if both reached E; otherwise
  no factor is claimed, and the text says which run did not reach E in how many
  samples.
"""
from dataclasses import dataclass

import numpy as np


def _curve(samples, errors):
    s = np.asarray(samples, dtype=float).reshape(-1)
    e = np.asarray(errors, dtype=float)
    e = e.reshape(len(s), -1) if e.size else np.empty((len(s), 0))
    if len(s) != len(e):
        raise ValueError(f'{len(s)} sample counts but {len(e)} errors')
    if len(s) and np.any(np.diff(s) < 0):
        raise ValueError('samples must not decrease along a learning curve')
    return s, e


def samples_to_reach(samples, errors, E):
    """Samples from which the curve reaches E and stays at or below it; None if it never does.

    ``errors`` (K,) or (K, m), ``E`` a number or m numbers (module docstring).
    """
    s, e = _curve(samples, errors)
    if not len(s):
        return None
    below = np.all(e <= np.broadcast_to(np.asarray(E, dtype=float), e.shape[1:]), axis=1)
    if not below[-1]:
        return None
    above = np.flatnonzero(~below)
    first = above[-1] + 1 if len(above) else 0
    v = s[first]
    return int(v) if float(v).is_integer() else float(v)


def common_error(curve_a, curve_b, target=None):
    """The error E both runs are judged at: ``target`` if given, else the worse final error."""
    if target is not None:
        return np.asarray(target, dtype=float) if np.ndim(target) else float(target)
    ea, eb = _curve(*curve_a)[1], _curve(*curve_b)[1]
    if not len(ea) or not len(eb):
        raise ValueError('a learning curve without points has no final error')
    E = np.maximum(ea[-1], eb[-1])
    return float(E[0]) if E.size == 1 else E


@dataclass
class Reduction:
    """The outcome of :func:`reduction`: E, samples each run needs (None = not reached), the factor."""

    error: object
    samples_a: object
    samples_b: object
    budget_a: float
    budget_b: float
    label_a: str = 'A'
    label_b: str = 'B'

    @property
    def factor(self):
        """samples(A) / samples(B), or None unless both reached E."""
        if self.samples_a is None or self.samples_b is None or not self.samples_b:
            return None
        return self.samples_a / self.samples_b

    def text(self):
        """'3.2x (12000 vs 3750 samples to 1.0e-04)' or 'not reached: A in 30000 samples ...' ."""
        E = _fmt_error(self.error)
        missing = [f'{lab} not reached in {_fmt_n(b)} samples' for lab, n, b in
                   ((self.label_a, self.samples_a, self.budget_a), (self.label_b, self.samples_b, self.budget_b))
                   if n is None]
        if missing:
            got = [f'{lab} from {_fmt_n(n)}' for lab, n in ((self.label_a, self.samples_a),
                                                            (self.label_b, self.samples_b)) if n is not None]
            return f"no factor at {E}: {'; '.join(missing + got)}"
        return f'{self.factor:.1f}x ({_fmt_n(self.samples_a)} vs {_fmt_n(self.samples_b)} samples to {E})'

    def as_dict(self):
        E = self.error.tolist() if hasattr(self.error, 'tolist') else self.error
        return {'error': E, 'samples_' + self.label_a: self.samples_a, 'samples_' + self.label_b: self.samples_b,
                'budget_' + self.label_a: self.budget_a, 'budget_' + self.label_b: self.budget_b,
                'factor': self.factor, 'text': self.text()}


def _fmt_error(E):
    E = np.atleast_1d(np.asarray(E, dtype=float))
    return ' / '.join(f'{x:.2e}' for x in E)


def _fmt_n(n):
    return f'{n:,.0f}' if n is not None else '-'


def reduction(curve_a, curve_b, target=None, labels=('A', 'B')):
    """How many times fewer samples run B needs than run A to reach and stay below a common error.

    ``curve_a``, ``curve_b``: (samples, errors) pairs.  ``target``: the error to
    judge at (default: the worse of the two final errors, module docstring).
    """
    E = common_error(curve_a, curve_b, target)
    sa, sb = _curve(*curve_a)[0], _curve(*curve_b)[0]
    return Reduction(E, samples_to_reach(*curve_a, E), samples_to_reach(*curve_b, E),
                     float(sa[-1]) if len(sa) else 0.0, float(sb[-1]) if len(sb) else 0.0, *labels)
