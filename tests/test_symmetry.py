"""Tests of isl_ros.symmetry (paper Sec. IV, V-B-1) against the closed-form 2R / 3R."""
import math

import numpy as np
import pytest
from scipy.optimize import minimize

from isl_ros import symmetry as sym
from isl_ros.symmetry import analytic
from isl_ros.symmetry import (
    BCTS, DiscoveryAction, PrimaryRelation, RelationSearch, SymmetryDiscovery, angle_dist, augment, close_group,
    generate_torque_profile, learn_primary_relations, resolve_contradictions, sign_patterns, snap_relation,
    torque_profile, uniform_box_p_tau, wrap_angle)
from isl_ros.symmetry.analytic import bcts_2r, gravity_2r, gravity_3r, gravity_3r_hanging, potential_2r

A2, B2 = 1.0, 0.5
PI = math.pi


# ---------------------------------------------------------------- helpers
def settle_2r(q0, tau, lim=PI):
    """Test-only 'physics': argmin of V(q) - tau^T q from q0 within joint limits +-lim."""
    tau = np.asarray(tau, float)
    res = minimize(lambda q: potential_2r(q, A2, B2) - tau @ q, np.clip(q0, -lim, lim),
                   jac=lambda q: gravity_2r(q, A2, B2) - tau, method='L-BFGS-B',
                   bounds=[(-lim, lim)] * 2)
    q = res.x
    return q, ('joint_limit' if np.any(np.abs(q) >= lim - 1e-6) else 'settled')


def synthetic_level_sets(n_tau, rng, noise=0.0, patterns=None):
    """Full analytic level sets L(Upsilon tau*) of the 2R for random admissible tau*."""
    patterns = sign_patterns(2) if patterns is None else patterns
    sets = []
    for _ in range(n_tau):
        tau = gravity_2r(rng.uniform(-PI, PI, 2), A2, B2)
        ls = {}
        for u in patterns:
            L = analytic.level_set_2r(u * tau, A2, B2)
            if len(L):
                ls[tuple(u)] = wrap_angle(L + noise * rng.standard_normal(L.shape))
        sets.append(ls)
    return sets


def contains_map(rels, rel, tol=1e-9):
    return any(r.same_map(rel, tol) for r in rels)


# ---------------------------------------------------------------- sign patterns, profiles
def test_sign_patterns():
    for n in (1, 2, 3, 4):
        S = sign_patterns(n)
        assert S.shape == (2 ** n, n)
        assert np.all(S[0] == 1)
        assert len({tuple(r) for r in S}) == 2 ** n
        assert set(np.unique(S)) <= {-1, 1}
    with pytest.raises(ValueError):
        sign_patterns(0)


def test_torque_profile_endpoints_and_zero_end_derivatives():
    rng = np.random.default_rng(0)
    tau_star = np.array([0.7, -0.3])
    ups = np.array([-1, 1])
    p_tau = uniform_box_p_tau([-2, -1], [2, 1])
    prof, spline = generate_torque_profile(tau_star, ups, p_tau, 25, rng, return_spline=True)
    assert prof.shape == (25, 2)
    np.testing.assert_allclose(prof[0], ups * tau_star)
    np.testing.assert_allclose(prof[-1], ups * tau_star)
    d = spline.derivative()
    np.testing.assert_allclose(d(0.0), 0.0, atol=1e-12)
    np.testing.assert_allclose(d(24.0), 0.0, atol=1e-12)
    assert np.max(np.abs(np.diff(prof, axis=0))) > 1e-3      # vias actually move it
    # plain profile with explicit vias, and degenerate sample counts
    p = torque_profile([0, 0], [1, 1], 10, via=[[2, -2]])
    np.testing.assert_allclose(p[[0, -1]], [[0, 0], [1, 1]])
    assert torque_profile([0, 0], [1, 1], 1, via=[[2, 2]]).tolist() == [[1.0, 1.0]]
    assert torque_profile([0, 0], [1, 1], 2, via=[[2, 2]]).shape == (2, 2)
    with pytest.raises(ValueError):
        torque_profile([0], [1], 0)


