"""Baseline regressors to compare with: well-kept scikit-learn regressors behind the isl_ros learner API.

Kinds ``knn`` (``KNeighborsRegressor``), ``gp`` (``GaussianProcessRegressor``)
and ``mlp`` (``MLPRegressor``, one hidden layer, fitted in batch with L-BFGS).
They are *batch* learners: every ``partial_fit`` appends the rows to the stored
training data and refits on all of it (cheap enough for the comparisons in
``bench/learner_comparison.py`` and the ``batch`` tool; far too slow to be fed
sample by sample in a live learner node at thousands of samples -- use
``llm``/``trig`` there, or serve a batch-trained model, see msgs_doc/batch.md).
``fit(X, y)`` forgets the stored data first.

Sample weights: rows with weight 0 are dropped; other weights are ignored by
``knn`` and ``gp`` (scikit-learn has no weighted fit for them) and passed to
``MLPRegressor.fit`` for ``mlp``.

Persistence: the common npz + JSON header format (``model_file``), never pickle.
Every kind stores its hyper-parameters and the training data; ``gp`` also the
fitted kernel hyper-parameters (refitted on load with the optimiser off, so the
prediction is the same), ``mlp`` the network weights and scalings (predictions
after load use the stored weights directly -- no refit, bit-identical).

scikit-learn is imported lazily: the other learner kinds work without it.
"""
import numpy as np

from . import model_file


def _sklearn():
    try:
        import sklearn  # noqa: F401
    except ImportError:  # pragma: no cover - depends on the environment
        raise ImportError("learner kinds 'knn', 'gp' and 'mlp' need scikit-learn "
                          "(pip install -r requirements.txt)") from None


class _Baseline(model_file.Persistent):
    """Common part: accumulated data, validation, persistence."""

    kind = None

    def __init__(self, n_joints, n_outputs=None, tau_home=None):
        self.n_joints = int(n_joints)
        self.n_outputs = self.n_joints if n_outputs is None else int(n_outputs)
        if self.n_joints < 1 or self.n_outputs < 1:
            raise ValueError('n_joints and n_outputs must be >= 1')
        self.tau_home = (np.zeros(self.n_outputs) if tau_home is None
                         else model_file.check_vector(tau_home, self.n_outputs, 'tau_home'))
        self.X_ = np.zeros((0, self.n_joints))
        self.y_ = np.zeros((0, self.n_outputs))
        self.w_ = np.zeros(0)
        self.n_samples_seen_ = 0
        self.meta = {}

    # -- API -------------------------------------------------------------------
    def partial_fit(self, X, y, sample_weight=None):
        """Append the rows (weight-0 rows dropped) and refit on all stored data; returns self."""
        X, y, w = model_file.check_fit_args(X, y, sample_weight, self.n_joints, self.n_outputs)
        self.n_samples_seen_ += len(X)
        keep = w > 0
        if not np.any(keep):
            return self
        self.X_ = np.vstack([self.X_, X[keep]])
        self.y_ = np.vstack([self.y_, y[keep]])
        self.w_ = np.concatenate([self.w_, w[keep]])
        _sklearn()
        self._refit()
        return self

    def fit(self, X, y, sample_weight=None):
        """Forget the stored data, then :meth:`partial_fit`."""
        self.X_ = np.zeros((0, self.n_joints))
        self.y_ = np.zeros((0, self.n_outputs))
        self.w_ = np.zeros(0)
        self.n_samples_seen_ = 0
        self._clear()
        return self.partial_fit(X, y, sample_weight)

    @property
    def n_train(self):
        return len(self.X_)

    def predict(self, X):
        """Torques for configurations X (N, n) -> (N, m); a 1-D q gives a 1-D tau.

        Before any data: tau_home everywhere (Alg. 1 l. 2)."""
        X = np.asarray(X, dtype=float)
        single = X.ndim == 1
        X = model_file.check_X(X[None, :] if single else X, self.n_joints)
        if not self._fitted():
            out = np.tile(self.tau_home, (len(X), 1))
        else:
            out = np.asarray(self._predict(X), dtype=float).reshape(len(X), self.n_outputs)
        return out[0] if single else out

    # -- persistence -------------------------------------------------------------
    def get_params(self):
        return {'n_joints': self.n_joints, 'n_outputs': self.n_outputs, 'tau_home': self.tau_home.tolist(),
                **self._hyper()}

    def _arrays(self):
        arrays = {'X': self.X_, 'y': self.y_, 'w': self.w_, 'n_samples_seen': np.array(self.n_samples_seen_)}
        arrays.update(self._state_arrays())
        return arrays

    def _restore(self, path, arrays):
        """Fill the training data and the kind's fitted state from a file's arrays (checked)."""
        n, m = self.n_joints, self.n_outputs
        model_file.require_arrays(path, arrays, {'X': (None, n), 'y': (None, m), 'w': (None,),
                                               'n_samples_seen': ()})
        if not (len(arrays['X']) == len(arrays['y']) == len(arrays['w'])):
            raise ValueError(f'{path}: corrupt learner file (X, y, w differ in length)')
        self.X_ = arrays['X'].astype(float)
        self.y_ = arrays['y'].astype(float)
        self.w_ = arrays['w'].astype(float)
        self.n_samples_seen_ = int(arrays['n_samples_seen'])
        self._restore_state(path, arrays)

    # -- per kind ------------------------------------------------------------------
    def _hyper(self):
        return {}

    def _state_arrays(self):
        return {}

    def _restore_state(self, path, arrays):
        if self.n_train:
            _sklearn()
            self._refit()

    def _clear(self):
        self._est = None

    def _fitted(self):
        return getattr(self, '_est', None) is not None


