"""LocalLinearMap and TrigRLS: learning, initial output, weighting, persistence, validation."""
import numpy as np
import pytest

from isl_ros.learners import LocalLinearMap, TrigRLS, load_learner, make_learner
from isl_ros.learners.trig import full_basis, relation_subspaces, trig_features
from isl_ros import symmetry as sym
from isl_ros.symmetry import analytic

g, m1, m2, l1, c1, c2 = 9.81, 1.0, 0.8, 0.5, 0.25, 0.2


def G2R(q):
    q1, q2 = q[:, 0], q[:, 1]
    return np.stack([g * ((m1 * c1 + m2 * l1) * np.cos(q1) + m2 * c2 * np.cos(q1 + q2)),
                     g * m2 * c2 * np.cos(q1 + q2)], axis=1)


def smooth(X):
    return np.stack([np.sin(X[:, 0]) * np.cos(X[:, 1]), X[:, 0] * X[:, 1]], axis=1)


@pytest.fixture(params=['llm', 'trig'])
def kind(request):
    return request.param


def trained(kind, n=300, seed=0):
    rng = np.random.default_rng(seed)
    model = make_learner(kind, 2, tau_home=[0.5, -0.5])
    X = rng.uniform(-1, 1, (n, 2))
    return model.partial_fit(X, G2R(X), rng.uniform(0.2, 1.0, n))


# --- LLM -------------------------------------------------------------------------------------
def test_llm_learns_smooth_function_from_stream():
    rng = np.random.default_rng(0)
    llm = LocalLinearMap(2, radius=0.3)
    for _ in range(10):                        # a stream of 10 x 1000 samples
        X = rng.uniform(-1, 1, (1000, 2))
        llm.partial_fit(X, smooth(X))
    Xt = rng.uniform(-1, 1, (2000, 2))
    err = np.sqrt(np.mean(np.sum((llm.predict(Xt) - smooth(Xt)) ** 2, axis=1)))
    assert err < 0.04                          # output range ~ [-1, 1]
    assert 20 <= llm.n_prototypes <= 60


def test_llm_rls_fits_an_affine_map_exactly_where_the_gradient_does_not():
    """One prototype, an affine target: the RLS local fit is the least-squares solution (exact);
    the paper's gradient step after the same samples is still off."""
    rng = np.random.default_rng(1)
    X = rng.uniform(-0.1, 0.1, (40, 2))
    Y = X @ np.array([[2.0, -1.0], [0.5, 3.0]]) + np.array([1.0, -2.0])
    rls = LocalLinearMap(2, radius=10.0, sigma=0.1, local_fit='rls', rls_prior=1e4).partial_fit(X, Y)
    grad = LocalLinearMap(2, radius=10.0, sigma=0.1, learning_rate=0.5, matrix_rate=1.0).partial_fit(X, Y)
    assert rls.n_prototypes == grad.n_prototypes == 1
    Xt = rng.uniform(-0.1, 0.1, (50, 2))
    Yt = Xt @ np.array([[2.0, -1.0], [0.5, 3.0]]) + np.array([1.0, -2.0])
    assert np.max(np.abs(rls.predict(Xt) - Yt)) < 1e-4
    assert np.max(np.abs(grad.predict(Xt) - Yt)) > 1e-3


def test_llm_rls_is_far_more_accurate_on_the_2r_gravity_from_a_random_walk():
    """Babbling streams are walks, not i.i.d. draws: the gradient's running averages are dragged
    along the walk, the RLS fits are not (3000 samples: about 9x apart)."""
    rng = np.random.default_rng(2)
    x, X = np.zeros(2), []
    for _ in range(3000):                                 # reflecting random walk in [-0.5, 0.5]^2
        x = x + 0.02 * rng.standard_normal(2)
        x = np.where(np.abs(x) > 0.5, np.sign(x) - x, x)
        X.append(x.copy())
    X = np.array(X)
    kw = dict(radius=0.1, tau_home=[0.0, 0.0], max_prototypes=5000)
    rls = LocalLinearMap(2, local_fit='rls', **kw).partial_fit(X, G2R(X))
    grad = LocalLinearMap(2, learning_rate=0.8, matrix_rate=1.0, rate_decay=300.0, **kw).partial_fit(X, G2R(X))
    Xt = X[rng.choice(len(X), 500)]
    e_rls, e_grad = (np.sqrt(np.mean((m.predict(Xt) - G2R(Xt)) ** 2)) for m in (rls, grad))
    assert e_rls < 0.3 * e_grad and e_rls < 6e-3, (e_rls, e_grad)


