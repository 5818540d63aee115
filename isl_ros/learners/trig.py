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

from . import model_file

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


def _givens_fold(R, Z, v, r):
    """Fold one row (v, r) into the square-root information pair (R, Z) in place (Givens rotations)."""
    p = R.shape[0]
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


def _null_rows(C, rtol=1e-9):
    """Orthonormal rows spanning the null space of C (x with C x = 0)."""
    p = C.shape[1]
    if C.shape[0] == 0:
        return np.eye(p)
    _, s, Vt = np.linalg.svd(C, full_matrices=True)
    tol = rtol * max(1.0, s[0] if s.size else 0.0) * np.sqrt(C.shape[0])
    rank = int(np.sum(s > tol))
    return Vt[rank:].copy()


def relation_subspaces(features, relations, n_outputs, n_check=None, seed=0):
    """Per output joint i, the coefficients the primary relations allow (Sec. IV-B, Eq. 8).

    A relation q_s = A q_r + d with G(q_s) = Upsilon G(q_r) holds for every q
    of the torus, so the coefficient vector theta_i of output i must satisfy
    theta_i . phi(A q + d) = Upsilon_i theta_i . phi(q) for all q.  That is
    linear in theta_i; it is imposed on ``n_check`` random configurations
    (default 4p + 64) and the solutions form a subspace.  Returns a list of
    ``n_outputs`` arrays B_i (k_i, p) with orthonormal rows: theta_i = B_i^T c_i.
    ``relations``: objects with ``.apply(Q)`` and ``.upsilon`` (e.g.
    :class:`isl_ros.symmetry.PrimaryRelation`).  A relation that is not exact
    (A not integer, d not a multiple of pi) mixes the basis with functions
    outside it and usually leaves k_i = 0: callers should pass exact ones.
    """
    feats = [tuple(f) for f in features]
    p = len(feats)
    n = len(feats[0])
    K = int(n_check or 4 * p + 64)
    Q = np.random.default_rng(seed).uniform(-np.pi, np.pi, (K, n))
    Phi = trig_features(Q, feats)
    out = []
    for i in range(int(n_outputs)):
        blocks = [trig_features(rel.apply(Q), feats) - float(rel.upsilon[i]) * Phi for rel in relations]
        out.append(_null_rows(np.vstack(blocks) if blocks else np.zeros((0, p))))
    return out


