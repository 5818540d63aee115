"""Payload changes without ROS: the simulator and its ground truth with a payload, forgetting and change
detection in the learners, and the adaptation measures of ``learn --payload-change``."""
import math
import os
import sys

import numpy as np
import pytest

from isl_ros.learners import LocalLinearMap, TrigRLS, load_learner
from isl_ros.learners import change
from isl_ros.sim.arm_sim import ArmSim
from isl_ros.sim.ground_truth import GRAVITY, GroundTruth
from isl_ros.sim.robots import ROBOTS, load_spec
from isl_ros.tools import payload_change

sys.path.insert(0, os.path.join(os.path.dirname(__file__), 'support'))


# --- the simulator ---------------------------------------------------------------------------
def test_2r_payload_matches_closed_form():
    """A point mass m at the 2R's tip: tau_2 += g m l2 cos(q1+q2), tau_1 += g m (l1 cos q1 + l2 cos(q1+q2))."""
    spec = ROBOTS['2r']
    gt = GroundTruth(spec)
    Q = np.random.default_rng(0).uniform(-math.pi, math.pi, (20, 2))
    G0 = gt.gravity_torque(Q)
    for kg in (0.5, 0.25, 1.0, 0.0):          # back and forth: the body is never changed, no stale cache
        gt.set_payload(kg)
        q1, q12 = Q[:, 0], Q[:, 0] + Q[:, 1]
        extra = GRAVITY * kg * np.stack([0.5 * np.cos(q1) + 0.4 * np.cos(q12), 0.4 * np.cos(q12)], axis=1)
        np.testing.assert_allclose(gt.gravity_torque(Q), G0 + extra, atol=1e-9)
    gt.close()


@pytest.mark.parametrize('robot', ['3r', '4r'])
def test_payload_ground_truth_matches_pinocchio(robot):
    """An independent model (Pinocchio, the URDF plus a 1 cm sphere of m kg at the tip frame)."""
    from pin_arm import PinDynamics
    spec = ROBOTS[robot]
    gt = GroundTruth(spec, payload=0.5)
    pin = PinDynamics(spec.urdf, payload=0.5)
    for q in np.random.default_rng(1).uniform(spec.lower, spec.upper, (10, spec.n)):
        np.testing.assert_allclose(gt.gravity_torque(q), pin.gravity(q), atol=1e-9)
    gt.close()


def test_arm_sim_carries_the_payload_it_is_given():
    """The physics follows set_payload while running: G with the payload holds the arm, G without lets it sag."""
    spec = ROBOTS['3r']
    sim, gt = ArmSim(spec), GroundTruth(spec)
    q = np.array([0.3, 0.2, 0.8])
    for kg in (0.5, 0.25, 0.5, 0.0):
        sim.set_payload(kg)
        gt.set_payload(kg)
        sim.reset(q)
        assert np.abs(sim.settle(gt.gravity_torque(q)).q - q).max() < 1e-9
    sim.set_payload(0.5)
    sim.reset(q)
    gt.set_payload(0.0)
    assert np.abs(sim.settle(gt.gravity_torque(q)).q - q).max() > 0.05        # the old G: it sags
    for bad in (-0.1, float('nan'), float('inf'), 'heavy'):
        with pytest.raises(ValueError, match='payload'):
            sim.set_payload(bad)
        assert sim.payload == 0.5                                              # the old one kept
    with pytest.raises(ValueError, match='payload'):
        ArmSim(spec, payload=-1.0)
    sim.close()
    gt.close()


def test_evaluator_judges_with_its_payload():
    from isl_ros.evaluation import Evaluator
    spec = ROBOTS['2r']
    ev = Evaluator(spec, payload=0.5)
    Q = np.array([[-1.2, 0.3], [-1.8, 0.6]])
    G = ev.gt.gravity_torque(Q)
    assert ev.payload == 0.5 and ev.task_errors(Q, G)[0].max() < 1e-6
    ev.set_payload(0.0)
    assert ev.task_errors(Q, G)[0].min() > 1e-3
    ev.close()