# ---------------------------------------------------------------- analytic references
def test_analytic_primary_relations_hold_numerically():
    rng = np.random.default_rng(1)
    Q = rng.uniform(-PI, PI, (200, 2))
    rels = analytic.primary_relations_2r()
    assert len(rels) == 8 and rels[0].is_identity()
    for r in rels:
        np.testing.assert_allclose(gravity_2r(r.apply(Q)), np.array(r.upsilon) * gravity_2r(Q), atol=1e-12)
    assert len({(tuple(r.A.ravel()), tuple(r.d)) for r in rels}) == 8
    Q3 = rng.uniform(-PI, PI, (200, 3))
    rels3 = analytic.primary_relations_3r()
    assert len(rels3) == 16
    for r in rels3:
        np.testing.assert_allclose(gravity_3r(r.apply(Q3)), np.array(r.upsilon) * gravity_3r(Q3), atol=1e-12)
    rels3h = analytic.primary_relations_3r_hanging()
    assert len(rels3h) == 16 and rels3h[0].is_identity()
    for r in rels3h:
        np.testing.assert_allclose(gravity_3r_hanging(r.apply(Q3)),
                                   np.array(r.upsilon) * gravity_3r_hanging(Q3), atol=1e-12)
    # G = dV/dq for the hanging 3R (finite differences of its potential)
    def V(q, a=2.0, b=0.8):
        return (-a * np.cos(q[0]) * np.cos(q[1])
                + b * (np.sin(q[0]) * np.sin(q[2]) - np.cos(q[0]) * np.cos(q[1]) * np.cos(q[2])))
    q, h = Q3[0], 1e-6
    fd = [(V(q + h * e) - V(q - h * e)) / (2 * h) for e in np.eye(3)]
    np.testing.assert_allclose(gravity_3r_hanging(q), fd, atol=1e-6)
    # the relations form a group: closure adds nothing
    assert len(close_group(analytic.primary_relations_3r_hanging(False))) == 16
    assert len(close_group(analytic.primary_relations_2r(False))) == 8
    assert len(close_group(analytic.primary_relations_3r(False))) == 16
    # level sets: 4 points with G = tau
    tau = gravity_2r([0.4, -1.1])
    L = analytic.level_set_2r(tau)
    assert L.shape == (4, 2)
    np.testing.assert_allclose(gravity_2r(L), np.tile(tau, (4, 1)), atol=1e-12)


def test_close_group_from_generators():
    rels = analytic.primary_relations_2r()
    gens = [rels[1], rels[2], rels[4]]          # (-q1, 2q1+q2), (q1, -2q1-q2), (q1+pi, q2)
    G = close_group(gens)
    assert len(G) == 8
    for r in rels:
        assert contains_map(G, r)


# ---------------------------------------------------------------- discovery state machine
def run_discovery(sd, q_home, lim=PI, max_steps=100000):
    q = q_home.copy()
    steps = 0
    while not sd.done and steps < max_steps:
        act = sd.next_command()
        assert act is sd.next_command()              # idempotent until observe
        if act.kind == 'home':
            q = q_home.copy()
            sd.observe(q, 'settled')
        else:
            q, status = settle_2r(q, act.tau, lim)
            if act.kind == 'apply' and status == 'settled':
                status = 'moving'
            sd.observe(q, status)
        steps += 1
    return steps


