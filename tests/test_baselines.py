"""Baseline learners (scikit-learn): API, save/load round trip without pickle, bad input."""
import json
import zipfile

import numpy as np
import pytest


from isl_ros.learners import LEARNERS, load_learner, make_learner
from isl_ros.learners import model_file

BASELINES = ('knn', 'gp', 'mlp')
SMALL = {'knn': {}, 'gp': {'max_train': 40}, 'mlp': {'max_iter': 100}}


def smooth(Q):
    Q = np.atleast_2d(Q)
    return np.column_stack([3 * np.cos(Q[:, 0]) + np.cos(Q[:, 0] + Q[:, 1]), np.cos(Q[:, 0] + Q[:, 1])])


def data(n=80, seed=0):
    Q = np.random.default_rng(seed).uniform(-1.5, 1.5, (n, 2))
    return Q, smooth(Q)


def test_existing_kinds_still_registered():
    assert {'llm', 'trig', 'knn', 'gp', 'mlp'} <= set(LEARNERS)
    with pytest.raises(ValueError, match='unknown learner kind'):
        make_learner('svm', 2)


@pytest.mark.parametrize('kind', BASELINES)
def test_round_trip_predicts_identically_and_keeps_meta(kind, tmp_path):
    Q, T = data(40)
    m = make_learner(kind, 2, tau_home=[0.5, -0.5], **SMALL[kind])
    assert np.allclose(m.predict(Q[:3]), [0.5, -0.5]), 'before any data: tau_home'
    m.partial_fit(Q[:30], T[:30])
    m.partial_fit(Q[30:], T[30:])                      # appends and refits
    assert m.n_train == 40
    path = tmp_path / f'{kind}.npz'
    m.save(str(path), meta={'robot': '2r', 'joint_names': ['a', 'b']})
    with zipfile.ZipFile(path) as z:                   # no pickled objects inside
        assert all(name.endswith('.npy') for name in z.namelist())
    header, arrays = model_file.read_npz(str(path))
    assert header['kind'] == kind and 'X' in arrays and arrays['X'].shape == (40, 2)
    m2 = load_learner(str(path))
    assert type(m2) is type(m) and m2.meta['robot'] == '2r'
    Qt = np.random.default_rng(5).uniform(-1.5, 1.5, (30, 2))
    assert np.array_equal(m2.predict(Qt), m.predict(Qt))
    assert m2.predict(Qt[0]).shape == (2,)


@pytest.mark.parametrize('kind, bound', [('knn', 0.35), ('gp', 0.01), ('mlp', 0.05)])
def test_baselines_actually_learn(kind, bound):
    Q, T = data(200)
    m = make_learner(kind, 2, **dict(SMALL[kind], max_iter=300) if kind == 'mlp' else SMALL[kind]).fit(Q, T)
    Qt = np.random.default_rng(7).uniform(-1.2, 1.2, (50, 2))
    err = np.sqrt(np.mean(np.sum((m.predict(Qt) - smooth(Qt)) ** 2, axis=1)))
    assert err < bound, f'{kind}: RMSE {err}'


@pytest.mark.parametrize('kind', BASELINES)
def test_wrong_input_raises(kind):
    m = make_learner(kind, 2, **dict(SMALL[kind], max_iter=20) if kind == 'mlp' else SMALL[kind])
    Q, T = data(10)
    with pytest.raises(ValueError, match='shape'):
        m.partial_fit(Q[:, :1], T)
    with pytest.raises(ValueError, match='rows'):
        m.partial_fit(Q, T[:5])
    bad = Q.copy()
    bad[0, 0] = np.nan
    with pytest.raises(ValueError, match='NaN'):
        m.partial_fit(bad, T)
    with pytest.raises(ValueError, match='non-negative'):
        m.partial_fit(Q, T, sample_weight=-np.ones(10))
    m.partial_fit(Q, T)
    with pytest.raises(ValueError, match='shape'):
        m.predict(np.zeros((3, 3)))


@pytest.mark.parametrize('kind, hyper', [('knn', {'n_neighbors': 0}), ('knn', {'weights': 'x'}),
                                         ('gp', {'max_train': 1}), ('mlp', {'hidden': 0}),
                                         ('mlp', {'activation': 'sin'}), ('mlp', {'bogus': 1})])
def test_bad_hyper_parameters(kind, hyper):
    with pytest.raises(ValueError):
        make_learner(kind, 2, **hyper)


def test_zero_weight_rows_are_dropped():
    Q, T = data(20)
    m = make_learner('knn', 2).partial_fit(Q, T, sample_weight=np.r_[np.zeros(5), np.ones(15)])
    assert m.n_train == 15 and m.n_samples_seen_ == 20


def test_corrupt_mlp_file_is_refused(tmp_path):
    Q, T = data(30)
    m = make_learner('mlp', 2, max_iter=50).fit(Q, T)
    path = str(tmp_path / 'm.npz')
    m.save(path)
    header, arrays = model_file.read_npz(path)
    arrays.pop('W1')
    with open(path, 'wb') as fh:
        np.savez(fh, header=np.array(json.dumps(header)), **arrays)
    with pytest.raises(ValueError, match='corrupt'):
        load_learner(path)
    arrays['W1'] = np.zeros((3, 20))                   # wrong shape
    with open(path, 'wb') as fh:
        np.savez(fh, header=np.array(json.dumps(header)), **arrays)
    with pytest.raises(ValueError, match='corrupt'):
        load_learner(path)
