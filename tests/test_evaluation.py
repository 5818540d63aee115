"""The task error counts every target (issue 11): limits, creeping and unstable targets included."""
import numpy as np
import pytest

from isl_ros.evaluation import Evaluator, outcome_summary, random_stable_targets, task_rmse
from isl_ros.report import format_table, meets_paper
from isl_ros.sim.robots import load_spec
from isl_ros.targets import TABLE1, task_targets


@pytest.fixture(scope='module')
def ev2():
    ev = Evaluator(load_spec('2r'))
    yield ev
    ev.close()


@pytest.fixture(scope='module')
def targets2():
    return task_targets(TABLE1['2r_6x3'], load_spec('2r'))


def _model_with_limit_hits(ev, bad):
    """Exact G, except on the rows in ``bad``: +20 Nm on joint 1 (more than gravity: it spins into a limit)."""
    def predict(Q):
        tau = ev.gt.gravity_torque(Q)
        tau[bad, 0] += 20.0
        return tau
    return predict


def test_a_model_that_sends_targets_into_a_limit_does_not_report_a_small_error(ev2, targets2):
    Q = targets2.train_q
    bad = np.arange(0, len(Q), 2)                  # 13 of 25
    res = ev2.evaluate_targets(_model_with_limit_hits(ev2, bad), Q, 'train')
    s = res['summary']
    assert s['n_targets'] == 25 and s['joint_limit'] == 13 and s['settled'] == 12 and s['timeout'] == 0
    assert s['joint_limit_targets'] == bad.tolist()
    # the old filter (stable AND settled only) would report the exact targets alone
    d = res['task_error_m']
    old_filter = np.sqrt(np.mean(d[res['held']] ** 2))
    assert old_filter < 1e-6, 'the settled targets are exact'
    assert res['task_rmse_m'] > 0.3, 'every target counts, at the limit where the arm ended'
    assert res['task_rmse_m'] == pytest.approx(np.sqrt(np.mean(d ** 2)))
    # the learning curve's measure is the same all-target RMSE
    Qs = np.vstack([Q, targets2.test_q])
    tau = _model_with_limit_hits(ev2, bad)(Qs)
    train, test, _ = ev2.curve_point(Qs, tau, len(Q))
    assert train == pytest.approx(res['task_rmse_m'], rel=1e-9)
    assert test < 1e-6


def test_meets_paper_only_if_the_rmse_over_all_targets_does(ev2, targets2):
    from isl_ros.report import evaluate_model

    class Model:
        def __init__(self, bad):
            self.f = _model_with_limit_hits(ev2, bad)

        def predict(self, Q):
            return self.f(np.atleast_2d(Q))
    import tempfile
    with tempfile.TemporaryDirectory() as out:
        good, _, _ = evaluate_model(out, ev2.spec, TABLE1['2r_6x3'], targets2, ev2, Model([]))
        bad, _, _ = evaluate_model(out, ev2.spec, TABLE1['2r_6x3'], targets2, ev2, Model([3]))
    assert good['meets_paper'] is True and meets_paper(good)
    assert bad['targets']['train']['joint_limit'] == 1 and bad['targets']['train']['settled'] == 24
    assert bad['meets_paper'] is False, 'one target at a limit: the row is not met'
    assert '✗' in format_table(bad) and '✓' in format_table(good)
    assert '24 settled, 1 joint limit, 0 timeout' in format_table(bad)
    for m, mark in ((bad, ' ✗ |'), (good, ' ✓ |')):      # each error row says whether it meets the paper
        rows = [line for line in format_table(m).splitlines() if line.startswith(('| training error', '| testing error'))]
        assert len(rows) == 2 and all(mark in r for r in rows), rows
    bad['totals'] = {'learning_samples': 40, 'discovery_probes': 57, 'samples_and_probes': 97,
                     'discovery': {'settles': 30, 'holds': 27, 'steps': 0}}
    assert '| 57 (30 / 27 / 0) |' in format_table(bad) and '| 97 |' in format_table(bad)
    bad['totals'] = {'learning_samples': 40, 'discovery_probes': 0, 'samples_and_probes': 40,
                     'discovery': {'settles': 0, 'holds': 0, 'steps': 0}}    # a run without discovery
    rows = [line for line in format_table(bad).splitlines() if 'discovery' in line]
    assert rows == ['| arm probes of symmetry discovery | none, no discovery | - |'], rows


def test_a_creeping_target_counts_where_it_was_at_the_time_limit(targets2):
    ev = Evaluator(load_spec('2r'), settle_max_time=0.5)        # far too short: the arm still moves
    try:
        Q = targets2.train_q[:3]
        tau = ev.gt.gravity_torque(Q) + np.array([0.3, 0.0])
        res = ev.evaluate_targets(lambda X: tau, Q, 'train')
    finally:
        ev.close()
    s = res['summary']
    assert s['timeout'] == 3 and [c['i'] for c in s['creeping']] == [0, 1, 2]
    assert all(c['speed_rad_s'] > 1e-6 and c['task_error_m'] > 0 for c in s['creeping'])
    assert res['task_rmse_m'] == pytest.approx(task_rmse([c['task_error_m'] for c in s['creeping']]))


def test_unstable_targets_are_named_and_count_where_the_arm_ended(ev2):
    Q = np.array([[-np.pi / 2, 0.0], [np.pi / 2 - 0.3, 0.0], [-np.pi / 2 + 0.2, 0.1]])   # the 2nd stands up
    res = ev2.evaluate_targets(lambda X: ev2.gt.gravity_torque(X) + 0.01, Q, 'x')     # a nearly exact model
    s = res['summary']
    assert s['unstable_targets'] == [1]
    d = res['task_error_m']
    assert d[1] > 0.1, 'the unstable target falls away under a nearly exact torque'
    assert res['task_rmse_m'] == pytest.approx(task_rmse(d)) and res['task_rmse_m'] > 0.05
    assert s['task_rmse_holdable_m'] == pytest.approx(task_rmse(d[[0, 2]])) and s['task_rmse_holdable_m'] < 0.01


def test_outcome_summary_counts():
    s = outcome_summary([0.1, 0.0, 0.2], ['joint_limit', 'settled', 'timeout'], [0, 0, 0.01], [True, True, False])
    assert (s['n_targets'], s['settled'], s['joint_limit'], s['timeout']) == (3, 1, 1, 1)
    assert s['creeping'] == [{'i': 2, 'task_error_m': 0.2, 'speed_rad_s': 0.01}]
    assert s['task_rmse_m'] == pytest.approx(np.sqrt((0.01 + 0.04) / 3))
    assert s['unstable_targets'] == [2] and s['task_rmse_holdable_m'] == pytest.approx(np.sqrt(0.01 / 2))
    assert np.isnan(task_rmse([]))


def test_random_stable_targets_are_stable_and_evaluation_only(ev2):
    task, ts = random_stable_targets(ev2.spec, ev2.gt, n_train=4, n_test=3, seed=1)
    assert task.name == 'random_stable' and len(ts.train_q) == 4 and len(ts.test_q) == 3
    assert ev2.stable_mask(np.vstack([ts.train_q, ts.test_q])).all()
