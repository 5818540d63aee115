"""Local Linear Map (LLM) as used by online Goal Babbling.

Rolf, Steil, Gienger (2011) "Online goal babbling for rapid bootstrapping of
inverse models in high dimensions"; paper Sec. III-A (the incremental learner
of Alg. 1).  K prototypes with centre c_k, offset b_k and matrix W_k::

    psi_k(q) = exp(-|q - c_k|^2 / (2 sigma^2)) / sum_j exp(-|q - c_j|^2 / (2 sigma^2))
    G_hat(q) = sum_k psi_k(q) (b_k + W_k (q - c_k))

With no prototype the map answers the constant ``tau_home`` for every q
(Alg. 1 line 2).  ``partial_fit`` processes the rows one after the other: if
the input is farther than ``radius`` from all centres (and fewer than
``max_prototypes`` exist) a prototype is inserted at it, with b = G_hat(q) (the
current prediction, so the output at q does not jump) and W = sum_k psi_k W_k
(the activation-weighted local slope; the full Jacobian including dpsi/dq was
tried and inflates W where neighbouring prototypes disagree); then one gradient step on E = w |tau - G_hat(q)|^2 (paper Eq. 4)::

    b_k += eta w psi_k e,     W_k += eta w psi_k e (q - c_k)^T,   e = tau - G_hat(q)

``local_fit='rls'`` replaces that step by an exact local fit (as in locally
weighted regression, Schaal & Atkeson 1998): each prototype's affine model
[b_k, W_k] is the weighted least-squares fit of the samples it has seen, each
weighted by w phi_k(q) with the *unnormalised* kernel
phi_k(q) = exp(-|q - c_k|^2 / (2 sigma^2)), updated by recursive least squares::

    x = [1, (q - c_k)/sigma],  a = w phi_k(q),  e_k = tau - (b_k + W_k (q - c_k))
    k = P_k x / (lambda / a + x^T P_k x),   [b_k; sigma W_k^T] += k e_k^T,   P_k = (P_k - k x^T P_k) / lambda

with P_k = ``rls_prior`` I at insertion (a ridge prior pulling towards the
inserted b, W) and forgetting factor lambda = ``forgetting``.  The prediction
is the same normalised blend.  The gradient step's error depends on the rate
and never vanishes; the RLS fit is exact on the data, so the error left is the
local linear approximation's (about |G''| sigma^2).
"""
import numpy as np

from . import change
from . import model_file as _persist  # renamed: the model file format and input checks

KIND = 'llm'
LOCAL_FITS = ('gradient', 'rls')


# The hyper-parameters for online Goal Babbling (the class's own default fit is the
# paper's gradient step, Eq. 4).  The learner node and the published runs add the
# per-robot rows of ``isl_ros.defaults`` on top (radius, sigma and
# local_fit='rls': the gradient step's late error keeps fluctuating around the
# paper's figures, the exact local fit settles; bench/results/llm_schedule/).
ONLINE_DEFAULTS = {'radius': 0.05, 'sigma': 0.025, 'learning_rate': 0.8, 'matrix_rate': 1.0,
                   'rate_decay': 300.0, 'max_prototypes': 5000}


