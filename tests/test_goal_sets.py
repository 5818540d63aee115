"""Goal sets from what the arm showed: spread-out settled configurations, a task-space box by IK."""
import numpy as np
import pytest

from isl_ros.goal_sets import box_goals, choose_goals, farthest_point_subset
from isl_ros.kinematics import Kinematics
from isl_ros.sim.robots import load_spec


def test_farthest_point_subset_spreads_out():
    rng = np.random.default_rng(0)
    X = np.vstack([rng.normal(0, 0.01, (200, 2)), [[1.0, 0.0]], [[0.0, 1.0]]])   # a cluster and two outliers
    idx = farthest_point_subset(X, 3)
    assert {200, 201} <= set(idx.tolist()), 'the far points are chosen before more of the cluster'
    assert len(farthest_point_subset(np.zeros((5, 2)), 3)) == 1, 'duplicates give one point'
    with pytest.raises(ValueError):
        farthest_point_subset(np.empty((0, 2)), 3)


def test_choose_goals_from_the_sst_exploration_of_the_real_arm():
    """The arm settles under explored torques; the goals are a spread-out subset, away from the limits."""
    from isl_ros.sim.arm_sim import ArmSim
    from isl_ros.sst_exploration import SSTExploration
    spec = load_spec('2r')
    sim = ArmSim(spec)
    rng = np.random.default_rng(0)
    ex = SSTExploration(np.zeros(2), np.minimum(spec.torque_limits, 50.0), step=0.1, rng=rng)
    settled = []
    try:
        while len(settled) < 60:
            r = sim.settle(ex.next_torque())
            if ex.observe(r.tau_applied, r.status, r.q):
                sim.reset(spec.home)
            elif r.status == 'settled':
                settled.append(r.q)
    finally:
        sim.close()
    S = np.array(settled)
    goals = choose_goals(S, 10, lower=spec.lower, upper=spec.upper)
    assert goals.shape == (10, 2)
    assert all(any(np.allclose(g, s) for s in S) for g in goals), 'every goal is a configuration the arm showed'
    # spread: the smallest distance between goals beats a random subset's
    def min_gap(G):
        d = np.linalg.norm(G[:, None] - G[None], axis=2)
        return d[np.triu_indices(len(G), 1)].min()
    rand = S[np.random.default_rng(1).choice(len(S), 10, replace=False)]
    assert min_gap(goals) > min_gap(rand)
    with pytest.raises(ValueError):
        choose_goals(np.array([[spec.upper[0], 0.0]]), 3, lower=spec.lower, upper=spec.upper)
    with pytest.raises(ValueError):
        choose_goals(np.empty((0, 2)), 3)


def test_box_goals_by_ik_on_the_urdf_kinematics():
    kin = Kinematics.from_spec(load_spec('3r'))
    q0 = np.array([-0.589, 0.192, 1.172])
    c = kin.ee_position(q0)
    Q, X, dropped = box_goals(kin, c, [0.06, 0.04], [3, 2], 'xz', q_start=q0)
    assert Q.shape == (6, 3) and not dropped
    np.testing.assert_allclose(X[:, 1], c[1], atol=1e-6)
    assert np.ptp(X[:, 0]) == pytest.approx(0.06, abs=1e-5) and np.ptp(X[:, 2]) == pytest.approx(0.04, abs=1e-5)
    assert np.all(Q >= kin.lower) and np.all(Q <= kin.upper)
    # a box partly out of reach: those points are dropped, not faked
    Q2, _, dropped2 = box_goals(kin, c + [3.0, 0, 0], [0.02], [2], 'x', settled_q=[q0])
    assert len(dropped2) == 2 and len(Q2) == 0
    with pytest.raises(ValueError):
        box_goals(kin, c, [0.06], [3], 'xz', q_start=q0)


def test_plain_loop_without_goals_babbles_towards_goals_it_chose_itself():
    """The reference loop (what the babbler will do with no goals): goals from its own SST exploration."""
    from isl_ros import reference_loop as plain_loop
    from isl_ros.sim.arm_sim import ArmSim
    spec = load_spec('2r')
    sim = ArmSim(spec)
    try:
        model, S, st = plain_loop.run(spec, sim, None, learner='trig', max_samples=60, sst_samples=30, seed=0)
    finally:
        sim.close()
    goals = st['goals']
    sst_q = S[:30, 4:]                       # the exploration's settled samples come first (seq, w, tau, q)
    assert 2 <= len(goals) <= 25
    assert all(np.abs(sst_q - g).max(axis=1).min() < 1e-12 for g in goals), 'each goal is a settled configuration'
    assert len(S) == 60


def test_defaults_table_covers_every_table1_row():
    from isl_ros import defaults
    from isl_ros.targets import TABLE1
    for name, task in TABLE1.items():
        for learner in ('llm', 'trig'):
            d = defaults.for_task(name, learner)
            assert d['budget'] > 0 and d['sst_samples'] > 0
        h = defaults.for_task(name, 'llm')['hyper']
        assert h['local_fit'] == 'rls' and h['sigma'] == pytest.approx(h['radius'] / 2)
        assert defaults.for_task(name, 'llm')['budget'] < task.paper_samples
    with pytest.raises(ValueError):
        defaults.for_task('nope', 'llm')


def test_defaults_for_an_arm_without_a_row_use_the_exact_local_fit():
    from isl_ros import defaults
    from isl_ros.learners import make_learner
    h = defaults.learner_params('my_urdf_arm')
    assert h['local_fit'] == 'rls' and h['radius'] > 0
    assert defaults.learner_params('2r', 'trig') == {}
    assert make_learner('llm', 2, **defaults.learner_params('2r')).local_fit == 'rls'