def test_llm_rls_save_load_continues_identically_and_checks_its_parameters(tmp_path):
    rng = np.random.default_rng(3)
    X = rng.uniform(-1, 1, (200, 2))
    model = LocalLinearMap(2, radius=0.3, local_fit='rls', forgetting=0.999).partial_fit(X, G2R(X))
    assert model.precisions_.shape == (model.n_prototypes, 3, 3)
    model.save(tmp_path / 'm.npz')
    loaded = load_learner(tmp_path / 'm.npz')
    assert loaded.get_params() == model.get_params()
    X2 = rng.uniform(-1, 1, (50, 2))
    for m in (model, loaded):
        m.partial_fit(X2, G2R(X2))
    np.testing.assert_array_equal(loaded.predict(X2), model.predict(X2))
    # a file whose RLS state is damaged is refused, naming the file
    with np.load(tmp_path / 'm.npz') as d:
        arrays = {k: d[k] for k in d.files}
    arrays['precisions'][0, 0, 0] = np.nan
    np.savez(tmp_path / 'bad.npz', **arrays)
    with pytest.raises(ValueError, match='bad.npz.*precisions'):
        load_learner(tmp_path / 'bad.npz')
    del arrays['precisions']
    np.savez(tmp_path / 'none.npz', **arrays)
    with pytest.raises(ValueError, match='precisions'):
        load_learner(tmp_path / 'none.npz')
    for bad, match in (({'local_fit': 'newton'}, 'local_fit'), ({'local_fit': 'rls', 'rls_prior': 0.0}, 'rls_prior'),
                       ({'local_fit': 'rls', 'forgetting': 1.5}, 'forgetting'), ({'rls_cutoff': 1.0}, 'rls_cutoff')):
        with pytest.raises(ValueError, match=match):
            LocalLinearMap(2, **bad)


def test_llm_starts_at_tau_home_and_inserts_by_radius():
    llm = LocalLinearMap(2, radius=0.5, tau_home=[1.0, 2.0])
    np.testing.assert_array_equal(llm.predict(np.random.default_rng(0).normal(size=(5, 2))),
                                  [[1.0, 2.0]] * 5)
    np.testing.assert_array_equal(llm.predict([3.0, 3.0]), [1.0, 2.0])
    llm.partial_fit([[0.0, 0.0]], [[1.0, 2.0]])
    assert llm.n_prototypes == 1
    llm.partial_fit([[0.4, 0.0]], [[1.0, 2.0]])       # within radius: no new prototype
    assert llm.n_prototypes == 1
    llm.partial_fit([[0.6, 0.0]], [[1.0, 2.0]])       # farther than radius: inserted
    assert llm.n_prototypes == 2
    np.testing.assert_allclose(llm.centers_[1], [0.6, 0.0])


def test_llm_insertion_keeps_prediction_at_new_centre():
    rng = np.random.default_rng(1)
    llm = LocalLinearMap(2, radius=0.3)
    X = rng.uniform(-0.5, 0.5, (500, 2))
    llm.partial_fit(X, smooth(X))
    q = np.array([0.9, 0.9])
    before = llm.predict(q)
    llm._insert(q)
    np.testing.assert_allclose(llm.predict(q), before, atol=1e-12)


def test_llm_max_prototypes():
    llm = LocalLinearMap(2, radius=0.1, max_prototypes=3)
    X = np.random.default_rng(0).uniform(-3, 3, (50, 2))
    llm.partial_fit(X, smooth(X))
    assert llm.n_prototypes == 3


def test_weighting_changes_the_update(kind):
    X = np.array([[0.1, 0.2], [0.1, 0.2]])         # one q, two conflicting torques
    y = np.array([[3.0, -1.0], [2.0, 1.0]])
    a, b, c = (make_learner(kind, 2) for _ in range(3))
    a.partial_fit(X, y, [1.0, 0.2])
    b.partial_fit(X, y, [0.2, 1.0])
    c.partial_fit(X, y, [0.0, 0.0])
    assert not np.allclose(a.predict(X), b.predict(X))
    np.testing.assert_array_equal(c.predict(X), np.zeros((2, 2)))   # zero weight: no update
    if kind == 'trig':                             # weighted least squares: the weighted mean
        np.testing.assert_allclose(a.predict(X[0]), (1.0 * y[0] + 0.2 * y[1]) / 1.2, atol=1e-9)
    else:                                          # one Eq. 4 step: the change scales with w
        d = [np.linalg.norm(make_learner(kind, 2).partial_fit(X[:1], y[:1], [w]).predict(X[0]))
             for w in (0.2, 1.0)]
        assert d[0] == pytest.approx(0.2 * d[1])