# --- the change detector ---------------------------------------------------------------------
def test_detector_fires_once_after_confirm_with_hysteresis():
    d = change.ChangeDetector(threshold=0.01, sigmas=10.0, confirm=3)
    rng = np.random.default_rng(0)
    noise = lambda: abs(rng.normal(0, 1e-4))        # noqa: E731
    verdicts = [d.update(noise()) for _ in range(200)]
    assert set(verdicts) == {change.NORMAL} and d.changes == 0 and d.armed      # armed after 3 calm samples
    assert d.update(0.5) == d.update(0.5) == change.SUSPICIOUS
    assert d.update(0.5) == change.CHANGE and d.changes == 1 and not d.armed
    assert all(d.update(0.5) == change.NORMAL for _ in range(50))    # disarmed: one change resets once
    assert d.changes == 1 and d.noise > 0.1                           # (a lasting level becomes the noise)
    for _ in range(800):
        d.update(noise())
    assert d.armed and d.level_now == 0.01
    assert [d.update(v) for v in (0.5, noise(), 0.5, 0.5)] == [change.SUSPICIOUS, change.NORMAL,
                                                                 change.SUSPICIOUS, change.SUSPICIOUS]
    assert d.changes == 1                            # a lone outlier is no change
    with pytest.raises(ValueError):
        change.ChangeDetector(threshold=0.0)
    with pytest.raises(ValueError):
        change.ChangeDetector(confirm=0)


def test_detector_level_follows_the_noise():
    d = change.ChangeDetector(threshold=1e-3, sigmas=10.0, confirm=2)
    rng = np.random.default_rng(1)
    for _ in range(500):
        assert d.update(abs(rng.normal(0, 0.01))) != change.CHANGE   # noise 10x the floor: no alarm
    assert 0.005 < d.noise < 0.02 and d.level_now > 0.05


# --- the learners ----------------------------------------------------------------------------
g, L1, L2 = 9.81, 0.5, 0.4


def G2R(Q, payload=0.0):
    q1, q12 = Q[:, 0], Q[:, 0] + Q[:, 1]
    t2 = g * (1.0 * 0.2 + payload * L2) * np.cos(q12)
    return np.stack([g * (2.0 * 0.25 + (1.0 + payload) * L1) * np.cos(q1) + t2, t2], axis=1)


def _cluster(rng, n, centre=(-1.0, 0.5), spread=0.3):
    return np.asarray(centre) + rng.uniform(-spread, spread, (n, 2))


def test_trig_change_detection_recovers_a_payload_at_once():
    """Learned without payload, then samples with 0.5 kg in the same region: the detector resets and a
    few samples fit the new G; without it the old samples hold the model back."""
    rng = np.random.default_rng(0)
    X1, X2, Xt = _cluster(rng, 300), _cluster(rng, 40), _cluster(rng, 200)
    err = {}
    for name, kw in (('detect', {'change_detection': True}), ('plain', {})):
        m = TrigRLS(2, **kw).partial_fit(X1, G2R(X1))
        m.partial_fit(X2, G2R(X2, 0.5))
        err[name] = np.abs(m.predict(Xt) - G2R(Xt, 0.5)).max()
        assert m.changes_detected == (1 if name == 'detect' else 0)
    assert err['detect'] < 1e-3 and err['plain'] > 1.0


def test_trig_detection_state_survives_save_and_load(tmp_path):
    rng = np.random.default_rng(2)
    X = _cluster(rng, 100)
    a = TrigRLS(2, change_detection=True, change_confirm=4).partial_fit(X, G2R(X))
    Y = _cluster(rng, 2)
    a.partial_fit(Y, G2R(Y, 0.5))                    # two suspicious samples, not yet a change
    a.save(tmp_path / 'm.npz')
    b = load_learner(tmp_path / 'm.npz')
    assert b.detector_.run == 2 and len(b.suspects_.X) == 2 and b.get_params() == a.get_params()
    Z = _cluster(rng, 10)
    for m in (a, b):
        m.partial_fit(Z, G2R(Z, 0.5))
    assert a.changes_detected == b.changes_detected == 1
    np.testing.assert_array_equal(a.coef_, b.coef_)


