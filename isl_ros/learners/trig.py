"""Weighted recursive least squares over the trigonometric gravity basis.

For a rigid serial arm with revolute joints every gravity torque G_i(q) is a
linear combination of the products over joints of {1, cos q_j, sin q_j}
(3^n features; the arm's geometry and masses enter only the coefficients).
``TrigRLS`` fits the coefficients Theta (p features x m outputs) online by
minimising  sum_t lambda^(T-t) w_t |tau_t - Theta^T phi(q_t)|^2
+ prior |Theta - Theta_0|^2,  where Theta_0 maps the constant feature to
``tau_home`` (Alg. 1 line 2: the initial prediction is tau_home everywhere).

Implementation: square-root (QR) RLS -- the upper-triangular factor R of the
information matrix and Z = R Theta are updated by one Householder fold per sample
(LAPACK ``dtpqrt``), O(p^2), numerically stable even for a tiny ``prior``.
"""
import itertools

import numpy as np
from scipy.linalg import lapack

from . import change, model_file

KIND = 'trig'


def _back_substitute(R, Z, trans=0):
    """Solve R C = Z (``trans`` 1: R^T C = Z) for upper-triangular R: LAPACK's triangular solve
    (``dtrtrs``), O(p^2).  Raises numpy's LinAlgError for a singular R, as ``np.linalg.solve`` did.
    (Slower with OpenBLAS's threads than with one, ``bench/bench_trig_update.py``: isl_ros runs
    BLAS on one thread, see ``isl_ros/__init__.py``.)"""
    C, info = lapack.dtrtrs(R, Z, lower=0, trans=trans)
    if info != 0:
        raise np.linalg.LinAlgError(f'singular square-root information (dtrtrs info {info})')
    return C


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


def _diagonal_signs(R):
    """+1 / -1 per row of a triangular factor: multiplying its rows by these makes its diagonal positive,
    so every QR here gives the unique factor the row fold keeps (R and Z rows flipped together)."""
    return np.where(np.diagonal(R) < 0, -1.0, 1.0)


def _fold_row(R, Z, v, r):
    """Fold one row (v, r) into the square-root information pair (R, Z) in place: the QR of
    [[R, Z], [v, r]] by one LAPACK call (``dtpqrt``: Householder, triangular-pentagonal), O(p^2).

    [R Z] is padded with zero rows to a square upper-triangular matrix; the reflections of
    the padding columns touch only the padding rows, so the top p rows are R' and Z' of the
    fold.  Rows are signed so that R keeps a positive diagonal (the unique QR, as the Givens
    rotations this replaces kept it; same R and Z to rounding, about 5x faster for p = 81)."""
    p, k = R.shape[0], Z.shape[1]
    A = np.zeros((p + k, p + k), order='F')
    A[:p, :p], A[:p, p:] = R, Z
    B = np.empty((1, p + k), order='F')
    B[0, :p], B[0, p:] = v, r
    A, _, _, info = lapack.dtpqrt(0, 1, A, B, overwrite_a=1, overwrite_b=1)
    if info != 0:
        raise np.linalg.LinAlgError(f'dtpqrt info {info}')
    sign = _diagonal_signs(A[:p, :p])[:, None]
    R[:] = A[:p, :p] * sign
    Z[:] = A[:p, p:] * sign