def test_jacobian_matches_finite_differences():
    rng = np.random.default_rng(2)
    llm = LocalLinearMap(2, radius=0.3)
    X = rng.uniform(-1, 1, (400, 2))
    llm.partial_fit(X, smooth(X))
    q, h = np.array([0.1, -0.2]), 1e-6
    fd = np.stack([(llm.predict(q + h * e) - llm.predict(q - h * e)) / (2 * h) for e in np.eye(2)], axis=1)
    np.testing.assert_allclose(llm.jacobian(q), fd, atol=1e-6)


# --- TrigRLS ---------------------------------------------------------------------------------
def test_trig_exact_after_nine_samples_on_2r():
    rng = np.random.default_rng(0)
    X = rng.uniform(-np.pi, np.pi, (9, 2))
    rls = TrigRLS(2, prior=1e-20)
    for x in X:                                # one at a time, online
        rls.partial_fit(x[None], G2R(x[None]))
    Xt = rng.uniform(-np.pi, np.pi, (1000, 2))
    assert np.abs(rls.predict(Xt) - G2R(Xt)).max() < 1e-11
    # with the default prior (1e-12) the ridge bias stays below 1e-6 Nm
    rls = TrigRLS(2).partial_fit(X, G2R(X))
    assert np.abs(rls.predict(Xt) - G2R(Xt)).max() < 1e-6


def test_trig_basis_and_restricted_features():
    assert len(full_basis(3)) == 27
    X = np.array([[0.3, -1.1]])
    phi = trig_features(X, [(0, 0), (1, 0), (1, 1), (2, 2), (0, 2)])
    np.testing.assert_allclose(phi[0], [1, np.cos(0.3), np.cos(0.3) * np.cos(-1.1),
                                        np.sin(0.3) * np.sin(-1.1), np.sin(-1.1)])
    feats = [(0, 0), (1, 0), (1, 1), (2, 2)]   # cos q1, cos(q1+q2) = c1 c2 - s1 s2
    rng = np.random.default_rng(1)
    X = rng.uniform(-3, 3, (4, 2))
    rls = TrigRLS(2, features=feats, prior=1e-20).partial_fit(X, G2R(X))
    Xt = rng.uniform(-3, 3, (100, 2))
    assert np.abs(rls.predict(Xt) - G2R(Xt)).max() < 1e-10
    with pytest.raises(ValueError):
        TrigRLS(2, features=[(0, 3)])
    with pytest.raises(ValueError):
        TrigRLS(2, features=[(1, 0)], tau_home=[1.0, 0.0])   # tau_home needs the constant feature


def test_trig_starts_at_tau_home():
    rls = TrigRLS(3, tau_home=[1.0, 2.0, 3.0])
    np.testing.assert_allclose(rls.predict(np.random.default_rng(0).normal(size=(4, 3))), [[1, 2, 3]] * 4)


def test_trig_forgetting_tracks_a_change():
    rng = np.random.default_rng(3)
    X1, X2 = rng.uniform(-2, 2, (200, 2)), rng.uniform(-2, 2, (200, 2))
    Xt = rng.uniform(-2, 2, (200, 2))
    errs = {}
    for lam in (1.0, 0.9):
        rls = TrigRLS(2, forgetting=lam)
        rls.partial_fit(X1, G2R(X1))
        rls.partial_fit(X2, 2.0 * G2R(X2))     # payload doubled
        errs[lam] = np.abs(rls.predict(Xt) - 2.0 * G2R(Xt)).max()
    assert errs[0.9] < 1e-6 and errs[1.0] > 0.1
    with pytest.raises(ValueError):
        TrigRLS(2, forgetting=0.0)