class KNNRegressor(_Baseline):
    """k nearest neighbours (scikit-learn ``KNeighborsRegressor``), on raw q [rad].

    ``n_neighbors`` (5), ``weights`` ('distance' or 'uniform').  With fewer stored
    samples than ``n_neighbors`` all of them are used.
    """

    kind = 'knn'

    def __init__(self, n_joints, n_outputs=None, tau_home=None, n_neighbors=5, weights='distance'):
        super().__init__(n_joints, n_outputs, tau_home)
        self.n_neighbors = int(n_neighbors)
        if self.n_neighbors < 1:
            raise ValueError(f'n_neighbors must be >= 1, got {n_neighbors}')
        if weights not in ('distance', 'uniform'):
            raise ValueError(f"weights must be 'distance' or 'uniform', got {weights!r}")
        self.weights = weights
        self._est = None

    def _hyper(self):
        return {'n_neighbors': self.n_neighbors, 'weights': self.weights}

    def _refit(self):
        from sklearn.neighbors import KNeighborsRegressor            # optional (module docstring)
        k = min(self.n_neighbors, self.n_train)
        self._est = KNeighborsRegressor(n_neighbors=k, weights=self.weights).fit(self.X_, self.y_)

    def _predict(self, X):
        return self._est.predict(X)