def test_discovery_state_machine_finds_level_set_points():
    rng = np.random.default_rng(2)
    taus = [gravity_2r(rng.uniform(-PI, PI, 2)) for _ in range(6)]
    q_home = np.array([-PI / 2, 0.0])                  # hanging down: stable
    sd = SymmetryDiscovery(taus, n_pr=8, p_n=lambda r: int(r.integers(4, 8)),
                           p_tau=uniform_box_p_tau([-1.5, -0.5], [1.5, 0.5]), rng=rng)
    run_discovery(sd, q_home)
    assert sd.done and sd.next_command() is None
    assert len(sd.results) == 6
    n_points = 0
    for res in sd.results:
        for ups, Q in res.level_sets.items():
            for q in Q:                                 # every recorded q is in L(Upsilon tau*)
                np.testing.assert_allclose(gravity_2r(q), np.array(ups) * res.tau_star, atol=1e-4)
                n_points += 1
    assert n_points >= 8
    assert sum(r.n_joint_limit for r in sd.results) >= 1     # some profiles hit the limits
    assert len(sd.static_samples) >= n_points
    ls = sd.level_sets()
    assert len(ls) == 6 and all(isinstance(v, np.ndarray) for d in ls for v in d.values())


def test_discovery_protocol_joint_limit_goes_home_and_is_never_recorded():
    rng = np.random.default_rng(3)
    sd = SymmetryDiscovery(iter([np.array([0.2, 0.1])]), n_pr=2, p_n=3,
                           p_tau=uniform_box_p_tau([-1, -1], [1, 1]), rng=rng,
                           upsilons=[(1, 1)], max_settle_steps=3)
    assert sd.next_command().kind == 'home'
    sd.observe([0, 0], 'moving')                       # still homing
    assert sd.next_command().kind == 'home'
    sd.observe([0, 0], 'settled')
    act = sd.next_command()
    assert act.kind == 'apply' and isinstance(act, DiscoveryAction)
    np.testing.assert_allclose(act.tau, [0.2, 0.1])
    sd.observe([0.1, 0.1], 'joint_limit')              # -> home, next profile
    assert sd.next_command().kind == 'home'
    sd.observe([0, 0], 'settled')
    for _ in range(3):
        assert sd.next_command().kind == 'apply'
        sd.observe([0.3, 0.3], 'moving')
    for _ in range(3):                                 # never settles -> give up after 3
        assert sd.next_command().kind == 'settle'
        sd.observe([0.3, 0.3], 'moving')
    assert sd.done
    assert sd.results[0].level_sets == {}
    with pytest.raises(ValueError):
        SymmetryDiscovery([[0, 0]], 1, 3, None).observe([0, 0], 'bogus')


def test_discovery_dedups_and_wraps():
    sd = SymmetryDiscovery([np.array([0.1, 0.1])], n_pr=3, p_n=2,
                           p_tau=lambda r: np.zeros(2), upsilons=[(1, 1)], dedup_tol=1e-2)
    sd.observe([0, 0], 'settled')                      # home
    for q in ([PI + 0.1, 0.0], [-PI + 0.1 + 1e-3, 0.0], [0.5, 0.5]):
        while sd.next_command().kind != 'settle':
            sd.observe([0, 0], 'moving')
        sd.observe(q, 'settled')
    Q = sd.results[0].level_sets[(1, 1)]
    assert len(Q) == 2 and sd.results[0].hits[(1, 1)] == [2, 1]
    assert np.all(np.abs(np.array(Q)) <= PI)


# ---------------------------------------------------------------- relation learning
def test_learn_relations_recovers_analytic_set_exactly():
    rng = np.random.default_rng(4)
    sets = synthetic_level_sets(30, rng)               # includes the secondary patterns (+,-), (-,+)
    res = learn_primary_relations(sets, RelationSearch(snap_tol=0.05), rng=np.random.default_rng(0))
    expected = analytic.primary_relations_2r(include_identity=False)
    assert len(res.relations) == 7, [r.to_dict() for r in res.relations]
    for a in expected:
        assert contains_map(res.relations, a)
    for r in res.relations:
        assert r.exact and r.rms < 1e-6 and r.support == 30
    for r in res.raw:                                  # raw regression is already exact-ish
        assert r.rms < 1e-6 and not r.exact
    assert res.reason == ''


