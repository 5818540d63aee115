"""Weighted recursive least squares over the trigonometric gravity basis.

For a rigid serial arm with revolute joints every gravity torque G_i(q) is a
linear combination of the products over joints of {1, cos q_j, sin q_j}
(3^n features; the arm's geometry and masses enter only the coefficients).
``TrigRLS`` fits the coefficients Theta (p features x m outputs) online by
minimising  sum_t lambda^(T-t) w_t |tau_t - Theta^T phi(q_t)|^2
+ prior |Theta - Theta_0|^2,  where Theta_0 maps the constant feature to
``tau_home`` (Alg. 1 line 2: the initial prediction is tau_home everywhere).

Implementation: square-root (QR) RLS -- the upper-triangular factor R of the
information matrix and Z = R Theta are updated with Givens rotations, O(p^2)
per sample, numerically stable even for a tiny ``prior``.
"""
import itertools

import numpy as np

from . import _persist

KIND = 'trig'


def _back_substitute(R, Z):
    """Solve R C = Z for upper-triangular R.  (numpy's LU solve: on this machine's
    OpenBLAS, scipy.linalg.solve_triangular costs ~8 ms for a 9x9 system.)"""
    return np.linalg.solve(R, Z)


def full_basis(n_joints):
    """All 3^n index tuples; entry j is 0 -> 1, 1 -> cos q_j, 2 -> sin q_j."""
    return [tuple(t) for t in itertools.product((0, 1, 2), repeat=n_joints)]


def trig_features(X, features):
    """Feature matrix Phi (N, p): Phi[:, f] = prod_j {1, cos q_j, sin q_j}[features[f][j]]."""
    X = np.asarray(X, dtype=float)
    idx = np.asarray(features, dtype=int)
    B = np.stack([np.ones_like(X), np.cos(X), np.sin(X)], axis=2)       # (N, n, 3)
    n = X.shape[1]
    return np.prod(B[:, np.arange(n)[None, :], idx], axis=2)             # (N, p)


class TrigRLS(_persist.Persistent):
    """Online weighted RLS on the {1, cos, sin}-product basis (rows of X: q [rad], y: tau [Nm]).

    Parameters: ``n_joints``; ``n_outputs`` (default n_joints); ``tau_home``
    initial output (weights of the constant feature); ``forgetting`` lambda in
    (0, 1] (1: no forgetting); ``prior`` > 0 ridge strength towards Theta_0;
    ``features`` optional list of index tuples restricting the basis.
    """

    kind = KIND

    def __init__(self, n_joints, n_outputs=None, tau_home=None, forgetting=1.0, prior=1e-12,
                 features=None):
        self.n_joints = int(n_joints)
        self.n_outputs = self.n_joints if n_outputs is None else int(n_outputs)
        if self.n_joints < 1 or self.n_outputs < 1:
            raise ValueError('n_joints and n_outputs must be >= 1')
        self.forgetting = float(forgetting)
        if not (0 < self.forgetting <= 1):
            raise ValueError(f'forgetting must be in (0, 1], got {forgetting}')
        self.prior = float(prior)
        if not (np.isfinite(self.prior) and self.prior > 0):
            raise ValueError(f'prior must be > 0, got {prior}')
        self.tau_home = (np.zeros(self.n_outputs) if tau_home is None
                         else _persist.check_vector(tau_home, self.n_outputs, 'tau_home'))
        if features is None:
            feats = full_basis(self.n_joints)
        else:
            try:
                feats = [tuple(int(i) for i in f) for f in features]
            except TypeError:
                raise ValueError('features must be a list of index tuples') from None
            if not feats or any(len(f) != self.n_joints or not set(f) <= {0, 1, 2} for f in feats):
                raise ValueError(f'each feature must be a tuple of {self.n_joints} indices in {{0, 1, 2}}')
            if len(set(feats)) != len(feats):
                raise ValueError('features contains duplicates')
        self.features = feats
        const = (0,) * self.n_joints
        theta0 = np.zeros((len(feats), self.n_outputs))
        if const in feats:
            theta0[feats.index(const)] = self.tau_home
        elif np.any(self.tau_home != 0):
            raise ValueError('tau_home != 0 needs the constant feature (0, ..., 0) in features')
        p = len(feats)
        self.R_ = np.sqrt(self.prior) * np.eye(p)
        self.Z_ = np.sqrt(self.prior) * theta0
        self.coef_ = theta0
        self.n_samples_seen_ = 0

    @property
    def n_features(self):
        return len(self.features)

    def _predict(self, X):
        return trig_features(X, self.features) @ self.coef_

    def predict(self, X):
        """Torques for configurations X (N, n) -> (N, m); a 1-D q gives a 1-D tau."""
        X = np.asarray(X, dtype=float)
        if X.ndim == 1:
            return self._predict(_persist.check_X(X[None, :], self.n_joints))[0]
        return self._predict(_persist.check_X(X, self.n_joints))

    def partial_fit(self, X, y, sample_weight=None):
        """Fold the rows in one after the other (forgetting applied per sample); returns self.

        A zero-weight sample is a no-op (no forgetting step either).
        """
        X, y, w = _persist.check_fit_args(X, y, sample_weight, self.n_joints, self.n_outputs)
        Phi = trig_features(X, self.features)
        R, Z = self.R_.copy(), self.Z_.copy()
        sl = np.sqrt(self.forgetting)
        p = self.n_features
        for phi, tau, wi in zip(Phi, y, w):
            self.n_samples_seen_ += 1
            if wi == 0.0:
                continue
            if sl != 1.0:
                R *= sl
                Z *= sl
            sw = np.sqrt(wi)
            v = sw * phi
            r = sw * tau
            for i in range(p):
                if v[i] == 0.0:
                    continue
                a = R[i, i]
                h = np.hypot(a, v[i])
                c, s = a / h, v[i] / h
                Ri = R[i, i:].copy()
                R[i, i:] = c * Ri + s * v[i:]
                v[i:] = c * v[i:] - s * Ri
                Zi = Z[i].copy()
                Z[i] = c * Zi + s * r
                r = c * r - s * Zi
        self.R_, self.Z_ = R, Z
        self.coef_ = _back_substitute(R, Z)
        return self

    # -- persistence ---------------------------------------------------------
    def get_params(self):
        return {'n_joints': self.n_joints, 'n_outputs': self.n_outputs,
                'tau_home': self.tau_home.tolist(), 'forgetting': self.forgetting,
                'prior': self.prior, 'features': [list(f) for f in self.features]}

    def _arrays(self):
        return {'R': self.R_, 'Z': self.Z_, 'n_samples_seen': np.array(self.n_samples_seen_)}

    def _restore(self, path, arrays):
        """Fill the fitted state from a file's arrays (checked)."""
        p, m = self.n_features, self.n_outputs
        _persist.require_arrays(path, arrays, {'R': (p, p), 'Z': (p, m), 'n_samples_seen': ()})
        R = arrays['R'].astype(float)
        if np.any(np.tril(R, -1) != 0) or np.any(np.diag(R) == 0):
            raise ValueError(f'{path}: corrupt learner file (R is not a regular upper-triangular factor)')
        self.R_, self.Z_ = R, arrays['Z'].astype(float)
        self.coef_ = _back_substitute(self.R_, self.Z_)
        self.n_samples_seen_ = int(arrays['n_samples_seen'])