class GPRegressor(_Baseline):
    """Gaussian process regression (scikit-learn ``GaussianProcessRegressor``).

    Kernel ``C * RBF(anisotropic length scales) + White``; hyper-parameters by
    maximum marginal likelihood (``n_restarts`` extra restarts), targets
    normalised.  Exact GP costs O(N^3): at most ``max_train`` samples are used
    (an evenly spaced subset of the stored ones, deterministic; all samples are
    still stored).
    """

    kind = 'gp'

    def __init__(self, n_joints, n_outputs=None, tau_home=None, max_train=600, length_scale=1.0,
                 noise_level=1e-2, n_restarts=0, seed=0, kernel_theta=None):
        super().__init__(n_joints, n_outputs, tau_home)
        self.max_train = int(max_train)
        if self.max_train < 2:
            raise ValueError(f'max_train must be >= 2, got {max_train}')
        self.length_scale = float(length_scale)
        self.noise_level = float(noise_level)
        if not (self.length_scale > 0 and self.noise_level > 0):
            raise ValueError('length_scale and noise_level must be > 0')
        self.n_restarts = int(n_restarts)
        self.seed = int(seed)
        self.kernel_theta = None if kernel_theta is None else [float(v) for v in kernel_theta]
        self._est = None

    def _hyper(self):
        return {'max_train': self.max_train, 'length_scale': self.length_scale, 'noise_level': self.noise_level,
                'n_restarts': self.n_restarts, 'seed': self.seed}

    def _subset(self):
        N = self.n_train
        if N <= self.max_train:
            return np.arange(N)
        return np.unique(np.linspace(0, N - 1, self.max_train).round().astype(int))

    def _kernel(self):
        from sklearn.gaussian_process.kernels import RBF, ConstantKernel, WhiteKernel  # optional
        return (ConstantKernel(1.0, (1e-3, 1e3)) * RBF(np.full(self.n_joints, self.length_scale), (1e-2, 1e2))
                + WhiteKernel(self.noise_level, (1e-8, 1e1)))

    def _refit(self, theta=None):
        from sklearn.gaussian_process import GaussianProcessRegressor  # optional
        idx = self._subset()
        if theta is None:
            est = GaussianProcessRegressor(self._kernel(), normalize_y=True, n_restarts_optimizer=self.n_restarts,
                                           random_state=self.seed)
        else:
            est = GaussianProcessRegressor(self._kernel().clone_with_theta(np.asarray(theta)), normalize_y=True,
                                           optimizer=None)
        import warnings
        with warnings.catch_warnings():
            warnings.simplefilter('ignore')      # ConvergenceWarning at a bound: harmless here
            self._est = est.fit(self.X_[idx], self.y_[idx])
        self.kernel_theta = self._est.kernel_.theta.tolist()

    def _state_arrays(self):
        th = [] if self.kernel_theta is None or not self._fitted() else self.kernel_theta
        return {'kernel_theta': np.asarray(th, dtype=float)}

    def _restore_state(self, path, arrays):
        if not self.n_train:
            return
        model_file.require_arrays(path, arrays, {'kernel_theta': (None,)})
        _sklearn()
        self._refit(theta=arrays['kernel_theta'])

    def _predict(self, X):
        return self._est.predict(X)