def test_relation_subspaces_shrink_the_2r_basis_and_contain_its_gravity():
    """The 8 analytic 2R relations leave 2 of 9 coefficients per joint; G itself satisfies them."""
    B = relation_subspaces(full_basis(2), analytic.primary_relations_2r(False), 2)
    assert [b.shape[0] for b in B] == [2, 2]
    for b in B:
        np.testing.assert_allclose(b @ b.T, np.eye(len(b)), atol=1e-12)
    # the exact coefficients of G2R (fitted without constraints) lie in the subspaces
    X = np.random.default_rng(0).uniform(-np.pi, np.pi, (30, 2))
    coef = TrigRLS(2, prior=1e-20).partial_fit(X, G2R(X)).coef_
    for i, b in enumerate(B):
        assert np.linalg.norm(coef[:, i] - b.T @ (b @ coef[:, i])) < 1e-9
    # one relation alone (pi - q1, -q2), Upsilon = -I: 4 of 9 remain
    one = sym.PrimaryRelation((-1, -1), -np.eye(2), [np.pi, 0.0], exact=True)
    assert [b.shape[0] for b in relation_subspaces(full_basis(2), [one], 2)] == [4, 4]


def test_restricted_trig_is_exact_from_fewer_samples():
    B = relation_subspaces(full_basis(2), analytic.primary_relations_2r(False), 2)
    rng = np.random.default_rng(1)
    X, Xt = rng.uniform(-np.pi, np.pi, (2, 2)), rng.uniform(-np.pi, np.pi, (500, 2))
    full = TrigRLS(2, prior=1e-20).partial_fit(X, G2R(X))
    small = TrigRLS(2, prior=1e-20)
    small.restrict(B)
    assert small.n_free == [2, 2] and small.restricted
    small.partial_fit(X, G2R(X))
    assert np.abs(small.predict(Xt) - G2R(Xt)).max() < 1e-9
    assert np.abs(full.predict(Xt) - G2R(Xt)).max() > 0.1, 'two samples are not enough for 9 coefficients'


def test_restrict_after_learning_keeps_the_samples_and_flags_wrong_relations():
    rng = np.random.default_rng(2)
    X = rng.uniform(-np.pi, np.pi, (12, 2))
    Y = G2R(X) + 0.01 * rng.normal(size=(12, 2))
    B = relation_subspaces(full_basis(2), analytic.primary_relations_2r(False), 2)
    late = TrigRLS(2).partial_fit(X, Y)
    info = late.restrict(B)
    assert [i['k'] for i in info] == [2, 2]
    assert all(0 < i['rms_increase'] < 0.02 for i in info), 'noise only: a small increase'
    early = TrigRLS(2)
    early.restrict(B)
    early.partial_fit(X, Y)
    # restricted before or after the samples: the same least-squares fit
    assert np.abs(early.coef_ - late.coef_).max() < 1e-10
    # restricting again with the same relations changes nothing
    late.restrict(B)
    assert np.abs(early.coef_ - late.coef_).max() < 1e-10 and late.n_free == [2, 2]
    # a wrong sign pattern contradicts the data: large residual increase (dry run changes nothing)
    model = TrigRLS(2).partial_fit(X, G2R(X))
    wrong = sym.PrimaryRelation((1, -1), -np.eye(2), [np.pi, 0.0], exact=True)
    before = model.coef_.copy()
    info = model.restrict(relation_subspaces(model.features, [wrong], 2), dry_run=True)
    assert max(i['rms_increase'] for i in info) > 0.5
    assert np.array_equal(model.coef_, before) and not model.restricted
    with pytest.raises(ValueError, match='no coefficient'):
        model.restrict([np.zeros((0, 9)), np.eye(9)])
    with pytest.raises(ValueError, match='shape'):
        model.restrict([np.eye(4), np.eye(9)])


def test_restricted_trig_save_load_round_trip(tmp_path):
    B = relation_subspaces(full_basis(2), analytic.primary_relations_2r(False), 2)
    X = np.random.default_rng(3).uniform(-np.pi, np.pi, (3, 2))
    model = TrigRLS(2, tau_home=[0.5, -0.5])
    model.restrict(B)
    model.partial_fit(X, G2R(X))
    path = str(tmp_path / 'r.npz')
    model.save(path)
    back = load_learner(path)
    assert back.restricted and back.n_free == [2, 2]
    Xt = np.random.default_rng(4).uniform(-3, 3, (20, 2))
    np.testing.assert_array_equal(back.predict(Xt), model.predict(Xt))
    back.partial_fit(X[:1], G2R(X[:1]))      # and it keeps learning in the restricted basis
    with np.load(path) as data:               # a corrupt restricted factor is refused
        arrays = {k: data[k] for k in data.files}
    arrays['R0'] = arrays['R0'].copy()
    arrays['R0'][1, 0] = 1.0
    bad = str(tmp_path / 'bad.npz')
    np.savez(bad, **arrays)
    with pytest.raises(ValueError, match='R0'):
        load_learner(bad)


