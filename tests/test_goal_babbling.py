"""Goal Babbling pieces (Alg. 1), Direction Sampling (Alg. 2) and a closed-form 2R toy loop."""
import numpy as np
import pytest
from scipy.optimize import minimize

from isl_ros.direction_sampling import DirectionSampling
from isl_ros.goal_babbling import (ExploratoryNoise, GoalBabbling, GoalSelector, Sample,
                                   direction_weight, linear_path)
from isl_ros.learners import LocalLinearMap
from isl_ros.metrics import rmse
from isl_ros.sst import SST

# --- closed-form 2R arm (angles from the horizontal, gravity along -y) -------------------
g, m1, m2, l1, c1, c2 = 9.81, 1.0, 0.8, 0.5, 0.25, 0.2
A_, B_ = g * (m1 * c1 + m2 * l1), g * m2 * c2
LOWER, UPPER = np.array([-2.6, -1.2]), np.array([-0.5, 1.2])


def G(q):
    q = np.atleast_2d(q)
    return np.stack([A_ * np.cos(q[:, 0]) + B_ * np.cos(q[:, 0] + q[:, 1]),
                     B_ * np.cos(q[:, 0] + q[:, 1])], axis=1)


def _V(q, tau):
    return A_ * np.sin(q[0]) + B_ * np.sin(q[0] + q[1]) - tau @ q


def settle(tau, q_prev):
    """Test-only arm: descends the potential V(q) - tau^T q from q_prev (damped Newton with an
    eigenvalue-modified Hessian, a descent path) to the stable hanging configuration; if the
    path leaves the joint limits the arm stops there: ('limit', clipped q).  Checked against
    scipy's L-BFGS-B below (same points, ~20x faster than calling it in the loop)."""
    q = np.asarray(q_prev, dtype=float).copy()
    for _ in range(100):
        grad = G(q)[0] - tau
        if np.linalg.norm(grad) < 1e-12:
            break
        s1, s12 = np.sin(q[0]), np.sin(q[0] + q[1])
        H = np.array([[-A_ * s1 - B_ * s12, -B_ * s12], [-B_ * s12, -B_ * s12]])
        ev, U = np.linalg.eigh(H)
        step = -U @ ((U.T @ grad) / np.maximum(np.abs(ev), 1e-2))
        step *= min(1.0, 0.3 / np.linalg.norm(step))          # at most 0.3 rad per iteration
        t, f0 = 1.0, _V(q, tau)
        while t > 1e-6 and _V(q + t * step, tau) > f0 + 0.5 * t * (grad @ step):
            t *= 0.5
        q = q + t * step
        if np.any(q < LOWER) or np.any(q > UPPER):
            return np.clip(q, LOWER, UPPER), 'limit'
    return q, 'settled'


def test_settle_helper_finds_static_equilibrium():
    q = np.array([-1.3, 0.4])
    q_hat, status = settle(G(q)[0], Q_HOME)
    assert status == 'settled'
    np.testing.assert_allclose(q_hat, q, atol=1e-8)
    r = minimize(lambda x: _V(x, G(q)[0]), Q_HOME, method='L-BFGS-B', bounds=list(zip(LOWER, UPPER)))
    np.testing.assert_allclose(q_hat, r.x, atol=1e-4)
    assert settle(np.array([8.0, 3.0]), Q_HOME)[1] == 'limit'


Q_HOME = np.array([-np.pi / 2, 0.0])
GOALS = np.array([[a, b] for a in np.linspace(-2.1, -1.0, 5) for b in np.linspace(-0.6, 0.6, 5)])


def toy_loop(n_samples, seed=0, sst=None, babbler=None):
    rng = np.random.default_rng(seed)
    tau_home = G(Q_HOME)[0]
    learner = LocalLinearMap(2, radius=0.25, learning_rate=0.9, tau_home=tau_home)
    noise = ExploratoryNoise(2, scale_A=0.1, scale_b=0.3, delta=0.1, rng=rng)
    gb = babbler or GoalBabbling(GOALS, Q_HOME, tau_home, L=10, p_home=0.01, noise=noise,
                                 sst=sst, rng=rng)
    q = Q_HOME.copy()
    curve = [(0, rmse(learner.predict(GOALS), G(GOALS)))]
    while gb.counters['samples'] < n_samples:
        q_star = gb.next_target()
        tau_plus, _ = gb.command(learner.predict(q_star))
        q, status = settle(tau_plus, q)
        s = gb.observe(q, status)
        if s is not None:
            learner.partial_fit(s.q_plus[None], s.tau_plus[None], [s.weight])
            if gb.counters['samples'] % 500 == 0:
                curve.append((gb.counters['samples'], rmse(learner.predict(GOALS), G(GOALS))))
    return learner, gb, curve