class LocalLinearMap(_persist.Persistent):
    """Online LLM regressor: rows of X are configurations q [rad], rows of y torques tau [Nm].

    Parameters: ``n_joints`` input dimension; ``n_outputs`` (default n_joints);
    ``radius`` insertion distance [rad]; ``sigma`` Gaussian width (default
    radius/2); ``learning_rate`` eta of the gradient step (0 < eta <= 1);
    ``tau_home`` initial constant output (default zeros); ``max_prototypes``;
    ``matrix_rate`` the step of the local linear maps W_k relative to
    ``learning_rate``, in units of 1/sigma^2 (default 0: the plain gradient,
    whose W step shrinks with |q - c_k|^2; a value around 0.5 normalises it so
    offsets and slopes learn at comparable speed); ``rate_decay`` (default 0
    = constant rate): each prototype's rate becomes
    eta / (1 + A_k / rate_decay), A_k its accumulated weighted activation,
    floored at ``min_rate`` -- a running average, so the constant-rate noise
    floor of the online gradient goes away where the arm has been often;
    ``local_fit`` 'gradient' (the paper's Eq. 4 step, default) or 'rls' (exact
    weighted local fits, see the module docstring; ``learning_rate``,
    ``matrix_rate``, ``rate_decay`` and ``min_rate`` are then unused);
    ``rls_prior`` the RLS's initial P (> 0; larger = weaker prior);
    ``forgetting`` its factor lambda in (0, 1] (see :meth:`_rls_step`: a
    prototype forgets in proportion to its activation, and never below its
    insertion prior); ``rls_cutoff``: prototypes with phi_k(q) below it are not
    updated by a sample (speed); ``change_detection`` (local_fit 'rls' only):
    judge every sample's a priori residual, and on a change learn again from
    scratch (:meth:`_relearn`: every prototype dropped, then the suspicious
    samples learned), with ``change_threshold`` [Nm], ``change_sigmas``, ``change_confirm``
    (:mod:`isl_ros.learners.change`).  The gradient step needs no detector: it
    forgets by its rate (constant, or with ``rate_decay`` floored at ``min_rate``).
    """

    kind = KIND
    restarts_on_change = True       # a detected change re-learns from scratch: babbling starts from home again

    def __init__(self, n_joints, n_outputs=None, radius=0.3, sigma=None, learning_rate=0.5,
                 tau_home=None, max_prototypes=2000, matrix_rate=0.0, rate_decay=0.0, min_rate=0.0,
                 local_fit='gradient', rls_prior=100.0, forgetting=1.0, rls_cutoff=1e-3,
                 change_detection=False, change_threshold=change.DEFAULT_THRESHOLD,
                 change_sigmas=change.DEFAULT_SIGMAS, change_confirm=change.DEFAULT_CONFIRM):
        self.n_joints = int(n_joints)
        self.n_outputs = self.n_joints if n_outputs is None else int(n_outputs)
        if self.n_joints < 1 or self.n_outputs < 1:
            raise ValueError('n_joints and n_outputs must be >= 1')
        self.radius = float(radius)
        self.sigma = self.radius / 2.0 if sigma is None else float(sigma)
        self.learning_rate = float(learning_rate)
        self.max_prototypes = int(max_prototypes)
        self.matrix_rate = float(matrix_rate)
        self.rate_decay = float(rate_decay)
        self.min_rate = float(min_rate)
        self.local_fit = str(local_fit)
        self.rls_prior = float(rls_prior)
        self.forgetting = float(forgetting)
        self.rls_cutoff = float(rls_cutoff)
        if self.local_fit not in LOCAL_FITS:
            raise ValueError(f"local_fit must be one of {', '.join(LOCAL_FITS)}, got {local_fit!r}")
        if not (np.isfinite(self.rls_prior) and self.rls_prior > 0):
            raise ValueError(f'rls_prior must be > 0, got {rls_prior}')
        if not (np.isfinite(self.forgetting) and 0 < self.forgetting <= 1):
            raise ValueError(f'forgetting must be in (0, 1], got {forgetting}')
        if not (np.isfinite(self.rls_cutoff) and 0 <= self.rls_cutoff < 1):
            raise ValueError(f'rls_cutoff must be in [0, 1), got {rls_cutoff}')
        if not (np.isfinite(self.rate_decay) and self.rate_decay >= 0):
            raise ValueError(f'rate_decay must be >= 0, got {rate_decay}')
        if not (np.isfinite(self.min_rate) and 0 <= self.min_rate <= 1):
            raise ValueError(f'min_rate must be in [0, 1], got {min_rate}')
        if not (np.isfinite(self.matrix_rate) and self.matrix_rate >= 0):
            raise ValueError(f'matrix_rate must be >= 0, got {matrix_rate}')
        if not (np.isfinite(self.radius) and self.radius > 0):
            raise ValueError(f'radius must be > 0, got {radius}')
        if not (np.isfinite(self.sigma) and self.sigma > 0):
            raise ValueError(f'sigma must be > 0, got {sigma}')
        if not (0 < self.learning_rate <= 1):
            raise ValueError(f'learning_rate must be in (0, 1], got {learning_rate}')
        if self.max_prototypes < 1:
            raise ValueError('max_prototypes must be >= 1')
        self.tau_home = (np.zeros(self.n_outputs) if tau_home is None
                         else _persist.check_vector(tau_home, self.n_outputs, 'tau_home'))
        n, m = self.n_joints, self.n_outputs
        self.centers_ = np.empty((0, n))
        self.offsets_ = np.empty((0, m))
        self.matrices_ = np.empty((0, m, n))
        self.activity_ = np.empty(0)
        self.precisions_ = np.empty((0, n + 1, n + 1))    # RLS's P_k (local_fit='rls' only)
        self.n_samples_seen_ = 0
        self.change_detection = bool(change_detection)
        if self.change_detection and self.local_fit != 'rls':
            raise ValueError("change_detection needs local_fit 'rls' (the gradient step forgets by its rate)")
        self.detector_ = (change.ChangeDetector(change_threshold, change_sigmas, change_confirm)
                          if self.change_detection else None)
        self.suspects_ = change.Suspects(n, m)

    # -- model ---------------------------------------------------------------
    @property
    def n_prototypes(self):
        return self.centers_.shape[0]

    def _activations(self, X):
        """Normalised Gaussian activations psi (N, K), computed stably."""
        d2 = ((X[:, None, :] - self.centers_[None, :, :]) ** 2).sum(axis=2)
        a = -d2 / (2.0 * self.sigma ** 2)
        a -= a.max(axis=1, keepdims=True)
        e = np.exp(a)
        return e / e.sum(axis=1, keepdims=True)

    def _predict(self, X):
        if self.n_prototypes == 0:
            return np.tile(self.tau_home, (X.shape[0], 1))
        psi = self._activations(X)
        K, m, n = self.matrices_.shape
        const = self.offsets_ - np.einsum('kmn,kn->km', self.matrices_, self.centers_)
        Wmix = (psi @ self.matrices_.reshape(K, m * n)).reshape(-1, m, n)
        return psi @ const + np.einsum('imn,in->im', Wmix, X)

    def predict(self, X):
        """Torques for configurations X (N, n) -> (N, m); a 1-D q gives a 1-D tau."""
        X = np.asarray(X, dtype=float)
        if X.ndim == 1:
            return self._predict(_persist.check_X(X[None, :], self.n_joints))[0]
        return self._predict(_persist.check_X(X, self.n_joints))

    def jacobian(self, q):
        """dG_hat/dq at one configuration q, shape (m, n)."""
        q = _persist.check_X(np.asarray(q, dtype=float)[None, :], self.n_joints)[0]
        return self._jacobian(q)

    def _jacobian(self, q):
        if self.n_prototypes == 0:
            return np.zeros((self.n_outputs, self.n_joints))
        psi = self._activations(q[None, :])[0]
        diff = q - self.centers_
        local = self.offsets_ + np.einsum('kmn,kn->km', self.matrices_, diff)  # f_k(q)
        grad_logit = -diff / self.sigma ** 2                                      # (K, n)
        dpsi = psi[:, None] * (grad_logit - psi @ grad_logit)                     # dpsi_k/dq
        return np.einsum('k,kmn->mn', psi, self.matrices_) + local.T @ dpsi

    def _insert(self, q):
        tau = self._predict(q[None, :])[0]
        if self.n_prototypes:
            psi = self._activations(q[None, :])[0]
            J = np.einsum('k,kmn->mn', psi, self.matrices_)
        else:
            J = np.zeros((self.n_outputs, self.n_joints))
        self.centers_ = np.vstack([self.centers_, q[None, :]])
        self.offsets_ = np.vstack([self.offsets_, tau[None, :]])
        self.matrices_ = np.concatenate([self.matrices_, J[None]], axis=0)
        self.activity_ = np.append(self.activity_, 0.0)
        if self.local_fit == 'rls':
            P0 = self.rls_prior * np.eye(self.n_joints + 1)
            self.precisions_ = np.concatenate([self.precisions_, P0[None]], axis=0)

    def partial_fit(self, X, y, sample_weight=None):
        """One online pass over the rows (Eq. 4 gradient step per sample); returns self."""
        X, y, w = _persist.check_fit_args(X, y, sample_weight, self.n_joints, self.n_outputs)
        eta = self.learning_rate
        for q, tau, wi in zip(X, y, w):
            self.n_samples_seen_ += 1
            if wi == 0.0:          # a zero-weight sample changes nothing (no insertion either)
                continue
            if self.n_prototypes < self.max_prototypes:
                if self.n_prototypes == 0 or np.min(
                        np.linalg.norm(self.centers_ - q, axis=1)) > self.radius:
                    self._insert(q)
            if self.local_fit == 'rls':
                if self.detector_ is not None and self._judge(q, tau, wi) == change.CHANGE:
                    self._relearn()
                    for qs, ts, ws in zip(*self.suspects_.take()):
                        if not self.n_prototypes or np.min(np.linalg.norm(self.centers_ - qs, axis=1)) > self.radius:
                            self._insert(qs)
                        self._rls_step(qs, ts, ws)
                    continue
                self._rls_step(q, tau, wi)
                continue
            psi = self._activations(q[None, :])[0]
            err = tau - self._predict(q[None, :])[0]
            if self.rate_decay:
                rate = np.maximum(eta / (1.0 + self.activity_ / self.rate_decay), self.min_rate)
                self.activity_ += wi * psi
                g = rate * wi * psi
            else:
                g = eta * wi * psi                               # (K,)
            self.offsets_ += g[:, None] * err[None, :]
            gw = g * (1.0 + self.matrix_rate / self.sigma ** 2) if self.matrix_rate else g
            self.matrices_ += gw[:, None, None] * err[None, :, None] * (q - self.centers_)[:, None, :]
        return self

    def _rls_step(self, q, tau, wi):
        """One weighted RLS update of every prototype with phi_k(q) >= rls_cutoff (module docstring).

        With forgetting lambda < 1, prototype k forgets with lambda_k = 1 - (1 - lambda) min(a_k, 1)
        (a_k = w phi_k(q), its share of the sample: a prototype the arm only brushes forgets
        little) and its information never falls below the insertion prior's I / rls_prior,
        anchored at its current model: J_k <- lambda_k J_k + (1 - lambda_k) I / rls_prior + a_k x x^T.
        (Without the floor a prototype brushed by many weakly active samples winds its P up.)
        """
        diff = q - self.centers_
        phi = np.exp(-np.einsum('kn,kn->k', diff, diff) / (2.0 * self.sigma ** 2))
        idx = np.nonzero(phi >= max(self.rls_cutoff, 1e-300))[0]
        if not len(idx):
            return
        a = wi * phi[idx]
        x = np.concatenate([np.ones((len(idx), 1)), diff[idx] / self.sigma], axis=1)   # (k, n+1)
        P = self.precisions_[idx]
        err = tau - (self.offsets_[idx] + np.einsum('kmn,kn->km', self.matrices_[idx], diff[idx]))
        if self.forgetting == 1.0:
            Px = np.einsum('kij,kj->ki', P, x)
            gain = Px / (1.0 / a + np.einsum('ki,ki->k', x, Px))[:, None]
            P = P - gain[:, :, None] * Px[:, None, :]
            P = 0.5 * (P + P.transpose(0, 2, 1))
        else:
            lam = 1.0 - (1.0 - self.forgetting) * np.minimum(a, 1.0)
            J = lam[:, None, None] * np.linalg.inv(P) + a[:, None, None] * x[:, :, None] * x[:, None, :]
            J += ((1.0 - lam) / self.rls_prior)[:, None, None] * np.eye(x.shape[1])
            P = np.linalg.inv(J)
            P = 0.5 * (P + P.transpose(0, 2, 1))
            gain = a[:, None] * np.einsum('kij,kj->ki', P, x)
        self.offsets_[idx] += gain[:, :1] * err
        self.matrices_[idx] += err[:, :, None] * (gain[:, None, 1:] / self.sigma)
        self.precisions_[idx] = P
        self.activity_[idx] += a

    def _judge(self, q, tau, wi):
        """The detector's verdict on one sample: its a priori residual against the blend, normalised by
        the blend's leverage h = sum_k psi_k^2 x_k^T P_k x_k (a new prototype: P = rls_prior I, large h)."""
        diff = q - self.centers_
        psi = self._activations(q[None, :])[0]
        x = np.concatenate([np.ones((len(diff), 1)), diff / self.sigma], axis=1)
        h = float(np.einsum('k,ki,kij,kj->', psi ** 2, x, self.precisions_, x))
        e = tau - self._predict(q[None, :])[0]
        verdict = self.detector_.update(change.normalised_residual(e, wi, h))
        if verdict == change.NORMAL:
            self.suspects_.clear()
        else:
            self.suspects_.add(q, tau, wi, self.detector_.confirm)
        return verdict

    def _relearn(self):
        """A detected change: learn again from scratch (the map answers ``tau_home`` until new prototypes
        come, Alg. 1 l. 2).

        Resetting only each prototype's P to its prior (keeping its local model, as trig keeps its
        estimate) does not recover: a local model changes only where new samples land, and after a
        payload change the commanded Ĝ_old(q*) settles the arm far from q* (2R, 0.5 kg: a median 0.5 rad
        = 20 sigma away, bench/results/llm_payload_change.md), where the old prototypes are refitted while those at
        the targets are never visited again.  Dropping them lets Goal Babbling bootstrap the new arm as
        it did the old one: from home (``restarts_on_change``: the babbler and the reference loop send
        the arm home when their copy of the learner has re-learned), its SST estimate and goals kept.
        """
        n, m = self.n_joints, self.n_outputs
        self.centers_, self.offsets_ = np.empty((0, n)), np.empty((0, m))
        self.matrices_, self.activity_ = np.empty((0, m, n)), np.empty(0)
        self.precisions_ = np.empty((0, n + 1, n + 1))

    @property
    def changes_detected(self):
        """Changes the detector found so far (0 without change_detection)."""
        return 0 if self.detector_ is None else self.detector_.changes

    # -- persistence ---------------------------------------------------------
    def get_params(self):
        return {'n_joints': self.n_joints, 'n_outputs': self.n_outputs, 'radius': self.radius,
                'sigma': self.sigma, 'learning_rate': self.learning_rate,
                'tau_home': self.tau_home.tolist(), 'max_prototypes': self.max_prototypes,
                'matrix_rate': self.matrix_rate, 'rate_decay': self.rate_decay, 'min_rate': self.min_rate,
                'local_fit': self.local_fit, 'rls_prior': self.rls_prior, 'forgetting': self.forgetting,
                'rls_cutoff': self.rls_cutoff, 'change_detection': self.change_detection,
                **({f'change_{k}': v for k, v in self.detector_.get_params().items() if k != 'noise_rate'}
                   if self.detector_ is not None else {})}

    def _arrays(self):
        return {'centers': self.centers_, 'offsets': self.offsets_, 'matrices': self.matrices_,
                'activity': self.activity_, 'precisions': self.precisions_,
                'n_samples_seen': np.array(self.n_samples_seen_),
                **({'change_state': self.detector_.state_array(), **self.suspects_.arrays()}
                   if self.detector_ is not None else {})}

    def _restore(self, path, arrays):
        """Fill the fitted state from a file's arrays (checked)."""
        n, m = self.n_joints, self.n_outputs
        _persist.require_arrays(path, arrays, {'centers': (None, n), 'offsets': (None, m),
                                               'matrices': (None, m, n), 'n_samples_seen': ()})
        K = arrays['centers'].shape[0]
        if arrays['offsets'].shape[0] != K or arrays['matrices'].shape[0] != K:
            raise ValueError(f'{path}: corrupt learner file (inconsistent prototype counts)')
        self.centers_ = arrays['centers'].astype(float)
        self.offsets_ = arrays['offsets'].astype(float)
        self.matrices_ = arrays['matrices'].astype(float)
        self.n_samples_seen_ = int(arrays['n_samples_seen'])
        act = arrays.get('activity') if hasattr(arrays, 'get') else None
        self.activity_ = (np.asarray(act, dtype=float) if act is not None and np.shape(act) == (K,)
                           else np.zeros(K))
        prec = arrays.get('precisions') if hasattr(arrays, 'get') else None
        if self.local_fit == 'rls':
            if prec is None or np.shape(prec) != (K, n + 1, n + 1) or not np.all(np.isfinite(prec)):
                raise ValueError(f'{path}: corrupt learner file (RLS precisions missing, of the wrong shape '
                                 'or not finite)')
            self.precisions_ = np.asarray(prec, dtype=float)
        else:
            self.precisions_ = np.empty((0, n + 1, n + 1))
        change.restore_state(path, self.detector_, self.suspects_, arrays)