def test_trig_forgetting_floor_stops_wind_up():
    """Forgetting under samples that excite few directions (an arm held at one configuration): without
    the floor the unexcited directions decay until round-off moves them; with it the model stays exact."""
    rng = np.random.default_rng(0)
    X = rng.uniform(-2, 2, (200, 2))
    Xt = rng.uniform(-2, 2, (300, 2))
    q0 = np.array([0.3, 0.4])
    err = {}
    for floor in (0.0, 1e-9):
        m = TrigRLS(2, forgetting=0.95, forgetting_floor=floor).partial_fit(X, G2R(X))
        for _ in range(5):
            H = q0 + 1e-4 * rng.standard_normal((1000, 2))
            m.partial_fit(H, G2R(H))
        err[floor] = np.abs(m.predict(Xt) - G2R(Xt)).max()
        assert np.all(np.isfinite(m.coef_)) and abs(m.predict(q0) - G2R(q0[None])[0]).max() < 1e-9
    assert err[1e-9] < 1e-6 and err[0.0] > 1e-3


def test_trig_forgetting_with_floor_tracks_and_restricted_basis_detects():
    rng = np.random.default_rng(3)
    X1, X2, Xt = rng.uniform(-2, 2, (200, 2)), rng.uniform(-2, 2, (200, 2)), rng.uniform(-2, 2, (100, 2))
    m = TrigRLS(2, forgetting=0.9).partial_fit(X1, G2R(X1))
    m.partial_fit(X2, G2R(X2, 0.5))
    assert np.abs(m.predict(Xt) - G2R(Xt, 0.5)).max() < 1e-6
    from isl_ros.learners.trig import full_basis, relation_subspaces
    from isl_ros.symmetry import analytic
    r = TrigRLS(2, change_detection=True)
    r.restrict(relation_subspaces(full_basis(2), analytic.primary_relations_2r(False), 2))
    r.partial_fit(X1[:50], G2R(X1[:50]))
    r.partial_fit(X2[:10], G2R(X2[:10], 0.5))
    assert r.changes_detected == 1 and np.abs(r.predict(Xt) - G2R(Xt, 0.5)).max() < 1e-6


def test_llm_rls_detects_a_change_and_bounds_its_covariance():
    """A change in the region learned before: detected once, the new G learned there."""
    rng = np.random.default_rng(0)
    X = _cluster(rng, 3000, spread=0.2)
    m = LocalLinearMap(2, radius=0.1, local_fit='rls', change_detection=True).partial_fit(X, G2R(X))
    assert m.changes_detected == 0
    Xt = _cluster(rng, 200, spread=0.15)
    before = np.abs(m.predict(Xt) - G2R(Xt, 0.5)).max()
    Y = _cluster(rng, 600, spread=0.2)
    m.partial_fit(Y, G2R(Y, 0.5))
    assert m.changes_detected == 1
    assert np.abs(m.predict(Xt) - G2R(Xt, 0.5)).max() < 0.05 * before
    assert m.restarts_on_change
    with pytest.raises(ValueError, match='rls'):
        LocalLinearMap(2, change_detection=True)           # the gradient step forgets by its rate
    # forgetting: a prototype brushed by many weakly active samples keeps P within its prior
    f = LocalLinearMap(1, n_outputs=1, radius=0.1, local_fit='rls', forgetting=0.9, rls_cutoff=0.0)
    f.partial_fit([[0.0]], [[1.0]])
    f.partial_fit(np.full((2000, 1), 0.2), np.ones((2000, 1)))       # phi(0.2) = exp(-8): brushed
    assert np.all(np.linalg.eigvalsh(f.precisions_[0]) <= f.rls_prior * (1 + 1e-9))