def test_learn_relations_noisy_data():
    rng = np.random.default_rng(5)
    sets = synthetic_level_sets(30, rng, noise=0.005, patterns=sign_patterns(2)[[0, 3]])
    res = learn_primary_relations(sets, RelationSearch(inlier_tol=0.08, snap_tol=0.1), rng=np.random.default_rng(1))
    found = [a for a in analytic.primary_relations_2r(False) if contains_map(res.relations, a)]
    assert len(found) >= 6
    for r in res.raw:
        assert 0 < r.rms < 0.02
        assert np.max(np.abs(r.A - np.round(r.A))) < 0.05


def test_learn_relations_bad_input_never_crashes():
    for bad in ([], [{}, {}], [{(1, 1): []}] * 5):
        res = learn_primary_relations(bad)
        assert res.relations == [] and res.reason
    rng = np.random.default_rng(6)
    few = synthetic_level_sets(3, rng)                  # n + 2 = 4 needed
    res = learn_primary_relations(few)
    assert res.relations == [] and 'too few' in res.reason
    # degenerate: the same tau* repeated -> rank-deficient regression
    one = synthetic_level_sets(1, rng)[0]
    res = learn_primary_relations([one] * 10)
    assert res.relations == [] and res.reason
    # inconsistent dimensions
    res = learn_primary_relations([{(1, 1): [[0.1, 0.2]]}, {(1, 1, 1): [[0.1, 0.2, 0.3]]}])
    assert res.relations == [] and 'bad input' in res.reason
    # random unrelated points: nothing found, reason given
    junk = [{(1, 1): rng.uniform(-PI, PI, (3, 2)), (-1, -1): rng.uniform(-PI, PI, (3, 2))}
            for _ in range(20)]
    res = learn_primary_relations(junk)
    assert res.relations == [] and res.reason


def test_contradicting_relations_keep_better_supported():
    good = PrimaryRelation((-1, -1), -np.eye(2), [PI, 0], support=20, rms=1e-3)
    bad = PrimaryRelation((-1, -1), np.array([[-1.0, 0.2], [0.0, -1.0]]), [PI, 0], support=8, rms=1e-3)
    other = PrimaryRelation((1, 1), -np.eye(2), [0, 0], support=5)
    keys_good = {(0, i, 0) for i in range(20)}
    keys_bad = {(0, i, 0) for i in range(8)}
    rejected = []
    kept = resolve_contradictions([(bad, keys_bad), (good, keys_good), (other, keys_bad)], rejected=rejected)
    assert [k[0] for k in kept] == [good, other]
    assert len(rejected) == 1 and rejected[0][0] is bad and 'contradicts' in rejected[0][1]
    # mixed data: half the tau* follow one map, half another (same Upsilon): both reported, no crash
    rng = np.random.default_rng(7)
    r8, r5 = analytic.primary_relations_2r()[7], analytic.primary_relations_2r()[4]
    sets = []
    for t in range(24):
        q = rng.uniform(-PI, PI, 2)
        partner = (r8 if t < 16 else r5).apply(q)
        sets.append({(1, 1): q[None], (-1, -1): partner[None]})
    res = learn_primary_relations(sets, RelationSearch(snap_tol=0.05, min_coverage=0.2))
    assert res.relations and res.relations[0].same_map(r8)   # better supported first
    assert res.relations[0].support > res.relations[-1].support or len(res.relations) == 1


def test_relations_from_discovered_level_sets_partial_discovery():
    """Settling only reaches stable configurations: of S_A only (pi - q1, -q2) is found."""
    rng = np.random.default_rng(8)
    taus = [gravity_2r(rng.uniform(-PI, PI, 2)) for _ in range(16)]
    sd = SymmetryDiscovery(taus, n_pr=4, p_n=3, p_tau=uniform_box_p_tau([-1.5, -0.5], [1.5, 0.5]),
                           rng=rng, upsilons=[(1, 1), (-1, -1)])
    run_discovery(sd, np.array([-PI / 2, 0.0]))
    res = learn_primary_relations(sd.level_sets(), RelationSearch(snap_tol=0.05))
    r8 = analytic.primary_relations_2r()[7]
    assert res.relations and res.relations[0].same_map(r8)
    assert all(contains_map(analytic.primary_relations_2r(), r) for r in res.relations)