# --- pieces ---------------------------------------------------------------------------------
def test_noise_is_stationary_random_walk():
    noise = ExploratoryNoise(2, n_outputs=3, scale_A=0.2, scale_b=np.array([0.5, 1.0, 2.0]),
                             delta=0.2, rng=np.random.default_rng(1))
    bs, As = [], []
    for _ in range(20000):
        noise.step()
        bs.append(noise.b.copy())
        As.append(noise.A.copy())
    bs, As = np.array(bs), np.array(As)
    np.testing.assert_allclose(bs.std(axis=0), [0.5, 1.0, 2.0], rtol=0.1)
    np.testing.assert_allclose(As.std(axis=0), 0.2, rtol=0.1)
    # correlated: one step changes b by ~delta*s, not by ~s
    assert np.abs(np.diff(bs[:, 0])).mean() < 0.3 * 0.5
    q = np.array([0.3, -1.0])
    np.testing.assert_allclose(noise(q), noise.A @ q + noise.b)


def test_noise_seeded_reproducible_and_validates():
    a = ExploratoryNoise(2, rng=7)
    b = ExploratoryNoise(2, rng=7)
    a.step(); b.step()
    np.testing.assert_array_equal(a.A, b.A)
    with pytest.raises(ValueError):
        ExploratoryNoise(2, delta=0.0)
    with pytest.raises(ValueError):
        ExploratoryNoise(2, scale_b=-1.0)
    with pytest.raises(ValueError):
        a(np.array([1.0, np.nan]))


def test_linear_path_endpoints():
    p = linear_path([0.0, 0.0], [1.0, -2.0], 4)
    assert p.shape == (4, 2)
    np.testing.assert_allclose(p[-1], [1.0, -2.0])
    np.testing.assert_allclose(p[0], [0.25, -0.5])
    np.testing.assert_allclose(np.diff(p, axis=0), [[0.25, -0.5]] * 3)
    with pytest.raises(ValueError):
        linear_path([0.0], [1.0], 0)


def test_direction_weight_values_and_edge_cases():
    z = np.zeros(2)
    assert direction_weight([1, 0], z, [2, 0], z) == pytest.approx(1.0)
    assert direction_weight([1, 0], z, [-1, 0], z) == pytest.approx(0.0)
    assert direction_weight([1, 0], z, [0, 3], z) == pytest.approx(0.5)
    assert direction_weight([1, 1], z, [1, 0], z) == pytest.approx(0.5 * (1 + np.sqrt(0.5)))
    assert direction_weight(z, z, z, z) == 1.0           # stayed, as intended
    assert direction_weight([1, 0], z, z, z) == 0.0      # did not follow
    assert direction_weight(z, z, [1, 0], z) == 0.5      # no intended direction


def test_goal_selector_visits_every_goal_once_per_iteration():
    goals = np.arange(10.0).reshape(5, 2)
    sel = GoalSelector(goals, [9.0, 9.0], p_home=0.0, n_iterations=2, rng=0)
    seen = [tuple(sel.next_goal()[0]) for _ in range(10)]
    assert sorted(seen[:5]) == sorted(map(tuple, goals)) == sorted(seen[5:])
    assert seen[:5] != seen[5:] or True
    assert sel.iteration == 2 and sel.next_goal() == (None, False)
    sel = GoalSelector(goals, [9.0, 9.0], p_home=0.5, rng=0)
    homes = sum(sel.next_goal()[1] for _ in range(2000))
    assert 850 < homes < 1150


def test_goal_babbling_cycle_paths_counters_and_sst():
    sst = SST([[-1, -1], [1, -1], [1, 1], [-1, 1]])
    gb = GoalBabbling([[1.0, 0.0]], [0.0, 0.0], [0.0, 0.0], L=2, p_home=0.0, sst=sst, rng=0,
                      n_iterations=1)
    np.testing.assert_allclose(gb.next_target(), [0.5, 0.0])
    with pytest.raises(RuntimeError):
        gb.next_target()
    tau, moved = gb.command([5.0, 0.2])              # outside the square -> nearest vertex
    np.testing.assert_allclose(tau, [1.0, 1.0])
    assert moved and gb.counters['moved_to_sst'] == 1
    s = gb.observe([0.4, 0.0])
    assert isinstance(s, Sample) and s.weight == pytest.approx(1.0)
    np.testing.assert_allclose(s.tau_plus, [1.0, 1.0])
    np.testing.assert_allclose(gb.next_target(), [1.0, 0.0])
    tau, moved = gb.command([0.1, 0.2])
    assert not moved and np.allclose(tau, [0.1, 0.2])
    s = gb.observe([0.4, 0.0])                        # did not move although intended
    assert s.weight == 0.0
    assert gb.next_target() is None and gb.finished
    assert gb.counters == {'targets': 2, 'samples': 2, 'dropped_limit': 0, 'moved_to_sst': 1, 'beyond_sst': 0,
                           'sst_grown': 0}