class TrigRLS(model_file.Persistent):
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
                         else model_file.check_vector(tau_home, self.n_outputs, 'tau_home'))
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
        self.w_sum_ = 0.0
        self.subspaces_ = self.Rs_ = self.Zs_ = None

    @property
    def n_features(self):
        return len(self.features)

    def _predict(self, X):
        return trig_features(X, self.features) @ self.coef_

    def predict(self, X):
        """Torques for configurations X (N, n) -> (N, m); a 1-D q gives a 1-D tau."""
        X = np.asarray(X, dtype=float)
        if X.ndim == 1:
            return self._predict(model_file.check_X(X[None, :], self.n_joints))[0]
        return self._predict(model_file.check_X(X, self.n_joints))

    def partial_fit(self, X, y, sample_weight=None):
        """Fold the rows in one after the other (forgetting applied per sample); returns self.

        A zero-weight sample is a no-op (no forgetting step either).
        """
        X, y, w = model_file.check_fit_args(X, y, sample_weight, self.n_joints, self.n_outputs)
        Phi = trig_features(X, self.features)
        sl = np.sqrt(self.forgetting)
        if self.subspaces_ is None:
            R, Z = self.R_.copy(), self.Z_.copy()
            for phi, tau, wi in zip(Phi, y, w):
                self.n_samples_seen_ += 1
                if wi == 0.0:
                    continue
                if sl != 1.0:
                    R *= sl
                    Z *= sl
                self.w_sum_ = self.forgetting * self.w_sum_ + wi
                sw = np.sqrt(wi)
                _givens_fold(R, Z, sw * phi, sw * tau)
            self.R_, self.Z_ = R, Z
        else:
            Rs = [R.copy() for R in self.Rs_]
            Zs = [Z.copy() for Z in self.Zs_]
            Phis = [Phi @ B.T for B in self.subspaces_]
            for t, (tau, wi) in enumerate(zip(y, w)):
                self.n_samples_seen_ += 1
                if wi == 0.0:
                    continue
                self.w_sum_ = self.forgetting * self.w_sum_ + wi
                sw = np.sqrt(wi)
                for i in range(self.n_outputs):
                    if sl != 1.0:
                        Rs[i] *= sl
                        Zs[i] *= sl
                    _givens_fold(Rs[i], Zs[i], sw * Phis[i][t], sw * tau[i:i + 1])
            self.Rs_, self.Zs_ = Rs, Zs
        self._solve()
        return self

    def _solve(self):
        if self.subspaces_ is None:
            self.coef_ = _back_substitute(self.R_, self.Z_)
        else:
            self.coef_ = np.column_stack([B.T @ _back_substitute(R, Z)[:, 0]
                                          for B, R, Z in zip(self.subspaces_, self.Rs_, self.Zs_)])

    # -- symmetry: a smaller basis ---------------------------------------------
    @property
    def restricted(self):
        return self.subspaces_ is not None

    @property
    def n_free(self):
        """Free coefficients per output (p each unless restricted)."""
        if self.subspaces_ is None:
            return [self.n_features] * self.n_outputs
        return [int(B.shape[0]) for B in self.subspaces_]

    def restrict(self, subspaces, dry_run=False):
        """Confine output i's coefficients to the rows of ``subspaces[i]`` (k_i, p).

        The samples already seen are kept: the weighted least-squares problem
        in theta_i = B_i^T c_i is re-expressed from the square-root
        information (one QR per output), so the result equals a fit of the
        restricted model to every past sample.  If the model is already
        restricted, the new subspaces are intersected with the current ones.
        Returns per output ``k`` (free coefficients) and ``rms_increase`` [Nm]:
        how much the restriction raises the weighted RMS residual on the past
        samples (0 for relations the data obey; large for wrong ones).  With
        ``dry_run`` nothing changes.  ValueError if a subspace is empty or has
        the wrong shape.
        """
        p, m = self.n_features, self.n_outputs
        if len(subspaces) != m:
            raise ValueError(f'need {m} subspaces, got {len(subspaces)}')
        if self.subspaces_ is None:
            prev_B = [np.eye(p)] * m
            prev_R = [self.R_] * m
            prev_Z = [self.Z_[:, i:i + 1] for i in range(m)]
        else:
            prev_B, prev_R, prev_Z = self.subspaces_, self.Rs_, self.Zs_
        new_B, new_R, new_Z, info = [], [], [], []
        for i in range(m):
            B = np.asarray(subspaces[i], dtype=float)
            if B.ndim != 2 or B.shape[1] != p:
                raise ValueError(f'subspace {i} must have shape (k, {p}), got {B.shape}')
            if B.shape[0] and not np.all(np.isfinite(B)):
                raise ValueError(f'subspace {i} contains NaN or infinite values')
            if B.shape[0]:                           # orthonormal rows spanning the same space
                u, s, vt = np.linalg.svd(B, full_matrices=False)
                B = vt[s > 1e-9 * max(1.0, s[0])]
            if self.subspaces_ is not None and B.shape[0]:     # intersect with the current subspace
                B = _null_rows(np.vstack([np.eye(p) - B.T @ B, np.eye(p) - prev_B[i].T @ prev_B[i]]))
            if B.shape[0] == 0:
                raise ValueError(f'the relations leave no coefficient for output {i} (G_{i} = 0 forced)')
            T = prev_B[i] @ B.T                      # c_prev = T c_new
            Qm, Rn = np.linalg.qr(prev_R[i] @ T)
            Zn = Qm.T @ prev_Z[i]
            loss = max(0.0, float(np.sum(prev_Z[i] ** 2) - np.sum(Zn ** 2)))
            info.append({'k': int(B.shape[0]),
                         'rms_increase': float(np.sqrt(loss / self.w_sum_)) if self.w_sum_ > 0 else 0.0})
            sign = np.where(np.diag(Rn) < 0, -1.0, 1.0)     # positive diagonal, as Givens keeps it
            new_B.append(B)
            new_R.append(sign[:, None] * Rn)
            new_Z.append(sign[:, None] * Zn)
        if not dry_run:
            self.subspaces_, self.Rs_, self.Zs_ = new_B, new_R, new_Z
            self.R_ = self.Z_ = None
            self._solve()
        return info

    # -- persistence ---------------------------------------------------------
    def get_params(self):
        return {'n_joints': self.n_joints, 'n_outputs': self.n_outputs,
                'tau_home': self.tau_home.tolist(), 'forgetting': self.forgetting,
                'prior': self.prior, 'features': [list(f) for f in self.features]}

    def _arrays(self):
        common = {'n_samples_seen': np.array(self.n_samples_seen_), 'w_sum': np.array(self.w_sum_)}
        if self.subspaces_ is None:
            return {'R': self.R_, 'Z': self.Z_, **common}
        out = {'restricted': np.array(len(self.subspaces_)), **common}
        for i, (B, R, Z) in enumerate(zip(self.subspaces_, self.Rs_, self.Zs_)):
            out.update({f'B{i}': B, f'R{i}': R, f'Z{i}': Z})
        return out

    @staticmethod
    def _check_factor(path, R, name):
        if np.any(np.tril(R, -1) != 0) or np.any(np.diag(R) == 0):
            raise ValueError(f'{path}: corrupt learner file ({name} is not a regular upper-triangular factor)')

    def _restore(self, path, arrays):
        """Fill the fitted state from a file's arrays (checked)."""
        p, m = self.n_features, self.n_outputs
        model_file.require_arrays(path, arrays, {'n_samples_seen': ()})
        if 'restricted' in arrays:
            if int(arrays['restricted']) != m:
                raise ValueError(f'{path}: corrupt learner file (restricted to {int(arrays["restricted"])} outputs, '
                                 f'model has {m})')
            Bs, Rs, Zs = [], [], []
            for i in range(m):
                model_file.require_arrays(path, arrays, {f'B{i}': (None, p)})
                k = arrays[f'B{i}'].shape[0]
                model_file.require_arrays(path, arrays, {f'R{i}': (k, k), f'Z{i}': (k, 1)})
                self._check_factor(path, arrays[f'R{i}'], f'R{i}')
                Bs.append(arrays[f'B{i}'].astype(float))
                Rs.append(arrays[f'R{i}'].astype(float))
                Zs.append(arrays[f'Z{i}'].astype(float))
            self.subspaces_, self.Rs_, self.Zs_ = Bs, Rs, Zs
            self.R_ = self.Z_ = None
        else:
            model_file.require_arrays(path, arrays, {'R': (p, p), 'Z': (p, m)})
            R = arrays['R'].astype(float)
            self._check_factor(path, R, 'R')
            self.R_, self.Z_ = R, arrays['Z'].astype(float)
        self.n_samples_seen_ = int(arrays['n_samples_seen'])
        self.w_sum_ = float(arrays['w_sum']) if 'w_sum' in arrays else float(self.n_samples_seen_)
        self._solve()
