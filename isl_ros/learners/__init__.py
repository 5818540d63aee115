"""Incremental learners of the inverse statics model G: q -> tau.

scikit-learn-like API: hyper-parameters in the constructor, ``predict(X)``,
``partial_fit(X, y, sample_weight=None)``, ``save(path, meta=None)``,
``classmethod load(path)``.  Rows of X are configurations q [rad], rows of y
torques tau [Nm].
"""
from . import model_file
from .llm import LocalLinearMap
from .baselines import BASELINES, GPRegressor, KNNRegressor, MLPBaseline
from .trig import TrigRLS

LEARNERS = {LocalLinearMap.kind: LocalLinearMap, TrigRLS.kind: TrigRLS, **BASELINES}

__all__ = ['LocalLinearMap', 'TrigRLS', 'KNNRegressor', 'GPRegressor', 'MLPBaseline', 'LEARNERS',
           'make_learner', 'load_learner']


def make_learner(kind, n_joints, **hyper):
    """A fresh learner of ``kind`` ('llm', 'trig'; baselines 'knn', 'gp', 'mlp') for ``n_joints`` joints."""
    try:
        cls = LEARNERS[kind]
    except KeyError:
        raise ValueError(f'unknown learner kind {kind!r}; known: {sorted(LEARNERS)}') from None
    try:
        return cls(n_joints, **hyper)
    except TypeError as exc:
        raise ValueError(f'bad hyper-parameters for {kind!r}: {exc}') from None


def load_learner(path):
    """Load any learner file, dispatching on the stored kind; ``.meta`` holds its meta dict."""
    header, arrays = model_file.read_npz(path)
    kind = header.get('kind')
    if kind not in LEARNERS:
        raise ValueError(f'{path}: unknown learner kind {kind!r}')
    return LEARNERS[kind]._from_parts(path, header, arrays)