def test_llm_relearns_from_scratch_after_a_change():
    """After a payload change the arm settles far from its targets (bench/llm_payload_change.py: a median
    0.5 rad, 20 sigma), so new samples land away from the region learned before.  Resetting only the
    covariances left the stale local models there for good; the LLM now drops every prototype on a
    detected change (the babbler restarts from home and learns it again): where the new samples came it
    answers the new G, and nothing of the old model is left anywhere."""
    rng = np.random.default_rng(1)
    A, B = (-1.0, 0.5), (-1.25, 0.25)                     # the old region, and the corner the heavier arm settles in
    X = _cluster(rng, 3000, centre=A, spread=0.4)
    m = LocalLinearMap(2, radius=0.1, local_fit='rls', change_detection=True, tau_home=[0.5, 0.1])
    m.partial_fit(X, G2R(X))
    before = m.n_prototypes
    Y = _cluster(rng, 400, centre=B, spread=0.1)
    m.partial_fit(Y, G2R(Y, 0.5))
    assert m.changes_detected == 1
    assert m.n_prototypes < before and np.all(np.linalg.norm(m.centers_ - B, axis=1) < 0.2)   # only new ones
    Yt = _cluster(rng, 100, centre=B, spread=0.05)
    assert np.abs(m.predict(Yt) - G2R(Yt, 0.5)).max() < 0.05
    # nothing of the old model is left: the same as a fresh LLM that learned only the samples from the
    # first suspicious one on (they are learned again after the reset)
    j = m.detector_.last_change - len(X) - 1          # index in Y of the sample that confirmed the change
    fresh = LocalLinearMap(2, radius=0.1, local_fit='rls', tau_home=[0.5, 0.1])
    fresh.partial_fit(Y[j + 1 - m.detector_.confirm:], G2R(Y[j + 1 - m.detector_.confirm:], 0.5))
    grid = _cluster(rng, 200, centre=A, spread=0.4)
    np.testing.assert_allclose(m.predict(grid), fresh.predict(grid), rtol=1e-9, atol=1e-9)
    assert np.abs(m.predict(grid) - G2R(grid)).max() > 1.0        # the old G is not what it answers far away


def test_reference_loop_llm_recovers_after_a_payload_change():
    """The plain loop (Goal Babbling, the live graph's steps): 2R with the LLM (published hyper-parameters),
    2r_15x12's goals, 600 samples, then 0.5 kg (detected about 70 samples later): the LLM re-learns and
    babbling restarts from home once."""
    from isl_ros import defaults, reference_loop
    from isl_ros.targets import TABLE1, task_targets
    spec = load_spec('2r')
    goals = task_targets(TABLE1['2r_15x12'], spec).train_q
    sim = ArmSim(spec)

    def cb(model, n):
        if n == 600:
            sim.set_payload(0.5)
    try:
        model, _, stats = reference_loop.run(spec, sim, goals, learner='llm',
                                             hyper={**defaults.llm_hyper('2r'), 'change_detection': True},
                                             max_samples=700, sst_samples=200, seed=0, callback=cb, every=1,
                                             sst_margin=0.2)
    finally:
        sim.close()
    assert model.changes_detected == 1 and stats['change_homes'] == 1, stats


# --- learn --payload-change: its measures ----------------------------------------------------
def test_parse_change():
    assert payload_change.parse_change('600:0.5') == (600, 0.5)
    for bad in ('600', '0:0.5', 'x:1', '600:-1', '600:nan', '600:inf'):
        with pytest.raises(ValueError):
            payload_change.parse_change(bad)


def test_adaptation_metrics_samples_to_recover():
    change_info = {'requested_after': 100, 'applied_after': 101, 'kg': 0.5, 'initial_kg': 0.0}
    curve = [[50, 1e-5, 1e-5, 0, 0, 0.0], [90, 2e-6, 2e-6, 0, 0, 0.0], [101, 0.08, 0.08, 1, 0, 0.5],
             [106, 5e-4, 2e-4, 0, 0, 0.5], [111, 3e-4, 3.5e-4, 0, 0, 0.5], [116, 3e-4, 2e-4, 0, 0, 0.5],
             [200, 1e-5, 1e-5, 0, 0, 0.5]]
    a = payload_change.adaptation_metrics(curve, change_info, 4e-4, 3e-4)
    assert a['samples_to_recover'] == 16 and a['recovered_between'] == [11, 16]   # both figures, every target
    assert a['before']['samples'] == 90 and a['right_after']['train_m'] == 0.08 and a['final']['samples'] == 200
    never = payload_change.adaptation_metrics(curve[:5], change_info, 4e-4, 3e-4)
    assert never['samples_to_recover'] is None
    assert payload_change.adaptation_metrics(curve, change_info, None, None)['samples_to_recover'] is None
    assert [r[0] for r in a["curve"]] == [50, 90, 101, 106, 111, 116, 200]