# ---------------------------------------------------------------- exploitation
def test_augment_produces_symmetric_samples():
    rng = np.random.default_rng(9)
    rels = analytic.primary_relations_2r()
    for _ in range(20):
        q = rng.uniform(-PI, PI, 2)
        tau = gravity_2r(q)
        Q, T = augment(q, tau, rels)
        assert Q.shape == (8, 2) and T.shape == (8, 2)
        np.testing.assert_allclose(Q[0], q)
        np.testing.assert_allclose(gravity_2r(Q), T, atol=1e-12)
    q = np.array([0.3, 0.4])
    lo, hi = np.array([-1.0, -1.0]), np.array([1.0, 1.0])
    Q, T = augment(q, gravity_2r(q), rels, lo, hi)
    assert np.all((Q >= lo) & (Q <= hi)) and 1 <= len(Q) < 8
    np.testing.assert_allclose(gravity_2r(Q), T, atol=1e-12)


def test_relation_apply_wraps_and_dict_roundtrip():
    r = analytic.primary_relations_2r()[6]           # (pi - q1, 2 q1 + q2)
    Q = np.array([[3.0, 3.0], [-3.0, 0.5]])
    out = r.apply(Q)
    assert np.all(out > -PI) and np.all(out <= PI)
    np.testing.assert_allclose(angle_dist(out, [[PI - 3.0, 9.0], [PI + 3.0, -5.5]]), 0, atol=1e-12)
    r2 = PrimaryRelation.from_dict(r.to_dict())
    assert r2.same_map(r, 0) and r2.exact == r.exact and r2.upsilon == r.upsilon
    noisy = PrimaryRelation((1, 1), [[-1.01, 0.02], [1.98, 1.0]], [0.03, -0.01])
    assert snap_relation(noisy, 0.05).same_map(analytic.primary_relations_2r()[1])
    assert not snap_relation(noisy, 0.005).exact


# ---------------------------------------------------------------- BCTS
def test_bcts_canonical_maps_all_partners_to_one_point():
    B = bcts_2r()
    assert B.order == 8
    rng = np.random.default_rng(10)
    rels = analytic.primary_relations_2r()
    for _ in range(50):
        q = rng.uniform(-PI, PI, 2)
        partners = np.array([r.apply(q) for r in rels])
        C = B.canonical(partners)
        np.testing.assert_allclose(angle_dist(C, C[0]), 0, atol=1e-9)
        assert B.contains(C[:1])[0]
        assert np.sum(B.contains(partners)) == 1
    Q = rng.uniform(-PI, PI, (20000, 2))
    inside = B.contains(Q)
    s = wrap_angle(Q[:, 0] + Q[:, 1])
    parallelogram = (Q[:, 0] >= 0) & (Q[:, 0] <= PI) & (s >= 0) & (s <= PI / 2)
    assert np.mean(inside == parallelogram) > 0.999
    assert abs(inside.mean() - 1 / 8) < 0.01
    # generic reference point and a learned-style (raw) relation list also work
    B2 = BCTS(analytic.primary_relations_2r(False))
    q = rng.uniform(-PI, PI, 2)
    C = B2.canonical(np.array([r.apply(q) for r in rels]))
    np.testing.assert_allclose(angle_dist(C, C[0]), 0, atol=1e-9)
    with pytest.raises(ValueError):
        BCTS(analytic.primary_relations_2r(False), reference=[0.0, 0.0])   # fixed by (-q1, -q2)