class MLPBaseline(_Baseline):
    """Feed-forward network with one hidden layer (scikit-learn ``MLPRegressor``).

    The paper's batch learner (Sec. V-B-3): ``hidden`` (20) tanh neurons, linear
    output, fitted in batch with L-BFGS (``max_iter``, ``alpha`` L2 penalty).
    Inputs and outputs are standardised with the training data's mean/std.
    ``n_init`` random initialisations (seeds ``seed``, ``seed+1``, ...); the one
    with the lowest training loss is kept.  Prediction is a numpy forward pass
    over the stored weights (identical before and after save/load).
    """

    kind = 'mlp'

    def __init__(self, n_joints, n_outputs=None, tau_home=None, hidden=20, activation='tanh', alpha=1e-5,
                 max_iter=3000, n_init=1, seed=0):
        super().__init__(n_joints, n_outputs, tau_home)
        self.hidden = int(hidden)
        if self.hidden < 1:
            raise ValueError(f'hidden must be >= 1, got {hidden}')
        if activation not in ('tanh', 'relu', 'logistic'):
            raise ValueError(f"activation must be 'tanh', 'relu' or 'logistic', got {activation!r}")
        self.activation = activation
        self.alpha = float(alpha)
        if not (self.alpha >= 0 and np.isfinite(self.alpha)):
            raise ValueError(f'alpha must be >= 0, got {alpha}')
        self.max_iter = int(max_iter)
        self.n_init = int(n_init)
        if self.max_iter < 1 or self.n_init < 1:
            raise ValueError('max_iter and n_init must be >= 1')
        self.seed = int(seed)
        self._clear()

    def _clear(self):
        self.W1_ = self.b1_ = self.W2_ = self.b2_ = None
        self.loss_ = None

    def _fitted(self):
        return self.W1_ is not None

    def _hyper(self):
        return {'hidden': self.hidden, 'activation': self.activation, 'alpha': self.alpha,
                'max_iter': self.max_iter, 'n_init': self.n_init, 'seed': self.seed}

    def _refit(self):
        import warnings

        from sklearn.neural_network import MLPRegressor            # optional (module docstring)
        X, y = self.X_, self.y_
        self.x_mean_, self.x_scale_ = X.mean(axis=0), X.std(axis=0)
        self.x_scale_[self.x_scale_ < 1e-12] = 1.0
        self.y_mean_, self.y_scale_ = y.mean(axis=0), y.std(axis=0)
        self.y_scale_[self.y_scale_ < 1e-12] = 1.0
        Xs = (X - self.x_mean_) / self.x_scale_
        ys = (y - self.y_mean_) / self.y_scale_
        best = None
        for k in range(self.n_init):
            est = MLPRegressor(hidden_layer_sizes=(self.hidden,), activation=self.activation, solver='lbfgs',
                               alpha=self.alpha, max_iter=self.max_iter, max_fun=4 * self.max_iter, tol=1e-12,
                               random_state=self.seed + k)
            with warnings.catch_warnings():
                warnings.simplefilter('ignore')   # ConvergenceWarning when max_iter is reached
                try:
                    est.fit(Xs, ys, sample_weight=self.w_)
                except TypeError:                  # pragma: no cover - scikit-learn < 1.7
                    est.fit(Xs, ys)
            if best is None or est.loss_ < best.loss_:
                best = est
        self.W1_, self.W2_ = best.coefs_[0].copy(), best.coefs_[1].copy()
        self.b1_, self.b2_ = best.intercepts_[0].copy(), best.intercepts_[1].copy()
        self.loss_ = float(best.loss_)
        self.n_iter_ = int(best.n_iter_)

    def _act(self, Z):
        if self.activation == 'tanh':
            return np.tanh(Z)
        if self.activation == 'relu':
            return np.maximum(Z, 0.0)
        return 1.0 / (1.0 + np.exp(-Z))

    def _predict(self, X):
        H = self._act(((X - self.x_mean_) / self.x_scale_) @ self.W1_ + self.b1_)
        return (H @ self.W2_ + self.b2_) * self.y_scale_ + self.y_mean_

    def _state_arrays(self):
        if not self._fitted():
            return {}
        return {'W1': self.W1_, 'b1': self.b1_, 'W2': self.W2_, 'b2': self.b2_, 'x_mean': self.x_mean_,
                'x_scale': self.x_scale_, 'y_mean': self.y_mean_, 'y_scale': self.y_scale_}

    def _restore_state(self, path, arrays):
        if 'W1' not in arrays:
            if self.n_train:
                raise ValueError(f'{path}: corrupt learner file (training data but no network weights)')
            return
        n, h, m = self.n_joints, self.hidden, self.n_outputs
        model_file.require_arrays(path, arrays, {'W1': (n, h), 'b1': (h,), 'W2': (h, m), 'b2': (m,),
                                               'x_mean': (n,), 'x_scale': (n,), 'y_mean': (m,), 'y_scale': (m,)})
        for k in ('W1', 'b1', 'W2', 'b2', 'x_mean', 'x_scale', 'y_mean', 'y_scale'):
            setattr(self, k + '_', arrays[k].astype(float))


BASELINES = {c.kind: c for c in (KNNRegressor, GPRegressor, MLPBaseline)}