# --- shared API ------------------------------------------------------------------------------
def test_save_load_round_trip(kind, tmp_path):
    model = trained(kind)
    path = tmp_path / 'model.npz'
    model.save(path, meta={'robot': '2r', 'joints': ['j1', 'j2'], 'sst': {'vertices': [[0, 1]]}})
    Xt = np.random.default_rng(9).uniform(-1, 1, (50, 2))
    for loaded in (type(model).load(path), load_learner(path)):
        assert type(loaded) is type(model)
        np.testing.assert_array_equal(loaded.predict(Xt), model.predict(Xt))
        assert loaded.meta['robot'] == '2r' and loaded.meta['joints'] == ['j1', 'j2']
        assert loaded.get_params() == model.get_params()
    # learning continues identically after a reload
    X = np.random.default_rng(4).uniform(-1, 1, (20, 2))
    loaded.partial_fit(X, G2R(X))
    model.partial_fit(X, G2R(X))
    np.testing.assert_array_equal(loaded.predict(Xt), model.predict(Xt))
    assert not any(p.name.endswith('.tmp') for p in tmp_path.iterdir())


def test_load_wrong_kind_corrupt_or_other_version(tmp_path):
    path = tmp_path / 'llm.npz'
    trained('llm').save(path)
    with pytest.raises(ValueError, match="kind 'llm'"):
        TrigRLS.load(path)
    bad = tmp_path / 'corrupt.npz'
    bad.write_bytes(path.read_bytes()[:200])
    with pytest.raises(ValueError):
        load_learner(bad)
    junk = tmp_path / 'junk.npz'
    junk.write_bytes(b'not a model at all')
    with pytest.raises(ValueError):
        LocalLinearMap.load(junk)
    other = tmp_path / 'v2.npz'
    with np.load(path) as d:
        arrays = {k: d[k] for k in d.files}
    arrays['header'] = np.array(str(arrays['header']).replace('"version": 1', '"version": 2'))
    np.savez(other, **arrays)
    with pytest.raises(ValueError, match='version'):
        load_learner(other)
    with pytest.raises(ValueError):
        trained('llm').save(tmp_path / 'x.npz', meta={'not json': object()})


def test_make_learner_errors():
    with pytest.raises(ValueError, match='unknown learner kind'):
        make_learner('svm', 2)     # ('mlp' is a kind now: learners/baselines.py)
    with pytest.raises(ValueError):
        make_learner('llm', 2, no_such_option=1)
    with pytest.raises(ValueError):
        make_learner('llm', 2, radius=-1)


@pytest.mark.parametrize('X, y, w', [
    (np.zeros((3, 3)), np.zeros((3, 2)), None),          # wrong input width
    (np.zeros((3, 2)), np.zeros((2, 2)), None),          # row mismatch
    (np.zeros(2), np.zeros(2), None),                    # 1-D in partial_fit
    (np.array([[0.0, np.nan]]), np.zeros((1, 2)), None),
    (np.zeros((1, 2)), np.array([[np.inf, 0.0]]), None),
    (np.zeros((2, 2)), np.zeros((2, 2)), [1.0, -0.1]),
    (np.zeros((2, 2)), np.zeros((2, 2)), [1.0, np.nan]),
    (np.zeros((2, 2)), np.zeros((2, 2)), [1.0, 1.0, 1.0]),
])
def test_invalid_input_raises_and_leaves_model_unchanged(kind, X, y, w):
    model = trained(kind, n=50)
    Xt = np.random.default_rng(5).uniform(-1, 1, (20, 2))
    before = model.predict(Xt)
    n_seen = model.n_samples_seen_
    with pytest.raises(ValueError):
        model.partial_fit(X, y, w)
    np.testing.assert_array_equal(model.predict(Xt), before)
    assert model.n_samples_seen_ == n_seen
    with pytest.raises(ValueError):
        model.predict(np.array([[np.nan, 0.0]]))
    with pytest.raises(ValueError):
        model.predict(np.zeros((2, 5)))