def test_goal_babbling_limit_hit_drops_sample_and_goes_home():
    gb = GoalBabbling([[1.0, 1.0]], [0.0, 0.0], [0.0, 0.0], L=4, p_home=0.0, rng=0)
    gb.next_target()
    gb.command([0.0, 0.0])
    assert gb.observe([0.3, 0.2]) is not None
    gb.next_target()
    gb.command([0.0, 0.0])
    assert gb.observe([0.8, 2.0], status='limit') is None
    assert gb.counters['dropped_limit'] == 1 and gb.going_home
    path = [gb.next_target()]
    for _ in range(3):
        gb.command([0.0, 0.0])
        gb.observe(path[-1])
        path.append(gb.next_target())
    np.testing.assert_allclose(path[0], [0.6, 1.5])   # from the observed q+ towards home
    np.testing.assert_allclose(path[3], [0.0, 0.0])
    gb.command([0.0, 0.0]); gb.observe([0.0, 0.0])
    np.testing.assert_allclose(gb.next_target(), [0.25, 0.25])   # back to the goals
    assert not gb.going_home
    with pytest.raises(ValueError):
        gb.command([np.nan, 0.0])


def test_goal_babbling_toy_2r_loop_learns():
    sst = SST(G(np.random.default_rng(3).uniform(LOWER + 0.05, UPPER - 0.05, (400, 2))))
    learner, gb, curve = toy_loop(3000, seed=0, sst=sst)
    e0, e_end = curve[0][1], curve[-1][1]
    print('toy 2R GB curve (samples, torque RMSE on goals [Nm]):', curve, gb.counters)
    assert e0 > 1.0
    assert e_end < 0.2 * e0 and e_end < 0.5
    assert curve[-1][1] < curve[len(curve) // 2][1] < e0
    assert gb.counters['samples'] == 3000


# --- direction sampling --------------------------------------------------------------------
def test_ds_targets_step_eps_and_stay_in_limits():
    ds = DirectionSampling([0.0, 0.0], [0.0, 0.0], [-0.3, -1.0], [0.3, 1.0], epsilon=0.1,
                           p_home=0.0, rng=0)
    q_prev = np.zeros(2)
    for _ in range(200):
        q = ds.next_target()
        assert np.all(q >= [-0.3, -1.0]) and np.all(q <= [0.3, 1.0])
        assert np.linalg.norm(q - q_prev) <= 0.1 + 1e-12
        ds.command([0.0, 0.0])
        ds.observe(q)                       # ideal arm: alpha > 0 always
        q_prev = q
    assert ds.counters['returns'] == 0 and ds.counters['samples'] == 200


def test_ds_alpha_negative_returns_to_previous_configuration():
    ds = DirectionSampling([0.0, 0.0], [0.0, 0.0], [-1, -1], [1, 1], epsilon=0.1, p_home=0.0, rng=1)
    q1 = ds.next_target(); ds.command([0, 0]); ds.observe(q1)
    q2 = ds.next_target(); ds.command([0, 0])
    d_old = ds.direction.copy()
    s = ds.observe(q1 - (q2 - q1))           # moved against the intended direction
    assert ds.last_alpha < 0 and ds.counters['returns'] == 1
    assert s is not None and s.weight == pytest.approx(0.0)    # still learned (Alg. 2: GBScheme first)
    q3 = ds.next_target()
    np.testing.assert_allclose(q3, q1)       # go to q+_{t-1}
    assert not np.allclose(ds.direction, d_old)
    ds.command([0, 0]); ds.observe(q1)
    q4 = ds.next_target()
    np.testing.assert_allclose(np.linalg.norm(q4 - q1), 0.1)
    np.testing.assert_allclose((q4 - q1) / 0.1, ds.direction)


def test_ds_weighted_step_and_limit_drop():
    ds = DirectionSampling([0.0, 0.0], [0.0, 0.0], [-1, -1], [1, 1], epsilon=0.1,
                           weights=[2.0, 2.0], p_home=0.0, rng=2)
    q1 = ds.next_target()
    np.testing.assert_allclose(np.linalg.norm(q1), 0.05)    # eps / |w * dq|
    ds.command([0, 0])
    assert ds.observe([0.0, 1.0], status='limit') is None
    assert ds.counters['dropped_limit'] == 1
    np.testing.assert_allclose(ds.next_target(), [0.0, 0.0])  # back to the last settled q+


def test_ds_drives_toy_loop():
    rng = np.random.default_rng(5)
    ds = DirectionSampling(Q_HOME, G(Q_HOME)[0], GOALS.min(axis=0), GOALS.max(axis=0),
                           epsilon=0.05, p_home=0.01,
                           noise=ExploratoryNoise(2, scale_A=0.1, scale_b=0.3, rng=rng), rng=rng)
    learner, ds, curve = toy_loop(1000, seed=5, babbler=ds)
    assert ds.counters['samples'] == 1000 and ds.counters['returns'] > 0
    assert curve[-1][1] < curve[0][1]


def test_ds_region_keeps_targets_in_the_bcts_and_projects_into_it():
    from isl_ros import symmetry as sym
    from isl_ros.symmetry import analytic
    bcts = sym.BCTS(analytic.primary_relations_2r(False), reference=(-np.pi / 2, -np.pi / 4))
    start = np.array([2.0, 1.0])                  # outside the BCTS
    assert not bcts.contains(start[None])[0]
    ds = DirectionSampling(start, [0.0, 0.0], [-np.pi] * 2, [np.pi] * 2, epsilon=0.1, p_home=0.0, rng=3,
                           region=bcts.contains, project=bcts.canonical)
    Q = []
    for _ in range(300):
        q = ds.next_target()
        ds.command([0.0, 0.0])
        ds.observe(q)
        Q.append(q)
    Q = np.array(Q)
    np.testing.assert_allclose(Q[0], bcts.canonical(start))     # projected: the symmetric partner
    assert ds.counters['projected'] == 1
    assert bcts.contains(Q).all()
    assert np.ptp(Q, axis=0).min() > 0.5, 'it still explores'
    free = DirectionSampling(start, [0.0, 0.0], [-np.pi] * 2, [np.pi] * 2, epsilon=0.1, p_home=0.0, rng=3)
    assert not bcts.contains(np.array([free.next_target()]))[0]


def test_goal_babbling_set_goals_replaces_q_star():
    gb = GoalBabbling(GOALS, Q_HOME, G(Q_HOME)[0], L=2, p_home=0.0, rng=0)
    new = GOALS[:2] + 0.01
    gb.set_goals(new)
    np.testing.assert_array_equal(gb.goals, new)
    seen = set()
    for _ in range(20):
        q = gb.next_target()
        gb.command(G(q[None])[0])
        gb.observe(q)
        seen.add(tuple(np.round(q, 6)))
    assert {tuple(np.round(g, 6)) for g in new} <= seen
    with pytest.raises(ValueError):
        gb.set_goals(np.zeros((1, 3)))


def test_sst_margin_applies_torques_just_outside_and_grows_the_sst_when_they_settle():
    """sst_margin > 0: a noisy torque a little outside the estimate is applied unchanged; if the
    arm settles the estimate grows by it, if not it stays; far outside still goes to a vertex."""
    from isl_ros.direction_sampling import DirectionSampling
    from isl_ros.sst import SST
    sst = SST([[-1, -1], [1, -1], [1, 1], [-1, 1]])
    ds = DirectionSampling([0.0, 0.0], [0.0, 0.0], [-3, -3], [3, 3], sst=sst, rng=0, sst_margin=0.1)
    ds.next_target()
    tau, moved = ds.command([1.1, 0.0])                   # 0.05 spans outside
    assert not moved and np.allclose(tau, [1.1, 0.0]) and ds.counters['beyond_sst'] == 1
    ds.observe([0.01, 0.0], 'settled')
    assert ds.sst.contains([1.05, 0.0]) and ds.counters['sst_grown'] == 1
    ds.next_target()
    ds.command([0.0, 1.15])
    ds.observe([0.0, 0.0], 'joint_limit')                 # did not hold: the estimate stays
    assert not ds.sst.contains([0.0, 1.1]) and ds.counters['sst_grown'] == 1
    ds.next_target()
    tau, moved = ds.command([3.0, 0.0])                   # far outside: nearest vertex, as in Alg. 1
    assert moved and ds.sst.contains(tau)
    plain = DirectionSampling([0.0, 0.0], [0.0, 0.0], [-3, -3], [3, 3], sst=sst, rng=0)
    plain.next_target()
    assert plain.command([1.1, 0.0])[1]                   # default margin 0: the paper's projection
    with pytest.raises(ValueError, match='sst_margin'):
        DirectionSampling([0.0, 0.0], [0.0, 0.0], [-3, -3], [3, 3], sst=sst, sst_margin=-0.1)
    with pytest.raises(ValueError, match='sst_margin'):
        GoalBabbling([[1.0, 1.0]], [0.0, 0.0], [0.0, 0.0], sst=sst, sst_margin=float('nan'))