def test_bcts_fraction_discovered():
    B = bcts_2r()
    rng = np.random.default_rng(11)
    Q = rng.uniform(-PI, PI, (40000, 2))
    inside = Q[B.contains(Q)]
    assert B.fraction_discovered(inside, resolution=30) > 0.97
    half = inside[inside[:, 0] < PI / 2]
    assert 0.35 < B.fraction_discovered(half, resolution=30) < 0.65
    assert B.fraction_discovered(np.zeros((0, 2))) == 0.0
    outside = Q[~B.contains(Q)][:500]
    assert B.fraction_discovered(outside, resolution=30) < 0.05
    assert B.fraction_discovered(outside, resolution=30, canonicalize=True) > 0.3


def _run_search(search, G, fail=None):  # noqa: D103
    while not search.done:
        Q, F = search.next_holds()
        st = ['settled'] * len(Q) if fail is None else [fail(q) for q in Q]
        search.observe(Q, G(Q), st)
    return search


def test_level_set_search_finds_unstable_members_and_the_whole_2r_group():
    from isl_ros.level_set_search import LevelSetSearch
    rng = np.random.default_rng(3)
    T = analytic.gravity_2r(rng.uniform([-2.5, -1.0], [-0.6, 1.0], size=(6, 2)))    # hanging configurations
    s = _run_search(LevelSetSearch(T, [-np.pi] * 2, [np.pi] * 2, n_starts=6, rng=rng), analytic.gravity_2r)
    sets = s.level_sets()
    for res, ls in zip(s.results, sets):           # every point found is on its level set
        for u, Q in ls.items():
            assert np.abs(analytic.gravity_2r(Q) - np.array(u) * res.tau_star).max() < 5e-4   # tol 2e-3, then one step
    stable = lambda q: q[0] < 0 and abs(q[1]) < np.pi / 2            # noqa: E731  (rough test only)
    assert any(not stable(q) for ls in sets for Q in ls.values() for q in Q)
    learned = sym.learn_primary_relations(sets, RelationSearch(snap_tol=0.05), rng=np.random.default_rng(0))
    group = sym.close_group([r for r in learned.relations if r.exact])
    assert len(group) == 8
    for a in analytic.primary_relations_2r():
        assert any(g.same_map(a) for g in group)


def test_level_set_search_abandons_starts_whose_holds_fail_and_checks_sizes():
    from isl_ros.level_set_search import LevelSetSearch
    T = analytic.gravity_2r(np.array([[-1.2, 0.3]]))
    s = LevelSetSearch(T, [-np.pi] * 2, [np.pi] * 2, n_starts=3, rng=np.random.default_rng(0))
    Q, F = s.next_holds()
    assert Q.shape == F.shape == (9, 2)            # 3 starts, each with 2 forward-difference probes
    with pytest.raises(ValueError, match='expected 9'):
        s.observe(Q[:2], analytic.gravity_2r(Q[:2]), ['settled'] * 2)
    _run_search(s, analytic.gravity_2r, fail=lambda q: 'joint_limit')
    assert s.done and s.counts['abandoned'] == 3 * 4 and s.counts['converged'] == 0
    assert s.level_sets() == [{}] and s.static_samples == []
    with pytest.raises(ValueError):
        LevelSetSearch([], [-1, -1], [1, 1])


def test_coverage_counts_only_the_partners_inside_the_joint_range():
    """A joint range that is not invariant hides most partners; with the limits the coverage test keeps them."""
    from isl_ros.level_set_search import LevelSetSearch
    lo, hi = np.array([-1.05, -0.52, 0.0]), np.array([np.pi, 2.97, 2.53])      # the simulated 3R's range
    rng = np.random.default_rng(0)
    T = analytic.gravity_3r_hanging(rng.uniform(lo, hi, size=(16, 3)))
    search = _run_search(LevelSetSearch(T, lo, hi, n_starts=8, max_iter=12, rng=rng), analytic.gravity_3r_hanging)
    rels = analytic.primary_relations_3r_hanging()
    found = {}
    for key, kw in (('plain', {}), ('limits', {'lower': lo, 'upper': hi})):
        res = sym.learn_primary_relations(search.level_sets(), RelationSearch(snap_tol=0.05),
                                          rng=np.random.default_rng(1), **kw)
        found[key] = [r for r in res.relations if r.exact]
        assert all(any(a.same_map(r, 1e-6) for a in rels) for r in found[key])    # only true relations
    assert len(found['plain']) == 1 and len(found['limits']) == 3