def _forget(R, Z, lam, floor):
    """Exponential forgetting with an information floor, in place: J <- lam J + (1 - lam) floor I.

    J = R^T R is the information matrix.  The floor is anchored at the current
    estimate (Z follows so that R^-1 Z does not change), so directions the data
    no longer excite keep what they were instead of winding up (with floor 0, R
    shrinks by sqrt(lam) per sample in every direction and, under data that
    excite few directions, the unexcited ones decay until round-off moves them).
    """
    if floor <= 0:
        R *= np.sqrt(lam)
        Z *= np.sqrt(lam)
        return
    theta = _back_substitute(R, Z)
    p = R.shape[0]
    Rn = np.linalg.qr(np.vstack([np.sqrt(lam) * R, np.sqrt((1.0 - lam) * floor) * np.eye(p)]), mode='r')
    Rn *= _diagonal_signs(Rn)[:, None]
    R[:] = Rn
    Z[:] = Rn @ theta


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
    ``features`` optional list of index tuples restricting the basis;
    ``forgetting_floor`` >= 0 the information (per unit sample weight) that
    forgetting leaves in every direction and a detected change resets to, around
    the current estimate (:func:`_forget`); ``change_detection`` judge every
    sample's a priori residual and reset on a change, with ``change_threshold``
    [Nm], ``change_sigmas`` and ``change_confirm`` (:mod:`isl_ros.learners.change`).
    """

    kind = KIND

    def __init__(self, n_joints, n_outputs=None, tau_home=None, forgetting=1.0, prior=1e-12,
                 features=None, forgetting_floor=change.DEFAULT_FLOOR, change_detection=False,
                 change_threshold=change.DEFAULT_THRESHOLD, change_sigmas=change.DEFAULT_SIGMAS,
                 change_confirm=change.DEFAULT_CONFIRM):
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
        self.forgetting_floor = float(forgetting_floor)
        if not (np.isfinite(self.forgetting_floor) and self.forgetting_floor >= 0):
            raise ValueError(f'forgetting_floor must be >= 0, got {forgetting_floor}')
        self.change_detection = bool(change_detection)
        if self.change_detection and self.forgetting_floor <= 0:
            raise ValueError('change_detection needs forgetting_floor > 0 (the information a reset leaves)')
        self.detector_ = (change.ChangeDetector(change_threshold, change_sigmas, change_confirm)
                          if self.change_detection else None)
        self.suspects_ = change.Suspects(self.n_joints, self.n_outputs)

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

        A zero-weight sample is a no-op (no forgetting step either).  With
        ``change_detection`` each sample is first judged by its a priori residual
        (:mod:`isl_ros.learners.change`); a detected change resets the information
        to ``forgetting_floor`` around the current estimate and the suspicious
        samples are learned again on top of it.
        """
        X, y, w = model_file.check_fit_args(X, y, sample_weight, self.n_joints, self.n_outputs)
        blocks = self._blocks(trig_features(X, self.features))
        for t in range(len(X)):
            self.n_samples_seen_ += 1
            if w[t] == 0.0:
                continue
            if self.detector_ is not None and self._judge(blocks, t, X[t], y[t], w[t]) == change.CHANGE:
                self._reset_blocks(blocks)
                Xs, ys, ws = self.suspects_.take()
                suspects = self._blocks(trig_features(Xs, self.features), blocks)
                for k in range(len(Xs)):
                    self._fold(suspects, k, ys[k], ws[k])
                continue
            self._fold(blocks, t, y[t], w[t])
        self._store(blocks)
        self._solve()
        return self

    # -- the square-root information blocks: one (all outputs), or one per output when restricted ---
    def _blocks(self, Phi, like=None):
        """[(R, Z, Phi_b, cols)]: working copies of the factors (or those of ``like``) with the features."""
        if self.subspaces_ is None:
            R, Z = (self.R_.copy(), self.Z_.copy()) if like is None else like[0][:2]
            return [(R, Z, Phi, slice(None))]
        src = [(R.copy(), Z.copy()) for R, Z in zip(self.Rs_, self.Zs_)] if like is None else \
            [b[:2] for b in like]
        return [(R, Z, Phi @ B.T, slice(i, i + 1)) for i, ((R, Z), B) in enumerate(zip(src, self.subspaces_))]

    def _store(self, blocks):
        if self.subspaces_ is None:
            self.R_, self.Z_ = blocks[0][0], blocks[0][1]
        else:
            self.Rs_, self.Zs_ = [b[0] for b in blocks], [b[1] for b in blocks]

    def _fold(self, blocks, t, tau, wi):
        """One sample into every block: forgetting (with its floor), then the row fold."""
        self.w_sum_ = self.forgetting * self.w_sum_ + wi
        sw = np.sqrt(wi)
        for R, Z, Phi, cols in blocks:
            if self.forgetting != 1.0:
                _forget(R, Z, self.forgetting, self.forgetting_floor)
            _fold_row(R, Z, sw * Phi[t], sw * np.atleast_1d(tau[cols]))

    def _judge(self, blocks, t, x, tau, wi):
        """The detector's verdict on one sample from its a priori residual and leverage (per block)."""
        num = 0.0
        for R, Z, Phi, cols in blocks:
            e = np.atleast_1d(tau[cols]) - Phi[t] @ _back_substitute(R, Z)
            u = _back_substitute(R, Phi[t], trans=1)
            num += float(e @ e) / (1.0 / wi + float(u @ u))
        verdict = self.detector_.update(np.sqrt(num / self.n_outputs))
        if verdict == change.NORMAL:
            self.suspects_.clear()
        else:
            self.suspects_.add(x, tau, wi, self.detector_.confirm)
        return verdict

    def _reset_blocks(self, blocks):
        """Covariance resetting: information forgetting_floor * I around the current estimate."""
        c = np.sqrt(self.forgetting_floor)
        for R, Z, _, _ in blocks:
            theta = _back_substitute(R, Z)
            R[:] = c * np.eye(R.shape[0])
            Z[:] = R @ theta
        self.w_sum_ = 0.0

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
            sign = _diagonal_signs(Rn)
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
        out = {'n_joints': self.n_joints, 'n_outputs': self.n_outputs,
               'tau_home': self.tau_home.tolist(), 'forgetting': self.forgetting,
               'prior': self.prior, 'features': [list(f) for f in self.features],
               'forgetting_floor': self.forgetting_floor, 'change_detection': self.change_detection}
        if self.detector_ is not None:
            out.update({f'change_{k}': v for k, v in self.detector_.get_params().items() if k != 'noise_rate'})
        return out

    @property
    def changes_detected(self):
        """Changes the detector found so far (0 without change_detection)."""
        return 0 if self.detector_ is None else self.detector_.changes

    def _arrays(self):
        common = {'n_samples_seen': np.array(self.n_samples_seen_), 'w_sum': np.array(self.w_sum_)}
        if self.detector_ is not None:
            common.update({'change_state': self.detector_.state_array(), **self.suspects_.arrays()})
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
        change.restore_state(path, self.detector_, self.suspects_, arrays)
        self._solve()
