"""Angles on the torus of configurations, and the sign patterns Upsilon (Eq. 7).

Angles are wrapped to (-pi, pi] everywhere a configuration is returned.
"""
import itertools
import math

import numpy as np

TWO_PI = 2.0 * math.pi


def wrap_angle(x):
    """Wrap angles to (-pi, pi] (elementwise)."""
    x = np.asarray(x, dtype=float)
    return math.pi - np.mod(math.pi - x, TWO_PI)


def angle_dist(x, y):
    """Euclidean norm of the wrapped difference (last axis)."""
    return np.linalg.norm(wrap_angle(np.asarray(x) - np.asarray(y)), axis=-1)


def sign_patterns(n):
    """All 2^n sign vectors delta of Upsilon = diag(delta) (Eq. 7), identity first.

    Returned as an int array of shape (2^n, n); row 0 is all +1.  Order: binary
    counting with -1 as the 'set' bit, joint 1 the most significant.
    """
    n = int(n)
    if n < 1:
        raise ValueError('n must be >= 1')
    return np.array([[1 - 2 * b for b in bits]
                     for bits in itertools.product((0, 1), repeat=n)], dtype=int)


def sign_key(upsilon):
    """Upsilon as a hashable tuple of +-1 (the key of level sets and relations)."""
    return tuple(int(v) for v in np.sign(np.asarray(upsilon, dtype=float)).astype(int))