# ---------------------------------------------------------------- the fence around the references
LEARNING_SIDE = ('isl_ros.nodes.learner', 'isl_ros.nodes.babbler', 'isl_ros.nodes.symmetry_discovery',
                 'isl_ros.learners', 'isl_ros.goal_babbling', 'isl_ros.direction_sampling', 'isl_ros.sst',
                 'isl_ros.sst_exploration', 'isl_ros.level_set_search', 'isl_ros.lattice', 'isl_ros.symmetry',
                 'isl_ros.ros.arm_client', 'isl_ros.ros.standard_backend', 'isl_ros.effort_control',
                 'isl_ros.goal_sets')
ALGORITHMS = ('isl_ros.symmetry', 'isl_ros.learners', 'isl_ros.goal_babbling', 'isl_ros.direction_sampling',
              'isl_ros.sst', 'isl_ros.sst_exploration', 'isl_ros.level_set_search', 'isl_ros.lattice',
              'isl_ros.reference_loop', 'isl_ros.effort_control', 'isl_ros.goal_sets')


def _imports(module):
    """The isl_ros modules a module imports (at any level of its code), read from its source."""
    import ast
    import importlib.util
    spec = importlib.util.find_spec(module)
    tree = ast.parse(open(spec.origin).read())
    package = module if spec.submodule_search_locations else module.rpartition('.')[0]
    found = set()
    for node in ast.walk(tree):
        if isinstance(node, ast.Import):
            found.update(a.name for a in node.names)
        elif isinstance(node, ast.ImportFrom):
            base = node.module or ''
            if node.level:
                base = '.'.join(package.split('.')[:len(package.split('.')) - node.level + 1] + ([base] if base else []))
            found.add(base)
            found.update(f'{base}.{a.name}' for a in node.names)
    return {m for m in found if m.startswith('isl_ros') and importlib.util.find_spec(m.rpartition('.')[0] or m)
            and _is_module(m)}


def _is_module(name):
    import importlib.util
    try:
        return importlib.util.find_spec(name) is not None
    except (ImportError, ValueError):
        return False


def _closure(roots):
    seen, todo = set(), list(roots)
    while todo:
        m = todo.pop()
        if m in seen:
            continue
        seen.add(m)
        todo.extend(_imports(m) - seen)
    return seen


def test_the_learning_side_never_imports_the_analytic_references_or_ground_truth():
    """symmetry.analytic (the robots' own relations) and sim.ground_truth are evaluation only: no module a
    learning node, learner, babbling scheme or discovery runs on imports them, directly or through another."""
    reached = _closure(LEARNING_SIDE)
    assert 'isl_ros.symmetry.relations' in reached and 'isl_ros.wire' in reached        # the scan follows imports
    assert 'isl_ros.symmetry.analytic' not in reached
    assert not any(m.startswith('isl_ros.sim.ground_truth') for m in reached)
    assert 'isl_ros.symmetry.analytic' in _closure(['isl_ros.tools.batch'])            # ... and would see one


def test_the_algorithm_modules_import_no_ros():
    import subprocess
    import sys
    code = ('import sys\n' + ''.join(f'import {m}\n' for m in ALGORITHMS)
            + "bad = sorted(m for m in sys.modules if m.split('.')[0] in ('rclpy', 'std_msgs', 'rcl_interfaces'))\n"
            + 'assert not bad, bad\n')
    r = subprocess.run([sys.executable, '-c', code], capture_output=True, text=True, timeout=60)
    assert r.returncode == 0, r.stderr[-2000:]
